"""Command-line arguments of ``mlid train`` and ``mlid simulate --agent``.

Kept apart from :mod:`agents.rl_agent` so that building the ``mlid`` parser does not import
torch and stable-baselines3; the commands themselves (``run_train``,
``run_simulate_agent``) live in :mod:`agents.rl_agent`.
"""

from __future__ import annotations

import argparse

from agents.argtypes import nonneg_float, positive_int

__all__ = ["ALGORITHMS", "PRETRAINED", "add_agent_arguments", "add_train_arguments"]

#: Algorithms ``mlid train`` knows.
ALGORITHMS: tuple[str, ...] = ("ppo", "sac")

#: Name that resolves to the agent shipped in ``agents/data``.
PRETRAINED = "pretrained"


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``mlid train`` (see :func:`run_train`)."""
    parser.add_argument("--algo", choices=ALGORITHMS, default="ppo", help="algorithm (ppo)")
    parser.add_argument(
        "--timesteps", type=positive_int, default=200_000, help="env steps (default 200000)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed (default 0)")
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
    parser.add_argument(
        "--delay", type=nonneg_float, default=0.0, help="observation delay [s] (default 0)"
    )
    parser.add_argument(
        "--omega-nm",
        type=nonneg_float,
        default=None,
        help="neuromuscular low pass on the action [rad/s] (default off; Table 1: 12)",
    )
    parser.add_argument(
        "--zeta-nm", type=nonneg_float, default=0.3, help="its damping ratio (default 0.3)"
    )
    parser.add_argument(
        "--motor-noise",
        type=nonneg_float,
        default=0.0,
        help="remnant standard deviation [control unit] (default 0)",
    )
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
    """The ``--agent`` argument of ``mlid simulate`` (see :func:`run_simulate_agent`)."""
    parser.add_argument(
        "--agent",
        default=None,
        metavar="AGENT.zip",
        help=f"fly an RL agent (a zip from mlid train, or a shipped one: {PRETRAINED!r}, "
        "'humanlike') instead of the pilot model; remnant-free unless the agent has motor noise",
    )
