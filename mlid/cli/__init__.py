"""The ``mlid`` command line (``mlid`` or ``python -m mlid``): one module per sub-command.

* :mod:`~mlid.cli.simulate` -- ``mlid simulate`` (pilot model or RL agent);
* :mod:`~mlid.cli.identify` -- ``mlid identify`` (FC or ARX);
* :mod:`~mlid.cli.fit` -- ``mlid fit`` (pilot-model parameters, CRLB);
* :mod:`~mlid.cli.reproduce` -- ``mlid reproduce`` (the paper's Monte Carlo study);
* :mod:`~mlid.cli.train` -- ``mlid train`` (RL agents);
* :mod:`~mlid.cli.compare` -- ``mlid compare`` (several pilots identified alike);
* :mod:`~mlid.cli.design` -- ``mlid design`` (forcing functions).

Errors. A user error -- one of the project's own exception types
(:class:`~identification.errors.MlidError`: a bad argument, a missing or unreadable file the
user named, a recording that cannot be identified) -- ends with the one line
``mlid: error: <message>`` on stderr and exit status 2. The paths a user names are checked by
the sub-commands before any work (:func:`~mlid.cli.common.in_path`,
:func:`~mlid.cli.common.out_path`), so a missing file is a :class:`CliError` there; any other
exception, an ``OSError`` deep inside included, is a bug or an environment failure and shows
its traceback (exit status 1).
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import sys
import warnings
from collections.abc import Sequence
from typing import Any

from identification.checks import SignalWarning
from identification.errors import MlidError
from mlid.cli import compare, design, experiment, fit, fly, identify, reproduce, simulate, train
from mlid.cli.common import finite_float, nonneg_int, positive_int

__all__ = ["build_parser", "main"]


def _add_simulate_arguments(p: argparse.ArgumentParser) -> None:
    from mlid.cli.train import add_agent_arguments

    p.add_argument("--runs", type=positive_int, default=1, help="number of runs (default 1)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="remnant seed (default 0)")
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


def _add_reproduce_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs", type=int, default=10_000, help="runs (default 10000, as the paper)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="study seed (default 0)")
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
    p.add_argument(
        "--recipe",
        default="paper",
        help="identification recipe: 'paper' (the study's, default), 'default' or a recipe .json",
    )
    p.add_argument(
        "--executor",
        choices=("process", "dask"),
        default=None,
        help="where chunks run: 'process' (a process pool, default) or 'dask' "
        "(a Dask LocalCluster, or the --scheduler's cluster; pip install 'mlid[dask]')",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="a running Dask scheduler to run the chunks on (implies --executor dask)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars, no summary")


def build_parser() -> argparse.ArgumentParser:
    """The ``mlid`` argument parser: one sub-parser per sub-command, each with its ``func``."""
    from mlid.cli.train import add_train_arguments

    parser = argparse.ArgumentParser(
        prog="mlid",
        description="Multiloop identification of human (and not so human) pilots.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    commands = [
        (
            "simulate",
            "fly the pilot model through the roll-tracking env",
            _add_simulate_arguments,
            simulate.run_simulate,
        ),
        (
            "train",
            "train an RL agent (stable-baselines3) on the task",
            add_train_arguments,
            train.run_train,
        ),
        (
            "identify",
            "identify Hpe and Hpx from recorded episodes",
            identify.add_identify_arguments,
            identify.run_identify,
        ),
        (
            "fit",
            "fit the pilot model to an identification result",
            fit.add_fit_arguments,
            fit.run_fit,
        ),
        (
            "compare",
            "identify several pilots alike and compare them",
            compare.add_compare_arguments,
            compare.run_compare,
        ),
        (
            "design",
            "design a target and a disturbance (multisines) for the task",
            design.add_design_arguments,
            design.run_design,
        ),
        (
            "reproduce",
            "the Monte Carlo study of the seed paper, Sec. V",
            _add_reproduce_arguments,
            reproduce.run_reproduce,
        ),
        (
            "experiment",
            "an experiment of Sec. VI: subjects x conditions x trials, Table 4",
            experiment.add_experiment_arguments,
            experiment.run_experiment,
        ),
        ("fly", "a person flies the task (display, stick)", fly.add_fly_arguments, fly.run_fly),
    ]
    for name, help_text, add_arguments, run in commands:
        p = sub.add_parser(name, help=help_text)
        add_arguments(p)
        p.set_defaults(func=run)
    return parser


#: A value that starts with '-' and a digit and holds a ',' (``--omega -1,10,50``): argparse
#: would take it for an option and say only "expected one argument".
_NEGATIVE_LIST = re.compile(r"^-[\d.]+,")


def _joined_values(argv: Sequence[str]) -> list[str]:
    """``argv`` with ``--opt -1,2`` written ``--opt=-1,2``, so the option's own check names it."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _NEGATIVE_LIST.match(arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


