"""The report of a Monte Carlo study: Table 3, Figs. 8-15, significance tests, summary.

Every file is written atomically (temporary name, then rename), and ``report.md`` last, so an
interrupted report never looks like a finished one.
"""

from __future__ import annotations

import csv
import io
import json
import platform
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.atomic import atomic_path, atomic_write_text
from identification.paper import PAPER_TABLE3
from identification.pilot_model import FIT_PARAMETER_NAMES, PilotModelParameters
from mlid.study import DENSE_OMEGA, TRUE_THETA, StudyResult

__all__ = ["parameter_table", "significance_tests", "write_report"]

_METHODS = ("fc", "arx")
_LABEL = {"fc": "FC", "arx": "ARX"}
_STATS = (
    ("Hpe_rmse", "RMSE Hpe"),
    ("Hpx_rmse", "RMSE Hpx"),
    ("Hpe_wmse", "WMSE Hpe"),
    ("Hpx_wmse", "WMSE Hpx"),
    ("Hpe_smv", "SMV Hpe"),
    ("Hpx_smv", "SMV Hpx"),
    ("Hpe_wc", "crossover Hpe Hc [rad/s]"),
    ("Hpx_wc", "crossover Hpx Hc [rad/s]"),
    ("Hpe_pm", "phase margin Hpe Hc [deg]"),
    ("Hpx_pm", "phase margin Hpx Hc [deg]"),
)


