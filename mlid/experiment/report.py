"""The files of an analysed experiment: Table 4, VAF, ANOVA, Figs. 16-17, summary.

Written into the experiment's folder (Nieuwenhuizen et al. (2008), Sec. VI.B):

* ``table4.csv`` -- one row per subject (and ``pooled``), condition, method, parameter: the
  fitted value, its CRLB (of the variance, as Table 4 prints it) and CRLB std, on-bound flag,
  the true value and ``z = (fit - true) / CRLB std`` where the truth is known; also
  ``std_full``, the std from the estimate's joint covariance (FC and ARX), and ``z_full`` in
  its units;
* ``table4.md`` -- the pooled Table 4 (FC, ARX, FC CRLB, ARX CRLB per condition);
* ``vaf.csv`` -- per cell the ARX VAF on the averaged data, per single trial (median, range)
  and the Box-Jenkins VAF on the first single trials;
* ``anova.csv`` -- the repeated-measures ANOVA per factor, method and parameter;
* ``fig16.png`` (FC and ARX of one subject in one condition, the truth where known) and
  ``fig17.png`` (the ARX-fitted pilot models of that subject per condition), drawn with
  :func:`identification.plotting.bode_plot` (no pyplot state);
* ``summary.json`` -- the figures above in one record, written last.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from identification.atomic import atomic_write_text
from identification.frf import FrequencyResponseEstimate
from identification.jsonio import dumps
from identification.pilot_model import FIT_PARAMETER_NAMES
from mlid.experiment.analysis import METHODS, ExperimentAnalysis
from mlid.experiment.statistics import RepeatedMeasuresResult

__all__ = ["table4_rows", "write_report"]


def table4_rows(result: ExperimentAnalysis) -> list[dict[str, Any]]:
    """The rows of ``table4.csv`` (per subject, then pooled)."""
    rows = []
    for c in result.cells:
        for m in METHODS:
            fit = c.fits[m]
            z = c.z_scores(m)
            z_full = c.z_scores(m, "full")
            std_full = c.arx_std_full if m == "arx" else c.fc_std_full
            for j, name in enumerate(FIT_PARAMETER_NAMES):
                rows.append(
                    {
                        "subject": c.subject,
                        "condition": c.condition,
                        "method": m,
                        "parameter": name,
                        "value": getattr(fit.parameters, name),
                        "crlb": fit.crlb[name],
                        "crlb_std": fit.crlb_std[name],
                        "on_bound": bool(fit.on_bound and fit.on_bound[name]),
                        "true": None if c.truth is None else getattr(c.truth, name),
                        "z": None if z is None else float(z[j]),
                        "std_full": std_full.get(name),
                        "z_full": None if z_full is None else float(z_full[j]),
                    }
                )
    for cond in result.protocol.conditions:
        for m in METHODS:
            pooled = result.pooled(cond.name, m)
            for name in FIT_PARAMETER_NAMES:
                rows.append(
                    {
                        "subject": "pooled",
                        "condition": cond.name,
                        "method": m,
                        "parameter": name,
                        "value": pooled["mean"][name],
                        "crlb": pooled["crlb"][name],
                        "crlb_std": float(np.sqrt(pooled["crlb"][name])),
                        "on_bound": None,
                        "true": None,
                        "z": None,
                        "std_full": None,
                        "z_full": None,
                    }
                )
    return rows


def _csv(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if v is None else (f"{v:.6g}" if isinstance(v, float) else v))
                    for k, v in r.items()})  # fmt: skip
    return buf.getvalue()


def _table4_md(result: ExperimentAnalysis) -> str:
    names = [c.name for c in result.protocol.conditions]
    head = ["parameter"]
    for n in names:
        head += [f"{n} FC", f"{n} ARX", f"{n} FC CRLB", f"{n} ARX CRLB"]
    lines = [
        f"# Table 4: pooled over {len(result.protocol.subjects)} subjects "
        "(mean; CRLB of the mean's variance, sum CRLB_i / n^2)",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    pooled = {(n, m): result.pooled(n, m) for n in names for m in METHODS}
    for p in FIT_PARAMETER_NAMES:
        cells = [p]
        for n in names:
            fc, arx = pooled[(n, "fc")], pooled[(n, "arx")]
            cells += [
                f"{fc['mean'][p]:.3g}",
                f"{arx['mean'][p]:.3g}",
                f"{fc['crlb'][p]:.3g}",
                f"{arx['crlb'][p]:.3g}",
            ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _vaf_rows(result: ExperimentAnalysis) -> list[dict[str, Any]]:
    rows = []
    for c in result.cells:
        bj = c.vaf_bj
        rows.append(
            {
                "subject": c.subject,
                "condition": c.condition,
                "arx_averaged": c.vaf_averaged,
                "arx_single_median": float(np.median(c.vaf_single)),
                "arx_single_min": float(np.min(c.vaf_single)),
                "arx_single_max": float(np.max(c.vaf_single)),
                "bj_trials": int(bj.size),
                "bj_median": float(np.nanmedian(bj)) if np.isfinite(bj).any() else None,
                "arx_same_trials_median": float(np.median(c.vaf_single[: bj.size]))
                if bj.size
                else None,
            }
        )
    return rows


def _anova_rows(result: ExperimentAnalysis) -> list[dict[str, Any]]:
    rows = []
    for factor, by_method in result.anova.items():
        levels = result.levels[factor]
        for m, by_param in by_method.items():
            for p, r in by_param.items():
                row: dict[str, Any] = {"factor": factor, "method": m, "parameter": p}
                if isinstance(r, RepeatedMeasuresResult):
                    row.update(
                        F=r.F,
                        df_effect=r.df_effect,
                        df_error=r.df_error,
                        p_value=r.p_value,
                        epsilon=r.epsilon,
                        means=" ".join(
                            f"{lv}={v:.4g}" for lv, v in zip(levels, r.level_means, strict=True)
                        ),
                        note="",
                    )
                else:
                    row.update(F=None, df_effect=None, df_error=None, p_value=None,
                               epsilon=None, means="", note=r)  # fmt: skip
                rows.append(row)
    return rows


def _dense(fit_params: Any, omega: np.ndarray, label: str) -> FrequencyResponseEstimate:
    return FrequencyResponseEstimate(
        omega=omega, Hpe=fit_params.Hpe(omega), Hpx=fit_params.Hpx(omega), method=label
    )


def figure16(result: ExperimentAnalysis, path: Path | None = None) -> Any:
    """FC and ARX of the protocol's figure cell (Fig. 16), the truth where known."""
    p = result.protocol
    c = result.cell(p.figure_subject, p.figure_condition)
    idn = c.identification
    assert idn.fc is not None and idn.arx is not None
    model = idn.arx.model
    wd = np.logspace(np.log10(idn.omega.min() * 0.8), np.log10(idn.omega.max() * 1.25), 200)
    Hpe, Hpx = (np.reshape(h, -1) for h in model.frf(wd))  # one (averaged) run
    std = {k: np.reshape(v, -1) for k, v in model.frf_std(wd).items()}
    arx = FrequencyResponseEstimate(omega=wd, Hpe=Hpe, Hpx=Hpx, method="arx", **std)
    return _bode(
        [idn.fc, arx],
        ["FC (averaged trials)", "ARX (averaged trials)"],
        c.truth,
        "true pilot model",
        path,
        f"Fig. 16: subject {c.subject}, condition {c.condition}; 95 % bands",
    )


