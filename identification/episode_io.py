"""Episode files: the ``.npz``, ``.mat`` and ``.csv`` formats, read and written as name -> array.

:class:`~identification.episode.Episode` checks what the arrays mean; this module only gets
them in and out of files, and says in one line, naming the file, what is wrong with a file it
cannot read (:class:`EpisodeFormatError`).

Formats (chosen by suffix)
--------------------------
* ``.npz`` -- a zip archive of ``.npy`` arrays (``numpy.savez``): ``t``, ``ft``, ``fd``, ``e``,
  ``u``, ``x`` (and ``n``), scalar ``dt`` and, when known, the forcing-function definitions and
  the provenance as JSON text ``metadata_json`` (see :mod:`identification.episode`). Object
  arrays are never unpickled.
* ``.mat`` -- a MATLAB v4-v7 file (``scipy.io``) with the same variable names. MATLAB v7.3
  files are HDF5, which ``scipy.io`` cannot read: they are refused with that hint.
* ``.csv`` -- one run: UTF-8 text (a byte-order mark, as Excel writes, is skipped), fields
  separated by ``,``, a header line naming the columns ``t,ft,fd,e,u,x[,n]`` in any order, one
  row of numbers per sample. Blank lines and lines whose first character is ``#`` are comments
  and skipped, before the header as well as between rows.

Column names
------------
The arrays are found by the canonical names above (``t``, ``dt``, ``ft``, ``fd``, ``e``, ``u``,
``x``, ``n``) in every format, in this order of rules:

1. ``columns``, a mapping canonical name -> the file's name (``{"ft": "ref", "x": "y"}``,
   ``--columns ft=ref,x=y`` on the command line), names a file column for a canonical name.
   A canonical name it does not know, a mapped column the file lacks, or two canonical names
   mapped to one column are refused, naming the file and the columns found.
2. A canonical name not mapped is the file's column of exactly that name (unless that column
   is mapped to another canonical name: then it is taken).
3. Failing that, the one column whose name equals it ignoring case (``FT`` for ``ft``): a lab's
   export often writes upper case, and a single such column is not ambiguous. Two such columns
   (``Ft`` and ``FT``) are refused with the hint to name one with ``columns``. Every column
   read under another name than its canonical one is reported
   (:attr:`NamedArrays.renamed`, and the episode's ``metadata["columns"]``).

What is refused, and what is accepted on purpose
------------------------------------------------
Refused, each with the file's name and the reason: an empty (0-byte) file; a ``.npz`` that is
not a zip archive (random bytes, a CSV or a ``.npy`` file renamed) or not a complete one
(truncated, CRC errors); a ``.mat`` that ``scipy.io`` cannot parse; a CSV that is not UTF-8,
has another delimiter (``;``, tab, ``|`` or spaces: the delimiter must be ``,``), names a
column twice, has an unnamed column, has a header but no rows, or a row with another number of
fields than the header (the line is named: usually a file cut off mid-row) or a cell that is
empty or not a number (line and column named).

Accepted on purpose:

* CSV columns other than ``t,ft,fd,e,u,x,n`` (or the columns mapped to them) are ignored (as
  unknown arrays of a ``.npz`` are): a lab's export may carry extra channels, and reading only
  what is used keeps a text column from failing the file. Upper-case names are read by rule 3
  above.
* A CSV cell ``nan`` or ``inf`` is read as the number it spells; the episode then refuses it
  with the signal's name (``signal 'u' contains 1 NaN or infinite values``).
* The delimiter is not guessed: a file with ``;`` is refused with the hint rather than read,
  because the same files usually write decimal commas (``0,01``), which no guess can undo.
* A CSV cut inside the last number of its last row cannot be told from a complete one (the
  row has all its fields); it is read. A cut anywhere else leaves a short row and is refused.

Long module: the three readers, the column names they share and the guard of scipy's MAT-5
reader (``_check_mat5_types``) are one concern, getting a user's file in; split apart, each
would import the others' private pieces.
"""

from __future__ import annotations

import csv
import io
import struct
import zipfile
import zlib
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from identification.atomic import atomic_path
from identification.errors import InputError

