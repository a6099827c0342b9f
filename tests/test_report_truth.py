"""What the report says follows from the results it is given: the findings
(crossval/studies/findings.py: each family's findings part) and the figures
(crossval/families/*/figures.py, crossval/families/common/figures.py and
crossval/report/figures.py, their arguments assembled in the families' report parts,
crossval/families/*/report.py, and crossval/report/builder.py).

Findings: starting from a real quick run (the session's ``quick_report``, with the session's
``table1_result`` as its Table 1), a failure is planted in the checks each finding is about
(:data:`ABOUT`, this file's own statement of it, from each finding's text) and in every other
check; the finding's verdict must turn to the failing one for the first and stay as it was for
the second. A planted failure is written as the run writes it: the check's value over its bound
(its ``passed``, ``severity`` and message recomputed by CheckResult) and the same number where
the results hold it twice (a known answer's error, a closed-loop model's difference, a lift-off
time). The figures each finding quotes are compared with numbers read here from other parts of
the results (the checks, the reference's series) or with closed forms.

Figures: each kind of figure is drawn (from the real run, or from a small input chosen here)
and the data on its axes read back from the matplotlib Figure just before it is saved (a
stand-in for ``crossval.families.common.figures.to_svg``, the hook every figure goes through). The drawn data must be the
quantity the check bounds, computed here from the same results: each engine's contact-path
distance from the reference's x, y, its energy balance over the energy scale, the slip, the
shaded window from the checks' horizons, the weight line from the robot's masses, the heat
map from the mass-matrix checks' own entry-wise errors, the robot from the paper's geometry
(/work/shared/paper/NOTES.md, Eq. 3-5).

No engine runs here: the two session fixtures are shared with tests/test_run.py and
tests/test_table1.py (this module runs on their xdist worker); the figures take ~2 s.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
from matplotlib.colors import to_hex
from matplotlib.patches import Circle, Rectangle

from crossval.checks.results import CheckResult
from crossval.families.closed_loop import figures as closed_loop_figures
from crossval.families.closed_loop import report as closed_loop_report
from crossval.families.common import figures as draw
from crossval.families.matrices import figures as matrices_figures
from crossval.families.scenarios import figures as scenarios_figures
from crossval.families.scenarios import report as scenarios_report
from crossval.report import builder
from crossval.report import figures as report_figures
from crossval.studies import findings

#: With tests/test_run.py's Table 1 test and tests/test_table1.py: both session fixtures are
#: computed on that worker anyway.
pytestmark = pytest.mark.xdist_group("table1")

REF = "lagrangian"  # the scenarios' reference
CL_REF = "pinocchio"  # the closed loop's reference in a real run


# ---------------------------------------------------------------------------------------------
# The results, and planting failures in them


@pytest.fixture
def results(quick_report, table1_result) -> dict:
    """A fresh copy of the real quick run's results, with the session's Table 1."""
    r = copy.deepcopy(quick_report[0])
    r["table1"] = copy.deepcopy(table1_result)
    return r


def _checks(r: dict, **match) -> list[dict]:
    return [c for c in r["checks"] if all(c.get(k) == v for k, v in match.items())]


def _set(r: dict, c: dict, value: float, t: float | None = None) -> None:
    """Set check ``c``'s value (and, for a lift-off, the engine's time ``t``), and the same
    number where the run writes it a second time; passed, severity and message recomputed."""
    q, e, where = c["quantity"], c["engine"], c["where"]
    c["value"] = value
    if q == "lift_off_time":
        c["details"]["t"] = t
        r["scenarios"][where]["series"][e]["lift_off_time"] = t
    elif q == "paper_literal_disagreement":
        r["matrices"]["paper_literal_min_rel"][e] = value
    elif q == "known_answer":
        r["known_answers"]["cases"][where.split(":", 1)[0]]["models"][e]["error"] = value
    elif q.startswith("closed_loop_"):
        entry = r["closed_loop"]["scenarios"][where.split(":", 1)[0]]["models"][e]
        kind = q.removeprefix("closed_loop_")
        if kind == "tracking":
            measure = where.split(": ", 1)[1]
            entry["tracking"][measure] = c["details"][measure] = value
        elif kind == "path":
            entry["path_diff"] = value
        elif kind == "completed":
            entry["stopped"] = c["details"]["stopped"] = "planted: the run stopped"
        else:
            entry["sensor_diff"][kind] = value
    c.update(CheckResult.from_dict(c).as_dict())


def _fail(r: dict, c: dict) -> None:
    """Plant a failure in check ``c``: its value ten times over its bound (a tenth of it for
    a check that must stay above); a lift-off ten bounds away from the reference's (one where
    the reference has none)."""
    if c["quantity"] == "lift_off_time":
        t_ref = c["details"]["t_reference"]
        t = (0.5 if t_ref is None else t_ref) + 10 * c["bound"]
        _set(r, c, math.inf if t_ref is None else t - t_ref, t)
    elif c["expect_above"]:
        _set(r, c, c["bound"] / 10)
    else:
        _set(r, c, 10 * c["bound"] if c["bound"] > 0 else 1.0)
    assert not c["passed"] and c["severity"] == "fail"


def _copy(r: dict) -> dict:
    """A copy to plant a known-answer or closed-loop failure in: the series, which such a
    planting never touches, shared with ``r`` (copying them is most of the cost)."""
    memo = {id(m["series"]): m["series"] for out in r["closed_loop"]["scenarios"].values()
            for m in out["models"].values()}
    memo.update({id(r["scenarios"]): r["scenarios"], id(r["table1"]): r["table1"]})
    return copy.deepcopy(r, memo)


def _finding(r: dict, fid: str) -> dict:
    (f,) = [f for f in findings.collect(r) if f["id"] == fid]
    return f


def _frozen(f: dict) -> str:
    """A finding as comparable text (NaN equal to NaN, numpy numbers as floats)."""
    return json.dumps(f, sort_keys=True, default=float)


#: What each finding is about, from its text: the checks whose failure may change what it says.
#: The others (every check for a finding about the paper's text or the reference alone) must
#: leave it as it was.
ABOUT = {
    # the corrected Lagrangian against every engine's M(q), the literal Eq. 22-24 against them
    "eq22_24_double_counting": lambda c: c["quantity"] in ("mass_matrix",
                                                          "paper_literal_disagreement"),
    "eq35_initial_state": lambda c: False,  # Eq. 35 and the rolling constraint only
    "contact_loss": lambda c: c["quantity"] == "lift_off_time",  # each model's lift-off
    "friction_required": lambda c: False,  # the reference's friction ratio (no check)
    "energy_error": lambda c: c["quantity"] == "energy_drift" and c["engine"] == REF,
    "qualitative_claims": lambda c: False,  # the reference's paths
    "known_answers": lambda c: c["area"] == "known",
    "closed_loop": lambda c: c["area"] == "closed_loop",
    "derivatives": lambda c: c["area"] == "derivatives",
    "table1": lambda c: False,  # Table 1's cells against the paper's (no check)
}
#: The verdict each finding gives for the real quick run, where every check passes.
MET = {
    "eq22_24_double_counting": "paper wrong",
    "energy_error": "paper's numerical error not reproduced (ours is far smaller)",
    "known_answers": "every model meets every closed form within its row",
}


# ---------------------------------------------------------------------------------------------
# Findings


def test_every_finding_has_a_statement_of_what_it_is_about(results):
    """A finding added to collect() without an entry in ABOUT is not tested here: fail."""
    assert results["summary"]["ok"]  # the real run passes: every planted failure is the only one
    assert [f["id"] for f in findings.collect(results)] == list(ABOUT)


@pytest.mark.parametrize("fid", list(ABOUT))
def test_failures_elsewhere_leave_the_finding_as_it_was(results, fid):
    """A finding that reads a check it is not about (a wrong quantity, engine or area)
    changes when that check fails: every check it is not about failed at once here."""
    before = _frozen(_finding(results, fid))
    others = [c for c in results["checks"] if not ABOUT[fid](c)]
    assert others
    for c in others:
        _fail(results, c)
    assert _frozen(_finding(results, fid)) == before


@pytest.mark.parametrize(("fid", "failing"), [
    ("known_answers", "1 known-answer check(s) fail"),
    ("closed_loop", "1 closed-loop check(s) fail"),
])
def test_one_failing_check_turns_the_verdict(results, fid, failing):
    """A verdict that reads the wrong checks (a wrong area or key, an inverted test) says
    "met" whatever the checks found: each of the finding's checks failed alone must turn it."""
    own = [k for k, c in enumerate(results["checks"]) if ABOUT[fid](c)]
    assert len(own) >= 10  # every model of every case / every closed-loop check of a model
    met = _finding(results, fid)["verdict"]
    assert "fail" not in met and met == MET.get(fid, met)
    for k in own:
        r = _copy(results)
        _fail(r, r["checks"][k])
        assert _finding(r, fid)["verdict"] == failing, r["checks"][k]["message"]
    for k in own:
        _fail(results, results["checks"][k])
    assert _finding(results, fid)["verdict"] == failing.replace("1 ", f"{len(own)} ", 1)


