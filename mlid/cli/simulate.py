"""``mlid simulate``: fly the pilot model (or an RL agent) and write an Episode file."""

from __future__ import annotations

import argparse
import time

import numpy as np

from mlid.cli.common import CliError, in_path, out_path

__all__ = ["run_simulate"]


def run_simulate(args: argparse.Namespace) -> int:
    """``mlid simulate``: fly the pilot model (or, with ``--agent``, an RL agent).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of ``mlid simulate`` (``runs``, ``seed``, ``out``,
        ``remnant_ratio``, ``run_in`` [s], ``from_rest``, ``agent``, ``quiet``).

    Returns
    -------
    int
        The exit status, 0.

    Raises
    ------
    CliError
        For arguments that do not go together or are out of range.
    """
    if args.agent is not None:
        from mlid.cli.train import run_simulate_agent

        if args.remnant_ratio is not None or args.from_rest:
            raise CliError(
                "--remnant-ratio and --from-rest apply to the pilot model; an agent flies from "
                "rest with its own motor noise (if trained with one)"
            )
        from agents.rl.agent import SHIPPED_AGENTS

        if args.agent not in SHIPPED_AGENTS:
            in_path(args.agent, "agent file (--agent)")
        out = out_path(args.out, (".npz", ".csv", ".mat"))
        if out.suffix.lower() == ".csv" and args.runs != 1:
            raise CliError(
                f"a .csv file holds one run; asked for --runs {args.runs} (use .npz or .mat)"
            )
        return run_simulate_agent(args)
    from agents.simulation import simulate_pilot_model
    from mlid_env.task import TrackingTask

    out = out_path(args.out, (".npz", ".csv", ".mat"))
    if out.suffix.lower() == ".csv" and args.runs != 1:
        raise CliError(
            f"a .csv file holds one run; asked for --runs {args.runs} (use .npz or .mat)"
        )
    if args.remnant_ratio is None:
        args.remnant_ratio = 0.1
    if not 0.0 <= args.remnant_ratio <= 0.9:
        raise CliError(f"--remnant-ratio must be in [0, 0.9]; got {args.remnant_ratio}")
    try:
        task = TrackingTask(motion_cues=True, run_in=args.run_in)
    except (TypeError, ValueError) as exc:
        raise CliError(f"--run-in: {exc}") from None
    t0 = time.perf_counter()
    episode = simulate_pilot_model(
        args.runs,
        task=task,
        remnant_ratio=args.remnant_ratio,
        seed=args.seed,
        steady_state=not args.from_rest,
        progress=args.runs >= 200 and not args.quiet,
    )
    if args.runs == 1:
        episode = episode.run(0)
    episode.save(out)
    wall = time.perf_counter() - t0
    st = episode.stacked()
    ratio = st.n.var(axis=1) / st.u.var(axis=1)
    rms_e = np.sqrt(np.mean(st.e**2, axis=1))
    rms_u = np.sqrt(np.mean(st.u**2, axis=1))
    if not args.quiet:
        print(f"mlid simulate: {args.runs} run(s) of the pilot model, seed {args.seed}")
        print(f"  window        {st.n_samples} samples at dt = {st.dt} s ({st.duration:.2f} s)")
        start = f"from rest, run-in {args.run_in} s" if args.from_rest else "periodic steady state"
        print(f"  start         {start}")
        print(f"  RMS e         {rms_e.mean():.4f} rad (mean over runs)")
        print(f"  RMS u         {rms_u.mean():.4f} (mean over runs)")
        print(f"  var(n)/var(u) {ratio.mean():.4f} (asked {args.remnant_ratio})")
        print(f"  wrote         {out} in {wall:.1f} s")
    return 0
