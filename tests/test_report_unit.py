"""Unit tests of the report builder (crossval/report/builder.py), the families' report parts
(crossval/families/*/report.py) and the report's formatting and files
(crossval/families/common/format.py, crossval/report/files.py) on a small synthetic results dict.

No engine runs and no ``crossval run``: the results dict below has the structure of
``run_validation``'s (crossval/studies/run.py) and satisfies report/schema.json, with six
checks (two failing, one near its bound, a zero bound, an ``expect_above`` one, one with a
non-finite value), two scenarios, three mutations and an optional sweep. The figure functions
are replaced by stubs that record what they were given (matplotlib would take ~10 s; the real
figures are tested by test_run.py), so the whole file runs in a few seconds. It is the fast test selection of mutation testing of
builder.py: every formatted string is pinned exactly, every default and every branch is taken
both ways, and the file writes are checked for atomicity (the previous report survives every
failure, and no temporary file is left behind).
"""

from __future__ import annotations

import copy
import json
import locale
import math
import os
import stat
import sys
from html.parser import HTMLParser
from importlib import resources
from pathlib import Path

import jinja2
import jsonschema
import numpy as np
import pytest
from markupsafe import Markup, escape

from crossval.checks.grades import DISAGREEMENT, UNGRADED
from crossval.checks.results import CheckResult, summarize
from crossval.families.common import figures as draw
from crossval.families.common import format as report_format
from crossval.families.matrices import figures as matrices_figures
from crossval.families.scenarios import figures as scenarios_figures
from crossval.families.scenarios import report as scenarios_report
from crossval.families.table1 import report as table1_report
from crossval.report import builder, files
from crossval.report import figures as report_figures

NAN, INF = float("nan"), float("inf")

# ---------------------------------------------------------------------------------------------
# The synthetic results dict


def _series(lift_off, n=3, scale=1.0):
    t = [0.5 * k for k in range(n)]
    return {
        "t": t,
        "q": [[0.1 * k + 0.01 * i * scale for i in range(9)] for k in range(n)],
        "energy_minus_e0": [0.0, 1e-9 * scale, 2e-9 * scale][:n],
        "work": [0.0, 0.5e-9, 1e-9][:n],
        "path_error": [1e-12, 2e-12 * scale, 4e-12][:n],
        "normal_force": [30.0, None, 10.0][:n],
        "slip": [1e-10, 2e-10, 3e-10][:n],
        "height_minus_r": [0.0, 0.0, 0.0][:n],
        "lift_off_time": lift_off,
        "settings": {"dt": 0.001},
        "wall_time_s": 0.25,
    }


def _check(area, quantity, engine, where, value, bound, reason, expect_above=False, details=None):
    return CheckResult(area=area, quantity=quantity, engine=engine, where=where, value=value,
                       bound=bound, reason=reason, expect_above=expect_above,
                       details=details or {}).as_dict()


#: In this order on purpose: a pass before the near one, the near one before a failure (the
#: rows are sorted failures first, then near, then pass; ties keep this order).
CHECKS = [
    _check("matrices", "mass_matrix", "pinocchio", "paper, 20 configurations", 2.5e-15, 1e-12,
           "round-off of the assembly", details={"entrywise_max_abs": [[1e-16] * 9] * 9}),
    _check("trajectory", "contact_path", "pinocchio", "free_slow, 0-1 s", 7e-4, 1e-3,
           "integrator <tolerance> & step"),
    _check("energy", "energy_drift", "lagrangian", "double_half, 0-1 s (until lift-off)", 3e-6,
           1e-6, "DOP853 at rtol 1e-10"),
    _check("matrices", "paper_literal", "pinocchio", "paper, min at config 3", 0.25, 0.05,
           "the erratum must show", expect_above=True),
    _check("models", "lint_problems", "*", "all model files", 0.0, 0.0, "no problem allowed"),
    _check("contact", "lift_off_time", "pinocchio", "free_slow", INF, 0.01,
           "one-sided lift-off"),
]

#: check_rows of CHECKS, in the order the report shows them.
ROWS = [
    {"area": "energy", "quantity": "energy_drift", "engine": "lagrangian",
     "where": "double_half, 0-1 s (until lift-off)", "value": "3.00e-06", "bound": "<= 1.00e-06",
     "margin": "3", "severity": "fail", "reason": "DOP853 at rtol 1e-10",
     "grade": "tight_contact", "grade_reason": ""},  # 1e-7 < 3e-6 <= 1e-5
    {"area": "contact", "quantity": "lift_off_time", "engine": "pinocchio", "where": "free_slow",
     "value": "inf", "bound": "<= 0.01", "margin": "inf", "severity": "fail",
     "reason": "one-sided lift-off", "grade": "n/a", "grade_reason": UNGRADED["lift_off_time"]},
    {"area": "trajectory", "quantity": "contact_path", "engine": "pinocchio",
     "where": "free_slow, 0-1 s", "value": "7.00e-04", "bound": "<= 0.001", "margin": "0.7",
     "severity": "near", "reason": "integrator <tolerance> & step",
     "grade": "contact", "grade_reason": ""},  # 1e-5 < 7e-4 <= 1e-3
    {"area": "matrices", "quantity": "mass_matrix", "engine": "pinocchio",
     "where": "paper, 20 configurations", "value": "2.50e-15", "bound": "<= 1.00e-12",
     "margin": "0.0025", "severity": "pass", "reason": "round-off of the assembly",
     "grade": "exact", "grade_reason": ""},
    {"area": "matrices", "quantity": "paper_literal", "engine": "pinocchio",
     "where": "paper, min at config 3", "value": "0.25", "bound": "> 0.05", "margin": "5",
     "severity": "pass", "reason": "the erratum must show", "grade": "n/a",
     "grade_reason": DISAGREEMENT},
    {"area": "models", "quantity": "lint_problems", "engine": "*", "where": "all model files",
     "value": "0", "bound": "<= 0", "margin": "-", "severity": "pass",
     "reason": "no problem allowed", "grade": "n/a", "grade_reason": UNGRADED["lint_problems"]},
]
for _row in ROWS:  # no check here has the scales of a relative criterion
    _row.update(relative="", relative_of="")

ANIMATION = {"scenario": "double_half", "source": "lagrangian</script><script>alert(1)</script>",
             "t": [0.0, 0.5], "centre": [[0.0, 0.0, 0.5], [0.1, 0.0, 0.5]],
             "bobs": [[[0.0, 0.0, 0.6]] * 4] * 2, "R": 0.5}

SWEEP = {
    "source": "/data/sweep/sweep_summary.json",
    "summary": {
        "distributions": {
            "pinocchio": {
                "contact_path": {
                    "free": {"n": 8, "median": 1e-9, "p90": 2.5e-8, "max": 0.5, "bound": 1e-6,
                             "holds": False},
                    "torque": {"n": 7, "median": 0.0, "p90": 0.002, "max": 0.004, "bound": 0.01,
                               "holds": True},
                },
                "orientation": {"free": {"n": 8, "median": 3.0, "p90": 12345.0, "max": INF,
                                         "bound": [1e-6, 1e-5], "holds": False}},
            },
            "mujoco": {"slip": {"free": {"n": 1, "median": 0.125, "p90": 0.125, "max": 0.125,
                                         "bound": 1.0, "holds": True}}},
        },
        "settings": {"n": 16, "seed": 7, "t_end": 2.0},
        "execution": {"scheduler": "processes", "wall_s": 61.25},
        "worst": [
            {"engine": "pinocchio", "seed": 11, "status": "fail", "worst_ratio": 500000.0,
             "command": "crossval sweep --seed 11 --n 1"},
            {"engine": "mujoco", "seed": 3, "status": "error", "command": "crossval sweep --seed 3"},
        ],
    },
}

SWEEP_ROWS = [
    {"engine": "pinocchio", "quantity": "contact_path", "kind": "free", "n": 8,
     "median": "1.00e-09", "p90": "2.50e-08", "max": "0.5", "bound": "1.00e-06", "holds": False,
     "unit": "m", "median_ratio": "0.001", "p90_ratio": "0.025", "max_ratio": "5e+05"},
    {"engine": "pinocchio", "quantity": "contact_path", "kind": "torque", "n": 7,
     "median": "0", "p90": "0.002", "max": "0.004", "bound": "0.01", "holds": True,
     "unit": "m", "median_ratio": "0", "p90_ratio": "0.2", "max_ratio": "0.4"},
    {"engine": "pinocchio", "quantity": "orientation", "kind": "free", "n": 8,
     "median": "3", "p90": "1.23e+04", "max": "inf", "bound": "[1e-06, 1e-05]", "holds": False,
     "unit": "rad", "median_ratio": "-", "p90_ratio": "-", "max_ratio": "-"},  # two bounds
    {"engine": "mujoco", "quantity": "slip", "kind": "free", "n": 1,
     "median": "0.125", "p90": "0.125", "max": "0.125", "bound": "1", "holds": True,
     "unit": "m/s", "median_ratio": "0.12", "p90_ratio": "0.12", "max_ratio": "0.12"},
]


