"""The closed loop family's report part: per closed-loop scenario a row per model (its tracking
measure, completion, path and sensor differences from the reference, each with its check's
bound and verdict) and three figures, the models and scenarios not run, and the link of its
finding.

``results["closed_loop"]``: ``scenarios`` {name: {"reference", "models": {model: {"series",
"tracking", "path_diff", "sensor_diff", "stopped", "wall_time_s"}}, "not_run", "t_end",
"control_rate_hz", "description"}}, ``not_run`` {scenario: why}. Every bound and verdict shown
is a check's of area ``closed_loop`` (``results["checks"]``). ``crossval run`` draws a
scenario's figures once its last model is done (:func:`closed_loop_svgs`) and hands them to the
report under :func:`closed_loop_key`; the report draws those not given.
"""

from __future__ import annotations

from markupsafe import Markup

from crossval.families.base import ReportPart
from crossval.families.closed_loop import figures
from crossval.families.common.figures import render
from crossval.families.common.format import SEVERITY_ORDER, by_reason, check_cell, fmt

#: The per-model closed-loop checks that are not a sensor channel's (closed_loop_<quantity>).
_CL_OWN = ("completed", "tracking", "path")
#: Units of the tracking measures (crossval.closedloop.compare.tracking_error: lengths in R).
MEASURE_UNITS = {"cross_track_max": "R", "cross_track_end": "R", "speed_error_end": "R/s",
                 "heading_error_end": "rad", "goal_distance_end": "R", "speed_end": "R/s"}


def channel_unit(channel: str) -> str:
    """A sensor channel's unit (crossval.closedloop.sensors.CHANNELS; lengths in m, the
    parameters being SI); "" for a channel it does not name."""
    from crossval.closedloop.sensors import CHANNELS

    units = {name: unit.replace("length", "m") for name, _, unit in CHANNELS}
    return units.get(channel, "")


def _with_unit(name: str, unit: str) -> str:
    return f"{name} ({unit})" if unit else name


#: The keys of a closed-loop scenario's figures in its part of the section, in the order of
#: :func:`closed_loop_figures`' jobs.
CLOSED_LOOP_FIGURES = ("differences_svg", "path_svg", "sensors_svg")


def closed_loop_key(scenario: str) -> str:
    """The key of ``svgs`` for a closed-loop scenario's figures drawn before the report."""
    return f"(closed loop {scenario})"


def closed_loop_figures(out: dict, engines: dict) -> list[tuple]:
    """The (figure function, args) jobs of a closed-loop scenario's figures (CLOSED_LOOP_FIGURES'
    order: its differences from the reference, the main figure, its paths and its sensor
    traces, from each model's series only)."""
    series = {m: e["series"] for m, e in out["models"].items()}
    args = (series, engines, out["reference"])
    return [(figures.closed_loop_difference_figure, args), (figures.closed_loop_path_figure, args),
            (figures.closed_loop_sensor_figure, args)]


def closed_loop_jobs(results: dict, skip=()) -> list[tuple]:
    """The (figure function, args) jobs of the closed-loop section, per scenario but those in
    ``skip`` (:func:`closed_loop_figures`)."""
    cl = results.get("closed_loop") or {}
    return [job for name, out in cl.get("scenarios", {}).items() if name not in skip
            for job in closed_loop_figures(out, results["engines"])]


def closed_loop_svgs(out: dict, engines: dict) -> list[str]:
    """A closed-loop scenario's figures (CLOSED_LOOP_FIGURES' order) from its assembled output
    (crossval.closedloop.study.assemble): what the report would draw for it. ``crossval run``
    draws them in a pool job as soon as the scenario's last model is done."""
    return [fn(*args) for fn, args in closed_loop_figures(out, engines)]


def _closed_loop_checks(results: dict) -> dict:
    """{(model, scenario, quantity without its "closed_loop_" prefix): check} of the results'
    closed-loop checks (a check's scenario heads its ``where``: "line: ...")."""
    return {(c["engine"], c["where"].split(":", 1)[0], c["quantity"].removeprefix("closed_loop_")):
            c for c in results["checks"] if c["area"] == "closed_loop"}


