"""Pilot-model parameter estimation (Sec. V.B.4), its CRLB (Eq. A4) and the crossover model."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from identification.errors import MlidError
from identification.fit import (
    FitSettings,
    PilotModelFit,
    PilotModelFitBatch,
    fit_crossover_model,
    fit_frequency_response,
    fit_pilot_model,
    fit_pilot_model_batch,
    pilot_model_frf,
    pilot_model_jacobian,
)
from identification.fit_settings import bound_sides
from identification.frf import FrequencyResponseEstimate
from identification.pilot_model import FIT_PARAMETER_NAMES, PilotModelParameters, hc_frf

#: Noise-free data of the model itself: the minimum is the truth. The solvers stop on relative
#: tolerances of 1e-10 on cost and step (FitSettings), which leaves the parameters within
#: about 1e-10 relative of the minimum; observed 1e-15.
EXACT_RTOL = 1e-8

#: Relative noise of the synthetic estimates: real and imaginary parts each N(0, (s |H|)^2).
NOISE = 0.05


@pytest.fixture(scope="module")
def omega24(input_omega: dict[str, np.ndarray]) -> np.ndarray:
    """The 24 input frequencies of Table 2, sorted [rad/s]."""
    return np.sort(np.concatenate([input_omega["fd"], input_omega["ft"]]))


@pytest.fixture(scope="module")
def off_start(true_params: PilotModelParameters) -> PilotModelParameters:
    """Every parameter 30 % off Table 1, the delays also 0.05 s off."""
    theta = true_params.fit_vector() * np.array([1.3, 0.7, 1.0, 0.7, 1.0, 1.3, 0.7])
    return true_params.with_fit_vector(theta + np.array([0, 0, 0.05, 0, -0.05, 0, 0]))


def noisy_estimates(
    params: PilotModelParameters, omega: np.ndarray, runs: int, level: float, seed: int
) -> tuple[np.ndarray, ...]:
    """``H_true + complex Gaussian noise``; the std of each part is ``level |H_true|``.

    At high signal-to-noise ratio that std is also the std of ``|H^|``, so the returned
    ``std_pe``, ``std_px`` are the true ``sigma_|H|`` by construction.
    """
    rng = np.random.default_rng(seed)
    hpe, hpx = params.Hpe(omega), params.Hpx(omega)
    std_pe, std_px = level * np.abs(hpe), level * np.abs(hpx)

    def noise(std: np.ndarray) -> np.ndarray:
        return std * (
            rng.standard_normal((runs, omega.size)) + 1j * rng.standard_normal((runs, omega.size))
        )

    return hpe + noise(std_pe), hpx + noise(std_px), std_pe, std_px


# ------------------------------------------------------------------------------ model
# (the model FRF itself is checked against python-control in test_pilot_model_frf.py)
@pytest.mark.parametrize("scale", [1.0, 0.6, 1.7])
def test_analytic_jacobian_matches_finite_differences(true_params, omega24, scale):
    theta = true_params.fit_vector() * scale
    _, _, dpe, dpx = pilot_model_jacobian(theta, omega24)
    for i in range(len(FIT_PARAMETER_NAMES)):
        h = 1e-6 * max(abs(theta[i]), 1e-2)
        up, down = theta.copy(), theta.copy()
        up[i] += h
        down[i] -= h
        pe_up, px_up = pilot_model_frf(up, omega24)
        pe_dn, px_dn = pilot_model_frf(down, omega24)
        # central differences: truncation O(h^2) ~ 1e-12 relative, rounding ~ eps/h ~ 1e-10
        for analytic, fd in (
            (dpe[:, i], (pe_up - pe_dn) / (2 * h)),
            (dpx[:, i], (px_up - px_dn) / (2 * h)),
        ):
            scale_ = max(np.max(np.abs(fd)), 1e-300)
            assert_allclose(analytic, fd, rtol=1e-6, atol=1e-7 * scale_)


def test_jacobian_is_vectorised(true_params, omega24):
    theta = np.stack([true_params.fit_vector(), 1.1 * true_params.fit_vector()])
    hpe, hpx, dpe, dpx = pilot_model_jacobian(theta, omega24)
    assert hpe.shape == hpx.shape == (2, 24) and dpe.shape == (2, 24, 7) and dpx.shape == (2, 24, 7)
    # Hpe does not depend on Km, tau_m; Hpx not on Kv, tau_vl, tau_v (exact zeros)
    assert np.all(dpe[..., 3:5] == 0) and np.all(dpx[..., 0:3] == 0)


# ------------------------------------------------------------------ Table 1 recovery
@pytest.mark.parametrize("multistart", [True, False])
def test_fit_recovers_table1_at_input_frequencies(true_params, omega24, off_start, multistart):
    fit = fit_pilot_model(
        omega24,
        true_params.Hpe(omega24),
        true_params.Hpx(omega24),
        start=off_start,
        settings=FitSettings(multistart=multistart),
    )
    assert_allclose(fit.theta, true_params.fit_vector(), rtol=EXACT_RTOL)
    assert fit.converged
    assert fit.settings["weights"] == "unit"
    # VAF of an exact fit: 100 % up to the rounding of the residual sum
    assert_allclose([fit.vaf_Hpe, fit.vaf_Hpx], 100.0, atol=1e-9)


def test_batch_fit_recovers_table1_on_a_dense_grid(true_params, off_start):
    omega = np.geomspace(0.1, 20.0, 200)
    hpe, hpx = true_params.Hpe(omega), true_params.Hpx(omega)
    for settings in (FitSettings(), FitSettings(multistart=False)):
        fit = fit_pilot_model_batch(omega, hpe[None], hpx[None], start=off_start, settings=settings)
        assert_allclose(fit.theta[0], true_params.fit_vector(), rtol=EXACT_RTOL)
        assert fit.converged[0]


def test_fit_without_start_uses_the_grid(true_params, omega24):
    """The variable-projection grid alone finds the basin of the truth (no user start)."""
    fit = fit_pilot_model_batch(
        omega24, true_params.Hpe(omega24)[None], true_params.Hpx(omega24)[None]
    )
    assert_allclose(fit.theta[0], true_params.fit_vector(), rtol=EXACT_RTOL)
    assert fit.settings["n_starts"] == FitSettings().n_refine  # no user start: grid points only


#: Pilots unlike Table 1 (other gains, lead, delays, a neuromuscular mode inside, below and
#: above the default start grid of 6-24 rad/s, other vestibular constants); theta in
#: FIT_PARAMETER_NAMES order (Kv, tau_vl, tau_v, Km, tau_m, zeta_nm, omega_nm).
OTHER_PILOTS = [
    PilotModelParameters(tau_v1=0.2, tau_v2=4.0).with_fit_vector(
        [0.4, 0.8, 0.2, 0.5, 0.15, 0.6, 8.0]
    ),
    PilotModelParameters().with_fit_vector([0.08, 5.0, 0.45, 3.0, 0.4, 0.2, 20.0]),
    PilotModelParameters().with_fit_vector([1.2, 0.3, 0.12, 0.2, 0.1, 0.9, 30.0]),
]


@pytest.mark.parametrize("pilot", OTHER_PILOTS)
@pytest.mark.parametrize("omega", [np.geomspace(0.5, 25, 20), np.geomspace(0.2, 10, 15)])
def test_fit_recovers_pilots_other_than_table1(pilot, omega):
    """Default settings, no start, another band: the fit does not lean on Table 1."""
    fit = fit_pilot_model_batch(
        omega,
        pilot.Hpe(omega)[None],
        pilot.Hpx(omega)[None],
        tau_v1=pilot.tau_v1,
        tau_v2=pilot.tau_v2,
    )
    assert_allclose(fit.theta[0], pilot.fit_vector(), rtol=EXACT_RTOL)
    assert fit.converged[0]


def test_held_vestibular_constants_are_used(true_params, omega24):
    other = dataclasses.replace(true_params, tau_v1=0.2, tau_v2=4.0)
    fit = fit_pilot_model(omega24, other.Hpe(omega24), other.Hpx(omega24), tau_v1=0.2, tau_v2=4.0)
    assert (fit.parameters.tau_v1, fit.parameters.tau_v2) == (0.2, 4.0)
    assert_allclose(fit.theta, other.fit_vector(), rtol=EXACT_RTOL)
    # holding Table 1's constants instead, the same data cannot be fitted exactly: the
    # residual is of the order of the Hv difference, not of rounding (observed chi^2 13
    # against 1e-28)
    table1 = fit_pilot_model(omega24, other.Hpe(omega24), other.Hpx(omega24))
    assert table1.parameters.tau_v1 == 0.10 and table1.cost > 1.0 > 1e-20 > fit.cost


# --------------------------------------------------------------- batch against scipy
def test_batched_fit_agrees_with_scipy_per_run(true_params, omega24):
    hpe, hpx, spe, spx = noisy_estimates(true_params, omega24, runs=4, level=0.1, seed=3)
    batch = fit_pilot_model_batch(omega24, hpe, hpx, spe, spx)
    for i in range(4):
        single = fit_pilot_model(omega24, hpe[i], hpx[i], spe, spx)
        # both stop on relative tolerances 1e-10 of cost and step; observed agreement ~1e-8
        assert_allclose(batch.theta[i], single.theta, rtol=1e-6)
        assert_allclose(batch.cost[i], single.cost, rtol=1e-9)
        assert_allclose(
            [batch.run(i).crlb[n] for n in FIT_PARAMETER_NAMES],
            [single.crlb[n] for n in FIT_PARAMETER_NAMES],
            rtol=1e-5,
        )


# ------------------------------------------------------------------------- CRLB, Eq. (A4)
@pytest.fixture(scope="module")
def monte_carlo(true_params, omega24):
    hpe, hpx, spe, spx = noisy_estimates(true_params, omega24, runs=400, level=NOISE, seed=11)
    fits = fit_pilot_model_batch(omega24, hpe, hpx, spe, spx)
    return fits, spe, spx


def test_crlb_is_the_spread_of_the_estimates(monte_carlo, true_params):
    """Sample std of 400 fits vs sqrt(CRLB) ("fisher" normalisation)."""
    fits, _, _ = monte_carlo
    assert fits.converged.all()
    ratio = fits.theta.std(axis=0, ddof=1) / np.sqrt(np.median(fits.crlb, axis=0))
    # the sample std of 400 draws has a relative std of 1/sqrt(2 * 399) = 3.5 %, and at 5 %
    # noise the problem is close to linear (bias < 1 %): 0.86..1.14 is 4 sigma
    assert_allclose(ratio, 1.0, atol=0.14)
    # the fits are unbiased to a fraction of their spread
    bias = fits.theta.mean(axis=0) - true_params.fit_vector()
    assert np.all(np.abs(bias) < 0.25 * fits.theta.std(axis=0))


def test_cost_is_chi_square(monte_carlo):
    """With the true sigma the weighted cost is chi^2 with 4 Nf - 7 = 89 degrees of freedom."""
    fits, _, _ = monte_carlo
    # mean of 400 chi^2(89) draws: std sqrt(2 * 89 / 400) = 0.67; 3 is 4.5 sigma
    assert_allclose(fits.cost.mean(), 89.0, atol=3.0)


def test_paper_normalisation_is_nf_over_2_larger(true_params, omega24):
    hpe, hpx, spe, spx = noisy_estimates(true_params, omega24, runs=1, level=NOISE, seed=5)
    fisher = fit_pilot_model(omega24, hpe[0], hpx[0], spe, spx)
    paper = fit_pilot_model(
        omega24, hpe[0], hpx[0], spe, spx, settings=FitSettings(crlb_normalisation="paper")
    )
    for n in FIT_PARAMETER_NAMES:
        # same fit, the bound only differs by the factor Nf / 2 = 12 (module notes)
        assert_allclose(paper.crlb[n], 12.0 * fisher.crlb[n], rtol=1e-12)
        assert_allclose(fisher.crlb_std[n] ** 2, fisher.crlb[n], rtol=1e-12)


def test_unit_weight_crlb_uses_the_residual_variance(true_params, omega24):
    """Without std the bound is scaled by chi^2 / (4 Nf - 7); with a constant true noise std
    it then matches the bound computed with that std."""
    sigma = 0.004
    rng = np.random.default_rng(7)
    runs = 50
    hpe = true_params.Hpe(omega24) + sigma * (
        rng.standard_normal((runs, 24)) + 1j * rng.standard_normal((runs, 24))
    )
    hpx = true_params.Hpx(omega24) + sigma * (
        rng.standard_normal((runs, 24)) + 1j * rng.standard_normal((runs, 24))
    )
    unit = fit_pilot_model_batch(omega24, hpe, hpx)
    known = fit_pilot_model_batch(omega24, hpe, hpx, np.full(24, sigma), np.full(24, sigma))
    assert unit.settings["weights"] == "unit" and known.settings["weights"] == "1/std_mag"
    assert_allclose(unit.theta, known.theta, rtol=1e-6)  # same weights up to a constant
    # the mean of 50 residual variances chi^2(89)/89 has a relative std of 2 %: 10 % is 5 sigma
    assert_allclose(np.mean(unit.crlb / known.crlb, axis=0), 1.0, rtol=0.1)


def test_residual_scaling_corrects_understated_std(true_params, omega24):
    """Weights from a std half the true one: chi^2 is 4 times too large, and the scaled bound
    equals the bound with the true std (the unscaled one is 4 times too small)."""
    hpe, hpx, spe, spx = noisy_estimates(true_params, omega24, runs=50, level=NOISE, seed=8)
    true_std = fit_pilot_model_batch(omega24, hpe, hpx, spe, spx)
    scaled = fit_pilot_model_batch(
        omega24, hpe, hpx, spe / 2, spx / 2, settings=FitSettings(crlb_residual_scaling=True)
    )
    # the mean of 50 reduced chi-squares (89 dof) has a relative std of 2 %: 10 % is 5 sigma
    assert_allclose(np.mean(scaled.crlb / true_std.crlb, axis=0), 1.0, rtol=0.1)


def test_crlb_is_nan_where_information_is_singular(true_params):
    """One frequency gives 4 residuals for 7 parameters: the information matrix has rank 4."""
    omega = np.array([2.0])
    fit = fit_pilot_model_batch(omega, true_params.Hpe(omega)[None], true_params.Hpx(omega)[None])
    assert np.all(np.isnan(fit.crlb))


# ----------------------------------------------------------------------------- results
def test_mean_absolute_error_is_table3_statistic(true_params):
    truth = true_params.fit_vector()
    theta = np.stack([truth * 1.1, truth * 0.7])
    batch = PilotModelFitBatch(
        theta=theta,
        crlb=np.ones((2, 7)),
        cost=np.zeros(2),
        vaf_Hpe=np.full(2, 100.0),
        vaf_Hpx=np.full(2, 100.0),
        converged=np.ones(2, bool),
        n_iterations=np.ones(2, np.int64),
    )
    # errors of +10 % and -30 % average to 20 % of each true value (hand computed)
    assert_allclose(list(batch.mean_absolute_error(true_params).values()), 0.2 * truth, rtol=1e-12)
    assert batch.run(1).parameters.Kv == pytest.approx(0.7 * truth[0])
    assert batch.parameter("Km").shape == (2,)
    with pytest.raises(KeyError, match="unknown parameter"):
        batch.parameter("Kp")


def test_json_round_trip_and_extra_keys(true_params, omega24):
    fit = fit_pilot_model(omega24, true_params.Hpe(omega24), true_params.Hpx(omega24))
    d = fit.to_json_dict()
    assert set(d["parameters"]) == set(FIT_PARAMETER_NAMES) == set(d["crlb"])
    d["crossover_rad_s"] = 2.07  # room for the caller's additions
    d["phase_margin_deg"] = 36.6
    back = PilotModelFit.from_json_dict(json.loads(json.dumps(d)))
    assert back.parameters == fit.parameters
    assert back.crlb == fit.crlb and back.cost == fit.cost  # JSON floats round-trip exactly
    assert back.settings == fit.settings
    with pytest.raises(MlidError, match="lacks"):
        PilotModelFit.from_json_dict({"parameters": d["parameters"]})


def _strict_loads(text: str):
    def refuse(name: str):
        raise AssertionError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def test_json_writes_nan_as_null_and_reads_it_back(true_params):
    """One frequency: the information matrix is singular and every bound NaN."""
    omega = np.array([2.0])
    batch = fit_pilot_model_batch(omega, true_params.Hpe(omega)[None], true_params.Hpx(omega)[None])
    assert np.all(np.isnan(batch.crlb))
    single = batch.run(0)
    for obj, cls in ((single, PilotModelFit), (batch, PilotModelFitBatch)):
        text = json.dumps(obj.to_json_dict(), allow_nan=False)  # strict: no NaN token
        d = _strict_loads(text)
        assert d["crlb"]["Kv"] in (None, [None])
        back = cls.from_json_dict(d)
        if cls is PilotModelFit:
            assert all(math.isnan(v) for v in back.crlb.values())
            assert back.parameters == single.parameters
        else:
            assert np.all(np.isnan(back.crlb))
            assert np.array_equal(back.theta, batch.theta)
            assert np.array_equal(back.converged, batch.converged)
            assert (back.tau_v1, back.tau_v2) == (batch.tau_v1, batch.tau_v2)


def test_fit_of_frequency_response_estimate_dispatches(true_params, omega24):
    hpe, hpx, spe, spx = noisy_estimates(true_params, omega24, runs=3, level=NOISE, seed=2)
    est = FrequencyResponseEstimate(omega24, hpe, hpx, std_mag_Hpe=spe, std_mag_Hpx=spx)
    batch = fit_frequency_response(est)
    single = fit_frequency_response(est.run(1))
    assert isinstance(batch, PilotModelFitBatch) and isinstance(single, PilotModelFit)
    assert_allclose(batch.theta[1], single.theta, rtol=1e-6)  # as in the scipy agreement test
    assert single.settings["weights"] == "1/std_mag"


def _true_crossover(params: PilotModelParameters, response: str) -> tuple[float, float]:
    """Crossover [rad/s] and phase margin [deg] of ``H Hc`` of the model, by Brent's method."""
    H = getattr(params, response)
    wc = brentq(lambda w: abs(H(w) * hc_frf(w)) - 1, 0.3, 5, xtol=1e-14)
    return wc, 180.0 + np.degrees(np.angle(H(wc) * hc_frf(wc)))


