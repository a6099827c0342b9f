"""Fast unit tests of the known answers family (crossval.families.known): the oracle's graded
verdicts on submissions whose error is known (closed forms computed here by hand, on the
prototype, R = 0.165 m), the finding's and the report's text against the numbers they state,
the run part's jobs and checks, the settings study on a toy contact model whose error each
setting fixes, and the sweep's rows. Every object is built inside its test."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from crossval.checks.results import CheckResult
from crossval.errors import ParameterError
from crossval.foundations.params import PAPER, PROTOTYPE
from crossval.known import bodies

#: The six case names, written out.
CASE_NAMES = ("straight_line", "rocking_1", "rocking_2", "slope", "routh", "sliding")


def _k(p) -> float:
    """I / (M_t R^2) of the centred isotropic body of robot ``p``."""
    b = bodies.isotropic_centred(p)
    return float(np.trace(b.inertia_centre) / 3) / (b.mass * p.R**2)


# -- the oracle: submissions whose error is known -------------------------------------------------
class _Roller:
    """A submission rolling from rest down the slope with acceleration g_x / (1 + k) times
    ``factor`` (1: the closed form), g_x read from the gravity it is given."""

    def __init__(self, k: float, factor: float = 1.0):
        self.k, self.factor, self.calls = k, factor, []

    def simulate_locked(self, q0, qd0, t, gravity=None):
        self.calls.append((np.array(q0), np.array(qd0), np.array(t), gravity))
        a = gravity[0] / (1 + self.k) * self.factor
        out = np.zeros((len(t), 18))
        out[:, :9] = q0
        out[:, 9:] = qd0
        out[:, 3] = q0[3] + 0.5 * a * t**2
        out[:, 12] = a * t
        return out


class _Slider:
    """A contact submission thrown along x that slides until ``t_roll`` (slip falling linearly
    from v0 to 0) and then rolls at v0 / (1 + k) times ``v_factor``, on a robot of radius R."""

    kind, friction = "contact", 0.8

    def __init__(self, R: float, k: float, t_roll: float, v_factor: float = 1.0):
        self.R, self.k, self.t_roll, self.v_factor, self.v0 = R, k, t_roll, v_factor, None

    def simulate_locked(self, q0, qd0, t, gravity=None):
        v0 = self.v0 = float(qd0[3])
        v1 = v0 / (1 + self.k) * self.v_factor
        t1 = self.t_roll
        xd = np.where(t < t1, v0 - (v0 - v1) * t / t1, v1)
        w_y = np.where(t < t1, v1 * t / t1, v1) / self.R  # world spin about y
        out = np.zeros((len(t), 18))
        out[:, :9] = q0
        out[:, 12] = xd
        out[:, 11] = -w_y  # psi rate at the pose (0, pi/2, 0): world spin -psi_d about y
        return out


def test_slope_submission_off_by_3e_4_is_graded_contact_on_the_prototype():
    from crossval.families.known.oracle import run_known_check

    k = _k(PROTOTYPE)
    g = PROTOTYPE.g
    a = g * math.sin(0.1) / (1 + k)  # the closed form, by hand
    sub = _Roller(k, 1 + 3e-4)
    c = run_known_check(sub, "slope", params=PROTOTYPE)
    assert (c.name, c.status, c.tolerance, c.tolerance_name) == (
        "known:slope", "fail", 1e-7, "oracle_tier_exact")
    assert c.value == pytest.approx(3e-4, rel=1e-8)
    assert c.quantity == "relative error to the formula" and c.where == "slope, 0-1 s"
    assert c.note == "a = g sin(beta) / (1 + I / (M_t R^2)); grade contact"
    assert c.details["grade"] == "contact"
    assert c.details["formula"] == "a = g sin(beta) / (1 + I / (M_t R^2))"
    assert c.details["expected"]["acceleration"] == pytest.approx(a, rel=1e-12)
    assert c.details["measured"]["acceleration"] == pytest.approx(a * (1 + 3e-4), rel=1e-10)
    assert 0 < c.seconds < 30
    (q0, qd0, t, gravity), = sub.calls
    assert gravity == pytest.approx((g * math.sin(0.1), 0.0, -g * math.cos(0.1)), abs=1e-15)
    assert t == pytest.approx(np.linspace(0.0, 1.0, 101), abs=1e-15)
    assert q0[:5] == pytest.approx([0.0, math.pi / 2, 0.0, 0.0, 0.0], abs=1e-15)
    assert qd0 == pytest.approx(np.zeros(9), abs=0)
    # the tier sets the bound and the pass/fail, never the grade
    c = run_known_check(_Roller(k, 1 + 3e-4), "slope", tier="contact", params=PROTOTYPE)
    assert (c.status, c.tolerance, c.tolerance_name) == ("pass", 1e-3, "oracle_tier_contact")
    assert c.details["grade"] == "contact"
    c = run_known_check(_Roller(k, 1 + 3e-4), "slope", tier="tight_contact", params=PROTOTYPE)
    assert (c.status, c.tolerance) == ("fail", 1e-5)


def test_exact_slope_submission_passes_and_the_robot_is_the_given_one():
    from crossval.families.known.oracle import PART, run_known_check

    k = _k(PROTOTYPE)
    c = run_known_check(_Roller(k), "slope", params=PROTOTYPE)
    assert c.status == "pass" and c.value < 1e-12 and c.details["grade"] == "exact"
    # the same submission judged against the paper robot (k = 0.5333, not 0.4256) misses:
    # (1 + k_paper) / (1 + k_proto) - 1
    c = run_known_check(_Roller(k), "slope")
    assert c.status == "fail"
    assert c.value == pytest.approx((1 + _k(PAPER)) / (1 + k) - 1, rel=1e-8)
    # the part passes the robot and the tier through
    c = PART.run(_Roller(k), "known:slope", tier="qualitative", params=PROTOTYPE)
    assert (c.name, c.status, c.tolerance) == ("known:slope", "pass", 0.1)
    assert c.value < 1e-12


def test_sliding_submission_rolling_late_is_graded_qualitative_with_R_not_1():
    from crossval.families.known.oracle import run_known_check

    p = PROTOTYPE
    k = _k(p)
    t_star = 0.02
    v0 = t_star * 0.8 * p.g * (1 + k) / k  # the throw that slides for 20 ms at mu = 0.8
    sub = _Slider(p.R, k, t_star * (1 + 2e-3))
    c = run_known_check(sub, "sliding", tier="contact", params=p)
    assert sub.v0 == pytest.approx(v0, rel=1e-12)
    assert c.status == "fail" and c.tolerance == 1e-3
    assert c.value == pytest.approx(2e-3, rel=1e-6)
    assert c.details["grade"] == "qualitative" and c.where == "sliding, 0-0.06 s"
    assert c.details["measured"]["t_roll"] == pytest.approx(t_star * (1 + 2e-3), rel=1e-9)
    assert c.details["measured"]["v_roll"] == pytest.approx(v0 / (1 + k), rel=1e-12)
    assert c.details["expected"] == pytest.approx({"t_roll": t_star, "v_roll": v0 / (1 + k)},
                                                  rel=1e-12)
    # the speed after off by 5e-3 instead: the larger error is the check's
    c = run_known_check(_Slider(p.R, k, t_star, 1 + 5e-3), "sliding", tier="qualitative",
                        params=p)
    assert c.status == "pass" and c.value == pytest.approx(5e-3, rel=1e-6)
    assert c.note == "t* = v0 k / (mu g (1 + k)), v* = v0 / (1 + k); grade qualitative"


def test_failing_submissions_fail_with_their_one_line_reason():
    from crossval.families.known.oracle import run_known_check

    k = _k(PROTOTYPE)

    class Short(_Roller):
        def simulate_locked(self, q0, qd0, t, gravity=None):
            return super().simulate_locked(q0, qd0, t, gravity)[:, :9]

    class Inf(_Roller):
        def simulate_locked(self, q0, qd0, t, gravity=None):
            out = super().simulate_locked(q0, qd0, t, gravity)
            out[37, 15] = np.inf
            out[40, 2] = np.nan
            return out

    class Raises(_Roller):
        def simulate_locked(self, q0, qd0, t, gravity=None):
            raise RuntimeError("solver diverged\nat step 12")

    expected = {
        Short: "simulate_locked raised ValueError: simulate_locked returned shape (101, 9), "
               "expected (101, 18)",
        Inf: "simulate_locked raised ValueError: simulate_locked returned NaN or infinity at "
             "t = 0.37 s",
        Raises: "simulate_locked raised RuntimeError: solver diverged",
    }
    for cls, note in expected.items():
        c = run_known_check(cls(k), "slope", tier="contact", params=PROTOTYPE)
        assert (c.name, c.status, c.tolerance, c.tolerance_name) == (
            "known:slope", "fail", 1e-3, "oracle_tier_contact"), cls
        assert math.isinf(c.value) and c.quantity == "simulate_locked"
        assert c.where == "slope, 0-1 s" and c.note == note
        assert 0 <= c.seconds < 30 and c.details == {}


def test_skips_name_their_reason_and_never_pass():
    from crossval.families.known.oracle import KNOWN_CHECKS, PART, run_known_check

    assert KNOWN_CHECKS == tuple(f"known:{c}" for c in CASE_NAMES)
    assert PART.names() == [f"known:{c}" for c in CASE_NAMES] and PART.option == "known"
    assert PART.required("known:slope") == ("simulate_locked",)
    c = run_known_check(SimpleNamespace(simulate_locked=None), "slope")
    assert (c.name, c.status, c.note) == (
        "known:slope", "skip", "the implementation has no simulate_locked()")
    k = _k(PROTOTYPE)
    for case in ("rocking_1", "rocking_2", "routh"):
        c = run_known_check(_Roller(k), case, quick=True, params=PROTOTYPE)
        assert (c.name, c.status, c.note) == (
            f"known:{case}", "skip", "not run with quick (the full check runs it)")
    c = run_known_check(_Roller(k), "slope", quick=True, params=PROTOTYPE)
    assert c.status == "pass"
    c = run_known_check(_Roller(k), "sliding", params=PROTOTYPE)  # kind: exact by default
    assert (c.status, c.note) == ("skip", "applies to contact models only (known:sliding of an "
                                  "exact model: the exact model always rolls)")
    c = PART.run(_Slider(1.0, 0.5, 0.02), "known:rocking_1", quick=True)
    assert c.status == "skip"


# -- the finding ----------------------------------------------------------------------------------
def _finding_results(failed: bool = True) -> dict:
    def m(error, kind="exact", **measured):
        return {"error": error, "kind": kind, "measured": measured}

    cases = {
        "slope": {"models": {"lagrangian": m(1e-13), "pinocchio": m(1e-12),
                             "pybullet": m(0.0, "contact"), "mujoco": m(4e-4, "contact")}},
        "sliding": {"expected": {"t_roll": 0.02, "v_roll": 0.3}, "models": {
            "mujoco": m(0.177, "contact", t_roll=0.0235, v_roll=0.3003),
            "drake": m(1e-3, "contact", t_roll=0.0198, v_roll=0.2997)}},
        "rocking_1": {"models": {"lagrangian": m(2e-12), "pinocchio": m(1e-12),
                                 "mujoco": m(3e-3, "contact"), "drake": m(5e-3, "contact")}},
        "rocking_2": {"models": {"mujoco": m(6e-3, "contact"), "lagrangian": m(1e-12)}},
    }
    checks = [{"area": "known", "passed": not failed}, {"area": "known", "passed": True},
              {"area": "matrix", "passed": False}]
    return {"known_answers": {"cases": cases}, "checks": checks}


def test_finding_names_each_models_worst_case_and_why():
    from crossval.families.known.findings import PART, known_answers

    f = known_answers(_finding_results())
    assert f["id"] == "known_answers"
    assert f["title"] == "Known answers: where a model misses a closed form"
    assert f["verdict"] == "1 known-answer check(s) fail"
    # worst per model; a tie (pinocchio 1e-12 twice) keeps the first case; an error of 0 counts
    assert f["figures"] == {"lagrangian": {"error": 2e-12, "case": "rocking_1"},
                            "pinocchio": {"error": 1e-12, "case": "slope"},
                            "pybullet": {"error": 0.0, "case": "slope"},
                            "mujoco": {"error": 0.177, "case": "sliding"},
                            "drake": {"error": 5e-3, "case": "rocking_1"}}
    # mujoco: 23.5 ms against 20 ms is +17.5 %, a mean friction 0.02 / 0.0235 = 0.851 mu N;
    # v* 0.3003 / 0.3 - 1 = +1e-3. drake: 19.8 ms, -1.0 %, 1.010 mu N, v* -1e-3.
    assert f["evidence"] == (
        "Largest relative error to a closed form, per model: lagrangian 2.0e-12 (rocking_1), "
        "pinocchio 1.0e-12 (slope), pybullet 0.0e+00 (slope), mujoco 1.8e-01 (sliding), "
        "drake 5.0e-03 (rocking_1). "
        "Sliding to rolling (Coulomb friction, formula t* = 20 ms): mujoco rolls at 23.50 ms "
        "(+17.5%: a mean friction force of 0.851 mu N while sliding), v* +1.0e-03; drake rolls "
        "at 19.80 ms (-1.0%: a mean friction force of 1.010 mu N while sliding), v* -1.0e-03. "
        "The speed after is fixed by the angular momentum about the contact point whatever the "
        "friction law, so it holds everywhere; the time to roll measures the friction force "
        "while sliding (the slip needs a fixed friction impulse to vanish, so t* / t is the "
        "mean friction over mu N): a regularised soft friction (MuJoCo's) stays below mu N, an "
        "impulse solver can overshoot it. "
        "Rocking frequencies of the contact models: drake 5.0e-03, mujoco 6.0e-03 off the "
        "formula: a compliant contact sinks by its static penetration, which shortens the "
        "lever R - d (the softer the contact, the larger).")
    assert PART.collect(_finding_results()) == [f]
    ok = known_answers(_finding_results(failed=False))
    assert ok["verdict"] == "every model meets every closed form within its row"


def test_finding_leaves_out_what_did_not_run():
    from crossval.families.known.findings import PART, known_answers

    assert known_answers({"checks": []}) is None
    assert known_answers({"known_answers": {"cases": {}}, "checks": []}) is None
    assert known_answers({"known_answers": None, "checks": []}) is None
    assert PART.collect({"known_answers": {"cases": {}}, "checks": []}) == []
    r = _finding_results()
    r["known_answers"]["cases"]["sliding"]["models"] = {}  # no contact engine ran
    del r["known_answers"]["cases"]["rocking_2"]
    for m in r["known_answers"]["cases"]["rocking_1"]["models"].values():
        m["kind"] = "exact"
    f = known_answers(r)
    assert f["evidence"] == (
        "Largest relative error to a closed form, per model: lagrangian 2.0e-12 (rocking_1), "
        "pinocchio 1.0e-12 (slope), pybullet 0.0e+00 (slope), mujoco 3.0e-03 (rocking_1), "
        "drake 5.0e-03 (rocking_1).")
    # only rocking_2 ran: the rocking sentence reads it alone
    r = _finding_results()
    del r["known_answers"]["cases"]["rocking_1"]
    f = known_answers(r)
    assert f["evidence"].endswith("Rocking frequencies of the contact models: mujoco 6.0e-03 off "
                                  "the formula: a compliant contact sinks by its static "
                                  "penetration, which shortens the lever R - d (the softer the "
                                  "contact, the larger).")


# -- the report -----------------------------------------------------------------------------------
def _check(engine, quantity, where, value, bound, area="known") -> dict:
    return CheckResult(area, quantity, engine, where, value, bound, reason=f"row {engine}").as_dict()


def _report_results() -> dict:
    def model(measured, expected, formula, error, kind="exact"):
        return {"measured": measured, "expected": expected, "formula": formula, "error": error,
                "kind": kind}

    slope_f = "a = g sin(beta) / (1 + I / (M_t R^2))"
    cases = {
        "slope": {"models": {
            "lagrangian": model({"acceleration": 0.6387, "y_max": 0.0}, {"acceleration": 0.6387},
                                slope_f, 1e-13),
            "mujoco": model({"acceleration": 0.6515, "y_max": 2e-5}, {"acceleration": 0.6387},
                            slope_f, 0.02, "contact")},
            "not_applicable": {"drake": "drake's simulate has no locked="},
            "expected": {"acceleration": 0.6387}, "formula": slope_f, "wall_time_s": 1.5},
        "routh": {"models": {
            "lagrangian": model({"energy_drift": 1e-13, "jellett_drift": 2e-13,
                                 "routh_drift": 3e-13},
                                {"energy": 0.0, "jellett": 0.0, "routh": 0.0},
                                "E, J, Q constant", 3e-13),
            "drake": model({"energy_drift": 1e-5, "jellett_drift": 2e-5, "routh_drift": 3e-5},
                           {"energy": 0.0, "jellett": 0.0, "routh": 0.0}, "E, J, Q constant",
                           float("nan"), "contact")}},
        "rocking_1": {"models": {
            "mujoco": model({"omega": 2.53, "omega_per_amplitude": [2.52, 2.525]},
                            {"omega": 2.5}, "omega^2 = ...", 0.012, "contact")},
            "wall_time_s": 12.0},
    }
    energy = {"mujoco": {"scenarios": ["paper_single"], "where": "paper_single, 0-5 s"},
              "pinocchio": {"scenarios": ["paper_double"], "where": "paper_double, 0-3 s"}}
    checks = [
        _check("lagrangian", "known_answer", f"slope: {slope_f}", 1e-13, 1e-10),
        _check("mujoco", "known_answer", f"slope: {slope_f}", 0.02, 1e-3),
        _check("lagrangian", "known_answer", "routh: E, J, Q constant", 3e-13, 1e-10),
        _check("mujoco", "known_answer", "rocking_1: omega^2 = ...", 0.012, 0.05),
        _check("mujoco", "energy_drift", "paper_single, 0-5 s", 1e-7, 1e-5, area="trajectory"),
        _check("mujoco", "energy_drift", "paper_single 0-2 s", 8e-6, 1e-5, area="trajectory"),
        _check("mujoco", "energy_drift", "paper_free, 0-5 s", 9e-5, 1e-5, area="trajectory"),
        _check("drake", "energy_drift", "paper_single, 0-5 s", 1.0, 1e-5, area="trajectory"),
        _check("mujoco", "known_answer_x", "slope: other", 1.0, 1e-5),
    ]
    study = {"mujoco": {"case": "rocking_1"}, "drake": {"case": "slope"}}
    return {"engines": ["lagrangian", "mujoco", "drake", "pybullet"], "checks": checks,
            "known_answers": {"cases": cases, "not_run": {"sliding": "not run with --quick",
                                                          "rocking_2": "not run with --quick"},
                              "energy_work": energy, "settings_study": study}}


def test_known_values_write_names_values_and_units():
    from crossval.families.known.report import known_values

    v = {"acceleration": 0.6387, "t_roll": 2e-4, "path_error": 1e-9, "y": 0.0,
         "omega_per_amplitude": [2.5, 2.5001]}
    assert known_values(v) == ["acceleration = 0.6387 m/s^2", "t_roll = 2.00e-04 s",
                               "path_error = 1.00e-09", "y = 0 m",
                               "omega_per_amplitude = [2.5, 2.5] rad/s"]
    assert known_values(v, units=False) == ["acceleration 0.6387", "t_roll 2.00e-04",
                                            "path_error 1.00e-09", "y 0"]
    assert known_values({"amplitudes": (1.0, 0.5)}) == ["amplitudes = [1, 0.5]"]


def test_row_verdict_is_the_worst_cell():
    from crossval.families.known.report import row_verdict

    ok = {"severity": "pass", "verdict": "pass"}
    near = {"severity": "near", "verdict": "pass"}
    missing = {"severity": "near", "verdict": "NO CHECK"}
    bad = {"severity": "fail", "verdict": "FAIL"}
    na = {"kind": "not_applicable", "why": "x"}
    ms = ["a", "b", "c"]
    assert row_verdict([None, na, None], ms) == ("near", "no model ran")
    assert row_verdict([ok, None, ok], ms) == ("pass", "pass (2 of 2)")
    assert row_verdict([ok, near, na], ms) == ("near", "pass (2 of 2)")
    assert row_verdict([ok, missing, bad], ms) == ("fail", "FAIL: b, c")
    assert row_verdict([missing, ok, None], ms) == ("near", "FAIL: a")


def test_known_section_rows_cells_and_counts():
    from crossval.families.known.report import MISSING, known_answers

    s = known_answers(_report_results())
    # engines in order (pybullet never ran), then the others sorted
    assert s["models"] == ["lagrangian", "mujoco", "drake", "pinocchio"]
    slope, routh, rocking = s["rows"]
    assert slope["case"] == "slope" and slope["formula"] == "a = g sin(beta) / (1 + I / (M_t R^2))"
    assert slope["expected"] == ["acceleration = 0.6387 m/s^2"] and slope["wall_time"] == "1.5"
    lag, muj, dra, pin = slope["cells"]
    assert lag == {"kind": "checked", "measured": ["acceleration 0.6387", "y_max 0"],
                   "value": "1.00e-13", "bound": "<= 1.00e-10", "ratio": "0.001",
                   "severity": "pass", "verdict": "pass", "reason": "row lagrangian",
                   "grade": "exact", "grade_reason": ""}
    assert muj["verdict"] == "FAIL" and muj["severity"] == "fail" and muj["value"] == "0.02"
    assert muj["measured"] == ["acceleration 0.6515", "y_max 2.00e-05"] and muj["ratio"] == "20"
    assert dra == {"kind": "not_applicable", "why": "drake's simulate has no locked="}
    assert pin is None
    assert (slope["severity"], slope["verdict"]) == ("fail", "FAIL: mujoco")
    # routh: the formula and expected values from its first model, named as drifts
    assert routh["formula"] == "E, J, Q constant" and routh["wall_time"] == "-"
    assert routh["expected"] == ["energy_drift = 0", "jellett_drift = 0", "routh_drift = 0"]
    lag, muj, dra, pin = routh["cells"]
    assert lag["verdict"] == "pass" and muj is None and pin is None
    assert dra["verdict"] == "NO CHECK" and dra["reason"] == MISSING == (
        "no known_answer check in the results")
    assert dra["measured"] == ["energy_drift 1.00e-05", "jellett_drift 2.00e-05",
                               "routh_drift 3.00e-05"]
    assert (routh["severity"], routh["verdict"]) == ("near", "FAIL: drake")
    # rocking_1: no case-level expected: the model's; the per-amplitude list left out
    assert rocking["expected"] == ["omega = 2.5 rad/s"] and rocking["wall_time"] == "12"
    assert rocking["cells"][1]["measured"] == ["omega 2.53"]
    assert (rocking["severity"], rocking["verdict"]) == ("pass", "pass (1 of 1)")
    assert s["not_run"] == [{"case": "sliding", "reason": "not run with --quick"},
                            {"case": "rocking_2", "reason": "not run with --quick"}]
    assert s["counts"] == {"passed": 3, "failed": 2, "cases": 3, "not_run": 2}


def test_known_section_energy_work_row():
    from crossval.families.known.report import ENERGY_WORK_FORMULA, known_answers

    r = _report_results()
    ew = known_answers(r)["energy_work"]
    assert ew["formula"] == ENERGY_WORK_FORMULA == "E(t) - E(0) = sum_i tau_i (a_i(t) - a_i(0))"
    assert ew["scenarios"] == ["paper_double", "paper_single"]
    lag, muj, dra, pin = ew["cells"]
    assert lag is None and dra is None
    # mujoco: its two paper_single checks (not paper_free, not drake's); nearest: 8e-6 / 1e-5
    assert muj["measured"] == ["2 checks; nearest its bound: paper_single 0-2 s"]
    assert (muj["value"], muj["verdict"], muj["severity"]) == ("8.00e-06", "pass", "near")
    # pinocchio: no energy_drift check in the results: NO CHECK, its summary's where
    assert pin["measured"] == ["0 checks; nearest its bound: paper_double, 0-3 s"]
    assert pin["verdict"] == "NO CHECK" and pin["kind"] == "checked"
    assert (ew["severity"], ew["verdict"]) == ("near", "FAIL: pinocchio")
    # one failing check among them fails the cell, even when it is not the nearest
    r["checks"].append(_check("mujoco", "energy_drift", "paper_single, 0-1 s", math.inf, 1e-5))
    muj = known_answers(r)["energy_work"]["cells"][1]
    assert muj["verdict"] == "FAIL" and muj["measured"][0].startswith("3 checks")
    r["known_answers"]["energy_work"] = {}
    ew = known_answers(r)["energy_work"]
    assert (ew["severity"], ew["verdict"], ew["cells"], ew["scenarios"]) == (
        "near", "not run", [None, None, None], [])
    assert known_answers({"engines": [], "checks": []}) is None


def test_misses_name_each_value_against_the_formula_worst_first():
    from crossval.families.known.report import MISS_FRACTION, misses

    assert MISS_FRACTION == 0.01
    found = misses(_report_results())
    assert [(f["case"], f["model"]) for f in found] == [
        ("routh", "drake"), ("slope", "mujoco"), ("rocking_1", "mujoco")]
    drake, slope, rocking = found
    assert math.isnan(drake["error"]) and drake["study"] == ""
    assert drake["text"] == "drake misses the routh closed form (E, J, Q constant) by nan%."
    # (0.6515 - 0.6387) / 0.6387 = +2.004 %
    assert slope == {"case": "slope", "model": "mujoco", "error": 0.02, "study": "", "text":
                     "mujoco misses the slope closed form (a = g sin(beta) / (1 + I / (M_t "
                     "R^2))) by 2.0%: acceleration 0.6515 against 0.6387 m/s^2 (+2.00%)."}
    assert rocking["study"] == "#known-settings-mujoco"
    assert rocking["text"] == ("mujoco misses the rocking_1 closed form (omega^2 = ...) by "
                               "1.2%: omega 2.53 against 2.5 rad/s (+1.20%).")
    r = _report_results()
    r["known_answers"]["cases"]["rocking_1"]["models"]["mujoco"]["error"] = 0.01  # at the line
    assert [f["model"] for f in misses(r)] == ["drake", "mujoco"]
    assert misses({"checks": []}) == [] and misses({"known_answers": {"cases": None}}) == []


def test_deviations_tiny_ones_in_scientific_notation():
    from crossval.families.known.report import _deviations

    assert _deviations({"omega": 2.50001, "y": 1e-3, "t_roll": 0.0201, "v_roll": [1.0]},
                       {"omega": 2.5, "y": 0.0, "t_roll": 0.02, "v_roll": 1.0,
                        "speed": 1.0}) == [
        "omega 2.5 against 2.5 rad/s (+4.0e-06)", "t_roll 0.0201 against 0.02 s (+0.50%)"]
    assert _deviations({"path_error": 0.5}, {"path_error": 0.4}) == [
        "path_error 0.5 against 0.4 (+25.00%)"]
    assert _deviations({"omega": 2.0}, {"omega": "2"}) == []
    # |d| exactly 1e-4 is written as a percentage
    assert _deviations({"y": 10001.0}, {"y": 10000.0}) == ["y 1.00e+04 against 1.00e+04 m (+0.01%)"]


def _study() -> dict:
    def row(cone, imp, k, err, pen, own=False):
        return {"cone": cone, "impratio": imp, "timeconst": k * 1e-4, "timeconst_dt": k,
                "error": err, "measured": {"t_roll": 0.02 * (1 + err)}, "penetration": pen,
                "own": own}

    return {"model": "mujoco", "case": "sliding", "formula": "t* = v0 k / (mu g (1 + k))",
            "expected": {"t_roll": 0.02, "v_roll": 0.2943}, "dt": 1e-4,
            "own": {"cone": "elliptic", "impratio": 100.0, "solref": [5e-4, 1.0],
                    "error": 0.1767, "penetration": 3.1e-6},
            "rows": [row("elliptic", 100.0, 1, 0.4035, 4.5e-7),
                     row("elliptic", 100.0, 2, 0.4035, 4.5e-7),
                     row("elliptic", 100.0, 5, 0.1767, 3.1e-6, True),
                     row("pyramidal", 1.0, 1, 0.3547, 6.3e-6),
                     row("pyramidal", 1.0, 2, 0.3547, 6.3e-6),
                     row("pyramidal", 1.0, 50, 1.631e-4, 2.06e-3)],
            "wall_time_s": 2.35}


def test_settings_study_table_and_sentence():
    from crossval.families.known.report import _study_text, settings_study

    st = _study()
    (s,) = settings_study({"known_answers": {"settings_study": {"mujoco": st}}})
    assert (s["model"], s["case"], s["formula"], s["dt"], s["wall_time"]) == (
        "mujoco", "sliding", "t* = v0 k / (mu g (1 + k))", "1.00e-04", "2.35")
    assert s["expected"] == ["t_roll = 0.02 s", "v_roll = 0.2943 m/s"]
    assert len(s["rows"]) == 6
    assert s["rows"][2] == {"cone": "elliptic", "impratio": "100", "timeconst": "5.00e-04 s (5 dt)",
                            "measured": ["t_roll = 0.02353 s"], "error": "0.1767",
                            "percent": "17.670%", "penetration": "3.10e-06", "grade": "none",
                            "own": True, "severity": "near"}
    best = s["rows"][5]
    assert (best["error"], best["percent"], best["grade"], best["severity"], best["own"]) == (
        "1.63e-04", "0.016%", "contact", "pass", False)
    assert s["rows"][0]["grade"] == "none" and s["rows"][3]["impratio"] == "1"
    text = ("At its own settings (elliptic cone, impratio 100, solref time constant 5.00e-04 s "
            "= 5 dt) mujoco misses the sliding closed form by 17.7%, its worst case in this run. "
            "With that cone and impratio the error is 40.35% at 1 dt, 40.35% at 2 dt, 17.67% at "
            "5 dt. The grid's best setting (pyramidal cone, impratio 1, 50 dt) misses it by "
            "0.016%, the shell sinking up to 0.00206 m (own settings: 3.10e-06 m).")
    refsafe = (" 1 dt measures exactly as 2 dt at every cone and impratio: a time constant "
               "below 2 dt is raised to 2 dt (MuJoCo's refsafe rule, max(solref[0], 2 dt)).")
    assert s["text"] == text + refsafe
    st["rows"][4]["error"] = 0.36  # 2 dt no longer measures as 1 dt
    assert _study_text(st) == text
    st["own"]["impratio"] = 10.0  # no row at the own cone and impratio
    assert "With that cone" not in _study_text(st)
    for r in st["rows"]:
        r["timeconst_dt"] = 5
    assert _study_text(st).endswith("(own settings: 3.10e-06 m).")  # no 1 dt, no 2 dt rows
    assert settings_study({"known_answers": {}}) == [] and settings_study({}) == []


def test_row_at_the_miss_fraction_is_a_pass():
    from crossval.families.known.report import _study_row

    r = {"cone": "elliptic", "impratio": 1.0, "timeconst": 2e-3, "timeconst_dt": 20,
         "error": 0.01, "measured": {"omega": 2.5}, "penetration": 0.0, "own": False}
    row = _study_row(r)
    assert row["severity"] == "pass" and row["percent"] == "1.000%"
    assert row["timeconst"] == "0.002 s (20 dt)" and row["penetration"] == "0"
    assert row["grade"] == "qualitative" and row["measured"] == ["omega = 2.5 rad/s"]
    r["error"] = 0.0101
    assert _study_row(r)["severity"] == "near"


def test_verdict_counts_and_names_the_failing():
    from crossval.families.known.report import verdict

    r = _report_results()
    # five known-area checks (the known_answer_x one too), two failing, both mujoco's on slope
    assert verdict(r) == ("Known answers (closed forms, no model as the reference): 3 of 5 "
                          "within their bounds; failing: slope (mujoco); not run, and not "
                          "counted as passing: sliding, rocking_2.")
    r["checks"] = [c for c in r["checks"] if c["passed"]]
    r["known_answers"]["not_run"] = {}
    assert verdict(r) == ("Known answers (closed forms, no model as the reference): 3 of 3 "
                          "within their bounds.")
    assert verdict({"checks": []}) == "" and verdict({"known_answers": {}, "checks": []}) == ""


def test_report_part_section_summary_and_links():
    from crossval.families.known.report import PART

    r = _report_results()
    r["known_answers"]["settings_study"] = {"mujoco": {**_study(), "case": "rocking_1"}}
    s = PART.section(r)
    assert s["miss_fraction"] == "1%" and len(s["misses"]) == 3
    assert s["misses"][2]["study"] == "#known-settings-mujoco"
    assert [x["case"] for x in s["settings_study"]] == ["rocking_1"]
    assert s["rows"][0]["case"] == "slope"
    assert PART.section({"checks": [], "engines": []}) is None
    assert (PART.anchor, PART.template) == ("known-answers", "known.html.j2")
    assert PART.title == "Known answers: every model against closed-form physics"
    summ = PART.summary(r)
    assert summ.verdict.startswith("Known answers (closed forms") and summ.area_links == {
        "known": "#known-answers"}
    assert summ.areas == {"known": "every model against closed-form answers (the locked robot "
                                   "rolling, rocking, on a slope, as a Routh sphere, sliding)"}
    assert summ.quick == "three known-answer cases"
    assert PART.summary({"checks": []}).area_links == {}
    assert PART.links({"id": "known_answers"}, r) == [("known answers", "#known-answers")]
    assert PART.links({"id": "other"}, r) == []


# -- the run part ---------------------------------------------------------------------------------
def _ctx(quick: bool, params=PAPER):
    from crossval.families.base import RunContext

    return RunContext(options=SimpleNamespace(quick=quick), params=params,
                      engines=("mujoco", "drake"), reference="lagrangian")


def test_cases_for_a_run_and_their_jobs():
    from crossval.families.known import run as known_run
    from crossval.families.known.run import PART, known_cases_for, known_job

    kept, not_run = known_cases_for(SimpleNamespace(quick=True))
    assert kept == ("straight_line", "slope", "sliding")
    why = "not run with --quick (crossval run without --quick runs it)"
    assert not_run == {"rocking_1": why, "rocking_2": why, "routh": why}
    assert known_cases_for(SimpleNamespace(quick=False)) == (CASE_NAMES, {})
    plan = PART.plan(_ctx(True, PROTOTYPE))
    assert [j.key for j in plan.jobs] == [("known", c) for c in kept]
    assert all(j.fn is known_job and j.args == (j.key[1], ("lagrangian", "mujoco", "drake"),
                                                PROTOTYPE) for j in plan.jobs)
    assert [j.label for j in plan.jobs] == [f"known answer {c}" for c in kept]
    assert [j.cost_s for j in plan.jobs] == [2.4, 2.3, 0.5]
    assert plan.found == {"not_run": not_run}
    full = PART.plan(_ctx(False))
    assert [j.cost_s for j in full.jobs] == [2.4, 12.7, 11.7, 2.3, 4.9, 0.5]
    assert known_run.STUDY_KEY == ("known_study", "settings")


def test_a_case_job_on_the_reference_of_the_prototype():
    from crossval.families.known.run import known_job

    out = known_job("slope", ("lagrangian",), PROTOTYPE)
    r = out["models"]["lagrangian"]
    assert r["expected"]["acceleration"] == pytest.approx(
        PROTOTYPE.g * math.sin(0.1) / (1 + _k(PROTOTYPE)), rel=1e-12)
    assert r["error"] < 1e-9 and 0 < out["wall_time_s"] < 60 and out["case"] == "slope"


def test_known_checks_one_per_case_and_model():
    from crossval.checks.tolerances import tolerance
    from crossval.families.known.run import known_checks

    known = {"slope": {"models": {
        "lagrangian": {"formula": "a = f", "error": 1e-13, "expected": {"acceleration": 1.0},
                       "measured": {"acceleration": 1.0}},
        "mujoco": {"formula": "a = f", "error": 0.5, "expected": {"acceleration": 1.0},
                   "measured": {"acceleration": 1.5}}}},
        "sliding": {"models": {"mujoco": {"formula": "t* = f", "error": 0.2, "expected": {},
                                          "measured": {"t_roll": 0.024}}}}}
    lag, muj, sl = known_checks(known)
    assert (lag.area, lag.quantity, lag.engine, lag.where, lag.value) == (
        "known", "known_answer", "lagrangian", "slope: a = f", 1e-13)
    assert lag.bound == tolerance("known_answer", "lagrangian", case="slope").bound
    assert lag.passed and not muj.passed and muj.engine == "mujoco"
    assert muj.details == {"expected": {"acceleration": 1.0}, "measured": {"acceleration": 1.5}}
    assert sl.where == "sliding: t* = f"
    assert sl.bound == tolerance("known_answer", "mujoco", case="sliding").bound
    assert known_checks({}) == []


def test_energy_work_reads_the_torque_scenarios_energy_drift():
    from crossval.families.known.run import energy_work_summary
    from crossval.foundations.scenarios import SCENARIOS

    torque = [n for n, s in SCENARIOS.items() if np.any(s.tau)]
    free = [n for n, s in SCENARIOS.items() if not np.any(s.tau)]
    a, b = torque[:2]

    def c(engine, where, value, quantity="energy_drift"):
        return CheckResult("trajectory", quantity, engine, where, value, 1e-6 * (1 + value))

    checks = [c("mujoco", f"{a}, 0-5 s", 2e-7), c("mujoco", f"{b} 0-2 s", 5e-7),
              c("mujoco", f"{a}, 0-1 s", 1e-7), c("mujoco", f"{free[0]}, 0-5 s", 1.0),
              c("mujoco", "no_such_scenario, 0-5 s", 2.0), c("mujoco", f"{a}, 0-5 s", 3.0, "x"),
              c("drake", f"{a}, 0-5 s", 0.0)]
    out = energy_work_summary(checks)
    assert out["mujoco"] == {"worst": 5e-7, "bound": 1e-6 * (1 + 5e-7), "where": f"{b} 0-2 s",
                             "scenarios": [a, b, a]}
    assert out["drake"] == {"worst": 0.0, "bound": 1e-6, "scenarios": [a]}
    assert energy_work_summary([]) == {}


def test_worst_cases_and_the_settings_study_followup():
    from crossval.families.known.run import PART, STUDY_KEY, worst_cases
    from crossval.families.known.settings_study import settings_study_job

    outputs = {("known", "slope"): {"models": {"mujoco": {"error": 1e-3},
                                               "lagrangian": {"error": 1e-13},
                                               "drake": {"error": 0.5}}},
               ("known", "sliding"): {"models": {"mujoco": {"error": 0.17},
                                                 "drake": {"error": 0.2}}},
               ("known", "rocking_1"): {"case": "rocking_1", "not_run": "no body"}}
    assert worst_cases(outputs) == {"mujoco": "sliding"}  # only MuJoCo is studied
    ctx = _ctx(True, PROTOTYPE)
    plan = PART.plan(ctx)
    assert PART.followups(ctx, plan, ("known", "slope"), dict(list(outputs.items())[:2])) == []
    (job,) = PART.followups(ctx, plan, ("known", "slope"), outputs)
    assert (job.key, job.fn, job.args) == (STUDY_KEY, settings_study_job,
                                           ({"mujoco": "sliding"}, PROTOTYPE))
    assert PART.followups(ctx, plan, STUDY_KEY, {**outputs, STUDY_KEY: {}}) == []
    no_mujoco = {k: {"models": {n: r for n, r in v.get("models", {}).items() if n != "mujoco"}}
                 for k, v in outputs.items()}
    assert PART.followups(ctx, plan, ("known", "slope"), no_mujoco) == []


def test_collect_puts_cases_not_run_energy_work_and_study_together():
    from crossval.families.known.run import PART, STUDY_KEY
    from crossval.foundations.scenarios import SCENARIOS

    a = next(n for n, s in SCENARIOS.items() if np.any(s.tau))
    ctx = _ctx(True)
    plan = PART.plan(ctx)
    slope = {"case": "slope", "models": {"lagrangian": {
        "formula": "a = f", "error": 1e-13, "expected": {}, "measured": {}}}}
    outputs = {("known", "slope"): slope,
               ("known", "sliding"): {"case": "sliding", "not_run": "no isotropic body"},
               STUDY_KEY: {"mujoco": {"case": "sliding"}}}
    earlier = [CheckResult("trajectory", "energy_drift", "mujoco", f"{a}, 0-5 s", 1e-8, 1e-6)]
    got = PART.collect(ctx, plan, outputs, earlier)
    (check,) = got.checks
    assert (check.engine, check.where) == ("lagrangian", "slope: a = f")
    ka = got.data["known_answers"]
    assert ka["cases"] == {"slope": slope}
    assert ka["not_run"] == {**plan.found["not_run"], "sliding": "no isotropic body"}
    assert ka["energy_work"] == {"mujoco": {"worst": 1e-8, "bound": 1e-6, "where": f"{a}, 0-5 s",
                                            "scenarios": [a]}}
    assert ka["settings_study"] == {"mujoco": {"case": "sliding"}}
    assert PART.collect(ctx, plan, {}, [])
    assert PART.collect(ctx, plan, {}, []).data["known_answers"]["settings_study"] == {}


# -- the settings study on a toy contact model ----------------------------------------------------
class _ToyContact:
    """A contact model with MuJoCo's settings keywords: it rolls down the slope with its
    acceleration off by ``timeconst / 1 s`` (+ 1e-3 with the pyramidal cone, + 1e-4 x impratio)
    and sinks by ``timeconst / 10`` (length); own settings elliptic, impratio 1, 5 dt."""

    name = "toy"
    capabilities = SimpleNamespace(contact=True, locked_runs=True, kind="contact", friction=0.8)
    dt = 1e-3

    def __init__(self, k):
        self.k, self.calls = k, []

    def simulate(self, state, t_end, *, n_samples, locked, gravity, impratio=1.0,
                 solref=(5e-3, 1.0), cone="elliptic"):
        self.calls.append((t_end, n_samples, locked, gravity, impratio, tuple(solref), cone))
        q0, qd0 = state
        t = np.linspace(0.0, t_end, n_samples)
        err = solref[0] + (1e-3 if cone == "pyramidal" else 0.0) + 1e-4 * impratio
        a = gravity[0] / (1 + self.k) * (1 + err)
        q = np.tile(q0, (n_samples, 1))
        q[:, 3] = 0.5 * a * t**2
        qd = np.zeros_like(q)
        qd[:, 3] = a * t
        return SimpleNamespace(t=t, q=q, qd=qd, height=np.full(n_samples, 1.0 - solref[0] / 10),
                               settings={"dt": self.dt, "solref": [solref[0], solref[1]],
                                         "cone": cone, "impratio": impratio})


def test_settings_study_grid_on_a_toy_contact_model():
    from crossval.families.known import settings_study as ss
    from crossval.known import cases

    k = _k(PAPER)
    toy = _ToyContact(k)
    assert ss.studied(toy)
    st = ss.study_model(toy, "slope", PAPER)
    assert (st["model"], st["case"], st["dt"]) == ("toy", "slope", 1e-3)
    assert st["formula"] == "a = g sin(beta) / (1 + I / (M_t R^2))"
    assert st["expected"]["acceleration"] == pytest.approx(
        PAPER.g * math.sin(0.1) / (1 + k), rel=1e-12)
    assert st["own"] == {"cone": "elliptic", "impratio": 1.0, "solref": [5e-3, 1.0],
                         "error": pytest.approx(5e-3 + 1e-4, rel=1e-8),
                         "penetration": pytest.approx(5e-4, rel=1e-9)}
    assert len(st["rows"]) == 30 and 0 < st["wall_time_s"] < 30
    grid = [(r["cone"], r["timeconst_dt"], r["impratio"]) for r in st["rows"]]
    assert grid == [(c, n, i) for c in ("elliptic", "pyramidal") for n in (1, 2, 5, 20, 50)
                    for i in (1.0, 10.0, 100.0)]
    for r in st["rows"]:
        tc = r["timeconst_dt"] * 1e-3
        err = tc + (1e-3 if r["cone"] == "pyramidal" else 0.0) + 1e-4 * r["impratio"]
        assert r["timeconst"] == pytest.approx(tc, rel=1e-15)
        assert r["error"] == pytest.approx(err, rel=1e-8)
        assert r["measured"]["acceleration"] == pytest.approx(
            PAPER.g * math.sin(0.1) / (1 + k) * (1 + err), rel=1e-10)
        assert r["penetration"] == pytest.approx(tc / 10, rel=1e-9)
        assert r["own"] == ((r["cone"], r["impratio"], r["timeconst_dt"]) == ("elliptic", 1.0, 5))
    # every run: the set-up's horizon and samples, locked, its gravity; the own damping kept
    assert {c[:4] for c in toy.calls} == {(1.0, 101, True, (PAPER.g * math.sin(0.1), 0.0,
                                                           -PAPER.g * math.cos(0.1)))}
    assert toy.calls[0][4:] == (1.0, (5e-3, 1.0), "elliptic")  # the own settings' run
    assert {c[5][1] for c in toy.calls} == {1.0} and len(toy.calls) == 31
    s = cases.setup("slope", PAPER, "contact", 0.8)
    one = ss.run_setting(toy, s, PAPER, cone="pyramidal", impratio=10.0, solref=(2e-3, 0.5))
    assert one["error"] == pytest.approx(2e-3 + 1e-3 + 1e-3, rel=1e-8)
    assert one["settings"] == {"dt": 1e-3, "solref": [2e-3, 0.5], "cone": "pyramidal",
                               "impratio": 10.0}
    assert one["penetration"] == pytest.approx(2e-4, rel=1e-9)


def test_which_models_are_studied_and_the_job():
    from crossval.engines import engine_class
    from crossval.families.known import settings_study as ss

    assert ss.SETTINGS == ("impratio", "solref", "cone")
    assert ss.worst_case({"slope": 1e-3, "sliding": 0.2, "routh": 0.1}) == "sliding"
    assert ss.worst_case({}) is None
    assert ss.studied(engine_class("mujoco"))
    assert not any(ss.studied(engine_class(n)) for n in ("drake", "pybullet", "lagrangian"))

    class NoKeywords(_ToyContact):
        def simulate(self, state, t_end, *, n_samples, locked, gravity, impratio=1.0,
                     solref=(5e-3, 1.0)):
            return super().simulate(state, t_end, n_samples=n_samples, locked=locked,
                                    gravity=gravity, impratio=impratio, solref=solref)

    assert not ss.studied(NoKeywords(0.5))
    exact = _ToyContact(0.5)
    exact.capabilities = SimpleNamespace(contact=False, locked_runs=True, kind="exact")
    assert not ss.studied(exact)
    unlocked = _ToyContact(0.5)
    unlocked.capabilities = SimpleNamespace(contact=True, locked_runs=False, kind="contact")
    assert not ss.studied(unlocked)
    # the job studies the models that take part only (the Lagrangian does not)
    assert ss.settings_study_job({"lagrangian": "slope"}, PAPER) == {}


# -- the sweep's cases and rows -------------------------------------------------------------------
def test_known_case_columns_and_robot():
    from crossval.families.known.sweep import KnownCase

    kc = KnownCase(seed=3, known="routh", parameters=(("tilt", 0.5), ("spin", -4.0),
                                                       ("roll", 1.0)),
                   m=0.5, r_p=0.4, bob_inertia=1e-4, index=4)
    assert (kc.params.name, kc.params.m, kc.params.r_p, kc.params.bob_inertia) == (
        "sweep", 0.5, 0.4, 1e-4)
    assert kc.params.R == PAPER.R and kc.varied and kc.kind == "routh"
    assert kc.overrides == {"tilt": 0.5, "spin": -4.0, "roll": 1.0}
    cols = kc.columns()
    assert math.isnan(cols.pop("t_end")) and math.isnan(cols.pop("known_answer"))
    assert math.isnan(cols.pop("bound_known_answer"))
    assert cols == {"case": 4, "seed": 3, "kind": "routh", "known": "routh", "known_tilt": 0.5,
                    "known_spin": -4.0, "known_roll": 1.0, "m": 0.5, "r_p": 0.4,
                    "bob_inertia": 1e-4, "b_motor": 0.0, "b_roll": 0.0, "varied": True}
    assert kc.as_dict() == {"seed": 3, "known": "routh", "parameters": kc.parameters, "m": 0.5,
                            "r_p": 0.4, "bob_inertia": 1e-4, "index": 4}
    paper = KnownCase(seed=1, known="sliding")
    assert paper.params is PAPER and not paper.varied and paper.index == -1
    assert paper.overrides == {} and paper.columns()["varied"] is False


def test_known_row_of_a_planted_result():
    from crossval.checks.tolerances import tolerance
    from crossval.families.known.sweep import KnownCase, known_row

    kc = KnownCase(seed=2, known="slope", parameters=(("beta", 0.2),), index=1)
    bound = tolerance("known_answer", "mujoco", case="slope").bound
    res = {"formula": "a = f", "error": 0.5, "t_end": 2.0, "wall_time_s": 0.25,
           "expected": {"acceleration": 1.0}, "measured": {"acceleration": 1.5}}
    row = known_row(kc, "mujoco", res, 0.125)
    assert (row["status"], row["failing"], row["engine"], row["known_answer"]) == (
        "fail", "known_answer", "mujoco", 0.5)
    assert row["bound_known_answer"] == bound and row["worst_ratio"] == 0.5 / bound
    assert row["message"] == f"known_answer mismatch (mujoco, slope: a = f): 5.00e-01 > {bound:.0e}"
    assert (row["t_end"], row["horizon"], row["wall_s"], row["known_d"]) == (2.0, 2.0, 0.25, 0.125)
    assert row["known_expected"] == '{"acceleration": 1.0}'
    assert row["known_measured"] == '{"acceleration": 1.5}'
    assert (row["kind"], row["known_beta"], row["case"], row["seed"]) == ("slope", 0.2, 1, 2)
    ok = known_row(kc, "mujoco", {**res, "error": bound / 4})
    assert ok["status"] == "pass" and ok["message"] == "" and math.isnan(ok["known_d"])


class _ToyModel:
    """A model adapter for the sweep's rows: ``simulate`` raises ``exc``."""

    def __init__(self, kind, exc):
        self.name, self.exc = "toy", exc
        self.capabilities = SimpleNamespace(kind=kind, friction=0.8, locked_runs=True,
                                            contact=kind == "contact")

    def simulate(self, *args, **kw):
        raise self.exc