def make_results() -> dict:
    """A fresh synthetic results dict (tests may change it)."""
    return {
        "schema_version": "1.1",
        "created": "2026-01-02T03:04:05+00:00",
        "options": {"engines": ["pinocchio"], "scenarios": ["free_slow", "double_half"],
                    "preset": "paper", "jobs": 1, "quick": True, "seed": 20161, "n_configs": 20},
        "versions": {"crossval": "0.1.0", "python": "3.11.9", "numpy": "2.0.2"},
        "engines": {
            "lagrangian": {"ran": True, "reason": "", "kind": "reference", "color": "#222222",
                           "linestyle": "-", "notes": ["the exact reference"]},
            "pinocchio": {"ran": True, "reason": "", "kind": "exact", "color": "#1f77b4",
                          "linestyle": "--", "notes": ["rolling as a constraint", "no friction"]},
            "drake": {"ran": False, "reason": "import failed: no module named pydrake",
                      "kind": "contact"},
            "twin": {"ran": False, "reason": "not selected"},
        },
        "machine": {"platform": "Linux-6.1-x86_64", "cpu_count": 2},
        "params": {"R": 0.5, "M": 3.0, "m": 0.25, "r_m": 0.0, "r_p": 0.4, "g": 9.81,
                   "I_s": 0.00123, "bob_inertia": 1e-5, "n_bobs": 4},
        "model_hashes": {"models/robot.urdf": "0123456789abcdef" * 4},
        "engine_settings": {"lagrangian": {"integrator": "DOP853", "rtol": 1e-10},
                            "pinocchio": {"dt": 0.001}},
        "tolerances": [{"quantity": "mass_matrix", "engine": "*", "bound": 1e-12,
                        "reason": "round-off of the assembly", "case": "*"}],
        "checks": copy.deepcopy(CHECKS),
        "summary": {
            "areas": {"matrices": {"passed": 2, "failed": 0, "near": 0},
                      "trajectory": {"passed": 1, "failed": 0, "near": 1},
                      "energy": {"passed": 0, "failed": 1, "near": 0},
                      "models": {"passed": 1, "failed": 0, "near": 0},
                      "contact": {"passed": 0, "failed": 1, "near": 0}},
            "total": {"passed": 4, "failed": 2, "near": 1},
            "ok": False,
            "engines_run": ["pinocchio"],
            "engines_missing": {"drake": "import failed: no module named pydrake"},
        },
        "matrices": {"entrywise_max_abs": {"pinocchio": [[1e-16] * 9] * 9},
                     "paper_literal_min_rel": {"pinocchio": 0.25, "mujoco": 0.1234},
                     "n_configs": 20},
        "scenarios": {
            "free_slow": {"scenario": "free_slow",
                          "series": {"lagrangian": _series(0.5), "pinocchio": _series(None, scale=2)},
                          "wall_time_s": 1.23456, "t_end": 1.0, "friction_ratio_max": 0.0456},
            "double_half": {"scenario": "double_half", "series": {"lagrangian": _series(None)},
                            "wall_time_s": 12345.6, "t_end": 0.5,
                            "animation": copy.deepcopy(ANIMATION)},
        },
        "mutations": [
            {"name": "sign_of_gravity", "description": "g -> -g", "caught": True,
             "failing": ["energy_drift", "contact_path"], "checks_run": 12},
            {"name": "no_coriolis", "description": "drop V(q, qd)", "caught": False,
             "failing": [], "checks_run": 9},
            {"name": "drake_friction", "description": "mu x 10", "caught": False, "failing": [],
             "checks_run": 0, "skipped": "engine drake missing"},
        ],
        "table1": None,
        "timings_s": {"models": 0.04, "total": 12.345},
        "findings": [{"id": "energy_error", "title": "Energy <drift>", "verdict": "not reproduced",
                      "evidence": "E - E0 = 3e-6 & more", "figures": ["energy"]}],
    }


def _schema() -> dict:
    return json.loads((resources.files("crossval.report") / "schema.json").read_text())


# ---------------------------------------------------------------------------------------------
# Figure stubs: the real ones (matplotlib) are slow; these record their arguments.

#: Each figure function and the module it is drawn from.
FIGURES = {"path_figure": draw, "states_figure": scenarios_figures,
           "energy_figure": scenarios_figures, "error_figure": scenarios_figures,
           "contact_figure": scenarios_figures, "heatmap_figure": matrices_figures,
           "robot_figure": report_figures}
#: The page's sections of these results, in page order.
SECTIONS = ("summary", "robot", "matrices", "scenarios", "mutations", "table1", "findings",
            "animation", "provenance")


def _section(ctx: dict, name: str) -> dict:
    """The data of the family ``name``'s section in a report context."""
    (data,) = [s["data"] for s in ctx["family_sections"] if s["name"] == name]
    return data


def _with_scenarios(*names) -> dict:
    """Results holding only scenarios of these names (what a finding's links are read from)."""
    return {"scenarios": dict.fromkeys(names, {})}


@pytest.fixture(autouse=True)
def calls(monkeypatch):
    """The figure functions replaced by stubs; the list of (figure, args) they were called with."""
    made = []

    def stub(name):
        def fig(*args):
            made.append((name, args))
            of = " ".join(args[0]) if isinstance(args[0], dict) else type(args[0]).__name__
            return f'<svg class="stub" data-figure="{name}" data-of="{of}"></svg>'
        return fig

    for name, module in FIGURES.items():
        monkeypatch.setattr(module, name, stub(name))
    # no recorded convergence study: the page is the results' alone
    monkeypatch.setattr(scenarios_report, "CONVERGENCE_RECORD", Path("/nonexistent/c.json"))
    return made


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def test_synthetic_results_are_consistent():
    """The dict satisfies the schema and its summary is the one summarize() derives."""
    r = make_results()
    jsonschema.validate(json.loads(json.dumps(builder.finite(r))), _schema())
    cks = [CheckResult.from_dict(c) for c in r["checks"]]
    assert summarize(cks) == {k: r["summary"][k] for k in ("areas", "total", "ok")}
    assert [c["severity"] for c in r["checks"]] == ["pass", "near", "fail", "pass", "pass", "fail"]


# ---------------------------------------------------------------------------------------------
# fmt


@pytest.mark.parametrize(("value", "text"), [
    (None, "-"),
    (0.0, "0"), (-0.0, "0"), (0, "0"), (1.0, "1"), (-2.5, "-2.5"), (0.5, "0.5"),
    (3.14159265, "3.142"), (-3.14159265, "-3.142"), (1234.5678, "1235"), (9999.0, "9999"),
    (1e4, "1.00e+04"), (-1e4, "-1.00e+04"), (12345.678, "1.23e+04"), (-98765.4, "-9.88e+04"),
    (1e300, "1.00e+300"),
    (1e-3, "0.001"), (-1e-3, "-0.001"), (0.0011, "0.0011"), (0.000999, "9.99e-04"),
    (-2.5e-7, "-2.50e-07"), (5e-324, "4.94e-324"),
    (NAN, "nan"), (INF, "inf"), (-INF, "-inf"),
    (np.float64(0.25), "0.25"), (np.float64(1e5), "1.00e+05"), (np.float64(0.0), "0"),
    (12345, "12345"), (-7, "-7"), (10**20, "100000000000000000000"), (True, "True"),
    ("abc", "abc"), ("", ""), ("nan", "nan"), ([1e-06, 2.0], "[1e-06, 2.0]"),
])
def test_fmt(value, text):
    assert report_format.fmt(value) == text


# ---------------------------------------------------------------------------------------------
# _json_script


def test_json_script_is_compact_json():
    out = builder._json_script({"a": [1, 2.5], "b": None, "c": {"d": True}, "θ": "é"})
    assert isinstance(out, Markup)
    assert str(out) == '{"a":[1,2.5],"b":null,"c":{"d":true},"\\u03b8":"\\u00e9"}'
    assert str(builder._json_script(None)) == "null"
    assert str(builder._json_script([])) == "[]"


def test_json_script_escapes_every_closing_tag():
    out = builder._json_script({"s": "a</script><script>x</b></"})
    assert "</" not in out
    assert str(out) == '{"s":"a<\\/script><script>x<\\/b><\\/"}'
    assert json.loads(out) == {"s": "a</script><script>x</b></"}
    assert escape(out) == out  # Markup: placed into the page as it is, never re-escaped


# ---------------------------------------------------------------------------------------------
# check_rows


def test_check_rows_failures_first_then_near_then_pass_stable():
    assert report_format.check_rows(make_results()) == ROWS


def test_check_rows_margin_and_bound_text():
    r = {"checks": [
        _check("table1", "q", "e", "w", 3.0, 2.0, "why", expect_above=True),
        _check("table1", "q", "e", "w", -6.0, 4.0, "why"),
        _check("table1", "q", "e", "w", 5.0, 0.0, "why", expect_above=True),
        _check("table1", "q", "e", "w", NAN, 2.0, "why"),
    ]}
    rows = report_format.check_rows(r)
    assert [(x["severity"], x["value"], x["bound"], x["margin"]) for x in rows] == [
        ("fail", "nan", "<= 2", "nan"),
        ("near", "3", "> 2", "1.5"),
        ("pass", "-6", "<= 4", "-1.5"),
        ("pass", "5", "> 0", "-"),
    ]


def test_check_rows_empty():
    assert report_format.check_rows({"checks": []}) == []


# ---------------------------------------------------------------------------------------------
# context


