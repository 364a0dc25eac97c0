"""The ``mlid`` command line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from agents.cli import main
from identification import Episode


def test_simulate_writes_episodes(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sim.npz"
    assert (
        main(
            ["simulate", "--runs", "3", "--seed", "2", "--remnant-ratio", "0.1", "--out", str(out)]
        )
        == 0
    )
    with np.load(out) as data:
        assert data["u"].shape == (3, 8192) and data["t"].shape == (8192,)
        assert float(data["dt"]) == 0.01
        ratio = data["n"].var(axis=1) / data["u"].var(axis=1)
        np.testing.assert_allclose(ratio, 0.1, rtol=1e-9)
    assert "var(n)/var(u) 0.1000" in capsys.readouterr().out
    one = tmp_path / "one.csv"
    assert main(["simulate", "--runs", "1", "--out", str(one), "--quiet", "--from-rest"]) == 0
    assert Episode.load(one).n_runs == 1


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--runs", "2", "--out", "x.csv"], "a .csv file holds one run"),
        (["--out", "x.txt"], "unknown suffix"),
        (["--remnant-ratio", "0.95", "--out", "x.npz"], r"must be in \[0, 0.9\]"),
        (["--run-in", "-2", "--out", "x.npz"], "run_in must be >= 0"),
        (["--out", "no/such/dir/x.npz"], "does not exist"),
        (["--runs", "zero", "--out", "x.npz"], "expected a positive integer"),
    ],
)
def test_simulate_bad_input(tmp_path: Path, monkeypatch, capsys, argv, match) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(["simulate", *argv])
    assert exc.value.code == 2
    assert pytest.importorskip("re").search(match, capsys.readouterr().err)
