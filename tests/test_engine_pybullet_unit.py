"""Unit tests of the PyBullet adapter (crossval/engines/pybullet_.py), each against an
expectation that does not come from the adapter:

* the model files' numbers (the URDF parsed with xml.etree) and the robot parameters
  (crossval.foundations.params: PAPER, PROTOTYPE with R = 0.165, so a dropped R shows);
* closed forms: the hand-derived Lagrangian's M, V + G, G and energy (crossval.lagrangian;
  its potential is measured from the centre's plane, PyBullet's from the ground, so they differ
  by g (M + 4 m) R), the rotation of a quaternion written out here, free flight in zero gravity
  (momentum kept exactly), the symplectic-Euler identity of Bullet's steps for the trapezoid
  work of a torque callable;
* PyBullet's own API queried directly (getDynamicsInfo, getPhysicsEngineParameters,
  getBaseVelocity, getContactPoints, importlib.metadata's version);
* the project's error types and their one-line messages.

Every engine here is loaded fresh and after another client, so its client id is never 0
(PyBullet's default client): a call that lost its ``physicsClientId`` would act on another world.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
import math
import os
import xml.etree.ElementTree as ET

import numpy as np
import pybullet
import pytest

from crossval import lagrangian, models
from crossval.engines import base
from crossval.engines import pybullet_ as pb
from crossval.errors import ModelError, ParameterError
from crossval.foundations.params import PAPER, PROTOTYPE, bob_positions
from crossval.foundations.trajectory import LIFT_OFF_HEIGHT
from tests.rotations import rx, rz, zxz

Q = np.array([0.3, 1.1, -0.4, 0.2, -0.1, 0.5, -0.2, 0.9, 0.1])
QD = np.array([0.2, -0.1, 0.3, 0.15, -0.25, 0.4, -0.3, 0.1, 0.2])


@pytest.fixture(scope="module")
def first_client():
    """A client held open for the module, so that every engine below gets an id > 0."""
    cid = pybullet.connect(pybullet.DIRECT)
    yield cid
    pybullet.disconnect(cid)


@pytest.fixture(scope="module")
def proto(first_client):
    """The prototype robot (R = 0.165, SI) on a fresh PyBullet adapter."""
    eng = pb.PybulletEngine(PROTOTYPE)
    assert eng.cid != 0
    yield eng
    eng.close()


@pytest.fixture()
def fresh(first_client):
    """A fresh adapter on the paper robot (a test that steps it leaves no trace elsewhere)."""
    eng = pb.PybulletEngine(PAPER)
    assert eng.cid != 0
    yield eng
    eng.close()


# -- independent geometry -------------------------------------------------------------------
def _world_omega(q, qd):
    """phi_d e_z + theta_d Rz(phi) e_x + psi_d Rz(phi) Rx(theta) e_z."""
    return (qd[0] * np.array([0.0, 0.0, 1.0]) + qd[1] * rz(q[0])[:, 0]
            + qd[2] * (rz(q[0]) @ rx(q[1]))[:, 2])


def _mass_moment(p, q, height):
    """sum_b m_b W_p_b: the shell (mass M at the centre (x, y, height)) and the four bobs."""
    centre = np.array([q[3], q[4], height])
    bobs = centre + (zxz(q) @ bob_positions(p, q[5:]).T).T
    return p.M * centre + p.m * bobs.sum(axis=0)


def _energy_expected(p, q, qd, gravity=None):
    """K from the Lagrangian, U = -gravity . sum m_b p_b with the centre at height R."""
    gravity = np.array([0.0, 0.0, -p.g]) if gravity is None else np.asarray(gravity)
    return lagrangian.kinetic_energy(q, qd, p) - float(gravity @ _mass_moment(p, q, p.R))


# -- module-level helpers ---------------------------------------------------------------------
def test_banner_silenced_points_fds_1_and_2_at_devnull_and_restores_them(capfd):
    """Inside, writes to descriptors 1 and 2 and C's buffered stdout vanish; after, both
    descriptors write where they did, and no descriptor is left open."""
    libc = ctypes.CDLL(None)
    before = sorted(os.listdir("/proc/self/fd"))
    with pb._banner_silenced():
        os.write(1, b"hidden-out\n")
        os.write(2, b"hidden-err\n")
        libc.printf(b"hidden-c-buffer\n")  # waits in C's stdio buffer until a flush
    libc.fflush(None)
    os.write(1, b"shown-out\n")
    os.write(2, b"shown-err\n")
    out, err = capfd.readouterr()
    assert out == "shown-out\n" and err == "shown-err\n", (out, err)
    assert sorted(os.listdir("/proc/self/fd")) == before


def _hand_matrix(x, y, z, w):
    """Rotation of the unit quaternion w + x i + y j + z k (textbook formula)."""
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_quat_xyzw_to_matrix_is_the_xyzw_rotation_in_double_precision():
    rng = np.random.default_rng(3)
    for _ in range(20):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        got = pb.quat_xyzw_to_matrix(quat)
        assert np.max(np.abs(got - _hand_matrix(*quat))) <= 4e-15
        single = np.reshape(pybullet.getMatrixFromQuaternion(quat.tolist()), (3, 3))
        assert np.max(np.abs(got - single)) <= 1e-6  # the library's own, in single precision


def _bullet_substeps(h, k):
    """Emulation of Bullet's clock (PyBullet passes D = k h, fixed = D / k): the step sizes taken
    and the clock left over."""
    D = k * h
    fixed = D / k
    clock = D
    n = int(clock / fixed) if clock >= fixed else 0
    return fixed, n, clock - n * fixed


def test_exact_chunks_are_one_chunk_when_exact_else_the_largest_first_chunk():
    h = 1e-4
    for n in range(1, 300):
        chunks = pb._exact_chunks(h, n)
        fixed, steps, left = _bullet_substeps(h, n)
        if fixed == h and steps == n and left == 0.0:
            assert chunks == [n], n
            continue
        # the first a from n - 1 down whose chunks are both exact
        for a in range(n - 1, 0, -1):
            ok = [_bullet_substeps(h, c) for c in (a, n - a)]
            if all(f == h and s == c and r == 0.0 for (f, s, r), c in zip(ok, (a, n - a))):
                assert chunks == [a, n - a], n
                break
        else:
            assert chunks == [1] * n


def test_substeps_exact_needs_at_least_one_step():
    assert pb.substeps_exact(1e-4, 1) is True
    assert pb.substeps_exact(1e-4, 0) is False
    assert pb.substeps_exact(1e-4, -3) is False


def test_connect_turns_file_caching_off(tmp_path, first_client):
    """A URDF rewritten at the same path is read again (PyBullet's cache would serve the old
    one): the base mass follows the file."""
    path = tmp_path / "robot.urdf"
    cid = pb.connect()
    try:
        assert cid != 0 and pybullet.isConnected(cid)
        assert pybullet.getConnectionInfo(cid) == {"isConnected": 1, "connectionMethod": pybullet.DIRECT}
        for M in (1.0, 2.5):
            path.write_text(models.urdf_text(PAPER.replace(M=M), "floating"))
            body = pb.load_urdf(cid, path, fixed_base=False)
            assert pybullet.getDynamicsInfo(body, -1, physicsClientId=cid)[0] == M
    finally:
        pybullet.disconnect(cid)


def _joint_names(path):
    return [j.get("name") for j in ET.parse(path).getroot().iter("joint")]


def test_load_urdf_joint_index_and_base_pose(first_client):
    files = base.ModelFiles.committed(PAPER)
    cid = pb.connect()
    try:
        pybullet.setGravity(0.0, 0.0, -9.81, physicsClientId=cid)
        fixed = pb.load_urdf(cid, files.paper_urdf, fixed_base=True, base_position=(0.5, -0.25, 2.0))
        floating = pb.load_urdf(cid, files.floating_urdf, fixed_base=False,
                                base_position=(1.0, 2.0, 3.0))
        for body, path in ((fixed, files.paper_urdf), (floating, files.floating_urdf)):
            idx = pb.joint_index(cid, body)
            names = _joint_names(path)
            assert sorted(idx) == sorted(names)
            for name, j in idx.items():
                assert pybullet.getJointInfo(body, j, physicsClientId=cid)[1] == name.encode()
            assert sorted(idx.values()) == list(range(len(names)))
        assert pybullet.getBasePositionAndOrientation(floating, physicsClientId=cid)[0] == (1.0, 2.0, 3.0)
        pybullet.setTimeStep(1e-3, physicsClientId=cid)
        for _ in range(10):
            pybullet.stepSimulation(physicsClientId=cid)
        # the fixed base stays where it was put; the floating one falls
        assert pybullet.getBasePositionAndOrientation(fixed, physicsClientId=cid)[0] == (0.5, -0.25, 2.0)
        assert pybullet.getBasePositionAndOrientation(floating, physicsClientId=cid)[0][2] < 3.0 - 1e-4
    finally:
        pybullet.disconnect(cid)


def test_load_urdf_leaves_free_flight_undamped_and_joints_free(first_client):
    """Zero gravity, no ground: a translating body keeps its velocity exactly (no default
    damping 0.04), a spinning robot keeps its kinetic energy (no damping, no joint motor), and a
    joint turning at 200 rad/s is not clamped at Bullet's default 100 rad/s."""
    files = base.ModelFiles.committed(PAPER)
    cid = pb.connect()
    try:
        pybullet.setGravity(0.0, 0.0, 0.0, physicsClientId=cid)
        pybullet.setTimeStep(1e-4, physicsClientId=cid)
        body = pb.load_urdf(cid, files.floating_urdf, fixed_base=False, base_position=(0.0, 0.0, 5.0))
        pybullet.resetBaseVelocity(body, [1.0, -2.0, 0.5], [0.0, 0.0, 0.0], physicsClientId=cid)
        for _ in range(200):
            pybullet.stepSimulation(physicsClientId=cid)
        lin, ang = pybullet.getBaseVelocity(body, physicsClientId=cid)
        assert np.max(np.abs(np.array(lin) - [1.0, -2.0, 0.5])) <= 1e-12
        assert np.max(np.abs(ang)) <= 1e-12
        # joint 0 (pendulum_1) at 200 rad/s: not clamped to 100
        pybullet.resetJointState(body, 0, 0.0, 200.0, physicsClientId=cid)
        pybullet.stepSimulation(physicsClientId=cid)
        assert pybullet.getJointState(body, 0, physicsClientId=cid)[1] > 150.0
        # the fixed-base paper model: root_x (joint 0) at 200 /s, a pure translation
        paper = pb.load_urdf(cid, files.paper_urdf, fixed_base=True)
        pybullet.resetJointState(paper, 0, 0.0, 200.0, physicsClientId=cid)
        pybullet.stepSimulation(physicsClientId=cid)
        assert pybullet.getJointState(paper, 0, physicsClientId=cid)[1] == pytest.approx(200.0, abs=1e-9)
    finally:
        pybullet.disconnect(cid)


