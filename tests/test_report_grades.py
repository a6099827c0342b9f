"""One language for agreement: every check's grade on the oracle's tiers, the engine-independent
relative criteria, the first screen's two sentences, the known answers missed by more than 1 %
said in words, and the soft-contact settings study.

Expectations come from outside the code under test: the tier table as the tolerance rows
document it (exact 1e-7, tight_contact 1e-5, contact 1e-3, qualitative 1e-1, typed here), closed
forms (a translating body's kinetic energy, a straight path's length), the sliding case's
closed form of crossval/known/cases.py and a direct MuJoCo run of one setting.
"""

from __future__ import annotations

import itertools
import math
import re
from html.parser import HTMLParser
from types import SimpleNamespace

import numpy as np
import pytest

from crossval.checks import grades
from crossval.checks.results import CheckResult
from crossval.families.known import report as known_report
from crossval.foundations.params import PAPER
from crossval.grading import tiers as oracle_tiers
from crossval.known import cases

#: The tier table as documented (crossval/checks/tolerances.py rows oracle_tier_*), typed here.
HAND_TIERS = (("exact", 1e-7), ("tight_contact", 1e-5), ("contact", 1e-3), ("qualitative", 1e-1))
GRADES = {"exact", "tight_contact", "contact", "qualitative", "none", "n/a"}


def hand_grade(value: float) -> str:
    return next((n for n, b in HAND_TIERS if math.isfinite(value) and value <= b), "none")


def check(quantity="contact_path", value=0.0, **kw) -> dict:
    fields = dict(area="trajectory", quantity=quantity, engine="e", where="w", value=value,
                  bound=1.0, reason="r")
    return CheckResult(**{**fields, **kw}).as_dict()


# -- the grade ------------------------------------------------------------------------------------
@pytest.mark.parametrize("value, grade", [
    (3e-8, "exact"), (1e-7, "exact"),  # a bound holds its own value
    (1.0000001e-7, "tight_contact"), (5e-6, "tight_contact"),  # between exact and tight_contact
    (2e-4, "contact"), (1e-3, "contact"), (0.05, "qualitative"), (0.1, "qualitative"),
    (0.2, "none"), (math.inf, "none"), (math.nan, "none")])
def test_a_value_between_two_tiers_gets_the_looser_tiers_grade(value, grade):
    for quantity in ("contact_path", "known_answer", "energy_drift", "closed_loop_gyro"):
        d = check(quantity, value)
        assert (d["grade"], d["grade_reason"]) == (grade, "")
    assert hand_grade(value) == grade


@pytest.mark.parametrize("value", [3e-8, 5e-6, 2e-4, 0.05, 0.2])
def test_the_grade_is_the_oracles_for_the_same_error(value):
    """A trajectory whose error is ``value`` at every sample gets, from the oracle's profile,
    the grade a run's check of that value gets."""
    t = np.linspace(0.0, 1.0, 11)
    err = np.full(11, value)
    p = oracle_tiers.profile(t, {"per_sample": err, "path": err, "orientation": err,
                                 "pendulum": err})
    assert p["grade"] == check("trajectory_state", value)["grade"] == hand_grade(value)
    assert oracle_tiers.grade_of is grades.grade_of  # one code, not two


def test_counts_facts_and_disagreements_are_not_graded_and_say_why():
    for quantity in ("lint_problems", "stale_model_files", "engine_warnings", "mutations_missed",
                     "closed_loop_completed", "closed_loop_tracking", "lift_off_time"):
        d = check(quantity, 0.0)
        assert d["grade"] == "n/a" and len(d["grade_reason"]) > 20, quantity
    d = check("paper_literal_disagreement", 0.27, expect_above=True, bound=1e-3)
    assert d["grade"] == "n/a" and "disagreement" in d["grade_reason"]


