"""``mlid identify``: FC or ARX estimates of Hpe and Hpx from a recorded file, by the recipe."""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.jsonio import to_jsonable
from mlid.cli.common import (
    CliError,
    in_path,
    out_path,
    parse_arx_orders,
    parse_columns,
    parse_plant,
    positive_float,
    recipe_arg,
)

__all__ = [
    "add_identify_arguments",
    "effective_recipe",
    "parse_omega",
    "run_identify",
]


def add_identify_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``mlid identify`` (see :func:`run_identify`).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The ``identify`` sub-parser.
    """
    p.add_argument("file", help="episodes: .npz, .csv or .mat (mlid simulate's or a lab's)")
    p.add_argument("--method", choices=("fc", "arx"), required=True)
    p.add_argument("--out", required=True, help="RESULT.json")
    p.add_argument(
        "--recipe",
        default="default",
        help="identification recipe: 'default' (validated for any recording), 'paper' (the "
        "Monte Carlo study's) or a recipe .json (default: %(default)s)",
    )
    p.add_argument(
        "--columns",
        help="map the file's column names: ft=ref,fd=dis,u=inp,x=y (e = ft - x if absent)",
    )
    p.add_argument(
        "--period",
        type=positive_float,
        help="forcing period [s] for the window, if the file has none",
    )
    p.add_argument(
        "--plant",
        help="the controlled element for FC's uncertainty: NAME[,KC[,A]] with NAME "
        "double-integrator (Kc/s^2, default 4), integrator (Kc/s) or integrator-lag (Kc/(s(s+a)))",
    )
    p.add_argument(
        "--validate", help="held-out runs of the same pilot (a file): VAF of predicting them"
    )
    p.add_argument("--average", action="store_true", help="average the runs first (Sec. III.D)")
    p.add_argument("--plot", help="Bode plot PNG (first run, or the average)")
    p.add_argument("--arx-orders", help="fix the ARX structure: NA,NBE,NBX,NKE,NKX")
    p.add_argument("--omega", help="ARX frequency grid LOW,HIGH,N [rad/s] instead of the inputs")
    p.add_argument(
        "--resample-to", type=positive_float, help="ARX working rate [Hz] instead of the recipe's"
    )
    p.add_argument("--quiet", action="store_true")


def effective_recipe(args: argparse.Namespace) -> Any:
    """The recipe of ``--recipe`` with the command-line overrides applied (and named).

    The recipe runs as it is (both methods for the default recipe: the file records the
    recipe literally, with its key); ``--method`` is added to its methods where it lacks it.
    ``--average``, ``--arx-orders``, ``--resample-to`` and ``--plant`` replace the recipe's
    ``average``, ``arx_orders``, ``arx_rate`` and ``plant``/``Kc``/``plant_pole``. The result
    records the recipe actually used, under its name plus the overridden fields.

    Raises
    ------
    CliError
        For an unknown recipe or a bad recipe file.
    """
    from identification.recipe import RecipeError

    recipe = recipe_arg(args.recipe)
    changes: dict[str, Any] = {}
    if args.method not in recipe.methods:
        changes["methods"] = (*recipe.methods, args.method)
    if args.plant:
        changes.update(parse_plant(args.plant))
    if args.average:
        changes["average"] = True
    if args.arx_orders:
        changes["arx_orders"] = parse_arx_orders(args.arx_orders)
    if args.resample_to is not None:
        changes["arx_rate"] = float(args.resample_to)
    named = sorted(k for k in changes if k not in ("Kc", "plant_pole"))
    if named:
        changes["name"] = f"{recipe.name}+{'+'.join(named)}"
    try:
        return recipe.replace(**changes)
    except RecipeError as exc:
        raise CliError(f"--plant: {exc}") from None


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

    Identifies with :func:`identification.pipeline.identify` and the recipe of ``--recipe``
    (:func:`effective_recipe`); RESULT.json is the method's
    :class:`~identification.frf.FrequencyResponseEstimate` with the recipe, its key, the
    window and the notes in its ``settings`` (and, for ARX, ``stable``, ``vaf_percent``,
    the held-out VAF).

    Parameters
    ----------
    args : argparse.Namespace
        As parsed by :func:`mlid.cli.build_parser`.

    Raises
    ------
    CliError
        For a missing or unreadable file, a bad output path, bad ``--omega``,
        ``--arx-orders`` or ``--columns``, an ARX-only option with ``--method fc``, or an
        unknown recipe.
    """
    import dataclasses

    from identification.episode import Episode
    from identification.pipeline import cross_validation_vaf, identify

    episode_file = in_path(args.file, "episode file")
    validate_file = in_path(args.validate, "--validate file") if args.validate else None
    out = out_path(args.out, (".json",))
    plot_path = out_path(args.plot, (".png",), "--plot") if args.plot else None
    omega = parse_omega(args.omega) if args.omega else None
    columns = parse_columns(args.columns) if args.columns else None
    if args.method == "fc":
        why = {
            "--omega": "FC estimates exist only at the input frequencies of the recording",
            "--arx-orders": "FC has no model orders",
            "--resample-to": "FC works at the recorded rate",
            "--validate": "held-out prediction needs a model (ARX)",
        }
        given = {
            "--omega": args.omega,
            "--arx-orders": args.arx_orders,
            "--resample-to": args.resample_to,
            "--validate": args.validate,
        }
        for flag, value in given.items():
            if value is not None:
                raise CliError(f"{flag}: for --method arx only ({why[flag]})")
    recipe = effective_recipe(args)
    episode = Episode.load(episode_file, columns=columns)
    result = identify(episode, recipe, omega=omega, period=args.period)
    est = result.estimate(args.method)
    extra: dict[str, Any] = {"window": result.window, "notes": result.notes, "file": str(args.file)}
    if result.arx is not None and args.method == "arx":
        arx = result.arx
        if arx.stable.size > 1:
            cv = cross_validation_vaf(arx)
            extra["held_out_vaf_percent"] = cv
            extra["held_out"] = "each run's model predicting the next runs (cyclic), Eq. (A3)"
        if validate_file is not None:
            other = Episode.load(validate_file, columns=columns)
            other = _window_like(other, recipe, args.period)
            extra["validation"] = {
                "file": str(args.validate),
                "vaf_percent": cross_validation_vaf(arx, other),
                "of": "each model predicting the runs of the file (cyclic pairs), Eq. (A3)",
            }
    est = dataclasses.replace(est, settings={**est.settings, **to_jsonable(extra)})
    est.save_json(out)
    if plot_path is not None:
        from identification.plotting import bode_plot

        single = est if est.Hpe.ndim == 1 else est.run(0)
        bode_plot([single], path=plot_path, title=f"{args.file}: {est.method.upper()}")
    if not args.quiet:
        _report(args, est, result, out)
    return 0


