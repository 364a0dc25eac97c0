"""``mlid design``: the file it writes, what it prints, and the designs it refuses."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from identification.design import design_forcing, load_design
from mlid.cli import main
from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET
from mlid_env.task import TrackingTask
from tests.cli_support import refused


def test_design_writes_what_the_api_designs(tmp_path: Path, capsys) -> None:
    # The command is the API's: the same inputs, the same multisines (same seed).
    out = tmp_path / "design.json"
    assert main(["design", "--out", str(out), "--lines", "8", "--seed", "4"]) == 0
    printed = capsys.readouterr().out
    design = load_design(out)
    api = design_forcing(lines=8, seed=4)
    assert design.target == api.target and design.disturbance == api.disturbance
    assert f"crest factor {api.crest_factor_target:.3f}" in printed
    assert "below the Nyquist frequency 31.42 rad/s of the ARX rate 10 Hz" in printed
    task = TrackingTask(**design.task_arguments())
    assert np.intersect1d(task.target.k, task.disturbance.k).size == 0


def test_design_from_the_papers_harmonics(tmp_path: Path) -> None:
    # Table 2's harmonics, zero phases, Table 2's RMS to three digits: Table 2's amplitudes
    # to the four decimals it prints (atol half the last digit).
    out = tmp_path / "table2.json"
    argv = ["design", "--out", str(out), "--phases", "zero", "--quiet"]
    argv += ["--target-k", ",".join(map(str, PAPER_TARGET.k))]
    argv += ["--disturbance-k", ",".join(map(str, PAPER_DISTURBANCE.k))]
    argv += ["--target-rms", "0.0648", "--disturbance-rms", "0.0958"]
    assert main(argv) == 0
    design = load_design(out)
    assert_array_equal(design.target.k, PAPER_TARGET.k)
    assert_allclose(design.target.amplitude, PAPER_TARGET.amplitude, rtol=0, atol=0.5e-4)
    assert_allclose(design.disturbance.amplitude, PAPER_DISTURBANCE.amplitude, rtol=0, atol=0.5e-4)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--target-k", "5,9", "--disturbance-k", "9,12"], r"overlapping lines.*k=\[9\]"),
        (["--arx-rate", "2"], r"at or above the Nyquist frequency 6\.283 rad/s of the ARX rate"),
        (["--period", "81.925"], r"not a whole number of samples of dt=0\.01 s"),
        (["--lines", "150"], r"too many lines for the band"),
        (["--band", "1,2,3"], r"--band expects LOW,HIGH"),
        (["--target-k", "5,x", "--disturbance-k", "6"], r"--target-k expects comma-separated"),
        (["--target-k", "5,6", "--disturbance-k", "7,8", "--target-amplitude", "0.1"], "one amp"),
    ],
)
def test_design_bad_input(tmp_path: Path, capsys, argv: list[str], match: str) -> None:
    err = refused(capsys, ["design", "--out", str(tmp_path / "d.json"), *argv])
    assert re.search(match, err), err
    assert not (tmp_path / "d.json").exists()


def test_design_bad_arguments(tmp_path: Path, capsys) -> None:
    err = refused(
        capsys, ["design", "--out", str(tmp_path / "d.json"), "--arx-rate", "x"], "argparse"
    )
    assert "expected 'auto', 'recorded' or a rate > 0" in err
    err = refused(capsys, ["design", "--out", str(tmp_path / "d.txt")])
    assert "unknown suffix" in err
