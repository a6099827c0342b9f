"""Builds the one-file HTML report from a results dict, and writes both files atomically.

The page's shell is built here: the first screen (the verdict, the engines, the agreement
table, the per-area counts and every check), the robot, the findings, the sweep, the
animation and the provenance. Each registered check family with a report part
(:class:`crossval.families.base.ReportPart`) adds its section, in family order, and its part
of the first screen (:class:`crossval.families.base.ReportSummary`). Everything shown is
computed in Python (rows, formatted numbers, figures); the templates only place it. The page
needs no network: figures are inline SVG, data is inline JSON, scripts are inline.

``svgs`` ({key: SVG string or list of them}) holds figures drawn before the report (``crossval
run`` draws them in its workers); every figure it lacks is drawn here, all at once
(:func:`crossval.families.common.figures.render`).
"""

from __future__ import annotations

import dataclasses
import functools
import json
from importlib import resources
from pathlib import Path

import jinja2
from markupsafe import Markup

from crossval.checks.grades import tier_bounds
from crossval.errors import CrossvalError
from crossval.families import registry
from crossval.families.common.figures import render, style
from crossval.families.common.format import (
    bound_text,
    by_reason,
    check_rows,
    fmt,
    grade_text,
    ratio,
)
from crossval.foundations.params import RobotParams
from crossval.report import figures
from crossval.report.files import finite, json_default, write_atomically

#: The key of ``svgs`` for the robot's drawing drawn before the report (:func:`robot_svgs`).
ROBOT_SVG = "(robot figure)"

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


def _json_script(data) -> Markup:
    """JSON safe to embed in <script type="application/json"> (no "</" sequences)."""
    return Markup(json.dumps(data, separators=(",", ":")).replace("</", "<\\/"))


def _robot(params: dict):
    """The results' parameters as a RobotParams (None if they are not a robot's)."""
    fields = {f.name for f in dataclasses.fields(RobotParams)}
    try:
        return RobotParams(**{k: v for k, v in params.items() if k in fields})
    except (CrossvalError, TypeError):
        return None


def robot_svgs(params: dict) -> dict:
    """{ROBOT_SVG: the robot's drawing} from the results' ``params``; {} if they are not a
    robot's."""
    robot = _robot(params)
    return {} if robot is None else {ROBOT_SVG: figures.robot_figure(robot)}


def _parts() -> list:
    """The report parts of the registered families, in family order."""
    return [f.report for f in registry.with_part("report")]


def drawn(results: dict, svgs: dict | None = None) -> dict:
    """``svgs`` with every figure the page shows that it lacks drawn, all at once and in page
    order: the robot's, then each family's (:meth:`ReportPart.figures`)."""
    svgs = dict(svgs or {})
    robot = None if ROBOT_SVG in svgs else _robot(results["params"])
    jobs: dict = {} if robot is None else {ROBOT_SVG: (figures.robot_figure, (robot,))}
    for part in _parts():
        jobs.update(part.figures(results, svgs))
    out = render([job for js in jobs.values() for job in (js if isinstance(js, list) else [js])])
    for key, js in jobs.items():
        n = len(js) if isinstance(js, list) else 1
        svgs[key], out = (out[:n] if isinstance(js, list) else out[0]), out[n:]
    return svgs


def agreement(results: dict) -> dict:
    """The first screen's table: per quantity (rows: the families' :attr:`ReportPart.agreement`,
    those no check measured left out) and engine (columns) the check nearest its bound (value,
    bound, value/bound, severity, where), over every scenario and configuration."""
    order = [q for part in _parts() for q in part.agreement]
    worst: dict[tuple[str, str], dict] = {}
    for c in results["checks"]:
        if c["quantity"] not in order or c["engine"] == "*":
            continue
        key = (c["engine"], c["quantity"])
        if key not in worst or ratio(c) > ratio(worst[key]):
            worst[key] = c
    quantities = [q for q in order if any(k[1] == q for k in worst)]
    engines = [e for e in results["engines"] if any(k[0] == e for k in worst)]
    rows = []
    for q in quantities:
        cells = [None if (c := worst.get((e, q))) is None else {
            "value": fmt(c["value"]), "bound": bound_text(c), "ratio": f"{ratio(c):.2g}",
            "severity": c["severity"], "where": c["where"], "grade": grade_text(c)}
            for e in engines]
        rows.append({"quantity": q, "cells": cells})
    return {"engines": engines, "rows": rows}


def _summaries(results: dict, summaries=None) -> list:
    return [p.summary(results) for p in _parts()] if summaries is None else list(summaries)


def area_rows(results: dict, summaries=None) -> list[dict]:
    """The per-area counts, each with what it means in words and its link (from the families'
    summaries, :meth:`ReportPart.summary`; "" where none says)."""
    meaning: dict[str, str] = {}
    href: dict[str, str] = {}
    for s in _summaries(results, summaries):
        for a, text in s.areas.items():
            meaning.setdefault(a, text)
        for a, link in s.area_links.items():
            href.setdefault(a, link)
    return [{"area": a, **v, "meaning": meaning.get(a, ""), "href": href.get(a, "")}
            for a, v in results["summary"]["areas"].items()]


