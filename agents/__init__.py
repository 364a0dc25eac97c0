"""Pilots that fly the roll-tracking task: the multichannel pilot model and RL agents."""

from agents.pilot_model import PilotModelPilot
from agents.simulation import record, simulate_pilot_model

__all__ = ["PilotModelPilot", "record", "simulate_pilot_model"]