def test_model_rows_skipped_error_and_timeout():
    from crossval.families.common.deadline import CaseTimeout
    from crossval.families.known.sweep import KnownCase, _model_row

    kc = KnownCase(seed=2, known="sliding", index=0)
    row = _model_row(kc, "toy", _ToyModel("exact", RuntimeError("never")), 0.0)
    assert (row["status"], row["message"], row["known_d"]) == (
        "skipped", "sliding applies to contact models only (toy is exact)", 0.0)
    row = _model_row(kc, "toy", _ToyModel("contact", RuntimeError("boom\nsecond line")), 0.5)
    assert (row["status"], row["message"], row["known_d"]) == ("error", "RuntimeError: boom", 0.5)
    assert (row["engine"], row["seed"], row["known"]) == ("toy", 2, "sliding")
    assert 0 <= row["wall_s"] < 10 and math.isnan(row["known_answer"])
    with pytest.raises(CaseTimeout):
        _model_row(kc, "toy", _ToyModel("contact", CaseTimeout()), 0.0)


def test_known_sweep_part():
    from crossval.families.known import sweep as ks

    part = ks.PART
    assert (part.option, part.kinds, part.noun) == ("known", CASE_NAMES, "known-answer")
    assert part.cases(3, 11, first_index=2) == ks.make_known_cases(3, 11, 2)
    assert [c.index for c in part.cases(3, 11, first_index=2)] == [2, 3, 4]
    assert part.case(ks.known_seeds(1, 11)[0]) == ks.make_known_case(ks.known_seeds(1, 11)[0])
    assert part.task() is ks.run_known_task
    assert ks.KNOWN_ENTROPY == 17 and ks.DRAWN == CASE_NAMES
    kc = ks.KnownCase(seed=1, known="straight_line", parameters=(("speed", 0.5),), index=2)
    rows = part.run_case(kc, ("mujoco",))
    assert [(r["engine"], r["status"]) for r in rows] == [("lagrangian", "pass"),
                                                          ("mujoco", "pass")]
    ref = rows[0]
    assert abs(ref["known_d"]) < 1e-12 and (ref["t_end"], ref["horizon"]) == (1.0, 1.0)
    assert ref["known_expected"] == '{"speed": 0.5, "y": 0.0, "omega_y": 0.5}'
    assert ref["known_answer"] < 1e-12 and ref["known_speed"] == 0.5
    task = ks.run_known_task(kc, ("mujoco",))
    assert task["seed"] == 1 and [r["engine"] for r in task["rows"]] == ["lagrangian", "mujoco"]


