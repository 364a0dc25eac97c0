"""Property-based tests: whatever a file or an array holds, an episode or a project error.

The property is true by construction of the contract (:mod:`identification.errors`): a user
can hand :meth:`Episode.load` any bytes and :meth:`Episode.from_arrays` any values; what comes
back is a valid :class:`Episode` or an :class:`~identification.errors.MlidError` with a
message, never another exception type (which the CLI would show as a traceback). Complex
values must never be cut to their real part silently, so ``ComplexWarning`` is an error here.
"""

from __future__ import annotations

import io
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from identification import Episode, Multisine
from identification.errors import MlidError

SIGNAL_NAMES = ("ft", "fd", "e", "u", "x")
# 100 examples each keep the file near 10 s; a failure hypothesis finds is shrunk and replayed.
# No example database: the tree stays clean; hypothesis prints the falsifying example.
FAST = settings(
    max_examples=100,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


@pytest.fixture(scope="module")
def folder() -> Iterator[Path]:
    with tempfile.TemporaryDirectory() as d:
        yield Path(d)


@pytest.fixture(scope="module")
def valid_files(folder: Path) -> list[tuple[str, bytes]]:
    """One small two-run episode in each format a user's tools write: ``.npz`` plain and
    compressed, ``.mat`` compressed (Episode.save) and plain, with a struct, a cell, text, a
    sparse and a complex variable beside the signals, and a one-run ``.csv``."""
    import scipy.io
    import scipy.sparse

    rng = np.random.default_rng(0)
    ep = Episode(
        t=0.01 * np.arange(16),
        dt=0.01,
        target=Multisine([1, 3], [0.1, 0.2], period=0.16),
        metadata={"pilot": "p"},
        **{k: rng.standard_normal((2, 16)) for k in SIGNAL_NAMES},
    )
    arrays = ep._to_arrays()
    rich = arrays | {
        "s": {"a": np.arange(3), "b": "text"},
        "c": np.array([np.ones(2), "x"], dtype=object),
        "z": np.array([1 + 2j, 3j]),
        "sp": scipy.sparse.csc_matrix(np.eye(3)),
    }
    out = [(s, ep.save(folder / f"valid{s}").read_bytes()) for s in (".npz", ".mat")]
    out.append((".csv", ep.run(0).save(folder / "valid.csv").read_bytes()))
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    out.append((".npz", buf.getvalue()))
    for data in (arrays, rich):
        buf = io.BytesIO()
        scipy.io.savemat(buf, data)
        out.append((".mat", buf.getvalue()))
    return out


def _load_or_refuse(path: Path) -> None:
    """Load ``path``: an Episode or an MlidError pass; anything else fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", np.exceptions.ComplexWarning)
        try:
            ep = Episode.load(path)
        except MlidError as exc:
            assert str(path) in str(exc), f"the message does not name the file: {exc}"
            assert "\n" not in str(exc)
            return
    assert isinstance(ep, Episode) and ep.n_samples >= 2


@FAST
@given(content=st.binary(max_size=3000), suffix=st.sampled_from([".npz", ".csv", ".mat"]))
def test_arbitrary_bytes_load_or_refuse(folder: Path, content: bytes, suffix: str) -> None:
    path = folder / f"any{suffix}"
    path.write_bytes(content)
    _load_or_refuse(path)


@FAST
@given(
    which=st.integers(0, 5),
    cut=st.floats(0.0, 1.0),
    flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), max_size=3),
)
def test_damaged_valid_files_load_or_refuse(
    folder: Path,
    valid_files: list[tuple[str, bytes]],
    which: int,
    cut: float,
    flips: list[tuple[float, int]],
) -> None:
    # A real file cut at any point and with a few bytes changed: the damage a disk, a download
    # or an editor does. (An uncompressed .mat with a damaged type code once crashed scipy.io.)
    suffix, good = valid_files[which]
    data = bytearray(good[: max(1, int(cut * len(good)))] if cut < 0.5 else good)
    for where, mask in flips:
        data[min(int(where * len(data)), len(data) - 1)] ^= mask
    path = folder / f"damaged{suffix}"
    path.write_bytes(bytes(data))
    _load_or_refuse(path)


# ------------------------------------------------------------------- arrays of any kind
_shapes = hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=6)
_dtypes = st.one_of(
    hnp.integer_dtypes(),
    hnp.unsigned_integer_dtypes(),
    hnp.floating_dtypes(),
    hnp.complex_number_dtypes(),
    hnp.boolean_dtypes(),
    hnp.unicode_string_dtypes(max_len=3),
    hnp.byte_string_dtypes(max_len=3),
    hnp.datetime64_dtypes(),
    hnp.timedelta64_dtypes(),
)
_odd_values = st.one_of(
    hnp.arrays(_dtypes, _shapes),
    st.none(),
    st.booleans(),
    st.integers(),  # arbitrarily large: overflows a float
    st.floats(),  # NaN and infinities included
    st.complex_numbers(),
    st.text(max_size=4),
    st.lists(st.one_of(st.floats(), st.integers(), st.none(), st.text(max_size=2)), max_size=6),
    st.lists(st.lists(st.floats(-1e3, 1e3), max_size=4), max_size=4),  # ragged
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
    hnp.arrays(np.dtype(object), st.integers(0, 4), elements=st.one_of(st.none(), st.integers())),
)


@st.composite
def _array_sets(draw: Any) -> tuple[dict[str, Any], int]:
    """Mostly valid signals of one shape, some entries replaced by odd values; the samples."""
    runs = draw(st.sampled_from([None, 1, 3]))
    samples = draw(st.integers(1, 12))
    shape = (samples,) if runs is None else (runs, samples)
    dt = draw(st.sampled_from([0.01, 0.02]))
    data: dict[str, Any] = {
        k: draw(hnp.arrays(np.float64, shape, elements=st.floats(-10, 10))) for k in SIGNAL_NAMES
    }
    timing = draw(st.sampled_from(["t", "dt", "both", "none"]))
    if timing in ("t", "both"):
        data["t"] = dt * np.arange(samples)
    if timing in ("dt", "both"):
        data["dt"] = dt
    for key in draw(st.lists(st.sampled_from([*SIGNAL_NAMES, "t", "dt", "n"]), max_size=3)):
        data[key] = draw(_odd_values)
    return data, samples


@pytest.mark.filterwarnings("ignore::identification.checks.SignalWarning")  # random angles
@FAST
@given(drawn=_array_sets())
def test_from_arrays_builds_or_refuses(drawn: tuple[dict[str, Any], int]) -> None:
    data, _ = drawn
    with warnings.catch_warnings():
        warnings.simplefilter("error", np.exceptions.ComplexWarning)
        try:
            ep = Episode.from_arrays(data, source="user arrays")
        except MlidError as exc:
            assert str(exc).startswith("user arrays"), str(exc)
            return
    # What was accepted is real, finite and of one shape (the Episode's invariants).
    assert ep.u.dtype == np.float64 and np.isfinite(ep.u).all()
    assert ep.u.shape[-1] == ep.t.size and ep.dt > 0


@FAST
@given(drawn=_array_sets(), dt=st.one_of(_odd_values, st.just(0.01)))
def test_constructor_builds_or_refuses(drawn: tuple[dict[str, Any], int], dt: Any) -> None:
    data, samples = drawn
    signals = {k: data[k] for k in SIGNAL_NAMES}
    t = data.get("t", 0.01 * np.arange(samples))
    with warnings.catch_warnings():
        warnings.simplefilter("error", np.exceptions.ComplexWarning)
        try:
            ep = Episode(t=t, dt=dt, n=data.get("n"), **signals)
        except MlidError:
            return
    assert ep.u.dtype == np.float64 and np.isfinite(ep.u).all()


def test_a_signal_with_no_runs_is_refused_naming_the_source() -> None:
    """The case hypothesis found in CI: ``ft`` of shape (0, 2) crashed in a reduction."""
    data = {name: np.zeros(2) for name in SIGNAL_NAMES}
    data["ft"] = np.zeros((0, 2), dtype=np.int8)
    data["t"] = np.array([0.0, 0.01])
    with pytest.raises(MlidError, match=r"^user arrays: .*signal 'ft' has no runs"):
        Episode.from_arrays(data, source="user arrays")