def test_fitted_crossovers(true_params, omega24):
    """Crossovers of a fit to noise-free data equal those of the true model."""
    fit = fit_pilot_model(omega24, true_params.Hpe(omega24), true_params.Hpx(omega24))
    co = fit.crossovers()
    for resp in ("Hpe", "Hpx"):
        wc, pm = _true_crossover(true_params, resp)
        # the fitted parameters equal the truth to EXACT_RTOL; the crossover moves with them
        assert_allclose(co[resp].omega_c, wc, rtol=1e-6)
        assert_allclose(co[resp].phase_margin_deg, pm, atol=1e-5)
    batch = fit_pilot_model_batch(
        omega24, true_params.Hpe(omega24)[None], true_params.Hpx(omega24)[None]
    )
    cb = batch.crossovers()
    # dense 4000-point grid interpolation vs Brent root: < 1e-5 rad/s, 1e-3 deg
    assert_allclose(cb["Hpe"].omega_c, [co["Hpe"].omega_c], atol=1e-5)
    assert_allclose(cb["Hpe"].phase_margin_deg, [co["Hpe"].phase_margin_deg], atol=1e-3)


# ------------------------------------------------------------------------ on a bound
#: Bounds that exclude Table 1's tau_vl (2.93 s) from above and Km (1.59) from below: the
#: data are the model's own, so the unbounded minimum (the truth) lies outside the box and
#: the bounded fit must end on those two bounds, on no other.
TIGHT = FitSettings(bounds={"tau_vl": (0.0, 2.0), "Km": (1.8, 100.0)})


