"""The closed-loop roll-tracking task of the seed paper as a Gymnasium environment."""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from mlid_env.forcing import random_phases
from mlid_env.rendering import HumanRenderer, compensatory_frame
from mlid_env.task import TrackingTask

__all__ = ["LoopState", "RollTrackingEnv", "check_action"]


def check_action(action: Any, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """Convert an action to float64 of ``shape``; raise a clear error for bad input.

    Parameters
    ----------
    action : array_like
        Normalised control(s) ``a`` [-] (the env clips them to [-1, 1] later).
    shape : tuple of int
        The expected shape: ``(1,)`` for the single env, ``(num_envs, 1)`` for the vector env.
        An array of the same size is reshaped.

    Raises
    ------
    TypeError
        If ``action`` is not real numbers: ``None``, text, booleans and complex numbers are
        refused, not converted.
    ValueError
        If its size does not fit ``shape`` or an entry is NaN or infinite.
    """
    try:
        raw = np.asarray(action)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"action must be numeric with shape {shape}; got {action!r}") from exc
    if raw.dtype.kind not in "iuf":
        # None, text ('0.5'), booleans (True) and complex numbers are refused, not coerced:
        # each is a caller's bug that a float conversion would hide.
        shown = f"{type(action).__name__} {action!r}"
        raise TypeError(
            f"action must be numeric, real numbers (float or int), with shape {shape}; got "
            f"{shown[:80]}"
        )
    a = raw.astype(np.float64, copy=False)
    if a.shape != shape:
        if a.size == int(np.prod(shape)):
            a = a.reshape(shape)
        else:
            raise ValueError(f"action must have shape {shape}; got shape {a.shape}")
    # isfinite, not a dot product: a huge finite action (1e308, clipped later) must not
    # overflow into a RuntimeWarning.
    if not np.isfinite(a).all():
        raise ValueError(f"action must be finite (no NaN or inf); got {a.reshape(-1)[:8]}")
    return a


class LoopState:
    """The loop's state and its one-sample wiring, shared by the single and the vector env.

    Holds ``_x``, ``_p``, ``_acc`` (roll angle, rate, acceleration), ``_cue`` and ``_felt``
    (the motion filter's state and the felt rate and acceleration), stepped by the task's
    discrete ``_plant`` and ``_motion``: floats in :class:`RollTrackingEnv`, ``(num_envs,)``
    arrays in :class:`~mlid_env.vector.RollTrackingVectorEnv`, the same operations in both.
    """

    def _advance_loop(self, task: TrackingTask, u: Any, ft: Any, fd: Any) -> Any:
        """One sample of the loop for the control ``u`` and forcing ``ft``, ``fd``: the state
        moves to the next sample; returns the error ``e = ft - x`` at this one."""
        x = self._x
        e = ft - x
        w = u + fd
        self._x, self._p, self._acc = self._plant.step(x, self._p, w)
        if task.motion_cues:
            self._cue, *felt = self._motion.step(self._cue, w, self._p, self._acc)
            self._felt = (felt[0], felt[1])
        return e


