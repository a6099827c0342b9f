"""The known answers family's report part: the section of every model against closed-form
physics (per case and model the measured values, the relative error to the formula with its
check's bound and verdict, and the energy-work balance per engine), its sentence of the
verdict, the meaning of its area, and the link of its finding.

``results["known_answers"]``: ``cases`` {case: {"models": {model: {"measured", "expected",
"formula", ...}}, "not_applicable": {model: why}, "expected", "formula", "wall_time_s"}},
``not_run`` {case: why}, ``energy_work`` {engine: {"scenarios": [...], "where"}},
``settings_study`` {model: :func:`crossval.families.known.settings_study.study_model`}. Every
bound, grade and verdict shown is the case's ``known_answer`` check's (``results["checks"]``).
A model that misses a closed form by more than :data:`MISS_FRACTION` is named in words, with
each of its measured values against the formula's (:func:`misses`); the settings study is a
table with one row per setting and its sentence (:func:`settings_study`).
"""

from __future__ import annotations

from crossval.checks.grades import grade_value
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
#: A relative error to a closed form above this is said in words (:func:`misses`).
MISS_FRACTION = 0.01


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


def _deviations(measured: dict, expected: dict) -> list[str]:
    """"name measured against expected unit (+x %)" for each value both give (nonzero
    expected, numbers only)."""
    out = []
    for k, e in expected.items():
        v = measured.get(k)
        if not isinstance(v, (int, float)) or not isinstance(e, (int, float)) or not e:
            continue
        unit = KNOWN_UNITS.get(k, "")
        d = (v - e) / e
        out.append(f"{k} {fmt(float(v))} against {fmt(float(e))}{' ' + unit if unit else ''} "
                   + (f"({d:+.2%})" if not abs(d) < 1e-4 else f"({d:+.1e})"))
    return out


def misses(results: dict) -> list[dict]:
    """Each (case, model) whose relative error to the closed form exceeds :data:`MISS_FRACTION`,
    worst first: {"case", "model", "error", "text"}, the text naming the error and every
    measured value against the formula's."""
    cases = (results.get("known_answers") or {}).get("cases") or {}
    found = []
    for case, out in cases.items():
        for m, r in out["models"].items():
            err = r["error"]
            if not err <= MISS_FRACTION:
                devs = _deviations(r["measured"], r["expected"])
                found.append({"case": case, "model": m, "error": err, "text": (
                    f"{m} misses the {case} closed form ({r['formula']}) by {err:.1%}"
                    + (": " + ", ".join(devs) if devs else "") + ".")})
    study = (results.get("known_answers") or {}).get("settings_study") or {}
    for f in found:
        f["study"] = f"#known-settings-{f['model']}" if (
            study.get(f["model"], {}).get("case") == f["case"]) else ""
    return sorted(found, key=lambda x: -x["error"] if x["error"] == x["error"] else -1e300)


def _study_row(r: dict) -> dict:
    return {"cone": r["cone"], "impratio": fmt(r["impratio"]),
            "timeconst": f"{fmt(r['timeconst'])} s ({r['timeconst_dt']} dt)",
            "measured": known_values(r["measured"]), "error": fmt(r["error"]),
            "percent": f"{r['error']:.3%}", "penetration": fmt(r["penetration"]),
            "grade": grade_value(r["error"]),
            "own": r["own"], "severity": "pass" if r["error"] <= MISS_FRACTION else "near"}


def _study_text(st: dict) -> str:
    """The study's sentence: the own settings' error, the time constant's trend at the own cone
    and impratio, the grid's best setting, and 1 dt against 2 dt; every figure from ``st``."""
    own, rows = st["own"], st["rows"]
    dt = st["dt"]
    k_own = own["solref"][0] / dt
    text = [f"At its own settings ({own['cone']} cone, impratio {fmt(own['impratio'])}, solref "
            f"time constant {fmt(own['solref'][0])} s = {k_own:.3g} dt) {st['model']} misses the "
            f"{st['case']} closed form by {own['error']:.1%}, its worst case in this run."]
    line = [r for r in rows if r["cone"] == own["cone"] and r["impratio"] == own["impratio"]]
    if line:
        text.append("With that cone and impratio the error is " + ", ".join(
            f"{r['error']:.2%} at {r['timeconst_dt']} dt" for r in line) + ".")
    best = min(rows, key=lambda r: r["error"])
    text.append(f"The grid's best setting ({best['cone']} cone, impratio {fmt(best['impratio'])}, "
                f"{best['timeconst_dt']} dt) misses it by {best['error']:.3%}, the shell sinking "
                f"up to {fmt(best['penetration'])} m (own settings: {fmt(own['penetration'])} m).")
    one = {(r["cone"], r["impratio"]): r["error"] for r in rows if r["timeconst_dt"] == 1}
    two = {(r["cone"], r["impratio"]): r["error"] for r in rows if r["timeconst_dt"] == 2}
    if one and one == two:
        text.append("1 dt measures exactly as 2 dt at every cone and impratio: a time constant "
                    "below 2 dt is raised to 2 dt (MuJoCo's refsafe rule, max(solref[0], 2 dt)).")
    return " ".join(text)


def settings_study(results: dict) -> list[dict]:
    """Per studied model (results["known_answers"]["settings_study"]): its case, formula, time
    step, sentence and table rows (one per setting, in grid order)."""
    study = (results.get("known_answers") or {}).get("settings_study") or {}
    return [{"model": m, "case": st["case"], "formula": st["formula"], "dt": fmt(st["dt"]),
             "expected": known_values(st["expected"]), "text": _study_text(st),
             "wall_time": fmt(st["wall_time_s"]),
             "rows": [_study_row(r) for r in st["rows"]]} for m, st in study.items()]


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
        data = known_answers(results)
        if data is not None:
            data.update(misses=misses(results), miss_fraction=f"{MISS_FRACTION:.0%}",
                        settings_study=settings_study(results))
        return data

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
