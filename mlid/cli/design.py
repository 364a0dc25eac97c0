"""``mlid design``: a target and a disturbance designed for the task, written as DESIGN.json.

The command line of :func:`identification.design.design_forcing` (Sec. III.C of
Nieuwenhuizen et al. (2008), Table 2, Eq. (22)); the file reads back with
:func:`identification.design.load_design`.
"""

from __future__ import annotations

import argparse

from mlid.cli.common import (
    CliError,
    finite_float,
    nonneg_int,
    out_path,
    positive_float,
    positive_int,
)

__all__ = ["add_design_arguments", "run_design"]


def _numbers(text: str | None, flag: str, kind: type) -> list | None:
    """``"1,2,3"`` as a list of ``kind`` (``None`` stays ``None``)."""
    if text is None:
        return None
    try:
        return [kind(v) for v in text.split(",")]
    except ValueError:
        what = "whole numbers" if kind is int else "numbers"
        raise CliError(f"{flag} expects comma-separated {what}; got {text!r}") from None


def _rate(text: str) -> float | str:
    """``--arx-rate``: ``auto``, ``recorded`` or a rate [Hz] (an ``argparse`` type)."""
    if text in ("auto", "recorded"):
        return text
    try:
        return positive_float(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"expected 'auto', 'recorded' or a rate > 0 [Hz]; got {text!r}"
        ) from None


def add_design_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``mlid design`` (see :func:`run_design`).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The ``design`` sub-parser.
    """
    from identification.design import PHASES, SPECTRA

    p.add_argument("--out", required=True, help="DESIGN.json")
    p.add_argument("--period", type=positive_float, default=81.92, help="period [s] (81.92)")
    p.add_argument("--dt", type=positive_float, default=0.01, help="sample time [s] (0.01)")
    p.add_argument("--lines", type=positive_int, help="lines of each forcing function (default 12)")
    p.add_argument("--band", help="LOW,HIGH line frequencies [rad/s] (default 0.38,16.34)")
    p.add_argument("--target-k", help="the target's harmonics, e.g. 6,9,13 (with --disturbance-k)")
    p.add_argument("--disturbance-k", help="the disturbance's harmonics, e.g. 5,8,11")
    p.add_argument("--spectrum", choices=SPECTRA, default="eq22", help="amplitude shape (eq22)")
    p.add_argument("--target-amplitude", help="given amplitudes of the target's lines [rad]")
    p.add_argument("--disturbance-amplitude", help="given amplitudes of the disturbance's lines")
    p.add_argument("--target-rms", type=positive_float, help="RMS of ft [rad] (0.0648)")
    p.add_argument("--disturbance-rms", type=positive_float, help="RMS of fd (0.0958)")
    p.add_argument(
        "--no-inverse-plant",
        dest="inverse_plant",
        action="store_false",
        help="no 1/|Hc| prefilter on the disturbance",
    )
    p.add_argument("--kc", type=finite_float, default=4.0, help="plant gain of Kc/s^2 (4)")
    p.add_argument("--phases", choices=PHASES, default="low-crest", help="(low-crest)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="phase seed (0)")
    p.add_argument(
        "--arx-rate",
        type=_rate,
        help="ARX rate the inputs must lie below: auto (the recipe's rule), recorded or HZ",
    )
    p.add_argument("--measurement-time", type=positive_float, help="window [s] (one period)")
    p.add_argument("--quiet", action="store_true")


def run_design(args: argparse.Namespace) -> int:
    """``mlid design --out DESIGN.json``: design ``ft`` and ``fd``, write them; returns 0.

    Prints both forcing functions' lines and crest factors and the ARX Nyquist frequency
    the inputs lie below.

    Parameters
    ----------
    args : argparse.Namespace
        As parsed by :func:`mlid.cli.build_parser`.

    Raises
    ------
    CliError
        For a bad output path or a list that is not numbers.
    identification.design.DesignError
        For a design that cannot be built (overlapping lines, an input above the ARX
        Nyquist frequency, a period that is not whole samples, too many lines for the band).
    """
    from identification.design import design_forcing

    out = out_path(args.out, (".json",))
    band = _numbers(args.band, "--band", float)
    if band is not None and len(band) != 2:
        raise CliError(f"--band expects LOW,HIGH [rad/s]; got {args.band!r}")
    design = design_forcing(
        args.period,
        args.dt,
        lines=args.lines,
        band=None if band is None else (band[0], band[1]),
        target_k=_numbers(args.target_k, "--target-k", int),
        disturbance_k=_numbers(args.disturbance_k, "--disturbance-k", int),
        spectrum=args.spectrum,
        target_amplitude=_numbers(args.target_amplitude, "--target-amplitude", float),
        disturbance_amplitude=_numbers(
            args.disturbance_amplitude, "--disturbance-amplitude", float
        ),
        target_rms=args.target_rms,
        disturbance_rms=args.disturbance_rms,
        inverse_plant=args.inverse_plant,
        Kc=args.kc,
        phases=args.phases,
        seed=args.seed,
        arx_rate=args.arx_rate,
        measurement_time=args.measurement_time,
    )
    design.save(out)
    if not args.quiet:
        for name, ms, cf in (
            ("target", design.target, design.crest_factor_target),
            ("disturbance", design.disturbance, design.crest_factor_disturbance),
        ):
            print(
                f"mlid design: {name} k={ms.k.tolist()}, rms {ms.rms():.4g}, crest factor {cf:.3f}"
            )
        print(
            f"  inputs up to {design.max_omega:.4g} rad/s, below the Nyquist frequency "
            f"{design.arx_nyquist:.4g} rad/s of the ARX rate {design.arx_rate:g} Hz"
        )
        print(f"  wrote {out}")
    return 0
