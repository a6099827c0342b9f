"""Outside libraries through the oracle: adam-robotics, iDynTree and DART (conformance/).

Each adapter is written against its library's public API only; these tests run the oracle's
matrix checks on it, measure which velocity map makes the library's M equal the hand-derived
Lagrangian (the representation its docstring states), and plant the two conversion mistakes a
user makes to see the oracle name them. Marked ``conformance`` (left out of the default run;
``pip install -e ".[conformance]"`` then ``pytest -m conformance``): a library that does not
import is a failure here, never a skip.
"""

from __future__ import annotations

import numpy as np
import pytest

from conformance import maps
from crossval import lagrangian as L
from crossval.foundations.params import PAPER
from crossval.oracle import check

pytestmark = pytest.mark.conformance

MATRIX_CHECKS = ("mass_matrix", "bias", "gravity", "energy", "constraint")
# Measured (2-core AMD EPYC, numpy 2, quick configurations): the worst errors over the five checks
# are 1.3e-15 (adam, inertial), 1.9e-15 (iDynTree), 1.1e-15 (DART); 1e-13 leaves a margin for
# other BLAS builds and is 1000 times below the oracle's 1e-10.
BOUND = 1e-13


def _adam(representation="mixed", **kw):
    from conformance.adam_ import AdamImplementation
    return AdamImplementation(representation, **kw)


def _idyntree(representation="mixed", **kw):
    from conformance.idyntree_ import IDynTreeImplementation
    return IDynTreeImplementation(representation, **kw)


def _dart(representation="mixed", **kw):
    from conformance.dart_ import DartImplementation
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
    report = check(impl, quick=True, known=False, scenarios=[])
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
    report = check(impl, quick=True, known=False, scenarios=[])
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
    report = check(impl, quick=True, known=False, scenarios=[])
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
    report = check(impl, quick=True, known=False, scenarios=[])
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
