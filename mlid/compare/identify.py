r"""Identify one pilot the way :func:`~mlid.compare.compare_pilots` identifies every pilot.

:func:`identify_pilot` runs steps 1-6 of :mod:`mlid.compare` on one recording and returns a
:class:`~mlid.compare.pilot.PilotIdentification`. FC and ARX come from
:func:`identification.pipeline.identify` with the comparison's recipe
(:func:`compare_recipe`), so that compare reports exactly the numbers every other entry
point gives for the same runs and recipe. A step that raises a project error
(:class:`~identification.errors.MlidError`: data that cannot be identified as asked, such as
runs with different forcing functions) is recorded in ``failures`` and the later steps that
need its result are skipped; any other exception is a bug and propagates.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from identification.episode import Episode
from identification.errors import InputError, MlidError
from identification.fit import PilotModelFit, fit_pilot_model
from identification.frf import FrequencyResponseEstimate
from identification.jsonio import to_jsonable
from identification.metrics import Crossover, NoCrossoverWarning, crossover
from identification.pilot_model import KC_DEFAULT
from identification.pipeline import ArxResult, identify
from identification.recipe import IdentificationSettings, load_recipe
from mlid.compare.pilot import (
    AGREEMENT_Z,
    RESPONSES,
    SIGNIFICANCE_Z,
    SOURCES,
    PilotIdentification,
    parameters_at_bounds,
)

__all__ = [
    "DENSE_POINTS",
    "CompareError",
    "ForcingMismatchError",
    "check_Kc",
    "compare_recipe",
    "identify_pilot",
]

#: Points of compare's dense ARX grid (log-spaced) for the crossover and the Bode plot, used
#: when the recipe asks for the input frequencies only (``frequencies="input"``).
DENSE_POINTS = 500

T = TypeVar("T")


class CompareError(InputError):
    """An argument of the comparison (episodes, labels, recipe, ``Kc``) that cannot be used:
    the message names it and what was expected."""


class ForcingMismatchError(CompareError):
    """The runs of one pilot have different forcing functions and cannot be averaged in the
    time domain (Sec. III.D)."""


def compare_recipe(recipe: IdentificationSettings | str | None) -> IdentificationSettings:
    """The recipe every pilot of a comparison is identified with.

    The comparison averages each pilot's runs in the time domain (Sec. III.D; one estimate
    per pilot): a recipe that does not average is used with ``average=True`` and named
    ``"<name>+average"`` (as ``mlid identify --average`` names it); every other field is the
    recipe's.

    Parameters
    ----------
    recipe : IdentificationSettings, str or None
        A recipe, a name (``"default"``, ``"paper"``), a recipe ``.json`` (or a result file
        with a ``recipe`` entry, such as ``compare.json``); ``None`` is the default recipe.

    Raises
    ------
    RecipeError
        For an unknown name or a bad recipe file (:func:`identification.recipe.load_recipe`).
    """
    r = load_recipe(recipe)
    if not r.average:
        r = r.replace(average=True, name=f"{r.name}+average")
    return r


def check_Kc(Kc: Any) -> float:
    """``Kc`` as a positive float.

    Parameters
    ----------
    Kc : float
        Gain of the controlled element ``Hc = Kc / s^2`` [rad/s^2 per control unit].

    Raises
    ------
    CompareError
        For a non-number, a non-finite or a non-positive gain.
    """
    ok = isinstance(Kc, (int, float, np.integer, np.floating)) and not isinstance(Kc, bool)
    if not (ok and math.isfinite(Kc) and Kc > 0):
        raise CompareError(f"Kc must be a positive number [rad/s^2 per control unit]; got {Kc!r}")
    return float(Kc)


class _Steps:
    """Runs the steps of one pilot: project errors and warnings are recorded, nothing else."""

    def __init__(self) -> None:
        self.failures: dict[str, str] = {}
        self.warnings: list[str] = []

    def warn(self, text: str) -> None:
        if text not in self.warnings:
            self.warnings.append(text)

    def __call__(
        self, name: str, fn: Callable[[], T], ignore: tuple[type[Warning], ...] = ()
    ) -> T | None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for category in ignore:
                warnings.simplefilter("ignore", category)
            try:
                out = fn()
            except MlidError as exc:
                self.failures[name] = str(exc)
                out = None
        for w in caught:
            first = str(w.message).splitlines()[0] if str(w.message) else ""
            self.warn(f"{name}: {w.category.__name__}: {first}")
        return out


def _check_same_forcing(episode: Episode) -> bool:
    """Raise :class:`ForcingMismatchError` unless every run has the same ``ft`` and ``fd``."""
    if episode.n_runs == 1:
        return True
    for name in ("ft", "fd"):
        f = getattr(episode, name)
        spread = float(np.max(np.ptp(f, axis=0)))
        # Relative to the signal's size: runs written from one Multisine agree to rounding.
        if spread > 1e-9 * max(float(np.max(np.abs(f))), np.finfo(float).tiny):
            raise ForcingMismatchError(
                f"the runs have different {name} (by up to {spread:.3g}); averaging them in the "
                "time domain (Sec. III.D) needs the same forcing functions in every run"
            )
    return True


def _dense_grid(low: float, dt_arx: float) -> NDArray[np.float64]:
    """Compare's dense grid [rad/s]: from below the lowest input frequency to 0.99 of the
    ARX model's Nyquist frequency ``pi / dt_arx``, :data:`DENSE_POINTS` log-spaced points."""
    return np.geomspace(min(0.1, 0.5 * low), 0.99 * np.pi / dt_arx, DENSE_POINTS)


