"""Compensatory display frames: an artificial horizon that shows only the tracking error.

The display is drawn with numpy alone (no window, no pygame), so ``render_mode="rgb_array"``
works headless. The horizon is rolled by the error ``e`` (exaggerated by ``gain`` so that the
small errors of the task are visible) against a fixed aircraft symbol.

``render_mode="human"`` draws the same picture into a pygame window
(:class:`HumanRenderer`, :func:`draw_horizon`); pygame is imported only then.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["HumanRenderer", "compensatory_frame", "draw_horizon", "horizon_polygon"]

_SKY = np.array([70, 130, 200], dtype=np.uint8)
_GROUND = np.array([140, 95, 50], dtype=np.uint8)
_SYMBOL = np.array([255, 200, 0], dtype=np.uint8)
_LINE = np.array([255, 255, 255], dtype=np.uint8)


def compensatory_frame(e: float, size: int = 200, gain: float = 3.0) -> NDArray[np.uint8]:
    """Draw one display frame.

    Parameters
    ----------
    e : float
        Tracking error [rad]; the horizon is drawn rolled by ``gain * e``.
    size : int
        Width and height of the square frame [pixels].
    gain : float
        Display gain (visual exaggeration of the roll error).

    Returns
    -------
    ndarray of uint8, shape (size, size, 3)
        RGB frame.
    """
    c = (size - 1) / 2.0
    yy, xx = np.mgrid[0:size, 0:size].astype(float)
    angle = float(np.clip(gain * e, -np.pi / 2, np.pi / 2))
    # Signed distance below the rolled horizon line through the centre.
    d = (yy - c) * np.cos(angle) - (xx - c) * np.sin(angle)
    frame = np.where((d > 0)[..., None], _GROUND, _SKY).astype(np.uint8)
    frame[np.abs(d) < 1.0] = _LINE
    # Fixed aircraft symbol: wings and a centre dot.
    half = size // 2
    w = max(size // 40, 1)
    frame[half - w : half + w + 1, size // 5 : half - size // 10] = _SYMBOL
    frame[half - w : half + w + 1, half + size // 10 : size - size // 5] = _SYMBOL
    frame[half - 2 * w : half + 2 * w + 1, half - 2 * w : half + 2 * w + 1] = _SYMBOL
    return frame


def horizon_polygon(
    e: float, width: int, height: int, gain: float = 3.0
) -> list[tuple[float, float]]:
    """Corners of the ground region of :func:`compensatory_frame`, for vector drawing.

    The ground is the half-plane ``(y - cy) cos(a) - (x - cx) sin(a) > 0`` (image
    coordinates, ``y`` down) with ``a = clip(gain * e, -pi/2, pi/2)`` [rad], cut to the
    ``width`` x ``height`` window [pixels] (one plane of Sutherland-Hodgman clipping).

    Returns
    -------
    list of (x, y)
        The polygon's corners [pixels], clockwise on screen; empty when no ground shows.
    """
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    angle = float(np.clip(gain * e, -np.pi / 2, np.pi / 2))
    ca, sa = np.cos(angle), np.sin(angle)

    def d(p: tuple[float, float]) -> float:
        return (p[1] - cy) * ca - (p[0] - cx) * sa

    box = [(0.0, 0.0), (width - 1.0, 0.0), (width - 1.0, height - 1.0), (0.0, height - 1.0)]
    out: list[tuple[float, float]] = []
    for i, p in enumerate(box):
        q = box[(i + 1) % 4]
        dp, dq = d(p), d(q)
        if dp >= 0:
            out.append(p)
        if (dp >= 0) != (dq >= 0):
            s = dp / (dp - dq)
            out.append((p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1])))
    return out


def draw_horizon(surface: Any, e: float, gain: float = 3.0) -> None:
    """Draw the compensatory display on a pygame ``surface`` (the whole surface).

    The same picture as :func:`compensatory_frame` (sky, ground rolled by ``gain * e``, a
    white horizon line, the fixed aircraft symbol), drawn with pygame's vector primitives so
    that a window of any size is drawn in well under a millisecond.

    Parameters
    ----------
    surface : pygame.Surface
    e : float
        Tracking error [rad].
    gain : float
        Display gain [-] (the horizon is rolled by ``gain * e``).
    """
    import pygame

    w, h = surface.get_size()
    surface.fill(tuple(int(v) for v in _SKY))
    ground = horizon_polygon(e, w, h, gain)
    if len(ground) >= 3:
        pygame.draw.polygon(surface, tuple(int(v) for v in _GROUND), ground)
        # The horizon line: the two clip points are the ground corners on the line.
        cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
        a = float(np.clip(gain * e, -np.pi / 2, np.pi / 2))
        r = float(np.hypot(w, h))
        p0 = (cx - r * np.cos(a), cy - r * np.sin(a))
        p1 = (cx + r * np.cos(a), cy + r * np.sin(a))
        pygame.draw.line(surface, tuple(int(v) for v in _LINE), p0, p1, 2)
    size = min(w, h)
    half_x, half_y = w // 2, h // 2
    t = max(size // 40, 1)
    colour = tuple(int(v) for v in _SYMBOL)
    wing = size // 2 - size // 5 - size // 10
    pygame.draw.rect(surface, colour, (half_x - size // 2 + size // 5, half_y - t, wing, 2 * t + 1))
    pygame.draw.rect(surface, colour, (half_x + size // 10, half_y - t, wing, 2 * t + 1))
    pygame.draw.rect(surface, colour, (half_x - 2 * t, half_y - 2 * t, 4 * t + 1, 4 * t + 1))


class HumanRenderer:
    """A pygame window showing the compensatory display (``render_mode="human"``).

    pygame is imported when the first frame is drawn, so ``mlid_env`` needs it only for
    this mode (``pip install mlid[fly]``). As Gymnasium's human mode has it, :meth:`draw`
    paces the caller to ``fps`` frames per second (``pygame.time.Clock.tick``).

    Parameters
    ----------
    size : int
        Window width and height [pixels].
    gain : float
        Display gain [-].
    fps : int
        Frames per second the window is drawn at (the env's ``metadata["render_fps"]``).
    """

    def __init__(self, size: int = 480, gain: float = 3.0, fps: int = 100) -> None:
        self.size, self.gain, self.fps = int(size), float(gain), int(fps)
        self._screen: Any = None
        self._clock: Any = None

    def draw(self, e: float) -> None:
        """Draw the display for error ``e`` [rad], flip it, and keep to ``fps``."""
        try:
            import pygame
        except ImportError as exc:  # pragma: no cover - depends on the installation
            raise ImportError(
                'render_mode="human" needs pygame-ce: pip install "mlid[fly]" (or pygame-ce)'
            ) from exc
        if self._screen is None:
            pygame.display.init()
            self._screen = pygame.display.set_mode((self.size, self.size))
            pygame.display.set_caption("mlid roll tracking")
            self._clock = pygame.time.Clock()
        pygame.event.pump()
        draw_horizon(self._screen, e, self.gain)
        pygame.display.flip()
        self._clock.tick(self.fps)

    def close(self) -> None:
        """Close the window (if one was opened)."""
        if self._screen is not None:
            import pygame

            pygame.display.quit()
            self._screen = None
