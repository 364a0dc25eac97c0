"""Preprocessing of recorded episodes for the polynomial models: band, resampling, averaging.

* :func:`input_omega` -- the input frequencies of an episode's forcing functions;
* :func:`resample_episode`, :func:`resample_signals` -- the anti-aliasing filter and
  resampling of Sec. IV.D of the seed paper;
* :func:`prepare_episode` -- the steps that :func:`~identification.arx.arx_identify` and
  :func:`~identification.pem.pem_identify` share before the fit: time-domain averaging
  (Sec. III.D), resampling and the frequencies at which the FRFs are given.

Nothing here assumes the paper's experiment: the input band is read from the episode's
forcing-function definitions or given by the caller (for the paper's data,
:data:`identification.paper.PAPER_MAX_INPUT_OMEGA` and
:data:`identification.paper.RECOMMENDED_RATE`).
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.checks import SignalError
from identification.decimation import decimate_fir, resample_poly_taps
from identification.episode import Episode
from identification.errors import InputError
from identification.fourier_errors import FourierIdentificationError
from identification.input_lines import input_frequencies
from identification.lti import kaiser_lowpass

__all__ = [
    "PreparedEpisode",
    "anti_alias_filter",
    "auto_rate",
    "check_cutoff",
    "input_omega",
    "prepare_episode",
    "resample_episode",
    "resample_named",
    "resample_signals",
]


def input_omega(episode: Episode) -> NDArray[np.float64] | None:
    """The sorted input frequencies [rad/s] of the episode's forcing functions, if known.

    Parameters
    ----------
    episode : Episode
        Recorded runs; its ``target`` and ``disturbance`` multisine definitions (Table 2 of
        the seed paper for the paper's experiment) are read where present.

    Returns
    -------
    ndarray or None
        Both forcing functions' frequencies, sorted [rad/s]; ``None`` if the episode carries
        neither definition.
    """
    parts = [ms.omega for ms in (episode.target, episode.disturbance) if ms is not None]
    if not parts:
        return None
    return np.unique(np.concatenate(parts))


def _check_rate(rate: Any) -> float:
    if isinstance(rate, bool) or not isinstance(rate, (int, float, np.integer, np.floating)):
        raise TypeError(f"rate must be a number [Hz]; got {rate!r}")
    if not np.isfinite(rate) or rate <= 0:
        raise InputError(f"rate must be a positive sample rate [Hz]; got {rate}")
    return float(rate)


def auto_rate(
    fs: float, band: float, n_samples: int, *, nyquist_ratio: float, min_samples: int
) -> float:
    """The ARX working rate [Hz] of the recipe's rate rule: an integer decimation of ``fs``.

    The lowest rate ``fs / q`` (``q`` a whole number, so no interpolation is needed) that
    keeps (1) the new Nyquist frequency ``pi fs / q`` at least ``nyquist_ratio`` times the
    highest input frequency ``band``, and (2) at least ``min_samples`` samples in the record.
    (1) is the band rule of Sec. IV.D: low rates put the ARX model's noise band on the
    input band (Eq. 15) and cut its bias; (2) keeps the least-squares variance (``p / N``)
    and the fractional-delay error of a coarse delay grid in check on short records. If
    even ``q = 1`` breaks a rule the recorded rate is kept.

    For the seed paper's data (100 Hz, 8192 samples, inputs to 16.34 rad/s) the rule gives
    10 Hz, the paper's recommended rate (Sec. IV.D).

    Parameters
    ----------
    fs : float
        Recorded rate [Hz].
    band : float
        Highest input frequency [rad/s].
    n_samples : int
        Samples in the record at ``fs``.
    nyquist_ratio : float
        Least ratio of the new Nyquist frequency to ``band``.
    min_samples : int
        Least number of samples at the new rate.
    """
    q_band = math.floor(np.pi * fs / (nyquist_ratio * band) + 1e-9)
    q_len = n_samples // max(1, min_samples)
    q = max(1, min(q_band, q_len))
    return fs / q


def _input_band(episode: Episode, max_input_omega: float | None) -> float:
    """The highest input frequency [rad/s]: given, or read from the forcing functions."""
    if max_input_omega is not None:
        w = float(max_input_omega)
        if not np.isfinite(w) or w <= 0:
            raise InputError(
                f"max_input_omega must be a positive frequency [rad/s]; got {max_input_omega}"
            )
        return w
    w_in = input_omega(episode)
    if w_in is not None:
        return float(w_in.max())
    # No definitions (a CSV, a lab's file): the band from the lines recorded in ft and fd,
    # detected as the FC method detects them.
    try:
        lines = input_frequencies(episode.ft, episode.fd, episode.dt)
    except FourierIdentificationError as exc:
        raise InputError(
            "the episode carries no forcing-function definitions (target, disturbance) and "
            f"its recorded ft, fd give no input band ({exc}); give max_input_omega, the "
            "highest frequency of its forcing functions [rad/s]"
        ) from None
    return float(max(lines.omega_target.max(), lines.omega_disturbance.max()))


def resample_episode(
    episode: Episode,
    rate: float,
    *,
    max_input_omega: float | None = None,
    trim: bool = True,
    cutoff: float = 1.0,
) -> Episode:
    """Anti-aliasing filter and resampling of every signal to ``rate`` [Hz] (Sec. IV.D).

    ``scipy.signal.resample_poly`` with the rational factor ``up/down`` of the two rates:
    a linear-phase (Kaiser-window, beta 5) FIR low-pass applied with its delay compensated,
    i.e. zero phase, whose cutoff is the *new* Nyquist frequency, as Sec. IV.D asks
    ("higher than or equal to the Nyquist frequency of the resampled signal"). All signals
    pass the same filter, so the relations between ``e``, ``x`` and ``u`` (the FRFs) are
    unchanged; only the noise spectrum the ARX model sees changes (Eq. 15). For the paper's
    data :data:`identification.paper.RECOMMENDED_RATE` (10 Hz) is the rate to use.

    Parameters
    ----------
    episode : Episode
        Recorded runs.
    rate : float
        New sample rate [Hz]; ``dt_new = 1 / rate``.
    max_input_omega : float, optional
        Highest frequency that must stay below the new Nyquist frequency [rad/s]. By default
        the highest frequency of the episode's forcing functions: from their definitions
        where the episode carries them, else from the spectral lines of the recorded ``ft``
        and ``fd`` (detected as the FC method does,
        :func:`identification.input_lines.input_frequencies`); where neither works it must
        be given.
    trim : bool
        Drop the samples at both ends within the filter's half length (``10 * max(up, down)``
        input samples), where the filter's zero padding distorts the signals.
    cutoff : float
        Cutoff of the anti-aliasing filter as a multiple of the new Nyquist frequency (>= 1,
        Sec. IV.D: "higher than or equal to"); see :func:`resample_signals`.

    Raises
    ------
    InputError
        If the new Nyquist frequency ``pi * rate`` is below ``max_input_omega``, the rate is
        not a positive number or above the recorded rate (upsampling), or the input band is
        neither given nor in the episode.
    """
    if not isinstance(episode, Episode):
        raise TypeError(f"episode must be an Episode; got {type(episode).__name__}")
    if Fraction(_check_rate(rate) * episode.dt).limit_denominator(1000) == 1:
        _checked_band(episode, float(rate), max_input_omega)
        return episode
    sig, dt_new, first = resample_named(
        episode,
        rate,
        episode.signals(),
        max_input_omega=max_input_omega,
        trim=trim,
        cutoff=cutoff,
    )
    n_new = next(iter(sig.values())).shape[-1]
    t = episode.t[0] + dt_new * np.arange(first, first + n_new)
    meta = {
        **episode.metadata,
        "resampled_from_dt": episode.dt,
        "resampled_to_hz": rate,
        "anti_alias_cutoff": float(cutoff),
    }
    return dataclasses.replace(episode, t=t, dt=dt_new, metadata=meta, **sig)


def anti_alias_filter(up: int, down: int, cutoff: float) -> NDArray[np.float64] | None:
    """FIR taps for ``scipy.signal.resample_poly``, or ``None`` for its own default.

    ``cutoff = 1`` is scipy's default design (Kaiser window, beta 5, ``20 max(up, down) + 1``
    taps, its -6 dB point at the new Nyquist frequency); ``None`` is returned so the result is
    scipy's own taps. For ``cutoff > 1`` the same design with the -6 dB point at ``cutoff``
    times the new Nyquist frequency (capped at the old one): the resampled band keeps its full
    power up to its Nyquist frequency, at the price of aliasing the band between
    ``1`` and ``cutoff`` times Nyquist into its top ``2 - cutoff .. 1``.

    Why it matters (measured on lab-style trials, 60 Hz, integrator and double-integrator
    plants): with ``cutoff = 1`` the filter's transition band empties the top of the
    new band; ARX's noise model ``1/A`` must then whiten a residual with a spectral hole, the
    least squares puts roots of ``A`` outside the unit circle, and every model of 8 trials
    was unstable at 10 and 20 Hz; with ``cutoff = 1.5``: 8 of 8 stable at 20 Hz, 7-8 of 8
    at 10 Hz, and with ``cutoff = 2``: 8 of 8 at both.

    Parameters
    ----------
    up, down : int
        The resampling factors (in lowest terms).
    cutoff : float
        Multiple of the new Nyquist frequency (>= 1).
    """
    if cutoff == 1.0:
        return None
    max_rate = max(up, down)
    half_len = 10 * max_rate
    f_c = min(cutoff / down, 1.0 / up)  # relative to the Nyquist frequency of the up-sampled rate
    if f_c >= 1.0:
        taps = np.zeros(2 * half_len + 1)
        taps[half_len] = 1.0
        return taps
    return kaiser_lowpass(2 * half_len + 1, f_c, 5.0)  # scipy's firwin, bit for bit


def check_cutoff(cutoff: Any) -> float:
    """The anti-aliasing cutoff [multiple of the new Nyquist frequency], checked (>= 1)."""
    if isinstance(cutoff, bool) or not isinstance(cutoff, (int, float, np.integer, np.floating)):
        raise TypeError(f"cutoff must be a number (a multiple of the new Nyquist); got {cutoff!r}")
    if not np.isfinite(cutoff) or not 1.0 <= cutoff <= 4.0:
        raise InputError(
            f"anti-aliasing cutoff must be 1 to 4 times the new Nyquist frequency (Sec. IV.D: "
            f"at or above it); got {cutoff}"
        )
    return float(cutoff)


def _checked_band(episode: Episode, rate: float, max_input_omega: float | None) -> float:
    band = _input_band(episode, max_input_omega)
    nyquist = np.pi * rate
    if nyquist < band:
        raise InputError(
            f"resampling to {rate} Hz puts the Nyquist frequency at {nyquist:.2f} rad/s, below "
            f"the highest input frequency {band:.2f} rad/s; use a rate of at least "
            f"{band / np.pi:.2f} Hz"
        )
    return band


def resample_named(
    episode: Episode,
    rate: float,
    signals: dict[str, NDArray[np.float64]],
    *,
    max_input_omega: float | None = None,
    trim: bool = True,
    cutoff: float = 1.0,
) -> tuple[dict[str, NDArray[np.float64]], float, int]:
    """:func:`resample_episode`'s checks, then :func:`resample_signals` of ``signals`` only.

    For callers that need a few of the episode's signals at the new rate (the ARX step
    resamples ``u``, ``e``, ``x``; the forcing functions are not needed there).

    Parameters
    ----------
    episode : Episode
        The record the signals belong to (its rate, input band and forcing functions).
    rate : float
        New sample rate [Hz].
    signals : dict of str to ndarray
        The signals to resample, ``(..., samples)`` at ``episode.dt``.
    max_input_omega, trim, cutoff
        As for :func:`resample_episode`.

    Returns
    -------
    signals, dt_new, first
        As :func:`resample_signals`.
    """
    if not isinstance(episode, Episode):
        raise TypeError(f"episode must be an Episode; got {type(episode).__name__}")
    rate = _check_rate(rate)
    _checked_band(episode, rate, max_input_omega)
    if rate * episode.dt > 1 + 1e-12:
        raise InputError(
            f"resampling to {rate:g} Hz is above the recorded rate {1 / episode.dt:g} Hz; "
            "upsampling adds no information and only moves the ARX model's noise band, so it "
            "is refused: use a rate at or below the recorded one"
        )
    return resample_signals(signals, episode.dt, rate, trim=trim, cutoff=cutoff)


def resample_signals(
    signals: dict[str, NDArray[np.float64]],
    dt: float,
    rate: float,
    *,
    trim: bool = True,
    cutoff: float = 1.0,
) -> tuple[dict[str, NDArray[np.float64]], float, int]:
    """The resampling of :func:`resample_episode` for a dict of ``(..., samples)`` arrays.

    No checks of the rate against the input frequencies (the caller does them). The
    anti-aliasing filter is :func:`anti_alias_filter` for ``cutoff``.

    Parameters
    ----------
    signals : dict of str to ndarray, each of shape (..., samples)
        Signals sampled at ``dt`` (``u`` [control unit], ``e``, ``x`` [rad], ...).
    dt : float
        Their sample time [s].
    rate : float
        New sample rate [Hz].
    trim : bool
        Drop the filter's transient at both ends (see :func:`resample_episode`).
    cutoff : float
        Anti-aliasing cutoff, a multiple (>= 1) of the new Nyquist frequency.

    Returns
    -------
    signals : dict of str to ndarray
        The resampled signals.
    dt_new : float
        The new sample time [s].
    first : int
        Index (at the new rate) of the first sample kept after trimming.

    Raises
    ------
    SignalError
        If fewer than two samples remain.
    """
    ratio = Fraction(float(rate) * dt).limit_denominator(1000)
    up, down = ratio.numerator, ratio.denominator
    dt_new = dt * down / up
    taps = anti_alias_filter(up, down, check_cutoff(cutoff))
    window: Any = ("kaiser", 5.0) if taps is None else taps
    if up == down == 1:
        sig = {k: np.array(v, dtype=float) for k, v in signals.items()}  # as resample_poly
    elif up == 1:
        # Integer decimation (every rate rule's choice): the same filter by one compiled
        # loop, equal to resample_poly's to rounding, ~4x faster over many runs.
        h = resample_poly_taps(up, down, window)
        sig = {k: decimate_fir(v, h, down) for k, v in signals.items()}
    else:
        sig = {k: _resample_poly(v, up, down, window) for k, v in signals.items()}
    n_new = next(iter(sig.values())).shape[-1]
    cut = math.ceil(10 * max(up, down) / down) if trim else 0
    if n_new - 2 * cut < 2:
        raise SignalError(
            f"resampling to {rate} Hz leaves {n_new - 2 * cut} samples; the record is too short"
        )
    sl = slice(cut, n_new - cut)
    return {k: v[..., sl] for k, v in sig.items()}, dt_new, cut


def _resample_poly(v: NDArray[np.float64], up: int, down: int, window: Any) -> NDArray[np.float64]:
    """``scipy.signal.resample_poly`` along the last axis, in ``v``'s memory order."""
    import scipy.signal  # here: its import costs 0.6 s, and a study never resamples by it

    if v.ndim == 2 and v.flags.f_contiguous and not v.flags.c_contiguous:
        # Time-major memory (as simulations record it): filter along the contiguous axis.
        return scipy.signal.resample_poly(v.T, up, down, axis=0, window=window).T
    return scipy.signal.resample_poly(v, up, down, axis=-1, window=window)