# -- the relative criteria ------------------------------------------------------------------------
def _translating(v: float, t, q0, *, work=None, jump_after: int | None = None):
    """A trajectory whose centre moves along x at speed v without rotating (qd = v e_x): every
    body translates with the centre, so K = (M + 4 m) v^2 / 2; x jumps by 100 after sample
    ``jump_after`` (outside a window that ends there)."""
    n = len(t)
    q = np.tile(q0, (n, 1))
    q[:, 3] = v * t
    if jump_after is not None:
        q[jump_after:, 3] += 100.0
    qd = np.zeros((n, 9))
    qd[:, 3] = v
    return SimpleNamespace(t=t, q=q, qd=qd, work=np.zeros(n) if work is None else work)


def test_relative_scales_are_the_references_path_and_motion_energy():
    t = np.linspace(0.0, 2.0, 21)
    q0 = np.array([0.3, 1.2, 0.4, 0.0, 0.0, 0.1, -0.2, 0.5, 1.0])
    ref = _translating(0.5, t, q0, jump_after=11)
    engine = _translating(0.7, t, q0, work=np.array([0.0, 3.0, -5.0] + [0.0] * 18))
    s = grades.relative_scales(engine, ref, PAPER, until=11)
    Mt = PAPER.M + 4 * PAPER.m
    # the reference's path over samples 0-10 (t <= 1 s): 0.5 m, not the engine's, not the jump
    assert s["reference_path_length"] == pytest.approx(0.5, rel=1e-12)
    assert s["motion_energy"] == pytest.approx(0.5 * Mt * 0.5**2, rel=1e-12)
    assert s["energy_scale"] == pytest.approx(Mt * PAPER.g * PAPER.R + 5.0, rel=1e-12)
    d = check("contact_path", 2e-3, details={**s, "distances": {"path": 2e-3}})
    assert d["relative"] == {"value": pytest.approx(2e-3 / 0.5), "of": grades.RELATIVE_OF[
        "contact_path"], "grade": "qualitative"}
    d = check("energy_drift", 1e-6, area="energy", details=s)
    assert d["relative"]["value"] == pytest.approx(1e-6 * (Mt * PAPER.g + 5.0)
                                                   / (0.5 * Mt * 0.25), rel=1e-12)
    assert d["relative"]["grade"] == "contact"  # 1e-6 x 24.62 / 0.25 = 9.8e-5
    assert check("slip", 1e-6, details=s)["relative"] is None  # no criterion for slip


# -- a real quick run -----------------------------------------------------------------------------
def test_every_check_of_a_quick_run_has_its_grade(quick_report):
    results, _ = quick_report
    assert results["checks"]
    for c in results["checks"]:
        assert c["grade"] in GRADES, c["message"]
        if c["grade"] == "n/a":
            assert c["grade_reason"], c["message"]
        else:
            value = c["value"] if isinstance(c["value"], float) else float(c["value"])
            assert c["grade"] == hand_grade(value), c["message"]
    graded = {c["quantity"] for c in results["checks"] if c["grade"] != "n/a"}
    assert {"contact_path", "trajectory_state", "energy_drift", "known_answer",
            "mass_matrix", "closed_loop_path"} <= graded
    for c in results["checks"]:
        if c["quantity"] in ("contact_path", "trajectory_state"):
            rel = c["relative"]
            assert rel["value"] == pytest.approx(c["details"]["distances"]["path"]
                                                 / c["details"]["reference_path_length"])
            assert rel["grade"] == hand_grade(rel["value"])


class _Page(HTMLParser):
    """The text of elements by id, and each table's rows (cells' text) by table id."""

    def __init__(self, html: str):
        super().__init__(convert_charrefs=True)
        self.texts, self.tables, self._open, self._table, self._cell = {}, {}, [], None, None
        self.feed(html)

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if attrs.get("id"):
            self._open.append((tag, attrs["id"]))
            self.texts.setdefault(attrs["id"], "")
        if tag == "table" and attrs.get("id"):
            self._table = attrs["id"]
            self.tables[self._table] = []
        if tag == "tr" and self._table:
            self.tables[self._table].append([])
        if tag in ("td", "th") and self._table:
            self._cell = ""

    def handle_data(self, data):
        for _, i in self._open:
            self.texts[i] += data
        if self._cell is not None:
            self._cell += data

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[self._table][-1].append(" ".join(self._cell.split()))
            self._cell = None
        if tag == "table":
            self._table = None
        if self._open and self._open[-1][0] == tag:
            self._open.pop()


