"""RL agents as pilots: training, the shipped agent, files, limitations and bad input."""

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
    Agent,
    AgentFormatError,
    AgentPilot,
    AgentSettings,
    ObservationLayoutError,
    RollTrackingVecEnv,
    load_agent,
    rms_error,
    simulate_agent,
    train_agent,
)
from agents.rl.limitations import (
    DelayLine,
    HistoryLine,
    Limitations,
    MotorNoise,
    NeuromuscularLag,
    ObservationDelay,
    PilotInterface,
    SecondOrderLag,
    VectorPilotInterface,
    apply_limitations,
)
from agents.simulation import record, simulate_pilot_model
from identification import Episode, fc_identify
from mlid_env.roll_tracking import RollTrackingEnv
from mlid_env.task import TrackingTask
from mlid_env.vector import RollTrackingVectorEnv

#: Every limitation on, and an error history: the hardest case for consistency checks.
ALL_ON = Limitations(observation_delay=0.05, omega_nm=12.0, zeta_nm=0.3, motor_noise=0.03)


@pytest.fixture(scope="module")
def pretrained() -> Agent:
    return load_agent("pretrained")


@pytest.fixture(scope="module")
def small_agent(tmp_path_factory) -> tuple[Agent, object]:
    """An untrained agent with every limitation and a history, saved to a zip."""
    path = tmp_path_factory.mktemp("agent") / "small.zip"
    result = train_agent(
        timesteps=0,
        seed=3,
        motion_cues=True,
        history_length=3,
        history_stride=2,
        limitations=ALL_ON,
        n_envs=2,
        out=path,
    )
    return result.agent, path


# ------------------------------------------------------------------------ training
def test_training_improves_over_the_untrained_policy() -> None:
    # 16,384 PPO steps (16 updates of 8 envs x 128 steps), seed 0, error and error rate seen.
    # Flown on the paper's forcing functions (deterministic, 90 s from rest) the untrained
    # policy drifts away (RMS e 59 rad: its small output bias is integrated twice) and the
    # trained one tracks (0.009 rad). Over seeds 0-5 the same run gave 0.007-3.4 rad against
    # 3-59 rad untrained, always at least 17 times better, hence the factor 5 below.
    kw = {"seed": 0, "n_envs": 8, "hyperparameters": {"n_steps": 128, "batch_size": 256}}
    untrained = train_agent(timesteps=0, **kw).agent
    result = train_agent(timesteps=16_384, torch_threads=1, **kw)
    assert result.timesteps == 16_384
    # The env's return over the window: sum of -e^2 [rad^2].
    ret_before = -np.sum(simulate_agent(untrained, 1).e ** 2)
    ret_after = -np.sum(simulate_agent(result.agent, 1).e ** 2)
    assert ret_after > ret_before / 25  # RMS error at least 5 times smaller


def test_sac_trains_saves_and_loads(tmp_path) -> None:
    path = tmp_path / "sac.zip"
    result = train_agent(
        "sac", 200, seed=1, hyperparameters={"learning_starts": 100, "batch_size": 64}, out=path
    )
    loaded = load_agent(path)
    assert loaded.settings.algo == "sac" and type(loaded.model).__name__ == "SAC"
    obs = np.random.default_rng(0).normal(0, 0.05, (5, 2))
    assert_array_equal(loaded.predict(obs), result.agent.predict(obs))
    _assert_predict_is_sb3s(loaded, obs)


def _assert_predict_is_sb3s(agent: Agent, obs: np.ndarray) -> None:
    # Agent.predict skips model.predict's per-call checks; the actions must be the same.
    sb3, _ = agent.model.predict(agent.settings.normalize(obs), deterministic=True)
    assert_allclose(agent.predict(obs), sb3, rtol=0, atol=1e-7)


# ----------------------------------------------------------------- shipped agent
def test_pretrained_agent_tracks_and_identifies(pretrained, tmp_path) -> None:
    # Measured when it was trained (agents/train_pretrained.py, 1,000,000 steps): RMS e of
    # 0.0002 rad on the paper's forcing functions against 0.0697 rad for the pilot model
    # with remnant ratio 0.1 (200 runs) and 16.7 rad for u = 0. The agent is noise-free, so
    # the bound is the issue's: at most 1.2 times the pilot model's figure.
    rms_pilot = rms_error(simulate_pilot_model(200, remnant_ratio=0.1, seed=0))
    out = tmp_path / "agent.npz"
    ep = simulate_agent("pretrained", 2, seed=0, out=out)
    zero = record(pretrained.settings.task(), lambda o: np.zeros((o.shape[0], 1)), 1)
    assert rms_error(ep) <= 1.2 * rms_pilot
    assert rms_error(ep) < 1e-3 * rms_error(zero)
    assert np.max(np.abs(ep.u)) < pretrained.settings.max_control  # never saturates
    assert_array_equal(ep.n, 0.0)  # remnant-free: no motor noise
    # The file is an ordinary episode that the identification toolkit reads unchanged.
    back = Episode.load(out)
    assert back.n_runs == 2 and back.n_samples == 8192 and back.metadata["pilot"] == "rl_agent"
    frf = fc_identify(back, average=True)
    assert np.all(np.isfinite(frf.Hpe)) and np.all(np.isfinite(frf.Hpx))


