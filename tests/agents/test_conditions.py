"""The pilot model under an experiment's conditions: half motion, washout, other plants.

Known answer for FC on a noise-free run: Eq. (3) solved on the closed-loop responses of the
continuous loop, interpolated onto the other forcing function's lines as FC does (linear in
complex, scipy here), with everything written in this file from the parameters: the pilot's
``Hpe``, its ``Hpx`` on the aircraft's roll ``x`` under the condition (``motion_gain W Hpx``,
``W`` written out by hand), and the plant with its zero-order hold (to first order a
half-sample delay, as ``tests/agents/test_pilot_model.py`` shows; the remaining sampled-data
error is 0.4 % on the closed loop). FC then shares the prediction's interpolation error, so
what is left is the discretisation: measured 0.22 % on ``Hpe`` (the pilot's triangle hold,
``(omega dt)^2 / 12`` at 16.3 rad/s) and 0.04 % on ``Hpx``; bound 1 %.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.interpolate import interp1d

from agents.closed_loop import closed_loop_poles, effective_hpx, slowest_time_constant
from agents.simulation import simulate_pilot_model
from identification import PilotModelParameters
from identification.fourier import fc_identify
from mlid_env.motion import Washout
from mlid_env.plant import Integrator, IntegratorLag
from mlid_env.task import TrackingTask

TABLE_1 = PilotModelParameters()
#: A pilot stable with Hc = 1.5 / s (a gain with little lead, as the crossover model adapts).
INTEGRATOR_PILOT = PilotModelParameters(Kv=1.5, tau_vl=0.05, Km=0.2)


def _washout_frf(w: np.ndarray, order: int, wb: float, gain: float = 1.0) -> np.ndarray:
    s = 1j * w
    return gain * (s / (s + wb) if order == 1 else s**2 / (s**2 + 1.4 * wb * s + wb**2))


def _predicted_fc(params, task, hpx_on_x, hc, rate_lag: float = 0.0):
    """Eq. (3) on the interpolated continuous closed loop (see module docstring)."""
    fd, ft = task.disturbance_forcing, task.target_forcing

    def loop(w):
        h_c = hc(w) * np.exp(-0.5j * w * task.dt)  # the plant's zero-order hold
        hpe, hpx = params.Hpe(w), hpx_on_x(w) * np.exp(-1j * w * rate_lag)
        den = 1 + h_c * (hpe + hpx)
        x_ft, x_fd = h_c * hpe / den, h_c / den
        return {"ft": (hpe / den, 1 - x_ft, x_ft), "fd": (-(hpe + hpx) * h_c / den, -x_fd, x_fd)}

    cd, ct = loop(fd.omega)["fd"], loop(ft.omega)["ft"]

    def lin(k_src, v, k_dst):
        return interp1d(k_src, v, kind="linear", fill_value="extrapolate")(k_dst)

    def solve(own, other):
        (ua, ea, xa), (ub, eb, xb) = own, other
        det = eb * xa - ea * xb
        return (ub * xa - ua * xb) / det, (ea * ub - eb * ua) / det

    hpe_d, hpx_d = solve(cd, tuple(lin(ft.k, v, fd.k) for v in ct))
    hpe_t, hpx_t = solve(ct, tuple(lin(fd.k, v, ft.k) for v in cd))
    order = np.argsort(np.r_[fd.omega, ft.omega])
    return np.r_[hpe_d, hpe_t][order], np.r_[hpx_d, hpx_t][order]


def _identified(params, task):
    ep = simulate_pilot_model(1, params=params, task=task, remnant_ratio=0.0)
    return ep, fc_identify(ep)


HALF = {"motion_gain": 0.5}
HALF_WASHOUT = {"motion_gain": 0.5, "washout": Washout(order=2, break_omega=0.5)}


@pytest.mark.parametrize(
    "condition, hand_motion",
    [
        (HALF, lambda w: 0.5),
        (HALF_WASHOUT, lambda w: 0.5 * _washout_frf(w, 2, 0.5)),
        ({"target_scale": 0.5, "washout": Washout(order=1, break_omega=1.0)},
         lambda w: _washout_frf(w, 1, 1.0)),
    ],
    ids=["half-motion", "half-motion-washout", "disturbance-task-washout"],
)  # fmt: skip
def test_identified_hpx_under_reduced_motion_is_the_predicted(condition, hand_motion) -> None:
    task = TrackingTask(motion_cues=True, max_control=10.0, **condition)
    ep, est = _identified(TABLE_1, task)
    hpx_on_x = lambda w: hand_motion(w) * TABLE_1.Hpx(w)  # noqa: E731
    assert_allclose(effective_hpx(TABLE_1, task, est.omega), hpx_on_x(est.omega), rtol=1e-13)
    hpe, hpx = _predicted_fc(TABLE_1, task, hpx_on_x, task.plant.frf)
    assert np.abs(est.Hpe / hpe - 1).max() < 0.01  # bound: module docstring
    assert np.abs(est.Hpx / hpx - 1).max() < 0.01
    # The episode carries the flown (scaled) forcing functions and the whole task.
    assert_allclose(ep.target.amplitude, task.target_forcing.amplitude, rtol=0)
    assert TrackingTask.from_dict(ep.metadata["task"]) == task


@pytest.mark.parametrize(
    "plant, params, rate_lag",
    [(Integrator(1.5), INTEGRATOR_PILOT, 0.005), (IntegratorLag(4.0, 2.0), TABLE_1, 0.0)],
    ids=["K/s", "K/(s(s+a))"],
)
def test_other_plants_simulate_and_are_identified(plant, params, rate_lag) -> None:
    # K/s: its roll rate is held over each sample (Kc w), a step at every sample instant;
    # the pilot model's vestibular path reads its samples as a piecewise-linear signal, which
    # lags the held rate by half a sample (5 ms): part of the prediction here (without it
    # FC's Hpx is 8.8 % off at 16.3 rad/s, with it 0.35 %).
    task = TrackingTask(motion_cues=True, max_control=10.0, plant=plant)
    assert slowest_time_constant(params, task=task) > 0  # a stable loop
    _, est = _identified(params, task)
    hpe, hpx = _predicted_fc(params, task, params.Hpx, plant.frf, rate_lag)
    assert np.abs(est.Hpe / hpe - 1).max() < 0.01
    assert np.abs(est.Hpx / hpx - 1).max() < 0.01


def test_poles_of_the_default_task_are_the_papers_and_conditions_solve_their_equation() -> None:
    # The default task: the same operations as Kc / s^2, the same numbers bit for bit.
    assert_array_equal(closed_loop_poles(TABLE_1, task=TrackingTask()), closed_loop_poles(TABLE_1))
    # A condition: its slowest pole solves 1 + Hc (Hpe + 0.5 W Hpx) = 0, the delays exact
    # (the Pade error at |s| ~ 0.2 rad/s is far below 1e-8).
    task = TrackingTask(plant=IntegratorLag(4.0, 2.0), **HALF_WASHOUT)
    s = closed_loop_poles(TABLE_1, task=task)[0]
    p = TABLE_1
    hnm = p.omega_nm**2 / (s**2 + 2 * p.zeta_nm * p.omega_nm * s + p.omega_nm**2)
    hpe = p.Kv * (1 + p.tau_vl * s) * np.exp(-p.tau_v * s) * hnm
    hv = (1 + p.tau_v1 * s) / (1 + p.tau_v2 * s)
    hpx = 0.5 * s**2 / (s**2 + 0.7 * s + 0.25) * p.Km * s**2 * hv * np.exp(-p.tau_m * s) * hnm
    hc = 4.0 / (s * (s + 2.0))
    assert abs(1 + hc * (hpe + hpx)) < 1e-8
