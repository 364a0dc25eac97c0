r"""Multiloop identification with Fourier coefficients (FC), seed paper Sec. III.

The FC method estimates the pilot's error response ``Hpe`` and state response ``Hpx`` at the
input frequencies of two multisine forcing functions: the disturbance ``fd`` (frequencies
:math:`\nu_{1j}`) and the target ``ft`` (frequencies :math:`\nu_{2j}`).

Procedure
---------
1. **Input frequencies** (:func:`input_frequencies`). The DFT bins ``k`` of ``ft`` and ``fd``
   over the measurement window, detected as the spectral lines of the run-averaged recorded
   forcing functions, or given explicitly (bins or :class:`~identification.multisine.Multisine`).
   The window must hold an integer number of forcing periods (no leakage, Sec. III.C/D) and
   the sampling must resolve the highest input frequency (Sec. III.D).
2. **Fourier coefficients** (:func:`fourier_coefficients`). DFT of ``ft``, ``fd``, ``e``,
   ``u``, ``x`` at the input bins, ``X_k = sum_n x_n exp(-2 pi j k n / N)`` (the convention
   of :func:`numpy.fft.rfft`: a sine of amplitude ``A`` on bin ``k`` has ``|X_k| = A N / 2``),
   and the power of ``u`` at the non-excited bins next to every input bin.
3. **Eqs. (1)-(3)** (:func:`fc_frequency_response`). At each disturbance frequency,
   ``U1 = Hpe E1 - Hpx X1`` (Eq. 1, remnant neglected) is completed by the target-frequency
   coefficients interpolated onto :math:`\nu_{1j}` (Eq. 2) and solved (Eq. 3):

   .. math::

      \hat H_{pe}(\nu_{1j}) = \frac{\tilde U_2 X_1 - U_1 \tilde X_2}
                                   {\tilde E_2 X_1 - E_1 \tilde X_2}, \qquad
      \hat H_{px}(\nu_{1j}) = \frac{E_1 \tilde U_2 - \tilde E_2 U_1}
                                   {\tilde E_2 X_1 - E_1 \tilde X_2}

   and the mirror at the target frequencies: the target row ``U2, E2, X2`` with the
   disturbance-frequency coefficients interpolated onto :math:`\nu_{2j}`. All 24 estimates
   are returned on one ascending frequency axis.
4. **Signal-to-noise ratios** (:func:`signal_to_noise`, Eq. 10) and **bias and variance**
   (:func:`fc_uncertainty`, Eqs. 4-9 and 11).

Interpolation (what is interpolated, and how)
---------------------------------------------
Before interpolation every row is divided by its own forcing-function coefficient
(``U2 / Ft2``, ``E2 / Ft2``, ``X2 / Ft2``; ``U1 / Fd1``, ...), so what is interpolated are the
closed-loop responses from ``ft`` (``fd``) to ``u``, ``e``, ``x``: smooth functions of
frequency. Eq. (3) is homogeneous of degree zero in each row, so dividing a row by any complex
number leaves the estimate unchanged; for the paper's zero-phase multisines starting at the
window start the division changes only how the forcing amplitudes are interpolated (for the
log-magnitude scheme not at all), but with any other phases (random phases, a window that
starts after a run-in, as in the paper's own 8.08 s) the raw coefficients rotate from one
input frequency to the next and interpolating them would be meaningless.

``interpolation`` selects the scheme (all linear in ``omega`` [rad/s] unless said otherwise):

``"linear-complex"`` (default)
    Linear interpolation of the complex values (real and imaginary parts), linear
    extrapolation beyond the outermost frequencies. This is what the paper describes
    ("interpolating these [coefficients] to the frequencies considered by ``fd``") and what
    ``interp1`` on complex Fourier coefficients does.
``"magnitude-phase"``
    Linear interpolation of the magnitude and of the phase unwrapped along the source
    frequencies (phase steps below pi between neighbouring input frequencies assumed).
``"log-magnitude-phase"``
    As ``"magnitude-phase"`` on ``log |.|`` (a straight line on a Bode plot's magnitude axis).
``"nearest"``
    The value at the nearest source frequency (ties go to the lower one).
``"cubic"``
    Not-a-knot cubic spline (:class:`scipy.interpolate.CubicSpline`) of the complex values.

With noise-free, exactly periodic signals of the paper's loop (Table 1 pilot, Table 2
forcing) the only error of FC is this interpolation; it is large where the closed-loop
responses bend between the sparse input frequencies (4-5 rad/s) and where ``Hpx`` amplifies
the interpolated ``x`` response. Maximum relative error ``|Hpe_hat / Hpe - 1|`` and
``|Hpx_hat / Hpx - 1|`` over the 24 frequencies (``tests/test_fourier.py`` asserts these):

=======================  ==========  ==========
interpolation            ``Hpe``     ``Hpx``
=======================  ==========  ==========
``linear-complex``       24.1 %      41.5 %
``magnitude-phase``       8.0 %      21.0 %
``log-magnitude-phase``   3.3 %       8.9 %
``nearest``              25.4 %      45.9 %
``cubic``                18.4 %      39.2 %
=======================  ==========  ==========

On the discretely simulated noise-free loop of :mod:`agents.simulation` (sampled-data
closed loop, slightly different near its 4.5 rad/s resonance) ``linear-complex`` gives
25.1 % and 43.2 %.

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

Interpretations (checked against Monte Carlo in ``tests/test_fourier.py``):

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

Known limits of the analytic statistics (see ``tests/test_fourier.py`` for the figures):
the remnant is not periodic in the window, so its response leaks across bins; for ``x``
(a double integral of the remnant) that leakage dominates ``X``'s noise above 10 rad/s and
the Monte Carlo spread there exceeds Eqs. (5), (7) by a factor of about 1.8. Where
``|1 + Hc (Hpe + Hpx)|`` changes fast across the neighbouring bins (below 1 rad/s, as
``omega^-2``) Eq. (10) misjudges the remnant power. Where ``r1 < 1`` the estimator has heavy
tails and the Monte Carlo standard deviation is itself unstable.

Exceptions are :class:`FourierIdentificationError` subclasses (all ``ValueError``).

References
----------
Seed paper, Sec. III, Eqs. (1)-(11). van Lunteren, A., PhD thesis, TU Delft, 1979 (ref. [6]
of the paper) for ``E1`` and ``E2``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.fft
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline
from scipy.special import exp1, expi

from identification.episode import Episode
from identification.errors import InputError
from identification.frf import FrequencyResponseEstimate
from identification.multisine import Multisine
from identification.pilot_model import KC_DEFAULT, hc_frf

__all__ = [
    "DEFAULT_INTERPOLATION",
    "DEFAULT_NEIGHBOURS",
    "INTERPOLATIONS",
    "MIN_CONTRAST_DB",
    "FCUncertainty",
    "ForcingFrequencyError",
    "FourierCoefficients",
    "FourierIdentificationError",
    "InputFrequencies",
    "LeakageError",
    "SamplingError",
    "SignalError",
    "SignalToNoise",
    "SingularEquationsError",
    "dft_coefficients",
    "fc_frequency_response",
    "fc_identify",
    "fc_uncertainty",
    "forcing_bins",
    "fourier_coefficients",
    "input_frequencies",
    "interpolate_coefficients",
    "interpolation_weights",
    "noise_expectations",
    "signal_to_noise",
]

Interpolation = Literal[
    "linear-complex", "magnitude-phase", "log-magnitude-phase", "nearest", "cubic"
]

#: The interpolation schemes of :func:`interpolate_coefficients` (see the module docstring).
INTERPOLATIONS: tuple[str, ...] = (
    "linear-complex",
    "magnitude-phase",
    "log-magnitude-phase",
    "nearest",
    "cubic",
)
#: Interpolation the paper describes: linear in frequency on the complex coefficients.
DEFAULT_INTERPOLATION = "linear-complex"
#: Non-excited DFT bins taken on each side of an input bin for the remnant power (Eq. 10).
DEFAULT_NEIGHBOURS = 2
#: A forcing line stands at least this far above the median of the spectrum [dB of power].
MIN_CONTRAST_DB = 30.0

# Below this power relative to the strongest line a bin counts as numerically zero [dB].
_FLOOR_DB = -250.0
# Leakage: bins next to the lines this much stronger than bins farther away (15 dB).
_LEAKAGE_RATIO = 30.0
# Leakage weaker than this relative to the strongest line is ignored [dB]: it is at the rounding
# floor of double precision (about -290 dB for 8192 samples) or far below any remnant.
_LEAKAGE_IGNORED_DB = -120.0
# A singular 2x2 system: |det| below this times the sum of the magnitudes of its two products.
_SINGULAR_RTOL = 1e-10
# Runs per scipy.fft.rfft call: the complex work array (8 MB for 8192 samples) stays in cache;
# 1500-run chunks were 3x slower on a 2-core machine.
_RFFT_CHUNK = 128
# Beyond this argument e^{-x} Ei(x) is evaluated by its asymptotic series.
_ASYMPTOTIC_X = 40.0


# ---------------------------------------------------------------------------------------- errors
class FourierIdentificationError(InputError):
    """Input the Fourier-coefficient method cannot identify from."""


class SignalError(FourierIdentificationError):
    """A signal is not numeric, not finite, constant, or its shape does not fit the others."""


class ForcingFrequencyError(FourierIdentificationError):
    """No usable forcing frequencies: none detected, target and disturbance overlapping, or
    given bins that the recorded forcing functions do not excite."""


class LeakageError(FourierIdentificationError):
    """The window is not an integer number of forcing-function periods (spectral leakage)."""


class SamplingError(FourierIdentificationError):
    """The sampling is too slow for the highest input frequency (Nyquist, Sec. III.D)."""


class SingularEquationsError(FourierIdentificationError):
    """The 2x2 FC equations of Eq. (2) are singular (determinant of Eq. 3 near zero)."""


# ----------------------------------------------------------------------------- input checking
def _check_dt(dt: Any) -> float:
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating)):
        raise SignalError(f"dt must be a number of seconds; got {dt!r}")
    if not np.isfinite(dt) or dt <= 0:
        raise SignalError(f"dt must be positive and finite [s]; got {dt}")
    return float(dt)


def _as_signal(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """``value`` as a float array (samples,) or (runs, samples), finite."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SignalError(f"signal {name!r} must be numeric; got {type(value).__name__}") from exc
    if arr.ndim not in (1, 2):
        raise SignalError(
            f"signal {name!r} must have shape (samples,) or (runs, samples); got {arr.shape}"
        )
    if arr.shape[-1] < 4:
        raise SignalError(f"signal {name!r} needs at least 4 samples; got {arr.shape[-1]}")
    if not np.isfinite(arr).all():
        bad = int(arr.size - np.count_nonzero(np.isfinite(arr)))
        raise SignalError(
            f"signal {name!r} contains {bad} NaN or infinite values; expected finite samples"
        )
    return arr


