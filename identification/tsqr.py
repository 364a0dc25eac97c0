"""Triangular factor of a tall matrix by Householder QR, and least squares from it.

Every least-squares problem of the polynomial models -- the ARX fit (Eq. 12), the order
search, the prediction-error covariance and the initial conditions of a simulation -- is
solved from the ``R`` factor of ``[Phi | y]``, by Householder QR (backward stable; the normal
equations are never formed):

* :func:`tsqr_r` -- LAPACK's QR (``numpy.linalg.qr``) in a blocked, tall-skinny form, for
  any shape: the order search, the PEM covariance and the initial conditions;
* :func:`lagged_r` -- the ARX fit's QR: a compiled (numba) Householder QR that keeps only
  ``R``, of regressions of lagged signal copies built run by run in one cache-resident
  buffer, so a batch's matrices are never stored;
* :func:`householder_r` -- the same compiled QR of matrices already assembled. It has no
  caller in the package: it is the building block that the tests check against LAPACK
  (equal to rounding, signs included) and :func:`lagged_r` against (bit for bit), and the
  entry point for a batch of small matrices of any other form.

:func:`lstsq_from_r` then gives the solution, the residual sum of squares and the unscaled
covariance ``R_11^{-1} R_11^{-T}`` by compiled triangular solves (Ljung 1999, Sec. 10.1).

The compiled routines are called with arguments of fixed types -- C-contiguous read-only
float64 views of the inputs (no copy where the input already is one), fresh output arrays
and Python ints -- so that one compiled version serves every call, whatever the inputs'
flags or layout (:func:`lagged_r`: one per number of signals).
"""

from __future__ import annotations

import operator

import numba
import numpy as np
from numpy.typing import NDArray

from identification.compiled import read_only_float64
from identification.errors import InputError

__all__ = ["householder_r", "lagged_r", "lstsq_from_r", "tsqr_r"]

#: Floating-point freedoms of the compiled QR: reassociation (so that the dot products and
#: sums of squares vectorise) and fused multiply-adds; NaN and inf keep their IEEE meaning.
_FASTMATH = {"reassoc", "contract"}


