"""``mlid compare``: several pilots' recordings identified alike, side by side."""

from __future__ import annotations

import argparse
import math
from typing import Any

from mlid.cli.common import CliError, in_path, out_dir, parse_columns, parse_plant, recipe_arg

__all__ = ["add_compare_arguments", "run_compare"]

#: Options of earlier versions, now fields of the recipe (refused with the way to say it).
_REMOVED = {"arx_orders": ("--arx-orders", "arx_orders"), "arx_rate": ("--arx-rate", "arx_rate")}


def add_compare_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``mlid compare`` (see :func:`run_compare`).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``compare`` sub-parser; gets EPISODE..., ``--out DIR``, ``--labels``,
        ``--recipe`` and ``--quiet`` (and, hidden, the removed ``--arx-orders`` and
        ``--arx-rate``, refused with the recipe field that replaces them).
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
        "--recipe",
        default="default",
        metavar="NAME|FILE.json",
        help="identification recipe of every pilot: 'default' (validated for any recording), "
        "'paper' (the Monte Carlo study's) or a recipe .json (a compare.json works too); the "
        "runs are averaged (default: %(default)s)",
    )
    for flag in ("--arx-orders", "--arx-rate"):
        parser.add_argument(flag, default=None, help=argparse.SUPPRESS)
    parser.add_argument(
        "--columns", help="the files' column names: ft=ref,fd=dis,u=inp,x=y (as mlid identify)"
    )
    parser.add_argument(
        "--plant",
        help="the controlled element: NAME[,KC[,A]] (as mlid identify; default the recipe's)",
    )
    parser.add_argument("--quiet", action="store_true", help="no summary")


def _recipe(args: argparse.Namespace) -> Any:
    """The recipe of ``--recipe``; the removed ``--arx-orders``/``--arx-rate`` refused."""
    for attr, (flag, field) in _REMOVED.items():
        if getattr(args, attr, None) is not None:
            raise CliError(
                f'{flag} was removed: the recipe decides it; put "{field}" in a recipe .json '
                "and pass --recipe FILE.json"
            )
    return recipe_arg(getattr(args, "recipe", None))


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
    """``mlid compare FILES... --out DIR [--labels a,b,...] [--recipe NAME|FILE.json]``:
    write the comparison; returns 0.

    Every pilot is identified with the recipe (:func:`mlid.compare.compare_pilots`), which
    ``compare.json`` records with its key. Every input is checked before any work: at least
    1 file, every file present and readable, one unique label per file, a known recipe or a
    readable recipe file, ``DIR`` an existing writable directory or one that can be
    created. ``DIR`` is created only when the comparison is done and written:
    ``DIR/compare.md``, ``DIR/compare.json`` and ``DIR/bode.png``
    (:meth:`~mlid.compare.PilotComparison.save`). A pilot whose data cannot be identified is
    listed with ``status: failed`` and its reason; it does not stop the others.

    Parameters
    ----------
    args : argparse.Namespace
        ``files`` and ``out``, and where present ``labels``, ``recipe`` (strings as on the
        command line) and ``quiet``.

    Raises
    ------
    CliError
        For no files, a missing or unreadable file, labels that do not match, an unknown
        recipe or a bad recipe file, the removed ``--arx-orders``/``--arx-rate``, or a
        ``DIR`` that cannot be written.
    """
    from mlid.compare import compare_pilots

    files = [in_path(f, "episode file") for f in getattr(args, "files", None) or []]
    if not files:
        raise CliError("mlid compare needs at least 1 episode file; got none")
    labels = _parse_labels(getattr(args, "labels", None), len(files))
    recipe = _recipe(args)
    out = out_dir(args.out)
    if args.plant:
        recipe = recipe.replace(**parse_plant(args.plant))
    columns = parse_columns(args.columns) if args.columns else None
    result = compare_pilots(files, labels, recipe=recipe, columns=columns)
    paths = result.save(out)
    if not getattr(args, "quiet", False):
        print(
            f"mlid compare: {len(result.pilots)} pilot(s), recipe "
            f"{result.settings['recipe_name']} (key {result.settings['recipe_key'][:12]})"
        )
        for p in result.pilots:
            wc = p.crossovers.get("arx", {}).get("Hpe")
            ok = wc is not None and math.isfinite(float(wc.omega_c))
            wc_text = f"{float(wc.omega_c):.4g} rad/s" if ok else "n/a"
            if p.arx_stable is False:
                wc_text = "unstable ARX model"
            rate = "n/a" if p.arx_rate_hz is None else f"{p.arx_rate_hz:g} Hz"
            print(
                f"  {p.label:16s} RMS e {p.rms_e:.4g} rad, ARX at {rate}, "
                f"Hpe Hc crossover (ARX) {wc_text}, "
                f"status {p.status}" + (f" ({p.reason})" if p.reason else "")
            )
        for path in paths.values():
            print(f"  wrote {path}")
    if all(p.fc is None and (p.arx is None or p.arx_stable is False) for p in result.pilots):
        first = result.pilots[0]
        raise CliError(
            f"no pilot could be identified by FC or ARX (the first: {first.label}: "
            f"{first.reason}); the reasons are in {paths.get('markdown', out)}"
        )
    return 0
