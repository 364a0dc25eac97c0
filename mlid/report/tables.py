"""Table 3 (mean absolute error of the fitted parameters) and the ANOVA of Sec. V.B.5.

Fits on a bound
---------------
A fit with a parameter on a bound of the fit (``MethodRuns.on_bound``) stopped where the
bound held it: that value is the bound's, and the others compensate for it (a ``tau_vl``
held at 20 s leaves ``Kv`` to carry the lead's gain), so none of its parameters is an
estimate of an interior least-squares minimum. Table 3's ``<method>_mae`` is therefore the
mean absolute error over the fits with **no** parameter on a bound (and no failed run);
``<method>_on_bound`` is the share of the method's fits whose parameter ends on a bound,
and ``<method>_mae_all_fits`` the mean over every fit, on a bound or not (the statistic of
earlier versions). The ANOVA of the parameters compares the same fits as the table.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.paper import PAPER_TABLE3
from identification.pilot_model import FIT_PARAMETER_NAMES
from mlid.study import DENSE_OMEGA, METHOD_LABELS, RESPONSES, STATISTICS, TRUE_THETA, StudySummary

__all__ = [
    "COMPARED",
    "PAPER_COLUMNS",
    "PAPER_FACTOR",
    "csv_text",
    "fits_off_bounds",
    "paper_ratio_notes",
    "parameter_errors",
    "parameter_table",
    "parameter_tests",
    "significance_tests",
    "statistic_tests",
    "table3_markdown",
    "true_loop_properties",
]

#: The methods of the paper's comparison: the conventional one first, the new one second.
COMPARED: tuple[str, str] = ("fc", "arx")

#: The methods of the columns of Table 3 of the seed paper (:data:`PAPER_TABLE3`), in order.
PAPER_COLUMNS: tuple[str, ...] = ("fc", "arx")

#: A study's MAE "agrees" with the paper's within this factor either way (the paper gives
#: neither its ARX orders nor its fit's bounds and starts, so closer agreement is not
#: expected).
PAPER_FACTOR = 2.0


def parameter_errors(
    runs: StudySummary, method: str, *, off_bounds: bool = False
) -> NDArray[np.float64]:
    """Absolute error of every run's fitted parameters, shape (runs, 7); NaN for failed runs.

    Parameters
    ----------
    runs : StudySummary
        The study's runs with their fitted parameters.
    method : str
        Whose fits: a key of ``runs.methods``.
    off_bounds : bool
        NaN also for the runs whose fit has a parameter on a bound (module notes).
    """
    mr = runs.methods[method]
    err = np.abs(mr.theta - TRUE_THETA)
    if off_bounds:
        err = np.where(mr.any_on_bound[:, None], np.nan, err)
    return err


def _nanmean(values: NDArray[np.float64]) -> float:
    """Mean of the finite values; NaN (no warning) when there is none."""
    finite = values[np.isfinite(values)]
    return float(np.mean(finite)) if finite.size else float("nan")


def fits_off_bounds(runs: StudySummary, method: str) -> int:
    """Number of ``method``'s fits with no parameter on a bound (failed runs not counted).

    Parameters
    ----------
    runs : StudySummary
        The study's runs.
    method : str
        A key of ``runs.methods``.
    """
    return int(np.sum(~runs.failed & ~runs.methods[method].any_on_bound))


def parameter_table(runs: StudySummary) -> list[dict[str, Any]]:
    """Table 3: per parameter the true value, each method's MAE and share on bounds.

    Parameters
    ----------
    runs : StudySummary
        The study's runs.

    Returns
    -------
    list of dict
        ``parameter``, ``true``; per method ``<method>_mae`` (the fits with no parameter
        on a bound), ``<method>_on_bound`` (share of its fits with this parameter on a
        bound, failed runs not counted) and ``<method>_mae_all_fits`` (every fit); then
        ``paper_<method>_mae`` per column of the paper's Table 3.
    """
    ok = ~runs.failed
    errors = {m: parameter_errors(runs, m, off_bounds=True) for m in runs.methods}
    every = {m: parameter_errors(runs, m) for m in runs.methods}
    rows = []
    for j, name in enumerate(FIT_PARAMETER_NAMES):
        row: dict[str, Any] = {"parameter": name, "true": float(TRUE_THETA[j])}
        for m in runs.methods:
            row[f"{m}_mae"] = _nanmean(errors[m][:, j])
        for m, mr in runs.methods.items():
            row[f"{m}_on_bound"] = float(np.mean(mr.on_bound[ok, j])) if ok.any() else np.nan
        for m in runs.methods:
            row[f"{m}_mae_all_fits"] = _nanmean(every[m][:, j])
        for m, value in zip(PAPER_COLUMNS, PAPER_TABLE3[name], strict=True):
            row[f"paper_{m}_mae"] = value
        rows.append(row)
    return rows


def _paper_ratios(row: dict[str, Any]) -> dict[str, float]:
    return {m: row[f"{m}_mae"] / row[f"paper_{m}_mae"] for m in PAPER_COLUMNS}


def _within_paper(row: dict[str, Any]) -> bool:
    return all(1 / PAPER_FACTOR <= v <= PAPER_FACTOR for v in _paper_ratios(row).values())


def table3_markdown(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Table 3 as Markdown lines: ours beside the paper's, and both comparisons per row.

    Parameters
    ----------
    rows : sequence of dict
        :func:`parameter_table`.
    """
    a, b = COMPARED
    la, lb = METHOD_LABELS[a], METHOD_LABELS[b]
    md = [
        f"| parameter | true | {la} MAE | {lb} MAE | {la} on bound | {lb} on bound "
        f"| {la} MAE, all fits | {lb} MAE, all fits | paper {la} | paper {lb} | {lb} < {la} "
        f"| within {PAPER_FACTOR:g}x of paper |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        md.append(
            f"| {r['parameter']} | {r['true']:.3g} | {r[f'{a}_mae']:.3g} | {r[f'{b}_mae']:.3g} | "
            f"{r[f'{a}_on_bound']:.1%} | {r[f'{b}_on_bound']:.1%} | "
            f"{r[f'{a}_mae_all_fits']:.3g} | {r[f'{b}_mae_all_fits']:.3g} | "
            f"{r[f'paper_{a}_mae']:.3g} | {r[f'paper_{b}_mae']:.3g} | "
            f"{'yes' if r[f'{b}_mae'] < r[f'{a}_mae'] else 'NO'} | "
            f"{'yes' if _within_paper(r) else 'NO'} |"
        )
    return md