class RollTrackingEnv(LoopState, gym.Env[NDArray[np.float64], NDArray[np.float32]]):
    """Compensatory roll tracking of a ``Kc / s^2`` aircraft with target and disturbance.

    ## Description

    The multiloop manual-control task of Fig. 1 of the seed paper (Nieuwenhuizen et al.,
    "Modeling Human Multichannel Perception and Control Using Linear Time-Invariant Models",
    2008): the pilot sees only the tracking error ``e = ft - x`` on a compensatory display
    and controls the roll dynamics ``Hc = Kc / s^2`` (``Kc = 4``) with the control signal
    ``u``, while a disturbance ``fd`` enters at the plant input. The target ``ft`` and
    disturbance ``fd`` are the multisines of Table 2 (see :mod:`mlid_env.forcing`). The plant
    is discretised exactly with a zero-order hold at ``dt = 0.01 s`` (:mod:`mlid_env.plant`);
    ``u + fd`` is held over each sample.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the normalised control ``a``; the plant receives
    ``u = max_control * a`` (``max_control = 2.0`` by default, about five times the peak
    control of the pilot model on the paper's forcing functions). Actions outside [-1, 1] are
    clipped; NaN or infinite actions raise ``ValueError``.

    ## Observation Space

    ``Box(-inf, inf, (n,), float64)`` with, in this order:

    | Num | Observation            | Unit    | present when          |
    |-----|------------------------|---------|-----------------------|
    | 0   | error ``e = ft - x``   | rad     | always                |
    | .   | error rate ``de/dt``   | rad/s   | ``error_rate=True``   |
    | .   | roll rate ``p``        | rad/s   | ``motion_cues=True``  |
    | .   | roll acceleration      | rad/s^2 | ``motion_cues=True``  |

    The motion cues are what the vestibular system receives: the *felt* roll rate at the
    sample instant and the felt roll acceleration over the last sample interval (the
    semicircular-canal dynamics ``Hv`` belong to the pilot, not the display). With full
    motion (``motion_gain=1``, no ``washout``) they are the aircraft's: its roll rate and
    ``Kc (u + fd)`` for ``Hc = Kc / s^2``; otherwise ``motion_gain W(s)`` times those
    (:mod:`mlid_env.motion`). The recorded ``x`` is always the aircraft's roll.

    ## Rewards

    ``r_k = -(e_{k+1}^2 + control_weight * u_k^2)`` [rad^2]: minus the squared error after the
    action (plus an optional weight on control effort, 0 by default).

    ## Starting State

    Roll angle and rate zero; forcing functions at ``t = 0`` with Table 2's zero phases, or
    phases drawn uniformly from ``self.np_random`` when ``random_phases=True``.

    ## Episode End

    Never terminated; ``truncated`` after ``run_in + measurement_time`` (8.08 s + 81.92 s =
    90 s, 9000 steps). ``info`` carries the sample the action was applied at: ``t`` [s],
    ``ft``, ``fd``, ``e``, ``x``, ``u`` and ``in_measurement`` (whether the sample belongs to
    the measurement window), so that episodes can be recorded.

    ## Arguments

    ``gymnasium.make("mlid/RollTracking-v0", motion_cues=False, error_rate=False,
    control_weight=0.0, max_control=2.0, random_phases=False, run_in=8.08,
    measurement_time=None, target=None, disturbance=None, dt=0.01, Kc=4.0,
    target_scale=1.0, disturbance_scale=1.0, motion_gain=1.0, washout=None, plant=None,
    render_mode=None)``; ``render_mode="rgb_array"`` returns frames, ``"human"`` draws them
    in a pygame window at ``metadata["render_fps"]`` (pygame-ce, ``pip install mlid[fly]``;
    each ``reset`` and ``step`` draws, paced to that rate); see
    :class:`~mlid_env.task.TrackingTask` for each. ``reset`` accepts
    ``options`` with ``target``, ``disturbance`` (:class:`~identification.multisine.Multisine`),
    ``run_in``, ``measurement_time`` [s] and ``random_phases`` (bool).

    ## Version History

    * v0: initial version.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 100}

    def __init__(
        self,
        *,
        render_mode: str | None = None,
        task: TrackingTask | None = None,
        **task_kwargs: Any,
    ) -> None:
        if task is not None and task_kwargs:
            raise TypeError(
                f"give either task or task keyword arguments, not both; got {sorted(task_kwargs)}"
            )
        if task is None:
            task_kwargs = {
                k: v for k, v in task_kwargs.items() if v is not None or k == "measurement_time"
            }
            try:
                task = TrackingTask(**task_kwargs)
            except TypeError as exc:
                if "unexpected keyword" in str(exc):
                    raise TypeError(f"RollTrackingEnv got an unknown argument: {exc}") from None
                raise
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None, 'rgb_array' or 'human'; got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.task = task
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        n_obs = len(task.obs_names)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float64)
        self._episode_task = task
        self._k = 0
        self._x = 0.0
        self._p = 0.0
        self._acc = 0.0
        self._plant = task.discrete_plant()
        self._motion = task.discrete_motion()
        self._cue: tuple = ()
        self._felt = (0.0, 0.0)
        self._ft: list[float] = []
        self._fd: list[float] = []
        self._ft_rate: list[float] = []
        self._window: HumanRenderer | None = None

    # ---------------------------------------------------------------- API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Start an episode from rest (see Starting State).

        Parameters
        ----------
        seed : int, optional
            Seeds ``self.np_random`` (the random phases with ``random_phases=True``).
        options : dict, optional
            Overrides for this episode only: ``target``, ``disturbance`` (Multisine),
            ``run_in``, ``measurement_time`` [s], ``random_phases`` (bool).

        Returns
        -------
        observation : ndarray
            The first observation (see Observation Space).
        info : dict
            ``t`` [s] and the episode's ``target`` and ``disturbance``.
        """
        super().reset(seed=seed)
        task = self.task.with_options(options)
        if task.random_phases:
            task = dataclasses.replace(
                task,
                target=random_phases(task.target, self.np_random),
                disturbance=random_phases(task.disturbance, self.np_random),
            )
        self._episode_task = task
        t = task.time()
        target, disturbance = task.target_forcing, task.disturbance_forcing
        self._ft = target(t).tolist()
        self._fd = disturbance(t).tolist()
        self._ft_rate = target.derivative(t).tolist() if task.error_rate else []
        self._k = 0
        self._x = self._p = self._acc = 0.0
        self._plant = task.discrete_plant()
        self._motion = task.discrete_motion()
        self._cue = self._motion.initial_state(0.0)
        self._felt = (0.0, 0.0)
        if self.render_mode == "human":
            self.render()
        return self._obs(), {"t": 0.0, "target": target, "disturbance": disturbance}

    def step(
        self, action: Any
    ) -> tuple[NDArray[np.float64], SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply one action over one sample ``dt``.

        Parameters
        ----------
        action : array_like, shape (1,)
            Normalised control ``a`` [-]; clipped to [-1, 1], ``u = max_control * a``.

        Returns
        -------
        observation, reward, terminated, truncated, info
            See Observation Space, Rewards [rad^2] and Episode End.
        """
        task = self._episode_task
        k = self._k
        if k >= task.total_steps or not self._ft:
            raise RuntimeError(
                "step() called on a finished or un-reset episode; call reset() first"
            )
        a = check_action(action, (1,))
        u = task.max_control * min(max(float(a[0]), -1.0), 1.0)
        ft, fd, x = self._ft[k], self._fd[k], self._x
        e = self._advance_loop(task, u, ft, fd)
        self._k = k + 1
        obs = self._obs()
        e_next = obs[0]
        reward = -(e_next * e_next + task.control_weight * u * u)
        info = {
            "t": k * task.dt,
            "ft": ft,
            "fd": fd,
            "e": e,
            "x": x,
            "u": u,
            "in_measurement": k >= task.run_in_steps,
        }
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), False, self._k >= task.total_steps, info

    def render(self) -> NDArray[np.uint8] | None:
        """The display: a frame (``"rgb_array"``), a window (``"human"``), else ``None``."""
        e = self._ft[self._k] - self._x if self._ft else 0.0
        if self.render_mode == "human":
            if self._window is None:
                self._window = HumanRenderer(fps=self.metadata["render_fps"])
            self._window.draw(e)
            return None
        if self.render_mode != "rgb_array":
            return None
        return compensatory_frame(e)

    def close(self) -> None:
        """Close the ``"human"`` window, if one is open."""
        if self._window is not None:
            self._window.close()
            self._window = None
        super().close()

    # ------------------------------------------------------------ helpers
    def _obs(self) -> NDArray[np.float64]:
        k = self._k
        e = self._ft[k] - self._x
        task = self._episode_task
        if not (task.error_rate or task.motion_cues):
            return np.array([e])
        obs = [e]
        if task.error_rate:
            obs.append(self._ft_rate[k] - self._p)
        if task.motion_cues:
            obs += list(self._felt)
        return np.array(obs)
