"""Validation measures of the Appendix (Eqs. A1-A3)."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from identification.episode import Episode
from identification.metrics import (
    FrfStatistics,
    coherence,
    coherence_from_spectra,
    forcing_coherences,
    frf_statistics,
    rmse,
    smv,
    to_frd,
    vaf,
    wmse,
)
from identification.multisine import Multisine


# ------------------------------------------------------------------------------ Eq. (A1)
def test_statistics_on_hand_computed_values():
    H_est = np.array([1 + 1j, 2.0, 3j])
    H_true = np.array([1.0, 2 + 1j, 0.0])
    std = np.array([1.0, 0.5, 3.0])
    # e = |H_est - H_true| = (1, 1, 3): e^2 = (1, 1, 9); e^2 / std^2 = (1, 4, 1)
    assert_allclose(rmse(H_est, H_true), np.sqrt(11 / 3), rtol=1e-15)
    assert_allclose(wmse(H_est, H_true, std), 2.0, rtol=1e-15)
    assert_allclose(smv(std), (1 + 0.25 + 9) / 3, rtol=1e-15)
    stats = frf_statistics(np.stack([H_est, H_true]), H_true, std)  # two runs
    assert_allclose(stats.rmse, [np.sqrt(11 / 3), 0.0], rtol=1e-15)
    assert_allclose(stats.wmse, [2.0, 0.0], rtol=1e-15)
    assert frf_statistics(H_est, H_true).wmse is None


def test_statistics_reject_bad_input():
    with pytest.raises(ValueError, match="shapes do not match"):
        rmse(np.ones(3), np.ones(4))
    with pytest.raises(ValueError, match="1 NaN"):
        rmse(np.array([1.0, np.nan]), np.ones(2))
    with pytest.raises(ValueError, match="positive and finite"):
        wmse(np.ones(2), np.ones(2), np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="positive and finite"):
        smv(np.array([-1.0]))


# ------------------------------------------------------------------------------ Eq. (A3)
def test_vaf_hand_computed():
    # 1 - sum (u - u_sim)^2 / sum u^2 = 1 - 1 / 14
    assert_allclose(vaf([1.0, 2.0, 3.0], [1.0, 2.0, 2.0]), 100 * (1 - 1 / 14), rtol=1e-15)
    assert_allclose(vaf(np.ones((2, 4)), np.zeros(4)), [0.0, 0.0], atol=1e-15)
    with pytest.raises(ValueError, match="identically zero"):
        vaf(np.zeros(3), np.ones(3))
    with pytest.raises(ValueError, match="shapes do not match"):
        vaf(np.ones(3), np.ones(4))


# ------------------------------------------------------------------------------ Eq. (A2)
NS, DT = 1024, 0.01
K = np.array([5, 9, 17, 30, 51, 80])
OMEGA = K * 2 * np.pi / (NS * DT)


def _multisines(runs: int, amplitude: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Runs of a multisine on the DFT grid with a random phase per run and component."""
    t = np.arange(NS) * DT
    phase = rng.uniform(0, 2 * np.pi, (runs, K.size))
    return np.sum(amplitude[:, None] * np.sin(OMEGA[:, None] * t + phase[..., None]), axis=1)


def test_coherence_is_one_without_noise():
    """u = 2 f delayed by 7 samples (circularly: exact at the bins): linear, so gamma^2 = 1."""
    f = _multisines(5, np.ones(K.size), np.random.default_rng(0))
    u = 2.0 * np.roll(f, 7, axis=1)
    assert_allclose(coherence(f, u, OMEGA, DT), 1.0, rtol=1e-12)  # rounding only


def test_coherence_with_noise_of_known_power():
    """u = g f + white noise: gamma^2 = (S + N / R) / (S + N) with S = (g A Ns / 2)^2 and
    N = Ns var(n) the expected |DFT|^2 of signal and noise, R the number of runs."""
    rng = np.random.default_rng(1)
    runs, g, sigma = 400, 0.5, 0.1
    snr = np.array([0.25, 0.5, 1.0, 2.0, 4.0, 8.0])
    amplitude = np.sqrt(snr * 4 * sigma**2 / (g**2 * NS))
    f = _multisines(runs, amplitude, rng)
    u = g * f + sigma * rng.standard_normal(f.shape)
    expected = (snr + 1 / runs) / (snr + 1)
    gamma2 = coherence(f, u, OMEGA, DT)
    # the spectra are means of 400 runs: relative std of S_uu below 5 %, hence of gamma^2 too
    # (observed: within 0.03): 0.08 absolute is about 3 sigma at the worst frequency
    assert_allclose(gamma2, expected, atol=0.08)
    assert abs(np.mean(gamma2 - expected)) < 0.03


