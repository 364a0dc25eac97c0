"""Lab-style tracking trials, solved in the frequency domain here, not by the project's simulator.

Test support (not a test module): ``from tests.lab_trials import lab_trials``.

What another lab records: two forcing functions (target ``ft`` and a
disturbance ``fd`` at the plant input) that are sums of sines on interleaved harmonics of a
20 s base period, sampled at 60 Hz; 45 s trials of which the last 40 s (two periods) are the
measurement window; an integrator or a double-integrator plant; a pilot who responds to the
error ``e`` and to the plant output ``x`` (a rate feedback, as with motion or a pursuit
display); a remnant far larger than the seed paper's: its contribution to ``u`` is 0.35 of
var(u) by default (the paper's pilot: about 0.29 at r = 0.1; var(n)/var(u) here 0.20-0.24,
about 2x the paper's 0.1; ``remnant_share=0.6`` gives 0.31-0.43, 3-4x).

The loop is the one of Nieuwenhuizen et al. (2008), Fig. 1, with its own pilot and plant::

    e = ft - x,   u = Hpe e - Hpx x + n,   x = Hc (u + fd)
    =>  x = Hc (Hpe ft + fd + n) / (1 + Hc (Hpe + Hpx))

solved bin by bin on the DFT grid of a long record of ``super_periods`` forcing periods: every
signal is the periodic steady state of the continuous loop for band-limited inputs (the
forcing lines and a remnant with coefficients on every bin). The forcing functions are
periodic in the window; the remnant is not (it repeats only after the long record), so the
window sees the remnant as a lab does. The pilot and plant transfer functions are written
here as plain complex formulas, independent of :mod:`identification.pilot_model` and
:mod:`agents`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from identification import Episode, Multisine

__all__ = ["LabPilot", "LabTrials", "design", "lab_trials", "write_csv"]

Plant = Literal["integrator", "double-integrator"]


@dataclass(frozen=True)
class LabPilot:
    """A pilot's two responses and the plant, as continuous FRFs.

    ``Hpe(jw) = Kp (1 + TL jw) e^{-jw tau} Hnm``, ``Hpx(jw) = Kx jw e^{-jw tau_x} Hnm``,
    ``Hnm = wnm^2 / ((jw)^2 + 2 zeta wnm jw + wnm^2)``; plant ``Hc = Kc / jw`` or
    ``Kc / (jw)^2``. The defaults give stable loops (checked in
    ``tests/identification/test_lab_trials.py``); ``Hpe Hc`` crosses over at about 2.5 rad/s
    with the integrator and 1.2 rad/s with the double integrator.
    """

    plant: Plant = "double-integrator"
    Kc: float = 4.0
    Kp: float = 0.25
    TL: float = 0.8
    tau: float = 0.28
    Kx: float = 0.15
    tau_x: float = 0.2
    wnm: float = 11.0
    zeta: float = 0.3

    @classmethod
    def for_plant(cls, plant: Plant) -> LabPilot:
        """Typical parameters for ``plant``: lead for a double integrator, a gain for an
        integrator (the crossover model's adaptation)."""
        if plant == "integrator":
            return cls(plant="integrator", Kc=1.5, Kp=1.6, TL=0.0, tau=0.25, Kx=0.35)
        return cls()

    def hnm(self, w: NDArray[np.float64]) -> NDArray[np.complex128]:
        s = 1j * w
        return self.wnm**2 / (s**2 + 2 * self.zeta * self.wnm * s + self.wnm**2)

    def hpe(self, w: NDArray[np.float64]) -> NDArray[np.complex128]:
        """True ``Hpe`` [control unit / rad] at ``w`` [rad/s]."""
        s = 1j * np.asarray(w, dtype=float)
        return self.Kp * (1 + self.TL * s) * np.exp(-s * self.tau) * self.hnm(np.abs(s))

    def hpx(self, w: NDArray[np.float64]) -> NDArray[np.complex128]:
        """True ``Hpx`` [control unit / rad] at ``w`` [rad/s]."""
        s = 1j * np.asarray(w, dtype=float)
        return self.Kx * s * np.exp(-s * self.tau_x) * self.hnm(np.abs(s))

    def hc(self, w: NDArray[np.float64]) -> NDArray[np.complex128]:
        s = 1j * np.asarray(w, dtype=float)
        return self.Kc / s if self.plant == "integrator" else self.Kc / s**2


def design(
    n_target: int = 4, n_disturbance: int = 3, *, max_k: int = 40, seed: int = 0
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Interleaved harmonics of the base period for target and disturbance.

    ``n_target + n_disturbance`` distinct harmonics, log-spaced over 2..``max_k`` (0.63 to
    12.6 rad/s for a 20 s period), assigned alternately (target first), then the remainder to
    whichever needs more. Distinct by construction.
    """
    n = n_target + n_disturbance
    ks = np.unique(np.round(np.geomspace(2, max_k, n)).astype(np.int64))
    extra = 0
    while ks.size < n:  # log-spacing collides at low k: fill with the nearest free harmonics
        extra += 1
        ks = np.unique(np.r_[ks, np.setdiff1d(np.arange(2, max_k + extra + 1), ks)[: n - ks.size]])
    kt, kd = [], []
    for i, k in enumerate(ks):
        (kt if (i % 2 == 0 and len(kt) < n_target) or len(kd) >= n_disturbance else kd).append(k)
    del seed
    return np.array(kt, dtype=np.int64), np.array(kd, dtype=np.int64)


@dataclass(frozen=True)
class LabTrials:
    """Trials and their truth.

    Attributes
    ----------
    episode : Episode
        ``(trials, samples)`` signals of the whole trial (run-in included), ``t`` from 0;
        no forcing-function definitions (a lab file has none) unless asked for.
    pilot : LabPilot
        The truth: ``pilot.hpe(w)``, ``pilot.hpx(w)``.
    target, disturbance : Multisine
        The designs (period ``base_period``).
    window_start : float
        Start of the last two-period window [s] (``trial_s - window_periods * base_period``).
    remnant_share : ndarray
        var(u_n) / var(u) per trial, as realised (the remnant's contribution share).
    """

    episode: Episode
    pilot: LabPilot
    target: Multisine
    disturbance: Multisine
    window_start: float
    remnant_share: NDArray[np.float64] = field(repr=False)


def _sines(ms: Multisine, t: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.sum(
        ms.amplitude[:, None]
        * np.sin(ms.k[:, None] * (2 * np.pi / ms.period) * t + ms.phase[:, None]),
        axis=0,
    )


def _remnant_filter(w: NDArray[np.float64], wn: float) -> NDArray[np.complex128]:
    """Low-pass remnant shape ``1 / (1 + jw/wn)^2`` (human remnant falls off above ~wn)."""
    return 1.0 / (1 + 1j * w / wn) ** 2


def lab_trials(
    n_trials: int = 4,
    *,
    plant: Plant = "double-integrator",
    pilot: LabPilot | None = None,
    fs: float = 60.0,
    base_period: float = 20.0,
    trial_s: float = 45.0,
    window_periods: int = 2,
    n_target: int = 4,
    n_disturbance: int = 3,
    remnant_share: float = 0.35,
    remnant_wn: float = 6.0,
    super_periods: int = 12,
    definitions: bool = False,
    seed: int = 0,
) -> LabTrials:
    """``n_trials`` lab-style trials of one pilot and one forcing design.

    Parameters
    ----------
    n_trials : int
        Number of trials (independent remnant, same forcing functions).
    plant : {"integrator", "double-integrator"}
        Controlled element; ``pilot`` defaults to :meth:`LabPilot.for_plant`.
    fs : float
        Sample rate [Hz].
    base_period : float
        Forcing period [s]; ``fs * base_period`` must be whole.
    trial_s : float
        Trial length [s] (run-in plus window).
    window_periods : int
        Periods in the measurement window at the end of the trial.
    n_target, n_disturbance : int
        Lines of the target and disturbance designs (:func:`design`).
    remnant_share : float
        var(u_n) / var(u), exact over the long record (the remnant scaled after the
        solution); a 45 s trial realises about +-15 % of it (``LabTrials.remnant_share``).
    remnant_wn : float
        Corner of the remnant's low-pass shape [rad/s].
    super_periods : int
        Length of the long record the remnant repeats on [forcing periods].
    definitions : bool
        Attach the multisine definitions to the episode.
    seed : int
        Seeds the phases of the design and the remnant.
    """
    pilot = LabPilot.for_plant(plant) if pilot is None else pilot
    n_per = round(fs * base_period)
    if abs(n_per - fs * base_period) > 1e-9:
        raise ValueError("fs * base_period must be whole")
    n_trial = round(fs * trial_s)
    n_long = n_per * super_periods
    if n_trial > n_long:
        raise ValueError("trial longer than the long record")
    rng = np.random.default_rng(seed)
    kt, kd = design(n_target, n_disturbance)
    w0 = 2 * np.pi / base_period
    # Amplitudes fall with frequency as labs design them (a second-order low-pass, ~25 dB).
    amp_t = 0.5 / np.abs(1 + 1j * kt * w0 / 1.5) ** 2 + 0.02
    amp_d = 0.3 / np.abs(1 + 1j * kd * w0 / 3.0) ** 2 + 0.02
    target = Multisine(
        k=kt, amplitude=amp_t, phase=rng.uniform(0, 2 * np.pi, kt.size), period=base_period
    )
    disturbance = Multisine(
        k=kd, amplitude=amp_d, phase=rng.uniform(0, 2 * np.pi, kd.size), period=base_period
    )
    dt = 1.0 / fs
    t_long = dt * np.arange(n_long)
    ft_long, fd_long = _sines(target, t_long), _sines(disturbance, t_long)
    kk = np.arange(1, n_long // 2 + 1)
    w = 2 * np.pi * kk / (n_long * dt)
    hpe, hpx, hc = pilot.hpe(w), pilot.hpx(w), pilot.hc(w)
    den = 1 + hc * (hpe + hpx)
    Ft, Fd = np.fft.rfft(ft_long)[1:], np.fft.rfft(fd_long)[1:]
    u_f = hpe * Ft - (hpe + hpx) * hc * (hpe * Ft + Fd) / den  # u from the forcing
    # u = Hpe e - Hpx x + n;  x = Hc (Hpe ft + fd + n) / den
    u_n_gain = 1 - (hpe + hpx) * hc / den  # u from n: (1 + Hc(Hpe+Hpx) - Hc(Hpe+Hpx)) / den
    out: dict[str, list[NDArray[np.float64]]] = {s: [] for s in "euxn"}
    shares = []
    for i in range(n_trials):
        re, im = rng.standard_normal((2, kk.size))
        N = (re + 1j * im) * _remnant_filter(w, remnant_wn)
        N[-1] = 0.0  # nothing at Nyquist
        var_uf = np.var(np.fft.irfft(np.r_[0, u_f], n=n_long))
        var_un = np.var(np.fft.irfft(np.r_[0, u_n_gain * N], n=n_long))
        # var(u_n) / (var(u_f) + var(u_n)) = share, the forcing and remnant parts uncorrelated
        N *= np.sqrt(remnant_share / (1 - remnant_share) * var_uf / var_un)
        X = hc * (hpe * Ft + Fd + N) / den
        E = Ft - X
        U = hpe * E - hpx * X + N
        start = n_per * (i % (super_periods - n_trial // n_per - 1))
        sl = slice(start, start + n_trial)
        for s, C in (("e", E), ("u", U), ("x", X), ("n", N)):
            out[s].append(np.fft.irfft(np.r_[0, C], n=n_long)[sl])
        u_n = np.fft.irfft(np.r_[0, u_n_gain * N], n=n_long)[sl]
        shares.append(np.var(u_n) / np.var(out["u"][-1]))
    t = dt * np.arange(n_trial)
    ft, fd = _sines(target, t), _sines(disturbance, t)
    episode = Episode(
        t=t,
        dt=dt,
        ft=np.tile(ft, (n_trials, 1)),
        fd=np.tile(fd, (n_trials, 1)),
        e=np.array(out["e"]),
        u=np.array(out["u"]),
        x=np.array(out["x"]),
        n=np.array(out["n"]),
        target=target if definitions else None,
        disturbance=disturbance if definitions else None,
        metadata={"source": "tests/lab_trials.py", "plant": plant},
    )
    return LabTrials(
        episode=episode,
        pilot=pilot,
        target=target,
        disturbance=disturbance,
        window_start=trial_s - window_periods * base_period,
        remnant_share=np.array(shares),
    )


def write_csv(path: Path, episode: Episode, run: int = 0, digits: int = 10) -> Path:
    """One run as a lab CSV (``t,ft,fd,e,u,x``) with ``digits`` significant digits."""
    cols = [episode.t] + [
        np.atleast_2d(getattr(episode, s))[run] for s in ("ft", "fd", "e", "u", "x")
    ]
    np.savetxt(
        path,
        np.column_stack(cols),
        delimiter=",",
        fmt=f"%.{digits}g",
        header="t,ft,fd,e,u,x",
        comments="",
    )
    return path