def test_engine_rejection_is_a_one_line_model_error(tmp_path, first_client):
    path = tmp_path / "odd.urdf"
    path.write_text(models.urdf_text(PAPER).replace('type="revolute"', 'type="frobnicate"', 1))
    cid = pb.connect()
    try:
        with pytest.raises(ModelError) as exc:
            pb.load_urdf(cid, path, fixed_base=False)
    finally:
        pybullet.disconnect(cid)
    # the engine's name and the first line of PyBullet's own message
    assert str(exc.value) == f"{path}: pybullet could not load the model: Cannot load URDF file."


def test_load_urdf_zeroes_the_files_joint_damping(tmp_path, first_client):
    """A URDF with joint damping 0.5 on root_x (PyBullet takes it from the file: the raw load
    slows a 2 m/s slide in one step): loaded by load_urdf, the slide keeps 2 m/s exactly."""
    path = tmp_path / "damped.urdf"
    text = models.urdf_text(PAPER, "paper_coords")
    joint = '<joint name="root_x" type="prismatic">'
    assert joint in text
    path.write_text(text.replace(joint, joint + '\n    <dynamics damping="0.5" friction="0" />', 1))
    cid = pb.connect()
    try:
        pybullet.setGravity(0.0, 0.0, 0.0, physicsClientId=cid)
        pybullet.setTimeStep(1e-4, physicsClientId=cid)
        raw = pybullet.loadURDF(str(path), [0.0, 10.0, 0.0], useFixedBase=True,  # apart
                                flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        pybullet.setJointMotorControlArray(raw, list(range(9)), pybullet.VELOCITY_CONTROL,
                                           forces=[0.0] * 9, physicsClientId=cid)
        ours = pb.load_urdf(cid, path, fixed_base=True)
        for body in (raw, ours):
            pybullet.resetJointState(body, 0, 0.0, 2.0, physicsClientId=cid)
        pybullet.stepSimulation(physicsClientId=cid)
        assert pybullet.getJointState(raw, 0, physicsClientId=cid)[1] < 2.0 - 1e-6
        assert pybullet.getJointState(ours, 0, physicsClientId=cid)[1] == 2.0
    finally:
        pybullet.disconnect(cid)


# -- the adapter --------------------------------------------------------------------------------
def test_wrong_paper_file_is_a_model_error_naming_the_missing_joints(first_client):
    """The floating URDF given as the paper-coordinate one: its 4 joints lack the 5 root
    joints. The client made for it is disconnected again."""
    files = base.ModelFiles.committed(PAPER)
    wrong = base.ModelFiles(floating_urdf=files.floating_urdf, paper_urdf=files.floating_urdf,
                            mjcf=files.mjcf)
    probe = pybullet.connect(pybullet.DIRECT)
    pybullet.disconnect(probe)  # the id the adapter's client gets next
    with pytest.raises(ModelError) as exc:
        pb.PybulletEngine(PAPER, files=wrong)
    names = list(models.PAPER_COORDINATE_JOINTS)
    assert str(exc.value) == (f"{files.floating_urdf}: expected the 9 joints {names}, missing "
                              f"{names[:5]}")
    assert not pybullet.isConnected(probe)


def test_paper_file_with_a_renamed_joint_is_a_model_error(tmp_path, first_client):
    """Nine joints, one of them misnamed (root_psi -> root_psy): ModelError naming it."""
    files = base.ModelFiles.committed(PAPER)
    path = tmp_path / "renamed.urdf"
    text = files.paper_urdf.read_text()
    assert text.count('name="root_psi"') == 1
    path.write_text(text.replace('name="root_psi"', 'name="root_psy"'))
    assert len(_joint_names(path)) == 9
    wrong = base.ModelFiles(floating_urdf=files.floating_urdf, paper_urdf=path, mjcf=files.mjcf)
    with pytest.raises(ModelError) as exc:
        pb.PybulletEngine(PAPER, files=wrong)
    names = list(models.PAPER_COORDINATE_JOINTS)
    assert str(exc.value) == f"{path}: expected the 9 joints {names}, missing ['root_psi']"


def test_paper_model_is_fixed_to_the_world_even_with_a_heavy_root(tmp_path, first_client):
    """PyBullet fixes a massless root by itself; the paper-coordinate model is loaded with a
    fixed base, so a root link given mass 5 (lint-clean) still hangs from the world: M(q) is
    the Lagrangian's, and a step under gravity leaves the root where it was."""
    files = base.ModelFiles.committed(PAPER)
    text = files.paper_urdf.read_text()
    root = ('<link name="world">\n    <inertial>\n      <origin xyz="0 0 0" rpy="0 0 0" />\n'
            '      <mass value="0" />\n      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0" />')
    assert text.count(root) == 1
    path = tmp_path / "heavy_root.urdf"
    path.write_text(text.replace(root, root.replace('value="0"', 'value="5"').replace(
        'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"', 'ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"')))
    assert models.lint(path) == []
    eng = pb.PybulletEngine(PAPER, files=base.ModelFiles(
        floating_urdf=files.floating_urdf, paper_urdf=path, mjcf=files.mjcf))
    try:
        M_ref = lagrangian.mass_matrix(Q, PAPER)
        assert np.max(np.abs(eng.mass_matrix(Q) - M_ref)) <= 1e-12 * np.max(np.abs(M_ref))
        before = pybullet.getBasePositionAndOrientation(eng.paper_body, physicsClientId=eng.cid)
        pybullet.stepSimulation(physicsClientId=eng.cid)
        assert pybullet.getBasePositionAndOrientation(eng.paper_body, physicsClientId=eng.cid) == before
    finally:
        eng.close()


def test_close_disconnects_and_a_shared_copy_leaves_the_client(first_client):
    eng = pb.PybulletEngine(PAPER)
    cid = eng.cid
    copy = eng.with_params(PAPER.replace(b_motor=0.1))
    copy.close()
    assert pybullet.isConnected(cid) and eng.cid == cid
    eng.close()
    assert not pybullet.isConnected(cid) and eng.cid is None
    eng.close()  # a second close is harmless


@pytest.mark.parametrize("params", [PAPER, PROTOTYPE], ids=["paper", "prototype"])
def test_mass_bias_gravity_equal_the_lagrangian(params, first_client):
    eng = pb.PybulletEngine(params)
    try:
        rng = np.random.default_rng(11)
        for _ in range(5):
            q = np.concatenate([rng.uniform(-3, 3, 3), rng.uniform(-1, 1, 2), rng.uniform(-3, 3, 4)])
            q[1] = rng.uniform(0.3, 2.8)
            qd = rng.normal(size=9)
            M_ref = lagrangian.mass_matrix(q, params)
            G_ref = lagrangian.gravity(q, params)
            b_ref = lagrangian.coriolis(q, qd, params) + G_ref
            scale = np.max(np.abs(M_ref))
            assert np.max(np.abs(eng.mass_matrix(q) - M_ref)) <= 1e-12 * scale
            assert np.max(np.abs(eng.gravity(q) - G_ref)) <= 1e-12 * np.max(np.abs(G_ref))
            assert np.max(np.abs(eng.bias(q, qd) - b_ref)) <= 1e-12 * np.max(np.abs(b_ref))
    finally:
        eng.close()


def test_shell_pose_is_the_centre_at_height_r_and_the_euler_rotation(proto):
    for q in (Q + 0.7, Q):  # two poses in turn: each is computed anew
        W_p, W_R_B = proto.shell_pose(q)
        assert np.max(np.abs(W_p - [q[3], q[4], PROTOTYPE.R])) <= 1e-15
        assert np.max(np.abs(W_R_B - zxz(q))) <= 1e-14
    # the paper-coordinate copy is left at q, at rest
    js = pybullet.getJointStates(proto.paper_body, range(9), physicsClientId=proto.cid)
    assert sorted(j[0] for j in js) == sorted(Q.tolist()) and [j[1] for j in js] == [0.0] * 9


@pytest.mark.parametrize("alpha", [[0.4, -1.2, 2.0, 0.3], [-2.0, 0.5, 0.1, 1.7]])
def test_facts_follow_from_the_parameters(proto, alpha):
    """From wherever the floating robot was (moving, at another pose): the facts at alpha."""
    p = PROTOTYPE
    alpha = np.array(alpha)
    proto.set_state(Q, QD)
    proto.facts(-alpha)
    f = proto.facts(alpha)
    bobs = bob_positions(p, alpha)
    total = p.M + 4 * p.m
    assert f.total_mass == pytest.approx(total, rel=1e-15)
    assert np.max(np.abs(f.bob_positions - bobs)) <= 1e-15
    assert np.max(np.abs(f.com - p.m * bobs.sum(axis=0) / total)) <= 1e-15
    inertia = 0.4 * p.M * p.R**2 * np.eye(3)
    for b in bobs:
        inertia = inertia + p.m * (b @ b * np.eye(3) - np.outer(b, b)) + p.bob_inertia * np.eye(3)
    assert np.max(np.abs(f.inertia - inertia)) <= 1e-15
    # motor axes B_R_i e_z (paper Eq. 4-5), from the URDF's joint origins read by xml.etree
    eps = math.acos(-1.0 / 3.0)
    ry = np.array([[math.cos(eps), 0.0, math.sin(eps)], [0.0, 1.0, 0.0],
                   [-math.sin(eps), 0.0, math.cos(eps)]])
    axes = [np.eye(3), ry, rz(2 * math.pi / 3) @ ry, rz(-2 * math.pi / 3) @ ry]
    assert np.max(np.abs(f.joint_axes - np.array([a[:, 2] for a in axes]))) <= 1e-15
    # facts put the base at the origin, identity orientation
    pos, orn = pybullet.getBasePositionAndOrientation(proto.floating_body, physicsClientId=proto.cid)
    assert pos == (0.0, 0.0, 0.0) and orn == (0.0, 0.0, 0.0, 1.0)
    js = pybullet.getJointStates(proto.floating_body, proto._pend, physicsClientId=proto.cid)
    assert [j[0] for j in js] == alpha.tolist() and [j[1] for j in js] == [0.0] * 4


def test_ground_and_shell_contact_properties(tmp_path, first_client):
    """The plane and the shell get lateral friction 10, no rolling or spinning friction, no
    restitution, even from a floating URDF whose <contact> sets others (PyBullet reads them:
    checked on a raw load)."""
    files = base.ModelFiles.committed(PAPER)
    path = tmp_path / "contact.urdf"
    text = models.urdf_text(PAPER, "floating")
    contact = ('<contact><lateral_friction value="0.7"/><rolling_friction value="0.1"/>'
               '<spinning_friction value="0.2"/><restitution value="0.5"/></contact>')
    path.write_text(text.replace('<link name="shell">', '<link name="shell">' + contact, 1))
    cid = pb.connect()
    try:
        raw = pybullet.loadURDF(str(path), physicsClientId=cid)
        info = pybullet.getDynamicsInfo(raw, -1, physicsClientId=cid)
        assert (info[1], info[5], info[6], info[7]) == (0.7, 0.5, 0.1, 0.2)
    finally:
        pybullet.disconnect(cid)
    eng = pb.PybulletEngine(PAPER, files=base.ModelFiles(
        floating_urdf=path, paper_urdf=files.paper_urdf, mjcf=files.mjcf))
    try:
        for body in (eng._plane, eng.floating_body):
            info = pybullet.getDynamicsInfo(body, -1, physicsClientId=eng.cid)
            assert info[1] == models.CONTACT_FRICTION == 10.0  # lateral friction
            assert (info[5], info[6], info[7]) == (0.0, 0.0, 0.0)  # restitution, rolling, spinning
        assert pybullet.getDynamicsInfo(eng._plane, -1, physicsClientId=eng.cid)[0] == 0.0  # static
        shape = pybullet.getCollisionShapeData(eng._plane, -1, physicsClientId=eng.cid)
        assert shape[0][2] == pybullet.GEOM_PLANE
        # the client's gravity is the robot's
        params = pybullet.getPhysicsEngineParameters(physicsClientId=eng.cid)
        assert (params["gravityAccelerationX"], params["gravityAccelerationY"],
                params["gravityAccelerationZ"]) == (0.0, 0.0, -PAPER.g)
    finally:
        eng.close()


def test_a_fast_pendulum_is_not_clamped_by_the_contact_solver(first_client):
    """Bullet's contact solver clamps every joint rate of a multibody to its maximum
    coordinate velocity (PyBullet's default 100 rad/s; measured on a raw load: pendulum_1 at
    500 rad/s on the ground came out at 99.7 after 1 ms). Raised by load_urdf, a pendulum at
    200 rad/s stays near 200 (the coupling changes it by < 1 %); set back to 100 through
    PyBullet's API, the same run is clamped."""
    eng = pb.PybulletEngine(PAPER)
    try:
        q0 = np.array([0.0, 1.2, 0.0, 0.0, 0.0, 0.5, -0.2, 0.9, 0.1])
        for i in range(4):
            qd0 = np.zeros(9)
            qd0[5 + i] = 200.0
            traj = eng.simulate((q0, qd0), 1e-3, n_samples=2, dt=1e-4)
            assert traj.qd[-1, 5 + i] > 190.0, i
        pybullet.changeDynamics(eng.floating_body, 0, maxJointVelocity=100.0,
                                physicsClientId=eng.cid)
        traj = eng.simulate((q0, np.r_[np.zeros(5), 200.0, 0.0, 0.0, 0.0]), 1e-3, n_samples=2,
                            dt=1e-4)
        assert traj.qd[-1, 5] <= 100.0
    finally:
        eng.close()


def test_paper_copy_never_collides(fresh):
    """The paper-coordinate copy overlapping the floating robot and the ground: no contact."""
    fresh.shell_pose(np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.3, 0.1, -0.2, 0.4]))
    fresh.set_state(np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.3, 0.1, -0.2, 0.4]), np.zeros(9))
    pybullet.performCollisionDetection(physicsClientId=fresh.cid)
    assert pybullet.getContactPoints(bodyA=fresh.paper_body, physicsClientId=fresh.cid) == ()
    assert len(pybullet.getContactPoints(bodyA=fresh.floating_body, bodyB=fresh._plane,
                                         physicsClientId=fresh.cid)) > 0


