"""Checks of the signals and sample times that every identification method receives.

One set of checks, one exception type (:class:`SignalError`), one wording: the FC method, the
ARX/PEM models, the metrics and the episode reader all call these, so the same bad input gets
the same message wherever it enters.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.errors import InputError

__all__ = [
    "SignalError",
    "as_signal",
    "check_dt",
    "check_not_constant",
    "check_number",
    "check_same_shape",
]


class SignalError(InputError):
    """A signal or sample time that cannot be identified from (shape, NaN, constant, dt)."""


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
        (or ``error``) For complex values, another number of dimensions, too few samples, NaN
        or infinity.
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
    if not np.isfinite(arr).all():
        bad = int(arr.size - np.count_nonzero(np.isfinite(arr)))
        raise error(
            f"signal {name!r} contains {bad} NaN or infinite values; expected finite samples"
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
    scale = np.max(np.abs(arr), axis=-1)
    flat = np.ptp(arr, axis=-1) <= rtol * np.maximum(scale, 1e-300)
    if rtol == 0.0:
        flat = np.ptp(arr, axis=-1) == 0
    if np.any(flat):
        where = "" if arr.ndim == 1 else f" in run(s) {np.flatnonzero(flat)[:5].tolist()}"
        raise error(f"signal {name!r} is constant{where}; expected a recorded, varying signal")
