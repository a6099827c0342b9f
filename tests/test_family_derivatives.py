"""The derivatives check family (crossval/families/derivatives/): registered, its checks in a
real quick run with their grades, its report section showing the numbers of results.json, its
sweep cases rebuilt from their seeds, its finding's verdict turned by planted failures, and the
other families' numbers unchanged by it.

Independent expectations: central finite differences of the model's own accelerations
(crossval.lagrangian.accelerations) and tests/test_derivatives.py's complex step (a separate
implementation) for the blocks the family compares; a linear system built in the test whose
eigenvalues are known for the rocking frequency; the rolling constraint written here,
v = omega x (R e_z), for the sweep's velocities; the documented seeded draws.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.checks.results import CheckResult
from crossval.checks.tolerances import tolerance
from crossval.engines import derivatives_ as ED
from crossval.families import registry
from crossval.families.common.format import fmt
from crossval.families.derivatives import findings, measure, report, run, sweep
from crossval.foundations.conventions import euler_rates_to_world_omega_matrix
from crossval.foundations.params import PAPER
from crossval.grading import reference as oracle_reference
from crossval.report import builder
from crossval.studies import findings as all_findings
from tests.lqr_studies import fake_lqr_study
from tests.test_run import _Tables

#: One xdist worker runs this module's tests with test_run.py's (they share the quick run).
pytestmark = pytest.mark.xdist_group("report")
SEED = 20161


def _ours(results: dict) -> list[dict]:
    return [c for c in results["checks"] if c["area"] == "derivatives"]


def _fail(r: dict, c: dict) -> None:
    """Plant a failure in check ``c`` as the run writes one (value ten times its bound)."""
    new = CheckResult(**{**{k: c[k] for k in ("area", "quantity", "engine", "where", "bound",
                                              "reason", "expect_above", "details")},
                         "value": 10 * c["bound"]}).as_dict()
    c.clear()
    c.update(new)
    r["summary"]["total"]["failed"] += 1


# -- registration ----------------------------------------------------------------------------------
def test_the_family_is_registered_with_every_part_after_the_closed_loop():
    names = [f.name for f in registry.builtin()]
    assert names.index("derivatives") == names.index("closed_loop") + 1
    fam = registry.family("derivatives")
    assert all(getattr(fam, p) is not None for p in ("run", "sweep", "oracle", "report",
                                                      "findings"))
    assert fam.sweep.option == "derivatives" and fam.report.anchor == "derivatives"


# -- the run -----------------------------------------------------------------------------------------
def test_quick_run_has_every_check_with_its_row_and_grade(quick_report):
    """One check per (model with derivatives, block) and per (model, rocking case), each with
    the bound of its documented row, graded, passing, its value the worst over the states."""
    results, _ = quick_report
    ours = _ours(results)
    der = results["derivatives"]
    ref = next(e for e, v in results["engines"].items() if v["kind"] == "reference")
    engines = [e for e in results["options"]["engines"] if e in ED.DERIVATIVES]
    assert set(der["models"]) == {ref, *engines} and len(engines) == 2
    assert set(der["not_run"]) == set(results["options"]["engines"]) - set(engines)
    n = len(oracle_reference.configurations(quick=True))
    assert [s["name"] for s in der["states"]] == [c.name for c in
                                                   oracle_reference.configurations(quick=True)]
    # the oracle's documented torques, written out here: one standard normal draw of four per
    # configuration of the full set, in order, times a bob's gravity torque m g r_p
    rng = np.random.default_rng(20164)
    tau = [PAPER.m * PAPER.g * PAPER.r_p * rng.normal(size=4)
           for _ in oracle_reference.CONFIGURATIONS][:n]
    assert np.array_equal([s["tau"] for s in der["states"]], tau)
    assert der["torque_seed"] == 20164
    bounds = {ref: 1e-12, "pinocchio": 1e-10, "drake": 1e-12}  # the rows' documented bounds
    for m in der["models"]:
        blocks = [c for c in ours if c["engine"] == m
                  and c["quantity"] in (run.COMPLEX_STEP_ROW, run.ENGINE_ROW)]
        assert [c["where"] for c in blocks] == [f"{lab}, {n} reference configurations"
                                                for lab in ("dqdd/dq", "dqdd/dqd", "dqdd/dtau",
                                                            "dM/dq", "dh/dq", "dh/dqd")]
        for c, e in zip(blocks, der["models"][m]["errors"].values(), strict=True):
            assert c["bound"] == bounds[m] and c["passed"] and c["grade"] == "exact"
            assert c["value"] == e["value"] == max(e["values"].values()) > 0
            assert set(e["values"]) == {s["name"] for s in der["states"]}
        rock = [c for c in ours if c["engine"] == m and c["quantity"] == run.ROCKING_QUANTITY]
        assert [c["where"].split(":")[0] for c in rock] == ["rocking_1", "rocking_2"]
        for c in rock:
            case = c["where"].split(":")[0]
            assert c["bound"] == tolerance("known_answer", m, case).bound and c["passed"]
            assert c["grade"] == "exact"


def test_the_run_errors_are_the_blocks_against_independent_derivatives(quick_report):
    """At one reference state, the errors the run reports per block are those of the blocks the
    test recomputes: the exact ones against tests/test_derivatives.py's complex step (its own
    implementation), which central differences of the model's accelerations confirm."""
    from tests import test_derivatives as td

    results, _ = quick_report
    der = results["derivatives"]
    ref = next(e for e, v in results["engines"].items() if v["kind"] == "reference")
    c = oracle_reference.configurations(quick=True)[2]  # pendulums_zero: a generic state
    q, qd = np.array(c.q), np.array(c.qd)
    tau = np.array(der["states"][2]["tau"])
    independent = td.complex_step_errors(q, qd, tau, PAPER, "corrected", False)
    got = der["models"][ref]["errors"]
    for block, theirs in (("dqdd_dq", "dqdd_dq"), ("dqdd_dqd", "dqdd_dqd"),
                          ("dqdd_dtau", "dqdd_dtau"), ("dM_dq", "dM"), ("dh_dq", "dh_dq"),
                          ("dh_dqd", "dh_dqd")):
        mine = got[block]["values"][c.name]
        assert mine <= 1e-13 and independent[theirs] <= 1e-13, (block, mine, independent[theirs])
    h = 1e-6
    fd = np.array([(L.accelerations(q + h * e, qd, tau) - L.accelerations(q - h * e, qd, tau))
                   / (2 * h) for e in np.eye(9)]).T
    blocks = measure.complex_step_blocks(q, qd, tau, PAPER)
    assert measure.rel(blocks["dqdd_dq"], fd) < 1e-7


