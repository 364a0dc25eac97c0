"""``mlid fly``: a whole session headless (SDL dummy driver) with scripted input.

A short protocol (a 10 s forcing period from the designer, 2 s run-in) flown with the fast
clock (:class:`mlid.fly.FastClock`) records what a real-time trial with the same input would;
the real-time loop itself is checked on a 2.5 s trial.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pygame")

from mlid.fly import (
    AXIS_STEP,
    Display,
    FastClock,
    FlyError,
    HybridClock,
    NoJoystickError,
    ScriptedDevice,
    calibrate,
    fly_trial,
    headless,
    open_device,
    quantise_axis,
    run_session,
)
from mlid.fly.realtime import TimingLimits, run_steps, timing_stats
from mlid.fly.session import desk_task, trial_path

headless()

PROTOCOL = """
[experiment]
name = "desk"
trials = 2
[task]
run_in = 2.0
forcing = "design.json"
[[conditions]]
name = "DF"
target_scale = 0.5
motion_gain = 1.0
[[conditions]]
name = "DR"
target_scale = 0.5
motion_gain = 0.5
[[subjects]]
name = "M"
kind = "pilot-model"
[subjects.parameters.all]
Kv = 0.18
tau_vl = 1.18
tau_v = 0.2
Km = 0.0
tau_m = 0.23
zeta_nm = 0.28
omega_nm = 9.42
[subjects.parameters.DF]
[subjects.parameters.DR]
"""


@pytest.fixture(scope="module")
def protocol(tmp_path_factory):
    from identification.design import design_forcing
    from mlid.experiment import load_protocol

    folder = tmp_path_factory.mktemp("protocol")
    design_forcing(period=10.0, lines=5, band=(0.7, 10.0), phases="schroeder").save(
        folder / "design.json"
    )
    (folder / "desk.toml").write_text(PROTOCOL)
    return load_protocol(folder / "desk.toml")


@pytest.fixture
def display():
    """A fresh window per test: pygame has one, and a closed one is gone for all."""
    d = Display(size=200)
    yield d
    d.close()


def _trace(n: int, seed: int = 0) -> np.ndarray:
    """A stick trace: a smoothed random walk within [-0.3, 0.3] (values of any sign)."""
    rng = np.random.default_rng(seed)
    w = np.cumsum(rng.standard_normal(n)) * 0.01
    return 0.3 * np.tanh(w)


def _offline(task, actions):
    """The env flown offline with ``actions``: its info signals of every step."""
    from mlid_env.roll_tracking import RollTrackingEnv

    env = RollTrackingEnv(task=task)
    env.reset()
    rows = {k: [] for k in ("ft", "fd", "e", "u", "x")}
    for a in actions:
        *_, info = env.step(np.array([a]))
        for k in rows:
            rows[k].append(info[k])
    return {k: np.array(v) for k, v in rows.items()}


# An open-loop stick trace lets the double integrator drift far: the recording's "looks like
# degrees" warning is right about it and beside the point here.
@pytest.mark.filterwarnings("ignore::identification.checks.SignalWarning")
def test_whole_session_equals_env_flown_offline_bit_for_bit(protocol, display, tmp_path):
    trace = _trace(10_000)
    device = ScriptedDevice(trace, display=display)
    result = run_session(
        protocol, "P1", tmp_path, device, display, clock=FastClock(), keys=["space"] * 10,
        countdown=0,
    )  # fmt: skip
    assert result.ended_by == "done"
    assert [(t.condition, t.trial, t.status) for t in result.trials] == [
        ("DF", 1, "complete"), ("DF", 2, "complete"), ("DR", 1, "complete"), ("DR", 2, "complete")
    ]  # fmt: skip
    from identification.episode import Episode

    offset = 0
    for t in result.trials:
        task = desk_task(protocol, protocol.condition(t.condition))
        n = task.total_steps
        # The input path: SDL's 16-bit quantisation of each sample, computed here independently.
        actions = np.round(trace[offset : offset + n] * 32768) / 32768
        offset += n
        offline = _offline(task, actions)
        loaded = Episode.load(t.path)
        assert t.path == trial_path(tmp_path, "P1", t.condition, t.trial)
        for k in ("ft", "fd", "e", "u", "x"):
            # Bit for bit: the session flies the same env with the same inputs.
            np.testing.assert_array_equal(loaded.signals()[k], offline[k][task.run_in_steps :])
        np.testing.assert_array_equal(t.actions, actions)
        assert loaded.n_samples == task.measurement_steps
        meta = loaded.metadata
        assert meta["subject"] == "P1" and meta["condition"] == t.condition
        assert meta["status"] == "complete" and meta["pilot"] == "person"
        assert meta["display"]["gain"] == display.gain
        assert meta["device"]["kind"] == "scripted"
        assert meta["device"]["resolution"] == AXIS_STEP
        assert meta["motion"] == {
            "desk": True,
            "motion_gain": 0.0,
            "protocol_motion_gain": protocol.condition(t.condition).motion_gain,
        }
        assert meta["task"]["motion_gain"] == 0.0
        timing = meta["timing"]
        assert timing["steps"] == n and timing["late_steps"] == 0 and timing["valid"]
        assert {"mean_s", "p99_s", "max_s"} <= set(timing)
        # The fast clock samples every step exactly on time: stamps are k dt after step 0.
        np.testing.assert_allclose(meta["timestamps_s"], task.dt * np.arange(n), atol=1e-9)
    subject_table = (tmp_path / "P1" / "subject.toml").read_text()
    assert 'kind = "recorded"' in subject_table and "P1_DR_t*.npz" in subject_table


def test_session_resumes_and_repeat_key_keeps_the_repeated_trial(protocol, display, tmp_path):
    keys = ["space", "r", "space", "space"]  # instructions, repeat t1, next, finish
    device = ScriptedDevice(_trace(20_000, 1), display=display)
    first = run_session(
        protocol, "P2", tmp_path, device, display, conditions=["DF"], clock=FastClock(),
        keys=keys, countdown=0,
    )  # fmt: skip
    statuses = [(t.trial, t.status) for t in first.trials]
    assert statuses == [(1, "repeated"), (1, "complete"), (2, "complete")]
    assert first.trials[0].path.parent.name == "rejected" and first.trials[0].path.is_file()
    # Started again, the session skips what is on disk and flies nothing.
    again = run_session(
        protocol, "P2", tmp_path, device, display, conditions=["DF"], clock=FastClock(),
        keys=[], countdown=0,
    )  # fmt: skip
    assert again.trials == () and len(again.skipped) == 2


def test_escape_ends_the_session_and_keeps_what_was_flown(protocol, display, tmp_path):
    device = ScriptedDevice(_trace(5000, 2), display=display)
    result = run_session(
        protocol, "P3", tmp_path, device, display, clock=FastClock(), keys=["space", "escape"],
        countdown=0,
    )  # fmt: skip
    assert result.ended_by == "ESC" and len(result.complete()) == 1


def test_device_unplugged_mid_trial_aborts_and_keeps_the_file(protocol, display, tmp_path):
    device = ScriptedDevice(_trace(5000, 3), unplug_at=150, display=display)
    result = run_session(
        protocol, "P4", tmp_path, device, display, clock=FastClock(), keys=["space"], countdown=0
    )
    (trial,) = result.trials
    assert result.ended_by == "device unplugged"
    assert trial.status == "aborted" and "unplugged" in trial.reason
    assert trial.path.parent.name == "rejected" and trial.path.is_file()
    from identification.episode import Episode

    kept = Episode.load(trial.path)
    assert kept.n_samples == 150  # steps 0-149 flew; the 151st found the device gone
    assert kept.metadata["status"] == "aborted" and kept.metadata["steps_flown"] == 150


def test_joystick_removed_event_aborts_the_trial(protocol, display, tmp_path):
    device = ScriptedDevice(_trace(5000, 4), display=display)
    device.instance_id = 7
    task = desk_task(protocol, protocol.condition("DF"))
    display.post("device-removed", device=7)  # SDL's JOYDEVICEREMOVED for this stick
    trial = fly_trial(task, device, display, clock=FastClock())
    assert trial.status == "aborted" and "removed" in trial.reason
    assert trial.episode is None  # removed before the first step: nothing to record


def test_window_closed_mid_trial_aborts_and_keeps_the_file(protocol, display, tmp_path):
    device = ScriptedDevice(_trace(5000, 5), close_window_at=300, display=display)
    result = run_session(
        protocol, "P5", tmp_path, device, display, clock=FastClock(), keys=["space"], countdown=0
    )
    (trial,) = result.trials
    assert result.ended_by == "window closed" and trial.reason == "window closed"
    # The close event is posted during sample 300 and seen at the next step's poll.
    assert trial.episode.n_samples == 301 and trial.path.is_file()


def test_unwritable_output_folder_is_refused_before_any_trial(protocol, display, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    device = ScriptedDevice([0.0], display=display)
    with pytest.raises(FlyError, match=r"--out .*cannot write trial files there"):
        run_session(protocol, "P6", blocker / "out", device, display, clock=FastClock(), keys=[])
    assert device.samples == 0
    if os.geteuid() != 0:  # root writes anywhere: the permission case needs a normal user
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        with pytest.raises(FlyError, match="cannot write trial files there"):
            run_session(protocol, "P6", locked, device, display, clock=FastClock(), keys=[])


def test_no_joystick_gives_a_clear_message_offering_the_mouse(display):
    with pytest.raises(NoJoystickError, match=r"no joystick or gamepad found.*--input mouse"):
        open_device("joystick", display, 0.01)
    mouse = open_device("mouse", display, 0.01)
    assert -1.0 <= mouse.command() <= 1.0


def test_no_joystick_on_the_command_line(protocol, tmp_path, capsys):
    from mlid.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["fly", "--protocol", str(protocol.source), "--subject", "P7", "--out",
              str(tmp_path), "--size", "100"])  # fmt: skip
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("mlid: error: no joystick or gamepad found") and "--input mouse" in err


def test_calibration_takes_the_centre_of_the_raw_axis(display):
    device = ScriptedDevice([0.05] * 40, display=display)
    mapping = calibrate(display, device, frames=40)
    assert mapping.centre == pytest.approx(quantise_axis(0.05), abs=0)  # the mean of equal values
    assert device.command() == pytest.approx(0.0, abs=0)


def _horizon_angle(pixels: np.ndarray) -> float:
    """The horizon's angle [rad] from the pixels: the first ground pixel of every column,
    a line fitted through them (image coordinates, y down)."""
    from mlid_env.rendering import _GROUND

    ground = np.all(pixels == _GROUND, axis=-1)
    w = ground.shape[1]
    ys, xs = [], []
    for c in range(w):
        if w // 5 - 2 <= c <= w - w // 5 + 2:
            continue  # the wings cover the horizon there
        rows = np.flatnonzero(ground[:, c])
        if rows.size and rows[0] > 0:
            ys.append(rows[0])
            xs.append(c)
    slope = np.polyfit(xs, ys, 1)[0]
    return float(np.arctan(slope))


@pytest.mark.parametrize("e", [0.1, -0.05, 0.0])
def test_saved_frame_shows_the_horizon_at_the_angle_of_the_error(display, tmp_path, e):
    pygame = pytest.importorskip("pygame")
    big = Display(size=400, gain=3.0)
    big.draw_error(e)
    path = big.save_frame(tmp_path / "frame.png")
    pixels = pygame.surfarray.array3d(pygame.image.load(str(path))).swapaxes(0, 1)
    # The horizon is rolled by gain * e (positive e: clockwise on screen, y down). Tolerance:
    # edge pixels fitted over ~160 columns spread over 400 pixels: slope error < 1/100 rad.
    assert _horizon_angle(pixels) == pytest.approx(3.0 * e, abs=0.01)
    # The env's numpy frame (mlid_env.rendering.compensatory_frame) shows the same angle.
    from mlid_env.rendering import compensatory_frame

    assert _horizon_angle(compensatory_frame(e, size=400)) == pytest.approx(3.0 * e, abs=0.01)


def test_timing_statistics_known_answers():
    lat = np.array([0.0, 0.001, 0.002, 0.012, 0.0])
    s = timing_stats(lat, 0.01, "hybrid", TimingLimits(late_share=0.5, max_late=0.1))
    assert s.mean == pytest.approx(0.003) and s.max == 0.012 and s.late == 1 and s.valid
    assert s.p99 == pytest.approx(np.percentile(lat, 99))
    strict = timing_stats(lat, 0.01, "hybrid", TimingLimits(late_share=0.1, max_late=0.1))
    assert not strict.valid and "1 of 5 steps later than dt" in strict.reason
    stall = timing_stats(np.array([0.0, 0.2]), 0.01, "hybrid", TimingLimits(late_share=1.0))
    assert not stall.valid and "200.0 ms late" in stall.reason


def test_fast_clock_steps_exactly_on_time():
    seen = []
    rec = run_steps(50, 0.01, lambda k, t: seen.append((k, t)) or True, FastClock())
    assert rec.completed and [k for k, _ in seen] == list(range(50))
    np.testing.assert_array_equal(rec.lateness, 0.0)  # virtual time jumps to each due time


def test_real_time_trial_records_its_timing(display):
    """A 2.5 s trial in real time (hybrid wait): stamps, lateness and statistics agree."""
    from identification.multisine import Multisine
    from mlid_env.task import TrackingTask

    task = TrackingTask(
        target=Multisine([1, 3], [0.02, 0.01], period=2.0),
        disturbance=Multisine([2, 5], [0.02, 0.01], period=2.0),
        run_in=0.5,
    )
    trial = fly_trial(task, ScriptedDevice(_trace(300)), display, clock=HybridClock())
    meta = trial.episode.metadata
    stamps = np.array(meta["timestamps_s"])
    lateness = stamps - task.dt * np.arange(task.total_steps)
    # A step is never sampled before it is due (the wait returns at or after the due time);
    # the stamps are rounded to 1e-7 s in the file.
    assert lateness.min() >= -1e-7
    # The statistics are those of the recorded stamps (to the file's rounding).
    assert meta["timing"]["mean_s"] == pytest.approx(lateness.mean(), abs=1e-7)
    assert meta["timing"]["max_s"] == pytest.approx(lateness.max(), abs=1e-7)
    assert meta["timing"]["clock"] == "hybrid" and meta["timing"]["steps"] == 250
    # The loop keeps pace on average (a shared machine may delay single steps).
    assert meta["timing"]["mean_s"] < task.dt


def test_render_mode_human_draws_a_window():
    from mlid_env.roll_tracking import RollTrackingEnv

    env = RollTrackingEnv(render_mode="human", run_in=0.05)
    env.reset()
    for _ in range(3):
        env.step(np.array([0.1]))
    assert env.metadata["render_fps"] == 100 and env._window is not None
    env.close()
    assert env._window is None


def test_scripted_person_is_identified_as_the_pilot_model_within_the_quantisation(
    protocol, display
):
    """The pilot model's control fed through the input path (16-bit axis) vs flown directly.

    Desk trials have no motion, so the pilot model has ``Km = 0``. With one remnant
    realisation for both, the two flights differ only by the axis quantisation ``q``
    (uniform, step ``AXIS_STEP``; in ``u`` ``max_control * AXIS_STEP = 6.1e-5``, std
    ``sigma_q = step / sqrt(12)``), which enters the loop as a remnant would.
    """
    from agents.pilot_model import PilotModelPilot
    from agents.simulation import record
    from identification.pilot_model import PilotModelParameters
    from identification.pipeline import identify

    task = desk_task(protocol, protocol.condition("DF"))
    params = dataclasses.replace(PilotModelParameters(), Km=0.0)

    # One remnant realisation for both flights (white, std 0.02: about a fifth of u's).
    remnant = 0.02 * np.random.default_rng(0).standard_normal((task.total_steps, 1))

    def pilot():
        p = PilotModelPilot(params, dt=task.dt, obs_names=("e",), max_control=task.max_control)
        p.reset(remnant)
        return p

    person_pilot = pilot()
    device = ScriptedDevice(lambda e: float(person_pilot.control([e])[0]) / task.max_control)
    person = fly_trial(task, device, display, clock=FastClock()).episode
    direct_pilot = pilot()
    direct = record(task, direct_pilot, 1, reset=lambda: direct_pilot.reset(remnant)).run(0)
    assert not np.array_equal(person.u, direct.u)  # the quantisation is there
    direct_id = identify(direct, "default")
    orders = direct_id.arx.estimate.settings["orders"]
    person_id = identify(person, "default", arx_orders=tuple(orders.values()))
    direct_id = identify(direct, "default", arx_orders=tuple(orders.values()))
    sigma_q = task.max_control * AXIS_STEP / np.sqrt(12)
    n = person.n_samples
    k = np.round(direct_id.omega * person.duration / (2 * np.pi)).astype(int)
    U = np.abs(np.fft.rfft(direct.u))[k]
    # The effect of q on Hpe at an input line: its DFT coefficient (rms sigma_q sqrt(n)) over
    # the control's, |dH| / |H| ~ sigma_q sqrt(n) / |U|. Tolerance 10x that: the closed loop
    # amplifies a signal injected at u up to ~4x near its resonance (docs/decisions.md, the
    # remnant), and 2.5x covers the tail of the coefficient's magnitude over 10 lines.
    effect = sigma_q * np.sqrt(n) / U
    for method in ("fc", "arx"):
        a, b = person_id.estimate(method).Hpe, direct_id.estimate(method).Hpe
        rel = np.abs(a - b) / np.abs(b)
        assert np.all(rel < 10 * effect), (method, rel / effect)


def test_review_and_compare_read_the_session_unchanged(protocol, display, tmp_path):
    from agents.pilot_model import PilotModelPilot
    from identification.pilot_model import PilotModelParameters
    from mlid.cli import main

    task = desk_task(protocol, protocol.condition("DF"))
    rng = np.random.default_rng(0)
    person_pilot = PilotModelPilot(
        dataclasses.replace(PilotModelParameters(), Km=0.0), obs_names=("e",)
    )
    noise = iter(0.01 * rng.standard_normal(100_000))
    device = ScriptedDevice(lambda e: float(person_pilot.control([e])[0]) / 2 + next(noise))
    run_session(
        protocol, "P8", tmp_path, device, display, conditions=["DF"], clock=FastClock(),
        keys=["space"] * 5, countdown=0,
    )  # fmt: skip
    assert main(["fly", "--review", str(tmp_path)]) == 0
    review = json.loads((tmp_path / "review.json").read_text())
    assert review[0]["condition"] == "DF" and review[0]["trials"] == 2
    assert (tmp_path / "review_DF.png").is_file()
    files = sorted(str(p) for p in (tmp_path / "P8" / "DF").glob("*.npz"))
    assert main(["compare", *files, "--out", str(tmp_path / "cmp"), "--quiet"]) == 0
    assert Path(tmp_path / "cmp").is_dir()
    assert task.measurement_steps == 1000


def test_a_session_is_analysed_by_mlid_experiment_as_a_recorded_subject(
    protocol, display, tmp_path
):
    """Straight to analysis: the session's files, named in the protocol by the
    subject.toml snippet the session writes, are a recorded subject of ``mlid experiment``:
    every condition's trials are loaded (the files' own signals, by construction) and
    identified by the protocol's recipe."""
    from identification.episode import Episode
    from mlid.experiment import load_protocol, run_experiment

    # A "person": the pilot model's proportional part on the error shown, through the stick.
    device = ScriptedDevice(lambda e: float(np.clip(0.6 * e, -1, 1)), display=display)
    run_session(
        protocol, "P9", tmp_path, device, display, clock=FastClock(), keys=["space"] * 10,
        countdown=0,
    )  # fmt: skip
    snippet = (tmp_path / "P9" / "subject.toml").read_text()
    text = (protocol.source.read_text() + "\n" + snippet).replace(
        'forcing = "design.json"', f'forcing = "{protocol.source.parent / "design.json"}"'
    )
    path = tmp_path / "with_person.toml"
    path.write_text(text)
    from mlid.experiment.runner import run_cells

    person = load_protocol(path)
    run = run_cells(person, tmp_path / "exp", workers=1, progress=False)
    cells = [c for c in run if c.subject == "P9"]
    assert sorted(c.condition for c in cells) == ["DF", "DR"]
    for c in cells:
        files = sorted((tmp_path / "P9" / c.condition).glob("*.npz"))
        assert len(files) == 2 and c.source == "recorded"
        np.testing.assert_array_equal(np.atleast_2d(c.episode.u)[0], Episode.load(files[0]).u)
    analysis = run_experiment(person, tmp_path / "exp", workers=1)
    done = [c for c in analysis.cells if c.subject == "P9"]
    assert len(done) == 2 and all(c.identification.fc is not None for c in done)