def test_draw_parameters_in_their_ranges_for_every_case():
    from crossval.families.known import sweep as ks

    rng = np.random.default_rng(5)
    for _ in range(20):
        (name, v), = ks._draw_parameters("straight_line", rng)
        assert name == "speed" and 0.2 <= v <= 2.0
        (name, v), = ks._draw_parameters("slope", rng)
        assert name == "beta" and 0.02 <= v <= 0.3
        (t, tilt), (s, spin), (r, roll) = ks._draw_parameters("routh", rng)
        assert (t, s, r) == ("tilt", "spin", "roll")
        assert 0.1 <= tilt <= 0.8 and 2.0 <= abs(spin) <= 6.0 and -1.5 <= roll <= 1.5
    assert ks._draw_parameters("rocking_2", rng) == (("amplitude", 2e-3),)
    assert ks._draw_parameters("sliding", rng) == ()
    spins = [ks._draw_parameters("routh", np.random.default_rng(s))[1][1] for s in range(40)]
    assert min(spins) < 0 < max(spins)


# -- edges of the section, the finding and the oracle ---------------------------------------------
def test_known_section_with_parts_missing():
    from crossval.families.known.report import MISSING, known_answers

    # no energy_work, no not_run; a case whose models all were not applicable; a model
    # without expected and formula; the case's own expected and formula come first
    r = {"engines": ["lagrangian", "pybullet"], "checks": [], "known_answers": {"cases": {
        "slope": {"models": {}, "not_applicable": {"pybullet": "no locked runs"}},
        "routh": {"models": {"lagrangian": {"measured": {"energy_drift": 0.0}, "error": 0.0}}},
        "straight_line": {"models": {"lagrangian": {"measured": {"speed": 1.0},
                                                    "expected": {"speed": 2.0},
                                                    "formula": "model's", "error": 0.5}},
                          "expected": {"speed": 1.0}, "formula": "x = v0 t"}}}}
    s = known_answers(r)
    assert s["models"] == ["lagrangian", "pybullet"]
    slope, routh, line = s["rows"]
    assert (slope["formula"], slope["expected"], slope["cells"]) == (
        "", [], [None, {"kind": "not_applicable", "why": "no locked runs"}])
    assert (slope["severity"], slope["verdict"]) == ("near", "no model ran")
    assert (routh["formula"], routh["expected"]) == ("", [])
    assert routh["cells"][0]["reason"] == MISSING
    assert (line["formula"], line["expected"]) == ("x = v0 t", ["speed = 1 m/s"])
    assert s["not_run"] == [] and s["energy_work"]["verdict"] == "not run"
    assert s["counts"] == {"passed": 0, "failed": 2, "cases": 3, "not_run": 0}
    # no cases at all: only the cases not run
    s = known_answers({"engines": [], "checks": [], "known_answers": {"not_run": {"routh": "x"}}})
    assert s["rows"] == [] and s["not_run"] == [{"case": "routh", "reason": "x"}]
    assert s["models"] == []


