"""Unit tests of the Drake adapter's parts: the contact settings' checks and their record, the
capture of Drake's log lines and warnings, the roll damper's force, the model refusals, the state
written into the contact plant and read back, a short run's energy, work, constraint residual
and contact force against closed forms, the closed-loop plant, and Drake's failures as one-line
errors.

Every model is the committed one (PAPER: R = 1; PROTOTYPE: R = 0.165, so that a lost or
inverted factor R shows); each run lasts at most 0.2 simulated s. The adapters are built here
(about 10 ms each), not taken from tests.conftest's cache: what a cached adapter holds (its
plants, its contact rigs) was built before this session, and a change to the building code
would go unseen."""

import dataclasses
import importlib.metadata
import logging
import math
import re
import time
import warnings

import numpy as np
import pytest

pytest.importorskip("pydrake")

from pydrake.geometry import Role
from pydrake.multibody.plant import ContactModel, DiscreteContactApproximation

from crossval import lagrangian, models
from crossval.engines import base
from crossval.engines import drake_ as dk
from crossval.errors import CrossvalError, ModelError, ParameterError, SingularConfiguration
from crossval.foundations.params import PAPER, PROTOTYPE
from crossval.foundations.sampling import random_configurations
from crossval.foundations.scenarios import SCENARIOS
from tests.conftest import SEED

#: A generic start off every symmetry (prototype's R); qd0 slips: the contact point moves.
Q0 = np.array([0.3, np.pi / 2 - 0.2, 0.1, 0.05, -0.02, 0.3, -0.4, 1.0, 2.0])
QD0 = np.array([0.5, -0.3, 0.7, 0.2, 0.1, 0.1, 0.2, -0.3, 0.4])
TAU = np.array([0.1, -0.2, 0.3, 0.05])
#: k of one geometry (module docstring: 1e7 N/m on both, in series 5e6 N/m)
K_SERIES = 5.0e6


def _e_w(phi, theta):
    """E_W(phi, theta): Euler rates -> world angular velocity (paper Eq. 11, written out)."""
    return np.array([[0.0, math.cos(phi), math.sin(phi) * math.sin(theta)],
                     [0.0, math.sin(phi), -math.cos(phi) * math.sin(theta)],
                     [1.0, 0.0, math.cos(theta)]])


def _zxz(phi, theta, psi):
    """Rz(phi) Rx(theta) Rz(psi), written out."""
    def rz(a):
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    c, s = math.cos(theta), math.sin(theta)
    return rz(phi) @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ rz(psi)


@pytest.fixture(scope="module")
def proto():
    return dk.DrakeEngine(PROTOTYPE)


@pytest.fixture(scope="module")
def paper():
    return dk.DrakeEngine(PAPER)


# -- ContactSettings ---------------------------------------------------------------------------
def test_defaults_are_the_documented_values():
    """The module docstring's values; zero is allowed for dissipation and relaxation time."""
    s = dk.ContactSettings()
    assert s.validated() is s
    assert (s.dt, s.approximation, s.point_stiffness, s.hunt_crossley_dissipation,
            s.relaxation_time, s.friction, s.stiction_tolerance, s.start) == \
        (1e-4, "tamsi", 1e7, 0.0, 5e-5, 10.0, 1e-4, "static")
    assert s.combined_stiffness == K_SERIES
    assert dk.ContactSettings(point_stiffness=3.0).combined_stiffness == 1.5
    zero = dk.ContactSettings(hunt_crossley_dissipation=0.0, relaxation_time=0.0)
    assert zero.validated() is zero
    for approximation in ("tamsi", "sap", "lagged", "similar"):
        dk.ContactSettings(approximation=approximation, start="touching").validated()
    dk.ContactSettings(point_stiffness=10**6, dt=1).validated()  # ints are numbers


@pytest.mark.parametrize("field, value, message", [
    ("approximation", "euler", "approximation: 'euler' is not one of tamsi, sap, lagged, similar"),
    ("start", "floating", "start: 'floating' is not one of static, touching"),
    ("dt", 0.0, "dt: 0.0 must be a finite number > 0"),
    ("dt", -1e-4, "dt: -0.0001 must be a finite number > 0"),
    ("point_stiffness", math.inf, "point_stiffness: inf must be a finite number > 0"),
    ("friction", math.nan, "friction: nan must be a finite number > 0"),
    ("friction", 0, "friction: 0 must be a finite number > 0"),
    ("stiction_tolerance", "1e-4", "stiction_tolerance: '1e-4' must be a finite number > 0"),
    ("hunt_crossley_dissipation", -1e-9,
     "hunt_crossley_dissipation: -1e-09 must be a finite number >= 0"),
    ("relaxation_time", -math.inf, "relaxation_time: -inf must be a finite number >= 0"),
])
def test_validated_names_the_field(field, value, message):
    with pytest.raises(ParameterError) as exc:
        dk.ContactSettings(**{field: value}).validated()
    assert str(exc.value) == message


