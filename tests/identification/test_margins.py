"""Crossover frequency and phase margin of an open loop (seed paper Sec. V.B.5, Fig. 13)."""

from __future__ import annotations

import warnings

import control
import numba
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from identification import margins
from identification.frf import as_omega, as_response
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


# --- The compiled bracket search (margins._bracket) against the numpy implementation it replaced


def _reference(omega, L, which="first"):
    """``crossover`` as it was before the kernel (whole-grid ``np.unwrap``, ``argmax``), kept
    here verbatim as the reference: ``(omega_c, phase_margin_deg, n_missing)``."""
    Lc = as_response("L", L)
    om = as_omega(omega, Lc.shape[-1])
    m = np.log(np.abs(Lc))
    phase = np.unwrap(np.angle(Lc), axis=-1)
    down = (m[..., :-1] >= 0) & (m[..., 1:] < 0)
    has = np.any(down, axis=-1)
    if which == "first":
        i = np.argmax(down, axis=-1)
    else:
        i = down.shape[-1] - 1 - np.argmax(down[..., ::-1], axis=-1)
    take = np.expand_dims(i, -1)
    m0 = np.take_along_axis(m, take, -1)[..., 0]
    m1 = np.take_along_axis(m, take + 1, -1)[..., 0]
    p0 = np.take_along_axis(phase, take, -1)[..., 0]
    p1 = np.take_along_axis(phase, take + 1, -1)[..., 0]
    lw = np.log(om)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = m0 / (m0 - m1)
    t = np.where(has, t, 0.0)
    omega_c = np.exp(lw[i] + t * (lw[i + 1] - lw[i]))
    pm = margins._wrap_deg(180.0 + np.degrees(p0 + t * (p1 - p0)))
    omega_c = np.where(has, omega_c, np.nan)
    pm = np.where(has, pm, np.nan)
    n_missing = int(np.size(has) - np.count_nonzero(has))
    if omega_c.ndim == 0:
        return float(omega_c), float(pm), n_missing
    return omega_c, pm, n_missing


def _assert_same_as_reference(omega, L, which="first"):
    """``crossover`` equals :func:`_reference` bit for bit (tolerance 0: the kernel repeats
    ``np.unwrap``'s floating-point operations in order, and log|L| and angle L still come from
    the same numpy calls), nans and the warning included. Returns the reference's result."""
    ref_w, ref_pm, n_missing = _reference(omega, L, which)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        c = crossover(omega, L, which=which)
    assert [w.category for w in caught] == [NoCrossoverWarning] * bool(n_missing)
    if n_missing:
        assert f" {n_missing} of {np.size(ref_w)} responses" in str(caught[0].message)
    assert type(c.omega_c) is type(ref_w) and type(c.phase_margin_deg) is type(ref_pm)
    got = np.asarray([c.omega_c, c.phase_margin_deg])
    want = np.asarray([ref_w, ref_pm])
    assert got.shape == want.shape
    assert got.tobytes() == want.tobytes()  # bit for bit, the sign of zero and nans included
    return ref_w, ref_pm


@pytest.fixture(scope="module")
def noisy_open_loops(true_params, input_omega):
    """1,000 runs of Table 1's open loops with 20 % complex noise, on the study's dense grid
    (``mlid.study.settings.DENSE_OMEGA``) and on the 24 input frequencies."""
    from mlid.study.settings import DENSE_OMEGA

    rng = np.random.default_rng(20260)
    fc = np.sort(np.concatenate([input_omega["fd"], input_omega["ft"]]))
    out = []
    for omega in (DENSE_OMEGA, fc):
        for H in (true_params.Hpe, true_params.Hpx):
            noise = rng.standard_normal((1000, omega.size, 2)) @ np.array([1.0, 1j])
            out.append((omega, H(omega) * hc_frf(omega) * (1 + 0.2 * noise)))
    return out


@pytest.mark.parametrize("which", ["first", "last"])
def test_kernel_equals_numpy_on_noisy_pilot_loops(noisy_open_loops, which):
    several = 0
    for omega, L in noisy_open_loops:
        w, _ = _assert_same_as_reference(omega, L, which)
        other, _, _ = _reference(omega, L, "last" if which == "first" else "first")
        several += np.count_nonzero(w != other)
    assert several > 0  # the noise makes runs with several crossings: first and last differ


