"""``mlid compare``: several pilots' recordings identified alike, side by side."""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

from identification.arx import RECOMMENDED_ORDERS, RECOMMENDED_RATE
from mlid.compare import _finite, _fmt, compare_pilots

__all__ = ["add_compare_arguments", "run_compare"]


def add_compare_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``mlid compare`` (see :func:`run_compare`)."""
    parser.add_argument(
        "files",
        nargs="+",
        metavar="EPISODE",
        help="episode files (.npz, .mat, .csv), one per pilot",
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    parser.add_argument(
        "--labels", default=None, help="comma-separated labels, one per file (default: stems)"
    )
    parser.add_argument(
        "--arx-orders",
        default=None,
        metavar="NA,NBE,NBX,NKE,NKX",
        help="ARX orders and delays at the ARX rate (default "
        + ",".join(map(str, RECOMMENDED_ORDERS))
        + "; 'search' for FPE)",
    )
    parser.add_argument(
        "--arx-rate",
        default=None,
        metavar="HZ",
        help=f"ARX sample rate [Hz] (default {RECOMMENDED_RATE:g}; 'native' keeps the recorded)",
    )
    parser.add_argument("--quiet", action="store_true", help="no summary")


def _parse_orders(text: str | None) -> tuple[int, ...] | None:
    if text is None:
        return RECOMMENDED_ORDERS
    if text.strip().lower() == "search":
        return None
    try:
        orders = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise ValueError(
            f"--arx-orders expects NA,NBE,NBX,NKE,NKX integers or 'search'; got {text!r}"
        ) from None
    if len(orders) != 5:
        raise ValueError(f"--arx-orders expects 5 integers NA,NBE,NBX,NKE,NKX; got {text!r}")
    return orders


def _parse_rate(text: str | None) -> float | None:
    if text is None:
        return RECOMMENDED_RATE
    if text.strip().lower() == "native":
        return None
    try:
        rate = float(text)
    except ValueError:
        raise ValueError(f"--arx-rate expects a rate [Hz] or 'native'; got {text!r}") from None
    if not math.isfinite(rate) or rate <= 0:
        raise ValueError(f"--arx-rate must be a positive rate [Hz]; got {text!r}")
    return rate


def _prepare_out(text: str) -> Path:
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {text!r} exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".mlid-write-test-"):
            pass
    except OSError as exc:
        raise ValueError(f"--out {text!r}: cannot write there ({exc.strerror or exc})") from None
    return out


def run_compare(args: argparse.Namespace) -> int:
    """``mlid compare FILES... --out DIR [--labels a,b,...]``: write the comparison files.

    Uses ``args.files``, ``args.out`` and, where present, ``labels``, ``arx_orders``,
    ``arx_rate`` (strings as on the command line) and ``quiet``. Every input is checked
    before any work: at least 1 file, every file present, one label per file, ``DIR``
    writable (created if missing). Writes ``DIR/compare.md``, ``DIR/compare.json`` and
    ``DIR/bode.png``, each to a temporary name first and then renamed.

    Raises
    ------
    ValueError
        For no files, a label count that does not match, bad orders or rate, or an
        unwritable ``DIR``.
    FileNotFoundError
        For a missing episode file.
    """
    files = list(getattr(args, "files", None) or [])
    if not files:
        raise ValueError("mlid compare needs at least 1 episode file; got none")
    for f in files:
        if not Path(f).is_file():
            raise FileNotFoundError(f"no episode file at {str(f)!r}")
    labels = None
    if getattr(args, "labels", None):
        labels = [lab.strip() for lab in args.labels.split(",")]
        if len(labels) != len(files):
            raise ValueError(
                f"--labels gives {len(labels)} label(s) for {len(files)} file(s); "
                "give one label per file"
            )
    orders = _parse_orders(getattr(args, "arx_orders", None))
    rate = _parse_rate(getattr(args, "arx_rate", None))
    out = _prepare_out(args.out)
    result = compare_pilots(files, labels, arx_orders=orders, arx_rate=rate)
    paths = result.save(out)
    if not getattr(args, "quiet", False):
        print(f"mlid compare: {len(result.pilots)} pilot(s)")
        for p in result.pilots:
            wc = p.crossovers.get("arx", {}).get("Hpe")
            wc_text = "n/a" if wc is None else f"{_fmt(_finite(wc.omega_c))} rad/s"
            print(
                f"  {p.label:16s} RMS e {p.rms_e:.4g} rad, Hpe Hc crossover (ARX) {wc_text}, "
                f"status {p.status}"
            )
        for path in paths.values():
            print(f"  wrote {path}")
    return 0
