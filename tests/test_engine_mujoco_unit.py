"""Unit tests of the MuJoCo adapter (crossval.engines.mujoco_), each against an expectation of its
own: the committed MJCF's numbers (parsed with xml.etree), MuJoCo's own API queried directly,
the robot parameters, the reference Lagrangian's energy, closed forms and hand computations.
The engine really runs; every run here is a few hundred steps at most."""

from __future__ import annotations

import math
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

from crossval import lagrangian, models
from crossval.engines import mujoco_
from crossval.engines.base import ModelFiles, expected_facts
from crossval.engines.mujoco_ import MujocoEngine
from crossval.errors import ModelError, ParameterError, SingularConfiguration
from crossval.foundations.conventions import FloatingState, euler_zxz_to_matrix
from crossval.foundations.params import PAPER, PROTOTYPE
from crossval.foundations.scenarios import get_scenario

MJCF = models.model_path("mjcf", PAPER)


# Built anew for each test (a few ms): mutmut credits a module-scoped fixture's construction to
# the first test that requests it only, so the constructor's mutants would meet one test.
@pytest.fixture
def eng() -> MujocoEngine:
    return MujocoEngine()


@pytest.fixture
def proto() -> MujocoEngine:
    return MujocoEngine(PROTOTYPE)


def _xml_option() -> dict[str, str]:
    return dict(ET.parse(MJCF).getroot().find("option").attrib)


def _xml_floor() -> dict[str, str]:
    root = ET.parse(MJCF).getroot()
    return dict(next(g for g in root.iter("geom") if g.get("name") == "floor").attrib)


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split()]


def _E_B(theta: float, psi: float) -> np.ndarray:
    """Body angular velocity from z-x-z Euler rates (paper Eq. 12), typed here by hand."""
    return np.array([[math.sin(psi) * math.sin(theta), math.cos(psi), 0.0],
                     [math.cos(psi) * math.sin(theta), -math.sin(psi), 0.0],
                     [math.cos(theta), 0.0, 1.0]])


def _E_W(phi: float, theta: float) -> np.ndarray:
    """World angular velocity from z-x-z Euler rates (paper Eq. 11), typed here by hand."""
    return np.array([[0.0, math.cos(phi), math.sin(phi) * math.sin(theta)],
                     [0.0, math.sin(phi), -math.cos(phi) * math.sin(theta)],
                     [1.0, 0.0, math.cos(theta)]])


def _quat(q) -> np.ndarray:
    """MuJoCo's own quaternion (w, x, y, z) of the z-x-z rotation of paper q."""
    out = np.zeros(4)
    mujoco.mju_mat2Quat(out, euler_zxz_to_matrix(*q[:3]).reshape(9))
    return out


def _random_state(rng) -> tuple[np.ndarray, np.ndarray]:
    q = np.concatenate([rng.uniform(-3, 3, 1), rng.uniform(0.4, 2.7, 1), rng.uniform(-3, 3, 1),
                        rng.uniform(-2, 2, 2), rng.uniform(-3, 3, 4)])
    return q, rng.normal(size=9)


def _variant(tmp_path: Path, old: str, new: str) -> ModelFiles:
    """The committed paper files with the MJCF text edited (old -> new, once)."""
    text = MJCF.read_text()
    assert text.count(old) == 1
    path = tmp_path / "variant.xml"
    path.write_text(text.replace(old, new))
    files = ModelFiles.committed(PAPER)
    return ModelFiles(floating_urdf=files.floating_urdf, paper_urdf=files.paper_urdf, mjcf=path)


# -- module functions -----------------------------------------------------------------------------
def test_load_model_names_the_file_and_mujocos_own_message(tmp_path):
    files = _variant(tmp_path, 'integrator="RK4"', 'integrator="RK5"')
    with pytest.raises(ValueError) as direct:
        mujoco.MjModel.from_xml_path(str(files.mjcf))
    first = str(direct.value).strip().splitlines()[0]
    with pytest.raises(ModelError) as err:
        mujoco_.load_model(files.mjcf)
    assert str(err.value) == f"{files.mjcf}: mujoco could not load the model: {first}"


