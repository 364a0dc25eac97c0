r"""Multiloop identification with Fourier coefficients (FC), seed paper Sec. III.

The FC method estimates the pilot's error response ``Hpe`` and state response ``Hpx`` at the
input frequencies of two multisine forcing functions: the disturbance ``fd`` (frequencies
:math:`\nu_{1j}`) and the target ``ft`` (frequencies :math:`\nu_{2j}`).

Procedure
---------
1. **Input frequencies** (:func:`~identification.input_lines.input_frequencies`, module
   :mod:`identification.input_lines`). The DFT bins ``k`` of ``ft`` and ``fd`` over the
   measurement window, detected as the spectral lines of the run-averaged recorded forcing
   functions, or given explicitly (bins or :class:`~identification.multisine.Multisine`).
   The window must hold an integer number of forcing periods (no leakage, Sec. III.C/D) and
   the sampling must resolve the highest input frequency (Sec. III.D).
2. **Fourier coefficients** (:func:`fourier_coefficients`, here). DFT of ``ft``, ``fd``,
   ``e``, ``u``, ``x`` at the input bins, ``X_k = sum_n x_n exp(-2 pi j k n / N)`` (the
   convention of :func:`numpy.fft.rfft`: a sine of amplitude ``A`` on bin ``k`` has
   ``|X_k| = A N / 2``), and the power of ``u`` at the non-excited bins next to every input
   bin.
3. **Eqs. (1)-(3)** (:func:`fc_frequency_response`, here; the interpolation in
   :mod:`identification.fourier_interpolation`). At each disturbance frequency,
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
4. **Signal-to-noise ratios** (Eq. 10) and **bias and variance** (Eqs. 4-9 and 11), module
   :mod:`identification.fourier_uncertainty`.

:func:`fc_identify` runs the four steps on an :class:`~identification.episode.Episode`. The
names of the other modules are re-exported here, so ``from identification.fourier import
input_frequencies`` (or ``noise_expectations``, ...) works.

Exceptions
----------
Bad signals raise the toolkit's one :class:`~identification.checks.SignalError`; what only the
FC method refuses raises a :class:`~identification.fourier_errors.FourierIdentificationError`
subclass (:mod:`identification.fourier_errors`). Both are
:class:`~identification.errors.InputError` (and ``ValueError``).

References
----------
Seed paper, Sec. III, Eqs. (1)-(11).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.fft
from numpy.typing import ArrayLike, NDArray

from identification.checks import SignalError, as_signal, check_not_constant, check_same_shape
from identification.episode import Episode
from identification.fourier_errors import (
    ForcingFrequencyError,
    FourierIdentificationError,
    LeakageError,
    SamplingError,
    SingularEquationsError,
)
from identification.fourier_interpolation import (
    DEFAULT_INTERPOLATION,
    INTERPOLATIONS,
    Interpolation,
    check_interpolation,
    interpolate_coefficients,
    interpolation_weights,
)
from identification.fourier_uncertainty import (
    FCUncertainty,
    SignalToNoise,
    fc_uncertainty,
    noise_expectations,
    signal_to_noise,
)
from identification.frf import FrequencyResponseEstimate
from identification.input_lines import (
    DYNAMIC_RANGE_DB,
    MIN_CONTRAST_DB,
    InputFrequencies,
    forcing_bins,
    input_frequencies,
)
from identification.multisine import Multisine
from identification.pilot_model import KC_DEFAULT

__all__ = [
    "DEFAULT_INTERPOLATION",
    "DEFAULT_NEIGHBOURS",
    "DYNAMIC_RANGE_DB",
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

#: Non-excited DFT bins taken on each side of an input bin for the remnant power (Eq. 10).
DEFAULT_NEIGHBOURS = 2

# A singular 2x2 system: |det| below this times the sum of the magnitudes of its two products.
_SINGULAR_RTOL = 1e-10
# Runs per scipy.fft.rfft call: the complex work array (8 MB for 8192 samples) stays in cache;
# 1500-run chunks were 3x slower on a 2-core machine.
_RFFT_CHUNK = 128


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
        Implementation (same numbers to rounding): a real matrix product with the cosines
        and sines of the bins, the full real FFT, or the faster of the two for the number
        of bins.

    Returns
    -------
    ndarray of complex, shape (m,) or (runs, m)
        Unit of the signal (times samples): a sine of amplitude ``A`` on bin ``k`` gives
        ``|X_k| = A N / 2``.
    """
    x = as_signal("signal", signal)
    n = x.shape[-1]
    kk = np.asarray(k)
    if kk.ndim != 1 or not np.issubdtype(kk.dtype, np.integer):
        raise ForcingFrequencyError(f"k must be a 1-D array of integer bins; got {k!r}")
    if kk.size and (kk.min() < 0 or kk.max() > n // 2):
        raise ForcingFrequencyError(
            f"bins must lie in [0, N/2 = {n // 2}]; got {kk.min()}..{kk.max()}"
        )
    return _dft(x, kk, method)


def _dft(x: NDArray[np.float64], kk: NDArray[np.int64], method: str) -> NDArray[np.complex128]:
    """:func:`dft_coefficients` on checked input.

    Rows that are one row broadcast (stride 0, e.g. the forcing functions shared by every run
    of a simulation) are transformed once.
    """
    if x.ndim == 2 and x.shape[0] > 1 and x.strides[0] == 0:
        return np.repeat(_dft(x[:1], kk, method), x.shape[0], axis=0)
    n = x.shape[-1]
    if method == "auto":
        method = "matmul" if kk.size <= 2 * np.log2(n) else "rfft"
    if method == "matmul":
        bins = tuple(int(k) for k in kk)
        # tables up to 16 MB are cached (a study's: 3 MB), larger ones built for the call
        table = _twiddles if n * len(bins) <= 2**20 else _twiddles.__wrapped__
        y = x @ table(n, bins)
        return y[..., : kk.size] - 1j * y[..., kk.size :]
    if method == "rfft":
        if x.ndim == 1:
            return scipy.fft.rfft(x, workers=-1)[kk]
        out = np.empty((x.shape[0], kk.size), dtype=complex)
        for i in range(0, x.shape[0], _RFFT_CHUNK):
            out[i : i + _RFFT_CHUNK] = scipy.fft.rfft(x[i : i + _RFFT_CHUNK], workers=-1)[:, kk]
        return out
    raise FourierIdentificationError(f"method must be 'auto', 'matmul' or 'rfft'; got {method!r}")


@functools.lru_cache(maxsize=8)
def _twiddles(n: int, bins: tuple[int, ...]) -> NDArray[np.float64]:
    """The ``(n, 2 m)`` cosines and sines of ``bins``, read-only; cached: every chunk of a
    study transforms its runs at the same bins (12 ms to build for 8192 samples, 24 bins)."""
    # Exact twiddles: reduce k n modulo N in integers before scaling to an angle.
    angle = (2 * np.pi / n) * (
        np.outer(np.arange(n, dtype=np.int64), np.array(bins, dtype=np.int64)) % n
    )
    w = np.concatenate([np.cos(angle), np.sin(angle)], axis=1)
    w.flags.writeable = False
    return w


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
        name: as_signal(name, v)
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
        raise FourierIdentificationError(
            f"neighbours must be a positive integer; got {neighbours!r}"
        )
    if neighbours < 1:
        raise FourierIdentificationError(f"neighbours must be a positive integer; got {neighbours}")
    shape = check_same_shape(arrays)
    if shape[-1] != frequencies.n_samples:
        raise SignalError(
            f"signals have {shape[-1]} samples but the input frequencies were found for "
            f"{frequencies.n_samples}; they must match"
        )
    for name in ("e", "u", "x"):
        check_not_constant(name, arrays[name])
    k_all = frequencies.k
    nbins = _neighbour_bins(k_all, shape[-1], int(neighbours))
    union = np.unique(np.concatenate([k_all, *nbins]))
    if method not in ("auto", "matmul", "rfft"):
        raise FourierIdentificationError(
            f"method must be 'auto', 'matmul' or 'rfft'; got {method!r}"
        )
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


# ------------------------------------------------------------------------ Eqs. (1)-(3): solve
def _solve_rows(
    own: tuple[NDArray, NDArray, NDArray],
    other: tuple[NDArray, NDArray, NDArray],
) -> tuple[NDArray[np.complex128], NDArray[np.complex128], NDArray[np.bool_]]:
    """Solve ``[u_a; u_b] = [e_a, -x_a; e_b, -x_b] [Hpe; Hpx]`` (Eq. 2) by Eq. (3).

    Returns ``Hpe``, ``Hpx`` (NaN where singular) and the mask of singular points.
    """
    ua, ea, xa = own
    ub, eb, xb = other
    p1, p2 = eb * xa, ea * xb
    det = p1 - p2
    singular = np.abs(det) <= _SINGULAR_RTOL * (np.abs(p1) + np.abs(p2))
    safe = np.where(singular, 1.0, det)
    hpe = np.where(singular, np.nan, (ub * xa - ua * xb) / safe)
    hpx = np.where(singular, np.nan, (ea * ub - eb * ua) / safe)
    return hpe, hpx, singular


def _refuse_all_singular(singular: NDArray[np.bool_], omega: NDArray[np.float64]) -> None:
    """Raise :class:`SingularEquationsError` when no frequency of any run can be solved."""
    if not np.all(singular):
        return
    raise SingularEquationsError(
        f"the FC equations (Eq. 2) are singular at {np.round(omega, 4).tolist()} rad/s, "
        f"every input frequency{'' if singular.ndim == 1 else ' of every run'}: determinant "
        f"E2~ X1 - E1 X2~ ~ 0 (|det| <= {_SINGULAR_RTOL:g} times its terms); expected e and x "
        f"to respond independently to ft and fd"
    )


def fc_frequency_response(
    coefficients: FourierCoefficients, *, interpolation: Interpolation = DEFAULT_INTERPOLATION
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    r"""``Hpe`` and ``Hpx`` at all input frequencies by Eqs. (1)-(3).

    A frequency at which the equations are singular costs that frequency only: its ``Hpe``
    and ``Hpx`` are NaN (``fc_identify`` flags it ``"singular"``).

    At a disturbance frequency the own row is ``(U1, E1, X1) / Fd1`` and the other row the
    target row ``(U2, E2, X2) / Ft2`` interpolated onto it; at a target frequency the roles
    swap. Dividing each row by its forcing coefficient leaves Eq. (3) unchanged and makes the
    interpolated quantities the smooth closed-loop responses (module docstring).

    Parameters
    ----------
    coefficients : FourierCoefficients
        Coefficients of ``ft``, ``fd``, ``e``, ``u``, ``x`` at the input bins, from
        :func:`fourier_coefficients` (the ``U``, ``E``, ``X``, ``Ft``, ``Fd`` of Eqs. 1-3).
    interpolation : str
        One of :data:`INTERPOLATIONS`: how the other forcing function's rows are carried to
        each frequency (the tilde quantities of Eq. 2).

    Returns
    -------
    Hpe, Hpx : ndarray of complex, shape (nf,) or (runs, nf)
        On ``coefficients.frequencies.omega`` (ascending) [control unit / rad]; NaN where
        ``|E2~ X1 - E1 X2~|`` is at most 1e-10 of ``|E2~ X1| + |E1 X2~|`` (singular).

    Raises
    ------
    SingularEquationsError
        Where the equations are singular at every frequency (of every run).
    ForcingFrequencyError
        A forcing coefficient that is zero at one of its own input bins.
    """
    return _frequency_response(coefficients, interpolation)[:2]


def _frequency_response(
    coefficients: FourierCoefficients, interpolation: Interpolation
) -> tuple[NDArray[np.complex128], NDArray[np.complex128], NDArray[np.bool_]]:
    """:func:`fc_frequency_response` and the mask of its singular points."""
    check_interpolation(interpolation)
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
    hpe_d, hpx_d, sing_d = _solve_rows(rows["d"], t_on_d)
    hpe_t, hpx_t, sing_t = _solve_rows(rows["t"], d_on_t)
    shape = c.u.shape
    hpe = np.empty(shape, dtype=complex)
    hpx = np.empty(shape, dtype=complex)
    singular = np.empty(shape, dtype=bool)
    hpe[..., ~is_t], hpe[..., is_t] = hpe_d, hpe_t
    hpx[..., ~is_t], hpx[..., is_t] = hpx_d, hpx_t
    singular[..., ~is_t], singular[..., is_t] = sing_d, sing_t
    _refuse_all_singular(singular, omega)
    return hpe, hpx, singular


# ------------------------------------------------------------------------------ public entry
def _average_runs(episode: Episode) -> Episode:
    """The time-domain average of the runs (Sec. III.D), refused unless ``ft``, ``fd`` agree."""
    for name, spread in episode.forcing_mismatch().items():
        raise ForcingFrequencyError(
            f"average=True needs the same {name} in every run; the runs differ by up "
            f"to {spread:.3g}. Identify them separately (average=False)"
        )
    return episode.average()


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
    plant: Callable[[NDArray[np.float64]], NDArray[np.complex128]] | None = None,
    dynamic_range_db: float = DYNAMIC_RANGE_DB,
) -> FrequencyResponseEstimate:
    """Identify ``Hpe`` and ``Hpx`` with Fourier coefficients (Sec. III).

    A frequency at which Eq. (3) is singular costs that frequency only (NaN estimate, std
    and bias, flag ``"singular"``); points of low SNR are flagged ``"low_snr"`` and their
    phase spread is the bounded circular one, NaN below an SNR of 1
    (:func:`~identification.fourier_uncertainty.fc_uncertainty`, Eqs. 4-11).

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
    plant : callable, optional
        ``plant(omega) -> Hc(j omega)`` for another controlled element (e.g.
        :func:`identification.pilot_model.plant_frf`); replaces ``Kc / s^2`` in Eqs. (6), (7),
        (10). The estimates themselves (Eq. 3) do not depend on the plant.
    magnitude_variance : {"paper", "circular"}
        Reading of Eqs. (5), (7), see :func:`fc_uncertainty`.
    min_contrast_db, dynamic_range_db : float
        Line contrast above the floor and dynamic range below the strongest line for
        detecting the forcing frequencies [dB], see :func:`input_frequencies`.

    Returns
    -------
    FrequencyResponseEstimate
        ``method="fc"``, ``omega`` the 24 (or however many) input frequencies ascending,
        ``Hpe``, ``Hpx`` [control unit / rad], ``std_mag_*`` [control unit / rad],
        ``std_phase_*`` [deg], ``bias_*`` (Eqs. 4, 6), ``settings`` (with the detection's
        levels under ``"detection"``) and ``flags`` ``"singular"``, ``"low_snr"`` of the
        shape of ``Hpe``.

    Raises
    ------
    FourierIdentificationError
        Its subclasses for bad signals, forcing frequencies, leakage, sampling and equations
        singular at every frequency (see :func:`input_frequencies`,
        :func:`fc_frequency_response`).

    Examples
    --------
    >>> from agents.simulation import simulate_pilot_model  # doctest: +SKIP
    >>> est = fc_identify(simulate_pilot_model(10), average=True)  # doctest: +SKIP
    >>> est.omega.size  # doctest: +SKIP
    24
    """
    if not isinstance(episode, Episode):
        raise TypeError(f"episode must be an Episode; got {type(episode).__name__}")
    check_interpolation(interpolation)
    runs = episode.n_runs
    if average and episode.u.ndim == 2:
        episode = _average_runs(episode)
    freqs = input_frequencies(
        episode.ft,
        episode.fd,
        episode.dt,
        target_k=target_k,
        disturbance_k=disturbance_k,
        min_contrast_db=min_contrast_db,
        dynamic_range_db=dynamic_range_db,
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
    hpe, hpx, singular = _frequency_response(coefs, interpolation)
    hc = None if plant is None else plant(freqs.omega)
    snr = signal_to_noise(coefs, hpe, hpx, Kc=Kc, interpolation=interpolation, hc=hc)
    unc = fc_uncertainty(
        hpe, hpx, snr, Kc=Kc, epsilon=epsilon, magnitude_variance=magnitude_variance, hc=hc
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
        "dynamic_range_db": float(dynamic_range_db),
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
        flags={"singular": singular, "low_snr": unc.low_snr},
    )
