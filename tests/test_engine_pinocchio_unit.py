"""Unit tests of the Pinocchio adapter (crossval/engines/pinocchio_.py), each against an
expectation that does not come from the adapter:

* the robot parameters (crossval.foundations.params: PROTOTYPE with R = 0.165, M = 2.6,
  m = 0.4, so a dropped R or a swapped mass shows) and the model files (URDF joint types);
* closed forms: the hand-derived Lagrangian's M, V + G, G, A(q), energy and simulation
  (crossval.lagrangian; its potential is measured from the centre's plane, Pinocchio's from the
  ground, so they differ by g (M + 4 m) R), the z-x-z rotation and the free-flyer velocity
  written out here, the rolling contact's velocity W_v + W_omega x (-R e_z), an M-orthogonal
  projection solved here by its own KKT system;
* counts made here: the torque callable's calls (one per acceleration solve), the charts from
  CHART_MAX_SPAN and CHART_MAX_ANGLE, RKMK4's steps from the sample grid;
* Pinocchio's own API (the loaded models' gravity and joint types, ``pin.__version__`` and the
  ``pin`` distribution's version);
* the project's error types and their one-line messages.

Most runs use the Python integrator (a callable torque, ``CROSSVAL_NATIVE=0`` or rkmk4): the
compiled one replicates the Python methods in C++, so only a Python run shows a change in them.
"""

from __future__ import annotations

import importlib.metadata
import math
import time

import numpy as np
import pinocchio as pin
import pytest

from crossval import lagrangian, models
from crossval.engines import base, charts
from crossval.engines import pinocchio_ as pm
from crossval.errors import EngineNotAvailable, ModelError, ParameterError
from crossval.foundations.params import PAPER, PROTOTYPE

#: the prototype with both dampings (files: the committed prototype's; damping is not in them)
DAMPED = PROTOTYPE.replace(b_motor=0.05, b_roll=0.3)
Q = np.array([0.3, 1.1, -0.4, 0.2, -0.1, 0.5, -0.2, 0.9, 0.1])
QD_RAW = np.array([0.2, -0.1, 0.3, 0.15, -0.25, 0.4, -0.3, 0.1, 0.2])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rotation(q):
    """W_R_B of the paper's z-x-z Euler angles."""
    return _rz(q[0]) @ _rx(q[1]) @ _rz(q[2])


def _world_omega(q, qd):
    """phi_d e_z + theta_d Rz(phi) e_x + psi_d Rz(phi) Rx(theta) e_z."""
    return (qd[0] * np.array([0.0, 0.0, 1.0]) + qd[1] * _rz(q[0])[:, 0]
            + qd[2] * (_rz(q[0]) @ _rx(q[1]))[:, 2])


def _free_flyer_velocity(p, q, qd):
    """Pinocchio's v = [B_v, B_omega, a_d] (10,) of paper (q, qd), written out."""
    Rm = _rotation(q)
    return np.concatenate([Rm.T @ np.array([qd[3], qd[4], 0.0]), Rm.T @ _world_omega(q, qd),
                           qd[5:]])


def _rolling(p, q, qd):
    """qd projected M-orthogonally onto the Lagrangian's A(q) qd = 0 (a rolling state)."""
    M, A = lagrangian.mass_matrix(q, p), lagrangian.constraint_matrix(q, p)
    MiA = np.linalg.solve(M, A.T)
    return qd - MiA @ np.linalg.solve(A @ MiA, A @ qd)


def _ground_offset(p):
    """Pinocchio's potential minus the Lagrangian's: the centre sits at height R."""
    return p.g * (p.M + 4 * p.m) * p.R


@pytest.fixture()
def python_only(monkeypatch):
    """The Python integrator for every run of the test."""
    monkeypatch.setenv("CROSSVAL_NATIVE", "0")


# -- construction ---------------------------------------------------------------------------
def test_models_loaded_with_the_params_gravity_and_a_free_flyer_root():
    p = PROTOTYPE.replace(g=3.7)
    eng = pm.PinocchioEngine(p)
    for m in (eng.model, eng.fmodel):
        assert m.gravity.linear.tolist() == [0.0, 0.0, -3.7]
    assert eng.fmodel.joints[1].shortname() == "JointModelFreeFlyer"
    assert (eng.fmodel.nq, eng.fmodel.nv, eng.model.nq, eng.model.nv) == (11, 10, 9, 9)
    assert eng.params is p


def test_paper_file_without_the_nine_joints_is_a_model_error():
    """The floating file given as the paper file: its missing joints named (Pinocchio's
    getJointId of an unknown name is out of range: an IndexError before)."""
    files = base.ModelFiles.committed(PAPER)
    swapped = base.ModelFiles(floating_urdf=files.floating_urdf, paper_urdf=files.floating_urdf,
                              mjcf=files.mjcf)
    with pytest.raises(ModelError) as exc:
        pm.PinocchioEngine(PAPER, swapped)
    assert str(exc.value) == (
        f"{files.floating_urdf}: no joint root_phi, root_theta, root_psi, root_x, root_y "
        "(expected root_phi, root_theta, root_psi, root_x, root_y, pendulum_1, pendulum_2, "
        "pendulum_3, pendulum_4)")


def _edited(tmp_path, coords, old, new):
    """The committed robot's ``coords`` URDF with ``old`` replaced by ``new``, lint-clean."""
    text = models.urdf_text(PAPER, coords)
    assert text.count(old) == 1
    path = tmp_path / f"{coords}.urdf"
    path.write_text(text.replace(old, new))
    assert models.lint(path) == []
    return path


