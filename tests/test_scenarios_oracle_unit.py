"""The scenario trajectories family's oracle part (crossval.families.scenarios.oracle), piece by
piece and without integrating any scenario.

The expectations are the module's documented rules: the time-grid rule (first sample at 0 to
TIME_ATOL = 1e-9 s, strictly increasing, within t_end to 1e-9 s, at most MAX_SPACING = 0.05 s
apart to 1e-9 s, at least two samples); the reference at the file's times is the cached 0.01-s
grid where every time is a grid time to 1e-12 s, else grading.reference_at at those times; the
time-step study's order is the least-squares slope of log error against log dt and the dt of the
next tighter tier is dt_k (bound / e_k)^(1/p); the contact path is divided by R. Where a function
only hands its options on (tier, params, quick, scenario), a recording stand-in for the callee
checks that it receives them unchanged.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from crossval.errors import DataFileError, ParameterError
from crossval.families.base import FileChecked
from crossval.families.scenarios import oracle as so
from crossval.foundations.params import PAPER, PROTOTYPE
from crossval.grading import diagnose
from crossval.grading import reference as ref
from crossval.grading import tiers as grading
from crossval.grading.verdict import OracleCheck

COORDS = ("phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4")
UNITS_LINE = "# crossval oracle data v2; scenario=paper_free; units: rad, R, s"


def _csv(tmp_path, lines, name="traj.csv"):
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def _rows(ts, extra=()):
    """Data rows with q_i = 0.1 (i + 1) + t (theta: 1.5 + t, off gimbal lock)."""
    out = []
    for t in ts:
        q = [0.1 * (i + 1) + t for i in range(9)]
        q[1] = 1.5 + t
        out.append(",".join(repr(float(v)) for v in [t, *q, *extra]))
    return out


# -- the time-grid rule -------------------------------------------------------------------------
def _times(t, t_end=3.0):
    t = np.asarray(t, dtype=float)
    so._check_times("f.csv", t, list(range(3, 3 + len(t))), 2, t_end)


@pytest.mark.parametrize("t,t_end", [
    ([0.0, 0.01], 3.0),
    ([0.0, 0.05, 0.1], 3.0),  # spacing exactly MAX_SPACING
    ([0.0, 0.05 + 1e-9], 3.0),  # spacing MAX_SPACING + TIME_ATOL
    ([0.0, 0.04 + 1e-9], 0.04),  # last sample t_end + TIME_ATOL
    ([1e-9, 0.02], 3.0),
    ([-1e-9, 0.02], 3.0),
])
def test_grids_the_rule_accepts(t, t_end):
    _times(t, t_end)


@pytest.mark.parametrize("t,t_end,row,what", [
    ([0.0, 0.0], 3.0, 4, "t = 0.0 s does not increase (the row before has t = 0.0 s)"),
    ([0.0, 0.01, 0.005], 3.0, 5, "does not increase"),
    ([0.0, 0.05 + 3e-9], 3.0, 4, "samples must be at most 0.05 s apart"),
    ([0.0, 0.04, 0.1], 3.0, 5, "t jumps from 0.04 to 0.1 s"),
    ([0.0, 0.04 + 3e-9], 0.04, 4, "is beyond the scenario's end (0.04 s)"),
    ([2e-9, 0.01], 3.0, 3, "the first sample is at t = 2e-09 s"),
    ([0.0], 3.0, 3, "only the sample at t = 0"),
    ([], 3.0, 2, "the file has no data rows"),
])
def test_grids_the_rule_refuses(t, t_end, row, what):
    with pytest.raises(DataFileError) as exc:
        _times(t, t_end)
    assert str(exc.value).startswith(f"f.csv: row {row}, column t: ")
    assert what in str(exc.value)


# -- the reference at the file's times ----------------------------------------------------------
def _grid_traj(n=11):
    t = np.arange(n) * ref.SAMPLE_DT
    k = np.arange(n, dtype=float)
    return SimpleNamespace(t=t, q=np.outer(k, np.arange(1, 10)), qd=np.outer(k, -np.ones(9)),
                           energy=10 + k, work=20 + k, normal_force=30 + k, lift_off_time=None)


@pytest.fixture
def reference_at_calls(monkeypatch):
    calls = []
    monkeypatch.setattr(grading, "reference_at",
                        lambda scenario, t, params=PAPER: calls.append((scenario, list(t), params))
                        or "integrated")
    return calls


@pytest.mark.parametrize("t,k", [([0.0, 0.02, 0.05], [0, 2, 5]), ([0.0, 0.1], [0, 10]),
                                 ([0.0, 1e-12], [0, 0])])
def test_reference_on_the_grid_is_the_cached_samples(reference_at_calls, t, k):
    traj = _grid_traj()
    r = so._reference_at("paper_free", traj, np.array(t), PROTOTYPE)
    assert reference_at_calls == []
    for name in ("t", "q", "qd", "energy", "work", "normal_force"):
        np.testing.assert_array_equal(getattr(r, name), getattr(traj, name)[k])


@pytest.mark.parametrize("t", [[0.0, 0.013], [0.0, 0.01, 0.2], [0.0, 0.11], [0.0, 0.02 + 3e-12]])
def test_reference_off_the_grid_is_integrated_at_the_files_times(reference_at_calls, t):
    assert so._reference_at("paper_single", _grid_traj(), np.array(t), PROTOTYPE) == "integrated"
    assert reference_at_calls == [("paper_single", t, PROTOTYPE)]


# -- the time-step study's text and default dt --------------------------------------------------
def _study(order, dt_next=None, next_tier=None):
    return {"order": order, "dt_s": [0.01, 0.005, 0.0025], "grade": ["contact", "tight_contact",
                                                                     "exact"],
            "dt_for_next_tier_s": dt_next, "next_tier": next_tier}


REACHED = "dt 0.01 s: contact, dt 0.005 s: tight_contact, dt 0.0025 s: exact"


@pytest.mark.parametrize("order,clause", [
    (None, "the error does not shrink with dt"),
    (2.0, "order 2 in dt (fitted 2.00)"),
    (3.9, "order 4 in dt (fitted 3.90)"),
    (1.15, "order 1 in dt (fitted 1.15)"),
    (1.4, "error ~ dt^1.40"),
    (0.6, "error ~ dt^0.60"),
    (0.16, "error ~ dt^0.16"),
    (0.15, "the error does not shrink with dt (fitted order 0.15)"),
    (0.05, "the error does not shrink with dt (fitted order 0.05)"),
    (-1.0, "the error does not shrink with dt (fitted order -1.00)"),
])
def test_time_step_text_names_the_order(order, clause):
    assert so._time_step_text(_study(order)) == f"time step: {clause}; {REACHED}"


def test_time_step_text_names_the_dt_of_the_next_tier():
    assert so._time_step_text(_study(2.0, 0.00123, "exact")) == (
        f"time step: order 2 in dt (fitted 2.00); {REACHED}; dt <= 0.0012 s reaches exact")


def _impl(sig):
    ns = {}
    exec(f"def simulate(scenario, t{sig}):\n    return None", ns)
    return SimpleNamespace(simulate=ns["simulate"])


@pytest.mark.parametrize("sig,dt", [(", dt=0.01", 0.01), (", dt=2", 2.0), (", *, dt=1e-3", 1e-3),
                                    (", dt=0.0", None), (", dt=-0.01", None),
                                    (", dt=float('inf')", None), (", dt=float('nan')", None),
                                    (", dt=True", None), (", dt=None", None), (", dt='0.1'", None),
                                    ("", None), (", h=0.01", None)])
def test_default_dt_is_a_positive_finite_default(sig, dt):
    assert so.default_dt(_impl(sig)) == dt


# -- the time-step study --------------------------------------------------------------------------
class _StepImpl:
    """simulate(dt) returns rows filled with dt (18 columns: q then qd, or 9)."""

    def __init__(self, width=18, fail_at=None):
        self.width, self.fail_at, self.dts = width, fail_at, []

    def simulate(self, scenario, t, dt=0.01):
        self.dts.append(dt)
        if self.fail_at is not None and dt < self.fail_at:
            raise RuntimeError("step too small")
        return [[dt] * self.width for _ in t]


def _grade(e):
    return next((name for name in grading.TIERS if e <= grading.tier_tolerance(name).bound),
                "fail")


@pytest.fixture
def step_checks(monkeypatch):
    """trajectory_check replaced by error = C dt^p with dt read from Q; records its calls."""
    calls = []
    law = {"C": 10.0, "p": 2.0}

    def fake(scenario, t, Q, QD, traj, n, *, tier=None, params=PAPER, **kw):
        dt = float(Q[0, 0])
        calls.append({"scenario": scenario, "Q": Q, "QD": QD, "traj": traj, "n": n,
                      "tier": tier, "params": params})
        e = law["C"] * dt ** law["p"]
        return SimpleNamespace(value=e, details={"profile": {"grade": _grade(e)}})

    monkeypatch.setattr(so, "trajectory_check", fake)
    return calls, law


def _first(dt, law):
    e = law["C"] * dt ** law["p"]
    return SimpleNamespace(value=e, details={"profile": {"grade": _grade(e)}})


def test_time_step_study_fits_the_order_and_the_dt_of_the_next_tier(step_checks):
    calls, law = step_checks
    impl, t, traj = _StepImpl(), np.array([0.0, 0.01, 0.02]), object()
    s = so.time_step_study(impl, "paper_single", t, traj, 3, _first(0.01, law), tier="contact",
                           params=PROTOTYPE)
    assert impl.dts == [0.005, 0.0025]
    assert s["dt_s"] == [0.01, 0.005, 0.0025]
    errors = [10 * 0.01 ** 2, 10 * 0.005 ** 2, 10 * 0.0025 ** 2]  # 1e-3, 2.5e-4, 6.25e-5
    np.testing.assert_allclose(s["error"], errors, rtol=1e-15)
    assert s["grade"] == ["contact", "contact", "contact"]
    assert s["order"] == pytest.approx(2.0, abs=1e-12)
    # next tighter tier than contact: tight_contact (1e-5); dt = 0.0025 (1e-5 / 6.25e-5)^(1/2)
    assert s["next_tier"] == "tight_contact"
    assert s["dt_for_next_tier_s"] == pytest.approx(0.0025 * math.sqrt(1e-5 / 6.25e-5), rel=1e-12)
    assert s["text"] == ("time step: order 2 in dt (fitted 2.00); dt 0.01 s: contact, "
                         "dt 0.005 s: contact, dt 0.0025 s: contact; dt <= 0.001 s reaches "
                         "tight_contact")
    for c in calls:
        assert (c["scenario"], c["traj"], c["n"], c["tier"], c["params"]) == (
            "paper_single", traj, 3, "contact", PROTOTYPE)
        assert c["Q"].shape == (3, 9) and c["QD"].shape == (3, 9)


def test_time_step_study_next_tier_is_the_one_just_tighter(step_checks):
    _, law = step_checks
    law.update(C=1.0, p=1.0)  # errors 1e-2, 5e-3, 2.5e-3: qualitative at every dt
    s = so.time_step_study(_StepImpl(width=9), "paper_free", np.zeros(3), None, 3,
                           _first(0.01, law))
    assert s["grade"] == ["qualitative"] * 3
    assert s["order"] == pytest.approx(1.0, abs=1e-12)
    assert s["next_tier"] == "contact"
    assert s["dt_for_next_tier_s"] == pytest.approx(0.0025 * (1e-3 / 2.5e-3), rel=1e-12)


def test_time_step_study_with_9_columns_passes_no_rates(step_checks):
    calls, law = step_checks
    so.time_step_study(_StepImpl(width=9), "paper_free", np.zeros(3), None, 3, _first(0.01, law))
    assert [c["QD"] for c in calls] == [None, None]
    assert all(c["Q"].shape == (3, 9) for c in calls)


def test_time_step_study_with_19_columns_passes_the_columns_after_q(step_checks):
    calls, law = step_checks
    so.time_step_study(_StepImpl(width=19), "paper_free", np.zeros(3), None, 3, _first(0.01, law))
    assert all(c["QD"] is None for c in calls)


def test_time_step_study_compares_single_precision_output_in_double(step_checks):
    """A float32 simulator (a GPU engine's) is compared in float64 at every dt, as the first
    run is (run_trajectory_check): its trigonometry in float32 would add ~1e-7 of error."""
    calls, law = step_checks

    class _Single(_StepImpl):
        def simulate(self, scenario, t, dt=0.01):
            return np.asarray(super().simulate(scenario, t, dt), dtype=np.float32)

    so.time_step_study(_Single(), "paper_free", np.zeros(3), None, 3, _first(0.01, law))
    assert [(c["Q"].dtype, c["QD"].dtype) for c in calls] == [(np.float64, np.float64)] * 2


@pytest.mark.parametrize("C,p", [(0.0, 2.0), (math.inf, 1.0)])
def test_time_step_study_fits_no_order_on_zero_or_infinite_errors(step_checks, C, p):
    _, law = step_checks
    law.update(C=C, p=p)
    s = so.time_step_study(_StepImpl(), "paper_free", np.zeros(3), None, 3, _first(0.01, law))
    assert s["order"] is None and s["next_tier"] is None and s["dt_for_next_tier_s"] is None
    assert s["text"].startswith("time step: the error does not shrink with dt; ")


def test_time_step_study_gives_no_next_tier_when_the_exact_tier_is_reached(step_checks):
    _, law = step_checks
    law.update(C=1e-4, p=2.0)  # 1e-8 at dt 0.01: exact everywhere
    s = so.time_step_study(_StepImpl(), "paper_free", np.zeros(3), None, 3, _first(0.01, law))
    assert s["grade"] == ["exact"] * 3
    assert s["order"] == pytest.approx(2.0)
    assert s["next_tier"] is None and s["dt_for_next_tier_s"] is None


def test_time_step_study_next_tier_from_the_smallest_dt_grade(step_checks):
    """The grade reached at the smallest dt decides the next tier, not the first dt's."""
    _, law = step_checks
    law.update(C=0.05, p=3.0)  # 5e-8 (exact) at 0.01 ... but first check says 'qualitative'
    first = SimpleNamespace(value=5e-2, details={"profile": {"grade": "qualitative"}})
    s = so.time_step_study(_StepImpl(), "paper_free", np.zeros(3), None, 3, first)
    assert s["grade"] == ["qualitative", "exact", "exact"]
    assert s["next_tier"] is None


def test_time_step_study_next_tier_from_the_last_grade_not_the_middle_one(step_checks,
                                                                           monkeypatch):
    errors = {0.005: 5e-6, 0.0025: 5e-4}  # tight_contact at dt/2, contact at dt/4

    def fake(scenario, t, Q, QD, traj, n, *, tier=None, params=PAPER, **kw):
        e = errors[float(Q[0, 0])]
        return SimpleNamespace(value=e, details={"profile": {"grade": _grade(e)}})

    monkeypatch.setattr(so, "trajectory_check", fake)
    first = SimpleNamespace(value=1e-1, details={"profile": {"grade": "qualitative"}})
    s = so.time_step_study(_StepImpl(), "paper_free", np.zeros(3), None, 3, first)
    assert s["grade"] == ["qualitative", "tight_contact", "contact"]
    slope = np.polyfit(np.log([0.01, 0.005, 0.0025]), np.log([1e-1, 5e-6, 5e-4]), 1)[0]
    assert s["order"] == pytest.approx(slope, rel=1e-12) and s["order"] > 1
    assert s["next_tier"] == "tight_contact"


def test_time_step_study_of_failing_grades_aims_at_the_loosest_tier(step_checks):
    _, law = step_checks
    law.update(C=1000.0, p=1.0)  # errors 10, 5, 2.5: beyond every tier
    s = so.time_step_study(_StepImpl(), "paper_free", np.zeros(3), None, 3, _first(0.01, law))
    assert s["grade"] == ["fail"] * 3
    assert s["next_tier"] == "qualitative"
    assert s["dt_for_next_tier_s"] == pytest.approx(0.0025 * 0.1 / 2.5, rel=1e-12)


@pytest.mark.parametrize("order,named", [(so.ORDER_TOLERANCE, False), (0.16, True)])
def test_time_step_study_names_a_next_tier_only_above_the_order_tolerance(step_checks,
                                                                           monkeypatch, order,
                                                                           named):
    _, law = step_checks
    law.update(C=1.0, p=1.0)
    monkeypatch.setattr(np, "polyfit", lambda x, y, deg: np.array([order, 0.0]))
    s = so.time_step_study(_StepImpl(), "paper_free", np.zeros(3), None, 3, _first(0.01, law))
    assert s["order"] == order
    assert (s["next_tier"], s["dt_for_next_tier_s"] is not None) == (
        ("contact", True) if named else (None, False))


def test_time_step_study_reports_a_simulate_that_raises(step_checks):
    _, law = step_checks
    s = so.time_step_study(_StepImpl(fail_at=0.004), "paper_free", np.zeros(3), None, 3,
                           _first(0.01, law))
    assert s == {"dt_s": [0.01, 0.005],
                 "text": "time step: simulate(dt=0.0025) raised RuntimeError: step too small"}


def test_time_step_study_without_a_default_dt_is_none(step_checks):
    _, law = step_checks
    impl = SimpleNamespace(simulate=lambda scenario, t: None)
    assert so.time_step_study(impl, "paper_free", np.zeros(3), None, 3, _first(0.01, law)) is None


# -- the contact path is in shell radii ---------------------------------------------------------
def test_trajectory_errors_divide_the_contact_path_by_R():
    Qref = np.zeros((2, 9))
    Qref[:, 1] = 1.0
    Q = Qref.copy()
    Q[:, 3], Q[:, 4] = 0.3, 0.4  # 0.5 length units off
    e = so.trajectory_errors(Q, Qref, R=2.0)
    np.testing.assert_allclose(e["path"], [0.25, 0.25], rtol=1e-15)
    np.testing.assert_allclose(e["per_sample"], [0.25, 0.25], rtol=1e-15)
    assert e["columns"]["x"] == pytest.approx(0.3) and e["columns"]["y"] == pytest.approx(0.4)


# -- trajectory files: samples, scenario, robot -------------------------------------------------
def test_file_samples_are_the_files_times_and_coordinates(tmp_path):
    p = _csv(tmp_path, [UNITS_LINE, "t," + ",".join(COORDS), *_rows([0.0, 0.01, 0.02])])
    for samples in (so.trajectory_file_samples(p),
                    so.trajectory_file_samples(p, "paper_free"),
                    so.PART.file_samples("trajectory", p),
                    so.PART.file_samples("trajectory", p, scenario="paper_free")):
        assert list(samples) == ["trajectory:paper_free"]
        s = samples["trajectory:paper_free"]
        assert sorted(s) == ["q", "t"]
        np.testing.assert_array_equal(s["t"], [0.0, 0.01, 0.02])
        assert s["q"].shape == (3, 9)
        np.testing.assert_allclose(s["q"][2], [0.12, 1.52, 0.32, 0.42, 0.52, 0.62, 0.72, 0.82,
                                               0.92], rtol=1e-15)


def test_file_samples_in_column_order_of_the_coordinates(tmp_path):
    header = ["t", *reversed(COORDS), "energy"]
    p = _csv(tmp_path, [UNITS_LINE, ",".join(header), "0," + ",".join(str(v) for v in range(9))
                        + ",5"])
    q = so.trajectory_file_samples(p)["trajectory:paper_free"]["q"]
    np.testing.assert_array_equal(q, [[8, 7, 6, 5, 4, 3, 2, 1, 0]])


def test_file_samples_of_a_file_naming_no_scenario(tmp_path):
    p = _csv(tmp_path, ["# units: rad, R, s", "t," + ",".join(COORDS), *_rows([0.0, 0.01])])
    assert so.trajectory_file_samples(p) == {}
    assert so.PART.file_samples("trajectory", p) == {}
    assert list(so.trajectory_file_samples(p, "paper_single")) == ["trajectory:paper_single"]
    assert list(so.PART.file_samples("trajectory", p, scenario="free_slow")) == [
        "trajectory:free_slow"]


def test_file_samples_refuse_a_file_of_another_scenario(tmp_path):
    p = _csv(tmp_path, [UNITS_LINE, "t," + ",".join(COORDS), *_rows([0.0, 0.01])])
    with pytest.raises(DataFileError, match="scenario=paper_free, checked as paper_single"):
        so.trajectory_file_samples(p, "paper_single")
    with pytest.raises(DataFileError, match="scenario=paper_free, checked as paper_single"):
        so.PART.file_samples("trajectory", p, scenario="paper_single")


def test_file_scenario_is_the_headers(tmp_path):
    p = _csv(tmp_path, [UNITS_LINE, "t," + ",".join(COORDS)])
    q = _csv(tmp_path, ["# units: rad, R, s", "t," + ",".join(COORDS)], "q.csv")
    assert so.PART.file_scenario("trajectory", p) == "paper_free"
    assert so.PART.file_scenario("trajectory", q) is None


def test_trajectory_submissions_need_simulate():
    assert so.PART.required("trajectory:paper_free") == ("simulate",)


@pytest.mark.parametrize("line,robot", [("# robot 'prototype' (R = 0.165 m)", "prototype"),
                                        ("#robot   'My_Bot2'", "My_Bot2"),
                                        ("# the robot 'prototype'", None),
                                        ("# ROBOT 'prototype'", None)])
def test_reader_takes_the_robot_of_the_header(tmp_path, line, robot):
    p = _csv(tmp_path, [line, "# units: rad, R, s", "t," + ",".join(COORDS), *_rows([0.0])])
    assert so.read_trajectory_csv(p)["robot"] == robot


def test_reader_without_a_robot_line(tmp_path):
    p = _csv(tmp_path, [UNITS_LINE, "t," + ",".join(COORDS), *_rows([0.0])])
    assert so.read_trajectory_csv(p)["robot"] is None


# -- trajectory_file_checks ---------------------------------------------------------------------
@pytest.fixture
def file_refs(monkeypatch):
    """scenario_reference: a 0.01-s grid to 1 s (check horizon n samples, default 51: 0.5 s);
    trajectory_check records what it is given."""
    state = {"n": 51, "calls": [], "refs": []}

    def scenario_reference(scenario, quick=False, params=PAPER):
        state["refs"].append((scenario, quick, params))
        traj = _grid_traj(101)
        traj.lift_off_time = 0.7
        return traj, state["n"]

    def check(scenario, t, Q, QD, traj, n, **kw):
        state["calls"].append(dict(scenario=scenario, t=t, Q=Q, QD=QD, traj=traj, n=n, **kw))
        return "the check"

    monkeypatch.setattr(ref, "scenario_reference", scenario_reference)
    monkeypatch.setattr(so, "trajectory_check", check)
    return state


def _traj_file(tmp_path, lines_before=(UNITS_LINE,), ts=None, header=None, extra=(), name="f.csv"):
    ts = np.round(np.arange(0, 13) * 0.05, 10) if ts is None else ts
    header = header or ["t", *COORDS]
    return _csv(tmp_path, [*lines_before, ",".join(header), *_rows(ts, extra)], name)


def test_file_check_hands_its_options_on(tmp_path, file_refs):
    p = _traj_file(tmp_path, header=["t", *COORDS, "height", "normal_force"], extra=(1.0, 5.0))
    assert so.trajectory_file_checks(p, quick=True, tier="contact", params=PAPER) == ["the check"]
    assert file_refs["refs"] == [("paper_free", True, PAPER)]
    (c,) = file_refs["calls"]
    assert c["scenario"] == "paper_free" and c["tier"] == "contact" and c["params"] is PAPER
    assert c["n"] == 11  # 0 .. 0.5 s: the check horizon (sample n - 1 = 50 of the 0.01 grid)
    np.testing.assert_array_equal(c["t"], np.round(np.arange(11) * 0.05, 10))
    assert c["source"] == " (f.csv)"
    lo = c["lift_off"]
    assert sorted(lo) == ["height", "normal_force", "reference_s", "t"]
    assert lo["reference_s"] == 0.7
    assert len(lo["t"]) == 13 and list(lo["height"]) == [1.0] * 13
    assert list(lo["normal_force"]) == [5.0] * 13
    np.testing.assert_array_equal(c["extra_columns"]["normal_force"][1],
                                  30 + np.arange(0, 51, 5))


def test_file_check_default_tier_is_exact_and_quick_off(tmp_path, file_refs):
    p = _traj_file(tmp_path)
    so.trajectory_file_checks(p, "paper_free")
    assert file_refs["refs"] == [("paper_free", False, PAPER)]
    assert file_refs["calls"][0]["tier"] == "exact"
    assert sorted(file_refs["calls"][0]["lift_off"]) == ["reference_s", "t"]


def test_file_check_of_another_robot_hands_its_params_on(tmp_path, file_refs):
    p = _traj_file(tmp_path, lines_before=("# robot 'prototype'", UNITS_LINE))
    so.trajectory_file_checks(p, params=PROTOTYPE)
    assert file_refs["refs"] == [("paper_free", False, PROTOTYPE)]
    assert file_refs["calls"][0]["params"] is PROTOTYPE


def test_file_check_includes_a_sample_at_the_horizon_plus_atol(tmp_path, file_refs,
                                                               reference_at_calls):
    last = 0.5 + so.TIME_ATOL
    ts = [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.49, last, 0.55]
    so.trajectory_file_checks(_traj_file(tmp_path, ts=np.array(ts)))
    assert file_refs["calls"][0]["n"] == 12
    assert file_refs["calls"][0]["t"][-1] == last


@pytest.mark.parametrize("n", [2, 3])
def test_file_check_with_a_short_horizon_still_checks(tmp_path, file_refs, n):
    file_refs["n"] = n
    assert so.trajectory_file_checks(_traj_file(tmp_path)) == ["the check"]


def test_file_check_of_a_robot_leaving_the_ground_at_once_is_skipped(tmp_path, file_refs):
    file_refs["n"] = 1
    (c,) = so.trajectory_file_checks(_traj_file(tmp_path, lines_before=(
        "# robot 'prototype'", UNITS_LINE)), params=PROTOTYPE)
    assert (c.name, c.status) == ("trajectory:paper_free", "skip")
    assert c.note == ("the reference of robot 'prototype' leaves the ground at t = 0.7 s: no "
                      "sample to check")
    assert file_refs["calls"] == []


def test_file_check_refuses_an_unknown_header_scenario(tmp_path, file_refs):
    p = _traj_file(tmp_path, lines_before=("# scenario=nowhere; units: rad, R, s",))
    with pytest.raises(DataFileError) as exc:
        so.trajectory_file_checks(p)
    assert str(exc.value) == (f"{p}: row 1: the header's scenario=nowhere is not a known "
                              "scenario (" + ", ".join(so.SCENARIOS) + ")")


def test_file_check_refuses_an_unknown_scenario_argument(tmp_path, file_refs):
    with pytest.raises(ParameterError, match="nowhere"):
        so.trajectory_file_checks(_traj_file(tmp_path), "nowhere")


def test_file_check_without_a_scenario_says_how_to_name_one(tmp_path, file_refs):
    p = _traj_file(tmp_path, lines_before=("# units: rad, R, s",))
    with pytest.raises(ParameterError) as exc:
        so.trajectory_file_checks(p)
    assert str(exc.value) == (f"{p}: no scenario: give --scenario NAME or a header line "
                              "'# ... scenario=NAME ...'")
    so.trajectory_file_checks(p, "paper_single")
    assert file_refs["calls"][0]["scenario"] == "paper_single"


def test_file_check_refuses_a_file_of_another_robot(tmp_path, file_refs):
    p = _traj_file(tmp_path, lines_before=("# robot 'prototype'", UNITS_LINE))
    with pytest.raises(DataFileError) as exc:
        so.trajectory_file_checks(p)
    assert str(exc.value) == (f"{p}: row 1: the header says robot 'prototype', checked against "
                              "robot 'paper' (give its parameter file: --params FILE.toml)")


# -- run_trajectory_check -----------------------------------------------------------------------
class _Sim:
    def __init__(self, out=None, exc=None):
        self.out, self.exc = out, exc

    def simulate(self, scenario, t, dt=0.01):
        if self.exc:
            raise self.exc
        return self.out(t) if callable(self.out) else self.out


@pytest.fixture
def run_refs(monkeypatch):
    state = {"n": 4, "refs": [], "checks": [], "studies": [], "check": None, "study": None}

    def scenario_reference(scenario, quick=False, params=PAPER):
        state["refs"].append((scenario, quick, params))
        traj = _grid_traj(11)
        traj.lift_off_time = 0.25
        return traj, state["n"]

    def check(scenario, t, Q, QD, traj, n, **kw):
        state["checks"].append(dict(scenario=scenario, QD=QD, n=n, **kw))
        return state["check"] or OracleCheck("trajectory:x", "pass", 0.0)

    def study(impl, scenario, t, traj, n, first, **kw):
        state["studies"].append(dict(scenario=scenario, n=n, first=first, **kw))
        return state["study"]

    monkeypatch.setattr(ref, "scenario_reference", scenario_reference)
    monkeypatch.setattr(so, "trajectory_check", check)
    monkeypatch.setattr(so, "time_step_study", study)
    return state


def test_run_hands_tier_and_params_on(run_refs):
    c = so.run_trajectory_check(_Sim(lambda t: np.zeros((len(t), 18))), "paper_single", True,
                                tier="contact", params=PROTOTYPE)
    assert c.status == "pass"
    assert run_refs["refs"] == [("paper_single", True, PROTOTYPE)]
    (k,) = run_refs["checks"]
    assert (k["scenario"], k["n"], k["tier"], k["params"]) == ("paper_single", 4, "contact",
                                                                PROTOTYPE)
    assert k["QD"].shape == (4, 9)
    assert run_refs["studies"] == []


@pytest.mark.parametrize("diagnosis,text", [("a likely cause", "the study; a likely cause"),
                                            ("", "the study")])
def test_run_of_a_failing_check_adds_the_time_step_study(run_refs, diagnosis, text):
    run_refs["check"] = OracleCheck("trajectory:x", "fail", 1.0, diagnosis=diagnosis)
    run_refs["study"] = {"text": "the study", "order": 1.0}
    c = so.run_trajectory_check(_Sim(lambda t: np.zeros((len(t), 9))), "paper_single",
                                tier="contact", params=PROTOTYPE)
    (s,) = run_refs["studies"]
    assert (s["scenario"], s["n"], s["tier"], s["params"]) == ("paper_single", 4, "contact",
                                                                PROTOTYPE)
    assert c.details["time_step"] == {"text": "the study", "order": 1.0}
    assert c.diagnosis == text


def test_run_of_a_simulate_that_raises_fails_at_the_tiers_bound(run_refs):
    c = so.run_trajectory_check(_Sim(exc=RuntimeError("boom")), "paper_single", tier="contact")
    assert (c.status, c.value, c.tolerance) == ("fail", math.inf, 1e-3)
    assert c.note == "simulate raised RuntimeError: boom"


@pytest.mark.parametrize("n", [2, 3])
def test_run_with_a_short_horizon_still_checks(run_refs, n):
    run_refs["n"] = n
    c = so.run_trajectory_check(_Sim(lambda t: np.zeros((len(t), 9))), "paper_single")
    assert c.status == "pass" and run_refs["checks"][0]["n"] == n


def test_run_of_a_robot_leaving_the_ground_at_once_is_skipped(run_refs):
    run_refs["n"] = 1
    c = so.run_trajectory_check(_Sim(lambda t: np.zeros((len(t), 9))), "paper_single",
                                params=PROTOTYPE)
    assert (c.name, c.status) == ("trajectory:paper_single", "skip")
    assert c.note == ("the reference of robot 'prototype' leaves the ground at t = 0.25 s: no "
                      "sample to check")


# -- the oracle part's entry points -------------------------------------------------------------
def test_part_run_hands_its_options_on(monkeypatch):
    calls = []
    monkeypatch.setattr(so, "run_trajectory_check",
                        lambda impl, scenario, quick=False, **kw: calls.append(
                            (impl, scenario, quick, kw)) or "checked")
    assert so.PART.run("impl", "trajectory:paper_double", tier="contact",
                       params=PROTOTYPE) == "checked"
    so.PART.run("impl", "trajectory:free_slow", True)
    assert calls == [("impl", "paper_double", False, {"tier": "contact", "params": PROTOTYPE}),
                     ("impl", "free_slow", True, {"tier": None, "params": PAPER})]


def test_part_check_file_hands_its_options_on(monkeypatch):
    calls = []
    monkeypatch.setattr(so, "trajectory_file_checks",
                        lambda path, scenario=None, **kw: calls.append((path, scenario, kw))
                        or ["c"])
    r = so.PART.check_file("trajectory", "a.csv", scenario="paper_free", quick=True,
                           tier="contact", params=PROTOTYPE)
    assert r == FileChecked("a.csv", ["c"], quick=True, robot="prototype")
    r = so.PART.check_file("trajectory", "b.csv")
    assert r == FileChecked("b.csv", ["c"], quick=False, robot="paper")
    assert calls == [("a.csv", "paper_free", {"quick": True, "tier": "contact",
                                              "params": PROTOTYPE}),
                     ("b.csv", None, {"quick": False, "tier": None, "params": PAPER})]


# -- trajectory_check hands the profile and the diagnosis what they need -------------------------
def test_trajectory_check_profile_and_diagnosis_arguments(monkeypatch):
    seen = {}
    monkeypatch.setattr(grading, "profile", lambda t, errors, **kw: seen.update(kw) or {
        "grade": "x"})
    monkeypatch.setattr(diagnose, "diagnose_trajectory",
                        lambda *a, **kw: seen.update(diag_args=a, diag=kw) or "")
    n = 3
    traj = _grid_traj(5)
    traj.q = np.zeros((5, 9))
    traj.q[:, 1] = 1.0
    traj.lift_off_time = 0.42
    Q = traj.q[:4].copy()
    Q[:, 3] = 0.033  # 0.033 / R = 0.2 shell radii of the prototype
    QD = np.ones((4, 9))
    c = so.trajectory_check("paper_free", traj.t[:4], Q, QD, traj, n, tier="contact",
                            lift_off={"t": "T", "height": "H"}, params=PROTOTYPE)
    assert c.value == pytest.approx(0.033 / PROTOTYPE.R, rel=1e-12)
    assert c.status == "fail" and c.tolerance == 1e-3
    assert seen["tier"] == "contact" and seen["params"] is PROTOTYPE
    np.testing.assert_array_equal(seen["Q"], Q[:n])
    np.testing.assert_array_equal(seen["QD"], QD[:n])
    np.testing.assert_array_equal(seen["Qref"], traj.q[:n])
    np.testing.assert_array_equal(seen["QDref"], traj.qd[:n])
    assert seen["lift_off_reference_s"] == 0.42
    assert seen["lift_off_columns"] == {"t": "T", "height": "H"}
    d = seen["diag"]
    assert d["params"] is PROTOTYPE and d["check_tol"] == 1e-3
    e = d["errors"](Q[:n], traj.q[:n])
    np.testing.assert_allclose(e["path"], 0.033 / PROTOTYPE.R, rtol=1e-12)
    seen.clear()
    c = so.trajectory_check("paper_free", traj.t[:4], Q, None, traj, n,
                            lift_off={"reference_s": 0.1}, params=PROTOTYPE)
    assert seen["QD"] is None and seen["QDref"] is None
    assert seen["lift_off_reference_s"] == 0.1 and seen["lift_off_columns"] == {}
    assert seen["tier"] is None and seen["diag"]["check_tol"] == 1e-7
