"""A native vector version of the roll-tracking task: B runs stepped in one numpy operation."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from mlid_env.rendering import compensatory_frame
from mlid_env.roll_tracking import LoopState, check_action
from mlid_env.task import TrackingTask

__all__ = ["RollTrackingVectorEnv"]


class RollTrackingVectorEnv(LoopState, VectorEnv):
    """``num_envs`` roll-tracking runs stepped together (same loop as ``RollTrackingEnv``).

    Dynamics, observations, rewards and ``info`` keys are those of
    :class:`~mlid_env.roll_tracking.RollTrackingEnv`, with a leading ``num_envs`` axis.
    Created by ``gymnasium.make_vec("mlid/RollTracking-v0", num_envs=B,
    vectorization_mode="vector_entry_point", ...)`` or directly.

    Autoreset follows Gymnasium's ``AutoresetMode.NEXT_STEP``: a sub-environment that
    returned ``truncated=True`` is reset by the *next* ``step`` call, which ignores its action
    and returns its first observation with reward 0 and ``terminated = truncated = False``
    (``info["autoreset"]`` marks that step). Episodes have a fixed length and every reset
    resets all sub-environments, so all of them finish and restart on the same step.

    With shared forcing-function phases (the default) the forcing functions are precomputed
    once per reset, so stepping costs a handful of array operations on ``(num_envs,)``.
    With ``random_phases=True`` every sub-environment draws its own phases and the forcing
    functions are evaluated per step.

    Parameters
    ----------
    num_envs : int
        Runs stepped together, >= 1.
    task : TrackingTask, optional
        The condition; or give its arguments as keywords (as ``gymnasium.make_vec`` does).
    render_mode : {None, "rgb_array"}
        ``"rgb_array"``: :meth:`render` returns one compensatory-display frame per run (as the
        single env's); any other mode is refused.
    **task_kwargs
        :class:`~mlid_env.task.TrackingTask` arguments (``None`` values are dropped).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": 100,
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        task: TrackingTask | None = None,
        render_mode: str | None = None,
        **task_kwargs: Any,
    ):
        if (
            isinstance(num_envs, bool)
            or not isinstance(num_envs, (int, np.integer))
            or num_envs < 1
        ):
            raise ValueError(f"num_envs must be a positive integer; got {num_envs!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or 'rgb_array' (one frame per run); got {render_mode!r}"
            )
        self.render_mode = render_mode
        if task is not None and task_kwargs:
            raise TypeError(
                f"give either task or task keyword arguments, not both; got {sorted(task_kwargs)}"
            )
        if task is None:
            task = TrackingTask(**{k: v for k, v in task_kwargs.items() if v is not None})
        self.task = task
        self.num_envs = int(num_envs)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.single_observation_space = spaces.Box(
            -np.inf, np.inf, shape=(len(task.obs_names),), dtype=np.float64
        )
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._episode_task = task
        b = self.num_envs
        # All sub-envs have the same episode length and are reset together, so they stay in
        # step: one sample counter serves them all.
        self._k = -1
        self._done = False
        self._x = np.zeros(b)
        self._p = np.zeros(b)
        self._acc = np.zeros(b)
        self._plant = task.discrete_plant()
        self._motion = task.discrete_motion()
        self._cue: tuple = ()
        self._felt = (self._p, self._acc)
        self._phases: tuple[NDArray, NDArray] | None = None
        self._run_rngs: list[np.random.Generator] | None = None
        self._ft_table: NDArray | None = None
        self._fd_table: NDArray | None = None
        self._ftr_table: NDArray | None = None

    # ----------------------------------------------------------------- API
    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Start all runs from rest.

        Parameters
        ----------
        seed : int or list of int, optional
            An int seeds ``self.np_random``, one generator that draws the phases of every run.
            A list gives one seed per run (``num_envs`` entries): run ``i`` draws its phases
            from its own generator seeded with ``seed[i]``, so it flies what
            ``RollTrackingEnv.reset(seed=seed[i])`` flies; ``self.np_random`` is seeded with
            ``seed[0]``.
        options : dict, optional
            Episode overrides, as :meth:`RollTrackingEnv.reset
            <mlid_env.roll_tracking.RollTrackingEnv.reset>` takes them.

        Returns
        -------
        observations : ndarray, shape (num_envs, n_obs)
        info : dict
            Empty.
        """
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise ValueError(
                    f"reset(seed=...) got {len(seed)} seed(s) for {self.num_envs} runs; give one "
                    "per run, or one int"
                )
            # gymnasium's own generator per seed: the single env's, and its checks of a seed.
            self._run_rngs = [seeding.np_random(s)[0] for s in seed]
            super().reset(seed=seed[0])
        else:
            if seed is not None:
                self._run_rngs = None
            super().reset(seed=seed)
        task = self.task.with_options(options)
        self._episode_task = task
        t = task.time()
        self._phases = None
        if task.random_phases:
            self._ft_table = self._fd_table = self._ftr_table = None
        else:
            target = task.target_forcing
            self._ft_table = target(t)
            self._fd_table = task.disturbance_forcing(t)
            self._ftr_table = target.derivative(t) if task.error_rate else None
        self._plant = task.discrete_plant()
        self._motion = task.discrete_motion()
        self._start()
        return self._obs(*self._forcing(0)), {}

    def _start(self) -> None:
        task = self._episode_task
        if task.random_phases and self._run_rngs is not None:
            # One generator per run, drawn in the single env's order (target, disturbance).
            draws = [
                (
                    rng.uniform(0.0, 2.0 * np.pi, size=len(task.target)),
                    rng.uniform(0.0, 2.0 * np.pi, size=len(task.disturbance)),
                )
                for rng in self._run_rngs
            ]
            self._phases = (np.array([d[0] for d in draws]), np.array([d[1] for d in draws]))
        elif task.random_phases:
            rng = self.np_random
            self._phases = (
                rng.uniform(0, 2 * np.pi, (self.num_envs, len(task.target))),
                rng.uniform(0, 2 * np.pi, (self.num_envs, len(task.disturbance))),
            )
        self._k = 0
        self._done = False
        self._x = np.zeros(self.num_envs)
        self._p = np.zeros(self.num_envs)
        self._acc = np.zeros(self.num_envs)
        self._cue = self._motion.initial_state(np.zeros(self.num_envs))
        self._felt = (self._p, self._acc)

    def step(
        self, actions: Any
    ) -> tuple[
        NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict
    ]:
        """Step every run by one sample (or autoreset them all; see the class docstring).

        Parameters
        ----------
        actions : array_like, shape (num_envs, 1)
            Normalised controls ``a`` [-]; clipped to [-1, 1], ``u = max_control * a``.

        Returns
        -------
        observations, rewards, terminated, truncated, info
            As the single env's, with a leading ``num_envs`` axis; rewards [rad^2].
        """
        if self._k < 0:
            raise RuntimeError("step() called before reset(); call reset() first")
        b = self.num_envs
        task = self._episode_task
        a = check_action(actions, (b, 1))
        if self._done:
            # NEXT_STEP autoreset: all sub-envs finished together; they start anew and
            # ignore this action.
            self._start()
            obs = self._obs(*self._forcing(0))
            info = {"autoreset": np.ones(b, dtype=bool)}
            return obs, np.zeros(b), np.zeros(b, dtype=bool), np.zeros(b, dtype=bool), info
        k = self._k
        obs, (ft, fd, e, u, x) = self.advance(a)
        shape = (b,)
        info = {
            "t": np.full(shape, k * task.dt),
            "ft": np.full(shape, ft),
            "fd": np.full(shape, fd),
            "e": e,
            "x": x,
            "u": u,
            "in_measurement": np.full(shape, k >= task.run_in_steps),
        }
        e_next = obs[:, 0]
        reward = e_next * e_next
        if task.control_weight:
            reward += task.control_weight * u * u
        np.negative(reward, out=reward)
        self._done = self._k >= task.total_steps
        return obs, reward, np.zeros(b, dtype=bool), np.full(shape, self._done), info

    def advance(self, actions: NDArray[np.float64]) -> tuple[NDArray[np.float64], tuple]:
        """One sample of the loop's dynamics, without Gymnasium's bookkeeping.

        What :meth:`step` does to the state, to the bit, for a caller that flies many steps
        and needs only the signals (:func:`agents.recording.record`): no checks of the
        action, no rewards, no ``info`` dict, no autoreset. :meth:`step` calls it.

        Parameters
        ----------
        actions : ndarray of float, shape (num_envs, 1)
            Normalised controls ``a`` [-], already checked (finite floats); clipped to
            [-1, 1], ``u = max_control * a``.

        Returns
        -------
        observations : ndarray, shape (num_envs, n_obs)
            At the next sample.
        signals : tuple
            ``(ft, fd, e, u, x)`` at this sample (the order of
            :data:`identification.episode.SIGNALS`): the forcing functions (floats with
            shared phases, else ``(num_envs,)``) and error [rad], control [control unit] and
            roll angle [rad], as ``info`` has them.

        Raises
        ------
        RuntimeError
            Before :meth:`reset` or beyond the episode's last sample.
        """
        task = self._episode_task
        if self._k < 0 or self._k >= task.total_steps:
            raise RuntimeError("advance() needs a reset env inside its episode; call reset()")
        u = np.maximum(actions[:, 0], -1.0)  # clip to the Box (np.clip costs 3x more per call)
        np.minimum(u, 1.0, out=u)
        u *= task.max_control
        k = self._k
        ft, fd = self._forcing(k)
        x = self._x
        e = self._advance_loop(task, u, ft, fd)
        self._k = k + 1
        return self._obs(*self._forcing(self._k)), (ft, fd, e, u, x)

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        """One compensatory-display frame per run (``render_mode="rgb_array"``), else ``None``."""
        if self.render_mode != "rgb_array":
            return None
        if self._k < 0:
            return tuple(compensatory_frame(0.0) for _ in range(self.num_envs))
        e = self._obs(*self._forcing(min(self._k, self._episode_task.total_steps)))[:, 0]
        return tuple(compensatory_frame(float(v)) for v in e)

    # ----------------------------------------------------------- helpers
    def _forcing(self, k: int) -> tuple[Any, Any]:
        """Forcing functions at sample ``k``: floats (shared phases) or ``(num_envs,)`` arrays."""
        if self._phases is None:
            assert self._ft_table is not None and self._fd_table is not None
            return float(self._ft_table[k]), float(self._fd_table[k])
        task = self._episode_task
        t = k * task.dt
        target, disturbance = task.target_forcing, task.disturbance_forcing
        ft = np.sin(t * target.omega + self._phases[0]) @ target.amplitude
        fd = np.sin(t * disturbance.omega + self._phases[1]) @ disturbance.amplitude
        return ft, fd

    def _obs(self, ft: Any, fd: Any) -> NDArray[np.float64]:
        del fd
        task = self._episode_task
        obs = np.empty((self.num_envs, len(task.obs_names)))
        np.subtract(ft, self._x, out=obs[:, 0])
        i = 1
        if task.error_rate:
            k = self._k
            if self._phases is None:
                assert self._ftr_table is not None
                ftr: Any = float(self._ftr_table[k])
            else:
                target = task.target_forcing
                ftr = np.cos(k * task.dt * target.omega + self._phases[0]) @ (
                    target.amplitude * target.omega
                )
            np.subtract(ftr, self._p, out=obs[:, i])
            i += 1
        if task.motion_cues:
            obs[:, i] = self._felt[0]
            obs[:, i + 1] = self._felt[1]
        return obs