def test_integrator_named_every_mujoco_integrator_in_any_case():
    for member, value in mujoco.mjtIntegrator.__members__.items():
        short = member[len("mjINT_"):]
        assert mujoco_.integrator_named(short.lower()) == value
        assert mujoco_.integrator_named(short) == value
    with pytest.raises(ParameterError) as err:
        mujoco_.integrator_named("rk5")
    assert str(err.value) == "integrator: unknown MuJoCo integrator 'rk5'"


def test_cone_named():
    assert mujoco_.cone_named("elliptic") == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert mujoco_.cone_named("pyramidal") == mujoco.mjtCone.mjCONE_PYRAMIDAL
    with pytest.raises(ParameterError) as err:
        mujoco_.cone_named("Elliptic")
    assert str(err.value) == "mujoco: cone 'Elliptic': expected one of elliptic, pyramidal"


def test_warning_counts_reads_every_counter(eng):
    data = mujoco.MjData(eng.model)
    assert mujoco_.warning_counts(data) == {}
    names = [n for n in mujoco.mjtWarning.__members__ if n != "mjNWARNING"]
    for k, name in enumerate(names):
        data.warning[int(mujoco.mjtWarning.__members__[name])].number = k + 1
    assert mujoco_.warning_counts(data) == {name: k + 1 for k, name in enumerate(names)}


def test_full_mass_matrix_columns_are_mujocos_M_times_unit_vectors(eng, rng):
    model, data = eng.model, eng.data
    eng.set_state(*_random_state(rng))
    mujoco.mj_forward(model, data)
    M = mujoco_.full_mass_matrix(model, data)
    cols = np.zeros((model.nv, model.nv))
    for i in range(model.nv):
        e, out = np.zeros(model.nv), np.zeros(model.nv)
        e[i] = 1.0
        mujoco.mj_mulM(model, data, out, e)
        cols[:, i] = out
    assert np.max(np.abs(M - cols)) <= 1e-14


@pytest.mark.parametrize("version, old", [("4.0.1", False), ("3.10.0", False), ("3.9.2", True),
                                          ("2.3.7", True), ("dev", False)])
def test_fullm_signature_by_version(monkeypatch, version, old):
    """mj_fullM took (model, dst, qM) before 3.10; an unparsable version means a new one. The
    version string is the function's only input (set here; MuJoCo itself is not replaced)."""
    monkeypatch.setattr(mujoco, "__version__", version)
    assert mujoco_._fullm_takes_qm() is old


def test_installed_mujoco_takes_data_in_mj_fullM():
    assert mujoco_._fullm_takes_qm() is False
    assert int(mujoco.__version__.split(".")[0]) >= 4


# -- the engine's model and coordinates -------------------------------------------------------------
def test_settings_are_the_committed_mjcfs(eng):
    opt, floor = _xml_option(), _xml_floor()
    g = _floats(opt["gravity"])
    assert eng.settings() == {
        "dt": float(opt["timestep"]), "integrator": opt["integrator"].upper(), "cone": opt["cone"],
        "impratio": float(opt["impratio"]), "tolerance": float(opt["tolerance"]),
        "iterations": int(opt["iterations"]), "solver": opt["solver"].upper(),
        "solref": _floats(floor["solref"]), "solimp": _floats(floor["solimp"]), "gravity": g,
        "condim": int(floor["condim"]), "friction": _floats(floor["friction"])[0],
        "dof_damping": 0.0, "dof_armature": 0.0, "dof_frictionloss": 0.0}
    assert g == [0.0, 0.0, -PAPER.g]


def test_settings_name_other_options(eng):
    """The names follow MuJoCo's enums: mjINT_EULER -> "Euler"... read from the model."""
    m = eng.model
    saved = (m.opt.integrator, m.opt.cone, m.opt.solver)
    try:
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        m.opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
        m.opt.solver = mujoco.mjtSolver.mjSOL_PGS
        s = eng.settings()
        assert (s["integrator"], s["cone"], s["solver"]) == ("IMPLICITFAST", "pyramidal", "PGS")
    finally:
        m.opt.integrator, m.opt.cone, m.opt.solver = saved
    assert eng.settings()["integrator"] == "RK4"


def test_versions_is_the_installed_library(eng):
    assert eng.versions() == {"mujoco": mujoco.__version__}