def test_paper_file_with_a_planar_root_is_a_model_error(tmp_path):
    """root_x as a 3-dof planar joint: all nine names present, but nv = 11."""
    files = base.ModelFiles.committed(PAPER)
    path = _edited(tmp_path, "paper_coords", '<joint name="root_x" type="prismatic"',
                   '<joint name="root_x" type="planar"')
    bad = base.ModelFiles(floating_urdf=files.floating_urdf, paper_urdf=path, mjcf=files.mjcf)
    with pytest.raises(ModelError) as exc:
        pm.PinocchioEngine(PAPER, bad)
    assert str(exc.value) == (f"{path}: expected the 9 joints ['root_phi', 'root_theta', "
                              "'root_psi', 'root_x', 'root_y', 'pendulum_1', 'pendulum_2', "
                              "'pendulum_3', 'pendulum_4']")


@pytest.mark.parametrize("joint_type, message", [
    ("planar", "expected the free-flyer root then 1-dof pendulum joints"),
    ("spherical", "pinocchio could not load the model: The file "),
    ("renamed", "no joint pendulum_2 (expected pendulum_1, pendulum_2, pendulum_3, pendulum_4)"),
])
def test_floating_file_refused_is_a_one_line_model_error(tmp_path, joint_type, message):
    """A lint-clean file whose pendulum_2 is a 3-dof planar joint (Pinocchio loads it), of a
    type URDF does not know (Pinocchio refuses it), or renamed."""
    files = base.ModelFiles.committed(PAPER)
    old = '<joint name="pendulum_2" type="revolute"'
    new = ('<joint name="pendulum_9" type="revolute"' if joint_type == "renamed"
           else f'<joint name="pendulum_2" type="{joint_type}"')
    path = _edited(tmp_path, "floating", old, new)
    bad = base.ModelFiles(floating_urdf=path, paper_urdf=files.paper_urdf, mjcf=files.mjcf)
    with pytest.raises(ModelError) as exc:
        pm.PinocchioEngine(PAPER, bad)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: {message}") and "\n" not in msg


def test_crba_probe_finds_the_full_matrix_of_this_pinocchio(monkeypatch):
    """Pinocchio 4.1's crba fills both triangles (ENGINE-NOTES); the probe, run afresh, says so."""
    assert int(pin.__version__.split(".")[0]) >= 4
    eng = pm.PinocchioEngine(PAPER)
    monkeypatch.setattr(pm, "_CRBA_FILLS_BOTH", None)
    pm._probe_crba(eng.fmodel, eng.fdata)
    assert pm._CRBA_FILLS_BOTH is True


def test_symmetric_fills_the_lower_triangle_for_an_older_pinocchio(monkeypatch):
    """Where crba fills only the upper triangle, _symmetric mirrors it; where it fills both, the
    matrix is returned as it is."""
    A = np.random.default_rng(2).normal(size=(10, 10))
    A = A + A.T
    monkeypatch.setattr(pm, "_CRBA_FILLS_BOTH", False)
    assert np.array_equal(pm._symmetric(np.triu(A)), A)
    monkeypatch.setattr(pm, "_CRBA_FILLS_BOTH", True)
    assert pm._symmetric(A) is A


# -- paper-coordinate terms -----------------------------------------------------------------
@pytest.mark.parametrize("params", [PROTOTYPE, PAPER], ids=["prototype", "paper"])
def test_mass_bias_gravity_constraint_equal_the_lagrangian(params):
    eng = pm.PinocchioEngine(params)
    rng = np.random.default_rng(7)
    for q, qd in [(Q, QD_RAW)] + [(rng.uniform(-2, 2, 9), rng.normal(size=9)) for _ in range(3)]:
        q = q.copy()
        q[1] = 1.1 if abs(math.sin(q[1])) < 0.2 else q[1]
        M = lagrangian.mass_matrix(q, params)
        G = lagrangian.gravity(q, params)
        assert np.max(np.abs(eng.mass_matrix(q) - M)) < 1e-13
        assert np.max(np.abs(eng.gravity(q) - G)) < 1e-13
        assert np.max(np.abs(eng.bias(q, qd) - lagrangian.coriolis(q, qd, params) - G)) < 1e-13
        assert np.max(np.abs(eng.constraint_matrix(q) - lagrangian.constraint_matrix(q, params))) \
            < 1e-13
        assert abs(eng.energy(q, qd) - lagrangian.energy(q, qd, params)
                   - _ground_offset(params)) < 1e-12


def test_shell_pose_is_the_centre_at_height_r_and_the_euler_rotation():
    eng = pm.PinocchioEngine(PROTOTYPE)
    p, Rm = eng.shell_pose(Q)
    assert np.max(np.abs(p - [Q[3], Q[4], PROTOTYPE.R])) < 1e-15
    assert np.max(np.abs(Rm - _rotation(Q))) < 1e-15


def test_floating_state_is_the_free_flyer_written_out():
    eng = pm.PinocchioEngine(PROTOTYPE)
    qf, vf = eng.floating_state(Q, QD_RAW)
    assert qf.shape == (11,) and vf.shape == (10,)
    assert qf[:3].tolist() == [Q[3], Q[4], PROTOTYPE.R]
    x, y, z, w = qf[3:7]
    assert abs(x * x + y * y + z * z + w * w - 1.0) < 1e-15
    assert np.max(np.abs(pin.Quaternion(w, x, y, z).toRotationMatrix() - _rotation(Q))) < 1e-15
    assert qf[7:].tolist() == Q[5:].tolist()
    assert np.max(np.abs(vf - _free_flyer_velocity(PROTOTYPE, Q, QD_RAW))) < 1e-15


