"""The native vector env plus the batched pilot model flying 10,000 runs of 90 s.

Three figures, printed side by side:

1. *flight*: ``RollTrackingVectorEnv`` stepped 9,000 times with ``PilotModelPilot`` acting on
   all runs (remnant generation included), in chunks of ``--chunk`` runs, nothing recorded;
2. *simulate*: :func:`agents.simulation.iter_pilot_model_chunks`, the full Monte Carlo
   (steady-state deterministic run, remnant flights, per-run remnant scaling, recording of
   the 8192-sample window), chunk by chunk, results discarded;
3. *baseline*: the same loop flown run by run (one ``RollTrackingEnv`` and one
   single-env ``PilotModelPilot`` per run) on ``--baseline-runs`` runs, extrapolated.

Target: 10,000 runs flown in at most 10 s on a 2-core machine (the study's 10,000 runs of
Sec. V.A in seconds, not minutes).
Run: ``python benchmarks/bench_simulation.py [--runs 10000] [--chunk 2500]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from agents.pilot_model import PilotModelPilot
from agents.remnant import unit_remnant
from agents.simulation import iter_pilot_model_chunks
from mlid_env import RollTrackingEnv, RollTrackingVectorEnv
from mlid_env.task import TrackingTask


def fly(runs: int, chunk: int, seed: int = 0) -> float:
    task = TrackingTask(motion_cues=True)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    for start in range(0, runs, chunk):
        b = min(chunk, runs - start)
        env = RollTrackingVectorEnv(b, task=task)
        pilot = PilotModelPilot(num_envs=b)
        obs, _ = env.reset()
        pilot.reset(0.01 * unit_remnant(rng, b, task.total_steps, task.dt))
        for _ in range(task.total_steps):
            obs, *_ = env.step(pilot(obs))
    return time.perf_counter() - t0


def simulate(runs: int, chunk: int) -> float:
    t0 = time.perf_counter()
    for ep in iter_pilot_model_chunks(runs, remnant_ratio=0.1, seed=0, chunk_size=chunk):
        del ep
    return time.perf_counter() - t0


def baseline(runs: int) -> float:
    task = TrackingTask(motion_cues=True)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(runs):
        env = RollTrackingEnv(task=task)
        pilot = PilotModelPilot()
        obs, _ = env.reset()
        pilot.reset(0.01 * unit_remnant(rng, 1, task.total_steps, task.dt))
        truncated = False
        while not truncated:
            obs, _, _, truncated, _ = env.step(pilot(obs))
    return (time.perf_counter() - t0) / runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10_000)
    parser.add_argument("--chunk", type=int, default=2500)
    parser.add_argument("--baseline-runs", type=int, default=3)
    args = parser.parse_args()
    t_fly = fly(args.runs, args.chunk)
    t_sim = simulate(args.runs, args.chunk)
    t_base = baseline(args.baseline_runs) * args.runs
    print(f"runs of 90 s at 100 Hz: {args.runs} (chunks of {args.chunk})")
    print(f"flight   (vector env + batched pilot)        {t_fly:7.2f} s   target <= 10 s")
    print(f"simulate (full Monte Carlo, window recorded) {t_sim:7.2f} s")
    print(f"baseline (per-run single env, extrapolated)  {t_base:7.1f} s")
    print(f"speed-up flight / baseline   {t_base / t_fly:6.1f}x")
    print(f"speed-up simulate / baseline {t_base / t_sim:6.1f}x")


if __name__ == "__main__":
    main()
