"""Shared fixtures: episodes of the paper's condition, simulated (cached per test session) and
solved exactly in the frequency domain."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from identification import Episode, Multisine, PilotModelParameters


@pytest.fixture(scope="session")
def true_params() -> PilotModelParameters:
    """Table 1 of the seed paper."""
    return PilotModelParameters()


@pytest.fixture(scope="session")
def noise_free_episode() -> Episode:
    """One noise-free run (r = 0) of the paper's condition in its periodic steady state."""
    from agents.simulation import simulate_pilot_model

    return simulate_pilot_model(1, remnant_ratio=0.0, seed=0)


@pytest.fixture(scope="session")
def paper_runs() -> Episode:
    """300 runs with the paper's remnant (r = 0.1), seed 1, steady state, (300, 8192) each."""
    from agents.simulation import simulate_pilot_model

    return simulate_pilot_model(300, remnant_ratio=0.1, seed=1)


@pytest.fixture(scope="session")
def input_omega() -> dict[str, np.ndarray]:
    """The 12 disturbance and 12 target frequencies of Table 2 [rad/s]."""
    from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET

    return {"fd": PAPER_DISTURBANCE.omega, "ft": PAPER_TARGET.omega}


def _periodic_loop(
    params: PilotModelParameters,
    target: Multisine,
    disturbance: Multisine,
    *,
    n: int = 8192,
    dt: float = 0.01,
    runs: int | None = None,
    remnant_std: float = 0.0,
    seed: int = 0,
) -> Episode:
    """The continuous loop of Fig. 1 in its periodic steady state, solved bin by bin.

    At every DFT bin ``k`` of the window the coefficients of ``e``, ``u``, ``x`` are the
    analytic closed-loop responses (``PilotModelParameters.closed_loop``) times those of
    ``ft``, ``fd`` and of a remnant ``n``: white, Gaussian, of standard deviation
    ``remnant_std`` [control unit] per sample, and periodic in the window (complex Gaussian
    coefficients with ``E|N_k|^2 = n remnant_std^2``, none at DC and Nyquist). Every signal is
    exactly periodic, so its DFT has no leakage and the loop equations hold exactly at every
    bin: the assumptions behind Eqs. (4)-(10) of the seed paper, met by construction. With
    ``runs=None`` one run of ``(samples,)`` signals (no remnant allowed).
    """
    t = dt * np.arange(n)
    w = 2 * np.pi * np.arange(1, n // 2 + 1) / (n * dt)
    cl = params.closed_loop(w)
    ft, fd = target(t), disturbance(t)
    Ft, Fd = np.fft.rfft(ft)[1:], np.fft.rfft(fd)[1:]
    shape = (1 if runs is None else runs, w.size)
    N = np.zeros(shape, dtype=complex)
    if remnant_std > 0:
        if runs is None:
            raise ValueError("a remnant needs runs=")
        rng = np.random.default_rng(seed)
        re, im = rng.standard_normal((2, runs, w.size - 1))
        N[:, :-1] = (re + 1j * im) * (remnant_std * np.sqrt(n / 2))
    sig = {}
    for s in "eux":
        coef = np.zeros((shape[0], w.size + 1), dtype=complex)
        coef[:, 1:] = cl[s + "_ft"] * Ft + cl[s + "_fd"] * Fd + cl[s + "_n"] * N
        sig[s] = np.fft.irfft(coef, n=n)
    if runs is None:
        sig = {s: v[0] for s, v in sig.items()}
        return Episode(t=t, dt=dt, ft=ft, fd=fd, target=target, disturbance=disturbance, **sig)
    return Episode(
        t=t,
        dt=dt,
        ft=np.broadcast_to(ft, (runs, n)),
        fd=np.broadcast_to(fd, (runs, n)),
        target=target,
        disturbance=disturbance,
        **sig,
    )


@pytest.fixture(scope="session")
def periodic_loop() -> Callable[..., Episode]:
    """Builder of exactly periodic runs of the continuous loop (see ``_periodic_loop``)."""
    return _periodic_loop