def test_floating_mass_matrix_is_the_paper_one_seen_through_the_velocity_map():
    """K = 1/2 v^T M_f v = 1/2 qd^T M qd for every qd: V^T M_f V = M, V the hand map."""
    eng = pm.PinocchioEngine(PROTOTYPE)
    Mf = eng.floating_mass_matrix(Q)
    assert Mf.shape == (10, 10) and np.array_equal(Mf, Mf.T)
    V = np.array([_free_flyer_velocity(PROTOTYPE, Q, e) for e in np.eye(9)]).T
    assert np.max(np.abs(V.T @ Mf @ V - lagrangian.mass_matrix(Q, PROTOTYPE))) < 1e-13
    assert abs(Mf[0, 0] - (PROTOTYPE.M + 4 * PROTOTYPE.m)) < 1e-14


@pytest.mark.parametrize("alpha", [np.zeros(4), np.array([0.3, -1.2, 2.0, 0.7])])
def test_facts_follow_from_the_parameters(alpha):
    eng = pm.PinocchioEngine(PROTOTYPE)
    got = eng.facts(alpha)
    want = base.expected_facts(PROTOTYPE, alpha)
    assert abs(got.total_mass - (PROTOTYPE.M + 4 * PROTOTYPE.m)) < 1e-14
    for field in ("com", "inertia", "joint_axes", "bob_positions"):  # NaN fails each
        assert np.max(np.abs(getattr(got, field) - getattr(want, field))) < 1e-14, field


def test_bad_vectors_name_the_argument():
    """One-line ParameterErrors naming the argument, in every public entry point."""
    eng = pm.PinocchioEngine(PAPER)
    short, q = np.zeros(8), np.zeros(9)
    q[1] = 1.0
    calls = [("q", lambda: eng.mass_matrix(short)), ("q", lambda: eng.bias(short, q)),
             ("qd", lambda: eng.bias(q, short)), ("q", lambda: eng.gravity(short)),
             ("q", lambda: eng.shell_pose(short)), ("q", lambda: eng.energy(short, q)),
             ("qd", lambda: eng.energy(q, short)), ("q", lambda: eng.constraint_matrix(short)),
             ("q0", lambda: eng.closed_loop_plant(short, q)),
             ("qd0", lambda: eng.closed_loop_plant(q, short))]
    for name, call in calls:
        with pytest.raises(ParameterError) as exc:
            call()
        assert str(exc.value) == f"{name}: expected shape (9,), got shape (8,)"
    with pytest.raises(ParameterError) as exc:
        eng.facts(np.zeros(3))
    assert str(exc.value) == "alpha: expected shape (4,), got shape (3,)"


# -- library and settings -------------------------------------------------------------------
def test_versions_are_the_librarys():
    eng = pm.PinocchioEngine(PAPER)
    assert eng.versions() == {"pinocchio": pin.__version__}
    assert pin.__version__ == importlib.metadata.version("pin")


def test_settings_say_what_runs(monkeypatch):
    eng = pm.PinocchioEngine(PAPER)
    s = eng.settings()
    assert s["integrator"].startswith("RKMK-DOP853") and "adaptive" in s["integrator"]
    assert (s["rtol"], s["atol"], s["dt"], s["project"]) == (1e-12, 1e-14, None, True)
    assert s["chart_max_span"] == charts.CHART_MAX_SPAN
    assert s["chart_max_angle"] == charts.CHART_MAX_ANGLE
    assert s["constraint"] == "bilateral rolling, 3 rows, KKT (pinocchio.forwardDynamics)"
    monkeypatch.setenv("CROSSVAL_NATIVE", "0")
    assert eng.settings()["backend"] == "python (CROSSVAL_NATIVE=0)"


def test_native_blocker_names_the_reason(monkeypatch):
    eng = pm.PinocchioEngine(PAPER)
    monkeypatch.setenv("CROSSVAL_NATIVE", "auto")
    assert eng._native_blocker(None, np.zeros(4)) is None
    assert eng._native_blocker(lambda t, q, qd: np.zeros(4), None) == "a callable torque"
    assert eng._native_blocker(None, np.zeros(3)) == "a torque of shape (3,)"
    eng._record = eng._record  # an instance attribute shadowing the method
    assert eng._native_blocker(None, np.zeros(4)) == "_record is overridden"

    class Sub(pm.PinocchioEngine):
        def _paper_of(self, qq, vv, t, prev=None):
            return super()._paper_of(qq, vv, t, prev)

    assert Sub(PAPER)._native_blocker(None, np.zeros(4)) == "_paper_of is overridden"
    monkeypatch.setenv("CROSSVAL_NATIVE", "0")
    assert eng._native_blocker(None, np.zeros(4)) == "CROSSVAL_NATIVE=0"


