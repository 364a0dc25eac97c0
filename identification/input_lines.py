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

Line detection
--------------
A bin is a forcing line when its power ``|F_k|^2`` passes two tests:

1. it stands ``min_contrast_db`` (30 dB) above the **floor**, the median power of the bins
   that can carry the recording's noise. A signal recorded periodically over ``P`` periods
   (rounded to 10 digits, quantised by a DAC) carries its rounding error on the multiples of
   ``P`` only, the other bins at the double-precision zero: the floor is the median over the
   multiples of ``P = gcd`` of the bins above that zero (``P = 1`` for any noise that is not
   periodic), held at least 250 dB below the strongest bin;
2. it lies within ``dynamic_range_db`` (60 dB) of the strongest line: designed forcing
   functions span some 20-35 dB (the paper's Table 2: 32 dB), while rounding, quantisation
   spurs and intermodulation lie far below.

A bin found in both ``ft`` and ``fd`` goes to the signal in which it is comparable to that
signal's own lines, when in the other it lies ``overlap_margin_db`` (20 dB) below that
other signal's weakest line (a spur); where it is comparable to the lines of both, the
forcing functions really overlap and are refused. The levels used are kept in
:attr:`InputFrequencies.detection` (and so in every FC result's settings).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.checks import as_signal, check_dt, check_not_constant, check_same_shape
from identification.fourier_errors import ForcingFrequencyError, LeakageError, SamplingError
from identification.jsonio import to_jsonable
from identification.multisine import Multisine

__all__ = [
    "DYNAMIC_RANGE_DB",
    "MIN_CONTRAST_DB",
    "OVERLAP_MARGIN_DB",
    "InputFrequencies",
    "LineDetection",
    "forcing_bins",
    "input_frequencies",
]

#: A forcing line stands at least this far above the floor of the spectrum [dB of power].
MIN_CONTRAST_DB = 30.0
#: A forcing line lies at most this far below the strongest line of its signal [dB of power].
DYNAMIC_RANGE_DB = 60.0
#: A bin of both signals is a spur of one if there it is this far below its weakest line [dB].
OVERLAP_MARGIN_DB = 20.0

# Below this power relative to the strongest line a bin counts as numerically zero [dB].
_FLOOR_DB = -250.0
# Leakage: bins next to the lines this much stronger than bins farther away (15 dB).
_LEAKAGE_RATIO = 30.0
# Leakage weaker than this relative to the strongest line is ignored [dB]: it is at the rounding
# floor of double precision (about -290 dB for 8192 samples) or far below any remnant.
_LEAKAGE_IGNORED_DB = -120.0


@dataclass(frozen=True, eq=False)
class LineDetection:
    """How the lines of one forcing function were told from the rest of its spectrum.

    Powers are ``|F_k|^2`` of the run-averaged, mean-removed signal in the DFT-sum scaling of
    :func:`numpy.fft.rfft` [signal unit^2] (a sine of amplitude ``A`` on bin ``k`` has
    ``A^2 N^2 / 4``).

    Attributes
    ----------
    name : str
        ``"ft"`` or ``"fd"``.
    floor : float
        The floor: median power of the bins that carry the recording's noise (module
        docstring) [signal unit^2].
    strongest : float
        Power of the strongest bin [signal unit^2].
    threshold : float
        The level a line exceeds: ``max(floor 10^(min_contrast_db/10),
        strongest 10^(-dynamic_range_db/10))`` [signal unit^2].
    min_contrast_db, dynamic_range_db : float
        The two criteria [dB].
    period_multiple, residue : int
        ``P`` and ``r``: the floor was taken over the bins ``r, r + P, ...`` (``P, 2P, ...``
        for ``r = 0``), the only bins above the double-precision zero. ``P > 1`` means the
        recorded signal repeats exactly in the window (its rounding error too), e.g. ``P = 2``
        for two periods; 1 for any noise that does not repeat.
    k : ndarray of int
        The lines taken (after the overlap assignment).
    contrast_db : ndarray
        Power of each line in ``k`` above ``floor`` [dB].
    reassigned : ndarray of int
        Bins detected here too but assigned to the other forcing function, where they lie
        ``overlap_margin_db`` below this signal's weakest line (spurs).
    """

    name: str
    floor: float
    strongest: float
    threshold: float
    min_contrast_db: float
    dynamic_range_db: float
    period_multiple: int
    residue: int
    k: NDArray[np.int64]
    contrast_db: NDArray[np.float64]
    reassigned: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: levels [signal unit^2] and in dB relative to the floor."""
        return to_jsonable(
            {
                "floor": self.floor,
                "strongest": self.strongest,
                "threshold": self.threshold,
                "strongest_db": _db(self.strongest / self.floor),
                "threshold_db": _db(self.threshold / self.floor),
                "min_contrast_db": self.min_contrast_db,
                "dynamic_range_db": self.dynamic_range_db,
                "period_multiple": self.period_multiple,
                "residue": self.residue,
                "k": self.k,
                "contrast_db": self.contrast_db,
                "reassigned": self.reassigned,
            }
        )


def _db(ratio: float) -> float:
    return float(10 * np.log10(ratio))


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
    detection : dict of str to LineDetection
        How the lines of ``"ft"`` and ``"fd"`` were found (levels, contrasts); empty when
        built directly. Not part of equality: two objects are equal when their bins are.
    """

    disturbance_k: NDArray[np.int64]
    target_k: NDArray[np.int64]
    n_samples: int
    dt: float
    detection: dict[str, LineDetection] = field(default_factory=dict)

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
                "detection": {name: d.to_dict() for name, d in self.detection.items()},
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


def _levels(power: NDArray[np.float64], settings: tuple[float, float]) -> LineDetection:
    """The floor and the detection threshold of a line spectrum (module docstring).

    The bins above the double-precision zero (``_FLOOR_DB`` below the strongest bin) lie on
    ``r, r + P, r + 2P, ...``, ``P`` the greatest common divisor of their distances. The floor
    is the median power over those bins: a signal with ``P > 1`` (a two-period window of a
    rounded or quantised recording, ``r = 0``; a design of odd harmonics only, whose rounding
    error is half-wave antisymmetric too, ``r = 1``) has its rounding error there only, the
    other bins at the zero, whose median would be no floor at all. Any noise that does not
    repeat in the window gives ``P = 1``. The floor is held at least at the zero, so exact
    signals have a finite contrast. Returns the levels, with no lines yet (:func:`_found`).
    """
    body = power[1:]
    strongest = float(body.max())
    zero = strongest * 10 ** (_FLOOR_DB / 10)
    alive = np.flatnonzero(body > zero) + 1
    period = int(np.gcd.reduce(np.diff(alive))) if alive.size > 1 else 1
    period = max(period, 1)
    residue = int(alive[0] % period) if alive.size else 0
    start = residue if residue > 0 else period
    floor = float(max(np.median(power[start::period]), zero))
    threshold = max(floor * 10 ** (settings[0] / 10), strongest * 10 ** (-settings[1] / 10))
    none = np.zeros(0, dtype=np.int64)
    return LineDetection("", floor, strongest, threshold, *settings, period, residue, none, none)


def _found(
    name: str, power: NDArray[np.float64], lv: LineDetection, k: NDArray[np.int64]
) -> LineDetection:
    """The levels ``lv`` with the lines ``k`` of signal ``name`` and their contrast."""
    return replace(lv, name=name, k=k, contrast_db=10 * np.log10(power[k] / lv.floor))


def _leakage(power: NDArray[np.float64], lines: NDArray[np.int64], period: int) -> str | None:
    """Describe the spread of power around the lines, or ``None`` if the lines are clean.

    Two signs of a window that is not a whole number of periods: clusters of three or more
    adjacent bins above the detection level (the main lobe and sidelobes of a strong
    component), and, around the five strongest lines, bins 1-2 away carrying far more power
    than bins 8-24 away (leakage decays as 1 / distance^2; a noise floor is flat). Distances
    count in steps of ``period`` (:func:`_levels`' ``P``): a signal that repeats ``P`` times
    in the window has nothing between those bins, so they say nothing about leakage.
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
    p = period
    near = [j for k in top for d in (p, 2 * p) for j in (k - d, k + d) if 0 < j < nb]
    far = [j for k in top for d in range(8 * p, 25 * p, p) for j in (k - d, k + d) if 0 < j < nb]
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
    name: str,
    power: NDArray[np.float64],
    lines: NDArray[np.int64],
    n: int,
    dt: float,
    period: int = 1,
) -> None:
    if period > 1:
        # Every bin off r + j P is at the double-precision zero: x(t + N/P) = x(t) e^{2 pi j r/P},
        # the window holds a whole number of the signal's periods, so it cannot leak.
        return
    spread = _leakage(power, lines, period)
    if spread is not None:
        raise LeakageError(
            f"{name} shows spectral leakage ({spread}): the window of {n} samples of {dt:g} s "
            f"({n * dt:.6g} s) is not an integer number of forcing periods, or {name} is not a "
            f"multisine. Trim the window to a whole number of {name}'s periods, or give its "
            f"definition (a Multisine) to have the window checked against its period"
        )


def _check_db(label: str, v: float) -> float:
    """A positive, finite level setting [dB], or :class:`ForcingFrequencyError` naming it."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ForcingFrequencyError(f"{label} must be a positive number [dB]; got {v!r}")
    if not (np.isfinite(v) and v > 0):
        raise ForcingFrequencyError(f"{label} must be a positive number [dB]; got {v}")
    return float(v)


def _detect_lines(
    name: str, f: NDArray[np.float64], dt: float, settings: tuple[float, float]
) -> LineDetection:
    """The spectral lines of the forcing function ``f`` (samples,)."""
    n = f.size
    check_not_constant(name, f)
    power = _line_spectrum(f)
    lv = _levels(power, settings)
    lines = np.flatnonzero(power > lv.threshold)
    if lv.strongest <= lv.floor * 10 ** (settings[0] / 10):
        raise ForcingFrequencyError(
            f"no detectable forcing frequencies in {name}: expected a multisine whose lines "
            f"stand at least min_contrast_db = {settings[0]:g} dB above the floor (median "
            f"spectrum); the strongest bin is only {_db(lv.strongest / lv.floor):.1f} dB above "
            f"it. Give the bins explicitly or lower min_contrast_db"
        )
    _check_leakage(name, power, lines, n, dt, lv.period_multiple)
    if n % 2 == 0 and lines[-1] == n // 2:
        raise SamplingError(
            f"{name} has power at the Nyquist bin ({np.pi / dt:.4g} rad/s): the sampling "
            f"(dt = {dt} s) is too slow for its highest frequency; expected all lines below "
            f"pi/dt"
        )
    return _found(name, power, lv, lines.astype(np.int64))


def _check_given_bins(
    name: str,
    f: NDArray[np.float64],
    k: NDArray[np.int64],
    dt: float,
    settings: tuple[float, float],
) -> LineDetection:
    """Check that ``f`` has its lines exactly at the given bins ``k``."""
    check_not_constant(name, f)
    power = _line_spectrum(f)
    lv = _levels(power, settings)
    missing = k[power[k] <= lv.threshold]
    if missing.size:
        raise ForcingFrequencyError(
            f"{name} has no forcing line at the given bin(s) {missing.tolist()}: expected at "
            f"every given bin a line at least {settings[0]:g} dB above the floor (median "
            f"spectrum) and within {settings[1]:g} dB of the strongest line"
        )
    lines = np.flatnonzero(power > lv.threshold)
    _check_leakage(name, power, lines, f.size, dt, lv.period_multiple)
    extra = np.setdiff1d(lines, k)
    if extra.size:
        raise ForcingFrequencyError(
            f"{name} has forcing lines at bin(s) {extra[:10].tolist()} that are not among the "
            f"given bins {k.tolist()}; expected the given bins to list every line"
        )
    return _found(name, power, lv, k)


def _given_bins(name: str, given: ArrayLike | Multisine, n: int, dt: float) -> NDArray[np.int64]:
    """Bins given as a sequence or a :class:`Multisine`, checked."""
    if isinstance(given, Multisine):
        return forcing_bins(given, n, dt)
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
    return k


def _resolve_bins(
    name: str,
    given: ArrayLike | Multisine | None,
    f: NDArray[np.float64],
    dt: float,
    settings: tuple[float, float],
) -> LineDetection:
    if given is None:
        return _detect_lines(name, f, dt, settings)
    k = _given_bins(name, given, f.size, dt)
    return _check_given_bins(name, f, k, dt, settings)


def _relative_db(d: LineDetection, shared: NDArray[np.int64]) -> NDArray[np.float64]:
    """Power of the ``shared`` bins relative to the weakest other line of ``d`` [dB]."""
    contrast = dict(zip(d.k.tolist(), d.contrast_db.tolist(), strict=True))
    own = [c for k, c in contrast.items() if k not in set(shared.tolist())]
    ref = min(own) if own else max(contrast.values())
    return np.array([contrast[k] - ref for k in shared.tolist()])


def _assign_shared(
    det: dict[str, LineDetection], given: dict[str, bool], n: int, dt: float, margin: float
) -> dict[str, LineDetection]:
    """Give each bin detected in both signals to the one where it is a line, or refuse."""
    shared = np.intersect1d(det["ft"].k, det["fd"].k)
    if shared.size == 0:
        return det
    rel = {name: _relative_db(d, shared) for name, d in det.items()}
    spur = {name: r < -margin for name, r in rel.items()}
    real = ~(spur["ft"] ^ spur["fd"]) | (spur["ft"] & given["ft"]) | (spur["fd"] & given["fd"])
    if np.any(real):
        b = shared[real]
        w = b * 2 * np.pi / (n * dt)
        levels = ", ".join(
            f"{int(k)}: ft {rt:+.0f} dB, fd {rd:+.0f} dB"
            for k, rt, rd in zip(b, rel["ft"][real], rel["fd"][real], strict=True)
        )
        raise ForcingFrequencyError(
            f"target and disturbance forcing functions overlap at bin(s) {b.tolist()} "
            f"({np.round(w, 4).tolist()} rad/s); FC needs distinct frequencies for ft and fd. "
            f"Relative to each signal's weakest other line ({levels}): a shared bin is taken "
            f"as a spur of the signal in which it lies more than {margin:g} dB below that line"
        )
    out = {}
    for name, d in det.items():
        drop = shared[spur[name]]
        keep = ~np.isin(d.k, drop)
        out[name] = replace(d, k=d.k[keep], contrast_db=d.contrast_db[keep], reassigned=drop)
    return out


def input_frequencies(
    ft: ArrayLike,
    fd: ArrayLike,
    dt: float,
    *,
    target_k: ArrayLike | Multisine | None = None,
    disturbance_k: ArrayLike | Multisine | None = None,
    min_contrast_db: float = MIN_CONTRAST_DB,
    dynamic_range_db: float = DYNAMIC_RANGE_DB,
    overlap_margin_db: float = OVERLAP_MARGIN_DB,
) -> InputFrequencies:
    """Input frequencies of the target and disturbance forcing functions in the window.

    Each set is detected from the recorded signal (spectral lines of its run average) unless
    given, as DFT bins of the window or as a :class:`Multisine`; given bins are checked against
    the recorded signal. The rule is the module docstring's; what it found, with the levels
    it used, is in the result's :attr:`~InputFrequencies.detection`.

    Parameters
    ----------
    ft, fd : array_like, shape (samples,) or (runs, samples)
        Recorded target [rad] and disturbance [control unit] forcing functions.
    dt : float
        Sample time [s].
    target_k, disturbance_k : array_like of int or Multisine, optional
        Explicit DFT bins (or definitions) of ``ft`` and ``fd``.
    min_contrast_db : float
        A line's power stands at least this far [dB] above the floor (the median power of the
        bins that carry the recording's noise). Exactly periodic double-precision signals
        have their lines some 250 dB above it; white noise reaches about 11 dB.
    dynamic_range_db : float
        A line lies at most this far [dB] below the strongest line of its signal, which keeps
        rounding, quantisation and intermodulation spurs out.
    overlap_margin_db : float
        A bin detected in both signals is a spur of the one in which it lies more than this
        [dB] below that signal's weakest other line, and is assigned to the other signal.

    Returns
    -------
    InputFrequencies

    Raises
    ------
    SignalError
        Non-finite, constant or mismatched signals.
    ForcingFrequencyError
        No detectable lines, given bins without a line, or target and disturbance sharing a
        bin at which both carry power comparable to their other lines.
    LeakageError
        Power spread around the lines: the window is not an integer number of periods.
    SamplingError
        A line at or above the Nyquist frequency.
    """
    dt = check_dt(dt)
    settings = (
        _check_db("min_contrast_db", min_contrast_db),
        _check_db("dynamic_range_db", dynamic_range_db),
    )
    margin = _check_db("overlap_margin_db", overlap_margin_db)
    arrays = {"ft": as_signal("ft", ft), "fd": as_signal("fd", fd)}
    shape = check_same_shape(arrays)
    avg = {name: (a if a.ndim == 1 else a.mean(axis=0)) for name, a in arrays.items()}
    given = {"ft": target_k, "fd": disturbance_k}
    det = {name: _resolve_bins(name, given[name], avg[name], dt, settings) for name in avg}
    n = int(shape[-1])
    det = _assign_shared(det, {k: v is not None for k, v in given.items()}, n, dt, margin)
    return InputFrequencies(
        disturbance_k=det["fd"].k, target_k=det["ft"].k, n_samples=n, dt=dt, detection=det
    )
