"""Training: a short PPO run learns; SAC trains, saves and loads; arguments are checked."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from agents.rl.agent import load_agent
from agents.rl.pilot import simulate_agent
from agents.rl.training import default_hyperparameters, sb3_kwargs, train_agent


@pytest.mark.slow  # RL training or flights / long simulations: make test-slow
def test_training_improves_over_the_untrained_policy() -> None:
    # 16,384 PPO steps (16 updates of 8 envs x 128 steps), seed 0, error and error rate seen.
    # Flown on the paper's forcing functions (deterministic, 90 s from rest) the untrained
    # policy drifts away (its small output bias is integrated twice) and the trained one
    # tracks. Over seeds 0-5 the trained RMS error was always at least 17 times smaller than
    # the untrained one (commit 2278a12, tests/test_rl.py); the bound asks for 5 times.
    kw = {"seed": 0, "n_envs": 8, "hyperparameters": {"n_steps": 128, "batch_size": 256}}
    untrained = train_agent(timesteps=0, **kw).agent
    result = train_agent(timesteps=16_384, torch_threads=1, **kw)
    assert result.timesteps == 16_384
    assert result.agent.settings.training["timesteps"] == 16_384
    assert result.agent.settings.training["hyperparameters"]["n_steps"] == 128
    ret_before = -np.sum(simulate_agent(untrained, 1).e ** 2)
    ret_after = -np.sum(simulate_agent(result.agent, 1).e ** 2)
    assert ret_after > ret_before / 25  # RMS error at least 5 times smaller


@pytest.mark.slow  # RL training or flights / long simulations: make test-slow
def test_sac_trains_saves_and_loads(tmp_path) -> None:
    path = tmp_path / "sac.zip"
    result = train_agent(
        "sac", 200, seed=1, hyperparameters={"learning_starts": 100, "batch_size": 64}, out=path
    )
    assert result.path == path and result.timesteps == 200
    loaded = load_agent(path)
    assert loaded.settings.algo == "sac" and type(loaded.model).__name__ == "SAC"
    obs = np.random.default_rng(0).normal(0, 0.05, (5, 2))
    assert_array_equal(loaded.predict(obs), result.agent.predict(obs))


def test_hyperparameters_merge_policy_kwargs() -> None:
    agent = train_agent(
        timesteps=0, n_envs=1, hyperparameters={"policy_kwargs": {"net_arch": [8]}}
    ).agent
    hyper = agent.settings.training["hyperparameters"]
    assert hyper["policy_kwargs"] == {
        "net_arch": [8],
        "log_std_init": -0.5,
        "activation_fn": "tanh",
    }
    assert hyper["n_steps"] == default_hyperparameters("ppo")["n_steps"]
    assert sb3_kwargs(hyper)["policy_kwargs"]["activation_fn"].__name__ == "Tanh"
    with pytest.raises(ValueError, match="activation_fn must be one of"):
        sb3_kwargs({"policy_kwargs": {"activation_fn": "gelu"}})


@pytest.mark.parametrize(
    ("args", "kwargs", "error", "match"),
    [
        (("dqn", 10), {}, ValueError, "unknown algorithm 'dqn'; expected one of 'ppo', 'sac'"),
        (("ppo", -1), {}, ValueError, "timesteps must be an integer >= 0"),
        (("ppo", 0), {"n_envs": 0}, ValueError, "n_envs must be a positive integer"),
        (("ppo", 0), {"out": "agent.pt"}, ValueError, r"an agent file must end in \.zip"),
        (("ppo", 0), {"out": "/no/such/dir/a.zip"}, FileNotFoundError, "does not exist"),
    ],
)
def test_bad_arguments_are_refused_before_training(args, kwargs, error, match) -> None:
    with pytest.raises(error, match=match):
        train_agent(*args, **kwargs)
