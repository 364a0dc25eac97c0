"""The compensatory display window of a flown trial (pygame-ce).

The person sees only the tracking error ``e = ft - x`` (Nieuwenhuizen et al. (2008), Fig. 1:
a compensatory display): the artificial horizon of :mod:`mlid_env.rendering`, rolled by
``display_gain * e`` against a fixed aircraft symbol, drawn with
:func:`mlid_env.rendering.draw_horizon`. The window is redrawn at the screen's refresh rate
(:attr:`Display.refresh_hz`, from SDL; 60 Hz where SDL does not know), between simulation
steps (:mod:`mlid.fly.realtime`), and shows the session's text screens (instructions,
countdown, rest).

pygame-ce was chosen over pyglet: SDL2 underneath (the joystick and gamepad layer labs use,
axis state readable at any time), a headless video driver (``SDL_VIDEODRIVER=dummy``) that
the tests use, and no OpenGL context needed for a 2-D display.

Headless: set ``SDL_VIDEODRIVER=dummy`` before the first window (:func:`headless`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from identification.errors import InputError
from mlid_env.rendering import draw_horizon

__all__ = ["DEFAULT_DISPLAY_GAIN", "Display", "FlyError", "UiEvent", "headless", "pygame_module"]

#: Display gain [-] of :func:`mlid_env.rendering.compensatory_frame` (the env's frames).
DEFAULT_DISPLAY_GAIN = 3.0

_KEYS = {"space": "space", "escape": "escape", "r": "r", "c": "c", "m": "m", "return": "space"}


class FlyError(InputError):
    """A flown session that cannot go on: no display, no input device, an unusable folder."""


def pygame_module() -> Any:
    """``pygame`` (pygame-ce), imported now; a :class:`FlyError` naming the extra if missing."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError:
        raise FlyError(
            'mlid fly needs pygame-ce: pip install "mlid[fly]" (or pip install pygame-ce)'
        ) from None
    return pygame


def headless() -> None:
    """Use SDL's dummy video and audio drivers (no window, no sound): tests and benchmarks."""
    os.environ["SDL_VIDEODRIVER"] = "dummy"
    os.environ["SDL_AUDIODRIVER"] = "dummy"


@dataclass(frozen=True)
class UiEvent:
    """An event of the window: a key, ``"quit"`` (window closed), ``"device-removed"``.

    Attributes
    ----------
    kind : str
        ``"key"``, ``"quit"`` or ``"device-removed"``.
    key : str
        For keys: ``"space"``, ``"escape"``, ``"r"``, ``"c"``, ``"m"`` (others are dropped).
    device : int
        For ``"device-removed"``: SDL's instance id of the joystick.
    """

    kind: str
    key: str = ""
    device: int = -1


class Display:
    """The window: the compensatory display and the session's text screens.

    Parameters
    ----------
    size : int
        Window width and height [pixels].
    gain : float
        Display gain [-]: the horizon is rolled by ``gain * e``.
    refresh_hz : float, optional
        Frame rate [Hz]; the screen's (SDL) by default, 60 where unknown.

    Raises
    ------
    FlyError
        If pygame is missing or SDL cannot open a window (no display: set
        ``SDL_VIDEODRIVER=dummy`` to run headless).
    """

    def __init__(
        self, size: int = 600, gain: float = DEFAULT_DISPLAY_GAIN, refresh_hz: float | None = None
    ) -> None:
        pg = pygame_module()
        self._pg = pg
        self.size, self.gain = int(size), float(gain)
        try:
            pg.display.init()
            pg.font.init()
            self.screen = pg.display.set_mode((self.size, self.size))
        except pg.error as exc:
            raise FlyError(
                f"cannot open the display window ({exc}); on a machine without a display set "
                "SDL_VIDEODRIVER=dummy"
            ) from None
        pg.display.set_caption("mlid fly")
        if refresh_hz is None:
            rate = 0
            if hasattr(pg.display, "get_current_refresh_rate"):
                rate = pg.display.get_current_refresh_rate()
            refresh_hz = float(rate) if rate and rate > 0 else 60.0
        self.refresh_hz = float(refresh_hz)
        self._font = pg.font.Font(None, max(self.size // 18, 14))
        self._next_frame = 0.0
        self.frames = 0
        self.driver = pg.display.get_driver()

    # ------------------------------------------------------------ drawing
    def draw_error(self, e: float) -> None:
        """Draw the horizon for error ``e`` [rad] and show it."""
        draw_horizon(self.screen, e, self.gain)
        self._pg.display.flip()
        self.frames += 1

    def frame_due(self, now: float) -> bool:
        """Whether a frame is due at ``now`` [s]; if so the next is due ``1/refresh_hz`` later."""
        if now < self._next_frame:
            return False
        period = 1.0 / self.refresh_hz
        self._next_frame = max(self._next_frame + period, now)
        return True

    def text(self, lines: list[str], e: float | None = None) -> None:
        """A text screen (over the horizon of ``e`` [rad], or on black) and show it."""
        if e is None:
            self.screen.fill((0, 0, 0))
        else:
            draw_horizon(self.screen, e, self.gain)
        y = self.size // 6
        for line in lines:
            img = self._font.render(line, True, (255, 255, 255))
            self.screen.blit(img, ((self.size - img.get_width()) // 2, y))
            y += int(img.get_height() * 1.4)
        self._pg.display.flip()

    def save_frame(self, path: str | Path) -> Path:
        """Write what the window shows as a PNG file."""
        self._pg.image.save(self.screen, str(path))
        return Path(path)

    def pixels(self) -> Any:
        """The window's pixels, ``(height, width, 3)`` uint8 (rows first, as images)."""
        return self._pg.surfarray.array3d(self.screen).swapaxes(0, 1)

    def wait_ms(self, ms: int) -> None:
        """Wait ``ms`` milliseconds (text screens only, never inside a trial)."""
        self._pg.time.wait(int(ms))

    # ------------------------------------------------------------ events
    def poll(self) -> list[UiEvent]:
        """The events since the last poll (this also updates SDL's joystick state)."""
        pg = self._pg
        out = []
        for ev in pg.event.get():
            if ev.type == pg.QUIT:
                out.append(UiEvent("quit"))
            elif ev.type == pg.KEYDOWN:
                name = _KEYS.get(pg.key.name(ev.key))
                if name:
                    out.append(UiEvent("key", name))
            elif ev.type == getattr(pg, "JOYDEVICEREMOVED", -1):
                out.append(UiEvent("device-removed", device=int(getattr(ev, "instance_id", -1))))
        return out

    def post(self, kind: str, key: str = "", device: int = -1) -> None:
        """Put an event on SDL's queue as a person or the system would (scripted sessions)."""
        pg = self._pg
        if kind == "quit":
            pg.event.post(pg.event.Event(pg.QUIT))
        elif kind == "device-removed":
            pg.event.post(pg.event.Event(pg.JOYDEVICEREMOVED, instance_id=device))
        else:
            code = {"space": pg.K_SPACE, "escape": pg.K_ESCAPE}.get(key) or pg.key.key_code(key)
            pg.event.post(pg.event.Event(pg.KEYDOWN, key=code, mod=0, unicode=key))

    def close(self) -> None:
        """Close the window."""
        self._pg.display.quit()
