r"""Validation measures of the seed paper's Appendix (Eqs. A1-A3).

* :func:`rmse`, :func:`wmse`, :func:`smv` and :func:`frf_statistics` -- the statistics of
  Eq. (A1) on the input frequencies;
* :func:`coherence` and :func:`forcing_coherences` -- the ordinary coherences of Eq. (A2),
  from spectra averaged over runs; :func:`coherence_from_spectra` -- the same from spectra
  a caller has accumulated itself (chunk by chunk, say);
* :func:`vaf` -- the variance accounted for of Eq. (A3);
* :func:`to_frd` -- a response as a python-control ``FrequencyResponseData``.

The crossover frequency and phase margin of Sec. V.B.5 (:func:`crossover`,
:func:`crossover_of`, :func:`open_loop`, :class:`Crossover`, :class:`NoCrossoverWarning`) are
in :mod:`identification.margins`, and importable from here too.

The error in Eq. (A1)
---------------------
The paper writes ``e_i`` without defining it. Here it is the modulus of the **complex** error
at input frequency ``omega_i``,

.. math:: e_i = |\hat H(j\omega_i) - H(j\omega_i)|,

which counts magnitude and phase errors alike (a magnitude-only error would call an estimate
with a 90 deg phase error perfect). ``sigma_i`` is the standard deviation of the estimate's
magnitude ``|H^(j omega_i)|`` (the ``std_mag_*`` of
:class:`~identification.frf.FrequencyResponseEstimate`: Eqs. (5), (7) for the Fourier
coefficient method, Eq. (16) for ARX). Both are used consistently by all three statistics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.checks import as_signal, check_dt, check_same_shape
from identification.errors import InputError
from identification.frf import as_omega, as_response
from identification.jsonio import to_jsonable
from identification.margins import (
    Crossover,
    NoCrossoverWarning,
    crossover,
    crossover_of,
    open_loop,
)

if TYPE_CHECKING:
    from identification.episode import Episode

__all__ = [
    "Crossover",
    "FrfStatistics",
    "NoCrossoverWarning",
    "coherence",
    "coherence_from_spectra",
    "crossover",
    "crossover_of",
    "forcing_coherences",
    "frf_statistics",
    "open_loop",
    "rmse",
    "smv",
    "to_frd",
    "vaf",
    "wmse",
]


# ----------------------------------------------------------------------------- input checks
def _positive_std(name: str, value: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        raise InputError(f"{name} must have at least one frequency; got a scalar")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InputError(f"{name} must be positive and finite at every frequency; got {arr}")
    return arr


def _broadcast(names: tuple[str, ...], *arrays: NDArray) -> tuple[NDArray, ...]:
    try:
        return tuple(np.broadcast_arrays(*arrays))
    except ValueError as exc:
        shapes = ", ".join(f"{n} {a.shape}" for n, a in zip(names, arrays, strict=True))
        raise InputError(f"shapes do not match (last axis = frequency): {shapes}") from exc


# ------------------------------------------------------------------------------ Eq. (A1)
def rmse(H_est: ArrayLike, H_true: ArrayLike) -> NDArray[np.float64] | float:
    r"""Root mean squared error of a frequency response on its frequencies, Eq. (A1).

    .. math:: \mathrm{RMSE} = \sqrt{\frac{1}{N}\sum_{i=1}^N e_i^2}, \qquad
              e_i = |\hat H(j\omega_i) - H(j\omega_i)|

    Parameters
    ----------
    H_est : array_like of complex, shape (..., N)
        Estimated response at the input frequencies (leading axes: runs).
    H_true : array_like of complex, broadcastable to ``H_est``
        True (analytic) response at the same frequencies.

    Returns
    -------
    float or ndarray, shape (...)
        RMSE in the unit of ``H``.
    """
    est, true = _broadcast(
        ("H_est", "H_true"), as_response("H_est", H_est), as_response("H_true", H_true)
    )
    out = np.sqrt(np.mean(np.abs(est - true) ** 2, axis=-1))
    return float(out) if out.ndim == 0 else out


def wmse(H_est: ArrayLike, H_true: ArrayLike, std_mag: ArrayLike) -> NDArray[np.float64] | float:
    r"""Weighted mean squared error, Eq. (A1): :math:`\frac{1}{N}\sum_i e_i^2/\sigma_i^2` [-].

    Parameters
    ----------
    H_est, H_true : array_like of complex, shape (..., N)
        Estimated and true responses (see :func:`rmse`).
    std_mag : array_like, broadcastable to ``H_est``
        Standard deviation ``sigma_i`` of the estimate's magnitude ``|H^|`` (unit of ``H``),
        positive.
    """
    est, true, std = _broadcast(
        ("H_est", "H_true", "std_mag"),
        as_response("H_est", H_est),
        as_response("H_true", H_true),
        _positive_std("std_mag", std_mag),
    )
    out = np.mean(np.abs(est - true) ** 2 / std**2, axis=-1)
    return float(out) if out.ndim == 0 else out


def smv(std_mag: ArrayLike) -> NDArray[np.float64] | float:
    r"""Summed mean variance, Eq. (A1): :math:`\frac{1}{N}\sum_i \sigma_i^2` [unit of H squared].

    Parameters
    ----------
    std_mag : array_like, shape (..., N)
        Standard deviation of ``|H^|`` at the input frequencies, positive.
    """
    std = _positive_std("std_mag", std_mag)
    out = np.mean(std**2, axis=-1)
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True, eq=False)
class FrfStatistics:
    """The three statistics of Eq. (A1) for one response (arrays over runs where given).

    Attributes
    ----------
    rmse : float or ndarray
        Root mean squared complex error [unit of H].
    wmse : float or ndarray or None
        Weighted mean squared error [-]; ``None`` without a standard deviation.
    smv : float or ndarray or None
        Summed mean variance [unit of H squared]; ``None`` without a standard deviation.
    """

    rmse: NDArray[np.float64] | float
    wmse: NDArray[np.float64] | float | None
    smv: NDArray[np.float64] | float | None

    def to_json_dict(self) -> dict[str, Any]:
        """Plain floats or lists (NaN and infinity as ``None``: strict JSON)."""
        return to_jsonable({"rmse": self.rmse, "wmse": self.wmse, "smv": self.smv})


def frf_statistics(
    H_est: ArrayLike, H_true: ArrayLike, std_mag: ArrayLike | None = None
) -> FrfStatistics:
    """RMSE, WMSE and SMV of Eq. (A1) at once (see :func:`rmse` for ``e_i``).

    Parameters
    ----------
    H_est, H_true : array_like of complex, shape (..., N)
        Estimated and true responses at the input frequencies (see :func:`rmse`).
    std_mag : array_like, optional
        Standard deviation of ``|H^|`` (see :func:`wmse`); without it WMSE and SMV are
        ``None``.
    """
    if std_mag is None:
        return FrfStatistics(rmse=rmse(H_est, H_true), wmse=None, smv=None)
    return FrfStatistics(
        rmse=rmse(H_est, H_true), wmse=wmse(H_est, H_true, std_mag), smv=smv(std_mag)
    )


# ------------------------------------------------------------------------------ Eq. (A2)
def _runs_signal(name: str, value: ArrayLike) -> NDArray[np.float64]:
    arr = as_signal(name, value, min_samples=2)
    if arr.ndim != 2:
        raise InputError(f"{name} must have shape (runs, samples); got {arr.shape}")
    if arr.shape[0] < 2:
        raise InputError(
            f"coherence over runs needs at least 2 runs (one run gives 1 identically); "
            f"{name} has {arr.shape[0]}"
        )
    return arr


def _dft_at(x: NDArray[np.float64], omega: NDArray[np.float64], dt: float) -> NDArray:
    """``X(omega) = sum_n x_n exp(-j omega n dt)`` for every run, shape (runs, len(omega))."""
    n = np.arange(x.shape[-1])
    return x @ np.exp(-1j * np.outer(n * dt, omega))


def coherence(f: ArrayLike, u: ArrayLike, omega: ArrayLike, dt: float) -> NDArray[np.float64]:
    r"""Ordinary coherence between a forcing function and the control signal, Eq. (A2).

    .. math:: \gamma^2_{fu}(\omega) = \frac{|S_{fu}(\omega)|^2}{S_{ff}(\omega) S_{uu}(\omega)}

    The spectra are averaged over runs, as in the paper: ``S_fu = mean_r F_r^* U_r``,
    ``S_ff = mean_r |F_r|^2``, ``S_uu = mean_r |U_r|^2``, with ``X_r(omega)`` the DFT of run
    ``r`` evaluated at ``omega`` (no leakage when ``omega`` is a multiple of
    ``2 pi / (samples dt)``, as the multisine frequencies of Table 2 are for a window of an
    integer number of periods). With ``f`` identical in every run (no random phase) and
    ``u = H f + noise``, the expectation is ``P_s / (P_s + P_n)`` plus an ``O(1/runs)`` bias
    ``(P_n / runs) / (P_s + P_n)``.

    Parameters
    ----------
    f : array_like, shape (runs, samples)
        Forcing function (``fd`` [control unit] or ``ft`` [rad]) of each run.
    u : array_like, shape (runs, samples)
        Control signal [control unit].
    omega : array_like, shape (m,)
        Frequencies [rad/s], positive and below the Nyquist frequency ``pi / dt``.
    dt : float
        Sample time [s].

    Returns
    -------
    ndarray, shape (m,)
        ``gamma^2`` in [0, 1].
    """
    arrays = {"f": _runs_signal("f", f), "u": _runs_signal("u", u)}
    check_same_shape(arrays)
    f_arr, u_arr = arrays["f"], arrays["u"]
    dt = check_dt(dt)
    om = as_omega(omega)
    if np.any(om >= np.pi / dt):
        raise InputError(f"omega must lie below the Nyquist frequency {np.pi / dt:.4g} rad/s")
    F, U = _dft_at(f_arr, om, dt), _dft_at(u_arr, om, dt)
    s_fu = np.mean(np.conj(F) * U, axis=0)
    s_ff = np.mean(np.abs(F) ** 2, axis=0)
    s_uu = np.mean(np.abs(U) ** 2, axis=0)
    if np.any(s_ff == 0) or np.any(s_uu == 0):
        raise InputError("f or u has no power at some of the requested frequencies")
    return coherence_from_spectra(s_fu, s_ff, s_uu)


def coherence_from_spectra(
    S_fu: ArrayLike, S_ff: ArrayLike, S_uu: ArrayLike, runs: int = 1
) -> NDArray[np.float64]:
    r"""Ordinary coherence of Eq. (A2) from spectra accumulated over runs.

    .. math:: \gamma^2_{fu} = rac{|S_{fu} / R|^2}{S_{ff}\, S_{uu} / R}

    For a caller that accumulates the spectra itself (chunk by chunk over many runs) and
    keeps only the sums. With ``F_r``, ``U_r`` the DFTs of the forcing function and the
    control signal of run ``r`` at the frequencies of interest (any common scaling: it
    cancels), the arguments are

    * ``S_fu = sum_r conj(F_r) U_r`` and ``S_uu = sum_r |U_r|^2``, summed over ``runs = R``
      runs (or their means, with ``runs = 1``);
    * ``S_ff`` the forcing function's power per run, ``(1/R) sum_r |F_r|^2`` -- simply
      ``|F|^2`` when the forcing function is the same in every run, as in the paper (no
      random phase).

    :func:`coherence` computes the spectra from the signals and calls this with their means.

    Parameters
    ----------
    S_fu : array_like of complex, shape (m,)
        Cross spectrum of the forcing function and the control signal, summed over the runs
        [forcing unit x control unit].
    S_ff : array_like, shape (m,)
        Power of the forcing function per run [forcing unit^2].
    S_uu : array_like, shape (m,)
        Power of the control signal, summed over the runs [control unit^2].
    runs : int
        Runs summed in ``S_fu`` and ``S_uu`` (1 for means).

    Returns
    -------
    ndarray, shape (m,)
        ``gamma^2`` in [0, 1]; NaN where ``S_ff`` or ``S_uu`` is zero (no forcing line, or no
        control power, there: Eq. (A2) is undefined).

    Examples
    --------
    >>> F = np.array([[1.0 + 1j], [1.0 + 1j]])  # the same forcing in two runs
    >>> U = np.array([[2.0 + 0j], [0.0 + 2j]])  # a response that changes phase between runs
    >>> S_fu, S_uu = (np.conj(F) * U).sum(axis=0), (np.abs(U) ** 2).sum(axis=0)
    >>> coherence_from_spectra(S_fu, np.abs(F[0]) ** 2, S_uu, runs=2)
    array([0.5])
    """
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise InputError(f"runs must be a positive integer; got {runs!r}")
    s_fu = np.asarray(S_fu, dtype=complex)
    s_ff = np.asarray(S_ff, dtype=float)
    s_uu = np.asarray(S_uu, dtype=float)
    s_fu, s_ff, s_uu = _broadcast(("S_fu", "S_ff", "S_uu"), s_fu, s_ff, s_uu)
    n = float(runs)
    with np.errstate(divide="ignore", invalid="ignore"):
        gamma2 = np.abs(s_fu / n) ** 2 / (s_ff * s_uu / n)
    return np.where((s_ff != 0) & (s_uu != 0), gamma2, np.nan)


def forcing_coherences(episode: Episode) -> dict[str, tuple[NDArray, NDArray]]:
    """Coherences ``gamma^2_{fd u}`` and ``gamma^2_{ft u}`` of Eq. (A2) of a multi-run episode.

    Parameters
    ----------
    episode : Episode
        At least two runs, with known ``disturbance`` and ``target`` multisines.

    Returns
    -------
    dict
        ``{"fd": (omega_fd, gamma2_fd), "ft": (omega_ft, gamma2_ft)}`` with ``omega`` [rad/s]
        the forcing function's own frequencies.
    """
    if episode.disturbance is None or episode.target is None:
        raise InputError(
            "the episode must carry its disturbance and target multisines (Episode.target, "
            "Episode.disturbance)"
        )
    out = {}
    for key, ms, sig in (
        ("fd", episode.disturbance, episode.fd),
        ("ft", episode.target, episode.ft),
    ):
        out[key] = (ms.omega, coherence(sig, episode.u, ms.omega, episode.dt))
    return out


# ------------------------------------------------------------------------------ Eq. (A3)
def vaf(u: ArrayLike, u_sim: ArrayLike) -> NDArray[np.float64] | float:
    r"""Variance accounted for, Eq. (A3), in percent.

    .. math:: \mathrm{VAF} = \left(1 - \frac{\sum_n |u_n - u_{sim,n}|^2}{\sum_n u_n^2}\right)
              \times 100\,\%

    Parameters
    ----------
    u : array_like, shape (..., samples)
        Measured signal (leading axes: runs).
    u_sim : array_like, broadcastable to ``u``
        Simulated (model) signal.

    Returns
    -------
    float or ndarray
        VAF [%]; 100 for a perfect model, may be negative for a poor one.
    """
    u_arr = np.asarray(u, dtype=float)
    s_arr = np.asarray(u_sim, dtype=float)
    if u_arr.ndim == 0:
        raise InputError("u must have at least one sample")
    if not (np.all(np.isfinite(u_arr)) and np.all(np.isfinite(s_arr))):
        raise InputError("u and u_sim must be finite")
    u_arr, s_arr = _broadcast(("u", "u_sim"), u_arr, s_arr)
    power = np.sum(u_arr**2, axis=-1)
    if np.any(power == 0):
        raise InputError("u is identically zero; the VAF is undefined")
    out = 100.0 * (1.0 - np.sum((u_arr - s_arr) ** 2, axis=-1) / power)
    return float(out) if out.ndim == 0 else out


# ------------------------------------------------------------------------- python-control
def to_frd(omega: ArrayLike, H: ArrayLike, name: str | None = None, *, smooth: bool = False) -> Any:
    """A single response as ``control.FrequencyResponseData``.

    The one conversion: :meth:`FrequencyResponseEstimate.to_frd
    <identification.frf.FrequencyResponseEstimate.to_frd>` calls it.

    Parameters
    ----------
    omega : array_like, shape (N,)
        Frequencies [rad/s], positive.
    H : array_like of complex, shape (N,)
        The response (one run: pick one with ``estimate.run(i)``).
    name : str, optional
        The system's name.
    smooth : bool
        Let python-control build a spline, which its ``stability_margins`` needs for FRD
        systems.
    """
    import control

    h = as_response("H", H)
    if h.ndim != 1:
        raise InputError(
            f"to_frd takes one response of shape (N,); got {h.shape} (pick a run: estimate.run(i))"
        )
    om = as_omega(omega, h.size)
    return control.FrequencyResponseData(h, om, smooth=smooth, name=name)
