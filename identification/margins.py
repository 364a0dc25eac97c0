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

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.compiled import read_only_float64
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

    and the phase, unwrapped along frequency (as ``np.unwrap``, bit for bit, but only up to
    the bracket), with the same ``t`` (also linear in ``ln omega``). This is the
    interpolation between Fourier-coefficient points that the paper blames for the large
    phase-margin errors of the FC method (Sec. V.B.5); on a dense grid of a continuous
    response its error is second order in the grid step (use :func:`crossover_of` for a
    callable).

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
    # log|L| and angle L by numpy's own (SIMD) loops, on L as given: the scalar abs, log and
    # atan2 of a numba kernel differ from them in the last bit for 7-35 % of the values (seen
    # on an AVX-512 machine). The kernel then finds the bracket and unwraps up to it only.
    lead, n = Lc.shape[:-1], Lc.shape[-1]
    m = read_only_float64(np.log(np.abs(Lc)).reshape(-1, n))
    angle = read_only_float64(np.angle(Lc).reshape(-1, n))
    i = np.empty(m.shape[0], dtype=np.intp)
    has = np.empty(m.shape[0], dtype=np.bool_)
    m0, m1, p0, p1 = np.empty((4, m.shape[0]))
    _bracket(m, angle, which == "last", i, has, m0, m1, p0, p1)
    i, has, m0, m1, p0, p1 = (a.reshape(lead) for a in (i, has, m0, m1, p0, p1))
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
        from scipy.optimize import brentq  # here, not at import

        s_c = brentq(log_mag, a, b, xtol=xtol)
    w_c = float(np.exp(s_c))
    phase_c = float(np.angle(np.asarray(L(np.array([w_c])))[0]))  # the wrap makes any branch do
    return Crossover(omega_c=w_c, phase_margin_deg=float(_wrap_deg(180.0 + np.degrees(phase_c))))


#: ``np.unwrap``'s period and half period [rad] (``2 pi / 2`` is ``pi`` exactly).
_PERIOD = 2.0 * np.pi
_HALF = _PERIOD / 2.0


@numba.njit(cache=True, nogil=True)
def _bracket(
    m: NDArray[np.float64],
    angle: NDArray[np.float64],
    last: bool,
    i_out: NDArray[np.intp],
    has_out: NDArray[np.bool_],
    m0_out: NDArray[np.float64],
    m1_out: NDArray[np.float64],
    p0_out: NDArray[np.float64],
    p1_out: NDArray[np.float64],
) -> None:
    """Per run (row): the first (or ``last``) downward crossing ``m[i] >= 0 > m[i + 1]`` of the
    log magnitude ``m``, and the phase ``angle`` unwrapped up to ``i + 1``.

    The unwrapping repeats ``np.unwrap``'s operations in its order, so that the phases equal
    its output bit for bit: ``dd = p[k + 1] - p[k]``, ``ddmod = mod(dd + pi, 2 pi) - pi``
    (Python's ``mod``: the sign of the divisor), ``ddmod = pi`` where it is ``-pi`` and
    ``dd > 0``, the correction ``ddmod - dd`` (0 where ``|dd| < pi``) summed from ``k = 0``
    in sequence, ``up[k + 1] = p[k + 1] + sum``. A run without a crossing gets ``i = 0``
    and ``has`` False (its values are set to NaN by the caller, whichever ``which``).
    """
    runs, n = m.shape
    for r in range(runs):
        i = -1
        if last:
            for k in range(n - 2, -1, -1):
                if m[r, k] >= 0 and m[r, k + 1] < 0:
                    i = k
                    break
        else:
            for k in range(n - 1):
                if m[r, k] >= 0 and m[r, k + 1] < 0:
                    i = k
                    break
        has_out[r] = i >= 0
        i = max(i, 0)
        i_out[r] = i
        m0_out[r] = m[r, i]
        m1_out[r] = m[r, i + 1]
        total = 0.0
        up = angle[r, 0]
        for k in range(i + 1):
            if k == i:
                p0_out[r] = up
            dd = angle[r, k + 1] - angle[r, k]
            correction = 0.0
            if not abs(dd) < _HALF:  # np.unwrap computes and then discards the rest
                # numba's float % is Python's (and np.mod's): fmod, then the divisor's sign
                ddmod = (dd + _HALF) % _PERIOD - _HALF
                if ddmod == -_HALF and dd > 0:
                    ddmod = _HALF
                correction = ddmod - dd
            total = correction if k == 0 else total + correction
            up = angle[r, k + 1] + total
        p1_out[r] = up
