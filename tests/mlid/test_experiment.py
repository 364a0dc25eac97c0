"""mlid.experiment: the protocol file, its refusals, the repeated-measures ANOVA, recorded
subjects end to end, and the command line (fast tests; the shipped protocol is in
test_experiment_sec6.py, slow)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from mlid.experiment import ProtocolError, load_protocol, rm_anova
from mlid.experiment.runner import build_task, true_parameters

SEC6 = Path(__file__).parents[2] / "protocols" / "sec6.toml"

PARAMS = (
    "Kv = 0.2\ntau_vl = 1.2\ntau_v = 0.2\nKm = 2.0\ntau_m = 0.25\nzeta_nm = 0.25\nomega_nm = 9.0\n"
)


def _protocol(tmp_path: Path, body: str, name: str = "p.toml") -> Path:
    path = tmp_path / name
    path.write_text(body)
    return path


def _minimal(extra_condition: str = "", extra_subject: str = "", extra_exp: str = "") -> str:
    return (
        f"[experiment]\ntrials = 2\n{extra_exp}\n"
        f'[[conditions]]\nname = "A"\n{extra_condition}\n'
        f'[[subjects]]\nname = "S1"\nkind = "pilot-model"\n{extra_subject}\n'
        f"[subjects.parameters.A]\n{PARAMS}"
    )


# ------------------------------------------------------------------------------ protocol
def test_shipped_protocol_is_the_papers_design() -> None:
    p = load_protocol(SEC6)
    assert p.trials == 10 and len(p.subjects) == 4 and len(p.conditions) == 4
    by = {c.name: c for c in p.conditions}
    # Sec. VI.A: the disturbance task scales the target by a half, the target task the
    # disturbance; half motion is a motion gain of 0.5.
    assert (by["DF"].target_scale, by["DF"].disturbance_scale, by["DF"].motion_gain) == (0.5, 1, 1)
    assert (by["TR"].target_scale, by["TR"].disturbance_scale, by["TR"].motion_gain) == (
        1,
        0.5,
        0.5,
    )
    s1 = p.subject("S1")
    # S1 is the ARX column of Table 4; the truth under half motion is Km x 0.5 on the felt
    # motion's 3.92, i.e. Table 4's identified 1.96 (exact arithmetic, hence 1e-12).
    truth = true_parameters(p, s1, by["DR"])
    assert truth is not None
    assert_allclose(truth.fit_vector(), [0.24, 1.32, 0.20, 1.96, 0.26, 0.19, 7.93], rtol=1e-12)
    full = true_parameters(p, s1, by["DF"])
    assert full is not None
    assert_allclose(full.fit_vector(), [0.18, 1.18, 0.20, 1.98, 0.23, 0.28, 9.42], rtol=1e-12)


def test_every_subject_keeps_table4s_motion_direction() -> None:
    # The design claim of the file: Kv higher, zeta_nm and omega_nm lower with reduced motion.
    p = load_protocol(SEC6)
    for s in p.subjects:
        full, red = s.parameters["full"], s.parameters["reduced"]
        assert red.Kv > full.Kv and red.zeta_nm < full.zeta_nm and red.omega_nm < full.omega_nm


def test_scale_factors_reach_the_task() -> None:
    # The flown forcing functions carry the scale factors exactly (a multiplication).
    from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET
    from mlid_env.task import TrackingTask

    assert "target_scale" in {f.name for f in dataclasses.fields(TrackingTask)}
    p = load_protocol(SEC6)
    dist = build_task(p, p.condition("DR"))
    targ = build_task(p, p.condition("TF"))
    assert_allclose(dist.target_forcing.amplitude, 0.5 * PAPER_TARGET.amplitude, rtol=0)
    assert_allclose(dist.disturbance_forcing.amplitude, PAPER_DISTURBANCE.amplitude, rtol=0)
    assert_allclose(targ.disturbance_forcing.amplitude, 0.5 * PAPER_DISTURBANCE.amplitude, rtol=0)
    assert dist.motion_gain == 0.5 and targ.motion_gain == 1.0


@pytest.mark.parametrize(
    ("body", "match"),
    [
        ("[experiment]\ntrials = 2\n", r"p\.toml: \[conditions\] the protocol needs"),
        (_minimal(extra_exp="trails = 3"), r"p\.toml: \[experiment\] unknown key 'trails'"),
        (
            _minimal().replace("trials = 2", 'trials = "ten"'),
            r"\[experiment\] trials must be an integer",
        ),
        (_minimal().replace("trials = 2", "trials = 0"), r"trials must be >= 1"),
        (_minimal("motion_gain = 3.0"), r"\[conditions 'A'\] motion_gain must be in \[0, 2\]"),
        (_minimal("target_scale = 0"), r"\[conditions 'A'\] target_scale must be > 0"),
        (_minimal("colour = 1"), r"\[conditions 1\] unknown key 'colour'"),
        (_minimal('plant = { kind = "triple" }'), r"\[conditions 'A' plant\] kind must be one"),
        (_minimal('plant = { kind = "integrator-lag" }'), r"integrator-lag needs 'a'"),
        (
            _minimal("washout = { order = 3, gain = 1.0, break_omega = 0.5 }"),
            r"washout order must be 1 or 2",
        ),
        (_minimal().replace('kind = "pilot-model"', 'kind = "robot"'), r"kind must be one of"),
        (_minimal().replace("Km = 2.0\n", ""), r"parameters\.A\] missing the parameters \['Km'\]"),
        (_minimal().replace("zeta_nm = 0.25", "zeta_nm = -1"), r"parameters\.A\]"),
        (_minimal('parameter_set = "B"'), r"no parameter set 'B' \(condition 'A'\)"),
        (_minimal(extra_exp='figure_condition = "Z"'), r"figure_condition 'Z' is not a condition"),
        (_minimal() + '[[conditions]]\nname = "A"\n', r"\[conditions\] the name 'A' is used twice"),
        (
            _minimal()
            .replace('name = "A"', 'name = "a/b"')
            .replace("parameters.A", "parameters.x"),
            r"name 'a/b'",
        ),
        ("[experiment\n", r"p\.toml: not a valid TOML file"),
        (_minimal() + "[extra]\n", r"\[top level\] unknown tables \['extra'\]"),
        (
            _minimal() + "[recipe]\nmax_ordre = 12\n",
            r"p\.toml: \[recipe\]: unknown recipe field\(s\) \['max_ordre'\]",
        ),
        (
            _minimal() + "[recipe]\nmax_order = 0\n",
            r"p\.toml: \[recipe\]: recipe max_order must be a whole number >= 1",
        ),
        ("recipe = 3\n" + _minimal(), r"\[recipe\] must be a table"),
        (
            _minimal() + '[recipe]\nmethods = ["arx"]\n',
            r"p\.toml: the recipe's methods must include fc and arx.*missing \['fc'\]",
        ),
    ],
)
def test_bad_protocols_are_refused_naming_file_table_key(
    tmp_path: Path, body: str, match: str
) -> None:
    with pytest.raises(ProtocolError, match=match):
        load_protocol(_protocol(tmp_path, body))


def test_recipe_table_replaces_fields_of_the_named_recipe(tmp_path: Path) -> None:
    from identification.recipe import IdentificationSettings

    p = load_protocol(_protocol(tmp_path, _minimal() + "[recipe]\nmax_order = 10\n"))
    assert p.identification_recipe() == IdentificationSettings.default().replace(max_order=10)
    plain = load_protocol(_protocol(tmp_path, _minimal(), "plain.toml"))
    assert plain.recipe_changes == {}
    assert plain.identification_recipe() == IdentificationSettings.default()
    # the shipped protocol: the default recipe with ARX orders up to 12 (its notes say why)
    sec6 = load_protocol(SEC6).identification_recipe()
    assert sec6 == IdentificationSettings.default().replace(max_order=12)


def test_recipe_sub_table_changes_only_its_own_fields(tmp_path: Path) -> None:
    # [recipe.fit] max_iter must keep the named recipe's other fit settings (a recipe file
    # with a non-default crlb_normalisation), not reset them to the defaults.
    from identification.recipe import IdentificationSettings

    base = IdentificationSettings.default()
    named = base.replace(fit=dataclasses.replace(base.fit, crlb_normalisation="paper"))
    (tmp_path / "r.json").write_text(json.dumps(named.to_dict()))
    body = _minimal(extra_exp='recipe = "r.json"') + "[recipe.fit]\nmax_iter = 300\n"
    got = load_protocol(_protocol(tmp_path, body)).identification_recipe()
    assert got.fit.max_iter == 300
    assert got.fit.crlb_normalisation == "paper"
    assert got == named.replace(fit=dataclasses.replace(named.fit, max_iter=300))


def test_missing_protocol_and_recorded_files(tmp_path: Path) -> None:
    with pytest.raises(ProtocolError, match="no such protocol file"):
        load_protocol(tmp_path / "none.toml")
    body = (
        '[[conditions]]\nname = "A"\n[[subjects]]\nname = "P1"\nkind = "recorded"\n'
        'files = { A = "trials/*.npz" }\n'
    )
    with pytest.raises(
        ProtocolError, match=r"\[subjects 'P1' files\] A = 'trials/\*\.npz' matches"
    ):
        load_protocol(_protocol(tmp_path, body))
    body2 = (
        '[[conditions]]\nname = "A"\n[[subjects]]\nname = "P1"\nkind = "agent"\npath = "x.zip"\n'
    )
    with pytest.raises(ProtocolError, match=r"path 'x\.zip': no such file"):
        load_protocol(_protocol(tmp_path, body2))


# ---------------------------------------------------------------------------- statistics
def test_rm_anova_two_levels_is_the_paired_t_test() -> None:
    # Known answer: with two levels the repeated-measures F is t^2 of the paired t-test and
    # the p-values agree (the same test); scipy's ttest_rel is the independent solution.
    from scipy.stats import ttest_rel

    rng = np.random.default_rng(3)
    y = rng.normal(size=(6, 2)) + np.array([0.0, 0.7])
    r = rm_anova(y)
    t = ttest_rel(y[:, 1], y[:, 0])
    assert_allclose(r.F, t.statistic**2, rtol=1e-12)  # rounding only
    assert_allclose(r.p_value, t.pvalue, rtol=1e-10)
    assert (r.df_effect, r.df_error, r.epsilon) == (1.0, 5.0, 1.0)


def test_rm_anova_equals_the_additive_two_way_least_squares_anova() -> None:
    # Independent solution: the condition effect in a subject + condition additive linear
    # model (no replication), F from the residual sums of squares of the models with and
    # without the condition dummies, solved with lstsq.
    rng = np.random.default_rng(7)
    n, k = 5, 3
    y = rng.normal(size=(n, k)) + np.arange(k) * 0.4 + rng.normal(size=(n, 1))
    subj = np.repeat(np.eye(n), k, axis=0)
    cond = np.tile(np.eye(k)[:, 1:], (n, 1))
    v = y.ravel()

    def rss(X: np.ndarray) -> float:
        beta = np.linalg.lstsq(X, v, rcond=None)[0]
        return float(np.sum((v - X @ beta) ** 2))

    full, reduced = rss(np.hstack([subj, cond])), rss(subj)
    F = ((reduced - full) / (k - 1)) / (full / ((n - 1) * (k - 1)))
    r = rm_anova(y)
    assert_allclose(r.F, F, rtol=1e-10)  # two least-squares solutions: rounding only
    assert 1 / (k - 1) <= r.epsilon <= 1  # Box's bounds on the Greenhouse-Geisser epsilon


def test_rm_anova_refuses_what_it_cannot_test() -> None:
    from identification.errors import InputError

    with pytest.raises(InputError, match=r"subjects >= 2, levels >= 2"):
        rm_anova(np.ones((1, 3)))
    with pytest.raises(InputError, match="finite"):
        rm_anova([[1.0, np.nan], [2.0, 3.0]])


# ------------------------------------------------------------------ recorded subjects
def _recorded_protocol(tmp_path: Path) -> Path:
    from tests.lab_trials import lab_trials

    lines = ["[experiment]\ntrials = 3\n"]
    for cond, scale in (("A", 1.0), ("B", 1.0)):
        lines.append(f'[[conditions]]\nname = "{cond}"\ntarget_scale = {scale}\n')
    for i, subj in enumerate(("P1", "P2")):
        for j, cond in enumerate(("A", "B")):
            lab = lab_trials(3, seed=10 * i + j)
            folder = tmp_path / subj / cond
            folder.mkdir(parents=True)
            for t in range(3):
                lab.episode.run(t).save(folder / f"trial{t}.npz")
        lines.append(
            f'[[subjects]]\nname = "{subj}"\nkind = "recorded"\n'
            f'files = {{ A = "{subj}/A/*.npz", B = "{subj}/B/*.npz" }}\n'
        )
    return _protocol(tmp_path, "".join(lines), "lab.toml")


@pytest.mark.slow  # about 7 s: 4 cells identified and fitted, two figures
def test_recorded_subjects_end_to_end(tmp_path: Path) -> None:
    from mlid.experiment import run_experiment

    out = tmp_path / "out"
    result = run_experiment(_recorded_protocol(tmp_path), out, workers=1)
    assert len(result.cells) == 4
    assert all(c.truth is None for c in result.cells)
    # Time-domain averaging of 3 trials divides the remnant variance by 3, so the averaged
    # data's ARX output is better explained than any single trial's (a property of averaging
    # identical forcing with independent remnants).
    for c in result.cells:
        assert c.vaf_averaged > np.median(c.vaf_single)
    for name in ("table4.csv", "table4.md", "vaf.csv", "anova.csv", "fig16.png", "summary.json"):
        assert (out / name).is_file()
    rows = (out / "table4.csv").read_text().splitlines()
    # 4 cells + 2 pooled conditions, 2 methods, 7 parameters, plus the header.
    assert len(rows) == 1 + (4 + 2) * 2 * 7
    r = result.anova["condition"]["arx"]["Kv"]
    assert r.df_effect == 1 and r.n_subjects == 2


def test_recorded_trials_of_other_lengths_are_refused(tmp_path: Path) -> None:
    from mlid.experiment.runner import run_cells
    from tests.lab_trials import lab_trials

    folder = tmp_path / "A"
    folder.mkdir()
    lab_trials(1, trial_s=45).episode.save(folder / "t0.npz")
    lab_trials(1, trial_s=65).episode.save(folder / "t1.npz")
    body = (
        '[[conditions]]\nname = "A"\n[[subjects]]\nname = "P"\nkind = "recorded"\n'
        'files = { A = "A/*.npz" }\n'
    )
    with pytest.raises(
        ProtocolError, match=r"t1\.npz has \d+ samples .*trials of a cell must match"
    ):
        run_cells(load_protocol(_protocol(tmp_path, body)))


# -------------------------------------------------------------------------- CLI
def test_cli_refuses_a_bad_protocol_in_one_line(tmp_path: Path, capsys) -> None:
    from mlid.cli import main

    bad = _protocol(tmp_path, _minimal("motion_gain = -1"))
    with pytest.raises(SystemExit) as exc:
        main(["experiment", str(bad), "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mlid: error: ") and "[conditions 'A'] motion_gain" in err
    assert len(err.splitlines()) == 1
    with pytest.raises(SystemExit) as exc:
        main(["experiment", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
