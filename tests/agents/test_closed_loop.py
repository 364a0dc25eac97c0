"""Poles of the pilot-model loop against a hand-derived polynomial and against the flown loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from agents.closed_loop import UnstableLoopError, closed_loop_poles, slowest_time_constant
from agents.pilot_model import PilotModelPilot
from agents.simulation import record
from identification import PilotModelParameters
from mlid_env.task import TrackingTask

#: Table 1 with a canal lag twice as slow: a slower slowest mode.
SLOW = PilotModelParameters(tau_v2=12.0)


def _loop_function(params: PilotModelParameters, s: complex, Kc: float = 4.0) -> complex:
    """``Hc (Hpe + Hpx)`` at a complex ``s`` with the exact delays, written from Fig. 5."""
    p = params
    hnm = p.omega_nm**2 / (s**2 + 2 * p.zeta_nm * p.omega_nm * s + p.omega_nm**2)
    hpe = p.Kv * (1 + p.tau_vl * s) * hnm * np.exp(-p.tau_v * s)
    hv = (1 + p.tau_v1 * s) / (1 + p.tau_v2 * s)
    hpx = p.Km * s**2 * hv * hnm * np.exp(-p.tau_m * s)
    return Kc / s**2 * (hpe + hpx)


def _flown_slowest_pole(params: PilotModelParameters) -> complex:
    """The slowest pole read off the discretised loop flown by the env and the pilot.

    A short remnant pulse excites the quiet loop; after 30 s every mode but the slowest pair
    has decayed (the next one, -0.77 rad/s for Table 1, by e^-18 relative to it), so the roll
    angle sampled every second obeys a second-order recursion whose roots are ``e^{s}``.
    """
    task = TrackingTask(motion_cues=True)
    quiet = dataclasses.replace(
        task,
        target=task.target.scaled(0.0),
        disturbance=task.disturbance.scaled(0.0),
        run_in=0.0,
        measurement_time=2 * task.target.period,
    )
    pilot = PilotModelPilot(params, obs_names=quiet.obs_names, max_control=quiet.max_control)
    pulse = np.zeros(quiet.total_steps)
    pulse[:10] = 0.1
    x = record(quiet, pilot, 1, reset=lambda: pilot.reset(pulse)).x[0]
    y = x[3000::100][:100]  # t = 30 ... 129 s, every 1 s
    coef, *_ = np.linalg.lstsq(np.column_stack([y[1:-1], y[:-2]]), y[2:], rcond=None)
    s = np.log(np.roots([1.0, -coef[0], -coef[1]]).astype(complex))  # per 1 s
    return complex(s[np.argmax(s.real)])


def test_visual_only_pilot_without_delay_matches_the_hand_derived_quartic() -> None:
    # Km = 0, tau_v = 0: 1 + Kc/s^2 Kv (1 + tau_vl s) Hnm = 0, i.e.
    # s^2 (s^2 + 2 zeta w s + w^2) + Kc w^2 Kv (tau_vl s + 1) = 0. Two root finders on
    # polynomials built two ways: rounding only.
    p = PilotModelParameters(Km=0.0, tau_v=0.0)
    w, z, Kc = p.omega_nm, p.zeta_nm, 4.0
    quartic = [1.0, 2 * z * w, w**2, Kc * w**2 * p.Kv * p.tau_vl, Kc * w**2 * p.Kv]
    expected = np.sort_complex(np.roots(quartic))
    assert_allclose(np.sort_complex(closed_loop_poles(p, Kc)), expected, rtol=1e-9)
    assert slowest_time_constant(p) == pytest.approx(-1 / np.max(expected.real), rel=1e-9)


@pytest.mark.parametrize("params", [PilotModelParameters(), SLOW], ids=["table1", "slow"])
def test_slowest_pole_solves_the_exact_characteristic_equation(params) -> None:
    # With the exact delays e^{-tau s}: the Pade error at |s tau| ~ 0.1 is (s tau)^13 / ...,
    # far below rounding, so 1 + L(s) vanishes to rounding relative to |L(s)| (1e-9).
    s = closed_loop_poles(params)[0]
    L = _loop_function(params, s)
    assert abs(1 + L) < 1e-9 * abs(L)


@pytest.mark.parametrize("params", [PilotModelParameters(), SLOW], ids=["table1", "slow"])
def test_slowest_pole_is_the_flown_loops(params) -> None:
    # The simulated loop is the discretised one (ZOH plant, exact-delay FOH pilot): its poles
    # differ from the continuous loop's by about |s| dt / 2 = 1e-3 relative at most.
    flown = _flown_slowest_pole(params)
    s = closed_loop_poles(params)[0]
    assert abs(flown - s) < 1e-3 * abs(s)


def test_a_slower_canal_lag_gives_a_slower_loop() -> None:
    # Table 1: the complex pair -0.171 +- 0.104j rad/s (tau_v2 = 6 s moved by the loop).
    # tau_v2 = 12 s: a real pole near -1/12 s^-1 moved by the loop to -0.0921 rad/s.
    t1, t_slow = slowest_time_constant(), slowest_time_constant(SLOW)
    s1, s_slow = closed_loop_poles()[0], closed_loop_poles(SLOW)[0]
    assert t1 == pytest.approx(-1 / s1.real, rel=1e-12) and abs(s1.imag) > 0
    assert t_slow == pytest.approx(-1 / s_slow.real, rel=1e-12) and s_slow.imag == 0
    assert t_slow > 1.5 * t1
    assert 4.0 < t1 < 8.0  # "about tau_v2 = 6 s"; 5.86 s


def test_an_unstable_loop_is_refused() -> None:
    with pytest.raises(UnstableLoopError, match=r"does not stabilise Hc = 4.0 / s\^2"):
        slowest_time_constant(PilotModelParameters(Kv=2.0))  # far too much gain
    with pytest.raises(UnstableLoopError, match="real part >= 0"):
        slowest_time_constant(PilotModelParameters(Kv=0.0))  # no error feedback: x drifts


@pytest.mark.parametrize("delay", [0.005, 0.02, 0.28, 0.6, 6.0])
@pytest.mark.parametrize("order", [1, 3, 6, 10])
def test_pade_approximant_is_python_controls(delay: float, order: int) -> None:
    # Another library's answer: control.pade (monic denominator); 1e-14 is rounding of the
    # factorial ratios (measured below 5e-16).
    import control

    from agents.closed_loop import _pade

    num, den = _pade(delay, order)
    ref_num, ref_den = (np.asarray(v, dtype=float) for v in control.pade(delay, order))
    np.testing.assert_allclose(num, ref_num / ref_den[0], rtol=0, atol=1e-14 * np.abs(num).max())
    np.testing.assert_allclose(den, ref_den / ref_den[0], rtol=0, atol=1e-14 * np.abs(den).max())
