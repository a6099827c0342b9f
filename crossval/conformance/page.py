"""The conformance matrix page: ``DIR/index.html`` and ``DIR/conformance.json``.

One self-contained page (the main report's CSS inline, figures as inline SVG with alt text, no
network): per library its version, status, measured and documented velocity representation,
install cost and whether CI runs it, and its finding; the matrix library x check (each cell the
worst value against its bound, the grade of a trajectory, a link to the diagnosis of a failure;
a library not installed: its install command and, when recorded, its last measured row with its
version and date); then each failure's likely causes and, for a trajectory, its error over time.
The pieces are :mod:`crossval.oracle.conformance`'s (:func:`~crossval.oracle.conformance.failure`,
:func:`~crossval.oracle.conformance.error_figure`, the report's CSS).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import jinja2
from markupsafe import Markup

from crossval.conformance.findings import grades
from crossval.families.common.format import fmt
from crossval.oracle import conformance as page_parts

TEMPLATES = Path(__file__).with_name("templates")
#: The check groups of the matrix's header: (prefix of the check's name, heading).
GROUPS = (("trajectory:", "trajectories (scenario)"), ("known:", "known answers"),
          ("closed_loop:", "closed loop"), ("", "matrices"))


def group_of(name: str) -> tuple[str, str]:
    """(heading, the name shown under it)."""
    for prefix, heading in GROUPS:
        if name.startswith(prefix):
            return heading, name[len(prefix):]
    raise AssertionError(name)  # the "" prefix holds every name


def columns(entries: list[dict]) -> list[dict]:
    """Every check that any row has, matrices first, then trajectories, known answers and the
    closed loop, each in first-seen order: {"name", "group", "short"}."""
    names: list[str] = []
    for e in entries:
        for r in _rows_of(e):
            names += [c["name"] for c in r["checks"] if c["name"] not in names]
    order = [h for _, h in GROUPS[-1:] + GROUPS[:-1]]
    cols = [{"name": n, "group": group_of(n)[0], "short": group_of(n)[1]} for n in names]
    return sorted(cols, key=lambda c: order.index(c["group"]))


def _rows_of(entry: dict) -> list[dict]:
    if entry["status"] == "ran":
        return entry["representations"]
    return (entry.get("last_measured") or {}).get("representations", [])


def cell(c: dict | None, anchor: str) -> dict:
    """One matrix cell: status class, value, bound, grade, link to the diagnosis."""
    if c is None:
        return {"cls": "na", "text": "-", "bound": "", "grade": "", "href": "", "title": ""}
    if c["status"] == "skip":
        return {"cls": "near", "text": "skip", "bound": "", "grade": "", "href": "",
                "title": c["note"]}
    rel = "<=" if c["status"] == "pass" else ">"
    return {"cls": c["status"], "text": fmt(c["value"]),
            "bound": f"{rel} {c['bound']:.0e}", "grade": c["grade"] or "",
            "href": f"#{anchor}" if c["status"] == "fail" else "",
            "title": cause_title(c)}


def cause_title(c: dict) -> str:
    return "" if c["status"] != "fail" else (c["diagnosis"] or "no recognised pattern")[:300]


def _anchor(k: int, rep: str, name: str) -> str:
    return f"l{k}-{rep}-" + re.sub(r"[^A-Za-z0-9_-]", "-", name)


def matrix_rows(entries: list[dict], cols: list[dict]) -> list[dict]:
    """The matrix's rows: one per library and representation, or one per library not run."""
    rows = []
    for k, e in enumerate(entries):
        last = e.get("last_measured")
        reps = _rows_of(e)
        if e["status"] != "ran":
            rows.append({"library": e["library"], "status": e["status"], "span": True,
                         "text": (f"not installed: {e['install']}" if e["status"] ==
                                  "not installed" else f"error: {e['error']}")
                         + (f"; its last measured result ({last['version']}, "
                            f"{last['created'][:10]}) below" if last else "")})
        for r in reps:
            by = {c["name"]: c for c in r["checks"]}
            rows.append({"library": e["library"], "status": e["status"], "span": False,
                         "recorded": e["status"] != "ran",
                         "version": last["version"] if last and e["status"] != "ran"
                         else e["version"],
                         "date": last["created"][:10] if last and e["status"] != "ran" else "",
                         "representation": r["representation"], "label": r["label"],
                         "measured": r["measured"],
                         "as_documented": r["measured"] == r["documented"],
                         "cells": [cell(by.get(col["name"]),
                                        _anchor(k, r["representation"], col["name"]))
                                   for col in cols]})
    return rows


