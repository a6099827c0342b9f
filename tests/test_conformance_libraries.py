"""Outside libraries through the oracle: adam-robotics, iDynTree, DART, jaxsim and MuJoCo Warp
(crossval/conformance/).

Each adapter is written against its library's public API only; these tests run the oracle's
matrix checks on it, measure which velocity map makes the library's M equal the hand-derived
Lagrangian (the representation its docstring states), and plant the two conversion mistakes a
user makes to see the oracle name them. Marked ``conformance`` (left out of the default run;
``pip install -e ".[conformance]"`` then ``pytest -m "conformance and not conformance_heavy"``);
jaxsim's and MuJoCo Warp's, beyond CI's install budget, also ``conformance_heavy``
(``pip install -e ".[conformance-heavy]"``, ``pytest -m conformance_heavy``): a library that does
not import is a failure here, never a skip.
"""

from __future__ import annotations

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.conformance import maps
from crossval.foundations.params import PAPER
from crossval.oracle import check

pytestmark = pytest.mark.conformance

MATRIX_CHECKS = ("mass_matrix", "bias", "gravity", "energy", "constraint")
# Measured (2-core AMD EPYC, numpy 2, quick configurations): the worst errors over the five checks
# are 1.3e-15 (adam, inertial), 1.9e-15 (iDynTree), 1.1e-15 (DART); 1e-13 leaves a margin for
# other BLAS builds and is 1000 times below the oracle's 1e-10.
BOUND = 1e-13


def _adam(representation="mixed", **kw):
    from crossval.conformance.adam_ import AdamImplementation
    return AdamImplementation(representation, **kw)


def _idyntree(representation="mixed", **kw):
    from crossval.conformance.idyntree_ import IDynTreeImplementation
    return IDynTreeImplementation(representation, **kw)


def _dart(representation="mixed", **kw):
    from crossval.conformance.dart_ import DartImplementation
    assert representation == "mixed"
    return DartImplementation(**kw)


LIBRARIES = {"adam": _adam, "idyntree": _idyntree, "dart": _dart}
CASES = [("adam", r) for r in ("mixed", "body", "inertial")] + \
        [("idyntree", r) for r in ("mixed", "body", "inertial")] + [("dart", "mixed")]


