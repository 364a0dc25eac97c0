"""The sentences of ``report.md`` that read a table or a figure, each computed from the runs.

Every count, direction and location in these sentences is computed from the study; nothing
is asserted that the data do not show. The seed paper's own findings are quoted beside them
as the paper's (:data:`PAPER_READINGS`, with section and figure), never as ours.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.fit import FitSettings
from identification.pilot_model import FIT_PARAMETER_NAMES
from mlid.report.measures import (
    SWEEP_STATISTICS,
    Sweep,
    bias_and_interval,
    interval_95,
    median_fit_frf,
    no_crossover_runs,
    std_over_runs,
    true_frf,
)
from mlid.report.tables import (
    COMPARED,
    PAPER_FACTOR,
    fits_off_bounds,
    paper_ratio_notes,
    true_loop_properties,
)
from mlid.study.results import (
    METHOD_LABELS,
    RESPONSES,
    RUN_STATUS,
    STATISTICS,
    StudyResult,
)
from mlid.study.settings import DENSE_OMEGA, TRUE_THETA
from mlid.study.summary import StudySummary

__all__ = [
    "PAPER_READINGS",
    "fig8_reading",
    "fig9_reading",
    "fig10_reading",
    "fig11_reading",
    "fig12_reading",
    "fig13_reading",
    "fig14_reading",
    "fig15_reading",
    "paper_differences",
    "significance_reading",
    "table3_reading",
]

#: What the seed paper reports, by table or figure (Sec. V.B), quoted as the paper's.
PAPER_READINGS: dict[str, str] = {
    "table3": "The paper reports (Sec. V.B.4, Table 3) the error of the parameters fitted to "
    "the ARX estimates as always lower than with FC.",
    "fig8": "The paper reports (Sec. V.B.1, Fig. 8) FC estimates at the 24 input frequencies "
    "only, less accurate for this condition, and ARX estimates that follow the analytical "
    "pilot model better; FC's standard deviations higher at lower frequencies, ARX's larger "
    "below and above the input frequencies.",
    "fig9": "The paper reports (Sec. V.B.2, Fig. 9) ARX standard deviations much lower than "
    "FC's, and analytic and sample standard deviations that coincide very well for ARX and "
    "slightly worse for FC.",
    "fig10": "The paper reports (Sec. V.B.3, Fig. 10) a mean bias mostly inside the 99 % "
    "interval, except for ARX at very high frequencies, above the highest input frequency.",
    "fig11": "The paper reports (Sec. V.B.4, Fig. 11) good fits from both methods.",
    "fig12": "The paper reports (Sec. V.B.4, Fig. 12) less variability of the parameters "
    "fitted to the ARX estimates.",
    "fig13": "The paper reports (Sec. V.B.5, Fig. 13) lower statistics for ARX throughout and "
    "crossover frequencies and phase margins estimated more accurately with ARX, and "
    "attributes FC's large phase-margin errors to interpolation between its input "
    "frequencies.",
    "anova": "The paper reports (Sec. V.B.5) ARX's better performance as significant "
    "(p < 0.05) for all parameters and measures.",
    "fig14": "The paper reports (Sec. V.B.6, Fig. 14) coherence close to 1 at all frequencies "
    "at the lowest remnant ratio, decreasing as the ratio increases.",
    "fig15": "The paper reports (Sec. V.B.6, Fig. 15) ARX best for both response functions, "
    "and FC's accuracy decreasing and variance increasing more rapidly with the remnant "
    "ratio.",
}


def _label(m: str) -> str:
    return METHOD_LABELS[m]


def _of(count: int | np.integer, total: int) -> str:
    return f"{int(count)} of {total}"


def _band(runs: StudySummary) -> NDArray[np.bool_]:
    """The dense grid's frequencies inside the input band (lowest to highest input)."""
    return (DENSE_OMEGA >= runs.omega.min()) & (DENSE_OMEGA <= runs.omega.max())


def _band_text(runs: StudySummary) -> str:
    return f"{runs.omega.min():.2g}-{runs.omega.max():.3g} rad/s"