def test_native_or_why_passes_a_failed_build_on_unless_required(monkeypatch):
    eng = pm.PinocchioEngine(PAPER)

    def broken():
        raise EngineNotAvailable("no compiler here")

    monkeypatch.setenv("CROSSVAL_NATIVE", "auto")
    assert eng._native_or_why(None, np.zeros(4), lambda: "built") == ("built", None)
    assert eng._native_or_why(None, np.zeros(4), broken) == (None, "no compiler here")
    assert eng._native_or_why(lambda t, q, qd: 0, None, broken) == (None, "a callable torque")
    monkeypatch.setenv("CROSSVAL_NATIVE", "require")
    with pytest.raises(EngineNotAvailable, match="^no compiler here$"):
        eng._native_or_why(None, np.zeros(4), broken)


def test_integrator_options():
    assert pm._integrator_of(None, None, 1e-9, 1e-9) == "DOP853"
    assert pm._integrator_of(None, 1e-3, 1e-9, 1e-9) == "rkmk4"
    assert pm._integrator_of("rkmk4", None, 1, 1) == "rkmk4"  # int tolerances are numbers
    for bad in (float("inf"), -float("inf"), False, "1e-9"):
        with pytest.raises(ParameterError, match="^rtol: ") as exc:
            pm._integrator_of(None, None, bad, 1e-9)
        assert repr(bad) in str(exc.value) and "must be a finite number > 0" in str(exc.value)
    with pytest.raises(ParameterError) as exc:
        pm._integrator_of("rk45", None, 1e-9, 1e-9)
    assert str(exc.value) == "integrator: unknown integrator 'rk45'; known: DOP853, rkmk4"
    with pytest.raises(ParameterError) as exc:
        pm._integrator_of("DOP853", 0.001, 1e-9, 1e-9)
    assert str(exc.value) == "dt: 0.001 is the rkmk4 step; DOP853 is adaptive (rtol, atol)"


# -- the rolling constraint -----------------------------------------------------------------
def test_contact_jacobian_is_the_velocity_of_the_lowest_shell_point():
    eng = pm.PinocchioEngine(PROTOTYPE)
    rng = np.random.default_rng(3)
    qf, _ = eng.floating_state(Q, QD_RAW)
    J, W_R_B = eng._contact_jacobian(qf)
    assert np.max(np.abs(W_R_B - _rotation(Q))) < 1e-15
    for _ in range(5):
        v = rng.normal(size=10)
        W_v, W_w = W_R_B @ v[:3], W_R_B @ v[3:6]
        want = W_v + np.cross(W_w, [0.0, 0.0, -PROTOTYPE.R])
        assert np.max(np.abs(J @ v - want)) < 1e-15


def _projection(M, rows, v):
    """argmin (w - v)^T M (w - v) subject to rows w = 0, by its KKT system."""
    n, k = len(v), len(rows)
    K = np.block([[M, rows.T], [rows, np.zeros((k, k))]])
    return np.linalg.solve(K, np.concatenate([M @ v, np.zeros(k)]))[:n]


def test_projections_are_the_m_orthogonal_ones():
    eng = pm.PinocchioEngine(PROTOTYPE)
    qf, _ = eng.floating_state(Q, QD_RAW)
    v = np.random.default_rng(4).normal(size=10)
    M = eng.floating_mass_matrix(Q)
    v_still = v.copy()
    v_still[6:] = 0.0  # a locked run's pendulums are still
    W_R_B = _rotation(Q)
    r = np.array([0.0, 0.0, -PROTOTYPE.R])
    # the rolling rows written out: W_v + W_omega x r = W_R_B B_v - [r]x W_R_B B_omega
    rx = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    rows = np.hstack([W_R_B, -rx @ W_R_B, np.zeros((3, 4))])
    got = eng._project(qf, v)
    assert np.max(np.abs(got - _projection(M, rows, v))) < 1e-12
    assert np.max(np.abs(rows @ got)) < 1e-14
    locked_rows = np.vstack([rows, np.eye(10)[6:]])
    got = eng._project_locked(qf, v_still)
    assert np.array_equal(got[6:], np.zeros(4))
    assert np.max(np.abs(got - _projection(M, locked_rows, v_still))) < 1e-12
    assert np.array_equal(eng._project_locked(qf, v), got)  # the pendulums' rates dropped


def test_rolling_accelerations_are_the_lagrangians():
    """At a rolling state with torques: the multiplier is the ground force (horizontal: the
    Lagrangian's multipliers; vertical: its normal force), M is full and J v = 0."""
    p = PROTOTYPE
    eng = pm.PinocchioEngine(p)
    qd = _rolling(p, Q, QD_RAW)
    tau = np.array([0.3, -0.2, 0.1, 0.05])
    qdd, lam_xy = lagrangian.accelerations(Q, qd, tau, p, return_multipliers=True)
    N = lagrangian.contact_normal_force(Q, qd, qdd, p)
    qf, vf = eng.floating_state(Q, qd)
    tg = np.zeros(10)
    tg[6:] = tau
    for locked in (False, True):
        a, lam, M, J = (eng.rolling_accelerations(qf, vf, tg, True) if locked
                        else eng.rolling_accelerations(qf, vf, tg))  # default: not locked
        assert np.array_equal(M, M.T)
        assert np.max(np.abs(M - eng.floating_mass_matrix(Q))) < 1e-13
        assert np.max(np.abs(J @ vf)) < 1e-14
        if not locked:
            assert np.max(np.abs(lam[:2] - lam_xy)) < 1e-12
            assert abs(lam[2] - N) < 1e-12
            # the pendulums' accelerations are the paper's a_dd
            assert np.max(np.abs(a[6:] - qdd[5:])) < 1e-12
        else:
            assert np.max(np.abs(a[6:])) < 1e-12


