"""A study's runs as the report reads them: accumulated chunk by chunk, in bounded memory.

A chunk's :class:`~mlid.study.results.StudyRuns` (its file on disk) holds every run's
estimates at the input frequencies; :class:`StudyAccumulator` takes the chunks one at a
time, in run order, and keeps of them only what the report needs (:class:`StudySummary`),
so a study of any size is reported without all its runs in memory at once.

What is accumulated, what is kept per run
-----------------------------------------
* **Accumulated** (per method, response and input frequency; :class:`MagnitudeMoments`):
  the number of runs that went through, the sum of ``|H|``, the sum of squared deviations
  of ``|H|`` from its mean (merged over chunks by the pairwise update of Chan, Golub and
  LeVeque) and the sum of the analytic std of ``|H|`` (Eqs. 5, 7, 16) -- Fig. 9 (mean
  analytic std, sample std), Fig. 10 (mean bias, 99 % interval) and their readings. The
  coherence spectra of Eq. (A2) (:class:`~mlid.study.results.ForcingSpectra`) are summed
  as before. The per-run FRFs and their std (Hpe, Hpx, std of magnitude and phase at the
  input frequencies, 1.5 kB per run and method) are not kept: only the first run's, for
  Fig. 8, as is the first run's dense ARX estimate.
* **Kept per run** (small and needed exactly): each method's fitted parameters, their CRLB,
  ``on_bound`` flags and convergence, and the statistics of the estimate and of the fit
  (RMSE, WMSE, SMV, crossover, phase margin), about 530 bytes per run for both methods,
  53 MB for 100,000 runs. Table 3 (means over the fits off bounds), the ANOVA (SciPy's
  ``f_oneway`` of the values), the medians of Fig. 11 and the percentile intervals of
  Figs. 12-13 need the values themselves; kept, they are computed as from the
  concatenated runs, bit for bit. Each run's status (one byte) is kept; a failed run's
  message only for the failed runs.

The sums of ``|H|`` and of the std are added run after run in run order, as NumPy's mean
over the runs adds them, so the means are those of the concatenated runs bit for bit. The
sample std of ``|H|`` is the merged one: equal to NumPy's two-pass ``std`` of the
concatenated runs up to rounding (the squared deviations are summed about each chunk's mean
and merged, not about the study's mean), which moves its last bits only (``summary.json``'s
``std_agreement``; Table 3 and the ANOVA do not use it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.frf import FrequencyResponseEstimate
from mlid.study.results import (
    RESPONSES,
    RUN_STATUS,
    ForcingSpectra,
    MethodRuns,
    RunStatistics,
    StudyRuns,
)

__all__ = ["MagnitudeMoments", "MethodSummary", "StudyAccumulator", "StudySummary"]


@dataclass(frozen=True)
class MagnitudeMoments:
    """Moments over runs of ``|H|`` and of its analytic std at each input frequency.

    Attributes
    ----------
    n : int
        Runs counted (those that went through).
    sum_mag : ndarray, shape (m,)
        ``sum_r |H_r|`` [control unit / rad], added in run order.
    m2_mag : ndarray, shape (m,)
        ``sum_r (|H_r| - mean |H|)^2``.
    sum_std : ndarray, shape (m,)
        ``sum_r sigma_r`` of the analytic std of ``|H|``, added in run order.
    """

    n: int
    sum_mag: NDArray[np.float64]
    m2_mag: NDArray[np.float64]
    sum_std: NDArray[np.float64]

    @classmethod
    def empty(cls, m: int) -> MagnitudeMoments:
        """No run at ``m`` frequencies.

        Parameters
        ----------
        m : int
            Number of input frequencies.
        """
        zero = np.zeros(m)
        return cls(0, zero, zero, zero)

    def add(self, mag: NDArray[np.float64], std: NDArray[np.float64]) -> MagnitudeMoments:
        """These moments with the runs ``mag``, ``std`` (shape (runs, m)) added after them.

        Parameters
        ----------
        mag, std : ndarray, shape (runs, m)
            ``|H|`` and its analytic std of the next runs, in run order.
        """
        k = mag.shape[0]
        if k == 0:
            return self
        # Row after row onto the running sums: NumPy's sum over axis 0 adds rows in order.
        sum_mag = np.add.reduce(np.concatenate([self.sum_mag[None], mag]), axis=0)
        sum_std = np.add.reduce(np.concatenate([self.sum_std[None], std]), axis=0)
        mean_k = np.add.reduce(mag, axis=0) / k
        m2_k = np.add.reduce((mag - mean_k) ** 2, axis=0)
        if self.n == 0:
            return MagnitudeMoments(k, sum_mag, m2_k, sum_std)
        n = self.n + k
        delta = mean_k - self.sum_mag / self.n
        m2 = self.m2_mag + m2_k + delta**2 * (self.n * k / n)
        return MagnitudeMoments(n, sum_mag, m2, sum_std)

    @property
    def mean_mag(self) -> NDArray[np.float64]:
        """Mean ``|H|`` over the runs, shape (m,)."""
        return self.sum_mag / self.n

    @property
    def sample_std(self) -> NDArray[np.float64]:
        """Sample std of ``|H|`` over the runs (``ddof=1``), shape (m,)."""
        return np.sqrt(self.m2_mag / (self.n - 1))

    @property
    def mean_std(self) -> NDArray[np.float64]:
        """Mean analytic std of ``|H|`` over the runs, shape (m,)."""
        return self.sum_std / self.n


@dataclass(frozen=True)
class MethodSummary:
    """One method over a study's runs: per-run scalars, accumulated FRF moments.

    Attributes
    ----------
    theta, crlb : ndarray, shape (runs, 7)
        Fitted parameters (Table 1 units) and their CRLB, Eq. (A4), per run.
    fit_converged : ndarray of bool, shape (runs,)
        The fit stopped on a tolerance.
    on_bound : ndarray of bool, shape (runs, 7)
        Each fitted parameter ended on a bound of the fit.
    identified, fitted : dict of str to RunStatistics
        By response function, per run: statistics of the estimate and of the fitted model.
    moments : dict of str to MagnitudeMoments
        By response function: ``|H|`` and its analytic std over the runs that went through.
    first_run : FrequencyResponseEstimate
        The first run's estimate at the input frequencies (Fig. 8), NaN if it failed.
    """

    theta: NDArray[np.float64]
    crlb: NDArray[np.float64]
    fit_converged: NDArray[np.bool_]
    on_bound: NDArray[np.bool_]
    identified: dict[str, RunStatistics]
    fitted: dict[str, RunStatistics]
    moments: dict[str, MagnitudeMoments]
    first_run: FrequencyResponseEstimate

    @property
    def any_on_bound(self) -> NDArray[np.bool_]:
        """Per run: some fitted parameter ended on a bound, shape (runs,)."""
        return np.any(self.on_bound, axis=1)


@dataclass(frozen=True)
class StudySummary:
    """What the report reads of a study's runs (:class:`StudyAccumulator`).

    Attributes
    ----------
    omega : ndarray, shape (m,)
        The input frequencies [rad/s] (Table 2).
    methods : dict of str to MethodSummary
        By method, keys as :data:`~mlid.study.results.METHOD_LABELS`.
    spectra : ForcingSpectra
        Summed over every run, for the coherence of Eq. (A2).
    first_run_arx : FrequencyResponseEstimate or None
        The first run's ARX estimate on the dense grid (Fig. 8).
    status : ndarray of int8, shape (runs,)
        Each run's :data:`~mlid.study.results.RUN_STATUS` code.
    failures : dict of int to str
        The failed runs' error messages, by run index in the study.
    """

    omega: NDArray[np.float64]
    methods: dict[str, MethodSummary]
    spectra: ForcingSpectra
    first_run_arx: FrequencyResponseEstimate | None
    status: NDArray[np.int8]
    failures: dict[int, str]

    @classmethod
    def of(cls, runs: StudyRuns | StudySummary) -> StudySummary:
        """The summary of ``runs`` (one part); a summary is returned as it is.

        Parameters
        ----------
        runs : StudyRuns or StudySummary
            A study's (or a chunk's) runs.
        """
        if isinstance(runs, StudySummary):
            return runs
        return cls.from_parts([runs])

    @classmethod
    def from_parts(cls, parts: Iterable[StudyRuns]) -> StudySummary:
        """The summary of ``parts`` (chunks in run order), taken one at a time.

        Parameters
        ----------
        parts : iterable of StudyRuns
            Chunks in run order; a generator keeps one in memory at a time.
        """
        acc = StudyAccumulator()
        for part in parts:
            acc.add(part)
        return acc.summary()

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return int(self.status.size)

    @property
    def failed(self) -> NDArray[np.bool_]:
        """Runs that did not go through (every per-run figure NaN), shape (runs,)."""
        return self.status != 0

    @property
    def failure(self) -> NDArray[np.str_]:
        """Every run's failure message (``""`` for a run that went through), shape (runs,)."""
        out = np.full(self.n_runs, "", dtype=object)
        for i, message in self.failures.items():
            out[i] = message
        return out.astype(str)

    def failed_by_reason(self) -> dict[str, int]:
        """Number of failed runs per reason of :data:`RUN_STATUS` (reasons with none left out)."""
        codes, counts = np.unique(self.status[self.failed], return_counts=True)
        return {RUN_STATUS[int(c)]: int(k) for c, k in zip(codes, counts, strict=True)}

    def to_arrays(self) -> dict[str, Any]:
        """Flat ``{name: array}`` of everything held (to compare two summaries bit for bit)."""
        out: dict[str, Any] = {
            "omega": self.omega,
            "status": self.status,
            "failures/runs": np.asarray(sorted(self.failures), dtype=np.int64),
            "failures/messages": np.asarray(
                [self.failures[i] for i in sorted(self.failures)], dtype=str
            ),
        }
        out.update(_fields("spectra", self.spectra))
        if self.first_run_arx is not None:
            out.update(_fields("first_run_arx", self.first_run_arx))
        for name, m in self.methods.items():
            for attr in ("theta", "crlb", "fit_converged", "on_bound"):
                out[f"{name}/{attr}"] = getattr(m, attr)
            for stage in ("identified", "fitted"):
                for resp, st in getattr(m, stage).items():
                    out.update(_fields(f"{name}/{stage}/{resp}", st))
            for resp, mo in m.moments.items():
                out.update(_fields(f"{name}/moments/{resp}", mo))
            out.update(_fields(f"{name}/first_run", m.first_run))
        return out