def test_bound_sides_by_hand():
    lower, upper = np.array([0.0, 1.0]), np.array([10.0, 2.0])
    theta = np.array(
        [
            [0.0, 2.0],  # on the lower, on the upper bound
            [0.5e-5, 2.0 - 0.5e-6],  # half of 1e-6 of each range (10 and 1) inside
            [2e-5, 2.0 - 2e-6],  # twice 1e-6 of each range inside: on neither
            [np.nan, 1.5],  # NaN (a failed fit) is on no bound
        ]
    )
    sides = bound_sides(theta, lower, upper, 1e-6)
    np.testing.assert_array_equal(sides, [[-1, 1], [-1, 1], [0, 0], [0, 0]])
    assert sides.dtype == np.int8


@pytest.mark.parametrize("solver", ["scipy", "batched"])
def test_parameters_held_by_a_bound_are_flagged(true_params, omega24, solver):
    hpe, hpx = true_params.Hpe(omega24), true_params.Hpx(omega24)
    if solver == "scipy":
        fit = fit_pilot_model(omega24, hpe, hpx, settings=TIGHT)
    else:
        batch = fit_pilot_model_batch(omega24, hpe[None], hpx[None], settings=TIGHT)
        np.testing.assert_array_equal(batch.any_on_bound, [True])
        fit = batch.run(0)
    assert fit.parameters.tau_vl == pytest.approx(2.0, abs=1e-9)  # on the bound, to rounding
    assert fit.parameters.Km == pytest.approx(1.8, abs=1e-9)
    assert fit.on_bound == {n: n in ("tau_vl", "Km") for n in FIT_PARAMETER_NAMES}
    assert fit.any_on_bound and fit.at_bounds == {"tau_vl": "upper", "Km": "lower"}
    # The same data within the default bounds: the fit is the truth, on no bound.
    free = fit_pilot_model(omega24, hpe, hpx)
    assert not free.any_on_bound and free.at_bounds == {}