def test_context_every_key(calls):
    r = make_results()
    ctx = builder.context(r)
    assert set(ctx) == {
        "title", "ok", "summary_areas", "summary_total", "summary_rows", "summary_parts",
        "not_run_notes", "engines", "engines_missing", "checks", "params", "model_hashes",
        "versions", "machine", "engine_settings", "options", "seed", "created",
        "schema_version", "family_sections", "findings", "animation_json", "timings", "sweep",
        "sections", "quick", "quick_note", "verdict_text", "agreement", "robot_svg", "tiers",
        "option_rows", "engine_setting_rows"}
    assert ctx["title"] == "crossval report: four-pendulum spherical robot (quick run)"
    assert ctx["quick"] is True
    assert ctx["quick_note"] == (
        "20 configurations, 1-s horizons, the paper's three scenarios unless "
        "<code>--scenarios</code> names others, three known-answer cases, no Table 1")
    assert isinstance(ctx["quick_note"], Markup)
    assert ctx["ok"] is False
    assert ctx["summary_areas"] == [
        {"area": "matrices", "passed": 2, "failed": 0, "near": 0, "meaning": "", "href": ""},
        {"area": "trajectory", "passed": 1, "failed": 0, "near": 1, "meaning": "", "href": ""},
        {"area": "energy", "passed": 0, "failed": 1, "near": 0, "meaning": "", "href": ""},
        {"area": "models", "passed": 1, "failed": 0, "near": 0, "meaning": "", "href": ""},
        {"area": "contact", "passed": 0, "failed": 1, "near": 0, "meaning": "", "href": ""}]
    assert ctx["verdict_text"] == (
        "No: 2 of 6 checks fail, in energy_drift (lagrangian), lift_off_time (pinocchio), each "
        "against the hand-derived Lagrangian within a bound that gives its reason (the table "
        "below: the check nearest its bound per engine and quantity). Not run, and not counted "
        "as passing: drake. The checks caught 1 of 2 planted physics bugs. 1 finding on the "
        "paper, with its evidence, below. This is a quick run: shorter horizons and fewer "
        "configurations.")
    assert ctx["agreement"] == {"engines": ["lagrangian", "pinocchio"], "rows": [
        {"quantity": "mass_matrix", "cells": [None, {
            "value": "2.50e-15", "bound": "<= 1.00e-12", "ratio": "0.0025", "severity": "pass",
            "where": "paper, 20 configurations", "grade": "exact"}]},
        {"quantity": "contact_path", "cells": [None, {
            "value": "7.00e-04", "bound": "<= 0.001", "ratio": "0.7", "severity": "near",
            "where": "free_slow, 0-1 s", "grade": "contact"}]},
        {"quantity": "energy_drift", "cells": [{
            "value": "3.00e-06", "bound": "<= 1.00e-06", "ratio": "3", "severity": "fail",
            "where": "double_half, 0-1 s (until lift-off)", "grade": "tight_contact"},
            None]},
        {"quantity": "lift_off_time", "cells": [None, {
            "value": "inf", "bound": "<= 0.01", "ratio": "inf", "severity": "fail",
            "where": "free_slow", "grade": "n/a"}]}]}
    # the grades by hand from the tier bounds (exact 1e-7, tight_contact 1e-5, contact 1e-3):
    # 2.5e-15 exact, 7e-4 contact, 3e-6 tight_contact; a lift-off time is not graded
    assert ctx["summary_parts"] == [{
        "template": "scenarios_summary.html.j2", "template_dir": None,
        "data": {"lift_off_table": {"engines": ["lagrangian", "pinocchio"], "rows": [
            {"scenario": "free_slow", "t_end": "1", "times": ["0.5", "-"]},
            {"scenario": "double_half", "t_end": "0.5", "times": ["-", "not run"]}]}}}]
    assert ctx["summary_rows"] == []  # no Table 1: no count of its cells
    assert ctx["not_run_notes"] == []
    assert ctx["summary_total"] == {"passed": 4, "failed": 2, "near": 1}
    assert ctx["engines"] == [
        {"name": "lagrangian", "kind": "reference", "ran": True, "reason": "",
         "notes": "the exact reference"},
        {"name": "pinocchio", "kind": "exact", "ran": True, "reason": "",
         "notes": "rolling as a constraint; no friction"},
        {"name": "drake", "kind": "contact", "ran": False,
         "reason": "import failed: no module named pydrake", "notes": ""},
        {"name": "twin", "kind": "-", "ran": False, "reason": "not selected", "notes": ""}]
    assert ctx["engines_missing"] == {"drake": "import failed: no module named pydrake"}
    assert ctx["checks"] == ROWS
    assert ctx["params"] == [
        {"name": "R", "value": "0.5", "unit": "m", "description": "shell radius"},
        {"name": "M", "value": "3", "unit": "kg",
         "description": "static mass: shell, frame, electronics and motors"},
        {"name": "m", "value": "0.25", "unit": "kg",
         "description": "mass of one pendulum bob (there are four)"},
        {"name": "r_m", "value": "0", "unit": "m",
         "description": "centre of the shell to each motor, along its axis"},
        {"name": "r_p", "value": "0.4", "unit": "m",
         "description": "pendulum rod length, motor axis to bob"},
        {"name": "g", "value": "9.81", "unit": "m/s^2",
         "description": "gravitational acceleration, along -z"},
        {"name": "I_s", "value": "0.00123", "unit": "kg m^2",
         "description": "static body's inertia about the centre"},
        {"name": "bob_inertia", "value": "1.00e-05", "unit": "kg m^2",
         "description": "each bob's own isotropic inertia (a point mass, nearly)"},
        {"name": "n_bobs", "value": "4", "unit": "", "description": ""}]  # not a known field
    assert ctx["robot_svg"] == ""  # these parameters have no name: not a RobotParams
    assert "robot_figure" not in [c[0] for c in calls]
    assert ctx["model_hashes"] == {"models/robot.urdf": "0123456789abcdef" * 4}
    assert ctx["versions"] == {"crossval": "0.1.0", "python": "3.11.9", "numpy": "2.0.2"}
    assert ctx["machine"] == {"platform": "Linux-6.1-x86_64", "cpu_count": 2}
    assert ctx["engine_settings"] == {"lagrangian": '{"integrator": "DOP853", "rtol": 1e-10}',
                                      "pinocchio": '{"dt": 0.001}'}
    assert ctx["options"] == ('{"engines": ["pinocchio"], "scenarios": ["free_slow", '
                              '"double_half"], "preset": "paper", "jobs": 1, "quick": true, '
                              '"seed": 20161, "n_configs": 20}')
    assert ctx["seed"] == 20161
    assert ctx["created"] == "2026-01-02T03:04:05+00:00"
    assert ctx["schema_version"] == "1.1"
    assert [(s["name"], s["anchor"], s["template"], s["template_dir"])
            for s in ctx["family_sections"]] == [
        ("matrices", "matrices", "matrices.html.j2", None),
        ("scenarios", "scenarios", "scenarios.html.j2", None),
        ("planted_bugs", "mutations", "mutations.html.j2", None),
        ("table1", "table1", "table1.html.j2", None)]  # no known answers, no closed loop
    mat = _section(ctx, "matrices")
    assert mat["matrix_rows"] == [
        {"engine": "pinocchio", "quantity": "mass_matrix", "value": "2.50e-15",
         "bound": "1.00e-12", "severity": "pass", "where": "paper, 20 configurations"},
        {"engine": "pinocchio", "quantity": "paper_literal", "value": "0.25", "bound": "0.05",
         "severity": "pass", "where": "paper, min at config 3"}]
    assert mat["matrix_n"] == 20
    assert mat["literal"] == {"pinocchio": "25.0%", "mujoco": "12.3%"}
    assert _section(ctx, "table1") == {"table1_rows": [], "table1_settings": [],
                                       "table1_notes": []}
    assert ctx["findings"] == [{"title": "Energy <drift>", "verdict": "not reproduced",
                                "evidence": "E - E0 = 3e-6 & more", "id": "energy_error",
                                "links": []}]
    mutations = _section(ctx, "planted_bugs")
    assert mutations["created"] == "2026-01-02T03:04:05+00:00"
    assert mutations["checking_mutation"] is None
    assert mutations["mutations"] == [
        {"name": "sign_of_gravity", "description": "g -> -g", "caught": "caught",
         "first": "energy_drift", "n_failing": 2, "checks_run": 12},
        {"name": "no_coriolis", "description": "drop V(q, qd)", "caught": "MISSED",
         "first": "-", "n_failing": 0, "checks_run": 9},
        {"name": "drake_friction", "description": "mu x 10",
         "caught": "NOT RUN: engine drake missing", "first": "-", "n_failing": 0,
         "checks_run": 0}]
    assert isinstance(ctx["animation_json"], Markup)
    assert json.loads(ctx["animation_json"]) == {  # an older result: the reference's frames only
        # the engines' declared colours; drake and twin, declaring none, the spare ones in turn
        "default": "double_half", "colors": {"lagrangian": "#222222", "pinocchio": "#1f77b4",
                                             "drake": "#9467bd", "twin": "#393b79"},
        "reference": "lagrangian",  # the engine table's entry of kind "reference"
        "scenarios": {"double_half": {
            "t": ANIMATION["t"], "R": ANIMATION["R"], "source": ANIMATION["source"],
            "models": {ANIMATION["source"]: {"centre": ANIMATION["centre"],
                                             "bobs": ANIMATION["bobs"]}}}}}
    assert "</" not in ctx["animation_json"]
    assert ctx["timings"] == {"models": "0.0 s", "total": "12.3 s"}
    assert ctx["sweep"] is None
    assert ctx["sections"] == ("summary", "robot", "matrices", "scenarios", "mutations", "table1",
                               "findings", "animation", "provenance")
    assert ctx["sections"] == SECTIONS


