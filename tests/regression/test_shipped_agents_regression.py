"""Regression guards of the shipped RL agents (``agents/data``): what they did when trained.

Not validation: an agent is what its training made it, so these tests only say that a change
(to the env, the limitation chain, the agent file, the identification) moved a figure it used
to have. Each agent's zip stores the figures its training script printed
(``settings.training["evaluation"]``, written by ``mlid.shipped.pretrained`` and
``mlid.shipped.humanlike``); the other bounds are those ``tests/test_rl.py`` and
``tests/test_rl_humanlike.py`` carried at commit 2278a12.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from agents.rl.agent import Agent, load_agent
from agents.rl.pilot import rms_error, simulate_agent
from agents.simulation import record, simulate_pilot_model
from identification.recipe import IdentificationSettings
from mlid.compare import PilotIdentification, compare_pilots

pytestmark = pytest.mark.slow  # flies both shipped agents: make test-slow

#: Band of the input frequencies [rad/s] (Table 2).
BAND = (0.38, 16.3)


@pytest.fixture(scope="module")
def pilot_rms() -> float:
    """The pilot model's RMS error, 20 runs, r = 0.1, seed 0 [rad] (0.0705)."""
    return rms_error(simulate_pilot_model(20, remnant_ratio=0.1, seed=0))


@pytest.fixture(scope="module")
def humanlike() -> Agent:
    return load_agent("humanlike")


#: The recipe the shipped agents' stored figures were computed with (``compare_pilots``
#: before it took a recipe: 10 Hz, scipy's anti-aliasing filter, ARX (8, 8, 8, 3, 2), FC
#: with the paper's reading of Eqs. 5, 7).
AT_TRAINING = IdentificationSettings.paper().replace(
    name="at-training", arx_orders=(8, 8, 8, 3, 2), fc_magnitude_variance="paper"
)


@pytest.fixture(scope="module")
def identified(humanlike: Agent) -> tuple[float, PilotIdentification, PilotIdentification]:
    """RMS e, the default recipe's comparison and the at-training recipe's (20 runs, seed 0)."""
    runs = simulate_agent(humanlike, runs=20, seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cmp = compare_pilots([runs], ["agent"])
        old = compare_pilots([runs], ["agent"], recipe=AT_TRAINING)
    return rms_error(runs), cmp["agent"], old["agent"]


def test_pretrained_agent_tracks_as_when_trained(pilot_rms: float) -> None:
    agent = load_agent("pretrained")
    ev = agent.settings.training["evaluation"]
    ep = simulate_agent(agent, 1, seed=0)
    zero = record(agent.settings.task(), lambda o: np.zeros((o.shape[0], 1)), 1)
    # Stored when trained (rounded to 6 decimals): 0.000195 rad; u = 0: 16.6809 rad.
    assert rms_error(ep) == pytest.approx(ev["rms_error_rad"], abs=1e-6)
    assert rms_error(zero) == pytest.approx(ev["u_zero_rms_error_rad"], abs=1e-4)
    # Bounds of commit 2278a12: at most 1.2 times the pilot model's error, and below 1e-3
    # of the error with u = 0.
    assert rms_error(ep) <= 1.2 * pilot_rms
    assert rms_error(ep) < 1e-3 * rms_error(zero)


def test_humanlike_settings(humanlike: Agent) -> None:
    s = humanlike.settings
    assert s.algo == "ppo" and s.motion_cues
    assert s.limitations.observation_delay == 0.15 and s.limitations.omega_nm == 12.0
    assert s.limitations.motor_noise == 0.05 and s.limitations.motor_noise_kind == "remnant"
    assert s.control_weight == 0.13
    assert s.training["seed"] == 2


def test_humanlike_tracks_like_a_pilot(humanlike: Agent, identified, pilot_rms: float) -> None:
    rms_e, _, _ = identified
    ev = humanlike.settings.training["evaluation"]
    # Stored when trained (20 runs, seed 0, 5 decimals): 0.0615 rad; the pilot model 0.07048.
    assert rms_e == pytest.approx(ev["rms_error_rad (20 runs, seed 0)"], abs=1e-4)
    assert pilot_rms == pytest.approx(ev["pilot_model_rms_error_rad (r=0.1, 20 runs)"], abs=1e-5)
    assert rms_e <= 1.2 * pilot_rms  # the bound of commit 2278a12


def test_humanlike_crossover_inside_band(humanlike: Agent, identified) -> None:
    _, p, at_training = identified
    ev = humanlike.settings.training["evaluation"]
    # Stored when trained: ARX 2.576 rad/s, 20.35 deg, with the recipe of that time (which
    # gives them again here, to rounding).
    arx = at_training.crossovers["arx"]["Hpe"]
    assert arx.omega_c == pytest.approx(ev["Hpe_crossover_arx_rad_s"], rel=1e-3)
    assert arx.phase_margin_deg == pytest.approx(ev["Hpe_phase_margin_arx_deg"], abs=0.05)
    # The default recipe (10 Hz by the rate rule, FPE structure, stable only), 20 runs,
    # seeds 0-3: ARX 2.57-2.68 rad/s, 16.8-22.8 deg; fit 2.43-2.51 rad/s, 15.8-19.5 deg;
    # FC 2.35-2.78 rad/s, 16.2-23.1 deg (the pilot model 2.07 rad/s, 36.6 deg). The bounds
    # are commit 2278a12's, which every seed meets with either recipe.
    for src in ("arx", "fit", "fc"):
        c = p.crossovers[src]["Hpe"]
        assert 1.5 <= c.omega_c <= 4.0, (src, c)
        assert BAND[0] < c.omega_c < BAND[1]
        assert c.phase_margin_deg > 10.0, (src, c)
    assert not p.extrapolated["arx"]["Hpe"]
    assert not p.extrapolated["fit"]["Hpe"]


def test_humanlike_motion_cues_and_agreement(identified) -> None:
    _, p, at_training = identified
    # The default recipe, 20 runs, seeds 0-3: FC and ARX agree at 96-100 % of the 24 input
    # frequencies for Hpe and for Hpx (seed 0: 23/24 each); with the at-training recipe 58 %
    # (Hpe) and 92 % (Hpx) at seed 0 (seeds 1-3: 67-79 %, 83-88 %). Two unbiased estimates
    # with correct Gaussian std agree within 2 combined std at about 95 % of the frequencies:
    # 18 of 24 (75 %) or fewer would happen with probability below 1e-3 (binomial, p = 0.95).
    assert p.hpx_nonzero and at_training.hpx_nonzero
    assert p.agreement["Hpe"] >= 0.75
    assert p.agreement["Hpx"] >= 0.75
    # At training time's figures, with its recipe (the bounds of commit 2278a12).
    assert at_training.agreement["Hpe"] >= 0.5
    assert at_training.agreement["Hpx"] >= 0.75
    assert np.isfinite(p.crossovers["arx"]["Hpx"].omega_c)
