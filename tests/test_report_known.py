"""The report's known-answers section (crossval/families/known/report.py ``known_answers``,
crossval/report/templates/sections/known.html.j2) on a small hand-made results dict.

No engine runs: the ``known_answers`` part has the layout ``crossval run`` writes
(crossval/families/known/run.py), and its checks are made by the run's own ``known_checks`` (so their
bounds and reasons are the tolerance table's). The dict has four cases: ``straight_line``
passing on every model, ``rocking_1`` failing on MuJoCo (3e-8 against its 5e-9 bound),
``sliding`` not applicable to the exact models, ``routh`` not run; and the energy-work balance
of two engines, one of them failing. No scenario, so no figure is drawn: the file runs in a
few seconds.
"""

from __future__ import annotations

import copy
import json
from html.parser import HTMLParser
from importlib import resources

import jsonschema
import pytest

from crossval.checks.results import CheckResult, summarize
from crossval.families.known import report as known_report
from crossval.families.known.run import known_checks
from crossval.report import builder

MODELS = ("lagrangian", "pinocchio", "mujoco")
FORMULA = {"straight_line": "x = v0 t, y = 0, omega constant (centred, isotropic body)",
           "rocking_1": "omega^2 = M_t g d / (I_G,k + M_t (R - d)^2)",
           "sliding": "t* = v0 k / (mu g (1 + k)), v* = v0 / (1 + k)"}
EXPECTED = {"straight_line": {"speed": 1.0, "y": 0.0, "omega_y": 1.0},
            "rocking_1": {"omega": 2.008},
            "sliding": {"t_roll": 0.02, "v_roll": 3.6787}}
#: (case, model) -> (measured values, relative error to the formula).
RUNS = {
    ("straight_line", "lagrangian"): ({"speed": 1.0, "y_max": 9.4e-17}, 1.25e-15),
    ("straight_line", "pinocchio"): ({"speed": 1.0, "y_max": 5.4e-16}, 5.5e-14),
    ("straight_line", "mujoco"): ({"speed": 0.9999999995, "y_max": 6.9e-12}, 1.5e-9),
    ("rocking_1", "lagrangian"): ({"omega": 2.008, "omega_per_amplitude": [2.0079, 2.008]},
                                  2.5e-12),
    ("rocking_1", "pinocchio"): ({"omega": 2.008, "omega_per_amplitude": [2.0079, 2.008]},
                                 1.5e-13),
    ("rocking_1", "mujoco"): ({"omega": 2.00801, "omega_per_amplitude": [2.0079, 2.008]}, 3e-8),
    ("sliding", "mujoco"): ({"t_roll": 0.0235, "v_roll": 3.6787}, 0.175),
}
ROUTH_WHY = "no pendulum angles give the Routh sphere (least squares from 64 seeds)"


def _case(case: str) -> dict:
    models = {m: {"case": case, "model": m, "kind": "contact" if m == "mujoco" else "exact",
                  "expected": EXPECTED[case], "measured": RUNS[case, m][0],
                  "error": RUNS[case, m][1], "formula": FORMULA[case], "wall_time_s": 0.5,
                  "t_end": 1.0, "settings": {"dt": 1e-4}}
              for m in MODELS if (case, m) in RUNS}
    na = {m: f"applies to contact models only ({m} is exact)"
          for m in MODELS if m not in models}
    return {"case": case, "models": models, "not_applicable": na, "formula": FORMULA[case],
            "expected": EXPECTED[case], "wall_time_s": 1.25}


def _drift(engine: str, scenario: str, value: float, bound: float) -> dict:
    return CheckResult("energy", "energy_drift", engine, f"{scenario}, 0-5 s", value, bound,
                       f"{engine}'s energy bound").as_dict()


