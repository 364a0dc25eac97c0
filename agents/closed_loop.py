"""Modes of the closed loop of the pilot model and the plant: poles and the slowest time constant.

With the forcing functions at zero the loop of Fig. 1 is ``x = Hc (u + n)``, ``e = -x``,
``u = Hpe e - Hpx x``, so its poles are the roots of the characteristic equation

.. math:: 1 + H_c(s) \\left(H_{pe}(s) + H_{px}(s)\\right) = 0, \\qquad H_c = K_c / s^2

with ``Hpe + Hpx = Hnm (V e^{-tau_v s} + s M e^{-tau_m s})`` (Fig. 5; the polynomials of
:func:`agents.pilot_model.pilot_model_polynomials`). Each delay is replaced by its Pade
approximant of order :data:`PADE_ORDER` (``control.pade``); multiplying out the denominators
gives a polynomial whose roots are the poles. The Pade approximant is exact to order
``(s tau)^(2 n + 1)``: at the slowest mode (``|s| ~ 0.2`` rad/s for Table 1, ``tau ~ 0.3`` s)
its error is far below rounding, and the extra roots it brings lie near ``|s| ~ n / tau``,
far from the slow end. A path with zero gain (``Kv = 0`` or ``Km = 0``) is left out, so its
denominator (e.g. the canal lag ``1 + tau_v2 s``) brings no pole the loop does not have.

For Table 1 and ``Kc = 4`` the slowest poles are the complex pair ``-0.171 +- 0.104j`` rad/s:
a time constant of 5.86 s, set by the semicircular-canal lag ``tau_v2 = 6 s`` of Eq. (19) and
moved slightly by the loop. :mod:`agents.simulation` sizes its steady-state run-in and its
remnant settling with this time constant.
"""

from __future__ import annotations

import control
import numpy as np
from numpy.typing import NDArray

from agents.pilot_model import pilot_model_polynomials
from identification.errors import InputError
from identification.pilot_model import KC_DEFAULT, PilotModelParameters

__all__ = ["PADE_ORDER", "UnstableLoopError", "closed_loop_poles", "slowest_time_constant"]

#: Order of the Pade approximants of the pilot's time delays.
PADE_ORDER = 6


class UnstableLoopError(InputError):
    """The pilot model does not stabilise the plant: some closed-loop pole has ``Re s >= 0``."""


def _pade(delay: float, order: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    if delay == 0:
        return np.array([1.0]), np.array([1.0])
    num, den = control.pade(delay, order)
    return np.asarray(num, dtype=float), np.asarray(den, dtype=float)


def closed_loop_poles(
    params: PilotModelParameters | None = None,
    Kc: float = KC_DEFAULT,
    *,
    pade_order: int = PADE_ORDER,
) -> NDArray[np.complex128]:
    """Poles of the pilot-model loop with ``Hc = Kc / s^2`` (see module docstring).

    Parameters
    ----------
    params : PilotModelParameters, optional
        Pilot-model parameters; Table 1 by default.
    Kc : float
        Plant gain of ``Hc = Kc / s^2`` [rad/s^2 per control unit] (4 in Sec. V.A).
    pade_order : int
        Order of the Pade approximants of the delays ``tau_v`` and ``tau_m``, >= 1.

    Returns
    -------
    ndarray of complex
        The poles [rad/s], slowest first (largest real part first).
    """
    params = params if params is not None else PilotModelParameters()
    poly = pilot_model_polynomials(params)
    # Sum of the present paths, V e^{-tau_v s} + s M e^{-tau_m s} = num / den, delays by Pade.
    num, den = np.array([0.0]), np.array([1.0])
    for path, times_s in ((poly.visual, False), (poly.vestibular, True)):
        if not np.any(path.num):
            continue
        pade_num, pade_den = _pade(path.delay, pade_order)
        p_num = np.polymul(np.polymul(path.num, [1.0, 0.0] if times_s else [1.0]), pade_num)
        p_den = np.polymul(path.den, pade_den)
        num = np.polyadd(np.polymul(num, p_den), np.polymul(p_num, den))
        den = np.polymul(den, p_den)
    # s^2 nm_den den (1 + Kc / s^2 * nm_num / nm_den * num / den) = 0
    nm_num, nm_den = poly.neuromuscular
    char = np.polyadd(
        np.polymul([1.0, 0.0, 0.0], np.polymul(nm_den, den)),
        Kc * np.polymul(nm_num, num),
    )
    poles = np.roots(char)
    return poles[np.argsort(-poles.real, kind="stable")]


def slowest_time_constant(
    params: PilotModelParameters | None = None, Kc: float = KC_DEFAULT
) -> float:
    """Time constant ``-1 / Re s`` of the slowest closed-loop mode [s].

    Every transient of the loop decays at least as fast as ``e^{-t / T}`` with this ``T``
    (5.86 s for Table 1; see module docstring).

    Parameters
    ----------
    params : PilotModelParameters, optional
        Pilot-model parameters; Table 1 by default.
    Kc : float
        Plant gain of ``Hc = Kc / s^2`` [rad/s^2 per control unit].

    Raises
    ------
    UnstableLoopError
        If a pole has a real part >= 0 (the loop does not settle at all).
    """
    slowest = closed_loop_poles(params, Kc)[0]
    if slowest.real >= 0:
        raise UnstableLoopError(
            f"the pilot model does not stabilise Hc = {Kc} / s^2: it has a closed-loop pole at "
            f"{slowest:.4g} rad/s (real part >= 0); expected all poles in the left half-plane"
        )
    return float(-1.0 / slowest.real)