def verdict_paragraph(results: dict, summaries=None) -> str:
    """A plain-language answer to "do the engines agree?", from the results alone: the checks
    failing, the engines not run, each family's sentence (in family order), the findings."""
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
    parts += [s.verdict for s in _summaries(results, summaries) if s.verdict]
    if results["findings"]:
        n_f = len(results["findings"])
        parts.append(f"{n_f} finding{'s' if n_f != 1 else ''} on the paper, with "
                     f"{'their' if n_f != 1 else 'its'} evidence, below.")
    if results["options"].get("quick"):
        parts.append("This is a quick run: shorter horizons and fewer configurations.")
    return " ".join(parts)


def evidence_links(finding: dict, results: dict) -> list[tuple[str, str]]:
    """(label, #anchor) of the report's parts a finding's evidence comes from, each family's
    (:meth:`ReportPart.links`) in family order."""
    return [link for part in _parts() for link in part.links(finding, results)]


def animation(results: dict) -> dict | None:
    """The animation's data: the frames of every case a family animates
    (:meth:`ReportPart.frames`), the case shown first, each model's colour and the reference
    (the engine of kind "reference"). None when no case has frames."""
    cases = {k: v for part in _parts() for k, v in part.frames(results).items()}
    if not cases:
        return None
    first = results["options"].get("animation_scenario")
    colors = {e: style(results["engines"], e)[0] for e in results["engines"]}
    reference = next((e for e, v in results["engines"].items() if v.get("kind") == "reference"),
                     None)
    return {"default": first if first in cases else next(iter(cases)),
            "scenarios": cases, "colors": colors, "reference": reference}


def _sweep(sweep: dict | None, engines: dict | None = None) -> dict | None:
    """Rows of a sweep summary (crossval sweep's sweep_summary.json), if the run found one, and
    its figure (the models in their styles from ``engines``, the results' engine table)."""
    if not sweep:
        return None
    summary = sweep["summary"]
    rows = [{"engine": engine, "quantity": quantity, "kind": kind, "n": st["n"],
             "median": fmt(st["median"]), "p90": fmt(st["p90"]), "max": fmt(st["max"]),
             "bound": fmt(st["bound"]), "holds": st["holds"], **figures.sweep_cells(quantity, st)}
            for engine, quantities in summary["distributions"].items()
            for quantity, kinds in quantities.items() for kind, st in kinds.items()]
    s, ex = summary.get("settings", {}), summary.get("execution", {})
    return {
        "source": sweep["source"], "n_cases": s.get("n"), "seed": s.get("seed"),
        "t_end": s.get("t_end"), "scheduler": ex.get("scheduler", "?"),
        "wall": fmt(ex.get("wall_s")) + " s wall" if ex.get("wall_s") is not None else "",
        "rows": rows, "svg": Markup(figures.sweep_figure(summary["distributions"], engines)),
        "worst": [{"engine": w["engine"], "seed": w["seed"], "status": w["status"],
                   "ratio": fmt(w.get("worst_ratio")), "command": w["command"]}
                  for w in summary.get("worst", [])],
    }


