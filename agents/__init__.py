"""Pilots that fly the roll-tracking task: the multichannel pilot model and RL agents.

* :mod:`~agents.pilot_model` -- the multichannel pilot model (Fig. 5, Table 1) as a
  discrete-time controller, discretised by :mod:`~agents.discretization`;
* :mod:`~agents.closed_loop` -- poles of the pilot-model loop and its slowest time constant;
* :mod:`~agents.remnant` -- the remnant of Eq. (21);
* :mod:`~agents.simulation` -- flying pilots and the Monte Carlo simulation (Sec. V.A);
* :mod:`agents.rl` -- RL pilots (stable-baselines3) and human-like limitations.

RL pieces are imported on use (they pull in torch).
"""

from agents.pilot_model import PilotModelPilot
from agents.simulation import record, simulate_pilot_model

__all__ = ["PilotModelPilot", "record", "simulate_pilot_model"]
