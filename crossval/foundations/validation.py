"""Argument checks shared by every public function (one message style: the argument named)."""

from __future__ import annotations

import numpy as np

from crossval.errors import ParameterError


def vector(value, n: int, name: str) -> np.ndarray:
    """``value`` as a finite float array of shape (n,); ParameterError naming ``name`` otherwise."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected {n} numbers, got {value!r}") from None
    if arr.shape != (n,):
        raise ParameterError(f"{name}: expected shape ({n},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name}: contains NaN or inf: {arr.tolist()}")
    return arr


def positive_time(t_end, name: str = "t_end") -> float:
    """A finite number > 0 (not a bool)."""
    if isinstance(t_end, bool) or not isinstance(t_end, (int, float, np.floating, np.integer)) or not (
            np.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"{name}: {t_end!r} must be a finite number > 0")
    return float(t_end)
