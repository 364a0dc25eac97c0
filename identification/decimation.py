"""Integer-factor FIR decimation as one matrix product (the fast path of the resampling).

``scipy.signal.resample_poly(x, 1, down, window=...)`` filters ``x`` with a linear-phase FIR
``h`` of ``2 half_len + 1`` taps (zeros assumed beyond both ends) and keeps every ``down``-th
output, centred: ``y[i] = sum_j h[j] x[i down + half_len - j]``. Its polyphase loop
(``upfirdn``) is compiled but not vectorised over runs; for the many runs of a Monte Carlo
chunk it was the largest part of the ARX stage (0.82 s of 1.31 s per 1,000 runs of the
paper's 100 Hz, 81.92 s windows decimated to 10 Hz).

Here the padded signal is cut into blocks of ``down`` samples, ``xb[b, p] = x_pad[b down +
p]``, so that with the reversed taps split the same way, ``g[q, p] = h[::-1][q down + p]``,

    ``y[i] = sum_q sum_p xb[i + q, p] g[q, p]``:

one BLAS product ``xb @ g.T`` of shape ``(blocks, Q)`` followed by the sum of its ``Q``
shifted columns (``Q = ceil(taps / down)``, 21 for 201 taps and ``down = 10``). The result
equals ``resample_poly``'s to rounding (the sums are taken in another order; tested against
it to 1e-13 of the signal's size) and takes about 0.10 s instead of 0.34 s per signal of
1,000 time-major runs of 8192 samples on this project's 2-core machine. Its temporary is
``21 / down`` times the input's size for scipy's design (2.1x at 100 -> 10 Hz).
"""

from __future__ import annotations

import numpy as np
import scipy.signal
from numpy.typing import NDArray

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
        h = scipy.signal.firwin(2 * 10 * max_rate + 1, 1.0 / max_rate, window=window)
    return h * up


def decimate_fir(
    x: NDArray[np.float64], taps: NDArray[np.float64], down: int, axis: int = -1
) -> NDArray[np.float64]:
    """``resample_poly(x, 1, down, axis=axis)`` with the (odd-length) ``taps``, by BLAS.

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
    half = (h.size - 1) // 2
    n_out = -(-n // down)
    q = -(-h.size // down)
    blocks = n_out + q - 1
    g = np.zeros(q * down)
    g[: h.size] = h[::-1]
    g = g.reshape(q, down)
    lead = x.shape[:-1]
    # Time-major (samples, runs) operands: blocks (b, p, runs) and one small product per
    # block, runs along the contiguous axis (a copy for run-major input: cheaper than the
    # skinny product (runs blocks, down) @ (down, Q) it would take otherwise).
    xt = x.reshape(-1, n).T
    pad = np.zeros((blocks * down, xt.shape[1]))
    pad[half : half + n] = xt[: blocks * down - half]
    full = np.matmul(g, pad.reshape(blocks, down, -1))  # (blocks, Q, runs)
    y = full[:n_out, 0].copy()
    for k in range(1, q):
        y += full[k : k + n_out, k]
    return np.moveaxis(y.T.reshape(*lead, n_out), -1, axis)
