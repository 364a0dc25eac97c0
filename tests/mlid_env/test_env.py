"""The roll-tracking environment: API conformance, exact plant, repeatability, bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from numpy.testing import assert_allclose, assert_array_equal

import mlid_env
from identification.multisine import Multisine
from mlid_env import ENV_ID, PAPER_DISTURBANCE, PAPER_TARGET, RollTrackingEnv, RollTrackingVectorEnv
from mlid_env.forcing import shaped_multisine
from mlid_env.task import TrackingTask


@pytest.mark.filterwarnings("ignore:.*Box observation space.*infinity")
@pytest.mark.parametrize("kwargs", [{}, {"motion_cues": True, "error_rate": True}])
def test_gymnasium_and_sb3_checkers(kwargs: dict) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(RollTrackingEnv(render_mode="rgb_array", **kwargs), skip_render_check=False)
    sb3_check_env(RollTrackingEnv(**kwargs), warn=False)


def test_registered_make_and_make_vec() -> None:
    env = gym.make(ENV_ID, motion_cues=True)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3,)
    venv = gym.make_vec(
        ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", motion_cues=True
    )
    assert isinstance(venv.unwrapped, RollTrackingVectorEnv)
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3, 3)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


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


def test_zoh_plant_is_exact_for_a_held_input() -> None:
    # Constant input w through Kc/s^2 from rest: x(t) = Kc w t^2 / 2 exactly (ZOH is exact).
    task = TrackingTask(
        target=PAPER_TARGET.scaled(0.0), disturbance=PAPER_DISTURBANCE.scaled(0.0), motion_cues=True
    )
    env = RollTrackingEnv(task=task)
    env.reset()
    a = 0.25
    for _ in range(150):
        obs, *_ = env.step(np.array([a]))
    t = 150 * task.dt
    u = a * task.max_control
    # Error is -x; roll rate Kc u t; roll acceleration Kc u. Rounding only (1e-12).
    assert_allclose(obs, [-task.Kc * u * t**2 / 2, task.Kc * u * t, task.Kc * u], rtol=1e-12)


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


def test_vector_env_matches_single_env_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    actions = rng.uniform(-0.2, 0.2, size=(500, 2, 1))
    single = RollTrackingEnv(motion_cues=True, error_rate=True)
    vector = RollTrackingVectorEnv(2, motion_cues=True, error_rate=True)
    single.reset()
    vector.reset()
    for a in actions:
        o_s, r_s, *_ = single.step(a[1])
        o_v, r_v, *_ = vector.step(a)
        assert_array_equal(o_v[1], o_s)
        assert r_v[1] == r_s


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
    v1, v2 = (
        RollTrackingVectorEnv(4, random_phases=True),
        RollTrackingVectorEnv(4, random_phases=True),
    )
    assert_array_equal(v1.reset(seed=9)[0], v2.reset(seed=9)[0])
    a = np.zeros((4, 1))
    assert_array_equal(v1.step(a)[0], v2.step(a)[0])


def test_vector_autoreset_next_step() -> None:
    task = TrackingTask(run_in=0.0, measurement_time=81.92)
    venv = RollTrackingVectorEnv(2, task=task)
    first, _ = venv.reset()
    a = np.zeros((2, 1))
    for _ in range(task.total_steps - 1):
        _, _, _, truncated, _ = venv.step(a)
        assert not truncated.any()
    _, _, _, truncated, _ = venv.step(a)
    assert truncated.all()
    obs, reward, terminated, truncated, info = venv.step(a)  # the autoreset step
    assert_array_equal(obs, first)
    assert_array_equal(reward, 0.0)
    assert not truncated.any() and not terminated.any() and info["autoreset"].all()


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


def test_shaping_filter_reproduces_table_2() -> None:
    # Table 2 amplitudes follow |Hf| (Eq. 22), disturbance also with 1/|Hc|. The printed
    # amplitudes have 2-3 significant digits, so they match the filter shape within 6 %.
    ft = shaped_multisine(PAPER_TARGET.k, gain=1.0)
    fd = shaped_multisine(PAPER_DISTURBANCE.k, gain=1.0, inverse_plant=True)
    for table, shaped in ((PAPER_TARGET, ft), (PAPER_DISTURBANCE, fd)):
        ratio = table.amplitude / shaped.amplitude
        assert_allclose(ratio / ratio.mean(), 1.0, atol=0.06)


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
        RollTrackingEnv(target=PAPER_TARGET, disturbance=Multisine([6, 8], [0.1, 0.1]))
    with pytest.raises(ValueError, match="Nyquist"):
        RollTrackingEnv(dt=0.2)
    with pytest.raises(ValueError, match="render_mode"):
        RollTrackingEnv(render_mode="human")
    with pytest.raises(ValueError, match="num_envs"):
        RollTrackingVectorEnv(0)
    with pytest.raises(ValueError, match="positive integers"):
        Multisine([1.5], [0.1])


def test_package_exports() -> None:
    assert mlid_env.ENV_ID == "mlid/RollTracking-v0"
