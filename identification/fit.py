r"""Pilot-model parameter estimation on identified responses (seed paper Sec. V.B.4, Eq. (A4)).

The seven parameters ``theta = (Kv, tau_vl, tau_v, Km, tau_m, zeta_nm, omega_nm)`` of the
multichannel pilot model (:mod:`identification.pilot_model`, Fig. 5) are fitted to estimates
``Hpe^``, ``Hpx^`` at frequencies ``omega_k``; the vestibular time constants ``tau_v1``,
``tau_v2`` of Eq. (19) are held (Sec. V.B.4).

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
``diag(F^-1)``, which the Monte Carlo test (``tests/test_fit.py``) finds equal to the sample
variance of the fitted parameters (ratio of standard deviations 0.94-1.03 at 5 % noise) when
the estimates' errors are what the bound assumes: independent over frequency, circular, with
the given standard deviations. Estimates whose errors are correlated over frequency or biased
(a parametric ARX estimate is both) spread more than the bound says; the paper itself only
uses the CRLB "as an indication" (Appendix). ``"paper"`` reports the literal ``diag(M^-1)``;
``crlb_residual_scaling=True`` multiplies the bound by the reduced chi-square. Without
standard deviations the bound is always scaled by the residual variance ``chi^2 / (4 N_f - 7)``
(the usual least-squares covariance).

Solvers
-------
:func:`fit_pilot_model` fits one estimate with ``scipy.optimize.least_squares`` (trust-region
reflective, analytic Jacobian, bounds). :func:`fit_pilot_model_batch` fits many runs at once with
a Levenberg-Marquardt method vectorised in numpy over a ``(runs, 7)`` parameter array
(Marquardt's diagonal scaling, bounds by projection: steps are clipped to the box and
parameters on a bound whose gradient points out of the box are frozen for that step). Both
use the same starts and so agree to the solver tolerance (tested).

Starts
------
The delays give local minima spaced ``2 pi / omega_max`` apart. For fixed delays and
neuromuscular parameters the model is linear in ``(Kv, Kv tau_vl)`` and in ``Km``, so the start
is found by variable projection on a grid: for every ``(zeta_nm, omega_nm)`` of the grid the
delay ``tau_v`` (of ``Hpe``) and ``tau_m`` (of ``Hpx``) are picked from ``delay_grid`` by the
lowest cost of the closed-form linear solution; the ``n_refine`` best grid points (and a
user ``start``, if given) are refined and the lowest final cost wins.

The crossover model
-------------------
:func:`fit_crossover_model` fits McRuer's ``L = K exp(-j omega tau) / (j omega)`` to an open
loop over a band; its crossover is ``K`` [rad/s] and its phase margin
``90 - K tau 180 / pi`` [deg].
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from identification.frf import FrequencyResponseEstimate
from identification.metrics import Crossover, crossover, crossover_of
from identification.pilot_model import (
    FIT_PARAMETER_NAMES,
    KC_DEFAULT,
    PilotModelParameters,
    hc_frf,
    pilot_model_frf,
)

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
    "pilot_model_frf",
    "pilot_model_jacobian",
]

_NP = len(FIT_PARAMETER_NAMES)

#: Default bounds of the seven fitted parameters (unit of each in PilotModelParameters.UNITS).
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "Kv": (1e-6, 100.0),
    "tau_vl": (0.0, 20.0),
    "tau_v": (0.0, 1.0),
    "Km": (1e-6, 100.0),
    "tau_m": (0.0, 1.0),
    "zeta_nm": (1e-3, 2.0),
    "omega_nm": (1.0, 40.0),
}
#: Parameters that PilotModelParameters requires >= 0 (delays, lead) or > 0.
_NONNEGATIVE = ("tau_vl", "tau_v", "tau_m")
_POSITIVE = ("zeta_nm", "omega_nm")


# ============================================================================ model, Jacobian
def _split(theta: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    return [theta[..., i, None] for i in range(_NP)]


def pilot_model_jacobian(
    theta: ArrayLike, omega: ArrayLike, tau_v1: float = 0.10, tau_v2: float = 6.00
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    r"""``Hpe``, ``Hpx`` and their analytic derivatives with respect to the seven parameters.

    With ``D = omega_nm^2 + 2 zeta omega_nm j omega + (j omega)^2`` and ``Hnm = omega_nm^2 / D``:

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

    Returns
    -------
    Hpe, Hpx : ndarray of complex, shape (..., nf)
    dHpe, dHpx : ndarray of complex, shape (..., nf, 7)
        Derivatives in :data:`FIT_PARAMETER_NAMES` order (units: unit of H per unit of the
        parameter).
    """
    hpe, hpx, jpe, jpx = _jacobian_blocks(np.asarray(theta, dtype=float), omega, tau_v1, tau_v2)
    dpe = np.zeros((*jpe.shape[:-1], _NP), dtype=complex)
    dpx = np.zeros_like(dpe)
    dpe[..., _PE_COLUMNS] = jpe
    dpx[..., _PX_COLUMNS] = jpx
    return hpe, hpx, dpe, dpx


#: Columns of theta on which Hpe (Kv, tau_vl, tau_v, zeta_nm, omega_nm) and Hpx (Km, tau_m,
#: zeta_nm, omega_nm) depend.
_PE_COLUMNS = [0, 1, 2, 5, 6]
_PX_COLUMNS = [3, 4, 5, 6]


def _jacobian_blocks(
    theta: NDArray, omega: ArrayLike, tau_v1: float, tau_v2: float
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Hpe, Hpx and their non-zero derivative columns, (..., nf, 5) and (..., nf, 4)."""
    jw = 1j * np.asarray(omega, dtype=float)
    Kv, tvl, tv, Km, tm, z, wn = _split(theta)
    den = wn**2 + 2 * z * wn * jw + jw**2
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