class PreparedEpisode(NamedTuple):
    """An episode ready for a polynomial-model fit (:func:`prepare_episode`).

    Attributes
    ----------
    episode : Episode
        The runs after averaging and resampling.
    omega : ndarray, shape (nf,)
        Frequencies of the FRFs [rad/s], ascending, below the Nyquist frequency.
    settings : dict
        What was done (``dt_original``, ``averaged_runs``, ``resample_to``, ``dt``, the
        ``x'`` convention), for the estimate's ``settings``.
    """

    episode: Episode
    omega: NDArray[np.float64]
    settings: dict[str, Any]


def _frf_omega(episode: Episode, omega: ArrayLike | None) -> NDArray[np.float64]:
    """The FRF frequencies [rad/s]: given (sorted), the inputs', or a log grid."""
    if omega is None:
        w = input_omega(episode)
        if w is None:
            # No definitions (a CSV, a lab's file): the input frequencies detected in ft and
            # fd, as FC finds them, so both methods answer at the same frequencies for every
            # file format; a grid only on request (omega=...).
            try:
                w = input_frequencies(episode.ft, episode.fd, episode.dt).omega
            except FourierIdentificationError as exc:
                raise InputError(
                    f"the episode carries no forcing-function definitions and its ft, fd give "
                    f"no input frequencies ({exc}); give omega=... [rad/s] for a grid"
                ) from None
    else:
        w = np.asarray(omega, dtype=float)
        if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise InputError(f"omega must be a 1-D array of positive frequencies [rad/s]; got {w}")
        w = np.sort(w)
    nyq = np.pi / episode.dt
    if w.max() > nyq:
        raise InputError(
            f"omega reaches {w.max():.3g} rad/s, above the Nyquist frequency {nyq:.3g} rad/s "
            f"of the data (dt = {episode.dt} s)"
        )
    return w


