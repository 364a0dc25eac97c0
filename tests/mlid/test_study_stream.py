"""A study's runs accumulated chunk by chunk, and several studies run side by side.

Known answers: the accumulated summary of a study's stored chunks must give the Table 3 and
ANOVA of the concatenated runs byte for byte (the per-run values are kept, not summarised),
the FRFs' means bit for bit (the sums are added run after run in run order, as NumPy's
mean is) and the sample std to rounding; a chunk is a deterministic function of its
study's settings and its index, so the order chunks arrive in, a resume, or running
studies together with others must not change a bit.
"""

from __future__ import annotations

import concurrent.futures as cf
import gc
import threading
import weakref
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mlid.report.tables import csv_text, parameter_table, parameter_tests, statistic_tests
from mlid.study import (
    RESPONSES,
    StudyError,
    StudyResult,
    StudyRuns,
    StudySettings,
    StudySummary,
    run_studies,
    run_study,
)
from mlid.study.chunk_file import chunk_path, read_chunk

# Fixed ARX orders keep these tests fast (no order search).
ORDERS = (4, 4, 4, 5, 4)
SMALL = StudySettings(runs=18, chunk_size=6, seed=5, arx_orders=ORDERS)


class _Stop(Exception):
    pass


def _run(settings: StudySettings, out: Path, **kwargs: Any) -> StudyResult:
    return run_study(settings, out, executor=cf.ThreadPoolExecutor(1), progress=False, **kwargs)


def _chunks(settings: StudySettings, out: Path) -> list[StudyRuns]:
    return [
        read_chunk(chunk_path(out / "chunks", i), settings, ORDERS, i)[0]
        for i in range(settings.n_chunks)
    ]


def _assert_same(a: StudySummary, b: StudySummary) -> None:
    """Every array of two summaries equal, bit for bit."""
    x, y = a.to_arrays(), b.to_arrays()
    assert x.keys() == y.keys()
    for k in x:
        assert np.asarray(x[k]).tobytes() == np.asarray(y[k]).tobytes(), k


def _tables(runs: StudySummary) -> tuple[str, str]:
    """table3.csv and anova.csv as the report writes them."""
    return csv_text(parameter_table(runs)), csv_text(parameter_tests(runs) + statistic_tests(runs))


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, StudyResult]:
    out = tmp_path_factory.mktemp("stream")
    return out, _run(SMALL, out)


def test_accumulated_tables_equal_the_concatenated_runs(study) -> None:
    out, result = study
    whole = StudyRuns.concatenate(_chunks(SMALL, out))
    assert _tables(result.runs) == _tables(StudySummary.of(whole))
    ok = ~whole.failed
    for name, m in result.runs.methods.items():
        for attr in ("theta", "crlb", "on_bound", "fit_converged"):
            np.testing.assert_array_equal(getattr(m, attr), getattr(whole.methods[name], attr))
        for r in RESPONSES:
            mag = np.abs(whole.methods[name].frf(r)[ok])
            mo = m.moments[r]
            assert mo.n == int(ok.sum())
            # Sums added run after run in run order, as NumPy's mean over axis 0: bit for bit.
            np.testing.assert_array_equal(mo.mean_mag, np.mean(mag, axis=0))
            std = whole.methods[name].std_mag(r)[ok]
            np.testing.assert_array_equal(mo.mean_std, np.mean(std, axis=0))
            # Squared deviations about each chunk's mean, merged: NumPy's two-pass std up to
            # rounding (a few ulps of sums of 18 positive terms; 1e-13 leaves room for 500).
            np.testing.assert_allclose(mo.sample_std, np.std(mag, axis=0, ddof=1), rtol=1e-13)
            # One part: the two-pass sum itself, bit for bit.
            one = StudySummary.of(whole).methods[name].moments[r]
            np.testing.assert_array_equal(one.sample_std, np.std(mag, axis=0, ddof=1))
        np.testing.assert_array_equal(m.first_run.Hpe, whole.methods[name].estimate.Hpe[0])
    np.testing.assert_array_equal(result.runs.spectra.S_uu, whole.spectra.S_uu)


class _Reversed(cf.Executor):
    """Runs its tasks one by one in the reverse order of submission, once ``n`` are in."""

    def __init__(self, n: int) -> None:
        self.n, self.tasks = n, []

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        fut: cf.Future = cf.Future()
        self.tasks.append((fut, fn, args))
        if len(self.tasks) == self.n:
            threading.Thread(target=self._work).start()
        return fut

    def _work(self) -> None:
        for fut, fn, args in reversed(self.tasks):
            fut.set_result(fn(*args))


