"""The lab-style trial generator (tests/lab_trials.py) against known answers.

The trials are the data the recipe is validated on (test_pipeline_validation.py), so the
generator itself must be right: the loop equations of Nieuwenhuizen et al. (2008), Fig. 1 at
every input line, stable loops (argument principle), the designed lines and nothing else in
the forcing functions, the remnant's realised share and a remnant that does not repeat in the
window.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from tests.lab_trials import LabPilot, design, lab_trials, write_csv

PLANTS = ("integrator", "double-integrator")
FS, PERIOD, WINDOW = 60.0, 20.0, 40.0  # [Hz], [s], [s]: the lab-style trials


def _window(sig: np.ndarray) -> np.ndarray:
    return sig[..., -round(WINDOW * FS) :]


@pytest.mark.parametrize("plant", PLANTS)
def test_noise_free_loop_equations_at_every_line(plant: str) -> None:
    # Two whole periods in the window and band-limited periodic signals: the DFT coefficients
    # at the lines (bins 2k of the 40 s window) are the Fourier coefficients exactly, so Fig. 1
    # holds bin by bin to rounding (1e-10 relative).
    lt = lab_trials(1, plant=plant, remnant_share=0.0)
    ep = lt.episode
    k = np.sort(np.r_[lt.target.k, lt.disturbance.k])
    w = k * 2 * np.pi / PERIOD
    E, U, X, Fd = (np.fft.rfft(_window(getattr(ep, s)[0]))[2 * k] for s in ("e", "u", "x", "fd"))
    p = lt.pilot
    assert_allclose(U, p.hpe(w) * E - p.hpx(w) * X, atol=1e-10 * np.abs(U).max())
    assert_allclose(X, p.hc(w) * (U + Fd), rtol=1e-10)
    # and nothing between the lines (noise free, periodic): the rest is rounding
    spec = np.abs(np.fft.rfft(_window(ep.u[0])))
    off = np.setdiff1d(np.arange(1, spec.size), 2 * k)
    assert spec[off].max() < 1e-9 * spec.max()


@pytest.mark.parametrize("plant", PLANTS)
def test_error_is_target_minus_state(plant: str) -> None:
    ep = lab_trials(3, plant=plant, seed=4).episode
    assert_allclose(ep.e, ep.ft - ep.x, atol=1e-12)


def _rhp_zeros(p: LabPilot, gain: float = 1.0, w_max: float = 2000.0) -> float:
    """Right-half-plane zeros of ``s^m (1 + gain Hc (Hpe + Hpx))`` (argument principle).

    ``m`` is the plant's pole count at 0 (1 or 2), removed so that the function has only the
    neuromuscular poles (left half plane); it grows like ``s^m`` on the arc.
    """
    m = 1 if p.plant == "integrator" else 2
    n = 200_001
    s = np.r_[
        1j * np.linspace(w_max, -w_max, n),
        w_max * np.exp(1j * np.linspace(-np.pi / 2, np.pi / 2, n)),
    ]
    # the LabPilot formulas of s = jw, written for a complex s
    hnm = p.wnm**2 / (s**2 + 2 * p.zeta * p.wnm * s + p.wnm**2)
    hpe = p.Kp * (1 + p.TL * s) * np.exp(-s * p.tau) * hnm
    hpx = p.Kx * s * np.exp(-s * p.tau_x) * hnm
    d = s**m + gain * p.Kc * (hpe + hpx)
    return float(np.sum(np.diff(np.unwrap(np.angle(d)))) / (2 * np.pi))


@pytest.mark.parametrize("plant", PLANTS)
def test_default_pilots_close_stable_loops(plant: str) -> None:
    p = LabPilot.for_plant(plant)
    assert abs(_rhp_zeros(p)) < 1e-6
    # the count can tell: at 4x the gain the loop is unstable
    assert _rhp_zeros(p, gain=4.0) == pytest.approx(2.0, abs=1e-6)
    # the formulas above are LabPilot's on the imaginary axis
    w = np.array([0.5, 2.0, 9.0])
    s = 1j * w
    hnm = p.wnm**2 / (s**2 + 2 * p.zeta * p.wnm * s + p.wnm**2)
    assert_allclose(p.hpe(w), p.Kp * (1 + p.TL * s) * np.exp(-s * p.tau) * hnm, rtol=1e-14)


@pytest.mark.parametrize(
    ("plant", "low", "high"), [("integrator", 2.0, 3.0), ("double-integrator", 1.0, 1.5)]
)
def test_crossover_of_the_error_loop(plant: str, low: float, high: float) -> None:
    # |Hc Hpe| = 1: 2.5 rad/s for the integrator, 1.18 rad/s for the double integrator (the
    # LabPilot docstring's "2-3 rad/s for both plants" holds for the integrator only; the
    # whole loop Hc (Hpe + Hpx) crosses at 2.77 and 1.53 rad/s). Bands around those.
    p = LabPilot.for_plant(plant)
    w = np.logspace(-1, 1.5, 20001)
    mag = np.abs(p.hc(w) * p.hpe(w))
    cross = w[np.nonzero(np.diff(np.sign(mag - 1)))[0]]
    assert cross.size == 1
    assert low < cross[0] < high


@pytest.mark.parametrize(("n_target", "n_disturbance"), [(3, 3), (4, 3), (6, 6), (12, 12), (5, 9)])
def test_design_lines_are_distinct_and_counted(n_target: int, n_disturbance: int) -> None:
    kt, kd = design(n_target, n_disturbance)
    assert (kt.size, kd.size) == (n_target, n_disturbance)
    assert np.intersect1d(kt, kd).size == 0
    assert np.unique(kt).size == kt.size and np.unique(kd).size == kd.size
    assert min(kt.min(), kd.min()) >= 2


def test_default_design_interleaves_target_and_disturbance() -> None:
    kt, kd = design(4, 3)
    order = np.argsort(np.r_[kt, kd])
    labels = np.r_[np.zeros(4), np.ones(3)][order]
    assert_allclose(labels, [0, 1, 0, 1, 0, 1, 0])  # target first, alternating


@pytest.mark.parametrize("plant", PLANTS)
def test_remnant_share_is_realised(plant: str) -> None:
    # lab_trials: the share var(u_n) / var(u) is exact over the long record; a 45 s trial
    # realises about +-15 % of it (about +-30 % at the extremes of 30 trials).
    lt = lab_trials(30, plant=plant, seed=1, remnant_share=0.35)
    assert 0.32 < lt.remnant_share.mean() < 0.38
    assert np.all((lt.remnant_share > 0.7 * 0.35) & (lt.remnant_share < 1.35 * 0.35))
    # Measured the paper's way (Sec. V.A, var(n) / var(u)), the same trials carry about
    # 2x the paper's r = 0.1 (0.20-0.24 in the mean); see test_pipeline_validation.py for
    # trials at 3x.
    ep = lt.episode
    ratio = np.var(_window(ep.n), axis=1) / np.var(_window(ep.u), axis=1)
    assert 0.15 < ratio.mean() < 0.3


def test_remnant_does_not_repeat_in_the_window() -> None:
    # The forcing repeats after 20 s; the remnant only after the long record (12 periods).
    ep = lab_trials(4, seed=2).episode
    half = round(PERIOD * FS)
    ft, n = _window(ep.ft), _window(ep.n)
    assert_allclose(ft[:, :half], ft[:, half:], atol=1e-12)
    corr = [np.corrcoef(n[i, :half], n[i, half:])[0, 1] for i in range(4)]
    assert np.all(np.abs(corr) < 0.5)


def test_trials_share_the_forcing_and_differ_in_the_remnant() -> None:
    ep = lab_trials(3, seed=5).episode
    assert_allclose(ep.ft[0], ep.ft[2], atol=0)
    assert not np.allclose(ep.n[0], ep.n[1])
    assert ep.t.size == round(45 * FS)
    assert ep.dt == pytest.approx(1 / FS)


def test_window_start_and_definitions() -> None:
    lt = lab_trials(1, definitions=True)
    assert lt.window_start == pytest.approx(5.0)
    assert lt.episode.target is lt.target
    assert lt.episode.forcing_mismatch() == {}
    assert lab_trials(1).episode.target is None


def test_write_csv_keeps_the_digits(tmp_path) -> None:
    lt = lab_trials(2, seed=1)
    path = write_csv(tmp_path / "trial.csv", lt.episode, run=1, digits=10)
    assert path.read_text().splitlines()[0] == "t,ft,fd,e,u,x"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    # 10 significant digits: relative rounding 5e-10 of each value
    for j, s in enumerate(("ft", "fd", "e", "u", "x"), start=1):
        ref = getattr(lt.episode, s)[1]
        assert_allclose(data[:, j], ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="fs \\* base_period must be whole"):
        lab_trials(1, fs=60.5, base_period=20.3)
    with pytest.raises(ValueError, match="trial longer than the long record"):
        lab_trials(1, trial_s=300.0)
