"""The report of a Monte Carlo study: Table 3, Figs. 8-15, significance tests, summary.

Modules: :mod:`~mlid.report.tables` (Table 3, the ANOVA), :mod:`~mlid.report.measures`
(the numbers the figures draw), :mod:`~mlid.report.figures` (Figs. 8-15),
:mod:`~mlid.report.readings` (the sentences that read them, computed, beside the paper's),
:mod:`~mlid.report.writer` (:func:`write_report`), :mod:`~mlid.report.folder` (the
report folder: staged, published with its manifest last, checked by :func:`read_report`).
"""

from mlid.report.figures import study_figures, sweep_figures
from mlid.report.folder import ReportError, read_report
from mlid.report.tables import parameter_table, significance_tests
from mlid.report.writer import write_report

__all__ = [
    "ReportError",
    "parameter_table",
    "read_report",
    "significance_tests",
    "study_figures",
    "sweep_figures",
    "write_report",
]
