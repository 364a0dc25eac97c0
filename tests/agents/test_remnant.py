"""The remnant of Eq. (21): its spectrum has the continuous filter's shape."""

from __future__ import annotations

import numpy as np
import scipy.signal
from numpy.testing import assert_allclose

from agents.remnant import REMNANT_DEN, REMNANT_NUM, remnant_filter, unit_remnant


def test_remnant_spectrum_has_the_shape_of_eq_21() -> None:
    # Known answer: unit white noise through Eq. (21), sampled, has the one-sided PSD
    # 2 |H(j w)|^2 dt [1/Hz] up to the discretisation (below 1 % to 31 rad/s, next test).
    # Welch over 64 runs x 8192 samples (segments of 2048): each PSD bin averages ~64 * 7
    # segments, so its relative std is ~5 %; 15 % is three of those.
    dt = 0.01
    n = unit_remnant(np.random.default_rng(0), 64, 8192, dt)  # (samples, runs)
    f, pxx = scipy.signal.welch(n, fs=1 / dt, nperseg=2048, axis=0)
    pxx = pxx.mean(axis=1)
    sel = (f > 0.05) & (f < 5.0)  # 0.3 to 31 rad/s
    _, h_c = scipy.signal.freqs(REMNANT_NUM, REMNANT_DEN, worN=2 * np.pi * f[sel])
    assert_allclose(pxx[sel], 2 * np.abs(h_c) ** 2 * dt, rtol=0.15)


def test_zoh_filter_follows_eq_21() -> None:
    # The zero-order-hold filter's gain is the continuous one times the hold's
    # sinc(w dt / 2) (1 - (w dt)^2 / 24: 0.4 % at 31 rad/s) plus aliases of a filter that falls
    # as 1/w (of the same order there): within 1 % from 0.3 to 31 rad/s.
    dt = 0.01
    b, a = remnant_filter(dt)
    w = np.linspace(0.3, 31.0, 200)
    _, h_c = scipy.signal.freqs(REMNANT_NUM, REMNANT_DEN, worN=w)
    _, h_z = scipy.signal.freqz(b, a, worN=w * dt)
    assert_allclose(np.abs(h_z), np.abs(h_c), rtol=0.01)
    # DC gain of Eq. (21): 0.2, which the ZOH equivalent keeps exactly. sum(a) ~ 1.7e-4 is a
    # difference of numbers near 1, so rounding leaves ~1e-12 relative: 1e-9.
    assert_allclose(np.sum(b) / np.sum(a), 0.2, rtol=1e-9)


def test_unit_remnant_is_scipys_lfilter_bit_for_bit() -> None:
    # The compiled filter runs scipy's direct form II transposed operation for operation, so
    # the remnant equals scipy.signal.lfilter's of the same white noise exactly.
    from agents.remnant import _WARMUP

    dt, runs, samples = 0.01, 5, 3000
    got = unit_remnant(np.random.default_rng(11), runs, samples, dt)
    nw = np.random.default_rng(11).standard_normal((samples + round(_WARMUP / dt), runs))
    ref = scipy.signal.lfilter(*remnant_filter(dt), nw, axis=0)[-samples:]
    np.testing.assert_array_equal(got, ref)
