"""The report reads its figures from the data: constructed runs where the better method is
known by construction, and the sentences must say so (and the opposite when the roles swap).
"""

from __future__ import annotations

import errno
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from identification.frf import FrequencyResponseEstimate
from identification.pilot_model import FIT_PARAMETER_NAMES, PilotModelParameters
from mlid.report import ReportError, read_report, readings, write_report
from mlid.report import writer as report_writer
from mlid.report.figures import PendingFigures
from mlid.report.folder import MARKER
from mlid.report.tables import parameter_table, statistic_tests, true_loop_properties
from mlid.study import (
    DENSE_OMEGA,
    RESPONSES,
    TRUE_THETA,
    ForcingSpectra,
    MethodRuns,
    RunStatistics,
    StudyResult,
    StudyRuns,
    StudySettings,
    StudySummary,
)
from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET

OMEGA = np.sort(np.r_[PAPER_DISTURBANCE.omega, PAPER_TARGET.omega])
RUNS = 40
N_PARAMETERS = len(FIT_PARAMETER_NAMES)
TRUE_LOOP = true_loop_properties()


def _method(scale: float, rng: np.random.Generator, name: str) -> MethodRuns:
    """A method whose every error is proportional to ``scale`` (the smaller, the better).

    FRFs: ``H = H_true (1 + 0.05 scale)`` exactly, so the error at each frequency is
    ``0.05 scale |H_true|``; analytic std ``0.05 scale |H_true|``; parameters
    ``theta_true (1 + 0.05 scale)`` plus noise ten times smaller; statistics ``scale`` times
    positive noise; crossover and phase margin off the true model's by ``scale`` times positive
    noise.
    """
    p = PilotModelParameters()
    true = {"Hpe": p.Hpe(OMEGA), "Hpx": p.Hpx(OMEGA)}
    arrays = {}
    for r in RESPONSES:
        arrays[r] = np.tile(true[r] * (1 + 0.05 * scale), (RUNS, 1))
        arrays[f"std_mag_{r}"] = np.tile(0.05 * scale * np.abs(true[r]), (RUNS, 1))
        arrays[f"std_phase_{r}"] = np.full((RUNS, OMEGA.size), 3.0 * scale)
    # Small run-to-run scatter on top: the frequency-wise errors above stay exact, but the
    # sample std of |H| (Fig. 9) and the ANOVA need spread.
    for r in RESPONSES:
        arrays[r] = arrays[r] * (1 + 0.01 * scale * rng.standard_normal((RUNS, 1)))
    theta = TRUE_THETA * (1 + 0.05 * scale) * (1 + 0.005 * scale * rng.standard_normal((RUNS, 1)))

    def stats(resp: str, smv: bool) -> RunStatistics:
        def pos() -> np.ndarray:
            return scale * (1 + 0.1 * rng.random(RUNS))

        return RunStatistics(
            rmse=pos(),
            wmse=pos(),
            smv=pos() if smv else None,
            omega_c=TRUE_LOOP[resp]["omega_c"] + 0.1 * pos(),
            phase_margin_deg=TRUE_LOOP[resp]["phase_margin_deg"] + pos(),
        )

    return MethodRuns(
        estimate=FrequencyResponseEstimate(omega=OMEGA, method=name, **arrays),
        theta=theta,
        crlb=np.ones((RUNS, N_PARAMETERS)),
        fit_converged=np.ones(RUNS, dtype=bool),
        identified={r: stats(r, True) for r in RESPONSES},
        fitted={r: stats(r, False) for r in RESPONSES},
    )


def _spectra(coherence: float) -> ForcingSpectra:
    """Spectra whose coherence (Eq. A2) is ``coherence`` at the input frequencies.

    ``|S_fu / n|^2 / (S_ff S_uu / n) = c`` with ``S_ff = 1``, ``S_uu = n``, ``S_fu = n sqrt(c)``.
    """
    on_fd = np.isin(OMEGA, PAPER_DISTURBANCE.omega)
    n = RUNS
    s_fd = np.where(on_fd, 1.0, 1e-20)  # off its frequencies a forcing function has ~no power
    s_ft = np.where(~on_fd, 1.0, 1e-20)
    return ForcingSpectra(
        S_fd_u=np.full(OMEGA.size, n * math.sqrt(coherence), dtype=complex),
        S_ft_u=np.full(OMEGA.size, n * math.sqrt(coherence), dtype=complex),
        S_uu=np.full(OMEGA.size, float(n)),
        S_fdfd=s_fd,
        S_ftft=s_ft,
        n_runs=n,
    )


