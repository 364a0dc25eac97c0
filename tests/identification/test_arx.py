"""MISO ARX identification (seed paper Sec. IV) and prediction-error models against known answers.

Known answers used here:

* a simulated MISO ARX process of known ``A, Be, Bx`` (open loop, white ``nw``): the least
  squares must recover it within its own standard errors, and the analytic covariance must
  match the spread over Monte Carlo realisations;
* the noise-free pilot of Table 1 in the paper's loop (fixture ``noise_free_episode``): the
  ARX FRFs must reproduce the analytic ``Hpe``, ``Hpx`` at the 24 input frequencies;
* 300 runs with the paper's remnant (fixture ``paper_runs``): the mean analytic standard
  deviation of Eq. (16) must match the sample standard deviation of the 300 estimates.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose

from identification import Episode
from identification.arx import (
    CRITERIA,
    RECOMMENDED_ORDERS,
    RECOMMENDED_RATE,
    ArxGrid,
    ArxOrders,
    PemOrders,
    arx_fit,
    arx_identify,
    arx_order_search,
    frf_variance,
    input_omega,
    pem_fit,
    pem_identify,
    resample_episode,
    vaf,
    whiteness_test,
)

# A stable MISO ARX process: poles 0.8 and 0.6 exp(+-0.5j); delays 2 and 4 samples.
A0 = np.poly([0.8, 0.6 * np.exp(0.5j), 0.6 * np.exp(-0.5j)]).real
BE0 = np.array([0.5, -0.3])
BX0 = np.array([0.2, 0.4, 0.1])
ORDERS0 = ArxOrders(na=3, nb_e=2, nb_x=3, nk_e=2, nk_x=4)
THETA0 = np.r_[A0[1:], BE0, BX0]
DT = 0.1


def simulate_arx(
    rng: np.random.Generator, runs: int, n: int, sigma: float = 0.1
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``u, e, x`` of ``A0 u = BE0 q^-2 e + BX0 q^-4 (-x) + nw``, coloured independent inputs."""
    shape = (runs, n)
    e = scipy.signal.lfilter([1.0], [1.0, -0.5], rng.standard_normal(shape), axis=-1)
    x = scipy.signal.lfilter([1.0, 0.3], [1.0, -0.7], rng.standard_normal(shape), axis=-1)
    nw = sigma * rng.standard_normal(shape)
    u = (
        scipy.signal.lfilter(np.r_[0.0, 0.0, BE0], A0, e, axis=-1)
        + scipy.signal.lfilter(np.r_[np.zeros(4), BX0], A0, -x, axis=-1)
        + scipy.signal.lfilter([1.0], A0, nw, axis=-1)
    )
    return u, e, x


@pytest.fixture(scope="module")
def arx_batch() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """400 realisations of 2000 samples of the known ARX process."""
    return simulate_arx(np.random.default_rng(0), 400, 2000)


@pytest.fixture(scope="module")
def paper_10hz(paper_runs: Episode) -> Episode:
    """The 300 paper runs resampled to the recommended 10 Hz."""
    return resample_episode(paper_runs, RECOMMENDED_RATE)


# ============================================================ known ARX process
def test_arx_recovers_generating_parameters_within_standard_errors(arx_batch) -> None:
    u, e, x = (s[0] for s in arx_batch)
    m = arx_fit(u, e, x, DT, ORDERS0)
    # 4 standard errors: for 8 parameters the chance of one exceeding it is 5e-4.
    assert np.all(np.abs(m.theta - THETA0) <= 4 * m.std)
    assert m.n_samples == 2000 - ORDERS0.max_lag
    # The white-noise variance is sigma^2 = 0.01; its estimate from 1996 samples has a
    # relative standard deviation of sqrt(2/1996) = 3.2 %, so 13 % is 4 of them.
    assert_allclose(m.noise_variance, 0.01, rtol=0.13)