def test_a_planted_derivative_mistake_fails_its_check(monkeypatch):
    """Negative controls: an engine's dqdd/dq transposed, and the exact model's dh/dq with one
    term dropped (the gravity part, dG/dq), each fail their block's check, and only it."""
    real = measure.engine_blocks

    def transposed(adapter, q, qd, tau):
        out = dict(real(adapter, q, qd, tau))
        out["dqdd_dq"] = out["dqdd_dq"].T
        return out

    monkeypatch.setattr(measure, "engine_blocks", transposed)
    out = run.engine_job("pinocchio", PAPER, True)
    failed = {c.where.split(",")[0] for c in run.block_checks(out) if not c.passed}
    assert failed == {"dqdd/dq"}
    monkeypatch.setattr(measure, "engine_blocks", real)
    exact_blocks = measure.exact_blocks

    def dropped(q, qd, tau, params, variant="corrected"):
        out = dict(exact_blocks(q, qd, tau, params, variant))
        G = lambda x: L.gravity(x, params)  # noqa: E731
        dG = np.array([(G(q + 1e-6 * e) - G(q - 1e-6 * e)) / 2e-6 for e in np.eye(9)]).T
        out["dh_dq"] = out["dh_dq"] - dG
        return out

    monkeypatch.setattr(measure, "exact_blocks", dropped)
    out = run.reference_job("lagrangian", PAPER, True)
    failed = {c.where.split(",")[0] for c in run.block_checks(out) if not c.passed}
    assert failed == {"dh/dq"}


def _rocking_system(q0, w_x: float, w_y: float) -> np.ndarray:
    """A_x (18, 18) = [[0, I], [K, 0]] whose modes are: the shell turning about world x at
    w_x, about world y at w_y (Euler-angle rates E_W^-1 e_x, E_W^-1 e_y), everything else
    neutral (K u = 0)."""
    E_inv = np.linalg.inv(euler_rates_to_world_omega_matrix(q0[0], q0[1]))
    U = np.eye(9)
    U[:3, 0], U[:3, 1] = E_inv[:, 0], E_inv[:, 1]
    U[:3, 2] = np.cross(U[:3, 0], U[:3, 1])
    K = U @ np.diag([-w_x ** 2, -w_y ** 2] + [0.0] * 7) @ np.linalg.inv(U)
    A = np.zeros((18, 18))
    A[:9, 9:] = np.eye(9)
    A[9:, :9] = K
    return A