def test_matrix_finding_verdict_needs_the_engines_to_agree_with_the_corrected_model(results):
    """Eq. 22-24 are shown wrong only by engines that agree with the corrected Lagrangian
    (mass_matrix) and disagree with the literal one (paper_literal_disagreement): a verdict
    that ignores these checks says "paper wrong" whatever they found."""
    fid = "eq22_24_double_counting"
    assert _finding(results, fid)["verdict"] == MET[fid]
    own = [k for k, c in enumerate(results["checks"]) if ABOUT[fid](c)]
    assert len(own) == 8  # four engines, two checks each
    for k in own:
        r = _copy(results)
        c = r["checks"][k]
        _fail(r, c)
        verdict = _finding(r, fid)["verdict"]
        assert verdict != MET[fid] and f"{c['quantity']} ({c['engine']})" in verdict, verdict


def test_matrix_finding_quotes_each_engines_own_numbers(results):
    """The corrected and literal differences quoted per engine are that engine's check values
    (distinct values planted: an engine's number under another's name shows); the pendulum
    entries of the literal M are twice the corrected ones (the parallel-axis term
    m (|p|^2 - (p . e)^2) = m (R^2 - r_m^2) = m r_p^2 repeats the bob's m r_p^2). Catches
    numbers read from another check or under another engine's name."""
    planted_m = {"pinocchio": 1.5e-15, "mujoco": 2.5e-14, "pybullet": 3.5e-13, "drake": 4.5e-16}
    planted_l = {"pinocchio": 0.21, "mujoco": 0.22, "pybullet": 0.23, "drake": 0.24}
    for e in planted_m:
        (m,) = _checks(results, quantity="mass_matrix", engine=e)
        (lit,) = _checks(results, quantity="paper_literal_disagreement", engine=e)
        _set(results, m, planted_m[e])
        _set(results, lit, planted_l[e])
    f = _finding(results, "eq22_24_double_counting")
    assert f["figures"]["corrected_max_rel"] == planted_m
    assert f["figures"]["paper_literal_min_rel"] == planted_l
    for e in planted_m:
        assert f"{e} {planted_m[e]:.1e}" in f["evidence"]
        assert f"{e} {100 * planted_l[e]:.1f}%" in f["evidence"]
    np.testing.assert_allclose(f["figures"]["pendulum_diagonal_ratio"], 2.0, rtol=1e-9)
    assert "exactly 2.00 times" in f["evidence"]


