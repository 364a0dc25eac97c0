r"""MISO ARX identification of the pilot's error and state responses (seed paper Sec. IV).

The pilot's control ``u`` is modelled from the measured error ``e`` and state ``x``:

.. math::

    A(q)\, u(t) = B_e(q)\, q^{-n_{k,e}} e(t) + B_x(q)\, q^{-n_{k,x}} x'(t) + n_w(t)
    \qquad \text{Eq. (12)}

    A(q) = 1 + a_1 q^{-1} + \dots + a_{n_a} q^{-n_a}, \qquad
    B_{e,x}(q) = b_1 + b_2 q^{-1} + \dots + b_{n_b} q^{-n_b + 1}

with ``nw`` white noise, so that the remnant model is ``1/A``; ``x' = -x`` (the loop of
Eq. (1) is ``U = Hpe E - Hpx X + N``), so that ``Bx/A`` is ``Hpx`` with the paper's sign. The
frequency responses, Eqs. (13)-(14), and their variance, Eqs. (16)-(18), are those of every
polynomial model (:mod:`~identification.polynomial`).

* :func:`arx_fit` -- least squares by QR (never the normal equations), one run or a batch of
  runs at once with a batched QR; returns an :class:`ArxModel` with the parameter covariance
  ``P = sigma^2 (Phi^T Phi)^{-1}`` computed as ``sigma^2 R^{-1} R^{-T}`` from the QR factor;
* :func:`arx_identify` -- episode in, :class:`~identification.frf.FrequencyResponseEstimate`
  out: preprocessing, order search, fit, FRFs, VAF (Eq. A3) and a whiteness test.

The other steps live in their own modules: :mod:`~identification.orders` (:class:`ArxOrders`),
:mod:`~identification.order_search` (FPE/AIC/MDL, Sec. IV.A),
:mod:`~identification.preprocessing` (anti-aliasing and resampling, Sec. IV.D),
:mod:`~identification.polynomial` (Eqs. 13-18), :mod:`~identification.whiteness` (Ljung-Box)
and :mod:`~identification.pem` (ARMAX, OE, Box-Jenkins). Their public names are re-exported
here, where they were defined before the split.

References
----------
.. [1] Nieuwenhuizen, F. M., Zaal, P. M. T., Mulder, M., van Paassen, M. M. and Mulder, J. A.,
   "Modeling Human Multichannel Perception and Control Using Linear Time-Invariant Models",
   J. Guidance, Control, and Dynamics 31(4), 2008, doi:10.2514/1.32307 (the seed paper).
.. [2] Ljung, L., *System Identification: Theory for the User*, 2nd ed., Prentice Hall, 1999
   (ARX least squares Sec. 7.3, Sec. 10.1).
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.checks import check_dt
from identification.episode import Episode
from identification.frf import FrequencyResponseEstimate
from identification.jsonio import to_jsonable
from identification.metrics import vaf
from identification.order_search import (
    CRITERIA,
    ArxGrid,
    OrderSearch,
    arx_order_search,
    check_criterion,
    information_criterion,
)
from identification.orders import ArxOrders, OrderError, check_orders, check_record_length
from identification.paper import PAPER_MAX_INPUT_OMEGA, RECOMMENDED_ORDERS, RECOMMENDED_RATE
from identification.polynomial import PolynomialModel, check_signals, frf_variance
from identification.preprocessing import (
    input_omega,
    prepare_episode,
    resample_episode,
    resample_signals,
)
from identification.tsqr import lagged_r, lstsq_from_r
from identification.whiteness import WhitenessTest, whiteness_test

# Defined here: ArxModel, arx_fit, arx_identify, simulated_vaf. The other names are
# re-exported: they were defined here before the split into one module per concept, and the
# study, compare, notebooks and benchmarks import them from identification.arx.
__all__ = [
    "CRITERIA",
    "PAPER_MAX_INPUT_OMEGA",
    "RECOMMENDED_ORDERS",
    "RECOMMENDED_RATE",
    "ArxGrid",
    "ArxModel",
    "ArxOrders",
    "OrderSearch",
    "PemModel",
    "PemOrders",
    "WhitenessTest",
    "arx_fit",
    "arx_identify",
    "arx_order_search",
    "frf_variance",
    "input_omega",
    "pem_fit",
    "pem_identify",
    "resample_episode",
    "resample_signals",
    "simulated_vaf",
    "vaf",
    "whiteness_test",
]

if TYPE_CHECKING:
    from identification.pem import PemModel, PemOrders, pem_fit, pem_identify

#: Names of :mod:`identification.pem`, re-exported on first use: pem builds on this module
#: (its models start from an ARX fit), so importing it here at load time would be a cycle.
_FROM_PEM = ("PemModel", "PemOrders", "pem_fit", "pem_identify")


def __getattr__(name: str) -> Any:
    if name in _FROM_PEM:
        return getattr(importlib.import_module("identification.pem"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _columns(o: ArxOrders) -> list[tuple[int, int, float]]:
    """The columns of :func:`_regression` as ``(signal, lag, sign)`` of ``(u, e, x)`` for
    :func:`~identification.tsqr.lagged_r` (``x' = -x``, so the state's sign is -1)."""
    return (
        [(0, L, -1.0) for L in range(1, o.na + 1)]
        + [(1, L, 1.0) for L in range(o.nk_e, o.nk_e + o.nb_e)]
        + [(2, L, -1.0) for L in range(o.nk_x, o.nk_x + o.nb_x)]
        + [(0, 0, 1.0)]
    )


def _regression(
    u: NDArray[np.float64],
    e: NDArray[np.float64],
    xm: NDArray[np.float64],
    o: ArxOrders,
    t0: int,
) -> NDArray[np.float64]:
    r"""The ARX regression matrix ``[Phi | y]`` of Eq. (12) from sample ``t0`` on.

    Row ``t``:

    .. math::

        [-u(t-1) \dots -u(t-n_a),\; e(t-n_{k,e}) \dots e(t-n_{k,e}-n_{b,e}+1),\;
         x'(t-n_{k,x}) \dots x'(t-n_{k,x}-n_{b,x}+1) \;|\; u(t)]

    so that ``theta = [a_1..a_na, be_1..be_nbe, bx_1..bx_nbx]``. Shape (..., N, p + 1); the
    array is filled column by column in a column-major layout (a transposed view), the fast
    way to write lagged copies. The fit never assembles it (:func:`arx_fit` factors each run's
    regression as it builds it, :func:`~identification.tsqr.lagged_r`, from the columns of
    :func:`_columns`); :meth:`ArxModel.residuals` uses it.
    """
    n = u.shape[-1]
    out = np.empty((*u.shape[:-1], o.n_params + 1, n - t0))
    j = 0
    for s, lags, sign in (
        (u, range(1, o.na + 1), -1.0),
        (e, range(o.nk_e, o.nk_e + o.nb_e), 1.0),
        (xm, range(o.nk_x, o.nk_x + o.nb_x), 1.0),
    ):
        for L in lags:
            np.multiply(s[..., t0 - L : n - L], sign, out=out[..., j, :])
            j += 1
    out[..., j, :] = u[..., t0:]
    return np.swapaxes(out, -1, -2)


@dataclass(frozen=True, eq=False)
class ArxModel(PolynomialModel):
    r"""A MISO ARX model, Eq. (12), estimated by least squares (one run or a batch of runs).

    Attributes
    ----------
    na, nb_e, nb_x, nk_e, nk_x : int
        Orders and input delays [samples] (see :class:`ArxOrders`).
    dt : float
        Sample time [s].
    theta : ndarray, shape (..., p)
        ``[a_1..a_na, be_1..be_nbe, bx_1..bx_nbx]``, ``p = na + nb_e + nb_x``; the ``bx``
        belong to the input ``x' = -x``. A leading runs axis for a batch fit.
    P : ndarray, shape (..., p, p)
        Parameter covariance ``sigma^2 (Phi^T Phi)^{-1}``, computed as
        ``sigma^2 R^{-1} R^{-T}`` from the triangular QR factor ``R`` of ``Phi``.
    noise_variance : ndarray or float
        ``sigma^2 = RSS / (N - p)``, variance of ``nw`` [control unit^2].
    n_samples : int
        Number ``N`` of equations (samples after the longest lag).
    loss : ndarray or float
        ``RSS / N``, mean squared one-step prediction error [control unit^2].
    """

    na: int
    nb_e: int
    nb_x: int
    nk_e: int
    nk_x: int
    dt: float
    theta: NDArray[np.float64]
    P: NDArray[np.float64]
    noise_variance: NDArray[np.float64] | float
    n_samples: int
    loss: NDArray[np.float64] | float

    def _blocks(self) -> dict[str, int]:
        return {"a": self.na, "be": self.nb_e, "bx": self.nb_x, "c": 0, "d": 0, "f": 0}

    @property
    def orders(self) -> ArxOrders:
        """``(na, nb_e, nb_x, nk_e, nk_x)``."""
        return ArxOrders(self.na, self.nb_e, self.nb_x, self.nk_e, self.nk_x)

    @property
    def n_params(self) -> int:
        """Number of estimated coefficients."""
        return self.na + self.nb_e + self.nb_x

    @property
    def n_runs(self) -> int | None:
        """Runs of a batch fit, ``None`` for a single model."""
        return None if self.theta.ndim == 1 else int(self.theta.shape[0])

    @property
    def std(self) -> NDArray[np.float64]:
        """Standard errors of ``theta`` (square roots of the diagonal of ``P``)."""
        return np.sqrt(np.diagonal(self.P, axis1=-2, axis2=-1))

    def criterion(self, name: str = "fpe") -> NDArray[np.float64] | float:
        """Order-selection criterion of this fit (:func:`information_criterion`, Sec. IV.A).

        Parameters
        ----------
        name : {"fpe", "aic", "mdl"}
            The criterion.
        """
        v = information_criterion(name, np.asarray(self.loss), self.n_params, self.n_samples)
        return float(v) if np.ndim(v) == 0 else v

    def run(self, i: int) -> ArxModel:
        """Run ``i`` of a batch fit as a single model.

        Parameters
        ----------
        i : int
            Index of the run.
        """
        if self.theta.ndim == 1:
            raise IndexError("this ARX model is not a batch; it has no runs axis")
        return dataclasses.replace(
            self,
            theta=self.theta[i],
            P=self.P[i],
            noise_variance=float(np.asarray(self.noise_variance)[i]),
            loss=float(np.asarray(self.loss)[i]),
        )

    def residuals(self, u: ArrayLike, e: ArrayLike, x: ArrayLike) -> NDArray[np.float64]:
        """One-step prediction errors ``A u - Be q^-nk_e e - Bx q^-nk_x x'`` of Eq. (12).

        Parameters
        ----------
        u, e, x : array_like, shape (samples,) or (runs, samples)
            Control [control unit], error and state [rad] (``x`` as measured).

        Returns
        -------
        ndarray, shape (..., samples - max_lag)
            Residuals from sample ``max_lag`` on [control unit].
        """
        u_, e_, x_ = check_signals(u, e, x)
        o = self.orders
        slices = self._run_slices(8 * (self.n_params + 1) * u_.shape[-1])
        if slices is not None and u_.ndim == 2:
            return np.concatenate(
                [self._subset(sl).residuals(u_[sl], e_[sl], x_[sl]) for sl in slices]
            )
        reg = _regression(u_, e_, -x_, o, o.max_lag)
        return reg[..., -1] - np.einsum("...np,...p->...n", reg[..., :-1], self.theta)

    def _subset(self, sl: slice) -> ArxModel:
        return dataclasses.replace(
            self,
            theta=self.theta[sl],
            P=self.P[sl],
            noise_variance=np.asarray(self.noise_variance)[sl],
            loss=np.asarray(self.loss)[sl],
        )


def _solve_r(R: NDArray[np.float64], p: int, n_rows: int) -> dict[str, NDArray[np.float64]]:
    """theta, P, sigma^2 and loss from the QR factor ``R`` (..., p+1, p+1) of ``[Phi | y]``."""
    Rp = R[..., :p, :p]
    diag = np.abs(np.diagonal(Rp, axis1=-2, axis2=-1))
    if p and np.any(diag <= 1e-12 * np.max(diag, axis=-1, keepdims=True)):
        raise OrderError(
            "the ARX regression matrix is rank deficient (collinear or constant regressors, "
            "e.g. noise-free data of a system of lower order than the model); "
            "lower the orders or check the signals"
        )
    theta, G, rss = lstsq_from_r(R)
    sigma2 = rss / (n_rows - p)
    P = sigma2[..., None, None] * G
    return {"theta": theta, "P": P, "noise_variance": sigma2, "loss": rss / n_rows}


def arx_fit(
    u: ArrayLike, e: ArrayLike, x: ArrayLike, dt: float, orders: ArxOrders | Sequence[int]
) -> ArxModel:
    r"""Least-squares MISO ARX model of Eq. (12) for fixed orders and delays.

    The regression ``y = Phi theta + nw`` (rows as in :func:`_regression`, from the first
    sample at which every lag exists) is solved through the QR factorisation
    ``[Phi | y] = Q R`` (compiled Householder QR of the regression built run by run,
    :func:`~identification.tsqr.lagged_r`, equal to LAPACK's QR of the assembled matrix to
    rounding): ``theta = R_11^{-1} r_12``, residual sum of squares
    ``r_22^2``, and ``P = sigma^2 R_11^{-1} R_11^{-T}`` by triangular solves
    (:func:`~identification.tsqr.lstsq_from_r`; Ljung 1999, Sec. 10.1); the normal equations
    are never formed and ``Q`` is never stored.

    .. math::

        \Phi = \begin{bmatrix}
            -u(t_0-1) & \cdots & -u(t_0-n_a) & e(t_0-n_{k,e}) & \cdots
                & x'(t_0-n_{k,x}-n_{b,x}+1) \\
            \vdots & & & & & \vdots \\
            -u(N-2) & \cdots & -u(N-1-n_a) & e(N-1-n_{k,e}) & \cdots
                & x'(N-n_{k,x}-n_{b,x})
        \end{bmatrix}, \quad
        y = \begin{bmatrix} u(t_0) \\ \vdots \\ u(N-1) \end{bmatrix}

    Parameters
    ----------
    u : array_like, shape (samples,) or (runs, samples)
        Pilot control [control unit].
    e : array_like, same shape
        Tracking error [rad].
    x : array_like, same shape
        Controlled-element output (roll angle) [rad], as measured; the model input is ``-x``.
    dt : float
        Sample time [s].
    orders : ArxOrders or sequence of 5 int
        ``(na, nb_e, nb_x, nk_e, nk_x)`` of Eq. (12) [delays in samples]. For the paper's data
        at 10 Hz, :data:`identification.paper.RECOMMENDED_ORDERS`.

    Examples
    --------
    A first-order process ``u(t) = 0.5 u(t-1) + 2 e(t-1) - 1 x(t-2) + nw(t)``:

    >>> import scipy.signal
    >>> rng = np.random.default_rng(0)
    >>> e, x, nw = rng.standard_normal((3, 2000))
    >>> u = scipy.signal.lfilter([0, 2], [1, -0.5], e) + scipy.signal.lfilter(
    ...     [0, 0, 1], [1, -0.5], -x) + scipy.signal.lfilter([1], [1, -0.5], 0.1 * nw)
    >>> m = arx_fit(u, e, x, dt=0.1, orders=(1, 1, 1, 1, 2))
    >>> np.round(m.theta, 1)  # [a1, be1, bx1]: A = 1 - 0.5 q^-1, Be = 2, Bx = 1 (for -x)
    array([-0.5,  2. ,  1. ])

    Returns
    -------
    ArxModel
        For 2-D signals a batch model (leading runs axis on ``theta``, ``P``, ...). The runs
        are fitted separately, each run's regression built and factored in a cache-resident
        buffer (:func:`~identification.tsqr.lagged_r`): 10,000 runs of 800 samples with the
        study's orders (5, 8, 8, 4, 3) in about 1.5 s on one (shared) core
        (``benchmarks/bench_arx.py``).

    Raises
    ------
    SignalError
        For non-finite, constant or mismatched signals.
    OrderError
        For invalid orders, more parameters than equations or a rank-deficient regression.
    """
    u_, e_, x_ = check_signals(u, e, x)
    dt = check_dt(dt)
    o = check_orders(orders)
    t0 = o.max_lag
    p = o.n_params
    N = check_record_length(f"ARX orders {tuple(o)}", p, t0, u_.shape[-1])
    R = lagged_r(tuple(s.reshape(-1, s.shape[-1]) for s in (u_, e_, x_)), _columns(o), t0)
    sol = _solve_r(R, p, N)
    if u_.ndim == 1:
        sol = {k: (float(v[0]) if np.ndim(v) == 1 else v[0]) for k, v in sol.items()}
    return ArxModel(*o, dt=dt, n_samples=N, **sol)


def simulated_vaf(u: ArrayLike, u_sim: ArrayLike) -> NDArray[np.float64] | float:
    """VAF of Eq. (A3) [%] of a simulated output, ``-inf`` for a run whose simulation diverged.

    :func:`identification.metrics.vaf` over the last axis, except that a run whose simulated
    output is not finite (an unstable model) gets ``-inf`` instead of an error, so that one
    bad run of a batch does not stop it.

    Parameters
    ----------
    u : array_like, shape (..., samples)
        Measured control [control unit].
    u_sim : array_like, same shape
        Simulated model output (:meth:`~identification.polynomial.PolynomialModel.simulate`),
        not the one-step prediction [control unit].
    """
    u_ = np.asarray(u, dtype=float)
    s = np.asarray(u_sim, dtype=float)
    finite = np.all(np.isfinite(s), axis=-1)
    out = np.asarray(vaf(u_, np.where(finite[..., None], s, 0.0)), dtype=float)
    out = np.where(finite, out, -np.inf)
    return float(out) if out.ndim == 0 else out


class _RunFits(NamedTuple):
    """What :func:`arx_identify` reports of its fit(s), the arrays with a runs axis or not."""

    Hpe: NDArray[np.complex128]
    Hpx: NDArray[np.complex128]
    stds: dict[str, NDArray[np.float64]]
    u_sim: NDArray[np.float64]
    criterion_value: Any
    noise_variance: Any
    n_samples: Any
    whiteness: dict[str, Any]
    settings: dict[str, Any]


def _fit_fixed(
    ep: Episode, w: NDArray[np.float64], orders: Any, criterion: str, max_lag: int
) -> _RunFits:
    """Fixed orders: one (batch) model, every run in the batched QR."""
    u, e, x = ep.u, ep.e, ep.x
    m = arx_fit(u, e, x, ep.dt, orders)
    Hpe, Hpx = m.frf(w)
    return _RunFits(
        Hpe=Hpe,
        Hpx=Hpx,
        stds=m.frf_std(w),
        u_sim=m.simulate(e, x, u),
        criterion_value=m.criterion(criterion),
        noise_variance=m.noise_variance,
        n_samples=m.n_samples,
        whiteness=whiteness_test(m.residuals(u, e, x), max_lag).to_dict(),
        settings={"orders": m.orders.to_dict()},
    )


def _fit_searched(
    ep: Episode, w: NDArray[np.float64], grid: ArxGrid | None, criterion: str, max_lag: int
) -> _RunFits:
    """Orders searched run by run; each run is fitted with its own orders."""
    runs = [ep.run(i) for i in range(ep.n_runs)]
    searches = [
        arx_order_search(r.u, r.e, r.x, ep.dt, grid=grid, criterion=criterion) for r in runs
    ]
    models = [arx_fit(r.u, r.e, r.x, ep.dt, s.orders) for r, s in zip(runs, searches, strict=True)]
    pairs = list(zip(models, runs, strict=True))
    fr = [m.frf(w) for m in models]
    st = [m.frf_std(w) for m in models]
    wt = [whiteness_test(m.residuals(r.u, r.e, r.x), max_lag).to_dict() for m, r in pairs]
    one = ep.u.ndim == 1

    def pick(values: list[Any]) -> Any:
        return values[0] if one else np.array(values)

    whiteness = wt[0] if one else {k: [d[k] for d in wt] for k in wt[0]}
    whiteness.update({k: wt[0][k] for k in ("test", "max_lag", "alpha")})
    od = [s.orders.to_dict() for s in searches]
    return _RunFits(
        Hpe=pick([f[0] for f in fr]),
        Hpx=pick([f[1] for f in fr]),
        stds={k: pick([s[k] for s in st]) for k in st[0]},
        u_sim=pick([m.simulate(r.e, r.x, r.u) for m, r in pairs]),
        criterion_value=pick([s.value for s in searches]),
        noise_variance=pick([m.noise_variance for m in models]),
        n_samples=pick([m.n_samples for m in models]),
        whiteness=whiteness,
        settings={
            "orders": od[0] if one else od,
            "grid": searches[0].grid.to_dict(),
            "criterion_over": "the search's common rows (after the grid's longest lag)",
        },
    )


def arx_identify(
    episode: Episode,
    *,
    orders: ArxOrders | Sequence[int] | None = None,
    criterion: str = "fpe",
    grid: ArxGrid | None = None,
    average: bool = False,
    omega: ArrayLike | None = None,
    resample_to: float | None = None,
    max_input_omega: float | None = None,
    max_lag: int = 25,
) -> FrequencyResponseEstimate:
    """Identify ``Hpe`` and ``Hpx`` of an episode with a MISO ARX model (Sec. IV).

    Steps: optional time-domain averaging of the runs (Sec. III.D / IV.D), optional
    anti-aliasing and resampling (:func:`~identification.preprocessing.resample_episode`),
    order and delay selection (:func:`~identification.order_search.arx_order_search`) unless
    ``orders`` are given, least squares (:func:`arx_fit`, Eq. 12), the FRFs of Eqs. (13)-(14)
    with the standard deviations of Eqs. (16)-(17), the VAF of Eq. (A3) and a residual
    whiteness test.

    For the paper's data use ``resample_to=identification.paper.RECOMMENDED_RATE`` (10 Hz) and
    ``orders=identification.paper.RECOMMENDED_ORDERS``; at the recorded 100 Hz the estimates
    are biased (Sec. IV.D).

    Parameters
    ----------
    episode : Episode
        One or several runs of one condition (``x`` the measured roll angle [rad]; ``-x`` is
        the model input).
    orders : (na, nb_e, nb_x, nk_e, nk_x), optional
        Fixed orders and delays of Eq. (12) [samples at the working rate] for every run. If
        omitted the orders are searched, **separately for every run** (each run gets its own
        orders; the settings then hold lists). For Monte Carlo work give the orders: every run
        is then fitted in one batched QR.
    criterion : {"fpe", "aic", "mdl"}
        Order-selection criterion (Akaike's FPE as in Sec. IV.A).
    grid : ArxGrid, optional
        Candidates of the search; :meth:`ArxGrid.default` at the working sample time.
    average : bool
        Average the runs in the time domain first (one estimate). This divides the remnant
        variance by the number of runs, but the closed-loop bias of the ARX noise model
        (Eq. 15) falls off only very slowly with the remnant level (worst |Hpx| error at
        10 Hz with the paper's recommended orders: 60 % at r = 0.1, 25 % at 1e-2, 14 % at
        1e-4, 0.5 % at 1e-8; a structure with poorly determined directions given 24 forcing
        lines).
    omega : array_like, optional
        Frequencies [rad/s] of the FRFs; by default the episode's input frequencies (both
        forcing functions, sorted): from its definitions, else detected in ``ft`` and ``fd``
        (as FC detects them); a grid only when given.
    resample_to : float, optional
        New sample rate [Hz] (``None``: keep the episode's rate).
    max_input_omega : float, optional
        Highest input frequency [rad/s] that the resampling must keep, for an episode that
        does not carry its forcing-function definitions (see
        :func:`~identification.preprocessing.resample_episode`).
    max_lag : int
        Largest lag of the whiteness test [samples].

    Returns
    -------
    FrequencyResponseEstimate
        ``method="arx"``, ``omega`` ascending; ``Hpe``, ``Hpx`` and the standard deviations
        (``std_phase_*`` in deg) carry a leading runs axis when the signals are
        ``(runs, samples)`` (even for one run) and ``average`` is false. ``settings`` holds
        ``orders`` (dict, or list of dicts per run), ``criterion`` and ``criterion_value``,
        ``vaf_percent`` (Eq. A3 of the *simulated* output, as ``vaf_of`` states; ``None``
        for a run whose simulation diverged), ``noise_variance``, ``whiteness``
        (:meth:`WhitenessTest.to_dict`), ``n_samples``, ``dt``, ``resample_to`` and the
        convention for ``x'``.
    """
    criterion = check_criterion(criterion)
    ep, w, settings = prepare_episode(episode, average, resample_to, max_input_omega, omega)
    settings.update({"criterion": criterion, "orders_fixed": orders is not None})
    if orders is not None:
        fits = _fit_fixed(ep, w, orders, criterion, max_lag)
    else:
        fits = _fit_searched(ep, w, grid, criterion, max_lag)
    settings.update(fits.settings)
    settings.update(
        to_jsonable(
            {
                "criterion_value": fits.criterion_value,
                "vaf_percent": simulated_vaf(ep.u, fits.u_sim),
                "vaf_of": "simulated output u_sim = Be/A e + Bx/A x' (Eq. A3) with "
                "least-squares initial conditions, not the one-step prediction",
                "noise_variance": fits.noise_variance,
                "n_samples": fits.n_samples,
                "whiteness": fits.whiteness,
            }
        )
    )
    return FrequencyResponseEstimate(
        omega=w, Hpe=fits.Hpe, Hpx=fits.Hpx, method="arx", settings=settings, **fits.stds
    )
