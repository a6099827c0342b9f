"""Unit tests of the derivatives family's modules (crossval/families/derivatives/) without a run:
the measure's error and its blocks, the rocking frequency read from a linear system, the run
part's plan, checks and collection, the finding, the report's tables and sentence, the LQR and
transition sections, the sweep's cases and rows, and the oracle's graded verdicts.

Independent expectations: hand-computed errors, central finite differences of the model's own
terms (crossval.lagrangian) for the blocks, linear systems built here with known eigenvalues,
the tolerance table's rows (crossval.checks.tolerances) for every bound, the documented seeded
draws, and the numbers of each hand-built results dict for the texts. Every object is built
inside its test.
"""

from __future__ import annotations

import dataclasses
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.checks.results import make_result
from crossval.checks.tolerances import tolerance
from crossval.errors import DataFileError
from crossval.families.base import RunContext
from crossval.families.derivatives import findings, measure, oracle, parts, report, run, sweep
from crossval.foundations.conventions import euler_rates_to_world_omega_matrix
from crossval.foundations.params import PAPER
from crossval.grading import reference as oracle_reference
from tests.lqr_studies import fake_lqr_study

#: A damped robot: the damping terms of the generalized force enter every qdd block.
DAMPED = dataclasses.replace(PAPER, b_roll=0.3, b_motor=0.2)
Q = np.array([0.3, 1.1, -0.4, 0.05, -0.02, 0.7, -1.2, 0.4, 2.0])
QD = np.array([0.2, -0.3, 0.5, 0.04, -0.06, 1.0, -0.7, 0.3, 0.9])
TAU = np.array([0.05, -0.02, 0.03, 0.01])


def _fd(fn, x, h=1e-6):
    """Central differences, the differentiated coordinate last."""
    x = np.asarray(x, dtype=float)
    return np.stack([(fn(x + h * e) - fn(x - h * e)) / (2 * h) for e in np.eye(x.size)],
                    axis=-1)


def _fd_blocks(q, qd, tau, p):
    acc = lambda q_, qd_, t_: L.accelerations(q_, qd_, t_, p)  # noqa: E731
    h = lambda q_, qd_: L.coriolis(q_, qd_, p) + L.gravity(q_, p)  # noqa: E731
    return {"dqdd_dq": _fd(lambda x: acc(x, qd, tau), q),
            "dqdd_dqd": _fd(lambda x: acc(q, x, tau), qd),
            "dqdd_dtau": _fd(lambda x: acc(q, qd, x), tau),
            "dM_dq": _fd(lambda x: L.mass_matrix(x, p), q),
            "dh_dq": _fd(lambda x: h(x, qd), q),
            "dh_dqd": _fd(lambda x: h(q, x), qd)}


# -- measure ---------------------------------------------------------------------------------
def test_rel_is_the_largest_error_over_the_largest_reference_entry():
    assert measure.rel([1.0, 2.0], [1.0, 4.0]) == 0.5
    assert measure.rel([[1.0, -3.0]], [[2.0, -1.0]]) == 1.0  # 2 / 2
    assert measure.rel([0.5, -0.25], [0.0, 0.0]) == 0.5  # zero reference: absolute error
    assert measure.rel([1.0, 2.0], [1.0, 2.0, 3.0]) == math.inf
    assert measure.rel([[1.0, 2.0]], [[1.0], [2.0]]) == math.inf
    assert measure.rel([1.0, math.nan], [1.0, 1.0]) == math.inf
    assert measure.rel([1.0, math.inf], [1.0, 1.0]) == math.inf
    assert measure.rel([], []) == 0.0
    assert measure.BLOCKS == {"dqdd_dq": "dqdd/dq", "dqdd_dqd": "dqdd/dqd",
                              "dqdd_dtau": "dqdd/dtau", "dM_dq": "dM/dq", "dh_dq": "dh/dq",
                              "dh_dqd": "dh/dqd"}
    assert measure.ROCKING == ("rocking_1", "rocking_2")
    assert (measure.COMPLEX_STEP, measure.FLOOR_FRACTION, measure.ROCKING_PAIRS,
            measure.AXIS_COSINE) == (1e-30, 1e-4, 2, 0.999)


def test_block_errors_and_the_worst_state_per_block():
    a = {b: np.array([1.0, 2.0]) for b in measure.BLOCKS}
    b = {k: np.array([1.0, 2.0]) for k in measure.BLOCKS}
    b["dh_dq"] = np.array([1.0, 4.0])
    errs = measure.block_errors(a, b)
    assert errs == {k: (0.5 if k == "dh_dq" else 0.0) for k in measure.BLOCKS}
    per = {"s1": {k: 1e-3 for k in measure.BLOCKS}, "s2": {k: 2e-3 for k in measure.BLOCKS},
           "s3": {k: 5e-4 for k in measure.BLOCKS}}
    per["s2"]["dM_dq"] = math.nan
    out = measure.worst_errors(per)
    assert list(out) == list(measure.BLOCKS)
    assert out["dqdd_dq"] == {"value": 2e-3, "where": "s2",
                              "values": {"s1": 1e-3, "s2": 2e-3, "s3": 5e-4}}
    assert math.isnan(out["dM_dq"]["value"])  # a NaN is the worst value
    assert out["dM_dq"]["where"] == "s1"  # the worst finite state is named
    per["s3"]["dh_dqd"] = 1.0
    assert measure.worst_errors(per)["dh_dqd"]["where"] == "s3"
    assert measure.worst_errors(per)["dh_dqd"]["value"] == 1.0


def test_the_complex_step_columns_are_the_derivatives_with_the_coordinate_last():
    jac = measure._cs(lambda x: np.array([x[0] ** 2 * x[1], np.sin(x[1]), 3.0 * x[0]]),
                      [2.0, 0.5])
    assert jac.shape == (3, 2)
    want = np.array([[2 * 2.0 * 0.5, 2.0 ** 2], [0.0, math.cos(0.5)], [3.0, 0.0]])
    assert np.max(np.abs(jac - want)) <= 1e-15


@pytest.mark.parametrize("which", ["exact", "complex"])
def test_the_six_blocks_are_the_finite_differences_of_the_damped_model(which):
    """Each block against central differences of the model's own qdd, M and V + G, on a damped
    robot (the damping enters dqdd/dq and dqdd/dqd) at a state with every rate non-zero."""
    fn = measure.exact_blocks if which == "exact" else measure.complex_step_blocks
    got = fn(Q, QD, TAU, DAMPED)
    ref = _fd_blocks(Q, QD, TAU, DAMPED)
    assert set(got) == set(measure.BLOCKS)
    for k in measure.BLOCKS:
        assert got[k].shape == ref[k].shape, k
        assert measure.rel(got[k], ref[k]) <= 1e-6, (k, measure.rel(got[k], ref[k]))
    # undamped, the damping's columns differ: the robot's damping is read, not assumed
    undamped = _fd_blocks(Q, QD, TAU, PAPER)
    assert measure.rel(got["dqdd_dqd"], undamped["dqdd_dqd"]) > 1e-3


def test_the_paper_literal_complex_step_is_its_own_model():
    lit = measure.complex_step_blocks(Q, QD, TAU, PAPER, "paper_literal")
    fd = _fd(lambda x: L.mass_matrix(x, PAPER, "paper_literal"), Q)
    assert measure.rel(lit["dM_dq"], fd) <= 1e-6
    assert measure.rel(lit["dM_dq"], _fd(lambda x: L.mass_matrix(x, PAPER), Q)) > 1e-3
    ex = measure.exact_blocks(Q, QD, TAU, PAPER, "paper_literal")
    assert measure.rel(ex["dM_dq"], fd) <= 1e-6


def test_reference_states_are_the_oracles_configurations_with_its_seeded_torques():
    for quick in (True, False):
        configs = oracle_reference.configurations(quick)
        states = measure.reference_states(quick, PAPER)
        assert [s[0] for s in states] == [c.name for c in configs]
    rng = np.random.default_rng(20164)
    unit = PAPER.m * PAPER.g * PAPER.r_p
    full = {c.name: unit * rng.normal(size=4) for c in oracle_reference.CONFIGURATIONS}
    for name, q, qd, tau in measure.reference_states(True, PAPER):
        c = next(c for c in oracle_reference.CONFIGURATIONS if c.name == name)
        assert np.array_equal(q, np.array(c.q)) and np.array_equal(qd, np.array(c.qd))
        assert np.max(np.abs(tau - full[name])) <= 1e-15
    assert oracle.TORQUE_SEED == 20164
    from crossval.foundations.params import PROTOTYPE

    scale = (PROTOTYPE.m * PROTOTYPE.g * PROTOTYPE.r_p) / unit
    for (_, _, _, tp), (_, _, _, t) in zip(measure.reference_states(True, PROTOTYPE),
                                            measure.reference_states(True, PAPER)):
        assert np.max(np.abs(tp - scale * t)) <= 1e-12 * np.max(np.abs(tp))
    assert abs(scale - 1) > 1e-3


def _rocking_system(q0, omegas, axes, growth: float = 0.0) -> np.ndarray:
    """A_x (18, 18) = [[0, I], [K, C]] with one oscillatory pair per (omega, world axis): the
    shell turning about that world axis (Euler rates E_W^-1 e_axis), everything else neutral;
    the pairs grow at ``growth`` / 2 (1/s)."""
    E_inv = np.linalg.inv(euler_rates_to_world_omega_matrix(q0[0], q0[1]))
    U = np.eye(9)
    for k, axis in enumerate(axes):
        U[:3, k] = E_inv[:, axis]
    if len(axes) < 3:
        U[:3, 2] = np.cross(U[:3, 0], U[:3, 1])
    K = U @ np.diag([-w ** 2 for w in omegas] + [0.0] * (9 - len(omegas))) @ np.linalg.inv(U)
    A = np.zeros((18, 18))
    A[:9, 9:] = np.eye(9)
    A[9:, :9] = K
    A[9:, 9:] = U @ np.diag([growth] * len(omegas) + [0.0] * (9 - len(omegas))) @ np.linalg.inv(U)
    return A


