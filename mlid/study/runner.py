"""Run (or resume) a study: chunks through an executor, one checked file per chunk.

Chunks run through a :class:`concurrent.futures.Executor`: by default a process pool with one
worker per core whose workers die with this process, even when it is killed
(:mod:`mlid.study.workers`). Any executor with ``submit`` works, e.g. a Dask
``distributed.Client``'s ``get_executor()`` or Ray's ``ray.util.multiprocessing`` pool wrapped
as an executor. Every chunk's result is written atomically to ``DIR/chunks/chunk_NNNNN.npz``
as it arrives, with the study's settings key, its index and row count and a sha256 of its
arrays (:mod:`mlid.study.chunk_file`). ``DIR/study.json`` holds the settings, the ARX orders
and the chunk format.

The chunks' runs are taken into the study's :class:`~mlid.study.summary.StudySummary` one
chunk at a time, in run order (:mod:`mlid.study.summary` says what is accumulated and what
is kept per run): a chunk computed while it is the next in run order is taken as it
arrives, one that arrives early is read back from its file when its turn comes, and no
finished chunk is held until the last arrives, so memory holds a few chunks whatever the
number of runs. :func:`run_studies` runs several studies (a remnant sweep's points) with
every chunk of every study on one executor at once, each study in its own directory.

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
import os
import re
import sys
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
from mlid.study.summary import StudyAccumulator
from mlid.study.workers import process_pool

__all__ = ["run_studies", "run_study"]

_CHUNK_NAME = re.compile(r"^chunk_(\d+)\.npz$")


def run_study(
    settings: StudySettings,
    out: str | Path,
    *,
    executor: cf.Executor | None = None,
    progress: bool = True,
    on_chunk: Callable[[int], None] | None = None,
) -> StudyResult:
    """Run (or resume) the study's chunks and return what the report reads of its runs.

    The chunks' runs are accumulated one chunk at a time, in run order
    (:class:`~mlid.study.summary.StudyAccumulator`): memory holds a few chunks whatever the
    number of runs.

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
    (result,) = run_studies(
        [(settings, out)], executor=executor, progress=progress, on_chunk=on_chunk
    )
    return result


def run_studies(
    studies: Sequence[tuple[StudySettings, str | Path]],
    *,
    executor: cf.Executor | None = None,
    progress: bool = True,
    on_chunk: Callable[[int], None] | None = None,
) -> list[StudyResult]:
    """Run (or resume) several studies at once: every study's chunks on one executor.

    Each study keeps its own directory (``study.json``, ``chunks/``, resume) as with
    :func:`run_study`; their chunks are all submitted before the first result is awaited, so
    no study waits for another's last chunk (a remnant sweep's points run side by side).
    Each chunk is a function of its study's settings and index alone, so every study's
    results are those of the study run on its own, bit for bit.

    Parameters
    ----------
    studies : sequence of (StudySettings, path)
        The studies and their output directories (distinct).
    executor, progress, on_chunk
        As for :func:`run_study`; one progress bar over every study's chunks. ``on_chunk``
        is given the chunk's index only, not its study.

    Returns
    -------
    list of StudyResult
        In the order of ``studies``. Each one's ``wall_seconds`` is the whole batch's (the
        studies ran side by side; no study has a wall time of its own).

    Raises
    ------
    StudyError
        Two studies share a directory, or as :func:`run_study` for any of them.
    """
    t_start = time.perf_counter()
    dirs = [Path(out).resolve() for _, out in studies]
    if len(set(dirs)) != len(dirs):
        raise StudyError(f"studies run together need distinct --out directories; got {dirs}")
    plans = [_Plan(settings, Path(out)) for settings, out in studies]
    todo = [(p, i) for p in plans for i in p.todo]
    own = executor is None
    if own and todo:
        # Forked after the order selection, the pool's workers inherit this process's imports,
        # its compiled kernels and its cached noise-free run
        # (agents.simulation.deterministic_part) instead of computing them again.
        _load_fit_kernel()
        executor = process_pool()
    try:
        if todo:
            assert executor is not None
            _run_chunks(todo, executor, progress, on_chunk)
    finally:
        if own and executor is not None:
            executor.shutdown(wait=True, cancel_futures=True)
    wall = time.perf_counter() - t_start
    return [p.result(wall) for p in plans]


def _load_fit_kernel() -> None:
    """Load the fit's compiled kernels here (from numba's cache, or compiled once: 5-10 s
    after a change of their source) by one tiny fit; the order selection has loaded the
    flight's, the remnant's, the decimation's and the ARX fit's. Forked workers then inherit
    them rather than each loading or compiling its own."""
    from identification.fit import fit_pilot_model_batch
    from identification.pilot_model import PilotModelParameters

    w = np.array([1.0, 3.0, 9.0])
    p = PilotModelParameters()
    fit_pilot_model_batch(w, p.Hpe(w)[None], p.Hpx(w)[None])


