"""Fourier-coefficient identification (seed paper Sec. III) against known answers.

* Noise free, exactly periodic signals built from the analytic closed loop: the DFT is exact,
  so FC must equal Eq. (3) evaluated on the interpolated analytic closed-loop responses, and
  its only error against the true ``Hpe``, ``Hpx`` is the interpolation error, whose size the
  module docstring of :mod:`identification.fourier` quantifies.
* The discretely simulated noise-free fixture: Eq. (1) holds with the true responses to the
  pilot's discretisation error; FC differs from the analytic case by the interpolation of a
  slightly different (sampled-data) closed loop.
* The paper's remnant (300 runs, r = 0.1): analytic standard deviations (Eqs. 5, 7, 11) and
  bias (Eqs. 4, 6) against the Monte Carlo spread of the per-run estimates.
* Every bad input named in the module's contract, with its message.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad
from scipy.interpolate import interp1d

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
from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET

N, DT = 8192, 0.01
T = DT * np.arange(N)

#: Maximum relative error of FC on exact periodic signals of the analytic loop, by
#: interpolation scheme: (Hpe, Hpx). The same figures are in the module docstring.
INTERPOLATION_ERROR = {
    "linear-complex": (0.2414, 0.4149),
    "magnitude-phase": (0.0797, 0.2103),
    "log-magnitude-phase": (0.0326, 0.0893),
    "nearest": (0.2544, 0.4594),
    "cubic": (0.1841, 0.3919),
}


def periodic_episode(
    params: PilotModelParameters,
    target: Multisine = PAPER_TARGET,
    disturbance: Multisine = PAPER_DISTURBANCE,
    n: int = N,
) -> Episode:
    """Noise-free signals of the continuous loop in its periodic steady state, sample-exact.

    Every signal is a sum of sines with the amplitudes and phases of the analytic closed loop
    (``PilotModelParameters.closed_loop``) at the forcing frequencies, so its DFT over a
    whole number of periods is exactly the closed-loop response times the forcing coefficient.
    """
    t = DT * np.arange(n)
    cl_t, cl_d = params.closed_loop(target.omega), params.closed_loop(disturbance.omega)

    def sines(ms: Multisine, h: np.ndarray) -> np.ndarray:
        return np.sin(np.outer(t, ms.omega) + ms.phase + np.angle(h)) @ (ms.amplitude * np.abs(h))

    sig = {s: sines(target, cl_t[s + "_ft"]) + sines(disturbance, cl_d[s + "_fd"]) for s in "eux"}
    return Episode(t=t, dt=DT, ft=target(t), fd=disturbance(t), target=target, **sig)


def random_phase_forcing(seed: int) -> tuple[Multisine, Multisine]:
    rng = np.random.default_rng(seed)
    return (
        PAPER_TARGET.with_phase(rng.uniform(0, 2 * np.pi, 12)),
        PAPER_DISTURBANCE.with_phase(rng.uniform(0, 2 * np.pi, 12)),
    )


def predicted_fc(params: PilotModelParameters) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (3) on the analytic closed-loop responses, interpolated with scipy's interp1d.

    Independent of identification.fourier: linear interpolation (and extrapolation) of the
    real and imaginary parts of the closed-loop responses from ft (fd) to u, e, x.
    """
    wd, wt = PAPER_DISTURBANCE.omega, PAPER_TARGET.omega
    cl_d, cl_t = params.closed_loop(wd), params.closed_loop(wt)

    def lin(x_src: np.ndarray, v: np.ndarray, x_dst: np.ndarray) -> np.ndarray:
        return interp1d(x_src, v, kind="linear", fill_value="extrapolate")(x_dst)

    def solve(own, other):
        (ua, ea, xa), (ub, eb, xb) = own, other
        det = eb * xa - ea * xb
        return (ub * xa - ua * xb) / det, (ea * ub - eb * ua) / det

    own_d = tuple(cl_d[s + "_fd"] for s in "uex")
    own_t = tuple(cl_t[s + "_ft"] for s in "uex")
    hpe_d, hpx_d = solve(own_d, tuple(lin(wt, cl_t[s + "_ft"], wd) for s in "uex"))
    hpe_t, hpx_t = solve(own_t, tuple(lin(wd, cl_d[s + "_fd"], wt) for s in "uex"))
    omega = np.r_[wd, wt]
    order = np.argsort(omega)
    return omega[order], np.r_[hpe_d, hpe_t][order], np.r_[hpx_d, hpx_t][order]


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
    r = np.array([0.0, 40.0 - 1e-9, 40.0 + 1e-9, 1e3, 1e8, 1e15, np.inf])
    e1, e2 = noise_expectations(r)
    delta0 = np.arcsinh(0.005)
    # No signal: w = 1 with certainty, E2 = 2 cosh(delta) - 1 (the ring term only).
    assert_allclose([e1[0], e2[0]], [1.0, 2 * np.cosh(delta0) - 1], rtol=1e-14)
    # The series branch (x >= 40) joins the direct one to rounding.
    assert_allclose(e2[1], e2[2], rtol=1e-8)
    # High SNR: E2 ~ 1/r (times 1 - O(epsilon)), finite for any r; no noise gives zeros.
    assert np.all(np.isfinite(e2))
    assert_allclose(r[3:6] * e2[3:6], 0.944, rtol=0.01)
    assert e1[-1] == 0.0 and e2[-1] == 0.0