Q0 = np.array([math.pi, 2.186, -math.pi / 2, 0, 0, 0, math.pi, -2.09, 2.09])


def test_rocking_frequency_of_a_built_system():
    got = measure.rocking_frequency(_rocking_system(Q0, (2.0, 1.5), (0, 1)), Q0, 2.0, PAPER)
    assert abs(got["omega"] - 2.0) <= 1e-12 and got["error"] <= 1e-12
    assert got["modes"] == 2 and got["problem"] == ""
    off = measure.rocking_frequency(_rocking_system(Q0, (2.0, 1.5), (0, 1)), Q0, 2.5, PAPER)
    assert abs(off["error"] - 0.5 / 2.5) <= 1e-12
    # both pairs about axes other than x: no rocking about x
    yz = measure.rocking_frequency(_rocking_system(Q0, (2.0, 1.5), (1, 2)), Q0, 2.0, PAPER)
    assert yz["problem"] == "0 modes turn the shell about world x, expected 1"
    assert yz["error"] == math.inf and math.isnan(yz["omega"]) and yz["modes"] == 2
    # a third pair well above the floor (1e-3 sqrt(g / R)): not the locked robot's structure
    w3 = 1e-3 * math.sqrt(PAPER.g / PAPER.R)
    three = measure.rocking_frequency(_rocking_system(Q0, (2.0, 1.5, w3), (0, 1, 2)), Q0, 2.0,
                                      PAPER)
    assert three["problem"] == "6 eigenvalues away from zero, expected 4 (two rocking pairs)"
    assert three["modes"] == 3 and three["error"] == math.inf
    # a third pair below the floor (1e-6 sqrt(g / R)) counts as zero
    w4 = 1e-6 * math.sqrt(PAPER.g / PAPER.R)
    tiny = measure.rocking_frequency(_rocking_system(Q0, (2.0, 1.5, w4), (0, 1, 2)), Q0, 2.0,
                                     PAPER)
    assert tiny["problem"] == "" and abs(tiny["omega"] - 2.0) <= 1e-9
    # a growing mode: the error counts its real part
    # (lambda^2 - 0.2 lambda + w^2 = 0: lambda = 0.1 +- i sqrt(w^2 - 0.01))
    g = measure.rocking_frequency(_rocking_system(Q0, (2.0, 1.5), (0, 1), 0.2), Q0, 2.0, PAPER)
    assert g["problem"] == ""
    omega_x = math.sqrt(4.0 - 0.01)
    assert abs(g["omega"] - omega_x) <= 1e-9
    assert abs(g["error"] - max(2.0 - omega_x, 0.1) / 2.0) <= 1e-9


def test_rocking_reads_every_case_from_the_linearization_given():
    setups, not_run = measure.rocking_setups(PAPER)
    assert set(setups) == {"rocking_1", "rocking_2"} and not_run == {}
    seen = []

    def lin(q0):
        seen.append(np.array(q0))
        return _rocking_system(q0, (3.0, 1.0), (0, 1))

    got = measure.rocking(lin, PAPER)
    assert got["not_run"] == {} and list(got["cases"]) == ["rocking_1", "rocking_2"]
    for case, r in got["cases"].items():
        q0, omega, formula = setups[case]
        assert r["expected"] == omega and r["formula"] == formula
        assert abs(r["omega"] - 3.0) <= 1e-12
        assert abs(r["error"] - abs(3.0 - omega) / omega) <= 1e-12
    assert len(seen) == 2 and np.array_equal(seen[0], setups["rocking_1"][0])


def test_the_exact_linearizations_rock_at_the_closed_form_and_the_literal_does_not():
    exact = measure.rocking(measure.exact_linearization(PAPER), PAPER)
    literal = measure.rocking(measure.exact_linearization(PAPER, "paper_literal"), PAPER)
    for case in ("rocking_1", "rocking_2"):
        r = exact["cases"][case]
        # the closed form written here: omega^2 = M_t g d / (I_G,k + M_t (R - d)^2)
        assert r["error"] <= 1e-9 and r["problem"] == ""
        assert literal["cases"][case]["error"] > 1e-3
    A = measure.exact_linearization(DAMPED)(Q0)
    assert A.shape == (18, 18)
    # the robot's damping enters the velocity block (d qdd / d qd)
    undamped = measure.exact_linearization(PAPER)(Q0)
    assert np.max(np.abs(A[9:, 9:] - undamped[9:, 9:])) > 1e-3
    assert np.array_equal(A[:9, 9:], np.eye(9))


def test_engine_blocks_and_linearization_of_an_engine_with_derivatives():
    from crossval.engines import get_engine

    adapter = get_engine("pinocchio", PAPER)
    got = measure.engine_blocks(adapter, Q, QD, TAU)
    ref = _fd_blocks(Q, QD, TAU, PAPER)
    for k in measure.BLOCKS:
        assert measure.rel(got[k], ref[k]) <= 1e-6, k
    rock = measure.rocking(measure.engine_linearization(adapter), PAPER)
    assert all(r["error"] <= 1e-9 for r in rock["cases"].values())
    assert measure.has_derivatives("pinocchio") and not measure.has_derivatives("mujoco")


# -- run ---------------------------------------------------------------------------------------
def test_where_texts_and_constants():
    assert run.where_text("dM_dq", 10) == "dM/dq, 10 reference configurations"
    assert run.transition_where({"name": "rolling A", "steps": 1}) == "rolling A, 1 step"
    assert run.transition_where({"name": "rolling B", "steps": 40}) == "rolling B, 40 steps"
    assert (run.ROCKING_QUANTITY, run.TRANSITION_EIGENVALUES, run.COMPLEX_STEP_ROW,
            run.ENGINE_ROW) == ("linearized_rocking", "transition_eigenvalues",
                                "derivatives_complex_step", "derivatives")
    assert run.QUICK_TRANSITION == {"state_names": ("rolling",), "horizons": ("horizon",),
                                    "eigenvalues": False}


def _errors(values: dict[str, float]) -> dict:
    return {b: {"value": values.get(b, 1e-14), "where": "s1",
                "values": {"s1": values.get(b, 1e-14)}} for b in measure.BLOCKS}


def test_block_checks_grade_each_block_against_the_jobs_row():
    out = {"model": "pinocchio", "row": "derivatives", "against": "the exact model",
           "n_states": 3, "errors": _errors({"dh_dq": 1e-9})}
    checks = run.block_checks(out)
    bound = tolerance("derivatives", "pinocchio").bound
    assert [c.where for c in checks] == [f"{label}, 3 reference configurations"
                                         for label in measure.BLOCKS.values()]
    assert all(c.area == "derivatives" and c.quantity == "derivatives"
               and c.engine == "pinocchio" and c.bound == bound for c in checks)
    assert [c.passed for c in checks] == [k != "dh_dq" for k in measure.BLOCKS]
    assert checks[4].value == 1e-9
    assert checks[4].details == {"worst_state": "s1", "values": {"s1": 1e-9},
                                 "against": "the exact model"}


def test_rocking_checks_use_the_known_answer_row_of_their_case():
    rock = {"cases": {"rocking_1": {"omega": 2.0, "expected": 2.0, "formula": "f1",
                                    "error": 1e-13, "problem": ""},
                      "rocking_2": {"omega": 1.0, "expected": 1.8, "formula": "f2",
                                    "error": 0.4, "problem": "p"}}}
    checks = run.rocking_checks("mujoco", rock)
    assert [c.where for c in checks] == [
        "rocking_1: eigenvalues of the locked linearization at rest",
        "rocking_2: eigenvalues of the locked linearization at rest"]
    assert [c.bound for c in checks] == [tolerance("known_answer", "mujoco", "rocking_1").bound,
                                         tolerance("known_answer", "mujoco", "rocking_2").bound]
    assert [c.passed for c in checks] == [True, False]
    assert all(c.quantity == "linearized_rocking" and c.area == "derivatives" for c in checks)
    assert checks[1].details == {"omega": 1.0, "expected": 1.8, "formula": "f2", "problem": "p"}


def _transition_rows():
    return [
        {"name": "rolling A", "quantity": "transition_horizon", "engine": "mujoco",
         "case": "*", "value": 1e-9, "bound": 1e-7, "passed": True, "steps": 40,
         "bound_row": ["transition_horizon", "mujoco", "*"], "state": "rolling",
         "duration_s": 0.04, "matrix": "A", "method": "fd", "eps": 1e-6},
        {"name": "rolling B", "quantity": "transition_horizon", "engine": "mujoco",
         "case": "*", "value": 1e-6, "bound": 1e-7, "passed": False, "steps": 1,
         "bound_row": ["transition_horizon", "mujoco", "*"], "state": "rolling",
         "duration_s": 0.001, "matrix": "B", "method": "fd", "eps": 1e-6},
        {"name": "unbounded", "quantity": "transition_one_step", "engine": "mujoco",
         "case": "*", "value": 1.0, "bound": None, "passed": False, "steps": 1,
         "bound_row": None},
        {"name": "eig", "quantity": "transition_eigenvalues", "engine": "mujoco",
         "case": "rocking_1", "value": 3e-9, "bound": 1e-8, "passed": True, "steps": 5,
         "bound_row": ["known_answer", "mujoco", "rocking_1"], "omega": 2.0,
         "expected": 2.0000001}]


