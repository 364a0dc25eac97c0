"""Run (or resume) a study: chunks through an executor, one file per chunk, resume.

Chunks run through a :class:`concurrent.futures.Executor` (a process pool, one worker per
core, by default). Any executor with ``submit`` works, e.g. a Dask ``distributed.Client``'s
``get_executor()`` or Ray's ``ray.util.multiprocessing`` pool wrapped as an executor. Every
chunk's result is written atomically to ``DIR/chunks/chunk_NNNNN.npz`` as it arrives; a
study started again in the same directory with the same settings resumes and computes only
the missing chunks. ``DIR/study.json`` holds the settings, the ARX orders and the chunk
format; a directory made with other settings, or holding chunks of another format, is
refused with a :class:`StudyError`.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import os
import time
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from identification.atomic import atomic_path, atomic_write_text
from identification.jsonio import dumps
from mlid.study.chunk import ChunkResult, process_chunk
from mlid.study.orders import choose_arx_orders
from mlid.study.results import CHUNK_FORMAT, StudyResult, StudyRuns
from mlid.study.settings import StudyError, StudySettings

__all__ = ["run_study"]

_SECONDS = "seconds/"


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
        Where chunks run; a ``ProcessPoolExecutor`` with one worker per core by default.
    progress : bool
        tqdm progress bar over chunks.
    on_chunk : callable, optional
        Called with the chunk index after each chunk is stored (tests use it to interrupt).

    Raises
    ------
    StudyError
        ``out`` is not writable, holds a study with other settings, or holds chunk files
        this version cannot read.
    """
    out = Path(out)
    t_start = time.perf_counter()
    stored = _prepare_dir(out, settings)
    chunk_dir = out / "chunks"
    done = _stored_chunks(chunk_dir, settings.n_chunks)
    t0 = time.perf_counter()
    if stored is not None and stored.get("arx_orders"):
        arx_orders = tuple(stored["arx_orders"])
    else:
        arx_orders = choose_arx_orders(settings)
    stage: dict[str, float] = {"arx_order_selection": time.perf_counter() - t0}
    meta = {
        "settings": settings.to_dict(),
        "arx_orders": list(arx_orders),
        "key": _settings_key(settings, arx_orders),
        "chunk_format": CHUNK_FORMAT,
    }
    atomic_write_text(out / "study.json", dumps(meta, indent=1))
    todo = [i for i in range(settings.n_chunks) if i not in done]
    _run_chunks(settings, arx_orders, todo, chunk_dir, executor, progress, on_chunk)
    parts, seconds = zip(
        *(_read_chunk(_chunk_path(chunk_dir, i)) for i in range(settings.n_chunks)), strict=True
    )
    for name in sorted({k for s in seconds for k in s}):
        stage[f"{name} (cpu, summed over workers)"] = sum(s.get(name, 0.0) for s in seconds)
    return StudyResult(
        settings=settings,
        arx_orders=arx_orders,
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
    executor: cf.Executor | None,
    progress: bool,
    on_chunk: Callable[[int], None] | None,
) -> None:
    """Compute the chunks ``todo`` and store each as it arrives."""
    bar = None
    if progress:
        from tqdm.auto import tqdm

        n = settings.n_chunks
        bar = tqdm(total=n, initial=n - len(todo), desc="study chunks", unit="chunk")
    own = executor is None
    if executor is None:
        executor = cf.ProcessPoolExecutor(
            max_workers=os.cpu_count() or 1, initializer=_single_threaded_blas
        )
    try:
        futures = [
            executor.submit(process_chunk, settings.to_dict(), i, tuple(arx_orders)) for i in todo
        ]
        for fut in cf.as_completed(futures):
            chunk: ChunkResult = fut.result()
            _write_chunk(_chunk_path(chunk_dir, chunk.index), chunk)
            if bar is not None:
                bar.update(1)
            if on_chunk is not None:
                on_chunk(chunk.index)
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
        if bar is not None:
            bar.close()


def _single_threaded_blas() -> None:
    """Pool initializer: one BLAS thread per worker (one worker per core already uses them
    all; nested BLAS threads made small QR calls up to 100x slower on the 2-core machine)."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def _settings_key(settings: StudySettings, arx_orders: Sequence[int]) -> str:
    d = {**settings.to_dict(), "arx_orders": list(arx_orders)}
    canonical = dumps({k: d[k] for k in sorted(d)}, indent=None)
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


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
    meta = out / "study.json"
    if not meta.exists():
        return None
    try:
        stored = json.loads(meta.read_text())
    except (OSError, ValueError) as exc:
        raise StudyError(f"cannot read {meta} to resume the study there: {exc}") from exc
    diff = _settings_diff(stored.get("settings", {}), settings)
    if diff:
        listed = ", ".join(f"{k}: {a!r} there, {b!r} now" for k, (a, b) in diff.items())
        raise StudyError(
            f"{out} holds a study made with other settings ({listed}); "
            "use another --out directory or the same settings to resume"
        )
    return stored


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


# --------------------------------------------------------------------------- chunk files
def _chunk_path(chunk_dir: Path, i: int) -> Path:
    return chunk_dir / f"chunk_{i:05d}.npz"


def _write_chunk(path: Path, chunk: ChunkResult) -> None:
    arrays = chunk.runs.to_arrays()
    arrays.update({_SECONDS + k: np.asarray(v) for k, v in chunk.seconds.items()})
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)


def _refuse(path: Path, why: str) -> StudyError:
    return StudyError(
        f"cannot resume from {path}: {why}; this version writes chunks in format "
        f"{CHUNK_FORMAT!r}. Delete {path.parent} to recompute its chunks, or use another "
        "--out directory"
    )


def _stored_format(path: Path) -> str | None:
    """The format tag of a chunk file (``None`` for files of the first format, untagged)."""
    try:
        with np.load(path) as z:
            return str(z["format"]) if "format" in z.files else None
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise _refuse(path, f"it is not a readable chunk file ({exc})") from exc


def _stored_chunks(chunk_dir: Path, n_chunks: int) -> set[int]:
    """Indices of the chunks already on disk, each checked to be of :data:`CHUNK_FORMAT`."""
    done = set()
    for i in range(n_chunks):
        path = _chunk_path(chunk_dir, i)
        if not path.exists():
            continue
        fmt = _stored_format(path)
        if fmt != CHUNK_FORMAT:
            found = "an untagged chunk of an older version" if fmt is None else f"format {fmt!r}"
            raise _refuse(path, f"it holds {found}")
        done.add(i)
    return done


def _read_chunk(path: Path) -> tuple[StudyRuns, dict[str, float]]:
    try:
        with np.load(path) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise _refuse(path, f"it is not a readable chunk file ({exc})") from exc
    if "format" not in arrays or str(arrays["format"]) != CHUNK_FORMAT:
        raise _refuse(path, "it is not a chunk of this version")
    seconds = {k[len(_SECONDS) :]: float(v) for k, v in arrays.items() if k.startswith(_SECONDS)}
    try:
        return StudyRuns.from_arrays(arrays), seconds
    except KeyError as exc:
        raise _refuse(path, f"it lacks the array {exc}") from exc
