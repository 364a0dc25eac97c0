"""The Monte Carlo study (mlid reproduce): files, resume, chunk format, bad input."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

from identification.pilot_model import FIT_PARAMETER_NAMES
from mlid.report import write_report
from mlid.study import (
    CHUNK_FORMAT,
    RESPONSES,
    StudyError,
    StudyResult,
    StudyRuns,
    StudySettings,
    run_study,
)

# Fixed ARX orders keep these tests fast (no order search); the study itself chooses by FPE.
ORDERS = (4, 4, 4, 5, 4)
SMALL = StudySettings(runs=24, chunk_size=12, seed=3, arx_orders=ORDERS)


class _Stop(Exception):
    pass


def _run(settings: StudySettings, out: Path, **kwargs) -> StudyResult:
    return run_study(settings, out, executor=cf.ThreadPoolExecutor(1), progress=False, **kwargs)


@pytest.fixture(scope="module")
def small_study(tmp_path_factory) -> tuple[Path, StudyResult, dict]:
    out = tmp_path_factory.mktemp("study")
    result = _run(SMALL, out)
    return out, result, write_report(result, out)


def test_report_files(small_study) -> None:
    out, _, summary = small_study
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
    assert header == (
        "parameter,true,fc_mae,arx_mae,fc_on_bound,arx_on_bound,fc_mae_all_fits,"
        "arx_mae_all_fits,paper_fc_mae,paper_arx_mae"
    )
    stored = json.loads((out / "summary.json").read_text())
    assert stored["runs"] == 24 and stored["complete"] is True
    assert set(stored["versions"]) >= {"numpy", "scipy", "gymnasium"}
    assert [r["parameter"] for r in stored["table3"]] == list(FIT_PARAMETER_NAMES)
    assert "total" not in stored["wall_seconds"]  # only with started=


def _chunks(out: Path) -> list[StudyRuns]:
    """The study's chunks as stored in ``out/chunks`` (SMALL's)."""
    from mlid.study.chunk_file import chunk_path, read_chunk

    return [
        read_chunk(chunk_path(out / "chunks", i), SMALL, ORDERS, i)[0]
        for i in range(SMALL.n_chunks)
    ]


def test_runs_have_one_row_per_run(small_study) -> None:
    out, result, _ = small_study
    runs = result.runs
    assert runs.n_runs == 24 and runs.omega.shape == (24,)  # 24 runs, 24 input frequencies
    for m in runs.methods.values():
        assert m.theta.shape == (24, 7) and m.first_run.Hpe.shape == (24,)
        assert all(mo.n == 24 and mo.sum_mag.shape == (24,) for mo in m.moments.values())
        for stage in (m.identified, m.fitted):
            assert set(stage) == set(RESPONSES)
            assert all(s.rmse.shape == (24,) for s in stage.values())
    assert runs.first_run_arx is not None and runs.first_run_arx.Hpe.ndim == 1
    # The chunk files keep every run's FRFs at the input frequencies; the summary does not.
    for chunk in _chunks(out):
        assert all(m.frf("Hpe").shape == (12, 24) for m in chunk.methods.values())


def test_chunk_arrays_round_trip(small_study) -> None:
    # to_arrays and from_arrays are inverses: every array comes back bit for bit.
    chunk = _chunks(small_study[0])[0]
    again = StudyRuns.from_arrays(chunk.to_arrays())
    a, b = chunk.to_arrays(), again.to_arrays()
    assert a.keys() == b.keys() and str(a["format"]) == CHUNK_FORMAT
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_concatenate_joins_runs_and_sums_spectra(small_study) -> None:
    runs = _chunks(small_study[0])[0]
    both = StudyRuns.concatenate([runs, runs])
    assert both.n_runs == 24
    np.testing.assert_array_equal(both.methods["arx"].theta[12:], runs.methods["arx"].theta)
    # Sums of identical addends: exactly twice (a doubling is exact in floating point).
    np.testing.assert_array_equal(both.spectra.S_uu, 2 * runs.spectra.S_uu)
    # The coherence of Eq. (A2) is a ratio of means: unchanged by repeating the runs
    # (to rounding: the sums are formed in another order).
    for key, g in runs.spectra.coherence().items():
        np.testing.assert_allclose(both.spectra.coherence()[key], g, rtol=1e-12)


def test_resume_after_interruption_gives_the_same_result(tmp_path: Path, small_study) -> None:
    def stop(i: int) -> None:
        raise _Stop(i)

    with pytest.raises(_Stop):
        _run(SMALL, tmp_path, on_chunk=stop)
    stored = sorted(p.name for p in (tmp_path / "chunks").glob("*.npz"))
    assert len(stored) == 1 and not (tmp_path / "report.md").exists()
    result = _run(SMALL, tmp_path)
    assert result.resumed_chunks == 1
    # Same seed, same chunks: the same numbers, bit for bit (the chunk seeds are [seed, i]).
    first = small_study[1].runs.to_arrays()
    again = result.runs.to_arrays()
    for k in first:
        np.testing.assert_array_equal(again[k], first[k], err_msg=k)


def test_resume_with_other_settings_is_refused(tmp_path: Path) -> None:
    s = StudySettings(runs=4, chunk_size=4, seed=1, arx_orders=ORDERS)
    _run(s, tmp_path)
    with pytest.raises(StudyError, match=r"other settings.*seed"):
        _run(dataclasses.replace(s, seed=2), tmp_path)


def test_resume_refuses_a_chunk_of_the_old_format(tmp_path: Path) -> None:
    s = StudySettings(runs=4, chunk_size=2, seed=1, arx_orders=ORDERS)
    (tmp_path / "chunks").mkdir()
    chunk = tmp_path / "chunks" / "chunk_00001.npz"
    # The first format: flat keys, no format tag.
    np.savez(chunk, fc_Hpe=np.zeros((2, 24), complex), n_runs=np.array(2))
    with pytest.raises(StudyError, match=re.escape(str(chunk)) + ".*untagged chunk of an older"):
        _run(s, tmp_path)
    # The previous format (tagged, without settings key and checksum): refused as well.
    arrays = dict(np.load(chunk))
    np.savez(chunk, **arrays, format=np.asarray("mlid-study-chunk-2"))
    with pytest.raises(StudyError, match=re.escape(str(chunk)) + ".*format 'mlid-study-chunk-2'"):
        _run(s, tmp_path)
    # Format 3 (no bound flags, no run status): refused, naming the format written now.
    np.savez(chunk, **arrays, format=np.asarray("mlid-study-chunk-3"))
    with pytest.raises(
        StudyError, match=r"format 'mlid-study-chunk-3'; this version writes .*'mlid-study-chunk-4'"
    ):
        _run(s, tmp_path)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"runs": 1}, "runs >= 2"), ({"remnant_ratio": 0.95}, r"in \[0, 0.9\]")],
)
def test_bad_settings(kwargs, match) -> None:
    with pytest.raises(StudyError, match=match):
        StudySettings(**kwargs)


def test_unwritable_directory(tmp_path: Path) -> None:
    # A directory below a regular file cannot be created, not even by root (unlike a
    # read-only directory, which root writes into).
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    out = blocker / "out"
    with pytest.raises(StudyError, match=f"output directory {re.escape(repr(str(out)))} is not"):
        run_study(StudySettings(runs=2, chunk_size=2, arx_orders=ORDERS), out, progress=False)


def test_output_path_is_a_file(tmp_path: Path) -> None:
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
        (["--sweep-remnant", "0.1,0.2,0.10"], "values must differ"),
    ],
)
def test_reproduce_cli_bad_input(tmp_path: Path, capsys, argv, match) -> None:
    from mlid.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "--out", str(tmp_path / "r"), "--quiet", *argv])
    assert exc.value.code == 2
    assert re.search(match, capsys.readouterr().err)


@pytest.mark.slow
def test_reproduce_cli_with_sweep(tmp_path: Path) -> None:
    from mlid.cli import main

    out = tmp_path / "rep"
    argv = ["reproduce", "--runs", "6", "--chunk-size", "3", "--sweep-remnant", "0.1,0.4"]
    assert main([*argv, "--sweep-runs", "4", "--out", str(out), "--quiet"]) == 0
    for name in ("report.md", "fig14_coherence.png", "fig15_statistics_vs_remnant.png"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 6 and summary["settings"]["remnant_definition"] == "n"
    assert 0 < summary["coherence_mean"]["fd"] <= 1
    wall = summary["wall_seconds"]
    assert wall["total"] >= wall["chunks_and_setup"] + wall["report"]  # the total holds both


@pytest.mark.slow
def test_study_reproduces_the_papers_findings(tmp_path: Path) -> None:
    """Table 3's direction and Fig. 9's agreement at 600 runs (10,000 in `mlid reproduce`).

    The paper's finding (Sec. V.B.4, Table 3): ARX's MAE below FC's for all seven
    parameters; (Sec. V.B.2, Fig. 9): ARX's mean analytic std of |H| (Eq. 16) coincides with
    the sample std. With 600 runs the sample std itself scatters by 1/sqrt(2 * 599) = 2.9 %
    (up to ~8 % at the worst of 24 frequencies), hence 0.80-1.20 here.
    """
    result = run_study(StudySettings(runs=600, seed=11), tmp_path, progress=False)
    summary = write_report(result, tmp_path)
    assert summary["table3_direction_holds"], summary["table3"]
    for resp in ("Hpe", "Hpx"):
        agree = summary["std_agreement"][f"arx_{resp}"]
        assert 0.80 < agree["analytic_over_sample_min"] <= agree["analytic_over_sample_max"] < 1.20


def test_study_identifies_with_the_same_numbers_as_identify() -> None:
    """One recipe, literally: a chunk's FC and ARX estimates are those of
    ``identification.pipeline.identify`` on the chunk's runs with the study's recipe and its
    held orders, to the last bit (the same functions on the same arrays)."""
    from identification.pipeline import identify
    from mlid.study import chunk as chunk_module
    from mlid.study.chunk import process_chunk

    settings = StudySettings(runs=6, chunk_size=6, seed=5, arx_orders=ORDERS)
    arrays = process_chunk(settings.to_dict(), 0, ORDERS).runs.to_arrays()
    episode = chunk_module._simulate(settings, 0)
    result = identify(episode, settings.identification_settings(), arx_orders=ORDERS)
    assert result.recipe.name == "paper"
    for method, est in (("fc", result.fc), ("arx", result.arx.estimate)):
        for field in ("Hpe", "Hpx", "std_mag_Hpe", "std_mag_Hpx"):
            np.testing.assert_array_equal(arrays[f"{method}/estimate/{field}"], getattr(est, field))
