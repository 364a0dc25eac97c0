"""The triangular factors and least-squares solves of identification/tsqr.py, against known
answers.

Known answers used here:

* LAPACK's Householder QR (``numpy.linalg.qr(mode="r")``): :func:`householder_r` runs the
  same algorithm (``dgeqr2``, same reflector signs), so its ``R`` must equal LAPACK's to
  rounding, signs included;
* ``numpy.linalg.lstsq`` and ``inv(Phi^T Phi)`` on well-conditioned problems for
  :func:`lstsq_from_r`;
* a least-squares problem of exact solution by construction, ``y = X theta* + r`` with ``r``
  orthogonal to the columns of ``X``, condition 1e8: a backward-stable QR solves it to
  about ``cond * eps``, where the normal equations (error ``cond^2 * eps``, about 1) would not;
* the assembled regression: :func:`lagged_r` must equal :func:`householder_r` of the matrix
  written out by hand bit for bit (same arithmetic on the same numbers);
* the same numbers in read-only, writable, mixed or non-contiguous arrays: the same factor
  bit for bit, from one compiled version of each kernel;
* a column of subnormal entries (1e-310): LAPACK's QR of it is finite, and so must ours be.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from identification import tsqr
from identification.arx import _columns, _regression, arx_fit
from identification.episode import Episode
from identification.errors import InputError
from identification.orders import ArxOrders, OrderError
from identification.tsqr import householder_r, lagged_r, lstsq_from_r, tsqr_r

EPS = np.finfo(float).eps


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("shape", [(50, 7), (3, 300, 22), (2, 2, 40, 40), (1, 1)])
def test_householder_r_equals_lapack_qr(shape: tuple[int, ...]) -> None:
    X = np.random.default_rng(1).standard_normal(shape)
    keep = X.copy()
    R = householder_r(X)
    # One algorithm, different summation order: rounding, a few eps times the row count.
    assert _rel(R, np.linalg.qr(X, mode="r")) <= 10 * shape[-2] * EPS
    assert_array_equal(np.tril(R, -1), 0.0)
    assert_array_equal(X, keep)  # not overwritten without overwrite=True


def test_householder_r_overwrite_uses_the_column_major_buffer() -> None:
    T = np.random.default_rng(2).standard_normal((4, 6, 100))  # (runs, k, N): columns
    X = np.swapaxes(T, -1, -2)
    ref = householder_r(X)
    row_major = np.ascontiguousarray(X)
    assert_array_equal(householder_r(row_major, overwrite=True), ref)  # copied: same numbers
    assert_array_equal(row_major, X)
    assert_array_equal(householder_r(X, overwrite=True), ref)
    assert not np.array_equal(T, np.swapaxes(row_major, -1, -2))  # the buffer was used


def test_householder_r_special_columns() -> None:
    # Already triangular (nothing below the diagonal, H_j = I): R is the matrix itself, as
    # LAPACK leaves it (negative diagonal entries kept).
    U = np.triu(np.random.default_rng(3).standard_normal((5, 5)))
    X = np.vstack([U, np.zeros((20, 5))])
    assert_array_equal(householder_r(X), U)
    assert_allclose(np.linalg.qr(X, mode="r"), U, rtol=0, atol=0)
    # Tiny and huge entries: the sums of squares are rescaled, not under/overflowed.
    Y = np.random.default_rng(4).standard_normal((30, 4))
    for scale in (1e-200, 1e200):
        R = householder_r(scale * Y)
        assert np.all(np.isfinite(R))
        # Rescaled arithmetic: rounding, as in the unscaled case.
        assert _rel(R, scale * np.linalg.qr(Y, mode="r")) <= 300 * EPS
    # Columns of very different scales (each scaled by a power of two before the QR).
    D = np.array([1e-150, 1.0, 1e150, 1e-3])
    R = householder_r(Y * D)
    ref = np.linalg.qr(Y * D, mode="r")
    # Column by column relative to its own size: rounding only.
    assert np.all(np.abs(R - ref) <= 300 * EPS * np.max(np.abs(ref), axis=0))


def test_householder_r_refuses_wide_or_flat_input() -> None:
    with pytest.raises(InputError, match=r"N >= k; got \(3, 5\)"):
        householder_r(np.ones((3, 5)))
    with pytest.raises(InputError, match="tall matrices"):
        householder_r(np.ones(4))


def test_lstsq_from_r_equals_lstsq_and_normal_matrix_inverse() -> None:
    rng = np.random.default_rng(5)
    Phi = rng.standard_normal((3, 400, 6))
    y = rng.standard_normal((3, 400))
    theta, G, rss = lstsq_from_r(householder_r(np.concatenate([Phi, y[..., None]], axis=-1)))
    for i in range(3):
        ref, res, *_ = np.linalg.lstsq(Phi[i], y[i], rcond=None)
        # Condition ~1.1: two backward-stable solvers agree to rounding.
        assert_allclose(theta[i], ref, rtol=1e-12, atol=1e-14)
        assert_allclose(rss[i], res[0], rtol=1e-12)
        # Well-conditioned, so the explicit inverse of the normal matrix is a fair reference.
        assert_allclose(G[i], np.linalg.inv(Phi[i].T @ Phi[i]), rtol=1e-12, atol=1e-16)
    assert_array_equal(G, np.swapaxes(G, -1, -2))  # from one triangle: exactly symmetric


def test_ill_conditioned_problem_of_known_solution() -> None:
    rng = np.random.default_rng(6)
    N, p, cond = 600, 8, 1e8
    Q, _ = np.linalg.qr(rng.standard_normal((N, p + 1)))
    V, _ = np.linalg.qr(rng.standard_normal((p, p)))
    X = (Q[:, :p] * np.logspace(0, -np.log10(cond), p)) @ V.T
    theta_true = rng.standard_normal(p)
    r = 1e-3 * Q[:, p]  # orthogonal to the columns of X: the exact least-squares residual
    y = X @ theta_true + r
    theta, _, rss = lstsq_from_r(householder_r(np.column_stack([X, y])))
    # Backward stable: error ~ cond * eps (1e-8) times a small factor, plus the
    # cond^2 * eps * |r| / (|X| |theta|) term (~1e-3 here); the normal equations would lose
    # every digit (cond^2 * eps ~ 2). The same bound holds for LAPACK's lstsq.
    bound = 100 * cond * EPS + cond**2 * EPS * np.linalg.norm(r) / np.linalg.norm(theta_true)
    err = np.linalg.norm(theta - theta_true) / np.linalg.norm(theta_true)
    ref = np.linalg.lstsq(X, y, rcond=None)[0]
    assert err <= bound
    assert np.linalg.norm(ref - theta_true) / np.linalg.norm(theta_true) <= bound
    assert_allclose(rss, 1e-6, rtol=1e-6)  # |r|^2, to the bound's relative accuracy


def test_lagged_r_equals_the_assembled_regression_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    u, e, x = rng.standard_normal((3, 5, 300))
    o = ArxOrders(5, 8, 8, 4, 3)
    R = lagged_r((u, e, x), _columns(o), o.max_lag)
    assert_array_equal(R, householder_r(_regression(u, e, -x, o, o.max_lag)))
    # And LAPACK's factor of it to rounding.
    assert _rel(R, np.linalg.qr(_regression(u, e, -x, o, o.max_lag), mode="r")) <= 1e-13
    assert _rel(np.abs(R), np.abs(tsqr_r(_regression(u, e, -x, o, o.max_lag)))) <= 1e-13


def test_lagged_r_refuses_bad_columns() -> None:
    s = np.ones((2, 50))
    with pytest.raises(
        InputError, match=r"one shape \(runs, n\); got shapes \[\(2, 50\), \(2, 49\)\]"
    ):
        lagged_r((s, np.ones((2, 49))), [(0, 0, 1.0)], 0)
    with pytest.raises(InputError, match=r"got shapes \[\(50,\)\]"):
        lagged_r((np.ones(50),), [(0, 0, 1.0)], 0)
    with pytest.raises(InputError, match="at least one column"):
        lagged_r((s,), [], 0)
    with pytest.raises(InputError, match="integer"):
        lagged_r((s,), [(0, 1.5, 1.0)], 2)
    with pytest.raises(InputError, match="signal index"):
        lagged_r((s,), [(1, 0, 1.0)], 0)
    with pytest.raises(InputError, match="lags must lie"):
        lagged_r((s,), [(0, 3, 1.0)], 2)


def test_arx_batch_fit_equals_lstsq_run_by_run() -> None:
    # A batch of the study's orders on coloured signals (condition ~1e3): every run's theta,
    # P, sigma^2 and loss are numpy.linalg.lstsq's on its own regression.
    rng = np.random.default_rng(8)
    kern = np.ones(4) / 4
    e, x, nw = rng.standard_normal((3, 6, 400))
    e = np.apply_along_axis(lambda s: np.convolve(s, kern, "same"), 1, e)
    u = 0.8 * np.roll(e, 4, axis=1) - 0.5 * np.roll(x, 3, axis=1) + 0.1 * nw
    o = ArxOrders(5, 8, 8, 4, 3)
    m = arx_fit(u, e, x, 0.1, o)
    for i in range(6):
        reg = _regression(u[i], e[i], -x[i], o, o.max_lag)
        phi, y = reg[:, :-1], reg[:, -1]
        theta, rss, *_ = np.linalg.lstsq(phi, y, rcond=None)
        N = phi.shape[0]
        # cond(phi) * eps ~ 1e-13: rounding only.
        assert_allclose(m.theta[i], theta, rtol=1e-10, atol=1e-12)
        assert_allclose(m.loss[i], rss[0] / N, rtol=1e-12)
        assert_allclose(m.noise_variance[i], rss[0] / (N - o.n_params), rtol=1e-12)
        P = rss[0] / (N - o.n_params) * np.linalg.inv(phi.T @ phi)
        # The reference inverts the normal matrix (error ~ cond^2 * eps ~ 1e-10).
        assert_allclose(m.P[i], P, rtol=1e-8, atol=1e-14 * np.abs(P).max())
    # One rank-deficient run (x a lagged copy of e) refuses the whole batch, as before.
    x[2] = np.roll(e[2], 1)
    with pytest.raises(OrderError, match="rank deficient"):
        arx_fit(u, e, x, 0.1, o)


def _signals(seed: int = 9) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return tuple(np.random.default_rng(seed).standard_normal((3, 4, 120)))


def _read_only(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


def test_lagged_r_and_arx_fit_take_read_only_and_mixed_signals() -> None:
    u, e, x = _signals()
    o = ArxOrders(3, 2, 2, 1, 2)
    ref = lagged_r((u, e, x), _columns(o), o.max_lag)
    variants = [
        (_read_only(u), e, _read_only(x)),  # mixed: an episode's u, x and a computed e
        tuple(_read_only(s) for s in (u, e, x)),
        (np.asfortranarray(u), e[:, :].copy(order="F"), x),  # copied to C order
        (u, np.hstack([e, e])[:, : e.shape[1]], x),  # a strided view, copied
    ]
    for sig in variants:
        # The same numbers through the same arithmetic: bit for bit.
        assert_array_equal(lagged_r(sig, _columns(o), o.max_lag), ref)
    # The episode's signals are read-only views (the crash the mixed case guards against).
    ep = Episode(t=0.1 * np.arange(120), ft=e + x, fd=0 * e, e=e, u=u, x=x, dt=0.1)
    assert not ep.u.flags.writeable
    m = arx_fit(ep.u, e.copy(), ep.x, ep.dt, o)
    assert_array_equal(m.theta, arx_fit(u, e, x, 0.1, o).theta)


def test_lagged_r_t0_must_be_an_integer() -> None:
    u, e, x = _signals()
    cols = [(0, 1, -1.0), (1, 2, 1.0), (0, 0, 1.0)]
    ref = lagged_r((u, e, x), cols, 2)
    assert_array_equal(lagged_r((u, e, x), cols, np.int32(2)), ref)  # an integer type
    assert_array_equal(lagged_r((u, e, x), cols, np.int64(2)), ref)
    for bad in (2.0, np.float64(2.0), "2"):
        with pytest.raises(InputError, match="integer t0"):
            lagged_r((u, e, x), cols, bad)
    with pytest.raises(InputError, match="lags must lie"):
        lagged_r((u, e, x), [(0, 0, 1.0)], -1)


def test_one_compiled_version_serves_every_call() -> None:
    u, e, x = _signals()
    cols = [(0, 1, -1.0), (1, 2, 1.0), (2, 2, -1.0), (0, 0, 1.0)]
    for sig, t0 in [
        ((u, e, x), 2),
        ((_read_only(u), e, x), np.int32(3)),
        (tuple(_read_only(s) for s in (u, e, x)), 2),
        ((np.asfortranarray(u), e, _read_only(x)), np.int64(2)),
        ((u.astype(np.float32), e, x), 2),
    ]:
        R = lagged_r(sig, cols, t0)
        for Rin in (R, _read_only(R), np.asfortranarray(R), R[:, ::1, ::1].copy()):
            lstsq_from_r(Rin)
    three = [s for s in tsqr._lagged_r.signatures if len(s[0]) == 3]  # 3 signals
    assert len(three) == 1
    assert len(tsqr._solve_upper.signatures) == 1


def test_lstsq_from_r_refuses_a_non_square_r() -> None:
    for bad in (np.ones(3), np.ones((3, 4)), np.ones((2, 4, 3)), np.ones((0, 0))):
        with pytest.raises(
            InputError,
            match=rf"R of shape \(\.\.\., k, k\), k >= 1; got {re.escape(str(bad.shape))}",
        ):
            lstsq_from_r(bad)


def test_subnormal_columns_factor_finitely() -> None:
    Y = np.random.default_rng(10).standard_normal((30, 4))
    tiny = 2.0**-1074  # spacing of the subnormal numbers
    for D in ([1.0, 1e-310, 1.0, 1.0], [1e-310] * 4, [1e307, 1.0, 1e-310, 5e-324]):
        X = Y * np.array(D)
        R = householder_r(X)
        ref = np.linalg.qr(X, mode="r")
        assert np.all(np.isfinite(R))
        # Column by column relative to its own size, rounding as in the normal case, plus a
        # few units of the subnormal spacing: an entry of a subnormal column is rounded to a
        # multiple of 2**-1074 (by both QRs, in different orders).
        assert np.all(np.abs(R - ref) <= 300 * EPS * np.max(np.abs(ref), axis=0) + 8 * tiny)
    # lagged_r scales its signals the same way: a subnormal signal factors finitely, equal to
    # householder_r of the assembled regression bit for bit.
    u, e, x = _signals()
    o = ArxOrders(3, 2, 2, 1, 2)
    x = 1e-310 * x
    R = lagged_r((u, e, x), _columns(o), o.max_lag)
    assert np.all(np.isfinite(R))
    assert_array_equal(R, householder_r(_regression(u, e, -x, o, o.max_lag)))


def test_exponents_agree_with_their_docstring() -> None:
    amax = np.array([np.inf, np.nan, 0.0, 1.0, 0.75, 3e-300, 1e300, 1e-310, 5e-324, 1.7e308])
    e = tsqr._exponents(amax)
    assert_array_equal(e[:3], 0)  # non-finite and zero
    scaled = np.ldexp(amax[3:7], -e[3:7])
    assert np.all((scaled >= 0.5) & (scaled < 1.0))  # normal: in [0.5, 1)
    assert_array_equal(e[7:9], -1022)  # subnormal: clipped, 2**1022 finite
    scaled = np.ldexp(amax[7:9], -e[7:9])
    assert np.all((scaled >= 2.0**-52) & (scaled < 0.5))
    assert e[9] == 1022 and 1.0 <= np.ldexp(amax[9], -1022) < 4.0  # clipped at the top
    assert np.all(np.isfinite(np.ldexp(1.0, -e))) and np.all(np.ldexp(1.0, e) > 0)


def test_householder_r_overwrite_leaves_a_read_only_input_alone() -> None:
    T = np.random.default_rng(11).standard_normal((2, 3, 40))
    X = _read_only(np.swapaxes(T, -1, -2))  # column-major but read-only: copied
    keep = X.copy()
    assert_array_equal(householder_r(X, overwrite=True), householder_r(keep))
    assert_array_equal(X, keep)