def test_known_section_cells_key_on_the_case_before_the_first_colon():
    from crossval.families.known.report import known_answers, verdict

    f = "t*: v0 k / (mu g (1 + k))"  # a formula with a colon of its own
    r = {"engines": ["mujoco"], "known_answers": {"cases": {"sliding": {"models": {"mujoco": {
        "measured": {"t_roll": 0.03}, "expected": {"t_roll": 0.02}, "formula": f,
        "error": 0.5}}}}},
        "checks": [_check("mujoco", "known_answer", f"sliding: {f}", 0.5, 0.2)]}
    (row,) = known_answers(r)["rows"]
    assert row["cells"][0]["verdict"] == "FAIL" and row["cells"][0]["value"] == "0.5"
    assert verdict(r).endswith("0 of 1 within their bounds; failing: sliding (mujoco).")


def test_energy_work_cell_fails_on_any_failing_check_and_names_a_missing_where():
    from crossval.families.known.report import MISSING, known_answers

    # a check that must stay above a negative bound passes at -0.5 with value/bound "inf":
    # it is the nearest its bound, and the failing one still fails the cell
    above = CheckResult("trajectory", "energy_drift", "mujoco", "paper_single, 0-1 s", -0.5,
                        -1.0, expect_above=True).as_dict()
    r = {"engines": ["mujoco", "drake"], "known_answers": {"cases": {}, "energy_work": {
        "mujoco": {"scenarios": ["paper_single"]}, "drake": {"scenarios": ["paper_double"]}}},
        "checks": [above, _check("mujoco", "energy_drift", "paper_single, 0-5 s", 2e-5, 1e-5)]}
    muj, dra = known_answers(r)["energy_work"]["cells"]
    assert muj["verdict"] == "FAIL"
    assert muj["measured"] == ["2 checks; nearest its bound: paper_single, 0-1 s"]
    assert dra["measured"] == ["0 checks; nearest its bound: -"]
    assert (dra["verdict"], dra["reason"]) == ("NO CHECK", MISSING)


