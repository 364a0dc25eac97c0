"""The compiled Levenberg-Marquardt kernel of the batched pilot-model fit (fit_kernel).

Known answers: noise-free data of known parameters (the minimum is the truth), scipy's
``least_squares`` from the same starts (another solver of the same criterion), the bounds'
first-order conditions, and the kernel's rules for starts of non-finite cost, ``max_iter``
and damped systems that cannot be solved.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose

from identification import fit_kernel
from identification.errors import InputError
from identification.fit import FitSettings, fit_pilot_model, fit_pilot_model_batch
from identification.fit_engine import (
    _grid_starts,
    chi_square,
    normal_equations,
    prepare_problem,
    select_starts,
)
from identification.fit_kernel import lm_kernel
from identification.pilot_model import PilotModelParameters, pilot_model_frf
from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET

#: Noise-free data: the solver stops on relative tolerances 1e-10 of cost and step
#: (FitSettings), which leaves the parameters within about 1e-10 relative of the minimum.
EXACT_RTOL = 1e-8

#: Table 1 and pilots unlike it (theta in FIT_PARAMETER_NAMES order: Kv, tau_vl, tau_v, Km,
#: tau_m, zeta_nm, omega_nm), with their held vestibular constants tau_v1, tau_v2 [s].
PILOTS = [
    (PilotModelParameters().fit_vector(), 0.1, 6.0),
    (np.array([0.4, 0.8, 0.2, 0.5, 0.15, 0.6, 8.0]), 0.2, 4.0),
    (np.array([0.08, 5.0, 0.45, 3.0, 0.4, 0.2, 20.0]), 0.1, 6.0),
    (np.array([1.2, 0.3, 0.12, 0.2, 0.1, 0.9, 30.0]), 0.1, 6.0),
]

#: Starts inside the truth's basin: gains, lead and neuromuscular parameters 15-25 % off, the
#: delays 0.03 s off (the delays' local minima lie 2 pi / omega_max ~ 0.25 s apart here).
START_FACTOR = np.array([1.2, 0.8, 1.0, 0.85, 1.0, 1.25, 0.85])
START_SHIFT = np.array([0.0, 0.0, 0.03, 0.0, -0.03, 0.0, 0.0])

OMEGA = np.geomspace(0.4, 25.0, 20)


def _solve(theta0, omega, y_pe, y_px, w_pe, w_px, rows, tv1=0.1, tv2=6.0, settings=None):
    """``lm_kernel`` with the bounds and tolerances of ``settings`` (default FitSettings())."""
    s = settings or FitSettings()
    return lm_kernel(
        theta0,
        omega,
        y_pe,
        y_px,
        w_pe,
        w_px,
        rows,
        tv1,
        tv2,
        s.lower,
        s.upper,
        s.max_iter,
        s.ftol,
        s.xtol,
    )


def _data(theta, omega, tv1=0.1, tv2=6.0):
    """Noise-free estimates of ``theta`` (one run) and unit weights, shapes (1, nf)."""
    hpe, hpx = pilot_model_frf(theta, omega, tv1, tv2)
    ones = np.ones((1, omega.size))
    return hpe[None], hpx[None], ones, ones


def _noisy(runs, level, seed, omega=OMEGA):
    """Table 1's responses plus complex Gaussian noise of std ``level |H|`` per part."""
    rng = np.random.default_rng(seed)
    hpe, hpx = pilot_model_frf(PilotModelParameters().fit_vector(), omega)
    spe, spx = level * np.abs(hpe), level * np.abs(hpx)
    shape = (runs, omega.size)
    y_pe = hpe + spe * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape))
    y_px = hpx + spx * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape))
    return y_pe, y_px, spe, spx


# ------------------------------------------------------------------------- known answers
@pytest.mark.parametrize(("truth", "tv1", "tv2"), PILOTS)
def test_noise_free_data_give_the_true_parameters(truth, tv1, tv2):
    data = _data(truth, OMEGA, tv1, tv2)
    start = truth * START_FACTOR + START_SHIFT
    theta, cost, conv, n_it = _solve(start[None], OMEGA, *data, np.zeros(1), tv1, tv2)
    assert_allclose(theta[0], truth, rtol=EXACT_RTOL)
    assert conv[0] and 1 <= n_it[0] < FitSettings().max_iter
    # chi^2 of an exact fit: rounding of 4 nf residuals of order 1e-16 |H|, |H| <~ 10
    assert cost[0] < 1e-20


