"""The human-like limitations of :mod:`agents.rl.limitations` as Gymnasium wrappers.

=========================  ====================================================
wrapper                    limitation
=========================  ====================================================
:class:`ObservationDelay`  every observation entry ``delay`` seconds late
:class:`ErrorHistory`      past errors appended to the observation
:class:`NeuromuscularLag`  the low pass ``Hnm`` of Eq. (20) on the action
:class:`MotorNoise`        the remnant ``n`` added to the control (Eq. (21))
=========================  ====================================================

:func:`apply_limitations` stacks the single-env wrappers in the chain's order;
:class:`VectorPilotInterface` applies the whole chain
(:class:`~agents.rl.interface.PilotInterface`) to the native vector env
:class:`~mlid_env.vector.RollTrackingVectorEnv` (training). Both run the batched blocks of
:mod:`agents.rl.limitations`, so the wrapped env and the flown agent see the same pilot.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorEnv, VectorWrapper
from numpy.typing import NDArray

from agents.rl import limitations as blocks
from agents.rl.interface import PilotInterface
from agents.rl.limitations import Limitations, check_count, check_number, noise_rng

__all__ = [
    "ErrorHistory",
    "LimitationWrapper",
    "MotorNoise",
    "NeuromuscularLag",
    "ObservationDelay",
    "VectorPilotInterface",
    "apply_limitations",
]


def _task_of(env: gym.Env) -> Any:
    task = getattr(env.unwrapped, "task", None)
    if task is None or not hasattr(task, "obs_names"):
        raise TypeError(
            "the limitation wrappers need a roll-tracking env (with .task); got "
            f"{type(env.unwrapped).__name__}"
        )
    return task


class LimitationWrapper(gym.Wrapper):
    """Base of the single-env wrappers: one ``reset`` and one ``step``, four hooks.

    A subclass overrides what it changes: :meth:`_start` (its state before the env's reset),
    :meth:`_first` (the first observation), :meth:`_act` (the action on its way in) and
    :meth:`_observe` (the observation and ``info`` on their way out).

    Parameters
    ----------
    env : gymnasium.Env
        A roll-tracking env (possibly wrapped).
    """

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        """Reset the wrapper's state, then the env.

        Parameters
        ----------
        seed : int, optional
            Passed to the env's ``reset`` (and to the wrapper's own stream, if it has one).
        options : dict, optional
            Passed to the env's ``reset``.
        """
        self._start(seed)
        obs, info = self.env.reset(seed=seed, options=options)
        return self._first(obs), info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the env with the wrapper applied to the action and the observation.

        Parameters
        ----------
        action : array_like, shape (1,)
            The agent's normalised action [-].
        """
        obs, reward, terminated, truncated, info = self.env.step(self._act(action))
        return self._observe(obs, info), reward, terminated, truncated, info

    def _start(self, seed: int | None) -> None:
        return None

    def _first(self, obs: Any) -> Any:
        return obs

    def _act(self, action: Any) -> Any:
        return action

    def _observe(self, obs: Any, info: dict[str, Any]) -> Any:
        return obs


class ObservationDelay(LimitationWrapper):
    """Deliver every observation entry ``delay`` seconds late (whole samples).

    Parameters
    ----------
    env : gymnasium.Env
        A roll-tracking env (possibly wrapped).
    delay : float
        Delay [s], >= 0, rounded to whole samples of the env's ``dt``. At the start of a run
        the agent sees the first observation until the delayed signal arrives.
    """

    def __init__(self, env: gym.Env, delay: float) -> None:
        super().__init__(env)
        self.delay = check_number("delay", delay, low=0)
        task = _task_of(env)
        self.delay_steps = round(self.delay / task.dt)
        self._line = blocks.DelayLine(
            self.delay_steps, 1, int(np.prod(env.observation_space.shape))
        )

    def _first(self, obs: Any) -> Any:
        return self._line.reset(np.asarray(obs, dtype=float)[None])[0]

    def _observe(self, obs: Any, info: dict[str, Any]) -> Any:
        return self._line(np.asarray(obs, dtype=float)[None])[0]


