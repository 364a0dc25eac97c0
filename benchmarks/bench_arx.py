"""Benchmark of the MISO ARX identification (identification/arx.py, order_search.py); prints
times, no asserts.

1. Order and delay search over the default grid for one 8192-sample run (100 Hz) and for the
   same run resampled to 10 Hz: the QR-subset method of :func:`arx_order_search` against a
   plain loop that builds every candidate's regression matrix afresh and calls
   ``numpy.linalg.lstsq``. The plain loop is timed on a random sample of candidates and
   extrapolated to the whole grid (the full loop at 100 Hz would take minutes); both methods'
   losses are compared on that sample.
2. Fixed-order identification of many runs: the batched QR of :func:`arx_fit` against a loop
   of single-run ``arx_fit`` calls and against a loop of ``numpy.linalg.lstsq``.

Usage::

    python benchmarks/bench_arx.py [--runs 1000] [--sample 200] [--blas-threads N]

``--blas-threads`` sets ``OPENBLAS_NUM_THREADS``/``OMP_NUM_THREADS`` before numpy loads. The
matrices here are small (tens of columns), and on a machine whose cores are shared with other
work multi-threaded BLAS can be many times slower than one thread; compare both.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

_parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
_parser.add_argument("--runs", type=int, default=1000, help="runs of the fixed-order benchmark")
_parser.add_argument("--sample", type=int, default=200, help="candidates timed in the plain loop")
_parser.add_argument("--blas-threads", type=int, default=None, help="BLAS threads (env var)")
_parser.add_argument("--seed", type=int, default=0)
ARGS = _parser.parse_args()
if ARGS.blas_threads is not None:
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[_var] = str(ARGS.blas_threads)

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import numpy as np  # noqa: E402

from agents.simulation import simulate_pilot_model  # noqa: E402
from identification.arx import arx_fit  # noqa: E402
from identification.order_search import ArxGrid, arx_order_search  # noqa: E402
from identification.paper import RECOMMENDED_ORDERS, RECOMMENDED_RATE  # noqa: E402
from identification.preprocessing import resample_episode  # noqa: E402


def best_of(fn, repeat: int = 3) -> float:
    """Shortest wall time of ``repeat`` calls [s]."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def plain_loss(u, e, x, cand, t0: int) -> float:
    """Loss of one candidate from a freshly built regression and ``numpy.linalg.lstsq``."""
    na, nbe, nbx, nke, nkx = (int(c) for c in cand)
    n = u.size
    cols = [-u[t0 - k : n - k] for k in range(1, na + 1)]
    cols += [e[t0 - k : n - k] for k in range(nke, nke + nbe)]
    cols += [-x[t0 - k : n - k] for k in range(nkx, nkx + nbx)]
    phi = np.column_stack(cols)
    _, rss, *_ = np.linalg.lstsq(phi, u[t0:], rcond=None)
    return float(rss[0]) / (n - t0)


def bench_search(label: str, u, e, x, dt: float, rng: np.random.Generator) -> None:
    grid = ArxGrid.default(dt)
    fast = best_of(lambda: arx_order_search(u, e, x, dt, grid=grid))
    search = arx_order_search(u, e, x, dt, grid=grid)
    idx = rng.choice(grid.size, size=min(ARGS.sample, grid.size), replace=False)
    t = time.perf_counter()
    losses = [plain_loss(u, e, x, search.candidates[i], grid.max_lag) for i in idx]
    per = (time.perf_counter() - t) / idx.size
    plain = per * grid.size
    diff = np.max(np.abs(np.array(losses) / search.loss[idx] - 1))
    print(
        f"  {label}: {u.size} samples, {grid.size} candidates (na, nb 1..8; "
        f"nk {grid.nk_e[0]}..{grid.nk_e[-1]} step {grid.nk_e[1] - grid.nk_e[0]})"
    )
    print(f"    QR subset search     {fast * 1e3:9.1f} ms   -> {tuple(search.orders)}")
    print(
        f"    plain lstsq loop     {plain * 1e3:9.1f} ms   (extrapolated from {idx.size} "
        f"candidates, {per * 1e6:.0f} us each)"
    )
    print(f"    speed-up             {plain / fast:9.0f} x    max rel. loss difference {diff:.1e}")


def bench_fixed(label: str, ep, orders) -> None:
    u, e, x, dt = ep.u, ep.e, ep.x, ep.dt
    runs = u.shape[0]
    batched = best_of(lambda: arx_fit(u, e, x, dt, orders), repeat=2)
    n_loop = min(runs, 200)
    t = time.perf_counter()
    for i in range(n_loop):
        arx_fit(u[i], e[i], x[i], dt, orders)
    loop = (time.perf_counter() - t) / n_loop * runs
    t = time.perf_counter()
    for i in range(n_loop):
        plain_loss(
            u[i],
            e[i],
            x[i],
            (*orders,),
            max(orders[0], orders[3] + orders[1] - 1, orders[4] + orders[2] - 1),
        )
    plain = (time.perf_counter() - t) / n_loop * runs
    print(f"  {label}: {runs} runs x {u.shape[1]} samples, orders {tuple(orders)}")
    print(f"    batched arx_fit      {batched:9.3f} s    ({batched / runs * 1e3:.3f} ms/run)")
    print(
        f"    loop of arx_fit      {loop:9.3f} s    (x{loop / batched:.1f}; timed on {n_loop} runs)"
    )
    print(f"    loop of lstsq        {plain:9.3f} s    (x{plain / batched:.1f}; theta only, no P)")


def main() -> None:
    rng = np.random.default_rng(ARGS.seed)
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "default")
    print(f"bench_arx: numpy {np.__version__}, {os.cpu_count()} CPUs, BLAS threads {threads}")
    t = time.perf_counter()
    ep = simulate_pilot_model(ARGS.runs, remnant_ratio=0.1, seed=ARGS.seed + 1)
    print(f"simulated {ARGS.runs} runs in {time.perf_counter() - t:.1f} s")
    ep10 = resample_episode(ep, RECOMMENDED_RATE)

    print("1. order/delay search, one run, default grid")
    r = ep.run(0)
    bench_search("100 Hz", r.u, r.e, r.x, r.dt, rng)
    r10 = ep10.run(0)
    bench_search(" 10 Hz", r10.u, r10.e, r10.x, r10.dt, rng)

    print("2. fixed orders, all runs")
    bench_fixed(" 10 Hz", ep10, RECOMMENDED_ORDERS)
    bench_fixed("100 Hz", ep, (6, 6, 6, 30, 27))


if __name__ == "__main__":
    main()
