"""Shared fixtures: simulated episodes of the paper's condition (cached per test session)."""

from __future__ import annotations

import numpy as np
import pytest

from identification import Episode, PilotModelParameters


@pytest.fixture(scope="session")
def true_params() -> PilotModelParameters:
    """Table 1 of the seed paper."""
    return PilotModelParameters()


@pytest.fixture(scope="session")
def noise_free_episode() -> Episode:
    """One noise-free run (r = 0) of the paper's condition in its periodic steady state."""
    from agents.simulation import simulate_pilot_model

    return simulate_pilot_model(1, remnant_ratio=0.0, seed=0)


@pytest.fixture(scope="session")
def paper_runs() -> Episode:
    """300 runs with the paper's remnant (r = 0.1), seed 1, steady state, (300, 8192) each."""
    from agents.simulation import simulate_pilot_model

    return simulate_pilot_model(300, remnant_ratio=0.1, seed=1)


@pytest.fixture(scope="session")
def input_omega() -> dict[str, np.ndarray]:
    """The 12 disturbance and 12 target frequencies of Table 2 [rad/s]."""
    from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET

    return {"fd": PAPER_DISTURBANCE.omega, "ft": PAPER_TARGET.omega}