def test_set_state_writes_the_free_joint(eng, rng):
    """qpos = [x, y, R, quat wxyz, a]; qvel = [xd, yd, 0, E_B e_d, a_d] (MuJoCo's free joint)."""
    for _ in range(5):
        q, qd = _random_state(rng)
        eng.set_state(q, qd)
        d = eng.data
        assert np.array_equal(d.qpos[:3], [q[3], q[4], PAPER.R])
        quat = _quat(q)
        assert min(np.max(np.abs(d.qpos[3:7] - quat)), np.max(np.abs(d.qpos[3:7] + quat))) <= 1e-15
        assert np.array_equal(d.qpos[7:], q[5:])
        assert np.array_equal(d.qvel[:3], [qd[3], qd[4], 0.0])
        assert np.max(np.abs(d.qvel[3:6] - _E_B(q[1], q[2]) @ qd[:3])) <= 1e-14
        assert np.array_equal(d.qvel[6:], qd[5:])


def test_set_state_then_paper_state_round_trip(eng, proto, rng):
    for e in (eng, proto):
        for _ in range(10):
            q, qd = _random_state(rng)
            e.set_state(q, qd)
            q2, qd2 = e.paper_state()
            assert np.max(np.abs(q2 - q)) <= 1e-12
            assert np.max(np.abs(qd2 - qd)) <= 1e-12


def test_paper_state_names_where_at_gimbal_lock(eng):
    q = np.zeros(9)  # theta = 0: z-x-z gimbal lock
    eng.set_state(q, np.zeros(9))
    with pytest.raises(SingularConfiguration) as err:
        eng.paper_state(where="here")
    assert str(err.value).startswith("here: theta = ")
    with pytest.raises(SingularConfiguration) as err:
        eng.paper_state()
    assert str(err.value).startswith("theta = ")


def test_shell_pose_is_the_free_joint_pose(eng, rng):
    for _ in range(5):
        q, _ = _random_state(rng)
        W_p, W_R_B = eng.shell_pose(q)
        assert np.array_equal(W_p, [q[3], q[4], PAPER.R])
        assert np.max(np.abs(W_R_B - euler_zxz_to_matrix(*q[:3]))) <= 1e-15


def test_mass_bias_gravity_are_the_lagrangians(eng, proto, rng):
    """M, V + G and G in paper coordinates equal the hand-derived Lagrangian's (same robot)."""
    for e in (eng, proto):
        p = e.params
        for _ in range(5):
            q, qd = _random_state(rng)
            M = lagrangian.mass_matrix(q, p)
            G = lagrangian.gravity(q, p)
            b = lagrangian.coriolis(q, qd, p) + G
            assert np.max(np.abs(e.mass_matrix(q) - M)) <= 1e-12 * np.max(np.abs(M))
            assert np.max(np.abs(e.gravity(q) - G)) <= 1e-12 * np.max(np.abs(G))
            assert np.max(np.abs(e.bias(q, qd) - b)) <= 1e-12 * np.max(np.abs(b))
            M_free = e.floating_mass_matrix(q)
            assert M_free.shape == (10, 10)
            assert abs(M_free[0, 0] - p.total_mass) <= 1e-12 * p.total_mass  # W_v block: the mass


@pytest.mark.parametrize("call, name", [
    (lambda e: e.shell_pose(np.zeros(8)), "q"),
    (lambda e: e.floating_mass_matrix(np.zeros(8)), "q"),
    (lambda e: e.mass_matrix(np.zeros(8)), "q"),
    (lambda e: e.gravity(np.zeros(8)), "q"),
    (lambda e: e.bias(np.zeros(8), np.zeros(9)), "q"),
    (lambda e: e.bias(np.ones(9), np.zeros(8)), "qd"),
    (lambda e: e.energy(np.zeros(8), np.zeros(9)), "q"),
    (lambda e: e.energy(np.ones(9), np.zeros(8)), "qd"),
    (lambda e: e.facts(np.zeros(3)), "alpha"),
])
def test_bad_shapes_name_the_argument(eng, call, name):
    with pytest.raises(ParameterError) as err:
        call(eng)
    assert str(err.value).startswith(f"{name}: expected shape (")