def test_context_scenarios_and_their_figures(calls):
    r = make_results()
    ctx = builder.context(r)
    s1, s2 = _section(ctx, "scenarios")["scenarios"]
    n_fig = 5
    assert [c[0] for c in calls] == ["heatmap_figure"] + (  # in page order
        ["error_figure", "states_figure", "energy_figure", "contact_figure", "path_figure"] * 2)
    for k, name in enumerate(["free_slow", "double_half"]):
        window = {"t_end": r["scenarios"][name]["t_end"],
                  "horizon": {e: None for e in r["scenarios"][name]["series"]}}
        for name_fig, args in calls[1 + k * n_fig:1 + (k + 1) * n_fig]:
            assert len(args) == (4 if name_fig == "contact_figure" else 3), name_fig
            assert args[0] is r["scenarios"][name]["series"] and args[1] is r["engines"]
            assert args[2] == window
            if name_fig == "contact_figure":
                assert args[3] is None  # no setup recorded: no weight line
    assert calls[0] == ("heatmap_figure", (r["matrices"]["entrywise_max_abs"],))
    assert calls[0][1][0] is r["matrices"]["entrywise_max_abs"]
    stub = '<svg class="stub" data-figure="{}" data-of="{}"></svg>'.format
    two, one = "lagrangian pinocchio", "lagrangian"
    assert s1 == {
        "name": "free_slow", "t_end": "1", "wall_time": "1.235",
        "path_svg": stub("path_figure", two), "states_svg": stub("states_figure", two),
        "energy_svg": stub("energy_figure", two), "error_svg": stub("error_figure", two),
        "contact_svg": stub("contact_figure", two),
        "lift_off": {"lagrangian": "0.5", "pinocchio": "-"},
        "friction_ratio_max": "0.0456",
        "checks": [ROWS[1], ROWS[2]],  # "free_slow" and "free_slow, ...": failures first
        "description": "", "paper_ref": "", "setup": "", "setup_table": None, "cut": "",
        "window": "every model is compared over the whole horizon, 0-1 s",
        "captions": s1["captions"],
    }
    assert s1["captions"]["path"].startswith("Path of the contact point (lagrangian, pinocchio)")
    assert all(s1["captions"][f].endswith("every model is compared over the whole horizon, "
                                          "0-1 s.") for f in ("states", "energy", "error",
                                                              "contact"))
    assert s2 == {
        "name": "double_half", "t_end": "0.5", "wall_time": "1.23e+04",
        "path_svg": stub("path_figure", one), "states_svg": stub("states_figure", one),
        "energy_svg": stub("energy_figure", one), "error_svg": stub("error_figure", one),
        "contact_svg": stub("contact_figure", one),
        "lift_off": {"lagrangian": "-"},
        "friction_ratio_max": "-",  # no such key: "-"
        "checks": [ROWS[0]],
        "description": "", "paper_ref": "", "setup": "", "setup_table": None, "cut": "",
        "window": "every model is compared over the whole horizon, 0-0.5 s",
        "captions": s2["captions"],
    }
    for s in (s1, s2):
        for key in ("path_svg", "states_svg", "energy_svg", "error_svg", "contact_svg"):
            assert isinstance(s[key], Markup)
    assert _section(ctx, "matrices")["heatmap_svg"] == stub("heatmap_figure", "pinocchio")
    assert isinstance(_section(ctx, "matrices")["heatmap_svg"], Markup)


def test_context_scenario_checks_match_the_name_exactly():
    r = make_results()
    r["checks"] = [
        _check("trajectory", "q", "e", "free_slow", 1.0, 2.0, ""),
        _check("trajectory", "q", "e", "free_slow, 0-1 s", 1.5, 2.0, ""),
        _check("trajectory", "q", "e", "free_slowest, 0-1 s", 0.5, 2.0, ""),
        _check("trajectory", "q", "e", "free_slowest", 0.25, 2.0, ""),
        _check("trajectory", "q", "e", "in free_slow, 0-1 s", 0.75, 2.0, ""),
        _check("trajectory", "q", "e", "double_half,", 0.125, 2.0, ""),
    ]
    s1, s2 = _section(builder.context(r), "scenarios")["scenarios"]
    assert [c["value"] for c in s1["checks"]] == ["1.5", "1"]  # near first
    assert [c["value"] for c in s2["checks"]] == ["0.125"]


def test_context_defaults_and_empty_parts(calls):
    r = make_results()
    del r["summary"]["engines_missing"]
    r["matrices"]["entrywise_max_abs"] = {}
    for out in r["scenarios"].values():
        out.pop("animation", None)
    r["summary"]["ok"] = True
    ctx = builder.context(r)
    assert ctx["engines_missing"] == {}
    assert _section(ctx, "matrices")["heatmap_svg"] == ""
    assert "heatmap_figure" not in [c[0] for c in calls]
    assert str(ctx["animation_json"]) == "null"
    assert ctx["ok"] is True


def test_animation_of_every_scenario_and_model():
    r = make_results()
    frames = {"centre": [[0.0, 0.0, 0.5]], "bobs": [[[0.0, 0.0, 0.6]] * 4]}
    r["scenarios"]["free_slow"]["animation"] = {
        "t": [0.0], "R": 0.5, "source": "lagrangian",
        "models": {"lagrangian": frames, "pinocchio": frames}}
    a = builder.animation(r)
    assert list(a["scenarios"]) == ["free_slow", "double_half"]
    assert a["scenarios"]["free_slow"] == {"t": [0.0], "R": 0.5, "source": "lagrangian",
                                           "models": {"lagrangian": frames, "pinocchio": frames}}
    assert a["default"] == "free_slow"  # no animation_scenario in the options: the first one
    r["options"]["animation_scenario"] = "double_half"
    assert builder.animation(r)["default"] == "double_half"
    r["options"]["animation_scenario"] = "nowhere"
    assert builder.animation(r)["default"] == "free_slow"
    del r["scenarios"]["double_half"]["animation"]
    assert list(builder.animation(r)["scenarios"]) == ["free_slow"]
    r["scenarios"]["free_slow"]["animation"] = {}
    assert builder.animation(r) is None


def test_context_table1(monkeypatch):
    seen = []
    rows = [{"c": 1, "verdict": "reproduced"}, {"c": 2, "verdict": "not reproduced"},
            {"c": 3, "verdict": "reproduced"}]
    monkeypatch.setattr(table1_report, "table1_cells",
                        lambda t: seen.append(("cells", t)) or rows)
    monkeypatch.setattr(table1_report, "table1_format",
                        lambda t: seen.append(("text", t)) or "TEXT")
    r = make_results()
    ctx = builder.context(r)
    assert _section(ctx, "table1")["table1_rows"] == [] and seen == []
    assert ctx["summary_rows"] == []
    assert "Table 1" not in ctx["verdict_text"]
    r["table1"] = table = {"designs": {}}
    ctx = builder.context(r)
    # the cells once; of the text only what follows its cells and reasons (none in "TEXT")
    assert _section(ctx, "table1") == {"table1_rows": rows, "table1_settings": [],
                                       "table1_notes": []}
    assert table1_report.table1_counts(rows) == {"reproduced": 2, "not_reproduced": 1,
                                                 "total": 3}
    assert ctx["summary_rows"] == [{
        "label": "Table 1 cells", "href": "#table1", "text": "2 reproduced, 1 not reproduced (of 3)",
        "meaning": "findings on the paper, not pass/fail of the engines", "severity": "near"}]
    assert "The paper's Table 1: 2 of 3 cells reproduced, 1 not." in ctx["verdict_text"]
    assert seen == [("cells", table), ("cells", table), ("text", table)]  # summary, section
    assert all(t is table for _, t in seen)


def test_context_with_a_sweep():
    r = make_results()
    r["sweep"] = copy.deepcopy(SWEEP)
    ctx = builder.context(r)
    # the same figure, its models in the results' styles: a pure function
    assert ctx["sweep"] == builder._sweep(SWEEP, r["engines"])
    assert ctx["sweep"]["rows"] == SWEEP_ROWS
    assert ctx["sections"] == SECTIONS + ("sweep",)
    r["sweep"] = None
    ctx = builder.context(r)
    assert ctx["sweep"] is None and ctx["sections"] == SECTIONS


# ---------------------------------------------------------------------------------------------
# _sweep


def test_sweep_none_or_empty():
    assert builder._sweep(None) is None
    assert builder._sweep({}) is None


def test_sweep_rows_and_header():
    out = builder._sweep(copy.deepcopy(SWEEP))
    assert out.pop("svg").startswith("<svg")  # the distributions' figure
    assert out == {
        "source": "/data/sweep/sweep_summary.json", "n_cases": 16, "seed": 7, "t_end": 2.0,
        "scheduler": "processes", "wall": "61.25 s wall", "rows": SWEEP_ROWS,
        "worst": [{"engine": "pinocchio", "seed": 11, "status": "fail", "ratio": "5.00e+05",
                   "command": "crossval sweep --seed 11 --n 1"},
                  {"engine": "mujoco", "seed": 3, "status": "error", "ratio": "-",
                   "command": "crossval sweep --seed 3"}],
    }


def test_sweep_without_settings_execution_or_worst():
    out = builder._sweep({"source": "s.json", "summary": {"distributions": {}}})
    assert out.pop("svg").startswith("<svg")
    assert out == {
        "source": "s.json", "n_cases": None, "seed": None, "t_end": None, "scheduler": "?",
        "wall": "", "rows": [], "worst": []}
    sw = {"source": "s.json", "summary": {"distributions": {},
                                          "execution": {"wall_s": 0.0, "scheduler": "dask"}}}
    out = builder._sweep(sw)
    assert out["wall"] == "0 s wall" and out["scheduler"] == "dask"


# ---------------------------------------------------------------------------------------------
# _env and build_html


class _Page(HTMLParser):
    """Section ids, table rows by id, the verdict's text and the animation data."""

    def __init__(self, html):
        super().__init__(convert_charrefs=True)
        self.sections, self.tables, self.texts = [], {}, {}
        self._table = self._row = self._cell = self._text = None
        self.feed(html)

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "section" and "data-section" in attrs:
            self.sections.append(attrs["id"])
        if tag == "table" and "id" in attrs:
            self._table = attrs["id"]
            self.tables[self._table] = []
        if tag == "tr" and self._table:
            self._row = []
        if tag in ("td", "th") and self._row is not None:
            self._cell = ""
        if attrs.get("id") in ("verdict", "anim-data", "mutation-scores", "quick-note",
                                "scenarios-not-run"):
            self._text = attrs["id"]
            self.texts[self._text] = ""

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data
        if self._text is not None:
            self.texts[self._text] += data

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append(self._cell.strip())
            self._cell = None
        if tag == "tr" and self._row is not None and self._table:
            self.tables[self._table].append(self._row)
            self._row = None
        if tag == "table":
            self._table = None
        if tag in ("p", "script"):
            self._text = None


