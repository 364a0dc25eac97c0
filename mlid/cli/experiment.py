"""``mlid experiment PROTOCOL.toml --out DIR``: an experiment of Sec. VI, flown and analysed.

Flies (or loads from ``DIR/cells``, or reads from a subject's trial files) every subject x
condition x trial of the protocol, averages each cell's trials, identifies with FC and ARX by
the protocol's recipe, fits the pilot model with its CRLB and writes Table 4, the VAF, the
repeated-measures ANOVA and Figs. 16-17 into ``DIR`` (:mod:`mlid.experiment`). Started again
with the same protocol it resumes; a cell flown with other settings is refused.
"""

from __future__ import annotations

import argparse
import time

from mlid.cli.common import in_path, out_dir, positive_int

__all__ = ["add_experiment_arguments", "run_experiment"]


def add_experiment_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``mlid experiment``: PROTOCOL, ``--out``, ``--trials``, ``--workers``,
    ``--quiet``."""
    p.add_argument("protocol", help="the protocol file (.toml), e.g. protocols/sec6.toml")
    p.add_argument("--out", required=True, help="experiment directory (cells, Table 4, figures)")
    p.add_argument(
        "--trials", type=positive_int, default=None, help="override the protocol's trials"
    )
    p.add_argument(
        "--workers", type=positive_int, default=None, help="processes flying cells (default: cores)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars, no summary")


def run_experiment(args: argparse.Namespace) -> int:
    """Run the experiment of ``args.protocol`` into ``args.out``; returns 0.

    Raises
    ------
    CliError
        For a missing protocol or an unusable ``--out``.
    ProtocolError
        For a protocol that cannot be run (file, table and key named).
    """
    from mlid.experiment import load_protocol
    from mlid.experiment import run_experiment as run

    path = in_path(args.protocol, "PROTOCOL")
    out = out_dir(args.out)
    protocol = load_protocol(path)
    if args.trials is not None:
        protocol = protocol.replace(trials=args.trials)
    t0 = time.perf_counter()
    result = run(protocol, out, workers=args.workers, progress=not args.quiet)
    if not args.quiet:
        v = result.vaf_summary()
        t = result.truth_summary()
        print(
            f"experiment {protocol.name!r}: {len(result.cells)} cells x {protocol.trials} trials "
            f"in {time.perf_counter() - t0:.1f} s -> {out}"
        )
        print(
            f"  ARX VAF: averaged {v['arx_averaged_median']:.1f} %, single trials "
            f"{v['arx_single_median']:.1f} % (median)"
        )
        for m in ("fc", "arx"):
            if t[m]["cells"]:
                print(
                    f"  {m.upper()}: all 7 parameters within 3 CRLB std of the truth in "
                    f"{t[m]['within']} of {t[m]['cells']} cells"
                )
    return 0
