"""FC identification of 10,000 runs: vectorised :mod:`identification.fourier` vs a per-run loop.

Generates 10,000 runs of the paper's condition (r = 0.1) with
:func:`agents.simulation.iter_pilot_model_chunks` (not timed), then times

1. ``fc_identify`` on all runs at once (Eqs. 1-11: coefficients, FRFs, SNR, bias, variance);
2. its core, ``fourier_coefficients`` + ``fc_frequency_response`` (Eqs. 1-3 only);
3. a plain Python loop over runs: ``numpy.fft.rfft`` of the five signals and one batched
   ``numpy.linalg.solve`` of the 24 2x2 systems of Eq. (2) per run (same interpolation);
4. ``fc_identify`` called run by run on a subset (the full per-run pipeline), extrapolated;
5. the two DFT implementations of :func:`dft_coefficients` on the bins FC needs.

Prints the figures; asserts nothing about time. Run: ``.venv/bin/python benchmarks/bench_fc.py``
(about 3.5 GB of memory for the signals; ``--runs`` to change the count).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from agents.simulation import iter_pilot_model_chunks
from identification.episode import SIGNALS, Episode
from identification.fourier import (
    dft_coefficients,
    fc_frequency_response,
    fc_identify,
    fourier_coefficients,
)
from identification.fourier_interpolation import interpolation_weights
from identification.input_lines import input_frequencies


def simulate(runs: int, seed: int) -> Episode:
    """``runs`` runs of the pilot model, chunk by chunk into preallocated arrays."""
    out: dict[str, np.ndarray] = {}
    first = None
    start = 0
    for chunk in iter_pilot_model_chunks(runs, remnant_ratio=0.1, seed=seed, chunk_size=2000):
        if first is None:
            first = chunk
            out = {s: np.empty((runs, chunk.n_samples)) for s in SIGNALS}
        b = chunk.n_runs
        for s in SIGNALS:
            out[s][start : start + b] = getattr(chunk, s)
        start += b
        del chunk
    assert first is not None
    return Episode(t=first.t, dt=first.dt, **out)


def loop_fc(ep: Episode) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. (1)-(3) run by run: rfft per signal and one batched 2x2 solve per run."""
    fr = input_frequencies(ep.ft, ep.fd, ep.dt)
    kd, kt = fr.disturbance_k, fr.target_k
    w_td = interpolation_weights(fr.omega_target, fr.omega_disturbance)  # target -> dist.
    w_dt = interpolation_weights(fr.omega_disturbance, fr.omega_target)
    order = np.argsort(np.r_[kd, kt])
    hpe = np.empty((ep.n_runs, kd.size + kt.size), dtype=complex)
    hpx = np.empty_like(hpe)
    for i in range(ep.n_runs):
        f = {s: np.fft.rfft(getattr(ep, s)[i]) for s in SIGNALS}
        d_rows = [f[s][kd] / f["fd"][kd] for s in ("u", "e", "x")]
        t_rows = [f[s][kt] / f["ft"][kt] for s in ("u", "e", "x")]
        t_on_d = [w_td @ v for v in t_rows]
        d_on_t = [w_dt @ v for v in d_rows]
        own = [np.r_[a, b] for a, b in zip(d_rows, t_rows, strict=True)]
        other = [np.r_[a, b] for a, b in zip(t_on_d, d_on_t, strict=True)]
        a = np.empty((own[0].size, 2, 2), dtype=complex)
        a[:, 0, 0], a[:, 0, 1] = own[1], -own[2]
        a[:, 1, 0], a[:, 1, 1] = other[1], -other[2]
        rhs = np.stack([own[0], other[0]], axis=-1)[..., None]
        h = np.linalg.solve(a, rhs)[..., 0]
        hpe[i], hpx[i] = h[order, 0], h[order, 1]
    return hpe, hpx


def timed(label: str, fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    dt = time.perf_counter() - t0
    print(f"{label:58s} {dt:8.3f} s")
    return out, dt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10_000)
    parser.add_argument("--subset", type=int, default=200, help="runs for per-run fc_identify")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"CPU cores: {os.cpu_count()}, numpy {np.__version__}")
    t0 = time.perf_counter()
    ep = simulate(args.runs, args.seed)
    print(
        f"simulated {ep.n_runs} runs x {ep.n_samples} samples in {time.perf_counter() - t0:.1f} s"
    )
    print(f"--- timings for {ep.n_runs} runs")

    est, t_vec = timed("fc_identify, vectorised (Eqs. 1-11)", fc_identify, ep)
    fr = input_frequencies(ep.ft, ep.fd, ep.dt)

    def core() -> tuple[np.ndarray, np.ndarray]:
        c = fourier_coefficients(ep.ft, ep.fd, ep.e, ep.u, ep.x, fr)
        return fc_frequency_response(c)

    (hpe_core, _), t_core = timed("fourier_coefficients + fc_frequency_response (Eqs. 1-3)", core)
    (hpe_loop, hpx_loop), t_loop = timed("per-run loop: np.fft.rfft + np.linalg.solve", loop_fc, ep)
    sub = Episode(t=ep.t, dt=ep.dt, **{s: getattr(ep, s)[: args.subset] for s in SIGNALS})
    _, t_sub = timed(
        f"fc_identify run by run, {args.subset} runs",
        lambda: [fc_identify(sub.run(i)) for i in range(sub.n_runs)],
    )
    t_per_run_full = t_sub / args.subset * ep.n_runs
    print(f"{'  ... extrapolated to ' + str(ep.n_runs) + ' runs':58s} {t_per_run_full:8.3f} s")

    diff = max(
        np.max(np.abs(est.Hpe - hpe_loop) / np.abs(hpe_loop)),
        np.max(np.abs(est.Hpx - hpx_loop) / np.abs(hpx_loop)),
    )
    print(f"max relative difference vectorised vs loop: {diff:.2e}")
    print("--- ratios")
    print(f"loop (Eqs. 1-3) / vectorised core (Eqs. 1-3):      {t_loop / t_core:6.1f}x")
    print(f"loop (Eqs. 1-3) / vectorised full (Eqs. 1-11):     {t_loop / t_vec:6.1f}x")
    print(f"run-by-run fc_identify / vectorised fc_identify:   {t_per_run_full / t_vec:6.1f}x")

    print(f"--- dft_coefficients on one signal, {ep.n_runs} runs")
    k_all = fr.k
    union = np.unique(np.r_[k_all, k_all - 1, k_all + 1, k_all - 2, k_all + 2])
    for label, bins in (
        ("24 input bins", k_all),
        (f"{union.size} bins (input + neighbours)", union),
    ):
        for method in ("matmul", "rfft"):
            timed(f"{label}, {method}", dft_coefficients, ep.u, bins, method=method)
    del hpe_core


if __name__ == "__main__":
    main()