def _fields(prefix: str, obj: Any) -> dict[str, Any]:
    """The array and number fields of the dataclass ``obj``, named ``prefix/field``."""
    values = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    return {
        f"{prefix}/{k}": v for k, v in values.items() if isinstance(v, (np.ndarray, int, float))
    }


class StudyAccumulator:
    """Takes a study's chunks one at a time, in run order; :meth:`summary` gives the study's.

    Per-run scalars are gathered (small; module notes); the FRF moments and the spectra are
    merged as each chunk comes, and the chunk's per-run FRFs are dropped with it.
    """

    def __init__(self) -> None:
        # Of the first chunk only what the summary shows: its input frequencies and its first
        # run's estimates (Fig. 8).
        self._omega: NDArray[np.float64] | None = None
        self._first_run_arx: FrequencyResponseEstimate | None = None
        self._first_runs: dict[str, FrequencyResponseEstimate] = {}
        self._scalars: dict[str, dict[str, list[Any]]] = {}
        self._moments: dict[str, dict[str, MagnitudeMoments]] = {}
        self._spectra: ForcingSpectra | None = None
        self._status: list[NDArray[np.int8]] = []
        self._failures: dict[int, str] = {}
        self._n = 0

    @property
    def n_runs(self) -> int:
        """Runs taken so far."""
        return self._n

    def add(self, part: StudyRuns) -> None:
        """Take the next chunk's runs (after every run taken so far).

        Parameters
        ----------
        part : StudyRuns
            The runs that follow those taken so far.

        Raises
        ------
        ValueError
            If ``part`` is of another study: other input frequencies or other methods than
            the runs taken so far (they cannot be merged).
        """
        if self._omega is not None:
            if part.omega.shape != self._omega.shape or not np.array_equal(part.omega, self._omega):
                raise ValueError(
                    "these runs were identified at other input frequencies than the runs "
                    "taken so far: they are of another study"
                )
            if set(part.methods) != set(self._scalars):
                raise ValueError(
                    f"these runs hold the methods {sorted(part.methods)}, the runs taken so far "
                    f"{sorted(self._scalars)}: they are of another study"
                )
        if self._omega is None:
            self._omega = part.omega
            self._first_run_arx = part.first_run_arx
            self._first_runs = {name: m.estimate.run(0) for name, m in part.methods.items()}
        ok = ~part.failed
        for name, m in part.methods.items():
            lists = self._scalars.setdefault(name, {})
            for key, value in _method_scalars(m).items():
                lists.setdefault(key, []).append(value)
            moments = self._moments.setdefault(
                name, {r: MagnitudeMoments.empty(part.omega.size) for r in RESPONSES}
            )
            for r in RESPONSES:
                moments[r] = moments[r].add(np.abs(m.frf(r)[ok]), m.std_mag(r)[ok])
        self._spectra = part.spectra if self._spectra is None else self._spectra + part.spectra
        self._status.append(np.asarray(part.status, dtype=np.int8))
        for row in np.flatnonzero(part.failed):
            self._failures[self._n + int(row)] = str(part.failure[row])
        self._n += part.n_runs

    def summary(self) -> StudySummary:
        """The summary of every chunk taken.

        Raises
        ------
        ValueError
            When no chunk was taken.
        """
        if self._omega is None or self._spectra is None:
            raise ValueError("a study's summary needs at least one chunk of runs")
        methods = {
            name: _method_summary(self._scalars[name], self._moments[name], first)
            for name, first in self._first_runs.items()
        }
        return StudySummary(
            omega=self._omega,
            methods=methods,
            spectra=self._spectra,
            first_run_arx=self._first_run_arx,
            status=np.concatenate(self._status),
            failures=dict(self._failures),
        )