def make_results() -> dict:
    """A fresh hand-made results dict with known answers (tests may change it)."""
    cases = {c: _case(c) for c in ("straight_line", "rocking_1", "sliding")}
    checks = [c.as_dict() for c in known_checks(cases)]
    checks += [_drift("pinocchio", "paper_single", 1e-12, 1e-8),
               _drift("pinocchio", "paper_double", 6e-9, 1e-8),  # near: the one shown
               _drift("mujoco", "paper_single", 3e-6, 1e-6),  # fails
               _drift("mujoco", "paper_free", 0.5, 1e-6)]  # no torque: not in energy_work
    summary = summarize([CheckResult.from_dict(c) for c in checks])
    return {
        "schema_version": "1.1", "created": "2026-01-02T03:04:05+00:00",
        "options": {"engines": ["pinocchio", "mujoco"], "scenarios": [], "preset": "paper",
                    "jobs": 1, "quick": False, "seed": 20161},
        "versions": {"crossval": "0.1.0"},
        "engines": {"lagrangian": {"ran": True, "reason": "", "kind": "reference"},
                    "pinocchio": {"ran": True, "reason": "", "kind": "exact"},
                    "mujoco": {"ran": True, "reason": "", "kind": "contact"}},
        "machine": {"platform": "Linux", "cpu_count": 2},
        "params": {"R": 1.0, "M": 1.0, "m": 0.25, "r_m": 0.58, "r_p": 0.82, "g": 9.81,
                   "I_s": 0.4, "bob_inertia": 1e-12},
        "model_hashes": {}, "engine_settings": {}, "tolerances": [],
        "checks": checks,
        "summary": {**summary, "engines_run": ["pinocchio", "mujoco"], "engines_missing": {}},
        "matrices": {"entrywise_max_abs": {}, "paper_literal_min_rel": {}, "n_configs": 0},
        "scenarios": {},
        "known_answers": {
            "cases": cases,
            "not_run": {"routh": ROUTH_WHY},
            "energy_work": {
                "pinocchio": {"worst": 6e-9, "bound": 1e-8, "where": "paper_double, 0-5 s",
                              "scenarios": ["paper_single", "paper_double"]},
                "mujoco": {"worst": 3e-6, "bound": 1e-6, "where": "paper_single, 0-5 s",
                           "scenarios": ["paper_single"]}}},
        "mutations": [], "checking_code_mutation": None, "table1": None,
        "timings_s": {"total": 1.0}, "findings": [],
    }


class _Page(HTMLParser):
    """Section ids, the navigation's links, and the text of each table's cells by table id
    (a row: its id and its cells)."""

    def __init__(self, html: str):
        super().__init__(convert_charrefs=True)
        self.sections, self.nav, self.tables, self.texts = [], [], {}, {}
        self._table = self._row = self._cell = self._text = None
        self._in_nav = False
        self.feed(html)

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "section" and "data-section" in attrs:
            self.sections.append(attrs["id"])
        if tag == "nav":
            self._in_nav = True
        if tag == "a" and self._in_nav:
            self.nav.append(attrs["href"])
        if tag == "table" and "id" in attrs:
            self._table = attrs["id"]
            self.tables[self._table] = []
        if tag == "tr" and self._table:
            self._row = (attrs.get("id"), [])
        if tag in ("td", "th") and self._row is not None:
            self._cell = ""
        if tag == "br" and self._cell is not None:  # a line break separates the cell's words
            self._cell += " "
        if attrs.get("id") in ("known-intro", "known-counts", "verdict-text"):
            self._text = attrs["id"]
            self.texts[self._text] = ""

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data
        if self._text is not None:
            self.texts[self._text] += data

    def handle_endtag(self, tag):
        if tag == "nav":
            self._in_nav = False
        if tag in ("td", "th") and self._cell is not None:
            self._row[1].append(" ".join(self._cell.split()))
            self._cell = None
        if tag == "tr" and self._row is not None and self._table:
            self.tables[self._table].append(self._row)
            self._row = None
        if tag == "table":
            self._table = None
        if tag == "p":
            self._text = None

    def row(self, table: str, row_id: str) -> list[str]:
        (cells,) = [c for i, c in self.tables[table] if i == row_id]
        return cells


