"""``mlid identify``: FC or ARX estimates of Hpe and Hpx from a recorded file."""

from __future__ import annotations

import argparse

import numpy as np

from mlid.cli.common import CliError, out_path

__all__ = ["run_identify"]


def _parse_orders(text: str) -> tuple[int, ...]:
    try:
        orders = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise CliError(f"--arx-orders expects NA,NBE,NBX,NKE,NKX integers; got {text!r}") from None
    if len(orders) != 5:
        raise CliError(f"--arx-orders expects 5 integers NA,NBE,NBX,NKE,NKX; got {len(orders)}")
    return orders


def run_identify(args: argparse.Namespace) -> int:
    from identification.episode import Episode

    episode = Episode.load(args.file)
    out = out_path(args.out, (".json",))
    plot_path = out_path(args.plot, (".png",)) if args.plot else None
    omega = None
    if args.omega:
        try:
            lo, hi, n = (float(v) for v in args.omega.split(","))
        except ValueError:
            raise CliError(f"--omega expects LOW,HIGH,N (rad/s); got {args.omega!r}") from None
        if not (0 < lo < hi) or n < 2 or n != int(n):
            raise CliError(f"--omega needs 0 < LOW < HIGH and a whole N >= 2; got {args.omega!r}")
        omega = np.logspace(np.log10(lo), np.log10(hi), int(n))
    if args.method == "fc":
        from identification.fourier import fc_identify

        if omega is not None:
            raise CliError(
                "--omega applies to ARX only: FC estimates exist at the input frequencies"
            )
        if args.arx_orders:
            raise CliError("--arx-orders applies to --method arx only")
        est = fc_identify(episode, average=args.average)
    else:
        from identification.arx import arx_identify

        orders = _parse_orders(args.arx_orders) if args.arx_orders else None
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