#: Packages whose warnings are the user's to read: printed as one line, not as Python's
#: ``file:line: Category: message`` with the source line.
_OWN_PACKAGES = ("identification", "mlid_env", "agents", "mlid")


def _show_warning(shown: Any) -> Any:
    """``warnings.showwarning`` printing the project's own warnings (a :class:`SignalWarning`,
    a ``NoCrossoverWarning``, ...) as one line ``mlid: warning: ...``."""

    def show(message: Any, category: type, *rest: Any, **kwargs: Any) -> None:
        own = category.__module__.split(".")[0] in _OWN_PACKAGES
        if issubclass(category, SignalWarning) or own:
            print(f"mlid: warning: {' '.join(str(message).split())}", file=sys.stderr)
        else:
            shown(message, category, *rest, **kwargs)

    return show


def main(argv: Sequence[str] | None = None) -> int:
    """The ``mlid`` command line, its status returned (the console script is :func:`console`).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after ``mlid``; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        The sub-command's exit status (0).

    Raises
    ------
    SystemExit
        With status 2 and the one line ``mlid: error: <message>`` on stderr for a bad
        command line (``argparse``) or a project error (:class:`MlidError`). Any other
        exception propagates with its traceback.

    Notes
    -----
    A value after an option that starts with ``-`` and a digit and holds a comma
    (``--omega -1,10,50``) is given to that option, whose own check then names what is wrong
    (argparse alone takes it for an option). An implausible recording
    (:class:`~identification.checks.SignalWarning`: angles that look like degrees, a very
    short sample time) is printed as one line ``mlid: warning: <message>``.
    """
    parser = build_parser()
    args = parser.parse_args(_joined_values(sys.argv[1:] if argv is None else argv))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", SignalWarning)  # every file's, every time
            warnings.showwarning = _show_warning(warnings.showwarning)
            return int(args.func(args))
    except MlidError as exc:
        message = " ".join(str(exc).split())  # one line, whatever the message holds
        parser.exit(2, f"mlid: error: {message}\n")


def console() -> None:
    """The ``mlid`` console script and ``python -m mlid``: :func:`main`, then a quick exit.

    When a sub-command has returned, its files are written and closed and its process pools
    and clusters are shut down. What is left is Python's teardown of some 1,500 modules
    (numba's LLVM, scipy, torch where loaded): 0.2-0.5 s on 2 cores that do nothing for the
    user. So the standard streams and logging are flushed and the process ends at once
    (``os._exit``) with the sub-command's status. An error (``SystemExit`` from a bad command
    line or a project error, any other exception) takes Python's normal exit. Nothing of the
    package registers an ``atexit`` hook; one registered by a library is not run.
    """
    code = main()
    try:
        for stream in (sys.stdout, sys.stderr):
            if stream is not None:
                stream.flush()
    except BrokenPipeError:
        # the reader has gone (``mlid ... | head``): Python's own status for it, no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 120
    logging.shutdown()
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    console()
