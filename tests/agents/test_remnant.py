"""The remnant of Eq. (21): its spectrum has the filter's shape."""

from __future__ import annotations

import numpy as np
import scipy.signal
from numpy.testing import assert_allclose

from agents.remnant import REMNANT_DEN, REMNANT_NUM, remnant_filter, unit_remnant


def test_remnant_spectrum_has_the_shape_of_eq_21() -> None:
    # Known answer: unit white noise through the ZOH filter has the PSD 2 |H_d(e^{jwT})|^2 dt
    # (one-sided, per Hz). Welch over 64 runs x 8192 samples (segments of 2048): each PSD bin
    # averages ~64 * 7 segments, so its relative std is ~5 %; 15 % is three of those.
    dt = 0.01
    n = unit_remnant(np.random.default_rng(0), 64, 8192, dt)  # (samples, runs)
    f, pxx = scipy.signal.welch(n, fs=1 / dt, nperseg=2048, axis=0)
    pxx = pxx.mean(axis=1)
    b, a = remnant_filter(dt)
    _, h_d = scipy.signal.freqz(b, a, worN=f, fs=1 / dt)
    sel = (f > 0.05) & (f < 5.0)  # 0.3 to 31 rad/s
    assert_allclose(pxx[sel], 2 * np.abs(h_d[sel]) ** 2 * dt, rtol=0.15)
    # ... and the ZOH filter follows the continuous Eq. (21) within 1 % up to 5 rad/s.
    w = 2 * np.pi * f[(f > 0.05) & (f < 0.8)]
    _, h_c = scipy.signal.freqs(REMNANT_NUM, REMNANT_DEN, worN=w)
    _, h_z = scipy.signal.freqz(b, a, worN=w * dt)
    assert_allclose(np.abs(h_z), np.abs(h_c), rtol=0.01)
