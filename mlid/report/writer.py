"""The report of a study: ``table3.csv``/``.md``, ``anova.csv``, figures, ``report.md``,
and ``summary.json`` last.

The files are written into a staging folder and published together
(:func:`mlid.report.folder.staged_report`): ``summary.json`` -- with ``"complete": true``,
the report's own time and the sha256 of every other file -- comes last, and an interrupted
report leaves the previous one untouched or says it is incomplete
(:func:`mlid.report.folder.read_report` checks a folder).
"""

from __future__ import annotations

import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from identification.jsonio import dumps
from mlid.report import readings
from mlid.report.figures import report_figures
from mlid.report.folder import MANIFEST, file_digests, staged_report
from mlid.report.measures import (
    Sweep,
    at_bound_fraction,
    failed_runs,
    no_crossover_runs,
    std_agreement,
)
from mlid.report.tables import (
    COMPARED,
    PAPER_FACTOR,
    csv_text,
    paper_ratio_notes,
    parameter_table,
    parameter_tests,
    statistic_tests,
    table3_markdown,
)
from mlid.study import StudyResult

__all__ = ["write_report"]

#: Names of the ARX orders in ``StudyResult.arx_orders`` (Sec. IV.A).
ARX_ORDER_NAMES = ("na", "nb_e", "nb_x", "nk_e", "nk_x")


def write_report(
    result: StudyResult,
    out: str | Path,
    *,
    sweep: Sweep | None = None,
    started: float | None = None,
) -> dict[str, Any]:
    """Write table3.csv/.md, anova.csv, the figures, report.md and (last) summary.json.

    Parameters
    ----------
    result : StudyResult
        The study (:func:`mlid.study.run_study`).
    out : path
        Report directory (the study's own, usually); created if missing.
    sweep : sequence of (float, StudyResult), optional
        Studies over the remnant ratio, ascending, for Figs. 14-15.
    started : float, optional
        ``time.perf_counter()`` when the whole command started; ``summary.json``'s
        ``wall_seconds.total`` is measured from it after every other file is written.

    Returns
    -------
    dict
        The content of ``summary.json``.

    Raises
    ------
    OSError
        A file cannot be written (the folder keeps its previous report, untouched).
    """
    t0 = time.perf_counter()
    runs = result.runs
    with staged_report(out) as stage:
        # The figures are drawn in forked workers while this process writes the tables.
        figures = report_figures(runs, sweep, stage)
        try:
            rows = parameter_table(runs)
            (stage / "table3.csv").write_text(csv_text(rows))
            (stage / "table3.md").write_text("\n".join(table3_markdown(rows)) + "\n")
            tests = {"parameters": parameter_tests(runs), "statistics": statistic_tests(runs)}
            anova = tests["parameters"] + tests["statistics"]
            (stage / "anova.csv").write_text(csv_text(anova))
            agreement = std_agreement(runs)
            beyond = paper_ratio_notes(rows)
            differences = readings.paper_differences(result, rows)
            reading = _figure_readings(result, agreement, tests, sweep)
        except BaseException:
            figures.cancel()
            raise
        files = figures.wait()
        text = _report_text(result, rows, beyond, differences, reading, files)
        (stage / "report.md").write_text(text + _times_text(result))
        wall = {"chunks_and_setup": result.wall_seconds, "report": time.perf_counter() - t0}
        if started is not None:
            wall["total"] = time.perf_counter() - started
        notes = beyond + ([" ".join(differences)] if differences else [])
        summary = _summary(result, rows, notes, agreement, anova, files, wall)
        summary["files"] = file_digests(stage)
        (stage / MANIFEST).write_text(dumps(summary, indent=1))
    return summary


def _figure_readings(
    result: StudyResult,
    agreement: dict[str, Any],
    tests: dict[str, list[dict[str, Any]]],
    sweep: Sweep | None,
) -> dict[str, str]:
    """Ours and the paper's reading of every figure and of the ANOVA, by key."""
    runs = result.runs
    ours = {
        "fig8": readings.fig8_reading(runs),
        "fig9": readings.fig9_reading(runs, agreement),
        "fig10": readings.fig10_reading(runs),
        "fig11": readings.fig11_reading(runs),
        "fig12": readings.fig12_reading(runs),
        "fig13": readings.fig13_reading(runs, tests["statistics"]),
        "anova": readings.significance_reading(tests["parameters"] + tests["statistics"]),
    }
    if sweep:
        ours["fig14"] = readings.fig14_reading(sweep)
        ours["fig15"] = readings.fig15_reading(sweep)
    return {k: f"{v} {readings.PAPER_READINGS[k]}" for k, v in ours.items()}