def _schema() -> dict:
    return json.loads((resources.files("crossval.report") / "schema.json").read_text())


@pytest.fixture
def page() -> _Page:
    return _Page(builder.build_html(make_results()))


def test_hand_made_results_satisfy_the_schema_and_it_can_fail():
    r = make_results()
    jsonschema.validate(json.loads(json.dumps(builder.finite(r))), _schema())
    assert r["summary"]["areas"]["known"] == {"passed": 6, "failed": 1, "near": 1}
    for broken in ("not_run", "energy_work"):
        bad = copy.deepcopy(r)
        del bad["known_answers"][broken]
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, _schema())
    bad = copy.deepcopy(r)
    del bad["known_answers"]["cases"]["rocking_1"]["models"]["mujoco"]["error"]
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, _schema())
    bad = copy.deepcopy(r)
    bad["checks"][0]["area"] = "knowns"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, _schema())


def test_the_section_is_in_the_navigation_after_the_scenarios(page):
    assert page.sections.index("known-answers") == page.sections.index("scenarios") + 1
    assert "#known-answers" in page.nav
    assert builder.context(make_results())["sections"][3:5] == ("scenarios", "known-answers")
    r = make_results()
    del r["known_answers"]  # results from before the known answers: no section, no link
    older = _Page(builder.build_html(r))
    assert "known-answers" not in older.sections and "#known-answers" not in older.nav


def test_the_paragraph_says_what_the_cases_are_and_why(page):
    text = " ".join(page.texts["known-intro"].split())
    assert "one rigid body" in text and "textbook" in text
    assert "a misconception all models share" in text and "passes them; it does not pass these" in text
    assert " ".join(page.texts["known-counts"].split()) == (
        "6 of 7 (case, model) pairs within their bounds, 1 not; 1 case not run (not a pass).")


def test_the_table_has_one_row_per_case_and_one_column_per_model(page):
    rows = page.tables["known-table"]
    assert rows[0] == (None, ["case: formula, verdict", "formula's value", *MODELS])
    assert [i for i, _ in rows[1:]] == ["known-straight_line", "known-rocking_1",
                                        "known-sliding", "known-routh", "known-energy_work"]
    line = page.row("known-table", "known-straight_line")
    assert line[0] == f"straight_line {FORMULA['straight_line']} pass (3 of 3) wall time 1.25 s"
    assert line[1] == "speed = 1 m/s y = 0 m omega_y = 1 rad/s"
    # each model's measured values, its error, its check's bound (the tolerance table's) and
    # its grade (every error here <= 1e-7: tier exact)
    assert line[2:] == ["speed 1 y_max 9.40e-17 error 1.25e-15 bound <= 1.00e-11 grade exact pass",
                        "speed 1 y_max 5.40e-16 error 5.50e-14 bound <= 1.00e-11 grade exact pass",
                        "speed 1 y_max 6.90e-12 error 1.50e-09 bound <= 1.00e-08 grade exact pass"]


def test_a_failing_known_check_shows_as_failed(page):
    line = page.row("known-table", "known-rocking_1")
    assert line[0] == f"rocking_1 {FORMULA['rocking_1']} FAIL: mujoco wall time 1.25 s"
    assert line[1] == "omega = 2.008 rad/s"
    assert line[4] == "omega 2.008 error 3.00e-08 bound <= 5.00e-09 grade exact FAIL"
    assert line[2].endswith("error 2.50e-12 bound <= 1.00e-11 grade exact pass")
    (ka,) = [s["data"] for s in builder.context(make_results())["family_sections"]
             if s["name"] == "known"]
    (row,) = [r for r in ka["rows"] if r["case"] == "rocking_1"]
    assert (row["severity"], row["cells"][2]["severity"]) == ("fail", "fail")
    assert ka["counts"] == {"passed": 6, "failed": 1, "cases": 3, "not_run": 1}
    # named on the first screen too: the verdict and the per-area counts
    verdict = " ".join(page.texts["verdict-text"].split())
    assert ("Known answers (closed forms, no model as the reference): 6 of 7 within their "
            "bounds; failing: rocking_1 (mujoco); not run, and not counted as passing: "
            "routh.") in verdict
    (known,) = [c for i, c in page.tables["summary-areas"] if c[0] == "known"]
    assert known[1:4] == ["6", "1", "1"] and "closed-form" in known[4]


