r"""Orders and delays of the MISO ARX model by Akaike's FPE, AIC or MDL (seed paper Sec. IV.A).

* :class:`ArxGrid` -- the candidate orders and delays, with a physically motivated default;
* :func:`arx_order_search` -- every candidate's loss from one QR factorisation of the full
  regression matrix, and the candidate that minimises the criterion (:class:`OrderSearch`);
* :func:`information_criterion` -- FPE, AIC and MDL of a fit (:data:`CRITERIA`).

References
----------
.. [1] Ljung, L., *System Identification: Theory for the User*, 2nd ed., Prentice Hall, 1999,
   Sec. 16.4 (FPE, AIC, MDL).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.checks import SignalError, check_dt
from identification.errors import InputError
from identification.orders import (
    ARX_ORDER_MINIMA,
    ArxOrders,
    OrderError,
    check_int_range,
    check_record_length,
)
from identification.polynomial import check_signals
from identification.tsqr import tsqr_r

__all__ = [
    "CRITERIA",
    "ArxGrid",
    "OrderSearch",
    "arx_order_search",
    "check_criterion",
    "information_criterion",
]

#: Order-selection criteria of :func:`arx_order_search` (Ljung 1999, Sec. 16.4).
CRITERIA: tuple[str, ...] = ("fpe", "aic", "mdl")


def check_criterion(criterion: str) -> str:
    """``criterion`` in lower case, checked to be one of :data:`CRITERIA`.

    Parameters
    ----------
    criterion : str
        ``"fpe"`` (Akaike's final prediction error, Sec. IV.A), ``"aic"`` or ``"mdl"``.

    Raises
    ------
    InputError
        For another name.
    """
    c = str(criterion).lower()
    if c not in CRITERIA:
        raise InputError(f"criterion must be one of {CRITERIA}; got {criterion!r}")
    return c


def information_criterion(name: str, loss: ArrayLike, p: ArrayLike, n: int) -> NDArray[np.float64]:
    """FPE, AIC or MDL of a fit with mean squared residual ``loss``, ``p`` parameters, ``n`` rows.

    * FPE ``= V (1 + p/N) / (1 - p/N)`` (Akaike's final prediction error, Sec. IV.A),
    * AIC ``= N ln V + 2 p``,
    * MDL ``= N ln V + p ln N`` (Rissanen; the same as BIC).

    Parameters
    ----------
    name : {"fpe", "aic", "mdl"}
        The criterion (checked by :func:`check_criterion`).
    loss : array_like
        ``V = RSS / N``, the mean squared one-step prediction error [control unit^2].
    p : array_like of int
        Number of estimated coefficients.
    n : int
        Number ``N`` of equations.
    """
    name = check_criterion(name)
    v = np.asarray(loss, dtype=float)
    p = np.asarray(p, dtype=float)
    with np.errstate(divide="ignore"):
        if name == "fpe":
            return v * (1 + p / n) / (1 - p / n)
        if name == "aic":
            return n * np.log(v) + 2 * p
        return n * np.log(v) + p * np.log(n)


@dataclass(frozen=True)
class ArxGrid:
    """Candidate orders and delays for :func:`arx_order_search` [samples].

    Every combination of the five sequences is a candidate. Build the physically motivated
    default for a sample time with :meth:`default`.

    Parameters
    ----------
    na : sequence of int
        Orders of ``A`` (>= 0).
    nb_e, nb_x : sequence of int
        Numbers of ``Be`` and ``Bx`` coefficients (>= 1).
    nk_e, nk_x : sequence of int
        Delays of ``e`` and ``x'`` [samples] (>= 0).
    """

    na: tuple[int, ...]
    nb_e: tuple[int, ...]
    nb_x: tuple[int, ...]
    nk_e: tuple[int, ...]
    nk_x: tuple[int, ...]

    def __post_init__(self) -> None:
        for name, minimum in ARX_ORDER_MINIMA.items():
            object.__setattr__(self, name, check_int_range(name, getattr(self, name), minimum))

    @classmethod
    def default(cls, dt: float) -> ArxGrid:
        """The default grid at sample time ``dt`` [s].

        * ``na, nb_e, nb_x`` in 1..8: the pilot model of Fig. 5 is about fifth order (lead,
          second-order neuromuscular system, canal lead-lag, a double differentiation in
          ``Hpx``); ``A`` needs a few more coefficients to approximate the remnant shape
          (Eq. 21 is not ``1/A``) and ``B`` a few more to interpolate a fractional delay. At
          10 Hz the noise-free FRFs need ``nb = 8`` to come within 1 %, and on the paper's
          data FPE then finds its minimum inside the grid (with 1..6 it sits on the edge).
        * ``nk_e, nk_x``: delays from 0.10 s to 0.40 s, covering the human visual and
          vestibular delays (Table 1: 0.32 s and 0.29 s, published ranges ~0.15-0.35 s), in
          steps of ``max(dt, 0.03 s)`` so the grid stays about the same size at high rates
          (the ``B`` polynomials interpolate between the grid's delays). At 10 Hz: 1..4
          samples; at 100 Hz: 10..40 in steps of 3.

        Parameters
        ----------
        dt : float
            Sample time [s].
        """
        return cls.in_seconds(dt)

    @classmethod
    def in_seconds(
        cls,
        dt: float,
        *,
        max_order: int = 8,
        delay_min: float = 0.10,
        delay_max: float = 0.40,
        delay_step: float = 0.03,
    ) -> ArxGrid:
        """A grid whose delays are given in seconds, so that it means the same at any rate.

        Orders ``1 .. max_order``; delays from ``ceil(delay_min / dt)`` to
        ``ceil(delay_max / dt)`` samples in steps of ``max(1, round(delay_step / dt))``
        samples (at coarse rates every sample). :meth:`default` is this grid with its
        defaults.

        Parameters
        ----------
        dt : float
            Sample time [s].
        max_order : int
            Largest ``na``, ``nb_e``, ``nb_x``.
        delay_min, delay_max, delay_step : float
            Delay range and step [s].
        """
        dt = check_dt(dt)
        step = max(1, round(delay_step / dt))
        # ceil, not floor: no delay shorter than delay_min. In closed loop a delay under the
        # pilot's lets the model explain u by the plant's response to it (x follows u through
        # Hc within a sample or two); with floor, 0.10 s became 1 sample = 0.067 s at 15 Hz
        # and lab-style trials (60 Hz, 20 s period) gave unstable, plant-inverse models there.
        lo = max(0, math.ceil(delay_min / dt - 1e-9))
        hi = max(lo, math.ceil(delay_max / dt - 1e-9))
        delays = tuple(range(lo, hi + 1, step))
        orders = tuple(range(1, int(max_order) + 1))
        return cls(na=orders, nb_e=orders, nb_x=orders, nk_e=delays, nk_x=delays)

    @property
    def size(self) -> int:
        """Number of candidate models."""
        return len(self.na) * len(self.nb_e) * len(self.nb_x) * len(self.nk_e) * len(self.nk_x)

    @property
    def max_lag(self) -> int:
        """Longest lag of any candidate [samples]."""
        return max(
            max(self.na), max(self.nk_e) + max(self.nb_e) - 1, max(self.nk_x) + max(self.nb_x) - 1
        )

    @property
    def max_params(self) -> int:
        """Largest number of coefficients of any candidate."""
        return max(self.na) + max(self.nb_e) + max(self.nb_x)

    def check(self, n_samples: int) -> None:
        """Raise :class:`OrderError` if the grid does not fit a record of ``n_samples``.

        Parameters
        ----------
        n_samples : int
            Length of the record [samples].
        """
        check_record_length("ARX grid", self.max_params, self.max_lag, n_samples)

    def to_dict(self) -> dict[str, list[int]]:
        """Plain-Python representation (JSON-ready)."""
        return {f.name: list(getattr(self, f.name)) for f in dataclasses.fields(self)}


@dataclass(frozen=True, eq=False)
class OrderSearch:
    """Result of :func:`arx_order_search`: every candidate with its loss and criteria.

    Attributes
    ----------
    orders : ArxOrders
        The candidate with the smallest ``criterion``.
    criterion : str
        ``"fpe"``, ``"aic"`` or ``"mdl"``.
    value : float
        Its criterion value.
    candidates : ndarray of int, shape (K, 5)
        ``(na, nb_e, nb_x, nk_e, nk_x)`` of every candidate.
    loss : ndarray, shape (K,)
        Mean squared one-step prediction error ``RSS / N`` [control unit^2].
    n_samples : int
        Number of equations ``N``, the same for all candidates (rows after the grid's
        longest lag) so that the criteria compare like with like.
    grid : ArxGrid
        The grid searched.
    """

    orders: ArxOrders
    criterion: str
    value: float
    candidates: NDArray[np.int64]
    loss: NDArray[np.float64]
    n_samples: int
    grid: ArxGrid

    @property
    def n_params(self) -> NDArray[np.int64]:
        """Number of coefficients of every candidate."""
        return self.candidates[:, :3].sum(axis=1)

    def values(self, criterion: str | None = None) -> NDArray[np.float64]:
        """Criterion values of every candidate (:func:`information_criterion`, Sec. IV.A).

        Parameters
        ----------
        criterion : {"fpe", "aic", "mdl"}, optional
            The criterion; by default the one searched.
        """
        c = self.criterion if criterion is None else criterion
        return information_criterion(c, self.loss, self.n_params, self.n_samples)

    def best(self, criterion: str | None = None) -> ArxOrders:
        """The orders minimising ``criterion`` (ties: fewest parameters, then first found).

        Parameters
        ----------
        criterion : {"fpe", "aic", "mdl"}, optional
            The criterion; by default the one searched.
        """
        v = self.values(criterion)
        i = np.lexsort((self.n_params, v))[0]
        return ArxOrders(*(int(k) for k in self.candidates[i]))


def _lags(s: NDArray[np.float64], lags: Iterable[int], t0: int) -> NDArray[np.float64]:
    """Columns ``s[..., t - L]`` for ``t = t0 .. n-1``, one per lag ``L``: (..., n - t0, len)."""
    n = s.shape[-1]
    return np.stack([s[..., t0 - L : n - L] for L in lags], axis=-1)


def arx_order_search(
    u: ArrayLike,
    e: ArrayLike,
    x: ArrayLike,
    dt: float,
    *,
    grid: ArxGrid | None = None,
    criterion: str = "fpe",
) -> OrderSearch:
    r"""Orders and delays of the MISO ARX model, Eq. (12), by FPE, AIC or MDL (Sec. IV.A).

    Fast subset least squares: the full regression matrix ``X = [Phi_full | y]`` holding
    every lagged column any candidate uses is QR-factored once, ``X = Q R``. A candidate is a
    subset of columns, ``X[:, c] = Q R[:, c]``, so its residual is that of the small problem
    ``R[:, c] theta ~ R[:, y]`` of ``p_full + 1`` rows (``Q`` is orthonormal). The candidates
    are stacked and solved with one batched ``numpy.linalg.qr`` per group of equal size, with
    the ``A`` lags placed last so that one factorisation yields the residual of every ``na``
    (the residual of the first ``k`` columns is the norm of the rotated ``y`` below row
    ``k``). All candidates use the same ``N`` rows (after the grid's longest lag).

    Parameters
    ----------
    u, e, x : array_like, shape (samples,)
        One run: control [control unit], error [rad], state [rad] (the model input is ``-x``).
    dt : float
        Sample time [s] (used for the default grid).
    grid : ArxGrid, optional
        Candidates; :meth:`ArxGrid.default` for ``dt`` if omitted.
    criterion : {"fpe", "aic", "mdl"}
        Selection criterion (:func:`information_criterion`): Akaike's final prediction error
        as in Sec. IV.A, AIC or MDL; all three remain available through
        :meth:`OrderSearch.best`.

    Returns
    -------
    OrderSearch

    Raises
    ------
    OrderError
        If the grid needs longer lags or more parameters than the record has samples, or no
        candidate has independent regressors.
    SignalError
        For invalid signals or more than one run.
    """
    u_, e_, x_ = check_signals(u, e, x)
    if u_.ndim != 1:
        raise SignalError(
            f"arx_order_search takes one run of shape (samples,); got {u_.shape}. "
            "Search run by run or average the runs first"
        )
    dt = check_dt(dt)
    crit = check_criterion(criterion)
    grid = ArxGrid.default(dt) if grid is None else grid
    if not isinstance(grid, ArxGrid):
        raise TypeError(f"grid must be an ArxGrid; got {type(grid).__name__}")
    grid.check(u_.size)
    candidates, loss, n_rows = _subset_losses(u_, e_, -x_, grid)
    if not np.any(np.isfinite(loss) & (loss > 0)):
        raise OrderError(
            "every ARX candidate of the grid has dependent regressors or fits exactly; "
            "the signals do not excite the grid's orders (give smaller orders)"
        )
    result = OrderSearch(
        orders=ArxOrders(0, 1, 1, 0, 0),
        criterion=crit,
        value=0.0,
        candidates=candidates,
        loss=loss,
        n_samples=n_rows,
        grid=grid,
    )
    best = result.best()
    i = int(np.flatnonzero(np.all(candidates == np.asarray(best), axis=1))[0])
    return dataclasses.replace(result, orders=best, value=float(result.values()[i]))


def _subset_losses(
    u: NDArray[np.float64], e: NDArray[np.float64], xm: NDArray[np.float64], grid: ArxGrid
) -> tuple[NDArray[np.int64], NDArray[np.float64], int]:
    """Candidates (K, 5), their losses ``RSS / N`` (K,) and ``N``, by the subset QR.

    See :func:`arx_order_search`; ``xm`` is the model input ``x' = -x``. A candidate whose
    columns are (numerically) dependent is over-parameterised (e.g. noise-free data of a
    lower-order system): it gets the loss ``inf`` and is never chosen.
    """
    t0 = grid.max_lag
    N = u.size - t0
    na_max = max(grid.na)
    le = np.arange(min(grid.nk_e), max(grid.nk_e) + max(grid.nb_e))
    lx = np.arange(min(grid.nk_x), max(grid.nk_x) + max(grid.nb_x))
    full = np.concatenate(
        [_lags(e, le, t0), _lags(xm, lx, t0), -_lags(u, range(1, na_max + 1), t0), u[t0:, None]],
        axis=-1,
    )
    R = tsqr_r(full)
    iy = full.shape[1] - 1
    ia = np.arange(le.size + lx.size, le.size + lx.size + na_max)
    na_sel = np.asarray(grid.na)
    nke = np.repeat(grid.nk_e, len(grid.nk_x))
    nkx = np.tile(grid.nk_x, len(grid.nk_e))
    G = nke.size
    cands: list[NDArray[np.int64]] = []
    losses: list[NDArray[np.float64]] = []
    for nbe in grid.nb_e:
        for nbx in grid.nb_x:
            ce = (nke - le[0])[:, None] + np.arange(nbe)
            cx = le.size + (nkx - lx[0])[:, None] + np.arange(nbx)
            cols = np.concatenate(
                [ce, cx, np.broadcast_to(ia, (G, na_max)), np.full((G, 1), iy)], axis=1
            )
            Rs = np.linalg.qr(np.moveaxis(R[:, cols], 0, 1), mode="r")  # (G, m, m)
            ry2 = Rs[:, :, -1] ** 2
            # residual with the first k columns: sum of ry^2 over rows k..m-1
            tail = np.cumsum(ry2[:, ::-1], axis=1)[:, ::-1]
            k = nbe + nbx + na_sel
            d = np.abs(np.diagonal(Rs, axis1=1, axis2=2))[:, :-1]
            dependent = np.cumsum(d <= 1e-10 * d.max(axis=1, keepdims=True), axis=1) > 0
            lk = tail[:, k] / N
            lk[dependent[:, k - 1]] = np.inf
            losses.append(lk.ravel())
            block = np.empty((G, na_sel.size, 5), dtype=np.int64)
            block[..., 0] = na_sel
            block[..., 1] = nbe
            block[..., 2] = nbx
            block[..., 3] = nke[:, None]
            block[..., 4] = nkx[:, None]
            cands.append(block.reshape(-1, 5))
    return np.concatenate(cands), np.concatenate(losses), N
