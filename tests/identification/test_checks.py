"""The shared signal checks: each bad input gets its own message, naming the signal."""

from __future__ import annotations

import re

import numpy as np
import pytest

from identification.checks import (
    SignalError,
    as_signal,
    check_dt,
    check_not_constant,
    check_same_shape,
    run_ranges,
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


def _layouts(rows: np.ndarray) -> dict[str, np.ndarray]:
    """One (runs, samples) signal in the layouts a caller can hand over."""
    runs = rows.T  # a simulation's: a view of time-major memory
    return {
        "time-major view": runs,
        "C order": np.ascontiguousarray(runs),
        "strided": runs[:, ::2],
        "broadcast row": np.broadcast_to(runs[0], runs.shape),
        "one run": runs[0],
    }


@pytest.mark.parametrize("poison", [None, np.nan, np.inf, -np.inf])
def test_run_ranges_equal_numpys_reduction_in_every_layout(poison) -> None:
    # Known answer: numpy's own min/max along the samples, exactly (min and max round
    # nothing), NaN where a run holds a NaN; the compiled pass and the fallbacks alike.
    rows = np.random.default_rng(1).standard_normal((300, 7))
    if poison is not None:
        rows[17, 3] = poison
        rows[0, 5] = poison  # the first sample, which starts the compiled pass
    for layout, arr in _layouts(rows).items():
        lo, hi = run_ranges(arr)
        np.testing.assert_array_equal(lo, arr.min(axis=-1), err_msg=layout)
        np.testing.assert_array_equal(hi, arr.max(axis=-1), err_msg=layout)


def test_the_compiled_pass_reads_a_time_major_view(monkeypatch: pytest.MonkeyPatch) -> None:
    import identification.checks as checks

    calls = []
    kernel = checks._time_major_ranges
    monkeypatch.setattr(
        checks, "_time_major_ranges", lambda *a: calls.append(a[0].shape) or kernel(*a)
    )
    run_ranges(np.zeros((50, 4)).T)
    run_ranges(np.zeros((4, 50)))  # C order: numpy's own contiguous reduction
    assert calls == [(50, 4)]


@pytest.mark.parametrize("poison", [None, np.nan])
def test_constant_runs_are_those_whose_max_equals_their_min(poison) -> None:
    # Known answer: the definition, max == min per run, in every layout; the compiled
    # check stops at the first differing sample, so constant runs late in the chunk, a run
    # that differs only at its last sample, and NaN (never equal: not constant) are probed.
    rows = np.random.default_rng(2).standard_normal((64, 9))
    rows[:, 2] = 1.5  # constant
    rows[:, 7] = 0.0
    rows[-1, 7] = 1e-300  # differs at the last sample only
    rows[:, 8] = -2.0
    if poison is not None:
        rows[:, 8] = poison  # all NaN: max != min (NaN), so not constant
    from identification.checks import _varies

    for layout, arr in _layouts(rows).items():
        want = ~(arr.max(axis=-1) == arr.min(axis=-1))
        np.testing.assert_array_equal(_varies(arr), want, err_msg=layout)
    flat = "[2]" if poison is not None else "[2, 8]"
    with pytest.raises(SignalError, match=rf"signal 'e' is constant in run\(s\) {re.escape(flat)}"):
        check_not_constant("e", rows.T)