__all__ = [
    "CANONICAL",
    "SUFFIXES",
    "EpisodeFormatError",
    "NamedArrays",
    "check_suffix",
    "read_arrays",
    "read_named_arrays",
    "resolve_columns",
    "write_arrays",
]

#: The canonical array names a column mapping may name (the episode's vocabulary).
CANONICAL: tuple[str, ...] = ("t", "dt", "ft", "fd", "e", "u", "x", "n")

#: Episode file suffixes, lower case with the dot.
SUFFIXES: tuple[str, ...] = (".npz", ".csv", ".mat")

_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")  # a local file header; an empty archive's end
_NPY_MAGIC = b"\x93NUMPY"
_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
_OTHER_DELIMITERS = {";": "';'", "\t": "tabs", "|": "'|'"}

# What numpy's and scipy's readers raise for a file that is not what its suffix says, found by
# feeding them truncated, corrupted and random files (as tests/identification/
# test_episode_properties.py does): zipfile and zlib errors, EOFError, OSError, ValueError,
# NotImplementedError (a zip method or version), RuntimeError (zipfile: an entry whose flags
# say it is encrypted) from numpy; from scipy.io also TypeError,
# IndexError, KeyError, OverflowError, struct.error, MemoryError (a damaged size) and
# UnboundLocalError (a damaged MATLAB class code).
_NPZ_FAILURES = (
    zipfile.BadZipFile,
    zlib.error,
    EOFError,
    OSError,
    ValueError,
    NotImplementedError,
    RuntimeError,
)
_MAT_FAILURES = (
    *_NPZ_FAILURES,
    TypeError,
    IndexError,
    KeyError,
    OverflowError,
    UnboundLocalError,
    struct.error,
    MemoryError,
)


class EpisodeFormatError(InputError):
    """A recorded-episode file or array set does not have the expected content."""


def check_suffix(path: Path) -> str:
    """The lower-case suffix of ``path``, checked to be one of :data:`SUFFIXES`.

    Parameters
    ----------
    path : Path
        An episode file name.

    Raises
    ------
    EpisodeFormatError
        For another suffix.
    """
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise EpisodeFormatError(
            f"unknown episode file suffix {path.suffix!r} for {str(path)!r}; "
            f"expected one of {', '.join(SUFFIXES)}"
        )
    return suffix


# ---------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class NamedArrays:
    """The arrays of an episode file under their canonical names.

    Attributes
    ----------
    arrays : dict of str to Any
        Arrays by canonical name (see the module's "Column names"); other arrays of a
        ``.npz`` or ``.mat`` file keep their names.
    renamed : dict of str to str
        Canonical name -> the file's column, for every array read under another name (by
        the mapping or ignoring case); empty when every name was the canonical one.
    """

    arrays: dict[str, Any]
    renamed: dict[str, str] = field(default_factory=dict)


def resolve_columns(
    source: str,
    found: Sequence[str],
    wanted: Sequence[str],
    columns: Mapping[str, str] | None = None,
) -> dict[str, str]:
    """The file column of each canonical name in ``wanted`` (rules of the module docstring).

    Parameters
    ----------
    source : str
        The file (for messages).
    found : sequence of str
        The column (or variable) names in the file.
    wanted : sequence of str
        Canonical names to look for; those not found are left out of the result.
    columns : mapping of str to str, optional
        Canonical name -> the file's column name.

    Returns
    -------
    dict of str to str
        Canonical name -> file column, for every name found.

    Raises
    ------
    EpisodeFormatError
        For an unknown canonical name or a non-text column name in ``columns``, a mapped
        column not in the file, two canonical names mapped to one column, or two columns
        equal to a canonical name ignoring case; the message names ``source`` and ``found``.
    """
    columns = _checked_mapping(source, columns)
    shown = ", ".join(map(repr, found))
    taken = {}
    for canon, col in columns.items():
        if col not in found:
            near = [f for f in found if f.lower() == col.lower()]
            hint = f" (did you mean {near[0]!r}? names are matched exactly)" if near else ""
            raise EpisodeFormatError(
                f"{source}: the column {col!r} mapped to {canon!r} is not in the file{hint}; "
                f"found the columns {shown}"
            )
        taken[canon] = col
    sources = set(columns.values())
    free = [f for f in found if f not in sources]
    for canon in wanted:
        if canon in taken:
            continue
        if canon in free:
            taken[canon] = canon
            continue
        near = [f for f in free if f.lower() == canon.lower()]
        if len(near) > 1:
            raise EpisodeFormatError(
                f"{source}: the columns {', '.join(map(repr, near))} all read as {canon!r} "
                f"ignoring case; name one with columns={{{canon!r}: ...}} (--columns "
                f"{canon}=NAME); found the columns {shown}"
            )
        if near:
            taken[canon] = near[0]
    return taken


