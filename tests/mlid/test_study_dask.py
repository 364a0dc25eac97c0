"""The study's chunks as Dask tasks on a real LocalCluster (two worker processes).

Known answers: a chunk is a deterministic function of the settings and its index, so the
Dask path must give the process pool's arrays bit for bit (compared with ``tobytes``, no
tolerance); a worker killed mid-study must cost nothing but time: every chunk stored
exactly once, the same arrays. Short studies (a few chunks of two runs) with the ARX orders
given, so that no order selection runs. The cluster's tests take 3-8 s each (a cluster's
start, spawned workers' imports): marked slow, so ``make test-slow`` (and CI) runs them.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from mlid.study import StudySettings, dask_executor, run_study  # noqa: E402
from mlid.study import runner as runner_module  # noqa: E402
from mlid.study.cluster import DaskChunkExecutor  # noqa: E402

#: The study's held ARX structure (na, nb_e, nb_x, nk_e, nk_x) of the paper's recipe.
ORDERS = (5, 8, 8, 4, 3)
SETTINGS = StudySettings(runs=10, chunk_size=2, arx_orders=ORDERS)


def _arrays(out: Path, n_chunks: int) -> dict[str, bytes]:
    """Every chunk file's arrays as bytes, but the CPU times (which differ run to run)."""
    found = {}
    for i in range(n_chunks):
        with np.load(out / "chunks" / f"chunk_{i:05d}.npz") as z:
            for k in z.files:
                if not k.startswith("seconds/") and k != "study/sha256":
                    found[f"{i}/{k}"] = z[k].tobytes()
    return found


@pytest.fixture(scope="module")
def pool_arrays(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    out = tmp_path_factory.mktemp("pool")
    run_study(SETTINGS, out, progress=False)
    return _arrays(out, SETTINGS.n_chunks)


@pytest.fixture(scope="module")
def executor() -> DaskChunkExecutor:
    with dask_executor(workers=2) as ex:
        yield ex


@pytest.mark.slow
def test_dask_chunks_equal_the_process_pools_bit_for_bit(
    executor: DaskChunkExecutor, pool_arrays: dict[str, bytes], tmp_path: Path
) -> None:
    result = run_study(SETTINGS, tmp_path, executor=executor, progress=False)
    assert result.runs.n_runs == SETTINGS.runs
    got = _arrays(tmp_path, SETTINGS.n_chunks)
    assert got.keys() == pool_arrays.keys()
    assert [k for k in got if got[k] != pool_arrays[k]] == []


@pytest.mark.slow
def test_dask_study_resumes_from_its_chunks(
    executor: DaskChunkExecutor, pool_arrays: dict[str, bytes], tmp_path: Path
) -> None:
    class Stop(Exception):
        pass

    def stop_after_two(index: int) -> None:
        stored = len(list((tmp_path / "chunks").glob("chunk_*.npz")))
        if stored == 2:
            raise Stop

    with pytest.raises(Stop):
        run_study(SETTINGS, tmp_path, executor=executor, progress=False, on_chunk=stop_after_two)
    result = run_study(SETTINGS, tmp_path, executor=executor, progress=False)
    assert result.resumed_chunks == 2
    got = _arrays(tmp_path, SETTINGS.n_chunks)
    assert [k for k in got if got[k] != pool_arrays[k]] == []


@pytest.mark.slow
def test_worker_killed_mid_study_is_survived(
    executor: DaskChunkExecutor,
    pool_arrays: dict[str, bytes],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    client = executor.client
    written: list[int] = []
    write = runner_module.write_chunk

    def counting_write(path: Path, chunk, *args, **kwargs) -> None:
        written.append(chunk.index)
        write(path, chunk, *args, **kwargs)

    monkeypatch.setattr(runner_module, "write_chunk", counting_write)
    killed: list[str] = []

    def kill_a_busy_worker(index: int) -> None:
        if killed:
            return
        busy = [w for w, tasks in client.processing().items() if tasks]
        assert busy, "no chunk in flight to lose: the test would prove nothing"
        pids = client.run(os.getpid, workers=busy[:1])
        os.kill(pids[busy[0]], signal.SIGKILL)
        killed.append(busy[0])

    result = run_study(
        SETTINGS, tmp_path, executor=executor, progress=False, on_chunk=kill_a_busy_worker
    )
    assert killed
    assert sorted(written) == list(range(SETTINGS.n_chunks))  # each chunk stored once
    assert result.runs.n_runs == SETTINGS.runs
    got = _arrays(tmp_path, SETTINGS.n_chunks)
    assert [k for k in got if got[k] != pool_arrays[k]] == []


def test_no_scheduler_at_the_address_is_a_clear_error() -> None:
    from mlid.study import StudyError

    with pytest.raises(StudyError, match=r"--scheduler expects an address tcp://HOST:PORT"):
        with dask_executor("localhost"):
            pass


@pytest.mark.slow
def test_dask_runs_a_sweeps_points_together(executor: DaskChunkExecutor, tmp_path: Path) -> None:
    # Every point's chunks on the cluster at once: each point's chunk files are those of the
    # point run alone on the process pool, bit for bit.
    import dataclasses

    from mlid.study import run_studies

    points = [
        dataclasses.replace(SETTINGS, runs=4, remnant_ratio=r, remnant_definition="contribution")
        for r in (0.1, 0.3)
    ]
    dirs = [tmp_path / "together" / f"r{s.remnant_ratio:g}" for s in points]
    together = run_studies(list(zip(points, dirs, strict=True)), executor=executor, progress=False)
    for s, d, res in zip(points, dirs, together, strict=True):
        alone = tmp_path / "alone" / d.name
        run_study(s, alone, progress=False)
        assert res.runs.n_runs == s.runs
        assert _arrays(d, s.n_chunks) == _arrays(alone, s.n_chunks)
