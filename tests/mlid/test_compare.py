"""compare_pilots and ``mlid compare``: the pilot model against the shipped RL agent.

Known answers: the Table 1 pilot's analytic open loops (``crossover_of`` on the pilot model's
FRF), the shipped agent's policy linearised at zero, the recipe's own pipeline
(``identify(episode, recipe)``: the same arrays, by construction of "one recipe"), the roots of
the ARX model's ``A(q)`` (unstable means a root outside the unit circle) and the rate rule
written out in the test. Figures the comparison produced once are pinned in
``tests/regression/test_compare_regression.py``, not here.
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
from identification.pipeline import identify
from identification.recipe import IdentificationSettings, RecipeError, load_recipe
from mlid.cli.common import CliError
from mlid.cli.compare import add_compare_arguments, run_compare
from mlid.compare import (
    DENSE_POINTS,
    FILES,
    CompareError,
    ForcingMismatchError,
    PilotComparison,
    compare_pilots,
    compare_recipe,
)
from tests.lab_trials import lab_trials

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
    # Tolerances from 30 seeds of this set-up (20 runs averaged, r = 0.1, the default recipe:
    # 10 Hz by the rate rule, structure by FPE, stable only): the ARX estimate on the dense
    # grid gave 2.041 +- 0.088 rad/s (std) and 37.8 +- 2.9 deg, the fitted model
    # 2.068 +- 0.020 rad/s and 35.4 +- 1.2 deg; each bound is about |bias| + 3 std of that
    # spread (truth 2.069 rad/s, 36.6 deg).
    arx, fit = pm.crossovers["arx"]["Hpe"], pm.crossovers["fit"]["Hpe"]
    assert_allclose(arx.omega_c, true_e.omega_c, atol=0.3)
    assert_allclose(arx.phase_margin_deg, true_e.phase_margin_deg, atol=10.0)
    assert_allclose(fit.omega_c, true_e.omega_c, atol=0.1)
    assert_allclose(fit.phase_margin_deg, true_e.phase_margin_deg, atol=5.0)
    # Hpx Hc: the fitted model gave 1.062 +- 0.022 rad/s over the 30 seeds (|bias| + 3 std).
    assert_allclose(pm.crossovers["fit"]["Hpx"].omega_c, true_x.omega_c, atol=0.08)
    # True crossovers lie inside the input band (0.38-16.3 rad/s, Table 2): not extrapolated.
    assert not any(pm.extrapolated["arx"].values())
    # Two unbiased estimates with Gaussian errors would agree within 2 combined std at about
    # 95 % of the frequencies; FC's interpolation bias lowers that: 42-96 % over the 30
    # seeds (mean 73 % for Hpe, 69 % for Hpx) with the default recipe's circular FC
    # variance (with the paper's reading of Eqs. 5, 7, about twice as large, seeds 0-5 gave
    # 79-92 %). 40 % lies below the lowest seen.
    assert pm.agreement["Hpe"] >= 0.4 and pm.agreement["Hpx"] >= 0.4
    assert pm.hpx_nonzero is True  # Table 1: Km = 0.27, the motion loop is there
    # By construction: 20 runs recorded, Table 2's 12 + 12 input frequencies.
    assert pm.n_runs == 20 and pm.arx is not None and pm.arx.omega.size == 24


# ---------------------------------------------------------------------- the RL agent
@pytest.mark.slow  # flies the shipped agent (about 20 s): make test-slow
def test_shipped_agent(comparison: PilotComparison, agent: Agent, agent_runs: Episode) -> None:
    """The shipped agent against its own policy, linearised at zero (noise-free runs)."""
    ag = comparison["agent"]
    assert ag.status == "failed" and "unstable" in ag.failures["arx"]
    assert agent_runs.metadata["settings"]["motion_cues"] is True
    assert ag.hpx_nonzero is True  # it observes roll rate and acceleration and uses them (FC)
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
    # The linearised PD law crosses far above the input band, and the FC points do not
    # cross at all.
    lin = crossover_of(lambda w: (g[0] + g[1] * 1j * w) * hc_frf(w), (1.0, 1000.0))
    assert lin.omega_c > np.pi * 10.0
    assert np.abs(ag.fc.Hpe[-1] * hc_frf(w[-1])) > 5  # no crossing among the input frequencies
    assert np.isnan(ag.crossovers["fc"]["Hpe"].omega_c)
    # Noise-free runs of a very high-gain law: no structure of the default recipe's grid
    # gives a stable ARX model (the search rejects every candidate it tries), so the
    # comparison says "unstable" and derives nothing from it. Known answer: the model
    # identify() fits has a root of A(q) outside the unit circle.
    model = identify(agent_runs, compare_recipe(None)).arx.model
    assert np.max(np.abs(np.roots(np.reshape(model.A, -1)))) > 1
    assert ag.arx_stable is False and set(ag.failures) == {"arx"}
    assert ag.fit is None and "arx" not in ag.crossovers and ag.agreement["Hpe"] is None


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
    # With the default recipe, seeds 0-14: FC 33-62 %, ARX 0-100 %; both above half at seeds
    # 2, 8, 12, 13 (a false "non-zero" there: ARX's errors are correlated over frequency),
    # not at seed 0.
    assert nm.failures == {} and nm.hpx_nonzero is False
    assert np.isnan(nm.crossovers["fit"]["Hpx"].omega_c)  # fitted Km ~ 0: |Hpx Hc| < 1
    rows = result.table()
    assert [r["status"] for r in rows] == ["failed", "warning"]  # Km = 0 is on its bound
    assert rows[0]["Kv"] is None and rows[0]["reason"] == bad.reason and rows[1]["reason"] is None
    d = json.loads(json.dumps(result.to_json_dict(), allow_nan=False))
    assert d["pilots"][0]["status"] == "failed" and d["pilots"][0]["reason"] == bad.reason
    assert f"- **mixed**: status: failed, reason: {bad.reason}" in result.to_markdown()


def test_only_project_errors_mark_a_pilot_failed(pilot_runs: Episode, monkeypatch) -> None:
    """One method's project error costs that method only; any other exception propagates."""
    import mlid.compare.identify as steps

    real = steps.identify

    def fc_fails(episode, recipe=None, **kw):
        if "fc" in recipe.methods:
            raise InputError("FC cannot be formed\nhere")
        return real(episode, recipe, **kw)

    monkeypatch.setattr(steps, "identify", fc_fails)

    def no_fit(*args, **kwargs):
        raise InputError("no fit here")

    monkeypatch.setattr(steps, "fit_pilot_model", no_fit)  # keeps the test short
    p = compare_pilots([pilot_runs], ["pm"]).pilots[0]
    assert p.status == "failed" and p.fc is None and p.arx is not None
    assert p.failures["fc"] == "FC cannot be formed\nhere" and "arx" not in p.failures
    # The ARX estimate tried alone is the one identify gives with ARX alone.
    alone = real(pilot_runs, compare_recipe(None).replace(methods=("arx",)))
    np.testing.assert_array_equal(p.arx.Hpe, alone.arx.estimate.Hpe)

    def bug(*args, **kwargs):
        raise ValueError("boom")

    monkeypatch.setattr(steps, "identify", bug)
    with pytest.raises(ValueError, match="boom"):
        compare_pilots([pilot_runs], ["pm"])