def test_the_first_screen_says_what_a_bound_and_a_grade_are(quick_report):
    _, out = quick_report
    html = (out / "index.html").read_text()
    page = _Page(html)
    bound = " ".join(page.texts["bound-sentence"].split())
    grade = " ".join(page.texts["grade-sentence"].split())
    assert bound.startswith("A bound is") and "measured" in bound and "headroom" in bound
    assert "per engine and settings" in bound
    assert grade.startswith("A grade is") and ("exact ≤ 1e-7, tight_contact ≤ 1e-5, contact ≤ "
                                               "1e-3, qualitative ≤ 1e-1") in grade
    assert "every engine" in grade and "n/a" in grade
    # on the first screen: before the agreement table
    assert html.index('id="grade-sentence"') < html.index('id="agreement"')


def test_the_check_tables_show_each_checks_grade_beside_its_bound(quick_report):
    results, out = quick_report
    page = _Page((out / "index.html").read_text())
    header, *rows = page.tables["checks"]
    assert header[6:9] == ["bound", "value/bound", "grade"]
    want = sorted((c["quantity"], c["engine"], c["where"], c["grade"]) for c in results["checks"])
    assert sorted((r[2], r[3], r[4], r[8]) for r in rows) == want
    agreement = page.tables["agreement"]
    assert all(re.search(r"grade (exact|tight_contact|contact|qualitative|none|n/a)$", cell)
               for row in agreement[1:] for cell in row[1:] if cell != "-")


def test_a_known_answer_missed_by_more_than_one_percent_is_said_in_words(quick_report):
    results, out = quick_report
    page = _Page((out / "index.html").read_text())
    kc = results["known_answers"]["cases"]
    missed = [(c, m, r["error"]) for c, o in kc.items() for m, r in o["models"].items()
              if not r["error"] <= 0.01]
    assert missed  # MuJoCo's sliding time: ~18 % late
    for case, model, err in missed:
        text = " ".join(page.texts[f"known-miss-{case}-{model}"].split())
        assert f"{model} misses the {case} closed form" in text and f"by {err:.1%}" in text
    # a planted 2 % miss is named, a planted 0.9 % one is not
    r = {"known_answers": {"cases": {"slope": {"models": {
        "a": {"error": 0.02, "measured": {"acceleration": 1.02}, "expected": {"acceleration": 1.0},
              "formula": "a = ..."},
        "b": {"error": 0.009, "measured": {"acceleration": 1.009},
              "expected": {"acceleration": 1.0}, "formula": "a = ..."}}}}}}
    (m,) = known_report.misses(r)
    assert m["model"] == "a" and m["text"] == ("a misses the slope closed form (a = ...) by "
                                               "2.0%: acceleration 1.02 against 1 m/s^2 (+2.00%).")


def _sliding_error(measured: dict) -> float:
    """The sliding case's relative error from the closed form (t* = 20 ms by the case's
    construction; v* = v0 / (1 + k) from crossval.known.cases)."""
    friction = 10.0  # the contact engines' mu (crossval.models.CONTACT_FRICTION)
    expected = cases.setup("sliding", PAPER, "contact", friction).expected
    assert expected["t_roll"] == 0.02
    return max(abs(measured["t_roll"] - 0.02) / 0.02,
               abs(measured["v_roll"] - expected["v_roll"]) / expected["v_roll"])