# -- simulation, Python integrator ----------------------------------------------------------
def _torque_counting(calls):
    def tau(t, q, qd):
        calls.append(t)
        return np.array([0.3 * np.sin(5 * t), -0.2, 0.1 * q[5], -0.05 * qd[6]])
    return tau


def _assert_like_the_lagrangian(a, b, p, tol_q, tol_f):
    assert np.max(np.abs(a.q - b.q)) < tol_q
    assert np.max(np.abs(a.qd - b.qd)) < 10 * tol_q
    assert np.max(np.abs(a.normal_force - b.normal_force)) < tol_f
    assert np.max(np.abs(a.tangential_force - b.tangential_force)) < tol_f
    assert np.max(np.abs(a.work - b.work)) < tol_q
    assert np.max(np.abs(a.energy - b.energy - _ground_offset(p))) < tol_q


def test_damped_callable_torque_dop853_is_the_lagrangian():
    """Both dampings and a state-dependent torque, 0.2 s; measured 1e-13 on q, 4e-13 on the
    forces. Counts: one torque call per acceleration solve (nfev); charts per segment of
    0.05 s: ceil(0.05 / CHART_MAX_SPAN) = 3 (the spin stays under 10 rad/s)."""
    p = DAMPED
    eng = pm.PinocchioEngine(p)
    qd0 = _rolling(p, Q, QD_RAW)
    calls = []
    t0 = time.perf_counter()
    a = eng.simulate((Q, qd0), 0.2, tau=_torque_counting(calls), n_samples=5)
    elapsed = time.perf_counter() - t0
    b = lagrangian.simulate((Q, qd0), 0.2, tau=_torque_counting([]), params=p, n_samples=5)
    _assert_like_the_lagrangian(a, b, p, 1e-12, 1e-11)
    assert np.array_equal(a.height, np.full(5, p.R))
    assert np.max(a.constraint_residual) < 1e-13
    assert a.source == "pinocchio" and np.array_equal(a.t, np.linspace(0.0, 0.2, 5))
    assert a.meta["nfev"] == len(calls)
    assert a.meta["charts"] == 4 * math.ceil(0.05 / charts.CHART_MAX_SPAN)
    assert 0 < a.meta["steps"] < a.meta["nfev"] / 6
    assert a.meta["pinocchio"] == pin.__version__ and 0 < a.meta["wall_time_s"] <= elapsed
    s = a.settings
    assert s["backend"] == "python (a callable torque)"
    assert (s["rtol"], s["atol"], s["project"], s["lock"]) == (1e-12, 1e-14, True, "none")
    assert s["gravity"] == [0.0, 0.0, -p.g] and s["integrator"].startswith("RKMK-DOP853")


def test_damped_callable_torque_rkmk4_is_the_lagrangian():
    """The same run by RKMK4 at dt 1e-3 (error ~ dt^4: measured 2e-10 on q). 0.05 s between
    samples: 50 steps each, 200 in all, 4 torque calls per step and one per sample."""
    p = DAMPED
    eng = pm.PinocchioEngine(p)
    qd0 = _rolling(p, Q, QD_RAW)
    calls = []
    t0 = time.perf_counter()
    a = eng.simulate((Q, qd0), 0.2, tau=_torque_counting(calls), n_samples=5, dt=1e-3)
    elapsed = time.perf_counter() - t0
    assert 0 < a.meta["wall_time_s"] <= elapsed and a.scenario == "custom"
    b = lagrangian.simulate((Q, qd0), 0.2, tau=_torque_counting([]), params=p, n_samples=5)
    _assert_like_the_lagrangian(a, b, p, 2e-9, 1e-8)
    assert np.array_equal(a.height, np.full(5, p.R))
    assert a.meta["steps"] == 200 and a.meta["nfev"] == len(calls) == 4 * 200 + 5
    s = a.settings
    assert s["integrator"] == "RKMK4 (Lie group, classical RK4 tableau)"
    assert (s["rtol"], s["atol"], s["project"], s["lock"]) == (None, None, True, "none")
    assert abs(s["dt"] - 1e-3) < 1e-18 and s["backend"] == "python (rkmk4 is not compiled)"
    assert s["gravity"] == [0.0, 0.0, -p.g]


def test_rkmk4_without_dt_steps_at_the_default_step():
    """integrator="rkmk4" alone: DEFAULT_DT = 5e-4, 0.01 s between samples: 20 steps each."""
    eng = pm.PinocchioEngine(PAPER)
    a = eng.simulate("double_half", 0.02, n_samples=3, integrator="rkmk4")
    assert a.settings["dt"] == 5e-4 and a.meta["steps"] == 40 and a.scenario == "double_half"
    assert np.array_equal(eng.simulate("double_half", 0.02).t, np.linspace(0.0, 0.02, 501))
    assert a.meta["nfev"] == 4 * 40 + 3


@pytest.mark.parametrize("dt", [None, 1e-3], ids=["dop853", "rkmk4"])
def test_unprojected_run_keeps_the_energy_balance(python_only, dt):
    """project=False: no height reset, no projection; the recorded energy needs the full M
    (Pinocchio's forwardDynamics fills only its upper triangle)."""
    p = PROTOTYPE
    eng = pm.PinocchioEngine(p)
    qd0 = _rolling(p, Q, QD_RAW)
    a = eng.simulate((Q, qd0), 0.1, n_samples=3, dt=dt, project=False, tau=np.zeros(4))
    b = lagrangian.simulate((Q, qd0), 0.1, params=p, n_samples=3)
    _assert_like_the_lagrangian(a, b, p, 2e-9, 1e-8)
    assert a.settings["project"] is False
    assert np.max(np.abs(a.height - p.R)) < 1e-12


