"""The whole Monte Carlo study against a plain per-run pipeline, and Dask against the pool.

*study*: :func:`mlid.study.run_study` + :func:`mlid.report.write_report` for ``--runs``
runs (default 10,000: simulate, FC, ARX, both fits, statistics, figures), in a fresh
temporary directory, with the default process pool (one worker per core). Prints wall time,
each stage's time (the report's included) and peak memory (this process plus its workers,
sampled from ``/proc``).

*baseline*: per run, a single-env simulation loop (``RollTrackingEnv`` + single-env pilot),
``fc_identify`` and ``arx_identify`` of that run, and ``fit_pilot_model`` (scipy
``least_squares``) for each estimate; timed on ``--baseline-runs`` runs and extrapolated.

*dask* (``--dask-runs``, default 2,000, in chunks of 500; 0 skips it; needs ``mlid[dask]``):
the same study through the process pool, through a Dask ``LocalCluster`` of one worker per
core (cluster start included), and through the cluster again with a busy worker killed
(SIGKILL) as the first chunk is stored while another runs; prints the wall times side by
side and whether the three ``table3.csv`` files are byte-identical.

*report* (``--report-repeats K``, default 3): the study's report written again ``K`` times
into the same folder (the figures drawn, the tables computed); prints each wall time and
the least (the one least disturbed by other work on the machine).

*stream* (``--stream-runs N``, default 0: skipped): a study of ``N`` runs (e.g. 100,000)
and its report in a fresh directory; prints the wall time, the report's, and the peak
memory of the process tree (the chunks' runs are accumulated chunk by chunk, so the peak
is that of a few chunks whatever ``N``).

*sweep* (``--sweep-runs N``, default 0: skipped; ``--sweep-points R1,R2,...``): the remnant
sweep's points, each of ``N`` runs, one after another (one pool per point, as
``mlid reproduce`` ran them before) and together (:func:`mlid.study.run_studies`: every
point's chunks on one pool at once), twice each, alternated; prints the least wall time of
each and whether every point's summary is the same bit for bit.

``--runs 0`` skips the study (and the report's repeats), ``--baseline-runs 0`` and
``--dask-runs 0`` theirs.

Run: ``python benchmarks/bench_reproduce.py [--runs 10000] [--baseline-runs 3] [--dask-runs 2000]
[--report-repeats 3] [--stream-runs 100000] [--sweep-runs 2000 --sweep-points 0.05,0.2,0.4]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

#: The memory sampler, run as its own process: a thread here would keep the report from
#: drawing its figures in forked workers (mlid.report.figures draws in turn while other
#: threads are alive), and its /proc scans would compete for this process's GIL.
_SAMPLER = """
import os, select, sys
root, me, peak = int(sys.argv[1]), os.getpid(), 0
page = os.sysconf("SC_PAGE_SIZE")
while not select.select([sys.stdin], [], [], 0.05)[0]:  # until this process's stdin closes
    children, rss = {}, {}
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{pid}/stat") as fh:
                ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{pid}/statm") as fh:
                rss[int(pid)] = int(fh.read().split()[1]) * page
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(pid))
    total, todo = 0, [root]
    while todo:
        p = todo.pop()
        total += rss.get(p, 0) if p != me else 0
        todo += children.get(p, [])
    peak = max(peak, total)
print(peak)
"""


class TreeMemory:
    """Peak resident memory of this process and all its descendants (sampled every 50 ms by
    a separate process, which leaves itself out)."""

    def __init__(self) -> None:
        self.peak = 0

    def __enter__(self) -> TreeMemory:
        import subprocess
        import sys

        self._proc = subprocess.Popen(
            [sys.executable, "-c", _SAMPLER, str(os.getpid())],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        return self

    def __exit__(self, *exc: object) -> None:
        out, _ = self._proc.communicate()  # closes its stdin: it prints the peak and exits
        self.peak = int(out.strip() or 0)


def study(runs: int, report_repeats: int = 0) -> tuple[float, dict, list[float]]:
    """Wall time and summary of a study of ``runs`` runs and its report; the report's wall
    times when written ``report_repeats`` times more."""
    from mlid.report import write_report
    from mlid.study import StudySettings, run_study

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = run_study(StudySettings(runs=runs), tmp, progress=False)
        summary = write_report(result, tmp, started=t0)
        wall = time.perf_counter() - t0
        again = [write_report(result, tmp)["wall_seconds"]["report"] for _ in range(report_repeats)]
    return wall, summary, again


def stream(runs: int) -> None:
    """A study of ``runs`` runs and its report: wall time and the process tree's peak memory."""
    with TreeMemory() as mem:
        wall, summary, _ = study(runs)
    print(f"study of {runs} runs streamed through its chunks: {wall:.1f} s wall")
    print(f"  report (wall): {summary['wall_seconds']['report']:.2f} s")
    print(f"  peak memory (process tree, sampled): {mem.peak / 2**30:.2f} GiB (target <= 4 GiB)")
    print(f"  Table 3 direction (ARX < FC for all 7): {summary['table3_direction_holds']}")


