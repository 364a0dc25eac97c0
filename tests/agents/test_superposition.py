"""The compiled per-run moments and superposition (agents.superposition) against numpy."""

from __future__ import annotations

import numpy as np
import pytest

from agents.superposition import scale_and_shift, window_moments


@pytest.fixture
def rows() -> np.ndarray:
    # time-major (samples, runs), a mean offset so that the variance is not the raw moment
    return np.random.default_rng(3).standard_normal((2000, 37)) + 0.3


def test_window_moments_equal_numpys(rows: np.ndarray) -> None:
    w = np.sin(np.arange(rows.shape[0]) * 0.01)
    mean, var, cross = window_moments(rows, w)
    # The same sums sample by sample as numpy's axis-0 reduction: equal to a few ulps of the
    # sum (the order of the additions may differ from einsum's and BLAS's).
    np.testing.assert_allclose(mean, rows.mean(axis=0), rtol=1e-13)
    np.testing.assert_allclose(
        var, np.einsum("ij,ij->j", rows, rows) / rows.shape[0] - rows.mean(0) ** 2, rtol=1e-12
    )
    np.testing.assert_allclose(var, rows.var(axis=0), rtol=1e-12)  # numpy's two-pass var
    scale = np.abs(w) @ np.abs(rows)  # the sum of the magnitudes: rounding is relative to it
    np.testing.assert_array_less(np.abs(cross - w @ rows), 1e-13 * scale)
    # without weights: the same mean and variance, and no product sum
    alone = window_moments(rows)
    np.testing.assert_array_equal(alone[0], mean)
    np.testing.assert_array_equal(alone[1], var)
    assert alone[2] is None


def test_window_moments_copy_other_layouts_and_refuse_bad_shapes(rows: np.ndarray) -> None:
    w = np.ones(rows.shape[0])
    np.testing.assert_array_equal(
        window_moments(np.asfortranarray(rows), w)[1], window_moments(rows, w)[1]
    )
    with pytest.raises(ValueError, match=r"x must be \(samples, runs\)"):
        window_moments(rows, w[:-1])


def test_scale_and_shift_is_numpys_arithmetic_and_returns_the_ranges(rows: np.ndarray) -> None:
    g = np.linspace(0.5, 2.0, rows.shape[1])
    d = np.cos(np.arange(rows.shape[0]) * 0.02)
    want = rows * g + d[:, None]  # one multiply and one add per sample: bit for bit
    a = rows.copy()
    lo, hi = scale_and_shift(a, g, d)
    np.testing.assert_array_equal(a, want)
    np.testing.assert_array_equal(lo, want.min(axis=0))
    np.testing.assert_array_equal(hi, want.max(axis=0))
    b = rows.copy()
    b[0, 0] = -0.0
    want = b * g
    scale_and_shift(b, g)  # no shift: nothing added, so -0.0 stays -0.0 as with *= alone
    np.testing.assert_array_equal(b, want)
    assert np.signbit(b[0, 0])


def test_scale_and_shift_refuses_what_it_cannot_change_in_place(rows: np.ndarray) -> None:
    g = np.ones(rows.shape[1])
    with pytest.raises(ValueError, match="writeable, C-contiguous"):
        scale_and_shift(rows.T, np.ones(rows.shape[0]))
    frozen = rows.copy()
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match="writeable, C-contiguous"):
        scale_and_shift(frozen, g)
    with pytest.raises(ValueError, match=r"g must have shape \(37,\)"):
        scale_and_shift(rows.copy(), g[:-1])
