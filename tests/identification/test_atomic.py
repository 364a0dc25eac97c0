"""Atomic output: complete under the final name, or nothing."""

from __future__ import annotations

from pathlib import Path

import pytest

from identification.atomic import atomic_path, atomic_write_text


def test_atomic_write_and_failure_leaves_old_content(tmp_path: Path) -> None:
    target = tmp_path / "report.md"
    atomic_write_text(target, "first")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        assert tmp.suffix == ".md" and tmp != target  # writers may infer the format
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]
