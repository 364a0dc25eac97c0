"""A study resumes only from its own intact chunks: each file is checked by name.

Every chunk file carries the study's settings key, its index and row count and a sha256 of
its arrays (``mlid.study.chunk_file``). These tests alter a finished study's directory the
ways a user, a crash or a copy can, and assert what resuming says: a chunk of another study,
a changed one, a misnamed one, one with a wrong number of rows and a malformed study.json
are refused naming the file and what does not match; an unreadable one is deleted and
computed again, with a warning naming it, to the same numbers.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import io
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from mlid.study import StudyError, StudyResult, StudySettings, StudyWarning, run_study
from mlid.study.chunk_file import UnreadableChunkError, arrays_sha256, read_chunk

# Fixed ARX orders (no order search) and one run per chunk keep these tests fast.
ORDERS = (4, 4, 4, 5, 4)
TINY = StudySettings(runs=2, chunk_size=1, seed=1, arx_orders=ORDERS)


def _run(settings: StudySettings, out: Path) -> StudyResult:
    return run_study(settings, out, executor=cf.ThreadPoolExecutor(1), progress=False)


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> tuple[Path, StudyResult]:
    out = tmp_path_factory.mktemp("tiny")
    return out, _run(TINY, out)


@pytest.fixture
def study(tmp_path: Path, finished) -> Path:
    """A copy of the finished study's directory, to alter."""
    copy = tmp_path / "study"
    shutil.copytree(finished[0], copy)
    return copy


def _chunk(study: Path, i: int) -> Path:
    return study / "chunks" / f"chunk_{i:05d}.npz"


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _at(path: Path) -> str:
    """The start of every refusal: ``cannot resume from <path>: ``."""
    return re.escape(f"cannot resume from {path}: ")


@pytest.mark.parametrize(
    ("change", "differs"),
    [
        ({"seed": 2}, "seed: 1 there, 2 now"),
        ({"remnant_ratio": 0.2}, "remnant_ratio: 0.1 there, 0.2 now"),
        ({"arx_orders": (3, 4, 4, 5, 4)}, r"arx_orders: \[4, 4, 4, 5, 4\] there, \[3, 4"),
        ({"runs": 3}, "runs: 2 there, 3 now"),
    ],
)
def test_chunks_of_another_study_are_refused_without_study_json(study, change, differs) -> None:
    # The tester's case: study.json deleted, another seed given. The chunks' own key refuses.
    (study / "study.json").unlink()
    chunk = _chunk(study, 0)
    with pytest.raises(StudyError, match=_at(chunk) + f"it belongs to another study.*{differs}"):
        _run(dataclasses.replace(TINY, **change), study)
    assert not (study / "study.json").exists()  # a refused resume writes nothing


def test_chunk_beyond_the_last_is_refused(study) -> None:
    # chunk_size 2: one chunk, so chunk_00001 is another study's (made with chunk size 1).
    (study / "study.json").unlink()
    with pytest.raises(StudyError, match=_at(_chunk(study, 1)) + ".*chunk_size: 1 there, 2 now"):
        _run(dataclasses.replace(TINY, chunk_size=2), study)


def test_changed_array_is_refused(study) -> None:
    chunk = _chunk(study, 1)
    arrays = _arrays(chunk)
    arrays["fc/theta"] = arrays["fc/theta"] * 1.01  # the checksum stored is the old one
    np.savez(chunk, **arrays)
    with pytest.raises(StudyError, match=_at(chunk) + "its arrays do not match the sha256"):
        _run(TINY, study)


def test_row_count_mismatch_is_refused(study) -> None:
    # A per-run array with other rows than the chunk's runs, checksum made to match: the
    # tester's hand-edited chunk (fc_Hpe of 10 rows, the others 1000), here 2 rows against 1.
    chunk = _chunk(study, 1)
    arrays = _arrays(chunk)
    arrays["fc/estimate/Hpe"] = np.concatenate([arrays["fc/estimate/Hpe"]] * 2)
    arrays["study/sha256"] = np.asarray(arrays_sha256(arrays))
    np.savez(chunk, **arrays)
    with pytest.raises(
        StudyError, match=_at(chunk) + r"its per-run arrays must have 1 rows.*fc/estimate/Hpe has 2"
    ):
        _run(TINY, study)


