"""The report folder: a complete report, or one that says it is incomplete.

A report is a dozen files (tables, figures, ``report.md``, ``summary.json``) in the study's
directory, beside its ``study.json`` and ``chunks/``, which stay where a resumed study finds
them. :func:`staged_report` has them written into a hidden staging folder inside it
(``.report.<pid>-<8 hex>.part/``, the temporary-name form of :mod:`identification.atomic`),
so nothing of a report being made -- no table of it, no half-drawn png -- is ever under a
report file's name. When every file is staged, they are published:

1. :data:`MARKER` (``REPORT_INCOMPLETE.txt``) is written into the folder, saying so;
2. the old ``summary.json`` -- the manifest -- is removed;
3. the staged files are renamed into place (each rename atomic), ``summary.json`` last;
4. the staging folder, then the marker, are removed.

A folder therefore holds a complete report, whose ``summary.json`` says ``"complete": true``
and lists every other file of it with its sha256 (``"files"``); or, interrupted while
publishing (a dozen renames), the marker; or, interrupted while staging, the previous report
untouched (or none). A staging folder left by a killed writer is removed by the next study or
report in that folder (:func:`mlid.study.leftovers.remove_leftovers`). :func:`read_report`
checks a folder.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from identification.atomic import atomic_write_text
from identification.errors import InputError
from mlid.study.leftovers import remove_leftovers

__all__ = ["MANIFEST", "MARKER", "ReportError", "file_digests", "read_report", "staged_report"]

#: The manifest, published last: the summary with ``"complete"`` and ``"files"``.
MANIFEST = "summary.json"

#: Present in a folder while its report is being published, and after an interruption.
MARKER = "REPORT_INCOMPLETE.txt"

_MARKER_TEXT = (
    "This report is incomplete: it was being written, or its writing was interrupted.\n"
    "Run `mlid reproduce` again with the same settings and --out to finish it (the study's\n"
    "chunks are kept and resumed). A complete report has no REPORT_INCOMPLETE.txt, and its\n"
    "summary.json lists every file of it with its sha256.\n"
)


class ReportError(InputError):
    """A report folder that is incomplete, or whose files are not those its manifest lists."""


@contextmanager
def staged_report(out: str | Path) -> Iterator[Path]:
    """Yield a staging folder in ``out``; publish its files into ``out`` when the block ends.

    Write every report file into the yielded folder, :data:`MANIFEST` among them; on an
    exception the staging folder is removed and ``out`` is left as it was.

    Parameters
    ----------
    out : path
        The report folder (created if missing).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    remove_leftovers(out)
    stage = out / f".report.{os.getpid()}-{uuid.uuid4().hex[:8]}.part"
    stage.mkdir()
    try:
        yield stage
        _publish(stage, out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _publish(stage: Path, out: Path) -> None:
    """Rename the staged files into ``out``, the manifest last, inside the marker's life."""
    names = sorted(p.name for p in stage.iterdir())
    if MANIFEST not in names:
        raise RuntimeError(f"a report is published with its {MANIFEST}; none was staged")
    atomic_write_text(out / MARKER, _MARKER_TEXT)
    (out / MANIFEST).unlink(missing_ok=True)
    for name in [n for n in names if n != MANIFEST] + [MANIFEST]:
        os.replace(stage / name, out / name)
    stage.rmdir()
    (out / MARKER).unlink()


def file_digests(folder: str | Path) -> dict[str, str]:
    """``{name: sha256 hex}`` of the files in ``folder`` (the manifest's ``"files"``).

    Parameters
    ----------
    folder : path
        A staging folder, before its :data:`MANIFEST` is written into it.
    """
    folder = Path(folder)
    return {p.name: _sha256(p) for p in sorted(folder.iterdir()) if p.is_file()}


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_report(out: str | Path) -> dict[str, Any]:
    """The manifest of a complete report folder, every file it lists checked.

    Parameters
    ----------
    out : path
        A report folder (:func:`mlid.report.write_report`).

    Returns
    -------
    dict
        The manifest as the report wrote it (its summary).

    Raises
    ------
    ReportError
        The folder holds :data:`MARKER`; has no readable ``summary.json`` object saying
        ``"complete": true`` with ``"files"``; or a file it lists is missing or differs from
        its sha256.
    """
    out = Path(out)
    again = "run mlid reproduce again with the same settings and --out to finish it"
    if (out / MARKER).exists():
        raise ReportError(f"the report in {out} is incomplete ({out / MARKER} is there); {again}")
    manifest = out / MANIFEST
    try:
        summary = json.loads(manifest.read_text())
    except FileNotFoundError:
        raise ReportError(f"{out} holds no complete report: no {MANIFEST}; {again}") from None
    except (OSError, ValueError) as exc:
        raise ReportError(f"cannot read the report's manifest {manifest}: {exc}") from exc
    if not (isinstance(summary, dict) and summary.get("complete") is True):
        raise ReportError(f"{manifest} does not say the report is complete; {again}")
    files = summary.get("files")
    if not isinstance(files, dict):
        raise ReportError(f"{manifest} lists no report files ('files'); {again}")
    for name, digest in files.items():
        path = out / name
        if not path.is_file():
            raise ReportError(f"the report in {out} lacks {name}, listed in {manifest}; {again}")
        if _sha256(path) != digest:
            raise ReportError(
                f"{path} is not the file the report wrote (its sha256 differs from {manifest}'s)"
            )
    return summary
