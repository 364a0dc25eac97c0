"""The controlled element of the roll-tracking task ``Hc``, and its exact discretisation.

Sec. V.A of the seed paper (Nieuwenhuizen et al., 2008): the system dynamics are a double
integrator ``Hc = 4 / s^2``. Labs also use a single integrator and an integrator with a lag,
so three plants are offered, each a frozen description with its frequency response
(:meth:`~DoubleIntegrator.frf`) and a zero-order-hold stepper
(:meth:`~DoubleIntegrator.discretize`):

==================  ======================  ==========================================
class               ``Hc(s)``               state over one sample ``dt``
==================  ======================  ==========================================
DoubleIntegrator    ``Kc / s^2``            ``(x, p)``, ``p`` piecewise linear
Integrator          ``Kc / s``              ``x``; ``p = Kc w`` held over the sample
IntegratorLag       ``Kc / (s (s + a))``    ``(x, p)``, ``p' = -a p + Kc w``
==================  ======================  ==========================================

``x`` is the roll angle [rad], ``p`` the roll rate [rad/s] and ``w = u + fd`` the plant input
[control unit], held over each sample (zero-order hold). For the double integrator the state
equation ``d/dt (x, p) = (p, Kc w)`` integrates exactly to

.. math::

    x_{k+1} = x_k + dt\\, p_k + K_c \\tfrac{dt^2}{2} w_k, \\qquad p_{k+1} = p_k + K_c\\, dt\\, w_k,

the zero-order-hold equivalent ``Phi = e^{A dt} = [[1, dt], [0, 1]]``,
``Gamma = int_0^dt e^{A s} B ds = Kc (dt^2 / 2, dt)``. With the lag, ``e^{-a dt}`` enters
the same closed forms (:class:`DiscreteIntegratorLag`). Each stepper returns the roll
acceleration over the sample: ``Kc w_k`` for the double integrator (exactly constant), the
mean ``(p_{k+1} - p_k) / dt`` for the others. The single integrator's roll rate is
discontinuous at the sample instants; its sampled value ``p_k`` is the rate held over the
sample just ended, ``Kc w_{k-1}`` (what the pilot can feel at ``t_k``; it lags the held rate
by half a sample on average).

The steppers are the one implementation both environments step:
:class:`~mlid_env.roll_tracking.RollTrackingEnv` with floats and
:class:`~mlid_env.vector.RollTrackingVectorEnv` with ``(num_envs,)`` arrays, with the same
operations in the same order, so the two agree to the last bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.checks import check_number
from identification.errors import InputError
from identification.pilot_model import KC_DEFAULT

__all__ = [
    "PLANTS",
    "DiscreteDoubleIntegrator",
    "DiscreteIntegrator",
    "DiscreteIntegratorLag",
    "DoubleIntegrator",
    "Integrator",
    "IntegratorLag",
    "Plant",
    "PlantError",
    "plant_from_dict",
]

#: A float (single env) or an ``(num_envs,)`` array (vector env).
Signal = TypeVar("Signal", float, np.ndarray)


class PlantError(InputError):
    """A controlled element that cannot be flown (gain, lag, or an unknown kind)."""


def _gain(Kc: Any) -> float:
    Kc = check_number("Kc", Kc)
    if Kc == 0:
        raise PlantError("Kc must be non-zero (the plant gain, rad/s^2 per control unit)")
    return Kc


def _check_dt(dt: Any) -> float:
    return check_number("dt", dt, low=0.0, strict=True)


@dataclass(frozen=True)
class DoubleIntegrator:
    """``Hc = Kc / s^2`` (Sec. V.A of the seed paper, ``Kc = 4``).

    Parameters
    ----------
    Kc : float
        Plant gain [rad/s^2 per control unit], non-zero.
    """

    Kc: float = KC_DEFAULT

    kind = "double-integrator"

    def __post_init__(self) -> None:
        object.__setattr__(self, "Kc", _gain(self.Kc))

    @property
    def polynomials(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(num, den)`` of ``Hc`` in descending powers of ``s``."""
        return np.array([self.Kc]), np.array([1.0, 0.0, 0.0])

    def frf(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """``Hc(j omega)`` [rad per control unit] at ``omega`` [rad/s] (non-zero)."""
        jw = 1j * np.asarray(omega, dtype=float)
        return self.Kc / jw**2

    def rate_state_space(self) -> tuple[NDArray, NDArray, NDArray, float]:
        """The roll rate's own dynamics ``(A, B, c, d)``: ``z' = A z + B w``, ``p = c z + d w``
        (the roll angle does not act on the rate); here ``p' = Kc w``."""
        return np.zeros((1, 1)), np.array([self.Kc]), np.ones(1), 0.0

    def discretize(self, dt: float) -> DiscreteDoubleIntegrator:
        """The zero-order-hold stepper at sample time ``dt`` [s]."""
        return DiscreteDoubleIntegrator(self.Kc, _check_dt(dt))

    def to_dict(self) -> dict[str, Any]:
        """``{"kind": "double-integrator", "Kc": ...}`` (JSON-ready)."""
        return {"kind": self.kind, "Kc": self.Kc}


@dataclass(frozen=True)
class Integrator:
    """``Hc = Kc / s``: the roll rate follows the plant input, ``p = Kc w``.

    Parameters
    ----------
    Kc : float
        Plant gain [rad/s per control unit], non-zero.
    """

    Kc: float = 1.0

    kind = "integrator"

    def __post_init__(self) -> None:
        object.__setattr__(self, "Kc", _gain(self.Kc))

    @property
    def polynomials(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(num, den)`` of ``Hc`` in descending powers of ``s``."""
        return np.array([self.Kc]), np.array([1.0, 0.0])

    def frf(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """``Hc(j omega)`` [rad per control unit] at ``omega`` [rad/s] (non-zero)."""
        return self.Kc / (1j * np.asarray(omega, dtype=float))

    def rate_state_space(self) -> tuple[NDArray, NDArray, NDArray, float]:
        """As :meth:`DoubleIntegrator.rate_state_space`; here ``p = Kc w``, no state."""
        return np.zeros((0, 0)), np.zeros(0), np.zeros(0), self.Kc

    def discretize(self, dt: float) -> DiscreteIntegrator:
        """The zero-order-hold stepper at sample time ``dt`` [s]."""
        return DiscreteIntegrator(self.Kc, _check_dt(dt))

    def to_dict(self) -> dict[str, Any]:
        """``{"kind": "integrator", "Kc": ...}`` (JSON-ready)."""
        return {"kind": self.kind, "Kc": self.Kc}


@dataclass(frozen=True)
class IntegratorLag:
    """``Hc = Kc / (s (s + a))``: a roll-rate lag of time constant ``1 / a``.

    Parameters
    ----------
    Kc : float
        Plant gain [rad/s^2 per control unit], non-zero.
    a : float
        Break frequency of the lag [rad/s], > 0 (``a -> 0`` is the double integrator).
    """

    Kc: float = KC_DEFAULT
    a: float = 1.0

    kind = "integrator-lag"

    def __post_init__(self) -> None:
        object.__setattr__(self, "Kc", _gain(self.Kc))
        object.__setattr__(self, "a", check_number("a", self.a, low=0.0, strict=True))

    @property
    def polynomials(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(num, den)`` of ``Hc`` in descending powers of ``s``."""
        return np.array([self.Kc]), np.array([1.0, self.a, 0.0])

    def frf(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """``Hc(j omega)`` [rad per control unit] at ``omega`` [rad/s] (non-zero)."""
        jw = 1j * np.asarray(omega, dtype=float)
        return self.Kc / (jw * (jw + self.a))

    def rate_state_space(self) -> tuple[NDArray, NDArray, NDArray, float]:
        """As :meth:`DoubleIntegrator.rate_state_space`; here ``p' = -a p + Kc w``."""
        return np.array([[-self.a]]), np.array([self.Kc]), np.ones(1), 0.0

    def discretize(self, dt: float) -> DiscreteIntegratorLag:
        """The zero-order-hold stepper at sample time ``dt`` [s]."""
        return DiscreteIntegratorLag(self.Kc, self.a, _check_dt(dt))

    def to_dict(self) -> dict[str, Any]:
        """``{"kind": "integrator-lag", "Kc": ..., "a": ...}`` (JSON-ready)."""
        return {"kind": self.kind, "Kc": self.Kc, "a": self.a}


#: The plants by their ``kind`` (the ``"kind"`` of :meth:`DoubleIntegrator.to_dict`).
PLANTS: dict[str, type] = {
    "double-integrator": DoubleIntegrator,
    "integrator": Integrator,
    "integrator-lag": IntegratorLag,
}

#: Any of the plant descriptions.
Plant = DoubleIntegrator | Integrator | IntegratorLag


def plant_from_dict(d: dict[str, Any]) -> Plant:
    """The plant of a ``to_dict()`` form, e.g. ``{"kind": "integrator-lag", "Kc": 4, "a": 2}``.

    Raises
    ------
    PlantError
        For a missing or unknown ``kind`` or unknown keys.
    """
    if not isinstance(d, dict) or d.get("kind") not in PLANTS:
        raise PlantError(f"plant must be a dict with 'kind' one of {sorted(PLANTS)}; got {d!r}")
    cls = PLANTS[d["kind"]]
    args = {k: v for k, v in d.items() if k != "kind"}
    allowed = set(cls.__dataclass_fields__)
    unknown = sorted(set(args) - allowed)
    if unknown:
        raise PlantError(f"plant {d['kind']!r} takes {sorted(allowed)}; got unknown {unknown}")
    return cls(**args)


# ============================================================== zero-order-hold steppers
@dataclass(frozen=True)
class DiscreteDoubleIntegrator:
    """Zero-order-hold discretisation of ``Hc = Kc / s^2`` (see module docstring).

    Parameters
    ----------
    Kc : float
        Plant gain [rad/s^2 per control unit] (4 in Sec. V.A).
    dt : float
        Sample time [s], > 0.

    Attributes
    ----------
    b_x, b_p : float
        Input gains of the roll angle and the roll rate, ``Kc dt^2 / 2`` and ``Kc dt``.
    """

    Kc: float
    dt: float
    b_x: float = field(init=False)
    b_p: float = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "b_x", self.Kc * self.dt**2 / 2.0)
        object.__setattr__(self, "b_p", self.Kc * self.dt)

    def step(self, x: Signal, p: Signal, w: Signal) -> tuple[Signal, Signal, Signal]:
        """One sample of the plant.

        Parameters
        ----------
        x : float or ndarray
            Roll angle at sample ``k`` [rad].
        p : float or ndarray
            Roll rate at sample ``k`` [rad/s].
        w : float or ndarray
            Plant input ``u + fd`` held over the sample [control unit].

        Returns
        -------
        x_next, p_next, acceleration : float or ndarray
            Roll angle [rad] and roll rate [rad/s] at sample ``k + 1``, and the roll
            acceleration ``Kc w`` over the sample [rad/s^2].
        """
        return x + self.dt * p + self.b_x * w, p + self.b_p * w, self.Kc * w


@dataclass(frozen=True)
class DiscreteIntegrator:
    """Zero-order-hold discretisation of ``Hc = Kc / s``: ``x_{k+1} = x_k + Kc dt w_k``.

    Parameters
    ----------
    Kc : float
        Plant gain [rad/s per control unit].
    dt : float
        Sample time [s], > 0.
    """

    Kc: float
    dt: float

    def step(self, x: Signal, p: Signal, w: Signal) -> tuple[Signal, Signal, Signal]:
        """One sample; arguments and results as :meth:`DiscreteDoubleIntegrator.step`.

        ``p_next = Kc w`` is the rate held over the sample; the acceleration is its mean
        over the sample, ``(p_next - p) / dt`` (the jump at ``t_k`` spread over the sample).
        """
        p_next = self.Kc * w
        return x + self.dt * p_next, p_next, (p_next - p) / self.dt


@dataclass(frozen=True)
class DiscreteIntegratorLag:
    """Zero-order-hold discretisation of ``Hc = Kc / (s (s + a))``.

    With ``E = e^{-a dt}``: ``p_{k+1} = E p_k + Kc (1 - E) / a w_k`` and
    ``x_{k+1} = x_k + (1 - E) / a p_k + Kc (dt - (1 - E) / a) / a w_k``.

    Parameters
    ----------
    Kc : float
        Plant gain [rad/s^2 per control unit].
    a : float
        Break frequency of the lag [rad/s], > 0.
    dt : float
        Sample time [s], > 0.
    """

    Kc: float
    a: float
    dt: float
    phi_xp: float = field(init=False)
    phi_pp: float = field(init=False)
    b_x: float = field(init=False)
    b_p: float = field(init=False)

    def __post_init__(self) -> None:
        decay = float(np.exp(-self.a * self.dt))
        # (1 - e^{-a dt}) / a without cancellation for small a dt.
        rise = float(-np.expm1(-self.a * self.dt) / self.a)
        object.__setattr__(self, "phi_xp", rise)
        object.__setattr__(self, "phi_pp", decay)
        object.__setattr__(self, "b_x", self.Kc * (self.dt - rise) / self.a)
        object.__setattr__(self, "b_p", self.Kc * rise)

    def step(self, x: Signal, p: Signal, w: Signal) -> tuple[Signal, Signal, Signal]:
        """One sample; arguments and results as :meth:`DiscreteDoubleIntegrator.step`
        (the acceleration is the mean over the sample, ``(p_next - p) / dt``)."""
        p_next = self.phi_pp * p + self.b_p * w
        return x + self.phi_xp * p + self.b_x * w, p_next, (p_next - p) / self.dt
