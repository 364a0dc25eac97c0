"""``mlid identify``: FC or ARX estimates of Hpe and Hpx from a recorded file."""

from __future__ import annotations

import argparse
import math

import numpy as np
from numpy.typing import NDArray

from mlid.cli.common import CliError, in_path, out_path, parse_arx_orders, positive_float

__all__ = ["add_identify_arguments", "parse_omega", "run_identify"]


def add_identify_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``mlid identify`` (see :func:`run_identify`).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The ``identify`` sub-parser; gets FILE, ``--method``, ``--average``, ``--out``,
        ``--plot``, the ARX options ``--arx-orders``, ``--omega``, ``--resample-to``, and
        ``--quiet``.
    """
    p.add_argument("file", help="episodes: .npz, .csv or .mat (as mlid simulate writes them)")
    p.add_argument("--method", choices=("fc", "arx"), required=True)
    p.add_argument("--average", action="store_true", help="average the runs first (Sec. III.D)")
    p.add_argument("--out", required=True, help="RESULT.json")
    p.add_argument("--plot", help="Bode plot PNG (first run, or the average)")
    p.add_argument("--arx-orders", help="fix the ARX structure: NA,NBE,NBX,NKE,NKX")
    p.add_argument("--omega", help="ARX frequency grid LOW,HIGH,N [rad/s] instead of the inputs")
    p.add_argument(
        "--resample-to", type=positive_float, help="ARX: resample to this rate [Hz] first"
    )
    p.add_argument("--quiet", action="store_true")


def parse_omega(text: str) -> NDArray[np.float64]:
    """``--omega LOW,HIGH,N``: ``N`` log-spaced frequencies from ``LOW`` to ``HIGH`` [rad/s].

    Parameters
    ----------
    text : str
        The argument as given: two finite frequencies ``0 < LOW < HIGH`` [rad/s] and a
        whole number ``N >= 2``.

    Raises
    ------
    CliError
        For anything else.
    """
    try:
        lo, hi, n = (float(v) for v in text.split(","))
    except ValueError:
        raise CliError(f"--omega expects LOW,HIGH,N (rad/s); got {text!r}") from None
    finite = all(math.isfinite(v) for v in (lo, hi, n))
    if not (finite and 0 < lo < hi and n >= 2 and n == int(n)):
        raise CliError(
            f"--omega needs finite 0 < LOW < HIGH [rad/s] and a whole N >= 2; got {text!r}"
        )
    return np.logspace(np.log10(lo), np.log10(hi), int(n))


def run_identify(args: argparse.Namespace) -> int:
    """``mlid identify FILE --method fc|arx --out RESULT.json``: write it; returns 0.

    Parameters
    ----------
    args : argparse.Namespace
        ``file``, ``method`` (``"fc"`` or ``"arx"``), ``average``, ``out``, ``plot``,
        ``arx_orders``, ``omega``, ``resample_to`` [Hz] and ``quiet``, as parsed by
        :func:`mlid.cli.build_parser`.

    Raises
    ------
    CliError
        For a missing or unreadable file, a bad output path, bad ``--omega`` or
        ``--arx-orders``, or an ARX-only option with ``--method fc``.
    """
    from identification.episode import Episode

    episode_file = in_path(args.file, "episode file")
    out = out_path(args.out, (".json",))
    plot_path = out_path(args.plot, (".png",), "--plot") if args.plot else None
    omega = parse_omega(args.omega) if args.omega else None
    if args.method == "fc":
        arx_only = {
            "--omega": args.omega,
            "--arx-orders": args.arx_orders,
            "--resample-to": args.resample_to,
        }
        given = [flag for flag, value in arx_only.items() if value is not None]
        if given:
            raise CliError(
                f"{', '.join(given)}: for --method arx only (FC estimates exist at the "
                "input frequencies of the recorded data)"
            )
    orders = parse_arx_orders(args.arx_orders) if args.arx_orders else None
    episode = Episode.load(episode_file)
    if args.method == "fc":
        from identification.fourier import fc_identify

        est = fc_identify(episode, average=args.average)
    else:
        from identification.arx import arx_identify

        est = arx_identify(
            episode,
            orders=orders,
            average=args.average,
            omega=omega,
            resample_to=args.resample_to,
        )
    est.save_json(out)
    if plot_path is not None:
        from identification.plotting import bode_plot

        single = est if est.Hpe.ndim == 1 else est.run(0)
        bode_plot([single], path=plot_path, title=f"{args.file}: {est.method.upper()}")
    if not args.quiet:
        runs = "" if est.n_runs is None else f" ({est.n_runs} runs)"
        print(f"mlid identify: {est.method} estimate at {est.omega.size} frequencies{runs}")
        print(f"  wrote {out}")
    return 0