def test_settings_dict_records_every_setting():
    s = dk.ContactSettings(dt=2e-4, approximation="sap", point_stiffness=4e6,
                           hunt_crossley_dissipation=1.0, relaxation_time=1e-3, friction=0.5,
                           stiction_tolerance=1e-3, start="touching")
    fixed = {"scheme": "discrete", "contact_model": "point", "penetration_allowance": 1e-3,
             "sap_near_rigid_threshold": 1.0, "use_sampled_output_ports": False,
             "ground": "HalfSpace z = 0", "joint_damping": "params.b_motor",
             "roll_damping": "params.b_roll, explicit per step",
             "actuator_effort_limit": math.inf, "rotor_inertia": 0.0, "gear_ratio": 1.0}
    assert dk.settings_dict(s) == {
        "dt": 2e-4, "approximation": "sap", "point_stiffness": 4e6,
        "hunt_crossley_dissipation": 1.0, "relaxation_time": 1e-3, "friction": 0.5,
        "stiction_tolerance": 1e-3, "start": "touching", "combined_point_stiffness": 2e6,
        "static_friction": 0.5, "dynamic_friction": 0.5, **fixed}
    assert dk.settings_dict() == {
        "dt": 1e-4, "approximation": "tamsi", "point_stiffness": 1e7,
        "hunt_crossley_dissipation": 0.0, "relaxation_time": 5e-5, "friction": 10.0,
        "stiction_tolerance": 1e-4, "start": "static", "combined_point_stiffness": K_SERIES,
        "static_friction": 10.0, "dynamic_friction": 10.0, **fixed}
def test_engine_settings_are_the_defaults_and_the_damping(paper):
    damped = paper.with_params(PAPER.replace(b_motor=0.05, b_roll=0.3))
    assert damped.settings() == {**dk.settings_dict(), "b_motor": 0.05, "b_roll": 0.3,
                                 "gravity": [0.0, 0.0, -9.81], "lock": "none"}


def test_unknown_setting_lists_the_known_ones(paper):
    eng = paper
    with pytest.raises(ParameterError) as exc:
        eng._settings_for(None, {"zeta": 1.0, "alpha": 2.0})
    assert str(exc.value) == ("alpha: not a Drake contact setting; known: dt, approximation, "
                              "friction, hunt_crossley_dissipation, point_stiffness, "
                              "relaxation_time, start, stiction_tolerance")
    with pytest.raises(ParameterError, match="^dt: not a Drake contact setting"):
        eng._settings_for(None, {"dt": 1e-3})  # dt is an argument, not an override
    assert eng._settings_for(None, {}) == dk.ContactSettings()
    assert eng._settings_for(2e-4, {"friction": 3.0}) == dk.ContactSettings(dt=2e-4, friction=3.0)


# -- log capture -------------------------------------------------------------------------------
def test_quiet_drake_captures_and_restores(caplog):
    logger = logging.getLogger("drake")
    handlers, propagate = list(logger.handlers), logger.propagate
    sink, inner = [], []
    with caplog.at_level(logging.INFO, logger="drake"), dk.quiet_drake(sink):
        logger.warning("stiff %d", 7)
        logger.info("loaded")
        with dk.quiet_drake(inner):  # nested: the outer sink keeps everything
            logger.error("nested")
        for _ in range(2):  # the same warning twice: both kept ("always")
            warnings.warn("careful", UserWarning, stacklevel=1)
    assert sink == ["warning: stiff 7", "info: loaded", "error: nested",
                    "warning: UserWarning: careful", "warning: UserWarning: careful"]
    assert inner == [] and caplog.records == []  # captured, not propagated
    assert logger.handlers == handlers and logger.propagate == propagate
    with pytest.raises(KeyError), dk.quiet_drake([]):  # restored after an error too
        raise KeyError("x")
    assert logger.handlers == handlers and logger.propagate == propagate


# -- model refusals ----------------------------------------------------------------------------
def _files(**replace) -> base.ModelFiles:
    return dataclasses.replace(base.ModelFiles.committed(PAPER), **replace)


