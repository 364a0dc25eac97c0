"""Figs. 8-15 of the seed paper from a study's runs (PNG files, written atomically).

Every figure is a :class:`matplotlib.figure.Figure` saved with ``fig.savefig``: no pyplot
state and no backend switch, so drawing a report leaves the caller's matplotlib as it was.

The figures are independent, so on POSIX they are drawn in forked worker processes, one per
core (:func:`start_figures`; a report's study and sweep figures in one pool): the workers
inherit the runs and matplotlib without a copy or an import, and the report computes its
tables and readings while they draw. Where forking is unsafe or unavailable (no ``fork``
start method, one core, or threads other than tqdm's monitor alive in this process, e.g. a
Dask client's) they are drawn in turn. The axes sit at fixed margins (no ``tight_layout``,
no ``bbox_inches="tight"``: each lays every text out once more, measured as a third to a
half of a figure's time), titles placed rather than searched for, and log axes' minor
ticks at 2 and 5 of each decade only.
"""

from __future__ import annotations

import concurrent.futures as cf
import gc
import multiprocessing
import os
import threading
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.atomic import atomic_path
from identification.pilot_model import FIT_PARAMETER_NAMES, PilotModelParameters
from mlid.report.measures import (
    SWEEP_STATISTICS,
    Sweep,
    bias_and_interval,
    interval_95,
    median_fit_frf,
    std_over_runs,
    true_frf,
)
from mlid.study import (
    DENSE_OMEGA,
    METHOD_LABELS,
    RESPONSES,
    STATISTICS,
    TRUE_THETA,
    StudySummary,
)

__all__ = [
    "ONE_SIGMA",
    "STUDY_FIGURES",
    "SWEEP_FIGURES",
    "PendingFigures",
    "draw_figures",
    "preload_matplotlib",
    "report_figures",
    "start_figures",
    "study_figures",
    "sweep_figures",
]

#: Confidence level of +-1 standard deviation: Fig. 8's bars and bands are one sigma, as
#: the paper's are (Sec. V.B.1).
ONE_SIGMA = 0.6826894921370859

#: Colour of each method's marks.
_COLOR = {m: f"C{i}" for i, m in enumerate(METHOD_LABELS)}


#: Margins around the axes [in]: room for the suptitle and titles (top), the tick labels and
#: the x label (bottom), the y tick labels (left).
_MARGINS = {"left": 0.75, "right": 0.25, "bottom": 0.6, "top": 0.8}


def _figure(figsize: tuple[float, float], *, wspace: float = 0.2, hspace: float = 0.3) -> Any:
    """A figure whose axes sit at fixed margins (:data:`_MARGINS`).

    Fixed margins instead of ``tight_layout`` or ``bbox_inches="tight"``: each of those lays
    out every text of the figure once more before it is drawn (a third to a half of a
    figure's time, measured), and the figures' texts are known to fit these margins.

    Parameters
    ----------
    figsize : (float, float)
        Width and height [in].
    wspace, hspace : float
        Space between the axes, as a fraction of the mean axes width and height.
    """
    from matplotlib.figure import Figure

    w, h = figsize
    fig = Figure(figsize=figsize)
    fig.subplots_adjust(
        left=_MARGINS["left"] / w,
        right=1 - _MARGINS["right"] / w,
        bottom=_MARGINS["bottom"] / h,
        top=1 - _MARGINS["top"] / h,
        wspace=wspace,
        hspace=hspace,
    )
    return fig


def _title(ax: Any, text: str, **kwargs: Any) -> None:
    """``ax``'s title at the top of its axes: placed, not searched for.

    Given its height, matplotlib does not look for the tick labels above the axes at every
    draw (these figures have none there); that search was a fifth of Fig. 13's time.
    """
    ax.set_title(text, y=1.0, **kwargs)


def _save(fig: Any, path: Path) -> None:
    """``fig`` as a PNG at ``path`` (atomically); minor ticks of log axes at 2 and 5 only.

    Matplotlib's default marks every integer multiple of each decade: about three quarters
    of the tick objects of these log figures, each laid out at every draw.
    """
    from matplotlib.ticker import LogLocator

    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() == "log":
                axis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)