def prepare_episode(
    episode: Episode,
    average: bool = False,
    resample_to: float | None = None,
    max_input_omega: float | None = None,
    omega: ArrayLike | None = None,
) -> PreparedEpisode:
    """Average, resample and choose the FRF frequencies, as the ARX and PEM entries do.

    Parameters
    ----------
    episode : Episode
        Recorded runs of one condition.
    average : bool
        Average the runs in the time domain first (Sec. III.D): one run remains.
    resample_to : float, optional
        New sample rate [Hz] (:func:`resample_episode`, Sec. IV.D); ``None`` keeps the rate.
    max_input_omega : float, optional
        Highest input frequency [rad/s] for the resampling check, for an episode that does not
        carry its forcing functions.
    omega : array_like, optional
        FRF frequencies [rad/s]; by default the episode's input frequencies (both forcing
        functions, sorted): from its definitions, else detected in ``ft`` and ``fd``.

    Raises
    ------
    InputError
        For frequencies that are not positive or lie above the Nyquist frequency, or a
        resampling that :func:`resample_episode` refuses.
    """
    if not isinstance(episode, Episode):
        raise TypeError(f"episode must be an Episode; got {type(episode).__name__}")
    settings: dict[str, Any] = {"dt_original": episode.dt}
    if average:
        settings["averaged_runs"] = episode.n_runs
        episode = episode.average()
    # The frequencies from the record as given (a whole number of periods at its rate; the
    # resampled record is trimmed at both ends, so its lines would leak).
    w = _frf_omega(episode, omega)
    if resample_to is not None:
        episode = resample_episode(episode, resample_to, max_input_omega=max_input_omega)
        w = _frf_omega(episode, w)
    settings["resample_to"] = None if resample_to is None else float(resample_to)
    settings["dt"] = episode.dt
    settings["x_input"] = "x' = -x, so Bx/A is Hpx of Eq. (1) with its sign"
    return PreparedEpisode(episode, w, settings)
