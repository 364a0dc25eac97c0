"""The Stable-Baselines3 ``VecEnv`` over the native roll-tracking vector env (training).

SB3 2.9 accepts only its own ``VecEnv`` (anything else is wrapped as a single env in a
``DummyVecEnv``), hence this adapter: ``num_envs`` runs of
:class:`~mlid_env.vector.RollTrackingVectorEnv` step in one numpy operation, the agent's
limitation chain (:class:`~agents.rl.wrappers.VectorPilotInterface`) acts on all of them, and
observations and rewards are normalised and shaped by the agent's
:class:`~agents.rl.settings.AgentSettings`.

Divergence reset
    when the error of any run exceeds ``settings.divergence_reset`` all runs are cut as if a
    time limit had been reached (SB3 bootstraps with the value of the last state, so a cut is
    not an end of the task that the agent could seek or avoid) and restart from rest with new
    phases. Without it an early policy spends most of a 90 s episode far from any state worth
    learning about. All runs, because the native vector env resets them together.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv

from agents.rl.settings import AgentSettings
from agents.rl.wrappers import VectorPilotInterface
from mlid_env.vector import RollTrackingVectorEnv

__all__ = ["RollTrackingVecEnv"]


class RollTrackingVecEnv(VecEnv):
    """A Stable-Baselines3 ``VecEnv`` over the native vector env, with the agent's chain.

    The stack is ``RollTrackingVectorEnv`` (``num_envs`` runs in one numpy step) ->
    :class:`~agents.rl.wrappers.VectorPilotInterface` (delay, history, ``Hnm``, noise) ->
    this adapter, which normalises observations and shapes rewards (:class:`AgentSettings`),
    converts Gymnasium's ``NEXT_STEP`` autoreset into SB3's same-step one (the first
    observation of the new episode is returned with ``done``, the last one goes to
    ``info["terminal_observation"]`` with ``info["TimeLimit.truncated"] = True``, so SB3
    bootstraps the value there) and hands SB3 one small dict per sub-env.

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
        """Store the actions for :meth:`step_wait` (SB3's ``VecEnv`` API).

        Parameters
        ----------
        actions : ndarray, shape (num_envs, 1)
            Normalised actions [-].
        """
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
        """An attribute of the wrapped vector env, once per index (SB3's ``VecEnv`` API).

        Parameters
        ----------
        attr_name : str
            The attribute; ``render_mode`` is ``None`` (no rendering).
        indices : int or sequence of int, optional
            Sub-envs; all by default.
        """
        value = None if attr_name == "render_mode" else getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set an attribute of the wrapped vector env (SB3's ``VecEnv`` API).

        Parameters
        ----------
        attr_name : str
            The attribute.
        value : Any
            Its new value (shared by all sub-envs).
        indices : int or sequence of int, optional
            Ignored: the sub-envs share the vector env.
        """
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a method of the wrapped vector env once, its result per index (SB3's API).

        Parameters
        ----------
        method_name : str
            The method.
        *method_args, **method_kwargs
            Its arguments.
        indices : int or sequence of int, optional
            Sub-envs the result is listed for; all by default.
        """
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """``False`` per index: no sub-env is a wrapped single env (SB3's ``VecEnv`` API).

        Parameters
        ----------
        wrapper_class : type
            The wrapper SB3 asks about.
        indices : int or sequence of int, optional
            Sub-envs; all by default.
        """
        return [False for _ in self._get_indices(indices)]
