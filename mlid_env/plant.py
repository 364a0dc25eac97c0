"""The controlled element of the roll-tracking task, ``Hc = Kc / s^2``, discretised exactly.

Sec. V.A of the seed paper (Nieuwenhuizen et al., 2008): the system dynamics are a double
integrator ``Hc = 4 / s^2``. With state ``(x, p)`` (roll angle [rad] and roll rate [rad/s]) and
the plant input ``w = u + fd`` [control unit] held over one sample ``dt`` (zero-order hold),
the state equation ``d/dt (x, p) = (p, Kc w)`` integrates exactly to

.. math::

    x_{k+1} = x_k + dt\\, p_k + K_c \\tfrac{dt^2}{2} w_k, \\qquad p_{k+1} = p_k + K_c\\, dt\\, w_k,

the zero-order-hold equivalent ``Phi = e^{A dt} = [[1, dt], [0, 1]]``,
``Gamma = int_0^dt e^{A s} B ds = Kc (dt^2 / 2, dt)``. The roll acceleration over the sample is
``Kc w_k`` (the motion cue of the environment's observation).

:class:`DoubleIntegrator` is the one implementation both environments step:
:class:`~mlid_env.roll_tracking.RollTrackingEnv` with floats and
:class:`~mlid_env.vector.RollTrackingVectorEnv` with ``(num_envs,)`` arrays, with the same
operations in the same order, so the two agree to the last bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

__all__ = ["DoubleIntegrator"]

#: A float (single env) or an ``(num_envs,)`` array (vector env).
Signal = TypeVar("Signal", float, np.ndarray)


@dataclass(frozen=True)
class DoubleIntegrator:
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
