"""Per-run results of the Monte Carlo study: one typed structure from chunk to report.

A chunk (:func:`mlid.study.chunk.process_chunk`) returns a :class:`StudyRuns` for its runs;
the runner takes the chunks one at a time into the study's
:class:`~mlid.study.summary.StudySummary` (per-run scalars kept, per-run FRFs accumulated),
which the report reads. :meth:`StudyRuns.concatenate` joins chunks whole (tests compare
the two).
What a run keeps is defined here, once:

* :class:`RunStatistics` -- for one response function (``Hpe`` or ``Hpx``) the statistics
  of Eq. (A1) and the crossover frequency and phase margin of ``H Hc`` (Fig. 13). Each field
  carries its label and whether it is a property of the open loop (compared as an error
  against the true model's); the report's tables and figures iterate :data:`STATISTICS`, so
  a new statistic is one new field.
* :class:`MethodRuns` -- for one identification method the estimates at the input
  frequencies with their analytic standard deviations, the fitted parameters with their
  CRLB, and the statistics of the estimate and of the fitted model. A new method is one more
  entry of :data:`METHOD_LABELS` (and its computation in the chunk).
* :class:`ForcingSpectra` -- spectra summed over runs for the coherence of Eq. (A2).
* :class:`StudyRuns` -- all of it, plus the first run's continuous ARX estimate (Fig. 8) and
  every run's status (:data:`RUN_STATUS`): a run whose identification or fit the toolkit
  refused (a singular FC run, a zero standard deviation, a diverged estimate) is a NaN row in
  every per-run figure of every method, with its reason code and the error's message;
* :class:`StudyResult` -- what the report reads of a study's runs
  (:class:`~mlid.study.summary.StudySummary`, accumulated chunk by chunk) with its settings,
  ARX orders and times.

:meth:`StudyRuns.to_arrays` and :meth:`StudyRuns.from_arrays` give the flat name -> array
mapping a chunk file (``.npz``) stores, tagged with :data:`CHUNK_FORMAT`.
"""

from __future__ import annotations

import dataclasses
import functools
import operator
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from identification.frf import FrequencyResponseEstimate
from mlid.study.settings import StudySettings

if TYPE_CHECKING:
    from mlid.study.summary import StudySummary

__all__ = [
    "CHUNK_FORMAT",
    "METHOD_LABELS",
    "RESPONSES",
    "RUN_STATUS",
    "STATISTICS",
    "ForcingSpectra",
    "MethodRuns",
    "RunStatistics",
    "Statistic",
    "StudyResult",
    "StudyRuns",
    "kept_estimate",
    "per_run_arrays",
]

#: The pilot's response functions, Eq. (1): error ``Hpe`` and state ``Hpx``.
RESPONSES: tuple[str, ...] = ("Hpe", "Hpx")

#: The identification methods of the study, in the order tables and figures show them.
METHOD_LABELS: dict[str, str] = {"fc": "FC", "arx": "ARX"}

#: Written into every chunk file; a chunk without it (or with another) is refused on resume.
#: Format 3 added the study's settings key, the chunk's index and row count and a sha256 of
#: its arrays (:mod:`mlid.study.chunk_file`); format 4 the fits' ``on_bound`` flags and
#: every run's status and failure message (``runs/status``, ``runs/failure``).
CHUNK_FORMAT = "mlid-study-chunk-4"

#: A run's status code -> reason: 0 the run went through; otherwise the first stage whose
#: toolkit call refused it (every per-run figure of the run is then NaN). Codes are stored in
#: chunk files: never renumber them.
RUN_STATUS: dict[int, str] = {
    0: "ok",
    1: "fc identification",
    2: "arx identification",
    3: "fc fit",
    4: "arx fit",
}

#: The arrays of a :class:`FrequencyResponseEstimate` a study keeps: the FRFs and their
#: standard deviations (no bias, no settings).
_ESTIMATE_ARRAYS = tuple(
    f.name
    for f in dataclasses.fields(FrequencyResponseEstimate)
    if f.name in RESPONSES or f.name.startswith("std_")
)


