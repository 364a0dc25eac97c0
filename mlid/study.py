"""The Monte Carlo study of Sec. V of the seed paper, end to end, in chunks.

:func:`run_study` flies the pilot model ``runs`` times (each run its own remnant realisation;
the same forcing functions and parameters), identifies every run with the Fourier-coefficient
(FC) method and with a MISO ARX model, fits the pilot model to both estimates (batched), and
keeps per run only what the report needs (FRFs at the 24 input frequencies, their analytic
standard deviations, fitted parameters with CRLB, RMSE/WMSE/SMV, crossover frequencies and
phase margins, spectra for the coherence). The time histories are discarded chunk by chunk, so
memory stays at a few chunks whatever ``runs`` is.

Chunks run through a :class:`concurrent.futures.Executor` (a process pool, one worker per
core, by default). Any executor with ``submit`` works, e.g. a Dask ``distributed.Client``'s
``get_executor()`` or Ray's ``ray.util.multiprocessing`` pool wrapped as an executor. Every
chunk's result is written atomically to ``DIR/chunks/`` as it arrives; a study started again
in the same directory with the same settings resumes and computes only the missing chunks.

ARX structure: one order/delay choice is made by Akaike's FPE on the first runs and then held
for every run. Reasons: (i) the analytic variance of Eqs. (16)-(17) is that of a fixed model
structure, and Fig. 9 compares it with the spread over runs, which per-run order changes would
inflate with model-selection variance; (ii) fixed orders let every chunk be fitted in one
batched QR.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import hashlib
import json
import os
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.atomic import atomic_path, atomic_write_text
from identification.errors import InputError
from identification.pilot_model import PilotModelParameters, hc_frf
from mlid_env.task import TrackingTask

__all__ = ["StudyError", "StudySettings", "process_chunk", "run_study"]

#: Dense grid [rad/s] for the continuous estimates (crossover and phase margin of ARX and of
#: the fitted models).
DENSE_OMEGA = np.logspace(np.log10(0.2), np.log10(25.0), 240)


#: The paper's condition with ample control authority: the pilot model's control is the same
#: for any ``max_control`` (actions are ``u / max_control``), only the clipping bound moves,
#: so high remnant ratios of the sweep (``r`` up to 0.9) are never clipped.
STUDY_TASK = TrackingTask(motion_cues=True, max_control=10.0)


class StudyError(InputError):
    """A study cannot start or resume with the given settings or directory."""


@dataclass(frozen=True)
class StudySettings:
    """Everything that defines a Monte Carlo study (and is checked on resume).

    Attributes
    ----------
    runs : int
        Number of runs (>= 2; 10,000 in the paper).
    seed : int
        Seed of the study; chunk ``i`` draws its remnants from ``default_rng([seed, i])``.
    remnant_ratio : float
        ``r`` in [0, 0.9] (0.1 in the paper), see ``remnant_definition``.
    remnant_definition : str
        ``"n"`` (``var(n) = r var(u)``) or ``"contribution"`` (``var(u_n) = r var(u)``).
    chunk_size : int
        Runs per chunk.
    arx_orders : tuple of int or None
        ``(na, nb_e, nb_x, nk_e, nk_x)`` at ``arx_rate``; ``None`` chooses them by FPE pooled
        over the first ``order_selection_runs`` runs (:func:`choose_arx_orders`).
    arx_rate : float
        Sample rate [Hz] the ARX identification resamples to (Sec. IV.D).
    order_selection_runs : int
        Runs searched for the ARX orders.
    steady_state : bool
        Start every run in the periodic steady state (default); ``False`` flies the
        experiment's 8.08 s run-in from rest, whose transient biases the low frequencies.
    """

    runs: int = 10_000
    seed: int = 0
    remnant_ratio: float = 0.1
    remnant_definition: str = "n"
    chunk_size: int = 1000
    arx_orders: tuple[int, ...] | None = None
    arx_rate: float = 10.0
    order_selection_runs: int = 10
    steady_state: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.runs, bool) or not isinstance(self.runs, (int, np.integer)):
            raise StudyError(f"runs must be an integer; got {self.runs!r}")
        if self.runs < 2:
            raise StudyError(f"a Monte Carlo study needs runs >= 2; got {self.runs}")
        if not isinstance(self.remnant_ratio, (int, float)) or not 0 <= self.remnant_ratio <= 0.9:
            raise StudyError(f"remnant ratio must be in [0, 0.9]; got {self.remnant_ratio!r}")
        if self.remnant_definition not in ("n", "contribution"):
            raise StudyError(
                f"remnant_definition must be 'n' or 'contribution'; got {self.remnant_definition!r}"
            )
        if self.chunk_size < 1:
            raise StudyError(f"chunk_size must be >= 1; got {self.chunk_size}")
        if self.arx_orders is not None:
            object.__setattr__(self, "arx_orders", tuple(int(v) for v in self.arx_orders))

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["arx_orders"] = None if self.arx_orders is None else list(self.arx_orders)
        return d

    @property
    def n_chunks(self) -> int:
        return -(-self.runs // self.chunk_size)

    def chunk_runs(self, i: int) -> int:
        return min(self.chunk_size, self.runs - i * self.chunk_size)


def _true_frf(omega: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    p = PilotModelParameters()
    return p.Hpe(omega), p.Hpx(omega)


def choose_arx_orders(settings: StudySettings) -> tuple[int, ...]:
    """The ARX structure held for the study, by Akaike's FPE pooled over the first runs.

    Every run of the first ``order_selection_runs`` is searched over the default grid
    (:meth:`identification.arx.ArxGrid.default` at ``arx_rate``); the structure with the
    smallest mean ``log FPE`` over those runs is held. Pooling makes the choice stable: the
    per-run minima scatter over near-equivalent structures.
    """
    from agents.simulation import simulate_pilot_model
    from identification.arx import arx_order_search, resample_episode

    if settings.arx_orders is not None:
        return settings.arx_orders
    n = min(settings.order_selection_runs, settings.runs)
    ep = simulate_pilot_model(
        n,
        remnant_ratio=settings.remnant_ratio,
        seed=[settings.seed, 0],
        remnant_definition=settings.remnant_definition,
        steady_state=settings.steady_state,
        task=STUDY_TASK,
    )
    ep = resample_episode(ep, settings.arx_rate).stacked()
    total = None
    candidates = None
    for i in range(ep.n_runs):
        search = arx_order_search(ep.u[i], ep.e[i], ep.x[i], ep.dt, criterion="fpe")
        v = np.log(search.values())
        total = v if total is None else total + v
        candidates = search.candidates
    assert total is not None and candidates is not None
    return tuple(int(k) for k in candidates[int(np.argmin(total))])


def process_chunk(settings_dict: dict[str, Any], index: int, arx_orders: Sequence[int]) -> dict:
    """Simulate, identify and fit one chunk; return per-run summaries (no time histories).

    Module-level so process pools can pickle it. Returns a dict of arrays plus ``"_times"``
    (seconds per stage: simulate, fc, arx, fit, metrics).
    """
    from agents.simulation import simulate_pilot_model
    from identification.arx import arx_fit, resample_signals
    from identification.fit import fit_pilot_model_batch, pilot_model_frf
    from identification.fourier import fc_identify
    from identification.frf import FrequencyResponseEstimate
    from identification.metrics import NoCrossoverWarning, crossover, frf_statistics

    settings = StudySettings(**{**settings_dict, "arx_orders": tuple(arx_orders)})
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    ep = simulate_pilot_model(
        settings.chunk_runs(index),
        task=STUDY_TASK,
        remnant_ratio=settings.remnant_ratio,
        seed=[settings.seed, index],
        remnant_definition=settings.remnant_definition,
        chunk_size=settings.chunk_size,
        steady_state=settings.steady_state,
    )
    times["simulate"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    # sigma of |H| for both methods: Eqs. (5), (7) as printed are the variance of the
    # complex FC estimate (about twice that of |H|); "circular" takes the |H| share, the
    # quantity Eq. (16) gives for ARX, so WMSE, SMV, Fig. 9 and the fit weights compare like
    # with like.
    fc = fc_identify(ep, magnitude_variance="circular")
    times["fc"] = time.perf_counter() - t0
    omega = fc.omega
    t0 = time.perf_counter()
    # ARX: resample u, e, x (Sec. IV.D), one batched least-squares fit with the held orders,
    # FRFs and their std (Eqs. 13-18) at the input frequencies, FRFs on the dense grid.
    low, dt_low, _ = resample_signals({"u": ep.u, "e": ep.e, "x": ep.x}, ep.dt, settings.arx_rate)
    model = arx_fit(low["u"], low["e"], low["x"], dt_low, tuple(arx_orders))
    arx_pe, arx_px = model.frf(omega)
    arx_std = model.frf_std(omega)
    arx = FrequencyResponseEstimate(omega=omega, Hpe=arx_pe, Hpx=arx_px, method="arx", **arx_std)
    dense_arx_pe, dense_arx_px = model.frf(DENSE_OMEGA)
    times["arx"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    out: dict[str, Any] = {"omega": omega}
    fits = {}
    for name, est in (("fc", fc), ("arx", arx)):
        fits[name] = fit_pilot_model_batch(
            omega, est.Hpe, est.Hpx, est.std_mag_Hpe, est.std_mag_Hpx
        )
    times["fit"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    true_pe, true_px = _true_frf(omega)
    hc = hc_frf(omega)
    hc_dense = hc_frf(DENSE_OMEGA)
    for name, est in (("fc", fc), ("arx", arx)):
        fit = fits[name]
        out[f"{name}_Hpe"] = est.Hpe
        out[f"{name}_Hpx"] = est.Hpx
        out[f"{name}_std_Hpe"] = est.std_mag_Hpe
        out[f"{name}_std_Hpx"] = est.std_mag_Hpx
        out[f"{name}_std_phase_Hpe"] = est.std_phase_Hpe
        out[f"{name}_std_phase_Hpx"] = est.std_phase_Hpx
        out[f"{name}_theta"] = fit.theta
        out[f"{name}_crlb"] = fit.crlb
        out[f"{name}_fit_converged"] = fit.converged
        fit_pe, fit_px = pilot_model_frf(fit.theta, omega)
        for resp, h_est, h_fit, h_true, std in (
            ("Hpe", est.Hpe, fit_pe, true_pe, est.std_mag_Hpe),
            ("Hpx", est.Hpx, fit_px, true_px, est.std_mag_Hpx),
        ):
            st = frf_statistics(h_est, h_true, std)
            out[f"{name}_{resp}_rmse"] = st.rmse
            out[f"{name}_{resp}_wmse"] = st.wmse
            out[f"{name}_{resp}_smv"] = st.smv
            fs = frf_statistics(h_fit, h_true, std)
            out[f"{name}fit_{resp}_rmse"] = fs.rmse
            out[f"{name}fit_{resp}_wmse"] = fs.wmse
        # Crossover and phase margin of Hpe Hc and Hpx Hc: FC from its 24 points
        # (interpolated), ARX and fitted models from the dense grid.
        if name == "fc":
            L_pe, L_px, w = est.Hpe * hc, est.Hpx * hc, omega
        else:
            L_pe = dense_arx_pe * hc_dense
            L_px = dense_arx_px * hc_dense
            w = DENSE_OMEGA
        dense_pe, dense_px = pilot_model_frf(fit.theta, DENSE_OMEGA)
        for label, L, ww in (
            (f"{name}_Hpe", L_pe, w),
            (f"{name}_Hpx", L_px, w),
            (f"{name}fit_Hpe", dense_pe * hc_dense, DENSE_OMEGA),
            (f"{name}fit_Hpx", dense_px * hc_dense, DENSE_OMEGA),
        ):
            with warnings.catch_warnings():
                # A few noisy runs have no crossing in the band: nan, counted in the summary.
                warnings.simplefilter("ignore", NoCrossoverWarning)
                c = crossover(ww, L)
            out[f"{label}_wc"] = np.asarray(c.omega_c, dtype=float)
            out[f"{label}_pm"] = np.asarray(c.phase_margin_deg, dtype=float)
    # Spectra at the input frequencies for the coherence of Eq. (A2) (summed over runs).
    N = ep.n_samples
    k = np.round(omega / (2 * np.pi / ep.duration)).astype(int)
    basis = np.exp(-2j * np.pi * np.outer(np.arange(N), k) / N)
    U = ep.u @ basis
    Fd = ep.fd[:1] @ basis
    Ft = ep.ft[:1] @ basis
    out["S_fd_u"] = (np.conj(Fd) * U).sum(axis=0)
    out["S_ft_u"] = (np.conj(Ft) * U).sum(axis=0)
    out["S_uu"] = (np.abs(U) ** 2).sum(axis=0)
    out["S_fdfd"] = np.abs(Fd[0]) ** 2
    out["S_ftft"] = np.abs(Ft[0]) ** 2
    out["n_runs"] = np.array(ep.n_runs)
    if index == 0:  # one run's continuous ARX estimate for Fig. 8
        first = model.run(0)
        std0 = first.frf_std(DENSE_OMEGA)
        out["fig8_arx_Hpe"] = dense_arx_pe[0]
        out["fig8_arx_Hpx"] = dense_arx_px[0]
        out["fig8_arx_std_Hpe"] = np.ravel(std0["std_mag_Hpe"])
        out["fig8_arx_std_Hpx"] = np.ravel(std0["std_mag_Hpx"])
    times["metrics"] = time.perf_counter() - t0
    out["_times"] = times
    return out


# --------------------------------------------------------------------------- driver
def _single_threaded_blas() -> None:
    """Pool initializer: one BLAS thread per worker (one worker per core already uses them
    all; nested BLAS threads made small QR calls up to 100x slower on the 2-core machine)."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def _settings_key(settings: StudySettings, arx_orders: Sequence[int]) -> str:
    d = {**settings.to_dict(), "arx_orders": list(arx_orders)}
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def _atomic_write_npz(path: Path, data: dict[str, Any]) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **{k: np.asarray(v) for k, v in data.items()})