def _window_like(other: Any, recipe: Any, period: float | None) -> Any:
    """The held-out file cut to its window by the recipe's rule."""
    from identification.pipeline import select_recipe_window

    return select_recipe_window(other, recipe, period, [])[0]


def _report(args: argparse.Namespace, est: Any, result: Any, out: Any) -> None:
    runs = "" if est.n_runs is None else f" ({est.n_runs} runs)"
    print(
        f"mlid identify: {est.method} estimate at {est.omega.size} frequencies{runs}, "
        f"recipe {result.recipe.name!r}"
    )
    for note in result.notes:
        if args.method == "fc" and "ARX" in note:
            continue  # the recipe ran ARX too; this file holds FC
        print(f"  {note}")
    meaning = {"low_snr": "signal-to-noise ratio below 1: read with care"}
    for name, flag in est.flags.items():
        n = int(np.asarray(flag).sum())
        if n:
            print(
                f"  flagged {name}: {n} of {np.asarray(flag).size} points "
                f"({meaning.get(name, 'NaN: no estimate there')})"
            )
    if result.arx is not None and args.method == "arx":
        vaf = np.asarray(result.arx.vaf_percent, dtype=float)
        print(f"  VAF of the simulated output: median {np.median(vaf):.1f} % (Eq. A3)")
        hv = est.settings.get("validation")
        if hv:
            v = np.asarray(hv["vaf_percent"], dtype=float)
            print(
                f"  VAF on {args.validate}: median {np.nanmedian(v):.1f} %, "
                f"below 0 in {np.mean(v < 0):.0%} of the pairs"
            )
    print(f"  wrote {out}")
