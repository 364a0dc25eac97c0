"""Checks of the signals and sample times that every identification method receives.

One set of checks, one exception type (:class:`SignalError`), one wording: the FC method, the
ARX/PEM models, the metrics and the episode reader all call these, so the same bad input gets
the same message wherever it enters.

Plausibility. Beyond what can be computed at all, two checks say what a tracking experiment
can be (a manual-control loop of crossover near 1-5 rad/s, its angles in radians):

* the sample time ``dt`` lies in :data:`DT_RANGE`, 1e-4 s to 1 s. Longer is refused
  (:func:`check_dt_plausible`): at 1 s the Nyquist frequency is 3.1 rad/s, at the crossover
  itself, and ``dt = 10 s`` is the signature of ``t`` in milliseconds. Shorter is a
  :class:`SignalWarning` only: 10 kHz acquisition exists, if rarely;
* the RMS of an angle (``ft``, ``e``, ``x``) stays below :data:`ANGLE_RMS_LIMIT`, 2 rad
  (115 deg): a larger one in a tracking task suggests degrees, and is a
  :class:`SignalWarning` naming the signal and its RMS (:func:`warn_if_degrees`), not an
  error, since a recording in other units (a position in metres) could be there. The check
  does not see small angles in degrees: the paper's target, 0.065 rad RMS, is 3.7 "rad" in
  degrees and is caught; a target below 2 deg RMS would not be.

Magnitude. Values above :data:`MAX_MAGNITUDE` (1e150) are refused by :func:`as_signal`: their
squares, the powers and spectra every method computes, overflow double precision.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.compiled import read_only_float64
from identification.errors import InputError

__all__ = [
    "ANGLE_RMS_LIMIT",
    "DT_RANGE",
    "MAX_MAGNITUDE",
    "SignalError",
    "SignalWarning",
    "as_signal",
    "check_dt",
    "check_dt_plausible",
    "check_not_constant",
    "check_number",
    "check_same_shape",
    "run_ranges",
    "warn_if_degrees",
]

#: Sample times a tracking experiment can have [s]: 10 kHz to 1 Hz.
DT_RANGE: tuple[float, float] = (1e-4, 1.0)

#: The RMS above which an angle [rad] looks like degrees: 2 rad (115 deg).
ANGLE_RMS_LIMIT = 2.0

#: The largest magnitude a sample may have: squares of larger values overflow float64.
MAX_MAGNITUDE = 1e150


class SignalError(InputError):
    """A signal or sample time that cannot be identified from (shape, NaN, constant, dt)."""


class SignalWarning(UserWarning):
    """A signal or sample time that can be computed with but is implausible for tracking."""


def check_dt_plausible(dt: float, error: type[Exception] = SignalError) -> float:
    """Refuse a sample time ``dt`` [s] above :data:`DT_RANGE`, warn below it.

    Parameters
    ----------
    dt : float
        The sample time [s], already positive and finite (:func:`check_dt`).
    error : type of Exception
        The exception raised for a ``dt`` above 1 s.

    Raises
    ------
    SignalError
        (or ``error``) For ``dt`` > 1 s, naming ``t`` in milliseconds as the likely cause.

    Warns
    -----
    SignalWarning
        For ``dt`` < 1e-4 s.
    """
    low, high = DT_RANGE
    if dt > high:
        raise error(
            f"dt = {dt:g} s (the step of t) is longer than a tracking experiment samples "
            f"({low:g} s to {high:g} s): is t in milliseconds? give t and dt in seconds"
        )
    if dt < low:
        warnings.warn(
            f"dt = {dt:g} s (the step of t) is shorter than tracking experiments sample "
            f"({low:g} s to {high:g} s): is t in seconds?",
            SignalWarning,
            stacklevel=3,
        )
    return dt


def warn_if_degrees(name: str, arr: NDArray[np.float64], source: str = "") -> None:
    """Warn when the angle ``name`` (``ft``, ``e``, ``x`` [rad]) looks like degrees.

    Parameters
    ----------
    name : str
        The signal's name in the message.
    arr : ndarray, shape (samples,) or (runs, samples)
        Its samples [rad]; the evidence is the RMS over all of them.
    source : str
        What the signal came from (a file name), put before the message.

    Warns
    -----
    SignalWarning
        When the RMS exceeds :data:`ANGLE_RMS_LIMIT`.
    """
    rms = float(np.sqrt(np.mean(np.square(arr))))
    if rms > ANGLE_RMS_LIMIT:
        where = f"{source}: " if source else ""
        warnings.warn(
            f"{where}signal {name!r} has an RMS of {rms:.4g}, as an angle "
            f"{np.degrees(rms):.0f} deg "
            f"(a tracking task stays below {ANGLE_RMS_LIMIT:g} rad): it looks like degrees; "
            f"give angles in radians ({name} * pi / 180)",
            SignalWarning,
            stacklevel=3,
        )


def check_number(name: str, value: Any, *, low: float = -np.inf, strict: bool = False) -> float:
    """``value`` as a finite float ``>= low`` (``> low`` with ``strict``).

    Parameters
    ----------
    name : str
        The argument's name in messages.
    value : Any
        The value as given.
    low : float
        The lower bound.
    strict : bool
        Whether ``low`` itself is refused.

    Raises
    ------
    TypeError
        For something other than a real number.
    InputError
        (a ``ValueError``) For a value that is not finite or below the bound.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number; got {type(value).__name__} {value!r}")
    value = float(value)
    bad = (value <= low) if strict else (value < low)
    if not np.isfinite(value) or bad:
        relation = ">" if strict else ">="
        bound = "" if low == -np.inf and not strict else f" and {relation} {low:g}"
        raise InputError(f"{name} must be finite{bound}; got {value}")
    return value


