"""The forcing-function designer against known answers (Sec. III.C, Table 2, Eq. (22))."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from identification.crest_factor import crest_factor, low_crest_phases, schroeder_phases
from identification.design import (
    DEFAULT_BAND,
    DesignError,
    design_forcing,
    interleaved_lines,
    load_design,
    shaping_filter_gain,
)
from identification.errors import InputError
from identification.input_lines import input_frequencies
from identification.multisine import Multisine
from identification.recipe import IdentificationSettings
from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET
from mlid_env.task import TrackingTask


@pytest.fixture(scope="module")
def design():  # the default design: 12 lines each over the paper's band, low crest factor
    return design_forcing()


def _hf(omega: np.ndarray) -> np.ndarray:
    """``|Hf(j omega)|`` of Eq. (22) written out in complex arithmetic (independent of the code)."""
    s = 1j * omega
    return np.abs((s + 10.0) ** 2 / (s + 1.25) ** 2)


def test_no_shared_lines_and_interleaved(design) -> None:
    # FC needs lines of its own for each forcing function (Eq. 3), alternating over the band
    # as in Table 2 (disturbance on the lower line of each pair).
    t, d = design.target, design.disturbance
    assert np.intersect1d(t.k, d.k).size == 0
    assert len(t) == len(d) == 12
    both = np.concatenate([d.k, t.k])
    owner = np.concatenate([np.zeros(12), np.ones(12)])[np.argsort(both)]
    assert_array_equal(owner, np.tile([0, 1], 12))
    omega = np.concatenate([t.omega, d.omega])
    assert DEFAULT_BAND[0] <= omega.min() and omega.max() <= DEFAULT_BAND[1]


def test_fc_detects_exactly_the_designed_lines(design) -> None:
    # What FC separates in the sampled window: the designed bins, each in its own signal.
    task = TrackingTask(**design.task_arguments())
    t = task.dt * np.arange(task.measurement_steps)
    lines = input_frequencies(design.target(t), design.disturbance(t), task.dt)
    assert_array_equal(lines.target_k, design.target.k)
    assert_array_equal(lines.disturbance_k, design.disturbance.k)


def test_amplitudes_follow_the_shaping_filter(design) -> None:
    # Target: A = c |Hf|; disturbance: A = c |Hf| omega^2 / Kc (Eq. 22, prefiltered with
    # 1/|Hc|). Each ratio is one constant; 1e-12 is a few double roundings of the ratio.
    t, d = design.target, design.disturbance
    ratio_t = t.amplitude / _hf(t.omega)
    ratio_d = d.amplitude / (_hf(d.omega) * d.omega**2 / 4.0)
    assert_allclose(ratio_t / ratio_t[0], 1.0, rtol=0, atol=1e-12)
    assert_allclose(ratio_d / ratio_d[0], 1.0, rtol=0, atol=1e-12)
    # The RMS asked for (Table 2's, by default), by construction to rounding.
    assert_allclose([t.rms(), d.rms()], [0.0648, 0.0958], rtol=1e-12)


def test_stated_crest_factor_is_that_of_the_time_signal(design) -> None:
    # Recomputed from the Multisine's own time function on an independent grid four times
    # finer (1024 points per period of the highest line). Both grids' peaks lie within
    # (pi/256)^2/2 = 7.5e-5 of the true peak (Bernstein), hence rtol 1e-4.
    for ms, stated in (
        (design.target, design.crest_factor_target),
        (design.disturbance, design.crest_factor_disturbance),
    ):
        t = np.linspace(0.0, ms.period, 1024 * int(ms.k.max()), endpoint=False)
        x = ms(t)
        assert_allclose(stated, np.abs(x).max() / np.sqrt(np.mean(x**2)), rtol=1e-4)


def test_low_crest_phases_beat_the_papers_zero_phases(design) -> None:
    # Schroeder's and the paper's zero phases are two of the search's starts, so its peak on
    # the search grid is never above theirs; the fine grid's crest factor can differ from the
    # search grid's by (pi/16)^2/2 = 1.9 %, hence the factor 1.02.
    zero = design_forcing(phases="zero")
    schroeder = design_forcing(phases="schroeder")
    for other in (zero, schroeder):
        assert design.crest_factor_target <= 1.02 * other.crest_factor_target
        assert design.crest_factor_disturbance <= 1.02 * other.crest_factor_disturbance
    # Measured on this design (seed 0): target 2.00 (zero phases 2.29, Schroeder 2.61),
    # disturbance 2.63 (2.67, 3.35): lower than both.
    assert design.crest_factor_target < min(zero.crest_factor_target, schroeder.crest_factor_target)
    assert design.crest_factor_disturbance < zero.crest_factor_disturbance


def test_reproducible_with_the_seed(design) -> None:
    again = design_forcing(seed=0)
    assert again.target == design.target and again.disturbance == design.disturbance
    assert again.crest_factor_target == design.crest_factor_target
    other = design_forcing(seed=1)
    assert_array_equal(other.target.k, design.target.k)
    assert not np.array_equal(other.target.phase, design.target.phase)
    random = design_forcing(phases="random", seed=3)
    assert random.target == design_forcing(phases="random", seed=3).target


def test_papers_table_2_reproduced_from_its_harmonics() -> None:
    # Known answer: Table 2's harmonics, zero phases ("no random phase"), Eq. (22) with the
    # inverse plant Kc = 4 for the disturbance, scaled to Table 2's RMS to three digits,
    # give Table 2's amplitudes to the four decimals it prints (atol: half the last digit).
    d = design_forcing(
        target_k=PAPER_TARGET.k,
        disturbance_k=PAPER_DISTURBANCE.k,
        phases="zero",
        target_rms=0.0648,
        disturbance_rms=0.0958,
    )
    assert_allclose(d.target.amplitude, PAPER_TARGET.amplitude, rtol=0, atol=0.5e-4)
    assert_allclose(d.disturbance.amplitude, PAPER_DISTURBANCE.amplitude, rtol=0, atol=0.5e-4)
    assert np.all(d.target.phase == 0) and np.all(d.disturbance.phase == 0)
    # The recipe's rate rule on the paper's task (100 Hz, 8192 samples) is its 10 Hz.
    assert d.arx_rate == 10.0


def test_shaping_filter_and_schroeder_known_values() -> None:
    # |Hf(0)| = 10^2/1.25^2 = 64, -> 1 at high frequency; equals the complex form.
    assert_allclose(shaping_filter_gain([0.0, 1e8]), [64.0, 1.0], rtol=1e-12)
    w = np.geomspace(0.01, 100.0, 50)
    assert_allclose(shaping_filter_gain(w), _hf(w), rtol=1e-13)
    # Equal amplitudes: Schroeder's phases are -pi j (j + 1) / m (j from 0), mod 2 pi.
    m = 7
    j = np.arange(m)
    expected = np.mod(-np.pi * j * (j + 1) / m, 2 * np.pi)
    got = schroeder_phases(np.ones(m))
    assert_allclose(np.exp(1j * got), np.exp(1j * expected), atol=1e-12)


def test_crest_factor_of_one_sine_is_sqrt_2() -> None:
    # A single sine: peak A, rms A/sqrt(2); a grid of 256 points per period misses the peak by
    # at most (pi/256)^2/2 = 7.5e-5 of it.
    ms = Multisine([7], [0.3], [0.123], period=10.0)
    assert_allclose(crest_factor(ms), np.sqrt(2.0), rtol=7.5e-5)
    with pytest.raises(InputError, match="all amplitudes zero"):
        crest_factor(Multisine([7], [0.0], period=10.0))


def test_low_crest_phases_are_seeded() -> None:
    k, a = np.array([3, 5, 9, 17]), np.array([1.0, 0.5, 0.5, 0.2])
    p1 = low_crest_phases(k, a, np.random.default_rng(5), starts=4, iterations=20)
    p2 = low_crest_phases(k, a, np.random.default_rng(5), starts=4, iterations=20)
    assert_array_equal(p1, p2)


def test_interleaved_lines_fill_a_narrow_band_exactly() -> None:
    # Period 10 s: harmonics k = 2..7 in 1.2-4.5 rad/s (6 of them): 3 pairs use them all.
    k_d, k_t = interleaved_lines(10.0, 3, (1.2, 4.5))
    assert_array_equal(k_d, [2, 4, 6])
    assert_array_equal(k_t, [3, 5, 7])
    with pytest.raises(DesignError, match=r"too many lines for the band.*holds 6"):
        interleaved_lines(10.0, 4, (1.2, 4.5))


def test_given_spectrum_and_no_prefilter() -> None:
    # A given spectrum is kept as given (no RMS asked); a flat one is one amplitude.
    d = design_forcing(
        target_k=[10, 20],
        disturbance_k=[11, 21],
        target_amplitude=[0.02, 0.01],
        disturbance_amplitude=lambda w: 0.001 * w,
        inverse_plant=False,
        phases="zero",
    )
    assert_array_equal(d.target.amplitude, [0.02, 0.01])
    assert_allclose(d.disturbance.amplitude, 0.001 * d.disturbance.omega, rtol=1e-15)
    flat = design_forcing(lines=4, spectrum="flat", inverse_plant=False, target_rms=0.1)
    assert_allclose(flat.target.amplitude, 0.1 / np.sqrt(2.0), rtol=1e-12)  # rms = A sqrt(m/2)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"target_k": [5, 9], "disturbance_k": [9, 12]}, r"overlapping lines.*k=\[9\]"),
        ({"arx_rate": 2.0}, r"at or above the Nyquist frequency 6\.283 rad/s of the ARX rate 2 Hz"),
        (
            {"recipe": IdentificationSettings.default().replace(arx_rate=1.0)},
            r"above the Nyquist frequency 3\.142 rad/s of the ARX rate 1 Hz",
        ),
        ({"target_k": [5, 4500], "disturbance_k": [6, 7]}, r"k=\[4500\] .* Nyquist .* of dt=0\.01"),
        ({"period": 81.925}, r"period 81\.925 s is not a whole number of samples of dt=0\.01"),
        ({"lines": 150}, r"too many lines for the band: 150 lines each need 300 harmonics"),
        ({"target_k": [5, 9]}, "give both target_k and disturbance_k"),
        ({"target_k": [5], "disturbance_k": [6], "lines": 3}, "not both"),
        ({"band": (5.0, 1.0)}, r"0 < low < high"),
        ({"phases": "clever"}, "phases must be one of"),
        ({"target_rms": -1.0}, "target_rms must be positive"),
        ({"target_k": [5, 5.5], "disturbance_k": [6]}, "target_k must be positive whole"),
        ({"arx_rate": 200.0}, r"above the task's rate 100 Hz"),
        ({"measurement_time": 100.0}, "not a whole number of periods"),
    ],
)
def test_bad_designs_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(DesignError, match=message):
        design_forcing(**kwargs)


def test_file_round_trip_and_task(design, tmp_path: Path) -> None:
    path = design.save(tmp_path / "design.json")
    back = load_design(path)
    assert back.target == design.target and back.disturbance == design.disturbance
    assert (back.dt, back.arx_rate, back.Kc) == (design.dt, design.arx_rate, design.Kc)
    assert back.crest_factor_target == design.crest_factor_target
    assert back.inputs == design.inputs
    d = json.loads(path.read_text())
    assert d["crest_factor"]["target"] == design.crest_factor_target
    task = TrackingTask(**back.task_arguments())
    assert task.target == design.target and task.measurement_steps == 8192


def test_bad_files_refused(design, tmp_path: Path) -> None:
    with pytest.raises(DesignError, match="cannot read the forcing design"):
        load_design(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(DesignError, match="is not JSON"):
        load_design(bad)
    bad.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(DesignError, match="is not a forcing design"):
        load_design(bad)
    d = design.to_dict()
    d["target"]["k"][0] = d["disturbance"]["k"][0]  # an edited file: a shared line
    bad.write_text(json.dumps(d))
    with pytest.raises(DesignError, match="overlapping lines"):
        load_design(bad)