def test_env_is_strict_escaping_and_trims_blocks():
    env = builder._env()
    with pytest.raises(jinja2.UndefinedError):
        env.from_string("{{ nope }}").render()
    assert env.from_string("<p>\n  {% if 1 %}\nyes\n  {% endif %}\n</p>").render() == "<p>\nyes\n</p>"
    assert {"report.html.j2", "sections/summary.html.j2", "report.js"} <= set(env.list_templates())
    assert env.get_template("sections/findings.html.j2").render(
        findings=[{"id": "x", "title": "<b>", "verdict": "v", "evidence": "&", "links": []}]
    ).count("&lt;b&gt;") == 1


def test_build_html_every_section_and_the_verdict():
    p = _Page(builder.build_html(make_results()))
    assert p.sections == list(SECTIONS)
    assert " ".join(p.texts["verdict"].split()) == (
        "FAIL: 4 passed, 2 failed (1 near their bound); NOT RUN: drake "
        "(a missing engine is not a pass)")
    r = make_results()
    r["summary"]["ok"] = True
    r["summary"]["engines_missing"] = {}
    assert " ".join(_Page(builder.build_html(r)).texts["verdict"].split()) == (
        "PASS: 4 passed, 2 failed (1 near their bound)")


def test_scenarios_not_run_are_named_on_the_first_screen():
    r = make_results()
    assert "scenarios-not-run" not in _Page(builder.build_html(r)).texts
    r["summary"]["scenarios_not_run"] = {"paper_single": "why one", "paper_free": "why two",
                                         "free_slow": "why one"}
    assert builder.context(r)["not_run_notes"] == [{
        "id": "scenarios-not-run", "title": "Scenarios", "not_run": r["summary"]["scenarios_not_run"],
        "by_reason": [(["paper_single", "free_slow"], "why one"), (["paper_free"], "why two")]}]
    assert " ".join(_Page(builder.build_html(r)).texts["scenarios-not-run"].split()) == (
        "Scenarios not run (not a pass): paper_single, free_slow: why one; "
        "paper_free: why two")


def test_a_quick_run_says_so_and_a_full_one_does_not():
    r = make_results()
    p = _Page(builder.build_html(r))
    assert " ".join(p.texts["quick-note"].split()) == (
        "Quick run (crossval run --quick): 20 configurations, 1-s horizons, the paper's three "
        "scenarios unless --scenarios names others, three known-answer cases, no Table 1. "
        "A smoke test, not the full validation.")
    r["options"]["quick"] = False
    html = builder.build_html(r)
    assert "quick-note" not in _Page(html).texts and "(quick run)" not in html
    ctx = builder.context(r)
    assert ctx["quick"] is False and ctx["title"] == \
        "crossval report: four-pendulum spherical robot"
    del r["options"]["quick"]
    assert builder.context(r)["quick"] is False


def test_window_setup_and_links():
    r = make_results()
    r["checks"] = [
        _check("trajectory", "contact_path", "pinocchio", "free_slow, 0-0.42 s", 1.0, 2.0, "",
               details={"horizon": 0.42}),
        _check("contact", "slip", "pinocchio", "free_slow, 0-0.4 s", 1.0, 2.0, "",
               details={"horizon": 0.4}),
        _check("contact", "slip", "lagrangian", "free_slowest, 0-0.1 s", 1.0, 2.0, "",
               details={"horizon": 0.1}),
        _check("contact", "slip", "mujoco", "free_slow, 0-0.2 s", 1.0, 2.0, "",
               details={"horizon": 0.2}),
    ]
    series = r["scenarios"]["free_slow"]["series"]
    w = scenarios_report.windows(r, "free_slow", series)
    assert w == {"t_end": 1.0, "horizon": {"lagrangian": None, "pinocchio": 0.4}}
    assert scenarios_report.window_text(w) == ("compared over 0-1 s except pinocchio to 0.4 s (after "
                                       "lift-off or once the contact is unsafe; shaded)")
    assert scenarios_report.window_text({"t_end": 1.0, "horizon": {"a": 1.0, "b": None}}) == (
        "every model is compared over the whole horizon, 0-1 s")
    setup = {"q0": [0.0, 1.5, 0.25, 0, 0, 0, 0, 0, 1.0], "qd0": [0, 0, 0, 0.5, 0, 0, 0, 0, 0],
             "tau": [0.0, -0.5, 0.0, 0.0], "b_motor": 0.0, "b_roll": 0.0}
    assert scenarios_report.setup_text(setup) == (
        "Start: phi = 0, theta = 1.5, psi = 0.25, x = 0, y = 0, a1 = 0, a2 = 0, a3 = 0, a4 = 1 "
        "(rad, m); initial rates: dx/dt = 0.5 (rad/s, m/s); constant torques tau2 = -0.5 N m; "
        "no damping.")
    still = {**setup, "qd0": [0] * 9, "tau": [0] * 4, "b_roll": 0.01}
    assert scenarios_report.setup_text(still).endswith(
        "initial rates: at rest (rad/s, m/s); no motor torque; damping b_motor = 0, "
        "b_roll = 0.01.")
    assert scenarios_report.setup_text(None) == ""
    f = {"id": "contact_loss", "title": "Lift-off", "evidence": "at paper_free: t = 0.44 s",
         "figures": {"double_half": {"x": 1}}}
    assert builder.evidence_links(f, _with_scenarios("paper_free", "double_half",
                                                     "free_slow")) == [
        ("scenario paper_free", "#scenario-paper_free"),
        ("scenario double_half", "#scenario-double_half")]
    f = {"id": "eq22", "title": "Eq. 22", "evidence": "the mass matrix", "figures": {}}
    assert builder.evidence_links(f, _with_scenarios("a")) == [("mass matrices", "#matrices")]
    f = {"id": "table1_cells", "title": "x", "evidence": "", "figures": {"paper_literal": 1}}
    assert builder.evidence_links(f, _with_scenarios()) == [("mass matrices", "#matrices"),
                                                            ("Table 1", "#table1")]
    assert builder.evidence_links({"id": "y", "title": "Table 1 cells"}, _with_scenarios()) == [
        ("Table 1", "#table1")]
    assert builder.evidence_links({"id": "closed_loop", "title": "Closed loop"},
                                  _with_scenarios()) == [("closed loop", "#closed-loop")]


def test_robot_drawing_from_the_results_parameters(calls):
    from crossval.foundations.params import PAPER

    svg = builder.robot_svgs(PAPER.as_dict())
    assert calls == [("robot_figure", (PAPER,))] and svg == {builder.ROBOT_SVG: (
        '<svg class="stub" data-figure="robot_figure" data-of="RobotParams"></svg>')}
    assert builder.robot_svgs({**PAPER.as_dict(), "R": -1.0}) == {}  # invalid: no drawing
    assert len(calls) == 1
    ctx = builder.context({**make_results(), "params": PAPER.as_dict()})
    assert ctx["robot_svg"] == svg[builder.ROBOT_SVG] and isinstance(ctx["robot_svg"], Markup)
    assert [c for c in calls if c[0] == "robot_figure"] == [("robot_figure", (PAPER,))] * 2


@pytest.mark.parametrize("check, ratio", [
    ({"value": 1.0, "bound": 4.0, "expect_above": False}, 0.25),
    ({"value": 4.0, "bound": 1.0, "expect_above": True}, 0.25),
    ({"value": 0.5, "bound": 0.25, "expect_above": True}, 0.5),
    ({"value": 0.0, "bound": 1.0, "expect_above": True}, math.inf),
    ({"value": 0.0, "bound": 0.0, "expect_above": False}, 0.0),
    ({"value": 1.0, "bound": 0.0, "expect_above": False}, math.inf),
    ({"value": math.nan, "bound": 1.0, "expect_above": False}, math.inf),
    ({"value": None, "bound": 1.0, "expect_above": False}, math.inf),
    ({"value": "inf", "bound": 1.0, "expect_above": False}, math.inf),
])
def test_ratio(check, ratio):
    assert report_format.ratio(check) == ratio


def test_agreement_keeps_the_check_nearest_its_bound():
    r = make_results()
    r["checks"] = [
        _check("trajectory", "contact_path", "pinocchio", "a, 0-1 s", 1.0, 4.0, ""),
        _check("trajectory", "contact_path", "pinocchio", "b, 0-1 s", 3.0, 4.0, ""),
        _check("trajectory", "contact_path", "pinocchio", "c, 0-1 s", 2.0, 4.0, ""),
        _check("trajectory", "not_in_the_table", "pinocchio", "c", 9.0, 1.0, ""),
        _check("models", "mass_matrix", "*", "all", 9.0, 1.0, ""),
    ]
    a = builder.agreement(r)
    assert a == {"engines": ["pinocchio"], "rows": [{"quantity": "contact_path", "cells": [{
        "value": "3", "bound": "<= 4", "ratio": "0.75", "severity": "near",
        "where": "b, 0-1 s", "grade": "none"}]}]}  # 3 > 1e-1: above every tier


def test_area_rows_say_what_mutations_count():
    r = make_results()
    r["summary"]["areas"]["mutations"] = {"passed": 0, "failed": 1, "near": 0}
    rows = {a["area"]: a["meaning"] for a in builder.area_rows(r)}
    assert rows["mutations"] == "1/2 planted physics bugs caught (1 not run: engine missing)"
    r["mutations"] = [m for m in r["mutations"] if not m.get("skipped")]
    assert builder.area_rows(r)[-1]["meaning"] == "1/2 planted physics bugs caught"


