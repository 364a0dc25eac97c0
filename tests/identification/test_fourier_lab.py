"""FC (seed paper Sec. III) on lab-style trials: what a bad frequency costs, low-SNR points,
the phase spread, the flags of the result, and the closed loop of ``tests/lab_trials.py``
(60 Hz, 20 s period, two-period windows, integrator and double-integrator plants, solved in
the frequency domain independently of the project's simulator).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.interpolate import interp1d

from identification import Episode
from identification.fourier import SingularEquationsError, fc_identify, input_frequencies
from identification.fourier_uncertainty import phase_std
from identification.frf import FrequencyResponseEstimate
from tests.lab_trials import lab_trials

SIGNALS = ("ft", "fd", "e", "u", "x")
#: The circular phase std at an estimate's SNR k = 1 [deg] (mpmath, 50 digits: 47.3935).
PHASE_STD_AT_K1 = 47.3935


def window(ep: Episode, seconds: float = 40.0, digits: int | None = None) -> Episode:
    """The last ``seconds`` of every trial, optionally rounded as a CSV of ``digits`` holds it."""
    n = round(seconds / ep.dt)
    sig = {s: np.atleast_2d(getattr(ep, s))[:, -n:] for s in SIGNALS}
    if digits is not None:
        fmt = np.vectorize(lambda v: float(f"{v:.{digits}g}"))
        sig = {s: fmt(v) for s, v in sig.items()}
    return Episode(t=ep.dt * np.arange(n), dt=ep.dt, **sig)


def with_singular_bin(ep: Episode, k: int, runs: list[int]) -> Episode:
    """``e`` changed at disturbance bin ``k`` in ``runs`` so that Eq. (2)'s rows are
    proportional there: ``E1 = X1 E2~ / X2~``, with ``E2~``, ``X2~`` the target rows
    ``E / Ft``, ``X / Ft`` interpolated linearly onto ``k`` (the paper's scheme, written here
    with numpy). Eq. (3)'s determinant ``E2~ X1 - E1 X2~`` is then 0 to rounding."""
    sig = {s: np.array(np.atleast_2d(getattr(ep, s)), dtype=float) for s in SIGNALS}
    fr = input_frequencies(ep.ft, ep.fd, ep.dt)
    kt = fr.target_k

    def lin(v: np.ndarray) -> complex:
        return complex(np.interp(k, kt, v.real) + 1j * np.interp(k, kt, v.imag))

    for i in runs:
        ft, e, x = (np.fft.rfft(sig[s][i]) for s in ("ft", "e", "x"))
        e[k] = x[k] * lin(e[kt] / ft[kt]) / lin(x[kt] / ft[kt])
        sig["e"][i] = np.fft.irfft(e, n=ep.n_samples)
    return Episode(t=ep.t, dt=ep.dt, **sig)


@pytest.fixture(scope="module")
def quiet() -> tuple:
    """Three double-integrator trials with a small remnant (share 1e-4), last 40 s."""
    trials = lab_trials(3, remnant_share=1e-4, seed=4)
    return trials, window(trials.episode)


# ------------------------------------------------------------ a singular frequency, not a trial
def test_a_singular_frequency_costs_that_frequency(quiet: tuple) -> None:
    _, ep = quiet
    ref = fc_identify(ep)
    kd = np.array(ref.settings["disturbance_k"])
    all_k = np.sort(np.r_[kd, ref.settings["target_k"]])
    j_d = 1
    k = int(kd[j_d])
    j = int(np.searchsorted(all_k, k))
    bad = fc_identify(with_singular_bin(ep, k, [1]))
    expected = np.zeros(bad.Hpe.shape, dtype=bool)
    expected[1, j] = True
    assert_array_equal(bad.flags["singular"], expected)
    for name in ("Hpe", "Hpx", "std_mag_Hpe", "std_mag_Hpx", "std_phase_Hpe", "bias_Hpx"):
        v = getattr(bad, name)
        assert np.isnan(v[1, j]), name
        assert np.all(np.isfinite(v[~expected])), name
    assert not bad.flags["low_snr"][1, j]
    # Runs 0 and 2 are untouched; in run 1 the other disturbance frequencies solve the same
    # equations (their rows and the target rows interpolated onto them are unchanged). (The
    # target frequencies interpolate the disturbance rows, bin k's among them: with 3 lines
    # and linear extrapolation at both ends, every one.)
    assert_allclose(bad.Hpe[[0, 2]], ref.Hpe[[0, 2]], rtol=1e-12)
    away = np.isin(all_k, kd)
    away[j] = False
    # The changed bin changes the DFTs of the other bins by rounding only: 1e-9.
    assert_allclose(bad.Hpe[1, away], ref.Hpe[1, away], rtol=1e-9)
    assert_allclose(bad.Hpx[1, away], ref.Hpx[1, away], rtol=1e-9)
    # The flags travel with the run, the JSON file and the arrays.
    one = bad.run(1)
    assert_array_equal(one.flags["singular"], expected[1])
    assert np.isnan(one.Hpe[j])


