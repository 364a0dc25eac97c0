r"""Beyond the paper: MISO ARMAX, output-error and Box-Jenkins models by prediction-error
minimisation.

The seed paper estimates ARX models (Eq. 12), whose noise model ``1/A`` shares the plant's
poles; its Sec. VI mentions Box-Jenkins models and Sec. VII asks for them. The general MISO
polynomial model is

.. math::

    A(q) u(t) = \frac{B_e(q)}{F(q)} q^{-n_{k,e}} e(t) + \frac{B_x(q)}{F(q)} q^{-n_{k,x}} x'(t)
              + \frac{C(q)}{D(q)} n_w(t), \qquad x' = -x

with ``F = D = 1`` for ARMAX, ``A = C = D = 1`` for OE and ``A = 1`` for BJ. Its FRFs are
Eqs. (13)-(14) with ``A F`` in the denominator and their variance Eqs. (16)-(18)
(:mod:`~identification.polynomial`).

* :class:`PemOrders` -- the orders of each structure, built around ARX orders;
* :func:`pem_fit` -- one run, Levenberg-Marquardt on the prediction errors with their
  analytic Jacobian, started from an ARX fit;
* :func:`pem_identify` -- episode in, :class:`~identification.frf.FrequencyResponseEstimate`
  out, the same steps and settings as :func:`~identification.arx.arx_identify`.

References
----------
.. [1] Ljung, L., *System Identification: Theory for the User*, 2nd ed., Prentice Hall, 1999
   (model structures Sec. 4.2; prediction-error methods Ch. 7; gradients Sec. 10.3).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from identification.arx import ArxModel, arx_fit, simulated_vaf
from identification.checks import SignalError, check_dt
from identification.episode import Episode
from identification.errors import InputError
from identification.frf import FrequencyResponseEstimate
from identification.jsonio import to_jsonable
from identification.order_search import ArxGrid, arx_order_search, check_criterion
from identification.orders import (
    ArxOrders,
    OrderError,
    check_int,
    check_orders,
    check_record_length,
)
from identification.polynomial import PolynomialModel, check_signals
from identification.preprocessing import prepare_episode
from identification.tsqr import tsqr_r
from identification.whiteness import whiteness_test

__all__ = ["STRUCTURES", "PemModel", "PemOrders", "pem_fit", "pem_identify"]

#: Model structures of :func:`pem_fit`.
STRUCTURES = ("armax", "oe", "bj")

#: Orders each structure does not have (must be 0).
_ABSENT = {"armax": ("nd", "nf"), "oe": ("na", "nc", "nd"), "bj": ("na",)}


def _check_structure(structure: str) -> str:
    s = str(structure).lower()
    if s not in STRUCTURES:
        raise InputError(f"structure must be one of {STRUCTURES}; got {structure!r}")
    return s


@dataclass(frozen=True)
class PemOrders:
    """Orders of the general MISO polynomial model ``A u = Be/F e + Bx/F x' + C/D nw``.

    Attributes
    ----------
    na, nb_e, nb_x, nc, nd, nf : int
        Numbers of coefficients of ``A`` (monic, without the leading 1), ``Be``, ``Bx``,
        ``C``, ``D``, ``F`` (monic).
    nk_e, nk_x : int
        Input delays [samples].
    """

    na: int = 0
    nb_e: int = 1
    nb_x: int = 1
    nc: int = 0
    nd: int = 0
    nf: int = 0
    nk_e: int = 0
    nk_x: int = 0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            minimum = 1 if f.name in ("nb_e", "nb_x") else 0
            object.__setattr__(self, f.name, check_int(f.name, getattr(self, f.name), minimum))

    @classmethod
    def for_structure(
        cls, structure: str, arx: ArxOrders | Sequence[int], nc: int = 1, nd: int = 2
    ) -> PemOrders:
        """Orders of ``structure`` built around ARX orders ``(na, nb_e, nb_x, nk_e, nk_x)``.

        * ARMAX: ``A, Be, Bx`` of the ARX orders and ``C`` of ``nc`` coefficients;
        * OE: ``F`` of order ``na`` instead of ``A`` (noise model 1);
        * BJ: ``F`` of order ``na`` and a noise model ``C/D`` of ``nc``, ``nd`` coefficients
          (default 1 and 2, the shape of the remnant filter Eq. 21: one zero, two poles).

        Parameters
        ----------
        structure : {"armax", "oe", "bj"}
            The model structure.
        arx : ArxOrders or sequence of 5 int
            ARX orders of Eq. (12) [delays in samples].
        nc, nd : int
            Numbers of ``C`` and ``D`` coefficients (where the structure has them).
        """
        s = _check_structure(structure)
        o = check_orders(arx)
        common = dict(nb_e=o.nb_e, nb_x=o.nb_x, nk_e=o.nk_e, nk_x=o.nk_x)
        if s == "armax":
            return cls(na=o.na, nc=nc, **common)
        if s == "oe":
            return cls(nf=o.na, **common)
        return cls(nf=o.na, nc=nc, nd=nd, **common)

    @property
    def n_params(self) -> int:
        """Number of estimated coefficients."""
        return self.na + self.nb_e + self.nb_x + self.nc + self.nd + self.nf

    @property
    def max_lag(self) -> int:
        """Longest lag [samples]."""
        b_lag = max(self.nk_e + self.nb_e - 1, self.nk_x + self.nb_x - 1)
        return max(self.na, b_lag, self.nc, self.nd, self.nf)

    def to_dict(self) -> dict[str, int]:
        """Plain-Python representation (JSON-ready)."""
        return dataclasses.asdict(self)


@dataclass(frozen=True, eq=False)
class PemModel(PolynomialModel):
    r"""A MISO ARMAX, output-error or Box-Jenkins model estimated by prediction-error minimisation.

    ``Hpe = Be q^-nk_e / (A F)``, ``Hpx = Bx q^-nk_x / (A F)`` (Eqs. 13-14 with ``A F``).

    Attributes
    ----------
    structure : str
        ``"armax"``, ``"oe"`` or ``"bj"``.
    orders : PemOrders
        Orders and delays.
    dt : float
        Sample time [s].
    theta : ndarray, shape (p,)
        Blocks ``a, be, bx, c, d, f``.
    P : ndarray, shape (p, p)
        Asymptotic covariance ``sigma^2 (J^T J)^{-1}`` (``J`` the Jacobian of the prediction
        errors at the optimum), computed from the QR factor of ``J``.
    noise_variance : float
        ``sigma^2 = sum eps^2 / (N - p)`` [control unit^2].
    n_samples : int
        Number of prediction errors in the criterion.
    loss : float
        ``sum eps^2 / N``.
    success : bool
        Whether the optimiser converged and the model is stable (``F`` and ``C``).
    nfev : int
        Number of residual evaluations.
    """

    structure: str
    orders: PemOrders
    dt: float
    theta: NDArray[np.float64]
    P: NDArray[np.float64]
    noise_variance: float
    n_samples: int
    loss: float
    success: bool
    nfev: int

    @property
    def nk_e(self) -> int:  # type: ignore[override]
        """Delay of ``e`` [samples]."""
        return self.orders.nk_e

    @property
    def nk_x(self) -> int:  # type: ignore[override]
        """Delay of ``x'`` [samples]."""
        return self.orders.nk_x

    def _blocks(self) -> dict[str, int]:
        o = self.orders
        return {"a": o.na, "be": o.nb_e, "bx": o.nb_x, "c": o.nc, "d": o.nd, "f": o.nf}

    @property
    def std(self) -> NDArray[np.float64]:
        """Standard errors of ``theta``."""
        return np.sqrt(np.diag(self.P))

    def residuals(self, u: ArrayLike, e: ArrayLike, x: ArrayLike) -> NDArray[np.float64]:
        """Prediction errors ``D/C (A u - Be/F q^-nk_e e - Bx/F q^-nk_x x')`` from rest.

        Parameters
        ----------
        u, e, x : array_like, shape (samples,)
            Control [control unit], error and state [rad] (``x`` as measured).
        """
        u_, e_, x_ = check_signals(u, e, x)
        return _PemProblem(u_, e_, -x_, self.orders).residuals(self.theta)