def test_rocking_frequency_reads_the_mode_about_world_x():
    """A system built here with known modes: the frequency about world x is read whichever of
    the two pairs is faster; a growing mode, a missing pair or a third pair is not a rocking."""
    q0 = np.array([math.pi, 2.186, -math.pi / 2, 0, 0, 0, math.pi, -2.09, 2.09])
    for w_x, w_y in ((2.0, 1.5), (1.5, 2.0)):
        got = measure.rocking_frequency(_rocking_system(q0, w_x, w_y), q0, w_x, PAPER)
        assert abs(got["omega"] - w_x) <= 1e-12 * w_x and got["error"] <= 1e-12, got
        assert got["problem"] == ""
    wrong = measure.rocking_frequency(_rocking_system(q0, 2.0, 1.5), q0, 2.0 * 1.01, PAPER)
    assert math.isclose(wrong["error"], 0.01 / 1.01, rel_tol=1e-9)
    grow = _rocking_system(q0, 2.0, 1.5)
    grow[9:, 9:] = 1e-3 * np.eye(9)  # negative damping: the modes grow at 5e-4 / s
    assert measure.rocking_frequency(grow, q0, 2.0, PAPER)["error"] > 2e-4
    one = measure.rocking_frequency(_rocking_system(q0, 2.0, 0.0), q0, 2.0, PAPER)
    assert one["error"] == math.inf and "eigenvalues away from zero" in one["problem"]


# -- the report ------------------------------------------------------------------------------------
def test_report_section_shows_the_numbers_of_the_results(quick_report):
    results, folder = quick_report
    p = _Tables()
    p.feed((folder / "index.html").read_text())
    assert "derivatives" in p.sections
    table = p.tables["derivatives-errors"]
    models = [h.split("against")[0].strip() for h in table[0][1:]]
    assert models == [m for m in results["engines"] if m in results["derivatives"]["models"]]
    checks = {(c["engine"], c["where"].split(",")[0]): c for c in _ours(results)}
    for row in table[1:]:
        for m, cell in zip(models, row[1:], strict=True):
            c = checks[(m, row[0])]
            assert cell.startswith(f"error {fmt(c['value'])}") and f"grade {c['grade']}" in cell
            assert ("pass" if c["passed"] else "FAIL") in cell
    rock = {(c["engine"], c["where"].split(":")[0]): c for c in _ours(results)
            if c["quantity"] == run.ROCKING_QUANTITY}
    rows = p.tables["derivatives-rocking-table"][1:]
    assert len(rows) == len(rock)  # a quick run has no transition eigenvalues
    for model, case, omega, expected, value, bound, grade, verdict in rows:
        c = rock[(model, case)]
        assert omega == fmt(c["details"]["omega"]) and expected == fmt(c["details"]["expected"])
        assert value == fmt(c["value"]) and bound == f"<= {fmt(c['bound'])}"
        assert grade == c["grade"] and verdict == "pass"


def test_the_section_and_verdict_follow_a_planted_failure(quick_report):
    results = copy.deepcopy(quick_report[0])
    c = next(c for c in _ours(results) if c["engine"] == "drake" and "dM/dq" in c["where"])
    _fail(results, c)
    data = report.section(results)
    cell = data["errors"]["rows"][3]["cells"][[m["model"] for m in data["errors"]["models"]]
                                              .index("drake")]
    assert cell["verdict"] == "FAIL" and cell["severity"] == "fail"
    assert data["counts"]["failed"] == 1
    assert "failing: derivatives (drake)" in report.verdict(results)


