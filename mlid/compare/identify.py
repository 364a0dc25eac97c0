r"""Identify one pilot the way :func:`~mlid.compare.compare_pilots` identifies every pilot.

:func:`identify_pilot` runs steps 1-6 of :mod:`mlid.compare` on one recording and returns a
:class:`~mlid.compare.pilot.PilotIdentification`. A step that raises a project error
(:class:`~identification.errors.MlidError`: data that cannot be identified as asked, such as
runs with different forcing functions) is recorded in ``failures`` and the later steps that
need its result are skipped; any other exception is a bug and propagates.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from identification.arx import ArxOrders, arx_identify, input_omega
from identification.episode import Episode
from identification.errors import InputError, MlidError
from identification.fit import FitSettings, PilotModelFit, fit_pilot_model
from identification.fourier import fc_identify
from identification.frf import FrequencyResponseEstimate
from identification.jsonio import to_jsonable
from identification.metrics import Crossover, NoCrossoverWarning, crossover
from identification.paper import RECOMMENDED_ORDERS, RECOMMENDED_RATE
from identification.pilot_model import KC_DEFAULT, hc_frf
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
    "check_orders",
    "check_rate",
    "identify_pilot",
]

#: Points of the dense ARX grid (log-spaced) for the crossover and the Bode plot.
DENSE_POINTS = 500

T = TypeVar("T")


class CompareError(InputError):
    """An argument of the comparison (episodes, labels, ARX orders or rate, ``Kc``) that
    cannot be used: the message names it and what was expected."""


class ForcingMismatchError(CompareError):
    """The runs of one pilot have different forcing functions and cannot be averaged in the
    time domain (Sec. III.D)."""


def check_orders(orders: Any) -> ArxOrders | None:
    """``orders`` as :class:`~identification.arx.ArxOrders`, or ``None`` (search by FPE).

    Parameters
    ----------
    orders : (na, nb_e, nb_x, nk_e, nk_x) or None
        Five integers (``na >= 0``, ``nb_e >= 1``, ``nb_x >= 1``, ``nk_e >= 0``,
        ``nk_x >= 0``) [samples at the ARX rate].

    Raises
    ------
    CompareError
        For anything else.
    """
    if orders is None:
        return None
    try:
        vals = tuple(orders)
    except TypeError:
        raise CompareError(
            f"arx_orders must be (na, nb_e, nb_x, nk_e, nk_x) or None; got {orders!r}"
        ) from None
    ok = len(vals) == 5 and all(
        isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in vals
    )
    mins = (0, 1, 1, 0, 0)
    if not ok or any(v < m for v, m in zip(vals, mins, strict=True)):
        raise CompareError(
            "arx_orders must be 5 integers (na >= 0, nb_e >= 1, nb_x >= 1, nk_e >= 0, "
            f"nk_x >= 0); got {orders!r}"
        )
    return ArxOrders(*(int(v) for v in vals))


def check_rate(rate: Any) -> float | None:
    """``rate`` as a positive float [Hz], or ``None`` (keep the recorded rate).

    Parameters
    ----------
    rate : float or None
        Sample rate of the ARX identification [Hz].

    Raises
    ------
    CompareError
        For a non-number, a non-finite or a non-positive rate.
    """
    if rate is None:
        return None
    if isinstance(rate, bool) or not isinstance(rate, (int, float, np.integer, np.floating)):
        raise CompareError(f"arx_rate must be a sample rate [Hz] or None; got {rate!r}")
    if not math.isfinite(rate) or rate <= 0:
        raise CompareError(f"arx_rate must be a positive sample rate [Hz] or None; got {rate}")
    return float(rate)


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
    """The dense grid [rad/s]: from below the lowest input frequency to 0.99 of Nyquist."""
    return np.geomspace(min(0.1, 0.5 * low), 0.99 * np.pi / dt_arx, DENSE_POINTS)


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


def _open_loops(est: FrequencyResponseEstimate, Kc: float) -> dict[str, Crossover]:
    """Crossover of ``H Hc`` from a sampled estimate (interpolated in log frequency)."""
    hc = hc_frf(est.omega, Kc)
    return {r: crossover(est.omega, getattr(est, r) * hc) for r in RESPONSES}


def _all_crossovers(
    steps: _Steps,
    estimates: dict[str, FrequencyResponseEstimate | None],
    fit: PilotModelFit | None,
    Kc: float,
) -> dict[str, dict[str, Crossover]]:
    """Step 4: the crossovers of every source that exists."""
    out: dict[str, dict[str, Crossover]] = {}
    for src in SOURCES:
        est = estimates.get(src)
        if src == "fit":
            fn = None if fit is None else (lambda f=fit: f.crossovers(Kc))
        else:
            fn = None if est is None else (lambda e=est: _open_loops(e, Kc))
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


def _arx_estimates(
    steps: _Steps,
    episode: Episode,
    w_in: NDArray[np.float64] | None,
    orders: ArxOrders | None,
    rate: float | None,
) -> tuple[FrequencyResponseEstimate | None, FrequencyResponseEstimate | None]:
    """Step 2, ARX: the model on the dense grid and, same structure, at the input frequencies."""

    def arx_at(omega: NDArray[np.float64] | None, o: Any) -> FrequencyResponseEstimate:
        return arx_identify(episode, average=True, orders=o, resample_to=rate, omega=omega)

    dt_arx = 1.0 / rate if rate is not None else episode.dt
    wd = _dense_grid(float(w_in.min()) if w_in is not None else 0.1, dt_arx)
    arx_dense = steps("arx", lambda: arx_at(wd, orders))
    if arx_dense is None:
        return None, None
    # The same structure at the input frequencies (no second order search).
    found = tuple(int(arx_dense.settings["orders"][k]) for k in ArxOrders._fields)
    arx = steps("arx", lambda: arx_at(w_in, found))
    # A diverged simulation has VAF -inf, or null once the settings are JSON-cleaned.
    if (
        "vaf_percent" in arx_dense.settings
        and to_jsonable(arx_dense.settings["vaf_percent"]) is None
    ):
        steps.warn(
            "arx: the VAF of the ARX model is not finite: its simulated output diverges "
            "(A(q) has roots outside the unit circle); the FRFs are still those of Eqs. "
            "(13)-(14)"
        )
    return arx_dense, arx


def identify_pilot(
    episode: Episode,
    label: str,
    *,
    source: str = "in-memory",
    arx_orders: Sequence[int] | None = RECOMMENDED_ORDERS,
    arx_rate: float | None = RECOMMENDED_RATE,
    Kc: float = KC_DEFAULT,
    fit_settings: FitSettings | None = None,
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
    arx_orders, arx_rate, Kc, fit_settings
        As for :func:`~mlid.compare.compare_pilots` (ARX orders and delays [samples], ARX
        rate [Hz], ``Hc = Kc / s^2`` [rad/s^2 per control unit], fit bounds); checked here.

    Returns
    -------
    PilotIdentification
        ``failures`` names the steps stopped by a project error, with its message.

    Raises
    ------
    CompareError
        For bad ``arx_orders``, ``arx_rate`` or ``Kc``.
    """
    orders, rate, Kc = check_orders(arx_orders), check_rate(arx_rate), check_Kc(Kc)
    steps = _Steps()
    fc: FrequencyResponseEstimate | None = None
    arx: FrequencyResponseEstimate | None = None
    arx_dense: FrequencyResponseEstimate | None = None
    fit: PilotModelFit | None = None
    same = steps("average", lambda: _check_same_forcing(episode))
    if same is not None:
        fc = steps("fc", lambda: fc_identify(episode, average=True, Kc=Kc))
    w_in = fc.omega if fc is not None else input_omega(episode.average())
    if same is not None:
        arx_dense, arx = _arx_estimates(steps, episode, w_in, orders, rate)
    if arx is not None:
        a = arx
        fit = steps(
            "fit",
            lambda: fit_pilot_model(
                a.omega, a.Hpe, a.Hpx, a.std_mag_Hpe, a.std_mag_Hpx, settings=fit_settings
            ),
        )
    if fit is not None:
        _fit_warnings(steps, fit)
    cross = _all_crossovers(steps, {"arx": arx_dense, "fc": fc}, fit, Kc)
    extrapolated = _extrapolated(steps, cross, w_in)
    hpx_z, hpx_nonzero = _hpx_significance(fc, arx)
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
        agreement=_agreement(fc, arx),
        failures=steps.failures,
        warnings=tuple(steps.warnings),
        Kc=Kc,
        metadata=to_jsonable(dict(episode.metadata)),
    )