@pytest.mark.parametrize("shape", [(N,), (3, N)])
def test_dft_methods_agree_with_numpy(shape: tuple[int, ...]) -> None:
    x = np.random.default_rng(0).standard_normal(shape)
    k = np.array([0, 5, 6, 211, 213, N // 2])
    ref = np.fft.rfft(x)[..., k]
    for method in ("matmul", "rfft", "auto"):
        # Both are exact up to summation rounding, ~sqrt(N) eps of the largest coefficient.
        assert_allclose(dft_coefficients(x, k, method=method), ref, atol=1e-11 * np.abs(ref).max())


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
def test_known_answer_equals_eq3_on_the_interpolated_closed_loop(true_params) -> None:
    # Random phases: FC interpolates forcing-normalised coefficients, so the result does not
    # depend on them. The DFT of these sample-exact periodic signals is exact, so FC must
    # match the independent Eq. (3) prediction to rounding (1e-9 of |H|).
    ep = periodic_episode(true_params, *random_phase_forcing(1))
    est = fc_identify(ep)
    omega, hpe, hpx = predicted_fc(true_params)
    assert_allclose(est.omega, omega, rtol=1e-14)
    assert_allclose(est.Hpe, hpe, rtol=1e-9)
    assert_allclose(est.Hpx, hpx, rtol=1e-9)
    # No remnant: the estimated noise is rounding only, the analytic spread ~1e-8 of |H|.
    assert np.all(est.std_mag_Hpe < 1e-6 * np.abs(est.Hpe))
    assert np.all(est.std_mag_Hpx < 1e-6 * np.abs(est.Hpx))


@pytest.mark.parametrize("interpolation", INTERPOLATIONS)
def test_interpolation_error_is_the_quantified_figure(true_params, interpolation: str) -> None:
    ep = periodic_episode(true_params, *random_phase_forcing(2))
    est = fc_identify(ep, interpolation=interpolation)
    err_pe = np.abs(est.Hpe / true_params.Hpe(est.omega) - 1)
    err_px = np.abs(est.Hpx / true_params.Hpx(est.omega) - 1)
    print(
        f"{interpolation}: max |Hpe_hat/Hpe - 1| = {err_pe.max():.4f} at "
        f"{est.omega[err_pe.argmax()]:.3f} rad/s, max |Hpx_hat/Hpx - 1| = {err_px.max():.4f} at "
        f"{est.omega[err_px.argmax()]:.3f} rad/s"
    )
    # The figures are rounded to 1e-4; the error itself is deterministic.
    assert_allclose([err_pe.max(), err_px.max()], INTERPOLATION_ERROR[interpolation], atol=1e-4)


def test_noise_free_simulation(noise_free_episode: Episode, true_params) -> None:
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
    analytic = fc_identify(periodic_episode(true_params, ep.target, ep.disturbance))
    assert np.all(np.abs(sim.Hpe / analytic.Hpe - 1) < 0.025)
    assert np.all(np.abs(sim.Hpx / analytic.Hpx - 1) < 0.035)
    err_pe = np.abs(sim.Hpe / true_params.Hpe(sim.omega) - 1).max()
    err_px = np.abs(sim.Hpx / true_params.Hpx(sim.omega) - 1).max()
    print(f"noise-free simulation, linear-complex: max errors Hpe {err_pe:.4f}, Hpx {err_px:.4f}")
    # 0.5 % margin: the figure depends on the simulator's sampled-data loop, not on FC.
    assert_allclose([err_pe, err_px], [0.2513, 0.4317], atol=5e-3)


def test_two_periods_give_the_same_estimate(true_params) -> None:
    one = fc_identify(periodic_episode(true_params))
    two = fc_identify(periodic_episode(true_params, n=2 * N))
    assert two.settings["target_k"] == (2 * PAPER_TARGET.k).tolist()
    # Same frequencies and the same exact coefficients up to rounding.
    assert_allclose(two.omega, one.omega, rtol=1e-14)
    assert_allclose(two.Hpe, one.Hpe, rtol=1e-9)
    assert_allclose(two.Hpx, one.Hpx, rtol=1e-9)


# --------------------------------------------------------------------- result structure
def test_per_run_estimates_equal_single_run_calls(paper_runs: Episode) -> None:
    ep = Episode(
        t=paper_runs.t,
        dt=paper_runs.dt,
        **{s: getattr(paper_runs, s)[:4] for s in "ft fd e u x".split()},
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
    circ = fc_identify(ep, magnitude_variance="circular")
    assert_allclose(circ.std_mag_Hpe, est.std_mag_Hpe / np.sqrt(2), rtol=1e-14)
    assert_allclose(circ.std_phase_Hpx, est.std_phase_Hpx / np.sqrt(2), rtol=1e-14)


# ------------------------------------------------------------------- the paper's remnant
@pytest.fixture(scope="module")
def paper_fc(paper_runs: Episode, noise_free_episode: Episode):
    return fc_identify(paper_runs), fc_identify(noise_free_episode)


def test_analytic_std_against_monte_carlo(paper_runs: Episode, paper_fc) -> None:
    """Eqs. (5), (7) against the spread of 300 per-run estimates.

    Ratio of the mean analytic std of |H| (paper reading of Eqs. 5, 7) to the Monte Carlo std
    of |H_hat| over the 24 frequencies, neighbours = 2, seen for seeds 1-6 of paper_runs:

    * all frequencies: Hpe 0.22-1.88, Hpx 0.23-2.04;
    * where the disturbance SNR r1 >= 5 (1.46 rad/s and up, where the paper says E1, E2 become
      small): Hpe 0.56-1.70, Hpx 0.56-1.96;
    * the same analytic std against the MC std of the complex estimate: 0.49-1.32, median
      0.85-0.94; the magnitude carries 0.29-0.83 of the complex variance.

    Why they differ: Eqs. (5), (7) are the variance of the complex estimate, which splits
    about evenly into magnitude and phase (hence ratios near sqrt 2 for |H|); at 10.5-13.7
    rad/s the remnant's non-periodicity leaks into X (x - Hc u is >90 % of X's noise there),
    which the equations ignore (complex ratio ~0.55); below 1 rad/s r1 < 1, the estimator has
    heavy tails (no finite variance; Eq. 9's epsilon cut) and Eq. (10) misjudges the noise
    because |1 + Hc (Hpe + Hpx)| falls as omega^-2 across the neighbouring bins.
    """
    est, noise_free = paper_fc
    fr = input_frequencies(paper_runs.ft, paper_runs.fd, paper_runs.dt)
    c = fourier_coefficients(
        paper_runs.ft, paper_runs.fd, paper_runs.e, paper_runs.u, paper_runs.x, fr
    )
    r1 = np.median(signal_to_noise(c, est.Hpe, est.Hpx).r1, axis=0)
    reliable = r1 >= 5.0
    assert reliable.sum() >= 12  # the upper half of the band at least
    for name in ("Hpe", "Hpx"):
        h = getattr(est, name)
        an = getattr(est, "std_mag_" + name).mean(axis=0)
        ratio = an / np.abs(h).std(axis=0, ddof=1)
        complex_mc = np.sqrt(np.mean(np.abs(h - h.mean(axis=0)) ** 2, axis=0))
        complex_ratio = an / complex_mc
        split = np.abs(h).var(axis=0) / complex_mc**2
        print(f"{name}: analytic/MC std of |H| per frequency: {np.round(ratio, 2).tolist()}")
        print(
            f"{name}: range {ratio.min():.2f}-{ratio.max():.2f}; where r1 >= 5 "
            f"{ratio[reliable].min():.2f}-{ratio[reliable].max():.2f}; complex-variance reading "
            f"where r1 >= 5 {complex_ratio[reliable].min():.2f}-{complex_ratio[reliable].max():.2f}"
        )
        # The paper says the FC analytic std agrees only approximately. 300 runs give the MC
        # std to +-4 % (more where tails are heavy); the reasons above bound the rest. Below
        # r1 ~ 1 no bound is meaningful: 1 / (Fd + N1) has no finite second moment, so the
        # sample std over runs is set by its outliers (ratios down to 0.07 seen) and Eq. (9)
        # exists only through its epsilon cut. Where r1 >= 5 the bound is the range over
        # six seeds with a margin, 0.45-2.3.
        assert np.all(np.isfinite(ratio) & (ratio > 0))
        assert np.all((ratio[reliable] > 0.45) & (ratio[reliable] < 2.3))
        # Interpretation check: read as the complex variance, Eqs. (5), (7) match the MC but
        # for the unmodelled leakage (down to 0.49) and +-30 % elsewhere where r1 >= 5 ...
        assert np.all((complex_ratio[reliable] > 0.4) & (complex_ratio[reliable] < 1.5))
        assert 0.75 < np.median(complex_ratio[reliable]) < 1.05
        # ... and the magnitude carries about half of it.
        assert np.all((split[reliable] > 0.2) & (split[reliable] < 0.9))
        # Phase, Eq. (11), against the MC spread of the phase about the noise-free estimate
        # [deg]: only reported, and held to a factor 3 where r1 >= 5 (same reasons as above).
        phase_mc = np.degrees(np.angle(h / getattr(noise_free, name))).std(axis=0, ddof=1)
        phase_ratio = getattr(est, "std_phase_" + name).mean(axis=0) / phase_mc
        print(f"{name}: analytic/MC phase std: {np.round(phase_ratio, 2).tolist()}")
        assert np.all((phase_ratio[reliable] > 1 / 3) & (phase_ratio[reliable] < 3))


def test_bias_is_small_against_the_spread(paper_runs: Episode, paper_fc) -> None:
    est, noise_free = paper_fc
    fr = input_frequencies(paper_runs.ft, paper_runs.fd, paper_runs.dt)
    c = fourier_coefficients(
        paper_runs.ft, paper_runs.fd, paper_runs.e, paper_runs.u, paper_runs.x, fr
    )
    r1 = np.median(signal_to_noise(c, est.Hpe, est.Hpx).r1, axis=0)
    for name in ("Hpe", "Hpx"):
        bias = getattr(est, "bias_" + name).mean(axis=0)
        std = getattr(est, "std_mag_" + name).mean(axis=0)
        # Analytic bias (Eqs. 4, 6) is -(H) E1 with E1 = e^{-r1}: where r1 >= 5 (the paper's
        # "high SNR") it is below 0.7 % of |H|, far below the std. At low SNR Eq. (4) itself
        # makes it of the order of |H|, so nothing is asserted there.
        high = r1 >= 5
        assert np.all(np.abs(bias[high]) < 0.35 * std[high])
        # Monte Carlo bias: mean of the runs minus the noise-free estimate (which removes the
        # deterministic interpolation error). As in the paper's Fig. 10 it is larger than the
        # analytic bias at low frequencies but inside the 99 % confidence interval of one
        # estimate, 2.58 MC standard deviations (at most 1.1 of them for seeds 1-6).
        h = getattr(est, name)
        mc_bias = np.abs(h.mean(axis=0) - getattr(noise_free, name))
        mc_std = np.sqrt(np.mean(np.abs(h - h.mean(axis=0)) ** 2, axis=0))
        assert np.all(mc_bias < 2.58 * mc_std)


def test_averaging_lowers_the_std(paper_runs: Episode, paper_fc) -> None:
    single, noise_free = paper_fc
    averaged = fc_identify(paper_runs, average=True)
    assert averaged.Hpe.shape == (24,) and averaged.settings["average"] is True
    fr = input_frequencies(paper_runs.ft, paper_runs.fd, paper_runs.dt)
    c = fourier_coefficients(
        paper_runs.ft, paper_runs.fd, paper_runs.e, paper_runs.u, paper_runs.x, fr
    )
    reliable = np.median(signal_to_noise(c, single.Hpe, single.Hpx).r1, axis=0) >= 5.0
    groups = [
        fc_identify(
            Episode(
                t=paper_runs.t,
                dt=paper_runs.dt,
                **{s: getattr(paper_runs, s)[10 * i : 10 * i + 10] for s in "ft fd e u x".split()},
            ),
            average=True,
        )
        for i in range(30)
    ]
    for name in ("Hpe", "Hpx"):
        ratio = getattr(averaged, "std_mag_" + name) / getattr(single, "std_mag_" + name).mean(0)
        # Averaging 300 runs divides the remnant power by 300. Where r1 >= 5 the std falls
        # about 1/sqrt(300) (0.29-1.39 times that for seeds 1-6: the single-run std uses noisy
        # H_hat in |G|^2 and Eq. 10); at 0.38 rad/s (r1 ~ 0.3 per run) the single-run std is
        # held down by the noise-dominated E1, E2 and falls less (at most 0.55).
        assert np.all(ratio < 0.7)
        assert np.all((ratio[reliable] * np.sqrt(300) > 0.2) & (ratio[reliable] * np.sqrt(300) < 2))
        # Monte Carlo: RMS error of 30 averages of 10 runs against the noise-free estimate,
        # over that of single runs, where r1 >= 5: 1/sqrt(10) = 0.32 expected, at most 0.41 for
        # seeds 1-6. (At r1 < 1 single-run estimates collapse towards 0 and the comparison
        # says little.)
        h0 = getattr(noise_free, name)
        rms_avg = np.sqrt(
            np.mean(np.abs(np.array([getattr(g, name) for g in groups]) - h0) ** 2, 0)
        )
        rms_single = np.sqrt(np.mean(np.abs(getattr(single, name) - h0) ** 2, axis=0))
        assert np.all(rms_avg[reliable] < 0.6 * rms_single[reliable])


# ----------------------------------------------------------------------------- bad input
def _episode(**change: np.ndarray) -> Episode:
    """The exact periodic episode of the Table 1 pilot with some signals replaced."""
    base = periodic_episode(PilotModelParameters())
    sig = {s: getattr(base, s) for s in "ft fd e u x".split()}
    sig.update(change)
    n = sig["u"].shape[-1]
    return Episode(t=DT * np.arange(n), dt=DT, **sig)


def test_nan_and_inf_in_raw_arrays() -> None:
    ep = _episode()
    ft = ep.ft.copy()
    ft[10] = np.nan
    with pytest.raises(SignalError, match=r"signal 'ft' contains 1 NaN or infinite values"):
        input_frequencies(ft, ep.fd, DT)
    fr = input_frequencies(ep.ft, ep.fd, DT)
    u = ep.u.copy()
    u[3] = np.inf
    with pytest.raises(SignalError, match=r"signal 'u' contains 1 NaN or infinite"):
        fourier_coefficients(ep.ft, ep.fd, ep.e, u, ep.x, fr)


def test_mismatched_lengths_in_raw_arrays() -> None:
    ep = _episode()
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
def test_constant_signal(name: str) -> None:
    with pytest.raises(SignalError, match=rf"signal '{name}' is constant"):
        fc_identify(_episode(**{name: np.full(N, 0.1)}))


def test_no_detectable_forcing_frequencies() -> None:
    noise = np.random.default_rng(0).standard_normal(N)
    with pytest.raises(ForcingFrequencyError, match=r"no detectable forcing frequencies in ft"):
        fc_identify(_episode(ft=noise))


def test_overlapping_frequencies() -> None:
    ep = _episode()
    fd = ep.fd + 0.01 * np.sin(PAPER_TARGET.omega[0] * T)  # a disturbance line on target bin 6
    with pytest.raises(
        ForcingFrequencyError, match=r"overlap at bin\(s\) \[6\] \(\[0\.4602\] rad/s\)"
    ):
        fc_identify(_episode(fd=fd))


@pytest.mark.parametrize("n", [8191, 8000, 4096])
def test_window_not_an_integer_number_of_periods(paper_runs: Episode, n: int) -> None:
    ep = paper_runs.run(0)
    cut = Episode(t=ep.t[:n], dt=ep.dt, **{s: getattr(ep, s)[:n] for s in "ft fd e u x".split()})
    with pytest.raises(LeakageError, match=rf"window of {n} samples .* not an integer number"):
        fc_identify(cut)
    # Given as a Multisine, the window length is checked against its period directly.
    with pytest.raises(
        LeakageError, match=r"not an integer number of forcing periods \(81\.92 s\)"
    ):
        fc_identify(cut, target_k=PAPER_TARGET)


def test_sampling_too_slow() -> None:
    # dt = 0.32 s: Nyquist pi/dt = 9.8 rad/s lies below the highest input, 16.3 rad/s.
    with pytest.raises(
        SamplingError, match=r"sampling too slow: the highest input frequency 16\.34"
    ):
        forcing_bins(PAPER_TARGET, 256, 0.32)
    ep = _episode()
    with pytest.raises(SamplingError, match=r"bin 4096 .* at or above the Nyquist bin"):
        fc_identify(ep, target_k=[*PAPER_TARGET.k.tolist(), 4096])
    nyquist = ep.ft + 0.01 * np.cos(np.pi * np.arange(N))
    with pytest.raises(SamplingError, match=r"ft has power at the Nyquist bin \(314\.2 rad/s\)"):
        fc_identify(_episode(ft=nyquist))


def test_singular_equations() -> None:
    ep = _episode()
    # e = 2 x at every frequency makes the two rows of Eq. (2) proportional.
    with pytest.raises(SingularEquationsError, match=r"singular at \[0\.3835, .*determinant"):
        fc_identify(_episode(e=2 * ep.x))


def test_given_bins_must_match_the_recorded_forcing() -> None:
    ep = _episode()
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


def test_bad_settings() -> None:
    ep = _episode()
    with pytest.raises(ValueError, match=r"interpolation must be one of .*; got 'spline'"):
        fc_identify(ep, interpolation="spline")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"epsilon must be a probability in \(0, 1\); got 0"):
        fc_identify(ep, epsilon=0)
    with pytest.raises(ValueError, match=r"neighbours must be a positive integer; got 0"):
        fc_identify(ep, neighbours=0)
    one = Multisine([6], [0.05], period=N * DT)
    single = _episode(ft=one(T))
    with pytest.raises(ForcingFrequencyError, match=r"needs at least 2 target frequencies; got 1"):
        fc_identify(single)
    assert fc_identify(single, interpolation="nearest").omega.size == 13


def test_average_needs_identical_forcing() -> None:
    ep = _episode()
    stacked = {s: np.stack([getattr(ep, s)] * 2) for s in "ft fd e u x".split()}
    stacked["ft"] = np.stack([ep.ft, 1.1 * ep.ft])
    two = Episode(t=ep.t, dt=DT, **stacked)
    with pytest.raises(ForcingFrequencyError, match=r"average=True needs the same ft in every run"):
        fc_identify(two, average=True)
    # Identified separately, each run normalises by its own forcing: both runs are exact.
    est = fc_identify(two)
    assert_allclose(est.Hpe[0], est.Hpe[1], rtol=1e-9)
