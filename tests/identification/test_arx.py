"""MISO ARX estimation, Eq. (12) of the seed paper, against known answers.

Known answers used here:

* a simulated MISO ARX process of known ``A, Be, Bx`` (fixture ``arx_process``: open loop,
  white ``nw``): the least squares must recover it within its own standard errors, equal a
  hand-built ``numpy.linalg.lstsq`` solution, and its analytic covariance must match the
  spread over 400 Monte Carlo realisations;
* the noise-free pilot of Table 1 in the paper's loop (fixture ``noise_free_episode``): the
  ARX FRFs must reproduce the analytic ``Hpe``, ``Hpx`` at the 24 input frequencies;
* 300 runs with the paper's remnant (fixture ``paper_10hz``): the mean analytic standard
  deviation of Eqs. (16)-(17) must match the sample standard deviation of the 300 estimates.

Figures that our code produced once (bias, RMSE, VAF of those runs) are regression guards in
``tests/regression/test_arx_regression.py``, not here.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

import identification.arx
from identification import Episode
from identification.arx import ArxModel, arx_fit, arx_identify, simulated_vaf
from identification.checks import SignalError
from identification.errors import InputError
from identification.frf import FrequencyResponseEstimate
from identification.jsonio import dumps
from identification.metrics import vaf
from identification.order_search import arx_order_search
from identification.orders import ArxOrders, OrderError
from identification.paper import RECOMMENDED_ORDERS, RECOMMENDED_RATE
from identification.preprocessing import input_omega, resample_episode

DT = 0.1


# ============================================================ known ARX process
def test_arx_recovers_generating_parameters_within_standard_errors(arx_process, arx_batch) -> None:
    u, e, x = (s[0] for s in arx_batch)
    m = arx_fit(u, e, x, DT, arx_process.orders)
    # 4 standard errors: for 8 parameters the chance of one exceeding it is 5e-4.
    assert np.all(np.abs(m.theta - arx_process.theta) <= 4 * m.std)
    assert m.n_samples == 2000 - arx_process.orders.max_lag
    # The white-noise variance is sigma^2 = 0.01; its estimate from 1994 samples has a
    # relative standard deviation of sqrt(2/1994) = 3.2 %, so 13 % is 4 of them.
    assert_allclose(m.noise_variance, 0.01, rtol=0.13)


def test_arx_covariance_agrees_with_monte_carlo(arx_process, arx_batch) -> None:
    u, e, x = arx_batch
    m = arx_fit(u, e, x, DT, arx_process.orders)  # batched QR over the 400 runs
    assert m.theta.shape == (400, 8) and m.P.shape == (400, 8, 8) and m.n_runs == 400
    mc_std = m.theta.std(axis=0, ddof=1)
    # A sample std from 400 values has a relative sampling error of 1/sqrt(2*399) = 3.5 %;
    # 12 % is 3.4 of them (the asymptotic formula itself is a few % low at N = 2000).
    assert_allclose(mc_std / m.std.mean(axis=0), 1.0, rtol=0.12)
    # The mean of 400 estimates lies within 3.5 standard errors of the mean (std / 20) of
    # the truth (least squares with lagged outputs has an O(1/N) bias, ~2 of them here).
    assert np.all(np.abs(m.theta.mean(axis=0) - arx_process.theta) <= 3.5 * m.std.mean(axis=0) / 20)
    # The batch equals run-by-run fits: the same QR, so rounding only.
    single = arx_fit(u[7], e[7], x[7], DT, arx_process.orders)
    assert_allclose(m.theta[7], single.theta, rtol=1e-10)
    assert_allclose(m.P[7], single.P, rtol=1e-8)
    assert_allclose(m.run(7).frf(np.array([1.0, 2.0]))[0], single.frf(np.array([1.0, 2.0]))[0])


def test_qr_solution_equals_least_squares_reference(arx_process, arx_batch) -> None:
    u, e, x = (s[1] for s in arx_batch)
    m = arx_fit(u, e, x, DT, arx_process.orders)
    # The regression written out by hand, rows t = 6 .. n-1 (max lag 4 + 3 - 1 = 6).
    t0, n = 6, u.size
    cols = [-u[t0 - k : n - k] for k in (1, 2, 3)]
    cols += [e[t0 - k : n - k] for k in (2, 3)]
    cols += [-x[t0 - k : n - k] for k in (4, 5, 6)]
    phi = np.column_stack(cols)
    theta, rss, *_ = np.linalg.lstsq(phi, u[t0:], rcond=None)
    # Two solvers of one well-conditioned problem (condition ~10): rounding only.
    assert_allclose(m.theta, theta, rtol=1e-9)
    sigma2 = rss[0] / (phi.shape[0] - 8)
    # Well-conditioned, so the explicit inverse of the normal matrix is a fair reference.
    assert_allclose(m.P, sigma2 * np.linalg.inv(phi.T @ phi), rtol=1e-8)
    assert_allclose(m.loss, rss[0] / phi.shape[0], rtol=1e-10)
    # The one-step residuals are those of the hand-built regression.
    assert_allclose(m.residuals(u, e, x), u[t0:] - phi @ theta, atol=1e-12)
    # FPE of the fit, V (1 + p/N) / (1 - p/N) with V = loss, p = 8 (Akaike, Sec. IV.A).
    N = phi.shape[0]
    assert_allclose(m.criterion("fpe"), rss[0] / N * (N + 8) / (N - 8), rtol=1e-10)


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
    # candidates and reaches the same floor.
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
        # A sample std from 300 runs has a relative error of 1/sqrt(2*299) = 4.1 %, and the
        # largest deviation of 24 frequencies (x 2 for magnitude and phase) is about 2.5 of
        # them, 10 %. The ARX noise model is not the remnant's, so Eq. (16) has a systematic
        # part too: within 4.5 % (Hpe) and 6 % (Hpx) at 10,000 runs (the figures documented
        # with identification.paper.RECOMMENDED_ORDERS). 15 % covers both. (The -2 C3 of
        # Eq. 16 as printed would give 0.92-1.27 for Hpe and 0.89-1.09 for Hpx on these runs:
        # caught here only at Hpe's worst frequency; test_polynomial tests the sign itself.)
        assert_allclose(ratio_mag, 1.0, atol=0.15)
        assert_allclose(ratio_ph, 1.0, atol=0.15)
        # Averaged over the 24 frequencies the sampling error shrinks (neighbours are
        # correlated, so ~2 % rather than 4.1 / sqrt(24) %): within 5 %.
        assert abs(ratio_mag.mean() - 1) < 0.05
    s = fre.settings
    assert s["orders"] == dict(zip(ArxOrders._fields, RECOMMENDED_ORDERS, strict=True))
    assert s["dt"] == pytest.approx(0.1) and len(s["vaf_percent"]) == 300
    # The settings survive strict JSON: the estimate read back equals the one written.
    back = FrequencyResponseEstimate.from_json_dict(json.loads(dumps(fre.to_json_dict())))
    assert_allclose(back.Hpx, fre.Hpx, rtol=1e-15)
    assert back.settings == s


def test_arx_identify_searches_orders_per_run(paper_10hz) -> None:
    run = paper_10hz.run(0)
    fre = arx_identify(run)
    grid = fre.settings["grid"]
    o = fre.settings["orders"]
    assert o["na"] in grid["na"] and o["nk_e"] in grid["nk_e"] and o["nk_x"] in grid["nk_x"]
    assert fre.settings["criterion"] == "fpe" and fre.settings["orders_fixed"] is False
    # The estimate is the least-squares fit with the orders found (by construction).
    m = arx_fit(run.u, run.e, run.x, run.dt, tuple(o.values()))
    assert_allclose(fre.Hpe, m.frf(fre.omega)[0], rtol=1e-12)
    # The criterion is the search's, over its common rows (after the grid's longest lag).
    search = arx_order_search(run.u, run.e, run.x, run.dt)
    assert fre.settings["criterion_value"] == search.value and tuple(search.orders) == tuple(
        o.values()
    )
    # Orders chosen per run: two runs, two entries, the first that of run 0 alone.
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


def test_averaging_and_frequency_grid(paper_10hz, noise_free_episode, input_omega) -> None:
    fre = arx_identify(paper_10hz, orders=RECOMMENDED_ORDERS, average=True)
    assert fre.Hpe.shape == (24,) and fre.settings["averaged_runs"] == 300
    # Averaging is the time-domain mean of the runs (Sec. III.D), then one fit.
    avg = paper_10hz.average()
    m = arx_fit(avg.u, avg.e, avg.x, avg.dt, RECOMMENDED_ORDERS)
    assert_allclose(fre.Hpx, m.frf(fre.omega)[1], rtol=1e-12)
    # A user grid is sorted.
    w = np.array([3.0, 0.5, 1.0])
    assert_allclose(
        arx_identify(paper_10hz.run(0), orders=RECOMMENDED_ORDERS, omega=w).omega, np.sort(w)
    )
    # Without forcing-function definitions the default is the input frequencies detected in
    # ft and fd (Table 2's 24, as FC finds them), not a grid (the same frequencies
    # for every file format).
    ep = noise_free_episode
    bare = Episode(t=ep.t, dt=ep.dt, **{k: getattr(ep, k) for k in ("ft", "fd", "e", "u", "x")})
    fb = arx_identify(bare, orders=RECOMMENDED_ORDERS, resample_to=10.0, max_input_omega=16.4)
    assert_allclose(fb.omega, np.sort(np.r_[input_omega["fd"], input_omega["ft"]]), rtol=1e-12)
    # A record that is not whole periods (the resampled, trimmed one) has no detectable lines:
    # a clear error that asks for a grid.
    trimmed = Episode(
        t=paper_10hz.t,
        dt=0.1,
        **{k: getattr(paper_10hz, k)[0] for k in ("ft", "fd", "e", "u", "x")},
    )
    with pytest.raises(InputError, match=r"give omega=\.\.\. \[rad/s\] for a grid"):
        arx_identify(trimmed, orders=RECOMMENDED_ORDERS)


# ============================================================ VAF of a simulation
def test_simulated_vaf_marks_diverged_runs() -> None:
    u = np.sin(np.linspace(0, 10, 500))
    sims = np.stack([0.5 * u, np.full_like(u, np.inf)])
    # 1 - 0.25 for half the signal (Eq. A3); the diverged run gets -inf instead of an error.
    assert_allclose(simulated_vaf(np.stack([u, u]), sims), [75.0, -np.inf])
    assert simulated_vaf(u, u) == pytest.approx(100.0)


def test_names_stay_importable_from_identification_arx() -> None:
    # Every name of identification.arx.__all__ before the split into one module per concept.
    before = (
        "CRITERIA PAPER_MAX_INPUT_OMEGA RECOMMENDED_ORDERS RECOMMENDED_RATE ArxGrid ArxModel "
        "ArxOrders OrderSearch PemModel PemOrders WhitenessTest arx_fit arx_identify "
        "arx_order_search frf_variance input_omega pem_fit pem_identify resample_episode "
        "resample_signals vaf whiteness_test"
    ).split()
    import identification.order_search
    import identification.paper
    import identification.pem
    import identification.polynomial
    import identification.preprocessing
    import identification.whiteness

    homes = [
        identification.order_search,
        identification.paper,
        identification.pem,
        identification.polynomial,
        identification.preprocessing,
        identification.whiteness,
    ]
    for name in before:
        assert name in identification.arx.__all__
        obj = getattr(identification.arx, name)
        home = [m for m in homes if getattr(m, name, None) is obj]
        assert home or name in ("ArxModel", "ArxOrders", "arx_fit", "arx_identify", "vaf")
    assert identification.arx.vaf is vaf  # one VAF, Eq. (A3): identification.metrics
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        _ = identification.arx.nonexistent


# ============================================================ bad input
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_signals_are_refused(arx_process, bad: float) -> None:
    u, e, x = (s[0] for s in arx_process.simulate(np.random.default_rng(1), 1, 300))
    u = u.copy()
    u[10] = bad
    with pytest.raises(SignalError, match="signal 'u' contains 1 NaN or infinite values"):
        arx_fit(u, e, x, DT, arx_process.orders)


def test_constant_and_mismatched_signals_are_refused(arx_process) -> None:
    u, e, x = (s[0] for s in arx_process.simulate(np.random.default_rng(1), 1, 300))
    orders = arx_process.orders
    with pytest.raises(SignalError, match="signal 'e' is constant"):
        arx_fit(u, np.full_like(e, 0.3), x, DT, orders)
    with pytest.raises(SignalError, match="signals must all have the same shape"):
        arx_fit(u, e[:-1], x, DT, orders)
    with pytest.raises(SignalError, match=r"shape \(samples,\) or \(runs, samples\)"):
        arx_fit(u[None, None], e[None, None], x[None, None], DT, orders)
    with pytest.raises(SignalError, match="dt must be positive"):
        arx_fit(u, e, x, 0.0, orders)
    with pytest.raises(OrderError, match=r"orders must be \(na, nb_e, nb_x, nk_e, nk_x\); got 3"):
        arx_fit(u, e, x, DT, (1, 2, 3))
    with pytest.raises(OrderError, match="nb_e must be >= 1"):
        arx_fit(u, e, x, DT, (1, 0, 1, 0, 0))
    with pytest.raises(TypeError, match="na must be an integer"):
        arx_fit(u, e, x, DT, (1.5, 1, 1, 0, 0))


def test_orders_larger_than_the_data_are_refused(arx_process) -> None:
    u, e, x = (s[0] for s in arx_process.simulate(np.random.default_rng(1), 1, 60))
    with pytest.raises(OrderError, match="more parameters than data"):
        arx_fit(u, e, x, DT, (20, 20, 20, 0, 0))
    with pytest.raises(OrderError, match="needs lags up to 70 samples but the record has only 60"):
        arx_fit(u, e, x, DT, (1, 1, 1, 70, 0))
    # Noise-free data of a lower-order system make the regressors dependent.
    lag = np.r_[0.0, e[:-1]]
    with pytest.raises(OrderError, match="rank deficient"):
        arx_fit(u, e, e + lag, DT, (0, 2, 2, 0, 0))


def test_user_errors_are_mlid_errors(arx_process) -> None:
    from identification.errors import InputError, MlidError

    assert issubclass(OrderError, InputError) and issubclass(SignalError, InputError)
    assert issubclass(InputError, MlidError) and issubclass(InputError, ValueError)
    assert issubclass(ArxModel, identification.polynomial.PolynomialModel)
