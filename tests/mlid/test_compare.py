"""compare_pilots and ``mlid compare``: the pilot model against the shipped RL agent.

Known answers: the Table 1 pilot's analytic open loops (``crossover_of`` on the pilot model's
FRF) and the shipped agent's policy linearised at zero. Figures the comparison produced once
are pinned in ``tests/regression/test_compare_regression.py``, not here.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from agents.rl.agent import Agent, load_agent, simulate_agent
from agents.simulation import simulate_pilot_model
from identification import Episode, PilotModelParameters, crossover_of, hc_frf
from identification.errors import InputError, MlidError
from identification.fit import FitSettings
from mlid.cli.common import CliError
from mlid.cli.compare import add_compare_arguments, run_compare
from mlid.compare import (
    FILES,
    CompareError,
    ForcingMismatchError,
    PilotComparison,
    compare_pilots,
)

TRUE = PilotModelParameters()


@pytest.fixture(scope="module")
def pilot_runs() -> Episode:
    """The pilot model, 20 runs with the paper's remnant (r = 0.1), seed 0."""
    return simulate_pilot_model(20, remnant_ratio=0.1)


@pytest.fixture(scope="module")
def agent() -> Agent:
    return load_agent("pretrained")


@pytest.fixture(scope="module")
def agent_runs() -> Episode:
    """The shipped PPO agent, 5 runs (identical: it is deterministic and noise-free)."""
    return simulate_agent("pretrained", runs=5)


@pytest.fixture(scope="module")
def comparison(pilot_runs: Episode, agent_runs: Episode) -> PilotComparison:
    return compare_pilots([pilot_runs, agent_runs], ["pilot model", "agent"])


def _linearised_agent(agent: Agent) -> tuple[np.ndarray, float]:
    """Gradient of the agent's control ``u`` [control unit] with respect to its observation
    ``(e, e_rate, roll_rate, roll_acceleration)`` at zero (central differences), and its dt."""
    s = agent.settings
    grads = []
    for i, scale in enumerate(s.obs_scale):
        obs = np.zeros((2, len(s.obs_names)))
        obs[:, i] = (1e-4 * scale, -1e-4 * scale)
        a = agent.predict(obs)[:, 0]
        grads.append(s.max_control * (a[0] - a[1]) / (2e-4 * scale))
    return np.array(grads), s.dt


# --------------------------------------------------------------------- the pilot model
@pytest.mark.slow  # flies the shipped agent (about 20 s): make test-slow
def test_pilot_model_crossover_and_agreement(comparison: PilotComparison) -> None:
    pm = comparison["pilot model"]
    assert pm.status == "ok", (pm.failures, pm.warnings)
    assert pm.reason is None
    # The known answer: Table 1's pilot model, continuous, in the loop with Hc = Kc / s^2.
    true_e = crossover_of(lambda w: TRUE.Hpe(w) * hc_frf(w))
    true_x = crossover_of(lambda w: TRUE.Hpx(w) * hc_frf(w))
    # Tolerances from 30 seeds of this set-up (20 runs averaged, r = 0.1, ARX (8,8,8,3,2) at
    # 10 Hz): the ARX estimate on the dense grid gave 2.055 +- 0.081 rad/s (std) and
    # 37.5 +- 2.3 deg, the fitted model 2.066 +- 0.030 rad/s and 36.2 +- 1.0 deg; each bound
    # is about |bias| + 3 std of that spread.
    arx, fit = pm.crossovers["arx"]["Hpe"], pm.crossovers["fit"]["Hpe"]
    assert_allclose(arx.omega_c, true_e.omega_c, atol=0.25)
    assert_allclose(arx.phase_margin_deg, true_e.phase_margin_deg, atol=8.0)
    assert_allclose(fit.omega_c, true_e.omega_c, atol=0.1)
    assert_allclose(fit.phase_margin_deg, true_e.phase_margin_deg, atol=3.5)
    # Hpx Hc: the fitted model gave 1.055 +- 0.023 rad/s over the 30 seeds (|bias| + 3 std).
    assert_allclose(pm.crossovers["fit"]["Hpx"].omega_c, true_x.omega_c, atol=0.08)
    # True crossovers lie inside the input band (0.38-16.3 rad/s, Table 2): not extrapolated.
    assert not any(pm.extrapolated["arx"].values())
    # Two unbiased estimates with Gaussian errors would agree within 2 combined std at about
    # 95 % of the frequencies; FC's interpolation bias lowers that (71-100 % over the 30
    # seeds, mean 85 % for Hpe, 84 % for Hpx): 60 % lies below the lowest seen.
    assert pm.agreement["Hpe"] >= 0.6 and pm.agreement["Hpx"] >= 0.6
    assert pm.hpx_nonzero is True  # Table 1: Km = 0.27, the motion loop is there
    # By construction: 20 runs recorded, Table 2's 12 + 12 input frequencies.
    assert pm.n_runs == 20 and pm.arx is not None and pm.arx.omega.size == 24


