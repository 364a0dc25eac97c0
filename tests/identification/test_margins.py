"""Crossover frequency and phase margin of an open loop (seed paper Sec. V.B.5, Fig. 13)."""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from identification.margins import NoCrossoverWarning, crossover, crossover_of, open_loop
from identification.metrics import to_frd
from identification.pilot_model import PilotModelParameters, hc_frf


@pytest.fixture(scope="module")
def exact_crossovers() -> dict[str, tuple[float, float]]:
    """Crossovers of Table 1's open loops by a root finder: (omega_c [rad/s], PM [deg])."""
    p = PilotModelParameters()
    out = {}
    for name, H in (("Hpe", p.Hpe), ("Hpx", p.Hpx)):

        def L(w, H=H):
            return H(w) * hc_frf(w)

        wc = brentq(lambda w, L=L: abs(L(w)) - 1.0, 0.3, 5.0, xtol=1e-14)
        out[name] = (wc, 180.0 + np.degrees(np.angle(L(wc))))
    return out


def test_table1_crossovers(exact_crossovers, true_params):
    wc_pe, pm_pe = exact_crossovers["Hpe"]
    wc_px, _ = exact_crossovers["Hpx"]
    # the figures the README quotes for Table 1's pilot (2.07 rad/s, 36.6 deg; 1.06 rad/s), to
    # their last digit
    assert_allclose([wc_pe, wc_px], [2.07, 1.06], atol=0.005)
    assert_allclose(pm_pe, 36.6, atol=0.05)
    for name, H in (("Hpe", true_params.Hpe), ("Hpx", true_params.Hpx)):
        wc, pm = exact_crossovers[name]
        c = crossover_of(lambda w, H=H: H(w) * hc_frf(w))
        # Brent on ln|L| to xtol 1e-12 in ln(omega): both the frequency and the phase exact
        assert_allclose([c.omega_c, c.phase_margin_deg], [wc, pm], rtol=1e-10)
        dense = np.geomspace(0.01, 100.0, 4000)
        cd = crossover(dense, H(dense) * hc_frf(dense))
        # linear interpolation on a 0.23 %-step log grid: second-order error ~1e-7
        assert_allclose(cd.omega_c, wc, rtol=1e-6)
        assert_allclose(cd.phase_margin_deg, pm, atol=1e-3)
        # python-control's FRD margins (spline interpolation) agree
        _, pm_ctl, _, _, wgc_ctl, _ = control.stability_margins(
            to_frd(dense, H(dense) * hc_frf(dense), smooth=True)
        )
        assert_allclose([wgc_ctl, pm_ctl], [wc, pm], rtol=1e-6)


def test_crossover_from_fc_points(exact_crossovers, true_params, input_omega):
    """From the 24 input frequencies only, the crossover is interpolated between the two that
    bracket it (Hpe Hc: 1.457-2.148 rad/s, Hpx Hc: 0.997-1.304 rad/s). Its error is bounded by
    the error of linear interpolation, ``h^2 / 8 max|f''|`` over a bracket of width ``h`` in
    ``s = ln omega``: with ``m = ln|L|`` the root moves by at most ``h^2/8 max|m''| / min|m'|``
    in ``s`` (mean-value theorem), and the phase ``phi`` errs by at most
    ``h^2/8 max|phi''| + max|phi'| |ds|``. (Seen: +0.0020 rad/s, -0.35 deg for Hpe Hc, about a
    third of the bounds; 7e-5 rad/s, -0.05 deg for Hpx Hc.)"""
    omega = np.sort(np.concatenate([input_omega["fd"], input_omega["ft"]]))
    for name, H in (("Hpe", true_params.Hpe), ("Hpx", true_params.Hpx)):
        wc, pm = exact_crossovers[name]
        c = crossover(omega, open_loop(H(omega), omega))
        i = int(np.searchsorted(omega, wc)) - 1
        s = np.linspace(np.log(omega[i]), np.log(omega[i + 1]), 2001)
        h = s[-1] - s[0]
        L = H(np.exp(s)) * hc_frf(np.exp(s))
        m, phi = np.log(np.abs(L)), np.degrees(np.unwrap(np.angle(L)))
        dm, dphi = np.gradient(m, s), np.gradient(phi, s)
        # Derivatives by finite differences on 2001 points: accurate to ~1e-6 relative, far
        # inside the bounds.
        ds = h**2 / 8 * np.max(np.abs(np.gradient(dm, s))) / np.min(np.abs(dm))
        bound_w = wc * np.expm1(ds)
        bound_pm = h**2 / 8 * np.max(np.abs(np.gradient(dphi, s))) + np.max(np.abs(dphi)) * ds
        err_w, err_pm = c.omega_c - wc, c.phase_margin_deg - pm
        print(
            f"{name}: FC-point error {err_w:+.2e} rad/s (bound {bound_w:.2e}), "
            f"{err_pm:+.3f} deg (bound {bound_pm:.3f})"
        )
        assert abs(err_w) <= bound_w
        assert abs(err_pm) <= bound_pm


