"""The forcing-function designer: a target and a disturbance for a multiloop experiment.

Sec. III.C of Nieuwenhuizen et al. (2008) asks of the two forcing functions what the
Fourier-coefficient method (FC) needs: both multisines on integer harmonics ``k`` of one
measurement period (no leakage in a window of whole periods), on *different* lines (Eq. (3)
separates the two loops line by line, with the other function's coefficients interpolated
from the neighbouring lines), interleaved over the band of interest. Sec. IV.C-D asks of them
what ARX needs: inputs below the Nyquist frequency of the ARX working rate. Sec. V.A and
Table 2 give the amplitudes: the shaping filter of Eq. (22),

.. math:: H_f(s) = \\frac{(s + 10)^2}{(s + 1.25)^2},

and for the disturbance, which enters at the plant input, the inverse plant
``1 / |Hc(j omega)| = omega^2 / Kc`` on top, so that ``Hc fd`` has the shape of ``Hf``.

:func:`design_forcing` builds such a pair (:class:`ForcingDesign`): the lines (the paper's
interleaving, given a period, a band and a number of lines, or given harmonics), the
amplitudes (Eq. (22) or a given spectrum, scaled to a root-mean-square value), the phases
(zero as in the paper, Schroeder's, or chosen for a low crest factor: seeded, reproducible),
and the checks. :meth:`ForcingDesign.save` writes it as JSON, :func:`load_design` reads it
back; ``TrackingTask(**design.task_arguments())`` (:mod:`mlid_env.task`) flies it.

Given the paper's harmonics, zero phases and the RMS values of Table 2 to three digits
(0.0648 rad, 0.0958), the designer gives Table 2's amplitudes to the four decimals printed.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.atomic import atomic_write_text
from identification.crest_factor import crest_factor, low_crest_phases, schroeder_phases
from identification.errors import InputError
from identification.jsonio import dumps, to_jsonable
from identification.multisine import Multisine
from identification.pilot_model import KC_DEFAULT
from identification.preprocessing import auto_rate
from identification.recipe import IdentificationSettings

__all__ = [
    "DEFAULT_BAND",
    "DESIGN_FORMAT",
    "PAPER_DISTURBANCE_RMS",
    "PAPER_TARGET_RMS",
    "PHASES",
    "SPECTRA",
    "DesignError",
    "ForcingDesign",
    "design_forcing",
    "interleaved_lines",
    "load_design",
    "shaping_filter_gain",
]

#: Name of the file format written by :meth:`ForcingDesign.save`.
DESIGN_FORMAT = "mlid-forcing-design"
_VERSION = 1

#: The paper's input band [rad/s]: Table 2's lowest and highest lines, k = 5 and k = 213 on
#: 81.92 s (0.3835 and 16.3369 rad/s), rounded outwards.
DEFAULT_BAND = (0.38, 16.34)

#: Root-mean-square value of Table 2's target [rad], ``sqrt(sum A^2 / 2)`` to three digits.
PAPER_TARGET_RMS = 0.0648
#: Root-mean-square value of Table 2's disturbance [control unit], to three digits.
PAPER_DISTURBANCE_RMS = 0.0958

#: Amplitude spectra by name: Eq. (22)'s shaping filter, or the same amplitude on every line.
SPECTRA = ("eq22", "flat")
#: Phase choices: low crest factor (seeded search), Schroeder's, zero (the paper's), random.
PHASES = ("low-crest", "schroeder", "zero", "random")


class DesignError(InputError):
    """A forcing-function design that cannot be built or read (the message says why)."""


def shaping_filter_gain(omega: ArrayLike) -> NDArray[np.float64]:
    """``|Hf(j omega)|`` of the shaping filter ``(s + 10)^2 / (s + 1.25)^2``, Eq. (22).

    Parameters
    ----------
    omega : array_like
        Angular frequencies [rad/s].

    Returns
    -------
    ndarray
        The gain [-]: 64 at ``omega = 0``, tending to 1 at high frequency.
    """
    w2 = np.asarray(omega, dtype=float) ** 2
    return (w2 + 100.0) / (w2 + 1.5625)


# -- lines ----------------------------------------------------------------------------------
def interleaved_lines(
    period: float, lines: int, band: tuple[float, float]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Harmonics of a disturbance and a target interleaved over ``band``, as in Table 2.

    ``lines`` pairs ``(k, k + 1)`` spaced evenly in log frequency from the band's lowest
    harmonic to its highest, the disturbance on the lower line of each pair and the target
    on the upper (Table 2: 5 and 6, 8 and 9, ..., 211 and 213), pairs at least two
    harmonics apart so that no line is shared and the two functions alternate.

    Parameters
    ----------
    period : float
        Measurement period ``T_m`` [s]; the base frequency is ``2 pi / T_m``.
    lines : int
        Lines of each forcing function (>= 1).
    band : (float, float)
        Lowest and highest frequency [rad/s] the lines may take.

    Returns
    -------
    (ndarray, ndarray)
        The disturbance's and the target's harmonics ``k``, ascending.

    Raises
    ------
    DesignError
        For a bad band or a band with fewer than ``2 lines`` harmonics.
    """
    low, high = _check_band(band)
    omega0 = 2.0 * np.pi / period
    k_lo = max(1, math.ceil(low / omega0 - 1e-9))
    k_hi = math.floor(high / omega0 + 1e-9)
    available = k_hi - k_lo + 1
    if available < 2 * lines:
        raise DesignError(
            f"too many lines for the band: {lines} lines each need {2 * lines} harmonics of "
            f"2 pi / {period:g} s, and the band {low:g}-{high:g} rad/s holds {max(0, available)}"
            f" (k = {k_lo}..{k_hi}); widen the band, lengthen the period or use fewer lines"
        )
    if lines == 1:
        k_d = np.array([k_lo])
    else:
        k_d = np.round(np.geomspace(k_lo, k_hi - 1, lines)).astype(np.int64)
    for i in range(1, lines):  # at least two harmonics between pairs ...
        k_d[i] = max(k_d[i], k_d[i - 1] + 2)
    k_d[-1] = min(k_d[-1], k_hi - 1)
    for i in range(lines - 2, -1, -1):  # ... and still inside the band
        k_d[i] = min(k_d[i], k_d[i + 1] - 2)
    return k_d, k_d + 1