def test_arx_covariance_agrees_with_monte_carlo(arx_batch) -> None:
    u, e, x = arx_batch
    m = arx_fit(u, e, x, DT, ORDERS0)  # batched QR over the 400 runs
    assert m.theta.shape == (400, 8) and m.P.shape == (400, 8, 8)
    mc_std = m.theta.std(axis=0, ddof=1)
    # A sample std from 400 values has a relative sampling error of 1/sqrt(2*399) = 3.5 %;
    # 12 % is 3.4 of them (the asymptotic formula itself is a few % low at N = 2000).
    assert_allclose(mc_std / m.std.mean(axis=0), 1.0, rtol=0.12)
    # The mean of 400 estimates lies within 3.5 standard errors of the mean of the truth
    # (least squares with lagged outputs has an O(1/N) bias, ~2 standard errors here).
    assert np.all(np.abs(m.theta.mean(axis=0) - THETA0) <= 3.5 * m.std.mean(axis=0) / 20)
    # The batch equals run-by-run fits (same QR, rounding only).
    single = arx_fit(u[7], e[7], x[7], DT, ORDERS0)
    assert_allclose(m.theta[7], single.theta, rtol=1e-10)
    assert_allclose(m.P[7], single.P, rtol=1e-8)
    assert_allclose(m.run(7).frf(np.array([1.0, 2.0]))[0], single.frf(np.array([1.0, 2.0]))[0])


def test_qr_solution_equals_least_squares_reference(arx_batch) -> None:
    u, e, x = (s[1] for s in arx_batch)
    m = arx_fit(u, e, x, DT, ORDERS0)
    # The regression written out by hand, rows t = 6 .. n-1 (max lag 4 + 3 - 1 = 6).
    t0, n = 6, u.size
    cols = [-u[t0 - k : n - k] for k in (1, 2, 3)]
    cols += [e[t0 - k : n - k] for k in (2, 3)]
    cols += [-x[t0 - k : n - k] for k in (4, 5, 6)]
    phi = np.column_stack(cols)
    theta, rss, *_ = np.linalg.lstsq(phi, u[t0:], rcond=None)
    assert_allclose(m.theta, theta, rtol=1e-9)
    sigma2 = rss[0] / (phi.shape[0] - 8)
    # Well-conditioned here (condition ~10), so the explicit inverse is a fair reference.
    assert_allclose(m.P, sigma2 * np.linalg.inv(phi.T @ phi), rtol=1e-8)
    assert_allclose(m.loss, rss[0] / phi.shape[0], rtol=1e-10)


def test_frf_gradient_matches_finite_differences(arx_batch) -> None:
    import dataclasses

    u, e, x = (s[0] for s in arx_batch)
    m = arx_fit(u, e, x, DT, ORDERS0)
    w = np.array([0.3, 3.0, 20.0])
    _, Hpx, ge, gx = m._frf_and_gradient(w)
    h = 1e-7
    for k in range(m.theta.size):
        d = np.zeros_like(m.theta)
        d[k] = h
        up = dataclasses.replace(m, theta=m.theta + d).frf(w)
        dn = dataclasses.replace(m, theta=m.theta - d).frf(w)
        # Central differences: error O(h^2) ~ 1e-14 plus rounding ~1e-16/h ~ 1e-9.
        assert_allclose(ge[k], (up[0] - dn[0]) / (2 * h), atol=1e-7)
        assert_allclose(gx[k], (up[1] - dn[1]) / (2 * h), atol=1e-7)
    # Eqs. (13)-(14) by hand: Bx/A for the input x' = -x.
    z = np.exp(-1j * w * DT)
    hx = np.polyval(BX0[::-1], z) * z**4 / np.polyval(A0[::-1], z)
    assert_allclose(Hpx, hx, rtol=0.05)  # estimate vs truth, ~1 % parameter errors