def _report_text(
    result: StudyResult,
    rows: list[dict[str, Any]],
    beyond: list[str],
    differences: list[str],
    reading: dict[str, str],
    files: dict[str, str],
) -> str:
    """``report.md`` up to its times: settings, Table 3, figures, significance."""
    s = result.settings
    lines = [
        f"# Monte Carlo study of the seed paper, Sec. V ({result.runs.n_runs} runs)",
        "",
        f"Remnant ratio r = {s.remnant_ratio} (definition `{s.remnant_definition}`), seed "
        f"{s.seed}, ARX orders {_orders(result)} at {s.arx_rate} Hz (chosen by FPE, then held); "
        f"identification recipe `{s.identification_settings().name}` (key "
        f"`{s.identification_settings().key()[:12]}`, in summary.json).",
        "",
        "## Table 3: mean absolute error of the fitted parameters",
        "",
        *table3_markdown(rows),
        "",
        readings.table3_reading(rows, result.runs) + " " + readings.PAPER_READINGS["table3"],
    ]
    if beyond:
        lines += ["", f"Beyond a factor {PAPER_FACTOR:g} of the paper: " + "; ".join(beyond) + "."]
        lines += ["", " ".join(differences)]
    lines += ["", "## Figures", ""]
    for key, name in files.items():
        lines += [f"![{key}]({name})", "", f"*{key}*: {reading[key]}", ""]
    lines += ["## Significance (one-way ANOVA, FC vs ARX)", "", reading["anova"], "", ""]
    return "\n".join(lines)


def _times_text(result: StudyResult) -> str:
    return "\n".join(
        [
            "## Times",
            "",
            f"Study (chunks and setup): {result.wall_seconds:.1f} s wall. Stages [s]:",
            "",
            "```",
            dumps(result.stage_seconds, indent=1),
            "```",
            "",
            "The report's own time and the total are in `summary.json` (`wall_seconds`), "
            "measured after this file was written.",
            "",
        ]
    )


def _orders(result: StudyResult) -> dict[str, int]:
    return dict(zip(ARX_ORDER_NAMES, result.arx_orders, strict=True))


def _versions() -> dict[str, str]:
    """The versions of Python and of the packages the numbers depend on, as installed.

    From the packages' metadata: no import (``control`` alone took 0.25 s of a report).
    """
    from importlib.metadata import version

    packages = ("numpy", "scipy", "control", "gymnasium", "matplotlib")
    return {"python": platform.python_version(), **{p: version(p) for p in packages}}


def _summary(
    result: StudyResult,
    rows: list[dict[str, Any]],
    notes: list[str],
    agreement: dict[str, Any],
    anova: list[dict[str, Any]],
    files: dict[str, str],
    wall: dict[str, float],
) -> dict[str, Any]:
    runs, s = result.runs, result.settings
    a, b = COMPARED
    coh, on = runs.spectra.coherence(), runs.spectra.on_forcing()
    return {
        "settings": s.to_dict(),
        "arx_orders": _orders(result),
        "arx_rate_hz": s.arx_rate,
        "recipe": s.identification_settings().to_dict(),
        "recipe_key": s.identification_settings().key(),
        "seeds": {"study": s.seed, "chunk_i": "[seed, i]"},
        "runs": runs.n_runs,
        "resumed_chunks": result.resumed_chunks,
        "wall_seconds": wall,
        "stage_seconds": result.stage_seconds,
        "versions": _versions(),
        "table3": rows,
        "table3_direction_holds": all(r[f"{b}_mae"] < r[f"{a}_mae"] for r in rows),
        "table3_notes": notes,
        "fc_tau_vl_at_bound_fraction": at_bound_fraction(runs, "fc", "tau_vl"),
        "runs_failed": failed_runs(runs),
        "std_agreement": agreement,
        "coherence_mean": {k: float(np.mean(coh[k][on[k]])) for k in ("fd", "ft")},
        "no_crossover_runs": {
            f"{m}{'fit' if stage == 'fitted' else ''}_{r}": k
            for m, stage, r, k in no_crossover_runs(runs)
        },
        "fit_converged_fraction": {
            m: float(np.mean(mr.fit_converged)) for m, mr in runs.methods.items()
        },
        "anova": anova,
        "figures": files,
        "complete": True,
    }
