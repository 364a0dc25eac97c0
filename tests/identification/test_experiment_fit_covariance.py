"""The fitted parameters' covariance from an estimate's joint covariance (the sandwich of
identification.fit.parameter_covariance) and the ARX estimate's joint covariance
(identification.pipeline.arx_frf_covariance): known answers by construction."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from identification.errors import InputError
from identification.fit import fit_pilot_model, fit_pilot_model_batch, parameter_covariance
from identification.frf import FrequencyResponseEstimate
from identification.pilot_model import FIT_PARAMETER_NAMES, PilotModelParameters
from identification.pipeline import arx_frf_covariance, identify
from identification.recipe import IdentificationSettings

OMEGA = np.geomspace(0.38, 16.3, 24)  # the band of Table 2's input frequencies [rad/s]
LEVEL = 0.02  # relative error level: small enough for the fit to be linear in the errors


def _estimate(p: PilotModelParameters, hpe, hpx, spe, spx) -> FrequencyResponseEstimate:
    return FrequencyResponseEstimate(
        omega=OMEGA, Hpe=hpe, Hpx=hpx, method="test", std_mag_Hpe=spe, std_mag_Hpx=spx
    )


def test_independent_errors_give_the_crlb(true_params: PilotModelParameters) -> None:
    # With C = diag(sigma^2) for every real and imaginary part (what Eq. (A4) assumes) the
    # sandwich is F^-1, the bound of crlb_normalisation="fisher", by construction.
    hpe, hpx = true_params.Hpe(OMEGA), true_params.Hpx(OMEGA)
    spe, spx = LEVEL * np.abs(hpe), LEVEL * np.abs(hpx)
    fit = fit_pilot_model(OMEGA, hpe, hpx, spe, spx)
    C = np.diag(np.concatenate([spe, spe, spx, spx]) ** 2)
    cov = parameter_covariance(fit, _estimate(true_params, hpe, hpx, spe, spx), C)
    # the same Jacobian at the same point, inverted two ways (eigen- vs. LU): rounding only
    assert_allclose(np.diag(cov), [fit.crlb[n] for n in FIT_PARAMETER_NAMES], rtol=1e-6)


def test_correlated_errors_spread_by_the_sandwich_not_by_the_bound(
    true_params: PilotModelParameters,
) -> None:
    # Errors smooth over frequency and shared by Hpe and Hpx, as a parametric estimate's are:
    # 6 random coefficients on smooth functions of log(omega), for both responses at once.
    rng = np.random.default_rng(5)
    hpe, hpx = true_params.Hpe(OMEGA), true_params.Hpx(OMEGA)
    x = np.log(OMEGA / OMEGA[0]) / np.log(OMEGA[-1] / OMEGA[0])
    basis = np.array([np.cos(np.pi * k * x) for k in range(3)])  # (3, nf)
    B = []
    for k in range(3):
        for phase in (1.0, 1j):
            d = LEVEL * basis[k] * phase
            B.append(np.concatenate([(d * hpe).real, (d * hpe).imag, (d * hpx).real,
                                     (d * hpx).imag]))  # fmt: skip
    Bm = np.array(B).T  # (4 nf, 6): r = Bm z, z ~ N(0, I)
    runs = 400
    r = rng.standard_normal((runs, Bm.shape[1])) @ Bm.T
    nf = OMEGA.size
    e_pe = r[:, :nf] + 1j * r[:, nf : 2 * nf]
    e_px = r[:, 2 * nf : 3 * nf] + 1j * r[:, 3 * nf :]
    spe, spx = LEVEL * np.abs(hpe), LEVEL * np.abs(hpx)  # the fit's weights
    fits = fit_pilot_model_batch(OMEGA, hpe + e_pe, hpx + e_px, spe, spx)
    assert fits.converged.all()
    exact = fit_pilot_model(OMEGA, hpe, hpx, spe, spx)
    cov = parameter_covariance(exact, _estimate(true_params, hpe, hpx, spe, spx), Bm @ Bm.T)
    spread = fits.theta.std(axis=0, ddof=1)
    # the sample std of 400 draws has a relative std of 3.5 %; at 2 % errors the fit is close
    # to linear: 0.86..1.14 is 4 sigma (as the CRLB's own Monte Carlo test in test_fit.py)
    assert_allclose(spread / np.sqrt(np.diag(cov)), 1.0, atol=0.14)
    # the bound, which takes the 96 parts as independent, is far below the spread here
    # (observed ratios 2.0-4.9 with this seed: six random numbers move all 48 complex values;
    # 1.5 leaves room for the 3.5 % sampling error of the spread)
    assert np.all(spread / np.sqrt(np.median(fits.crlb, axis=0)) > 1.5)


def test_the_fits_own_weights_and_frequencies(true_params: PilotModelParameters) -> None:
    # A fit made with unit weights is propagated with unit weights, whatever std the estimate
    # passed in carries; an estimate at other frequencies than the fit's is refused.
    hpe, hpx = true_params.Hpe(OMEGA), true_params.Hpx(OMEGA)
    spe, spx = LEVEL * np.abs(hpe), LEVEL * np.abs(hpx)
    unit_fit = fit_pilot_model(OMEGA, hpe, hpx)
    C = np.diag(np.concatenate([spe, spe, spx, spx]) ** 2)
    with_std = parameter_covariance(unit_fit, _estimate(true_params, hpe, hpx, spe, spx), C)
    without = parameter_covariance(unit_fit, _estimate(true_params, hpe, hpx, None, None), C)
    assert_allclose(with_std, without, rtol=0, atol=0)  # the same arithmetic: bit for bit
    half = slice(0, OMEGA.size // 2)
    fewer = FrequencyResponseEstimate(
        omega=OMEGA[half], Hpe=hpe[half], Hpx=hpx[half], method="test"
    )
    with pytest.raises(InputError, match="fit was made at"):
        parameter_covariance(unit_fit, fewer, C[: 2 * OMEGA.size, : 2 * OMEGA.size])


def test_covariance_shape_is_checked(true_params: PilotModelParameters) -> None:
    hpe, hpx = true_params.Hpe(OMEGA), true_params.Hpx(OMEGA)
    fit = fit_pilot_model(OMEGA, hpe, hpx)
    with pytest.raises(InputError, match=r"covariance must be a finite \(96, 96\) matrix"):
        parameter_covariance(fit, _estimate(true_params, hpe, hpx, None, None), np.eye(48))


@pytest.fixture(scope="module")
def averaged(paper_runs):
    """The paper's runs averaged and identified by ARX with the default recipe."""
    return identify(paper_runs, IdentificationSettings.default().replace(average=True))