def _mean_and_interval(ax: Any, x: float, values: NDArray, color: str) -> None:
    """The mean as a dot and the 2.5-97.5 percentile interval as a bar.

    Drawn separately: with heavy tails (WMSE, parameters on a bound) the mean can lie outside
    the central 95 % interval, which ``errorbar``'s mean-relative extents cannot show.
    """
    mean, lo, hi = interval_95(values)
    ax.vlines(x, lo, hi, color=color, lw=2)
    ax.plot(x, mean, "o", color=color)


def _fig8_bode_one_run(runs: StudySummary, path: Path) -> None:
    """Fig. 8: the first run identified by FC (bars) and ARX (continuous, band)."""
    from identification.plotting import bode_plot

    assert runs.first_run_arx is not None, "chunk 0 keeps the first run's ARX estimate"
    fig = bode_plot(
        [runs.methods["fc"].first_run, runs.first_run_arx],
        labels=[METHOD_LABELS["fc"], METHOD_LABELS["arx"]],
        model=PilotModelParameters(),
        confidence=ONE_SIGMA,
        title="Fig. 8: one run identified by FC (bars: Eqs. 5, 7, 11) and ARX "
        "(band: Eqs. 16, 17), +-1 standard deviation",
    )
    for ax in fig.axes:  # the same titles, placed (see _title)
        if ax.get_title():
            _title(ax, ax.get_title())
    _save(fig, path)


def _fig9_std(runs: StudySummary, path: Path) -> None:
    """Fig. 9: mean analytic standard deviation of ``|H|`` against the sample one."""
    fig = _figure((10, 4))
    ax = fig.subplots(1, 2, sharey=True)
    for col, resp in enumerate(RESPONSES):
        for m, label in METHOD_LABELS.items():
            analytic, sample = std_over_runs(runs, m, resp)
            ax[col].loglog(
                runs.omega, analytic, "-", color=_COLOR[m], label=f"{label} analytic (mean)"
            )
            ax[col].loglog(runs.omega, sample, "o", ms=4, color=_COLOR[m], label=f"{label} sample")
        _title(ax[col], f"std |{resp}|")
        ax[col].set_xlabel("omega [rad/s]")
    ax[0].legend(fontsize=8)
    fig.suptitle(f"Fig. 9: analytic vs sample standard deviation ({runs.n_runs} runs)")
    _save(fig, path)


def _fig10_bias(runs: StudySummary, path: Path) -> None:
    """Fig. 10: mean bias of ``|H|`` against the 99 % interval of the estimates."""
    fig = _figure((10, 6.5))
    ax = fig.subplots(len(METHOD_LABELS), 2, sharex=True, squeeze=False)
    for row, (m, label) in enumerate(METHOD_LABELS.items()):
        for col, resp in enumerate(RESPONSES):
            bias, half = bias_and_interval(runs, m, resp)
            ax[row, col].semilogx(runs.omega, bias, "o-", ms=3, label="mean bias of |H|")
            ax[row, col].fill_between(runs.omega, -half, half, alpha=0.2, label="99 % interval")
            _title(ax[row, col], f"{label} {resp}")
    ax[0, 0].legend(fontsize=8)
    for a in ax[-1]:
        a.set_xlabel("omega [rad/s]")
    fig.suptitle("Fig. 10: mean bias against the 99 % interval of the estimates")
    _save(fig, path)


def _fig11_fit_bode(runs: StudySummary, path: Path) -> None:
    """Fig. 11: the pilot model with each method's median fitted parameters, and the truth."""
    fig = _figure((10, 6.5))
    ax = fig.subplots(2, 2, sharex=True)
    curves = [
        (median_fit_frf(runs, m, DENSE_OMEGA), "-", _COLOR[m], f"fit to {label} (median)")
        for m, label in METHOD_LABELS.items()
    ]
    curves.append((true_frf(DENSE_OMEGA), "--", "k", "true"))
    for frf, style, color, label in curves:
        for col, resp in enumerate(RESPONSES):
            h = frf[resp]
            lw = 1 if color == "k" else None
            ax[0, col].loglog(DENSE_OMEGA, np.abs(h), style, color=color, lw=lw, label=label)
            phase = np.degrees(np.unwrap(np.angle(h)))
            ax[1, col].semilogx(DENSE_OMEGA, phase, style, color=color, lw=lw)
    for col, resp in enumerate(RESPONSES):
        _title(ax[0, col], resp)
        ax[1, col].set_xlabel("omega [rad/s]")
    ax[0, 0].legend(fontsize=8)
    fig.suptitle("Fig. 11: pilot-model fits")
    _save(fig, path)


