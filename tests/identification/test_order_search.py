"""Order and delay search of the MISO ARX model by FPE, AIC and MDL (seed paper Sec. IV.A).

Known answers: the orders of a simulated ARX process (MDL is consistent), every candidate's
loss from a hand-built ``numpy.linalg.lstsq`` regression, the criteria's formulas at hand-worked
values and the default grid's stated delay range.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from identification.checks import SignalError
from identification.errors import InputError
from identification.order_search import (
    ArxGrid,
    arx_order_search,
    information_criterion,
)
from identification.orders import ArxOrders, OrderError
from identification.paper import RECOMMENDED_ORDERS

DT = 0.1


def test_order_search_returns_the_generating_orders(arx_process, arx_batch) -> None:
    u, e, x = (s[2] for s in arx_batch)
    true = arx_process.orders
    grid = ArxGrid(na=range(6), nb_e=range(1, 6), nb_x=range(1, 6), nk_e=range(6), nk_x=range(6))
    search = arx_order_search(u, e, x, DT, grid=grid, criterion="mdl")
    assert search.orders == true  # MDL is consistent: it finds the true orders
    assert search.candidates.shape == (grid.size, 5)
    for crit in ("fpe", "aic"):
        o = search.best(crit)
        # FPE and AIC may over-fit a little but must contain the true model: every true lag
        # is among the candidate's lags, with at most 3 extra parameters.
        assert o.na >= 3 and o.n_params <= true.n_params + 3
        assert o.nk_e <= 2 and o.nk_e + o.nb_e >= 4
        assert o.nk_x <= 4 and o.nk_x + o.nb_x >= 7
    assert arx_order_search(u, e, x, DT, grid=grid, criterion="fpe").orders == search.best("fpe")


def test_subset_qr_losses_equal_brute_force_least_squares(arx_batch) -> None:
    u, e, x = (s[3] for s in arx_batch)
    grid = ArxGrid(na=(0, 2, 4), nb_e=(1, 3), nb_x=(2, 4), nk_e=(0, 3), nk_x=(1, 5))
    search = arx_order_search(u, e, x, DT, grid=grid)
    t0 = grid.max_lag
    n = u.size
    assert search.n_samples == n - t0
    for cand, loss in zip(search.candidates, search.loss, strict=True):
        na, nbe, nbx, nke, nkx = (int(c) for c in cand)
        cols = [-u[t0 - k : n - k] for k in range(1, na + 1)]
        cols += [e[t0 - k : n - k] for k in range(nke, nke + nbe)]
        cols += [-x[t0 - k : n - k] for k in range(nkx, nkx + nbx)]
        _, rss, *_ = np.linalg.lstsq(np.column_stack(cols), u[t0:], rcond=None)
        # Same problem solved two ways; differences are rounding (condition ~10).
        assert_allclose(loss, rss[0] / (n - t0), rtol=1e-9)


def test_criteria_at_hand_worked_values() -> None:
    # FPE = V (1 + p/N) / (1 - p/N): V = 2, p = 10, N = 90 -> 2 * (10/9) / (8/9) = 2.5.
    assert information_criterion("fpe", 2.0, 10, 90) == pytest.approx(2.5, rel=1e-15)
    # AIC = N ln V + 2 p and MDL = N ln V + p ln N at V = e, N = 100, p = 3.
    assert information_criterion("AIC", math.e, 3, 100) == pytest.approx(106.0, rel=1e-15)
    assert information_criterion("mdl", math.e, 3, 100) == pytest.approx(
        100 + 3 * math.log(100), rel=1e-15
    )


def test_default_grid_is_physical() -> None:
    # Delays 0.10-0.40 s in steps of max(dt, 0.03 s); orders 1..8 (ArxGrid.default).
    g10 = ArxGrid.default(0.1)
    assert g10.nk_e == (1, 2, 3, 4) and g10.na == tuple(range(1, 9))
    g100 = ArxGrid.default(0.01)
    assert g100.nk_e[0] == 10 and g100.nk_e[-1] == 40 and g100.nk_e[1] - g100.nk_e[0] == 3
    # The paper's recommended orders lie inside the default grid at 10 Hz.
    o = ArxOrders(*RECOMMENDED_ORDERS)
    assert o.na in g10.na and o.nk_e in g10.nk_e and o.nk_x in g10.nk_x
    assert g10.to_dict()["nk_x"] == [1, 2, 3, 4]


def test_bad_searches_are_refused(arx_process) -> None:
    u, e, x = (s[0] for s in arx_process.simulate(np.random.default_rng(1), 1, 60))
    with pytest.raises(InputError, match="criterion must be one of"):
        arx_order_search(u, e, x, DT, criterion="bic")
    with pytest.raises(OrderError, match="more parameters than data"):
        arx_order_search(u, e, x, DT, grid=ArxGrid(range(1, 21), range(1, 21), (20,), (0,), (0,)))
    with pytest.raises(OrderError, match="needs lags up to 80 samples but the record has only 60"):
        arx_order_search(u, e, x, DT, grid=ArxGrid((1,), (1,), (1,), (80,), (0,)))
    with pytest.raises(OrderError, match="nb_x must be >= 1"):
        ArxGrid((1,), (1,), (0,), (0,), (0,))
    with pytest.raises(OrderError, match="nk_e must hold at least one value"):
        ArxGrid((1,), (1,), (1,), (), (0,))
    with pytest.raises(SignalError, match="takes one run"):
        arx_order_search(np.stack([u, u]), np.stack([e, e]), np.stack([x, x]), DT)
    bad = u.copy()
    bad[3] = np.nan
    with pytest.raises(SignalError, match="NaN or infinite"):
        arx_order_search(bad, e, x, DT)
    with pytest.raises(TypeError, match="grid must be an ArxGrid"):
        arx_order_search(u, e, x, DT, grid=(1, 1, 1, 0, 0))
