"""examples/drake_oracle.py, the worked example of a user's Drake implementation, run for real.

The correct adapter passes every matrix check at the oracle's bounds; its compliant trajectories
are checked and graded; every planted Drake-typical mistake is named by the oracle's diagnosis;
the facts the example's mapping rests on (coordinate order, Drake's signs, the floating-base
state layout, the start height) are asserted here against Drake itself. The file route (CSV and
JSON written by the example, checked by ``crossval.oracle``'s file checks) runs over 0.5 s; the
whole 5-s horizon is behind ``slow``.

Cost measured on a 2-core Xeon @ 2.00 GHz shared with other jobs: the module in about 40-70 s
(most of it the six 0.5-s SAP contact runs of the quick check and the 0.5-s file-route run).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pydrake", reason="pydrake (pip drake) is not importable")

from crossval import lagrangian  # noqa: E402
from crossval.families.matrices.oracle import MATRIX_CHECKS  # noqa: E402
from crossval.foundations.conventions import quat_wxyz_to_matrix  # noqa: E402
from crossval.foundations.params import PAPER  # noqa: E402
from crossval.foundations.sampling import random_configurations  # noqa: E402
from crossval.foundations.scenarios import SCENARIOS, get_scenario  # noqa: E402
from crossval.oracle import check, check_matrices_file, check_trajectory_file  # noqa: E402

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
sys.path.insert(0, str(EXAMPLES))
import drake_oracle  # noqa: E402

TIERS = ("exact", "tight_contact", "contact", "qualitative")
#: each planted mistake: the diagnosis name, the check it must fail (first) and the ones it
#: cannot affect, which must still pass
MISTAKES = {
    "joint_order": ("permuted_coordinates", "mass_matrix", ()),
    "tau_g_as_G": ("gravity_sign", "gravity", ("mass_matrix", "energy", "constraint")),
    "no_gravity_in_bias": ("gravity_missing_from_bias", "bias",
                           ("mass_matrix", "gravity", "energy", "constraint")),
    "swap_pendulums_3_4": ("pendulums_permuted", "mass_matrix", ("constraint",)),
    "flip_x": ("axis_sign", "mass_matrix", ("gravity",)),
}


@pytest.fixture(scope="module")
def impl():
    return drake_oracle.DrakeImplementation(PAPER)


@pytest.fixture(scope="module")
def quick_report(impl):
    """The whole quick check of the correct adapter (matrices and the six 0.5-s trajectories),
    pass/fail at the ``contact`` tier."""
    return check(impl, quick=True, tier="contact")


# -- the facts the mapping rests on ---------------------------------------------------------
def test_drake_orders_the_paper_coordinate_urdf_its_own_way(impl):
    """Drake numbers [x, y, phi, theta, psi, a1..a4]; unmapped, its M is not the paper's."""
    assert impl.idx.tolist() == [2, 3, 4, 0, 1, 5, 6, 7, 8]
    q, _ = random_configurations(1, 7)[0]
    raw = drake_oracle.DrakeImplementation(PAPER, mistake="joint_order").mass_matrix(q)
    M = lagrangian.mass_matrix(q, PAPER)
    assert np.linalg.norm(impl.mass_matrix(q) - M) <= 1e-13 * np.linalg.norm(M)
    assert np.linalg.norm(raw - M) > 0.1 * np.linalg.norm(M)


def test_drake_bias_term_excludes_gravity_and_tau_g_is_minus_G(impl):
    """CalcBiasTerm is C v only (zero at rest); CalcGravityGeneralizedForces is -G."""
    for q, qd in random_configurations(4, 11):
        impl._set(q)  # qd = 0
        p, c = impl.plant, impl.context
        G = lagrangian.gravity(q, PAPER)
        assert np.max(np.abs(p.CalcBiasTerm(c))) <= 1e-14
        tau_g = p.CalcGravityGeneralizedForces(c)[impl.idx]
        assert np.max(np.abs(tau_g + G)) <= 1e-13 * (1 + np.max(np.abs(G)))
        b = lagrangian.coriolis(q, qd, PAPER) + G
        assert np.max(np.abs(impl.bias(q, qd) - b)) <= 1e-13 * (1 + np.max(np.abs(b)))