# ---------------------------------------------------------------------------- Table 3
def table3_reading(rows: Sequence[dict[str, Any]], runs: StudySummary | None = None) -> str:
    """Table 3 read: where the second method of :data:`COMPARED` has the lower MAE, which
    fits end on bounds, and (given the runs) how many fits the MAE counts.

    Parameters
    ----------
    rows : sequence of dict
        :func:`mlid.report.tables.parameter_table`.
    runs : StudySummary, optional
        The study's runs: adds the number of fits off bounds and of failed runs.
    """
    a, b = COMPARED
    not_lower = [r["parameter"] for r in rows if not r[f"{b}_mae"] < r[f"{a}_mae"]]
    text = (
        f"{_label(b)}'s mean absolute error (fits with no parameter on a bound) is below "
        f"{_label(a)}'s for {_of(len(rows) - len(not_lower), len(rows))} parameters"
    )
    text += f" (not for {', '.join(not_lower)})." if not_lower else "."
    all_lower = sum(r[f"{b}_mae_all_fits"] < r[f"{a}_mae_all_fits"] for r in rows)
    text += f" Over all fits, bounds included: {_of(all_lower, len(rows))}."
    shares = [
        f"{_label(m)} {r['parameter']} {r[f'{m}_on_bound']:.1%}"
        for m in COMPARED
        for r in rows
        if r[f"{m}_on_bound"] > 0
    ]
    text += (
        f" Fits with a parameter on a bound of the fit: {', '.join(shares)}."
        if shares
        else " No fitted parameter ends on a bound of the fit."
    )
    if runs is not None:
        text += " " + _counted_text(runs)
    return text


def _counted_text(runs: StudySummary) -> str:
    """How many fits the MAE counts per method, and the failed runs by reason."""
    counted = ", ".join(
        f"{_label(m)} {_of(fits_off_bounds(runs, m), runs.n_runs)}" for m in COMPARED
    )
    text = f"The MAE counts the fits with no parameter on a bound: {counted} runs."
    failed = runs.failed_by_reason()
    if failed:
        reasons = ", ".join(f"{reason} {n}" for reason, n in failed.items())
        text += (
            f" {_of(int(runs.failed.sum()), runs.n_runs)} runs failed and are left out of "
            f"every figure ({reasons}; see summary.json)."
        )
    return text


def paper_differences(result: StudyResult, rows: Sequence[dict[str, Any]]) -> list[str]:
    """Where our Table 3 is beyond a factor 2 of the paper's: what differs, and what we see.

    Parameters
    ----------
    result : StudyResult
        The study.
    rows : sequence of dict
        :func:`mlid.report.tables.parameter_table`.

    Returns
    -------
    list of str
        Empty when every MAE is within the factor of the paper's.
    """
    if not paper_ratio_notes(rows):
        return []
    s = result.settings
    fit = FitSettings()
    start = "the periodic steady state" if s.steady_state else "rest (8.08 s run-in)"
    out = [
        "The paper gives neither its ARX orders and sample rate nor its fit's bounds and "
        f"start values. Here ARX is resampled to {s.arx_rate:g} Hz with orders "
        f"{list(result.arx_orders)} (chosen by FPE pooled over the first "
        f"{s.order_selection_runs} runs, then held; Sec. IV.D), the runs start in {start}, "
        f"and every fit refines the {fit.n_refine} best starts of a grid search."
    ]
    lower, higher = [], []
    for r in rows:
        for m in COMPARED:
            ratio = r[f"{m}_mae"] / r[f"paper_{m}_mae"]
            entry = f"{_label(m)} {r['parameter']} ({ratio:.2f}x)"
            if ratio < 1 / PAPER_FACTOR:
                lower.append(entry)
            elif ratio > PAPER_FACTOR:
                higher.append(entry)
    for words, entries in (("lower", lower), ("higher", higher)):
        if entries:
            out.append(
                f"More than {PAPER_FACTOR:g}x {words} than the paper's: {', '.join(entries)}."
            )
    out += _bound_sentences(result.runs, rows) + _low_snr_sentences(result.runs)
    return out


def _bound_sentences(runs: StudySummary, rows: Sequence[dict[str, Any]]) -> list[str]:
    """The share of fits with a parameter on a bound, and the MAE with them counted."""
    ok = ~runs.failed
    share = {m: float(np.mean(runs.methods[m].any_on_bound[ok])) for m in COMPARED}
    if not any(share.values()):
        return []
    counted = [
        f"{_label(m)} {r['parameter']} {r[f'{m}_mae_all_fits']:.3g} "
        f"({r[f'{m}_mae_all_fits'] / r[f'paper_{m}_mae']:.2f}x the paper's)"
        for m in COMPARED
        for r in rows
        if r[f"{m}_on_bound"] > 0
    ]
    shares = ", ".join(f"{_label(m)} {v:.1%}" for m, v in share.items())
    return [
        f"Table 3 leaves out every fit with a parameter on a bound of the fit ({shares} of the "
        "fits; the paper does not say whether its MAE does). Counting every fit, the MAE of "
        f"the parameters that end on a bound is {', '.join(counted)}."
    ]


