"""Conventions: every map and its inverse round-trip; derivatives match finite differences."""

import math

import numpy as np
import pytest

from crossval.checks.tolerances import bound
from crossval.errors import SingularConfiguration
from crossval.foundations import conventions as C
from tests.conftest import random_paper_q

EXACT = bound("conventions_roundtrip")
FD = bound("conventions_finite_difference")
N = 200


def _skew_to_vec(W):
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


def test_euler_matrix_roundtrip(rng):
    for _ in range(N):
        e = np.array([rng.uniform(-math.pi, math.pi), rng.uniform(0.01, math.pi - 0.01),
                      rng.uniform(-math.pi, math.pi)])
        back = C.matrix_to_euler_zxz(C.euler_zxz_to_matrix(*e))
        assert np.max(np.abs(back - e)) < 1e-9  # atan2/acos conditioning near the ends
        R = C.euler_zxz_to_matrix(*e)
        assert np.max(np.abs(R.T @ R - np.eye(3))) < EXACT and abs(np.linalg.det(R) - 1) < EXACT


def test_euler_order_is_z_x_z_intrinsic():
    # Rz(phi) Rx(theta) Rz(psi) applied to e_z: the body z axis is (s_phi s_th, -c_phi s_th, c_th)
    phi, th, psi = 0.3, 1.1, -0.7
    z_body = C.euler_zxz_to_matrix(phi, th, psi)[:, 2]
    expect = [math.sin(phi) * math.sin(th), -math.cos(phi) * math.sin(th), math.cos(th)]
    assert np.max(np.abs(z_body - expect)) < EXACT


def test_quaternion_roundtrip(rng):
    for _ in range(N):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q = q if q[0] >= 0 else -q
        R = C.quat_wxyz_to_matrix(q)
        assert np.max(np.abs(C.matrix_to_quat_wxyz(R) - q)) < EXACT
        assert np.max(np.abs(C.xyzw_to_wxyz(C.wxyz_to_xyzw(q)) - q)) == 0.0


def test_quaternion_order_is_scalar_first():
    # rotation of pi/2 about z: (w, x, y, z) = (cos pi/4, 0, 0, sin pi/4)
    q = np.array([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])
    assert np.max(np.abs(C.quat_wxyz_to_matrix(q) - C.rot_z(math.pi / 2))) < EXACT
    assert np.array_equal(C.wxyz_to_xyzw(q), [0.0, 0.0, q[3], q[0]])


def test_omega_maps_against_finite_differences(rng):
    h = 1e-6
    for _ in range(50):
        e = np.array([rng.uniform(-3, 3), rng.uniform(0.2, 2.9), rng.uniform(-3, 3)])
        ed = rng.normal(size=3)
        R = C.euler_zxz_to_matrix(*e)
        Rd = (C.euler_zxz_to_matrix(*(e + h * ed)) - C.euler_zxz_to_matrix(*(e - h * ed))) / (2 * h)
        B_w = C.euler_rates_to_body_omega_matrix(e[1], e[2]) @ ed
        W_w = C.euler_rates_to_world_omega_matrix(e[0], e[1]) @ ed
        assert np.max(np.abs(_skew_to_vec(R.T @ Rd) - B_w)) < FD
        assert np.max(np.abs(_skew_to_vec(Rd @ R.T) - W_w)) < FD
        assert np.max(np.abs(R @ B_w - W_w)) < EXACT * 10
        back = C.body_omega_to_euler_rates(e[1], e[2], B_w)
        assert np.max(np.abs(back - ed)) < 1e-11


def test_paper_floating_roundtrip(rng):
    for _ in range(N):
        q = random_paper_q(rng)
        qd = rng.normal(size=9)
        f = C.paper_to_floating(q, qd, R=1.0)
        assert abs(f["W_p"][2] - 1.0) == 0.0 and f["W_v"][2] == 0.0
        assert np.max(np.abs(f["W_R_B"].T @ f["W_v"] - f["B_v"])) < EXACT
        q2, qd2 = C.floating_to_paper(f["W_p"], f["W_R_B"], f["W_v"], f["B_omega"], f["alpha"], f["alpha_d"])
        assert np.max(np.abs(C.unwrap_to(q2[:3], q[:3]) - q[:3])) < 1e-9
        assert np.max(np.abs(q2[3:] - q[3:])) == 0.0
        assert np.max(np.abs(qd2 - qd)) < 1e-9


def test_velocity_jacobian_and_its_derivative(rng):
    h = 1e-6
    for _ in range(50):
        q = random_paper_q(rng)
        qd = rng.normal(size=9)
        T = C.paper_velocity_jacobian(q)
        f = C.paper_to_floating(q, qd, R=1.0)
        nu = np.concatenate([f["W_v"], f["B_omega"], f["alpha_d"]])
        assert np.max(np.abs(T @ qd - nu)) < EXACT
        Td_fd = (C.paper_velocity_jacobian(q + h * qd) - C.paper_velocity_jacobian(q - h * qd)) / (2 * h)
        assert np.max(np.abs(C.paper_velocity_jacobian_dot(q, qd) - Td_fd)) < FD


@pytest.mark.parametrize("theta", [0.0, 1e-9, math.pi, math.pi - 1e-8])
def test_gimbal_lock_raises(theta):
    R = C.euler_zxz_to_matrix(0.2, theta, 0.3)
    with pytest.raises(SingularConfiguration, match="gimbal lock"):
        C.matrix_to_euler_zxz(R, where="t = 1.5 s")
    with pytest.raises(SingularConfiguration, match=r"t = 1\.5 s: theta"):
        C.body_omega_to_euler_rates(theta, 0.3, np.ones(3), where="t = 1.5 s")


def test_geodesic_angle():
    assert C.geodesic_angle(np.eye(3), C.rot_x(0.25)) == pytest.approx(0.25, abs=1e-15)
    assert C.geodesic_angle(C.rot_z(1.0), C.rot_z(1.0)) == 0.0
