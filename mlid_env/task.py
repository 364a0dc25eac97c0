"""The roll-tracking task definition shared by the single and the vector environment.

:class:`TrackingTask` holds everything that defines a run (plant, sample time, forcing
functions, run-in and measurement lengths, observation layout) and validates it once, so that
:class:`~mlid_env.roll_tracking.RollTrackingEnv` and
:class:`~mlid_env.vector.RollTrackingVectorEnv` fly exactly the same loop;
:meth:`TrackingTask.discrete_plant` is the plant both step (the exact zero-order-hold
discretisation of ``task.plant``, ``Hc = Kc / s^2`` by default) and
:meth:`TrackingTask.discrete_motion` the motion the pilot feels.

The conditions of an experiment (Sec. VI of Nieuwenhuizen et al. (2008)) are fields of the
task: scale factors of the forcing functions (the disturbance task is ``target_scale=0.5``,
the target task ``disturbance_scale=0.5``), a motion gain and an optional washout on the
motion cues (:mod:`mlid_env.motion`), and the controlled element (:mod:`mlid_env.plant`).
The recorded roll ``x`` is always the aircraft's; ``Hpx`` refers to it, so under reduced or
filtered motion a pilot's identified ``Hpx`` is ``motion_gain W(j omega)`` times their
response to the felt motion.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.checks import check_number
from identification.errors import InputError
from identification.multisine import Multisine
from identification.pilot_model import KC_DEFAULT
from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET
from mlid_env.motion import DiscreteMotion, Washout
from mlid_env.plant import PLANTS, DoubleIntegrator, Plant, plant_from_dict

__all__ = ["MAX_DURATION", "PERIOD_RANGE", "RESET_OPTIONS", "TaskError", "TrackingTask"]


class TaskError(InputError):
    """A condition of the task that cannot be flown (scale factors, motion, plant)."""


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
    target_scale, disturbance_scale : float
        Factors [-], >= 0, on the amplitudes of ``target`` and ``disturbance``: the flown
        forcing functions are :attr:`target_forcing` and :attr:`disturbance_forcing`
        (Sec. VI: the disturbance task has ``target_scale=0.5``, the target task
        ``disturbance_scale=0.5``).
    motion_gain : float
        Gain ``K_mot`` [-], >= 0, on the motion the pilot feels (1 full, 0.5 half, 0 none).
    washout : Washout or None
        High-pass motion filter ``W(s)`` on the felt motion (:mod:`mlid_env.motion`).
    plant : DoubleIntegrator, Integrator, IntegratorLag or None
        The controlled element (:mod:`mlid_env.plant`); ``None`` is
        ``DoubleIntegrator(Kc)``. ``Kc`` is then the plant's gain: give it in one place
        (``Kc`` with a plant of another gain is refused, except the default ``Kc``, which
        takes the plant's, and the default plant, which takes ``Kc``).

    Notes
    -----
    The ``motion_cues`` observation holds the *felt* motion, ``motion_gain W(s)`` times the
    aircraft's roll rate and acceleration; the recorded ``x`` is the aircraft's roll, so the
    pilot's state response ``Hpx`` (on ``x``, as the seed paper's) includes
    ``motion_gain W(j omega)`` (:meth:`motion_frf`).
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
    target_scale: float = 1.0
    disturbance_scale: float = 1.0
    motion_gain: float = 1.0
    washout: Washout | None = None
    plant: Plant | None = None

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
        self._check_conditions()

    def _check_conditions(self) -> None:
        """Check the scale factors, the motion and the plant; reconcile ``Kc`` and ``plant``."""
        for name in ("target_scale", "disturbance_scale", "motion_gain"):
            value = check_number(name, getattr(self, name))
            if value < 0:
                raise TaskError(f"{name} must be >= 0 (1 leaves it as is); got {value:g}")
            object.__setattr__(self, name, value)
        if self.washout is not None and not isinstance(self.washout, Washout):
            raise TaskError(
                f"washout must be a mlid_env.motion.Washout or None; got "
                f"{type(self.washout).__name__}"
            )
        plant = self.plant
        if plant is None:
            plant = DoubleIntegrator(self.Kc)
        elif not isinstance(plant, tuple(PLANTS.values())):
            raise TaskError(
                "plant must be a mlid_env.plant DoubleIntegrator, Integrator or IntegratorLag; "
                f"got {type(plant).__name__}"
            )
        elif plant.Kc != self.Kc:
            if plant == DoubleIntegrator():
                plant = DoubleIntegrator(self.Kc)  # the default plant takes Kc (replace(Kc=))
            elif self.Kc == KC_DEFAULT:
                object.__setattr__(self, "Kc", plant.Kc)
            else:
                raise TaskError(
                    f"Kc={self.Kc:g} disagrees with the plant's gain ({plant!r}); give the gain "
                    "in the plant only"
                )
        object.__setattr__(self, "plant", plant)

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

    @property
    def target_forcing(self) -> Multisine:
        """The flown target ``ft`` [rad]: ``target`` scaled by ``target_scale``."""
        return self.target if self.target_scale == 1.0 else self.target.scaled(self.target_scale)

    @property
    def disturbance_forcing(self) -> Multisine:
        """The flown disturbance ``fd`` [control unit]: ``disturbance`` times
        ``disturbance_scale``."""
        if self.disturbance_scale == 1.0:
            return self.disturbance
        return self.disturbance.scaled(self.disturbance_scale)

    def discrete_plant(self) -> Any:
        """``plant`` discretised with a zero-order hold at ``dt`` (its stepper)."""
        return self.plant.discretize(self.dt)  # type: ignore[union-attr]

    def discrete_motion(self) -> DiscreteMotion:
        """The felt motion (motion gain and washout) stepped with the plant at ``dt``."""
        return DiscreteMotion.build(self.motion_gain, self.washout, self.plant, self.dt)

    def motion_frf(self, omega: Any) -> NDArray[np.complex128]:
        """Felt over aircraft motion, ``motion_gain W(j omega)`` [-] at ``omega`` [rad/s]."""
        w = np.asarray(omega, dtype=float)
        if self.washout is None:
            return np.full(w.shape, self.motion_gain, dtype=complex)
        return self.motion_gain * self.washout.frf(w)

    def to_dict(self) -> dict[str, Any]:
        """Every setting, JSON-ready: forcing functions as given, scales, motion, plant."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, (Multisine, Washout)) or f.name == "plant":
                value = value.to_dict()
            out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrackingTask:
        """Inverse of :meth:`to_dict` (any subset of the keys; the others default).

        Raises
        ------
        TaskError
            For unknown keys.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        if not isinstance(d, dict) or set(d) - names:
            unknown = sorted(set(d) - names) if isinstance(d, dict) else d
            raise TaskError(f"unknown task setting(s) {unknown}; expected some of {sorted(names)}")
        kwargs = dict(d)
        for name in ("target", "disturbance"):
            if isinstance(kwargs.get(name), dict):
                kwargs[name] = Multisine.from_dict(kwargs[name])
        if isinstance(kwargs.get("washout"), dict):
            kwargs["washout"] = Washout.from_dict(kwargs["washout"])
        if isinstance(kwargs.get("plant"), dict):
            kwargs["plant"] = plant_from_dict(kwargs["plant"])
        return cls(**kwargs)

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