def _low_snr_sentences(runs: StudySummary) -> list[str]:
    """Input frequencies where a method's mean ``|H|`` is below its mean analytic std."""
    out = []
    for m in COMPARED:
        for resp in RESPONSES:
            analytic, _ = std_over_runs(runs, m, resp)
            mag = runs.methods[m].moments[resp].mean_mag
            low = runs.omega[mag < analytic]
            if low.size:
                out.append(
                    f"{_label(m)}'s mean |{resp}| is below its mean analytic standard deviation "
                    f"at {_of(low.size, runs.omega.size)} input frequencies, the highest of "
                    f"them {low.max():.2g} rad/s."
                )
    return out


# ---------------------------------------------------------------------------- figures
def fig8_reading(runs: StudySummary) -> str:
    """Fig. 8: which method is closer to the model in the first run, and where bars peak.

    Parameters
    ----------
    runs : StudySummary
        The study's runs (``first_run_arx`` set).
    """
    if runs.failed[0]:
        return (
            f"The first run failed ({RUN_STATUS[int(runs.status[0])]}: {runs.failures[0]}): "
            "Fig. 8 has no estimate of it to show."
        )
    a, b = COMPARED
    first = {m: runs.methods[m].first_run for m in COMPARED}
    true = true_frf(runs.omega)
    n = runs.omega.size
    closer, peak = [], []
    for resp in RESPONSES:
        err = {m: np.abs(getattr(first[m], resp) - true[resp]) for m in COMPARED}
        closer.append(f"{_of(np.sum(err[b] < err[a]), n)} input frequencies for {resp}")
        rel = getattr(first[a], f"std_mag_{resp}") / np.abs(getattr(first[a], resp))
        peak.append(f"{runs.omega[np.argmax(rel)]:.2g} rad/s for {resp}")
    text = (
        f"First run: {_label(a)} at the {n} input frequencies, {_label(b)} on {DENSE_OMEGA.size} "
        f"frequencies from {DENSE_OMEGA[0]:.2g} to {DENSE_OMEGA[-1]:.3g} rad/s. {_label(b)} is "
        f"closer to the pilot model than {_label(a)} at {' and '.join(closer)}. "
        f"{_label(a)}'s relative standard deviation (std |H| / |H|) is largest at "
        f"{' and '.join(peak)}."
    )
    dense = runs.first_run_arx
    if dense is not None and dense.std_mag_Hpe is not None:
        band = _band(runs)
        parts = []
        for resp in RESPONSES:
            rel = getattr(dense, f"std_mag_{resp}") / np.abs(getattr(dense, resp))
            parts.append(
                f"{np.mean(rel[band]):.2g} inside, {np.mean(rel[~band]):.2g} outside for {resp}"
            )
        text += (
            f" {_label(dense.method)}'s mean relative standard deviation inside the input band "
            f"({_band_text(runs)}) against outside it: {'; '.join(parts)}."
        )
    return text


def fig9_reading(runs: StudySummary, agreement: dict[str, dict[str, Any]]) -> str:
    """Fig. 9: analytic over sample std per method, and which method's std is lower where.

    Parameters
    ----------
    runs : StudySummary
        The study's runs.
    agreement : dict
        :func:`mlid.report.measures.std_agreement`.
    """
    ranges = []
    for m in runs.methods:
        spans = [
            f"{resp} {agreement[f'{m}_{resp}']['analytic_over_sample_min']:.2f}-"
            f"{agreement[f'{m}_{resp}']['analytic_over_sample_max']:.2f}"
            for resp in RESPONSES
        ]
        ranges.append(f"{_label(m)} {', '.join(spans)}")
    a, b = COMPARED
    lower = []
    for resp in RESPONSES:
        std = {m: std_over_runs(runs, m, resp)[0] for m in COMPARED}
        lower.append(
            f"{_of(np.sum(std[b] < std[a]), runs.omega.size)} input frequencies for {resp}"
        )
    return (
        "Analytic std (lines) against the spread over runs (dots), analytic/sample: "
        f"{'; '.join(ranges)}. {_label(b)}'s mean analytic std is below {_label(a)}'s at "
        f"{' and '.join(lower)}."
    )