# ---------------------------------------------------------------------- the RL agent
@pytest.mark.slow  # flies the shipped agent (about 20 s): make test-slow
def test_shipped_agent(comparison: PilotComparison, agent: Agent, agent_runs: Episode) -> None:
    """The shipped agent against its own policy, linearised at zero (noise-free runs)."""
    ag = comparison["agent"]
    assert ag.failures == {} and ag.status == "warning"
    assert agent_runs.metadata["settings"]["motion_cues"] is True
    assert ag.hpx_nonzero is True  # it observes roll rate and acceleration and uses them
    g, dt = _linearised_agent(agent)
    w = ag.fc.omega
    jw = 1j * w
    lin_pe = g[0] + g[1] * jw
    lin_px = -(g[2] * jw + g[3] * jw * (1 - np.exp(-jw * dt)) / dt)
    # FC on noise-free runs errs by its interpolation only: measured up to 7.8 % (Hpe) and
    # 31 % (Hpx) off the linearised policy at the 24 input frequencies, below the 24 % /
    # 41 % the default interpolation costs at most (README).
    assert_allclose(np.abs(ag.fc.Hpe), np.abs(lin_pe), rtol=0.1)
    assert_allclose(np.abs(ag.fc.Hpx), np.abs(lin_px), rtol=0.4)
    # The linearised PD law crosses beyond the 10 Hz ARX model's Nyquist frequency: every
    # estimate's crossover is extrapolated, and the FC points do not cross at all.
    lin = crossover_of(lambda w: (g[0] + g[1] * 1j * w) * hc_frf(w), (1.0, 1000.0))
    assert lin.omega_c > np.pi * 10.0
    assert np.abs(ag.fc.Hpe[-1] * hc_frf(w[-1])) > 5  # no crossing among the input frequencies
    assert np.isnan(ag.crossovers["fc"]["Hpe"].omega_c)
    assert ag.extrapolated["arx"]["Hpe"] and ag.extrapolated["fit"]["Hpe"]
    # Its gain lies above the fit's box for Kv: the fit must end on that bound.
    assert g[0] > FitSettings().bounds["Kv"][1]
    assert any("parameters on their bounds" in w_ and "Kv upper" in w_ for w_ in ag.warnings)
    # Noise-free, both methods' std are far below their biases: the bands cannot overlap at
    # most frequencies.
    assert ag.agreement["Hpe"] < 0.5


# --------------------------------------------------------------- failures recorded
@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")  # Km = 0: zero numerator
def test_a_pilot_that_cannot_be_identified_is_marked_failed(pilot_runs: Episode) -> None:
    two = pilot_runs.stacked()
    ft = two.ft[:2].copy()
    ft[1] = np.roll(ft[1], 100)  # the second run sees another target: cannot be averaged
    signals = {k: v[:2] for k, v in two.signals().items()}
    mixed = dataclasses.replace(two, **{**signals, "ft": ft})
    no_motion = simulate_pilot_model(20, remnant_ratio=0.1, params=PilotModelParameters(Km=0.0))
    result = compare_pilots([mixed, no_motion], ["mixed", "no motion"])
    bad, nm = result.pilots
    assert bad.status == "failed" and "same forcing functions" in bad.failures["average"]
    assert bad.reason.startswith("average: the runs have different ft")
    assert bad.fc is None and bad.arx is None and bad.fit is None
    # The failed pilot does not stop the next. No motion feedback: Hpx = 0, so |Hpx| > 2 std
    # at fewer than half of the frequencies (seeds 0-14: at most 42 % in FC and ARX alike).
    assert nm.failures == {} and nm.hpx_nonzero is False
    assert np.isnan(nm.crossovers["fit"]["Hpx"].omega_c)  # fitted Km ~ 0: |Hpx Hc| < 1
    rows = result.table()
    assert [r["status"] for r in rows] == ["failed", "warning"]  # Km = 0 is on its bound
    assert rows[0]["Kv"] is None and rows[0]["reason"] == bad.reason and rows[1]["reason"] is None
    d = json.loads(json.dumps(result.to_json_dict(), allow_nan=False))
    assert d["pilots"][0]["status"] == "failed" and d["pilots"][0]["reason"] == bad.reason
    assert f"- **mixed**: status: failed, reason: {bad.reason}" in result.to_markdown()


