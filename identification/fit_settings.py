"""Settings of the pilot-model fit (bounds, start grid, tolerances, CRLB normalisation).

Which defaults come from the seed paper, and which are only right for its pilot
---------------------------------------------------------------------------------
The paper gives neither its fit bounds nor its start values (Sec. V.B.4); every default here
is this project's choice. The fit holds no time constant of the paper fixed except the
vestibular ``tau_v1``, ``tau_v2`` of Eq. (19), which the paper holds too (Sec. V.B.4) and which
:func:`identification.fit.fit_pilot_model` takes from its ``start``/``tau_v1``/``tau_v2``
arguments (Table 1's 0.10 s and 6.00 s when none is given, recorded in every result).

* Bounds (:data:`DEFAULT_BOUNDS`) are wide physical ranges, not Table 1: gains positive (the
  sign convention ``u = Hpe e - Hpx x`` of Eq. (1) makes a stabilising pilot's gains positive
  for a plant of positive gain; a plant of negative gain needs other bounds), delays 0-1 s
  (Table 1: 0.32 s, 0.29 s), a lead up to 20 s (its corner, 0.05 rad/s, lies far below the
  lowest input frequency of Table 2, 0.38 rad/s, where the data no longer constrain it: a fit
  that ends on this bound has not identified the lead), ``zeta_nm`` 0.001-2 and ``omega_nm``
  1-40 rad/s.
* ``delay_grid`` (0-0.60 s in steps of 0.04 s) must hold a point in every basin of the
  delays, whose local minima lie ``2 pi / omega_max`` apart: 0.385 s for the paper's input
  band (``omega_max`` = 16.3 rad/s), about ten grid steps. A recording whose input band
  reaches beyond about 80 rad/s (spacing under two steps), or a pilot whose delays exceed
  0.6 s, needs a finer or longer grid.
* ``zeta_grid`` and ``omega_nm_grid`` (6-24 rad/s) are centred on Table 1's pilot (0.30,
  12 rad/s) and span a factor of two each way. They only pick starts; the refinement is free
  within the bounds, and noise-free responses of pilots with ``omega_nm`` of 8, 20 and
  30 rad/s and other gains, delays and bands are fitted exactly from them (tested). For noisy
  estimates of a pilot whose neuromuscular mode lies well outside 6-24 rad/s (another
  manipulator, another task), a grid around it is the safer start.

On a bound
----------
A fitted parameter within ``bound_tolerance`` (default 1e-6) of its bound range
``high - low`` from a bound is *on* it (:meth:`FitSettings.bound_sides`): the fit stopped
there because the bound held it, so the value is the bound's, not an estimate, and the bound
of Eq. (A4) (a curvature at an interior minimum) does not describe it. Both solvers end such
a parameter on the bound itself: the batched Levenberg-Marquardt method clips to the box (the
distance is 0), scipy's trust-region reflective method stays strictly inside and stops within
about 2e-13 of the range; in 200 runs of the seed paper's study the nearest parameter *not*
held by a bound lay 3.7e-5 of its range (``Kv`` = 0.0037) away, so 1e-6 separates the two
with a wide margin on either side.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.errors import InputError
from identification.pilot_model import FIT_PARAMETER_NAMES

__all__ = ["DEFAULT_BOUNDS", "FitSettings", "bound_sides"]

#: Default bounds of the seven fitted parameters (units of ``PilotModelParameters.UNITS``);
#: the project's choice, not the paper's (see the module notes).
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "Kv": (1e-6, 100.0),
    "tau_vl": (0.0, 20.0),
    "tau_v": (0.0, 1.0),
    "Km": (1e-6, 100.0),
    "tau_m": (0.0, 1.0),
    "zeta_nm": (1e-3, 2.0),
    "omega_nm": (1.0, 40.0),
}
#: Parameters that PilotModelParameters requires >= 0 (delays, lead) or > 0.
_NONNEGATIVE = ("tau_vl", "tau_v", "tau_m")
_POSITIVE = ("zeta_nm", "omega_nm")
_GRIDS = ("delay_grid", "zeta_grid", "omega_nm_grid")


@dataclass(frozen=True)
class FitSettings:
    """Settings of the pilot-model fit (JSON-serialisable via :meth:`to_json_dict`).

    Which defaults suit which pilots: see the module notes.

    Parameters
    ----------
    bounds : dict
        ``name -> (low, high)`` for the seven parameters (defaults :data:`DEFAULT_BOUNDS`;
        names left out keep their default). Delays and ``tau_vl`` need ``low >= 0`` [s],
        ``zeta_nm`` and ``omega_nm`` ``low > 0``.
    delay_grid : tuple of float
        Candidate delays [s] for ``tau_v`` and ``tau_m`` in the start search.
    zeta_grid : tuple of float
        Candidate neuromuscular damping ratios [-] in the start search.
    omega_nm_grid : tuple of float
        Candidate neuromuscular frequencies [rad/s] in the start search.
    n_refine : int
        Number of best grid starts refined (plus a user start, if given).
    multistart : bool
        ``False``: refine only the user start (or, without one, the best grid point).
    max_iter : int
        Iterations of the batched Levenberg-Marquardt method; function evaluations for scipy.
    ftol, xtol : float
        Relative tolerances on the cost decrease and on the step, in (0, 1).
    crlb_normalisation : {"fisher", "paper"}
        ``"fisher"``: ``diag(F^-1)`` with ``F = (N_f / 2) M``; ``"paper"``: the literal
        ``diag(M^-1)`` of Eq. (A4) (see :mod:`identification.fit`).
    crlb_residual_scaling : bool
        Also scale the bound by the reduced chi-square ``chi^2 / (4 N_f - 7)`` when standard
        deviations are given (always done with unit weights). This corrects for standard
        deviations that understate the actual errors of the estimates.
    chunk_size : int
        Runs per vectorised chunk in :func:`~identification.fit.fit_pilot_model_batch`
        (memory).
    bound_tolerance : float
        A fitted parameter within this fraction of its bound range ``high - low`` from a
        bound is on that bound (see the module notes), in [0, 0.5).

    Raises
    ------
    InputError
        For bounds of unknown parameters, reversed or non-finite bounds, empty grids,
        tolerances outside (0, 1) or a ``bound_tolerance`` outside [0, 0.5).
    """

    bounds: dict[str, tuple[float, float]] = field(default_factory=lambda: dict(DEFAULT_BOUNDS))
    delay_grid: tuple[float, ...] = tuple(float(v) for v in np.round(np.arange(0, 0.61, 0.04), 2))
    zeta_grid: tuple[float, ...] = (0.15, 0.35, 0.7)
    omega_nm_grid: tuple[float, ...] = (6.0, 9.0, 12.0, 16.0, 24.0)
    n_refine: int = 3
    multistart: bool = True
    max_iter: int = 200
    ftol: float = 1e-10
    xtol: float = 1e-10
    crlb_normalisation: Literal["fisher", "paper"] = "fisher"
    crlb_residual_scaling: bool = False
    chunk_size: int = 2048
    bound_tolerance: float = 1e-6

    def __post_init__(self) -> None:
        object.__setattr__(self, "bounds", _checked_bounds(self.bounds))
        for name in _GRIDS:
            grid = tuple(float(v) for v in getattr(self, name))
            if not grid or not all(np.isfinite(grid)):
                raise InputError(f"{name} must be a non-empty sequence of finite numbers")
            object.__setattr__(self, name, grid)
        if self.n_refine < 1:
            raise InputError(f"n_refine must be at least 1; got {self.n_refine}")
        if self.max_iter < 1 or self.chunk_size < 1:
            raise InputError(
                f"max_iter and chunk_size must be positive; got {self.max_iter}, {self.chunk_size}"
            )
        if not (0 < self.ftol < 1 and 0 < self.xtol < 1):
            raise InputError(f"ftol and xtol must lie in (0, 1); got {self.ftol}, {self.xtol}")
        if not 0 <= self.bound_tolerance < 0.5:
            raise InputError(f"bound_tolerance must lie in [0, 0.5); got {self.bound_tolerance}")
        if self.crlb_normalisation not in ("fisher", "paper"):
            raise InputError(
                f"crlb_normalisation must be 'fisher' or 'paper'; got {self.crlb_normalisation!r}"
            )

    @property
    def lower(self) -> NDArray[np.float64]:
        """Lower bounds in :data:`FIT_PARAMETER_NAMES` order."""
        return np.array([self.bounds[n][0] for n in FIT_PARAMETER_NAMES])

    @property
    def upper(self) -> NDArray[np.float64]:
        """Upper bounds in :data:`FIT_PARAMETER_NAMES` order."""
        return np.array([self.bounds[n][1] for n in FIT_PARAMETER_NAMES])

    def bound_sides(self, theta: ArrayLike) -> NDArray[np.int8]:
        """Which bound each fitted parameter is on: -1 lower, +1 upper, 0 neither.

        Parameters
        ----------
        theta : array_like, shape (..., 7)
            Fitted parameters in :data:`FIT_PARAMETER_NAMES` order; NaN (a failed fit) is on
            no bound.

        Returns
        -------
        ndarray of int8, shape (..., 7)
            Within ``bound_tolerance`` of the range from the lower (-1) or upper (+1) bound.
        """
        return bound_sides(theta, self.lower, self.upper, self.bound_tolerance)

    def on_bound(self, theta: ArrayLike) -> NDArray[np.bool_]:
        """``bound_sides(theta) != 0``: each parameter is on one of its bounds, (..., 7).

        Parameters
        ----------
        theta : array_like, shape (..., 7)
            Fitted parameters in :data:`FIT_PARAMETER_NAMES` order.
        """
        return self.bound_sides(theta) != 0

    @classmethod
    def from_record(cls, record: Mapping[str, Any] | None) -> FitSettings:
        """The bounds and ``bound_tolerance`` of a result's ``settings`` record, as settings.

        Parameters
        ----------
        record : mapping or None
            A result's ``settings`` dict (:meth:`to_json_dict` plus how the fit was made);
            what it lacks (an older file, a hand-made result) keeps its default.
        """
        record = record or {}
        kwargs: dict[str, Any] = {}
        if record.get("bounds") is not None:
            kwargs["bounds"] = dict(record["bounds"])
        if record.get("bound_tolerance") is not None:
            kwargs["bound_tolerance"] = float(record["bound_tolerance"])
        return cls(**kwargs)

    def to_json_dict(self) -> dict[str, Any]:
        """The settings as plain JSON types (bounds and grids as lists)."""
        d = dataclasses.asdict(self)
        d["bounds"] = {k: list(v) for k, v in self.bounds.items()}
        for k in _GRIDS:
            d[k] = list(d[k])
        return d


def bound_sides(
    theta: ArrayLike, lower: ArrayLike, upper: ArrayLike, tolerance: float
) -> NDArray[np.int8]:
    """-1 where ``theta`` is within ``tolerance (upper - lower)`` of ``lower``, +1 of ``upper``.

    Parameters
    ----------
    theta : array_like, shape (..., p)
        Parameters; NaN is on neither bound (0).
    lower, upper : array_like, shape (p,)
        Bounds, ``lower < upper``.
    tolerance : float
        Fraction of the range ``upper - lower``, below 0.5 (so no value is on both).

    Returns
    -------
    ndarray of int8, shape (..., p)
    """
    th = np.asarray(theta, dtype=float)
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    slack = tolerance * (hi - lo)
    sides = np.zeros(th.shape, dtype=np.int8)
    sides[th <= lo + slack] = -1
    sides[th >= hi - slack] = 1
    return sides


def _checked_bounds(given: dict[str, Any]) -> dict[str, tuple[float, float]]:
    """:data:`DEFAULT_BOUNDS` updated with ``given``, each pair checked."""
    unknown = set(given) - set(FIT_PARAMETER_NAMES)
    if unknown:
        raise InputError(
            f"bounds for unknown parameters {sorted(unknown)}; expected {FIT_PARAMETER_NAMES}"
        )
    bounds = dict(DEFAULT_BOUNDS)
    for name, pair in given.items():
        try:
            lo, hi = (float(v) for v in pair)
        except (TypeError, ValueError) as exc:
            raise InputError(f"bounds[{name!r}] must be (low, high); got {pair!r}") from exc
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(f"bounds[{name!r}] must be finite with low < high; got {pair}")
        if name in _NONNEGATIVE and lo < 0:
            raise InputError(f"bounds[{name!r}] low must be >= 0 s; got {lo}")
        if name in _POSITIVE and lo <= 0:
            raise InputError(f"bounds[{name!r}] low must be > 0; got {lo}")
        bounds[name] = (lo, hi)
    return bounds
