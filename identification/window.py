"""The measurement window of a record: a whole number of forcing periods, the run-in dropped.

The Fourier-coefficient method needs a window of a whole number of periods of the forcing
functions, so that every input line falls on a DFT bin without leakage (Nieuwenhuizen et al.
(2008), Sec. III.C); a lab's trial is usually longer (a run-in, then the periods measured).
:func:`select_window` cuts the **last** whole number of periods from the record, the period
taken, in this order, from the episode's forcing-function definitions, from the caller, or
from the signals themselves (:func:`detect_period`). What was chosen, and how the period was
found, comes back as :class:`WindowInfo` and in the window's ``metadata["window"]``.

Period detection
----------------
A forcing function of period ``P`` repeats: ``f(t + P) = f(t)``. :func:`detect_period`
computes, for every lag ``L`` (in samples) at which the record overlaps itself by at least
:data:`MIN_OVERLAP` of ``L`` (and 32 samples), the normalised repeat error

.. math:: r(L) = \\sqrt{\\frac{\\sum_j (f_{j+L} - f_j)^2}{\\sum_j f_{j+L}^2 + f_j^2}}

(``f`` with its mean removed; 0 for an exact repeat, about 1 for unrelated samples, and
``sqrt(1 - cos(w L dt))`` for one sine), for ``ft`` and ``fd`` alike, and takes the larger of
the two. The period is the smallest lag, beyond the lags at which the signals have not yet
changed (below the first lag with ``r >= 0.5``), that is a local minimum of ``r`` within a factor
3 of the smallest minimum and below ``rtol`` (:data:`REPEAT_RTOL`, 0.25: noise and quantisation
up to about 20 % of the signal pass, forcing functions that are not periodic in the record
give ``r`` near 1). A parabola through ``r^2`` at the lag and its neighbours places the repeat
between samples (``r^2`` is quadratic in a small shift); a period within
:data:`SAMPLE_TOL` of a whole number of samples is returned as that whole number times ``dt``.

A record of one period or less holds no repeat, and a period cannot be told from it (any
record is one period of its own periodic extension): give the period, or forcing-function
definitions, instead.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.checks import check_dt
from identification.episode import Episode
from identification.errors import InputError
from identification.multisine import Multisine

__all__ = [
    "MIN_OVERLAP",
    "REPEAT_RTOL",
    "SAMPLE_TOL",
    "WindowError",
    "WindowInfo",
    "detect_period",
    "repeat_error",
    "select_window",
]

#: Largest normalised repeat error ``r`` at which a lag counts as a period [-].
REPEAT_RTOL = 0.25
#: How far [samples] a window of whole periods may be from a whole number of samples.
SAMPLE_TOL = 0.1
#: Least overlap of the record with itself, as a fraction of the lag, for a lag to be tested.
MIN_OVERLAP = 0.05
_MIN_OVERLAP_SAMPLES = 32
_RISE = 0.5  # r at which the signals count as changed (lags below the first such are skipped)


class WindowError(InputError):
    """A record from which no window of whole forcing periods can be cut (or no period found)."""


@dataclass(frozen=True)
class WindowInfo:
    """What :func:`select_window` cut from a record.

    Attributes
    ----------
    start : float
        Time of the window's first sample in the record's ``t`` [s].
    period : float
        Forcing period [s].
    periods : int
        Number of whole periods in the window.
    samples : int
        Samples in the window.
    dropped : int
        Samples of the record before the window (the run-in).
    source : str
        How the period was found: ``"definitions"`` (the episode's forcing-function
        definitions), ``"given"`` or ``"detected"`` (:func:`detect_period`).
    """

    start: float
    period: float
    periods: int
    samples: int
    dropped: int
    source: str

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python representation (JSON-ready)."""
        return asdict(self)


def _forcing(name: str, f: ArrayLike) -> NDArray[np.float64]:
    """``f`` as one mean-free record (the mean over runs of a 2-D signal)."""
    arr = np.asarray(f, dtype=float)
    if arr.ndim == 2:
        arr = arr.mean(axis=0)  # the forcing functions of all runs, one period as any of them
    if arr.ndim != 1 or arr.size < 4 or not np.isfinite(arr).all():
        raise WindowError(
            f"{name} must be finite samples of shape (samples,) or (runs, samples), at least 4; "
            f"got shape {np.shape(f)}"
        )
    arr = arr - arr.mean()
    if not np.any(arr):
        raise WindowError(f"{name} is constant: no period can be found in it")
    return arr


