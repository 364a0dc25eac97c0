"""The SB3 adapter: episodes end the way SB3 expects, and diverging runs are cut."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_array_equal

from agents.rl.settings import AgentSettings
from agents.rl.vec_env import RollTrackingVecEnv


def test_sb3_adapter_ends_episodes_like_sb3_expects() -> None:
    settings = AgentSettings(divergence_reset=None)
    env = RollTrackingVecEnv(3, settings, random_phases=False, run_in=0.0)
    first = env.reset()
    for k in range(8192):
        obs, reward, done, infos = env.step(np.zeros((3, 1), dtype=np.float32))
        if k < 8191:
            assert not done.any()
    assert done.all() and all(i["TimeLimit.truncated"] for i in infos)
    assert infos[0]["terminal_observation"].shape == (2,)
    assert_array_equal(obs, first)  # the new episode's first observation, same step
    assert reward.dtype == np.float32 and np.all(reward >= -settings.reward_clip)


def test_divergence_bound_cuts_all_runs() -> None:
    # u = 1 from rest: x = Kc u t^2 / 2 = 2 t^2. The target (random phases) is within its
    # amplitude sum, 0.214 rad, so |e| = |ft - x| passes 0.5 rad when x is between 0.286 and
    # 0.714 rad: after 38 to 60 steps. All runs are cut there as a truncation (SB3 bootstraps).
    env = RollTrackingVecEnv(3, AgentSettings(divergence_reset=0.5), run_in=0.0)
    env.reset()
    steps = 0
    for steps in range(1, 151):  # noqa: B007  (steps is the answer)
        _, _, done, infos = env.step(np.ones((3, 1), dtype=np.float32))
        if done.any():
            break
    assert done.all() and env.divergence_resets == 1
    assert 38 <= steps <= 61
    assert all(i["TimeLimit.truncated"] for i in infos)
