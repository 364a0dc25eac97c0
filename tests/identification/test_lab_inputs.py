"""Inputs as labs have them: each case of a lab's files, good and bad.

The files are written here the way a lab's tools write them (numpy with 1-D forcing
functions shared by every run, MATLAB with runs as columns, CSV exports with their own
column names, upper case, no ``e``), from a known episode; what must read is compared with
that episode's arrays, what cannot is refused with a message naming the file and what was
found. Rows refer to the bad-inputs inventory ("CLI identify with user files").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.io
from numpy.testing import assert_allclose, assert_array_equal

from identification import Episode, EpisodeFormatError
from identification.episode_io import read_arrays, read_named_arrays
from identification.window import select_window
from mlid.cli.common import CliError, parse_columns

RUNS, SAMPLES, DT = 3, 240, 1 / 60


def _lab() -> dict[str, np.ndarray]:
    """Shared forcing functions (samples,), responses (runs, samples), t [s]."""
    rng = np.random.default_rng(7)
    t = DT * np.arange(SAMPLES)
    ft = np.sin(2 * np.pi * 0.5 * t) + 0.3 * np.sin(2 * np.pi * 1.5 * t)
    fd = 0.2 * np.sin(2 * np.pi * 1.0 * t)
    x = 0.8 * ft + 0.05 * rng.standard_normal((RUNS, SAMPLES))
    u = rng.standard_normal((RUNS, SAMPLES))
    return {"t": t, "ft": ft, "fd": fd, "e": ft - x, "u": u, "x": x}


def _same(ep: Episode, lab: dict[str, np.ndarray]) -> None:
    assert (ep.n_runs, ep.n_samples) == (RUNS, SAMPLES)
    for name in ("ft", "fd"):  # shared: every run holds the one recording
        assert_array_equal(getattr(ep, name), np.broadcast_to(lab[name], (RUNS, SAMPLES)))
    for name in ("e", "u", "x"):
        assert_array_equal(getattr(ep, name), lab[name])


# ---------------------------------------------------------------- 1. shared forcing functions
def test_npz_with_shared_1d_forcing_is_broadcast(tmp_path: Path) -> None:
    # identify row 19: was 'signals must all have the same shape'.
    lab = _lab()
    np.savez(tmp_path / "lab.npz", **lab)
    _same(Episode.load(tmp_path / "lab.npz"), lab)


def test_episode_with_shared_1d_forcing_is_broadcast() -> None:
    lab = _lab()
    ep = Episode(dt=DT, **lab)
    _same(ep, lab)
    assert ep.forcing_mismatch() == {}  # the same forcing in every run, by construction
    assert not ep.ft.flags.writeable  # a read-only view, as every signal


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"ft": np.zeros(SAMPLES - 1)}, r"'ft' has shape \(239,\), but e, u, x have \(3, 240\)"),
        ({"fd": np.zeros((2, SAMPLES))}, r"'fd' has shape \(2, 240\).*or \(240,\) shared"),
        ({"e": np.zeros(SAMPLES)}, r"same shape"),  # a response is per run, never shared
    ],
)
def test_shared_forcing_of_another_length_is_refused(change: dict, match: str) -> None:
    with pytest.raises(EpisodeFormatError, match=match):
        Episode(dt=DT, **{**_lab(), **change})


def test_npz_shared_forcing_of_another_length_names_the_file(tmp_path: Path) -> None:
    np.savez(tmp_path / "short.npz", **{**_lab(), "fd": np.zeros(SAMPLES - 5)})
    with pytest.raises(EpisodeFormatError, match=r"short\.npz: signals must all have the same"):
        Episode.load(tmp_path / "short.npz")


# ---------------------------------------------------------------- 2. MATLAB (samples, runs)
def test_mat_with_runs_as_columns_is_transposed_and_said(tmp_path: Path) -> None:
    # identify row 18: t (240 samples) tells that (240, 3) is (samples, runs).
    lab = _lab()
    scipy.io.savemat(
        tmp_path / "lab.mat", {k: v.T if v.ndim == 2 else v[:, None] for k, v in lab.items()}
    )
    ep = Episode.load(tmp_path / "lab.mat")
    _same(ep, lab)
    assert ep.metadata["transposed"] == (
        "signals stored as (samples, runs) (240, 3), read as (runs, samples)"
    )


def test_mat_square_is_refused_unless_the_layout_is_given(tmp_path: Path) -> None:
    # As many runs as samples: rows could be either; refused, and read with layout=.
    sig = np.random.default_rng(0).standard_normal((8, 8))
    data = {k: sig * (i + 1) for i, k in enumerate(("ft", "fd", "e", "u", "x"))}
    scipy.io.savemat(tmp_path / "sq.mat", {**data, "t": DT * np.arange(8)})
    with pytest.raises(
        EpisodeFormatError, match=r"sq\.mat: signals have shape \(8, 8\) .* rows could be runs"
    ):
        Episode.load(tmp_path / "sq.mat")
    ep = Episode.load(tmp_path / "sq.mat", layout="samples-runs")
    assert_array_equal(ep.u, data["u"].T)
    assert_array_equal(Episode.load(tmp_path / "sq.mat", layout="runs-samples").u, data["u"])


def test_square_set_written_by_save_reads_back(tmp_path: Path) -> None:
    # Episode.save states its layout, so its own square sets are not ambiguous.
    sig = {k: np.random.default_rng(1).standard_normal((8, 8)) for k in ("ft", "fd", "e", "u", "x")}
    ep = Episode(t=DT * np.arange(8), dt=DT, **sig)
    for suffix in (".npz", ".mat"):
        assert_array_equal(Episode.load(ep.save(tmp_path / f"sq{suffix}")).u, sig["u"])


def test_bad_layout_is_refused() -> None:
    with pytest.raises(EpisodeFormatError, match=r"layout must be one of auto, runs-samples"):
        Episode.from_arrays(_lab(), layout="columns")


# ---------------------------------------------------------------- 3. column mapping
_MAP = {"t": "time", "ft": "ref", "fd": "dis", "e": "err", "u": "inp", "x": "y"}


def _one_run() -> dict[str, np.ndarray]:
    lab = _lab()
    return {k: v if v.ndim == 1 else v[0] for k, v in lab.items()}


def _write_lab(path: Path, names: dict[str, str], data: dict[str, np.ndarray]) -> Path:
    renamed = {names.get(k, k): v for k, v in data.items()}
    if path.suffix == ".csv":
        header = ",".join(renamed)
        np.savetxt(
            path,
            np.column_stack(list(renamed.values())),
            delimiter=",",
            header=header,
            comments="",
            fmt="%.17g",
        )
    elif path.suffix == ".npz":
        np.savez(path, **renamed)
    else:
        scipy.io.savemat(path, renamed)
    return path


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".mat"])
def test_column_mapping_in_every_format(tmp_path: Path, suffix: str) -> None:
    data = _one_run()
    path = _write_lab(tmp_path / f"lab{suffix}", _MAP, data)
    ep = Episode.load(path, columns=_MAP)
    for name in ("t", "ft", "fd", "e", "u", "x"):
        assert_array_equal(getattr(ep, name), data[name])
    assert ep.metadata["columns"] == _MAP
    # Unmapped, the file lacks the signals, and the message says how to map them.
    with pytest.raises(EpisodeFormatError, match=r"lacks the (column|signal)\(s\)"):
        Episode.load(path)


def test_mapping_beats_a_column_of_the_canonical_name(tmp_path: Path) -> None:
    # x mapped to 'y': the file's own 'x' column (another quantity) is ignored.
    data = _one_run()
    path = _write_lab(tmp_path / "both.csv", {}, {**data, "y": 2 * data["x"]})
    ep = Episode.load(path, columns={"x": "y"})
    assert_array_equal(ep.x, 2 * data["x"])


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".mat"])
@pytest.mark.parametrize(
    ("columns", "match"),
    [
        ({"pitch": "ref"}, r"columns maps the unknown name\(s\) \['pitch'\]; the canonical names"),
        (
            {"ft": "reference"},
            r"the column 'reference' mapped to 'ft' is not in the file; found "
            r"the columns .*'ref'",
        ),
        ({"ft": "ref", "fd": "ref"}, r"columns maps 'ft' and 'fd' to the one column 'ref'"),
        (
            {"ft": "REF"},
            r"the column 'REF' mapped to 'ft' is not in the file \(did you mean 'ref'\? names are "
            r"matched exactly\)",
        ),
        ({"ft": ""}, r"columns must map each name to a non-empty column name"),
    ],
)
def test_bad_column_mappings_name_file_and_columns(
    tmp_path: Path, suffix: str, columns: dict, match: str
) -> None:
    path = _write_lab(tmp_path / f"lab{suffix}", _MAP, _one_run())
    with pytest.raises(EpisodeFormatError, match=rf"lab\{suffix}: {match}"):
        Episode.load(path, columns={**_MAP, **columns} if "pitch" not in columns else columns)


def test_csv_cannot_map_dt(tmp_path: Path) -> None:
    path = _write_lab(tmp_path / "lab.csv", {}, _one_run())
    with pytest.raises(EpisodeFormatError, match=r"a CSV file has no dt: it follows from t"):
        Episode.load(path, columns={"dt": "step"})


def test_read_arrays_takes_the_mapping(tmp_path: Path) -> None:
    data = _one_run()
    path = _write_lab(tmp_path / "lab.npz", _MAP, data)
    arrays = read_arrays(path, ("t", "ft"), columns=_MAP)
    assert set(arrays) == set(_MAP) and "ref" not in arrays
    assert_array_equal(arrays["ft"], data["ft"])
    assert read_named_arrays(path, (), columns={"u": "inp"}).renamed == {"u": "inp"}


# upper-case names (identify row 3): read when one column matches ignoring case
@pytest.mark.parametrize("suffix", [".csv", ".npz", ".mat"])
def test_upper_case_names_are_read(tmp_path: Path, suffix: str) -> None:
    data = _one_run()
    upper = {k: k.upper() for k in data}
    ep = Episode.load(_write_lab(tmp_path / f"up{suffix}", upper, data))
    assert_array_equal(ep.u, data["u"])
    assert ep.metadata["columns"] == upper


def test_two_columns_equal_ignoring_case_are_refused(tmp_path: Path) -> None:
    data = _one_run()
    path = _write_lab(tmp_path / "two.csv", {"u": "U"}, {**data, "Ft": data["ft"]})
    text = path.read_text().replace("ft,", "FT,", 1)
    path.write_text(text)
    with pytest.raises(
        EpisodeFormatError,
        match=r"two\.csv: the columns 'FT', 'Ft' all read as 'ft' ignoring case; name one with "
        r"columns=\{'ft': \.\.\.\} \(--columns ft=NAME\)",
    ):
        Episode.load(path)
    assert_array_equal(Episode.load(path, columns={"ft": "Ft"}).ft, data["ft"])


def test_exact_name_wins_over_another_case(tmp_path: Path) -> None:
    data = _one_run()
    path = _write_lab(tmp_path / "exact.csv", {}, {**data, "U": 3 * data["u"]})
    assert_array_equal(Episode.load(path).u, data["u"])


def test_byte_order_mark_with_mapped_columns(tmp_path: Path) -> None:
    # identify row 5 with a lab's names: the BOM is not part of the first column's name.
    path = _write_lab(tmp_path / "excel.csv", _MAP, _one_run())
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert_array_equal(Episode.load(path, columns=_MAP).t, _one_run()["t"])


def test_duplicate_column_names_the_duplicate(tmp_path: Path) -> None:
    # identify row 6: refused, naming it, whether it is mapped or not.
    path = _write_lab(tmp_path / "dup.csv", _MAP, _one_run())
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0] + ",inp"] + [line + ",1" for line in lines[1:]]))
    with pytest.raises(EpisodeFormatError, match=r"names the column\(s\) 'inp' \(2 times\)"):
        Episode.load(path, columns=_MAP)


def test_semicolon_delimiter_is_named(tmp_path: Path) -> None:
    # identify row 4: not guessed (decimal commas go with it), said.
    path = _write_lab(tmp_path / "semi.csv", _MAP, _one_run())
    path.write_text(path.read_text().replace(",", ";"))
    with pytest.raises(EpisodeFormatError, match=r"separated by ';'; the delimiter must be ','"):
        Episode.load(path, columns=_MAP)


# ---------------------------------------------------------------- 4. e derived, x required
@pytest.mark.parametrize("suffix", [".csv", ".npz", ".mat"])
def test_e_is_computed_when_absent(tmp_path: Path, suffix: str) -> None:
    data = _one_run()
    no_e = {k: v for k, v in data.items() if k != "e"}
    ep = Episode.load(_write_lab(tmp_path / f"no_e{suffix}", {}, no_e))
    assert_allclose(ep.e, data["ft"] - data["x"], rtol=0, atol=0)  # the same subtraction
    assert ep.metadata["derived"] == {"e": "ft - x"}


def test_e_is_computed_from_shared_forcing() -> None:
    lab = _lab()
    ep = Episode.from_arrays({k: v for k, v in lab.items() if k != "e"} | {"e": None})
    assert_array_equal(ep.e, lab["ft"] - lab["x"])
    assert ep.metadata["derived"] == {"e": "ft - x"}


def test_e_of_mismatched_shapes_is_refused() -> None:
    lab = {k: v for k, v in _lab().items() if k != "e"}
    with pytest.raises(EpisodeFormatError, match=r"cannot be computed as ft - x: ft has shape"):
        Episode.from_arrays({**lab, "ft": np.zeros(SAMPLES - 1)})


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_x_absent_is_refused(tmp_path: Path, suffix: str) -> None:
    no_x = {k: v for k, v in _one_run().items() if k != "x"}
    path = _write_lab(tmp_path / f"no_x{suffix}", {}, no_x)
    match = (
        r"lacks the column\(s\) \['x'\]"
        if suffix == ".csv"
        else (
            r"lacks the signal\(s\) \['x'\].*x cannot be derived: that needs a model of the plant"
        )
    )
    with pytest.raises(EpisodeFormatError, match=match):
        Episode.load(path)


# ---------------------------------------------------------------- the CLI form of a mapping
def test_parse_columns() -> None:
    assert parse_columns("ft=ref,fd=dis,u=inp,x=y") == {
        "ft": "ref",
        "fd": "dis",
        "u": "inp",
        "x": "y",
    }
    assert parse_columns(" t = time ") == {"t": "time"}


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("ft", r"--columns expects NAME=COLUMN pairs separated by ','.*got 'ft'"),
        ("ft=", r"expects NAME=COLUMN pairs.*got 'ft='"),
        ("=ref", r"expects NAME=COLUMN pairs.*got '=ref'"),
        ("ft=ref,,x=y", r"expects NAME=COLUMN pairs.*got ''"),
        ("pitch=ref", r"--columns: unknown name 'pitch'; expected one of t, dt, ft"),
        ("ft=a,ft=b", r"--columns names 'ft' twice"),
        ("ft=a,fd=a", r"--columns maps 'ft' and 'fd' to the one column 'a'"),
    ],
)
def test_parse_columns_refuses_bad_syntax(text: str, match: str) -> None:
    with pytest.raises(CliError, match=match):
        parse_columns(text)


# ---------------------------------------------------------------- a lab's trial end to end
def test_lab_trial_file_to_window(tmp_path: Path) -> None:
    # identify row 22 and the lab-style trial: a 45 s trial at 60 Hz (5 s run-in, two 20 s
    # periods), written by MATLAB as columns under the lab's names, without e, forcing
    # functions once; read, then the last two periods cut (the period detected).
    fs, n = 60.0, 2700
    t = np.arange(n) / fs
    ft = sum(np.sin(2 * np.pi * k * 0.05 * t + k) / k for k in (2, 5, 9, 15))
    fd = sum(0.2 * np.sin(2 * np.pi * k * 0.05 * t + 2 * k) for k in (3, 7, 11))
    rng = np.random.default_rng(0)
    y = 0.9 * ft + 0.01 * rng.standard_normal((2, n))
    inp = rng.standard_normal((2, n))
    scipy.io.savemat(
        tmp_path / "trial.mat",
        {
            "time": t[:, None],
            "ref": np.round(ft, 4)[:, None],
            "dis": np.round(fd, 4)[:, None],
            "inp": inp.T,
            "y": y.T,
        },
    )
    ep = Episode.load(
        tmp_path / "trial.mat",
        columns={"t": "time", "ft": "ref", "fd": "dis", "u": "inp", "x": "y"},
    )
    assert ep.metadata["derived"] == {"e": "ft - x"} and "transposed" in ep.metadata
    window, info = select_window(ep)
    assert (info.start, info.period, info.periods, info.dropped) == (5.0, 20.0, 2, 300)
    assert info.source == "detected"
    assert_array_equal(window.x, y[:, 300:])


def test_time_stamps_rounded_to_milliseconds_are_read_on_their_grid(tmp_path) -> None:
    """A lab CSV whose t is written to 1 ms at 60 Hz (steps 0.016 and 0.017 s) is the uniform
    60 Hz grid (known by construction), stated in the metadata; a dropped sample (a step of
    two samples) is still refused."""
    from tests.lab_trials import lab_trials

    ep = lab_trials(1, plant="integrator", seed=1).episode
    cols = [np.round(ep.t, 3)] + [getattr(ep, s)[0] for s in ("ft", "fd", "e", "u", "x")]
    path = tmp_path / "ms.csv"
    np.savetxt(path, np.column_stack(cols), delimiter=",", header="t,ft,fd,e,u,x", comments="")
    got = Episode.load(path)
    assert got.dt == pytest.approx(1 / 60, rel=1e-12)
    np.testing.assert_allclose(got.t, ep.t, atol=1e-12)
    assert got.metadata["t_regularised"]["max_deviation_s"] <= 0.5e-3 + 1e-12
    gap = np.delete(np.column_stack(cols), 1000, axis=0)
    np.savetxt(path, gap, delimiter=",", header="t,ft,fd,e,u,x", comments="")
    with pytest.raises(EpisodeFormatError, match="uniformly spaced"):
        Episode.load(path)
