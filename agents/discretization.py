"""Exact discretisation of a delayed continuous filter for a first-order-hold input.

The pilot model's paths are continuous transfer functions behind pure time delays
``e^{-tau s}`` with ``tau`` not a multiple of the sample time. :func:`foh_delay_discretize`
builds the discrete-time recursion that is *exact* when the filter input is the piecewise
linear interpolation of its samples (first-order / triangle hold), for any ``tau >= 0``:

.. math::

    s_k = \\Phi s_{k-1} + G \\,[v_{k-m},\\; v_{k-m-1},\\; v_{k-m-2}]^T, \\qquad
    y_k = C s_k + D\\,((1 - \\alpha) v_{k-m} + \\alpha v_{k-m-1})

with ``tau = (m + alpha) T``, ``0 <= alpha < 1``. Over one sample the delayed interpolant is
linear on ``[t_{k-1}, t_{k-1} + alpha T]`` and on ``[t_{k-1} + alpha T, t_k]``; each piece is
integrated exactly with the block matrix exponential of ``[[A, B, 0], [0, 0, 1], [0, 0, 0]]``
(Franklin, Powell & Workman, *Digital Control of Dynamic Systems*, 3rd ed., Sec. 6.3.2, the
triangle-hold equivalent). For a signal band-limited well below Nyquist the remaining error is
the triangle hold's ``sinc^2(omega T / 2) ~ 1 - (omega T)^2 / 12`` (0.22 % at 16.3 rad/s with
``T = 0.01 s``), and zero for an input that *is* piecewise linear (the roll rate of a
zero-order-held double integrator).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from identification.lti import tf2ss

__all__ = ["DelayedFilter", "foh_delay_discretize"]


@dataclass(frozen=True)
class DelayedFilter:
    """Discrete recursion of a delayed continuous SISO filter (see module docstring).

    Attributes
    ----------
    Phi : ndarray, shape (ns, ns)
        State transition over one sample.
    G : ndarray, shape (ns, 3)
        Gains of the delayed input samples ``v_{k-m}, v_{k-m-1}, v_{k-m-2}``.
    C : ndarray, shape (ns,)
        Output row.
    D : float
        Direct feed-through of the continuous filter.
    m : int
        Whole-sample part of the delay.
    alpha : float
        Fractional part of the delay, in [0, 1).
    """

    Phi: NDArray[np.float64]
    G: NDArray[np.float64]
    C: NDArray[np.float64]
    D: float
    m: int
    alpha: float

    @property
    def n_states(self) -> int:
        """Number of states ``ns`` of the recursion."""
        return int(self.Phi.shape[0])

    def frf(self, omega: ArrayLike, dt: float) -> NDArray[np.complex128]:
        """Frequency response of the recursion at ``z = e^{j omega dt}``.

        Parameters
        ----------
        omega : array_like
            Frequencies [rad/s].
        dt : float
            Sample time [s] the recursion was built for.

        Returns
        -------
        ndarray of complex, shape of ``omega``
            The response [output unit / input unit].
        """
        z = np.exp(1j * np.asarray(omega, dtype=float) * dt)
        out = np.empty(z.shape, dtype=complex)
        eye = np.eye(self.n_states)
        for i, zi in np.ndenumerate(z):
            zd = zi ** (-self.m)
            taps = self.G @ np.array([zd, zd / zi, zd / zi**2])
            out[i] = self.C @ np.linalg.solve(zi * eye - self.Phi, zi * taps)
            out[i] += self.D * zd * ((1 - self.alpha) + self.alpha / zi)
        return out


def _pieces(A: NDArray, B: NDArray, h: float) -> tuple[NDArray, NDArray, NDArray]:
    """``Phi(h)``, ``Gamma0(h)``, ``Gamma1(h)`` for an input ``w_a + slope * sigma`` over ``h``."""
    ns = A.shape[0]
    M = np.zeros((ns + 2, ns + 2))
    M[:ns, :ns] = A
    M[:ns, ns] = B
    M[ns, ns + 1] = 1.0
    E = scipy.linalg.expm(M * h)
    return E[:ns, :ns], E[:ns, ns], E[:ns, ns + 1]


def foh_delay_discretize(num: ArrayLike, den: ArrayLike, delay: float, dt: float) -> DelayedFilter:
    """Discretise ``num(s)/den(s) * e^{-delay s}`` exactly for a first-order-hold input.

    Parameters
    ----------
    num, den : array_like
        Polynomial coefficients in descending powers of ``s``; proper (``len(num) <= len(den)``).
    delay : float
        Pure time delay [s], >= 0; any value, not only multiples of ``dt``.
    dt : float
        Sample time [s], > 0.

    Returns
    -------
    DelayedFilter
    """
    if not np.isfinite(delay) or delay < 0:
        raise ValueError(f"delay must be a finite number >= 0 s; got {delay}")
    if not np.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt must be > 0 s; got {dt}")
    A, B, C, D = tf2ss(num, den)  # scipy.signal.tf2ss's form, bit for bit
    B = B[:, 0]
    C = C[0]
    D_val = float(D[0, 0]) if np.size(D) else 0.0
    steps = delay / dt
    m = int(np.floor(steps + 1e-9))
    alpha = float(steps - m)
    if alpha < 1e-9:
        alpha = 0.0
    ns = A.shape[0]
    # Input samples vector: [v_{k-m}, v_{k-m-1}, v_{k-m-2}].
    G = np.zeros((ns, 3))
    Phi = np.eye(ns)
    # Piece 1 (length alpha*dt): from (1-a) v_{k-m-1} + a v_{k-m-2} to v_{k-m-1}.
    if alpha > 0:
        h1 = alpha * dt
        P1, G0, G1 = _pieces(A, B, h1)
        w_a = np.array([0.0, 1 - alpha, alpha])
        w_b = np.array([0.0, 1.0, 0.0])
        G = np.outer(G0, w_a) + np.outer(G1, (w_b - w_a) / h1)
        Phi = P1
    # Piece 2 (length (1-alpha)*dt): from v_{k-m-1} to (1-a) v_{k-m} + a v_{k-m-1}.
    h2 = (1 - alpha) * dt
    P2, G0, G1 = _pieces(A, B, h2)
    w_a = np.array([0.0, 1.0, 0.0])
    w_b = np.array([1 - alpha, alpha, 0.0])
    G = P2 @ G + np.outer(G0, w_a) + np.outer(G1, (w_b - w_a) / h2)
    Phi = P2 @ Phi
    return DelayedFilter(Phi=Phi, G=G, C=np.asarray(C, dtype=float), D=D_val, m=m, alpha=alpha)
