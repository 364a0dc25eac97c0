"""Multisine forcing-function definitions (seed paper Sec. III.C, Table 2).

A multisine is a sum of sines whose frequencies are integer multiples ``k`` of the base
frequency ``omega0 = 2 pi / period``. With the measurement window an integer number of
``period`` long, every component has an integer number of periods in the window and its DFT
has no leakage at the input frequencies.

This module lives in :mod:`identification` (not :mod:`mlid_env`) because recorded episodes
carry their forcing-function definitions, and the identification toolkit must read them
without importing the environment. It holds no experiment's numbers: the period is always the
caller's (the paper's Table 2 multisines, on 81.92 s, are ``mlid_env.forcing``'s).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.errors import InputError
from identification.jsonio import to_jsonable

__all__ = ["Multisine", "MultisineError"]


class MultisineError(InputError):
    """A multisine definition that cannot be used (bins, amplitudes, phases, period)."""


def _as_1d_float(name: str, value: ArrayLike) -> NDArray[np.float64]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"Multisine {name} must be a sequence of numbers; got {value!r}") from exc
    if arr.ndim != 1:
        raise MultisineError(f"Multisine {name} must be one-dimensional; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise MultisineError(f"Multisine {name} must be finite; got {arr}")
    return arr


@dataclass(frozen=True, eq=False)
class Multisine:
    r"""A sum of sines on an integer-period frequency grid.

    .. math:: f(t) = \sum_i A_i \sin(k_i \omega_0 t + \phi_i), \qquad
              \omega_0 = 2\pi / T_m

    Parameters
    ----------
    k : array_like of int, shape (m,)
        Number of periods of each component in ``period``; positive, distinct integers.
    amplitude : array_like, shape (m,)
        Amplitudes ``A_i`` in the unit of the signal (rad for the roll task); non-negative.
    phase : array_like, shape (m,), optional
        Phases ``phi_i`` [rad]; zeros by default (the paper uses no random phase).
    period : float
        Measurement time ``T_m`` [s] on which the frequencies are integer multiples (81.92 s
        in the paper's Table 2). Required: a recording's forcing functions have their own
        period, and no default could be right for them. (It follows the optional ``phase``,
        so Python cannot mark it required in the signature; leaving it out raises
        ``TypeError``.)

    Raises
    ------
    TypeError
        For a missing ``period`` or values that are not numbers.
    MultisineError
        For bins that are not distinct positive integers, negative amplitudes, arrays of
        different lengths, or a period that is not positive and finite.

    Examples
    --------
    >>> ms = Multisine(k=[5, 8], amplitude=[0.1, 0.2], period=81.92)
    >>> round(float(ms.omega[0]), 4)
    0.3835
    >>> float(ms(0.0))
    0.0
    """

    k: NDArray[np.int64]
    amplitude: NDArray[np.float64]
    phase: NDArray[np.float64] = field(default=None)  # type: ignore[assignment]
    # None only as the marker of a missing argument: __post_init__ refuses it.
    period: float = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        k_float = _as_1d_float("k", self.k)
        if np.any(k_float != np.round(k_float)) or np.any(k_float < 1):
            raise MultisineError(f"Multisine k must be positive integers; got {k_float}")
        k = k_float.astype(np.int64)
        if len(np.unique(k)) != len(k):
            raise MultisineError(f"Multisine k must be distinct; got {k}")
        amplitude = _as_1d_float("amplitude", self.amplitude)
        if amplitude.shape != k.shape:
            raise MultisineError(
                f"Multisine amplitude must have one entry per k ({k.size}); got {amplitude.size}"
            )
        if np.any(amplitude < 0):
            raise MultisineError(f"Multisine amplitude must be non-negative; got {amplitude}")
        phase = (
            np.zeros_like(amplitude) if self.phase is None else _as_1d_float("phase", self.phase)
        )
        if phase.shape != k.shape:
            raise MultisineError(
                f"Multisine phase must have one entry per k ({k.size}); got {phase.size}"
            )
        if self.period is None:
            raise TypeError(
                "Multisine needs period=..., the time [s] on which its frequencies are integer "
                "multiples k of 2 pi / period (81.92 s for the paper's Table 2)"
            )
        if isinstance(self.period, (bool, np.bool_)) or not isinstance(
            self.period, (int, float, np.integer, np.floating)
        ):
            raise TypeError(f"Multisine period must be a number of seconds; got {self.period!r}")
        if not np.isfinite(self.period) or self.period <= 0:
            raise MultisineError(
                f"Multisine period must be positive and finite [s]; got {self.period}"
            )
        for name, arr in (("k", k), ("amplitude", amplitude), ("phase", phase)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "period", float(self.period))

    @property
    def omega0(self) -> float:
        """Base frequency ``2 pi / period`` [rad/s]."""
        return 2.0 * np.pi / self.period

    @property
    def omega(self) -> NDArray[np.float64]:
        """Component frequencies ``k omega0`` [rad/s], shape (m,)."""
        return self.k * self.omega0

    def __len__(self) -> int:
        return int(self.k.size)

    def _argument(self, t: ArrayLike) -> NDArray[np.float64]:
        """``k_i omega0 t + phi_i``, shape ``t.shape + (m,)``."""
        return np.multiply.outer(np.asarray(t, dtype=float), self.omega) + self.phase

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        """The multisine's value ``f(t)`` (unit of the amplitudes).

        Parameters
        ----------
        t : array_like
            Times [s], any shape; the result has the same shape.
        """
        return np.sin(self._argument(t)) @ self.amplitude

    def derivative(self, t: ArrayLike) -> NDArray[np.float64]:
        """The time derivative ``df/dt`` [unit of the amplitudes / s].

        Parameters
        ----------
        t : array_like
            Times [s], any shape; the result has the same shape.
        """
        return np.cos(self._argument(t)) @ (self.amplitude * self.omega)

    def with_phase(self, phase: ArrayLike) -> Multisine:
        """A copy with other phases.

        Parameters
        ----------
        phase : array_like, shape (m,)
            New phases ``phi_i`` [rad].
        """
        return Multisine(self.k, self.amplitude, phase, self.period)

    def scaled(self, gain: float) -> Multisine:
        """A copy with all amplitudes multiplied by ``gain``.

        Parameters
        ----------
        gain : float
            Factor [-], ``>= 0`` (0 gives a silent multisine on the same grid).
        """
        return Multisine(self.k, self.amplitude * gain, self.phase, self.period)

    def rms(self) -> float:
        """Root-mean-square value over one period, ``sqrt(sum A^2 / 2)``."""
        return float(np.sqrt(np.sum(self.amplitude**2) / 2.0))

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python representation (JSON-ready): ``k``, ``amplitude``, ``phase``, ``period``."""
        return to_jsonable(
            {"k": self.k, "amplitude": self.amplitude, "phase": self.phase, "period": self.period}
        )

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Multisine:
        """Inverse of :meth:`to_dict`.

        Parameters
        ----------
        d : dict
            ``k``, ``amplitude`` and ``period`` [s] (all required), ``phase`` [rad] optional.

        Raises
        ------
        MultisineError
            Naming the missing keys.
        """
        missing = {"k", "amplitude", "period"} - set(d)
        if missing:
            raise MultisineError(
                f"Multisine definition lacks {sorted(missing)}; got keys {sorted(d)}"
            )
        return cls(d["k"], d["amplitude"], d.get("phase"), float(d["period"]))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Multisine):
            return NotImplemented
        return (
            np.array_equal(self.k, other.k)
            and np.array_equal(self.amplitude, other.amplitude)
            and np.array_equal(self.phase, other.phase)
            and self.period == other.period
        )

    def __hash__(self) -> int:
        return hash((self.k.tobytes(), self.amplitude.tobytes(), self.phase.tobytes(), self.period))

    def __repr__(self) -> str:
        return f"Multisine(k={self.k.tolist()}, period={self.period}, rms={self.rms():.4g})"
