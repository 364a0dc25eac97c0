"""Gymnasium environment of the closed-loop roll-tracking task of the seed paper.

Importing this package registers ``mlid/RollTracking-v0`` (single env and native vector env).
"""

import gymnasium as gym

from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET, TM_PAPER, shaped_multisine
from mlid_env.roll_tracking import RollTrackingEnv
from mlid_env.task import TrackingTask
from mlid_env.vector import RollTrackingVectorEnv

ENV_ID = "mlid/RollTracking-v0"

if ENV_ID not in gym.registry:
    gym.register(
        id=ENV_ID,
        entry_point="mlid_env.roll_tracking:RollTrackingEnv",
        vector_entry_point="mlid_env.vector:RollTrackingVectorEnv",
        disable_env_checker=False,
    )

__all__ = [
    "ENV_ID",
    "PAPER_DISTURBANCE",
    "PAPER_TARGET",
    "TM_PAPER",
    "RollTrackingEnv",
    "RollTrackingVectorEnv",
    "TrackingTask",
    "shaped_multisine",
]
