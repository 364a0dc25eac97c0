"""The joint covariance of FC estimates (identification.fourier_covariance) against known answers.

* The linearisation: the covariance's Jacobian equals central finite differences of the FC
  solve (Eqs. 2, 3) along the remnant's direction, for every interpolation scheme.
* The paper's error decomposition (module notes of identification.fourier_uncertainty): on
  coefficients whose closed-loop responses are constant over frequency every scheme
  interpolates exactly, and the covariance must equal the first-order terms of Eqs. (5), (7)
  (variances), their Hpe-Hpx cross term and the neighbours' shared interpolated noise.
* A periodic white remnant (300 runs of the continuous loop solved bin by bin): the model's
  assumptions hold by construction, so the predicted covariance must match the Monte Carlo
  covariance of the estimates to within what 300 runs resolve.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest
from numpy.testing import assert_allclose

from identification import Episode, PilotModelParameters
from identification.fourier import (
    INTERPOLATIONS,
    FourierCoefficients,
    FourierIdentificationError,
    fc_frequency_response,
    fc_identify,
    fourier_coefficients,
    input_frequencies,
    interpolation_weights,
    signal_to_noise,
)
from identification.fourier_covariance import (
    fc_estimate_covariance,
    fc_frf_covariance,
    interpolation_jacobian,
    neighbour_noise_covariance,
)
from identification.pilot_model import hc_frf
from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET

Loop = Callable[..., Episode]


def _coefficients(ep: Episode) -> FourierCoefficients:
    fr = input_frequencies(ep.ft, ep.fd, ep.dt)
    return fourier_coefficients(ep.ft, ep.fd, ep.e, ep.u, ep.x, fr)


@pytest.fixture(scope="module")
def one_run(periodic_loop: Loop, true_params: PilotModelParameters) -> FourierCoefficients:
    """One run of the periodic loop with a remnant (first run of 2)."""
    ep = periodic_loop(
        true_params, PAPER_TARGET, PAPER_DISTURBANCE, runs=2, remnant_std=0.12, seed=7
    )
    c = _coefficients(ep)
    one = {s: getattr(c, s)[0] for s in ("ft", "fd", "e", "u", "x", "u_neighbour_power")}
    return dataclasses.replace(c, **one)


@pytest.mark.parametrize("interpolation", INTERPOLATIONS)
def test_jacobian_equals_finite_differences(one_run: FourierCoefficients, interpolation) -> None:
    c = one_run
    w = c.frequencies.omega
    h = hc_frf(w, 4.0)
    hpe, hpx = fc_frequency_response(c, interpolation=interpolation)
    C = fc_frf_covariance(c, hpe, hpx, interpolation=interpolation, Kc=4.0)
    nf = w.size
    g = np.zeros((4 * nf, 2 * nf))
    for k in range(nf):
        for part, z in enumerate((1.0, 1j)):
            d = np.zeros(nf, dtype=complex)
            d[k] = 1e-6 * abs(c.u[k]) * z
            out = []
            for sign in (1, -1):
                # The remnant moves (U, E, X) of a bin along (1, -Hc, Hc) (module notes).
                ck = dataclasses.replace(
                    c, u=c.u + sign * d, e=c.e - sign * h * d, x=c.x + sign * h * d
                )
                a, b = fc_frequency_response(ck, interpolation=interpolation)
                out.append(np.concatenate([a.real, a.imag, b.real, b.imag]))
            g[:, part * nf + k] = (out[0] - out[1]) / (2 * abs(d[k]))
    var = np.tile(c.u_neighbour_power, 2) / 2
    expected = (g * var) @ g.T
    # Central differences with a step of 1e-6 of |U|: truncation ~1e-12, rounding ~1e-10
    # relative to the largest element; 1e-7 leaves room and still fails any wrong term.
    assert_allclose(C, expected, rtol=0, atol=1e-7 * np.abs(expected).max())


@pytest.mark.parametrize("interpolation", INTERPOLATIONS)
def test_interpolation_jacobian_is_the_derivative(interpolation: str) -> None:
    from identification.fourier import interpolate_coefficients

    rng = np.random.default_rng(0)
    src = np.array([0.5, 1.0, 2.0, 3.5, 5.0])
    dst = np.array([0.4, 0.8, 1.7, 4.0, 6.0])
    v = (1 + rng.random(5)) * np.exp(1j * np.cumsum(rng.random(5)))
    a, b = interpolation_jacobian(src, v, dst, interpolation)
    for dv in (1e-7, 1e-7j, 1e-7 * (1 - 2j)):
        for i in range(src.size):
            step = np.zeros(5, dtype=complex)
            step[i] = dv
            num = (
                interpolate_coefficients(src, v + step, dst, interpolation)
                - interpolate_coefficients(src, v - step, dst, interpolation)
            ) / 2
            lin = a[:, i] * dv + b[:, i] * np.conj(dv)
            # Central difference of a smooth map, step 1e-7 of values ~1: error ~1e-14.
            assert_allclose(lin, num, rtol=0, atol=1e-12)


# ------------------------------------------- exact interpolation: Eqs. (5), (7) to first order
def _constant_loop(
    template: FourierCoefficients, hpe: complex, hpx: complex, hc: complex
) -> FourierCoefficients:
    """Coefficients of a loop whose responses are the same at every input frequency."""
    rng = np.random.default_rng(1)
    fr = template.frequencies
    nf, is_t = fr.omega.size, fr.is_target
    d = 1 + hc * (hpe + hpx)
    f = (1 + 3 * rng.random(nf)) * np.exp(2j * np.pi * rng.random(nf))
    # (E, X, U) / F: target row (1 + Hc Hpx, Hc Hpe, Hpe) / D, disturbance row
    # (-Hc, Hc, -Hc (Hpe + Hpx)) / D (u = Hpe e - Hpx x, x = Hc (u + fd), e = ft - x).
    e = np.where(is_t, 1 + hc * hpx, -hc) / d * f
    x = np.where(is_t, hc * hpe, hc) / d * f
    u = np.where(is_t, hpe, -hc * (hpe + hpx)) / d * f
    power = 0.01 * (1 + rng.random(nf)) * np.abs(f) ** 2
    return FourierCoefficients(
        frequencies=fr,
        ft=f[is_t],
        fd=f[~is_t],
        e=e,
        u=u,
        x=x,
        u_neighbour_power=power,
        neighbours=2,
    )


@pytest.mark.parametrize("interpolation", ["nearest", "linear-complex"])
def test_equals_the_first_order_of_eqs_5_and_7_where_interpolation_is_exact(
    one_run: FourierCoefficients, interpolation: str
) -> None:
    hpe, hpx, hc = 0.8 - 0.3j, 1.5 + 0.7j, -0.9 + 0.2j
    c = _constant_loop(one_run, hpe, hpx, hc)
    fr = c.frequencies
    nf, is_t, w = fr.omega.size, fr.is_target, fr.omega
    hc_w = np.full(nf, hc)
    est_pe, est_px = fc_frequency_response(c, interpolation=interpolation)
    assert_allclose(est_pe, hpe, rtol=1e-12)  # the interpolation is exact: no bias
    assert_allclose(est_px, hpx, rtol=1e-12)
    C = fc_frf_covariance(c, est_pe, est_px, interpolation=interpolation, hc=hc_w)
    # The decomposition dHpe = -Hpe w + q, dHpx = -(Hpx + 1/Hc) w - q with w = N1 / Fd and
    # q = N2 / Ft, one measured and the other interpolated (linear weights W), N = D nu.
    snr = signal_to_noise(c, est_pe, est_px, interpolation=interpolation, hc=hc_w)
    noise = snr.noise_power  # E|N|^2 = S_UN^2 |D|^2, Eq. (10)
    base = "nearest" if interpolation == "nearest" else "linear"
    wm = np.zeros((nf, nf))  # row: frequency; column: bin; W on the other set, 1 on its own
    wm[np.ix_(is_t, ~is_t)] = interpolation_weights(w[~is_t], w[is_t], base)
    wm[np.ix_(~is_t, is_t)] = interpolation_weights(w[is_t], w[~is_t], base)
    wm[np.arange(nf), np.arange(nf)] = 1.0
    f = np.empty(nf, dtype=complex)
    f[is_t], f[~is_t] = c.ft, c.fd
    # w at every frequency: the disturbance bins' N / Fd; q: the target bins' N / Ft.
    w_map = wm * np.where(~is_t, 1 / f, 0)[None, :]
    q_map = wm * np.where(is_t, 1 / f, 0)[None, :]
    a_pe = -hpe * w_map + q_map
    a_px = -(hpx + 1 / hc) * w_map - q_map
    p = {
        (i, j): (ai * noise[None, :]) @ aj.conj().T
        for i, ai in (("pe", a_pe), ("px", a_px))
        for j, aj in (("pe", a_pe), ("px", a_px))
    }
    blk = {"pe": 0, "px": 2 * nf}
    scale = np.abs(C).max()
    for (i, j), pij in p.items():
        re_re = C[blk[i] : blk[i] + nf, blk[j] : blk[j] + nf]
        im_im = C[blk[i] + nf : blk[i] + 2 * nf, blk[j] + nf : blk[j] + 2 * nf]
        re_im = C[blk[i] : blk[i] + nf, blk[j] + nf : blk[j] + 2 * nf]
        # A circular complex error: E[Re z Re w] = E[Im z Im w] = Re P / 2, E[Re z Im w] =
        # -Im P / 2. Exact algebra on both sides: agreement to rounding.
        assert_allclose(re_re, pij.real / 2, rtol=0, atol=1e-10 * scale)
        assert_allclose(im_im, pij.real / 2, rtol=0, atol=1e-10 * scale)
        assert_allclose(re_im, -pij.imag / 2, rtol=0, atol=1e-10 * scale)
    if interpolation == "nearest":
        # The first-order limit of Eqs. (5), (7) (E1 -> 0, E2 -> 1 / r1) with the SNRs of
        # Eq. (10): |G|^2 / r1 + 1 / r~2 for the complex error.
        for blk0, g in ((0, hpe), (2 * nf, hpx + 1 / hc)):
            total = np.diag(C)[blk0 : blk0 + nf] + np.diag(C)[blk0 + nf : blk0 + 2 * nf]
            assert_allclose(total, abs(g) ** 2 / snr.r1 + 1 / snr.r2, rtol=1e-10)


# ------------------------------------------------------- a periodic remnant: Monte Carlo
MC_RUNS = 300


@pytest.fixture(scope="module")
def periodic_mc(periodic_loop: Loop, true_params: PilotModelParameters) -> dict:
    """300 runs with a periodic white remnant (as in test_fourier.py), predicted and sample
    covariance, and where the first-order model applies (r1 >= 10, omega >= 1 rad/s)."""
    ep = periodic_loop(
        true_params,
        PAPER_TARGET,
        PAPER_DISTURBANCE,
        runs=MC_RUNS,
        remnant_std=0.12,
        seed=3,
    )
    c = _coefficients(ep)
    hpe, hpx = fc_frequency_response(c)
    sigma = [neighbour_noise_covariance(ep.u[i], ep.x[i], c.frequencies) for i in range(MC_RUNS)]
    predicted = {
        "loop": np.mean([fc_frf_covariance(c, hpe, hpx, run=i) for i in range(MC_RUNS)], axis=0),
        "neighbours": np.mean(
            [
                fc_frf_covariance(c, hpe, hpx, run=i, noise_covariance=sigma[i])
                for i in range(MC_RUNS)
            ],
            axis=0,
        ),
    }
    sample = np.cov(np.concatenate([hpe.real, hpe.imag, hpx.real, hpx.imag], axis=1).T)
    r1 = np.median(signal_to_noise(c, hpe, hpx).r1, axis=0)
    reliable = (r1 >= 10) & (c.frequencies.omega >= 1.0)
    return {"predicted": predicted, "sample": sample, "reliable": reliable, "episode": ep, "c": c}


def _corr(C: np.ndarray, a: int, b: int) -> float:
    return float(C[a, b] / np.sqrt(C[a, a] * C[b, b]))


@pytest.mark.parametrize("noise", ["loop", "neighbours"])
def test_variances_match_monte_carlo_with_a_periodic_remnant(periodic_mc: dict, noise) -> None:
    """The predicted variances of Re and Im of Hpe, Hpx against the sample over 300 runs.

    Measured (loop noise, seeds 3, 4): ratios 0.87-1.33, median 1.05; the neighbours' joint
    spectrum of u and x is the loop's here (no leakage). The sample variance of 300 runs
    has a standard error of sqrt(2 / 299) = 8.2 %; the prediction, the mean over runs of a
    first-order covariance evaluated at each run's noisy estimates, is biased up by O(1/r1)
    (|G|^2 of noisy estimates; up to ~10 % at r1 = 10).
    """
    pred, samp = periodic_mc["predicted"][noise], periodic_mc["sample"]
    rel = periodic_mc["reliable"]
    assert rel.sum() >= 16
    ratio = (np.diag(pred) / np.diag(samp)).reshape(4, -1)[:, rel]
    print("predicted / sample variance", np.round(ratio, 3).tolist())
    # Per element: 4 standard errors (0.67-1.33) widened by the 1/r1 bias above 1.
    assert np.all((ratio > 0.67) & (ratio < 1.43))
    # Median over ~72 elements (neighbours correlated, ~36 independent): se ~1.4 %, plus the
    # bias of 0-10 %.
    assert 0.95 < np.median(ratio) < 1.12


@pytest.mark.parametrize("noise", ["loop", "neighbours"])
def test_correlations_match_monte_carlo_with_a_periodic_remnant(periodic_mc: dict, noise) -> None:
    """Hpe-Hpx at one frequency and neighbouring frequencies (shared interpolated rows).

    The standard error of a sample correlation rho over n runs is (1 - rho^2) / sqrt(n);
    4 of them, plus 0.02 for the prediction's own O(1/r1) error, bound the difference.
    Measured: Hpe-Hpx -0.17 to -0.98 predicted against -0.16 to -0.98; adjacent
    disturbance/target pairs 0.94-1.00 against 0.94-1.00, the others near 0 on both.
    """
    pred, samp = periodic_mc["predicted"][noise], periodic_mc["sample"]
    rel = periodic_mc["reliable"]
    nf = rel.size
    idx = np.flatnonzero(rel)
    pairs = [(k, 2 * nf + k) for k in idx]  # Re Hpe, Re Hpx at one frequency
    pairs += [(nf + k, 3 * nf + k) for k in idx]  # Im Hpe, Im Hpx
    pairs += [(k, k + 1) for k in idx if k + 1 < nf]  # Re Hpe at neighbours
    pairs += [(3 * nf + k, 3 * nf + k + 1) for k in idx if k + 1 < nf]  # Im Hpx at neighbours
    strong = 0
    for a, b in pairs:
        rp, rs = _corr(pred, a, b), _corr(samp, a, b)
        assert abs(rp - rs) < 4 * (1 - rs**2) / np.sqrt(MC_RUNS) + 0.02, (a, b, rp, rs)
        strong += abs(rs) > 0.9
    assert strong >= 10  # the test has correlations worth the name to check


def test_neighbour_noise_is_the_loops_without_leakage(periodic_mc: dict) -> None:
    # The periodic loop has X = Hc U at every non-excited bin (no forcing there, no leakage):
    # the joint spectrum's U part is Eq. (10)'s S_UN^2 (same bins, same mean) and, with X
    # carried to the input frequency through Hc, its X part Hc(omega_k) times it: the loop
    # model exactly (to rounding).
    ep, c = periodic_mc["episode"], periodic_mc["c"]
    sigma = neighbour_noise_covariance(ep.u[0], ep.x[0], c.frequencies)
    assert_allclose(sigma[:, 0, 0].real, c.u_neighbour_power[0], rtol=1e-12)
    hc = hc_frf(c.frequencies.omega, 4.0)
    assert_allclose(sigma[:, 1, 0] / sigma[:, 0, 0], hc, rtol=1e-9)
    assert_allclose(sigma[:, 1, 1] / sigma[:, 0, 0], np.abs(hc) ** 2, rtol=1e-9)


# ------------------------------------------------------------------------ from an estimate
def test_estimate_covariance_is_that_of_its_coefficients(exact_noisy: Episode) -> None:
    est = fc_identify(exact_noisy)
    c = _coefficients(exact_noisy)
    C = fc_estimate_covariance(est, exact_noisy)
    assert_allclose(C, fc_frf_covariance(c, est.Hpe, est.Hpx), rtol=1e-12)
    assert C.shape == (4 * est.omega.size,) * 2
    assert np.all(np.linalg.eigvalsh(C) > -1e-12 * np.abs(C).max())  # a covariance


def test_estimate_covariance_refuses_other_data(
    exact_noisy: Episode, periodic_loop: Loop, true_params: PilotModelParameters
) -> None:
    est = fc_identify(exact_noisy)
    other = periodic_loop(true_params, PAPER_TARGET, PAPER_DISTURBANCE)
    with pytest.raises(FourierIdentificationError, match="not the data the estimate"):
        fc_estimate_covariance(est, other)
    runs = periodic_loop(true_params, PAPER_TARGET, PAPER_DISTURBANCE, runs=2, remnant_std=0.1)
    with pytest.raises(FourierIdentificationError, match="one run"):
        fc_estimate_covariance(fc_identify(runs), runs)
    with pytest.raises(FourierIdentificationError, match="noise must be"):
        fc_estimate_covariance(est, exact_noisy, noise="white")  # type: ignore[arg-type]


def test_estimate_covariance_with_the_neighbours_noise(exact_noisy: Episode) -> None:
    est = fc_identify(exact_noisy)
    c = _coefficients(exact_noisy)
    sigma = neighbour_noise_covariance(exact_noisy.u, exact_noisy.x, c.frequencies)
    expected = fc_frf_covariance(c, est.Hpe, est.Hpx, noise_covariance=sigma)
    assert_allclose(fc_estimate_covariance(est, exact_noisy, noise="neighbours"), expected)
    with pytest.raises(FourierIdentificationError, match="noise_covariance must have shape"):
        fc_frf_covariance(c, est.Hpe, est.Hpx, noise_covariance=sigma[:3])


@pytest.fixture(scope="module")
def exact_noisy(periodic_loop: Loop, true_params: PilotModelParameters) -> Episode:
    """One run of the periodic loop with a remnant, as a one-run Episode."""
    ep = periodic_loop(
        true_params, PAPER_TARGET, PAPER_DISTURBANCE, runs=1, remnant_std=0.12, seed=5
    )
    return ep.run(0)