def test_equation_35_residuals_are_the_rolling_constraints_closed_form(results):
    """The residual |A(q0) qd0| of Eq. 35's vector read as qd0 at a start pose theta0: the spin
    psi_dot = -2 pi about the body z axis (0, -sin theta0, cos theta0) gives omega_y =
    2 pi sin theta0, so |x_dot - R omega_y| = 2 pi |1 - R sin theta0| (y_dot + R omega_x = 0).
    It reads no result (every check failed: the same). Catches the angle set in the wrong
    coordinate."""
    f = _finding(results, "eq35_initial_state")
    R = results["params"]["R"]
    want = {"theta0 = pi/2": 0.0, "theta0 = pi/4": 2 * math.pi * abs(1 - R * math.sin(math.pi / 4)),
            "theta0 = 1 rad": 2 * math.pi * abs(1 - R * math.sin(1.0))}
    assert f["figures"]["constraint_residual"].keys() == want.keys()
    for k, v in want.items():
        assert f["figures"]["constraint_residual"][k] == pytest.approx(v, rel=1e-12, abs=1e-12)


def test_contact_finding_quotes_each_models_lift_off(results):
    """The reference's lift-off is where its normal force first turns negative, and each
    model's the one its series records; a planted one (an engine that lifts off late, a
    reference lift-off in the scenario that had none) is quoted, never another model's.
    Catches a lift-off read from the wrong key or model."""
    f = _finding(results, "contact_loss")
    for name, out in results["scenarios"].items():
        s = out["series"][REF]
        n = np.array([np.nan if v is None else v for v in s["normal_force"]])
        below = np.flatnonzero(n < 0)
        t_first = s["t"][below[0]] if below.size else None
        row = f["figures"][name]
        assert row["reference_lift_off_s"] == t_first, name
        assert row["horizon_s"] == out["t_end"]
        assert row["engines"] == {e: s2["lift_off_time"] for e, s2 in out["series"].items()
                                  if e != REF}
    assert f["figures"]["paper_free"]["reference_lift_off_s"] == pytest.approx(0.44)
    assert f["figures"]["double_half"]["reference_lift_off_s"] is None
    assert "paper_free: t = 0.44 s" in f["evidence"] and "double_half: t" not in f["evidence"]

    (drake,) = _checks(results, quantity="lift_off_time", engine="drake", where="paper_free")
    _set(results, drake, 0.17, 0.61)
    for c in _checks(results, quantity="lift_off_time", where="double_half"):
        c["details"]["t_reference"] = 0.7
        _set(results, c, math.inf, None)
    f = _finding(results, "contact_loss")
    assert f["figures"]["paper_free"]["engines"]["drake"] == 0.61
    assert f["figures"]["paper_free"]["engines"]["mujoco"] == 0.45
    assert "drake 0.61 s" in f["evidence"] and "double_half: t = 0.7 s" in f["evidence"]
    assert f["verdict"] == "paper not reproduced as a rolling motion"


def test_contact_finding_without_a_lift_off_says_so(results):
    """A run in which the reference never lifts off (the lift-off scenarios left out) must not
    say that the robot leaves the ground. Catches a fixed verdict."""
    for c in _checks(results, quantity="lift_off_time"):
        c["details"]["t_reference"] = None
    f = _finding(results, "contact_loss")
    assert all(row["reference_lift_off_s"] is None for row in f["figures"].values())
    assert f["title"] == "No scenario run leaves the ground"
    assert f["verdict"] == "rolling motion kept in every scenario run"
    assert "leave the ground" not in f["verdict"] and "t = " not in f["evidence"]


def test_friction_finding_names_the_scenarios_that_need_more_than_one(results):
    """The ratio quoted per scenario is its reference's, and "would slip" lists exactly those
    over 1 (an inverted comparison lists the others)."""
    f = _finding(results, "friction_required")
    ratios = {k: v["friction_ratio_max"] for k, v in results["scenarios"].items()}
    assert f["figures"] == ratios and ratios["paper_free"] > 1 > ratios["double_half"]
    assert "would slip in paper_free;" in f["evidence"]
    results["scenarios"]["double_half"]["friction_ratio_max"] = 1.7
    f = _finding(results, "friction_required")
    assert "double_half: 1.70" in f["evidence"]
    assert "would slip in paper_free, double_half;" in f["evidence"]
    results["scenarios"]["paper_free"]["friction_ratio_max"] = 0.5
    results["scenarios"]["double_half"]["friction_ratio_max"] = 0.25
    assert "would slip in none of them;" in _finding(results, "friction_required")["evidence"]


def test_energy_finding_quotes_the_lagrangians_worst_drift_against_the_papers(results):
    """The title's figure is the largest of the Lagrangian's own energy_drift checks (not an
    engine's: theirs are larger); one over its bound moves the title, and one over the paper's
    3.2 % turns the verdict: "ours is far smaller" would then be false."""
    fid = "energy_error"
    own = _checks(results, quantity="energy_drift", engine=REF)
    assert len(own) == 2
    worst = max(c["value"] for c in own)
    assert max(c["value"] for c in _checks(results, quantity="energy_drift")) > 1e3 * worst
    f = _finding(results, fid)
    assert f["title"] == f"Energy is conserved to {worst:.0e}, not 3.2%"
    assert f["figures"] == {c["where"]: c["value"] for c in own} and f["verdict"] == MET[fid]
    _fail(results, own[1])  # over its 1e-9 bound, still far below the paper's 3.2 %
    f = _finding(results, fid)
    assert f["title"] == f"Energy is conserved to {own[1]['value']:.0e}, not 3.2%"
    assert f["verdict"] == MET[fid]
    _set(results, own[0], 0.05)
    f = _finding(results, fid)
    assert f["title"] == "Energy is conserved to 5e-02, not 3.2%"
    assert f["verdict"] != MET[fid] and "far smaller" not in f["verdict"], f["verdict"]


def _reference_numbers(q: np.ndarray) -> dict:
    return {"x_end": q[-1, 3], "y_end": q[-1, 4], "theta_min": q[:, 1].min(),
            "theta_max": q[:, 1].max(), "max_abs_x": np.abs(q[:, 3]).max(),
            "x_first_sample": q[1, 3], "y_first_sample": q[1, 4]}


