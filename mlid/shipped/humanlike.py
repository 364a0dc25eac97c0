"""Train a human-like PPO agent whose identification is meaningful (``humanlike_ppo.zip``).

The shipped agent (:mod:`mlid.shipped.pretrained`) tracks 350 times better than a human with a
huge gain, so its ``Hpe Hc`` crosses over far above the forcing band and FC and ARX do not
agree. This recipe gives the agent the pilot's limitations (observation delay, the
neuromuscular low pass of Eq. 20, Eq. 21 motor noise as a remnant) and a control-effort
penalty, so that its loop crosses over inside the band with a positive phase margin.

Run: ``python -m mlid.shipped.humanlike [--timesteps N] [--seed S] [--out PATH] ...``; it
trains, flies the agent on the paper's forcing functions and prints the RMS error and the
:func:`mlid.compare.compare_pilots` figures beside the pilot model's. The defaults
regenerate the shipped ``humanlike_ppo.zip`` (bit-reproducible on one machine with one torch
thread; about 2 min of training and 40 s of evaluation on two busy cores).

Recipe: PPO, seed 2, 2,000,000 steps, 16 envs, random phases, motion cues and error rate
observed, no error history, ``max_control = 1.0``, ``control_weight = 0.13``; limitations: a
0.15 s observation delay, ``Hnm`` with 12 rad/s and 0.3, Eq. 21 motor noise of std 0.05.

Measured (20 runs, seed 0; pilot model 20 runs, r = 0.1): RMS e 0.0615 rad (pilot model
0.0705), RMS u 0.103, var(n)/var(u) = 0.23; ``Hpe Hc`` crosses at 2.58 rad/s, 20.3 deg
(ARX), 2.21 rad/s, 24.4 deg (fit), 2.78 rad/s, 23.1 deg (FC); ``Hpx Hc`` at 0.49 rad/s (ARX);
``Hpx`` non-zero; FC/ARX agree at 58 % (Hpe) and 92 % (Hpx) of the input frequencies.

The outcome depends strongly on the seed and the penalty (same limitations, 2 M steps):
``control_weight = 0`` gives RMS u 0.84 and a 3.5 deg phase margin; 0.05 about 0 deg; 0.1 with
seed 0 2.45 rad/s, 25.7 deg but agreement 50 % / 75 %, with seeds 1 and 2 a diverging agent and
17 deg; 0.2 a diverging agent.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from agents.rl.agent import SHIPPED_AGENTS, Agent
from agents.rl.limitations import Limitations
from agents.rl.pilot import rms_error, simulate_agent
from agents.rl.training import train_agent
from agents.simulation import record, simulate_pilot_model
from mlid.compare import compare_pilots

#: Where the human-like agent is saved.
HUMANLIKE_PATH = SHIPPED_AGENTS["humanlike"]
#: Default limitations (Table 1's neuromuscular system, a visual delay, Eq. 21 remnant).
DELAY = 0.15
MOTOR_NOISE = 0.05
#: Default recipe (arguments of :func:`agents.rl.training.train_agent`, limitations aside).
RECIPE: dict[str, Any] = {
    "algo": "ppo",
    "motion_cues": True,
    "error_rate": True,
    "history_length": 0,
    "max_control": 1.0,
    "control_weight": 0.13,
    "n_envs": 16,
    "random_phases": True,
    "torch_threads": 1,
}
TIMESTEPS = 2_000_000
SEED = 2


def evaluate(agent: Agent, runs: int = 20, seed: int = 0, pilot_runs: int = 20) -> dict:
    """RMS error and the :func:`compare_pilots` figures of ``agent`` and the pilot model.

    Parameters
    ----------
    agent : Agent
        The agent to fly.
    runs : int
        Runs of the agent (its motor noise differs between them).
    seed : int
        Seed of the agent's noise and of the pilot model's remnant.
    pilot_runs : int
        Runs of the pilot model (remnant ratio 0.1).
    """
    ep = simulate_agent(agent, runs, seed=seed)
    pm = simulate_pilot_model(pilot_runs, remnant_ratio=0.1, seed=seed)
    zero = record(agent.settings.task(), lambda obs: np.zeros((obs.shape[0], 1)), 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cmp = compare_pilots([pm, ep], ["pilot model", "agent"])
    out: dict[str, Any] = {
        "rms_e_agent": rms_error(ep),
        "rms_e_pilot": rms_error(pm),
        "rms_e_zero": rms_error(zero),
        "rms_u_agent": float(np.sqrt(np.mean(np.asarray(ep.u) ** 2))),
    }
    n = getattr(ep, "n", None)
    if n is not None:
        u = np.asarray(ep.u)
        out["noise_power_fraction"] = float(np.var(np.asarray(n)) / np.var(u))
    out["pilots"] = {p.label: p.row() for p in cmp.pilots}
    return out


def print_evaluation(ev: dict) -> None:
    """Print what :func:`evaluate` returned.

    Parameters
    ----------
    ev : dict
        The result of :func:`evaluate`.
    """
    ratio = ev["rms_e_agent"] / ev["rms_e_pilot"]
    print(f"RMS e agent {ev['rms_e_agent']:.4f} rad, pilot model {ev['rms_e_pilot']:.4f} rad ")
    print(f"  (ratio {ratio:.3f}), u = 0 {ev['rms_e_zero']:.3f} rad; RMS u {ev['rms_u_agent']:.3f}")
    if "noise_power_fraction" in ev:
        print(f"  var(n)/var(u) = {ev['noise_power_fraction']:.3f}")
    for label, r in ev["pilots"].items():
        print(f"[{label}] status {r['status']}")
        for resp in ("Hpe", "Hpx"):
            for src in ("arx", "fit", "fc"):
                w = r[f"{resp}_crossover_{src}_rad_s"]
                pmg = r[f"{resp}_phase_margin_{src}_deg"]
                ext = r.get(f"{resp}_crossover_{src}_extrapolated")
                print(f"  {resp} Hc {src:3s}: wc {w} rad/s, PM {pmg} deg, extrapolated {ext}")
        print(
            f"  Hpx non-zero {r['Hpx_nonzero']}; agreement Hpe {r['agreement_Hpe']}, "
            f"Hpx {r['agreement_Hpx']}; VAF arx {r['vaf_arx_percent']}"
        )
        params = ", ".join(
            f"{k}={r[k]:.3g}"
            for k in ("Kv", "tau_vl", "tau_v", "Km", "tau_m")
            if r.get(k) is not None
        )
        print(f"  fit: {params}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=TIMESTEPS)
    parser.add_argument("--seed", type=int, default=SEED)
    parser.add_argument("--delay", type=float, default=DELAY)
    parser.add_argument("--motor-noise", type=float, default=MOTOR_NOISE)
    parser.add_argument("--control-weight", type=float, default=RECIPE["control_weight"])
    parser.add_argument("--max-control", type=float, default=RECIPE["max_control"])
    parser.add_argument("--history-length", type=int, default=RECIPE["history_length"])
    parser.add_argument("--out", type=Path, default=HUMANLIKE_PATH)
    parser.add_argument("--no-save", action="store_true")
    args = parser.parse_args()
    limitations = Limitations(
        observation_delay=args.delay,
        omega_nm=12.0,
        zeta_nm=0.3,
        motor_noise=args.motor_noise,
        motor_noise_kind="remnant",
    )
    recipe = {
        **RECIPE,
        "control_weight": args.control_weight,
        "max_control": args.max_control,
        "history_length": args.history_length,
    }
    print(f"recipe {recipe}, {limitations}, seed {args.seed}, {args.timesteps} steps")
    t0 = time.perf_counter()
    result = train_agent(
        timesteps=args.timesteps, seed=args.seed, limitations=limitations, **recipe
    )
    agent = result.agent
    print(f"trained {result.timesteps} steps in {result.wall_time:.1f} s")
    ev = evaluate(agent)
    print_evaluation(ev)
    print(f"total {time.perf_counter() - t0:.1f} s")
    if not args.no_save:
        row = ev["pilots"]["agent"]
        evaluation = {
            "rms_error_rad (20 runs, seed 0)": round(ev["rms_e_agent"], 5),
            "pilot_model_rms_error_rad (r=0.1, 20 runs)": round(ev["rms_e_pilot"], 5),
            "Hpe_crossover_arx_rad_s": row["Hpe_crossover_arx_rad_s"],
            "Hpe_phase_margin_arx_deg": row["Hpe_phase_margin_arx_deg"],
        }
        training = {**agent.settings.training, "evaluation": evaluation}
        agent.settings = dataclasses.replace(agent.settings, training=training)
        path = agent.save(args.out)
        print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB)")


if __name__ == "__main__":
    main()