def synthetic_runs(fc_scale: float, arx_scale: float, coherence: float = 0.9) -> StudySummary:
    """:func:`synthetic_chunk` as the report reads it (summarised as one chunk)."""
    return StudySummary.of(synthetic_chunk(fc_scale, arx_scale, coherence))


def synthetic_chunk(fc_scale: float, arx_scale: float, coherence: float = 0.9) -> StudyRuns:
    rng = np.random.default_rng(0)
    p = PilotModelParameters()
    first = FrequencyResponseEstimate(
        omega=DENSE_OMEGA,
        Hpe=p.Hpe(DENSE_OMEGA) * (1 + 0.05 * arx_scale),
        Hpx=p.Hpx(DENSE_OMEGA) * (1 + 0.05 * arx_scale),
        std_mag_Hpe=0.05 * arx_scale * np.abs(p.Hpe(DENSE_OMEGA)),
        std_mag_Hpx=0.05 * arx_scale * np.abs(p.Hpx(DENSE_OMEGA)),
        method="arx",
    )
    return StudyRuns(
        omega=OMEGA,
        methods={"fc": _method(fc_scale, rng, "fc"), "arx": _method(arx_scale, rng, "arx")},
        spectra=_spectra(coherence),
        first_run_arx=first,
    )


def _result(runs: StudyRuns | StudySummary, remnant_ratio: float = 0.1) -> StudyResult:
    settings = StudySettings(runs=RUNS, chunk_size=RUNS, remnant_ratio=remnant_ratio)
    return StudyResult(settings=settings, arx_orders=(5, 8, 8, 4, 3), runs=runs)


ARX_BETTER = synthetic_runs(fc_scale=4.0, arx_scale=1.0)
FC_BETTER = synthetic_runs(fc_scale=1.0, arx_scale=4.0)


@pytest.mark.parametrize(
    ("runs", "expected"),
    [
        (ARX_BETTER, f"below FC's for {N_PARAMETERS} of {N_PARAMETERS} parameters."),
        (FC_BETTER, f"below FC's for 0 of {N_PARAMETERS} parameters (not for Kv,"),
    ],
)
def test_table3_reading_counts_the_parameters(runs, expected) -> None:
    assert expected in readings.table3_reading(parameter_table(runs))


ON_BOUND = 10  # FC fits of runs 0..9 end with tau_vl on its 20 s bound
FAILED = RUNS - 1  # the last run failed: a NaN row


def bounded_and_failed_runs() -> StudySummary:
    """ARX_BETTER's runs with FC's tau_vl held at its 20 s bound in runs 0..9 and the last
    run failed in FC's identification (every per-run figure of both methods NaN, status 1)."""
    import dataclasses

    runs = synthetic_chunk(fc_scale=4.0, arx_scale=1.0)
    methods = {}
    for m, mr in runs.methods.items():
        theta = mr.theta.copy()
        if m == "fc":
            theta[:ON_BOUND, 1] = 20.0
        theta[FAILED] = np.nan
        est = mr.estimate
        nan_row = {
            k: np.where(np.arange(RUNS)[:, None] == FAILED, np.nan, getattr(est, k))
            for k in ("Hpe", "Hpx", "std_mag_Hpe", "std_mag_Hpx", "std_phase_Hpe", "std_phase_Hpx")
        }
        for stage in (mr.identified, mr.fitted):
            for st in stage.values():
                for f in dataclasses.fields(st):
                    if getattr(st, f.name) is not None:
                        getattr(st, f.name)[FAILED] = np.nan
        methods[m] = dataclasses.replace(
            mr,
            theta=theta,
            estimate=dataclasses.replace(est, **nan_row),
            on_bound=None,  # found from theta
        )
    status = np.zeros(RUNS, dtype=np.int8)
    status[FAILED] = 1
    failure = np.full(RUNS, "", dtype=object)
    failure[FAILED] = "SingularEquationsError: singular"
    runs = dataclasses.replace(runs, methods=methods, status=status, failure=failure.astype(str))
    return StudySummary.of(runs)


