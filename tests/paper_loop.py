"""The seed paper's loop, solved in the frequency domain here, not by the project's simulator.

Test support (not a test module): ``from tests.paper_loop import paper_loop``.

Nieuwenhuizen et al. (2008), Fig. 1 with the values of Sec. V.A: the controlled element
``Hc = Kc / s^2`` (``Kc = 4``), the multichannel pilot model of Fig. 5 (Eqs. 19-20) with the
parameters of Table 1, the forcing functions of Table 2 (zero phases, ``Tm = 81.92 s``) and
the remnant of Eq. (21), Gaussian white noise through
``0.2 (3 s + 1) / ((1.5 s + 1)(0.4 s + 1))``::

    e = ft - x,   u = Hpe e - Hpx x + n,   x = Hc (u + fd)
    =>  x = Hc (Hpe ft + fd + n) / (1 + Hc (Hpe + Hpx))        (see Eq. 10)

The loop is solved bin by bin on the DFT grid of a long record of ``super_periods``
measurement windows (``super_periods * 8192`` samples at 100 Hz): every signal is the
periodic steady state of the *continuous* loop for band-limited inputs (the forcing lines,
and a remnant with Eq. (21)'s shape on every bin of the long record). The forcing functions
are periodic in the 81.92 s window; the remnant is not (it repeats only after the long
record), so the window sees it as an experiment does. Each run's remnant is scaled in closed
form so that ``var(n) = r var(u)`` over the window (Sec. V.A: "the total power of the remnant
signal is scaled to 10% of the power of the pilot control signal u"; ``var(u)`` includes the
remnant's own closed-loop part), or with ``definition="contribution"`` so that
``var(u_n) = r var(u)``.

The pilot and plant are written here as plain complex formulas, independent of
:mod:`identification.pilot_model` and :mod:`agents`; only the Table 2 forcing data are taken
from :mod:`mlid_env.forcing` (numbers, not code). With ``hold=True`` the plant gets the
zero-order hold's half-sample delay ``e^{-jw dt/2}``, which brings the continuous loop within
about 0.4 % of the project's 100 Hz sampled-data loop (docs/decisions.md); the validation data
use ``hold=False``, the continuous loop the paper describes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification import Episode, Multisine

__all__ = ["PaperLoop", "hc", "hpe", "hpx", "paper_loop", "remnant_shape"]

# Table 1 of the seed paper.
TAU_V1, TAU_V2 = 0.10, 6.00  # semicircular canals, Eq. (19) [s]
KV, TAU_VL, TAU_V = 0.17, 2.93, 0.32  # visual path: gain [-], lead [s], delay [s]
KM, TAU_M = 1.59, 0.29  # vestibular path: gain [-], delay [s]
W_NM, ZETA_NM = 12.0, 0.30  # neuromuscular system, Eq. (20) [rad/s], [-]
KC = 4.0  # Hc = Kc / s^2 (Sec. V.A)
TM, FS = 81.92, 100.0  # measurement time [s], sample rate [Hz] (Sec. V.A)

Definition = Literal["n", "contribution"]


def _s(w: ArrayLike) -> NDArray[np.complex128]:
    """``s = jw``; a complex ``w`` (``s / j``) reaches any point of the s-plane."""
    return 1j * np.asarray(w, dtype=complex)


def _hnm(s: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """Neuromuscular dynamics, Eq. (20)."""
    return W_NM**2 / (W_NM**2 + 2 * ZETA_NM * W_NM * s + s**2)


def hpe(w: ArrayLike) -> NDArray[np.complex128]:
    """True ``Hpe(jw) = Kv (1 + tau_vl jw) e^{-jw tau_v} Hnm`` (Fig. 5) at ``w`` [rad/s]."""
    s = _s(w)
    return KV * (1 + TAU_VL * s) * np.exp(-s * TAU_V) * _hnm(s)


def hpx(w: ArrayLike) -> NDArray[np.complex128]:
    """True ``Hpx(jw) = (jw)^2 Hv Km e^{-jw tau_m} Hnm`` (Fig. 5, Eq. 19) at ``w`` [rad/s]."""
    s = _s(w)
    hv = (1 + TAU_V1 * s) / (1 + TAU_V2 * s)
    return s**2 * hv * KM * np.exp(-s * TAU_M) * _hnm(s)


def hc(w: ArrayLike, hold_dt: float = 0.0) -> NDArray[np.complex128]:
    """``Hc = Kc / (jw)^2``, times ``e^{-jw hold_dt / 2}`` when ``hold_dt`` [s] > 0."""
    s = _s(w)
    return KC / s**2 * np.exp(-s * hold_dt / 2)


def remnant_shape(w: ArrayLike) -> NDArray[np.complex128]:
    """The remnant filter of Eq. (21), ``0.2 (3 s + 1) / ((1.5 s + 1)(0.4 s + 1))``."""
    s = _s(w)
    return 0.2 * (3.0 * s + 1) / ((1.5 * s + 1) * (0.4 * s + 1))


@dataclass(frozen=True)
class PaperLoop:
    """Runs of the paper's loop and their truth.

    Attributes
    ----------
    episode : Episode
        ``(runs, 8192)`` signals of the 81.92 s window at 100 Hz (``t`` from 0), remnant
        ``n`` included; the Table 2 definitions attached only when asked for.
    target, disturbance : Multisine
        Table 2, their phases those of the window (``f(run_in + t)``).
    ratio : ndarray
        ``var(n) / var(u)`` per run over the window, as realised.
    contribution : ndarray
        ``var(u_n) / var(u)`` per run over the window (``u_n``: the remnant's part of ``u``).
    """

    episode: Episode
    target: Multisine
    disturbance: Multisine
    ratio: NDArray[np.float64] = field(repr=False)
    contribution: NDArray[np.float64] = field(repr=False)


def _sines(ms: Multisine, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sum_i A_i sin(k_i 2 pi / T t + phi_i)`` (Sec. III.C)."""
    arg = ms.k[:, None] * (2 * np.pi / ms.period) * t + ms.phase[:, None]
    return np.sum(ms.amplitude[:, None] * np.sin(arg), axis=0)


def _shifted(ms: Multisine, t0: float) -> Multisine:
    """``ms`` seen from ``t0`` [s]: ``f(t0 + t)`` as a multisine of ``t``."""
    phase = np.mod(ms.phase + ms.k * (2 * np.pi / ms.period) * t0, 2 * np.pi)
    return Multisine(k=ms.k, amplitude=ms.amplitude, phase=phase, period=ms.period)


def _solve(
    loop: tuple[NDArray, ...], ft: Any, fd: Any, n: Any
) -> tuple[NDArray[np.complex128], ...]:
    """``(X, E, U)`` at every bin from the coefficients of ``ft``, ``fd``, ``n`` (Fig. 1)."""
    Hpe, Hpx, Hc, den = loop
    X = Hc * (Hpe * ft + fd + n) / den
    E = ft - X
    return X, E, Hpe * E - Hpx * X + n


def _window(C: NDArray[np.complex128], n_long: int, n_win: int) -> NDArray[np.float64]:
    """The last window of the long record whose bins 1.. are ``C`` (no DC)."""
    C = np.atleast_2d(C)
    full = np.fft.irfft(np.concatenate([np.zeros((C.shape[0], 1)), C], axis=1), n=n_long)
    return full[:, -n_win:]


def _gain(
    n0: NDArray, un0: NDArray, uf: NDArray, r: float, definition: Definition
) -> NDArray[np.float64]:
    """Per-run remnant gain ``g`` with ``var(g n0) = r var(uf + g un0)`` over the window.

    ``(v - r var(un0)) g^2 - 2 r cov(uf, un0) g - r var(uf) = 0`` with ``v = var(n0)``
    (``definition="n"``) or ``v = var(un0)`` (``"contribution"``); the positive root.
    """
    ufc = uf - uf.mean()
    unc = un0 - un0.mean(axis=1, keepdims=True)
    v_un = np.mean(unc**2, axis=1)
    cov = np.mean(unc * ufc, axis=1)
    v_uf = np.mean(ufc**2)
    v = np.var(n0, axis=1) if definition == "n" else v_un
    a, b, c = v - r * v_un, -2 * r * cov, -r * v_uf
    if np.any(a <= 0):
        raise ValueError(f"remnant ratio {r} is out of reach of this loop")
    return (-b + np.sqrt(b**2 - 4 * a * c)) / (2 * a)


def paper_loop(
    runs: int = 1,
    *,
    remnant_ratio: float = 0.1,
    definition: Definition = "n",
    super_periods: int = 4,
    hold: bool = False,
    run_in: float = 8.08,
    definitions: bool = False,
    seed: int = 0,
    chunk: int = 50,
) -> PaperLoop:
    """``runs`` runs of the paper's condition (Sec. V.A), each its own remnant realisation.

    Parameters
    ----------
    runs : int
        Number of runs (same forcing functions, independent remnants).
    remnant_ratio : float
        ``r``; 0 gives noise-free runs.
    definition : {"n", "contribution"}
        ``var(n) = r var(u)`` (Sec. V.A) or ``var(u_n) = r var(u)``, exact per run.
    super_periods : int
        Windows in the long record the remnant repeats on (>= 2: not periodic in the window).
    hold : bool
        Add the zero-order hold's half-sample delay to ``Hc`` (to compare with the project's
        sampled-data loop).
    run_in : float
        Time of the experiment at the window's start [s] (Sec. V.A: 90 s runs, the first
        8.08 s discarded): the forcing functions in the window are ``f(t)``, as
        recorded; the episode's ``t`` starts at 0.
    definitions : bool
        Attach the Table 2 multisines to the episode.
    seed : int
        Seeds the remnant.
    chunk : int
        Runs solved at once (memory: about ``chunk * super_periods`` MiB).
    """
    from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET

    if super_periods < 2:
        raise ValueError("super_periods must be >= 2 (a remnant periodic in the window)")
    target, disturbance = (_shifted(ms, run_in) for ms in (PAPER_TARGET, PAPER_DISTURBANCE))
    dt = 1.0 / FS
    n_win = round(TM * FS)
    n_long = n_win * super_periods
    t = dt * np.arange(n_win)
    t_long = dt * np.arange(n_long)
    w = 2 * np.pi * np.arange(1, n_long // 2 + 1) / (n_long * dt)
    Hpe, Hpx, Hc = hpe(w), hpx(w), hc(w, dt if hold else 0.0)
    den = 1 + Hc * (Hpe + Hpx)
    Ft = np.fft.rfft(_sines(target, t_long))[1:]
    Fd = np.fft.rfft(_sines(disturbance, t_long))[1:]

    loop = (Hpe, Hpx, Hc, den)
    xf, ef, uf = (_window(C, n_long, n_win) for C in _solve(loop, Ft, Fd, 0.0))
    rng = np.random.default_rng(seed)
    out: dict[str, list[NDArray]] = {s: [] for s in "euxn"}
    for start in range(0, runs, chunk):
        b = min(chunk, runs - start)
        re, im = rng.standard_normal((2, b, w.size))
        N = (re + 1j * im) * remnant_shape(w)
        N[:, -1] = 0.0  # nothing at Nyquist
        xn, en, un = (_window(C, n_long, n_win) for C in _solve(loop, 0.0, 0.0, N))
        n0 = _window(N, n_long, n_win)
        g = (
            _gain(n0, un, uf, remnant_ratio, definition)[:, None]
            if remnant_ratio > 0
            else np.zeros((b, 1))
        )
        for s, f, r in (("e", ef, en), ("u", uf, un), ("x", xf, xn), ("n", 0.0, n0)):
            out[s].append(f + g * r)
    sig = {s: np.concatenate(v) for s, v in out.items()}
    u_n = sig["u"] - uf
    episode = Episode(
        t=t,
        dt=dt,
        ft=np.tile(_sines(target, t), (runs, 1)),
        fd=np.tile(_sines(disturbance, t), (runs, 1)),
        **sig,
        target=target if definitions else None,
        disturbance=disturbance if definitions else None,
        metadata={"source": "tests/paper_loop.py", "remnant_ratio": remnant_ratio},
    )
    return PaperLoop(
        episode=episode,
        target=target,
        disturbance=disturbance,
        ratio=np.var(sig["n"], axis=1) / np.var(sig["u"], axis=1),
        contribution=np.var(u_n, axis=1) / np.var(sig["u"], axis=1),
    )
