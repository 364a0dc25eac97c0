"""identification.lti against scipy.signal, whose arithmetic it repeats: equal bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from identification.lti import kaiser_lowpass, tf2ss, zoh_tf
from identification.pilot_model import PilotModelParameters

# Transfer functions of the package (Eq. 21's remnant filter, Eqs. 19-20 as polynomials, a
# washout) and odd ones: a static gain, leading zeros, a leading numerator coefficient
# below scipy's 1e-14 trimming threshold, an unnormalised denominator.
_TFS = [
    ((0.6, 0.2), tuple(np.polymul([1.5, 1.0], [0.4, 1.0]))),
    ((1.0, 0.0, 0.0), (1.0, 5.0, 6.0)),
    ((2.0,), (4.0,)),
    ((0.0, 0.0, 3.0, 1.0), (0.0, 2.0, 3.0, 1.0)),
    ((1e-16, 1.0, 2.0), (1.0, 3.0, 2.0)),
    ((3.0, -1.0, 0.5), (7.0, 2.0, 0.3, 0.01)),
    # the vestibular path with Km = 0 or tau_v1 = 0, a first- and a second-order washout
    ((0.0, 0.0, 0.0), (0.5, 1.0, 1.0)),
    ((0.0, 2.0, 0.0), (0.5, 1.0, 1.0)),
    ((1.0, 0.0), (1.0, 0.5)),
    ((1.0, 0.0, 0.0), (1.0, 1.4, 1.0)),
]


def _pilot_tf() -> tuple[np.ndarray, np.ndarray]:
    p = PilotModelParameters()
    wn, z = p.omega_nm, p.zeta_nm
    return p.Kv * np.array([p.tau_vl, 1.0]) * wn**2, np.array([1.0, 2 * z * wn, wn**2])


@pytest.mark.parametrize(("num", "den"), [*_TFS, _pilot_tf()])
def test_tf2ss_is_scipys(num, den) -> None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
        want = scipy.signal.tf2ss(num, den)
    for got, ref in zip(tf2ss(num, den), want, strict=True):
        np.testing.assert_array_equal(got, ref)


@pytest.mark.parametrize("dt", [0.01, 1 / 60, 0.05])
@pytest.mark.parametrize(("num", "den"), [_TFS[0], _TFS[1], _TFS[2], _TFS[5], _pilot_tf()])
def test_zoh_tf_is_scipys_cont2discrete(num, den, dt) -> None:
    b, a, step = scipy.signal.cont2discrete((num, den), dt, method="zoh")
    got_b, got_a = zoh_tf(num, den, dt)
    np.testing.assert_array_equal(got_b, np.ravel(b))
    np.testing.assert_array_equal(got_a, a)
    assert step == dt


@pytest.mark.parametrize(
    ("numtaps", "cutoff", "beta"),
    [(201, 0.1, 5.0), (121, 1 / 6, 5.0), (61, 0.37, 8.6), (1, 0.5, 5.0)],
)
def test_kaiser_lowpass_is_scipys_firwin(numtaps, cutoff, beta) -> None:
    want = scipy.signal.firwin(numtaps, cutoff, window=("kaiser", beta))
    np.testing.assert_array_equal(kaiser_lowpass(numtaps, cutoff, beta), want)


def test_bad_arguments_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match="improper transfer function"):
        tf2ss([1.0, 2.0, 3.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="den must have at least one nonzero"):
        tf2ss([1.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="dt must be a positive number"):
        zoh_tf([1.0], [1.0, 1.0], 0.0)
    with pytest.raises(ValueError, match="numtaps must be odd"):
        kaiser_lowpass(200, 0.1, 5.0)
    with pytest.raises(ValueError, match=r"cutoff must lie in \(0, 1\)"):
        kaiser_lowpass(201, 1.0, 5.0)


@pytest.mark.parametrize("window", [("kaiser", 5), ("kaiser", 5.0), "hamming"])
def test_resample_poly_taps_are_scipys_with_any_window(window) -> None:
    from identification.decimation import resample_poly_taps
    from identification.preprocessing import anti_alias_filter

    max_rate = 5
    want = scipy.signal.firwin(2 * 10 * max_rate + 1, 1.0 / max_rate, window=window)
    np.testing.assert_array_equal(resample_poly_taps(1, 5, window), want)
    # the anti-aliasing design with up > 1 (its cutoff is then 1 / up)
    np.testing.assert_array_equal(
        anti_alias_filter(3, 2, 2.0), scipy.signal.firwin(61, 1 / 3, window=("kaiser", 5.0))
    )