class _Plan:
    """One study being run: its directory, orders, chunks on disk, and its runs taken so far.

    Chunks are taken into the accumulator in run order: one computed while it is the next is
    taken as it arrives; one that arrives early (or was on disk) is read back from its file
    when its turn comes, so memory holds no chunk waiting for another.
    """

    def __init__(self, settings: StudySettings, out: Path) -> None:
        self.settings, self.out = settings, out
        stored = _prepare_dir(out, settings)
        self.chunk_dir = out / "chunks"
        remove_leftovers(out)
        remove_leftovers(self.chunk_dir)
        t1 = time.perf_counter()
        if settings.arx_orders is not None:
            self.arx_orders = tuple(settings.arx_orders)
        elif stored is not None and stored.get("arx_orders") is not None:
            self.arx_orders = tuple(stored["arx_orders"])
        else:
            self.arx_orders = tuple(choose_arx_orders(settings))
        self.stage: dict[str, float] = {"arx_order_selection": time.perf_counter() - t1}
        done = _stored_chunks(self.chunk_dir, settings, self.arx_orders)
        meta = {
            "settings": settings.to_dict(),
            "arx_orders": list(self.arx_orders),
            "key": settings.key(self.arx_orders),
            "chunk_format": CHUNK_FORMAT,
        }
        atomic_write_text(out / "study.json", dumps(meta, indent=1))
        self.resumed = len(done)
        self.todo = [i for i in range(settings.n_chunks) if i not in done]
        self._on_disk = set(done)
        self._next = 0
        self._acc = StudyAccumulator()
        self._seconds: list[dict[str, float]] = []
        self._drain()

    def stored(self, chunk: ChunkResult) -> None:
        """``chunk`` was written to its file: take it now if it is the next, else later."""
        self._on_disk.add(chunk.index)
        if chunk.index == self._next:
            self._take(chunk.runs, chunk.seconds)
        self._drain()

    def _take(self, runs: StudyRuns, seconds: dict[str, float]) -> None:
        self._acc.add(runs)
        self._seconds.append(seconds)
        self._on_disk.discard(self._next)
        self._next += 1

    def _drain(self) -> None:
        while self._next in self._on_disk:
            i = self._next
            self._take(
                *read_chunk(chunk_path(self.chunk_dir, i), self.settings, self.arx_orders, i)
            )

    def result(self, wall: float) -> StudyResult:
        """The study's result once every chunk is stored."""
        self._drain()
        if self._next != self.settings.n_chunks:  # pragma: no cover - every chunk is stored
            raise StudyError(f"{self.out}: chunk {self._next} was not computed")
        stage = dict(self.stage)
        for name in sorted({k for s in self._seconds for k in s}):
            stage[f"{name} (cpu, summed over workers)"] = sum(
                s.get(name, 0.0) for s in self._seconds
            )
        return StudyResult(
            settings=self.settings,
            arx_orders=self.arx_orders,
            runs=self._acc.summary(),
            stage_seconds=stage,
            wall_seconds=wall,
            resumed_chunks=self.resumed,
        )


def _run_chunks(
    todo: Sequence[tuple[_Plan, int]],
    executor: cf.Executor,
    progress: bool,
    on_chunk: Callable[[int], None] | None,
) -> None:
    """Compute the chunks ``todo`` on ``executor``, store and take each as it arrives.

    Every chunk is submitted at once; a finished future is dropped as soon as its chunk is
    stored (``as_completed`` would hold every result until the last arrived).
    """
    bar = None
    if progress:
        from tqdm.auto import tqdm

        total = sum(p.settings.n_chunks for p in {id(p): p for p, _ in todo}.values())
        bar = tqdm(total=total, initial=total - len(todo), desc="study chunks", unit="chunk")
    try:
        pending = {
            executor.submit(process_chunk, p.settings.to_dict(), i, p.arx_orders): p
            for p, i in todo
        }
        while pending:
            finished = cf.wait(pending, return_when=cf.FIRST_COMPLETED).done
            while finished:
                fut = finished.pop()
                plan = pending.pop(fut)
                index = _store(fut.result(), plan)
                del fut  # its chunk is taken or on disk: not held until the last arrives
                if bar is not None:
                    bar.update(1)
                if on_chunk is not None:
                    on_chunk(index)
    finally:
        if bar is not None:
            bar.close()


def _store(chunk: ChunkResult, plan: _Plan) -> int:
    """Write ``chunk`` to its file, warn of its failed runs, hand it to ``plan``; its index."""
    write_chunk(chunk_path(plan.chunk_dir, chunk.index), chunk, plan.settings, plan.arx_orders)
    _warn_failed_runs(chunk, plan.settings)
    plan.stored(chunk)
    return chunk.index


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
        stacklevel=_caller_level(),
    )


def _caller_level() -> int:
    """``stacklevel`` that points a warning at the first caller outside ``mlid.study``.

    For the function calling ``warnings.warn``: ``run_study``, ``run_studies`` and the
    helpers between them are skipped whichever entry point the user called.
    """
    here = os.path.dirname(os.path.abspath(__file__))
    frame, level = sys._getframe(1), 1
    while frame is not None and os.path.dirname(os.path.abspath(frame.f_code.co_filename)) == here:
        frame, level = frame.f_back, level + 1
    return level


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
            warnings.warn(
                f"{exc}; it is deleted and computed again",
                StudyWarning,
                stacklevel=_caller_level(),
            )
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