def test_set_state_round_trip_and_the_librarys_own_state(proto):
    p = PROTOTYPE
    proto.set_state(Q, QD)
    pos, orn = pybullet.getBasePositionAndOrientation(proto.floating_body, physicsClientId=proto.cid)
    lin, ang = pybullet.getBaseVelocity(proto.floating_body, physicsClientId=proto.cid)
    assert np.max(np.abs(np.array(pos) - [Q[3], Q[4], p.R])) <= 1e-15
    assert np.max(np.abs(_hand_matrix(*orn) - zxz(Q))) <= 1e-14
    assert np.max(np.abs(np.array(lin) - [QD[3], QD[4], 0.0])) <= 1e-15
    assert np.max(np.abs(np.array(ang) - _world_omega(Q, QD))) <= 1e-14
    js = pybullet.getJointStates(proto.floating_body, proto._pend, physicsClientId=proto.cid)
    assert [j[0] for j in js] == Q[5:].tolist() and [j[1] for j in js] == QD[5:].tolist()
    W_p, W_R_B, W_v, W_w, alpha, alpha_d = proto.floating_state()
    assert np.max(np.abs(W_R_B - zxz(Q))) <= 1e-14
    assert np.max(np.abs(W_w - _world_omega(Q, QD))) <= 1e-14
    assert np.array_equal(W_p, pos) and np.array_equal(W_v, lin)
    assert np.array_equal(alpha, Q[5:]) and np.array_equal(alpha_d, QD[5:])


