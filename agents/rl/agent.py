"""RL agents as pilots: train them on ``mlid/RollTracking-v0``, save them, fly them.

An agent is a Stable-Baselines3 model (PPO or SAC) plus the :class:`AgentSettings` that
define the controller around it: the environment's observation layout and control authority,
the error history, the human-like :class:`~agents.rl.limitations.Limitations`, and the fixed
observation normalisation. Both travel in one zip (:meth:`Agent.save`): SB3's own zip with an
``mlid_agent.json`` member added, so loading reproduces the exact controller.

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
    (the same optimum near good tracking), logarithmic for large ones (-10.6 at 5 rad), so
    the diverging runs of an early policy neither swamp the value function nor lose their
    gradient (a clipped quadratic is flat there). ``reward_shape="quadratic"`` keeps
    ``reward_scale * r``; both are bounded below by ``-reward_clip``.

Divergence reset (training only)
    when the error of any run exceeds ``divergence_reset`` (0.5 rad: seven times the pilot
    model's RMS error, 1.5 times its largest error in 200 runs with remnant) all runs are cut
    as if a time limit had been reached (SB3 bootstraps with the value of the last state, so a
    cut is not an end of the task that the agent could seek or avoid) and restart from rest
    with new phases. Without it an early policy spends most of a 90 s episode far from any
    state worth learning about. All runs, because the native vector env resets them together.

Exploration and control authority
    the agent's env uses ``max_control = 1.0`` (the env's default is 2.0); the pilot model's
    control has a standard deviation of about 0.12, so useful actions are about 0.1. PPO starts
    with an action standard deviation of ``exp(log_std_init) = exp(-0.5) = 0.61``: measured
    over seeds 0-5 (PPO, 16 envs, motion cues), 100,000 steps give an RMS error of 0.006-0.012
    rad with ``log_std_init = -0.5`` but 0.08-309 rad with -2. At 100 Hz one action moves the
    error by only ``Kc dt^2 / 2 = 2e-4`` per unit, so small exploration noise leaves the policy
    gradient buried in the return's variance.

Episodes flown by :func:`simulate_agent` use the paper's forcing functions and are ordinary
:class:`~identification.episode.Episode` objects; they are remnant-free (``n = 0``) unless the
agent has motor noise, whose samples are then stored as ``n``.
"""

from __future__ import annotations

import copy
import dataclasses
import io
import json
import time
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray
from stable_baselines3.common.vec_env import VecEnv

from agents.rl.limitations import (
    Limitations,
    PilotInterface,
    VectorPilotInterface,
    apply_limitations,
)
from agents.simulation import record
from identification.atomic import atomic_path
from identification.episode import Episode
from identification.errors import InputError
from mlid_env.task import TrackingTask
from mlid_env.vector import RollTrackingVectorEnv

__all__ = [
    "ALGORITHMS",
    "OBS_SCALES",
    "PRETRAINED",
    "PRETRAINED_PATH",
    "REWARD_SHAPES",
    "Agent",
    "AgentFormatError",
    "AgentPilot",
    "AgentSettings",
    "ObservationLayoutError",
    "RollTrackingVecEnv",
    "TrainingResult",
    "default_hyperparameters",
    "load_agent",
    "resolve_agent_path",
    "rms_error",
    "sb3_kwargs",
    "simulate_agent",
    "train_agent",
]

from agents.rl import ALGORITHMS, PRETRAINED

