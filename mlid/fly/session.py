"""A person's experiment session: instructions, countdown, run-in, measurement, rest.

For every condition of a protocol (:mod:`mlid.experiment.protocol`) and every trial, the
session shows the instructions (first trial), a countdown, flies the trial in real time
(:mod:`mlid.fly.realtime`: run-in, then the measurement window, Nieuwenhuizen et al. (2008),
Sec. VI.A) and shows a rest screen with the trial's RMS error and the keys: ``SPACE`` next
trial, ``R`` repeat this one, ``ESC`` end the session. ``ESC`` during a trial aborts it.

**Files.** Each trial is written atomically (:meth:`identification.episode.Episode.save`)
as soon as it ends, so a crash loses at most the trial in progress:
``OUT/<subject>/<condition>/<subject>_<condition>_t<NN>.npz`` holds a complete trial's
measurement window in the :class:`~identification.episode.Episode` format (``mlid
experiment``'s recorded subjects and ``mlid compare`` read it as it is). Trials that are not
usable go to ``.../rejected/`` with their status in the name and the metadata: ``aborted``
(``ESC``, window closed, device unplugged: everything flown from the trial's start, run-in
included), ``invalid`` (timing broke, :class:`~mlid.fly.realtime.TimingLimits`; flown again)
and ``repeated`` (``R``). A session started again skips the trials already on disk.

**Metadata** (``Episode.metadata``): subject, condition, trial, status, the device and its
mapping, the display (gain, refresh rate, size), the timing statistics and every step's
input time stamp, and the motion: a desk has none, so ``motion["motion_gain"]`` is 0 (the
trial *is* the no-motion condition, whatever the protocol asks) and
``motion["protocol_motion_gain"]`` is the protocol's.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from identification.episode import Episode
from mlid.experiment.protocol import Condition, ExperimentProtocol
from mlid.experiment.runner import build_task
from mlid.fly.display import Display, FlyError, UiEvent
from mlid.fly.inputs import DeviceLostError, InputDevice
from mlid.fly.realtime import (
    Clock,
    FastClock,
    HybridClock,
    TimingLimits,
    TimingStats,
    run_steps,
    timing_stats,
)
from mlid_env.roll_tracking import RollTrackingEnv
from mlid_env.task import TrackingTask

__all__ = [
    "INSTRUCTIONS",
    "STATUSES",
    "SessionResult",
    "TrialResult",
    "check_out_dir",
    "desk_task",
    "fly_trial",
    "run_session",
    "trial_path",
]

#: Trial statuses: usable, or kept in ``rejected/``.
STATUSES = ("complete", "aborted", "invalid", "repeated")

INSTRUCTIONS = [
    "Keep the horizon level with the aircraft symbol.",
    "The horizon shows your error: roll it back.",
    "Fly with the stick (or mouse) only.",
    "SPACE: start   ESC: end the session",
]


def desk_task(protocol: ExperimentProtocol, condition: Condition) -> TrackingTask:
    """The task a person at a desk flies: the condition's, without motion.

    The person sees only ``e`` (no motion cues in the observation) and feels nothing
    (``motion_gain = 0``); the forcing functions, their scale factors and the plant are the
    condition's.
    """
    task = build_task(protocol, condition)
    return dataclasses.replace(task, motion_cues=False, motion_gain=0.0, washout=None)


def trial_path(out: Path, subject: str, condition: str, trial: int, status: str = "complete",
               attempt: int = 1) -> Path:  # fmt: skip
    """Where a trial's file goes (see the module notes)."""
    folder = Path(out) / subject / condition
    stem = f"{subject}_{condition}_t{trial:02d}"
    if status == "complete":
        return folder / f"{stem}.npz"
    return folder / "rejected" / f"{stem}_{status}_a{attempt}.npz"


def check_out_dir(out: str | Path) -> Path:
    """``out``, created if needed and checked writable (a probe file), before any trial.

    Raises
    ------
    FlyError
        If it cannot be created or written.
    """
    path = Path(out)
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".mlid-fly-probe-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise FlyError(
            f"--out {str(path)!r}: cannot write trial files there ({exc.strerror or exc}); "
            "choose a folder you can write to"
        ) from None
    return path