def test_known_values_skips_lists_wherever_they_are():
    from crossval.families.known.report import known_values

    v = {"omega_per_amplitude": [2.5, 2.5001], "omega": 2.5, "speed": 1.0}
    assert known_values(v, units=False) == ["omega 2.5", "speed 1"]


def test_misses_and_verdict_with_several_values_and_failures():
    from crossval.families.known.report import misses, verdict

    r = {"known_answers": {"cases": {"sliding": {"models": {"mujoco": {
        "measured": {"t_roll": 0.0235, "v_roll": 0.3003}, "expected": {"t_roll": 0.02,
                                                                       "v_roll": 0.3},
        "formula": "t*", "error": 0.175}}}}, "not_run": {}},
        "checks": [_check("mujoco", "known_answer", "sliding: t*", 0.175, 0.01),
                   _check("drake", "known_answer", "slope: a", 0.5, 0.01)]}
    (m,) = misses(r)
    assert m["text"] == ("mujoco misses the sliding closed form (t*) by 17.5%: t_roll 0.0235 "
                         "against 0.02 s (+17.50%), v_roll 0.3003 against 0.3 m/s (+0.10%).")
    assert verdict(r) == ("Known answers (closed forms, no model as the reference): 0 of 2 "
                          "within their bounds; failing: sliding (mujoco), slope (drake).")


