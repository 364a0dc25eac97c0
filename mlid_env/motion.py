"""The motion the pilot feels: a motion gain and an optional washout on the aircraft's motion.

A motion simulator reproduces the aircraft's roll through a motion filter. Here it is a gain
``K_mot`` (1 full motion, 0.5 half motion as in Sec. VI of Nieuwenhuizen et al. (2008), 0 none)
and, optionally, a high-pass washout ``W(s)`` (:class:`Washout`):

.. math::

    W(s) = K_w \\frac{s}{s + \\omega_b} \\ \\text{(first order)}, \\qquad
    W(s) = K_w \\frac{s^2}{s^2 + 2 \\zeta \\omega_b s + \\omega_b^2} \\ \\text{(second order)}

The felt roll rate is ``p_f = K_mot W(s) p`` and the felt roll acceleration its derivative;
both are what the environment's ``motion_cues`` observation holds. The aircraft's roll ``x``
(what is recorded and what ``Hpx`` refers to) is not filtered.

:class:`DiscreteMotion` steps the felt rate exactly for the zero-order-held plant input
``w = u + fd``: the roll rate's own dynamics
(:meth:`~mlid_env.plant.DoubleIntegrator.rate_state_space`) and the washout's state space
are joined into one system driven by ``w`` and discretised with the matrix exponential
(``Phi = e^{A dt}``, ``Gamma = int_0^dt e^{A s} B ds``; Franklin, Powell & Workman,
*Digital Control of Dynamic Systems*, 3rd ed., Sec. 6.3.1). The felt acceleration is the
mean over the sample, ``(p_f[k+1] - p_f[k]) / dt``. Without a washout
the cues are the aircraft's rate and acceleration times ``K_mot`` (themselves for ``K_mot =
1``, bit for bit).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from identification.checks import check_number
from identification.errors import InputError
from identification.lti import tf2ss

__all__ = ["DiscreteMotion", "MotionError", "Washout"]

#: A float (single env) or an ``(num_envs,)`` array (vector env).
Signal = TypeVar("Signal", float, np.ndarray)


class MotionError(InputError):
    """A motion gain or washout that cannot be used."""


@dataclass(frozen=True, kw_only=True)
class Washout:
    """High-pass washout filter of the simulator's roll motion (see module docstring).

    Parameters
    ----------
    order : {1, 2}
        First- or second-order high pass.
    break_omega : float
        Break frequency ``omega_b`` [rad/s], > 0.
    gain : float
        High-frequency gain ``K_w`` [-], > 0 (1 by default; the overall motion gain is the
        task's ``motion_gain``).
    damping : float
        Damping ratio ``zeta`` of the second-order filter [-], > 0 (0.7, a common choice;
        unused for ``order=1``).
    """

    order: int
    break_omega: float
    gain: float = 1.0
    damping: float = 0.7

    def __post_init__(self) -> None:
        if isinstance(self.order, bool) or self.order not in (1, 2):
            raise MotionError(f"washout order must be 1 or 2; got {self.order!r}")
        object.__setattr__(self, "order", int(self.order))
        for name in ("break_omega", "gain", "damping"):
            value = check_number(f"washout {name}", getattr(self, name), low=0.0, strict=True)
            object.__setattr__(self, name, value)

    @property
    def polynomials(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(num, den)`` of ``W(s)`` in descending powers of ``s``."""
        wb = self.break_omega
        if self.order == 1:
            return np.array([self.gain, 0.0]), np.array([1.0, wb])
        return np.array([self.gain, 0.0, 0.0]), np.array([1.0, 2 * self.damping * wb, wb**2])

    def frf(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """``W(j omega)`` [-] at ``omega`` [rad/s]."""
        num, den = self.polynomials
        jw = 1j * np.asarray(omega, dtype=float)
        return np.polyval(num, jw) / np.polyval(den, jw)

    def to_dict(self) -> dict[str, Any]:
        """``order``, ``break_omega`` [rad/s], ``gain``, ``damping`` (JSON-ready)."""
        return {
            "order": self.order,
            "break_omega": self.break_omega,
            "gain": self.gain,
            "damping": self.damping,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Washout:
        """Inverse of :meth:`to_dict` (``gain`` and ``damping`` optional).

        Raises
        ------
        MotionError
            For missing or unknown keys.
        """
        fields = {"order", "break_omega", "gain", "damping"}
        if not isinstance(d, dict) or not {"order", "break_omega"} <= set(d) or set(d) - fields:
            raise MotionError(
                f"washout must be a dict with 'order' and 'break_omega' (optional 'gain', "
                f"'damping'); got {d!r}"
            )
        return cls(**d)


def _affine(phi: tuple, g: tuple, state: tuple, w: Any) -> tuple:
    """``Phi state + g w`` written out term by term (same rounding for floats and arrays)."""
    out = []
    for row, gi in zip(phi, g, strict=True):
        acc = gi * w
        for pij, sj in zip(row, state, strict=True):
            acc = acc + pij * sj
        out.append(acc)
    return tuple(out)


@dataclass(frozen=True)
class DiscreteMotion:
    """The felt roll rate and acceleration, stepped with the plant (see module docstring).

    Build it with :meth:`build`. The state is a tuple: the joined system's states, then the
    felt rate ``p_f`` at the current sample.

    Attributes
    ----------
    gain : float
        Motion gain ``K_mot`` [-].
    dt : float
        Sample time [s].
    phi, g, c : tuple
        ``Phi`` (rows), ``Gamma`` and the felt rate's output row of the joined system;
        empty without a washout.
    d : float
        Feed-through of the held plant input into the felt rate (the single integrator's).
    """

    gain: float
    dt: float
    phi: tuple[tuple[float, ...], ...] = ()
    g: tuple[float, ...] = ()
    c: tuple[float, ...] = ()
    d: float = 0.0

    @property
    def filtered(self) -> bool:
        """Whether a washout acts (else the cues are ``gain`` times the aircraft's)."""
        return bool(self.g)

    @classmethod
    def build(cls, gain: float, washout: Washout | None, plant: Any, dt: float) -> DiscreteMotion:
        """The discrete felt motion of ``plant`` (a :mod:`mlid_env.plant` description).

        Parameters
        ----------
        gain : float
            Motion gain ``K_mot`` [-].
        washout : Washout or None
            The motion filter, or none.
        plant : DoubleIntegrator, Integrator or IntegratorLag
            The controlled element, whose roll-rate dynamics drive the washout.
        dt : float
            Sample time [s].
        """
        if washout is None:
            return cls(float(gain), float(dt))
        A_r, B_r, c_r, d_r = plant.rate_state_space()
        A_w, B_w, C_w, D_w = tf2ss(*washout.polynomials)
        B_w, C_w, D_w = B_w[:, 0], C_w[0], float(D_w[0, 0])
        nr, nw = A_r.shape[0], A_w.shape[0]
        n = nr + nw
        # Joined system driven by w: z_r' = A_r z_r + B_r w; z_w' = A_w z_w + B_w p,
        # p = c_r z_r + d_r w; felt rate (before the motion gain) C_w z_w + D_w p.
        A = np.zeros((n, n))
        A[:nr, :nr] = A_r
        A[nr:, :nr] = np.outer(B_w, c_r)
        A[nr:, nr:] = A_w
        B = np.r_[B_r, B_w * d_r]
        C = np.r_[D_w * c_r, C_w]
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = A
        M[:n, n] = B
        E = scipy.linalg.expm(M * dt)
        phi = tuple(tuple(float(v) for v in row) for row in E[:n, :n])
        return cls(
            float(gain),
            float(dt),
            phi=phi,
            g=tuple(float(v) for v in E[:n, n]),
            c=tuple(float(v) for v in C),
            d=float(D_w * d_r),
        )

    def initial_state(self, zero: Signal) -> tuple:
        """The state at rest; ``zero`` is ``0.0`` (single env) or ``np.zeros(num_envs)``."""
        return (zero,) * (len(self.g) + 1) if self.filtered else ()

    def step(self, state: tuple, w: Signal, p_next: Signal, acc: Signal) -> tuple[tuple, Any, Any]:
        """One sample: the state at ``k + 1`` and the felt rate and acceleration.

        Parameters
        ----------
        state : tuple
            The state at sample ``k`` (:meth:`initial_state` at rest).
        w : float or ndarray
            Plant input held over the sample [control unit].
        p_next, acc : float or ndarray
            The aircraft's roll rate at ``k + 1`` [rad/s] and its acceleration over the
            sample [rad/s^2] (the plant stepper's).

        Returns
        -------
        state_next, felt_rate, felt_acceleration
            The felt rate at ``k + 1`` [rad/s] and the felt acceleration over the sample
            [rad/s^2].
        """
        if not self.filtered:
            if self.gain == 1.0:
                return state, p_next, acc
            return state, self.gain * p_next, self.gain * acc
        n = len(self.g)
        z = _affine(self.phi, self.g, state[:n], w)
        out = self.d * w
        for ci, zi in zip(self.c, z, strict=True):
            out = out + ci * zi
        felt = self.gain * out
        return (*z, felt), felt, (felt - state[n]) / self.dt
