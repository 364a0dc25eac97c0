r"""The solver behind :mod:`identification.fit`: residuals, Jacobians, starts, batched LM.

Everything here works on a :class:`FitProblem` (estimates and weights of ``R`` runs at ``nf``
frequencies) and on parameter arrays of shape ``(P, 7)`` whose row ``i`` belongs to run
``rows[i]``, so that many runs and many starts per run are solved in one call: the residuals,
Jacobians and starts in numpy operations over all rows (the grid starts ranked by the
kernel's compiled cost), the Levenberg-Marquardt refinement in a compiled kernel that solves
one row after another (:mod:`identification.fit_kernel`). The
model itself is :func:`identification.pilot_model.pilot_model_frf`; the
criterion, the CRLB and the public entry points are documented in :mod:`identification.fit`.

Starts (variable projection on a grid)
--------------------------------------
The delays give local minima spaced ``2 pi / omega_max`` apart. For fixed delays and
neuromuscular parameters the model is linear in ``(Kv, Kv tau_vl)`` and in ``Km``, so the
start is found on a grid: for every ``(zeta_nm, omega_nm)`` of the grid the delay ``tau_v``
(of ``Hpe``) and ``tau_m`` (of ``Hpx``) are picked from ``delay_grid`` by the lowest cost of the
closed-form linear solution; the ``n_refine`` best grid points (and a user start, if given)
are refined and the lowest final cost wins.

Levenberg-Marquardt, batched
----------------------------
Marquardt's diagonal scaling of the Gauss-Newton matrix ``J^T J``; bounds by projection:
steps are clipped to the box and parameters on a bound whose gradient points out of the box
are frozen for that step. Each problem stops on its own relative tolerances. The method is
compiled with numba (:mod:`identification.fit_kernel`, which states every rule): the problems
are small (7 parameters) and stop after very different numbers of iterations, so plain loops
over one problem at a time beat array operations over the problems still active.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.errors import InputError
from identification.fit_kernel import chi2_kernel, lm_kernel
from identification.fit_settings import FitSettings
from identification.pilot_model import (
    FIT_PARAMETER_NAMES,
    PilotModelParameters,
    neuromuscular_frf,
    pilot_model_frf,
    vestibular_frf,
)

__all__ = [
    "FitProblem",
    "chi_square",
    "levenberg_marquardt",
    "model_vaf",
    "normal_equations",
    "pilot_model_jacobian",
    "prepare_problem",
    "residuals_and_jacobian",
    "select_starts",
]

_NP = len(FIT_PARAMETER_NAMES)
_TABLE1 = PilotModelParameters()

#: Columns of theta on which Hpe (Kv, tau_vl, tau_v, zeta_nm, omega_nm) and Hpx (Km, tau_m,
#: zeta_nm, omega_nm) depend.
_PE_COLUMNS = [0, 1, 2, 5, 6]
_PX_COLUMNS = [3, 4, 5, 6]


# ================================================================================ problem
@dataclass(frozen=True)
class FitProblem:
    """Estimates and weights of ``R`` runs at ``nf`` frequencies.

    Parameters
    ----------
    omega : ndarray, shape (nf,)
        Frequencies [rad/s].
    y_pe, y_px : ndarray of complex, shape (R, nf)
        Estimated ``Hpe``, ``Hpx`` [control unit / rad].
    w_pe, w_px : ndarray, shape (R, nf)
        Weights ``1 / sigma_|H|`` of the residuals (ones for unit weights).
    unit_weights : bool
        No standard deviations were given.
    """

    omega: NDArray[np.float64]
    y_pe: NDArray[np.complex128]
    y_px: NDArray[np.complex128]
    w_pe: NDArray[np.float64]
    w_px: NDArray[np.float64]
    unit_weights: bool

    def runs(self, sl: slice) -> FitProblem:
        """The runs ``sl`` as a problem of their own.

        Parameters
        ----------
        sl : slice
            Runs to keep.
        """
        return FitProblem(
            self.omega,
            self.y_pe[sl],
            self.y_px[sl],
            self.w_pe[sl],
            self.w_px[sl],
            self.unit_weights,
        )


def prepare_problem(
    omega: ArrayLike,
    Hpe: ArrayLike,
    Hpx: ArrayLike,
    std_Hpe: ArrayLike | None,
    std_Hpx: ArrayLike | None,
    batched: bool,
) -> FitProblem:
    """Check the fit's inputs and collect them in a :class:`FitProblem`.

    Parameters
    ----------
    omega : array_like, shape (nf,)
        Frequencies [rad/s], positive.
    Hpe, Hpx : array_like of complex, shape (nf,) or, with ``batched``, (runs, nf)
        Estimates [control unit / rad], finite.
    std_Hpe, std_Hpx : array_like or None
        Standard deviations of ``|H^|``, broadcastable to the estimates' shape, positive; both
        or neither (unit weights).
    batched : bool
        The estimates carry a runs axis.

    Raises
    ------
    InputError
        For every violation, naming the argument and the expected shape or range.
    """
    om = np.asarray(omega, dtype=float)
    if om.ndim != 1 or om.size == 0:
        raise InputError(f"omega must be one-dimensional [rad/s]; got shape {om.shape}")
    if not np.all(np.isfinite(om)) or np.any(om <= 0):
        raise InputError("omega must be positive and finite [rad/s]")
    want = "(runs, nf)" if batched else "(nf,)"
    arrays = {}
    for name, value in (("Hpe", Hpe), ("Hpx", Hpx)):
        arr = np.asarray(value, dtype=complex)
        if arr.ndim != (2 if batched else 1) or arr.shape[-1] != om.size:
            raise InputError(
                f"{name} must have shape {want} with nf = {om.size} frequencies; got {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            bad = int(arr.size - np.count_nonzero(np.isfinite(arr)))
            raise InputError(f"{name} contains {bad} NaN or infinite values")
        arrays[name] = np.atleast_2d(arr)
    if arrays["Hpe"].shape != arrays["Hpx"].shape:
        raise InputError(
            f"Hpe and Hpx must have the same shape; got {arrays['Hpe'].shape} and "
            f"{arrays['Hpx'].shape}"
        )
    if (std_Hpe is None) != (std_Hpx is None):
        raise InputError("give both std_Hpe and std_Hpx, or neither (unit weights)")
    shape = arrays["Hpe"].shape
    if std_Hpe is None:
        w = np.ones(shape)
        return FitProblem(om, arrays["Hpe"], arrays["Hpx"], w, w, True)
    weights = {}
    for name, value in (("std_Hpe", std_Hpe), ("std_Hpx", std_Hpx)):
        std = np.asarray(value, dtype=float)
        try:
            std = np.broadcast_to(std if batched else np.atleast_1d(std), shape)
        except ValueError as exc:
            raise InputError(
                f"{name} must have shape (nf,) or {want} with nf = {om.size}; got {std.shape}"
            ) from exc
        if not np.all(np.isfinite(std)) or np.any(std <= 0):
            raise InputError(f"{name} must be positive and finite at every frequency")
        weights[name] = 1.0 / std
    return FitProblem(
        om, arrays["Hpe"], arrays["Hpx"], weights["std_Hpe"], weights["std_Hpx"], False
    )


# ============================================================================= Jacobian
def pilot_model_jacobian(
    theta: ArrayLike,
    omega: ArrayLike,
    tau_v1: float = _TABLE1.tau_v1,
    tau_v2: float = _TABLE1.tau_v2,
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    r"""``Hpe``, ``Hpx`` and their analytic derivatives with respect to the seven parameters.

    With ``D = omega_nm^2 + 2 zeta omega_nm j omega + (j omega)^2`` and ``Hnm = omega_nm^2 / D``
    (Eq. (20)):

    .. math::

        \partial H_{pe}/\partial K_v &= (1 + \tau_{vl} j\omega) e^{-j\omega\tau_v} H_{nm}, &
        \partial H_{pe}/\partial \tau_{vl} &= K_v j\omega\, e^{-j\omega\tau_v} H_{nm}, \\
        \partial H_{pe}/\partial \tau_v &= -j\omega H_{pe}, &
        \partial H_{px}/\partial K_m &= (j\omega)^2 H_v e^{-j\omega\tau_m} H_{nm}, \\
        \partial H_{px}/\partial \tau_m &= -j\omega H_{px}, &
        \partial H/\partial \zeta_{nm} &= -H\,\frac{2\omega_{nm} j\omega}{D}, \\
        \partial H/\partial \omega_{nm} &= H\left(\frac{2}{\omega_{nm}}
            - \frac{2\omega_{nm} + 2\zeta_{nm} j\omega}{D}\right)

    (the last two for both ``H = Hpe`` and ``H = Hpx``); ``Hpe`` does not depend on
    ``Km, tau_m`` and ``Hpx`` not on ``Kv, tau_vl, tau_v``.

    Parameters
    ----------
    theta : array_like, shape (..., 7)
        Parameters in :data:`~identification.pilot_model.FIT_PARAMETER_NAMES` order.
    omega : array_like, shape (nf,)
        Frequencies [rad/s].
    tau_v1, tau_v2 : float
        Held vestibular time constants [s], Eq. (19); default Table 1's.

    Returns
    -------
    Hpe, Hpx : ndarray of complex, shape (..., nf)
        The model, as :func:`~identification.pilot_model.pilot_model_frf` to rounding.
    dHpe, dHpx : ndarray of complex, shape (..., nf, 7)
        Derivatives in ``FIT_PARAMETER_NAMES`` order (units: unit of H per unit of the
        parameter).
    """
    hpe, hpx, jpe, jpx = _jacobian_blocks(np.asarray(theta, dtype=float), omega, tau_v1, tau_v2)
    dpe = np.zeros((*jpe.shape[:-1], _NP), dtype=complex)
    dpx = np.zeros_like(dpe)
    dpe[..., _PE_COLUMNS] = jpe
    dpx[..., _PX_COLUMNS] = jpx
    return hpe, hpx, dpe, dpx


def _jacobian_blocks(
    theta: NDArray, omega: ArrayLike, tau_v1: float, tau_v2: float
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Hpe, Hpx and their non-zero derivative columns, (..., nf, 5) and (..., nf, 4).

    The model is written here again as products of the factors its derivatives share (its
    product order differs from ``pilot_model_frf``: equal to rounding, and the order with
    which the study's Table 3 was computed).
    """
    jw = 1j * np.asarray(omega, dtype=float)
    Kv, tvl, tv, Km, tm, z, wn = (theta[..., i, None] for i in range(_NP))
    den = wn**2 + 2 * z * wn * jw + jw**2  # the denominator D of Eq. (20)
    hnm = wn**2 / den
    dln_z = -2 * wn * jw / den
    dln_wn = 2 / wn - (2 * wn + 2 * z * jw) / den
    epe = np.exp(-jw * tv) * hnm
    base_pe = (1 + tvl * jw) * epe
    hpe = Kv * base_pe
    gpx = jw**2 * (1 + tau_v1 * jw) / (1 + tau_v2 * jw) * np.exp(-jw * tm) * hnm
    hpx = Km * gpx
    jpe = np.stack([base_pe, Kv * jw * epe, -jw * hpe, hpe * dln_z, hpe * dln_wn], axis=-1)
    jpx = np.stack([gpx, -jw * hpx, hpx * dln_z, hpx * dln_wn], axis=-1)
    return hpe, hpx, jpe, jpx


