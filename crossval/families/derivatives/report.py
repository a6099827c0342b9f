"""The derivatives family's report part: the section "Derivatives" (each model's error per
derivative block against its check's bound and grade, the rocking frequencies of each model's
linearization against the closed forms, the contact engines' transition Jacobians and the LQR
comparison when the run has them), its sentence of the verdict and its area's meaning.

``results["derivatives"]`` (:mod:`crossval.families.derivatives.run`): ``states`` [{"name",
"tau"}], ``torque_seed``, ``models`` {model: {"against", "row", "errors": {block: {"value",
"where", "values"}}, "n_states"}}, ``rocking`` {model: {"cases": {case: {"omega", "expected",
"formula", "error", "problem"}}, "not_run"}}, ``not_run`` {model: why}; optionally
``transition`` and ``lqr`` (:mod:`crossval.families.derivatives.parts`). Every bound, grade
and verdict shown is a check's of area ``derivatives`` (``results["checks"]``); nothing here
recomputes one.
"""

from __future__ import annotations

from crossval.families.base import ReportPart, ReportSummary
from crossval.families.common.format import check_cell, fmt
from crossval.families.derivatives import measure, parts
from crossval.families.derivatives.run import where_text

#: The reason of a cell whose check is not in the results.
MISSING = "no derivatives check in the results"


def _checks(results: dict) -> dict:
    """{(engine, quantity, where): check} of the derivatives area."""
    return {(c["engine"], c["quantity"], c["where"]): c for c in results["checks"]
            if c["area"] == "derivatives"}


def _models(results: dict, names) -> list[str]:
    """``names`` in the results' engine order (the reference first), then any others."""
    names = list(names)
    return [e for e in results["engines"] if e in names] + [n for n in names
                                                            if n not in results["engines"]]


def error_table(results: dict) -> dict:
    """Rows: the derivative blocks; columns: the models; each cell its check's value, bound,
    grade and verdict, and the state it is worst at."""
    der = results["derivatives"]
    checks = _checks(results)
    models = _models(results, der["models"])
    rows = []
    for block, label in measure.BLOCKS.items():
        cells = []
        for m in models:
            out = der["models"][m]
            c = checks.get((m, out["row"], where_text(block, out["n_states"])))
            cells.append({**check_cell(c, MISSING), "worst": out["errors"][block]["where"]})
        rows.append({"block": label, "cells": cells})
    heads = [{"model": m, "against": der["models"][m]["against"],
              "row": der["models"][m]["row"]} for m in models]
    return {"models": heads, "rows": rows}


def rocking_table(results: dict) -> list[dict]:
    """One row per (linearization, rocking case): its frequency, the closed form's, the relative
    error with its check's bound, grade and verdict (a linearization: a model's derivatives, or
    a contact engine's locked transition map)."""
    checks = {(c["engine"], c["quantity"], c["where"].split(":", 1)[0].split(" ")[-1]): c
              for c in results["checks"] if c["area"] == "derivatives"}
    rows = []
    rock = results["derivatives"].get("rocking", {})
    order = {e: k for k, e in enumerate(results["engines"])}
    for label in sorted(rock, key=lambda x: (order.get(rock[x]["engine"], len(order)), x)):
        entry = rock[label]
        for case, r in entry["cases"].items():
            c = checks.get((entry["engine"], entry["quantity"], case))
            rows.append({"model": label, "case": case, "omega": fmt(r["omega"]),
                         "expected": fmt(r["expected"]), "formula": r["formula"],
                         "problem": r["problem"], "not_run": "", **check_cell(c, MISSING)})
        for case, why in entry.get("not_run", {}).items():
            rows.append({"model": label, "case": case, "not_run": why})
    return rows


def section(results: dict) -> dict | None:
    """The section's data (None for results without derivatives)."""
    der = results.get("derivatives")
    if not der:
        return None
    ours = [c for c in results["checks"] if c["area"] == "derivatives"]
    states = der["states"]
    return {
        "n_states": len(states), "state_names": ", ".join(s["name"] for s in states),
        "torque_seed": der["torque_seed"], "errors": error_table(results),
        "rocking": rocking_table(results),
        "transition": parts.transition_section(results),
        "lqr": parts.lqr_section(results),
        "not_run": [{"model": m, "reason": why} for m, why in der.get("not_run", {}).items()],
        "counts": {"passed": sum(c["passed"] for c in ours),
                   "failed": sum(not c["passed"] for c in ours)},
    }


def verdict(results: dict) -> str:
    """The family's sentence of the verdict ("" without derivatives)."""
    if not results.get("derivatives"):
        return ""
    ours = [c for c in results["checks"] if c["area"] == "derivatives"]
    text = (f"Derivatives (each model's against the exact ones and complex steps, the "
            f"linearizations' rocking frequencies against the closed forms, the contact "
            f"engines' transition Jacobians, the LQR designed on each model): "
            f"{sum(c['passed'] for c in ours)} of {len(ours)} within their bounds")
    failing = sorted({f"{c['quantity']} ({c['engine']})" for c in ours if not c["passed"]})
    if failing:
        text += "; failing: " + ", ".join(failing)
    return text + "."


class DerivativesReport(ReportPart):
    anchor = "derivatives"
    title = "Derivatives"
    template = "derivatives.html.j2"

    def section(self, results: dict, svgs: dict | None = None) -> dict | None:
        return section(results)

    def summary(self, results: dict) -> ReportSummary:
        der = results.get("derivatives")
        return ReportSummary(
            verdict=verdict(results),
            areas={"derivatives": "each model's derivatives of the rolling dynamics (dqdd/dq, "
                                  "dqdd/dqd, dqdd/dtau, dM/dq, dh/dq, dh/dqd) against the "
                                  "exact ones, the exact ones against complex steps, the "
                                  "rocking frequencies of each model's linearization, the "
                                  "contact engines' transition Jacobians and the LQR "
                                  "designed on each model, run on the plants"},
            area_links={"derivatives": f"#{self.anchor}"} if der else {},
            quick=(f"derivatives at {len(der['states'])} reference configurations, the "
                   "transition Jacobians of one rolling state, no LQR study"
                   if der and results["options"].get("quick") else ""))

    def links(self, finding: dict, results: dict) -> list[tuple[str, str]]:
        return ([("derivatives", f"#{self.anchor}")]
                if finding.get("id") == "derivatives" and results.get("derivatives") else [])


PART = DerivativesReport()