def _fig12_parameters(runs: StudySummary, path: Path) -> None:
    """Fig. 12: means and 95 % intervals of the fitted parameters (dashed: true)."""
    fig = _figure((14, 3.5), wspace=0.55)
    axs = fig.subplots(1, len(FIT_PARAMETER_NAMES))
    for j, name in enumerate(FIT_PARAMETER_NAMES):
        for x, m in enumerate(METHOD_LABELS):
            _mean_and_interval(axs[j], x, runs.methods[m].theta[:, j], _COLOR[m])
        axs[j].axhline(TRUE_THETA[j], color="k", lw=0.8, ls="--")
        axs[j].set_xticks(range(len(METHOD_LABELS)), list(METHOD_LABELS.values()))
        axs[j].set_xlim(-0.6, len(METHOD_LABELS) - 0.4)
        _title(axs[j], name)
    fig.suptitle("Fig. 12: parameter means and 95 % intervals (dashed: true)")
    _save(fig, path)


def _fig13_statistics(runs: StudySummary, path: Path) -> None:
    """Fig. 13: the statistics of identifications and fits, means and 95 % intervals."""
    panels = [(stat, resp) for stat in STATISTICS for resp in RESPONSES]
    fig = _figure((15, 6), wspace=0.3, hspace=0.45)
    axs = fig.subplots(2, -(-len(panels) // 2))
    for a, (stat, resp) in zip(axs.ravel(), panels, strict=True):
        ticks = []
        for stage, tag in (("identified", "id"), ("fitted", "fit")):
            for m, label in METHOD_LABELS.items():
                v = stat.of(getattr(runs.methods[m], stage)[resp])
                if v is None or not np.any(np.isfinite(v)):
                    continue
                _mean_and_interval(a, len(ticks), v, _COLOR[m])
                ticks.append(f"{label}\n{tag}")
        a.set_xticks(range(len(ticks)), ticks, fontsize=7)
        _title(a, stat.label.format(resp=resp), fontsize=9)
    fig.suptitle("Fig. 13: statistics, means and 95 % intervals (id: identification, fit: model)")
    _save(fig, path)


#: The figures of one study: key -> (file name, drawing function).
STUDY_FIGURES: dict[str, tuple[str, Callable[[StudySummary, Path], None]]] = {
    "fig8": ("fig08_bode_one_run.png", _fig8_bode_one_run),
    "fig9": ("fig09_std.png", _fig9_std),
    "fig10": ("fig10_bias.png", _fig10_bias),
    "fig11": ("fig11_fit_bode.png", _fig11_fit_bode),
    "fig12": ("fig12_parameters.png", _fig12_parameters),
    "fig13": ("fig13_statistics.png", _fig13_statistics),
}


def study_figures(runs: StudySummary, out: Path) -> dict[str, str]:
    """Draw Figs. 8-13 into ``out``.

    Parameters
    ----------
    runs : StudySummary
        The study's runs.
    out : Path
        Report directory.

    Returns
    -------
    dict
        Figure key (``"fig8"``, ...) -> file name.
    """
    return draw_figures(STUDY_FIGURES, runs, out)


# ---------------------------------------------------------------------- remnant sweep
def _fig14_coherence(sweep: Sweep, path: Path) -> None:
    """Fig. 14: coherence of Eq. (A2) at the input frequencies for each remnant ratio."""
    from matplotlib import colormaps

    fig = _figure((10, 4))
    ax = fig.subplots(1, 2, sharey=True)
    cmap = colormaps["viridis"]
    for i, (r, res) in enumerate(sweep):
        spectra = res.runs.spectra
        coh, on = spectra.coherence(), spectra.on_forcing()
        color = cmap(i / max(1, len(sweep) - 1))
        for col, key in enumerate(("fd", "ft")):
            w = res.runs.omega[on[key]]
            label = f"r={r}" if col == 0 else None
            ax[col].semilogx(w, coh[key][on[key]], "o-", ms=3, color=color, label=label)
    _title(ax[0], "a) coherence fd -> u")
    _title(ax[1], "b) coherence ft -> u")
    for a in ax:
        a.set_xlabel("omega [rad/s]")
    ax[0].legend(fontsize=7)
    fig.suptitle("Fig. 14: coherence vs remnant power ratio")
    _save(fig, path)


def _fig15_statistics_vs_remnant(sweep: Sweep, path: Path) -> None:
    """Fig. 15: mean RMSE, WMSE and SMV over runs against the remnant ratio."""
    rs = [r for r, _ in sweep]
    fig = _figure((13, 6.5), wspace=0.3, hspace=0.4)
    axs = fig.subplots(len(RESPONSES), -(-len(SWEEP_STATISTICS) // len(RESPONSES)))
    for a, (stat, resp) in zip(axs.ravel(), SWEEP_STATISTICS, strict=True):
        for m, label in METHOD_LABELS.items():
            means = [np.nanmean(stat.of(res.runs.methods[m].identified[resp])) for _, res in sweep]
            a.semilogy(rs, means, "o-", color=_COLOR[m], label=label)
        _title(a, stat.label.format(resp=resp))
        a.set_xlabel("remnant power ratio")
    axs[0, 0].legend(fontsize=8)
    fig.suptitle("Fig. 15: statistics vs remnant power ratio (means over runs)")
    _save(fig, path)


#: The figures of a remnant sweep: key -> (file name, drawing function).
SWEEP_FIGURES: dict[str, tuple[str, Callable[[Sweep, Path], None]]] = {
    "fig14": ("fig14_coherence.png", _fig14_coherence),
    "fig15": ("fig15_statistics_vs_remnant.png", _fig15_statistics_vs_remnant),
}


def sweep_figures(sweep: Sweep, out: Path) -> dict[str, str]:
    """Figs. 14-15 into ``out``: coherence and statistics against the remnant ratio.

    Parameters
    ----------
    sweep : sequence of (float, StudyResult)
        Remnant ratio and study, ascending ratio (all with the same input frequencies).
    out : Path
        Report directory.

    Returns
    -------
    dict
        Figure key -> file name.
    """
    return draw_figures(SWEEP_FIGURES, sweep, out)


# ------------------------------------------------------------------ drawing in parallel
#: CPU seconds to draw each figure of the 10,000-run study (measured on a 2-core machine,
#: fixed margins): the workers take the longest first, so that no long figure is left for
#: the end.
_DRAW_SECONDS = {
    "fig13": 0.45,
    "fig15": 0.35,
    "fig8": 0.32,
    "fig11": 0.30,
    "fig12": 0.27,
    "fig10": 0.25,
    "fig9": 0.16,
    "fig14": 0.15,
}

#: What the forked figure workers draw from (set only while a pool is open).
_FORKED: dict[str, Any] = {}

#: A figure to draw: file name, drawing function of ``(data, path)``, its data.
FigureJob = tuple[str, Callable[[Any, Path], None], Any]


#: Name of a thread running :func:`preload_matplotlib`; drawing waits for it to end.
PRELOAD_THREAD = "mlid-preload-matplotlib"

_PRELOADED: list[bool] = []


def preload_matplotlib() -> None:
    """Import and set up what drawing needs (matplotlib's ``Figure``, the Agg backend, fonts),
    and ``scipy.stats`` for the report's tables.

    For a caller with idle time before the report, e.g. a thread started while the study's
    chunks run (``mlid reproduce`` starts one once ``workers + 1`` chunks are left), named
    :data:`PRELOAD_THREAD` so that :func:`draw_figures` waits for it before it forks. Done
    once per process: later calls return at once.
    """
    if _PRELOADED:
        return
    import io

    import scipy.stats  # noqa: F401  (the tables' ANOVA: 0.3 s, nothing in a study imports it)
    from matplotlib.figure import Figure

    # One small figure drawn to memory: fonts, text layout and the PNG writer are set up
    # here once, and forked workers inherit them instead of each setting them up again.
    fig = Figure(figsize=(2, 2))
    ax = fig.subplots()
    ax.semilogx([0.1, 10.0], [0.0, 1.0], "o-", label="x")
    ax.set_title("t")
    ax.legend()
    fig.savefig(io.BytesIO(), format="png", dpi=20)
    _PRELOADED.append(True)


def _forkable() -> bool:
    """Whether forking this process to draw is safe: ``fork`` exists and no other thread is
    alive but tqdm's monitor (a lock held by another thread would stay held in the child)."""
    if "fork" not in multiprocessing.get_all_start_methods() or (os.cpu_count() or 1) < 2:
        return False
    others = [t for t in threading.enumerate() if t is not threading.main_thread()]
    return all(type(t).__name__ == "TMonitor" for t in others)


def _draw_forked(key: str, path: str) -> None:
    # A worker draws a few figures and exits: no cyclic garbage collection, whose full passes
    # would walk every object inherited from the parent (and copy the pages they are on).
    gc.disable()
    _, draw, data = _FORKED["jobs"][key]
    draw(data, Path(path))


class PendingFigures:
    """Figures being drawn in forked workers (:func:`start_figures`); :meth:`wait` for them."""

    def __init__(
        self, names: dict[str, str], pool: cf.Executor | None, futures: list[cf.Future]
    ) -> None:
        self.names, self._pool, self._futures = names, pool, futures

    def wait(self) -> dict[str, str]:
        """Wait until every figure is written; figure key -> file name.

        Raises
        ------
        Exception
            The first error of a drawing (e.g. an ``OSError`` of a full disk).
        """
        try:
            for fut in self._futures:
                fut.result()
        finally:
            self.cancel()
        return self.names

    def cancel(self) -> None:
        """Stop the workers (figures not started are not drawn)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
            _FORKED.clear()


def start_figures(
    jobs: Mapping[str, FigureJob], out: Path, *, workers: int | None = None
) -> PendingFigures:
    """Start drawing ``jobs`` into ``out``: in forked workers where safe, else in turn (done
    when this returns).

    The caller may compute while the workers draw (the report writes its tables), then
    :meth:`PendingFigures.wait` for them.

    Parameters
    ----------
    jobs : mapping
        Figure key -> (file name, drawing function of ``(data, path)``, data).
    out : Path
        Report directory.
    workers : int, optional
        Worker processes (one per core by default, at most one per figure); 1 draws in turn.
    """
    for thread in threading.enumerate():
        if thread.name == PRELOAD_THREAD:
            thread.join()
    names = {key: name for key, (name, _, _) in jobs.items()}
    n = min(len(jobs), workers or os.cpu_count() or 1)
    if n < 2 or not _forkable():
        for name, draw, data in jobs.values():
            draw(data, out / name)
        return PendingFigures(names, None, [])
    preload_matplotlib()  # imported once here, inherited by the workers
    _FORKED["jobs"] = dict(jobs)
    ctx = multiprocessing.get_context("fork")
    pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx)
    pending = PendingFigures(names, pool, [])
    # The workers are forked at the first submit with this process's objects frozen: their
    # collector leaves the inherited objects alone.
    gc.freeze()
    try:
        for k in sorted(jobs, key=lambda k: -_DRAW_SECONDS.get(k, 0.0)):
            pending._futures.append(pool.submit(_draw_forked, k, str(out / jobs[k][0])))
    except BaseException:
        pending.cancel()
        raise
    finally:
        gc.unfreeze()
    return pending


def draw_figures(
    figures: Mapping[str, tuple[str, Callable[[Any, Path], None]]],
    data: Any,
    out: Path,
    *,
    workers: int | None = None,
) -> dict[str, str]:
    """Draw ``figures`` of ``data`` into ``out``: in forked workers where safe, else in turn.

    Parameters
    ----------
    figures : mapping
        Figure key -> (file name, drawing function of ``(data, path)``), e.g.
        :data:`STUDY_FIGURES`.
    data : StudySummary or Sweep
        What the drawing functions draw.
    out : Path
        Report directory.
    workers : int, optional
        Worker processes (one per core by default, at most one per figure); 1 draws in turn.

    Returns
    -------
    dict
        Figure key -> file name.
    """
    jobs = {key: (name, draw, data) for key, (name, draw) in figures.items()}
    return start_figures(jobs, out, workers=workers).wait()


def report_figures(runs: StudySummary, sweep: Sweep | None, out: Path) -> PendingFigures:
    """Start drawing Figs. 8-13 of ``runs`` and, given a sweep, Figs. 14-15, in one pool.

    Parameters
    ----------
    runs : StudySummary
        The study's runs.
    sweep : sequence of (float, StudyResult), optional
        Remnant ratio and study, ascending ratio.
    out : Path
        Report directory.
    """
    jobs: dict[str, FigureJob] = {k: (n, f, runs) for k, (n, f) in STUDY_FIGURES.items()}
    if sweep:
        jobs.update({k: (n, f, sweep) for k, (n, f) in SWEEP_FIGURES.items()})
    return start_figures(jobs, out)
