"""Fourier-coefficient identification (seed paper Sec. III) against known answers.

* Noise free, exactly periodic signals of the continuous loop (the ``periodic_loop`` fixture:
  the loop solved bin by bin): the DFT is exact, so FC must equal Eq. (3) evaluated on the
  closed-loop responses interpolated by an independent implementation (scipy) of each scheme;
  its error against the true ``Hpe``, ``Hpx`` is then the interpolation error alone.
* The discretely simulated noise-free fixture: Eq. (1) holds with the true responses to the
  pilot's discretisation error; FC differs from the analytic case by the interpolation of a
  slightly different (sampled-data) closed loop.
* A periodic white remnant (300 runs of the same fixture): every assumption behind Eqs.
  (4)-(10) holds by construction, so the analytic bias, variance and phase variance must match
  the Monte Carlo spread to within what 300 runs resolve.
* The paper's remnant on the simulated loop (300 runs, r = 0.1): how far the same equations
  hold where the simulator departs from those assumptions (the limits the module docstring of
  :mod:`identification.fourier_uncertainty` names).
* Every bad input named in the module's contract, with its message.

Figures our code once produced (maximum interpolation errors) are pinned apart, in
``tests/regression/test_fourier_regression.py``.
"""

from __future__ import annotations

import json
from collections.abc import Callable

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad
from scipy.interpolate import CubicSpline, interp1d

from agents.pilot_model import PilotModelPilot
from identification import Episode, Multisine, PilotModelParameters
from identification.fourier import (
    INTERPOLATIONS,
    ForcingFrequencyError,
    LeakageError,
    SamplingError,
    SignalError,
    SingularEquationsError,
    dft_coefficients,
    fc_identify,
    forcing_bins,
    fourier_coefficients,
    input_frequencies,
    interpolate_coefficients,
    noise_expectations,
    signal_to_noise,
)
from identification.frf import FrequencyResponseEstimate
from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET

N, DT = 8192, 0.01
T = DT * np.arange(N)
SIGNALS = ("ft", "fd", "e", "u", "x")

Loop = Callable[..., Episode]


def random_phase_forcing(seed: int) -> tuple[Multisine, Multisine]:
    rng = np.random.default_rng(seed)
    return (
        PAPER_TARGET.with_phase(rng.uniform(0, 2 * np.pi, 12)),
        PAPER_DISTURBANCE.with_phase(rng.uniform(0, 2 * np.pi, 12)),
    )


def _interpolate(scheme: str, k_src: np.ndarray, v: np.ndarray, k_dst: np.ndarray) -> np.ndarray:
    """Each scheme of :mod:`identification.fourier_interpolation`, written with scipy.

    On bins ``k`` (frequency / resolution): every scheme is linear in frequency, so the grid's
    scale does not matter, and integer bins make the ties of "nearest" exact.
    """

    def lin(y: np.ndarray) -> np.ndarray:
        return interp1d(k_src, y, kind="linear", fill_value="extrapolate")(k_dst)

    if scheme == "linear-complex":
        return lin(v)
    if scheme == "magnitude-phase":
        return lin(np.abs(v)) * np.exp(1j * lin(np.unwrap(np.angle(v))))
    if scheme == "log-magnitude-phase":
        return np.exp(lin(np.log(np.abs(v))) + 1j * lin(np.unwrap(np.angle(v))))
    if scheme == "cubic":
        return CubicSpline(k_src.astype(float), v)(k_dst)  # not-a-knot, extrapolating
    # scipy's "nearest" rounds half-way points down: ties to the lower bin, as documented.
    return interp1d(k_src, v, kind="nearest", fill_value="extrapolate")(k_dst)


def predicted_fc(params: PilotModelParameters, scheme: str) -> tuple[np.ndarray, ...]:
    """Eq. (3) on the analytic closed-loop responses, interpolated by :func:`_interpolate`.

    Independent of identification.fourier: the responses from ft (fd) to u, e, x come from
    ``PilotModelParameters.closed_loop`` and are interpolated onto the other forcing
    function's frequencies, then Eq. (3) is solved at each frequency.
    """
    wd, wt = PAPER_DISTURBANCE.omega, PAPER_TARGET.omega
    kd, kt = PAPER_DISTURBANCE.k, PAPER_TARGET.k
    cl_d, cl_t = params.closed_loop(wd), params.closed_loop(wt)

    def solve(own, other):
        (ua, ea, xa), (ub, eb, xb) = own, other
        det = eb * xa - ea * xb
        return (ub * xa - ua * xb) / det, (ea * ub - eb * ua) / det

    own_d = tuple(cl_d[s + "_fd"] for s in "uex")
    own_t = tuple(cl_t[s + "_ft"] for s in "uex")
    t_on_d = tuple(_interpolate(scheme, kt, cl_t[s + "_ft"], kd) for s in "uex")
    d_on_t = tuple(_interpolate(scheme, kd, cl_d[s + "_fd"], kt) for s in "uex")
    hpe_d, hpx_d = solve(own_d, t_on_d)
    hpe_t, hpx_t = solve(own_t, d_on_t)
    omega = np.r_[wd, wt]
    order = np.argsort(omega)
    return omega[order], np.r_[hpe_d, hpe_t][order], np.r_[hpx_d, hpx_t][order]


