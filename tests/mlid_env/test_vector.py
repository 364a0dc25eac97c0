"""The native vector environment: the single env's loop bit for bit, seeding, autoreset."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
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


def test_advance_is_step_without_bookkeeping() -> None:
    # advance() is what step() does to the state (step() calls it, so this guards the
    # signals it returns and the refusal past the episode; that the dynamics are those of
    # the former step() to the bit is guarded by tests/regression's recorded flights), with
    # per-run phases, the error rate and a washout.
    from mlid_env.motion import Washout

    task = TrackingTask(
        motion_cues=True,
        error_rate=True,
        random_phases=True,
        washout=Washout(order=2, break_omega=0.5),
        motion_gain=0.5,
        run_in=0.5,
    )
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1.5, 1.5, size=(task.total_steps, 3, 1))  # beyond the Box too
    by_step, by_advance = RollTrackingVectorEnv(3, task=task), RollTrackingVectorEnv(3, task=task)
    assert_array_equal(by_step.reset(seed=2)[0], by_advance.reset(seed=2)[0])
    for a in actions:
        obs_s, *_, info = by_step.step(a)
        obs_a, (ft, fd, e, u, x) = by_advance.advance(a)
        assert_array_equal(obs_a, obs_s)
        for name, value in (("ft", ft), ("fd", fd), ("e", e), ("u", u), ("x", x)):
            assert_array_equal(np.broadcast_to(value, (3,)), info[name])
    with pytest.raises(RuntimeError, match="reset"):
        by_advance.advance(actions[0])