def _check_band(band: Any) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in band)
    except (TypeError, ValueError):
        raise DesignError(
            f"band must be two frequencies (low, high) [rad/s]; got {band!r}"
        ) from None
    if not (np.isfinite(low) and np.isfinite(high) and 0 < low < high):
        raise DesignError(f"band must satisfy 0 < low < high [rad/s]; got {band!r}")
    return low, high


# -- the design -----------------------------------------------------------------------------
@dataclass(frozen=True)
class ForcingDesign:
    """A designed target and disturbance, with what they were designed from.

    Parameters
    ----------
    target : Multisine
        ``ft`` [rad].
    disturbance : Multisine
        ``fd`` [control unit], at the plant input.
    dt : float
        Sample time of the task [s]; the period is a whole number of samples.
    arx_rate : float
        ARX working rate [Hz] the design was checked against (all inputs below its Nyquist
        frequency ``pi arx_rate``).
    Kc : float
        Plant gain of ``Hc = Kc / s^2`` of the inverse-plant prefilter and the task.
    crest_factor_target, crest_factor_disturbance : float
        ``max |f| / rms(f)`` over one period [-] (:func:`crest_factor`).
    inputs : dict
        The design's inputs as given to :func:`design_forcing` (JSON-ready).
    """

    target: Multisine
    disturbance: Multisine
    dt: float
    arx_rate: float
    Kc: float
    crest_factor_target: float
    crest_factor_disturbance: float
    inputs: dict[str, Any] = field(default_factory=dict)

    @property
    def period(self) -> float:
        """Measurement period ``T_m`` [s] of both forcing functions."""
        return self.target.period

    @property
    def arx_nyquist(self) -> float:
        """Nyquist frequency of the ARX working rate, ``pi arx_rate`` [rad/s]."""
        return float(np.pi * self.arx_rate)

    @property
    def max_omega(self) -> float:
        """Highest input frequency of the two forcing functions [rad/s]."""
        return float(max(self.target.omega.max(), self.disturbance.omega.max()))

    def task_arguments(self) -> dict[str, Any]:
        """``target``, ``disturbance``, ``dt``, ``Kc`` for ``mlid_env.task.TrackingTask``."""
        return {
            "target": self.target,
            "disturbance": self.disturbance,
            "dt": self.dt,
            "Kc": self.Kc,
        }

    def to_dict(self) -> dict[str, Any]:
        """The design file's content (JSON-ready)."""
        return to_jsonable(
            {
                "format": DESIGN_FORMAT,
                "version": _VERSION,
                "target": self.target.to_dict(),
                "disturbance": self.disturbance.to_dict(),
                "dt": self.dt,
                "Kc": self.Kc,
                "arx_rate_hz": self.arx_rate,
                "arx_nyquist_rad_s": self.arx_nyquist,
                "max_input_omega_rad_s": self.max_omega,
                "crest_factor": {
                    "target": self.crest_factor_target,
                    "disturbance": self.crest_factor_disturbance,
                },
                "rms": {"target": self.target.rms(), "disturbance": self.disturbance.rms()},
                "inputs": self.inputs,
            }
        )

    def save(self, path: str | Path) -> Path:
        """Write the design as strict JSON to ``path`` (atomically); returns the path."""
        return atomic_write_text(path, dumps(self.to_dict()))

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "design") -> ForcingDesign:
        """Inverse of :meth:`to_dict`; the checks of :func:`design_forcing` are made again.

        The crest factors are computed again from the multisines (a file whose phases were
        edited states their own).

        Raises
        ------
        DesignError
            Naming ``source`` and what is missing or wrong.
        """
        if not isinstance(d, dict) or d.get("format") != DESIGN_FORMAT:
            raise DesignError(f"{source} is not a forcing design (no format {DESIGN_FORMAT!r})")
        missing = {"target", "disturbance", "dt", "Kc", "arx_rate_hz"} - set(d)
        if missing:
            raise DesignError(f"{source} lacks {sorted(missing)}")
        try:
            target = Multisine.from_dict(d["target"])
            disturbance = Multisine.from_dict(d["disturbance"])
            dt, kc, rate = (float(d[key]) for key in ("dt", "Kc", "arx_rate_hz"))
        except (TypeError, ValueError, AttributeError) as exc:
            raise DesignError(f"{source}: {exc}") from None
        _check_pair(target, disturbance, dt, rate)
        return cls(
            target,
            disturbance,
            dt,
            rate,
            kc,
            crest_factor(target),
            crest_factor(disturbance),
            dict(d.get("inputs", {})),
        )


