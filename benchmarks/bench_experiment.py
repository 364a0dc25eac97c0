"""Benchmark: the shipped protocol protocols/sec6.toml (4 subjects x 4 conditions x 10 trials).

Prints the wall time of flying the 160 trials (16 cells in a process pool), and of the
analysis alone (a resumed run: cells loaded, 16 averaged identifications with FC and ARX, 32
fits with CRLB, 160 single-trial ARX VAFs, 16 Box-Jenkins trials, Figs. 16-17, the report).
Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_experiment.py [PROTOCOL]``.
"""

from __future__ import annotations

import sys
import tempfile
import time
import warnings
from pathlib import Path

from mlid.experiment import load_protocol, run_experiment


def main() -> None:
    path = (
        Path(sys.argv[1])
        if len(sys.argv) > 1
        else Path(__file__).parents[1] / "protocols" / "sec6.toml"
    )
    protocol = load_protocol(path)
    n = len(protocol.subjects) * len(protocol.conditions)
    with tempfile.TemporaryDirectory() as out, warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # BJ roots outside the unit circle
        t0 = time.perf_counter()
        run_experiment(protocol, out)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_experiment(protocol, out)
        analysis = time.perf_counter() - t0
    print(f"{path.name}: {n} cells x {protocol.trials} trials")
    print(f"  first run (fly + analyse): {first:6.1f} s")
    print(f"  analysis alone (resumed):  {analysis:6.1f} s")
    print(f"  flying (difference):       {first - analysis:6.1f} s")


if __name__ == "__main__":
    main()