@dataclass(frozen=True, eq=False)
class TrialResult:
    """One flown trial.

    Attributes
    ----------
    subject, condition : str
    trial : int
        1-based.
    status : str
        One of :data:`STATUSES`.
    reason : str
        Why it is not complete ("" if complete).
    rms_e : float
        RMS of ``e`` over what was recorded [rad].
    timing : TimingStats
    episode : Episode or None
        What was written (``None`` if fewer than two steps were flown).
    path : Path or None
        The file.
    actions : ndarray
        The normalised control ``a`` of every flown step [-].
    """

    subject: str
    condition: str
    trial: int
    status: str
    reason: str
    rms_e: float
    timing: TimingStats
    episode: Episode | None
    path: Path | None
    actions: np.ndarray


def _window(ms: Any, t0: float) -> Any:
    """``ms`` with the time origin moved to ``t0`` [s] (the measurement window's start)."""
    return ms.with_phase(np.mod(ms.phase + ms.omega * t0, 2 * np.pi))


class _Flight:
    """The per-step work of one trial: poll, sample, step, store; and the idle drawing."""

    def __init__(self, task: TrackingTask, device: InputDevice, display: Display, clock: Clock):
        self.task, self.device, self.display, self.clock = task, device, display, clock
        self.env = RollTrackingEnv(task=task)
        obs, _ = self.env.reset()
        self.e_shown = float(obs[0])
        device.observe(self.e_shown)
        n = task.total_steps
        self.rows = {k: np.empty(n) for k in ("ft", "fd", "e", "u", "x", "a")}
        self.reason = ""

    def step(self, k: int, stamp: float) -> bool:
        for ev in self.display.poll():  # also updates SDL's joystick state
            if self._aborts(ev):
                return False
        try:
            a = self.device.command()
        except DeviceLostError as exc:
            self.reason = f"device unplugged: {exc}"
            return False
        obs, _, _, _, info = self.env.step(np.array([a]))
        for key in ("ft", "fd", "e", "u", "x"):
            self.rows[key][k] = info[key]
        self.rows["a"][k] = a
        self.e_shown = float(obs[0])
        self.device.observe(self.e_shown)
        return True

    def _aborts(self, ev: UiEvent) -> bool:
        if ev.kind == "quit":
            self.reason = "window closed"
        elif ev.kind == "key" and ev.key == "escape":
            self.reason = "ESC pressed"
        elif ev.kind == "device-removed" and ev.device == self.device.instance_id:
            self.reason = "device unplugged (SDL: joystick removed)"
        return bool(self.reason)

    def idle(self, due: float) -> None:
        now = self.clock.now()
        # Draw only with 3 ms to spare before the next step (a frame takes well under 1 ms).
        if due - now > 0.003 and self.display.frame_due(now):
            self.display.draw_error(self.e_shown)


def fly_trial(
    task: TrackingTask,
    device: InputDevice,
    display: Display,
    *,
    clock: Clock | None = None,
    limits: TimingLimits | None = None,
    metadata: dict[str, Any] | None = None,
) -> TrialResult:
    """Fly one trial (run-in and measurement) in real time; nothing is written.

    Parameters
    ----------
    task : TrackingTask
        The condition (:func:`desk_task`).
    device : InputDevice
        Sampled once per step.
    display : Display
    clock : Clock, optional
        :class:`~mlid.fly.realtime.HybridClock` by default; ``FastClock`` for a scripted
        trial without waiting.
    limits : TimingLimits, optional
    metadata : dict, optional
        Subject, condition, trial and whatever else the file should hold.

    Returns
    -------
    TrialResult
        ``status`` ``"complete"``, ``"invalid"`` (timing) or ``"aborted"``; ``path`` None.
    """
    clock = clock or HybridClock()
    flight = _Flight(task, device, display, clock)
    display.draw_error(flight.e_shown)
    record = run_steps(task.total_steps, task.dt, flight.step, clock, flight.idle)
    timing = timing_stats(record.lateness, task.dt, clock.name, limits)
    n = record.stamps.size - (0 if record.completed else 1)  # the aborting step did not fly
    meta = dict(metadata or {})
    if record.completed and timing.valid:
        status, reason = "complete", ""
    elif record.completed:
        status, reason = "invalid", f"timing broke: {timing.reason}"
    else:
        status, reason = "aborted", flight.reason
    n0 = task.run_in_steps if record.completed else 0
    sl = slice(n0, n)
    sig = {k: flight.rows[k][sl] for k in ("ft", "fd", "e", "u", "x")}
    rms = float(np.sqrt(np.mean(sig["e"] ** 2))) if n > n0 else float("nan")
    meta.update(
        {
            "pilot": "person",
            "status": status,
            "reason": reason,
            "window": "measurement" if record.completed else "trial from its start (run-in too)",
            "steps_flown": int(n),
            "rms_e": rms,
            "device": device.describe(),
            "display": {
                "gain": display.gain,
                "refresh_hz": display.refresh_hz,
                "size_px": display.size,
                "driver": display.driver,
            },
            "timing": timing.to_dict(),
            "timestamps_s": np.round(record.stamps[:n] - record.t0, 7).tolist(),
            "task": task.to_dict(),
        }
    )
    episode = None
    if n - n0 >= 2:
        t0 = n0 * task.dt
        episode = Episode(
            t=task.dt * np.arange(n - n0),
            dt=task.dt,
            target=_window(task.target_forcing, t0),
            disturbance=_window(task.disturbance_forcing, t0),
            metadata=meta,
            **sig,
        )
    return TrialResult(
        str(meta.get("subject", "")), str(meta.get("condition", "")), int(meta.get("trial", 0)),
        status, reason, rms, timing, episode, None, flight.rows["a"][:n].copy(),
    )  # fmt: skip