def test_problems_are_independent_of_their_batch():
    """A batch of problems (several starts per run) is each problem solved alone."""
    truth = PilotModelParameters().fit_vector()
    y_pe, y_px, spe, spx = _noisy(3, 0.1, seed=5)
    w = (np.broadcast_to(1 / spe, y_pe.shape), np.broadcast_to(1 / spx, y_px.shape))
    starts = np.stack([truth * START_FACTOR, truth / START_FACTOR, truth] * 3)
    rows = np.repeat(np.arange(3), 3)
    batch = _solve(starts, OMEGA, y_pe, y_px, *w, rows)
    for i in range(starts.shape[0]):
        alone = _solve(starts[i : i + 1], OMEGA, y_pe, y_px, *w, rows[i : i + 1])
        for got, want in zip(batch, alone, strict=True):
            np.testing.assert_array_equal(got[i], want[0])  # the same operations


# ----------------------------------------------------------------------- against scipy
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_minimum_equals_scipy_least_squares_from_the_same_start(seed):
    y_pe, y_px, spe, spx = _noisy(4, 0.1, seed)
    s = FitSettings()
    p = prepare_problem(OMEGA, y_pe, y_px, spe, spx, batched=True)
    starts = select_starts(p, 0.1, 6.0, s, None)[:, 0]  # the best grid start of each run
    theta, cost, conv, _ = _solve(starts, OMEGA, p.y_pe, p.y_px, p.w_pe, p.w_px, np.arange(4))
    one = FitSettings(multistart=False)
    for i in range(4):
        start = PilotModelParameters().with_fit_vector(starts[i])
        ref = fit_pilot_model(OMEGA, y_pe[i], y_px[i], spe, spx, start=start, settings=one)
        # both stop on relative tolerances 1e-10 of cost and step; agreement observed ~1e-8
        # in the parameters, ~1e-13 in the cost (the cost is flat to second order there)
        assert conv[i] and ref.converged
        assert_allclose(theta[i], ref.theta, rtol=1e-6)
        assert_allclose(cost[i], ref.cost, rtol=1e-9)


def test_a_parameter_held_by_its_bound_ends_on_it():
    """Bounds that exclude Table 1's omega_nm (12 rad/s) and tau_vl (2.93 s)."""
    truth = PilotModelParameters().fit_vector()
    y_pe, y_px, spe, spx = _noisy(2, 0.05, seed=7)
    bounds = dict(FitSettings().bounds, omega_nm=(1.0, 10.0), tau_vl=(3.5, 20.0))
    # tolerances 1e-14: with omega_nm held the cost is flat along zeta_nm-Km, where the default
    # 1e-10 leaves the two solvers 3e-6 apart in zeta_nm (costs 1e-11 apart); at 1e-14 3e-8
    s = FitSettings(bounds=bounds, ftol=1e-14, xtol=1e-14)
    p = prepare_problem(OMEGA, y_pe, y_px, spe, spx, batched=True)
    start = np.clip(truth, s.lower, s.upper)[None].repeat(2, axis=0)
    theta, cost, conv, _ = _solve(start, OMEGA, p.y_pe, p.y_px, p.w_pe, p.w_px, [0, 1], settings=s)
    assert np.all(conv)
    # clipped to the box: on the bound exactly
    np.testing.assert_array_equal(theta[:, 6], 10.0)
    np.testing.assert_array_equal(theta[:, 1], 3.5)
    # first-order conditions of the bounded minimum: the gradient of chi^2 / 2 points out of
    # the box at the bounds and vanishes (relative to the curvature) at the free parameters
    A, g = normal_equations(theta, p, np.arange(2), 0.1, 6.0)
    assert np.all(g[:, 6] < 0) and np.all(g[:, 1] > 0)
    free = [0, 2, 3, 4, 5]
    scale = np.sqrt(np.einsum("pii->pi", A)[:, free] * cost[:, None])
    # observed <= 3e-8 sqrt(A c); the stopping rules bound the cost decrease and the step, not
    # the gradient, hence the margin
    assert np.all(np.abs(g[:, free]) < 1e-6 * scale)
    # scipy (trust-region reflective, which stays strictly inside the box) reaches the same
    # bounded minimum
    one = FitSettings(bounds=bounds, multistart=False, ftol=1e-14, xtol=1e-14)
    for i in range(2):
        ref = fit_pilot_model(
            OMEGA,
            y_pe[i],
            y_px[i],
            spe,
            spx,
            start=PilotModelParameters().with_fit_vector(start[i]),
            settings=one,
        )
        assert_allclose(theta[i], ref.theta, rtol=1e-6)  # as in the unbounded comparison
        assert_allclose(cost[i], ref.cost, rtol=1e-9)