def sweep(runs: int, points: list[float]) -> None:
    """The sweep's points one after another (a pool each) and together (one pool)."""
    from mlid.study import StudySettings, choose_arx_orders, run_studies, run_study

    orders = choose_arx_orders(StudySettings(runs=runs))
    settings = [
        StudySettings(
            runs=runs, remnant_ratio=r, remnant_definition="contribution", arx_orders=orders
        )
        for r in points
    ]
    walls: dict[str, list[float]] = {"one after another": [], "together": []}
    for _ in range(2):  # alternated: the least of two is the one least disturbed
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            alone = [run_study(s, f"{tmp}/a/{s.remnant_ratio:g}", progress=False) for s in settings]
            t1 = time.perf_counter()
            together = run_studies(
                [(s, f"{tmp}/t/{s.remnant_ratio:g}") for s in settings], progress=False
            )
            t2 = time.perf_counter()
        walls["one after another"].append(t1 - t0)
        walls["together"].append(t2 - t1)
    same = all(
        {k: np.asarray(v).tobytes() for k, v in a.runs.to_arrays().items()}
        == {k: np.asarray(v).tobytes() for k, v in b.runs.to_arrays().items()}
        for a, b in zip(alone, together, strict=True)
    )
    print(f"sweep of {len(points)} points x {runs} runs ({points}), ARX orders {orders}:")
    for label, w in walls.items():
        print(f"  {label:18s} {min(w):6.1f} s wall (least of {', '.join(f'{x:.1f}' for x in w)})")
    print(f"  every point's summary the same bit for bit: {same}")


def dask_against_pool(runs: int) -> None:
    """Wall times and table3.csv of the pool, of Dask, and of Dask losing a worker."""
    import signal

    from mlid.report import write_report
    from mlid.study import StudySettings, dask_executor, run_study

    # Chunks of 500 runs (all three studies alike): with chunks of 1,000 the two workers'
    # chunks of a 2,000-run study finish together, and no worker is busy to be killed.
    settings = StudySettings(runs=runs, chunk_size=min(500, runs))
    tables, walls = {}, {}

    def one(label: str, make: object, kill: bool = False) -> None:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            with make() as ex:  # type: ignore[operator]
                killed: list[int] = []

                def on_chunk(index: int) -> None:
                    if kill and not killed:
                        busy = [w for w, t in ex.client.processing().items() if t]
                        if not busy:  # every other chunk done already: try at the next one
                            return
                        pid = ex.client.run(os.getpid, workers=busy[:1])[busy[0]]
                        os.kill(pid, signal.SIGKILL)
                        killed.append(pid)

                result = run_study(settings, tmp, executor=ex, progress=False, on_chunk=on_chunk)
            write_report(result, tmp, started=t0)
            walls[label] = time.perf_counter() - t0
            with open(os.path.join(tmp, "table3.csv"), "rb") as fh:
                tables[label] = fh.read()
            if kill and not killed:
                print(f"  ({label}: no worker was busy when a chunk was stored)")

    from contextlib import nullcontext

    one("process pool", lambda: nullcontext(None))
    one("dask LocalCluster", lambda: dask_executor())
    one("dask, a busy worker killed (SIGKILL)", lambda: dask_executor(), kill=True)
    print(f"Dask against the process pool, {runs} runs (study + report, cluster start included):")
    first = next(iter(tables.values()))
    for label, wall in walls.items():
        same = "identical" if tables[label] == first else "DIFFERENT"
        print(f"  {label:45s} {wall:6.1f} s wall, table3.csv {same}")