def test_build_html_tables_show_each_check():
    html = builder.build_html(make_results())
    p = _Page(html)
    keys = ("severity", "area", "quantity", "engine", "where", "value", "bound", "margin",
            "grade", "relative", "reason")
    assert p.tables["checks"][1:] == [[row[k] for k in keys] for row in ROWS]
    assert p.tables["summary-areas"][1:] == [
        ["matrices", "2", "0", "0", ""], ["trajectory", "1", "0", "1", ""],
        ["energy", "0", "1", "0", ""], ["models", "1", "0", "0", ""], ["contact", "0", "1", "0", ""]]
    assert p.tables["agreement"] == [
        ["quantity", "lagrangian", "pinocchio"],
        ["mass_matrix", "-", "2.50e-15 <= 1.00e-12 grade exact"],
        ["contact_path", "-", "7.00e-04 <= 0.001 grade contact"],
        ["energy_drift", "3.00e-06 <= 1.00e-06 grade tight_contact", "-"],
        ["lift_off_time", "-", "inf <= 0.01 grade n/a"]]
    assert p.tables["lift-off"] == [["lift-off time (s)", "lagrangian", "pinocchio"],
                                    ["free_slow (0-1 s)", "0.5", "-"],
                                    ["double_half (0-0.5 s)", "-", "not run"]]
    assert p.tables["engines"][1:] == [
        ["lagrangian", "reference", "yes", "the exact reference"],
        ["pinocchio", "exact", "yes", "rolling as a constraint; no friction"],
        ["drake", "contact", "NOT RUN: import failed: no module named pydrake", ""],
        ["twin", "-", "NOT RUN: not selected", ""]]
    assert p.tables["matrix-checks"][1:] == [
        ["pinocchio", "mass_matrix", "2.50e-15", "1.00e-12", "paper, 20 configurations"],
        ["pinocchio", "paper_literal", "0.25", "0.05", "paper, min at config 3"]]
    assert p.tables["mutation-table"][1:] == [
        ["sign_of_gravity", "g -> -g", "caught", "energy_drift", "2 / 12"],
        ["no_coriolis", "drop V(q, qd)", "MISSED", "-", "0 / 9"],
        ["drake_friction", "mu x 10", "NOT RUN: engine drake missing", "-", "0 / 0"]]
    assert p.tables["params"][1:] == [[d["name"], d["value"], d["unit"], d["description"]]
                                      for d in builder.context(make_results())["params"]]
    assert "sweep" not in p.tables and "sweep-distributions" not in p.tables
    assert "12.3%" in html and "25.0%" in html and "12.3 s" in html
    assert ["total", "12.3 s"] in p.tables["provenance-timings"]


def test_build_html_escapes_text_but_not_figures_or_data():
    html = builder.build_html(make_results())
    assert "integrator &lt;tolerance&gt; &amp; step" in html
    assert "<tolerance>" not in html
    assert "Energy &lt;drift&gt;" in html and "E - E0 = 3e-6 &amp; more" in html
    assert '<svg class="stub" data-figure="path_figure" data-of="lagrangian pinocchio"></svg>' in html
    assert html.count('<svg class="stub"') == 11
    assert "</script><script>alert(1)" not in html
    p = _Page(html)
    assert json.loads(p.texts["anim-data"]) == json.loads(
        builder.context(make_results())["animation_json"])
    assert json.loads(p.texts["anim-data"])["scenarios"]["double_half"]["source"] == \
        ANIMATION["source"]  # the script-closing text survives, escaped


def test_build_html_sweep_section():
    r = make_results()
    r["sweep"] = copy.deepcopy(SWEEP)
    p = _Page(builder.build_html(r))
    assert p.sections[-3:] == ["sweep", "animation", "provenance"]
    assert p.tables["sweep-distributions"][1:] == [
        [x["engine"], x["quantity"], x["kind"], str(x["n"]), x["median_ratio"], x["p90_ratio"],
         x["max_ratio"], x["median"], x["p90"], x["max"], x["bound"], x["unit"],
         "yes" if x["holds"] else "NO"] for x in SWEEP_ROWS]
    assert p.tables["sweep-worst"][1:] == [
        ["pinocchio", "11", "fail", "5.00e+05", "crossval sweep --seed 11 --n 1"],
        ["mujoco", "3", "error", "-", "crossval sweep --seed 3"]]


# ---------------------------------------------------------------------------------------------
# files._write_temp and files._remove


def test_write_temp_beside_the_path_utf8_and_shared_mode(tmp_path, umask_022, monkeypatch):
    synced = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: synced.append(fd) or real_fsync(fd))
    target = tmp_path / "a" / "b" / "index.html"  # parents created
    tmp = files._write_temp(target, "θ <p>\n")
    assert isinstance(tmp, str)
    p = Path(tmp)
    assert p.parent == target.parent
    assert p.name.startswith(".index.html.") and p.name.endswith(".tmp")
    assert len(p.name) > len(".index.html..tmp")
    assert p.read_bytes() == "θ <p>\n".encode()
    assert stat.S_IMODE(p.stat().st_mode) == 0o644
    assert os.umask(0o022) == 0o022  # restored
    assert len(synced) == 1 and isinstance(synced[0], int)
    assert not target.exists()
    tmp2 = files._write_temp(target, "")  # the folder exists already
    assert tmp2 != tmp and Path(tmp2).read_bytes() == b""
    assert sorted(x.name for x in target.parent.iterdir()) == sorted([p.name, Path(tmp2).name])


