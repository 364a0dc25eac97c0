"""One chunk of the study: simulate, identify (FC, ARX), fit, and keep per-run summaries.

The time histories are discarded when the chunk returns: only :class:`StudyRuns` leaves it.

A failed run does not fail its chunk
------------------------------------
The identifications and fits run batched over the chunk's runs; one run the toolkit refuses
(a singular FC run, an ARX regression that is rank deficient, a zero standard deviation or a
non-finite estimate in a fit: any :class:`~identification.errors.MlidError` or
``LinAlgError``) makes the whole batched call raise. The chunk then finds the runs that fail
on their own by bisection (halves of the failing batch identified again, down to single
runs: about ``2 log2(runs)`` extra batched calls per failed run), records each with the
reason of the first stage that refused it (:data:`~mlid.study.results.RUN_STATUS`) and the
error's message, and identifies the remaining runs again as one batch. Every computation is
row-wise, so the other runs' figures are those of a chunk without the failed run (tested
bit for bit). A failed run is a NaN row in every per-run figure of both methods (so the
methods are compared on the same runs); the coherence spectra, a property of the recorded
signals, still include it. A failure that no single run shows, or one of every run, still
fails the chunk, as does a failed simulation.

Each toolkit call (:func:`_identify_fc`, :func:`_identify_arx`, :func:`_fit`) is a small
function of its own, so how the study calls identification can change in one place.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.episode import Episode
from identification.errors import MlidError
from identification.frf import FrequencyResponseEstimate
from identification.pilot_model import PilotModelParameters, hc_frf
from identification.recipe import IdentificationSettings
from mlid.study.results import (
    RESPONSES,
    RUN_STATUS,
    ForcingSpectra,
    MethodRuns,
    RunStatistics,
    StudyRuns,
    kept_estimate,
)
from mlid.study.settings import DENSE_OMEGA, STUDY_TASK, StudyError, StudySettings

__all__ = ["ChunkResult", "process_chunk"]

#: The errors that fail one run, not its chunk: the toolkit's (a user error, had the run been
#: a user's recording) and a singular linear system.
_RUN_ERRORS: tuple[type[Exception], ...] = (MlidError, np.linalg.LinAlgError)

#: :data:`RUN_STATUS` codes by reason.
_CODE = {reason: code for code, reason in RUN_STATUS.items()}

#: Longest failure message kept per run [characters].
_MESSAGE_CHARS = 300


@dataclass(frozen=True)
class ChunkResult:
    """What one chunk returns.

    Attributes
    ----------
    index : int
        The chunk's index.
    runs : StudyRuns
        Its runs' summaries (failed runs as NaN rows, with their status).
    seconds : dict of str to float
        CPU time [s] per stage: simulate, fc, arx, fit, metrics.
    """

    index: int
    runs: StudyRuns
    seconds: dict[str, float] = field(default_factory=dict)


class _StageClock:
    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:  # summed: a stage runs again for the runs left when one failed
            self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - t0


class _RunFailure(Exception):
    """A stage's toolkit call refused the runs it was given (internal)."""

    def __init__(self, reason: str, error: Exception) -> None:
        super().__init__(f"{reason}: {type(error).__name__}: {error}")
        self.code = _CODE[reason]
        self.message = " ".join(f"{type(error).__name__}: {error}".split())[:_MESSAGE_CHARS]


@dataclass(frozen=True)
class _Identified:
    """Both methods' estimates and fits for the runs of one episode."""

    estimates: dict[str, FrequencyResponseEstimate]
    fits: dict[str, Any]
    arx_model: Any
    dense_arx: dict[str, NDArray[np.complex128]]


def process_chunk(
    settings_dict: dict[str, Any], index: int, arx_orders: Sequence[int]
) -> ChunkResult:
    """Simulate, identify and fit one chunk; return per-run summaries (no time histories).

    Module-level so process pools can pickle it. A run the toolkit refuses is a NaN row with
    its status (module notes); the others go on.

    Parameters
    ----------
    settings_dict : dict
        :meth:`StudySettings.to_dict` of the study.
    index : int
        Chunk index; its runs draw their remnants from ``default_rng([seed, index])``.
    arx_orders : sequence of int
        ``(na, nb_e, nb_x, nk_e, nk_x)`` held for every run.

    Raises
    ------
    StudyError
        When every run of the chunk fails (its first failure named).
    """
    settings = StudySettings(**{**settings_dict, "arx_orders": tuple(arx_orders)})
    clock = _StageClock()
    with clock("simulate"):
        ep = _simulate(settings, index)

    recipe = settings.identification_settings()

    def identify(sub: Episode) -> _Identified:
        return _identify_and_fit(sub, recipe, arx_orders, clock)

    done, alive, failures = _identify_surviving(ep, identify, index)
    with clock("metrics"):
        runs = _chunk_runs(ep, done, alive, failures, first=index == 0)
    return ChunkResult(index=index, runs=runs, seconds=clock.seconds)


