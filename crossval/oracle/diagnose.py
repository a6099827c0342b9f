"""Likely causes of a mismatch, found by testing hypotheses.

Each :class:`Hypothesis` is a recognisable mistake expressed as a transformation of the
reference: "the implementation reads degrees", "x and y are swapped", ... It gives what a
model with that mistake would return (M, bias, G, energy, constraint matrix, trajectory). A
failing check evaluates every applicable hypothesis with the same error measure as the check
and names those the implementation matches within the ``oracle_diagnosis`` bound (matrices) or
``oracle_diagnosis_trajectory`` (trajectories, also 100 times closer than the reference).

Recognised (each has a deliberately wrong implementation in tests/oracle_fakes.py):

* ``degrees``: angles in degrees (matrices: the reference evaluated at the angles * pi/180;
  trajectories: the angles 180/pi times the reference);
* ``omega_frame``: world vs body angular velocity (M, bias, energy: the free-body mass matrix
  mapped with E_W, Eq. 11, where E_B, Eq. 12, belongs; constraint, trajectory: body omega
  in the no-slip rows where world omega belongs);
* ``block_layout``: rows/columns in another order (translation first as for a floating base,
  or pendulums first). A *transposed* M cannot be diagnosed: M is symmetric, M^T = M;
* ``xy_swap``: x and y swapped (in and out);
* ``rolling_sign``: the rolling constraint with the sign of R flipped (xd = -R W_omega_y,
  yd = +R W_omega_x): the shell rolls the wrong way;
* ``quaternion_order``: orientation from a quaternion read in the wrong order (x, y, z, w)
  <-> (w, x, y, z) (trajectories);
* ``paper_literal``: the paper's Eq. 22-24 as printed (the bobs' rotational kinetic energy
  counted twice): ``crossval.lagrangian.mass_matrix(q, variant="paper_literal")``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from crossval import lagrangian
from crossval.foundations.conventions import (
    euler_zxz_to_matrix,
    matrix_to_euler_zxz,
    matrix_to_quat_wxyz,
    quat_wxyz_to_matrix,
)
from crossval.oracle import reference as ref

_DEG = np.ones(9)
_DEG[list(ref.ANGLE_INDEX)] = math.pi / 180.0  # q_rad = _DEG * q_read_as_degrees

_SWAP = np.array([0, 1, 2, 4, 3, 5, 6, 7, 8])
_TRANSLATION_FIRST = np.array([3, 4, 0, 1, 2, 5, 6, 7, 8])
_PENDULUMS_FIRST = np.array([5, 6, 7, 8, 0, 1, 2, 3, 4])

TEXT = {
    "degrees": "degrees vs radians: the angles (phi, theta, psi, a1..a4) look like degrees "
               "(matches the reference with angles scaled by 180/pi); use radians",
    "omega_frame_dynamics": "world vs body angular velocity: matches the free-body mass matrix "
                            "mapped with E_W (world omega, paper Eq. 11) where E_B (body omega, "
                            "Eq. 12) belongs; the bobs' velocities B_omega x p_i need B_omega",
    "omega_frame_constraint": "world vs body angular velocity: the no-slip rows use body omega "
                              "(E_B, Eq. 12) where world omega belongs: xd = R W_omega_y, "
                              "yd = -R W_omega_x (E_W, Eq. 11)",
    "translation_first": "block layout: rows/columns ordered [x, y, phi, theta, psi, a1..a4] "
                         "(translation first, floating-base style); return paper order "
                         "[phi, theta, psi, x, y, a1..a4]",
    "pendulums_first": "block layout: rows/columns ordered [a1..a4, phi, theta, psi, x, y]; "
                       "return paper order [phi, theta, psi, x, y, a1..a4]",
    "xy_swap": "x/y swapped: matches the reference with x and y exchanged",
    "rolling_sign": "sign flip in the rolling constraint: consistent with xd = -R W_omega_y, "
                    "yd = +R W_omega_x (paper Eq. 28-29 read with the wrong sign), so the shell "
                    "rolls the wrong way",
    "quaternion_order": "quaternion order: the orientation matches a quaternion read in the "
                        "wrong order ((x, y, z, w) taken as (w, x, y, z) or back); convert with "
                        "crossval.foundations.conventions.wxyz_to_xyzw / xyzw_to_wxyz",
    "paper_literal": "Eq. 22-24 double counting: matches crossval.lagrangian with "
                     "variant='paper_literal' (the bobs' rotational kinetic energy counted "
                     "twice, as printed); use the corrected kinetic energy",
}


def _perm_matrix_fn(fn, perm):
    return lambda q: fn(q)[np.ix_(perm, perm)]


@dataclass
class Hypothesis:
    name: str
    text: str
    mass_matrix: Callable | None = None
    bias: Callable | None = None
    gravity: Callable | None = None
    energy: Callable | None = None
    constraint: Callable | None = None


def _energy_of_mass(mass_fn):
    return lambda q, qd: 0.5 * qd @ mass_fn(q) @ qd + lagrangian.potential_energy(q)


def matrix_hypotheses() -> list[Hypothesis]:
    L = lagrangian
    mw = ref.mass_matrix_world_omega
    out = [
        Hypothesis("degrees", TEXT["degrees"],
                   mass_matrix=lambda q: L.mass_matrix(_DEG * q),
                   bias=lambda q, qd: ref.bias(_DEG * q, _DEG * qd),
                   gravity=lambda q: L.gravity(_DEG * q),
                   energy=lambda q, qd: L.energy(_DEG * q, _DEG * qd),
                   constraint=lambda q: L.constraint_matrix(_DEG * q)),
        Hypothesis("omega_frame", TEXT["omega_frame_dynamics"],
                   mass_matrix=mw,
                   bias=lambda q, qd: ref.numeric_coriolis(mw, q, qd) + L.gravity(q),
                   energy=_energy_of_mass(mw)),
        Hypothesis("omega_frame", TEXT["omega_frame_constraint"],
                   constraint=lambda q: ref.constraint_world_to_body(q, L.constraint_matrix(q))),
        Hypothesis("xy_swap", TEXT["xy_swap"],
                   mass_matrix=lambda q: L.mass_matrix(q[_SWAP])[np.ix_(_SWAP, _SWAP)],
                   bias=lambda q, qd: ref.bias(q[_SWAP], qd[_SWAP])[_SWAP],
                   gravity=lambda q: L.gravity(q[_SWAP])[_SWAP],
                   energy=lambda q, qd: L.energy(q[_SWAP], qd[_SWAP]),
                   constraint=lambda q: L.constraint_matrix(q[_SWAP])[:, _SWAP]),
        Hypothesis("rolling_sign", TEXT["rolling_sign"],
                   constraint=lambda q: L.constraint_matrix(q) * np.where(
                       np.arange(9) < 3, -1.0, 1.0)),
        Hypothesis("paper_literal", TEXT["paper_literal"],
                   mass_matrix=lambda q: L.mass_matrix(q, variant="paper_literal"),
                   bias=lambda q, qd: ref.bias(q, qd, variant="paper_literal"),
                   energy=lambda q, qd: L.energy(q, qd, variant="paper_literal")),
    ]
    for name, perm in (("translation_first", _TRANSLATION_FIRST),
                       ("pendulums_first", _PENDULUMS_FIRST)):
        out.append(Hypothesis(
            "block_layout", TEXT[name],
            mass_matrix=_perm_matrix_fn(L.mass_matrix, perm),
            bias=(lambda p: lambda q, qd: ref.bias(q, qd)[p])(perm),
            gravity=(lambda p: lambda q: L.gravity(q)[p])(perm),
            constraint=(lambda p: lambda q: L.constraint_matrix(q)[:, p])(perm)))
    return out


# -- trajectories ---------------------------------------------------------------------------
def euler_robust(R: np.ndarray) -> np.ndarray:
    """z-x-z angles of R; at gimbal lock (theta = 0 or pi) psi = 0 and phi takes the whole
    rotation about z (any split describes the same orientation)."""
    try:
        return matrix_to_euler_zxz(R)
    except Exception:
        theta = 0.0 if R[2, 2] > 0 else math.pi
        return np.array([math.atan2(R[1, 0], R[0, 0]), theta, 0.0])


def _reorder_orientation(Q: np.ndarray, which: str) -> np.ndarray:
    out = Q.copy()
    prev = None
    for k in range(len(Q)):
        w, x, y, z = matrix_to_quat_wxyz(euler_zxz_to_matrix(*Q[k, :3]))
        quat = np.array([x, y, z, w]) if which == "xyzw_as_wxyz" else np.array([z, w, x, y])
        e = euler_robust(quat_wxyz_to_matrix(quat))
        if prev is not None:
            e = e + 2 * np.pi * np.round((prev - e) / (2 * np.pi))
        out[k, :3] = prev = e
    return out


def trajectory_transforms() -> list[tuple[str, str, Callable[[np.ndarray], np.ndarray]]]:
    """(name, text, transform of the reference q samples (n, 9)) for cheap hypotheses."""
    def deg(Q):
        return Q / _DEG

    def swap(Q):
        return Q[:, _SWAP]

    def neg(Q):
        out = Q.copy()
        out[:, 3:5] *= -1.0
        return out

    return [
        ("degrees", TEXT["degrees"], deg),
        ("xy_swap", TEXT["xy_swap"], swap),
        ("rolling_sign", TEXT["rolling_sign"], neg),
        ("quaternion_order", TEXT["quaternion_order"],
         lambda Q: _reorder_orientation(Q, "xyzw_as_wxyz")),
        ("quaternion_order", TEXT["quaternion_order"],
         lambda Q: _reorder_orientation(Q, "wxyz_as_xyzw")),
    ]


def kinematic_signature(t: np.ndarray, Q: np.ndarray, QD: np.ndarray | None) -> dict:
    """Relative residuals of candidate no-slip constraints on the implementation's own samples:
    ``correct`` (A qd), ``rolling_sign`` (x, y columns of A negated), ``omega_frame`` (body omega
    in the no-slip rows). qd by second-order finite differences when not given."""
    Q = np.array(Q, dtype=float)
    if QD is None:
        U = Q.copy()
        U[:, list(ref.ANGLE_INDEX)] = np.unwrap(U[:, list(ref.ANGLE_INDEX)], axis=0)
        QD = np.gradient(U, t, axis=0, edge_order=2)
    res = {"correct": 0.0, "rolling_sign": 0.0, "omega_frame": 0.0}
    scale = 0.0
    flip = np.where(np.arange(9) < 3, -1.0, 1.0)
    for q, qd in zip(Q, QD):
        if abs(math.sin(q[1])) < 1e-3:
            continue
        A = lagrangian.constraint_matrix(q)
        scale = max(scale, float(np.hypot(qd[3], qd[4])), float(np.linalg.norm(A[:, :3] @ qd[:3])))
        res["correct"] = max(res["correct"], float(np.linalg.norm(A @ qd)))
        res["rolling_sign"] = max(res["rolling_sign"], float(np.linalg.norm((A * flip) @ qd)))
        res["omega_frame"] = max(res["omega_frame"],
                                 float(np.linalg.norm(ref.constraint_world_to_body(q, A) @ qd)))
    if scale <= 1e-9:
        return {k: 0.0 for k in res}
    return {k: v / scale for k, v in res.items()}


KINEMATIC_TEXT = {"rolling_sign": TEXT["rolling_sign"],
                  "omega_frame": TEXT["omega_frame_constraint"]}
