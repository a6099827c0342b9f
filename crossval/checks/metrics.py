"""Distances between models: matrices, energies, trajectories, contact quality.

Every function is pure (arrays in, numbers out). Trajectories compared with each other must share
their time grid (all crossval simulators sample linspace(0, t_end, n_samples)).
"""

from __future__ import annotations

import numpy as np

from crossval.foundations.conventions import euler_zxz_to_matrix, geodesic_angle, wrap_angle
from crossval.foundations.params import RobotParams
from crossval.foundations.trajectory import (  # noqa: F401 (LIFT_OFF_HEIGHT: the rule's constant)
    LIFT_OFF_HEIGHT,
    Trajectory,
    lift_off_by_height,
)


def matrix_distance(A: np.ndarray, B: np.ndarray) -> dict[str, float]:
    """{"rel_fro": |A - B|_F / |B|_F, "max_abs": max |A - B|} (B is the reference)."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    if A.shape != B.shape:
        raise ValueError(f"matrix_distance: shapes {A.shape} and {B.shape} differ")
    diff = A - B
    ref = float(np.linalg.norm(B))
    return {"rel_fro": float(np.linalg.norm(diff)) / (ref if ref > 0 else 1.0),
            "max_abs": float(np.max(np.abs(diff)))}


def relative_error(kind: str, value: np.ndarray, ref: np.ndarray, gravity_ref: np.ndarray,
                   params: RobotParams) -> float:
    """The one definition of the matrix-check errors (engines, oracle and sweep alike):

    * ``mass_matrix``: |M - M_ref|_F / |M_ref|_F;
    * ``bias`` (b = V + G): |b - b_ref| / (|b_ref| + |G_ref|);
    * ``gravity``: |G - G_ref| / (|G_ref| + m g r_p) (the offset, one bob's largest gravity
      moment, keeps the error meaningful where G is nearly 0).

    ``gravity_ref`` is G_ref at the same configuration (used by ``bias``).
    """
    value, ref = np.asarray(value, dtype=float), np.asarray(ref, dtype=float)
    if value.shape != ref.shape:
        raise ValueError(f"{kind}: shape {value.shape}, expected {ref.shape}")
    diff = float(np.linalg.norm(value - ref))
    if kind == "mass_matrix":
        return diff / float(np.linalg.norm(ref))
    if kind == "bias":
        return diff / (float(np.linalg.norm(ref)) + float(np.linalg.norm(gravity_ref)))
    if kind == "gravity":
        return diff / (float(np.linalg.norm(ref)) + params.m * params.g * params.r_p)
    raise ValueError(f"relative_error: unknown kind {kind!r}")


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
    # NaN when an Euler angle is not finite (no rotation: math.cos(inf) raises, NaN reads as pi)
    finite = np.all(np.isfinite(qa[:, :3])) and np.all(np.isfinite(qb[:, :3]))
    orient = max(geodesic_angle(euler_zxz_to_matrix(*x[:3]), euler_zxz_to_matrix(*y[:3]))
                 for x, y in zip(qa, qb)) if finite else np.nan
    dq = qa - qb
    dq[:, :3] = wrap_angle(dq[:, :3])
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
    """Deepest sinking of the shell into the ground, R - min height (length, >= 0; NaN when a
    height is NaN or infinite, which must fail the check rather than read as 0)."""
    height = traj.height[slice(0, until)]
    if not np.all(np.isfinite(height)):
        return np.nan
    return max(0.0, params.R - float(np.min(height)))


def lift_off_time(traj: Trajectory, params: RobotParams, by: str = "normal_force") -> float | None:
    """First time the robot leaves the ground, None if it never does. ``by`` (an engine's
    ``capabilities.lift_off_by``): "normal_force", the first sample with N < 0, or N = 0 after
    contact (exact, bilateral models go negative; a one-sided contact clamps at 0); "height", the centre rising above R (1 + LIFT_OFF_HEIGHT) (contact engines)
    (:func:`crossval.foundations.trajectory.lift_off_by_force`, ``lift_off_by_height``)."""
    if by == "normal_force":
        return traj.lift_off_time
    if by != "height":
        raise ValueError(f"lift_off_time: by must be 'normal_force' or 'height', not {by!r}")
    return lift_off_by_height(traj.t, traj.height, params.R)


def samples_before(traj: Trajectory, t: float | None) -> int | None:
    """Number of samples strictly before time t (None = all)."""
    return None if t is None else int(np.searchsorted(traj.t, t, side="left"))