@pytest.mark.parametrize("which", ["first", "last"])
def test_kernel_equals_numpy_on_random_responses(which):
    """Random log magnitudes about 0 (several crossings, some runs with none), some exactly 0
    (``|L| = 1``, the ``>=`` of the bracket), and random phases, a quarter of them on the
    axes (so that phase steps of exactly +-pi and -2 pi meet np.unwrap's boundary rule), in
    leading shape (3, 40) and non-contiguous."""
    rng = np.random.default_rng(7)
    omega = np.geomspace(0.1, 10.0, 30)
    shift = rng.choice([-3.0, 0.0, 3.0], size=(3, 40, 1))  # -3, +3: mostly no crossing
    mag = np.exp(shift + np.cumsum(rng.normal(0.0, 0.7, (3, 40, 30)), axis=-1) / 3)
    mag[rng.random(mag.shape) < 0.1] = 1.0
    L = mag * np.exp(1j * rng.uniform(-np.pi, np.pi, mag.shape))
    on_axis = rng.random(mag.shape) < 0.25
    # 1, j, -1 (angle pi), -j, -1 - 0j (angle -pi)
    units = np.array([1, 1j, -1, -1j, complex(-1.0, -0.0)])
    L[on_axis] = mag[on_axis] * units[rng.integers(0, 5, np.count_nonzero(on_axis))]
    L.imag[on_axis & (L.real < 0) & (rng.random(mag.shape) < 0.5)] = -0.0
    assert {np.pi, -np.pi, np.pi / 2, 0.0} <= set(np.angle(L).ravel())
    assert np.count_nonzero(np.abs(L) == 1.0) > 100
    w, _ = _assert_same_as_reference(omega, L, which)
    assert 0 < np.count_nonzero(np.isnan(w)) < w.size
    _assert_same_as_reference(omega, np.swapaxes(np.swapaxes(L, 0, 2).copy(), 0, 2), which)
    _assert_same_as_reference(omega, L[::2, 1::3], which)  # strided views
    _assert_same_as_reference(omega[:15], L[..., 15:], which)  # offset view


def test_kernel_equals_numpy_where_the_phase_wraps_many_times():
    """A 40 s delay: the phase of ``K e^{-j omega tau} / (j omega)`` falls by 400 rad (64
    turns) over 0.1-10 rad/s in steps of up to 0.3 pi; crossing at K rad/s."""
    omega = np.geomspace(0.1, 10.0, 2000)
    K = np.array([0.3, 2.0, 7.0, 50.0])[:, None]
    L = K * np.exp(-1j * omega * 40.0) / (1j * omega)
    assert np.ptp(np.unwrap(np.angle(L[2]))) > 60 * 2 * np.pi
    for which in ("first", "last"):
        w, pm = _assert_same_as_reference(omega, L, which)
        assert_allclose(w[:3], K[:3, 0], rtol=1e-6)  # |L| = K / omega: log-log linear
        # PM = 90 deg - K tau, wrapped: the phase, linear in omega, is interpolated in
        # ln omega; over a grid step h = 0.0023 that errs by h^2/8 tau omega < 2e-4 rad.
        want = margins._wrap_deg(90.0 - np.degrees(K[:3, 0] * 40.0))
        assert_allclose(pm[:3], want, atol=0.02)
        assert np.isnan(w[3]) and np.isnan(pm[3])


def test_kernel_equals_numpy_without_crossing_and_for_one_response():
    omega = np.geomspace(0.1, 10.0, 24)
    above = 5.0 * np.exp(-0.3j * omega) / (1j * omega) ** 0.1  # |L| > 1 throughout
    L = np.stack([above, above / 50.0, above / 5.0])  # above, below, crossing
    w, _ = _assert_same_as_reference(omega, L)
    assert np.isnan(w[:2]).all() and np.isfinite(w[2])
    for row in L:  # 1-D: floats, nan with the warning where no crossing
        for which in ("first", "last"):
            w, pm = _assert_same_as_reference(omega, row, which)
            assert isinstance(w, float) and isinstance(pm, float)
    _assert_same_as_reference(omega, L[:0])  # no runs: empty arrays, no warning


def test_crossover_runs_the_compiled_kernel(monkeypatch, noisy_open_loops):
    """One call of the compiled kernel per ``crossover``, one compiled signature whatever the
    layout of ``L``: a kernel silently disabled (NUMBA_DISABLE_JIT) or bypassed fails here."""
    kernel = margins._bracket
    assert isinstance(kernel, numba.core.registry.CPUDispatcher)
    calls = []

    def counted(*args):
        calls.append(args[0].shape)
        return kernel(*args)

    monkeypatch.setattr(margins, "_bracket", counted)
    omega, L = noisy_open_loops[0]
    crossover(omega, L)
    crossover(omega, L[::3].T.copy().T, which="last")
    crossover(omega, L[0])
    assert calls == [(1000, 240), (334, 240), (1, 240)]
    assert len(kernel.signatures) == 1