def summary_rows(entries: list[dict]) -> list[dict]:
    """One row per library: version, status, convention, install cost, CI, finding."""
    out = []
    for e in entries:
        cost = e.get("install_cost") or {}
        shown = e if e["status"] == "ran" else (e.get("last_measured") or e)
        out.append({
            "library": e["library"], "distribution": e["distribution"],
            "version": e["version"] or f"not installed ({e['version_measured']} measured)",
            "status": e["status"], "install": e["install"],
            "cost": (f"{cost['seconds']:.3g} s, {cost['beyond_crossval_mb']:.3g} MB beyond "
                     f"crossval ({cost['size_mb']:.3g} MB in all)") if cost else "not measured",
            "ci": {True: "yes", False: "no: too heavy, run by the marked test",
                   None: "-"}[e["ci"]],
            "conventions": [(r["label"], r["documented"], r["measured"])
                            for r in shown.get("representations", [])],
            "finding": e["finding"] if e["status"] == "ran" or not e.get("last_measured")
            else e["finding"] + [f"Last measured ({shown['version']}, "
                                 f"{shown['created'][:10]}): " + " ".join(shown["finding"])]})
    return out


def failures(results) -> list[dict]:
    """Each failed check of the libraries run here: the oracle page's diagnosis block, and for
    a trajectory its error figure."""
    out = []
    for k, res in enumerate(results):
        for o in res.offers:
            for c in o.report.checks:
                if c.status != "fail":
                    continue
                f = page_parts.failure(c, implementation=o.report.implementation)
                f["id"] = _anchor(k, o.offer.representation, c.name)
                p = c.details.get("profile")
                f["svg"] = Markup(page_parts.error_figure(p, f"{o.report.implementation}: "
                                                             f"{c.name}")) if p else None
                out.append(f)
    return out


def short_commit(commit: str) -> str:
    """A commit as git_commit gives it, its hash cut to 12 digits (the rest kept)."""
    return re.sub(r"^([0-9a-f]{12})[0-9a-f]{28}", r"\1", commit or "")


def _environment() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES),
                              autoescape=jinja2.select_autoescape(["html", "j2"]),
                              undefined=jinja2.StrictUndefined, trim_blocks=False)


def _main_css() -> str:
    """The main report's CSS (its template's <style>), as the oracle's page inlines it."""
    from crossval.report.builder import _env

    env = _env()
    main = env.loader.get_source(env, "report.html.j2")[0]
    found = re.search(r"<style>(.*?)</style>", main, flags=re.S)
    return found.group(1) if found else ""


def build_html(doc: dict, results) -> str:
    entries = doc["libraries"]
    cols = columns(entries)
    groups: list[list] = []
    for c in cols:
        if groups and groups[-1][0] == c["group"]:
            groups[-1][1] += 1
        else:
            groups.append([c["group"], 1])
    return _environment().get_template("matrix.html.j2").render(
        doc=doc, commit=short_commit(doc.get("commit")), main_css=Markup(_main_css()),
        summary=summary_rows(entries), columns=cols, groups=groups, rows=matrix_rows(entries, cols),
        failures=failures(results), title="crossval conformance: outside libraries")


def write(doc: dict, results, directory) -> Path:
    """DIR/index.html and DIR/conformance.json (both or neither); returns the page's path."""
    from crossval.report.files import write_atomically

    out = Path(directory)
    html = build_html(doc, results)
    text = json.dumps(doc, indent=1, allow_nan=False) + "\n"
    write_atomically({out / "conformance.json": text, out / "index.html": html})
    return out / "index.html"


def _group_summary(checks: list[dict]) -> str:
    """A group of non-matrix checks in one cell: passed of all, the grades, the worst value."""
    if not checks:
        return "-"
    ran = [c for c in checks if c["status"] != "skip"]
    n_pass = sum(c["status"] == "pass" for c in ran)
    graded = grades(ran)
    worst = max(ran, key=lambda c: c["value"]) if ran else None
    text = f"{n_pass} of {len(checks)} pass"
    if graded:
        text += f", graded {graded}"
    if worst is not None:
        text += f", worst {fmt(worst['value'])}"
    return text