# -------------------------------------------------------------------- the kernel's rules
def test_a_start_of_non_finite_cost_is_not_refined():
    truth = PilotModelParameters().fit_vector()
    y_pe, y_px, _, _ = _data(truth, OMEGA)
    y_pe = np.concatenate([y_pe, y_pe])
    y_px = np.concatenate([y_px, y_px])
    y_pe[1, 3] = np.nan  # run 1 cannot be fitted
    w = np.ones_like(y_pe.real)
    start = np.stack([truth * START_FACTOR, truth * START_FACTOR])
    start[1, 2] = 5.0  # outside the box [0, 1] s: clipped
    theta, cost, conv, n_it = _solve(start, OMEGA, y_pe, y_px, w, w, [0, 1])
    assert np.isnan(cost[1]) and not conv[1] and n_it[1] == 0
    assert_allclose(theta[1], np.r_[start[1, :2], 1.0, start[1, 3:]], rtol=0)
    assert conv[0]
    assert_allclose(theta[0], truth, rtol=EXACT_RTOL)  # its neighbour in the batch is fitted


@pytest.mark.parametrize("max_iter", [1, 3])
def test_max_iter_reached_is_not_converged(max_iter):
    truth = PilotModelParameters().fit_vector()
    data = _data(truth, OMEGA)
    start = (truth * START_FACTOR + START_SHIFT)[None]
    s = FitSettings(max_iter=max_iter)
    _, cost, conv, n_it = _solve(start, OMEGA, *data, [0], settings=s)
    assert not conv[0] and n_it[0] == max_iter
    # steps are accepted only on a lower cost: the parameters moved downhill
    p = prepare_problem(OMEGA, data[0], data[1], None, None, batched=True)
    assert cost[0] < chi_square(start, p, np.zeros(1, int), 0.1, 6.0)[0]
    full = _solve(start, OMEGA, *data, [0])
    assert full[2][0] and full[3][0] > max_iter


def test_the_7x7_solve_against_numpy_and_on_a_singular_matrix():
    rng = np.random.default_rng(0)
    J = rng.standard_normal((40, 7))
    N = J.T @ J + np.diag(rng.uniform(0.1, 1, 7))
    b = rng.standard_normal(7)
    x = np.empty(7)
    assert fit_kernel._solve(N.copy(), b.copy(), x)
    # condition number ~ 1e2: the two eliminations agree to ~1e-14
    assert_allclose(x, np.linalg.solve(N, b), rtol=1e-12)
    singular = N.copy()
    singular[:, 4] = 0.0
    singular[4, :] = 0.0  # a zero pivot whatever the row exchanges
    assert not fit_kernel._solve(singular, b.copy(), x)
    with pytest.raises(np.linalg.LinAlgError):  # which numpy.linalg.solve raised
        np.linalg.solve(singular, b)
    not_finite = N.copy()
    not_finite[2, 3] = np.inf
    assert not fit_kernel._solve(not_finite, b.copy(), x)


def test_a_system_that_cannot_be_solved_stops_the_problem_unconverged():
    """Weights of 1e160 overflow J^T J (|dH|^2 w^2 > 1e308) while the residuals of exact data
    keep the cost finite: the damped system is not finite, the problem stops where it is."""
    truth = PilotModelParameters().fit_vector()
    y_pe, y_px, _, _ = _data(truth, OMEGA)
    start = np.stack([truth * START_FACTOR, truth])
    rows = [0, 1]
    y_pe, y_px = np.concatenate([y_pe, y_pe]), np.concatenate([y_px, y_px])
    w = np.stack([np.ones(OMEGA.size), np.full(OMEGA.size, 1e160)])
    theta, cost, conv, n_it = _solve(start, OMEGA, y_pe, y_px, w, w, rows)
    assert np.isfinite(cost[1]) and not conv[1] and n_it[1] == 1
    np.testing.assert_array_equal(theta[1], truth)  # no step taken
    assert conv[0]  # the other problem of the batch is not affected
    assert_allclose(theta[0], truth, rtol=EXACT_RTOL)


