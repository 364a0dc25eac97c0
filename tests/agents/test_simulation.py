"""Monte Carlo simulation of the pilot model: superposition, steady state, remnant scaling."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from agents.closed_loop import slowest_time_constant
from agents.pilot_model import PilotModelPilot
from agents.remnant import unit_remnant
from agents.simulation import (
    RemnantRatioError,
    iter_pilot_model_chunks,
    noise_settle_time,
    record,
    simulate_pilot_model,
    steady_state_run_in,
)
from identification import PilotModelParameters
from mlid_env import PAPER_DISTURBANCE
from mlid_env.task import TrackingTask

#: Table 1 with a canal lag twice as slow (slowest time constant 10.9 s instead of 5.86 s).
SLOW = PilotModelParameters(tau_v2=12.0)


def test_superposition_equals_a_literal_flight() -> None:
    # The fast path (deterministic part + g * remnant response) must equal flying the loop
    # with the scaled remnant: linear loop, so only rounding differs (1e-12 of the signal).
    runs, seed, r = 3, 11, 0.1
    ep = simulate_pilot_model(runs, remnant_ratio=r, seed=seed, steady_state=False)
    task = TrackingTask(motion_cues=True)
    n0 = unit_remnant(np.random.default_rng(seed), runs, task.total_steps, task.dt)
    g = ep.n[:, 0] / n0[task.run_in_steps]
    pilot = PilotModelPilot(num_envs=runs)
    literal = record(task, pilot, runs, reset=lambda: pilot.reset(n0 * g))
    for name in ("ft", "fd", "e", "u", "x"):
        scale = np.abs(getattr(literal, name)).max()
        assert_allclose(getattr(ep, name), getattr(literal, name), atol=1e-12 * scale, err_msg=name)


def test_window_time_base_and_forcing_definitions(noise_free_episode) -> None:
    ep = noise_free_episode
    assert ep.n_samples == 8192 and ep.dt == 0.01 and ep.t[0] == 0.0
    # The stored multisines are expressed in the window's time base: they regenerate ft, fd.
    assert_allclose(ep.target(ep.t), ep.ft[0], atol=1e-12)
    assert_allclose(ep.disturbance(ep.t), ep.fd[0], atol=1e-12)


def test_transient_after_the_papers_run_in_and_steady_state_start() -> None:
    """After 8.08 s from rest the slowest mode still carries a transient; the steady start not.

    The slowest mode has decayed only to ``e^{-8.08 s / 5.86 s} = 25 %`` of its start after the
    run-in, so a transient of percents of the signal remains at the input frequencies (its
    size is pinned in ``tests/regression``). The steady-state start equals a run-in two
    periods longer than the paper's to 1e-9 (its tolerance).
    """
    from_rest = simulate_pilot_model(1, remnant_ratio=0.0, steady_state=False)
    steady = simulate_pilot_model(1, remnant_ratio=0.0, steady_state=True)
    k = PAPER_DISTURBANCE.k
    dev = np.abs(np.fft.rfft(from_rest.e[0])[k] / np.fft.rfft(steady.e[0])[k] - 1)
    assert dev.max() > 0.01
    long_task = TrackingTask(run_in=8.08 + 2 * 81.92)
    long = simulate_pilot_model(1, remnant_ratio=0.0, steady_state=False, task=long_task)
    assert_allclose(long.u, steady.u, atol=1e-9 * np.abs(steady.u).max())


def test_lead_times_follow_the_slowest_mode() -> None:
    # Table 1, T = 5.86 s: e^{-t/T} < 1e-9 needs t > 20.7 T = 121 s, i.e. two forcing periods
    # after the 8.08 s run-in; the remnant's variance transient e^{-2t/T} < 1e-4 needs 27.0 s,
    # 18.9 s after the run-in, rounded up to 20 s.
    task = TrackingTask()
    assert slowest_time_constant() == pytest.approx(5.857, abs=1e-3)
    assert steady_state_run_in(task) == pytest.approx(8.08 + 2 * 81.92)
    assert noise_settle_time(task) == 20.0
    # tau_v2 = 12 s, T = 10.85 s: 20.7 T = 225 s, three periods; 4.6 T - 8.08 s = 42 s -> 50 s.
    assert steady_state_run_in(task, params=SLOW) == pytest.approx(8.08 + 3 * 81.92)
    assert noise_settle_time(task, params=SLOW) == 50.0
    # A run-in past the settling needs none.
    assert noise_settle_time(TrackingTask(run_in=40.0)) == 0.0


@pytest.mark.slow  # RL training or flights / long simulations: make test-slow
def test_steady_state_start_of_a_slower_pilot() -> None:
    # The computed run-in puts the slower pilot in its periodic steady state too: a run-in one
    # period longer changes u by less than the 1e-9 tolerance.
    steady = simulate_pilot_model(1, remnant_ratio=0.0, params=SLOW)
    longer = TrackingTask(run_in=8.08 + 4 * 81.92)
    long = simulate_pilot_model(1, remnant_ratio=0.0, steady_state=False, params=SLOW, task=longer)
    assert_allclose(long.u, steady.u, atol=1e-9 * np.abs(steady.u).max())


@pytest.mark.parametrize(("r", "definition"), [(0.1, "n"), (0.3, "contribution")])
def test_remnant_power_ratio_per_run(r: float, definition: str) -> None:
    # Per-run scaling is exact by construction (closed-form gain); the test checks that the
    # recorded signals carry it, run by run, to rounding (1e-9 relative).
    ep = simulate_pilot_model(200, remnant_ratio=r, seed=4, remnant_definition=definition)
    if definition == "n":
        ratio = ep.n.var(axis=1) / ep.u.var(axis=1)
    else:
        det = simulate_pilot_model(1, remnant_ratio=0.0)
        ratio = (ep.u - det.u).var(axis=1) / ep.u.var(axis=1)
    assert_allclose(ratio, r, rtol=1e-9)


def test_remnant_ratio_limit_of_this_loop() -> None:
    # With var(n) = r var(u) the remnant's own response bounds r: E var(n)/E var(u_n) is
    # about 0.36 for Table 1 (the loop amplifies the remnant up to 4.1x near 4.3 rad/s).
    # r = 0.3 is beyond that bound in some realisations, r = 0.5 in all of them.
    with pytest.raises(RemnantRatioError, match="not reachable in every run"):
        simulate_pilot_model(200, remnant_ratio=0.3, seed=4)
    with pytest.raises(RemnantRatioError, match="not reachable even on average"):
        simulate_pilot_model(2, remnant_ratio=0.5, seed=4, remnant_scaling="ensemble")


def test_ensemble_scaling_sets_the_expected_ratio() -> None:
    # One gain for all runs from the expected variances: E var(n) / E var(u) = r. Ratio of
    # the 300-run means is within 3 % (sampling: var estimates of low-pass noise over 82 s
    # scatter by ~13 % per run, so the mean of 300 by ~1 %, plus the window-mean removal).
    ep = simulate_pilot_model(300, remnant_ratio=0.1, seed=5, remnant_scaling="ensemble")
    ratio_of_means = ep.n.var(axis=1).mean() / ep.u.var(axis=1).mean()
    assert ratio_of_means == pytest.approx(0.1, rel=0.03)
    assert ep.n.var(axis=1).std() > 0  # runs scatter, unlike per-run scaling


@pytest.mark.slow  # RL training or flights / long simulations: make test-slow
def test_chunks_concatenate_to_the_same_result_and_seed_repeats() -> None:
    whole = simulate_pilot_model(6, remnant_ratio=0.1, seed=7, chunk_size=4)
    again = simulate_pilot_model(6, remnant_ratio=0.1, seed=7, chunk_size=4)
    np.testing.assert_array_equal(whole.u, again.u)
    chunked = list(iter_pilot_model_chunks(6, remnant_ratio=0.1, seed=7, chunk_size=4))
    assert [c.n_runs for c in chunked] == [4, 2]
    for name in ("e", "u", "x", "n", "ft", "fd"):
        joined = np.concatenate([getattr(c, name) for c in chunked])
        np.testing.assert_array_equal(joined, getattr(whole, name), err_msg=name)
    other = simulate_pilot_model(6, remnant_ratio=0.1, seed=8, chunk_size=4)
    assert not np.array_equal(other.n, whole.n)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"runs": 0}, ValueError, "runs must be a positive integer"),
        ({"runs": 2.5}, ValueError, "runs must be a positive integer"),
        ({"remnant_ratio": 1.2}, ValueError, r"remnant_ratio must be in \[0, 0.9\]"),
        ({"remnant_ratio": "0.1"}, TypeError, "remnant_ratio must be a number"),
        ({"remnant_scaling": "global"}, ValueError, "remnant_scaling must be"),
        ({"remnant_definition": "u"}, ValueError, "remnant_definition must be"),
        ({"task": TrackingTask(random_phases=True)}, ValueError, "random_phases must be False"),
        ({"task": TrackingTask(max_control=0.05)}, ValueError, "raise TrackingTask.max_control"),
        ({"remnant_level": 0.1}, TypeError, "unexpected keyword argument 'remnant_level'"),
    ],
)
def test_simulation_bad_input(kwargs, error, match) -> None:
    args = {"runs": 2, "remnant_ratio": 0.1, **kwargs}
    with pytest.raises(error, match=match):
        simulate_pilot_model(**args)
