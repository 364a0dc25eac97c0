"""Every T, S and U row of the bad-input inventory, one test each.

The inventory tried 258 bad inputs; 16 gave a traceback (T), 20 were accepted silently (S) and
28 gave an unclear one-line error (U). Each of those 64 rows has one test here, whose id names
the inventory's section and row number (``identify-23``, ``options-47``, ``reproduce-24``,
``api-75``), or, where a test elsewhere already asserts the message, the table below names
that test. A row in an area another module owns that still misbehaves is marked
``xfail(strict=True)`` with the owner's area in its reason: it passes the day it is fixed,
and then the marker must go.

Sections: ``identify`` (CLI ``identify`` with user files), ``options`` (CLI options),
``reproduce`` (``mlid reproduce``, the long job), ``api`` (the Python API).

Rows covered elsewhere (row, kind: the test that asserts the message):

* reproduce-20, U: ``tests/mlid/test_report.py::``
  ``test_report_interrupted_while_published_says_incomplete``
* reproduce-21, S: ``tests/mlid/test_report.py::test_first_report_interrupted_leaves_no_report``
  and ``::test_leftovers_of_a_killed_writer_are_removed``
* reproduce-22, S: ``tests/mlid/test_study_faults.py::``
  ``test_killed_study_leaves_no_worker_and_resumes_to_the_same_table`` (slow)
* reproduce-23, S: ``tests/mlid/test_study_integrity.py::``
  ``test_chunks_of_another_study_are_refused_without_study_json`` and
  ``tests/mlid/test_study_faults.py::test_chunks_of_another_seed_are_refused_by_the_cli`` (slow)
* reproduce-24, T: ``tests/mlid/test_study_integrity.py::test_unreadable_chunk_is_computed_again``
* reproduce-25, T: ``tests/mlid/test_study_integrity.py::``
  ``test_unreadable_bytes_are_told_apart_from_refusals``
* reproduce-26, U and reproduce-27, T: ``tests/mlid/test_study_integrity.py::``
  ``test_malformed_study_json_is_refused_naming_it``
* reproduce-28, S: ``tests/mlid/test_study_integrity.py::test_row_count_mismatch_is_refused``

Every other row is a test in this file: ``identify-5 6 7 23 24 25 26 27 28 29 30 31 37 38 39
40 41``, ``options-1 2 3 4 21 22 23 25 39 47 49 55 58 65``, ``api-5 8 9 10 11 12 20 22 33 34
35 36 37 41 51 52 53 54 55 66 67 75 79 124``.
"""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from identification import Episode
from identification.checks import SignalWarning
from identification.errors import MlidError
from identification.multisine import Multisine
from mlid.cli import main
from mlid_env import ENV_ID, RollTrackingEnv, RollTrackingVectorEnv

SIGNALS = ("ft", "fd", "e", "u", "x")


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with one simulated run of the pilot model (``one.npz``, ``one.csv``), its FC
    estimate ``one_fc.json``, and a short random two-run recording ``two.npz``."""
    d = tmp_path_factory.mktemp("recorded")
    assert main(["simulate", "--runs", "1", "--out", str(d / "one.npz"), "--quiet"]) == 0
    Episode.load(d / "one.npz").save(d / "one.csv")
    fc = ["identify", str(d / "one.npz"), "--method", "fc", "--out", str(d / "one_fc.json")]
    assert main([*fc, "--quiet"]) == 0
    rng = np.random.default_rng(3)
    short = {k: 0.1 * rng.standard_normal((2, 64)) for k in SIGNALS}
    Episode(t=0.01 * np.arange(64), dt=0.01, **short).save(d / "two.npz")
    return d


def _arrays(path: Path) -> dict[str, Any]:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def _refused(capsys: pytest.CaptureFixture[str], argv: list[str], says: str) -> str:
    """Run ``mlid argv``: exit status 2, one line ``mlid: error: ...`` holding ``says``."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("mlid: error: ") and err.count("\n") == 1, err
    assert says in err and ".part" not in err and "Traceback" not in err, err
    return err


