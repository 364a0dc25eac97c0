"""Fly pilots through the roll-tracking environment and record :class:`Episode` objects.

:func:`record` flies any policy through the native vector environment and keeps the
measurement window. :func:`simulate_pilot_model` is the Monte Carlo workhorse for the pilot
model, built on two facts of the linear loop:

* **Periodic steady state.** The slowest closed-loop mode has a time constant of about 6 s
  (the semicircular-canal lag ``tau_v2``), so after the experiment's 8.08 s run-in a noise-free
  run still carries a transient of several percent at the input frequencies. With
  ``steady_state=True`` (the default) the deterministic, forcing-driven part of every run is
  flown once with the run-in extended by whole forcing periods until the transient is below
  ``1e-9`` of the signal (``e^{-t/6 s}``), which puts the window in the periodic steady state
  without changing the forcing-function phases in it.
* **Superposition.** With the action inside its bounds the loop is linear, so every signal of
  a run is ``deterministic part + g * remnant response``. The remnant response of each run is
  flown with the forcing functions set to zero and a unit-scale remnant; the gain ``g`` of
  each run then follows in closed form from ``var(g n0) = r var(u_f + g u_n0)`` over the
  measurement window (``var(u)`` includes the remnant's own closed-loop contribution, as
  TASK_SPEC asks), so every run has exactly ``var(n) / var(u) = r``. The test suite checks
  that the superposed signals equal a literal flight of the same run to rounding error.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
import scipy.signal
from numpy.typing import NDArray

from agents.pilot_model import PilotModelPilot
from agents.remnant import remnant_filter, unit_remnant
from identification.episode import SIGNALS, Episode
from identification.errors import InputError
from identification.multisine import Multisine
from identification.pilot_model import PilotModelParameters
from mlid_env.task import TrackingTask
from mlid_env.vector import RollTrackingVectorEnv

__all__ = [
    "RemnantRatioError",
    "ensemble_remnant_gain",
    "iter_pilot_model_chunks",
    "record",
    "remnant_gains",
    "simulate_pilot_model",
    "steady_state_run_in",
]

#: Time constant of the slowest closed-loop mode with Table 1 parameters [s] (tau_v2).
SLOWEST_TIME_CONSTANT = 6.0
#: E var(n) / E var(u_n) of Table 1's loop: the largest remnant ratio r (definition "n").
EXPECTED_REACH = 0.36
#: Extra settling of the remnant flight before the window with ``steady_state`` [s]: the
#: variance transient of the 6 s mode decays as e^{-2 t / 6 s}, 1e-4 after 28 s in all.
NOISE_SETTLE = 20.0


class RemnantRatioError(InputError):
    """The requested remnant power ratio cannot be reached in this loop."""


def _window_multisine(ms: Multisine, t0: float) -> Multisine:
    """``ms`` re-expressed with the measurement window's time origin at absolute time ``t0``."""
    return ms.with_phase(np.mod(ms.phase + ms.omega * t0, 2 * np.pi))


def _fly(
    task: TrackingTask,
    policy: Callable[[NDArray[np.float64]], Any],
    runs: int,
    *,
    seed: int | None = None,
    reset: Callable[[], None] | None = None,
    names: tuple[str, ...] = SIGNALS,
) -> dict[str, NDArray[np.float64]]:
    """Fly ``runs`` runs; the window's ``names`` time-major, ``(samples, runs)`` C-contiguous."""
    env = RollTrackingVectorEnv(runs, task=task)
    obs, _ = env.reset(seed=seed)
    if reset is not None:
        reset()
    n0, nm = task.run_in_steps, task.measurement_steps
    # One contiguous row per step; episodes get (runs, samples) views of these (transposes,
    # no copy). Fresh memory is costly, so nothing else of this size is allocated.
    rows = {name: np.empty((nm, runs)) for name in names}
    for _ in range(n0):
        obs, *_ = env.step(policy(obs))
    for j in range(nm):
        obs, _, _, _, info = env.step(policy(obs))
        for name in names:
            rows[name][j] = info[name]
    return rows