def _dense_estimate(arx: ArxResult, low: float) -> FrequencyResponseEstimate:
    """The ARX model on a dense grid (step 4 and the Bode plot).

    The recipe's own dense estimate where it asks for one (``frequencies="dense"``,
    :attr:`ArxResult.dense`); else the same model's FRFs, Eqs. (13)-(14), and their std,
    Eqs. (16)-(17), on :func:`_dense_grid`: no second fit, the model of the estimate at the
    input frequencies.
    """
    if arx.dense is not None:
        return arx.dense
    model = arx.model
    w = _dense_grid(low, arx.episode.dt)

    def one(a: Any) -> NDArray[Any]:
        # The averaged runs are one run; a batch model of one run answers (1, nw).
        return np.asarray(a).reshape(-1, w.size)[0]

    Hpe, Hpx = model.frf(w)
    std = {k: one(v) for k, v in model.frf_std(w).items()}
    settings = {
        **arx.estimate.settings,
        "grid_of_frequencies": f"dense: {DENSE_POINTS} log-spaced points up to 0.99 of the "
        "Nyquist frequency (mlid.compare, the model of the estimate at the input frequencies)",
    }
    return FrequencyResponseEstimate(
        omega=w, Hpe=one(Hpe), Hpx=one(Hpx), method="arx", settings=settings, **std
    )


def _fit_warnings(steps: _Steps, fit: PilotModelFit) -> None:
    at = parameters_at_bounds(fit)
    if at:
        steps.warn(
            "fit: parameters on their bounds ("
            + ", ".join(f"{k} {v}" for k, v in at.items())
            + "): the pilot model does not describe this pilot well or is ill-posed"
        )
    bad = [n for n, v in fit.crlb.items() if not math.isfinite(v)]
    if bad:
        steps.warn(f"fit: CRLB not finite for {', '.join(bad)} (singular information matrix)")
    if not fit.converged:
        steps.warn("fit: the solver stopped on its iteration limit")


def _open_loops(est: FrequencyResponseEstimate, plant: Any) -> dict[str, Crossover]:
    """Crossover of ``H Hc`` from a sampled estimate (interpolated in log frequency)."""
    hc = plant(est.omega)
    return {r: crossover(est.omega, getattr(est, r) * hc) for r in RESPONSES}


def _all_crossovers(
    steps: _Steps,
    estimates: dict[str, FrequencyResponseEstimate | None],
    fit: PilotModelFit | None,
    plant: Any,
) -> dict[str, dict[str, Crossover]]:
    """Step 4: the crossovers of every source that exists (``plant(omega)``: the recipe's
    controlled element)."""
    out: dict[str, dict[str, Crossover]] = {}
    for src in SOURCES:
        est = estimates.get(src)
        if src == "fit":
            fn = None if fit is None else (lambda f=fit: f.crossovers(hc=plant))
        else:
            fn = None if est is None else (lambda e=est: _open_loops(e, plant))
        if fn is None:
            continue
        c = steps(f"{src} crossover", fn, ignore=(NoCrossoverWarning,))
        if c is None:
            continue
        out[src] = c
        for resp, x in c.items():
            if not math.isfinite(float(x.omega_c)):
                steps.warn(f"{src} crossover: no crossover of {resp} Hc in the range searched")
    return out