@dataclass(frozen=True, kw_only=True)
class RunStatistics:
    """Statistics of one response function against the true model, one value per run.

    Attributes
    ----------
    rmse, wmse : ndarray, shape (runs,)
        RMSE and WMSE of Eq. (A1) at the input frequencies [control unit / rad, -].
    smv : ndarray, shape (runs,), or None
        SMV of Eq. (A1) (identifications only: a fitted model has no variance of its own).
    omega_c : ndarray, shape (runs,)
        Crossover frequency of ``H Hc`` [rad/s]; NaN for a run without a crossing in band.
    phase_margin_deg : ndarray, shape (runs,)
        Phase margin of ``H Hc`` at ``omega_c`` [deg].
    """

    rmse: NDArray[np.float64] = field(metadata={"label": "RMSE {resp}", "loop": False})
    wmse: NDArray[np.float64] = field(metadata={"label": "WMSE {resp}", "loop": False})
    smv: NDArray[np.float64] | None = field(
        default=None, metadata={"label": "SMV {resp}", "loop": False}
    )
    omega_c: NDArray[np.float64] = field(
        metadata={"label": "crossover {resp} Hc [rad/s]", "loop": True}
    )
    phase_margin_deg: NDArray[np.float64] = field(
        metadata={"label": "phase margin {resp} Hc [deg]", "loop": True}
    )


@dataclass(frozen=True)
class Statistic:
    """One field of :class:`RunStatistics` as the report shows it.

    Attributes
    ----------
    name : str
        The field's name.
    label : str
        Its label, with ``{resp}`` for the response function.
    loop : bool
        A property of the open loop ``H Hc`` (crossover, phase margin): compared as the
        absolute error against the true model's value.
    """

    name: str
    label: str
    loop: bool

    def of(self, stats: RunStatistics) -> NDArray[np.float64] | None:
        """This statistic's values in ``stats``.

        Parameters
        ----------
        stats : RunStatistics
            One response's statistics.
        """
        return getattr(stats, self.name)


#: The fields of :class:`RunStatistics`, in the order of Fig. 13.
STATISTICS: tuple[Statistic, ...] = tuple(
    Statistic(f.name, f.metadata["label"], f.metadata["loop"])
    for f in dataclasses.fields(RunStatistics)
)


@dataclass(frozen=True)
class MethodRuns:
    """One identification method over the runs.

    Attributes
    ----------
    estimate : FrequencyResponseEstimate
        ``Hpe``, ``Hpx`` of shape (runs, m) at the input frequencies with the analytic
        standard deviations of ``|H|`` (Eqs. 5, 7 for FC; Eq. 16 for ARX) and of the phase
        [deg] (Eq. 11; Eq. 17).
    theta : ndarray, shape (runs, 7)
        Fitted pilot-model parameters in ``FIT_PARAMETER_NAMES`` order (Table 1 units).
    crlb : ndarray, shape (runs, 7)
        Cramer-Rao lower bounds of their variances, Eq. (A4).
    fit_converged : ndarray of bool, shape (runs,)
        The fit stopped on a tolerance.
    identified, fitted : dict of str to RunStatistics
        By response function: statistics of the estimate and of the fitted model.
    on_bound : ndarray of bool, shape (runs, 7)
        Each fitted parameter ended on a bound of the fit
        (:attr:`identification.fit.PilotModelFitBatch.on_bound`); False for a failed run.
        Left out, found from ``theta`` and the default bounds (the study fits with them).
    """

    estimate: FrequencyResponseEstimate
    theta: NDArray[np.float64]
    crlb: NDArray[np.float64]
    fit_converged: NDArray[np.bool_]
    identified: dict[str, RunStatistics]
    fitted: dict[str, RunStatistics]
    on_bound: NDArray[np.bool_] = None  # type: ignore[assignment]  # set in __post_init__

    def __post_init__(self) -> None:
        if self.on_bound is None:
            from identification.fit_settings import FitSettings

            object.__setattr__(self, "on_bound", FitSettings().on_bound(self.theta))

    @property
    def any_on_bound(self) -> NDArray[np.bool_]:
        """Per run: some fitted parameter ended on a bound, shape (runs,)."""
        return np.any(self.on_bound, axis=1)

    def frf(self, resp: str) -> NDArray[np.complex128]:
        """``Hpe`` or ``Hpx`` of every run, shape (runs, m).

        Parameters
        ----------
        resp : str
            ``"Hpe"`` or ``"Hpx"``.
        """
        return getattr(self.estimate, resp)

    def std_mag(self, resp: str) -> NDArray[np.float64]:
        """Analytic standard deviation of ``|H|`` of every run, shape (runs, m).

        Parameters
        ----------
        resp : str
            ``"Hpe"`` or ``"Hpx"``.
        """
        return getattr(self.estimate, f"std_mag_{resp}")