def test_write_temp_mode_follows_the_umask(tmp_path):
    old = os.umask(0o077)
    try:
        tmp = files._write_temp(tmp_path / "x.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp).st_mode) == 0o600


def test_write_temp_is_utf8_whatever_the_locale(tmp_path):
    old = locale.setlocale(locale.LC_CTYPE)
    try:
        locale.setlocale(locale.LC_CTYPE, "C")  # an ASCII locale (unless Python's UTF-8 mode)
        tmp = files._write_temp(tmp_path / "x.html", "θ")
    finally:
        locale.setlocale(locale.LC_CTYPE, old)
    assert Path(tmp).read_bytes() == b"\xce\xb8"


def test_write_temp_failure_leaves_nothing(tmp_path):
    with pytest.raises(UnicodeEncodeError):
        files._write_temp(tmp_path / "index.html", "a\ud800b")  # a lone surrogate
    assert list(tmp_path.iterdir()) == []


def test_remove(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    files._remove(str(f))
    assert not f.exists()
    files._remove(str(f))  # already gone: no error
    (tmp_path / "d").mkdir()
    with pytest.raises(OSError):
        files._remove(str(tmp_path / "d"))  # any other error is raised


# ---------------------------------------------------------------------------------------------
# write_outputs


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture
def previous(tmp_path):
    """A folder holding a previous report."""
    (tmp_path / "index.html").write_text("<p>old report</p>")
    (tmp_path / "results.json").write_text('{"old": true}\n')
    return tmp_path


def test_write_outputs_writes_both_files(tmp_path, umask_022):
    r = make_results()
    out = tmp_path / "new" / "run"
    paths = builder.write_outputs(r, str(out))  # a str folder, created
    assert paths == (out / "results.json", out / "index.html")
    assert all(isinstance(p, Path) for p in paths)
    assert sorted(p.name for p in out.iterdir()) == ["index.html", "results.json"]
    text = (out / "results.json").read_text()
    assert text == json.dumps(builder.finite(r), indent=1, allow_nan=False) + "\n"
    assert (out / "index.html").read_text() == builder.build_html(r)
    for p in paths:
        assert stat.S_IMODE(p.stat().st_mode) == 0o644


def test_written_json_validates_and_round_trips(tmp_path):
    r = make_results()
    r["checks"][0]["details"]["array"] = np.array([[0.5, 1.0], [2.0, 4.0]])
    r["checks"][0]["details"]["scalars"] = [np.float32(0.5), np.int64(-3)]
    builder.write_outputs(r, tmp_path)
    data = json.loads((tmp_path / "results.json").read_text())
    jsonschema.validate(data, _schema())
    assert data["checks"][5]["value"] == "inf"
    assert [c["value"] for c in data["checks"][:5]] == [c["value"] for c in CHECKS[:5]]
    assert data["checks"][0]["details"]["array"] == [[0.5, 1.0], [2.0, 4.0]]
    assert data["checks"][0]["details"]["scalars"] == [0.5, -3]
    assert data["scenarios"]["double_half"]["animation"] == ANIMATION
    assert data["scenarios"]["free_slow"]["series"]["lagrangian"]["normal_force"] == [30.0, None, 10.0]
    expected = builder.finite(make_results())
    for key in expected:
        if key != "checks":
            assert data[key] == expected[key], key


def test_write_outputs_replaces_the_previous_report(previous):
    builder.write_outputs(make_results(), previous)
    assert sorted(p.name for p in previous.iterdir()) == ["index.html", "results.json"]
    assert json.loads((previous / "results.json").read_text())["schema_version"] == "1.1"
    assert "old report" not in (previous / "index.html").read_text()


def test_unserialisable_results_keep_the_previous_report(previous):
    before = _snapshot(previous)
    r = make_results()
    r["checks"][0]["details"]["bad"] = {1, 2}
    with pytest.raises(TypeError, match="not JSON serialisable: set"):
        builder.write_outputs(r, previous)
    assert _snapshot(previous) == before


def test_non_finite_number_the_encoder_sees_is_refused(previous, monkeypatch):
    """JSON has no NaN: one that reaches the encoder (here through a numpy value finite()
    leaves alone) is refused, never written as the non-standard NaN."""
    before = _snapshot(previous)
    monkeypatch.setattr(builder, "finite", lambda obj: obj)
    r = make_results()
    r["checks"][5]["value"] = np.float32("nan")
    with pytest.raises(ValueError, match="Out of range float"):
        builder.write_outputs(r, previous)
    assert _snapshot(previous) == before


def test_failed_html_write_keeps_both_previous_files(previous):
    before = _snapshot(previous)
    r = make_results()
    r["checks"][1]["reason"] = "bad \ud800 text"  # fine in JSON (escaped), unwritable in UTF-8
    with pytest.raises(UnicodeEncodeError):
        builder.write_outputs(r, previous)
    assert _snapshot(previous) == before  # the JSON's temporary file is removed too


def test_interrupt_before_the_renames_keeps_both_previous_files(previous, monkeypatch):
    before = _snapshot(previous)
    real_fsync, n = os.fsync, []

    def fsync(fd):
        n.append(fd)
        if len(n) == 2:  # while the HTML's temporary file is written
            raise KeyboardInterrupt
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(KeyboardInterrupt):
        builder.write_outputs(make_results(), previous)
    assert len(n) == 2
    assert _snapshot(previous) == before


def test_unwritable_folder_keeps_both_previous_files(previous, monkeypatch):
    """As a read-only folder does (root ignores the mode bits, so the refusal is simulated)."""
    import tempfile

    before = _snapshot(previous)
    real, n = tempfile.mkstemp, []

    def mkstemp(**kw):
        n.append(kw)
        if len(n) == 2:
            raise PermissionError(13, "Permission denied", kw["dir"])
        return real(**kw)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    with pytest.raises(PermissionError):
        builder.write_outputs(make_results(), previous)
    assert _snapshot(previous) == before
    assert [k["prefix"] for k in n] == [".results.json.", ".index.html."]


@pytest.mark.skipif(sys.platform == "win32" or os.geteuid() == 0,
                    reason="needs POSIX permissions that apply (not root)")
def test_read_only_folder_keeps_both_previous_files(previous):
    before = _snapshot(previous)
    previous.chmod(0o555)
    try:
        with pytest.raises(PermissionError):
            builder.write_outputs(make_results(), previous)
    finally:
        previous.chmod(0o755)
    assert _snapshot(previous) == before


# ---------------------------------------------------------------------------------------------
# finite and json_default


@pytest.mark.parametrize(("value", "expected"), [
    (NAN, "nan"), (INF, "inf"), (-INF, "-inf"), (np.float64("nan"), "nan"),
    (np.float64("-inf"), "-inf"), (np.float32("inf"), "inf"), (np.float16("nan"), "nan"),
])
def test_finite_names_non_finite_floats(value, expected):
    assert files.finite(value) == expected


@pytest.mark.parametrize("value", [1.5, 0.0, -0.0, -2.5e-300, 1e308, 5e-324, 0, -3, True, False,
                                   None, "nan", "", "inf"])
def test_finite_keeps_everything_else(value):
    out = files.finite(value)
    assert out == value and type(out) is type(value)


def test_finite_recurses_and_copies():
    data = {"a": [1.0, NAN, (INF, {"b": -INF, "c": 2})], "d": {"e": {"f": NAN}}, "g": (),
            "h": "x", 3: [None]}
    before = copy.deepcopy(data)
    out = files.finite(data)
    assert out == {"a": [1.0, "nan", ["inf", {"b": "-inf", "c": 2}]], "d": {"e": {"f": "nan"}},
                   "g": [], "h": "x", 3: [None]}
    assert isinstance(out["a"][2], list) and isinstance(out["g"], list)
    assert out is not data and out["a"] is not data["a"]
    assert math.isnan(data["a"][1]) and data["a"][2][0] == INF  # the input is not changed
    assert json.dumps(data, default=str) == json.dumps(before, default=str)


def test_finite_numpy_values():
    out = files.finite({"arr": np.array([1.0, np.nan, np.inf, -np.inf]),
                          "mat": np.array([[0.5, np.nan], [2.0, 3.0]]),
                          "ints": np.arange(3), "f32": np.float32(0.5), "i64": np.int64(-3),
                          "b": np.bool_(True)})
    assert out == {"arr": [1.0, "nan", "inf", "-inf"], "mat": [[0.5, "nan"], [2.0, 3.0]],
                   "ints": [0, 1, 2], "f32": 0.5, "i64": -3, "b": True}
    assert json.dumps(out, allow_nan=False)  # strict JSON now
    assert type(out["ints"][0]) is int and type(out["f32"]) is float and type(out["b"]) is bool


@pytest.mark.parametrize(("value", "expected", "kind"), [
    (np.float64(0.25), 0.25, float), (np.float32(-0.5), -0.5, float), (np.int64(-3), -3, int),
    (np.uint8(255), 255, int), (np.int32(0), 0, int),
    (np.array([[1, 2], [3, 4]]), [[1, 2], [3, 4]], list), (np.array([0.5]), [0.5], list),
    (np.array([]), [], list),
])
def test_json_default_numpy(value, expected, kind):
    out = files.json_default(value)
    assert out == expected and type(out) is kind
    assert json.dumps(out) == json.dumps(expected)  # plain Python values


@pytest.mark.parametrize(("value", "name"), [({1, 2}, "set"), (object(), "object"),
                                              (1 + 2j, "complex"), (np.bool_(True), "bool"),
                                              (b"x", "bytes"), (Path("p"), "PosixPath")])
def test_json_default_refuses_the_rest(value, name):
    if name == "PosixPath" and sys.platform == "win32":
        name = "WindowsPath"
    with pytest.raises(TypeError) as exc:
        files.json_default(value)
    assert str(exc.value) == f"not JSON serialisable: {name}"


def test_json_default_in_json_dumps():
    assert json.dumps({"a": np.float64(1.5), "b": np.array([1, 2])},
                      default=files.json_default) == '{"a": 1.5, "b": [1, 2]}'


# ---------------------------------------------------------------------------------------------
# both mutation scores: the physics mutants of this run and the checking code's


CHECKING = {"date": "2026-12-16", "command": "python mutation_testing/run.py", "tool": "mutmut 3.8.1",
            "total": 200, "killed": 187, "score": 0.935, "target": 0.9, "unexplained": 0,
            "survivors": 13}


def _scores_text(results) -> str:
    return " ".join(_Page(builder.build_html(results)).texts["mutation-scores"].split())


def test_both_mutation_scores_are_shown_with_date_and_command():
    r = make_results()
    r["checking_code_mutation"] = dict(CHECKING)
    text = _scores_text(r)
    caught = sum(bool(m["caught"]) for m in r["mutations"])
    assert f"Physics mutants: {caught}/{len(r['mutations'])} caught in this run (2026-01-02, " \
           "crossval run)" in text
    assert ("Checking code: 187/200 mutants killed (93.5 %, target 90 %; 13 survivors, 0 "
            "unexplained) on 2026-12-16, python mutation_testing/run.py (mutmut 3.8.1)") in text
    jsonschema.validate(r, _schema())


def test_checking_score_not_recorded_is_said():
    r = make_results()
    r["checking_code_mutation"] = None
    assert "Checking code: not recorded" in _scores_text(r)
    jsonschema.validate(r, _schema())
    del r["checking_code_mutation"]  # results of an older run: the same words
    assert "Checking code: not recorded" in _scores_text(r)


# --- the first screen's words, the scenarios' captions -----------------------------
TAIL = (", each against the hand-derived Lagrangian within a bound that gives its reason (the "
        "table below: the check nearest its bound per engine and quantity).")


def test_verdict_paragraph_when_everything_passes(monkeypatch):
    r = make_results()
    r["summary"]["total"] = {"passed": 7, "failed": 0, "near": 1}
    r["summary"]["engines_run"] = ["pinocchio", "mujoco"]
    r["summary"]["engines_missing"] = {}
    r["mutations"] = []
    r["findings"] = []
    r["options"]["quick"] = False
    assert builder.verdict_paragraph(r) == "Yes: all 7 checks pass for pinocchio, mujoco" + TAIL
    r["summary"]["engines_run"] = []
    assert builder.verdict_paragraph(r) == "Yes: all 7 checks pass for no engine" + TAIL
    del r["summary"]["engines_run"]
    assert builder.verdict_paragraph(r).startswith("Yes: all 7 checks pass for no engine,")
    r["findings"] = [{"id": "a"}, {"id": "b"}]
    r["mutations"] = [{"caught": True}, {"caught": True, "skipped": ""}, {"caught": False}]
    r["table1"] = {"designs": {}}  # 11 of its 15 cells reproduced
    monkeypatch.setattr(table1_report, "table1_cells", lambda t: [
        {"verdict": "reproduced" if k < 11 else "not reproduced"} for k in range(15)])
    assert builder.verdict_paragraph(r) == (
        "Yes: all 7 checks pass for no engine" + TAIL + " The checks caught 2 of 3 planted "
        "physics bugs. The paper's Table 1: 11 of 15 cells reproduced, 4 not. 2 findings on the "
        "paper, with their evidence, below.")


def test_verdict_paragraph_names_at_most_six_failures_sorted():
    r = make_results()
    r["checks"] = [_check("trajectory", f"q{k}", "e", "x", 2.0, 1.0, "") for k in (7, 1, 3, 5, 2,
                                                                                   4, 6)]
    r["checks"].append(_check("trajectory", "q1", "e", "y", 3.0, 1.0, ""))  # same name: once
    r["checks"].append(_check("trajectory", "ok", "e", "y", 0.0, 1.0, ""))  # passes: not named
    r["summary"]["total"] = {"passed": 1, "failed": 8, "near": 0}
    text = builder.verdict_paragraph(r)
    assert text.startswith("No: 8 of 9 checks fail, in q1 (e), q2 (e), q3 (e), q4 (e), q5 (e), "
                           "q6 (e), ..." + TAIL)
    r["checks"] = r["checks"][:6]
    assert builder.verdict_paragraph(r).startswith(
        "No: 8 of 9 checks fail, in q1 (e), q2 (e), q3 (e), q4 (e), q5 (e), q7 (e)" + TAIL)


def test_scenario_parts_and_captions(calls):
    r = make_results()
    out = r["scenarios"]["free_slow"]
    out["setup"] = {"description": "Rolls <slowly>.", "paper_ref": "Sect. 4.1",
                    "q0": [0.0] * 9, "qd0": [0.0] * 9, "tau": [0.0] * 4, "b_motor": 0.0,
                    "b_roll": 0.0, "weight": 19.62}
    r["checks"] = [_check("trajectory", "contact_path", "pinocchio", "free_slow, 0-0.5 s", 1.0,
                          2.0, "", details={"horizon": 0.5})]
    jobs = scenarios_report.scenario_figures(r, "free_slow", out, r["engines"])
    s = scenarios_report.scenario(r, "free_slow", out, draw.render(jobs))
    w = ("compared over 0-1 s except pinocchio to 0.5 s (after lift-off or once the contact is "
         "unsafe; shaded)")
    assert (s["description"], s["paper_ref"], s["window"]) == ("Rolls <slowly>.", "Sect. 4.1", w)
    assert s["setup"] == scenarios_report.setup_text(out["setup"])
    # the window ends at 0.5 s, the lift-off at 0.5 s: axes drawn to 0.5 / (1 - 0.2) = 0.625 s
    cut = (" Time axes drawn to 0.625 s of 0-1 s: the last compared instant or lift-off, then "
           "20% of the axis (the rest of the horizon, after lift-off, is in results.json and the "
           "animation).")
    assert s["cut"] == cut
    assert s["captions"] == {
        "path": "Path of the contact point (lagrangian, pinocchio); each engine's against the "
                "Lagrangian's, faded after the first compared window ends, the axes zoomed to "
                "the part the time axes show.",
        "states": f"The nine coordinates against time, one panel each, every model overlaid; "
                  f"{w}.{cut}",
        "energy": "Energy change E - E0 and the motors' work W; below, the balance error "
                  f"|E - E0 - W| that the energy_drift check bounds; {w}.{cut}",
        "error": f"Distance of each engine's contact point from the Lagrangian's (the "
                 f"contact_path check); {w}.{cut}",
        "contact": "Ground normal force, on the Lagrangian's scale (a contact engine's bounce "
                   "beyond it is marked at the edge with its value; the reference lifts off "
                   "where it reaches 0) and the contact engines' slip speed (the slip check); "
                   f"{w}.{cut}"}
    assert s["setup_table"]["coords"][:4] == ["phi (rad)", "theta (rad)", "psi (rad)", "x (m)"]
    assert s["setup_table"]["damping"] == [("b_motor", "0", "N m s/rad"), ("b_roll", "0", "N s/m")]
    window = {"t_end": 1.0, "horizon": {"lagrangian": None, "pinocchio": 0.5}}
    assert calls[-2] == ("contact_figure", (out["series"], r["engines"], window, 19.62))
    assert all(c[1][2] == window for c in calls[-5:])
    html = builder.build_html({**r, "scenarios": {"free_slow": out}})
    assert "Rolls &lt;slowly&gt;. (Sect. 4.1)" in html and f"Window: {w}." in html
    assert html.count("<figcaption>") == 5 + 1  # five figures and the heat map


def test_scenario_of():
    names = ["free_slow", "double_half"]
    assert scenarios_report.scenario_of("free_slow, 0-1 s", names) == "free_slow"
    assert scenarios_report.scenario_of("free_slow", names) == "free_slow"
    assert scenarios_report.scenario_of("free_slowest, 0-1 s", names) is None
    assert scenarios_report.scenario_of("paper, 20 configurations", names) is None


def test_scenario_of_takes_the_text_before_the_first_comma():
    assert scenarios_report.scenario_of("free_slow, 0-1 s, until lift-off", ["free_slow"]) == "free_slow"


def test_setup_and_window_texts_join_several_items():
    setup = {"q0": [0.0] * 9, "qd0": [0, 0, 0, 0.5, -0.25, 0, 0, 0, 0],
             "tau": [0.1, 0.0, 0.0, -0.2], "b_motor": 0.0, "b_roll": 0.0}
    text = scenarios_report.setup_text(setup)
    assert "initial rates: dx/dt = 0.5, dy/dt = -0.25 (rad/s, m/s)" in text
    assert "constant torques tau1 = 0.1 N m, tau4 = -0.2 N m;" in text
    w = {"t_end": 2.0, "horizon": {"a": 0.5, "b": None, "c": 1.25}}
    assert scenarios_report.window_text(w) == ("compared over 0-2 s except a to 0.5 s, c to 1.25 s "
                                       "(after lift-off or once the contact is unsafe; shaded)")


def test_windows_take_the_earliest_end_over_all_checks_of_the_scenario():
    r = make_results()
    r["checks"] = [
        _check("contact", "slip", "pinocchio", "double_half, 0-0.1 s", 1.0, 2.0, "",
               details={"horizon": 0.1}),  # another scenario first: skipped, not the end
        _check("contact", "slip", "pinocchio", "free_slow, 0-0.4 s", 1.0, 2.0, "",
               details={"horizon": 0.4}),
        _check("trajectory", "contact_path", "pinocchio", "free_slow, 0-0.42 s", 1.0, 2.0, "",
               details={"horizon": 0.42}),  # later, longer: the earlier end stays
    ]
    w = scenarios_report.windows(r, "free_slow", r["scenarios"]["free_slow"]["series"])
    assert w["horizon"] == {"lagrangian": None, "pinocchio": 0.4}


def test_agreement_keeps_the_first_of_equal_margins_and_marks_lower_bounds():
    r = make_results()
    r["checks"] = [
        _check("trajectory", "contact_path", "pinocchio", "first", 1.0, 2.0, ""),
        _check("trajectory", "contact_path", "pinocchio", "second", 2.0, 4.0, ""),
        _check("matrices", "mass_matrix", "pinocchio", "above", 4.0, 1.0, "",
               expect_above=True),
    ]
    cells = {row["quantity"]: row["cells"][0] for row in builder.agreement(r)["rows"]}
    assert cells["contact_path"]["where"] == "first"
    assert cells["mass_matrix"]["bound"] == "> 1" and cells["mass_matrix"]["ratio"] == "0.25"


def test_animation_of_an_older_result_without_a_source():
    r = make_results()
    a = {k: v for k, v in ANIMATION.items() if k != "source"}
    r["scenarios"]["double_half"]["animation"] = a
    sc = builder.animation(r)["scenarios"]["double_half"]
    assert sc["source"] == "" and list(sc["models"]) == ["reference"]


def test_area_rows_say_what_table1_counts():
    r = make_results()
    r["summary"]["areas"]["table1"] = {"passed": 2, "failed": 0, "near": 0}
    assert builder.area_rows(r)[-1] == {"area": "table1", "passed": 2, "failed": 0, "near": 0,
                                        "meaning": "the engines' cross-check of the Table 1 "
                                                   "geometry", "href": ""}


def test_evidence_links_order_and_missing_fields():
    f = {"id": "eq", "title": "t", "evidence": "double_half shows it",
         "figures": {"paper_literal_min_rel": 1}}
    assert builder.evidence_links(f, _with_scenarios("double_half")) == [
        ("mass matrices", "#matrices"), ("scenario double_half", "#scenario-double_half")]
    assert builder.evidence_links({}, _with_scenarios("double_half")) == []
    assert builder.evidence_links({"id": "known_answers", "evidence": "x"},
                                  _with_scenarios("double_half")) == [
        ("known answers", "#known-answers")]


def test_verdict_paragraph_names_every_missing_engine():
    r = make_results()
    r["summary"]["engines_missing"] = {"drake": "x", "twin": "y"}
    assert "Not run, and not counted as passing: drake, twin." in builder.verdict_paragraph(r)


@pytest.mark.parametrize(("label", "plain"), [
    (r"$\mathdefault{10^{-5}}$", "10⁻⁵"), (r"$\mathdefault{10^{0}}$", "10⁰"),
    (r"$\mathdefault{10^{12}}$", "10¹²"), (r"$\mathdefault{10^{-14}}$", "10⁻¹⁴"),
    (r"$\mathdefault{2\times10^{-3}}$", "2×10⁻³"), (r"$\mathdefault{-10^{3}}$", "\u221210³"),
    (r"$\mathdefault{0}$", "0"), (r"$\mathdefault{-0.5}$", "\u22120.5"), ("", ""),
    ("1e-5", "1e-5"),
    # not a form it knows: left to mathtext, as it is
    (r"$\mathdefault{10^{-5.30}}$", r"$\mathdefault{10^{-5.30}}$"), (r"$\alpha$", r"$\alpha$")])
def test_plain_tick_label(label, plain):
    assert draw.plain_tick_label(label) == plain


def test_plain_log_formatter_labels_the_ticks_matplotlib_labels():
    """Same ticks labelled, same numbers, as matplotlib's log formatters (major and minor, as a
    log scale sets them), in plain text."""
    from matplotlib.ticker import LogFormatterSciNotation

    plain = draw._plain_log_formatter()
    assert [plain(10)(x) for x in (1e-14, 1e-5, 1.0, 100.0)] == ["10⁻¹⁴", "10⁻⁵", "10⁰", "10²"]
    assert plain(10, labelOnlyBase=False)(2e-3) == "2×10⁻³"
    assert plain(10, labelOnlyBase=True)(2e-3) == ""
    for kw in ({}, {"labelOnlyBase": True}, {"labelOnlyBase": False}):
        for x in (1e-9, 3e-7, 1e-3, 0.5, 1.0, 20.0, 1e4):
            assert plain(10, **kw)(x) == draw.plain_tick_label(
                LogFormatterSciNotation(10, **kw)(x)), (kw, x)
            assert "$" not in plain(10, **kw)(x)