# ------------------------------------------------------------------------ the recipe
def test_compare_reports_the_numbers_of_identify(pilot_runs: Episode, tmp_path: Path) -> None:
    """One recipe, the same numbers: compare's FC and ARX are identify()'s, array for array."""
    recipe = IdentificationSettings.default().replace(average=True)
    result = compare_pilots([pilot_runs], ["pm"], recipe=recipe)
    p = result.pilots[0]
    ref = identify(pilot_runs, recipe)
    for name in ("omega", "Hpe", "Hpx", "std_mag_Hpe", "std_mag_Hpx"):
        np.testing.assert_array_equal(getattr(p.arx, name), getattr(ref.arx.estimate, name))
        np.testing.assert_array_equal(getattr(p.fc, name), getattr(ref.fc, name))
    np.testing.assert_array_equal(p.fc.omega, p.arx.omega)  # both at the input frequencies
    assert p.arx.settings["recipe_key"] == recipe.key() == result.settings["recipe_key"]
    assert result.settings["recipe"] == recipe.to_dict() and result.recipe == recipe
    # Recorded in compare.json, which reads back as the same recipe.
    result.save(tmp_path)
    d = json.loads((tmp_path / "compare.json").read_text())
    assert d["recipe_key"] == recipe.key() and d["settings"]["recipe"] == recipe.to_dict()
    assert load_recipe(str(tmp_path / "compare.json")).key() == recipe.key()
    assert f"`{recipe.name}` (key `{recipe.key()[:12]}`" in result.to_markdown()
    # The rate rule on these records (100 Hz, 81.92 s, inputs up to 16.3 rad/s): the lowest
    # integer decimation d with Nyquist 50/d Hz >= 1.9 x 16.3 / (2 pi) and >= 800 samples.
    band_hz = float(p.arx.omega.max()) / (2 * np.pi)
    d = max(
        k for k in range(1, 101) if 50.0 / k >= 1.9 * band_hz and pilot_runs.n_samples / k >= 800
    )
    assert p.arx_rate_hz == pytest.approx(100.0 / d) and p.arx_rate_hz == 10.0