def test_facts_follow_from_the_parameters(eng, proto, rng):
    """Mass, centre of mass, inertia about the centre, axes and bob positions (parallel-axis
    theorem from the parameters), whatever state the data held before."""
    for e in (eng, proto):
        for _ in range(3):
            e.set_state(*_random_state(rng))
            mujoco.mj_forward(e.model, e.data)
            alpha = rng.uniform(-3, 3, 4)
            got, want = e.facts(alpha), expected_facts(e.params, alpha)
            scale = e.params.total_mass * e.params.R ** 2
            assert abs(got.total_mass - want.total_mass) <= 1e-12 * want.total_mass
            assert np.max(np.abs(got.com - want.com)) <= 1e-12 * e.params.R
            assert np.max(np.abs(got.inertia - want.inertia)) <= 1e-12 * scale
            assert np.max(np.abs(got.joint_axes - want.joint_axes)) <= 1e-12
            assert np.max(np.abs(got.bob_positions - want.bob_positions)) <= 1e-12 * e.params.R


def test_energy_is_the_lagrangians_plus_the_centres_height(eng, proto, rng):
    """MuJoCo's U = g sum_b m_b z_b (zero at the floor); the Lagrangian's U is measured from the
    centre's plane, at height R: they differ by g (M + 4 m) R."""
    for e in (eng, proto):
        p = e.params
        for _ in range(10):
            q, qd = _random_state(rng)
            qd[3:5] *= p.R
            want = lagrangian.energy(q, qd, p) + p.g * p.total_mass * p.R
            K = 0.5 * qd @ lagrangian.mass_matrix(q, p) @ qd
            got = e.energy(q, qd)
            assert abs(got - want) <= 1e-12 * max(1.0, abs(want), K)


def test_rest_warnings_step_the_model(eng, tmp_path, monkeypatch):
    """A bad qpos0 (beyond MuJoCo's 1e10) makes the first step warn mjWARN_BADQPOS and reset
    (MuJoCo clears the counters as it resets, so the count stays 1); a clean model warns nothing.
    (MuJoCo's warning handler appends to MUJOCO_LOG.TXT in the working directory: a temporary one.)"""
    monkeypatch.chdir(tmp_path)
    assert eng.rest_warnings(0.01) == {}
    saved = eng.model.qpos0[7]
    try:
        eng.model.qpos0[7] = 1e11
        assert eng.rest_warnings(0.01) == {"mjWARN_BADQPOS": 1}
        assert eng.rest_warnings() == {"mjWARN_BADQPOS": 1}
    finally:
        eng.model.qpos0[7] = saved
    assert eng.rest_warnings(0.003) == {}


# -- the locked variant -------------------------------------------------------------------------------
def test_locked_variant_is_four_joint_locks():
    e = MujocoEngine()
    m, d = e._locked_variant()
    assert e._locked_variant()[0] is m
    assert (m.nq, m.nv, m.neq) == (e.model.nq, e.model.nv, 4)
    dt = float(_xml_option()["timestep"])
    for i, jname in enumerate(models.PENDULUM_JOINTS):
        assert m.eq(i).name == f"lock_{jname}"
        assert m.eq_type[i] == mujoco.mjtEq.mjEQ_JOINT
        assert m.eq_objtype[i] == mujoco.mjtObj.mjOBJ_JOINT
        assert (m.eq_obj1id[i], m.eq_obj2id[i]) == (m.joint(jname).id, -1)
        assert m.eq_solref[i].tolist() == [2 * dt, 1.0]  # refsafe's stiffest, critically damped
        assert m.eq_solimp[i].tolist() == [0.9999, 0.9999, 0.001, 0.5, 2.0]
    # at qpos0 every lock is satisfied: zero violation in MuJoCo's constraint rows
    mujoco.mj_forward(m, d)
    eq_rows = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    assert eq_rows.sum() == 4 and np.all(d.efc_pos[eq_rows] == 0.0)
    assert np.all(m.eq_data == 0.0)


def test_locked_variant_refuses_a_model_with_equalities(tmp_path):
    files = _variant(tmp_path, "  <actuator>",
                     '  <equality><joint joint1="pendulum_1" /></equality>\n  <actuator>')
    e = MujocoEngine(files=files)
    with pytest.raises(ModelError) as err:
        e._locked_variant()
    assert str(err.value) == f"{files.mjcf}: the locked MuJoCo variant has nq, nv, neq = 11, 10, 5"


