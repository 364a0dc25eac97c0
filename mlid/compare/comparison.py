"""The result of :func:`~mlid.compare.compare_pilots`: table, Markdown, JSON and Bode overlay.

:class:`PilotComparison` holds one :class:`~mlid.compare.pilot.PilotIdentification` per pilot
and writes :data:`FILES` into a directory (:meth:`PilotComparison.save`), creating the
directory only when it writes and removing what it created if a write fails.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from identification.atomic import atomic_write_text
from identification.frf import FrequencyResponseEstimate
from identification.jsonio import dumps, to_jsonable
from identification.pilot_model import FIT_PARAMETER_NAMES, KC_DEFAULT, PilotModelParameters
from identification.recipe import IdentificationSettings
from mlid.compare.pilot import (
    AGREEMENT_Z,
    RESPONSES,
    SIGNIFICANCE_Z,
    PilotIdentification,
    parameters_at_bounds,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["FILES", "PilotComparison", "format_value"]

#: Files written by :meth:`PilotComparison.save` (and ``mlid compare``).
FILES = {"markdown": "compare.md", "json": "compare.json", "bode": "bode.png"}

#: Table titles of the crossover sources, in the order of :data:`~mlid.compare.pilot.SOURCES`.
_SOURCE_TITLE = {"arx": "ARX, dense grid", "fit": "fitted model", "fc": "FC points"}


def _plant_text(settings: dict[str, Any]) -> str:
    """The recipe's controlled element as a formula (``4/s^2``, ``1.5/s``, ``4/(s(s+2))``)."""
    rec = settings.get("recipe") or {}
    kc = float(rec.get("Kc", settings.get("Kc", KC_DEFAULT)))
    plant = rec.get("plant", "double-integrator")
    if plant == "integrator":
        return f"{kc:g}/s"
    if plant == "integrator-lag":
        return f"{kc:g}/(s(s+{float(rec.get('plant_pole', 0.0)):g}))"
    return f"{kc:g}/s^2"


def format_value(v: Any, digits: int = 4) -> str:
    """A table cell: ``"n/a"`` for a missing or non-finite number, ``"yes"``/``"no"`` for bools.

    Parameters
    ----------
    v : Any
        The value (number, bool, ``None`` or anything with a ``str``).
    digits : int
        Significant digits of a float.
    """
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
    wc, pm = to_jsonable(c.omega_c), to_jsonable(c.phase_margin_deg)
    if wc is None:
        return "no crossing"
    cell = f"{format_value(wc)} rad/s, {format_value(pm)} deg"
    if p.extrapolated.get(src, {}).get(resp):
        cell += " (extrapolated)"
    return cell


def _arx_cell(p: PilotIdentification, cell: str) -> str:
    """``"unstable"`` in place of an ARX-derived cell of a pilot whose ARX model is unstable
    (its estimates are NaN: nothing is derived from them)."""
    return "unstable (ARX)" if p.arx_stable is False else cell


def _input_band(p: PilotIdentification) -> FrequencyResponseEstimate:
    """``p.arx_dense`` from half the lowest to 1.25 times the highest input frequency."""
    est = p.arx_dense
    assert est is not None  # callers pass pilots with a dense ARX estimate only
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