def tsqr_r(X: NDArray[np.float64]) -> NDArray[np.float64]:
    """Triangular factor ``R`` (..., k, k) of the QR factorisation of tall ``X`` (..., N, k).

    Tall-skinny QR (TSQR; Demmel, Grigori, Hoemmen and Langou, SIAM J. Sci. Comput. 34(1),
    2012, doi:10.1137/080731992): the rows are split into blocks of ``b = max(256, 4 k)``,
    every block is factored (one batched ``numpy.linalg.qr`` call over blocks and runs), the
    stacked ``R`` factors are factored again, and so on. The result is the Householder ``R``
    up to the signs of its rows, which change neither the least-squares solution nor
    ``R^{-1} R^{-T}``. The flop count equals one Householder QR; the gain is that every
    LAPACK call is small and cache-resident, so multi-threaded BLAS never synchronises on
    it (on a machine whose cores are busy, the direct call on a 790 x 25 matrix was measured
    up to 100 times slower than with one thread; the blocked one is not).

    Parameters
    ----------
    X : ndarray, shape (..., N, k)
        Tall matrices (``N >= k``), leading axes batched (runs, candidates).

    Returns
    -------
    ndarray, shape (..., k, k)
        Upper-triangular factors.
    """
    *lead, N, k = X.shape
    b = max(256, 4 * k)
    while N > b:
        nb = -(-N // b)
        if nb * b != N:
            X = np.concatenate([X, np.zeros((*lead, nb * b - N, k))], axis=-2)
        R = np.linalg.qr(X.reshape(-1, b, k), mode="r")
        X = R.reshape(*lead, nb * k, k)
        N = nb * k
    return np.linalg.qr(X, mode="r")


def householder_r(X: NDArray[np.float64], *, overwrite: bool = False) -> NDArray[np.float64]:
    """Triangular factor ``R`` (..., k, k) of tall ``X`` (..., N, k) by compiled Householder QR.

    LAPACK's algorithm (``dgeqr2``: reflector ``H_j = I - tau_j v_j v_j^T`` with ``v_j[0] =
    1`` and ``R[j, j] = -sign(x_jj) ||x_j||``, as ``dlarfg`` chooses it) applied column by
    column to every matrix, keeping only ``R``: the factor equals ``numpy.linalg.qr(X,
    mode="r")`` to rounding, signs included. The work is done on each matrix's columns as
    contiguous vectors, so the fastest input is a column-major one -- the transposed view of a
    C-contiguous ``(..., k, N)`` array; other layouts are copied into it first.

    Parameters
    ----------
    X : ndarray, shape (..., N, k)
        Tall matrices (``N >= k``), leading axes batched (runs).
    overwrite : bool
        Allow the factorisation to destroy ``X`` when it is already in the column-major
        layout and writable (no copy); else ``X`` is left unchanged.

    Returns
    -------
    ndarray, shape (..., k, k)
        Upper-triangular factors (zeros below the diagonal).

    Raises
    ------
    InputError
        If ``X`` has fewer than two axes or fewer rows than columns.
    """
    X = np.asarray(X, dtype=float)
    if X.ndim < 2 or X.shape[-2] < X.shape[-1]:
        raise InputError(f"householder_r needs tall matrices (..., N, k), N >= k; got {X.shape}")
    *lead, N, k = X.shape
    T = np.swapaxes(X, -1, -2)
    if overwrite and T.flags.c_contiguous and T.flags.writeable:
        T = T.reshape(-1, k, N)
    else:
        T = np.array(T, order="C").reshape(-1, k, N)
    e = _exponents(np.max(np.abs(T), axis=-1))  # (runs, k)
    T *= np.ldexp(1.0, -e)[..., None]
    R = np.zeros((T.shape[0], k, k))
    _householder_r(T, R)
    return np.ldexp(R, e[:, None, :]).reshape(*lead, k, k)


#: Range of the exponents of :func:`_exponents`: both ``2**e`` and ``2**-e`` are then normal
#: numbers (``2**1023`` would be finite, but ``2**-1023`` is subnormal).
_MIN_EXP, _MAX_EXP = -1022, 1022


def _exponents(amax: NDArray[np.float64]) -> NDArray[np.int64]:
    """Binary exponents ``e`` of column maxima: ``amax * 2**-e`` in [0.5, 1) for normal ``amax``.

    Scaling a column by a power of two is exact, and Householder QR commutes with it
    (``R(X D) = R(X) D`` bit for bit), so the compiled QR works on columns of largest entry
    near one: its sums of squares never under- or overflow, whatever order the compiler sums
    them in. ``e`` is clipped to ``[-1022, 1022]``, so that ``2**-e`` and ``2**e`` stay finite
    (``2**1074`` is not): a column of subnormal largest entry (``< 2**-1022``) is then scaled,
    exactly, to a largest entry in ``[2**-52, 0.5)``, and one of largest entry ``>= 2**1022``
    to ``[1, 4)``; both far from under- and overflow. ``e = 0`` for a zero or non-finite (inf,
    NaN) ``amax``.
    """
    amax = np.asarray(amax, dtype=float)
    ok = np.isfinite(amax) & (amax > 0)
    e = np.frexp(np.where(ok, amax, 1.0))[1]
    return np.where(ok, np.clip(e, _MIN_EXP, _MAX_EXP), 0).astype(np.int64)


@numba.njit(cache=True, nogil=True, fastmath=_FASTMATH)
def _householder_r(T: NDArray[np.float64], R: NDArray[np.float64]) -> None:  # pragma: no cover
    """``R[r]`` of ``T[r].T`` for every ``r``; ``T`` (runs, k, N) holds columns, destroyed."""
    for r in range(T.shape[0]):
        _house_one(T[r], R[r])


@numba.njit(cache=True, nogil=True, fastmath=_FASTMATH)
def _house_one(T: NDArray[np.float64], R: NDArray[np.float64]) -> None:  # pragma: no cover
    """``R`` (k, k) of ``T.T`` by Householder reflections (``dgeqr2``); ``T`` (k, N) destroyed."""
    k = T.shape[0]
    for j in range(k):
        # Slices from 0: numba then knows the indices are not negative and vectorises.
        a = T[j, j + 1 :]
        m = a.size
        s = 0.0
        for i in range(m):
            s += a[i] * a[i]
        xnorm = np.sqrt(s)
        alpha = T[j, j]
        if xnorm == 0.0:  # nothing below the diagonal: H_j = I (tau = 0)
            for c in range(j, k):
                R[j, c] = T[c, j]
            continue
        beta = -np.copysign(np.hypot(alpha, xnorm), alpha)
        tau = (beta - alpha) / beta
        scale = 1.0 / (alpha - beta)
        for i in range(m):
            a[i] *= scale
        R[j, j] = beta
        for c in range(j + 1, k):
            b = T[c, j + 1 :]
            w = 0.0
            for i in range(m):
                w += a[i] * b[i]
            w = (w + T[c, j]) * tau
            T[c, j] -= w
            for i in range(m):
                b[i] -= w * a[i]
            R[j, c] = T[c, j]


def lagged_r(
    signals: tuple[NDArray[np.float64], ...],
    columns: list[tuple[int, int, float]],
    t0: int,
) -> NDArray[np.float64]:
    """``R`` of a regression of lagged signal copies, built and factored run by run.

    Column ``c = (s, L, g)`` of the matrix of run ``r`` is ``g * signals[s][r, t0 - L : n -
    L]`` (rows ``t = t0 .. n - 1``): the ARX regression ``[Phi | y]`` of Eq. (12) is of this
    form. Each run's matrix is written into one cache-resident buffer and factored there by
    :func:`householder_r`'s algorithm (each signal of each run scaled by a power of two, as
    there), so the batch's matrices are never stored: the factor equals ``householder_r`` of
    the assembled matrix bit for bit. The signals are passed to the compiled loop as
    read-only C-contiguous views (copied only if not C-contiguous float64), so read-only,
    writable and mixed inputs share one compiled version per number of signals.

    Parameters
    ----------
    signals : tuple of array_like, each shape (runs, n)
        The signals.
    columns : list of (int, int, float)
        ``(signal index, lag [samples], sign)`` of every column (at least one),
        ``0 <= lag <= t0``.
    t0 : int
        First row (sample) of the regression, ``0 <= t0 <= n - len(columns)``.

    Returns
    -------
    ndarray, shape (runs, k, k)
        Upper-triangular factors, ``k = len(columns)``.

    Raises
    ------
    InputError
        For mismatched signals, a non-integer ``t0``, signal index or lag, a lag outside
        ``[0, t0]`` or fewer rows than columns.
    """
    sig = tuple(read_only_float64(s) for s in signals)
    if not sig or any(s.ndim != 2 or s.shape != sig[0].shape for s in sig):
        shapes = [s.shape for s in sig]
        raise InputError(f"lagged_r needs signals of one shape (runs, n); got shapes {shapes}")
    runs, n = sig[0].shape
    try:
        t0 = int(operator.index(t0))
        cols = np.array(
            [(operator.index(c[0]), operator.index(c[1])) for c in columns], dtype=np.int64
        ).reshape(-1, 2)
    except TypeError as exc:
        raise InputError(
            f"lagged_r needs an integer t0 and integer (signal, lag) in columns; got t0 = "
            f"{t0!r}: {exc}"
        ) from exc
    k = cols.shape[0]
    if k == 0:
        raise InputError("lagged_r needs at least one column; got none")
    if np.any(cols[:, 0] < 0) or np.any(cols[:, 0] >= len(sig)):
        raise InputError(f"lagged_r: a column's signal index is not in [0, {len(sig) - 1}]")
    if t0 < 0 or np.any(cols[:, 1] < 0) or np.any(cols[:, 1] > t0) or n - t0 < k:
        raise InputError(
            f"lagged_r: lags must lie in [0, t0 = {t0}] and n - t0 >= {k} rows (n = {n})"
        )
    e = np.stack([_exponents(np.max(np.abs(s), axis=-1)) for s in sig])  # (signals, runs)
    R = np.zeros((runs, k, k))
    gains = np.array([float(c[2]) for c in columns])
    _lagged_r(sig, cols[:, 0].copy(), cols[:, 1].copy(), gains, np.ldexp(1.0, e), t0, R)
    return R


@numba.njit(cache=True, nogil=True, fastmath=_FASTMATH)
def _lagged_r(
    S: tuple[NDArray[np.float64], ...],
    sig: NDArray[np.int64],
    lag: NDArray[np.int64],
    gain: NDArray[np.float64],
    pow2: NDArray[np.float64],
    t0: int,
    R: NDArray[np.float64],
) -> None:  # pragma: no cover
    """``R[r]`` of :func:`lagged_r` for every run ``r`` of the signals ``S`` (runs, n), each
    signal of each run divided by its power of two ``pow2`` (signals, runs) first."""
    runs, n = S[0].shape
    k = sig.size
    N = n - t0
    T = np.empty((k, N))
    for r in range(runs):
        for c in range(k):
            src = S[sig[c]][r, t0 - lag[c] : n - lag[c]]
            dst = T[c]
            g = gain[c] / pow2[sig[c], r]
            for i in range(N):
                dst[i] = g * src[i]
        _house_one(T, R[r])
        for c in range(k):
            for i in range(c + 1):
                R[r, i, c] *= pow2[sig[c], r]


def lstsq_from_r(
    R: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Least squares ``min ||Phi theta - y||`` from the QR factor ``R`` of ``[Phi | y]``.

    With ``R = [[R_11, r_12], [0, r_22]]`` (``R_11`` of size ``p = k - 1``): ``theta =
    R_11^{-1} r_12`` by back substitution, ``RSS = r_22^2`` and ``G = R_11^{-1} R_11^{-T} =
    (Phi^T Phi)^{-1}``, ``R_11^{-1}`` by back substitution column by column (as LAPACK's
    ``dtrsm`` does) and ``G`` from its upper triangle only (exactly symmetric). The caller
    checks the rank first: a zero on the diagonal of ``R_11`` gives inf/NaN here.

    Parameters
    ----------
    R : ndarray, shape (..., k, k)
        Upper-triangular factors, ``k >= 1``.

    Returns
    -------
    theta : ndarray, shape (..., k - 1)
    G : ndarray, shape (..., k - 1, k - 1)
        Unscaled covariance; ``sigma^2 G`` is the parameter covariance.
    rss : ndarray, shape (...)
        Residual sum of squares ``r_22^2``.

    Raises
    ------
    InputError
        If ``R`` is not a (batch of) square matrix of size at least 1.
    """
    R = np.asarray(R, dtype=float)
    if R.ndim < 2 or R.shape[-1] != R.shape[-2] or R.shape[-1] < 1:
        raise InputError(f"lstsq_from_r needs R of shape (..., k, k), k >= 1; got {R.shape}")
    *lead, k, _ = R.shape
    Rb = read_only_float64(R.reshape(-1, k, k))
    theta = np.empty((Rb.shape[0], k - 1))
    G = np.empty((Rb.shape[0], k - 1, k - 1))
    _solve_upper(Rb, theta, G)
    rss = R[..., k - 1, k - 1] ** 2
    return theta.reshape(*lead, k - 1), G.reshape(*lead, k - 1, k - 1), rss


@numba.njit(cache=True, nogil=True)
def _solve_upper(
    R: NDArray[np.float64], theta: NDArray[np.float64], G: NDArray[np.float64]
) -> None:  # pragma: no cover
    """``theta[r]`` and ``G[r]`` of :func:`lstsq_from_r` for every ``R[r]``."""
    runs, k, _ = R.shape
    p = k - 1
    Rinv = np.zeros((p, p))
    for r in range(runs):
        for i in range(p - 1, -1, -1):
            s = R[r, i, p]
            for m in range(i + 1, p):
                s -= R[r, i, m] * theta[r, m]
            theta[r, i] = s / R[r, i, i]
        for c in range(p):
            Rinv[c, c] = 1.0 / R[r, c, c]
            for i in range(c - 1, -1, -1):
                s = 0.0
                for m in range(i + 1, c + 1):
                    s += R[r, i, m] * Rinv[m, c]
                Rinv[i, c] = -s / R[r, i, i]
        for i in range(p):
            for j in range(i, p):
                s = 0.0
                for m in range(j, p):
                    s += Rinv[i, m] * Rinv[j, m]
                G[r, i, j] = s
                G[r, j, i] = s
