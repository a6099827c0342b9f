"""Coordinate conventions: the only place where frames, quaternion orders and velocity maps live.

Paper coordinates (paper Eq. 7), used by every public API of crossval::

    q  = [phi, theta, psi, x, y, a1, a2, a3, a4]        (rad, length)
    qd = d/dt q

* World frame W: z up, gravity along -z, ground plane z = 0; the shell centre is at height R.
* Body frame B: origin at the shell centre, orientation by z-x'-z'' intrinsic Euler angles::

      W_R_B = Rz(phi) Rx(theta) Rz(psi)

* Angular velocity of the shell (paper Eq. 11-12), with e = (phi_d, theta_d, psi_d)::

      W_omega = E_W(phi, theta) e,   E_W = [[0,  c_phi,  s_phi s_th],
                                            [0,  s_phi, -c_phi s_th],
                                            [1,  0,      c_th      ]]
      B_omega = E_B(theta, psi) e,   E_B = [[s_psi s_th,  c_psi, 0],
                                            [c_psi s_th, -s_psi, 0],
                                            [c_th,        0,     1]]

  and W_omega = W_R_B B_omega. Both maps are singular (det = -sin theta) at theta = 0 or pi:
  gimbal lock of z-x-z angles.

* Pendulum angles a_i are relative angles between the shell and pendulum i about motor axis i.

Quaternions: crossval's own functions take and return **(w, x, y, z)** (scalar first, as MuJoCo).
Pinocchio and PyBullet store **(x, y, z, w)** (scalar last); convert with :func:`wxyz_to_xyzw`
and :func:`xyzw_to_wxyz` at the adapter boundary and nowhere else.

Free-body velocity conventions of the engines (state of the shell as a floating base):

=========== ===================== =================================== =========================
engine      position               linear velocity                      angular velocity
=========== ===================== =================================== =========================
Pinocchio   [p, quat xyzw]         B frame: W_R_B^T p_dot               B frame: B_omega
MuJoCo      [p, quat wxyz]         W frame: p_dot                       B frame: B_omega
PyBullet    p, quat xyzw           W frame: p_dot (getBaseVelocity)     W frame: W_omega
=========== ===================== =================================== =========================

p is the shell centre (all our models put the base origin, and the base CoM, there).
"""

from __future__ import annotations

import math

import numpy as np

from crossval.errors import SingularConfiguration

#: Below this |sin(theta)| the z-x-z Euler maps are treated as singular (gimbal lock).
GIMBAL_LOCK_SIN = 1e-6

NQ_PAPER = 9


# -- elementary rotations ---------------------------------------------------------------------
def rot_x(a: float) -> np.ndarray:
    """Rotation by a (rad) about x, 3x3."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Rotation by a (rad) about y, 3x3."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """Rotation by a (rad) about z, 3x3."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# -- Euler z-x-z ------------------------------------------------------------------------------
def euler_zxz_to_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """W_R_B = Rz(phi) Rx(theta) Rz(psi)."""
    return rot_z(phi) @ rot_x(theta) @ rot_z(psi)


def matrix_to_euler_zxz(W_R_B: np.ndarray, *, where: str = "") -> np.ndarray:
    """(phi, theta, psi) with theta in (0, pi) from W_R_B = Rz(phi) Rx(theta) Rz(psi).

    With R = W_R_B: cos theta = R[2,2], (s_phi s_th, -c_phi s_th) = (R[0,2], R[1,2]),
    (s_th s_psi, s_th c_psi) = (R[2,0], R[2,1]). Raises SingularConfiguration when
    |sin theta| < GIMBAL_LOCK_SIN, where phi and psi are not separable.
    """
    R = np.asarray(W_R_B, dtype=float)
    c_th = float(np.clip(R[2, 2], -1.0, 1.0))
    s_th = math.hypot(R[0, 2], R[1, 2])
    if s_th < GIMBAL_LOCK_SIN:
        raise SingularConfiguration(
            f"{where + ': ' if where else ''}theta = {math.atan2(s_th, c_th):.3e} rad is at "
            f"gimbal lock of the z-x-z Euler angles (|sin theta| < {GIMBAL_LOCK_SIN:g})"
        )
    theta = math.atan2(s_th, c_th)
    phi = math.atan2(R[0, 2], -R[1, 2])
    psi = math.atan2(R[2, 0], R[2, 1])
    return np.array([phi, theta, psi])


def euler_rates_to_world_omega_matrix(phi: float, theta: float) -> np.ndarray:
    """E_W with W_omega = E_W (phi_d, theta_d, psi_d) (paper Eq. 11)."""
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    return np.array([[0.0, cf, sf * st], [0.0, sf, -cf * st], [1.0, 0.0, ct]])


