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


def test_the_recorded_rate_returns_the_signals_unfiltered() -> None:
    # resample_poly with up == down == 1 returns a copy of the signal; so must the resampler.
    x = np.random.default_rng(1).standard_normal((2, 500))
    out, dt_new, _ = resample_signals({"u": x}, 0.01, 100.0, trim=False)
    assert dt_new == pytest.approx(0.01)
    np.testing.assert_array_equal(out["u"], x)
    assert not np.shares_memory(out["u"], x)


@pytest.mark.parametrize("down", [1, 0, 2.5, True, "4"])
def test_refuses_a_factor_that_is_not_a_decimation(down: object) -> None:
    with pytest.raises(ValueError, match="down must be an integer >= 2"):
        decimate_fir(np.zeros(20), np.ones(3), down)  # type: ignore[arg-type]


def test_list_taps_and_empty_signals() -> None:
    x = np.random.default_rng(2).standard_normal(100)
    taps = [0.25, 0.5, 0.25]
    ref = scipy.signal.resample_poly(x, 1, 2, window=np.array(taps))
    got = decimate_fir(x, resample_poly_taps(1, 2, taps), 2)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13)  # the same sums reordered
    with pytest.raises(ValueError, match="no samples"):
        decimate_fir(np.zeros((3, 0)), np.ones(3), 2)


def test_one_compiled_version_for_read_only_and_writable_signals() -> None:
    # Episode signals are read-only views; a second compiled version would cost its compile
    # time in every process.
    from identification.decimation import _fir_decimate

    h = resample_poly_taps(1, 4, ("kaiser", 5.0))
    x = np.random.default_rng(4).standard_normal((3, 200))
    frozen = x.copy()
    frozen.flags.writeable = False
    np.testing.assert_array_equal(decimate_fir(frozen, h, 4), decimate_fir(x, h, 4))
    decimate_fir(np.asfortranarray(x), h, 4)
    assert len(_fir_decimate.signatures) == 1
