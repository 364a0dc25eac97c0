"""Compensatory display frames: an artificial horizon that shows only the tracking error.

The display is drawn with numpy alone (no window, no pygame), so ``render_mode="rgb_array"``
works headless. The horizon is rolled by the error ``e`` (exaggerated by ``gain`` so that the
small errors of the task are visible) against a fixed aircraft symbol.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["compensatory_frame"]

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