def _configs(n=4, seed=7):
    """Seeded configurations away from gimbal lock, with rates (rad, R units)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = rng.uniform(-np.pi, np.pi, 9)
        q[1] = rng.uniform(0.3, np.pi - 0.3)
        out.append((q, rng.normal(size=9)))
    return out


def _diagnoses(chk) -> list[tuple]:
    return [(d["name"], {k: d[k] for k in ("representation", "library", "mapped_as") if k in d})
            for d in chk.details.get("diagnoses", [])]


@pytest.mark.parametrize("lib,representation", CASES)
def test_the_library_passes_the_oracles_matrix_checks(lib, representation):
    impl = LIBRARIES[lib](representation)
    report = check(impl, quick=True, known=False, scenarios=[], derivatives=False)
    status = {c.name: c.status for c in report.checks}
    # every check of the matrix family really ran and passed (no skip)
    assert status == dict.fromkeys(MATRIX_CHECKS, "pass"), report
    for name in MATRIX_CHECKS:
        assert report[name].value <= BOUND, (name, report[name].message)


@pytest.mark.parametrize("lib,representation", CASES)
def test_the_measured_representation_is_the_only_map_that_gives_the_reference_M(
        lib, representation):
    """The library's own floating-base M_lib mapped with each representation's T against the
    hand-derived Lagrangian's M: the representation the adapter (and its docstring) states is
    the one at machine precision; every other map misses by more than 10 %."""
    impl = LIBRARIES[lib](representation)
    for q, _ in _configs():
        M_lib = impl.library_terms(maps.base_pose(q, PAPER.R), q[5:], None)[0]
        M_ref = L.mass_matrix(q)
        err = {}
        for rep in maps.REPRESENTATIONS:
            T = maps.velocity_map(rep, q, PAPER.R)
            err[rep] = np.max(np.abs(T.T @ M_lib @ T - M_ref)) / np.max(np.abs(M_ref))
        assert err.pop(representation) < BOUND, err
        assert min(err.values()) > 0.1, err  # measured >= 0.168


@pytest.mark.parametrize("lib", LIBRARIES)
def test_model_facts(lib):
    """Total mass M + 4 m = 2 (paper preset) and ten velocities [base 6, pendulums 4]."""
    impl = LIBRARIES[lib]()
    assert impl.total_mass() == pytest.approx(PAPER.M + 4 * PAPER.m, rel=1e-15)
    q, _ = _configs(1)[0]
    M_lib = impl.library_terms(maps.base_pose(q, PAPER.R), q[5:], None)[0]
    assert M_lib.shape == (10, 10)
    # the base's translational block: the total mass times the identity
    assert np.allclose(M_lib[:3, :3], 2.0 * np.eye(3), rtol=0, atol=1e-14)


def test_dart_free_joint_velocity_is_world_angular_then_world_linear():
    """DART's FreeJoint velocities, set, come back as the shell's world-frame angular and linear
    velocity (getAngularVelocity, getLinearVelocity): [W_omega, W_v]."""
    impl = _dart()
    q, qd = _configs(1)[0]
    nu = maps.velocity_map("mixed", q, PAPER.R) @ qd  # [W_v, W_omega, alpha_d]
    impl.library_terms(maps.base_pose(q, PAPER.R), q[5:], nu)
    shell = impl.skel.getBodyNode("shell")
    assert np.allclose(shell.getLinearVelocity(), [qd[3], qd[4], 0.0], rtol=0, atol=1e-14)
    assert np.allclose(shell.getAngularVelocity(), nu[3:6], rtol=0, atol=1e-14)
    assert impl.root_joint_type() == "FreeJoint"


def test_idyntree_floating_base_is_the_shell():
    assert _idyntree().base_link() == "shell"


def test_the_adapters_bias_is_the_lagrangian_bias_at_random_states():
    """Beyond the oracle's configurations: each library's V + G against the Lagrangian's at
    seeded states with rates."""
    for lib, representation in CASES:
        impl = LIBRARIES[lib](representation)
        for q, qd in _configs(seed=11):
            b_ref = L.coriolis(q, qd) + L.gravity(q)
            err = np.max(np.abs(impl.bias(q, qd) - b_ref)) / np.max(np.abs(b_ref))
            assert err < BOUND, (lib, representation, err)


# -- the conversion mistakes real users make, named by the oracle --------------------------------
def test_adam_body_fixed_M_mapped_as_mixed_is_named():
    """adam in BODY_FIXED_REPRESENTATION mapped with the mixed T (as if it were adam's default):
    M off by 0.54 (measured), diagnosed "velocity_representation", library body, mapped as
    mixed."""
    impl = _adam("body", mapped_as="mixed")
    report = check(impl, quick=True, known=False, scenarios=[], derivatives=False)
    chk = report["mass_matrix"]
    assert chk.status == "fail" and chk.value > 0.1
    assert ("velocity_representation", {"library": "body", "mapped_as": "mixed"}) \
        in _diagnoses(chk)


def test_adam_bias_without_the_tdot_term_is_named():
    """adam (mixed) with the bias mapped as T^T h, without T^T M Tdot qd: M and G right, the
    bias off by 0.2 (measured), diagnosed "velocity_map_derivative". The mixed map's term equals
    the free joint's ([W_v, B_omega], MuJoCo's; the oracle names that one):
    T_mixed^T M_mixed Tdot_mixed qd = T^T M (D^-1 Ddot T + Tdot) qd with
    D^-1 Ddot T qd = [B_omega]x B_omega = 0, so either representation is a right name."""
    impl = _adam("mixed", tdot=False)
    report = check(impl, quick=True, known=False, scenarios=[], derivatives=False)
    assert report["mass_matrix"].passed and report["gravity"].passed
    chk = report["bias"]
    assert chk.status == "fail" and chk.value > 0.1
    names = _diagnoses(chk)
    assert names and names[0][0] == "velocity_map_derivative", names
    assert names[0][1]["representation"] in ("mixed", "free_joint"), names


def test_idyntree_body_fixed_bias_without_the_tdot_term_is_named():
    """iDynTree in BODY_FIXED_REPRESENTATION without the Tdot term: the bias off by 1.6
    (measured), diagnosed "velocity_map_derivative" for the body-fixed representation."""
    impl = _idyntree("body", tdot=False)
    report = check(impl, quick=True, known=False, scenarios=[], derivatives=False)
    assert report["mass_matrix"].passed
    chk = report["bias"]
    assert chk.status == "fail" and chk.value > 0.1
    assert ("velocity_map_derivative", {"representation": "body"}) in _diagnoses(chk)


def test_dart_world_angular_velocity_mapped_with_the_body_euler_map_is_named():
    """DART's FreeJoint ([W_omega, W_v]) mapped with the free-joint T of MuJoCo's [W_v, B_omega]
    (E_B for the angular block): M off by 0.53 (measured), diagnosed "velocity_representation",
    library mixed, mapped as free_joint."""
    impl = _dart(mapped_as="free_joint")
    chk = check(impl, quick=True, known=False, scenarios=[])["mass_matrix"]
    assert chk.status == "fail" and chk.value > 0.1
    assert ("velocity_representation", {"library": "mixed", "mapped_as": "free_joint"}) \
        in _diagnoses(chk)


def test_the_maps_derivative_is_the_finite_difference_of_the_map():
    """conformance.maps.velocity_map_dot against a central difference of velocity_map along qd
    (h = 1e-6: truncation ~1e-12, rounding ~1e-10)."""
    h = 1e-6
    for q, qd in _configs(seed=3):
        for rep in maps.REPRESENTATIONS:
            fd = (maps.velocity_map(rep, q + h * qd, PAPER.R)
                  - maps.velocity_map(rep, q - h * qd, PAPER.R)) / (2 * h)
            assert np.max(np.abs(fd - maps.velocity_map_dot(rep, q, qd, PAPER.R))) < 1e-8, rep



# -- DART's own time stepping (LCP contact on a ground box) --------------------------------------
def test_dart_trajectories_grade_contact_over_the_quick_horizon():
    """The six scenarios over the quick horizon (0.5 s, paper_free to its lift-off at 0.42 s):
    every one within the contact tier (1e-3) for the whole horizon, none within tight_contact
    (1e-5) past 0.03 s: DART's first-order stepping at dt 1e-4 (measured worst 8.0e-4,
    paper_free's a4; the others 2.5e-4 to 3.8e-4)."""
    report = check(_dart(), quick=True, known=False, tier="contact")
    traj = [c for c in report.checks if c.name.startswith("trajectory:")]
    assert len(traj) == 6 and all(c.status == "pass" for c in traj), report
    for c in traj:
        tiers = c.details["profile"]["tiers"]
        assert tiers["contact"]["whole_horizon"], c.message
        assert not tiers["tight_contact"]["whole_horizon"], c.message
        assert tiers["tight_contact"]["held_until_s"] <= 0.03, c.message
    assert max(c.value for c in traj) < 1e-3


