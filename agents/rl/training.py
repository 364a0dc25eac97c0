"""Training RL agents on ``mlid/RollTracking-v0``: :func:`train_agent` and its hyperparameters.

Training steps ``n_envs`` runs of the native vector env through
:class:`~agents.rl.vec_env.RollTrackingVecEnv`, with the observation normalisation, reward
shaping and divergence reset of :mod:`agents.rl.settings`.

Exploration
    the agent's env uses ``max_control = 1.0``; the pilot model's control has a standard
    deviation of about 0.12, so useful actions are about 0.1. PPO starts with an action
    standard deviation of ``exp(log_std_init) = exp(-0.5) = 0.61``: measured over seeds 0-5
    (PPO, 16 envs, motion cues), 100,000 steps give an RMS error of 0.006-0.012 rad with
    ``log_std_init = -0.5`` but 0.08-309 rad with -2. At 100 Hz one action moves the error by
    only ``Kc dt^2 / 2 = 2e-4`` per unit, so small exploration noise leaves the policy
    gradient buried in the return's variance.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecMonitor

from agents.rl.agent import Agent
from agents.rl.limitations import Limitations
from agents.rl.settings import AgentSettings, algorithm_class
from agents.rl.vec_env import RollTrackingVecEnv

__all__ = ["TrainingResult", "default_hyperparameters", "sb3_kwargs", "train_agent"]

_ACTIVATIONS = ("tanh", "relu")


def default_hyperparameters(algo: str) -> dict[str, Any]:
    """The SB3 keyword arguments :func:`train_agent` uses (JSON-ready; ``activation_fn`` by name).

    PPO: 8192 samples per update (16 envs x 512 steps), minibatches of 1024, 10 epochs,
    ``gamma = 0.99`` (a 1 s horizon at 100 Hz, about the closed loop's settling time),
    ``log_std_init = -0.5`` (see the module docstring) and a 2 x 64 tanh MLP for actor and
    critic. SAC: SB3's defaults with a 2 x 64 network, 1,000 warm-up steps and a
    100,000-sample buffer.

    Parameters
    ----------
    algo : {"ppo", "sac"}
        The algorithm.
    """
    algo = algo.lower() if isinstance(algo, str) else algo
    algorithm_class(algo)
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
    """SB3 keyword arguments from JSON-ready hyperparameters.

    Parameters
    ----------
    hyper : dict
        As :func:`default_hyperparameters` gives them; ``policy_kwargs["activation_fn"]`` by
        name (``"tanh"`` or ``"relu"``), replaced by the torch class.
    """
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
    algo_cls = algorithm_class(algo)
    algo = algo.lower()
    n_envs = _check_counts(algo, timesteps, n_envs)
    out_path = _check_out(out)
    hyper = _hyperparameters(algo, hyperparameters)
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
    with _torch_threads(torch_threads):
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
    steps = int(model.num_timesteps)
    provenance = _provenance(steps, seed, n_envs, random_phases, hyper, wall)
    agent = Agent(model, dataclasses.replace(settings, training=provenance))
    if out_path is not None:
        agent.save(out_path)
    return TrainingResult(agent, out_path, steps, wall, steps / wall if steps else 0.0)


def _check_counts(algo: str, timesteps: Any, n_envs: Any) -> int:
    """Check ``timesteps``; ``n_envs`` or its default (16 for PPO, 1 for SAC)."""
    if isinstance(timesteps, bool) or not isinstance(timesteps, (int, np.integer)) or timesteps < 0:
        raise ValueError(f"timesteps must be an integer >= 0; got {timesteps!r}")
    if n_envs is None:
        n_envs = 16 if algo == "ppo" else 1
    if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
        raise ValueError(f"n_envs must be a positive integer; got {n_envs!r}")
    return int(n_envs)


def _check_out(out: str | Path | None) -> Path | None:
    """The agent file to write (a ``.zip`` in an existing directory), checked before training."""
    if out is None:
        return None
    path = Path(out)
    if path.suffix.lower() != ".zip":
        raise ValueError(f"an agent file must end in .zip; got {str(path)!r}")
    if not path.parent.exists():
        raise FileNotFoundError(f"directory {str(path.parent)!r} does not exist")
    return path


def _hyperparameters(algo: str, overrides: dict[str, Any] | None) -> dict[str, Any]:
    """:func:`default_hyperparameters` with ``overrides``; ``policy_kwargs`` merged key by key."""
    hyper = default_hyperparameters(algo)
    if overrides:
        policy_kwargs = overrides.get("policy_kwargs")
        hyper.update(copy.deepcopy(overrides))
        if policy_kwargs is not None:
            hyper["policy_kwargs"] = {
                **default_hyperparameters(algo)["policy_kwargs"],
                **policy_kwargs,
            }
    return hyper


@contextmanager
def _torch_threads(n: int | None) -> Iterator[None]:
    """``torch.set_num_threads(n)`` for the block (unchanged for ``None``), then restored."""
    before = torch.get_num_threads()
    if n is not None:
        torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _provenance(
    steps: int,
    seed: int | None,
    n_envs: int,
    random_phases: bool,
    hyper: dict[str, Any],
    wall: float,
) -> dict[str, Any]:
    """The ``training`` record stored in the agent's settings (JSON-ready)."""
    import stable_baselines3

    return {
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