@dataclass(frozen=True)
class ForcingSpectra:
    """Spectra at the input frequencies for the coherence of Eq. (A2), summed over runs.

    With ``F`` and ``U_r`` the DFTs of a forcing function and of run ``r``'s control signal
    at the input frequencies (the forcing functions are the same in every run).

    Attributes
    ----------
    S_fd_u, S_ft_u : ndarray of complex, shape (m,)
        ``sum_r conj(F) U_r`` for ``fd`` and ``ft``.
    S_uu : ndarray, shape (m,)
        ``sum_r |U_r|^2``.
    S_fdfd, S_ftft : ndarray, shape (m,)
        ``|F|^2`` of ``fd`` and ``ft`` (one run's: the same in every run).
    n_runs : int
        Runs summed.
    """

    S_fd_u: NDArray[np.complex128]
    S_ft_u: NDArray[np.complex128]
    S_uu: NDArray[np.float64]
    S_fdfd: NDArray[np.float64]
    S_ftft: NDArray[np.float64]
    n_runs: int

    def __add__(self, other: ForcingSpectra) -> ForcingSpectra:
        return ForcingSpectra(
            S_fd_u=self.S_fd_u + other.S_fd_u,
            S_ft_u=self.S_ft_u + other.S_ft_u,
            S_uu=self.S_uu + other.S_uu,
            S_fdfd=self.S_fdfd,
            S_ftft=self.S_ftft,
            n_runs=self.n_runs + other.n_runs,
        )

    def on_forcing(self) -> dict[str, NDArray[np.bool_]]:
        """Where each forcing function has power: ``|F|^2`` above 1e-6 of its peak.

        Elsewhere ``|F|^2`` is zero up to rounding and Eq. (A2) is undefined.
        """
        return {
            "fd": self.S_fdfd > 1e-6 * self.S_fdfd.max(),
            "ft": self.S_ftft > 1e-6 * self.S_ftft.max(),
        }

    def coherence(self) -> dict[str, NDArray[np.float64]]:
        """``gamma^2_{fd u}`` and ``gamma^2_{ft u}`` of Eq. (A2) at the input frequencies.

        Meaningful only where the forcing function has power (:meth:`on_forcing`).
        """
        from identification.metrics import coherence_from_spectra

        return {
            "fd": coherence_from_spectra(self.S_fd_u, self.S_fdfd, self.S_uu, self.n_runs),
            "ft": coherence_from_spectra(self.S_ft_u, self.S_ftft, self.S_uu, self.n_runs),
        }


