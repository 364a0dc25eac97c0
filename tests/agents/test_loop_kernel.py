"""The compiled flight of the pilot model (agents.loop_kernel) against the environment's.

The reference is the step-by-step flight through ``RollTrackingVectorEnv`` (the pilot wrapped
in a plain function, so that :func:`agents.recording.fly` cannot take the kernel). Tolerance:
the kernel sums the pilot's product ``M z`` in column order where numpy's BLAS takes its own
order, so the signals agree to rounding, not bit for bit; the loop is stable, so the rounding
does not grow over the 11,000 samples (measured below 5e-15 of the signal's size; asserted at
1e-12).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from agents.loop_kernel import fly_pilot_model, supports
from agents.pilot_model import PilotModelPilot
from agents.recording import fly, record
from agents.remnant import unit_remnant
from identification.pilot_model import PilotModelParameters
from mlid_env.motion import Washout
from mlid_env.plant import Integrator
from mlid_env.task import TrackingTask

RTOL = 1e-12  # rounding of a reordered sum (module docstring)
STUDY_LIKE = TrackingTask(motion_cues=True, max_control=10.0)


def _pilot(task: TrackingTask, runs: int, params: PilotModelParameters | None = None):
    return PilotModelPilot(
        params, dt=task.dt, obs_names=task.obs_names, max_control=task.max_control, num_envs=runs
    )


def _stepwise(task: TrackingTask, runs: int, remnant, params=None) -> dict:
    pilot = _pilot(task, runs, params)
    return fly(task, lambda obs: pilot(obs), runs, reset=lambda: pilot.reset(remnant))


def _assert_close(got: dict, ref: dict) -> None:
    assert set(got) == set(ref)
    for name, r in ref.items():
        assert got[name].shape == r.shape, name
        scale = np.abs(r).max()
        np.testing.assert_allclose(got[name], r, rtol=0, atol=RTOL * scale, err_msg=name)


@pytest.mark.parametrize(
    "changes",
    [
        {},  # the paper's task: forcing, full motion
        {"motion_gain": 0.5, "target_scale": 0.5},  # a reduced-motion disturbance task
        {
            "target": STUDY_LIKE.target.scaled(0.0),
            "disturbance": STUDY_LIKE.disturbance.scaled(0.0),
        },
    ],
    ids=["paper", "half-motion", "quiet"],
)
def test_kernel_flies_the_environments_loop(changes) -> None:
    task = dataclasses.replace(STUDY_LIKE, **changes)
    runs = 7
    n = 0.3 * unit_remnant(np.random.default_rng(3), runs, task.total_steps, task.dt)
    ref = _stepwise(task, runs, n)
    got = fly_pilot_model(task, _pilot(task, runs), n, names=("ft", "fd", "e", "u", "x"))
    _assert_close(got, ref)
    assert np.abs(ref["u"]).max() > 1e-3  # the remnant (and the forcing) moved the loop


def test_kernel_of_another_pilot_and_a_short_remnant() -> None:
    # A slower pilot with lead and both feed-throughs; the remnant ends before the episode
    # (the steps beyond it get none, as PilotModelPilot.reset documents).
    params = PilotModelParameters(Kv=0.8, tau_vl=0.3, tau_v=0.22, Km=0.4, tau_m=0.15)
    runs = 3
    n = unit_remnant(np.random.default_rng(5), runs, STUDY_LIKE.total_steps // 2, STUDY_LIKE.dt)
    ref = _stepwise(STUDY_LIKE, runs, n, params)
    got = fly_pilot_model(
        STUDY_LIKE, _pilot(STUDY_LIKE, runs, params), n, names=("ft", "fd", "e", "u", "x")
    )
    _assert_close(got, ref)


def _counting(monkeypatch) -> list[int]:
    """Count the calls of the kernel's flight made by agents.recording."""
    from agents import loop_kernel

    calls: list[int] = []
    real = loop_kernel.fly_pilot_model

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(loop_kernel, "fly_pilot_model", counted)
    return calls


def test_record_takes_the_kernel_for_a_pilot_at_rest_only(monkeypatch) -> None:
    calls = _counting(monkeypatch)
    task, runs = STUDY_LIKE, 2
    n = unit_remnant(np.random.default_rng(7), runs, task.total_steps, task.dt)
    pilot = _pilot(task, runs)
    ep = record(task, pilot, runs, reset=lambda: pilot.reset(n))
    assert calls == [1]  # the kernel flew it
    ref = _stepwise(task, runs, n)
    assert calls == [1]  # the wrapped pilot: the environment
    _assert_close({k: getattr(ep, k).T for k in ref}, ref)
    # a pilot that has taken a step is not at rest: the environment flies it, bit for bit
    # as the wrapped pilot with the same history
    moved, wrapped = _pilot(task, runs), _pilot(task, runs)
    obs = np.zeros((runs, len(task.obs_names)))
    moved.control(obs)
    wrapped.control(obs)
    assert not moved.at_rest()
    a = fly(task, moved, runs)
    b = fly(task, lambda o: wrapped(o), runs)
    assert calls == [1]
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])


