"""compare_pilots and ``mlid compare``: the pilot model against the shipped RL agent (issue 5)."""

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
from mlid.cli.compare import add_compare_arguments, run_compare
from mlid.compare import (
    FILES,
    PilotComparison,
    compare_pilots,
)

#: Table 1 pilot's open loops (continuous, crossover_of): Hpe Hc 2.0695 rad/s, 36.60 deg;
#: Hpx Hc 1.0598 rad/s.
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
def test_pilot_model_crossover_and_agreement(comparison: PilotComparison) -> None:
    pm = comparison["pilot model"]
    assert pm.status == "ok", (pm.failures, pm.warnings)
    true_e = crossover_of(lambda w: TRUE.Hpe(w) * hc_frf(w))
    assert_allclose([true_e.omega_c, true_e.phase_margin_deg], [2.069, 36.6], atol=0.01)
    # Tolerances from 30 seeds of this set-up (20 runs averaged, r = 0.1, ARX (8,8,8,3,2) at
    # 10 Hz): the ARX estimate on the dense grid gives 2.055 +- 0.081 rad/s (std) and
    # 37.5 +- 2.3 deg, the fitted model 2.066 +- 0.030 rad/s and 36.2 +- 1.0 deg; the bounds
    # are about |bias| + 3 std. Seed 0: 2.017 rad/s, 36.2 deg (ARX); 2.048 rad/s, 35.0 deg.
    arx, fit = pm.crossovers["arx"]["Hpe"], pm.crossovers["fit"]["Hpe"]
    assert_allclose(arx.omega_c, true_e.omega_c, atol=0.25)
    assert_allclose(arx.phase_margin_deg, true_e.phase_margin_deg, atol=8.0)
    assert_allclose(fit.omega_c, true_e.omega_c, atol=0.1)
    assert_allclose(fit.phase_margin_deg, true_e.phase_margin_deg, atol=3.5)
    # Hpx Hc: the fitted model gives 1.055 +- 0.023 rad/s over the 30 seeds.
    assert_allclose(pm.crossovers["fit"]["Hpx"].omega_c, 1.0598, atol=0.08)
    assert not any(pm.extrapolated["arx"].values())
    # FC and ARX agree within 2 combined std at 71-100 % of the 24 input frequencies over the
    # 30 seeds (mean 85 % for Hpe, 84 % for Hpx; seed 0: 79 %, 79 %). FC's interpolation bias
    # (README: up to 24 % / 41 % noise-free) is what fails the others.
    assert pm.agreement["Hpe"] >= 0.6 and pm.agreement["Hpx"] >= 0.6
    assert pm.hpx_nonzero is True
    assert pm.rms_e == pytest.approx(0.0717, abs=0.003)  # 0.067-0.072 rad over the seeds
    assert pm.n_runs == 20 and pm.arx is not None and pm.arx.omega.size == 24


