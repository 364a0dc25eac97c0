"""``mlid train`` and ``mlid simulate --agent`` through their CLI functions."""

from __future__ import annotations

import argparse

import pytest

from agents.rl.agent import load_agent
from identification import Episode
from mlid.cli.train import add_train_arguments, run_simulate_agent, run_train


@pytest.mark.slow  # RL training or flights / long simulations: make test-slow
def test_cli_pieces(tmp_path) -> None:
    parser = argparse.ArgumentParser()
    add_train_arguments(parser)
    out = tmp_path / "cli.zip"
    argv = ["--timesteps", "512", "--n-envs", "2", "--delay", "0.1", "--out", str(out)]
    args = parser.parse_args([*argv, "--quiet"])
    assert run_train(args) == 0
    trained = load_agent(out).settings
    assert trained.limitations.observation_delay == 0.1 and trained.limitations.omega_nm is None
    assert trained.training["n_envs"] == 2 and trained.training["timesteps"] >= 512
    ep_path = tmp_path / "one.csv"
    sim = argparse.Namespace(agent="pretrained", runs=1, seed=0, out=str(ep_path), quiet=True)
    assert run_simulate_agent(sim) == 0
    one = Episode.load(ep_path)
    assert one.n_samples == 8192 and one.dt == 0.01  # csv: signals only, no metadata
    sim.runs = 2
    with pytest.raises(ValueError, match=r"a \.csv file holds one run"):
        run_simulate_agent(sim)
