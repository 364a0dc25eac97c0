"""The FC joint covariance against the spread of FC estimates on the simulated loop (slow).

100 cells of 10 runs of ``agents.simulation.simulate_pilot_model`` (the paper's condition,
r = 0.1), each cell averaged in the time domain as in Sec. VI: the sample covariance of the
100 estimates is the known answer the predicted covariance (median over the cells) is held
to. Unlike the periodic loop of test_fc_covariance.py the simulated remnant is not periodic
in the window, and its leakage into ``x`` (a double integral) is what separates the loop's
noise model from the neighbours' joint spectrum above 8 rad/s.
"""

from __future__ import annotations

import numpy as np
import pytest

from identification.fourier import fc_frequency_response, fourier_coefficients, input_frequencies
from identification.fourier_covariance import fc_frf_covariance, neighbour_noise_covariance

CELLS, TRIALS = 100, 10


@pytest.fixture(scope="module")
def simulated_cells() -> dict:
    from agents.simulation import simulate_pilot_model

    ep = simulate_pilot_model(CELLS * TRIALS, seed=5)
    sig = {s: getattr(ep, s).reshape(CELLS, TRIALS, -1).mean(axis=1) for s in "ft fd e u x".split()}
    fr = input_frequencies(sig["ft"], sig["fd"], ep.dt)
    c = fourier_coefficients(sig["ft"], sig["fd"], sig["e"], sig["u"], sig["x"], fr)
    hpe, hpx = fc_frequency_response(c)
    sample = np.cov(np.concatenate([hpe.real, hpe.imag, hpx.real, hpx.imag], axis=1).T)
    predicted = {
        "loop": [fc_frf_covariance(c, hpe, hpx, run=i) for i in range(CELLS)],
        "neighbours": [
            fc_frf_covariance(
                c,
                hpe,
                hpx,
                run=i,
                noise_covariance=neighbour_noise_covariance(sig["u"][i], sig["x"][i], fr),
            )
            for i in range(CELLS)
        ],
    }
    # The median over cells: a few cells' low-SNR estimates below 1 rad/s inflate the mean.
    return {
        "omega": fr.omega,
        "sample": sample,
        "predicted": {k: np.median(v, axis=0) for k, v in predicted.items()},
    }


def _ratio(d: dict, noise: str, lo: float, hi: float) -> np.ndarray:
    nf = d["omega"].size
    r = (np.diag(d["predicted"][noise]) / np.diag(d["sample"])).reshape(4, nf)
    return r[:, (d["omega"] > lo) & (d["omega"] < hi)]


@pytest.mark.slow
def test_variances_match_the_simulated_spread(simulated_cells: dict) -> None:
    """Predicted / sample variance of Re and Im of Hpe and Hpx, median per band.

    A sample variance of 100 cells has a standard error of sqrt(2 / 99) = 14 %; the median of
    the 48 values in 2-9 rad/s (neighbours correlated: ~24 independent) about 4 %. Measured
    (seeds 5, 9): 2-9 rad/s loop 0.85, 0.90, neighbours 0.99, 1.00; 10-17 rad/s loop 0.45,
    0.47, neighbours 0.72, 0.94. Below 2 rad/s (r1 < 10 in single trials) and element by
    element the first-order model is not held to a tolerance.
    """
    for noise in ("loop", "neighbours"):
        mid = np.median(_ratio(simulated_cells, noise, 2.0, 9.0))
        print(noise, "2-9 rad/s", round(float(mid), 3))
        assert 0.75 < mid < 1.25  # 1 within 4 standard errors plus the model's 10-15 %
    high = {n: np.median(_ratio(simulated_cells, n, 10.0, 17.0)) for n in ("loop", "neighbours")}
    print("10-17 rad/s", high)
    # The loop's (1, Hc) leaves out the leakage into x: its prediction falls to half the
    # spread (24 values, ~7 % standard error of their median); the neighbours' joint
    # spectrum holds most of it.
    assert high["loop"] < 0.6
    assert 0.6 < high["neighbours"] < 1.4
    assert high["neighbours"] > high["loop"] + 0.15


@pytest.mark.slow
def test_correlations_match_the_simulated_spread(simulated_cells: dict) -> None:
    """Hpe-Hpx at one frequency and the neighbouring disturbance/target pairs, 2-7 rad/s.

    Sample correlations of 100 cells have a standard error (1 - rho^2) / sqrt(100); 4 of
    them plus 0.1 for the first-order model bound the difference (measured: within 0.05;
    predicted Hpe-Hpx -0.69 to -0.98, the pairs 0.99-1.00).
    """
    d = simulated_cells
    w = d["omega"]
    nf = w.size
    band = np.flatnonzero((w > 2.0) & (w < 7.0))
    pred, samp = d["predicted"]["neighbours"], d["sample"]

    def corr(C: np.ndarray, a: int, b: int) -> float:
        return float(C[a, b] / np.sqrt(C[a, a] * C[b, b]))

    pairs = [(k, 2 * nf + k) for k in band] + [(nf + k, 3 * nf + k) for k in band]
    pairs += [(k, k + 1) for k in band[::2]] + [(2 * nf + k, 2 * nf + k + 1) for k in band[::2]]
    for a, b in pairs:
        rp, rs = corr(pred, a, b), corr(samp, a, b)
        print(a, b, round(rp, 3), round(rs, 3))
        assert abs(rp - rs) < 4 * (1 - rs**2) / np.sqrt(CELLS) + 0.1, (a, b, rp, rs)
