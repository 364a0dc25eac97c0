"""A chunk file: one chunk's runs, with what proves they are this study's, complete and intact.

``DIR/chunks/chunk_NNNNN.npz`` holds :meth:`~mlid.study.results.StudyRuns.to_arrays` of the
chunk (tagged with :data:`~mlid.study.results.CHUNK_FORMAT`: per run, each method's
estimates, fitted parameters, their ``on_bound`` flags and statistics, and the run's status
``runs/status`` with the failure's message ``runs/failure``), the CPU seconds of its stages
(``seconds/<stage>``), and

* ``study/key`` -- the study's settings key (:meth:`StudySettings.key`: a hash of the
  settings that decide the numbers -- runs, seed, chunk size, remnant ratio and definition,
  ARX orders and rate, start); a chunk of another study has another key;
* ``study/settings`` -- those settings as JSON, so a refusal can say which of them differ;
* ``study/index`` and ``study/rows`` -- the chunk's index and its number of runs;
* ``study/sha256`` -- the sha256 of every other array (name, dtype, shape and bytes, in name
  order): an array changed after the chunk was written no longer matches it.

:func:`read_chunk` checks all of them against the study being resumed. A file whose bytes
cannot be read as an ``.npz`` at all (0 bytes, truncated, a damaged zip member) raises
:class:`UnreadableChunkError`; anything that reads but is not this study's intact chunk
raises :class:`~mlid.study.settings.StudyError`. Both name the file.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from identification.atomic import atomic_path
from identification.jsonio import dumps
from mlid.study.chunk import ChunkResult
from mlid.study.results import CHUNK_FORMAT, StudyRuns, per_run_arrays
from mlid.study.settings import StudyError, StudySettings

__all__ = ["UnreadableChunkError", "arrays_sha256", "chunk_path", "read_chunk", "write_chunk"]

_SECONDS = "seconds/"
_KEY, _SETTINGS, _INDEX, _ROWS, _SHA256 = (
    f"study/{n}" for n in ("key", "settings", "index", "rows", "sha256")
)
_DELETE = "Delete it to have it computed again, or use another --out directory"


class UnreadableChunkError(StudyError):
    """A chunk file whose bytes cannot be read as an ``.npz`` (0 bytes, truncated, damaged)."""


def chunk_path(chunk_dir: Path, index: int) -> Path:
    """``chunk_dir/chunk_NNNNN.npz``.

    Parameters
    ----------
    chunk_dir : Path
        The study's ``chunks/`` folder.
    index : int
        Chunk index.
    """
    return chunk_dir / f"chunk_{index:05d}.npz"


def arrays_sha256(arrays: Mapping[str, NDArray]) -> str:
    """sha256 (hex) of named arrays: name, dtype, shape and bytes of each, in name order.

    ``study/sha256`` itself is left out, so the digest of a chunk file's arrays is the one
    it stores.

    Parameters
    ----------
    arrays : mapping of str to ndarray
        A chunk's arrays.
    """
    digest = hashlib.sha256()
    for name in sorted(arrays):
        if name == _SHA256:
            continue
        a = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def write_chunk(
    path: Path, chunk: ChunkResult, settings: StudySettings, arx_orders: Sequence[int]
) -> None:
    """Write ``chunk`` atomically with the study's key, its index, rows and checksum.

    Parameters
    ----------
    path : Path
        :func:`chunk_path` of the chunk.
    chunk : ChunkResult
        What :func:`mlid.study.chunk.process_chunk` returned.
    settings : StudySettings
        The study.
    arx_orders : sequence of int
        The ARX orders held for it.
    """
    arrays = chunk.runs.to_arrays()
    arrays.update({_SECONDS + k: np.asarray(v) for k, v in chunk.seconds.items()})
    arrays[_KEY] = np.asarray(settings.key(arx_orders))
    arrays[_SETTINGS] = np.asarray(dumps(settings.decisive(arx_orders), indent=None))
    arrays[_INDEX] = np.asarray(chunk.index)
    arrays[_ROWS] = np.asarray(chunk.runs.n_runs)
    arrays[_SHA256] = np.asarray(arrays_sha256(arrays))
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)


def read_chunk(
    path: Path, settings: StudySettings, arx_orders: Sequence[int], index: int
) -> tuple[StudyRuns, dict[str, float]]:
    """Chunk ``index`` of the study, checked to be its own, complete and unchanged.

    Parameters
    ----------
    path : Path
        The chunk file.
    settings : StudySettings
        The study being resumed.
    arx_orders : sequence of int
        The ARX orders held for it.
    index : int
        The chunk's index (from the file name).

    Returns
    -------
    runs : StudyRuns
        The chunk's runs.
    seconds : dict of str to float
        CPU time [s] of its stages.

    Raises
    ------
    UnreadableChunkError
        The file's bytes are not a readable ``.npz``.
    StudyError
        It is of another format, lacks an entry, does not match its checksum, belongs to
        another study (the message lists the settings that differ), holds another chunk, or
        has per-run arrays of another number of rows than its chunk's runs.
    """
    arrays = _load(path)
    fmt = str(arrays["format"]) if "format" in arrays else None
    if fmt != CHUNK_FORMAT:
        found = "an untagged chunk of an older version" if fmt is None else f"format {fmt!r}"
        raise _refuse(
            path,
            f"it holds {found}; this version writes chunks in format {CHUNK_FORMAT!r}",
            f"Delete {path.parent} to recompute its chunks, or use another --out directory",
        )
    required = (
        _KEY,
        _SETTINGS,
        _INDEX,
        _ROWS,
        _SHA256,
        "methods",
        "spectra/n_runs",
        "runs/status",
        "runs/failure",
    )
    missing = [k for k in required if k not in arrays]
    if missing:
        raise _refuse(path, f"it lacks the entries {missing}", _DELETE)
    if str(arrays[_SHA256]) != arrays_sha256(arrays):
        raise _refuse(
            path,
            "its arrays do not match the sha256 checksum stored with them "
            "(the file was changed after it was written)",
            _DELETE,
        )
    if str(arrays[_KEY]) != settings.key(arx_orders):
        raise _refuse(
            path,
            f"it belongs to another study ({_settings_diff(arrays, settings, arx_orders)})",
            "Use another --out directory, or the settings it was made with to resume it",
        )
    _check_rows(path, arrays, settings, index)
    seconds = {k[len(_SECONDS) :]: float(v) for k, v in arrays.items() if k.startswith(_SECONDS)}
    try:
        return StudyRuns.from_arrays(arrays), seconds
    except KeyError as exc:
        raise _refuse(path, f"it lacks the array {exc}", _DELETE) from exc


def _load(path: Path) -> dict[str, NDArray]:
    if not path.is_file():
        raise _refuse(path, "it is not a regular file", "Remove it")
    try:
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    except PermissionError as exc:
        raise StudyError(f"cannot read the chunk file {path}: {exc.strerror}") from exc
    except (OSError, EOFError, ValueError, zipfile.BadZipFile) as exc:
        # np.load: EOFError for 0 bytes, BadZipFile for a truncated file or a damaged member
        # (CRC), ValueError for bytes that are no .npz at all.
        raise UnreadableChunkError(
            f"chunk file {path} is unreadable ({type(exc).__name__}: {exc})"
        ) from exc
    except AttributeError as exc:  # np.load of a plain .npy returns an array, not an archive
        raise UnreadableChunkError(f"chunk file {path} is not an .npz archive") from exc


def _refuse(path: Path, why: str, advice: str) -> StudyError:
    return StudyError(f"cannot resume from {path}: {why}. {advice}")


def _settings_diff(
    arrays: Mapping[str, NDArray], settings: StudySettings, arx_orders: Sequence[int]
) -> str:
    """``"seed: 0 there, 1 now; ..."`` from the chunk's stored settings."""
    mine = settings.decisive(arx_orders)
    try:
        theirs = json.loads(str(arrays[_SETTINGS]))
        if not isinstance(theirs, dict):
            raise ValueError("not an object")
    except ValueError:
        return "its stored settings are unreadable"
    diff = [
        f"{k}: {theirs.get(k)!r} there, {mine.get(k)!r} now"
        for k in sorted(set(mine) | set(theirs))
        if theirs.get(k) != mine.get(k)
    ]
    return "; ".join(diff) or "settings key differs"


def _check_rows(
    path: Path, arrays: Mapping[str, NDArray], settings: StudySettings, index: int
) -> None:
    """The chunk is chunk ``index`` and every per-run array has one row per run."""
    rows = settings.chunk_runs(index)
    if int(arrays[_INDEX]) != index:
        raise _refuse(path, f"it holds chunk {int(arrays[_INDEX])}, not {index}", _DELETE)
    if int(arrays[_ROWS]) != rows:
        raise _refuse(
            path, f"it holds {int(arrays[_ROWS])} runs where chunk {index} has {rows}", _DELETE
        )
    counts = {k: (a.shape[0] if a.ndim else 0) for k, a in per_run_arrays(arrays).items()}
    counts["spectra/n_runs"] = int(arrays["spectra/n_runs"])
    bad = {k: n for k, n in counts.items() if n != rows}
    if bad:
        listed = ", ".join(f"{k} has {n}" for k, n in sorted(bad.items())[:4])
        more = f" and {len(bad) - 4} more" if len(bad) > 4 else ""
        raise _refuse(
            path, f"its per-run arrays must have {rows} rows (its runs): {listed}{more}", _DELETE
        )
