"""The batched limitation blocks against known answers (delays, histories, Eq. (20), noise)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from agents.rl import limitations as chain
from agents.rl.interface import PilotInterface
from agents.rl.limitations import Limitations, SecondOrderLag


def test_delay_and_history_lines() -> None:
    line = chain.DelayLine(3, 1, 1)
    out = [line.reset(np.array([[0.0]]))[0, 0]] + [line(np.array([[k]]))[0, 0] for k in range(1, 8)]
    assert out == [0, 0, 0, 0, 1, 2, 3, 4]  # three samples late, the first value held
    hist = chain.HistoryLine(2, 3, 1)
    hist.reset(np.array([0.0]))
    past = [hist(np.array([float(k)]))[0].tolist() for k in range(1, 8)]
    assert past[-1] == [4.0, 1.0]  # at k = 7: e[k-3], e[k-6]


def _eq20(omega: np.ndarray, wn: float = 12.0, zeta: float = 0.3) -> np.ndarray:
    return wn**2 / (wn**2 - omega**2 + 2j * zeta * wn * omega)


def test_neuromuscular_filter_is_eq_20_at_the_prewarped_frequency() -> None:
    # Known answer of the prewarped bilinear map s = c (z - 1)/(z + 1), c = wn / tan(wn dt/2):
    # on the unit circle s = j c tan(w dt / 2), so the discrete filter at w is exactly
    # Eq. (20) at w_warp = c tan(w dt / 2) (= wn at wn). The discrete response is measured by
    # driving the filter with a multisine on the DFT grid: the second of two periods is
    # periodic (the transient decays as e^{-zeta wn t}, e^-295 after one period), so its DFT
    # ratio is the response to rounding (1e-9).
    dt, n = 0.01, 8192
    lag = SecondOrderLag(12.0, 0.3, dt, 1)
    k = np.array([3, 20, 100, 156, 250, 400])  # 0.23 to 30.7 rad/s
    omega = 2 * np.pi * k / (n * dt)
    t = dt * np.arange(2 * n)
    u = np.sin(np.outer(t, omega) + np.arange(k.size)).sum(axis=1)
    y = np.array([lag(np.array([uk]))[0] for uk in u])
    measured = np.fft.rfft(y[n:])[k] / np.fft.rfft(u[n:])[k]
    c = 12.0 / np.tan(12.0 * dt / 2)
    assert_allclose(measured, _eq20(c * np.tan(omega * dt / 2)), rtol=1e-9)
    assert_allclose(lag.frf(omega, dt), measured, rtol=1e-9)
    # Unit DC gain: after 3 s the envelope exp(-zeta omega_nm t) of the step is down to 2e-5.
    lag.reset()
    step = [lag(np.array([0.3]))[0] for _ in range(300)]
    assert_allclose(step[-1], 0.3, rtol=1e-4)


def test_neuromuscular_discretisation_error_stated_in_the_module() -> None:
    # The module docstring's figures follow from the warping alone: within 0.05 % and
    # 0.06 deg of Eq. (20) up to 12 rad/s at dt = 0.01 s (0.048 % near 7.7 rad/s, 0.054 deg).
    lag = SecondOrderLag(12.0, 0.3, 0.01, 1)
    omega = np.linspace(0.1, 12.0, 200)
    ratio = lag.frf(omega, 0.01) / _eq20(omega)
    assert np.abs(np.abs(ratio) - 1).max() < 5e-4
    assert np.abs(np.degrees(np.angle(ratio))).max() < 0.06


def test_noise_source_is_stationary_at_the_start() -> None:
    # Every run starts in the stationary state: the variance over many runs of the first
    # sample equals that of a late one. 4000 runs: the variance estimate scatters by
    # sqrt(2 / 4000) = 2.2 %; 10 % is four and a half of those.
    src = chain.NoiseSource(0.04, "remnant", 0.01, 4000, chain.noise_rng(1))
    src.reset()
    first = src()
    for _ in range(2000):
        late = src()
    assert_allclose(first.std(), 0.04, rtol=0.10)
    assert_allclose(late.std(), 0.04, rtol=0.10)


def test_bad_limitations_are_refused() -> None:
    with pytest.raises(ValueError, match=r"observation_delay must be finite and >= 0; got -0\.1"):
        Limitations(observation_delay=-0.1)
    with pytest.raises(ValueError, match=r"motor_noise_kind must be one of \('remnant', 'white'\)"):
        Limitations(motor_noise=0.1, motor_noise_kind="pink")
    with pytest.raises(ValueError, match=r"omega_nm = 400\.0 rad/s is at or above the Nyquist"):
        SecondOrderLag(400.0, 0.3, 0.01, 1)
    with pytest.raises(ValueError, match="the error history needs 'e' in the observation"):
        PilotInterface(obs_names=("roll_rate",), dt=0.01, max_control=1.0, history_length=2)
    with pytest.raises(ValueError, match=r"unknown limitation\(s\) \['gain'\]"):
        Limitations.from_dict({"gain": 2.0})


def test_interface_chain_order(all_on: Limitations) -> None:
    # Delay before history, Hnm before noise: with the noise and the lag off the action passes
    # unchanged; the history holds the *delayed* error.
    lim = Limitations(observation_delay=0.02)
    iface = PilotInterface(lim, obs_names=("e",), dt=0.01, max_control=2.0, history_length=1)
    first = iface.reset(np.array([[1.0]]))
    assert first.tolist() == [[1.0, 1.0]]
    seen = [iface.observe(np.array([[v]]))[0].tolist() for v in (2.0, 3.0, 4.0)]
    # e two samples late (the first value held), then the perceived e one sample earlier.
    assert seen == [[1.0, 1.0], [1.0, 1.0], [2.0, 1.0]]
    assert iface.act(np.array([0.25])).tolist() == [[0.25]]
    noisy = PilotInterface(all_on, obs_names=("e",), dt=0.01, max_control=2.0, seed=0)
    noisy.reset(np.array([[0.0]]))
    a = noisy.act(np.array([0.0]))
    assert_allclose(a[0, 0], noisy.last_noise[0] / 2.0, rtol=1e-15)  # Hnm(0 input) = 0
