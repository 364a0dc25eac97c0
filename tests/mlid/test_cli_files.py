"""``mlid identify`` on bad user files: one line ``mlid: error: <file> ...``, exit status 2.

The messages themselves are tested in tests/identification/test_episode_io.py; here the
command line carries them: one line naming the file the user gave, no traceback, no result
written. Three of them run the installed entry point (``python -m mlid``) in a subprocess,
the rest call :func:`mlid.cli.main` in-process.
"""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from identification import Episode
from mlid.cli import main

SIGNALS = ("ft", "fd", "e", "u", "x")


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    """A short two-run recording as ``.npz`` and its first run as ``.csv`` (bytes)."""
    d = tmp_path_factory.mktemp("good")
    rng = np.random.default_rng(3)
    ep = Episode(
        t=0.01 * np.arange(64), dt=0.01, **{k: rng.standard_normal((2, 64)) for k in SIGNALS}
    )
    return {
        ".npz": ep.save(d / "two.npz").read_bytes(),
        ".csv": ep.run(0).save(d / "one.csv").read_bytes(),
    }


def _bad_files(good: dict[str, bytes]) -> dict[str, tuple[bytes, str]]:
    """File name -> (content, what the one-line message must say after the name)."""
    npz, text = good[".npz"], good[".csv"]
    lines = text.splitlines(keepends=True)
    crc = bytearray(npz)
    crc[npz.index(b"\x93NUMPY") + 200] ^= 0xFF
    npy = io.BytesIO()
    np.save(npy, np.zeros(8))
    return {
        "semicolon.csv": (text.replace(b",", b";"), "the delimiter must be ','"),
        "bom.csv": (b"\xef\xbb\xbf" + lines[0] + b"0,1\n", "line 2 has 2 field(s); expected 6"),
        "dup.csv": (lines[0].rstrip() + b",u\n", "names the column(s) 'u' (2 times)"),
        "header.csv": (lines[0], "has a header (line 1) but no data rows"),
        "cut.csv": (b"".join(lines[:6]) + lines[6][:5], "line 7 has 1 field(s); expected 6"),
        "half.npz": (npz[: len(npz) // 2], "is not a complete .npz archive"),
        "crc.npz": (bytes(crc), "Bad CRC-32 for file 't.npy'"),
        "empty.npz": (b"", "is empty (0 bytes)"),
        "empty.mat": (b"", "is empty (0 bytes)"),
        "random.npz": (b"\x01" + np.random.default_rng(0).bytes(999), "is not a .npz archive"),
        "text.npz": (text, "it looks like text (a CSV file renamed?)"),
        "array.npz": (npy.getvalue(), "is a single .npy array (numpy.save)"),
        "random.mat": (np.random.default_rng(1).bytes(999), "is not a readable MATLAB .mat"),
    }


@pytest.mark.parametrize(
    "name",
    [
        "semicolon.csv",
        "bom.csv",
        "dup.csv",
        "header.csv",
        "cut.csv",
        "half.npz",
        "crc.npz",
        "empty.npz",
        "empty.mat",
        "random.npz",
        "text.npz",
        "array.npz",
        "random.mat",
    ],
)
def test_identify_refuses_bad_file_in_one_line(
    tmp_path: Path, good: dict[str, bytes], capsys: pytest.CaptureFixture[str], name: str
) -> None:
    content, says = _bad_files(good)[name]
    path = tmp_path / name
    path.write_bytes(content)
    out = tmp_path / "r.json"
    with pytest.raises(SystemExit) as exc:
        main(["identify", str(path), "--method", "fc", "--out", str(out), "--quiet"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mlid: error: {path}") and err.count("\n") == 1, err
    assert says in err and ".part" not in err
    assert not out.exists()


@pytest.mark.slow  # three fresh interpreters (about 5 s each): make test-slow
@pytest.mark.parametrize("name", ["half.npz", "semicolon.csv", "cut.csv"])
def test_identify_subprocess_exit_2_one_line(
    tmp_path: Path, good: dict[str, bytes], name: str
) -> None:
    # The console entry point end to end: exit status 2 and one stderr line naming the file.
    content, says = _bad_files(good)[name]
    path = tmp_path / name
    path.write_bytes(content)
    out = tmp_path / "r.json"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "mlid", "identify", str(path), "--method", "fc", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.startswith(f"mlid: error: {path}") and says in proc.stderr
    assert proc.stdout == "" and not out.exists()


def test_identify_reads_csv_with_bom_and_comments(tmp_path: Path) -> None:
    # identify rows 1 and 5 are read, not refused: the estimate equals that of the clean file.
    clean, marked = tmp_path / "clean.csv", tmp_path / "marked.csv"
    assert main(["simulate", "--runs", "1", "--out", str(clean), "--quiet"]) == 0
    marked.write_bytes(b"\xef\xbb\xbf# exported by the lab\n" + clean.read_bytes())
    results = []
    for path in (clean, marked):
        out = tmp_path / f"{path.stem}.json"
        assert main(["identify", str(path), "--method", "fc", "--out", str(out), "--quiet"]) == 0
        results.append(out.read_text().replace(str(path), "FILE"))
    assert results[0] == results[1]
