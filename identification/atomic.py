"""Atomic file output: results appear under their name complete or not at all."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_text"]


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` when the block succeeds.

    The temporary name is unique to this writer (``.report.<pid>-<random>.part.md``: hidden,
    so a listing or glob of the folder never shows it, and two writers of the same file never
    share it) and keeps the suffix, so writers that infer the format from it (matplotlib,
    ``scipy.io``) work unchanged. On an exception the partial file is
    removed and ``path`` is left as it was: an interrupted write never leaves a truncated file
    under the final name.
    """
    path = Path(path)
    tag = f"{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp = path.with_name(f".{path.stem}.{tag}.part{path.suffix}")
    try:
        yield tmp
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)