def test_a_recipe_that_does_not_average_is_averaged() -> None:
    r = compare_recipe(None)
    assert r.average and r.name == "default+average"
    assert r.replace(average=False, name="default") == IdentificationSettings.default()
    given = IdentificationSettings.paper().replace(average=True)
    assert compare_recipe(given) is given
    assert compare_recipe("paper").arx_rate == 10.0
    with pytest.raises(RecipeError, match="expected one of"):
        compare_recipe("fast")


def test_dense_grid_is_the_same_model(pilot_runs: Episode) -> None:
    """Compare's dense curve is the model of the estimate at the input frequencies; with
    ``frequencies="dense"`` it is the recipe's own dense estimate."""
    p = compare_pilots([pilot_runs], ["pm"]).pilots[0]
    ref = identify(pilot_runs, compare_recipe(None)).arx
    w = p.arx_dense.omega
    assert w.size == DENSE_POINTS
    assert_allclose(w[-1], 0.99 * np.pi / ref.episode.dt, rtol=1e-12)  # rounding of geomspace
    Hpe, Hpx = ref.model.frf(w)
    np.testing.assert_array_equal(p.arx_dense.Hpe, np.reshape(Hpe, -1))
    np.testing.assert_array_equal(p.arx_dense.Hpx, np.reshape(Hpx, -1))
    dense = compare_recipe(None).replace(frequencies="dense")
    q = compare_pilots([pilot_runs], ["pm"], recipe=dense).pilots[0]
    ref_d = identify(pilot_runs, dense).arx.dense
    np.testing.assert_array_equal(q.arx_dense.omega, ref_d.omega)
    np.testing.assert_array_equal(q.arx_dense.Hpe, ref_d.Hpe)
    np.testing.assert_array_equal(q.arx.Hpe, p.arx.Hpe)  # the same estimate at the inputs