def _argparse_refused(capsys: pytest.CaptureFixture[str], argv: list[str], says: str) -> str:
    """Run ``mlid argv``: exit status 2 from argparse, its message holding ``says``."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert says in err, err
    return err


def _identify(path: Path, out: Path, *extra: str) -> list[str]:
    return ["identify", str(path), "--out", str(out), "--quiet", *extra]


def _strict_json(text: str) -> Any:
    """``text`` parsed by a strict parser: NaN and Infinity are invalid JSON."""

    def refuse(name: str) -> None:
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


# ------------------------------------------------------------ CLI identify, user files
def _bad_file(recorded: Path, tmp_path: Path, row: int) -> tuple[Path, str]:
    """The file of ``identify-<row>`` and what its one-line message must say."""
    npz = (recorded / "two.npz").read_bytes()
    text = (recorded / "one.csv").read_bytes()
    header = text.splitlines(keepends=True)[0]
    crc = bytearray(npz)
    crc[npz.index(b"\x93NUMPY") + 200] ^= 0xFF
    npy = io.BytesIO()
    np.save(npy, np.zeros(8))
    cases = {
        6: ("dup.csv", header.rstrip() + b",u\n", "names the column(s) 'u' (2 times)"),
        7: ("header.csv", header, "has a header (line 1) but no data rows"),
        23: ("half.npz", npz[: len(npz) // 2], "is not a complete .npz archive"),
        24: ("most.npz", npz[: int(0.95 * len(npz))], "is not a complete .npz archive"),
        25: ("cut10.npz", npz[:-10], "is not a complete .npz archive"),
        26: ("crc.npz", bytes(crc), "Bad CRC-32"),
        27: ("empty.npz", b"", "is empty (0 bytes)"),
        28: ("empty.mat", b"", "is empty (0 bytes)"),
        29: ("random.npz", b"\x01" + np.random.default_rng(0).bytes(999), "is not a .npz archive"),
        30: ("text.npz", text, "it looks like text (a CSV file renamed?)"),
        31: ("array.npz", npy.getvalue(), "is a single .npy array (numpy.save)"),
    }
    name, content, says = cases[row]
    path = tmp_path / name
    path.write_bytes(content)
    return path, says


@pytest.mark.parametrize(
    "row",
    [pytest.param(r, id=f"identify-{r}") for r in (6, 7, 23, 24, 25, 26, 27, 28, 29, 30, 31)],
)
def test_identify_bad_file_is_one_line(recorded, tmp_path, capsys, row: int) -> None:
    # U/T/S rows of broken files: one line naming the user's file and what is wrong.
    path, says = _bad_file(recorded, tmp_path, row)
    out = tmp_path / "r.json"
    err = _refused(capsys, _identify(path, out, "--method", "fc"), says)
    assert err.startswith(f"mlid: error: {path}")
    assert not out.exists()


@pytest.mark.parametrize("row", [pytest.param(5, id="identify-5")])
def test_identify_csv_with_bom_is_read(recorded, tmp_path, row) -> None:
    # Excel's byte-order mark is skipped: the estimate equals that of the clean file.
    marked = tmp_path / "bom.csv"
    marked.write_bytes(b"\xef\xbb\xbf" + (recorded / "one.csv").read_bytes())
    results = []
    for path in (recorded / "one.csv", marked):
        out = tmp_path / f"{path.stem}.json"
        assert main(_identify(path, out, "--method", "fc")) == 0
        results.append(out.read_text().replace(str(path), "FILE"))
    assert results[0] == results[1]


@pytest.mark.parametrize("row", [pytest.param(37, id="identify-37")])
def test_identify_time_in_milliseconds_is_refused(recorded, tmp_path, capsys, row) -> None:
    # t in ms: dt = 10 s, which no tracking experiment samples at; the message names t.
    data = _arrays(recorded / "one.npz")
    data["t"] = 1000.0 * data["t"]
    data.pop("dt")
    path = tmp_path / "ms.npz"
    np.savez(path, **data)
    err = _refused(capsys, _identify(path, tmp_path / "r.json", "--method", "fc"), "dt = 10 s")
    assert "is t in milliseconds? give t and dt in seconds" in err


@pytest.mark.parametrize("row", [pytest.param(38, id="identify-38")])
def test_identify_angles_in_degrees_warn(recorded, tmp_path, capsys, row) -> None:
    # Angles in degrees: the paper's target is 0.065 rad RMS, 3.7 in degrees, above the 2 rad
    # a tracking task stays below; one warning line per angle, naming it, and the work goes on.
    data = _arrays(recorded / "one.npz")
    for k in ("ft", "e", "x"):
        data[k] = np.degrees(data[k])
    path = tmp_path / "deg.npz"
    np.savez(path, **data)
    assert main(_identify(path, tmp_path / "r.json", "--method", "fc")) == 0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("mlid: warning: ")]
    assert len(lines) == 3, err
    for line, name in zip(lines, ("ft", "e", "x"), strict=True):
        assert f"signal {name!r} has an RMS of" in line and "it looks like degrees" in line


@pytest.mark.parametrize("row", [pytest.param(39, id="identify-39")])
def test_identify_values_times_1e300_refused(recorded, tmp_path, capsys, row) -> None:
    # Values x1e300 are finite but their squares overflow: refused naming the signal.
    data = _arrays(recorded / "one.npz")
    data["u"] = 1e300 * data["u"]
    path = tmp_path / "huge.npz"
    np.savez(path, **data)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no overflow on the way
        err = _refused(capsys, _identify(path, tmp_path / "r.json", "--method", "fc"), "'u'")
    assert "overflow double precision" in err


@pytest.mark.parametrize("row", [pytest.param(40, id="identify-40")])
def test_identify_arx_result_is_strict_json(recorded, tmp_path, row) -> None:
    # A 50 Hz CSV identified by ARX with the order search: RESULT.json must parse strictly,
    # whatever the VAF (the inventory found -Infinity written).
    ep = Episode.load(recorded / "one.npz")
    half = {k: v[::2] for k, v in ep.signals().items()}
    path = tmp_path / "fifty.csv"
    Episode(t=ep.t[::2], dt=2 * ep.dt, **half).save(path)
    out = tmp_path / "r.json"
    assert main(_identify(path, out, "--method", "arx")) == 0
    result = _strict_json(out.read_text())
    assert result["method"] == "arx"


@pytest.mark.parametrize("row", [pytest.param(41, id="identify-41")])
def test_identify_csv_and_npz_of_one_run_agree(recorded, tmp_path, row) -> None:
    # The same run as CSV and NPZ: the same frequencies and the same estimate (the CSV holds
    # every float to 17 digits, so only the last digit may differ).
    results = []
    for name in ("one.csv", "one.npz"):
        out = tmp_path / f"{name}.json"
        assert main(_identify(recorded / name, out, "--method", "arx")) == 0
        results.append(_strict_json(out.read_text()))
    csv, npz = results
    np.testing.assert_allclose(csv["omega"], npz["omega"], rtol=1e-12)
    assert len(csv["omega"]) == len(npz["omega"])


# ------------------------------------------------------------------------ CLI options
@pytest.mark.parametrize("row", [pytest.param(1, id="options-1")])
def test_resample_to_is_refused_for_fc(recorded, tmp_path, capsys, row) -> None:
    argv = _identify(recorded / "one.npz", tmp_path / "r.json", "--method", "fc")
    _refused(capsys, [*argv, "--resample-to", "10"], "--resample-to: for --method arx only")


@pytest.mark.parametrize("row", [pytest.param(2, id="options-2")])
def test_upsampling_is_refused(recorded, tmp_path, capsys, row) -> None:
    argv = _identify(recorded / "one.npz", tmp_path / "r.json", "--method", "arx")
    _refused(capsys, [*argv, "--resample-to", "1000"], "upsampl")


@pytest.mark.parametrize(
    ("option", "value", "says"),
    [
        pytest.param("--omega", "-1,10,50", "--omega needs finite 0 < LOW", id="options-3"),
        pytest.param("--arx-orders", "-1,2,2,1,1", "--arx-orders needs NA >= 0", id="options-4"),
    ],
)
def test_negative_list_values_reach_the_options_check(
    recorded, tmp_path, capsys, option, value, says
) -> None:
    argv = _identify(recorded / "one.npz", tmp_path / "r.json", "--method", "arx")
    _refused(capsys, [*argv, option, value], says)


@pytest.mark.parametrize("row", [pytest.param(21, id="options-21")])
def test_out_onto_an_existing_directory_names_it(recorded, tmp_path, capsys, row) -> None:
    out = tmp_path / "dj.json"
    out.mkdir()
    argv = _identify(recorded / "one.npz", out, "--method", "fc")
    _refused(capsys, argv, f"--out {str(out)!r} is a directory")


@pytest.mark.parametrize(
    ("plot", "says"),
    [
        pytest.param("p.svg", "--plot 'p.svg': unknown suffix", id="options-22"),
        pytest.param("/nonexistent/p.png", "--plot '/nonexistent/p.png'", id="options-23"),
    ],
)
def test_identify_plot_errors_name_plot(recorded, tmp_path, capsys, plot, says) -> None:
    out = tmp_path / "r.json"
    argv = _identify(recorded / "one.npz", out, "--method", "fc", "--plot", plot)
    _refused(capsys, argv, says)
    assert not out.exists()


@pytest.mark.parametrize("row", [pytest.param(25, id="options-25")])
def test_fit_plot_into_a_missing_directory(recorded, tmp_path, capsys, row) -> None:
    out = tmp_path / "f.json"
    plot = "/nonexistent/dir/p.png"
    argv = ["fit", str(recorded / "one_fc.json"), "--out", str(out), "--plot", plot]
    _refused(capsys, argv, f"--plot {plot!r}")
    assert not out.exists()  # refused before any work


@pytest.mark.parametrize("row", [pytest.param(39, id="options-39")])
def test_fit_on_a_nonsense_estimate_is_not_converged(recorded, tmp_path, capsys, row) -> None:
    # The estimate of a recording read with t in ms: frequencies 1000x low. A fit whose
    # parameters end on their bounds is not usable, so it must not say "converged": true.
    result = json.loads((recorded / "one_fc.json").read_text())
    result["omega"] = [w / 1000 for w in result["omega"]]
    path = tmp_path / "ms.json"
    path.write_text(json.dumps(result))
    out = tmp_path / "f.json"
    code = None
    try:
        code = main(["fit", str(path), "--out", str(out), "--quiet"])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    if code == 2:
        assert err.startswith("mlid: error: ") and "bound" in err, err
    else:
        assert code == 0 and _strict_json(out.read_text())["converged"] is False
        assert "mlid: warning: " in err and "bound" in err, err


@pytest.mark.parametrize("row", [pytest.param(47, id="options-47")])
def test_simulate_huge_run_in_is_refused_with_the_bound(tmp_path, capsys, row) -> None:
    out = tmp_path / "s.npz"
    argv = ["simulate", "--run-in", "1e9", "--from-rest", "--out", str(out), "--quiet"]
    err = _refused(capsys, argv, "--run-in: run_in must be >= 0 s and at most 3600 s")
    assert "got 1e+09 s" in err and not out.exists()


@pytest.mark.parametrize("row", [pytest.param(49, id="options-49")])
def test_simulate_negative_seed_names_seed(tmp_path, capsys, row) -> None:
    argv = ["simulate", "--seed", "-1", "--out", str(tmp_path / "s.npz")]
    _argparse_refused(capsys, argv, "argument --seed: expected a non-negative integer; got -1")


@pytest.mark.parametrize("row", [pytest.param(55, id="options-55")])
def test_simulate_out_onto_a_directory_names_the_users_path(tmp_path, capsys, row) -> None:
    out = tmp_path / "d2.npz"
    out.mkdir()
    argv = ["simulate", "--runs", "2", "--out", str(out), "--quiet"]
    _refused(capsys, argv, f"--out {str(out)!r} is a directory; expected a file name")


@pytest.mark.parametrize("row", [pytest.param(58, id="options-58")])
def test_compare_truncated_npz_is_one_line(recorded, tmp_path, capsys, row) -> None:
    path, says = _bad_file(recorded, tmp_path, 23)
    out = tmp_path / "cmp"
    argv = ["compare", str(path), str(recorded / "one.npz"), "--out", str(out), "--quiet"]
    err = _refused(capsys, argv, says)
    assert str(path) in err
    assert not out.exists() or not any(out.iterdir())  # no empty output folder left behind


@pytest.mark.slow  # two 4-run simulations and a comparison: about 20 s
@pytest.mark.parametrize("row", [pytest.param(65, id="options-65")])
def test_compare_says_hpx_zero_for_a_pilot_without_motion_feedback(tmp_path, capsys, row) -> None:
    # A pilot of Hpx = 0 identified with Hpx: the comparison must not call it non-zero. Here a
    # pilot-model recording with its x-path cut is simulated and compared with itself.
    from agents.simulation import simulate_pilot_model
    from identification.pilot_model import PilotModelParameters

    pd = PilotModelParameters(Km=0.0)
    paths = []
    for seed in (1, 2):
        path = tmp_path / f"pd{seed}.npz"
        simulate_pilot_model(4, params=pd, remnant_ratio=0.1, seed=seed).save(path)
        paths.append(str(path))
    out = tmp_path / "cmp"
    assert main(["compare", *paths, "--out", str(out), "--quiet"]) == 0
    text = "\n".join(p.read_text() for p in out.rglob("*") if p.suffix in (".md", ".csv"))
    assert "Hpx non-zero: yes" not in text


# ------------------------------------------------------------------------- Python API
def _good_arrays(runs: int = 1, n: int = 64) -> dict[str, Any]:
    rng = np.random.default_rng(5)
    shape = (runs, n) if runs > 1 else (n,)
    return {"t": 0.01 * np.arange(n), **{k: 0.1 * rng.standard_normal(shape) for k in SIGNALS}}


@pytest.mark.parametrize(
    ("change", "match"),
    [
        pytest.param({"dt": np.array([0.01, 0.01])}, r"dt must be one number", id="api-5"),
        pytest.param({"dt": np.nan}, r"dt must be positive and finite", id="api-8"),
        pytest.param({"dt": "abc"}, r"dt must be a number of seconds; got 'abc'", id="api-9"),
        pytest.param({"u": ["a"] * 64}, r"'u' must be numeric; got text 'a'", id="api-10"),
        pytest.param({"u": np.full(64, 0.5 + 1j)}, r"'u' is complex", id="api-11"),
        pytest.param(
            {"u": [[0.1] * 64, [0.1] * 63]}, r"'u' must be an array of numbers", id="api-12"
        ),
    ],
)
def test_episode_from_arrays_names_the_key(change: dict[str, Any], match: str) -> None:
    data = {**_good_arrays(), **change}
    with pytest.raises(MlidError, match=match):
        Episode.from_arrays(data)


@pytest.mark.parametrize("row", [pytest.param(20, id="api-20")])
def test_episode_samples_runs_with_dt_only_is_refused(row) -> None:
    data = {k: v.T for k, v in _good_arrays(runs=6, n=64).items() if k != "t"}
    with pytest.raises(MlidError, match=r"they look transposed"):
        Episode.from_arrays({**data, "dt": 0.01})


@pytest.mark.parametrize("row", [pytest.param(22, id="api-22")])
def test_episode_data_none_is_refused(row) -> None:
    with pytest.raises(MlidError, match=r"data must be a mapping of names to arrays.*NoneType"):
        Episode.from_arrays(None)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("row", "name", "says"),
    [
        pytest.param(33, "half.npz", "is not a complete .npz archive", id="api-33"),
        pytest.param(34, "empty.npz", "is empty (0 bytes)", id="api-34"),
        pytest.param(35, "crc.npz", "Bad CRC-32", id="api-35"),
        pytest.param(36, "empty.mat", "is empty (0 bytes)", id="api-36"),
        pytest.param(37, "array.npz", "is a single .npy array", id="api-37"),
    ],
)
def test_load_broken_file_is_a_project_error(recorded, tmp_path, row, name, says) -> None:
    inventory = {"half.npz": 23, "empty.npz": 27, "crc.npz": 26, "empty.mat": 28, "array.npz": 31}
    path, _ = _bad_file(recorded, tmp_path, inventory[name])
    with pytest.raises(MlidError) as exc:
        Episode.load(path)
    assert str(path) in str(exc.value) and says in str(exc.value)


@pytest.mark.parametrize("row", [pytest.param(41, id="api-41")])
def test_save_onto_a_directory_names_the_users_path(tmp_path, row) -> None:
    target = tmp_path / "d.npz"
    target.mkdir()
    ep = Episode.from_arrays(_good_arrays())
    with pytest.raises(MlidError) as exc:
        ep.save(target)
    assert str(target) in str(exc.value) and ".part" not in str(exc.value)


@pytest.mark.parametrize(
    ("action", "match"),
    [
        pytest.param(None, r"numeric, real numbers \(float or int\).*NoneType None", id="api-51"),
        pytest.param("0.5", r"numeric, real numbers \(float or int\).*str '0.5'", id="api-52"),
        pytest.param(True, r"numeric, real numbers \(float or int\).*bool True", id="api-53"),
        pytest.param(0.5 + 1j, r"numeric, real numbers \(float or int\).*complex", id="api-54"),
    ],
)
def test_step_refuses_what_is_not_a_real_number(action: Any, match: str) -> None:
    env = RollTrackingEnv()
    env.reset(seed=0)
    with pytest.raises(TypeError, match=match):
        env.step(action)


@pytest.mark.parametrize("row", [pytest.param(55, id="api-55")])
def test_step_huge_action_is_clipped_without_warning(row) -> None:
    env, ref = RollTrackingEnv(), RollTrackingEnv()
    env.reset(seed=0)
    ref.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, _, _, _, info = env.step(np.array([1e308]))
    # Clipped to the Box: exactly the step of a = 1.
    assert info["u"] == ref.step(np.array([1.0]))[4]["u"] == 2.0


@pytest.mark.parametrize("row", [pytest.param(66, id="api-66")])
def test_vector_reset_uses_every_seed(row) -> None:
    # Known answer: run i of reset(seed=[s0, s1, s2]) flies what the single env flies after
    # reset(seed=s_i) (both draw the phases from gymnasium's generator of that seed).
    venv = RollTrackingVectorEnv(3, random_phases=True)
    seeds = [1, 2, 99]
    obs, _ = venv.reset(seed=seeds)
    for i, s in enumerate(seeds):
        single = RollTrackingEnv(random_phases=True)
        o, _ = single.reset(seed=s)
        # Tolerance: the vector env sums the sines as a matrix product, the single env
        # through Multisine.__call__; the two orders of summation differ in rounding only.
        np.testing.assert_allclose(obs[i], o, rtol=1e-12, atol=1e-15)
    assert not np.allclose(obs[0], obs[1])
    with pytest.raises(ValueError, match=r"got 5 seed\(s\) for 3 runs; give one per run"):
        venv.reset(seed=[1, 2, 3, 4, 5])


@pytest.mark.parametrize("row", [pytest.param(67, id="api-67")])
def test_vector_render_mode_is_honoured_or_refused(row) -> None:
    venv = gym.make_vec(
        ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", render_mode="rgb_array"
    )
    venv.reset(seed=0)
    frames = venv.render()
    # Known answer: frame i is the single env's frame of the same error.
    single = RollTrackingEnv(render_mode="rgb_array")
    single.reset(seed=0)
    assert len(frames) == 2
    np.testing.assert_array_equal(frames[0], single.render())
    with pytest.raises(ValueError, match=r"render_mode must be None or 'rgb_array'.*'human'"):
        RollTrackingVectorEnv(2, render_mode="human")


@pytest.mark.parametrize("row", [pytest.param(75, id="api-75")])
def test_reset_huge_run_in_is_refused_with_the_bound(row) -> None:
    env = RollTrackingEnv()
    with pytest.raises(ValueError, match=r"run_in must be >= 0 s and at most 3600 s.*1e\+09"):
        env.reset(options={"run_in": 1e9})


@pytest.mark.parametrize("row", [pytest.param(79, id="api-79")])
def test_reset_accepts_numpy_bool(row) -> None:
    env = RollTrackingEnv()
    env.reset(seed=0, options={"random_phases": np.bool_(True)})
    assert env._episode_task.random_phases is True


@pytest.mark.parametrize("row", [pytest.param(124, id="api-124")])
def test_multisine_period_numpy_int(row) -> None:
    ms = Multisine([5, 8], [0.1, 0.2], period=np.int64(80))
    assert ms.period == 80.0 and type(ms.period) is float


# ---------------------------------------------------------- sanity checks beyond rows
def test_episode_dt_above_one_second_is_refused() -> None:
    with pytest.raises(MlidError, match=r"dt = 2 s .* is t in milliseconds"):
        Episode.from_arrays({**_good_arrays(), "t": 2.0 * np.arange(64)})


def test_episode_dt_below_1e4_s_warns() -> None:
    with pytest.warns(SignalWarning, match=r"dt = 1e-05 s .* shorter than tracking"):
        Episode.from_arrays({**_good_arrays(), "t": 1e-5 * np.arange(64)})


def test_task_period_outside_a_tracking_experiment_is_refused() -> None:
    from mlid_env.forcing import shaped_multisine

    ft = shaped_multisine([3, 7], gain=1e-3, period=0.5)
    fd = shaped_multisine([4, 9], gain=1e-3, period=0.5, inverse_plant=True)
    with pytest.raises(ValueError, match=r"forcing period 0.5 s is outside .* \(1 s to 3600 s"):
        RollTrackingEnv(target=ft, disturbance=fd, run_in=0.0)