def test_transition_part_makes_each_rows_check_and_the_locked_maps_rocking():
    outputs = {("derivatives", "lagrangian"): {"ignored": True},
               ("transition", "mujoco"): {"rows": _transition_rows(), "wall_time_s": 1.0},
               ("transition", "pybullet"): {"not_run": "no transition Jacobians"}}
    checks, rows, rock, not_run = run.transition_part(outputs)
    assert [c.where for c in checks] == [
        "rolling A, 40 steps", "rolling B, 1 step",
        "rocking_1: eigenvalues of the locked 5-step transition map"]
    assert [c.passed for c in checks] == [True, False, True]
    # each against the row it names: the eigenvalues' here the case's known-answer row
    assert [c.bound for c in checks] == [tolerance("transition_horizon", "mujoco").bound] * 2 \
        + [tolerance("known_answer", "mujoco", "rocking_1").bound]
    assert tolerance("known_answer", "mujoco", "rocking_1").bound != tolerance(
        "transition_eigenvalues", "mujoco").bound
    assert checks[0].details["name"] == "rolling A" and "value" not in checks[0].details
    assert "bound" not in checks[0].details and "passed" not in checks[0].details
    assert [r["name"] for r in rows["mujoco"]] == ["rolling A", "rolling B", "unbounded"]
    assert set(rows) == {"mujoco"}
    assert not_run == {"pybullet": "no transition Jacobians",
                       "mujoco: unbounded": "no tolerance row"}
    assert rock == {"mujoco (5-step map)": {
        "engine": "mujoco", "quantity": "transition_eigenvalues", "not_run": {},
        "cases": {"rocking_1": {"omega": 2.0, "expected": 2.0000001, "error": 3e-9,
                                "formula": "eigenvalues of the locked 5-step map",
                                "problem": "", "modes": None}}}}


def test_unpacked_puts_each_model_jobs_parts_under_keys_of_their_own():
    out = run.unpacked({("derivatives", "lagrangian"): 1, ("lqr",): 2,
                        ("engine", "pinocchio"): {"derivatives": 3, "transition": None},
                        ("engine", "mujoco"): {"derivatives": None, "transition": 4}})
    assert out == {("derivatives", "lagrangian"): 1, ("lqr",): 2,
                   ("derivatives", "pinocchio"): 3, ("transition", "mujoco"): 4}
    assert run.model_job("pinocchio", PAPER, True, False, False) == {"derivatives": None,
                                                                      "transition": None}
    both = run.model_job("pinocchio", PAPER, True, True, True)
    assert both["derivatives"]["model"] == "pinocchio"
    assert both["derivatives"]["n_states"] == len(oracle_reference.configurations(True))
    assert set(both["transition"]) == {"not_run"}


def _ctx(quick: bool, engines=("pinocchio", "mujoco")) -> RunContext:
    return RunContext(options=SimpleNamespace(quick=quick), params=PAPER, engines=engines,
                      reference="lagrangian")


def test_the_plan_has_one_job_per_model_and_the_lqr_study_without_quick():
    plan = run.PART.plan(_ctx(True))
    assert [j.key for j in plan.jobs] == [("derivatives", "lagrangian"), ("engine", "pinocchio"),
                                          ("engine", "mujoco")]
    ref, pin, muj = plan.jobs
    assert ref.fn is run.reference_job and ref.args == ("lagrangian", PAPER, True)
    assert ref.label == "derivatives of lagrangian" and ref.cost_s == 0.8
    assert pin.fn is run.model_job and pin.args == ("pinocchio", PAPER, True, True, False)
    assert pin.cost_s == 0.6 and pin.label == "derivatives of pinocchio"
    assert muj.args == ("mujoco", PAPER, True, False, True) and muj.cost_s == 2.5
    assert plan.found == {
        "not_run": {"mujoco": "no derivatives of the rolling dynamics "
                              "(crossval.engines.derivatives_); its transition Jacobians are below"},
        "parts_not_run": {"lqr": "not run with --quick (crossval run without --quick runs it)"}}
    full = run.PART.plan(_ctx(False, ("pinocchio",)))
    assert [j.key for j in full.jobs] == [("derivatives", "lagrangian"), ("engine", "pinocchio"),
                                          ("lqr",)]
    lqr = full.jobs[-1]
    assert lqr.fn is run.lqr_job and lqr.args == (("lagrangian", "pinocchio"), PAPER)
    assert lqr.cost_s == 9.0 and lqr.label == "LQR designed on each model, run on the plants"
    assert full.found == {"not_run": {}, "parts_not_run": {}}
    assert full.jobs[0].args == ("lagrangian", PAPER, False)


def _rock_out(err=1e-13):
    return {"cases": {c: {"omega": 2.0, "expected": 2.0, "formula": "f", "error": err,
                          "problem": ""} for c in ("rocking_1", "rocking_2")},
            "not_run": {}}


def test_collect_files_every_part():
    ctx = _ctx(True)
    plan = run.PART.plan(ctx)
    ref_out = {"model": "lagrangian", "against": "complex steps", "row": "derivatives_complex_step",
               "errors": _errors({}), "n_states": 10, "wall_time_s": 0.5, "rocking": _rock_out(),
               "rocking_paper_literal": {"cases": {"rocking_1": {"omega": 1.0}}}}
    pin_out = {"model": "pinocchio", "against": "the exact model", "row": "derivatives",
               "errors": _errors({"dqdd_dq": 1.0}), "n_states": 10, "wall_time_s": 0.2,
               "rocking": _rock_out(1.0)}
    study = fake_lqr_study()
    outputs = {("lqr",): study, ("derivatives", "lagrangian"): ref_out,
               ("engine", "pinocchio"): {"derivatives": pin_out, "transition": None},
               ("engine", "mujoco"): {"derivatives": None, "transition": {
                   "rows": _transition_rows(), "wall_time_s": 1.0}}}
    got = run.PART.collect(ctx, plan, outputs, {})
    checks = got.checks
    from crossval.closedloop.lqr import lqr_checks

    lqr = [c.as_dict() for c in lqr_checks(study, area="derivatives")]
    assert lqr and [c.as_dict() for c in checks[-len(lqr):]] == lqr
    assert all(c["area"] == "derivatives" for c in lqr)
    checks = checks[:-len(lqr)]
    assert len(checks) == 6 + 2 + 6 + 2 + 3
    assert [c.engine for c in checks[:8]] == ["lagrangian"] * 8
    assert [c.quantity for c in checks[6:8]] == ["linearized_rocking"] * 2
    failed = [(c.engine, c.quantity, c.where) for c in checks if not c.passed]
    assert failed == [("pinocchio", "derivatives", "dqdd/dq, 10 reference configurations"),
                      ("pinocchio", "linearized_rocking",
                       "rocking_1: eigenvalues of the locked linearization at rest"),
                      ("pinocchio", "linearized_rocking",
                       "rocking_2: eigenvalues of the locked linearization at rest"),
                      ("mujoco", "transition_horizon", "rolling B, 1 step")]
    der = got.data["derivatives"]
    names = [c.name for c in oracle_reference.configurations(True)]
    assert [s["name"] for s in der["states"]] == names
    assert der["torque_seed"] == 20164 and len(der["states"][0]["tau"]) == 4
    assert der["models"]["pinocchio"] == {k: pin_out[k] for k in (
        "against", "row", "errors", "n_states", "wall_time_s")}
    assert set(der["models"]) == {"lagrangian", "pinocchio"}
    assert der["rocking"]["pinocchio"] == {"engine": "pinocchio",
                                           "quantity": "linearized_rocking", **_rock_out(1.0)}
    assert set(der["rocking"]) == {"lagrangian", "pinocchio", "mujoco (5-step map)"}
    assert der["rocking_paper_literal"] == ref_out["rocking_paper_literal"]
    assert [r["name"] for r in der["transition"]["mujoco"]] == ["rolling A", "rolling B",
                                                                "unbounded"]
    assert der["transition_not_run"] == {"mujoco: unbounded": "no tolerance row"}
    assert der["lqr"] is study and der["not_run"] == plan.found["not_run"]
    assert der["parts_not_run"] == {"lqr": "not run with --quick (crossval run without --quick "
                                           "runs it)"}


def test_the_reference_job_of_the_quick_states():
    out = run.reference_job("lagrangian", PAPER, True)
    assert out["model"] == "lagrangian" and out["against"] == "complex steps"
    assert out["row"] == "derivatives_complex_step"
    n = len(oracle_reference.configurations(True))
    assert out["n_states"] == n
    assert all(e["value"] <= 1e-12 and len(e["values"]) == n for e in out["errors"].values())
    assert all(r["error"] <= 1e-9 for r in out["rocking"]["cases"].values())
    assert all(r["error"] > 1e-3 for r in out["rocking_paper_literal"]["cases"].values())
    assert out["wall_time_s"] > 0


def test_the_engine_job_and_an_engine_without_transitions():
    import time

    t0 = time.perf_counter()
    out = run.engine_job("pinocchio", PAPER, True)
    assert 0 < out["wall_time_s"] <= time.perf_counter() - t0
    assert (out["model"], out["against"], out["row"]) == ("pinocchio", "the exact model",
                                                          "derivatives")
    assert out["n_states"] == len(oracle_reference.configurations(True))
    bound = tolerance("derivatives", "pinocchio").bound
    assert all(e["value"] <= bound for e in out["errors"].values())
    assert all(r["error"] <= 1e-9 for r in out["rocking"]["cases"].values())
    assert out["wall_time_s"] > 0
    t = run.transition_job("pinocchio", PAPER, True)
    assert set(t) == {"not_run"} and t["not_run"] not in ("", "None")


# -- findings ----------------------------------------------------------------------------------
def _check(quantity, engine, where, value, **kw):
    return make_result("derivatives", quantity, engine, where, value, **kw).as_dict()