def test_frf_variance_uses_the_delta_method_sign() -> None:
    # H = t1 + j t2 is linear in theta, so C1 = var(Re H), C2 = var(Im H), C3 = cov(Re, Im).
    # For H = 1 + j and strongly correlated parts, |H| = sqrt(2) and, to first order,
    # d|H| = (dRe + dIm) / sqrt(2): Var|H| = (C1 + 2 C3 + C2) / 2. Eq. (16) as printed has
    # -2 C3, which would give (C1 - 2 C3 + C2) / 2 -- here 0.1 instead of 1.9 times C1.
    P = np.array([[1.0, 0.9], [0.9, 1.0]]) * 1e-6
    g = np.array([[1.0], [1.0j]])
    var_mag, var_phase = frf_variance(np.array([1 + 1j]), g, P)
    assert_allclose(var_mag, (1 + 2 * 0.9 + 1) / 2 * 1e-6, rtol=1e-12)
    # Phase: d angle = (-Im dRe + Re dIm) / |H|^2 = (dIm - dRe) / 2 -> (C1 - 2 C3 + C2) / 4.
    assert_allclose(var_phase, (180 / np.pi) ** 2 * (2 - 1.8) / 4 * 1e-6, rtol=1e-12)
    # Monte Carlo of the nonlinear |H| and angle agrees (the covariance is tiny, so the
    # first-order expansion is exact to ~1e-3; 2e5 samples give ~0.3 % sampling error).
    rng = np.random.default_rng(3)
    t = rng.multivariate_normal([1.0, 1.0], P, size=200_000)
    h = t[:, 0] + 1j * t[:, 1]
    assert_allclose(np.abs(h).var(), var_mag[0], rtol=0.02)
    assert_allclose(np.degrees(np.angle(h)).var(), var_phase[0], rtol=0.02)


# ============================================================ order search
def test_order_search_returns_the_generating_orders(arx_batch) -> None:
    u, e, x = (s[2] for s in arx_batch)
    grid = ArxGrid(na=range(6), nb_e=range(1, 6), nb_x=range(1, 6), nk_e=range(6), nk_x=range(6))
    search = arx_order_search(u, e, x, DT, grid=grid, criterion="mdl")
    assert search.orders == ORDERS0  # MDL is consistent: it finds the true orders
    assert search.candidates.shape == (grid.size, 5)
    for crit in ("fpe", "aic"):
        o = search.best(crit)
        # FPE and AIC may over-fit a little but must contain the true model: every true lag
        # is among the candidate's lags, with at most 3 extra parameters.
        assert o.na >= 3 and o.n_params <= ORDERS0.n_params + 3
        assert o.nk_e <= 2 and o.nk_e + o.nb_e >= 4
        assert o.nk_x <= 4 and o.nk_x + o.nb_x >= 7
    assert arx_order_search(u, e, x, DT, grid=grid, criterion="fpe").orders == search.best("fpe")


def test_subset_qr_losses_equal_brute_force_least_squares(arx_batch) -> None:
    u, e, x = (s[3] for s in arx_batch)
    grid = ArxGrid(na=(0, 2, 4), nb_e=(1, 3), nb_x=(2, 4), nk_e=(0, 3), nk_x=(1, 5))
    search = arx_order_search(u, e, x, DT, grid=grid)
    t0 = grid.max_lag
    n = u.size
    for cand, loss in zip(search.candidates, search.loss, strict=True):
        na, nbe, nbx, nke, nkx = (int(c) for c in cand)
        cols = [-u[t0 - k : n - k] for k in range(1, na + 1)]
        cols += [e[t0 - k : n - k] for k in range(nke, nke + nbe)]
        cols += [-x[t0 - k : n - k] for k in range(nkx, nkx + nbx)]
        _, rss, *_ = np.linalg.lstsq(np.column_stack(cols), u[t0:], rcond=None)
        # Same problem solved two ways; differences are rounding (condition ~10).
        assert_allclose(loss, rss[0] / (n - t0), rtol=1e-9)
    assert set(CRITERIA) == {"fpe", "aic", "mdl"}
    v = {c: search.values(c) for c in CRITERIA}
    assert np.all(np.isfinite(v["fpe"])) and np.all(v["fpe"] > 0)