@dataclass(frozen=True)
class StudyRuns:
    """Everything a study keeps of its runs (a chunk's or, concatenated, the study's).

    Attributes
    ----------
    omega : ndarray, shape (m,)
        The input frequencies [rad/s] (Table 2).
    methods : dict of str to MethodRuns
        By method, keys as :data:`METHOD_LABELS`.
    spectra : ForcingSpectra
        For the coherence of Eq. (A2).
    first_run_arx : FrequencyResponseEstimate or None
        The first run's ARX estimate on the dense grid with its standard deviations
        (Fig. 8), NaN where that run failed; held by chunk 0 only.
    status : ndarray of int8, shape (runs,)
        Each run's :data:`RUN_STATUS` code (0: went through); all 0 when left out.
    failure : ndarray of str, shape (runs,)
        The message of the error that failed each run (``""`` for a run that went through).
    """

    omega: NDArray[np.float64]
    methods: dict[str, MethodRuns]
    spectra: ForcingSpectra
    first_run_arx: FrequencyResponseEstimate | None = None
    status: NDArray[np.int8] = None  # type: ignore[assignment]  # set in __post_init__
    failure: NDArray[np.str_] = None  # type: ignore[assignment]  # set in __post_init__

    def __post_init__(self) -> None:
        n = self.spectra.n_runs
        if self.status is None:
            object.__setattr__(self, "status", np.zeros(n, dtype=np.int8))
        if self.failure is None:
            object.__setattr__(self, "failure", np.full(n, "", dtype=str))
        unknown = set(np.unique(self.status).tolist()) - set(RUN_STATUS)
        if unknown:
            raise ValueError(f"unknown run status codes {sorted(unknown)}; known: {RUN_STATUS}")

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return self.spectra.n_runs

    @property
    def failed(self) -> NDArray[np.bool_]:
        """Runs that did not go through (every per-run figure NaN), shape (runs,)."""
        return self.status != 0

    def failed_by_reason(self) -> dict[str, int]:
        """Number of failed runs per reason of :data:`RUN_STATUS` (reasons with none left out)."""
        codes, counts = np.unique(self.status[self.failed], return_counts=True)
        return {RUN_STATUS[int(c)]: int(k) for c, k in zip(codes, counts, strict=True)}

    @classmethod
    def concatenate(cls, parts: Sequence[StudyRuns]) -> StudyRuns:
        """The runs of ``parts`` in order: per-run arrays joined, spectra summed.

        Parameters
        ----------
        parts : sequence of StudyRuns
            Chunks in run order; ``omega`` and ``first_run_arx`` are taken from the first.
        """
        first = parts[0]
        return cls(
            omega=first.omega,
            methods={
                name: _concat_method([p.methods[name] for p in parts]) for name in first.methods
            },
            spectra=functools.reduce(operator.add, [p.spectra for p in parts]),
            first_run_arx=first.first_run_arx,
            status=np.concatenate([p.status for p in parts]),
            failure=np.concatenate([p.failure for p in parts]),
        )

    def to_arrays(self) -> dict[str, NDArray]:
        """Flat ``{name: array}`` for an ``.npz`` file, with ``format`` = :data:`CHUNK_FORMAT`."""
        out: dict[str, NDArray] = {
            "format": np.asarray(CHUNK_FORMAT),
            "omega": np.asarray(self.omega),
            "methods": np.asarray(list(self.methods)),
            "runs/status": np.asarray(self.status, dtype=np.int8),
            "runs/failure": np.asarray(self.failure, dtype=str),
        }
        _put_fields(out, "spectra", self.spectra)
        if self.first_run_arx is not None:
            _put_estimate(out, "first_run_arx", self.first_run_arx, with_omega=True)
        for name, m in self.methods.items():
            _put_estimate(out, f"{name}/estimate", m.estimate, with_omega=False)
            for attr in ("theta", "crlb", "fit_converged", "on_bound"):
                out[f"{name}/{attr}"] = np.asarray(getattr(m, attr))
            for stage in ("identified", "fitted"):
                for resp, st in getattr(m, stage).items():
                    _put_fields(out, f"{name}/{stage}/{resp}", st)
        return out

    @classmethod
    def from_arrays(cls, z: Mapping[str, NDArray]) -> StudyRuns:
        """Inverse of :meth:`to_arrays` (the format tag is checked by the caller).

        Parameters
        ----------
        z : mapping of str to ndarray
            As :meth:`to_arrays` wrote it (an open ``np.load`` archive works).

        Raises
        ------
        KeyError
            For a missing array.
        """
        omega = np.asarray(z["omega"])
        methods = {}
        for name in (str(v) for v in z["methods"]):
            methods[name] = MethodRuns(
                estimate=_get_estimate(z, f"{name}/estimate", omega, name),
                theta=z[f"{name}/theta"],
                crlb=z[f"{name}/crlb"],
                fit_converged=z[f"{name}/fit_converged"],
                identified={
                    r: _get_fields(RunStatistics, z, f"{name}/identified/{r}") for r in RESPONSES
                },
                fitted={r: _get_fields(RunStatistics, z, f"{name}/fitted/{r}") for r in RESPONSES},
                on_bound=z[f"{name}/on_bound"],
            )
        spectra = _get_fields(ForcingSpectra, z, "spectra")
        spectra = dataclasses.replace(spectra, n_runs=int(spectra.n_runs))
        first = None
        if "first_run_arx/omega" in z:
            first = _get_estimate(z, "first_run_arx", np.asarray(z["first_run_arx/omega"]), "arx")
        return cls(
            omega=omega,
            methods=methods,
            spectra=spectra,
            first_run_arx=first,
            status=np.asarray(z["runs/status"]),
            failure=np.asarray(z["runs/failure"]),
        )


def per_run_arrays(arrays: Mapping[str, NDArray]) -> dict[str, NDArray]:
    """The arrays of a :meth:`StudyRuns.to_arrays` mapping that hold one row per run.

    Everything under a method's name (``fc/...``, ``arx/...``: estimates, parameters, CRLB,
    convergence, bound flags, statistics) and under ``runs/`` (status, failure); not
    ``omega``, the spectra (summed over runs) or the first run's dense estimate.

    Parameters
    ----------
    arrays : mapping of str to ndarray
        As :meth:`StudyRuns.to_arrays` wrote them.
    """
    prefixes = {str(v) for v in np.ravel(arrays["methods"])} | {"runs"}
    return {k: v for k, v in arrays.items() if k.split("/", 1)[0] in prefixes}