@pytest.mark.filterwarnings("ignore")  # the lab trials' fits may warn about their bounds
def test_unstable_arx_shows_as_unstable_not_as_numbers(tmp_path: Path) -> None:
    """The paper's recipe (10 Hz, scipy's filter, any stability) on 60 Hz lab trials gives
    unstable ARX models; the default recipe gives stable ones at 20 Hz."""
    trials = lab_trials(4, plant="integrator", seed=0).episode
    paper = IdentificationSettings.paper().replace(window="last-periods", average=True)
    result = compare_pilots([trials, trials], ["paper", "default"], recipe=paper)
    p = result.pilots[0]
    # Known answer: the model identify() fits has a root of A(q) outside the unit circle.
    model = identify(trials, paper).arx.model
    assert np.max(np.abs(np.roots(np.reshape(model.A, -1)))) > 1
    assert p.arx_stable is False and p.status == "failed" and "unstable" in p.failures["arx"]
    assert bool(np.all(p.arx.flags["unstable"])) and np.all(np.isnan(p.arx.Hpe))
    assert p.fit is None and p.arx_dense is None and "arx" not in p.crossovers
    assert p.agreement == {"Hpe": None, "Hpx": None} and "arx" not in p.hpx_z
    row = result.table()[0]
    assert row["arx_stable"] is False and row["vaf_arx_percent"] is None and row["Kv"] is None
    md = result.to_markdown()
    assert "| ARX model stable | no | no |" in md
    assert "| VAF of the ARX model, Eq. (A3) [%] | unstable (ARX) |" in md
    assert "| Kv [-] | unstable (ARX) |" in md
    d = json.loads(json.dumps(result.to_json_dict(), allow_nan=False))
    assert d["pilots"][0]["arx_stable"] is False and set(d["pilots"][0]["arx"]["Hpe"]["re"]) == {
        None
    }
    fig = result.bode()
    assert "ARX unstable for paper, default" in fig.get_suptitle()
    # The default recipe on the same trials: 20 Hz (the rate rule: 60 Hz / 3, 800 samples in
    # the 40 s window), a stable model, FC and ARX at the same frequencies.
    window = IdentificationSettings.default().replace(window="last-periods")
    q = compare_pilots([trials], ["default"], recipe=window).pilots[0]
    assert q.arx_stable is True and q.arx_rate_hz == 20.0 and q.failures == {}
    np.testing.assert_array_equal(q.fc.omega, q.arx.omega)


def test_removed_keywords_name_the_recipe_field(pilot_runs: Episode) -> None:
    with pytest.raises(CompareError, match=r"use recipe=.*replace\(arx_orders=\.\.\.\)"):
        compare_pilots([pilot_runs], arx_orders=(8, 8, 8, 3, 2))
    with pytest.raises(CompareError, match=r"replace\(arx_rate=\.\.\.\)"):
        compare_pilots([pilot_runs], arx_rate=10.0)
    with pytest.raises(CompareError, match=r"replace\(fit=\.\.\.\)"):
        compare_pilots([pilot_runs], fit_settings=FitSettings())
    with pytest.raises(TypeError, match="unexpected keyword argument 'rate'"):
        compare_pilots([pilot_runs], rate=10.0)


@pytest.mark.slow  # flies the shipped agent (about 20 s): make test-slow
def test_outputs(comparison: PilotComparison, tmp_path: Path) -> None:
    rows = comparison.table()
    assert [r["pilot"] for r in rows] == ["pilot model", "agent"]
    assert {"rms_e_rad", "Kv", "Kv_std", "Hpe_crossover_arx_rad_s", "agreement_Hpx"} <= set(rows[0])
    md = comparison.to_markdown()
    assert "| quantity | pilot model | agent |" in md and "unstable (ARX)" in md
    assert "| status | ok | failed |" in md and "| ARX model stable | yes | no |" in md
    d = json.loads(json.dumps(comparison.to_json_dict(), allow_nan=False))
    assert d["pilots"][1]["crossover"]["fc"]["Hpe"]["crossover_rad_s"] is None  # no crossing
    assert len(d["pilots"][0]["arx"]["omega"]) == 24
    fig = comparison.bode(tmp_path / "bode.png")
    assert (tmp_path / "bode.png").read_bytes()[:4] == b"\x89PNG"
    assert len(fig.axes) == 4  # |Hpe|, |Hpx|, phase Hpe, phase Hpx
    labels = {text.get_text() for text in fig.axes[0].get_legend().get_texts()}
    assert labels == {"pilot model"}  # the agent's ARX model is unstable: not drawn
    assert "ARX unstable for agent" in fig.get_suptitle()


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
        d["table"][0]["Hpe_crossover_arx_rad_s"]
        == (comparison.table()[0]["Hpe_crossover_arx_rad_s"])
    )
    assert d["table"][1]["arx_stable"] is False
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
    with pytest.raises(RecipeError, match="does not exist"):
        compare_pilots([ep], recipe=str(tmp_path / "none.json"))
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
        ({"arx_orders": "8,8,8,3,2"}, r"--arx-orders was removed.*\"arx_orders\".*--recipe"),
        ({"arx_rate": "10"}, r"--arx-rate was removed.*\"arx_rate\" in a recipe \.json"),
        ({"recipe": "fast"}, r"--recipe: recipe 'fast': expected one of \['default', 'paper'\]"),
        ({"recipe": "none.json"}, r"--recipe: recipe file 'none\.json' does not exist"),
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


