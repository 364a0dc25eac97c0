"""Window selection and period detection (identification.window).

Lab-style records are built here, not by the project's simulator: 60 Hz, a 20 s base period,
45 s trials (a 5 s run-in, then two periods), target and disturbance sums of sines on
interleaved harmonics of 0.05 Hz with random phases, an integrator plant under a
proportional pilot (Euler steps written in the test), quantisation and noise on the recorded
forcing functions. The window's known answers follow from the construction (start 5 s, 2400
samples, the record's last samples); the paper's data are the conftest fixtures (81.92 s at
100 Hz).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from identification import Episode, Multisine
from identification.errors import InputError
from identification.window import (
    SAMPLE_TOL,
    WindowError,
    WindowInfo,
    detect_period,
    repeat_error,
    select_window,
)

FS, PERIOD, TRIAL, RUN_IN = 60.0, 20.0, 45.0, 5.0
K_TARGET = [2, 5, 9, 15, 23, 37]  # harmonics of 0.05 Hz, interleaved with the disturbance's
K_DIST = [3, 7, 11, 17, 27, 41]


def _designs(seed: int = 0, period: float = PERIOD) -> tuple[Multisine, Multisine]:
    rng = np.random.default_rng(seed)
    kt, kd = np.array(K_TARGET), np.array(K_DIST)
    target = Multisine(kt, 0.5 / (1 + kt / 10), rng.uniform(0, 2 * np.pi, kt.size), period)
    dist = Multisine(kd, np.full(kd.size, 0.2), rng.uniform(0, 2 * np.pi, kd.size), period)
    return target, dist


def lab_trial(
    *,
    runs: int = 1,
    duration: float = TRIAL,
    noise: float = 0.0,
    digits: int | None = None,
    seed: int = 0,
    period: float = PERIOD,
    with_definitions: bool = False,
) -> Episode:
    """A lab-style trial: integrator plant, gain-2 pilot, forcing noise and rounding."""
    target, dist = _designs(seed, period)
    dt = 1 / FS
    t = dt * np.arange(round(duration * FS))
    rng = np.random.default_rng(seed + 1)

    def recorded(f: np.ndarray) -> np.ndarray:
        f = f + noise * f.std() * rng.standard_normal(f.shape)
        return f if digits is None else np.round(f, digits)

    ft, fd = recorded(target(t)), recorded(dist(t))
    x = np.zeros((runs, t.size))
    u = np.zeros((runs, t.size))
    for j in range(t.size - 1):  # x' = u + fd, u = 2 (ft - x) + remnant
        u[:, j] = 2.0 * (ft[j] - x[:, j]) + 0.05 * rng.standard_normal(runs)
        x[:, j + 1] = x[:, j] + dt * (u[:, j] + fd[j])
    u[:, -1] = 2.0 * (ft[-1] - x[:, -1])
    defs = {"target": target, "disturbance": dist} if with_definitions else {}
    sig = {"ft": ft, "fd": fd, "e": ft - x, "u": u, "x": x}
    if runs == 1:
        sig = {k: v if v.ndim == 1 else v[0] for k, v in sig.items()}
    return Episode(t=t, dt=dt, **sig, **defs)


# ----------------------------------------------------------------------------- detect_period
def test_repeat_error_is_its_definition() -> None:
    # The FFT form against the sums of the definition written out (module docstring), at
    # every lag; 1e-7: the FFT's rounding of an exact repeat (sqrt of ~1e-15).
    f = np.sin(2 * np.pi * np.arange(4000) / 1000) + 0.3 * np.cos(2 * np.pi * np.arange(4000) / 130)
    g = f - f.mean()
    direct = [
        np.sqrt(
            np.sum((g[L:] - g[: g.size - L]) ** 2)
            / (np.sum(g[L:] ** 2) + np.sum(g[: g.size - L] ** 2))
        )
        for L in range(1, 3900)
    ]
    assert_allclose(repeat_error(f)[1:3900], direct, atol=1e-7)


def test_repeat_error_of_one_sine() -> None:
    # One sine of 1000 samples: r = sqrt(2) at half a period (f(t + P/2) = -f(t), whatever
    # the overlap) and 0 at the period, both to the FFT's rounding (1e-7).
    r = repeat_error(np.sin(2 * np.pi * np.arange(4000) / 1000))
    assert_allclose(r[[0, 500, 1000, 1500, 2000]], [0, np.sqrt(2), 0, np.sqrt(2), 0], atol=1e-7)


@pytest.mark.parametrize(
    ("noise", "digits"),
    [(0.0, None), (0.0, 10), (0.0, 3), (0.01, 4), (0.05, None), (0.15, 2)],
)
def test_lab_period_is_detected_under_noise_and_quantisation(noise: float, digits) -> None:
    # The designed period is 1200 samples; detection returns it exactly (a whole number of
    # samples), with noise up to 15 % of each forcing function's rms and rounding to 2 digits.
    ep = lab_trial(noise=noise, digits=digits)
    assert detect_period(ep.ft, ep.fd, ep.dt) == 1200 * ep.dt


def test_detection_on_runs_and_other_seeds() -> None:
    for seed in range(5):
        ep = lab_trial(runs=3, seed=seed, noise=0.02)
        assert detect_period(ep.ft, ep.fd, ep.dt) == 1200 * ep.dt


def test_paper_period_is_detected(noise_free_episode: Episode) -> None:
    # The paper's forcing functions (Table 2) over two periods of its steady-state window:
    # 8192 samples at 100 Hz, 81.92 s.
    ft, fd = (np.tile(getattr(noise_free_episode, s), 2) for s in ("ft", "fd"))
    assert detect_period(ft, fd, 0.01) == 8192 * 0.01


def test_fractional_period_is_placed_between_samples() -> None:
    # A period of 1200.3 samples: the parabola through r^2 places it to within 0.01 samples
    # (r^2 is quadratic in a small shift; only the signals' curvature over a sample remains).
    ep = lab_trial(period=20.005)
    assert detect_period(ep.ft, ep.fd, ep.dt) * FS == pytest.approx(1200.3, abs=0.01)


@pytest.mark.parametrize(
    ("case", "match"),
    [
        ("short", r"do not repeat within a record of 15 s"),
        ("one period", r"do not repeat within a record of 20 s: the smallest repeat error"),
        ("tiny", r"do not repeat within a record of 0.55 s: it holds at most one period"),
        ("not harmonics", r"smallest repeat error is .* above 0\.25\. They are not periodic"),
        ("noise", r"smallest repeat error is .* above 0\.25"),
    ],
)
def test_no_period_is_refused(case: str, match: str) -> None:
    ep = lab_trial()
    t, fd = ep.t, ep.fd
    ft = {
        "short": ep.ft,
        "one period": ep.ft,
        "tiny": ep.ft,  # 33 samples: no lag overlaps the 32 samples a test needs
        "not harmonics": np.sin(0.1 * np.pi * t) + np.sin(0.1 * np.pi * np.sqrt(2) * t),
        "noise": np.random.default_rng(3).standard_normal(t.size),
    }[case]
    n = {"short": 900, "one period": 1200, "tiny": 33}.get(case, t.size)
    with pytest.raises(WindowError, match=match):
        detect_period(ft[:n], fd[:n], ep.dt)


def test_detect_period_bad_arguments() -> None:
    ep = lab_trial()
    with pytest.raises(WindowError, match="as many samples"):
        detect_period(ep.ft, ep.fd[:-1], ep.dt)
    with pytest.raises(WindowError, match="ft is constant"):
        detect_period(np.ones(ep.n_samples), ep.fd, ep.dt)
    with pytest.raises(WindowError, match="dt must be positive"):
        detect_period(ep.ft, ep.fd, 0.0)
    assert issubclass(WindowError, InputError)


# ----------------------------------------------------------------------------- select_window
def _check_lab_window(ep: Episode, window: Episode, info: WindowInfo, source: str) -> None:
    # Known by construction: 45 s at 60 Hz = 2700 samples, the last two periods = 2400, the
    # first 300 samples (5 s) dropped; the window's signals are the record's last samples.
    assert info == WindowInfo(
        start=5.0, period=20.0, periods=2, samples=2400, dropped=300, source=source
    )
    for name, sig in ep.signals().items():
        assert_array_equal(getattr(window, name), sig[..., 300:])
    assert_allclose(window.t, np.arange(2400) / FS, atol=1e-12)  # t from 0, rounding only
    assert window.metadata["window"] == info.to_dict()


def test_window_with_a_given_period() -> None:
    ep = lab_trial(noise=0.01, digits=4)
    window, info = select_window(ep, period=20.0)
    _check_lab_window(ep, window, info, "given")


def test_window_with_a_detected_period() -> None:
    ep = lab_trial(runs=2, noise=0.01, digits=4)
    window, info = select_window(ep)
    _check_lab_window(ep, window, info, "detected")


def test_window_from_definitions_shifts_their_phases() -> None:
    # The definitions describe the record from t = 0; in the window (t from 0 at 5 s) the
    # shifted definitions give the window's samples (noise free: to rounding, 1e-12).
    ep = lab_trial(with_definitions=True)
    window, info = select_window(ep)
    _check_lab_window(ep, window, info, "definitions")
    assert_allclose(window.target(window.t), window.ft, atol=1e-12)
    assert_allclose(window.disturbance(window.t), window.fd, atol=1e-12)
    assert window.target.period == 20.0 and ep.target is not None


def test_window_lines_fall_on_bins() -> None:
    # The reason for the window: over two whole periods the designed lines are DFT bins 2k,
    # and with no noise no other bin holds power (to rounding: 1e-9 of the line power).
    ep = lab_trial()
    window, _ = select_window(ep)
    power = np.abs(np.fft.rfft(window.ft)) ** 2
    lines = 2 * np.array(K_TARGET)
    assert set(np.flatnonzero(power > 1e-9 * power.max())) == set(lines.tolist())
    # The whole 45 s record (not whole periods) leaks: power at many bins.
    leaked = np.abs(np.fft.rfft(ep.ft)) ** 2
    assert np.count_nonzero(leaked > 1e-9 * leaked.max()) > 10 * lines.size


def test_fewer_periods_than_fit() -> None:
    ep = lab_trial()
    window, info = select_window(ep, period=20.0, periods=1)
    assert (info.periods, info.samples, info.dropped, info.start) == (1, 1200, 1500, 25.0)
    assert_array_equal(window.u, ep.u[-1200:])


def test_paper_window_is_the_whole_record(noise_free_episode: Episode, paper_runs: Episode) -> None:
    # The paper's episodes are one period, 81.92 s at 100 Hz, with their definitions.
    for ep in (noise_free_episode, paper_runs):
        window, info = select_window(ep)
        assert info == WindowInfo(0.0, 81.92, 1, 8192, 0, "definitions")
        assert_array_equal(window.u, ep.u)
        assert window.target == ep.target  # start 0: definitions unchanged


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"duration": 15.0, "period": 20.0}, r"15 s\) is shorter than one forcing period \(20 s\)"),
        ({"duration": 45.0, "period": 20.01}, r"2401\.2000 samples .* within 0\.1 samples"),
    ],
)
def test_window_refusals_of_the_record(kwargs: dict, match: str) -> None:
    period = kwargs.pop("period")
    ep = lab_trial(**kwargs)
    with pytest.raises(WindowError, match=match):
        select_window(ep, period=period)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"periods": 3}, r"holds 2 whole period\(s\) of 20 s; asked for 3"),
        ({"periods": 0}, r"periods must be a whole number >= 1; got 0"),
        ({"periods": 1.5}, r"periods must be a whole number >= 1; got 1\.5"),
        ({"period": -1.0}, r"period must be positive and finite \[s\]; got -1\.0"),
        ({"period": 10.0, "defs": True}, r"period=10 s differs from the 20 s of the episode's"),
    ],
)
def test_window_refusals_of_the_arguments(kwargs: dict, match: str) -> None:
    ep = lab_trial(with_definitions=kwargs.pop("defs", False))
    with pytest.raises(WindowError, match=match):
        select_window(ep, **{"period": 20.0, **kwargs})


def test_detected_period_not_whole_samples_is_refused() -> None:
    # Detected 1200.3 samples: two periods are 2400.6 samples, beyond SAMPLE_TOL.
    assert SAMPLE_TOL == 0.1
    with pytest.raises(WindowError, match=r"not a whole number to within 0\.1 samples"):
        select_window(lab_trial(period=20.005))


def test_definitions_of_two_periods_use_the_common_one() -> None:
    # Target on a 40 s period (its k doubled on 20 s is the same signal), disturbance on 20 s:
    # the common period is 40 s, so the 45 s trial holds one.
    target, dist = _designs()
    ep = lab_trial()
    long_target = Multisine(2 * target.k, target.amplitude, target.phase, 40.0)
    ep2 = Episode(**{**ep.signals(), "t": ep.t, "dt": ep.dt}, target=long_target, disturbance=dist)
    _, info = select_window(ep2)
    assert (info.period, info.periods, info.dropped) == (40.0, 1, 300)
    odd = Multisine(target.k, target.amplitude, target.phase, 20.0 * np.sqrt(2))
    ep3 = Episode(**{**ep.signals(), "t": ep.t, "dt": ep.dt}, target=odd, disturbance=dist)
    with pytest.raises(WindowError, match="no common period"):
        select_window(ep3)