def test_pilot_flies_like_the_single_wrapped_env(small_agent) -> None:
    # Batched adapter (PilotInterface in numpy) and single env in the gymnasium wrappers run
    # the same code on the same numbers: their flights must agree to the last bit.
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
    assert_allclose(pilot.noise[:, 0], n, rtol=0, atol=0)


# ------------------------------------------------------------------ files and settings
def test_settings_round_trip(small_agent) -> None:
    agent, path = small_agent
    d = json.loads(json.dumps(agent.settings.to_dict()))
    again = AgentSettings.from_dict(d)
    assert again == agent.settings
    assert again.obs_names == (
        "e", "e_rate", "roll_rate", "roll_acceleration", "e[k-2]", "e[k-4]", "e[k-6]"
    )  # fmt: skip
    loaded = load_agent(path)
    assert loaded.settings == agent.settings
    assert loaded.settings.limitations == ALL_ON
    obs = np.random.default_rng(1).normal(0, 0.05, (4, 7))
    assert_array_equal(loaded.predict(obs), agent.predict(obs))
    _assert_predict_is_sb3s(loaded, obs)


def test_wrong_observation_layout_is_refused(pretrained) -> None:
    env = gym.make("mlid/RollTracking-v0", max_control=1.0)  # observes e only
    with pytest.raises(ObservationLayoutError, match=r"layout \('e', 'e_rate', 'roll_rate', "):
        pretrained.check_env(env)
    assert pretrained.check_env(pretrained.make_env()) == pretrained.settings.task()
    with pytest.raises(ObservationLayoutError, match=r"expects the observation layout .*'e_rate'"):
        AgentPilot(pretrained, 1, task=TrackingTask(error_rate=False, max_control=1.0))
    with pytest.raises(ObservationLayoutError, match=r"max_control = 1\.0; the environment has"):
        simulate_agent(pretrained, task=TrackingTask(motion_cues=True, error_rate=True))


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


def _with_settings(src, dst, **changes) -> None:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == SETTINGS_MEMBER:
                data = json.dumps({**json.loads(data), **changes}).encode()
            zout.writestr(item, data)


def test_unknown_algorithm_and_bad_settings_are_refused(tmp_path) -> None:
    with pytest.raises(ValueError, match="unknown algorithm 'dqn'; expected one of 'ppo', 'sac'"):
        train_agent("dqn", 10)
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


def test_bad_limitations_are_refused() -> None:
    with pytest.raises(ValueError, match=r"observation_delay must be finite and >= 0; got -0\.1"):
        Limitations(observation_delay=-0.1)
    with pytest.raises(ValueError, match=r"motor_noise_kind must be one of \('remnant', 'white'\)"):
        Limitations(motor_noise=0.1, motor_noise_kind="pink")
    with pytest.raises(ValueError, match=r"omega_nm = 400\.0 rad/s is at or above the Nyquist"):
        NeuromuscularLag(RollTrackingEnv(), omega_nm=400.0)
    with pytest.raises(ValueError, match="the error history needs 'e' in the observation"):
        PilotInterface(obs_names=("roll_rate",), dt=0.01, max_control=1.0, history_length=2)


# --------------------------------------------------------------- limitations, known answers
def test_delay_and_history_lines() -> None:
    line = DelayLine(3, 1, 1)
    out = [line.reset(np.array([[0.0]]))[0, 0]] + [line(np.array([[k]]))[0, 0] for k in range(1, 8)]
    assert out == [0, 0, 0, 0, 1, 2, 3, 4]  # three samples late, the first value held
    hist = HistoryLine(2, 3, 1)
    hist.reset(np.array([0.0]))
    past = [hist(np.array([float(k)]))[0].tolist() for k in range(1, 8)]
    assert past[-1] == [4.0, 1.0]  # at k = 7: e[k-3], e[k-6]


