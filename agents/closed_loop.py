"""Modes of the closed loop of the pilot model and the plant: poles and the slowest time constant.

With the forcing functions at zero the loop of Fig. 1 is ``x = Hc (u + n)``, ``e = -x``,
``u = Hpe e - Hpx x``, so its poles are the roots of the characteristic equation

.. math:: 1 + H_c(s) \\left(H_{pe}(s) + H_{px}(s)\\right) = 0, \\qquad H_c = K_c / s^2

with ``Hpe + Hpx = Hnm (V e^{-tau_v s} + s M e^{-tau_m s})`` (Fig. 5; the polynomials of
:func:`agents.pilot_model.pilot_model_polynomials`). Each delay is replaced by its Pade
approximant of order :data:`PADE_ORDER` (its closed form, equal to ``control.pade``);
multiplying out the denominators gives a polynomial whose roots are the poles. The Pade
approximant is exact to order ``(s tau)^(2 n + 1)``: at the slowest mode (``|s| ~ 0.2`` rad/s
for Table 1, ``tau ~ 0.3`` s) its error is far below rounding, and the extra roots it brings
lie near ``|s| ~ n / tau``, far from the slow end. A path with zero gain (``Kv = 0`` or
``Km = 0``) is left out, so its denominator (e.g. the canal lag ``1 + tau_v2 s``) brings no
pole the loop does not have.

For Table 1 and ``Kc = 4`` the slowest poles are the complex pair ``-0.171 +- 0.104j`` rad/s:
a time constant of 5.86 s, set by the semicircular-canal lag ``tau_v2 = 6 s`` of Eq. (19) and
moved slightly by the loop. :mod:`agents.simulation` sizes its steady-state run-in and its
remnant settling with this time constant.

The conditions of a :class:`~mlid_env.task.TrackingTask` enter as they act on the loop: its
plant ``Hc = Nc / Dc`` replaces ``Kc / s^2`` and the vestibular path acts on the *felt* motion,
``motion_gain W(s)`` times the aircraft's (:mod:`mlid_env.motion`). With respect to the
aircraft's roll ``x`` (the seed paper's ``x``, which is recorded) the pilot's state response
is then :func:`effective_hpx`, ``motion_gain W(j omega) Hpx(j omega)``; the characteristic
equation is ``1 + Hc (Hpe + effective Hpx) = 0``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.pilot_model import pilot_model_polynomials
from identification.errors import InputError
from identification.pilot_model import KC_DEFAULT, PilotModelParameters
from mlid_env.task import TrackingTask

__all__ = [
    "PADE_ORDER",
    "UnstableLoopError",
    "closed_loop_poles",
    "effective_hpx",
    "slowest_time_constant",
]

#: Order of the Pade approximants of the pilot's time delays.
PADE_ORDER = 6


class UnstableLoopError(InputError):
    """The pilot model does not stabilise the plant: some closed-loop pole has ``Re s >= 0``."""


def _pade(delay: float, order: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The ``(order, order)`` Pade approximant of ``e^{-delay s}``, descending powers of ``s``.

    The closed form ``sum_k c_k (-delay s)^k / sum_k c_k (delay s)^k`` with
    ``c_k = (2n - k)! n! / ((2n)! k! (n - k)!)``, normalised to a monic denominator as
    ``control.pade`` returns it (tested against it). Not ``control.pade`` itself: importing
    python-control (and pyplot with it) cost 0.4-1.4 s at every start of a study; nor
    ``scipy.interpolate.pade``, whose solve from the Taylor series is ill-conditioned for short
    delays (rcond 5e-30 at 0.02 s).
    """
    if delay == 0:
        return np.array([1.0]), np.array([1.0])
    n = int(order)
    k = np.arange(n + 1)
    c = np.array(
        [math.factorial(2 * n - i) * math.factorial(n) for i in range(n + 1)], dtype=float
    ) / np.array(
        [math.factorial(2 * n) * math.factorial(i) * math.factorial(n - i) for i in range(n + 1)],
        dtype=float,
    )
    num = (c * (-delay) ** k)[::-1]
    den = (c * delay**k)[::-1]
    return num / den[0], den / den[0]