# ------------------------------------------------------------------ flat arrays <-> objects
def _put_fields(out: dict[str, NDArray], prefix: str, obj: Any) -> None:
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if v is not None:
            out[f"{prefix}/{f.name}"] = np.asarray(v)


def _get_fields(cls: Any, z: Mapping[str, NDArray], prefix: str) -> Any:
    kw = {}
    for f in dataclasses.fields(cls):
        key = f"{prefix}/{f.name}"
        if f.default is None and key not in z:
            continue  # an optional field left out
        kw[f.name] = z[key]
    return cls(**kw)


def _put_estimate(
    out: dict[str, NDArray], prefix: str, est: FrequencyResponseEstimate, *, with_omega: bool
) -> None:
    if with_omega:
        out[f"{prefix}/omega"] = np.asarray(est.omega)
    for name in _ESTIMATE_ARRAYS:
        v = getattr(est, name)
        if v is not None:
            out[f"{prefix}/{name}"] = np.asarray(v)


def kept_estimate(est: FrequencyResponseEstimate) -> FrequencyResponseEstimate:
    """``est`` with only what a study keeps: the FRFs and their standard deviations.

    Parameters
    ----------
    est : FrequencyResponseEstimate
        An identification's result (its bias and settings are dropped).
    """
    arrays = {n: getattr(est, n) for n in _ESTIMATE_ARRAYS}
    return FrequencyResponseEstimate(omega=est.omega, method=est.method, **arrays)


def _get_estimate(
    z: Mapping[str, NDArray], prefix: str, omega: NDArray, method: str
) -> FrequencyResponseEstimate:
    arrays = {n: z[f"{prefix}/{n}"] for n in _ESTIMATE_ARRAYS if f"{prefix}/{n}" in z}
    return FrequencyResponseEstimate(omega=omega, method=method, **arrays)


def _concat_fields(cls: Any, objs: Sequence[Any]) -> Any:
    kw = {}
    for f in dataclasses.fields(cls):
        vals = [getattr(o, f.name) for o in objs]
        kw[f.name] = None if vals[0] is None else np.concatenate(vals)
    return cls(**kw)


def _concat_method(parts: Sequence[MethodRuns]) -> MethodRuns:
    est = parts[0].estimate
    arrays = {}
    for name in _ESTIMATE_ARRAYS:
        vals = [getattr(p.estimate, name) for p in parts]
        arrays[name] = None if vals[0] is None else np.concatenate(vals)
    return MethodRuns(
        estimate=FrequencyResponseEstimate(omega=est.omega, method=est.method, **arrays),
        theta=np.concatenate([p.theta for p in parts]),
        crlb=np.concatenate([p.crlb for p in parts]),
        fit_converged=np.concatenate([p.fit_converged for p in parts]),
        on_bound=np.concatenate([p.on_bound for p in parts]),
        identified={
            r: _concat_fields(RunStatistics, [p.identified[r] for p in parts]) for r in RESPONSES
        },
        fitted={r: _concat_fields(RunStatistics, [p.fitted[r] for p in parts]) for r in RESPONSES},
    )


@dataclass(frozen=True)
class StudyResult:
    """A study's runs and its bookkeeping (:func:`mlid.study.run_study`).

    Attributes
    ----------
    settings : StudySettings
        The study's settings.
    arx_orders : tuple of int
        ``(na, nb_e, nb_x, nk_e, nk_x)`` held for every run.
    runs : StudySummary
        What the report reads of every run (:mod:`mlid.study.summary`: per-run scalars in run
        order, the FRFs' moments accumulated over the chunks). A :class:`StudyRuns` given is
        summarised as one part.
    stage_seconds : dict of str to float
        Seconds per stage (ARX order selection wall time; chunk stages as CPU time summed
        over workers).
    wall_seconds : float
        Wall time of :func:`run_study` [s].
    resumed_chunks : int
        Chunks found on disk and not recomputed.
    """

    settings: StudySettings
    arx_orders: tuple[int, ...]
    runs: StudySummary
    stage_seconds: dict[str, float] = field(default_factory=dict)
    wall_seconds: float = 0.0
    resumed_chunks: int = 0

    def __post_init__(self) -> None:
        from mlid.study.summary import StudySummary

        object.__setattr__(self, "runs", StudySummary.of(self.runs))