def test_default_grid_is_physical() -> None:
    g10 = ArxGrid.default(0.1)
    assert g10.nk_e == (1, 2, 3, 4) and g10.na == tuple(range(1, 9))
    g100 = ArxGrid.default(0.01)
    assert g100.nk_e[0] == 10 and g100.nk_e[-1] == 40 and g100.nk_e[1] - g100.nk_e[0] == 3
    # The recommended orders lie inside the default grid at the recommended rate.
    o = ArxOrders(*RECOMMENDED_ORDERS)
    assert o.na in g10.na and o.nk_e in g10.nk_e and o.nk_x in g10.nk_x


# ============================================================ the pilot model
def test_noise_free_pilot_frf_within_one_percent(noise_free_episode, true_params) -> None:
    # The discrete pilot is within 0.22 % of the continuous model (triangle-hold error at
    # 16.3 rad/s), and both at 100 Hz with (6, 6, 6, 30, 27) and at 10 Hz with the
    # recommended (8, 8, 8, 3, 2) the ARX model reaches that floor (0.22 %); 1 % leaves room.
    w = input_omega(noise_free_episode)
    assert w.size == 24 and np.all(np.diff(w) > 0)
    for rate, orders in ((None, (6, 6, 6, 30, 27)), (RECOMMENDED_RATE, RECOMMENDED_ORDERS)):
        ep = noise_free_episode if rate is None else resample_episode(noise_free_episode, rate)
        fre = arx_identify(ep.run(0), orders=orders)  # one run, (samples,): no runs axis
        assert fre.method == "arx" and fre.Hpe.shape == (24,)
        assert_allclose(fre.Hpe, true_params.Hpe(w), rtol=0.01)
        assert_allclose(fre.Hpx, true_params.Hpx(w), rtol=0.01)  # Hpx sign of Eq. (1)
    # The FPE search on the noise-free 10 Hz run skips the over-parameterised (dependent)
    # candidates and reaches the same floor, with (8, 8, 8, 2, 2).
    fre = arx_identify(ep.run(0))
    assert_allclose(fre.Hpe, true_params.Hpe(w), rtol=0.01)
    assert_allclose(fre.Hpx, true_params.Hpx(w), rtol=0.01)


