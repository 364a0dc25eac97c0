"""The study's process pool: each worker keeps its freed memory (glibc) and limits BLAS."""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mlid.study import workers


def _glibc() -> bool:
    return sys.platform.startswith("linux") and bool(os.confstr("CS_GNU_LIBC_VERSION"))


@pytest.mark.skipif(not _glibc(), reason="mallopt is glibc's")
def test_glibc_takes_both_malloc_settings() -> None:
    # mallopt returns 1 for a setting it took, 0 for one it refused: both must be taken. In
    # a process of its own: the setting would stay with this test process for good.
    code = (
        "from mlid.study.workers import keep_freed_memory as k; raise SystemExit(0 if k() else 1)"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def _pid() -> int:
    return os.getpid()


@pytest.mark.skipif(
    multiprocessing.get_start_method() != "fork",
    reason="the stand-in reaches the workers by fork (the pool's default start on Linux <= 3.13)",
)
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