def test_floating_state_layout_is_quaternion_wxyz_and_world_frame_velocities(impl):
    """Drake's free-body q = [qw, qx, qy, qz, W_p, a], v = [W_omega, W_v, a_d], checked against
    Drake's own pose and spatial-velocity evaluation, and the paper state round-trips."""
    sc = get_scenario("paper_free")
    q0 = sc.q0 + np.array([0.3, -0.4, 0.7, 0.2, -0.1, 0.5, -0.6, 0.8, 1.1])
    qd0 = sc.qd0 + np.array([0.2, 0.3, -0.5, 0.0, 0.0, 0.4, 0.1, -0.2, 0.3])
    impl.set_initial_state(q0, qd0, sc.tau)
    r = impl.rig()
    plant = r["plant"]
    pc = plant.GetMyContextFromRoot(r["simulator"].get_context())
    q, v = plant.GetPositions(pc), plant.GetVelocities(pc)
    i, k = r["q_start"], r["v_start"]
    X = plant.EvalBodyPoseInWorld(pc, r["shell"])
    V = plant.EvalBodySpatialVelocityInWorld(pc, r["shell"])
    assert np.max(np.abs(quat_wxyz_to_matrix(q[i:i + 4]) - X.rotation().matrix())) <= 1e-15
    assert np.max(np.abs(q[i + 4:i + 7] - X.translation())) == 0.0
    assert np.max(np.abs(v[k:k + 3] - V.rotational())) == 0.0
    assert np.max(np.abs(v[k + 3:k + 6] - V.translational())) == 0.0
    qp, qdp, z = impl.read_state()
    assert np.max(np.abs(qp - q0)) <= 1e-14 and np.max(np.abs(qdp - qd0)) <= 1e-13
    assert z == pytest.approx(PAPER.R - impl.start_penetration(q0, qd0, sc.tau), abs=1e-15)


def test_start_height_holds_the_exact_models_initial_load():
    """delta0 = N(0) / k_eff with N(0) the reference's normal force at t = 0 (the export's
    normal_force column): the penetration then holds; starting at the weight's penetration it
    sinks by ~30 % within 0.01 s (measured 3.924e-6 -> 2.742e-6 R)."""
    from crossval.grading import reference as ref

    sc = get_scenario("double_half")
    N0 = float(ref.scenario_reference("double_half", quick=True)[0].normal_force[0])
    t = drake_oracle.oracle_grid(0.02)  # 0, 0.01, 0.02 s
    pens = {}
    for start in ("initial_load", "weight"):
        m = drake_oracle.DrakeImplementation(PAPER, start=start)
        delta0 = m.start_penetration(sc.q0, sc.qd0, sc.tau)
        pens[start] = (delta0, PAPER.R - m.simulate_state(sc.q0, sc.qd0, sc.tau, t)["z"])
    delta0, pen = pens["initial_load"]
    assert delta0 == pytest.approx(N0 / (drake_oracle.POINT_STIFFNESS / 2), rel=1e-12)
    assert np.max(np.abs(pen - delta0)) <= 1e-3 * delta0          # measured 4e-4
    w_delta0, w_pen = pens["weight"]
    assert w_delta0 == pytest.approx(PAPER.total_mass * PAPER.g / 5e6, rel=1e-12)
    assert w_delta0 - w_pen[1] >= 0.2 * w_delta0                  # measured 0.30


# -- the oracle on the correct adapter ------------------------------------------------------
def test_correct_adapter_passes_every_matrix_check(quick_report):
    for name in MATRIX_CHECKS:
        c = quick_report[name]
        assert c.status == "pass", c.message
        assert c.value <= c.tolerance  # measured <= 8.1e-16 against 1e-10


