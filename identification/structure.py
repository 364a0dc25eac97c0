"""The ARX structure of a condition: orders and delays pooled over its runs, stable models only.

:func:`select_structure` ranks every candidate of the grid by the order-selection criterion
(Akaike's FPE, Nieuwenhuizen et al. (2008), Sec. IV.A), pooled over the runs (the mean of
``log FPE``, one structure for the condition) or per run, and walks down the ranking until a
candidate's least-squares models are stable (all roots of ``A`` inside the unit circle) in
every searched run. A model whose simulated output diverges is never chosen silently: when no
candidate within ``tries`` is stable in every run, the candidate with the most stable runs is
returned and :attr:`StructureChoice.all_stable` is false.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.order_search import ArxGrid, arx_order_search, check_criterion
from identification.orders import ArxOrders

__all__ = ["StructureChoice", "select_structure"]


@dataclass(frozen=True)
class StructureChoice:
    """Result of :func:`select_structure`.

    Attributes
    ----------
    orders : list of ArxOrders
        One per searched run (all equal when pooled).
    pooling : {"pooled", "per-run"}
    criterion : str
    stability : {"stable-only", "any"}
    rank : list of int
        Position of each chosen structure in its criterion ranking (0: the criterion's best;
        larger when better-ranked candidates gave unstable models).
    stable : ndarray of bool
        Whether the chosen structure's model is stable, per searched run.
    rejected : list of dict
        The better-ranked candidates passed over, with how many runs they made unstable
        (at most 20 listed).
    runs_searched : int
    grid : ArxGrid
    """

    orders: list[ArxOrders]
    pooling: str
    criterion: str
    stability: str
    rank: list[int]
    stable: NDArray[np.bool_]
    rejected: list[dict[str, Any]] = field(default_factory=list)
    runs_searched: int = 0
    grid: ArxGrid | None = None

    @property
    def all_stable(self) -> bool:
        """Whether every searched run's model is stable."""
        return bool(np.all(self.stable))

    @property
    def pooled_orders(self) -> ArxOrders:
        """The condition's structure (the first run's when per run)."""
        return self.orders[0]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record."""
        pooled = self.pooling == "pooled"
        return {
            "orders": list(self.orders[0]._asdict().values())
            if pooled
            else [list(o) for o in self.orders],
            "orders_names": list(ArxOrders._fields),
            "pooling": self.pooling,
            "criterion": self.criterion,
            "stability": self.stability,
            "rank": self.rank[0] if pooled else self.rank,
            "runs_searched": self.runs_searched,
            "stable_in_search": int(np.sum(self.stable)),
            "rejected_for_instability": self.rejected,
            "grid": None if self.grid is None else self.grid.to_dict(),
        }


def _stable(u, e, x, dt, orders) -> NDArray[np.bool_]:
    from identification.arx import arx_fit

    model = arx_fit(u, e, x, dt, tuple(orders))
    return np.atleast_1d(model.is_stable())


def _walk(
    ranking: NDArray[np.int64],
    candidates: NDArray[np.int64],
    u: NDArray[np.float64],
    e: NDArray[np.float64],
    x: NDArray[np.float64],
    dt: float,
    tries: int,
) -> tuple[int, NDArray[np.bool_], list[dict[str, Any]]]:
    """First rank whose models are stable in every run of ``u`` (runs, samples)."""
    best_i, best_ok, rejected = 0, None, []
    for r, i in enumerate(ranking[:tries]):
        ok = _stable(u, e, x, dt, candidates[i])
        if ok.all():
            return r, ok, rejected
        if len(rejected) < 20:
            rejected.append({"orders": candidates[i].tolist(), "unstable_runs": int((~ok).sum())})
        if best_ok is None or ok.sum() > best_ok.sum():
            best_i, best_ok = r, ok
    assert best_ok is not None
    return best_i, best_ok, rejected


def select_structure(
    u: NDArray[np.float64],
    e: NDArray[np.float64],
    x: NDArray[np.float64],
    dt: float,
    *,
    grid: ArxGrid,
    criterion: str = "fpe",
    pooling: str = "pooled",
    stability: str = "stable-only",
    tries: int = 200,
) -> StructureChoice:
    """Orders and delays of the MISO ARX model (Eq. 12) for runs of one condition.

    Parameters
    ----------
    u, e, x : ndarray, shape (runs, samples)
        Control [control unit], error and state [rad] at the working rate.
    dt : float
        Working sample time [s].
    grid : ArxGrid
        Candidates (:meth:`ArxGrid.in_seconds`).
    criterion : {"fpe", "aic", "mdl"}
        Selection criterion (Sec. IV.A).
    pooling : {"pooled", "per-run"}
        One structure minimising the mean ``log`` criterion over the runs, or one per run.
    stability : {"stable-only", "any"}
        Walk down the ranking to the first structure whose models are stable in every run
        (``"stable-only"``), or take the criterion's best (``"any"``).
    tries : int
        Most candidates tried per ranking.

    Returns
    -------
    StructureChoice
    """
    crit = check_criterion(criterion)
    u, e, x = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (u, e, x))
    runs = u.shape[0]
    searches = [
        arx_order_search(u[i], e[i], x[i], dt, grid=grid, criterion=crit) for i in range(runs)
    ]
    cands = searches[0].candidates
    # log criterion; ties as OrderSearch.best: fewest parameters first
    n_params = searches[0].n_params
    if pooling == "pooled":
        with np.errstate(divide="ignore", invalid="ignore"):
            total = np.sum([np.log(s.values()) for s in searches], axis=0)
        total = np.where(np.isfinite(total), total, np.inf)
        ranking = np.lexsort((n_params, total))
        if stability == "stable-only":
            r, ok, rejected = _walk(ranking, cands, u, e, x, dt, tries)
        else:
            r, ok, rejected = 0, _stable(u, e, x, dt, cands[ranking[0]]), []
        orders = ArxOrders(*(int(k) for k in cands[ranking[r]]))
        return StructureChoice(
            orders=[orders] * runs,
            pooling="pooled",
            criterion=crit,
            stability=stability,
            rank=[r] * runs,
            stable=ok,
            rejected=rejected,
            runs_searched=runs,
            grid=grid,
        )
    orders_l, rank_l, ok_l, rej_l = [], [], [], []
    for i, s in enumerate(searches):
        v = s.values()
        ranking = np.lexsort((n_params, np.where(np.isfinite(v), v, np.inf)))
        sl = slice(i, i + 1)
        if stability == "stable-only":
            r, ok, rejected = _walk(ranking, cands, u[sl], e[sl], x[sl], dt, tries)
        else:
            r, ok, rejected = 0, _stable(u[sl], e[sl], x[sl], dt, cands[ranking[0]]), []
        orders_l.append(ArxOrders(*(int(k) for k in cands[ranking[r]])))
        rank_l.append(r)
        ok_l.append(bool(ok[0]))
        rej_l.extend({"run": i, **d} for d in rejected[:3])
    return StructureChoice(
        orders=orders_l,
        pooling="per-run",
        criterion=crit,
        stability=stability,
        rank=rank_l,
        stable=np.array(ok_l),
        rejected=rej_l[:20],
        runs_searched=runs,
        grid=grid,
    )
