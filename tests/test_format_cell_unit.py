"""A section table's cell from its check (crossval/families/common/format.py ``check_cell``),
against the cell written out by hand from the check's fields and the docstring's rules: four
significant digits, scientific notation below 1e-3, "<= bound" ("> bound" for a check that must
stay above it), value / bound to two digits (bound / value above), "pass" or "FAIL"."""

from __future__ import annotations

import math

from crossval.families.common.format import check_cell, check_rows, relative_text


def _check(**kw) -> dict:
    c = {"area": "scenarios", "quantity": "q_err", "engine": "mujoco", "where": "tumble",
         "value": 0.0123, "bound": 0.05, "expect_above": False, "passed": True,
         "severity": "pass", "reason": "integrator order at dt = 1 ms"}
    c.update(kw)
    return c


def test_a_missing_check_is_no_check_never_passed():
    want = {"value": "-", "bound": "-", "ratio": "-", "severity": "near", "verdict": "NO CHECK",
            "reason": "no check in the results", "grade": "-", "grade_reason": ""}
    assert check_cell(None) == want
    assert check_cell(None, "not run: --quick") == {**want, "reason": "not run: --quick"}


def test_a_passing_check_below_its_bound():
    assert check_cell(_check()) == {
        "value": "0.0123", "bound": "<= 0.05", "ratio": "0.25", "severity": "pass",
        "verdict": "pass", "reason": "integrator order at dt = 1 ms", "grade": "-",
        "grade_reason": ""}


def test_a_failing_check_with_its_grade():
    c = _check(value=0.00042, bound=0.0001, passed=False, severity="fail", grade="n/a",
               grade_reason="no tier for a contact engine")
    assert check_cell(c, "unused") == {
        "value": "4.20e-04", "bound": "<= 1.00e-04", "ratio": "4.2", "severity": "fail",
        "verdict": "FAIL", "reason": "integrator order at dt = 1 ms", "grade": "n/a",
        "grade_reason": "no tier for a contact engine"}


def test_a_check_that_must_stay_above_its_bound():
    c = _check(value=8.0, bound=2.0, expect_above=True, severity="near", grade="tight")
    got = check_cell(c)
    assert (got["bound"], got["ratio"], got["verdict"], got["grade"], got["severity"]) == \
        ("> 2", "0.25", "pass", "tight", "near")


def test_a_non_finite_value_is_an_infinite_ratio():
    got = check_cell(_check(value=math.nan, passed=False, severity="fail"))
    assert (got["value"], got["ratio"], got["verdict"]) == ("nan", "inf", "FAIL")


def test_relative_text_is_value_and_grade():
    rel = {"value": 0.00042, "grade": "tight_contact", "of": "the path's length"}
    assert relative_text({"relative": rel}) == "4.20e-04 (tight_contact)"
    assert relative_text({"relative": {**rel, "value": 0.5, "grade": "qualitative"}}) == \
        "0.5 (qualitative)"
    assert relative_text({}) == "" and relative_text({"relative": None}) == ""


def test_check_rows_carry_the_grade_reason_and_what_the_relative_criterion_is_of():
    rel = {"value": 0.002, "grade": "contact", "of": "the path's length"}
    rows = check_rows({"checks": [
        _check(grade="n/a", grade_reason="a count"),
        _check(quantity="contact_path", relative=rel),
        _check(quantity="slip", relative=None)]})
    assert [(r["quantity"], r["grade"], r["grade_reason"], r["relative"], r["relative_of"])
            for r in rows] == [
        ("q_err", "n/a", "a count", "", ""),
        ("contact_path", "-", "", "0.002 (contact)", "the path's length"),
        ("slip", "-", "", "", "")]
