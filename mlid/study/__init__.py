"""The Monte Carlo study of Sec. V of the seed paper, end to end, in chunks.

:func:`run_study` flies the pilot model ``runs`` times (each run its own remnant realisation;
the same forcing functions and parameters), identifies every run with the Fourier-coefficient
(FC) method and with a MISO ARX model, fits the pilot model to both estimates (batched), and
keeps per run only what the report needs (:class:`StudyRuns`: FRFs at the 24 input
frequencies with their analytic standard deviations, fitted parameters with CRLB,
RMSE/WMSE/SMV, crossover frequencies and phase margins, spectra for the coherence). The time
histories are discarded chunk by chunk, and the chunks' runs are accumulated one chunk at a
time (:class:`StudySummary`), so memory stays at a few chunks whatever ``runs`` is.

Modules: :mod:`~mlid.study.settings` (what defines a study), :mod:`~mlid.study.orders` (the
ARX structure held for it), :mod:`~mlid.study.chunk` (one chunk's computation),
:mod:`~mlid.study.results` (the typed per-run results and their flat array layout),
:mod:`~mlid.study.summary` (what the report reads, accumulated chunk by chunk),
:mod:`~mlid.study.chunk_file` (a chunk's file: settings key, row count, sha256, checks),
:mod:`~mlid.study.workers` (the process pool whose workers die with their parent),
:mod:`~mlid.study.leftovers` (temporary files of killed writers),
:mod:`~mlid.study.runner` (executor, resume and what it refuses or repairs),
:mod:`~mlid.study.cluster` (the chunks as Dask tasks, local or on a cluster; optional).
"""

from mlid.study.chunk import ChunkResult, process_chunk
from mlid.study.chunk_file import UnreadableChunkError
from mlid.study.cluster import DaskChunkExecutor, dask_executor
from mlid.study.orders import choose_arx_orders
from mlid.study.results import (
    CHUNK_FORMAT,
    METHOD_LABELS,
    RESPONSES,
    STATISTICS,
    ForcingSpectra,
    MethodRuns,
    RunStatistics,
    Statistic,
    StudyResult,
    StudyRuns,
)
from mlid.study.runner import run_studies, run_study
from mlid.study.settings import (
    DENSE_OMEGA,
    STUDY_TASK,
    TRUE_THETA,
    StudyError,
    StudySettings,
    StudyWarning,
)
from mlid.study.summary import MagnitudeMoments, MethodSummary, StudyAccumulator, StudySummary
from mlid.study.workers import process_pool

__all__ = [
    "CHUNK_FORMAT",
    "DENSE_OMEGA",
    "METHOD_LABELS",
    "RESPONSES",
    "STATISTICS",
    "STUDY_TASK",
    "TRUE_THETA",
    "ChunkResult",
    "DaskChunkExecutor",
    "ForcingSpectra",
    "MagnitudeMoments",
    "MethodRuns",
    "MethodSummary",
    "RunStatistics",
    "Statistic",
    "StudyAccumulator",
    "StudyError",
    "StudyResult",
    "StudyRuns",
    "StudySettings",
    "StudySummary",
    "StudyWarning",
    "UnreadableChunkError",
    "choose_arx_orders",
    "dask_executor",
    "process_chunk",
    "process_pool",
    "run_studies",
    "run_study",
]