def _results(checks, **der):
    return {"checks": checks, "engines": ["lagrangian", "pinocchio", "mujoco"],
            "options": {"quick": True},
            "derivatives": {"states": [{"name": "a", "tau": [0] * 4},
                                       {"name": "b", "tau": [0] * 4}], "torque_seed": 20164,
                            **der}}


def test_the_finding_quotes_the_worst_checks_and_turns_on_a_failure():
    checks = [
        _check("derivatives_complex_step", "lagrangian", "dqdd/dq, 2 reference configurations",
               1e-14, details={"against": "complex steps"}),
        _check("derivatives_complex_step", "lagrangian", "dh/dq, 2 reference configurations",
               3e-13, details={"against": "complex steps"}),
        _check("derivatives", "pinocchio", "dM/dq, 2 reference configurations", 2e-12),
        _check("linearized_rocking", "pinocchio", "rocking_1: eigenvalues", 3e-14,
               tol_name="known_answer", case="rocking_1"),
        _check("transition_horizon", "mujoco", "rolling A, 40 steps", 5e-9),
        _check("transition_eigenvalues", "mujoco", "rocking_2: eigenvalues", 4e-9),
        _check("transition_horizon", "pybullet", "rolling B, 40 steps", 6e-5),
        _check("lqr_gains", "pinocchio", "LQR gains of pinocchio against lagrangian", 7e-13),
        _check("lqr_gains", "drake", "LQR gains of drake (derivatives) against lagrangian",
               8e-14),
    ]
    other = make_result("known", "known_answer", "pinocchio", "x", 1.0).as_dict()
    results = _results(checks + [other], rocking_paper_literal={"cases": {
        "rocking_1": {"omega": 2.2, "expected": 2.0}, "rocking_2": {"omega": math.nan,
                                                                    "expected": 1.0}}})
    f = findings.derivatives_finding(results)
    assert f["id"] == "derivatives" and f["verdict"] == findings.HOLDS
    assert f["title"] == "Derivatives: the linearization of the rolling dynamics"
    assert f["figures"] == {"blocks": {"lagrangian": 3e-13, "pinocchio": 2e-12},
                            "rocking": {"pinocchio": 3e-14, "mujoco": 4e-9}}
    assert f["evidence"] == (
        "Largest relative error of a derivative block (dqdd/dq, dqdd/dqd, dqdd/dtau, dM/dq, "
        "dh/dq, dh/dqd) per model, over 2 reference configurations: lagrangian 3.0e-13 (dh/dq, "
        "against complex steps; bound 1e-12), pinocchio 2.0e-12 (dM/dq, against ?; bound "
        "1e-10). Rocking frequencies from the eigenvalues of each model's locked "
        "linearization, largest relative error to the closed form omega^2 = M_t g d / "
        "(I_G,k + M_t (R - d)^2): pinocchio 3.0e-14 (rocking_1), mujoco 4.0e-09 (rocking_2). "
        "Contact engines' transition Jacobians against the exact variational flow, the "
        "comparison nearest its bound per engine: mujoco 5.0e-09 (rolling A, 40 steps; bound "
        "1e-07), pybullet 6.0e-05 (rolling B, 40 steps; bound 2e-04). LQR gains designed on "
        "each model against the exact model's (relative Frobenius difference): pinocchio "
        "7.0e-13, drake (derivatives) 8.0e-14. The literal Eq. 22-24, linearized the same "
        "way, rock at rocking_1 2.2000 rad/s against 2.0000 (+10.0%): their doubled pendulum "
        "inertia shows in a closed-form observable too.")
    assert findings.PART.collect(results) == [f]
    bad = [dict(c) for c in checks]
    bad[2].update(passed=False, value=1.0)
    bad[5].update(passed=False)
    f2 = findings.derivatives_finding(_results(bad))
    assert f2["verdict"] == ("not shown: 2 derivatives check(s) fail (derivatives (pinocchio), "
                             "transition_eigenvalues (mujoco))")
    assert "literal" not in f2["evidence"]
    assert findings.derivatives_finding({"checks": []}) is None
    assert findings.PART.collect({"checks": [], "derivatives": {}}) == []


def test_the_literal_text_is_empty_without_a_measured_case():
    assert findings._literal_text(None) == ""
    assert findings._literal_text({"cases": {}}) == ""
    assert findings._literal_text({"cases": {"r": {"omega": math.nan, "expected": 1.0}}}) == ""
    two = findings._literal_text({"cases": {"r1": {"omega": 1.5, "expected": 2.0},
                                            "r2": {"omega": 3.0, "expected": 2.0}}})
    assert ("rock at r1 1.5000 rad/s against 2.0000 (-25.0%), r2 3.0000 rad/s against 2.0000 "
            "(+50.0%):") in two


def test_worst_picks_the_check_nearest_its_bound_per_model():
    a = {"engine": "x", "value": 1.0, "bound": 10.0, "expect_above": False}
    b = {"engine": "x", "value": 2.0, "bound": 4.0, "expect_above": False}
    c = {"engine": "y", "value": 1.0, "bound": 1.0, "expect_above": False}
    assert findings._worst([a, b, c]) == {"x": b, "y": c}
    assert findings._worst([b, a]) == {"x": b}
    tie = dict(b, where="later")
    assert findings._worst([b, tie])["x"] is b  # a tie keeps the first


# -- report ------------------------------------------------------------------------------------
def _report_results(fail=False):
    n = 2
    checks = [_check("derivatives_complex_step", "lagrangian", run.where_text(b, n), 1e-14)
              for b in measure.BLOCKS]
    checks += [_check("derivatives", "pinocchio", run.where_text(b, n),
                      1.0 if fail and b == "dqdd_dq" else 1e-13) for b in measure.BLOCKS]
    checks += [c.as_dict() for c in run.rocking_checks("pinocchio", {"cases": {"rocking_1": {
        "omega": 2.0, "expected": 2.0, "formula": "f", "error": 1e-13, "problem": ""}}})]
    models = {m: {"against": a, "row": r, "n_states": n,
                  "errors": {b: {"value": 1e-14, "where": f"{m}-worst-{b}", "values": {}}
                             for b in measure.BLOCKS}}
              for m, a, r in (("pinocchio", "the exact model", "derivatives"),
                              ("lagrangian", "complex steps", "derivatives_complex_step"))}
    rock = {"pinocchio": {"engine": "pinocchio", "quantity": "linearized_rocking",
                          "cases": {"rocking_1": {"omega": 2.0, "expected": 2.0,
                                                  "formula": "f", "error": 1e-13,
                                                  "problem": ""}},
                          "not_run": {"rocking_2": "no such body"}},
            "lagrangian": {"engine": "lagrangian", "quantity": "linearized_rocking",
                           "cases": {"rocking_1": {"omega": 2.0, "expected": 2.0,
                                                   "formula": "f", "error": 1e-13,
                                                   "problem": "x"}}}}
    return _results(checks, models=models, rocking=rock, not_run={"mujoco": "none here"})


def test_the_error_table_shows_each_blocks_check_per_model_in_engine_order():
    results = _report_results(fail=True)
    t = report.error_table(results)
    assert t["models"] == [{"model": "lagrangian", "against": "complex steps",
                            "row": "derivatives_complex_step"},
                           {"model": "pinocchio", "against": "the exact model",
                            "row": "derivatives"}]
    assert [r["block"] for r in t["rows"]] == list(measure.BLOCKS.values())
    first = t["rows"][0]["cells"]
    assert first[0]["verdict"] == "pass" and first[1]["verdict"] == "FAIL"
    assert first[1]["value"] == "1" and first[0]["worst"] == "lagrangian-worst-dqdd_dq"
    assert first[1]["bound"] == "<= 1.00e-10"
    assert all(c["verdict"] == "pass" for row in t["rows"][1:] for c in row["cells"])
    # a model whose check is missing: NO CHECK, with the section's reason
    results["checks"] = [c for c in results["checks"] if c["engine"] != "pinocchio"]
    cell = report.error_table(results)["rows"][2]["cells"][1]
    assert cell["verdict"] == "NO CHECK" and cell["reason"] == report.MISSING
    assert report.MISSING == "no derivatives check in the results"
    assert report._models({"engines": ["a", "b"]}, ["z", "b", "a"]) == ["a", "b", "z"]


def test_the_rocking_table_and_the_section_counts():
    results = _report_results()
    rows = report.rocking_table(results)
    assert [(r["model"], r["case"]) for r in rows] == [("lagrangian", "rocking_1"),
                                                       ("pinocchio", "rocking_1"),
                                                       ("pinocchio", "rocking_2")]
    assert rows[0]["verdict"] == "NO CHECK" and rows[0]["problem"] == "x"
    assert rows[0]["reason"] == report.MISSING
    assert rows[1]["verdict"] == "pass" and rows[1]["omega"] == "2" and rows[1]["expected"] == "2"
    assert rows[1]["formula"] == "f" and rows[1]["not_run"] == ""
    assert rows[2] == {"model": "pinocchio", "case": "rocking_2", "not_run": "no such body"}
    s = report.section(results)
    assert s["n_states"] == 2 and s["state_names"] == "a, b" and s["torque_seed"] == 20164
    assert s["counts"] == {"passed": 13, "failed": 0}
    assert s["not_run"] == [{"model": "mujoco", "reason": "none here"}]
    assert s["transition"] is None and s["lqr"] is None
    assert report.section({"checks": []}) is None
    assert report.PART.section(results) == s
    assert s["errors"] == report.error_table(results) and s["rocking"] == rows
    # rows in the results' engine order (not alphabetical), a model not among them last
    results["engines"] = ["pinocchio", "lagrangian"]
    results["derivatives"]["rocking"]["mujoco (5-step map)"] = {
        "engine": "mujoco", "quantity": "transition_eigenvalues", "not_run": {},
        "cases": {"rocking_2": {"omega": 1.0, "expected": 1.0, "formula": "g", "error": 0.0,
                                "problem": ""}}}
    results["derivatives"]["rocking"]["aaa"] = dict(
        results["derivatives"]["rocking"]["mujoco (5-step map)"], engine="zzz")
    assert [(r["model"], r["case"]) for r in report.rocking_table(results)] == [
        ("pinocchio", "rocking_1"), ("pinocchio", "rocking_2"), ("lagrangian", "rocking_1"),
        ("aaa", "rocking_2"), ("mujoco (5-step map)", "rocking_2")]
    # a check's where with a second colon still names its case by the text before the first
    c = next(c for c in results["checks"] if c["quantity"] == "linearized_rocking")
    c["where"] = "rocking_1: eigenvalues: at rest"
    assert report.rocking_table(results)[0]["verdict"] == "pass"
    del results["derivatives"]["rocking"], results["derivatives"]["not_run"]
    assert report.rocking_table(results) == [] and report.section(results)["not_run"] == []


