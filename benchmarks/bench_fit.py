"""Benchmark: batched pilot-model fit of 10,000 runs vs a per-run scipy loop.

The Monte Carlo study of the seed paper (Sec. V.B.4, Table 3) fits the seven pilot-model
parameters to 2 x 10,000 identified responses. This script synthesises 10,000 noisy estimates
at the 24 input frequencies of Table 2 (``H_true + complex Gaussian noise``, real and imaginary
parts each with standard deviation ``NOISE |H_true|``), fits all of them with
:func:`identification.fit.fit_pilot_model_batch`, and fits a subset of ``N_LOOP`` runs with
the per-run :func:`identification.fit.fit_pilot_model` (``scipy.optimize.least_squares``, the
same starts), whose time is extrapolated linearly to 10,000 runs. It prints the times, the
ratio and the agreement of the two on the subset; it asserts nothing. The batch is timed after
a first call on one run, which compiles the Levenberg-Marquardt kernel
(:mod:`identification.fit_kernel`) or loads it from numba's cache.

Measured with the defaults on a shared 2-core machine (``OPENBLAS_NUM_THREADS=1``): the batch
0.75 s (0.07 ms/run; 2.07 s before the kernel reused the accepted step's delays, computed
them by vectorised polynomials, summed ``J^T J`` by vectorised dot products and ranked the
grid starts with its compiled cost; the numpy Levenberg-Marquardt loop the kernel replaced
took 4.18 s), the first call 0.17 s from the cache, the scipy loop 13.0 ms/run (130 s
extrapolated, 174x); agreement max 3.1e-07, median 3.8e-09.

Run: ``.venv/bin/python benchmarks/bench_fit.py [runs] [n_loop]``
"""

from __future__ import annotations

import sys
import time

import numpy as np

from identification.fit import fit_pilot_model, fit_pilot_model_batch
from identification.pilot_model import PilotModelParameters
from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET

NOISE = 0.1


def main(runs: int = 10_000, n_loop: int = 200) -> None:
    omega = np.sort(np.concatenate([PAPER_DISTURBANCE.omega, PAPER_TARGET.omega]))
    true = PilotModelParameters()
    rng = np.random.default_rng(0)
    hpe, hpx = true.Hpe(omega), true.Hpx(omega)
    std_pe, std_px = NOISE * np.abs(hpe), NOISE * np.abs(hpx)
    shape = (runs, omega.size)
    y_pe = hpe + std_pe * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape))
    y_px = hpx + std_px * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape))

    # the kernel's first call compiles it or loads it from numba's cache: timed apart
    t0 = time.perf_counter()
    fit_pilot_model_batch(omega, y_pe[:1], y_px[:1], std_pe, std_px)
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    batch = fit_pilot_model_batch(omega, y_pe, y_px, std_pe, std_px)
    t_batch = time.perf_counter() - t0

    n_loop = min(n_loop, runs)
    t0 = time.perf_counter()
    loop = [fit_pilot_model(omega, y_pe[i], y_px[i], std_pe, std_px) for i in range(n_loop)]
    t_loop = time.perf_counter() - t0
    t_loop_all = t_loop * runs / n_loop

    theta_loop = np.stack([f.theta for f in loop])
    rel = np.abs(batch.theta[:n_loop] / theta_loop - 1)
    print(f"pilot-model fit, {omega.size} frequencies, noise {NOISE:.0%} of |H|, {runs} runs")
    print(f"  first call, one run     : {t_first:8.2f} s  (compile or cache load)")
    print(f"  batched LM (numba)      : {t_batch:8.2f} s  ({1e3 * t_batch / runs:.2f} ms/run)")
    print(
        f"  scipy loop, {n_loop:5d} runs : {t_loop:8.2f} s  ({1e3 * t_loop / n_loop:.2f} ms/run)"
        f" -> {t_loop_all:.1f} s extrapolated to {runs} runs"
    )
    print(f"  ratio (extrapolated loop / batch): {t_loop_all / t_batch:.1f}x")
    print(
        f"  agreement on the {n_loop} common runs: max |rel. diff| {rel.max():.1e}, "
        f"median {np.median(rel):.1e}; batch converged {batch.converged.mean():.1%}, "
        f"median iterations {np.median(batch.n_iterations):.0f}"
    )


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