def test_the_verdict_is_the_checks_never_recomputed():
    """The shown bound and verdict are the check's: a check with another bound or verdict
    shows that one (the error in known_answers is the same)."""
    r = make_results()
    (c,) = [c for c in r["checks"] if c["engine"] == "mujoco" and c["where"].startswith("rocking_1:")]
    c.update(bound=1e-7, passed=True, severity="pass")
    line = _Page(builder.build_html(r)).row("known-table", "known-rocking_1")
    assert line[4] == "omega 2.008 error 3.00e-08 bound <= 1.00e-07 grade exact pass"
    (c,) = [c for c in r["checks"] if c["engine"] == "lagrangian" and c["where"].startswith("straight_line:")]
    c.update(passed=False, severity="fail")
    line = _Page(builder.build_html(r)).row("known-table", "known-straight_line")
    assert line[2].endswith("bound <= 1.00e-11 grade exact FAIL") and line[0].endswith("FAIL: lagrangian wall time 1.25 s")


def test_a_model_without_its_check_is_never_shown_as_passed():
    r = make_results()
    r["checks"] = [c for c in r["checks"]
                   if not (c["engine"] == "pinocchio" and c["where"].startswith("straight_line:"))]
    line = _Page(builder.build_html(r)).row("known-table", "known-straight_line")
    assert line[3] == "speed 1 y_max 5.40e-16 error - bound - grade - NO CHECK"
    assert "FAIL: pinocchio" in line[0]


def test_not_applicable_and_not_run_cases_are_named_with_their_reasons(page):
    line = page.row("known-table", "known-sliding")
    assert line[2:4] == ["n/a: applies to contact models only (lagrangian is exact)",
                         "n/a: applies to contact models only (pinocchio is exact)"]
    assert line[4] == "t_roll 0.0235 v_roll 3.679 error 0.175 bound <= 0.2 grade none pass"
    assert line[0].endswith("pass (1 of 1) wall time 1.25 s")
    routh = page.row("known-table", "known-routh")
    assert routh == ["routh not run", f"NOT RUN (not a pass): {ROUTH_WHY}"]
    assert "pass" not in " ".join(routh).replace("not a pass", "")


def test_the_energy_work_row_gives_each_engines_balance_check(page):
    line = page.row("known-table", "known-energy_work")
    assert line[0] == "energy_work E(t) - E(0) = sum_i tau_i (a_i(t) - a_i(0)) FAIL: mujoco"
    assert line[2] == "-"  # the reference has no entry
    assert line[3] == ("2 checks; nearest its bound: paper_double, 0-5 s error 6.00e-09 "
                       "bound <= 1.00e-08 grade exact pass")
    # paper_free has no motor torque: its far larger drift is not part of the balance row
    assert line[4] == ("1 checks; nearest its bound: paper_single, 0-5 s error 3.00e-06 "
                       "bound <= 1.00e-06 grade tight_contact FAIL")


def test_a_case_no_model_ran_is_not_a_pass():
    r = make_results()
    r["known_answers"]["cases"]["sliding"]["models"] = {}
    ka = known_report.known_answers(r)
    (row,) = [x for x in ka["rows"] if x["case"] == "sliding"]
    assert (row["severity"], row["verdict"]) == ("near", "no model ran")
    assert known_report.known_answers({**r, "known_answers": {}}) is None
