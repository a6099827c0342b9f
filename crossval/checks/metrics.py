"""Distances between models: matrices, energies, trajectories, contact quality.

Every function is pure (arrays in, numbers out). Trajectories compared with each other must share
their time grid (all crossval simulators sample linspace(0, t_end, n_samples)).
"""

from __future__ import annotations

import numpy as np

from crossval.foundations.conventions import euler_zxz_to_matrix, geodesic_angle
from crossval.foundations.params import RobotParams
from crossval.foundations.trajectory import Trajectory


def matrix_distance(A: np.ndarray, B: np.ndarray) -> dict[str, float]:
    """{"rel_fro": |A - B|_F / |B|_F, "max_abs": max |A - B|} (B is the reference)."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    if A.shape != B.shape:
        raise ValueError(f"matrix_distance: shapes {A.shape} and {B.shape} differ")
    diff = A - B
    ref = float(np.linalg.norm(B))
    return {"rel_fro": float(np.linalg.norm(diff)) / (ref if ref > 0 else 1.0),
            "max_abs": float(np.max(np.abs(diff)))}


def energy_scale(params: RobotParams, traj: Trajectory) -> float:
    """The energy unit drift is measured in: (M + 4m) g R (lifting the robot by its radius)
    plus the largest |applied work| (torque cases pump energy in). Independent of where each
    model puts the zero of potential energy."""
    return params.total_mass * params.g * params.R + float(np.max(np.abs(traj.work)))


def energy_drift(traj: Trajectory, params: RobotParams, until: int | None = None) -> float:
    """max_t |E(t) - E(0) - W(t)| / energy_scale over samples [0, until)."""
    sl = slice(0, until)
    err = np.abs(traj.energy[sl] - traj.energy[0] - traj.work[sl])
    return float(np.max(err)) / energy_scale(params, traj)


def _check_grid(a: Trajectory, b: Trajectory) -> None:
    if a.t.shape != b.t.shape or np.max(np.abs(a.t - b.t)) > 1e-9 * max(1.0, a.t[-1]):
        raise ValueError(f"trajectories {a.source!r} and {b.source!r} have different time grids")


def trajectory_distance(a: Trajectory, b: Trajectory, until: int | None = None) -> dict[str, float]:
    """Distances of a from the reference b over samples [0, until), each the max over time:

    * ``path``: contact-point path in the plane, |(x, y)_a - (x, y)_b| (length);
    * ``orientation``: geodesic angle between W_R_B's (rad), free of Euler singularities;
    * ``pendulum``: max |a_i| difference (rad);
    * ``state``: max over every paper coordinate (rad, length); Euler angles compared modulo 2 pi;
    * ``velocity``: max over every paper velocity (near gimbal lock Euler rates are ill-conditioned:
      prefer ``orientation`` and ``path`` there).
    """
    _check_grid(a, b)
    sl = slice(0, until)
    qa, qb = a.q[sl], b.q[sl]
    path = float(np.max(np.hypot(qa[:, 3] - qb[:, 3], qa[:, 4] - qb[:, 4])))
    orient = max(geodesic_angle(euler_zxz_to_matrix(*x[:3]), euler_zxz_to_matrix(*y[:3]))
                 for x, y in zip(qa, qb))
    dq = qa - qb
    dq[:, :3] = (dq[:, :3] + np.pi) % (2 * np.pi) - np.pi
    return {
        "path": path,
        "orientation": float(orient),
        "pendulum": float(np.max(np.abs(dq[:, 5:]))),
        "state": float(np.max(np.abs(dq))),
        "velocity": float(np.max(np.abs(a.qd[sl] - b.qd[sl]))),
    }


def error_vs_time(a: Trajectory, b: Trajectory) -> np.ndarray:
    """(N,) contact-path distance |(x, y)_a - (x, y)_b| per sample (for log-scale plots)."""
    _check_grid(a, b)
    return np.hypot(a.q[:, 3] - b.q[:, 3], a.q[:, 4] - b.q[:, 4])


def slip_speed(traj: Trajectory, until: int | None = None) -> float:
    """Largest no-slip residual |(xd - R W_w_y, yd + R W_w_x)| (speed units)."""
    return float(np.max(traj.constraint_residual[slice(0, until)]))


def penetration(traj: Trajectory, params: RobotParams, until: int | None = None) -> float:
    """Deepest sinking of the shell into the ground, R - min height (length, >= 0)."""
    return max(0.0, params.R - float(np.min(traj.height[slice(0, until)])))


#: Relative height above R at which a contact engine's shell counts as off the ground.
LIFT_OFF_HEIGHT = 1e-5


def lift_off_time(traj: Trajectory, params: RobotParams) -> float | None:
    """First time the robot leaves the ground: N < 0 for the exact (bilateral) models, the
    centre rising above R (1 + LIFT_OFF_HEIGHT) for contact engines. None if it never does."""
    if traj.source in ("lagrangian", "pinocchio"):
        return traj.lift_off_time
    idx = np.flatnonzero(traj.height > params.R * (1.0 + LIFT_OFF_HEIGHT))
    return float(traj.t[idx[0]]) if idx.size else None


def samples_before(traj: Trajectory, t: float | None) -> int | None:
    """Number of samples strictly before time t (None = all)."""
    return None if t is None else int(np.searchsorted(traj.t, t, side="left"))