def test_table3_leaves_out_fits_on_bounds_and_failed_runs() -> None:
    runs = bounded_and_failed_runs()
    rows = {r["parameter"]: r for r in parameter_table(runs)}
    fc = runs.methods["fc"].theta
    inside, counted = slice(ON_BOUND, FAILED), slice(0, FAILED)  # the runs each MAE counts
    for j, name in enumerate(FIT_PARAMETER_NAMES):
        err = np.abs(fc[:, j] - TRUE_THETA[j])
        # the same sums as the table's, formed alike: equal to rounding
        assert rows[name]["fc_mae"] == pytest.approx(np.mean(err[inside]), rel=1e-12)
        assert rows[name]["fc_mae_all_fits"] == pytest.approx(np.mean(err[counted]), rel=1e-12)
        # shares of the 39 fits made (the failed run has none): exact fractions
        assert rows[name]["fc_on_bound"] == (ON_BOUND / FAILED if name == "tau_vl" else 0.0)
        assert rows[name]["arx_on_bound"] == 0.0
    text = readings.table3_reading(list(rows.values()), runs)
    assert f"FC tau_vl {ON_BOUND / FAILED:.1%}." in text
    assert f"FC {FAILED - ON_BOUND} of {RUNS}, ARX {FAILED} of {RUNS} runs" in text
    assert f"1 of {RUNS} runs failed and are left out of every figure (fc identification 1" in text


def test_report_of_runs_with_a_failed_run(tmp_path: Path) -> None:
    runs = bounded_and_failed_runs()
    summary = write_report(_result(runs), tmp_path)
    assert summary["runs_failed"] == {
        "total": 1,
        "by_reason": {"fc identification": 1},
        "runs": [{"run": FAILED, "reason": "fc identification", "message": runs.failure[FAILED]}],
    }
    assert summary["fc_tau_vl_at_bound_fraction"] == ON_BOUND / FAILED
    # The failed run's NaN crossover is a failure's: not counted as a run without crossover.
    assert summary["no_crossover_runs"]["fc_Hpe"] == 0
    # Fig. 9's ratios are over the 39 runs that went through: finite (a NaN row left out).
    assert np.all(np.isfinite(summary["std_agreement"]["fc_Hpe"]["ratio"]))
    assert "1 of 40 runs failed" in (tmp_path / "report.md").read_text()


@pytest.mark.parametrize(("runs", "count"), [(ARX_BETTER, 24), (FC_BETTER, 0)])
def test_fig8_reading_says_which_method_is_closer(runs, count) -> None:
    # Errors 0.05 |H_true| x scale at every frequency: the smaller scale is closer at all 24.
    text = readings.fig8_reading(runs)
    assert f"closer to the pilot model than FC at {count} of 24 input frequencies for Hpe" in text
    assert f"and {count} of 24 input frequencies for Hpx" in text


@pytest.mark.parametrize(("runs", "count"), [(ARX_BETTER, 24), (FC_BETTER, 0)])
def test_fig9_reading_counts_lower_std(runs, count) -> None:
    text = readings.fig9_reading(runs, _agreement(runs))
    assert f"below FC's at {count} of 24 input frequencies for Hpe" in text


def _agreement(runs: StudySummary) -> dict:
    from mlid.report.measures import std_agreement

    return std_agreement(runs)


def test_fig8_reading_finds_where_fc_bars_peak() -> None:
    # FC's relative std is 0.05 x scale everywhere except one frequency made ten times wider.
    runs = synthetic_chunk(fc_scale=4.0, arx_scale=1.0)
    std = runs.methods["fc"].estimate.std_mag_Hpe
    std[0, 5] *= 10
    text = readings.fig8_reading(StudySummary.of(runs))
    assert f"largest at {OMEGA[5]:.2g} rad/s for Hpe" in text


@pytest.mark.parametrize(("runs", "count"), [(ARX_BETTER, 2), (FC_BETTER, 0)])
def test_fig11_reading_says_which_fit_is_closer(runs, count) -> None:
    assert f"ARX's fit is the closer in magnitude for {count} of 2" in readings.fig11_reading(runs)


@pytest.mark.parametrize(("runs", "count"), [(ARX_BETTER, N_PARAMETERS), (FC_BETTER, 0)])
def test_fig12_reading_counts_narrower_intervals(runs, count) -> None:
    text = readings.fig12_reading(runs)
    assert f"narrower for {count} of {N_PARAMETERS} parameters" in text
    assert f"closer to the true value for {count} of {N_PARAMETERS}" in text


