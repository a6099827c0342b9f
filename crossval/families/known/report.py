"""The known answers family's report part: the section of every model against closed-form
physics (per case and model the measured values, the relative error to the formula with its
check's bound and verdict, and the energy-work balance per engine), its sentence of the
verdict, the meaning of its area, and the link of its finding.

``results["known_answers"]``: ``cases`` {case: {"models": {model: {"measured", "expected",
"formula", ...}}, "not_applicable": {model: why}, "expected", "formula", "wall_time_s"}},
``not_run`` {case: why}, ``energy_work`` {engine: {"scenarios": [...], "where"}}. Every bound
and verdict shown is the case's ``known_answer`` check's (``results["checks"]``).
"""

from __future__ import annotations

from crossval.families.base import ReportPart, ReportSummary
from crossval.families.common.format import SEVERITY_ORDER, check_cell, fmt, ratio

#: Units of the known-answer quantities (crossval.known.cases; lengths in metres, the paper's
#: preset normalized to R = 1 m); "" for relative errors and drifts.
KNOWN_UNITS = {"speed": "m/s", "y": "m", "omega_y": "rad/s", "y_max": "m", "omega": "rad/s",
               "omega_per_amplitude": "rad/s", "acceleration": "m/s^2", "t_roll": "s",
               "v_roll": "m/s"}

#: The energy-work balance's row in the known-answers table (the energy_drift checks of the
#: scenarios with motor torques, ``results["known_answers"]["energy_work"]``).
ENERGY_WORK_FORMULA = "E(t) - E(0) = sum_i tau_i (a_i(t) - a_i(0))"
#: The reason of a cell whose check is not in the results.
MISSING = "no known_answer check in the results"


def known_values(values: dict, units: bool = True) -> list[str]:
    """"name = value unit" for each of a case's values (a list, e.g. one per amplitude, in
    brackets); "name value" without ``units`` (the table's model columns, kept narrow: the
    formula's column gives the units), lists left out (the rocking frequency at each amplitude
    agrees to ~1e-6, invisible at four digits; results.json has them)."""
    out = []
    for k, v in values.items():
        if isinstance(v, (list, tuple)) and not units:
            continue
        text = ("[" + ", ".join(fmt(x) for x in v) + "]" if isinstance(v, (list, tuple))
                else fmt(v))
        unit = KNOWN_UNITS.get(k, "") if units else ""
        out.append((f"{k} = {text}" if units else f"{k} {text}") + (f" {unit}" if unit else ""))
    return out


def row_verdict(cells: list[dict | None], models: list[str]) -> tuple[str, str]:
    """(severity, verdict text) of a table row: the worst of its models' cells."""
    checked = [(m, c) for m, c in zip(models, cells) if c is not None and "severity" in c]
    if not checked:
        return "near", "no model ran"
    failed = [m for m, c in checked if c["verdict"] != "pass"]
    severity = max((c["severity"] for _, c in checked), key=SEVERITY_ORDER.__getitem__)
    if failed:
        return "fail" if severity == "fail" else "near", "FAIL: " + ", ".join(failed)
    return severity, f"pass ({len(checked)} of {len(checked)})"