def _checked_mapping(source: str, columns: Mapping[str, str] | None) -> dict[str, str]:
    """``columns`` checked: canonical keys, text values, no column named twice."""
    if columns is None:
        return {}
    if not isinstance(columns, Mapping):
        raise EpisodeFormatError(
            f"{source}: columns must be a mapping of canonical names to the file's column "
            f"names (a dict); got {type(columns).__name__}"
        )
    unknown = [k for k in columns if k not in CANONICAL]
    if unknown:
        raise EpisodeFormatError(
            f"{source}: columns maps the unknown name(s) {unknown}; the canonical names are "
            f"{', '.join(CANONICAL)}"
        )
    bad = [k for k, v in columns.items() if not isinstance(v, str) or not v.strip()]
    if bad:
        raise EpisodeFormatError(
            f"{source}: columns must map each name to a non-empty column name; got "
            f"{ {k: columns[k] for k in bad} }"
        )
    twice = {v: [k for k in columns if columns[k] == v] for v in columns.values()}
    twice = {v: ks for v, ks in twice.items() if len(ks) > 1}
    if twice:
        col, names = next(iter(twice.items()))
        raise EpisodeFormatError(
            f"{source}: columns maps {' and '.join(map(repr, names))} to the one column "
            f"{col!r}; each column can be one signal only"
        )
    return {k: v.strip() for k, v in columns.items()}


def read_named_arrays(
    path: str | Path,
    required: Sequence[str],
    optional: Sequence[str] = (),
    *,
    columns: Mapping[str, str] | None = None,
) -> NamedArrays:
    """The arrays stored in the episode file ``path``, by canonical name, and how they were found.

    Parameters
    ----------
    path : str or Path
        A ``.npz``, ``.mat`` or ``.csv`` file (module docstring).
    required : sequence of str
        The canonical names a ``.csv`` file must have (``t``, the signals); for ``.npz`` and
        ``.mat`` the caller checks what is missing (:meth:`Episode.from_arrays
        <identification.episode.Episode.from_arrays>`, which knows what can be derived).
    optional : sequence of str
        Canonical names a ``.csv`` file may have (``e``, ``n``); other columns are ignored.
    columns : mapping of str to str, optional
        Canonical name -> the file's column name (module docstring, "Column names").

    Returns
    -------
    NamedArrays

    Raises
    ------
    FileNotFoundError
        If there is no file at ``path``.
    EpisodeFormatError
        For an unknown suffix, a file that cannot be read as its suffix says, or a column
        mapping that does not fit the file; the message names ``path`` and what was expected.
    """
    path = Path(path)
    suffix = check_suffix(path)
    if not path.is_file():
        raise FileNotFoundError(f"no episode file at {str(path)!r}")
    if suffix == ".csv":
        if columns and "dt" in columns:
            raise EpisodeFormatError(
                f"{path}: columns maps 'dt', but a CSV file has no dt: it follows from t"
            )
        return _read_csv(path, required, optional, columns)
    if path.stat().st_size == 0:
        raise EpisodeFormatError(f"{path} is empty (0 bytes); expected a {suffix} episode file")
    with open(path, "rb") as fh:
        head = fh.read(1024)
    raw = _read_npz(path, head) if suffix == ".npz" else _read_mat(path, head)
    where = resolve_columns(str(path), list(raw), CANONICAL, columns)
    used = set(where.values())
    arrays = {k: v for k, v in raw.items() if k not in used and k not in where}
    arrays.update({canon: raw[col] for canon, col in where.items()})
    return NamedArrays(arrays, {c: f for c, f in where.items() if c != f})


