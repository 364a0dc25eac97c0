"""The ``mlid`` command line: results, user errors (one line, exit 2) and bugs (traceback)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from identification import Episode, PilotModelParameters, crossover_of, hc_frf
from identification.errors import InputError
from identification.pilot_model import FIT_PARAMETER_NAMES
from mlid.cli import main
from tests.cli_support import refused


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with ``one.csv`` (1 run), ``two.npz`` (2 runs), ``two_fc.json`` (their FC
    estimate, not averaged), a CSV lacking a signal and a file of unknown type."""
    d = tmp_path_factory.mktemp("recorded")
    assert main(["simulate", "--runs", "1", "--out", str(d / "one.csv"), "--quiet"]) == 0
    assert main(["simulate", "--runs", "2", "--out", str(d / "two.npz"), "--quiet"]) == 0
    fc = ["identify", str(d / "two.npz"), "--method", "fc", "--out", str(d / "two_fc.json")]
    assert main([*fc, "--quiet"]) == 0
    (d / "bad.csv").write_text("t,ft,fd,e,u\n0,0,0,0,0\n0.01,0,0,0,0\n")
    (d / "x.txt").write_text("")
    return d


def test_simulate_writes_episodes(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sim.npz"
    argv = ["simulate", "--runs", "3", "--seed", "2", "--remnant-ratio", "0.1", "--out", str(out)]
    assert main(argv) == 0
    with np.load(out) as data:
        # Table 2's window: 81.92 s at dt = 0.01 s.
        assert data["u"].shape == (3, 8192) and data["t"].shape == (8192,)
        assert float(data["dt"]) == 0.01
        # The remnant is scaled per run to give exactly var(n)/var(u) = r: rounding only.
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
        (["--out", "."], "unknown suffix"),
    ],
)
def test_simulate_bad_input(tmp_path: Path, monkeypatch, capsys, argv, match) -> None:
    monkeypatch.chdir(tmp_path)
    assert re.search(match, refused(capsys, ["simulate", *argv]))
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_simulate_bad_number(capsys) -> None:
    err = refused(capsys, ["simulate", "--runs", "zero", "--out", "x.npz"], "argparse")
    assert "expected a positive integer; got 'zero'" in err


