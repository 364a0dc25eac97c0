"""Flying an agent: the batched adapter equals the wrapped single env; episodes are ordinary."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from agents.rl.pilot import AgentPilot, rms_error, simulate_agent
from agents.simulation import record
from identification import Episode, fc_identify
from mlid_env.task import TrackingTask


@pytest.mark.slow  # RL training or flights / long simulations: make test-slow
def test_pilot_flies_like_the_single_wrapped_env(small_agent) -> None:
    # Batched adapter (PilotInterface in numpy) and single env in the gymnasium wrappers run
    # the same blocks on the same numbers in their own order: their flights must agree to the
    # last bit, noise included.
    agent, _ = small_agent
    task = agent.settings.task()
    pilot = AgentPilot(agent, 1, task=task, seed=7)
    batched = record(task, pilot, 1, reset=pilot.reset)
    env = agent.make_env(seed=7)
    obs, _ = env.reset()
    e, n = [], []
    for _ in range(task.total_steps):
        obs, _, _, truncated, info = env.step(agent.predict(obs[None])[0])
        e.append(info["e"])
        n.append(info["n"])
    assert truncated
    window = slice(task.run_in_steps, None)
    assert_array_equal(batched.e[0], np.array(e)[window])
    assert_array_equal(pilot.noise[:, 0], n)


@pytest.mark.slow  # RL training or flights / long simulations: make test-slow
def test_episode_file_is_an_ordinary_episode(pretrained, tmp_path) -> None:
    out = tmp_path / "agent.npz"
    ep = simulate_agent("pretrained", 2, seed=0, out=out)
    assert np.max(np.abs(ep.u)) < pretrained.settings.max_control  # never saturates
    assert_array_equal(ep.n, 0.0)  # remnant-free: no motor noise
    # Deterministic and noise-free: the two runs are the same flight. The float32 network
    # may round the two rows of its batch differently (1e-7 relative per action); the stable
    # loop keeps that at the same order, so 1e-5 of the largest error.
    assert_allclose(ep.e[0], ep.e[1], rtol=0, atol=1e-5 * np.abs(ep.e).max())
    back = Episode.load(out)
    assert back.n_runs == 2 and back.n_samples == 8192 and back.metadata["pilot"] == "rl_agent"
    frf = fc_identify(back, average=True)
    assert np.all(np.isfinite(frf.Hpe)) and np.all(np.isfinite(frf.Hpx))


@pytest.mark.slow  # RL training or flights / long simulations: make test-slow
def test_motor_noise_is_stored_as_the_remnant(small_agent) -> None:
    # The recorded n is the noise the chain added, and it enters u: with two runs of different
    # noise but the same network, u differs exactly where n does.
    agent, _ = small_agent
    ep = simulate_agent(agent, 2, seed=4)
    assert ep.n.shape == ep.u.shape and np.all(np.std(ep.n, axis=1) > 0)
    assert not np.array_equal(ep.n[0], ep.n[1]) and not np.array_equal(ep.u[0], ep.u[1])
    assert ep.metadata["remnant"].startswith("motor noise 0.03")


def test_rms_error_is_over_all_samples() -> None:
    zeros = np.zeros((2, 8))
    e = np.array([[3.0] * 8, [4.0] * 8])
    ep = Episode.from_arrays({"dt": 0.01, "ft": zeros, "fd": zeros, "e": e, "u": zeros, "x": zeros})
    assert_allclose(rms_error(ep), np.sqrt(12.5), rtol=1e-15)


def test_pilot_refuses_another_layout(pretrained) -> None:
    from agents.rl.settings import ObservationLayoutError

    with pytest.raises(ObservationLayoutError, match=r"expects the observation layout .*'e_rate'"):
        AgentPilot(pretrained, 1, task=TrackingTask(error_rate=False, max_control=1.0))
    with pytest.raises(ObservationLayoutError, match=r"max_control = 1\.0; the environment has"):
        simulate_agent(pretrained, task=TrackingTask(motion_cues=True, error_rate=True))
    with pytest.raises(ValueError, match="runs must be a positive integer"):
        simulate_agent(pretrained, 0)