def test_named_lookup_names_the_missing_element(paper, tmp_path):
    with pytest.raises(ModelError) as exc:
        dk._named(paper.plant, "m.urdf", "Body", "hull")
    assert str(exc.value) == "m.urdf: drake: the model has no body 'hull'"
    floating = base.ModelFiles.committed(PAPER).floating_urdf
    with pytest.raises(ModelError) as exc:  # the floating model has no paper-coordinate joints
        dk.DrakeEngine(PAPER, _files(paper_urdf=floating))
    assert str(exc.value) == f"{floating}: drake: the model has no joint 'root_phi'"
    text = {"paper_urdf": models.urdf_text(PAPER, "paper_coords"),
            "floating_urdf": models.urdf_text(PAPER, "floating")}
    for kind, old, new, missing in (("paper_urdf", '"shell"', '"hull"', "body 'shell'"),
                                    ("floating_urdf", '"shell"', '"hull"', "body 'shell'"),
                                    ("floating_urdf", 'name="pendulum_4"', 'name="pendulum_x"',
                                     "joint 'pendulum_4'")):
        path = tmp_path / f"{kind}_{new.strip(chr(34))[5:]}.urdf"
        path.write_text(text[kind].replace(old, new))
        with pytest.raises(ModelError) as exc:
            dk.DrakeEngine(PAPER, _files(**{kind: path}))
        assert str(exc.value) == f"{path}: drake: the model has no {missing}"
        if kind == "floating_urdf":
            with pytest.raises(ModelError) as exc, dk.quiet_drake([]):
                dk.build_contact_rig(path, PAPER, dk.ContactSettings(), [])
            assert str(exc.value) == f"{path}: drake: the model has no {missing}"


def test_drake_refusal_names_the_file_and_drake_s_reason(tmp_path):
    path = tmp_path / "odd.urdf"
    path.write_text(models.urdf_text(PAPER, "floating").replace('type="revolute"',
                                                                'type="frobnicate"', 1))
    with pytest.raises(ModelError) as exc:
        dk.DrakeEngine(PAPER, _files(floating_urdf=path))
    msg = str(exc.value)
    assert msg.startswith(f"{path}: drake could not load the model: ") and "\n" not in msg
    assert "unrecognized type: 'frobnicate'" in msg


def test_shell_must_be_free_and_collide(tmp_path):
    paper = base.ModelFiles.committed(PAPER).paper_urdf
    with pytest.raises(ModelError) as exc:
        dk.DrakeEngine(PAPER, _files(floating_urdf=paper))
    assert str(exc.value) == f"{paper}: drake: the shell is not a free body"
    with pytest.raises(ModelError) as exc, dk.quiet_drake([]):
        dk.build_contact_rig(paper, PAPER, dk.ContactSettings(), [])
    assert str(exc.value) == f"{paper}: drake: the shell is not a free body"
    path = tmp_path / "no_collision.urdf"
    path.write_text(re.sub(r"<collision>.*?</collision>", "", models.urdf_text(PAPER, "floating"),
                           count=1, flags=re.S))
    eng = dk.DrakeEngine(PAPER, _files(floating_urdf=path))  # facts need no collision
    with pytest.raises(ModelError) as exc:
        eng.contact_rig()
    assert str(exc.value) == f"{path}: drake: the shell has no collision geometry"


def test_paper_model_needs_exactly_nine_coordinates(tmp_path):
    extra = ('<link name="extra"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/>'
             '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
             '</link><joint name="extra" type="revolute"><parent link="shell"/><child link='
             '"extra"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1" '
             'upper="1" effort="1" velocity="1"/></joint></robot>')
    path = tmp_path / "ten.urdf"
    path.write_text(models.urdf_text(PAPER, "paper_coords").replace("</robot>", extra))
    with pytest.raises(ModelError) as exc:
        dk.DrakeEngine(PAPER, _files(paper_urdf=path))
    names = list(models.PAPER_COORDINATE_JOINTS)
    assert str(exc.value) == f"{path}: expected the 9 joints {names}"


def test_versions_is_the_installed_distribution(paper):
    assert paper.versions() == {"drake": importlib.metadata.version("drake")}
    assert re.fullmatch(r"1\.\d+\.\d+", paper.versions()["drake"])


# -- the continuous plants --------------------------------------------------------------------
def test_new_adapter_matches_the_lagrangian(proto):
    """M, V + G, G, K + U (zero of U at z = 0: the centre at R adds M g R), the shell's pose and
    the facts of a newly built adapter; continuous plants (time step 0)."""
    P = PROTOTYPE
    assert proto.plant.time_step() == 0.0 and proto.fplant.time_step() == 0.0
    for q, qd in random_configurations(3, SEED):
        M = lagrangian.mass_matrix(q, P)
        assert np.max(np.abs(proto.mass_matrix(q) - M)) <= 1e-12 * np.max(np.abs(M))
        G = lagrangian.gravity(q, P)
        assert np.max(np.abs(proto.gravity(q) - G)) <= 1e-12 * np.max(np.abs(G))
        b = lagrangian.coriolis(q, qd, P) + G
        assert np.max(np.abs(proto.bias(q, qd) - b)) <= 1e-12 * np.max(np.abs(b))
        e = lagrangian.energy(q, qd, P) + P.total_mass * P.g * P.R
        assert proto.energy(q, qd) == pytest.approx(e, rel=1e-12)
        W_p, W_R_B = proto.shell_pose(q)
        assert np.allclose(W_p, [q[3], q[4], P.R], rtol=0, atol=1e-15)
        assert np.allclose(W_R_B, _zxz(*q[:3]), rtol=0, atol=1e-15)
    for alpha in (np.zeros(4), np.array([0.3, -1.2, 2.5, 0.7])):
        diff = proto.facts(alpha).max_abs_difference(base.expected_facts(P, alpha))
        assert max(diff.values()) <= 1e-12, diff


