"""Line detection of the forcing functions (identification.input_lines) on recordings as labs
have them: sum-of-sines designs on interleaved harmonics of a 20 s base period, sampled at
60 Hz, a two-period (40 s, 2400-sample) window, written with 10 significant digits, quantised
by a 12- or 16-bit converter, or with white noise at 40-60 dB SNR.

The designs are written here (random phases, amplitudes falling 20-30 dB over the band as
labs design them); the known answer is the set of bins each design puts its lines on:
``2 h`` for harmonic ``h`` of the base period in a two-period window.

Reproduced before the fix: a median floor taken over all bins sits between the
rounding noise on the even bins (the rounding error of a signal that repeats in the window
repeats too) and the exact zeros on the odd bins, so every even bin passed the 30 dB contrast:
dozens of "lines", spurious overlaps of ft and fd, and "power at the Nyquist bin".
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from identification.fourier_errors import ForcingFrequencyError, LeakageError
from identification.input_lines import (
    DYNAMIC_RANGE_DB,
    MIN_CONTRAST_DB,
    InputFrequencies,
    input_frequencies,
)

FS, PERIOD, PERIODS = 60.0, 20.0, 2
DT = 1 / FS
N = round(PERIODS * PERIOD * FS)
T = DT * np.arange(N)
CONDITIONS = ("digits10", "adc12", "adc16", "noise40", "noise60", "adc12+noise50")


def lab_design(n_target: int, n_disturbance: int, h_max: int = 60) -> tuple[np.ndarray, ...]:
    """Interleaved harmonics: ``n_target + n_disturbance`` distinct harmonics 2..h_max, about
    log-spaced, taken alternately by target and disturbance (the longer list takes the tail)."""
    m = n_target + n_disturbance
    h = np.unique(np.round(np.geomspace(2, h_max, m)).astype(int))
    free = np.setdiff1d(np.arange(2, h_max + 1), h)
    h = np.sort(np.r_[h, free[: m - h.size]])
    ht: list[int] = []
    hd: list[int] = []
    for i, k in enumerate(h):
        take_t = (i % 2 == 0 and len(ht) < n_target) or len(hd) >= n_disturbance
        (ht if take_t else hd).append(int(k))
    assert not set(ht) & set(hd)
    return np.array(ht), np.array(hd)


def sum_of_sines(h: np.ndarray, rng: np.random.Generator, fall_db: float) -> np.ndarray:
    """Random phases; amplitude falls by ``fall_db`` from the lowest to the highest harmonic,
    linearly in log frequency."""
    x = np.log(h / h[0]) / np.log(h[-1] / h[0])
    amp = 0.5 * 10 ** (-fall_db * x / 20)
    phase = rng.uniform(0, 2 * np.pi, h.size)
    return np.sin(np.outer(T, 2 * np.pi * h / PERIOD) + phase) @ amp


def as_recorded(f: np.ndarray, condition: str, rng: np.random.Generator) -> np.ndarray:
    """The forcing function as a lab file holds it."""
    out = f
    for part in condition.split("+"):
        if part == "digits10":
            out = np.array([float(f"{v:.10g}") for v in out])
        elif part.startswith("adc"):
            # The converter's full scale is the signal's peak: the finest quantisation a
            # design of this peak can have is the weakest case for the spurs it makes.
            lsb = 2 * np.abs(out).max() / 2 ** int(part[3:])
            out = lsb * np.round(out / lsb)
        elif part.startswith("noise"):
            snr_db = float(part[5:])
            out = out + rng.standard_normal(out.size) * out.std() * 10 ** (-snr_db / 20)
    return out


def recorded_pair(n_target: int, n_disturbance: int, condition: str, seed: int) -> tuple:
    rng = np.random.default_rng(seed)
    ht, hd = lab_design(n_target, n_disturbance)
    ft = as_recorded(sum_of_sines(ht, rng, rng.uniform(20, 30)), condition, rng)
    fd = as_recorded(0.6 * sum_of_sines(hd, rng, rng.uniform(20, 30)), condition, rng)
    return ft, fd, PERIODS * ht, PERIODS * hd


# ---------------------------------------------------------------- detection on lab recordings
@pytest.mark.parametrize("condition", CONDITIONS)
@pytest.mark.parametrize("n_lines", range(3, 13))
def test_detects_exactly_the_designed_lines(condition: str, n_lines: int) -> None:
    # Every count of 3-12 target lines against 3, 7 and 12 disturbance lines, two seeds each.
    for n_d in (3, 7, 12):
        for seed in (0, 1):
            ft, fd, kt, kd = recorded_pair(n_lines, n_d, condition, seed)
            fr = input_frequencies(ft, fd, DT)
            assert fr.target_k.tolist() == kt.tolist(), (condition, n_lines, n_d, seed)
            assert fr.disturbance_k.tolist() == kd.tolist(), (condition, n_lines, n_d, seed)


@settings(max_examples=40, deadline=None)
@given(
    n_target=st.integers(3, 12),
    n_disturbance=st.integers(3, 12),
    condition=st.sampled_from(CONDITIONS),
    seed=st.integers(0, 2**32 - 1),
)
def test_detection_holds_for_any_design(
    n_target: int, n_disturbance: int, condition: str, seed: int
) -> None:
    ft, fd, kt, kd = recorded_pair(n_target, n_disturbance, condition, seed)
    fr = input_frequencies(ft, fd, DT)
    assert fr.target_k.tolist() == kt.tolist()
    assert fr.disturbance_k.tolist() == kd.tolist()


def test_detection_says_what_it_found() -> None:
    ft, fd, kt, _ = recorded_pair(4, 3, "digits10", 0)
    fr = input_frequencies(ft, fd, DT)
    d = fr.detection["ft"]
    # 10-digit rounding of a two-period window: the rounding error repeats, so it lies on the
    # even bins only; the floor is taken there (P = 2), some 200 dB below the lines
    # (rounding error ~1e-10 of the signal per sample, spread over 1200 bins).
    assert d.period_multiple == 2
    assert d.floor < 1e-18 * d.strongest
    # The dynamic range, not the contrast, sets the threshold on such clean signals.
    assert_allclose(d.threshold, d.strongest * 10 ** (-DYNAMIC_RANGE_DB / 10), rtol=1e-12)
    assert d.k.tolist() == kt.tolist() and np.all(d.contrast_db > 150)
    assert d.min_contrast_db == MIN_CONTRAST_DB and d.reassigned.size == 0
    info = fr.to_dict()["detection"]["ft"]
    assert info["k"] == kt.tolist() and info["period_multiple"] == 2
    assert info["threshold_db"] == pytest.approx(10 * np.log10(d.threshold / d.floor))
    # With white noise the floor is the noise's median power: N sigma^2 ln 2 per bin
    # (exponential power, DFT-sum scaling), every bin carrying it (P = 1). 1200 bins give
    # the median to about 2 / sqrt(1200) = 6 %; bound 20 %.
    rng = np.random.default_rng(5)
    sigma = 0.01
    noisy = sum_of_sines(np.array([3, 7, 15]), rng, 20) + sigma * rng.standard_normal(N)
    dn = input_frequencies(noisy, fd, DT).detection["ft"]
    assert dn.period_multiple == 1
    assert_allclose(dn.floor, N * sigma**2 * np.log(2), rtol=0.2)
    assert_allclose(dn.threshold, dn.floor * 10 ** (MIN_CONTRAST_DB / 10), rtol=1e-12)


def test_exact_double_precision_keeps_its_lines() -> None:
    # Unrounded signals: the floor is held 250 dB below the strongest bin.
    rng = np.random.default_rng(0)
    ht, hd = lab_design(12, 12)
    fr = input_frequencies(sum_of_sines(ht, rng, 30), sum_of_sines(hd, rng, 30), DT)
    assert fr.target_k.tolist() == (2 * ht).tolist()
    assert fr.disturbance_k.tolist() == (2 * hd).tolist()
    assert_allclose(fr.detection["fd"].floor, fr.detection["fd"].strongest * 1e-25, rtol=1e-12)


# ---------------------------------------------------------------------- target and disturbance
def test_a_spur_of_the_other_signal_is_assigned_to_its_owner() -> None:
    # Crosstalk: the disturbance channel carries the target at -60 dB (0.001 of it); its
    # strongest target lines lie within fd's dynamic range but more than 20 dB below fd's
    # weakest line: those bins are the target's.
    ft, fd, kt, kd = recorded_pair(4, 3, "digits10", 2)
    fr = input_frequencies(ft, fd + 0.001 * ft, DT)
    assert fr.target_k.tolist() == kt.tolist()
    assert fr.disturbance_k.tolist() == kd.tolist()
    reassigned = fr.detection["fd"].reassigned
    assert reassigned.size > 0 and set(reassigned.tolist()) <= set(kt.tolist())


def test_real_overlap_is_refused() -> None:
    # A disturbance line at a target bin, as strong as the disturbance's own lines.
    ft, fd, kt, kd = recorded_pair(4, 3, "digits10", 0)
    k = int(kt[1])
    fd2 = fd + 0.2 * np.sin(2 * np.pi * k * T / (N * DT))
    with pytest.raises(
        ForcingFrequencyError,
        match=rf"overlap at bin\(s\) \[{k}\] .*weakest other line \({k}: ft \+\d+ dB, fd",
    ):
        input_frequencies(ft, fd2, DT)
    # Given bins are the user's word: a spur in a given set is not dropped.
    spurs = input_frequencies(ft, fd + 0.001 * ft, DT).detection["fd"].reassigned
    assert spurs.size > 0
    with pytest.raises(ForcingFrequencyError, match=r"overlap at bin"):
        input_frequencies(ft, fd + 0.001 * ft, DT, disturbance_k=np.r_[kd, spurs])


def test_no_lines_and_leakage_are_refused() -> None:
    rng = np.random.default_rng(1)
    _, fd, _, _ = recorded_pair(4, 3, "adc12", 0)
    with pytest.raises(ForcingFrequencyError, match=r"no detectable forcing frequencies in ft"):
        input_frequencies(rng.standard_normal(N), fd, DT)
    # 45 s of a 20 s period: the window is not a whole number of periods.
    t45 = DT * np.arange(round(45 * FS))
    leaky = np.sin(2 * np.pi * 3 * t45 / PERIOD) + 0.3 * np.sin(2 * np.pi * 8 * t45 / PERIOD)
    with pytest.raises(LeakageError, match=r"ft shows spectral leakage"):
        input_frequencies(leaky, np.cos(2 * np.pi * 5 * t45 / PERIOD), DT)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"min_contrast_db": 0}, r"min_contrast_db must be a positive number \[dB\]; got 0"),
        ({"dynamic_range_db": np.nan}, r"dynamic_range_db must be a positive number"),
        ({"overlap_margin_db": "20"}, r"overlap_margin_db must be a positive number .*got '20'"),
    ],
)
def test_bad_detection_settings(kwargs: dict, match: str) -> None:
    ft, fd, _, _ = recorded_pair(4, 3, "digits10", 0)
    with pytest.raises(ForcingFrequencyError, match=match):
        input_frequencies(ft, fd, DT, **kwargs)


def test_equality_ignores_the_detection_record() -> None:
    ft, fd, kt, kd = recorded_pair(4, 3, "noise60", 0)
    fr = input_frequencies(ft, fd, DT)
    bare = InputFrequencies(disturbance_k=kd, target_k=kt, n_samples=N, dt=DT)
    assert fr == bare and hash(fr) == hash(bare) and bare.detection == {}
    assert input_frequencies(ft, fd, DT, target_k=kt, disturbance_k=kd) == fr


def test_odd_harmonics_in_one_period_quantised() -> None:
    # A design of odd harmonics only is half-wave antisymmetric, and so is its quantisation
    # error: it lies on the odd bins only (r = 1, P = 2) even in a one-period window.
    t = T[: N // 2]
    rng = np.random.default_rng(3)
    kd = np.array([3, 7, 15, 31])
    fd = np.sin(np.outer(t, 2 * np.pi * kd / PERIOD) + rng.uniform(0, 6, 4)) @ [
        0.3,
        0.2,
        0.05,
        0.02,
    ]
    ft = np.sin(np.outer(t, 2 * np.pi * np.array([2, 5, 11]) / PERIOD)) @ [0.5, 0.1, 0.02]
    fr = input_frequencies(as_recorded(ft, "adc12", rng), as_recorded(fd, "adc12", rng), DT)
    assert fr.disturbance_k.tolist() == kd.tolist() and fr.target_k.tolist() == [2, 5, 11]
    d = fr.detection["fd"]
    assert (d.period_multiple, d.residue) == (2, 1)