def fig10_reading(runs: StudySummary) -> str:
    """Fig. 10: how often the mean bias lies inside the 99 % interval, and the worst point.

    Parameters
    ----------
    runs : StudySummary
        At least two runs (the interval is the sample std's).
    """
    parts = []
    for m in runs.methods:
        inside, worst = 0, (-1.0, 0.0, "")
        for resp in RESPONSES:
            bias, half = bias_and_interval(runs, m, resp)
            ratio = np.abs(bias) / half
            inside += int(np.sum(ratio <= 1))
            k = int(np.argmax(ratio))
            worst = max(worst, (float(ratio[k]), float(runs.omega[k]), resp))
        parts.append(
            f"{_label(m)} {_of(inside, len(RESPONSES) * runs.omega.size)} (largest |bias| "
            f"{worst[0]:.2f} of the half-width, {worst[2]} at {worst[1]:.2g} rad/s)"
        )
    return (
        "The mean bias of |H| lies inside the 99 % interval at "
        f"{'; '.join(parts)} of the input-frequency points of Hpe and Hpx."
    )


def fig11_reading(runs: StudySummary) -> str:
    """Fig. 11: largest magnitude and phase errors of the median-parameter fits in band.

    Parameters
    ----------
    runs : StudySummary
        The study's runs with their fitted parameters.
    """
    band = _band(runs)
    true = true_frf(DENSE_OMEGA[band])
    mag_err: dict[str, dict[str, float]] = {}
    parts = []
    for m in runs.methods:
        fit = median_fit_frf(runs, m, DENSE_OMEGA[band])
        mag_err[m] = {r: float(np.max(np.abs(np.abs(fit[r] / true[r]) - 1))) for r in RESPONSES}
        ph = {r: float(np.max(np.abs(np.degrees(np.angle(fit[r] / true[r]))))) for r in RESPONSES}
        parts.append(
            f"{_label(m)} "
            + ", ".join(f"{r} {mag_err[m][r]:.1%} and {ph[r]:.1f} deg" for r in RESPONSES)
        )
    a, b = COMPARED
    closer = sum(mag_err[b][r] < mag_err[a][r] for r in RESPONSES)
    return (
        f"With the median fitted parameters, the largest magnitude error relative to the true "
        f"|H| and the largest phase error over the input band ({_band_text(runs)}): "
        f"{'; '.join(parts)}. {_label(b)}'s fit is the closer in magnitude for "
        f"{_of(closer, len(RESPONSES))} response functions."
    )


def fig12_reading(runs: StudySummary) -> str:
    """Fig. 12: for how many parameters one method's interval is narrower, mean closer.

    Parameters
    ----------
    runs : StudySummary
        Runs with fitted parameters (NaN-free runs count; intervals are 2.5-97.5 %).
    """
    b = COMPARED[1]
    narrower = closer = 0
    for j in range(len(FIT_PARAMETER_NAMES)):
        (mean_a, lo_a, hi_a), (mean_b, lo_b, hi_b) = (
            interval_95(runs.methods[m].theta[:, j]) for m in COMPARED
        )
        narrower += hi_b - lo_b < hi_a - lo_a
        closer += abs(mean_b - TRUE_THETA[j]) < abs(mean_a - TRUE_THETA[j])
    n = len(FIT_PARAMETER_NAMES)
    return (
        f"{_label(b)}'s 95 % interval is the narrower for {_of(narrower, n)} parameters, and "
        f"{_label(b)}'s mean the closer to the true value for {_of(closer, n)}."
    )