# -------------------------------------------------------------- the toolkit, one call each
def _simulate(settings: StudySettings, index: int) -> Episode:
    """Chunk ``index``'s runs of the pilot model; ``metadata["study_runs"]``: their indices."""
    from agents.simulation import simulate_pilot_model

    ep = simulate_pilot_model(
        settings.chunk_runs(index),
        task=STUDY_TASK,
        remnant_ratio=settings.remnant_ratio,
        seed=[settings.seed, index],
        remnant_definition=settings.remnant_definition,
        chunk_size=settings.chunk_size,
        steady_state=settings.steady_state,
    )
    first = index * settings.chunk_size
    # Into the fresh episode's own metadata dict: dataclasses.replace would check every signal
    # of the chunk again (0.15 s per 1000 runs).
    ep.metadata["study_runs"] = list(range(first, first + ep.n_runs))
    return ep


def _identify_fc(ep: Episode, recipe: IdentificationSettings) -> FrequencyResponseEstimate:
    """FC, Eqs. (1)-(11), at the detected input frequencies, by the study's recipe.

    sigma of |H| for both methods: Eqs. (5), (7) as printed are the variance of the complex
    FC estimate (about twice that of |H|); the recipes' "circular" takes the |H| share, the
    quantity Eq. (16) gives for ARX, so WMSE, SMV, Fig. 9 and the fit weights compare like
    with like.
    """
    from identification.pipeline import fc_estimate

    return fc_estimate(ep, recipe)


def _identify_arx(
    ep: Episode, omega: NDArray[np.float64], recipe: IdentificationSettings, orders: Sequence[int]
) -> tuple[FrequencyResponseEstimate, Any, dict[str, NDArray[np.complex128]]]:
    """ARX by the study's recipe (:func:`identification.pipeline.arx_estimate`: resampling of
    Sec. IV.D, one batched least-squares fit with the held orders, FRFs with their std, Eqs.
    13-18, at ``omega``), and the FRFs on the dense grid."""
    from identification.pipeline import arx_estimate

    # The study reports no VAF: the models' simulation is skipped (vaf=False).
    arx = arx_estimate(ep, omega, recipe, band=float(omega.max()), orders=tuple(orders), vaf=False)
    dense_pe, dense_px = arx.model.frf(DENSE_OMEGA)
    return arx.estimate, arx.model, {"Hpe": dense_pe, "Hpx": dense_px}


def _fit(est: FrequencyResponseEstimate, recipe: IdentificationSettings) -> Any:
    """The pilot model fitted to every run of ``est``, weighted by its std of ``|H|``."""
    from identification.fit import fit_pilot_model_batch

    return fit_pilot_model_batch(
        est.omega, est.Hpe, est.Hpx, est.std_mag_Hpe, est.std_mag_Hpx, settings=recipe.fit
    )


def _stage(reason: str, call: Callable[..., Any], *args: Any) -> Any:
    """``call(*args)``, its toolkit error raised as a :class:`_RunFailure` of ``reason``."""
    try:
        return call(*args)
    except _RUN_ERRORS as exc:
        raise _RunFailure(reason, exc) from exc


def _identify_and_fit(
    ep: Episode, recipe: IdentificationSettings, orders: Sequence[int], clock: _StageClock
) -> _Identified:
    """FC and ARX identifications of ``ep``'s runs by the recipe and the fits to both."""
    with clock("fc"):
        fc = _stage("fc identification", _identify_fc, ep, recipe)
    with clock("arx"):
        arx, model, dense = _stage(
            "arx identification", _identify_arx, ep, fc.omega, recipe, orders
        )
    with clock("fit"):
        fits = {m: _stage(f"{m} fit", _fit, e, recipe) for m, e in (("fc", fc), ("arx", arx))}
    return _Identified({"fc": fc, "arx": arx}, fits, model, dense)


# ------------------------------------------------------------------- runs that fail alone
def _runs_of(ep: Episode, rows: NDArray[np.intp]) -> Episode:
    """The runs ``rows`` (chunk-local indices) of ``ep`` as an episode of their own."""
    if rows.size == ep.n_runs:
        return ep
    study_runs = ep.metadata["study_runs"]
    return dataclasses.replace(
        ep,
        metadata={**ep.metadata, "study_runs": [study_runs[i] for i in rows]},
        **{k: _rows(v, rows) for k, v in ep.signals().items()},
    )