def test_analytic_std_agrees_with_monte_carlo_300_runs(paper_10hz, true_params) -> None:
    fre = arx_identify(paper_10hz, orders=RECOMMENDED_ORDERS)
    w = fre.omega
    assert fre.Hpe.shape == (300, 24) and fre.std_mag_Hpe.shape == (300, 24)
    for name in ("Hpe", "Hpx"):
        H = getattr(fre, name)
        h0 = getattr(true_params, name)(w)
        ratio_mag = getattr(fre, f"std_mag_{name}").mean(0) / np.abs(H).std(0, ddof=1)
        phase = np.degrees(np.angle(H / h0))
        ratio_ph = getattr(fre, f"std_phase_{name}").mean(0) / phase.std(0, ddof=1)
        # A sample std from 300 runs has a relative error of 1/sqrt(2*299) = 4.1 %; the
        # largest of 24 frequencies reaches ~2.5 of them, and at 10,000 runs the systematic
        # part is within 4.5 % (Hpe) and 6 % (Hpx). Measured here: Hpe 0.93-1.05, Hpx
        # 0.97-1.04 (magnitude), phases 0.93-1.07. 15 % covers both parts.
        assert_allclose(ratio_mag, 1.0, atol=0.15)
        assert_allclose(ratio_ph, 1.0, atol=0.15)
        # Averaged over frequency the sampling error shrinks (neighbours are correlated,
        # so ~2 % not 1 %): within 5 %.
        assert abs(ratio_mag.mean() - 1) < 0.05
        # Bias: the mean estimate lies well inside the 99 % interval (Sec. VII item 3):
        # |mean - true| < 1 standard deviation of one estimate (0.66 at 10,000 runs).
        bias = np.abs(np.abs(H).mean(0) - np.abs(h0)) / np.abs(H).std(0)
        assert np.all(bias < 1.0)
    # RMSE (Eq. A1) over the input frequencies, mean over runs: 0.48 (Hpe), 0.65 (Hpx).
    rmse_e = np.sqrt(np.mean(np.abs(fre.Hpe - true_params.Hpe(w)) ** 2, axis=1)).mean()
    rmse_x = np.sqrt(np.mean(np.abs(fre.Hpx - true_params.Hpx(w)) ** 2, axis=1)).mean()
    assert rmse_e < 0.6 and rmse_x < 0.8
    s = fre.settings
    assert s["orders"] == dict(zip(ArxOrders._fields, RECOMMENDED_ORDERS, strict=True))
    assert s["dt"] == pytest.approx(0.1) and len(s["vaf_percent"]) == 300
    # VAF of the simulated output of single runs: 89-92 % (the paper reports 85-90 % for
    # single experimental runs, Sec. VI); the residuals pass the whiteness test.
    assert 85 < min(s["vaf_percent"]) and max(s["vaf_percent"]) < 95
    assert np.mean(s["whiteness"]["white"]) > 0.9
    json.dumps(fre.to_json_dict())  # the settings are JSON-serialisable


def test_recorded_rate_is_worse_than_resampled(paper_runs, true_params) -> None:
    # Sec. IV.D: at the recorded 100 Hz the ARX noise model fits the remnant's high-frequency
    # part and the estimate is biased; resampled to 10 Hz it is not. Same 40 runs; at 100 Hz
    # the orders FPE picks on run 0 of the default grid, (8, 8, 8, 40, 37).
    w = input_omega(paper_runs)
    err = {}
    for rate, orders in ((None, (8, 8, 8, 40, 37)), (RECOMMENDED_RATE, RECOMMENDED_ORDERS)):
        ep = paper_runs if rate is None else resample_episode(paper_runs, rate)
        m = arx_fit(ep.u[:40], ep.e[:40], ep.x[:40], ep.dt, orders)
        Hpx = m.frf(w)[1]
        err[rate] = np.sqrt(np.mean(np.abs(Hpx - true_params.Hpx(w)) ** 2, axis=1)).mean()
    # Measured (1,000 runs): RMSE of Hpx 1.65 at 100 Hz, 0.64 at 10 Hz.
    assert err[RECOMMENDED_RATE] < 0.6 * err[None]


def test_order_search_on_a_pilot_run(paper_10hz) -> None:
    run = paper_10hz.run(0)
    fre = arx_identify(run)
    o = fre.settings["orders"]
    grid = ArxGrid.default(run.dt)
    assert o["na"] in grid.na and o["nk_e"] in grid.nk_e and o["nk_x"] in grid.nk_x
    assert fre.settings["criterion"] == "fpe" and np.isfinite(fre.settings["criterion_value"])
    assert fre.Hpe.shape == (24,) and np.all(fre.std_mag_Hpe > 0)
    # Orders chosen per run: two runs, two entries.
    two = Episode(
        t=run.t,
        dt=run.dt,
        target=run.target,
        disturbance=run.disturbance,
        **{k: getattr(paper_10hz, k)[:2] for k in ("ft", "fd", "e", "u", "x")},
    )
    fre2 = arx_identify(two, criterion="mdl")
    assert len(fre2.settings["orders"]) == 2 and fre2.Hpe.shape == (2, 24)
    assert fre2.settings["orders"][0] == arx_identify(run, criterion="mdl").settings["orders"]