def test_transition_table_shows_each_contact_engines_comparisons(quick_report):
    """A quick run compares each contact engine's transition Jacobians over 100 steps from the
    rolling state, A and B, against its own transition_horizon row; the table shows the
    checks' numbers."""
    results, folder = quick_report
    p = _Tables()
    p.feed((folder / "index.html").read_text())
    trans = {(c["engine"], c["details"]["matrix"]): c for c in _ours(results)
             if c["quantity"] == "transition_horizon"}
    contact = [e for e in results["options"]["engines"]
               if results["engines"][e]["kind"] == "contact"]
    assert set(trans) == {(e, m) for e in contact for m in ("A", "B")}
    rows = p.tables["derivatives-transition-table"][1:]
    assert len(rows) == len(trans)
    for engine, state, interval, matrix, _, value, bound, grade, verdict in rows:
        c = trans[(engine, matrix)]
        assert state == "rolling" and interval == "100 steps (0.01 s)"
        assert c["bound"] == tolerance("transition_horizon", engine).bound and c["passed"]
        assert (value, bound, grade, verdict) == (fmt(c["value"]), f"<= {fmt(c['bound'])}",
                                                  c["grade"], "pass")


def test_lqr_section_shows_the_studys_gains_and_matrix():
    """The LQR tables from a study and its checks (planted numbers, distinct per design and
    plant: a number shown under another design's or plant's name shows)."""
    designs = {"lagrangian/exact": {"model": "lagrangian", "how": "exact", "spectral_radius": 0.9,
                                    "slowest_rate": -1.25, "gain_difference": None},
               "pinocchio/derivatives": {"model": "pinocchio", "how": "derivatives",
                                         "spectral_radius": 0.91, "slowest_rate": -1.5,
                                         "gain_difference": {"total": 2.5e-13, "shell": 3.5e-13}}}
    entry = lambda t: {"time_to_stop": t, "peak_torque": 10 * t, "final_speed": t / 100,  # noqa: E731
                       "final_position": [t, -t]}
    study = {"period": 0.02, "horizon": 2.5, "push": 0.2, "states": 12, "pbh_margin": 0.01,
             "reference": "lagrangian/exact", "designs": designs,
             "matrix": {"lagrangian/exact": {"pinocchio": entry(1.5), "mujoco": entry(math.inf)},
                        "pinocchio/derivatives": {"pinocchio": entry(1.75)}},
             "not_designed": {}, "not_run": {"pybullet": "planted"}}

    def chk(q, engine, where, value, bound=1.0):
        return {"area": "derivatives", "quantity": q, "engine": engine, "where": where,
                "value": value, "bound": bound, "expect_above": False, "passed": value <= bound,
                "severity": "pass" if value <= bound else "fail", "reason": "r", "grade": "g"}

    checks = [chk("lqr_gains", "pinocchio", "LQR gains of pinocchio/derivatives against "
                  "lagrangian/exact", 2.5e-13, 1e-9)]
    for label, d in designs.items():
        checks.append(chk("lqr_closed_loop_radius", d["model"], f"{label}'s gains on the exact "
                          "model", d["spectral_radius"]))
    for label, row in study["matrix"].items():
        for plant, m in row.items():
            where = f"{label}'s LQR on {plant}, pushed at 0.2 R/s"
            stopped = 0.0 if math.isfinite(m["time_to_stop"]) else 1.0
            checks += [chk("lqr_closed_loop_decay", plant, where, m["time_to_stop"] / 1e3),
                       chk("lqr_closed_loop_linear", plant, where, m["time_to_stop"] / 1e4),
                       chk("lqr_closed_loop_stopped", plant, where, stopped, 0.0)]
    from crossval.families.derivatives import parts

    data = parts.lqr_section({"derivatives": {"lqr": study}, "checks": checks})
    gains = {r["designer"]: r for r in data["gains"]}
    assert gains["lagrangian/exact"]["gain"] is None
    assert gains["pinocchio/derivatives"]["gain"]["value"] == "2.50e-13"
    assert gains["pinocchio/derivatives"]["blocks"] == ["2.50e-13", "3.50e-13"]
    assert gains["pinocchio/derivatives"]["exact_radius"]["value"] == "0.91"
    assert data["matrix"]["plants"] == ["pinocchio", "mujoco"]
    exact, pin = data["matrix"]["rows"]
    assert exact["cells"][0]["time_to_stop"] == "1.5" and exact["cells"][0]["severity"] == "pass"
    assert [k["value"] for k in exact["cells"][0]["checks"]] == ["0.0015", "1.50e-04", "0"]
    assert exact["cells"][1]["time_to_stop"] == "not stopped"
    assert exact["cells"][1]["severity"] == "fail"  # stopped: 1 > 0
    assert pin["cells"] == [pin["cells"][0], None] and pin["cells"][0]["peak_torque"] == "17.5"
    assert data["not_run"] == [{"what": "pybullet", "why": "planted"}]


