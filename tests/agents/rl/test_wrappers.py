"""The Gymnasium wrappers: the same chain as the batched blocks, on the single and vector env."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal

from agents.rl.limitations import Limitations
from agents.rl.wrappers import (
    MotorNoise,
    NeuromuscularLag,
    ObservationDelay,
    VectorPilotInterface,
    apply_limitations,
)
from mlid_env.roll_tracking import RollTrackingEnv
from mlid_env.vector import RollTrackingVectorEnv


def test_observation_delay_wrapper_delays_every_entry() -> None:
    base = RollTrackingEnv(motion_cues=True)
    delayed = ObservationDelay(RollTrackingEnv(motion_cues=True), 0.05)  # 5 samples
    plain = [base.reset()[0]]
    late = [delayed.reset()[0]]
    for k in range(20):
        a = np.array([0.1 * np.sin(k)])
        plain.append(base.step(a)[0])
        late.append(delayed.step(a)[0])
    assert_array_equal(np.array(late)[5:], np.array(plain)[:-5])
    assert_array_equal(np.array(late)[:5], np.array(plain)[[0] * 5])


def test_neuromuscular_wrapper_filters_the_action() -> None:
    # From rest a constant action reaches the plant through Hnm: u starts at the bilinear
    # filter's feed-through b0 (< 1) and settles to the action (unit DC gain; 3 s: 2e-5).
    env = NeuromuscularLag(RollTrackingEnv(), omega_nm=12.0, zeta_nm=0.3)
    env.reset()
    u = [env.step(np.array([0.5]))[4]["u"] for _ in range(300)]
    assert 0 < u[0] < 0.5 * env.unwrapped.task.max_control
    assert_allclose(u[-1], 0.5 * env.unwrapped.task.max_control, rtol=1e-4)


def test_motor_noise_level_and_record() -> None:
    # 90 s at 100 Hz of Eq. (21) noise: its correlation time (about 1.5 s) leaves some 60
    # independent samples, so the sample std scatters by about 10 %; 30 % is a safe bound.
    env = MotorNoise(RollTrackingEnv(), level=0.04, seed=0)
    env.reset()
    n = [env.step(np.zeros(1))[4]["n"] for _ in range(9000)]
    assert 0.7 * 0.04 < np.std(n) < 1.3 * 0.04
    white = MotorNoise(RollTrackingEnv(), level=0.04, kind="white", seed=0)
    white.reset()
    w = [white.step(np.zeros(1))[4]["n"] for _ in range(9000)]
    # 9000 independent samples: the std scatters by 0.75 %, 5 % is six of those; the lag-1
    # correlation of white noise scatters by 1/sqrt(9000) = 0.011, 0.05 is 4.7 of those.
    assert_allclose(np.std(w), 0.04, rtol=0.05)
    assert abs(np.corrcoef(w[:-1], w[1:])[0, 1]) < 0.05


def test_apply_limitations_order_and_vector_autoreset(all_on: Limitations) -> None:
    env = apply_limitations(RollTrackingEnv(), all_on, history_length=2)
    kinds = []
    while hasattr(env, "env"):
        kinds.append(type(env).__name__)
        env = env.env
    assert kinds == ["NeuromuscularLag", "MotorNoise", "ErrorHistory", "ObservationDelay"]
    assert apply_limitations(RollTrackingEnv(), Limitations()).__class__ is RollTrackingEnv
    # The vector wrapper restarts the chain when the native env autoresets (NEXT_STEP).
    venv = VectorPilotInterface(
        RollTrackingVectorEnv(2, run_in=0.0), all_on, history_length=2, seed=0
    )
    first, _ = venv.reset(seed=0)
    for _ in range(8192):
        obs, _, _, truncated, _ = venv.step(np.zeros((2, 1)))
    assert truncated.all()
    obs, *_ = venv.step(np.zeros((2, 1)))
    assert_array_equal(obs, first)
