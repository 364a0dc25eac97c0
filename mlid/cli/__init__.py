"""The ``mlid`` command line (``mlid`` or ``python -m mlid``): one module per sub-command.

* :mod:`~mlid.cli.simulate` -- ``mlid simulate`` (pilot model or RL agent);
* :mod:`~mlid.cli.identify` -- ``mlid identify`` (FC or ARX);
* :mod:`~mlid.cli.fit` -- ``mlid fit`` (pilot-model parameters, CRLB);
* :mod:`~mlid.cli.reproduce` -- ``mlid reproduce`` (the paper's Monte Carlo study);
* :mod:`~mlid.cli.train` -- ``mlid train`` (RL agents);
* :mod:`~mlid.cli.compare` -- ``mlid compare`` (several pilots identified alike).

Every user error (bad arguments, unreadable files) ends with a one-line message on stderr and
exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from mlid.cli import compare, fit, identify, reproduce, simulate, train
from mlid.cli.common import CliError, finite_float, positive_int

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    from mlid.cli.compare import add_compare_arguments
    from mlid.cli.train import add_agent_arguments, add_train_arguments

    parser = argparse.ArgumentParser(
        prog="mlid",
        description="Multiloop identification of human (and not so human) pilots.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("simulate", help="fly the pilot model through the roll-tracking env")
    p.add_argument("--runs", type=positive_int, default=1, help="number of runs (default 1)")
    p.add_argument("--seed", type=int, default=0, help="remnant seed (default 0)")
    p.add_argument(
        "--remnant-ratio",
        type=finite_float,
        default=None,
        help="var(n)/var(u) in [0, 0.9] (default 0.1; pilot model only)",
    )
    p.add_argument(
        "--run-in",
        type=finite_float,
        default=8.08,
        help="run-in before the window [s] (default 8.08); with the default steady-state start "
        "the window is periodic and the run-in only sets its time origin",
    )
    p.add_argument(
        "--from-rest",
        action="store_true",
        help="start from rest after --run-in instead of the periodic steady state",
    )
    p.add_argument("--out", required=True, help="output file: .npz, .csv (one run) or .mat")
    p.add_argument("--quiet", action="store_true", help="no summary, no progress bar")
    add_agent_arguments(p)
    p.set_defaults(func=simulate.run_simulate)

    p = sub.add_parser("train", help="train an RL agent (stable-baselines3) on the task")
    add_train_arguments(p)
    p.set_defaults(func=train.run_train)

    p = sub.add_parser("identify", help="identify Hpe and Hpx from recorded episodes")
    p.add_argument("file", help="episodes: .npz, .csv or .mat (as mlid simulate writes them)")
    p.add_argument("--method", choices=("fc", "arx"), required=True)
    p.add_argument("--average", action="store_true", help="average the runs first (Sec. III.D)")
    p.add_argument("--out", required=True, help="RESULT.json")
    p.add_argument("--plot", help="Bode plot PNG (first run, or the average)")
    p.add_argument("--arx-orders", help="fix the ARX structure: NA,NBE,NBX,NKE,NKX")
    p.add_argument("--omega", help="ARX frequency grid LOW,HIGH,N [rad/s] instead of the inputs")
    p.add_argument("--resample-to", type=finite_float, help="ARX: resample to this rate [Hz] first")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=identify.run_identify)

    p = sub.add_parser("fit", help="fit the pilot model to an identification result")
    p.add_argument("result", help="RESULT.json from mlid identify")
    p.add_argument("--out", required=True, help="FIT.json")
    p.add_argument("--run", type=int, help="run index when RESULT.json holds several runs")
    p.add_argument("--plot", nargs="?", const=True, help="Bode plot PNG (default FIT.png)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=fit.run_fit)

    p = sub.add_parser("compare", help="identify several pilots alike and compare them")
    add_compare_arguments(p)
    p.set_defaults(func=compare.run_compare)

    p = sub.add_parser("reproduce", help="the Monte Carlo study of the seed paper, Sec. V")
    p.add_argument("--runs", type=int, default=10_000, help="runs (default 10000, as the paper)")
    p.add_argument("--seed", type=int, default=0, help="study seed (default 0)")
    p.add_argument(
        "--remnant-ratio", type=finite_float, default=0.1, help="var(n)/var(u) (default 0.1)"
    )
    p.add_argument("--out", default="mlid-report", help="report directory (default ./mlid-report)")
    p.add_argument(
        "--chunk-size", type=positive_int, default=1000, help="runs per chunk (default 1000)"
    )
    p.add_argument(
        "--sweep-remnant",
        default="",
        help="comma-separated remnant ratios for Figs. 14-15, e.g. 0.05,0.1,0.2,0.3,0.4,0.5",
    )
    p.add_argument("--sweep-runs", type=positive_int, default=500, help="runs per sweep point")
    p.add_argument("--quiet", action="store_true", help="no progress bars, no summary")
    p.set_defaults(func=reproduce.run_reproduce)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``mlid`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except CliError as exc:
        parser.exit(2, f"mlid: error: {exc}\n")
    except (ValueError, TypeError, IndexError, FileNotFoundError, OSError) as exc:
        parser.exit(2, f"mlid: error: {exc}\n")
    return 2  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