def test_averaging_and_frequency_grid(paper_10hz, true_params) -> None:
    fre = arx_identify(paper_10hz, orders=RECOMMENDED_ORDERS, average=True)
    assert fre.Hpe.shape == (24,) and fre.settings["averaged_runs"] == 300
    # Averaging removes the remnant's variance but hardly the closed-loop bias of the ARX
    # noise model (Eq. 15; it falls off only very slowly with the remnant level, see
    # arx_identify). Measured here: 7 % (Hpe) and 16 % (Hpx); the bounds are those figures
    # with a margin of about half, as a regression guard, not a known answer.
    assert_allclose(fre.Hpe, true_params.Hpe(fre.omega), rtol=0.12)
    assert_allclose(fre.Hpx, true_params.Hpx(fre.omega), rtol=0.25)
    # VAF ~95 % on averaged data, as Sec. VI reports for 10 averaged runs.
    assert fre.settings["vaf_percent"] > 93
    # A user grid is sorted; without forcing functions the default is a log grid.
    w = np.array([3.0, 0.5, 1.0])
    assert_allclose(
        arx_identify(paper_10hz.run(0), orders=RECOMMENDED_ORDERS, omega=w).omega, np.sort(w)
    )
    bare = Episode(
        t=paper_10hz.t,
        dt=0.1,
        **{k: getattr(paper_10hz, k)[0] for k in ("ft", "fd", "e", "u", "x")},
    )
    fb = arx_identify(bare, orders=RECOMMENDED_ORDERS)
    assert fb.omega.size == 100 and fb.omega[0] == pytest.approx(0.1) and fb.omega[-1] <= 30


# ============================================================ preprocessing
def test_resampling_keeps_input_frequencies(noise_free_episode) -> None:
    ep = resample_episode(noise_free_episode, 10.0)
    assert ep.dt == pytest.approx(0.1) and ep.metadata["resampled_to_hz"] == 10.0
    # 820 samples after resample_poly, 10 trimmed at each end (the filter's half length).
    assert ep.n_samples == 800 and ep.t[0] == pytest.approx(1.0)
    # ft is the target multisine; its samples at the new times must be the multisine
    # itself: the zero-phase filter passes 16.3 rad/s (0.52 of the new Nyquist) with
    # Kaiser-window ripple below 1e-3.
    ft = ep.run(0).ft
    assert_allclose(ft, noise_free_episode.target(ep.t), atol=1e-3 * np.abs(ft).max())


def test_resampling_below_the_input_bandwidth_is_refused(noise_free_episode) -> None:
    with pytest.raises(ValueError, match=r"below the highest input frequency 16\.34 rad/s"):
        resample_episode(noise_free_episode, 5.0)
    with pytest.raises(ValueError, match="below the highest input frequency"):
        arx_identify(noise_free_episode, orders=RECOMMENDED_ORDERS, resample_to=4.0)
    with pytest.raises(ValueError, match="positive sample rate"):
        resample_episode(noise_free_episode, -1.0)


# ============================================================ validation tools
def test_vaf_known_values() -> None:
    u = np.sin(np.linspace(0, 10, 500))
    assert vaf(u, u) == pytest.approx(100.0)
    assert vaf(u, np.zeros_like(u)) == pytest.approx(0.0)
    assert vaf(u, 0.5 * u) == pytest.approx(75.0)  # 1 - 0.25


def test_whiteness_test_separates_white_from_coloured() -> None:
    rng = np.random.default_rng(5)
    white = rng.standard_normal((50, 2000))
    wt = whiteness_test(white)
    # Under H0 the p-values are uniform: about 1 % of 50 below 0.01 (binomial, at most 4
    # with probability 0.9998).
    assert np.count_nonzero(~wt.white) <= 4
    assert wt.bound == pytest.approx(2.5758 / np.sqrt(2000), rel=1e-4)
    coloured = scipy.signal.lfilter([1.0], [1.0, -0.3], white, axis=-1)
    assert np.all(whiteness_test(coloured).p_value < 1e-6)


