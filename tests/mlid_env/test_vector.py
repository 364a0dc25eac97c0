"""The native vector environment: the single env's loop bit for bit, seeding, autoreset."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from numpy.testing import assert_array_equal

from mlid_env import ENV_ID, RollTrackingEnv, RollTrackingVectorEnv
from mlid_env.task import TrackingTask


def test_registered_make_vec() -> None:
    venv = gym.make_vec(
        ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", motion_cues=True
    )
    assert isinstance(venv.unwrapped, RollTrackingVectorEnv)
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3, 3)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


def test_vector_env_matches_single_env_bit_for_bit() -> None:
    # Both step the same plant (mlid_env.plant) with the same operations in the same order,
    # on floats and on arrays: the results must be identical, not merely close.
    rng = np.random.default_rng(3)
    actions = rng.uniform(-0.2, 0.2, size=(500, 2, 1))
    single = RollTrackingEnv(motion_cues=True, error_rate=True)
    vector = RollTrackingVectorEnv(2, motion_cues=True, error_rate=True)
    single.reset()
    vector.reset()
    for a in actions:
        o_s, r_s, *_, i_s = single.step(a[1])
        o_v, r_v, *_, i_v = vector.step(a)
        assert_array_equal(o_v[1], o_s)
        assert r_v[1] == r_s
        assert i_v["x"][1] == i_s["x"] and i_v["u"][1] == i_s["u"]


def test_seeded_runs_repeat_bit_for_bit() -> None:
    v1, v2 = (
        RollTrackingVectorEnv(4, random_phases=True),
        RollTrackingVectorEnv(4, random_phases=True),
    )
    first = v1.reset(seed=9)[0]
    assert_array_equal(first, v2.reset(seed=9)[0])
    assert len(np.unique(first[:, 0])) == 4  # every run drew its own phases
    a = np.zeros((4, 1))
    assert_array_equal(v1.step(a)[0], v2.step(a)[0])


def test_vector_autoreset_next_step() -> None:
    task = TrackingTask(run_in=0.0, measurement_time=81.92)
    venv = RollTrackingVectorEnv(2, task=task)
    first, _ = venv.reset()
    a = np.zeros((2, 1))
    for _ in range(task.total_steps - 1):
        _, _, _, truncated, _ = venv.step(a)
        assert not truncated.any()
    _, _, _, truncated, _ = venv.step(a)
    assert truncated.all()
    obs, reward, terminated, truncated, info = venv.step(a)  # the autoreset step
    assert_array_equal(obs, first)
    assert_array_equal(reward, 0.0)
    assert not truncated.any() and not terminated.any() and info["autoreset"].all()