def test_matrix_arguments_are_named(proto):
    with pytest.raises(ParameterError, match=r"^q: expected shape \(9,\), got shape \(8,\)$"):
        proto.mass_matrix(np.zeros(8))
    with pytest.raises(ParameterError, match=r"^qd: expected shape \(9,\), got shape \(8,\)$"):
        proto.bias(Q0, np.zeros(8))
    with pytest.raises(ParameterError, match=r"^alpha: expected shape \(4,\), got shape \(3,\)$"):
        proto.facts(np.zeros(3))


# -- the contact rig ---------------------------------------------------------------------------
def _material(inspector, gid, name):
    return inspector.GetProximityProperties(gid).GetProperty("material", name)


def test_new_rig_carries_the_settings():
    """A rig built here (not a cached one) at non-default settings: each on the built plant
    and its geometries; gravity (0, 0, -g) before any run; the motors on the pendulums."""
    P = PROTOTYPE
    s = dk.ContactSettings(dt=2e-4, approximation="sap", point_stiffness=4e6,
                           hunt_crossley_dissipation=1.5, relaxation_time=1e-3, friction=0.5)
    rig = dk.DrakeEngine(P.replace(b_motor=0.02)).contact_rig(s)
    plant, inspector = rig.plant, rig.scene_graph.model_inspector()
    assert rig.settings == s and plant.time_step() == 2e-4
    assert plant.get_discrete_contact_approximation() == DiscreteContactApproximation.kSap
    assert plant.get_contact_model() == ContactModel.kPoint
    assert not plant.has_sampled_output_ports() and plant.get_sap_near_rigid_threshold() == 1.0
    assert list(plant.gravity_field().gravity_vector()) == [0.0, 0.0, -P.g]
    ground = inspector.GetGeometries(inspector.world_frame_id(), Role.kProximity)
    shell = plant.GetCollisionGeometriesForBody(rig.shell)
    assert [inspector.GetName(g) for g in ground] == ["ground"] and len(shell) == 1
    for gid in ground + shell:
        friction = _material(inspector, gid, "coulomb_friction")
        assert friction.static_friction() == friction.dynamic_friction() == 0.5
        assert _material(inspector, gid, "point_contact_stiffness") == 4e6
        assert _material(inspector, gid, "hunt_crossley_dissipation") == 1.5
        assert _material(inspector, gid, "relaxation_time") == 1e-3
    assert [j.name() for j in rig.joints] == list(models.PENDULUM_JOINTS)
    assert all(j.default_damping() == 0.02 for j in rig.joints)
    acts = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
    assert [(a.name(), a.joint().name()) for a in acts] == \
        [(f"{n}_motor", n) for n in models.PENDULUM_JOINTS]
    assert rig.shell.name() == "shell" and rig.shell.is_floating_base_body()


def test_plant_config_passes_the_module_constants(monkeypatch):
    """The config carries this module's constants, not Drake's defaults: today they are equal
    (penetration allowance 1e-3, near-rigid threshold 1.0; sampled ports False is not), so
    they are set to other values here (pydrake 1.51 has no getter for the allowance)."""
    monkeypatch.setattr(dk, "PENETRATION_ALLOWANCE", 2e-3)
    monkeypatch.setattr(dk, "SAP_NEAR_RIGID_THRESHOLD", 0.5)
    monkeypatch.setattr(dk, "USE_SAMPLED_OUTPUT_PORTS", True)
    c = dk.plant_config(dk.ContactSettings(dt=2e-4, approximation="sap", stiction_tolerance=3e-4))
    assert (c.penetration_allowance, c.sap_near_rigid_threshold, c.use_sampled_output_ports) == \
        (2e-3, 0.5, True)
    assert (c.time_step, c.discrete_contact_approximation, c.contact_model,
            c.stiction_tolerance) == (2e-4, "sap", "point", 3e-4)


def test_stiction_tolerance_reaches_the_plant(proto):
    """Sliding at QD0 (|v| ~ 0.33 m/s): friction mu N at the default 1e-4 m/s, far less when the
    stiction tolerance (10 m/s) exceeds the sliding speed (regularized friction)."""
    out = {}
    for tol in (1e-4, 10.0):
        rig = proto.contact_rig(dk.ContactSettings(stiction_tolerance=tol))
        proto._reset(rig, Q0, QD0)
        normal, ft = proto.contact_force(rig)
        out[tol] = np.linalg.norm(ft) / (dk.FRICTION * normal)
    assert out[1e-4] == pytest.approx(1.0, rel=1e-3) and out[10.0] < 0.2, out