def test_bound_flags_in_json_and_from_older_files(true_params, omega24):
    hpe, hpx = true_params.Hpe(omega24), true_params.Hpx(omega24)
    fit = fit_pilot_model(omega24, hpe, hpx, settings=TIGHT)
    d = _strict_loads(json.dumps(fit.to_json_dict(), allow_nan=False))
    assert d["on_bound"]["tau_vl"] is True and d["on_bound"]["Kv"] is False
    assert d["any_on_bound"] is True and d["at_bounds"] == {"tau_vl": "upper", "Km": "lower"}
    assert PilotModelFit.from_json_dict(d).on_bound == fit.on_bound
    # A file of an older version has no flags: they follow from its parameters and bounds.
    older = {k: v for k, v in d.items() if k not in ("on_bound", "any_on_bound", "at_bounds")}
    assert PilotModelFit.from_json_dict(older).on_bound == fit.on_bound
    batch = fit_pilot_model_batch(omega24, np.stack([hpe, hpe]), np.stack([hpx, hpx]))
    tight = fit_pilot_model_batch(omega24, hpe[None], hpx[None], settings=TIGHT)
    for b in (batch, tight):
        back = PilotModelFitBatch.from_json_dict(json.loads(json.dumps(b.to_json_dict())))
        np.testing.assert_array_equal(back.on_bound, b.on_bound)
    np.testing.assert_array_equal(batch.any_on_bound, [False, False])


