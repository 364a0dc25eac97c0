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


def test_two_writers_of_one_file_use_different_temporary_names(tmp_path) -> None:
    from identification.atomic import atomic_path

    target = tmp_path / "result.json"
    with atomic_path(target) as a, atomic_path(target) as b:
        assert a != b
        assert a.suffix == b.suffix == ".json"
        assert a.name.startswith(".")  # hidden: a glob of the folder never picks it up
        a.write_text("1")
        b.write_text("2")
    assert target.read_text() in ("1", "2")
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]
