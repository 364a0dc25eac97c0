"""Strict JSON: what the project writes parses with a parser that refuses NaN and Infinity."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from identification.jsonio import dumps, float_or_nan, to_jsonable


def _strict(text: str) -> object:
    def refuse(name: str) -> None:
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def test_non_finite_numbers_become_null_and_read_back_as_nan() -> None:
    data = {"a": np.array([1.0, np.nan, np.inf, -np.inf]), "b": np.float32(-np.inf), "c": 2}
    parsed = _strict(dumps(data))
    assert parsed == {"a": [1.0, None, None, None], "b": None, "c": 2}
    assert math.isnan(float_or_nan(parsed["b"]))
    assert float_or_nan(parsed["c"]) == 2.0


def test_complex_arrays_numpy_scalars_and_nesting() -> None:
    h = np.array([[1 + 2j, 3 - 4j]])
    out = to_jsonable({"H": h, "n": np.int64(3), "ok": np.bool_(True), "t": (1, 2)})
    assert out == {"H": {"re": [[1.0, 3.0]], "im": [[2.0, -4.0]]}, "n": 3, "ok": True, "t": [1, 2]}
    assert isinstance(out["n"], int) and isinstance(out["ok"], bool)


def test_unknown_types_are_a_bug_not_silently_stringified() -> None:
    with pytest.raises(TypeError, match="cannot write object as JSON"):
        dumps({"x": object()})
