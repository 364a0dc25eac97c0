"""RL pilots: agents trained with stable-baselines3 on the native vector env, and human-like
limitations (observation delay, neuromuscular lag, motor noise).

* :mod:`~agents.rl.agent` -- agent settings, the SB3 ``VecEnv`` adapter, training, the agent
  file format, flying an agent;
* :mod:`~agents.rl.limitations` -- the human-like limitations as wrappers.

Importing this package does not import torch; its modules do.
"""

__all__ = ["ALGORITHMS", "PRETRAINED"]

#: Algorithms an agent can be trained with (Stable-Baselines3 class names in lower case).
ALGORITHMS: tuple[str, ...] = ("ppo", "sac")

#: Name that resolves to the agent shipped in ``agents/data``.
PRETRAINED = "pretrained"