def test_chunks_arriving_in_any_order_give_the_same_summary(study, tmp_path: Path) -> None:
    # The last chunk first: each early one is read back from its file when its turn comes.
    result = run_study(SMALL, tmp_path, executor=_Reversed(SMALL.n_chunks), progress=False)
    _assert_same(result.runs, study[1].runs)


def test_resumed_study_gives_the_same_summary(study, tmp_path: Path) -> None:
    def stop(i: int) -> None:
        raise _Stop(i)

    with pytest.raises(_Stop):
        _run(SMALL, tmp_path, on_chunk=stop)
    result = _run(SMALL, tmp_path)
    assert result.resumed_chunks == 1
    _assert_same(result.runs, study[1].runs)


def test_no_chunk_is_held_while_the_study_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # With one worker thread, at most the chunk being computed is alive when one is stored;
    # the finished ones are taken into the summary (or are on disk) and dropped. The runs
    # objects are counted through weak references taken as each is made: gc.get_objects(),
    # called here while the worker thread builds a tuple, can hand out that tuple half built
    # and make CPython raise SystemError in the worker (seen in CI).
    made: list[weakref.ref[StudyRuns]] = []  # (a WeakSet would hash the runs' arrays)
    init = StudyRuns.__init__

    def counted(self: StudyRuns, *args: Any, **kwargs: Any) -> None:
        init(self, *args, **kwargs)
        made.append(weakref.ref(self))

    monkeypatch.setattr(StudyRuns, "__init__", counted)

    def live() -> int:
        gc.collect()
        return sum(r() is not None for r in made)

    before = live()
    seen: list[int] = []
    _run(SMALL, tmp_path, on_chunk=lambda i: seen.append(live() - before))
    assert len(seen) == SMALL.n_chunks and max(seen) <= 1, seen


def test_sweep_run_together_equals_its_points_run_one_by_one(tmp_path: Path) -> None:
    points = [
        StudySettings(
            runs=8,
            chunk_size=4,
            seed=2,
            remnant_ratio=r,
            remnant_definition="contribution",  # as mlid reproduce's sweep
            arx_orders=ORDERS,
        )
        for r in (0.05, 0.2, 0.4)
    ]
    alone = [_run(s, tmp_path / "alone" / f"r{s.remnant_ratio:g}") for s in points]
    dirs = [tmp_path / "together" / f"r{s.remnant_ratio:g}" for s in points]
    executor = cf.ThreadPoolExecutor(2)
    together = run_studies(list(zip(points, dirs, strict=True)), executor=executor, progress=False)
    for a, b, d in zip(alone, together, dirs, strict=True):
        _assert_same(a.runs, b.runs)
        assert b.settings == a.settings and (d / "study.json").is_file()
        assert len(list((d / "chunks").glob("chunk_*.npz"))) == 2
    # Resumed together: every chunk found on disk, the same numbers.
    again = run_studies(list(zip(points, dirs, strict=True)), executor=executor, progress=False)
    for a, b in zip(alone, again, strict=True):
        assert b.resumed_chunks == 2
        _assert_same(a.runs, b.runs)


def test_studies_run_together_need_their_own_directories(tmp_path: Path) -> None:
    s = StudySettings(runs=4, chunk_size=2, arx_orders=ORDERS)
    with pytest.raises(StudyError, match="distinct --out directories"):
        run_studies([(s, tmp_path / "a"), (s, tmp_path / "a")], progress=False)


def test_summary_of_no_chunk_is_refused() -> None:
    with pytest.raises(ValueError, match="at least one chunk"):
        StudySummary.from_parts([])


def test_runs_of_another_study_are_refused(study) -> None:
    # A part identified at other frequencies, or with other methods, cannot be merged: the
    # accumulator refuses it instead of giving arrays of mismatched lengths.
    import dataclasses

    out, result = study
    parts = _chunks(result.settings, out)
    other_omega = dataclasses.replace(parts[1], omega=parts[1].omega * 1.01)
    with pytest.raises(ValueError, match="other input frequencies"):
        StudySummary.from_parts([parts[0], other_omega])
    one_method = dataclasses.replace(parts[1], methods={"fc": parts[1].methods["fc"]})
    with pytest.raises(ValueError, match="they are of another study"):
        StudySummary.from_parts([parts[0], one_method])