# ---------------------------------------------------------------------- the RL agent
def test_shipped_agent(comparison: PilotComparison, agent: Agent, agent_runs: Episode) -> None:
    # Measured (seed 0, 5 identical runs, ARX (8,8,8,3,2) at 10 Hz):
    #   RMS e 0.000195 rad (pilot model 0.0717 rad: 367 times smaller), RMS u 0.147 (0.117).
    #   Hpe is a PD law: 555 + 39.2 s control units per rad (policy gradient at zero), so
    #   |Hpe Hc| is still 12.6 at the highest input frequency (16.3 rad/s): the FC points do
    #   not cross; the linearised policy crosses at 157 rad/s with 85 deg phase margin,
    #   beyond even the ARX model's Nyquist frequency (31.4 rad/s). The ARX estimate on the
    #   dense grid crosses at 25.6 rad/s, 23.3 deg and the fitted model at 64.7 rad/s,
    #   -24.7 deg: both extrapolated and flagged so.
    #   Hpx Hc: 0.80 rad/s, 80.5 deg (ARX), 0.59 rad/s, 104 deg (fit), 0.55 rad/s, 83 deg
    #   (FC points); linearised policy 0.60 rad/s, 86 deg.
    #   Hpx is non-zero (|Hpx| > 2 std at 24/24 frequencies in FC and ARX): the agent
    #   observes the roll rate and acceleration (motion_cues) and uses them.
    #   FC and ARX agree within 2 combined std at 2/24 (Hpe) and 11/24 (Hpx) frequencies:
    #   noise-free, both stds are tiny next to the methods' biases (FC's interpolation,
    #   ARX's unstable A(q): its simulation diverges, VAF not finite).
    #   The pilot-model fit ends on the bounds Kv = 100 (upper), tau_v = 0, omega_nm = 40
    #   (upper): a 555-gain, zero-delay pilot lies outside the model's box (VAF 64 / 70 %).
    pm, ag = comparison["pilot model"], comparison["agent"]
    assert ag.failures == {} and ag.status == "warning"
    assert ag.rms_e < 0.01 * pm.rms_e
    assert agent_runs.metadata["settings"]["motion_cues"] is True
    assert ag.hpx_nonzero is True
    # The known answer: the policy linearised at zero. FC (noise-free, interpolation only)
    # is within 7.8 % of it for Hpe and 31 % for Hpx at the 24 input frequencies (README:
    # the default interpolation alone costs up to 24 % / 41 %).
    g, dt = _linearised_agent(agent)
    w = ag.fc.omega
    jw = 1j * w
    lin_pe = g[0] + g[1] * jw
    lin_px = -(g[2] * jw + g[3] * jw * (1 - np.exp(-jw * dt)) / dt)
    assert_allclose(np.abs(ag.fc.Hpe), np.abs(lin_pe), rtol=0.1)
    assert_allclose(np.abs(ag.fc.Hpx), np.abs(lin_px), rtol=0.4)
    lin = crossover_of(lambda w: (g[0] + g[1] * 1j * w) * hc_frf(w), (1.0, 1000.0))
    assert lin.omega_c > np.pi * 10.0  # beyond the 10 Hz ARX model's Nyquist frequency
    assert np.abs(ag.fc.Hpe[-1] * hc_frf(w[-1])) > 5  # no crossing among the input frequencies
    assert np.isnan(ag.crossovers["fc"]["Hpe"].omega_c)
    assert ag.extrapolated["arx"]["Hpe"] and ag.extrapolated["fit"]["Hpe"]
    assert any("parameters on their bounds" in w_ and "Kv upper" in w_ for w_ in ag.warnings)
    assert ag.agreement["Hpe"] < 0.5  # noise-free: the bands are far narrower than the biases


# ------------------------------------------------------------------ failures recorded
@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")  # Km = 0: zero numerator
def test_failing_pilots_do_not_stop_the_comparison(pilot_runs: Episode) -> None:
    no_motion = simulate_pilot_model(20, remnant_ratio=0.1, params=PilotModelParameters(Km=0.0))
    two = pilot_runs.stacked()
    ft = two.ft[:2].copy()
    ft[1] = np.roll(ft[1], 100)  # the second run sees another target: cannot be averaged
    signals = {k: v[:2] for k, v in two.signals().items()}
    mixed = dataclasses.replace(two, **{**signals, "ft": ft})
    result = compare_pilots([no_motion, mixed, pilot_runs], ["no motion", "mixed", "model"])
    nm, bad, ok = result.pilots
    # No motion feedback: Hpx = 0, and 2 (FC) / 6 (ARX) of the 24 frequencies have
    # |Hpx| > 2 std (seed 0; seeds 0-14 give at most 42 % in both, see mlid.compare).
    assert nm.hpx_nonzero is False and nm.failures == {}
    assert np.isnan(nm.crossovers["fit"]["Hpx"].omega_c)  # |Hpx Hc| never reaches 1
    assert bad.status == "failed" and "same forcing functions" in bad.failures["average"]
    assert bad.fc is None and bad.arx is None and bad.fit is None
    assert ok.status == "ok"
    rows = result.table()
    assert [r["status"] for r in rows] == ["warning", "failed", "ok"]
    assert rows[1]["Kv"] is None and "average" in rows[1]["failures"]
    json.dumps(result.to_json_dict(), allow_nan=False)
    assert "**mixed** (average)" in result.to_markdown()