def record(
    task: TrackingTask,
    policy: Callable[[NDArray[np.float64]], Any],
    runs: int,
    *,
    seed: int | None = None,
    reset: Callable[[], None] | None = None,
    keep_n: NDArray[np.float64] | None = None,
    metadata: dict[str, Any] | None = None,
) -> Episode:
    """Fly ``policy`` for ``runs`` runs in one vector env and record the measurement window.

    Parameters
    ----------
    task : TrackingTask
        The condition to fly.
    policy : callable
        Maps observations ``(runs, n_obs)`` to actions ``(runs, 1)`` in [-1, 1].
    runs : int
        Number of runs flown at once.
    seed : int, optional
        Seed of the environment's reset (random phases, if enabled).
    reset : callable, optional
        Called after the environment's reset, e.g. to reset a stateful policy.
    keep_n : ndarray, optional
        Remnant ``(total_steps, runs)`` to store in the episode (measurement window).
    metadata : dict, optional
        Provenance stored in the episode.
    """
    n0, nm = task.run_in_steps, task.measurement_steps
    rows = _fly(task, policy, runs, seed=seed, reset=reset)
    out = {name: rows[name].T for name in SIGNALS}
    if keep_n is not None:
        out["n"] = keep_n[n0 : n0 + nm].T
    t0 = n0 * task.dt
    return Episode(
        t=task.dt * np.arange(nm),
        dt=task.dt,
        target=_window_multisine(task.target, t0),
        disturbance=_window_multisine(task.disturbance, t0),
        metadata=metadata or {},
        **out,
    )


def steady_state_run_in(task: TrackingTask, tolerance: float = 1e-9) -> float:
    """``task.run_in`` plus whole periods, long enough for ``e^{-t/6 s} < tolerance`` [s]."""
    need = -np.log(tolerance) * SLOWEST_TIME_CONSTANT
    periods = max(0, int(np.ceil((need - task.run_in) / task.target.period)))
    return task.run_in + periods * task.target.period