def context(results: dict, svgs: dict | None = None) -> dict:
    """Everything the templates show, computed from the results. ``svgs``: figures already
    drawn, by key (a scenario's name, :data:`ROBOT_SVG`, a family's keys); the others are
    drawn here. ``family_sections``: each family's section shown, in family order ({"name",
    "anchor", "title", "template", "template_dir", "data"}); ``summary_parts``: the families'
    parts of the first screen ({"template", "template_dir", "data"})."""
    svgs = drawn(results, svgs)
    summary = results["summary"]
    fams = registry.with_part("report")
    summaries = [f.report.summary(results) for f in fams]
    sections = [{"name": f.name, "anchor": f.report.anchor, "title": f.report.title,
                 "template": f.report.template, "template_dir": f.report.template_dir,
                 "data": data}
                for f in fams if (data := f.report.section(results, svgs)) is not None]
    return {
        "title": "crossval report: four-pendulum spherical robot"
                 + (" (quick run)" if results["options"].get("quick") else ""),
        "quick": bool(results["options"].get("quick")),
        "quick_note": Markup(", ").join(s.quick for s in summaries if s.quick),
        "ok": summary["ok"],
        "summary_total": summary["total"],
        "summary_areas": area_rows(results, summaries),
        "summary_rows": [row for s in summaries for row in s.rows],
        "summary_parts": [{"template": f.report.summary_template,
                           "template_dir": f.report.template_dir, "data": s.data}
                          for f, s in zip(fams, summaries)
                          if f.report.summary_template and s.data is not None],
        "not_run_notes": [{"id": f"{f.report.anchor}-not-run", "title": f.report.title,
                           "not_run": s.not_run, "by_reason": by_reason(s.not_run)}
                          for f, s in zip(fams, summaries) if s.not_run],
        "verdict_text": verdict_paragraph(results, summaries),
        "agreement": agreement(results),
        "tiers": [{"name": n, "bound": f"{b:.0e}".replace("e-0", "e-").replace("e+0", "e+")}
                  for n, b in tier_bounds().items()],
        "engines": [{"name": k, "kind": v.get("kind", "-"), "ran": v["ran"], "reason": v["reason"],
                     "notes": "; ".join(v.get("notes", []))} for k, v in results["engines"].items()],
        "engines_missing": summary.get("engines_missing", {}),
        "checks": check_rows(results),
        "params": [{"name": k, "value": fmt(v), "unit": PARAM_INFO.get(k, ("", ""))[0],
                    "description": PARAM_INFO.get(k, ("", ""))[1]}
                   for k, v in results["params"].items()],
        "robot_svg": Markup(svgs.get(ROBOT_SVG, "")),
        "model_hashes": results["model_hashes"],
        "versions": results["versions"],
        "machine": results["machine"],
        "engine_settings": {k: json.dumps(v) for k, v in results["engine_settings"].items()},
        "engine_setting_rows": {k: [(n, json.dumps(x) if not isinstance(x, str) else x)
                                    for n, x in v.items()]
                                for k, v in results["engine_settings"].items()},
        "options": json.dumps(results["options"]),
        "option_rows": [(k, json.dumps(v)) for k, v in results["options"].items()],
        "seed": results["options"]["seed"],
        "created": results["created"],
        "schema_version": results["schema_version"],
        "family_sections": sections,
        "findings": [{"title": f["title"], "verdict": f["verdict"], "evidence": f["evidence"],
                      "id": f["id"], "links": evidence_links(f, results)}
                     for f in results["findings"]],
        "animation_json": _json_script(animation(results)),
        "timings": {k: f"{v:.1f} s" for k, v in results["timings_s"].items()},
        "sweep": _sweep(results.get("sweep"), results["engines"]),
        "sections": _sections(results, sections),
    }


def _sections(results: dict, sections: list[dict]) -> tuple[str, ...]:
    """The navigation's section ids, in page order but the sweep last (when the results have
    one): the summary, the robot, each family's section shown, the findings, the animation
    and the provenance."""
    return (("summary", "robot", *(s["anchor"] for s in sections), "findings", "animation",
             "provenance") + (("sweep",) if results.get("sweep") else ()))


def _env() -> jinja2.Environment:
    loader = jinja2.FileSystemLoader(str(resources.files("crossval.report") / "templates"))
    return _environment(loader)


def _environment(loader) -> jinja2.Environment:
    return jinja2.Environment(loader=loader, autoescape=jinja2.select_autoescape(["html", "j2"]),
                              undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)


@functools.cache
def _folder_env(folder: str) -> jinja2.Environment:
    return _environment(jinja2.FileSystemLoader(folder))


def _render(env: jinja2.Environment, template: str, template_dir: str | None, data: dict) -> Markup:
    """A family's template (a file name under ``template_dir``, or under crossval's
    report/templates/sections when None; or the template's source text itself) with ``data``."""
    if "\n" in template or "{" in template or "<" in template:
        t = (env if template_dir is None else _folder_env(template_dir)).from_string(template)
    elif template_dir is None:
        t = env.get_template(f"sections/{template}")
    else:
        t = _folder_env(template_dir).get_template(template)
    return Markup(t.render(**data))


def build_html(results: dict, svgs: dict | None = None) -> str:
    """The report page; ``svgs``: figures already drawn (see :func:`context`)."""
    env, ctx = _env(), context(results, svgs)
    family = env.get_template("sections/family.html.j2")
    ctx["family_sections"] = [
        {**s, "html": Markup(family.render(anchor=s["anchor"], title=s["title"], body=_render(
            env, s["template"], s["template_dir"], s["data"])))} for s in ctx["family_sections"]]
    ctx["summary_parts"] = [_render(env, p["template"], p["template_dir"], p["data"])
                            for p in ctx["summary_parts"]]
    return env.get_template("report.html.j2").render(**ctx)


def write_outputs(results: dict, out_dir: Path, svgs: dict | None = None) -> tuple[Path, Path]:
    """Write results.json and index.html safely: render, write both to temporary files beside
    them, then rename them over the old ones. A failure or an interrupt before the renames leaves
    the previous report and JSON untouched and no temporary file behind; readers never see a
    half-written file. ``svgs``: figures already drawn (see :func:`context`)."""
    out_dir = Path(out_dir)
    html = build_html(results, svgs)
    text = json.dumps(finite(results), indent=1, allow_nan=False, default=json_default) + "\n"
    json_path, html_path = out_dir / "results.json", out_dir / "index.html"
    write_atomically({json_path: text, html_path: html})
    return json_path, html_path