def test_qualitative_finding_reads_the_reference_paths(results):
    """Each number is the reference's path (columns x = 3, y = 4, theta = 1), not an
    engine's; the paper's double and single scenarios (not in a quick run) added with paths
    chosen here are quoted as chosen. Catches numbers read from an engine's path or the
    wrong column."""
    q = np.array(results["scenarios"]["paper_free"]["series"][REF]["q"])
    f = _finding(results, "qualitative_claims")
    assert list(f["figures"]) == ["paper_free"]
    # the straight-line claim is paper_double's: without that run the verdict cannot judge it
    assert f["verdict"] == "reproduced where run (paper_double, the straight-line claim, not run)"
    assert f["figures"]["paper_free"] == pytest.approx(_reference_numbers(q), rel=1e-15)
    t = np.linspace(0.0, 1.0, 11)
    dbl = np.zeros((11, 9))
    dbl[:, 1], dbl[:, 3], dbl[:, 4] = np.pi / 2, 0.3 * np.sin(np.pi * t), 2.0 * t
    sgl = np.zeros((11, 9))
    sgl[:, 3], sgl[:, 4] = -0.01 * t, 0.02 * t
    for name, path in (("paper_double", dbl), ("paper_single", sgl)):
        other = copy.deepcopy(results["scenarios"]["paper_free"])
        other["series"][REF]["q"] = path.tolist()
        other["series"]["pinocchio"]["q"] = (path + 1.0).tolist()
        results["scenarios"][name] = other
    for e, s in results["scenarios"]["paper_free"]["series"].items():
        if e != REF:
            s["q"] = (np.array(s["q"]) + 5.0).tolist()  # every engine far off: nothing moves
    f = _finding(results, "qualitative_claims")
    assert f["figures"]["paper_free"] == pytest.approx(_reference_numbers(q), rel=1e-15)
    assert f["figures"]["paper_double"] == pytest.approx(_reference_numbers(dbl), rel=1e-15)
    assert f["figures"]["paper_single"] == pytest.approx(_reference_numbers(sgl), rel=1e-15)
    assert "y = 2.00 R at the end" in f["evidence"] and "x wanders up to 0.30 R" in f["evidence"]
    assert f["verdict"] == "mostly reproduced; the double-pendulum straight line is not"
    assert "first sample x = -1.00e-03, y = 2.00e-03" in f["evidence"]


def _not_reproduced(table: dict) -> list[tuple[str, str]]:
    """(design, cell) of every cell whose result is not "reproduced", read from the table."""
    out = [(d, cell) for d, v in table["designs"].items()
           for cell in ("directionality", "torque_arm", "eccentricity")
           if v[cell]["result"]["verdict"] != "reproduced"]
    return out + [("prototype", k) for k, v in table["prototype"].items()
                  if k.endswith("_result") and v["verdict"] != "reproduced"]


def test_table1_finding_counts_the_cells_not_reproduced(results):
    """The count is that of the table's results not "reproduced" (an inverted test counts
    the others), and a cell planted as not reproduced is counted and named."""
    table = results["table1"]
    n = 3 * len(table["designs"]) + 3
    bad = _not_reproduced(table)
    assert 0 < len(bad) < n
    assert _finding(results, "table1")["verdict"] == f"{len(bad)} of {n} cells not reproduced"
    cell = table["designs"]["single_pendulum"]["eccentricity"]["result"]
    assert cell["verdict"] == "reproduced"
    cell.update(verdict="not reproduced", reason="planted: the mean is off")
    f = _finding(results, "table1")
    assert f["verdict"] == f"{len(bad) + 1} of {n} cells not reproduced"
    assert "single_pendulum / eccentricity" in f["evidence"]
    assert "planted: the mean is off" in f["evidence"]


def test_known_finding_quotes_each_models_worst_case(results):
    """The largest error per model is the largest of that model's known_answer checks; the
    sliding text gives each contact model's own time to roll against the formula's; the
    rocking text lists the contact models only (a case added with errors chosen here).
    Catches a wrong maximum, the wrong measured value, the wrong kind of model."""
    worst: dict = {}
    for c in _checks(results, area="known"):
        case = c["where"].split(":", 1)[0]
        if c["value"] > worst.get(c["engine"], (-1.0, ""))[0]:
            worst[c["engine"]] = (c["value"], case)
    f = _finding(results, "known_answers")
    assert f["figures"] == {m: {"error": e, "case": k} for m, (e, k) in worst.items()}
    (pb,) = [c for c in _checks(results, quantity="known_answer", engine="pybullet")
             if c["where"].startswith("sliding:")]
    sliding = results["known_answers"]["cases"]["sliding"]["models"]
    sliding["pybullet"]["measured"]["t_roll"] = 0.03  # formula: 20 ms
    _set(results, pb, 0.5)
    rocking = copy.deepcopy(results["known_answers"]["cases"]["sliding"])
    rocking["models"] = {"pinocchio": {**sliding["mujoco"], "kind": "exact", "error": 1e-3},
                         "mujoco": {**sliding["mujoco"], "error": 3e-3},
                         "drake": {**sliding["mujoco"], "error": 2e-6}}
    results["known_answers"]["cases"]["rocking_1"] = rocking
    f = _finding(results, "known_answers")
    assert f["figures"]["pybullet"] == {"error": 0.5, "case": "sliding"}
    assert f["figures"]["pinocchio"] == {"error": 1e-3, "case": "rocking_1"}
    assert f["figures"]["mujoco"] == {"error": sliding["mujoco"]["error"], "case": "sliding"}
    assert "pybullet 5.0e-01 (sliding)" in f["evidence"]
    t_f = results["known_answers"]["cases"]["sliding"]["expected"]["t_roll"]
    assert t_f == pytest.approx(0.02, rel=1e-6)
    assert "pybullet rolls at 30.00 ms (+50.0%: a mean friction force of 0.667 mu N" in (
        f["evidence"])
    assert "Rocking frequencies of the contact models: drake 2.0e-06, mujoco 3.0e-03 off" in (
        f["evidence"])
    assert f["verdict"] == "1 known-answer check(s) fail"


