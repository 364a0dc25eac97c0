"""RL pilots: agents trained with stable-baselines3 on the native vector env, and human-like
limitations (observation delay, neuromuscular lag, motor noise).

* :mod:`~agents.rl.settings` -- the settings around an agent's network (observation layout,
  normalisation, reward shaping);
* :mod:`~agents.rl.limitations` -- the human-like limitations and their batched blocks;
* :mod:`~agents.rl.interface` -- those blocks chained for ``num_envs`` runs (flying, training);
* :mod:`~agents.rl.wrappers` -- the same limitations as Gymnasium wrappers;
* :mod:`~agents.rl.vec_env` -- the SB3 ``VecEnv`` adapter over the native vector env;
* :mod:`~agents.rl.agent` -- the agent (model and settings), its file, the shipped agents;
* :mod:`~agents.rl.training` -- training an agent;
* :mod:`~agents.rl.pilot` -- flying an agent and recording episodes.

Importing this package does not import torch; its modules do.
"""

__all__ = ["ALGORITHMS", "PRETRAINED"]

#: Algorithms an agent can be trained with (Stable-Baselines3 class names in lower case).
ALGORITHMS: tuple[str, ...] = ("ppo", "sac")

#: Name that resolves to the agent shipped in ``agents/data``.
PRETRAINED = "pretrained"