def test_one_compiled_version_serves_every_call():
    """Views, read-only and broadcast arrays and other integer types are converted, so that
    the kernel is not compiled again for each layout."""
    truth = PilotModelParameters().fit_vector()
    y_pe, y_px, spe, spx = _noisy(2, 0.05, seed=3)
    w_pe, w_px = np.broadcast_to(1 / spe, y_pe.shape), np.broadcast_to(1 / spx, y_px.shape)
    ref = _solve(
        truth[None].repeat(2, 0),
        OMEGA,
        y_pe,
        y_px,
        1 / spe[None].repeat(2, 0),
        1 / spx[None].repeat(2, 0),
        np.arange(2),
    )
    y_ro = y_pe.copy()
    y_ro.flags.writeable = False
    got = _solve(
        np.asfortranarray(truth[None].repeat(2, 0)),
        np.repeat(OMEGA, 2)[::2],
        y_ro,
        y_px,
        w_pe,
        w_px,
        np.arange(2, dtype=np.int32),
    )
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_array_equal(a, b)
    assert len(fit_kernel._lm_batch.signatures) == 1


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"theta0": np.ones((2, 6))}, "theta0 must have shape"),
        ({"y_px": np.ones((2, 5), complex)}, "y_px must have shape"),
        ({"rows": [0, 2]}, "rows must be 2 run indices"),
        ({"rows": [0]}, "rows must be 2 run indices"),
        ({"lo": np.zeros(6)}, "lo and hi must have shape"),
        ({"max_iter": 0}, "max_iter must be at least 1"),
    ],
)
def test_bad_arguments_are_refused(change, match):
    truth = PilotModelParameters().fit_vector()
    y_pe, y_px, w, _ = _data(truth, OMEGA)
    s = FitSettings()
    args = {
        "theta0": truth[None].repeat(2, 0),
        "omega": OMEGA,
        "y_pe": y_pe.repeat(2, 0),
        "y_px": y_px.repeat(2, 0),
        "w_pe": w.repeat(2, 0),
        "w_px": w.repeat(2, 0),
        "rows": [0, 1],
        "tv1": 0.1,
        "tv2": 6.0,
        "lo": s.lower,
        "hi": s.upper,
        "max_iter": 10,
        "ftol": 1e-10,
        "xtol": 1e-10,
    }
    with pytest.raises(InputError, match=match):
        lm_kernel(**(args | change))


def test_the_batched_fit_records_the_kernel():
    truth = PilotModelParameters().fit_vector()
    y_pe, y_px, _, _ = _data(truth, OMEGA)
    fit = fit_pilot_model_batch(OMEGA, y_pe, y_px)
    assert fit.settings["solver"] == "batched Levenberg-Marquardt (numba)"
    assert_allclose(fit.theta[0], truth, rtol=EXACT_RTOL)


# ------------------------------------------------------------------------ compile cache
_CACHE_PROBE = """
import numpy as np
from identification import fit_kernel
from identification.fit import FitSettings
from identification.pilot_model import PilotModelParameters, pilot_model_frf
from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET
s, th = FitSettings(), PilotModelParameters().fit_vector()
w = np.geomspace(0.4, 25.0, 20)
hpe, hpx = pilot_model_frf(th, w)
one = np.ones((1, 20))
fit_kernel.lm_kernel(th[None], w, hpe[None], hpx[None], one, one, [0], 0.1, 6.0, s.lower,
                     s.upper, 200, 1e-10, 1e-10)
st = fit_kernel._lm_batch.stats
print(len(st.cache_hits), len(st.cache_misses))
"""


