"""The analysis of an experiment: Table 4 per subject and pooled, VAF, the condition effects.

Nieuwenhuizen et al. (2008), Sec. VI. For every cell (one subject in one condition):

1. the trials are averaged in the time domain (Sec. III.D) and identified with FC and ARX by
   the protocol's recipe (:func:`identification.pipeline.identify`);
2. the pilot model is fitted to each estimate with its CRLB (Eq. (A4),
   :func:`identification.fit.fit_frequency_response`): Table 4;
3. the ARX VAF (Eq. (A3), simulated output) on the averaged data and on every single trial,
   with the averaged data's structure (so the two differ by the data only), and on
   ``bj_trials`` single trials a Box-Jenkins model on orders around it
   (:func:`identification.pem.pem_identify`): the paper's "about 95 % averaged, 85-90 %
   single, Box-Jenkins 1-2 % higher".

Across subjects, the pooled Table 4 is the mean over subjects per condition; its bound is
``sum CRLB_i / n^2``, the bound of the mean of ``n`` independent fits. The condition effect on
every parameter is tested with the repeated-measures ANOVA of
:mod:`mlid.experiment.statistics`, per factor of the conditions (``factors``; the conditions
themselves when none is given).

Where the truth is known (simulated pilot models), every fitted parameter is compared with it
in units of its CRLB standard deviation (Eq. (A4)), and also in units of the standard
deviation its estimate's joint covariance gives (:func:`identification.fit.parameter_covariance`
with :func:`identification.pipeline.arx_frf_covariance` for ARX and
:func:`identification.fourier_covariance.fc_estimate_covariance` for FC). The two differ
because Eq. (A4) treats the estimate's errors as independent over frequency and between
``Hpe`` and ``Hpx``; neither estimate's are: the ARX FRFs at 24 frequencies are functions of
some 25 coefficients fitted to the same data, and an FC estimate shares the interpolated
coefficients of the other forcing function with its neighbours and solves ``Hpe`` and
``Hpx`` from the same two rows (Eqs. 2, 3). On averaged data the fits spread up to four
times the bound.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.fit_results import PilotModelFit
from identification.pilot_model import FIT_PARAMETER_NAMES, PilotModelParameters
from identification.pipeline import Identification
from mlid.experiment.protocol import ExperimentProtocol
from mlid.experiment.runner import Cell
from mlid.experiment.statistics import RepeatedMeasuresResult, rm_anova

__all__ = [
    "METHODS",
    "CellAnalysis",
    "ExperimentAnalysis",
    "analyse_cell",
    "analyse_experiment",
]

#: The identification methods of Table 4.
METHODS = ("fc", "arx")
#: The noise of the Fourier coefficients in the FC estimate's joint covariance
#: (:func:`identification.fourier_covariance.fc_estimate_covariance`): the joint spectrum
#: of ``u`` and ``x`` at the neighbouring bins, which holds the leakage of the simulated
#: (non-periodic) remnant into ``x`` that the loop's ``(1, Hc)`` leaves out above 8 rad/s.
FC_NOISE = "neighbours"


@dataclass(frozen=True, eq=False)
class CellAnalysis:
    """Identification, fits and VAF of one cell.

    Attributes
    ----------
    subject, condition : str
    identification : Identification
        Of the averaged trials.
    fits : dict of str to PilotModelFit
        Per method (``"fc"``, ``"arx"``).
    truth : PilotModelParameters or None
    vaf_averaged : float
        ARX VAF on the averaged data [%].
    vaf_single : ndarray, shape (trials,)
        ARX VAF of each single trial, same structure [%].
    vaf_bj : ndarray, shape (bj_trials,)
        Box-Jenkins VAF of the first ``bj_trials`` single trials [%] (NaN: not usable).
    arx_std_full : dict of str to float
        Standard deviation of each ARX-fitted parameter from the ARX estimate's joint
        covariance (see the module notes) [unit of the parameter].
    fc_std_full : dict of str to float
        The same for the FC-fitted parameters and the FC estimate's joint covariance.
    """

    subject: str
    condition: str
    identification: Identification
    fits: dict[str, PilotModelFit]
    truth: PilotModelParameters | None
    vaf_averaged: float
    vaf_single: NDArray[np.float64]
    vaf_bj: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    arx_std_full: dict[str, float] = field(default_factory=dict)
    fc_std_full: dict[str, float] = field(default_factory=dict)

    def z_scores(self, method: str, std: str = "crlb") -> NDArray[np.float64] | None:
        """``(fitted - true) / std`` of the seven parameters, or ``None`` (no truth).

        ``std``: ``"crlb"`` (the CRLB std, Eq. (A4)) or ``"full"`` (from the estimate's
        joint covariance, :attr:`arx_std_full` or :attr:`fc_std_full`).
        """
        if std not in ("crlb", "full"):
            raise ValueError(f"std must be 'crlb' or 'full'; got {std!r}")
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}; got {method!r}")
        if self.truth is None:
            return None
        fit = self.fits[method]
        if std == "full":
            full = self.arx_std_full if method == "arx" else self.fc_std_full
            sd = np.array([full[n] for n in FIT_PARAMETER_NAMES])
        else:
            sd = np.array([fit.crlb_std[n] for n in FIT_PARAMETER_NAMES])
        return (fit.parameters.fit_vector() - self.truth.fit_vector()) / sd


def analyse_cell(cell: Cell, recipe: Any, bj_trials: int = 0) -> CellAnalysis:
    """Steps 1-3 of the module notes for one cell.

    Parameters
    ----------
    cell : Cell
    recipe : IdentificationSettings
    bj_trials : int
        Single trials also identified with Box-Jenkins.
    """
    from identification.fit import fit_frequency_response, parameter_covariance
    from identification.pipeline import arx_frf_covariance, identify

    avg = identify(cell.episode, recipe.replace(average=True))
    fits = {m: fit_frequency_response(avg.estimate(m), settings=recipe.fit) for m in METHODS}
    assert avg.arx is not None and avg.fc is not None
    frf_cov = {"arx": arx_frf_covariance(avg.arx), "fc": _fc_covariance(cell, recipe, avg)}
    std_full = {}
    for m in METHODS:
        cov = parameter_covariance(fits[m], avg.estimate(m), frf_cov[m])
        std_full[m] = dict(zip(FIT_PARAMETER_NAMES, np.sqrt(np.diag(cov)).tolist(), strict=True))
    orders = avg.arx.estimate.settings["orders"]
    chosen = tuple(orders[k] for k in ("na", "nb_e", "nb_x", "nk_e", "nk_x"))
    single = identify(
        cell.episode, recipe.replace(average=False, methods=("arx",)), arx_orders=chosen
    )
    assert single.arx is not None
    vaf_bj = _bj_vaf(single, chosen, min(bj_trials, cell.episode.n_runs))
    return CellAnalysis(
        subject=cell.subject,
        condition=cell.condition,
        identification=avg,
        fits=fits,
        truth=cell.truth,
        vaf_averaged=float(avg.arx.vaf_percent[0]),
        vaf_single=np.asarray(single.arx.vaf_percent, dtype=float),
        vaf_bj=vaf_bj,
        arx_std_full=std_full["arx"],
        fc_std_full=std_full["fc"],
    )


def _fc_covariance(cell: Cell, recipe: Any, avg: Identification) -> NDArray[np.float64]:
    """The joint covariance of the cell's FC estimate, from the window it was identified on.

    The window and average of :func:`identification.pipeline.identify` are taken again;
    :func:`~identification.fourier_covariance.fc_estimate_covariance` checks that their
    Fourier coefficients give the estimate.
    """
    from identification.fourier_covariance import fc_estimate_covariance
    from identification.pipeline import select_recipe_window

    rec = recipe.replace(average=True)
    ep, _ = select_recipe_window(cell.episode, rec, None, [])
    if ep.u.ndim == 2:
        ep = ep.average()
    assert avg.fc is not None
    return fc_estimate_covariance(avg.fc, ep, plant=rec.hc, noise=FC_NOISE)


def _bj_vaf(single: Identification, orders: tuple[int, ...], n: int) -> NDArray[np.float64]:
    """Box-Jenkins VAF [%] of the first ``n`` single trials, at the ARX working rate."""
    from identification.pem import pem_identify

    out = np.full(n, np.nan)
    assert single.arx is not None
    ep = single.arx.episode
    for i in range(n):
        est = pem_identify(
            ep.run(i),
            structure="bj",
            arx_orders=orders,
            omega=single.omega,
            max_input_omega=float(single.omega.max()),
        )
        if est.settings.get("usable", True):
            out[i] = float(np.atleast_1d(est.settings["vaf_percent"])[0])
    return out


@dataclass(frozen=True, eq=False)
class ExperimentAnalysis:
    """The analysed experiment.

    Attributes
    ----------
    protocol : ExperimentProtocol
    cells : list of CellAnalysis
        Subject-major.
    anova : dict
        ``anova[factor][method][parameter]`` -> :class:`RepeatedMeasuresResult` (or a
        string saying why there is none).
    levels : dict of str to list of str
        The levels of each factor, in the protocol's order.
    """

    protocol: ExperimentProtocol
    cells: list[CellAnalysis]
    anova: dict[str, dict[str, dict[str, RepeatedMeasuresResult | str]]]
    levels: dict[str, list[str]]

    def cell(self, subject: str, condition: str) -> CellAnalysis:
        """The analysis of one cell."""
        for c in self.cells:
            if c.subject == subject and c.condition == condition:
                return c
        raise KeyError(f"no cell {subject}/{condition}")

    def pooled(self, condition: str, method: str) -> dict[str, dict[str, float]]:
        """Mean over subjects of each parameter, its bound ``sum CRLB / n^2`` and the spread.

        Returns ``{"mean": {...}, "crlb": {...}, "std_between": {...}}`` (``std_between`` the
        sample standard deviation over subjects, ``ddof=1``; NaN for one subject).
        """
        fits = [c.fits[method] for c in self.cells if c.condition == condition]
        theta = np.array([f.parameters.fit_vector() for f in fits])
        crlb = np.array([[f.crlb[n] for n in FIT_PARAMETER_NAMES] for f in fits])
        n = len(fits)
        std = theta.std(axis=0, ddof=1) if n > 1 else np.full(theta.shape[1], np.nan)
        names = FIT_PARAMETER_NAMES
        return {
            "mean": dict(zip(names, theta.mean(axis=0).tolist(), strict=True)),
            "crlb": dict(zip(names, (crlb.sum(axis=0) / n**2).tolist(), strict=True)),
            "std_between": dict(zip(names, std.tolist(), strict=True)),
        }

    def truth_summary(self, sigmas: float = 3.0) -> dict[str, Any]:
        """Share of cells whose seven fitted parameters all lie within ``sigmas`` CRLB std.

        Per method: ``cells`` (with a truth), ``within`` (cells all within), ``share``,
        ``parameters_within`` (share of single parameter comparisons), ``max_abs_z``; and
        ``fc_full``, ``arx_full``: the same in units of the std from each estimate's joint
        covariance (:attr:`CellAnalysis.fc_std_full`, :attr:`CellAnalysis.arx_std_full`).
        """
        out: dict[str, Any] = {}
        known = [c for c in self.cells if c.truth is not None]
        keys = [(m, m, "crlb") for m in METHODS] + [(f"{m}_full", m, "full") for m in METHODS]
        for key, m, std in keys:
            z = np.array([c.z_scores(m, std) for c in known]).reshape(-1, len(FIT_PARAMETER_NAMES))
            ok = np.abs(z) <= sigmas
            out[key] = {
                "cells": len(known),
                "within": int(ok.all(axis=1).sum()),
                "share": float(ok.all(axis=1).mean()) if known else float("nan"),
                "parameters_within": float(ok.mean()) if known else float("nan"),
                "max_abs_z": dict(
                    zip(FIT_PARAMETER_NAMES, np.abs(z).max(axis=0).tolist(), strict=True)
                )
                if known
                else {},
            }
        out["sigmas"] = sigmas
        return out

    def vaf_summary(self) -> dict[str, float]:
        """Median VAF [%]: ARX averaged, ARX single trials, BJ and ARX on the same trials."""
        single = np.concatenate([c.vaf_single for c in self.cells])
        bj = np.concatenate([c.vaf_bj for c in self.cells])
        arx_same = np.concatenate([c.vaf_single[: c.vaf_bj.size] for c in self.cells])
        ok = np.isfinite(bj)
        return {
            "arx_averaged_median": float(np.median([c.vaf_averaged for c in self.cells])),
            "arx_averaged_min": float(np.min([c.vaf_averaged for c in self.cells])),
            "arx_single_median": float(np.median(single)),
            "arx_single_p10": float(np.percentile(single, 10)),
            "arx_single_p90": float(np.percentile(single, 90)),
            "bj_trials": int(bj.size),
            "bj_usable": int(ok.sum()),
            "bj_minus_arx_median": float(np.median(bj[ok] - arx_same[ok]))
            if ok.any()
            else float("nan"),
        }


def _factor_levels(protocol: ExperimentProtocol) -> dict[str, dict[str, list[str]]]:
    """``{factor: {level: [conditions]}}``; the conditions themselves when none has factors."""
    if not any(c.factors for c in protocol.conditions):
        return {"condition": {c.name: [c.name] for c in protocol.conditions}}
    out: dict[str, dict[str, list[str]]] = {}
    for c in protocol.conditions:
        for factor, level in c.factors.items():
            out.setdefault(factor, {}).setdefault(level, []).append(c.name)
    return out


def _anova(
    cells: list[CellAnalysis], protocol: ExperimentProtocol
) -> dict[str, dict[str, dict[str, RepeatedMeasuresResult | str]]]:
    """Repeated-measures ANOVA per factor, method and parameter (see the module notes)."""
    subjects = [s.name for s in protocol.subjects]
    by = {(c.subject, c.condition): c for c in cells}
    out: dict[str, dict[str, dict[str, RepeatedMeasuresResult | str]]] = {}
    for factor, levels in _factor_levels(protocol).items():
        out[factor] = {}
        sizes = {len(v) for v in levels.values()}
        for m in METHODS:
            res: dict[str, RepeatedMeasuresResult | str] = {}
            for j, name in enumerate(FIT_PARAMETER_NAMES):
                if len(levels) < 2 or len(subjects) < 2 or len(sizes) != 1:
                    res[name] = "needs >= 2 subjects and >= 2 levels, balanced"
                    continue
                y = np.array(
                    [
                        [
                            np.mean([by[(s, c)].fits[m].parameters.fit_vector()[j] for c in conds])
                            for conds in levels.values()
                        ]
                        for s in subjects
                    ]
                )
                res[name] = rm_anova(y) if np.all(np.isfinite(y)) else "non-finite fits"
            out[factor][m] = res
    return out


def analyse_experiment(
    protocol: ExperimentProtocol, cells: list[Cell], *, progress: bool = False
) -> ExperimentAnalysis:
    """Analyse every cell and the condition effects (see the module notes).

    Parameters
    ----------
    protocol : ExperimentProtocol
    cells : list of Cell
        From :func:`mlid.experiment.runner.run_cells`.
    progress : bool
        A tqdm bar over the cells.
    """
    recipe = protocol.identification_recipe()
    it: Any = cells
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(cells, desc="identify cells", unit="cell")
    analysed = [analyse_cell(c, recipe, protocol.bj_trials) for c in it]
    levels = {f: list(v) for f, v in _factor_levels(protocol).items()}
    return ExperimentAnalysis(
        protocol=protocol, cells=analysed, anova=_anova(analysed, protocol), levels=levels
    )
