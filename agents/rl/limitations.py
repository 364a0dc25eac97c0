"""Human-like limitations of an RL pilot, and the error history, as one batched signal chain.

An RL agent that sees the environment's observations and drives its action straight into the
plant has none of a person's limitations. :class:`Limitations` adds them, all off by default:

==========================  ==================================================  ==============
limitation                  what it does                                        parameters
==========================  ==================================================  ==============
observation delay           every observation entry reaches the agent ``tau``   ``delay`` [s]
                            late (perception and processing delay, ``tau_v``
                            and ``tau_m`` of Table 1: 0.32 s and 0.29 s)
error history               appends past errors ``e[k - s], ..., e[k - m s]``   ``length`` m,
                            (an observation option, not a limitation)           ``stride`` s
neuromuscular lag           second-order low pass on the action, Eq. (20):      ``omega_nm``
                            ``Hnm = w^2 / (s^2 + 2 zeta w s + w^2)``            [rad/s],
                            (Table 1: 12 rad/s, 0.3)                            ``zeta_nm``
motor noise                 adds a remnant ``n`` to the control: Eq. (21)       ``level``
                            filtered or white Gaussian noise of standard        [control
                            deviation ``level``                                 unit], ``kind``
==========================  ==================================================  ==============

Order of the signal chain (the same in every form)::

    env obs --> delay --> error history --> agent --> a --> Hnm --> + n / max_control --> env

The observation is delayed before its history is taken (the agent remembers what it
perceived), and the remnant is added after the neuromuscular filter, as in Fig. 1
(``u = Hpe e - Hpx x + n`` with ``Hnm`` inside ``Hpe`` and ``Hpx``). The environment clips
the action to [-1, 1] after all of this.

This module holds the settings and the batched building blocks (:class:`DelayLine`,
:class:`HistoryLine`, :class:`SecondOrderLag`, :class:`NoiseSource`).
:class:`~agents.rl.interface.PilotInterface` chains them for ``num_envs`` runs in numpy (the
policy adapter that flies an agent, :class:`~agents.rl.pilot.AgentPilot`, uses it), and
:mod:`agents.rl.wrappers` applies the same blocks as Gymnasium wrappers (single env, and the
native vector env for training), so training and flying see the same pilot.

Discretisation: the delay is rounded to whole samples (``round(tau / dt)``; 0.32 s is exact at
``dt = 0.01 s``). ``Hnm`` is discretised with the bilinear (Tustin) transform with the
frequency prewarped at ``omega_nm``, so the resonance stays at ``omega_nm`` and the gain is 1
at DC: the discrete response at ``omega`` is exactly Eq. (20)'s at the warped frequency
``omega_nm tan(omega dt / 2) / tan(omega_nm dt / 2)``; for Table 1's filter at ``dt = 0.01 s``
it matches Eq. (20) within 0.05 % in gain and 0.06 deg in phase up to 12 rad/s (0.6 % and
0.11 deg at 20 rad/s). The Eq. (21) filter is the zero-order-hold one of
:func:`agents.remnant.remnant_filter`, normalised to unit stationary variance, and every run
starts in its stationary state (10 s warm-up).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from agents.remnant import remnant_filter
from identification.checks import check_number

__all__ = [
    "NOISE_KINDS",
    "DelayLine",
    "HistoryLine",
    "Limitations",
    "NoiseSource",
    "SecondOrderLag",
    "check_count",
    "check_number",
    "history_names",
    "noise_rng",
]

#: Spectra of the motor noise: Eq. (21) filtered (the paper's remnant) or white.
NOISE_KINDS = ("remnant", "white")
#: Settling time of the Eq. (21) filter before a run starts [s] (6.7 time constants of 1.5 s).
_NOISE_WARMUP = 10.0
#: Noise samples drawn at once (one ``lfilter`` call per block instead of per step).
_NOISE_BLOCK = 1024


def check_count(name: str, value: Any, low: int) -> int:
    """``value`` as an integer ``>= low``.

    Parameters
    ----------
    name : str
        What the message calls the count.
    value : Any
        The count as passed.
    low : int
        The smallest count accepted.

    Raises
    ------
    ValueError
        For a non-integer or a value below ``low``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}; got {value!r}")
    return int(value)


