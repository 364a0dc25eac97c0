"""The agent: its zip file (round trip, damaged and foreign files), prediction, env checks."""

from __future__ import annotations

import json
import zipfile

import gymnasium as gym
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from agents.rl.agent import (
    PRETRAINED_PATH,
    SETTINGS_MEMBER,
    SHIPPED_AGENTS,
    Agent,
    AgentFormatError,
    ObservationLayoutError,
    load_agent,
    resolve_agent_path,
)
from agents.rl.limitations import Limitations


def assert_predict_is_sb3s(agent: Agent, obs: np.ndarray) -> None:
    # Agent.predict skips model.predict's per-call checks; the actions must be the same
    # (float32 network: 1e-7).
    sb3, _ = agent.model.predict(agent.settings.normalize(obs), deterministic=True)
    assert_allclose(agent.predict(obs), sb3, rtol=0, atol=1e-7)


def test_file_round_trip(small_agent, all_on: Limitations) -> None:
    agent, path = small_agent
    loaded = load_agent(path)
    assert loaded.settings == agent.settings
    assert loaded.settings.limitations == all_on
    obs = np.random.default_rng(1).normal(0, 0.05, (4, 7))
    assert_array_equal(loaded.predict(obs), agent.predict(obs))
    assert_predict_is_sb3s(loaded, obs)
    with zipfile.ZipFile(path) as zf:
        stored = json.loads(zf.read(SETTINGS_MEMBER))
    assert stored["obs_names"] == list(agent.settings.obs_names)
    assert load_agent(loaded) is loaded


def test_shipped_agents_resolve() -> None:
    assert resolve_agent_path("pretrained") == PRETRAINED_PATH == SHIPPED_AGENTS["pretrained"]
    assert SHIPPED_AGENTS["humanlike"].is_file()
    with pytest.raises(TypeError, match="agent must be a path or one of"):
        resolve_agent_path(3)


def test_wrong_observation_layout_is_refused(pretrained) -> None:
    env = gym.make("mlid/RollTracking-v0", max_control=1.0)  # observes e only
    with pytest.raises(ObservationLayoutError, match=r"layout \('e', 'e_rate', 'roll_rate', "):
        pretrained.check_env(env)
    assert pretrained.check_env(pretrained.make_env()) == pretrained.settings.task()
    with pytest.raises(TypeError, match="expected a roll-tracking env or a TrackingTask"):
        pretrained.check_env(gym.make("CartPole-v1"))


def test_corrupted_or_foreign_files_are_refused(pretrained, tmp_path) -> None:
    truncated = tmp_path / "truncated.zip"
    truncated.write_bytes(PRETRAINED_PATH.read_bytes()[:5000])
    with pytest.raises(AgentFormatError, match="is not a readable agent zip"):
        load_agent(truncated)
    flipped = tmp_path / "flipped.zip"
    with zipfile.ZipFile(PRETRAINED_PATH) as zf:
        info = zf.getinfo("policy.pth")
    data = bytearray(PRETRAINED_PATH.read_bytes())
    data[info.header_offset + 100 + info.compress_size // 2] ^= 0xFF  # inside policy.pth
    flipped.write_bytes(bytes(data))
    with pytest.raises(AgentFormatError, match=r"is corrupted: member 'policy\.pth' fails its CRC"):
        load_agent(flipped)
    plain = tmp_path / "plain_sb3.zip"
    pretrained.model.save(plain)  # an SB3 zip without mlid's settings
    with pytest.raises(AgentFormatError, match=f"lacks {SETTINGS_MEMBER}: not an mlid agent"):
        load_agent(plain)
    with pytest.raises(FileNotFoundError, match="no agent file"):
        load_agent(tmp_path / "missing.zip")
    with pytest.raises(ValueError, match=r"an agent file must end in \.zip"):
        pretrained.save(tmp_path / "agent.pt")


def _with_settings(src, dst, **changes) -> None:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == SETTINGS_MEMBER:
                data = json.dumps({**json.loads(data), **changes}).encode()
            zout.writestr(item, data)


def test_bad_settings_in_a_file_are_refused(tmp_path) -> None:
    bad = tmp_path / "dqn.zip"
    _with_settings(PRETRAINED_PATH, bad, algo="dqn")
    with pytest.raises(ValueError, match="unknown algorithm 'dqn' in the agent settings"):
        load_agent(bad)
    bad = tmp_path / "layout.zip"
    _with_settings(PRETRAINED_PATH, bad, obs_names=["e"])
    with pytest.raises(AgentFormatError, match=r"list the observation layout \('e',\)"):
        load_agent(bad)
    bad = tmp_path / "key.zip"
    _with_settings(PRETRAINED_PATH, bad, colour="red")
    with pytest.raises(AgentFormatError, match=r"unknown key\(s\) \['colour'\]"):
        load_agent(bad)
    bad = tmp_path / "mismatch.zip"
    _with_settings(
        PRETRAINED_PATH, bad, motion_cues=False, obs_names=["e", "e_rate"], obs_scale=None
    )
    with pytest.raises(AgentFormatError, match=r"observations of shape \(4,\); the settings"):
        load_agent(bad)


def test_old_import_path_still_works() -> None:
    # The names that moved to agents.rl.pilot / agents.rl.training are still importable here.
    from agents.rl import agent, pilot, training

    assert agent.simulate_agent is pilot.simulate_agent
    assert agent.train_agent is training.train_agent
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        agent.nothing  # noqa: B018