def repeat_error(f: ArrayLike) -> NDArray[np.float64]:
    """The normalised repeat error ``r(L)`` of one record at every lag (module docstring).

    Parameters
    ----------
    f : array_like, shape (samples,)
        The record (any unit; the mean is removed).

    Returns
    -------
    ndarray, shape (samples,)
        ``r[L]`` for ``L = 0 ... samples - 1`` [-]; ``r[0] = 0``. Computed from one FFT
        autocorrelation, so it carries rounding of about ``1e-8`` for an exact repeat.
    """
    g = _forcing("f", f)
    n = g.size
    spec = np.fft.rfft(g, 2 * n)
    cross = np.fft.irfft(np.abs(spec) ** 2, 2 * n)[:n]  # sum_j g[j + L] g[j]
    energy = np.concatenate([[0.0], np.cumsum(g**2)])
    lag = np.arange(n)
    both = (energy[n] - energy[lag]) + energy[n - lag]  # sum g[L:]^2 + sum g[:-L]^2
    with np.errstate(invalid="ignore", divide="ignore"):
        r2 = np.clip((both - 2 * cross) / both, 0.0, None)
    return np.sqrt(np.nan_to_num(r2))


def _exact_r2(g: NDArray[np.float64], lag: int) -> float:
    """``r(lag)^2`` summed directly (no FFT rounding)."""
    a, b = g[lag:], g[: g.size - lag]
    return float(np.sum((a - b) ** 2) / (np.sum(a**2) + np.sum(b**2)))


def detect_period(ft: ArrayLike, fd: ArrayLike, dt: float, *, rtol: float = REPEAT_RTOL) -> float:
    """The period [s] at which both forcing functions repeat (module docstring).

    Parameters
    ----------
    ft, fd : array_like, shape (samples,) or (runs, samples)
        Target and disturbance forcing functions as recorded (several runs are averaged).
    dt : float
        Sample time [s].
    rtol : float
        Largest normalised repeat error [-] that counts as a repeat (:data:`REPEAT_RTOL`).

    Returns
    -------
    float
        The period [s]: a whole number of samples times ``dt`` when within
        :data:`SAMPLE_TOL` of one, else the fractional repeat found.

    Raises
    ------
    WindowError
        For signals of another length or shape, constant signals, or no lag at which both
        repeat within ``rtol``: the record is at most one period (plus the overlap needed) or
        the forcing functions are not periodic, not harmonics of one base period.
    """
    dt = check_dt(dt, error=WindowError)
    g = {name: _forcing(name, f) for name, f in (("ft", ft), ("fd", fd))}
    n = g["ft"].size
    if g["fd"].size != n:
        raise WindowError(f"ft and fd must have as many samples; got {n} and {g['fd'].size}")
    r = np.maximum(repeat_error(g["ft"]), repeat_error(g["fd"]))
    lags = np.arange(n)
    testable = (n - lags >= np.maximum(_MIN_OVERLAP_SAMPLES, MIN_OVERLAP * lags)) & (lags > 0)
    risen = np.flatnonzero(r >= _RISE)
    last = int(np.flatnonzero(testable)[-1]) if testable.any() else 0
    first = int(risen[0]) if risen.size else n
    record = f"a record of {n * dt:.6g} s"
    if first >= last:
        raise WindowError(
            f"ft and fd do not repeat within {record}: it holds at most one period, or they "
            f"are not periodic; give the period (period=..., [s]) or forcing definitions"
        )
    inner = np.arange(first, last)
    local = inner[(r[inner] <= r[inner - 1]) & (r[inner] <= r[inner + 1])]
    best = float(r[local].min()) if local.size else math.inf
    if not best <= rtol:
        at = inner[np.argmin(r[inner])]
        raise WindowError(
            f"ft and fd do not repeat within {record}: the smallest repeat error is "
            f"{float(r[at]):.3g} (lag {at * dt:.6g} s), above {rtol:g}. They are not periodic "
            "in the record, or not harmonics of one base period, or the record is shorter "
            "than one period plus 5 %; give the period (period=..., [s])"
        )
    lag = int(local[r[local] <= max(3 * best, 1e-6)][0])
    r2 = [max(_exact_r2(g[s], lag + d) for s in g) for d in (-1, 0, 1)]
    curve = r2[0] - 2 * r2[1] + r2[2]
    shift = 0.5 * (r2[0] - r2[2]) / curve if curve > 0 else 0.0
    if abs(shift) <= SAMPLE_TOL:
        return lag * dt
    return (lag + float(np.clip(shift, -1, 1))) * dt