def test_angles_are_unwrapped_across_pi(python_only):
    """psi starts at 3.1 rad spinning at 2 rad/s: it passes pi within 0.03 s; the output
    follows it continuously, as the Lagrangian's does."""
    p = PROTOTYPE
    eng = pm.PinocchioEngine(p)
    q0 = Q.copy()
    q0[0], q0[2] = -3.1, 3.1
    qd0 = _rolling(p, q0, np.array([-2.0, 0.0, 2.0, 0, 0, 0, 0, 0, 0]))
    a = eng.simulate((q0, qd0), 0.1, n_samples=6, tau=np.zeros(4))
    b = lagrangian.simulate((q0, qd0), 0.1, params=p, n_samples=6)
    assert a.q[-1, 2] > math.pi and a.q[-1, 0] < -math.pi
    assert np.max(np.abs(a.q - b.q)) < 1e-11


def test_fast_spin_splits_segments_by_the_chart_angle(python_only):
    """Charts per segment: ceil(span / min(CHART_MAX_SPAN, CHART_MAX_ANGLE / |omega|)), omega
    the body rate at the segment's start (here 39 and 48 rad/s, so the angle rule decides)."""
    p = PROTOTYPE
    eng = pm.PinocchioEngine(p)
    qd0 = _rolling(p, Q, np.array([0.0, 0.0, 100.0, 0, 0, 0, 0, 0, 0]))
    a = eng.simulate((Q, qd0), 0.1, n_samples=3, tau=np.zeros(4))
    want = 0
    for k in range(2):
        omega = np.linalg.norm(_world_omega(a.q[k], a.qd[k]))
        limit = min(charts.CHART_MAX_SPAN, charts.CHART_MAX_ANGLE / omega)
        want += math.ceil(0.05 / limit - 1e-9)
    assert want > 2 * math.ceil(0.05 / charts.CHART_MAX_SPAN)
    assert a.meta["charts"] == want
    b = lagrangian.simulate((Q, qd0), 0.1, params=p, n_samples=3)
    # psi turns by more than pi between samples: the two agree modulo 2 pi there
    d = a.q - b.q
    d[:, :3] = np.angle(np.exp(1j * d[:, :3]))
    assert np.max(np.abs(d)) < 1e-10


@pytest.mark.parametrize("dt", [None, 1e-3], ids=["dop853", "rkmk4"])
def test_locked_run_holds_the_pendulums_as_the_lagrangian(python_only, dt):
    p = PROTOTYPE
    eng = pm.PinocchioEngine(p)
    qd_raw = QD_RAW.copy()
    qd_raw[5:] = 0.0
    A = lagrangian.constraint_matrix(Q, p)[:, :5]
    M = lagrangian.mass_matrix(Q, p)[:5, :5]
    MiA = np.linalg.solve(M, A.T)
    qd0 = qd_raw.copy()
    qd0[:5] -= MiA @ np.linalg.solve(A @ MiA, A @ qd_raw[:5])
    a = eng.simulate((Q, qd0), 0.1, n_samples=3, dt=dt, locked=True)
    b = lagrangian.simulate((Q, qd0), 0.1, params=p, n_samples=3, locked=True)
    assert np.max(np.abs(a.q[:, 5:] - Q[5:])) < 1e-15
    assert np.array_equal(a.qd[:, 5:], np.zeros((3, 4)))
    assert np.max(np.abs(a.q - b.q)) < 2e-9
    assert np.max(np.abs(a.normal_force - b.normal_force)) < 1e-8
    assert a.settings["lock"] == lagrangian.LOCK_MECHANISM


def test_gravity_option_is_used_and_restored(python_only):
    """A tilted gravity as the Lagrangian's; the models' gravity is (0, 0, -g) afterwards, also
    after a run that raised."""
    p = PROTOTYPE
    eng = pm.PinocchioEngine(p)
    qd0 = _rolling(p, Q, QD_RAW)
    g = [0.8, -0.5, -4.0]
    a = eng.simulate((Q, qd0), 0.1, n_samples=3, gravity=g, tau=np.zeros(4))
    b = lagrangian.simulate((Q, qd0), 0.1, params=p, n_samples=3, gravity=g)
    assert np.max(np.abs(a.q - b.q)) < 1e-11
    assert np.max(np.abs(a.normal_force - b.normal_force)) < 1e-10
    assert a.settings["gravity"] == g
    assert eng.fmodel.gravity.linear.tolist() == [0.0, 0.0, -p.g]

    def failing(t, q, qd):
        if t > 0.01:
            raise RuntimeError("torque failed")
        return np.zeros(4)

    with pytest.raises(RuntimeError, match="torque failed"):
        eng.simulate((Q, qd0), 0.1, n_samples=3, gravity=g, tau=failing)
    assert eng.fmodel.gravity.linear.tolist() == [0.0, 0.0, -p.g]
    assert eng.model.gravity.linear.tolist() == [0.0, 0.0, -p.g]


