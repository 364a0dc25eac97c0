"""The numbers the report's figures draw, computed once for the figures and their readings.

They read a :class:`~mlid.study.StudySummary`: the statistics over runs of the FRFs (Figs.
9-10) from the moments accumulated chunk by chunk, the others (medians, percentiles, shares)
from the per-run scalars it keeps.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.pilot_model import PilotModelParameters
from mlid.study import RESPONSES, STATISTICS, StudyResult, StudySummary

__all__ = [
    "STD_AGREEMENT",
    "SWEEP_STATISTICS",
    "Z99",
    "Sweep",
    "at_bound_fraction",
    "bias_and_interval",
    "failed_runs",
    "interval_95",
    "median_fit_frf",
    "no_crossover_runs",
    "on_upper_bound",
    "std_agreement",
    "std_over_runs",
    "true_frf",
]

#: A remnant sweep (Figs. 14-15): (remnant ratio, study) pairs, ascending ratio.
Sweep = Sequence[tuple[float, StudyResult]]

#: Two-sided 99 % quantile of the normal distribution: Fig. 10's interval is +-Z99 sample std.
Z99 = 2.576

#: Fig. 15's statistics: those of Eq. (A1) (not the open-loop ones), per response function.
SWEEP_STATISTICS = [(s, resp) for resp in RESPONSES for s in STATISTICS if not s.loop]

#: Fig. 9 reads "agrees" as analytic/sample std within this fraction of 1 at every frequency.
STD_AGREEMENT = 0.10


def true_frf(omega: NDArray[np.float64]) -> dict[str, NDArray[np.complex128]]:
    """``Hpe`` and ``Hpx`` of the simulated pilot (Table 1) at ``omega``.

    Parameters
    ----------
    omega : ndarray
        Frequencies [rad/s].
    """
    p = PilotModelParameters()
    return {"Hpe": p.Hpe(omega), "Hpx": p.Hpx(omega)}


def std_over_runs(
    runs: StudySummary, method: str, resp: str
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Fig. 9: mean analytic std of ``|H|`` and the sample std of ``|H|`` over runs.

    Parameters
    ----------
    runs : StudySummary
        The study's runs, with the moments of ``|H|`` and of its analytic std (Eqs. 5, 7, 16)
        accumulated over them (:class:`~mlid.study.MagnitudeMoments`).
    method, resp : str
        A key of ``runs.methods``; ``"Hpe"`` or ``"Hpx"``.

    Returns
    -------
    analytic, sample : ndarray, shape (m,)
        Per input frequency [control unit / rad].
    """
    moments = runs.methods[method].moments[resp]  # over the runs that went through
    return moments.mean_std, moments.sample_std


def std_agreement(runs: StudySummary) -> dict[str, dict[str, Any]]:
    """Fig. 9 in numbers: analytic over sample std per method and response (``"fc_Hpe"``, ...).

    Parameters
    ----------
    runs : StudySummary
        At least two runs that did not fail (for a sample std).
    """
    out = {}
    for m in runs.methods:
        for resp in RESPONSES:
            analytic, sample = std_over_runs(runs, m, resp)
            ratio = analytic / sample
            out[f"{m}_{resp}"] = {
                "analytic_over_sample_min": float(ratio.min()),
                "analytic_over_sample_max": float(ratio.max()),
                "within_10_percent": bool(np.all(np.abs(ratio - 1) <= STD_AGREEMENT)),
                "ratio": ratio.tolist(),
            }
    return out