# ===================================================================== residuals, costs
def chi_square(
    theta: NDArray, p: FitProblem, rows: NDArray, tv1: float, tv2: float
) -> NDArray[np.float64]:
    """Weighted sum of squares ``chi^2`` of each parameter row against its run.

    Parameters
    ----------
    theta : ndarray, shape (P, 7)
        Parameter rows.
    p : FitProblem
        The runs.
    rows : ndarray of int, shape (P,)
        Run of each parameter row.
    tv1, tv2 : float
        Held vestibular time constants [s], Eq. (19).

    Returns
    -------
    ndarray, shape (P,)
        ``sum |(H_model - H_est) / sigma|^2`` over both responses [-].
    """
    hpe, hpx = pilot_model_frf(theta, p.omega, tv1, tv2)
    epe = (hpe - p.y_pe[rows]) * p.w_pe[rows]
    epx = (hpx - p.y_px[rows]) * p.w_px[rows]
    return np.sum(epe.real**2 + epe.imag**2 + epx.real**2 + epx.imag**2, axis=-1)


def residuals_and_jacobian(
    theta: NDArray, p: FitProblem, rows: NDArray, tv1: float, tv2: float
) -> tuple[NDArray, NDArray]:
    """Real residuals (P, 4 nf) and their Jacobian (P, 4 nf, 7), for ``least_squares``.

    Parameters
    ----------
    theta, p, rows, tv1, tv2
        As in :func:`chi_square`.

    Returns
    -------
    r : ndarray, shape (P, 4 nf)
        Real and imaginary parts of the weighted errors of ``Hpe``, then of ``Hpx``.
    J : ndarray, shape (P, 4 nf, 7)
        ``dr / dtheta``.
    """
    hpe, hpx, dpe, dpx = pilot_model_jacobian(theta, p.omega, tv1, tv2)
    wpe, wpx = p.w_pe[rows], p.w_px[rows]
    epe = (hpe - p.y_pe[rows]) * wpe
    epx = (hpx - p.y_px[rows]) * wpx
    jpe = dpe * wpe[..., None]
    jpx = dpx * wpx[..., None]
    r = np.concatenate([epe.real, epe.imag, epx.real, epx.imag], axis=-1)
    J = np.concatenate([jpe.real, jpe.imag, jpx.real, jpx.imag], axis=-2)
    return r, J