def median_r1(ep: Episode, est: FrequencyResponseEstimate) -> np.ndarray:
    """The disturbance SNR r1 of Eq. (10) at each input frequency, median over the runs."""
    fr = input_frequencies(ep.ft, ep.fd, ep.dt)
    c = fourier_coefficients(ep.ft, ep.fd, ep.e, ep.u, ep.x, fr)
    return np.median(signal_to_noise(c, est.Hpe, est.Hpx).r1, axis=0)


def complex_spread(h: np.ndarray) -> np.ndarray:
    """Monte Carlo std of the complex estimate over runs, ``sqrt(mean |h - mean h|^2)``."""
    return np.sqrt(np.mean(np.abs(h - h.mean(axis=0)) ** 2, axis=0))


def groups_of(ep: Episode, size: int) -> list[Episode]:
    """Consecutive groups of ``size`` runs."""
    return [
        Episode(t=ep.t, dt=ep.dt, **{s: getattr(ep, s)[i : i + size] for s in SIGNALS})
        for i in range(0, ep.n_runs, size)
    ]


@pytest.fixture(scope="module")
def exact(periodic_loop: Loop) -> Episode:
    """One noise-free, exactly periodic run of the Table 1 pilot with the Table 2 forcing."""
    return periodic_loop(PilotModelParameters(), PAPER_TARGET, PAPER_DISTURBANCE)


# ------------------------------------------------------------------------------ pieces
@pytest.mark.parametrize("r", [0.2, 1.0, 3.0, 10.0, 50.0, 150.0])
def test_e2_is_the_ring_excluded_second_moment(r: float) -> None:
    # Eq. (9) in closed form against its integral form: the mean of |w|^2 over the phase of N
    # is p / |r - p| for p = |N|^2 / S_N ~ Exp(1); the ring |p - r| < delta of probability
    # epsilon is left out. quad is accurate to ~1e-10 on these smooth pieces.
    eps = 0.01
    e1, e2 = noise_expectations(r, eps)
    delta = np.arcsinh(eps * np.exp(r) / 2)
    assert_allclose(2 * np.exp(-r) * np.sinh(delta), eps, rtol=1e-12)

    def f(p: float) -> float:
        return np.exp(-p) * p / abs(r - p)

    ref = quad(f, 0, r - delta, limit=200)[0] + quad(f, r + delta, np.inf, limit=200)[0]
    assert_allclose(e1, np.exp(-r), rtol=1e-14)
    assert_allclose(e2, ref, rtol=1e-8)


def test_e1_e2_limits_and_large_snr() -> None:
    eps = 0.01
    r = np.array([0.0, 40.0 - 1e-9, 40.0 + 1e-9, 1e3, 1e4, 1e8, 1e15, np.inf])
    e1, e2 = noise_expectations(r, eps)
    delta0 = np.arcsinh(eps / 2)
    # No signal: w = 1 with certainty, E2 = 2 cosh(delta) - 1 (the ring term only).
    assert_allclose([e1[0], e2[0]], [1.0, 2 * np.cosh(delta0) - 1], rtol=1e-14)
    # The series branch (x >= 40) joins the direct one to rounding.
    assert_allclose(e2[1], e2[2], rtol=1e-8)
    # High SNR, by hand: delta -> r + ln(eps), so the kept range is p < L = -ln(eps) (and
    # p > 2r - L, weight e^{-2r}); there p / (r - p) = (p / r)(1 + p / r + ...), hence
    # r E2 = int_0^L p e^{-p} dp + (1/r) int_0^L p^2 e^{-p} dp + O(1/r^2)
    #      = 1 - eps (1 + L) + (2 - eps (L^2 + 2 L + 2)) / r + O(6 / r^2).
    L = -np.log(eps)
    first, second = 1 - eps * (1 + L), 2 - eps * (L**2 + 2 * L + 2)
    # The O(6/r^2) term is below 1e-5 of r E2 for r >= 1e3.
    assert_allclose(r[3:6] * e2[3:6], first + second / r[3:6], rtol=1e-5)
    # At r = 1e15 the closed form cancels (1 - r e^{-delta} Ei(delta) ~ 1e-15): 6e-4 off the
    # limit, still finite and positive. (The study's SNRs stay below 1e6.)
    assert_allclose(r[6] * e2[6], first, rtol=1e-3)
    assert e1[-1] == 0.0 and e2[-1] == 0.0