# -- the closed-loop plant ------------------------------------------------------------------
@pytest.mark.parametrize("native", ["auto", "0"])
def test_plant_follows_the_lagrangian_under_held_torques(monkeypatch, native):
    """Two held torques, 0.05 s each, against the Lagrangian driven by the same steps."""
    monkeypatch.setenv("CROSSVAL_NATIVE", native)
    p = DAMPED
    eng = pm.PinocchioEngine(p)
    qd0 = _rolling(p, Q, QD_RAW)
    plant = eng.closed_loop_plant(Q, qd0)
    s0 = plant.state()
    assert s0.t == 0.0 and np.max(np.abs(s0.W_R_B - _rotation(Q))) < 1e-15
    assert np.max(np.abs(s0.W_v - [qd0[3], qd0[4], 0.0])) < 1e-14
    taus = [np.array([0.3, -0.2, 0.1, 0.05]), np.array([-0.1, 0.4, 0.0, -0.3])]
    for tau in taus:
        plant.advance(tau, 0.05)

    b = lagrangian.simulate((Q, qd0), 0.05, tau=taus[0], params=p, n_samples=2)
    b = lagrangian.simulate((b.q[-1], b.qd[-1]), 0.05, tau=taus[1], params=p, n_samples=2)
    s = plant.state()
    assert abs(s.t - 0.1) < 1e-15
    assert s.W_p[2] == p.R  # the height reset after each chart, exactly
    q, qd = b.q[-1], b.qd[-1]
    assert np.max(np.abs(s.W_p - [q[3], q[4], p.R])) < 1e-11
    assert np.max(np.abs(s.W_R_B - _rotation(q))) < 1e-11
    assert np.max(np.abs(s.W_v - [qd[3], qd[4], 0.0])) < 1e-10
    assert np.max(np.abs(s.B_omega - _rotation(q).T @ _world_omega(q, qd))) < 1e-10
    assert np.max(np.abs(s.alpha - q[5:])) < 1e-11
    assert np.max(np.abs(s.alpha_d - qd[5:])) < 1e-10
    st = plant.settings()
    assert (st["rtol"], st["atol"], st["project"]) == (1e-12, 1e-14, True)
    assert st["nfev"] > 0 and st["backend"].startswith("python (" if native == "0" else "native")
    monkeypatch.setenv("CROSSVAL_NATIVE", "auto" if native == "0" else "0")
    assert plant.settings()["backend"] == st["backend"]  # what the plant runs, not the default now
    with pytest.raises(ParameterError, match="^pinocchio plant: duration"):
        plant.advance(taus[0], 0.0)
    with pytest.raises(ParameterError, match="^tau: "):
        plant.advance(np.zeros(3), 0.05)


# -- model checks and runs the committed files never exercise -------------------------------
def test_crba_probe_runs_when_an_engine_is_built(monkeypatch):
    """The probe's cache emptied, a new engine fills it from its own model: crba at dense
    pendulum angles, its two triangles compared here."""
    monkeypatch.setattr(pm, "_CRBA_FILLS_BOTH", None)
    eng = pm.PinocchioEngine(PAPER)
    q = pin.neutral(eng.fmodel)
    q[-4:] = [0.5, -1.3, 0.8, 2.2]
    M = pin.crba(eng.fmodel, eng.fmodel.createData(), q)
    assert np.any(np.tril(M, -1)) and np.array_equal(np.tril(M, -1), np.triu(M, 1).T)
    assert pm._CRBA_FILLS_BOTH is True


def _with_extra_joint(tmp_path, coords, parent):
    """The committed ``coords`` URDF with one more revolute joint 'zz_extra' (sorted after the
    robot's joints) carrying a small link under ``parent``."""
    text = models.urdf_text(PAPER, coords)
    extra = (f'  <link name="extra_link">\n    <inertial>\n      <origin xyz="0 0 0" rpy="0 0 0" />\n'
             f'      <mass value="0.1" />\n      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" '
             f'iyz="0" izz="1e-3" />\n    </inertial>\n  </link>\n'
             f'  <joint name="zz_extra" type="revolute">\n    <parent link="{parent}" />\n'
             f'    <child link="extra_link" />\n    <origin xyz="0 0 0" rpy="0 0 0" />\n'
             f'    <axis xyz="1 0 0" />\n    <limit lower="-1" upper="1" effort="1" velocity="1" />\n'
             f'  </joint>\n</robot>')
    path = tmp_path / f"{coords}_extra.urdf"
    path.write_text(text.replace("</robot>", extra))
    assert models.lint(path) == []
    return path


def test_paper_file_with_a_tenth_joint_is_a_model_error(tmp_path):
    """All nine joints at dofs 0..8 and one more after them: nv = 10 is refused."""
    files = base.ModelFiles.committed(PAPER)
    path = _with_extra_joint(tmp_path, "paper_coords", "bob_4")
    model = pin.buildModelFromUrdf(str(path))
    assert model.nv == 10 and model.joints[model.getJointId("zz_extra")].idx_v == 9
    bad = base.ModelFiles(floating_urdf=files.floating_urdf, paper_urdf=path, mjcf=files.mjcf)
    with pytest.raises(ModelError, match=r"^.*: expected the 9 joints \['root_phi'"):
        pm.PinocchioEngine(PAPER, bad)


def test_floating_file_with_an_extra_joint_is_a_model_error(tmp_path):
    """The free-flyer and four 1-dof pendulums present, plus an eleventh dof: refused (the
    pendulum torques would otherwise be written as if nv were 10)."""
    files = base.ModelFiles.committed(PAPER)
    path = _with_extra_joint(tmp_path, "floating", "shell")
    bad = base.ModelFiles(floating_urdf=path, paper_urdf=files.paper_urdf, mjcf=files.mjcf)
    with pytest.raises(ModelError) as exc:
        pm.PinocchioEngine(PAPER, bad)
    assert str(exc.value) == (f"{path}: expected the free-flyer root then 1-dof pendulum joints "
                              "(10 dofs; the file has 11)")


