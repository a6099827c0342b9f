"""Velocity maps of a floating base to the paper's coordinates, for the conformance adapters.

A library's floating-base velocity is nu = [v (3), omega (3), alpha_d (4)] in one of these
representations (W: world frame, B: the shell's body frame, W_R_B its rotation, p the centre):

=========== ====================== =====================
name        v                      omega
=========== ====================== =====================
free_joint  W_v = p_dot            B_omega (MuJoCo's free joint)
mixed       W_v = p_dot            W_omega = W_R_B B_omega
body        B_v = W_R_B^T p_dot    B_omega
inertial    p_dot + p x W_omega    W_omega
=========== ====================== =====================

nu = T qd with T (10, 9) built from crossval's MuJoCo map
(:func:`crossval.foundations.conventions.paper_velocity_jacobian`) by the rotations above; the
paper's matrices follow from the library's M_lib (10, 10), bias h_lib(nu) and gravity g_lib
(both on the left-hand side, M nu_dot + h = tau)::

    M = T^T M_lib T,   bias = T^T (M_lib Tdot qd + h_lib),   G = T^T g_lib

Tdot is the closed-form time derivative: W_R_B_dot = W_R_B [B_omega]x.
"""

from __future__ import annotations

import numpy as np

from crossval.foundations import conventions as cv

#: the names of crossval.grading.diagnose.REPRESENTATIONS (the oracle's diagnoses), and inertial
REPRESENTATIONS = ("free_joint", "mixed", "body", "inertial")


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _blocks(rep: str, q: np.ndarray, qd: np.ndarray | None, R: float) -> tuple[np.ndarray, np.ndarray]:
    """D (10, 10) with nu_rep = D nu_free_joint, and dD/dt along qd (zeros when qd is None)."""
    W_R_B = cv.euler_zxz_to_matrix(*q[:3])
    qd = np.zeros(9) if qd is None else qd
    B_omega = cv.euler_rates_to_body_omega_matrix(q[1], q[2]) @ qd[:3]
    R_dot = W_R_B @ _skew(B_omega)
    D, Dd = np.eye(10), np.zeros((10, 10))
    if rep == "mixed":
        D[3:6, 3:6], Dd[3:6, 3:6] = W_R_B, R_dot
    elif rep == "body":
        D[0:3, 0:3], Dd[0:3, 0:3] = W_R_B.T, R_dot.T
    elif rep == "inertial":
        p = np.array([q[3], q[4], R])
        p_dot = np.array([qd[3], qd[4], 0.0])
        D[3:6, 3:6], Dd[3:6, 3:6] = W_R_B, R_dot
        D[0:3, 3:6] = _skew(p) @ W_R_B
        Dd[0:3, 3:6] = _skew(p_dot) @ W_R_B + _skew(p) @ R_dot
    elif rep != "free_joint":
        raise ValueError(f"unknown representation {rep!r}; known: {', '.join(REPRESENTATIONS)}")
    return D, Dd


def velocity_map(rep: str, q, R: float) -> np.ndarray:
    """T (10, 9): nu_rep = T qd; R is the shell radius (the centre's height)."""
    q = np.asarray(q, dtype=float)
    return _blocks(rep, q, None, R)[0] @ cv.paper_velocity_jacobian(q)


def velocity_map_dot(rep: str, q, qd, R: float) -> np.ndarray:
    """dT/dt (10, 9) along qd."""
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    D, Dd = _blocks(rep, q, qd, R)
    return Dd @ cv.paper_velocity_jacobian(q) + D @ cv.paper_velocity_jacobian_dot(q, qd)


def base_pose(q, R: float) -> np.ndarray:
    """The shell's homogeneous transform W_H_B (4, 4): W_R_B of the z-x'-z'' angles, the centre
    at (x, y, R)."""
    q = np.asarray(q, dtype=float)
    H = np.eye(4)
    H[:3, :3] = cv.euler_zxz_to_matrix(*q[:3])
    H[:3, 3] = [q[3], q[4], R]
    return H


def to_paper(rep: str, q, qd, R: float, M_lib, h_lib, g_lib):
    """(M, bias, G) in paper coordinates from a library's floating-base quantities in ``rep``
    (velocity order [v, omega, alpha_d]); ``qd`` None: M and G only (bias None)."""
    T = velocity_map(rep, q, R)
    M = T.T @ M_lib @ T
    G = None if g_lib is None else T.T @ g_lib
    if qd is None or h_lib is None:
        return M, None, G
    return M, T.T @ (M_lib @ velocity_map_dot(rep, q, qd, R) @ qd + h_lib), G


def frame_twist_to_world(rep: str, H: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A frame's twist rows J (6, n) in ``rep`` ([v; omega] of a frame at W_H_B = H, as the
    representation defines them for the base) -> (J_p (3, n), J_omega (3, n)): the world-frame
    velocity of the frame's origin p and its world angular velocity."""
    R_, p = H[:3, :3], H[:3, 3]
    v, w = np.asarray(J[:3]), np.asarray(J[3:6])
    if rep == "mixed":
        return v, w
    if rep == "body":
        return R_ @ v, R_ @ w
    if rep == "inertial":  # v = p_dot + p x omega
        return v - _skew(p) @ w, w
    raise ValueError(f"frame twists in {rep!r} are not converted; known: mixed, body, inertial")


def contact_rows(J_p: np.ndarray, J_omega: np.ndarray, R: float) -> np.ndarray:
    """The ground contact point's world velocity rows (3, n) of a shell of radius R centred at
    the frame's origin: v_c = p_dot + omega x (0, 0, -R)."""
    return J_p - _skew(np.array([0.0, 0.0, -R])) @ J_omega