def test_the_verdict_and_summary_count_the_areas_checks():
    results = _report_results(fail=True)
    v = report.verdict(results)
    head = ("Derivatives (each model's against the exact ones and complex steps, the "
            "linearizations' rocking frequencies against the closed forms, the contact engines' "
            "transition Jacobians, the LQR designed on each model): ")
    assert v == head + "12 of 13 within their bounds; failing: derivatives (pinocchio)."
    assert report.verdict(_report_results()) == head + "13 of 13 within their bounds."
    two = _report_results(fail=True)
    two["checks"][0].update(passed=False)
    assert report.verdict(two) == head + ("11 of 13 within their bounds; failing: "
                                          "derivatives (pinocchio), derivatives_complex_step "
                                          "(lagrangian).")
    assert report.verdict({"checks": []}) == ""
    s = report.PART.summary(results)
    assert s.verdict == v and s.area_links == {"derivatives": "#derivatives"}
    assert s.quick == ("derivatives at 2 reference configurations, the transition Jacobians "
                       "of one rolling state, no LQR study")
    assert s.areas == {"derivatives": (
        "each model's derivatives of the rolling dynamics (dqdd/dq, dqdd/dqd, dqdd/dtau, dM/dq, "
        "dh/dq, dh/dqd) against the exact ones, the exact ones against complex steps, the "
        "rocking frequencies of each model's linearization, the contact engines' transition "
        "Jacobians and the LQR designed on each model, run on the plants")}
    assert (report.PART.anchor, report.PART.title, report.PART.template) == (
        "derivatives", "Derivatives", "derivatives.html.j2")
    results["options"]["quick"] = False
    assert report.PART.summary(results).quick == ""
    empty = report.PART.summary({"checks": [], "options": {}})
    assert empty.area_links == {} and empty.quick == "" and empty.verdict == ""
    assert report.PART.links({"id": "derivatives"}, results) == [("derivatives", "#derivatives")]
    assert report.PART.links({"id": "other"}, results) == []
    assert report.PART.links({"id": "derivatives"}, {"checks": []}) == []


# -- parts -------------------------------------------------------------------------------------
def test_the_transition_section_shows_each_comparison_with_its_check():
    checks = run.transition_part({("transition", "mujoco"): {"rows": _transition_rows()}})[0]
    bare = {"name": "bare", "steps": 2, "duration_s": 0.5}
    # checks of the same place that are not the transition's: another quantity, another area
    same_place = [dict(checks[0].as_dict(), quantity="derivatives", value=1.0, passed=False),
                  dict(_check("transition_horizon", "mujoco", "rolling B, 1 step", 1e-12),
                       area="known")]
    results = _results([c.as_dict() for c in checks] + same_place,
                       transition={"mujoco": _transition_rows()[:2] + [bare]},
                       transition_not_run={"pybullet": "none"})
    s = parts.transition_section(results)
    assert s["eigenvalues"] is True and s["quick"] is True
    assert s["not_run"] == [{"what": "pybullet", "why": "none"}]
    a, b, c = s["rows"]
    assert (c["state"], c["matrix"], c["method"], c["eps"], c["horizon"]) == (
        "-", "-", "-", "-", "2 steps (0.5 s)")
    assert (a["engine"], a["state"], a["horizon"], a["matrix"], a["method"], a["eps"]) == (
        "mujoco", "rolling", "40 steps (0.04 s)", "A", "fd", "1.00e-06")
    assert b["horizon"] == "1 step (0.001 s)" and b["verdict"] == "FAIL"
    assert a["verdict"] == "pass" and a["value"] == "1.00e-09"
    results["checks"] = results["checks"][:1]
    s2 = parts.transition_section(results)
    assert s2["eigenvalues"] is False and s2["rows"][1]["verdict"] == "NO CHECK"
    assert s2["rows"][1]["reason"] == "no transition check"
    assert parts.transition_section({"derivatives": {}}) is None
    only = parts.transition_section({"checks": [], "engines": [], "options": {},
                                     "derivatives": {"transition_not_run": {"x": "y"}}})
    assert only["rows"] == [] and only["quick"] is False
    del results["derivatives"]["transition_not_run"]
    assert parts.transition_section(results)["not_run"] == []


def _study():
    return {"period": 0.01, "horizon": 2.0, "push": 0.5, "reference": "lagrangian",
            "states": 18, "pbh_margin": 0.25, "not_designed": {"mujoco": "no linearization"},
            "not_run": {"drake": "not installed"},
            "designs": {"lagrangian": {"model": "lagrangian", "how": "exact",
                                       "spectral_radius": 0.99, "slowest_rate": 0.5,
                                       "gain_difference": None},
                        "pinocchio": {"model": "pinocchio", "how": "derivatives",
                                      "spectral_radius": 0.98, "slowest_rate": 0.4,
                                      "gain_difference": {"total": 1e-13, "K_q": 2e-13}},
                        "drake": {"model": "drake", "how": "derivatives",
                                  "spectral_radius": 0.9, "slowest_rate": 0.3,
                                  "gain_difference": {"total": 3e-13, "K_q": 4e-13}}},
            "matrix": {"lagrangian": {"lagrangian": {"time_to_stop": 1.5, "peak_torque": 0.2,
                                                     "final_speed": 0.001,
                                                     "final_position": [0.1, -0.2]}},
                       "pinocchio": {"lagrangian": {"time_to_stop": math.inf,
                                                    "peak_torque": 0.3, "final_speed": 0.01,
                                                    "final_position": [0.0, 0.5]},
                                     "mujoco": {"time_to_stop": 2.0, "peak_torque": 0.1,
                                                "final_speed": 0.0, "final_position": [1.0,
                                                                                       2.0]}},
                       "drake": {"mujoco": {"time_to_stop": 3.0, "peak_torque": 0.4,
                                            "final_speed": 0.0, "final_position": [0.0, 0.0]}}}}


def test_the_lqr_section_shows_the_study_and_its_checks():
    gain = _check("lqr_gains", "pinocchio", "LQR gains of pinocchio against lagrangian", 1e-13)
    radius = _check("lqr_closed_loop_radius", "pinocchio", "pinocchio's gains on the exact model",
                    0.98)
    stop = _check("lqr_closed_loop_stop_time", "lagrangian",
                  "pinocchio's LQR on lagrangian, pushed at 0.5 R/s", 5.0)
    results = _results([gain, radius, stop], lqr=_study())
    results["params"] = {"name": "no-such-robot"}
    s = parts.lqr_section(results)
    assert (s["period"], s["horizon"], s["push"], s["reference"], s["states"],
            s["pbh_margin"]) == ("0.01", "2", "0.5", "lagrangian", 18, "0.25")
    assert s["blocks"] == ["total", "K_q"] and s["recorded"] is None
    assert s["not_run"] == [{"what": "mujoco", "why": "no linearization"},
                            {"what": "drake", "why": "not installed"}]
    ref, pin, drk = s["gains"]
    assert [g["designer"] for g in s["gains"]] == ["lagrangian", "pinocchio", "drake"]
    assert drk["gain"]["verdict"] == "NO CHECK" and drk["gain"]["reason"] == parts.MISSING
    assert ref["reference"] is True and ref["gain"] is None and ref["blocks"] == ["-", "-"]
    assert ref["exact_radius"]["verdict"] == "NO CHECK"
    assert ref["exact_radius"]["reason"] == "no LQR check in the results"
    assert pin["blocks"] == ["1.00e-13", "2.00e-13"] and pin["gain"]["verdict"] == "pass"
    assert pin["exact_radius"]["value"] == "0.98" and pin["radius"] == "0.98"
    assert pin["slowest_rate"] == "0.4" and pin["how"] == "derivatives"
    m = s["matrix"]
    assert m["plants"] == ["lagrangian", "mujoco"]
    lag_row, pin_row, drake_row = m["rows"]
    assert drake_row["cells"][0] is None and drake_row["cells"][1]["time_to_stop"] == "3"
    assert lag_row["designer"] == "lagrangian" and lag_row["cells"][1] is None
    c0 = lag_row["cells"][0]
    assert c0["time_to_stop"] == "1.5" and c0["final_position"] == "0.1, -0.2"
    assert c0["checks"] == [{"quantity": "-", **parts.check_cell(None, parts.MISSING)}]
    assert c0["severity"] == "near"
    c1 = pin_row["cells"][0]
    assert c1["time_to_stop"] == "not stopped" and c1["peak_torque"] == "0.3"
    assert c1["final_speed"] == "0.01"
    assert [e["quantity"] for e in c1["checks"]] == ["lqr_closed_loop_stop_time"]
    assert c1["severity"] == "fail" and c1["checks"][0]["verdict"] == "FAIL"
    bare = {k: v for k, v in _study().items() if k not in ("not_designed", "not_run",
                                                            "reference")}
    s2 = parts.lqr_section(_results([], lqr=bare))
    assert s2["not_run"] == [] and s2["reference"] == "-" and s2["recorded"] is None
    assert parts.lqr_section({"derivatives": {"lqr": None}}) is None
    assert parts.lqr_section({}) is None
    assert parts._worst([]) == "near"
    assert parts._worst([{"severity": "pass"}, {"severity": "fail"}, {"severity": "near"}]) \
        == "fail"
    assert parts.gain_blocks({"designs": {"a": {"gain_difference": None}}}) == ["total"]