# ================================================================================= settings
@dataclass(frozen=True)
class FitSettings:
    """Settings of the pilot-model fit (JSON-serialisable via :meth:`to_json_dict`).

    Attributes
    ----------
    bounds : dict
        ``name -> (low, high)`` for the seven parameters (defaults :data:`DEFAULT_BOUNDS`;
        names left out keep their default). Delays and ``tau_vl`` need ``low >= 0``,
        ``zeta_nm`` and ``omega_nm`` ``low > 0``.
    delay_grid : tuple of float
        Candidate delays [s] for ``tau_v`` and ``tau_m`` in the start search.
    zeta_grid, omega_nm_grid : tuple of float
        Candidate neuromuscular damping [-] and frequency [rad/s] in the start search.
    n_refine : int
        Number of best grid starts refined (plus a user start, if given).
    multistart : bool
        ``False``: refine only the user start (or, without one, the best grid point).
    max_iter : int
        Iterations of the batched Levenberg-Marquardt method; function evaluations for scipy.
    ftol, xtol : float
        Relative tolerances on the cost decrease and on the step.
    crlb_normalisation : {"fisher", "paper"}
        ``"fisher"``: ``diag(F^-1)`` with ``F = (N_f / 2) M``; ``"paper"``: the literal
        ``diag(M^-1)`` of Eq. (A4) (see the module notes).
    crlb_residual_scaling : bool
        Also scale the bound by the reduced chi-square ``chi^2 / (4 N_f - 7)`` when standard
        deviations are given (always done with unit weights). This corrects for standard
        deviations that understate the actual errors of the estimates.
    chunk_size : int
        Runs per vectorised chunk in :func:`fit_pilot_model_batch` (memory).
    """

    bounds: dict[str, tuple[float, float]] = field(default_factory=lambda: dict(DEFAULT_BOUNDS))
    delay_grid: tuple[float, ...] = tuple(float(v) for v in np.round(np.arange(0, 0.61, 0.04), 2))
    zeta_grid: tuple[float, ...] = (0.15, 0.35, 0.7)
    omega_nm_grid: tuple[float, ...] = (6.0, 9.0, 12.0, 16.0, 24.0)
    n_refine: int = 3
    multistart: bool = True
    max_iter: int = 200
    ftol: float = 1e-10
    xtol: float = 1e-10
    crlb_normalisation: Literal["fisher", "paper"] = "fisher"
    crlb_residual_scaling: bool = False
    chunk_size: int = 2048

    def __post_init__(self) -> None:
        unknown = set(self.bounds) - set(FIT_PARAMETER_NAMES)
        if unknown:
            raise ValueError(
                f"bounds for unknown parameters {sorted(unknown)}; expected {FIT_PARAMETER_NAMES}"
            )
        bounds = dict(DEFAULT_BOUNDS)
        for name, pair in self.bounds.items():
            try:
                lo, hi = (float(v) for v in pair)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"bounds[{name!r}] must be (low, high); got {pair!r}") from exc
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ValueError(f"bounds[{name!r}] must be finite with low < high; got {pair}")
            if name in _NONNEGATIVE and lo < 0:
                raise ValueError(f"bounds[{name!r}] low must be >= 0 s; got {lo}")
            if name in _POSITIVE and lo <= 0:
                raise ValueError(f"bounds[{name!r}] low must be > 0; got {lo}")
            bounds[name] = (lo, hi)
        object.__setattr__(self, "bounds", bounds)
        for name in ("delay_grid", "zeta_grid", "omega_nm_grid"):
            grid = tuple(float(v) for v in getattr(self, name))
            if not grid or not all(np.isfinite(grid)):
                raise ValueError(f"{name} must be a non-empty sequence of finite numbers")
            object.__setattr__(self, name, grid)
        if self.n_refine < 1:
            raise ValueError(f"n_refine must be at least 1; got {self.n_refine}")
        if self.max_iter < 1 or self.chunk_size < 1:
            raise ValueError("max_iter and chunk_size must be positive")
        if not (0 < self.ftol < 1 and 0 < self.xtol < 1):
            raise ValueError(f"ftol and xtol must lie in (0, 1); got {self.ftol}, {self.xtol}")
        if self.crlb_normalisation not in ("fisher", "paper"):
            raise ValueError(
                f"crlb_normalisation must be 'fisher' or 'paper'; got {self.crlb_normalisation!r}"
            )

    @property
    def lower(self) -> NDArray[np.float64]:
        """Lower bounds in :data:`FIT_PARAMETER_NAMES` order."""
        return np.array([self.bounds[n][0] for n in FIT_PARAMETER_NAMES])

    @property
    def upper(self) -> NDArray[np.float64]:
        """Upper bounds in :data:`FIT_PARAMETER_NAMES` order."""
        return np.array([self.bounds[n][1] for n in FIT_PARAMETER_NAMES])

    def to_json_dict(self) -> dict[str, Any]:
        """Plain JSON types."""
        d = dataclasses.asdict(self)
        d["bounds"] = {k: list(v) for k, v in self.bounds.items()}
        for k in ("delay_grid", "zeta_grid", "omega_nm_grid"):
            d[k] = list(d[k])
        return d