# -- simulate -----------------------------------------------------------------------------------------
def _rolling_state() -> tuple[np.ndarray, np.ndarray]:
    """A pose with nonzero pendulum angles and a state that rolls (xd = R W_wy, yd = -R W_wx)."""
    q = np.array([0.3, 1.2, -0.4, 0.1, -0.2, 0.5, -0.3, 0.2, 0.1])
    qd = np.array([0.2, 0.5, -0.3, 0.0, 0.0, 0.1, 0.0, -0.2, 0.0])
    w = _E_W(q[0], q[1]) @ qd[:3]
    qd[3], qd[4] = PAPER.R * w[1], -PAPER.R * w[0]
    return q, qd


def test_simulate_samples_state_energy_work_and_meta(eng):
    q0, qd0 = _rolling_state()
    tau = np.array([0.3, -0.2, 0.1, 0.05])
    t0 = time.perf_counter()
    tr = eng.simulate((q0, qd0), 0.004, tau=tau, n_samples=5)
    elapsed = time.perf_counter() - t0
    dt = float(_xml_option()["timestep"])
    assert tr.source == "mujoco" and tr.scenario == "custom"
    assert np.allclose(tr.t, np.linspace(0, 0.004, 5), rtol=0, atol=1e-15)
    assert np.max(np.abs(tr.q[0] - q0)) <= 1e-12 and np.max(np.abs(tr.qd[0] - qd0)) <= 1e-12
    assert tr.height[0] == PAPER.R
    assert abs(tr.energy[0] - (lagrangian.energy(q0, qd0) + PAPER.g * PAPER.total_mass * PAPER.R)) \
        <= 1e-12 * abs(tr.energy[0])
    assert tr.constraint_residual[0] <= 1e-14
    # constant torques: the work is exactly tau . (a(t) - a(0))
    assert np.max(np.abs(tr.work - (tr.q[:, 5:] - q0[5:]) @ tau)) <= 1e-15
    assert abs(tr.work[-1]) > 1e-6
    assert tr.settings["lock"] == "none" and tr.settings["dt"] == dt
    assert set(tr.meta) == {"mujoco", "wall_time_s", "warnings", "steps"}
    assert tr.meta["mujoco"] == mujoco.__version__
    assert tr.meta["steps"] == round(0.004 / dt) and tr.meta["warnings"] == {}
    assert 0.0 <= tr.meta["wall_time_s"] <= elapsed
    # the data holds the last sample's state after the run
    q_end, qd_end = eng.paper_state()
    assert np.max(np.abs(q_end - tr.q[-1])) <= 1e-12 and np.max(np.abs(qd_end - tr.qd[-1])) <= 1e-12
    assert abs(eng.data.time - 0.004) <= 1e-12


