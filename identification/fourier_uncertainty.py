r"""Signal-to-noise ratios, bias and variance of FC estimates (seed paper Sec. III.B, Eqs. 4-11).

* :func:`signal_to_noise` -- the ratios ``r1``, ``r2`` from the control signal's power at the
  non-excited bins next to every input frequency, Eq. (10);
* :func:`noise_expectations` -- the noise terms ``E1``, ``E2`` of Eqs. (8), (9);
* :func:`fc_uncertainty` -- bias (Eqs. 4, 6), variance (Eqs. 5, 7), the phase spread
  (Eq. 11, in circular statistics) and the ``low_snr`` flag;
* :func:`phase_std` -- the circular standard deviation of the phase of a complex Gaussian
  estimate.

The signal-to-noise ratios are interpolated linearly in ``omega`` with constant extrapolation
(``numpy.interp``; ``"nearest"`` for ``interpolation="nearest"``), so they stay positive.
The remnant power of Eq. (10) is the mean ``|U|^2`` over ``neighbours = 2`` non-excited bins
on each side (1-4 per side change the analytic std by a few per cent).

Error model behind Eqs. (4)-(9)
-------------------------------
With ``D = 1 + Hc (Hpe + Hpx)`` the loop gives, at a disturbance frequency,
``X1 = Hc (Fd + N1) / D`` and ``E1 = -X1``, and at a target frequency ``X2 = Hc U2``,
``E2 + X2 = Ft``. Substituting into Eq. (3) gives, exactly (interpolation error aside),

.. math::

   \hat H_{pe} - H_{pe} = -H_{pe}\, w + q\,(1 - w), \qquad
   \hat H_{px} - H_{px} = -\Big(H_{px} + \frac{1}{H_c}\Big) w - q\,(1 - w),

with :math:`w = N_1 / (F_d + N_1)` the remnant relative to the disturbance and
:math:`q = N_2 / F_t` the remnant relative to the target, the one measured and the other
interpolated. Hence, with :math:`E1 = E\{w\}` and :math:`E2 = E\{|w|^2\}`:

* the bias is ``-Hpe E1`` (Eq. 4) and ``-(Hpx + 1/Hc) E1`` (Eq. 6);
* ``E|H_hat - E H_hat|^2 = |Hpe|^2 (E2 - E1^2) + (1 - 2 E1 + E2) / r2`` (Eq. 5) and the same
  with ``|Hpx + 1/Hc|^2`` (Eq. 7), where ``r2 = |Ft|^2 / S_N2`` is the *target* SNR, which
  has the unit rad^2 / (control unit)^2, so that ``1 / r2`` has the unit of ``|Hpe|^2``;
* at the target frequencies the same expressions hold with ``E1``, ``E2`` of the
  interpolated disturbance SNR ``r~1`` and the measured ``r2`` (the "analogues" of the paper).

Interpretations (checked against Monte Carlo in ``tests/identification/test_fourier.py``, on
a loop with a periodic remnant where the derivation's assumptions hold exactly, and on the
simulated loop):

* Eqs. (5) and (7) as printed are the variance of the *complex* estimate,
  ``E|H_hat - E H_hat|^2``, which the derivation above gives term by term. The paper labels
  them ``Var(|H_hat|)``. For a circular complex error that total splits evenly into
  magnitude and phase: ``Var(|H|) = Var(angle H) |H|^2 = E|dH|^2 / 2``.
  ``magnitude_variance="paper"`` (default) takes Eq. (5) as printed for ``Var(|H|)``;
  ``"circular"`` takes half of it. Eq. (11) converts either to the phase variance.
* ``E2`` of Eq. (9) (its lower integration limits are printed as "s"; they are ``delta``) is
  the second moment of ``|w|`` averaged over the uniform phase of ``N1``,
  ``int p / |r1 - p| e^{-p} dp`` over ``p = |N1|^2 / S_N1``, with the ring
  ``|p - r1| < delta`` of probability ``epsilon = 2 e^{-r1} sinh(delta)`` left out; without
  that cut the integral diverges (``1 / (Fd + N1)`` has no finite second moment).

Known limits of the analytic statistics: a remnant that is not periodic in the window leaks
across bins; for ``x`` (a double integral of the remnant) that leakage dominates ``X``'s noise
above 10 rad/s and the Monte Carlo spread there exceeds Eqs. (5), (7) by a factor of about
1.8. Where ``|1 + Hc (Hpe + Hpx)|`` changes fast across the neighbouring bins (below 1 rad/s,
as ``omega^-2``) Eq. (10) misjudges the remnant power. Where ``r1 < 1`` the estimator has
heavy tails and the Monte Carlo standard deviation is itself unstable.

References
----------
Seed paper, Sec. III.B, Eqs. (4)-(11). van Lunteren, A., PhD thesis, TU Delft, 1979 (ref. [6]
of the paper) for ``E1`` and ``E2``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import exp1, expi, ive

from identification.fourier_errors import FourierIdentificationError
from identification.fourier_interpolation import (
    DEFAULT_INTERPOLATION,
    Interpolation,
    check_interpolation,
    interpolation_weights,
)
from identification.pilot_model import KC_DEFAULT, hc_frf

if TYPE_CHECKING:
    from identification.fourier import FourierCoefficients

__all__ = [
    "FCUncertainty",
    "SignalToNoise",
    "fc_uncertainty",
    "noise_expectations",
    "phase_std",
    "signal_to_noise",
]

# Beyond this argument e^{-x} Ei(x) is evaluated by its asymptotic series.
_ASYMPTOTIC_X = 40.0
# Beyond this SNR of an estimate, -2 ln R is evaluated by its asymptotic series (phase_std).
_ASYMPTOTIC_K = 1e4
#: Below this SNR (of the disturbance, r1, or of an estimate, |H|^2 / (2 std_mag^2)) a point
#: is flagged ``low_snr`` and its phase standard deviation is NaN.
LOW_SNR = 1.0


@dataclass(frozen=True, eq=False)
class SignalToNoise:
    """Signal-to-noise ratios of the two forcing functions on the FC frequency axis.

    Attributes
    ----------
    omega : ndarray, shape (nf,)
        Input frequencies [rad/s], ascending.
    noise_power : ndarray, shape (nf,) or (runs, nf)
        Remnant power ``S_N^2 = S_UN^2 |1 + Hc (Hpe + Hpx)|^2`` at every input frequency,
        Eq. (10) [control unit^2, DFT-sum scaling like ``|Fd|^2``].
    r1 : ndarray, shape (nf,) or (runs, nf)
        Disturbance SNR ``|Fd|^2 / S_N^2`` [-]: measured at the disturbance frequencies,
        interpolated (``r~1``) at the target frequencies.
    r2 : ndarray, shape (nf,) or (runs, nf)
        Target SNR ``|Ft|^2 / S_N^2`` [rad^2 / control unit^2]: measured at the target
        frequencies, interpolated (``r~2``, Eqs. 5, 7) at the disturbance frequencies.
    """

    omega: NDArray[np.float64]
    noise_power: NDArray[np.float64]
    r1: NDArray[np.float64]
    r2: NDArray[np.float64]


def signal_to_noise(
    coefficients: FourierCoefficients,
    Hpe: ArrayLike,
    Hpx: ArrayLike,
    *,
    Kc: float = KC_DEFAULT,
    interpolation: Interpolation = DEFAULT_INTERPOLATION,
    hc: ArrayLike | None = None,
) -> SignalToNoise:
    r"""Signal-to-noise ratios ``r1``, ``r2`` from the control-signal power, Eq. (10).

    The remnant power at an input frequency is the mean ``|U|^2`` at the neighbouring
    non-excited bins (where ``U = N / D``) times ``|D|^2`` with the estimated responses,

    .. math:: S^2_{N}(\nu) = S^2_{U_N}(\nu)\,
              |1 + H_c(\nu)(\hat H_{pe}(\nu) + \hat H_{px}(\nu))|^2 \qquad \text{Eq. (10)}

    ``r1 = |Fd|^2 / S_N^2`` at the disturbance and ``r2 = |Ft|^2 / S_N^2`` at the target
    frequencies; each is interpolated onto the other set linearly in ``omega`` with constant
    extrapolation (nearest for ``interpolation="nearest"``).

    Parameters
    ----------
    coefficients : FourierCoefficients
        From :func:`identification.fourier.fourier_coefficients`: the forcing coefficients
        ``Fd``, ``Ft`` and the control power ``S_UN^2`` at the neighbour bins of Eq. (10).
    Hpe, Hpx : array_like of complex, shape like ``coefficients.u``
        Estimates on ``coefficients.frequencies.omega`` [control unit / rad].
    Kc : float
        Gain of the controlled element ``Hc = Kc / s^2`` [rad/s^2 per control unit].
    interpolation : str
        The FC interpolation (selects nearest or linear for the SNR).
    hc : array_like of complex, optional
        The controlled element's FRF at the input frequencies, for a plant other than
        ``Kc / s^2`` (then ``Kc`` is not used).
    """
    check_interpolation(interpolation)
    c = coefficients
    fr = c.frequencies
    omega, is_t = fr.omega, fr.is_target
    hc = hc_frf(omega, Kc) if hc is None else np.asarray(hc, dtype=complex)
    den = 1 + hc * (np.asarray(Hpe) + np.asarray(Hpx))
    s_n = c.u_neighbour_power * np.abs(den) ** 2
    tiny = np.finfo(float).tiny
    with np.errstate(divide="ignore", over="ignore"):
        r_d = np.abs(c.fd) ** 2 / np.maximum(s_n[..., ~is_t], tiny)
        r_t = np.abs(c.ft) ** 2 / np.maximum(s_n[..., is_t], tiny)
    method = "nearest" if interpolation == "nearest" else "linear"
    wd, wt = omega[~is_t], omega[is_t]
    w_dt = interpolation_weights(wd, wt, method, extrapolate=False)
    w_td = interpolation_weights(wt, wd, method, extrapolate=False)
    r1 = np.empty_like(s_n)
    r2 = np.empty_like(s_n)
    r1[..., ~is_t], r1[..., is_t] = r_d, _fill_nan(wd, r_d, method) @ w_dt.T
    r2[..., is_t], r2[..., ~is_t] = r_t, _fill_nan(wt, r_t, method) @ w_td.T
    return SignalToNoise(omega=omega, noise_power=s_n, r1=r1, r2=r2)


def _fill_nan(w: NDArray[np.float64], r: NDArray[np.float64], method: str) -> NDArray[np.float64]:
    """``r`` with NaN points (singular frequencies) filled from the others of their run.

    A singular frequency has no estimate and so no SNR of its own (NaN); the other set's
    frequencies next to it take theirs from the remaining points.
    """
    bad = np.isnan(r)
    if not bad.any():
        return r
    out = np.array(r, dtype=float, copy=True)
    rows = out.reshape(-1, w.size)
    for i in np.flatnonzero(np.any(bad.reshape(-1, w.size), axis=1)):
        ok = ~np.isnan(rows[i])
        if ok.any():
            wt = interpolation_weights(w[ok], w[~ok], method, extrapolate=False)
            rows[i, ~ok] = wt @ rows[i, ok]
    return out


# ------------------------------------------------------------------ Eqs. (8)-(9): E1 and E2
def _expi_scaled(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``e^{-x} Ei(x)`` for ``x > 0`` without overflow (asymptotic series for large x)."""
    out = np.empty_like(x)
    small = x < _ASYMPTOTIC_X
    out[small] = np.exp(-x[small]) * expi(x[small])
    xl = x[~small]
    term = 1.0 / xl
    total = term.copy()
    for n in range(1, 21):
        term = term * n / xl
        total += term
    out[~small] = total
    return out


