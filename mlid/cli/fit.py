"""``mlid fit``: the pilot model fitted to an identification result, with its CRLB."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from identification.atomic import atomic_write_text
from mlid.cli.common import CliError, out_path

__all__ = ["run_fit"]


def run_fit(args: argparse.Namespace) -> int:
    from identification.fit import fit_pilot_model
    from identification.frf import FrequencyResponseEstimate
    from identification.metrics import crossover, crossover_of
    from identification.pilot_model import hc_frf

    est = FrequencyResponseEstimate.load_json(args.result)
    out = out_path(args.out, (".json",))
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