# ============================================================================= results
def _names_dict(values: NDArray[np.float64]) -> dict[str, float]:
    return {n: float(v) for n, v in zip(FIT_PARAMETER_NAMES, values, strict=True)}


@dataclass(frozen=True, eq=False)
class PilotModelFit:
    """A pilot-model fit to one estimate.

    Attributes
    ----------
    parameters : PilotModelParameters
        Fitted parameters (``tau_v1``, ``tau_v2`` as held).
    crlb : dict
        Cramer-Rao lower bound of each fitted parameter's **variance** [unit squared],
        Eq. (A4), normalised as ``settings["crlb_normalisation"]`` says.
    crlb_std : dict
        Its square root [unit of the parameter].
    cost : float
        Weighted sum of squares ``chi^2`` at the solution [-] (see the module notes).
    vaf_Hpe, vaf_Hpx : float
        ``100 (1 - sum |H_model - H_est|^2 / sum |H_est|^2)`` [%] per response.
    converged : bool
        The solver stopped on a tolerance, not on ``max_iter``.
    n_iterations : int
        Iterations (batched LM) or function evaluations (scipy) of the winning start.
    settings : dict
        :meth:`FitSettings.to_json_dict` plus ``solver``, ``weights``, ``n_frequencies``,
        ``n_starts``.
    """

    parameters: PilotModelParameters
    crlb: dict[str, float]
    crlb_std: dict[str, float]
    cost: float
    vaf_Hpe: float
    vaf_Hpx: float
    converged: bool
    n_iterations: int
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def theta(self) -> NDArray[np.float64]:
        """The seven fitted parameters in :data:`FIT_PARAMETER_NAMES` order."""
        return self.parameters.fit_vector()

    def crossovers(self, Kc: float = KC_DEFAULT) -> dict[str, Crossover]:
        """Crossover and phase margin of ``Hpe Hc`` and ``Hpx Hc`` of the fitted model."""
        p = self.parameters
        return {
            "Hpe": crossover_of(lambda w: p.Hpe(w) * hc_frf(w, Kc)),
            "Hpx": crossover_of(lambda w: p.Hpx(w) * hc_frf(w, Kc)),
        }

    def to_json_dict(self) -> dict[str, Any]:
        """``{"parameters", "fixed", "crlb", "crlb_std", "cost", ...}``; add keys freely
        (e.g. ``"crossover_rad_s"``, ``"phase_margin_deg"``): :meth:`from_json_dict` ignores
        them."""
        p = self.parameters
        return {
            "parameters": {n: getattr(p, n) for n in FIT_PARAMETER_NAMES},
            "fixed": {"tau_v1": p.tau_v1, "tau_v2": p.tau_v2},
            "crlb": dict(self.crlb),
            "crlb_std": dict(self.crlb_std),
            "cost": self.cost,
            "vaf_Hpe": self.vaf_Hpe,
            "vaf_Hpx": self.vaf_Hpx,
            "converged": self.converged,
            "n_iterations": self.n_iterations,
            "settings": json.loads(json.dumps(self.settings)),
        }

    @classmethod
    def from_json_dict(cls, d: Mapping[str, Any]) -> PilotModelFit:
        """Inverse of :meth:`to_json_dict` (extra keys are ignored)."""
        missing = {"parameters", "crlb", "cost"} - set(d)
        if missing:
            raise ValueError(f"pilot-model fit lacks {sorted(missing)}; found {sorted(d)}")
        params = PilotModelParameters(**dict(d["parameters"]), **dict(d.get("fixed") or {}))
        crlb = {n: float(d["crlb"][n]) for n in FIT_PARAMETER_NAMES}
        std = d.get("crlb_std") or {n: float(np.sqrt(v)) for n, v in crlb.items()}
        return cls(
            parameters=params,
            crlb=crlb,
            crlb_std={n: float(std[n]) for n in FIT_PARAMETER_NAMES},
            cost=float(d["cost"]),
            vaf_Hpe=float(d.get("vaf_Hpe", np.nan)),
            vaf_Hpx=float(d.get("vaf_Hpx", np.nan)),
            converged=bool(d.get("converged", True)),
            n_iterations=int(d.get("n_iterations", 0)),
            settings=dict(d.get("settings") or {}),
        )


