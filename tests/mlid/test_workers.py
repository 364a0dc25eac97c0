"""The study's process pool: each worker keeps its freed memory (glibc) and limits BLAS."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from mlid.study import workers


def _glibc() -> bool:
    return sys.platform.startswith("linux") and bool(os.confstr("CS_GNU_LIBC_VERSION"))


@pytest.mark.skipif(not _glibc(), reason="mallopt is glibc's")
def test_glibc_takes_both_malloc_settings() -> None:
    # mallopt returns 1 for a setting it took, 0 for one it refused: both must be taken.
    assert workers.keep_freed_memory() is True


def _pid() -> int:
    return os.getpid()


def test_every_worker_of_the_pool_keeps_its_freed_memory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The workers are forked: they inherit this stand-in, which leaves a file per worker.
    def mark() -> bool:
        (tmp_path / str(os.getpid())).touch()
        return True

    monkeypatch.setattr(workers, "keep_freed_memory", mark)
    pool = workers.process_pool(max_workers=2)
    try:
        pids = {pool.submit(_pid).result() for _ in range(4)}
    finally:
        pool.shutdown(wait=True)
    assert pids <= {int(p.name) for p in tmp_path.iterdir()}