def _extrapolated(
    steps: _Steps, cross: dict[str, dict[str, Crossover]], w_in: NDArray[np.float64] | None
) -> dict[str, dict[str, bool]]:
    """Which ARX and fitted-model crossovers lie outside the band of the input frequencies."""
    out: dict[str, dict[str, bool]] = {}
    if w_in is None:
        return out
    lo, hi = float(w_in.min()), float(w_in.max())
    for src in ("arx", "fit"):
        if src not in cross:
            continue
        out[src] = {}
        for resp, c in cross[src].items():
            wc = float(c.omega_c)
            out[src][resp] = ext = math.isfinite(wc) and not lo <= wc <= hi
            if ext:
                steps.warn(
                    f"{src} crossover: {resp} Hc crosses at {wc:.4g} rad/s, outside the input "
                    f"frequencies ({lo:.3g}-{hi:.3g} rad/s): extrapolated"
                )
    return out


def _hpx_significance(
    fc: FrequencyResponseEstimate | None, arx: FrequencyResponseEstimate | None
) -> tuple[dict[str, NDArray[np.float64]], bool | None]:
    """``|Hpx| / sigma_|Hpx|`` per estimate, and the decision of step 5."""
    z: dict[str, NDArray[np.float64]] = {}
    for src, est in (("fc", fc), ("arx", arx)):
        if est is not None and est.std_mag_Hpx is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                z[src] = np.abs(est.Hpx) / est.std_mag_Hpx
    if not z:
        return z, None
    return z, all(np.mean(v > SIGNIFICANCE_Z) >= 0.5 for v in z.values())


def _agreement(
    fc: FrequencyResponseEstimate | None, arx: FrequencyResponseEstimate | None
) -> dict[str, float | None]:
    """Fraction of frequencies where FC and ARX agree within their bands (step 6)."""
    out: dict[str, float | None] = {"Hpe": None, "Hpx": None}
    if fc is None or arx is None or not np.array_equal(fc.omega, arx.omega):
        return out
    for resp in RESPONSES:
        s_fc, s_arx = getattr(fc, f"std_mag_{resp}"), getattr(arx, f"std_mag_{resp}")
        if s_fc is not None and s_arx is not None:
            diff = np.abs(getattr(fc, resp) - getattr(arx, resp))
            out[resp] = float(np.mean(diff <= AGREEMENT_Z * np.hypot(s_fc, s_arx)))
    return out


def _identify(
    steps: _Steps, episode: Episode, recipe: IdentificationSettings
) -> tuple[FrequencyResponseEstimate | None, ArxResult | None, NDArray[np.float64] | None]:
    """Step 2: FC and ARX by :func:`identification.pipeline.identify` with ``recipe``.

    One call for both methods; if it raises a project error, each method is tried alone
    (``recipe.replace(methods=(m,))``, recorded in that estimate's settings) so that one
    method's failure costs that method only, and the failure is named by it.

    Returns
    -------
    fc, arx, omega
        The estimates that exist and the input frequencies [rad/s] they answer at.
    """
    failed: dict[str, str] = {}

    def attempt(r: IdentificationSettings) -> Any:
        try:
            return identify(episode, r)
        except MlidError as exc:
            failed[r.methods[0] if len(r.methods) == 1 else "identify"] = str(exc)
            return None

    whole = steps("identify", lambda: attempt(recipe))
    if whole is not None:
        return whole.fc, whole.arx, whole.omega
    if len(recipe.methods) == 1:
        steps.failures.update(failed)
        return None, None, None
    fc = arx = omega = None
    for m in recipe.methods:
        one = steps(m, lambda m=m: attempt(recipe.replace(methods=(m,))))
        if one is not None:
            omega = one.omega
            fc, arx = (one.fc, arx) if m == "fc" else (fc, one.arx)
    alone = [failed[m] for m in recipe.methods if m in failed]
    if len(alone) == len(recipe.methods) and len(set(alone)) == 1:
        steps.failures["identify"] = alone[0]  # one cause (the data), said once
    else:
        steps.failures.update({m: failed[m] for m in recipe.methods if m in failed})
    return fc, arx, omega