def read_arrays(
    path: str | Path,
    required: Sequence[str],
    optional: Sequence[str] = (),
    *,
    columns: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """The arrays stored in the episode file ``path``, by canonical name.

    As :func:`read_named_arrays` (same parameters and errors), without the renaming record.

    Returns
    -------
    dict of str to Any
        Arrays by name as stored (a ``.csv`` gives one float column per name); the meaning
        is checked by :meth:`~identification.episode.Episode.from_arrays`.
    """
    return read_named_arrays(path, required, optional, columns=columns).arrays


def _looks_like(head: bytes) -> str:
    """What a file whose first bytes are ``head`` seems to be ('' when nothing is known)."""
    if head.startswith(_NPY_MAGIC):
        return "a single .npy array (numpy.save)"
    if head.startswith(_ZIP_MAGIC):
        return "a zip archive"
    if head.startswith(b"MATLAB 7.3") or head.startswith(_HDF5_MAGIC):
        return "an HDF5 file (MATLAB v7.3)"
    if head.startswith(b"MATLAB"):
        return "a MATLAB .mat file"
    text = head.decode("utf-8", errors="replace")[:-1]  # the last character may be cut
    if b"\x00" not in head and all(c.isprintable() or c in "\r\n\t" for c in text):
        return "text (a CSV file renamed?)" if "," in text else "text"
    return ""


def _not_a(path: Path, head: bytes, what: str) -> EpisodeFormatError:
    seems = _looks_like(head)
    return EpisodeFormatError(
        f"{path} is not {what}" + (f"; it looks like {seems}" if seems else "")
    )


def _read_npz(path: Path, head: bytes) -> dict[str, Any]:
    if head.startswith(_NPY_MAGIC):
        raise EpisodeFormatError(
            f"{path} is a single .npy array (numpy.save), not a .npz archive of named arrays; "
            "expected numpy.savez(FILE, t=..., ft=..., fd=..., e=..., u=..., x=...)"
        )
    if not head.startswith(_ZIP_MAGIC):
        raise _not_a(path, head, "a .npz archive (numpy.savez writes a zip archive)")
    data: dict[str, Any] = {}
    key_name = ""
    try:
        with np.load(path, allow_pickle=False) as npz:
            for key in npz.files:
                key_name = key
                data[key] = npz[key]
    except _NPZ_FAILURES as exc:
        if isinstance(exc, ValueError) and "allow_pickle" in str(exc):
            raise EpisodeFormatError(
                f"{path}: the array {key_name!r} holds Python objects, which are not unpickled "
                "(for safety); expected numeric arrays"
            ) from exc
        raise EpisodeFormatError(
            f"{path} is not a complete .npz archive (truncated or corrupt: {exc}); "
            "write the file again"
        ) from exc
    return data


def _read_mat(path: Path, head: bytes) -> dict[str, Any]:
    import scipy.io
    from scipy.io.matlab import MatReadError

    if head.startswith(b"MATLAB 7.3") or head.startswith(_HDF5_MAGIC):
        raise EpisodeFormatError(
            f"{path} is a MATLAB v7.3 (HDF5) file, which scipy.io cannot read; save it with "
            "save(FILE, ..., '-v7')"
        )
    try:
        if len(head) >= 128 and 0 not in head[:4] and head[126:128] in (b"IM", b"MI"):
            _check_mat5_types(path, "<" if head[126:128] == b"IM" else ">")
        raw = scipy.io.loadmat(path, squeeze_me=True)
    except EpisodeFormatError:
        raise
    except (MatReadError, *_MAT_FAILURES) as exc:
        seems = _looks_like(head)
        hint = f"; it looks like {seems}" if seems and seems != "a MATLAB .mat file" else ""
        raise EpisodeFormatError(
            f"{path} is not a readable MATLAB .mat file (v4 to v7): truncated or corrupt "
            f"({type(exc).__name__}: {exc}){hint}"
        ) from exc
    return {k: v for k, v in raw.items() if not k.startswith("__")}


# scipy.io's MAT-5 reader looks up the numpy type of every numeric or text element in a C
# table by the element's data-type code, without a range check: a damaged code crashes the
# interpreter (a segmentation fault, not an exception; scipy pull request 25349, not merged in
# scipy 1.17). _check_mat5_types follows the reader's path through the file (the elements it
# reads, in its order, also past the end of a damaged matrix) and refuses such a code first.
_MAT5_TYPES = frozenset({1, 2, 3, 4, 5, 6, 7, 9, 12, 13, 16, 17, 18})  # miINT8 ... miUTF32
_MI_MATRIX, _MI_COMPRESSED = 14, 15


class _Exhausted(Exception):
    """The data end where scipy.io would raise on reading on (nothing can crash there)."""


def _check_mat5_types(path: Path, order: str) -> None:
    """Refuse a MAT-5 file in which scipy.io would read an element of unknown type (above)."""
    # Long function: one walker per element kind of the reader, sharing the cursor.
    with open(path, "rb") as fh:
        whole = fh.read()
    buf = whole

    def u32s(pos: int, n: int) -> tuple[int, ...]:
        if pos + 4 * n > len(buf):
            raise _Exhausted
        return struct.unpack_from(f"{order}{n}I", buf, pos)

    def element(pos: int, numeric: bool = False) -> tuple[int, int, int, int]:
        """``(code, data position, byte count, position after)`` of the element at ``pos``."""
        (first,) = u32s(pos, 1)
        if first >> 16:  # a small data element: count and code in 4 bytes, data in 4
            if first >> 16 > 4:
                raise _Exhausted  # scipy raises 'Error in SDE format data'
            code, at, count, after = first & 0xFFFF, pos + 4, first >> 16, pos + 8
        else:
            code, count = u32s(pos, 2)
            at, after = pos + 8, pos + 8 + count + (-count % 8)
        if numeric and code not in _MAT5_TYPES:
            raise EpisodeFormatError(
                f"{path} is a corrupt MATLAB .mat file: the element at byte {pos} has the "
                f"unknown data type code {code}"
            )
        if at + count > len(buf):
            raise _Exhausted
        return code, at, count, after

    def ints(pos: int) -> tuple[list[int], int]:
        _, at, count, after = element(pos)
        return list(struct.unpack_from(f"{order}{count // 4}i", buf, at)), after

    def matrix(pos: int, depth: int) -> int:
        """A nested matrix (scipy's read_mi_matrix); returns the position after it."""
        code, count = u32s(pos, 2)
        if code != _MI_MATRIX:
            raise _Exhausted  # scipy raises 'Expecting matrix here'
        return pos + 8 if count == 0 else contents(pos + 8, depth)

    def contents(pos: int, depth: int) -> int:
        """The header and data of the matrix whose flags element starts at ``pos``."""
        if depth > 64:
            raise EpisodeFormatError(f"{path}: MATLAB arrays nested over 64 deep")
        flags, _ = u32s(pos + 8, 2)
        mclass, is_complex, pos = flags & 0xFF, flags >> 11 & 1, pos + 16
        if mclass == 17:  # opaque: a name, a type system, a class name, a matrix
            for _ in range(3):
                pos = element(pos)[3]
            return matrix(pos, depth + 1)
        dims, pos = ints(pos)
        pos = element(pos)[3]  # the name
        size = 1
        for d in dims:
            size *= d if d >= 0 else len(buf)  # scipy's size_t wraps a negative product
        if 6 <= mclass <= 15 or mclass == 4:  # numeric (real, imaginary) or text
            for _ in range(1 + is_complex if mclass != 4 else 1):
                pos = element(pos, numeric=True)[3]
        elif mclass == 5:  # sparse: row indices, column pointers, values (real, imaginary)
            for _ in range(3 + is_complex):
                pos = element(pos, numeric=True)[3]
        elif mclass in (1, 2, 3, 16):  # cell, struct, object, function handle
            fields = 1
            if mclass == 3:
                pos = element(pos)[3]  # the class name
            if mclass in (2, 3):
                lengths, pos = ints(pos)
                _, _, count, pos = element(pos)  # the field names, `length` bytes each
                if len(lengths) != 1 or lengths[0] <= 0:
                    raise _Exhausted  # scipy raises (one length expected) or divides by it
                fields = count // lengths[0]
            for _ in range(min(size * max(fields, 0), len(buf)) if mclass != 16 else 1):
                pos = matrix(pos, depth + 1)
        return pos

    pos = 128
    try:
        while pos + 8 <= len(whole):
            buf = whole
            code, count = u32s(pos, 2)
            if count == 0 or code not in (_MI_MATRIX, _MI_COMPRESSED):
                return  # scipy raises on this element
            if code == _MI_COMPRESSED:
                buf = zlib.decompress(whole[pos + 8 : pos + 8 + count])
                matrix(0, 0)
            else:
                contents(pos + 8, 0)
            pos += 8 + count
    except _Exhausted:
        return


def _csv_lines(path: Path) -> str:
    """The text of ``path`` without a byte-order mark; refuses bytes that are not UTF-8."""
    raw = path.read_bytes()
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise EpisodeFormatError(
            f"{path} is not UTF-8 text (byte 0x{raw[exc.start]:02x} on line {line}); "
            "expected a CSV text file"
        ) from exc


def _check_header(path: Path, line: int, header: list[str], expected: str) -> None:
    """Refuse a header with another delimiter, unnamed or duplicate columns."""
    where = f"the header (line {line})"
    if len(header) == 1:
        for char, name in _OTHER_DELIMITERS.items():
            if char in header[0]:
                raise EpisodeFormatError(
                    f"{path}: the fields of {where} are separated by {name}; the delimiter "
                    f"must be ',' (header {expected})"
                )
        if len(header[0].split()) > 1:
            raise EpisodeFormatError(
                f"{path}: the fields of {where} are separated by spaces; the delimiter must "
                f"be ',' (header {expected})"
            )
    unnamed = [i + 1 for i, name in enumerate(header) if not name]
    if unnamed:
        raise EpisodeFormatError(
            f"{path}: field(s) {unnamed} of {where} have no name (a trailing ','?); expected "
            f"the column names {expected}"
        )
    twice = {name: n for name, n in Counter(header).items() if n > 1}
    if twice:
        which = ", ".join(f"{name!r} ({n} times)" for name, n in twice.items())
        raise EpisodeFormatError(
            f"{path}: {where} names the column(s) {which}; each column must appear once"
        )


def _check_missing(
    path: Path,
    line: int,
    header: list[str],
    missing: list[str],
    expected: str,
    comment: tuple[int, list[str]] | None,
) -> None:
    """Refuse a header without the ``missing`` columns, with the likeliest reason.

    ``comment`` is the last comment line before the header (its number and fields without
    the ``#``), for the hint that the header was written as a comment.
    """
    if not missing:
        return
    hint = "; map other names with columns={'ft': 'NAME', ...} (--columns ft=NAME,...)"
    if _all_numbers(header):
        hint = "; the file needs a header line before the numbers"
        if comment and all(c in [h.strip() for h in comment[1]] for c in missing):
            hint = f"; line {comment[0]} holds the header as a comment: remove its '#'"
    raise EpisodeFormatError(
        f"{path} lacks the column(s) {missing}; expected header {expected}, found "
        f"{','.join(header)} on line {line}{hint}"
    )


def _read_csv(
    path: Path,
    required: Sequence[str],
    optional: Sequence[str],
    columns: Mapping[str, str] | None,
) -> NamedArrays:
    # One pass over the rows that names the line and column of the first bad cell.
    expected = ",".join(required) + "".join(f"[,{c}]" for c in optional)
    text = _csv_lines(path)
    reader = csv.reader(io.StringIO(text, newline=""))
    header: list[str] | None = None
    header_line = 0
    used: list[tuple[int, str]] = []  # (field index, canonical name)
    renamed: dict[str, str] = {}
    rows: list[list[float]] = []
    comment: tuple[int, list[str]] | None = None  # the last comment line before the header
    try:
        for row in reader:
            if not row or not "".join(row).strip():
                continue
            if row[0].lstrip().startswith("#"):
                comment = (reader.line_num, [row[0].lstrip()[1:], *row[1:]])
                continue
            line = reader.line_num
            if header is None:
                header = [h.strip() for h in row]
                _check_header(path, line, header, expected)
                where = resolve_columns(str(path), header, (*required, *optional), columns)
                missing = [c for c in required if c not in where]
                _check_missing(path, line, header, missing, expected, comment)
                used = [(header.index(col), canon) for canon, col in where.items()]
                renamed = {c: f for c, f in where.items() if c != f}
                header_line = line
            elif len(row) != len(header):
                cut = " (the file ends mid-row: truncated?)" if _is_last(text, reader) else ""
                raise EpisodeFormatError(
                    f"{path}: line {line} has {len(row)} field(s); expected {len(header)} as in "
                    f"the header on line {header_line}{cut}"
                )
            else:
                rows.append(_numbers(path, line, row, used, header))
    except csv.Error as exc:
        raise EpisodeFormatError(f"{path}: line {reader.line_num} is not CSV ({exc})") from exc
    if header is None:
        raise EpisodeFormatError(f"{path} is empty; expected a header {expected}")
    if not rows:
        raise EpisodeFormatError(
            f"{path} has a header (line {header_line}) but no data rows; expected one row per "
            "sample"
        )
    data = np.array(rows, dtype=float).reshape(len(rows), len(used))
    return NamedArrays({name: data[:, j] for j, (_, name) in enumerate(used)}, renamed)


def _all_numbers(cells: list[str]) -> bool:
    try:
        [float(c) for c in cells]
    except ValueError:
        return False
    return True


def _is_last(text: str, reader: Any) -> bool:
    """Whether the row just read is the last non-blank line of ``text``."""
    return not "".join(text.splitlines()[reader.line_num :]).strip()


def _numbers(
    path: Path, line: int, row: list[str], used: list[tuple[int, str]], header: list[str]
) -> list[float]:
    try:
        return [float(row[i]) for i, _ in used]
    except ValueError:
        for i, _ in used:
            try:
                float(row[i])
            except ValueError:
                what = f"{row[i][:40]!r} is not a number" if row[i].strip() else "is empty"
                raise EpisodeFormatError(
                    f"{path}: line {line}, column {header[i]!r} {what}; expected a number"
                ) from None
        raise  # not reached: some cell failed above


# ---------------------------------------------------------------------------- writing
def write_arrays(path: str | Path, arrays: Mapping[str, Any]) -> Path:
    """Write ``arrays`` to ``path`` atomically, in the format of its suffix.

    The file is written under a temporary name and renamed, so an interrupted write never
    leaves a truncated file under ``path``; errors name ``path``, never the temporary name.

    Parameters
    ----------
    path : str or Path
        Destination; its directory must exist.
    arrays : mapping of str to array_like
        For ``.npz`` and ``.mat``, the arrays by name; for ``.csv``, the columns in order,
        each of shape ``(samples,)``.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`, holding the arrays.

    Raises
    ------
    EpisodeFormatError
        For an unknown suffix, or a ``path`` that is a directory.
    FileNotFoundError
        If the directory does not exist.
    OSError
        If the file cannot be written (permission, disk full): the same type, naming ``path``.
    """
    path = Path(path)
    suffix = check_suffix(path)
    if path.is_dir():
        raise EpisodeFormatError(
            f"cannot save the episode as {str(path)!r}: it is a directory; expected a file name"
        )
    if not path.parent.exists():
        raise FileNotFoundError(f"directory {str(path.parent)!r} does not exist")
    try:
        with atomic_path(path) as tmp:
            if suffix == ".csv":
                with open(tmp, "w", newline="") as fh:
                    fh.write(",".join(arrays) + "\n")
                    np.savetxt(
                        fh, np.column_stack(list(arrays.values())), delimiter=",", fmt="%.17g"
                    )
            elif suffix == ".npz":
                with open(tmp, "wb") as fh:
                    np.savez(fh, **arrays)  # noisy floats do not compress
            else:
                import scipy.io

                scipy.io.savemat(tmp, dict(arrays), do_compression=True)
    except OSError as exc:
        if exc.errno is None:
            raise
        raise type(exc)(
            exc.errno, f"cannot write the episode file: {exc.strerror}", str(path)
        ) from exc
    return path