def test_dart_time_step_error_is_first_order():
    """double_half at the exact tier fails, and the oracle's time-step attribution (dt, dt/2,
    dt/4) finds DART's semi-implicit Euler: order 1 (fitted 1.00), the error halving with dt
    (2.9e-4, 1.4e-4, 7.2e-5 measured at 0.5 s)."""
    chk = check(_dart(), quick=True, known=False, scenarios=["double_half"])[
        "trajectory:double_half"]
    assert chk.status == "fail"
    step = chk.details["time_step"]
    assert step["dt_s"] == [1e-4, 5e-5, 2.5e-5]
    assert 0.95 < step["order"] < 1.05, step
    e = step["error"]
    assert e[0] / e[1] == pytest.approx(2.0, rel=0.05) and e[1] / e[2] == pytest.approx(2.0, rel=0.05)
    assert chk.diagnosis.startswith("time step: order 1 in dt")


def test_dart_double_half_over_five_seconds():
    """double_half over its 5 s: within contact until 1.44 s (measured), qualitative for the
    whole horizon, worst 0.0145 (a1 at 5 s)."""
    chk = check(_dart(), known=False, scenarios=["double_half"], tier="contact")[
        "trajectory:double_half"]
    tiers = chk.details["profile"]["tiers"]
    assert chk.status == "fail" and chk.value == pytest.approx(0.0145, rel=0.02), chk.message
    assert tiers["contact"]["held_until_s"] == pytest.approx(1.44, abs=0.02), chk.message
    assert tiers["qualitative"]["whole_horizon"], chk.message


