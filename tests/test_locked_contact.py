"""MuJoCo's and PyBullet's ``simulate(locked=..., gravity=...)``: pendulums held by the engine's
own hard mechanism (MuJoCo: joint equalities in a model compiled in memory; PyBullet:
POSITION_CONTROL motors), a tilted gravity, and the refusals (the known-answer cases).

Known answer. With the pendulum angles :func:`balanced_angles` the four bobs form a regular
tetrahedron about the shell centre, so the locked robot is a ball with its centre of mass at the
centre and the isotropic inertia J = I_s + 4 m (2/3)(r_m^2 + r_p^2) + 4 I_bob. Rolling without
slip from rest under gravity (g sin(alpha), 0, -g cos(alpha)) on the plane z = 0, its centre
moves along +x with constant acceleration

    x_dd = g sin(alpha) m_t R^2 / (m_t R^2 + J),   m_t = M + 4 m,

so x(t) = x_dd t^2 / 2, y(t) = 0, and the ground's normal force is m_t g cos(alpha).

Bounds: TOLERANCE (bound, value measured with mujoco 4.1.0 / pybullet 3.2.7 at their default
dt 1e-4, reason).
"""

import inspect

import numpy as np
import pytest

from crossval import lagrangian
from crossval.errors import ParameterError
from crossval.foundations.params import PAPER, motor_axes, motor_rotations
from tests.conftest import engine_for

