r"""Gain-crossover frequency and phase margin of an open loop (seed paper Sec. V.B.5, Fig. 13).

* :func:`crossover` -- from a sampled response, vectorised over runs (the FC method's 24
  points, or an ARX model on a dense grid);
* :func:`crossover_of` -- from a callable (an analytic or fitted model), refined by a root
  finder;
* :func:`open_loop` -- ``L = H Hc`` of a pilot response.

The gain-crossover frequency ``omega_c`` [rad/s] is where ``|L(j omega)|`` falls through 1;
the phase margin is ``180 deg + angle L(j omega_c)``, wrapped into (-180, 180] deg. Where
several downward crossings exist, ``which="first"`` (default) takes the lowest-frequency one.
Where there is **no** crossing in the range, the functions return ``nan`` and issue a
:class:`NoCrossoverWarning` (rather than raise), so that one bad run of a batch of 10,000 does
not stop the batch.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from identification.errors import InputError
from identification.frf import as_omega, as_response
from identification.jsonio import to_jsonable
from identification.pilot_model import KC_DEFAULT, hc_frf

__all__ = ["Crossover", "NoCrossoverWarning", "crossover", "crossover_of", "open_loop"]


class NoCrossoverWarning(RuntimeWarning):
    """``|L|`` does not fall through 1 inside the frequency range; the result is ``nan``."""


@dataclass(frozen=True, eq=False)
class Crossover:
    """Gain-crossover frequency and phase margin of an open loop ``L = H Hc``.

    Attributes
    ----------
    omega_c : float or ndarray
        Crossover frequency [rad/s] (``nan`` where there is none in the range).
    phase_margin_deg : float or ndarray
        Phase margin ``180 + angle L(j omega_c)`` [deg], wrapped into (-180, 180].
    """

    omega_c: NDArray[np.float64] | float
    phase_margin_deg: NDArray[np.float64] | float

    def to_json_dict(self) -> dict[str, Any]:
        """``{"crossover_rad_s": ..., "phase_margin_deg": ...}`` (``None`` for ``nan``)."""
        return to_jsonable(
            {"crossover_rad_s": self.omega_c, "phase_margin_deg": self.phase_margin_deg}
        )


def _wrap_deg(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Wrap angles [deg] into (-180, 180]."""
    return 180.0 - np.mod(180.0 - x, 360.0)


def open_loop(H: ArrayLike, omega: ArrayLike, Kc: float = KC_DEFAULT) -> NDArray[np.complex128]:
    """Open loop ``L = H Hc`` with ``Hc = Kc / (j omega)^2`` (Fig. 1).

    Parameters
    ----------
    H : array_like of complex, shape (..., N)
        Pilot response ``Hpe`` or ``Hpx`` [control unit / rad] (leading axes: runs).
    omega : array_like, shape (N,)
        Frequencies [rad/s], positive.
    Kc : float
        Gain of the controlled element [rad/s^2 per control unit].
    """
    h = as_response("H", H)
    om = as_omega(omega, h.shape[-1])
    return h * hc_frf(om, Kc)


