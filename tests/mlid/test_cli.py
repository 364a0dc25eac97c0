"""The ``mlid`` command line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from identification import Episode
from mlid.cli import main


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


def test_identify_and_fit_pipeline(tmp_path: Path, capsys) -> None:
    import json

    sim = tmp_path / "sim.npz"
    main(["simulate", "--runs", "4", "--seed", "1", "--out", str(sim), "--quiet"])
    fc = tmp_path / "fc.json"
    assert main(["identify", str(sim), "--method", "fc", "--out", str(fc), "--quiet"]) == 0
    d = json.loads(fc.read_text())
    assert d["method"] == "fc" and len(d["omega"]) == 24
    assert np.all(np.diff(d["omega"]) > 0)
    assert np.shape(d["Hpe"]["re"]) == (4, 24)  # no --average: a leading runs axis
    assert set(d["std_mag"]) == {"Hpe", "Hpx"} and set(d["std_phase_deg"]) == {"Hpe", "Hpx"}
    arx = tmp_path / "arx.json"
    png = tmp_path / "bode.png"
    argv = ["identify", str(sim), "--method", "arx", "--average", "--out", str(arx)]
    assert (
        main([*argv, "--arx-orders", "4,4,4,5,4", "--resample-to", "20", "--plot", str(png)]) == 0
    )
    d = json.loads(arx.read_text())
    assert np.shape(d["Hpe"]["re"]) == (24,) and d["settings"]["orders"]["na"] == 4
    assert png.stat().st_size > 10_000
    fit = tmp_path / "fit.json"
    assert main(["fit", str(arx), "--out", str(fit), "--quiet"]) == 0
    f = json.loads(fit.read_text())
    assert set(f["parameters"]) == {"Kv", "tau_vl", "tau_v", "Km", "tau_m", "zeta_nm", "omega_nm"}
    assert set(f["crlb"]) == set(f["parameters"])
    # An averaged 4-run ARX estimate of the Table 1 pilot: crossover near 2.07 rad/s.
    assert abs(f["crossover_rad_s"]["Hpe"] - 2.07) < 0.3
    assert f["phase_margin_deg"]["Hpe"] > 0


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["identify", "missing.npz", "--method", "fc", "--out", "r.json"], "no episode file"),
        (["identify", "x.txt", "--method", "fc", "--out", "r.json"], "unknown episode file suffix"),
        (["identify", "bad.csv", "--method", "fc", "--out", "r.json"], r"lacks the column"),
        (
            ["identify", "one.csv", "--method", "arx", "--out", "r.json", "--arx-orders", "4,4"],
            "expects 5 integers",
        ),
        (["identify", "one.csv", "--method", "fc", "--out", "r.txt"], "unknown suffix"),
        (["fit", "missing.json", "--out", "f.json"], "no identification result"),
    ],
)
def test_identify_fit_bad_input(tmp_path: Path, monkeypatch, capsys, argv, match) -> None:
    import re

    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.csv").write_text("t,ft,fd,e,u\n0,0,0,0,0\n0.01,0,0,0,0\n")
    (tmp_path / "x.txt").write_text("")
    main(["simulate", "--runs", "1", "--out", "one.csv", "--quiet"])
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert re.search(match, capsys.readouterr().err)


def test_simulate_agent_and_train_commands(tmp_path: Path) -> None:
    out = tmp_path / "agent.npz"
    assert (
        main(["simulate", "--agent", "pretrained", "--runs", "2", "--out", str(out), "--quiet"])
        == 0
    )
    ep = Episode.load(out)
    assert ep.u.shape == (2, 8192)
    zip_path = tmp_path / "a.zip"
    assert (
        main(["train", "--timesteps", "1024", "--n-envs", "2", "--out", str(zip_path), "--quiet"])
        == 0
    )
    assert zip_path.stat().st_size > 0


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["simulate", "--agent", "none.zip", "--out", "a.npz"], "no agent file"),
        (
            ["simulate", "--agent", "pretrained", "--remnant-ratio", "0.1", "--out", "a.npz"],
            "apply to the pilot model",
        ),
        (["train", "--algo", "dqn", "--out", "a.zip"], "invalid choice: 'dqn'"),
    ],
)
def test_agent_commands_bad_input(tmp_path: Path, monkeypatch, capsys, argv, match) -> None:
    import re

    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert re.search(match, capsys.readouterr().err)


def test_fit_run_index_out_of_range(tmp_path: Path, capsys) -> None:
    sim = tmp_path / "s.npz"
    main(["simulate", "--runs", "2", "--out", str(sim), "--quiet"])
    res = tmp_path / "r.json"
    main(["identify", str(sim), "--method", "fc", "--out", str(res), "--quiet"])
    with pytest.raises(SystemExit):
        main(["fit", str(res), "--run", "7", "--out", str(tmp_path / "f.json")])
    assert "holds runs 0..1" in capsys.readouterr().err