@pytest.mark.parametrize(("runs", "arx_lower"), [(ARX_BETTER, True), (FC_BETTER, False)])
def test_fig13_reading_counts_lower_statistics(runs, arx_lower) -> None:
    tests = statistic_tests(runs)
    n = len(tests)
    # 5 statistics x 2 responses for identifications, 4 x 2 for fits (no SMV of a model).
    assert n == 18
    text = readings.fig13_reading(runs, tests)
    assert f"lower for {n if arx_lower else 0} of {n} of these measures" in text
    assert ("; not for RMSE Hpe" in text) is not arx_lower


def test_fig13_reading_counts_runs_without_crossover() -> None:
    runs = synthetic_runs(fc_scale=4.0, arx_scale=1.0)
    runs.methods["fc"].identified["Hpx"].omega_c[:3] = np.nan
    text = readings.fig13_reading(runs, statistic_tests(runs))
    assert f"FC Hpx 3 of {RUNS}" in text


def test_significance_reading_names_what_is_not_significant() -> None:
    tests = statistic_tests(ARX_BETTER)
    tests[0] = {**tests[0], "significant": False}
    text = readings.significance_reading(tests)
    assert text.startswith(f"{len(tests) - 1} of {len(tests)} measures are significantly lower")
    assert f"Not significantly lower: {tests[0]['measure']}." in text


def _sweep(coherences: list[float], arx_scales: list[float]) -> list[tuple[float, StudyResult]]:
    out = []
    for r, (c, s) in enumerate(zip(coherences, arx_scales, strict=True)):
        out.append((0.1 * (r + 1), _result(synthetic_runs(2.0, s, coherence=c), 0.1 * (r + 1))))
    return out


def test_fig14_reading_follows_the_coherence() -> None:
    text = readings.fig14_reading(_sweep([0.9, 0.7, 0.5], [1, 1, 1]))
    assert "fd -> u: mean 0.900 (lowest 0.900) at r = 0.1" in text
    assert "0.500 (lowest 0.500) at r = 0.3, falling at every step" in text
    assert "not falling at every step" in readings.fig14_reading(_sweep([0.9, 0.5, 0.7], [1, 1, 1]))


def test_fig15_reading_counts_where_arx_is_lower() -> None:
    # ARX's statistics scale 1 then 3 against FC's 2: lower at the first ratio only.
    text = readings.fig15_reading(_sweep([0.9, 0.8], [1.0, 3.0]))
    assert "ARX's mean is the lower in 6 of 12 (statistic, remnant ratio) pairs" in text
    assert "FC's grows by the larger factor for 0 of 6 statistics" in text


def test_paper_claims_are_quoted_as_the_papers() -> None:
    for key, text in readings.PAPER_READINGS.items():
        assert text.startswith("The paper reports (Sec. V.B."), key


def test_write_report_on_constructed_runs(tmp_path: Path) -> None:
    import time

    import matplotlib

    runs = synthetic_runs(fc_scale=4.0, arx_scale=1.0)
    runs.methods["fc"].identified["Hpe"].omega_c[0] = np.nan  # written as null, not NaN
    backend = matplotlib.get_backend()
    summary = write_report(_result(runs), tmp_path, started=time.perf_counter())
    assert matplotlib.get_backend() == backend  # no backend switch
    text = (tmp_path / "summary.json").read_text()
    stored = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    assert stored["no_crossover_runs"]["fc_Hpe"] == 1
    assert stored["table3_direction_holds"] is True
    wall = stored["wall_seconds"]
    assert wall["total"] >= wall["report"] > 0  # the report's time is part of the total
    # summary.json is written last: after report.md and every figure.
    newest = max(p.stat().st_mtime_ns for p in tmp_path.iterdir() if p.name != "summary.json")
    assert (tmp_path / "summary.json").stat().st_mtime_ns >= newest
    report = (tmp_path / "report.md").read_text()
    assert f"below FC's for {N_PARAMETERS} of {N_PARAMETERS} parameters" in report
    assert summary["figures"]["fig8"] == "fig08_bode_one_run.png"
    # The manifest lists every other file, and nothing else (no temporary, no marker) is there.
    assert read_report(tmp_path) == summary
    names = {p.name for p in tmp_path.iterdir()}
    assert names == set(summary["files"]) | {"summary.json"}
    assert set(summary["figures"].values()) <= names