def test_the_settings_study_has_one_row_per_setting_against_the_closed_form(quick_report):
    results, out = quick_report
    study = results["known_answers"]["settings_study"]
    if "mujoco" not in study:
        pytest.skip("MuJoCo did not run")
    st = study["mujoco"]
    assert st["case"] == "sliding"  # its worst case: ~18 % against <= 1e-8 elsewhere
    dt = st["dt"]
    grid = set(itertools.product(("elliptic", "pyramidal"), (1.0, 10.0, 100.0),
                                 (1, 2, 5, 20, 50)))
    assert {(r["cone"], r["impratio"], r["timeconst_dt"]) for r in st["rows"]} == grid
    assert len(st["rows"]) == len(grid)
    for r in st["rows"]:
        assert r["timeconst"] == pytest.approx(r["timeconst_dt"] * dt)
        err = _sliding_error(r["measured"])
        if math.isfinite(err):
            assert r["error"] == pytest.approx(err, rel=1e-12)
    # the model's own settings' row is the run's known_answer check
    (own,) = [r for r in st["rows"] if r["own"]]
    (chk,) = [c for c in results["checks"] if c["engine"] == "mujoco"
              and c["where"].startswith("sliding:")]
    assert (own["cone"], own["impratio"], own["timeconst_dt"]) == ("elliptic", 100.0, 5)
    assert own["error"] == pytest.approx(chk["value"], rel=1e-12)
    # the report's table: a header and one row per setting
    page = _Page((out / "index.html").read_text())
    table = page.tables["known-settings-table-mujoco"]
    assert len(table) == 1 + len(grid)
    miss = page.texts["known-miss-sliding-mujoco"]
    assert "misses the sliding closed form" in miss and f"by {own['error']:.1%}" in miss
    assert "the settings study" in miss


def test_a_study_setting_is_a_direct_mujoco_run_of_it(quick_report):
    results, _ = quick_report
    st = results["known_answers"]["settings_study"].get("mujoco")
    if st is None:
        pytest.skip("MuJoCo did not run")
    from crossval.engines import get_engine

    eng = get_engine("mujoco", PAPER)
    s = cases.setup("sliding", PAPER, "contact", eng.capabilities.friction)
    (q0, qd0), = s.runs
    for cone, imp, k in (("pyramidal", 1.0, 50), ("elliptic", 10.0, 20)):
        tr = eng.simulate((q0.copy(), qd0.copy()), s.t_end, n_samples=s.n_samples, locked=True,
                          cone=cone, impratio=imp, solref=(k * st["dt"], 1.0))
        assert (tr.settings["cone"], tr.settings["impratio"]) == (cone, imp)
        measured, err = cases.measure(s, [tr], PAPER)
        (row,) = [r for r in st["rows"] if (r["cone"], r["impratio"], r["timeconst_dt"])
                  == (cone, imp, k)]
        assert row["error"] == pytest.approx(err, rel=1e-9)
        assert row["error"] == pytest.approx(_sliding_error(measured), rel=1e-12)


def test_the_study_sentence_comes_from_its_rows():
    rows = [{"cone": c, "impratio": i, "timeconst": k * 1e-4, "timeconst_dt": k,
             "error": e, "measured": {}, "penetration": p, "own": (c, i, k) == ("elliptic", 100.0, 5)}
            for (c, i, k), e, p in [(("elliptic", 100.0, 1), 0.4, 1e-7),
                                    (("elliptic", 100.0, 2), 0.4, 1e-7),
                                    (("elliptic", 100.0, 5), 0.18, 3e-6),
                                    (("pyramidal", 1.0, 50), 2e-4, 2e-3)]]
    st = {"model": "m", "case": "sliding", "dt": 1e-4, "rows": rows,
          "own": {"cone": "elliptic", "impratio": 100.0, "solref": [5e-4, 1.0], "error": 0.18,
                  "penetration": 3e-6}}
    text = known_report._study_text(st)
    assert "m misses the sliding closed form by 18.0%" in text
    assert "40.00% at 1 dt, 40.00% at 2 dt, 18.00% at 5 dt" in text
    assert "(pyramidal cone, impratio 1, 50 dt) misses it by 0.020%" in text
    assert "1 dt measures exactly as 2 dt" in text
    rows[1]["error"] = 0.3
    assert "1 dt measures exactly as 2 dt" not in known_report._study_text(st)


def test_the_tiers_are_the_documented_ones():
    assert grades.tier_bounds() == dict(HAND_TIERS)
    assert grades.TIERS == tuple(n for n, _ in HAND_TIERS)