def bias_and_interval(
    runs: StudySummary, method: str, resp: str
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Fig. 10: mean bias of ``|H|`` and the half-width of the 99 % interval of ``|H|``.

    Parameters
    ----------
    runs : StudySummary
        The study's runs (the bias is against the simulated pilot, Table 1; failed runs
        left out).
    method, resp : str
        The method (a key of ``runs.methods``) and the response function.

    Returns
    -------
    bias, half_width : ndarray, shape (m,)
        ``mean |H| - |H_true|`` and ``Z99`` sample standard deviations [control unit / rad].
    """
    moments = runs.methods[method].moments[resp]
    bias = moments.mean_mag - np.abs(true_frf(runs.omega)[resp])
    return bias, Z99 * moments.sample_std


def median_fit_frf(
    runs: StudySummary, method: str, omega: NDArray[np.float64]
) -> dict[str, NDArray[np.complex128]]:
    """Fig. 11: ``Hpe``, ``Hpx`` of the pilot model with the median fitted parameters.

    Parameters
    ----------
    runs : StudySummary
        The study's runs with their fitted parameters.
    method : str
        Whose fits (a key of ``runs.methods``).
    omega : ndarray
        Frequencies [rad/s].
    """
    from identification.fit import pilot_model_frf

    theta = np.nanmedian(runs.methods[method].theta, axis=0)
    return dict(zip(RESPONSES, pilot_model_frf(theta, omega), strict=True))


def interval_95(values: NDArray[np.float64]) -> tuple[float, float, float]:
    """Figs. 12-13: mean and the 2.5-97.5 percentile interval of the finite ``values``.

    Parameters
    ----------
    values : ndarray
        One value per run (NaN for runs without one).

    Returns
    -------
    mean, low, high : float
    """
    v = values[np.isfinite(values)]
    lo, hi = np.percentile(v, [2.5, 97.5])
    return float(np.mean(v)), float(lo), float(hi)


def on_upper_bound(runs: StudySummary, method: str, name: str) -> NDArray[np.bool_]:
    """Which runs' fitted ``name`` ends on its upper fit bound, shape (runs,).

    Parameters
    ----------
    runs : StudySummary
        The study's runs with their fitted parameters.
    method, name : str
        Whose fits; a parameter of ``FIT_PARAMETER_NAMES``, whose bound is
        ``identification.fit``'s ``DEFAULT_BOUNDS`` (the study fits with the defaults),
        within ``FitSettings.bound_tolerance`` of the range.
    """
    from identification.fit import FitSettings
    from identification.pilot_model import FIT_PARAMETER_NAMES

    sides = FitSettings().bound_sides(runs.methods[method].theta)
    return sides[:, FIT_PARAMETER_NAMES.index(name)] == 1


def at_bound_fraction(runs: StudySummary, method: str, name: str) -> float:
    """Share of the fits (failed runs left out) whose ``name`` ends on a bound of the fit.

    Either bound, as ``MethodRuns.on_bound`` flags it (``FitSettings.bound_tolerance``).

    Parameters
    ----------
    runs : StudySummary
        The study's runs with their fitted parameters.
    method, name : str
        Whose fits; a parameter of ``FIT_PARAMETER_NAMES``.
    """
    from identification.pilot_model import FIT_PARAMETER_NAMES

    ok = ~runs.failed
    if not np.any(ok):
        return float("nan")
    flags = runs.methods[method].on_bound[ok, FIT_PARAMETER_NAMES.index(name)]
    return float(np.mean(flags))


def failed_runs(runs: StudySummary) -> dict[str, Any]:
    """Runs that failed (NaN rows): ``{"total": n, "by_reason": {reason: n}, "runs": [...]}``.

    ``runs`` lists the first 20 failed runs' indices in the study with reason and message.

    Parameters
    ----------
    runs : StudySummary
        The study's runs with their status (:data:`mlid.study.results.RUN_STATUS`).
    """
    from mlid.study.results import RUN_STATUS

    rows = np.flatnonzero(runs.failed)
    return {
        "total": int(rows.size),
        "by_reason": runs.failed_by_reason(),
        "runs": [
            {
                "run": int(i),
                "reason": RUN_STATUS[int(runs.status[i])],
                "message": runs.failures[int(i)],
            }
            for i in rows[:20]
        ],
    }


def no_crossover_runs(runs: StudySummary) -> list[tuple[str, str, str, int]]:
    """Runs without a crossover in the band (Fig. 13), per method, stage and response.

    Parameters
    ----------
    runs : StudySummary
        The study's runs (a run without a crossover has ``omega_c`` NaN).

    Returns
    -------
    list of (method, stage, response, count)
        ``stage`` is ``"identified"`` or ``"fitted"``; failed runs (NaN rows) not counted.
    """
    out = []
    ok = ~runs.failed
    for m, mr in runs.methods.items():
        for stage in ("identified", "fitted"):
            for r in RESPONSES:
                k = int(np.sum(~np.isfinite(getattr(mr, stage)[r].omega_c[ok])))
                out.append((m, stage, r, k))
    return out