def _method_scalars(m: MethodRuns) -> dict[str, Any]:
    """The per-run scalars of ``m`` by key (``theta``, ..., ``identified/Hpe/rmse``, ...)."""
    out: dict[str, Any] = {a: getattr(m, a) for a in ("theta", "crlb", "fit_converged")}
    out["on_bound"] = m.on_bound
    for stage in ("identified", "fitted"):
        for r, st in getattr(m, stage).items():
            for f in dataclasses.fields(st):
                out[f"{stage}/{r}/{f.name}"] = getattr(st, f.name)
    return out


def _method_summary(
    lists: Mapping[str, list[Any]],
    moments: dict[str, MagnitudeMoments],
    first: FrequencyResponseEstimate,
) -> MethodSummary:
    """The gathered per-run scalars joined, with the moments and the first run's estimate."""
    joined = {k: None if v[0] is None else np.concatenate(v) for k, v in lists.items()}

    def stats(stage: str, r: str) -> RunStatistics:
        return RunStatistics(
            **{f.name: joined[f"{stage}/{r}/{f.name}"] for f in dataclasses.fields(RunStatistics)}
        )

    return MethodSummary(
        theta=joined["theta"],
        crlb=joined["crlb"],
        fit_converged=joined["fit_converged"],
        on_bound=joined["on_bound"],
        identified={r: stats("identified", r) for r in RESPONSES},
        fitted={r: stats("fitted", r) for r in RESPONSES},
        moments=dict(moments),
        first_run=first,
    )