@dataclass(frozen=True)
class SessionResult:
    """What a session flew and wrote.

    Attributes
    ----------
    out : Path
    subject : str
    trials : tuple of TrialResult
        Every attempt, in order (rejected ones included).
    skipped : tuple of Path
        Complete trials found on disk and not flown again.
    ended_by : str
        ``"done"``, ``"ESC"``, ``"window closed"`` or ``"device unplugged"``.
    """

    out: Path
    subject: str
    trials: tuple[TrialResult, ...]
    skipped: tuple[Path, ...]
    ended_by: str

    def complete(self) -> list[TrialResult]:
        """The usable trials."""
        return [t for t in self.trials if t.status == "complete"]


class _Keys:
    """Answers to the session's screens: scripted (a list of key names) or the person's."""

    def __init__(self, display: Display, script: Sequence[str] | None) -> None:
        self.display = display
        self.script: Iterator[str] | None = None if script is None else iter(script)

    def wait(self, lines: list[str], allowed: tuple[str, ...]) -> str:
        """Show ``lines``; the first allowed key, or ``"quit"`` if the window is closed."""
        self.display.text(lines)
        if self.script is not None:
            key = next(self.script, "escape")
            return key if key in (*allowed, "quit") else "escape"
        while True:
            for ev in self.display.poll():
                if ev.kind == "quit":
                    return "quit"
                if ev.kind == "key" and ev.key in allowed:
                    return ev.key
            self.display.wait_ms(15)


def _countdown(display: Display, clock: Clock, seconds: int) -> str:
    """Show ``seconds``, ..., 1 (a second each on a wall clock); ``"quit"`` if closed."""
    for left in range(seconds, 0, -1):
        display.text([f"Get ready: {left}"], e=0.0)
        end = clock.now() + 1.0
        while not isinstance(clock, FastClock) and clock.now() < end:
            if any(ev.kind == "quit" for ev in display.poll()):
                return "quit"
            display.wait_ms(10)
    return ""


def _write(result: TrialResult, out: Path, attempt: int) -> TrialResult:
    """Write ``result`` (its episode, or a note if none) under its name; the result with path."""
    path = trial_path(out, result.subject, result.condition, result.trial, result.status, attempt)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        if result.episode is not None:
            result.episode.save(path)
        else:  # fewer than two steps: a note, so that the attempt is on record
            from identification.atomic import atomic_write_text
            from identification.jsonio import dumps

            path = path.with_suffix(".json")
            atomic_write_text(path, dumps({"status": result.status, "reason": result.reason}))
    except OSError as exc:
        raise FlyError(
            f"cannot write the trial file {str(path)!r}: {exc.strerror or exc}"
        ) from None
    return dataclasses.replace(result, path=path)


def _rest_lines(r: TrialResult, last: bool) -> list[str]:
    head = f"Trial {r.trial} of {r.condition}: RMS error {np.degrees(r.rms_e):.2f} deg"
    if r.status == "invalid":
        head = f"Trial {r.trial}: the timing broke; it will be flown again"
    elif r.status == "aborted":
        head = f"Trial {r.trial} aborted ({r.reason})"
    go = "SPACE: finish" if last else "SPACE: next trial"
    return [head, "Rest a moment.", f"{go}   R: repeat this trial   ESC: end the session"]


