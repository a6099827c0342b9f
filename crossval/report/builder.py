"""Builds the one-file HTML report from a results dict, and writes both files atomically.

Everything shown is computed here (rows, formatted numbers, figures); the templates only place
it. The page needs no network: figures are inline SVG, data is inline JSON, scripts are inline.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from importlib import resources
from pathlib import Path

import jinja2
from markupsafe import Markup

from crossval.foundations.interrupt import check as check_interrupt
from crossval.report import figures
from crossval.studies.table1 import cells as table1_cells
from crossval.studies.table1 import format_table as table1_format

SECTIONS = ("summary", "robot", "matrices", "scenarios", "table1", "findings", "mutations",
            "animation", "provenance")
#: The known-answers section's id (in the navigation only for results that have them).
KNOWN_SECTION = "known-answers"


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if v == 0:
            return "0"
        if abs(v) >= 1e4 or abs(v) < 1e-3:
            return f"{v:.2e}"
        return f"{v:.4g}"
    return str(v)


def _json_script(data) -> Markup:
    """JSON safe to embed in <script type="application/json"> (no "</" sequences)."""
    return Markup(json.dumps(data, separators=(",", ":")).replace("</", "<\\/"))


def _check_rows(results: dict) -> list[dict]:
    rows = []
    for c in results["checks"]:
        margin = (c["value"] / c["bound"]) if c["bound"] else None
        rows.append({
            "area": c["area"], "quantity": c["quantity"], "engine": c["engine"], "where": c["where"],
            "value": _fmt(c["value"]), "bound": ("> " if c["expect_above"] else "<= ") + _fmt(c["bound"]),
            "margin": "-" if margin is None else f"{margin:.2g}", "severity": c["severity"],
            "reason": c["reason"],
        })
    order = {"fail": 0, "near": 1, "pass": 2}
    return sorted(rows, key=lambda r: order[r["severity"]])


#: Unit and meaning of each robot parameter (crossval.foundations.params.RobotParams; the
#: parameters are SI, the paper's preset normalized to R = 1 m, M = 1 kg).
PARAM_INFO = {
    "name": ("", "preset name"),
    "R": ("m", "shell radius"),
    "M": ("kg", "static mass: shell, frame, electronics and motors"),
    "m": ("kg", "mass of one pendulum bob (there are four)"),
    "r_m": ("m", "centre of the shell to each motor, along its axis"),
    "r_p": ("m", "pendulum rod length, motor axis to bob"),
    "g": ("m/s^2", "gravitational acceleration, along -z"),
    "static_inertia": ("", "model of the static body's inertia I_s = k M R^2"),
    "bob_inertia": ("kg m^2", "each bob's own isotropic inertia (a point mass, nearly)"),
    "b_roll": ("N s/m", "rolling damping (paper Eq. 30)"),
    "b_motor": ("N m s/rad", "motor damping (paper Eq. 30)"),
    "I_s": ("kg m^2", "static body's inertia about the centre"),
}


def _robot(params: dict):
    """The results' parameters as a RobotParams (None if they are not a robot's)."""
    import dataclasses

    from crossval.errors import CrossvalError
    from crossval.foundations.params import RobotParams

    fields = {f.name for f in dataclasses.fields(RobotParams)}
    try:
        return RobotParams(**{k: v for k, v in params.items() if k in fields})
    except (CrossvalError, TypeError):
        return None


def _robot_svg(params: dict) -> Markup:
    """The drawing of the robot, from the results' parameters ("" if they are not a robot's)."""
    robot = _robot(params)
    return Markup("") if robot is None else Markup(figures.robot_figure(robot))


#: The agreement table's columns, in order (those no check measured are left out).
AGREEMENT_QUANTITIES = ("mass_matrix", "bias", "gravity", "trajectory_state", "contact_path",
                        "orientation", "slip", "penetration", "energy_drift",
                        "constraint_residual", "lift_off_time")
COORDS = ("phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4")


def _ratio(c: dict) -> float:
    """How close a check came to its bound: value / bound (bound / value for a check that must
    stay above it); inf for a non-finite value or a zero bound with a non-zero value."""
    import math

    v, b = c["value"], c["bound"]
    if v is None or not isinstance(v, (int, float)) or not math.isfinite(v):
        return math.inf
    if c["expect_above"]:
        return math.inf if v <= 0 else b / v
    if b:
        return v / b
    return 0.0 if v == 0 else math.inf


def _scenario_of(where: str, names) -> str | None:
    head = where.split(",", 1)[0]
    return head if head in names else None


def agreement(results: dict) -> dict:
    """The first screen's table: per quantity (rows) and engine (columns) the check nearest its
    bound (value, bound, value/bound, severity, where), over every scenario and
    configuration."""
    worst: dict[tuple[str, str], dict] = {}
    for c in results["checks"]:
        if c["quantity"] not in AGREEMENT_QUANTITIES or c["engine"] == "*":
            continue
        key = (c["engine"], c["quantity"])
        if key not in worst or _ratio(c) > _ratio(worst[key]):
            worst[key] = c
    quantities = [q for q in AGREEMENT_QUANTITIES if any(k[1] == q for k in worst)]
    engines = [e for e in results["engines"] if any(k[0] == e for k in worst)]
    rows = []
    for q in quantities:
        cells = []
        for e in engines:
            c = worst.get((e, q))
            cells.append(None if c is None else {
                "value": _fmt(c["value"]), "bound": ("> " if c["expect_above"] else "<= ")
                + _fmt(c["bound"]), "ratio": f"{_ratio(c):.2g}", "severity": c["severity"],
                "where": c["where"]})
        rows.append({"quantity": q, "cells": cells})
    return {"engines": engines, "rows": rows}


def lift_off_rows(results: dict) -> dict:
    """Lift-off time of every model in every scenario ("-": none within the horizon)."""
    engines = [e for e in results["engines"]
               if any(e in out["series"] for out in results["scenarios"].values())]
    rows = [{"scenario": name, "t_end": _fmt(out["t_end"]),
             "times": [_fmt(out["series"][e].get("lift_off_time")) if e in out["series"]
                       else "not run" for e in engines]}
            for name, out in results["scenarios"].items()]
    return {"engines": engines, "rows": rows}


def _table1_counts(rows: list[dict]) -> dict | None:
    """Reproduced and not-reproduced cells of Table 1's rows (None without a table)."""
    if not rows:
        return None
    verdicts = [c["verdict"] for c in rows]
    n_ok = sum(v == "reproduced" for v in verdicts)
    return {"reproduced": n_ok, "not_reproduced": len(verdicts) - n_ok, "total": len(verdicts)}