class ErrorHistory(LimitationWrapper):
    """Append the past errors ``e[k - s], ..., e[k - m s]`` [rad] to the observation.

    An observation option (not a limitation): a short history lets a memoryless policy form
    rates and trends of the error it sees. Apply it *after* :class:`ObservationDelay` so the
    history is of the perceived error.

    Parameters
    ----------
    env : gymnasium.Env
        A roll-tracking env; its observation must contain ``"e"``.
    length : int
        Number ``m`` of past samples, >= 1.
    stride : int
        Spacing ``s`` of the past samples [samples], >= 1.
    """

    def __init__(self, env: gym.Env, length: int, stride: int = 1) -> None:
        super().__init__(env)
        task = _task_of(env)
        if "e" not in task.obs_names:
            raise ValueError(
                f"the error history needs 'e' in the observation; got {task.obs_names}"
            )
        self._i_e = task.obs_names.index("e")
        self._line = blocks.HistoryLine(check_count("length", length, 1), stride, 1)
        n = int(np.prod(env.observation_space.shape)) + self._line.length
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)

    def _first(self, obs: Any) -> Any:
        o = np.asarray(obs, dtype=float)
        return np.concatenate([o, self._line.reset(o[None, self._i_e])[0]])

    def _observe(self, obs: Any, info: dict[str, Any]) -> Any:
        o = np.asarray(obs, dtype=float)
        return np.concatenate([o, self._line(o[None, self._i_e])[0]])


class NeuromuscularLag(LimitationWrapper):
    """Pass the action through the neuromuscular low pass ``Hnm`` of Eq. (20).

    Parameters
    ----------
    env : gymnasium.Env
        A roll-tracking env.
    omega_nm : float
        Natural frequency [rad/s] (12.0 in Table 1).
    zeta_nm : float
        Damping ratio (0.3 in Table 1).
    """

    def __init__(self, env: gym.Env, omega_nm: float = 12.0, zeta_nm: float = 0.3) -> None:
        super().__init__(env)
        self._lag = blocks.SecondOrderLag(omega_nm, zeta_nm, _task_of(env).dt, 1)

    def _start(self, seed: int | None) -> None:
        self._lag.reset()

    def _act(self, action: Any) -> Any:
        return self._lag(np.asarray(action, dtype=float).reshape(1))


class MotorNoise(LimitationWrapper):
    """Add the remnant ``n`` [control unit] to the control: ``a + n / max_control``.

    ``info["n"]`` carries the noise of each step, so recorded runs keep their remnant.

    Parameters
    ----------
    env : gymnasium.Env
        A roll-tracking env.
    level : float
        Standard deviation of ``n`` [control unit], >= 0.
    kind : {"remnant", "white"}
        Eq. (21) filtered or white Gaussian noise.
    seed : int, optional
        Seed of the noise stream; ``reset(seed=...)`` reseeds it too. The stream is separate
        from the env's ``np_random``, so noise never changes the forcing-function phases.
    """

    def __init__(
        self, env: gym.Env, level: float, kind: str = "remnant", seed: int | None = None
    ) -> None:
        super().__init__(env)
        task = _task_of(env)
        self._max_control = task.max_control
        self._source = blocks.NoiseSource(level, kind, task.dt, 1, noise_rng(seed))
        self._n = np.zeros(1)

    def _start(self, seed: int | None) -> None:
        if seed is not None:
            self._source.rng = noise_rng(seed)
        self._source.reset()

    def _act(self, action: Any) -> Any:
        self._n = self._source()
        return np.asarray(action, dtype=float).reshape(1) + self._n / self._max_control

    def _observe(self, obs: Any, info: dict[str, Any]) -> Any:
        info["n"] = float(self._n[0])
        return obs