def test_closed_loop_finding_quotes_the_spread_of_the_checked_measure(results):
    """The spread is that of the tracking checks' values (the line's cross_track_max) about
    the reference's; the path and accelerometer differences are the closed_loop_path and
    closed_loop_accel checks' values. A spread planted in one model moves the verdict's
    figure. Catches the wrong measure or reference, a difference from the wrong check."""

    def spread(r):
        track = {c["engine"]: c["value"] for c in _checks(r, quantity="closed_loop_tracking")}
        assert all(c["where"] == "line: cross_track_max"
                   for c in _checks(r, quantity="closed_loop_tracking"))
        return max(abs(v - track[CL_REF]) for v in track.values()) / abs(track[CL_REF])

    f = _finding(results, "closed_loop")
    assert f["verdict"] == f"no: the tracking differs by at most {spread(results):.2%} between models"
    assert f["figures"]["tracking_spread_relative"] == pytest.approx(spread(results), rel=1e-12)
    for key, q in (("path_diff", "closed_loop_path"), ("accel_diff", "closed_loop_accel")):
        assert f["figures"][key] == {c["engine"]: c["value"] for c in _checks(results, quantity=q)}
    (mj,) = _checks(results, quantity="closed_loop_tracking", engine="mujoco")
    _set(results, mj, 1.05 * mj["value"])
    assert mj["passed"]
    f = _finding(results, "closed_loop")
    assert spread(results) == pytest.approx(0.05, rel=1e-3)
    assert f["verdict"] == f"no: the tracking differs by at most {spread(results):.2%} between models"


# ---------------------------------------------------------------------------------------------
# Figures: the data drawn, read back from the Figure just before it is saved


def _axes(ax) -> dict:
    lines = [{"label": ln.get_label(), "x": np.asarray(ln.get_xdata(), dtype=float),
              "y": np.asarray(ln.get_ydata(), dtype=float), "color": to_hex(ln.get_color()),
              "marker": ln.get_marker(), "dashes": ln._dash_pattern}
             for ln in ax.lines]
    return {"lines": lines,
            "spans": [(p.get_x(), p.get_x() + p.get_width()) for p in ax.patches
                      if isinstance(p, Rectangle)],
            "circles": [(p.center, p.get_radius()) for p in ax.patches if isinstance(p, Circle)],
            "images": [(np.asarray(im.get_array(), dtype=float), im.get_clim())
                       for im in ax.images],
            "title": ax.get_title(), "ylim": ax.get_ylim(), "yscale": ax.get_yscale(),
            "ylabel": ax.get_ylabel()}


def _drawn(monkeypatch, fn, *args) -> list[dict]:
    """What ``fn(*args)`` drew, per axes (:func:`_axes`), as it was when it was saved."""
    real, seen = draw.to_svg, []

    def keep(fig, alt, tight=True):
        seen.append([_axes(ax) for ax in fig.axes])
        return real(fig, alt, tight)

    monkeypatch.setattr(draw, "to_svg", keep)
    assert fn(*args).startswith("<svg")
    monkeypatch.setattr(draw, "to_svg", real)
    (axes,) = seen
    return axes


def _data(ax: dict, n: int) -> list[dict]:
    """The lines that are series (n samples), not marks (lift-off, weight, zero)."""
    return [ln for ln in ax["lines"] if len(ln["x"]) == n]


