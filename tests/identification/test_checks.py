"""The shared signal checks: each bad input gets its own message, naming the signal."""

from __future__ import annotations

import numpy as np
import pytest

from identification.checks import (
    SignalError,
    as_signal,
    check_dt,
    check_not_constant,
    check_same_shape,
)


def test_good_signals_pass_unchanged() -> None:
    x = np.arange(8.0)
    assert as_signal("u", x) is not None and as_signal("u", x).tolist() == x.tolist()
    assert check_dt(0.01) == 0.01
    assert check_same_shape({"u": x, "e": x}) == (8,)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (np.ones(8) * (1 + 1j), "signal 'u' is complex; expected real samples"),
        (np.ones((2, 2, 2)), r"shape \(samples,\) or \(runs, samples\); got \(2, 2, 2\)"),
        (np.ones(3), "needs at least 4 samples; got 3"),
        (np.array([1.0, np.nan, 2.0, 3.0]), "contains 1 NaN or infinite values"),
        # No runs: the min/max pass has no identity on an empty array (found by hypothesis).
        (np.zeros((0, 8)), r"signal 'u' has no runs: shape \(0, 8\)"),
    ],
)
def test_bad_signals_are_refused_by_name(value, match) -> None:
    with pytest.raises(SignalError, match=match):
        as_signal("u", value)


def test_bad_dt_shapes_and_constants() -> None:
    with pytest.raises(SignalError, match="dt must be positive and finite"):
        check_dt(-0.01)
    with pytest.raises(TypeError, match="dt must be a number of seconds"):
        check_dt("0.01")
    with pytest.raises(SignalError, match="same shape"):
        check_same_shape({"u": np.ones(8), "e": np.ones(9)})
    with pytest.raises(SignalError, match=r"signal 'x' is constant in run\(s\) \[1\]"):
        check_not_constant("x", np.vstack([np.arange(8.0), np.ones(8)]))
