"""Episode records and their file formats (.npz, .csv, .mat)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from identification import Episode, EpisodeFormatError, Multisine


def _episode(runs: int = 2, with_n: bool = True) -> Episode:
    rng = np.random.default_rng(0)
    shape = (runs, 64) if runs > 1 else (64,)
    sig = {k: rng.standard_normal(shape) for k in ("ft", "fd", "e", "u", "x")}
    return Episode(
        t=0.01 * np.arange(64),
        dt=0.01,
        n=rng.standard_normal(shape) if with_n else None,
        target=Multisine([1, 3], [0.1, 0.2], [0.3, 0.4], period=0.64),
        disturbance=Multisine([2, 5], [0.05, 0.06], period=0.64),
        metadata={"pilot": "test"},
        **sig,
    )


@pytest.mark.parametrize("suffix", [".npz", ".mat"])
def test_roundtrip_multi_run(tmp_path: Path, suffix: str) -> None:
    ep = _episode()
    back = Episode.load(ep.save(tmp_path / f"ep{suffix}"))
    for name in ("t", "ft", "fd", "e", "u", "x", "n"):
        assert_array_equal(getattr(back, name), getattr(ep, name))
    assert back.dt == ep.dt and back.target == ep.target and back.disturbance == ep.disturbance
    assert back.metadata == {"pilot": "test"}


def test_csv_roundtrip_and_header(tmp_path: Path) -> None:
    ep = _episode(runs=1)
    path = ep.save(tmp_path / "run.csv")
    assert path.read_text().splitlines()[0] == "t,ft,fd,e,u,x,n"
    back = Episode.load(path)
    assert_allclose(back.u, ep.u, rtol=1e-15)  # %.17g round-trips doubles exactly
    assert back.dt == pytest.approx(0.01)
    no_n = _episode(runs=1, with_n=False).save(tmp_path / "human.csv")
    assert Episode.load(no_n).n is None


def test_user_csv_without_n_and_mat_squeezed_single_run(tmp_path: Path) -> None:
    import scipy.io

    t = 0.01 * np.arange(10)
    scipy.io.savemat(
        tmp_path / "h.mat",
        {k: np.ones(10) * i for i, k in enumerate("ft fd e u x".split())} | {"t": t},
    )
    ep = Episode.load(tmp_path / "h.mat")
    assert ep.n_runs == 1 and ep.dt == pytest.approx(0.01)


def test_average_and_run_selection() -> None:
    ep = _episode(runs=3)
    avg = ep.average()
    assert_allclose(avg.u, ep.u.mean(axis=0))
    assert avg.metadata["averaged_runs"] == 3
    assert_array_equal(ep.run(1).e, ep.e[1])
    with pytest.raises(IndexError, match="3 runs"):
        ep.run(5)


def test_bad_arrays() -> None:
    t = 0.01 * np.arange(5)
    ok = {k: np.zeros(5) for k in ("ft", "fd", "e", "u", "x")}
    with pytest.raises(EpisodeFormatError, match="NaN or infinite"):
        Episode(t=t, dt=0.01, **{**ok, "u": np.array([0, np.nan, 0, 0, 0])})
    with pytest.raises(EpisodeFormatError, match="same shape"):
        Episode(t=t, dt=0.01, **{**ok, "x": np.zeros(4)})
    with pytest.raises(EpisodeFormatError, match="uniformly spaced"):
        Episode(t=np.array([0, 0.01, 0.03, 0.04, 0.05]), dt=0.01, **ok)
    with pytest.raises(EpisodeFormatError, match="dt must be positive"):
        Episode(t=t, dt=-0.01, **ok)


# ------------------------------------------------------------- arrays a user hands in
_OK = {k: np.zeros(8) for k in ("ft", "fd", "e", "u", "x")}
_T = 0.01 * np.arange(8)


@pytest.mark.parametrize(
    ("build", "match"),
    [
        # Python API row 5: a dt of two values, through the constructor and from_arrays.
        (
            lambda: Episode(t=_T, dt=np.array([0.01, 0.01]), **_OK),
            r"^dt must be one number of seconds; got shape \(2,\)$",
        ),
        (
            lambda: Episode.from_arrays({**_OK, "dt": [0.01, 0.01]}),
            r"^arrays: dt must be one number of seconds; got shape \(2,\)$",
        ),
        # Row 8: dt=NaN names dt (not the t built from it).
        (
            lambda: Episode.from_arrays({**_OK, "dt": np.nan}),
            r"^arrays: dt must be positive and finite \[s\]; got nan$",
        ),
        # Row 9: dt as text.
        (
            lambda: Episode.from_arrays({**_OK, "dt": "abc"}),
            r"^arrays: dt must be a number of seconds; got 'abc'$",
        ),
        (lambda: Episode(t=_T, dt="abc", **_OK), r"^dt must be a number of seconds; got 'abc'$"),
        (lambda: Episode(t=_T, dt=True, **_OK), r"^dt must be a number of seconds; got True$"),
        # Row 10: a signal of strings is named.
        (
            lambda: Episode.from_arrays({**_OK, "u": ["a"] * 8, "dt": 0.01}),
            r"^arrays: 'u' must be numeric; got text 'a' \(<U1\)$",
        ),
        # Row 11: complex signals are refused, not cut to their real part.
        (
            lambda: Episode.from_arrays({**_OK, "e": np.full(8, 1 + 1j), "dt": 0.01}),
            r"^arrays: 'e' is complex \(complex128\); expected real samples",
        ),
        (lambda: Episode(t=_T, dt=0.01, **{**_OK, "x": np.full(8, 1j)}), r"^'x' is complex"),
        # Row 12: a ragged list is named.
        (
            lambda: Episode.from_arrays({**_OK, "fd": [[1.0, 2.0, 3.0], [1.0, 2.0]], "dt": 0.01}),
            r"^arrays: 'fd' must be an array of numbers; got a ragged or irregular list",
        ),
        (
            lambda: Episode.from_arrays({**_OK, "u": np.ones(8, dtype=bool), "dt": 0.01}),
            r"^arrays: 'u' holds booleans; expected numbers$",
        ),
        # Row 22: data that is not a mapping.
        (
            lambda: Episode.from_arrays(None),  # type: ignore[arg-type]
            r"^arrays: data must be a mapping of names to arrays \(a dict\); got NoneType$",
        ),
        # Rows read in reverse order: the mean step of t is negative.
        (
            lambda: Episode.from_arrays({**_OK, "t": _T[::-1].copy()}),
            r"^arrays: t must increase; its mean step is -0\.01 s",
        ),
    ],
)
def test_bad_array_values_name_what_is_wrong(build, match: str) -> None:
    with pytest.raises(EpisodeFormatError, match=match):
        build()


def test_complex_signal_never_silently_loses_its_imaginary_part() -> None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning before the refusal
        with pytest.raises(EpisodeFormatError, match="is complex"):
            Episode.from_arrays({**_OK, "u": np.zeros(8, dtype=complex), "dt": 0.01})


def test_samples_runs_with_dt_only_are_refused_as_transposed() -> None:
    # Python API row 20: (samples, runs) = (8192, 6) given with dt only would read as 8192 runs
    # of 6 samples; the message says they look transposed and how to settle it.
    sig = {k: np.zeros((8192, 6)) for k in ("ft", "fd", "e", "u", "x")}
    with pytest.raises(
        EpisodeFormatError,
        match=r"^rec\.npz: signals have shape \(8192, 6\), which reads as 8192 runs of 6 "
        r"samples: they look transposed \(\(samples, runs\)\)\. Give them as \(runs, samples\), "
        r"or give t \(shape \(6,\)\)",
    ):
        Episode.from_arrays({**sig, "dt": 0.01}, source="rec.npz")
    # Transposed, they are 6 runs of 8192 samples.
    ep = Episode.from_arrays({k: v.T for k, v in sig.items()} | {"dt": 0.01})
    assert (ep.n_runs, ep.n_samples) == (6, 8192)
    # With t of 8192 samples the layout is settled (identify row 18): read as 6 runs, and said.
    ep = Episode.from_arrays({**sig, "t": 0.01 * np.arange(8192)})
    assert (ep.n_runs, ep.n_samples) == (6, 8192)
    assert "(samples, runs) (8192, 6)" in ep.metadata["transposed"]


def test_more_runs_than_samples_with_t_are_read_as_given() -> None:
    # With t the shape is settled: 12 runs of 8 samples is (runs, samples), no refusal.
    sig = {k: np.ones((12, 8)) * np.arange(8) for k in ("ft", "fd", "e", "u", "x")}
    ep = Episode.from_arrays({**sig, "t": _T})
    assert (ep.n_runs, ep.n_samples) == (12, 8)


def test_none_remnant_is_no_remnant() -> None:
    assert Episode.from_arrays({**_OK, "dt": 0.01, "n": None}).n is None


# ------------------------------------------------------------- what a file must say itself
def _arrays_of(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as npz:
        return {k: npz[k] for k in npz.files}


@pytest.mark.parametrize("name", ["target", "disturbance"])
def test_forcing_definition_without_period_names_file_and_key(tmp_path: Path, name: str) -> None:
    # A recording's period is its own: no default may stand in for a missing one.
    path = _episode().save(tmp_path / "ep.npz")
    arrays = _arrays_of(path)
    del arrays[f"{name}_period"]
    bad = tmp_path / "no_period.npz"
    np.savez(bad, **arrays)
    with pytest.raises(EpisodeFormatError, match=rf"no_period\.npz .*lacks \['{name}_period'\]"):
        Episode.load(bad)


def test_mat_forcing_definition_without_period(tmp_path: Path) -> None:
    import scipy.io

    t = 0.01 * np.arange(10)
    data = {k: np.ones(10) * i for i, k in enumerate("ft fd e u x".split())} | {"t": t}
    scipy.io.savemat(tmp_path / "h.mat", data | {"target_k": [1, 2], "target_amplitude": [1, 1]})
    with pytest.raises(EpisodeFormatError, match=r"h\.mat .*lacks \['target_period'\]"):
        Episode.load(tmp_path / "h.mat")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{'pilot': 'test'", r"'metadata_json' is not readable JSON"),
        ("[1, 2]", r"'metadata_json' holds a JSON list; expected an object"),
    ],
)
def test_unreadable_metadata_names_file_and_key(tmp_path: Path, text: str, match: str) -> None:
    arrays = _arrays_of(_episode().save(tmp_path / "ep.npz"))
    arrays["metadata_json"] = np.array(text)
    bad = tmp_path / "meta.npz"
    np.savez(bad, **arrays)
    with pytest.raises(EpisodeFormatError, match=rf"meta\.npz: {match}"):
        Episode.load(bad)


def test_metadata_are_strict_json(tmp_path: Path) -> None:
    ep = _episode()
    meta = {"remnant_ratio": float("nan"), "seed": [0, 1], "path": Path("a/b")}
    path = Episode(**{**ep.signals(), "t": ep.t, "dt": ep.dt, "metadata": meta}).save(
        tmp_path / "ep.npz"
    )
    text = str(_arrays_of(path)["metadata_json"])

    def refuse(constant: str) -> None:
        raise AssertionError(f"non-strict JSON constant {constant}")

    # NaN goes in as null (a strict parser accepts the text), paths as strings.
    assert json.loads(text, parse_constant=refuse) == {
        "remnant_ratio": None,
        "seed": [0, 1],
        "path": "a/b",
    }
    assert Episode.load(path).metadata["remnant_ratio"] is None


def test_non_numeric_signal_in_a_file_names_it(tmp_path: Path) -> None:
    np.savez(
        tmp_path / "s.npz",
        ft=np.array(["a", "b"]),
        fd=np.ones(2),
        e=np.ones(2),
        u=np.ones(2),
        x=np.ones(2),
        dt=0.01,
    )
    with pytest.raises(EpisodeFormatError, match=r"s\.npz: 'ft' must be numeric"):
        Episode.load(tmp_path / "s.npz")


def test_forcing_mismatch() -> None:
    ep = _episode(runs=3)
    same = Episode(
        t=ep.t,
        dt=ep.dt,
        ft=np.tile(ep.ft[0], (3, 1)),
        fd=np.tile(ep.fd[0], (3, 1)),
        e=ep.e,
        u=ep.u,
        x=ep.x,
    )
    assert same.forcing_mismatch() == {} and ep.run(0).forcing_mismatch() == {}
    # Different random draws per run: each spread is the largest max - min over runs.
    assert ep.forcing_mismatch() == pytest.approx(
        {"ft": np.ptp(ep.ft, axis=0).max(), "fd": np.ptp(ep.fd, axis=0).max()}
    )


# ------------------------------------------------------------- shapes as experiments record them
def test_forcing_of_one_row_is_broadcast_over_runs() -> None:
    # (samples,) and (1, samples) forcing functions: the one recording in every run.
    ep = _episode(runs=3)
    for shape in ((64,), (1, 64)):
        shared = Episode(
            t=ep.t, dt=ep.dt, ft=ep.ft[0].reshape(shape), fd=ep.fd[0], e=ep.e, u=ep.u, x=ep.x
        )
        assert_array_equal(shared.ft, np.tile(ep.ft[0], (3, 1)))
        assert shared.forcing_mismatch() == {}
    # A one-run episode has no runs to share over: a 2-D forcing function is refused.
    one = ep.run(0)
    with pytest.raises(EpisodeFormatError, match=r"'ft' has shape \(3, 64\), but e, u, x have"):
        Episode(t=one.t, dt=one.dt, ft=ep.ft, fd=one.fd, e=one.e, u=one.u, x=one.x)


def test_derived_e_survives_a_save(tmp_path: Path) -> None:
    ep = _episode(runs=2)
    data = {"t": ep.t, "ft": ep.ft, "fd": ep.fd, "u": ep.u, "x": ep.x, "dt": ep.dt}
    derived = Episode.from_arrays(data)
    assert_array_equal(derived.e, ep.ft - ep.x)
    back = Episode.load(derived.save(tmp_path / "d.npz"))
    assert back.metadata["derived"] == {"e": "ft - x"}
    assert_array_equal(back.e, derived.e)