@pytest.mark.parametrize(
    "changes",
    [
        {"washout": Washout(order=1, break_omega=1.0)},
        {"plant": Integrator(4.0)},
        {"error_rate": True},
        {"random_phases": True},
        {"motion_cues": False},
    ],
    ids=["washout", "integrator", "error-rate", "random-phases", "no-motion"],
)
def test_unsupported_tasks_are_refused_and_flown_by_the_environment(changes) -> None:
    task = dataclasses.replace(STUDY_LIKE, **changes)
    assert not supports(task)
    pilot = PilotModelPilot(
        dt=task.dt,
        obs_names=(*task.obs_names, "roll_rate") if not task.motion_cues else task.obs_names,
        max_control=task.max_control,
    )
    with pytest.raises(ValueError, match=r"agents\.recording\.record|roll_rate"):
        fly_pilot_model(task, pilot, np.zeros((0, 1)))


def test_record_flies_an_unsupported_task_and_a_mismatched_pilot_step_by_step(monkeypatch) -> None:
    calls = _counting(monkeypatch)
    washout = dataclasses.replace(STUDY_LIKE, washout=Washout(order=1, break_omega=1.0))
    pilot = _pilot(washout, 1)
    ep = record(washout, pilot, 1, reset=pilot.reset)
    assert calls == [] and np.abs(ep.u).max() > 0  # flown, by the environment
    # a pilot reading its observation in another layout than the task's is not the kernel's
    other = PilotModelPilot(
        dt=STUDY_LIKE.dt,
        obs_names=("roll_rate", "e", "roll_acceleration"),
        max_control=STUDY_LIKE.max_control,
    )
    record(STUDY_LIKE, other, 1, reset=other.reset)
    assert calls == []


def test_a_remnant_that_is_not_finite_is_refused() -> None:
    task = STUDY_LIKE
    n = np.zeros((task.total_steps, 2))
    n[100, 1] = np.nan
    with pytest.raises(ValueError, match="remnant must be finite"):
        fly_pilot_model(task, _pilot(task, 2), n)


def test_an_action_that_is_not_finite_is_refused() -> None:
    # A pilot whose arithmetic gives NaN (its output row poisoned: the saturating loop itself
    # keeps every finite pilot's actions finite): the flight stops with the error the
    # step-by-step flight's check_action gives, not with NaN signals.
    task = STUDY_LIKE
    pilot = _pilot(task, 1)
    pilot._M = pilot._M.copy()
    pilot._M[-1, 0] = np.nan
    n = unit_remnant(np.random.default_rng(1), 1, task.total_steps, task.dt)
    with pytest.raises(ValueError, match="NaN or infinite"):
        fly_pilot_model(task, pilot, n)
    with pytest.raises(ValueError, match="action must be finite"):
        fly(task, lambda obs: pilot(obs), 1, reset=lambda: pilot.reset(n))


def test_one_compiled_flight_serves_read_only_and_writable_remnants() -> None:
    from agents import loop_kernel

    task = STUDY_LIKE
    n = unit_remnant(np.random.default_rng(2), 2, 300, task.dt)
    fly_pilot_model(task, _pilot(task, 2), n)
    frozen = n.copy()
    frozen.flags.writeable = False
    fly_pilot_model(task, _pilot(task, 2), frozen[:, ::1])
    fly_pilot_model(task, _pilot(task, 2), np.asfortranarray(n))
    assert len(loop_kernel._fly.signatures) == 1


def test_bad_arguments_are_refused() -> None:
    task = STUDY_LIKE
    pilot = _pilot(task, 2)
    with pytest.raises(ValueError, match=r"remnant must have shape \(steps, 2\)"):
        fly_pilot_model(task, pilot, np.zeros((10, 3)))
    with pytest.raises(ValueError, match="names must be among"):
        fly_pilot_model(task, pilot, np.zeros((0, 2)), names=("e", "y"))
    swapped = PilotModelPilot(
        dt=task.dt,
        obs_names=("roll_rate", "e", "roll_acceleration"),
        max_control=task.max_control,
        num_envs=2,
    )
    with pytest.raises(ValueError, match="at observation indices 1, 0"):
        fly_pilot_model(task, swapped, np.zeros((0, 2)))
    with pytest.raises(ValueError, match=r"built for dt=0\.02"):
        fly_pilot_model(
            task, PilotModelPilot(dt=0.02, max_control=10.0, num_envs=2), np.zeros((0, 2))
        )
