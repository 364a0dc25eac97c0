"""A run the toolkit refuses is a NaN row of its chunk, counted; the chunk's other runs go on.

The failures are forced in one run of a real chunk: the identification of that run raises the
toolkit's own error (``monkeypatch`` on the chunk's small identification functions, which see
which study runs an episode holds in ``metadata["study_runs"]``), or its ARX standard
deviation is made zero so that the real fit refuses it. The known answer: every computation
of a chunk is row-wise, so the other runs' figures are those of the clean chunk, bit for bit.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from identification.fourier_errors import SingularEquationsError
from mlid.report import write_report
from mlid.study import (
    TRUE_THETA,
    StudyError,
    StudySettings,
    StudyWarning,
    process_chunk,
    run_study,
)
from mlid.study import chunk as chunk_module
from mlid.study.results import RUN_STATUS, per_run_arrays

ORDERS = (4, 4, 4, 5, 4)  # fixed: no order search, fast
CHUNK = StudySettings(runs=12, chunk_size=12, seed=3, arx_orders=ORDERS)
BAD = 5  # the run made to fail

_FC = chunk_module._identify_fc
_ARX = chunk_module._identify_arx


def _singular_fc_in(bad: set[int]):
    """``_identify_fc`` that raises the FC method's own error for an episode holding ``bad``."""

    def identify(ep, *args):
        hit = bad & set(ep.metadata["study_runs"])
        if hit:
            raise SingularEquationsError(f"the FC equations are singular in run(s) {sorted(hit)}")
        return _FC(ep, *args)

    return identify


def _zero_arx_std_in(bad: set[int]):
    """``_identify_arx`` whose estimate has a zero std of |Hpe| in the runs ``bad``: the real
    fit (``fit_pilot_model_batch``) refuses it."""

    def identify(ep, *args):
        est, model, dense = _ARX(ep, *args)
        rows = [i for i, r in enumerate(ep.metadata["study_runs"]) if r in bad]
        std = np.array(est.std_mag_Hpe)
        std[rows] = 0.0
        return dataclasses.replace(est, std_mag_Hpe=std), model, dense

    return identify


@pytest.fixture(scope="module")
def clean() -> dict[str, np.ndarray]:
    return process_chunk(CHUNK.to_dict(), 0, ORDERS).runs.to_arrays()


@pytest.mark.parametrize(
    ("target", "make", "reason", "error"),
    [
        ("_identify_fc", _singular_fc_in, "fc identification", "SingularEquationsError"),
        ("_identify_arx", _zero_arx_std_in, "arx fit", "InputError: std_Hpe must be positive"),
    ],
)
def test_failed_run_is_a_nan_row_and_the_others_are_unchanged(
    monkeypatch, clean, target, make, reason, error
) -> None:
    monkeypatch.setattr(chunk_module, target, make({BAD}))
    runs = process_chunk(CHUNK.to_dict(), 0, ORDERS).runs
    expected = np.zeros(CHUNK.runs, dtype=np.int8)
    expected[BAD] = next(c for c, r in RUN_STATUS.items() if r == reason)
    np.testing.assert_array_equal(runs.status, expected)
    assert error in runs.failure[BAD] and set(runs.failure[np.arange(12) != BAD]) == {""}
    assert runs.failed_by_reason() == {reason: 1}
    arrays = runs.to_arrays()
    others = np.arange(CHUNK.runs) != BAD
    for key, value in per_run_arrays(arrays).items():
        if key.startswith("runs/"):
            continue
        row = value[BAD]
        if value.dtype == bool:  # fit_converged, on_bound: a failed run has no fit
            assert not np.any(row), key
        else:
            assert np.all(np.isnan(row)), key  # every per-run figure NaN
        # Row-wise computations: the other runs' figures are the clean chunk's, bit for bit.
        np.testing.assert_array_equal(value[others], clean[key][others], err_msg=key)
    # The spectra are of the recorded signals (the failed run's too), the first run's dense
    # ARX estimate is run 0's: both as in the clean chunk.
    for key in (k for k in clean if k.startswith(("spectra/", "first_run_arx/", "omega"))):
        np.testing.assert_array_equal(arrays[key], clean[key], err_msg=key)