def _check_same_shape(arrays: dict[str, NDArray[np.float64]]) -> tuple[int, ...]:
    shapes = {name: a.shape for name, a in arrays.items()}
    if len(set(shapes.values())) != 1:
        raise SignalError(f"signals must all have the same shape; got {shapes}")
    return next(iter(shapes.values()))


def _check_not_constant(name: str, arr: NDArray[np.float64]) -> None:
    flat = np.ptp(arr, axis=-1) == 0
    if np.any(flat):
        where = "" if arr.ndim == 1 else f" in run(s) {np.flatnonzero(flat)[:5].tolist()}"
        raise SignalError(
            f"signal {name!r} is constant{where}; expected a recorded, varying signal"
        )


# -------------------------------------------------------------------------- input frequencies
@dataclass(frozen=True, eq=False)
class InputFrequencies:
    """DFT bins of the forcing functions in a measurement window.

    Attributes
    ----------
    disturbance_k, target_k : ndarray of int, shape (m1,), (m2,)
        Ascending DFT bins of ``fd`` (frequencies nu_1j) and ``ft`` (nu_2j) in the window.
    n_samples : int
        Window length ``N`` [samples].
    dt : float
        Sample time [s].
    """

    disturbance_k: NDArray[np.int64]
    target_k: NDArray[np.int64]
    n_samples: int
    dt: float

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, InputFrequencies):
            return NotImplemented
        return (
            np.array_equal(self.disturbance_k, other.disturbance_k)
            and np.array_equal(self.target_k, other.target_k)
            and self.n_samples == other.n_samples
            and self.dt == other.dt
        )

    def __hash__(self) -> int:
        return hash(
            (self.disturbance_k.tobytes(), self.target_k.tobytes(), self.n_samples, self.dt)
        )

    @property
    def omega0(self) -> float:
        """Frequency resolution of the window ``2 pi / (N dt)`` [rad/s]."""
        return 2.0 * np.pi / (self.n_samples * self.dt)

    @property
    def omega_disturbance(self) -> NDArray[np.float64]:
        """Disturbance input frequencies nu_1j [rad/s]."""
        return self.disturbance_k * self.omega0

    @property
    def omega_target(self) -> NDArray[np.float64]:
        """Target input frequencies nu_2j [rad/s]."""
        return self.target_k * self.omega0

    @property
    def k(self) -> NDArray[np.int64]:
        """All input bins, ascending."""
        return np.sort(np.r_[self.disturbance_k, self.target_k])

    @property
    def omega(self) -> NDArray[np.float64]:
        """All input frequencies [rad/s], ascending (the FC output axis)."""
        return self.k * self.omega0

    @property
    def is_target(self) -> NDArray[np.bool_]:
        """Mask over :attr:`k`: True at target bins, False at disturbance bins."""
        return np.isin(self.k, self.target_k)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (bins, window, frequencies in rad/s)."""
        return {
            "disturbance_k": self.disturbance_k.tolist(),
            "target_k": self.target_k.tolist(),
            "n_samples": self.n_samples,
            "dt": self.dt,
            "omega_disturbance": self.omega_disturbance.tolist(),
            "omega_target": self.omega_target.tolist(),
        }


def forcing_bins(ms: Multisine, n_samples: int, dt: float) -> NDArray[np.int64]:
    """DFT bins of a multisine's components in a window of ``n_samples`` samples of ``dt`` s.

    Parameters
    ----------
    ms : Multisine
        Forcing-function definition; its frequencies are ``k 2 pi / period``.
    n_samples : int
        Window length [samples].
    dt : float
        Sample time [s].

    Returns
    -------
    ndarray of int
        Bins ``k * (n_samples dt / period)``, ascending.

    Raises
    ------
    LeakageError
        If the window ``n_samples dt`` is not an integer number of ``period``.
    SamplingError
        If the highest frequency is at or above the Nyquist frequency ``pi / dt``.
    """
    dt = _check_dt(dt)
    duration = n_samples * dt
    periods = duration / ms.period
    if abs(periods - round(periods)) > 1e-9 * max(1.0, periods) or round(periods) < 1:
        raise LeakageError(
            f"the window of {n_samples} samples ({duration:.6g} s) is not an integer number of "
            f"forcing periods ({ms.period:.6g} s): {periods:.6g} periods; the DFT would leak. "
            f"Trim the window to a whole number of periods"
        )
    nyquist = np.pi / dt
    if ms.omega.max() >= nyquist:
        raise SamplingError(
            f"sampling too slow: the highest input frequency {ms.omega.max():.4g} rad/s is at or "
            f"above the Nyquist frequency pi/dt = {nyquist:.4g} rad/s (dt = {dt} s); "
            f"expected dt < {np.pi / ms.omega.max():.4g} s"
        )
    return np.sort(ms.k * round(periods)).astype(np.int64)


def _line_spectrum(f: NDArray[np.float64]) -> NDArray[np.float64]:
    """Power ``|F_k|^2`` for ``k = 0 .. N/2`` of the mean-removed signal, DC set to 0."""
    power = np.abs(np.fft.rfft(f - f.mean())) ** 2
    power[0] = 0.0
    return power


def _floor(power: NDArray[np.float64]) -> float:
    """Level of the spectrum between the lines: the median power of the bins above DC.

    Lines are sparse, so the median is the rounding or noise floor; it is held at least
    ``_FLOOR_DB`` below the strongest bin so that exact signals have a finite contrast.
    """
    body = power[1:]
    return float(max(np.median(body), body.max() * 10 ** (_FLOOR_DB / 10)))


def _leakage(power: NDArray[np.float64], lines: NDArray[np.int64]) -> str | None:
    """Describe the spread of power around the lines, or ``None`` if the lines are clean.

    Two signs of a window that is not a whole number of periods: clusters of three or more
    adjacent bins above the detection level (the main lobe and sidelobes of a strong
    component), and, around the five strongest lines, bins 1-2 away carrying far more power
    than bins 8-24 away (leakage decays as 1 / distance^2; a noise floor is flat).
    """
    breaks = np.flatnonzero(np.diff(lines) != 1)
    starts = np.r_[0, breaks + 1]
    ends = np.r_[breaks, lines.size - 1]
    long = np.flatnonzero(ends - starts >= 2)
    if long.size:
        i = long[np.argmax(ends[long] - starts[long])]
        return (
            f"power spreads over {ends[i] - starts[i] + 1} adjacent bins "
            f"{int(lines[starts[i]])}..{int(lines[ends[i]])}"
        )
    nb = power.size
    is_line = np.zeros(nb, dtype=bool)
    is_line[lines] = True
    top = lines[np.argsort(power[lines])[::-1][:5]]
    near = [j for k in top for d in (1, 2) for j in (k - d, k + d) if 0 < j < nb]
    far = [j for k in top for d in range(8, 25) for j in (k - d, k + d) if 0 < j < nb]
    near = [j for j in near if not is_line[j]]
    far = [j for j in far if not is_line[j]]
    if not near or not far:
        return None
    near_power = float(np.mean(power[near]))
    if near_power < power[top[0]] * 10 ** (_LEAKAGE_IGNORED_DB / 10):
        return None  # at the rounding floor, or leakage too weak to matter
    ratio = near_power / max(float(np.median(power[far])), np.finfo(float).tiny)
    if ratio > _LEAKAGE_RATIO:
        return (
            f"the bins next to the strongest lines {sorted(top.tolist())} carry "
            f"{10 * np.log10(ratio):.0f} dB more power than bins 8-24 away"
        )
    return None


def _check_leakage(
    name: str, power: NDArray[np.float64], lines: NDArray[np.int64], n: int, dt: float
) -> None:
    spread = _leakage(power, lines)
    if spread is not None:
        raise LeakageError(
            f"{name} shows spectral leakage ({spread}): the window of {n} samples "
            f"({n * dt:.6g} s) is not an integer number of forcing periods, or {name} is not a "
            f"multisine. Expected a window of whole periods (81.92 s = 8192 samples at 0.01 s "
            f"in the paper)"
        )


def _detect_lines(
    name: str, f: NDArray[np.float64], dt: float, min_contrast_db: float
) -> NDArray[np.int64]:
    """Bins of the spectral lines of the forcing function ``f`` (samples,)."""
    n = f.size
    if np.ptp(f) == 0:
        raise SignalError(
            f"signal {name!r} is constant; expected the recorded forcing function (a multisine)"
        )
    power = _line_spectrum(f)
    lines = np.flatnonzero(power > _floor(power) * 10 ** (min_contrast_db / 10))
    if lines.size == 0:
        raise ForcingFrequencyError(
            f"no detectable forcing frequencies in {name}: expected a multisine whose lines "
            f"stand at least min_contrast_db = {min_contrast_db} dB above the median spectrum; "
            f"the strongest bin is only "
            f"{10 * np.log10(power.max() / _floor(power)):.1f} dB above it. Give the bins "
            f"explicitly or lower min_contrast_db"
        )
    _check_leakage(name, power, lines, n, dt)
    if n % 2 == 0 and lines[-1] == n // 2:
        raise SamplingError(
            f"{name} has power at the Nyquist bin ({np.pi / dt:.4g} rad/s): the sampling "
            f"(dt = {dt} s) is too slow for its highest frequency; expected all lines below "
            f"pi/dt"
        )
    return lines.astype(np.int64)


def _check_given_bins(
    name: str,
    f: NDArray[np.float64],
    k: NDArray[np.int64],
    dt: float,
    min_contrast_db: float,
) -> None:
    """Check that ``f`` has its lines exactly at the given bins ``k``."""
    if np.ptp(f) == 0:
        raise SignalError(
            f"signal {name!r} is constant; expected the recorded forcing function (a multisine)"
        )
    power = _line_spectrum(f)
    level = _floor(power) * 10 ** (min_contrast_db / 10)
    missing = k[power[k] <= level]
    if missing.size:
        raise ForcingFrequencyError(
            f"{name} has no forcing line at the given bin(s) {missing.tolist()}: expected at "
            f"least {min_contrast_db} dB above the median spectrum at every given bin"
        )
    lines = np.flatnonzero(power > level)
    _check_leakage(name, power, lines, f.size, dt)
    extra = np.setdiff1d(lines, k)
    if extra.size:
        raise ForcingFrequencyError(
            f"{name} has forcing lines at bin(s) {extra[:10].tolist()} that are not among the "
            f"given bins {k.tolist()}; expected the given bins to list every line"
        )


def _resolve_bins(
    name: str,
    given: ArrayLike | Multisine | None,
    f: NDArray[np.float64],
    dt: float,
    min_contrast_db: float,
) -> NDArray[np.int64]:
    n = f.size
    if given is None:
        return _detect_lines(name, f, dt, min_contrast_db)
    if isinstance(given, Multisine):
        k = forcing_bins(given, n, dt)
    else:
        k_float = np.atleast_1d(np.asarray(given, dtype=float))
        if (
            k_float.ndim != 1
            or k_float.size == 0
            or np.any(k_float != np.round(k_float))
            or np.any(k_float < 1)
        ):
            raise ForcingFrequencyError(
                f"{name} bins must be a non-empty 1-D sequence of positive integers; got {given!r}"
            )
        k = np.sort(k_float.astype(np.int64))
        if np.unique(k).size != k.size:
            raise ForcingFrequencyError(f"{name} bins must be distinct; got {k.tolist()}")
        if k.max() >= n / 2:
            w = k.max() * 2 * np.pi / (n * dt)
            raise SamplingError(
                f"sampling too slow: {name} bin {int(k.max())} ({w:.4g} rad/s) is at or above "
                f"the Nyquist bin N/2 = {n / 2:g} (pi/dt = {np.pi / dt:.4g} rad/s)"
            )
    _check_given_bins(name, f, k, dt, min_contrast_db)
    return k


def input_frequencies(
    ft: ArrayLike,
    fd: ArrayLike,
    dt: float,
    *,
    target_k: ArrayLike | Multisine | None = None,
    disturbance_k: ArrayLike | Multisine | None = None,
    min_contrast_db: float = MIN_CONTRAST_DB,
) -> InputFrequencies:
    """Input frequencies of the target and disturbance forcing functions in the window.

    Each set is detected from the recorded signal (spectral lines of its run average) unless
    given, as DFT bins of the window or as a :class:`Multisine`; given bins are checked against
    the recorded signal.

    Parameters
    ----------
    ft, fd : array_like, shape (samples,) or (runs, samples)
        Recorded target [rad] and disturbance [control unit] forcing functions.
    dt : float
        Sample time [s].
    target_k, disturbance_k : array_like of int or Multisine, optional
        Explicit DFT bins (or definitions) of ``ft`` and ``fd``.
    min_contrast_db : float
        A bin is a forcing line if its power is this far [dB] above the median power of the
        spectrum (the floor between the lines). Exactly periodic double-precision signals
        have their lines some 250 dB above the floor; white noise reaches about 11 dB.

    Returns
    -------
    InputFrequencies

    Raises
    ------
    SignalError
        Non-finite, constant or mismatched signals.
    ForcingFrequencyError
        No detectable lines, given bins without a line, or target and disturbance sharing a
        bin.
    LeakageError
        Power spread around the lines: the window is not an integer number of periods.
    SamplingError
        A line at or above the Nyquist frequency.
    """
    dt = _check_dt(dt)
    arrays = {"ft": _as_signal("ft", ft), "fd": _as_signal("fd", fd)}
    shape = _check_same_shape(arrays)
    avg = {name: (a if a.ndim == 1 else a.mean(axis=0)) for name, a in arrays.items()}
    kt = _resolve_bins("ft", target_k, avg["ft"], dt, min_contrast_db)
    kd = _resolve_bins("fd", disturbance_k, avg["fd"], dt, min_contrast_db)
    shared = np.intersect1d(kt, kd)
    if shared.size:
        w = shared * 2 * np.pi / (shape[-1] * dt)
        raise ForcingFrequencyError(
            f"target and disturbance forcing functions overlap at bin(s) {shared.tolist()} "
            f"({np.round(w, 4).tolist()} rad/s); FC needs distinct frequencies for ft and fd"
        )
    return InputFrequencies(disturbance_k=kd, target_k=kt, n_samples=int(shape[-1]), dt=dt)


# ------------------------------------------------------------------------------------ the DFT
def dft_coefficients(
    signal: ArrayLike, k: ArrayLike, *, method: Literal["auto", "matmul", "rfft"] = "auto"
) -> NDArray[np.complex128]:
    """DFT coefficients ``X_k = sum_n x_n exp(-2 pi j k n / N)`` at selected bins.

    Vectorised over runs. ``"matmul"`` multiplies the signals by an ``(N, 2 m)`` matrix of
    cosines and sines (one real BLAS product, cost ~ ``runs N m``); ``"rfft"`` takes the full
    real FFT in chunks of runs and picks the bins (cost ~ ``runs N log N``). ``"auto"`` takes
    ``"matmul"`` for at most ``2 log2 N`` bins (26 for 8192 samples). On 10,000 runs of 8192
    samples (2 cores, ``benchmarks/bench_fc.py``): 24 bins 0.85 s (matmul) vs 1.0 s (rfft),
    70 bins 1.3 s vs 1.1 s.

    Parameters
    ----------
    signal : array_like, shape (samples,) or (runs, samples)
        Real samples (unit of the signal).
    k : array_like of int, shape (m,)
        Bins, ``0 <= k <= N/2``.
    method : {"auto", "matmul", "rfft"}

    Returns
    -------
    ndarray of complex, shape (m,) or (runs, m)
        Unit of the signal (times samples): a sine of amplitude ``A`` on bin ``k`` gives
        ``|X_k| = A N / 2``.
    """
    x = _as_signal("signal", signal)
    n = x.shape[-1]
    kk = np.asarray(k)
    if kk.ndim != 1 or not np.issubdtype(kk.dtype, np.integer):
        raise ValueError(f"k must be a 1-D array of integer bins; got {k!r}")
    if kk.size and (kk.min() < 0 or kk.max() > n // 2):
        raise ValueError(f"bins must lie in [0, N/2 = {n // 2}]; got {kk.min()}..{kk.max()}")
    return _dft(x, kk, method)


def _dft(x: NDArray[np.float64], kk: NDArray[np.int64], method: str) -> NDArray[np.complex128]:
    """:func:`dft_coefficients` on checked input."""
    n = x.shape[-1]
    if method == "auto":
        method = "matmul" if kk.size <= 2 * np.log2(n) else "rfft"
    if method == "matmul":
        # Exact twiddles: reduce k n modulo N in integers before scaling to an angle.
        angle = (2 * np.pi / n) * (np.outer(np.arange(n, dtype=np.int64), kk) % n)
        w = np.concatenate([np.cos(angle), np.sin(angle)], axis=1)
        y = x @ w
        return y[..., : kk.size] - 1j * y[..., kk.size :]
    if method == "rfft":
        if x.ndim == 1:
            return scipy.fft.rfft(x, workers=-1)[kk]
        out = np.empty((x.shape[0], kk.size), dtype=complex)
        for i in range(0, x.shape[0], _RFFT_CHUNK):
            out[i : i + _RFFT_CHUNK] = scipy.fft.rfft(x[i : i + _RFFT_CHUNK], workers=-1)[:, kk]
        return out
    raise ValueError(f"method must be 'auto', 'matmul' or 'rfft'; got {method!r}")


@dataclass(frozen=True, eq=False)
class FourierCoefficients:
    """DFT coefficients of the loop signals at the input bins (ascending, all forcing lines).

    Attributes
    ----------
    frequencies : InputFrequencies
        The bins; the last axis of ``e``, ``u``, ``x`` runs over ``frequencies.k``.
    ft : ndarray of complex, shape (m2,) or (runs, m2)
        Target coefficients ``Ft2`` at ``frequencies.target_k`` [rad].
    fd : ndarray of complex, shape (m1,) or (runs, m1)
        Disturbance coefficients ``Fd1`` at ``frequencies.disturbance_k`` [control unit].
    e, u, x : ndarray of complex, shape (nf,) or (runs, nf)
        Coefficients (convention of :func:`dft_coefficients`) at all input bins [signal unit].
    u_neighbour_power : ndarray, shape (nf,) or (runs, nf)
        Mean ``|U_k|^2`` over the ``neighbours`` nearest non-excited bins on each side of
        every input bin, :math:`S^2_{U_N}` of Eq. (10) [control unit^2].
    neighbours : int
        Non-excited bins taken on each side.
    """

    frequencies: InputFrequencies
    ft: NDArray[np.complex128]
    fd: NDArray[np.complex128]
    e: NDArray[np.complex128]
    u: NDArray[np.complex128]
    x: NDArray[np.complex128]
    u_neighbour_power: NDArray[np.float64]
    neighbours: int


def _neighbour_bins(k_all: NDArray[np.int64], n_samples: int, m: int) -> list[NDArray[np.int64]]:
    """The ``m`` nearest non-excited bins on each side of every bin in ``k_all``."""
    top = (n_samples - 1) // 2  # highest bin below Nyquist
    free = np.setdiff1d(np.arange(1, top + 1), k_all)
    if free.size == 0:
        raise ForcingFrequencyError(
            "every DFT bin below Nyquist is excited; FC needs non-excited bins next to the "
            "input frequencies to estimate the remnant power (Sec. III.C)"
        )
    out = []
    for k in k_all:
        i = np.searchsorted(free, k)
        out.append(np.r_[free[max(0, i - m) : i], free[i : i + m]])
    return out


def fourier_coefficients(
    ft: ArrayLike,
    fd: ArrayLike,
    e: ArrayLike,
    u: ArrayLike,
    x: ArrayLike,
    frequencies: InputFrequencies,
    *,
    neighbours: int = DEFAULT_NEIGHBOURS,
    method: Literal["auto", "matmul", "rfft"] = "auto",
) -> FourierCoefficients:
    """Fourier coefficients of ``ft, fd, e, u, x`` at the input bins and remnant power of ``u``.

    Parameters
    ----------
    ft, fd, e, u, x : array_like, shape (samples,) or (runs, samples)
        Signals of Fig. 1 over the measurement window (units in :mod:`identification.episode`).
    frequencies : InputFrequencies
        Input bins, e.g. from :func:`input_frequencies`.
    neighbours : int
        Non-excited bins on each side of an input bin whose ``|U|^2`` is averaged (Eq. 10).
    method : {"auto", "matmul", "rfft"}
        DFT implementation, see :func:`dft_coefficients`.

    Returns
    -------
    FourierCoefficients

    Raises
    ------
    SignalError
        Non-numeric, non-finite, constant or differently shaped signals, or a length other
        than ``frequencies.n_samples``.
    """
    arrays = {
        name: _as_signal(name, v)
        for name, v in zip("ft fd e u x".split(), (ft, fd, e, u, x), strict=True)
    }
    return _fourier_coefficients(arrays, frequencies, neighbours, method)


def _fourier_coefficients(
    arrays: dict[str, NDArray[np.float64]],
    frequencies: InputFrequencies,
    neighbours: int,
    method: str,
) -> FourierCoefficients:
    """:func:`fourier_coefficients` on numeric, finite arrays (an Episode's, say)."""
    if isinstance(neighbours, bool) or not isinstance(neighbours, (int, np.integer)):
        raise ValueError(f"neighbours must be a positive integer; got {neighbours!r}")
    if neighbours < 1:
        raise ValueError(f"neighbours must be a positive integer; got {neighbours}")
    shape = _check_same_shape(arrays)
    if shape[-1] != frequencies.n_samples:
        raise SignalError(
            f"signals have {shape[-1]} samples but the input frequencies were found for "
            f"{frequencies.n_samples}; they must match"
        )
    for name in ("e", "u", "x"):
        _check_not_constant(name, arrays[name])
    k_all = frequencies.k
    nbins = _neighbour_bins(k_all, shape[-1], int(neighbours))
    union = np.unique(np.concatenate([k_all, *nbins]))
    if method not in ("auto", "matmul", "rfft"):
        raise ValueError(f"method must be 'auto', 'matmul' or 'rfft'; got {method!r}")
    coef = {name: _dft(arrays[name], k_all, method) for name in ("e", "x")}
    coef["ft"] = _dft(arrays["ft"], frequencies.target_k, method)
    coef["fd"] = _dft(arrays["fd"], frequencies.disturbance_k, method)
    u_union = _dft(arrays["u"], union, method)
    power = np.abs(u_union) ** 2
    pos = [np.searchsorted(union, b) for b in nbins]
    u_nb = np.stack([power[..., p].mean(axis=-1) for p in pos], axis=-1)
    pos_in = np.searchsorted(union, k_all)
    coef["u"] = u_union[..., pos_in]
    return FourierCoefficients(
        frequencies=frequencies, u_neighbour_power=u_nb, neighbours=int(neighbours), **coef
    )


# ----------------------------------------------------------------------------- interpolation
def interpolation_weights(
    omega_src: ArrayLike, omega_dst: ArrayLike, method: str = "linear", *, extrapolate: bool = True
) -> NDArray[np.float64]:
    """Matrix ``W`` (n_dst, n_src) of a linear interpolation: ``v_dst = W @ v_src``.

    Parameters
    ----------
    omega_src, omega_dst : array_like
        Ascending source and destination frequencies [rad/s].
    method : {"linear", "nearest", "cubic"}
        Piecewise linear, nearest neighbour (ties to the lower frequency), or not-a-knot cubic
        spline.
    extrapolate : bool
        Linear (cubic) extrapolation beyond the outermost source frequencies; with ``False``
        the end values are held (``numpy.interp``). Ignored for ``"nearest"``.
    """
    xs = np.asarray(omega_src, dtype=float)
    xd = np.asarray(omega_dst, dtype=float)
    ns, nd = xs.size, xd.size
    if ns == 0:
        raise ForcingFrequencyError("interpolation needs at least one source frequency; got 0")
    if np.any(np.diff(xs) <= 0):
        raise ValueError(f"source frequencies must be strictly ascending; got {xs}")
    w = np.zeros((nd, ns))
    if method == "nearest" or ns == 1:
        w[np.arange(nd), np.argmin(np.abs(xd[:, None] - xs[None, :]), axis=1)] = 1.0
        return w
    if method == "cubic":
        return CubicSpline(xs, np.eye(ns), axis=0, extrapolate=True)(xd)
    if method != "linear":
        raise ValueError(f"method must be 'linear', 'nearest' or 'cubic'; got {method!r}")
    i = np.clip(np.searchsorted(xs, xd, side="right") - 1, 0, ns - 2)
    a = (xd - xs[i]) / (xs[i + 1] - xs[i])
    if not extrapolate:
        a = np.clip(a, 0.0, 1.0)
    rows = np.arange(nd)
    w[rows, i] = 1.0 - a
    w[rows, i + 1] += a
    return w


def _check_interpolation(interpolation: str) -> None:
    if interpolation not in INTERPOLATIONS:
        raise ValueError(f"interpolation must be one of {INTERPOLATIONS}; got {interpolation!r}")


def interpolate_coefficients(
    omega_src: ArrayLike,
    values: ArrayLike,
    omega_dst: ArrayLike,
    interpolation: Interpolation = DEFAULT_INTERPOLATION,
) -> NDArray[np.complex128]:
    """Interpolate complex values over frequency (Eq. 2's tilde quantities).

    Parameters
    ----------
    omega_src : array_like, shape (ns,)
        Ascending frequencies of ``values`` [rad/s].
    values : array_like of complex, shape (..., ns)
        Values to interpolate (any leading axes, e.g. runs).
    omega_dst : array_like, shape (nd,)
        Frequencies to interpolate to [rad/s].
    interpolation : str
        One of :data:`INTERPOLATIONS` (see the module docstring).

    Returns
    -------
    ndarray of complex, shape (..., nd)

    Examples
    --------
    >>> v = np.array([1.0, 1j])  # magnitude 1, phase 0 and 90 deg at 1 and 2 rad/s
    >>> complex(interpolate_coefficients([1.0, 2.0], v, [1.5], "linear-complex")[0])
    (0.5+0.5j)
    >>> z = interpolate_coefficients([1.0, 2.0], v, [1.5], "magnitude-phase")[0]
    >>> round(float(abs(z)), 6), round(float(np.degrees(np.angle(z))), 6)
    (1.0, 45.0)
    """
    _check_interpolation(interpolation)
    v = np.asarray(values, dtype=complex)
    base = {"nearest": "nearest", "cubic": "cubic"}.get(interpolation, "linear")
    w = interpolation_weights(omega_src, omega_dst, base)
    if interpolation in ("linear-complex", "nearest", "cubic"):
        return v @ w.T
    mag = np.abs(v)
    if np.any(mag == 0):
        raise SingularEquationsError(
            f"{interpolation} interpolation needs non-zero values; got zeros at source "
            f"frequencies {np.asarray(omega_src)[np.any(mag == 0, axis=tuple(range(v.ndim - 1)))]}"
        )
    phase = np.unwrap(np.angle(v), axis=-1) @ w.T
    if interpolation == "magnitude-phase":
        return (mag @ w.T) * np.exp(1j * phase)
    return np.exp(np.log(mag) @ w.T + 1j * phase)


# ------------------------------------------------------------------------ Eqs. (1)-(3): solve
def _solve_rows(
    own: tuple[NDArray, NDArray, NDArray],
    other: tuple[NDArray, NDArray, NDArray],
    omega: NDArray[np.float64],
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """Solve ``[u_a; u_b] = [e_a, -x_a; e_b, -x_b] [Hpe; Hpx]`` (Eq. 2) by Eq. (3)."""
    ua, ea, xa = own
    ub, eb, xb = other
    p1, p2 = eb * xa, ea * xb
    det = p1 - p2
    singular = np.abs(det) <= _SINGULAR_RTOL * (np.abs(p1) + np.abs(p2))
    if np.any(singular):
        cols = np.flatnonzero(np.any(singular.reshape(-1, omega.size), axis=0))
        runs = np.flatnonzero(np.any(singular.reshape(-1, omega.size), axis=1))
        where = "" if singular.ndim == 1 else f" in run(s) {runs[:5].tolist()}"
        raise SingularEquationsError(
            f"the FC equations (Eq. 2) are singular at {np.round(omega[cols], 4).tolist()} "
            f"rad/s{where}: determinant E2~ X1 - E1 X2~ ~ 0 (|det| <= {_SINGULAR_RTOL:g} times "
            f"its terms); expected e and x to respond independently to ft and fd"
        )
    hpe = (ub * xa - ua * xb) / det
    hpx = (ea * ub - eb * ua) / det
    return hpe, hpx


def fc_frequency_response(
    coefficients: FourierCoefficients, *, interpolation: Interpolation = DEFAULT_INTERPOLATION
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    r"""``Hpe`` and ``Hpx`` at all input frequencies by Eqs. (1)-(3).

    At a disturbance frequency the own row is ``(U1, E1, X1) / Fd1`` and the other row the
    target row ``(U2, E2, X2) / Ft2`` interpolated onto it; at a target frequency the roles
    swap. Dividing each row by its forcing coefficient leaves Eq. (3) unchanged and makes the
    interpolated quantities the smooth closed-loop responses (module docstring).

    Parameters
    ----------
    coefficients : FourierCoefficients
    interpolation : str
        One of :data:`INTERPOLATIONS`.

    Returns
    -------
    Hpe, Hpx : ndarray of complex, shape (nf,) or (runs, nf)
        On ``coefficients.frequencies.omega`` (ascending) [control unit / rad].

    Raises
    ------
    SingularEquationsError
        Where ``|E2~ X1 - E1 X2~|`` is below 1e-10 of ``|E2~ X1| + |E1 X2~|``.
    ForcingFrequencyError
        A forcing coefficient that is zero at one of its own input bins.
    """
    _check_interpolation(interpolation)
    c = coefficients
    fr = c.frequencies
    omega, is_t = fr.omega, fr.is_target
    for name, mask in (("ft", is_t), ("fd", ~is_t)):
        f = getattr(c, name)
        if np.any(f == 0):
            raise ForcingFrequencyError(
                f"{name} has a zero Fourier coefficient at one of its input frequencies "
                f"{np.round(omega[mask], 4).tolist()} rad/s; expected a line at each"
            )
    rows = {}
    for tag, mask, f in (("t", is_t, c.ft), ("d", ~is_t, c.fd)):
        rows[tag] = tuple(getattr(c, s)[..., mask] / f for s in ("u", "e", "x"))
    wd, wt = omega[~is_t], omega[is_t]
    t_on_d = tuple(interpolate_coefficients(wt, v, wd, interpolation) for v in rows["t"])
    d_on_t = tuple(interpolate_coefficients(wd, v, wt, interpolation) for v in rows["d"])
    hpe_d, hpx_d = _solve_rows(rows["d"], t_on_d, wd)
    hpe_t, hpx_t = _solve_rows(rows["t"], d_on_t, wt)
    shape = c.u.shape
    hpe = np.empty(shape, dtype=complex)
    hpx = np.empty(shape, dtype=complex)
    hpe[..., ~is_t], hpe[..., is_t] = hpe_d, hpe_t
    hpx[..., ~is_t], hpx[..., is_t] = hpx_d, hpx_t
    return hpe, hpx


# ------------------------------------------------------------------------- Eq. (10): the SNR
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
    Hpe, Hpx : array_like of complex, shape like ``coefficients.u``
        Estimates on ``coefficients.frequencies.omega`` [control unit / rad].
    Kc : float
        Gain of the controlled element ``Hc = Kc / s^2``.
    interpolation : str
        The FC interpolation (selects nearest or linear for the SNR).
    """
    _check_interpolation(interpolation)
    c = coefficients
    fr = c.frequencies
    omega, is_t = fr.omega, fr.is_target
    hc = hc_frf(omega, Kc)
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
    r1[..., ~is_t], r1[..., is_t] = r_d, r_d @ w_dt.T
    r2[..., is_t], r2[..., ~is_t] = r_t, r_t @ w_td.T
    return SignalToNoise(omega=omega, noise_power=s_n, r1=r1, r2=r2)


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
        raise ValueError(f"epsilon must be a probability in (0, 1); got {epsilon!r}")
    if not 0 < epsilon < 1:
        raise ValueError(f"epsilon must be a probability in (0, 1); got {epsilon}")
    r_arr = np.asarray(r, dtype=float)
    if np.any(np.isnan(r_arr)) or np.any(r_arr < 0):
        raise ValueError("signal-to-noise ratios must be >= 0 (inf allowed); got negative or NaN")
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
@dataclass(frozen=True, eq=False)
class FCUncertainty:
    """Analytic bias and variance of the FC estimates (Eqs. 4-7, 11).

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
        Standard deviation of the phase [deg], Eq. (11): ``(180/pi) std_mag / |H|``.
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


def fc_uncertainty(
    Hpe: ArrayLike,
    Hpx: ArrayLike,
    snr: SignalToNoise,
    *,
    Kc: float = KC_DEFAULT,
    epsilon: float = 0.01,
    magnitude_variance: Literal["paper", "circular"] = "paper",
) -> FCUncertainty:
    r"""Bias (Eqs. 4, 6), variance (Eqs. 5, 7) and phase variance (Eq. 11) of FC estimates.

    With ``E1``, ``E2`` of :func:`noise_expectations` at ``snr.r1`` and ``G = Hpe`` (for
    ``Hpe``) or ``G = Hpx + 1/Hc`` (for ``Hpx``):

    .. math::

       \mathrm{Bias}(\hat H) &= -G\,E1 \qquad \text{Eqs. (4), (6)} \\
       \mathrm{Var} &= |G|^2 (E2 - E1^2) + \frac{1}{\tilde r_2}(1 - 2 E1 + E2)
           \qquad \text{Eqs. (5), (7)} \\
       \mathrm{Var}(\angle \hat H) &\approx \Big(\frac{180}{\pi}\Big)^2
           \frac{\mathrm{Var}(|\hat H|)}{|\hat H|^2} \qquad \text{Eq. (11)}

    At target frequencies the same expressions are used with the interpolated ``r~1`` and the
    measured ``r2`` (derivation in the module docstring). The estimates ``Hpe``, ``Hpx``
    stand in for the true responses, as in the paper.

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
    """
    if magnitude_variance not in ("paper", "circular"):
        raise ValueError(
            f"magnitude_variance must be 'paper' or 'circular'; got {magnitude_variance!r}"
        )
    hpe = np.asarray(Hpe, dtype=complex)
    hpx = np.asarray(Hpx, dtype=complex)
    e1, e2 = noise_expectations(snr.r1, epsilon)
    spread = np.maximum(e2 - e1**2, 0.0)
    with np.errstate(divide="ignore"):
        inv_r2 = np.where(snr.r2 > 0, 1.0 / np.maximum(snr.r2, np.finfo(float).tiny), np.inf)
    target_term = inv_r2 * (1.0 - 2.0 * e1 + e2)
    g_px = hpx + 1.0 / hc_frf(snr.omega, Kc)
    var_pe = np.abs(hpe) ** 2 * spread + target_term
    var_px = np.abs(g_px) ** 2 * spread + target_term
    share = 1.0 if magnitude_variance == "paper" else 0.5
    std_pe = np.sqrt(share * var_pe)
    std_px = np.sqrt(share * var_px)
    deg = 180.0 / np.pi
    with np.errstate(divide="ignore", invalid="ignore"):
        ph_pe = deg * std_pe / np.abs(hpe)
        ph_px = deg * std_px / np.abs(hpx)
    return FCUncertainty(
        E1=e1,
        E2=e2,
        bias_Hpe=-hpe * e1,
        bias_Hpx=-g_px * e1,
        var_Hpe=var_pe,
        var_Hpx=var_px,
        std_mag_Hpe=std_pe,
        std_mag_Hpx=std_px,
        std_phase_Hpe=ph_pe,
        std_phase_Hpx=ph_px,
    )


# ------------------------------------------------------------------------------ public entry
def fc_identify(
    episode: Episode,
    *,
    interpolation: Interpolation = DEFAULT_INTERPOLATION,
    average: bool = False,
    epsilon: float = 0.01,
    target_k: ArrayLike | Multisine | None = None,
    disturbance_k: ArrayLike | Multisine | None = None,
    neighbours: int = DEFAULT_NEIGHBOURS,
    Kc: float = KC_DEFAULT,
    magnitude_variance: Literal["paper", "circular"] = "paper",
    min_contrast_db: float = MIN_CONTRAST_DB,
) -> FrequencyResponseEstimate:
    """Identify ``Hpe`` and ``Hpx`` with Fourier coefficients (Sec. III).

    Parameters
    ----------
    episode : Episode
        Measurement window of one or more runs of one condition.
    interpolation : str
        One of :data:`INTERPOLATIONS`; ``"linear-complex"`` (the paper's) by default.
    average : bool
        Average the runs in the time domain first (Sec. III.D; :meth:`Episode.average`), which
        needs identical forcing functions in all runs. Otherwise every run is identified on
        its own and the result arrays have a leading runs axis (for ``(runs, samples)``
        signals).
    epsilon : float
        Probability of underestimating the variance in Eq. (9).
    target_k, disturbance_k : array_like of int or Multisine, optional
        Input bins of the window (or definitions); detected from ``ft``, ``fd`` if omitted.
    neighbours : int
        Non-excited bins on each side of an input bin for the remnant power (Eq. 10).
    Kc : float
        Gain of the controlled element ``Hc = Kc / s^2`` (Eqs. 6, 7, 10).
    magnitude_variance : {"paper", "circular"}
        Reading of Eqs. (5), (7), see :func:`fc_uncertainty`.
    min_contrast_db : float
        Line contrast for detecting the forcing frequencies, see :func:`input_frequencies`.

    Returns
    -------
    FrequencyResponseEstimate
        ``method="fc"``, ``omega`` the 24 (or however many) input frequencies ascending,
        ``Hpe``, ``Hpx`` [control unit / rad], ``std_mag_*`` [control unit / rad],
        ``std_phase_*`` [deg], ``bias_*`` (Eqs. 4, 6) and ``settings``.

    Raises
    ------
    FourierIdentificationError
        Its subclasses for bad signals, forcing frequencies, leakage, sampling and singular
        equations (see :func:`input_frequencies`, :func:`fc_frequency_response`).

    Examples
    --------
    >>> from agents.simulation import simulate_pilot_model  # doctest: +SKIP
    >>> est = fc_identify(simulate_pilot_model(10), average=True)  # doctest: +SKIP
    >>> est.omega.size  # doctest: +SKIP
    24
    """
    if not isinstance(episode, Episode):
        raise TypeError(f"episode must be an Episode; got {type(episode).__name__}")
    _check_interpolation(interpolation)
    runs = episode.n_runs
    if average and episode.u.ndim == 2:
        for name in ("ft", "fd"):
            f = getattr(episode, name)
            spread = float(np.max(np.ptp(f, axis=0)))
            if spread > 1e-9 * max(float(np.max(np.abs(f))), np.finfo(float).tiny):
                raise ForcingFrequencyError(
                    f"average=True needs the same {name} in every run; the runs differ by up "
                    f"to {spread:.3g}. Identify them separately (average=False)"
                )
        episode = episode.average()
    freqs = input_frequencies(
        episode.ft,
        episode.fd,
        episode.dt,
        target_k=target_k,
        disturbance_k=disturbance_k,
        min_contrast_db=min_contrast_db,
    )
    if interpolation != "nearest":
        for name, k in (("target", freqs.target_k), ("disturbance", freqs.disturbance_k)):
            if k.size < 2:
                raise ForcingFrequencyError(
                    f"{interpolation} interpolation needs at least 2 {name} frequencies; got "
                    f"{k.size}. Use interpolation='nearest'"
                )
    # The Episode has checked that its signals are finite and of one shape.
    coefs = _fourier_coefficients(
        {s: getattr(episode, s) for s in ("ft", "fd", "e", "u", "x")}, freqs, neighbours, "auto"
    )
    hpe, hpx = fc_frequency_response(coefs, interpolation=interpolation)
    snr = signal_to_noise(coefs, hpe, hpx, Kc=Kc, interpolation=interpolation)
    unc = fc_uncertainty(
        hpe, hpx, snr, Kc=Kc, epsilon=epsilon, magnitude_variance=magnitude_variance
    )
    settings: dict[str, Any] = {
        "interpolation": interpolation,
        "epsilon": float(epsilon),
        "neighbours": int(neighbours),
        "average": bool(average),
        "runs": int(runs),
        "Kc": float(Kc),
        "magnitude_variance": magnitude_variance,
        "min_contrast_db": float(min_contrast_db),
        **freqs.to_dict(),
    }
    return FrequencyResponseEstimate(
        omega=freqs.omega,
        Hpe=hpe,
        Hpx=hpx,
        std_mag_Hpe=unc.std_mag_Hpe,
        std_mag_Hpx=unc.std_mag_Hpx,
        std_phase_Hpe=unc.std_phase_Hpe,
        std_phase_Hpx=unc.std_phase_Hpx,
        bias_Hpe=unc.bias_Hpe,
        bias_Hpx=unc.bias_Hpx,
        method="fc",
        settings=settings,
    )