@pytest.mark.slow  # flies the shipped agent (about 20 s): make test-slow
def test_only_project_errors_mark_a_pilot_failed(agent_runs: Episode, monkeypatch) -> None:
    import mlid.compare.identify as identify

    def project_error(*args, **kwargs):
        raise InputError("FC cannot be formed\nhere")

    monkeypatch.setattr(identify, "fc_identify", project_error)
    monkeypatch.setattr(identify, "fit_pilot_model", project_error)  # keeps the test short
    p = compare_pilots([agent_runs], ["agent"]).pilots[0]
    assert p.status == "failed" and p.fc is None and p.arx is not None
    assert p.failures["fc"] == "FC cannot be formed\nhere"

    def bug(*args, **kwargs):
        raise ValueError("boom")

    monkeypatch.setattr(identify, "fc_identify", bug)
    with pytest.raises(ValueError, match="boom"):
        compare_pilots([agent_runs], ["agent"])


@pytest.mark.slow  # flies the shipped agent (about 20 s): make test-slow
def test_outputs(comparison: PilotComparison, tmp_path: Path) -> None:
    rows = comparison.table()
    assert [r["pilot"] for r in rows] == ["pilot model", "agent"]
    assert {"rms_e_rad", "Kv", "Kv_std", "Hpe_crossover_arx_rad_s", "agreement_Hpx"} <= set(rows[0])
    md = comparison.to_markdown()
    assert "| quantity | pilot model | agent |" in md and "(extrapolated)" in md
    assert "| status | ok | warning |" in md
    d = json.loads(json.dumps(comparison.to_json_dict(), allow_nan=False))
    assert d["pilots"][1]["crossover"]["fc"]["Hpe"]["crossover_rad_s"] is None  # no crossing
    assert len(d["pilots"][0]["arx"]["omega"]) == 24
    fig = comparison.bode(tmp_path / "bode.png")
    assert (tmp_path / "bode.png").read_bytes()[:4] == b"\x89PNG"
    assert len(fig.axes) == 4  # |Hpe|, |Hpx|, phase Hpe, phase Hpx
    labels = {text.get_text() for text in fig.axes[0].get_legend().get_texts()}
    assert labels == {"pilot model", "agent"}


# ---------------------------------------------------------------------- command line
def _args(files: list[str], out: Path, labels: str | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_compare_arguments(parser)
    argv = [*files, "--out", str(out), "--quiet"] + (["--labels", labels] if labels else [])
    return parser.parse_args(argv)


def test_mlid_compare_writes_three_files(
    comparison: PilotComparison, pilot_runs: Episode, agent_runs: Episode, tmp_path: Path
) -> None:
    a = str(pilot_runs.save(tmp_path / "model.npz"))
    b = str(agent_runs.save(tmp_path / "agent.npz"))
    out = tmp_path / "new" / "report"  # created
    assert run_compare(_args([a, b], out, "pilot model,PPO agent")) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES.values())  # no .part left
    d = json.loads((out / "compare.json").read_text())
    assert [p["label"] for p in d["pilots"]] == ["pilot model", "PPO agent"]
    assert d["pilots"][0]["source"] == a
    assert "| quantity | pilot model | PPO agent |" in (out / "compare.md").read_text()
    assert (out / "bode.png").read_bytes()[:4] == b"\x89PNG"
    # The .npz round trip is exact: the files give the figures of the episodes in memory.
    assert d["table"][0]["Kv"] == comparison.table()[0]["Kv"]
    assert (
        d["table"][1]["Hpe_crossover_arx_rad_s"]
        == (comparison.table()[1]["Hpe_crossover_arx_rad_s"])
    )
    assert run_compare(_args([b], out)) == 0  # default label: the file stem
    assert json.loads((out / "compare.json").read_text())["pilots"][0]["label"] == "agent"


