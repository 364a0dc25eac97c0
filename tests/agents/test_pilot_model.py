"""The discrete pilot model against its continuous definition (Fig. 5, Table 1)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from agents.pilot_model import PilotModelPilot
from identification import PilotModelParameters
from mlid_env import PAPER_DISTURBANCE, PAPER_TARGET, RollTrackingEnv

OMEGA = np.sort(np.r_[PAPER_TARGET.omega, PAPER_DISTURBANCE.omega])


def test_discrete_frf_is_within_triangle_hold_error() -> None:
    # The FOH (triangle-hold) equivalent scales a sampled sinusoid by sinc^2(w dt/2)
    # ~ 1 - (w dt)^2/12: 0.22 % at 16.3 rad/s. Both paths must show exactly that, no more.
    p = PilotModelParameters()
    pilot = PilotModelPilot(p)
    hpe, hpx = pilot.frf(OMEGA)
    bound = (OMEGA * pilot.dt) ** 2 / 12 * 1.01 + 1e-6
    assert np.all(np.abs(hpe / p.Hpe(OMEGA) - 1) <= bound)
    assert np.all(np.abs(hpx / p.Hpx(OMEGA) - 1) <= bound)


def test_pilot_relation_noise_free(noise_free_episode, true_params) -> None:
    # U = Hpe E - Hpx X at the 24 input frequencies (Eq. 1 with N = 0), continuous Table 1
    # FRFs. Each discrete path is within the triangle hold's (w dt)^2/12 = 0.22 % of its
    # continuous FRF (test above), and the sampled roll rate of the ZOH plant adds a term of
    # that size on the vestibular path; 1 % leaves room for the two adding up where U, a
    # difference of the paths' outputs, is smaller than either.
    ep = noise_free_episode.stacked()
    k = np.round(OMEGA / (2 * np.pi / ep.duration)).astype(int)
    U, E, X = (np.fft.rfft(getattr(ep, s)[0])[k] for s in ("u", "e", "x"))
    predicted = true_params.Hpe(OMEGA) * E - true_params.Hpx(OMEGA) * X
    rel = np.abs(U - predicted) / np.abs(U)
    assert rel.max() < 0.01


def test_closed_loop_against_continuous_and_sampled_data_analysis(
    noise_free_episode, true_params
) -> None:
    """The 100 Hz loop equals its sampled-data prediction to rounding, and the continuous loop
    of Fig. 1 once the plant's zero-order hold is accounted for.

    The zero-order hold of the plant input is, to first order, a half-sample (5 ms) delay:
    ``Hc_d(e^{jwT}) ~ Hc(jw) e^{-jwT/2}``, 4.7 deg of phase at 16.3 rad/s where the closed
    loop is sensitive (the plain continuous loop is 9 % off there). With that delay in the
    continuous ``Hc`` the prediction is within 0.4 % of the simulation: what remains are the
    second-order discretisation errors, ``(w dt)^2 / 12 = 0.22 %`` at 16.3 rad/s each for the
    plant's hold and for the pilot's triangle hold.
    """
    ep = noise_free_episode.stacked()
    dt = ep.dt
    pilot = PilotModelPilot(true_params)
    for ms, name in ((PAPER_TARGET, "ft"), (PAPER_DISTURBANCE, "fd")):
        w = ms.omega
        k = ms.k
        F = np.fft.rfft(getattr(ep, name)[0])[k]
        X = np.fft.rfft(ep.x[0])[k] / F
        z = np.exp(1j * w * dt)
        hc_d = 4 * dt**2 / 2 * (z + 1) / (z - 1) ** 2  # ZOH double integrator
        hpe_d = pilot.visual.frf(w, dt)
        hpx_d = pilot.vestibular.frf(w, dt) * (2 / dt) * (z - 1) / (z + 1)  # p = ZOH-exact rate
        den = 1 + hc_d * (hpe_d + hpx_d)
        x_pred = hc_d * hpe_d / den if name == "ft" else hc_d / den
        assert_allclose(X, x_pred, rtol=1e-9)  # same discrete loop: rounding only
        hc_half = 4 / (1j * w) ** 2 * np.exp(-1j * w * dt / 2)
        L = hc_half * (true_params.Hpe(w) + true_params.Hpx(w))
        half = hc_half * true_params.Hpe(w) / (1 + L) if name == "ft" else hc_half / (1 + L)
        assert np.abs(X / half - 1).max() < 0.004


def test_pilot_flies_single_env_same_as_batched() -> None:
    env = RollTrackingEnv(motion_cues=True)
    obs, _ = env.reset()
    single = PilotModelPilot(obs_names=env.task.obs_names)
    batched = PilotModelPilot(obs_names=env.task.obs_names, num_envs=3)
    for _ in range(400):
        a1 = single(obs)
        a3 = batched(np.repeat(obs[None], 3, axis=0))
        assert a1.shape == (1,) and a3.shape == (3, 1)
        # BLAS may sum in another order for another batch width: rounding only.
        assert_allclose(a3[:, 0], a1[0], rtol=1e-12, atol=1e-15)
        obs, *_ = env.step(a1)


def test_pilot_model_bad_input() -> None:
    with pytest.raises(ValueError, match="motion_cues=True"):
        PilotModelPilot(obs_names=("e",))
    with pytest.raises(ValueError, match="needs the error"):
        PilotModelPilot(obs_names=("roll_rate",))
    with pytest.raises(TypeError, match="PilotModelParameters"):
        PilotModelPilot(params={"Kv": 0.17})
    with pytest.raises(ValueError, match="tau_v must be >= 0"):
        PilotModelParameters(tau_v=-0.1)
    with pytest.raises(TypeError, match="Kv must be a number"):
        PilotModelParameters(Kv="0.17")
    pilot = PilotModelPilot(num_envs=2)
    with pytest.raises(ValueError, match="remnant must have shape"):
        pilot.reset(np.zeros((100, 3)))
    # A visual-only pilot (Km = 0) flies without motion cues.
    PilotModelPilot(PilotModelParameters(Km=0.0), obs_names=("e",))