def test_the_lqr_checks_are_the_areas_only():
    a = _check("lqr_gains", "pinocchio", "w", 1e-13)
    b = dict(a, area="closed_loop")
    c = _check("derivatives", "pinocchio", "w", 1e-13)
    assert parts._checks({"checks": [a, b, c]}) == {("pinocchio", "w"): {"lqr_gains": a}}
    assert parts._one({}) is None and parts._one({"x": 1, "y": 2}) == 1


def test_a_recorded_study_is_read_or_refused_in_one_line(tmp_path):
    assert parts.recorded_study(tmp_path / "none.json") is None
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(DataFileError) as e:
        parts.recorded_study(bad)
    assert str(e.value).startswith(f"{bad}: not a recorded LQR study (JSONDecodeError: ")
    short = tmp_path / "short.json"
    short.write_text(json.dumps({"study": {"matrix": {}}}))
    with pytest.raises(DataFileError, match=r"short.json: not a recorded LQR study "
                                            r"\(KeyError: 'designs'\)"):
        parts.recorded_study(short)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"study": []}))
    with pytest.raises(DataFileError, match="TypeError"):
        parts.recorded_study(wrong)
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"robot": "paper", "study": {"matrix": {}, "designs": {}}}))
    assert parts.recorded_study(good)["robot"] == "paper"
    assert parts.recorded_section("other", good) is None
    assert parts.recorded_section("paper", tmp_path / "none.json") is None


# -- sweep -------------------------------------------------------------------------------------
def test_admissible_rates_roll_and_a_case_is_its_seed():
    q = np.array([0.4, 1.2, -0.3, 0.1, 0.2, 0.5, 1.0, -1.0, 2.0])
    free = np.array([0.3, -0.5, 0.7, 0.1, 0.2, -0.3, 0.4])
    qd = sweep.admissible_rates(q, free)
    assert qd.shape == (9,)
    assert np.array_equal(qd[[0, 1, 2, 5, 6, 7, 8]], free)
    W = euler_rates_to_world_omega_matrix(q[0], q[1]) @ qd[:3]
    # rolling without slip: v = omega x (R e_z)
    assert abs(qd[3] - PAPER.R * W[1]) <= 1e-12 and abs(qd[4] + PAPER.R * W[0]) <= 1e-12
    from crossval.families.common.sweep_cases import draw_robot
    from crossval.foundations.sampling import random_paper_q

    # the documented draws, in order: the robot, q, the seven free rates, tau
    for seed in (12345, 777, 4242):
        rng = np.random.default_rng(seed)
        m, r_p, bob = draw_robot(rng)
        q_want = random_paper_q(rng)
        qd_want = sweep.admissible_rates(q_want, rng.normal(size=7))
        tau_want = rng.normal(size=4)
        got = sweep.make_derivatives_case(seed)
        assert got == sweep.DerivativesCase(
            seed=seed, q=tuple(map(float, q_want)), qd=tuple(map(float, qd_want)),
            tau=tuple(map(float, tau_want)), m=m, r_p=r_p, bob_inertia=bob, index=-1)
    assert [x.index for x in sweep.make_derivatives_cases(2, 5)] == [0, 1]
    c = sweep.make_derivatives_case(12345, index=7)
    assert c.seed == 12345 and c.index == 7 and sweep.make_derivatives_case(12345) == \
        dataclasses.replace(c, index=-1)
    seeds = [int(s.generate_state(1, np.uint64)[0]) >> 1
             for s in np.random.SeedSequence([31, 5]).spawn(3)]
    assert sweep.derivatives_seeds(3, 5) == seeds
    cases = sweep.make_derivatives_cases(3, 5, first_index=10)
    assert [x.seed for x in cases] == seeds and [x.index for x in cases] == [10, 11, 12]
    assert sweep.PART.cases(3, 5, 10) == cases and sweep.PART.case(seeds[0]) == \
        dataclasses.replace(cases[0], index=-1)
    assert sweep.DERIVATIVES_ENTROPY == 31 and sweep.KIND == "derivatives"


def _case(**kw):
    return sweep.DerivativesCase(seed=99, q=tuple(Q), qd=tuple(QD), tau=tuple(TAU), index=3,
                                 **kw)


def test_case_columns_name_the_case_and_its_state():
    c = _case()
    assert c.params == PAPER and c.varied is False
    assert _case(m=2 * PAPER.m).varied is True
    cols = c.columns()
    assert cols["case"] == 3 and cols["seed"] == 99 and cols["kind"] == "derivatives"
    assert cols["derivatives_case"] == "seed 99" and cols["derivatives_worst"] == ""
    assert json.loads(cols["derivatives_q"]) == list(Q)
    assert json.loads(cols["derivatives_qd"]) == list(QD)
    assert json.loads(cols["derivatives_tau"]) == list(TAU)
    assert math.isnan(cols["t_end"])
    for k in ("derivatives_complex_step", "derivatives", "bound_derivatives_complex_step",
              "bound_derivatives", *(f"derivatives_{b}" for b in measure.BLOCKS)):
        assert math.isnan(cols[k]), k
    assert (cols["m"], cols["r_p"], cols["bob_inertia"], cols["b_motor"], cols["b_roll"],
            cols["varied"]) == (PAPER.m, PAPER.r_p, PAPER.bob_inertia, 0.0, 0.0, False)
    assert c.as_dict()["seed"] == 99 and c.as_dict()["q"] == tuple(Q)


def test_rows_grade_the_worst_block_against_the_models_row():
    c = _case()
    errs = {b: 1e-14 for b in measure.BLOCKS}
    errs["dh_dqd"] = 3e-13
    row = sweep.errors_row(c, "lagrangian", "derivatives_complex_step", errs, 0.25)
    assert row["status"] == "pass" and row["derivatives_worst"] == "dh/dqd"
    assert row["derivatives_complex_step"] == 3e-13 and row["wall_s"] == 0.25
    assert row["bound_derivatives_complex_step"] == tolerance("derivatives_complex_step",
                                                              "lagrangian").bound
    assert row["derivatives_dh_dqd"] == 3e-13 and row["derivatives_dqdd_dq"] == 1e-14
    errs["dqdd_dtau"] = math.nan
    bad = sweep.errors_row(c, "pinocchio", "derivatives", errs, 0.1)
    assert bad["status"] == "fail" and bad["derivatives_worst"] == "dqdd/dtau"
    assert bad["message"] == make_result("derivatives", "derivatives", "pinocchio",
                                         "dqdd/dtau, seed 99", math.nan).message
    skipped = sweep.engine_row(c, "mujoco", None)
    assert skipped["status"] == "skipped" and skipped["message"] == (
        "mujoco has no derivatives of the rolling dynamics (crossval.engines.derivatives_)")
    broken = sweep.engine_row(c, "pinocchio", None)
    assert broken["status"] == "error" and broken["message"] and broken["wall_s"] >= 0
    assert 0 <= broken["wall_s"] < 60
    ref = sweep.reference_row(c)
    assert ref["status"] == "pass" and ref["engine"] == "lagrangian"
    assert ref["derivatives_complex_step"] <= 1e-12 and 0 < ref["wall_s"] < 60
    from crossval.engines import get_engine

    adapter = get_engine("pinocchio", PAPER)
    good = sweep.engine_row(c, "pinocchio", adapter)
    fd = _fd_blocks(Q, QD, TAU, PAPER)
    assert good["status"] == "pass" and good["engine"] == "pinocchio" and 0 < good["wall_s"] < 60
    assert good["bound_derivatives"] == tolerance("derivatives", "pinocchio").bound
    for b in measure.BLOCKS:
        assert good[f"derivatives_{b}"] <= 1e-10, b
    assert good["derivatives"] == max(good[f"derivatives_{b}"] for b in measure.BLOCKS)
    # the engine loaded for the paper robot against the exact model of a case's heavier robot
    heavy = _case(m=2 * PAPER.m)
    wrong = sweep.engine_row(heavy, "pinocchio", adapter)
    assert wrong["status"] == "fail" and wrong["derivatives"] > 1e-3
    assert measure.rel(measure.exact_blocks(Q, QD, TAU, heavy.params)["dM_dq"],
                       fd["dM_dq"]) > 1e-3


def test_the_sweep_part_owns_its_rows_and_names_their_case():
    p = sweep.PART
    assert p.owns({"derivatives_case": "seed 1"}) and not p.owns({"derivatives_case": ""})
    assert not p.owns({}) and p.owns(_case()) and not p.owns(object())
    assert p.worst_fields({"derivatives_case": "seed 1"}) == {"derivatives_case": "seed 1"}
    assert p.worst_fields({"x": 1}) == {}
    assert p.worst_text({"case": 4, "derivatives_case": "seed 9", "failing": "a",
                         "message": "m"}) == ("4 (seed 9)", "a")
    assert p.worst_text({"case": 4, "failing": "", "message": "m"}) == (4, "m")
    assert p.worst_text({"case": 4, "failing": "", "message": ""}) == (4, "pass")
    assert p.task() is sweep.run_derivatives_task
    assert (p.option, p.kinds, p.noun) == ("derivatives", ("derivatives",), "derivatives")


