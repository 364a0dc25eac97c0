"""The Monte Carlo study (mlid reproduce): files, resume, bad input."""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
from pathlib import Path

import numpy as np
import pytest

from mlid.cli import main
from mlid.report import write_report
from mlid.study import StudyError, StudySettings, run_study

# Fixed ARX orders keep these tests fast (no order search); the study itself chooses by FPE.
ORDERS = (4, 4, 4, 5, 4)


class _Stop(Exception):
    pass


@pytest.fixture(scope="module")
def small_study(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("study")
    settings = StudySettings(runs=24, chunk_size=12, seed=3, arx_orders=ORDERS)
    result = run_study(settings, out, executor=cf.ThreadPoolExecutor(1), progress=False)
    summary = write_report(result, out)
    return out, summary


def test_report_files(small_study) -> None:
    out, summary = small_study
    assert summary["complete"] and summary["runs"] == 24
    for name in (
        "table3.csv",
        "table3.md",
        "anova.csv",
        "summary.json",
        "report.md",
        "fig08_bode_one_run.png",
        "fig09_std.png",
        "fig10_bias.png",
        "fig11_fit_bode.png",
        "fig12_parameters.png",
        "fig13_statistics.png",
    ):
        assert (out / name).is_file(), name
    header = (out / "table3.csv").read_text().splitlines()[0]
    assert header == "parameter,true,fc_mae,arx_mae,paper_fc_mae,paper_arx_mae"
    stored = json.loads((out / "summary.json").read_text())
    assert stored["runs"] == 24 and stored["complete"] is True
    assert set(stored["versions"]) >= {"numpy", "scipy", "gymnasium"}
    assert {r["parameter"] for r in stored["table3"]} == {
        "Kv",
        "tau_vl",
        "tau_v",
        "Km",
        "tau_m",
        "zeta_nm",
        "omega_nm",
    }


def test_resume_after_interruption_gives_the_same_result(tmp_path: Path, small_study) -> None:
    settings = StudySettings(runs=24, chunk_size=12, seed=3, arx_orders=ORDERS)

    def stop(i: int) -> None:
        raise _Stop(i)

    with pytest.raises(_Stop):
        run_study(
            settings, tmp_path, executor=cf.ThreadPoolExecutor(1), progress=False, on_chunk=stop
        )
    stored = sorted(p.name for p in (tmp_path / "chunks").glob("*.npz"))
    assert len(stored) == 1 and not (tmp_path / "report.md").exists()
    result = run_study(settings, tmp_path, executor=cf.ThreadPoolExecutor(1), progress=False)
    assert result.resumed_chunks == 1
    first = json.loads((small_study[0] / "summary.json").read_text())["table3"]
    again = write_report(result, tmp_path)["table3"]
    np.testing.assert_allclose(
        [r["arx_mae"] for r in again], [r["arx_mae"] for r in first], rtol=1e-12
    )  # same seed, same chunks: the same report


def test_resume_with_other_settings_is_refused(tmp_path: Path) -> None:
    s = StudySettings(runs=4, chunk_size=4, seed=1, arx_orders=ORDERS)
    run_study(s, tmp_path, executor=cf.ThreadPoolExecutor(1), progress=False)
    other = StudySettings(runs=4, chunk_size=4, seed=2, arx_orders=ORDERS)
    with pytest.raises(StudyError, match=r"other settings.*seed"):
        run_study(other, tmp_path, executor=cf.ThreadPoolExecutor(1), progress=False)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"runs": 1}, "runs >= 2"), ({"remnant_ratio": 0.95}, r"in \[0, 0.9\]")],
)
def test_bad_settings(kwargs, match) -> None:
    with pytest.raises(StudyError, match=match):
        StudySettings(**kwargs)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_unwritable_directory(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    with pytest.raises(StudyError, match="not writable"):
        run_study(StudySettings(runs=2, chunk_size=2, arx_orders=ORDERS), ro / "x", progress=False)


def test_unwritable_directory_path_is_a_file(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(StudyError, match="not writable"):
        run_study(StudySettings(runs=2, chunk_size=2, arx_orders=ORDERS), blocker, progress=False)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--runs", "1"], "runs >= 2"),
        (["--remnant-ratio", "1.5"], r"in \[0, 0.9\]"),
        (["--sweep-remnant", "0.1,x"], "comma-separated numbers"),
    ],
)
def test_reproduce_cli_bad_input(tmp_path: Path, capsys, argv, match) -> None:
    import re

    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "--out", str(tmp_path / "r"), "--quiet", *argv])
    assert exc.value.code == 2
    assert re.search(match, capsys.readouterr().err)


@pytest.mark.slow
def test_reproduce_cli_with_sweep(tmp_path: Path) -> None:
    out = tmp_path / "rep"
    argv = ["reproduce", "--runs", "6", "--chunk-size", "3", "--sweep-remnant", "0.1,0.4"]
    assert main([*argv, "--sweep-runs", "4", "--out", str(out), "--quiet"]) == 0
    for name in ("report.md", "fig14_coherence.png", "fig15_statistics_vs_remnant.png"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 6 and summary["settings"]["remnant_definition"] == "n"
    assert 0 < summary["coherence_mean"]["fd"] <= 1


@pytest.mark.slow
def test_study_reproduces_the_papers_findings(tmp_path: Path) -> None:
    """Table 3's direction and Fig. 9's agreement at 600 runs (10,000 in `mlid reproduce`).

    Measured at 10,000 runs: ARX MAE below FC's for all seven parameters, ARX analytic /
    sample std of |Hpe|, |Hpx| 0.98-1.10 at every input frequency. With 600 runs the sample
    std itself scatters by 1/sqrt(2 * 599) = 2.9 % (up to ~8 % at the worst of 24
    frequencies), hence 0.80-1.20 here.
    """
    result = run_study(StudySettings(runs=600, seed=11), tmp_path, progress=False)
    summary = write_report(result, tmp_path)
    assert summary["table3_direction_holds"], summary["table3"]
    for resp in ("Hpe", "Hpx"):
        agree = summary["std_agreement"][f"arx_{resp}"]
        assert 0.80 < agree["analytic_over_sample_min"] <= agree["analytic_over_sample_max"] < 1.20