@dataclass(frozen=True, eq=False)
class PilotModelFitBatch:
    """Pilot-model fits of many runs (:func:`fit_pilot_model_batch`).

    Attributes
    ----------
    theta : ndarray, shape (runs, 7)
        Fitted parameters in :data:`FIT_PARAMETER_NAMES` order.
    crlb : ndarray, shape (runs, 7)
        Cramer-Rao lower bound of the variances (``nan`` where the information matrix is
        singular).
    cost : ndarray, shape (runs,)
        ``chi^2`` at the solution.
    vaf_Hpe, vaf_Hpx : ndarray, shape (runs,)
        Goodness of fit per response [%] (see :class:`PilotModelFit`).
    converged : ndarray of bool, shape (runs,)
    n_iterations : ndarray of int, shape (runs,)
    tau_v1, tau_v2 : float
        Held vestibular time constants [s].
    settings : dict
        As in :class:`PilotModelFit`.
    """

    theta: NDArray[np.float64]
    crlb: NDArray[np.float64]
    cost: NDArray[np.float64]
    vaf_Hpe: NDArray[np.float64]
    vaf_Hpx: NDArray[np.float64]
    converged: NDArray[np.bool_]
    n_iterations: NDArray[np.int64]
    tau_v1: float = 0.10
    tau_v2: float = 6.00
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return int(self.theta.shape[0])

    @property
    def crlb_std(self) -> NDArray[np.float64]:
        """Square root of :attr:`crlb`, shape (runs, 7)."""
        return np.sqrt(self.crlb)

    def parameter(self, name: str) -> NDArray[np.float64]:
        """The fitted values of parameter ``name`` over runs, shape (runs,)."""
        if name not in FIT_PARAMETER_NAMES:
            raise KeyError(f"unknown parameter {name!r}; expected one of {FIT_PARAMETER_NAMES}")
        return self.theta[:, FIT_PARAMETER_NAMES.index(name)]

    def run(self, i: int) -> PilotModelFit:
        """The fit of run ``i``."""
        params = PilotModelParameters(tau_v1=self.tau_v1, tau_v2=self.tau_v2).with_fit_vector(
            self.theta[i]
        )
        return PilotModelFit(
            parameters=params,
            crlb=_names_dict(self.crlb[i]),
            crlb_std=_names_dict(np.sqrt(self.crlb[i])),
            cost=float(self.cost[i]),
            vaf_Hpe=float(self.vaf_Hpe[i]),
            vaf_Hpx=float(self.vaf_Hpx[i]),
            converged=bool(self.converged[i]),
            n_iterations=int(self.n_iterations[i]),
            settings=self.settings,
        )

    def mean(self) -> dict[str, float]:
        """Mean of each parameter over runs."""
        return _names_dict(self.theta.mean(axis=0))

    def sample_std(self) -> dict[str, float]:
        """Sample standard deviation (``ddof=1``) of each parameter over runs."""
        return _names_dict(self.theta.std(axis=0, ddof=1))

    def mean_absolute_error(self, true_params: PilotModelParameters) -> dict[str, float]:
        """Mean over runs of ``|theta^ - theta_true|`` per parameter (Table 3 statistic)."""
        return _names_dict(np.mean(np.abs(self.theta - true_params.fit_vector()), axis=0))

    def crossovers(
        self, Kc: float = KC_DEFAULT, omega: ArrayLike | None = None
    ) -> dict[str, Crossover]:
        """Crossovers of ``Hpe Hc`` and ``Hpx Hc`` of every run's fitted model.

        Evaluated on a dense grid (default 4000 log-spaced points over 0.01-100 rad/s, where
        the interpolation error of :func:`~identification.metrics.crossover` is below
        1e-5 rad/s and 1e-3 deg) and interpolated; returns ``{"Hpe": Crossover, "Hpx":
        Crossover}`` with arrays of shape (runs,).
        """
        om = np.geomspace(0.01, 100.0, 4000) if omega is None else np.asarray(omega, float)
        hc = hc_frf(om, Kc)
        parts: dict[str, list[Crossover]] = {"Hpe": [], "Hpx": []}
        for s in range(0, self.n_runs, 512):
            hpe, hpx = pilot_model_frf(self.theta[s : s + 512], om, self.tau_v1, self.tau_v2)
            parts["Hpe"].append(crossover(om, hpe * hc))
            parts["Hpx"].append(crossover(om, hpx * hc))
        return {
            key: Crossover(
                omega_c=np.concatenate([np.atleast_1d(c.omega_c) for c in chunks]),
                phase_margin_deg=np.concatenate(
                    [np.atleast_1d(c.phase_margin_deg) for c in chunks]
                ),
            )
            for key, chunks in parts.items()
        }

    def to_json_dict(self) -> dict[str, Any]:
        """Per-parameter lists over runs: ``{"parameters": {name: [...]}, "crlb": {...}, ...}``."""
        return {
            "parameters": {n: self.theta[:, i].tolist() for i, n in enumerate(FIT_PARAMETER_NAMES)},
            "fixed": {"tau_v1": self.tau_v1, "tau_v2": self.tau_v2},
            "crlb": {n: self.crlb[:, i].tolist() for i, n in enumerate(FIT_PARAMETER_NAMES)},
            "cost": self.cost.tolist(),
            "vaf_Hpe": self.vaf_Hpe.tolist(),
            "vaf_Hpx": self.vaf_Hpx.tolist(),
            "converged": self.converged.tolist(),
            "n_iterations": self.n_iterations.tolist(),
            "settings": json.loads(json.dumps(self.settings)),
        }