def test_rigs_are_cached_per_settings_and_damping():
    eng = dk.DrakeEngine(PAPER)
    rig = eng.contact_rig()
    assert eng.contact_rig() is rig and eng.contact_rig(dk.ContactSettings()) is rig
    assert eng.contact_rig(dk.ContactSettings(friction=5.0)) is not rig
    damped = eng.with_params(PAPER.replace(b_motor=0.05))
    assert damped.contact_rig() is not rig and eng.contact_rig() is rig
    assert damped.contact_rig() is damped.contact_rig()
    assert eng.with_params(PAPER.replace(b_roll=0.2)).contact_rig() is not rig
    with pytest.raises(ParameterError, match="^start: 'x' is not one of"):
        eng.contact_rig(dk.ContactSettings(start="x"))
    assert eng.load_log and all(line.startswith(("warning: ", "info: ")) for line in eng.load_log)


# -- the roll damper ---------------------------------------------------------------------------
def test_roll_damper_force_by_hand():
    """nx = 7, nv = 3 (nq = 4), vx = 1: f = -b (x[5], x[6]) in slots 1, 2, zero elsewhere."""
    damper = dk.RollDamper(7, 3, 1, 0.5)
    ctx = damper.CreateDefaultContext()
    damper.get_input_port(0).FixValue(ctx, np.arange(1.0, 8.0))
    assert np.array_equal(damper.get_output_port(0).Eval(ctx), [0.0, -3.0, -3.5])
    damper = dk.RollDamper(7, 4, 0, 2.0)  # nq = 3, slots 0, 1 from x[3], x[4]
    ctx = damper.CreateDefaultContext()
    damper.get_input_port(0).FixValue(ctx, np.arange(1.0, 8.0))
    assert np.array_equal(damper.get_output_port(0).Eval(ctx), [-8.0, -10.0, 0.0, 0.0])


def test_roll_damper_acts_on_the_centre_velocity(paper):
    eng = paper.with_params(PAPER.replace(b_roll=0.3))
    rig = eng.contact_rig()
    eng._reset(rig, Q0, np.array([0.0, 0.0, 0.0, 0.2, -0.1, 0.0, 0.0, 0.0, 0.0]))
    (damper,) = [s for s in rig.diagram.GetSystems() if isinstance(s, dk.RollDamper)]
    ctx = damper.GetMyContextFromRoot(rig.simulator.get_context())
    f = np.array(damper.get_output_port(0).Eval(ctx))
    v = np.array(rig.plant.GetVelocities(rig.plant_context))
    (ix,) = np.flatnonzero(v == 0.2)
    (iy,) = np.flatnonzero(v == -0.1)
    expected = np.zeros(rig.plant.num_velocities())
    expected[[ix, iy]] = [-0.06, 0.03]
    assert np.allclose(f, expected, rtol=0, atol=1e-15) and iy == ix + 1


# -- state in, state out -----------------------------------------------------------------------
@pytest.mark.parametrize("start", ["static", "touching"])
def test_set_state_writes_the_paper_state(proto, start):
    P = PROTOTYPE
    rig = proto.contact_rig(dk.ContactSettings(start=start))
    proto._reset(rig, Q0, QD0)
    p, c = rig.plant, rig.plant_context
    X = p.EvalBodyPoseInWorld(c, rig.shell)
    depth = P.total_mass * P.g / K_SERIES if start == "static" else 0.0
    assert np.allclose(X.translation(), [Q0[3], Q0[4], P.R - depth], rtol=0, atol=1e-15)
    assert np.allclose(X.rotation().matrix(), _zxz(*Q0[:3]), rtol=0, atol=1e-15)
    V = p.EvalBodySpatialVelocityInWorld(c, rig.shell)
    assert np.allclose(V.translational(), [QD0[3], QD0[4], 0.0], rtol=0, atol=1e-15)
    assert np.allclose(V.rotational(), _e_w(Q0[0], Q0[1]) @ QD0[:3], rtol=0, atol=1e-15)
    assert [j.get_angle(c) for j in rig.joints] == list(Q0[5:])
    assert [j.get_angular_rate(c) for j in rig.joints] == list(QD0[5:])
    q, qd, W_w, z = proto._sample(rig, 0.0, None)
    assert np.max(np.abs(q - Q0)) <= 1e-12 and np.max(np.abs(qd - QD0)) <= 1e-12
    assert np.allclose(W_w, _e_w(Q0[0], Q0[1]) @ QD0[:3], rtol=0, atol=1e-15)
    assert z == X.translation()[2]


