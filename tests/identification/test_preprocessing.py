"""Anti-aliasing and resampling (seed paper Sec. IV.D) and the episode preparation of the
ARX and PEM entries.

Known answers: the target signal of a resampled episode must be its multisine definition
(Table 2) at the new sample times; the input band comes from the episode's forcing-function
definitions or from the caller, never from the paper's figures.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from identification.arx import arx_identify
from identification.checks import SignalError
from identification.errors import InputError
from identification.paper import RECOMMENDED_ORDERS
from identification.preprocessing import (
    input_omega,
    prepare_episode,
    resample_episode,
    resample_signals,
)


def test_resampling_keeps_input_frequencies(noise_free_episode) -> None:
    ep = resample_episode(noise_free_episode, 10.0)
    assert ep.dt == pytest.approx(0.1) and ep.metadata["resampled_to_hz"] == 10.0
    # 820 samples after resample_poly, 10 trimmed at each end (the filter's half length).
    assert ep.n_samples == 800 and ep.t[0] == pytest.approx(1.0)
    # ft is the target multisine; its samples at the new times must be the multisine
    # itself: the zero-phase filter passes 16.3 rad/s (0.52 of the new Nyquist) with
    # Kaiser-window ripple below 1e-3.
    ft = ep.run(0).ft
    assert_allclose(ft, noise_free_episode.target(ep.t), atol=1e-3 * np.abs(ft).max())
    # The same rate is no resampling at all.
    assert resample_episode(noise_free_episode, 100.0) is noise_free_episode


def test_resampling_below_the_input_bandwidth_is_refused(noise_free_episode) -> None:
    # Table 2's highest input frequency, 213 * 2 pi / 81.92 s = 16.34 rad/s, read from the
    # episode's forcing functions; 5 Hz has its Nyquist frequency at 15.7 rad/s.
    assert input_omega(noise_free_episode).max() == pytest.approx(16.337, abs=1e-3)
    with pytest.raises(InputError, match=r"below the highest input frequency 16\.34 rad/s"):
        resample_episode(noise_free_episode, 5.0)
    with pytest.raises(InputError, match="below the highest input frequency"):
        arx_identify(noise_free_episode, orders=RECOMMENDED_ORDERS, resample_to=4.0)
    with pytest.raises(InputError, match="positive sample rate"):
        resample_episode(noise_free_episode, -1.0)
    with pytest.raises(TypeError, match="rate must be a number"):
        resample_episode(noise_free_episode, "10")


def test_an_episode_without_forcing_functions_reads_its_band_from_the_recording(
    noise_free_episode,
) -> None:
    bare = dataclasses.replace(noise_free_episode, target=None, disturbance=None)
    assert input_omega(bare) is None
    # No fallback to the paper's 16.3 rad/s: the band comes from the lines recorded in ft and
    # fd (a CSV carries no definitions). Same band, so the same filter on the same samples.
    ref = resample_episode(noise_free_episode, 10.0)
    assert_allclose(resample_episode(bare, 10.0).u, ref.u, rtol=0, atol=0)
    with pytest.raises(InputError, match=r"below the highest input frequency 16\.34 rad/s"):
        resample_episode(bare, 5.0)
    # Recorded forcing functions without lines (noise): the caller must say what the band is.
    rng = np.random.default_rng(0)
    noisy = dataclasses.replace(
        bare, ft=rng.standard_normal(bare.ft.shape), fd=rng.standard_normal(bare.fd.shape)
    )
    with pytest.raises(InputError, match=r"no forcing-function definitions.*give max_input_omega"):
        resample_episode(noisy, 10.0)
    # arx_identify first needs the frequencies of its estimate: the same missing lines, named
    # as such (the default frequencies are the detected input frequencies).
    with pytest.raises(InputError, match=r"give no input frequencies.*give omega="):
        arx_identify(noisy, orders=RECOMMENDED_ORDERS, resample_to=10.0)
    # Given, it is checked like the definitions' band, and the signals are those resampled
    # with the definitions.
    w_max = float(input_omega(noise_free_episode).max())
    with pytest.raises(InputError, match=r"below the highest input frequency 40\.00 rad/s"):
        resample_episode(bare, 10.0, max_input_omega=40.0)
    with pytest.raises(InputError, match="max_input_omega must be a positive frequency"):
        resample_episode(bare, 10.0, max_input_omega=-1.0)
    ep = resample_episode(bare, 10.0, max_input_omega=w_max)
    assert_allclose(ep.u, ref.u, rtol=0, atol=0)
    fre = arx_identify(
        bare, orders=RECOMMENDED_ORDERS, resample_to=10.0, max_input_omega=w_max, omega=[1.0]
    )
    assert fre.settings["resample_to"] == 10.0 and fre.settings["dt"] == pytest.approx(0.1)


def test_prepare_episode_refuses_bad_frequencies(noise_free_episode) -> None:
    prepared = prepare_episode(noise_free_episode, omega=[3.0, 1.0])
    assert_allclose(prepared.omega, [1.0, 3.0]) and prepared.settings["dt"] == 0.01
    with pytest.raises(TypeError, match="episode must be an Episode"):
        prepare_episode({"u": [1, 2]})
    with pytest.raises(TypeError, match="episode must be an Episode"):
        arx_identify({"u": [1, 2]})
    with pytest.raises(InputError, match="above the Nyquist frequency"):
        prepare_episode(noise_free_episode, omega=[1.0, 400.0])
    with pytest.raises(InputError, match="positive frequencies"):
        prepare_episode(noise_free_episode, omega=[-1.0, 4.0])
    with pytest.raises(SignalError, match="the record is too short"):
        resample_signals({"u": np.ones(30)}, 0.01, 10.0)


def test_upsampling_is_refused(noise_free_episode) -> None:
    # 100 Hz recorded: 1000 Hz would only interpolate; the refusal names both rates.
    with pytest.raises(InputError, match=r"1000 Hz is above the recorded rate 100 Hz"):
        resample_episode(noise_free_episode, 1000.0)
    with pytest.raises(InputError, match="upsampling"):
        arx_identify(noise_free_episode, orders=RECOMMENDED_ORDERS, resample_to=200.0)
