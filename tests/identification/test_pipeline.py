"""The recipe applied (identification/pipeline.py), and the independent loop it is validated on.

1. ``tests/paper_loop.py`` -- the seed paper's loop solved in the frequency domain -- is checked
   against known answers: the loop equations at every input frequency, the remnant scaling,
   a remnant that does not repeat in the window, closed-loop stability by the argument
   principle, and agreement with the project's 100 Hz simulator to the level that the
   zero-order hold explains (docs/decisions.md).
2. :func:`identification.pipeline.identify` on a few runs: both methods at the detected input
   frequencies (Table 2's 24), the recipe recorded in every result, flags and errors.

The statistical validation (400 runs, lab-style trials) is in test_pipeline_validation.py.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from identification.errors import InputError
from identification.pipeline import identify
from identification.recipe import IdentificationSettings
from tests.paper_loop import KC, hc, hpe, hpx, paper_loop

# Table 2: the disturbance's k1 and the target's k2.
K1 = [5, 8, 11, 17, 28, 46, 59, 82, 106, 137, 178, 211]
K2 = [6, 9, 13, 19, 29, 47, 61, 83, 107, 139, 179, 213]
TABLE2_K = np.sort(np.r_[K1, K2])
TABLE2_OMEGA = TABLE2_K * 2 * np.pi / 81.92


@pytest.fixture(scope="module")
def noise_free():
    return paper_loop(1, remnant_ratio=0.0)


@pytest.fixture(scope="module")
def noisy():
    return paper_loop(8, remnant_ratio=0.1, seed=3)


# -- the independent loop -----------------------------------------------------------------


def _bins(sig: np.ndarray) -> np.ndarray:
    return np.fft.rfft(sig, axis=-1)[..., TABLE2_K]


def test_noise_free_loop_equations_hold_at_every_input_frequency(noise_free) -> None:
    # Band-limited periodic signals sampled at 100 Hz: their DFT coefficients are the Fourier
    # coefficients exactly, so Fig. 1's equations hold bin by bin to rounding (1e-10).
    ep = noise_free.episode
    E, U, X, Fd = (_bins(getattr(ep, s)[0]) for s in ("e", "u", "x", "fd"))
    w = TABLE2_OMEGA
    scale = np.abs(U).max()
    assert_allclose(U, hpe(w) * E - hpx(w) * X, atol=1e-10 * scale)
    assert_allclose(X, hc(w) * (U + Fd), rtol=1e-10)
    assert_allclose(ep.e, ep.ft - ep.x, atol=1e-14)


def test_remnant_is_scaled_exactly_per_run() -> None:
    # Sec. V.A: var(n) = r var(u) in every run (closed-form gain; 1e-12: rounding).
    pl = paper_loop(5, remnant_ratio=0.1, seed=1)
    assert_allclose(pl.ratio, 0.1, rtol=1e-12)
    ep = pl.episode
    assert_allclose(np.var(ep.n, axis=1) / np.var(ep.u, axis=1), 0.1, rtol=1e-12)
    # the contribution reading: var(u_n) = r var(u)
    pc = paper_loop(5, remnant_ratio=0.1, definition="contribution", seed=1)
    assert_allclose(pc.contribution, 0.1, rtol=1e-12)
    # the loop amplifies the remnant (docs/decisions.md: up to 4.1x near 4.3 rad/s), so the
    # remnant's share of u is well above var(n)/var(u) = 0.1
    assert np.all(pl.contribution > 0.15)


def test_remnant_does_not_repeat_in_the_window() -> None:
    # A periodic remnant would put all its power on the window's bins; on the long record it
    # leaks like a recorded one. The window's two halves are then not copies of each other,
    # and the ratio between its odd-bin and even-bin power is about 1 (white-ish leakage);
    # a remnant periodic in the half-window would have nothing at the odd bins.
    ep = paper_loop(4, remnant_ratio=0.1, seed=2).episode
    N = np.abs(np.fft.rfft(ep.n, axis=1)) ** 2
    odd, even = N[:, 1:200:2].sum(axis=1), N[:, 2:201:2].sum(axis=1)
    assert np.all((odd / even > 0.5) & (odd / even < 2.0))
    assert np.all(np.abs(np.fft.rfft(ep.n, axis=1)[:, 1:50]).min(axis=1) > 0)


def test_noise_free_runs_are_identical_and_seed_changes_the_remnant() -> None:
    a = paper_loop(2, remnant_ratio=0.0).episode
    assert_allclose(a.u[0], a.u[1], atol=0)
    b, c = (paper_loop(1, remnant_ratio=0.1, seed=s).episode for s in (0, 1))
    assert not np.allclose(b.n, c.n)


def _rhp_zeros(gain: float = 1.0, w_max: float = 2000.0, n: int = 400_001) -> float:
    """Zeros of ``D(s) = s^2 + gain Kc (Hpe + Hpx)`` in the right half plane (argument principle).

    ``s^2 (1 + Hc (Hpe + Hpx))``: the closed-loop characteristic function without the plant's
    double pole at 0. Its poles (neuromuscular and canal lags) are in the left half plane, so
    the winding number of ``D`` along the boundary of the right half disc of radius
    ``w_max`` counts its zeros there; ``D ~ s^2`` on the arc (the pilot rolls off).
    """
    w = np.linspace(w_max, -w_max, n)  # down the imaginary axis ...
    phi = np.linspace(-np.pi / 2, np.pi / 2, n)  # ... then the arc, counterclockwise
    s = np.r_[1j * w, w_max * np.exp(1j * phi)]
    d = s**2 + gain * KC * (hpe(s / 1j) + hpx(s / 1j))
    return np.sum(np.diff(np.unwrap(np.angle(d)))) / (2 * np.pi)


def test_paper_loop_is_closed_loop_stable() -> None:
    # A frequency-domain solution exists for an unstable loop too; the argument principle
    # tells that it is the steady state of a stable one (winding 0 to 1e-6: sampling).
    assert abs(_rhp_zeros()) < 1e-6
    # the count can tell: with twice the pilot's gain the loop is unstable (a pair of zeros)
    assert _rhp_zeros(gain=2.0) == pytest.approx(2.0, abs=1e-6)


def test_matches_the_project_simulator_to_the_hold_delay() -> None:
    # docs/decisions.md: the 100 Hz sampled-data loop lies within 0.4 % of the continuous loop
    # with the ZOH's half-sample delay e^{-jw dt/2} in Hc (and up to 8.9 % from the plain
    # continuous loop). Noise free, at the 24 input frequencies and in the time domain.
    from agents.simulation import simulate_pilot_model

    sim = simulate_pilot_model(1, remnant_ratio=0.0, seed=0)
    held = paper_loop(1, remnant_ratio=0.0, hold=True).episode
    plain = paper_loop(1, remnant_ratio=0.0, hold=False).episode
    for s in ("ft", "fd"):  # same forcing, same window (the 8.08 s run-in of Sec. V.A)
        assert_allclose(held.signals()[s][0], np.atleast_2d(sim.signals()[s])[0], atol=1e-11)
    for s in ("e", "u", "x"):
        a = np.atleast_2d(sim.signals()[s])[0]
        A, B = _bins(a), _bins(held.signals()[s][0])
        assert np.max(np.abs(A / B - 1)) < 5e-3  # 0.4 % (decisions.md), measured 0.37 %
        # time domain, relative to the signal's rms: the README's ~1e-2 ZOH-sampling level
        assert np.max(np.abs(a - held.signals()[s][0])) < 1e-2 * np.std(a)
        # without the hold the loops differ by far more: the comparison can tell
        assert np.max(np.abs(a - plain.signals()[s][0])) > 5e-2 * np.std(a)


def test_pilot_formulas_are_table1() -> None:
    # Spot values by hand: at w -> 0, Hpe -> Kv = 0.17 and Hpx / (jw)^2 -> Km = 1.59; at the
    # neuromuscular frequency |Hnm| = 1 / (2 zeta) = 1.667.
    w = np.array([1e-6])
    assert_allclose(hpe(w), 0.17, rtol=1e-5)
    assert_allclose(hpx(w) / (1j * w) ** 2, 1.59, rtol=1e-5)
    h = hpe(np.array([12.0])) / (0.17 * (1 + 2.93j * 12.0) * np.exp(-0.32j * 12.0))
    assert_allclose(np.abs(h), 1 / 0.6, rtol=1e-12)


def test_episode_definitions_match_the_signals() -> None:
    pl = paper_loop(1, remnant_ratio=0.0, definitions=True)
    assert pl.episode.forcing_mismatch() == {}
    assert_allclose(pl.target.omega, TABLE2_OMEGA[np.isin(TABLE2_K, pl.target.k)])


# -- identify ------------------------------------------------------------------------------


def test_both_methods_at_the_detected_table2_frequencies(noisy) -> None:
    res = identify(noisy.episode)
    assert_allclose(res.omega, TABLE2_OMEGA, rtol=1e-12)
    np.testing.assert_array_equal(res.fc.omega, res.omega)
    np.testing.assert_array_equal(res.arx.estimate.omega, res.omega)
    assert res.fc.Hpe.shape == res.arx.estimate.Hpe.shape == (8, 24)


def test_the_recipe_is_recorded_in_every_result(noisy) -> None:
    recipe = IdentificationSettings.default().replace(name="mine")
    res = identify(noisy.episode, recipe)
    for est in (res.fc, res.arx.estimate):
        assert est.settings["recipe_key"] == recipe.key()
        assert IdentificationSettings.from_dict(est.settings["recipe"]) == recipe
    record = json.loads(json.dumps(res.to_dict()))
    assert record["recipe_key"] == recipe.key()
    assert IdentificationSettings.from_dict(record["recipe"]) == recipe
    assert len(record["omega"]) == 24


def test_default_rate_is_10_hz_on_the_papers_data(noisy) -> None:
    # The rate rule (preprocessing.auto_rate): new Nyquist >= 1.9 x 16.3 rad/s = 31.1 rad/s
    # and >= 800 samples: decimation 10 of 100 Hz (Nyquist 31.4 rad/s), 819 samples.
    res = identify(noisy.episode)
    assert res.arx.estimate.settings["rate_hz"] == 10.0
    assert res.arx.episode.dt == pytest.approx(0.1)


def test_named_recipe_and_methods(noisy) -> None:
    res = identify(noisy.episode, "paper")
    assert res.recipe == IdentificationSettings.paper()
    only_fc = identify(noisy.episode, IdentificationSettings.default().replace(methods=("fc",)))
    assert only_fc.arx is None
    with pytest.raises(InputError, match="did not run 'arx'"):
        only_fc.estimate("arx")
    assert only_fc.estimate("fc") is only_fc.fc


def test_given_orders_skip_the_search(noisy) -> None:
    res = identify(noisy.episode, arx_orders=(8, 8, 8, 3, 2))
    assert res.arx.structure is None
    orders = res.arx.estimate.settings["orders"]
    values = list(orders.values()) if isinstance(orders, dict) else list(orders)
    assert values == [8, 8, 8, 3, 2]


def test_stability_flag_agrees_with_the_roots_of_a(noisy) -> None:
    # stable <=> every root of A(z) = 1 + a_1 z^-1 + ... inside the unit circle.
    res = identify(noisy.episode)
    m = res.arx.model
    a = np.atleast_2d(m.theta)[:, : m.na]
    roots_in = [np.max(np.abs(np.roots(np.r_[1.0, ai]))) < 1 for ai in a]
    np.testing.assert_array_equal(res.arx.stable, roots_in)
    np.testing.assert_array_equal(
        np.any(res.arx.estimate.flags["unstable"], axis=-1), ~res.arx.stable
    )


def test_not_an_episode_is_refused() -> None:
    with pytest.raises(TypeError, match="episode must be an Episode; got dict"):
        identify({"u": [1.0]})  # type: ignore[arg-type]


def test_a_given_period_longer_than_the_record_is_refused_by_name() -> None:
    """The default recipe's window falls back to the record as given only where the period
    must be detected; a period the user gives (or definitions carry) that the record cannot
    hold is the window's clear error, not FC's leakage message."""
    from identification.window import WindowError
    from tests.lab_trials import lab_trials

    ep = lab_trials(1, plant="integrator", seed=1, trial_s=15.0).episode
    with pytest.raises(WindowError, match=r"shorter than one forcing period \(20 s\)"):
        identify(ep, period=20.0)


def test_arx_estimate_without_the_vaf_gives_the_same_estimate() -> None:
    """``vaf=False`` (the study's) skips only the models' simulation: the estimate, its std
    and the stability flags are the same arrays; the VAF is NaN and said to be skipped."""
    from identification.pipeline import arx_estimate
    from identification.recipe import IdentificationSettings
    from identification.window import select_window
    from tests.lab_trials import lab_trials

    ep = select_window(lab_trials(3, plant="integrator", seed=2).episode, period=20.0)[0]
    recipe = IdentificationSettings.paper().replace(arx_rate=20.0)
    w = identify(ep, recipe.replace(methods=("fc",))).omega
    on = arx_estimate(ep, w, recipe, band=float(w.max()), orders=(4, 6, 8, 4, 6))
    off = arx_estimate(ep, w, recipe, band=float(w.max()), orders=(4, 6, 8, 4, 6), vaf=False)
    for name in ("Hpe", "Hpx", "std_mag_Hpe", "std_mag_Hpx"):
        np.testing.assert_array_equal(getattr(on.estimate, name), getattr(off.estimate, name))
    np.testing.assert_array_equal(on.stable, off.stable)
    assert np.all(np.isfinite(on.vaf_percent)) and np.all(np.isnan(off.vaf_percent))
    assert "not computed" in off.estimate.settings["vaf_of"]


@pytest.mark.parametrize("plant", ["integrator", "double-integrator"])
def test_models_predict_trials_of_another_forcing_design(plant) -> None:
    """Cross-validation across forcing designs: models of one pilot identified on trials
    of one forcing design (4 + 3 lines) predict trials of another (6 + 5 lines, other phases)
    with VAF > 0 for at least 95 % of the pairs (measured: 100 %, VAF 64-82 %)."""
    from identification import Episode, cross_validation_vaf
    from identification.window import select_window
    from tests.lab_trials import lab_trials

    def trials(seed: int, nt: int, nd: int) -> Episode:
        ep = lab_trials(8, plant=plant, seed=seed, n_target=nt, n_disturbance=nd).episode
        return select_window(ep)[0]

    fitted = identify(trials(1, 4, 3))
    assert fitted.arx.stable.all()
    vaf = cross_validation_vaf(fitted.arx, trials(2, 6, 5), max_pairs=8)
    assert vaf.shape == (8, 8) and np.mean(vaf > 0) >= 0.95