def apply_limitations(
    env: gym.Env,
    limitations: Limitations | None = None,
    *,
    history_length: int = 0,
    history_stride: int = 1,
    seed: int | None = None,
) -> gym.Env:
    """Wrap a single roll-tracking env in the pilot-side chain, in the module's order.

    The stack is ``NeuromuscularLag(MotorNoise(ErrorHistory(ObservationDelay(env))))``
    (outermost first; the wrappers switched off are left out): observations pass inside
    out (delay, then history), actions outside in (``Hnm``, then noise), as in
    :class:`~agents.rl.interface.PilotInterface`.

    Parameters
    ----------
    env : gymnasium.Env
        A roll-tracking env.
    limitations : Limitations, optional
        What to switch on; none by default.
    history_length, history_stride : int
        Error history (number of past samples, spacing [samples]); 0 for none.
    seed : int, optional
        Seed of the motor noise.
    """
    lim = limitations if limitations is not None else Limitations()
    if not isinstance(lim, Limitations):
        raise TypeError(f"limitations must be a Limitations; got {type(limitations).__name__}")
    if lim.observation_delay > 0:
        env = ObservationDelay(env, lim.observation_delay)
    if history_length > 0:
        env = ErrorHistory(env, history_length, history_stride)
    if lim.motor_noise > 0:
        env = MotorNoise(env, lim.motor_noise, lim.motor_noise_kind, seed=seed)
    if lim.omega_nm is not None:
        env = NeuromuscularLag(env, lim.omega_nm, lim.zeta_nm)
    return env


# --------------------------------------------------------------------- vector wrapper
class VectorPilotInterface(VectorWrapper):
    """:class:`PilotInterface` around a native roll-tracking vector env (training).

    The wrapped env must use ``AutoresetMode.NEXT_STEP`` and finish all its sub-environments
    on the same step, as :class:`~mlid_env.vector.RollTrackingVectorEnv` does; the step that
    autoresets them restarts the chain from their new first observations.

    Parameters
    ----------
    env : gymnasium.vector.VectorEnv
        A :class:`~mlid_env.vector.RollTrackingVectorEnv` (possibly wrapped).
    limitations : Limitations, optional
        What to switch on.
    history_length, history_stride : int
        Error history; 0 for none.
    seed : int, optional
        Seed of the motor noise.
    """

    def __init__(
        self,
        env: VectorEnv,
        limitations: Limitations | None = None,
        *,
        history_length: int = 0,
        history_stride: int = 1,
        seed: int | None = None,
    ) -> None:
        super().__init__(env)
        task = getattr(env.unwrapped, "task", None)
        if task is None:
            raise TypeError(
                "VectorPilotInterface needs a roll-tracking vector env (with .task); got "
                f"{type(env.unwrapped).__name__}"
            )
        self.interface = PilotInterface(
            limitations,
            obs_names=task.obs_names,
            dt=task.dt,
            max_control=task.max_control,
            num_envs=env.num_envs,
            history_length=history_length,
            history_stride=history_stride,
            seed=seed,
        )
        n = len(self.interface.obs_names)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)
        self.observation_space = spaces.Box(
            -np.inf, np.inf, shape=(env.num_envs, n), dtype=np.float64
        )
        self._pending_reset = False

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Reset the vector env and restart the chain from its first observations.

        Parameters
        ----------
        seed, options
            Passed on to the vector env's ``reset``.
        """
        obs, info = self.env.reset(seed=seed, options=options)
        self._pending_reset = False
        return self.interface.reset(obs), info

    def step(
        self, actions: Any
    ) -> tuple[NDArray[np.float64], NDArray, NDArray[np.bool_], NDArray[np.bool_], dict]:
        """Step every run through the chain (or pass the env's autoreset step through).

        Parameters
        ----------
        actions : array_like, shape (num_envs, 1)
            The agent's normalised actions [-].
        """
        if self._pending_reset:
            obs, reward, terminated, truncated, info = self.env.step(actions)
            self._pending_reset = False
            return self.interface.reset(obs), reward, terminated, truncated, info
        obs, reward, terminated, truncated, info = self.env.step(self.interface.act(actions))
        done = np.logical_or(terminated, truncated)
        if done.any():
            if not done.all():
                raise RuntimeError(
                    "VectorPilotInterface needs all sub-environments to finish on the same step; "
                    f"{int(done.sum())} of {done.size} finished"
                )
            self._pending_reset = True
        return self.interface.observe(obs), reward, terminated, truncated, info
