"""The pilot-side signal chain of an RL agent for ``num_envs`` runs in numpy.

:class:`PilotInterface` chains the blocks of :mod:`agents.rl.limitations` in the order

    env obs --> delay --> error history --> agent --> a --> Hnm --> + n / max_control --> env

(see there). The policy adapter that flies an agent (:class:`~agents.rl.pilot.AgentPilot`)
and the vector wrapper of training (:class:`~agents.rl.wrappers.VectorPilotInterface`) both use
it, so training and flying run the same code.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.rl.limitations import (
    DelayLine,
    HistoryLine,
    Limitations,
    NoiseSource,
    SecondOrderLag,
    check_count,
    check_number,
    history_names,
    noise_rng,
)

__all__ = ["PilotInterface"]


class PilotInterface:
    """The pilot-side chain (delay, history, ``Hnm``, noise) for ``num_envs`` runs in numpy.

    Parameters
    ----------
    limitations : Limitations
        What to switch on.
    obs_names : sequence of str
        The environment's observation layout (``task.obs_names``); needs ``"e"`` when
        ``history_length > 0``.
    dt : float
        Sample time [s].
    max_control : float
        The environment's control authority: the noise ``n`` [control unit] enters the action
        as ``n / max_control``.
    num_envs : int
        Runs processed at once.
    history_length, history_stride : int
        Error history (see :class:`~agents.rl.wrappers.ErrorHistory`); 0 for none.
    seed : int, optional
        Seed of the motor noise.

    Notes
    -----
    Call :meth:`reset` with the first observation of a run, :meth:`observe` with every later
    one, and :meth:`act` with every action before it goes to the environment.
    ``last_noise`` holds the noise ``n`` [control unit] of the latest :meth:`act`.
    """

    def __init__(
        self,
        limitations: Limitations | None = None,
        *,
        obs_names: tuple[str, ...] | list[str],
        dt: float,
        max_control: float,
        num_envs: int = 1,
        history_length: int = 0,
        history_stride: int = 1,
        seed: int | None = None,
    ) -> None:
        self.limitations = limitations if limitations is not None else Limitations()
        if not isinstance(self.limitations, Limitations):
            raise TypeError(f"limitations must be a Limitations; got {type(limitations).__name__}")
        self.env_obs_names = tuple(obs_names)
        self.dt = check_number("dt", dt, low=0, strict=True)
        self.max_control = check_number("max_control", max_control, low=0, strict=True)
        self.num_envs = check_count("num_envs", num_envs, 1)
        lim = self.limitations
        self.delay = DelayLine(lim.delay_steps(self.dt), self.num_envs, len(self.env_obs_names))
        self.history: HistoryLine | None = None
        if check_count("history_length", history_length, 0) > 0:
            if "e" not in self.env_obs_names:
                raise ValueError(
                    f"the error history needs 'e' in the observation; got {self.env_obs_names}"
                )
            self.history = HistoryLine(history_length, history_stride, self.num_envs)
            self._i_e = self.env_obs_names.index("e")
        self.obs_names = self.env_obs_names + history_names(
            history_length, check_count("history_stride", history_stride, 1)
        )
        self.lag = (
            SecondOrderLag(lim.omega_nm, lim.zeta_nm, self.dt, self.num_envs)
            if lim.omega_nm is not None
            else None
        )
        self.noise = (
            NoiseSource(
                lim.motor_noise, lim.motor_noise_kind, self.dt, self.num_envs, noise_rng(seed)
            )
            if lim.motor_noise > 0
            else None
        )
        self.last_noise = np.zeros(self.num_envs)

    def _check(self, obs: ArrayLike) -> NDArray[np.float64]:
        o = np.asarray(obs, dtype=float)
        shape = (self.num_envs, len(self.env_obs_names))
        if o.shape != shape:
            raise ValueError(
                f"expected observations of shape {shape} (layout {self.env_obs_names}); "
                f"got shape {o.shape}"
            )
        return o

    def _with_history(self, o: NDArray[np.float64], past: NDArray | None) -> NDArray[np.float64]:
        if past is None:
            return o
        return np.concatenate([o, past], axis=1)

    def reset(self, obs: ArrayLike) -> NDArray[np.float64]:
        """Start new runs.

        Parameters
        ----------
        obs : array_like, shape (num_envs, n_obs)
            The runs' first env observations.

        Returns
        -------
        ndarray, shape (num_envs, len(obs_names))
            The agent's first observations.
        """
        o = self.delay.reset(self._check(obs))
        past = self.history.reset(o[:, self._i_e]) if self.history is not None else None
        if self.lag is not None:
            self.lag.reset()
        if self.noise is not None:
            self.noise.reset()
        self.last_noise = np.zeros(self.num_envs)
        return self._with_history(o, past)

    def observe(self, obs: ArrayLike) -> NDArray[np.float64]:
        """The agent's observation for the env's.

        Parameters
        ----------
        obs : array_like, shape (num_envs, n_obs)
            The env's observations of this step.

        Returns
        -------
        ndarray, shape (num_envs, len(obs_names))
            Delayed, with the error history appended.
        """
        o = self.delay(self._check(obs))
        past = self.history(o[:, self._i_e]) if self.history is not None else None
        return self._with_history(o, past)

    def act(self, action: ArrayLike) -> NDArray[np.float64]:
        """The action that reaches the environment.

        Parameters
        ----------
        action : array_like, shape (num_envs,) or (num_envs, 1)
            The agent's normalised actions [-].

        Returns
        -------
        ndarray, shape (num_envs, 1)
            After ``Hnm`` and with the motor noise ``n / max_control`` added [-].
        """
        a = np.asarray(action, dtype=float).reshape(self.num_envs)
        if self.lag is not None:
            a = self.lag(a)
        if self.noise is not None:
            self.last_noise = self.noise()
            a = a + self.last_noise / self.max_control
        return a.reshape(self.num_envs, 1)