def test_flags_survive_the_files(quiet: tuple, tmp_path: Path) -> None:
    _, ep = quiet
    kd = fc_identify(ep.run(0)).settings["disturbance_k"]
    est = fc_identify(with_singular_bin(ep, int(kd[2]), [0, 2]))
    assert est.flags["singular"].sum() == 2
    back = FrequencyResponseEstimate.load_json(est.save_json(tmp_path / "RESULT.json"))
    np.savez(tmp_path / "est.npz", **est.to_arrays())
    with np.load(tmp_path / "est.npz") as z:
        from_npz = FrequencyResponseEstimate.from_arrays(z)
    for other in (back, from_npz):
        assert set(other.flags) == {"singular", "low_snr"}
        for name, f in est.flags.items():
            assert_array_equal(other.flags[name], f)
            assert other.flags[name].dtype == bool
        assert_array_equal(other.Hpe, est.Hpe)  # NaN at the same places, floats exact
        assert other.settings["disturbance_k"] == list(kd)
    # A constructor call without flags still works; a flag of the wrong shape is refused.
    plain = FrequencyResponseEstimate(omega=est.omega, Hpe=est.Hpe[0], Hpx=est.Hpx[0])
    assert plain.flags == {} and "flags" not in plain.to_json_dict()
    with pytest.raises(ValueError, match=r"flag 'x' must be a bool array of the shape of Hpe"):
        FrequencyResponseEstimate(
            omega=est.omega, Hpe=est.Hpe[0], Hpx=est.Hpx[0], flags={"x": np.zeros(3, bool)}
        )


def test_every_frequency_singular_is_refused(quiet: tuple) -> None:
    _, ep = quiet
    # e = 2 x makes the two rows of Eq. (2) proportional at every frequency of every run.
    same = Episode(t=ep.t, dt=ep.dt, ft=ep.ft, fd=ep.fd, e=2 * ep.x, u=ep.u, x=ep.x)
    with pytest.raises(SingularEquationsError, match=r"every input frequency of every run"):
        fc_identify(same)


# ---------------------------------------------------------------------- the phase spread
@pytest.mark.parametrize("k", [1.0, 2.0, 5.0, 30.0])
def test_phase_std_is_the_circular_std_of_a_complex_gaussian(k: float) -> None:
    # Monte Carlo: arg(H + n), n circular complex Gaussian with E|n|^2 = 2 sigma^2 and
    # k = |H|^2 / (2 sigma^2). 400,000 draws give R to about sqrt((1 - R^2) / 2 / 4e5) <= 8e-4,
    # hence sqrt(-2 ln R) to 0.2 % or better; bound 1 %.
    rng = np.random.default_rng(int(k * 10))
    h, sigma = 2.0 * np.exp(0.7j), 2.0 / np.sqrt(2 * k)
    z = h + sigma * (rng.standard_normal(400_000) + 1j * rng.standard_normal(400_000))
    r = np.abs(np.mean(np.exp(1j * np.angle(z / h))))
    assert_allclose(phase_std(h, sigma), np.degrees(np.sqrt(-2 * np.log(r))), rtol=1e-2)


def test_phase_std_limits() -> None:
    # k -> infinity: sigma / |H| [rad] (Eq. 11 linearised); k = 1: the bound; k < 1: NaN.
    assert_allclose(phase_std(3.0, 3e-6), np.degrees(1e-6), rtol=1e-9)
    assert_allclose(phase_std(3.0, 3e-3), np.degrees(1e-3), rtol=1e-6)
    assert_allclose(phase_std(1.0, 1 / np.sqrt(2)), PHASE_STD_AT_K1, rtol=1e-5)
    assert np.isnan(phase_std(1.0, 0.8)) and phase_std(1.0, 0.0) == 0.0
    # The closed form and the series join at k = 1e4 (relative 1e-12 of the series' error).
    s = np.sqrt(1 / (2 * np.array([1e4 * (1 - 1e-9), 1e4 * (1 + 1e-9)])))
    a, b = phase_std(1.0, s)
    assert_allclose(a, b, rtol=1e-8)


def test_low_snr_points_are_flagged_and_their_phase_std_bounded() -> None:
    # A remnant of 60 % of u (6x the paper's share): many points below SNR 1.
    trials = lab_trials(6, plant="integrator", remnant_share=0.6, seed=2)
    est = fc_identify(window(trials.episode))
    low = est.flags["low_snr"]
    assert 0 < low.sum() < low.size
    # The linearised Eq. (11) gives hundreds of degrees there; the circular std is bounded.
    linear = np.degrees(est.std_mag_Hpx / np.abs(est.Hpx))
    assert np.nanmax(linear) > 180
    for name in ("Hpe", "Hpx"):
        ph = getattr(est, "std_phase_" + name)
        finite = np.isfinite(ph)
        assert np.all(ph[finite] <= PHASE_STD_AT_K1 + 1e-3)
        assert np.all(low[~finite])  # NaN only at flagged points
        k = np.abs(getattr(est, name)) ** 2 / (2 * getattr(est, "std_mag_" + name) ** 2)
        assert_array_equal(~finite, k < 1)