def test_finding_states_the_formulas_time_to_roll():
    from crossval.families.known.findings import known_answers

    r = {"checks": [], "known_answers": {"cases": {"sliding": {
        "expected": {"t_roll": 1.0, "v_roll": 2.0},
        "models": {"drake": {"error": 0.5, "kind": "contact",
                             "measured": {"t_roll": 1.5, "v_roll": 2.0}}}}}}}
    text = known_answers(r)["evidence"]
    # 1.5 s against 1 s: +50 %, a mean friction 1 / 1.5 = 0.667 mu N
    assert ("Sliding to rolling (Coulomb friction, formula t* = 1000 ms): drake rolls at "
            "1500.00 ms (+50.0%: a mean friction force of 0.667 mu N while sliding), v* "
            "+0.0e+00.") in text


def test_slip_across_the_rolling_axis():
    from crossval.families.known.oracle import _slip

    q = np.zeros((2, 9))
    q[:, 1] = math.pi / 2
    qd = np.zeros((2, 9))
    qd[:, 1] = 1.0  # theta rate at phi = 0: world spin +1 about x, rolls toward -y
    qd[0, 4] = -0.165  # rolling at R = 0.165: yd = -R W_x
    qd[1, 4] = 0.165  # the opposite way: slip 2 R
    assert _slip(q, qd, 0.165) == pytest.approx([0.0, 0.33], abs=1e-15)


