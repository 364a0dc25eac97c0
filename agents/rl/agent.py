"""RL agents as pilots: an SB3 model with its settings, the agent file, the shipped agents.

An :class:`Agent` is a Stable-Baselines3 model (PPO or SAC) plus the
:class:`~agents.rl.settings.AgentSettings` that define the controller around it. Both travel in
one zip (:meth:`Agent.save`): SB3's own zip with an ``mlid_agent.json`` member added, so loading
reproduces the exact controller.

The RL pilots live in one module per concept:

* :mod:`agents.rl.settings` -- :class:`~agents.rl.settings.AgentSettings` (observation
  layout, normalisation, reward shaping) and the errors of the agent file;
* :mod:`agents.rl.limitations`, :mod:`agents.rl.interface`, :mod:`agents.rl.wrappers` -- the
  human-like limitations, their chain, and the Gymnasium wrappers that apply them;
* :mod:`agents.rl.vec_env` -- the SB3 ``VecEnv`` adapter over the native vector env;
* :mod:`agents.rl.training` -- :func:`~agents.rl.training.train_agent` and its
  hyperparameters;
* :mod:`agents.rl.pilot` -- flying an agent: :class:`~agents.rl.pilot.AgentPilot`,
  :func:`~agents.rl.pilot.simulate_agent`, :func:`~agents.rl.pilot.rms_error`;
* this module -- :class:`Agent`, its file format, :func:`load_agent` and the shipped agents.

The names of the other modules can still be imported from here (``from agents.rl.agent import
train_agent``), as before the split; new code imports them from their own modules.
"""

from __future__ import annotations

import importlib
import io
import json
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray

from agents.rl import ALGORITHMS, PRETRAINED
from agents.rl.settings import (
    OBS_SCALES,
    REWARD_SHAPES,
    AgentFormatError,
    AgentSettings,
    ObservationLayoutError,
    algorithm_class,
)
from agents.rl.vec_env import RollTrackingVecEnv
from agents.rl.wrappers import apply_limitations
from identification.atomic import atomic_path
from mlid_env.task import TrackingTask

if TYPE_CHECKING:
    from agents.rl.pilot import AgentPilot

__all__ = [
    "ALGORITHMS",
    "OBS_SCALES",
    "PRETRAINED",
    "PRETRAINED_PATH",
    "REWARD_SHAPES",
    "SETTINGS_MEMBER",
    "SHIPPED_AGENTS",
    "Agent",
    "AgentFormatError",
    "AgentSettings",
    "ObservationLayoutError",
    "RollTrackingVecEnv",
    "load_agent",
    "resolve_agent_path",
]

#: The shipped agent (PPO; regenerate with ``python -m mlid.shipped.pretrained``), the file
#: that ``"pretrained"`` names.
PRETRAINED_PATH = Path(__file__).resolve().parents[1] / "data" / "pretrained_ppo.zip"
#: The shipped agents by name: ``"pretrained"`` (tracks far better than a person) and
#: ``"humanlike"`` (trained with a 0.15 s observation delay, neuromuscular filter, motor
#: noise and a control penalty; see :mod:`mlid.shipped.humanlike`).
SHIPPED_AGENTS: dict[str, Path] = {
    PRETRAINED: PRETRAINED_PATH,
    "humanlike": PRETRAINED_PATH.with_name("humanlike_ppo.zip"),
}
#: Name of the settings member inside an agent zip.
SETTINGS_MEMBER = "mlid_agent.json"

#: Names that moved to the modules that import this one; still importable from here.
_MOVED: dict[str, str] = {
    "AgentPilot": "agents.rl.pilot",
    "rms_error": "agents.rl.pilot",
    "simulate_agent": "agents.rl.pilot",
    "TrainingResult": "agents.rl.training",
    "default_hyperparameters": "agents.rl.training",
    "sb3_kwargs": "agents.rl.training",
    "train_agent": "agents.rl.training",
}


def __getattr__(name: str) -> Any:
    # PEP 562: the moved names import their modules on first use (they import this module,
    # so importing them at the top would be a cycle).
    if name in _MOVED:
        return getattr(importlib.import_module(_MOVED[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
        cls = algorithm_class(settings.algo)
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
        """Deterministic actions for *agent* observations.

        Parameters
        ----------
        obs : array_like, shape (batch, len(settings.obs_names)) or (len(obs_names),)
            Agent observations in their units (unnormalised: this method normalises).

        Returns
        -------
        ndarray, shape (batch, 1)
            Normalised actions in [-1, 1].
        """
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
        """Check that ``env`` gives the observations the agent was trained on; return its task.

        Parameters
        ----------
        env : gymnasium.Env, gymnasium.vector.VectorEnv or TrackingTask
            A roll-tracking env (possibly wrapped), a vector env, or a task.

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
        """A policy for :func:`agents.recording.record` (see :class:`~agents.rl.pilot.AgentPilot`).

        Parameters
        ----------
        num_envs : int
            Runs flown at once.
        task : TrackingTask, optional
            The env it will fly, checked against the settings.
        seed : int, optional
            Seed of the motor noise (if the agent has any).
        """
        from agents.rl.pilot import AgentPilot

        return AgentPilot(self, num_envs, task=task, seed=seed)

    def make_env(self, *, seed: int | None = None, **task_overrides: Any) -> gym.Env:
        """A single ``RollTrackingEnv`` in the agent's limitation wrappers.

        Its observations are the agent's (unnormalised; :meth:`predict` normalises), so
        ``agent.predict(obs)`` flies it step by step exactly like
        :class:`~agents.rl.pilot.AgentPilot`.

        Parameters
        ----------
        seed : int, optional
            Seed of the motor noise.
        **task_overrides
            Further :class:`~mlid_env.task.TrackingTask` arguments (``run_in`` [s], ...).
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

        Parameters
        ----------
        path : str or Path
            The file, ending in ``.zip``, in an existing directory.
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
        """Read an agent written by :meth:`save`.

        Parameters
        ----------
        path : str or Path
            The file, or a shipped agent's name (:data:`SHIPPED_AGENTS`).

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
        algo_cls = algorithm_class(settings.algo)
        try:
            model = algo_cls.load(io.BytesIO(blob), device="cpu")
        except Exception as exc:  # SB3 raises many kinds on damaged content
            raise AgentFormatError(
                f"{path}: the {settings.algo.upper()} model inside cannot be loaded: {exc}"
            ) from exc
        return cls(model, settings)


def resolve_agent_path(agent: str | Path) -> Path:
    """The file of an agent.

    Parameters
    ----------
    agent : str or Path
        A shipped agent's name (:data:`SHIPPED_AGENTS`: ``"pretrained"``, ``"humanlike"``) or
        a path, which must exist.
    """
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
    """An :class:`Agent`.

    Parameters
    ----------
    agent : str, Path or Agent
        A path, a shipped agent's name (``"pretrained"`` by default, ``"humanlike"``), or an
        agent (returned as is).
    """
    if isinstance(agent, Agent):
        return agent
    return Agent.load(agent)