# -- jaxsim (JAX): its three representations, its energy, its point-cloud sphere ------------------
def _jaxsim(representation="mixed", **kw):
    from crossval.conformance.jaxsim_ import JaxsimImplementation
    return JaxsimImplementation(representation, **kw)


JAXSIM_TERMS = ("mass_matrix", "bias", "gravity", "constraint")


@pytest.mark.conformance_heavy
@pytest.mark.parametrize("representation", ["mixed", "body", "inertial"])
def test_jaxsim_passes_the_matrix_checks_and_its_representation_is_the_measured_one(
        representation):
    """M, bias, G and the constraint within BOUND (measured worst 5.6e-15, inertial's G); the
    library's M_lib mapped with its own representation's T is the reference's M, every other
    map misses by more than 10 % (measured >= 0.22)."""
    impl = _jaxsim(representation)
    report = check(impl, quick=True, known=False, scenarios=[], derivatives=False)
    for name in JAXSIM_TERMS:
        assert report[name].status == "pass" and report[name].value <= BOUND, report[name].message
    for q, _ in _configs(2):
        M_lib = impl.library_terms(maps.base_pose(q, PAPER.R), q[5:], None)[0]
        M_ref = L.mass_matrix(q)
        err = {rep: np.max(np.abs(maps.velocity_map(rep, q, PAPER.R).T @ M_lib
                                  @ maps.velocity_map(rep, q, PAPER.R) - M_ref))
               / np.max(np.abs(M_ref)) for rep in maps.REPRESENTATIONS}
        assert err.pop(representation) < BOUND, err
        assert min(err.values()) > 0.1, err


@pytest.mark.conformance_heavy
def test_jaxsim_model_facts():
    """The SDF written from the URDF gives jaxsim the shell as floating base, total mass
    M + 4 m = 2 and the four pendulum joints."""
    impl = _jaxsim()
    assert impl.base_link() == "shell"
    assert impl.total_mass() == pytest.approx(PAPER.M + 4 * PAPER.m, rel=1e-15)
    assert list(impl.model.joint_names()) == [f"pendulum_{i}" for i in range(1, 5)]


@pytest.mark.conformance_heavy
def test_jaxsim_potential_energy_has_the_wrong_sign():
    """jaxsim 0.9.0's ``potential_energy`` is m W_z_CoM times ``model.gravity``, which the model
    stores as -g: U = -m g z_CoM. The oracle's energy check fails with the gravity-sign
    diagnosis; jaxsim's kinetic part is the reference's 1/2 qd^T M qd and its potential is the
    reference's negated (differences between two configurations, so the zero of U drops out)."""
    impl = _jaxsim()
    chk = check(impl, quick=True, known=False, scenarios=[])["energy"]
    assert chk.status == "fail" and chk.value > 0.01, chk.message
    assert chk.diagnosis.startswith("gravity sign"), chk.diagnosis
    (q1, qd1), (q2, _) = _configs(2, seed=5)
    R = PAPER.R

    def E(q, qd):
        return impl.library_energy(maps.base_pose(q, R), q[5:],
                                   maps.velocity_map("mixed", q, R) @ qd)

    kinetic = E(q1, qd1) - E(q1, np.zeros(9))
    assert kinetic == pytest.approx(0.5 * qd1 @ L.mass_matrix(q1) @ qd1, rel=1e-13)
    dU_ref = L.energy(q2, np.zeros(9)) - L.energy(q1, np.zeros(9))
    dU_lib = E(q2, np.zeros(9)) - E(q1, np.zeros(9))
    assert abs(dU_ref) > 0.1
    assert dU_lib == pytest.approx(-dU_ref, rel=1e-12)


@pytest.mark.conformance_heavy
def test_jaxsim_rolls_on_a_point_cloud():
    """jaxsim's soft contact over double_half's quick horizon (0.5 s): within the qualitative tier
    only (measured worst 0.079 at 50 points, jaxsim's default; 0.037 at 400 points): the sphere
    is JAXSIM_COLLISION_SPHERE_POINTS points on its surface and rolls as a polyhedron. The
    oracle's time-step study finds an error that does not shrink with dt (order 0)."""
    chk = check(_jaxsim(), quick=True, known=False, scenarios=["double_half"], tier="contact")[
        "trajectory:double_half"]
    assert chk.status == "fail" and 0.01 < chk.value < 0.1, chk.message
    assert chk.details["profile"]["tiers"]["qualitative"]["whole_horizon"], chk.message
    step = chk.details["time_step"]
    assert abs(step["order"]) < 0.2, step


