"""Two paths the other tests never drive: damping in the locked-pendulum and tilted-gravity runs,
and the known-answer cases on robots whose radius is not 1.

Every expectation here is computed in this file from the robot's parameters, never read from
crossval's own formulas:

* the geometry of paper Eq. 3-5 (motor frames B_R_i, bobs at B_R_i (r_p cos a, r_p sin a, r_m)),
  the textbook static inertia k M R^2 (k = 2/5 solid sphere, 2/3 thin shell) and the robot's
  energy K + U (shell, four point bobs with their tiny isotropic inertia, U = -g . sum m_b p_b)
  are written out below;
* damping (paper Eq. 30, ``RobotParams`` docstring): the generalized force is -D qd with
  D = diag(0, 0, 0, b_roll, b_roll, b_motor, b_motor, b_motor, b_motor) in paper coordinates
  (phi, theta, psi, x, y, a1..a4), so the energy balance of a run with constant motor torques
  tau is E(t) - E(0) = tau . (a(t) - a(0)) - int_0^t qd^T D qd dt; the integral is the
  trapezoid rule on the trajectory's own samples;
* the closed forms of the known-answer cases, derived for the locked body from its mass M_t,
  centre-of-mass offset d and inertia (each test's docstring has the few lines of physics).

A dropped R or R^2 changes nothing on the paper robot (R = 1): the prototype (R = 0.165 m, SI)
and the third robot (tests/data/third_robot.toml, R = 0.2 m) are where such a bug shows.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from crossval import lagrangian
from crossval.checks.tolerances import tolerance
from crossval.engines import get_engine
from crossval.foundations.params import PAPER, PROTOTYPE, load_params
from crossval.known import cases
from tests.rotations import rx, ry, rz, zxz

THIRD = load_params(Path(__file__).resolve().parent / "data" / "third_robot.toml")
ROBOTS = {"paper": PAPER, "prototype": PROTOTYPE, "third_robot": THIRD}
EXACT = ("lagrangian", "pinocchio")
CONTACT = ("mujoco", "pybullet", "drake")
#: Relative agreement of two evaluations of the same closed form (exact arithmetic).
EXACT_REL = 1e-12


# -- independent geometry and mechanics (paper Eq. 3-5, textbook inertias) -------------------------
_EPS = math.acos(-1.0 / 3.0)  # the tetrahedral angle between motor axes
#: Motor frames B_R_1..4 (paper Eq. 4-5): I, Ry(eps), Rz(+120 deg) Ry(eps), Rz(-120 deg) Ry(eps).
B_R = np.array([np.eye(3), ry(_EPS), rz(2 * math.pi / 3) @ ry(_EPS),
                rz(-2 * math.pi / 3) @ ry(_EPS)])
AXES = B_R[:, :, 2]  # motor axes a_i = B_R_i e_z
K_STATIC = {"solid_sphere": 2.0 / 5.0, "thin_shell": 2.0 / 3.0}


def _bobs(p, alpha) -> np.ndarray:
    """(4, 3) bob positions in the body frame, B_R_i (r_p cos a_i, r_p sin a_i, r_m)."""
    return np.array([B_R[i] @ [p.r_p * math.cos(a), p.r_p * math.sin(a), p.r_m]
                     for i, a in enumerate(alpha)])


def _bob_rates(p, alpha) -> np.ndarray:
    """(4, 3) d(bob position)/d(a_i), body frame."""
    return np.array([B_R[i] @ [-p.r_p * math.sin(a), p.r_p * math.cos(a), 0.0]
                     for i, a in enumerate(alpha)])


def _body(p, bob_positions):
    """(M_t, c, I_C, I_G) of the locked robot with its bobs at ``bob_positions`` (4, 3)."""
    Mt = p.M + 4 * p.m
    I_C = K_STATIC[p.static_inertia] * p.M * p.R**2 * np.eye(3)
    for b in bob_positions:
        I_C = I_C + p.m * (b @ b * np.eye(3) - np.outer(b, b)) + p.bob_inertia * np.eye(3)
    c = p.m * bob_positions.sum(axis=0) / Mt
    I_G = I_C - Mt * (c @ c * np.eye(3) - np.outer(c, c))
    return Mt, c, I_C, I_G


def _world_omega(q, qd) -> np.ndarray:
    """z-x-z Euler rates to the world angular velocity: phi_d e_z + theta_d Rz(phi) e_x +
    psi_d Rz(phi) Rx(theta) e_z."""
    return (qd[0] * np.array([0.0, 0.0, 1.0]) + qd[1] * rz(q[0])[:, 0]
            + qd[2] * (rz(q[0]) @ rx(q[1]))[:, 2])


def _energy(p, q, qd, gravity, height) -> np.ndarray:
    """K + U per sample: the shell (mass M at the centre (x, y, height), inertia k M R^2), four
    point bobs of mass m moving with the shell and about their axes (plus their own isotropic
    inertia, spinning at omega + a_i_dot a_i), U = -gravity . sum_b m_b p_b."""
    kI = K_STATIC[p.static_inertia] * p.M * p.R**2
    E = np.empty(len(q))
    for k in range(len(q)):
        W_R_B, w = zxz(q[k]), _world_omega(q[k], qd[k])
        pc = np.array([q[k, 3], q[k, 4], height[k]])
        vc = np.array([qd[k, 3], qd[k, 4], 0.0])
        K = 0.5 * p.M * vc @ vc + 0.5 * kI * w @ w
        U = -p.M * gravity @ pc
        for i, (b, db) in enumerate(zip(_bobs(p, q[k, 5:]), _bob_rates(p, q[k, 5:]),
                                        strict=True)):
            r = W_R_B @ b
            vb = vc + np.cross(w, r) + W_R_B @ db * qd[k, 5 + i]
            wb = w + qd[k, 5 + i] * (W_R_B @ AXES[i])
            K += 0.5 * p.m * vb @ vb + 0.5 * p.bob_inertia * wb @ wb
            U -= p.m * gravity @ (pc + r)
        E[k] = K + U
    return E


def _trapezoid(t, f) -> np.ndarray:
    """Cumulative trapezoid integral of f over t, from 0."""
    out = np.zeros(len(t))
    out[1:] = np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))
    return out


def _rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


# -- engines, loaded once per (engine, robot) ------------------------------------------------------
@pytest.fixture(scope="module")
def engine():
    loaded: dict = {}

    def get(name: str, robot: str):
        if (name, robot) not in loaded:
            loaded[name, robot] = get_engine(name, ROBOTS[robot])
        return loaded[name, robot]

    yield get
    for e in loaded.values():
        e.close()


def _model(engine, name: str, robot: str):
    return "lagrangian" if name == "lagrangian" else engine(name, robot)


def _bound(model: str, case: str) -> float:
    return tolerance("known_answer", model, case).bound


# -- (a) damping in the locked and tilted-gravity paths --------------------------------------------
def _tilted(p) -> tuple:
    """Gravity tilted by 0.1 rad towards the world direction 0.6 rad from +x (both gx, gy != 0)."""
    beta, heading = 0.1, 0.6
    return (p.g * math.sin(beta) * math.cos(heading), p.g * math.sin(beta) * math.sin(heading),
            -p.g * math.cos(beta))


def _damped_run(p, path: str):
    """(initial state, gravity or None, locked, tau or None) of a damped run: the Routh
    sphere's rolling, spinning start (xd, yd and the shell's rates all nonzero), locked under
    vertical or tilted gravity; or the same shell with free pendulums swinging (a_dot != 0) and
    constant torques under tilted gravity."""
    q0, qd0 = cases.setup("routh", p.replace(b_roll=0.0, b_motor=0.0), "exact").runs[0]
    if path == "locked":
        return (q0, qd0), None, True, None
    if path == "locked_tilted":
        return (q0, qd0), _tilted(p), True, None
    q, qd = q0.copy(), qd0.copy()
    q[5:] = (0.3, -0.4, 1.0, 2.0)
    qd[5:] = (1.0, -0.5, 0.7, 0.2)
    tau = np.array([0.1, 0.0, -0.05, 0.02]) * p.m * p.g * p.r_p
    return (q, qd), _tilted(p), False, tau


def _damped(p):
    """Damping with a visible effect over the horizon and b_roll != b_motor (a swap shows):
    b_roll = 0.3 M_t per second (N s/m), b_motor = 0.5 m r_p^2 per second (N m s/rad)."""
    return p.replace(b_roll=0.3 * p.total_mass, b_motor=0.5 * p.m * p.r_p**2)


def _balance(p, tr, gravity, tau):
    """(residual of E - E0 + int qd^T D qd - W per sample, the trapezoid's error estimate per
    even sample, dissipated energy D(t), applied work W(t), scale)."""
    g = np.array(gravity if gravity is not None else (0.0, 0.0, -p.g))
    height = tr.height if tr.height is not None else np.full(len(tr.t), p.R)
    E = _energy(p, tr.q, tr.qd, g, height)
    power = p.b_roll * (tr.qd[:, 3] ** 2 + tr.qd[:, 4] ** 2) + p.b_motor * np.sum(tr.qd[:, 5:] ** 2,
                                                                                axis=1)
    D = _trapezoid(tr.t, power)
    # the trapezoid's error is O(h^2): T_h - T_2h is three times T_h's own error (Richardson)
    trap_err = np.max(np.abs(D[::2] - _trapezoid(tr.t[::2], power[::2])))
    W = np.zeros(len(tr.t)) if tau is None else (tr.q[:, 5:] - tr.q[0, 5:]) @ tau
    scale = p.total_mass * p.g * p.R + float(np.max(np.abs(W))) + float(D[-1])
    return E - E[0] + D - W, trap_err, D, E - E[0] - W, scale


def _assert_damped_balance(p, tr, gravity, tau, drift_bound, label):
    residual, trap_err, D, mech, scale = _balance(p, tr, gravity, tau)
    bound = trap_err + drift_bound * scale
    assert np.max(np.abs(residual)) <= bound, (label, np.max(np.abs(residual)) / scale,
                                                 bound / scale)
    # damping is active: it dissipates ten times the bound or more (so that a damping lost or
    # of the wrong sign misses the balance by that much), and E - W falls by about that
    assert D[-1] >= 10 * bound, (label, D[-1], bound)
    assert mech[-1] <= -0.5 * D[-1], (label, mech[-1], D[-1])
    # ... and never rises (qd^T D qd >= 0 at every instant)
    assert np.max(np.diff(mech)) <= bound, (label, np.max(np.diff(mech)))


@pytest.mark.parametrize("path", ["locked", "locked_tilted", "tilted_free"])
@pytest.mark.parametrize("model", EXACT)
@pytest.mark.parametrize("robot", ["paper", "third_robot"])
def test_exact_models_damped_energy_balance(engine, robot, model, path):
    """Catches damping in the locked or tilted-gravity paths of the exact models with a wrong
    sign, on the wrong coordinates (b_roll and b_motor swapped, only x damped), a factor
    dropped, or ignored altogether: E(t) - E(0) = tau . (a(t) - a(0)) - int qd^T D qd dt with
    D = diag(0, 0, 0, b_roll, b_roll, b_motor x 4) (paper Eq. 30), the energy and the integral
    computed here from the trajectory's samples (1001 over 1 s, so h = 1e-3 s).

    Bound: the trapezoid's own error, estimated by |T_h - T_2h| (three times it), plus the
    model's energy_drift row (DOP853 at rtol 1e-12) times the energy scale (M_t g R + max|W| +
    the energy dissipated). Measured: the residual is the trapezoid's own error (0.30-0.33 of
    the bound), 3.2e-9 to 5.9e-7 of the scale (the largest: the third robot's swinging
    pendulums); the dissipated energy is 0.7 % to 19 % of the scale, 1e5 to 8e6 bounds."""
    p = _damped(ROBOTS[robot])
    initial, gravity, locked, tau = _damped_run(p, path)
    if model == "lagrangian":
        tr = lagrangian.simulate(initial, 1.0, tau=tau, params=p, n_samples=1001, locked=locked,
                                 gravity=gravity)
    else:
        tr = engine(model, robot).with_params(p).simulate(initial, 1.0, tau=tau, n_samples=1001,
                                                          locked=locked, gravity=gravity)
    assert (tr.settings["lock"] != "none") == locked
    if locked:
        assert np.max(np.abs(tr.qd[:, 5:])) <= 1e-12  # the lock holds: b_motor does no work
    _assert_damped_balance(p, tr, gravity, tau, tolerance("energy_drift", model).bound,
                           (robot, model, path))


@pytest.mark.parametrize("path", ["locked", "locked_tilted"])
@pytest.mark.parametrize("name", CONTACT)
def test_contact_engines_damped_locked_energy_balance(engine, name, path):
    """Catches the contact engines' damping lost, sign-flipped or misplaced in their locked and
    tilted-gravity runs (MuJoCo's dof damping on the locked variant, PyBullet's external force
    held over a step, Drake's roll damper): the same balance as the exact models, on the paper
    robot over 0.5 s (1001 samples, h = 5e-4 s, a multiple of their dt 1e-4).

    Bound: the trapezoid's estimate plus the engine's energy_drift row (free rolling: MuJoCo
    1e-6 for RK4 at dt 1e-4, PyBullet 2e-3 and Drake 1.5e-3 for first-order stepping) times
    the scale. Measured (relative to the scale): MuJoCo 1.6e-7 (the soft contact settling in
    the first millisecond), PyBullet 3.5e-5, Drake 2.5e-6 to 6.5e-6; the dissipation is
    5.5-6.3 % of the scale, 27 to 42 bounds for PyBullet and Drake (5e4 for MuJoCo)."""
    p = _damped(PAPER)
    initial, gravity, locked, tau = _damped_run(p, path)
    tr = engine(name, "paper").with_params(p).simulate(initial, 0.5, n_samples=1001,
                                                       locked=locked, gravity=gravity)
    assert tr.settings["lock"] != "none"
    _assert_damped_balance(p, tr, gravity, tau, tolerance("energy_drift", name, "free").bound,
                           (name, path))


# -- (b) every known-answer case on three robots ---------------------------------------------------
ROBOT_IDS = list(ROBOTS)


def _assert_body(p, s, bob_positions) -> tuple:
    """crossval's locked body (known/bodies.py, carried by the set-up) against the one computed
    here from the set-up's pendulum angles; returns (M_t, c, I_C, I_G) computed here."""
    Mt, c, I_C, I_G = _body(p, bob_positions)
    scale = Mt * p.R**2
    assert abs(s.body.mass - Mt) <= EXACT_REL * Mt
    assert np.max(np.abs(s.body.com - c)) <= EXACT_REL * p.R
    assert np.max(np.abs(s.body.inertia_centre - I_C)) <= EXACT_REL * scale
    assert np.max(np.abs(s.body.inertia_com - I_G)) <= EXACT_REL * scale
    assert np.array_equal(s.runs[0][0][5:], s.body.alpha)  # the run holds that body's angles
    return Mt, c, I_C, I_G


def _isotropic_moment(p) -> float:
    """I of a centred isotropic locked body: trace(I_C) / 3 with trace = 3 k M R^2 + sum over
    the bobs of 2 m |p_i|^2 + 3 I_b, and |p_i|^2 = r_m^2 + r_p^2 for every angle."""
    return (K_STATIC[p.static_inertia] * p.M * p.R**2 + 8.0 / 3.0 * p.m * (p.r_m**2 + p.r_p**2)
            + 4 * p.bob_inertia)


def _assert_centred_isotropic(p, c, I_C) -> None:
    Mt = p.M + 4 * p.m
    assert np.max(np.abs(c)) <= EXACT_REL * p.R
    assert np.max(np.abs(I_C - np.trace(I_C) / 3 * np.eye(3))) <= EXACT_REL * Mt * p.R**2
    assert np.trace(I_C) / 3 == pytest.approx(_isotropic_moment(p), rel=EXACT_REL)


@pytest.mark.parametrize("model", EXACT)
@pytest.mark.parametrize("robot", ROBOT_IDS)
def test_straight_line_on_any_radius(engine, robot, model):
    """Catches the rolling speed not scaled by R (v0 = speed instead of speed R) or the spin
    v0 / R miswritten: a centred isotropic body rolling at v0 = 0.8 R/s x R feels no ground
    force and no gyroscopic torque (omega x I omega = 0), so x = v0 t, y = 0 and
    omega = (0, v0 / R, 0) for ever."""
    p, speed = ROBOTS[robot], 0.8
    s = cases.setup("straight_line", p, "exact", speed=speed)
    q0, qd0 = s.runs[0]
    _, c, I_C, _ = _assert_body(p, s, _bobs(p, q0[5:]))
    _assert_centred_isotropic(p, c, I_C)
    v0 = speed * p.R
    assert s.extra["v0"] == pytest.approx(v0, rel=EXACT_REL)
    assert s.expected["speed"] == pytest.approx(v0, rel=EXACT_REL)
    assert s.expected["omega_y"] == pytest.approx(v0 / p.R, rel=EXACT_REL)
    assert s.expected["y"] == 0.0
    # the start rolls: xd = v0, yd = 0, world omega = (0, v0 / R, 0)
    assert np.max(np.abs(qd0[3:5] - [v0, 0.0])) <= EXACT_REL * v0
    assert np.max(np.abs(_world_omega(q0, qd0) - [0.0, v0 / p.R, 0.0])) <= EXACT_REL * v0 / p.R
    r = cases.run_case("straight_line", _model(engine, model, robot), p, speed=speed)
    assert abs(r["measured"]["speed"] - v0) <= _bound(model, "straight_line") * v0, r["measured"]
    assert r["error"] <= _bound(model, "straight_line"), r["measured"]


def _rocking_body(p):
    """The bobs as far as they go towards the two-fold axis n = (a_1 + a_2) / |a_1 + a_2|:
    rod i along the unit projection of n onto the plane orthogonal to a_i. The two rocking
    axes across n: u_1 = (a_1 - a_2) / |.|, u_2 = (a_3 - a_4) / |.| (the normals of the two
    mirror planes through n, so principal axes of I_G)."""
    n = (AXES[0] + AXES[1]) / np.linalg.norm(AXES[0] + AXES[1])
    v = n[None, :] - (AXES @ n)[:, None] * AXES
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    bob_positions = p.r_m * AXES + p.r_p * v
    u = [(AXES[0] - AXES[1]) / np.linalg.norm(AXES[0] - AXES[1]),
         (AXES[2] - AXES[3]) / np.linalg.norm(AXES[2] - AXES[3])]
    return bob_positions, n, u


@pytest.mark.parametrize("model", EXACT)
@pytest.mark.parametrize("axis", [1, 2])
@pytest.mark.parametrize("robot", ROBOT_IDS)
def test_rocking_on_any_radius(engine, robot, axis, model):
    """Catches a dropped R in the rocking lever (R - d) or in the inertia: for the locked body
    with its centre of mass a distance d below the centre, rolling without slipping about a
    horizontal principal axis through it, the contact point P is the instantaneous axis, so
    T = 1/2 (I_G,k + M_t |GP|^2) th_d^2 with |GP| = R - d at rest, and the height of G is
    R - d cos th, U = M_t g (R - d cos th) ~ const + 1/2 M_t g d th^2: small oscillations at
    omega^2 = M_t g d / (I_G,k + M_t (R - d)^2). rocking_1 rocks about the axis of the smaller
    moment, rocking_2 the larger."""
    p = ROBOTS[robot]
    s = cases.setup(f"rocking_{axis}", p, "exact", amplitude=2e-3)
    bob_positions, n, u = _rocking_body(p)
    assert np.max(np.abs(_bobs(p, s.runs[0][0][5:]) - bob_positions)) <= EXACT_REL * p.R
    Mt, c, _, I_G = _assert_body(p, s, bob_positions)
    d = float(np.linalg.norm(c))
    assert np.max(np.abs(c / d - n)) <= EXACT_REL
    moments = []
    for e in u:
        assert abs(e @ n) <= EXACT_REL
        Ie = I_G @ e
        assert np.linalg.norm(Ie - (e @ Ie) * e) <= EXACT_REL * Mt * p.R**2  # principal
        moments.append(float(e @ Ie))
    I_k = sorted(moments)[axis - 1]
    omega = math.sqrt(Mt * p.g * d / (I_k + Mt * (p.R - d) ** 2))
    assert s.extra["d"] == pytest.approx(d, rel=EXACT_REL)
    assert s.extra["I_k"] == pytest.approx(I_k, rel=EXACT_REL)
    assert s.expected["omega"] == pytest.approx(omega, rel=EXACT_REL)
    r = cases.run_case(f"rocking_{axis}", _model(engine, model, robot), p, amplitude=2e-3)
    assert abs(r["measured"]["omega"] - omega) <= _bound(model, f"rocking_{axis}") * omega, \
        r["measured"]


@pytest.mark.parametrize("model", EXACT)
@pytest.mark.parametrize("robot", ROBOT_IDS)
def test_slope_on_any_radius(engine, robot, model):
    """Catches I / (M_t R^2) written without R^2 (or R): a centred isotropic body (moment I)
    rolling down gravity tilted by beta: M_t a = M_t g sin(beta) - F (F the ground's friction),
    I a / R = F R (rolling: angular acceleration a / R), so a = g sin(beta) M_t R^2 /
    (I + M_t R^2), I = k M R^2 + (8/3) m (r_m^2 + r_p^2) + 4 I_b."""
    p, beta = ROBOTS[robot], 0.12
    s = cases.setup("slope", p, "exact", beta=beta)
    _, c, I_C, _ = _assert_body(p, s, _bobs(p, s.runs[0][0][5:]))
    _assert_centred_isotropic(p, c, I_C)
    I, Mt = _isotropic_moment(p), p.M + 4 * p.m
    a = p.g * math.sin(beta) * Mt * p.R**2 / (I + Mt * p.R**2)
    assert s.extra["I"] == pytest.approx(I, rel=EXACT_REL)
    assert s.expected["acceleration"] == pytest.approx(a, rel=EXACT_REL)
    assert np.max(np.abs(np.array(s.gravity) - [p.g * math.sin(beta), 0.0, -p.g * math.cos(beta)])
                  ) <= EXACT_REL * p.g
    r = cases.run_case("slope", _model(engine, model, robot), p, beta=beta)
    assert abs(r["measured"]["acceleration"] - a) <= _bound(model, "slope") * a, r["measured"]


def _routh_integrals(p, tr, I_G, c):
    """Energy E = 1/2 M_t |v_G|^2 + 1/2 w . I_G w + M_t g z_G, Jellett's J = (I_G w) . r and
    Routh's Q = w_3 sqrt(I_1 I_3 + M_t I_1 |r|^2 + M_t (I_3 - I_1) (r . e_3)^2) (w the body
    angular velocity, r = P - G from the centre of mass to the contact point, e_3 = c / |c|;
    Routh 1905, Sect. 226-229) along a trajectory."""
    Mt = p.M + 4 * p.m
    e3 = c / np.linalg.norm(c)
    I3 = float(e3 @ I_G @ e3)
    I1 = (float(np.trace(I_G)) - I3) / 2
    out = np.zeros((3, len(tr.t)))
    for k in range(len(tr.t)):
        W_R_B = zxz(tr.q[k])
        wW = _world_omega(tr.q[k], tr.qd[k])
        w = W_R_B.T @ wW
        v_G = np.array([tr.qd[k, 3], tr.qd[k, 4], 0.0]) + np.cross(wW, W_R_B @ c)
        z_G = tr.height[k] + (W_R_B @ c)[2]
        r = -p.R * W_R_B.T[:, 2] - c
        out[0, k] = 0.5 * Mt * v_G @ v_G + 0.5 * w @ I_G @ w + Mt * p.g * z_G
        out[1, k] = (I_G @ w) @ r
        out[2, k] = (w @ e3) * math.sqrt(I1 * I3 + Mt * I1 * (r @ r)
                                         + Mt * (I3 - I1) * (r @ e3) ** 2)
    return out


@pytest.mark.parametrize("model", EXACT)
@pytest.mark.parametrize("robot", ROBOT_IDS)
def test_routh_on_any_radius(engine, robot, model):
    """Catches the Routh sphere's body or its integrals with R dropped (the contact lever
    r = -R gamma - c, the centre's height R): with c on a principal axis e_3 of I_G and
    I_1 = I_2 across it, a rolling sphere keeps E, Jellett's J and Routh's Q (computed here on
    the exact model's trajectory) constant; crossval's integrals agree with these to 1e-12."""
    p = ROBOTS[robot]
    s = cases.setup("routh", p, "exact", tilt=0.5, spin=4.0, roll=1.0)
    Mt, c, _, I_G = _assert_body(p, s, _bobs(p, s.runs[0][0][5:]))
    d = float(np.linalg.norm(c))
    e3 = c / d
    assert d > 0.02 * p.R
    assert np.linalg.norm(I_G @ e3 - (e3 @ I_G @ e3) * e3) <= EXACT_REL * Mt * p.R**2
    f1 = np.cross(e3, [1.0, 0.0, 0.0] if abs(e3[0]) < 0.9 else [0.0, 1.0, 0.0])
    f1 /= np.linalg.norm(f1)
    f2 = np.cross(e3, f1)
    # I_1 = I_2: the inertia across e_3 is isotropic in that plane
    assert abs(f1 @ I_G @ f1 - f2 @ I_G @ f2) <= EXACT_REL * Mt * p.R**2
    assert abs(f1 @ I_G @ f2) <= EXACT_REL * Mt * p.R**2
    q0, qd0 = s.runs[0]
    # the start as stated: e_3 tilted 0.5 rad from the downward vertical, rolling
    assert math.acos(-(zxz(q0) @ e3)[2]) == pytest.approx(0.5, rel=EXACT_REL)
    if model == "lagrangian":
        tr = lagrangian.simulate(s.runs[0], s.t_end, params=p, n_samples=s.n_samples, locked=True)
    else:
        tr = engine(model, robot).simulate(s.runs[0], s.t_end, n_samples=s.n_samples, locked=True)
    mine = _routh_integrals(p, tr, I_G, c)
    theirs = cases.routh_integrals(tr, s.body, p, p.g)
    for row, key in zip(mine, ("energy", "jellett", "routh"), strict=True):
        assert _rel(theirs[key], row) <= EXACT_REL, key
    w0 = zxz(q0).T @ _world_omega(q0, qd0)
    L0 = float(np.linalg.norm(I_G @ w0))
    assert abs(mine[1, 0]) > 1e-2 * L0 * p.R and abs(mine[2, 0]) > 1e-2 * L0  # not trivial
    # each drift relative to its initial size, the energy's to the initial kinetic energy
    scales = (0.5 * w0 @ I_G @ w0, abs(mine[1, 0]), abs(mine[2, 0]))
    for row, sc, key in zip(mine, scales, ("energy", "jellett", "routh"), strict=True):
        assert np.max(np.abs(row - row[0])) <= _bound(model, "routh") * sc, key
    r = cases.run_case("routh", _model(engine, model, robot), p, tilt=0.5, spin=4.0, roll=1.0)
    assert r["error"] <= _bound(model, "routh"), r["measured"]


@pytest.mark.parametrize("name", CONTACT)
@pytest.mark.parametrize("robot", ROBOT_IDS)
def test_sliding_on_any_radius(engine, robot, name):
    """Catches k = I / (M_t R^2) with R^2 dropped in the bowling-ball case: a centred body of
    moment I thrown at v0 with no spin slides with friction mu M_t g against the motion:
    v(t) = v0 - mu g t, I omega_d = mu M_t g R, omega(t) = mu M_t g R t / I; it rolls when
    v = omega R, at t* = v0 k / (mu g (1 + k)), then with v* = v0 - mu g t* = v0 / (1 + k).
    The set-up picks v0 so that t* = 20 ms. Only the contact engines slide; each within its
    known_answer bound (MuJoCo 0.2: its regularised friction reaches rolling 18 % late)."""
    p = ROBOTS[robot]
    eng = engine(name, robot)
    mu = eng.capabilities.friction
    s = cases.setup("sliding", p, "contact", friction=mu)
    _, c, I_C, _ = _assert_body(p, s, _bobs(p, s.runs[0][0][5:]))
    _assert_centred_isotropic(p, c, I_C)
    k = _isotropic_moment(p) / ((p.M + 4 * p.m) * p.R**2)
    t_star = 0.02
    v0 = t_star * mu * p.g * (1 + k) / k
    assert s.extra["k"] == pytest.approx(k, rel=EXACT_REL)
    assert s.extra["v0"] == pytest.approx(v0, rel=EXACT_REL)
    assert s.expected["t_roll"] == pytest.approx(t_star, rel=EXACT_REL)
    assert s.expected["v_roll"] == pytest.approx(v0 / (1 + k), rel=EXACT_REL)
    assert s.runs[0][1][3] == pytest.approx(v0, rel=EXACT_REL) and not np.any(s.runs[0][1][:3])
    r = cases.run_case("sliding", eng, p)
    bound = _bound(name, "sliding")
    assert abs(r["measured"]["t_roll"] - t_star) <= bound * t_star, r["measured"]
    assert abs(r["measured"]["v_roll"] - v0 / (1 + k)) <= bound * v0 / (1 + k), r["measured"]