@pytest.mark.parametrize("shape", [(N,), (3, N)])
def test_dft_methods_agree_with_numpy(shape: tuple[int, ...]) -> None:
    x = np.random.default_rng(0).standard_normal(shape)
    k = np.array([0, 5, 6, 211, 213, N // 2])
    ref = np.fft.rfft(x)[..., k]
    for method in ("matmul", "rfft", "auto"):
        # Both are exact up to summation rounding, ~sqrt(N) eps of the largest coefficient.
        assert_allclose(dft_coefficients(x, k, method=method), ref, atol=1e-11 * np.abs(ref).max())


def test_matmul_twiddles_are_built_once_per_bins_and_read_only() -> None:
    # Every chunk of a study transforms at the same bins: the cosines and sines are cached.
    # A second call is the first's result bit for bit, and nobody can change the cache.
    from identification.fourier import _twiddles

    x = np.random.default_rng(2).standard_normal((3, N))
    k = np.array([5, 6, 211])
    _twiddles.cache_clear()
    first = dft_coefficients(x, k, method="matmul")
    np.testing.assert_array_equal(dft_coefficients(x, k.astype(np.int32), method="matmul"), first)
    assert _twiddles.cache_info().hits == 1 and _twiddles.cache_info().misses == 1
    w = _twiddles(N, (5, 6, 211))
    assert w.shape == (N, 6) and not w.flags.writeable
    # A table above the bound (2^16 samples, 17 bins: 17 MB) is built for the call only.
    long = np.random.default_rng(3).standard_normal(2**16)
    kl = np.arange(1, 18)
    got = dft_coefficients(long, kl, method="matmul")
    assert _twiddles.cache_info().currsize == 1
    assert_allclose(got, np.fft.rfft(long)[kl], atol=1e-10 * np.abs(got).max())


def test_dft_of_a_broadcast_row_is_that_rows_for_every_run() -> None:
    # A row shared by every run (a broadcast view, as the simulated forcing functions are)
    # is transformed once; each run gets the row's coefficients (numpy's FFT: the reference).
    row = np.random.default_rng(1).standard_normal(N)
    k = np.array([5, 6, 211])
    ref = np.fft.rfft(row)[k]
    for method in ("matmul", "rfft"):
        got = dft_coefficients(np.broadcast_to(row, (4, N)), k, method=method)
        assert got.shape == (4, k.size) and got.flags.writeable
        assert_allclose(got, np.broadcast_to(ref, (4, k.size)), atol=1e-11 * np.abs(ref).max())


def test_interpolation_schemes_are_exact_on_their_own_model() -> None:
    ws = np.array([1.0, 2.0, 4.0, 7.0])
    wd = np.array([0.5, 1.5, 3.0, 8.0])  # includes extrapolation at both ends
    # Straight line in the complex plane; constant-slope magnitude and phase; power law in
    # magnitude with linear phase (log-magnitude); a cubic polynomial. Phase steps between
    # source points stay below pi, as unwrapping needs.
    line = (1 + 2j) + (0.5 - 1j) * ws
    magph = (2 + 0.3 * ws) * np.exp(1j * (0.4 - 0.5 * ws))
    logmag = np.exp(0.1 - 0.6 * ws + 1j * (2.0 - 0.8 * ws))
    cubic = (1 + 1j) * ws**3 - 2 * ws + 0.5j
    for name, v, exact in [
        ("linear-complex", line, (1 + 2j) + (0.5 - 1j) * wd),
        ("magnitude-phase", magph, (2 + 0.3 * wd) * np.exp(1j * (0.4 - 0.5 * wd))),
        ("log-magnitude-phase", logmag, np.exp(0.1 - 0.6 * wd + 1j * (2.0 - 0.8 * wd))),
        ("cubic", cubic, (1 + 1j) * wd**3 - 2 * wd + 0.5j),
        ("nearest", line, line[[0, 0, 1, 3]]),  # 1.5 ties between 1 and 2: the lower one
    ]:
        # Each scheme reproduces its own model up to rounding.
        assert_allclose(interpolate_coefficients(ws, v, wd, name), exact, rtol=1e-12, err_msg=name)


def test_detects_the_paper_bins_and_accepts_them_given(paper_runs: Episode) -> None:
    fr = input_frequencies(paper_runs.ft, paper_runs.fd, paper_runs.dt)
    # Table 2's k1 and k2 (one 81.92 s period in the window).
    assert fr.disturbance_k.tolist() == [5, 8, 11, 17, 28, 46, 59, 82, 106, 137, 178, 211]
    assert fr.target_k.tolist() == [6, 9, 13, 19, 29, 47, 61, 83, 107, 139, 179, 213]
    given = input_frequencies(
        paper_runs.ft,
        paper_runs.fd,
        paper_runs.dt,
        target_k=PAPER_TARGET,
        disturbance_k=fr.disturbance_k.tolist(),
    )
    assert given == fr
    # A window of two periods doubles the bins.
    assert forcing_bins(PAPER_TARGET, 2 * N, DT).tolist() == (2 * PAPER_TARGET.k).tolist()


# ------------------------------------------------------------------ known answers, no noise
@pytest.mark.parametrize("interpolation", INTERPOLATIONS)
def test_known_answer_equals_eq3_on_the_interpolated_closed_loop(
    periodic_loop: Loop, true_params: PilotModelParameters, interpolation: str
) -> None:
    # Random phases: FC interpolates forcing-normalised coefficients, so the result does not
    # depend on them. The DFT of these exactly periodic signals is exact, so FC must match the
    # independent Eq. (3) prediction to rounding (1e-9 of |H|).
    ep = periodic_loop(true_params, *random_phase_forcing(1))
    est = fc_identify(ep, interpolation=interpolation)
    omega, hpe, hpx = predicted_fc(true_params, interpolation)
    assert_allclose(est.omega, omega, rtol=1e-14)
    assert_allclose(est.Hpe, hpe, rtol=1e-9)
    assert_allclose(est.Hpx, hpx, rtol=1e-9)
    # No remnant: the estimated noise is rounding only, the analytic spread ~1e-8 of |H|.
    assert np.all(est.std_mag_Hpe < 1e-6 * np.abs(est.Hpe))
    assert np.all(est.std_mag_Hpx < 1e-6 * np.abs(est.Hpx))


def test_noise_free_simulation(
    periodic_loop: Loop, noise_free_episode: Episode, true_params: PilotModelParameters
) -> None:
    ep = noise_free_episode
    fr = input_frequencies(ep.ft, ep.fd, ep.dt)
    c = fourier_coefficients(ep.ft, ep.fd, ep.e, ep.u, ep.x, fr)
    # Eq. (1) with the true discrete pilot holds to the FOH image error of its Hpx path
    # (1.5e-3 at 16 rad/s); with the continuous responses, to the pilot's discretisation
    # error (omega dt)^2 / 12 = 0.22 % at 16.3 rad/s. Bound: 0.25 %.
    hpe_d, hpx_d = PilotModelPilot(true_params).frf(fr.omega)
    for hpe, hpx in ((hpe_d, hpx_d), (true_params.Hpe(fr.omega), true_params.Hpx(fr.omega))):
        residual = np.abs(c.u - (hpe * c.e - hpx * c.x)) / np.abs(c.u)
        assert np.all(residual < 2.5e-3)
    # FC on the simulation: its error is the interpolation error of the sampled-data loop,
    # whose closed-loop responses differ from the continuous ones by up to 9 % near
    # 4.5 rad/s (the loop's sample delays near its resonance), so the interpolation error
    # shifts by up to 2.1 % (Hpe) and 3.1 % (Hpx) against the analytic case; bound 2.5 %, 3.5 %.
    sim = fc_identify(ep)
    analytic = fc_identify(periodic_loop(true_params, ep.target, ep.disturbance))
    assert np.all(np.abs(sim.Hpe / analytic.Hpe - 1) < 0.025)
    assert np.all(np.abs(sim.Hpx / analytic.Hpx - 1) < 0.035)


def test_two_periods_give_the_same_estimate(
    periodic_loop: Loop, true_params: PilotModelParameters
) -> None:
    one = fc_identify(periodic_loop(true_params, PAPER_TARGET, PAPER_DISTURBANCE))
    two = fc_identify(periodic_loop(true_params, PAPER_TARGET, PAPER_DISTURBANCE, n=2 * N))
    assert two.settings["target_k"] == (2 * PAPER_TARGET.k).tolist()
    # Same frequencies and the same exact coefficients up to rounding.
    assert_allclose(two.omega, one.omega, rtol=1e-14)
    assert_allclose(two.Hpe, one.Hpe, rtol=1e-9)
    assert_allclose(two.Hpx, one.Hpx, rtol=1e-9)


# --------------------------------------------------------------------- result structure
def test_per_run_estimates_equal_single_run_calls(paper_runs: Episode) -> None:
    ep = Episode(
        t=paper_runs.t, dt=paper_runs.dt, **{s: getattr(paper_runs, s)[:4] for s in SIGNALS}
    )
    est = fc_identify(ep)
    assert est.Hpe.shape == est.std_mag_Hpx.shape == est.bias_Hpe.shape == (4, 24)
    assert np.all(np.diff(est.omega) > 0)
    for i in range(4):
        one = fc_identify(ep.run(i))
        assert one.Hpe.shape == (24,)
        # The vectorised and the one-run path compute the same numbers (BLAS rounding).
        for name in ("Hpe", "Hpx", "std_mag_Hpe", "std_mag_Hpx", "std_phase_Hpe", "bias_Hpx"):
            assert_allclose(getattr(est, name)[i], getattr(one, name), rtol=1e-10, err_msg=name)
    settings = json.loads(json.dumps(est.settings))
    assert settings["interpolation"] == "linear-complex" and settings["epsilon"] == 0.01
    assert settings["disturbance_k"][0] == 5 and est.method == "fc"
    # "circular" is defined as half of Eqs. (5), (7): the std falls by sqrt 2 exactly.
    circ = fc_identify(ep, magnitude_variance="circular")
    assert_allclose(circ.std_mag_Hpe, est.std_mag_Hpe / np.sqrt(2), rtol=1e-14)
    # The phase spread is circular (Eq. 11 to first order in 1/k, k = |H|^2 / (2 std^2)):
    # where k >= 10 it falls by sqrt 2 to within 1 / (8k) = 1.25 % (series of -2 ln R); bound 2 %.
    k = np.abs(est.Hpe) ** 2 / (2 * est.std_mag_Hpe**2)
    high = k >= 10
    assert high.sum() >= 20
    assert_allclose(circ.std_phase_Hpe[high], est.std_phase_Hpe[high] / np.sqrt(2), rtol=2e-2)


# -------------------------------------------------- a periodic remnant: Eqs. (4)-(11) exactly
# Remnant level: r1 runs from about 0.7 at 0.38 rad/s to 1100 at 16 rad/s, the paper's range
# shifted up a decade (its r = 0.1 gives 0.3-5000 on the simulated loop).
REMNANT_STD = 0.12
MC_RUNS = 300


@pytest.fixture(scope="module")
def periodic_mc(periodic_loop: Loop, true_params: PilotModelParameters) -> dict:
    """300 runs with a periodic white remnant, their FC estimates and where theory applies.

    ``reliable``: r1 >= 10 (E1 < 5e-5, E2 ~ 1/r1: the high-SNR regime of Sec. III.B) and
    omega >= 1 rad/s (below it |1 + Hc (Hpe + Hpx)| changes by a factor ~2 across the
    neighbour bins, which Eq. (10) takes as constant).
    """
    ep = periodic_loop(
        true_params, PAPER_TARGET, PAPER_DISTURBANCE, runs=MC_RUNS, remnant_std=REMNANT_STD, seed=3
    )
    est = fc_identify(ep)
    noise_free = fc_identify(periodic_loop(true_params, PAPER_TARGET, PAPER_DISTURBANCE))
    reliable = (median_r1(ep, est) >= 10) & (est.omega >= 1.0)
    return {"episode": ep, "est": est, "noise_free": noise_free, "reliable": reliable}


# Standard errors that set the windows below (300 runs, Gaussian remnant):
# * the MC std of a complex estimate: sqrt(1 / (4 runs)) = 2.9 %;
# * the run mean of the analytic std: each run's std rests on the remnant power of 4
#   neighbour bins (chi-square, 8 degrees of freedom, 25 % spread), 1.5 % over 300 runs;
# * seen over seeds 1-8 of this fixture (288 values each): analytic/MC complex std 0.99 with
#   a spread of 4.7 % per frequency (the estimated |G| and |1 + Hc(Hpe + Hpx)| in Eqs. 5, 7,
#   10 add to the two above), the magnitude share 0.49 +- 0.03, the phase ratio 0.99 +- 5.6 %.


def test_eqs_5_and_7_are_the_variance_of_the_complex_estimate(periodic_mc: dict) -> None:
    """Eqs. (5), (7) against the spread of 300 per-run estimates, where their derivation holds.

    Expected: analytic / MC std of the complex estimate = 1, less 3 % (Jensen: the mean of
    sqrt of an 8-degree chi-square over 8 is 0.969) and less 2.8 % from Eq. (9)'s epsilon cut
    (E2 ~ 0.944 / r1), plus O(1/r1) from using the noisy estimates in |G|^2: 0.94-1.02.
    A wrong reading (Eqs. 5, 7 as the variance of |H|, or twice it) would put the ratio at
    0.71 or 1.41.
    """
    est, reliable = periodic_mc["est"], periodic_mc["reliable"]
    assert reliable.sum() >= 16  # 1.3 rad/s and up
    for name in ("Hpe", "Hpx"):
        h = getattr(est, name)
        ratio = getattr(est, "std_mag_" + name).mean(axis=0) / complex_spread(h)
        split = np.abs(h).var(axis=0) / complex_spread(h) ** 2
        print(f"{name}: analytic/MC complex std {np.round(ratio[reliable], 3).tolist()}")
        # Per frequency: 0.94-1.02 widened by 3.5 times the 4.7 % spread.
        assert np.all((ratio[reliable] > 0.83) & (ratio[reliable] < 1.15))
        # The median over the ~18 frequencies: its spread is 1.25 x 4.7 % / sqrt(18) = 1.4 %.
        assert 0.94 < np.median(ratio[reliable]) < 1.04
        # A circular error (the remnant's phase is uniform): the magnitude carries half the
        # complex variance; the share's standard error over 300 runs is 0.5 sqrt(2/300) = 4 %
        # absolute, 3.5 of them give 0.36-0.64.
        assert np.all((split[reliable] > 0.36) & (split[reliable] < 0.64))


def test_eq_11_phase_std(periodic_mc: dict) -> None:
    """Eq. (11) with the circular reading: the phase std is sqrt(Var / 2) / |H| [rad]."""
    ep, noise_free, reliable = (
        periodic_mc["episode"],
        periodic_mc["noise_free"],
        periodic_mc["reliable"],
    )
    circ = fc_identify(ep, magnitude_variance="circular")
    for name in ("Hpe", "Hpx"):
        # Phase error about the noise-free estimate [deg] (the interpolation error is the same
        # in every run).
        phase = np.degrees(np.angle(getattr(circ, name) / getattr(noise_free, name)))
        # The phase std is NaN in runs whose estimate is within its own spread (k < 1, flagged
        # low_snr): for Hpx, whose |Hpx| is small against the 1/Hc term of Eq. (7), up to 6 %
        # of the runs at these frequencies (median k 5-14). The mean is over the others.
        std_phase = getattr(circ, "std_phase_" + name)
        assert np.all(np.isnan(std_phase[:, reliable]).mean(axis=0) < 0.1)
        assert np.array_equal(np.isnan(std_phase), circ.flags["low_snr"] & np.isnan(std_phase))
        ratio = np.nanmean(std_phase, axis=0) / phase.std(axis=0, ddof=1)
        print(f"{name}: analytic/MC phase std {np.round(ratio[reliable], 3).tolist()}")
        # Expected 1 as for the complex std; per frequency 1 +- 5 x 5.6 % (the phase of
        # 1 / (Fd + N) has heavier tails than a normal's, seen up to 4.4 spreads), the median
        # 1 +- 3.5 x 1.25 x 5.6 % / sqrt(18) plus the 2 % offset of the complex std. Eq. (11)
        # with the paper's reading would give 1.41.
        assert np.all((ratio[reliable] > 0.72) & (ratio[reliable] < 1.28))
        assert 0.92 < np.median(ratio[reliable]) < 1.06


def test_eqs_4_and_6_bias(periodic_mc: dict) -> None:
    """The Monte Carlo bias of the mean of 300 runs equals Eqs. (4), (6) to its standard error.

    With a periodic remnant the estimate is ``H - G w + q (1 - w)`` exactly (the error model
    of :mod:`identification.fourier_uncertainty`), whose mean is ``-G E1``: the run mean minus
    the noise-free estimate (which carries the same interpolation error) must differ from the
    analytic bias by the mean's sampling error only, ``std / sqrt(300)``; for a complex normal
    mean |z| exceeds 3.5 of it with probability e^{-12.25} = 5e-6.
    """
    est, noise_free, reliable = (
        periodic_mc["est"],
        periodic_mc["noise_free"],
        periodic_mc["reliable"],
    )
    for name in ("Hpe", "Hpx"):
        h = getattr(est, name)
        mc_bias = h.mean(axis=0) - getattr(noise_free, name)
        z = np.abs(mc_bias - getattr(est, "bias_" + name).mean(axis=0)) / (
            complex_spread(h) / np.sqrt(MC_RUNS)
        )
        print(f"{name}: |MC - analytic bias| / standard error {np.round(z[reliable], 2).tolist()}")
        assert np.all(z[reliable] < 3.5)


def test_averaging_divides_the_variance_by_the_runs(periodic_mc: dict) -> None:
    """Sec. III.D: averaging R runs in the time domain divides the remnant power by R.

    30 averages of 10 runs each: their analytic std, and their Monte Carlo error about the
    noise-free estimate, against single runs'.
    """
    ep, est = periodic_mc["episode"], periodic_mc["est"]
    noise_free, reliable = periodic_mc["noise_free"], periodic_mc["reliable"]
    groups = [fc_identify(g, average=True) for g in groups_of(ep, 10)]
    assert groups[0].Hpe.shape == (24,) and groups[0].settings["average"] is True
    for name in ("Hpe", "Hpx"):
        single_std = getattr(est, "std_mag_" + name).mean(axis=0)
        group_std = np.mean([getattr(g, "std_mag_" + name) for g in groups], axis=0)
        ratio = group_std * np.sqrt(10) / single_std
        # Expected 1 less O(1/r1) (E2's 1.7 / r1^2 term shrinks with the SNR): 0.93-1.0.
        # Spread: 30 averages of 25 %-noisy stds, 4.6 %; 3.5 of it: 0.77-1.16. (Seen over
        # seeds 1-8: 0.98 +- 4.1 %.)
        assert np.all((ratio[reliable] > 0.77) & (ratio[reliable] < 1.16))
        h0 = getattr(noise_free, name)
        rms_avg = np.sqrt(np.mean(np.abs([getattr(g, name) - h0 for g in groups]) ** 2, axis=0))
        rms_single = np.sqrt(np.mean(np.abs(getattr(est, name) - h0) ** 2, axis=0))
        # Expected 1 / sqrt(10) = 0.316; the RMS of 30 complex errors is known to 9 %, that of
        # 300 to 3 %: 0.316 +- 3.5 x 9.6 %.
        assert np.all((rms_avg / rms_single)[reliable] > 0.21)
        assert np.all((rms_avg / rms_single)[reliable] < 0.42)


# ---------------------------------------------------- the paper's remnant, simulated loop
@pytest.fixture(scope="module")
def paper_fc(paper_runs: Episode, noise_free_episode: Episode) -> dict:
    est = fc_identify(paper_runs)
    return {
        "est": est,
        "noise_free": fc_identify(noise_free_episode),
        "r1": median_r1(paper_runs, est),
    }


def test_analytic_std_on_the_simulated_loop(paper_fc: dict) -> None:
    """Eqs. (5), (7) on the simulated loop (r = 0.1, 300 runs), where the simulator departs
    from the derivation's assumptions; the formula itself is checked on the periodic loop.

    * r1 >= 10 below 10 rad/s: analytic / MC complex std 0.73-1.26 for seeds 1-3 (0.94-1.02
      on the periodic loop). The remnant is not periodic in the window: its leakage adds
      noise to X that the equations ignore (ratios below 1, growing towards 10 rad/s). The
      ratios above 1 (2-5 rad/s) are not explained here; a likely cause, not verified, is the
      per-run scaling of the remnant to r = 0.1, which spreads the runs less than a free
      Gaussian remnant would. Bound 0.65-1.4.
    * 10-14 rad/s: that leakage dominates X's noise (x - Hc u is >90 % of it); the MC spread
      exceeds the equations by up to 1/0.47: 0.47-0.86 for seeds 1-3. Bound 0.4-1: unmodelled
      noise can only make the analytic std too small.
    * r1 < 10 and below 1 rad/s: heavy tails (no finite variance; Eq. 9 exists only through its
      epsilon cut) and Eq. (10)'s constant |1 + Hc (Hpe + Hpx)| across the neighbour bins:
      ratios 0.05-1.5, printed, not asserted.
    """
    est, r1 = paper_fc["est"], paper_fc["r1"]
    omega = est.omega
    reliable = (r1 >= 10) & (omega < 10)
    leaking = (omega > 10) & (omega < 14)
    assert reliable.sum() >= 8 and leaking.sum() == 4
    for name in ("Hpe", "Hpx"):
        h = getattr(est, name)
        ratio = getattr(est, "std_mag_" + name).mean(axis=0) / complex_spread(h)
        print(f"{name}: analytic/MC complex std per frequency {np.round(ratio, 2).tolist()}")
        assert np.all((ratio[reliable] > 0.65) & (ratio[reliable] < 1.4))
        assert np.all((ratio[leaking] > 0.4) & (ratio[leaking] < 1.0))


def test_bias_on_the_simulated_loop(paper_fc: dict, paper_runs: Episode) -> None:
    est, noise_free, r1 = paper_fc["est"], paper_fc["noise_free"], paper_fc["r1"]
    high = r1 >= 5  # the paper's "high SNR"
    for name in ("Hpe", "Hpx"):
        bias = np.abs(getattr(est, "bias_" + name).mean(axis=0))
        std = getattr(est, "std_mag_" + name).mean(axis=0)
        # Eqs. (4), (6): |bias| / std = E1 / sqrt(E2) ~ sqrt(r1) e^{-r1}, at most 0.015 for
        # r1 >= 5; averaged over runs E1 is larger because each run's r1 rests on 4 neighbour
        # bins: E[exp(-r1 8 / chi2_8)] sqrt(r1) = 0.037 at r1 = 5 (seen: 0.034). Bound 0.08.
        assert np.all(bias[high] < 0.08 * std[high])
        # The paper's Fig. 10 claim: the MC bias (run mean minus the noise-free estimate, which
        # removes the interpolation error) lies inside the 99 % confidence interval of one
        # estimate, 2.58 MC standard deviations, also at low frequencies where it exceeds the
        # analytic bias (at most 1.1 of them for seeds 1-6).
        h = getattr(est, name)
        mc_bias = np.abs(h.mean(axis=0) - getattr(noise_free, name))
        assert np.all(mc_bias < 2.58 * complex_spread(h))


def test_averaging_on_the_simulated_loop(paper_runs: Episode, paper_fc: dict) -> None:
    single, r1 = paper_fc["est"], paper_fc["r1"]
    averaged = fc_identify(paper_runs, average=True)
    assert averaged.Hpe.shape == (24,) and averaged.settings["average"] is True
    assert averaged.settings["runs"] == 300
    for name in ("Hpe", "Hpx"):
        ratio = getattr(averaged, "std_mag_" + name) / getattr(single, "std_mag_" + name).mean(0)
        # Averaging 300 runs divides the remnant power by 300: the std falls by sqrt(300)
        # = 17 where r1 >= 5. One averaged run's std rests on 4 neighbour bins (sqrt of an
        # 8-degree chi-square over 8: below 1.94 with probability 0.9998), so the ratio stays
        # below 1.94 / 17.3 = 0.11; bound 0.15.
        assert np.all(ratio[r1 >= 5] < 0.15)


# ----------------------------------------------------------------------------- bad input
def _episode(exact: Episode, **change: np.ndarray) -> Episode:
    """The exact periodic episode of the Table 1 pilot with some signals replaced."""
    sig = {s: getattr(exact, s) for s in SIGNALS}
    sig.update(change)
    n = sig["u"].shape[-1]
    return Episode(t=DT * np.arange(n), dt=DT, **sig)


def test_nan_and_inf_in_raw_arrays(exact: Episode) -> None:
    ep = _episode(exact)
    ft = ep.ft.copy()
    ft[10] = np.nan
    with pytest.raises(SignalError, match=r"signal 'ft' contains 1 NaN or infinite values"):
        input_frequencies(ft, ep.fd, DT)
    fr = input_frequencies(ep.ft, ep.fd, DT)
    u = ep.u.copy()
    u[3] = np.inf
    with pytest.raises(SignalError, match=r"signal 'u' contains 1 NaN or infinite"):
        fourier_coefficients(ep.ft, ep.fd, ep.e, u, ep.x, fr)


def test_mismatched_lengths_in_raw_arrays(exact: Episode) -> None:
    ep = _episode(exact)
    with pytest.raises(SignalError, match=r"same shape; got .*'ft': \(8192,\).*'fd': \(8000,\)"):
        input_frequencies(ep.ft, ep.fd[:8000], DT)
    fr = input_frequencies(ep.ft, ep.fd, DT)
    with pytest.raises(SignalError, match=r"same shape"):
        fourier_coefficients(ep.ft, ep.fd, ep.e, ep.u[:-1], ep.x, fr)
    two = forcing_bins(PAPER_TARGET, 2 * N, DT)
    fr2 = input_frequencies(
        np.tile(ep.ft, 2),
        np.tile(ep.fd, 2),
        DT,
        target_k=two,
        disturbance_k=2 * PAPER_DISTURBANCE.k,
    )
    with pytest.raises(SignalError, match=r"8192 samples but .* found for 16384; they must match"):
        fourier_coefficients(ep.ft, ep.fd, ep.e, ep.u, ep.x, fr2)


@pytest.mark.parametrize("name", ["ft", "fd", "u", "x", "e"])
def test_constant_signal(exact: Episode, name: str) -> None:
    with pytest.raises(SignalError, match=rf"signal '{name}' is constant"):
        fc_identify(_episode(exact, **{name: np.full(N, 0.1)}))


def test_no_detectable_forcing_frequencies(exact: Episode) -> None:
    noise = np.random.default_rng(0).standard_normal(N)
    with pytest.raises(ForcingFrequencyError, match=r"no detectable forcing frequencies in ft"):
        fc_identify(_episode(exact, ft=noise))


def test_overlapping_frequencies(exact: Episode) -> None:
    ep = _episode(exact)
    fd = ep.fd + 0.01 * np.sin(PAPER_TARGET.omega[0] * T)  # a disturbance line on target bin 6
    with pytest.raises(
        ForcingFrequencyError, match=r"overlap at bin\(s\) \[6\] \(\[0\.4602\] rad/s\)"
    ):
        fc_identify(_episode(exact, fd=fd))


@pytest.mark.parametrize("n", [8191, 8000, 4096])
def test_window_not_an_integer_number_of_periods(paper_runs: Episode, n: int) -> None:
    ep = paper_runs.run(0)
    cut = Episode(t=ep.t[:n], dt=ep.dt, **{s: getattr(ep, s)[:n] for s in SIGNALS})
    # The message describes the user's window (samples, dt, seconds), not the paper's.
    with pytest.raises(
        LeakageError, match=rf"window of {n} samples of 0\.01 s \({n * DT:.6g} s\) is not an"
    ) as info:
        fc_identify(cut)
    assert "8192" not in str(info.value) and "81.92" not in str(info.value)
    # Given as a Multisine, the window length is checked against its period directly.
    with pytest.raises(
        LeakageError, match=r"not an integer number of forcing periods \(81\.92 s\)"
    ):
        fc_identify(cut, target_k=PAPER_TARGET)


def test_sampling_too_slow(exact: Episode) -> None:
    # dt = 0.32 s: Nyquist pi/dt = 9.8 rad/s lies below the highest input, 16.3 rad/s.
    with pytest.raises(
        SamplingError, match=r"sampling too slow: the highest input frequency 16\.34"
    ):
        forcing_bins(PAPER_TARGET, 256, 0.32)
    ep = _episode(exact)
    with pytest.raises(SamplingError, match=r"bin 4096 .* at or above the Nyquist bin"):
        fc_identify(ep, target_k=[*PAPER_TARGET.k.tolist(), 4096])
    nyquist = ep.ft + 0.01 * np.cos(np.pi * np.arange(N))
    with pytest.raises(SamplingError, match=r"ft has power at the Nyquist bin \(314\.2 rad/s\)"):
        fc_identify(_episode(exact, ft=nyquist))


def test_singular_equations(exact: Episode) -> None:
    ep = _episode(exact)
    # e = 2 x at every frequency makes the two rows of Eq. (2) proportional.
    with pytest.raises(SingularEquationsError, match=r"singular at \[0\.3835, .*determinant"):
        fc_identify(_episode(exact, e=2 * ep.x))


def test_given_bins_must_match_the_recorded_forcing(exact: Episode) -> None:
    ep = _episode(exact)
    with pytest.raises(
        ForcingFrequencyError, match=r"ft has no forcing line at the given bin\(s\) \[7\]"
    ):
        fc_identify(ep, target_k=[6, 7, 9])
    with pytest.raises(
        ForcingFrequencyError, match=r"lines at bin\(s\) \[213\] that are not among"
    ):
        fc_identify(ep, target_k=PAPER_TARGET.k[:-1])
    with pytest.raises(ForcingFrequencyError, match=r"positive integers; got \[6\.5\]"):
        fc_identify(ep, target_k=[6.5])


def test_bad_settings(exact: Episode) -> None:
    ep = _episode(exact)
    with pytest.raises(ValueError, match=r"interpolation must be one of .*; got 'spline'"):
        fc_identify(ep, interpolation="spline")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"epsilon must be a probability in \(0, 1\); got 0"):
        fc_identify(ep, epsilon=0)
    with pytest.raises(ValueError, match=r"neighbours must be a positive integer; got 0"):
        fc_identify(ep, neighbours=0)
    one = Multisine([6], [0.05], period=N * DT)
    single = _episode(exact, ft=one(T))
    with pytest.raises(ForcingFrequencyError, match=r"needs at least 2 target frequencies; got 1"):
        fc_identify(single)
    assert fc_identify(single, interpolation="nearest").omega.size == 13


def test_average_needs_identical_forcing(exact: Episode) -> None:
    ep = _episode(exact)
    stacked = {s: np.stack([getattr(ep, s)] * 2) for s in SIGNALS}
    stacked["ft"] = np.stack([ep.ft, 1.1 * ep.ft])
    two = Episode(t=ep.t, dt=DT, **stacked)
    with pytest.raises(ForcingFrequencyError, match=r"average=True needs the same ft in every run"):
        fc_identify(two, average=True)
    # Identified separately, each run normalises by its own forcing: both runs are exact.
    est = fc_identify(two)
    assert_allclose(est.Hpe[0], est.Hpe[1], rtol=1e-9)
