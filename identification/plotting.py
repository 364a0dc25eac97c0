"""Bode plots of FRF estimates with their confidence bands (as Fig. 8 of the seed paper).

Figures are built as :class:`matplotlib.figure.Figure` objects, without :mod:`matplotlib.pyplot`:
the caller's backend (a notebook's inline or widget backend, say) is never switched, no global
figure list grows, and saving to a file works on a machine without a display. Show a figure in
a notebook by leaving it as a cell's value; close nothing.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from identification.atomic import atomic_path
from identification.errors import InputError
from identification.frf import FrequencyResponseEstimate
from identification.pilot_model import PilotModelParameters

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["bode_plot"]

#: Estimates on at most this many frequencies are drawn as points with error bars (FC);
#: denser ones as lines with shaded bands (ARX, fitted models).
_MAX_POINTS = 40


def bode_plot(
    estimates: Sequence[FrequencyResponseEstimate],
    *,
    labels: Sequence[str] | None = None,
    model: PilotModelParameters | None = None,
    model_label: str = "pilot model",
    path: str | Path | None = None,
    confidence: float = 0.95,
    title: str | None = None,
) -> Figure:
    """Magnitude and phase of ``Hpe`` and ``Hpx`` for one or more estimates.

    Estimates at a few frequencies (FC) are drawn as points with error bars, estimates on
    dense grids (ARX, fits) as lines with shaded bands; bands are ``+-z sigma`` of the
    analytic standard deviations (``z = 1.96`` for 95 %): Eqs. (5), (7), (11) for FC,
    Eqs. (16), (17) for ARX.

    Parameters
    ----------
    estimates : sequence of FrequencyResponseEstimate
        Single estimates (no runs axis; select one with ``.run(i)``); ``omega`` [rad/s],
        responses [control unit / rad], phase standard deviations [deg].
    labels : sequence of str, optional
        Legend entries; the methods by default.
    model : PilotModelParameters, optional
        Analytic model drawn as a reference line (Eqs. 19-20).
    model_label : str
        Its legend entry.
    path : path, optional
        Write the figure there, atomically; the format follows the suffix (``.png``).
    confidence : float
        Two-sided confidence level of the bands, in (0, 1).
    title : str, optional
        The figure's title; by default it states the confidence level.

    Returns
    -------
    matplotlib.figure.Figure
        Not registered with :mod:`matplotlib.pyplot`.

    Raises
    ------
    InputError
        For a confidence outside (0, 1), as many labels as estimates missing, or an estimate
        with a runs axis.
    """
    from matplotlib.figure import Figure
    from scipy.stats import norm

    if not 0 < confidence < 1:
        raise InputError(f"confidence must be in (0, 1); got {confidence}")
    if labels is not None and len(labels) != len(estimates):
        raise InputError(f"{len(labels)} labels for {len(estimates)} estimates")
    for est in estimates:
        if est.Hpe.ndim != 1:
            raise InputError("bode_plot draws single estimates; select a run with .run(i)")
    z = float(norm.ppf(0.5 + confidence / 2))
    fig = Figure(figsize=(10, 6.5))
    ax = fig.subplots(2, 2, sharex="col")
    lo = min(float(e.omega.min()) for e in estimates) if estimates else 0.1
    hi = max(float(e.omega.max()) for e in estimates) if estimates else 30.0
    wd = np.logspace(np.log10(lo * 0.8), np.log10(hi * 1.25), 300)
    for col, resp in enumerate(("Hpe", "Hpx")):
        ref = None if model is None else getattr(model, resp)(wd)
        if ref is not None:
            ax[0, col].loglog(wd, np.abs(ref), "k-", lw=1, label=model_label)
            ax[1, col].semilogx(wd, np.degrees(np.unwrap(np.angle(ref))), "k-", lw=1)
        for i, est in enumerate(estimates):
            label = labels[i] if labels is not None else est.method.upper()
            _draw(ax[0, col], ax[1, col], est, resp, z, f"C{i}", label, wd, ref)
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


def _draw(
    ax_mag: Axes,
    ax_ph: Axes,
    est: FrequencyResponseEstimate,
    resp: str,
    z: float,
    color: str,
    label: str,
    wd: NDArray[np.float64],
    ref: NDArray[np.complex128] | None,
) -> None:
    """One estimate's ``resp`` on the magnitude and phase axes, with its ``+-z sigma``."""
    h = getattr(est, resp)
    s_mag = getattr(est, f"std_mag_{resp}")
    s_ph = getattr(est, f"std_phase_{resp}")
    mag = np.abs(h)
    phase = np.degrees(np.unwrap(np.angle(h)))
    if ref is not None:  # put the phase on the reference's branch
        r = np.interp(est.omega, wd, np.degrees(np.unwrap(np.angle(ref))))
        phase += 360 * np.round((r - phase) / 360)
    if est.omega.size <= _MAX_POINTS:
        bars = {"fmt": "o", "ms": 4, "capsize": 2, "color": color}
        yerr_mag = None if s_mag is None else z * s_mag
        ax_mag.errorbar(est.omega, mag, yerr=yerr_mag, label=label, **bars)
        ax_ph.errorbar(est.omega, phase, yerr=None if s_ph is None else z * s_ph, **bars)
        return
    ax_mag.loglog(est.omega, mag, "-", color=color, label=label)
    ax_ph.semilogx(est.omega, phase, "-", color=color)
    if s_mag is not None:
        low = np.clip(mag - z * s_mag, mag * 1e-3, None)
        ax_mag.fill_between(est.omega, low, mag + z * s_mag, color=color, alpha=0.2)
    if s_ph is not None:
        ax_ph.fill_between(est.omega, phase - z * s_ph, phase + z * s_ph, color=color, alpha=0.2)