def test_arx_frf_covariance_holds_eq16_on_its_diagonal(averaged) -> None:
    # Var|H| of Eq. (16) is the joint covariance projected on the direction of H; two
    # computations of the same first-order expansion: rounding only.
    est = averaged.arx.estimate
    C = arx_frf_covariance(averaged.arx)
    nf = est.omega.size
    for k, (H, std) in enumerate(((est.Hpe, est.std_mag_Hpe), (est.Hpx, est.std_mag_Hpx))):
        rr = np.diag(C)[2 * k * nf : (2 * k + 1) * nf]
        ii = np.diag(C)[(2 * k + 1) * nf : (2 * k + 2) * nf]
        ri = np.diag(C[2 * k * nf : (2 * k + 1) * nf, (2 * k + 1) * nf : (2 * k + 2) * nf])
        var = (H.real**2 * rr + 2 * H.real * H.imag * ri + H.imag**2 * ii) / np.abs(H) ** 2
        assert_allclose(np.sqrt(var), std, rtol=1e-9)
    # symmetric and positive semi-definite of rank at most the number of coefficients
    assert_allclose(C, C.T, rtol=0, atol=1e-12 * np.abs(C).max())
    p = averaged.arx.model.theta.shape[-1]
    assert np.linalg.matrix_rank(C, tol=1e-9 * np.abs(C).max()) <= p
