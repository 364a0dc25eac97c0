"""Multisine forcing-function definitions (seed paper Sec. III.C)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from identification.multisine import Multisine, MultisineError


def test_period_is_required() -> None:
    # The toolkit holds no experiment's period: a user's recording must not get the paper's.
    with pytest.raises(TypeError, match=r"Multisine needs period="):
        Multisine([5, 8], [0.1, 0.2])
    with pytest.raises(MultisineError, match=r"lacks \['period'\]"):
        Multisine.from_dict({"k": [5, 8], "amplitude": [0.1, 0.2]})
    with pytest.raises(MultisineError, match=r"period must be positive and finite"):
        Multisine([5, 8], [0.1, 0.2], period=-1.0)


def test_lines_on_the_window_grid() -> None:
    # Over one period of N samples a sine of amplitude A with k periods has |X_k| = A N / 2
    # and nothing elsewhere (exact up to rounding of the DFT sums, ~1e-13 of the lines).
    n, dt = 512, 0.01
    ms = Multisine([3, 7, 20], [0.5, 0.2, 0.1], [0.3, 1.0, -2.0], period=n * dt)
    spectrum = np.abs(np.fft.rfft(ms(dt * np.arange(n))))
    assert_allclose(spectrum[ms.k], ms.amplitude * n / 2, rtol=1e-12)
    others = np.setdiff1d(np.arange(spectrum.size), ms.k)
    assert np.all(spectrum[others] < 1e-12 * n)
    # The rms over a period is sqrt(sum A^2 / 2) (Parseval).
    assert_allclose(np.sqrt(np.mean(ms(dt * np.arange(n)) ** 2)), ms.rms(), rtol=1e-12)


def test_dict_round_trip() -> None:
    ms = Multisine([5, 8], [0.1, 0.2], [0.0, 1.5], period=81.92)
    d = ms.to_dict()
    assert d == {"k": [5, 8], "amplitude": [0.1, 0.2], "phase": [0.0, 1.5], "period": 81.92}
    assert Multisine.from_dict(d) == ms