def test_collect_files_every_part_and_the_report_shows_them(quick_report):
    """A full run's plan (an engine's parts in one job, the LQR study) and collect with every
    part's output: the transition rows become checks against the rows they name, the locked
    map's rocking joins the rocking table, an engine without transitions is named, the LQR
    study's checks are made; the page renders each part."""
    from crossval.families.base import RunContext
    from crossval.studies.run import RunOptions

    results = copy.deepcopy(quick_report[0])
    ref = next(e for e, v in results["engines"].items() if v["kind"] == "reference")
    engines = tuple(results["options"]["engines"])
    ctx = RunContext(RunOptions(), PAPER, engines, ref)
    plan = run.PART.plan(ctx)
    assert [j.key for j in plan.jobs] == [("derivatives", ref), *[("engine", e) for e in engines],
                                          ("lqr",)]
    ref_out = run.reference_job(ref, PAPER, True)
    row = {"name": "transition rolling horizon A", "quantity": "transition_horizon",
           "engine": "mujoco", "case": "*", "value": 5e-8,
           "bound_row": ["transition_horizon", "mujoco", "*"], "state": "rolling",
           "steps": 100, "duration_s": 0.01, "method": "central differences", "eps": 1e-5,
           "matrix": "A"}
    eig = tolerance("transition_eigenvalues", "mujoco", "rocking_1")
    rock = {**row, "name": "rocking eigenvalue rocking_1", "quantity": "transition_eigenvalues",
            "case": "rocking_1", "value": 6e-8, "omega": 2.0, "expected": 2.0,
            "bound_row": [eig.quantity, eig.engine, eig.case], "state": "locked rest"}
    outputs = {("derivatives", ref): ref_out,
               ("engine", "pinocchio"): {"derivatives": {**ref_out, "model": "pinocchio",
                                                         "row": run.ENGINE_ROW},
                                         "transition": None},
               ("engine", "mujoco"): {"derivatives": None,
                                      "transition": {"rows": [row, rock], "wall_time_s": 0.1}},
               ("engine", "pybullet"): {"derivatives": None,
                                        "transition": {"not_run": "planted: no transitions"}},
               ("lqr",): fake_lqr_study(ref)}
    got = run.PART.collect(ctx, plan, outputs, [])
    der = got.data["derivatives"]
    by = {(c.engine, c.quantity): c for c in got.checks}
    assert by[("mujoco", "transition_horizon")].bound == tolerance("transition_horizon",
                                                                   "mujoco").bound
    assert by[("mujoco", "transition_eigenvalues")].bound == eig.bound
    assert der["rocking"]["mujoco (100-step map)"]["cases"]["rocking_1"]["error"] == 6e-8
    assert der["transition_not_run"] == {"pybullet": "planted: no transitions"}
    assert by[("pinocchio", "lqr_gains")].value == pytest.approx(1e-13, rel=1e-2)
    assert der["parts_not_run"] == {}
    results["derivatives"] = der
    results["checks"] = [c for c in results["checks"] if c["area"] != "derivatives"] + [
        c.as_dict() for c in got.checks]
    page = builder.build_html(results)
    p = _Tables()
    p.feed(page)
    assert [r[0] for r in p.tables["derivatives-transition-table"][1:]] == ["mujoco"]
    assert "pybullet: NOT RUN (not a pass): planted: no transitions" in page
    assert any(r[0] == "mujoco (100-step map)" for r in p.tables["derivatives-rocking-table"])
    gains = p.tables["derivatives-lqr-gains"]
    assert gains[2][0] == "pinocchio/derivatives" and "pass" in gains[2][-2]
    assert p.tables["derivatives-lqr-matrix"][1][1].startswith("stops at 1.9 s")


# -- the finding -----------------------------------------------------------------------------------
def _finding(r: dict) -> dict:
    (f,) = [f for f in all_findings.collect(r) if f["id"] == "derivatives"]
    return f


