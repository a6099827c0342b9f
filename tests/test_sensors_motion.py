"""The closed loop's sensors (crossval.closedloop.sensors) on a body that rotates and
accelerates, against closed forms of an analytic rigid motion written here.

The unit tests of tests/test_closed_loop.py hold the orientation constant, where a reading in
the world frame instead of the body frame, or in the body frame of the previous sample, cannot
show. Here the shell's orientation is

    W_R_B(t) = exp(th1(t) [n1]x) R0 exp(th2(t) [n2]x),   th_i(t) = w_i t + b_i t^2 / 2,

(n1 a world axis, n2 a body axis, R0 a generic rotation: the axis of rotation turns in both
frames), its centre p(t) a cubic with a vertical part, and the pendulum angles quadratics that
pass +-pi. Closed forms (derived below, and checked against central finite differences of the
exact positions and rotations):

    W_omega = th1' n1 + th2' W_R_B n2,        B_omega = W_R_B^T W_omega,
    W_alpha = th1'' n1 + th2'' W_R_B n2 + th1' th2' n1 x (W_R_B n2),
    a_P     = p'' + W_alpha x (W_R_B r_B) + W_omega x (W_omega x (W_R_B r_B))

for the mounting point P = p + W_R_B r_B. The states go through the closed loop's own driver
(crossval.closedloop.loop.run_closed_loop) from a plant that reports the exact motion, so the
sensors are called exactly as for every model. Expected readings at the tick t_k:

* gyro: W_R_B(t_k)^T W_omega(t_k) (to rounding, 1e-13);
* accelerometer (the documented delta-velocity IMU of window h): W_R_B(t_k)^T (mean of a_P
  over [t_k - h, t_k] - g_W), the mean by 6-point Gauss-Legendre quadrature of the closed-form
  a_P (exact to rounding for h <= 5 ms); bound 1e-10, measured 1.4e-12 (h = 1 ms: the reading
  divides a velocity difference by h, ~1e-16 |v| / h);
* encoders and rates: the pendulum angles and their rates, not wrapped (exact);
* tracker: p(t_k) (exact).

The wrong-frame, wrong-instant and wrong-gravity readings differ from these by 4e-3 to 24,
at least 1e8 times the bounds (asserted, with a margin, on the closed forms in
test_the_motion_separates_the_mistakes_by_orders_of_magnitude).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from crossval.closedloop.loop import run_closed_loop
from crossval.closedloop.sensors import IMU_OFFSET, IMU_WINDOW, SensorSpec
from crossval.engines.base import PlantBase
from crossval.foundations.conventions import FloatingState
from crossval.foundations.params import PAPER

RATE_HZ = 100.0
T_END = 1.0
N1 = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])  # world axis
N2 = np.array([0.6, 0.7, -0.4]) / np.linalg.norm([0.6, 0.7, -0.4])  # body axis
R0 = Rotation.from_rotvec([0.4, -1.1, 0.7]).as_matrix()
W1, B1 = 1.5, 3.0   # th1' = 1.5 + 3 t rad/s
W2, B2 = -2.0, 2.5  # th2' = -2 + 2.5 t rad/s
#: p(t) = P_COEF[0] + P_COEF[1] t + P_COEF[2] t^2 + P_COEF[3] t^3 (R, per axis)
P_COEF = np.array([[0.1, -0.2, 1.0], [0.3, 0.0, 0.1], [0.4, 0.5, 0.3], [-0.2, 0.1, -0.25]])
#: a_i(t) = A_COEF[0] + A_COEF[1] t + A_COEF[2] t^2: a1 passes pi, a2 -pi, a3 pi (rad)
A_COEF = np.array([[2.8, -2.9, 0.3, 1.0], [1.5, -2.0, 4.0, 0.0], [0.5, 0.0, -1.0, -0.5]])

# Bounds: the gyro is the state's own B_omega against R^T W_omega (rounding only); the
# accelerometer divides a velocity difference by h (rounding ~1e-16 |v| / h). Measured: gyro
# 4.4e-15, accelerometer 1.4e-12 (1-ms window) and 2.9e-13 (5 ms).
GYRO_BOUND = 1e-13
ACCEL_BOUND = 1e-10


def _theta(t):
    """(th1, th1', th1'', th2, th2', th2'')."""
    return (W1 * t + 0.5 * B1 * t * t, W1 + B1 * t, B1,
            W2 * t + 0.5 * B2 * t * t, W2 + B2 * t, B2)


def rotation(t) -> np.ndarray:
    th1, _, _, th2, _, _ = _theta(t)
    return (Rotation.from_rotvec(th1 * N1).as_matrix() @ R0
            @ Rotation.from_rotvec(th2 * N2).as_matrix())


def world_omega(t) -> np.ndarray:
    _, d1, _, _, d2, _ = _theta(t)
    return d1 * N1 + d2 * rotation(t) @ N2


def body_omega(t) -> np.ndarray:
    """The same vector in body components, from the body form th1' R^T n1 + th2' n2."""
    _, d1, _, _, d2, _ = _theta(t)
    return d1 * rotation(t).T @ N1 + d2 * N2


def world_alpha(t) -> np.ndarray:
    _, d1, dd1, _, d2, dd2 = _theta(t)
    Rn2 = rotation(t) @ N2
    return dd1 * N1 + dd2 * Rn2 + d1 * d2 * np.cross(N1, Rn2)


def position(t, k=0) -> np.ndarray:
    """The k-th time derivative of p(t) (k = 0..2)."""
    powers = np.array([[1, t, t**2, t**3], [0, 1, 2 * t, 3 * t**2], [0, 0, 2, 6 * t]])[k]
    return powers @ P_COEF


def pendulums(t, k=0) -> np.ndarray:
    powers = np.array([[1, t, t**2], [0, 1, 2 * t]])[k]
    return powers @ A_COEF


def point_position(t, r_B) -> np.ndarray:
    return position(t) + rotation(t) @ r_B


def point_acceleration(t, r_B) -> np.ndarray:
    """a_P: translation, tangential alpha x r and centripetal omega x (omega x r), world."""
    r = rotation(t) @ r_B
    w = world_omega(t)
    return position(t, 2) + np.cross(world_alpha(t), r) + np.cross(w, np.cross(w, r))


_GL_X, _GL_W = np.polynomial.legendre.leggauss(6)


def mean_point_acceleration(t, h, r_B) -> np.ndarray:
    """Mean of a_P over [t - h, t] by 6-point Gauss-Legendre quadrature (exact for degree 11:
    error ~ h^12 max |a_P^(12)|, far below rounding for h <= 5 ms)."""
    nodes = t - h / 2 + (h / 2) * _GL_X
    return sum(w * point_acceleration(s, r_B) for w, s in zip(_GL_W, nodes)) / 2


def exact_state(t) -> FloatingState:
    return FloatingState(t, position(t), rotation(t), position(t, 1), body_omega(t),
                         pendulums(t), pendulums(t, 1))


class ExactMotionPlant(PlantBase):
    """A plant that ignores its torques and reports the analytic motion at its clock."""

    name = "analytic"

    def __init__(self):
        self.t = 0.0

    def advance(self, tau, duration: float) -> None:
        self.t += duration

    def state(self) -> FloatingState:
        return exact_state(self.t)


class Recorder:
    """A controller that records what it is shown and commands nothing."""

    rate_hz = RATE_HZ

    def __init__(self):
        self.seen = []

    def reset(self, params, W_R_B0) -> None:
        self.seen = []

    def __call__(self, obs):
        self.seen.append(obs)
        return np.zeros(4)


def _run(spec: SensorSpec, g_W=None):
    ctrl = Recorder()
    run = run_closed_loop(ExactMotionPlant(), ctrl, params=PAPER, W_R_B0=rotation(0.0),
                          t_end=T_END, sensors=spec, g_W=g_W)
    return run, ctrl.seen


SPECS = {
    "default IMU": (SensorSpec(), None),
    "5-ms window, other offset, tilted gravity": (
        SensorSpec(imu_offset=(-0.5, 0.4, 0.2), imu_window=5e-3), np.array([0.6, -0.4, -9.7])),
}


def _g(g_W):
    return np.array([0.0, 0.0, -PAPER.g]) if g_W is None else g_W


# -- the test's own closed forms ---------------------------------------------------------------
def test_closed_forms_are_the_derivatives_of_the_exact_motion():
    """Guards the test's algebra (a wrong closed form would make every expectation wrong):
    omega from central differences of R (step 1e-5: error ~1e-10), a_P from central second
    differences of P = p + R r_B (step 1e-4: truncation ~1e-8, rounding ~1e-8)."""
    r_B = PAPER.R * np.array(IMU_OFFSET)
    for t in np.linspace(0.0, T_END, 11):
        R = rotation(t)
        dR = (rotation(t + 1e-5) - rotation(t - 1e-5)) / 2e-5
        S = R.T @ dR  # [B_omega]x
        assert np.max(np.abs(S + S.T)) < 1e-8
        assert np.max(np.abs(np.array([S[2, 1], S[0, 2], S[1, 0]]) - body_omega(t))) < 1e-8
        assert np.max(np.abs(R @ body_omega(t) - world_omega(t))) < 1e-14
        dw = (world_omega(t + 1e-5) - world_omega(t - 1e-5)) / 2e-5
        assert np.max(np.abs(dw - world_alpha(t))) < 1e-8
        d = 1e-4
        fd = (point_position(t + d, r_B) - 2 * point_position(t, r_B)
              + point_position(t - d, r_B)) / d**2
        assert np.max(np.abs(fd - point_acceleration(t, r_B))) < 1e-6


def test_the_motion_separates_the_mistakes_by_orders_of_magnitude():
    """The motion is a useful one: at the ticks, the readings of the plausible mistakes (world
    frame, the previous sample's rotation, gravity's sign, the lever arm not rotated, the
    angular velocity of the window's start) differ from the right ones by at least 1e6 times
    the bounds (computed here from the closed forms, not from crossval)."""
    r_B = PAPER.R * np.array(IMU_OFFSET)
    h = IMU_WINDOW
    g = np.array([0.0, 0.0, -PAPER.g])
    worst = {k: 0.0 for k in ("gyro world", "gyro previous", "accel world", "accel previous",
                              "gravity sign", "arm not rotated")}
    for t in np.arange(1, 101) / RATE_HZ:
        R, Rb = rotation(t), rotation(t - h)
        f = R.T @ (mean_point_acceleration(t, h, r_B) - g)
        worst["gyro world"] = max(worst["gyro world"], np.abs(world_omega(t) - body_omega(t)).max())
        worst["gyro previous"] = max(worst["gyro previous"],
                                     np.abs(body_omega(t - h) - body_omega(t)).max())
        worst["accel world"] = max(worst["accel world"], np.abs(R @ f - f).max())
        worst["accel previous"] = max(worst["accel previous"], np.abs(Rb.T @ R @ f - f).max())
        worst["gravity sign"] = max(worst["gravity sign"], np.abs(2 * R.T @ g).max())
        # the lever arm's velocity W_omega x r_B with r_B unrotated, differenced over h
        v = [position(s, 1) + np.cross(world_omega(s), r_B) for s in (t - h, t)]
        wrong = R.T @ ((v[1] - v[0]) / h - g)
        worst["arm not rotated"] = max(worst["arm not rotated"], np.abs(wrong - f).max())
    # measured: gyro world 4.5, gyro previous 4.1e-3, accel world 23.6, accel previous 5.2e-2,
    # gravity sign 19.1, arm not rotated 4.6
    assert min(worst["gyro world"], worst["gyro previous"]) > 1e6 * GYRO_BOUND, worst
    assert min(v for k, v in worst.items() if not k.startswith("gyro")) > 1e6 * ACCEL_BOUND, worst


# -- the sensors, called by the closed loop ----------------------------------------------------
@pytest.mark.parametrize("case", SPECS)
def test_gyro_reads_the_body_angular_velocity_of_the_current_instant(case):
    """Catches a gyro in the world frame (W_omega), or the previous sample's (the window's
    start), or the loop measuring at the wrong time: gyro = W_R_B(t_k)^T W_omega(t_k)."""
    spec, g_W = SPECS[case]
    run, seen = _run(spec, g_W)
    assert len(seen) == 100 and np.all(np.isnan(run.obs[0]))
    worst = 0.0
    for k, obs in enumerate(seen, start=1):
        t = k / RATE_HZ
        assert abs(obs.t - t) < 1e-12
        expect = rotation(t).T @ world_omega(t)
        worst = max(worst, np.abs(obs.gyro - expect).max(), np.abs(run.obs[k, 8:11] - expect).max())
    assert worst < GYRO_BOUND, worst


@pytest.mark.parametrize("case", SPECS)
def test_accelerometer_reads_the_body_specific_force_of_its_point(case):
    """Catches a specific force in the world frame, rotated by the previous sample's W_R_B,
    with gravity's sign flipped, without the tangential or centripetal terms of its offset (a
    lever arm not rotated to the world frame), or over another window than the spec's:
    accel = W_R_B(t_k)^T (mean a_P over [t_k - h, t_k] - g_W), a_P in closed form."""
    spec, g_W = SPECS[case]
    run, seen = _run(spec, g_W)
    r_B = PAPER.R * np.array(spec.imu_offset)
    worst = 0.0
    for k, obs in enumerate(seen, start=1):
        t = k / RATE_HZ
        expect = rotation(t).T @ (mean_point_acceleration(t, spec.imu_window, r_B) - _g(g_W))
        worst = max(worst, np.abs(obs.accel - expect).max(),
                    np.abs(run.obs[k, 11:14] - expect).max())
    assert worst < ACCEL_BOUND, worst


def test_encoders_and_tracker_read_the_unwrapped_angles_and_the_centre():
    """Catches encoders of the wrong instant, wrapped to (-pi, pi], or rates swapped with the
    angles, and a tracker of the wrong point: encoders = a(t_k) (quadratics passing +-pi),
    rates = a'(t_k), tracker = p(t_k), in the documented row layout."""
    run, seen = _run(SensorSpec())
    for k, obs in enumerate(seen, start=1):
        t = k / RATE_HZ
        for got, expect in ((obs.alpha, pendulums(t)), (obs.alpha_d, pendulums(t, 1)),
                            (obs.tracker, position(t))):
            assert np.max(np.abs(got - expect)) < 1e-12
        row = np.concatenate([pendulums(t), pendulums(t, 1), run.obs[k, 8:14], position(t)])
        assert np.max(np.abs(run.obs[k] - row)) < 1e-12
    enc = run.obs[1:, 0:4]
    assert enc[:, 0].max() > np.pi and enc[:, 1].min() < -np.pi and enc[:, 2].max() > np.pi
