"""``mlid reproduce``: the Monte Carlo study of the seed paper (Sec. V) and its report.

A study's repairs (an unreadable chunk file deleted and computed again,
:class:`~mlid.study.StudyWarning`) are printed as one line ``mlid: warning: <message>`` on
stderr; refusals (:class:`~mlid.study.StudyError`) end the command with exit status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path
from typing import Any

from mlid.cli.common import CliError, recipe_arg

__all__ = ["run_reproduce"]


def _recipe(spec: str) -> tuple[Any, float]:
    """``--recipe``: the recipe (a name, or its record for a file) and the study's ARX rate.

    A study runs at one fixed rate: the recipe's, or for a recipe with the rate rule
    (``"auto"``) the rule's rate for the study's records (100 Hz, 8192 samples, inputs to
    :data:`identification.paper.PAPER_MAX_INPUT_OMEGA`: 10 Hz).
    """
    from identification.paper import PAPER_MAX_INPUT_OMEGA
    from identification.recipe import RECIPES
    from mlid.study.settings import STUDY_TASK

    recipe = recipe_arg(spec)
    n = round(STUDY_TASK.target.period / STUDY_TASK.dt)
    rate = recipe.rate_for(1.0 / STUDY_TASK.dt, n, PAPER_MAX_INPUT_OMEGA)
    record: Any = spec if spec in RECIPES else recipe.to_dict()
    return record, float(rate)


def run_reproduce(args: argparse.Namespace) -> int:
    from mlid.study import StudyWarning

    with warnings.catch_warnings():
        shown = warnings.showwarning

        def show(message: Any, category: type, *rest: Any, **kwargs: Any) -> None:
            # A study's warnings as one line on stderr; any other as Python shows it.
            if issubclass(category, StudyWarning):
                print(f"mlid: warning: {' '.join(str(message).split())}", file=sys.stderr)
            else:
                shown(message, category, *rest, **kwargs)

        warnings.showwarning = show
        return _reproduce(args)


def _reproduce(args: argparse.Namespace) -> int:
    from mlid.study import StudyError, StudySettings

    t0 = time.perf_counter()
    recipe, arx_rate = _recipe(args.recipe)
    try:
        settings = StudySettings(
            runs=args.runs,
            seed=args.seed,
            remnant_ratio=args.remnant_ratio,
            chunk_size=args.chunk_size,
            recipe=recipe,
            arx_rate=arx_rate,
        )
    except StudyError as exc:
        raise CliError(str(exc)) from None
    sweep_values: list[float] = []
    if args.sweep_remnant:
        try:
            sweep_values = [float(v) for v in args.sweep_remnant.split(",") if v.strip()]
        except ValueError:
            raise CliError(
                f"--sweep-remnant expects comma-separated numbers; got {args.sweep_remnant!r}"
            ) from None
        bad = [v for v in sweep_values if not 0 < v <= 0.9]
        if bad:
            raise CliError(f"--sweep-remnant values must be in (0, 0.9]; got {bad}")
        if len({f"{v:g}" for v in sweep_values}) != len(sweep_values):
            raise CliError(f"--sweep-remnant values must differ; got {args.sweep_remnant!r}")
    out = Path(args.out)
    try:
        with _executor(args) as executor:
            return _run(args, settings, sweep_values, recipe, arx_rate, out, executor, t0)
    except StudyError as exc:
        raise CliError(str(exc)) from None


def _executor(args: argparse.Namespace) -> Any:
    """``--executor``/``--scheduler``: a Dask executor (closed on exit), or none (the study's
    own process pool)."""
    from contextlib import nullcontext

    kind = getattr(args, "executor", None)
    scheduler = getattr(args, "scheduler", None)
    if scheduler is not None and kind == "process":
        raise CliError("--scheduler runs the chunks on Dask; it cannot go with --executor process")
    if kind != "dask" and scheduler is None:
        return nullcontext(None)
    from mlid.study import dask_executor

    return dask_executor(scheduler)


def _preload(chunks: int, workers: int | None = None) -> Any:
    """An ``on_chunk`` callback that imports what the report needs (matplotlib, scipy.stats)
    in a thread near the study's end, while this process waits for the last chunks (the
    report then starts drawing at once).

    That is once ``workers + 1`` chunks are left (one worker per core by default): the
    import (1.3 s of CPU) then overlaps the last chunks and the idle core of the last one.
    Started with the first chunk, it took its time from the workers; started when only the
    last chunks were left, it was not done when they were, and the report waited for it
    (measured: report 1.9-2.3 s, against 1.1-1.6 s). A resumed study may compute fewer
    chunks than the threshold: the report then imports them itself.
    """
    import threading

    from mlid.report.figures import PRELOAD_THREAD, preload_matplotlib

    threshold = max(1, chunks - (workers or os.cpu_count() or 1) - 1)
    stored: list[int] = []
    started: list[threading.Thread] = []

    def on_chunk(index: int) -> None:
        stored.append(index)
        if not started and len(stored) >= threshold:
            started.append(
                threading.Thread(target=preload_matplotlib, name=PRELOAD_THREAD, daemon=True)
            )
            started[0].start()

    return on_chunk


def _run(
    args: argparse.Namespace,
    settings: Any,
    sweep_values: list[float],
    recipe: Any,
    arx_rate: float,
    out: Path,
    executor: Any,
    t0: float,
) -> int:
    """The study, its report, the sweep and its report, on ``executor`` (``None``: a pool)."""
    from mlid.report import write_report
    from mlid.study import StudyError, StudySettings, run_studies, run_study

    try:
        result = run_study(
            settings,
            out,
            executor=executor,
            progress=not args.quiet,
            on_chunk=_preload(settings.n_chunks),
        )
        # The main report first: a failing sweep must not lose it.
        summary = write_report(result, out, started=t0)
        # The sweep reads r as the remnant's share of the control power (Sec. V.B.6),
        # reachable for any r < 1; see README. Its points' chunks all go to the executor at
        # once, each point in its own directory.
        points = [
            (
                StudySettings(
                    runs=args.sweep_runs,
                    seed=args.seed,
                    remnant_ratio=r,
                    remnant_definition="contribution",
                    chunk_size=args.chunk_size,
                    arx_orders=result.arx_orders,
                    recipe=recipe,
                    arx_rate=arx_rate,
                ),
                out / "sweep" / f"r{r:g}",
            )
            for r in sweep_values
        ]
        sweep = []
        if points:
            results = run_studies(points, executor=executor, progress=not args.quiet)
            sweep = list(zip(sweep_values, results, strict=True))
    except StudyError as exc:
        raise CliError(str(exc)) from None
    if sweep:
        summary = write_report(result, out, sweep=sweep, started=t0)
    if not args.quiet:
        print(f"mlid reproduce: {summary['runs']} runs in {time.perf_counter() - t0:.1f} s")
        print(f"  Table 3 direction (ARX < FC for all 7): {summary['table3_direction_holds']}")
        print(f"  report: {out / 'report.md'}")
    return 0