def known_answers(results: dict) -> dict | None:
    """The known-answers section: per case (rows) and model (columns) the measured values, the
    relative error to the formula and its bound and verdict, both from the case's
    ``known_answer`` check (results["checks"]; bounds are never recomputed here); the cases
    not run with their reasons; the energy-work balance per engine from its ``energy_drift``
    checks. None for results without known answers."""
    known = results.get("known_answers")
    if not known:
        return None
    cases, not_run = known.get("cases", {}), known.get("not_run", {})
    energy = known.get("energy_work", {})
    seen = {m for out in cases.values() for m in [*out["models"], *out.get("not_applicable", {})]}
    models = [e for e in results["engines"] if e in seen or e in energy]
    models += sorted((seen | set(energy)) - set(models))
    checks = {(c["engine"], c["where"].split(":", 1)[0]): c for c in results["checks"]
              if c["area"] == "known" and c["quantity"] == "known_answer"}
    rows = []
    for case, out in cases.items():
        cells: list[dict | None] = []
        for m in models:
            r = out["models"].get(m)
            if r is not None:
                cells.append({"kind": "checked", "measured": known_values(r["measured"], units=False),
                              **check_cell(checks.get((m, case)), MISSING)})
            elif m in out.get("not_applicable", {}):
                cells.append({"kind": "not_applicable", "why": out["not_applicable"][m]})
            else:
                cells.append(None)
        expected = out.get("expected") or next(iter(out["models"].values()), {}).get("expected", {})
        formula = out.get("formula") or next(iter(out["models"].values()), {}).get("formula", "")
        severity, verdict = row_verdict(cells, models)
        drifts = {k for r in out["models"].values() for k in r["measured"]}
        expected = {(f"{k}_drift" if f"{k}_drift" in drifts else k): v  # routh: E, J, Q drift 0
                    for k, v in expected.items()}
        rows.append({"case": case, "formula": formula, "expected": known_values(expected),
                     "wall_time": fmt(out.get("wall_time_s")), "cells": cells,
                     "severity": severity, "verdict": verdict})
    ew_cells: list[dict | None] = []
    for m in models:
        ew = energy.get(m)
        if ew is None:
            ew_cells.append(None)
            continue
        drift = [c for c in results["checks"] if c["quantity"] == "energy_drift"
                 and c["engine"] == m and c["where"].split(",")[0].split(" ")[0]
                 in ew["scenarios"]]
        worst = max(drift, key=ratio) if drift else None
        cell = check_cell(worst, MISSING)
        if any(not c["passed"] for c in drift):
            cell["verdict"] = "FAIL"
        where = worst["where"] if worst else ew.get("where", "-")
        ew_cells.append({"kind": "checked",
                         "measured": [f"{len(drift)} checks; nearest its bound: {where}"], **cell})
    ew_severity, ew_verdict = row_verdict(ew_cells, models) if energy else ("near", "not run")
    n = [c for r in rows for c in r["cells"] if c and "severity" in c]
    return {
        "models": models, "rows": rows,
        "not_run": [{"case": c, "reason": why} for c, why in not_run.items()],
        "energy_work": {"formula": ENERGY_WORK_FORMULA, "cells": ew_cells,
                        "severity": ew_severity, "verdict": ew_verdict,
                        "scenarios": sorted({s for v in energy.values() for s in v["scenarios"]})},
        "counts": {"passed": sum(c["verdict"] == "pass" for c in n),
                   "failed": sum(c["verdict"] != "pass" for c in n),
                   "cases": len(rows), "not_run": len(not_run)},
    }


def verdict(results: dict) -> str:
    """The known answers' sentence of the verdict: how many of their checks are within their
    bounds, those failing, the cases not run ("" for results without known answers)."""
    known = results.get("known_answers")
    if not known:
        return ""
    ka = [c for c in results["checks"] if c["area"] == "known"]
    text = (f"Known answers (closed forms, no model as the reference): "
            f"{sum(c['passed'] for c in ka)} of {len(ka)} within their bounds")
    failing = sorted({c["where"].split(":", 1)[0] + f" ({c['engine']})" for c in ka
                      if not c["passed"]})
    if failing:
        text += "; failing: " + ", ".join(failing)
    if known.get("not_run"):
        text += "; not run, and not counted as passing: " + ", ".join(known["not_run"])
    return text + "."


class KnownReport(ReportPart):
    anchor = "known-answers"
    title = "Known answers: every model against closed-form physics"
    template = "known.html.j2"

    def section(self, results: dict, svgs: dict | None = None) -> dict | None:
        return known_answers(results)

    def summary(self, results: dict) -> ReportSummary:
        return ReportSummary(
            verdict=verdict(results),
            areas={"known": "every model against closed-form answers (the locked robot "
                            "rolling, rocking, on a slope, as a Routh sphere, sliding)"},
            area_links={"known": f"#{self.anchor}"} if results.get("known_answers") else {},
            quick="three known-answer cases")

    def links(self, finding: dict, results: dict) -> list[tuple[str, str]]:
        return [("known answers", f"#{self.anchor}")] if finding.get("id") == "known_answers" else []


PART = KnownReport()
