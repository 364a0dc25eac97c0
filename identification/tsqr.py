"""Triangular factor of a tall matrix by blocked (tall-skinny) QR.

Every least-squares problem of the polynomial models -- the ARX fit (Eq. 12), the order
search, the prediction-error covariance and the initial conditions of a simulation -- is
solved from the ``R`` factor of ``[Phi | y]``; :func:`tsqr_r` is the one routine that
computes it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["tsqr_r"]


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
