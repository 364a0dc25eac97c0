"""``mlid compare``: several pilots' recordings identified alike, side by side."""

from __future__ import annotations

import argparse
import math

from identification.paper import RECOMMENDED_ORDERS, RECOMMENDED_RATE
from mlid.cli.common import CliError, in_path, out_dir, parse_arx_orders

__all__ = ["add_compare_arguments", "run_compare"]


def add_compare_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``mlid compare`` (see :func:`run_compare`).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``compare`` sub-parser; gets EPISODE..., ``--out DIR``, ``--labels``,
        ``--arx-orders``, ``--arx-rate`` and ``--quiet``.
    """
    parser.add_argument(
        "files",
        nargs="+",
        metavar="EPISODE",
        help="episode files (.npz, .mat, .csv), one per pilot",
    )
    parser.add_argument(
        "--out", required=True, metavar="DIR", help="output directory (created when written)"
    )
    parser.add_argument(
        "--labels", default=None, help="comma-separated labels, one per file (default: stems)"
    )
    parser.add_argument(
        "--arx-orders",
        default=None,
        metavar="NA,NBE,NBX,NKE,NKX",
        help="ARX orders and delays at the ARX rate (default "
        + ",".join(map(str, RECOMMENDED_ORDERS))
        + ", validated for the seed paper's data, for every pilot; 'search' for FPE)",
    )
    parser.add_argument(
        "--arx-rate",
        default=None,
        metavar="HZ",
        help=f"ARX sample rate [Hz] (default {RECOMMENDED_RATE:g}, validated for the seed paper's "
        "data; 'native' keeps the recorded rate)",
    )
    parser.add_argument("--quiet", action="store_true", help="no summary")


def _parse_orders(text: str | None) -> tuple[int, ...] | None:
    if text is None:
        return RECOMMENDED_ORDERS
    if text.strip().lower() == "search":
        return None
    return parse_arx_orders(text)


def _parse_rate(text: str | None) -> float | None:
    if text is None:
        return RECOMMENDED_RATE
    if text.strip().lower() == "native":
        return None
    try:
        rate = float(text)
    except ValueError:
        raise CliError(f"--arx-rate expects a rate [Hz] or 'native'; got {text!r}") from None
    if not math.isfinite(rate) or rate <= 0:
        raise CliError(f"--arx-rate must be a positive rate [Hz]; got {text!r}")
    return rate


def _parse_labels(text: str | None, n_files: int) -> list[str] | None:
    if not text:
        return None
    labels = [lab.strip() for lab in text.split(",")]
    if len(labels) != n_files:
        raise CliError(
            f"--labels gives {len(labels)} label(s) for {n_files} file(s); give one label per file"
        )
    if not all(labels):
        raise CliError(f"--labels: every label must be non-empty; got {text!r}")
    dup = sorted({lab for lab in labels if labels.count(lab) > 1})
    if dup:
        raise CliError(f"--labels must be unique; {dup} appear more than once")
    return labels


def run_compare(args: argparse.Namespace) -> int:
    """``mlid compare FILES... --out DIR [--labels a,b,...]``: write the comparison; returns 0.

    Every input is checked before any work: at least 1 file, every file present and
    readable, one unique label per file, ``DIR`` an existing writable directory or one that
    can be created. ``DIR`` is created only when the comparison is done and written:
    ``DIR/compare.md``, ``DIR/compare.json`` and ``DIR/bode.png``
    (:meth:`~mlid.compare.PilotComparison.save`). A pilot whose data cannot be identified is
    listed with ``status: failed`` and its reason; it does not stop the others.

    Parameters
    ----------
    args : argparse.Namespace
        ``files`` and ``out``, and where present ``labels``, ``arx_orders``, ``arx_rate``
        (strings as on the command line) and ``quiet``.

    Raises
    ------
    CliError
        For no files, a missing or unreadable file, labels that do not match, bad orders or
        rate, or a ``DIR`` that cannot be written.
    """
    from mlid.compare import compare_pilots

    files = [in_path(f, "episode file") for f in getattr(args, "files", None) or []]
    if not files:
        raise CliError("mlid compare needs at least 1 episode file; got none")
    labels = _parse_labels(getattr(args, "labels", None), len(files))
    orders = _parse_orders(getattr(args, "arx_orders", None))
    rate = _parse_rate(getattr(args, "arx_rate", None))
    out = out_dir(args.out)
    result = compare_pilots(files, labels, arx_orders=orders, arx_rate=rate)
    paths = result.save(out)
    if not getattr(args, "quiet", False):
        print(f"mlid compare: {len(result.pilots)} pilot(s)")
        for p in result.pilots:
            wc = p.crossovers.get("arx", {}).get("Hpe")
            ok = wc is not None and math.isfinite(float(wc.omega_c))
            wc_text = f"{float(wc.omega_c):.4g} rad/s" if ok else "n/a"
            print(
                f"  {p.label:16s} RMS e {p.rms_e:.4g} rad, Hpe Hc crossover (ARX) {wc_text}, "
                f"status {p.status}" + (f" ({p.reason})" if p.reason else "")
            )
        for path in paths.values():
            print(f"  wrote {path}")
    return 0
