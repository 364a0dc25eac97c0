"""The BLAS decimation against scipy's resample_poly (another library's result)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from identification.decimation import decimate_fir, resample_poly_taps
from identification.preprocessing import anti_alias_filter, resample_signals


@pytest.mark.parametrize("down", [2, 3, 8, 10])
@pytest.mark.parametrize("cutoff", [1.0, 1.5, 2.5])
@pytest.mark.parametrize("n", [7, 50, 8191, 8192])
@pytest.mark.parametrize("layout", ["run-major", "time-major", "1-d"])
def test_equals_resample_poly(down: int, cutoff: float, n: int, layout: str) -> None:
    rng = np.random.default_rng(down * 1000 + n)
    taps = anti_alias_filter(1, down, cutoff)
    window = ("kaiser", 5.0) if taps is None else taps
    x = rng.standard_normal((5, n))
    if layout == "time-major":
        x = np.asfortranarray(x)
    elif layout == "1-d":
        x = x[0]
    ref = scipy.signal.resample_poly(x, 1, down, axis=-1, window=window)
    got = decimate_fir(x, resample_poly_taps(1, down, window), down)
    assert got.shape == ref.shape
    # The same products summed in another order: rounding of ~taps/down terms of size 1.
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13)


def test_time_axis_other_than_last() -> None:
    x = np.random.default_rng(0).standard_normal((300, 4))
    h = resample_poly_taps(1, 5, ("kaiser", 5.0))
    ref = scipy.signal.resample_poly(x, 1, 5, axis=0)
    np.testing.assert_allclose(decimate_fir(x, h, 5, axis=0), ref, rtol=0, atol=1e-13)


def test_resample_signals_uses_it_to_rounding() -> None:
    rng = np.random.default_rng(3)
    sig = {
        "u": rng.standard_normal((3, 4096)),
        "e": np.asfortranarray(rng.standard_normal((3, 4096))),
    }
    out, dt_new, first = resample_signals(sig, 0.01, 10.0, cutoff=1.5)
    window = anti_alias_filter(1, 10, 1.5)
    for k, v in sig.items():
        ref = scipy.signal.resample_poly(v, 1, 10, axis=-1, window=window)[..., first:-first]
        np.testing.assert_allclose(out[k], ref, rtol=0, atol=1e-13)
    assert dt_new == pytest.approx(0.1)


@pytest.mark.parametrize("taps", [np.ones(4), np.ones((3, 3))])
def test_refuses_even_or_2d_taps(taps: np.ndarray) -> None:
    with pytest.raises(ValueError, match="odd length"):
        decimate_fir(np.zeros(20), taps, 2)
