"""Experiments as labs run them (Nieuwenhuizen et al. (2008), Sec. VI): a protocol of
subjects x conditions x trials, flown or loaded, identified, fitted, Table 4.

* :mod:`~mlid.experiment.protocol` -- the TOML protocol file (:func:`load_protocol`);
* :mod:`~mlid.experiment.runner` -- every cell flown, stored or read (:func:`run_cells`);
* :mod:`~mlid.experiment.analysis` -- identification, fits, VAF, condition effects
  (:func:`analyse_experiment`);
* :mod:`~mlid.experiment.statistics` -- the repeated-measures ANOVA (:func:`rm_anova`);
* :mod:`~mlid.experiment.report` -- Table 4, VAF, ANOVA, Figs. 16-17 (:func:`write_report`).

:func:`run_experiment` is all of it, as ``mlid experiment PROTOCOL.toml --out DIR`` runs it.
"""

from __future__ import annotations

from pathlib import Path

from mlid.experiment.analysis import CellAnalysis, ExperimentAnalysis, analyse_experiment
from mlid.experiment.protocol import ExperimentProtocol, ProtocolError, load_protocol
from mlid.experiment.runner import Cell, run_cells
from mlid.experiment.statistics import RepeatedMeasuresResult, rm_anova

__all__ = [
    "Cell",
    "CellAnalysis",
    "ExperimentAnalysis",
    "ExperimentProtocol",
    "ProtocolError",
    "RepeatedMeasuresResult",
    "analyse_experiment",
    "load_protocol",
    "rm_anova",
    "run_cells",
    "run_experiment",
]


def run_experiment(
    protocol: str | Path | ExperimentProtocol,
    out: str | Path | None = None,
    *,
    workers: int | None = None,
    progress: bool = False,
) -> ExperimentAnalysis:
    """Fly or load every cell, analyse it, and write the report into ``out`` (if given).

    Parameters
    ----------
    protocol : path or ExperimentProtocol
        The protocol file (:func:`load_protocol`) or a loaded protocol.
    out : path, optional
        The experiment's folder (cells stored in ``out/cells``, resumable; the report
        files of :mod:`mlid.experiment.report`).
    workers : int, optional
        Processes flying cells (default one per core).
    progress : bool
        Progress bars.
    """
    from mlid.experiment.report import write_report

    proto = protocol if isinstance(protocol, ExperimentProtocol) else load_protocol(protocol)
    cells = run_cells(proto, out, workers=workers, progress=progress)
    result = analyse_experiment(proto, cells, progress=progress)
    if out is not None:
        write_report(result, out)
    return result
