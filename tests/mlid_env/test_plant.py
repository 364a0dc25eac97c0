"""The plant ``Hc = Kc / s^2`` against scipy's zero-order-hold discretisation and simulation."""

from __future__ import annotations

import numpy as np
import scipy.signal
from numpy.testing import assert_allclose

from mlid_env import PAPER_DISTURBANCE, PAPER_TARGET, RollTrackingEnv
from mlid_env.plant import DoubleIntegrator
from mlid_env.task import TrackingTask

#: Kc / s^2 in state space, state (x, p), input w = u + fd.
A = np.array([[0.0, 1.0], [0.0, 0.0]])


def _b(Kc: float) -> np.ndarray:
    return np.array([[0.0], [Kc]])


def test_step_is_scipys_zoh_equivalent() -> None:
    # scipy.signal.cont2discrete builds Phi and Gamma from the matrix exponential; the plant
    # writes them in closed form. Same numbers up to rounding (1e-15 relative).
    Kc, dt = 4.0, 0.01
    Phi, Gamma, *_ = scipy.signal.cont2discrete((A, _b(Kc), np.eye(2), np.zeros((2, 1))), dt)
    plant = DoubleIntegrator(Kc).discretize(dt)
    rng = np.random.default_rng(0)
    x, p, w = rng.normal(size=(3, 50))
    x_next, p_next, acc = plant.step(x, p, w)
    expected = Phi @ np.vstack([x, p]) + Gamma @ w[None]
    assert_allclose(np.vstack([x_next, p_next]), expected, rtol=1e-14, atol=1e-16)
    assert_allclose(acc, Kc * w, rtol=0)


def test_environment_flies_the_continuous_plant_with_held_input() -> None:
    # The env with zero forcing against scipy.signal.lsim of Kc / s^2 with the same
    # piecewise-constant input on a 10x finer grid: ZOH is exact for a held input, so only
    # rounding accumulates over the 600 steps (1e-10 of the largest angle).
    task = TrackingTask(
        target=PAPER_TARGET.scaled(0.0),
        disturbance=PAPER_DISTURBANCE.scaled(0.0),
        motion_cues=True,
        Kc=2.5,
    )
    env = RollTrackingEnv(task=task)
    env.reset()
    a = np.random.default_rng(1).uniform(-0.3, 0.3, 600)
    obs = np.array([env.step(np.array([ak]))[0] for ak in a])  # state after each step
    fine = 10
    t = np.arange(600 * fine + 1) * task.dt / fine
    w = np.r_[np.repeat(a * task.max_control, fine), 0.0]
    sys = (A, _b(task.Kc), np.eye(2), np.zeros((2, 1)))
    _, y, _ = scipy.signal.lsim(sys, w, t, interp=False)
    x_ref, p_ref = y[fine::fine, 0], y[fine::fine, 1]
    assert_allclose(-obs[:, 0], x_ref, rtol=0, atol=1e-10 * np.abs(x_ref).max())
    assert_allclose(obs[:, 1], p_ref, rtol=0, atol=1e-10 * np.abs(p_ref).max())
    assert_allclose(obs[:, 2], task.Kc * a * task.max_control, rtol=1e-15)


def test_constant_input_from_rest_is_the_parabola() -> None:
    # Constant input w from rest: x(t) = Kc w t^2 / 2, p(t) = Kc w t exactly.
    task = TrackingTask(
        target=PAPER_TARGET.scaled(0.0), disturbance=PAPER_DISTURBANCE.scaled(0.0), motion_cues=True
    )
    env = RollTrackingEnv(task=task)
    env.reset()
    a = 0.25
    for _ in range(150):
        obs, *_ = env.step(np.array([a]))
    t = 150 * task.dt
    u = a * task.max_control
    # Error is -x; roll rate Kc u t; roll acceleration Kc u. Rounding only (1e-12).
    assert_allclose(obs, [-task.Kc * u * t**2 / 2, task.Kc * u * t, task.Kc * u], rtol=1e-12)


def test_task_builds_its_plant() -> None:
    plant = TrackingTask(Kc=3.0, dt=0.02).discrete_plant()
    assert plant == DoubleIntegrator(3.0).discretize(0.02)
    assert (plant.b_x, plant.b_p) == (3.0 * 0.02**2 / 2, 3.0 * 0.02)