#: Name that :func:`resolve_agent_path` maps to the agent shipped with the package.
#: The shipped agent (PPO; regenerate with ``python -m mlid.shipped.pretrained``).
PRETRAINED_PATH = Path(__file__).resolve().parents[1] / "data" / "pretrained_ppo.zip"
#: The shipped agents by name: ``"pretrained"`` (tracks far better than a person) and
#: ``"humanlike"`` (trained with a 0.15 s observation delay, neuromuscular filter, motor
#: noise and a control penalty; see :mod:`mlid.shipped.humanlike`).
SHIPPED_AGENTS: dict[str, Path] = {
    PRETRAINED: PRETRAINED_PATH,
    "humanlike": PRETRAINED_PATH.with_name("humanlike_ppo.zip"),
}
#: Fixed normalisation scales of the observation entries [their units].
OBS_SCALES: dict[str, float] = {
    "e": 0.05,
    "e_rate": 0.2,
    "roll_rate": 0.2,
    "roll_acceleration": 1.0,
}
#: Reward shapes of training (see the module docstring).
REWARD_SHAPES: tuple[str, ...] = ("log", "quadratic")
#: Name of the settings member inside an agent zip.
SETTINGS_MEMBER = "mlid_agent.json"
_FORMAT = "mlid-agent"
_FORMAT_VERSION = 1
_ACTIVATIONS = ("tanh", "relu")


class AgentFormatError(InputError):
    """An agent file is unreadable, corrupted or not an mlid agent."""


class ObservationLayoutError(InputError):
    """An agent was given an environment whose observations it was not trained on."""


def _algorithm_class(algo: Any) -> type:
    if not isinstance(algo, str) or algo.lower() not in ALGORITHMS:
        raise ValueError(
            f"unknown algorithm {algo!r}; expected one of {', '.join(map(repr, ALGORITHMS))}"
        )
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[algo.lower()]


def _obs_scale_for(names: Sequence[str]) -> tuple[float, ...]:
    return tuple(OBS_SCALES["e"] if n.startswith("e[") else OBS_SCALES[n] for n in names)