def test_the_full_check_runs_the_long_cases_and_names_the_check_it_was_given():
    from crossval.families.known.oracle import PART, run_known_check

    k = _k(PAPER)
    # rocking runs without quick (the roller reads a gravity vector it is not given: it
    # raises, a failure, never a skip)
    for c in (run_known_check(_Roller(k), "rocking_1"), PART.run(_Roller(k), "known:rocking_1")):
        assert (c.status, c.quantity) == ("fail", "simulate_locked")
        assert c.where.startswith("rocking_1, 0-")
        assert c.note.startswith("simulate_locked raised TypeError: ")
    c = PART.run(SimpleNamespace(), "known:slope:v2")
    assert (c.name, c.status) == ("known:slope:v2", "skip")
    # the time of a failed run is measured from the start of its set-up
    c = run_known_check(SimpleNamespace(simulate_locked=lambda *a: 1 / 0), "slope")
    assert c.note == "simulate_locked raised ZeroDivisionError: division by zero"
    assert c.seconds > 0


def test_a_robot_without_the_cases_body_is_named_not_run():
    from crossval.families.known.run import known_job

    light = PAPER.replace(name="light", m=1e-4)  # pendulums too light to offset the centre
    assert known_job("routh", ("lagrangian",), light) == {
        "case": "routh", "not_run": "robot 'light': no pendulum angles give a Routh sphere "
        "(I1 = I2) (least squares from 64 seeds)"}


