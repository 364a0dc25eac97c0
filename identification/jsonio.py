"""Strict JSON for every result file the project writes.

One encoder: numpy scalars and arrays become numbers and lists, complex values
``{"re": ..., "im": ...}``, dataclasses with ``to_json_dict`` their dict, paths strings, and
non-finite numbers (NaN, +-inf) ``null``. The output parses with any strict JSON parser
(``json.loads(text, parse_constant=...)`` raising on ``NaN``); a reader maps ``null`` back to
NaN with :func:`float_or_nan`.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["dumps", "float_or_nan", "to_jsonable"]


def to_jsonable(obj: Any) -> Any:
    """``obj`` as plain Python (dict, list, float, int, str, bool, None), non-finite as None.

    Parameters
    ----------
    obj : Any
        Numbers, numpy scalars and arrays (real or complex), mappings, sequences, paths,
        objects with ``to_json_dict()`` and dataclasses.

    Raises
    ------
    TypeError
        For an object of another type (a bug in the caller, not a user error).
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, np.integer)) and not isinstance(obj, np.bool_):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, (complex, np.complexfloating)):
        return {"re": to_jsonable(obj.real), "im": to_jsonable(obj.imag)}
    if isinstance(obj, np.ndarray):
        if np.iscomplexobj(obj):
            return {"re": to_jsonable(obj.real), "im": to_jsonable(obj.imag)}
        if obj.ndim == 0:
            return to_jsonable(obj.item())
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "to_json_dict"):
        return to_jsonable(obj.to_json_dict())
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable(dataclasses.asdict(obj))
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


def dumps(obj: Any, *, indent: int | None = 1) -> str:
    """Strict JSON text of ``obj`` (see :func:`to_jsonable`); never ``NaN`` or ``Infinity``."""
    return json.dumps(to_jsonable(obj), indent=indent, allow_nan=False)


def float_or_nan(value: Any) -> float:
    """A number read from JSON: ``None`` (written for NaN/inf) back to NaN."""
    return math.nan if value is None else float(value)
