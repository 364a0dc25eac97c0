"""Episode files a user brings: what is read, and the one-line message for what is not.

Each bad file is made from a good one by a known change (a byte-order mark, a ';' delimiter,
a cut at a known byte), so the expected message -- the file's name, the line, the column --
follows from the construction. Files that must read are compared with the good file's arrays.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from identification import Episode, EpisodeFormatError

SIGNALS = ("ft", "fd", "e", "u", "x")


def _episode(runs: int = 2) -> Episode:
    rng = np.random.default_rng(1)
    shape = (runs, 32) if runs > 1 else (32,)
    return Episode(
        t=0.01 * np.arange(32), dt=0.01, **{k: rng.standard_normal(shape) for k in SIGNALS}
    )


@pytest.fixture
def csv_text(tmp_path: Path) -> str:
    """A one-run CSV as Episode.save writes it: header line 1, sample i on line i + 2."""
    return _episode(runs=1).save(tmp_path / "good.csv").read_text()


def _write(path: Path, content: str | bytes) -> Path:
    if isinstance(content, str):
        path.write_text(content, encoding="utf-8")
    else:
        path.write_bytes(content)
    return path


def _same_run(path: Path) -> None:
    back, ref = Episode.load(path), _episode(runs=1)
    for name in ("t", *SIGNALS):
        assert_array_equal(getattr(back, name), getattr(ref, name))


# ----------------------------------------------------------------------------- CSV files
def test_comment_lines_are_skipped(tmp_path: Path, csv_text: str) -> None:
    # identify row 1: a '#' line before the header, and one between rows, are comments.
    lines = csv_text.splitlines(keepends=True)
    text = "# exported by the lab simulator\n" + lines[0] + lines[1] + "  # pause\n"
    _same_run(_write(tmp_path / "comments.csv", text + "".join(lines[2:])))


def test_header_written_as_a_comment_is_named(tmp_path: Path, csv_text: str) -> None:
    path = _write(tmp_path / "savetxt.csv", "# " + csv_text)  # numpy.savetxt(header=...) style
    with pytest.raises(EpisodeFormatError, match=r"line 1 holds the header as a comment"):
        Episode.load(path)


def test_byte_order_mark_is_skipped(tmp_path: Path, csv_text: str) -> None:
    # identify row 5: Excel's UTF-8 export starts with a BOM; the columns read as named.
    _same_run(_write(tmp_path / "excel.csv", "\ufeff".encode() + csv_text.encode()))


def test_extra_columns_and_column_order(tmp_path: Path, csv_text: str) -> None:
    # Columns in another order, plus a text column the episode does not use: read by name.
    rows = [line.split(",") for line in csv_text.splitlines()]
    order = [5, 0, 3, 1, 2, 4]
    text = "\n".join(",".join([*(r[i] for i in order), "note"]) for r in rows)
    _same_run(_write(tmp_path / "reordered.csv", text.replace("note", "pilot A", 1)))


@pytest.mark.parametrize(
    ("delimiter", "named"), [(";", "';'"), ("\t", "tabs"), ("|", "'|'"), (" ", "spaces")]
)
def test_other_delimiters_are_named(
    tmp_path: Path, csv_text: str, delimiter: str, named: str
) -> None:
    # identify row 4: the message says the delimiter must be ',' (not that columns are missing).
    path = _write(tmp_path / "semi.csv", csv_text.replace(",", delimiter))
    with pytest.raises(
        EpisodeFormatError,
        match=rf"semi\.csv: the fields of the header \(line 1\) are separated by {named}; "
        r"the delimiter must be ','",
    ):
        Episode.load(path)


def test_duplicate_column_is_refused(tmp_path: Path, csv_text: str) -> None:
    # identify row 6: a second 'u' column was silently used; now refused, naming it.
    lines = csv_text.splitlines()
    text = "\n".join([lines[0] + ",u"] + [line + ",1" for line in lines[1:]])
    with pytest.raises(
        EpisodeFormatError,
        match=r"dup\.csv: the header \(line 1\) names the column\(s\) 'u' \(2 times\); "
        "each column must appear once",
    ):
        Episode.load(_write(tmp_path / "dup.csv", text))


def test_header_only(tmp_path: Path, csv_text: str) -> None:
    # identify row 7.
    path = _write(tmp_path / "header.csv", csv_text.splitlines()[0] + "\n")
    with pytest.raises(
        EpisodeFormatError, match=r"header\.csv has a header \(line 1\) but no data rows"
    ):
        Episode.load(path)


def test_truncated_mid_row_names_the_line(tmp_path: Path, csv_text: str) -> None:
    # identify row 8: cut inside the third field of sample 10 (line 12).
    lines = csv_text.splitlines(keepends=True)
    cut = "".join(lines[:11]) + ",".join(lines[11].split(",")[:2]) + ",0.1"
    with pytest.raises(
        EpisodeFormatError,
        match=r"cut\.csv: line 12 has 3 field\(s\); expected 6 as in the header on line 1 "
        r"\(the file ends mid-row: truncated\?\)$",
    ):
        Episode.load(_write(tmp_path / "cut.csv", cut))


def test_short_row_inside_the_file(tmp_path: Path, csv_text: str) -> None:
    lines = csv_text.splitlines(keepends=True)
    lines[4] = ",".join(lines[4].split(",")[:5]) + "\n"  # line 5 lost its last field
    with pytest.raises(EpisodeFormatError, match=r"line 5 has 5 field\(s\); expected 6[^(]*$"):
        Episode.load(_write(tmp_path / "short.csv", "".join(lines)))


@pytest.mark.parametrize(
    ("cell", "match"),
    [("", r"line 4, column 'u' is empty"), ("0.1x", r"line 4, column 'u' '0\.1x' is not a number")],
)
def test_bad_cell_names_line_and_column(
    tmp_path: Path, csv_text: str, cell: str, match: str
) -> None:
    lines = csv_text.splitlines(keepends=True)
    fields = lines[3].split(",")
    fields[4] = cell  # column 'u' of line 4
    lines[3] = ",".join(fields)
    with pytest.raises(EpisodeFormatError, match=rf"cell\.csv: {match}; expected a number"):
        Episode.load(_write(tmp_path / "cell.csv", "".join(lines)))


def test_numbers_without_header(tmp_path: Path, csv_text: str) -> None:
    path = _write(tmp_path / "noheader.csv", "".join(csv_text.splitlines(keepends=True)[1:]))
    with pytest.raises(EpisodeFormatError, match=r"needs a header line before the numbers"):
        Episode.load(path)


def test_unnamed_column(tmp_path: Path, csv_text: str) -> None:
    text = "\n".join(line + "," for line in csv_text.splitlines())
    with pytest.raises(
        EpisodeFormatError, match=r"trail\.csv: field\(s\) \[7\] of the header \(line 1\) have no"
    ):
        Episode.load(_write(tmp_path / "trail.csv", text))


def test_not_utf8(tmp_path: Path, csv_text: str) -> None:
    data = csv_text.encode().replace(b"t,ft", b"t\xb0,ft", 1)  # a Latin-1 degree sign
    with pytest.raises(
        EpisodeFormatError, match=r"latin\.csv is not UTF-8 text \(byte 0xb0 on line 1\)"
    ):
        Episode.load(_write(tmp_path / "latin.csv", data))


def test_nan_cell_is_read_then_refused_as_nan(tmp_path: Path, csv_text: str) -> None:
    lines = csv_text.splitlines(keepends=True)
    fields = lines[3].split(",")
    fields[4] = "nan"
    lines[3] = ",".join(fields)
    with pytest.raises(
        EpisodeFormatError, match=r"nan\.csv: signal 'u' contains 1 NaN or infinite values"
    ):
        Episode.load(_write(tmp_path / "nan.csv", "".join(lines)))


# ----------------------------------------------------------------------------- .npz files
@pytest.fixture
def npz_bytes(tmp_path: Path) -> bytes:
    return _episode().save(tmp_path / "good.npz").read_bytes()


@pytest.mark.parametrize("keep", [0.5, 0.95, -10])
def test_truncated_npz(tmp_path: Path, npz_bytes: bytes, keep: float) -> None:
    # identify rows 23-25, Python API row 33: cut at 50 %, at 95 %, the last 10 bytes.
    end = int(keep * len(npz_bytes)) if keep > 0 else int(keep)
    path = _write(tmp_path / "cut.npz", npz_bytes[:end])
    with pytest.raises(
        EpisodeFormatError,
        match=r"cut\.npz is not a complete \.npz archive \(truncated or corrupt: .*\); "
        "write the file again$",
    ):
        Episode.load(path)


def test_crc_corrupt_npz(tmp_path: Path, npz_bytes: bytes) -> None:
    # identify row 26, Python API row 35: one byte of the first array's (t's) data changed.
    data = bytearray(npz_bytes)
    data[npz_bytes.index(b"\x93NUMPY") + 200] ^= 0xFF
    with pytest.raises(
        EpisodeFormatError,
        match=r"crc\.npz is not a complete \.npz archive \(truncated or corrupt: "
        r"Bad CRC-32 for file 't\.npy'\)",
    ):
        Episode.load(_write(tmp_path / "crc.npz", bytes(data)))


def test_npz_with_an_entry_flagged_encrypted(tmp_path: Path, npz_bytes: bytes) -> None:
    # A damaged flag byte in the central directory (found by the property test): zipfile
    # raises RuntimeError ("encrypted, password required"), refused as a corrupt archive.
    data = bytearray(npz_bytes)
    data[npz_bytes.index(b"PK\x01\x02") + 8] |= 0x01  # general-purpose flag: encrypted
    with pytest.raises(
        EpisodeFormatError,
        match=r"enc\.npz is not a complete \.npz archive \(truncated or corrupt: .*encrypted",
    ):
        Episode.load(_write(tmp_path / "enc.npz", bytes(data)))


@pytest.mark.parametrize("suffix", [".npz", ".mat"])
def test_empty_file(tmp_path: Path, suffix: str) -> None:
    # identify rows 27-28, Python API rows 34 and 36.
    path = _write(tmp_path / f"empty{suffix}", b"")
    with pytest.raises(
        EpisodeFormatError, match=rf"empty\{suffix} is empty \(0 bytes\); expected a \{suffix}"
    ):
        Episode.load(path)


def test_random_bytes_npz(tmp_path: Path) -> None:
    # identify row 29 (it said 'pickled (object) data').
    data = np.random.default_rng(2).bytes(4000)
    with pytest.raises(
        EpisodeFormatError,
        match=r"random\.npz is not a \.npz archive \(numpy\.savez writes a zip archive\)$",
    ):
        Episode.load(_write(tmp_path / "random.npz", b"\x01" + data))


def test_csv_renamed_npz(tmp_path: Path, csv_text: str) -> None:
    # identify row 30.
    with pytest.raises(
        EpisodeFormatError,
        match=r"renamed\.npz is not a \.npz archive .*; it looks like text \(a CSV file "
        r"renamed\?\)",
    ):
        Episode.load(_write(tmp_path / "renamed.npz", csv_text))


def test_npy_renamed_npz(tmp_path: Path) -> None:
    # identify row 31, Python API row 37 (it was a TypeError about context managers).
    buf = io.BytesIO()
    np.save(buf, np.zeros((5, 32)))
    with pytest.raises(
        EpisodeFormatError,
        match=r"one\.npz is a single \.npy array \(numpy\.save\), not a \.npz archive of named "
        r"arrays; expected numpy\.savez\(FILE, t=\.\.\., ft=\.\.\.",
    ):
        Episode.load(_write(tmp_path / "one.npz", buf.getvalue()))


def test_object_array_npz(tmp_path: Path) -> None:
    path = tmp_path / "objects.npz"
    np.savez(path, **{k: np.zeros(4) for k in SIGNALS}, dt=0.01, note=np.array([{}], dtype=object))
    with pytest.raises(
        EpisodeFormatError,
        match=r"objects\.npz: the array 'note' holds Python objects, which are not unpickled",
    ):
        Episode.load(path)


# ----------------------------------------------------------------------------- .mat files
@pytest.fixture
def mat_bytes(tmp_path: Path) -> bytes:
    import scipy.io

    path = tmp_path / "plain.mat"
    scipy.io.savemat(path, _episode()._to_arrays())  # uncompressed, as many tools write
    return path.read_bytes()


def test_truncated_mat(tmp_path: Path, mat_bytes: bytes) -> None:
    path = _write(tmp_path / "half.mat", mat_bytes[: len(mat_bytes) // 2])
    with pytest.raises(
        EpisodeFormatError, match=r"half\.mat is not a readable MATLAB \.mat file \(v4 to v7\)"
    ):
        Episode.load(path)


def test_csv_renamed_mat(tmp_path: Path, csv_text: str) -> None:
    with pytest.raises(EpisodeFormatError, match=r"text\.mat is not a readable .*looks like text"):
        Episode.load(_write(tmp_path / "text.mat", csv_text))


def test_mat73_is_named(tmp_path: Path) -> None:
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64".ljust(116) + bytes(8) + b"\x00\x02IM"
    with pytest.raises(EpisodeFormatError, match=r"v73\.mat is a MATLAB v7\.3 \(HDF5\) file"):
        Episode.load(_write(tmp_path / "v73.mat", header + bytes(512)))


def test_damaged_mat_type_code_is_refused_not_crashed(tmp_path: Path, mat_bytes: bytes) -> None:
    # scipy.io's MAT-5 reader crashes the interpreter (segmentation fault) on an element whose
    # data-type code it has no type for; the reader checks the codes first. Code 9 (miDOUBLE)
    # of the first variable's data becomes 161. (Should the check regress, this test crashes
    # the test run instead of failing: loud either way.)
    first = mat_bytes.index(b"\x09\x00\x00\x00", 128 + 40)
    data = bytearray(mat_bytes)
    data[first] = 161
    with pytest.raises(
        EpisodeFormatError,
        match=rf"code\.mat is a corrupt MATLAB \.mat file: the element at byte {first} has the "
        "unknown data type code 161",
    ):
        Episode.load(_write(tmp_path / "code.mat", bytes(data)))


def test_damaged_complex_flag_is_refused_not_crashed(tmp_path: Path, mat_bytes: bytes) -> None:
    # The complex flag (bit 11 of the array flags) set on a real array makes scipy read the
    # next variable's matrix tag (code 14) as the imaginary part: the same crash.
    flags = 128 + 8 + 8  # the first variable's array flags, after its tag and the flags' tag
    data = bytearray(mat_bytes)
    data[flags + 1] |= 0x08
    with pytest.raises(EpisodeFormatError, match=r"unknown data type code 14"):
        Episode.load(_write(tmp_path / "flag.mat", bytes(data)))


# ----------------------------------------------------------------------------- writing
def test_save_onto_a_directory_names_the_users_path(tmp_path: Path) -> None:
    # Python API row 41 (the message named the temporary '.part' file).
    target = tmp_path / "taken.npz"
    target.mkdir()
    with pytest.raises(EpisodeFormatError) as err:
        _episode().save(target)
    assert str(err.value) == (
        f"cannot save the episode as {str(target)!r}: it is a directory; expected a file name"
    )
    assert ".part" not in str(err.value) and os.listdir(tmp_path) == ["taken.npz"]


def test_write_failure_names_the_users_path(tmp_path: Path, monkeypatch) -> None:
    # A full disk while writing: the same OSError type, naming the user's path, not the
    # temporary one, and nothing left behind.
    import errno

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", "/x/.e.1234.part.npz")

    monkeypatch.setattr(np, "savez", full)
    target = tmp_path / "e.npz"
    with pytest.raises(OSError, match=r"cannot write the episode file: No space left") as err:
        _episode().save(target)
    assert err.value.errno == errno.ENOSPC and err.value.filename == str(target)
    assert os.listdir(tmp_path) == []


def test_unknown_suffix_and_missing_file(tmp_path: Path) -> None:
    ep = _episode()
    with pytest.raises(EpisodeFormatError, match=r"unknown episode file suffix '\.txt'"):
        ep.save(tmp_path / "ep.txt")
    with pytest.raises(EpisodeFormatError, match="one run"):
        ep.save(tmp_path / "ep.csv")
    with pytest.raises(FileNotFoundError, match="no episode file"):
        Episode.load(tmp_path / "missing.npz")
    bad = _write(tmp_path / "bad.csv", "t,ft,fd,e,u\n0,0,0,0,0\n0.01,0,0,0,0\n")
    with pytest.raises(EpisodeFormatError, match=r"lacks the column\(s\) \['x'\]"):
        Episode.load(bad)
    np.savez(tmp_path / "bad.npz", **{k: np.ones(3) for k in SIGNALS[:-1]}, dt=0.01)
    with pytest.raises(EpisodeFormatError, match=r"lacks the signal\(s\) \['x'\]"):
        Episode.load(tmp_path / "bad.npz")


# ----------------------------------------------------------------------------- column names
def test_upper_case_header_is_read(tmp_path: Path, csv_text: str) -> None:
    # identify row 3: T,FT,FD,E,U,X, each the only column equal to its name ignoring case.
    lines = csv_text.splitlines(keepends=True)
    path = _write(tmp_path / "upper.csv", lines[0].upper() + "".join(lines[1:]))
    _same_run(path)
    assert Episode.load(path).metadata["columns"] == {k: k.upper() for k in ("t", *SIGNALS)}


def test_other_column_names_are_mapped(tmp_path: Path, csv_text: str) -> None:
    # identify row 2: a lab's names, mapped; unmapped, the message points to the mapping.
    names = {"t": "time", "ft": "target", "fd": "dist", "e": "error", "u": "stick", "x": "roll"}
    lines = csv_text.splitlines(keepends=True)
    path = _write(tmp_path / "lab.csv", ",".join(names.values()) + "\n" + "".join(lines[1:]))
    back = Episode.load(path, columns=names)
    ref = _episode(runs=1)
    for name in ("t", *SIGNALS):
        assert_array_equal(getattr(back, name), getattr(ref, name))
    with pytest.raises(
        EpisodeFormatError,
        match=r"lab\.csv lacks the column\(s\) \['t', 'ft', 'fd', 'u', 'x'\].*found "
        r"time,target,dist,error,stick,roll on line 1; map other names with columns=",
    ):
        Episode.load(path)