def test_sample_names_drake_and_the_time_at_gimbal_lock(paper):
    eng = paper
    rig = eng.contact_rig()
    eng._reset(rig, np.zeros(9), np.zeros(9))  # theta = 0: z-x-z angles undefined
    with pytest.raises(SingularConfiguration, match=r"drake t = 0\.25 s"):
        eng._sample(rig, 0.25, None)


@pytest.mark.parametrize("t_end, n_samples", [(0.1, 21), (0.2, 5)])
def test_spin_is_unwrapped(paper, t_end, n_samples):
    """A spin about the vertical at 40 rad/s: phi passes pi and keeps growing, each sample
    unwrapped to the one before (at 0.2 s in 5 samples, 2 rad apart: within pi of the sample
    before, not of the one before that)."""
    q0 = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.3, -0.4, 1.0, 2.0])
    qd0 = np.zeros(9)
    qd0[0] = 40.0
    tr = paper.simulate((q0, qd0), t_end, n_samples=n_samples)
    step = 40.0 * t_end / (n_samples - 1)
    assert np.all(np.abs(np.diff(tr.q[:, 0]) - step) < 0.3 * step), tr.q[:, 0]


# -- a short run against closed forms ----------------------------------------------------------
@pytest.fixture
def proto_run(proto):
    """Run anew for each test (10 ms): mutmut credits a module fixture's run to the first test
    only, and runs a mutant of the run's code against the tests it credits."""
    first = proto.simulate((Q0, QD0), 0.01, n_samples=3, tau=TAU)
    t0 = time.perf_counter()
    tr = proto.simulate((Q0, QD0), 0.01, n_samples=3, tau=TAU)
    return tr, first, time.perf_counter() - t0


def test_run_record_and_start(proto_run):
    P = PROTOTYPE
    tr, first, wall = proto_run
    assert np.array_equal(tr.t, [0.0, 0.005, 0.01]) and tr.scenario == "custom"
    assert tr.meta["steps"] == 100 and first.meta["steps"] == 100  # each run counts its own
    assert np.array_equal(tr.q, first.q)  # every run starts afresh at t = 0
    assert tr.meta["drake"] == importlib.metadata.version("drake") and tr.meta["drake_log"] == []
    assert 0 < tr.meta["wall_time_s"] <= wall
    assert tr.settings == {**dk.settings_dict(), "b_motor": P.b_motor, "b_roll": P.b_roll,
                           "gravity": [0.0, 0.0, -P.g], "lock": "none"}
    assert np.max(np.abs(tr.q[0] - Q0)) <= 1e-12 and np.max(np.abs(tr.qd[0] - QD0)) <= 1e-12
    depth = P.total_mass * P.g / K_SERIES
    assert tr.height[0] == pytest.approx(P.R - depth, rel=0, abs=1e-15)
    # K is the paper's (no vertical velocity); U = M g z_centre with Drake's zero at z = 0
    e0 = lagrangian.energy(Q0, QD0, P) + P.total_mass * P.g * (P.R - depth)
    assert tr.energy[0] == pytest.approx(e0, rel=1e-12)
    assert np.all(tr.height < P.R) and np.all(np.diff(tr.q[:, 5:], axis=0) != 0)


def test_run_records_its_own_settings(proto):
    P = PROTOTYPE
    tr = proto.simulate((Q0, QD0), 0.002, n_samples=2, stiction_tolerance=2e-4, dt=5e-5)
    s = dk.ContactSettings(stiction_tolerance=2e-4, dt=5e-5)
    assert tr.settings == {**dk.settings_dict(s), "b_motor": P.b_motor, "b_roll": P.b_roll,
                           "gravity": [0.0, 0.0, -P.g], "lock": "none"}
    assert tr.meta["steps"] == 40


def test_run_work_and_constraint_residual(proto_run):
    """Work tau . (a(t) - a(0)); residual |(xd - R w_y, yd + R w_x)| with W_w = E_W e_d."""
    tr, _, _ = proto_run
    assert np.allclose(tr.work, (tr.q[:, 5:] - Q0[5:]) @ TAU, rtol=0, atol=1e-15)
    assert tr.work[0] == 0.0 and np.all(tr.work[1:] != 0)
    for q, qd, r in zip(tr.q, tr.qd, tr.constraint_residual):
        w = _e_w(q[0], q[1]) @ qd[:3]
        expected = math.hypot(qd[3] - PROTOTYPE.R * w[1], qd[4] + PROTOTYPE.R * w[0])
        assert r == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert tr.constraint_residual[0] > 0.1  # QD0 slips