def test_observation_delay_wrapper_delays_every_entry() -> None:
    base = RollTrackingEnv(motion_cues=True)
    delayed = ObservationDelay(RollTrackingEnv(motion_cues=True), 0.05)  # 5 samples
    plain = [base.reset()[0]]
    late = [delayed.reset()[0]]
    for k in range(20):
        a = np.array([0.1 * np.sin(k)])
        plain.append(base.step(a)[0])
        late.append(delayed.step(a)[0])
    assert_array_equal(np.array(late)[5:], np.array(plain)[:-5])
    assert_array_equal(np.array(late)[:5], np.array(plain)[[0] * 5])


def test_neuromuscular_filter_matches_eq_20() -> None:
    # Prewarped Tustin: exact at DC and at omega_nm, within 0.2 % in gain and 0.1 deg in phase
    # of Eq. (20) up to 15 rad/s at dt = 0.01 s (measured 0.18 % and 0.08 deg at 15 rad/s;
    # the frequency warping grows as (omega dt)^2 away from omega_nm).
    lag = SecondOrderLag(12.0, 0.3, 0.01, 1)
    omega = np.linspace(0.1, 15.0, 50)
    exact = 144.0 / (144.0 - omega**2 + 2j * 0.3 * 12.0 * omega)
    ratio = lag.frf(omega, 0.01) / exact
    assert_allclose(np.abs(ratio), 1.0, atol=2e-3)
    assert_allclose(np.degrees(np.angle(ratio)), 0.0, atol=0.1)
    # Unit DC gain: after 3 s the envelope exp(-zeta omega_nm t) of the step is down to 2e-5.
    step = [lag(np.array([0.3]))[0] for _ in range(300)]
    assert_allclose(step[-1], 0.3, rtol=1e-4)


def test_motor_noise_level_and_record() -> None:
    # 90 s at 100 Hz of Eq. (21) noise: its correlation time (about 1.5 s) leaves some 60
    # independent samples, so the sample std scatters by about 10 %; 30 % is a safe bound.
    env = MotorNoise(RollTrackingEnv(), level=0.04, seed=0)
    env.reset()
    n = [env.step(np.zeros(1))[4]["n"] for _ in range(9000)]
    assert 0.7 * 0.04 < np.std(n) < 1.3 * 0.04
    white = MotorNoise(RollTrackingEnv(), level=0.04, kind="white", seed=0)
    white.reset()
    w = [white.step(np.zeros(1))[4]["n"] for _ in range(9000)]
    assert_allclose(np.std(w), 0.04, rtol=0.05)  # 9000 independent samples: 1.5 % scatter
    assert abs(np.corrcoef(w[:-1], w[1:])[0, 1]) < 0.05


def test_apply_limitations_order_and_vector_autoreset() -> None:
    env = apply_limitations(RollTrackingEnv(), ALL_ON, history_length=2)
    kinds = []
    while hasattr(env, "env"):
        kinds.append(type(env).__name__)
        env = env.env
    assert kinds == ["NeuromuscularLag", "MotorNoise", "ErrorHistory", "ObservationDelay"]
    # The vector wrapper restarts the chain when the native env autoresets (NEXT_STEP).
    venv = VectorPilotInterface(
        RollTrackingVectorEnv(2, run_in=0.0), ALL_ON, history_length=2, seed=0
    )
    first, _ = venv.reset(seed=0)
    for _ in range(8192):
        obs, _, _, truncated, _ = venv.step(np.zeros((2, 1)))
    assert truncated.all()
    obs, *_ = venv.step(np.zeros((2, 1)))
    assert_array_equal(obs, first)


def test_sb3_adapter_ends_episodes_like_sb3_expects() -> None:
    settings = AgentSettings(divergence_reset=None)
    env = RollTrackingVecEnv(3, settings, random_phases=False, run_in=0.0)
    first = env.reset()
    for k in range(8192):
        obs, reward, done, infos = env.step(np.zeros((3, 1), dtype=np.float32))
        if k < 8191:
            assert not done.any()
    assert done.all() and all(i["TimeLimit.truncated"] for i in infos)
    assert infos[0]["terminal_observation"].shape == (2,)
    assert_array_equal(obs, first)  # the new episode's first observation, same step
    assert reward.dtype == np.float32 and np.all(reward >= -settings.reward_clip)
    # With the divergence bound, u = 1 for 1.5 s (x = 2 t^2 = 4.5 rad) cuts all runs early.
    env = RollTrackingVecEnv(3, AgentSettings(divergence_reset=0.5), run_in=0.0)
    env.reset()
    for _ in range(150):
        _, _, done, _ = env.step(np.ones((3, 1), dtype=np.float32))
        if done.any():
            break
    assert done.all() and env.divergence_resets == 1


# ------------------------------------------------------------------ command line
