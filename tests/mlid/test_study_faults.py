"""``mlid reproduce`` killed mid-study: no pool worker outlives it, and the study resumes.

The command runs as a subprocess (``python -m mlid``) and is killed with SIGKILL once its
first chunk file is on disk, the other chunks still computing. Its workers, found in /proc
before the kill, must all be gone 5 s later (they die with their parent:
``mlid.study.workers``). The resumed study must give the same Table 3, byte for byte, as an
uninterrupted one: every chunk is a deterministic function of the settings and its index.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mlid.report import read_report

pytestmark = [
    pytest.mark.slow,  # three small studies through the command line: a minute or more
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc"),
]

REPO = Path(__file__).resolve().parents[2]
ARGS = ("reproduce", "--runs", "60", "--chunk-size", "20", "--quiet")
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}

#: How long a worker may outlive its killed parent [s] (they take ~0.01 s with the death
#: signal, up to one watchdog interval, 0.5 s, without it).
GRACE = 5.0


def _command(out: Path) -> list[str]:
    return [sys.executable, "-m", "mlid", *ARGS, "--out", str(out)]


def _reproduce(out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*_command(out), *extra], env=ENV, capture_output=True, text=True, timeout=900
    )


def _stat(pid: int) -> list[str] | None:
    """Fields of /proc/<pid>/stat after the command name (state first), or None."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2 :].split()


def _descendants(pid: int) -> dict[int, str]:
    """``{pid: start time}`` of every process below ``pid``."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (fields := _stat(int(entry.name))) is not None:
            parents[int(entry.name)] = (int(fields[1]), fields[19])
    found: dict[int, str] = {}
    todo = [pid]
    while todo:
        parent = todo.pop()
        for child, (ppid, start) in parents.items():
            if ppid == parent and child not in found:
                found[child] = start
                todo.append(child)
    return found


def _alive(pid: int, start: str) -> bool:
    """The process that had this pid and start time still runs (a zombie is dead)."""
    fields = _stat(pid)
    return fields is not None and fields[19] == start and fields[0] != "Z"


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("uninterrupted") / "rep"
    done = _reproduce(out)
    assert done.returncode == 0, done.stderr
    return out


def test_killed_study_leaves_no_worker_and_resumes_to_the_same_table(
    tmp_path: Path, uninterrupted: Path
) -> None:
    out = tmp_path / "rep"
    log = tmp_path / "stderr.txt"
    with open(log, "w") as err:
        proc = subprocess.Popen(_command(out), env=ENV, stderr=err)
    try:
        deadline = time.monotonic() + 600
        while not (chunks := sorted((out / "chunks").glob("chunk_*.npz"))):
            assert proc.poll() is None, log.read_text()
            assert time.monotonic() < deadline, "no chunk file within 600 s"
            time.sleep(0.05)
        workers = _descendants(proc.pid)
        assert workers, "the study runs its chunks in worker processes"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    killed = time.monotonic()
    while any(_alive(p, s) for p, s in workers.items()) and time.monotonic() - killed < GRACE:
        time.sleep(0.01)
    survivors = [p for p, s in workers.items() if _alive(p, s)]
    print(f"workers gone {time.monotonic() - killed:.3f} s after SIGKILL of their parent")
    assert not survivors, f"workers {survivors} outlived their parent by {GRACE} s"
    assert len(chunks) < 3 and not (out / "report.md").exists()  # killed mid-study

    # One chunk damaged as well (a cut copy, a crash before the data reached the disk): the
    # resume computes it again, with a warning naming it, to the same numbers.
    chunks[0].write_bytes(b"")
    resumed = _reproduce(out)
    assert resumed.returncode == 0, resumed.stderr
    warning = f"mlid: warning: chunk file {chunks[0]} is unreadable (EOFError"
    assert warning in resumed.stderr, resumed.stderr
    assert "Traceback" not in resumed.stderr
    assert (out / "table3.csv").read_bytes() == (uninterrupted / "table3.csv").read_bytes()
    assert read_report(out)["runs"] == 60  # complete, every file as its manifest lists


def test_chunks_of_another_seed_are_refused_by_the_cli(tmp_path: Path, uninterrupted) -> None:
    # The tester's case: study.json gone, --seed 1 into a seed-0 study's directory.
    out = tmp_path / "rep"
    shutil.copytree(uninterrupted, out)
    (out / "study.json").unlink()
    refused = _reproduce(out, "--seed", "1")
    assert refused.returncode == 2
    chunk = out / "chunks" / "chunk_00000.npz"
    assert re.fullmatch(
        f"mlid: error: cannot resume from {re.escape(str(chunk))}: it belongs to another study "
        r"\(.*seed: 0 there, 1 now\)\. .*\n",
        refused.stderr,
    ), refused.stderr
    assert (out / "table3.csv").read_bytes() == (uninterrupted / "table3.csv").read_bytes()