def test_mlid_compare_help_names_the_recipe(capsys) -> None:
    parser = argparse.ArgumentParser()
    add_compare_arguments(parser)
    with pytest.raises(SystemExit):
        parser.parse_args(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--recipe NAME|FILE.json" in text and "(default: default)" in text
    assert "--arx-orders" not in text and "--arx-rate" not in text  # removed, hidden
    with pytest.raises(SystemExit):
        parser.parse_args(["--out", "x"])  # no files


def test_mlid_compare_recipe(pilot_runs: Episode, tmp_path: Path, capsys) -> None:
    """``--recipe paper`` and ``--recipe FILE.json`` identify with that recipe, recorded."""
    a = str(pilot_runs.save(tmp_path / "model.npz"))
    parser = argparse.ArgumentParser()
    add_compare_arguments(parser)
    args = parser.parse_args([a, "--out", str(tmp_path / "p"), "--recipe", "paper"])
    assert run_compare(args) == 0
    d = json.loads((tmp_path / "p" / "compare.json").read_text())
    paper = compare_recipe("paper")
    assert d["recipe_key"] == paper.key() and d["settings"]["recipe_name"] == "paper+average"
    assert "recipe paper+average" in capsys.readouterr().out
    mine = IdentificationSettings.default().replace(name="mine", max_order=4, average=True)
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(mine.to_dict()))
    args = parser.parse_args([a, "--out", str(tmp_path / "m"), "--recipe", str(path), "--quiet"])
    assert run_compare(args) == 0
    d = json.loads((tmp_path / "m" / "compare.json").read_text())
    assert d["recipe_key"] == mine.key()
    orders = d["pilots"][0]["arx"]["settings"]["orders"]
    values = list(orders.values()) if isinstance(orders, dict) else orders
    assert max(values[:3]) <= 4  # the file's grid: orders up to 4
    # The numbers of identify() with that recipe, through the .npz round trip.
    ref = identify(Episode.load(a), mine)
    assert (
        d["pilots"][0]["arx"]["Hpe"]
        == json.loads(json.dumps(ref.arx.estimate.to_json_dict()))["Hpe"]
    )


def test_cli_compare_reads_other_column_names_and_the_plant(tmp_path: Path, capsys) -> None:
    """A lab CSV with its own column names (--columns) and an integrator plant (--plant): the
    crossover of the fitted model is that of the recipe's 1.5/s (known by construction)."""
    from mlid.cli import main
    from tests.lab_trials import write_csv

    lt = lab_trials(1, plant="integrator", seed=3)
    path = write_csv(tmp_path / "lab.csv", lt.episode)
    text = path.read_text().replace("t,ft,fd,e,u,x", "time,ref,dist,err,stick,roll", 1)
    path.write_text(text)
    out = tmp_path / "cmp"
    argv = ["compare", str(path), "--out", str(out), "--quiet", "--plant", "integrator,1.5"]
    argv += ["--columns", "t=time,ft=ref,fd=dist,e=err,u=stick,x=roll"]
    assert main(argv) == 0
    d = json.loads((out / "compare.json").read_text())
    assert d["recipe"]["plant"] == "integrator" and d["recipe"]["Kc"] == 1.5
    assert "`Hc = 1.5/s`" in (out / "compare.md").read_text()


def test_cli_compare_fails_when_every_pilot_fails(tmp_path: Path, capsys) -> None:
    """The paper recipe takes a 45 s lab trial as given: FC sees leakage, every pilot fails:
    exit status 2 with one line naming the reason (the report is still written)."""
    from mlid.cli import main

    lt = lab_trials(2, plant="integrator", seed=3)
    path = lt.episode.save(tmp_path / "lab.npz")
    out = tmp_path / "cmp"
    with pytest.raises(SystemExit) as exc:
        main(["compare", str(path), "--out", str(out), "--recipe", "paper", "--quiet"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("mlid: error: no pilot could be identified") and "leakage" in err
    assert (out / "compare.md").exists()
