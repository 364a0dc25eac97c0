"""Fixtures of the RL tests: the shipped agent and a small untrained one with every limitation."""

from __future__ import annotations

from pathlib import Path

import pytest

from agents.rl.agent import Agent, load_agent
from agents.rl.limitations import Limitations
from agents.rl.training import train_agent


@pytest.fixture(scope="session")
def all_on() -> Limitations:
    """Every limitation on: the hardest case for consistency checks."""
    return Limitations(observation_delay=0.05, omega_nm=12.0, zeta_nm=0.3, motor_noise=0.03)


@pytest.fixture(scope="session")
def pretrained() -> Agent:
    return load_agent("pretrained")


@pytest.fixture(scope="session")
def small_agent(tmp_path_factory, all_on: Limitations) -> tuple[Agent, Path]:
    """An untrained agent with every limitation and a history, saved to a zip."""
    path = tmp_path_factory.mktemp("agent") / "small.zip"
    result = train_agent(
        timesteps=0,
        seed=3,
        motion_cues=True,
        history_length=3,
        history_stride=2,
        limitations=all_on,
        n_envs=2,
        out=path,
    )
    return result.agent, path