def load_design(path: str | Path) -> ForcingDesign:
    """Read a design written by :meth:`ForcingDesign.save` (``mlid design --out``).

    Parameters
    ----------
    path : str or Path
        The JSON file.

    Raises
    ------
    DesignError
        For a missing or unreadable file, text that is not JSON, or a file that is not a
        valid design (the checks of :func:`design_forcing` are made again).
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise DesignError(f"cannot read the forcing design {str(path)!r}: {exc.strerror}") from None
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DesignError(f"forcing design {str(path)!r} is not JSON: {exc}") from None
    return ForcingDesign.from_dict(d, source=f"forcing design {str(path)!r}")


# -- checks ---------------------------------------------------------------------------------
def _check_period(period: float, dt: float) -> None:
    samples = period / dt
    if abs(samples - round(samples)) > 1e-6:
        raise DesignError(
            f"period {period:g} s is not a whole number of samples of dt={dt:g} s "
            f"({samples:.6g} samples); the window would leak: choose a multiple of dt"
        )


def _check_pair(target: Multisine, disturbance: Multisine, dt: float, rate: float) -> None:
    """FC can separate the two, the period is whole samples, inputs below the ARX Nyquist."""
    if target.period != disturbance.period:
        raise DesignError(
            f"target and disturbance must share one period; got {target.period:g} s and "
            f"{disturbance.period:g} s"
        )
    shared = np.intersect1d(target.k, disturbance.k)
    if shared.size:
        raise DesignError(
            f"overlapping lines: target and disturbance share the harmonics k={shared.tolist()}"
            "; FC (Eq. 3) separates the two loops only on lines of their own"
        )
    if not (np.isfinite(dt) and dt > 0):
        raise DesignError(f"dt must be positive and finite [s]; got {dt}")
    _check_period(target.period, dt)
    for name, ms in (("target", target), ("disturbance", disturbance)):
        if np.any(ms.amplitude <= 0):
            raise DesignError(f"{name} has lines of zero amplitude (k={ms.k[ms.amplitude <= 0]})")
        for limit, what in (
            (np.pi / dt, f"dt={dt:g} s"),
            (np.pi * rate, f"the ARX rate {rate:g} Hz"),
        ):
            above = ms.k[ms.omega >= limit]
            if above.size:
                raise DesignError(
                    f"{name} inputs k={above.tolist()} (up to {ms.omega.max():.4g} rad/s) are at "
                    f"or above the Nyquist frequency {limit:.4g} rad/s of {what}"
                )


def _arx_rate(
    arx_rate: float | str | None,
    recipe: IdentificationSettings | None,
    dt: float,
    band: float,
    n_samples: int,
) -> float:
    """The ARX working rate [Hz]: given, or the recipe's (``"auto"``: the rate rule)."""
    recipe = IdentificationSettings.default() if recipe is None else recipe
    if not isinstance(recipe, IdentificationSettings):
        raise TypeError(f"recipe must be an IdentificationSettings; got {type(recipe).__name__}")
    rate = recipe.arx_rate if arx_rate is None else arx_rate
    fs = 1.0 / dt
    if rate == "auto":
        return auto_rate(
            fs,
            band,
            n_samples,
            nyquist_ratio=recipe.rate_nyquist_ratio,
            min_samples=recipe.rate_min_samples,
        )
    if rate == "recorded":
        return fs
    if isinstance(rate, str) or isinstance(rate, bool) or not np.isfinite(rate) or rate <= 0:
        raise DesignError(f"arx_rate must be 'auto', 'recorded' or a rate > 0 [Hz]; got {rate!r}")
    if rate > fs * (1 + 1e-12):
        raise DesignError(f"arx_rate {rate:g} Hz is above the task's rate {fs:g} Hz (dt={dt:g} s)")
    return float(rate)


