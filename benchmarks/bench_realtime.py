"""Step lateness of the real-time loop: hybrid sleep/spin wait vs ``time.sleep`` pacing.

A headless trial (SDL dummy driver, a scripted stick: the pilot model's control through the
16-bit axis) of the paper's task, 8.08 s run-in + 81.92 s measurement = 90 s at 100 Hz, flown
twice in this run: with :class:`mlid.fly.HybridClock` (sleep to 2 ms before the step, spin the
rest) and with :class:`mlid.fly.SleepClock` (``time.sleep`` to the due time). Prints the mean,
p99 and max lateness and the steps later than one ``dt``. Asserts nothing.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_realtime.py [--seconds 90]
"""

from __future__ import annotations

import argparse
import dataclasses
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=90.0, help="trial length [s] (90)")
    args = parser.parse_args()

    from agents.pilot_model import PilotModelPilot
    from identification.pilot_model import PilotModelParameters
    from mlid.fly import Display, HybridClock, ScriptedDevice, SleepClock, fly_trial, headless
    from mlid_env.task import TrackingTask

    headless()
    task = TrackingTask()
    if args.seconds < 90.0:  # a shorter look: the run-in shortened (whole samples)
        task = dataclasses.replace(task, run_in=round(max(args.seconds - 81.92, 0.0), 2))
    display = Display(size=400)
    params = dataclasses.replace(PilotModelParameters(), Km=0.0)
    print(f"trial {task.total_steps * task.dt:.2f} s at {1 / task.dt:.0f} Hz, display "
          f"{display.refresh_hz:g} Hz ({display.driver})")  # fmt: skip
    for clock in (HybridClock(), SleepClock()):
        pilot = PilotModelPilot(params, obs_names=("e",))
        device = ScriptedDevice(lambda e, p=pilot: float(p.control([e])[0]) / 2.0)
        t0 = time.perf_counter()
        trial = fly_trial(task, device, display, clock=clock)
        wall = time.perf_counter() - t0
        s = trial.timing
        print(
            f"{clock.name:>6}: mean {1e3 * s.mean:7.3f} ms  p99 {1e3 * s.p99:7.3f} ms  max "
            f"{1e3 * s.max:7.3f} ms  late {s.late:4d}/{s.steps}  valid {s.valid}  "
            f"({wall:.1f} s wall, {display.frames} frames so far)"
        )
    display.close()


if __name__ == "__main__":
    main()
