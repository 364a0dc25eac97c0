"""The single roll-tracking environment: API conformance, episodes, rewards, bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from numpy.testing import assert_allclose, assert_array_equal

import mlid_env
from identification.multisine import Multisine
from mlid_env import ENV_ID, PAPER_TARGET, RollTrackingEnv, RollTrackingVectorEnv
from mlid_env.forcing import shaped_multisine


@pytest.mark.filterwarnings("ignore:.*Box observation space.*infinity")
@pytest.mark.parametrize("kwargs", [{}, {"motion_cues": True, "error_rate": True}])
def test_gymnasium_and_sb3_checkers(kwargs: dict) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(RollTrackingEnv(render_mode="rgb_array", **kwargs), skip_render_check=False)
    sb3_check_env(RollTrackingEnv(**kwargs), warn=False)


def test_registered_make() -> None:
    env = gym.make(ENV_ID, motion_cues=True)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3,)
    assert isinstance(env.unwrapped, RollTrackingEnv)


def test_episode_length_and_info() -> None:
    env = RollTrackingEnv()
    env.reset(seed=0)
    steps, truncated, info = 0, False, {}
    while not truncated:
        _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        assert not terminated
        steps += 1
    assert steps == 9000  # 8.08 s run-in + 81.92 s window at 100 Hz
    assert info["in_measurement"] and set(info) >= {"t", "ft", "fd", "e", "x", "u"}
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1))


def test_reward_is_minus_squared_error_plus_control_weight() -> None:
    env = RollTrackingEnv(control_weight=0.5)
    env.reset()
    obs, reward, *_, info = env.step(np.array([0.1]))
    assert_allclose(reward, -(obs[0] ** 2 + 0.5 * info["u"] ** 2), rtol=1e-15)


def test_actions_outside_box_are_clipped() -> None:
    env = RollTrackingEnv(max_control=1.5)
    env.reset()
    *_, info = env.step(np.array([7.0]))
    assert info["u"] == 1.5
    venv = RollTrackingVectorEnv(2, max_control=1.5)
    venv.reset()
    *_, info = venv.step(np.array([[-7.0], [0.5]]))
    assert_array_equal(info["u"], [-1.5, 0.75])


def test_seeded_runs_repeat_bit_for_bit_and_seeds_differ() -> None:
    def run(seed: int) -> np.ndarray:
        env = RollTrackingEnv(random_phases=True)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(200):
            obs, *_ = env.step(np.array([0.01]))
            out.append(obs)
        return np.array(out)

    assert_array_equal(run(5), run(5))
    assert not np.array_equal(run(5), run(6))


def test_render_frame_shows_error() -> None:
    env = RollTrackingEnv(render_mode="rgb_array")
    env.reset()
    frame = env.render()
    assert frame.shape == (200, 200, 3) and frame.dtype == np.uint8
    env.step(np.array([1.0]))
    for _ in range(100):
        env.step(np.array([1.0]))
    assert not np.array_equal(env.render(), frame)  # the horizon rolled with the error
    assert RollTrackingEnv().render() is None


def test_reset_options_change_the_run() -> None:
    env = RollTrackingEnv()
    ft = shaped_multisine([3, 7], gain=1e-3, period=40.96)
    fd = shaped_multisine([4, 9], gain=1e-3, period=40.96, inverse_plant=True)
    env.reset(options={"target": ft, "disturbance": fd, "run_in": 1.0, "measurement_time": 81.92})
    steps = 0
    truncated = False
    while not truncated:
        *_, truncated, _ = env.step(np.zeros(1))
        steps += 1
    assert steps == 100 + 8192
    env.reset()  # options do not stick
    assert env._episode_task.target == PAPER_TARGET


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    ("action", "error", "match"),
    [
        (np.array([np.nan]), ValueError, "finite"),
        (np.array([np.inf]), ValueError, "finite"),
        (np.array([0.1, 0.2]), ValueError, "shape"),
        ("up", TypeError, "numeric"),
    ],
)
def test_bad_actions(action, error, match) -> None:
    env = RollTrackingEnv()
    env.reset()
    with pytest.raises(error, match=match):
        env.step(action)
    venv = RollTrackingVectorEnv(1)
    venv.reset()
    with pytest.raises(error, match=match):
        venv.step(action if np.ndim(action) == 0 or np.size(action) != 1 else action[None])


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"run_in": "8"}, TypeError, "run_in.*int or float"),
        ({"target": [1, 2]}, TypeError, "target.*Multisine"),
        ({"random_phases": 1}, TypeError, "random_phases.*bool"),
        ({"measurement_time": -81.92}, ValueError, "measurement_time must be > 0"),
        ({"measurement_time": 50.0}, ValueError, "whole number of forcing periods"),
        ({"run_in": -1.0}, ValueError, "run_in must be >= 0"),
        ({"run_in": 0.005}, ValueError, "whole number of samples"),
        ({"speed": 2}, ValueError, "unknown reset option"),
        ("fast", TypeError, "options must be a dict"),
    ],
)
def test_bad_reset_options(options, error, match) -> None:
    env = RollTrackingEnv()
    with pytest.raises(error, match=match):
        env.reset(options=options)


def test_bad_constructor_arguments() -> None:
    with pytest.raises(TypeError, match="unknown argument"):
        RollTrackingEnv(gravity=9.81)
    with pytest.raises(ValueError, match="share the frequency indices"):
        RollTrackingEnv(
            target=PAPER_TARGET, disturbance=Multisine([6, 8], [0.1, 0.1], period=81.92)
        )
    with pytest.raises(ValueError, match="Nyquist"):
        RollTrackingEnv(dt=0.2)
    with pytest.raises(ValueError, match="render_mode"):
        RollTrackingEnv(render_mode="ansi")
    with pytest.raises(ValueError, match="num_envs"):
        RollTrackingVectorEnv(0)
    with pytest.raises(ValueError, match="positive integers"):
        Multisine([1.5], [0.1])


def test_package_exports() -> None:
    assert mlid_env.ENV_ID == "mlid/RollTracking-v0"