def test_energy_is_the_lagrangians_with_the_ground_as_zero(proto):
    p = PROTOTYPE
    for q, qd in ((Q, QD), (Q + 0.3, -2 * QD)):
        want = lagrangian.energy(q, qd, p) + p.g * (p.M + 4 * p.m) * p.R
        assert proto.energy(q, qd) == pytest.approx(want, rel=1e-12)
        assert proto.energy(q, qd) == pytest.approx(_energy_expected(p, q, qd), rel=1e-12)


def _balanced(p, alpha):
    """Paper q at rest with the bobs' centre of mass straight below the shell's centre:
    Rz(psi) turns the bobs' sum c into the y-z plane, Rx(theta) onto -z."""
    c = bob_positions(p, alpha).sum(axis=0)
    psi = math.atan2(c[0], c[1])
    y = math.sin(psi) * c[0] + math.cos(psi) * c[1]
    theta = math.atan2(-y, -c[2])
    return np.array([0.0, theta, psi, 0.0, 0.0, *alpha])


def test_normal_force_threshold_and_contact_sum(fresh):
    """A balanced robot at rest on the ground: the contact normal forces carry the weight;
    above the lift-off height (metrics' rule R (1 + LIFT_OFF_HEIGHT)) the force is 0 whatever
    the contacts say."""
    p = PAPER
    q0 = _balanced(p, np.zeros(4))
    traj = fresh.simulate((q0, np.zeros(9)), 0.02, n_samples=3, locked=True)
    weight = (p.M + 4 * p.m) * p.g
    assert traj.normal_force[1:] == pytest.approx([weight, weight], rel=1e-6)
    limit = p.R * (1.0 + LIFT_OFF_HEIGHT)
    assert fresh.normal_force(limit) == pytest.approx(weight, rel=1e-6)
    assert fresh.normal_force(limit * (1 + 1e-12)) == 0.0
    pts = pybullet.getContactPoints(fresh.floating_body, fresh._plane, physicsClientId=fresh.cid)
    assert len(pts) > 0 and fresh.normal_force(p.R) == sum(c[9] for c in pts)