def test_contact_force_is_the_ground_on_the_robot(proto_run):
    """Sliding: the normal force carries about the weight (a step's dynamics on top), and the
    friction is mu N against the contact point's sliding velocity v = W_v + W_omega x (-R e_z)."""
    P = PROTOTYPE
    tr, _, _ = proto_run
    assert tr.normal_force[0] == pytest.approx(P.total_mass * P.g, rel=0.01)
    ft = tr.tangential_force[0]
    assert np.linalg.norm(ft) == pytest.approx(dk.FRICTION * tr.normal_force[0], rel=1e-3)
    w = _e_w(Q0[0], Q0[1]) @ QD0[:3]
    v = np.array([QD0[3], QD0[4], 0.0]) + np.cross(w, [0.0, 0.0, -P.R])
    cos = -ft @ v[:2] / (np.linalg.norm(ft) * np.linalg.norm(v[:2]))
    assert cos > 0.99


def test_callable_torque_work_is_the_sum_over_steps(proto):
    """One step per sample: tau_fn sees (n h, q_n, qd_n) and the work is the sum of
    tau_n . (a_{n+1} - a_n) over the samples."""
    calls = []

    def tau_fn(t, q, qd):
        calls.append((t, q.copy(), qd.copy()))
        return TAU * (1.0 + 10.0 * t)

    h = dk.DEFAULT_DT
    tr = proto.simulate((Q0, QD0), 5 * h, n_samples=6, tau=tau_fn)
    assert tr.meta["steps"] == 5 and len(calls) == 5
    expected = [0.0]
    for n, (t, q, qd) in enumerate(calls):
        assert t == pytest.approx(n * h, rel=1e-12)
        assert np.max(np.abs(q - tr.q[n])) <= 1e-12 and np.max(np.abs(qd - tr.qd[n])) <= 1e-12
        expected.append(expected[-1] + TAU * (1.0 + 10.0 * t) @ (tr.q[n + 1, 5:] - tr.q[n, 5:]))
    assert np.allclose(tr.work, expected, rtol=1e-12, atol=1e-18)
    with pytest.raises(ParameterError, match=r"^tau\(t, q, qd\): expected shape \(4,\)"):
        proto.simulate((Q0, QD0), 2 * h, n_samples=3, tau=lambda t, q, qd: np.zeros(3))


# -- failures ----------------------------------------------------------------------------------
def test_solver_failure_is_one_line(paper):
    eng = paper
    rig = eng.contact_rig(dk.ContactSettings(approximation="sap", dt=2e-4))
    eng._reset(rig, Q0, np.zeros(9))
    rig.simulator.get_mutable_context().SetTime(0.25)
    err = dk.solver_failure(rig, RuntimeError("  Solver failed. Try this.\nsecond line"))
    assert isinstance(err, CrossvalError)
    assert str(err) == ("drake: Solver failed (near t = 0.25 s, sap at dt = 0.0002); a smaller "
                        "dt may help")
    assert str(dk.solver_failure(rig, RuntimeError(""))).startswith("drake: RuntimeError (near")


ONE_LINE = re.compile(r"drake: MultibodyPlant's discrete update solver failed to converge [^\n]* "
                      r"\(near t = (\S+) s, tamsi at dt = 0\.0001\); a smaller dt may help")


@pytest.mark.parametrize("tau", [1e8, 1e30])
def test_drake_failures_in_a_run_are_one_line(paper, tau):
    """A step Drake cannot solve, in a step (1e8 N m: within the first sample interval) and in
    the first sample's contact results (1e30 N m: their evaluation solves the step from the
    start, t = 0): a one-line CrossvalError."""
    q0 = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.3, -0.4, 1.0, 2.0])
    with pytest.raises(CrossvalError) as exc:
        paper.simulate((q0, np.zeros(9)), 0.01, n_samples=3, tau=np.full(4, tau))
    match = ONE_LINE.fullmatch(str(exc.value))
    assert match, str(exc.value)
    t = float(match.group(1))
    assert (0.0 < t < 0.005) if tau == 1e8 else t == 0.0


