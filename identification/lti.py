"""Three forms of ``scipy.signal`` that a study needs at every start, without its import.

``import scipy.signal`` takes 0.6-0.9 s on a 2-core machine (it imports ``scipy.stats``,
``scipy.optimize``, ``scipy.interpolate`` and ``scipy.ndimage`` in turn), and a Monte Carlo
study uses three of its functions on small polynomials before any run is flown: the
controller canonical form of a transfer function (the pilot model's and the washout's
discretisation), the zero-order-hold discretisation of the remnant filter of Eq. (21), and
the Kaiser-window lowpass of the ARX resampling (Sec. IV.D). They are written here with
scipy's own arithmetic, operation for operation, so the results are scipy's bit for bit
(tested against ``scipy.signal`` in ``tests/identification/test_lti.py``); every other use
of ``scipy.signal`` in the package imports it where it is called. The arithmetic is float64
whatever the inputs' type (scipy keeps float32), and an empty numerator is a zero gain, not
scipy's null system; neither occurs in the package.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.special
from numpy.typing import ArrayLike, NDArray

__all__ = ["kaiser_lowpass", "tf2ss", "zoh_tf"]

#: Leading numerator coefficients at most this large (after normalisation) are dropped, as
#: ``scipy.signal.normalize`` drops them.
_ZERO = 1e-14


def _normalize(num: ArrayLike, den: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``scipy.signal.normalize`` for one numerator: leading zeros of ``den`` trimmed, both
    divided by ``den[0]``, numerator coefficients below 1e-14 in front dropped (scipy warns
    of them; here they are the exact zeros of a product's rounding)."""
    b = np.atleast_1d(np.asarray(num, dtype=float))
    a = np.atleast_1d(np.asarray(den, dtype=float))
    if b.ndim != 1 or a.ndim != 1:
        raise ValueError(f"num and den must be 1-D coefficient sequences; got {b.shape}, {a.shape}")
    nonzero = np.flatnonzero(a)
    if nonzero.size == 0:
        raise ValueError("den must have at least one nonzero coefficient")
    a = a[nonzero[0] :]
    b, a = b / a[0], a / a[0]
    lead = 0
    while lead < b.size - 1 and abs(b[lead]) <= _ZERO:
        lead += 1
    return b[lead:], a


def tf2ss(
    num: ArrayLike, den: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``scipy.signal.tf2ss(num, den)`` for one input and one output: the controller
    canonical form.

    Parameters
    ----------
    num, den : array_like
        Coefficients in descending powers of ``s`` (or ``z``), ``len(num) <= len(den)``
        after normalisation.

    Returns
    -------
    A, B, C, D : ndarray
        Shapes ``(n, n)``, ``(n, 1)``, ``(1, n)``, ``(1, 1)`` with ``n = len(den) - 1``
        (``(1, 1)`` zeros for a static gain, as scipy).

    Raises
    ------
    ValueError
        An improper transfer function or a zero denominator.
    """
    b, a = _normalize(num, den)
    k = a.size
    if b.size > k:
        raise ValueError(
            f"improper transfer function: num has {b.size} coefficients, den {k}; "
            "num must not be longer than den"
        )
    b = np.concatenate([np.zeros(k - b.size), b])
    d = np.array([[b[0]]])
    if k == 1:
        return np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), d
    A = np.vstack([-a[1:][None, :], np.eye(k - 2, k - 1)])
    B = np.eye(k - 1, 1)
    C = b[None, 1:] - np.outer(b[:1], a[1:])
    return A, B, C, d


def zoh_tf(
    num: ArrayLike, den: ArrayLike, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``scipy.signal.cont2discrete((num, den), dt, method="zoh")`` for one input and output.

    The controller canonical form (:func:`tf2ss`), the exponential of
    ``[[A, B], [0, 0]] dt`` (:func:`scipy.linalg.expm`), and the discrete transfer function
    of the sampled system as ``scipy.signal.ss2tf`` forms it (``den = poly(Ad)``,
    ``num = poly(Ad - Bd C) + (D - 1) den``).

    Parameters
    ----------
    num, den : array_like
        Continuous transfer function, descending powers of ``s``.
    dt : float
        Sample time [s], > 0.

    Returns
    -------
    b, a : ndarray
        Numerator and denominator in powers of ``z^-1`` (``scipy.signal.lfilter`` form);
        ``b`` 1-D (scipy returns it as one row).
    """
    if not (isinstance(dt, (int, float, np.integer, np.floating)) and np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds; got {dt!r}")
    A, B, C, D = tf2ss(num, den)
    n = A.shape[0]
    em = np.vstack([np.hstack([A, B]), np.zeros((1, n + 1))])
    ms = scipy.linalg.expm(dt * em)[:n, :]
    ad, bd = ms[:, :n], ms[:, n:]
    a = np.poly(ad)
    b = np.poly(ad - np.dot(bd, np.atleast_2d(C[0, :]))) + (D[0] - 1) * a
    return b, a


def kaiser_lowpass(numtaps: int, cutoff: float, beta: float) -> NDArray[np.float64]:
    """``scipy.signal.firwin(numtaps, cutoff, window=("kaiser", beta))``: the windowed-sinc
    lowpass, scaled to unit gain at 0 Hz.

    Parameters
    ----------
    numtaps : int
        Number of taps, odd, >= 1.
    cutoff : float
        Cutoff as a fraction of the Nyquist frequency, in (0, 1).
    beta : float
        Kaiser window shape parameter.

    Returns
    -------
    ndarray, shape (numtaps,)
    """
    if isinstance(numtaps, bool) or not isinstance(numtaps, (int, np.integer)) or numtaps < 1:
        raise ValueError(f"numtaps must be a positive integer; got {numtaps!r}")
    if numtaps % 2 == 0:
        raise ValueError(
            f"numtaps must be odd (a lowpass of even length has zero gain at Nyquist); got "
            f"{numtaps}"
        )
    c = float(cutoff)
    if not 0 < c < 1:
        raise ValueError(f"cutoff must lie in (0, 1) (a fraction of Nyquist); got {cutoff!r}")
    alpha = 0.5 * (numtaps - 1)
    m = np.arange(0, numtaps, dtype=float) - alpha
    h = c * np.sinc(c * m) - 0.0 * np.sinc(0.0 * m)  # firwin's passband (0, c)
    h *= _kaiser(numtaps, float(beta))
    h /= np.sum(h * np.cos(np.pi * m * 0.0))
    return h


def _kaiser(m: int, beta: float) -> NDArray[np.float64]:
    """``scipy.signal.windows.kaiser(m, beta)`` (symmetric)."""
    if m == 1:
        return np.ones(1)
    n = np.arange(0, m, dtype=float)
    alpha = (m - 1) / 2.0
    return scipy.special.i0(beta * np.sqrt(1 - ((n - alpha) / alpha) ** 2.0)) / scipy.special.i0(
        np.asarray(beta, dtype=float)
    )