def test_coherence_from_spectra_accumulated_in_chunks():
    """Spectra summed chunk by chunk give the coherence of all runs at once (Eq. A2)."""
    rng = np.random.default_rng(2)
    t = np.arange(NS) * DT
    f = np.tile(np.sin(OMEGA[:, None] * t).sum(axis=0), (30, 1))  # the same forcing each run
    u = 0.7 * np.roll(f, 3, axis=1) + 0.05 * rng.standard_normal(f.shape)
    basis = np.exp(-1j * np.outer(t, OMEGA))
    F, U = f @ basis, u @ basis
    S_fu, S_uu = np.zeros(K.size, complex), np.zeros(K.size)
    for chunk in np.array_split(np.arange(30), 4):
        S_fu += (np.conj(F[chunk]) * U[chunk]).sum(axis=0)
        S_uu += (np.abs(U[chunk]) ** 2).sum(axis=0)
    gamma2 = coherence_from_spectra(S_fu, np.abs(F[0]) ** 2, S_uu, runs=30)
    # The same sums in another order: equal to rounding.
    assert_allclose(gamma2, coherence(f, u, OMEGA, DT), rtol=1e-12)
    # Means with runs=1 are the same thing; no forcing power gives NaN, not a division error.
    assert_allclose(coherence_from_spectra(S_fu / 30, np.abs(F[0]) ** 2, S_uu / 30), gamma2)
    assert np.isnan(coherence_from_spectra([1.0], [0.0], [1.0])).all()
    with pytest.raises(ValueError, match="runs must be a positive integer"):
        coherence_from_spectra(S_fu, S_uu, S_uu, runs=0)


def test_forcing_coherences_of_an_episode():
    t = np.arange(NS) * DT
    target = Multisine(k=[6, 19, 47], amplitude=[0.05, 0.03, 0.01], period=NS * DT)
    disturbance = Multisine(k=[5, 17, 46], amplitude=[0.01, 0.02, 0.03], period=NS * DT)
    runs = 3
    ft = np.tile(target(t), (runs, 1))
    fd = np.tile(disturbance(t), (runs, 1))
    u = 0.3 * ft - 2.0 * fd  # noise-free, linear in both inputs
    x = np.zeros_like(u)
    ep = Episode(
        t=t, ft=ft, fd=fd, e=ft - x, u=u, x=x, dt=DT, target=target, disturbance=disturbance
    )
    out = forcing_coherences(ep)
    assert_allclose(out["fd"][0], disturbance.omega)
    # each input's frequencies carry only its own (deterministic) part: gamma^2 = 1
    assert_allclose(out["fd"][1], 1.0, rtol=1e-9)
    assert_allclose(out["ft"][1], 1.0, rtol=1e-9)


def test_coherence_rejects_bad_input():
    f = np.ones((3, 16))
    with pytest.raises(ValueError, match="at least 2 runs"):
        coherence(np.ones((1, 16)), np.ones((1, 16)), [1.0], 0.1)
    with pytest.raises(ValueError, match="shape"):
        coherence(np.ones(16), np.ones(16), [1.0], 0.1)
    with pytest.raises(ValueError, match="same shape"):
        coherence(f, np.ones((3, 17)), [1.0], 0.1)
    with pytest.raises(ValueError, match="Nyquist"):
        coherence(f, f, [40.0], 0.1)
    with pytest.raises(ValueError, match="dt must be"):
        coherence(f, f, [1.0], 0.0)
    with pytest.raises(ValueError, match="NaN"):
        coherence(np.full((3, 16), np.nan), f, [1.0], 0.1)


def test_to_frd():
    omega = np.geomspace(0.1, 10.0, 10)
    H = 1 / (1j * omega + 1)
    frd = to_frd(omega, H, name="H")
    assert isinstance(frd, control.FrequencyResponseData)
    # python-control returns the stored points at their own frequencies: exact but for
    # rounding.
    assert_allclose(frd.frequency_response(omega).complex, H, rtol=1e-12)
    with pytest.raises(ValueError, match="one response"):
        to_frd(omega, np.stack([H, H]))


def test_results_are_strict_json():
    # NaN (no crossing, no std) becomes None, so the dict dumps with allow_nan=False.
    stats = FrfStatistics(rmse=np.array([0.5, np.nan]), wmse=None, smv=np.inf)
    assert stats.to_json_dict() == {"rmse": [0.5, None], "wmse": None, "smv": None}
    assert json.dumps(stats.to_json_dict(), allow_nan=False)
