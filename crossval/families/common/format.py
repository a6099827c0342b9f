"""How the report writes numbers and checks: the formatting its tables share, whichever family's
section or summary they are in.

A check is the results' dict of one (``results["checks"]``: ``area``, ``quantity``,
``engine``, ``where``, ``value``, ``bound``, ``expect_above``, ``passed``, ``severity``,
``reason``). Nothing here recomputes a bound or a verdict: each cell shows the check's own.

>>> fmt(0.000123), fmt(12345.0), fmt(0.5), fmt(None), fmt(3)
('1.23e-04', '1.23e+04', '0.5', '-', '3')
"""

from __future__ import annotations

import math

#: Severities from the best to the worst (the worst of a row's cells is its severity).
SEVERITY_ORDER = {"pass": 0, "near": 1, "fail": 2}


def fmt(v) -> str:
    """A number as the report writes it: four significant digits, scientific notation below
    1e-3 and from 1e4, "0" for zero, "-" for None; anything else as ``str``."""
    if v is None:
        return "-"
    if isinstance(v, float):
        if v == 0:
            return "0"
        if abs(v) >= 1e4 or abs(v) < 1e-3:
            return f"{v:.2e}"
        return f"{v:.4g}"
    return str(v)


def bound_text(c: dict) -> str:
    """A check's bound as the tables write it: "<= bound", or "> bound" for a check that must
    stay above it."""
    return ("> " if c["expect_above"] else "<= ") + fmt(c["bound"])


def ratio(c: dict) -> float:
    """How close a check came to its bound: value / bound (bound / value for a check that must
    stay above it); inf for a non-finite value or a zero bound with a non-zero value."""
    v, b = c["value"], c["bound"]
    if v is None or not isinstance(v, (int, float)) or not math.isfinite(v):
        return math.inf
    if c["expect_above"]:
        return math.inf if v <= 0 else b / v
    if b:
        return v / b
    return 0.0 if v == 0 else math.inf


def grade_text(c: dict) -> str:
    """A check's grade as the tables write it (its ``grade`` field: the tightest oracle tier its
    value meets, "none", or "n/a"); "-" for a check without one."""
    return c.get("grade") or "-"


def relative_text(c: dict) -> str:
    """A check's engine-independent criterion, "value (grade)", "" for a check without one."""
    rel = c.get("relative")
    return "" if not rel else f"{fmt(rel['value'])} ({rel['grade']})"


def check_rows(results: dict) -> list[dict]:
    """Every check of the results as a table row (value, bound, value/bound formatted, the
    grade, with why for "n/a", and the relative criterion), the failures first, then those near
    their bound, then the passes (each group in the results' order)."""
    rows = []
    for c in results["checks"]:
        margin = (c["value"] / c["bound"]) if c["bound"] else None
        rows.append({
            "area": c["area"], "quantity": c["quantity"], "engine": c["engine"], "where": c["where"],
            "value": fmt(c["value"]), "bound": bound_text(c),
            "margin": "-" if margin is None else f"{margin:.2g}", "severity": c["severity"],
            "reason": c["reason"], "grade": grade_text(c),
            "grade_reason": c.get("grade_reason", ""), "relative": relative_text(c),
            "relative_of": (c.get("relative") or {}).get("of", ""),
        })
    order = {"fail": 0, "near": 1, "pass": 2}
    return sorted(rows, key=lambda r: order[r["severity"]])


def check_cell(c: dict | None, missing: str = "no check in the results") -> dict:
    """A model's cell in a section's table, from its check: value, bound, value/bound, severity,
    verdict ("pass" or "FAIL"), the bound's reason and the grade (with why for "n/a"). None (no check found) is a cell that
    says NO CHECK, never shown as passed, with ``missing`` as its reason."""
    if c is None:
        return {"value": "-", "bound": "-", "ratio": "-", "severity": "near",
                "verdict": "NO CHECK", "reason": missing, "grade": "-", "grade_reason": ""}
    return {"value": fmt(c["value"]), "bound": bound_text(c), "ratio": f"{ratio(c):.2g}",
            "severity": c["severity"], "verdict": "pass" if c["passed"] else "FAIL",
            "reason": c["reason"], "grade": grade_text(c),
            "grade_reason": c.get("grade_reason", "")}


def by_reason(not_run: dict) -> list[tuple[list[str], str]]:
    """[(names, why)] of a {name: why} mapping, names sharing a reason together, in first-seen
    order (three scenarios left out by --quick are one line, not three)."""
    out: dict[str, list[str]] = {}
    for name, why in not_run.items():
        out.setdefault(why, []).append(name)
    return [(names, why) for why, names in out.items()]