def test_chunk_under_another_index_is_refused(study) -> None:
    shutil.copyfile(_chunk(study, 0), _chunk(study, 1))
    with pytest.raises(StudyError, match=_at(_chunk(study, 1)) + "it holds chunk 0, not 1"):
        _run(TINY, study)


def _flip_a_data_byte(data: bytes) -> bytes:
    """One byte of the stored ``fc/theta`` array flipped in the file (its zip CRC fails)."""
    with np.load(io.BytesIO(data)) as z:
        theta = z["fc/theta"].tobytes()
    at = data.index(theta) + 3
    return data[:at] + bytes([data[at] ^ 0xFF]) + data[at + 1 :]


@pytest.mark.parametrize(
    ("damage", "error"),
    [
        (lambda b: b"", "EOFError"),
        (lambda b: b[: len(b) // 2], "BadZipFile"),
        (lambda b: b[:-10], "BadZipFile"),
        (_flip_a_data_byte, "Bad CRC-32 for file 'fc/theta.npy'"),
        (lambda b: b"not a zip file", "ValueError"),
    ],
    ids=["empty", "half", "end-cut", "flipped-byte", "garbage"],
)
def test_unreadable_bytes_are_told_apart_from_refusals(study, damage, error) -> None:
    # Read directly: no recomputation, so every kind of damage can be listed cheaply.
    chunk = _chunk(study, 1)
    chunk.write_bytes(damage(chunk.read_bytes()))
    with pytest.raises(UnreadableChunkError, match=re.escape(str(chunk)) + f".*{error}"):
        read_chunk(chunk, TINY, ORDERS, 1)


def test_unreadable_chunk_is_computed_again(study, finished) -> None:
    chunk = _chunk(study, 1)
    chunk.write_bytes(chunk.read_bytes()[:1000])  # a cut copy
    with pytest.warns(
        StudyWarning, match=re.escape(str(chunk)) + ".*deleted and computed again"
    ) as caught:
        result = _run(TINY, study)
    assert result.resumed_chunks == 1
    # the warning names the caller's line (here), not a line inside mlid.study
    assert {w.filename for w in caught if w.category is StudyWarning} == {__file__}
    # Chunk 1 draws its remnants from default_rng([seed, 1]): the same numbers, bit for bit.
    first, again = finished[1].runs.to_arrays(), result.runs.to_arrays()
    for k in first:
        np.testing.assert_array_equal(again[k], first[k], err_msg=k)


@pytest.mark.parametrize(
    ("text", "found"),
    [
        ("[1, 2]", "does not hold a study: expected a JSON object .* found a JSON list"),
        ('"a string"', "found a JSON string"),
        ('{"settings": [1]}', "found an object without a 'settings' object"),
        ('{"settings": {"runs": 2}', r"is not valid JSON \(Expecting"),
        ('{"settings": {}, "arx_orders": [4, 4]}', "holds malformed 'arx_orders'"),
    ],
)
def test_malformed_study_json_is_refused_naming_it(study, text, found) -> None:
    meta = study / "study.json"
    meta.write_text(text)
    with pytest.raises(StudyError, match=re.escape(str(meta)) + f".*{found}"):
        _run(TINY, study)


def test_malformed_study_json_through_the_cli(study, capsys) -> None:
    from mlid.cli import main

    meta = study / "study.json"
    meta.write_text("[]")
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "--out", str(study), "--runs", "2", "--chunk-size", "1", "--quiet"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("mlid: error: ") and f"{meta} does not hold a study" in err
    assert len(err.strip().splitlines()) == 1  # one line, no traceback