def normal_equations(
    theta: NDArray, p: FitProblem, rows: NDArray, tv1: float, tv2: float
) -> tuple[NDArray, NDArray]:
    """Gauss-Newton matrix ``A = J^T J`` (P, 7, 7) and gradient ``g = J^T r`` (P, 7).

    ``A = Re sum dH^H (1/sigma^2) dH`` over both responses is also the Fisher information
    ``F`` of the CRLB (:mod:`identification.fit`, Eq. (A4)).

    Parameters
    ----------
    theta, p, rows, tv1, tv2
        As in :func:`chi_square`.
    """
    hpe, hpx, jpe, jpx = _jacobian_blocks(theta, p.omega, tv1, tv2)
    A = np.zeros((theta.shape[0], _NP, _NP))
    g = np.zeros((theta.shape[0], _NP))
    for h, jac, y, w, cols in (
        (hpe, jpe, p.y_pe, p.w_pe, _PE_COLUMNS),
        (hpx, jpx, p.y_px, p.w_px, _PX_COLUMNS),
    ):
        wr = w[rows]
        e = (h - y[rows]) * wr
        jw_ = jac * wr[..., None]
        Jr = np.concatenate([jw_.real, jw_.imag], axis=-2)  # (P, 2 nf, k)
        JrT = np.ascontiguousarray(Jr.transpose(0, 2, 1))
        er = np.concatenate([e.real, e.imag], axis=-1)
        ix = np.asarray(cols)
        A[:, ix[:, None], ix[None, :]] += JrT @ Jr
        g[:, cols] += (JrT @ er[..., None])[..., 0]
    return A, g


