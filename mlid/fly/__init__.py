"""A person flies the task: the desktop experiment station (``mlid fly``).

* :mod:`~mlid.fly.display` -- the compensatory display window (pygame-ce);
* :mod:`~mlid.fly.inputs` -- joystick or gamepad axis, mouse, keyboard, scripted stick;
  calibration;
* :mod:`~mlid.fly.realtime` -- the loop that steps at exactly ``dt`` of wall time, and its
  timing statistics;
* :mod:`~mlid.fly.session` -- instructions, countdown, trials, rest screens, trial files;
* :mod:`~mlid.fly.review` -- a person's identified FRFs against the pilot model's.

pygame-ce is an optional dependency (``pip install "mlid[fly]"``), imported when a window
or a device is opened.
"""

from mlid.fly.display import Display, FlyError, headless
from mlid.fly.inputs import (
    AXIS_STEP,
    AxisMapping,
    DeviceLostError,
    NoJoystickError,
    ScriptedDevice,
    calibrate,
    open_device,
    quantise_axis,
)
from mlid.fly.realtime import FastClock, HybridClock, SleepClock, TimingLimits, run_steps
from mlid.fly.session import SessionResult, TrialResult, desk_task, fly_trial, run_session

__all__ = [
    "AXIS_STEP",
    "AxisMapping",
    "DeviceLostError",
    "Display",
    "FastClock",
    "FlyError",
    "HybridClock",
    "NoJoystickError",
    "ScriptedDevice",
    "SessionResult",
    "SleepClock",
    "TimingLimits",
    "TrialResult",
    "calibrate",
    "desk_task",
    "fly_trial",
    "headless",
    "open_device",
    "quantise_axis",
    "run_session",
    "run_steps",
]