# ------------------------------------------------------------- the closed loop, lab-style
def predicted_fc(trials, kt: np.ndarray, kd: np.ndarray, n: int, dt: float) -> tuple:
    """Eq. (3) on the closed-loop responses of the lab loop, interpolated linearly in the
    complex plane (scipy), the paper's scheme: what FC must give noise free."""
    p = trials.pilot
    w0 = 2 * np.pi / (n * dt)

    def cl(w):
        hpe, hpx, hc = p.hpe(w), p.hpx(w), p.hc(w)
        den = 1 + hc * (hpe + hpx)
        x_ft, x_fd = hc * hpe / den, hc / den
        e_ft, e_fd = 1 - x_ft, -x_fd
        return {
            "ft": (hpe * e_ft - hpx * x_ft, e_ft, x_ft),
            "fd": (hpe * e_fd - hpx * x_fd, e_fd, x_fd),
        }

    wd, wt = kd * w0, kt * w0
    own_d, own_t = cl(wd)["fd"], cl(wt)["ft"]

    def lin(src, v, dst):
        return interp1d(src, v, kind="linear", fill_value="extrapolate")(dst)

    t_on_d = tuple(lin(wt, v, wd) for v in own_t)
    d_on_t = tuple(lin(wd, v, wt) for v in own_d)

    def solve(own, other):
        (ua, ea, xa), (ub, eb, xb) = own, other
        det = eb * xa - ea * xb
        return (ub * xa - ua * xb) / det, (ea * ub - eb * ua) / det

    he_d, hx_d = solve(own_d, t_on_d)
    he_t, hx_t = solve(own_t, d_on_t)
    order = np.argsort(np.r_[wd, wt])
    return np.r_[wd, wt][order], np.r_[he_d, he_t][order], np.r_[hx_d, hx_t][order]


@pytest.mark.parametrize("plant", ["integrator", "double-integrator"])
@pytest.mark.parametrize(("n_target", "n_disturbance"), [(4, 3), (6, 5), (12, 12)])
def test_closed_loop_lab_trials_as_a_csv_holds_them(
    plant: str, n_target: int, n_disturbance: int
) -> None:
    trials = lab_trials(
        2, plant=plant, n_target=n_target, n_disturbance=n_disturbance, remnant_share=0.0
    )
    ep = window(trials.episode, digits=10)
    est = fc_identify(ep)
    kt, kd = 2 * trials.target.k, 2 * trials.disturbance.k
    assert est.settings["target_k"] == np.sort(kt).tolist()
    assert est.settings["disturbance_k"] == np.sort(kd).tolist()
    assert not est.flags["singular"].any()
    omega, hpe, hpx = predicted_fc(trials, np.sort(kt), np.sort(kd), ep.n_samples, ep.dt)
    assert_allclose(est.omega, omega, rtol=1e-12)
    # Noise free but for the 10-digit rounding of every signal (1e-10 relative per sample),
    # which Eq. (3)'s conditioning amplifies by far less than 1e4: 1e-6 of |H|.
    for i in range(2):
        assert_allclose(est.Hpe[i], hpe, rtol=1e-6)
        assert_allclose(est.Hpx[i], hpx, rtol=1e-6)


def test_closed_loop_with_the_lab_remnant() -> None:
    # The default remnant share 0.35 (3.5x the paper's): FC finds the 4 + 3 designed lines,
    # every point is estimated, and the phase spread is bounded or NaN where flagged.
    trials = lab_trials(8, plant="double-integrator", seed=7)
    ep = window(trials.episode, digits=10)
    est = fc_identify(ep)
    assert est.settings["target_k"] == (2 * trials.target.k).tolist()
    assert est.settings["disturbance_k"] == (2 * trials.disturbance.k).tolist()
    assert np.all(np.isfinite(est.Hpe)) and not est.flags["singular"].any()
    for name in ("std_phase_Hpe", "std_phase_Hpx"):
        ph = getattr(est, name)
        assert np.all(ph[np.isfinite(ph)] <= PHASE_STD_AT_K1 + 1e-3)
        assert np.all(est.flags["low_snr"][np.isnan(ph)])


def test_fc_uncertainty_uses_the_recipe_plant() -> None:
    """FC's estimates do not depend on the plant (Eq. 3); its std does (Eqs. 6, 7, 10).

    Known by construction: with the recipe's plant set to the trials' own integrator
    ``1.5/s``, the estimates are identical to those with the double-integrator default and
    the std of ``|Hpx|`` (through ``Hpx + 1/Hc``, Eq. 7) differs.
    """
    from identification.pipeline import identify
    from identification.recipe import IdentificationSettings
    from tests.lab_trials import lab_trials

    lt = lab_trials(2, plant="integrator", seed=4)
    default = IdentificationSettings.default().replace(methods=("fc",))
    own = default.replace(plant="integrator", Kc=lt.pilot.Kc)
    a, b = identify(lt.episode, default).fc, identify(lt.episode, own).fc
    np.testing.assert_array_equal(a.Hpe, b.Hpe)
    assert not np.allclose(a.std_mag_Hpx, b.std_mag_Hpx, equal_nan=True)
    assert b.settings["recipe"]["plant"] == "integrator"
