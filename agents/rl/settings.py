"""The settings that define an RL agent's controller around its network, and their JSON form.

:class:`AgentSettings` holds the environment's observation layout and control authority, the
error history, the human-like :class:`~agents.rl.limitations.Limitations`, the fixed
observation normalisation and the reward shaping of training. It travels inside the agent's
zip (:mod:`agents.rl.agent`), so loading reproduces the exact controller.

Observation (the agent's input, in this order)
    the environment's observation (``task.obs_names``: ``e`` [rad], with ``error_rate`` the
    error rate [rad/s], with ``motion_cues`` the roll rate [rad/s] and roll acceleration
    [rad/s^2]), delayed by ``limitations.observation_delay``, then ``history_length`` past
    errors ``e[k - s], ..., e[k - m s]`` [rad] (``s = history_stride`` samples). The plant is a
    double integrator, so a rate (``error_rate`` or ``motion_cues``) matters a lot.

Normalisation (fixed, no running statistics)
    every entry is divided by a fixed scale (:data:`OBS_SCALES`: 0.05 rad for errors, 0.2 rad/s
    for rates, 1 rad/s^2 for the acceleration: about the standard deviations in the paper's
    condition) and clipped to ``[-obs_clip, obs_clip]``. Running statistics
    (``VecNormalize``) are avoided on purpose: the diverging runs of an untrained policy (the
    error reaches tens of rad) would dominate them for the rest of training.

Reward shaping (training only)
    the env's reward is ``r = -e^2`` [rad^2] (plus ``-w_u u^2``) with ``e`` about 0.05 rad, i.e.
    about -0.0025 per step. Training maximises ``-log(1 - reward_scale * r)`` with
    ``reward_scale = 1 / (0.05 rad)^2 = 400``: equal to ``-(e / 0.05 rad)^2`` for small errors
    (the same optimum near good tracking), logarithmic for large ones (-9.2 at 5 rad), so
    the diverging runs of an early policy neither swamp the value function nor lose their
    gradient (a clipped quadratic is flat there). ``reward_shape="quadratic"`` keeps
    ``reward_scale * r``; both are bounded below by ``-reward_clip``.

Divergence reset (training only)
    when the error of any run exceeds ``divergence_reset`` (0.5 rad: seven times the pilot
    model's RMS error, 1.5 times its largest error in 200 runs with remnant) all runs are cut
    as if a time limit had been reached (see :class:`~agents.rl.vec_env.RollTrackingVecEnv`).

Control authority
    the agent's env uses ``max_control = 1.0`` (the env's default is 2.0); the pilot model's
    control has a standard deviation of about 0.12, so useful actions are about 0.1 (see
    :mod:`agents.rl.training` for the exploration noise this calls for).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.rl import ALGORITHMS
from agents.rl.limitations import Limitations, history_names
from identification.errors import InputError
from identification.pilot_model import KC_DEFAULT
from mlid_env.task import TrackingTask

__all__ = [
    "OBS_SCALES",
    "REWARD_SHAPES",
    "AgentFormatError",
    "AgentSettings",
    "ObservationLayoutError",
    "algorithm_class",
]

#: Fixed normalisation scales of the observation entries [their units].
OBS_SCALES: dict[str, float] = {
    "e": 0.05,
    "e_rate": 0.2,
    "roll_rate": 0.2,
    "roll_acceleration": 1.0,
}
#: Reward shapes of training (see the module docstring).
REWARD_SHAPES: tuple[str, ...] = ("log", "quadratic")
_FORMAT = "mlid-agent"
_FORMAT_VERSION = 1


class AgentFormatError(InputError):
    """An agent file is unreadable, corrupted or not an mlid agent."""


class ObservationLayoutError(InputError):
    """An agent was given an environment whose observations it was not trained on."""


def algorithm_class(algo: Any) -> type:
    """The Stable-Baselines3 class of an algorithm name.

    Parameters
    ----------
    algo : {"ppo", "sac"}
        The algorithm's name (any case).

    Returns
    -------
    type
        ``stable_baselines3.PPO`` or ``stable_baselines3.SAC``.

    Raises
    ------
    ValueError
        For any other name.
    """
    if not isinstance(algo, str) or algo.lower() not in ALGORITHMS:
        raise ValueError(
            f"unknown algorithm {algo!r}; expected one of {', '.join(map(repr, ALGORITHMS))}"
        )
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[algo.lower()]


def _obs_scale_for(names: Sequence[str]) -> tuple[float, ...]:
    return tuple(OBS_SCALES["e"] if n.startswith("e[") else OBS_SCALES[n] for n in names)


@dataclass(frozen=True)
class AgentSettings:
    """Everything around the network that defines an agent's controller.

    Parameters
    ----------
    algo : {"ppo", "sac"}
        The Stable-Baselines3 algorithm of the model.
    motion_cues, error_rate : bool
        Observation options of the env (see :class:`~mlid_env.task.TrackingTask`).
    max_control : float
        Control authority of the agent's env [control unit]: ``u = max_control * a``.
    control_weight : float
        Control-effort weight of the env's reward (training).
    dt : float
        Sample time [s] the agent was trained at (its delays and filters depend on it).
    Kc : float
        Plant gain trained on.
    history_length, history_stride : int
        Error history appended to the observation (number of past samples, spacing).
    limitations : Limitations
        Human-like limitations (all off by default).
    obs_scale : tuple of float, optional
        Normalisation scale of each agent observation entry; :data:`OBS_SCALES` by default.
    obs_clip : float
        Normalised observations are clipped to ``[-obs_clip, obs_clip]``.
    reward_scale, reward_clip : float
        Reward shaping of training (see module docstring), > 0.
    reward_shape : {"log", "quadratic"}
        ``-log(1 - reward_scale * r)`` or ``reward_scale * r``, then ``>= -reward_clip``.
    divergence_reset : float or None
        Training cuts all runs when an error exceeds this [rad]; ``None`` never.
    training : dict
        Provenance (timesteps, seed, hyperparameters, wall time, versions); free form.
    """

    algo: str = "ppo"
    motion_cues: bool = False
    error_rate: bool = True
    max_control: float = 1.0
    control_weight: float = 0.0
    dt: float = 0.01
    Kc: float = KC_DEFAULT
    history_length: int = 0
    history_stride: int = 1
    limitations: Limitations = field(default_factory=Limitations)
    obs_scale: tuple[float, ...] | None = None
    obs_clip: float = 20.0
    reward_scale: float = 400.0
    reward_clip: float = 100.0
    reward_shape: str = "log"
    divergence_reset: float | None = 0.5
    training: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        algorithm_class(self.algo)
        object.__setattr__(self, "algo", self.algo.lower())
        if not isinstance(self.limitations, Limitations):
            raise TypeError(
                f"limitations must be a Limitations; got {type(self.limitations).__name__}"
            )
        for name in ("history_length", "history_stride"):
            v = getattr(self, name)
            low = 0 if name == "history_length" else 1
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ValueError(f"{name} must be an integer >= {low}; got {v!r}")
            object.__setattr__(self, name, int(v))
        for name in ("obs_clip", "reward_scale", "reward_clip"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
                raise ValueError(f"{name} must be a positive number; got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.reward_shape not in REWARD_SHAPES:
            raise ValueError(
                f"reward_shape must be one of {REWARD_SHAPES}; got {self.reward_shape!r}"
            )
        if self.divergence_reset is not None:
            v = self.divergence_reset
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
                raise ValueError(
                    f"divergence_reset must be a positive number [rad] or None; got {v!r}"
                )
            object.__setattr__(self, "divergence_reset", float(v))
        self.task()  # validates the env options with TrackingTask's own messages
        names = self.obs_names
        scale = _obs_scale_for(names) if self.obs_scale is None else tuple(self.obs_scale)
        if len(scale) != len(names) or not all(np.isfinite(s) and s > 0 for s in scale):
            raise ValueError(
                f"obs_scale must hold {len(names)} positive numbers (one per entry of "
                f"{names}); got {self.obs_scale!r}"
            )
        object.__setattr__(self, "obs_scale", tuple(float(s) for s in scale))

    # ------------------------------------------------------------ layout
    def task(self, **overrides: Any) -> TrackingTask:
        """The agent's :class:`TrackingTask` (paper's forcing functions) with ``overrides``.

        Parameters
        ----------
        **overrides
            Further :class:`~mlid_env.task.TrackingTask` arguments (``run_in`` [s],
            ``random_phases``, ...).
        """
        kwargs: dict[str, Any] = {
            "motion_cues": self.motion_cues,
            "error_rate": self.error_rate,
            "max_control": self.max_control,
            "control_weight": self.control_weight,
            "dt": self.dt,
            "Kc": self.Kc,
        }
        kwargs.update(overrides)
        return TrackingTask(**kwargs)

    @property
    def env_obs_names(self) -> tuple[str, ...]:
        """The environment's observation layout the agent needs (``task.obs_names``)."""
        return self.task().obs_names

    @property
    def obs_names(self) -> tuple[str, ...]:
        """The agent's own observation layout (environment entries, then the error history)."""
        return self.env_obs_names + history_names(self.history_length, self.history_stride)

    def normalize(self, obs: NDArray[np.float64]) -> NDArray[np.float32]:
        """Fixed normalisation of agent observations (see module docstring).

        Parameters
        ----------
        obs : ndarray, shape (..., len(obs_names))
            Agent observations in their units (rad, rad/s, rad/s^2).

        Returns
        -------
        ndarray of float32
            ``obs / obs_scale`` clipped to ``[-obs_clip, obs_clip]`` [-].
        """
        scaled = np.asarray(obs, dtype=float) / np.asarray(self.obs_scale)
        return np.clip(scaled, -self.obs_clip, self.obs_clip).astype(np.float32)

    def shape_reward(self, reward: ArrayLike) -> NDArray[np.float32]:
        """Training reward for env rewards ``r`` (see module docstring).

        Parameters
        ----------
        reward : array_like
            The env's rewards ``-(e^2 + w_u u^2)`` [rad^2].

        Returns
        -------
        ndarray of float32
            ``-log(1 - reward_scale r)`` (``"log"``) or ``reward_scale r`` (``"quadratic"``),
            bounded below by ``-reward_clip`` [-].
        """
        r = self.reward_scale * np.asarray(reward, dtype=float)
        if self.reward_shape == "log":
            r = -np.log1p(-r)
        return np.maximum(r, -self.reward_clip).astype(np.float32)

    def check_task(self, task: TrackingTask) -> None:
        """Raise :class:`ObservationLayoutError` unless ``task`` gives what the agent expects.

        The observation layout, the control authority and the sample time must match the
        training env's (the forcing functions, run-in and window may differ).

        Parameters
        ----------
        task : TrackingTask
            The condition the agent is about to fly.
        """
        if not isinstance(task, TrackingTask):
            raise TypeError(f"task must be a TrackingTask; got {type(task).__name__}")
        if task.obs_names != self.env_obs_names:
            raise ObservationLayoutError(
                f"the agent expects the observation layout {self.env_obs_names} "
                f"(motion_cues={self.motion_cues}, error_rate={self.error_rate}); the "
                f"environment gives {task.obs_names}"
            )
        for name in ("max_control", "dt"):
            if not np.isclose(getattr(task, name), getattr(self, name), rtol=1e-12, atol=0):
                raise ObservationLayoutError(
                    f"the agent was trained with {name} = {getattr(self, name)}; the environment "
                    f"has {name} = {getattr(task, name)}"
                )

    # ------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict, with the file-format tag and the derived observation layout."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["limitations"] = self.limitations.to_dict()
        d["obs_scale"] = list(self.obs_scale or ())
        d["training"] = copy.deepcopy(self.training)
        return {
            "format": _FORMAT,
            "format_version": _FORMAT_VERSION,
            **d,
            "obs_names": list(self.obs_names),
        }

    @classmethod
    def from_dict(cls, d: Any) -> AgentSettings:
        """Inverse of :meth:`to_dict`.

        Parameters
        ----------
        d : dict
            The settings as :meth:`to_dict` wrote them (parsed JSON).

        Raises
        ------
        AgentFormatError
            For another format or version, unknown keys, bad values or an observation layout
            that the options do not give.
        ValueError
            If the settings name an unknown algorithm.
        """
        if not isinstance(d, dict):
            raise AgentFormatError(f"agent settings must be a JSON object; got {type(d).__name__}")
        if d.get("format") != _FORMAT:
            raise AgentFormatError(
                f"agent settings have format {d.get('format')!r}; expected {_FORMAT!r}"
            )
        if d.get("format_version") != _FORMAT_VERSION:
            raise AgentFormatError(
                f"agent settings have format_version {d.get('format_version')!r}; this mlid "
                f"reads version {_FORMAT_VERSION}"
            )
        body = {k: v for k, v in d.items() if k not in ("format", "format_version", "obs_names")}
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(body) - known
        if unknown:
            raise AgentFormatError(
                f"agent settings have unknown key(s) {sorted(unknown)}; expected {sorted(known)}"
            )
        if "algo" in body and (
            not isinstance(body["algo"], str) or body["algo"].lower() not in ALGORITHMS
        ):
            raise ValueError(
                f"unknown algorithm {body['algo']!r} in the agent settings; expected one of "
                f"{', '.join(map(repr, ALGORITHMS))}"
            )
        try:
            if "limitations" in body:
                body["limitations"] = Limitations.from_dict(body["limitations"])
            if body.get("obs_scale") is not None:
                body["obs_scale"] = tuple(body["obs_scale"])
            settings = cls(**body)
        except (TypeError, ValueError) as exc:
            raise AgentFormatError(f"bad agent settings: {exc}") from exc
        if "obs_names" in d and tuple(d["obs_names"]) != settings.obs_names:
            raise AgentFormatError(
                f"agent settings list the observation layout {tuple(d['obs_names'])} but their "
                f"options give {settings.obs_names}"
            )
        return settings