@dataclass(frozen=True, eq=False)
class PilotComparison:
    """The result of :func:`~mlid.compare.compare_pilots`: every pilot identified the same way.

    Attributes
    ----------
    pilots : tuple of PilotIdentification
        In the order given.
    settings : dict
        ``recipe_name``, ``recipe`` (:meth:`IdentificationSettings.to_dict`), ``recipe_key``
        (its sha256), ``Kc``, ``agreement_z``, ``significance_z``, ``dense_grid``,
        ``averaged`` (JSON-ready).
    """

    pilots: tuple[PilotIdentification, ...]
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def recipe(self) -> IdentificationSettings | None:
        """The recipe every pilot was identified with (``None`` if not recorded)."""
        record = self.settings.get("recipe")
        if record is None:
            return None
        return IdentificationSettings.from_dict(record, source="comparison settings")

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
        """``{"recipe", "recipe_key", "settings", "table", "pilots"}``, strict JSON (``None``
        for nan and inf); the top-level ``recipe`` lets
        :func:`~identification.recipe.load_recipe` read the file as a recipe."""
        return to_jsonable(
            {
                "recipe": self.settings.get("recipe"),
                "recipe_key": self.settings.get("recipe_key"),
                "settings": self.settings,
                "table": self.table(),
                "pilots": [p.to_json_dict() for p in self.pilots],
            }
        )

    def _markdown_intro(self, heads: str, n_pilots: int) -> list[str]:
        s = self.settings
        key = s.get("recipe_key") or ""
        return [
            "# Pilot comparison",
            "",
            f"Every pilot identified with the recipe `{s.get('recipe_name', 'n/a')}` (key "
            f"`{key[:12]}`, in compare.json): runs averaged in the time domain (Sec. III.D), "
            "FC (Sec. III) and MISO ARX (Sec. IV) at the same detected input frequencies, the "
            "ARX rate and structure chosen by the recipe for each pilot (below); the pilot "
            "model fitted to the ARX estimate at the input frequencies; crossovers of `Hpe Hc` "
            f"and `Hpx Hc` with `Hc = {_plant_text(s)}`.",
            "",
            f"| quantity | {heads} |",
            "|---|" + "---|" * n_pilots,
        ]

    def _markdown_quantities(self, rows: list[dict[str, Any]]) -> list[str]:
        lines: list[str] = []

        def add(title: str, cells: list[str]) -> None:
            lines.append(f"| {title} | " + " | ".join(cells) + " |")

        add("runs", [format_value(r["runs"]) for r in rows])
        add("RMS e [rad]", [format_value(r["rms_e_rad"]) for r in rows])
        add("RMS u [control unit]", [format_value(r["rms_u"]) for r in rows])
        add("ARX rate [Hz]", [format_value(r["arx_rate_hz"]) for r in rows])
        add(
            "ARX orders (na, nb_e, nb_x, nk_e, nk_x)",
            ["n/a" if r["arx_orders"] is None else str(tuple(r["arx_orders"])) for r in rows],
        )
        add("ARX model stable", [format_value(r["arx_stable"]) for r in rows])
        add(
            "VAF of the ARX model, Eq. (A3) [%]",
            [
                _arx_cell(p, format_value(r["vaf_arx_percent"]))
                for p, r in zip(self.pilots, rows, strict=True)
            ],
        )
        vaf_fit = [[format_value(r[f"vaf_fit_{k}_percent"]) for k in RESPONSES] for r in rows]
        add(
            "VAF of the fit, Hpe / Hpx [%]",
            [_arx_cell(p, " / ".join(v)) for p, v in zip(self.pilots, vaf_fit, strict=True)],
        )
        for resp in RESPONSES:
            for src, source_title in _SOURCE_TITLE.items():
                add(
                    f"{resp} Hc crossover, phase margin ({source_title})",
                    [
                        _crossover_cell(p, src, resp)
                        if src == "fc"
                        else _arx_cell(p, _crossover_cell(p, src, resp))
                        for p in self.pilots
                    ],
                )
        n_in = [None if p.arx is None else int(p.arx.omega.size) for p in self.pilots]
        cells = []
        for p, r, n in zip(self.pilots, rows, n_in, strict=True):
            parts = [
                f"{src.upper()} {_fraction(r[f'Hpx_significant_fraction_{src}'], n, False)}"
                for src in p.hpx_z
            ]
            if p.arx_stable is False:
                parts.append("ARX unstable")
            cells.append(
                format_value(r["Hpx_nonzero"]) + (f" ({', '.join(parts)})" if parts else "")
            )
        add(
            f"Hpx non-zero (\\|Hpx\\| > {SIGNIFICANCE_Z:g} std at >= half the frequencies, "
            "FC and ARX)",
            cells,
        )
        for resp in RESPONSES:
            add(
                f"FC and ARX agree within {AGREEMENT_Z:g} combined std, {resp}",
                [
                    _arx_cell(p, _fraction(r[f"agreement_{resp}"], n))
                    for p, r, n in zip(self.pilots, rows, n_in, strict=True)
                ],
            )
        add("status", [r["status"] for r in rows])
        return lines

    def _markdown_parameters(self, rows: list[dict[str, Any]], heads: str) -> list[str]:
        lines = [
            "",
            "## Pilot-model parameters fitted to the ARX estimate (+- CRLB std)",
            "",
            f"| parameter | {heads} |",
            "|---|" + "---|" * len(rows),
        ]
        for name in FIT_PARAMETER_NAMES:
            cells = []
            for p, r in zip(self.pilots, rows, strict=True):
                cell = f"{format_value(r[name])} +- {format_value(r[f'{name}_std'], 2)}"
                at = {} if p.fit is None else parameters_at_bounds(p.fit)
                if name in at:
                    cell += f" ({at[name]} bound)"
                cells.append(cell if r[name] is not None else _arx_cell(p, "n/a"))
            lines.append(
                f"| {name} [{PilotModelParameters.UNITS[name]}] | " + " | ".join(cells) + " |"
            )
        return lines

    def _markdown_notes(self) -> list[str]:
        notes = [
            f"- **{p.label}**: status: failed, reason: {p.reason}"
            for p in self.pilots
            if p.reason is not None
        ]
        notes += [f"- **{p.label}** (warning): {w}" for p in self.pilots for w in p.warnings]
        if not notes:
            return []
        return ["", "## Failures and warnings", "", *notes]

    def to_markdown(self) -> str:
        """The comparison as Markdown: quantities by pilot, the fitted parameters, notes."""
        rows = self.table()
        heads = " | ".join(r["pilot"].replace("|", "\\|") for r in rows)
        lines = self._markdown_intro(heads, len(rows))
        lines += self._markdown_quantities(rows)
        lines += self._markdown_parameters(rows, heads)
        lines += self._markdown_notes()
        return "\n".join(lines) + "\n"

    def bode(self, path: str | Path | None = None, *, confidence: float = 0.95) -> Figure:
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
        title = (
            f"ARX estimates (recipe {self.settings.get('recipe_name', 'n/a')}) over the input "
            f"band, bands: {confidence:.0%} confidence"
        )
        unstable = [p.label for p in self.pilots if p.arx_stable is False]
        missing = [
            p.label for p in self.pilots if p.arx_dense is None and p.arx_stable is not False
        ]
        if unstable:
            title += f"; ARX unstable for {', '.join(unstable)}"
        if missing:
            title += f"; no ARX estimate for {', '.join(missing)}"
        with warnings.catch_warnings():
            # Every pilot failed: an empty figure, whose legend has nothing to show.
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

        The directory (and its missing parents) is created here, when there is something to
        write; every file goes to a temporary name first and is then renamed. If a write
        fails, the files written by this call and the directories it created are removed.

        Parameters
        ----------
        out : path
            The output directory.

        Returns
        -------
        dict
            ``{"markdown" | "json" | "bode": path written}``.
        """
        out = Path(out)
        created = [d for d in (out, *out.parents) if not d.exists()]
        out.mkdir(parents=True, exist_ok=True)
        paths = {k: out / v for k, v in FILES.items()}
        written: list[Path] = []
        try:
            self.bode(paths["bode"])  # written atomically by bode_plot
            written.append(paths["bode"])
            atomic_write_text(paths["json"], dumps(self.to_json_dict()) + "\n")
            written.append(paths["json"])
            atomic_write_text(paths["markdown"], self.to_markdown())
            written.append(paths["markdown"])
        except BaseException:
            for p in written:
                p.unlink(missing_ok=True)
            for d in created:  # innermost first
                if d.is_dir() and not any(d.iterdir()):
                    d.rmdir()
            raise
        return paths