def euler_rates_to_body_omega_matrix(theta: float, psi: float) -> np.ndarray:
    """E_B with B_omega = E_B (phi_d, theta_d, psi_d) (paper Eq. 12)."""
    cp, sp, ct, st = math.cos(psi), math.sin(psi), math.cos(theta), math.sin(theta)
    return np.array([[sp * st, cp, 0.0], [cp * st, -sp, 0.0], [ct, 0.0, 1.0]])


def check_not_gimbal_locked(theta: float, *, where: str = "") -> None:
    """Raise SingularConfiguration when |sin theta| < GIMBAL_LOCK_SIN."""
    if not math.isfinite(theta) or abs(math.sin(theta)) < GIMBAL_LOCK_SIN:
        raise SingularConfiguration(
            f"{where + ': ' if where else ''}theta = {theta:.6g} rad is at gimbal lock of the "
            f"z-x-z Euler angles (|sin theta| < {GIMBAL_LOCK_SIN:g})"
        )


def body_omega_to_euler_rates(theta: float, psi: float, B_omega: np.ndarray, *, where: str = "") -> np.ndarray:
    """(phi_d, theta_d, psi_d) = E_B^-1 B_omega; raises SingularConfiguration at gimbal lock.

    E_B^-1 = [[ s_psi/s_th,        c_psi/s_th,       0],
              [ c_psi,            -s_psi,            0],
              [-s_psi c_th/s_th,  -c_psi c_th/s_th,  1]]
    """
    check_not_gimbal_locked(theta, where=where)
    cp, sp, ct, st = math.cos(psi), math.sin(psi), math.cos(theta), math.sin(theta)
    wx, wy, wz = np.asarray(B_omega, dtype=float)
    phid = (sp * wx + cp * wy) / st
    thd = cp * wx - sp * wy
    psd = wz - ct * phid
    return np.array([phid, thd, psd])


# -- quaternions (w, x, y, z) -----------------------------------------------------------------
def wxyz_to_xyzw(quat: np.ndarray) -> np.ndarray:
    """(w, x, y, z) -> (x, y, z, w)."""
    w, x, y, z = np.asarray(quat, dtype=float)
    return np.array([x, y, z, w])


def xyzw_to_wxyz(quat: np.ndarray) -> np.ndarray:
    """(x, y, z, w) -> (w, x, y, z)."""
    x, y, z, w = np.asarray(quat, dtype=float)
    return np.array([w, x, y, z])


