"""``mlid fit``: the pilot model fitted to an identification result, with its CRLB."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from identification.atomic import atomic_write_text
from identification.jsonio import dumps
from mlid.cli.common import CliError, in_path, out_path

if TYPE_CHECKING:
    from identification.fit_results import PilotModelFit

__all__ = ["add_fit_arguments", "run_fit"]


def add_fit_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``mlid fit`` (see :func:`run_fit`).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The ``fit`` sub-parser; gets RESULT, ``--out``, ``--run``, ``--plot``, ``--quiet``.
    """
    p.add_argument("result", help="RESULT.json from mlid identify")
    p.add_argument("--out", required=True, help="FIT.json")
    p.add_argument("--run", type=int, help="run index when RESULT.json holds several runs")
    p.add_argument("--plot", nargs="?", const=True, help="Bode plot PNG (default FIT.png)")
    p.add_argument("--quiet", action="store_true")


def _plot_path(plot: str | bool | None, out: Path) -> Path | None:
    """``--plot`` without a value: FIT.png beside FIT.json; with one: that PNG (checked)."""
    if not plot:
        return None
    if plot is True:
        return out.with_suffix(".png")
    return out_path(plot, (".png",), "--plot")


def _bounds_note(fit: PilotModelFit) -> str:
    """``"; on bounds (not estimates): tau_vl=20 (upper)"``, or ``""`` when none is."""
    at = fit.at_bounds
    if not at:
        return ""
    listed = ", ".join(f"{n}={getattr(fit.parameters, n):.4g} ({side})" for n, side in at.items())
    return f"; on bounds (not estimates): {listed}"


#: Least VAF [%] of the fitted model's FRFs against the estimate (both ``Hpe`` and ``Hpx``)
#: for a usable fit. Fits of the seed paper's estimates reach 90 % and more; the fit of a
#: recording read in the wrong units (t in milliseconds: frequencies 1000x low) ends at
#: 3.7 % / 0.1 % (bad-inputs inventory, options-39).
USABLE_VAF = 50.0


def _usable(fit: PilotModelFit) -> tuple[bool, list[str]]:
    """Whether the fit is usable, and why not: solver, bounds, VAF."""
    why = []
    if not fit.converged:
        why.append("the solver did not converge")
    if fit.any_on_bound:
        why.append(f"parameters on bounds ({', '.join(fit.at_bounds)})")
    low = [
        f"{n} {v:.1f} %"
        for n, v in (("Hpe", fit.vaf_Hpe), ("Hpx", fit.vaf_Hpx))
        if not v >= USABLE_VAF
    ]
    if low:
        why.append(f"VAF below {USABLE_VAF:g} % ({', '.join(low)})")
    return not why, why


def _fit_inputs(est: Any, name: str) -> tuple[Any, Any, Any]:
    """The estimate at its usable frequencies (flagged ones are NaN), the recipe's fit
    settings and the recipe's plant ``hc(omega)`` (the recipe recorded in the result, else the
    defaults: the seed paper's ``4/s^2``)."""
    from identification.fit import FitSettings
    from identification.frf import ESTIMATE_ARRAYS
    from identification.recipe import IdentificationSettings, RecipeError

    keep = np.isfinite(est.Hpe) & np.isfinite(est.Hpx)
    for v in (est.std_mag_Hpe, est.std_mag_Hpx):
        if v is not None:
            keep &= np.isfinite(v)
    if not keep.any():
        raise CliError(f"{name}: no frequency with a finite estimate (flags: {sorted(est.flags)})")
    if not keep.all():
        cut = {
            n: np.asarray(v)[keep] for n in ESTIMATE_ARRAYS if (v := getattr(est, n)) is not None
        }
        flags = {k: np.asarray(v)[keep] for k, v in est.flags.items()}
        est = dataclasses.replace(est, omega=est.omega[keep], flags=flags, **cut)
    recipe = IdentificationSettings.default()
    record = est.settings.get("recipe")
    if isinstance(record, dict):
        try:
            recipe = IdentificationSettings.from_dict(record, source=name)
        except RecipeError as exc:
            raise CliError(f"{name}: its recorded recipe is not readable ({exc})") from None
    settings = recipe.fit if isinstance(record, dict) else FitSettings()
    return est, settings, recipe.hc


