"""Run (or resume) a study: chunks through an executor, one checked file per chunk.

Chunks run through a :class:`concurrent.futures.Executor`: by default a process pool with one
worker per core whose workers die with this process, even when it is killed
(:mod:`mlid.study.workers`). Any executor with ``submit`` works, e.g. a Dask
``distributed.Client``'s ``get_executor()`` or Ray's ``ray.util.multiprocessing`` pool wrapped
as an executor. Every chunk's result is written atomically to ``DIR/chunks/chunk_NNNNN.npz``
as it arrives, with the study's settings key, its index and row count and a sha256 of its
arrays (:mod:`mlid.study.chunk_file`). ``DIR/study.json`` holds the settings, the ARX orders
and the chunk format.

A run that the toolkit refuses (a singular FC run, a zero standard deviation in a fit) is a
NaN row of its chunk, which goes on (:mod:`mlid.study.chunk`); each chunk with such runs
gives a :class:`StudyWarning` naming them as it arrives.

Resume. A study started again in the same directory computes only the chunks not on disk.
First every chunk file there is checked against the study, whether or not ``study.json`` is
there (the chunks carry their own settings key):

* a chunk of another study (another seed, run count, chunk size, remnant ratio or
  definition, ARX orders or rate), of another format, changed after it was written (its
  arrays do not match their sha256), holding another chunk's index, or with a per-run array
  of other than its chunk's number of rows -- and a chunk file beyond the study's last
  chunk -- is refused with a :class:`StudyError` naming the file and what does not match.
  None of these is repaired: each says the directory holds something other than this
  study's own results, and only the user can say which to keep.
* a chunk file whose bytes cannot be read as an ``.npz`` at all (0 bytes, truncated, a
  damaged zip member: what a cut copy, or a machine that stopped before the data reached
  the disk, leaves) is deleted and computed again, with a :class:`StudyWarning` naming it.
  Decision: recompute, not refuse. Its content is lost either way, and a chunk is a
  deterministic function of the settings and its index (remnants from
  ``default_rng([seed, i])``), so the recomputed chunk holds the numbers the lost one held.

A ``study.json`` that cannot be read, is not JSON, is not an object with the settings, holds
malformed ARX orders, or holds other settings is refused with a :class:`StudyError` naming
the file (for other settings: which differ). Temporary files of writers that were killed
are removed (:mod:`mlid.study.leftovers`).
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import re
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from identification.atomic import atomic_write_text
from identification.jsonio import dumps
from identification.orders import OrderError, check_orders
from mlid.study.chunk import ChunkResult, process_chunk
from mlid.study.chunk_file import (
    UnreadableChunkError,
    chunk_path,
    read_chunk,
    write_chunk,
)
from mlid.study.leftovers import remove_leftovers
from mlid.study.orders import choose_arx_orders
from mlid.study.results import CHUNK_FORMAT, RUN_STATUS, StudyResult, StudyRuns
from mlid.study.settings import StudyError, StudySettings, StudyWarning
from mlid.study.workers import process_pool

__all__ = ["run_study"]

_CHUNK_NAME = re.compile(r"^chunk_(\d+)\.npz$")


def run_study(
    settings: StudySettings,
    out: str | Path,
    *,
    executor: cf.Executor | None = None,
    progress: bool = True,
    on_chunk: Callable[[int], None] | None = None,
) -> StudyResult:
    """Run (or resume) the study's chunks and return the concatenated summaries.

    Parameters
    ----------
    settings : StudySettings
        The study.
    out : path
        Output directory; chunk results go to ``out/chunks/`` as they arrive.
    executor : concurrent.futures.Executor, optional
        Where chunks run; by default a process pool with one worker per core
        (:func:`mlid.study.workers.process_pool`), shut down before this returns.
    progress : bool
        tqdm progress bar over chunks.
    on_chunk : callable, optional
        Called with the chunk index after each chunk is stored (tests use it to interrupt).

    Raises
    ------
    StudyError
        ``out`` is not writable, its ``study.json`` is unreadable or of other settings, or
        a chunk file there is not this study's intact chunk (see the module's docstring).

    Warns
    -----
    StudyWarning
        For each unreadable chunk file, deleted and computed again, and for each chunk
        computed with failed runs (NaN rows; named with their reasons).
    """
    out = Path(out)
    t_start = time.perf_counter()
    stored = _prepare_dir(out, settings)
    chunk_dir = out / "chunks"
    remove_leftovers(out)
    remove_leftovers(chunk_dir)
    t0 = time.perf_counter()
    if settings.arx_orders is not None:
        arx_orders = settings.arx_orders
    elif stored is not None and stored.get("arx_orders") is not None:
        arx_orders = tuple(stored["arx_orders"])
    else:
        arx_orders = choose_arx_orders(settings)
    stage: dict[str, float] = {"arx_order_selection": time.perf_counter() - t0}
    done = _stored_chunks(chunk_dir, settings, arx_orders)
    meta = {
        "settings": settings.to_dict(),
        "arx_orders": list(arx_orders),
        "key": settings.key(arx_orders),
        "chunk_format": CHUNK_FORMAT,
    }
    atomic_write_text(out / "study.json", dumps(meta, indent=1))
    todo = [i for i in range(settings.n_chunks) if i not in done]
    own = executor is None
    if own and todo:
        # Forked after the order selection, the pool's workers inherit this process's imports
        # and its cached noise-free run (agents.simulation.deterministic_part, about 1 s
        # each) instead of computing them again.
        executor = process_pool()
    try:
        if todo:
            _run_chunks(settings, arx_orders, todo, chunk_dir, executor, progress, on_chunk)
    finally:
        if own and executor is not None:
            executor.shutdown(wait=True, cancel_futures=True)
    parts, seconds = zip(
        *(
            read_chunk(chunk_path(chunk_dir, i), settings, arx_orders, i)
            for i in range(settings.n_chunks)
        ),
        strict=True,
    )
    for name in sorted({k for s in seconds for k in s}):
        stage[f"{name} (cpu, summed over workers)"] = sum(s.get(name, 0.0) for s in seconds)
    return StudyResult(
        settings=settings,
        arx_orders=tuple(arx_orders),
        runs=StudyRuns.concatenate(parts),
        stage_seconds=stage,
        wall_seconds=time.perf_counter() - t_start,
        resumed_chunks=len(done),
    )


def _run_chunks(
    settings: StudySettings,
    arx_orders: Sequence[int],
    todo: Sequence[int],
    chunk_dir: Path,
    executor: cf.Executor,
    progress: bool,
    on_chunk: Callable[[int], None] | None,
) -> None:
    """Compute the chunks ``todo`` on ``executor`` and store each as it arrives."""
    bar = None
    if progress:
        from tqdm.auto import tqdm

        n = settings.n_chunks
        bar = tqdm(total=n, initial=n - len(todo), desc="study chunks", unit="chunk")
    try:
        futures = [
            executor.submit(process_chunk, settings.to_dict(), i, tuple(arx_orders)) for i in todo
        ]
        for fut in cf.as_completed(futures):
            chunk: ChunkResult = fut.result()
            write_chunk(chunk_path(chunk_dir, chunk.index), chunk, settings, arx_orders)
            _warn_failed_runs(chunk, settings)
            if bar is not None:
                bar.update(1)
            if on_chunk is not None:
                on_chunk(chunk.index)
    finally:
        if bar is not None:
            bar.close()


def _warn_failed_runs(chunk: ChunkResult, settings: StudySettings) -> None:
    """A :class:`StudyWarning` naming the runs of ``chunk`` that failed (NaN rows), if any."""
    runs = chunk.runs
    rows = np.flatnonzero(runs.failed)
    if rows.size == 0:
        return
    first = chunk.index * settings.chunk_size
    listed = ", ".join(
        f"run {first + int(i)} ({RUN_STATUS[int(runs.status[i])]}: {runs.failure[i]})"
        for i in rows[:3]
    )
    more = f" and {rows.size - 3} more" if rows.size > 3 else ""
    warnings.warn(
        f"chunk {chunk.index}: {rows.size} of {runs.n_runs} runs failed and are NaN rows "
        f"(counted in the report's summary.json): {listed}{more}",
        StudyWarning,
        stacklevel=4,
    )


def _stored_chunks(chunk_dir: Path, settings: StudySettings, arx_orders: Sequence[int]) -> set[int]:
    """Indices of the chunks on disk that are this study's, intact; unreadable ones deleted."""
    n = settings.n_chunks
    for path in sorted(chunk_dir.glob("chunk_*.npz")):
        match = _CHUNK_NAME.match(path.name)
        if match is None or int(match[1]) < n:
            continue
        try:  # a chunk of another study says how its settings differ
            read_chunk(path, settings, arx_orders, int(match[1]))
        except UnreadableChunkError:
            pass
        raise StudyError(
            f"cannot resume from {path}: it is beyond this study's last chunk ({n} chunks of "
            f"{settings.chunk_size} runs for {settings.runs} runs). Use another --out directory"
        )
    done = set()
    for i in range(n):
        path = chunk_path(chunk_dir, i)
        if not path.exists():
            continue
        try:
            read_chunk(path, settings, arx_orders, i)
        except UnreadableChunkError as exc:
            warnings.warn(f"{exc}; it is deleted and computed again", StudyWarning, stacklevel=3)
            path.unlink()
            continue
        done.add(i)
    return done