def _arr(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def _log(y: np.ndarray) -> np.ndarray:
    return np.where(y > 0, y, np.nan)


def _scenario_args(r: dict, name: str) -> dict:
    """{figure function name: its arguments} as the report assembles them for a scenario."""
    jobs = scenarios_report.scenario_figures(r, name, r["scenarios"][name], r["engines"])
    return {fn.__name__: args for fn, args in jobs}


def _check_of(r: dict, name: str, engine: str, *quantities: str) -> dict:
    """The engine's check of the first of ``quantities`` it has in scenario ``name``."""
    for q in quantities:
        got = [c for c in _checks(r, quantity=q, engine=engine)
               if c["where"].split(",", 1)[0] == name]
        if got:
            (c,) = got
            return c
    raise AssertionError(f"no {quantities} check of {engine} in {name}")


def _until(series: dict, c: dict) -> np.ndarray:
    """The samples a check compared: t <= its horizon (the whole series without one)."""
    t = np.asarray(series["t"])
    h = c["details"].get("horizon")
    return np.ones(len(t), bool) if h is None else t <= h + 1e-12


SCENARIOS = ("paper_free", "double_half")


@pytest.mark.parametrize("name", SCENARIOS)
def test_error_figure_draws_each_engines_checked_path_distance(quick_report, monkeypatch, name):
    """One line per engine (not the reference), labelled with its name: |(x, y) - (x, y)_ref|
    computed here from the series' q columns 3 and 4, on the series' own times, and its
    largest value over the compared window is the path distance the engine's check measured
    (contact_path; trajectory_state's for an exact model). Catches a figure that plots another
    column, another engine's curve, the reference, a signed or scaled error, or shifted times."""
    r = quick_report[0]
    series, engines = r["scenarios"][name]["series"], r["engines"]
    (ax,) = _drawn(monkeypatch, scenarios_figures.error_figure, *_scenario_args(r, name)["error_figure"])
    assert ax["yscale"] == "log"
    q_ref = np.array(series[REF]["q"])
    lines = _data(ax, len(q_ref))
    drawn = [e for e in series if engines[e]["kind"] in ("exact", "contact")]
    assert [ln["label"] for ln in lines] == drawn and len(drawn) == 4
    for ln, e in zip(lines, drawn):
        q = np.array(series[e]["q"])
        want = np.hypot(q[:, 3] - q_ref[:, 3], q[:, 4] - q_ref[:, 4])
        np.testing.assert_array_equal(ln["x"], series[e]["t"])
        np.testing.assert_allclose(ln["y"], _log(want), rtol=1e-12, atol=0)
        assert ln["color"] == to_hex(engines[e]["color"])
        c = _check_of(r, name, e, "contact_path", "trajectory_state")
        assert np.nanmax(ln["y"][_until(series[e], c)]) == pytest.approx(
            c["details"]["distances"]["path"], rel=1e-12)


@pytest.mark.parametrize("name", SCENARIOS)
def test_energy_figure_draws_the_balance_each_energy_check_bounds(quick_report, monkeypatch,
                                                                    name):
    """Above: E - E0 per model (labelled) and each model's motor work W (grey). Below: the
    balance |E - E0 - W| whose largest value over the compared window, over the energy scale
    (M + 4m) g R + max |W|, is the model's energy_drift check (a sign slip of W shows in the
    torque scenario, double_half). Catches a sign or key slip in the balance or the work
    lines."""
    r = quick_report[0]
    series = r["scenarios"][name]["series"]
    p = r["params"]
    top, low = _drawn(monkeypatch, scenarios_figures.energy_figure, *_scenario_args(r, name)["energy_figure"])
    n = len(series[REF]["t"])
    labelled = [ln for ln in _data(top, n) if not ln["label"].startswith("_")]
    grey = [ln for ln in _data(top, n) if ln["color"] == "#999999"]
    assert [ln["label"] for ln in labelled] == list(series) and len(grey) == len(series)
    for ln, w, e in zip(labelled, grey, series):
        np.testing.assert_array_equal(ln["y"], series[e]["energy_minus_e0"])
        np.testing.assert_array_equal(w["y"], series[e]["work"])
    assert low["yscale"] == "log"
    if name == "double_half":
        assert max(abs(v) for v in series[REF]["work"]) > 0.1  # torques do work here
    for ln, e in zip(_data(low, n), series):
        s = series[e]
        balance = np.abs(np.subtract(s["energy_minus_e0"], s["work"]))
        np.testing.assert_allclose(ln["y"], _log(balance), rtol=1e-12, atol=0)
        c = _check_of(r, name, e, "energy_drift")
        scale = (p["M"] + 4 * p["m"]) * p["g"] * p["R"] + np.max(np.abs(s["work"]))
        assert np.nanmax(ln["y"][_until(s, c)]) / scale == pytest.approx(c["value"], rel=1e-9)


@pytest.mark.parametrize("name", SCENARIOS)
def test_contact_figure_draws_the_force_the_weight_line_and_the_checked_slip(quick_report,
                                                                            monkeypatch, name):
    """Above: each model's normal force, a line at zero and one at 10 % of the weight
    0.1 (M + 4m) g, on the reference's range (its min and max with 0, a quarter of it added on
    each side). Below: the slip speed of the contact engines only, whose largest value over
    the compared window is each one's slip check. Catches a weight line at the wrong scale or
    from the wrong key, a range from another model, the slip of the wrong models or column."""
    r = quick_report[0]
    series, engines, p = r["scenarios"][name]["series"], r["engines"], r["params"]
    top, low = _drawn(monkeypatch, scenarios_figures.contact_figure,
                      *_scenario_args(r, name)["contact_figure"])
    n = len(series[REF]["t"])
    lines = _data(top, n)
    assert [ln["label"] for ln in lines] == list(series)
    for ln, e in zip(lines, series):
        np.testing.assert_array_equal(ln["y"], _arr(series[e]["normal_force"]))
        np.testing.assert_array_equal(ln["x"], series[e]["t"])
    flat = {ln["label"]: ln["y"][0] for ln in top["lines"]
            if len(ln["y"]) == 2 and ln["y"][0] == ln["y"][1]}
    weight = (p["M"] + 4 * p["m"]) * p["g"]
    assert flat["10 % of the weight"] == pytest.approx(0.1 * weight, rel=1e-12)
    assert 0.0 in flat.values()
    n_ref = np.append(_arr(series[REF]["normal_force"]), 0.0)
    lo, hi = np.nanmin(n_ref), np.nanmax(n_ref)
    assert top["ylim"] == pytest.approx((lo - (hi - lo) / 4, hi + (hi - lo) / 4), rel=1e-12)
    contact = [e for e in series if engines[e]["kind"] == "contact"]
    slips = _data(low, n)
    assert len(slips) == len(contact) == 3 and low["yscale"] == "log"
    for ln, e in zip(slips, contact):
        assert ln["color"] == to_hex(engines[e]["color"])
        np.testing.assert_array_equal(ln["y"], _log(np.asarray(series[e]["slip"])))
        c = _check_of(r, name, e, "slip")
        assert np.nanmax(ln["y"][_until(series[e], c)]) == pytest.approx(c["value"], rel=1e-12)


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_shaded_window_and_lift_offs_are_the_checks_and_the_series(quick_report,
                                                                       monkeypatch, name):
    """On every time axis: shaded from the earliest end of a compared window over the
    scenario's checks (their horizon) to the end, nothing shaded when every model is compared
    to the end; a vertical line at each drawn model's lift-off, in its colour. Catches a window
    from the latest end or another scenario's checks, and shifted lift-off marks."""
    r = quick_report[0]
    series, engines = r["scenarios"][name]["series"], r["engines"]
    t_end = r["scenarios"][name]["t_end"]
    ends = [c["details"]["horizon"] for c in r["checks"] if c["where"].split(",", 1)[0] == name
            and "horizon" in c.get("details", {})]
    assert ends
    span = [(min(ends), t_end)] if min(ends) < t_end else []
    if name == "paper_free":
        assert len(span) == 1 and span[0] == (pytest.approx(0.42), 1.0)
    contact = {e for e in series if engines[e]["kind"] == "contact"}
    args = _scenario_args(r, name)
    for fn, shown in (("states_figure", [set(series)] * 9), ("energy_figure", [set(series)] * 2),
                      ("error_figure", [set(series)]),
                      ("contact_figure", [set(series), contact])):
        axes = _drawn(monkeypatch, getattr(scenarios_figures, fn), *args[fn])
        assert len(axes) == len(shown), fn
        for ax, models in zip(axes, shown):
            assert len(ax["spans"]) == len(span), fn
            np.testing.assert_allclose(np.ravel(ax["spans"]), np.ravel(span), rtol=1e-12)
            marks = sorted((ln["x"][0], ln["color"]) for ln in ax["lines"]
                           if len(ln["x"]) == 2 and ln["x"][0] == ln["x"][1])
            assert marks == sorted((series[e]["lift_off_time"], to_hex(engines[e]["color"]))
                                   for e in models if series[e]["lift_off_time"] is not None), fn


def test_path_figure_draws_each_models_contact_point_and_its_marks(quick_report, monkeypatch):
    """One line per model, labelled, through (x, y) = q columns 3 and 4; a cross at each
    model's first sample at or after its lift-off, a dot at the start. Catches a wrong column
    and a lift-off mark one sample off."""
    r = quick_report[0]
    series, engines = r["scenarios"]["paper_free"]["series"], r["engines"]
    (ax,) = _drawn(monkeypatch, draw.path_figure,
                   *_scenario_args(r, "paper_free")["path_figure"])
    n = len(series[REF]["t"])
    lines = _data(ax, n)
    assert [ln["label"] for ln in lines] == list(series)
    crosses = [(ln["x"][0], ln["y"][0], ln["color"]) for ln in ax["lines"]
               if ln["marker"] == "x" and len(ln["x"]) == 1]
    want = []
    for ln, e in zip(lines, series):
        q = np.array(series[e]["q"])
        np.testing.assert_array_equal(np.column_stack([ln["x"], ln["y"]]), q[:, 3:5])
        assert ln["color"] == to_hex(engines[e]["color"])
        k = int(np.argmax(np.asarray(series[e]["t"]) >= series[e]["lift_off_time"]))
        want.append((q[k, 3], q[k, 4], to_hex(engines[e]["color"])))
    assert crosses == want
    (start,) = [ln for ln in ax["lines"] if ln["label"] == "start"]
    assert (start["x"][0], start["y"][0]) == tuple(series[REF]["q"][0][3:5])


def test_states_figure_draws_every_coordinate_of_every_model(quick_report, monkeypatch):
    """Nine panels, titled phi, theta, psi (rad), x, y (m), a1..a4 (rad): q columns 0..8 in
    that order; in each, one line per model, in the series' order and in the model's own colour
    (the results' engine table), against the series' times. Catches a wrong or repeated column,
    a panel under another coordinate's title, or a model under another's colour."""
    r = quick_report[0]
    series, engines = r["scenarios"]["double_half"]["series"], r["engines"]
    axes = _drawn(monkeypatch, scenarios_figures.states_figure,
                  *_scenario_args(r, "double_half")["states_figure"])
    n = len(series[REF]["t"])
    titles = ["phi (rad)", "theta (rad)", "psi (rad)", "x (m)", "y (m)", "a1 (rad)", "a2 (rad)",
              "a3 (rad)", "a4 (rad)"]
    assert [ax["title"] for ax in axes] == titles
    for i, ax in enumerate(axes):
        lines = _data(ax, n)
        assert [ln["color"] for ln in lines] == [to_hex(engines[e]["color"]) for e in series]
        for ln, e in zip(lines, series):
            np.testing.assert_array_equal(ln["x"], series[e]["t"])
            np.testing.assert_array_equal(ln["y"], np.array(series[e]["q"])[:, i])


def test_heatmap_draws_each_engines_own_entrywise_error(quick_report, monkeypatch):
    """One panel per engine, titled with its name, showing log10 of the entry-wise
    |M_engine - M_Lagrangian| that engine's mass_matrix check recorded (floored at 1e-18),
    on the fixed colour scale 1e-18..1e-12; a planted entry shows in its own engine's panel.
    Catches a panel showing another engine's matrix, a wrong floor or a wrong scale."""
    r = copy.deepcopy(quick_report[0])
    heat = r["matrices"]["entrywise_max_abs"]
    heat["mujoco"][2][7] = 3e-13
    heat["drake"][0][0] = 0.0
    own = {c["engine"]: np.array(c["details"]["entrywise_max_abs"])
           for c in _checks(r, quantity="mass_matrix")}
    own["mujoco"][2, 7], own["drake"][0, 0] = 3e-13, 0.0
    axes = _drawn(monkeypatch, matrices_figures.heatmap_figure, heat)
    panels = [ax for ax in axes if ax["images"]]
    assert [ax["title"] for ax in panels] == list(own)
    for ax, e in zip(panels, own):
        ((img, clim),) = ax["images"]
        assert clim == (-18, -12)
        np.testing.assert_allclose(img, np.log10(np.maximum(own[e], 1e-18)), rtol=1e-12)
    assert panels[1]["images"][0][0][2, 7] == pytest.approx(math.log10(3e-13))
    assert panels[3]["images"][0][0][0, 0] == pytest.approx(-18, rel=1e-12)


def _paper_geometry(r_m: float, r_p: float) -> tuple[np.ndarray, np.ndarray]:
    """(motors, bobs) at every a_i = 0 from NOTES.md Eq. 3-5: B_R_1 = 1, B_R_2 = R_eps,
    B_R_3 = R_120 R_eps, B_R_4 = R_120^T R_eps; motor B_R_i (0, 0, r_m), bob
    B_R_i (r_p, 0, r_m)."""
    eps = math.acos(-1.0 / 3.0)
    ce, se = math.cos(eps), math.sin(eps)
    r_eps = np.array([[ce, 0, se], [0, 1, 0], [-se, 0, ce]])
    c, s = math.cos(2 * math.pi / 3), math.sin(2 * math.pi / 3)
    r_120 = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    rots = [np.eye(3), r_eps, r_120 @ r_eps, r_120.T @ r_eps]
    return (np.array([b @ [0, 0, r_m] for b in rots]),
            np.array([b @ [r_p, 0, r_m] for b in rots]))


def test_robot_figure_draws_the_papers_geometry(quick_report, monkeypatch):
    """Side view (x, z) and top view (x, y): the shell a circle of radius R about the centre,
    each motor a square and each bob a dot where the paper's geometry puts them at every
    angle zero, the motor axis from the centre to the motor, the rod from motor to bob.
    Catches a drawing at other angles, a swapped view, a wrong motor or rod."""
    p = quick_report[0]["params"]
    motors, bobs = _paper_geometry(p["r_m"], p["r_p"])
    axes = _drawn(monkeypatch, report_figures.robot_figure, builder._robot(quick_report[0]["params"]))
    for ax, (i, j) in zip(axes, ((0, 2), (0, 1))):
        assert ax["circles"] == [((0.0, 0.0), p["R"])]
        squares = [(ln["x"][0], ln["y"][0]) for ln in ax["lines"] if ln["marker"] == "s"]
        dots = [(ln["x"][0], ln["y"][0]) for ln in ax["lines"] if ln["marker"] == "o"]
        segments = [np.column_stack([ln["x"], ln["y"]]) for ln in ax["lines"]
                    if len(ln["x"]) == 2]
        np.testing.assert_allclose(squares, motors[:, [i, j]], atol=1e-12)
        np.testing.assert_allclose(dots, bobs[:, [i, j]], atol=1e-12)
        want = [np.array([[0, 0], motors[k, [i, j]]]) for k in range(4)]
        want += [np.array([motors[k, [i, j]], bobs[k, [i, j]]]) for k in range(4)]
        assert len(segments) == 8
        for seg in want:
            assert any(np.allclose(seg, got, atol=1e-12) for got in segments), seg
    labels = [ln["label"] for ln in axes[0]["lines"] if ln["marker"] == "o"]
    assert labels == [f"pendulum {k}" for k in (1, 2, 3, 4)]


@pytest.fixture
def closed(quick_report):
    r = quick_report[0]
    out = r["closed_loop"]["scenarios"]["line"]
    assert out["reference"] == CL_REF
    jobs = {fn.__name__: args for fn, args in closed_loop_report.closed_loop_jobs(r)}
    return r, out, jobs


def _reference_last(models, reference: str) -> list[str]:
    return [m for m in models if m != reference] + [reference]


def test_closed_loop_path_figure_draws_each_models_centre(closed, monkeypatch):
    """One line per model through its series' (x, y), in its colour, the reference last and
    labelled as the reference; the start at the first sample. Catches a wrong column, the
    wrong model taken as the reference, the reference drawn under the others."""
    r, out, jobs = closed
    (ax,) = _drawn(monkeypatch, closed_loop_figures.closed_loop_path_figure, *jobs["closed_loop_path_figure"])
    order = _reference_last(out["models"], CL_REF)
    n = len(out["models"][CL_REF]["series"]["t"])
    lines = _data(ax, n)
    assert [ln["label"] for ln in lines] == [m if m != CL_REF else f"{m} (reference)"
                                              for m in order]
    for ln, m in zip(lines, order):
        s = out["models"][m]["series"]
        np.testing.assert_array_equal(ln["x"], s["x"])
        np.testing.assert_array_equal(ln["y"], s["y"])
        assert ln["color"] == to_hex(r["engines"][m]["color"])
    (start,) = [ln for ln in ax["lines"] if ln["label"] == "start"]
    first = next(iter(out["models"].values()))["series"]
    assert (start["x"][0], start["y"][0]) == (first["x"][0], first["y"][0])


def test_closed_loop_sensor_figure_draws_the_named_components(closed, monkeypatch):
    """Four axes, as labelled: the accelerometer's z (component 2) and the gyro's x, y, z
    (components 0, 1, 2), each model's series against its times, the reference last.
    Catches a component under another's label."""
    r, out, jobs = closed
    axes = _drawn(monkeypatch, closed_loop_figures.closed_loop_sensor_figure,
                  *jobs["closed_loop_sensor_figure"])
    order = _reference_last(out["models"], CL_REF)
    n = len(out["models"][CL_REF]["series"]["t"])
    traces = (("accel", 2, "accel z"), ("gyro", 0, "gyro x"), ("gyro", 1, "gyro y"),
              ("gyro", 2, "gyro z"))
    assert len(axes) == len(traces)
    for ax, (channel, i, label) in zip(axes, traces):
        assert ax["ylabel"].startswith(label)
        lines = _data(ax, n)
        assert [ln["color"] for ln in lines] == [to_hex(r["engines"][m]["color"]) for m in order]
        for ln, m in zip(lines, order):
            s = out["models"][m]["series"]
            np.testing.assert_array_equal(ln["x"], s["t"])
            np.testing.assert_array_equal(ln["y"], _arr(s[channel][i]))


def test_closed_loop_differences_drawn_stay_within_the_checked_ones(closed, monkeypatch):
    """The drawn path and accelerometer differences (stored ticks, every 5th) never exceed the
    closed_loop_path / closed_loop_accel checks' values (every tick), and the path's largest
    is the checked one (measured: equal, the distance grows to the end, a stored tick).
    Catches a drawn difference that is not the checked distance (a sign slip, another
    reference); tests/test_report_closed_loop.py checks it on hand-made series."""
    r, out, jobs = closed
    top, low = _drawn(monkeypatch, closed_loop_figures.closed_loop_difference_figure,
                      *jobs["closed_loop_difference_figure"])
    others = [m for m in out["models"] if m != CL_REF]
    assert [ln["label"] for ln in top["lines"]] == others
    for k, m in enumerate(others):
        (path,) = _checks(r, quantity="closed_loop_path", engine=m)
        (accel,) = _checks(r, quantity="closed_loop_accel", engine=m)
        assert np.nanmax(top["lines"][k]["y"]) == pytest.approx(path["value"], rel=1e-9)
        assert np.nanmax(low["lines"][k]["y"]) <= accel["value"] * (1 + 1e-12)
