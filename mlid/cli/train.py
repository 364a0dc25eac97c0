"""``mlid train`` and ``mlid simulate --agent``: RL agents from the command line.

Building the parser imports neither torch nor stable-baselines3; the commands import
:mod:`agents.rl.training` and :mod:`agents.rl.pilot` when they run.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from agents.rl import ALGORITHMS, PRETRAINED
from mlid.cli.common import CliError, nonneg_float, nonneg_int, out_path, positive_int

__all__ = ["add_agent_arguments", "add_train_arguments", "run_simulate_agent", "run_train"]

#: The human-like limitations of ``mlid train`` (``agents.rl.limitations.Limitations``):
#: flag, default, help.
_LIMITATION_OPTIONS = (
    ("--delay", 0.0, "observation delay [s] (default 0)"),
    ("--omega-nm", None, "neuromuscular low pass on the action [rad/s] (default off; Table 1: 12)"),
    ("--zeta-nm", 0.3, "its damping ratio (default 0.3)"),
    ("--motor-noise", 0.0, "remnant standard deviation [control unit] (default 0)"),
)


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``mlid train`` (see :func:`run_train`).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The sub-command's parser.
    """
    parser.add_argument("--algo", choices=ALGORITHMS, default="ppo", help="algorithm (ppo)")
    parser.add_argument(
        "--timesteps", type=positive_int, default=200_000, help="env steps (default 200000)"
    )
    parser.add_argument("--seed", type=nonneg_int, default=0, help="seed (default 0)")
    parser.add_argument(
        "--motion-cues", action="store_true", help="observe roll rate and roll acceleration"
    )
    parser.add_argument(
        "--no-error-rate", action="store_true", help="do not observe the error rate"
    )
    parser.add_argument(
        "--history", type=int, default=0, metavar="M", help="past errors observed (default 0)"
    )
    parser.add_argument(
        "--history-stride",
        type=positive_int,
        default=1,
        metavar="S",
        help="spacing of the past errors [samples] (default 1)",
    )
    for flag, default, text in _LIMITATION_OPTIONS:
        parser.add_argument(flag, type=nonneg_float, default=default, help=text)
    parser.add_argument(
        "--motor-noise-kind",
        choices=("remnant", "white"),
        default="remnant",
        help="Eq. (21) filtered or white noise (default remnant)",
    )
    parser.add_argument(
        "--max-control",
        type=nonneg_float,
        default=1.0,
        help="control authority of the agent's env (default 1.0)",
    )
    parser.add_argument("--n-envs", type=positive_int, default=None, help="parallel runs")
    parser.add_argument("--out", default="agent.zip", help="agent file (.zip; default agent.zip)")
    parser.add_argument("--quiet", action="store_true", help="no summary")


def add_agent_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``--agent`` argument of ``mlid simulate`` (see :func:`run_simulate_agent`).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The sub-command's parser.
    """
    parser.add_argument(
        "--agent",
        default=None,
        metavar="AGENT.zip",
        help=f"fly an RL agent (a zip from mlid train, or a shipped one: {PRETRAINED!r}, "
        "'humanlike') instead of the pilot model; remnant-free unless the agent has motor noise",
    )


def run_train(args: argparse.Namespace) -> int:
    """``mlid train``: train, save, fly the result once on the paper's forcing, print a summary.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of :func:`add_train_arguments`.

    Returns
    -------
    int
        The exit status, 0.
    """
    from agents.rl.limitations import Limitations
    from agents.rl.pilot import rms_error
    from agents.rl.training import train_agent

    limitations = Limitations(
        observation_delay=args.delay,
        omega_nm=args.omega_nm or None,
        zeta_nm=args.zeta_nm,
        motor_noise=args.motor_noise,
        motor_noise_kind=args.motor_noise_kind,
    )
    if args.history < 0:
        raise CliError(f"--history must be >= 0; got {args.history}")
    out_path(args.out, (".zip",))
    result = train_agent(
        args.algo,
        args.timesteps,
        seed=args.seed,
        motion_cues=args.motion_cues,
        error_rate=not args.no_error_rate,
        history_length=args.history,
        history_stride=args.history_stride,
        limitations=limitations,
        max_control=args.max_control,
        n_envs=args.n_envs,
        out=args.out,
        torch_threads=1,
    )
    if not args.quiet:
        from agents.rl.pilot import simulate_agent

        ep = simulate_agent(result.agent, 1, seed=args.seed)
        s = result.agent.settings
        print(f"mlid train: {args.algo.upper()}, {result.timesteps} steps, seed {args.seed}")
        print(f"  observation   {', '.join(s.obs_names)}")
        print(f"  limitations   {s.limitations}")
        print(f"  throughput    {result.steps_per_second:.0f} steps/s ({result.wall_time:.1f} s)")
        print(f"  RMS e         {rms_error(ep):.4f} rad (paper's forcing functions)")
        print(f"  wrote         {result.path}")
    return 0


def run_simulate_agent(args: argparse.Namespace) -> int:
    """``mlid simulate --agent A``: fly an agent and write the same Episode files as the
    pilot model's ``mlid simulate``.

    Parameters
    ----------
    args : argparse.Namespace
        ``agent`` (a path or a shipped agent's name), ``runs``, ``seed``, ``out`` (``.npz``,
        ``.mat``, or ``.csv`` for one run), and ``run_in`` [s] and ``quiet`` where present
        (the agent flies the run-in from rest).

    Returns
    -------
    int
        The exit status, 0.
    """
    from agents.rl.pilot import rms_error, simulate_agent

    out = Path(args.out)
    if out.suffix.lower() == ".csv" and args.runs != 1:
        raise ValueError(
            f"a .csv file holds one run; asked for --runs {args.runs} (use .npz or .mat)"
        )
    t0 = time.perf_counter()
    ep = simulate_agent(
        args.agent, args.runs, seed=args.seed, run_in=getattr(args, "run_in", None), out=out
    )
    wall = time.perf_counter() - t0
    if not getattr(args, "quiet", False):
        st = ep.stacked()
        rms_u = np.sqrt(np.mean(st.u**2, axis=1))
        print(f"mlid simulate: {args.runs} run(s) of the RL agent {args.agent}, seed {args.seed}")
        print(f"  window        {st.n_samples} samples at dt = {st.dt} s ({st.duration:.2f} s)")
        print(f"  remnant       {ep.metadata['remnant']}")
        print(f"  RMS e         {rms_error(ep):.4f} rad")
        print(f"  RMS u         {rms_u.mean():.4f} (mean over runs)")
        print(f"  wrote         {out} in {wall:.1f} s")
    return 0
