"""Input frequencies of the forcing functions in a measurement window (seed paper Sec. III.C-D).

The Fourier-coefficient method evaluates the loop signals at the DFT bins ``k`` of the target
``ft`` (frequencies :math:`\\nu_{2j}`) and disturbance ``fd`` (:math:`\\nu_{1j}`) multisines.
:func:`input_frequencies` finds them as the spectral lines of the run-averaged recorded forcing
functions, or takes them given (bins, or a :class:`~identification.multisine.Multisine` whose
period fixes them), and checks what the method needs of the window:

* it holds an integer number of forcing periods, so the lines do not leak into the bins
  around them (Sec. III.C) -- :class:`~identification.fourier_errors.LeakageError`;
* the sampling resolves the highest input frequency (Sec. III.D) --
  :class:`~identification.fourier_errors.SamplingError`;
* target and disturbance do not share a bin, and given bins are exactly the recorded lines --
  :class:`~identification.fourier_errors.ForcingFrequencyError`.

A line is a bin whose power stands ``min_contrast_db`` (30 dB) above the median power of the
spectrum: lines are sparse, so the median is the noise (or rounding) floor between them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.checks import as_signal, check_dt, check_not_constant, check_same_shape
from identification.fourier_errors import ForcingFrequencyError, LeakageError, SamplingError
from identification.jsonio import to_jsonable
from identification.multisine import Multisine

__all__ = ["MIN_CONTRAST_DB", "InputFrequencies", "forcing_bins", "input_frequencies"]

#: A forcing line stands at least this far above the median of the spectrum [dB of power].
MIN_CONTRAST_DB = 30.0

# Below this power relative to the strongest line a bin counts as numerically zero [dB].
_FLOOR_DB = -250.0
# Leakage: bins next to the lines this much stronger than bins farther away (15 dB).
_LEAKAGE_RATIO = 30.0
# Leakage weaker than this relative to the strongest line is ignored [dB]: it is at the rounding
# floor of double precision (about -290 dB for 8192 samples) or far below any remnant.
_LEAKAGE_IGNORED_DB = -120.0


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
        """JSON-ready description (bins, window [samples, s], frequencies [rad/s])."""
        return to_jsonable(
            {
                "disturbance_k": self.disturbance_k,
                "target_k": self.target_k,
                "n_samples": self.n_samples,
                "dt": self.dt,
                "omega_disturbance": self.omega_disturbance,
                "omega_target": self.omega_target,
            }
        )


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
    dt = check_dt(dt)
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
            f"{name} shows spectral leakage ({spread}): the window of {n} samples of {dt:g} s "
            f"({n * dt:.6g} s) is not an integer number of forcing periods, or {name} is not a "
            f"multisine. Trim the window to a whole number of {name}'s periods, or give its "
            f"definition (a Multisine) to have the window checked against its period"
        )


def _detect_lines(
    name: str, f: NDArray[np.float64], dt: float, min_contrast_db: float
) -> NDArray[np.int64]:
    """Bins of the spectral lines of the forcing function ``f`` (samples,)."""
    n = f.size
    check_not_constant(name, f)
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
    check_not_constant(name, f)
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
    dt = check_dt(dt)
    arrays = {"ft": as_signal("ft", ft), "fd": as_signal("fd", fd)}
    shape = check_same_shape(arrays)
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
