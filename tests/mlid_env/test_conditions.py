"""The conditions of an experiment in the task: scale factors, motion gain, washout, plants.

Known answers: the DFT of the flown forcing functions against the definitions' amplitudes,
a motion gain of 0.5 (exact in binary, so the cues must be halved bit for bit), the washout
against scipy's simulation of ``W(s)`` on the (piecewise-linear) roll rate, the other plants
against scipy's simulation of ``Hc`` with the held input; the single and the vector env
bit for bit; every bad setting refused with its message.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose, assert_array_equal

from identification.errors import InputError
from mlid_env import PAPER_DISTURBANCE, PAPER_TARGET, RollTrackingEnv, RollTrackingVectorEnv
from mlid_env.motion import Washout
from mlid_env.plant import (
    DiscreteDoubleIntegrator,
    DoubleIntegrator,
    Integrator,
    IntegratorLag,
    plant_from_dict,
)
from mlid_env.task import TrackingTask

QUIET = {"target": PAPER_TARGET.scaled(0.0), "disturbance": PAPER_DISTURBANCE.scaled(0.0)}


def _fly(task: TrackingTask, actions: np.ndarray) -> tuple[np.ndarray, list[dict]]:
    env = RollTrackingEnv(task=task)
    env.reset()
    out = [env.step(np.array([a])) for a in actions]
    return np.array([o[0] for o in out]), [o[4] for o in out]


def test_forcing_spectra_carry_the_scale_factors_exactly() -> None:
    # The flown ft and fd over the window (one period, 8192 samples): at every input bin
    # the DFT magnitude is N A / 2 with A the definition's amplitude times the factor. The
    # DFT of an exactly periodic multisine is exact up to rounding: 1e-12 of the line.
    task = TrackingTask(target_scale=0.5, disturbance_scale=0.25, run_in=0.0)
    env = RollTrackingVectorEnv(1, task=task)
    env.reset()
    ft, fd = [], []
    for _ in range(task.measurement_steps):
        _, _, _, _, info = env.step(np.zeros((1, 1)))
        ft.append(info["ft"][0])
        fd.append(info["fd"][0])
    n = task.measurement_steps
    for sig, ms, scale in ((ft, PAPER_TARGET, 0.5), (fd, PAPER_DISTURBANCE, 0.25)):
        line = np.abs(np.fft.rfft(sig)[ms.k]) * 2 / n
        assert_allclose(line, scale * ms.amplitude, rtol=1e-12)
    assert_array_equal(task.target_forcing.amplitude, 0.5 * PAPER_TARGET.amplitude)
    assert_array_equal(task.disturbance_forcing.amplitude, 0.25 * PAPER_DISTURBANCE.amplitude)
    assert TrackingTask().target_forcing is PAPER_TARGET  # the default flies the definition


def test_half_motion_halves_the_cues_bit_for_bit() -> None:
    # Multiplying by 0.5 is exact in binary floating point, and the motion gain acts on the
    # cues only: the aircraft (e, x) flies the same, the cues are exactly halved.
    a = np.random.default_rng(0).uniform(-0.2, 0.2, 400)
    full, i_full = _fly(TrackingTask(motion_cues=True), a)
    half, i_half = _fly(TrackingTask(motion_cues=True, motion_gain=0.5), a)
    none, _ = _fly(TrackingTask(motion_cues=True, motion_gain=0.0), a)
    assert_array_equal(half[:, 0], full[:, 0])
    assert_array_equal(half[:, 1:], 0.5 * full[:, 1:])
    assert_array_equal(none[:, 1:], 0.0)
    assert [i["x"] for i in i_half] == [i["x"] for i in i_full]


@pytest.mark.parametrize("order", [1, 2])
def test_washout_is_scipys_high_pass_of_the_roll_rate(order: int) -> None:
    # Hc = Kc / s^2 with a held input has a piecewise-linear roll rate, so scipy's lsim with
    # linear interpolation of the full-motion rate samples is the exact continuous response
    # of W(s) = 0.5 K_w s^n / (...) to it; the env's joined ZOH system must equal it up to
    # rounding and lsim's own expm (1e-9 of the largest felt rate).
    wo = Washout(order=order, break_omega=0.8, gain=0.9)
    a = np.random.default_rng(1).uniform(-0.2, 0.2, 600)
    full, _ = _fly(TrackingTask(motion_cues=True, **QUIET), a)
    felt, _ = _fly(TrackingTask(motion_cues=True, motion_gain=0.5, washout=wo, **QUIET), a)
    dt = 0.01
    t = dt * np.arange(601)
    p = np.r_[0.0, full[:, 1]]
    wb = 0.8
    den = [1.0, wb] if order == 1 else [1.0, 2 * 0.7 * wb, wb**2]
    num = 0.5 * 0.9 * np.array([1.0, 0.0] if order == 1 else [1.0, 0.0, 0.0])
    _, y, _ = scipy.signal.lsim((num, den), p, t, interp=True)
    assert_allclose(felt[:, 1], y[1:], rtol=0, atol=1e-9 * np.abs(y).max())
    # The felt acceleration is the mean over each sample: the difference of felt rates.
    assert_allclose(felt[:, 2], np.diff(np.r_[0.0, felt[:, 1]]) / dt, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "plant, num, den",
    [(Integrator(1.5), [1.5], [1.0, 0.0]), (IntegratorLag(4.0, 2.0), [4.0], [1.0, 2.0, 0.0])],
)
def test_other_plants_fly_the_continuous_plant_with_held_input(plant, num, den) -> None:
    # scipy's lsim of Hc with the piecewise-constant input on a 10x finer grid: the ZOH is
    # exact for a held input, so only rounding accumulates (1e-10 of the largest angle).
    task = TrackingTask(motion_cues=True, plant=plant, **QUIET)
    a = np.random.default_rng(2).uniform(-0.3, 0.3, 600)
    obs, _ = _fly(task, a)
    fine = 10
    t = np.arange(600 * fine + 1) * task.dt / fine
    w = np.r_[np.repeat(a * task.max_control, fine), 0.0]
    _, x, _ = scipy.signal.lsim((num, den), w, t, interp=False)
    x_ref = x[fine::fine]
    assert_allclose(-obs[:, 0], x_ref, rtol=0, atol=1e-10 * np.abs(x_ref).max())
    assert_allclose(plant.frf([2.0]), num[0] / np.polyval(den, 2j), rtol=1e-15)
    if isinstance(plant, Integrator):
        # The rate held over the sample just ended, Kc w_{k-1}.
        assert_allclose(obs[:, 1], 1.5 * a * task.max_control, rtol=1e-15)


def test_vector_env_matches_single_env_bit_for_bit_under_conditions() -> None:
    task = TrackingTask(
        motion_cues=True,
        error_rate=True,
        target_scale=0.5,
        motion_gain=0.5,
        washout=Washout(order=2, break_omega=0.5),
        plant=IntegratorLag(4.0, 1.5),
    )
    actions = np.random.default_rng(3).uniform(-0.2, 0.2, size=(500, 2, 1))
    single, vector = RollTrackingEnv(task=task), RollTrackingVectorEnv(2, task=task)
    single.reset()
    vector.reset()
    for a in actions:
        o_s, r_s, *_, i_s = single.step(a[1])
        o_v, r_v, *_, i_v = vector.step(a)
        assert_array_equal(o_v[1], o_s)
        assert r_v[1] == r_s and i_v["x"][1] == i_s["x"]


def test_task_records_every_condition() -> None:
    task = TrackingTask(
        disturbance_scale=0.5,
        motion_gain=0.5,
        washout=Washout(order=1, break_omega=0.3),
        plant=Integrator(2.0),
    )
    d = json.loads(json.dumps(task.to_dict()))  # JSON-ready
    assert d["plant"] == {"kind": "integrator", "Kc": 2.0} and d["Kc"] == 2.0
    assert d["washout"]["break_omega"] == 0.3 and d["motion_gain"] == 0.5
    assert TrackingTask.from_dict(d) == task
    assert plant_from_dict(IntegratorLag(3.0, 2.0).to_dict()) == IntegratorLag(3.0, 2.0)
    # The default: Kc / s^2 with Kc = 4, stepped by the closed-form stepper.
    assert TrackingTask().plant == DoubleIntegrator(4.0)
    assert isinstance(TrackingTask().discrete_plant(), DiscreteDoubleIntegrator)
    assert TrackingTask(Kc=2.5).plant == DoubleIntegrator(2.5)
    assert TrackingTask(plant=IntegratorLag(2.0, 1.0)).Kc == 2.0
    assert_allclose(task.motion_frf([0.3]), 0.5 * 0.3j / (0.3j + 0.3), rtol=1e-15)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"target_scale": -0.5}, "target_scale must be >= 0"),
        ({"disturbance_scale": float("nan")}, "disturbance_scale must be finite"),
        ({"motion_gain": -1.0}, "motion_gain must be >= 0"),
        ({"washout": "high-pass"}, "washout must be a mlid_env.motion.Washout"),
        ({"plant": "K/s"}, "plant must be a mlid_env.plant"),
        ({"Kc": 2.0, "plant": Integrator(1.0)}, "Kc=2 disagrees with the plant's gain"),
    ],
)
def test_bad_conditions_are_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(InputError, match=match):
        TrackingTask(**kwargs)


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: Washout(order=3, break_omega=1.0), "washout order must be 1 or 2"),
        (lambda: Washout(order=1, break_omega=0.0), "washout break_omega must be finite and > 0"),
        (lambda: Washout(order=2, break_omega=1.0, gain=-1), "washout gain must be finite"),
        (lambda: Washout.from_dict({"order": 1}), "washout must be a dict with 'order'"),
        (lambda: Integrator(0.0), "Kc must be non-zero"),
        (lambda: IntegratorLag(4.0, 0.0), "a must be finite and > 0"),
        (lambda: plant_from_dict({"kind": "triple"}), "plant must be a dict with 'kind'"),
        (lambda: TrackingTask.from_dict({"gain": 1}), r"unknown task setting\(s\) \['gain'\]"),
    ],
)
def test_bad_motion_and_plants_are_refused(build, match: str) -> None:
    with pytest.raises(InputError, match=match):
        build()