def test_no_output_folder_is_left_when_compare_fails(
    comparison: PilotComparison, agent_runs: Episode, tmp_path: Path, monkeypatch
) -> None:
    import mlid.compare

    path = str(agent_runs.save(tmp_path / "a.npz"))
    out = tmp_path / "new" / "out"

    def bug(*args, **kwargs):
        raise ValueError("boom")

    monkeypatch.setattr(mlid.compare, "compare_pilots", bug)
    with pytest.raises(ValueError, match="boom"):
        run_compare(_args([path], out))
    assert not (tmp_path / "new").exists()  # DIR is made only when there is something to write
    # A write that fails half-way removes what this call wrote and the folders it made.
    monkeypatch.setattr(PilotComparison, "to_markdown", bug)
    with pytest.raises(ValueError, match="boom"):
        comparison.save(out)
    assert not (tmp_path / "new").exists()
    # In a folder that exists, files that were there stay.
    keep = tmp_path / "keep.txt"
    keep.write_text("x")
    with pytest.raises(ValueError, match="boom"):
        comparison.save(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz", "keep.txt"]


def test_bad_input_is_refused(pilot_runs: Episode, tmp_path: Path) -> None:
    ep = pilot_runs
    with pytest.raises(CompareError, match="at least 1 episode"):
        compare_pilots([])
    with pytest.raises(CompareError, match=r"2 label\(s\) for 1 pilot\(s\)"):
        compare_pilots([ep], ["a", "b"])
    with pytest.raises(CompareError, match="labels must be unique"):
        compare_pilots([ep, ep], ["a", "a"])
    with pytest.raises(CompareError, match="labels must be non-empty strings"):
        compare_pilots([ep], [" "])
    with pytest.raises(FileNotFoundError, match=r"no episode file at .*missing\.npz"):
        compare_pilots([tmp_path / "missing.npz"])
    with pytest.raises(TypeError, match=r"episodes\[0\] must be an Episode or a path"):
        compare_pilots([42])  # type: ignore[list-item]
    with pytest.raises(CompareError, match="arx_orders must be 5 integers"):
        compare_pilots([ep], arx_orders=(8, 8))
    with pytest.raises(CompareError, match="arx_rate must be a positive sample rate"):
        compare_pilots([ep], arx_rate=-1.0)
    with pytest.raises(CompareError, match="Kc must be a positive number"):
        compare_pilots([ep], Kc=float("nan"))
    assert issubclass(ForcingMismatchError, CompareError) and issubclass(CompareError, MlidError)


@pytest.mark.parametrize(
    ("given", "match"),
    [
        ({"files": []}, "at least 1 episode file"),
        ({"files": ["nope.npz"]}, r"no episode file at 'nope\.npz'"),
        ({"labels": "a,b"}, r"--labels gives 2 label\(s\) for 1 file\(s\)"),
        ({"files": ["a.npz", "a.npz"], "labels": "x,x"}, "--labels must be unique"),
        ({"arx_orders": "8,8"}, "--arx-orders expects 5 integers"),
        ({"arx_orders": "8,0,8,3,2"}, "NBE >= 1"),
        ({"arx_rate": "fast"}, "--arx-rate expects a rate"),
        ({"arx_rate": "-3"}, "--arx-rate must be a positive rate"),
        ({"out": "a.npz"}, "exists and is not a directory"),
        ({"out": "a.npz/sub"}, "'a.npz' is not a directory"),
    ],
)
def test_mlid_compare_refuses_bad_arguments(
    agent_runs: Episode, tmp_path: Path, monkeypatch, given: dict, match: str
) -> None:
    monkeypatch.chdir(tmp_path)
    agent_runs.save(tmp_path / "a.npz")
    args = argparse.Namespace(**{"files": ["a.npz"], "out": "out", "quiet": True, **given})
    with pytest.raises(CliError, match=match):
        run_compare(args)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz"]  # nothing written


def test_mlid_compare_help_names_the_papers_recipe(capsys) -> None:
    parser = argparse.ArgumentParser()
    add_compare_arguments(parser)
    with pytest.raises(SystemExit):
        parser.parse_args(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "8,8,8,3,2, validated for the seed paper's data" in text
    assert "default 10, validated for the seed paper's data" in text
    with pytest.raises(SystemExit):
        parser.parse_args(["--out", "x"])  # no files