def _defined_period(episode: Episode) -> float | None:
    """The common period [s] of the episode's forcing-function definitions, if any."""
    periods = [ms.period for ms in (episode.target, episode.disturbance) if ms is not None]
    if not periods:
        return None
    if len(periods) == 1 or math.isclose(periods[0], periods[1], rel_tol=1e-12):
        return periods[0]
    ratio = Fraction(periods[0] / periods[1]).limit_denominator(64)
    if not math.isclose(ratio.numerator / ratio.denominator, periods[0] / periods[1]):
        raise WindowError(
            f"the target and disturbance definitions have the periods {periods[0]:g} s and "
            f"{periods[1]:g} s, which have no common period (not a ratio of integers up to 64)"
        )
    return periods[0] * ratio.denominator  # = periods[1] * ratio.numerator


def _period(episode: Episode, period: float | None) -> tuple[float, str]:
    """The period [s] and how it was found (definitions, given, detected)."""
    if period is not None:
        if isinstance(period, bool) or not isinstance(period, (int, float, np.floating)):
            raise TypeError(f"period must be a number of seconds; got {period!r}")
        if not math.isfinite(period) or period <= 0:
            raise WindowError(f"period must be positive and finite [s]; got {period}")
    defined = _defined_period(episode)
    if defined is not None:
        if period is not None and not math.isclose(period, defined, rel_tol=1e-9):
            raise WindowError(
                f"period={period:g} s differs from the {defined:g} s of the episode's "
                "forcing-function definitions; leave period out or correct the definitions"
            )
        return defined, "definitions"
    if period is not None:
        return float(period), "given"
    return detect_period(episode.ft, episode.fd, episode.dt), "detected"


def _shifted(ms: Multisine | None, start: float) -> Multisine | None:
    """``ms`` with phases for a time axis that starts ``start`` [s] later."""
    if ms is None or start == 0:
        return ms
    return ms.with_phase(np.mod(ms.phase + ms.omega * start, 2 * np.pi))


def select_window(
    episode: Episode, *, period: float | None = None, periods: int | None = None
) -> tuple[Episode, WindowInfo]:
    """The last whole number of forcing periods of ``episode``, the run-in dropped.

    Parameters
    ----------
    episode : Episode
        The record (one or several runs).
    period : float, optional
        The forcing period [s]; used when the episode has no forcing-function definitions
        (with them it must agree). Without either it is detected (:func:`detect_period`).
    periods : int, optional
        Number of periods to keep, counted from the end; by default as many as fit.

    Returns
    -------
    Episode
        The window: signals of its samples, ``t`` from 0, forcing-function definitions with
        their phases for the window's time axis, ``metadata["window"]`` = the info.
    WindowInfo
        What was cut, and how the period was found.

    Raises
    ------
    WindowError
        For a record shorter than one period (or than ``periods``), a window of whole periods
        that is not a whole number of samples to within :data:`SAMPLE_TOL`, a ``period``
        that disagrees with the definitions, or no period found.
    """
    p, source = _period(episode, period)
    per = p / episode.dt  # samples per period
    fit = math.floor((episode.n_samples + SAMPLE_TOL) / per)
    record = f"the record of {episode.n_samples} samples ({episode.duration:.6g} s)"
    if fit < 1:
        raise WindowError(f"{record} is shorter than one forcing period ({p:.6g} s)")
    if periods is None:
        periods = fit
    if isinstance(periods, bool) or not isinstance(periods, (int, np.integer)) or periods < 1:
        raise WindowError(f"periods must be a whole number >= 1; got {periods!r}")
    if periods > fit:
        raise WindowError(f"{record} holds {fit} whole period(s) of {p:.6g} s; asked for {periods}")
    samples = periods * per
    if abs(samples - round(samples)) > SAMPLE_TOL:
        raise WindowError(
            f"{periods} period(s) of {p:.6g} s are {samples:.4f} samples at dt = "
            f"{episode.dt:g} s, not a whole number to within {SAMPLE_TOL} samples: the DFT "
            "of such a window leaks; resample, or choose another number of periods"
        )
    w = round(samples)
    drop = episode.n_samples - w
    start = float(episode.t[drop])
    info = WindowInfo(start, float(p), int(periods), w, drop, source)
    cut = {k: v[..., drop:] for k, v in episode.signals().items()}
    window = replace(
        episode,
        t=episode.t[drop:] - start,
        target=_shifted(episode.target, start),
        disturbance=_shifted(episode.disturbance, start),
        metadata={**episode.metadata, "window": info.to_dict()},
        **cut,
    )
    return window, info