def _mutation_counts(results: dict) -> dict:
    ran = [m for m in results["mutations"] if not m.get("skipped")]
    return {"caught": sum(bool(m["caught"]) for m in ran), "planted": len(ran),
            "not_run": len(results["mutations"]) - len(ran)}


#: Units of the known-answer quantities (crossval.known.cases; lengths in metres, the paper's
#: preset normalized to R = 1 m); "" for relative errors and drifts.
KNOWN_UNITS = {"speed": "m/s", "y": "m", "omega_y": "rad/s", "y_max": "m", "omega": "rad/s",
               "omega_per_amplitude": "rad/s", "acceleration": "m/s^2", "t_roll": "s",
               "v_roll": "m/s"}

#: The energy-work balance's row in the known-answers table (crossval.studies.run
#: .energy_work_summary: the energy_drift checks of the scenarios with motor torques).
ENERGY_WORK_FORMULA = "E(t) - E(0) = sum_i tau_i (a_i(t) - a_i(0))"

_SEVERITY_ORDER = {"pass": 0, "near": 1, "fail": 2}


def _known_values(values: dict, units: bool = True) -> list[str]:
    """"name = value unit" for each of a case's values (a list, e.g. one per amplitude, in
    brackets); "name value" without ``units`` (the table's model columns, kept narrow: the
    formula's column gives the units), lists left out (the rocking frequency at each amplitude
    agrees to ~1e-6, invisible at four digits; results.json has them)."""
    out = []
    for k, v in values.items():
        if isinstance(v, (list, tuple)) and not units:
            continue
        text = ("[" + ", ".join(_fmt(x) for x in v) + "]" if isinstance(v, (list, tuple))
                else _fmt(v))
        unit = KNOWN_UNITS.get(k, "") if units else ""
        out.append((f"{k} = {text}" if units else f"{k} {text}") + (f" {unit}" if unit else ""))
    return out


def _check_cell(c: dict | None) -> dict:
    """A model's verdict in the known-answers table, from its check (None: no check found,
    never shown as passed)."""
    if c is None:
        return {"value": "-", "bound": "-", "ratio": "-", "severity": "near",
                "verdict": "NO CHECK", "reason": "no known_answer check in the results"}
    return {"value": _fmt(c["value"]), "bound": ("> " if c["expect_above"] else "<= ")
            + _fmt(c["bound"]), "ratio": f"{_ratio(c):.2g}", "severity": c["severity"],
            "verdict": "pass" if c["passed"] else "FAIL", "reason": c["reason"]}