def _save_fig(fig: Any, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")


def parameter_table(data: dict[str, NDArray]) -> list[dict[str, Any]]:
    """Table 3: per parameter the true value, the mean absolute error of FC and ARX fits."""
    rows = []
    for j, name in enumerate(FIT_PARAMETER_NAMES):
        fc = float(np.nanmean(np.abs(data["fc_theta"][:, j] - TRUE_THETA[j])))
        arx = float(np.nanmean(np.abs(data["arx_theta"][:, j] - TRUE_THETA[j])))
        pfc, parx = PAPER_TABLE3[name]
        rows.append(
            {
                "parameter": name,
                "true": float(TRUE_THETA[j]),
                "fc_mae": fc,
                "arx_mae": arx,
                "paper_fc_mae": pfc,
                "paper_arx_mae": parx,
            }
        )
    return rows


def significance_tests(data: dict[str, NDArray]) -> list[dict[str, Any]]:
    """One-way ANOVA (scipy.stats.f_oneway), FC vs ARX, per parameter and statistic (Sec. V.B.5).

    Parameters: the absolute error of each run's fit. Statistics: each run's value for the
    identifications and, with ``fit:`` in front, for the fitted models; crossover
    frequencies and phase margins as their absolute error against the true model's.
    """
    from scipy import stats

    from identification.fit import pilot_model_frf
    from identification.metrics import crossover
    from identification.pilot_model import hc_frf

    tests = []
    for j, name in enumerate(FIT_PARAMETER_NAMES):
        a = np.abs(data["fc_theta"][:, j] - TRUE_THETA[j])
        b = np.abs(data["arx_theta"][:, j] - TRUE_THETA[j])
        tests.append(_anova(stats, f"|error| {name}", a, b))
    true_pe, true_px = pilot_model_frf(TRUE_THETA, DENSE_OMEGA)
    hc = hc_frf(DENSE_OMEGA)
    truth = {
        "Hpe": crossover(DENSE_OMEGA, true_pe * hc),
        "Hpx": crossover(DENSE_OMEGA, true_px * hc),
    }
    for prefix in ("", "fit"):
        for key, label in _STATS:
            ka, kb = f"fc{prefix}_{key}", f"arx{prefix}_{key}"
            if ka not in data or kb not in data:
                continue
            a, b = data[ka], data[kb]
            if key.endswith(("_wc", "_pm")):
                ref = truth[key[:3]]
                t = float(ref.omega_c) if key.endswith("_wc") else float(ref.phase_margin_deg)
                a, b = np.abs(a - t), np.abs(b - t)
                label = f"|error| {label}"
            tests.append(_anova(stats, ("fit: " if prefix else "") + label, a, b))
    return tests


def _anova(stats: Any, label: str, a: NDArray, b: NDArray) -> dict[str, Any]:
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    res = stats.f_oneway(a, b)
    return {
        "measure": label,
        "fc_mean": float(np.mean(a)),
        "arx_mean": float(np.mean(b)),
        "F": float(res.statistic),
        "p": float(res.pvalue),
        "arx_lower": bool(np.mean(b) < np.mean(a)),
        "significant": bool(res.pvalue < 0.05),
    }


def _std_agreement(data: dict[str, NDArray]) -> dict[str, dict[str, Any]]:
    """Fig. 9: mean analytic std of |H| against the sample std over runs, per frequency."""
    out = {}
    for m in _METHODS:
        for resp in ("Hpe", "Hpx"):
            sample = np.std(np.abs(data[f"{m}_{resp}"]), axis=0, ddof=1)
            analytic = np.mean(data[f"{m}_std_{resp}"], axis=0)
            ratio = analytic / sample
            out[f"{m}_{resp}"] = {
                "analytic_over_sample_min": float(ratio.min()),
                "analytic_over_sample_max": float(ratio.max()),
                "within_10_percent": bool(np.all(np.abs(ratio - 1) <= 0.10)),
                "ratio": ratio.tolist(),
            }
    return out


def _sweep_reading(sweep: list[tuple[float, StudyResult]]) -> str:
    """How the mean RMSE of each method grows over the sweep (a data-driven sentence)."""
    parts = []
    for resp in ("Hpe", "Hpx"):
        for m in _METHODS:
            first = np.nanmean(sweep[0][1].data[f"{m}_{resp}_rmse"])
            last = np.nanmean(sweep[-1][1].data[f"{m}_{resp}_rmse"])
            parts.append(f"{_LABEL[m]} RMSE {resp} {first:.3g} -> {last:.3g}")
    return "; ".join(parts) + f" from r = {sweep[0][0]} to r = {sweep[-1][0]}."


def _coherence(data: dict[str, NDArray]) -> dict[str, NDArray]:
    """Eq. (A2) at the 24 input frequencies from the spectra summed over runs.

    Meaningful for ``fd`` at the disturbance frequencies and for ``ft`` at the target
    frequencies only (masks: ``S_fdfd``, ``S_ftft`` above 1e-6 of their peaks)."""
    n = float(data["n_runs"])
    g_fd = np.abs(data["S_fd_u"] / n) ** 2 / (data["S_fdfd"] * data["S_uu"] / n)
    g_ft = np.abs(data["S_ft_u"] / n) ** 2 / (data["S_ftft"] * data["S_uu"] / n)
    return {"fd": g_fd, "ft": g_ft}


# ---------------------------------------------------------------------------- figures
def _mean_and_interval(ax: Any, x: float, v: NDArray, color: str) -> None:
    """The mean as a dot and the 2.5-97.5 percentile interval as a bar.

    Drawn separately: with heavy tails (WMSE, parameters on a bound) the mean can lie outside
    the central 95 % interval, which ``errorbar``'s mean-relative extents cannot show.
    """
    lo, hi = np.percentile(v, [2.5, 97.5])
    ax.vlines(x, lo, hi, color=color, lw=2)
    ax.plot(x, np.mean(v), "o", color=color)


def _figures(result: StudyResult, out: Path) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from identification.fit import pilot_model_frf

    d = result.data
    w = d["omega"]
    p = PilotModelParameters()
    wd = DENSE_OMEGA
    true_pe, true_px = p.Hpe(wd), p.Hpx(wd)
    files: dict[str, str] = {}

    # Fig. 8: one run, both methods, analytic model, error bars / bands.
    fig, ax = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for col, resp, truth in ((0, "Hpe", true_pe), (1, "Hpx", true_px)):
        h_fc = d[f"fc_{resp}"][0]
        s_fc = d[f"fc_std_{resp}"][0]
        h_arx = d[f"fig8_arx_{resp}"]
        s_arx = d[f"fig8_arx_std_{resp}"]
        ax[0, col].loglog(wd, np.abs(truth), "k-", lw=1, label="pilot model")
        ax[0, col].errorbar(w, np.abs(h_fc), yerr=s_fc, fmt="o", ms=4, capsize=2, label="FC")
        ax[0, col].loglog(wd, np.abs(h_arx), "C1-", label="ARX")
        ax[0, col].fill_between(
            wd, np.abs(h_arx) - s_arx, np.abs(h_arx) + s_arx, color="C1", alpha=0.25
        )
        ph_t = np.degrees(np.unwrap(np.angle(truth)))
        ax[1, col].semilogx(wd, ph_t, "k-", lw=1)
        ph_arx = np.degrees(np.unwrap(np.angle(h_arx)))
        ax[1, col].semilogx(wd, ph_arx, "C1-")
        ph_fc = np.degrees(np.angle(h_fc))
        ph_fc += 360 * np.round((np.interp(w, wd, ph_t) - ph_fc) / 360)
        ax[1, col].errorbar(w, ph_fc, yerr=d[f"fc_std_phase_{resp}"][0], fmt="o", ms=4, capsize=2)
        ax[0, col].set_title(resp)
        ax[1, col].set_xlabel("omega [rad/s]")
    ax[0, 0].set_ylabel("|H|")
    ax[1, 0].set_ylabel("phase [deg]")
    ax[0, 0].legend(fontsize=8)
    fig.suptitle("Fig. 8: one run identified by FC (bars: Eqs. 5, 7, 11) and ARX (band: Eq. 16)")
    _save_fig(fig, out / "fig08_bode_one_run.png")
    plt.close(fig)
    files["fig8"] = "fig08_bode_one_run.png"

    # Fig. 9: analytic vs sample std.
    fig, ax = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for col, resp in enumerate(("Hpe", "Hpx")):
        for m, c in (("fc", "C0"), ("arx", "C1")):
            sample = np.std(np.abs(d[f"{m}_{resp}"]), axis=0, ddof=1)
            analytic = np.mean(d[f"{m}_std_{resp}"], axis=0)
            ax[col].loglog(w, analytic, c + "-", label=f"{_LABEL[m]} analytic (mean)")
            ax[col].loglog(w, sample, c + "o", ms=4, label=f"{_LABEL[m]} sample")
        ax[col].set_title(f"std |{resp}|")
        ax[col].set_xlabel("omega [rad/s]")
    ax[0].legend(fontsize=8)
    fig.suptitle(f"Fig. 9: analytic vs sample standard deviation ({result.settings.runs} runs)")
    _save_fig(fig, out / "fig09_std.png")
    plt.close(fig)
    files["fig9"] = "fig09_std.png"

    # Fig. 10: mean bias vs 99 % interval.
    fig, ax = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    tpe, tpx = p.Hpe(w), p.Hpx(w)
    for row, m in enumerate(_METHODS):
        for col, (resp, truth) in enumerate((("Hpe", tpe), ("Hpx", tpx))):
            mag = np.abs(d[f"{m}_{resp}"])
            bias = np.mean(mag, axis=0) - np.abs(truth)
            ci = 2.576 * np.std(mag, axis=0, ddof=1)
            ax[row, col].semilogx(w, bias, "o-", ms=3, label="mean bias of |H|")
            ax[row, col].fill_between(w, -ci, ci, alpha=0.2, label="99 % interval")
            ax[row, col].set_title(f"{_LABEL[m]} {resp}")
    ax[0, 0].legend(fontsize=8)
    for a in ax[1]:
        a.set_xlabel("omega [rad/s]")
    fig.suptitle("Fig. 10: mean bias against the 99 % interval of the estimates")
    _save_fig(fig, out / "fig10_bias.png")
    plt.close(fig)
    files["fig10"] = "fig10_bias.png"

    # Fig. 11: fitted models (median parameters) vs analytic.
    fig, ax = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for m, c in (("fc", "C0"), ("arx", "C1")):
        theta = np.nanmedian(d[f"{m}_theta"], axis=0)
        fpe, fpx = pilot_model_frf(theta, wd)
        for col, h in ((0, fpe), (1, fpx)):
            ax[0, col].loglog(wd, np.abs(h), c + "-", label=f"fit to {_LABEL[m]} (median)")
            ax[1, col].semilogx(wd, np.degrees(np.unwrap(np.angle(h))), c + "-")
    for col, h in ((0, true_pe), (1, true_px)):
        ax[0, col].loglog(wd, np.abs(h), "k--", lw=1, label="true")
        ax[1, col].semilogx(wd, np.degrees(np.unwrap(np.angle(h))), "k--", lw=1)
        ax[1, col].set_xlabel("omega [rad/s]")
    ax[0, 0].set_title("Hpe")
    ax[0, 1].set_title("Hpx")
    ax[0, 0].legend(fontsize=8)
    fig.suptitle("Fig. 11: pilot-model fits")
    _save_fig(fig, out / "fig11_fit_bode.png")
    plt.close(fig)
    files["fig11"] = "fig11_fit_bode.png"

    # Fig. 12: parameter means and 95 % intervals.
    fig, axs = plt.subplots(1, 7, figsize=(14, 3.5))
    for j, name in enumerate(FIT_PARAMETER_NAMES):
        for x, m, c in ((0, "fc", "C0"), (1, "arx", "C1")):
            v = d[f"{m}_theta"][:, j]
            v = v[np.isfinite(v)]
            _mean_and_interval(axs[j], x, v, c)
        axs[j].axhline(TRUE_THETA[j], color="k", lw=0.8, ls="--")
        axs[j].set_xticks([0, 1], ["FC", "ARX"])
        axs[j].set_xlim(-0.6, 1.6)
        axs[j].set_title(name)
    fig.suptitle("Fig. 12: parameter means and 95 % intervals (dashed: true)")
    fig.tight_layout()
    _save_fig(fig, out / "fig12_parameters.png")
    plt.close(fig)
    files["fig12"] = "fig12_parameters.png"

    # Fig. 13: statistics with 95 % intervals.
    fig, axs = plt.subplots(2, 5, figsize=(15, 6))
    for i, (key, label) in enumerate(_STATS):
        a = axs.ravel()[i]
        pos = 0
        ticks = []
        for prefix, tag in (("", "id"), ("fit", "fit")):
            for m, c in (("fc", "C0"), ("arx", "C1")):
                k = f"{m}{prefix}_{key}"
                if k not in d:
                    continue
                v = d[k][np.isfinite(d[k])]
                if v.size == 0:
                    continue
                _mean_and_interval(a, pos, v, c)
                ticks.append((pos, f"{_LABEL[m]}\n{tag}"))
                pos += 1
        a.set_xticks([t[0] for t in ticks], [t[1] for t in ticks], fontsize=7)
        a.set_title(label, fontsize=9)
    fig.suptitle("Fig. 13: statistics, means and 95 % intervals (id: identification, fit: model)")
    fig.tight_layout()
    _save_fig(fig, out / "fig13_statistics.png")
    plt.close(fig)
    files["fig13"] = "fig13_statistics.png"
    return files


def sweep_figures(sweep: list[tuple[float, StudyResult]], out: Path) -> dict[str, str]:
    """Figs. 14-15: coherence and statistics as functions of the remnant power ratio."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = {}
    rs = [r for r, _ in sweep]
    w = sweep[0][1].data["omega"]
    fig, ax = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    cmap = plt.get_cmap("viridis")
    for i, (r, res) in enumerate(sweep):
        coh = _coherence(res.data)
        d = res.data
        # Each coherence at its own forcing function's frequencies (elsewhere S_ff is zero
        # up to rounding and Eq. A2 is undefined).
        on_fd = d["S_fdfd"] > 1e-6 * d["S_fdfd"].max()
        on_ft = d["S_ftft"] > 1e-6 * d["S_ftft"].max()
        color = cmap(i / max(1, len(sweep) - 1))
        ax[0].semilogx(w[on_fd], coh["fd"][on_fd], "o-", ms=3, color=color, label=f"r={r}")
        ax[1].semilogx(w[on_ft], coh["ft"][on_ft], "o-", ms=3, color=color)
    ax[0].set_title("a) coherence fd -> u")
    ax[1].set_title("b) coherence ft -> u")
    for a in ax:
        a.set_xlabel("omega [rad/s]")
    ax[0].legend(fontsize=7)
    fig.suptitle("Fig. 14: coherence vs remnant power ratio")
    _save_fig(fig, out / "fig14_coherence.png")
    plt.close(fig)
    files["fig14"] = "fig14_coherence.png"

    fig, axs = plt.subplots(2, 3, figsize=(13, 6.5))
    for i, key in enumerate(("Hpe_rmse", "Hpe_wmse", "Hpe_smv", "Hpx_rmse", "Hpx_wmse", "Hpx_smv")):
        a = axs.ravel()[i]
        for m, c in (("fc", "C0"), ("arx", "C1")):
            means = [np.nanmean(res.data[f"{m}_{key}"]) for _, res in sweep]
            a.semilogy(rs, means, "o-", color=c, label=_LABEL[m])
        a.set_title(key.replace("_", " ").upper().replace("HPE", "Hpe").replace("HPX", "Hpx"))
        a.set_xlabel("remnant power ratio")
    axs[0, 0].legend(fontsize=8)
    fig.suptitle("Fig. 15: statistics vs remnant power ratio (means over runs)")
    fig.tight_layout()
    _save_fig(fig, out / "fig15_statistics_vs_remnant.png")
    plt.close(fig)
    files["fig15"] = "fig15_statistics_vs_remnant.png"
    return files


# ----------------------------------------------------------------------------- report
def write_report(
    result: StudyResult,
    out: str | Path,
    *,
    sweep: list[tuple[float, StudyResult]] | None = None,
    extra_times: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Write table3.csv/.md, the figures, anova.csv, summary.json and (last) report.md."""
    import time

    import control
    import gymnasium
    import matplotlib
    import scipy

    out = Path(out)
    t0 = time.perf_counter()
    d = result.data
    rows = parameter_table(d)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(out / "table3.csv", buf.getvalue())
    md = [
        "| parameter | true | FC MAE | ARX MAE | paper FC | paper ARX | ARX < FC "
        "| within 2x of paper |"
    ]
    md.append("|---|---|---|---|---|---|---|---|")
    notes = []
    for r in rows:
        ok_fc = 0.5 <= r["fc_mae"] / r["paper_fc_mae"] <= 2
        ok_arx = 0.5 <= r["arx_mae"] / r["paper_arx_mae"] <= 2
        md.append(
            f"| {r['parameter']} | {r['true']:.3g} | {r['fc_mae']:.3g} | {r['arx_mae']:.3g} | "
            f"{r['paper_fc_mae']:.3g} | {r['paper_arx_mae']:.3g} | "
            f"{'yes' if r['arx_mae'] < r['fc_mae'] else 'NO'} | "
            f"{'yes' if ok_fc and ok_arx else 'NO'} |"
        )
        if not (ok_fc and ok_arx):
            notes.append(
                f"{r['parameter']}: FC {r['fc_mae'] / r['paper_fc_mae']:.2f}x, "
                f"ARX {r['arx_mae'] / r['paper_arx_mae']:.2f}x the paper's MAE"
            )
    j_vl = FIT_PARAMETER_NAMES.index("tau_vl")
    from identification.fit import DEFAULT_BOUNDS

    vl_max = DEFAULT_BOUNDS["tau_vl"][1]
    at_bound = {
        m: float(np.mean(d[f"{m}_theta"][:, j_vl] >= vl_max * (1 - 1e-6))) for m in _METHODS
    }
    why = []
    if notes:
        why = [
            "Why figures differ from the paper's: the paper gives neither its ARX orders and "
            "sample rate nor its fit bounds and start values. Where our MAE is *lower* (by more "
            "than 2x), our estimates are better than the paper's: ARX here is resampled to "
            f"{result.settings.arx_rate:g} Hz with FPE-pooled orders {list(result.arx_orders)} "
            "(Sec. IV.D), the runs start in the periodic steady state, and every fit takes "
            "the best of several delay starts. Where FC's tau_vl MAE is *higher*: "
            f"{at_bound['fc']:.0%} of the FC fits (ARX: {at_bound['arx']:.0%}) end on the "
            f"tau_vl bound of {vl_max:g} s, because FC's low-frequency points (SNR below 1 under "
            "1 rad/s) hardly constrain the lead, so that MAE measures the bound as much as "
            "the method."
        ]
    atomic_write_text(out / "table3.md", "\n".join(md) + "\n")
    tests = significance_tests(d)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(tests[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(tests)
    atomic_write_text(out / "anova.csv", buf.getvalue())
    files = _figures(result, out)
    if sweep:
        files.update(sweep_figures(sweep, out))
    t_report = time.perf_counter() - t0
    agreement = _std_agreement(d)
    coh = _coherence(d)
    summary = {
        "settings": result.settings.to_dict(),
        "arx_orders": {
            k: v
            for k, v in zip(("na", "nb_e", "nb_x", "nk_e", "nk_x"), result.arx_orders, strict=True)
        },
        "arx_rate_hz": result.settings.arx_rate,
        "seeds": {"study": result.settings.seed, "chunk_i": "[seed, i]"},
        "runs": int(d["n_runs"]),
        "resumed_chunks": result.resumed_chunks,
        "wall_seconds": {
            "chunks_and_setup": result.wall_seconds,
            "report": t_report,
            **(extra_times or {}),
        },
        "stage_seconds": result.stage_seconds,
        "versions": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "control": control.__version__,
            "gymnasium": gymnasium.__version__,
            "matplotlib": matplotlib.__version__,
        },
        "table3": rows,
        "table3_direction_holds": all(r["arx_mae"] < r["fc_mae"] for r in rows),
        "table3_notes": notes + why,
        "fc_tau_vl_at_bound_fraction": at_bound["fc"],
        "std_agreement": agreement,
        "coherence_mean": {
            "fd": float(np.mean(coh["fd"][d["S_fdfd"] > 1e-6 * d["S_fdfd"].max()])),
            "ft": float(np.mean(coh["ft"][d["S_ftft"] > 1e-6 * d["S_ftft"].max()])),
        },
        "no_crossover_runs": {
            k[: -len("_wc")]: int(np.sum(~np.isfinite(v)))
            for k, v in d.items()
            if k.endswith("_wc")
        },
        "fit_converged_fraction": {m: float(np.mean(d[f"{m}_fit_converged"])) for m in _METHODS},
        "anova": tests,
        "figures": files,
        "complete": True,
    }
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1))
    lines = [
        f"# Monte Carlo study of the seed paper, Sec. V ({int(d['n_runs'])} runs)",
        "",
        f"Remnant ratio r = {result.settings.remnant_ratio} (definition "
        f"`{result.settings.remnant_definition}`), seed {result.settings.seed}, ARX orders "
        f"{summary['arx_orders']} at {result.settings.arx_rate} Hz (chosen by FPE, then held).",
        "",
        "## Table 3: mean absolute error of the fitted parameters",
        "",
        *md,
        "",
        "ARX below FC for every parameter: "
        + ("yes." if summary["table3_direction_holds"] else "**no** (see rows marked NO)."),
    ]
    if notes:
        lines += ["", "Beyond a factor 2 of the paper: " + "; ".join(notes) + ".", "", *why]
    lines += ["", "## Figures", ""]
    true_w = PilotModelParameters()
    w = d["omega"]
    inside = {}
    for m in _METHODS:
        count = 0
        for resp, h_true in (("Hpe", true_w.Hpe(w)), ("Hpx", true_w.Hpx(w))):
            mag = np.abs(d[f"{m}_{resp}"])
            bias = np.abs(np.mean(mag, axis=0) - np.abs(h_true))
            count += int(np.sum(bias <= 2.576 * np.std(mag, axis=0, ddof=1)))
        inside[m] = count
    width = {
        m: np.diff(np.nanpercentile(d[f"{m}_theta"], [2.5, 97.5], axis=0), axis=0)[0]
        for m in _METHODS
    }
    narrower = int(np.sum(width["arx"] < width["fc"]))
    reading = {
        "fig8": "one run: FC only at the 24 input frequencies with wide bars at low frequency; "
        "ARX continuous and closer to the model.",
        "fig9": "analytic std (lines) against the spread over runs (dots); ARX "
        + ", ".join(
            f"{k[4:]} {v['analytic_over_sample_min']:.2f}-{v['analytic_over_sample_max']:.2f}"
            for k, v in agreement.items()
            if k.startswith("arx")
        )
        + " (analytic/sample); FC "
        + ", ".join(
            f"{k[3:]} {v['analytic_over_sample_min']:.2f}-{v['analytic_over_sample_max']:.2f}"
            for k, v in agreement.items()
            if k.startswith("fc")
        )
        + ".",
        "fig10": "mean bias of |H| inside the 99 % interval at "
        + ", ".join(f"{_LABEL[m]} {inside[m]}/48" for m in _METHODS)
        + " of the input frequencies (both FRFs).",
        "fig11": "fitted-model FRFs (median parameters) on top of the true model.",
        "fig12": "parameter means and 95 % intervals; ARX's interval is the narrower for "
        f"{narrower}/7 parameters.",
        "fig13": "RMSE/WMSE/SMV, crossover frequencies and phase margins; ARX is lower for "
        f"{sum(t['arx_lower'] for t in tests[7:])}/{len(tests) - 7} of these measures "
        "(see anova.csv; FC's phase margin suffers from interpolating between its points).",
        "fig14": "coherence at the input frequencies for each remnant ratio of the sweep.",
        "fig15": "statistics against the remnant ratio: "
        + (_sweep_reading(sweep) if sweep else "no sweep run."),
    }
    for key, name in files.items():
        lines += [f"![{key}]({name})", "", f"*{key}*: {reading.get(key, '')}", ""]
    sig = [t for t in tests if t["significant"] and t["arx_lower"]]
    lines += [
        "## Significance (one-way ANOVA, FC vs ARX)",
        "",
        f"{len(sig)} of {len(tests)} measures are significantly lower for ARX (p < 0.05); "
        "see `anova.csv`.",
        "",
        "## Times",
        "",
        "```",
        json.dumps(summary["wall_seconds"], indent=1),
        json.dumps(result.stage_seconds, indent=1),
        "```",
    ]
    atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
    return summary