def check_dt(dt: Any, error: type[Exception] = SignalError) -> float:
    """The sample time ``dt`` [s] as a float, checked to be a positive finite number.

    Parameters
    ----------
    dt : Any
        The sample time as given [s].
    error : type of Exception
        The exception raised for a bad value (a caller's own subclass of :class:`InputError`).

    Raises
    ------
    TypeError
        For something other than a real number.
    SignalError
        (or ``error``) For a value that is not positive and finite.
    """
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)):
        raise TypeError(f"dt must be a number of seconds; got {dt!r}")
    if not np.isfinite(dt) or dt <= 0:
        raise error(f"dt must be positive and finite [s]; got {dt}")
    return float(dt)


def as_signal(
    name: str, value: ArrayLike, *, min_samples: int = 4, error: type[Exception] = SignalError
) -> NDArray[np.float64]:
    """``value`` as a finite float array of shape (samples,) or (runs, samples).

    Parameters
    ----------
    name : str
        The signal's name in messages (``"u"``, ``"ft"``).
    value : array_like
        The samples.
    min_samples : int
        Fewest samples accepted.
    error : type of Exception
        The exception raised for a bad value.

    Raises
    ------
    TypeError
        For values that are not numeric.
    SignalError
        (or ``error``) For complex values, another number of dimensions, too few samples, no
        runs (shape (0, samples)), NaN or infinity, or a magnitude above :data:`MAX_MAGNITUDE`.
    """
    if np.iscomplexobj(value):
        raise error(f"signal {name!r} is complex; expected real samples")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"signal {name!r} must be numeric; got {type(value).__name__}") from exc
    if arr.ndim not in (1, 2):
        raise error(
            f"signal {name!r} must have shape (samples,) or (runs, samples); got {arr.shape}"
        )
    if arr.shape[-1] < min_samples:
        raise error(f"signal {name!r} needs at least {min_samples} samples; got {arr.shape[-1]}")
    if arr.shape[0] == 0:
        raise error(f"signal {name!r} has no runs: shape {arr.shape}; expected at least one row")
    # The largest and smallest values, no temporaries: NaN and infinity show in them (a
    # study checks millions of samples per chunk).
    lo, hi = run_ranges(arr)
    peak = max(float(hi.max()), -float(lo.min()))
    if not np.isfinite(peak):
        bad = int(arr.size - np.count_nonzero(np.isfinite(arr)))
        raise error(
            f"signal {name!r} contains {bad} NaN or infinite values; expected finite samples"
        )
    if peak > MAX_MAGNITUDE:
        raise error(
            f"signal {name!r} has values up to {peak:.3g} in magnitude; expected below "
            f"{MAX_MAGNITUDE:g} (the squares of larger values overflow double precision: a "
            "unit or scaling error?)"
        )
    return arr


def check_same_shape(
    arrays: Mapping[str, NDArray[np.float64]], error: type[Exception] = SignalError
) -> tuple[int, ...]:
    """The common shape of ``arrays`` (name -> array); ``error`` names each shape if they differ."""
    shapes = {name: a.shape for name, a in arrays.items()}
    if len(set(shapes.values())) != 1:
        raise error(f"signals must all have the same shape; got {shapes}")
    return next(iter(shapes.values()))


