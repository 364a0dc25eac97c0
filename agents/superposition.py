"""The per-run scaling of the remnant response and its sum with the noise-free run, compiled.

A Monte Carlo chunk of the pilot model is the noise-free run plus each run's closed-loop
response to its own unit remnant, scaled by that run's gain ``g``
(:func:`agents.simulation.remnant_gains`). Both steps read every sample of 1,000-run,
8,192-sample signals (65 MB each): the gains need each run's window variance of ``u_n0`` and
``n0`` and its covariance with the noise-free control, the sum scales and shifts four
signals and bounds the control. Written with numpy, that was 14 passes over memory
(means, ``einsum``, a matrix product, ``*=``, ``+=``, ``max``, ``min``); here it is one pass
per signal, the runs innermost on the time-major ``(samples, runs)`` arrays. The scaling
and shift are numpy's operations (bit for bit); the sums are accumulated sample by sample,
where numpy and BLAS may sum in other orders: they agree to rounding.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from identification.compiled import read_only_float64

__all__ = ["scale_and_shift", "window_moments"]


def window_moments(
    x: NDArray[np.float64], w: NDArray[np.float64] | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]:
    """Each run's mean, variance and product sum with ``w`` over the window, in one pass.

    Parameters
    ----------
    x : ndarray, shape (samples, runs)
        Time-major signals (copied first if not C-contiguous float64).
    w : ndarray, shape (samples,), optional
        The weights of the product sum (none is formed without them).

    Returns
    -------
    mean, var, cross : ndarray, shape (runs,)
        ``x.mean(0)``; ``sum(x**2, 0) / samples - mean**2`` (the population variance, as
        :func:`agents.simulation.remnant_gains` takes it); ``w @ x`` (None without ``w``).
    """
    xs = read_only_float64(x)
    ws = read_only_float64(np.zeros(xs.shape[0] if xs.ndim == 2 else 0) if w is None else w)
    if xs.ndim != 2 or ws.shape != (xs.shape[0],):
        raise ValueError(
            f"x must be (samples, runs) and w (samples,); got {xs.shape} and {ws.shape}"
        )
    s1, s2, sw = (np.empty(xs.shape[1]) for _ in range(3))
    _moments(xs, ws, w is not None, s1, s2, sw)
    n = xs.shape[0]
    mean = s1 / n
    return mean, s2 / n - mean**2, sw if w is not None else None


def scale_and_shift(
    a: NDArray[np.float64], g: NDArray[np.float64], shift: NDArray[np.float64] | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``a *= g`` per run and then ``a += shift`` per sample, in place; each run's range.

    Parameters
    ----------
    a : ndarray, shape (samples, runs)
        Time-major, C-contiguous, writeable: changed in place.
    g : ndarray, shape (runs,)
        Each run's gain.
    shift : ndarray, shape (samples,), optional
        Added to every run after the scaling (nothing is added without it, so ``-0.0``
        stays ``-0.0`` as with ``*=`` alone).

    Returns
    -------
    lo, hi : ndarray, shape (runs,)
        Each run's smallest and largest value after the change (NaN is not tracked: the
        signals are finite by construction; :class:`~identification.episode.Episode`
        checks them).
    """
    if a.ndim != 2 or not a.flags.c_contiguous or not a.flags.writeable or a.dtype != float:
        raise ValueError(
            "a must be a writeable, C-contiguous float64 (samples, runs) array; got shape "
            f"{a.shape}, dtype {a.dtype}, C-contiguous {a.flags.c_contiguous}, writeable "
            f"{a.flags.writeable}"
        )
    gs = read_only_float64(g)
    d = read_only_float64(np.zeros(a.shape[0]) if shift is None else shift)
    if gs.shape != (a.shape[1],) or d.shape != (a.shape[0],):
        raise ValueError(
            f"g must have shape ({a.shape[1]},) and shift ({a.shape[0]},); "
            f"got {gs.shape} and {d.shape}"
        )
    lo, hi = np.empty(a.shape[1]), np.empty(a.shape[1])
    _scale_shift(a, gs, d, shift is not None, lo, hi)
    return lo, hi


@numba.njit(cache=True, nogil=True)
def _moments(
    x: NDArray[np.float64],
    w: NDArray[np.float64],
    cross: bool,
    s1: NDArray[np.float64],
    s2: NDArray[np.float64],
    sw: NDArray[np.float64],
) -> None:
    n, runs = x.shape
    for r in range(runs):
        s1[r] = 0.0
        s2[r] = 0.0
        sw[r] = 0.0
    for k in range(n):
        wk = w[k]
        for r in range(runs):
            v = x[k, r]
            s1[r] += v
            s2[r] += v * v
            if cross:
                sw[r] += wk * v


@numba.njit(cache=True, nogil=True)
def _scale_shift(
    a: NDArray[np.float64],
    g: NDArray[np.float64],
    d: NDArray[np.float64],
    add: bool,
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
) -> None:
    n, runs = a.shape
    for r in range(runs):
        lo[r] = np.inf
        hi[r] = -np.inf
    for k in range(n):
        dk = d[k]
        for r in range(runs):
            v = a[k, r] * g[r]
            if add:
                v += dk
            a[k, r] = v
            lo[r] = v if v < lo[r] else lo[r]
            hi[r] = v if v > hi[r] else hi[r]