def _shape(
    name: str,
    spectrum: str,
    given: ArrayLike | Callable[[NDArray], ArrayLike] | None,
    omega: NDArray[np.float64],
) -> tuple[NDArray[np.float64], bool]:
    """The amplitude shape of one function on its lines, and whether it was given."""
    if given is None:
        if spectrum not in SPECTRA:
            raise DesignError(f"spectrum must be one of {list(SPECTRA)}; got {spectrum!r}")
        shape = shaping_filter_gain(omega) if spectrum == "eq22" else np.ones_like(omega)
        return shape, False
    shape = np.asarray(given(omega) if callable(given) else given, dtype=float)
    if shape.shape != omega.shape:
        raise DesignError(
            f"{name}_amplitude must give one amplitude per line ({omega.size}); got shape "
            f"{shape.shape}"
        )
    if not np.all(np.isfinite(shape)) or np.any(shape <= 0):
        raise DesignError(f"{name}_amplitude must be positive and finite; got {shape}")
    return shape, True


def _harmonics(
    period: float,
    lines: int | None,
    band: tuple[float, float] | None,
    target_k: ArrayLike | None,
    disturbance_k: ArrayLike | None,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The disturbance's and the target's harmonics: given, or interleaved over the band."""
    if (target_k is None) != (disturbance_k is None):
        raise DesignError("give both target_k and disturbance_k, or neither (then lines, band)")
    if target_k is None:
        n = 12 if lines is None else lines
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise DesignError(f"lines must be a whole number >= 1; got {lines!r}")
        return interleaved_lines(period, int(n), DEFAULT_BAND if band is None else band)
    if lines is not None or band is not None:
        raise DesignError("give either target_k and disturbance_k, or lines and band; not both")
    out = []
    for name, k in (("disturbance_k", disturbance_k), ("target_k", target_k)):
        arr = np.asarray(k, dtype=float)
        ok = arr.ndim == 1 and arr.size > 0 and np.all(np.isfinite(arr))
        if not ok or np.any(arr != np.round(arr)) or np.any(arr < 1):
            raise DesignError(f"{name} must be positive whole harmonics; got {k!r}")
        if np.unique(arr).size != arr.size:
            raise DesignError(f"{name} names a harmonic twice; got {arr.astype(int).tolist()}")
        out.append(np.sort(arr.astype(np.int64)))
    shared = np.intersect1d(*out)
    if shared.size:
        raise DesignError(
            f"overlapping lines: target_k and disturbance_k share k={shared.tolist()}; FC "
            "(Eq. 3) separates the two loops only on lines of their own"
        )
    return out[0], out[1]


def _phases(
    k: NDArray[np.int64], amplitude: NDArray, phases: str, rng: np.random.Generator, **search: int
) -> NDArray[np.float64]:
    if phases == "zero":
        return np.zeros(k.size)
    if phases == "schroeder":
        return schroeder_phases(amplitude)
    if phases == "random":
        return rng.uniform(0.0, 2.0 * np.pi, size=k.size)
    return low_crest_phases(k, amplitude, rng, **search)


def design_forcing(
    period: float = 81.92,
    dt: float = 0.01,
    *,
    lines: int | None = None,
    band: tuple[float, float] | None = None,
    target_k: ArrayLike | None = None,
    disturbance_k: ArrayLike | None = None,
    spectrum: str = "eq22",
    target_amplitude: ArrayLike | Callable[[NDArray], ArrayLike] | None = None,
    disturbance_amplitude: ArrayLike | Callable[[NDArray], ArrayLike] | None = None,
    target_rms: float | None = None,
    disturbance_rms: float | None = None,
    inverse_plant: bool = True,
    Kc: float = KC_DEFAULT,
    phases: str = "low-crest",
    seed: int = 0,
    starts: int = 16,
    iterations: int = 100,
    arx_rate: float | str | None = None,
    recipe: IdentificationSettings | None = None,
    measurement_time: float | None = None,
) -> ForcingDesign:
    """Design a target and a disturbance for the multiloop task (Sec. III.C, Table 2).

    Lines: ``target_k`` and ``disturbance_k`` as given, or ``lines`` of each interleaved
    over ``band`` (:func:`interleaved_lines`; 12 over the paper's 0.38-16.34 rad/s by
    default). Amplitudes: the shape ``spectrum`` (``"eq22"``: ``|Hf(j omega)|`` of Eq. (22);
    ``"flat"``) or a given spectrum (``*_amplitude``: one value per line or a function of
    ``omega`` [rad/s]); the disturbance's times ``1 / |Hc| = omega^2 / Kc`` with
    ``inverse_plant`` (Sec. V.A: ``Hc fd`` then has the given shape); each scaled to its RMS
    value ``sqrt(sum A^2 / 2)`` (Table 2's 0.0648 rad and 0.0958 by default for a named
    spectrum; a given spectrum is kept as given unless an RMS is given). Phases:
    ``"low-crest"`` (:func:`low_crest_phases`, seeded by ``seed``), ``"schroeder"``,
    ``"zero"`` (the paper's) or ``"random"`` (seeded).

    Parameters
    ----------
    period : float
        Measurement period ``T_m`` [s] (81.92 s in the paper); a whole number of samples.
    dt : float
        Sample time of the task [s].
    lines : int, optional
        Lines of each forcing function (12 by default) when the harmonics are not given.
    band : (float, float), optional
        Lowest and highest line frequency [rad/s] (:data:`DEFAULT_BAND` by default).
    target_k, disturbance_k : array_like of int, optional
        The lines as harmonics of ``2 pi / period``; both or neither.
    spectrum : {"eq22", "flat"}
        The amplitude shape where none is given.
    target_amplitude, disturbance_amplitude : array_like or callable, optional
        A given amplitude spectrum [signal unit] on the lines (ascending frequency).
    target_rms, disturbance_rms : float, optional
        RMS values of ``ft`` [rad] and ``fd`` [control unit] (> 0).
    inverse_plant : bool
        Prefilter the disturbance with ``1 / |Hc(j omega)|``, ``Hc = Kc / s^2``.
    Kc : float
        Plant gain [rad/s^2 per control unit] (4 in the paper).
    phases : {"low-crest", "schroeder", "zero", "random"}
        How the phases are chosen.
    seed : int
        Seed of the phase search or the random phases (same seed, same design).
    starts, iterations : int
        Starts and clipping iterations of the low-crest search.
    arx_rate : float or {"auto", "recorded"}, optional
        ARX working rate [Hz] the inputs must lie below (Nyquist ``pi arx_rate``); by
        default the recipe's (``"auto"``: :func:`identification.preprocessing.auto_rate`).
    recipe : IdentificationSettings, optional
        The identification recipe whose rate rule applies (the default recipe by default).
    measurement_time : float, optional
        Length of the measurement window [s] for the rate rule (one period by default); a
        whole number of periods.

    Returns
    -------
    ForcingDesign
        The two multisines, their crest factors, the ARX rate and the inputs.

    Raises
    ------
    DesignError
        For overlapping lines, an input at or above the ARX Nyquist frequency (or that of
        ``dt``), a period that is not a whole number of samples, too many lines for the
        band, or any other input that cannot be used (named in the message).
    """
    inputs = {k: ("a function of omega" if callable(v) else v) for k, v in locals().items()}
    inputs["recipe"] = None if recipe is None else recipe.name
    period, dt, Kc = (_positive(n, v) for n, v in (("period", period), ("dt", dt), ("Kc", Kc)))
    _check_period(period, dt)
    if phases not in PHASES:
        raise DesignError(f"phases must be one of {list(PHASES)}; got {phases!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise DesignError(f"seed must be a whole number >= 0; got {seed!r}")
    k_d, k_t = _harmonics(period, lines, band, target_k, disturbance_k)
    omega0 = 2.0 * np.pi / period
    tm = period if measurement_time is None else _positive("measurement_time", measurement_time)
    if abs(tm / period - round(tm / period)) > 1e-6:
        raise DesignError(
            f"measurement_time {tm:g} s is not a whole number of periods ({period:g} s)"
        )
    top = float(max(k_d.max(), k_t.max()) * omega0)
    rate = _arx_rate(arx_rate, recipe, dt, top, round(tm / dt))
    # The lines' checks before the phase search (whose grid grows with the highest line).
    _check_pair(*(Multisine(k, np.ones(k.size), period=period) for k in (k_t, k_d)), dt, rate)
    rng = np.random.default_rng(seed)
    made = []
    for name, k, given, rms, default_rms in (
        ("target", k_t, target_amplitude, target_rms, PAPER_TARGET_RMS),
        ("disturbance", k_d, disturbance_amplitude, disturbance_rms, PAPER_DISTURBANCE_RMS),
    ):
        omega = k * omega0
        amplitude, was_given = _shape(name, spectrum, given, omega)
        if name == "disturbance" and inverse_plant:
            amplitude = amplitude * omega**2 / abs(Kc)
        if rms is not None or not was_given:
            wanted = default_rms if rms is None else _positive(f"{name}_rms", rms)
            amplitude = amplitude * (wanted / np.sqrt(np.sum(amplitude**2) / 2.0))
        phase = _phases(k, amplitude, phases, rng, starts=starts, iterations=iterations)
        made.append(Multisine(k, amplitude, phase, period))
    target, disturbance = made
    _check_pair(target, disturbance, dt, rate)
    return ForcingDesign(
        target,
        disturbance,
        dt,
        rate,
        Kc,
        crest_factor(target),
        crest_factor(disturbance),
        to_jsonable(inputs),
    )


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise DesignError(f"{name} must be a number; got {value!r}")
    if not np.isfinite(value) or value <= 0:
        raise DesignError(f"{name} must be positive and finite; got {value}")
    return float(value)