def test_a_case_runs_the_reference_first_and_skips_an_engine_without_derivatives():
    c = _case()
    rows = sweep.PART.run_case(c, ("mujoco",))
    assert [r["engine"] for r in rows] == ["lagrangian", "mujoco"]
    assert rows[0]["status"] == "pass" and rows[1]["status"] == "skipped"
    task = sweep.run_derivatives_task(c, ("mujoco",))
    assert [r["status"] for r in task["rows"]] == ["pass", "skipped"]


# -- oracle ------------------------------------------------------------------------------------
class _Exact:
    """A submission returning the exact derivatives (the lagrangian module's)."""

    def acceleration_derivatives(self, q, qd, tau):
        from crossval.lagrangian import derivatives as D

        d = D.acceleration_derivatives(q, qd, tau, PAPER)
        return {"dqdd_dq": d.dqdd_dq, "dqdd_dqd": d.dqdd_dqd, "dqdd_dtau": d.dqdd_dtau}

    def mass_matrix_derivative(self, q):
        from crossval.lagrangian import derivatives as D

        return D.mass_matrix_derivative(q, PAPER)


class _Scaled(_Exact):
    """dqdd/dtau 1 % too large, dM 1 % too small: a relative error of 1e-2 each."""

    def acceleration_derivatives(self, q, qd, tau):
        out = super().acceleration_derivatives(q, qd, tau)
        return {**out, "dqdd_dtau": 1.01 * out["dqdd_dtau"]}

    def mass_matrix_derivative(self, q):
        return 0.99 * super().mass_matrix_derivative(q)


def test_the_oracle_grades_a_wrong_submission_on_the_tiers():
    acc = oracle.run_derivative_check(_Scaled(), "derivatives:acceleration", quick=True)
    # the oracle's measure scales by the block's largest reference entries: a 1 % scaling of
    # one block reads between 0.5 % and 1 %
    assert acc.status == "fail" and 5e-3 < acc.value <= 1e-2 + 1e-12
    assert acc.details["grade"] == "qualitative" and acc.note == "grade qualitative"
    assert acc.details["n_configurations"] == len(oracle_reference.configurations(True))
    assert acc.details["torque_seed"] == 20164 and acc.seconds > 0
    loose = oracle.run_derivative_check(_Scaled(), "derivatives:acceleration", quick=True,
                                        tier="qualitative")
    assert loose.status == "pass" and loose.tolerance == 1e-1
    mass = oracle.run_derivative_check(_Scaled(), "derivatives:mass_matrix", quick=True)
    assert mass.status == "fail" and abs(mass.value - 1e-2) <= 1e-9
    assert mass.details["grade"] == "qualitative"
    good = oracle.run_derivative_check(_Exact(), "derivatives:mass_matrix", quick=True)
    assert good.status == "pass" and good.value <= 1e-12 and good.details["grade"] == "exact"


def test_the_oracles_one_line_failures_and_skip():
    class Wrong:
        def acceleration_derivatives(self, q, qd, tau):
            return {"dqdd_dq": np.zeros((9, 9)), "dqdd_dqd": np.zeros((9, 9)),
                    "dqdd_dtau": np.zeros((4, 9))}

        def mass_matrix_derivative(self, q):
            return np.zeros((9, 9))

    acc = oracle.run_derivative_check(Wrong(), "derivatives:acceleration", quick=True)
    assert acc.status == "fail" and acc.value == math.inf
    assert acc.note == ("acceleration_derivatives raised ValueError: dqdd_dtau has shape (4, 9), "
                        "expected (9, 4) (transposed? row = the acceleration component)")
    first = oracle_reference.configurations(True)[0]
    assert (acc.name, acc.tolerance, acc.tolerance_name, acc.quantity, acc.where) == (
        "derivatives:acceleration", 1e-7, "oracle_tier_exact", "acceleration_derivatives",
        f"config {first.name!r} ({first.note})")
    assert 0 < acc.seconds < 60
    loose = oracle.run_derivative_check(Wrong(), "derivatives:acceleration", quick=True,
                                        tier="contact")
    assert (loose.tolerance, loose.tolerance_name) == (1e-3, "oracle_tier_contact")
    mass = oracle.run_derivative_check(Wrong(), "derivatives:mass_matrix", quick=True)
    assert mass.note == ("mass_matrix_derivative raised ValueError: returned shape (9, 9) "
                         "(expected (9, 9, 9), finite)")
    skip = oracle.run_derivative_check(object(), "derivatives:mass_matrix")
    assert skip.status == "skip" and skip.note == "the implementation has no mass_matrix_derivative()"
    with pytest.raises(ValueError, match=r"dqdd_dq has NaN or infinity"):
        oracle._blocks({"dqdd_dq": np.full((9, 9), np.nan)})
    with pytest.raises(ValueError, match=r"^dqdd_dq has shape \(9, 8\), expected \(9, 9\)$"):
        oracle._blocks({"dqdd_dq": np.zeros((9, 8))})
    assert oracle.ORACLE.names() == ["derivatives:acceleration", "derivatives:mass_matrix"]
    assert oracle.ORACLE.required("derivatives:mass_matrix") == ("mass_matrix_derivative",)


def test_a_derivatives_file_is_read_checked_or_refused(tmp_path):
    path = oracle.write_derivatives_file(_Scaled(), tmp_path / "d.json", quick=True)
    doc = json.loads(path.read_text())
    assert doc["params"]["name"] == "paper"
    assert [r["name"] for r in doc["derivatives"]] == [c.name for c in
                                                       oracle_reference.configurations(True)]
    checks = oracle.derivatives_file_checks(path)
    assert [c.status for c in checks] == ["fail", "fail"]
    assert all(5e-3 < c.value <= 1e-2 + 1e-12 for c in checks)
    assert checks[0].where.endswith(" (d.json)")
    for r in doc["derivatives"]:
        del r["dM"]
    path.write_text(json.dumps(doc))
    checks = oracle.derivatives_file_checks(path)
    assert checks[1].status == "skip" and checks[1].note == "'dM' not in every configuration"
    with pytest.raises(DataFileError) as e:
        oracle.read_derivatives_json(path, "prototype")
    assert "the file is for robot 'paper', checked against robot 'prototype'" in str(e.value)
    assert len(oracle.read_derivatives_json(path, "paper")) == len(doc["derivatives"])
    doc["derivatives"][0]["q"][1] = 0.0
    path.write_text(json.dumps(doc))
    with pytest.raises(DataFileError) as e:
        oracle.read_derivatives_json(path)
    assert str(e.value) == f"{path}: row 0 (derivatives[0]), column q: theta = 0 is at gimbal lock"
    del doc["derivatives"][0]["tau"]
    path.write_text(json.dumps(doc))
    with pytest.raises(DataFileError, match="tau.*missing field|missing field"):
        oracle.read_derivatives_json(path)
    class AccelerationOnly:
        def acceleration_derivatives(self, q, qd, tau):
            return _Exact().acceleration_derivatives(q, qd, tau)

    every = oracle.write_derivatives_file(AccelerationOnly(), tmp_path / "e.json")
    rows = json.loads(every.read_text())["derivatives"]
    assert len(rows) == len(oracle_reference.configurations(False)) and "dM" not in rows[0]
    want = oracle.torques(oracle_reference.configurations(False))
    assert all(np.array_equal(r["tau"], t) for r, t in zip(rows, want))
    path.write_text(json.dumps({"derivatives": []}))
    with pytest.raises(DataFileError, match="expected an object with a non-empty list"):
        oracle.read_derivatives_json(path)


def test_the_recorded_section_grades_the_record_by_the_lqr_rows(tmp_path):
    study = fake_lqr_study()
    path = tmp_path / "lqr.json"
    record = {"date": "D", "command": "C", "machine": "M", "commit": "abc", "robot": "paper",
              "study": study}
    path.write_text(json.dumps(record))
    got = parts.recorded_section("paper", path)
    assert (got["date"], got["machine"], got["commit"], got["command"], got["failed"]) == (
        "D", "M", "abc", "C", 0)
    assert got["matrix"]["plants"] == ["pinocchio"]
    assert [r["designer"] for r in got["matrix"]["rows"]] == list(study["designs"])
    cell = got["matrix"]["rows"][0]["cells"][0]
    assert cell["severity"] in ("pass", "near") and cell["time_to_stop"] == "1.9"
    assert {k["quantity"] for k in cell["checks"]} == {"lqr_closed_loop_decay",
                                                       "lqr_closed_loop_linear",
                                                       "lqr_closed_loop_stop_time"}
    bound = tolerance("lqr_closed_loop_decay", "*").bound
    study["matrix"]["lagrangian/exact"]["pinocchio"]["decay_error"] = 1.5 * bound
    study["matrix"]["pinocchio/derivatives"]["pinocchio"]["decay_error"] = 2.0 * bound
    path.write_text(json.dumps(record))
    bad = parts.recorded_section("paper", path)
    assert bad["failed"] == 2 and bad["matrix"]["rows"][0]["cells"][0]["severity"] == "fail"
    del record["date"], record["machine"], record["commit"], record["command"]
    path.write_text(json.dumps(record))
    assert [parts.recorded_section("paper", path)[k] for k in ("date", "machine", "commit",
                                                                "command")] == ["?"] * 4
    results = _results([], lqr=study)
    results["params"] = {"name": "paper"}
    assert parts.lqr_section(results)["recorded"] == parts.recorded_section("paper")
    assert parts.LQR_RECORD.name == "lqr_matrix.json" and parts.LQR_RECORD.parent.name == \
        "benchmarks"


