"""The oracle's reference data, computed from the exact Lagrangian (:mod:`crossval.lagrangian`).

Configurations (fixed, documented; :data:`CONFIGURATIONS`), each a named (q, qd) pair:

* ``paper_pose``: the rest pose PAPER_POSE = [0, pi/2, 0, 0, 0, 0, 0, 0, 0] with the paper's
  free-response velocity (psi_d = -2 pi, x_d = 2 pi);
* ``paper_pose_at_rest``: PAPER_POSE, qd = 0 (bias = gravity);
* ``pendulums_zero``: all a_i = 0 (the tetrahedrally symmetric pendulum set) at a generic
  orientation;
* ``pendulums_equal``: all a_i = 2 pi / 3 (again symmetric under the tetrahedral rotations);
* ``near_singular_low`` / ``near_singular_high``: theta = 0.05 and pi - 0.05 (cond(M) ~ 2e3,
  close to the gimbal lock of the z-x-z angles);
* ``random_00`` .. ``random_11``: :func:`crossval.foundations.sampling.random_configurations` (12, seed 20161).

Velocities qd of the named ones (except the two paper poses) are seeded normal draws
(``numpy.random.default_rng(20162)``). ``quick`` uses the six named ones and four random ones.

Trajectories are sampled on t_k = k / 100 s (every 0.01 s). The *check horizon* of a scenario is
the samples before the first one where the reference's normal force falls below
0.1 (M + 4 m) g (``crossval.checks.trajectories.MIN_NORMAL_FRACTION``): contact-safe scenarios over their
whole horizon, the paper's free and single-torque runs until just before lift-off (compliant
contacts separate slightly early). The export holds every sample before lift-off (N >= 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from crossval import lagrangian
from crossval.checks.matrices import DEFAULT_SEED
from crossval.checks.trajectories import MIN_NORMAL_FRACTION
from crossval.foundations.conventions import (
    euler_rates_to_body_omega_matrix,
    euler_rates_to_world_omega_matrix,
    paper_velocity_jacobian,
)
from crossval.foundations.params import PAPER, RobotParams, bob_positions, motor_axes
from crossval.foundations.sampling import random_configurations
from crossval.foundations.scenarios import PAPER_POSE, SCENARIOS, get_scenario

#: The version of the oracle's data (the exported files and the reports' JSON). 2: any robot
#: (params), per-scenario verification record.
DATA_VERSION = 2
#: Sample spacing of every reference trajectory (s).
SAMPLE_DT = 0.01
#: Horizon cap of ``quick`` checks (s).
QUICK_HORIZON = 0.5
COORDINATES = ("phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4")
ANGLE_INDEX = (0, 1, 2, 5, 6, 7, 8)
UNITS = {"phi": "rad", "theta": "rad", "psi": "rad", "x": "R", "y": "R", "a1": "rad",
         "a2": "rad", "a3": "rad", "a4": "rad"}


@dataclass(frozen=True)
class Configuration:
    name: str
    q: np.ndarray
    qd: np.ndarray
    note: str


def _configurations() -> tuple[Configuration, ...]:
    rng = np.random.default_rng(DEFAULT_SEED + 1)
    free_qd = SCENARIOS["paper_free"].qd0.copy()
    generic = np.array([0.3, 1.1, -0.7, 0.5, -0.2])
    out = [
        Configuration("paper_pose", PAPER_POSE.copy(), free_qd,
                      "rest pose PAPER_POSE, paper free-response velocity"),
        Configuration("paper_pose_at_rest", PAPER_POSE.copy(), np.zeros(9),
                      "rest pose PAPER_POSE at rest (bias = gravity)"),
        Configuration("pendulums_zero", np.concatenate([generic, np.zeros(4)]),
                      rng.normal(size=9), "all a_i = 0 (tetrahedrally symmetric)"),
        Configuration("pendulums_equal", np.concatenate([generic, np.full(4, 2 * math.pi / 3)]),
                      rng.normal(size=9), "all a_i = 2 pi / 3 (tetrahedrally symmetric)"),
        Configuration("near_singular_low",
                      np.array([0.4, 0.05, -1.2, 0.1, 0.2, 0.5, -0.3, 1.0, 2.0]),
                      rng.normal(size=9), "theta = 0.05, near gimbal lock"),
        Configuration("near_singular_high",
                      np.array([-0.8, math.pi - 0.05, 2.1, -0.3, 0.4, -1.5, 0.7, 0.2, -2.4]),
                      rng.normal(size=9), "theta = pi - 0.05, near gimbal lock"),
    ]
    for k, (q, qd) in enumerate(random_configurations(12, DEFAULT_SEED)):
        out.append(Configuration(f"random_{k:02d}", q, qd,
                                 f"crossval.foundations.sampling.random_configurations(12, {DEFAULT_SEED})[{k}]"))
    for c in out:
        c.q.setflags(write=False)
        c.qd.setflags(write=False)
    return tuple(out)


CONFIGURATIONS = _configurations()
N_NAMED = 6


def configurations(quick: bool = False) -> tuple[Configuration, ...]:
    return CONFIGURATIONS[:N_NAMED + 4] if quick else CONFIGURATIONS


def describe_q(q) -> str:
    return "q = [" + ", ".join(f"{v:.4g}" for v in q) + "]"


# -- exact terms ------------------------------------------------------------------------------
def bias(q, qd, params: RobotParams = PAPER, variant: str = "corrected") -> np.ndarray:
    return lagrangian.coriolis(q, qd, params, variant) + lagrangian.gravity(q, params)


def free_mass_matrix(q, params: RobotParams = PAPER) -> np.ndarray:
    """Free-body M (10, 10) in the velocity order nu = [W_v, B_omega, a_d] (MuJoCo's), from the
    parameters: shell M, I_s; point bobs m at B_p_i with isotropic inertia I_b.

    Bob i moves with B_v_i = W_R_B^T W_v + B_omega x p_i + (u_i x p_i) a_i_dot and turns with
    B_omega + u_i a_i_dot; T^T M_free T is the paper M (tested to 1e-14)."""
    from crossval.foundations.conventions import euler_zxz_to_matrix

    q = np.asarray(q, dtype=float)
    W_R_B = euler_zxz_to_matrix(*q[:3])
    p = bob_positions(params, q[5:])
    u = motor_axes()
    M = np.zeros((10, 10))
    M[:3, :3] = params.M * np.eye(3)
    M[3:6, 3:6] = params.I_s * np.eye(3)
    for i in range(4):
        J = np.zeros((3, 10))
        J[:, :3] = W_R_B.T
        px = np.array([[0.0, -p[i, 2], p[i, 1]], [p[i, 2], 0.0, -p[i, 0]], [-p[i, 1], p[i, 0], 0.0]])
        J[:, 3:6] = -px
        J[:, 6 + i] = np.cross(u[i], p[i])
        Jw = np.zeros((3, 10))
        Jw[:, 3:6] = np.eye(3)
        Jw[:, 6 + i] = u[i]
        M += params.m * J.T @ J + params.bob_inertia * Jw.T @ Jw
    return M


def world_omega_jacobian(q) -> np.ndarray:
    """T with E_W (world-frame omega map) where E_B belongs: the world-vs-body mistake."""
    T = paper_velocity_jacobian(q)
    T[3:6, 0:3] = euler_rates_to_world_omega_matrix(q[0], q[1])
    return T


def mass_matrix_world_omega(q, params: RobotParams = PAPER) -> np.ndarray:
    T = world_omega_jacobian(q)
    return T.T @ free_mass_matrix(q, params) @ T


def numeric_coriolis(mass_fn, q, qd, h: float = 1e-5) -> np.ndarray:
    """V = Mdot qd - 1/2 d/dq (qd^T M qd) of an arbitrary M(q), by central differences."""
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    dM = np.empty((9, 9, 9))  # dM[l] = dM/dq_l
    for ll in range(9):
        e = np.zeros(9)
        e[ll] = h
        dM[ll] = (mass_fn(q + e) - mass_fn(q - e)) / (2 * h)
    Mdot = np.einsum("lkj,l->kj", dM, qd)
    return Mdot @ qd - 0.5 * np.einsum("kij,i,j->k", dM, qd, qd)


def constraint_world_to_body(q, A: np.ndarray) -> np.ndarray:
    """A with the Euler-rate block built on E_B where E_W belongs (body omega in the no-slip
    rows: xd = R B_omega_y instead of R W_omega_y)."""
    A = np.array(A, dtype=float)
    EW = euler_rates_to_world_omega_matrix(q[0], q[1])
    EB = euler_rates_to_body_omega_matrix(q[1], q[2])
    S = A[:, :3] @ np.linalg.inv(EW)
    A[:, :3] = S @ EB
    return A


# -- trajectories -----------------------------------------------------------------------------
def n_samples_for(t_end: float) -> int:
    return int(round(t_end / SAMPLE_DT)) + 1


def grid(n: int) -> np.ndarray:
    """t_k = k / 100 (the nearest double to k * 0.01 s)."""
    return np.arange(n) / round(1.0 / SAMPLE_DT)


@lru_cache(maxsize=32)
def reference_trajectory(name: str, t_end: float, variant: str = "corrected",
                         params: RobotParams = PAPER):
    """Lagrangian trajectory of a scenario for the robot ``params`` on the 0.01-s grid over
    [0, t_end], or until the first sample after lift-off (N < 0), where the bilateral model
    stops being the robot's and nothing is checked or exported (cached per arguments)."""
    n = n_samples_for(t_end)
    return lagrangian.simulate(name, t_end=float(grid(n)[-1]), t_eval=grid(n), variant=variant,
                               params=params, stop_at_lift_off=True)


def check_horizon(traj, params: RobotParams = PAPER) -> int:
    """Number of samples before the normal force falls below MIN_NORMAL_FRACTION weight."""
    low = np.flatnonzero(traj.normal_force < MIN_NORMAL_FRACTION * params.total_mass * params.g)
    return int(low[0]) if low.size else len(traj.t)


def export_horizon(traj) -> int:
    """Number of samples before lift-off (first N < 0)."""
    low = np.flatnonzero(traj.normal_force < 0.0)
    return int(low[0]) if low.size else len(traj.t)


def scenario_reference(name: str, quick: bool = False, params: RobotParams = PAPER):
    """(trajectory, n_check): the reference of the robot ``params`` on [0, t_end] (quick:
    [0, min(t_end, 0.5 s)]) and the number of its samples the checks use."""
    sc = get_scenario(name)
    t_end = min(sc.t_end, QUICK_HORIZON) if quick else sc.t_end
    tr = reference_trajectory(sc.name, float(t_end), params=params)
    return tr, check_horizon(tr, params)


SCENARIO_NAMES = tuple(SCENARIOS)