def _rows(v: NDArray, rows: NDArray[np.intp]) -> NDArray:
    """``v[rows]``; a row shared by every run (the forcing functions) stays one broadcast row,
    so that it is transformed as in the whole chunk (bit for bit)."""
    if v.ndim == 2 and v.strides[0] == 0:
        return np.broadcast_to(v[0], (rows.size, v.shape[1]))
    return v[rows]


def _failing_alone(
    ep: Episode, rows: NDArray[np.intp], identify: Callable[[Episode], _Identified]
) -> dict[int, _RunFailure]:
    """The runs among ``rows`` that fail, found by bisection: ``{row: failure}``."""
    try:
        identify(_runs_of(ep, rows))
        return {}
    except _RunFailure as failure:
        if rows.size == 1:
            return {int(rows[0]): failure}
    mid = rows.size // 2
    return {
        **_failing_alone(ep, rows[:mid], identify),
        **_failing_alone(ep, rows[mid:], identify),
    }


def _identify_surviving(
    ep: Episode, identify: Callable[[Episode], _Identified], index: int
) -> tuple[_Identified, NDArray[np.intp], dict[int, _RunFailure]]:
    """Identify ``ep``'s runs; without the runs that fail alone where the batch fails.

    Returns the identification of the surviving runs, their chunk-local indices and the
    failures by chunk-local index.
    """
    alive = np.arange(ep.n_runs)
    failures: dict[int, _RunFailure] = {}
    while True:
        try:
            return identify(_runs_of(ep, alive)), alive, failures
        except _RunFailure as failure:
            if alive.size == 1:
                found = {int(alive[0]): failure}
            else:
                mid = alive.size // 2
                found = _failing_alone(ep, alive[:mid], identify)
                found.update(_failing_alone(ep, alive[mid:], identify))
            if not found:  # no run fails alone: the batch fails, not a run (as before)
                raise failure.__cause__ from None
            failures.update(found)
            alive = np.setdiff1d(alive, list(found))
            if alive.size == 0:
                raise StudyError(
                    f"every run of chunk {index} failed; the first: {failures[min(failures)]}"
                ) from failure


# ------------------------------------------------------------------------- the chunk's runs
def _chunk_runs(
    ep: Episode,
    done: _Identified,
    alive: NDArray[np.intp],
    failures: dict[int, _RunFailure],
    first: bool,
) -> StudyRuns:
    """Per-run summaries of all of ``ep``'s runs: the survivors' figures, NaN rows elsewhere."""
    fc = done.estimates["fc"]
    omega = fc.omega
    # Crossover and phase margin of H Hc: FC from its input-frequency points (interpolated),
    # ARX from its continuous estimate on the dense grid.
    loops = {
        "fc": (omega, {r: getattr(fc, r) * hc_frf(omega) for r in RESPONSES}),
        "arx": (DENSE_OMEGA, {r: h * hc_frf(DENSE_OMEGA) for r, h in done.dense_arx.items()}),
    }
    methods = {
        name: _scatter_method(_method_runs(est, done.fits[name], *loops[name]), alive, ep.n_runs)
        for name, est in done.estimates.items()
    }
    status = np.zeros(ep.n_runs, dtype=np.int8)
    failure = np.full(ep.n_runs, "", dtype=object)
    for row, f in failures.items():
        status[row], failure[row] = f.code, f.message
    return StudyRuns(
        omega=omega,
        methods=methods,
        spectra=_forcing_spectra(ep, omega),
        first_run_arx=_first_run_arx(done, alive) if first else None,
        status=status,
        failure=failure.astype(str),
    )


def _first_run_arx(done: _Identified, alive: NDArray[np.intp]) -> FrequencyResponseEstimate:
    """Run 0's continuous ARX estimate on the dense grid for Fig. 8 (NaN if run 0 failed)."""
    dense = done.dense_arx
    if alive[0] == 0:
        std0 = done.arx_model.run(0).frf_std(DENSE_OMEGA)
        arrays = {"Hpe": dense["Hpe"][0], "Hpx": dense["Hpx"][0]}
        arrays.update({k: np.ravel(v) for k, v in std0.items()})
    else:
        nan = np.full(DENSE_OMEGA.size, np.nan)
        arrays = {"Hpe": nan + 0j, "Hpx": nan + 0j}
        arrays.update({f"std_{q}_{r}": nan for q in ("mag", "phase") for r in RESPONSES})
    return FrequencyResponseEstimate(omega=DENSE_OMEGA, method="arx", **arrays)


def _scatter(values: NDArray, alive: NDArray[np.intp], n: int, fill: Any) -> NDArray:
    """``values`` of the surviving runs ``alive`` into ``n`` rows, ``fill`` elsewhere."""
    if alive.size == n:
        return values
    out = np.full((n, *values.shape[1:]), fill, dtype=values.dtype)
    out[alive] = values
    return out


