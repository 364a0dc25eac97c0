"""One chunk of the study: simulate, identify (FC, ARX), fit, and keep per-run summaries.

The time histories are discarded when the chunk returns: only :class:`StudyRuns` leaves it.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.episode import Episode
from identification.frf import FrequencyResponseEstimate
from identification.pilot_model import PilotModelParameters, hc_frf
from mlid.study.results import (
    RESPONSES,
    ForcingSpectra,
    MethodRuns,
    RunStatistics,
    StudyRuns,
    kept_estimate,
)
from mlid.study.settings import DENSE_OMEGA, STUDY_TASK, StudySettings

__all__ = ["ChunkResult", "process_chunk"]


@dataclass(frozen=True)
class ChunkResult:
    """What one chunk returns.

    Attributes
    ----------
    index : int
        The chunk's index.
    runs : StudyRuns
        Its runs' summaries.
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
        yield
        self.seconds[stage] = time.perf_counter() - t0


def process_chunk(
    settings_dict: dict[str, Any], index: int, arx_orders: Sequence[int]
) -> ChunkResult:
    """Simulate, identify and fit one chunk; return per-run summaries (no time histories).

    Module-level so process pools can pickle it.

    Parameters
    ----------
    settings_dict : dict
        :meth:`StudySettings.to_dict` of the study.
    index : int
        Chunk index; its runs draw their remnants from ``default_rng([seed, index])``.
    arx_orders : sequence of int
        ``(na, nb_e, nb_x, nk_e, nk_x)`` held for every run.
    """
    from agents.simulation import simulate_pilot_model
    from identification.fit import fit_pilot_model_batch
    from identification.fourier import fc_identify

    settings = StudySettings(**{**settings_dict, "arx_orders": tuple(arx_orders)})
    clock = _StageClock()
    with clock("simulate"):
        ep = simulate_pilot_model(
            settings.chunk_runs(index),
            task=STUDY_TASK,
            remnant_ratio=settings.remnant_ratio,
            seed=[settings.seed, index],
            remnant_definition=settings.remnant_definition,
            chunk_size=settings.chunk_size,
            steady_state=settings.steady_state,
        )
    with clock("fc"):
        # sigma of |H| for both methods: Eqs. (5), (7) as printed are the variance of the
        # complex FC estimate (about twice that of |H|); "circular" takes the |H| share, the
        # quantity Eq. (16) gives for ARX, so WMSE, SMV, Fig. 9 and the fit weights compare
        # like with like.
        fc = fc_identify(ep, magnitude_variance="circular")
    omega = fc.omega
    with clock("arx"):
        arx, model, dense_arx = _identify_arx(ep, omega, settings.arx_rate, arx_orders)
    with clock("fit"):
        fits = {
            name: fit_pilot_model_batch(omega, e.Hpe, e.Hpx, e.std_mag_Hpe, e.std_mag_Hpx)
            for name, e in (("fc", fc), ("arx", arx))
        }
    with clock("metrics"):
        # Crossover and phase margin of H Hc: FC from its input-frequency points
        # (interpolated), ARX from its continuous estimate on the dense grid.
        loops = {
            "fc": (omega, {r: getattr(fc, r) * hc_frf(omega) for r in RESPONSES}),
            "arx": (DENSE_OMEGA, {r: h * hc_frf(DENSE_OMEGA) for r, h in dense_arx.items()}),
        }
        methods = {
            name: _method_runs(est, fits[name], *loops[name])
            for name, est in (("fc", fc), ("arx", arx))
        }
        first = None
        if index == 0:  # one run's continuous ARX estimate for Fig. 8
            std0 = model.run(0).frf_std(DENSE_OMEGA)
            first = FrequencyResponseEstimate(
                omega=DENSE_OMEGA,
                Hpe=dense_arx["Hpe"][0],
                Hpx=dense_arx["Hpx"][0],
                method="arx",
                **{k: np.ravel(v) for k, v in std0.items()},
            )
        runs = StudyRuns(
            omega=omega, methods=methods, spectra=_forcing_spectra(ep, omega), first_run_arx=first
        )
    return ChunkResult(index=index, runs=runs, seconds=clock.seconds)


def _identify_arx(
    ep: Episode, omega: NDArray[np.float64], rate: float, orders: Sequence[int]
) -> tuple[FrequencyResponseEstimate, Any, dict[str, NDArray[np.complex128]]]:
    """ARX: resample ``u``, ``e``, ``x`` (Sec. IV.D), one batched least-squares fit with the
    held orders; FRFs with their std (Eqs. 13-18) at ``omega``, FRFs on the dense grid."""
    from identification.arx import arx_fit, resample_signals

    low, dt_low, _ = resample_signals({"u": ep.u, "e": ep.e, "x": ep.x}, ep.dt, rate)
    model = arx_fit(low["u"], low["e"], low["x"], dt_low, tuple(orders))
    arx_pe, arx_px = model.frf(omega)
    est = FrequencyResponseEstimate(
        omega=omega, Hpe=arx_pe, Hpx=arx_px, method="arx", **model.frf_std(omega)
    )
    dense_pe, dense_px = model.frf(DENSE_OMEGA)
    return est, model, {"Hpe": dense_pe, "Hpx": dense_px}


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