def test_outputs(comparison: PilotComparison, tmp_path: Path) -> None:
    rows = comparison.table()
    assert [r["pilot"] for r in rows] == ["pilot model", "agent"]
    assert {"rms_e_rad", "Kv", "Kv_std", "Hpe_crossover_arx_rad_s", "agreement_Hpx"} <= set(rows[0])
    md = comparison.to_markdown()
    assert "| quantity | pilot model | agent |" in md and "(extrapolated)" in md
    d = json.loads(json.dumps(comparison.to_json_dict(), allow_nan=False))
    assert d["pilots"][1]["crossover"]["fc"]["Hpe"]["crossover_rad_s"] is None
    assert len(d["pilots"][0]["arx"]["omega"]) == 24
    fig = comparison.bode(tmp_path / "bode.png")
    assert (tmp_path / "bode.png").stat().st_size > 10_000
    assert len(fig.axes) == 4


# ---------------------------------------------------------------------- command line
def _args(files: list[str], out: Path, labels: str | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_compare_arguments(parser)
    argv = [*files, "--out", str(out), "--quiet"] + (["--labels", labels] if labels else [])
    return parser.parse_args(argv)


def test_mlid_compare_writes_three_files(
    pilot_runs: Episode, agent_runs: Episode, tmp_path: Path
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
    # Files identified from disk give the same figures as the episodes in memory.
    again = compare_pilots([pilot_runs])
    assert d["table"][0]["Kv"] == pytest.approx(again.table()[0]["Kv"], rel=1e-9)
    assert run_compare(_args([a], out)) == 0  # default label: the file stem
    assert json.loads((out / "compare.json").read_text())["pilots"][0]["label"] == "model"


def test_bad_input_is_refused(pilot_runs: Episode, tmp_path: Path) -> None:
    ep = pilot_runs
    with pytest.raises(ValueError, match="at least 1 episode"):
        compare_pilots([])
    with pytest.raises(ValueError, match=r"2 label\(s\) for 1 pilot\(s\)"):
        compare_pilots([ep], ["a", "b"])
    with pytest.raises(ValueError, match="labels must be unique"):
        compare_pilots([ep, ep], ["a", "a"])
    with pytest.raises(FileNotFoundError, match=r"no episode file at .*missing\.npz"):
        compare_pilots([tmp_path / "missing.npz"])
    with pytest.raises(TypeError, match=r"episodes\[0\] must be an Episode or a path"):
        compare_pilots([42])  # type: ignore[list-item]
    with pytest.raises(ValueError, match="arx_orders must be 5 integers"):
        compare_pilots([ep], arx_orders=(8, 8))
    with pytest.raises(ValueError, match="arx_rate must be a positive sample rate"):
        compare_pilots([ep], arx_rate=-1.0)
    path = str(ep.save(tmp_path / "a.npz"))
    out = tmp_path / "out"
    with pytest.raises(ValueError, match="at least 1 episode file"):
        run_compare(argparse.Namespace(files=[], out=str(out)))
    with pytest.raises(FileNotFoundError, match=r"no episode file at .*nope\.npz"):
        run_compare(_args([path, str(tmp_path / "nope.npz")], out))
    with pytest.raises(ValueError, match=r"--labels gives 2 label\(s\) for 1 file\(s\)"):
        run_compare(_args([path], out, "a,b"))
    with pytest.raises(ValueError, match="--arx-orders expects 5 integers"):
        run_compare(argparse.Namespace(files=[path], out=str(out), arx_orders="8,8"))
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(ValueError, match="exists and is not a directory"):
        run_compare(_args([path], blocker))
    with pytest.raises(ValueError, match="cannot write there"):
        run_compare(_args([path], blocker / "sub"))
    assert not out.exists()  # nothing written before the inputs were checked
    parser = argparse.ArgumentParser()
    add_compare_arguments(parser)
    with pytest.raises(SystemExit):
        parser.parse_args(["--out", str(out)])  # no files