def fig13_reading(runs: StudySummary, statistic_tests: Sequence[dict[str, Any]]) -> str:
    """Fig. 13: how many statistics are lower for ARX, and the open-loop errors.

    Parameters
    ----------
    runs : StudySummary
        The study's runs (crossovers and phase margins per run).
    statistic_tests : sequence of dict
        :func:`mlid.report.tables.statistic_tests`.
    """
    b = COMPARED[1]
    n = len(statistic_tests)
    not_lower = [t["measure"] for t in statistic_tests if not t[f"{b}_lower"]]
    text = (
        f"{_label(b)}'s mean is the lower for {_of(n - len(not_lower), n)} of these measures "
        "(identifications and fits; see anova.csv)"
        + (f"; not for {', '.join(not_lower)}." if not_lower else ".")
    )
    truth = true_loop_properties()
    for stat in (s for s in STATISTICS if s.loop):
        errs = []
        for m in COMPARED:
            vals = [
                np.nanmean(np.abs(stat.of(runs.methods[m].identified[r]) - truth[r][stat.name]))
                for r in RESPONSES
            ]
            errs.append(
                f"{_label(m)} "
                + ", ".join(f"{r} {v:.3g}" for r, v in zip(RESPONSES, vals, strict=True))
            )
        label = stat.label.format(resp="H")
        text += f" Mean absolute error of the identifications' {label}: {'; '.join(errs)}."
    missing = [
        f"{_label(m)}{' fit' if stage == 'fitted' else ''} {r} {_of(k, runs.n_runs)}"
        for m, stage, r, k in no_crossover_runs(runs)
        if k
    ]
    if missing:
        text += f" Runs without a crossover in the band (left out): {', '.join(missing)}."
    return text


def significance_reading(tests: Sequence[dict[str, Any]]) -> str:
    """The ANOVA: how many measures are significantly lower for ARX, and which are not.

    Parameters
    ----------
    tests : sequence of dict
        :func:`mlid.report.tables.significance_tests`.
    """
    b = COMPARED[1]
    sig = [t for t in tests if t["significant"] and t[f"{b}_lower"]]
    rest = [t["measure"] for t in tests if not (t["significant"] and t[f"{b}_lower"])]
    text = (
        f"{_of(len(sig), len(tests))} measures are significantly lower for {_label(b)} "
        "(p < 0.05); see `anova.csv`."
    )
    return text + (f" Not significantly lower: {', '.join(rest)}." if rest else "")


def fig14_reading(sweep: Sweep) -> str:
    """Fig. 14: the mean coherence at the lowest and highest remnant ratio, and its trend.

    Parameters
    ----------
    sweep : sequence of (float, StudyResult)
        Remnant ratio and study, ascending ratio.
    """
    parts = []
    for key in ("fd", "ft"):
        means, lowest = [], []
        for _, res in sweep:
            coh, on = res.runs.spectra.coherence(), res.runs.spectra.on_forcing()
            means.append(float(np.mean(coh[key][on[key]])))
            lowest.append(float(np.min(coh[key][on[key]])))
        trend = (
            "falling at every step" if np.all(np.diff(means) < 0) else "not falling at every step"
        )
        parts.append(
            f"{key} -> u: mean {means[0]:.3f} (lowest {lowest[0]:.3f}) at r = {sweep[0][0]:g}, "
            f"{means[-1]:.3f} (lowest {lowest[-1]:.3f}) at r = {sweep[-1][0]:g}, {trend}"
        )
    return "Coherence at the forcing functions' own frequencies: " + "; ".join(parts) + "."


def fig15_reading(sweep: Sweep) -> str:
    """Fig. 15: the statistics' growth over the sweep, and where ARX is the lower.

    Parameters
    ----------
    sweep : sequence of (float, StudyResult)
        Remnant ratio and study, ascending ratio.
    """
    a, b = COMPARED
    parts, lower, faster, total = [], 0, 0, 0
    for stat, resp in SWEEP_STATISTICS:
        means = {
            m: [
                float(np.nanmean(stat.of(res.runs.methods[m].identified[resp]))) for _, res in sweep
            ]
            for m in COMPARED
        }
        name = stat.label.format(resp=resp)
        parts += [f"{_label(m)} {name} {means[m][0]:.3g} -> {means[m][-1]:.3g}" for m in COMPARED]
        lower += sum(y < x for x, y in zip(means[a], means[b], strict=True))
        total += len(sweep)
        faster += means[a][-1] / means[a][0] > means[b][-1] / means[b][0]
    return (
        "; ".join(parts)
        + f" from r = {sweep[0][0]:g} to r = {sweep[-1][0]:g}. {_label(b)}'s mean is the lower "
        f"in {_of(lower, total)} (statistic, remnant ratio) pairs; {_label(a)}'s grows by the "
        f"larger factor for {_of(faster, len(SWEEP_STATISTICS))} statistics."
    )