ENGINES = ("mujoco", "pybullet")
ALPHA = 0.1  #: rad, the slope of the tilted-gravity cases
G_TILT = (PAPER.g * np.sin(ALPHA), 0.0, -PAPER.g * np.cos(ALPHA))
Q0 = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.3, -0.4, 1.0, 2.0])
QD_ROLL = np.array([0.0, 0.0, -1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # toward +x at 1 R/s
REST = np.zeros(9)

#: (name, engine): (bound, measured, reason)
TOLERANCE = {
    # MuJoCo: equality solref (2e-4, 1), solimp 0.9999: the softness leaves 9.1e-11 (also over 2 s)
    ("lock_drift", "mujoco"): (1e-9, 9.1e-11, "1-s locked roll at 1 R/s: max |a(t) - a(0)|"),
    # PyBullet: positionGain 1 motors: 5.8e-9 over 1 s, 1.0e-8 over 2 s (velocity motors: 6e-5)
    ("lock_drift", "pybullet"): (1e-7, 5.8e-9, "1-s locked roll at 1 R/s: max |a(t) - a(0)|"),
    # soft contact, RK4: 4.9e-9 in x (the exact Lagrangian agrees with the formula to 1e-16)
    ("slope_x", "mujoco"): (5e-8, 4.9e-9, "balanced ball, 0.5 s from rest: max |x - x_dd t^2/2|"),
    # impulse contact, first order in dt: 1.7e-5 (of x(0.5) = 0.080)
    ("slope_x", "pybullet"): (1e-4, 1.7e-5, "balanced ball, 0.5 s from rest: max |x - x_dd t^2/2|"),
    # locked, no slip to speak of: K + U kept (a potential blind to the tilt misses 0.16)
    ("tilt_energy", "mujoco"): (1e-6, 7.3e-8, "balanced ball, 0.5 s: max |E(t) - E(0)|"),
    ("tilt_energy", "pybullet"): (1e-3, 2.3e-4, "balanced ball, 0.5 s: max |E(t) - E(0)|"),
    # normal force of the balanced ball m_t g cos(alpha) = 19.52: relative 5e-11 and 1.2e-9
    ("slope_normal", "mujoco"): (1e-6, 5e-11, "relative, at t = 0.5 s"),
    ("slope_normal", "pybullet"): (1e-6, 1.2e-9, "relative, at t = 0.5 s"),
    # against the Lagrangian's exact locked, tilted roll from Q0 (CoM off the centre)
    ("tilt_vs_lagrangian", "mujoco"): (1e-7, 1.0e-8, "0.5-s locked roll from rest: max |q[:5] - q_L|"),
    ("tilt_vs_lagrangian", "pybullet"): (2e-4, 3.3e-5, "0.5-s locked roll from rest: max |q[:5] - q_L|"),
}


def _bound(name, engine):
    return TOLERANCE[(name, engine)][0]


def balanced_angles(params=PAPER) -> np.ndarray:
    """Pendulum angles a (4,) that put the bobs on a regular tetrahedron centred on the shell.

    Bob i sits at B_p_i = r_m n_i + r_p u_i (n_i the motor axis, u_i a unit vector normal to
    it). Take B_p_i = L Q n_i with L = sqrt(r_m^2 + r_p^2) and Q the rotation by theta about the
    2-fold axis k = (n_1 + n_2)/|n_1 + n_2| of the motor tetrahedron: (k . n_i)^2 = 1/3 for all
    i, so n_i . Q n_i = (1 + 2 cos theta)/3, which equals r_m / L for cos theta = (3 r_m / L - 1)/2.
    Then sum_i B_p_i = 0 and sum_i B_p_i B_p_i^T = (4/3) L^2 I; a_i = atan2 of u_i in motor i's
    frame B_R_i (B_p_i = B_R_i (r_p cos a_i, r_p sin a_i, r_m)).
    """
    n, B_R = motor_axes(), motor_rotations()
    L = np.hypot(params.r_m, params.r_p)
    k = (n[0] + n[1]) / np.linalg.norm(n[0] + n[1])
    theta = np.arccos((3.0 * params.r_m / L - 1.0) / 2.0)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    Q = np.eye(3) + np.sin(theta) * K + (1.0 - np.cos(theta)) * K @ K
    u = [(L * Q @ ni - params.r_m * ni) / params.r_p for ni in n]
    return np.array([np.arctan2(ui @ R[:, 1], ui @ R[:, 0]) for ui, R in zip(u, B_R)])


Q_BALANCED = np.r_[0.0, np.pi / 2, 0.0, 0.0, 0.0, balanced_angles()]


def slope_x(t):
    """x(t) of the balanced ball rolling from rest down the tilt (module docstring)."""
    P = PAPER
    m_t = P.M + 4 * P.m
    J = P.I_s + 4 * P.m * (2.0 / 3.0) * (P.r_m ** 2 + P.r_p ** 2) + 4 * P.bob_inertia
    return 0.5 * G_TILT[0] * m_t * P.R ** 2 / (m_t * P.R ** 2 + J) * np.asarray(t) ** 2


def test_balanced_angles_make_a_ball():
    from crossval.foundations.params import bob_positions

    p = bob_positions(PAPER, balanced_angles())
    L2 = PAPER.r_m ** 2 + PAPER.r_p ** 2
    assert np.max(np.abs(p.sum(axis=0))) < 1e-14
    assert np.max(np.abs(p.T @ p - (4.0 / 3.0) * L2 * np.eye(3))) < 1e-14


@pytest.fixture(scope="module", params=ENGINES)
def eng(request):
    return engine_for(request.param)


@pytest.fixture(scope="module")
def slope_roll(eng):
    return eng.simulate((Q_BALANCED, REST), 0.5, n_samples=11, locked=True, gravity=G_TILT)


def test_lock_holds_the_pendulums(eng):
    tr = eng.simulate((Q0, QD_ROLL), 1.0, n_samples=21, locked=True)
    drift = float(np.max(np.abs(tr.q[:, 5:] - Q0[5:])))
    assert drift <= _bound("lock_drift", eng.name), f"lock drift ({eng.name}): {drift:g}"
    assert not np.any(tr.work) and tr.q.shape == (21, 9)
    assert tr.settings["lock"] != "none" and tr.settings["gravity"] == [0.0, 0.0, -PAPER.g]
    assert tr.q[-1, 3] > 0.5, "the locked robot should roll on toward +x"
    free = eng.simulate((Q0, QD_ROLL), 0.2, n_samples=3)
    assert free.settings["lock"] == "none"
    assert np.max(np.abs(free.q[:, 5:] - Q0[5:])) > 0.1, "an unlocked run must move a"


def test_balanced_ball_rolls_down_the_slope_as_the_formula_says(eng, slope_roll):
    tr = slope_roll
    err = float(np.max(np.abs(tr.q[:, 3] - slope_x(tr.t))))
    assert err <= _bound("slope_x", eng.name), f"x mismatch ({eng.name}, slope): {err:g}"
    assert float(np.max(np.abs(tr.q[:, 4]))) <= _bound("slope_x", eng.name)
    assert slope_x(0.5) > 500 * _bound("slope_x", eng.name)  # the bound is far below the motion
    N = PAPER.total_mass * PAPER.g * np.cos(ALPHA)  # along world +z, not along the gravity
    rel = abs(tr.normal_force[-1] - N) / N
    assert rel <= _bound("slope_normal", eng.name), f"normal force ({eng.name}): {rel:g}"
    assert tr.settings["gravity"] == list(G_TILT)


def test_tilted_energy_uses_the_tilted_potential(eng, slope_roll):
    tr = slope_roll
    drift = float(np.max(np.abs(tr.energy - tr.energy[0])))
    assert drift <= _bound("tilt_energy", eng.name), f"energy drift ({eng.name}, tilted): {drift:g}"
    assert PAPER.total_mass * G_TILT[0] * tr.q[-1, 3] > 100 * _bound("tilt_energy", eng.name)


def test_tilted_energy_at_rest_is_minus_g_dot_sum_m_p(eng):
    """E(0) at rest = -W_g . (m_t p_c + W_R_B c(a)), c(a) = m sum_i B_p_i (independent of the
    engine), for an off-centre mass distribution where the horizontal part counts."""
    from crossval.foundations.conventions import euler_zxz_to_matrix
    from crossval.foundations.params import bob_positions

    tr = eng.simulate((Q0, REST), 1e-3, n_samples=2, locked=True, gravity=G_TILT)
    c = PAPER.m * bob_positions(PAPER, Q0[5:]).sum(axis=0)
    sum_mp = PAPER.total_mass * np.array([Q0[3], Q0[4], PAPER.R]) + euler_zxz_to_matrix(*Q0[:3]) @ c
    U = -float(np.dot(G_TILT, sum_mp))
    assert abs(np.dot(G_TILT[:2], sum_mp[:2])) > 0.1  # the tilt's share is not negligible
    assert tr.energy[0] == pytest.approx(U, rel=1e-12, abs=1e-12)


def test_tilted_locked_roll_agrees_with_the_lagrangian(eng):
    if not {"locked", "gravity"} <= set(inspect.signature(lagrangian.simulate).parameters):
        pytest.skip("crossval.lagrangian.simulate has no locked=/gravity= yet")
    ref = lagrangian.simulate((Q0, REST), 0.5, n_samples=6, locked=True, gravity=G_TILT)
    tr = eng.simulate((Q0, REST), 0.5, n_samples=6, locked=True, gravity=G_TILT)
    err = float(np.max(np.abs(tr.q[:, :5] - ref.q[:, :5])))
    assert err <= _bound("tilt_vs_lagrangian", eng.name), f"q[:5] mismatch ({eng.name}, tilted): {err:g}"


def test_default_path_unchanged_and_state_restored(eng):
    """gravity=None and gravity=(0, 0, -g) give the same doubles, before and after a tilted,
    locked run on the same cached adapter (gravity, motors, model options restored)."""
    args = ("paper_single", 0.1)  # a torque scenario: a lock left behind would show
    first = eng.simulate(*args, n_samples=3)
    for locked in (True, False):
        eng.simulate((Q0, REST), 0.05, n_samples=2, locked=locked, gravity=G_TILT)
    level = eng.simulate((Q0, REST), 0.05, n_samples=2, locked=True)
    assert level.settings["gravity"] == [0.0, 0.0, -PAPER.g]
    explicit = eng.simulate(*args, n_samples=3, gravity=(0.0, 0.0, -PAPER.g))
    again = eng.simulate(*args, n_samples=3)
    for tr in (explicit, again):
        for field in ("q", "qd", "energy", "work", "normal_force", "height"):
            assert np.array_equal(getattr(first, field), getattr(tr, field), equal_nan=True), field
    assert first.settings["gravity"] == [0.0, 0.0, -PAPER.g] and first.settings["lock"] == "none"
    assert eng.settings()["gravity"] == [0.0, 0.0, -PAPER.g]
    if eng.name == "mujoco":
        assert eng.model.neq == 0 and eng.model.opt.gravity.tolist() == [0.0, 0.0, -PAPER.g]


def test_mujoco_locked_variant_is_the_committed_model_plus_four_equalities():
    mujoco = pytest.importorskip("mujoco")
    from crossval.engines import mujoco_

    eng = engine_for("mujoco")
    locked, _ = eng._locked_variant()
    m = eng.model
    for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_pos", "body_quat",
                  "geom_size", "geom_solref", "geom_solimp", "geom_friction", "jnt_axis", "qpos0",
                  "dof_damping", "dof_armature", "actuator_gear"):
        assert np.array_equal(getattr(m, field), getattr(locked, field)), field
    for field in ("gravity", "timestep", "integrator", "cone", "impratio", "tolerance", "solver"):
        assert np.array_equal(getattr(m.opt, field), getattr(locked.opt, field)), f"opt.{field}"
    assert m.neq == 0 and locked.neq == 4
    assert all(t == mujoco.mjtEq.mjEQ_JOINT for t in locked.eq_type)
    assert locked.eq_solref.tolist() == [list(mujoco_.LOCK_SOLREF)] * 4
    assert locked.eq_solimp.tolist() == [list(mujoco_.LOCK_SOLIMP)] * 4


@pytest.mark.parametrize("initial, kwargs, arg", [
    ((Q0, np.r_[QD_ROLL[:5], 0.0, 0.1, 0.0, 0.0]), {"locked": True}, "qd0"),
    ((Q0, REST), {"locked": True, "tau": [0.0, 0.2, 0.0, 0.0]}, "tau"),
    ((Q0, REST), {"locked": True, "tau": lambda t, q, qd: np.zeros(4)}, "tau"),
    ("paper_single", {"locked": True}, "tau"),
    ((Q0, REST), {"locked": "yes"}, "locked"),
    ((Q0, REST), {"gravity": (0.0, -9.81)}, "gravity"),
    ((Q0, REST), {"gravity": (0.0, 0.0, float("nan"))}, "gravity"),
    ((Q0, REST), {"gravity": (1.0, 0.0, 0.0)}, "gravity"),
    ((Q0, REST), {"gravity": (0.0, 0.0, 9.81)}, "gravity"),
    ((Q0, REST), {"gravity": "down"}, "gravity"),
], ids=["qd0-rates", "tau-const", "tau-callable", "scenario-torque", "locked-str", "g-len",
        "g-nan", "g-zero-z", "g-up", "g-str"])
@pytest.mark.parametrize("name", ["mujoco", "pybullet", "drake"])
def test_refusals_name_the_argument(name, initial, kwargs, arg):
    with pytest.raises(ParameterError) as info:
        engine_for(name).simulate(initial, 0.1, n_samples=2, **kwargs)
    msg = str(info.value)
    assert msg.startswith(f"{arg}:") and "\n" not in msg, msg
