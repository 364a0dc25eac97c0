"""Flying an RL agent: the policy adapter for :func:`agents.recording.record` and episodes.

Episodes flown by :func:`simulate_agent` use the paper's forcing functions (Table 2) and are
ordinary :class:`~identification.episode.Episode` objects; they are remnant-free (``n = 0``)
unless the agent has motor noise, whose samples are then stored as ``n``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.rl import PRETRAINED
from agents.rl.agent import Agent, load_agent
from agents.rl.interface import PilotInterface
from agents.simulation import record
from identification.episode import Episode
from mlid_env.task import TrackingTask

__all__ = ["AgentPilot", "rms_error", "simulate_agent"]


class AgentPilot:
    """Policy adapter: flies an agent through :func:`agents.recording.record`.

    Deterministic actions, batched over ``num_envs`` runs (one network call per step for all
    runs), with the agent's limitation chain in its batched numpy form
    (:class:`~agents.rl.interface.PilotInterface`, the code the training wrappers use).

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
        """The actions for one step.

        Parameters
        ----------
        obs : array_like, shape (num_envs, n_obs)
            The env's observations (``task.obs_names``).

        Returns
        -------
        ndarray, shape (num_envs, 1)
            Normalised actions [-], limitations applied.
        """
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
    """RMS tracking error [rad] over all runs and samples of ``episode``.

    Parameters
    ----------
    episode : Episode
        Recorded runs; ``e`` [rad].
    """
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