# ============================================================ richer noise models
def _oe_data(rng: np.random.Generator, noise: str) -> tuple[np.ndarray, ...]:
    F = np.poly([0.9, 0.7 * np.exp(0.6j), 0.7 * np.exp(-0.6j)]).real
    be, bx = np.array([0.3, 0.2]), np.array([-0.1, 0.25])
    n = 3000
    e = scipy.signal.lfilter([1.0], [1.0, -0.5], rng.standard_normal(n))
    x = scipy.signal.lfilter([1.0, 0.3], [1.0, -0.7], rng.standard_normal(n))
    if noise == "white":  # output error: noise model 1, not 1/A
        v = 0.3 * rng.standard_normal(n)
    else:  # ARMAX: noise model C/A with C = 1 - 0.8 q^-1 (a zero 1/A cannot make)
        v = scipy.signal.lfilter([1.0, -0.8], F, 0.2 * rng.standard_normal(n))
    u = (
        scipy.signal.lfilter(np.r_[0.0, 0.0, be], F, e)
        + scipy.signal.lfilter(np.r_[0.0, bx], F, -x)
        + v
    )
    w = np.linspace(0.05, 0.95 * np.pi / DT, 40)
    z = np.exp(-1j * w * DT)
    he = np.polyval(be[::-1], z) * z**2 / np.polyval(F[::-1], z)
    hx = np.polyval(bx[::-1], z) * z / np.polyval(F[::-1], z)
    return u, e, x, w, he, hx


@pytest.mark.parametrize(
    ("noise", "structure", "factor"), [("white", "oe", 0.1), ("armax", "armax", 0.3)]
)
def test_richer_model_is_closer_than_arx_when_noise_is_not_1_over_A(
    noise, structure, factor
) -> None:
    rng = np.random.default_rng(2)
    arx_orders = (3, 2, 2, 2, 1)
    err: dict[str, list[float]] = {"arx": [], structure: [], "bj": []}
    for _ in range(3):
        u, e, x, w, he, hx = _oe_data(rng, noise)
        models = {
            "arx": arx_fit(u, e, x, DT, arx_orders),
            structure: pem_fit(
                u, e, x, DT, structure, PemOrders.for_structure(structure, arx_orders, nc=1)
            ),
            "bj": pem_fit(u, e, x, DT, "bj", PemOrders.for_structure("bj", arx_orders, nc=1, nd=1)),
        }
        for name, m in models.items():
            Hpe, Hpx = m.frf(w)
            err[name].append(np.sqrt(np.mean(np.abs(Hpe - he) ** 2 + np.abs(Hpx - hx) ** 2)))
            if name != "arx":
                assert m.success
    mean = {k: float(np.mean(v)) for k, v in err.items()}
    # ARX with the true orders is biased on both; the richer models are consistent. Measured
    # RMS errors: OE data ARX ~0.7, OE and BJ ~0.008 (factor 0.1 is conservative); ARMAX
    # data ARX ~0.17, ARMAX and BJ ~0.017 (factor 0.3).
    assert mean[structure] <= factor * mean["arx"]
    assert mean["bj"] <= mean["arx"]


def test_pem_covariance_and_identify(paper_10hz) -> None:
    rng = np.random.default_rng(4)
    # OE covariance against Monte Carlo: 40 realisations, sample std error ~11 %, so 35 %.
    thetas, stds = [], []
    for _ in range(40):
        u, e, x, *_ = _oe_data(rng, "white")
        m = pem_fit(u, e, x, DT, "oe", PemOrders(nb_e=2, nb_x=2, nf=3, nk_e=2, nk_x=1))
        thetas.append(m.theta)
        stds.append(m.std)
    assert_allclose(np.std(thetas, axis=0, ddof=1) / np.mean(stds, axis=0), 1.0, atol=0.35)
    # The episode entry gives the same outputs as arx_identify.
    fre = pem_identify(
        paper_10hz.run(0),
        structure="bj",
        orders=PemOrders(nb_e=8, nb_x=8, nf=5, nc=1, nd=2, nk_e=3, nk_x=2),
    )
    assert fre.method == "bj" and fre.Hpe.shape == (24,)
    assert np.all(np.isfinite(fre.std_mag_Hpx)) and np.all(fre.std_phase_Hpe > 0)
    assert 80 < fre.settings["vaf_percent"] < 100
    with pytest.raises(ValueError, match="a OE model has no nc"):
        pem_fit(u, e, x, DT, "oe", PemOrders(nb_e=2, nb_x=2, nf=3, nc=1))
    with pytest.raises(ValueError, match="structure must be one of"):
        pem_identify(paper_10hz.run(0), structure="arx")