def _scatter_method(mr: MethodRuns, alive: NDArray[np.intp], n: int) -> MethodRuns:
    """``mr`` of the surviving runs as ``n`` rows: NaN (False for flags) for failed runs."""
    if alive.size == n:
        return mr
    est = mr.estimate
    arrays = {
        f.name: _scatter(getattr(est, f.name), alive, n, np.nan)
        for f in dataclasses.fields(est)
        if isinstance(getattr(est, f.name), np.ndarray) and f.name != "omega"
    }

    def stats(st: RunStatistics) -> RunStatistics:
        return RunStatistics(
            **{
                f.name: None
                if getattr(st, f.name) is None
                else _scatter(getattr(st, f.name), alive, n, np.nan)
                for f in dataclasses.fields(st)
            }
        )

    return MethodRuns(
        estimate=FrequencyResponseEstimate(omega=est.omega, method=est.method, **arrays),
        theta=_scatter(mr.theta, alive, n, np.nan),
        crlb=_scatter(mr.crlb, alive, n, np.nan),
        fit_converged=_scatter(mr.fit_converged, alive, n, False),
        identified={r: stats(st) for r, st in mr.identified.items()},
        fitted={r: stats(st) for r, st in mr.fitted.items()},
        on_bound=_scatter(mr.on_bound, alive, n, False),
    )


def _method_runs(
    est: FrequencyResponseEstimate,
    fit: Any,
    loop_omega: NDArray[np.float64],
    loop: dict[str, NDArray[np.complex128]],
) -> MethodRuns:
    """Statistics of an estimate and of its fitted models against the true pilot model.

    ``loop`` is ``H Hc`` of the estimate on ``loop_omega`` for its crossover; the fitted
    models' crossovers are taken on the dense grid.
    """
    from identification.fit import pilot_model_frf
    from identification.metrics import frf_statistics

    omega = est.omega
    p = PilotModelParameters()
    true = {"Hpe": p.Hpe(omega), "Hpx": p.Hpx(omega)}
    fit_frf = dict(zip(RESPONSES, pilot_model_frf(fit.theta, omega), strict=True))
    fit_dense = dict(zip(RESPONSES, pilot_model_frf(fit.theta, DENSE_OMEGA), strict=True))
    hc_dense = hc_frf(DENSE_OMEGA)
    identified, fitted = {}, {}
    for r in RESPONSES:
        std = getattr(est, f"std_mag_{r}")
        st = frf_statistics(getattr(est, r), true[r], std)
        fs = frf_statistics(fit_frf[r], true[r], std)
        wc, pm = _crossover(loop_omega, loop[r])
        identified[r] = RunStatistics(
            rmse=st.rmse, wmse=st.wmse, smv=st.smv, omega_c=wc, phase_margin_deg=pm
        )
        wc, pm = _crossover(DENSE_OMEGA, fit_dense[r] * hc_dense)
        fitted[r] = RunStatistics(rmse=fs.rmse, wmse=fs.wmse, omega_c=wc, phase_margin_deg=pm)
    return MethodRuns(
        estimate=kept_estimate(est),
        theta=fit.theta,
        crlb=fit.crlb,
        fit_converged=fit.converged,
        identified=identified,
        fitted=fitted,
        on_bound=fit.on_bound,
    )


def _crossover(
    omega: NDArray[np.float64], L: NDArray[np.complex128]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Crossover frequency [rad/s] and phase margin [deg] of every run's open loop ``L``."""
    from identification.metrics import NoCrossoverWarning, crossover

    with warnings.catch_warnings():
        # A few noisy runs have no crossing in the band: nan, counted in the summary.
        warnings.simplefilter("ignore", NoCrossoverWarning)
        c = crossover(omega, L)
    return np.asarray(c.omega_c, dtype=float), np.asarray(c.phase_margin_deg, dtype=float)


def _forcing_spectra(ep: Episode, omega: NDArray[np.float64]) -> ForcingSpectra:
    """DFTs of ``u`` and of the forcing functions at the input frequencies, summed over runs.

    The forcing functions are the same in every run (no random phase): their DFT is the
    first run's.
    """
    from identification.fourier import dft_coefficients

    k = np.round(omega / (2 * np.pi / ep.duration)).astype(int)  # the input bins
    U = dft_coefficients(ep.u, k)
    Fd = dft_coefficients(ep.fd[0], k)
    Ft = dft_coefficients(ep.ft[0], k)
    return ForcingSpectra(
        S_fd_u=(np.conj(Fd) * U).sum(axis=0),
        S_ft_u=(np.conj(Ft) * U).sum(axis=0),
        S_uu=(np.abs(U) ** 2).sum(axis=0),
        S_fdfd=np.abs(Fd) ** 2,
        S_ftft=np.abs(Ft) ** 2,
        n_runs=ep.n_runs,
    )
