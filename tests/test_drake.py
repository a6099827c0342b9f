"""The Drake adapter: M, V + G, G and facts against the Lagrangian and the parameters, every
physics-changing setting its docstring lists checked on the built plant, a short contact run,
and bad model files as one-line ModelErrors."""

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("pydrake")

from pydrake.geometry import Role
from pydrake.multibody.plant import ContactModel, DiscreteContactApproximation

from crossval import lagrangian, models
from crossval.checks.matrices import check_matrices
from crossval.checks.pipeline import engine_checks, reference_trajectory
from crossval.checks.tolerances import bound
from crossval.engines import base
from crossval.engines import drake_ as dk
from crossval.errors import ModelError, ParameterError
from crossval.foundations.params import PAPER, PRESETS
from crossval.foundations.sampling import random_configurations
from crossval.foundations.scenarios import SCENARIOS
from tests.conftest import SEED, engine_for


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_matrices_against_lagrangian(preset):
    """M, V + G and G at 200 seeded configurations: <= 1e-12 relative."""
    results = check_matrices(engine_for("drake", preset), PRESETS[preset], n=200, seed=SEED)
    assert [r.quantity for r in results] == ["mass_matrix", "bias", "gravity"]
    for r in results:
        assert r.passed and r.bound <= 1e-12, r.message


def test_facts_match_parameters(rng):
    eng = engine_for("drake")
    for alpha in [np.zeros(4)] + [rng.uniform(-np.pi, np.pi, 4) for _ in range(5)]:
        diff = eng.facts(alpha).max_abs_difference(base.expected_facts(PAPER, alpha))
        assert max(diff.values()) <= bound("model_parity"), diff


def test_energy_matches_lagrangian_up_to_the_zero_of_potential(rng):
    """Drake's zero of potential energy is z = 0, the Lagrangian's the centre's plane z = R."""
    eng = engine_for("drake")
    offset = PAPER.total_mass * PAPER.g * PAPER.R
    for q, qd in random_configurations(20, SEED):
        diff = eng.energy(q, qd) - lagrangian.energy(q, qd) - offset
        assert abs(diff) <= 1e-12 * (abs(offset) + abs(lagrangian.energy(q, qd))), diff


def test_every_setting_in_the_docstring():
    """Each physics-changing constant is named in the module docstring and in settings()."""
    names = ("DEFAULT_DT", "DISCRETE_CONTACT_APPROXIMATION", "CONTACT_MODEL", "POINT_STIFFNESS",
             "HUNT_CROSSLEY_DISSIPATION", "RELAXATION_TIME", "FRICTION", "STICTION_TOLERANCE",
             "PENETRATION_ALLOWANCE", "START_HEIGHT", "use_sampled_output_ports",
             "sap_near_rigid_threshold", "b_motor", "b_roll", "HalfSpace", "kReplace")
    for name in names:
        assert name in dk.__doc__, name
    s = engine_for("drake").settings()
    assert s["dt"] == dk.DEFAULT_DT and s["approximation"] == dk.DISCRETE_CONTACT_APPROXIMATION
    assert s["point_stiffness"] == dk.POINT_STIFFNESS and s["friction"] == models.CONTACT_FRICTION
    assert s["stiction_tolerance"] == dk.STICTION_TOLERANCE and s["start"] == dk.START_HEIGHT


def _material(inspector, gid, name):
    return inspector.GetProximityProperties(gid).GetProperty("material", name)


def test_settings_on_the_built_plant():
    eng = engine_for("drake")
    rig = eng.contact_rig()
    plant, inspector = rig.plant, rig.scene_graph.model_inspector()
    assert plant.time_step() == dk.DEFAULT_DT
    assert plant.get_discrete_contact_approximation() == DiscreteContactApproximation.kTamsi
    assert plant.get_contact_model() == ContactModel.kPoint
    assert plant.has_sampled_output_ports() == dk.USE_SAMPLED_OUTPUT_PORTS
    assert plant.get_sap_near_rigid_threshold() == dk.SAP_NEAR_RIGID_THRESHOLD
    assert np.array_equal(plant.gravity_field().gravity_vector(), [0.0, 0.0, -PAPER.g])
    config = dk.plant_config(rig.settings)  # no getter for these two in pydrake 1.51
    assert config.stiction_tolerance == dk.STICTION_TOLERANCE
    assert config.penetration_allowance == dk.PENETRATION_ALLOWANCE
    geometries = inspector.GetGeometries(inspector.world_frame_id(), Role.kProximity)
    shell = plant.GetCollisionGeometriesForBody(rig.shell)
    assert [inspector.GetName(g) for g in geometries] == [dk.GROUND] and len(shell) == 1
    for gid in geometries + shell:
        friction = _material(inspector, gid, "coulomb_friction")
        assert friction.static_friction() == friction.dynamic_friction() == models.CONTACT_FRICTION
        assert _material(inspector, gid, "point_contact_stiffness") == dk.POINT_STIFFNESS
        d = _material(inspector, gid, "hunt_crossley_dissipation")
        assert d == dk.HUNT_CROSSLEY_DISSIPATION
        assert _material(inspector, gid, "relaxation_time") == dk.RELAXATION_TIME
    assert plant.num_actuators() == 4
    for j in rig.joints:
        assert j.default_damping() == PAPER.b_motor
    for i in plant.GetJointActuatorIndices():
        act = plant.get_joint_actuator(i)
        assert act.effort_limit() == math.inf and act.default_rotor_inertia() == 0.0
        assert act.default_gear_ratio() == 1.0
    assert not rig.plant.get_applied_generalized_force_input_port().HasValue(rig.plant_context)