# -------------------------------------------------------------------------- settings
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
    Kc: float = 4.0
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
        _algorithm_class(self.algo)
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
        """The agent's :class:`TrackingTask` (paper's forcing functions) with ``overrides``."""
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
        from agents.rl.limitations import history_names

        return self.env_obs_names + history_names(self.history_length, self.history_stride)

    def normalize(self, obs: NDArray[np.float64]) -> NDArray[np.float32]:
        """Fixed normalisation of agent observations ``(..., len(obs_names))``."""
        scaled = np.asarray(obs, dtype=float) / np.asarray(self.obs_scale)
        return np.clip(scaled, -self.obs_clip, self.obs_clip).astype(np.float32)

    def shape_reward(self, reward: ArrayLike) -> NDArray[np.float32]:
        """Training reward ``max(reward_scale * r, -reward_clip)`` for env rewards ``r``."""
        r = self.reward_scale * np.asarray(reward, dtype=float)
        if self.reward_shape == "log":
            r = -np.log1p(-r)
        return np.maximum(r, -self.reward_clip).astype(np.float32)

    def check_task(self, task: TrackingTask) -> None:
        """Raise :class:`ObservationLayoutError` unless ``task`` gives what the agent expects.

        The observation layout, the control authority and the sample time must match the
        training env's (the forcing functions, run-in and window may differ).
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
        """Inverse of :meth:`to_dict`; raises :class:`AgentFormatError` on bad content."""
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


# ------------------------------------------------------------------ SB3 adapter
class RollTrackingVecEnv(VecEnv):
    """A Stable-Baselines3 ``VecEnv`` over the native vector env, with the agent's chain.

    The stack is ``RollTrackingVectorEnv`` (``num_envs`` runs in one numpy step) ->
    :class:`~agents.rl.limitations.VectorPilotInterface` (delay, history, ``Hnm``, noise) ->
    this adapter, which normalises observations and shapes rewards (:class:`AgentSettings`),
    converts Gymnasium's ``NEXT_STEP`` autoreset into SB3's same-step one (the first
    observation of the new episode is returned with ``done``, the last one goes to
    ``info["terminal_observation"]`` with ``info["TimeLimit.truncated"] = True``, so SB3
    bootstraps the value there) and hands SB3 one small dict per sub-env. SB3 2.9 accepts
    only its own ``VecEnv`` (anything else is wrapped as a single env in a ``DummyVecEnv``),
    hence the adapter.

    Parameters
    ----------
    num_envs : int
        Runs stepped together.
    settings : AgentSettings
        The agent's env options, chain and normalisation.
    random_phases : bool
        Draw new forcing-function phases for every run and episode (training).
    seed : int, optional
        Seed of the motor noise (the env's phases follow SB3's ``seed``).
    **task_overrides
        Further :class:`TrackingTask` arguments (``run_in``, ``measurement_time``, ...).
    """

    def __init__(
        self,
        num_envs: int,
        settings: AgentSettings,
        *,
        random_phases: bool = True,
        seed: int | None = None,
        **task_overrides: Any,
    ) -> None:
        task = settings.task(random_phases=random_phases, **task_overrides)
        self.venv = VectorPilotInterface(
            RollTrackingVectorEnv(num_envs, task=task),
            settings.limitations,
            history_length=settings.history_length,
            history_stride=settings.history_stride,
            seed=seed,
        )
        self.settings = settings
        n = len(settings.obs_names)
        clip = settings.obs_clip
        obs_space = gym.spaces.Box(-clip, clip, shape=(n,), dtype=np.float32)
        super().__init__(self.venv.num_envs, obs_space, self.venv.single_action_space)
        self._actions: NDArray | None = None
        self.divergence_resets = 0  # how often the divergence bound cut the runs

    def reset(self) -> NDArray[np.float32]:
        obs, _ = self.venv.reset(seed=self._seeds[0])
        self._reset_seeds()
        self._reset_options()
        return self.settings.normalize(obs)

    def step_async(self, actions: NDArray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[NDArray, NDArray, NDArray, list[dict]]:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs, reward, terminated, truncated, _ = self.venv.step(self._actions)
        done = np.logical_or(terminated, truncated)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        nobs = self.settings.normalize(obs)
        bound = self.settings.divergence_reset
        if bound is not None and not done.any() and np.max(np.abs(obs[:, 0])) > bound:
            # A run diverged: cut every run here as if a time limit had been reached (SB3
            # bootstraps the value, so no return is changed) and start afresh from rest.
            for i, info in enumerate(infos):
                info["terminal_observation"] = nobs[i]
                info["TimeLimit.truncated"] = True
            self.divergence_resets += 1
            obs, _ = self.venv.reset()
            return self.settings.normalize(obs), self.settings.shape_reward(reward), ~done, infos
        if done.any():
            if not done.all():
                raise RuntimeError(
                    "RollTrackingVecEnv needs all sub-environments to finish together; "
                    f"{int(done.sum())} of {done.size} finished"
                )
            for i, info in enumerate(infos):
                info["terminal_observation"] = nobs[i]
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            # NEXT_STEP autoreset: the next step only resets (its action is ignored). Take it
            # now: SB3 expects the new episode's first observation together with done.
            obs, *_ = self.venv.step(np.zeros((self.num_envs, 1), dtype=np.float32))
            nobs = self.settings.normalize(obs)
        return nobs, self.settings.shape_reward(reward), done, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        value = None if attr_name == "render_mode" else getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


# ------------------------------------------------------------------------- agent
class Agent:
    """A trained model with its :class:`AgentSettings`; flies via :meth:`pilot`.

    Parameters
    ----------
    model : stable_baselines3.common.base_class.BaseAlgorithm
        A PPO or SAC model whose observation space has ``len(settings.obs_names)`` entries.
    settings : AgentSettings
        The controller around the model.
    """

    def __init__(self, model: Any, settings: AgentSettings) -> None:
        if not isinstance(settings, AgentSettings):
            raise TypeError(f"settings must be AgentSettings; got {type(settings).__name__}")
        cls = _algorithm_class(settings.algo)
        if not isinstance(model, cls):
            raise TypeError(
                f"settings say algo={settings.algo!r}, so the model must be a {cls.__name__}; "
                f"got {type(model).__name__}"
            )
        shape = tuple(model.observation_space.shape)
        if shape != (len(settings.obs_names),):
            raise AgentFormatError(
                f"the model takes observations of shape {shape}; the settings describe "
                f"{len(settings.obs_names)} entries {settings.obs_names}"
            )
        self.model = model
        self.settings = settings
        model.policy.set_training_mode(False)

    def __repr__(self) -> str:
        s = self.settings
        return f"Agent(algo={s.algo!r}, obs_names={s.obs_names}, limitations={s.limitations})"

    def predict(self, obs: ArrayLike) -> NDArray[np.float64]:
        """Deterministic actions ``(batch, 1)`` in [-1, 1] for *agent* observations (unscaled)."""
        o = self.settings.normalize(np.atleast_2d(np.asarray(obs, dtype=float)))
        # What model.predict(o, deterministic=True) computes, minus its per-call checks
        # (2.3 times faster per step; the tests check that both agree).
        policy = self.model.policy
        with torch.no_grad():
            action = policy._predict(torch.as_tensor(o, device=policy.device), deterministic=True)
        a = action.cpu().numpy().astype(float).reshape(-1, 1)
        if policy.squash_output:
            return np.asarray(policy.unscale_action(a), dtype=float)
        return np.clip(a, -1.0, 1.0)

    def check_env(self, env: Any) -> TrackingTask:
        """Check that ``env`` (a roll-tracking env, vector env or :class:`TrackingTask`) gives
        the observations the agent was trained on; return its task.

        Raises
        ------
        ObservationLayoutError
            For another observation layout, ``max_control`` or ``dt`` (the message gives both).
        TypeError
            If ``env`` is not a roll-tracking env.
        """
        task = env if isinstance(env, TrackingTask) else getattr(env.unwrapped, "task", None)
        if not isinstance(task, TrackingTask):
            raise TypeError(
                f"expected a roll-tracking env or a TrackingTask; got {type(env).__name__}"
            )
        self.settings.check_task(task)
        return task

    def pilot(
        self, num_envs: int = 1, *, task: TrackingTask | None = None, seed: int | None = None
    ) -> AgentPilot:
        """A policy for :func:`agents.simulation.record` (see :class:`AgentPilot`)."""
        return AgentPilot(self, num_envs, task=task, seed=seed)

    def make_env(self, *, seed: int | None = None, **task_overrides: Any) -> gym.Env:
        """A single ``RollTrackingEnv`` in the agent's limitation wrappers.

        Its observations are the agent's (unnormalised; :meth:`predict` normalises), so
        ``agent.predict(obs)`` flies it step by step exactly like :class:`AgentPilot`.
        """
        from mlid_env.roll_tracking import RollTrackingEnv

        s = self.settings
        env = RollTrackingEnv(task=s.task(**task_overrides))
        return apply_limitations(
            env,
            s.limitations,
            history_length=s.history_length,
            history_stride=s.history_stride,
            seed=seed,
        )

    # --------------------------------------------------------- files
    def save(self, path: str | Path) -> Path:
        """Write the agent as one zip: SB3's zip plus the ``mlid_agent.json`` member.

        Written to a temporary name and renamed, so an interrupted save leaves no partial file.
        """
        path = Path(path)
        if path.suffix.lower() != ".zip":
            raise ValueError(f"an agent file must end in .zip; got {str(path)!r}")
        if not path.parent.exists():
            raise FileNotFoundError(f"directory {str(path.parent)!r} does not exist")
        buf = io.BytesIO()
        self.model.save(buf)
        with atomic_path(path) as tmp:
            tmp.write_bytes(buf.getvalue())
            with zipfile.ZipFile(tmp, "a", compression=zipfile.ZIP_DEFLATED) as zf:
                zf.writestr(SETTINGS_MEMBER, json.dumps(self.settings.to_dict(), indent=2))
        return path

    @classmethod
    def load(cls, path: str | Path) -> Agent:
        """Read an agent written by :meth:`save` (or ``"pretrained"``, the shipped one).

        Raises
        ------
        FileNotFoundError
            If there is no file at ``path``.
        AgentFormatError
            If the file is not a readable zip, lacks ``mlid_agent.json``, or its settings or
            model are corrupted or inconsistent.
        ValueError
            If the settings name an unknown algorithm.
        """
        path = resolve_agent_path(path)
        try:
            with zipfile.ZipFile(path) as zf:
                if SETTINGS_MEMBER not in zf.namelist():
                    raise AgentFormatError(
                        f"{path} lacks {SETTINGS_MEMBER}: not an mlid agent (expected a zip "
                        "written by Agent.save or train_agent)"
                    )
                raw = zf.read(SETTINGS_MEMBER)
                bad = zf.testzip()
                if bad is not None:
                    raise AgentFormatError(f"{path} is corrupted: member {bad!r} fails its CRC")
                blob = path.read_bytes()
        except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError) as exc:
            if isinstance(exc, FileNotFoundError):
                raise
            raise AgentFormatError(f"{path} is not a readable agent zip: {exc}") from exc
        try:
            d = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as exc:
            raise AgentFormatError(f"{path}: {SETTINGS_MEMBER} is not valid JSON: {exc}") from exc
        settings = AgentSettings.from_dict(d)
        algo_cls = _algorithm_class(settings.algo)
        try:
            model = algo_cls.load(io.BytesIO(blob), device="cpu")
        except Exception as exc:  # SB3 raises many kinds on damaged content
            raise AgentFormatError(
                f"{path}: the {settings.algo.upper()} model inside cannot be loaded: {exc}"
            ) from exc
        return cls(model, settings)


def resolve_agent_path(agent: str | Path) -> Path:
    """A shipped agent's name (:data:`SHIPPED_AGENTS`) -> its file; otherwise the path, which
    must exist."""
    if isinstance(agent, str) and agent in SHIPPED_AGENTS:
        path = SHIPPED_AGENTS[agent]
    elif isinstance(agent, (str, Path)):
        path = Path(agent)
    else:
        raise TypeError(
            f"agent must be a path or one of {sorted(SHIPPED_AGENTS)}; got {type(agent).__name__}"
        )
    if not path.is_file():
        raise FileNotFoundError(f"no agent file at {str(path)!r}")
    return path


def load_agent(agent: str | Path | Agent = PRETRAINED) -> Agent:
    """An :class:`Agent` from a path, ``"pretrained"`` or an agent (returned as is)."""
    if isinstance(agent, Agent):
        return agent
    return Agent.load(agent)


# ---------------------------------------------------------------------- flying
class AgentPilot:
    """Policy adapter: flies an agent through :func:`agents.simulation.record`.

    Deterministic actions, batched over ``num_envs`` runs (one network call per step for all
    runs), with the agent's limitation chain in its batched numpy form
    (:class:`~agents.rl.limitations.PilotInterface`, the code the training wrappers use).

    Parameters
    ----------
    agent : Agent
        The agent.
    num_envs : int
        Runs flown at once.
    task : TrackingTask, optional
        The env the pilot will fly, checked against the agent's settings
        (:class:`ObservationLayoutError` on a mismatch).
    seed : int, optional
        Seed of the motor noise (if the agent has any).

    Notes
    -----
    Pass :meth:`reset` as ``record(..., reset=pilot.reset)``: the next call then starts the
    chain from that first observation. With motor noise, :attr:`noise` collects the remnant
    ``n`` [control unit] of every step, shape ``(steps, num_envs)``.
    """

    def __init__(
        self,
        agent: Agent,
        num_envs: int = 1,
        *,
        task: TrackingTask | None = None,
        seed: int | None = None,
    ) -> None:
        if not isinstance(agent, Agent):
            raise TypeError(f"agent must be an Agent; got {type(agent).__name__}")
        self.agent = agent
        s = agent.settings
        if task is not None:
            s.check_task(task)
        self.interface = PilotInterface(
            s.limitations,
            obs_names=s.env_obs_names,
            dt=s.dt,
            max_control=s.max_control,
            num_envs=num_envs,
            history_length=s.history_length,
            history_stride=s.history_stride,
            seed=seed,
        )
        self.num_envs = self.interface.num_envs
        self._fresh = True
        self._noise: list[NDArray[np.float64]] = []

    def reset(self) -> None:
        """Start new runs: the next observation is a first one."""
        self._fresh = True
        self._noise = []

    @property
    def noise(self) -> NDArray[np.float64]:
        """Motor noise ``n`` [control unit] of the steps so far, ``(steps, num_envs)``."""
        if not self._noise:
            return np.zeros((0, self.num_envs))
        return np.array(self._noise)

    def __call__(self, obs: ArrayLike) -> NDArray[np.float64]:
        """Actions ``(num_envs, 1)`` for env observations ``(num_envs, n_obs)``."""
        o = np.asarray(obs, dtype=float)
        if o.ndim == 1:
            o = o[None, :]
        if self._fresh:
            agent_obs = self.interface.reset(o)
            self._fresh = False
        else:
            agent_obs = self.interface.observe(o)
        action = self.interface.act(self.agent.predict(agent_obs))
        if self.interface.noise is not None:
            self._noise.append(self.interface.last_noise.copy())
        return action


def rms_error(episode: Episode) -> float:
    """RMS tracking error [rad] over all runs and samples of ``episode``."""
    return float(np.sqrt(np.mean(np.square(episode.e))))


def simulate_agent(
    agent: str | Path | Agent = PRETRAINED,
    runs: int = 1,
    *,
    seed: int | None = 0,
    task: TrackingTask | None = None,
    run_in: float | None = None,
    out: str | Path | None = None,
) -> Episode:
    """Fly an agent on the paper's forcing functions and record the measurement window.

    Parameters
    ----------
    agent : path, ``"pretrained"`` or Agent
        The agent (see :func:`load_agent`).
    runs : int
        Runs flown at once. The agent is deterministic, so runs differ only by their motor
        noise (if the agent has any); without it they are identical.
    seed : int or None
        Seed of the motor noise and of the env's reset.
    task : TrackingTask, optional
        The condition; by default the agent's env with the paper's forcing functions, run-in
        (8.08 s, flown from rest) and window (81.92 s). A given task must have the agent's
        observation layout, ``max_control`` and ``dt``.
    run_in : float, optional
        Override the task's run-in [s] (flown from rest; the window follows it).
    out : path, optional
        Also save the episode there (``.npz``, ``.mat``, or ``.csv`` for one run; one run is
        saved with ``(samples,)`` signals, as ``mlid simulate`` does).

    Returns
    -------
    Episode
        Signals ``(runs, samples)``; ``n`` is the motor noise [control unit], zero without it.
    """
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ValueError(f"runs must be a positive integer; got {runs!r}")
    the_agent = load_agent(agent)
    s = the_agent.settings
    task = task if task is not None else s.task()
    if run_in is not None:
        task = dataclasses.replace(task, run_in=run_in)
    pilot = AgentPilot(the_agent, runs, task=task, seed=seed)
    meta = {
        "pilot": "rl_agent",
        "agent": str(agent) if not isinstance(agent, Agent) else "in-memory",
        "algo": s.algo,
        "seed": seed,
        "remnant": (
            f"motor noise {s.limitations.motor_noise} ({s.limitations.motor_noise_kind})"
            if s.limitations.motor_noise > 0
            else "none"
        ),
        "settings": {k: v for k, v in s.to_dict().items() if k != "training"},
        "run_in": task.run_in,
        "dt": task.dt,
    }
    ep = record(task, pilot, runs, seed=seed, reset=pilot.reset, metadata=meta)
    n0, nm = task.run_in_steps, task.measurement_steps
    n = pilot.noise[n0 : n0 + nm].T if pilot.interface.noise is not None else np.zeros_like(ep.u)
    ep = dataclasses.replace(ep, n=n)
    if out is not None:
        (ep.run(0) if runs == 1 else ep).save(out)
    return ep


# ---------------------------------------------------------------------- training
def default_hyperparameters(algo: str) -> dict[str, Any]:
    """The SB3 keyword arguments :func:`train_agent` uses (JSON-ready; ``activation_fn`` by name).

    PPO: 8192 samples per update (16 envs x 512 steps), minibatches of 1024, 10 epochs,
    ``gamma = 0.99`` (a 1 s horizon at 100 Hz, about the closed loop's settling time),
    ``log_std_init = -0.5`` (see the module docstring) and a 2 x 64 tanh MLP for actor and
    critic. SAC: SB3's defaults with a 2 x 64 network, 1,000 warm-up steps and a
    100,000-sample buffer.
    """
    algo = algo.lower() if isinstance(algo, str) else algo
    _algorithm_class(algo)
    if algo == "ppo":
        return {
            "n_steps": 512,
            "batch_size": 1024,
            "n_epochs": 10,
            "learning_rate": 3e-4,
            "gamma": 0.99,
            "gae_lambda": 0.95,
            "clip_range": 0.2,
            "ent_coef": 0.0,
            "max_grad_norm": 0.5,
            "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -0.5, "activation_fn": "tanh"},
        }
    return {
        "learning_rate": 3e-4,
        "buffer_size": 100_000,
        "learning_starts": 1000,
        "batch_size": 256,
        "gamma": 0.99,
        "tau": 0.005,
        "train_freq": 1,
        "gradient_steps": 1,
        "policy_kwargs": {"net_arch": [64, 64], "activation_fn": "relu"},
    }


def sb3_kwargs(hyper: dict[str, Any]) -> dict[str, Any]:
    """SB3 keyword arguments from JSON-ready ``hyper`` (``activation_fn`` by name -> class)."""
    kwargs = copy.deepcopy(hyper)
    pk = kwargs.get("policy_kwargs")
    if pk and isinstance(pk.get("activation_fn"), str):
        name = pk["activation_fn"]
        if name not in _ACTIVATIONS:
            raise ValueError(f"activation_fn must be one of {_ACTIVATIONS}; got {name!r}")
        pk["activation_fn"] = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[name]
    return kwargs


@dataclass(frozen=True)
class TrainingResult:
    """What :func:`train_agent` produced.

    Attributes
    ----------
    agent : Agent
        The trained agent.
    path : Path or None
        Where it was saved.
    timesteps : int
        Environment steps trained (over all sub-envs).
    wall_time : float
        Training time [s].
    steps_per_second : float
        Training throughput [steps/s].
    """

    agent: Agent
    path: Path | None
    timesteps: int
    wall_time: float
    steps_per_second: float


def train_agent(
    algo: str = "ppo",
    timesteps: int = 200_000,
    *,
    seed: int | None = 0,
    motion_cues: bool = False,
    error_rate: bool = True,
    history_length: int = 0,
    history_stride: int = 1,
    limitations: Limitations | None = None,
    max_control: float = 1.0,
    control_weight: float = 0.0,
    n_envs: int | None = None,
    random_phases: bool = True,
    reward_scale: float = 400.0,
    reward_clip: float = 100.0,
    reward_shape: str = "log",
    divergence_reset: float | None = 0.5,
    obs_clip: float = 20.0,
    hyperparameters: dict[str, Any] | None = None,
    out: str | Path | None = None,
    torch_threads: int | None = None,
    progress: bool = False,
    callback: Callable | None = None,
    verbose: int = 0,
) -> TrainingResult:
    """Train a PPO or SAC agent on ``mlid/RollTracking-v0`` (the native vector env).

    Parameters
    ----------
    algo : {"ppo", "sac"}
        Stable-Baselines3 algorithm.
    timesteps : int
        Environment steps to train (summed over the sub-envs; SB3 rounds up to whole
        rollouts). 0 returns the untrained, freshly initialised agent (a baseline).
    seed : int or None
        Seed of SB3 (network initialisation, action sampling), of the env's random phases and
        of the motor noise.
    motion_cues, error_rate : bool
        Observation options of the env (roll rate and acceleration; error rate).
    history_length, history_stride : int
        Past errors appended to the observation (0 for none) and their spacing [samples].
    limitations : Limitations, optional
        Human-like limitations, applied in training and flying alike (off by default).
    max_control : float
        Control authority of the agent's env [control unit] (see module docstring).
    control_weight : float
        Control-effort weight in the env's reward.
    n_envs : int, optional
        Runs stepped together; 16 for PPO, 1 for SAC by default.
    random_phases : bool
        Train on forcing functions with random phases (the same spectra), so the agent
        learns to track rather than memorise the paper's realisation.
    reward_scale, reward_clip, reward_shape, divergence_reset, obs_clip
        Reward shaping, divergence reset and observation clipping (see the module docstring
        and :class:`AgentSettings`).
    hyperparameters : dict, optional
        Overrides of :func:`default_hyperparameters` (SB3 keyword arguments).
    out : path, optional
        Save the agent there (a ``.zip``).
    torch_threads : int, optional
        Set ``torch.set_num_threads`` for the run (1 is fastest for these small networks on a
        busy machine and makes runs bit-reproducible); restored afterwards.
    progress : bool
        SB3's progress bar.
    callback : SB3 callback, optional
        Passed to ``model.learn``.
    verbose : int
        SB3 verbosity.

    Returns
    -------
    TrainingResult
    """
    algo_cls = _algorithm_class(algo)
    algo = algo.lower()
    if isinstance(timesteps, bool) or not isinstance(timesteps, (int, np.integer)) or timesteps < 0:
        raise ValueError(f"timesteps must be an integer >= 0; got {timesteps!r}")
    if n_envs is None:
        n_envs = 16 if algo == "ppo" else 1
    if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
        raise ValueError(f"n_envs must be a positive integer; got {n_envs!r}")
    out_path = Path(out) if out is not None else None
    if out_path is not None:
        if out_path.suffix.lower() != ".zip":
            raise ValueError(f"an agent file must end in .zip; got {str(out_path)!r}")
        if not out_path.parent.exists():
            raise FileNotFoundError(f"directory {str(out_path.parent)!r} does not exist")
    hyper = default_hyperparameters(algo)
    if hyperparameters:
        unknown_pk = hyperparameters.get("policy_kwargs")
        hyper.update(copy.deepcopy(hyperparameters))
        if unknown_pk is not None:
            hyper["policy_kwargs"] = {
                **default_hyperparameters(algo)["policy_kwargs"],
                **unknown_pk,
            }
    settings = AgentSettings(
        algo=algo,
        motion_cues=motion_cues,
        error_rate=error_rate,
        max_control=max_control,
        control_weight=control_weight,
        history_length=history_length,
        history_stride=history_stride,
        limitations=limitations if limitations is not None else Limitations(),
        obs_clip=obs_clip,
        reward_scale=reward_scale,
        reward_clip=reward_clip,
        reward_shape=reward_shape,
        divergence_reset=divergence_reset,
    )
    import stable_baselines3
    from stable_baselines3.common.vec_env import VecMonitor

    threads = torch.get_num_threads()
    if torch_threads is not None:
        torch.set_num_threads(int(torch_threads))
    try:
        venv = VecMonitor(
            RollTrackingVecEnv(n_envs, settings, random_phases=random_phases, seed=seed)
        )
        model = algo_cls(
            "MlpPolicy", venv, seed=seed, device="cpu", verbose=verbose, **sb3_kwargs(hyper)
        )
        t0 = time.perf_counter()
        if timesteps > 0:
            model.learn(total_timesteps=int(timesteps), progress_bar=progress, callback=callback)
        wall = time.perf_counter() - t0
    finally:
        torch.set_num_threads(threads)
    steps = int(model.num_timesteps)
    training = {
        "timesteps": steps,
        "seed": seed,
        "n_envs": int(n_envs),
        "random_phases": bool(random_phases),
        "hyperparameters": hyper,
        "wall_time_s": round(wall, 1),
        "steps_per_second": round(steps / wall, 1) if steps else 0.0,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }
    settings = dataclasses.replace(settings, training=training)
    agent = Agent(model, settings)
    if out_path is not None:
        agent.save(out_path)
    return TrainingResult(agent, out_path, steps, wall, steps / wall if steps else 0.0)