def test_the_finding_turns_on_each_of_its_checks_and_only_on_them(quick_report):
    results = copy.deepcopy(quick_report[0])
    before = _finding(results)
    assert before["verdict"] == findings.HOLDS
    own = [k for k, c in enumerate(results["checks"]) if c["area"] == "derivatives"]
    contact = [e for e in results["options"]["engines"]
               if results["engines"][e]["kind"] == "contact"]
    # 6 blocks and 2 rocking cases per model with derivatives, 2 quick transition comparisons
    # (A and B of the rolling state over the horizon) per contact engine
    assert len(own) == 8 * len(results["derivatives"]["models"]) + 2 * len(contact) == 30
    for k in own:
        r = copy.deepcopy(results)
        c = r["checks"][k]
        _fail(r, c)
        verdict = _finding(r)["verdict"]
        assert verdict.startswith("not shown: 1 derivatives check(s) fail") and (
            f"{c['quantity']} ({c['engine']})" in verdict), verdict
    others = copy.deepcopy(results)
    for c in others["checks"]:
        if c["area"] != "derivatives":
            _fail(others, c)
    assert _finding(others) == before


def test_the_finding_quotes_the_literal_variants_measured_rocking(quick_report):
    """The literal Eq. 22-24's rocking frequencies quoted are the linearization's (recomputed
    here from the literal variant's exact derivatives), below the closed form: the doubled
    pendulum inertia (tests/test_report_truth.py: twice the corrected entries) slows it."""
    results = quick_report[0]
    lit = results["derivatives"]["rocking_paper_literal"]["cases"]
    from crossval.known import cases

    for case, r in lit.items():
        s = cases.setup(case, PAPER, "exact")
        A_x = L.derivatives.linearization(s.runs[0][0], np.zeros(9), params=PAPER,
                                          variant="paper_literal", locked=True)[0]
        lam = np.linalg.eigvals(A_x)
        assert np.min(np.abs(lam.imag - r["omega"])) <= 1e-9 * r["omega"]
        assert r["omega"] < 0.95 * s.expected["omega"]
        assert f"{case} {r['omega']:.4f} rad/s" in _finding(results)["evidence"]


# -- the sweep -------------------------------------------------------------------------------------
def test_sweep_cases_are_their_seeds_and_their_velocities_roll():
    cases = sweep.PART.cases(4, SEED)
    seeds = [int(c.generate_state(1, np.uint64)[0]) >> 1
             for c in np.random.SeedSequence([31, SEED]).spawn(4)]
    assert [c.seed for c in cases] == seeds and [c.index for c in cases] == [0, 1, 2, 3]
    for c in cases:
        assert dataclasses.replace(sweep.PART.case(c.seed), index=c.index) == c
        q, qd = np.array(c.q), np.array(c.qd)
        W = euler_rates_to_world_omega_matrix(q[0], q[1]) @ qd[:3]
        R = c.params.R
        assert abs(qd[3] - R * W[1]) <= 1e-12 and abs(qd[4] + R * W[0]) <= 1e-12
        assert 0.2 <= q[1] <= math.pi - 0.2


def test_sweep_rows_reproduce_by_seed_and_fail_on_a_planted_mistake(monkeypatch):
    case = sweep.PART.cases(3, SEED)[1]
    engines = ("pinocchio", "mujoco")
    rows = sweep.PART.run_case(case, engines)
    again = sweep.PART.run_case(sweep.PART.case(case.seed), engines)
    keep = [k for k in rows[0] if k not in ("wall_s", "case")]
    from crossval.studies.compare import same

    for a, b in zip(rows, again, strict=True):
        assert all(same(a[k], b[k]) for k in keep), [(k, a[k], b[k]) for k in keep
                                                      if not same(a[k], b[k])]
    ref, pin, muj = rows
    assert ref["status"] == pin["status"] == "pass" and muj["status"] == "skipped"
    assert ref["bound_derivatives_complex_step"] == 1e-12 and pin["bound_derivatives"] == 1e-10
    assert pin["derivatives"] == max(pin[f"derivatives_{b}"] for b in measure.BLOCKS)
    assert all(sweep.PART.owns(r) for r in rows) and sweep.PART.owns(case)
    assert sweep.PART.worst_text({**pin, "case": 1})[0] == f"1 (seed {case.seed})"
    real = measure.engine_blocks
    monkeypatch.setattr(measure, "engine_blocks", lambda *a: {
        **real(*a), "dqdd_dtau": 1.001 * real(*a)["dqdd_dtau"]})
    bad = sweep.PART.run_case(case, ("pinocchio",))[1]
    assert bad["status"] == "fail" and bad["derivatives_worst"] == "dqdd/dtau"
    assert math.isclose(bad["derivatives"], 1e-3, rel_tol=1e-6)