# -- MuJoCo Warp (Warp, CPU device): float32 ------------------------------------------------------
def _mujoco_warp(**kw):
    from crossval.conformance.mujoco_warp_ import MujocoWarpImplementation
    return MujocoWarpImplementation(**kw)


@pytest.mark.conformance_heavy
def test_mujoco_warp_agrees_to_float32_rounding():
    """MuJoCo Warp computes in float32: M, bias, G, energy and the constraint agree with the
    reference to a few float32 epsilons (measured worst 4.1e-7, the bias; eps32 = 1.2e-7) and
    never to float64's (each above 1e-9): every matrix check fails the oracle's 1e-10 on
    rounding alone."""
    report = check(_mujoco_warp(), quick=True, known=False, scenarios=[])
    eps32 = float(np.finfo(np.float32).eps)
    for name in MATRIX_CHECKS:
        c = report[name]
        assert c.status == "fail" and 1e-9 < c.value < 10 * eps32, (name, c.message)


@pytest.mark.conformance_heavy
def test_mujoco_warp_free_joint_is_world_linear_then_body_angular():
    """The MJCF's free joint through MuJoCo Warp: [W_v, B_omega] (conformance.maps
    "free_joint"), to float32 rounding; the mixed map misses by more than 10 %."""
    impl = _mujoco_warp()
    q, _ = _configs(1)[0]
    M_lib = impl.library_terms(maps.base_pose(q, PAPER.R), q[5:], None)[0]
    M_ref = L.mass_matrix(q)
    err = {rep: np.max(np.abs(maps.velocity_map(rep, q, PAPER.R).T @ M_lib
                              @ maps.velocity_map(rep, q, PAPER.R) - M_ref))
           / np.max(np.abs(M_ref)) for rep in maps.REPRESENTATIONS}
    assert err.pop("free_joint") < 1e-6, err
    assert min(err.values()) > 0.1, err
    assert impl.total_mass() == pytest.approx(2.0, rel=1e-12)


@pytest.mark.conformance_heavy
def test_jaxsim_closed_loop_line_over_its_quick_horizon():
    """crossval's line controller on jaxsim's plant for 0.2 s (``crossval conformance``'s quick
    closed loop), the log graded against the exact reference: the path, encoders and tracker
    within the qualitative tier (measured: path 7.4e-5, encoder 1.2e-4, tracker 1.1e-3: the
    centre's height at 0.02 s), the accelerometer not (9.7 at 0.02 s, its y component)."""
    import tempfile
    from pathlib import Path

    from crossval.closedloop.scenarios import run_scenario
    from crossval.families.closed_loop.oracle import closed_loop_file_checks, write_closed_loop_log

    run = run_scenario("line", _jaxsim(), PAPER, t_end=0.2)
    with tempfile.TemporaryDirectory() as tmp:
        path = write_closed_loop_log(run, Path(tmp) / "line.csv")
        _, checks = closed_loop_file_checks(path, "line", tier="qualitative", t_end=0.2)
    c = {k.name.split(":", 1)[1]: k for k in checks}
    assert c["completed"].passed
    assert c["path"].passed and c["path"].value < 1e-3, c["path"].message
    assert c["encoder"].passed and c["encoder"].value < 1e-3, c["encoder"].message
    assert 1e-4 < c["tracker"].value < 1e-2, c["tracker"].message
    assert c["accel"].status == "fail" and c["accel"].value > 1.0, c["accel"].message


@pytest.mark.conformance_heavy
def test_jaxsim_contact_stiffness_is_clipped():
    """estimate_good_contact_parameters at a maximum penetration of 1e-4 R asks for
    K = m g / delta^(1 + p) = 2 * 9.81 / 1e-6 = 1.96e7 (p = 0.5) and returns jaxsim's
    MAX_STIFFNESS 1e6 instead, without a word: the steady penetration is
    (m g / K)^(1 / (1 + p)) = 7.3e-4 R, not 1e-4; the damping is critical, 2 sqrt(K m)."""
    from crossval.conformance import jaxsim_

    impl = _jaxsim()
    params = jaxsim_._model(impl.path, PAPER.g, impl.sphere_points, jaxsim_.DT).contact_params
    m_g = (PAPER.M + 4 * PAPER.m) * PAPER.g
    assert m_g / jaxsim_.MAX_PENETRATION ** 1.5 == pytest.approx(1.962e7, rel=1e-3)
    assert float(params.K) == 1e6
    assert (m_g / float(params.K)) ** (1 / 1.5) == pytest.approx(7.27e-4, rel=1e-3)
    assert float(params.D) == pytest.approx(2 * np.sqrt(1e6 * 2.0), rel=1e-12)
    assert float(params.mu) == jaxsim_.FRICTION


