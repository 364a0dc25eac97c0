"""Integer-factor FIR decimation by one compiled loop (the fast path of the resampling).

``scipy.signal.resample_poly(x, 1, down, window=...)`` filters ``x`` with a linear-phase FIR
``h`` of ``2 half_len + 1`` taps (zeros assumed beyond both ends) and keeps every ``down``-th
output, centred:

    ``y[i] = sum_j h[j] x[i down + half_len - j]``.

Its polyphase loop (``upfirdn``) is compiled but not vectorised over runs; for the many runs
of a Monte Carlo chunk it was the largest part of the ARX stage (0.82 s of 1.31 s per 1,000
runs of the paper's 100 Hz, 81.92 s windows decimated to 10 Hz). Here the sum is one
compiled (numba) loop over the kept outputs and the taps, with the runs innermost on
time-major memory (``(samples, runs)``, as simulations record it), so that it runs as vector
instructions; only the outputs kept are computed. The result equals ``resample_poly``'s to
rounding (the sum is taken in another order; tested against it to 1e-13 of the signal's
size). Per signal of 1,000 time-major runs of 8192 samples on this project's 2-core machine:
about 0.09 s, against 0.16 s for the blocked BLAS product used before and 0.34 s for
``resample_poly``.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from identification.compiled import read_only_float64
from identification.lti import kaiser_lowpass

__all__ = ["decimate_fir", "resample_poly_taps"]


def resample_poly_taps(
    up: int, down: int, window: str | tuple | NDArray[np.float64]
) -> NDArray[np.float64]:
    """The FIR taps ``scipy.signal.resample_poly`` uses for ``window``, times ``up``.

    Parameters
    ----------
    up, down : int
        Resampling factors in lowest terms.
    window : str, tuple, list or ndarray
        A window for ``scipy.signal.firwin`` (scipy's design: ``20 max(up, down) + 1`` taps,
        cutoff at the new Nyquist frequency), or the taps themselves.

    Returns
    -------
    ndarray
        The taps [-], times ``up``.
    """
    if isinstance(window, (np.ndarray, list)):
        h = np.array(window, dtype=float)
    else:
        max_rate = max(up, down)
        numtaps, cutoff = 2 * 10 * max_rate + 1, 1.0 / max_rate
        if isinstance(window, tuple) and len(window) == 2 and window[0] == "kaiser":
            # scipy's firwin, bit for bit, without importing scipy.signal (identification.lti)
            h = kaiser_lowpass(numtaps, cutoff, float(window[1]))
        else:
            import scipy.signal

            h = scipy.signal.firwin(numtaps, cutoff, window=window)
    return h * up


def decimate_fir(
    x: NDArray[np.float64], taps: NDArray[np.float64], down: int, axis: int = -1
) -> NDArray[np.float64]:
    """``resample_poly(x, 1, down, axis=axis)`` with the (odd-length) ``taps``, compiled.

    Parameters
    ----------
    x : ndarray of float
        Signals; ``axis`` is time. Time-major memory (a ``(runs, samples)`` view of a
        ``(samples, runs)`` array, as simulations record it) is used as it is; other layouts
        are copied to it first.
    taps : ndarray, shape (2 half_len + 1,)
        The filter, as :func:`resample_poly_taps` gives it (already times ``up = 1``).
    down : int
        Decimation factor, >= 2.
    axis : int
        The time axis of ``x``.

    Returns
    -------
    ndarray
        ``ceil(n / down)`` samples along ``axis`` (time-major memory):
        ``y[i] = sum_j taps[j] x[i down + half_len - j]``, zeros beyond the record's ends, as
        ``resample_poly`` with ``padtype="constant"``.
    """
    h = np.asarray(taps, dtype=float)
    if h.ndim != 1 or h.size % 2 != 1:
        raise ValueError(f"taps must be a 1-D array of odd length; got shape {h.shape}")
    if isinstance(down, bool) or not isinstance(down, (int, np.integer)) or down < 2:
        raise ValueError(
            f"down must be an integer >= 2 (1 is no decimation: resample_poly returns the "
            f"signal unfiltered); got {down!r}"
        )
    x = np.moveaxis(np.asarray(x, dtype=float), axis, -1)
    n = x.shape[-1]
    if n < 1:
        raise ValueError("x has no samples along the time axis")
    n_out = -(-n // down)
    lead = x.shape[:-1]
    # Time-major (samples, runs): a free view for the runs of a simulation, else a copy.
    xt = read_only_float64(x.reshape(-1, n).T)
    y = np.empty((n_out, xt.shape[1]))
    _fir_decimate(xt, read_only_float64(h), int(down), y)
    return np.moveaxis(y.T.reshape(*lead, n_out), -1, axis)


@numba.njit(cache=True, nogil=True)
def _fir_decimate(
    x: NDArray[np.float64], h: NDArray[np.float64], down: int, out: NDArray[np.float64]
) -> None:
    """``out[i] = sum_j h[j] x[i down + half - j]`` over the taps inside the record (time-major)."""
    n, runs = x.shape
    half = (h.size - 1) // 2
    for i in range(out.shape[0]):
        c = i * down + half
        j0 = max(0, c - (n - 1))
        j1 = min(h.size - 1, c)
        for r in range(runs):
            out[i, r] = 0.0
        for j in range(j0, j1 + 1):
            hj = h[j]
            row = x[c - j]
            for r in range(runs):
                out[i, r] += hj * row[r]