# ========================================================================== input handling
@dataclass(frozen=True)
class _Problem:
    omega: NDArray[np.float64]
    y_pe: NDArray[np.complex128]  # (R, nf)
    y_px: NDArray[np.complex128]
    w_pe: NDArray[np.float64]  # (R, nf) weights 1/sigma
    w_px: NDArray[np.float64]
    unit_weights: bool


def _prepare(
    omega: ArrayLike,
    Hpe: ArrayLike,
    Hpx: ArrayLike,
    std_Hpe: ArrayLike | None,
    std_Hpx: ArrayLike | None,
    batched: bool,
) -> _Problem:
    om = np.asarray(omega, dtype=float)
    if om.ndim != 1 or om.size == 0:
        raise ValueError(f"omega must be one-dimensional [rad/s]; got shape {om.shape}")
    if not np.all(np.isfinite(om)) or np.any(om <= 0):
        raise ValueError("omega must be positive and finite [rad/s]")
    want = "(runs, nf)" if batched else "(nf,)"
    arrays = {}
    for name, value in (("Hpe", Hpe), ("Hpx", Hpx)):
        arr = np.asarray(value, dtype=complex)
        if arr.ndim != (2 if batched else 1) or arr.shape[-1] != om.size:
            raise ValueError(
                f"{name} must have shape {want} with nf = {om.size} frequencies; got {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            bad = int(arr.size - np.count_nonzero(np.isfinite(arr)))
            raise ValueError(f"{name} contains {bad} NaN or infinite values")
        arrays[name] = np.atleast_2d(arr)
    if arrays["Hpe"].shape != arrays["Hpx"].shape:
        raise ValueError(
            f"Hpe and Hpx must have the same shape; got {arrays['Hpe'].shape} and "
            f"{arrays['Hpx'].shape}"
        )
    if (std_Hpe is None) != (std_Hpx is None):
        raise ValueError("give both std_Hpe and std_Hpx, or neither (unit weights)")
    shape = arrays["Hpe"].shape
    if std_Hpe is None:
        w = np.ones(shape)
        return _Problem(om, arrays["Hpe"], arrays["Hpx"], w, w, True)
    weights = {}
    for name, value in (("std_Hpe", std_Hpe), ("std_Hpx", std_Hpx)):
        std = np.asarray(value, dtype=float)
        try:
            std = np.broadcast_to(std if batched else np.atleast_1d(std), shape)
        except ValueError as exc:
            raise ValueError(
                f"{name} must have shape (nf,) or {want} with nf = {om.size}; got {std.shape}"
            ) from exc
        if not np.all(np.isfinite(std)) or np.any(std <= 0):
            raise ValueError(f"{name} must be positive and finite at every frequency")
        weights[name] = 1.0 / std
    return _Problem(om, arrays["Hpe"], arrays["Hpx"], weights["std_Hpe"], weights["std_Hpx"], False)


def _vestibular(
    start: PilotModelParameters | None, tau_v1: float | None, tau_v2: float | None
) -> tuple[float, float]:
    base = start if start is not None else PilotModelParameters()
    tv1 = base.tau_v1 if tau_v1 is None else float(tau_v1)
    tv2 = base.tau_v2 if tau_v2 is None else float(tau_v2)
    PilotModelParameters(tau_v1=tv1, tau_v2=tv2)  # validates
    return tv1, tv2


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
        raise ValueError(f"start lies outside the bounds: {'; '.join(out)}")
    return x0


# ===================================================================== residuals, costs
def _chi2(theta: NDArray, p: _Problem, rows: NDArray, tv1: float, tv2: float) -> NDArray:
    hpe, hpx = pilot_model_frf(theta, p.omega, tv1, tv2)
    epe = (hpe - p.y_pe[rows]) * p.w_pe[rows]
    epx = (hpx - p.y_px[rows]) * p.w_px[rows]
    return np.sum(epe.real**2 + epe.imag**2 + epx.real**2 + epx.imag**2, axis=-1)


def _residual_jacobian(
    theta: NDArray, p: _Problem, rows: NDArray, tv1: float, tv2: float
) -> tuple[NDArray, NDArray]:
    """Real residuals (P, 4 nf) and their Jacobian (P, 4 nf, 7)."""
    hpe, hpx, dpe, dpx = pilot_model_jacobian(theta, p.omega, tv1, tv2)
    wpe, wpx = p.w_pe[rows], p.w_px[rows]
    epe = (hpe - p.y_pe[rows]) * wpe
    epx = (hpx - p.y_px[rows]) * wpx
    jpe = dpe * wpe[..., None]
    jpx = dpx * wpx[..., None]
    r = np.concatenate([epe.real, epe.imag, epx.real, epx.imag], axis=-1)
    J = np.concatenate([jpe.real, jpe.imag, jpx.real, jpx.imag], axis=-2)
    return r, J


def _normal_equations(
    theta: NDArray, p: _Problem, rows: NDArray, tv1: float, tv2: float
) -> tuple[NDArray, NDArray]:
    """Gauss-Newton matrix ``A = J^T J`` (P, 7, 7) and gradient ``g = J^T r`` (P, 7).

    ``A = Re sum dH^H (1/sigma^2) dH`` over both responses is also the Fisher information
    ``F`` of the module notes.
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


def _crlb(
    theta: NDArray,
    cost: NDArray,
    p: _Problem,
    rows: NDArray,
    tv1: float,
    tv2: float,
    s: FitSettings,
) -> NDArray:
    """``diag(F^-1)`` (or the literal Eq. (A4) normalisation), ``nan`` where singular."""
    F = _normal_equations(theta, p, rows, tv1, tv2)[0]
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


def _vaf(theta: NDArray, p: _Problem, rows: NDArray, tv1: float, tv2: float):
    hpe, hpx = pilot_model_frf(theta, p.omega, tv1, tv2)
    out = []
    for h, y in ((hpe, p.y_pe[rows]), (hpx, p.y_px[rows])):
        out.append(100.0 * (1 - np.sum(np.abs(h - y) ** 2, -1) / np.sum(np.abs(y) ** 2, -1)))
    return out


# ================================================================================= starts
def _re_dot_conj(y: NDArray, g: NDArray) -> NDArray:
    """``Re(y @ conj(g))`` with real matmuls (numpy's complex matmul is far slower here)."""
    return y.real @ np.ascontiguousarray(g.real) + y.imag @ np.ascontiguousarray(g.imag)


def _grid_starts(p: _Problem, tv1: float, tv2: float, s: FitSettings) -> NDArray:
    """Closed-form (variable-projection) starts, one per ``(zeta, omega_nm)``: (R, nz, 7)."""
    jw = 1j * p.omega
    lo, hi = s.lower, s.upper
    taus = np.clip(np.asarray(s.delay_grid), 0.0, None)
    delay = np.exp(-np.outer(taus, jw))  # (nt, nf)
    hv = (1 + tv1 * jw) / (1 + tv2 * jw)
    wpe2, wpx2 = p.w_pe**2, p.w_px**2
    ype_w, ypx_w = wpe2 * p.y_pe, wpx2 * p.y_px
    combos = [(z, wn) for z in s.zeta_grid for wn in s.omega_nm_grid]
    out = np.empty((p.y_pe.shape[0], len(combos), _NP))
    for c, (z, wn) in enumerate(combos):
        hnm = wn**2 / (wn**2 + 2 * z * wn * jw + jw**2)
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


def _starts(p: _Problem, tv1: float, tv2: float, s: FitSettings, x0: NDArray | None) -> NDArray:
    """Starts to refine, shape (R, C, 7): the best grid points and the user start."""
    R = p.y_pe.shape[0]
    if not s.multistart and x0 is not None:
        return np.broadcast_to(x0, (R, 1, _NP)).copy()
    grid = _grid_starts(p, tv1, tv2, s)
    nz = grid.shape[1]
    rows = np.repeat(np.arange(R), nz)
    c = _chi2(grid.reshape(-1, _NP), p, rows, tv1, tv2).reshape(R, nz)
    n_best = 1 if not s.multistart else min(s.n_refine, nz)
    best = np.argsort(c, axis=1)[:, :n_best]
    chosen = np.take_along_axis(grid, best[..., None], axis=1)
    if x0 is not None:
        chosen = np.concatenate([np.broadcast_to(x0, (R, 1, _NP)), chosen], axis=1)
    return chosen


# ================================================================ batched Levenberg-Marquardt
def _lm(
    theta0: NDArray, p: _Problem, rows: NDArray, tv1: float, tv2: float, s: FitSettings
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Vectorised bounded Levenberg-Marquardt over problems ``rows`` of ``p``.

    Returns theta (P, 7), chi^2 (P,), converged (P,), iterations (P,).
    """
    lo, hi = s.lower, s.upper
    theta = np.clip(theta0, lo, hi)
    P = theta.shape[0]
    cost = _chi2(theta, p, rows, tv1, tv2)
    lam = np.full(P, 1e-3)
    converged = np.zeros(P, dtype=bool)
    n_it = np.zeros(P, dtype=np.int64)
    active = np.isfinite(cost)
    eye = np.eye(_NP)
    tiny = np.finfo(float).tiny
    for _ in range(s.max_iter):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        th, c, rw = theta[idx], cost[idx], rows[idx]
        A, g = _normal_equations(th, p, rw, tv1, tv2)
        frozen = ((th <= lo) & (g > 0)) | ((th >= hi) & (g < 0))
        dA = np.einsum("pii->pi", A)
        dA = np.maximum(dA, 1e-12 * dA.max(axis=1, keepdims=True) + tiny)
        keep = ~frozen
        Am = A * keep[:, :, None] * keep[:, None, :] + eye * frozen[:, :, None]
        gm = np.where(frozen, 0.0, g)
        n_it[idx] += 1
        pending = np.ones(idx.size, dtype=bool)
        new_th = th.copy()
        new_c = c.copy()
        step = np.zeros_like(th)
        for _inner in range(30):
            k = np.flatnonzero(pending)
            if k.size == 0:
                break
            N = Am[k] + (lam[idx[k]][:, None] * dA[k] * keep[k])[:, :, None] * eye
            delta = np.linalg.solve(N, -gm[k][..., None])[..., 0]
            trial = np.clip(th[k] + delta, lo, hi)
            ct = _chi2(trial, p, rw[k], tv1, tv2)
            ok = np.isfinite(ct) & (ct <= c[k])
            acc = k[ok]
            new_th[acc], new_c[acc], step[acc] = trial[ok], ct[ok], trial[ok] - th[acc]
            lam[idx[acc]] = np.maximum(lam[idx[acc]] / 3.0, 1e-12)
            rej = k[~ok]
            lam[idx[rej]] *= 4.0
            # a rejected step that has shrunk below xtol: no descent left, a minimum
            small = np.all(np.abs(trial[~ok] - th[rej]) <= s.xtol * (np.abs(th[rej]) + s.xtol), 1)
            stuck = rej[small | (lam[idx[rej]] > 1e16)]
            converged[idx[stuck]] = True
            pending[stuck] = False
            pending[acc] = False
        theta[idx], cost[idx] = new_th, new_c
        moved = ~pending
        done = moved & (
            ((c - new_c) <= s.ftol * c)
            | np.all(np.abs(step) <= s.xtol * (np.abs(new_th) + s.xtol), axis=1)
            | (new_c <= 1e-30)
        )
        converged[idx[done]] = True
        active[idx[done]] = False
        active[idx[converged[idx]]] = False
    return theta, cost, converged, n_it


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
        Held vestibular time constants [s]; default those of ``start``, else Table 1.
    settings : FitSettings, optional
        Bounds, start grid, tolerances, CRLB normalisation.

    Returns
    -------
    PilotModelFit
        With the CRLB of Eq. (A4) at the solution.

    Examples
    --------
    >>> import numpy as np
    >>> true = PilotModelParameters()
    >>> w = np.geomspace(0.3, 17, 24)
    >>> fit = fit_pilot_model(w, true.Hpe(w), true.Hpx(w))
    >>> round(fit.parameters.tau_v, 4), round(fit.parameters.omega_nm, 3)
    (0.32, 12.0)
    """
    s = settings or FitSettings()
    p = _prepare(omega, Hpe, Hpx, std_Hpe, std_Hpx, batched=False)
    x0 = _check_start(start, s)
    tv1, tv2 = _vestibular(start, tau_v1, tau_v2)
    starts = _starts(p, tv1, tv2, s, x0)[0]
    row = np.zeros(1, dtype=np.int64)
    lo, hi = s.lower, s.upper

    def fun(x: NDArray) -> NDArray:
        return _residual_jacobian(x[None], p, row, tv1, tv2)[0][0]

    def jac(x: NDArray) -> NDArray:
        return _residual_jacobian(x[None], p, row, tv1, tv2)[1][0]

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
    crlb = _crlb(theta, cost, p, row, tv1, tv2, s)[0]
    vpe, vpx = _vaf(theta, p, row, tv1, tv2)
    settings_d = {
        **s.to_json_dict(),
        "solver": "scipy.optimize.least_squares(trf)",
        "weights": "unit" if p.unit_weights else "1/std_mag",
        "n_frequencies": int(p.omega.size),
        "n_starts": int(starts.shape[0]),
    }
    return PilotModelFit(
        parameters=PilotModelParameters(tau_v1=tv1, tau_v2=tv2).with_fit_vector(best.x),
        crlb=_names_dict(crlb),
        crlb_std=_names_dict(np.sqrt(crlb)),
        cost=float(cost[0]),
        vaf_Hpe=float(vpe[0]),
        vaf_Hpx=float(vpx[0]),
        converged=bool(best.status > 0),
        n_iterations=int(best.nfev),
        settings=settings_d,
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
    """Fit the pilot model to many runs at once (vectorised Levenberg-Marquardt).

    Parameters
    ----------
    omega : array_like, shape (nf,)
        Frequencies [rad/s].
    Hpe, Hpx : array_like of complex, shape (runs, nf)
        Estimates of every run.
    std_Hpe, std_Hpx : array_like, shape (nf,) or (runs, nf), optional
        Standard deviations of ``|H^|`` (weights ``1 / sigma``); unit weights when left out.
    start, tau_v1, tau_v2, settings
        As in :func:`fit_pilot_model` (the same start is used for every run).

    Returns
    -------
    PilotModelFitBatch
        Arrays over runs; ``.run(i)`` gives a :class:`PilotModelFit`.
    """
    s = settings or FitSettings()
    p = _prepare(omega, Hpe, Hpx, std_Hpe, std_Hpx, batched=True)
    x0 = _check_start(start, s)
    tv1, tv2 = _vestibular(start, tau_v1, tau_v2)
    R = p.y_pe.shape[0]
    theta = np.empty((R, _NP))
    cost = np.empty(R)
    conv = np.empty(R, dtype=bool)
    n_it = np.empty(R, dtype=np.int64)
    n_starts = 0
    for c0 in range(0, R, s.chunk_size):
        sl = slice(c0, min(R, c0 + s.chunk_size))
        sub = _Problem(p.omega, p.y_pe[sl], p.y_px[sl], p.w_pe[sl], p.w_px[sl], p.unit_weights)
        starts = _starts(sub, tv1, tv2, s, x0)  # (r, C, 7)
        r, C = starts.shape[:2]
        n_starts = C
        rows = np.repeat(np.arange(r), C)
        th, ct, cv, it = _lm(starts.reshape(-1, _NP), sub, rows, tv1, tv2, s)
        ct = ct.reshape(r, C)
        best = np.argmin(np.where(np.isfinite(ct), ct, np.inf), axis=1)
        pick = np.arange(r) * C + best
        theta[sl], cost[sl], conv[sl], n_it[sl] = (
            th[pick],
            ct[np.arange(r), best],
            cv[pick],
            it[pick],
        )
    rows = np.arange(R)
    crlb = np.empty((R, _NP))
    vpe = np.empty(R)
    vpx = np.empty(R)
    for c0 in range(0, R, s.chunk_size):
        sl = slice(c0, min(R, c0 + s.chunk_size))
        crlb[sl] = _crlb(theta[sl], cost[sl], p, rows[sl], tv1, tv2, s)
        vpe[sl], vpx[sl] = _vaf(theta[sl], p, rows[sl], tv1, tv2)
    settings_d = {
        **s.to_json_dict(),
        "solver": "batched Levenberg-Marquardt (numpy)",
        "weights": "unit" if p.unit_weights else "1/std_mag",
        "n_frequencies": int(p.omega.size),
        "n_starts": int(n_starts),
    }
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
        settings=settings_d,
    )


def fit_frequency_response(
    estimate: FrequencyResponseEstimate, **kwargs: Any
) -> PilotModelFit | PilotModelFitBatch:
    """Fit a :class:`~identification.frf.FrequencyResponseEstimate` (with or without runs axis).

    Uses the estimate's ``std_mag_Hpe``/``std_mag_Hpx`` as weights where both are present
    (unit weights otherwise) and dispatches to :func:`fit_pilot_model` (one estimate) or
    :func:`fit_pilot_model_batch` (runs axis). ``kwargs`` go to those functions.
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
        raise ValueError(
            f"L must have shape (..., N) with N = len(omega); got {Lc.shape} and {om.shape}"
        )
    if not (np.all(np.isfinite(om)) and np.all(om > 0) and np.all(np.diff(om) > 0)):
        raise ValueError("omega must be positive, finite and strictly increasing [rad/s]")
    if not np.all(np.isfinite(Lc)) or np.any(Lc == 0):
        raise ValueError("L must be finite and non-zero")
    lo, hi = (om[0], om[-1]) if band is None else (float(band[0]), float(band[1]))
    sel = (om >= lo) & (om <= hi)
    if np.count_nonzero(sel) < 2:
        raise ValueError(f"the band [{lo:g}, {hi:g}] rad/s holds fewer than 2 frequencies")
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