@pytest.mark.conformance_heavy
def test_jaxsim_sliding_rolls_late():
    """The known answer ``sliding`` on jaxsim's locked model (js.model.reduce): the bowling ball
    thrown at v0 should roll at t* = 0.020 s with v* = v0 / (1 + k); jaxsim's soft friction on
    the point cloud gets t* 0.030 s, v* 3.44 against 3.68 (measured; error 0.52, no tier)."""
    from crossval.oracle import run_check

    chk = run_check(_jaxsim(), "known:sliding", False, tier="qualitative")
    m = chk.details["measured"]
    assert chk.status == "fail", chk.message
    assert m["t_roll"] == pytest.approx(0.0304, rel=0.05), m
    assert chk.details["expected"]["t_roll"] == pytest.approx(0.02, rel=1e-9)


@pytest.mark.conformance_heavy
def test_mujoco_warp_trajectory_starts_on_the_reference():
    """mujoco_warp.step with the MJCF's contact over double_half's first 0.05 s (500 steps: the
    quick horizon's 5000 take minutes on the CPU device) against the oracle's reference: within
    the contact tier, growing from 1.9e-6 at 0.01 s to 1.1e-5 at 0.05 s (measured)."""
    from crossval.grading import reference as ref

    traj, _ = ref.scenario_reference("double_half", True, PAPER)
    out = _mujoco_warp().simulate("double_half", traj.t[:6])
    err = np.max(np.abs(out[:, :9] - traj.q[:6]), axis=1)
    assert err[0] < 1e-6 and 1e-7 < err[-1] < 1e-4, err
    assert np.all(np.diff(err[1:]) > 0), err


@pytest.mark.conformance_heavy
def test_mujoco_warp_loses_the_contact_below_float32_resolution():
    """Why MuJoCo Warp's trajectories sit at 1e-4 where MuJoCo's own C code on the same MJCF
    reaches 2.6e-8 (double_half, quick): the MJCF's stiff contact (solref 5e-4, solimp 0.999)
    rests the shell at a penetration of 2.2e-9 R (MuJoCo C, after 200 steps of double_half),
    below float32's spacing at the centre's height 1 (2^-24 = 6e-8): in float32 the height is
    exactly R, and MuJoCo Warp's forward pass at that state finds no contact (no constraint
    force) while MuJoCo finds one."""
    import mujoco
    import mujoco_warp as mjw
    import warp as wp

    from crossval.foundations.scenarios import get_scenario

    impl = _mujoco_warp()
    sc = get_scenario("double_half")
    q0, qd0 = np.array(sc.q0, dtype=float), np.array(sc.qd0, dtype=float)
    impl._set_host(maps.base_pose(q0, PAPER.R), q0[5:],
                   maps.velocity_map("free_joint", q0, PAPER.R) @ qd0)
    impl.mjd.ctrl[:] = sc.tau
    for _ in range(200):
        mujoco.mj_step(impl.mjm, impl.mjd)
    c = mujoco.MjData(impl.mjm)
    c.qpos[:], c.qvel[:], c.ctrl[:] = impl.mjd.qpos, impl.mjd.qvel, impl.mjd.ctrl
    mujoco.mj_forward(impl.mjm, c)
    assert c.ncon == 1 and -1e-8 < c.contact.dist[0] < 0, c.contact.dist[:c.ncon]
    assert np.float32(c.qpos[2]) == np.float32(1.0)
    with wp.ScopedDevice("cpu"):
        d = mjw.put_data(impl.mjm, c)
        mjw.forward(impl.m, d)
        assert int(d.nacon.numpy()[0]) == 0
        assert not np.any(d.qfrc_constraint.numpy()[0])
    assert np.max(np.abs(c.qfrc_constraint)) > 1.0