def test_mean_absolute_error_off_bounds(true_params):
    truth = true_params.fit_vector()
    theta = np.stack([truth * 1.1, truth * 0.7, truth])
    theta[2, 1] = 20.0  # the third run's tau_vl on its default upper bound
    batch = PilotModelFitBatch(
        theta=theta,
        crlb=np.ones((3, 7)),
        cost=np.zeros(3),
        vaf_Hpe=np.full(3, 100.0),
        vaf_Hpx=np.full(3, 100.0),
        converged=np.ones(3, bool),
        n_iterations=np.ones(3, np.int64),
    )
    # flags found from theta and the default bounds: only run 2's tau_vl
    np.testing.assert_array_equal(batch.any_on_bound, [False, False, True])
    # the first two runs: +10 % and -30 % average to 20 % of each true value (hand computed)
    off = batch.mean_absolute_error(true_params, off_bounds=True)
    assert_allclose(list(off.values()), 0.2 * truth, rtol=1e-12)
    every = batch.mean_absolute_error(true_params)
    assert every["tau_vl"] == pytest.approx((0.4 * truth[1] + 20.0 - truth[1]) / 3, rel=1e-12)


# --------------------------------------------------------------------------- bad input
def test_bad_input_is_rejected(true_params, omega24, off_start):
    """User errors are MlidError (and ValueError), with a message naming the argument."""
    hpe, hpx = true_params.Hpe(omega24), true_params.Hpx(omega24)
    with pytest.raises(MlidError, match="Hpe must have shape"):
        fit_pilot_model(omega24, hpe[:-1], hpx)
    with pytest.raises(ValueError, match="Hpe must have shape"):
        fit_pilot_model(omega24, hpe[:-1], hpx)
    with pytest.raises(ValueError, match="Hpe must have shape"):
        fit_pilot_model_batch(omega24, hpe, hpx)  # no runs axis
    with pytest.raises(ValueError, match="same shape"):
        fit_pilot_model_batch(omega24, np.stack([hpe, hpe]), hpx[None])
    with pytest.raises(ValueError, match="1 NaN"):
        fit_pilot_model(omega24, np.where(np.arange(24) == 3, np.nan, hpe), hpx)
    with pytest.raises(ValueError, match="positive and finite"):
        fit_pilot_model(omega24, hpe, hpx, np.zeros(24), np.ones(24))
    with pytest.raises(ValueError, match="both std_Hpe and std_Hpx"):
        fit_pilot_model(omega24, hpe, hpx, np.ones(24))
    with pytest.raises(ValueError, match="std_Hpx must have shape"):
        fit_pilot_model(omega24, hpe, hpx, np.ones(24), np.ones(5))
    with pytest.raises(ValueError, match="omega must be positive"):
        fit_pilot_model(-omega24, hpe, hpx)
    with pytest.raises(ValueError, match=r"start lies outside the bounds: tau_v=0\.37"):
        fit_pilot_model(
            omega24, hpe, hpx, start=off_start, settings=FitSettings(bounds={"tau_v": (0, 0.3)})
        )
    with pytest.raises(TypeError, match="start must be PilotModelParameters"):
        fit_pilot_model(omega24, hpe, hpx, start=off_start.fit_vector())
    with pytest.raises(ValueError, match="low < high"):
        FitSettings(bounds={"Kv": (1.0, 0.5)})
    with pytest.raises(ValueError, match="unknown parameters"):
        FitSettings(bounds={"tau_v1": (0.0, 1.0)})
    with pytest.raises(ValueError, match="must be >= 0 s"):
        FitSettings(bounds={"tau_m": (-0.1, 1.0)})
    with pytest.raises(ValueError, match="crlb_normalisation"):
        FitSettings(crlb_normalisation="half")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"bound_tolerance must lie in \[0, 0\.5\)"):
        FitSettings(bound_tolerance=0.5)
    with pytest.raises(TypeError, match="FrequencyResponseEstimate"):
        fit_frequency_response({"omega": omega24})  # type: ignore[arg-type]


