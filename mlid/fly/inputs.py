"""Input devices of a flown trial: joystick or gamepad axis, mouse, keyboard, scripted.

Every device gives a *raw* value in [-1, 1] (:meth:`InputDevice.raw`) that its
:class:`AxisMapping` (centre, invert, gain) turns into the normalised control ``a`` of the
env (``u = max_control a``, :mod:`mlid_env.roll_tracking`). A joystick's axis is read from
SDL's axis state at every step (``Joystick.get_axis`` after the loop's event poll has updated
it), not only when SDL reports a motion event.

**Quantisation.** SDL reports an axis as a 16-bit integer; pygame-ce divides it by 32768, so
a joystick's raw values are multiples of ``1 / 32768`` (:data:`AXIS_STEP`): with
``max_control = 2`` a step of ``6.1e-5`` in ``u``. :class:`ScriptedDevice` quantises its
values the same way, so a scripted "person" goes through the input path a stick would.
The mouse is quantised by the window's pixels (``2 / size`` of full scale).

A lost device (a joystick unplugged mid-trial: SDL's ``JOYDEVICEREMOVED``, or an axis that
can no longer be read) raises :class:`DeviceLostError`; the session then marks the trial
aborted and keeps its file.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mlid.fly.display import Display, FlyError, pygame_module

__all__ = [
    "AXIS_STEP",
    "DEVICES",
    "AxisMapping",
    "DeviceLostError",
    "InputDevice",
    "JoystickDevice",
    "KeyboardDevice",
    "MouseDevice",
    "NoJoystickError",
    "ScriptedDevice",
    "calibrate",
    "open_device",
    "quantise_axis",
]

#: One step of an SDL axis as pygame-ce reports it [-]: the 16-bit value over 32768.
AXIS_STEP = 1.0 / 32768.0

#: The device kinds ``mlid fly --input`` accepts.
DEVICES = ("joystick", "mouse", "keyboard")


class NoJoystickError(FlyError):
    """No joystick or gamepad is connected (the message offers the mouse)."""


class DeviceLostError(FlyError):
    """The input device went away mid-trial (unplugged)."""


def quantise_axis(value: float) -> float:
    """``value`` [-] as SDL's 16-bit axis reads through pygame-ce: ``round(32768 v) / 32768``,
    clipped to [-32768, 32767]."""
    return min(max(round(value * 32768.0), -32768), 32767) * AXIS_STEP


@dataclass(frozen=True)
class AxisMapping:
    """Raw axis to normalised control: ``a = clip(s gain (raw - centre), -1, 1)``.

    Attributes
    ----------
    centre : float
        The raw value at rest [-] (from :func:`calibrate`).
    gain : float
        Control per raw unit [-].
    invert : bool
        ``s = -1`` (a stick whose right gives negative values).
    """

    centre: float = 0.0
    gain: float = 1.0
    invert: bool = False

    def apply(self, raw: float) -> float:
        """The normalised control ``a`` [-] of ``raw``."""
        s = -self.gain if self.invert else self.gain
        return min(max(s * (raw - self.centre), -1.0), 1.0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"centre": self.centre, "gain": self.gain, "invert": self.invert}


class InputDevice(ABC):
    """Base of the devices: :meth:`raw` once per step, :meth:`command` the mapped control."""

    kind = "device"
    #: SDL instance id for joysticks (device-removed events), else -1.
    instance_id = -1
    #: Resolution of :meth:`raw` [-].
    step = AXIS_STEP

    def __init__(self, mapping: AxisMapping | None = None) -> None:
        self.mapping = mapping or AxisMapping()

    @abstractmethod
    def raw(self) -> float:
        """The raw value [-] in [-1, 1] now (each device reads its own)."""

    def command(self) -> float:
        """The normalised control ``a`` [-] now (one sample of the device)."""
        return self.mapping.apply(self.raw())

    def observe(self, e: float) -> None:  # noqa: B027 - a hook: only scripted pilots need it
        """The error ``e`` [rad] the display shows now (used by scripted pilots only)."""

    def describe(self) -> dict[str, Any]:
        """What the trial metadata records of the device."""
        return {"kind": self.kind, "mapping": self.mapping.to_dict(), "resolution": self.step}


class JoystickDevice(InputDevice):
    """A joystick or gamepad axis (SDL).

    Parameters
    ----------
    index : int
        Device number (0: the first SDL sees).
    axis : int
        Axis number (0: usually the stick's left-right).
    mapping : AxisMapping, optional

    Raises
    ------
    NoJoystickError
        If no device is connected (the message offers ``--input mouse``).
    FlyError
        If ``index`` or ``axis`` does not exist (the message lists what does).
    """

    kind = "joystick"

    def __init__(self, index: int = 0, axis: int = 0, mapping: AxisMapping | None = None) -> None:
        super().__init__(mapping)
        pg = pygame_module()
        self._pg = pg
        pg.joystick.init()
        count = pg.joystick.get_count()
        if count == 0:
            raise NoJoystickError(
                "no joystick or gamepad found (SDL sees none); plug one in and start again, or "
                "fly with the mouse: mlid fly ... --input mouse (horizontal position from the "
                "window centre)"
            )
        if not 0 <= index < count:
            raise FlyError(f"--device {index}: SDL sees {count} device(s), numbered 0-{count - 1}")
        self._joy = pg.joystick.Joystick(index)
        self._joy.init()
        n_axes = self._joy.get_numaxes()
        if not 0 <= axis < n_axes:
            raise FlyError(
                f"--axis {axis}: {self._joy.get_name()!r} has {n_axes} axes, numbered "
                f"0-{n_axes - 1}"
            )
        self.index, self.axis = index, axis
        self.instance_id = int(self._joy.get_instance_id())
        self.name = self._joy.get_name()

    def raw(self) -> float:
        """SDL's current state of the axis [-] (updated by the loop's event poll)."""
        try:
            return float(self._joy.get_axis(self.axis))
        except self._pg.error as exc:
            raise DeviceLostError(f"joystick {self.name!r} lost: {exc}") from None

    def describe(self) -> dict[str, Any]:
        """Kind, name, device and axis numbers, mapping, resolution."""
        return {**super().describe(), "name": self.name, "index": self.index, "axis": self.axis}


class MouseDevice(InputDevice):
    """The mouse: horizontal position from the window centre, ``raw = (x - cx) / (w / 2)``."""

    kind = "mouse"

    def __init__(self, display: Display, mapping: AxisMapping | None = None) -> None:
        super().__init__(mapping)
        self._pg = pygame_module()
        self._half = display.size / 2.0
        self.step = 1.0 / self._half

    def raw(self) -> float:
        """The pointer's horizontal offset from the centre over half the width [-]."""
        x, _ = self._pg.mouse.get_pos()
        return min(max((x - self._half) / self._half, -1.0), 1.0)