def test_simulate_records_what_ran(proto):
    """Settings, meta and the first sample, against the state written and the client's own
    parameters (PyBullet's getPhysicsEngineParameters)."""
    p = PROTOTYPE
    tau = np.array([0.01, -0.02, 0.015, 0.005])
    traj = proto.simulate((Q, QD), 0.01, tau=tau, dt=1e-3, n_samples=3, solver_iterations=7)
    params = pybullet.getPhysicsEngineParameters(physicsClientId=proto.cid)
    assert params["fixedTimeStep"] == 1e-3 * 5 / 5 and params["numSolverIterations"] == 7
    assert params["numSubSteps"] == 0
    assert traj.source == "pybullet" and np.array_equal(traj.t, [0.0, 0.005, 0.01])
    assert traj.settings["dt"] == 1e-3 and traj.settings["solver_iterations"] == 7
    assert traj.settings["lock"] == "none"
    assert traj.settings["gravity"] == [0.0, 0.0, -p.g]
    assert traj.meta["steps"] == 10 and traj.meta["pybullet"] == importlib.metadata.version("pybullet")
    assert 0.0 < traj.meta["wall_time_s"] < 60.0
    assert np.max(np.abs(traj.q[0] - Q)) <= 1e-12 and np.max(np.abs(traj.qd[0] - QD)) <= 1e-12
    assert traj.height[0] == p.R and np.isnan(traj.normal_force[0])
    assert traj.energy[0] == pytest.approx(_energy_expected(p, Q, QD), rel=1e-12)
    w = _world_omega(Q, QD)
    assert traj.constraint_residual[0] == pytest.approx(
        math.hypot(QD[3] - p.R * w[1], QD[4] + p.R * w[0]), rel=1e-12)
    # the work of constant torques: tau . (a - a0), every sample
    assert traj.work[0] == 0.0
    for k in (1, 2):
        assert traj.work[k] == pytest.approx(float(tau @ (traj.q[k, 5:] - Q[5:])), rel=1e-12, abs=1e-15)
    # the last sample is the floating body's state after the run, in paper terms
    W_p, W_R_B, W_v, W_w, alpha, alpha_d = proto.floating_state()
    assert traj.height[-1] == W_p[2] and np.array_equal(traj.q[-1, 5:], alpha)
    # default options: solver iterations 50, the step DEFAULT_DT
    traj = proto.simulate((Q, QD), 0.002, n_samples=3)
    params = pybullet.getPhysicsEngineParameters(physicsClientId=proto.cid)
    assert params["numSolverIterations"] == 50 and traj.settings["solver_iterations"] == 50
    assert traj.settings["dt"] == pytest.approx(1e-4, rel=1e-12) and traj.meta["steps"] == 20