def history_names(length: int, stride: int) -> tuple[str, ...]:
    """Observation names of the error history: ``("e[k-s]", ..., "e[k-m*s]")``.

    Parameters
    ----------
    length : int
        Number ``m`` of past samples.
    stride : int
        Spacing ``s`` [samples].
    """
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
            self,
            "observation_delay",
            check_number("observation_delay", self.observation_delay, low=0),
        )
        if self.omega_nm is not None:
            object.__setattr__(
                self, "omega_nm", check_number("omega_nm", self.omega_nm, low=0, strict=True)
            )
        object.__setattr__(
            self, "zeta_nm", check_number("zeta_nm", self.zeta_nm, low=0, strict=True)
        )
        object.__setattr__(
            self, "motor_noise", check_number("motor_noise", self.motor_noise, low=0)
        )
        if self.motor_noise_kind not in NOISE_KINDS:
            raise ValueError(
                f"motor_noise_kind must be one of {NOISE_KINDS}; got {self.motor_noise_kind!r}"
            )

    @property
    def active(self) -> bool:
        """Whether any limitation is switched on."""
        return self.observation_delay > 0 or self.omega_nm is not None or self.motor_noise > 0

    def delay_steps(self, dt: float) -> int:
        """The observation delay in whole samples.

        Parameters
        ----------
        dt : float
            Sample time [s].
        """
        return round(self.observation_delay / dt)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (the keys are the constructor's arguments)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Limitations:
        """Inverse of :meth:`to_dict`.

        Parameters
        ----------
        d : dict
            Constructor arguments by name; unknown keys raise ``ValueError``.
        """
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
    run's initial value instead of jumping from zero; each call then takes the next sample
    and returns the one from ``steps`` calls before.

    Parameters
    ----------
    steps : int
        Delay [samples], >= 0.
    num_envs : int
        Runs.
    n : int
        Entries per run.
    """

    def __init__(self, steps: int, num_envs: int, n: int) -> None:
        self.steps = check_count("delay steps", steps, 0)
        self._buf = np.zeros((self.steps + 1, num_envs, n))
        self._pos = 0

    def reset(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Fill the line with the first sample and return it.

        Parameters
        ----------
        x : ndarray, shape (num_envs, n)
            The first sample.
        """
        self._buf[:] = x
        self._pos = 0
        return np.array(x, dtype=float)

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Take the next sample; return the one from ``steps`` calls before.

        Parameters
        ----------
        x : ndarray, shape (num_envs, n)
            The next sample.
        """
        if self.steps == 0:
            return np.array(x, dtype=float)
        n = self.steps + 1
        self._pos = (self._pos + 1) % n
        self._buf[self._pos] = x
        return self._buf[(self._pos + 1) % n].copy()  # the oldest: written `steps` calls ago


class HistoryLine:
    """Past values ``v[k - s], ..., v[k - m s]`` of a ``(num_envs,)`` signal, newest first.

    :meth:`reset` fills the history with the first value (as if it had been constant); each
    call then takes the next value and returns ``(num_envs, length)`` past values.

    Parameters
    ----------
    length : int
        Number ``m`` of past values, >= 0.
    stride : int
        Spacing ``s`` [samples], >= 1.
    num_envs : int
        Runs.
    """

    def __init__(self, length: int, stride: int, num_envs: int) -> None:
        self.length = check_count("history length", length, 0)
        self.stride = check_count("history stride", stride, 1)
        self._n = self.length * self.stride + 1
        self._buf = np.zeros((self._n, num_envs))
        self._pos = 0
        self._lags = np.arange(1, self.length + 1) * self.stride

    def reset(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Fill the history with the first value; return the (constant) past values.

        Parameters
        ----------
        v : ndarray, shape (num_envs,)
            The first value.
        """
        self._buf[:] = v
        self._pos = 0
        return self._take()

    def __call__(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Take the next value; return the past values ``(num_envs, length)``, lag ``s`` first.

        Parameters
        ----------
        v : ndarray, shape (num_envs,)
            The next value.
        """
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
    :meth:`reset` (the limb at rest). Each call filters one ``(num_envs,)`` sample.

    Parameters
    ----------
    omega_nm : float
        Natural frequency [rad/s], below the Nyquist frequency ``pi / dt``.
    zeta_nm : float
        Damping ratio [-], > 0.
    dt : float
        Sample time [s].
    num_envs : int
        Runs.
    """

    def __init__(self, omega_nm: float, zeta_nm: float, dt: float, num_envs: int) -> None:
        self.omega_nm = check_number("omega_nm", omega_nm, low=0, strict=True)
        self.zeta_nm = check_number("zeta_nm", zeta_nm, low=0, strict=True)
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
        self._b, self._a = np.asarray(b, dtype=float), np.asarray(a, dtype=float)
        A, B, C, D = scipy.signal.tf2ss(b, a)
        self._A, self._B = np.asarray(A), np.asarray(B)[:, 0]
        self._C, self._D = np.asarray(C)[0], float(np.asarray(D).reshape(()))
        self._s = np.zeros((self._A.shape[0], num_envs))

    def reset(self) -> None:
        """Zero the state (the limb at rest)."""
        self._s[:] = 0.0

    def __call__(self, a: NDArray[np.float64]) -> NDArray[np.float64]:
        """Filter one sample.

        Parameters
        ----------
        a : ndarray, shape (num_envs,)
            The input, the agent's action [-].
        """
        y = self._C @ self._s + self._D * a
        self._s = self._A @ self._s + np.outer(self._B, a)
        return y

    def frf(self, omega: ArrayLike, dt: float) -> NDArray[np.complex128]:
        """Frequency response of the discrete filter (``scipy.signal.freqz`` of its ``b, a``).

        Parameters
        ----------
        omega : array_like
            Frequencies to evaluate [rad/s].
        dt : float
            The sample time [s] the filter was built for.
        """
        w = np.asarray(omega, dtype=float) * dt
        return scipy.signal.freqz(self._b, self._a, worN=np.atleast_1d(w))[1].reshape(w.shape)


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
        self.level = check_number("motor_noise", level, low=0)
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


def noise_rng(seed: int | None) -> np.random.Generator:
    """The motor noise's own random stream.

    A stream of its own (the seed tagged), so the noise never shares draws with the env's
    ``np_random``.

    Parameters
    ----------
    seed : int or None
        Seed; ``None`` for fresh entropy.
    """
    if seed is None:
        return np.random.default_rng()
    return np.random.default_rng(np.random.SeedSequence([int(seed), 0x6E6F6973]))