def test_crossover_is_vectorised_and_warns_without_crossing():
    omega = np.geomspace(0.1, 10.0, 50)
    K = np.array([1.0, 3.0, 50.0])[:, None]
    L = K * np.exp(-1j * omega * 0.2) / (1j * omega)  # crossover at K, PM = 90 - K tau
    with pytest.warns(NoCrossoverWarning, match="1 of 3"):
        c = crossover(omega, L)
    assert_allclose(c.omega_c[:2], [1.0, 3.0], rtol=1e-3)  # |L| ~ 1/omega: log-log exact
    assert_allclose(c.phase_margin_deg[:2], 90 - np.degrees([0.2, 0.6]), atol=0.05)
    assert np.isnan(c.omega_c[2]) and np.isnan(c.phase_margin_deg[2])
    assert c.to_json_dict()["crossover_rad_s"][2] is None
    with pytest.warns(NoCrossoverWarning):
        assert np.isnan(crossover_of(lambda w: 0.01 / (1j * w), (1.0, 10.0)).omega_c)


def test_crossover_first_and_last():
    """|L| = 3 / omega with a light resonance at 8 rad/s: |L| falls through 1 at 4 rad/s,
    rises above it again at 5.2 rad/s and falls through it a second time above 8 rad/s."""
    omega = np.geomspace(0.1, 30.0, 3000)

    def L(w):
        return 3.0 / (1j * w) * 64 / (64 + 2 * 0.02 * 8 * 1j * w - w**2)

    w_first = brentq(lambda w: abs(L(w)) - 1, 1.0, 4.6)  # 4 rad/s: omega^3 - 64 omega + 192 = 0
    w_last = brentq(lambda w: abs(L(w)) - 1, 8.0, 30.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        first = crossover(omega, L(omega))
        last = crossover(omega, L(omega), which="last")
    # grid step 0.19 % in omega; near the sharp resonance the log-log curvature is larger
    assert_allclose(first.omega_c, w_first, rtol=1e-5)
    assert_allclose(last.omega_c, w_last, rtol=1e-4)
    assert_allclose(crossover_of(L, (0.1, 30.0), which="last").omega_c, w_last, rtol=1e-10)
    with pytest.raises(ValueError, match="which"):
        crossover(omega, L(omega), which="middle")  # type: ignore[arg-type]


def test_phase_margin_is_wrapped():
    """An extra 360 deg of phase changes nothing."""
    omega = np.geomspace(0.1, 10.0, 100)
    L = 2 * np.exp(-1j * omega * 0.3) / (1j * omega)
    a = crossover(omega, L)
    b = crossover(omega, L * np.exp(2j * np.pi))
    assert_allclose(a.phase_margin_deg, b.phase_margin_deg, atol=1e-9)
    assert -180 < a.phase_margin_deg <= 180


def test_crossover_rejects_bad_input():
    omega = np.geomspace(0.1, 10.0, 10)
    with pytest.raises(ValueError, match="omega has 10 frequencies; the response has 9"):
        crossover(omega, np.ones(9))
    with pytest.raises(ValueError, match="strictly increasing"):
        crossover(omega[::-1], np.ones(10))
    with pytest.raises(ValueError, match="NaN"):
        crossover(omega, np.full(10, np.nan))
    with pytest.raises(ValueError, match="omega_range"):
        crossover_of(lambda w: 1 / w, (10.0, 1.0))


def test_no_crossing_gives_no_overflow_warning():
    # A run whose |L| stays above 1 with nearly equal first two magnitudes made t huge and
    # exp() overflow (seen in 100,000-run studies); only the NoCrossoverWarning may appear.
    import warnings

    omega = np.geomspace(0.1, 10.0, 5)
    L = np.array([[5.0, 5.0 * (1 - 1e-15), 4.0, 3.0, 2.0], [2.0, 0.5, 0.4, 0.3, 0.2]]) + 0j
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.warns(NoCrossoverWarning, match="1 of 2"):
            c = crossover(omega, L)
    assert np.isnan(c.omega_c[0]) and np.isfinite(c.omega_c[1])