def markdown_table(doc: dict) -> str:
    """The matrix as a Markdown table with its provenance line (the READMEs' block): one row
    per library and representation, a column per matrix check (its value), one per other
    group (how many pass, their grades, the worst value)."""
    entries = [e for e in doc["libraries"] if e["status"] == "ran"]
    cols = columns(entries)
    matrix = [c for c in cols if c["group"] == "matrices"]
    others = list(dict.fromkeys(c["group"] for c in cols if c["group"] != "matrices"))
    head = ["library", "version", "representation", "measured", *[c["short"] for c in matrix],
            *others]
    lines = [f"Measured {doc['created'][:10]} ({'quick' if doc['quick'] else 'full'} checks, "
             f"tier {doc['tier']}; crossval {doc['versions']['crossval']}"
             + (f", commit {short_commit(doc['commit'])}" if doc.get("commit") else "")
             + f"; {doc['machine']['platform']}, {doc['machine']['cpu_count']} CPUs):", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in entries:
        for r in e["representations"]:
            by = {c["name"]: c for c in r["checks"]}
            cells = [e["library"], e["version"], f"`{r['label']}`", r["measured"]]
            cells += [fmt(by[c["name"]]["value"]) + ("" if by[c["name"]]["status"] == "pass"
                                                    else f" ({by[c['name']]['status']})")
                      if c["name"] in by else "-" for c in matrix]
            cells += [_group_summary([c for c in r["checks"] if group_of(c["name"])[0] == g])
                      for g in others]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def summary_table(doc: dict) -> str:
    """The matrix in one row per library (the project README's block): its version, the
    representations measured, how many of the matrix checks pass over them with the worst
    value, and one cell per other group of its default representation (how many pass, grades,
    worst), after :func:`markdown_table`'s provenance line."""
    entries = [e for e in doc["libraries"] if e["status"] == "ran"]
    others = list(dict.fromkeys(c["group"] for c in columns(entries) if c["group"] != "matrices"))
    full = markdown_table(doc).split("\n")
    lines = [full[0], "", "| " + " | ".join(["library", "version", "measured", "matrix checks",
                                              *others]) + " |",
             "|" + "---|" * (4 + len(others))]
    for e in entries:
        reps = e["representations"]
        mat = [c for r in reps for c in r["checks"] if group_of(c["name"])[0] == "matrices"]
        worst = max((c["value"] for c in mat), default=float("nan"))
        passed = sum(c["status"] == "pass" for c in mat)
        cells = [e["library"], e["version"], ", ".join(r["measured"] for r in reps),
                 f"{passed} of {len(mat)} pass, worst {fmt(worst)}"]
        cells += [_group_summary([c for c in reps[0]["checks"] if group_of(c["name"])[0] == g])
                  for g in others]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


#: The generated blocks of crossval/conformance/README.md, between <!-- name --> and
#: <!-- /name -->.
README = Path(__file__).with_name("README.md")


def readme_blocks() -> dict[str, str]:
    """{marker: text}: the recorded matrix (``measured.json``) and install figures."""
    from crossval.conformance import installs
    from crossval.conformance.run import RECORDED

    blocks = {"install-table": installs.install_table()}
    if RECORDED.exists():
        doc = json.loads(RECORDED.read_text())
        blocks["measured-matrix"] = markdown_table(doc)
        blocks["measured-summary"] = summary_table(doc)
    return blocks


def fill_readme(text: str) -> str:
    """``text`` with each generated block replaced by :func:`readme_blocks`' text."""
    for name, block in readme_blocks().items():
        text = re.sub(rf"(<!-- {name} -->\n).*?(<!-- /{name} -->)",
                      lambda m, b=block: m.group(1) + b + m.group(2), text, flags=re.S)
    return text


#: The project's README (in a source checkout): it shows the recorded matrix too.
PROJECT_README = Path(__file__).resolve().parents[2] / "README.md"


if __name__ == "__main__":  # pragma: no cover  (python -m crossval.conformance.page: the READMEs)
    for path in (README, PROJECT_README):
        if path.exists():
            path.write_text(fill_readme(path.read_text()))
