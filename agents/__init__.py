"""Pilots that fly the roll-tracking task: the multichannel pilot model and RL agents.

* :mod:`~agents.pilot_model` -- the multichannel pilot model as a discrete-time controller;
* :mod:`~agents.remnant` -- the remnant of Eq. (21);
* :mod:`~agents.simulation` -- flying pilots and the Monte Carlo simulation;
* :mod:`~agents.rl.agent`, :mod:`~agents.rl.limitations` -- RL pilots (stable-baselines3) and
  human-like limitations;
* :mod:`~mlid.compare` -- several pilots identified alike and compared side by side;
* :mod:`~mlid.study`, :mod:`~mlid.report` -- the paper's Monte Carlo study and report;
* :mod:`~mlid.cli` -- the ``mlid`` command line.

RL pieces are imported on use (they pull in torch).
"""

from agents.pilot_model import PilotModelPilot
from agents.simulation import record, simulate_pilot_model

__all__ = ["PilotModelPilot", "record", "simulate_pilot_model"]