def test_compliant_trajectories_are_checked_and_graded(quick_report):
    """Every scenario's 0.5-s trajectory is compared, graded, and every tier's horizon is
    reported; the contact-safe ones hold the ``contact`` tier (1e-3) over the whole horizon
    (measured 2.85e-4 on double_half) and none holds ``exact`` (first-order stepping)."""
    for name in SCENARIOS:
        c = quick_report[f"trajectory:{name}"]
        assert c.status in ("pass", "fail") and math.isfinite(c.value), c.message
        prof = c.details["profile"]
        assert prof["grade"] in TIERS + ("none",)
        assert set(TIERS) <= set(prof["tiers"])
        for tier in TIERS:
            h = prof["tiers"][tier]
            assert {"held_until_s", "whole_horizon"} <= set(h)
            assert 0.0 <= h["held_until_s"] <= c.details["horizon_s"] + 1e-12
        assert not prof["tiers"]["exact"]["whole_horizon"]
        if SCENARIOS[name].contact_safe:
            assert c.status == "pass", c.message
            assert prof["grade"] == "contact" and prof["tiers"]["contact"]["whole_horizon"]


# -- planted mistakes -----------------------------------------------------------------------
@pytest.mark.parametrize("mistake", list(MISTAKES))
def test_planted_mistake_is_diagnosed(mistake):
    name, first, unaffected = MISTAKES[mistake]
    report = check(drake_oracle.DrakeImplementation(PAPER, mistake=mistake), quick=True,
                   scenarios=[])
    c = report[first]
    assert c.status == "fail", c.message
    names = [d["name"] for d in c.details.get("diagnoses", [])]
    assert name in names, f"{mistake}: {c.message}; diagnoses {names}"
    for d in c.details["diagnoses"]:
        assert {"name", "text", "residual"} <= set(d)
    for other in report.failed:  # no failing check blames something else alone
        got = [d["name"] for d in other.details.get("diagnoses", [])]
        assert name in got, f"{mistake}: {other.message}; diagnoses {got}"
    for ok in unaffected:
        assert report[ok].status == "pass", report[ok].message


def test_mistake_option_rejects_unknown_names():
    with pytest.raises(ValueError, match="mistake"):
        drake_oracle.DrakeImplementation(PAPER, mistake="transposed")


# -- the file route -------------------------------------------------------------------------
def test_file_route_writes_what_the_file_checks_read(tmp_path, capsys):
    """`python examples/drake_oracle.py --out DIR --t-end 0.5` writes DIR/double_half.csv and
    DIR/matrices.json; the oracle's file checks read them: the matrices pass, the trajectory is
    graded on the oracle's grid."""
    assert drake_oracle.main(["--out", str(tmp_path), "--scenarios", "double_half",
                              "--t-end", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "crossval check --trajectory" in out and "--quick" in out
    doc = json.loads((tmp_path / "matrices.json").read_text())
    assert len(doc["configurations"]) == 18
    m = check_matrices_file(tmp_path / "matrices.json")
    assert m.passed and all(c.status == "pass" for c in m.checks), str(m)
    csv = tmp_path / "double_half.csv"
    rows = [ln for ln in csv.read_text().splitlines() if ln and not ln.startswith("#")]
    assert len(rows) == 1 + 51 and rows[1].split(",")[0] == "0.0"
    r = check_trajectory_file(csv, "double_half", quick=True, tier="contact")
    c = r.checks[0]
    assert c.status == "pass", c.message
    assert c.value <= 1e-3 and c.details["profile"]["grade"] == "contact"


@pytest.mark.slow
def test_file_route_whole_horizon(tmp_path):
    """The whole 5-s double_half (SAP, dt 1e-4: ~25-40 s here) through the file check: the
    error grows with time (first order), so the contact tier is held only for part of it."""
    assert drake_oracle.main(["--out", str(tmp_path), "--scenarios", "double_half"]) == 0
    r = check_trajectory_file(tmp_path / "double_half.csv", "double_half", tier="qualitative")
    c = r.checks[0]
    prof = c.details["profile"]
    assert c.details["horizon_s"] == pytest.approx(5.0)
    assert prof["grade"] in ("contact", "qualitative"), c.message
    assert 0.5 <= prof["tiers"]["contact"]["held_until_s"] <= 5.0