def test_the_oracle_part_passes_its_tier_and_robot_through(tmp_path):
    from crossval.errors import ParameterError

    o = oracle.ORACLE
    assert o.option == "derivatives" and [f.kind for f in o.formats] == ["derivatives"]
    assert o.formats[0].json_key == "derivatives"
    assert o.public() == {"write_derivatives_file": oracle.write_derivatives_file}
    got = o.run(_Scaled(), "derivatives:mass_matrix", True, tier="qualitative")
    assert got.status == "pass" and got.tolerance == 1e-1
    assert o.run(_Scaled(), "derivatives:mass_matrix", True).status == "fail"
    full = o.run(_Exact(), "derivatives:mass_matrix")  # quick=False: every configuration
    assert full.status == "pass" and full.details["n_configurations"] == len(
        oracle_reference.configurations(False)) > len(oracle_reference.configurations(True))
    # the robot is passed on: the paper robot's exact derivatives are wrong for a damped one
    assert o.run(_Exact(), "derivatives:acceleration", True).status == "pass"
    assert o.run(_Exact(), "derivatives:acceleration", True, params=DAMPED).status == "fail"
    with pytest.raises(ParameterError, match="tier 'nope': expected one of"):
        oracle.run_derivative_check(_Exact(), "derivatives:acceleration", True, tier="nope")
    path = oracle.write_derivatives_file(_Scaled(), tmp_path / "d.json", quick=True)
    checked = o.check_file("derivatives", path, tier="qualitative")
    assert checked.implementation == str(path) and checked.robot == "paper"
    assert [c.status for c in checked.checks] == ["pass", "pass"]
    with pytest.raises(ParameterError, match="tier 'nope'"):
        oracle.derivatives_file_checks(path, tier="nope")
    from crossval.foundations.params import PROTOTYPE

    doc = json.loads(path.read_text())
    doc["params"]["name"] = "prototype"
    path.write_text(json.dumps(doc))
    proto = o.check_file("derivatives", path, params=PROTOTYPE)
    assert proto.robot == "prototype" and proto.checks[0].status == "fail"
    c = oracle_reference.configurations(True)[0]
    assert oracle._label(c) == f"config {c.name!r} ({c.note})"
    acc = oracle.run_derivative_check(_Scaled(), "derivatives:acceleration", quick=True)
    assert acc.where.startswith("config '") and acc.details["worst_config"] in acc.where
    assert acc.diagnosis  # a failure is diagnosed
    taus = oracle.torques(oracle_reference.configurations(True))
    assert acc.details["torques"] == {c.name: [float(v) for v in t] for c, t in zip(
        oracle_reference.configurations(True), taus)}


def test_the_exports_reference_entry_is_the_exact_derivatives():
    from crossval.lagrangian import derivatives as D

    e = oracle.reference_entry(Q, QD, TAU)
    assert e["tau"] == list(TAU)
    assert measure.rel(e["qdd"], L.accelerations(Q, QD, TAU, PAPER)) <= 1e-12
    fd = _fd_blocks(Q, QD, TAU, PAPER)
    for key, block in (("dqdd_dq", "dqdd_dq"), ("dqdd_dqd", "dqdd_dqd"),
                       ("dqdd_dtau", "dqdd_dtau"), ("dM", "dM_dq")):
        assert measure.rel(e[key], fd[block]) <= 1e-6, key
    assert np.asarray(e["dM"]).shape == (9, 9, 9)
    heavy = dataclasses.replace(DAMPED, m=2 * PAPER.m)
    other = oracle.reference_entry(Q, QD, TAU, heavy)
    fd_heavy = _fd_blocks(Q, QD, TAU, heavy)
    assert measure.rel(other["dqdd_dqd"], fd_heavy["dqdd_dqd"]) <= 1e-6
    assert measure.rel(other["dM"], fd_heavy["dM_dq"]) <= 1e-6
    assert measure.rel(other["dM"], fd["dM_dq"]) > 1e-3
    assert D.mass_matrix_derivative(Q).shape == (9, 9, 9)


def test_unusable_derivatives_files_are_one_line_naming_row_and_field(tmp_path):
    p = tmp_path / "f.json"
    p.write_text("{")
    with pytest.raises(DataFileError, match=r"f.json: row 1, column 2: not valid JSON \("):
        oracle.read_derivatives_json(p)
    with pytest.raises(DataFileError, match=r"absent.json: cannot read the file \("):
        oracle.read_derivatives_json(tmp_path / "absent.json")
    p.write_bytes(b"\xff\xfe{")
    with pytest.raises(DataFileError, match=r"cannot read the file \(not UTF-8 text\)"):
        oracle.read_derivatives_json(p)
    cases = [
        ({"configurations": [3]}, "row 0 (configurations[0]): expected an object"),
        ({"configurations": [{"q": [0] * 9}]},
         "row 0 (configurations[0]), column derivatives: missing field (an object with tau, "
         "dqdd_dq, dqdd_dqd, dqdd_dtau)"),
        ({"derivatives": [5]}, "row 0 (derivatives[0]): expected an object"),
        ({"derivatives": {"a": 1}}, "column derivatives: expected an object with a non-empty "
                                    "list 'derivatives' (or an export's 'configurations' with "
                                    "their 'derivatives')"),
        ({"configurations": []}, "column derivatives: expected an object with a non-empty "
                                 "list 'derivatives' (or an export's 'configurations' with "
                                 "their 'derivatives')"),
        ({"derivatives": [{"q": [0.1] * 9}]}, "row 0 (derivatives[0]), column qd: missing field"),
        ({"derivatives": [{"q": [0.1] * 8, "qd": [0] * 9}]},
         "row 0 (derivatives[0]), column q: "),
        ({"params": {"name": "paper"}, "derivatives": [{"q": [0.1] * 9}]},
         "row 0 (derivatives[0]), column qd: missing field"),
    ]
    for doc, message in cases:
        p.write_text(json.dumps(doc))
        with pytest.raises(DataFileError) as e:
            oracle.read_derivatives_json(p, "paper")
        assert str(e.value).startswith(f"{p}: {message}"), (doc, str(e.value))
    p.write_text(json.dumps([1, 2]))
    with pytest.raises(DataFileError) as e:
        oracle.read_derivatives_json(p)
    assert str(e.value).startswith(f"{p}: column derivatives: expected an object")
    p.write_text(json.dumps({"params": {"name": "paper"}, "derivatives": [{}]}))
    with pytest.raises(DataFileError) as e:
        oracle.read_derivatives_json(p, "prototype")
    assert str(e.value) == (f"{p}: column params: the file is for robot 'paper', checked "
                            "against robot 'prototype' (give its parameter file: --params "
                            "FILE.toml)")
    # an export's configurations: the entry reads the configuration's name, q and qd
    ref = oracle.reference_entry(Q, QD, TAU)
    p.write_text(json.dumps({"params": "not an object", "configurations": [
        {"name": "c0", "q": list(Q), "qd": list(QD), "derivatives": ref},
        {"q": list(Q), "qd": list(QD), "derivatives": ref}]}))
    got = oracle.read_derivatives_json(p, "prototype")
    assert [g["name"] for g in got] == ["c0", "#1"]
    assert np.array_equal(got[0]["q"], Q) and np.array_equal(got[1]["tau"], TAU)
    assert got[0]["dM"].shape == (9, 9, 9)
    p.write_text(json.dumps({"derivatives": [{k: v for k, v in ref.items() if k != "dM"}
                                             | {"q": list(Q), "qd": list(QD)}]}))
    one = oracle.read_derivatives_json(p)
    assert one[0]["name"] == "0" and "dM" not in one[0]
    checks = oracle.derivatives_file_checks(p)
    assert checks[0].status == "pass" and checks[0].value <= 1e-12
    assert checks[0].where.endswith("(f.json)") and "row 0" in checks[0].where


def test_a_failing_case_is_error_rows_and_a_late_one_timeout_rows():
    at_lock = sweep.DerivativesCase(seed=1, q=(0.3, 0.0, -0.4, 0.05, -0.02, 0.7, -1.2, 0.4, 2.0),
                                    qd=(0.1,) * 9, tau=(0.0,) * 4)
    rows = sweep.run_derivatives_case(at_lock, ("pinocchio", "mujoco"))
    assert [(r["engine"], r["status"]) for r in rows] == [
        ("lagrangian", "error"), ("pinocchio", "error"), ("mujoco", "skipped")]
    assert all(r["message"].startswith("SingularConfiguration: ") and "gimbal lock" in
               r["message"] for r in rows[:2])
    # a 0.1 ms deadline fires while the models run (a watchdog thread: in the reference's
    # complex steps, or in the engine's blocks when the thread gets its turn late): the model
    # it fired in and every one after are timeout rows
    for rows in (sweep.run_derivatives_case(_case(), ("pinocchio",), timeout=1e-4),
                 sweep.PART.run_case(_case(), ("pinocchio",), timeout=1e-4),
                 sweep.run_derivatives_task(_case(), ("pinocchio",), timeout=1e-4)["rows"]):
        status = [r["status"] for r in rows]
        assert status in (["timeout", "timeout"], ["pass", "timeout"]), status
        first = status.index("timeout")
        assert rows[first]["message"] == ("CaseTimeout: case over 0.0001 s (in "
                                          f"{('lagrangian', 'pinocchio')[first]})")


def test_the_lqr_job_designs_on_the_models_it_is_given():
    import time

    t0 = time.perf_counter()
    out = run.lqr_job(("lagrangian",), PAPER)
    wall = time.perf_counter() - t0
    assert list(out["designs"]) == ["lagrangian/exact"] and list(out["matrix"]) == [
        "lagrangian/exact"]
    assert 0 < out["wall_time_s"] <= wall
