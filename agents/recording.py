"""Fly a policy through the roll-tracking loop and record the measurement window.

:func:`record` flies any policy through the native vector environment
(:class:`~mlid_env.vector.RollTrackingVectorEnv`), one step at a time. A multichannel pilot
model (:class:`~agents.pilot_model.PilotModelPilot`) at rest, built for a task the kernel
flies (:func:`agents.loop_kernel.mismatch` finds nothing), is flown instead by the compiled loop of
:mod:`agents.loop_kernel`: the same arithmetic in one call (about 2x faster for 1,000 runs,
far more for one run), equal to the step-by-step flight to rounding (tested). The pilot's own
state is left at rest by the compiled flight (the step-by-step one leaves it at the end of the
flight): a pilot flown again without ``reset`` flies from rest, with its remnant from the
start.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents import loop_kernel
from agents.pilot_model import PilotModelPilot
from identification.episode import SIGNALS, Episode
from identification.multisine import Multisine
from mlid_env.roll_tracking import check_action
from mlid_env.task import TrackingTask
from mlid_env.vector import RollTrackingVectorEnv

__all__ = ["record"]


def _window_multisine(ms: Multisine, t0: float) -> Multisine:
    """``ms`` re-expressed with the measurement window's time origin at absolute time ``t0``."""
    return ms.with_phase(np.mod(ms.phase + ms.omega * t0, 2 * np.pi))


def _compiled(task: TrackingTask, policy: Any, runs: int) -> bool:
    """Whether ``policy`` (after its reset) is a pilot model at rest the kernel can fly."""
    return (
        isinstance(policy, PilotModelPilot)
        and policy.num_envs == runs
        and policy.at_rest()
        and loop_kernel.mismatch(task, policy) is None
    )


def fly(
    task: TrackingTask,
    policy: Callable[[NDArray[np.float64]], Any],
    runs: int,
    *,
    seed: int | None = None,
    reset: Callable[[], None] | None = None,
    names: tuple[str, ...] = SIGNALS,
) -> dict[str, NDArray[np.float64]]:
    """Fly ``runs`` runs; the window's ``names`` time-major, ``(samples, runs)`` C-contiguous.

    Parameters are those of :func:`record` (``names``: which of
    :data:`~identification.episode.SIGNALS` to keep).
    """
    env = RollTrackingVectorEnv(runs, task=task)
    obs, _ = env.reset(seed=seed)
    if reset is not None:
        reset()
    if _compiled(task, policy, runs):
        remnant = policy.remnant if policy.remnant is not None else np.zeros((0, runs))
        # the pilot's own state stays at rest (a step-by-step flight leaves it at the end)
        return loop_kernel.fly_pilot_model(task, policy, remnant, names=names)
    n0, nm = task.run_in_steps, task.measurement_steps
    # One row per step; episodes get (runs, samples) views (no copy: fresh memory is costly).
    rows = {name: np.empty((nm, runs)) for name in names}
    where = {name: SIGNALS.index(name) for name in names}
    # env.advance: step()'s dynamics to the bit, without its rewards and info dicts.
    for j in range(-n0, nm):
        obs, signals = env.advance(check_action(policy(obs), (runs, 1)))
        if j >= 0:
            for name, i in where.items():
                rows[name][j] = signals[i]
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
    rows = fly(task, policy, runs, seed=seed, reset=reset)
    out = {name: rows[name].T for name in SIGNALS}
    if keep_n is not None:
        out["n"] = keep_n[n0 : n0 + nm].T
    t0 = n0 * task.dt
    return Episode(
        t=task.dt * np.arange(nm),
        dt=task.dt,
        target=_window_multisine(task.target_forcing, t0),
        disturbance=_window_multisine(task.disturbance_forcing, t0),
        metadata=metadata or {},
        **out,
    )