def _cl_cell(check: dict | None, value=None) -> dict:
    """A cell of the closed-loop table: its check's value, bound and verdict (PASS or FAIL;
    the bound is the check's, never recomputed). No check: ``value`` (the results' own number)
    and NO CHECK, never shown as passed."""
    cell = check_cell(check, "no closed-loop check in the results")
    cell["verdict"] = cell["verdict"].upper()
    if check is None:
        cell["value"] = fmt(value)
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
        severity = max((c["severity"] for c in cells), key=SEVERITY_ORDER.__getitem__)
        verdict = f"PASS ({len(got)} checks)"
    stopped = entry.get("stopped")
    return {"model": model, "reference": is_ref, "measure": measure,
            "measure_unit": MEASURE_UNITS.get(measure, ""), "tracking": cells[0],
            "others": [f"{k} {fmt(v)} {MEASURE_UNITS.get(k, '')}".rstrip()
                       for k, v in track.items() if k != measure],
            "completed": {**cells[1], "text": "to the end" if stopped is None
                          else f"stopped: {stopped}"},
            "path": None if is_ref else cells[2], "sensors": cells[3:],
            "wall_time": fmt(entry.get("wall_time_s")), "severity": severity,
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
        "name": name, "description": out.get("description", ""), "t_end": fmt(out["t_end"]),
        "rate": fmt(out.get("control_rate_hz")), "reference": ref, "channels": channels,
        "channel_heads": [_with_unit(ch, channel_unit(ch)) for ch in channels],
        "radius": f"{fmt(results.get('params', {}).get('R'))} m",
        "rows": rows, "not_run": [{"model": m, "reason": why}
                                  for m, why in out.get("not_run", {}).items()],
        **{key: Markup(svg) for key, svg in zip(CLOSED_LOOP_FIGURES, svgs)},
        "captions": {
            "path": f"Path of the shell's centre in the plane ({models}), equal scales; the "
                    f"reference {ref} drawn over the others (where the lines coincide at "
                    "this scale, the table gives the differences).",
            "sensors": "What the controller read: the accelerometer's z component and the "
                       "gyro's three components against time, every model overlaid (the "
                       f"reference {ref} on top); their differences are in the table.",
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


def closed_loop_section(results: dict, svgs: list[str] | None = None) -> dict | None:
    """The closed-loop section: per scenario (results["closed_loop"]) a row per model with its
    tracking measure, completion, path and sensor differences against the reference, each with
    the bound and verdict of its check (results["checks"], area ``closed_loop``; bounds never
    recomputed here), the models and scenarios not run with their reasons, and the figures
    (``svgs``: :func:`closed_loop_jobs`' already drawn, in order, else drawn here). None for
    results without a closed loop."""
    cl = results.get("closed_loop")
    if not cl or not (cl.get("scenarios") or cl.get("not_run")):
        return None
    checks = _closed_loop_checks(results)
    if svgs is None:
        svgs = render(closed_loop_jobs(results))
    n = len(CLOSED_LOOP_FIGURES)
    scenarios = [_cl_scenario(results, name, out, checks, svgs[n * k:n * k + n])
                 for k, (name, out) in enumerate(cl.get("scenarios", {}).items())]
    shown = {s["name"] for s in scenarios}
    counted = [c for (_, s, _), c in checks.items() if s in shown]
    return {"scenarios": scenarios, "not_run": by_reason(cl.get("not_run", {})),
            "counts": {"passed": sum(c["passed"] for c in counted),
                       "failed": sum(not c["passed"] for c in counted)}}


class ClosedLoopReport(ReportPart):
    anchor = "closed-loop"
    title = "Closed loop: the same controller on every model"
    template = "closed_loop.html.j2"

    def figures(self, results: dict, svgs: dict) -> dict:
        cl = results.get("closed_loop") or {}
        return {closed_loop_key(name): closed_loop_figures(out, results["engines"])
                for name, out in cl.get("scenarios", {}).items()
                if closed_loop_key(name) not in svgs}

    def section(self, results: dict, svgs: dict | None = None) -> dict | None:
        """:func:`closed_loop_section` with each scenario's figures from ``svgs`` (under
        :func:`closed_loop_key`), or drawn here when not given."""
        svgs = svgs or {}
        names = list((results.get("closed_loop") or {}).get("scenarios") or {})
        if not all(closed_loop_key(c) in svgs for c in names):
            return closed_loop_section(results)
        return closed_loop_section(results, [s for c in names for s in svgs[closed_loop_key(c)]])

    def links(self, finding: dict, results: dict) -> list[tuple[str, str]]:
        return [("closed loop", f"#{self.anchor}")] if finding.get("id") == "closed_loop" else []


PART = ClosedLoopReport()