class KeyboardDevice(InputDevice):
    """Left and right arrow keys (a fallback): held, the value moves at ``rate`` per second
    towards the key's end; released, it returns to the centre at the same rate.

    Parameters
    ----------
    dt : float
        Step [s] (one :meth:`raw` call per step).
    rate : float
        Full scale per second [1/s].
    """

    kind = "keyboard"

    def __init__(self, dt: float, rate: float = 2.0, mapping: AxisMapping | None = None) -> None:
        super().__init__(mapping)
        self._pg = pygame_module()
        self._value = 0.0
        self._delta = rate * dt
        self.step = self._delta

    def raw(self) -> float:
        """The keyboard's value now [-]."""
        keys = self._pg.key.get_pressed()
        target = float(keys[self._pg.K_RIGHT]) - float(keys[self._pg.K_LEFT])
        gap = target - self._value
        self._value += min(max(gap, -self._delta), self._delta)
        return self._value


class ScriptedDevice(InputDevice):
    """A scripted stick for tests and demonstrations, quantised as SDL's axis.

    Parameters
    ----------
    source : sequence of float or callable
        The raw values, one per step (a recorded or generated stick trace; the last repeats
        after the end), or a function ``f(e) -> raw`` of the error the display shows (a
        scripted pilot closing the loop, e.g. the pilot model).
    unplug_at : int, optional
        At this sample the device is lost (:class:`DeviceLostError`), as if unplugged.
    close_window_at : int, optional
        At this sample a window-close event is posted on SDL's queue (``display`` needed).
    display : Display, optional
    """

    kind = "scripted"

    def __init__(
        self,
        source: Sequence[float] | Callable[[float], float],
        *,
        unplug_at: int | None = None,
        close_window_at: int | None = None,
        display: Display | None = None,
        mapping: AxisMapping | None = None,
    ) -> None:
        super().__init__(mapping)
        self._fn = source if callable(source) else None
        self._trace = None if callable(source) else np.asarray(source, dtype=float)
        self.unplug_at, self.close_window_at = unplug_at, close_window_at
        self._display = display
        self._e = 0.0
        self.samples = 0

    def observe(self, e: float) -> None:
        """Keep the error ``e`` [rad] on the display for a scripted pilot."""
        self._e = e

    def raw(self) -> float:
        """The next scripted value, quantised to :data:`AXIS_STEP`."""
        k = self.samples
        if self.unplug_at is not None and k >= self.unplug_at:
            raise DeviceLostError(f"scripted device unplugged at sample {k}")
        if self.close_window_at is not None and k == self.close_window_at and self._display:
            self._display.post("quit")
        self.samples += 1
        if self._fn is not None:
            v = float(self._fn(self._e))
        else:
            trace = self._trace
            v = float(trace[min(k, trace.size - 1)]) if trace.size else 0.0  # type: ignore[union-attr]
        return quantise_axis(min(max(v, -1.0), 1.0))


