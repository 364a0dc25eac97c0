"""Human-like limitations of an RL pilot, and the error history, as Gymnasium wrappers.

An RL agent that sees the environment's observations and drives its action straight into the
plant has none of a person's limitations. The wrappers here add them, all off by default:

=========================  ==================================================  ===============
wrapper                    what it does                                        parameters
=========================  ==================================================  ===============
:class:`ObservationDelay`  every observation entry reaches the agent ``tau``    ``delay`` [s]
                           late (perception and processing delay, ``tau_v``
                           and ``tau_m`` of Table 1: 0.32 s and 0.29 s)
:class:`ErrorHistory`      appends past errors ``e[k - s], ..., e[k - m s]``   ``length`` m,
                           (an observation option, not a limitation)           ``stride`` s
:class:`NeuromuscularLag`  second-order low pass on the action, Eq. (20):      ``omega_nm``
                           ``Hnm = w^2 / (s^2 + 2 zeta w s + w^2)``            [rad/s],
                           (Table 1: 12 rad/s, 0.3)                            ``zeta_nm``
:class:`MotorNoise`        adds a remnant ``n`` to the control: Eq. (21)       ``level`` [control
                           filtered or white Gaussian noise of standard        unit], ``kind``
                           deviation ``level``
=========================  ==================================================  ===============

Order of the signal chain (the same in every form below)::

    env obs --> delay --> error history --> agent --> a --> Hnm --> + n / max_control --> env

The observation is delayed before its history is taken (the agent remembers what it
perceived), and the remnant is added after the neuromuscular filter, as in Fig. 1
(``u = Hpe e - Hpx x + n`` with ``Hnm`` inside ``Hpe`` and ``Hpx``). The environment clips
the action to [-1, 1] after all of this.

Three forms share one batched implementation (:class:`DelayLine`, :class:`HistoryLine`,
:class:`SecondOrderLag`, :class:`NoiseSource`), so training and flying see the same pilot:

* single-env ``gymnasium.Wrapper`` classes (above), stacked in the right order by
  :func:`apply_limitations`;
* :class:`PilotInterface`, the whole chain for ``num_envs`` runs in numpy, used by the policy
  adapter that flies an agent through :func:`agents.simulation.record`;
* :class:`VectorPilotInterface`, a ``gymnasium.vector.VectorWrapper`` for the native vector
  env :class:`~mlid_env.vector.RollTrackingVectorEnv` (used in training).

Discretisation: the delay is rounded to whole samples (``round(tau / dt)``; 0.32 s is exact at
``dt = 0.01 s``). ``Hnm`` is discretised with the bilinear (Tustin) transform with the
frequency prewarped at ``omega_nm``, so the resonance stays at ``omega_nm`` and the gain is 1
at DC; for Table 1's filter at ``dt = 0.01 s`` it matches Eq. (20) within 0.03 % in gain
and 0.06 deg in phase up to 12 rad/s (0.6 % and 0.11 deg at 20 rad/s). The Eq. (21)
filter is the zero-order-hold one of :func:`agents.remnant.remnant_filter`, normalised to unit
stationary variance, and every run starts in its stationary state (10 s warm-up).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import scipy.signal
from gymnasium import spaces
from gymnasium.vector import VectorEnv, VectorWrapper
from numpy.typing import ArrayLike, NDArray

from agents.remnant import remnant_filter

__all__ = [
    "NOISE_KINDS",
    "DelayLine",
    "ErrorHistory",
    "HistoryLine",
    "Limitations",
    "MotorNoise",
    "NeuromuscularLag",
    "NoiseSource",
    "ObservationDelay",
    "PilotInterface",
    "SecondOrderLag",
    "VectorPilotInterface",
    "apply_limitations",
    "history_names",
]

#: Spectra of the motor noise: Eq. (21) filtered (the paper's remnant) or white.
NOISE_KINDS = ("remnant", "white")
#: Settling time of the Eq. (21) filter before a run starts [s] (6.7 time constants of 1.5 s).
_NOISE_WARMUP = 10.0
#: Noise samples drawn at once (one ``lfilter`` call per block instead of per step).
_NOISE_BLOCK = 1024


def _number(name: str, value: Any, *, low: float = -np.inf, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number; got {type(value).__name__} {value!r}")
    value = float(value)
    bad = (value <= low) if strict else (value < low)
    if not np.isfinite(value) or bad:
        relation = ">" if strict else ">="
        raise ValueError(f"{name} must be finite and {relation} {low:g}; got {value}")
    return value


def _count(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}; got {value!r}")
    return int(value)


def history_names(length: int, stride: int) -> tuple[str, ...]:
    """Observation names of the error history: ``("e[k-s]", ..., "e[k-m*s]")``."""
    return tuple(f"e[k-{i * stride}]" for i in range(1, length + 1))


# ---------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class Limitations:
    """Human-like limitations of an RL pilot; the defaults switch every one off.

    Parameters
    ----------
    observation_delay : float
        Delay of every observation entry [s], >= 0; rounded to whole samples.
    omega_nm : float or None
        Natural frequency of the neuromuscular low pass on the action, Eq. (20) [rad/s]
        (12.0 in Table 1); ``None`` for no filter.
    zeta_nm : float
        Damping ratio of that filter (0.3 in Table 1); > 0.
    motor_noise : float
        Standard deviation of the remnant ``n`` added to the control [control unit], >= 0.
        For scale: the pilot model's control has a standard deviation of about 0.12 on the
        paper's forcing functions, so the paper's ``var(n) = 0.1 var(u)`` is about 0.037.
    motor_noise_kind : {"remnant", "white"}
        ``"remnant"``: Gaussian white noise through the Eq. (21) filter; ``"white"``: white.
    """

    observation_delay: float = 0.0
    omega_nm: float | None = None
    zeta_nm: float = 0.3
    motor_noise: float = 0.0
    motor_noise_kind: str = "remnant"

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "observation_delay", _number("observation_delay", self.observation_delay, low=0)
        )
        if self.omega_nm is not None:
            object.__setattr__(
                self, "omega_nm", _number("omega_nm", self.omega_nm, low=0, strict=True)
            )
        object.__setattr__(self, "zeta_nm", _number("zeta_nm", self.zeta_nm, low=0, strict=True))
        object.__setattr__(self, "motor_noise", _number("motor_noise", self.motor_noise, low=0))
        if self.motor_noise_kind not in NOISE_KINDS:
            raise ValueError(
                f"motor_noise_kind must be one of {NOISE_KINDS}; got {self.motor_noise_kind!r}"
            )

    @property
    def active(self) -> bool:
        """Whether any limitation is switched on."""
        return self.observation_delay > 0 or self.omega_nm is not None or self.motor_noise > 0

    def delay_steps(self, dt: float) -> int:
        """The observation delay in whole samples of ``dt`` [s]."""
        return round(self.observation_delay / dt)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (the keys are the constructor's arguments)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Limitations:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError``."""
        if not isinstance(d, dict):
            raise TypeError(f"limitations must be a dict; got {type(d).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ValueError(
                f"unknown limitation(s) {sorted(unknown)}; expected some of {sorted(known)}"
            )
        return cls(**d)