def effective_hpx(
    params: PilotModelParameters, task: TrackingTask, omega: ArrayLike
) -> NDArray[np.complex128]:
    """The pilot model's ``Hpx`` on the aircraft's roll ``x`` under the task's motion.

    .. math:: H_{px}^{eff}(j\\omega) = K_{mot}\\, W(j\\omega)\\, H_{px}(j\\omega)

    with ``Hpx = Km (j omega)^2 Hv e^{-j omega tau_m} Hnm`` the response to the felt motion
    (:meth:`~identification.pilot_model.PilotModelParameters.Hpx`), ``K_mot`` the task's
    ``motion_gain`` and ``W`` its washout (1 without). This is what FC or ARX identify from
    ``u``, ``e`` and ``x``; a pilot-model fit to it finds ``Km`` times ``K_mot`` (and, with a
    washout, a response the model's form cannot hold exactly). With ``Hc = Kc / s`` the
    flown pilot model reads the held roll rate half a sample late (:mod:`mlid_env.plant`),
    so its identified ``Hpx`` carries a further ``e^{-j omega dt / 2}`` (5 ms at 100 Hz).

    Parameters
    ----------
    params : PilotModelParameters
        The pilot.
    task : TrackingTask
        The condition (its ``motion_gain`` and ``washout``).
    omega : array_like
        Frequencies [rad/s].

    Returns
    -------
    ndarray of complex
        [control unit / rad], the shape of ``omega``.
    """
    return task.motion_frf(omega) * params.Hpx(omega)


def closed_loop_poles(
    params: PilotModelParameters | None = None,
    Kc: float = KC_DEFAULT,
    *,
    pade_order: int = PADE_ORDER,
    task: TrackingTask | None = None,
) -> NDArray[np.complex128]:
    """Poles of the pilot-model loop with ``Hc = Kc / s^2`` or the task's (module docstring).

    Parameters
    ----------
    params : PilotModelParameters, optional
        Pilot-model parameters; Table 1 by default.
    Kc : float
        Plant gain of ``Hc = Kc / s^2`` [rad/s^2 per control unit] (4 in Sec. V.A); unused
        with ``task``.
    pade_order : int
        Order of the Pade approximants of the delays ``tau_v`` and ``tau_m``, >= 1.
    task : TrackingTask, optional
        The condition: its plant, motion gain and washout.

    Returns
    -------
    ndarray of complex
        The poles [rad/s], slowest first (largest real part first).
    """
    params = params if params is not None else PilotModelParameters()
    poly = pilot_model_polynomials(params)
    gain = 1.0 if task is None else task.motion_gain
    washout = None if task is None else task.washout
    # Sum of the present paths, V e^{-tau_v s} + g W s M e^{-tau_m s} = num / den, delays by
    # Pade; the vestibular path with the felt-motion gain g and washout W.
    num, den = np.array([0.0]), np.array([1.0])
    for path, times_s in ((poly.visual, False), (poly.vestibular, True)):
        if not np.any(path.num) or (times_s and gain == 0):
            continue
        pade_num, pade_den = _pade(path.delay, pade_order)
        p_num = np.polymul(np.polymul(path.num, [1.0, 0.0] if times_s else [1.0]), pade_num)
        p_den = np.polymul(path.den, pade_den)
        if times_s and gain != 1.0:
            p_num = gain * p_num
        if times_s and washout is not None:
            p_num = np.polymul(p_num, washout.polynomials[0])
            p_den = np.polymul(p_den, washout.polynomials[1])
        num = np.polyadd(np.polymul(num, p_den), np.polymul(p_num, den))
        den = np.polymul(den, p_den)
    # Dc nm_den den (1 + Nc / Dc * nm_num / nm_den * num / den) = 0, Hc = Kc / s^2 = Nc / Dc
    # by default (the same operations as Kc * (...) and s^2 (...)).
    plant_num, plant_den = (
        (np.array([Kc]), np.array([1.0, 0.0, 0.0])) if task is None else task.plant.polynomials
    )
    nm_num, nm_den = poly.neuromuscular
    char = np.polyadd(
        np.polymul(plant_den, np.polymul(nm_den, den)),
        np.polymul(plant_num, np.polymul(nm_num, num)),
    )
    poles = np.roots(char)
    return poles[np.argsort(-poles.real, kind="stable")]


def slowest_time_constant(
    params: PilotModelParameters | None = None,
    Kc: float = KC_DEFAULT,
    *,
    task: TrackingTask | None = None,
) -> float:
    """Time constant ``-1 / Re s`` of the slowest closed-loop mode [s].

    Every transient of the loop decays at least as fast as ``e^{-t / T}`` with this ``T``
    (5.86 s for Table 1; see module docstring).

    Parameters
    ----------
    params : PilotModelParameters, optional
        Pilot-model parameters; Table 1 by default.
    Kc : float
        Plant gain of ``Hc = Kc / s^2`` [rad/s^2 per control unit]; unused with ``task``.
    task : TrackingTask, optional
        The condition: its plant, motion gain and washout (:func:`closed_loop_poles`).

    Raises
    ------
    UnstableLoopError
        If a pole has a real part >= 0 (the loop does not settle at all).
    """
    slowest = closed_loop_poles(params, Kc, task=task)[0]
    if slowest.real >= 0:
        plant = f"Hc = {Kc} / s^2" if task is None else f"the plant {task.plant!r}"
        raise UnstableLoopError(
            f"the pilot model does not stabilise {plant}: it has a closed-loop pole at "
            f"{slowest:.4g} rad/s (real part >= 0); expected all poles in the left half-plane"
        )
    return float(-1.0 / slowest.real)
