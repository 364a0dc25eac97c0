"""Crest factor of a multisine and phases that keep it low (Sec. III.C).

A forcing function with a low crest factor ``max |f| / rms(f)`` puts the most power into
the loop for a given peak: the display's and the control's range limit the peak, the
identification's SNR (Eqs. (8)-(10) of Nieuwenhuizen et al. (2008)) grows with the power.
The paper uses zero phases ("no random phase", Sec. V.A); :func:`low_crest_phases` chooses
phases for the same lines and amplitudes with a lower crest factor. Used by
:mod:`identification.design`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.errors import InputError
from identification.multisine import Multisine

__all__ = ["CrestFactorError", "crest_factor", "low_crest_phases", "schroeder_phases"]

#: Grid points per period of the highest line on which crest factors are stated. The peak on
#: a grid of spacing ``h`` misses the true peak by at most ``M (pi k_max h / T)^2 / 2``
#: (Bernstein's inequality on the second derivative): 7.5e-5 of it with 256 points.
_FINE = 256
#: Points per period of the highest line in the phase search (cheap; the result is restated
#: on the fine grid).
_COARSE = 16


class CrestFactorError(InputError):
    """A multisine whose crest factor is undefined (all amplitudes zero)."""


def _grid_size(k_max: int, per_line: int) -> int:
    """A power of two of at least ``per_line`` points per period of harmonic ``k_max``."""
    return int(2 ** math.ceil(math.log2(max(8, per_line * k_max))))


def _synthesise(k: NDArray[np.int64], amplitude: NDArray, phase: NDArray, n: int) -> NDArray:
    """``sum A sin(2 pi k j / n + phi)`` at ``j = 0..n-1`` (one period), batched over phases.

    ``A sin(theta + phi)`` is the DFT line ``n A / 2 exp(i (phi - pi/2))`` at ``k``.
    """
    spectrum = np.zeros((*phase.shape[:-1], n // 2 + 1), dtype=complex)
    spectrum[..., k] = 0.5 * n * amplitude * np.exp(1j * (phase - 0.5 * np.pi))
    return np.fft.irfft(spectrum, n)


def crest_factor(ms: Multisine, points_per_line: int = _FINE) -> float:
    """Crest factor ``max |f(t)| / rms(f)`` of a multisine over one period [-].

    The peak is taken on a uniform grid of at least ``points_per_line`` points per period of
    the highest line (256 by default: the grid's peak is within 7.5e-5 of the true one);
    ``rms = sqrt(sum A^2 / 2)``.

    Parameters
    ----------
    ms : Multisine
        The forcing function.
    points_per_line : int
        Grid density (points per period of the highest harmonic).

    Raises
    ------
    DesignError
        For a silent multisine (all amplitudes zero), whose crest factor is undefined.
    """
    rms = ms.rms()
    if rms == 0:
        raise CrestFactorError("crest factor of a multisine with all amplitudes zero is undefined")
    n = _grid_size(int(ms.k.max()), points_per_line)
    x = _synthesise(ms.k, ms.amplitude, ms.phase, n)
    return float(np.abs(x).max() / rms)


def schroeder_phases(amplitude: ArrayLike) -> NDArray[np.float64]:
    """Schroeder's low-peak phases for a multisine of the given amplitudes [rad].

    ``phi_j = -2 pi sum_{l<j} (j - l) p_l`` with ``p_l = A_l^2 / sum A^2`` the power share
    of line ``l`` (Schroeder, IEEE Trans. Inf. Theory 16, 1970, Eq. (11)), for lines in the
    order given (ascending frequency).

    Parameters
    ----------
    amplitude : array_like, shape (m,)
        Amplitudes of the lines [signal unit].
    """
    a = np.asarray(amplitude, dtype=float)
    p = a**2 / np.sum(a**2)
    j = np.arange(a.size)
    lag = np.clip(j[:, None] - j[None, :], 0, None)  # (j - l) for l < j, else 0
    return np.mod(-2.0 * np.pi * (lag @ p), 2.0 * np.pi)


def low_crest_phases(
    k: ArrayLike,
    amplitude: ArrayLike,
    rng: np.random.Generator,
    *,
    starts: int = 16,
    iterations: int = 100,
    clip: float = 0.9,
) -> NDArray[np.float64]:
    """Phases [rad] that give a low crest factor, by clipping iterations from several starts.

    Each start (Schroeder's phases, zero phases, and ``starts - 2`` uniform random sets from
    ``rng``) is improved by the time-frequency swapping of Van der Ouderaa, Schoukens and
    Renneboog (IEEE Trans. Instrum. Meas. 37, 1988): clip the signal of one period at
    ``clip`` times its peak, take the phases of the clipped signal's DFT at the lines, keep
    the amplitudes, repeat. The best phases seen (lowest peak on a grid of 16 points per
    period of the highest line) are returned; the same ``rng`` state gives the same phases.

    Parameters
    ----------
    k : array_like of int, shape (m,)
        Harmonics of the lines.
    amplitude : array_like, shape (m,)
        Their amplitudes [signal unit].
    rng : numpy.random.Generator
        Source of the random starts.
    starts : int
        Number of starts (>= 1).
    iterations : int
        Clipping iterations per start (>= 0).
    clip : float
        Clip level as a fraction of the current peak, in (0, 1).
    """
    k = np.asarray(k, dtype=np.int64)
    a = np.asarray(amplitude, dtype=float)
    n = _grid_size(int(k.max()), _COARSE)
    fixed = np.vstack([schroeder_phases(a), np.zeros(a.size)])[: max(1, starts)]
    drawn = rng.uniform(0.0, 2.0 * np.pi, size=(max(0, starts - 2), a.size))
    phase = np.vstack([fixed, drawn])
    x = _synthesise(k, a, phase, n)
    best_peak = np.abs(x).max(axis=-1)
    best = phase.copy()
    for _ in range(iterations):
        level = clip * np.abs(x).max(axis=-1, keepdims=True)
        phase = np.angle(np.fft.rfft(np.clip(x, -level, level), n)[..., k]) + 0.5 * np.pi
        x = _synthesise(k, a, phase, n)
        peak = np.abs(x).max(axis=-1)
        better = peak < best_peak
        best_peak = np.where(better, peak, best_peak)
        best[better] = phase[better]
    return np.mod(best[int(np.argmin(best_peak))], 2.0 * np.pi)
