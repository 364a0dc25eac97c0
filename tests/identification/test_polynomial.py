"""FRFs of the polynomial models, Eqs. (13)-(14), their variance, Eqs. (16)-(18), and their
simulated output, against known answers.

Known answers: the FRFs of a model of known coefficients written out by hand, finite
differences of those FRFs (the gradient of Eq. 18), the first-order expansion of ``|H|`` and
``angle H`` by hand and by Monte Carlo (the sign of the ``C3`` term of Eq. 16), and the exact
output of a noise-free process, started from rest and from unknown initial conditions.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from identification.arx import ArxModel
from identification.checks import SignalError
from identification.polynomial import frf_variance

DT = 0.1


def _true_model(process, theta=None) -> ArxModel:
    """The process's own coefficients as an :class:`ArxModel` (covariance arbitrary)."""
    th = process.theta if theta is None else theta
    p = th.size
    return ArxModel(
        *process.orders,
        dt=process.dt,
        theta=th,
        P=np.eye(p) * 1e-4,
        noise_variance=0.01,
        n_samples=1000,
        loss=0.01,
    )


def test_frf_is_eqs_13_14_and_its_gradient_matches_finite_differences(arx_process) -> None:
    m = _true_model(arx_process)
    w = np.array([0.3, 3.0, 20.0])
    Hpe, Hpx, ge, gx = m._frf_and_gradient(w)
    # Eqs. (13)-(14) by hand: Be z^-2 / A and Bx z^-4 / A for the input x' = -x. The same
    # polynomials evaluated two ways: rounding only.
    he, hx = arx_process.frf(w)
    assert_allclose(Hpe, he, rtol=1e-12)
    assert_allclose(Hpx, hx, rtol=1e-12)
    h = 1e-7
    for k in range(m.theta.size):
        d = np.zeros_like(m.theta)
        d[k] = h
        up = dataclasses.replace(m, theta=m.theta + d).frf(w)
        dn = dataclasses.replace(m, theta=m.theta - d).frf(w)
        # Central differences: error O(h^2) ~ 1e-14 plus rounding ~1e-16/h ~ 1e-9.
        assert_allclose(ge[k], (up[0] - dn[0]) / (2 * h), atol=1e-7)
        assert_allclose(gx[k], (up[1] - dn[1]) / (2 * h), atol=1e-7)


def test_frf_variance_uses_the_delta_method_sign() -> None:
    # H = t1 + j t2 is linear in theta, so C1 = var(Re H), C2 = var(Im H), C3 = cov(Re, Im).
    # For H = 1 + j and strongly correlated parts, |H| = sqrt(2) and, to first order,
    # d|H| = (dRe + dIm) / sqrt(2): Var|H| = (C1 + 2 C3 + C2) / 2. Eq. (16) as printed has
    # -2 C3, which would give (C1 - 2 C3 + C2) / 2 -- here 0.1 instead of 1.9 times C1.
    P = np.array([[1.0, 0.9], [0.9, 1.0]]) * 1e-6
    g = np.array([[1.0], [1.0j]])
    var_mag, var_phase = frf_variance(np.array([1 + 1j]), g, P)
    # The same closed form computed two ways: rounding only.
    assert_allclose(var_mag, (1 + 2 * 0.9 + 1) / 2 * 1e-6, rtol=1e-12)
    # Phase: d angle = (-Im dRe + Re dIm) / |H|^2 = (dIm - dRe) / 2 -> (C1 - 2 C3 + C2) / 4.
    assert_allclose(var_phase, (180 / np.pi) ** 2 * (2 - 1.8) / 4 * 1e-6, rtol=1e-12)
    # Monte Carlo of the nonlinear |H| and angle: the covariance is tiny, so the first-order
    # expansion is exact to ~1e-3; a variance from 2e5 samples has a relative sampling error
    # of sqrt(2 / 2e5) = 0.3 %, so 2 % is 6 of them (and the wrong sign is off by 19 times).
    rng = np.random.default_rng(3)
    t = rng.multivariate_normal([1.0, 1.0], P, size=200_000)
    h = t[:, 0] + 1j * t[:, 1]
    assert_allclose(np.abs(h).var(), var_mag[0], rtol=0.02)
    assert_allclose(np.degrees(np.angle(h)).var(), var_phase[0], rtol=0.02)


def test_simulation_reproduces_a_noise_free_process(arx_process) -> None:
    m = _true_model(arx_process)
    u, e, x = (s[0] for s in arx_process.simulate(np.random.default_rng(6), 1, 600, sigma=0.0))
    # From rest, the model's output is the process's: the same recursion, rounding only.
    assert_allclose(m.simulate(e, x), u, atol=1e-12 * np.abs(u).max())
    # Cut at sample 200, the process is not at rest: the free response of 1/A spanned by
    # m = 6 impulse responses is exactly what is missing, so the least-squares initial
    # conditions recover u (rounding only); from rest the transient is visible.
    cut = slice(200, None)
    assert_allclose(m.simulate(e[cut], x[cut], u[cut]), u[cut], atol=1e-9 * np.abs(u).max())
    assert np.abs(m.simulate(e[cut], x[cut]) - u[cut])[:20].max() > 1e-3 * np.abs(u).max()
    # A batch model simulates each run with its own coefficients.
    batch = dataclasses.replace(m, theta=np.stack([m.theta, m.theta]), P=np.stack([m.P, m.P]))
    two = batch.simulate(np.stack([e, e]), np.stack([x, x]), np.stack([u, u]))
    assert_allclose(two, np.stack([u, u]), atol=1e-9 * np.abs(u).max())
    with pytest.raises(SignalError, match="u must have the shape of e"):
        m.simulate(e, x, u[:-1])
    with pytest.raises(SignalError, match="a model of 2 runs needs e and x of shape"):
        batch.simulate(e, x)


def test_stability_is_that_of_the_poles(arx_process) -> None:
    assert _true_model(arx_process).is_stable() is True  # poles 0.8 and 0.6 exp(+-0.5j)
    unstable = arx_process.theta.copy()
    unstable[:3] = np.poly([1.1, 0.5, 0.2])[1:]  # a pole at 1.1, outside the unit circle
    assert _true_model(arx_process, unstable).is_stable() is False


def test_is_stable_batched_equals_np_roots() -> None:
    """The batched companion-matrix test equals ``np.roots`` run by run (known answer: runs
    drawn from AR(1) processes with poles 0.5 and 1.02, so about half the fits are unstable)."""
    from identification.arx import arx_fit
    from identification.polynomial import _polymul_batch

    rng = np.random.default_rng(3)
    runs, n = 40, 400
    pole = np.where(np.arange(runs) % 2 == 0, 0.5, 1.02)
    w = rng.standard_normal((runs, n))
    u = np.zeros((runs, n))
    for t in range(1, n):
        u[:, t] = pole * u[:, t - 1] + w[:, t]
    e, x = rng.standard_normal((2, runs, n))
    model = arx_fit(u, e, x, 0.1, (3, 2, 2, 1, 1))
    den = _polymul_batch(model.A, model.F)
    expected = np.array([np.all(np.abs(np.roots(d)) < 1) for d in den])
    assert 5 < expected.sum() < 35  # both kinds present
    assert np.array_equal(model.is_stable(), expected)
