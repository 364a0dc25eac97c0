"""Agent settings: validation, the JSON form, the fixed normalisation and the reward shaping."""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from agents.rl.limitations import Limitations
from agents.rl.settings import (
    OBS_SCALES,
    AgentFormatError,
    AgentSettings,
    ObservationLayoutError,
    algorithm_class,
)
from mlid_env.task import TrackingTask


def test_json_round_trip_and_layout(all_on: Limitations) -> None:
    s = AgentSettings(motion_cues=True, history_length=3, history_stride=2, limitations=all_on)
    again = AgentSettings.from_dict(json.loads(json.dumps(s.to_dict())))
    assert again == s
    assert again.obs_names == (
        "e", "e_rate", "roll_rate", "roll_acceleration", "e[k-2]", "e[k-4]", "e[k-6]"
    )  # fmt: skip
    assert s.obs_scale == (0.05, 0.2, 0.2, 1.0, 0.05, 0.05, 0.05)
    assert s.to_dict()["format"] == "mlid-agent" and s.to_dict()["format_version"] == 1


def test_normalisation_is_the_fixed_scale_then_the_clip() -> None:
    s = AgentSettings()  # observes e and e_rate
    obs = np.array([[0.05, -0.4], [10.0, 0.0]])
    # 0.05 rad / 0.05 rad = 1; -0.4 rad/s / 0.2 rad/s = -2; 10 rad / 0.05 rad = 200 -> clip 20.
    assert_allclose(s.normalize(obs), [[1.0, -2.0], [s.obs_clip, 0.0]], rtol=1e-7)
    assert s.normalize(obs).dtype == np.float32
    assert OBS_SCALES["e"] == 0.05


def test_reward_shaping_known_values() -> None:
    s = AgentSettings()
    e = np.array([1e-3, 0.05, 5.0])  # [rad]
    shaped = s.shape_reward(-(e**2))
    # -log(1 + 400 e^2): ~ -400 e^2 for small e (relative difference 200 e^2 = 2e-4 at
    # 1e-3 rad), -log 2 at 0.05 rad, -log 10001 = -9.21 at 5 rad (float32: 1e-6).
    assert shaped[0] == pytest.approx(-400 * 1e-6, rel=3e-4)
    assert_allclose(shaped[1:], [-np.log(2.0), -np.log(10001.0)], rtol=1e-6)
    quadratic = AgentSettings(reward_shape="quadratic", reward_clip=50.0)
    assert_allclose(quadratic.shape_reward(-(e**2)), [-4e-4, -1.0, -50.0], rtol=1e-6)


def test_check_task_compares_layout_authority_and_sample_time() -> None:
    s = AgentSettings()
    s.check_task(s.task())
    s.check_task(s.task(run_in=0.0, random_phases=True))  # forcing and lengths may differ
    with pytest.raises(ObservationLayoutError, match=r"expects the observation layout"):
        s.check_task(TrackingTask(error_rate=False, max_control=1.0))
    with pytest.raises(ObservationLayoutError, match=r"max_control = 1\.0; the environment has"):
        s.check_task(TrackingTask(error_rate=True, max_control=2.0))
    with pytest.raises(ObservationLayoutError, match=r"dt = 0\.01; the environment has dt"):
        s.check_task(TrackingTask(error_rate=True, max_control=1.0, dt=0.02))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"algo": "dqn"}, "unknown algorithm 'dqn'; expected one of 'ppo', 'sac'"),
        ({"history_length": -1}, "history_length must be an integer >= 0"),
        ({"history_stride": 0}, "history_stride must be an integer >= 1"),
        ({"reward_scale": 0.0}, "reward_scale must be a positive number"),
        ({"reward_shape": "cubic"}, "reward_shape must be one of"),
        ({"divergence_reset": -1.0}, r"divergence_reset must be a positive number \[rad\]"),
        ({"obs_scale": (1.0,)}, r"obs_scale must hold 2 positive numbers"),
    ],
)
def test_bad_settings_are_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        AgentSettings(**kwargs)


def test_bad_dicts_are_refused() -> None:
    good = AgentSettings().to_dict()
    with pytest.raises(AgentFormatError, match="have format 'other'; expected 'mlid-agent'"):
        AgentSettings.from_dict({**good, "format": "other"})
    with pytest.raises(AgentFormatError, match="reads version 1"):
        AgentSettings.from_dict({**good, "format_version": 2})
    with pytest.raises(AgentFormatError, match=r"unknown key\(s\) \['colour'\]"):
        AgentSettings.from_dict({**good, "colour": "red"})
    with pytest.raises(AgentFormatError, match="must be a JSON object"):
        AgentSettings.from_dict([1, 2])


def test_algorithm_class() -> None:
    assert algorithm_class("PPO").__name__ == "PPO" and algorithm_class("sac").__name__ == "SAC"
    with pytest.raises(ValueError, match="unknown algorithm"):
        algorithm_class(3)
