"""Training throughput of PPO on the native vector env against one env, and flying speed.

Three PPO set-ups train for the same number of steps with the same hyperparameters and the
same samples per update (8192):

* ``vector x16``: the native ``RollTrackingVectorEnv`` with 16 runs, through the package's
  SB3 adapter (:class:`agents.rl.vec_env.RollTrackingVecEnv`), as :func:`train_agent` does;
* ``vector x1``: the same adapter with one run (``n_steps`` 8192);
* ``DummyVecEnv x1``: SB3's usual route, ``gymnasium.make("mlid/RollTracking-v0")`` with the
  same observation scaling and reward shaping as ``gymnasium`` wrappers, in a ``DummyVecEnv``.

For each it prints the training throughput [steps/s] and the environment's own step rate inside
SB3's loop (steps divided by the time spent in ``step_wait``, adapter and wrappers included).
It also prints how fast the shipped agent flies through :func:`agents.recording.record`.

Run: ``python benchmarks/bench_rl.py [--steps N]``
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper

import mlid_env  # noqa: F401  (registers mlid/RollTracking-v0)
from agents.rl.agent import load_agent
from agents.rl.pilot import simulate_agent
from agents.rl.settings import AgentSettings
from agents.rl.training import default_hyperparameters, sb3_kwargs
from agents.rl.vec_env import RollTrackingVecEnv


class TimedVecEnv(VecEnvWrapper):
    """Accumulates the wall time spent stepping the wrapped ``VecEnv`` [s]."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self.env_time = 0.0
        self.env_steps = 0

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        t0 = time.perf_counter()
        out = self.venv.step_wait()
        self.env_time += time.perf_counter() - t0
        self.env_steps += self.num_envs
        return out


def _single_env(settings: AgentSettings) -> gym.Env:
    env = gym.make(
        "mlid/RollTracking-v0",
        motion_cues=settings.motion_cues,
        error_rate=settings.error_rate,
        max_control=settings.max_control,
        random_phases=True,
    )
    clip, scale = settings.obs_clip, np.asarray(settings.obs_scale)
    space = gym.spaces.Box(-clip, clip, shape=scale.shape, dtype=np.float32)
    env = gym.wrappers.TransformObservation(
        env, lambda o: np.clip(o / scale, -clip, clip).astype(np.float32), space
    )
    return gym.wrappers.TransformReward(env, lambda r: float(settings.shape_reward(r)))


def train_rate(venv: VecEnv, steps: int, n_steps: int) -> tuple[float, float]:
    """``(training steps/s, env steps/s inside SB3's loop)`` for PPO on ``venv``."""
    timed = TimedVecEnv(venv)
    hyper = {**default_hyperparameters("ppo"), "n_steps": n_steps}
    model = PPO("MlpPolicy", timed, seed=0, device="cpu", **sb3_kwargs(hyper))
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0
    return model.num_timesteps / wall, timed.env_steps / timed.env_time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=65_536, help="steps per set-up")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    settings = AgentSettings(motion_cues=True)
    print(f"PPO, {args.steps} steps each, 8192 samples per update, torch threads {args.threads}")
    rows = [
        ("vector x16", RollTrackingVecEnv(16, settings, seed=0), 512),
        ("vector x1", RollTrackingVecEnv(1, settings, seed=0), 8192),
        ("DummyVecEnv x1", DummyVecEnv([lambda: _single_env(settings)]), 8192),
    ]
    base = None
    for name, venv, n_steps in rows:
        train, env = train_rate(venv, args.steps, n_steps)
        base = base or train
        print(
            f"  {name:15s} training {train:8.0f} steps/s ({train / base:4.2f} of vector x16)"
            f"   env inside SB3 {env:9.0f} steps/s"
        )
    agent = load_agent("pretrained")
    for runs in (1, 100):
        t0 = time.perf_counter()
        simulate_agent(agent, runs)
        wall = time.perf_counter() - t0
        print(f"fly the shipped agent: {runs:3d} run(s) of 90 s in {wall:5.2f} s")


if __name__ == "__main__":
    main()