def crossover(
    omega: ArrayLike, L: ArrayLike, *, which: Literal["first", "last"] = "first"
) -> Crossover:
    r"""Crossover frequency and phase margin from a sampled open loop, vectorised over runs.

    Between the two samples ``omega_i < omega_{i+1}`` that bracket ``|L| = 1`` (``|L_i| >= 1 >
    |L_{i+1}|``) the crossover is interpolated linearly in log frequency of the log magnitude,

    .. math:: t = \frac{\ln|L_i|}{\ln|L_i| - \ln|L_{i+1}|}, \qquad
              \ln\omega_c = (1 - t)\ln\omega_i + t\ln\omega_{i+1},

    and the phase, unwrapped along frequency, with the same ``t`` (also linear in
    ``ln omega``). This is the interpolation between Fourier-coefficient points that the
    paper blames for the large phase-margin errors of the FC method (Sec. V.B.5); on a dense
    grid of a continuous response its error is second order in the grid step (use
    :func:`crossover_of` for a callable).

    Parameters
    ----------
    omega : array_like, shape (N,)
        Frequencies [rad/s], positive, strictly increasing (sort FC points of both forcing
        functions first).
    L : array_like of complex, shape (..., N)
        Open-loop response (leading axes: runs).
    which : {"first", "last"}
        Lowest- or highest-frequency downward crossing where there are several.

    Returns
    -------
    Crossover
        Scalars for ``L`` of shape (N,), arrays of shape ``L.shape[:-1]`` otherwise; ``nan``
        (with a :class:`NoCrossoverWarning`) where ``|L|`` does not fall through 1.
    """
    Lc = as_response("L", L)
    om = as_omega(omega, Lc.shape[-1])
    if om.size < 2 or np.any(np.diff(om) <= 0):
        raise InputError("omega must hold at least 2 strictly increasing frequencies [rad/s]")
    if which not in ("first", "last"):
        raise InputError(f"which must be 'first' or 'last'; got {which!r}")
    if np.any(Lc == 0):
        raise InputError("L is zero at some frequency; the log magnitude is undefined")
    m = np.log(np.abs(Lc))
    phase = np.unwrap(np.angle(Lc), axis=-1)
    down = (m[..., :-1] >= 0) & (m[..., 1:] < 0)
    has = np.any(down, axis=-1)
    if which == "first":
        i = np.argmax(down, axis=-1)
    else:
        i = down.shape[-1] - 1 - np.argmax(down[..., ::-1], axis=-1)
    take = np.expand_dims(i, -1)
    m0 = np.take_along_axis(m, take, -1)[..., 0]
    m1 = np.take_along_axis(m, take + 1, -1)[..., 0]
    p0 = np.take_along_axis(phase, take, -1)[..., 0]
    p1 = np.take_along_axis(phase, take + 1, -1)[..., 0]
    lw = np.log(om)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = m0 / (m0 - m1)
    # Runs without a crossing are set to nan below; their t (from the first interval, any
    # size) must not overflow exp on the way.
    t = np.where(has, t, 0.0)
    omega_c = np.exp(lw[i] + t * (lw[i + 1] - lw[i]))
    pm = _wrap_deg(180.0 + np.degrees(p0 + t * (p1 - p0)))
    omega_c = np.where(has, omega_c, np.nan)
    pm = np.where(has, pm, np.nan)
    n_missing = int(np.size(has) - np.count_nonzero(has))
    if n_missing:
        warnings.warn(
            f"|L| does not fall through 1 between {om[0]:.4g} and {om[-1]:.4g} rad/s in "
            f"{n_missing} of {np.size(has)} responses; crossover and phase margin set to nan",
            NoCrossoverWarning,
            stacklevel=2,
        )
    if omega_c.ndim == 0:
        return Crossover(omega_c=float(omega_c), phase_margin_deg=float(pm))
    return Crossover(omega_c=omega_c, phase_margin_deg=pm)


def crossover_of(
    L: Callable[[NDArray[np.float64]], ArrayLike],
    omega_range: tuple[float, float] = (0.01, 100.0),
    *,
    n_grid: int = 2000,
    which: Literal["first", "last"] = "first",
    xtol: float = 1e-12,
) -> Crossover:
    """Crossover frequency and phase margin of a continuous open loop given as a callable.

    ``L`` is evaluated on a log-spaced grid of ``n_grid`` points over ``omega_range``; the
    bracketing interval of the chosen downward crossing of ``|L| = 1`` is then refined with
    Brent's method on ``ln|L|`` as a function of ``ln omega``, and the phase is evaluated at
    the root.

    Parameters
    ----------
    L : callable
        ``L(omega) -> complex array of shape (n,)`` for ``omega`` [rad/s] of shape (n,), e.g.
        ``lambda w: params.Hpe(w) * hc_frf(w)``.
    omega_range : (float, float)
        Search range [rad/s].
    n_grid : int
        Grid points (must resolve separate crossings).
    which : {"first", "last"}
        See :func:`crossover`.
    xtol : float
        Tolerance on ``ln omega_c``.

    Returns
    -------
    Crossover
        Scalars; ``nan`` with a :class:`NoCrossoverWarning` where there is no crossing.
    """
    lo, hi = (float(v) for v in omega_range)
    if not (0 < lo < hi and np.isfinite(hi)):
        raise InputError(f"omega_range must be 0 < low < high [rad/s]; got {omega_range}")
    if n_grid < 2:
        raise InputError(f"n_grid must be at least 2; got {n_grid}")
    grid = np.geomspace(lo, hi, n_grid)
    values = as_response("L(omega)", L(grid))
    if values.shape != grid.shape:
        raise InputError(f"L(omega) must return shape {grid.shape}; got {values.shape}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NoCrossoverWarning)
        coarse = crossover(grid, values, which=which)
    if np.isnan(coarse.omega_c):
        warnings.warn(
            f"|L| does not fall through 1 between {lo:.4g} and {hi:.4g} rad/s; "
            "crossover and phase margin set to nan",
            NoCrossoverWarning,
            stacklevel=2,
        )
        return coarse
    i = int(np.searchsorted(grid, coarse.omega_c)) - 1
    i = min(max(i, 0), n_grid - 2)

    def log_mag(s: float) -> float:
        return float(np.log(np.abs(np.asarray(L(np.array([np.exp(s)])))[0])))

    a, b = np.log(grid[i]), np.log(grid[i + 1])
    if log_mag(a) == 0.0:
        s_c = a
    else:
        s_c = brentq(log_mag, a, b, xtol=xtol)
    w_c = float(np.exp(s_c))
    phase_c = float(np.angle(np.asarray(L(np.array([w_c])))[0]))  # the wrap makes any branch do
    return Crossover(omega_c=w_c, phase_margin_deg=float(_wrap_deg(180.0 + np.degrees(phase_c))))