def noise_expectations(
    r: ArrayLike, epsilon: float = 0.01
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""The noise-dependent terms ``E1`` and ``E2`` of Eqs. (8) and (9).

    With ``w = N1 / (Fd + N1)`` and ``r = |Fd|^2 / E|N1|^2``:

    .. math::

       E1 &= E\{w\} = e^{-r} \qquad \text{Eq. (8)} \\
       E2 &= E\{|w|^2\} = e^{-r+\delta} + e^{-r-\delta} - 1
             + r e^{-r} [\mathrm{Ei}(r) - \mathrm{Ei}(\delta)] + r e^{-r} E_1(\delta)
             \qquad \text{Eq. (9)}

    where ``r int_delta^r e^{p-r}/p dp = r e^{-r} [Ei(r) - Ei(delta)]`` and
    ``r e^{-r} int_delta^inf e^{-p}/p dp = r e^{-r} E_1(delta)`` (``scipy.special.expi``,
    ``exp1``), and ``delta`` solves ``epsilon = 2 e^{-r} sinh(delta)``, the probability of
    the left-out ring ``|p - r| < delta`` (module docstring). ``delta`` is evaluated as
    ``r + ln(eps/2) + ln(1 + sqrt(1 + (2/eps)^2 e^{-2r}))`` and ``e^{-x} Ei(x)`` by its
    asymptotic series beyond ``x = 40``, so any ``r`` from 0 to infinity is safe.

    Parameters
    ----------
    r : array_like
        Signal-to-noise ratio(s) [-], ``>= 0`` (``inf`` for no noise).
    epsilon : float
        Probability of underestimating the variance, ``0 < epsilon < 1``; 1 % in the paper.

    Returns
    -------
    E1, E2 : ndarray
        Same shape as ``r``; both tend to 0 (``E2 ~ 1/r``) for large ``r`` and to 1 for
        ``r -> 0``.

    Examples
    --------
    >>> E1, E2 = noise_expectations([1.0, 5.0, 50.0])
    >>> [round(float(v), 4) for v in E1]
    [0.3679, 0.0067, 0.0]
    >>> [round(float(v), 4) for v in E2]
    [3.1708, 0.3489, 0.0196]
    """
    if isinstance(epsilon, bool) or not isinstance(epsilon, (int, float, np.floating)):
        raise FourierIdentificationError(
            f"epsilon must be a probability in (0, 1); got {epsilon!r}"
        )
    if not 0 < epsilon < 1:
        raise FourierIdentificationError(f"epsilon must be a probability in (0, 1); got {epsilon}")
    r_arr = np.asarray(r, dtype=float)
    if np.any(np.isnan(r_arr)) or np.any(r_arr < 0):
        raise FourierIdentificationError(
            "signal-to-noise ratios must be >= 0 (inf allowed); got negative or NaN"
        )
    rr = np.atleast_1d(r_arr).ravel()
    e1 = np.exp(-rr)
    e2 = np.zeros_like(rr)
    fin = np.isfinite(rr)
    rf = rr[fin]
    q = (2.0 / epsilon) ** 2 * np.exp(-2.0 * rf)  # 1 / y^2, y = eps e^r / 2
    s = np.sqrt(1.0 + q)
    dmr = np.log(epsilon / 2.0) + np.log1p(s)  # delta - r, without cancellation for large r
    delta = rf + dmr
    e_dmr = (epsilon / 2.0) * (1.0 + s)  # e^{delta - r}
    e_mrd = e_dmr * np.exp(-2.0 * delta)  # e^{-r - delta}
    # r e^{-r} Ei(r) - 1, by its asymptotic series sum_{n>=1} n!/r^n for large r.
    rs_m1 = np.zeros_like(rf)
    pos = rf > 0
    rp = rf[pos]
    rs_m1[pos] = rp * _expi_scaled(rp) - 1.0
    big = rp >= _ASYMPTOTIC_X
    if np.any(big):
        rb = rp[big]
        term = np.ones_like(rb)
        total = np.zeros_like(rb)
        for n in range(1, 21):
            term = term * n / rb
            total += term
        rs_m1[np.flatnonzero(pos)[big]] = total
    rs_m1[~pos] = -1.0  # r e^{-r} Ei(r) -> 0 as r -> 0
    # e^{delta - r} (1 - r e^{-delta} Ei(delta)) = e^{-r+delta} - r e^{-r} Ei(delta)
    d_term = e_dmr * (1.0 - rf * _expi_scaled(delta))
    tail = rf * np.exp(-rf) * exp1(delta)
    e2_fin = d_term + e_mrd + rs_m1 + tail
    e2[fin] = e2_fin
    return e1.reshape(r_arr.shape), e2.reshape(r_arr.shape)


# -------------------------------------------------------------- Eqs. (4)-(7), (11): statistics
def phase_std(H: ArrayLike, std_mag: ArrayLike) -> NDArray[np.float64]:
    r"""Circular standard deviation [deg] of the phase of a complex Gaussian estimate.

    The estimate is ``H + n`` with ``n`` circular complex Gaussian whose magnitude spread is
    ``std_mag`` (each of its real and imaginary parts has that standard deviation, so
    ``E|n|^2 = 2 std_mag^2``). With the estimate's SNR :math:`k = |H|^2 / (2\,\sigma^2)`
    the phase (Rice's distribution) has the mean resultant length

    .. math::

       R = |E\{e^{j \angle(H + n)}\}| = \frac{\sqrt{\pi k}}{2}\, e^{-k/2}
           \big[I_0(k/2) + I_1(k/2)\big],

    and its circular standard deviation :math:`\sqrt{-2 \ln R}`; for large ``k`` it tends to
    :math:`1/\sqrt{2k} = \sigma/|H|`, the linearised Eq. (11). It is finite for every
    ``k > 0`` and at most 47.4 deg for ``k >= 1``; below ``k = 1`` (:data:`LOW_SNR`) the
    phase is close to uniform and the value is NaN. Beyond ``k = 1e4`` the series
    :math:`-2 \ln R = (1 + 1/(2k) + 7/(12 k^2)) / (2k)` is used (relative error below
    1e-12 there; the closed form loses digits to ``1 - R``).

    Parameters
    ----------
    H : array_like of complex
        The responses (the estimates stand in for them, as in Eq. 11).
    std_mag : array_like
        Standard deviation of ``|H|`` (same unit as ``H``), e.g. from Eqs. (5), (7).

    Returns
    -------
    ndarray
        Phase standard deviation [deg]; NaN where ``k < 1`` or an input is NaN, 0 where
        ``std_mag = 0``.

    Examples
    --------
    >>> float(phase_std(1.0, 1 / np.sqrt(2)).round(2))  # k = 1
    47.39
    >>> float(phase_std(1.0, 1e-3).round(6))  # sigma / |H| rad
    0.057296
    """
    h = np.abs(np.asarray(H, dtype=complex))
    sigma = np.asarray(std_mag, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = h**2 / (2.0 * sigma**2)
    k, sigma = np.broadcast_arrays(k, sigma)
    out = np.full(k.shape, np.nan)
    exact = (k >= LOW_SNR) & (k <= _ASYMPTOTIC_K)
    ke = k[exact]
    r = np.sqrt(np.pi * ke) / 2.0 * (ive(0, ke / 2.0) + ive(1, ke / 2.0))
    out[exact] = np.sqrt(-2.0 * np.log(np.minimum(r, 1.0)))
    big = k > _ASYMPTOTIC_K
    kb = k[big]
    out[big] = np.sqrt((1.0 + 1.0 / (2.0 * kb) + 7.0 / (12.0 * kb**2)) / (2.0 * kb))
    return np.degrees(out)


@dataclass(frozen=True, eq=False)
class FCUncertainty:
    """Analytic bias and variance of the FC estimates (Eqs. 4-7, 11).

    Every array has the shape of the estimates; NaN where the estimate is NaN (a singular
    frequency).

    Attributes
    ----------
    E1, E2 : ndarray
        Eqs. (8), (9) at the disturbance SNR ``r1`` (``r~1`` at target frequencies) [-].
    bias_Hpe, bias_Hpx : ndarray of complex
        ``-Hpe E1`` (Eq. 4) and ``-(Hpx + 1/Hc) E1`` (Eq. 6) [control unit / rad].
    var_Hpe, var_Hpx : ndarray
        Eqs. (5) and (7) as printed: ``E|H_hat - E H_hat|^2`` [(control unit / rad)^2].
    std_mag_Hpe, std_mag_Hpx : ndarray
        Standard deviation of ``|Hpe|``, ``|Hpx|`` [control unit / rad]: ``sqrt(var)`` for
        ``magnitude_variance="paper"``, ``sqrt(var / 2)`` for ``"circular"``.
    std_phase_Hpe, std_phase_Hpx : ndarray
        Standard deviation of the phase [deg], Eq. (11) in circular statistics
        (:func:`phase_std`): ``(180/pi) std_mag / |H|`` at high SNR, bounded (at most
        47.4 deg), NaN where the estimate's SNR ``|H|^2 / (2 std_mag^2)`` is below 1.
    low_snr : ndarray of bool
        True where ``r1 < 1`` (Eq. 10; the estimator has heavy tails there, Eq. 9 exists
        only through its epsilon cut) or where either estimate's SNR
        ``|H|^2 / (2 std_mag^2)`` is below 1 (its phase is then near uniform).
    """

    E1: NDArray[np.float64]
    E2: NDArray[np.float64]
    bias_Hpe: NDArray[np.complex128]
    bias_Hpx: NDArray[np.complex128]
    var_Hpe: NDArray[np.float64]
    var_Hpx: NDArray[np.float64]
    std_mag_Hpe: NDArray[np.float64]
    std_mag_Hpx: NDArray[np.float64]
    std_phase_Hpe: NDArray[np.float64]
    std_phase_Hpx: NDArray[np.float64]
    low_snr: NDArray[np.bool_]


def _expectations(r1: NDArray[np.float64], epsilon: float) -> tuple[NDArray, NDArray]:
    """:func:`noise_expectations` where ``r1`` is known, NaN where it is NaN (singular)."""
    known = ~np.isnan(r1)
    e1 = np.full(r1.shape, np.nan)
    e2 = np.full(r1.shape, np.nan)
    e1[known], e2[known] = noise_expectations(r1[known], epsilon)
    return e1, e2


def fc_uncertainty(
    Hpe: ArrayLike,
    Hpx: ArrayLike,
    snr: SignalToNoise,
    *,
    Kc: float = KC_DEFAULT,
    epsilon: float = 0.01,
    magnitude_variance: Literal["paper", "circular"] = "paper",
    hc: ArrayLike | None = None,
) -> FCUncertainty:
    r"""Bias (Eqs. 4, 6), variance (Eqs. 5, 7), phase spread (Eq. 11) and low-SNR flags.

    With ``E1``, ``E2`` of :func:`noise_expectations` at ``snr.r1`` and ``G = Hpe`` (for
    ``Hpe``) or ``G = Hpx + 1/Hc`` (for ``Hpx``):

    .. math::

       \mathrm{Bias}(\hat H) &= -G\,E1 \qquad \text{Eqs. (4), (6)} \\
       \mathrm{Var} &= |G|^2 (E2 - E1^2) + \frac{1}{\tilde r_2}(1 - 2 E1 + E2)
           \qquad \text{Eqs. (5), (7)} \\
       \sigma_{\angle \hat H} &= \frac{180}{\pi} \sqrt{-2 \ln R(k)}, \quad
           k = \frac{|\hat H|^2}{2\,\sigma_{|\hat H|}^2} \qquad \text{Eq. (11), circular}

    Eq. (11) as printed, :math:`\sigma_{\angle} = \sigma_{|H|} / |H|` [rad], is the
    linearisation of the last line for large ``k``; it grows without bound where the
    estimate is no larger than its spread (hundreds of degrees), whereas the phase of a
    complex Gaussian estimate has a bounded spread. The circular standard deviation of that
    phase (:func:`phase_std`, mean resultant length ``R`` of Rice's distribution) is
    reported instead, which equals Eq. (11) to first order in ``1/k``, is at most 47.4 deg
    for ``k >= 1``, and NaN below ``k = 1``.

    **Flag** ``low_snr``: ``r1 < 1`` (Eq. 10), or ``k < 1`` for ``Hpe`` or ``Hpx`` (with
    the ``std_mag`` of the reading chosen). At ``r1 < 1`` the estimator has heavy tails and
    Eqs. (5), (7) rest on the epsilon cut of Eq. (9) alone; at ``k < 1`` the estimate is no
    larger than its own spread.

    At target frequencies the same expressions are used with the interpolated ``r~1`` and the
    measured ``r2`` (derivation in the module docstring). The estimates ``Hpe``, ``Hpx``
    stand in for the true responses, as in the paper. Where an estimate is NaN (a singular
    frequency) every statistic is NaN and the point is not flagged ``low_snr``.

    Parameters
    ----------
    Hpe, Hpx : array_like of complex
        FC estimates on ``snr.omega`` [control unit / rad].
    snr : SignalToNoise
        From :func:`signal_to_noise`.
    Kc : float
        Gain of ``Hc = Kc / s^2``.
    epsilon : float
        Probability of underestimating the variance in Eq. (9); 1 % in the paper.
    magnitude_variance : {"paper", "circular"}
        ``"paper"``: Eq. (5)/(7) as printed is ``Var(|H|)``. ``"circular"``: half of it
        (circular complex error; module docstring).
    hc : array_like of complex, optional
        The controlled element's FRF on ``snr.omega`` for a plant other than ``Kc / s^2``.
    """
    if magnitude_variance not in ("paper", "circular"):
        raise FourierIdentificationError(
            f"magnitude_variance must be 'paper' or 'circular'; got {magnitude_variance!r}"
        )
    hpe = np.asarray(Hpe, dtype=complex)
    hpx = np.asarray(Hpx, dtype=complex)
    singular = np.isnan(hpe) | np.isnan(hpx)
    r1 = np.where(singular, np.nan, snr.r1)
    e1, e2 = _expectations(r1, epsilon)
    spread = np.maximum(e2 - e1**2, 0.0)
    r2 = np.where(singular, np.nan, snr.r2)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_r2 = np.where(r2 > 0, 1.0 / np.maximum(r2, np.finfo(float).tiny), np.inf)
    inv_r2[np.isnan(r2)] = np.nan
    target_term = inv_r2 * (1.0 - 2.0 * e1 + e2)
    hc_w = hc_frf(snr.omega, Kc) if hc is None else np.asarray(hc, dtype=complex)
    g_px = hpx + 1.0 / hc_w
    var_pe = np.abs(hpe) ** 2 * spread + target_term
    var_px = np.abs(g_px) ** 2 * spread + target_term
    share = 1.0 if magnitude_variance == "paper" else 0.5
    std_pe = np.sqrt(share * var_pe)
    std_px = np.sqrt(share * var_px)
    with np.errstate(divide="ignore", invalid="ignore"):
        k_low = (np.abs(hpe) ** 2 < 2 * LOW_SNR * std_pe**2) | (
            np.abs(hpx) ** 2 < 2 * LOW_SNR * std_px**2
        )
    low = ~singular & ((r1 < LOW_SNR) | k_low)
    return FCUncertainty(
        E1=e1,
        E2=e2,
        bias_Hpe=-hpe * e1,
        bias_Hpx=-g_px * e1,
        var_Hpe=var_pe,
        var_Hpx=var_px,
        std_mag_Hpe=std_pe,
        std_mag_Hpx=std_px,
        std_phase_Hpe=phase_std(hpe, std_pe),
        std_phase_Hpx=phase_std(hpx, std_px),
        low_snr=low,
    )