def run_fit(args: argparse.Namespace) -> int:
    """``mlid fit RESULT.json --out FIT.json``: fit the pilot model (Fig. 5); returns 0.

    Writes the fitted parameters with their CRLB (Eq. (A4)), which of them ended on a bound
    of the fit (``on_bound``, ``any_on_bound``, ``at_bounds``; said in the printed line too),
    and the crossover frequency [rad/s] and phase margin [deg] of ``Hpe Hc`` and ``Hpx Hc``
    of the fitted model and of the estimate, as strict JSON (``null`` where there is no
    crossover).

    Parameters
    ----------
    args : argparse.Namespace
        ``result`` (RESULT.json of ``mlid identify``), ``out``, ``run`` (run index or
        ``None``), ``plot`` (``None``, ``True`` or a PNG path) and ``quiet``, as parsed by
        :func:`mlid.cli.build_parser`.

    Raises
    ------
    CliError
        For a missing or unreadable RESULT.json, a bad output path, or a missing or
        out-of-range ``--run`` for a result that holds several runs.
    """
    from identification.fit import fit_pilot_model
    from identification.frf import FrequencyResponseEstimate
    from identification.metrics import crossover

    result = in_path(args.result, "identification result")
    out = out_path(args.out, (".json",))
    plot_path = _plot_path(args.plot, out)
    est = FrequencyResponseEstimate.load_json(result)
    if est.Hpe.ndim != 1:
        if args.run is None:
            raise CliError(
                f"{args.result} holds {est.n_runs} runs; choose one with --run I "
                "(or identify with --average)"
            )
        if not 0 <= args.run < est.n_runs:
            raise CliError(f"--run {args.run}: {args.result} holds runs 0..{est.n_runs - 1}")
        est = est.run(args.run)
    n_all = est.omega.size
    est, fit_settings, plant = _fit_inputs(est, args.result)
    fit = fit_pilot_model(
        est.omega, est.Hpe, est.Hpx, est.std_mag_Hpe, est.std_mag_Hpx, settings=fit_settings
    )
    p = fit.parameters
    d = fit.to_json_dict()
    usable, why = _usable(fit)
    d["solver_converged"] = bool(fit.converged)
    d["converged"] = usable
    d["usable"] = usable
    d["not_usable_because"] = why
    d["usable_rule"] = (
        f"the solver converged, no parameter on a bound, VAF of Hpe and Hpx >= {USABLE_VAF:g} %"
    )
    d["frequencies_used"] = int(est.omega.size)
    d["frequencies_dropped"] = int(n_all - est.omega.size)
    model = fit.crossovers(hc=plant)
    hc = plant(est.omega)
    data = {"Hpe": crossover(est.omega, est.Hpe * hc), "Hpx": crossover(est.omega, est.Hpx * hc)}
    d["crossover_rad_s"] = {k: c.omega_c for k, c in model.items()}
    d["phase_margin_deg"] = {k: c.phase_margin_deg for k, c in model.items()}
    d["estimate_crossover_rad_s"] = {k: c.omega_c for k, c in data.items()}
    d["estimate_phase_margin_deg"] = {k: c.phase_margin_deg for k, c in data.items()}
    d["source"] = {"result": str(args.result), "method": est.method}
    atomic_write_text(out, dumps(d))
    if plot_path is not None:
        from identification.plotting import bode_plot

        wd = np.logspace(np.log10(est.omega.min() * 0.8), np.log10(est.omega.max() * 1.25), 300)
        fitted = FrequencyResponseEstimate(omega=wd, Hpe=p.Hpe(wd), Hpx=p.Hpx(wd), method="fit")
        bode_plot([est, fitted], labels=[est.method.upper(), "fitted model"], path=plot_path)
    if not usable:
        print(f"mlid: warning: the fit is not usable: {'; '.join(why)}", file=sys.stderr)
    if not args.quiet:
        print(
            "mlid fit: "
            + ", ".join(f"{k}={v:.4g}" for k, v in d["parameters"].items())
            + _bounds_note(fit)
        )
        print(
            f"  Hpe Hc crossover {model['Hpe'].omega_c:.4g} rad/s, "
            f"phase margin {model['Hpe'].phase_margin_deg:.4g} deg"
        )
        print(f"  wrote {out}")
    return 0
