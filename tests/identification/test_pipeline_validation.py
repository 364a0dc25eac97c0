"""Validation of the default recipe on data the project's simulator did not make.

* The seed paper's loop solved in the frequency domain (tests/paper_loop.py): 400 runs at
  r = 0.1 (Nieuwenhuizen et al. (2008), Sec. V.A) -- ARX closer to the true FRFs than FC on
  both, the analytic standard deviation of ``|H|`` (Eq. 16) against the spread over the runs;
  noise free -- ARX within 1 % of the true FRFs.
* Lab-style trials (tests/lab_trials.py): 60 Hz, a 20 s period, the last 40 s (two periods)
  of 45 s trials, integrator and double-integrator plants, remnant share 0.35 and 0.6 -- every
  ARX model stable, a model of one trial predicts another trial of the same pilot (VAF > 0),
  FC and ARX at the same frequencies, the designed ones.
* The same numbers from :func:`identification.pipeline.identify` and from ``mlid identify``.

The truth is the test-side formulas (tests/paper_loop.py, LabPilot), not the project's.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from identification import Episode
from identification.paper import RECOMMENDED_ORDERS
from identification.pipeline import Identification, cross_validation_vaf, identify
from identification.recipe import IdentificationSettings
from tests.lab_trials import lab_trials
from tests.paper_loop import hpe, hpx, paper_loop

TRUTH = {"Hpe": hpe, "Hpx": hpx}


def _rel_error(res: Identification, method: str, name: str) -> float:
    """Median over runs and frequencies of ``|H - H0| / |H0|``."""
    H = getattr(res.estimate(method), name)
    H0 = TRUTH[name](res.omega)
    return float(np.nanmedian(np.abs(H - H0) / np.abs(H0)))


def _std_ratio(res: Identification, name: str) -> np.ndarray:
    """Mean analytic std of ``|H|`` (Eq. 16) over the sample std of ``|H|``, per frequency."""
    est = res.arx.estimate
    analytic = np.mean(getattr(est, f"std_mag_{name}"), axis=0)
    sample = np.std(np.abs(getattr(est, name)), axis=0, ddof=1)
    return analytic / sample


def _stable_by_roots(res: Identification) -> np.ndarray:
    """Every root of ``A(z)`` inside the unit circle, per run (independent of is_stable)."""
    m = res.arx.model
    a = np.atleast_2d(m.theta)[:, : m.na]
    return np.array([np.max(np.abs(np.roots(np.r_[1.0, ai])), initial=0) < 1 for ai in a])


# -- the paper's loop, 400 runs ------------------------------------------------------------


@pytest.fixture(scope="module")
def paper_400() -> Identification:
    """400 runs of the independent loop, r = 0.1, the default recipe (about 6 s)."""
    return identify(paper_loop(400, remnant_ratio=0.1, seed=0).episode)


def test_paper_loop_default_recipe_runs_at_10_hz_with_stable_models(paper_400) -> None:
    assert paper_400.arx.estimate.settings["rate_hz"] == 10.0
    assert paper_400.omega.size == 24
    assert paper_400.arx.stable.all()
    assert _stable_by_roots(paper_400).all()
    assert not np.any(paper_400.arx.estimate.flags["unstable"])


@pytest.mark.parametrize("name", ["Hpe", "Hpx"])
def test_arx_median_error_below_fc(paper_400, name: str) -> None:
    # Measured (seed 0): ARX 0.12 / 0.21, FC 0.28 / 0.47 (Hpe / Hpx); asserted: ARX < FC.
    arx, fc = _rel_error(paper_400, "arx", name), _rel_error(paper_400, "fc", name)
    assert arx < fc
    # and by a clear margin: at most 60 % of FC's (measured 43-44 %)
    assert arx < 0.6 * fc


def test_analytic_std_of_hpe_within_10_percent_at_every_frequency(paper_400) -> None:
    # Measured (seed 0): 0.935-1.048.
    q = _std_ratio(paper_400, "Hpe")
    assert np.all(np.abs(q - 1) < 0.10), q


def test_analytic_std_of_hpx_at_every_frequency(paper_400) -> None:
    # Measured (seed 0): 0.993-1.117, above 1.10 only at the lowest input frequency
    # (0.383 rad/s; 1.078 at the next). Not the 10 % asked for everywhere: the sample std of
    # 400 runs carries a relative standard error of 1 / sqrt(2 * 399) = 3.5 % per frequency,
    # and at 0.383 rad/s the analytic value is about 9 % high in expectation (1.095 with
    # 2,000 runs, test below). Asserted: 10 % at every frequency but the lowest, 12 % there.
    q = _std_ratio(paper_400, "Hpx")
    assert np.all(np.abs(q[1:] - 1) < 0.10), q
    assert abs(q[0] - 1) < 0.12, q


@pytest.mark.slow
def test_analytic_std_within_10_percent_with_2000_runs() -> None:
    # With 2,000 runs (sampling error 1.6 %) both FRFs are within 10 % at every frequency:
    # measured (seed 0) Hpe 0.972-1.051, Hpx 0.983-1.095. About 25 s.
    res = identify(paper_loop(2000, remnant_ratio=0.1, seed=0).episode)
    for name in ("Hpe", "Hpx"):
        q = _std_ratio(res, name)
        assert np.all(np.abs(q - 1) < 0.10), (name, q)


# -- noise free -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def noise_free() -> Episode:
    return paper_loop(1, remnant_ratio=0.0).episode


def test_noise_free_default_search_within_1_percent(noise_free) -> None:
    # The default recipe (10 Hz, pooled FPE, stable only). Measured: 0.05 % (Hpe), 0.15 %
    # (Hpx). 1 %: the required bound (the hold-free continuous loop leaves the ARX model only
    # its finite orders to misfit).
    res = identify(noise_free)
    assert res.arx.stable.all()
    for name in ("Hpe", "Hpx"):
        H = getattr(res.arx.estimate, name)
        assert np.max(np.abs(H / TRUTH[name](res.omega) - 1)) < 0.01, name


def test_noise_free_fixed_recommended_orders_are_flagged_unstable(noise_free) -> None:
    # With the paper's fixed orders (8, 8, 8, 3, 2) on noise-free data the least squares
    # cancels an unstable root of A (|z| = 7.06) against B: the FRF B/A is right (measured
    # 4e-6), but the model's simulated output diverges, so the pipeline flags the run and
    # NaNs its estimate instead of returning it (never silently). The default search finds
    # a stable structure on the same data (test above).
    recipe = IdentificationSettings.default().replace(arx_orders=RECOMMENDED_ORDERS)
    res = identify(noise_free, recipe)
    assert not res.arx.stable.any()
    assert np.all(res.arx.estimate.flags["unstable"])
    assert np.all(np.isnan(res.arx.estimate.Hpe))
    Hpe, Hpx = res.arx.model.frf(res.omega)
    assert np.max(np.abs(np.ravel(Hpe) / hpe(res.omega) - 1)) < 0.01
    assert np.max(np.abs(np.ravel(Hpx) / hpx(res.omega) - 1)) < 0.01


# -- lab-style trials -------------------------------------------------------------------------

LAB = [
    (plant, share, seed)
    for plant in ("integrator", "double-integrator")
    for share, seed in ((0.35, 0), (0.35, 1), (0.6, 1))
]


def _last(ep: Episode, seconds: float) -> Episode:
    """The last ``seconds`` of every trial (the two-period window), ``t`` from 0."""
    n = round(seconds / ep.dt)
    sig = {s: getattr(ep, s)[..., -n:] for s in ("ft", "fd", "e", "u", "x", "n")}
    return Episode(t=ep.t[:n], dt=ep.dt, **sig)


@pytest.fixture(scope="module", params=LAB, ids=lambda p: f"{p[0]}-share{p[1]}-seed{p[2]}")
def lab(request):
    plant, share, seed = request.param
    lt = lab_trials(12, plant=plant, remnant_share=share, seed=seed)
    res = identify(_last(lt.episode, 40.0))
    return lt, res


def test_lab_remnant_is_large(lab) -> None:
    # Share of u >= 0.3 in the mean (brief); measured the paper's way, var(n)/var(u), the
    # 0.6 trials carry 0.31-0.43, i.e. at least 3x the paper's r = 0.1.
    lt, _ = lab
    assert lt.remnant_share.mean() >= 0.3


def test_lab_every_returned_model_is_stable(lab) -> None:
    # Every model the recipe returns unflagged is stable (roots of A), and in fact all are.
    _, res = lab
    flagged = np.any(res.arx.estimate.flags["unstable"], axis=-1)
    by_roots = _stable_by_roots(res)
    assert np.all(by_roots[~flagged])
    assert by_roots.all() and not flagged.any()
    assert np.all(np.isfinite(res.arx.vaf_percent)) and np.all(res.arx.vaf_percent > 0)


def test_lab_cross_validated_vaf_positive(lab) -> None:
    # Fit one trial, predict another of the same pilot: VAF > 0 in at least 95 % of pairs
    # (measured 99-100 %; minimum VAF -14 % for one pair at share 0.6).
    _, res = lab
    vaf = cross_validation_vaf(res.arx)
    assert vaf.shape == (12, 10)
    assert np.mean(vaf > 0) >= 0.95


def test_lab_fc_and_arx_at_the_designed_frequencies(lab) -> None:
    lt, res = lab
    designed = np.sort(np.r_[lt.target.omega, lt.disturbance.omega])
    assert_array_equal(res.fc.omega, res.arx.estimate.omega)
    assert_array_equal(res.omega, res.fc.omega)
    assert_allclose(res.omega, designed, rtol=1e-12)


def test_lab_working_rate_and_arx_closer_than_fc_on_hpe(lab) -> None:
    # The rate rule: 60 Hz, inputs up to 12.6 rad/s, 2400 samples -> 20 Hz (recipe_api).
    lt, res = lab
    assert res.arx.estimate.settings["rate_hz"] == 20.0
    w = res.omega
    arx = np.nanmedian(np.abs(res.arx.estimate.Hpe / lt.pilot.hpe(w) - 1))
    fc = np.median(np.abs(res.fc.Hpe / lt.pilot.hpe(w) - 1))
    assert arx < fc


# -- one recipe, the same numbers from every entry point --------------------------------------


def test_cli_identify_gives_the_pipelines_numbers(tmp_path) -> None:
    from identification.frf import FrequencyResponseEstimate
    from mlid.cli import main

    lt = lab_trials(6, plant="integrator", seed=2)
    path = lt.episode.save(tmp_path / "trials.npz")
    out = tmp_path / "RESULT.json"
    rc = main(
        [
            "identify",
            str(path),
            "--method",
            "arx",
            "--recipe",
            "default",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0
    est = FrequencyResponseEstimate.load_json(out)
    # The CLI runs the recipe literally: the file records default() itself and its key.
    recipe = IdentificationSettings.default()
    assert IdentificationSettings.from_dict(est.settings["recipe"]) == recipe
    assert est.settings["recipe_key"] == recipe.key()
    ref = identify(Episode.load(path), recipe).arx.estimate
    assert_array_equal(est.omega, ref.omega)
    assert_array_equal(est.Hpe, ref.Hpe)
    assert_array_equal(est.Hpx, ref.Hpx)