def test_constraint_residual_of_a_sliding_state(eng):
    """resid = |(xd - R W_wy, yd + R W_wx)| at t = 0, by hand from E_W."""
    q0 = np.array([0.3, 1.2, -0.4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    qd0 = np.array([0.2, 0.5, -0.3, 0.7, 0.4, 0.9, -0.6, 0.0, 0.0])
    w = _E_W(q0[0], q0[1]) @ qd0[:3]
    tr = eng.simulate((q0, qd0), 0.0002, n_samples=2)
    want = math.hypot(qd0[3] - PAPER.R * w[1], qd0[4] + PAPER.R * w[0])
    assert abs(tr.constraint_residual[0] - want) <= 1e-14


def test_default_samples(eng):
    tr = eng.simulate((_rolling_state()), 0.005)
    assert len(tr.t) == 501


def test_named_scenario_is_scaled_to_the_robot(proto):
    sc = get_scenario("free_slow")
    tr = proto.simulate("free_slow", 0.0004, n_samples=2)
    assert tr.scenario == "free_slow"
    R = PROTOTYPE.R
    assert np.max(np.abs(tr.qd[0, 3:5] - R * sc.qd0[3:5])) <= 1e-15
    assert np.max(np.abs(tr.qd[0, :3] - sc.qd0[:3])) <= 1e-12
    assert tr.height[0] == R


def test_overrides_run_and_are_restored(eng):
    before = eng.settings()
    tr = eng.simulate((_rolling_state()), 0.004, dt=2e-4, n_samples=3, integrator="Euler",
                      impratio=50.0, solref=(1e-3, 0.9), cone="pyramidal", gravity=[0.5, 0.0, -9.0])
    s = tr.settings
    assert abs(s["dt"] - 2e-4) <= 1e-18 and tr.meta["steps"] == 20
    assert (s["integrator"], s["cone"], s["impratio"]) == ("EULER", "pyramidal", 50.0)
    assert s["solref"] == [1e-3, 0.9] and s["gravity"] == [0.5, 0.0, -9.0]
    assert eng.settings() == before
    tr = eng.simulate((_rolling_state()), 0.0004, n_samples=2, integrator="implicitfast")
    assert tr.settings["integrator"] == "IMPLICITFAST"
    assert eng.settings() == before


def test_default_gravity_is_the_mjcfs(tmp_path):
    """Without gravity=, a run keeps the model file's opt.gravity (here not the robot's g)."""
    files = _variant(tmp_path, 'gravity="0 0 -9.81"', 'gravity="0 0 -5.0"')
    tr = MujocoEngine(files=files).simulate((_rolling_state()), 0.0004, n_samples=2)
    assert tr.settings["gravity"] == [0.0, 0.0, -5.0]


def test_lock_holds_angles_measured_from_the_joints_reference(tmp_path):
    """A pendulum joint with ref (qpos0 = ref): the lock a_i - qpos0_i - eq_data = 0 still holds
    a_i at a_i(0)."""
    files = _variant(tmp_path, '<joint name="pendulum_1" type="hinge"',
                     '<joint name="pendulum_1" type="hinge" ref="0.4"')
    e = MujocoEngine(files=files)
    assert e.model.qpos0[7] == 0.4
    q0, _ = _rolling_state()
    tr = e.simulate((q0, np.zeros(9)), 0.004, locked=True, n_samples=3)
    assert np.max(np.abs(tr.q[:, 5:] - q0[5:])) <= 1e-6


def test_damping_is_the_runs_dof_damping(eng):
    damped = eng.with_params(PAPER.replace(b_motor=0.3, b_roll=0.2))
    tr = damped.simulate((_rolling_state()), 0.0004, n_samples=2)
    assert tr.settings["dof_damping"] == 0.3
    assert eng.model.dof_damping.tolist() == [0.0] * 10


def test_unwrapped_angles_are_continuous(eng):
    """phi starts just below pi and grows: the samples continue past pi (no 2 pi jump)."""
    q0 = np.array([math.pi - 0.002, 1.2, 0.0, 0, 0, 0, 0, 0, 0])
    qd0 = np.array([2.0, 0, 0, 0, 0, 0, 0, 0, 0])
    tr = eng.simulate((q0, qd0), 0.004, n_samples=5)
    assert np.all(np.diff(tr.q[:, 0]) > 0) and tr.q[-1, 0] > math.pi


def test_callable_torque_sees_time_and_state_and_its_work_is_the_power_integral(eng):
    q0, qd0 = _rolling_state()
    tau = np.array([0.3, -0.2, 0.1, 0.05])
    calls = []

    def fn(t, q, qd):
        calls.append((t, q.copy(), qd.copy()))
        return tau

    tr = eng.simulate((q0, qd0), 0.004, tau=fn, n_samples=5)
    dt = float(_xml_option()["timestep"])
    assert len(calls) == round(0.004 / dt)
    assert np.allclose([c[0] for c in calls], dt * np.arange(len(calls)), rtol=0, atol=1e-15)
    assert np.max(np.abs(calls[0][1] - q0)) <= 1e-12 and np.max(np.abs(calls[0][2] - qd0)) <= 1e-12
    assert tr.work[0] == 0.0
    # a constant torque's work is tau . (a(t) - a(0)); the trapezoid rule is off by O(dt^2)
    exact = (tr.q[:, 5:] - q0[5:]) @ tau
    assert abs(tr.work[-1]) > 1e-5
    assert np.max(np.abs(tr.work - exact)) <= 1e-4 * np.max(np.abs(exact))


def test_gimbal_lock_names_the_sample_time(eng):
    with pytest.raises(SingularConfiguration) as err:
        eng.simulate((np.zeros(9), np.zeros(9)), 0.001, n_samples=2)
    assert str(err.value).startswith("mujoco t = 0 s: theta = ")


def test_gimbal_lock_between_samples_names_the_sample_time(eng):
    """Rolling toward +y with theta from 3e-6 down at 1e-2 rad/s: |sin theta| < 1e-6 after a
    few steps, inside the first sample interval; the callable torque's step loop reads the
    state there."""
    q0 = np.array([0.0, 3e-6, 0.0, 0, 0, 0, 0, 0, 0])
    qd0 = np.array([0.0, -1e-2, 0.0, 0, 1e-2 * PAPER.R, 0, 0, 0, 0])
    with pytest.raises(SingularConfiguration) as err:
        eng.simulate((q0, qd0), 0.01, tau=lambda t, q, qd: np.zeros(4), n_samples=2)
    assert str(err.value).startswith("mujoco t = 0 s: theta = ")


def test_locked_run_names_its_lock(eng):
    q0, _ = _rolling_state()
    tr = eng.simulate((q0, np.zeros(9)), 0.004, locked=True, n_samples=3)
    assert tr.settings["lock"] == ("joint equality a_i = a_i(0), solref [0.0002, 1.0], "
                                   "solimp [0.9999, 0.9999, 0.001, 0.5, 2.0]")
    assert np.max(np.abs(tr.q[:, 5:] - q0[5:])) <= 1e-6
    tr = eng.simulate((q0, np.zeros(9)), 0.004, dt=1e-3, locked=True, n_samples=3)
    assert tr.settings["lock"].startswith("joint equality a_i = a_i(0), solref [0.002, 1.0], ")


def test_normal_force_sums_every_contact(tmp_path, eng):
    """A second floor plane under the first: two contacts share the load, whose sum is the
    one-plane model's normal force (the same robot on the same ground)."""
    floor = next(line for line in MJCF.read_text().splitlines() if 'name="floor"' in line)
    files = _variant(tmp_path, floor, floor + "\n" + floor.replace('name="floor"', 'name="floor_2"'))
    two = MujocoEngine(files=files)
    q0 = np.array([0.0, 1.2, 0.0, 0, 0, 0, 0, 0, 0])
    tr2 = two.simulate((q0, np.zeros(9)), 0.01, n_samples=3)
    tr1 = eng.simulate((q0, np.zeros(9)), 0.01, n_samples=3)
    assert two.data.ncon == 2 and eng.data.ncon == 1
    weight = PAPER.total_mass * PAPER.g
    assert tr1.normal_force[-1] > 0.5 * weight
    assert np.max(np.abs(tr2.normal_force - tr1.normal_force)) <= 1e-4 * weight


# -- the closed loop's plant ----------------------------------------------------------------------------
def _by_hand(q0, qd0, tau, n, dt, integrator, b_motor, b_roll):
    """The same steps with MuJoCo's API directly: the MJCF, damping on dofs 0, 1 (x, y) and 6-9
    (pendulums), the state written by hand."""
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    m.opt.timestep, m.opt.integrator = dt, integrator
    m.dof_damping[[0, 1]] = b_roll
    m.dof_damping[6:] = b_motor
    d = mujoco.MjData(m)
    d.qpos[:] = np.concatenate([[q0[3], q0[4], PAPER.R], _quat(q0), q0[5:]])
    d.qvel[:] = np.concatenate([[qd0[3], qd0[4], 0.0], _E_B(q0[1], q0[2]) @ qd0[:3], qd0[5:]])
    mujoco.mj_forward(m, d)
    d.ctrl[:] = tau
    mujoco.mj_step(m, d, n)
    return d


def test_plant_steps_as_mujoco_does(eng):
    q0, qd0 = _rolling_state()
    damped = eng.with_params(PAPER.replace(b_motor=0.3, b_roll=0.2))
    plant = damped.closed_loop_plant(q0, qd0, dt=2e-4, integrator="Euler")
    try:
        assert plant.dt == 2e-4 and eng.model.opt.timestep == 2e-4
        assert eng.model.dof_damping.tolist() == [0.2, 0.2, 0, 0, 0, 0, 0.3, 0.3, 0.3, 0.3]
        s0 = plant.state()
        want = FloatingState.from_paper(q0, qd0, PAPER.R)
        assert s0.t == 0.0
        for f in ("W_p", "W_R_B", "W_v", "B_omega", "alpha", "alpha_d"):
            assert np.max(np.abs(getattr(s0, f) - getattr(want, f))) <= 1e-14, f
        s = plant.settings()
        assert s["dt"] == 2e-4 and s["integrator"] == "EULER" and s["dof_damping"] == 0.3
        tau = np.array([0.3, -0.2, 0.1, 0.05])
        plant.advance(tau, 0.002)
        plant.advance(tau, 0.0004)
        st = plant.state()
        assert abs(st.t - 0.0024) <= 1e-15
        d = _by_hand(q0, qd0, tau, 12, 2e-4, mujoco.mjtIntegrator.mjINT_EULER, 0.3, 0.2)
        for got, want in ((st.W_p, d.qpos[:3]), (st.alpha, d.qpos[7:]), (st.W_v, d.qvel[:3]),
                          (st.B_omega, d.qvel[3:6]), (st.alpha_d, d.qvel[6:])):
            assert np.max(np.abs(got - want)) <= 1e-12
        R_hand = np.zeros(9)
        mujoco.mju_quat2Mat(R_hand, d.qpos[3:7])
        assert np.max(np.abs(st.W_R_B - R_hand.reshape(3, 3))) <= 1e-15
        with pytest.raises(ParameterError) as err:
            plant.advance(np.zeros(3), 0.002)
        assert str(err.value).startswith("tau: expected shape (4,)")
        with pytest.raises(ParameterError):
            plant.advance(tau, 0.0003)
    finally:
        plant.close()
    assert eng.settings()["dt"] == float(_xml_option()["timestep"])
    assert eng.settings()["integrator"] == "RK4"
    assert eng.model.dof_damping.tolist() == [0.0] * 10


def test_plant_defaults_are_the_mjcfs(eng):
    q0, qd0 = _rolling_state()
    plant = eng.closed_loop_plant(q0, qd0)
    try:
        assert plant.dt == float(_xml_option()["timestep"])
        plant.advance(np.zeros(4), 0.0003)
        d = _by_hand(q0, qd0, np.zeros(4), 3, plant.dt, mujoco.mjtIntegrator.mjINT_RK4, 0.0, 0.0)
        assert np.max(np.abs(plant.state().W_p - d.qpos[:3])) <= 1e-12
        assert abs(plant.state().t - 0.0003) <= 1e-15
    finally:
        plant.close()


@pytest.mark.parametrize("dt", [0.0, -1e-4, float("nan"), "1e-4"])
def test_plant_refuses_a_bad_dt(eng, dt):
    with pytest.raises(ParameterError) as err:
        eng.closed_loop_plant(np.ones(9), np.zeros(9), dt=dt)
    assert str(err.value) == f"dt: {dt!r} must be a finite number > 0"


@pytest.mark.parametrize("which", ["q0", "qd0"])
def test_plant_names_a_bad_state(eng, which):
    args = {"q0": np.ones(9), "qd0": np.zeros(9)}
    args[which] = np.zeros(8)
    with pytest.raises(ParameterError) as err:
        eng.closed_loop_plant(args["q0"], args["qd0"])
    assert str(err.value).startswith(f"{which}: expected shape (9,)")


@pytest.mark.parametrize("kwargs", [{"dt": 1e-3, "integrator": "rk5"}, {"dt": 1e-3, "q0": np.zeros(8)},
                                    {"dt": -1.0}])
def test_a_refused_plant_leaves_the_engine_as_it_was(kwargs):
    """The refusal comes before any change: the step, integrator and damping stay the MJCF's
    (a refused plant used to leave dt = 1e-3 for every later run)."""
    e = MujocoEngine()
    damped = e.with_params(PAPER.replace(b_motor=0.3, b_roll=0.2))
    before = e.settings()
    args = {"q0": np.array([0, 1.2, 0, 0, 0, 0, 0, 0, 0]), "qd0": np.zeros(9), **kwargs}
    with pytest.raises(ParameterError):
        damped.closed_loop_plant(args.pop("q0"), args.pop("qd0"), **args)
    assert e.settings() == before
    assert e.model.dof_damping.tolist() == [0.0] * 10
