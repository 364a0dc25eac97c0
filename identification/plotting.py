"""Bode plots of FRF estimates with their confidence bands (as Fig. 8 of the seed paper)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from identification.atomic import atomic_path
from identification.frf import FrequencyResponseEstimate
from identification.pilot_model import PilotModelParameters

__all__ = ["bode_plot"]


def bode_plot(
    estimates: Sequence[FrequencyResponseEstimate],
    *,
    labels: Sequence[str] | None = None,
    model: PilotModelParameters | None = None,
    model_label: str = "pilot model",
    path: str | Path | None = None,
    confidence: float = 0.95,
    title: str | None = None,
) -> Any:
    """Magnitude and phase of ``Hpe`` and ``Hpx`` for one or more estimates.

    Estimates at a few frequencies (FC) are drawn as points with error bars, estimates on
    dense grids (ARX, fits) as lines with shaded bands; bands are ``+-z sigma`` of the
    analytic standard deviations (``z = 1.96`` for 95 %).

    Parameters
    ----------
    estimates : sequence of FrequencyResponseEstimate
        Single estimates (no runs axis; select one with ``.run(i)``).
    labels : sequence of str, optional
        Legend entries; the methods by default.
    model : PilotModelParameters, optional
        Analytic model drawn as a reference line.
    path : path, optional
        Write the figure (PNG) there.
    confidence : float
        Two-sided confidence level of the bands, in (0, 1).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.stats import norm

    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1); got {confidence}")
    if labels is not None and len(labels) != len(estimates):
        raise ValueError(f"{len(labels)} labels for {len(estimates)} estimates")
    z = float(norm.ppf(0.5 + confidence / 2))
    fig, ax = plt.subplots(2, 2, figsize=(10, 6.5), sharex="col")
    lo = min(float(e.omega.min()) for e in estimates) if estimates else 0.1
    hi = max(float(e.omega.max()) for e in estimates) if estimates else 30.0
    wd = np.logspace(np.log10(lo * 0.8), np.log10(hi * 1.25), 300)
    ref = {}
    if model is not None:
        ref = {"Hpe": model.Hpe(wd), "Hpx": model.Hpx(wd)}
    for col, resp in enumerate(("Hpe", "Hpx")):
        if ref:
            ax[0, col].loglog(wd, np.abs(ref[resp]), "k-", lw=1, label=model_label)
            ax[1, col].semilogx(wd, np.degrees(np.unwrap(np.angle(ref[resp]))), "k-", lw=1)
        for i, est in enumerate(estimates):
            h = getattr(est, resp)
            if h.ndim != 1:
                raise ValueError("bode_plot draws single estimates; select a run with .run(i)")
            label = labels[i] if labels is not None else est.method.upper()
            s_mag = getattr(est, f"std_mag_{resp}")
            s_ph = getattr(est, f"std_phase_{resp}")
            mag = np.abs(h)
            phase = np.degrees(np.unwrap(np.angle(h)))
            if ref:  # put the phase on the reference's branch
                r = np.interp(est.omega, wd, np.degrees(np.unwrap(np.angle(ref[resp]))))
                phase += 360 * np.round((r - phase) / 360)
            color = f"C{i}"
            if est.omega.size <= 40:
                ax[0, col].errorbar(
                    est.omega,
                    mag,
                    yerr=None if s_mag is None else z * s_mag,
                    fmt="o",
                    ms=4,
                    capsize=2,
                    color=color,
                    label=label,
                )
                ax[1, col].errorbar(
                    est.omega,
                    phase,
                    yerr=None if s_ph is None else z * s_ph,
                    fmt="o",
                    ms=4,
                    capsize=2,
                    color=color,
                )
            else:
                ax[0, col].loglog(est.omega, mag, "-", color=color, label=label)
                ax[1, col].semilogx(est.omega, phase, "-", color=color)
                if s_mag is not None:
                    low = np.clip(mag - z * s_mag, mag * 1e-3, None)
                    ax[0, col].fill_between(est.omega, low, mag + z * s_mag, color=color, alpha=0.2)
                if s_ph is not None:
                    ax[1, col].fill_between(
                        est.omega, phase - z * s_ph, phase + z * s_ph, color=color, alpha=0.2
                    )
        ax[0, col].set_title(resp)
        ax[0, col].set_xscale("log")
        ax[0, col].set_yscale("log")
        ax[1, col].set_xlabel("omega [rad/s]")
    ax[0, 0].set_ylabel("magnitude [-]")
    ax[1, 0].set_ylabel("phase [deg]")
    ax[0, 0].legend(fontsize=8)
    fig.suptitle(title or f"Bode plot, bands/bars: {confidence:.0%} confidence")
    if path is not None:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight")
    return fig
