"""The real-time loop: the simulation steps at exactly ``dt`` of wall time.

A person flies the task at 100 Hz (``dt = 0.01 s``, Nieuwenhuizen et al. (2008), Sec. V.A),
so step ``k`` of a trial is due at ``t0 + k dt`` on :func:`time.perf_counter`'s clock. Each
step samples the input *once*, records the time of that sample and its lateness (sample time
minus due time [s]); drawing happens between steps, when a frame is due and time is left
(:func:`run_steps`'s ``idle``), so it never moves a step.

The wait is *hybrid*: :func:`time.sleep` until :data:`SPIN_S` before the due time, then a
spin on ``perf_counter`` (a bare ``sleep`` overshoots by the scheduler's granularity: 50 us to
a few ms on Linux, up to 15.6 ms on Windows). :class:`SleepClock` is the bare-``sleep`` loop
the benchmark compares with; :class:`FastClock` runs a trial without waiting at all (virtual
time: the tests' "fast clock").

A trial whose timing broke is marked invalid (:class:`TimingLimits`): more than 0.1 % of its
steps later than one ``dt`` (a missed sample), or one step later than 0.1 s (10 samples: a
stall a person notices). Late steps are not skipped: the simulation stays on its sample
grid, the input of a late step is only sampled late.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "SPIN_S",
    "Clock",
    "FastClock",
    "HybridClock",
    "SleepClock",
    "StepRecord",
    "TimingLimits",
    "TimingStats",
    "run_steps",
    "timing_stats",
]

#: The spin before a step's due time [s]: sleep until then, spin after. 2 ms covers the
#: sleep overshoot of a loaded Linux machine (measured by ``benchmarks/bench_realtime.py``).
SPIN_S = 0.002


class Clock(Protocol):
    """What the loop needs of a clock: the time [s] and a wait until a time [s]."""

    name: str

    def now(self) -> float: ...

    def wait_until(self, t: float) -> None: ...


class HybridClock:
    """Wall time (``perf_counter``); waits by sleeping, then spinning the last ``spin`` s.

    Parameters
    ----------
    spin : float
        Spin time before the due time [s] (:data:`SPIN_S`).
    """

    name = "hybrid"

    def __init__(self, spin: float = SPIN_S) -> None:
        self.spin = float(spin)

    def now(self) -> float:
        """``time.perf_counter()`` [s]."""
        return time.perf_counter()

    def wait_until(self, t: float) -> None:
        """Return at ``t`` [s] or just after: sleep to ``t - spin``, spin the rest."""
        left = t - time.perf_counter()
        if left > self.spin:
            time.sleep(left - self.spin)
        while time.perf_counter() < t:
            pass


class SleepClock:
    """Wall time, waits with ``time.sleep`` alone (the baseline of the benchmark)."""

    name = "sleep"

    def now(self) -> float:
        """``time.perf_counter()`` [s]."""
        return time.perf_counter()

    def wait_until(self, t: float) -> None:
        """Sleep until ``t`` [s] (returns late by the sleep's overshoot)."""
        left = t - time.perf_counter()
        if left > 0:
            time.sleep(left)


class FastClock:
    """Virtual time: :meth:`wait_until` jumps to the due time; no step is ever late.

    A trial flown with it records exactly what a real-time trial with the same input would
    record, in as little time as the computation takes (the tests' "fast clock").
    """

    name = "fast"

    def __init__(self) -> None:
        self._t = 0.0

    def now(self) -> float:
        """The virtual time [s]."""
        return self._t

    def wait_until(self, t: float) -> None:
        """Advance the virtual time to ``t`` [s] (never backwards)."""
        self._t = max(self._t, t)


@dataclass(frozen=True)
class TimingLimits:
    """When a trial's timing counts as broken (the trial is then marked invalid).

    Attributes
    ----------
    late_share : float
        Largest share of steps later than one ``dt`` [-] (0.001: 9 of 9000).
    max_late : float
        Largest lateness of any step [s] (0.1 s, ten samples at 100 Hz).
    """

    late_share: float = 0.001
    max_late: float = 0.1


@dataclass(frozen=True)
class TimingStats:
    """Step lateness of one trial (sample time minus due time).

    Attributes
    ----------
    clock : str
        ``"hybrid"``, ``"sleep"`` or ``"fast"``.
    steps : int
    dt : float
        Step [s].
    mean, p99, max : float
        Lateness [s]: mean, 99th percentile, largest.
    late : int
        Steps later than one ``dt``.
    valid : bool
        Within :class:`TimingLimits`.
    reason : str
        Why not valid ("" when valid).
    limits : TimingLimits
    """

    clock: str
    steps: int
    dt: float
    mean: float
    p99: float
    max: float
    late: int
    valid: bool
    reason: str
    limits: TimingLimits

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, lateness in seconds (keys ``mean_s``, ``p99_s``, ``max_s``)."""
        return {
            "clock": self.clock,
            "steps": self.steps,
            "dt_s": self.dt,
            "mean_s": self.mean,
            "p99_s": self.p99,
            "max_s": self.max,
            "late_steps": self.late,
            "valid": self.valid,
            "reason": self.reason,
            "limits": {"late_share": self.limits.late_share, "max_late_s": self.limits.max_late},
        }

    def line(self) -> str:
        """One line for people: mean, p99, max in ms and the late steps."""
        return (
            f"lateness mean {1e3 * self.mean:.3f} ms, p99 {1e3 * self.p99:.3f} ms, max "
            f"{1e3 * self.max:.3f} ms, {self.late} of {self.steps} steps later than one dt"
        )


def timing_stats(
    lateness: NDArray[np.float64], dt: float, clock: str, limits: TimingLimits | None = None
) -> TimingStats:
    """Statistics of ``lateness`` [s] (one entry per step) against ``limits``."""
    limits = limits or TimingLimits()
    lat = np.asarray(lateness, dtype=float)
    if lat.size == 0:
        return TimingStats(clock, 0, dt, 0.0, 0.0, 0.0, 0, True, "", limits)
    late = int(np.count_nonzero(lat > dt))
    worst = float(lat.max())
    reason = ""
    if late > limits.late_share * lat.size:
        reason = (
            f"{late} of {lat.size} steps later than dt={dt:g} s (limit "
            f"{100 * limits.late_share:g} %)"
        )
    elif worst > limits.max_late:
        reason = f"a step {1e3 * worst:.1f} ms late (limit {1e3 * limits.max_late:g} ms)"
    return TimingStats(
        clock,
        int(lat.size),
        dt,
        float(lat.mean()),
        float(np.percentile(lat, 99)),
        worst,
        late,
        not reason,
        reason,
        limits,
    )


@dataclass(frozen=True)
class StepRecord:
    """When each step of a loop sampled its input.

    Attributes
    ----------
    t0 : float
        Due time of step 0 on the clock [s].
    stamps : ndarray
        Clock time of each step's input sample [s] (``perf_counter`` for wall clocks).
    lateness : ndarray
        ``stamps - (t0 + k dt)`` [s].
    completed : bool
        All steps ran (``False``: ``step`` asked to stop).
    """

    t0: float
    stamps: NDArray[np.float64]
    lateness: NDArray[np.float64]
    completed: bool


def run_steps(
    n_steps: int,
    dt: float,
    step: Callable[[int, float], bool],
    clock: Clock,
    idle: Callable[[float], None] | None = None,
) -> StepRecord:
    """Call ``step(k, stamp)`` for ``k = 0 .. n_steps - 1``, each at its due time.

    Parameters
    ----------
    n_steps : int
    dt : float
        Step [s].
    step : callable
        ``step(k, stamp) -> bool``: sample the input once, step the simulation; ``stamp`` is
        the clock time of the sample [s]. Returning ``False`` stops the loop (an abort).
    clock : Clock
    idle : callable, optional
        ``idle(due)`` is called after each step with the next step's due time [s] (draw a
        frame there if one is due and time is left).

    Returns
    -------
    StepRecord
    """
    stamps = np.empty(n_steps)
    due = np.empty(n_steps)
    t0 = clock.now() + dt  # the first step one dt from now: time to settle
    k = 0
    completed = True
    while k < n_steps:
        d = t0 + k * dt
        clock.wait_until(d)
        stamp = clock.now()
        stamps[k], due[k] = stamp, d
        k += 1
        if not step(k - 1, stamp):
            completed = False
            break
        if idle is not None and k < n_steps:
            idle(t0 + k * dt)
    return StepRecord(t0, stamps[:k].copy(), stamps[:k] - due[:k], completed)