def model_vaf(
    theta: NDArray, p: FitProblem, rows: NDArray, tv1: float, tv2: float
) -> tuple[NDArray, NDArray]:
    """Variance accounted for by the model of each response [%], ``(vaf_Hpe, vaf_Hpx)``.

    ``100 (1 - sum |H_model - H_est|^2 / sum |H_est|^2)``, unweighted.

    Parameters
    ----------
    theta, p, rows, tv1, tv2
        As in :func:`chi_square`.
    """
    hpe, hpx = pilot_model_frf(theta, p.omega, tv1, tv2)
    vaf_pe, vaf_px = (
        100.0 * (1 - np.sum(np.abs(h - y) ** 2, -1) / np.sum(np.abs(y) ** 2, -1))
        for h, y in ((hpe, p.y_pe[rows]), (hpx, p.y_px[rows]))
    )
    return vaf_pe, vaf_px


# ================================================================================= starts
def _re_dot_conj(y: NDArray, g: NDArray) -> NDArray:
    """``Re(y @ conj(g))`` with real matmuls (numpy's complex matmul is far slower here)."""
    return y.real @ np.ascontiguousarray(g.real) + y.imag @ np.ascontiguousarray(g.imag)


def _grid_starts(p: FitProblem, tv1: float, tv2: float, s: FitSettings) -> NDArray:
    """Closed-form (variable-projection) starts, one per ``(zeta, omega_nm)``: (R, nz, 7)."""
    jw = 1j * p.omega
    lo, hi = s.lower, s.upper
    taus = np.clip(np.asarray(s.delay_grid), 0.0, None)
    delay = np.exp(-np.outer(taus, jw))  # (nt, nf)
    hv = vestibular_frf(p.omega, tv1, tv2)
    wpe2, wpx2 = p.w_pe**2, p.w_px**2
    ype_w, ypx_w = wpe2 * p.y_pe, wpx2 * p.y_px
    combos = [(z, wn) for z in s.zeta_grid for wn in s.omega_nm_grid]
    out = np.empty((p.y_pe.shape[0], len(combos), _NP))
    for c, (z, wn) in enumerate(combos):
        hnm = neuromuscular_frf(p.omega, z, wn)
        # Hpe = (a + b j omega) G, G = exp(-j omega tau_v) Hnm; Re sum w^2 G^* (j omega G) = 0,
        # so the 2x2 normal equations are diagonal.
        # (matmul against contiguous (nf, nt) operands: numpy is slow with transposed views)
        g = np.ascontiguousarray((delay * hnm).T)  # (nf, nt)
        g2 = np.abs(g) ** 2
        a_den = wpe2 @ g2  # (R, nt)
        b_den = wpe2 @ (g2 * (p.omega**2)[:, None])
        a_num = _re_dot_conj(ype_w, g)
        b_num = _re_dot_conj(ype_w, jw[:, None] * g)
        a, b = a_num / a_den, b_num / b_den
        cost_pe = -(a * a_num + b * b_num)  # + sum w^2 |y|^2, the same for every tau
        k = np.argmin(cost_pe, axis=1)
        rr = np.arange(k.size)
        a_k, b_k = a[rr, k], b[rr, k]
        kv = np.clip(a_k, lo[0], hi[0])
        tvl = np.clip(np.where(a_k > 0, b_k / np.where(a_k > 0, a_k, 1.0), 0.0), lo[1], hi[1])
        # Hpx = Km G, G = (j omega)^2 Hv exp(-j omega tau_m) Hnm
        g = np.ascontiguousarray((jw**2 * hv * delay * hnm).T)
        den = wpx2 @ (np.abs(g) ** 2)
        num = _re_dot_conj(ypx_w, g)
        km = num / den
        m = np.argmax(km * num, axis=1)  # lowest cost: sum w^2|y|^2 - Km num
        out[:, c, 0] = kv
        out[:, c, 1] = tvl
        out[:, c, 2] = np.clip(taus[k], lo[2], hi[2])
        out[:, c, 3] = np.clip(km[rr, m], lo[3], hi[3])
        out[:, c, 4] = np.clip(taus[m], lo[4], hi[4])
        out[:, c, 5] = np.clip(z, lo[5], hi[5])
        out[:, c, 6] = np.clip(wn, lo[6], hi[6])
    return out


