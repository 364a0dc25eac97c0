"""Benchmark: identifying many runs of the paper's task with the default recipe against today's
per-run path; prints times and their ratio, no asserts.

1. **Recipe**: :func:`identification.pipeline.identify` on all runs at once with
   :meth:`IdentificationSettings.default` -- FC and ARX at the detected input frequencies;
   ARX at the rate rule's 10 Hz, one structure by FPE pooled over the first runs (stable
   models only), one batched least-squares fit of every run.
2. **Per run** (the path ``mlid identify`` and ``arx_identify`` took before the recipe): for
   every run ``fc_identify(run)`` and ``arx_identify(run)`` with its defaults, i.e. an order
   and delay search for each run at the recorded 100 Hz. About 0.5 s a run on one core, so
   by default ``--per-run-runs 50`` runs are timed and the time scaled to all runs (said so
   in the output); ``--per-run-runs 1000`` times them all (about 8 minutes).

The runs are the project simulator's (Nieuwenhuizen et al. (2008), Sec. V.A, r = 0.1).

Usage::

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_identify.py [--runs 1000] [--per-run-runs 50]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def main() -> None:
    """Run the benchmark (see the module notes)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=1000, help="runs of the paper's task")
    parser.add_argument(
        "--per-run-runs", type=int, default=50, help="runs timed on the per-run path (scaled)"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    from agents.simulation import simulate_pilot_model
    from identification.arx import arx_identify
    from identification.fourier import fc_identify
    from identification.pipeline import identify
    from identification.recipe import IdentificationSettings

    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', '(unset)')}")
    t = time.perf_counter()
    episode = simulate_pilot_model(args.runs, remnant_ratio=0.1, seed=args.seed)
    print(f"simulated {args.runs} runs in {time.perf_counter() - t:.1f} s (not counted)")

    recipe = IdentificationSettings.default()
    t = time.perf_counter()
    res = identify(episode, recipe)
    t_recipe = time.perf_counter() - t
    st = res.arx.estimate.settings
    print(
        f"recipe 'default' (FC + ARX, {res.omega.size} frequencies, ARX at {st['rate_hz']:g} Hz, "
        f"orders {st['orders']}, {int(res.arx.stable.sum())}/{res.arx.stable.size} stable): "
        f"{t_recipe:.1f} s for {args.runs} runs ({1e3 * t_recipe / args.runs:.1f} ms a run)"
    )

    n = min(args.per_run_runs, args.runs)
    t = time.perf_counter()
    for i in range(n):
        run = episode.run(i)
        fc_identify(run)
        arx_identify(run)
    t_sample = time.perf_counter() - t
    t_per_run = t_sample * args.runs / n
    scaled = (
        "" if n == args.runs else f" (timed {n} runs, {t_sample:.1f} s, scaled x{args.runs / n:g})"
    )
    print(
        f"per run (fc_identify + arx_identify with per-run order search at 100 Hz): "
        f"{t_per_run:.1f} s for {args.runs} runs{scaled} "
        f"({1e3 * t_sample / n:.0f} ms a run)"
    )
    print(f"ratio per-run / recipe: {t_per_run / t_recipe:.1f}x")


if __name__ == "__main__":
    main()