def baseline(runs: int) -> float:
    import dataclasses

    from agents.pilot_model import PilotModelPilot
    from agents.remnant import unit_remnant
    from agents.simulation import remnant_gains
    from identification.arx import arx_identify
    from identification.episode import Episode
    from identification.fit import fit_pilot_model
    from identification.fourier import fc_identify
    from identification.paper import RECOMMENDED_ORDERS, RECOMMENDED_RATE
    from mlid_env import RollTrackingEnv
    from mlid_env.task import TrackingTask

    task = TrackingTask(motion_cues=True)
    quiet = dataclasses.replace(
        task, target=task.target.scaled(0.0), disturbance=task.disturbance.scaled(0.0)
    )
    rng = np.random.default_rng(0)

    def fly(t: TrackingTask, remnant: np.ndarray | None) -> dict[str, np.ndarray]:
        env = RollTrackingEnv(task=t)
        pilot = PilotModelPilot()
        obs, _ = env.reset()
        pilot.reset(remnant)
        rec = {k: [] for k in ("ft", "fd", "e", "u", "x")}
        done = False
        while not done:
            obs, _, _, done, info = env.step(pilot(obs))
            if info["in_measurement"]:
                for k in rec:
                    rec[k].append(info[k])
        return {k: np.array(v) for k, v in rec.items()}

    t0 = time.perf_counter()
    det = fly(task, None)
    for _ in range(runs):
        n0 = unit_remnant(rng, 1, task.total_steps, task.dt)
        noise = fly(quiet, n0)
        nw = n0[task.run_in_steps :, 0]
        g = remnant_gains(det["u"], noise["u"][:, None], nw[:, None], 0.1)[0]
        sig = {k: det[k] + g * noise[k] for k in det}
        ep = Episode(
            t=task.dt * np.arange(8192),
            dt=task.dt,
            target=task.target,
            disturbance=task.disturbance,
            **sig,
        )
        fc = fc_identify(ep)
        arx = arx_identify(
            ep, orders=RECOMMENDED_ORDERS, resample_to=RECOMMENDED_RATE, omega=fc.omega
        )
        for est in (fc, arx):
            fit_pilot_model(est.omega, est.Hpe, est.Hpx, est.std_mag_Hpe, est.std_mag_Hpx)
    return (time.perf_counter() - t0) / runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10_000)
    parser.add_argument("--baseline-runs", type=int, default=3)
    parser.add_argument("--dask-runs", type=int, default=2000)
    parser.add_argument("--report-repeats", type=int, default=3)
    parser.add_argument("--stream-runs", type=int, default=0)
    parser.add_argument("--sweep-runs", type=int, default=0)
    parser.add_argument("--sweep-points", default="0.05,0.2,0.4")
    args = parser.parse_args()
    if args.runs > 0:
        with TreeMemory() as mem:
            wall, summary, again = study(args.runs, args.report_repeats)
        print(f"study of {args.runs} runs: {wall:.1f} s wall (target <= 12 s)")
        for k, v in summary["stage_seconds"].items():
            print(f"  {k:45s} {v:8.2f} s")
        report = summary["wall_seconds"]["report"]
        print(f"  {'report (wall)':45s} {report:8.2f} s (target <= 1.5 s)")
        if again:
            listed = ", ".join(f"{w:.2f}" for w in again)
            print(f"  {'report written again (wall)':45s} {listed} s, least {min(again):.2f} s")
        print(f"  peak memory (process tree, sampled): {mem.peak / 2**30:.2f} GiB")
        print(f"Table 3 direction (ARX < FC for all 7): {summary['table3_direction_holds']}")
    if args.stream_runs > 0:
        stream(args.stream_runs)
    if args.sweep_runs > 0:
        sweep(args.sweep_runs, [float(v) for v in args.sweep_points.split(",")])
    if args.baseline_runs > 0 and args.runs > 0:
        per_run = baseline(args.baseline_runs)
        print(f"baseline per-run pipeline: {per_run:.2f} s/run -> {per_run * args.runs:.0f} s")
        print(f"speed-up: {per_run * args.runs / wall:.1f}x")
    if args.dask_runs > 0:
        dask_against_pool(args.dask_runs)


if __name__ == "__main__":
    main()