def test_damping_reaches_the_plant():
    damped = PAPER.replace(b_motor=0.05, b_roll=0.3)
    rig = dk.DrakeEngine(damped).contact_rig()
    assert all(j.default_damping() == 0.05 for j in rig.joints)
    dampers = [s for s in rig.diagram.GetSystems() if isinstance(s, dk.RollDamper)]
    assert len(dampers) == 1 and dampers[0].b_roll == 0.3
    undamped = engine_for("drake").contact_rig().diagram.GetSystems()
    assert not any(isinstance(s, dk.RollDamper) for s in undamped)
    # a with_params copy of a cached engine gets its own damped rig; the original stays undamped
    copy_rig = engine_for("drake").with_params(damped).contact_rig()
    assert any(isinstance(s, dk.RollDamper) for s in copy_rig.diagram.GetSystems())
    again = engine_for("drake").contact_rig().diagram.GetSystems()
    assert not any(isinstance(s, dk.RollDamper) for s in again)


def test_short_contact_run_passes_the_checks():
    """0.5 s of double_half at the default settings passes every trajectory check."""
    sc = dataclasses.replace(SCENARIOS["double_half"], t_end=0.5)
    ref = reference_trajectory(sc, n_samples=51)
    eng = engine_for("drake")
    tr = eng.simulate(sc, n_samples=51)
    results = engine_checks(eng, tr, ref, PAPER)
    assert {r.quantity for r in results} == {"contact_path", "orientation", "slip", "penetration",
                                             "energy_drift", "lift_off_time"}
    assert all(r.passed for r in results), [r.message for r in results if not r.passed]
    assert tr.source == "drake" and tr.meta["steps"] == 5000 and tr.meta["drake_log"] == []
    assert tr.settings["dt"] == dk.DEFAULT_DT and np.all(tr.normal_force > 0)


def test_callable_torque_equals_constant_torque():
    sc = dataclasses.replace(SCENARIOS["double_half"], t_end=0.05)
    eng = engine_for("drake")
    a = eng.simulate(sc, n_samples=6)
    b = eng.simulate(sc, n_samples=6, tau=lambda t, q, qd: sc.tau)
    assert np.array_equal(a.q, b.q)
    assert np.max(np.abs(a.work - b.work)) <= 1e-12


def test_nothing_is_printed(capfd):
    eng = dk.DrakeEngine()
    eng.simulate(dataclasses.replace(SCENARIOS["free_slow"], t_end=0.01), n_samples=2)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert any("world" in line for line in eng.load_log)  # captured, not lost


def test_unknown_override_is_one_line():
    with pytest.raises(ParameterError, match="^friction_typo: not a Drake contact setting"):
        engine_for("drake").simulate("free_slow", t_end=0.01, friction_typo=1.0)
    with pytest.raises(ParameterError, match="approximation: 'euler' is not one of"):
        engine_for("drake").simulate("free_slow", t_end=0.01, approximation="euler")


def _files(**replace) -> base.ModelFiles:
    return dataclasses.replace(base.ModelFiles.committed(PAPER), **replace)


@pytest.mark.parametrize("kwarg", ["paper_urdf", "floating_urdf"])
def test_bad_model_file_is_one_line(kwarg, tmp_path):
    missing = tmp_path / "nope.urdf"
    with pytest.raises(ModelError, match="not found") as exc:
        dk.DrakeEngine(PAPER, _files(**{kwarg: missing}))
    assert "\n" not in str(exc.value) and str(missing) in str(exc.value)
    negative = tmp_path / "neg.urdf"
    coords = "paper_coords" if kwarg == "paper_urdf" else "floating"
    negative.write_text(models.urdf_text(PAPER, coords).replace('ixx="0.4"', 'ixx="-0.4"', 1))
    with pytest.raises(ModelError, match="positive semi-definite") as exc:
        dk.DrakeEngine(PAPER, _files(**{kwarg: negative}))
    assert "\n" not in str(exc.value)


def test_drake_rejection_is_wrapped(tmp_path):
    """A lint-clean URDF Drake refuses (unknown joint type) -> ModelError naming drake."""
    path = tmp_path / "odd.urdf"
    path.write_text(models.urdf_text(PAPER).replace('type="revolute"', 'type="frobnicate"', 1))
    with pytest.raises(ModelError, match="drake could not load the model") as exc:
        dk.DrakeEngine(PAPER, _files(floating_urdf=path))
    assert "\n" not in str(exc.value) and str(path) in str(exc.value)
