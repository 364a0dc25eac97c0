"""``mlid fit`` on a fit that ends on a bound: FIT.json flags it, and the printed line says so."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from identification.fit import DEFAULT_BOUNDS
from identification.frf import FrequencyResponseEstimate
from identification.pilot_model import FIT_PARAMETER_NAMES, PilotModelParameters
from mlid.cli import main
from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET

OMEGA = np.sort(np.r_[PAPER_DISTURBANCE.omega, PAPER_TARGET.omega])

#: A pilot whose lead (40 s) lies beyond the fit's 20 s bound on tau_vl, with Kv scaled so
#: that the lead's gain Kv tau_vl (and so the responses in the input band, and the crossover)
#: stay Table 1's: fitted to its own noise-free responses, the bounded fit must end on that
#: bound (its minimum, the truth, lies outside the box), and only there.
_TABLE1 = PilotModelParameters()
_LEAD = 2 * DEFAULT_BOUNDS["tau_vl"][1]
LEAD_BEYOND = PilotModelParameters(Kv=_TABLE1.Kv * _TABLE1.tau_vl / _LEAD, tau_vl=_LEAD)


def _fit(tmp_path: Path, capsys, pilot: PilotModelParameters) -> tuple[dict, str]:
    result = tmp_path / "result.json"
    FrequencyResponseEstimate(
        omega=OMEGA, Hpe=pilot.Hpe(OMEGA), Hpx=pilot.Hpx(OMEGA), method="fc"
    ).save_json(result)
    out = tmp_path / "fit.json"
    assert main(["fit", str(result), "--out", str(out)]) == 0
    text = out.read_text()
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}")), (
        capsys.readouterr().out.splitlines()[0]
    )


def test_fit_on_a_bound_is_flagged_and_said(tmp_path: Path, capsys) -> None:
    fit, line = _fit(tmp_path, capsys, LEAD_BEYOND)
    high = DEFAULT_BOUNDS["tau_vl"][1]
    assert fit["parameters"]["tau_vl"] == pytest.approx(high, abs=1e-9)
    assert fit["on_bound"] == {n: n == "tau_vl" for n in FIT_PARAMETER_NAMES}
    assert fit["any_on_bound"] is True and fit["at_bounds"] == {"tau_vl": "upper"}
    assert line.startswith("mlid fit: Kv=")
    assert line.endswith(f"; on bounds (not estimates): tau_vl={high:.4g} (upper)")


def test_fit_inside_the_bounds_says_nothing_of_bounds(tmp_path: Path, capsys) -> None:
    fit, line = _fit(tmp_path, capsys, PilotModelParameters())
    assert fit["any_on_bound"] is False and fit["at_bounds"] == {}
    assert not any(fit["on_bound"].values())
    assert "bound" not in line
    assert fit["converged"] is True and fit["usable"] is True


def test_fit_on_a_bound_is_not_usable(tmp_path: Path, capsys) -> None:
    """``converged`` means a usable fit: on a bound it is false, the solver's own
    flag is kept as ``solver_converged``."""
    fit, _ = _fit(tmp_path, capsys, LEAD_BEYOND)
    assert fit["solver_converged"] is True
    assert fit["converged"] is False and fit["usable"] is False
    assert "parameters on bounds (tau_vl)" in fit["not_usable_because"]


def test_fit_skips_flagged_frequencies(tmp_path: Path, capsys) -> None:
    """A NaN (flagged) frequency costs that frequency: the fit of Table 1's noise-free
    responses with two frequencies NaN recovers Table 1 (known answer)."""
    pilot = PilotModelParameters()
    Hpe, Hpx = pilot.Hpe(OMEGA), pilot.Hpx(OMEGA)
    Hpe[3] = Hpx[3] = np.nan
    Hpe[10] = np.nan
    flags = {"singular": np.isnan(Hpe)}
    result = tmp_path / "result.json"
    FrequencyResponseEstimate(omega=OMEGA, Hpe=Hpe, Hpx=Hpx, method="fc", flags=flags).save_json(
        result
    )
    out = tmp_path / "fit.json"
    assert main(["fit", str(result), "--out", str(out), "--quiet"]) == 0
    fit = json.loads(out.read_text())
    assert fit["frequencies_used"] == OMEGA.size - 2 and fit["frequencies_dropped"] == 2
    for name in FIT_PARAMETER_NAMES:
        # noise free, inside the bounds: the fit's minimum is the truth (solver tolerance)
        assert fit["parameters"][name] == pytest.approx(getattr(pilot, name), rel=1e-4)


def test_fit_takes_the_plant_of_the_recorded_recipe(tmp_path: Path) -> None:
    """The crossovers of FIT.json use the recipe's controlled element (known answer: the same
    responses with Hc = 1.5/s instead of 4/s^2 cross over where |Hpe 1.5/s| = 1)."""
    from identification.margins import crossover_of
    from identification.recipe import IdentificationSettings

    pilot = PilotModelParameters()
    recipe = IdentificationSettings.default().replace(plant="integrator", Kc=1.5)
    result = tmp_path / "result.json"
    FrequencyResponseEstimate(
        omega=OMEGA,
        Hpe=pilot.Hpe(OMEGA),
        Hpx=pilot.Hpx(OMEGA),
        method="arx",
        settings={"recipe": recipe.to_dict()},
    ).save_json(result)
    out = tmp_path / "fit.json"
    assert main(["fit", str(result), "--out", str(out), "--quiet"]) == 0
    fit = json.loads(out.read_text())
    expected = crossover_of(lambda w: pilot.Hpe(w) * 1.5 / (1j * w))
    assert fit["crossover_rad_s"]["Hpe"] == pytest.approx(expected.omega_c, rel=1e-3)


def test_fit_of_an_episode_file_is_a_clear_error(tmp_path: Path, capsys) -> None:
    """An episode (binary .npz) given to mlid fit: one line naming the file, no traceback."""
    path = tmp_path / "episode.npz"
    np.savez(path, u=np.zeros(8))
    with pytest.raises(SystemExit) as exc:
        main(["fit", str(path), "--out", str(tmp_path / "f.json")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("mlid: error: ") and "is not a text file" in err and str(path) in err
    assert err.count("\n") == 1


def test_the_projects_warnings_are_one_line(tmp_path: Path, capsys) -> None:
    """A NoCrossoverWarning during mlid fit is printed as 'mlid: warning: ...', one line."""
    pilot = PilotModelParameters()
    w = OMEGA / 1000  # no crossover inside this band
    result = tmp_path / "result.json"
    FrequencyResponseEstimate(omega=w, Hpe=pilot.Hpe(w), Hpx=pilot.Hpx(w), method="fc").save_json(
        result
    )
    assert main(["fit", str(result), "--out", str(tmp_path / "f.json"), "--quiet"]) == 0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line]
    assert lines and all(line.startswith("mlid: warning: ") for line in lines), err