# -- the other families ----------------------------------------------------------------------------
def test_the_other_families_numbers_are_unchanged(monkeypatch):
    """A quick one-engine run with and without the family: every difference the comparison
    finds is the family's own (its checks, its section, its area and finding)."""
    from crossval.studies import compare
    from crossval.studies import run as run_module

    opts = dict(engines=("pinocchio",), scenarios=("paper_free",), quick=True, mutations=False)
    with_it = run_module.run_validation(run_module.RunOptions(**opts))
    real = registry.with_part
    monkeypatch.setattr(run_module, "with_part",
                        lambda part: tuple(f for f in real(part) if f.name != "derivatives"))
    monkeypatch.setattr(registry, "with_part", run_module.with_part)
    without = run_module.run_validation(run_module.RunOptions(**opts))
    assert "derivatives" not in without and "derivatives" in with_it
    result = compare.Comparison("results.json")
    compare.compare_results(without, with_it, ("old", "new"), result)
    others = [line for line in result.differences
              if not (line.startswith("check only in NEW (") and (
                  ", derivatives" in line or f", {run.ROCKING_QUANTITY}," in line
                  or ", transition_" in line))
              and line not in ("only in NEW: derivatives", "only in NEW: summary.areas."
                               "derivatives (3 values)")
              and not line.startswith(("only in NEW: derivatives (", "summary.total.passed",
                                       "only in NEW: findings.derivatives"))]
    assert not others, others
    assert len(result.differences) > 3  # the family's checks were there to be told apart


def test_the_report_builds_without_the_familys_results(quick_report):
    results = {k: v for k, v in quick_report[0].items() if k != "derivatives"}
    results["findings"] = [f for f in results["findings"] if f["id"] != "derivatives"]
    assert report.section(results) is None and report.verdict(results) == ""
    assert findings.derivatives_finding(results) is None
    assert 'data-section="derivatives"' not in builder.build_html(results)


def test_the_recorded_full_matrix_is_graded_by_the_runs_checks(tmp_path):
    """The recorded full LQR matrix (benchmarks/lqr_matrix.json's format) is shown with the
    record's date and commit, each entry graded by the LQR rows of the tolerance table: a
    planted entry beyond its bound counts as a failing check of the record; a record of
    another robot is not shown; an unreadable one is one DataFileError line naming it."""
    import json

    from crossval.errors import DataFileError
    from crossval.families.derivatives import parts

    ref = "lagrangian"
    study = fake_lqr_study(ref)
    path = tmp_path / "lqr_matrix.json"
    record = {"date": "D", "command": "C", "machine": "M", "commit": "abc", "robot": "paper",
              "study": study}
    path.write_text(json.dumps(record))
    got = parts.recorded_section("paper", path)
    assert (got["date"], got["commit"], got["failed"]) == ("D", "abc", 0)
    assert got["matrix"]["plants"] == ["pinocchio"]
    cell = got["matrix"]["rows"][0]["cells"][0]
    assert {k["quantity"] for k in cell["checks"]} == {"lqr_closed_loop_decay",
                                                       "lqr_closed_loop_linear",
                                                       "lqr_closed_loop_stop_time"}
    bound = tolerance("lqr_closed_loop_decay", "*").bound
    study["matrix"][f"{ref}/exact"]["pinocchio"]["decay_error"] = 1.5 * bound
    path.write_text(json.dumps(record))
    assert parts.recorded_section("paper", path)["failed"] == 1
    assert parts.recorded_section("prototype", path) is None
    assert parts.recorded_section("paper", tmp_path / "absent.json") is None
    path.write_text('{"study": {}}')
    with pytest.raises(DataFileError, match="lqr_matrix.json: not a recorded LQR study"):
        parts.recorded_section("paper", path)


def test_the_committed_record_is_the_full_matrix_of_every_model():
    """benchmarks/lqr_matrix.json: every design run on every model's plant (the issue's
    matrix), each of its checks within its bound."""
    from crossval.families.derivatives import parts

    got = parts.recorded_section("paper")
    assert got is not None, "benchmarks/lqr_matrix.json is missing"
    record = parts.recorded_study()["study"]
    designers = list(record["designs"])
    plants = got["matrix"]["plants"]
    assert len(designers) >= 6 and len(plants) >= 5
    assert all(set(record["matrix"][d]) == set(plants) for d in designers)
    assert got["failed"] == 0