def _pendulum_1_last(tmp_path, params):
    """The committed floating URDF with pendulum_1 hung from a fixed mount link 'zz_mount_1' of
    the shell: the same robot, but Pinocchio numbers pendulum_1's dof after the others."""
    text = models.urdf_text(params, "floating")
    old = '<joint name="pendulum_1" type="revolute">\n    <parent link="shell" />'
    assert text.count(old) == 1
    mount = ('<link name="mount_1">\n    <inertial>\n      <origin xyz="0 0 0" rpy="0 0 0" />\n'
             '      <mass value="1e-12" />\n      <inertia ixx="1e-12" ixy="0" ixz="0" '
             'iyy="1e-12" iyz="0" izz="1e-12" />\n    </inertial>\n  </link>\n'
             '  <joint name="zz_mount_1" type="fixed">\n    <parent link="shell" />\n'
             '    <child link="mount_1" />\n    <origin xyz="0 0 0" rpy="0 0 0" />\n  </joint>\n'
             '  <joint name="pendulum_1" type="revolute">\n    <parent link="mount_1" />')
    path = tmp_path / "floating_permuted.urdf"
    path.write_text(text.replace(old, mount))
    assert models.lint(path) == []
    return path


@pytest.mark.parametrize("native", ["0", "auto"])
def test_pendulum_dofs_in_another_order_give_the_same_run(tmp_path, monkeypatch, native):
    """pendulum_1 at dof 9 and the others at 6..8: a damped run with motor torques is the
    committed file's run (the mount's 1e-12 kg moves nothing at this tolerance)."""
    monkeypatch.setenv("CROSSVAL_NATIVE", native)
    p = DAMPED
    committed = base.ModelFiles.for_params(p)
    path = _pendulum_1_last(tmp_path, p)
    eng = pm.PinocchioEngine(p, base.ModelFiles(floating_urdf=path, paper_urdf=committed.paper_urdf,
                                                mjcf=committed.mjcf))
    assert eng._pend_idx_v == [9, 6, 7, 8]
    ref = pm.PinocchioEngine(p, committed)
    assert ref._pend_idx_v == [6, 7, 8, 9]
    qd0 = _rolling(p, Q, QD_RAW)
    tau = np.array([0.3, -0.2, 0.1, 0.05])
    a = eng.simulate((Q, qd0), 0.05, n_samples=3, tau=tau)
    b = ref.simulate((Q, qd0), 0.05, n_samples=3, tau=tau)
    assert a.settings["backend"] == b.settings["backend"]
    assert np.max(np.abs(a.q - b.q)) < 1e-10 and np.max(np.abs(a.qd - b.qd)) < 1e-9
    assert np.max(np.abs(a.work - b.work)) < 1e-10
    tg, tq = eng._generalized_torque(0.0, pin.neutral(eng.fmodel), np.zeros(10), None, tau)
    assert np.array_equal(tq, tau)
    assert np.array_equal(tg[[9, 6, 7, 8]], tau) and not np.any(tg[:6])


def test_run_records_its_tolerances_and_scenario(python_only):
    eng = pm.PinocchioEngine(PROTOTYPE)
    a = eng.simulate("paper_free", 0.02, n_samples=2, rtol=1e-9, atol=1e-11)
    assert (a.settings["rtol"], a.settings["atol"]) == (1e-9, 1e-11)
    assert a.scenario == "paper_free"


def test_named_scenario_starts_scaled_to_the_robots_radius():
    """paper_free rolls at xd = 2 pi shell radii per second: 2 pi R m/s on the prototype."""
    p = PROTOTYPE
    a = pm.PinocchioEngine(p).simulate("paper_free", 0.02, n_samples=2)
    assert abs(a.qd[0, 3] - 2.0 * math.pi * p.R) < 1e-12
    assert a.q[0, 3] == 0.0 and a.q[0, 4] == 0.0


def test_default_settings_name_the_backend_a_constant_torque_run_uses(monkeypatch):
    monkeypatch.setenv("CROSSVAL_NATIVE", "auto")
    eng = pm.PinocchioEngine(PAPER)
    run = eng.simulate("paper_free", 0.01, n_samples=2)
    assert eng.settings()["backend"] == run.settings["backend"]
    assert "(None)" not in run.settings["backend"]


def test_angles_follow_a_fast_spin_sample_by_sample(python_only):
    """phi turns by 0.8 and then 2.7 rad between samples (3.5 rad over two): each sample is
    unwrapped to the one before it, so the output is the Lagrangian's, not modulo 2 pi."""
    p = PROTOTYPE
    eng = pm.PinocchioEngine(p)
    qd0 = _rolling(p, Q, np.array([0.0, 0.0, 40.0, 0, 0, 0, 0, 0, 0]))
    a = eng.simulate((Q, qd0), 0.2, n_samples=5, tau=np.zeros(4))
    b = lagrangian.simulate((Q, qd0), 0.2, params=p, n_samples=5)
    assert np.max(np.abs(np.diff(b.q[:, 0]))) < math.pi < abs(b.q[3, 0] - b.q[1, 0])
    assert np.max(np.abs(a.q - b.q)) < 1e-10