def paper_ratio_notes(rows: Sequence[dict[str, Any]]) -> list[str]:
    """One note per parameter whose MAE is beyond :data:`PAPER_FACTOR` of the paper's.

    Parameters
    ----------
    rows : sequence of dict
        :func:`parameter_table`.
    """
    notes = []
    for r in rows:
        if not _within_paper(r):
            ratios = ", ".join(f"{METHOD_LABELS[m]} {v:.2f}x" for m, v in _paper_ratios(r).items())
            notes.append(f"{r['parameter']}: {ratios} the paper's MAE")
    return notes


def csv_text(rows: Sequence[dict[str, Any]]) -> str:
    """``rows`` as CSV (header from the first row's keys, ``\\n`` line ends).

    Parameters
    ----------
    rows : sequence of dict
        Rows with the same keys.
    """
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


# ----------------------------------------------------------------------------- ANOVA
def _anova(label: str, a: NDArray, b: NDArray) -> dict[str, Any]:
    """One-way ANOVA of the finite values of ``a`` (first method) and ``b`` (second)."""
    from scipy import stats

    first, second = COMPARED
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    res = stats.f_oneway(a, b)
    return {
        "measure": label,
        f"{first}_mean": float(np.mean(a)),
        f"{second}_mean": float(np.mean(b)),
        "F": float(res.statistic),
        "p": float(res.pvalue),
        f"{second}_lower": bool(np.mean(b) < np.mean(a)),
        "significant": bool(res.pvalue < 0.05),
    }


def parameter_tests(runs: StudySummary) -> list[dict[str, Any]]:
    """ANOVA of the absolute error of each run's fitted parameters, FC vs ARX (Sec. V.B.5).

    Over the fits of Table 3: those with no parameter on a bound (module notes).

    Parameters
    ----------
    runs : StudySummary
        The study's runs.
    """
    a, b = (parameter_errors(runs, m, off_bounds=True) for m in COMPARED)
    return [
        _anova(f"|error| {name}", a[:, j], b[:, j]) for j, name in enumerate(FIT_PARAMETER_NAMES)
    ]


def true_loop_properties() -> dict[str, dict[str, float]]:
    """Crossover frequency [rad/s] and phase margin [deg] of the true ``Hpe Hc``, ``Hpx Hc``.

    Keyed by response, then by :class:`~mlid.study.RunStatistics` field name.
    """
    from identification.fit import pilot_model_frf
    from identification.metrics import crossover
    from identification.pilot_model import hc_frf

    hc = hc_frf(DENSE_OMEGA)
    out = {}
    for resp, h in zip(RESPONSES, pilot_model_frf(TRUE_THETA, DENSE_OMEGA), strict=True):
        c = crossover(DENSE_OMEGA, h * hc)
        out[resp] = {"omega_c": float(c.omega_c), "phase_margin_deg": float(c.phase_margin_deg)}
    return out


def statistic_tests(runs: StudySummary) -> list[dict[str, Any]]:
    """ANOVA of each statistic of Fig. 13, FC vs ARX, for the identifications and fits.

    Statistics of Eq. (A1) as each run's value; crossover frequencies and phase margins as
    their absolute error against the true model's. Fits' rows are prefixed ``fit:``.

    Parameters
    ----------
    runs : StudySummary
        The study's runs.
    """
    truth = true_loop_properties()
    tests = []
    for stage, prefix in (("identified", ""), ("fitted", "fit: ")):
        first, second = (getattr(runs.methods[m], stage) for m in COMPARED)
        for stat in STATISTICS:
            for resp in RESPONSES:
                a, b = stat.of(first[resp]), stat.of(second[resp])
                if a is None or b is None:
                    continue
                label = stat.label.format(resp=resp)
                if stat.loop:
                    t = truth[resp][stat.name]
                    a, b, label = np.abs(a - t), np.abs(b - t), f"|error| {label}"
                tests.append(_anova(prefix + label, a, b))
    return tests


def significance_tests(runs: StudySummary) -> list[dict[str, Any]]:
    """All ANOVA rows: :func:`parameter_tests`, then :func:`statistic_tests`.

    Parameters
    ----------
    runs : StudySummary
        The study's runs.
    """
    return parameter_tests(runs) + statistic_tests(runs)
