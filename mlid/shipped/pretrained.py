"""Regenerate the shipped agent ``agents/data/pretrained_ppo.zip`` reproducibly.

PPO, seed 0, 1,000,000 steps on 16 runs of the native vector env with random phases, motion
cues and error rate observed, no error history, no limitations, ``max_control = 1.0``, the
default hyperparameters of :func:`agents.rl.training.default_hyperparameters`, and one torch
thread (bit-reproducible on one machine; about 1.5-3 min on two busy cores). After training the
agent is flown on the paper's forcing functions and its RMS error is stored in the zip's
settings beside two references: the pilot model with remnant ratio 0.1 (200 runs) and u = 0.

Run: ``python -m mlid.shipped.pretrained [--timesteps N] [--out PATH]``
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from agents.rl.agent import PRETRAINED_PATH
from agents.rl.pilot import rms_error, simulate_agent
from agents.rl.training import train_agent
from agents.simulation import record, simulate_pilot_model

#: The recipe of the shipped agent (arguments of :func:`agents.rl.training.train_agent`).
RECIPE = {
    "algo": "ppo",
    "seed": 0,
    "motion_cues": True,
    "error_rate": True,
    "history_length": 0,
    "max_control": 1.0,
    "n_envs": 16,
    "random_phases": True,
    "torch_threads": 1,
}
TIMESTEPS = 1_000_000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=TIMESTEPS)
    parser.add_argument("--out", type=Path, default=PRETRAINED_PATH)
    args = parser.parse_args()
    result = train_agent(timesteps=args.timesteps, **RECIPE)
    agent = result.agent
    rms_agent = rms_error(simulate_agent(agent, 1, seed=0))
    rms_pilot = rms_error(simulate_pilot_model(200, remnant_ratio=0.1, seed=0))
    task = agent.settings.task()
    zero = record(task, lambda obs: np.zeros((obs.shape[0], 1)), 1)
    rms_zero = rms_error(zero)
    evaluation = {
        "rms_error_rad": round(rms_agent, 6),
        "pilot_model_rms_error_rad (r=0.1, 200 runs)": round(rms_pilot, 6),
        "u_zero_rms_error_rad": round(rms_zero, 4),
        "condition": "paper's forcing functions (Table 2, zero phases), 8.08 s run-in from "
        "rest, 81.92 s window",
    }
    training = {**agent.settings.training, "evaluation": evaluation}
    agent.settings = dataclasses.replace(agent.settings, training=training)
    path = agent.save(args.out)
    print(f"trained {result.timesteps} steps in {result.wall_time:.1f} s")
    print(f"  ({result.steps_per_second:.0f} steps/s)")
    print(f"RMS e agent        {rms_agent:.5f} rad")
    ratio = rms_agent / rms_pilot
    print(f"RMS e pilot model  {rms_pilot:.5f} rad (r = 0.1, 200 runs; agent/pilot {ratio:.3f})")
    print(f"RMS e u = 0        {rms_zero:.3f} rad")
    print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB)")


if __name__ == "__main__":
    main()