# ------------------------------------------------------------------ batched building blocks
class DelayLine:
    """Delay ``(num_envs, n)`` samples by ``steps`` samples (a ring buffer).

    :meth:`reset` fills the line with the first sample, so the delayed signal starts at the
    run's initial value instead of jumping from zero.
    """

    def __init__(self, steps: int, num_envs: int, n: int) -> None:
        self.steps = _count("delay steps", steps, 0)
        self._buf = np.zeros((self.steps + 1, num_envs, n))
        self._pos = 0

    def reset(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        self._buf[:] = x
        self._pos = 0
        return np.array(x, dtype=float)

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        if self.steps == 0:
            return np.array(x, dtype=float)
        n = self.steps + 1
        self._pos = (self._pos + 1) % n
        self._buf[self._pos] = x
        return self._buf[(self._pos + 1) % n].copy()  # the oldest: written `steps` calls ago


class HistoryLine:
    """Past values ``v[k - s], ..., v[k - m s]`` of a ``(num_envs,)`` signal, newest first.

    :meth:`reset` fills the history with the first value (as if it had been constant).
    """

    def __init__(self, length: int, stride: int, num_envs: int) -> None:
        self.length = _count("history length", length, 0)
        self.stride = _count("history stride", stride, 1)
        self._n = self.length * self.stride + 1
        self._buf = np.zeros((self._n, num_envs))
        self._pos = 0
        self._lags = np.arange(1, self.length + 1) * self.stride

    def reset(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        self._buf[:] = v
        self._pos = 0
        return self._take()

    def __call__(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        self._pos = (self._pos + 1) % self._n
        self._buf[self._pos] = v
        return self._take()

    def _take(self) -> NDArray[np.float64]:
        """``(num_envs, length)``: the lagged values, lag ``s`` first."""
        return self._buf[(self._pos - self._lags) % self._n].T


class SecondOrderLag:
    """The neuromuscular low pass of Eq. (20) on ``(num_envs,)`` actions.

    .. math:: H_{nm}(s) = \\frac{\\omega_{nm}^2}{s^2 + 2 \\zeta_{nm} \\omega_{nm} s
              + \\omega_{nm}^2}

    discretised with the prewarped bilinear transform (see module docstring); state zero at
    :meth:`reset` (the limb at rest).
    """

    def __init__(self, omega_nm: float, zeta_nm: float, dt: float, num_envs: int) -> None:
        self.omega_nm = _number("omega_nm", omega_nm, low=0, strict=True)
        self.zeta_nm = _number("zeta_nm", zeta_nm, low=0, strict=True)
        if self.omega_nm * dt >= np.pi:
            raise ValueError(
                f"omega_nm = {omega_nm} rad/s is at or above the Nyquist frequency "
                f"{np.pi / dt:.4g} rad/s of dt = {dt} s"
            )
        wn = self.omega_nm
        num, den = [wn**2], [1.0, 2 * self.zeta_nm * wn, wn**2]
        # Prewarped bilinear map s = (wn / tan(wn dt / 2)) (z - 1) / (z + 1): the discrete
        # resonance stays at wn (scipy's bilinear uses s = 2 fs (z - 1) / (z + 1)).
        b, a = scipy.signal.bilinear(num, den, fs=wn / np.tan(wn * dt / 2) / 2)
        A, B, C, D = scipy.signal.tf2ss(b, a)
        self._A, self._B = np.asarray(A), np.asarray(B)[:, 0]
        self._C, self._D = np.asarray(C)[0], float(np.asarray(D).reshape(()))
        self._s = np.zeros((self._A.shape[0], num_envs))

    def reset(self) -> None:
        self._s[:] = 0.0

    def __call__(self, a: NDArray[np.float64]) -> NDArray[np.float64]:
        y = self._C @ self._s + self._D * a
        self._s = self._A @ self._s + np.outer(self._B, a)
        return y

    def frf(self, omega: ArrayLike, dt: float) -> NDArray[np.complex128]:
        """Frequency response of the discrete filter at ``omega`` [rad/s] (sample time ``dt``)."""
        z = np.exp(1j * np.asarray(omega, dtype=float) * dt)
        n = self._A.shape[0]
        return np.array(
            [self._C @ np.linalg.solve(zi * np.eye(n) - self._A, self._B) + self._D for zi in z]
        )


class NoiseSource:
    """Motor noise for ``num_envs`` runs: one ``(num_envs,)`` sample per call [control unit].

    Parameters
    ----------
    level : float
        Standard deviation of the stationary noise [control unit].
    kind : {"remnant", "white"}
        Eq. (21) filtered noise (unit stationary variance before ``level``) or white noise.
    dt : float
        Sample time [s].
    num_envs : int
        Independent runs.
    rng : numpy.random.Generator
        Source of the white noise.
    """

    def __init__(
        self, level: float, kind: str, dt: float, num_envs: int, rng: np.random.Generator
    ) -> None:
        self.level = _number("motor_noise", level, low=0)
        if kind not in NOISE_KINDS:
            raise ValueError(f"motor_noise_kind must be one of {NOISE_KINDS}; got {kind!r}")
        self.kind = kind
        self.dt = float(dt)
        self.num_envs = int(num_envs)
        self.rng = rng
        if kind == "remnant":
            b, a = remnant_filter(dt)
            impulse = np.zeros(round(60.0 / dt))
            impulse[0] = 1.0
            h = scipy.signal.lfilter(b, a, impulse)  # 60 s: 40 time constants of 1.5 s
            self._b, self._a = b / np.sqrt(np.sum(h**2)), a
            self._zi = np.zeros((max(len(a), len(b)) - 1, self.num_envs))
        self._block = np.zeros((0, self.num_envs))
        self._i = 0

    def reset(self) -> None:
        """Start new runs: a fresh stationary noise state."""
        self._block = np.zeros((0, self.num_envs))
        self._i = 0
        if self.kind == "remnant":
            self._zi[:] = 0.0
            warm = self.rng.standard_normal((round(_NOISE_WARMUP / self.dt), self.num_envs))
            _, self._zi = scipy.signal.lfilter(self._b, self._a, warm, axis=0, zi=self._zi)

    def __call__(self) -> NDArray[np.float64]:
        if self._i >= self._block.shape[0]:
            w = self.rng.standard_normal((_NOISE_BLOCK, self.num_envs))
            if self.kind == "remnant":
                w, self._zi = scipy.signal.lfilter(self._b, self._a, w, axis=0, zi=self._zi)
            self._block = w
            self._i = 0
        n = self.level * self._block[self._i]
        self._i += 1
        return n


def _noise_rng(seed: int | None) -> np.random.Generator:
    # A stream of its own (tagged), so the noise never shares draws with the env's np_random.
    if seed is None:
        return np.random.default_rng()
    return np.random.default_rng(np.random.SeedSequence([int(seed), 0x6E6F6973]))


# ------------------------------------------------------------------------ the whole chain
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
        Error history (see :class:`ErrorHistory`); 0 for none.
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
        self.dt = _number("dt", dt, low=0, strict=True)
        self.max_control = _number("max_control", max_control, low=0, strict=True)
        self.num_envs = _count("num_envs", num_envs, 1)
        lim = self.limitations
        self.delay = DelayLine(lim.delay_steps(self.dt), self.num_envs, len(self.env_obs_names))
        self.history: HistoryLine | None = None
        if _count("history_length", history_length, 0) > 0:
            if "e" not in self.env_obs_names:
                raise ValueError(
                    f"the error history needs 'e' in the observation; got {self.env_obs_names}"
                )
            self.history = HistoryLine(history_length, history_stride, self.num_envs)
            self._i_e = self.env_obs_names.index("e")
        self.obs_names = self.env_obs_names + history_names(
            history_length, _count("history_stride", history_stride, 1)
        )
        self.lag = (
            SecondOrderLag(lim.omega_nm, lim.zeta_nm, self.dt, self.num_envs)
            if lim.omega_nm is not None
            else None
        )
        self.noise = (
            NoiseSource(
                lim.motor_noise, lim.motor_noise_kind, self.dt, self.num_envs, _noise_rng(seed)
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
        """Start new runs with their first observations ``(num_envs, n_obs)``."""
        o = self.delay.reset(self._check(obs))
        past = self.history.reset(o[:, self._i_e]) if self.history is not None else None
        if self.lag is not None:
            self.lag.reset()
        if self.noise is not None:
            self.noise.reset()
        self.last_noise = np.zeros(self.num_envs)
        return self._with_history(o, past)

    def observe(self, obs: ArrayLike) -> NDArray[np.float64]:
        """The agent's observation ``(num_envs, len(obs_names))`` for the env's ``obs``."""
        o = self.delay(self._check(obs))
        past = self.history(o[:, self._i_e]) if self.history is not None else None
        return self._with_history(o, past)

    def act(self, action: ArrayLike) -> NDArray[np.float64]:
        """The action ``(num_envs, 1)`` that reaches the environment for the agent's ``action``."""
        a = np.asarray(action, dtype=float).reshape(self.num_envs)
        if self.lag is not None:
            a = self.lag(a)
        if self.noise is not None:
            self.last_noise = self.noise()
            a = a + self.last_noise / self.max_control
        return a.reshape(self.num_envs, 1)


# ------------------------------------------------------------------ single-env wrappers
def _task_of(env: gym.Env) -> Any:
    task = getattr(env.unwrapped, "task", None)
    if task is None or not hasattr(task, "obs_names"):
        raise TypeError(
            "the limitation wrappers need a roll-tracking env (with .task); got "
            f"{type(env.unwrapped).__name__}"
        )
    return task


class ObservationDelay(gym.Wrapper):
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
        self.delay = _number("delay", delay, low=0)
        task = _task_of(env)
        self.delay_steps = round(self.delay / task.dt)
        self._line = DelayLine(self.delay_steps, 1, int(np.prod(env.observation_space.shape)))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        obs, info = self.env.reset(seed=seed, options=options)
        return self._line.reset(np.asarray(obs, dtype=float)[None])[0], info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return (
            self._line(np.asarray(obs, dtype=float)[None])[0],
            reward,
            terminated,
            truncated,
            info,
        )


class ErrorHistory(gym.Wrapper):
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
        self._line = HistoryLine(_count("length", length, 1), stride, 1)
        n = int(np.prod(env.observation_space.shape)) + self._line.length
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        obs, info = self.env.reset(seed=seed, options=options)
        o = np.asarray(obs, dtype=float)
        return np.concatenate([o, self._line.reset(o[None, self._i_e])[0]]), info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        o = np.asarray(obs, dtype=float)
        out = np.concatenate([o, self._line(o[None, self._i_e])[0]])
        return out, reward, terminated, truncated, info


class NeuromuscularLag(gym.Wrapper):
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
        self._lag = SecondOrderLag(omega_nm, zeta_nm, _task_of(env).dt, 1)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        self._lag.reset()
        return self.env.reset(seed=seed, options=options)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        a = self._lag(np.asarray(action, dtype=float).reshape(1))
        return self.env.step(a)


class MotorNoise(gym.Wrapper):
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
        self._source = NoiseSource(level, kind, task.dt, 1, _noise_rng(seed))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        if seed is not None:
            self._source.rng = _noise_rng(seed)
        self._source.reset()
        return self.env.reset(seed=seed, options=options)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        n = self._source()
        a = np.asarray(action, dtype=float).reshape(1) + n / self._max_control
        obs, reward, terminated, truncated, info = self.env.step(a)
        info["n"] = float(n[0])
        return obs, reward, terminated, truncated, info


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
    :class:`PilotInterface`.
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
        obs, info = self.env.reset(seed=seed, options=options)
        self._pending_reset = False
        return self.interface.reset(obs), info

    def step(
        self, actions: Any
    ) -> tuple[NDArray[np.float64], NDArray, NDArray[np.bool_], NDArray[np.bool_], dict]:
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