def test_simulate_unwraps_the_euler_angles(fresh):
    """A fast spin about the vertical (phi_d = 40, 0.2 rad a sample): phi passes pi and keeps
    growing past 2 pi; each recorded sample is within 0.5 rad of the last (not wrapped)."""
    q0 = np.array([3.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    qd0 = np.array([40.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    traj = fresh.simulate((q0, qd0), 0.2, n_samples=41, locked=True)
    assert np.max(np.abs(np.diff(traj.q[:, :3], axis=0))) < 0.5
    assert traj.q[-1, 0] - q0[0] > 2 * math.pi


def test_simulate_with_gravity_uses_it_and_restores_the_client(proto):
    p = PROTOTYPE
    W_g = np.array([0.7, -0.4, -9.0])
    q0 = Q.copy()
    qd0 = np.r_[QD[:5], 0.0, 0.0, 0.0, 0.0]
    traj = proto.simulate((q0, qd0), 0.002, n_samples=2, gravity=W_g, locked=True)
    assert traj.settings["gravity"] == W_g.tolist()
    assert traj.energy[0] == pytest.approx(_energy_expected(p, q0, qd0, W_g), rel=1e-12)
    assert traj.settings["lock"] == ("POSITION_CONTROL a_i -> a_i(0), positionGain 1.0, "
                                     "velocityGain 1.0, force 1e+06")
    params = pybullet.getPhysicsEngineParameters(physicsClientId=proto.cid)
    assert (params["gravityAccelerationX"], params["gravityAccelerationY"],
            params["gravityAccelerationZ"]) == (0.0, 0.0, -p.g)
    # the energy afterwards is the robot's own gravity's again
    assert proto.energy(Q, QD) == pytest.approx(_energy_expected(p, Q, QD), rel=1e-12)


def test_locked_run_holds_the_pendulums_and_frees_them_afterwards(first_client):
    """Locked: a(t) = a(0). The next (unlocked) run starts from the same state as a run on a
    fresh adapter: the motors are off again (a held motor would keep a at its target)."""
    q0 = np.array([0.0, 1.2, 0.0, 0.0, 0.0, 0.5, -0.2, 0.9, 0.1])
    qd0 = np.array([0.0, 0.0, 0.0, 0.2, 0.0, 3.0, -3.0, 2.0, 1.0])
    a, b = pb.PybulletEngine(PAPER), pb.PybulletEngine(PAPER)
    try:
        locked = a.simulate((q0, np.r_[qd0[:5], 0, 0, 0, 0]), 0.02, n_samples=3, locked=True)
        assert np.max(np.abs(locked.q[:, 5:] - q0[5:])) <= 1e-7
        free_a = a.simulate((q0, qd0), 0.02, n_samples=3)
        free_b = b.simulate((q0, qd0), 0.02, n_samples=3)
        assert np.max(np.abs(free_a.q - free_b.q)) <= 1e-6
        assert np.max(np.abs(free_a.q[-1, 5:] - q0[5:])) > 1e-2  # they did turn
    finally:
        a.close()
        b.close()


def test_callable_torque_work_is_the_trapezoid_of_the_power(fresh):
    """Bullet's step is symplectic Euler (a_{n+1} = a_n + h ad_{n+1}); the work of a constant
    torque given as a callable, sum h/2 tau . (ad_n + ad_{n+1}), is tau . (a - a0) +
    h/2 tau . (ad_0 - ad_N)."""
    tau = np.array([0.3, -0.2, 0.1, 0.05])
    h = 1e-4
    q0 = np.array([0.0, 1.2, 0.0, 0.0, 0.0, 0.5, -0.2, 0.9, 0.1])
    qd0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.4, -0.3, 0.0, 0.2])
    seen = []

    def torque(t, q, qd):
        seen.append((t, q.copy(), qd.copy()))
        return tau

    traj = fresh.simulate((q0, qd0), 0.004, tau=torque, dt=h, n_samples=3)
    assert traj.meta["steps"] == 40 and len(seen) == 40
    # the callable sees the time and the paper state at the start of each step
    assert [t for t, _, _ in seen[:3]] == pytest.approx([0.0, h, 2 * h], abs=1e-15)
    assert np.max(np.abs(seen[0][1] - q0)) <= 1e-12 and np.max(np.abs(seen[0][2] - qd0)) <= 1e-12
    assert np.max(np.abs(seen[20][1] - traj.q[1])) <= 1e-12
    assert np.max(np.abs(seen[20][2] - traj.qd[1])) <= 1e-12
    for k in (1, 2):
        want = float(tau @ (traj.q[k, 5:] - q0[5:])) + 0.5 * h * float(tau @ (qd0[5:] - traj.qd[k, 5:]))
        assert traj.work[k] == pytest.approx(want, rel=1e-9, abs=1e-14)
    assert traj.work[0] == 0.0


def _hand_damped_run(eng, q0, qd0, tau, h, n, b_motor, b_roll):
    """n steps with paper Eq. 30 applied through PyBullet's API directly: motor torques
    tau - b_motor ad, and -b_roll (xd, yd) at the centre, from each step's starting state."""
    cid, body = eng.cid, eng.floating_body
    pybullet.setTimeStep(h, physicsClientId=cid)
    pybullet.setPhysicsEngineParameter(numSolverIterations=50, physicsClientId=cid)
    eng.set_state(q0, qd0)
    for _ in range(n):
        pos, _ = pybullet.getBasePositionAndOrientation(body, physicsClientId=cid)
        lin, _ = pybullet.getBaseVelocity(body, physicsClientId=cid)
        ad = np.array([s[1] for s in pybullet.getJointStates(body, eng._pend, physicsClientId=cid)])
        if b_roll:
            pybullet.applyExternalForce(body, -1, [-b_roll * lin[0], -b_roll * lin[1], 0.0], list(pos),
                                        pybullet.WORLD_FRAME, physicsClientId=cid)
        pybullet.setJointMotorControlArray(body, eng._pend, pybullet.TORQUE_CONTROL,
                                           forces=(tau - b_motor * ad).tolist(), physicsClientId=cid)
        pybullet.stepSimulation(physicsClientId=cid)
    return eng.floating_state()


@pytest.mark.parametrize("b_motor, b_roll", [(0.3, 0.0), (0.0, 2.0)])
def test_damped_simulate_and_plant_apply_paper_eq_30(b_motor, b_roll, first_client):
    """simulate and the closed loop's plant with damping: bit for bit the hand-applied damping
    of paper Eq. 30 (each side on its own fresh adapter)."""
    tau = np.array([0.3, -0.2, 0.1, 0.05])
    q0 = np.array([0.0, 1.2, 0.0, 0.0, 0.0, 0.5, -0.2, 0.9, 0.1])
    qd0 = np.array([0.1, 0.0, 0.2, 0.4, -0.3, 0.4, -0.3, 0.0, 0.2])
    params = PAPER.replace(b_motor=b_motor, b_roll=b_roll)
    engines = [pb.PybulletEngine(params) for _ in range(3)]
    try:
        want = _hand_damped_run(engines[0], q0, qd0, tau, 1e-4, 30, b_motor, b_roll)
        traj = engines[1].simulate((q0, qd0), 0.003, tau=tau, dt=1e-4, n_samples=2)
        got = engines[1].floating_state()
        plant = engines[2].closed_loop_plant(q0, qd0)
        plant.advance(tau, 30 * 1e-4)
        st = plant.state()
        for x, y in zip(got, want):
            assert np.array_equal(x, y)
        assert np.array_equal(st.W_p, want[0]) and np.array_equal(st.alpha_d, want[5])
        assert st.t == pytest.approx(30 * 1e-4, rel=1e-15)
        assert traj.meta["steps"] == 30
    finally:
        for e in engines:
            e.close()


def test_plant_dt_checks_settings_and_time(fresh):
    fresh.simulate((Q, QD), 0.002, n_samples=2, solver_iterations=7)  # the plant sets its own
    for bad in (0.0, -1e-3, float("nan"), float("inf"), "1e-4"):
        with pytest.raises(ParameterError) as exc:
            fresh.closed_loop_plant(Q, QD, dt=bad)
        assert str(exc.value) == f"dt: {bad!r} must be a finite number > 0"
    plant = fresh.closed_loop_plant(Q, np.zeros(9), dt=2e-4)
    assert plant.dt == 2e-4 and plant.name == "pybullet"
    params = pybullet.getPhysicsEngineParameters(physicsClientId=fresh.cid)
    assert params["fixedTimeStep"] == 2e-4 and params["numSolverIterations"] == 50
    s = plant.settings()
    assert s["dt"] == 2e-4 and s["solver_iterations"] == 50
    assert s["lateral_friction"] == models.CONTACT_FRICTION
    assert sorted(s) == sorted(fresh.settings())  # the engine's settings, the plant's step
    plant.advance(np.zeros(4), 10 * 2e-4)
    assert plant.state().t == pytest.approx(10 * 2e-4, rel=1e-15)
    plant.advance(np.zeros(4), 3 * 2e-4)
    assert plant.state().t == pytest.approx(13 * 2e-4, rel=1e-15)
    st = plant.state()
    assert np.max(np.abs(st.B_omega - st.W_R_B.T @ pybullet.getBaseVelocity(
        fresh.floating_body, physicsClientId=fresh.cid)[1])) <= 1e-15
    assert fresh.closed_loop_plant(Q, QD).dt == pb.DEFAULT_DT == 1e-4


def test_versions_and_settings(proto):
    assert proto.versions() == {"pybullet": importlib.metadata.version("pybullet")}
    s = proto.settings()
    assert s == {"dt": 1e-4, "solver_iterations": 50, "lateral_friction": 10.0,
                 "rolling_friction": 0.0, "spinning_friction": 0.0, "restitution": 0.0,
                 "linear_damping": 0.0, "angular_damping": 0.0, "joint_motors": "disabled",
                 "max_joint_velocity": 1e6, "URDF_USE_INERTIA_FROM_FILE": True,
                 "gravity": [0.0, 0.0, -PROTOTYPE.g], "file_caching": False}


def test_bad_vectors_name_the_argument(proto):
    """Each entry point checks its vectors and names the argument (one-line ParameterError)."""
    plant = proto.closed_loop_plant(Q, np.zeros(9))
    calls = [
        ("q", (9,), lambda v: proto.mass_matrix(v), 9),
        ("q", (9,), lambda v: proto.bias(v, QD), 9),
        ("qd", (9,), lambda v: proto.bias(Q, v), 9),
        ("q", (9,), lambda v: proto.gravity(v), 9),
        ("q", (9,), lambda v: proto.shell_pose(v), 9),
        ("q", (9,), lambda v: proto.energy(v, QD), 9),
        ("qd", (9,), lambda v: proto.energy(Q, v), 9),
        ("alpha", (4,), lambda v: proto.facts(v), 4),
        ("alpha", (4,), lambda v: proto.floating_mass_matrix_raw(v), 4),
        ("q0", (9,), lambda v: proto.closed_loop_plant(v, QD), 9),
        ("qd0", (9,), lambda v: proto.closed_loop_plant(Q, v), 9),
        ("tau", (4,), lambda v: plant.advance(v, 1e-4), 4),
    ]
    for name, shape, call, n in calls:
        with pytest.raises(ParameterError) as exc:
            call(np.zeros(n - 1))
        assert str(exc.value) == f"{name}: expected shape {shape}, got shape ({n - 1},)", name


def test_gimbal_lock_is_named_with_the_engine_and_the_time(fresh):
    """theta = 0 at the first sample; and theta crossing below the gimbal-lock band (|sin
    theta| < 1e-6) between samples, where a torque callable needs the paper state of a step:
    SingularConfiguration names the engine and the sample's time."""
    from crossval.errors import SingularConfiguration

    with pytest.raises(SingularConfiguration) as exc:
        fresh.simulate((np.zeros(9), np.zeros(9)), 0.01, n_samples=3)
    assert str(exc.value).startswith("pybullet t = 0 s: theta = 0.000e+00 rad is at gimbal lock")
    q0 = np.array([0.0, 1.05e-6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    qd0 = np.array([0.0, -1e-3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # 1e-7 rad a step
    with pytest.raises(SingularConfiguration) as exc:
        fresh.simulate((q0, qd0), 0.01, n_samples=3, tau=lambda t, q, qd: np.zeros(4))
    assert str(exc.value).startswith("pybullet t = 0 s: theta = 9.500e-07 rad is at gimbal lock")