def test_several_failed_runs(monkeypatch, clean) -> None:
    bad = {0, 7, 8}
    monkeypatch.setattr(chunk_module, "_identify_fc", _singular_fc_in(bad))
    runs = process_chunk(CHUNK.to_dict(), 0, ORDERS).runs
    np.testing.assert_array_equal(np.flatnonzero(runs.failed), sorted(bad))
    others = ~runs.failed
    np.testing.assert_array_equal(runs.methods["arx"].theta[others], clean["arx/theta"][others])
    # Run 0 failed: Fig. 8's dense ARX estimate of it is NaN as well.
    assert np.all(np.isnan(runs.first_run_arx.Hpe))


def test_a_failure_no_single_run_shows_fails_the_chunk(monkeypatch) -> None:
    def only_in_large_batches(ep, *args):
        if ep.n_runs > 6:
            raise SingularEquationsError("singular for more than 6 runs")
        return _FC(ep, *args)

    monkeypatch.setattr(chunk_module, "_identify_fc", only_in_large_batches)
    with pytest.raises(SingularEquationsError, match="more than 6 runs"):
        process_chunk(CHUNK.to_dict(), 0, ORDERS)


def test_a_chunk_whose_every_run_fails_is_refused(monkeypatch) -> None:
    monkeypatch.setattr(chunk_module, "_identify_fc", _singular_fc_in(set(range(12))))
    with pytest.raises(StudyError, match=r"every run of chunk 0 failed; the first: fc identif"):
        process_chunk(CHUNK.to_dict(), 0, ORDERS)


def test_study_with_a_failed_run_counts_it(monkeypatch, tmp_path: Path) -> None:
    settings = StudySettings(runs=24, chunk_size=12, seed=3, arx_orders=ORDERS)
    failed = 12 + BAD  # a run of the second chunk
    monkeypatch.setattr(chunk_module, "_identify_fc", _singular_fc_in({failed}))

    def run():
        # one thread: the monkeypatched module is the one the chunks run in
        return run_study(settings, tmp_path, executor=cf.ThreadPoolExecutor(1), progress=False)

    with pytest.warns(
        StudyWarning, match=rf"chunk 1: 1 of 12 runs failed .*run {failed} \(fc"
    ) as caught:
        result = run()
    # the warning names the caller's line (here), not a line inside mlid.study
    assert {w.filename for w in caught if w.category is StudyWarning} == {__file__}
    assert result.runs.failed_by_reason() == {"fc identification": 1}
    summary = write_report(result, tmp_path)
    stored = json.loads((tmp_path / "summary.json").read_text())
    assert stored["runs_failed"]["total"] == 1 == summary["runs_failed"]["total"]
    assert stored["runs_failed"]["by_reason"] == {"fc identification": 1}
    assert stored["runs_failed"]["runs"][0]["run"] == failed
    report = (tmp_path / "report.md").read_text()
    assert "1 of 24 runs failed and are left out of every figure (fc identification 1" in report
    # Table 3 counts the fits of the 23 other runs (those off bounds): NaN rows left out.
    row = next(r for r in summary["table3"] if r["parameter"] == "Kv")
    fc = result.runs.methods["fc"]
    keep = ~result.runs.failed & ~fc.any_on_bound
    mae = np.mean(np.abs(fc.theta[keep, 0] - TRUE_THETA[0]))
    assert row["fc_mae"] == pytest.approx(mae, rel=1e-12)  # the same mean, summed alike
    # The FRF moments of Figs. 9-10 count the 23 runs that went through.
    assert {mo.n for m in result.runs.methods.values() for mo in m.moments.values()} == {23}
    assert result.runs.failures.keys() == {failed}
    # The chunk file keeps the status: a resumed study reads the same runs.
    again = run()
    assert again.resumed_chunks == 2
    np.testing.assert_array_equal(again.runs.status, result.runs.status)
    np.testing.assert_array_equal(again.runs.failure, result.runs.failure)


def test_status_codes_are_checked() -> None:
    from mlid.study.results import StudyRuns

    arrays = process_chunk(
        dataclasses.replace(CHUNK, runs=2, chunk_size=2).to_dict(), 0, ORDERS
    ).runs.to_arrays()
    arrays["runs/status"] = np.array([0, 9], dtype=np.int8)
    with pytest.raises(ValueError, match=r"unknown run status codes \[9\]"):
        StudyRuns.from_arrays(arrays)
