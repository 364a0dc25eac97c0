"""The ``mlid`` command line: simulate, identify, fit.

Every user error (bad arguments, unreadable files) ends with a one-line message on stderr and
exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from agents.argtypes import finite_float, positive_int
from identification.atomic import atomic_write_text

__all__ = ["main"]


class CliError(Exception):
    """A user error reported as ``mlid: error: ...`` with exit status 2."""


def _out_path(text: str, suffixes: Sequence[str]) -> Path:
    path = Path(text)
    if path.suffix.lower() not in suffixes:
        raise CliError(f"--out {text!r}: unknown suffix; expected one of {', '.join(suffixes)}")
    if not path.parent.exists():
        raise CliError(f"--out {text!r}: directory {str(path.parent)!r} does not exist")
    return path


# ------------------------------------------------------------------ simulate
def _cmd_simulate(args: argparse.Namespace) -> int:
    if args.agent is not None:
        from agents.rl_agent import run_simulate_agent

        if args.remnant_ratio is not None or args.from_rest:
            raise CliError(
                "--remnant-ratio and --from-rest apply to the pilot model; an agent flies from "
                "rest with its own motor noise (if trained with one)"
            )
        _out_path(args.out, (".npz", ".csv", ".mat"))
        return run_simulate_agent(args)
    from agents.simulation import simulate_pilot_model
    from mlid_env.task import TrackingTask

    out = _out_path(args.out, (".npz", ".csv", ".mat"))
    if out.suffix.lower() == ".csv" and args.runs != 1:
        raise CliError(
            f"a .csv file holds one run; asked for --runs {args.runs} (use .npz or .mat)"
        )
    if args.remnant_ratio is None:
        args.remnant_ratio = 0.1
    if not 0.0 <= args.remnant_ratio <= 0.9:
        raise CliError(f"--remnant-ratio must be in [0, 0.9]; got {args.remnant_ratio}")
    try:
        task = TrackingTask(motion_cues=True, run_in=args.run_in)
    except (TypeError, ValueError) as exc:
        raise CliError(f"--run-in: {exc}") from None
    t0 = time.perf_counter()
    episode = simulate_pilot_model(
        args.runs,
        task=task,
        remnant_ratio=args.remnant_ratio,
        seed=args.seed,
        steady_state=not args.from_rest,
        progress=args.runs >= 200 and not args.quiet,
    )
    if args.runs == 1:
        episode = episode.run(0)
    episode.save(out)
    wall = time.perf_counter() - t0
    st = episode.stacked()
    ratio = st.n.var(axis=1) / st.u.var(axis=1)
    rms_e = np.sqrt(np.mean(st.e**2, axis=1))
    rms_u = np.sqrt(np.mean(st.u**2, axis=1))
    if not args.quiet:
        print(f"mlid simulate: {args.runs} run(s) of the pilot model, seed {args.seed}")
        print(f"  window        {st.n_samples} samples at dt = {st.dt} s ({st.duration:.2f} s)")
        start = f"from rest, run-in {args.run_in} s" if args.from_rest else "periodic steady state"
        print(f"  start         {start}")
        print(f"  RMS e         {rms_e.mean():.4f} rad (mean over runs)")
        print(f"  RMS u         {rms_u.mean():.4f} (mean over runs)")
        print(f"  var(n)/var(u) {ratio.mean():.4f} (asked {args.remnant_ratio})")
        print(f"  wrote         {out} in {wall:.1f} s")
    return 0


# --------------------------------------------------------------------- train
def _cmd_train(args: argparse.Namespace) -> int:
    from agents.rl_agent import run_train

    return run_train(args)


# ------------------------------------------------------------------- compare
def _cmd_compare(args: argparse.Namespace) -> int:
    from agents.compare import run_compare

    return run_compare(args)


# ------------------------------------------------------------------ identify
def _parse_orders(text: str) -> tuple[int, ...]:
    try:
        orders = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise CliError(f"--arx-orders expects NA,NBE,NBX,NKE,NKX integers; got {text!r}") from None
    if len(orders) != 5:
        raise CliError(f"--arx-orders expects 5 integers NA,NBE,NBX,NKE,NKX; got {len(orders)}")
    return orders


def _cmd_identify(args: argparse.Namespace) -> int:
    from identification.episode import Episode

    episode = Episode.load(args.file)
    out = _out_path(args.out, (".json",))
    plot_path = _out_path(args.plot, (".png",)) if args.plot else None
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


def _cmd_fit(args: argparse.Namespace) -> int:
    from identification.fit import fit_pilot_model
    from identification.frf import FrequencyResponseEstimate
    from identification.metrics import crossover, crossover_of
    from identification.pilot_model import hc_frf

    est = FrequencyResponseEstimate.load_json(args.result)
    out = _out_path(args.out, (".json",))
    if est.Hpe.ndim != 1:
        if args.run is None:
            raise CliError(
                f"{args.result} holds {est.n_runs} runs; choose one with --run I "
                "(or identify with --average)"
            )
        if not 0 <= args.run < est.n_runs:
            raise CliError(f"--run {args.run}: {args.result} holds runs 0..{est.n_runs - 1}")
        est = est.run(args.run)
    fit = fit_pilot_model(est.omega, est.Hpe, est.Hpx, est.std_mag_Hpe, est.std_mag_Hpx)
    p = fit.parameters
    d = fit.to_json_dict()
    model = {
        "Hpe": crossover_of(lambda w: p.Hpe(w) * hc_frf(w)),
        "Hpx": crossover_of(lambda w: p.Hpx(w) * hc_frf(w)),
    }
    hc = hc_frf(est.omega)
    data = {"Hpe": crossover(est.omega, est.Hpe * hc), "Hpx": crossover(est.omega, est.Hpx * hc)}

    def num(v: object) -> float | None:
        f = float(np.asarray(v))
        return None if not np.isfinite(f) else f

    d["crossover_rad_s"] = {k: num(c.omega_c) for k, c in model.items()}
    d["phase_margin_deg"] = {k: num(c.phase_margin_deg) for k, c in model.items()}
    d["estimate_crossover_rad_s"] = {k: num(c.omega_c) for k, c in data.items()}
    d["estimate_phase_margin_deg"] = {k: num(c.phase_margin_deg) for k, c in data.items()}
    d["source"] = {"result": str(args.result), "method": est.method}
    atomic_write_text(out, json.dumps(d, indent=1))
    if args.plot:
        from identification.frf import FrequencyResponseEstimate as FRE
        from identification.plotting import bode_plot

        wd = np.logspace(np.log10(est.omega.min() * 0.8), np.log10(est.omega.max() * 1.25), 300)
        fitted = FRE(omega=wd, Hpe=p.Hpe(wd), Hpx=p.Hpx(wd), method="fit")
        plot_path = Path(args.plot) if isinstance(args.plot, str) else out.with_suffix(".png")
        bode_plot([est, fitted], labels=[est.method.upper(), "fitted model"], path=plot_path)
    if not args.quiet:
        print("mlid fit: " + ", ".join(f"{k}={v:.4g}" for k, v in d["parameters"].items()))
        print(
            f"  Hpe Hc crossover {d['crossover_rad_s']['Hpe']} rad/s, "
            f"phase margin {d['phase_margin_deg']['Hpe']} deg"
        )
        print(f"  wrote {out}")
    return 0


# ----------------------------------------------------------------- reproduce
def _cmd_reproduce(args: argparse.Namespace) -> int:
    from agents.report import write_report
    from agents.study import StudyError, StudySettings, run_study

    t0 = time.perf_counter()
    try:
        settings = StudySettings(
            runs=args.runs,
            seed=args.seed,
            remnant_ratio=args.remnant_ratio,
            chunk_size=args.chunk_size,
        )
    except StudyError as exc:
        raise CliError(str(exc)) from None
    sweep_values: list[float] = []
    if args.sweep_remnant:
        try:
            sweep_values = [float(v) for v in args.sweep_remnant.split(",") if v.strip()]
        except ValueError:
            raise CliError(
                f"--sweep-remnant expects comma-separated numbers; got {args.sweep_remnant!r}"
            ) from None
        bad = [v for v in sweep_values if not 0 < v <= 0.9]
        if bad:
            raise CliError(f"--sweep-remnant values must be in (0, 0.9]; got {bad}")
    out = Path(args.out)
    try:
        result = run_study(settings, out, progress=not args.quiet)
        # The main report first: a failing sweep must not lose it.
        summary = write_report(result, out, extra_times={"total": time.perf_counter() - t0})
        sweep = []
        for r in sweep_values:
            # The sweep reads r as the remnant's share of the control power (Sec. V.B.6),
            # reachable for any r < 1; see README.
            s_r = StudySettings(
                runs=args.sweep_runs,
                seed=args.seed,
                remnant_ratio=r,
                remnant_definition="contribution",
                chunk_size=args.chunk_size,
                arx_orders=result.arx_orders,
            )
            sweep.append((r, run_study(s_r, out / "sweep" / f"r{r:g}", progress=not args.quiet)))
    except StudyError as exc:
        raise CliError(str(exc)) from None
    if sweep:
        summary = write_report(
            result, out, sweep=sweep, extra_times={"total": time.perf_counter() - t0}
        )
    if not args.quiet:
        print(f"mlid reproduce: {summary['runs']} runs in {time.perf_counter() - t0:.1f} s")
        print(f"  Table 3 direction (ARX < FC for all 7): {summary['table3_direction_holds']}")
        print(f"  report: {out / 'report.md'}")
    return 0


# ---------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    from agents.compare import add_compare_arguments
    from agents.rl_cli import add_agent_arguments, add_train_arguments

    parser = argparse.ArgumentParser(
        prog="mlid",
        description="Multiloop identification of human (and not so human) pilots.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("simulate", help="fly the pilot model through the roll-tracking env")
    p.add_argument("--runs", type=positive_int, default=1, help="number of runs (default 1)")
    p.add_argument("--seed", type=int, default=0, help="remnant seed (default 0)")
    p.add_argument(
        "--remnant-ratio",
        type=finite_float,
        default=None,
        help="var(n)/var(u) in [0, 0.9] (default 0.1; pilot model only)",
    )
    p.add_argument(
        "--run-in",
        type=finite_float,
        default=8.08,
        help="run-in before the window [s] (default 8.08); with the default steady-state start "
        "the window is periodic and the run-in only sets its time origin",
    )
    p.add_argument(
        "--from-rest",
        action="store_true",
        help="start from rest after --run-in instead of the periodic steady state",
    )
    p.add_argument("--out", required=True, help="output file: .npz, .csv (one run) or .mat")
    p.add_argument("--quiet", action="store_true", help="no summary, no progress bar")
    add_agent_arguments(p)
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("train", help="train an RL agent (stable-baselines3) on the task")
    add_train_arguments(p)
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("identify", help="identify Hpe and Hpx from recorded episodes")
    p.add_argument("file", help="episodes: .npz, .csv or .mat (as mlid simulate writes them)")
    p.add_argument("--method", choices=("fc", "arx"), required=True)
    p.add_argument("--average", action="store_true", help="average the runs first (Sec. III.D)")
    p.add_argument("--out", required=True, help="RESULT.json")
    p.add_argument("--plot", help="Bode plot PNG (first run, or the average)")
    p.add_argument("--arx-orders", help="fix the ARX structure: NA,NBE,NBX,NKE,NKX")
    p.add_argument("--omega", help="ARX frequency grid LOW,HIGH,N [rad/s] instead of the inputs")
    p.add_argument("--resample-to", type=finite_float, help="ARX: resample to this rate [Hz] first")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_identify)

    p = sub.add_parser("fit", help="fit the pilot model to an identification result")
    p.add_argument("result", help="RESULT.json from mlid identify")
    p.add_argument("--out", required=True, help="FIT.json")
    p.add_argument("--run", type=int, help="run index when RESULT.json holds several runs")
    p.add_argument("--plot", nargs="?", const=True, help="Bode plot PNG (default FIT.png)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_fit)

    p = sub.add_parser("compare", help="identify several pilots alike and compare them")
    add_compare_arguments(p)
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("reproduce", help="the Monte Carlo study of the seed paper, Sec. V")
    p.add_argument("--runs", type=int, default=10_000, help="runs (default 10000, as the paper)")
    p.add_argument("--seed", type=int, default=0, help="study seed (default 0)")
    p.add_argument(
        "--remnant-ratio", type=finite_float, default=0.1, help="var(n)/var(u) (default 0.1)"
    )
    p.add_argument("--out", default="mlid-report", help="report directory (default ./mlid-report)")
    p.add_argument(
        "--chunk-size", type=positive_int, default=1000, help="runs per chunk (default 1000)"
    )
    p.add_argument(
        "--sweep-remnant",
        default="",
        help="comma-separated remnant ratios for Figs. 14-15, e.g. 0.05,0.1,0.2,0.3,0.4,0.5",
    )
    p.add_argument("--sweep-runs", type=positive_int, default=500, help="runs per sweep point")
    p.add_argument("--quiet", action="store_true", help="no progress bars, no summary")
    p.set_defaults(func=_cmd_reproduce)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``mlid`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except CliError as exc:
        parser.exit(2, f"mlid: error: {exc}\n")
    except (ValueError, TypeError, IndexError, FileNotFoundError, OSError) as exc:
        parser.exit(2, f"mlid: error: {exc}\n")
    return 2  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
