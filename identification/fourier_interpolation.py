r"""Interpolation over frequency of the FC coefficients: the tilde quantities of Eq. (2).

At each disturbance frequency :math:`\nu_{1j}` the FC method needs the target-frequency
coefficients there, and at each target frequency the disturbance-frequency ones; neither is
measured, so they are interpolated from the neighbouring input frequencies of the other
forcing function (seed paper Sec. III.A).

What is interpolated
--------------------
Before interpolation every row is divided by its own forcing-function coefficient
(``U2 / Ft2``, ``E2 / Ft2``, ``X2 / Ft2``; ``U1 / Fd1``, ...), so what is interpolated are the
closed-loop responses from ``ft`` (``fd``) to ``u``, ``e``, ``x``: smooth functions of
frequency. Eq. (3) is homogeneous of degree zero in each row, so dividing a row by any complex
number leaves the estimate unchanged; for the paper's zero-phase multisines starting at the
window start the division changes only how the forcing amplitudes are interpolated (for the
log-magnitude scheme not at all), but with any other phases (random phases, a window that
starts after a run-in, as in the paper's own 8.08 s) the raw coefficients rotate from one
input frequency to the next and interpolating them would be meaningless.

The schemes
-----------
``interpolation`` selects the scheme (all linear in ``omega`` [rad/s] unless said otherwise):

``"linear-complex"`` (default)
    Linear interpolation of the complex values (real and imaginary parts), linear
    extrapolation beyond the outermost frequencies. This is what the paper describes
    ("interpolating these [coefficients] to the frequencies considered by ``fd``") and what
    ``interp1`` on complex Fourier coefficients does.
``"magnitude-phase"``
    Linear interpolation of the magnitude and of the phase unwrapped along the source
    frequencies (phase steps below pi between neighbouring input frequencies assumed).
``"log-magnitude-phase"``
    As ``"magnitude-phase"`` on ``log |.|`` (a straight line on a Bode plot's magnitude axis).
``"nearest"``
    The value at the nearest source frequency (ties go to the lower one).
``"cubic"``
    Not-a-knot cubic spline (:class:`scipy.interpolate.CubicSpline`) of the complex values.

How large the interpolation error is
------------------------------------
With noise-free, exactly periodic signals of the paper's loop (Table 1 pilot, Table 2
forcing) the only error of FC is this interpolation (``tests/identification/test_fourier.py``
checks FC there against Eq. (3) on independently interpolated closed-loop responses); it is
large where the closed-loop responses bend between the sparse input frequencies (4-5 rad/s)
and where ``Hpx`` amplifies the interpolated ``x`` response. Maximum relative error
``|Hpe_hat / Hpe - 1|`` and ``|Hpx_hat / Hpx - 1|`` over the 24 frequencies (pinned in
``tests/regression/test_fourier_regression.py``):

=======================  ==========  ==========
interpolation            ``Hpe``     ``Hpx``
=======================  ==========  ==========
``linear-complex``       24.1 %      41.5 %
``magnitude-phase``       8.0 %      21.0 %
``log-magnitude-phase``   3.3 %       8.9 %
``nearest``              25.4 %      45.9 %
``cubic``                18.4 %      39.2 %
=======================  ==========  ==========

On the discretely simulated noise-free loop of ``agents.simulation`` (sampled-data closed
loop, slightly different near its 4.5 rad/s resonance) ``linear-complex`` gives 25.1 % and
43.2 %.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.fourier_errors import (
    ForcingFrequencyError,
    FourierIdentificationError,
    SingularEquationsError,
)

__all__ = [
    "DEFAULT_INTERPOLATION",
    "INTERPOLATIONS",
    "Interpolation",
    "check_interpolation",
    "interpolate_coefficients",
    "interpolation_weights",
]

Interpolation = Literal[
    "linear-complex", "magnitude-phase", "log-magnitude-phase", "nearest", "cubic"
]

#: The interpolation schemes of :func:`interpolate_coefficients` (see the module docstring).
INTERPOLATIONS: tuple[str, ...] = (
    "linear-complex",
    "magnitude-phase",
    "log-magnitude-phase",
    "nearest",
    "cubic",
)
#: Interpolation the paper describes: linear in frequency on the complex coefficients.
DEFAULT_INTERPOLATION = "linear-complex"


def interpolation_weights(
    omega_src: ArrayLike, omega_dst: ArrayLike, method: str = "linear", *, extrapolate: bool = True
) -> NDArray[np.float64]:
    """Matrix ``W`` (n_dst, n_src) of a linear interpolation: ``v_dst = W @ v_src``.

    Eq. (2)'s tilde quantities of all runs at once are one matrix product with ``W``.

    Parameters
    ----------
    omega_src, omega_dst : array_like
        Ascending source and destination frequencies [rad/s].
    method : {"linear", "nearest", "cubic"}
        Piecewise linear, nearest neighbour (ties to the lower frequency), or not-a-knot cubic
        spline.
    extrapolate : bool
        Linear (cubic) extrapolation beyond the outermost source frequencies; with ``False``
        the end values are held (``numpy.interp``). Ignored for ``"nearest"``.

    Returns
    -------
    ndarray, shape (n_dst, n_src)
        Real weights; each row sums to 1.
    """
    xs = np.asarray(omega_src, dtype=float)
    xd = np.asarray(omega_dst, dtype=float)
    ns, nd = xs.size, xd.size
    if ns == 0:
        raise ForcingFrequencyError("interpolation needs at least one source frequency; got 0")
    if np.any(np.diff(xs) <= 0):
        raise FourierIdentificationError(
            f"source frequencies must be strictly ascending [rad/s]; got {xs}"
        )
    w = np.zeros((nd, ns))
    if method == "nearest" or ns == 1:
        w[np.arange(nd), np.argmin(np.abs(xd[:, None] - xs[None, :]), axis=1)] = 1.0
        return w
    if method == "cubic":
        from scipy.interpolate import CubicSpline  # here, not at import

        return CubicSpline(xs, np.eye(ns), axis=0, extrapolate=True)(xd)
    if method != "linear":
        raise FourierIdentificationError(
            f"method must be 'linear', 'nearest' or 'cubic'; got {method!r}"
        )
    i = np.clip(np.searchsorted(xs, xd, side="right") - 1, 0, ns - 2)
    a = (xd - xs[i]) / (xs[i + 1] - xs[i])
    if not extrapolate:
        a = np.clip(a, 0.0, 1.0)
    rows = np.arange(nd)
    w[rows, i] = 1.0 - a
    w[rows, i + 1] += a
    return w


def check_interpolation(interpolation: str) -> None:
    """Refuse an ``interpolation`` that is not one of :data:`INTERPOLATIONS`.

    Parameters
    ----------
    interpolation : str
        The scheme's name as given.

    Raises
    ------
    FourierIdentificationError
        Naming the schemes there are.
    """
    if interpolation not in INTERPOLATIONS:
        raise FourierIdentificationError(
            f"interpolation must be one of {INTERPOLATIONS}; got {interpolation!r}"
        )


def interpolate_coefficients(
    omega_src: ArrayLike,
    values: ArrayLike,
    omega_dst: ArrayLike,
    interpolation: Interpolation = DEFAULT_INTERPOLATION,
) -> NDArray[np.complex128]:
    """Interpolate complex values over frequency (Eq. 2's tilde quantities).

    Parameters
    ----------
    omega_src : array_like, shape (ns,)
        Ascending frequencies of ``values`` [rad/s].
    values : array_like of complex, shape (..., ns)
        Values to interpolate (any leading axes, e.g. runs).
    omega_dst : array_like, shape (nd,)
        Frequencies to interpolate to [rad/s].
    interpolation : str
        One of :data:`INTERPOLATIONS` (see the module docstring).

    Returns
    -------
    ndarray of complex, shape (..., nd)

    Examples
    --------
    >>> v = np.array([1.0, 1j])  # magnitude 1, phase 0 and 90 deg at 1 and 2 rad/s
    >>> complex(interpolate_coefficients([1.0, 2.0], v, [1.5], "linear-complex")[0])
    (0.5+0.5j)
    >>> z = interpolate_coefficients([1.0, 2.0], v, [1.5], "magnitude-phase")[0]
    >>> round(float(abs(z)), 6), round(float(np.degrees(np.angle(z))), 6)
    (1.0, 45.0)
    """
    check_interpolation(interpolation)
    v = np.asarray(values, dtype=complex)
    base = {"nearest": "nearest", "cubic": "cubic"}.get(interpolation, "linear")
    w = interpolation_weights(omega_src, omega_dst, base)
    if interpolation in ("linear-complex", "nearest", "cubic"):
        return v @ w.T
    mag = np.abs(v)
    if np.any(mag == 0):
        raise SingularEquationsError(
            f"{interpolation} interpolation needs non-zero values; got zeros at source "
            f"frequencies {np.asarray(omega_src)[np.any(mag == 0, axis=tuple(range(v.ndim - 1)))]}"
        )
    phase = np.unwrap(np.angle(v), axis=-1) @ w.T
    if interpolation == "magnitude-phase":
        return (mag @ w.T) * np.exp(1j * phase)
    return np.exp(np.log(mag) @ w.T + 1j * phase)
