"""Fly pilots through the roll-tracking environment and record :class:`Episode` objects.

:func:`record` (:mod:`agents.recording`) flies any policy through the native vector
environment and keeps the measurement window; a pilot model in the paper's kind of task is
flown by one compiled loop (:mod:`agents.loop_kernel`). :func:`simulate_pilot_model` is the
Monte Carlo workhorse for the pilot model (Sec. V.A of the seed paper), built on two facts of
the linear loop:

* **Periodic steady state.** The slowest closed-loop mode decays slowly: its time constant
  ``T`` (:func:`agents.closed_loop.slowest_time_constant`; 5.86 s for Table 1, set by the
  semicircular-canal lag ``tau_v2 = 6 s``) leaves a noise-free run flown from rest with a
  transient of several percent at the input frequencies after the experiment's 8.08 s
  run-in. With ``steady_state=True`` (the default) the deterministic, forcing-driven part of
  every run is flown once with the run-in extended by whole forcing periods until the
  transient ``e^{-t/T}`` is below ``1e-9`` (:func:`steady_state_run_in`), which puts the
  window in the periodic steady state without changing the forcing-function phases in it.
* **Superposition.** With the action inside its bounds the loop is linear, so every signal of
  a run is ``deterministic part + g * remnant response``. The remnant response of each run is
  flown with the forcing functions set to zero and a unit-scale remnant; the gain ``g`` of
  each run then follows in closed form from ``var(g n0) = r var(u_f + g u_n0)`` over the
  measurement window (``var(u)`` includes the remnant's own closed-loop contribution, as
  Sec. V.A has it: "the total power of the remnant signal is scaled to 10% of the power of the
  pilot control signal u"), so every run has exactly ``var(n) / var(u) = r``. The test suite
  checks that the superposed signals equal a literal flight of the same run to rounding error.

**Conditions.** The task's scale factors, plant, motion gain and washout are flown; the
episode holds the flown (scaled) forcing functions and ``metadata["task"]``. ``Hpx`` is on
the aircraft's roll ``x``: the vestibular path acts on the felt motion, so the identified
``Hpx`` is :func:`agents.closed_loop.effective_hpx` (a fitted ``Km`` is ``motion_gain Km``).

Lead times derived from ``T`` (the remnant flight's settling, :func:`noise_settle_time`, and
the impulse-response length of :func:`ensemble_remnant_gain`) are rounded up to whole
multiples of :data:`LEAD_TIME_STEP` (10 s); for Table 1 that gives the 20 s and 60 s these
steps have always used.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.closed_loop import slowest_time_constant
from agents.pilot_model import PilotModelPilot
from agents.recording import fly, record
from agents.remnant import remnant_filter, unit_remnant
from agents.superposition import scale_and_shift, window_moments
from identification.episode import SIGNALS, Episode
from identification.errors import InputError
from identification.pilot_model import PilotModelParameters
from mlid_env.task import TrackingTask

__all__ = [
    "LEAD_TIME_STEP",
    "NOISE_TOLERANCE",
    "STEADY_STATE_TOLERANCE",
    "RemnantRatioError",
    "deterministic_part",
    "ensemble_remnant_gain",
    "iter_pilot_model_chunks",
    "noise_settle_time",
    "record",
    "remnant_gains",
    "simulate_pilot_model",
    "steady_state_run_in",
]

#: Transient of the slowest mode left at the window's start by the steady-state run-in,
#: relative to its size from rest (``e^{-t/T}``).
STEADY_STATE_TOLERANCE = 1e-9
#: Variance transient of the slowest mode left at the window's start in the remnant flight
#: with ``steady_state`` (``e^{-2 t/T}``; without the extra settling it is ~2 % after 8.08 s).
NOISE_TOLERANCE = 1e-4
#: Lead times derived from the slowest time constant are rounded up to multiples of this [s].
LEAD_TIME_STEP = 10.0
#: Time constants of the slowest mode in the impulse response of :func:`ensemble_remnant_gain`.
_IMPULSE_TIME_CONSTANTS = 10.0


class RemnantRatioError(InputError):
    """The requested remnant power ratio cannot be reached in this loop."""


def _round_up(t: float, step: float = LEAD_TIME_STEP) -> float:
    """``t`` [s] rounded up to a whole multiple of ``step`` [s] (0 for ``t <= 0``)."""
    return step * max(0, int(np.ceil(t / step)))


def steady_state_run_in(
    task: TrackingTask,
    tolerance: float = STEADY_STATE_TOLERANCE,
    *,
    params: PilotModelParameters | None = None,
) -> float:
    """``task.run_in`` plus whole forcing periods, long enough for ``e^{-t/T} < tolerance``.

    Parameters
    ----------
    task : TrackingTask
        The condition (its run-in [s], forcing period [s] and plant gain ``Kc``).
    tolerance : float
        Transient of the slowest mode left at the window's start, relative to its size from
        rest.
    params : PilotModelParameters, optional
        The pilot, whose loop sets the slowest time constant ``T``
        (:func:`~agents.closed_loop.slowest_time_constant`); Table 1 by default.

    Returns
    -------
    float
        The run-in [s]: 8.08 s + 2 x 81.92 s for Table 1 and the paper's task
        (``T = 5.86`` s needs 121 s).
    """
    need = -np.log(tolerance) * slowest_time_constant(params, task=task)
    periods = max(0, int(np.ceil((need - task.run_in) / task.target.period)))
    return task.run_in + periods * task.target.period


def noise_settle_time(
    task: TrackingTask,
    tolerance: float = NOISE_TOLERANCE,
    *,
    params: PilotModelParameters | None = None,
) -> float:
    """Extra settling of the remnant flight before its run-in [s] (``steady_state=True``).

    The remnant flight starts from rest, so the closed-loop variance of the remnant response
    approaches its stationary value as ``1 - e^{-2 t/T}``; the flight is started early enough
    that ``e^{-2 t/T} <= tolerance`` at the window's start, the lead rounded up to whole
    :data:`LEAD_TIME_STEP`.

    Parameters
    ----------
    task : TrackingTask
        The condition (its run-in [s] and plant gain ``Kc``).
    tolerance : float
        Relative variance transient left at the window's start.
    params : PilotModelParameters, optional
        The pilot, whose loop sets ``T``; Table 1 by default.

    Returns
    -------
    float
        The extra settling [s]: 20 s for Table 1 and the paper's 8.08 s run-in (27.0 s are
        needed in all).
    """
    need = -np.log(tolerance) / 2 * slowest_time_constant(params, task=task)
    return _round_up(need - task.run_in)


def remnant_gains(
    u_f: NDArray[np.float64],
    u_n0: NDArray[np.float64],
    n0: NDArray[np.float64],
    r: float,
    definition: str = "n",
) -> NDArray[np.float64]:
    """Per-run remnant gains ``g`` that set the remnant power ratio exactly in every run.

    With ``u = u_f + g u_n0`` (window variances, means removed):

    * ``definition="n"``: ``var(g n0) = r var(u)`` (Sec. V.A: "the total power of the remnant
      signal is scaled to 10% of the power of the pilot control signal u");
      solves ``a g^2 + b g + c = 0`` with ``a = var(n0) - r var(u_n0)``,
      ``b = -2 r cov(u_f, u_n0)``, ``c = -r var(u_f)``.
    * ``definition="contribution"``: ``var(g u_n0) = r var(u)`` (Sec. V.B.6: "10% of the power
      of the control signal is contributed by the remnant"); ``a = (1 - r) var(u_n0)``.

    Parameters
    ----------
    u_f : ndarray, shape (samples,)
        Deterministic (forcing-driven) control over the window [control unit].
    u_n0 : ndarray, shape (samples, runs)
        Closed-loop control response to the unit remnant, time-major [control unit].
    n0 : ndarray, shape (samples, runs)
        The unit remnant itself over the window, time-major [control unit].
    r : float
        Remnant power ratio, in [0, 1).
    definition : {"n", "contribution"}
        Which power the ratio sets (see above).

    Returns
    -------
    ndarray, shape (runs,)
        The gains ``g`` [-], > 0.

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
    # One pass per signal: the variances and the covariance with uf (agents.superposition).
    _, var_un, cross = window_moments(u_n0, uf)
    if definition == "n":
        var_n0 = window_moments(n0)[1]
        a = var_n0 - r * var_un
        if np.any(a <= 0):
            reach = var_n0 / var_un
            raise RemnantRatioError(
                f"remnant ratio r={r} is not reachable in every run: the remnant's own "
                f"closed-loop response limits var(n)/var(u) to {np.min(reach):.3f} in the worst "
                f"run (about {np.mean(reach):.2f} on average over these runs). Use "
                "remnant_scaling='ensemble' for r below that average, or "
                "remnant_definition='contribution'"
            )
    else:
        a = (1.0 - r) * var_un
    b = -2 * r * cross / uf.size  # uf has zero mean: no need to centre u_n0
    c = -r * np.mean(uf**2)
    return (-b + np.sqrt(b**2 - 4 * a * c)) / (2 * a)


def _quiet(task: TrackingTask, **changes: Any) -> TrackingTask:
    """``task`` with both forcing functions at zero (and ``changes`` applied)."""
    return dataclasses.replace(
        task, target=task.target.scaled(0.0), disturbance=task.disturbance.scaled(0.0), **changes
    )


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
    filter's impulse response as its remnant) through the environment with zero forcing.
    Both are taken over 10 time constants of the slowest mode (e^-10 left), rounded up to
    whole :data:`LEAD_TIME_STEP` (60 s for Table 1). The cross term averages to zero.

    Parameters
    ----------
    det_u : ndarray
        Deterministic (forcing-driven) control over the window [control unit].
    task : TrackingTask
        The condition (sample time [s], forcing period [s], plant gain).
    pilot : PilotModelPilot
        The pilot, one env.
    r : float
        Remnant power ratio, in [0, 1).
    definition : {"n", "contribution"}
        Which power the ratio sets (see :func:`remnant_gains`).

    Returns
    -------
    float
        The gain [-].

    Raises
    ------
    RemnantRatioError
        If ``r`` is beyond ``E var(n) / E var(u_n)`` (``definition="n"``).
    """
    length = _round_up(_IMPULSE_TIME_CONSTANTS * slowest_time_constant(pilot.params, task=task))
    b_f, a_f = remnant_filter(task.dt)
    steps = round(length / task.dt)
    impulse = np.zeros(steps)
    impulse[0] = 1.0
    from scipy.signal import lfilter  # here, not at import: 0.6 s

    h_n = lfilter(b_f, a_f, impulse)
    period = task.target.period
    quiet = _quiet(task, run_in=0.0, measurement_time=period * np.ceil(length / period))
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


def _check_args(
    runs: Any, remnant_ratio: Any, chunk_size: Any, remnant_scaling: Any, remnant_definition: Any
) -> None:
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
    if remnant_scaling not in ("per-run", "ensemble"):
        raise ValueError(
            f"remnant_scaling must be 'per-run' or 'ensemble'; got {remnant_scaling!r}"
        )
    if remnant_definition not in ("n", "contribution"):
        raise ValueError(
            f"remnant_definition must be 'n' or 'contribution'; got {remnant_definition!r}"
        )


def _pilot(params: PilotModelParameters, task: TrackingTask, runs: int) -> PilotModelPilot:
    return PilotModelPilot(
        params, dt=task.dt, obs_names=task.obs_names, max_control=task.max_control, num_envs=runs
    )


@functools.lru_cache(maxsize=8)
def deterministic_part(
    params: PilotModelParameters, task: TrackingTask, steady_state: bool = True
) -> Episode:
    """The noise-free run of the pilot model (one run), in the periodic steady state or not.

    Cached per process: a Monte Carlo study asks for it once per chunk.

    Parameters
    ----------
    params : PilotModelParameters
        The pilot.
    task : TrackingTask
        The condition (with ``motion_cues=True``).
    steady_state : bool
        Fly :func:`steady_state_run_in` instead of the task's run-in from rest.
    """
    run_in = steady_state_run_in(task, params=params) if steady_state else task.run_in
    pilot = _pilot(params, task, 1)
    return record(dataclasses.replace(task, run_in=run_in), pilot, 1, reset=pilot.reset)


def _superpose(
    det: Episode, rows: dict[str, NDArray[np.float64]], g: NDArray[np.float64], max_control: float
) -> dict[str, NDArray[np.float64]]:
    """Signals ``(runs, samples)`` of ``det + g * remnant response`` (``rows``, time-major).

    ``rows`` is scaled and shifted in place; ``ft`` and ``fd`` (zero in the remnant flight)
    are the deterministic part's, shared as read-only broadcast views (no copies). The
    control must stay within ``max_control`` (:func:`_check_bounds`).
    """
    out = {}
    for name, arr in rows.items():
        # arr = g arr (+ the noise-free run), in one pass (agents.superposition)
        lo, hi = scale_and_shift(arr, g, None if name == "n" else getattr(det, name)[0])
        if name == "u":
            _check_bounds(lo, hi, max_control)
        out[name] = arr.T
    b, nm = g.size, det.n_samples
    for name in ("ft", "fd"):
        out[name] = np.broadcast_to(getattr(det, name), (b, nm))
    return out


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
    whatever ``runs`` is. The chunks concatenated are exactly :func:`simulate_pilot_model`'s
    result for the same arguments. Each chunk's arrays are fresh (not reused).

    Parameters
    ----------
    runs : int
        Number of runs (each its own remnant realisation; same forcing and parameters).
    params : PilotModelParameters, optional
        Pilot parameters (Table 1).
    task : TrackingTask, optional
        The condition; the paper's by default, with ``motion_cues=True`` forced (the
        vestibular path needs the roll rate); all its conditions are flown (module
        docstring: ``Hpx`` on ``x`` is :func:`agents.closed_loop.effective_hpx`).
    remnant_ratio : float
        Remnant power ratio ``r`` over the measurement window, in [0, 0.9]; see
        ``remnant_definition``.
    seed : int, sequence of int, or None
        Seed of the remnant generator (``numpy.random.default_rng``); a sequence such as
        ``[study_seed, chunk_index]`` gives independent streams for parallel chunks.
    steady_state : bool
        Start the deterministic part in the periodic steady state and let the remnant
        response settle for :func:`noise_settle_time` more (see module docstring);
        ``False`` flies the task's own run-in from rest, as the experiment does.
    chunk_size : int
        Runs flown at once.
    remnant_scaling : {"per-run", "ensemble"}
        ``"per-run"``: every run has exactly the ratio ``r`` (:func:`remnant_gains`);
        ``"ensemble"``: one gain for all runs so that the *expected* variances have the ratio
        (:func:`ensemble_remnant_gain`), the runs scatter around it.
    remnant_definition : {"n", "contribution"}
        ``"n"``: ``var(n) = r var(u)`` (Sec. V.A; reachable only for ``r`` below about 0.36
        with Table 1, since the loop amplifies the remnant near 4 rad/s);
        ``"contribution"``: ``var(u_n) = r var(u)``, the share of the control power the
        remnant contributes (the paper's reading in Sec. V.B.6), reachable for any ``r < 1``.

    Yields
    ------
    Episode
        Signals ``(b, samples)`` of the measurement window, remnant ``n`` included.
    """
    _check_args(runs, remnant_ratio, chunk_size, remnant_scaling, remnant_definition)
    params = params if params is not None else PilotModelParameters()
    task = dataclasses.replace(task if task is not None else TrackingTask(), motion_cues=True)
    if task.random_phases:
        raise ValueError(
            "the pilot-model Monte Carlo flies identical forcing functions in every run; "
            "random_phases must be False"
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
        "task": task.to_dict(),
    }
    nm = task.measurement_steps
    g_common = None
    if remnant_scaling == "ensemble" and remnant_ratio > 0:
        g_common = ensemble_remnant_gain(
            det.u, task, _pilot(params, task, 1), remnant_ratio, remnant_definition
        )
    # 2. Remnant response per run with zero forcing, then 3. the exact per-run scaling. With
    # steady_state the remnant response settles longer before the window, so it too is
    # stationary there; from rest the experiment's run-in is kept.
    settle = noise_settle_time(task, params=params) if steady_state else 0.0
    quiet = _quiet(task, run_in=task.run_in + settle)
    rng = np.random.default_rng(seed)
    for start in range(0, runs, chunk_size):
        b = min(chunk_size, runs - start)
        if remnant_ratio == 0:
            sig = {name: np.repeat(getattr(det, name), b, axis=0) for name in SIGNALS}
            _check_bounds(sig["u"].min(), sig["u"].max(), task.max_control)
            yield dataclasses.replace(det, n=np.zeros((b, nm)), metadata=meta, **sig)
            continue
        n0 = unit_remnant(rng, b, quiet.total_steps, task.dt)
        pilot = _pilot(params, task, b)
        rows = fly(quiet, pilot, b, reset=lambda p=pilot, n=n0: p.reset(n), names=("e", "u", "x"))
        rows["n"] = n0[quiet.run_in_steps : quiet.run_in_steps + nm]
        if g_common is None:
            g = remnant_gains(det.u[0], rows["u"], rows["n"], remnant_ratio, remnant_definition)
        else:
            g = np.full(b, g_common)
        out = _superpose(det, rows, g, task.max_control)
        yield dataclasses.replace(det, metadata=meta, **out)


def simulate_pilot_model(runs: int = 1, *, progress: bool = False, **options: Any) -> Episode:
    """Monte Carlo runs of the pilot model in the roll-tracking loop (Sec. V.A), as one episode.

    Parameters
    ----------
    runs : int
        Number of runs.
    progress : bool
        Show a tqdm progress bar over runs.
    **options
        The keyword arguments of :func:`iter_pilot_model_chunks`: ``params``, ``task``,
        ``remnant_ratio`` (0.1), ``seed`` (0), ``steady_state`` (True), ``chunk_size``
        (2000), ``remnant_scaling`` ("per-run") and ``remnant_definition`` ("n").

    Returns
    -------
    Episode
        Signals ``(runs, samples)`` of the measurement window, remnant ``n`` included.
    """
    chunks = iter_pilot_model_chunks(runs, **options)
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


def _check_bounds(lo: ArrayLike, hi: ArrayLike, max_control: float) -> None:
    """Refuse a control whose smallest ``lo`` or largest ``hi`` value is beyond the bound."""
    peak = max(float(np.max(hi)), -float(np.min(lo)))
    if peak > max_control:
        raise ValueError(
            f"the control reached |u| = {peak:.3g} beyond max_control = {max_control}: the action "
            "would be clipped and the loop is no longer linear; raise TrackingTask.max_control"
        )