def quat_wxyz_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z) (normalized first)."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) with w >= 0 of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = np.array([(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s])
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = np.array([(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s])
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = np.array([(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s])
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def geodesic_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle (rad, in [0, pi]) of the rotation R_a^T R_b: the geodesic distance on SO(3)."""
    c = (np.trace(np.asarray(R_a).T @ np.asarray(R_b)) - 1.0) / 2.0
    return float(math.acos(min(1.0, max(-1.0, c))))


# -- paper state <-> floating-base state ------------------------------------------------------
def _split(q: np.ndarray, qd: np.ndarray | None = None):
    q = np.asarray(q, dtype=float).reshape(NQ_PAPER)
    qd = None if qd is None else np.asarray(qd, dtype=float).reshape(NQ_PAPER)
    return q, qd


def paper_to_floating(q: np.ndarray, qd: np.ndarray, R: float) -> dict[str, np.ndarray]:
    """Paper (q, qd) -> floating-base quantities, frames named.

    Returns a dict with ``W_p`` (centre, at height R), ``W_R_B``, ``quat_wxyz``, ``W_v``
    (= (xd, yd, 0)), ``B_v`` (= W_R_B^T W_v), ``W_omega``, ``B_omega``, ``alpha`` (4,),
    ``alpha_d`` (4,).
    """
    q, qd = _split(q, qd)
    phi, theta, psi = q[:3]
    W_R_B = euler_zxz_to_matrix(phi, theta, psi)
    e_d = qd[:3]
    W_v = np.array([qd[3], qd[4], 0.0])
    B_omega = euler_rates_to_body_omega_matrix(theta, psi) @ e_d
    return {
        "W_p": np.array([q[3], q[4], R]),
        "W_R_B": W_R_B,
        "quat_wxyz": matrix_to_quat_wxyz(W_R_B),
        "W_v": W_v,
        "B_v": W_R_B.T @ W_v,
        "W_omega": W_R_B @ B_omega,
        "B_omega": B_omega,
        "alpha": q[5:].copy(),
        "alpha_d": qd[5:].copy(),
    }


def floating_to_paper(
    W_p: np.ndarray,
    W_R_B: np.ndarray,
    W_v: np.ndarray,
    B_omega: np.ndarray,
    alpha: np.ndarray,
    alpha_d: np.ndarray,
    *,
    where: str = "",
) -> tuple[np.ndarray, np.ndarray]:
    """Floating-base state -> paper (q, qd). The vertical components of W_p and W_v are dropped
    (the paper's model keeps the centre at height R). Raises SingularConfiguration at gimbal lock."""
    eul = matrix_to_euler_zxz(W_R_B, where=where)
    e_d = body_omega_to_euler_rates(eul[1], eul[2], B_omega, where=where)
    q = np.concatenate([eul, np.asarray(W_p, dtype=float)[:2], np.asarray(alpha, dtype=float)])
    qd = np.concatenate([e_d, np.asarray(W_v, dtype=float)[:2], np.asarray(alpha_d, dtype=float)])
    return q, qd


def paper_velocity_jacobian(q: np.ndarray) -> np.ndarray:
    """T (10x9) with nu = T qd, nu = [W_v (3), B_omega (3), alpha_d (4)]: MuJoCo's free-joint
    velocity order. Pinocchio's free-flyer velocity is blkdiag(W_R_B^T, I3, I4) nu."""
    q, _ = _split(q)
    T = np.zeros((10, 9))
    T[0, 3] = 1.0
    T[1, 4] = 1.0
    T[3:6, 0:3] = euler_rates_to_body_omega_matrix(q[1], q[2])
    T[6:10, 5:9] = np.eye(4)
    return T


def paper_velocity_jacobian_dot(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """dT/dt (10x9) along qd, for the bias map b_paper = T^T (M_free Tdot qd + b_free).

    Only the E_B block varies:  d/dt E_B = [[c_psi s_th psd + s_psi c_th thd, -s_psi psd, 0],
                                           [-s_psi s_th psd + c_psi c_th thd, -c_psi psd, 0],
                                           [-s_th thd,                          0,         0]]
    """
    q, qd = _split(q, qd)
    th, ps = q[1], q[2]
    thd, psd = qd[1], qd[2]
    cp, sp, ct, st = math.cos(ps), math.sin(ps), math.cos(th), math.sin(th)
    Td = np.zeros((10, 9))
    Td[3:6, 0:3] = np.array(
        [
            [cp * st * psd + sp * ct * thd, -sp * psd, 0.0],
            [-sp * st * psd + cp * ct * thd, -cp * psd, 0.0],
            [-st * thd, 0.0, 0.0],
        ]
    )
    return Td


def unwrap_to(angle: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Shift each angle by a multiple of 2 pi to lie within pi of reference (elementwise)."""
    angle = np.asarray(angle, dtype=float)
    return angle + 2.0 * np.pi * np.round((np.asarray(reference) - angle) / (2.0 * np.pi))


def wrap_angle(delta: np.ndarray) -> np.ndarray:
    """An angle difference mapped to [-pi, pi): (delta + pi) mod 2 pi - pi (elementwise). The one
    place where differences of Euler or pendulum angles are compared modulo 2 pi."""
    return (np.asarray(delta, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


# -- other intrinsic Euler sequences (for diagnosing a convention mix-up) ---------------------
_AXIS_ROT = {"x": rot_x, "y": rot_y, "z": rot_z}
_AXIS_UNIT = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]),
              "z": np.array([0.0, 0.0, 1.0])}


def euler_to_matrix(axes: str, a: float, b: float, c: float) -> np.ndarray:
    """W_R_B = R_axes[0](a) R_axes[1](b) R_axes[2](c) for an intrinsic sequence such as
    ``"zyx"`` (yaw-pitch-roll), ``"zyz"`` or ``"xyz"``; ``"zxz"`` is :func:`euler_zxz_to_matrix`."""
    r0, r1, r2 = (_AXIS_ROT[ax] for ax in axes)
    return r0(a) @ r1(b) @ r2(c)


def euler_rates_to_body_omega_matrix_axes(axes: str, a: float, b: float, c: float) -> np.ndarray:
    """E with B_omega = E (a_d, b_d, c_d) for W_R_B = :func:`euler_to_matrix` (axes, a, b, c):
    columns R2(c)^T R1(b)^T e0, R2(c)^T e1, e2 (e_i the unit vectors of the sequence's axes).
    For ``"zxz"`` this is E_B of :func:`euler_rates_to_body_omega_matrix` (theta = b, psi = c)."""
    e0, e1, e2 = (_AXIS_UNIT[ax] for ax in axes)
    R1 = _AXIS_ROT[axes[1]](b)
    R2 = _AXIS_ROT[axes[2]](c)
    return np.column_stack([R2.T @ R1.T @ e0, R2.T @ e1, e2])


def euler_to_zxz(axes: str, a: float, b: float, c: float, *, where: str = "") -> np.ndarray:
    """The paper's z-x-z angles (phi, theta, psi) of the orientation that the sequence ``axes``
    gives to (a, b, c); raises SingularConfiguration when that orientation is at gimbal lock of
    the z-x-z angles."""
    return matrix_to_euler_zxz(euler_to_matrix(axes, a, b, c), where=where)


# -- the floating-base state every closed-loop plant reports --------------------------------
class FloatingState:
    """The shell as a free body plus the pendulums, frames named (the closed loop's state).

    Attributes (all float arrays):
        t: time (s).
        W_p: (3,) shell centre, world frame (its height is R for the exact models, R minus the
            contact's penetration for the contact engines).
        W_R_B: (3, 3) shell orientation (body to world).
        W_v: (3,) centre velocity, world frame.
        B_omega: (3,) shell angular velocity, body frame (W_omega = W_R_B B_omega).
        alpha, alpha_d: (4,) pendulum angles relative to the shell and their rates.

    The velocity of a point fixed in the shell at body offset r_B is
    ``W_v + W_omega x (W_R_B r_B)`` (:meth:`point_velocity`). :meth:`from_paper` and
    :meth:`to_paper` map to and from the paper's (q, qd) (the vertical position and velocity
    are set to R and 0, resp. dropped).
    """

    __slots__ = ("t", "W_p", "W_R_B", "W_v", "B_omega", "alpha", "alpha_d")

    def __init__(self, t, W_p, W_R_B, W_v, B_omega, alpha, alpha_d):
        self.t = float(t)
        self.W_p = np.array(W_p, dtype=float).reshape(3)
        self.W_R_B = np.array(W_R_B, dtype=float).reshape(3, 3)
        self.W_v = np.array(W_v, dtype=float).reshape(3)
        self.B_omega = np.array(B_omega, dtype=float).reshape(3)
        self.alpha = np.array(alpha, dtype=float).reshape(4)
        self.alpha_d = np.array(alpha_d, dtype=float).reshape(4)

    @property
    def W_omega(self) -> np.ndarray:
        """(3,) angular velocity in the world frame: W_R_B B_omega."""
        return self.W_R_B @ self.B_omega

    def point_velocity(self, r_B: np.ndarray) -> np.ndarray:
        """(3,) world velocity of the shell-fixed point at body offset r_B from the centre:
        W_v + W_omega x (W_R_B r_B) = W_v + W_R_B (B_omega x r_B) (a rotation keeps cross
        products)."""
        w, r = self.B_omega, np.asarray(r_B, dtype=float)
        cross = np.array([w[1] * r[2] - w[2] * r[1], w[2] * r[0] - w[0] * r[2],
                          w[0] * r[1] - w[1] * r[0]])
        return self.W_v + self.W_R_B @ cross

    @classmethod
    def from_paper(cls, q, qd, R: float, t: float = 0.0) -> FloatingState:
        """The state of paper (q, qd): centre at height R, no vertical velocity."""
        f = paper_to_floating(q, qd, R)
        return cls(t, f["W_p"], f["W_R_B"], f["W_v"], f["B_omega"], f["alpha"], f["alpha_d"])

    def to_paper(self, *, where: str = "") -> tuple[np.ndarray, np.ndarray]:
        """Paper (q, qd) (:func:`floating_to_paper`; raises SingularConfiguration at gimbal
        lock of the z-x-z angles)."""
        return floating_to_paper(self.W_p, self.W_R_B, self.W_v, self.B_omega, self.alpha,
                                 self.alpha_d, where=where or f"t = {self.t:.6g} s")

    def __repr__(self) -> str:
        return (f"FloatingState(t={self.t:.6g}, W_p={self.W_p.tolist()}, "
                f"B_omega={self.B_omega.tolist()}, alpha={self.alpha.tolist()})")


def so3_exp(w: np.ndarray) -> np.ndarray:
    """exp([w]x) (3, 3), Rodrigues' formula (a Taylor series below |w| = 1e-8):
    I + sin|w| / |w| [w]x + (1 - cos|w|) / |w|^2 [w]x^2."""
    w = np.asarray(w, dtype=float).reshape(3)
    th = float(np.linalg.norm(w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if th < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + math.sin(th) / th * K + (1.0 - math.cos(th)) / th**2 * (K @ K)
