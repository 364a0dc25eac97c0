"""Single-env step throughput: mlid/RollTracking-v0 beside Gymnasium's CartPole-v1.

Both are created with ``gymnasium.make`` (same wrapper stack: order enforcing, passive env
checker; CartPole also gets its TimeLimit) and stepped with a constant, pre-built action so
only the environments are timed. Prints steps/s of each and the ratio (ours / CartPole).

Run: ``python benchmarks/bench_env.py [--steps N]``
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import mlid_env  # noqa: F401  (registers mlid/RollTracking-v0)


def steps_per_second(env: gym.Env, action, steps: int, repeats: int = 3) -> float:
    best = np.inf
    for _ in range(repeats):
        env.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        best = min(best, time.perf_counter() - t0)
    return steps / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50_000)
    args = parser.parse_args()
    cart = gym.make("CartPole-v1")
    ours = gym.make("mlid/RollTracking-v0")
    ours_mc = gym.make("mlid/RollTracking-v0", motion_cues=True, error_rate=True)
    r_cart = steps_per_second(cart, 1, args.steps)
    r_ours = steps_per_second(ours, np.zeros(1, dtype=np.float32), args.steps)
    r_mc = steps_per_second(ours_mc, np.zeros(1, dtype=np.float32), args.steps)
    print(f"CartPole-v1                          {r_cart:10.0f} steps/s")
    print(
        f"mlid/RollTracking-v0                 {r_ours:10.0f} steps/s  ratio {r_ours / r_cart:.2f}"
    )
    print(f"mlid/RollTracking-v0 (motion, rate)  {r_mc:10.0f} steps/s  ratio {r_mc / r_cart:.2f}")


if __name__ == "__main__":
    main()