def _prepare_dir(out: Path, settings: StudySettings) -> dict[str, Any] | None:
    """Create or check the output directory; the stored study.json if resuming."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "chunks").mkdir(exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as exc:
        raise StudyError(f"output directory {str(out)!r} is not writable: {exc}") from exc
    meta = out / "study.json"
    if meta.exists():
        stored = json.loads(meta.read_text())
        mine = settings.to_dict()
        theirs = stored.get("settings", {})
        diff = {
            k: (theirs.get(k), mine[k])
            for k in mine
            if k != "arx_orders" and theirs.get(k) != mine[k]
        }
        if settings.arx_orders is not None and theirs.get("arx_orders") not in (
            None,
            list(settings.arx_orders),
        ):
            diff["arx_orders"] = (theirs.get("arx_orders"), list(settings.arx_orders))
        if diff:
            listed = ", ".join(f"{k}: {a!r} there, {b!r} now" for k, (a, b) in diff.items())
            raise StudyError(
                f"{out} holds a study made with other settings ({listed}); "
                "use another --out directory or the same settings to resume"
            )
        return stored
    return None


@dataclass
class StudyResult:
    """Concatenated per-run summaries of a study and its bookkeeping."""

    settings: StudySettings
    arx_orders: tuple[int, ...]
    data: dict[str, NDArray]
    stage_seconds: dict[str, float] = field(default_factory=dict)
    wall_seconds: float = 0.0
    resumed_chunks: int = 0


def run_study(
    settings: StudySettings,
    out: str | Path,
    *,
    executor: cf.Executor | None = None,
    progress: bool = True,
    on_chunk: Callable[[int], None] | None = None,
) -> StudyResult:
    """Run (or resume) the study's chunks and return the concatenated summaries.

    Parameters
    ----------
    settings : StudySettings
    out : path
        Output directory; chunk results go to ``out/chunks/`` as they arrive.
    executor : concurrent.futures.Executor, optional
        Where chunks run; a ``ProcessPoolExecutor`` with one worker per core by default.
    progress : bool
        tqdm progress bar over chunks.
    on_chunk : callable, optional
        Called with the chunk index after each chunk is stored (tests use it to interrupt).
    """
    out = Path(out)
    t_start = time.perf_counter()
    stored = _prepare_dir(out, settings)
    t0 = time.perf_counter()
    if stored is not None and stored.get("arx_orders"):
        arx_orders = tuple(stored["arx_orders"])
    else:
        arx_orders = choose_arx_orders(settings)
    t_orders = time.perf_counter() - t0
    key = _settings_key(settings, arx_orders)
    meta = {"settings": settings.to_dict(), "arx_orders": list(arx_orders), "key": key}
    atomic_write_text(out / "study.json", json.dumps(meta, indent=1))

    chunk_dir = out / "chunks"
    todo = [i for i in range(settings.n_chunks) if not (chunk_dir / f"chunk_{i:05d}.npz").exists()]
    resumed = settings.n_chunks - len(todo)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=settings.n_chunks, initial=resumed, desc="study chunks", unit="chunk")
    own = executor is None
    if own:
        executor = cf.ProcessPoolExecutor(
            max_workers=os.cpu_count() or 1, initializer=_single_threaded_blas
        )
    assert executor is not None
    stage: dict[str, float] = {"arx_order_selection": t_orders}
    try:
        futures = {
            executor.submit(process_chunk, settings.to_dict(), i, arx_orders): i for i in todo
        }
        for fut in cf.as_completed(futures):
            i = futures[fut]
            res = fut.result()
            times = res.pop("_times")
            res["_times"] = np.array([times[k] for k in sorted(times)])
            res["_time_names"] = np.array(sorted(times))
            _atomic_write_npz(chunk_dir / f"chunk_{i:05d}.npz", res)
            if bar is not None:
                bar.update(1)
            if on_chunk is not None:
                on_chunk(i)
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
        if bar is not None:
            bar.close()
    data, chunk_times = _load_chunks(chunk_dir, settings.n_chunks)
    for k, v in chunk_times.items():
        stage[f"{k} (cpu, summed over workers)"] = v
    return StudyResult(
        settings=settings,
        arx_orders=arx_orders,
        data=data,
        stage_seconds=stage,
        wall_seconds=time.perf_counter() - t_start,
        resumed_chunks=resumed,
    )


_SUMMED = ("S_fd_u", "S_ft_u", "S_uu", "n_runs")
_ONCE = ("omega", "S_fdfd", "S_ftft")


def _load_chunks(chunk_dir: Path, n_chunks: int) -> tuple[dict[str, NDArray], dict[str, float]]:
    parts: dict[str, list[NDArray]] = {}
    data: dict[str, NDArray] = {}
    times: dict[str, float] = {}
    for i in range(n_chunks):
        with np.load(chunk_dir / f"chunk_{i:05d}.npz") as z:
            for k in z.files:
                v = z[k]
                if k == "_times":
                    for name, t in zip(z["_time_names"], v, strict=True):
                        times[str(name)] = times.get(str(name), 0.0) + float(t)
                elif k == "_time_names":
                    continue
                elif k in _SUMMED:
                    data[k] = data.get(k, 0) + v
                elif k in _ONCE or k.startswith("fig8_"):
                    data.setdefault(k, v)
                else:
                    parts.setdefault(k, []).append(v)
    for k, vs in parts.items():
        data[k] = np.concatenate(vs)
    return data, times


TRUE_THETA = PilotModelParameters().fit_vector()