def _unstable(steps: _Steps, arx: ArxResult, recipe: IdentificationSettings) -> bool:
    """Record an unstable ARX model (flag ``"unstable"``, NaN estimates) as the ARX step's
    failure; ``True`` if it is."""
    if bool(np.all(arx.stable)):
        return False
    orders = arx.estimate.settings.get("orders")
    if isinstance(orders, dict):  # an ArxOrders record, by name
        orders = tuple(orders.values())
    steps.failures["arx"] = (
        "the ARX model is unstable (flag 'unstable': A(q) has roots outside the unit circle; "
        f"orders {tuple(orders) if orders is not None else 'n/a'} at "
        f"{arx.estimate.settings.get('rate_hz'):g} Hz, recipe stability "
        f"{recipe.stability!r}): no ARX estimate, no fit"
    )
    return True


def identify_pilot(
    episode: Episode,
    label: str,
    *,
    source: str = "in-memory",
    recipe: IdentificationSettings | str | None = None,
    Kc: float = KC_DEFAULT,
) -> PilotIdentification:
    """Steps 1-6 of :mod:`mlid.compare` for one pilot.

    Parameters
    ----------
    episode : Episode
        The pilot's recorded runs (one condition; identical forcing functions in every run).
    label : str
        Name in tables and legends.
    source : str
        Where the runs came from (a file name), for the record.
    recipe : IdentificationSettings, str or None
        The identification recipe (:func:`compare_recipe`: averaged); the default recipe
        when left out. Its ``fit`` settings are the pilot-model fit's.
    Kc : float
        Gain of ``Hc = Kc / s^2`` for the crossovers [rad/s^2 per control unit].

    Returns
    -------
    PilotIdentification
        ``failures`` names the steps stopped by a project error (or an unstable ARX model),
        with its message.

    Raises
    ------
    CompareError
        For a bad ``Kc``.
    RecipeError
        For an unknown recipe or a bad recipe file.
    """
    recipe, Kc = compare_recipe(recipe), check_Kc(Kc)
    if Kc != KC_DEFAULT and recipe.Kc == KC_DEFAULT:
        recipe = recipe.replace(Kc=Kc)  # the one controlled element: the recipe's
    steps = _Steps()
    fc: FrequencyResponseEstimate | None = None
    arx_result: ArxResult | None = None
    arx: FrequencyResponseEstimate | None = None
    arx_dense: FrequencyResponseEstimate | None = None
    fit: PilotModelFit | None = None
    w_in: NDArray[np.float64] | None = None
    if steps("average", lambda: _check_same_forcing(episode)) is not None:
        fc, arx_result, w_in = _identify(steps, episode, recipe)
    usable = arx_result is not None and not _unstable(steps, arx_result, recipe)
    if arx_result is not None:
        arx = arx_result.estimate
    if usable and arx is not None and w_in is not None:
        arx_dense = _dense_estimate(arx_result, float(w_in.min()))
        if to_jsonable(arx.settings.get("vaf_percent")) is None:
            steps.warn("arx: the VAF of the ARX model is not finite: its simulated output diverges")
        a = arx
        fit = steps(
            "fit",
            lambda: fit_pilot_model(
                a.omega, a.Hpe, a.Hpx, a.std_mag_Hpe, a.std_mag_Hpx, settings=recipe.fit
            ),
        )
    if fit is not None:
        _fit_warnings(steps, fit)
    cross = _all_crossovers(steps, {"arx": arx_dense, "fc": fc}, fit, recipe.hc)
    extrapolated = _extrapolated(steps, cross, w_in)
    arx_ok = arx if usable else None
    hpx_z, hpx_nonzero = _hpx_significance(fc, arx_ok)
    return PilotIdentification(
        label=label,
        source=source,
        n_runs=episode.n_runs,
        rms_e=float(np.sqrt(np.mean(np.square(episode.e)))),
        rms_u=float(np.sqrt(np.mean(np.square(episode.u)))),
        fc=fc,
        arx=arx,
        arx_dense=arx_dense,
        fit=fit,
        crossovers=cross,
        extrapolated=extrapolated,
        hpx_z=hpx_z,
        hpx_nonzero=hpx_nonzero,
        agreement=_agreement(fc, arx_ok),
        failures=steps.failures,
        warnings=tuple(steps.warnings),
        Kc=Kc,
        metadata=to_jsonable(dict(episode.metadata)),
    )