# ------------------------------------------------------------------------ the directory
def _prepare_dir(out: Path, settings: StudySettings) -> dict[str, Any] | None:
    """Create or check the output directory; the stored study.json if resuming."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "chunks").mkdir(exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as exc:
        raise StudyError(f"output directory {str(out)!r} is not writable: {exc}") from exc
    stored = _read_study_json(out / "study.json")
    if stored is None:
        return None
    diff = _settings_diff(stored["settings"], settings)
    if diff:
        listed = ", ".join(f"{k}: {a!r} there, {b!r} now" for k, (a, b) in diff.items())
        raise StudyError(
            f"{out} holds a study made with other settings ({listed}); "
            "use another --out directory or the same settings to resume"
        )
    return stored


def _read_study_json(path: Path) -> dict[str, Any] | None:
    """``study.json`` checked to be an object with the settings (and orders, if any)."""
    if not path.exists():
        return None
    advice = (
        "delete it to resume from the chunks alone (each carries its study's settings key and "
        "is checked), or use another --out directory"
    )
    try:
        stored = json.loads(path.read_text())
    except OSError as exc:
        raise StudyError(f"cannot read {path} to resume the study there: {exc}") from exc
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError
        raise StudyError(f"{path} is not valid JSON ({exc}); {advice}") from exc
    if not isinstance(stored, dict) or not isinstance(stored.get("settings"), dict):
        found = (
            "an object without a 'settings' object"
            if isinstance(stored, dict)
            else f"a JSON {_json_type(stored)}"
        )
        raise StudyError(
            f"{path} does not hold a study: expected a JSON object with the study's "
            f"'settings', found {found}; {advice}"
        )
    if stored.get("arx_orders") is not None:
        try:
            check_orders(stored["arx_orders"])
        except (TypeError, OrderError) as exc:
            raise StudyError(f"{path} holds malformed 'arx_orders' ({exc}); {advice}") from exc
    return stored


def _json_type(value: Any) -> str:
    names = {list: "list", str: "string", bool: "boolean", int: "number", float: "number"}
    return "null" if value is None else names.get(type(value), type(value).__name__)


def _settings_diff(theirs: dict[str, Any], settings: StudySettings) -> dict[str, tuple]:
    """The settings that differ, ``{name: (stored, given)}`` (orders only where given)."""
    mine = settings.to_dict()
    diff = {
        k: (theirs.get(k), mine[k]) for k in mine if k != "arx_orders" and theirs.get(k) != mine[k]
    }
    if settings.arx_orders is not None and theirs.get("arx_orders") not in (
        None,
        list(settings.arx_orders),
    ):
        diff["arx_orders"] = (theirs.get("arx_orders"), list(settings.arx_orders))
    return diff