# ---------------------------------------------------------------- the report folder
# The figures are replaced by one small file (drawing them takes seconds and is tested
# above): these tests are about which files the folder holds when.
def _one_figure(runs: StudySummary, sweep: object, out: Path) -> PendingFigures:
    (out / "fig08_bode_one_run.png").write_bytes(b"figure")
    return PendingFigures({"fig8": "fig08_bode_one_run.png"}, None, [])


def _disk_full(runs: StudySummary, sweep: object, out: Path) -> PendingFigures:
    (out / "fig08_bode_one_run.png").write_bytes(b"")  # what a full disk leaves
    raise OSError(errno.ENOSPC, "No space left on device")


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_report_interrupted_while_written_leaves_the_previous_one(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(report_writer, "report_figures", _one_figure)
    write_report(_result(ARX_BETTER), tmp_path)
    before = _files(tmp_path)
    monkeypatch.setattr(report_writer, "report_figures", _disk_full)
    with pytest.raises(OSError, match="No space left"):
        write_report(_result(FC_BETTER), tmp_path)
    assert _files(tmp_path) == before  # the staged files are gone, the old report untouched
    assert read_report(tmp_path)["table3_direction_holds"] is True  # ARX_BETTER's


def test_first_report_interrupted_leaves_no_report(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(report_writer, "report_figures", _disk_full)
    with pytest.raises(OSError, match="No space left"):
        write_report(_result(ARX_BETTER), tmp_path)
    assert _files(tmp_path) == {}  # no table3.csv without report.md, no 0-byte png
    with pytest.raises(ReportError, match=r"holds no complete report: no summary\.json"):
        read_report(tmp_path)


def test_report_interrupted_while_published_says_incomplete(tmp_path, monkeypatch) -> None:
    import os

    from mlid.report import folder

    monkeypatch.setattr(report_writer, "report_figures", _one_figure)
    renames, replace = [], os.replace

    def stop_after_two(src, dst) -> None:  # the marker, then one report file
        if len(renames) == 2:
            raise OSError(errno.EIO, "interrupted")
        renames.append(dst)
        replace(src, dst)

    monkeypatch.setattr(folder.os, "replace", stop_after_two)
    with pytest.raises(OSError, match="interrupted"):
        write_report(_result(ARX_BETTER), tmp_path)
    assert (tmp_path / MARKER).is_file() and not (tmp_path / "summary.json").exists()
    with pytest.raises(ReportError, match=f"is incomplete .*{MARKER}"):
        read_report(tmp_path)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left
    monkeypatch.undo()
    monkeypatch.setattr(report_writer, "report_figures", _one_figure)
    write_report(_result(ARX_BETTER), tmp_path)  # the next run finishes it
    assert not (tmp_path / MARKER).exists()
    read_report(tmp_path)


def test_leftovers_of_a_killed_writer_are_removed(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(report_writer, "report_figures", _one_figure)
    dead = subprocess.Popen([sys.executable, "-c", ""])
    dead.wait()  # a pid no process has now
    staging = tmp_path / f".report.{dead.pid}-0123abcd.part"
    staging.mkdir()
    (staging / "fig08_bode_one_run.png").write_bytes(b"")
    (tmp_path / f".table3.{dead.pid}-0123abcd.part.csv").write_text("half")
    write_report(_result(ARX_BETTER), tmp_path)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    read_report(tmp_path)


def test_read_report_finds_a_changed_file(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(report_writer, "report_figures", _one_figure)
    write_report(_result(ARX_BETTER), tmp_path)
    with open(tmp_path / "table3.csv", "a") as fh:
        fh.write("edited\n")
    with pytest.raises(ReportError, match=r"table3\.csv is not the file the report wrote"):
        read_report(tmp_path)
    (tmp_path / "table3.csv").unlink()
    with pytest.raises(ReportError, match=r"lacks table3\.csv, listed in"):
        read_report(tmp_path)


def test_a_figure_that_fails_to_draw_fails_its_report(tmp_path: Path) -> None:
    # In a forked worker or in turn: the drawing's error reaches the caller, no pool is left.
    from mlid.report import figures

    def ok(data: object, path: Path) -> None:
        path.write_bytes(b"figure")

    def full(data: object, path: Path) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    jobs = {"a": ("a.png", ok, None), "b": ("b.png", full, None)}
    with pytest.raises(OSError, match="No space left"):
        figures.start_figures(jobs, tmp_path, workers=2).wait()
    assert not figures._FORKED
