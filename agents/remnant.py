"""The pilot remnant of Eq. (21): low-pass filtered Gaussian white noise.

.. math:: n = \\frac{0.2 (3.0 s + 1)}{(1.5 s + 1)(0.4 s + 1)}\\, n_w  \\qquad \\text{Eq. (21)}

The filter is discretised with a zero-order hold on the white-noise samples. Its absolute
scale does not matter: the simulation scales each run's remnant so that
``var(n) = r var(u)`` over the measurement window (see :mod:`agents.simulation`).
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from identification.lti import zoh_tf

__all__ = ["REMNANT_DEN", "REMNANT_NUM", "remnant_filter", "unit_remnant"]

#: Continuous remnant filter of Eq. (21), numerator and denominator in descending powers of s.
REMNANT_NUM = (0.6, 0.2)
REMNANT_DEN = tuple(np.polymul([1.5, 1.0], [0.4, 1.0]).tolist())

#: Settling time prepended to every remnant realisation [s]: 6.7 time constants of the
#: slowest pole (1.5 s), variance within 2e-6 of stationary,
#: so each run's remnant starts in its stationary state.
_WARMUP = 10.0


def remnant_filter(dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Discrete ``(b, a)`` of Eq. (21) (zero-order hold).

    Parameters
    ----------
    dt : float
        Sample time [s].

    Returns
    -------
    b, a : ndarray
        Numerator and denominator in powers of ``z^-1`` (``scipy.signal.lfilter`` form).
    """
    # scipy.signal.cont2discrete(..., method="zoh"), bit for bit (identification.lti)
    b, a = zoh_tf(REMNANT_NUM, REMNANT_DEN, dt)
    return np.asarray(b, dtype=float).ravel(), np.asarray(a, dtype=float).ravel()


def unit_remnant(
    rng: np.random.Generator, runs: int, samples: int, dt: float
) -> NDArray[np.float64]:
    """Stationary remnant realisations of Eq. (21) driven by unit-variance white noise.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the white noise ``n_w``.
    runs, samples : int
        Number of runs and of samples per run.
    dt : float
        Sample time [s].

    Returns
    -------
    ndarray, shape (samples, runs)
        One row per time step (the layout the batched pilot consumes step by step).
    """
    warm = round(_WARMUP / dt)
    b, a = remnant_filter(dt)
    nw = rng.standard_normal((samples + warm, runs))
    out = np.empty_like(nw)
    m = max(b.size, a.size)
    b, a = np.pad(b, (0, m - b.size)) / a[0], np.pad(a, (0, m - a.size)) / a[0]
    _lfilter_time_major(b, a, nw, out)
    return out[warm:]


@numba.njit(cache=True, nogil=True)
def _lfilter_time_major(
    b: NDArray[np.float64], a: NDArray[np.float64], x: NDArray[np.float64], y: NDArray[np.float64]
) -> None:
    """``scipy.signal.lfilter(b, a, x, axis=0)`` from rest, ``len(b) == len(a)``, ``a[0] = 1``.

    scipy's direct form II transposed, operation for operation (``y = z_0 + b_0 x``,
    ``z_i = z_{i+1} + b_{i+1} x - a_{i+1} y``), with the runs innermost on the time-major
    ``(samples, runs)`` array, where scipy's loop along axis 0 strides across memory (0.34 s
    for 12,000 samples of 1,000 runs; here about 0.03 s).
    """
    n, runs = x.shape
    m = b.size - 1
    z = np.zeros((m + 1, runs))  # z[m] stays 0: the last state's update has no z_{m}
    for k in range(n):
        xk, yk = x[k], y[k]
        # each state's update over all runs at once (the runs vectorise; the same operations
        # per run as with the states innermost)
        for r in range(runs):
            yk[r] = z[0, r] + b[0] * xk[r]
        for i in range(m):
            bi, ai = b[i + 1], a[i + 1]
            for r in range(runs):
                z[i, r] = z[i + 1, r] + xk[r] * bi - yk[r] * ai
