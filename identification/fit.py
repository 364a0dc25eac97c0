r"""Pilot-model parameter estimation on identified responses (seed paper Sec. V.B.4, Eq. (A4)).

The seven parameters ``theta = (Kv, tau_vl, tau_v, Km, tau_m, zeta_nm, omega_nm)`` of the
multichannel pilot model (:mod:`identification.pilot_model`, Fig. 5) are fitted to estimates
``Hpe^``, ``Hpx^`` at frequencies ``omega_k``; the vestibular time constants ``tau_v1``,
``tau_v2`` of Eq. (19) are held (Sec. V.B.4).

This module holds the entry points and the bound of Eq. (A4); the settings are in
:mod:`identification.fit_settings` (with the notes on which defaults suit which pilots), the
result objects in :mod:`identification.fit_results`, the solver (residuals, Jacobians, starts,
batched Levenberg-Marquardt) in :mod:`identification.fit_engine`. Every name is importable
from here.

Criterion
---------
Weighted least squares on the complex errors of both responses,

.. math::

    \chi^2(\theta) = \sum_{k=1}^{N_f}
        \frac{|\tilde H_{pe}(\omega_k;\theta) - \hat H_{pe}(\omega_k)|^2}
             {\sigma^2_{|\hat H_{pe}|}(\omega_k)}
      + \frac{|\tilde H_{px}(\omega_k;\theta) - \hat H_{px}(\omega_k)|^2}
             {\sigma^2_{|\hat H_{px}|}(\omega_k)},

i.e. residuals ``(H_model - H_est) / sigma_|H|``, real and imaginary parts, ``4 N_f`` in all.
This is the cost whose expected Hessian Eq. (A4) writes out: with ``J = chi^2 / N_f`` one gets
``E{d^2 J / d theta^2} = (2 / N_f) Re sum (dH/dtheta)(1/sigma^2)(dH/dtheta)^*``. Without a
standard deviation every weight is 1 (``settings["weights"] == "unit"``). ``cost`` in the
results is ``chi^2`` (scipy's ``least_squares`` reports ``chi^2 / 2``).

Cramer-Rao lower bound and the ``2 / N_f`` of Eq. (A4)
-----------------------------------------------------
If the estimate is the truth plus independent circular complex Gaussian noise whose real and
imaginary parts each have standard deviation ``sigma_|H|`` (the standard deviation of ``|H^|``
at high signal-to-noise ratio), the log-likelihood is ``-chi^2 / 2`` and the Fisher
information is

.. math::

    F = \mathrm{Re}\sum_k \frac{\partial\tilde H_{pe}}{\partial\theta}
        \frac{1}{\sigma^2_{|\hat H_{pe}|}}
        \left(\frac{\partial\tilde H_{pe}}{\partial\theta}\right)^{H} + (\text{same for } px)
      = \frac{N_f}{2} M_{\theta\theta},

with :math:`M_{\theta\theta}` the matrix of Eq. (A4). The paper's ``2 / N_f`` is the
normalisation of the mean cost ``J``, not of the likelihood: taken literally,
``diag(M^-1)`` is ``N_f / 2`` (12 for the 24 input frequencies) times the variance the
estimator attains. The default, ``crlb_normalisation="fisher"``, therefore reports
``diag(F^-1)``, which a Monte Carlo test finds equal to the sample variance of the fitted
parameters (ratio of standard deviations 0.94-1.03 at 5 % noise) when the estimates' errors
are what the bound assumes: independent over frequency, circular, with the given standard
deviations. Estimates whose errors are correlated over frequency or biased (a parametric ARX
estimate is both) spread more than the bound says; the paper itself only uses the CRLB "as
an indication" (Appendix); :func:`parameter_covariance` gives the fitted parameters'
covariance for an estimate whose joint error covariance is known (for ARX,
:func:`identification.pipeline.arx_frf_covariance`). ``"paper"`` reports the literal
``diag(M^-1)``; ``crlb_residual_scaling=True`` multiplies the bound by the reduced chi-square.
Without standard deviations the bound is always scaled by the residual variance
``chi^2 / (4 N_f - 7)`` (the usual least-squares covariance).

Solvers
-------
:func:`fit_pilot_model` fits one estimate with ``scipy.optimize.least_squares`` (trust-region
reflective, analytic Jacobian, bounds). :func:`fit_pilot_model_batch` fits many runs at once with
a bounded Levenberg-Marquardt method compiled with numba over a ``(runs, 7)`` parameter array
(:mod:`identification.fit_engine`, :mod:`identification.fit_kernel`). Both refine the same
starts (a variable-projection grid over the delays and the neuromuscular parameters, plus a
user start) and so agree to the solver tolerance (tested).

The crossover model
-------------------
:func:`fit_crossover_model` fits McRuer's ``L = K exp(-j omega tau) / (j omega)`` to an open
loop over a band; its crossover is ``K`` [rad/s] and its phase margin
``90 - K tau 180 / pi`` [deg].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.errors import InputError
from identification.fit_engine import (
    FitProblem,
    levenberg_marquardt,
    model_vaf,
    pilot_model_jacobian,
    prepare_problem,
    residuals_and_jacobian,
    select_starts,
)
from identification.fit_kernel import fisher_kernel
from identification.fit_results import PilotModelFit, PilotModelFitBatch
from identification.fit_settings import DEFAULT_BOUNDS, FitSettings
from identification.frf import FrequencyResponseEstimate
from identification.pilot_model import FIT_PARAMETER_NAMES, PilotModelParameters, pilot_model_frf

__all__ = [
    "DEFAULT_BOUNDS",
    "CrossoverModelFit",
    "FitSettings",
    "PilotModelFit",
    "PilotModelFitBatch",
    "fit_crossover_model",
    "fit_frequency_response",
    "fit_pilot_model",
    "fit_pilot_model_batch",
    "parameter_covariance",
    "pilot_model_frf",
    "pilot_model_jacobian",
]

_NP = len(FIT_PARAMETER_NAMES)


# ================================================================================ fitting
def fit_pilot_model(
    omega: ArrayLike,
    Hpe: ArrayLike,
    Hpx: ArrayLike,
    std_Hpe: ArrayLike | None = None,
    std_Hpx: ArrayLike | None = None,
    *,
    start: PilotModelParameters | None = None,
    tau_v1: float | None = None,
    tau_v2: float | None = None,
    settings: FitSettings | None = None,
) -> PilotModelFit:
    """Fit the pilot model to one estimate with ``scipy.optimize.least_squares``.

    Parameters
    ----------
    omega : array_like, shape (nf,)
        Frequencies [rad/s] of the estimates.
    Hpe, Hpx : array_like of complex, shape (nf,)
        Estimated error and state responses [control unit / rad].
    std_Hpe, std_Hpx : array_like, shape (nf,), optional
        Standard deviations of ``|Hpe^|``, ``|Hpx^|`` (e.g. Eqs. 5, 7 or 16), the weights
        ``1 / sigma`` of the residuals; unit weights when both are left out.
    start : PilotModelParameters, optional
        An extra start (always refined), within the bounds.
    tau_v1, tau_v2 : float, optional
        Held vestibular time constants [s] of Eq. (19); default those of ``start``, else
        Table 1's 0.10 s and 6.00 s (the semicircular-canal constants the paper holds,
        Sec. V.B.4). The result's ``parameters`` record the values used.
    settings : FitSettings, optional
        Bounds, start grid, tolerances, CRLB normalisation.

    Returns
    -------
    PilotModelFit
        With the CRLB of Eq. (A4) at the solution and ``on_bound``, the parameters that
        ended on a bound (``settings.bound_tolerance``): their values are the bounds', and
        their CRLB, a curvature at an interior minimum, does not apply to them.

    Examples
    --------
    >>> import numpy as np
    >>> true = PilotModelParameters()
    >>> w = np.geomspace(0.3, 17, 24)
    >>> fit = fit_pilot_model(w, true.Hpe(w), true.Hpx(w))
    >>> round(fit.parameters.tau_v, 4), round(fit.parameters.omega_nm, 3)
    (0.32, 12.0)
    """
    s, p, x0, tv1, tv2 = _setup(omega, Hpe, Hpx, std_Hpe, std_Hpx, start, tau_v1, tau_v2, settings)
    starts = select_starts(p, tv1, tv2, s, x0)[0]
    row = np.zeros(1, dtype=np.int64)
    lo, hi = s.lower, s.upper

    def fun(x: NDArray) -> NDArray:
        return residuals_and_jacobian(x[None], p, row, tv1, tv2)[0][0]

    def jac(x: NDArray) -> NDArray:
        return residuals_and_jacobian(x[None], p, row, tv1, tv2)[1][0]

    from scipy.optimize import least_squares  # here, not at import: a study never calls it

    best = None
    for x in starts:
        res = least_squares(
            fun,
            np.clip(x, lo, hi),
            jac=jac,
            bounds=(lo, hi),
            method="trf",
            x_scale="jac",
            ftol=s.ftol,
            xtol=s.xtol,
            gtol=s.ftol,
            max_nfev=s.max_iter,
        )
        if best is None or 2 * res.cost < 2 * best.cost:
            best = res
    assert best is not None
    theta = best.x[None]
    cost = np.array([2.0 * best.cost])
    crlb, vpe, vpx = _bound_and_vaf(theta, cost, p, tv1, tv2, s)
    return PilotModelFit(
        parameters=PilotModelParameters(tau_v1=tv1, tau_v2=tv2).with_fit_vector(best.x),
        crlb=dict(zip(FIT_PARAMETER_NAMES, crlb[0].tolist(), strict=True)),
        crlb_std=dict(zip(FIT_PARAMETER_NAMES, np.sqrt(crlb[0]).tolist(), strict=True)),
        cost=float(cost[0]),
        vaf_Hpe=float(vpe[0]),
        vaf_Hpx=float(vpx[0]),
        converged=bool(best.status > 0),
        n_iterations=int(best.nfev),
        settings=_record(s, p, "scipy.optimize.least_squares(trf)", starts.shape[0]),
        on_bound=dict(zip(FIT_PARAMETER_NAMES, s.on_bound(best.x).tolist(), strict=True)),
    )


def fit_pilot_model_batch(
    omega: ArrayLike,
    Hpe: ArrayLike,
    Hpx: ArrayLike,
    std_Hpe: ArrayLike | None = None,
    std_Hpx: ArrayLike | None = None,
    *,
    start: PilotModelParameters | None = None,
    tau_v1: float | None = None,
    tau_v2: float | None = None,
    settings: FitSettings | None = None,
) -> PilotModelFitBatch:
    """Fit the pilot model to many runs at once (batched Levenberg-Marquardt, numba).

    The criterion, starts and bound of :func:`fit_pilot_model`, solved for all runs in one call
    (starts in numpy operations over the runs, the refinement in a compiled kernel:
    :mod:`identification.fit_engine`, :mod:`identification.fit_kernel`),
    ``settings.chunk_size`` runs at a time; the two functions agree to the solver tolerance.

    Parameters
    ----------
    omega : array_like, shape (nf,)
        Frequencies [rad/s].
    Hpe, Hpx : array_like of complex, shape (runs, nf)
        Estimates of every run [control unit / rad].
    std_Hpe, std_Hpx : array_like, shape (nf,) or (runs, nf), optional
        Standard deviations of ``|H^|`` (weights ``1 / sigma``); unit weights when left out.
    start, tau_v1, tau_v2, settings
        As in :func:`fit_pilot_model` (the same start is used for every run).

    Returns
    -------
    PilotModelFitBatch
        Arrays over runs (``on_bound`` of shape (runs, 7), ``any_on_bound``); ``.run(i)``
        gives a :class:`PilotModelFit`.
    """
    s, p, x0, tv1, tv2 = _setup(
        omega, Hpe, Hpx, std_Hpe, std_Hpx, start, tau_v1, tau_v2, settings, batched=True
    )
    R = p.y_pe.shape[0]
    theta = np.empty((R, _NP))
    cost = np.empty(R)
    conv = np.empty(R, dtype=bool)
    n_it = np.empty(R, dtype=np.int64)
    n_starts = 0
    for c0 in range(0, R, s.chunk_size):
        sl = slice(c0, min(R, c0 + s.chunk_size))
        sub = p.runs(sl)
        starts = select_starts(sub, tv1, tv2, s, x0)  # (r, C, 7)
        r, n_starts = starts.shape[:2]
        rows = np.repeat(np.arange(r), n_starts)
        th, ct, cv, it = levenberg_marquardt(starts.reshape(-1, _NP), sub, rows, tv1, tv2, s)
        ct = ct.reshape(r, n_starts)
        best = np.argmin(np.where(np.isfinite(ct), ct, np.inf), axis=1)
        pick = np.arange(r) * n_starts + best
        theta[sl], cost[sl], conv[sl], n_it[sl] = (
            th[pick],
            ct[np.arange(r), best],
            cv[pick],
            it[pick],
        )
    crlb, vpe, vpx = _bound_and_vaf(theta, cost, p, tv1, tv2, s)
    return PilotModelFitBatch(
        theta=theta,
        crlb=crlb,
        cost=cost,
        vaf_Hpe=vpe,
        vaf_Hpx=vpx,
        converged=conv,
        n_iterations=n_it,
        tau_v1=tv1,
        tau_v2=tv2,
        settings=_record(s, p, "batched Levenberg-Marquardt (numba)", n_starts),
        on_bound=s.on_bound(theta),
    )


def fit_frequency_response(
    estimate: FrequencyResponseEstimate, **kwargs: Any
) -> PilotModelFit | PilotModelFitBatch:
    """Fit a :class:`~identification.frf.FrequencyResponseEstimate` (with or without runs axis).

    Uses the estimate's ``std_mag_Hpe``/``std_mag_Hpx`` as weights where both are present
    (unit weights otherwise) and dispatches to :func:`fit_pilot_model` (one estimate) or
    :func:`fit_pilot_model_batch` (runs axis).

    Parameters
    ----------
    estimate : FrequencyResponseEstimate
        ``Hpe``, ``Hpx`` [control unit / rad] at ``omega`` [rad/s], optionally with the
        standard deviations of their magnitudes.
    **kwargs
        ``start``, ``tau_v1``, ``tau_v2``, ``settings`` of :func:`fit_pilot_model`.
    """
    if not isinstance(estimate, FrequencyResponseEstimate):
        raise TypeError(
            f"estimate must be a FrequencyResponseEstimate; got {type(estimate).__name__}"
        )
    std_pe, std_px = estimate.std_mag_Hpe, estimate.std_mag_Hpx
    if std_pe is None or std_px is None:
        std_pe = std_px = None
    fit = fit_pilot_model if estimate.n_runs is None else fit_pilot_model_batch
    return fit(estimate.omega, estimate.Hpe, estimate.Hpx, std_pe, std_px, **kwargs)


# ========================================================================= shared pieces
def _setup(
    omega: ArrayLike,
    Hpe: ArrayLike,
    Hpx: ArrayLike,
    std_Hpe: ArrayLike | None,
    std_Hpx: ArrayLike | None,
    start: PilotModelParameters | None,
    tau_v1: float | None,
    tau_v2: float | None,
    settings: FitSettings | None,
    batched: bool = False,
) -> tuple[FitSettings, FitProblem, NDArray | None, float, float]:
    """The checked arguments of both entry points: settings, problem, start, ``tau_v1, tau_v2``."""
    s = settings or FitSettings()
    p = prepare_problem(omega, Hpe, Hpx, std_Hpe, std_Hpx, batched=batched)
    x0 = _check_start(start, s)
    base = start if start is not None else PilotModelParameters()
    tv1 = base.tau_v1 if tau_v1 is None else float(tau_v1)
    tv2 = base.tau_v2 if tau_v2 is None else float(tau_v2)
    PilotModelParameters(tau_v1=tv1, tau_v2=tv2)  # validates
    return s, p, x0, tv1, tv2


def _check_start(start: PilotModelParameters | None, s: FitSettings) -> NDArray | None:
    if start is None:
        return None
    if not isinstance(start, PilotModelParameters):
        raise TypeError(f"start must be PilotModelParameters or None; got {type(start).__name__}")
    x0 = start.fit_vector()
    out = [
        f"{n}={v:g} not in [{lo:g}, {hi:g}]"
        for n, v, lo, hi in zip(FIT_PARAMETER_NAMES, x0, s.lower, s.upper, strict=True)
        if not lo <= v <= hi
    ]
    if out:
        raise InputError(f"start lies outside the bounds: {'; '.join(out)}")
    return x0


def _record(s: FitSettings, p: FitProblem, solver: str, n_starts: int) -> dict[str, Any]:
    """The ``settings`` dict of a result: the settings and how the fit was made."""
    return {
        **s.to_json_dict(),
        "solver": solver,
        "weights": "unit" if p.unit_weights else "1/std_mag",
        "n_frequencies": int(p.omega.size),
        "n_starts": int(n_starts),
    }


def _bound_and_vaf(
    theta: NDArray, cost: NDArray, p: FitProblem, tv1: float, tv2: float, s: FitSettings
) -> tuple[NDArray, NDArray, NDArray]:
    """CRLB (runs, 7) and VAF of both responses (runs,) at the solutions, in chunks."""
    R = theta.shape[0]
    rows = np.arange(R)
    crlb = np.empty((R, _NP))
    vpe = np.empty(R)
    vpx = np.empty(R)
    for c0 in range(0, R, s.chunk_size):
        sl = slice(c0, min(R, c0 + s.chunk_size))
        crlb[sl] = _crlb(theta[sl], cost[sl], p, rows[sl], tv1, tv2, s)
        vpe[sl], vpx[sl] = model_vaf(theta[sl], p, rows[sl], tv1, tv2)
    return crlb, vpe, vpx


# ==================================================================== CRLB, Eq. (A4)
def _crlb(
    theta: NDArray,
    cost: NDArray,
    p: FitProblem,
    rows: NDArray,
    tv1: float,
    tv2: float,
    s: FitSettings,
) -> NDArray:
    """``diag(F^-1)`` (or the literal Eq. (A4) normalisation), ``nan`` where singular.

    ``F`` is the Gauss-Newton matrix of the criterion (module notes; the compiled
    :func:`~identification.fit_kernel.fisher_kernel`); it is scaled to unit
    diagonal before the eigendecomposition, and an eigenvalue below 1e-12 of the largest
    counts as singular.
    """
    F = fisher_kernel(theta, p.omega, p.y_pe, p.y_px, p.w_pe, p.w_px, rows, tv1, tv2)
    d = np.sqrt(np.clip(np.einsum("pii->pi", F), 1e-300, None))
    Fs = F / (d[:, :, None] * d[:, None, :])  # unit diagonal: well-conditioned eigenproblem
    w, V = np.linalg.eigh(Fs)
    singular = w[:, 0] <= 1e-12 * w[:, -1]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_diag = np.einsum("pij,pj->pi", V**2, 1.0 / w) / d**2
    inv_diag[singular] = np.nan
    nf = p.omega.size
    if s.crlb_normalisation == "paper":
        inv_diag = inv_diag * (nf / 2.0)
    if p.unit_weights or s.crlb_residual_scaling:
        dof = max(4 * nf - _NP, 1)
        inv_diag = inv_diag * (cost / dof)[:, None]
    return inv_diag


def parameter_covariance(
    fit: PilotModelFit, estimate: FrequencyResponseEstimate, covariance: ArrayLike
) -> NDArray[np.float64]:
    r"""Covariance of the fitted parameters when the estimate's errors have covariance ``C``.

    The first-order (sandwich) covariance of the weighted least-squares fit,

    .. math::

        \operatorname{cov}\hat\theta = F^{-1} J^T \Sigma^{-1} C \Sigma^{-1} J F^{-1},
        \qquad F = J^T \Sigma^{-1} J,

    with ``J`` the derivatives of ``[Re Hpe, Im Hpe, Re Hpx, Im Hpx]`` of the model at the
    fitted parameters and ``Sigma`` the fit's weights (``sigma_|H|^2`` of the estimate, or 1
    with unit weights). For the independent, circular errors Eq. (A4) assumes,
    ``C = Sigma``, this is ``F^{-1}``, the bound of ``crlb_normalisation="fisher"``. A
    parametric estimate's errors are correlated over frequency and between ``Hpe`` and
    ``Hpx`` (:func:`identification.pipeline.arx_frf_covariance`); its fitted parameters then
    spread by this covariance, not by the bound.

    Parameters
    ----------
    fit : PilotModelFit
        A fit of ``estimate`` (:func:`fit_frequency_response`).
    estimate : FrequencyResponseEstimate
        The estimate fitted (one run), at ``nf`` frequencies.
    covariance : array_like, shape (4 nf, 4 nf)
        Covariance of ``[Re Hpe, Im Hpe, Re Hpx, Im Hpx]`` (blocks of ``nf``)
        [(control unit / rad)^2].

    Returns
    -------
    ndarray, shape (7, 7)
        In ``FIT_PARAMETER_NAMES`` order [products of the parameters' units]; NaN where the
        information matrix ``F`` is singular.
    """
    w = np.asarray(estimate.omega, dtype=float)
    nf = w.size
    C = np.asarray(covariance, dtype=float)
    if C.shape != (4 * nf, 4 * nf) or not np.all(np.isfinite(C)):
        raise InputError(
            f"covariance must be a finite ({4 * nf}, {4 * nf}) matrix for {nf} frequencies; "
            f"got shape {C.shape}"
        )
    if estimate.n_runs is not None:
        raise InputError("parameter_covariance takes an estimate of one run")
    fitted_nf = fit.settings.get("n_frequencies", nf)
    if fitted_nf != nf:
        raise InputError(
            f"the fit was made at {fitted_nf} frequencies, the estimate has {nf}: give the "
            "estimate that was fitted"
        )
    p = fit.parameters
    _, _, dpe, dpx = pilot_model_jacobian(p.fit_vector(), w, p.tau_v1, p.tau_v2)
    # The weights the fit used (its settings record them), not the estimate's as given.
    unit = fit.settings.get("weights") == "unit"
    if unit or estimate.std_mag_Hpe is None or estimate.std_mag_Hpx is None:
        s_pe = s_px = np.ones(nf)
    else:
        s_pe, s_px = np.asarray(estimate.std_mag_Hpe), np.asarray(estimate.std_mag_Hpx)
    s = np.concatenate([s_pe, s_pe, s_px, s_px])
    J = np.concatenate([dpe.real, dpe.imag, dpx.real, dpx.imag]) / s[:, None]  # (4 nf, 7)
    F = J.T @ J
    try:
        Fi = np.linalg.inv(F)
    except np.linalg.LinAlgError:
        return np.full((_NP, _NP), np.nan)
    G = Fi @ J.T  # (7, 4 nf)
    return G @ (C / np.outer(s, s)) @ G.T


# ========================================================================= crossover model
@dataclass(frozen=True, eq=False)
class CrossoverModelFit:
    """McRuer's crossover model ``L = K exp(-j omega tau) / (j omega)`` fitted to an open loop.

    Attributes
    ----------
    K : float or ndarray
        Gain [1/s]; also the model's crossover frequency [rad/s].
    tau : float or ndarray
        Effective delay [s].
    omega_c : float or ndarray
        Crossover frequency ``K`` [rad/s].
    phase_margin_deg : float or ndarray
        ``90 - K tau 180 / pi`` [deg].
    band : (float, float)
        Frequency band of the fit [rad/s].
    n_points : int
        Frequencies used.
    rms_log_mag, rms_phase_deg : float or ndarray
        RMS residual of ``ln|L|`` [-] and of the phase [deg] in the band.
    """

    K: NDArray[np.float64] | float
    tau: NDArray[np.float64] | float
    omega_c: NDArray[np.float64] | float
    phase_margin_deg: NDArray[np.float64] | float
    band: tuple[float, float]
    n_points: int
    rms_log_mag: NDArray[np.float64] | float
    rms_phase_deg: NDArray[np.float64] | float


def fit_crossover_model(
    omega: ArrayLike, L: ArrayLike, band: tuple[float, float] | None = None
) -> CrossoverModelFit:
    r"""Fit McRuer's crossover model to an open loop ``L`` near crossover.

    .. math:: L(j\omega) \approx \frac{K e^{-j\omega\tau}}{j\omega}

    On ``ln L = ln K - j omega tau - ln(j omega)`` the problem is linear and separates:
    ``ln K = mean(ln|L| + ln omega)`` over the band, and ``tau = -sum omega phi / sum omega^2``
    (a line through the origin) with ``phi`` the phase of ``j omega L`` unwrapped along
    frequency and put on the branch in (-pi, pi] at the lowest band frequency.

    Parameters
    ----------
    omega : array_like, shape (N,)
        Frequencies [rad/s], strictly increasing.
    L : array_like of complex, shape (..., N)
        Open loop, e.g. ``Hpe * Hc`` or ``Hpx * Hc`` (leading axes: runs).
    band : (float, float), optional
        Frequency band [rad/s] (inclusive); all frequencies by default. At least two points.

    Returns
    -------
    CrossoverModelFit
    """
    om = np.asarray(omega, dtype=float)
    Lc = np.asarray(L, dtype=complex)
    if om.ndim != 1 or Lc.ndim == 0 or Lc.shape[-1] != om.size:
        raise InputError(
            f"L must have shape (..., N) with N = len(omega); got {Lc.shape} and {om.shape}"
        )
    if not (np.all(np.isfinite(om)) and np.all(om > 0) and np.all(np.diff(om) > 0)):
        raise InputError("omega must be positive, finite and strictly increasing [rad/s]")
    if not np.all(np.isfinite(Lc)) or np.any(Lc == 0):
        raise InputError("L must be finite and non-zero")
    lo, hi = (om[0], om[-1]) if band is None else (float(band[0]), float(band[1]))
    sel = (om >= lo) & (om <= hi)
    if np.count_nonzero(sel) < 2:
        raise InputError(f"the band [{lo:g}, {hi:g}] rad/s holds fewer than 2 frequencies")
    w = om[sel]
    Ls = Lc[..., sel]
    lnK = np.mean(np.log(np.abs(Ls)) + np.log(w), axis=-1)
    phi = np.unwrap(np.angle(1j * w * Ls), axis=-1)
    phi = phi - 2 * np.pi * np.round(phi[..., :1] / (2 * np.pi))
    tau = -np.sum(w * phi, axis=-1) / np.sum(w**2)
    K = np.exp(lnK)
    res_mag = np.log(np.abs(Ls)) + np.log(w) - lnK[..., None]
    res_ph = phi + w * tau[..., None]
    pm = 90.0 - np.degrees(K * tau)

    def out(v: NDArray) -> NDArray | float:
        return float(v) if np.ndim(v) == 0 else v

    return CrossoverModelFit(
        K=out(K),
        tau=out(tau),
        omega_c=out(K),
        phase_margin_deg=out(pm),
        band=(float(lo), float(hi)),
        n_points=int(w.size),
        rms_log_mag=out(np.sqrt(np.mean(res_mag**2, axis=-1))),
        rms_phase_deg=out(np.degrees(np.sqrt(np.mean(res_ph**2, axis=-1)))),
    )
