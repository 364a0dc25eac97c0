"""Result objects of the pilot-model fit (:mod:`identification.fit`): one run, many runs.

Both write strict JSON through :mod:`identification.jsonio` (NaN, e.g. the bound of a
singular information matrix, becomes ``null``) and read it back with ``null`` as NaN.

Both say which fitted parameters ended on a bound of the fit (``on_bound``, ``any_on_bound``,
``at_bounds``; the rule and its tolerance in :mod:`identification.fit_settings`): such a
value is the bound's, not an estimate.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.errors import InputError
from identification.fit_settings import FitSettings
from identification.jsonio import float_or_nan, to_jsonable
from identification.metrics import Crossover, crossover, crossover_of
from identification.pilot_model import (
    FIT_PARAMETER_NAMES,
    KC_DEFAULT,
    PilotModelParameters,
    hc_frf,
    pilot_model_frf,
)

__all__ = ["PilotModelFit", "PilotModelFitBatch"]

_TABLE1 = PilotModelParameters()


def _names_dict(values: NDArray[np.float64]) -> dict[str, float]:
    return {n: float(v) for n, v in zip(FIT_PARAMETER_NAMES, values, strict=True)}


#: Fields that both result types carry under the same name and JSON key.
_SHARED_FIELDS = ("cost", "vaf_Hpe", "vaf_Hpx", "converged", "n_iterations", "settings")

_SIDE_NAMES = {-1: "lower", 1: "upper"}


def _sides(theta: NDArray[np.float64], settings: Mapping[str, Any]) -> NDArray[np.int8]:
    """-1/0/+1 per parameter: on the lower bound, on none, on the upper bound of ``settings``."""
    return FitSettings.from_record(settings).bound_sides(theta)


def _require(d: Mapping[str, Any], keys: set[str], what: str) -> None:
    missing = keys - set(d)
    if missing:
        raise InputError(f"{what} lacks {sorted(missing)}; found {sorted(d)}")


@dataclass(frozen=True, eq=False)
class PilotModelFit:
    """A pilot-model fit to one estimate.

    Parameters
    ----------
    parameters : PilotModelParameters
        Fitted parameters (``tau_v1``, ``tau_v2`` as held).
    crlb : dict
        Cramer-Rao lower bound of each fitted parameter's **variance** [unit squared],
        Eq. (A4), normalised as ``settings["crlb_normalisation"]`` says; NaN where the
        information matrix is singular.
    crlb_std : dict
        Its square root [unit of the parameter].
    cost : float
        Weighted sum of squares ``chi^2`` at the solution [-] (see :mod:`identification.fit`).
    vaf_Hpe, vaf_Hpx : float
        ``100 (1 - sum |H_model - H_est|^2 / sum |H_est|^2)`` [%] per response.
    converged : bool
        The solver stopped on a tolerance, not on ``max_iter``.
    n_iterations : int
        Iterations (batched LM) or function evaluations (scipy) of the winning start.
    settings : dict
        :meth:`FitSettings.to_json_dict` plus ``solver``, ``weights``, ``n_frequencies``,
        ``n_starts``.
    on_bound : dict of str to bool, optional
        Each fitted parameter ended on a bound of the fit (within ``bound_tolerance`` of the
        range; :mod:`identification.fit_settings`). Left out, it is found from the parameters
        and the bounds in ``settings`` (the defaults where ``settings`` has none).
    """

    parameters: PilotModelParameters
    crlb: dict[str, float]
    crlb_std: dict[str, float]
    cost: float
    vaf_Hpe: float
    vaf_Hpx: float
    converged: bool
    n_iterations: int
    settings: dict[str, Any] = field(default_factory=dict)
    on_bound: dict[str, bool] | None = None

    def __post_init__(self) -> None:
        if self.on_bound is None:
            flags = _sides(self.theta, self.settings) != 0
            object.__setattr__(
                self,
                "on_bound",
                {n: bool(v) for n, v in zip(FIT_PARAMETER_NAMES, flags, strict=True)},
            )

    @property
    def theta(self) -> NDArray[np.float64]:
        """The seven fitted parameters in :data:`FIT_PARAMETER_NAMES` order."""
        return self.parameters.fit_vector()

    @property
    def any_on_bound(self) -> bool:
        """Some fitted parameter ended on a bound (the fit is not an interior minimum)."""
        assert self.on_bound is not None  # set in __post_init__
        return any(self.on_bound.values())

    @property
    def at_bounds(self) -> dict[str, str]:
        """The parameters on a bound: name -> ``"lower"`` or ``"upper"`` (empty when none)."""
        sides = _sides(self.theta, self.settings)
        assert self.on_bound is not None
        return {
            n: _SIDE_NAMES.get(int(s), "bound")
            for n, s in zip(FIT_PARAMETER_NAMES, sides, strict=True)
            if self.on_bound[n]
        }

    def crossovers(
        self, Kc: float = KC_DEFAULT, hc: Callable[[Any], Any] | None = None
    ) -> dict[str, Crossover]:
        """Crossover and phase margin of ``Hpe Hc`` and ``Hpx Hc`` of the fitted model.

        Parameters
        ----------
        Kc : float
            Gain of the controlled element ``Hc = Kc / s^2`` [rad/s^2 per unit input]. The
            default is the seed paper's plant (Sec. V.A): pass the gain of the plant flown.
        hc : callable, optional
            ``hc(omega) -> Hc(j omega)`` for another controlled element (e.g. a recipe's
            :meth:`~identification.recipe.IdentificationSettings.hc`); replaces ``Kc / s^2``.
        """
        p = self.parameters
        plant = (lambda w: hc_frf(w, Kc)) if hc is None else hc
        return {
            "Hpe": crossover_of(lambda w: p.Hpe(w) * plant(w)),
            "Hpx": crossover_of(lambda w: p.Hpx(w) * plant(w)),
        }

    def to_json_dict(self) -> dict[str, Any]:
        """Strict-JSON dict ``{"parameters", "fixed", "crlb", "crlb_std", "cost", ...}``.

        NaN and infinities are ``None``. ``"on_bound"`` (name -> bool), ``"any_on_bound"``
        and ``"at_bounds"`` (name -> ``"lower"``/``"upper"``) say which parameters ended on
        a bound. Callers may add keys (e.g. ``"crossover_rad_s"``): :meth:`from_json_dict`
        ignores them.
        """
        p = self.parameters
        return to_jsonable(
            {
                "parameters": {n: getattr(p, n) for n in FIT_PARAMETER_NAMES},
                "fixed": {"tau_v1": p.tau_v1, "tau_v2": p.tau_v2},
                "crlb": dict(self.crlb),
                "crlb_std": dict(self.crlb_std),
                "on_bound": dict(self.on_bound or {}),
                "any_on_bound": self.any_on_bound,
                "at_bounds": self.at_bounds,
                **{k: getattr(self, k) for k in _SHARED_FIELDS},
            }
        )

    @classmethod
    def from_json_dict(cls, d: Mapping[str, Any]) -> PilotModelFit:
        """Inverse of :meth:`to_json_dict` (``None`` read as NaN, extra keys ignored).

        Parameters
        ----------
        d : mapping
            A dict as :meth:`to_json_dict` writes it; at least ``"parameters"``, ``"crlb"``
            and ``"cost"``. Without ``"on_bound"`` (a file of an older version) the flags
            are found from the parameters and the bounds in ``"settings"``.

        Raises
        ------
        InputError
            When a required key is missing.
        """
        _require(d, {"parameters", "crlb", "cost"}, "pilot-model fit")
        params = PilotModelParameters(**dict(d["parameters"]), **dict(d.get("fixed") or {}))
        crlb = {n: float_or_nan(d["crlb"][n]) for n in FIT_PARAMETER_NAMES}
        std = d.get("crlb_std") or {n: float(np.sqrt(v)) for n, v in crlb.items()}
        return cls(
            parameters=params,
            crlb=crlb,
            crlb_std={n: float_or_nan(std[n]) for n in FIT_PARAMETER_NAMES},
            cost=float_or_nan(d["cost"]),
            vaf_Hpe=float_or_nan(d.get("vaf_Hpe")),
            vaf_Hpx=float_or_nan(d.get("vaf_Hpx")),
            converged=bool(d.get("converged", True)),
            n_iterations=int(d.get("n_iterations", 0)),
            settings=dict(d.get("settings") or {}),
            on_bound=(
                None
                if d.get("on_bound") is None
                else {n: bool(d["on_bound"][n]) for n in FIT_PARAMETER_NAMES}
            ),
        )


@dataclass(frozen=True, eq=False)
class PilotModelFitBatch:
    """Pilot-model fits of many runs (:func:`~identification.fit.fit_pilot_model_batch`).

    Parameters
    ----------
    theta : ndarray, shape (runs, 7)
        Fitted parameters in :data:`FIT_PARAMETER_NAMES` order.
    crlb : ndarray, shape (runs, 7)
        Cramer-Rao lower bound of the variances (``nan`` where the information matrix is
        singular).
    cost : ndarray, shape (runs,)
        ``chi^2`` at the solution.
    vaf_Hpe, vaf_Hpx : ndarray, shape (runs,)
        Goodness of fit per response [%] (see :class:`PilotModelFit`).
    converged : ndarray of bool, shape (runs,)
        The solver stopped on a tolerance.
    n_iterations : ndarray of int, shape (runs,)
        LM iterations of each run's winning start.
    tau_v1, tau_v2 : float
        Held vestibular time constants [s], Eq. (19).
    settings : dict
        As in :class:`PilotModelFit`.
    on_bound : ndarray of bool, shape (runs, 7), optional
        Each run's fitted parameters that ended on a bound (as in :class:`PilotModelFit`);
        left out, found from ``theta`` and the bounds in ``settings``.
    """

    theta: NDArray[np.float64]
    crlb: NDArray[np.float64]
    cost: NDArray[np.float64]
    vaf_Hpe: NDArray[np.float64]
    vaf_Hpx: NDArray[np.float64]
    converged: NDArray[np.bool_]
    n_iterations: NDArray[np.int64]
    tau_v1: float = _TABLE1.tau_v1
    tau_v2: float = _TABLE1.tau_v2
    settings: dict[str, Any] = field(default_factory=dict)
    on_bound: NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        if self.on_bound is None:
            object.__setattr__(self, "on_bound", _sides(self.theta, self.settings) != 0)
        elif np.shape(self.on_bound) != np.shape(self.theta):
            raise InputError(
                f"on_bound must have the shape of theta {np.shape(self.theta)}; "
                f"got {np.shape(self.on_bound)}"
            )

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return int(self.theta.shape[0])

    @property
    def any_on_bound(self) -> NDArray[np.bool_]:
        """Per run: some fitted parameter ended on a bound, shape (runs,)."""
        return np.any(self.on_bound, axis=1)

    @property
    def crlb_std(self) -> NDArray[np.float64]:
        """Square root of :attr:`crlb`, shape (runs, 7)."""
        return np.sqrt(self.crlb)

    def parameter(self, name: str) -> NDArray[np.float64]:
        """The fitted values of one parameter over runs, shape (runs,).

        Parameters
        ----------
        name : str
            One of :data:`FIT_PARAMETER_NAMES`.
        """
        if name not in FIT_PARAMETER_NAMES:
            raise KeyError(f"unknown parameter {name!r}; expected one of {FIT_PARAMETER_NAMES}")
        return self.theta[:, FIT_PARAMETER_NAMES.index(name)]

    def run(self, i: int) -> PilotModelFit:
        """The fit of one run.

        Parameters
        ----------
        i : int
            Run index, ``0 <= i < n_runs``.
        """
        params = PilotModelParameters(tau_v1=self.tau_v1, tau_v2=self.tau_v2).with_fit_vector(
            self.theta[i]
        )
        return PilotModelFit(
            parameters=params,
            crlb=_names_dict(self.crlb[i]),
            crlb_std=_names_dict(np.sqrt(self.crlb[i])),
            cost=float(self.cost[i]),
            vaf_Hpe=float(self.vaf_Hpe[i]),
            vaf_Hpx=float(self.vaf_Hpx[i]),
            converged=bool(self.converged[i]),
            n_iterations=int(self.n_iterations[i]),
            settings=self.settings,
            on_bound={
                n: bool(v)
                for n, v in zip(FIT_PARAMETER_NAMES, np.asarray(self.on_bound)[i], strict=True)
            },
        )

    def mean(self) -> dict[str, float]:
        """Mean of each parameter over runs."""
        return _names_dict(self.theta.mean(axis=0))

    def sample_std(self) -> dict[str, float]:
        """Sample standard deviation (``ddof=1``) of each parameter over runs."""
        return _names_dict(self.theta.std(axis=0, ddof=1))

    def mean_absolute_error(
        self, true_params: PilotModelParameters, *, off_bounds: bool = False
    ) -> dict[str, float]:
        """Mean over runs of ``|theta^ - theta_true|`` per parameter (Table 3 statistic).

        Parameters
        ----------
        true_params : PilotModelParameters
            The pilot that produced the data.
        off_bounds : bool
            Count only the runs whose fit has no parameter on a bound (:attr:`any_on_bound`
            false): a value held by a bound is no estimate. NaN when there is none.
        """
        err = np.abs(self.theta - true_params.fit_vector())
        if off_bounds:
            err = err[~self.any_on_bound]
        if err.shape[0] == 0:
            return _names_dict(np.full(err.shape[1], np.nan))
        return _names_dict(np.mean(err, axis=0))

    def crossovers(
        self, Kc: float = KC_DEFAULT, omega: ArrayLike | None = None
    ) -> dict[str, Crossover]:
        """Crossovers of ``Hpe Hc`` and ``Hpx Hc`` of every run's fitted model.

        Evaluated on a dense grid and interpolated (:func:`~identification.metrics.crossover`).

        Parameters
        ----------
        Kc : float
            Gain of the controlled element ``Hc = Kc / s^2`` [rad/s^2 per unit input]; the
            default is the seed paper's plant (Sec. V.A).
        omega : array_like, optional
            The grid [rad/s]; default 4000 log-spaced points over 0.01-100 rad/s, where the
            interpolation error is below 1e-5 rad/s and 1e-3 deg.

        Returns
        -------
        dict
            ``{"Hpe": Crossover, "Hpx": Crossover}`` with arrays of shape (runs,).
        """
        om = np.geomspace(0.01, 100.0, 4000) if omega is None else np.asarray(omega, float)
        hc = hc_frf(om, Kc)
        parts: dict[str, list[Crossover]] = {"Hpe": [], "Hpx": []}
        for s in range(0, self.n_runs, 512):
            hpe, hpx = pilot_model_frf(self.theta[s : s + 512], om, self.tau_v1, self.tau_v2)
            parts["Hpe"].append(crossover(om, hpe * hc))
            parts["Hpx"].append(crossover(om, hpx * hc))
        return {
            key: Crossover(
                omega_c=np.concatenate([np.atleast_1d(c.omega_c) for c in chunks]),
                phase_margin_deg=np.concatenate(
                    [np.atleast_1d(c.phase_margin_deg) for c in chunks]
                ),
            )
            for key, chunks in parts.items()
        }

    def to_json_dict(self) -> dict[str, Any]:
        """Strict-JSON dict of per-parameter lists over runs (NaN as ``None``).

        ``{"parameters": {name: [...]}, "fixed": {...}, "crlb": {name: [...]},
        "on_bound": {name: [...]}, "any_on_bound": [...], "cost": [...], ...}``.
        """
        return to_jsonable(
            {
                "parameters": dict(zip(FIT_PARAMETER_NAMES, self.theta.T, strict=True)),
                "fixed": {"tau_v1": self.tau_v1, "tau_v2": self.tau_v2},
                "crlb": dict(zip(FIT_PARAMETER_NAMES, self.crlb.T, strict=True)),
                "on_bound": dict(
                    zip(FIT_PARAMETER_NAMES, np.asarray(self.on_bound).T, strict=True)
                ),
                "any_on_bound": self.any_on_bound,
                **{k: getattr(self, k) for k in _SHARED_FIELDS},
            }
        )

    @classmethod
    def from_json_dict(cls, d: Mapping[str, Any]) -> PilotModelFitBatch:
        """Read what :meth:`to_json_dict` wrote: lists over runs, ``None`` as NaN.

        Parameters
        ----------
        d : mapping
            Needs ``"parameters"`` and ``"crlb"`` (name to list over runs) and ``"cost"``;
            other keys are optional (without ``"on_bound"`` the flags are found from the
            parameters and the bounds in ``"settings"``), unknown ones ignored. Raises
            :class:`InputError` when a required key is missing.
        """
        _require(d, {"parameters", "crlb", "cost"}, "pilot-model fit batch")

        def floats(values: Any) -> NDArray[np.float64]:
            return np.array([float_or_nan(v) for v in values], dtype=float)

        theta = np.stack([floats(d["parameters"][n]) for n in FIT_PARAMETER_NAMES], axis=1)
        cost = floats(d["cost"])
        fixed = dict(d.get("fixed") or {})
        return cls(
            theta=theta,
            crlb=np.stack([floats(d["crlb"][n]) for n in FIT_PARAMETER_NAMES], axis=1),
            cost=cost,
            vaf_Hpe=floats(d.get("vaf_Hpe") or [None] * cost.size),
            vaf_Hpx=floats(d.get("vaf_Hpx") or [None] * cost.size),
            converged=np.array(d.get("converged") or [True] * cost.size, dtype=bool),
            n_iterations=np.array(d.get("n_iterations") or [0] * cost.size, dtype=np.int64),
            tau_v1=float(fixed.get("tau_v1", _TABLE1.tau_v1)),
            tau_v2=float(fixed.get("tau_v2", _TABLE1.tau_v2)),
            settings=dict(d.get("settings") or {}),
            on_bound=(
                None
                if d.get("on_bound") is None
                else np.stack(
                    [np.array(d["on_bound"][n], dtype=bool) for n in FIT_PARAMETER_NAMES], axis=1
                )
            ),
        )