# ============================================================ bad input
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_signals_are_refused(bad: float) -> None:
    u, e, x = simulate_arx(np.random.default_rng(1), 1, 300)
    u = u[0].copy()
    u[10] = bad
    with pytest.raises(ValueError, match="signal 'u' contains 1 NaN or infinite values"):
        arx_fit(u, e[0], x[0], DT, ORDERS0)
    with pytest.raises(ValueError, match="NaN or infinite"):
        arx_order_search(u, e[0], x[0], DT)


def test_constant_and_mismatched_signals_are_refused() -> None:
    u, e, x = (s[0] for s in simulate_arx(np.random.default_rng(1), 1, 300))
    with pytest.raises(ValueError, match="signal 'e' is constant"):
        arx_fit(u, np.full_like(e, 0.3), x, DT, ORDERS0)
    with pytest.raises(ValueError, match="must have the same shape"):
        arx_fit(u, e[:-1], x, DT, ORDERS0)
    with pytest.raises(ValueError, match=r"shape \(samples,\) or \(runs, samples\)"):
        arx_fit(u[None, None], e[None, None], x[None, None], DT, ORDERS0)
    with pytest.raises(ValueError, match="dt must be positive"):
        arx_fit(u, e, x, 0.0, ORDERS0)
    with pytest.raises(ValueError, match=r"orders must be \(na, nb_e, nb_x, nk_e, nk_x\); got 3"):
        arx_fit(u, e, x, DT, (1, 2, 3))
    with pytest.raises(ValueError, match="nb_e must be >= 1"):
        arx_fit(u, e, x, DT, (1, 0, 1, 0, 0))
    with pytest.raises(ValueError, match="criterion must be one of"):
        arx_order_search(u, e, x, DT, criterion="bic")


def test_grids_and_orders_larger_than_the_data_are_refused() -> None:
    u, e, x = (s[0] for s in simulate_arx(np.random.default_rng(1), 1, 60))
    with pytest.raises(ValueError, match="more parameters than data"):
        arx_fit(u, e, x, DT, (20, 20, 20, 0, 0))
    with pytest.raises(ValueError, match="more parameters than data"):
        arx_order_search(u, e, x, DT, grid=ArxGrid(range(1, 21), range(1, 21), (20,), (0,), (0,)))
    with pytest.raises(ValueError, match="needs lags up to 80 samples but the record has only 60"):
        arx_order_search(u, e, x, DT, grid=ArxGrid((1,), (1,), (1,), (80,), (0,)))
    with pytest.raises(ValueError, match="more parameters than data"):
        arx_fit(u, e, x, DT, (1, 1, 1, 70, 0))


def test_episode_level_errors(noise_free_episode) -> None:
    with pytest.raises(TypeError, match="episode must be an Episode"):
        arx_identify({"u": [1, 2]})
    with pytest.raises(ValueError, match="above the Nyquist frequency"):
        arx_identify(noise_free_episode, orders=(6, 6, 6, 30, 27), omega=[1.0, 400.0])
    with pytest.raises(ValueError, match="positive frequencies"):
        arx_identify(noise_free_episode, orders=(6, 6, 6, 30, 27), omega=[-1.0, 4.0])
