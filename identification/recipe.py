"""The identification recipe: everything that decides an estimate, in one validated object.

:class:`IdentificationSettings` is what every entry point identifies with (``mlid identify``,
``mlid compare``, ``mlid reproduce``, :func:`identification.pipeline.identify`, the
notebooks), and every result records it (:meth:`IdentificationSettings.to_dict`). Two named
recipes:

* :meth:`IdentificationSettings.default` -- the validated path for anyone's recordings
  (other rates, periods, plants, remnant levels): the ARX working rate from the rate rule
  (:func:`identification.preprocessing.auto_rate`), an anti-aliasing filter whose passband
  reaches the new Nyquist frequency (``anti_alias_cutoff = 1.5``), orders and delays by FPE
  pooled over the runs of the condition and restricted to stable models, FC with circular
  phase statistics, both at the detected input frequencies.
* :meth:`IdentificationSettings.paper` -- exactly what the seed paper's Monte Carlo study
  (``mlid reproduce``) uses: 10 Hz (Nieuwenhuizen et al. (2008), Sec. IV.D), scipy's
  anti-aliasing filter with its -6 dB point at the new Nyquist frequency, FPE pooled over the
  first 10 runs, no stability restriction (on the paper's data every model is stable).

Decision (recorded in docs/decisions.md): the study keeps the ``paper`` recipe so that its
figures stay those of the earlier studies; on the paper's data the two recipes differ only
by the filter (and give the same orders).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from identification.errors import InputError
from identification.fit_settings import FitSettings
from identification.fourier_interpolation import INTERPOLATIONS
from identification.order_search import ArxGrid, check_criterion
from identification.orders import ArxOrders, check_orders
from identification.pilot_model import PLANTS, plant_frf

__all__ = [
    "RECIPES",
    "IdentificationSettings",
    "RecipeError",
    "load_recipe",
]

METHODS = ("fc", "arx")
POOLING = ("pooled", "per-run")
STABILITY = ("stable-only", "any")
FREQUENCIES = ("input", "dense")


class RecipeError(InputError):
    """An identification recipe that is malformed or names an unknown option."""


def _choice(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise RecipeError(f"recipe {name} must be one of {list(allowed)}; got {value!r}")
    return str(value)


def _number(name: str, value: Any, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RecipeError(f"recipe {name} must be a number; got {value!r}")
    if not low <= value <= high:
        raise RecipeError(f"recipe {name} must lie in [{low:g}, {high:g}]; got {value}")
    return float(value)


def _whole(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise RecipeError(f"recipe {name} must be a whole number >= {low}; got {value!r}")
    return int(value)


@dataclass(frozen=True)
class IdentificationSettings:
    """One identification recipe (frozen; build variants with :meth:`replace`).

    Parameters
    ----------
    name : str
        Label recorded with the results (``"default"``, ``"paper"`` or the user's).
    methods : tuple of {"fc", "arx"}
        Methods to run; both are given at the same frequencies.
    average : bool
        Average the runs in the time domain first (Sec. III.D): one estimate.
    frequencies : {"input", "dense"}
        ``"input"``: the detected input frequencies (both forcing functions, Sec. III.A);
        ``"dense"``: ARX additionally on ``dense_points`` log-spaced frequencies from
        ``dense_low`` to 0.95 times the working Nyquist frequency (FC exists only at the
        input frequencies).
    dense_low, dense_points : float [rad/s], int
        The dense grid.
    window : {"auto", "last-periods", "all"}
        ``"last-periods"``: the last whole number of forcing periods of the record (run-in
        dropped, :func:`identification.window.select_window`); ``"all"``: the record as
        given; ``"auto"``: the last whole periods where the period is known (definitions,
        given) or detectable (a record of more than one period), else the record as given
        (a record of exactly one period, as the paper's), stated in the result's notes.
    fc_interpolation : str
        Eq. (2)'s interpolation (:data:`identification.fourier_interpolation.INTERPOLATIONS`).
    fc_magnitude_variance : {"paper", "circular"}
        Reading of Eqs. (5), (7) (:func:`identification.fourier_uncertainty.fc_uncertainty`).
    fc_epsilon : float
        Eq. (9)'s probability.
    plant, Kc, plant_pole : str, float, float
        The controlled element (:func:`identification.pilot_model.plant_frf`:
        ``"double-integrator"`` ``Kc/s^2`` as the paper's, ``"integrator"`` ``Kc/s``,
        ``"integrator-lag"`` ``Kc/(s(s + plant_pole))``), used by FC's bias, variance and
        SNR (Eqs. 6, 7, 10); the estimates themselves do not depend on it.
    arx_rate : float or {"auto", "recorded"}
        ARX working rate [Hz]: a number, the rate rule (``"auto"``,
        :func:`identification.preprocessing.auto_rate`), or the recorded rate.
    rate_nyquist_ratio, rate_min_samples : float, int
        The rate rule's parameters.
    anti_alias_cutoff : float
        Anti-aliasing filter cutoff as a multiple of the new Nyquist frequency
        (:func:`identification.preprocessing.anti_alias_filter`).
    arx_orders : (na, nb_e, nb_x, nk_e, nk_x) or None
        Fixed orders [samples at the working rate]; ``None`` searches them.
    criterion : {"fpe", "aic", "mdl"}
        Order-selection criterion (Sec. IV.A).
    max_order : int
        Largest ``na``, ``nb_e``, ``nb_x`` of the grid.
    delay_min, delay_max, delay_step : float [s]
        The grid's delays, in seconds so that they mean the same at every rate
        (:meth:`identification.order_search.ArxGrid.in_seconds`).
    pooling : {"pooled", "per-run"}
        One structure for the condition (smallest mean ``log`` criterion over the runs) or
        one per run.
    selection_runs : int
        Pooled search over at most this many runs (the first ones).
    stability : {"stable-only", "any"}
        ``"stable-only"``: the best structure whose models are stable in every searched
        run; a run whose model is still unstable is flagged and its estimate NaN.
    stability_tries : int
        Candidates tried in criterion order before the search gives up on all-stable.
    fit : FitSettings
        Pilot-model fit settings (bounds, starts; :mod:`identification.fit_settings`).
    """

    name: str = "default"
    methods: tuple[str, ...] = METHODS
    average: bool = False
    frequencies: str = "input"
    dense_low: float = 0.1
    dense_points: int = 100
    window: str = "auto"
    fc_interpolation: str = "linear-complex"
    fc_magnitude_variance: str = "circular"
    fc_epsilon: float = 0.01
    plant: str = "double-integrator"
    Kc: float = 4.0
    plant_pole: float = 0.0
    arx_rate: float | str = "auto"
    rate_nyquist_ratio: float = 1.9
    rate_min_samples: int = 800
    anti_alias_cutoff: float = 1.5
    arx_orders: tuple[int, ...] | None = None
    criterion: str = "fpe"
    max_order: int = 8
    delay_min: float = 0.10
    delay_max: float = 0.40
    delay_step: float = 0.03
    pooling: str = "pooled"
    selection_runs: int = 50
    stability: str = "stable-only"
    stability_tries: int = 200
    fit: FitSettings = field(default_factory=FitSettings)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise RecipeError(f"recipe name must be a non-empty string; got {self.name!r}")
        methods = tuple(self.methods) if not isinstance(self.methods, str) else (self.methods,)
        if (
            not methods
            or any(m not in METHODS for m in methods)
            or len(set(methods)) != len(methods)
        ):
            raise RecipeError(
                f"recipe methods must be distinct of {list(METHODS)}; got {self.methods!r}"
            )
        object.__setattr__(self, "methods", methods)
        if not isinstance(self.average, bool):
            raise RecipeError(f"recipe average must be true or false; got {self.average!r}")
        _choice("frequencies", self.frequencies, FREQUENCIES)
        _number("dense_low", self.dense_low, 1e-6, 1e6)
        _whole("dense_points", self.dense_points, 2)
        _choice("window", self.window, ("auto", "last-periods", "all"))
        _choice("fc_interpolation", self.fc_interpolation, tuple(INTERPOLATIONS))
        _choice("fc_magnitude_variance", self.fc_magnitude_variance, ("paper", "circular"))
        _number("fc_epsilon", self.fc_epsilon, 1e-9, 0.5)
        _choice("plant", self.plant, PLANTS)
        _number("Kc", self.Kc, 1e-9, 1e9)
        _number("plant_pole", self.plant_pole, 0.0, 1e6)
        if isinstance(self.arx_rate, str):
            _choice("arx_rate", self.arx_rate, ("auto", "recorded"))
        else:
            object.__setattr__(self, "arx_rate", _number("arx_rate", self.arx_rate, 1e-3, 1e6))
        _number("rate_nyquist_ratio", self.rate_nyquist_ratio, 1.0, 20.0)
        _whole("rate_min_samples", self.rate_min_samples, 0)
        _number("anti_alias_cutoff", self.anti_alias_cutoff, 1.0, 4.0)
        if self.arx_orders is not None:
            try:
                object.__setattr__(self, "arx_orders", tuple(check_orders(self.arx_orders)))
            except (TypeError, ValueError) as exc:
                raise RecipeError(f"recipe arx_orders: {exc}") from None
        try:
            check_criterion(self.criterion)
        except (TypeError, ValueError) as exc:
            raise RecipeError(f"recipe criterion: {exc}") from None
        _whole("max_order", self.max_order, 1)
        lo = _number("delay_min", self.delay_min, 0.0, 10.0)
        hi = _number("delay_max", self.delay_max, 0.0, 10.0)
        if hi < lo:
            raise RecipeError(f"recipe delay_max ({hi} s) must be at least delay_min ({lo} s)")
        _number("delay_step", self.delay_step, 1e-6, 10.0)
        _choice("pooling", self.pooling, POOLING)
        _whole("selection_runs", self.selection_runs, 1)
        _choice("stability", self.stability, STABILITY)
        _whole("stability_tries", self.stability_tries, 1)
        if not isinstance(self.fit, FitSettings):
            raise RecipeError(f"recipe fit must be a FitSettings; got {type(self.fit).__name__}")

    # -- named recipes -------------------------------------------------------------------
    @classmethod
    def default(cls) -> IdentificationSettings:
        """The validated recipe for anyone's recordings (see the module notes)."""
        return cls()

    @classmethod
    def paper(cls) -> IdentificationSettings:
        """Exactly the recipe of the seed paper's Monte Carlo study (``mlid reproduce``)."""
        return cls(
            name="paper",
            window="all",
            arx_rate=10.0,
            anti_alias_cutoff=1.0,
            stability="any",
            selection_runs=10,
        )

    def replace(self, **changes: Any) -> IdentificationSettings:
        """A copy with ``changes`` (validated)."""
        return dataclasses.replace(self, **changes)

    # -- derived -------------------------------------------------------------------------
    def grid(self, dt: float) -> ArxGrid:
        """The order and delay grid at sample time ``dt`` [s]."""
        return ArxGrid.in_seconds(
            dt,
            max_order=self.max_order,
            delay_min=self.delay_min,
            delay_max=self.delay_max,
            delay_step=self.delay_step,
        )

    def rate_for(self, fs: float, n_samples: int, band: float) -> float:
        """The ARX working rate [Hz] for a record of ``n_samples`` at ``fs`` [Hz] whose
        highest input frequency is ``band`` [rad/s]: ``arx_rate``, the recorded rate, or the
        rate rule (:func:`identification.preprocessing.auto_rate`)."""
        from identification.preprocessing import auto_rate

        if self.arx_rate == "recorded":
            return float(fs)
        if self.arx_rate == "auto":
            return auto_rate(
                fs,
                band,
                n_samples,
                nyquist_ratio=self.rate_nyquist_ratio,
                min_samples=self.rate_min_samples,
            )
        return float(self.arx_rate)

    def hc(self, omega: Any) -> Any:
        """The controlled element's FRF at ``omega`` [rad/s] (:func:`plant_frf`)."""
        return plant_frf(omega, self.plant, self.Kc, self.plant_pole)

    @property
    def fixed_orders(self) -> ArxOrders | None:
        """``arx_orders`` as :class:`ArxOrders`, or ``None`` when searched."""
        return None if self.arx_orders is None else ArxOrders(*self.arx_orders)

    # -- records -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record of every field (the fit settings as their own record)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "fit":
                v = v.to_json_dict()
            elif isinstance(v, tuple):
                v = list(v)
            out[f.name] = v
        return out

    def key(self) -> str:
        """SHA-256 of the record (the recipe's identity, for result files)."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()

    @classmethod
    def from_dict(cls, record: Mapping[str, Any], source: str = "recipe") -> IdentificationSettings:
        """A recipe from :meth:`to_dict`'s record (missing fields take the defaults).

        Raises
        ------
        RecipeError
            For unknown fields or bad values, naming ``source``.
        """
        if not isinstance(record, Mapping):
            raise RecipeError(
                f"{source}: a recipe must be a JSON object; got {type(record).__name__}"
            )
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(record) - names)
        if unknown:
            raise RecipeError(
                f"{source}: unknown recipe field(s) {unknown}; known: {sorted(names)}"
            )
        kw = dict(record)
        if "fit" in kw:
            kw["fit"] = _fit_settings(kw["fit"], source)
        for k in ("methods", "arx_orders"):
            if isinstance(kw.get(k), list):
                kw[k] = tuple(kw[k])
        try:
            return cls(**kw)
        except RecipeError as exc:
            raise RecipeError(f"{source}: {exc}") from None


def _fit_settings(record: Any, source: str) -> FitSettings:
    """:class:`FitSettings` from its :meth:`FitSettings.to_json_dict` record."""
    if isinstance(record, FitSettings):
        return record
    if not isinstance(record, Mapping):
        raise RecipeError(f"{source}: recipe fit must be a JSON object of fit settings")
    names = {f.name for f in dataclasses.fields(FitSettings)}
    unknown = sorted(set(record) - names)
    if unknown:
        raise RecipeError(f"{source}: unknown fit setting(s) {unknown}; known: {sorted(names)}")
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in record.items()}
    if isinstance(kw.get("bounds"), Mapping):
        kw["bounds"] = {k: tuple(v) for k, v in kw["bounds"].items()}
    try:
        return FitSettings(**kw)
    except (TypeError, ValueError) as exc:
        raise RecipeError(f"{source}: recipe fit: {exc}") from None


RECIPES = {"default": IdentificationSettings.default, "paper": IdentificationSettings.paper}


def load_recipe(spec: str | IdentificationSettings | None) -> IdentificationSettings:
    """A recipe by name (``"default"``, ``"paper"``), from a JSON file, or as given.

    Parameters
    ----------
    spec : str, IdentificationSettings or None
        ``None`` is the default recipe; a name of :data:`RECIPES`; a path to a ``.json``
        file holding :meth:`IdentificationSettings.to_dict`'s record (or a result file with
        a ``recipe`` entry).

    Raises
    ------
    RecipeError
        For an unknown name, an unreadable or malformed file.
    """
    if spec is None:
        return IdentificationSettings.default()
    if isinstance(spec, IdentificationSettings):
        return spec
    if not isinstance(spec, str):
        raise RecipeError(f"recipe must be a name or a .json path; got {spec!r}")
    if spec in RECIPES:
        return RECIPES[spec]()
    path = Path(spec)
    if path.suffix.lower() != ".json":
        raise RecipeError(
            f"recipe {spec!r}: expected one of {sorted(RECIPES)} or a .json file of a recipe"
        )
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RecipeError(f"recipe file {spec!r} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RecipeError(f"recipe file {spec!r} is not readable JSON ({exc})") from None
    if isinstance(record, Mapping) and "recipe" in record:
        record = record["recipe"]
    return IdentificationSettings.from_dict(record, source=f"recipe file {spec!r}")
