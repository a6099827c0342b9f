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


def gravity_vector(gravity, g: float) -> np.ndarray:
    """``simulate(gravity=)``: the world gravity vector (3,), length / s^2. None gives
    (0, 0, -g) (the robot's own); else 3 finite numbers with gravity[2] < 0 (the ground is the
    plane z = 0 and pushes along +z); ParameterError naming ``gravity`` otherwise."""
    if gravity is None:
        return np.array([0.0, 0.0, -float(g)])
    g_vec = vector(gravity, 3, "gravity")
    if not g_vec[2] < 0:
        raise ParameterError(f"gravity: gravity[2] = {float(g_vec[2])!r} must be < 0 (the ground is "
                             f"z = 0 and pushes along +z)")
    return g_vec


def lock_requested(locked, qd0: np.ndarray, tau) -> bool:
    """``simulate(locked=)`` as a bool. With True (the pendulums held at a(0) relative to the
    shell), the pendulum rates qd0[5:] and the torques must be zero: ParameterError naming
    ``locked``, ``qd0`` or ``tau`` otherwise (a callable tau is refused)."""
    if not isinstance(locked, (bool, np.bool_)):
        raise ParameterError(f"locked: {locked!r} must be True or False")
    if not locked:
        return False
    qd0 = np.asarray(qd0, dtype=float)
    if np.any(qd0[5:] != 0.0):
        raise ParameterError(f"qd0: pendulum rates must be 0 with locked=True, got qd0[5:] = "
                             f"{qd0[5:].tolist()}")
    if callable(tau) or np.any(np.asarray(tau) != 0.0):
        got = "a callable" if callable(tau) else np.asarray(tau).tolist()
        raise ParameterError(f"tau: motor torques must be zero with locked=True (the lock holds "
                             f"the pendulums), got {got}")
    return True