def select_starts(
    p: FitProblem, tv1: float, tv2: float, s: FitSettings, x0: NDArray | None
) -> NDArray:
    """Starts to refine, shape (R, C, 7): the best grid points and the user start.

    Parameters
    ----------
    p : FitProblem
        The runs.
    tv1, tv2 : float
        Held vestibular time constants [s], Eq. (19).
    s : FitSettings
        Grids, ``n_refine`` and ``multistart``.
    x0 : ndarray, shape (7,), optional
        The user start (first of the ``C`` starts of every run), within the bounds.
    """
    R = p.y_pe.shape[0]
    if not s.multistart and x0 is not None:
        return np.broadcast_to(x0, (R, 1, _NP)).copy()
    grid = _grid_starts(p, tv1, tv2, s)
    nz = grid.shape[1]
    rows = np.repeat(np.arange(R), nz)
    # chi_square to rounding, compiled (numpy's model of every grid point took most of the time)
    data = (p.omega, p.y_pe, p.y_px, p.w_pe, p.w_px)
    c = chi2_kernel(grid.reshape(-1, _NP), *data, rows, tv1, tv2).reshape(R, nz)
    n_best = 1 if not s.multistart else min(s.n_refine, nz)
    best = np.argsort(c, axis=1)[:, :n_best]
    chosen = np.take_along_axis(grid, best[..., None], axis=1)
    if x0 is not None:
        chosen = np.concatenate([np.broadcast_to(x0, (R, 1, _NP)), chosen], axis=1)
    return chosen


# ================================================================ batched Levenberg-Marquardt
def levenberg_marquardt(
    theta0: NDArray, p: FitProblem, rows: NDArray, tv1: float, tv2: float, s: FitSettings
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Bounded Levenberg-Marquardt over problems ``rows`` of ``p`` (the compiled kernel).

    Every problem is refined on its own by :func:`identification.fit_kernel.lm_kernel`
    (Marquardt's scaling, bounds by projection and freezing, the stopping rules: see that
    module).

    Parameters
    ----------
    theta0 : ndarray, shape (P, 7)
        Starts (clipped to the bounds).
    p, rows, tv1, tv2
        As in :func:`chi_square`.
    s : FitSettings
        Bounds, ``max_iter``, ``ftol``, ``xtol``.

    Returns
    -------
    theta : ndarray, shape (P, 7)
    chi2 : ndarray, shape (P,)
    converged : ndarray of bool, shape (P,)
        Stopped on a tolerance (or on a rejected step below ``xtol``), not on ``max_iter``,
        a non-finite start cost or a damped system that cannot be solved.
    iterations : ndarray of int, shape (P,)
    """
    data = (p.omega, p.y_pe, p.y_px, p.w_pe, p.w_px)
    return lm_kernel(theta0, *data, rows, tv1, tv2, s.lower, s.upper, s.max_iter, s.ftol, s.xtol)