def test_identify_and_fit_pipeline(recorded: Path, tmp_path: Path) -> None:
    sim = recorded / "two.npz"
    d = json.loads((recorded / "two_fc.json").read_text())
    # Table 2's 12 + 12 input frequencies, ascending; no --average: a leading runs axis.
    assert d["method"] == "fc" and len(d["omega"]) == 24
    assert np.all(np.diff(d["omega"]) > 0)
    assert np.shape(d["Hpe"]["re"]) == (2, 24)
    assert set(d["std_mag"]) == {"Hpe", "Hpx"} and set(d["std_phase_deg"]) == {"Hpe", "Hpx"}
    arx = tmp_path / "arx.json"
    png = tmp_path / "bode.png"
    argv = ["identify", str(sim), "--method", "arx", "--average", "--out", str(arx)]
    argv += ["--arx-orders", "4,4,4,5,4", "--resample-to", "20", "--plot", str(png), "--quiet"]
    assert main(argv) == 0
    d = json.loads(arx.read_text())
    assert np.shape(d["Hpe"]["re"]) == (24,) and d["settings"]["orders"]["na"] == 4
    assert png.read_bytes()[:4] == b"\x89PNG"
    fit = tmp_path / "fit.json"
    assert main(["fit", str(arx), "--out", str(fit), "--quiet", "--plot"]) == 0
    text = fit.read_text()
    f = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON: {c}"))
    assert set(f["parameters"]) == set(FIT_PARAMETER_NAMES)
    assert set(f["crlb"]) == set(f["parameters"])
    assert fit.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"  # --plot: FIT.png
    # The known answer: Table 1's Hpe Hc crosses at 2.07 rad/s. 0.3 rad/s (15 %) because this
    # is a 2-run average through a deliberately small ARX structure at 20 Hz: the test checks
    # that the command carries the right quantity, the estimators' accuracy is tested in
    # tests/identification.
    true_e = crossover_of(lambda w: PilotModelParameters().Hpe(w) * hc_frf(w))
    assert abs(f["crossover_rad_s"]["Hpe"] - true_e.omega_c) < 0.3
    assert f["phase_margin_deg"]["Hpe"] > 0
    assert f["source"] == {"result": str(arx), "method": "arx"}


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["identify", "missing.npz", "--method", "fc", "--out", "r.json"], "no episode file"),
        (["identify", ".", "--method", "fc", "--out", "r.json"], r"'\.' is a directory"),
        (["identify", "x.txt", "--method", "fc", "--out", "r.json"], "unknown episode file suffix"),
        (["identify", "bad.csv", "--method", "fc", "--out", "r.json"], r"lacks the column"),
        (
            ["identify", "one.csv", "--method", "arx", "--out", "r.json", "--arx-orders", "4,4"],
            "expects 5 integers",
        ),
        (
            ["identify", "one.csv", "--method", "arx", "--out", "r.json", "--arx-orders", "a,b"],
            "expects NA,NBE,NBX,NKE,NKX integers",
        ),
        (
            [
                "identify",
                "one.csv",
                "--method",
                "arx",
                "--out",
                "r.json",
                "--arx-orders",
                "4,4,4,-1,2",
            ],
            "NKE >= 0",
        ),
        (
            ["identify", "one.csv", "--method", "arx", "--out", "r.json", "--omega", "1,inf,10"],
            "finite 0 < LOW < HIGH",
        ),
        (
            ["identify", "one.csv", "--method", "arx", "--out", "r.json", "--omega", "1,2"],
            "expects LOW,HIGH,N",
        ),
        (
            ["identify", "one.csv", "--method", "arx", "--out", "r.json", "--omega", "1,2,2.5"],
            "whole N >= 2",
        ),
        (
            ["identify", "one.csv", "--method", "fc", "--out", "r.json", "--resample-to", "20"],
            "--resample-to: for --method arx only",
        ),
        (["identify", "one.csv", "--method", "fc", "--out", "r.txt"], "unknown suffix"),
        (["identify", "one.csv", "--method", "fc", "--out", "no/r.json"], "does not exist"),
        (
            ["identify", "one.csv", "--method", "fc", "--out", "one.csv/r.json"],
            "'one.csv' is not a directory",
        ),
        (
            ["identify", "one.csv", "--method", "fc", "--out", "r.json", "--plot", "no/b.png"],
            "--plot 'no/b.png': directory 'no' does not exist",
        ),
        (["fit", "missing.json", "--out", "f.json"], "no identification result"),
        (["fit", "two_fc.json", "--out", "f.json"], "holds 2 runs; choose one with --run"),
        (["fit", "two_fc.json", "--out", "f.json", "--run", "7"], r"holds runs 0\.\.1"),
        (["fit", "two_fc.json", "--out", "f.json", "--run", "-1"], r"holds runs 0\.\.1"),
        (["fit", "two_fc.json", "--run", "0", "--out", "f.json", "--plot", "f.jpg"], ".png"),
    ],
)
def test_identify_fit_bad_input(recorded: Path, monkeypatch, capsys, argv, match) -> None:
    monkeypatch.chdir(recorded)
    before = sorted(recorded.iterdir())
    assert re.search(match, refused(capsys, argv))
    assert sorted(recorded.iterdir()) == before  # nothing written


def test_bad_numbers_are_refused_by_argparse(capsys) -> None:
    argv = ["identify", "one.csv", "--method", "arx", "--out", "r.json", "--resample-to"]
    assert "expected a finite number > 0; got '-1'" in refused(capsys, [*argv, "-1"], "argparse")
    assert "expected a finite number > 0; got 'nan'" in refused(capsys, [*argv, "nan"], "argparse")


def test_unreadable_file_is_a_user_error(recorded: Path, monkeypatch, capsys) -> None:
    import os

    # os.access stands in for file permissions, which do not stop root (the CI user here).
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    argv = ["identify", str(recorded / "one.csv"), "--method", "fc", "--out", "r.json"]
    assert "cannot read the episode file" in refused(capsys, argv)


@pytest.mark.slow  # RL training or flights / long simulations: make test-slow
def test_simulate_agent_and_train_commands(tmp_path: Path) -> None:
    from agents.rl.agent import load_agent

    out = tmp_path / "agent.npz"
    argv = ["simulate", "--agent", "pretrained", "--runs", "2", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    ep = Episode.load(out)
    assert ep.u.shape == (2, 8192)
    # The shipped agent is deterministic and noise-free: its two runs are the same, up to the
    # float32 rounding of its policy network (|u| ~ 0.3: 4e-7 seen, 1e-6 allows for it).
    np.testing.assert_allclose(ep.u[0], ep.u[1], rtol=0, atol=1e-6)
    zip_path = tmp_path / "a.zip"
    argv = ["train", "--timesteps", "1024", "--n-envs", "2", "--out", str(zip_path), "--quiet"]
    assert main([*argv, "--motion-cues"]) == 0
    trained = load_agent(zip_path)
    assert trained.settings.obs_names[-2:] == ("roll_rate", "roll_acceleration")


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["simulate", "--agent", "none.zip", "--out", "a.npz"], "no agent file"),
        (["simulate", "--agent", "pretrained", "--runs", "2", "--out", "a.csv"], "holds one run"),
        (["train", "--history", "-1", "--out", "a.zip"], "--history must be >= 0"),
        (["train", "--out", "agent.txt"], "unknown suffix; expected one of .zip"),
        (
            ["simulate", "--agent", "pretrained", "--remnant-ratio", "0.1", "--out", "a.npz"],
            "apply to the pilot model",
        ),
    ],
)
def test_agent_commands_bad_input(tmp_path: Path, monkeypatch, capsys, argv, match) -> None:
    monkeypatch.chdir(tmp_path)
    assert re.search(match, refused(capsys, argv))