def figure17(result: ExperimentAnalysis, path: Path | None = None) -> Any:
    """The ARX-fitted pilot models of the figure subject per condition (Fig. 17)."""
    p = result.protocol
    cells = [c for c in result.cells if c.subject == p.figure_subject]
    w = cells[0].identification.omega
    wd = np.logspace(np.log10(w.min() * 0.8), np.log10(w.max() * 1.25), 200)
    est = [_dense(c.fits["arx"].parameters, wd, "fit") for c in cells]
    return _bode(
        est,
        [f"{c.condition} (fit on ARX)" for c in cells],
        None,
        "",
        path,
        f"Fig. 17: fitted pilot models of subject {p.figure_subject}",
    )


def _bode(est: list, labels: list, model: Any, model_label: str, path: Any, title: str) -> Any:
    from identification.plotting import bode_plot

    return bode_plot(
        est, labels=labels, model=model, model_label=model_label, path=path, title=title
    )


def write_report(result: ExperimentAnalysis, out: str | Path) -> dict[str, Any]:
    """Write the files of the module notes into ``out``; returns the summary record."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "table4.csv", _csv(table4_rows(result)))
    atomic_write_text(out / "table4.md", _table4_md(result))
    atomic_write_text(out / "vaf.csv", _csv(_vaf_rows(result)))
    atomic_write_text(out / "anova.csv", _csv(_anova_rows(result)))
    figure16(result, out / "fig16.png")
    figure17(result, out / "fig17.png")
    crlb_ratio = {}
    for cond in result.protocol.conditions:
        fc, arx = result.pooled(cond.name, "fc"), result.pooled(cond.name, "arx")
        crlb_ratio[cond.name] = {n: arx["crlb"][n] / fc["crlb"][n] for n in FIT_PARAMETER_NAMES}
    summary = {
        "protocol": str(result.protocol.source),
        "name": result.protocol.name,
        "subjects": [s.name for s in result.protocol.subjects],
        "conditions": [c.name for c in result.protocol.conditions],
        "trials": result.protocol.trials,
        "recipe": result.protocol.recipe,
        "recipe_changes": result.protocol.recipe_changes,
        "vaf": result.vaf_summary(),
        "truth": result.truth_summary(),
        "crlb_arx_over_fc_pooled": crlb_ratio,
        "anova_test": "one-way repeated-measures ANOVA per factor (subject means over the other "
        "factors; Greenhouse-Geisser for > 2 levels); assumes independent subjects, normality "
        "across subjects, sphericity",
        "files": ["table4.csv", "table4.md", "vaf.csv", "anova.csv", "fig16.png", "fig17.png"],
    }
    atomic_write_text(out / "summary.json", dumps(summary))
    return summary
