"""The human-like PPO agent ``agents/data/humanlike_ppo.zip`` (``mlid.shipped.humanlike``).

Trained with an observation delay, the neuromuscular low pass of Table 1, Eq. 21 motor noise and
a control-effort penalty, its identification is meaningful: ``Hpe Hc`` crosses over inside the
forcing band with a positive phase margin, unlike the shipped agent's (``test_compare.py``).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from agents.rl.agent import Agent, load_agent, rms_error, simulate_agent
from mlid.compare import PilotIdentification, compare_pilots

PATH = Path(__file__).resolve().parents[2] / "agents" / "data" / "humanlike_ppo.zip"
#: The pilot model's RMS error (20 runs, r = 0.1, seed 0) [rad].
PILOT_RMS_E = 0.0705
#: Band of the input frequencies [rad/s].
BAND = (0.38, 16.3)


@pytest.fixture(scope="module")
def agent() -> Agent:
    return load_agent(PATH)


@pytest.fixture(scope="module")
def identified(agent: Agent) -> tuple[float, PilotIdentification]:
    runs = simulate_agent(agent, runs=20, seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cmp = compare_pilots([runs], ["agent"])
    return rms_error(runs), cmp["agent"]


def test_settings(agent: Agent) -> None:
    s = agent.settings
    assert s.algo == "ppo" and s.motion_cues
    assert s.limitations.observation_delay > 0 and s.limitations.omega_nm == 12.0
    assert s.limitations.motor_noise > 0 and s.limitations.motor_noise_kind == "remnant"
    assert s.control_weight > 0
    assert PATH.stat().st_size < 2 * 1024 * 1024


def test_tracks_like_a_pilot(identified: tuple[float, PilotIdentification]) -> None:
    rms_e, _ = identified
    # Measured: 0.0615 rad (20 runs, seed 0; 0.0624-0.0644 with seeds 1-3), 0.87 times the pilot
    # model's 0.0705 rad (20 runs, r = 0.1); u = 0 gives 16.7 rad.
    assert rms_e <= 1.2 * PILOT_RMS_E


def test_crossover_inside_band(identified: tuple[float, PilotIdentification]) -> None:
    _, p = identified
    # Measured (20 runs, seed 0): ARX 2.58 rad/s, 20.3 deg; fitted model 2.21 rad/s, 24.4 deg;
    # FC 2.78 rad/s, 23.1 deg. Seeds 1-3: 2.21-2.76 rad/s, 14.5-23.9 deg (pilot model 2.07
    # rad/s, 36.6 deg). Not extrapolated.
    for src in ("arx", "fit", "fc"):
        c = p.crossovers[src]["Hpe"]
        assert 1.5 <= c.omega_c <= 4.0, (src, c)
        assert BAND[0] < c.omega_c < BAND[1]
        assert c.phase_margin_deg > 10.0, (src, c)
    assert not p.extrapolated["arx"]["Hpe"]
    assert not p.extrapolated["fit"]["Hpe"]


def test_motion_cues_and_agreement(identified: tuple[float, PilotIdentification]) -> None:
    _, p = identified
    # Measured (20 runs, seed 0): Hpx non-zero; FC/ARX agree at 58 % (Hpe) and 92 % (Hpx) of
    # the input frequencies (seeds 1-3: 67-79 %, 83-88 %; with 10 runs, wider bands, 79-92 %);
    # the pilot model 92 % / 88 %. Hpx Hc crosses at 0.45-0.49 rad/s (ARX; pilot model 1.02).
    assert p.hpx_nonzero
    assert p.agreement["Hpe"] >= 0.5
    assert p.agreement["Hpx"] >= 0.75
    assert np.isfinite(p.crossovers["arx"]["Hpx"].omega_c)
