r"""Identify several pilots exactly alike and compare them: ``mlid compare`` (issue 5).

Whoever flew the runs -- the multichannel pilot model, an RL agent, a person in a simulator --
every pilot goes through the same steps:

1. RMS of the error ``e`` [rad] and of the control ``u`` [control unit] over all runs and
   samples (the runs as flown, before averaging).
2. The runs are averaged in the time domain (Sec. III.D; :meth:`Episode.average`) and
   identified with Fourier coefficients (FC, Sec. III, :func:`fc_identify`) and with a MISO
   ARX model (Sec. IV, :func:`arx_identify`) at ``arx_rate`` [Hz] with ``arx_orders``: at the
   input frequencies and on a dense grid up to 0.99 times the ARX model's Nyquist frequency.
3. The pilot model (Fig. 5) is fitted to the ARX estimate at the input frequencies, weighted
   by its standard deviations (:func:`fit_pilot_model`), with the CRLB of Eq. (A4).
4. Crossover frequency and phase margin of ``Hpe Hc`` and ``Hpx Hc`` (``Hc = Kc / s^2``) from
   the ARX estimate on the dense grid, from the fitted model and from the FC points
   (:func:`crossover`, :func:`crossover_of`). A crossover outside the band of the input
   frequencies is flagged *extrapolated*: no data constrain the estimate there.
5. Is ``Hpx`` significantly non-zero? With ``z_k = |Hpx(omega_k)| / sigma_|Hpx|(omega_k)`` at
   the input frequencies (Eqs. 7 and 16), ``Hpx`` counts as non-zero when ``z_k > 2`` at at
   least half of them in the FC *and* in the ARX estimate (in either, if only one exists).
   Both are asked because the ARX estimate's errors are correlated over frequency: for a
   pilot without motion feedback (the pilot model with ``Km = 0``, 20 runs, r = 0.1, seeds
   0-14) its closed-loop bias at the lowest frequencies puts ``z_k > 2`` at 0-62 % of the
   frequencies, FC at 8-42 %, the two together at most 42 %; with motion feedback (Table 1,
   seeds 0-4) both give 83-100 %, the shipped RL agent 100 %.
6. Do FC and ARX agree within their confidence bands? The fraction of input frequencies with

   .. math::

       |\hat H_{FC}(\omega_k) - \hat H_{ARX}(\omega_k)| \le
       2 \sqrt{\sigma^2_{|H|, FC}(\omega_k) + \sigma^2_{|H|, ARX}(\omega_k)},

   per response, with the magnitude standard deviations of Eqs. (5), (7) and (16).

A step that fails for one pilot (an estimate that cannot be formed, a fit without finite
standard deviations) does not stop the comparison: the failure is recorded in that pilot's
row (``failures``) and the later steps that need it are skipped. Results that exist but should
not be trusted (fitted parameters on their bounds, a singular CRLB, no crossover, an
extrapolated crossover, a diverging ARX simulation) are listed in ``warnings``.

``mlid compare A.npz B.npz ... --out DIR [--labels a,b]`` (:mod:`mlid.cli.compare`)
writes ``DIR/compare.md``, ``DIR/compare.json`` and ``DIR/bode.png``.

Measured (defaults; pilot model 20 runs, r = 0.1, seed 0; shipped PPO agent 5 runs, seed 0)

=======================  ======================  ===============================
quantity                 pilot model             shipped agent
=======================  ======================  ===============================
RMS e, RMS u             0.0717 rad, 0.117       0.000195 rad, 0.147
Hpe Hc, ARX dense grid   2.02 rad/s, 36.2 deg    25.6 rad/s, 23.3 deg (extrap.)
Hpe Hc, fitted model     2.05 rad/s, 35.0 deg    64.7 rad/s, -24.7 deg (extrap.)
Hpe Hc, FC points        2.27 rad/s, 31.7 deg    no crossing up to 16.3 rad/s
Hpx Hc, ARX dense grid   1.13 rad/s, 84.6 deg    0.80 rad/s, 80.5 deg
Hpx Hc, fitted model     1.08 rad/s, 83.8 deg    0.59 rad/s, 104 deg
Hpx non-zero             yes (24/24 FC and ARX)  yes (24/24 FC and ARX)
FC/ARX agree, Hpe / Hpx  79 % / 79 %             8 % / 46 %
=======================  ======================  ===============================

The agent's policy, linearised at zero, is ``Hpe = 555 + 39.2 s`` (no delay): ``Hpe Hc``
crosses at 157 rad/s (85 deg), far above the highest input frequency and the 10 Hz ARX
model's Nyquist frequency (31.4 rad/s), so no estimate here can place it; Table 1 gives
2.07 rad/s, 36.6 deg for the pilot model.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from identification.arx import (
    RECOMMENDED_ORDERS,
    RECOMMENDED_RATE,
    ArxOrders,
    arx_identify,
    input_omega,
)
from identification.atomic import atomic_write_text
from identification.episode import Episode
from identification.fit import FitSettings, PilotModelFit, fit_pilot_model
from identification.fourier import fc_identify
from identification.frf import FrequencyResponseEstimate
from identification.metrics import Crossover, NoCrossoverWarning, crossover
from identification.pilot_model import FIT_PARAMETER_NAMES, KC_DEFAULT, PilotModelParameters, hc_frf

__all__ = [
    "AGREEMENT_Z",
    "DENSE_POINTS",
    "SIGNIFICANCE_Z",
    "PilotComparison",
    "PilotIdentification",
    "compare_pilots",
]

#: Half-width of the FC/ARX agreement band in combined standard deviations (step 6).
AGREEMENT_Z = 2.0
#: ``|Hpx| / sigma_|Hpx|`` above which an input frequency counts as evidence of ``Hpx != 0``.
SIGNIFICANCE_Z = 2.0
#: Points of the dense ARX grid (log-spaced) for the crossover and the Bode plot.
DENSE_POINTS = 500
#: Files written by :meth:`PilotComparison.save` (and ``mlid compare``).
FILES = {"markdown": "compare.md", "json": "compare.json", "bode": "bode.png"}

_RESPONSES = ("Hpe", "Hpx")
_SOURCES = ("arx", "fit", "fc")
_SOURCE_TITLE = {"arx": "ARX, dense grid", "fit": "fitted model", "fc": "FC points"}
#: Exceptions that mean "this pilot's step failed" (numpy's LinAlgError is a ValueError).
_STEP_ERRORS = (ValueError, ArithmeticError, RuntimeError)

T = TypeVar("T")


# ---------------------------------------------------------------------------- helpers
def _finite(v: Any) -> float | None:
    """A float, or ``None`` for a missing or non-finite value."""
    if v is None:
        return None
    f = float(np.asarray(v, dtype=float))
    return f if math.isfinite(f) else None


def _clean_json(obj: Any) -> Any:
    """Plain JSON types with every non-finite float replaced by ``None`` (strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): _clean_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean_json(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _finite(obj)
    return obj


def _check_orders(orders: Any) -> ArxOrders | None:
    if orders is None:
        return None
    try:
        vals = tuple(orders)
    except TypeError:
        raise TypeError(
            f"arx_orders must be (na, nb_e, nb_x, nk_e, nk_x) or None; got {orders!r}"
        ) from None
    ok = len(vals) == 5 and all(
        isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in vals
    )
    mins = (0, 1, 1, 0, 0)
    if not ok or any(v < m for v, m in zip(vals, mins, strict=True)):
        raise ValueError(
            "arx_orders must be 5 integers (na >= 0, nb_e >= 1, nb_x >= 1, nk_e >= 0, "
            f"nk_x >= 0); got {orders!r}"
        )
    return ArxOrders(*(int(v) for v in vals))


def _check_rate(rate: Any) -> float | None:
    if rate is None:
        return None
    if isinstance(rate, bool) or not isinstance(rate, (int, float, np.integer, np.floating)):
        raise TypeError(f"arx_rate must be a sample rate [Hz] or None; got {rate!r}")
    if not math.isfinite(rate) or rate <= 0:
        raise ValueError(f"arx_rate must be a positive sample rate [Hz] or None; got {rate}")
    return float(rate)


def _load(item: Any, index: int) -> tuple[Episode, str]:
    if isinstance(item, Episode):
        return item, "in-memory"
    if isinstance(item, (str, os.PathLike)):
        path = Path(item)
        if not path.is_file():
            raise FileNotFoundError(f"no episode file at {str(path)!r} (pilot {index + 1})")
        return Episode.load(path), str(path)
    raise TypeError(
        f"episodes[{index}] must be an Episode or a path to an episode file; "
        f"got {type(item).__name__}"
    )


def _default_label(item: Any, episode: Episode, index: int) -> str:
    if isinstance(item, (str, os.PathLike)):
        return Path(item).stem
    pilot = episode.metadata.get("pilot")
    return str(pilot) if pilot else f"pilot {index + 1}"


def _labels(given: Sequence[str] | None, defaults: list[str]) -> list[str]:
    if given is None:
        out: list[str] = []
        for lab in defaults:  # disambiguate equal defaults: "rl_agent", "rl_agent #2"
            n = sum(1 for o in out if o == lab or o.startswith(lab + " #"))
            out.append(lab if n == 0 else f"{lab} #{n + 1}")
        return out
    if isinstance(given, str):
        raise TypeError("labels must be a sequence of strings, not one string")
    labels = list(given)
    if len(labels) != len(defaults):
        raise ValueError(
            f"{len(labels)} label(s) for {len(defaults)} pilot(s); give one label per pilot"
        )
    bad = [lab for lab in labels if not isinstance(lab, str) or not lab.strip()]
    if bad:
        raise ValueError(f"labels must be non-empty strings; got {bad!r}")
    labels = [lab.strip() for lab in labels]
    dup = sorted({lab for lab in labels if labels.count(lab) > 1})
    if dup:
        raise ValueError(f"labels must be unique; {dup} appear more than once")
    return labels


class _Step:
    """Runs the steps of one pilot, recording failures and warnings instead of raising."""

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
            except _STEP_ERRORS as exc:
                self.failures[name] = f"{type(exc).__name__}: {exc}"
                out = None
        for w in caught:
            first = str(w.message).splitlines()[0] if str(w.message) else ""
            self.warn(f"{name}: {w.category.__name__}: {first}")
        return out


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class PilotIdentification:
    """One pilot identified by :func:`compare_pilots`.

    Attributes
    ----------
    label : str
        Name in tables and legends.
    source : str
        The episode file, or ``"in-memory"``.
    n_runs : int
        Runs recorded (averaged in the time domain before identification).
    rms_e : float
        RMS of the error ``e`` over all runs and samples [rad].
    rms_u : float
        RMS of the control ``u`` over all runs and samples [control unit].
    fc : FrequencyResponseEstimate or None
        FC estimate at the input frequencies (``None`` if it failed).
    arx : FrequencyResponseEstimate or None
        ARX estimate at the input frequencies (FC's, else the episode's forcing functions').
    arx_dense : FrequencyResponseEstimate or None
        The same ARX model on a dense log grid up to 0.99 of its Nyquist frequency [rad/s].
    fit : PilotModelFit or None
        Pilot model fitted to :attr:`arx` (parameters with the CRLB std).
    crossovers : dict
        ``{"arx" | "fit" | "fc": {"Hpe": Crossover, "Hpx": Crossover}}`` of ``H Hc``:
        crossover [rad/s] and phase margin [deg], ``nan`` where there is none.
    extrapolated : dict
        ``{"arx" | "fit": {"Hpe": bool, "Hpx": bool}}``: the crossover lies outside the band
        of the input frequencies.
    hpx_z : dict
        ``{"fc" | "arx": |Hpx| / sigma_|Hpx|}`` at the estimate's frequencies [-], for the
        estimates that exist.
    hpx_nonzero : bool or None
        ``hpx_z > SIGNIFICANCE_Z`` at at least half of the frequencies in every estimate of
        :attr:`hpx_z` (``None`` without one).
    agreement : dict
        ``{"Hpe": fraction, "Hpx": fraction}`` of input frequencies where FC and ARX agree
        within :data:`AGREEMENT_Z` combined standard deviations (``None`` if not computable).
    failures : dict
        Step name (``"fc"``, ``"arx"``, ``"fit"``, ...) -> error message.
    warnings : tuple of str
        Results that exist but should not be trusted, with their reason.
    Kc : float
        Gain of ``Hc = Kc / s^2`` used for the crossovers.
    metadata : dict
        The episode's metadata (pilot, seed, settings, ...).
    """

    label: str
    source: str
    n_runs: int
    rms_e: float
    rms_u: float
    fc: FrequencyResponseEstimate | None
    arx: FrequencyResponseEstimate | None
    arx_dense: FrequencyResponseEstimate | None
    fit: PilotModelFit | None
    crossovers: dict[str, dict[str, Crossover]]
    extrapolated: dict[str, dict[str, bool]]
    hpx_z: dict[str, NDArray[np.float64]]
    hpx_nonzero: bool | None
    agreement: dict[str, float | None]
    failures: dict[str, str] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    Kc: float = KC_DEFAULT
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def status(self) -> str:
        """``"failed"`` (a step raised), ``"warning"`` (see :attr:`warnings`) or ``"ok"``."""
        if self.failures:
            return "failed"
        return "warning" if self.warnings else "ok"

    @property
    def vaf_arx(self) -> float | None:
        """VAF of the ARX model's simulated output, Eq. (A3) [%] (``None`` if not finite)."""
        if self.arx is None:
            return None
        return _finite(self.arx.settings.get("vaf_percent"))

    def row(self) -> dict[str, Any]:
        """One flat row of :meth:`PilotComparison.table` (units in the keys)."""
        r: dict[str, Any] = {
            "pilot": self.label,
            "source": self.source,
            "runs": self.n_runs,
            "rms_e_rad": self.rms_e,
            "rms_u": self.rms_u,
            "vaf_arx_percent": self.vaf_arx,
            "vaf_fit_Hpe_percent": None if self.fit is None else _finite(self.fit.vaf_Hpe),
            "vaf_fit_Hpx_percent": None if self.fit is None else _finite(self.fit.vaf_Hpx),
        }
        for name in FIT_PARAMETER_NAMES:
            fit = self.fit
            r[name] = None if fit is None else _finite(getattr(fit.parameters, name))
            r[f"{name}_std"] = None if fit is None else _finite(fit.crlb_std[name])
        for resp in _RESPONSES:
            for src in _SOURCES:
                c = self.crossovers.get(src, {}).get(resp)
                r[f"{resp}_crossover_{src}_rad_s"] = None if c is None else _finite(c.omega_c)
                r[f"{resp}_phase_margin_{src}_deg"] = (
                    None if c is None else _finite(c.phase_margin_deg)
                )
                if src in self.extrapolated:
                    r[f"{resp}_crossover_{src}_extrapolated"] = self.extrapolated[src].get(resp)
        r["Hpx_nonzero"] = self.hpx_nonzero
        for src in ("fc", "arx"):
            z = self.hpx_z.get(src)
            r[f"Hpx_significant_fraction_{src}"] = (
                None if z is None else float(np.mean(z > SIGNIFICANCE_Z))
            )
        r["agreement_Hpe"] = self.agreement.get("Hpe")
        r["agreement_Hpx"] = self.agreement.get("Hpx")
        r["status"] = self.status
        r["failures"] = "; ".join(f"{k}: {v}" for k, v in self.failures.items())
        r["warnings"] = "; ".join(self.warnings)
        return r

    def to_json_dict(self) -> dict[str, Any]:
        """Everything, estimates in the ``mlid identify`` RESULT.json layout (strict JSON)."""
        fit = None
        if self.fit is not None:
            fit = {**self.fit.to_json_dict(), "at_bounds": _fit_bounds(self.fit)}
        d = {
            "label": self.label,
            "source": self.source,
            "n_runs": self.n_runs,
            "rms_e_rad": self.rms_e,
            "rms_u": self.rms_u,
            "Kc": self.Kc,
            "status": self.status,
            "failures": dict(self.failures),
            "warnings": list(self.warnings),
            "fc": None if self.fc is None else self.fc.to_json_dict(),
            "arx": None if self.arx is None else self.arx.to_json_dict(),
            "arx_dense": None if self.arx_dense is None else self.arx_dense.to_json_dict(),
            "vaf_arx_percent": self.vaf_arx,
            "fit": fit,
            "crossover": {
                src: {resp: c.to_json_dict() for resp, c in d_.items()}
                for src, d_ in self.crossovers.items()
            },
            "crossover_extrapolated": self.extrapolated,
            "Hpx_significance": {
                "z": dict(self.hpx_z),
                "threshold_z": SIGNIFICANCE_Z,
                "nonzero": self.hpx_nonzero,
            },
            "agreement": {**self.agreement, "band_z": AGREEMENT_Z},
            "metadata": self.metadata,
        }
        return _clean_json(d)


def _at_bounds(theta: NDArray[np.float64], lo: NDArray, hi: NDArray) -> dict[str, str]:
    """Parameters within 1e-6 of the bound range of a bound: name -> ``"lower"``/``"upper"``."""
    tol = 1e-6 * (hi - lo)
    out = {}
    for name, v, a, b, t in zip(FIT_PARAMETER_NAMES, theta, lo, hi, tol, strict=True):
        if v <= a + t:
            out[name] = "lower"
        elif v >= b - t:
            out[name] = "upper"
    return out


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return "n/a" if not math.isfinite(v) else f"{v:.{digits}g}"
    return str(v)


def _fraction(f: float | None, n: int | None, percent: bool = True) -> str:
    if f is None:
        return "n/a"
    if n is None:
        return f"{f:.0%}"
    return f"{round(f * n)}/{n}" + (f" ({f:.0%})" if percent else "")


def _crossover_cell(p: PilotIdentification, src: str, resp: str) -> str:
    c = p.crossovers.get(src, {}).get(resp)
    if c is None:
        return "n/a"
    wc, pm = _finite(c.omega_c), _finite(c.phase_margin_deg)
    if wc is None:
        return "no crossing"
    cell = f"{_fmt(wc)} rad/s, {_fmt(pm)} deg"
    if p.extrapolated.get(src, {}).get(resp):
        cell += " (extrapolated)"
    return cell


@dataclass(frozen=True, eq=False)
class PilotComparison:
    """The result of :func:`compare_pilots`: every pilot identified the same way.

    Attributes
    ----------
    pilots : tuple of PilotIdentification
        In the order given.
    settings : dict
        ``arx_orders``, ``arx_rate_hz``, ``Kc``, ``agreement_z``, ``significance_z``,
        ``dense_points`` (JSON-ready).
    """

    pilots: tuple[PilotIdentification, ...]
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def labels(self) -> list[str]:
        """The pilots' labels, in order."""
        return [p.label for p in self.pilots]

    def __getitem__(self, label: str) -> PilotIdentification:
        for p in self.pilots:
            if p.label == label:
                return p
        raise KeyError(f"no pilot labelled {label!r}; the pilots are {self.labels}")

    def table(self) -> list[dict[str, Any]]:
        """One flat dict per pilot (:meth:`PilotIdentification.row`); units in the keys."""
        return [p.row() for p in self.pilots]

    def to_json_dict(self) -> dict[str, Any]:
        """``{"settings", "table", "pilots"}``, strict JSON (``None`` for nan and inf)."""
        return _clean_json(
            {
                "settings": self.settings,
                "table": self.table(),
                "pilots": [p.to_json_dict() for p in self.pilots],
            }
        )

    def to_markdown(self) -> str:
        """The comparison as Markdown: quantities by pilot, the fitted parameters, notes."""
        rows = self.table()
        heads = " | ".join(r["pilot"].replace("|", "\\|") for r in rows)
        s = self.settings
        orders = s.get("arx_orders")
        rate = s.get("arx_rate_hz")
        lines = [
            "# Pilot comparison",
            "",
            "Every pilot identified the same way: runs averaged in the time domain (Sec. III.D), "
            "FC (Sec. III) and MISO ARX "
            f"(orders {tuple(orders.values()) if orders else 'searched by FPE'}, "
            f"at {f'{rate:g} Hz' if rate else 'the recorded rate'}); the pilot model "
            "fitted to the ARX estimate at the input frequencies; crossovers of `Hpe Hc` and "
            f"`Hpx Hc` with `Hc = {s.get('Kc', KC_DEFAULT):g}/s^2`.",
            "",
            f"| quantity | {heads} |",
            "|---|" + "---|" * len(rows),
        ]

        def add(title: str, cells: list[str]) -> None:
            lines.append(f"| {title} | " + " | ".join(cells) + " |")

        add("runs", [_fmt(r["runs"]) for r in rows])
        add("RMS e [rad]", [_fmt(r["rms_e_rad"]) for r in rows])
        add("RMS u [control unit]", [_fmt(r["rms_u"]) for r in rows])
        add("VAF of the ARX model, Eq. (A3) [%]", [_fmt(r["vaf_arx_percent"]) for r in rows])
        add(
            "VAF of the fit, Hpe / Hpx [%]",
            [f"{_fmt(r['vaf_fit_Hpe_percent'])} / {_fmt(r['vaf_fit_Hpx_percent'])}" for r in rows],
        )
        for resp in _RESPONSES:
            for src in _SOURCES:
                add(
                    f"{resp} Hc crossover, phase margin ({_SOURCE_TITLE[src]})",
                    [_crossover_cell(p, src, resp) for p in self.pilots],
                )
        n_in = [None if p.arx is None else int(p.arx.omega.size) for p in self.pilots]
        cells = []
        for p, r, n in zip(self.pilots, rows, n_in, strict=True):
            parts = [
                f"{src.upper()} {_fraction(r[f'Hpx_significant_fraction_{src}'], n, False)}"
                for src in p.hpx_z
            ]
            cells.append(_fmt(r["Hpx_nonzero"]) + (f" ({', '.join(parts)})" if parts else ""))
        add(
            f"Hpx non-zero (\\|Hpx\\| > {SIGNIFICANCE_Z:g} std at >= half the frequencies, "
            "FC and ARX)",
            cells,
        )
        for resp in _RESPONSES:
            add(
                f"FC and ARX agree within {AGREEMENT_Z:g} combined std, {resp}",
                [_fraction(r[f"agreement_{resp}"], n) for r, n in zip(rows, n_in, strict=True)],
            )
        add("status", [r["status"] for r in rows])
        lines += [
            "",
            "## Pilot-model parameters fitted to the ARX estimate (+- CRLB std)",
            "",
            f"| parameter | {heads} |",
            "|---|" + "---|" * len(rows),
        ]
        for name in FIT_PARAMETER_NAMES:
            cells = []
            for p, r in zip(self.pilots, rows, strict=True):
                cell = f"{_fmt(r[name])} +- {_fmt(r[f'{name}_std'], 2)}"
                if p.fit is not None and name in _fit_bounds(p.fit):
                    cell += f" ({_fit_bounds(p.fit)[name]} bound)"
                cells.append(cell if r[name] is not None else "n/a")
            add(f"{name} [{PilotModelParameters.UNITS[name]}]", cells)
        notes = [(p.label, k, v) for p in self.pilots for k, v in p.failures.items()]
        notes += [(p.label, "warning", w) for p in self.pilots for w in p.warnings]
        if notes:
            lines += ["", "## Failures and warnings", ""]
            lines += [f"- **{lab}** ({kind}): {text}" for lab, kind, text in notes]
        return "\n".join(lines) + "\n"

    def bode(self, path: str | Path | None = None, *, confidence: float = 0.95) -> Any:
        """Bode overlay of every pilot's ARX ``Hpe`` and ``Hpx`` on the dense grid, with bands.

        Each estimate is drawn from half its lowest to 1.25 times its highest input frequency
        (beyond that no data constrain it) with :func:`identification.plotting.bode_plot`.

        Parameters
        ----------
        path : path, optional
            Also write the figure there (PNG, atomically).
        confidence : float
            Two-sided confidence level of the bands (``+-z sigma`` of Eqs. 16-17).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from identification.plotting import bode_plot

        ok = [p for p in self.pilots if p.arx_dense is not None]
        rate = self.settings.get("arx_rate_hz")
        title = (
            f"ARX estimates ({f'{rate:g} Hz' if rate else 'recorded rate'}) over the input "
            f"band, bands: {confidence:.0%} confidence"
        )
        missing = [p.label for p in self.pilots if p.arx_dense is None]
        if missing:
            title += f"; no ARX estimate for {', '.join(missing)}"
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="No artists with labels")
            return bode_plot(
                [_input_band(p) for p in ok],
                labels=[p.label for p in ok],
                path=path,
                confidence=confidence,
                title=title,
            )

    def save(self, out: str | Path) -> dict[str, Path]:
        """Write :data:`FILES` (``compare.md``, ``compare.json``, ``bode.png``) into ``out``.

        Every file goes to a temporary name first and is then renamed. The directory must
        exist.
        """
        out = Path(out)
        if not out.is_dir():
            raise FileNotFoundError(f"directory {str(out)!r} does not exist")
        paths = {k: out / v for k, v in FILES.items()}
        fig = self.bode(paths["bode"])
        import matplotlib.pyplot as plt

        plt.close(fig)
        text = json.dumps(self.to_json_dict(), indent=1, allow_nan=False)
        atomic_write_text(paths["json"], text + "\n")
        atomic_write_text(paths["markdown"], self.to_markdown())
        return paths


def _input_band(p: PilotIdentification) -> FrequencyResponseEstimate:
    """``p.arx_dense`` from half the lowest to 1.25 times the highest input frequency."""
    est = p.arx_dense
    assert est is not None
    if p.arx is None or p.arx.omega.size < 2:
        return est
    keep = (est.omega >= 0.5 * p.arx.omega.min()) & (est.omega <= 1.25 * p.arx.omega.max())
    parts = {
        name: None if getattr(est, name) is None else getattr(est, name)[keep]
        for name in ("Hpe", "Hpx", "std_mag_Hpe", "std_mag_Hpx", "std_phase_Hpe", "std_phase_Hpx")
    }
    return FrequencyResponseEstimate(
        omega=est.omega[keep], method=est.method, settings=est.settings, **parts
    )


def _fit_bounds(fit: PilotModelFit) -> dict[str, str]:
    b = fit.settings.get("bounds")
    if b is None:
        s = FitSettings()
        return _at_bounds(fit.theta, s.lower, s.upper)
    lo = np.array([b[n][0] for n in FIT_PARAMETER_NAMES])
    hi = np.array([b[n][1] for n in FIT_PARAMETER_NAMES])
    return _at_bounds(fit.theta, lo, hi)


# ---------------------------------------------------------------------------- the work
def _check_same_forcing(episode: Episode) -> bool:
    """Raise ``ValueError`` unless every run has the same ``ft`` and ``fd`` (averaging)."""
    if episode.n_runs == 1:
        return True
    for name in ("ft", "fd"):
        f = getattr(episode, name)
        spread = float(np.max(np.ptp(f, axis=0)))
        if spread > 1e-9 * max(float(np.max(np.abs(f))), np.finfo(float).tiny):
            raise ValueError(
                f"the runs have different {name} (by up to {spread:.3g}); averaging them in the "
                "time domain (Sec. III.D) needs the same forcing functions in every run"
            )
    return True


def _dense_grid(low: float, dt_arx: float) -> NDArray[np.float64]:
    return np.geomspace(min(0.1, 0.5 * low), 0.99 * np.pi / dt_arx, DENSE_POINTS)


def _fit_warnings(step: _Step, fit: PilotModelFit) -> None:
    at = _fit_bounds(fit)
    if at:
        step.warn(
            "fit: parameters on their bounds ("
            + ", ".join(f"{k} {v}" for k, v in at.items())
            + "): the pilot model does not describe this pilot well or is ill-posed"
        )
    bad = [n for n, v in fit.crlb.items() if not math.isfinite(v)]
    if bad:
        step.warn(f"fit: CRLB not finite for {', '.join(bad)} (singular information matrix)")
    if not fit.converged:
        step.warn("fit: the solver stopped on its iteration limit")


def _open_loops(est: FrequencyResponseEstimate, Kc: float) -> dict[str, Crossover]:
    """Crossover of ``H Hc`` from a sampled estimate (interpolated in log frequency)."""
    hc = hc_frf(est.omega, Kc)
    return {r: crossover(est.omega, getattr(est, r) * hc) for r in _RESPONSES}


def _all_crossovers(
    step: _Step,
    estimates: dict[str, FrequencyResponseEstimate | None],
    fit: PilotModelFit | None,
    Kc: float,
) -> dict[str, dict[str, Crossover]]:
    out: dict[str, dict[str, Crossover]] = {}
    for src in _SOURCES:
        est = estimates.get(src)
        if src == "fit":
            fn = None if fit is None else (lambda f=fit: f.crossovers(Kc))
        else:
            fn = None if est is None else (lambda e=est: _open_loops(e, Kc))
        if fn is None:
            continue
        c = step(f"{src} crossover", fn, ignore=(NoCrossoverWarning,))
        if c is None:
            continue
        out[src] = c
        for resp, x in c.items():
            if not math.isfinite(float(x.omega_c)):
                step.warn(f"{src} crossover: no crossover of {resp} Hc in the range searched")
    return out


def _extrapolated(
    step: _Step, cross: dict[str, dict[str, Crossover]], w_in: NDArray[np.float64] | None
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
                step.warn(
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
    for resp in _RESPONSES:
        s_fc, s_arx = getattr(fc, f"std_mag_{resp}"), getattr(arx, f"std_mag_{resp}")
        if s_fc is not None and s_arx is not None:
            diff = np.abs(getattr(fc, resp) - getattr(arx, resp))
            out[resp] = float(np.mean(diff <= AGREEMENT_Z * np.hypot(s_fc, s_arx)))
    return out


def _identify(
    episode: Episode,
    label: str,
    source: str,
    orders: ArxOrders | None,
    rate: float | None,
    Kc: float,
    fit_settings: FitSettings | None,
) -> PilotIdentification:
    """Steps 1-6 of the module docstring for one pilot."""
    step = _Step()
    averaged = episode.average()
    same = step("average", lambda: _check_same_forcing(episode))
    fc: FrequencyResponseEstimate | None = None
    arx: FrequencyResponseEstimate | None = None
    arx_dense: FrequencyResponseEstimate | None = None
    fit: PilotModelFit | None = None
    if same is not None:
        fc = step("fc", lambda: fc_identify(episode, average=True, Kc=Kc))
    w_in = fc.omega if fc is not None else input_omega(averaged)

    def arx_at(omega: NDArray[np.float64] | None, o: Any) -> FrequencyResponseEstimate:
        return arx_identify(episode, average=True, orders=o, resample_to=rate, omega=omega)

    if same is not None:
        dt_arx = 1.0 / rate if rate is not None else averaged.dt
        wd = _dense_grid(float(w_in.min()) if w_in is not None else 0.1, dt_arx)
        arx_dense = step("arx", lambda: arx_at(wd, orders))
    if arx_dense is not None:
        # The same structure at the input frequencies (no second order search).
        found = tuple(int(arx_dense.settings["orders"][k]) for k in ArxOrders._fields)
        arx = step("arx", lambda: arx_at(w_in, found))
        vaf = arx_dense.settings.get("vaf_percent")
        if vaf is not None and _finite(vaf) is None:
            step.warn(
                "arx: the VAF of the ARX model is not finite: its simulated output diverges "
                "(A(q) has roots outside the unit circle); the FRFs are still those of Eqs. "
                "(13)-(14)"
            )
    if arx is not None:
        a = arx
        fit = step(
            "fit",
            lambda: fit_pilot_model(
                a.omega, a.Hpe, a.Hpx, a.std_mag_Hpe, a.std_mag_Hpx, settings=fit_settings
            ),
        )
    if fit is not None:
        _fit_warnings(step, fit)
    cross = _all_crossovers(step, {"arx": arx_dense, "fc": fc}, fit, Kc)
    extrapolated = _extrapolated(step, cross, w_in)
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
        failures=step.failures,
        warnings=tuple(step.warnings),
        Kc=float(Kc),
        metadata=_clean_json(dict(episode.metadata)),
    )


def compare_pilots(
    episodes: Sequence[Episode | str | os.PathLike[str]],
    labels: Sequence[str] | None = None,
    *,
    arx_orders: Sequence[int] | None = RECOMMENDED_ORDERS,
    arx_rate: float | None = RECOMMENDED_RATE,
    Kc: float = KC_DEFAULT,
    fit_settings: FitSettings | None = None,
) -> PilotComparison:
    """Identify every pilot the same way and compare (see the module docstring for the steps).

    Parameters
    ----------
    episodes : sequence of Episode or path
        Recorded runs of each pilot (one condition per pilot; runs with identical forcing
        functions), or episode files (``.npz``, ``.mat``, ``.csv``, :meth:`Episode.load`).
    labels : sequence of str, optional
        One unique, non-empty label per pilot; by default the file stem, else the episode's
        ``metadata["pilot"]``, else ``"pilot i"``.
    arx_orders : (na, nb_e, nb_x, nk_e, nk_x) or None
        ARX orders and delays [samples at ``arx_rate``]; ``None`` searches them by FPE per
        pilot. :data:`~identification.arx.RECOMMENDED_ORDERS` by default.
    arx_rate : float or None
        Sample rate [Hz] of the ARX identification (anti-aliased and resampled first,
        Sec. IV.D); ``None`` keeps the recorded rate. 10 Hz by default.
    Kc : float
        Gain of the controlled element ``Hc = Kc / s^2`` [rad/s^2 per control unit].
    fit_settings : FitSettings, optional
        Bounds and starts of the pilot-model fit.

    Returns
    -------
    PilotComparison
        One :class:`PilotIdentification` per pilot, in order.

    Raises
    ------
    ValueError
        For no episodes, a label count that does not match, empty or repeated labels, or bad
        ``arx_orders``/``arx_rate``.
    FileNotFoundError
        For a path with no file.
    TypeError
        For an item that is neither an Episode nor a path.

    Examples
    --------
    >>> from agents.simulation import simulate_pilot_model  # doctest: +SKIP
    >>> from agents.rl.agent import simulate_agent  # doctest: +SKIP
    >>> result = compare_pilots(  # doctest: +SKIP
    ...     [simulate_pilot_model(20), simulate_agent("pretrained", 5)], ["model", "agent"]
    ... )
    >>> print(result.to_markdown())  # doctest: +SKIP
    """
    if isinstance(episodes, (str, os.PathLike, Episode)):
        raise TypeError("episodes must be a sequence of episodes or paths, not a single one")
    items = list(episodes)
    if not items:
        raise ValueError("compare_pilots needs at least 1 episode (or episode file); got none")
    orders = _check_orders(arx_orders)
    rate = _check_rate(arx_rate)
    if not (isinstance(Kc, (int, float, np.floating)) and math.isfinite(Kc) and Kc > 0):
        raise ValueError(f"Kc must be a positive number [rad/s^2 per control unit]; got {Kc!r}")
    if labels is not None and not isinstance(labels, str) and len(labels) != len(items):
        raise ValueError(
            f"{len(labels)} label(s) for {len(items)} pilot(s); give one label per pilot"
        )
    loaded = [_load(item, i) for i, item in enumerate(items)]
    defaults = [
        _default_label(it, ep, i) for i, (it, (ep, _)) in enumerate(zip(items, loaded, strict=True))
    ]
    names = _labels(labels, defaults)
    pilots = tuple(
        _identify(ep, lab, src, orders, rate, float(Kc), fit_settings)
        for (ep, src), lab in zip(loaded, names, strict=True)
    )
    settings = {
        "arx_orders": None if orders is None else orders.to_dict(),
        "arx_rate_hz": rate,
        "Kc": float(Kc),
        "agreement_z": AGREEMENT_Z,
        "significance_z": SIGNIFICANCE_Z,
        "dense_points": DENSE_POINTS,
        "averaged": "runs averaged in the time domain before FC and ARX (Sec. III.D)",
    }
    return PilotComparison(pilots=pilots, settings=settings)
