"""The multichannel pilot model of Fig. 5 / Table 1 as a discrete-time controller.

The pilot acts on the environment's observations: the error ``e`` (visual path) and the roll
rate ``p`` (vestibular path, the ``motion_cues`` observation). In continuous time

.. math::

    u = \\underbrace{K_v (1 + \\tau_{vl} s) H_{nm}(s)}_{F_v(s)} e^{-\\tau_v s} e
      - \\underbrace{K_m\\, s\\, H_v(s) H_{nm}(s)}_{F_m(s)} e^{-\\tau_m s} p + n

which is ``Hpe e - Hpx x + n`` with ``Hpx = s F_m e^{-tau_m s}`` since ``p = s x``. Both
paths are discretised with :func:`~agents.discretization.foh_delay_discretize`: exact delays at
any value, exact for the piecewise-linear roll rate of the zero-order-held plant, and within
the triangle hold's ``(omega dt)^2 / 12`` (0.22 % at 16.3 rad/s) for the error.

The same class flies one environment (``num_envs=1``, observations of shape ``(n_obs,)``) or a
vector environment (observations ``(num_envs, n_obs)``): one set of matrix products per step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.discretization import foh_delay_discretize
from identification.pilot_model import PilotModelParameters

__all__ = ["DelayedPath", "PilotModelPilot", "PilotModelPolynomials", "pilot_model_polynomials"]


@dataclass(frozen=True)
class DelayedPath:
    """A continuous path ``num(s) / den(s) * e^{-delay s}``.

    Attributes
    ----------
    num, den : ndarray
        Polynomial coefficients in descending powers of ``s``.
    delay : float
        Pure time delay [s].
    """

    num: NDArray[np.float64]
    den: NDArray[np.float64]
    delay: float


@dataclass(frozen=True)
class PilotModelPolynomials:
    """Fig. 5 as polynomials in ``s``: ``u = Hnm (V e^{-tau_v s} e - M e^{-tau_m s} p)``.

    Attributes
    ----------
    visual : DelayedPath
        ``V = Kv (1 + tau_vl s)`` behind ``tau_v`` [control unit / rad], input the error ``e``.
    vestibular : DelayedPath
        ``M = Km s Hv = Km s (1 + tau_v1 s) / (1 + tau_v2 s)`` (Eq. (19)) behind ``tau_m``
        [control unit / (rad/s)], input the roll rate ``p``.
    neuromuscular : tuple of ndarray
        ``(num, den)`` of ``Hnm = omega_nm^2 / (s^2 + 2 zeta_nm omega_nm s + omega_nm^2)``,
        Eq. (20).
    """

    visual: DelayedPath
    vestibular: DelayedPath
    neuromuscular: tuple[NDArray[np.float64], NDArray[np.float64]]

    def with_neuromuscular(self) -> tuple[DelayedPath, DelayedPath]:
        """The two paths with ``Hnm`` in each: ``(F_v, F_m)`` of the module docstring."""
        nm_num, nm_den = self.neuromuscular
        return tuple(  # type: ignore[return-value]
            DelayedPath(np.polymul(q.num, nm_num), np.polymul(q.den, nm_den), q.delay)
            for q in (self.visual, self.vestibular)
        )


def pilot_model_polynomials(params: PilotModelParameters) -> PilotModelPolynomials:
    """The pilot model of Fig. 5 (Eqs. (19), (20)) as polynomials in ``s``.

    Parameters
    ----------
    params : PilotModelParameters
        Pilot-model parameters (Table 1).

    Returns
    -------
    PilotModelPolynomials
    """
    p = params
    wn2 = p.omega_nm**2
    return PilotModelPolynomials(
        visual=DelayedPath(np.array([p.tau_vl, 1.0]) * p.Kv, np.array([1.0]), p.tau_v),
        vestibular=DelayedPath(
            np.array([p.tau_v1, 1.0, 0.0]) * p.Km, np.array([p.tau_v2, 1.0]), p.tau_m
        ),
        neuromuscular=(np.array([wn2]), np.array([1.0, 2 * p.zeta_nm * p.omega_nm, wn2])),
    )


class PilotModelPilot:
    """Batched discrete-time multichannel pilot model.

    Parameters
    ----------
    params : PilotModelParameters
        Pilot-model parameters (Table 1 by default).
    dt : float
        Sample time of the environment [s].
    obs_names : sequence of str
        The environment's observation layout (``task.obs_names``); needs ``"e"`` and, unless
        ``Km == 0``, ``"roll_rate"`` (create the env with ``motion_cues=True``).
    max_control : float
        The environment's control authority; actions are ``u / max_control``.
    num_envs : int
        Number of runs flown at once.

    Notes
    -----
    The remnant ``n`` is a sequence given to :meth:`reset` (shape ``(steps, num_envs)``),
    generated outside by :func:`agents.remnant.unit_remnant` and scaled per run by
    :func:`agents.simulation.simulate_pilot_model`; without it the pilot is noise-free.
    """

    def __init__(
        self,
        params: PilotModelParameters | None = None,
        *,
        dt: float = 0.01,
        obs_names: Sequence[str] = ("e", "roll_rate", "roll_acceleration"),
        max_control: float = 2.0,
        num_envs: int = 1,
    ) -> None:
        self.params = params if params is not None else PilotModelParameters()
        if not isinstance(self.params, PilotModelParameters):
            raise TypeError(f"params must be PilotModelParameters; got {type(params).__name__}")
        obs_names = tuple(obs_names)
        if "e" not in obs_names:
            raise ValueError(
                f"the pilot model needs the error 'e' in the observation; got {obs_names}"
            )
        if self.params.Km != 0 and "roll_rate" not in obs_names:
            raise ValueError(
                "the pilot model's vestibular path needs the roll rate: create the environment "
                f"with motion_cues=True (observation layout was {obs_names})"
            )
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1; got {num_envs}")
        self.dt = float(dt)
        self.max_control = float(max_control)
        self.num_envs = int(num_envs)
        self._i_e = obs_names.index("e")
        self._i_p = obs_names.index("roll_rate") if "roll_rate" in obs_names else None
        paths = pilot_model_polynomials(self.params).with_neuromuscular()
        visual, vest = (foh_delay_discretize(q.num, q.den, q.delay, dt) for q in paths)
        self.visual, self.vestibular = visual, vest
        nv, nm = visual.n_states, vest.n_states
        self._Phi = np.zeros((nv + nm, nv + nm))
        self._Phi[:nv, :nv] = visual.Phi
        self._Phi[nv:, nv:] = vest.Phi
        self._G = np.zeros((nv + nm, 6))
        self._G[:nv, :3] = visual.G
        self._G[nv:, 3:] = vest.G
        self._C = np.concatenate([visual.C, -vest.C])
        # History ring buffers are written twice (at pos and pos + L), so the three delayed
        # samples each path needs are always one contiguous slice, oldest first.
        self._len = max(visual.m, vest.m) + 3
        # One matrix product per step: [s_k; u_k] = M [s_{k-1}; V_e; V_p], with the delayed
        # samples V oldest first and the output row C folded in (u_k = C s_k).
        ns = nv + nm
        step = np.hstack([self._Phi, self._G[:, 2::-1], self._G[:, :2:-1]])
        self._M = np.vstack([step, self._C @ step])
        self._ns = ns
        self._remnant: NDArray[np.float64] | None = None
        self.reset()

    # --------------------------------------------------------------- API
    def reset(self, remnant: ArrayLike | None = None) -> None:
        """Start a new run: zero states and histories.

        Parameters
        ----------
        remnant : array_like, optional
            Remnant ``n`` [control unit] added to the control, shape ``(steps, num_envs)``
            (one row per step, as :func:`agents.remnant.unit_remnant` makes it; a 1-D array
            for one env). Steps beyond its length get no remnant.
        """
        b = self.num_envs
        self._z = np.zeros((self._ns + 6, b))  # [s; V_e; V_p]
        self._hist_e = np.zeros((2 * self._len, b))  # error history (ring buffer, doubled)
        self._hist_p = np.zeros((2 * self._len, b))  # roll-rate history
        self._pos = 0
        self._k = 0
        if remnant is None:
            self._remnant = None
        else:
            n = np.asarray(remnant, dtype=float)
            if n.ndim == 1:
                n = n[:, None]
            if n.ndim != 2 or n.shape[1] != b:
                raise ValueError(f"remnant must have shape (steps, {b}); got {n.shape}")
            self._remnant = np.ascontiguousarray(n)

    @property
    def remnant(self) -> NDArray[np.float64] | None:
        """The remnant ``(steps, num_envs)`` given to :meth:`reset` [control unit], or ``None``."""
        return self._remnant

    def at_rest(self) -> bool:
        """Whether no step has been taken since construction or :meth:`reset` (zero state)."""
        return self._k == 0

    def control(self, obs: ArrayLike) -> NDArray[np.float64]:
        """Control signal ``u`` [control unit] for the observation(s) of one step.

        Parameters
        ----------
        obs : array_like, shape (n_obs,) or (num_envs, n_obs)
            The environment's observations in ``obs_names`` order (``e`` [rad], ``roll_rate``
            [rad/s], ...).

        Returns
        -------
        ndarray, shape (num_envs,)
            ``u`` [control unit], the remnant of this step included.
        """
        o = np.asarray(obs, dtype=float)
        if o.ndim == 1:
            o = o[None, :]
        if o.shape[0] != self.num_envs:
            raise ValueError(
                f"expected observations for {self.num_envs} env(s); got shape {o.shape}"
            )
        L = self._len
        pos = self._pos
        e = o[:, self._i_e]
        self._hist_e[pos] = e
        self._hist_e[pos + L] = e
        if self._i_p is not None:
            p = o[:, self._i_p]
            self._hist_p[pos] = p
            self._hist_p[pos + L] = p
        # Rows v_{k-m-2}, v_{k-m-1}, v_{k-m} of each path.
        me, mp = self.visual.m, self.vestibular.m
        z, ns = self._z, self._ns
        z[ns : ns + 3] = self._hist_e[pos + L - me - 2 : pos + L - me + 1]
        z[ns + 3 :] = self._hist_p[pos + L - mp - 2 : pos + L - mp + 1]
        su = self._M @ z
        z[:ns] = su[:ns]
        u = su[ns]
        if self.visual.D:
            a_v = self.visual.alpha
            u += self.visual.D * ((1 - a_v) * z[ns + 2] + a_v * z[ns + 1])
        if self.vestibular.D:
            a_m = self.vestibular.alpha
            u -= self.vestibular.D * ((1 - a_m) * z[ns + 5] + a_m * z[ns + 4])
        if self._remnant is not None and self._k < self._remnant.shape[0]:
            u += self._remnant[self._k]
        self._pos = (pos + 1) % L
        self._k += 1
        return u

    def __call__(self, obs: ArrayLike) -> NDArray[np.float64]:
        """Normalised action ``u / max_control`` for the observation(s) of one step.

        Parameters
        ----------
        obs : array_like, shape (n_obs,) or (num_envs, n_obs)
            As for :meth:`control`.

        Returns
        -------
        ndarray
            ``(1,)`` for one env's observation, else ``(num_envs, 1)`` [-].
        """
        u = self.control(obs)
        u /= self.max_control
        return u.reshape(-1, 1) if np.ndim(obs) > 1 else u.reshape(1)

    # ------------------------------------------------------ frequency domain
    def frf(self, omega: ArrayLike) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
        """``(Hpe, Hpx)`` of the *discrete* pilot (for the known-answer tests).

        ``Hpx`` uses ``p = j omega x``, which holds for the sampled roll rate of the ZOH plant
        up to its (negligible) image components.

        Parameters
        ----------
        omega : array_like
            Frequencies at which the recursions are evaluated [rad/s].

        Returns
        -------
        Hpe, Hpx : ndarray of complex
            [control unit / rad].
        """
        w = np.asarray(omega, dtype=float)
        return self.visual.frf(w, self.dt), 1j * w * self.vestibular.frf(w, self.dt)
