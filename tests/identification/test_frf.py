"""The FRF estimate result object: strict-JSON file round trip, conversion to python-control."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from identification.errors import InputError
from identification.frf import EstimateFormatError, FrequencyResponseEstimate
from identification.metrics import to_frd


def _estimate(runs: int | None = None) -> FrequencyResponseEstimate:
    omega = np.array([0.5, 1.0, 2.0])
    shape = (3,) if runs is None else (runs, 3)
    rng = np.random.default_rng(0)
    h = rng.standard_normal(shape) + 1j * rng.standard_normal(shape)
    std = np.abs(rng.standard_normal(shape))
    std[..., 1] = np.nan  # an undefined standard deviation, as where Eq. (10) has no noise
    return FrequencyResponseEstimate(
        omega=omega,
        Hpe=h,
        Hpx=2 * h,
        std_mag_Hpe=std,
        std_mag_Hpx=std,
        std_phase_Hpe=None,
        std_phase_Hpx=np.full(shape, np.inf),
        bias_Hpe=0.1 * h,
        bias_Hpx=0.2 * h,
        method="fc",
        settings={"interpolation": "linear-complex", "target_k": [6, 9]},
    )


def _refuse(constant: str) -> None:
    raise AssertionError(f"non-strict JSON constant {constant}")


@pytest.mark.parametrize("runs", [None, 4])
def test_json_round_trip_with_nan(tmp_path: Path, runs: int | None) -> None:
    est = _estimate(runs)
    path = est.save_json(tmp_path / "RESULT.json")
    # Strict: a parser that refuses NaN/Infinity reads it; NaN and inf are null.
    d = json.loads(path.read_text(), parse_constant=_refuse)
    std_row = d["std_mag"]["Hpe"] if runs is None else d["std_mag"]["Hpe"][0]
    assert std_row[1] is None
    back = FrequencyResponseEstimate.load_json(path)
    # Floats survive JSON exactly (repr round trip); null comes back as NaN (inf too: a
    # non-finite value is written as null, read as NaN).
    for name in ("Hpe", "Hpx", "std_mag_Hpe", "std_mag_Hpx", "bias_Hpe", "bias_Hpx"):
        assert_array_equal(getattr(back, name), getattr(est, name), err_msg=name)
    assert back.std_phase_Hpe is None
    assert np.isnan(back.std_phase_Hpx).all()
    assert back.method == "fc" and back.settings == est.settings
    assert_array_equal(back.omega, est.omega)


def test_bad_result_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(EstimateFormatError, match=r"bad\.json is not valid JSON"):
        FrequencyResponseEstimate.load_json(bad)
    bad.write_text(json.dumps({"method": "fc", "omega": [1.0]}))
    with pytest.raises(EstimateFormatError, match=r"bad\.json: .*lacks \['Hpe', 'Hpx'\]"):
        FrequencyResponseEstimate.load_json(bad)
    bad.write_text(json.dumps({"method": "fc", "omega": [1.0], "Hpe": [1.0], "Hpx": [1.0]}))
    with pytest.raises(EstimateFormatError, match=r"Hpe must be an object with 're' and 'im'"):
        FrequencyResponseEstimate.load_json(bad)
    with pytest.raises(FileNotFoundError, match="no identification result"):
        FrequencyResponseEstimate.load_json(tmp_path / "missing.json")


def test_to_frd_is_the_metrics_conversion() -> None:
    est = _estimate()
    frd = est.to_frd("Hpx")
    assert frd.name == "Hpx (fc)"
    # The stored points at their own frequencies: exact but for rounding.
    assert_allclose(frd.frequency_response(est.omega).complex, est.Hpx, rtol=1e-12)
    same = to_frd(est.omega, est.Hpx)
    assert_allclose(same.frequency_response(est.omega).complex, est.Hpx, rtol=1e-12)
    with pytest.raises(InputError, match=r"one response of shape \(N,\).*estimate\.run\(i\)"):
        _estimate(runs=2).to_frd()
    with pytest.raises(InputError, match="which must be 'Hpe' or 'Hpx'"):
        est.to_frd("Hc")