# --------------------------------------------------------------------- crossover model
def test_crossover_model_is_exact_on_its_own_response():
    omega = np.geomspace(0.5, 8.0, 30)
    K, tau = 2.5, 0.3
    L = K * np.exp(-1j * omega * tau) / (1j * omega)
    fit = fit_crossover_model(omega, L)
    # linear least squares on an exact model: rounding only
    assert_allclose([fit.K, fit.tau, fit.omega_c], [K, tau, K], rtol=1e-12)
    assert_allclose(fit.phase_margin_deg, 90 - np.degrees(K * tau), rtol=1e-12)
    # vectorised over runs
    both = fit_crossover_model(omega, np.stack([L, 2 * L]))
    assert_allclose(both.K, [K, 2 * K], rtol=1e-12)


def test_crossover_model_of_table1(true_params):
    """Near crossover ``Hpe Hc`` behaves as ``K e^{-j w tau} / (j w)``: fitted over +-10 % of
    the exact crossover (Brent's method on the model), the model gives it back."""
    wc, pm = _true_crossover(true_params, "Hpe")
    omega = np.geomspace(0.1, 20, 2000)
    L = true_params.Hpe(omega) * hc_frf(omega)
    near = fit_crossover_model(omega, L, band=(0.9 * wc, 1.1 * wc))
    # a local approximation, not an identity: the lead and neuromuscular dynamics bend |L|
    # and the phase over the band (observed errors 0.016 % and 0.03 deg); 0.1 % and 0.1 deg
    # bound that approximation error
    assert_allclose(near.omega_c, wc, rtol=1e-3)
    assert_allclose(near.phase_margin_deg, pm, atol=0.1)
    with pytest.raises(MlidError, match="fewer than 2"):
        fit_crossover_model(omega, L, band=(30.0, 40.0))