def _row_verdict(cells: list[dict | None], models: list[str]) -> tuple[str, str]:
    """(severity, verdict text) of a table row: the worst of its models' cells."""
    checked = [(m, c) for m, c in zip(models, cells) if c is not None and "severity" in c]
    if not checked:
        return "near", "no model ran"
    failed = [m for m, c in checked if c["verdict"] != "pass"]
    severity = max((c["severity"] for _, c in checked), key=_SEVERITY_ORDER.__getitem__)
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
                cells.append({"kind": "checked", "measured": _known_values(r["measured"], units=False),
                              **_check_cell(checks.get((m, case)))})
            elif m in out.get("not_applicable", {}):
                cells.append({"kind": "not_applicable", "why": out["not_applicable"][m]})
            else:
                cells.append(None)
        expected = out.get("expected") or next(iter(out["models"].values()), {}).get("expected", {})
        formula = out.get("formula") or next(iter(out["models"].values()), {}).get("formula", "")
        severity, verdict = _row_verdict(cells, models)
        drifts = {k for r in out["models"].values() for k in r["measured"]}
        expected = {(f"{k}_drift" if f"{k}_drift" in drifts else k): v  # routh: E, J, Q drift 0
                    for k, v in expected.items()}
        rows.append({"case": case, "formula": formula, "expected": _known_values(expected),
                     "wall_time": _fmt(out.get("wall_time_s")), "cells": cells,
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
        worst = max(drift, key=_ratio) if drift else None
        cell = _check_cell(worst)
        if any(not c["passed"] for c in drift):
            cell["verdict"] = "FAIL"
        where = worst["where"] if worst else ew.get("where", "-")
        ew_cells.append({"kind": "checked",
                         "measured": [f"{len(drift)} checks; nearest its bound: {where}"], **cell})
    ew_severity, ew_verdict = _row_verdict(ew_cells, models) if energy else ("near", "not run")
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


#: The closed-loop section's id (in the navigation only for results that have it).
CLOSED_LOOP_SECTION = "closed-loop"
#: The per-model closed-loop checks that are not a sensor channel's (closed_loop_<quantity>).
_CL_OWN = ("completed", "tracking", "path")


def _closed_loop_checks(results: dict) -> dict:
    """{(model, scenario, quantity without its "closed_loop_" prefix): check} of the results'
    closed-loop checks (a check's scenario heads its ``where``: "line: ...")."""
    return {(c["engine"], c["where"].split(":", 1)[0], c["quantity"].removeprefix("closed_loop_")):
            c for c in results["checks"] if c["area"] == "closed_loop"}


def _cl_cell(check: dict | None, value=None) -> dict:
    """A cell of the closed-loop table: its check's value, bound and verdict (PASS or FAIL;
    the bound is the check's, never recomputed). No check: ``value`` (the results' own number)
    and NO CHECK, never shown as passed."""
    cell = _check_cell(check)
    cell["verdict"] = cell["verdict"].upper()
    if check is None:
        cell.update(value=_fmt(value), reason="no closed-loop check in the results")
    return cell


def _cl_row(model: str, entry: dict, got: dict, channels: list[str], reference: str) -> dict:
    """A model's row of a closed-loop scenario's table; ``got``: its checks by quantity."""
    main = got.get("tracking")
    track = entry.get("tracking") or {}
    measure = main["where"].split(": ", 1)[-1] if main else next(iter(track), "-")
    cells = [_cl_cell(main, track.get(measure)), _cl_cell(got.get("completed"))]
    is_ref = model == reference
    if not is_ref:
        diffs = entry.get("sensor_diff") or {}
        cells += [_cl_cell(got.get("path"), entry.get("path_diff"))]
        cells += [_cl_cell(got.get(ch), diffs.get(ch)) for ch in channels]
    failed = [q for q, c in got.items() if not c["passed"]]
    if failed:
        severity, verdict = "fail", "FAIL: " + ", ".join(failed)
    elif any(c["verdict"] == "NO CHECK" for c in cells):
        severity, verdict = "near", "NO CHECK"
    else:
        severity = max((c["severity"] for c in cells), key=_SEVERITY_ORDER.__getitem__)
        verdict = f"PASS ({len(got)} checks)"
    stopped = entry.get("stopped")
    return {"model": model, "reference": is_ref, "measure": measure, "tracking": cells[0],
            "others": [f"{k} {_fmt(v)}" for k, v in track.items() if k != measure],
            "completed": {**cells[1], "text": "to the end" if stopped is None
                          else f"stopped: {stopped}"},
            "path": None if is_ref else cells[2], "sensors": cells[3:],
            "wall_time": _fmt(entry.get("wall_time_s")), "severity": severity,
            "verdict": verdict}


def _ordered(results: dict, names) -> list[str]:
    """``names`` in the results' engine order, any others after them (sorted)."""
    names = set(names)
    return [e for e in results["engines"] if e in names] + sorted(names - set(results["engines"]))


def _cl_stride(out: dict) -> str:
    """"every 5th control tick" (the stored series' spacing against the control rate), or "the
    stored series' samples" where that cannot be told."""
    rate = out.get("control_rate_hz")
    t = next(iter(out["models"].values()), {}).get("series", {}).get("t", [])
    if not rate or len(t) < 2:
        return "the stored series' samples"
    k = round((t[1] - t[0]) * rate)
    if k <= 1:
        return "every control tick"
    suffix = "th" if k % 100 in (11, 12, 13) else {1: "st", 2: "nd", 3: "rd"}.get(k % 10, "th")
    return f"every {k}{suffix} control tick"


def _cl_scenario(results: dict, name: str, out: dict, checks: dict, svgs: list[str]) -> dict:
    """A closed-loop scenario's part of the section (its figures already drawn:
    ``CLOSED_LOOP_FIGURES``)."""
    ref = out["reference"]
    channels = [ch for e in out["models"].values() for ch in (e.get("sensor_diff") or {})]
    channels += [q for (_, s, q) in checks if s == name and q not in _CL_OWN]
    channels = list(dict.fromkeys(channels))
    rows = []
    for m in _ordered(results, out["models"]):
        got = {q: c for (e, s, q), c in checks.items() if e == m and s == name}
        rows.append(_cl_row(m, out["models"][m], got, channels, ref))
    models = ", ".join(r["model"] for r in rows)
    return {
        "name": name, "description": out.get("description", ""), "t_end": _fmt(out["t_end"]),
        "rate": _fmt(out.get("control_rate_hz")), "reference": ref, "channels": channels,
        "rows": rows, "not_run": [{"model": m, "reason": why}
                                  for m, why in out.get("not_run", {}).items()],
        "path_svg": Markup(svgs[0]), "sensors_svg": Markup(svgs[1]),
        "differences_svg": Markup(svgs[2]),
        "captions": {
            "path": f"Path of the shell's centre in the plane ({models}), equal scales; the "
                    f"reference {ref} dashed over the others (where the lines coincide at "
                    "this scale, the table gives the differences).",
            "sensors": "What the controller read: the accelerometer's z component and the "
                       "gyro's three components against time, every model overlaid (the "
                       f"reference {ref} dashed); their differences are in the table.",
            "differences": f"Difference from the reference {ref} against time, log scale, one "
                           f"line per model ({', '.join(r['model'] for r in rows if not r['reference'])}"
                           "): above, the horizontal distance |(x, y) - (x_ref, y_ref)| of the "
                           "shell's centre (m); below, the largest of the accelerometer's three "
                           "components' |difference| (m/s^2). Drawn from the stored series, at "
                           f"{_cl_stride(out)}, so a peak between them can be higher: the largest "
                           "differences over every tick and their bounds are in the table. A "
                           f"difference below {figures.DIFF_FLOOR:.0e} (an exact match: 0) is drawn "
                           f"at {figures.DIFF_FLOOR:.0e}."},
    }


#: The figures of each closed-loop scenario, in the order :func:`closed_loop_jobs` makes them.
CLOSED_LOOP_FIGURES = (figures.closed_loop_path_figure, figures.closed_loop_sensor_figure,
                       figures.closed_loop_difference_figure)


def closed_loop_key(scenario: str) -> str:
    """The key of ``svgs`` for a closed-loop scenario's figures drawn before the report."""
    return f"(closed loop {scenario})"


def _closed_loop_scenario_jobs(out: dict, engines: dict) -> list[tuple]:
    series = {m: e["series"] for m, e in out["models"].items()}
    args = (series, engines, out["reference"])
    return [(fn, args) for fn in CLOSED_LOOP_FIGURES]


def closed_loop_jobs(results: dict, skip=()) -> list[tuple]:
    """The (figure function, args) jobs of the closed-loop section: per scenario (but those in
    ``skip``) its paths, its sensor traces and its differences from the reference (each model's
    series only)."""
    cl = results.get("closed_loop") or {}
    return [job for name, out in cl.get("scenarios", {}).items() if name not in skip
            for job in _closed_loop_scenario_jobs(out, results["engines"])]


def closed_loop_svgs(out: dict, engines: dict) -> list[str]:
    """A closed-loop scenario's figures (CLOSED_LOOP_FIGURES' order) from its assembled output
    (crossval.closedloop.study.assemble): what the report would draw for it. ``crossval run``
    draws them in a pool job as soon as the scenario's last model is done."""
    return [fn(*args) for fn, args in _closed_loop_scenario_jobs(out, engines)]


def closed_loop_section(results: dict, svgs: list[str] | None = None) -> dict | None:
    """The closed-loop section: per scenario (results["closed_loop"]) a row per model with its
    tracking measure, completion, path and sensor differences against the reference, each with
    the bound and verdict of its check (results["checks"], area ``closed_loop``; bounds never
    recomputed here), the models and scenarios not run with their reasons, and the figures
    (``svgs``: :func:`closed_loop_jobs`' already drawn, else drawn here). None for results
    without a closed loop."""
    cl = results.get("closed_loop")
    if not cl or not (cl.get("scenarios") or cl.get("not_run")):
        return None
    checks = _closed_loop_checks(results)
    if svgs is None:
        svgs = figures.render(closed_loop_jobs(results))
    n = len(CLOSED_LOOP_FIGURES)
    scenarios = [_cl_scenario(results, name, out, checks, svgs[n * k:n * k + n])
                 for k, (name, out) in enumerate(cl.get("scenarios", {}).items())]
    shown = {s["name"] for s in scenarios}
    counted = [c for (_, s, _), c in checks.items() if s in shown]
    return {"scenarios": scenarios, "not_run": by_reason(cl.get("not_run", {})),
            "counts": {"passed": sum(c["passed"] for c in counted),
                       "failed": sum(not c["passed"] for c in counted)}}


def area_rows(results: dict) -> list[dict]:
    """The per-area counts, each with what it means in words (the mutations area holds one
    check that counts the missed mutants; Table 1's cells are findings, not checks)."""
    rows = []
    mut = _mutation_counts(results)
    for a, v in results["summary"]["areas"].items():
        meaning = ""
        if a == "mutations":
            meaning = f"{mut['caught']}/{mut['planted']} planted physics bugs caught"
            if mut["not_run"]:
                meaning += f" ({mut['not_run']} not run: engine missing)"
        elif a == "table1":
            meaning = "the engines' cross-check of the Table 1 geometry"
        elif a == "known":
            meaning = ("every model against closed-form answers (the locked robot rolling, "
                       "rocking, on a slope, as a Routh sphere, sliding)")
        rows.append({"area": a, **v, "meaning": meaning})
    return rows


def verdict_paragraph(results: dict, table1_counts: dict | None = None) -> str:
    """A plain-language answer to "do the engines agree?", from the results alone
    (``table1_counts``: :func:`_table1_counts` of the results' Table 1, if it has one)."""
    summary, total = results["summary"], results["summary"]["total"]
    n = total["passed"] + total["failed"]
    ran = [e for e in summary.get("engines_run", [])]
    parts = []
    if total["failed"] == 0:
        parts.append(f"Yes: all {n} checks pass for {', '.join(ran) or 'no engine'}")
    else:
        failing = sorted({f"{c['quantity']} ({c['engine']})" for c in results["checks"]
                          if c["severity"] == "fail"})
        parts.append(f"No: {total['failed']} of {n} checks fail, in "
                     + ", ".join(failing[:6]) + (", ..." if len(failing) > 6 else ""))
    parts[-1] += (", each against the hand-derived Lagrangian within a bound that gives its "
                  "reason (the table below: the check nearest its bound per engine and "
                  "quantity).")
    missing = summary.get("engines_missing", {})
    if missing:
        parts.append("Not run, and not counted as passing: " + ", ".join(missing) + ".")
    mut = _mutation_counts(results)
    if mut["planted"]:
        parts.append(f"The checks caught {mut['caught']} of {mut['planted']} planted physics "
                     "bugs.")
    t1 = table1_counts
    if t1:
        parts.append(f"The paper's Table 1: {t1['reproduced']} of {t1['total']} cells "
                     f"reproduced, {t1['not_reproduced']} not.")
    known = results.get("known_answers")
    if known:
        ka = [c for c in results["checks"] if c["area"] == "known"]
        text = (f"Known answers (closed forms, no model as the reference): "
                f"{sum(c['passed'] for c in ka)} of {len(ka)} within their bounds")
        failing = sorted({c["where"].split(":", 1)[0] + f" ({c['engine']})" for c in ka
                          if not c["passed"]})
        if failing:
            text += "; failing: " + ", ".join(failing)
        if known.get("not_run"):
            text += "; not run, and not counted as passing: " + ", ".join(known["not_run"])
        parts.append(text + ".")
    if results["findings"]:
        n_f = len(results["findings"])
        parts.append(f"{n_f} finding{'s' if n_f != 1 else ''} on the paper, with "
                     f"{'their' if n_f != 1 else 'its'} evidence, below.")
    if results["options"].get("quick"):
        parts.append("This is a quick run: shorter horizons and fewer configurations.")
    return " ".join(parts)


def evidence_links(finding: dict, scenarios) -> list[tuple[str, str]]:
    """(label, #anchor) of the report's parts a finding's evidence comes from: the scenarios it
    names, the matrices for the mass-matrix findings, Table 1, the known answers and the closed
    loop for their own."""
    text = json.dumps(finding.get("figures", {})) + " " + finding.get("evidence", "")
    links = [(f"scenario {s}", f"#scenario-{s}") for s in scenarios
             if re.search(rf"(?<![A-Za-z0-9_]){re.escape(s)}(?![A-Za-z0-9_])", text)]
    if "paper_literal" in text or "mass matrix" in text.lower():
        links.insert(0, ("mass matrices", "#matrices"))
    if "table1" in finding.get("id", "") or "Table 1" in finding.get("title", ""):
        links.append(("Table 1", "#table1"))
    if finding.get("id") == "known_answers":
        links.append(("known answers", "#known-answers"))
    if finding.get("id") == "closed_loop":
        links.append(("closed loop", f"#{CLOSED_LOOP_SECTION}"))
    return links


def animation(results: dict) -> dict | None:
    """The animation's data: every scenario's frames, each model's (older results hold the
    reference's only, as ``centre`` and ``bobs``), the scenario shown first, each model's
    colour. None when no scenario has frames."""
    scenarios = {}
    for name, out in results["scenarios"].items():
        a = out.get("animation")
        if not a:
            continue
        models = a.get("models") or {a.get("source", "reference"): {"centre": a["centre"],
                                                                    "bobs": a["bobs"]}}
        scenarios[name] = {"t": a["t"], "R": a["R"], "source": a.get("source", ""),
                           "models": models}
    if not scenarios:
        return None
    first = results["options"].get("animation_scenario")
    colors = {e: v.get("color", figures.DEFAULT_STYLE[0]) for e, v in results["engines"].items()}
    reference = next((e for e, v in results["engines"].items() if v.get("kind") == "reference"),
                     None)
    return {"default": first if first in scenarios else next(iter(scenarios)),
            "scenarios": scenarios, "colors": colors, "reference": reference}


def _windows(results: dict, name: str, series: dict) -> dict:
    """The compared window of each model in a scenario: the end of its checks' horizon."""
    horizon: dict[str, float | None] = {e: None for e in series}
    for c in results["checks"]:
        h = c.get("details", {}).get("horizon")
        if h is None or _scenario_of(c["where"], [name]) is None or c["engine"] not in horizon:
            continue
        horizon[c["engine"]] = h if horizon[c["engine"]] is None else min(h, horizon[c["engine"]])
    return {"t_end": results["scenarios"][name]["t_end"], "horizon": horizon}


def _window_text(window: dict) -> str:
    cut = {e: h for e, h in window["horizon"].items() if h is not None and h < window["t_end"]}
    whole = f"0-{_fmt(window['t_end'])} s"
    if not cut:
        return f"every model is compared over the whole horizon, {whole}"
    ends = ", ".join(f"{e} to {_fmt(h)} s" for e, h in cut.items())
    return (f"compared over {whole} except {ends} (after lift-off or once the contact is "
            "unsafe; shaded)")


def _setup_text(setup: dict | None) -> str:
    if not setup:
        return ""
    q0 = ", ".join(f"{c} = {_fmt(float(v))}" for c, v in zip(COORDS, setup["q0"]))
    nz = [(c, v) for c, v in zip(COORDS, setup["qd0"]) if v]
    qd0 = ", ".join(f"d{c}/dt = {_fmt(float(v))}" for c, v in nz) or "at rest"
    tau = setup["tau"]
    torques = ("no motor torque" if not any(tau) else
               "constant torques " + ", ".join(f"tau{i + 1} = {_fmt(float(v))} N m"
                                              for i, v in enumerate(tau) if v))
    damping = ("no damping" if not (setup["b_motor"] or setup["b_roll"]) else
               f"damping b_motor = {_fmt(setup['b_motor'])}, b_roll = {_fmt(setup['b_roll'])}")
    return f"Start: {q0} (rad, m); initial rates: {qd0} (rad/s, m/s); {torques}; {damping}."


#: The figures of a scenario: their key in its context and their function in figures.
SCENARIO_FIGURES = (("path_svg", "path_figure"), ("states_svg", "states_figure"),
                    ("energy_svg", "energy_figure"), ("error_svg", "error_figure"),
                    ("contact_svg", "contact_figure"))


def _scenario_figures(results: dict, name: str, out: dict, engines: dict) -> list[tuple]:
    """The (figure function, args) jobs of a scenario's figures, in SCENARIO_FIGURES' order."""
    series = out["series"]
    window = _windows(results, name, series)
    setup = out.get("setup")
    weight = setup["weight"] if setup else None
    return [(getattr(figures, fn), (series, engines, window, weight) if fn == "contact_figure"
             else (series, engines, window)) for _, fn in SCENARIO_FIGURES]


#: The keys of ``svgs`` (beside the scenarios' names) for the figures drawn before the report:
#: the robot's drawing and the matrices' heat map (:func:`early_svgs`).
ROBOT_SVG, HEATMAP_SVG = "(robot figure)", "(heatmap figure)"


def early_svgs(params: dict, entrywise_max_abs: dict) -> dict:
    """{ROBOT_SVG, HEATMAP_SVG: the figure}: the robot's drawing (from the results'
    ``params``) and the matrices' heat map (``matrices.entrywise_max_abs``), as the report draws
    them; ``crossval run`` draws them as soon as the matrices are checked, while its pool works."""
    out = {}
    robot = _robot(params)
    if robot is not None:
        out[ROBOT_SVG] = figures.robot_figure(robot)
    if entrywise_max_abs:
        out[HEATMAP_SVG] = figures.heatmap_figure(entrywise_max_abs)
    return out


def scenario_svgs(name: str, out: dict, engines: dict) -> list[str]:
    """A scenario's figures (SCENARIO_FIGURES' order), drawn here from its job's own output
    (series, setup, t_end and its checks, ``out["results"]``, which are the results' checks of
    that scenario): what the report would draw for it. ``crossval run`` calls this in the
    scenario's worker process, beside the other jobs, and hands the figures to the report."""
    own = {"checks": out["results"], "scenarios": {name: out}}
    return [fn(*args) for fn, args in _scenario_figures(own, name, out, engines)]


def _scenario(results: dict, name: str, out: dict, engines: dict,
              svgs: list[str] | None = None) -> dict:
    """A scenario's part of the context; ``svgs``: its figures already drawn (in
    SCENARIO_FIGURES' order), else they are drawn here."""
    series = out["series"]
    window = _windows(results, name, series)
    setup = out.get("setup")
    if svgs is None:
        svgs = figures.render(_scenario_figures(results, name, out, engines))
    checks = [r for r in _check_rows(results)
              if r["where"].startswith(name + ",") or r["where"] == name]
    models = ", ".join(series)
    w = _window_text(window)
    return {
        "name": name, "t_end": _fmt(out["t_end"]), "wall_time": _fmt(out["wall_time_s"]),
        "description": setup["description"] if setup else "",
        "paper_ref": setup["paper_ref"] if setup else "",
        "setup": _setup_text(setup), "window": w,
        **{key: Markup(svg) for (key, _), svg in zip(SCENARIO_FIGURES, svgs)},
        "captions": {
            "path": f"Path of the contact point ({models}); each engine's against the "
                    "Lagrangian's, the whole horizon drawn.",
            "states": f"The nine coordinates against time, every model overlaid; {w}.",
            "energy": "Energy change E - E0 and the motors' work W; below, the balance error "
                      f"|E - E0 - W| that the energy_drift check bounds; {w}.",
            "error": "Distance of each engine's contact point from the Lagrangian's (the "
                     f"contact_path check); {w}.",
            "contact": "Ground normal force, on the Lagrangian's scale (a contact engine's bounce "
                       "after lift-off can leave it; the reference lifts off where it reaches 0) "
                       f"and the contact engines' slip speed (the slip check); {w}.",
        },
        "lift_off": {k: _fmt(v.get("lift_off_time")) for k, v in series.items()},
        "friction_ratio_max": _fmt(out.get("friction_ratio_max")),
        "checks": checks,
    }


def _drawn(results: dict, svgs: dict | None) -> tuple[list[dict], Markup, Markup | str,
                                                      dict | None]:
    """(the scenarios' parts of the context, the robot's drawing, the heatmap, the closed-loop
    section): every figure not in ``svgs`` ({scenario: its figures}, already drawn) drawn here
    at once."""
    engines = results["engines"]
    mat = results["matrices"]
    svgs_given = svgs or {}
    # Every figure not given drawn at once (figures.render: in worker processes), in page order.
    jobs = [job for name, out in results["scenarios"].items() if name not in svgs_given
            for job in _scenario_figures(results, name, out, engines)]
    robot = None if ROBOT_SVG in svgs_given else _robot(results["params"])
    if robot is not None:
        jobs.append((figures.robot_figure, (robot,)))
    heat = mat["entrywise_max_abs"] and HEATMAP_SVG not in svgs_given
    if heat:
        jobs.append((figures.heatmap_figure, (mat["entrywise_max_abs"],)))
    cl_names = list((results.get("closed_loop") or {}).get("scenarios") or {})
    cl_given = [c for c in cl_names if closed_loop_key(c) in svgs_given]
    jobs += closed_loop_jobs(results, skip=cl_given)
    svgs = figures.render(jobs)
    n = len(SCENARIO_FIGURES)
    scen = []
    for name, out in results["scenarios"].items():
        if name in svgs_given:
            scen.append(_scenario(results, name, out, engines, svgs_given[name]))
        else:
            scen.append(_scenario(results, name, out, engines, svgs[:n]))
            svgs = svgs[n:]
    robot_svg = Markup(svgs.pop(0) if robot is not None else svgs_given.get(ROBOT_SVG, ""))
    heatmap_svg = Markup(svgs.pop(0)) if heat else (
        Markup(svgs_given[HEATMAP_SVG]) if HEATMAP_SVG in svgs_given else "")
    n_cl, cl_svgs = len(CLOSED_LOOP_FIGURES), []
    for c in cl_names:  # in the section's order, drawn before or here
        if c in cl_given:
            cl_svgs += svgs_given[closed_loop_key(c)]
        else:
            cl_svgs += svgs[:n_cl]
            svgs = svgs[n_cl:]
    return scen, robot_svg, heatmap_svg, closed_loop_section(results, cl_svgs)


def context(results: dict, svgs: dict | None = None) -> dict:
    """Everything the templates show, computed from the results. ``svgs``: {scenario: its
    figures} already drawn (:func:`scenario_svgs`); the others are drawn here."""
    mat = results["matrices"]
    scen, robot_svg, heatmap_svg, closed = _drawn(results, svgs)
    mat_rows = [{"engine": c["engine"], "quantity": c["quantity"], "value": _fmt(c["value"]),
                 "bound": _fmt(c["bound"]), "severity": c["severity"], "where": c["where"]}
                for c in results["checks"] if c["area"] == "matrices"]
    summary = results["summary"]
    table = results.get("table1")
    t1_rows = table1_cells(table) if table else []
    t1_counts = _table1_counts(t1_rows)
    known = known_answers(results)
    return {
        "title": "crossval report: four-pendulum spherical robot"
                 + (" (quick run)" if results["options"].get("quick") else ""),
        "quick": bool(results["options"].get("quick")),
        "ok": summary["ok"],
        "summary_areas": area_rows(results),
        "verdict_text": verdict_paragraph(results, t1_counts),
        "agreement": agreement(results),
        "lift_off_table": lift_off_rows(results),
        "table1_counts": t1_counts,
        "summary_total": summary["total"],
        "engines": [{"name": k, "kind": v.get("kind", "-"), "ran": v["ran"], "reason": v["reason"],
                     "notes": "; ".join(v.get("notes", []))} for k, v in results["engines"].items()],
        "engines_missing": summary.get("engines_missing", {}),
        "scenarios_not_run": summary.get("scenarios_not_run", {}),
        "scenarios_not_run_by_reason": by_reason(summary.get("scenarios_not_run", {})),
        "checks": _check_rows(results),
        "params": [{"name": k, "value": _fmt(v), "unit": PARAM_INFO.get(k, ("", ""))[0],
                    "description": PARAM_INFO.get(k, ("", ""))[1]}
                   for k, v in results["params"].items()],
        "robot_svg": robot_svg,
        "model_hashes": results["model_hashes"],
        "versions": results["versions"],
        "machine": results["machine"],
        "engine_settings": {k: json.dumps(v) for k, v in results["engine_settings"].items()},
        "options": json.dumps(results["options"]),
        "seed": results["options"]["seed"],
        "created": results["created"],
        "schema_version": results["schema_version"],
        "matrix_rows": mat_rows,
        "matrix_n": mat["n_configs"],
        "heatmap_svg": heatmap_svg,
        "literal": {k: f"{v:.1%}" for k, v in mat["paper_literal_min_rel"].items()},
        "scenarios": scen,
        "table1_rows": t1_rows,
        "table1_text": table1_format(table) if table else "",
        "findings": [{"title": f["title"], "verdict": f["verdict"], "evidence": f["evidence"],
                      "id": f["id"], "links": evidence_links(f, list(results["scenarios"]))}
                     for f in results["findings"]],
        "mutations": [{"name": m["name"], "description": m["description"],
                       "caught": "caught" if m["caught"] else ("NOT RUN: " + m["skipped"]
                                                               if m.get("skipped") else "MISSED"),
                       "first": (m["failing"] or ["-"])[0], "n_failing": len(m["failing"]),
                       "checks_run": m["checks_run"]} for m in results["mutations"]],
        "checking_mutation": results.get("checking_code_mutation"),
        "animation_json": _json_script(animation(results)),
        "timings": {k: f"{v:.1f} s" for k, v in results["timings_s"].items()},
        "sweep": _sweep(results.get("sweep")),
        "known": known,
        "closed_loop": closed,
        "sections": _sections(results, known, closed),
    }


def by_reason(not_run: dict) -> list[tuple[list[str], str]]:
    """[(names, why)] of a {name: why} mapping, names sharing a reason together, in first-seen
    order (three scenarios left out by --quick are one line, not three)."""
    out: dict[str, list[str]] = {}
    for name, why in not_run.items():
        out.setdefault(why, []).append(name)
    return [(names, why) for why, names in out.items()]


def _sections(results: dict, known: dict | None,
              closed: dict | None = None) -> tuple[str, ...]:
    """The navigation's section ids, in page order but the sweep last: the known answers and
    the closed loop after the scenarios and the sweep only when the results have them."""
    names = list(SECTIONS)
    if known:
        names.insert(names.index("scenarios") + 1, KNOWN_SECTION)
    if closed:
        names.insert(names.index(KNOWN_SECTION if known else "scenarios") + 1,
                     CLOSED_LOOP_SECTION)
    return tuple(names) + (("sweep",) if results.get("sweep") else ())


def _sweep(sweep: dict | None) -> dict | None:
    """Rows of a sweep summary (crossval sweep's sweep_summary.json), if the run found one."""
    if not sweep:
        return None
    summary = sweep["summary"]
    rows = []
    for engine, quantities in summary["distributions"].items():
        for quantity, kinds in quantities.items():
            for kind, st in kinds.items():
                rows.append({"engine": engine, "quantity": quantity, "kind": kind, "n": st["n"],
                             "median": _fmt(st["median"]), "p90": _fmt(st["p90"]),
                             "max": _fmt(st["max"]), "bound": _fmt(st["bound"]), "holds": st["holds"]})
    s, ex = summary.get("settings", {}), summary.get("execution", {})
    return {
        "source": sweep["source"], "n_cases": s.get("n"), "seed": s.get("seed"),
        "t_end": s.get("t_end"), "scheduler": ex.get("scheduler", "?"),
        "wall": _fmt(ex.get("wall_s")) + " s wall" if ex.get("wall_s") is not None else "",
        "rows": rows,
        "worst": [{"engine": w["engine"], "seed": w["seed"], "status": w["status"],
                   "ratio": _fmt(w.get("worst_ratio")), "command": w["command"]}
                  for w in summary.get("worst", [])],
    }


def _env() -> jinja2.Environment:
    loader = jinja2.FileSystemLoader(str(resources.files("crossval.report") / "templates"))
    return jinja2.Environment(loader=loader, autoescape=jinja2.select_autoescape(["html", "j2"]),
                              undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)


def build_html(results: dict, svgs: dict | None = None) -> str:
    """The report page; ``svgs``: scenarios' figures already drawn (see :func:`context`)."""
    return _env().get_template("report.html.j2").render(**context(results, svgs))


def _write_temp(path: Path, text: str) -> str:
    """Write text to a new temporary file beside ``path`` (flushed to disk); returns its name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a report is for sharing
    except BaseException:
        _remove(tmp)
        raise
    return tmp


def _remove(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass


def write_outputs(results: dict, out_dir: Path, svgs: dict | None = None) -> tuple[Path, Path]:
    """Write results.json and index.html safely: render, write both to temporary files beside
    them, then rename them over the old ones. A failure or an interrupt before the renames leaves
    the previous report and JSON untouched and no temporary file behind; readers never see a
    half-written file. ``svgs``: scenarios' figures already drawn (see :func:`context`)."""
    out_dir = Path(out_dir)
    html = build_html(results, svgs)
    text = json.dumps(finite(results), indent=1, allow_nan=False, default=_json_default) + "\n"
    json_path, html_path = out_dir / "results.json", out_dir / "index.html"
    write_atomically({json_path: text, html_path: html})
    return json_path, html_path


def write_atomically(files: dict) -> None:
    """Write every {path: text} to a temporary file beside it, then rename them all into place
    (in order): a failure before the renames leaves the old files and no temporary behind."""
    temps: list[str] = []
    try:
        for path, text in files.items():
            temps.append(_write_temp(Path(path), text))
        check_interrupt()  # a Ctrl-C swallowed while rendering: keep the old files, all of them
        for tmp, path in zip(temps, files):
            os.replace(tmp, path)
    except BaseException:
        for t in temps:
            _remove(t)
        raise


def finite(obj):
    """A copy with every non-finite float replaced by its name ("inf", "-inf", "nan"): JSON has
    no such numbers, and dropping them would hide a failure."""
    import math

    import numpy as np

    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    if isinstance(obj, (np.ndarray, np.generic)):  # e.g. an array or np.float32 holding a NaN
        return finite(obj.tolist())
    return obj


def _json_default(o):
    import numpy as np

    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
