"""The one JSON policy of crossval's result files (results.json, sweep summaries, Table 1,
oracle data): numpy scalars and arrays become plain numbers and lists, dict keys strings, and a
non-finite float becomes its name ("inf", "-inf", "nan"). JSON has no such numbers, and writing
null instead would hide a failure (an infinite error is a verdict, not a missing value)."""

from __future__ import annotations

import json
import math

import numpy as np


def jsonable(obj):
    """A copy of ``obj`` that :func:`json.dumps` accepts with ``allow_nan=False``."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else str(x)
    return obj


def dumps(obj, **kwargs) -> str:
    """``json.dumps(jsonable(obj), allow_nan=False, **kwargs)``."""
    return json.dumps(jsonable(obj), allow_nan=False, **kwargs)


def number(value) -> float:
    """A number read back from a file written by :func:`dumps` ("inf", "-inf", "nan" included)."""
    if isinstance(value, str) and value in ("inf", "-inf", "nan"):
        return float(value)
    return float(value)