# -- the closed-loop plant ---------------------------------------------------------------------
def test_closed_loop_plant_steps_as_simulate():
    """A new adapter: the plant's rig is built (gravity, damping) by closed_loop_plant."""
    P = PROTOTYPE
    proto = dk.DrakeEngine(P)
    plant = proto.closed_loop_plant(Q0, QD0)
    assert plant.dt == 1e-4 and plant.name == "drake"
    assert plant.settings() == {**dk.settings_dict(), "b_motor": P.b_motor, "b_roll": P.b_roll}
    st = plant.state()
    assert st.t == 0.0
    assert np.allclose(st.W_p, [Q0[3], Q0[4], P.R - P.total_mass * P.g / K_SERIES], atol=1e-15)
    q, qd = st.to_paper()
    assert np.max(np.abs(q - Q0)) <= 1e-12 and np.max(np.abs(qd - QD0)) <= 1e-12
    plant.advance(TAU, 0.004)
    plant.advance(TAU, 0.006)  # the steps add up
    st = plant.state()
    assert st.t == pytest.approx(0.01, rel=1e-12)
    ref = proto.simulate((Q0, QD0), 0.01, n_samples=2, tau=TAU)
    q, qd = st.to_paper()
    assert np.max(np.abs(q - ref.q[-1])) <= 1e-12 and np.max(np.abs(qd - ref.qd[-1])) <= 1e-12
    assert st.W_p[2] == pytest.approx(ref.height[-1], rel=0, abs=1e-15)
    with pytest.raises(ParameterError, match="^tau: expected shape"):
        plant.advance(np.zeros(3), 1e-4)
    with pytest.raises(ParameterError, match="not a whole number of its steps"):
        plant.advance(TAU, 1.5e-4)


def test_closed_loop_plant_takes_the_run_settings(proto):
    plant = proto.closed_loop_plant(Q0, QD0, dt=2e-4, friction=5.0, start="touching")
    s = dk.ContactSettings(dt=2e-4, friction=5.0, start="touching")
    assert plant.dt == 2e-4 and plant.rig.settings == s
    assert plant.settings() == {**dk.settings_dict(s), "b_motor": PROTOTYPE.b_motor,
                                "b_roll": PROTOTYPE.b_roll}
    assert plant.state().W_p[2] == PROTOTYPE.R
    with pytest.raises(ParameterError, match="^q0: expected shape"):
        proto.closed_loop_plant(Q0[:5], QD0)
    with pytest.raises(ParameterError, match="^qd0: expected shape"):
        proto.closed_loop_plant(Q0, QD0[:5])


def test_closed_loop_plant_failure_is_one_line(paper):
    q0 = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.3, -0.4, 1.0, 2.0])
    plant = paper.closed_loop_plant(q0, np.zeros(9))
    with pytest.raises(CrossvalError) as exc:
        plant.advance(np.full(4, 1e8), 0.01)
    match = ONE_LINE.fullmatch(str(exc.value))
    assert match and 0.0 < float(match.group(1)) < 0.01, str(exc.value)


# -- sampling, scaling, summing ----------------------------------------------------------------
def test_default_sample_count_and_the_shrunk_step(paper):
    """501 samples by default; 3 intervals of 0.01 s / 3 hold ceil(33.3) = 34 steps of
    0.01 / 102 s (not 1e-4): the rig runs at the shrunk step."""
    q0 = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.3, -0.4, 1.0, 2.0])
    assert len(paper.simulate((q0, np.zeros(9)), 0.005).t) == 501
    tr = paper.simulate((q0, np.zeros(9)), 0.01, n_samples=4)
    assert tr.settings["dt"] == pytest.approx(0.01 / 102, rel=1e-12)
    assert tr.meta["steps"] == 102


def test_named_scenario_is_scaled_to_the_robot(proto):
    """The scenarios give x, y and their rates in shell radii: x = R x_R, xd = R xd_R
    (free_slow rolls at xd = pi/2 R/s)."""
    sc = SCENARIOS["free_slow"]
    assert sc.qd0[3] != 0
    tr = proto.simulate("free_slow", t_end=1e-3, n_samples=2)
    q0, qd0 = sc.q0.copy(), sc.qd0.copy()
    q0[3:5] *= PROTOTYPE.R
    qd0[3:5] *= PROTOTYPE.R
    assert np.max(np.abs(tr.q[0] - q0)) <= 1e-12 and np.max(np.abs(tr.qd[0] - qd0)) <= 1e-12
    assert tr.scenario == "free_slow"


def test_contact_force_sums_every_contact(tmp_path):
    """A shell with its collision sphere twice: two point pairs, each about as loaded as the one
    of the one-sphere shell at the same depth (the results are the step's solution, so not
    exactly), so the sum about doubles."""
    text = models.urdf_text(PAPER, "floating")
    collision = re.search(r"\s*<collision>.*?</collision>", text, flags=re.S).group(0)
    path = tmp_path / "two_spheres.urdf"
    path.write_text(text.replace(collision, collision + collision, 1))
    q0 = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    out = []
    for eng in (dk.DrakeEngine(PAPER), dk.DrakeEngine(PAPER, _files(floating_urdf=path))):
        rig = eng.contact_rig()
        eng._reset(rig, q0, np.zeros(9))
        results = rig.plant.get_contact_results_output_port().Eval(rig.plant_context)
        out.append((results.num_point_pair_contacts(), eng.contact_force(rig)[0]))
    (n1, f1), (n2, f2) = out
    assert (n1, n2) == (1, 2) and f1 > 0 and f2 == pytest.approx(2 * f1, rel=0.05)