def check_not_constant(
    name: str,
    arr: NDArray[np.float64],
    *,
    rtol: float = 0.0,
    error: type[Exception] = SignalError,
) -> None:
    """Refuse a signal that is constant (in any run): nothing can be identified from it.

    Parameters
    ----------
    name : str
        The signal's name in messages.
    arr : ndarray, shape (samples,) or (runs, samples)
        The samples.
    rtol : float
        A run counts as constant when its peak-to-peak range is at most ``rtol`` times its
        largest magnitude (0: exactly constant).
    error : type of Exception
        The exception raised.
    """
    arr = np.asarray(arr, dtype=float)
    if rtol == 0.0:
        flat = ~_varies(arr)
    else:
        lo, hi = run_ranges(arr)
        scale = np.maximum(np.maximum(hi, -lo), 1e-300)
        flat = hi - lo <= rtol * scale
    if np.any(flat):
        where = "" if arr.ndim == 1 else f" in run(s) {np.flatnonzero(flat)[:5].tolist()}"
        raise error(f"signal {name!r} is constant{where}; expected a recorded, varying signal")


def run_ranges(arr: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Each run's smallest and largest sample: ``arr.min(axis=-1)``, ``arr.max(axis=-1)``.

    The same values as numpy's (NaN for a run that holds one), with the layouts of a
    simulation's signals read once: a ``(runs, samples)`` view of time-major memory (the
    recorded ``(samples, runs)`` array transposed) in one compiled pass over memory in order
    (8-10 ms for 1,000 x 8,192 samples, numpy 15 ms along the strided axis); a row broadcast to
    every run (stride 0: the forcing functions shared by all runs) once, not once per run.

    Parameters
    ----------
    arr : ndarray of float64, shape (samples,) or (runs, samples)
        The samples.

    Returns
    -------
    lo, hi : ndarray
        Shape ``arr.shape[:-1]`` (numpy scalars for one run; read-only broadcast views for a
        broadcast row).
    """
    if arr.ndim == 2 and arr.shape[0] > 1:
        if arr.strides[0] == 0:
            lo, hi = run_ranges(arr[:1])
            return np.broadcast_to(lo, arr.shape[:1]), np.broadcast_to(hi, arr.shape[:1])
        if arr.T.flags.c_contiguous and arr.dtype == np.float64 and arr.size:
            lo, hi = np.empty(arr.shape[0]), np.empty(arr.shape[0])
            if _time_major_ranges(read_only_float64(arr.T), lo, hi):
                return lo, hi
            # A NaN or infinity: numpy's own reduction says where (an error follows).
    return arr.min(axis=-1), arr.max(axis=-1)


@numba.njit(cache=True, nogil=True)
def _time_major_ranges(
    t: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64]
) -> bool:
    """Per-column minimum and maximum of ``t`` (samples, runs) into ``lo``, ``hi``; False if
    a sample is NaN or infinite (``v - v`` is then NaN), when ``lo``, ``hi`` are not used."""
    n, runs = t.shape
    bad = np.zeros(runs)
    for r in range(runs):
        lo[r] = t[0, r]
        hi[r] = t[0, r]
    for k in range(1, n):
        for r in range(runs):
            v = t[k, r]
            lo[r] = v if v < lo[r] else lo[r]
            hi[r] = v if v > hi[r] else hi[r]
            bad[r] += v - v
    for r in range(runs):
        if bad[r] != 0.0 or t[0, r] - t[0, r] != 0.0:
            return False
    return True


def _varies(arr: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether each run holds a sample other than its first (NaN counts as other, as in
    ``max != min`` for runs of two or more samples): compiled and stopping at the first
    sample that differs in every run (the second, for any recorded signal), where ``max``
    and ``min`` read every sample."""
    if arr.ndim == 2 and arr.shape[0] > 1 and arr.strides[0] == 0:
        return np.broadcast_to(_varies(arr[:1]), arr.shape[:1])
    if arr.ndim == 2 and arr.T.flags.c_contiguous and arr.dtype == np.float64 and arr.size:
        return _time_major_varies(read_only_float64(arr.T))
    rows = read_only_float64(arr.reshape(-1, arr.shape[-1]))
    return _run_major_varies(rows).reshape(arr.shape[:-1])


@numba.njit(cache=True, nogil=True)
def _time_major_varies(t: NDArray[np.float64]) -> NDArray[np.bool_]:
    n, runs = t.shape
    varies = np.zeros(runs, dtype=np.bool_)
    left = runs
    for k in range(1, n):
        if left == 0:
            break
        for r in range(runs):
            if not varies[r] and not t[k, r] == t[0, r]:
                varies[r] = True
                left -= 1
    return varies


@numba.njit(cache=True, nogil=True)
def _run_major_varies(x: NDArray[np.float64]) -> NDArray[np.bool_]:
    runs, n = x.shape
    varies = np.zeros(runs, dtype=np.bool_)
    for r in range(runs):
        for k in range(1, n):
            if not x[r, k] == x[r, 0]:
                varies[r] = True
                break
    return varies
