"""Builds the one-file HTML report from a results dict, and writes both files atomically.

Everything shown is computed here (rows, formatted numbers, figures); the templates only place
it. The page needs no network: figures are inline SVG, data is inline JSON, scripts are inline.
"""

from __future__ import annotations

import json
import os
import tempfile
from importlib import resources
from pathlib import Path

import jinja2
from markupsafe import Markup

from crossval.report import figures
from crossval.studies.table1 import cells as table1_cells
from crossval.studies.table1 import format_table as table1_format

SECTIONS = ("summary", "robot", "matrices", "scenarios", "table1", "findings", "mutations",
            "animation", "provenance")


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


def context(results: dict) -> dict:
    """Everything the templates show, computed from the results."""
    engines = results["engines"]
    scen = []
    for name, out in results["scenarios"].items():
        series = out["series"]
        checks = [r for r in _check_rows(results) if r["where"].startswith(name + ",") or r["where"] == name]
        scen.append({
            "name": name, "t_end": _fmt(out["t_end"]), "wall_time": _fmt(out["wall_time_s"]),
            "path_svg": Markup(figures.path_figure(series, engines)),
            "states_svg": Markup(figures.states_figure(series, engines)),
            "energy_svg": Markup(figures.energy_figure(series, engines)),
            "error_svg": Markup(figures.error_figure(series, engines)),
            "contact_svg": Markup(figures.contact_figure(series, engines)),
            "lift_off": {k: _fmt(v.get("lift_off_time")) for k, v in series.items()},
            "friction_ratio_max": _fmt(out.get("friction_ratio_max")),
            "checks": checks,
        })
    mat = results["matrices"]
    mat_rows = [{"engine": c["engine"], "quantity": c["quantity"], "value": _fmt(c["value"]),
                 "bound": _fmt(c["bound"]), "severity": c["severity"], "where": c["where"]}
                for c in results["checks"] if c["area"] == "matrices"]
    summary = results["summary"]
    table = results.get("table1")
    return {
        "title": "crossval report: four-pendulum spherical robot",
        "ok": summary["ok"],
        "summary_areas": [{"area": a, **v} for a, v in summary["areas"].items()],
        "summary_total": summary["total"],
        "engines": [{"name": k, "kind": v.get("kind", "-"), "ran": v["ran"], "reason": v["reason"],
                     "notes": "; ".join(v.get("notes", []))} for k, v in engines.items()],
        "engines_missing": summary.get("engines_missing", {}),
        "checks": _check_rows(results),
        "params": [{"name": k, "value": _fmt(v)} for k, v in results["params"].items()],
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
        "heatmap_svg": Markup(figures.heatmap_figure(mat["entrywise_max_abs"])) if mat["entrywise_max_abs"] else "",
        "literal": {k: f"{v:.1%}" for k, v in mat["paper_literal_min_rel"].items()},
        "scenarios": scen,
        "table1_rows": table1_cells(table) if table else [],
        "table1_text": table1_format(table) if table else "",
        "findings": [{"title": f["title"], "verdict": f["verdict"], "evidence": f["evidence"], "id": f["id"]}
                     for f in results["findings"]],
        "mutations": [{"name": m["name"], "description": m["description"],
                       "caught": "caught" if m["caught"] else ("NOT RUN: " + m["skipped"]
                                                               if m.get("skipped") else "MISSED"),
                       "first": (m["failing"] or ["-"])[0], "n_failing": len(m["failing"]),
                       "checks_run": m["checks_run"]} for m in results["mutations"]],
        "checking_mutation": results.get("checking_code_mutation"),
        "animation_json": _json_script(next((o["animation"] for o in results["scenarios"].values()
                                             if "animation" in o), None)),
        "timings": {k: f"{v:.1f} s" for k, v in results["timings_s"].items()},
        "sweep": _sweep(results.get("sweep")),
        "sections": SECTIONS + (("sweep",) if results.get("sweep") else ()),
    }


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


def build_html(results: dict) -> str:
    return _env().get_template("report.html.j2").render(**context(results))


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


def write_outputs(results: dict, out_dir: Path) -> tuple[Path, Path]:
    """Write results.json and index.html safely: render, write both to temporary files beside
    them, then rename them over the old ones. A failure or an interrupt before the renames leaves
    the previous report and JSON untouched and no temporary file behind; readers never see a
    half-written file."""
    out_dir = Path(out_dir)
    html = build_html(results)
    text = json.dumps(finite(results), indent=1, allow_nan=False, default=_json_default) + "\n"
    json_path, html_path = out_dir / "results.json", out_dir / "index.html"
    temps: list[str] = []
    try:
        temps.append(_write_temp(json_path, text))
        temps.append(_write_temp(html_path, html))
        os.replace(temps[0], json_path)
        os.replace(temps[1], html_path)
    except BaseException:
        for t in temps:
            _remove(t)
        raise
    return json_path, html_path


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