def test_train_bad_choice(capsys) -> None:
    err = refused(capsys, ["train", "--algo", "dqn", "--out", "a.zip"], "argparse")
    assert "invalid choice: 'dqn'" in err


# --------------------------------------------------------------- bugs are not user errors
def test_internal_bug_propagates(recorded: Path, tmp_path: Path, monkeypatch, capsys) -> None:
    import identification.fourier

    def boom(*args, **kwargs):
        raise ValueError("boom")

    monkeypatch.setattr(identification.fourier, "fc_identify", boom)
    argv = ["identify", str(recorded / "one.csv"), "--method", "fc"]
    with pytest.raises(ValueError, match="boom"):
        main([*argv, "--out", str(tmp_path / "r.json")])
    assert "mlid: error" not in capsys.readouterr().err


def test_project_error_from_deep_inside_is_one_line(
    recorded: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    import identification.fourier

    def refuse(*args, **kwargs):
        raise InputError("cannot use\nthis recording")

    monkeypatch.setattr(identification.fourier, "fc_identify", refuse)
    argv = ["identify", str(recorded / "one.csv"), "--method", "fc"]
    err = refused(capsys, [*argv, "--out", str(tmp_path / "r.json")])
    assert err == "mlid: error: cannot use this recording\n"


def test_os_error_inside_is_not_a_user_error(recorded: Path, tmp_path: Path, monkeypatch) -> None:
    import mlid.cli.fit

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(mlid.cli.fit, "atomic_write_text", disk_full)
    argv = ["fit", str(recorded / "two_fc.json"), "--run", "0", "--quiet"]
    with pytest.raises(OSError, match="No space left"):
        main([*argv, "--out", str(tmp_path / "f.json")])


@pytest.mark.slow  # a fresh interpreter: make test-slow
def test_console_shows_the_traceback_of_a_bug(recorded: Path, tmp_path: Path) -> None:
    """``python -m mlid``: a bug exits with status 1 and its traceback, not the one line."""
    code = (
        "import sys, identification.fourier as f\n"
        "def boom(*a, **k): raise ValueError('boom')\n"
        "f.fc_identify = boom\n"
        "sys.argv = ['mlid'] + sys.argv[1:]\n"
        "import runpy; runpy.run_module('mlid', run_name='__main__')\n"
    )
    argv = ["identify", str(recorded / "one.csv"), "--method", "fc"]
    argv += ["--out", str(tmp_path / "r.json")]
    proc = subprocess.run(
        [sys.executable, "-c", code, *argv], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 1
    assert "Traceback" in proc.stderr and "ValueError: boom" in proc.stderr
    assert "mlid: error" not in proc.stderr
    bad = subprocess.run(
        [sys.executable, "-m", "mlid", "fit", str(tmp_path / "none.json"), "--out", "f.json"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert bad.returncode == 2
    assert (
        bad.stderr == f"mlid: error: no identification result at {str(tmp_path / 'none.json')!r}\n"
    )


@pytest.mark.slow  # a fresh interpreter: make test-slow
def test_console_exit_flushes_everything_and_keeps_the_status(tmp_path: Path) -> None:
    # python -m mlid ends with os._exit after the sub-command: what it printed to a pipe
    # (block-buffered) and the file it wrote must all be there, and the status must be 0.
    out = tmp_path / "one.csv"
    # without PYTHONUNBUFFERED (set on some machines), so that stdout is block-buffered
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    proc = subprocess.run(
        [sys.executable, "-m", "mlid", "simulate", "--runs", "1", "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == "mlid simulate: 1 run(s) of the pilot model, seed 0", proc.stdout
    assert lines[-1].split()[:2] == ["wrote", str(out)], proc.stdout
    assert Episode.load(out).n_samples == 8192
