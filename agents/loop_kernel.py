"""The pilot model flown in the loop by one compiled (numba) kernel: the study's fast flight.

:func:`agents.recording.record` flies any policy through
:class:`~mlid_env.vector.RollTrackingVectorEnv`, one Python step at a time: about 30 numpy
calls per sample, ~150 us per sample for 1,000 runs, most of it call overhead (the loop's
arithmetic is some 150 floating-point operations per run and sample). For the multichannel
pilot model (:class:`~agents.pilot_model.PilotModelPilot`) in a task the kernel supports, the
same recursion runs here as one compiled loop over the samples, runs innermost.

What is flown is the environment's and the pilot's arithmetic, operation for operation, on
their own discretised matrices (the kernel takes them from the pilot and the task; nothing is
derived again; the pilot's own state is neither read nor changed):

- the pilot: its error and felt-rate histories (the delayed samples of each path, oldest
  first), the one product ``[s_k; u_k] = M [s_{k-1}; V_e; V_p]``, the first-order-hold
  feed-through ``D`` of each path, plus the remnant ``n_k``; its action ``u / max_control``;
- the environment (:meth:`~mlid_env.vector.RollTrackingVectorEnv.advance`): the action clipped
  to [-1, 1] and scaled by ``max_control``, ``e = ft - x``, ``w = u + fd``, the zero-order-hold
  double integrator ``x + dt p + b_x w``, ``p + b_p w``, and the felt rate ``K_mot p`` (a
  motion gain without washout).

The product ``M z`` is summed in column order here, where numpy's BLAS chooses its own order
(and may fuse multiplies and adds), so the signals equal the environment's flight to rounding,
not bit for bit (tested: within 1e-12 of the signal's size over the study's 11,000 samples).
Other tasks (other plants, a washout, the error rate in the observation) are flown by
:func:`agents.recording.record`; :func:`supports` says which.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from agents.pilot_model import PilotModelPilot
from identification.checks import run_ranges
from identification.compiled import read_only_float64
from mlid_env.plant import DiscreteDoubleIntegrator
from mlid_env.task import TrackingTask

__all__ = ["fly_pilot_model", "mismatch", "supports"]


def supports(task: TrackingTask) -> bool:
    """Whether :func:`fly_pilot_model` flies ``task``: a double integrator, motion cues
    through a motion gain without washout, no error rate in the observation, no random
    phases.

    Parameters
    ----------
    task : TrackingTask
        The condition.
    """
    return (
        task.motion_cues
        and not task.error_rate
        and not task.random_phases
        and not task.discrete_motion().filtered
        and isinstance(task.discrete_plant(), DiscreteDoubleIntegrator)
    )


def mismatch(task: TrackingTask, pilot: PilotModelPilot) -> str | None:
    """Why :func:`fly_pilot_model` cannot fly ``pilot`` in ``task``, or ``None`` if it can.

    The task must be one the kernel :func:`supports`, and the pilot built for it: its ``dt``,
    its ``max_control``, and its observation layout (where it reads ``e`` and the felt
    ``roll_rate``) the task's.

    Parameters
    ----------
    task : TrackingTask
        The condition.
    pilot : PilotModelPilot
        The pilot.
    """
    if not supports(task):
        return (
            "fly_pilot_model flies a double integrator with motion cues through a motion gain "
            "(no washout, no error rate, no random phases); fly this task with "
            "agents.recording.record"
        )
    if pilot.dt != task.dt or pilot.max_control != task.max_control:
        return (
            f"the pilot was built for dt={pilot.dt}, max_control={pilot.max_control}; the "
            f"task has dt={task.dt}, max_control={task.max_control}"
        )
    if pilot._i_p is None:
        return "the pilot must read the felt roll rate ('roll_rate' observation)"
    names = task.obs_names
    if (pilot._i_e, pilot._i_p) != (names.index("e"), names.index("roll_rate")):
        return (
            f"the pilot reads e and roll_rate at observation indices {pilot._i_e}, "
            f"{pilot._i_p}; the task's observation is {names}"
        )
    return None


def fly_pilot_model(
    task: TrackingTask,
    pilot: PilotModelPilot,
    remnant: NDArray[np.float64],
    *,
    names: tuple[str, ...] = ("e", "u", "x"),
) -> dict[str, NDArray[np.float64]]:
    """Fly ``pilot`` from rest with ``remnant`` through ``task``; the window's signals.

    Parameters
    ----------
    task : TrackingTask
        The condition; :func:`supports` must hold.
    pilot : PilotModelPilot
        The pilot, built for ``task`` (its ``dt``, ``obs_names``, ``max_control``); its state
        is not used or changed (the flight starts at rest, as after ``reset``).
    remnant : ndarray, shape (steps, num_envs)
        The remnant ``n`` [control unit] added to the control at each step (steps beyond its
        length get none), as :meth:`PilotModelPilot.reset` takes it.

    Returns
    -------
    dict of str to ndarray
        ``"e"`` [rad], ``"u"`` [control unit], ``"x"`` [rad] of the measurement window,
        time-major ``(measurement_steps, num_envs)`` C-contiguous, as
        :func:`agents.recording.record` records them.

    Raises
    ------
    ValueError
        If the task is not one the kernel flies, the pilot was not built for it
        (:func:`mismatch`), or the remnant does not fit it.
    """
    # Long function: the checks, the kernel's packed arguments and its one call, in order.
    reason = mismatch(task, pilot)
    if reason is not None:
        raise ValueError(reason)
    n = read_only_float64(remnant)
    runs = pilot.num_envs
    if n.ndim != 2 or n.shape[1] != runs:
        raise ValueError(f"remnant must have shape (steps, {runs}); got {n.shape}")
    # each run's range in one pass over the time-major remnant (NaN where a run holds one)
    if n.size and not all(np.isfinite(v).all() for v in run_ranges(n.T)):
        raise ValueError("remnant must be finite; it holds NaN or infinite values")
    unknown = set(names) - {"ft", "fd", "e", "u", "x"}
    if unknown:
        raise ValueError(f"names must be among ft, fd, e, u, x; got {sorted(unknown)}")
    plant, motion = task.discrete_plant(), task.discrete_motion()
    n0, nm = task.run_in_steps, task.measurement_steps
    t = task.time()
    ft = read_only_float64(task.target_forcing(t))
    fd = read_only_float64(task.disturbance_forcing(t))
    out = np.empty((3, nm, runs))
    vis, ves = pilot.visual, pilot.vestibular
    finite = _fly(
        read_only_float64(pilot._M),
        np.array([pilot._ns, vis.m, ves.m, pilot._len, n0, nm], dtype=np.int64),
        np.array(
            [
                float(vis.D),
                float(vis.alpha),
                float(ves.D),
                float(ves.alpha),
                float(task.max_control),
                float(plant.dt),
                float(plant.b_x),
                float(plant.b_p),
                float(motion.gain),
            ]
        ),
        n,
        ft,
        fd,
        out,
    )
    if not finite:
        # as check_action refuses it in the step-by-step flight
        raise ValueError(
            "the pilot's action became NaN or infinite in the flight (an unstable pilot model "
            "for this task?); actions must be finite"
        )
    rows = {"e": out[0], "u": out[1], "x": out[2]}
    for name, table in (("ft", ft), ("fd", fd)):
        if name in names:
            rows[name] = np.repeat(table[n0 : n0 + nm, None], runs, axis=1)
    return {name: rows[name] for name in names}


@numba.njit(cache=True, nogil=True)
def _fly(
    M: NDArray[np.float64],
    sizes: NDArray[np.int64],
    coef: NDArray[np.float64],
    remnant: NDArray[np.float64],
    ft: NDArray[np.float64],
    fd: NDArray[np.float64],
    out: NDArray[np.float64],
) -> bool:
    """The loop of :func:`fly_pilot_model`, written into ``out`` (3, nm, runs); False if an
    action was not finite."""
    # Long function: the whole loop in one compiled body (a call per sample is what it removes).
    ns, me, mp, L, n0, nm = sizes[0], sizes[1], sizes[2], sizes[3], sizes[4], sizes[5]
    dv, av, dm, am, mc, dt, b_x, b_p, gain = (
        coef[0],
        coef[1],
        coef[2],
        coef[3],
        coef[4],
        coef[5],
        coef[6],
        coef[7],
        coef[8],
    )
    runs = remnant.shape[1]
    n_rem = remnant.shape[0]
    nz = ns + 6
    z = np.zeros((nz, runs))
    su = np.empty((ns + 1, runs))
    hist_e = np.zeros((2 * L, runs))
    hist_p = np.zeros((2 * L, runs))
    x = np.zeros(runs)
    p = np.zeros(runs)
    felt = np.zeros(runs)
    finite = True
    pos = 0
    for k in range(n0 + nm):
        ftk = ft[k]
        # the pilot's observation at k: e = ft - x, the felt rate; into both ring copies
        for r in range(runs):
            e = ftk - x[r]
            hist_e[pos, r] = e
            hist_e[pos + L, r] = e
            hist_p[pos, r] = felt[r]
            hist_p[pos + L, r] = felt[r]
        for i in range(3):
            for r in range(runs):
                z[ns + i, r] = hist_e[pos + L - me - 2 + i, r]
                z[ns + 3 + i, r] = hist_p[pos + L - mp - 2 + i, r]
        # [s_k; u_k] = M z, summed in column order; M's zeros skipped (adding 0 z is exact)
        for i in range(ns + 1):
            m0 = M[i, 0]
            for r in range(runs):
                su[i, r] = m0 * z[0, r]
            for j in range(1, nz):
                mij = M[i, j]
                if mij == 0.0:
                    continue
                for r in range(runs):
                    su[i, r] += mij * z[j, r]
        for i in range(ns):
            for r in range(runs):
                z[i, r] = su[i, r]
        j = k - n0
        fdk = fd[k]
        with_remnant = k < n_rem
        u = su[ns]
        if dv != 0.0:
            for r in range(runs):
                u[r] += dv * ((1 - av) * z[ns + 2, r] + av * z[ns + 1, r])
        if dm != 0.0:
            for r in range(runs):
                u[r] -= dm * ((1 - am) * z[ns + 5, r] + am * z[ns + 4, r])
        for r in range(runs):
            # the action u / max_control, clipped to the Box and scaled back by the env
            a = (u[r] + remnant[k, r]) / mc if with_remnant else u[r] / mc
            if not np.isfinite(a):
                finite = False
            a = min(max(a, -1.0), 1.0)
            u[r] = a * mc
        if j >= 0:
            for r in range(runs):
                out[0, j, r] = ftk - x[r]
                out[1, j, r] = u[r]
                out[2, j, r] = x[r]
        for r in range(runs):
            w = u[r] + fdk
            xr, pr = x[r], p[r]
            x[r] = xr + dt * pr + b_x * w
            p[r] = pr + b_p * w
            felt[r] = p[r] * gain
        pos = (pos + 1) % L
    return finite
