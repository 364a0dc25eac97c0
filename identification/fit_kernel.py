r"""The bounded Levenberg-Marquardt method of the batched pilot-model fit, compiled with numba.

:func:`lm_kernel` refines ``P`` parameter rows of the seven-parameter pilot model (Fig. 5,
Table 1) against the estimates of their runs, one problem after another in compiled loops:
each problem is small (7 parameters, ``nf`` frequencies, two responses), so the batch is
solved fastest without array operations whose per-call overhead dominates. The criterion is
the ``chi^2`` of :mod:`identification.fit` (weighted complex errors of ``Hpe`` and ``Hpx``);
the model and its derivatives are those of
:func:`identification.fit_engine.pilot_model_jacobian` (Eqs. (19), (20)), written out per
frequency in real arithmetic where that is cheaper (``1 / D`` from ``|D|^2``, the delays from
``cos`` and ``sin``, these by vectorised polynomials within one ulp of libm's): equal to the
numpy expressions to rounding, not bit for bit (the sums of ``J^T J`` in the order that the
compiler vectorises). The cost evaluation that accepts a step keeps its delays' cosines and
sines, and the next iteration's normal equations use them instead of computing them again
(the same numbers). :func:`chi2_kernel` (the costs of the grid starts) and
:func:`fisher_kernel` (the ``F`` of the CRLB) give the same compiled criterion and normal
equations to :mod:`identification.fit_engine` and :mod:`identification.fit`.

Long module: the delays, the model, the 7x7 solve, the method and its three entry points
share private compiled functions (one numba cache, one set of rounding rules).

The method, per problem
-----------------------
Start: ``theta`` clipped to the box ``[lo, hi]``, damping ``lam = 1e-3``. A start of
non-finite cost is not refined (``converged`` False, 0 iterations). Each iteration (at most
``max_iter``, each counted in ``n_it``):

1. ``A = J^T J`` and ``g = J^T r`` (Gauss-Newton matrix and gradient of ``chi^2 / 2``).
2. A parameter on a bound whose gradient points out of the box (``theta <= lo`` and
   ``g > 0``, or ``theta >= hi`` and ``g < 0``) is frozen for this iteration: its row and
   column of ``A`` are replaced by those of the identity, its gradient by 0.
3. Marquardt's scaling ``d = max(diag A, 1e-12 max(diag A) + tiny)`` (``tiny`` the smallest
   normal double, so that a parameter without influence still gets a positive damping).
4. Up to 30 tries: solve ``(A + lam diag(d)) delta = -g`` (free parameters), clip
   ``theta + delta`` to the box; a trial of finite cost not above the current one is accepted
   and ``lam = max(lam / 3, 1e-12)``; otherwise ``lam = 4 lam``, and a rejected step that
   has shrunk below ``xtol`` (``|delta_i| <= xtol (|theta_i| + xtol)`` for all ``i``) or a
   damping above 1e16 leaves no descent: the problem has converged where it is.
5. After an accepted step the problem has converged when the cost fell by at most
   ``ftol`` of itself, when the step was below ``xtol`` (as in 4) or when the cost is at most
   1e-30 (an exact fit).

Thirty rejected tries without either outcome end the iteration only; the next one starts
with the damping reached (``4^30`` times larger).

A damped system that cannot be solved
-------------------------------------
The system is solved by Gaussian elimination with partial pivoting. In exact arithmetic it
is positive definite (``A`` is positive semidefinite, the damping positive), so it fails
only when its entries are not finite (an overflow of ``J^T J``: weights near 1e154 or more)
or a pivot is exactly zero. Then the problem stops at its last accepted parameters with
``converged`` False (the numpy version this kernel replaced let ``numpy.linalg.solve`` raise
``LinAlgError`` for the whole batch on a zero pivot, and counted non-finite systems as
converged once their damping passed 1e16).

Compilation
-----------
The kernel is compiled on its first call and cached next to this module (numba's
``cache=True``; ``NUMBA_CACHE_DIR`` moves the cache). A process forked after the first call
inherits the compiled code; any other process loads it from the cache. Every array is passed
as C-contiguous, writeable float64, complex128 or int64 so that one compiled version serves
every call.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.errors import InputError

__all__ = ["chi2_kernel", "fisher_kernel", "lm_kernel"]

_NP = 7
#: Damping tries per iteration, start damping, its floor and the damping that ends a problem.
_TRIES = 30
_LAM0 = 1e-3
_LAM_MIN = 1e-12
_LAM_STUCK = 1e16
#: Smallest normal double: the absolute floor of Marquardt's scaling.
_TINY = float(np.finfo(float).tiny)
#: A cost at or below this is an exact fit.
_COST_ZERO = 1e-30


# ============================================================================= the delays
#: Cody-Waite reduction by pi / 2 in three parts (fdlibm's ``pio2_1``, ``pio2_2``, ``pio2_3``:
#: the first two have 33 significant bits, so ``n P1`` and ``n P2`` are exact for
#: ``|n| < 2^20``).
_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO2 = (1.57079632673412561417e00, 6.07710050630396597660e-11, 2.02226624871116645580e-21)
#: Arguments beyond this [rad] take libm's cos and sin instead (reduction exact far beyond).
_REDUCE_MAX = 1e5
#: fdlibm's minimax coefficients of ``sin`` (x^3 ... x^13) and ``cos`` (x^4 ... x^14) on
#: ``[-pi/4, pi/4]``.
_S = (
    -1.66666666666666324348e-01,
    8.33333333332248946124e-03,
    -1.98412698298579493134e-04,
    2.75573137070700676789e-06,
    -2.50507602534068634195e-08,
    1.58969099521155010221e-10,
)
_C = (
    4.16666666666666019037e-02,
    -1.38888888888741095749e-03,
    2.48015872894767294178e-05,
    -2.75573143513906633035e-07,
    2.08757232129817482790e-09,
    -1.13596475577881948265e-11,
)


@numba.njit(cache=True)
def _sincos(omega, tau, c, s):
    """``cos(omega tau)`` and ``sin(omega tau)`` into ``c``, ``s`` (nf,), within 1 ulp of 1.

    Branch-free reduction and polynomials that the compiler vectorises over the frequencies
    (four times faster here than libm's ``cos`` and ``sin`` one by one; equal to them within
    one unit in the last place of 1, absolute). Arguments beyond ``_REDUCE_MAX`` or not finite
    take libm's functions.
    """
    P1, P2, P3 = _PIO2
    S1, S2, S3, S4, S5, S6 = _S
    C1, C2, C3, C4, C5, C6 = _C
    far = False
    for k in range(omega.size):
        x = omega[k] * tau
        far |= not (abs(x) <= _REDUCE_MAX)
        n = np.rint(x * _TWO_OVER_PI)
        r = ((x - n * P1) - n * P2) - n * P3
        z = r * r
        sp = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))))
        cp = 1.0 - 0.5 * z + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))))
        q = np.int64(n) & 3  # x = n pi / 2 + r: the quadrant
        odd = (q & 1) == 1
        sv, cv = (cp, sp) if odd else (sp, cp)
        s[k] = -sv if q >= 2 else sv
        c[k] = -cv if q == 1 or q == 2 else cv
    if far:
        for k in range(omega.size):
            c[k] = math.cos(omega[k] * tau)
            s[k] = math.sin(omega[k] * tau)


# ============================================================================= the model
# Complex numbers as (real, imaginary) pairs: a real factor then costs two products instead
# of the six of numba's complex product with a zero imaginary part (the same values for finite
# operands; the products are those of the complex expressions, in the same order).
@numba.njit(cache=True)
def _cmul(ar, ai, br, bi):
    """``(ar + j ai) (br + j bi)`` as numba computes it."""
    return ar * br - ai * bi, ar * bi + ai * br


@numba.njit(cache=True)
def _inverse_d(w, z, wn):
    """``1 / D`` with ``D = omega_nm^2 + 2 zeta omega_nm j omega + (j omega)^2`` (Eq. (20))."""
    dr = wn * wn - w * w
    di = 2.0 * z * wn * w
    m = dr * dr + di * di
    return dr / m, -di / m


@numba.njit(cache=True)
def _chi2(th, omega, hv, y_pe, y_px, w_pe, w_px, dl):
    """``chi^2`` of parameters ``th`` (7,) against one run (``y_*``, ``w_*`` of shape (nf,)).

    ``hv`` is ``Hv`` of Eq. (19) per frequency; the model of
    :func:`identification.pilot_model.pilot_model_frf` with ``Hnm = omega_nm^2 (1 / D)``.
    The delays' ``cos(omega tau_v)``, ``sin(omega tau_v)``, ``cos(omega tau_m)``,
    ``sin(omega tau_m)`` are written into ``dl`` (4, nf) (:func:`_sincos`), for the normal
    equations at ``th``.
    """
    Kv, tvl, tv, Km, tm, z, wn = th[0], th[1], th[2], th[3], th[4], th[5], th[6]
    _sincos(omega, tv, dl[0], dl[1])
    _sincos(omega, tm, dl[2], dl[3])
    total = 0.0
    for k in range(omega.size):
        w = omega[k]
        c_v, s_v, c_m, s_m = dl[0, k], dl[1, k], dl[2, k], dl[3, k]
        ir, ii = _inverse_d(w, z, wn)
        hr, hi = wn * wn * ir, wn * wn * ii  # Hnm
        kt = Kv * (tvl * w)  # Kv (1 + tau_vl j omega) exp(-j omega tau_v) Hnm
        pr, pi = _cmul(Kv * c_v + kt * s_v, kt * c_v - Kv * s_v, hr, hi)
        q = Km * (-w * w)  # Km (j omega)^2 Hv exp(-j omega tau_m) Hnm
        xr, xi = _cmul(q * hv[k].real, q * hv[k].imag, c_m, -s_m)
        xr, xi = _cmul(xr, xi, hr, hi)
        er, ei = (pr - y_pe[k].real) * w_pe[k], (pi - y_pe[k].imag) * w_pe[k]
        fr, fi = (xr - y_px[k].real) * w_px[k], (xi - y_px[k].imag) * w_px[k]
        total += er**2 + ei**2 + fr**2 + fi**2
    return total


@numba.njit(cache=True)
def _normal_equations(th, omega, gv, y_pe, y_px, w_pe, w_px, dl, A, g, jac):
    """``A = J^T J`` (7, 7) and ``g = J^T r`` (7,) of one problem, written into ``A``, ``g``.

    ``gv`` is ``(j omega)^2 Hv`` per frequency, ``dl`` the delays' cosines and sines at
    ``th`` (as :func:`_chi2` writes them), ``jac`` (11, 2 nf) work space: the weighted
    derivatives and residuals (:func:`_jacobian_rows`). The derivatives are those of
    :func:`identification.fit_engine.pilot_model_jacobian` (``Hpe`` depends on columns 0, 1,
    2, 5, 6, ``Hpx`` on 3, 4, 5, 6).
    """
    _jacobian_rows(th, omega, gv, y_pe, y_px, w_pe, w_px, dl, jac)
    pe = (0, 1, 2, 5, 6)
    px = (3, 4, 5, 6)
    for a in range(_NP):
        g[a] = 0.0
        for b in range(_NP):
            A[a, b] = 0.0
    for a in range(5):
        g[pe[a]] += _dot(jac[a], jac[5])
        for b in range(a, 5):
            A[pe[a], pe[b]] += _dot(jac[a], jac[b])
    for a in range(4):
        g[px[a]] += _dot(jac[6 + a], jac[10])
        for b in range(a, 4):
            A[px[a], px[b]] += _dot(jac[6 + a], jac[6 + b])
    for a in range(_NP):
        for b in range(a):
            A[a, b] = A[b, a]


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def _dot(u, v):
    """``u . v``, summed in whatever order the compiler vectorises (equal to rounding)."""
    s = 0.0
    for i in range(u.size):
        s += u[i] * v[i]
    return s


@numba.njit(cache=True)
def _jacobian_rows(th, omega, gv, y_pe, y_px, w_pe, w_px, dl, jac):
    """The weighted derivatives and residuals of one problem as rows of ``jac`` (11, 2 nf).

    Rows 0-4: ``Hpe``'s derivatives by columns 0, 1, 2, 5, 6, row 5 its residual; rows 6-9:
    ``Hpx``'s by columns 3, 4, 5, 6, row 10 its residual; each row the real parts at the
    ``nf`` frequencies, then the imaginary parts (so that ``Re(u^H v)`` is a dot product).
    """
    Kv, tvl, Km, z, wn = th[0], th[1], th[3], th[5], th[6]
    nf = omega.size
    for k in range(nf):
        w = omega[k]
        ir, ii = _inverse_d(w, z, wn)
        hr, hi = wn * wn * ir, wn * wn * ii  # Hnm
        c = -2.0 * wn * w
        zr, zi = -(c * ii), c * ir  # d ln H / d zeta_nm
        nr, ni = _cmul(2.0 * wn, 2.0 * z * w, ir, ii)
        nr, ni = 2.0 / wn - nr, -ni  # d ln H / d omega_nm
        c_v, s_v = dl[0, k], dl[1, k]
        er, ei = c_v * hr + s_v * hi, c_v * hi - s_v * hr  # exp(-j omega tau_v) Hnm
        tw = tvl * w
        br, bi = er - tw * ei, ei + tw * er  # (1 + tau_vl j omega) epe
        pr, pi = Kv * br, Kv * bi  # Hpe
        c_m, s_m = dl[2, k], dl[3, k]
        gr, gi = _cmul(
            gv[k].real * c_m + gv[k].imag * s_m, gv[k].imag * c_m - gv[k].real * s_m, hr, hi
        )
        xr, xi = Km * gr, Km * gi  # Hpx
        wp, wx = w_pe[k], w_px[k]
        kw = Kv * w
        jac[0, k], jac[0, nf + k] = br * wp, bi * wp
        jac[1, k], jac[1, nf + k] = -(kw * ei) * wp, (kw * er) * wp
        jac[2, k], jac[2, nf + k] = (w * pi) * wp, -(w * pr) * wp
        ar, ai = _cmul(pr, pi, zr, zi)
        jac[3, k], jac[3, nf + k] = ar * wp, ai * wp
        ar, ai = _cmul(pr, pi, nr, ni)
        jac[4, k], jac[4, nf + k] = ar * wp, ai * wp
        jac[5, k], jac[5, nf + k] = (pr - y_pe[k].real) * wp, (pi - y_pe[k].imag) * wp
        jac[6, k], jac[6, nf + k] = gr * wx, gi * wx
        jac[7, k], jac[7, nf + k] = (w * xi) * wx, -(w * xr) * wx
        ar, ai = _cmul(xr, xi, zr, zi)
        jac[8, k], jac[8, nf + k] = ar * wx, ai * wx
        ar, ai = _cmul(xr, xi, nr, ni)
        jac[9, k], jac[9, nf + k] = ar * wx, ai * wx
        jac[10, k], jac[10, nf + k] = (xr - y_px[k].real) * wx, (xi - y_px[k].imag) * wx


# ========================================================================== the 7x7 solve
@numba.njit(cache=True)
def _solve(N, b, x):
    """Solve ``N x = b`` (7 x 7) by Gaussian elimination with partial pivoting (``N``, ``b``
    destroyed).

    Returns
    -------
    bool
        ``False`` where a pivot is zero or not finite or ``x`` is not finite (``x`` then
        undefined): the system cannot be solved.
    """
    n = _NP  # a constant: the compiler unrolls the loops
    for j in range(n):
        p = j
        best = abs(N[j, j])
        for i in range(j + 1, n):
            if abs(N[i, j]) > best:
                best = abs(N[i, j])
                p = i
        if not (best > 0.0 and math.isfinite(best)):
            return False
        if p != j:
            for c in range(n):
                N[j, c], N[p, c] = N[p, c], N[j, c]
            b[j], b[p] = b[p], b[j]
        for i in range(j + 1, n):
            f = N[i, j] / N[j, j]
            for c in range(j + 1, n):
                N[i, c] -= f * N[j, c]
            b[i] -= f * b[j]
    for j in range(n - 1, -1, -1):
        s = b[j]
        for c in range(j + 1, n):
            s -= N[j, c] * x[c]
        x[j] = s / N[j, j]
        if not math.isfinite(x[j]):
            return False
    return True


# ======================================================================== one LM problem
@numba.njit(cache=True)
def _damped_step(th, cost, lam, A, g, lo, hi, xtol, run, trial, dl, work):
    """Steps 2-4 of the method for one iteration: up to 30 damped tries from ``th``.

    ``run`` is ``(omega, hv, y_pe, y_px, w_pe, w_px)`` of the problem's run, ``work``
    ``(keep, d, N, rhs, delta)`` scratch arrays. Writes an accepted trial into ``trial`` and
    its delays' cosines and sines into ``dl``.

    Returns
    -------
    outcome : int
        1 a step was accepted (cost in ``new_cost``), 2 no descent is left (converged),
        3 the damped system cannot be solved, 0 thirty tries were rejected.
    new_cost, lam : float
        The accepted trial's cost (else ``cost``) and the damping reached.
    """
    omega, hv, y_pe, y_px, w_pe, w_px = run
    keep, d, N, rhs, delta = work
    dmax = -np.inf
    for i in range(_NP):
        keep[i] = not ((th[i] <= lo[i] and g[i] > 0.0) or (th[i] >= hi[i] and g[i] < 0.0))
        dmax = max(dmax, A[i, i])
    for i in range(_NP):
        d[i] = max(A[i, i], 1e-12 * dmax + _TINY)
    for _ in range(_TRIES):
        for a in range(_NP):
            for b in range(_NP):
                N[a, b] = A[a, b] if keep[a] and keep[b] else 0.0
            N[a, a] = A[a, a] + lam * d[a] if keep[a] else 1.0
            rhs[a] = -g[a] if keep[a] else 0.0
        if not _solve(N, rhs, delta):
            return 3, cost, lam
        small = True
        for i in range(_NP):
            trial[i] = min(max(th[i] + delta[i], lo[i]), hi[i])
            small = small and abs(trial[i] - th[i]) <= xtol * (abs(th[i]) + xtol)
        ct = _chi2(trial, omega, hv, y_pe, y_px, w_pe, w_px, dl)
        if math.isfinite(ct) and ct <= cost:
            return 1, ct, max(lam / 3.0, _LAM_MIN)
        lam *= 4.0
        if small or lam > _LAM_STUCK:
            return 2, cost, lam
    return 0, cost, lam


@numba.njit(cache=True)
def _fit_one(th, run, gv, lo, hi, max_iter, ftol, xtol, work):
    """Refine one problem in place (``th``, (7,), within the box); the method of the module.

    ``run`` is ``(omega, hv, y_pe, y_px, w_pe, w_px)`` of its run, ``work`` the scratch
    arrays of :func:`_lm_batch`. The normal equations take the delays of the accepted trial's
    cost evaluation (two buffers, swapped on acceptance) instead of computing them again.

    Returns
    -------
    cost : float
    converged : bool
    n_it : int
    """
    omega, hv, y_pe, y_px, w_pe, w_px = run
    A, g, trial, jac, dl, dl_trial, step_work = work
    cost = _chi2(th, omega, hv, y_pe, y_px, w_pe, w_px, dl)
    if not math.isfinite(cost):
        return cost, False, 0
    lam = _LAM0
    for it in range(max_iter):
        _normal_equations(th, omega, gv, y_pe, y_px, w_pe, w_px, dl, A, g, jac)
        outcome, new_cost, lam = _damped_step(
            th, cost, lam, A, g, lo, hi, xtol, run, trial, dl_trial, step_work
        )
        if outcome == 2:
            return cost, True, it + 1
        if outcome == 3:
            return cost, False, it + 1
        if outcome == 0:
            continue
        small = True
        for i in range(_NP):
            small = small and abs(trial[i] - th[i]) <= xtol * (abs(trial[i]) + xtol)
            th[i] = trial[i]
        dl, dl_trial = dl_trial, dl
        done = (cost - new_cost) <= ftol * cost or small or new_cost <= _COST_ZERO
        cost = new_cost
        if done:
            return cost, True, it + 1
    return cost, False, max_iter


@numba.njit(cache=True)
def _vestibular(omega, tv1, tv2):
    """``Hv`` of Eq. (19) and ``(j omega)^2 Hv`` per frequency (complex, (nf,) each)."""
    hv = np.empty(omega.size, dtype=np.complex128)
    gv = np.empty(omega.size, dtype=np.complex128)
    for k in range(omega.size):
        jw = complex(0.0, omega[k])
        hv[k] = (1.0 + tv1 * jw) / (1.0 + tv2 * jw)
        gv[k] = jw * jw * (1.0 + tv1 * jw) / (1.0 + tv2 * jw)
    return hv, gv


@numba.njit(cache=True)
def _lm_batch(theta, omega, y_pe, y_px, w_pe, w_px, rows, tv1, tv2, lo, hi, max_iter, ftol, xtol):
    """Every problem of the batch in turn (``theta`` refined in place)."""
    P = theta.shape[0]
    cost = np.empty(P)
    converged = np.zeros(P, dtype=np.bool_)
    n_it = np.zeros(P, dtype=np.int64)
    nf = omega.size
    hv, gv = _vestibular(omega, tv1, tv2)
    step_work = (
        np.empty(_NP, dtype=np.bool_),
        np.empty(_NP),
        np.empty((_NP, _NP)),
        np.empty(_NP),
        np.empty(_NP),
    )
    work = (
        np.empty((_NP, _NP)),
        np.empty(_NP),
        np.empty(_NP),
        np.empty((11, 2 * nf)),
        np.empty((4, nf)),
        np.empty((4, nf)),
        step_work,
    )
    for i in range(P):
        r = rows[i]
        th = theta[i]
        for j in range(_NP):
            th[j] = min(max(th[j], lo[j]), hi[j])
        run = (omega, hv, y_pe[r], y_px[r], w_pe[r], w_px[r])
        cost[i], converged[i], n_it[i] = _fit_one(th, run, gv, lo, hi, max_iter, ftol, xtol, work)
    return cost, converged, n_it


@numba.njit(cache=True)
def _chi2_batch(theta, omega, y_pe, y_px, w_pe, w_px, rows, tv1, tv2):
    """``chi^2`` of every parameter row against its run (:func:`_chi2`), shape (P,)."""
    hv = _vestibular(omega, tv1, tv2)[0]
    dl = np.empty((4, omega.size))
    out = np.empty(theta.shape[0])
    for i in range(theta.shape[0]):
        r = rows[i]
        out[i] = _chi2(theta[i], omega, hv, y_pe[r], y_px[r], w_pe[r], w_px[r], dl)
    return out


@numba.njit(cache=True)
def _fisher_batch(theta, omega, y_pe, y_px, w_pe, w_px, rows, tv1, tv2):
    """``J^T J`` of every parameter row against its run (:func:`_normal_equations`)."""
    hv, gv = _vestibular(omega, tv1, tv2)
    dl = np.empty((4, omega.size))
    g = np.empty(_NP)
    jac = np.empty((11, 2 * omega.size))
    out = np.empty((theta.shape[0], _NP, _NP))
    for i in range(theta.shape[0]):
        r = rows[i]
        _chi2(theta[i], omega, hv, y_pe[r], y_px[r], w_pe[r], w_px[r], dl)  # the delays
        _normal_equations(
            theta[i], omega, gv, y_pe[r], y_px[r], w_pe[r], w_px[r], dl, out[i], g, jac
        )
    return out


# ============================================================================ entry point
def _array(value: ArrayLike, dtype: type, name: str, ndim: int) -> NDArray:
    """``value`` as a C-contiguous writeable array of ``dtype`` with ``ndim`` axes."""
    arr = np.require(np.asarray(value, dtype=dtype), dtype, ("C", "W", "A"))
    if arr.ndim != ndim:
        raise InputError(f"{name} must have {ndim} axes; got shape {arr.shape}")
    return arr


def _problems(
    theta0: ArrayLike,
    omega: ArrayLike,
    y_pe: ArrayLike,
    y_px: ArrayLike,
    w_pe: ArrayLike,
    w_px: ArrayLike,
    rows: ArrayLike,
) -> tuple[NDArray, NDArray, list[NDArray], list[NDArray], NDArray]:
    """Checked copies of the parameter rows and of the runs (``theta``, ``omega``, ``[y_pe,
    y_px]``, ``[w_pe, w_px]``, ``rows``), as :func:`lm_kernel` documents them."""
    theta = np.array(theta0, dtype=np.float64, order="C", copy=True)
    if theta.ndim != 2 or theta.shape[1] != _NP:
        raise InputError(f"theta0 must have shape (P, {_NP}); got {theta.shape}")
    om = _array(omega, np.float64, "omega", 1)
    ys = [_array(v, np.complex128, n, 2) for n, v in (("y_pe", y_pe), ("y_px", y_px))]
    ws = [_array(v, np.float64, n, 2) for n, v in (("w_pe", w_pe), ("w_px", w_px))]
    for name, arr in zip(("y_pe", "y_px", "w_pe", "w_px"), ys + ws, strict=True):
        if arr.shape != (ys[0].shape[0], om.size):
            raise InputError(f"{name} must have shape (R, nf = {om.size}); got {arr.shape}")
    rw = _array(rows, np.int64, "rows", 1)
    if rw.shape != (theta.shape[0],) or (rw.size and (rw.min() < 0 or rw.max() >= ys[0].shape[0])):
        raise InputError(f"rows must be {theta.shape[0]} run indices in [0, {ys[0].shape[0]})")
    return theta, om, ys, ws, rw


def chi2_kernel(
    theta: ArrayLike,
    omega: ArrayLike,
    y_pe: ArrayLike,
    y_px: ArrayLike,
    w_pe: ArrayLike,
    w_px: ArrayLike,
    rows: ArrayLike,
    tv1: float,
    tv2: float,
) -> NDArray[np.float64]:
    """``chi^2`` of ``P`` parameter rows, each against its run (the kernel's cost).

    Equal to :func:`identification.fit_engine.chi_square` to rounding; the cost with which
    :func:`lm_kernel` compares its steps.

    Parameters
    ----------
    theta : array_like, shape (P, 7)
        Parameter rows in ``FIT_PARAMETER_NAMES`` order (not clipped).
    omega, y_pe, y_px, w_pe, w_px, rows, tv1, tv2
        As in :func:`lm_kernel`.

    Returns
    -------
    ndarray, shape (P,)
        ``sum |(H_model - H_est) w|^2`` over both responses [-].

    Raises
    ------
    InputError
        For arrays of other shapes or rows outside ``[0, R)``.
    """
    th, om, ys, ws, rw = _problems(theta, omega, y_pe, y_px, w_pe, w_px, rows)
    return _chi2_batch(th, om, *ys, *ws, rw, float(tv1), float(tv2))


def fisher_kernel(
    theta: ArrayLike,
    omega: ArrayLike,
    y_pe: ArrayLike,
    y_px: ArrayLike,
    w_pe: ArrayLike,
    w_px: ArrayLike,
    rows: ArrayLike,
    tv1: float,
    tv2: float,
) -> NDArray[np.float64]:
    """Gauss-Newton matrices ``J^T J`` of ``P`` parameter rows: the Fisher information ``F``.

    Equal to ``identification.fit_engine.normal_equations(...)[0]`` to rounding (the kernel's
    own normal equations; :mod:`identification.fit`, Eq. (A4)).

    Parameters
    ----------
    theta, omega, y_pe, y_px, w_pe, w_px, rows, tv1, tv2
        As in :func:`chi2_kernel`.

    Returns
    -------
    ndarray, shape (P, 7, 7)
        ``Re sum dH^H (1 / sigma^2) dH`` over both responses.

    Raises
    ------
    InputError
        For arrays of other shapes or rows outside ``[0, R)``.
    """
    th, om, ys, ws, rw = _problems(theta, omega, y_pe, y_px, w_pe, w_px, rows)
    return _fisher_batch(th, om, *ys, *ws, rw, float(tv1), float(tv2))


def lm_kernel(
    theta0: ArrayLike,
    omega: ArrayLike,
    y_pe: ArrayLike,
    y_px: ArrayLike,
    w_pe: ArrayLike,
    w_px: ArrayLike,
    rows: ArrayLike,
    tv1: float,
    tv2: float,
    lo: ArrayLike,
    hi: ArrayLike,
    max_iter: int,
    ftol: float,
    xtol: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], NDArray[np.int64]]:
    """Bounded Levenberg-Marquardt refinement of ``P`` pilot-model problems (module notes).

    Parameters
    ----------
    theta0 : array_like, shape (P, 7)
        Starts in ``FIT_PARAMETER_NAMES`` order (clipped to the bounds; not modified).
    omega : array_like, shape (nf,)
        Frequencies [rad/s].
    y_pe, y_px : array_like of complex, shape (R, nf)
        Estimated ``Hpe``, ``Hpx`` of ``R`` runs [control unit / rad].
    w_pe, w_px : array_like, shape (R, nf)
        Weights ``1 / sigma_|H|`` of the residuals.
    rows : array_like of int, shape (P,)
        Run (row of ``y_*``, ``w_*``) of each problem, in ``[0, R)``.
    tv1, tv2 : float
        Held vestibular time constants [s], Eq. (19).
    lo, hi : array_like, shape (7,)
        Bounds.
    max_iter : int
        Iterations per problem, at least 1.
    ftol, xtol : float
        Relative tolerances on the cost decrease and on the step.

    Returns
    -------
    theta : ndarray, shape (P, 7)
    cost : ndarray, shape (P,)
        ``chi^2`` at ``theta`` [-].
    converged : ndarray of bool, shape (P,)
        Stopped on a tolerance or with no descent left; not on ``max_iter``, a non-finite
        start cost or a system that cannot be solved.
    n_it : ndarray of int64, shape (P,)
        Iterations done (0 for a start of non-finite cost).

    Raises
    ------
    InputError
        For arrays of other shapes, rows outside ``[0, R)`` or ``max_iter < 1``.
    """
    theta, om, ys, ws, rw = _problems(theta0, omega, y_pe, y_px, w_pe, w_px, rows)
    bounds = [_array(v, np.float64, n, 1) for n, v in (("lo", lo), ("hi", hi))]
    if any(b.shape != (_NP,) for b in bounds):
        raise InputError(f"lo and hi must have shape ({_NP},)")
    if int(max_iter) < 1:
        raise InputError(f"max_iter must be at least 1; got {max_iter}")
    cost, converged, n_it = _lm_batch(
        theta,
        om,
        *ys,
        *ws,
        rw,
        float(tv1),
        float(tv2),
        *bounds,
        int(max_iter),
        float(ftol),
        float(xtol),
    )
    return theta, cost, converged, n_it