def _column_var(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Variance of each column of a time-major ``(samples, runs)`` array, no temporaries."""
    mean = x.mean(axis=0)
    return np.einsum("ij,ij->j", x, x) / x.shape[0] - mean**2


def remnant_gains(
    u_f: NDArray[np.float64],
    u_n0: NDArray[np.float64],
    n0: NDArray[np.float64],
    r: float,
    definition: str = "n",
) -> NDArray[np.float64]:
    """Per-run remnant gains ``g`` that set the remnant power ratio exactly in every run.

    ``u_f`` is the deterministic control ``(samples,)``; ``u_n0`` and ``n0`` are the unit
    remnant responses, time-major ``(samples, runs)``. With ``u = u_f + g u_n0`` (window
    variances, means removed):

    * ``definition="n"``: ``var(g n0) = r var(u)`` (TASK_SPEC, Sec. V.A: "the total power of
      the remnant signal is scaled to 10 % of the power of the pilot control signal u");
      solves ``a g^2 + b g + c = 0`` with ``a = var(n0) - r var(u_n0)``,
      ``b = -2 r cov(u_f, u_n0)``, ``c = -r var(u_f)``.
    * ``definition="contribution"``: ``var(g u_n0) = r var(u)`` (Sec. V.B.6: "10 % of the power
      of the control signal is contributed by the remnant"); ``a = (1 - r) var(u_n0)``.

    Raises
    ------
    RemnantRatioError
        If ``a <= 0`` for some run: with ``definition="n"`` the remnant's own closed-loop
        response bounds ``var(n)/var(u)`` below ``var(n0)/var(u_n0)`` (about 0.36 in
        expectation for Table 1, 0.25-0.45 per realisation); the message gives that bound.
    """
    if definition not in ("n", "contribution"):
        raise ValueError(f"definition must be 'n' or 'contribution'; got {definition!r}")
    uf = np.ravel(u_f) - np.mean(u_f)
    var_un = _column_var(u_n0)
    if definition == "n":
        var_n0 = _column_var(n0)
        a = var_n0 - r * var_un
        if np.any(a <= 0):
            reach = float(np.min(var_n0 / var_un))
            raise RemnantRatioError(
                f"remnant ratio r={r} is not reachable in every run: the remnant's own "
                f"closed-loop response limits var(n)/var(u) to {reach:.3f} in the worst run "
                f"(about {EXPECTED_REACH:.2f} on average). Use remnant_scaling='ensemble' for "
                "r below that average, or remnant_definition='contribution'"
            )
    else:
        a = (1.0 - r) * var_un
    b = -2 * r * (uf @ u_n0) / uf.size  # uf has zero mean: no need to centre u_n0
    c = -r * np.mean(uf**2)
    return (-b + np.sqrt(b**2 - 4 * a * c)) / (2 * a)


def ensemble_remnant_gain(
    det_u: NDArray[np.float64],
    task: TrackingTask,
    pilot: PilotModelPilot,
    r: float,
    definition: str = "n",
) -> float:
    """One remnant gain for all runs from the *expected* variances (``remnant_scaling="ensemble"``).

    The expected window variances of the unit remnant ``n0`` and of its closed-loop
    response ``u_n0`` are the sums of squares of their impulse responses to the white noise
    ``n_w``: the remnant filter's and the one recorded by flying the pilot (with the remnant
    filter's impulse response as its remnant) through the environment with zero forcing for
    60 s (the slowest mode, 6 s, has decayed by e^-10). The cross term averages to zero.
    """
    b_f, a_f = remnant_filter(task.dt)
    steps = round(60.0 / task.dt)
    impulse = np.zeros(steps)
    impulse[0] = 1.0
    h_n = scipy.signal.lfilter(b_f, a_f, impulse)
    quiet = dataclasses.replace(
        task,
        target=task.target.scaled(0.0),
        disturbance=task.disturbance.scaled(0.0),
        run_in=0.0,
        measurement_time=task.target.period * np.ceil(60.0 / task.target.period),
    )
    h_n = np.r_[h_n, np.zeros(quiet.total_steps - steps)]
    h = record(quiet, pilot, 1, reset=lambda: pilot.reset(h_n))
    var_n0 = float(np.sum(h_n**2))
    var_un = float(np.sum(h.u**2))
    var_uf = float(np.var(det_u))
    a = var_n0 - r * var_un if definition == "n" else (1.0 - r) * var_un
    if a <= 0:
        raise RemnantRatioError(
            f"remnant ratio r={r} is not reachable even on average: the remnant's own "
            f"closed-loop response limits E var(n) / E var(u) to {var_n0 / var_un:.3f}; "
            "use remnant_definition='contribution'"
        )
    return float(np.sqrt(r * var_uf / a))


def _check_args(runs: Any, remnant_ratio: Any, chunk_size: Any) -> None:
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ValueError(f"runs must be a positive integer; got {runs!r}")
    if isinstance(remnant_ratio, bool) or not isinstance(remnant_ratio, (int, float, np.floating)):
        raise TypeError(f"remnant_ratio must be a number; got {remnant_ratio!r}")
    if not 0.0 <= remnant_ratio <= 0.9:
        raise ValueError(f"remnant_ratio must be in [0, 0.9]; got {remnant_ratio}")
    if (
        isinstance(chunk_size, bool)
        or not isinstance(chunk_size, (int, np.integer))
        or chunk_size < 1
    ):
        raise ValueError(f"chunk_size must be a positive integer; got {chunk_size!r}")


@functools.lru_cache(maxsize=8)
def deterministic_part(
    params: PilotModelParameters, task: TrackingTask, steady_state: bool = True
) -> Episode:
    """The noise-free run of the pilot model (one run), in the periodic steady state or not.

    Cached per process: a Monte Carlo study asks for it once per chunk.
    """
    det_task = dataclasses.replace(task, run_in=steady_state_run_in(task)) if steady_state else task
    pilot = PilotModelPilot(
        params, dt=task.dt, obs_names=task.obs_names, max_control=task.max_control, num_envs=1
    )
    return record(det_task, pilot, 1, reset=pilot.reset)


def iter_pilot_model_chunks(
    runs: int = 1,
    *,
    params: PilotModelParameters | None = None,
    task: TrackingTask | None = None,
    remnant_ratio: float = 0.1,
    seed: int | Sequence[int] | None = 0,
    steady_state: bool = True,
    chunk_size: int = 2000,
    remnant_scaling: str = "per-run",
    remnant_definition: str = "n",
) -> Iterator[Episode]:
    """Monte Carlo runs of the pilot model, yielded as episodes of at most ``chunk_size`` runs.

    Memory stays at one chunk (about ``6 * chunk_size * samples * 8`` bytes plus the remnant),
    whatever ``runs`` is. The arguments are those of :func:`simulate_pilot_model`; the chunks
    concatenated are exactly its result. Each chunk's arrays are fresh (not reused).
    """
    _check_args(runs, remnant_ratio, chunk_size)
    if remnant_scaling not in ("per-run", "ensemble"):
        raise ValueError(
            f"remnant_scaling must be 'per-run' or 'ensemble'; got {remnant_scaling!r}"
        )
    if remnant_definition not in ("n", "contribution"):
        raise ValueError(
            f"remnant_definition must be 'n' or 'contribution'; got {remnant_definition!r}"
        )
    params = params if params is not None else PilotModelParameters()
    task = dataclasses.replace(task if task is not None else TrackingTask(), motion_cues=True)
    if task.random_phases:
        raise ValueError(
            "the pilot-model Monte Carlo flies identical forcing functions in every run; "
            "random_phases must be False"
        )

    def pilot_for(b: int) -> PilotModelPilot:
        return PilotModelPilot(
            params, dt=task.dt, obs_names=task.obs_names, max_control=task.max_control, num_envs=b
        )

    # 1. Deterministic part, one run (cached: identical for every chunk of a study).
    det = deterministic_part(params, task, steady_state)
    meta = {
        "pilot": "pilot_model",
        "params": params.to_dict(),
        "remnant_ratio": float(remnant_ratio),
        "seed": list(seed) if isinstance(seed, Sequence) else seed,
        "steady_state": bool(steady_state),
        "remnant_scaling": remnant_scaling,
        "remnant_definition": remnant_definition,
        "run_in": task.run_in,
        "dt": task.dt,
    }
    nm = task.measurement_steps
    g_common = None
    if remnant_scaling == "ensemble" and remnant_ratio > 0:
        g_common = ensemble_remnant_gain(
            det.u, task, pilot_for(1), remnant_ratio, remnant_definition
        )
    # 2. Remnant response per run with zero forcing, then 3. the exact per-run scaling.
    # With steady_state the remnant response is flown NOISE_SETTLE s longer before the
    # window, so it too is stationary there (the slow 6 s mode would leave the remnant's
    # closed-loop variance ~2 % low after 8.08 s); from rest the experiment's run-in is kept.
    quiet = dataclasses.replace(
        task,
        target=task.target.scaled(0.0),
        disturbance=task.disturbance.scaled(0.0),
        run_in=task.run_in + (NOISE_SETTLE if steady_state else 0.0),
    )
    rng = np.random.default_rng(seed)
    for start in range(0, runs, chunk_size):
        b = min(chunk_size, runs - start)
        if remnant_ratio == 0:
            sig = {name: np.repeat(getattr(det, name), b, axis=0) for name in SIGNALS}
            _check_bounds(sig["u"], task.max_control)
            yield dataclasses.replace(det, n=np.zeros((b, nm)), metadata=meta, **sig)
            continue
        n0 = unit_remnant(rng, b, quiet.total_steps, task.dt)
        pilot = pilot_for(b)
        # The forcing functions are zero in this flight: ft and fd of every run are the
        # deterministic part's, shared as read-only broadcast views (no copies).
        rows = _fly(quiet, pilot, b, reset=lambda p=pilot, n=n0: p.reset(n), names=("e", "u", "x"))
        rows["n"] = n0[quiet.run_in_steps : quiet.run_in_steps + nm]
        if g_common is None:
            g = remnant_gains(det.u[0], rows["u"], rows["n"], remnant_ratio, remnant_definition)
        else:
            g = np.full(b, g_common)
        out = {}
        for name, arr in rows.items():  # in place: time-major, scaled and shifted
            arr *= g
            if name != "n":
                arr += getattr(det, name)[0][:, None]
            out[name] = arr.T
        for name in ("ft", "fd"):
            out[name] = np.broadcast_to(getattr(det, name), (b, nm))
        _check_bounds(out["u"], task.max_control)
        yield dataclasses.replace(det, metadata=meta, **out)


def simulate_pilot_model(
    runs: int = 1,
    *,
    params: PilotModelParameters | None = None,
    task: TrackingTask | None = None,
    remnant_ratio: float = 0.1,
    seed: int | Sequence[int] | None = 0,
    steady_state: bool = True,
    chunk_size: int = 2000,
    progress: bool = False,
    remnant_scaling: str = "per-run",
    remnant_definition: str = "n",
) -> Episode:
    """Monte Carlo runs of the pilot model in the roll-tracking loop (Sec. V.A).

    Parameters
    ----------
    runs : int
        Number of runs (each its own remnant realisation; same forcing and parameters).
    params : PilotModelParameters, optional
        Pilot parameters (Table 1).
    task : TrackingTask, optional
        The condition; the paper's by default, with ``motion_cues=True`` forced (the
        vestibular path needs the roll rate).
    remnant_ratio : float
        Remnant power ratio ``r`` over the measurement window, in [0, 0.9]; see
        ``remnant_definition``.
    seed : int, sequence of int, or None
        Seed of the remnant generator (``numpy.random.default_rng``); a sequence such as
        ``[study_seed, chunk_index]`` gives independent streams for parallel chunks.
    steady_state : bool
        Start the deterministic part in the periodic steady state (see module docstring);
        ``False`` flies the task's own run-in from rest, as the experiment does.
    chunk_size : int
        Runs flown at once; see :func:`iter_pilot_model_chunks` to process chunk by chunk.
    progress : bool
        Show a tqdm progress bar over runs.
    remnant_scaling : {"per-run", "ensemble"}
        ``"per-run"``: every run has exactly the ratio ``r`` (:func:`remnant_gains`);
        ``"ensemble"``: one gain for all runs so that the *expected* variances have the ratio
        (:func:`ensemble_remnant_gain`), the runs scatter around it.
    remnant_definition : {"n", "contribution"}
        ``"n"``: ``var(n) = r var(u)`` (TASK_SPEC; reachable only for ``r`` below about 0.36
        with Table 1, since the loop amplifies the remnant near 4 rad/s);
        ``"contribution"``: ``var(u_n) = r var(u)``, the share of the control power the
        remnant contributes (the paper's reading in Sec. V.B.6), reachable for any ``r < 1``.

    Returns
    -------
    Episode
        Signals ``(runs, samples)`` of the measurement window, remnant ``n`` included.
    """
    _check_args(runs, remnant_ratio, chunk_size)
    chunks = iter_pilot_model_chunks(
        runs,
        params=params,
        task=task,
        remnant_ratio=remnant_ratio,
        seed=seed,
        steady_state=steady_state,
        chunk_size=chunk_size,
        remnant_scaling=remnant_scaling,
        remnant_definition=remnant_definition,
    )
    if runs <= chunk_size and not progress:
        return next(chunks)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=runs, desc="simulate", unit="run")
    parts: list[Episode] = []
    for ep in chunks:
        parts.append(ep)
        if bar is not None:
            bar.update(ep.n_runs)
    if bar is not None:
        bar.close()
    first = parts[0]
    if len(parts) == 1:
        return first
    sig = {name: np.concatenate([getattr(p, name) for p in parts]) for name in (*SIGNALS, "n")}
    return dataclasses.replace(first, **sig)


def _check_bounds(u: NDArray[np.float64], max_control: float) -> None:
    peak = float(np.max(np.abs(u)))
    if peak > max_control:
        raise ValueError(
            f"the control reached |u| = {peak:.3g} beyond max_control = {max_control}: the action "
            "would be clipped and the loop is no longer linear; raise TrackingTask.max_control"
        )