class _PemProblem:
    """Prediction errors and their analytic Jacobian (Ljung 1999, Sec. 10.3)."""

    def __init__(
        self, u: NDArray[np.float64], e: NDArray[np.float64], xm: NDArray[np.float64], o: PemOrders
    ) -> None:
        self.u, self.o = u, o
        self.ek = np.r_[np.zeros(o.nk_e), e[: e.size - o.nk_e]]
        self.xk = np.r_[np.zeros(o.nk_x), xm[: xm.size - o.nk_x]]
        self.sizes = [o.na, o.nb_e, o.nb_x, o.nc, o.nd, o.nf]
        self.t0 = o.max_lag

    def unpack(self, th: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        idx = np.cumsum([0, *self.sizes])
        a, be, bx, c, d, f = (th[idx[i] : idx[i + 1]] for i in range(6))
        return [np.r_[1.0, a], be, bx, np.r_[1.0, c], np.r_[1.0, d], np.r_[1.0, f]]

    def _parts(self, th: NDArray[np.float64]) -> tuple:
        A, be, bx, C, D, F = self.unpack(th)
        from scipy.signal import lfilter as lf  # here, not at import: 0.6 s

        we = lf(be, F, self.ek)
        wx = lf(bx, F, self.xk)
        v = lf(A, [1.0], self.u) - we - wx
        eps = lf(D, C, v)
        return A, be, bx, C, D, F, we, wx, v, eps

    def residuals(self, th: NDArray[np.float64]) -> NDArray[np.float64]:
        with np.errstate(all="ignore"):
            eps = self._parts(th)[-1]
        # An unstable trial polynomial makes the filters explode: cap the errors so the
        # optimiser sees a large but finite cost and steps back.
        return np.clip(np.where(np.isfinite(eps), eps, 1e100), -1e100, 1e100)

    def fun(self, th: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.residuals(th)[self.t0 :]

    def jac(self, th: NDArray[np.float64]) -> NDArray[np.float64]:
        _, _, _, C, D, F, we, wx, v, eps = self._parts(th)
        from scipy.signal import lfilter as lf  # here, not at import: 0.6 s

        n = self.u.size
        cols = []

        def shifts(s: NDArray[np.float64], k: int, first: int) -> list[NDArray[np.float64]]:
            return [np.r_[np.zeros(first + i), s[: n - first - i]] for i in range(k)]

        o = self.o
        DC_u = lf(D, C, self.u)
        cols += shifts(DC_u, o.na, 1)  # d eps / d a_i = D/C q^-i u
        DCF_e = lf(D, np.convolve(C, F), self.ek)
        cols += [-s for s in shifts(DCF_e, o.nb_e, 0)]  # -D/(C F) q^-(i-1) e_k
        DCF_x = lf(D, np.convolve(C, F), self.xk)
        cols += [-s for s in shifts(DCF_x, o.nb_x, 0)]
        C_eps = lf([1.0], C, eps)
        cols += [-s for s in shifts(C_eps, o.nc, 1)]  # -1/C q^-i eps
        C_v = lf([1.0], C, v)
        cols += shifts(C_v, o.nd, 1)  # 1/C q^-i v
        DCF_w = lf(D, np.convolve(C, F), we + wx)
        cols += shifts(DCF_w, o.nf, 1)  # D/(C F) q^-i (we + wx)
        J = np.column_stack(cols)[self.t0 :]
        return np.where(np.isfinite(J), J, 0.0)


def _stabilised(poly: NDArray[np.float64]) -> NDArray[np.float64]:
    """Monic ``poly`` with roots outside the unit circle reflected in it (radius at most 0.99)."""
    if poly.size < 2:
        return poly
    r = np.roots(poly)
    mag = np.abs(r)
    if np.all(mag < 1):
        return poly
    out = mag >= 1
    r[out] = r[out] / mag[out] * np.minimum(1 / mag[out], 0.99)
    return np.poly(r).real


def _initial_theta(
    u: NDArray[np.float64],
    e: NDArray[np.float64],
    x: NDArray[np.float64],
    dt: float,
    structure: str,
    o: PemOrders,
    arx: ArxModel | None,
) -> NDArray[np.float64]:
    """Start values from an ARX fit of the same ``B`` orders and delays.

    ARMAX: ``A, Be, Bx`` of the ARX model, ``C = 1``. OE and BJ: ``F = A_arx`` (ARX order
    ``na = nf``, stabilised); BJ: ``C = 1`` and ``D`` from a least-squares AR(nd) fit to the
    output error ``u - Be/F e - Bx/F x'`` of that plant model.
    """
    na0 = o.na if structure == "armax" else o.nf
    want = ArxOrders(na0, o.nb_e, o.nb_x, o.nk_e, o.nk_x)
    if arx is None or arx.orders != want or arx.theta.ndim != 1:
        arx = arx_fit(u, e, x, dt, want)
    be, bx = arx.Be, arx.Bx
    if structure == "armax":
        return np.r_[arx.A[1:], be, bx, np.zeros(o.nc)]
    f = _stabilised(arx.A)
    if structure == "oe":
        return np.r_[be, bx, f[1:]]
    d = np.zeros(o.nd)
    if o.nd:
        from scipy.signal import lfilter as lf  # here, not at import: 0.6 s

        v = u - lf(np.r_[np.zeros(o.nk_e), be], f, e) - lf(np.r_[np.zeros(o.nk_x), bx], f, -x)
        v = v[o.max_lag :]
        reg = -np.column_stack([v[o.nd - i - 1 : v.size - i - 1] for i in range(o.nd)])
        d = _stabilised(np.r_[1.0, np.linalg.lstsq(reg, v[o.nd :], rcond=None)[0]])[1:]
    return np.r_[be, bx, np.zeros(o.nc), d, f[1:]]


def _check_pem_orders(structure: str, orders: Any, n_samples: int) -> PemOrders:
    """``orders`` checked against ``structure`` and a record of ``n_samples``."""
    if not isinstance(orders, PemOrders):
        raise TypeError(f"orders must be PemOrders; got {type(orders).__name__}")
    bad = [k for k in _ABSENT[structure] if getattr(orders, k)]
    if bad:
        raise OrderError(
            f"a {structure.upper()} model has no {', '.join(bad)}; got orders {orders}"
        )
    check_record_length(f"{structure.upper()} orders", orders.n_params, orders.max_lag, n_samples)
    return orders


def _covariance(J: NDArray[np.float64], sigma2: float) -> NDArray[np.float64]:
    """``sigma^2 (J^T J)^{-1}`` from the QR factor of the Jacobian ``J`` (NaN if singular)."""
    p = J.shape[1]
    R = tsqr_r(J)
    try:
        Rinv = scipy.linalg.solve_triangular(R, np.eye(p))
    except np.linalg.LinAlgError:
        return np.full((p, p), np.nan)
    return sigma2 * Rinv @ Rinv.T


def pem_fit(
    u: ArrayLike,
    e: ArrayLike,
    x: ArrayLike,
    dt: float,
    structure: Literal["armax", "oe", "bj"],
    orders: PemOrders,
    *,
    init: ArxModel | None = None,
    max_nfev: int = 400,
) -> PemModel:
    """MISO ARMAX, OE or BJ model by prediction-error minimisation (Ljung 1999, Ch. 7, 10).

    Minimises ``sum eps(t)^2`` of the prediction errors
    ``eps = D/C (A u - Be/F q^-nk_e e - Bx/F q^-nk_x x')`` with
    ``scipy.optimize.least_squares`` (Levenberg-Marquardt, MINPACK) and the analytic Jacobian
    (each column a filtered, shifted signal), started from an ARX fit of Eq. (12)
    (:func:`_initial_theta`). Filters start from rest and the first ``max_lag`` errors are
    left out of the criterion.

    Parameters
    ----------
    u : array_like, shape (samples,)
        Pilot control of one run [control unit].
    e : array_like, shape (samples,)
        Tracking error [rad].
    x : array_like, shape (samples,)
        Roll angle as measured [rad]; the model input is ``-x``.
    dt : float
        Sample time [s].
    structure : {"armax", "oe", "bj"}
        Model structure; ``orders`` must match it (:meth:`PemOrders.for_structure`).
    orders : PemOrders
        Orders and delays [samples].
    init : ArxModel, optional
        ARX model to start from (refitted if its orders do not match).
    max_nfev : int
        Limit of residual evaluations.

    Returns
    -------
    PemModel

    Raises
    ------
    SignalError
        For invalid signals or more than one run.
    OrderError
        For orders the structure does not have, or more parameters than prediction errors.
    """
    u_, e_, x_ = check_signals(u, e, x)
    if u_.ndim != 1:
        raise SignalError(f"pem_fit takes one run of shape (samples,); got {u_.shape}")
    dt = check_dt(dt)
    s = _check_structure(structure)
    o = _check_pem_orders(s, orders, u_.size)
    N = u_.size - o.max_lag
    prob = _PemProblem(u_, e_, -x_, o)
    th0 = _initial_theta(u_, e_, x_, dt, s, o, init)
    from scipy.optimize import least_squares  # here, not at import

    sol = least_squares(
        prob.fun, th0, jac=prob.jac, method="lm", x_scale="jac", max_nfev=max_nfev
    )
    th = sol.x
    eps = prob.fun(th)
    rss = float(eps @ eps)
    sigma2 = rss / (N - th.size)
    P = _covariance(prob.jac(th), sigma2)
    Apoly, _, _, C, _, F = prob.unpack(th)
    stable = all(np.all(np.abs(np.roots(c)) < 1) for c in (Apoly, C, F) if c.size > 1)
    if not stable:
        warnings.warn(
            f"the {s.upper()} model has roots outside the unit circle", RuntimeWarning, stacklevel=2
        )
    return PemModel(
        structure=s,
        orders=o,
        dt=dt,
        theta=th,
        P=P,
        noise_variance=sigma2,
        n_samples=N,
        loss=rss / N,
        success=bool(sol.success and stable),
        nfev=int(sol.nfev),
    )


def pem_identify(
    episode: Episode,
    *,
    structure: Literal["armax", "oe", "bj"] = "bj",
    orders: PemOrders | None = None,
    arx_orders: ArxOrders | Sequence[int] | None = None,
    criterion: str = "fpe",
    grid: ArxGrid | None = None,
    average: bool = False,
    omega: ArrayLike | None = None,
    resample_to: float | None = None,
    max_input_omega: float | None = None,
    max_lag: int = 25,
    max_nfev: int = 400,
) -> FrequencyResponseEstimate:
    """Identify ``Hpe`` and ``Hpx`` with a MISO ARMAX, OE or Box-Jenkins model.

    The same steps and outputs as :func:`~identification.arx.arx_identify` (``method`` is the
    structure's name), with :func:`pem_fit` in place of the least squares. Orders: ``orders``
    if given; else :meth:`PemOrders.for_structure` around ``arx_orders``, or around the ARX
    orders chosen by :func:`~identification.order_search.arx_order_search` (per run) when
    neither is given. Runs are fitted one by one.

    Parameters
    ----------
    episode : Episode
        One or several runs of one condition (``x`` the measured roll angle [rad]).
    structure : {"armax", "oe", "bj"}
        Model structure.
    orders : PemOrders, optional
        Orders and delays [samples at the working rate] for every run.
    arx_orders : (na, nb_e, nb_x, nk_e, nk_x), optional
        ARX orders of Eq. (12) to build the structure's orders around.
    criterion : {"fpe", "aic", "mdl"}
        Criterion of the ARX order search (Sec. IV.A) when no orders are given.
    grid : ArxGrid, optional
        Candidates of that search.
    average, omega, resample_to, max_input_omega, max_lag
        As for :func:`~identification.arx.arx_identify` (Sec. III.D averaging, FRF
        frequencies [rad/s], new rate [Hz], input band [rad/s], whiteness lags [samples]).
    max_nfev : int
        Limit of residual evaluations per run.

    Returns
    -------
    FrequencyResponseEstimate
        A run whose model is not usable is not returned as an estimate: its ``Hpe``,
        ``Hpx`` and standard deviations are NaN and ``flags`` say why, per run and frequency:
        ``"unstable"`` (roots of ``A``, ``C`` or ``F`` on or outside the unit circle: the
        simulation or the predictor diverges; the same rule as the ARX path of
        :func:`identification.pipeline.identify`) and ``"at_evaluation_limit"`` (the
        minimisation stopped at ``max_nfev`` evaluations: not a minimum). ``settings`` holds
        ``stable``, ``at_evaluation_limit`` and ``usable`` per run.
    """
    s = _check_structure(structure)
    criterion = check_criterion(criterion)
    ep, w, settings = prepare_episode(episode, average, resample_to, max_input_omega, omega)
    settings["structure"] = s
    fits = [
        _fit_run(ep.run(i), w, s, orders, arx_orders, grid, criterion, max_lag, max_nfev)
        for i in range(ep.n_runs)
    ]
    one = ep.u.ndim == 1

    def pick(key: str) -> Any:
        values = [f[key] for f in fits]
        return values[0] if one else values

    def stack(key: str) -> Any:
        return pick(key) if one else np.array(pick(key))

    def stack_std(key: str) -> Any:
        values = [f["stds"][key] for f in fits]
        return values[0] if one else np.array(values)

    wts = pick("whiteness")
    std_arr = {k: stack_std(k) for k in fits[0]["stds"]}
    unstable = ~np.array([f["stable"] for f in fits])
    at_limit = np.array([f["at_evaluation_limit"] for f in fits])
    bad = unstable | at_limit
    settings.update(
        to_jsonable(
            {
                "orders": pick("orders"),
                "vaf_percent": pick("vaf"),
                "vaf_of": "simulated output u_sim = Be/(AF) e + Bx/(AF) x' (Eq. A3) with "
                "least-squares initial conditions, not the one-step prediction",
                "noise_variance": pick("noise_variance"),
                "converged": pick("converged"),
                "stable": pick("stable"),
                "at_evaluation_limit": pick("at_evaluation_limit"),
                "usable": (not bool(bad[0])) if one else (~bad).tolist(),
                "whiteness": wts if one else {k: [d[k] for d in wts] for k in wts[0]},
            }
        )
    )
    est = FrequencyResponseEstimate(
        omega=w, Hpe=stack("Hpe"), Hpx=stack("Hpx"), method=s, settings=settings, **std_arr
    )
    return est.mark_runs("unstable", unstable).mark_runs("at_evaluation_limit", at_limit)


def _fit_run(
    r: Episode,
    w: NDArray[np.float64],
    structure: str,
    orders: PemOrders | None,
    arx_orders: ArxOrders | Sequence[int] | None,
    grid: ArxGrid | None,
    criterion: str,
    max_lag: int,
    max_nfev: int,
) -> dict[str, Any]:
    """One run of :func:`pem_identify`: orders, fit, FRFs, VAF, whiteness and usability."""
    if orders is None:
        if arx_orders is None:
            arx_orders = arx_order_search(
                r.u, r.e, r.x, r.dt, grid=grid, criterion=criterion
            ).orders
        orders = PemOrders.for_structure(structure, arx_orders)
    m = pem_fit(r.u, r.e, r.x, r.dt, structure, orders, max_nfev=max_nfev)
    Hpe, Hpx = m.frf(w)
    polys = [m.A, m.C, m.F]
    stable = all(np.all(np.abs(np.roots(c)) < 1) for c in polys if np.size(c) > 1)
    residuals = m.residuals(r.u, r.e, r.x)[orders.max_lag :]
    return {
        "Hpe": Hpe,
        "Hpx": Hpx,
        "stds": m.frf_std(w),
        "vaf": float(simulated_vaf(r.u, m.simulate(r.e, r.x, r.u))),
        "orders": orders.to_dict(),
        "noise_variance": m.noise_variance,
        "whiteness": whiteness_test(residuals, max_lag).to_dict(),
        "converged": m.success,
        "stable": bool(stable),
        "at_evaluation_limit": bool(m.nfev >= max_nfev),
    }