class _ToySlider:
    """A contact model with MuJoCo's settings keywords thrown along x: it slides until
    t* (1 + solref[0] / 1 s) (slip falling linearly) and then rolls at v0 / (1 + k)."""

    name = "toy_slider"
    capabilities = SimpleNamespace(contact=True, locked_runs=True, kind="contact", friction=0.8)

    def __init__(self, k, R):
        self.k, self.R = k, R

    def simulate(self, state, t_end, *, n_samples, locked, gravity, impratio=1.0,
                 solref=(5e-4, 1.0), cone="elliptic"):
        q0, qd0 = state
        t = np.linspace(0.0, t_end, n_samples)
        v0 = qd0[3]
        v1, t1 = v0 / (1 + self.k), 0.02 * (1 + solref[0])
        xd = np.where(t < t1, v0 - (v0 - v1) * t / t1, v1)
        qd = np.zeros((n_samples, 9))
        qd[:, 3] = xd
        return SimpleNamespace(t=t, q=np.tile(q0, (n_samples, 1)), qd=qd,
                               height=np.full(n_samples, self.R),
                               constraint_residual=xd - np.where(t < t1, v1 * t / t1, v1),
                               settings={"dt": 1e-4, "solref": list(solref), "cone": cone,
                                         "impratio": impratio})


def test_settings_study_of_the_sliding_case_uses_the_models_friction():
    from crossval.families.known import settings_study as ss

    p = PROTOTYPE
    k = _k(p)
    st = ss.study_model(_ToySlider(k, p.R), "sliding", p)
    v0 = 0.02 * 0.8 * p.g * (1 + k) / k  # mu = 0.8: the toy's friction
    assert st["expected"] == pytest.approx({"t_roll": 0.02, "v_roll": v0 / (1 + k)}, rel=1e-12)
    assert st["own"]["error"] == pytest.approx(5e-4, rel=1e-6)
    assert st["own"]["penetration"] == 0.0
    for r in st["rows"]:
        assert r["error"] == pytest.approx(r["timeconst_dt"] * 1e-4, rel=1e-6)
        assert r["measured"]["v_roll"] == pytest.approx(v0 / (1 + k), rel=1e-12)
    assert [r["own"] for r in st["rows"]].count(True) == 1


def test_an_own_time_constant_off_the_grid_is_no_grid_row():
    from crossval.families.known import settings_study as ss

    class OffGrid(_ToyContact):
        def simulate(self, state, t_end, *, n_samples, locked, gravity, impratio=1.0,
                     solref=(5e-3 * (1 + 1e-10), 1.0), cone="elliptic"):
            return super().simulate(state, t_end, n_samples=n_samples, locked=locked,
                                    gravity=gravity, impratio=impratio, solref=solref, cone=cone)

    st = ss.study_model(OffGrid(_k(PAPER)), "slope", PAPER)
    assert not any(r["own"] for r in st["rows"])  # 5 dt (1 + 1e-10) is not 5 dt


def test_settings_study_on_the_line_reads_the_robot():
    from crossval.families.known import settings_study as ss
    from crossval.known import cases

    class Line:
        """Rolls at the set-up's speed along x, spinning about world y (rolling rates)."""

        def simulate(self, state, t_end, *, n_samples, locked, gravity, **settings):
            q0, qd0 = state
            t = np.linspace(0.0, t_end, n_samples)
            q = np.tile(q0, (n_samples, 1))
            q[:, 3] = qd0[3] * t
            return SimpleNamespace(t=t, q=q, qd=np.tile(qd0, (n_samples, 1)),
                                   height=np.full(n_samples, PROTOTYPE.R), settings=settings)

    s = cases.setup("straight_line", PROTOTYPE, "contact", 0.8)
    r = ss.run_setting(Line(), s, PROTOTYPE, cone="elliptic")
    assert r["error"] < 1e-12 and r["measured"]["speed"] == pytest.approx(0.165, rel=1e-12)
    assert r["penetration"] == 0.0 and r["settings"] == {"cone": "elliptic"}


def test_settings_study_job_on_mujoco_sliding():
    from crossval.families.known import settings_study as ss

    out = ss.settings_study_job({"mujoco": "sliding", "lagrangian": "slope"}, PAPER)
    assert list(out) == ["mujoco"]
    st = out["mujoco"]
    assert (st["model"], st["case"], len(st["rows"])) == ("mujoco", "sliding", 30)
    # MuJoCo's soft friction rolls about 17.7 % late at its own settings
    assert st["own"]["error"] == pytest.approx(0.177, rel=2e-2)
    (own,) = [r for r in st["rows"] if r["own"]]
    assert own["error"] == st["own"]["error"]  # the same settings, the same run
    # MuJoCo raises a time constant below 2 dt to 2 dt: 1 dt measures as 2 dt
    one = {(r["cone"], r["impratio"]): r["error"] for r in st["rows"] if r["timeconst_dt"] == 1}
    two = {(r["cone"], r["impratio"]): r["error"] for r in st["rows"] if r["timeconst_dt"] == 2}
    assert one == two and len(one) == 6


def test_a_case_is_its_seeds_draws_in_the_documented_order():
    from crossval.families.common.sweep_cases import draw_robot
    from crossval.families.known import sweep as ks

    varied = 0
    for seed in range(12):
        rng = np.random.default_rng(seed)  # the case, then the robot, then the parameters
        case = CASE_NAMES[int(rng.integers(6))]
        m, r_p, bob_inertia = draw_robot(rng)
        kc = ks.make_known_case(seed, index=seed)
        assert (kc.known, kc.m, kc.r_p, kc.bob_inertia, kc.index) == (
            case, m, r_p, bob_inertia, seed)
        assert kc.parameters == ks._draw_parameters(case, rng)
        varied += kc.varied
    assert 0 < varied < 12
    with pytest.raises(ParameterError) as exc:
        ks.make_known_case(1, known="bowling")
    assert str(exc.value) == ("known: unknown case 'bowling'; known: straight_line, rocking_1, "
                              "rocking_2, slope, routh, sliding")


def test_a_robot_without_the_body_gives_every_model_an_error_row():
    from crossval.families.known import sweep as ks

    kc = ks.KnownCase(seed=9, known="routh", m=1e-4, index=0)  # pendulums too light
    rows = ks.run_known_case(kc, ("mujoco",))
    why = ("ParameterError: robot 'sweep': no pendulum angles give a Routh sphere (I1 = I2) "
           "(least squares from 64 seeds)")
    assert [(r["engine"], r["status"], r["message"]) for r in rows] == [
        ("lagrangian", "error", why), ("mujoco", "error", why)]
    assert all(math.isnan(r["known_answer"]) and r["case"] == 0 for r in rows)


def test_a_case_over_its_deadline_gives_timeout_rows():
    from crossval.families.known import sweep as ks

    # a robot of its own: the Routh body's shape search (uncached) outlasts 0.05 s
    kc = ks.KnownCase(seed=4, known="routh", m=0.3, index=1)
    why = "CaseTimeout: case over 0.05 s (in lagrangian)"
    for rows in (ks.run_known_case(kc, ("mujoco",), timeout=0.05),
                 ks.PART.run_case(kc, ("mujoco",), timeout=0.05),
                 ks.run_known_task(kc, ("mujoco",), timeout=0.05)["rows"]):
        assert [(r["engine"], r["status"], r["message"]) for r in rows] == [
            ("lagrangian", "timeout", why), ("mujoco", "timeout", why)]
        assert all(0.05 <= r["wall_s"] < 30 for r in rows)


def test_the_sweep_part_passes_the_mutation_and_every_engine():
    from crossval.families.known import sweep as ks

    kc = ks.KnownCase(seed=6, known="slope", index=1)
    # the engine's model with 1.05 m bobs against the true robot's formula
    for rows in (ks.PART.run_case(kc, ("mujoco",), mutation="bob_mass:mujoco"),
                 ks.run_known_task(kc, ("mujoco",), mutation="bob_mass:mujoco")["rows"]):
        assert [(r["engine"], r["status"]) for r in rows] == [("lagrangian", "pass"),
                                                              ("mujoco", "fail")]
        assert rows[1]["known_answer"] > 1e-3
    rows = ks.PART.run_case(kc)  # every engine (the four built-ins are installed here)
    assert [r["engine"] for r in rows] == ["lagrangian", "pinocchio", "mujoco", "pybullet",
                                           "drake"]
    assert all(r["status"] == "pass" for r in rows)
    assert [c.index for c in ks.PART.cases(2, 5)] == [0, 1]


def test_a_missing_value_in_a_list_output_is_read_as_nan():
    from crossval.families.known.oracle import run_known_check

    class Gap(_Roller):
        """Returns nested lists (not an array) with one value left out (None)."""

        def simulate_locked(self, q0, qd0, t, gravity=None):
            out = super().simulate_locked(q0, qd0, t, gravity).tolist()
            out[37][3] = None
            return out

    c = run_known_check(Gap(_k(PROTOTYPE)), "slope", params=PROTOTYPE)
    assert c.status == "fail" and math.isinf(c.value)
    assert c.note == ("simulate_locked raised ValueError: simulate_locked returned NaN or "
                      "infinity at t = 0.37 s")

    class Lists(_Roller):
        def simulate_locked(self, q0, qd0, t, gravity=None):
            return super().simulate_locked(q0, qd0, t, gravity).tolist()

    # the same lists complete: read as numbers, the closed form to rounding
    c = run_known_check(Lists(_k(PROTOTYPE)), "slope", params=PROTOTYPE)
    assert c.status == "pass" and c.value < 1e-12
