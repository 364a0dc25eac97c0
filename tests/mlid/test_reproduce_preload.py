"""mlid reproduce imports the report's modules once workers + 1 chunks are left."""

from __future__ import annotations

import threading

import pytest

import mlid.report.figures
from mlid.cli.reproduce import _preload


@pytest.mark.parametrize(
    ("chunks", "workers", "first"), [(10, 2, 7), (10, 4, 5), (3, 2, 1), (1, 2, 1)]
)
def test_the_preload_starts_when_workers_plus_one_chunks_are_left(
    monkeypatch: pytest.MonkeyPatch, chunks: int, workers: int, first: int
) -> None:
    started = threading.Event()
    monkeypatch.setattr(mlid.report.figures, "preload_matplotlib", started.set)
    on_chunk = _preload(chunks, workers)
    for i in range(chunks):
        on_chunk(i)
        # the thread is started after chunk number `first` (1-based) is stored, not before
        assert started.wait(5.0 if i + 1 >= first else 0.05) == (i + 1 >= first), i