def open_device(
    kind: str,
    display: Display,
    dt: float,
    *,
    index: int = 0,
    axis: int = 0,
    mapping: AxisMapping | None = None,
) -> InputDevice:
    """The device ``kind`` (one of :data:`DEVICES`), opened and checked.

    Raises
    ------
    NoJoystickError
        For ``"joystick"`` with none connected (the message offers the mouse).
    FlyError
        For an unknown kind, device or axis.
    """
    if kind == "joystick":
        return JoystickDevice(index, axis, mapping)
    if kind == "mouse":
        return MouseDevice(display, mapping)
    if kind == "keyboard":
        return KeyboardDevice(dt, mapping=mapping)
    raise FlyError(f"--input must be one of {DEVICES}; got {kind!r}")


def calibrate(
    display: Display,
    device: InputDevice,
    *,
    frames: int | None = None,
    keys: Callable[[], list[Any]] | None = None,
) -> AxisMapping:
    """The calibration screen: the raw axis, its centre; ``C`` takes the centre, ``SPACE`` goes on.

    The screen shows the raw value as a bar and a number and the centre taken so far. ``C``
    sets the centre to the mean raw value of the last 30 frames (hands off the stick).

    Parameters
    ----------
    display, device
    frames : int, optional
        Scripted use: take the centre from this many frames and return (no keys needed).
    keys : callable, optional
        Where events come from (``display.poll`` by default).

    Returns
    -------
    AxisMapping
        The device's mapping with the new centre.
    """
    poll = keys or display.poll
    recent: list[float] = []
    centre = device.mapping.centre
    n = 0
    while True:
        r = device.raw()
        recent = [*recent[-29:], r]
        n += 1
        if frames is not None and n >= frames:
            centre = float(np.mean(recent))
            break
        display.text(
            [
                "Calibration: hands off the stick",
                f"raw axis {r:+.4f}   centre {centre:+.4f}",
                "[" + "".join("#" if i == round(10 * (r + 1)) else "-" for i in range(21)) + "]",
                "C: take the centre   SPACE: go on",
            ]
        )
        events = poll()
        display.wait_ms(15)  # a frame's time: the screen needs no more
        if any(ev.kind == "key" and ev.key == "c" for ev in events):
            centre = float(np.mean(recent))
        if any(ev.kind == "key" and ev.key == "space" for ev in events):
            break
        if any(ev.kind == "quit" or (ev.kind == "key" and ev.key == "escape") for ev in events):
            raise FlyError("calibration closed before the centre was accepted")
    m = device.mapping
    device.mapping = AxisMapping(centre, m.gain, m.invert)
    return device.mapping