@pytest.mark.slow
def test_a_new_process_loads_the_kernel_from_the_cache(tmp_path):
    """The first process compiles and writes the cache; the next one loads it (numba's
    cache_hits / cache_misses of the dispatcher)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    runs = [
        subprocess.run(
            [sys.executable, "-c", _CACHE_PROBE],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split()
        for _ in range(2)
    ]
    assert runs[0] == ["0", "1"]  # compiled
    assert runs[1] == ["1", "0"]  # loaded


def test_the_kernel_cost_equals_chi_square():
    """chi2_kernel (the compiled cost that ranks the grid starts) against the numpy criterion
    of fit_engine, on noisy runs and parameter rows spread over the box."""
    p = prepare_problem(OMEGA, *_noisy(8, 0.1, seed=3), batched=True)
    rng = np.random.default_rng(4)
    theta = PilotModelParameters().fit_vector() * rng.uniform(0.5, 1.5, (40, 7))
    rows = rng.integers(0, 8, 40)
    got = fit_kernel.chi2_kernel(theta, OMEGA, p.y_pe, p.y_px, p.w_pe, p.w_px, rows, 0.2, 4.0)
    # the same sums in another product order: equal to a few ulps of each term
    assert_allclose(got, chi_square(theta, p, rows, 0.2, 4.0), rtol=1e-12)
    with pytest.raises(InputError, match="rows must be 40 run indices"):
        fit_kernel.chi2_kernel(theta, OMEGA, p.y_pe, p.y_px, p.w_pe, p.w_px, rows + 8, 0.2, 4.0)


def test_the_kernel_fisher_matrix_equals_the_normal_equations():
    """fisher_kernel (the F of the CRLB) against fit_engine's numpy J^T J."""
    p = prepare_problem(OMEGA, *_noisy(8, 0.1, seed=5), batched=True)
    rng = np.random.default_rng(6)
    theta = PilotModelParameters().fit_vector() * rng.uniform(0.5, 1.5, (40, 7))
    rows = rng.integers(0, 8, 40)
    got = fit_kernel.fisher_kernel(theta, OMEGA, p.y_pe, p.y_px, p.w_pe, p.w_px, rows, 0.2, 4.0)
    want = normal_equations(theta, p, rows, 0.2, 4.0)[0]
    # sums of the same products in another order: equal to rounding of the largest terms
    scale = np.sqrt(np.einsum("pii->pi", want))
    assert_allclose(
        got / (scale[:, :, None] * scale[:, None, :]),
        want / (scale[:, :, None] * scale[:, None, :]),
        rtol=0,
        atol=1e-13,
    )


def test_the_delays_cosines_and_sines_equal_libm():
    """The kernel's vectorised cos/sin against numpy's (libm) over the study's range of
    omega tau, across quadrant edges and zeros, and beyond the reduction's range."""
    rng = np.random.default_rng(7)
    x = np.concatenate(
        [rng.uniform(-60.0, 60.0, 20_000), np.arange(-40, 41) * np.pi / 4, [0.0, -0.0]]
    )
    far = np.array([2e5, -3e7, 1e12, np.inf, np.nan])
    for arg in (x, far):
        c, s = np.empty(arg.size), np.empty(arg.size)
        fit_kernel._sincos(arg, 1.0, c, s)
        # fdlibm's polynomials after an exact reduction: within one unit in the last place
        # of 1 (absolute; both functions are bounded by 1)
        with np.errstate(invalid="ignore"):  # numpy warns on cos(inf): NaN, as the kernel's
            want_c, want_s = np.cos(arg), np.sin(arg)
        assert_allclose(c, want_c, rtol=0, atol=np.spacing(1.0))
        assert_allclose(s, want_s, rtol=0, atol=np.spacing(1.0))


def test_the_grid_starts_ranked_by_the_kernel_cost_are_numpys():
    """select_starts ranks the grid by chi2_kernel: the same chosen grid points as a ranking by
    fit_engine's numpy chi_square, on 200 noisy runs at the paper's 24 input frequencies."""
    omega = np.sort(np.concatenate([PAPER_DISTURBANCE.omega, PAPER_TARGET.omega]))
    p = prepare_problem(omega, *_noisy(200, 0.1, seed=8, omega=omega), batched=True)
    s = FitSettings()
    grid = _grid_starts(p, 0.1, 6.0, s)
    R, nz = grid.shape[:2]
    numpy_cost = chi_square(grid.reshape(-1, 7), p, np.repeat(np.arange(R), nz), 0.1, 6.0)
    best = np.argsort(numpy_cost.reshape(R, nz), axis=1)[:, : s.n_refine]
    want = np.take_along_axis(grid, best[..., None], axis=1)
    np.testing.assert_array_equal(select_starts(p, 0.1, 6.0, s, None), want)
