"""The roll-tracking task definition shared by the single and the vector environment.

:class:`TrackingTask` holds everything that defines a run (plant, sample time, forcing
functions, run-in and measurement lengths, observation layout) and validates it once, so that
:class:`~mlid_env.roll_tracking.RollTrackingEnv` and
:class:`~mlid_env.vector.RollTrackingVectorEnv` fly exactly the same loop;
:meth:`TrackingTask.plant` is the plant both step (:class:`~mlid_env.plant.DoubleIntegrator`,
the exact zero-order-hold discretisation of ``Hc = Kc / s^2``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.checks import check_number
from identification.multisine import Multisine
from identification.pilot_model import KC_DEFAULT
from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET
from mlid_env.plant import DoubleIntegrator

__all__ = ["MAX_DURATION", "PERIOD_RANGE", "RESET_OPTIONS", "TrackingTask"]

#: Keys accepted in ``reset(options=...)`` and their expected types.
RESET_OPTIONS: dict[str, tuple[type, ...]] = {
    "target": (Multisine,),
    "disturbance": (Multisine,),
    "run_in": (int, float, np.integer, np.floating),
    "measurement_time": (int, float, np.integer, np.floating),
    "random_phases": (bool, np.bool_),
}

#: The longest run-in and measurement window accepted [s]: an hour. Tracking runs last
#: minutes (the paper's 8.08 s + 81.92 s); a longer one is a unit or typing error, and its
#: forcing tables would not fit in memory (1e9 s at 100 Hz is 745 GiB).
MAX_DURATION = 3600.0

#: The forcing period accepted [s]: from 1 s (a base frequency of 6.3 rad/s, above the
#: crossover of any manual-control loop) to an hour (the longest run).
PERIOD_RANGE = (1.0, MAX_DURATION)


@dataclass(frozen=True)
class TrackingTask:
    """Definition of one roll-tracking condition.

    Parameters
    ----------
    target, disturbance : Multisine
        Forcing functions ``ft`` [rad] and ``fd`` [control unit]; Table 2 by default. Their
        period must lie in :data:`PERIOD_RANGE` (1 s to an hour).
    dt : float
        Sample time [s] (0.01 s, 100 Hz).
    Kc : float
        Plant gain of ``Hc = Kc / s^2``.
    run_in : float
        Run-in time before the measurement window [s] (8.08 s in the paper); in [0,
        :data:`MAX_DURATION`] and a whole number of samples.
    measurement_time : float or None
        Length of the measurement window [s]; ``None`` means one period of the forcing
        functions (81.92 s). Must be a positive whole number of forcing periods so that the
        DFT has no leakage at the input frequencies, and at most :data:`MAX_DURATION`.
    motion_cues : bool
        Append roll rate ``p`` [rad/s] and roll acceleration [rad/s^2] to the observation.
    error_rate : bool
        Append the error rate ``de/dt`` [rad/s] to the observation.
    control_weight : float
        Weight ``w_u`` of the control effort in the reward ``-(e^2 + w_u u^2)``; >= 0.
    max_control : float
        Control authority [control unit]: action ``a`` in [-1, 1] maps to ``u = max_control a``.
    random_phases : bool
        Draw the forcing-function phases uniformly at every reset from the env's ``np_random``.
        The flags accept Python and numpy booleans (``np.bool_``).
    """

    target: Multisine = PAPER_TARGET
    disturbance: Multisine = PAPER_DISTURBANCE
    dt: float = 0.01
    Kc: float = KC_DEFAULT
    run_in: float = 8.08
    measurement_time: float | None = None
    motion_cues: bool = False
    error_rate: bool = False
    control_weight: float = 0.0
    max_control: float = 2.0
    random_phases: bool = False

    def __post_init__(self) -> None:
        for name in ("target", "disturbance"):
            if not isinstance(getattr(self, name), Multisine):
                raise TypeError(
                    f"{name} must be a mlid Multisine; got {type(getattr(self, name)).__name__}"
                )
        if self.target.period != self.disturbance.period:
            raise ValueError(
                "target and disturbance must share one period; got "
                f"{self.target.period} s and {self.disturbance.period} s"
            )
        overlap = np.intersect1d(self.target.k, self.disturbance.k)
        if overlap.size:
            raise ValueError(
                f"target and disturbance share the frequency indices k={overlap.tolist()}"
            )
        for name in ("dt", "Kc", "run_in", "control_weight", "max_control"):
            object.__setattr__(self, name, check_number(name, getattr(self, name)))
        for name in ("motion_cues", "error_rate", "random_phases"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise TypeError(f"{name} must be True or False; got {getattr(self, name)!r}")
            object.__setattr__(self, name, bool(getattr(self, name)))
        low, high = PERIOD_RANGE
        if not low <= self.target.period <= high:
            raise ValueError(
                f"forcing period {self.target.period:g} s is outside what a tracking experiment "
                f"can be ({low:g} s to {high:g} s; the paper's is 81.92 s)"
            )
        if self.dt <= 0:
            raise ValueError(f"dt must be > 0 s; got {self.dt}")
        nyquist = np.pi / self.dt
        top = max(self.target.omega.max(initial=0), self.disturbance.omega.max(initial=0))
        if top >= nyquist:
            raise ValueError(
                f"highest forcing frequency {top:.4g} rad/s is at or above the Nyquist "
                f"frequency {nyquist:.4g} rad/s of dt={self.dt} s"
            )
        if self.Kc == 0:
            raise ValueError("Kc must be non-zero")
        if self.max_control <= 0:
            raise ValueError(f"max_control must be > 0; got {self.max_control}")
        if self.control_weight < 0:
            raise ValueError(f"control_weight must be >= 0; got {self.control_weight}")
        if not 0 <= self.run_in <= MAX_DURATION:
            raise ValueError(
                f"run_in must be >= 0 s and at most {MAX_DURATION:g} s (an hour; the paper's "
                f"is 8.08 s); got {self.run_in:g} s"
            )
        if not _is_whole(self.run_in / self.dt):
            raise ValueError(
                f"run_in must be a whole number of samples of dt={self.dt} s; got {self.run_in} s"
            )
        period = self.target.period
        tm = (
            period
            if self.measurement_time is None
            else check_number("measurement_time", self.measurement_time)
        )
        if not 0 < tm <= MAX_DURATION:
            raise ValueError(
                f"measurement_time must be > 0 s and at most {MAX_DURATION:g} s (an hour); "
                f"got {tm:g} s"
            )
        if not _is_whole(tm / period):
            raise ValueError(
                f"measurement_time must be a whole number of forcing periods ({period} s) so the "
                f"DFT has no leakage; got {tm} s = {tm / period:.4g} periods"
            )
        if not _is_whole(tm / self.dt):
            raise ValueError(
                f"measurement_time {tm} s is not a whole number of samples of {self.dt} s"
            )
        object.__setattr__(self, "measurement_time", tm)

    # ------------------------------------------------------------ derived
    @property
    def run_in_steps(self) -> int:
        """Samples in the run-in."""
        return round(self.run_in / self.dt)

    @property
    def measurement_steps(self) -> int:
        """Samples in the measurement window."""
        return round(float(self.measurement_time) / self.dt)  # type: ignore[arg-type]

    @property
    def total_steps(self) -> int:
        """Steps in one episode (run-in plus measurement)."""
        return self.run_in_steps + self.measurement_steps

    @property
    def obs_names(self) -> tuple[str, ...]:
        """Names of the observation entries, in order."""
        names = ["e"]
        if self.error_rate:
            names.append("e_rate")
        if self.motion_cues:
            names += ["roll_rate", "roll_acceleration"]
        return tuple(names)

    def plant(self) -> DoubleIntegrator:
        """The plant ``Hc = Kc / s^2`` discretised with a zero-order hold at ``dt``."""
        return DoubleIntegrator(self.Kc, self.dt)

    def time(self) -> NDArray[np.float64]:
        """Sample times of one episode [s], shape (total_steps + 1,), including the final state."""
        return self.dt * np.arange(self.total_steps + 1)

    def with_options(self, options: dict[str, Any] | None) -> TrackingTask:
        """A copy with the ``reset(options=...)`` overrides applied and checked.

        Parameters
        ----------
        options : dict or None
            Keys of :data:`RESET_OPTIONS` (``target``, ``disturbance``, ``run_in`` [s],
            ``measurement_time`` [s], ``random_phases``); ``None`` or empty for none.
        """
        if not options:
            return self
        if not isinstance(options, dict):
            raise TypeError(f"reset options must be a dict; got {type(options).__name__}")
        unknown = set(options) - set(RESET_OPTIONS)
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {sorted(unknown)}; "
                f"expected some of {sorted(RESET_OPTIONS)}"
            )
        for key, value in options.items():
            types = RESET_OPTIONS[key]
            ok = isinstance(value, types) and not (bool not in types and isinstance(value, bool))
            if not ok:
                names = " or ".join(t.__name__ for t in types)
                raise TypeError(
                    f"reset option {key!r} must be {names}; got {type(value).__name__} {value!r}"
                )
        return dataclasses.replace(self, **options)


def _is_whole(value: float) -> bool:
    return bool(abs(value - round(value)) < 1e-6)