def run_session(
    protocol: ExperimentProtocol,
    subject: str,
    out: str | Path,
    device: InputDevice,
    display: Display,
    *,
    conditions: Sequence[str] | None = None,
    trials: int | None = None,
    clock: Clock | None = None,
    limits: TimingLimits | None = None,
    keys: Sequence[str] | None = None,
    countdown: int = 3,
) -> SessionResult:
    """Fly a person's session: every (or the named) condition x ``trials`` trials.

    Parameters
    ----------
    protocol : ExperimentProtocol
    subject : str
        The person's identifier (file names; letters, digits, ``-``, ``_``).
    out : path
        The session's folder (checked writable first).
    device, display
    conditions : sequence of str, optional
        The conditions to fly (all, in the protocol's order, by default).
    trials : int, optional
        Trials per condition (the protocol's by default).
    clock, limits
        As :func:`fly_trial`.
    keys : sequence of str, optional
        Scripted answers to the screens (``"space"``, ``"r"``, ``"escape"``), in order; the
        person's keys by default.
    countdown : int
        Seconds of countdown before each trial.

    Returns
    -------
    SessionResult
    """
    # Long function: the session's screens and trial sequence read best in one place.
    if not subject or any(ch in subject for ch in "/\\ ") or subject.startswith("."):
        raise FlyError(f"--subject {subject!r}: use letters, digits, '-' or '_'")
    out = check_out_dir(out)
    clock = clock or HybridClock()
    chosen = [protocol.condition(c) for c in conditions] if conditions else protocol.conditions
    n_trials = trials or protocol.trials
    answer = _Keys(display, keys)
    done: list[TrialResult] = []
    skipped: list[Path] = []
    attempt = 0
    plan = [(c, i) for c in chosen for i in range(1, n_trials + 1)]
    todo = []
    for c, i in plan:
        path = trial_path(out, subject, c.name, i)
        (skipped if path.is_file() else todo).append(path if path.is_file() else (c, i))
    if todo and answer.wait(INSTRUCTIONS, ("space", "escape")) != "space":
        return SessionResult(out, subject, (), tuple(skipped), "ESC")
    j = 0
    while j < len(todo):
        c, i = todo[j]
        if _countdown(display, clock, countdown) == "quit":
            return SessionResult(out, subject, tuple(done), tuple(skipped), "window closed")
        meta = {"subject": subject, "condition": c.name, "trial": i,
                "protocol": str(protocol.source), "factors": dict(c.factors),
                "motion": {"desk": True, "motion_gain": 0.0,
                           "protocol_motion_gain": c.motion_gain}}  # fmt: skip
        attempt += 1
        result = fly_trial(
            desk_task(protocol, c), device, display, clock=clock, limits=limits, metadata=meta
        )
        result = _write(result, out, attempt)
        done.append(result)
        if result.status == "aborted" and result.reason.startswith(("window", "device")):
            ended = "window closed" if result.reason.startswith("window") else "device unplugged"
            return SessionResult(out, subject, tuple(done), tuple(skipped), ended)
        key = answer.wait(_rest_lines(result, j == len(todo) - 1), ("space", "r", "escape"))
        if key == "r" and result.status == "complete":
            moved = trial_path(out, subject, c.name, i, "repeated", attempt)
            moved.parent.mkdir(parents=True, exist_ok=True)
            result.path.replace(moved)  # type: ignore[union-attr]
            done[-1] = dataclasses.replace(result, status="repeated", path=moved)
        if key in ("escape", "quit"):
            return SessionResult(out, subject, tuple(done), tuple(skipped), "ESC")
        if result.status == "complete" and key != "r":
            j += 1
    _write_subject_table(out, subject, protocol, chosen)
    return SessionResult(out, subject, tuple(done), tuple(skipped), "done")


def _write_subject_table(
    out: Path, subject: str, protocol: ExperimentProtocol, conditions: Sequence[Condition]
) -> Path:
    """``OUT/<subject>/subject.toml``: the ``[[subjects]]`` table that loads these trials."""
    from identification.atomic import atomic_write_text

    lines = [
        f"# Add to {protocol.source.name} to analyse {subject}'s trials with mlid experiment",
        "# (paths relative to the protocol's folder: adjust, or use absolute ones).",
        "[[subjects]]",
        f'name = "{subject}"',
        'kind = "recorded"',
        "[subjects.files]",
    ]
    folder = (out / subject).resolve()
    lines += [f'{c.name} = "{folder / c.name}/{subject}_{c.name}_t*.npz"' for c in conditions]
    return atomic_write_text(out / subject / "subject.toml", "\n".join(lines) + "\n")
