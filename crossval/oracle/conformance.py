"""A conformance report for one checked implementation: ``crossval check ... --html DIR``.

:func:`write_conformance` writes ``DIR/index.html`` (one self-contained page: the main report's
CSS inline, figures as inline SVG with alt text, no network) and ``DIR/conformance.json`` (the
reports as :func:`crossval.grading.tiers.reports_json` gives them, plus the settings the page
shows under ``"conformance"``). The page shows:

* a first screen: the verdict at the chosen tier, the implementation(s), the robot (its name
  and every parameter with its unit), the crossval version and the engine-independent settings
  (reference integrator, sample spacing, horizons, configurations, every bound used);
* a table of every check: status, worst value against its bound, the tier and, for a
  trajectory, its grade and how long each of the four tiers held;
* per trajectory check, the error over time per state group (contact path in shell radii R;
  orientation and pendulum angles, rad; log scale) with the four tier bounds as labelled horizontal lines and
  the checked horizon, and, when the submission's samples are known (``samples``), its contact
  path against the reference's (the main report's path figure);
* for every failed check, its diagnosis: each named likely cause with its residual, or, when
  nothing is recognised, the structure of the error.

The figures follow the report's (:mod:`crossval.families.common.figures`: its helpers are
used, not copied): SI units, legends beside the axes, text kept as text, alt text on every
``<svg>``. The contact-path error is in shell radii
(:func:`crossval.families.scenarios.oracle.trajectory_errors`: every tier is dimensionless);
the path figure's x, y are in metres (the robot's length unit).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
from markupsafe import Markup

from crossval.errors import ParameterError
from crossval.families.common import figures as draw
from crossval.families.common.format import fmt
from crossval.foundations.jsonio import jsonable
from crossval.foundations.params import PAPER, RobotParams
from crossval.grading import reference as ref
from crossval.grading import tiers as grading
from crossval.grading.bounds import tolerance

#: Colour, legend label and unit of each graded state group in the error figure.
GROUP_STYLE = (("path", "contact path |(x, y) - ref| / R", "R"),
               ("orientation", "orientation angle", "rad"),
               ("pendulum", "largest pendulum angle error", "rad"))
#: Line style of each tier's bound, tightest first (grading.TIERS).
TIER_DASHES = ("-", (0, (6, 2)), (0, (3, 2)), (0, (1, 2)))
#: Where an error of exactly 0 is drawn on the log axis (and said so in the legend).
ZERO_FLOOR = 1e-16
#: Bounds listed in the settings (matrix checks and diagnosis), by table name.
SETTINGS_BOUNDS = ("oracle_mass_matrix", "oracle_bias", "oracle_gravity", "oracle_energy",
                   "oracle_constraint", "oracle_diagnosis", "oracle_diagnosis_trajectory")


# -- recording the submission's samples ---------------------------------------------------------
class RecordingImplementation:
    """An implementation wrapped so that what its ``simulate`` returns is kept
    (``samples[f"trajectory:{scenario}"] = {"t", "q"}``) for the contact-path figure; every
    other attribute is the wrapped one's (a missing optional method stays missing)."""

    def __init__(self, impl):
        self._impl = impl
        self.name = getattr(impl, "name", type(impl).__name__)
        self.samples: dict[str, dict] = {}
        if hasattr(impl, "simulate"):
            self.simulate = self._simulate

    def __getattr__(self, attr):
        if attr.startswith("__") or attr == "_impl":
            raise AttributeError(attr)
        return getattr(self._impl, attr)

    def _simulate(self, scenario, t):
        out = self._impl.simulate(scenario, t)
        try:
            q = np.asarray(out, dtype=float)
            if q.ndim == 2 and q.shape[0] == len(t) and q.shape[1] >= 9:
                self.samples[f"trajectory:{scenario}"] = {"t": np.asarray(t, dtype=float),
                                                          "q": q[:, :9].copy()}
        except (TypeError, ValueError):
            pass  # the check itself reports what is wrong with the output
        return out


def samples_from_trajectory_file(path, scenario: str | None = None) -> dict[str, dict]:
    """{"trajectory:<scenario>": {"t", "q"}} from a trajectory CSV (the oracle format; its
    header's scenario when ``scenario`` is None); {} when the file names no scenario."""
    from crossval.oracle.files import file_samples

    return file_samples(path, "trajectory", scenario=scenario)


# -- formatting -----------------------------------------------------------------------------------
def _fmt(v) -> str:
    if isinstance(v, float) and math.isnan(v):
        return "-"
    return fmt(v)


def _seconds(x) -> str:
    return f"{x:.4g} s"


def tier_cells(profile: dict) -> list[dict]:
    """Per tier (tightest first): bound, text ("whole 0-0.5 s", "until 0.12 s", "never") and
    the row class (pass: held over the whole horizon; near: held for part of it; fail: never)."""
    out = []
    for name in grading.TIERS:
        h = profile["tiers"][name]
        if h["whole_horizon"]:
            text, cls = "whole", "pass"
        elif h["left_at_s"] == 0.0:
            text, cls = "never", "fail"
        else:
            text, cls = f"until {_seconds(h['held_until_s'])}", "near"
        out.append({"tier": name, "bound": f"{h['bound']:.0e}", "text": text, "cls": cls,
                    "left_at": None if h["left_at_s"] is None else _seconds(h["left_at_s"])})
    return out


def check_row(c, prefix: str = "") -> dict:
    """One row of the checks table (``prefix``: the report's, keeping anchors unique)."""
    p = c.details.get("profile") or {}
    if c.status == "skip":
        value = bound = "-"
    else:
        rel = "<=" if c.value <= c.tolerance else ">"
        value, bound = _fmt(c.value), f"{rel} {c.tolerance:.0e}"
    return {"name": c.name, "id": prefix + _anchor(c.name), "status": c.status,
            "cls": {"pass": "pass", "fail": "fail", "skip": "near"}[c.status],
            "quantity": c.quantity, "value": value, "bound": bound,
            "tolerance_name": c.tolerance_name, "where": c.where, "note": c.note,
            "tier": p.get("tier", "-"), "grade": p.get("grade"),
            "horizon": _seconds(p["horizon_s"]) if p else "",
            "no_grade": "" if p else ("not graded (no samples compared)"
                                      if c.name.startswith("trajectory:")
                                      else "not graded (a matrix check)"),
            "tiers": tier_cells(p) if p else [], "seconds": f"{c.seconds:.2f}"}


def _anchor(name: str) -> str:
    return "check-" + re.sub(r"[^A-Za-z0-9_-]", "-", name)


def _plain_extras(d: dict) -> list[tuple[str, str]]:
    """The extra fields of a diagnosis entry (not name, text, residual) as (key, text)."""
    out = []
    for k, v in d.items():
        if k in ("name", "text", "residual"):
            continue
        if k == "equivalent":
            v = "; ".join(f"{e.get('name', '?')} (residual {_fmt(e.get('residual'))})"
                          for e in v)
        elif isinstance(v, float):
            v = _fmt(v)
        elif isinstance(v, (list, tuple, np.ndarray)):
            v = ", ".join(str(x) for x in np.asarray(v).ravel().tolist()[:40])
        out.append((str(k), str(v)))
    return out


def _structure_rows(det) -> list[tuple[str, str]]:
    """The error structure (diagnose_search.error_structure / trajectory_structure) as rows."""
    if not isinstance(det, dict):
        return []
    rows = []
    for k, v in det.items():
        if isinstance(v, dict):
            v = "; ".join(f"{kk}: {_compact(vv)}" for kk, vv in v.items())
        else:
            v = _compact(v)
        rows.append((str(k), v))
    return rows


def _compact(v) -> str:
    if isinstance(v, float):
        return _fmt(v)
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_compact(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        text = ", ".join(_compact(x) for x in v[:40])
        return "[" + text + (" ..." if len(v) > 40 else "") + "]"
    return str(v)


def _headline(c) -> str:
    """The check's message without its likely cause (shown below it) or grade (in the table)."""
    if c.status == "skip":
        return f"SKIP {c.name}: {c.note}"
    rel = "<=" if c.value <= c.tolerance else ">"
    return (f"{c.status.upper()} {c.name}: {c.quantity} error {c.value:.3g} {rel} "
            f"{c.tolerance:.0e} ({c.tolerance_name}) at {c.where}")


def failure(c, prefix: str = "", implementation: str = "") -> dict:
    """A failed check's diagnosis: the named likely causes (name, text, residual, extras) or,
    when none is recognised, the error structure; plus the message and per-column errors."""
    diags = [{"name": d.get("name", "?"), "text": d.get("text", ""),
              "residual": _fmt(d.get("residual")), "extras": _plain_extras(d)}
             for d in c.details.get("diagnoses") or []]
    cols = c.details.get("per_column_max_error") or {}
    return {"name": c.name, "id": prefix + _anchor(c.name) + "-diagnosis",
            "implementation": implementation, "message": _headline(c),
            "has_extras": any(d["extras"] for d in diags),
            "note": c.note, "diagnosis": c.diagnosis or "no recognised pattern",
            "diagnoses": diags, "structure": _structure_rows(c.details.get("error_structure")),
            "columns": [(k, _fmt(v)) for k, v in cols.items()]}


# -- figures --------------------------------------------------------------------------------------
def error_figure(profile: dict, title: str = "") -> str:
    """The error over time per state group (log scale), the four tier bounds as labelled
    horizontal lines (a ring where the error first leaves each), the checked horizon and the
    first divergence at the chosen tier."""
    from matplotlib.lines import Line2D

    plt = draw.pyplot()
    fig, ax = plt.subplots(figsize=(draw.WIDTH, 2.7))
    s = profile["series"]
    t = np.asarray(s["t"], dtype=float)
    zeros = False
    finite_max = ZERO_FLOOR
    for k, (group, label, unit) in enumerate(GROUP_STYLE):
        y = draw.array(s.get(group, [None] * len(t)))
        zeros = zeros or bool(np.any(y == 0))
        if np.any(np.isfinite(y)):
            finite_max = max(finite_max, float(np.nanmax(y)))
        ax.plot(t, np.where(y > 0, y, np.where(y == 0, ZERO_FLOOR, np.nan)),
                color=draw.COORD_COLOURS[k], lw=1.3, label=f"{label} ({unit})",
                drawstyle="steps-post" if len(t) < 3 else "default")
    handles = ax.get_legend_handles_labels()[0]
    for k, name in enumerate(grading.TIERS):
        h = profile["tiers"][name]
        ax.axhline(h["bound"], color="#444444", lw=0.9, ls=TIER_DASHES[k])
        handles.append(Line2D([], [], color="#444444", lw=0.9, ls=TIER_DASHES[k],
                              label=f"tier {name}: {h['bound']:.0e}"))
        if h["left_at_s"] is not None:
            ax.plot(h["left_at_s"], h["bound"], "o", mfc="none", mec="#444444", ms=5)
    if any(profile["tiers"][n]["left_at_s"] is not None for n in grading.TIERS):
        handles.append(Line2D([], [], marker="o", mfc="none", mec="#444444", ls="none", ms=5,
                              label="error first above a tier"))
    horizon = float(profile["horizon_s"])
    ax.axvline(horizon, color="k", lw=1.0)
    handles.append(Line2D([], [], color="k", lw=1.0,
                          label=f"checked horizon: {horizon:.4g} s"))
    first = profile.get("first_divergence_s")
    if first is not None:
        ax.axvline(first, color="#d55e00", lw=1.0, ls=(0, (2, 2)))
        handles.append(Line2D([], [], color="#d55e00", lw=1.0, ls=(0, (2, 2)),
                              label=f"first above tier {profile['tier']}: {first:.4g} s"))
    if zeros:
        handles.append(Line2D([], [], ls="none", label=f"(error 0 drawn at {ZERO_FLOOR:.0e})"))
    ax.set_yscale("log")
    lo = min(ZERO_FLOOR, tolerance("oracle_tier_exact").bound) / 3
    ax.set_ylim(lo, max(3 * finite_max, 3 * tolerance("oracle_tier_qualitative").bound))
    ax.set_xlim(0.0, horizon * 1.02 if horizon > 0 else 1.0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("error (R; rad)")
    if title:
        ax.set_title(title)
    draw.legend(ax, handles)
    return draw.to_svg(fig, f"Error against the reference over time{' of ' + title if title else ''}"
                            ": contact path in shell radii, orientation and pendulum angles in "
                            "radians, log scale, with the four tier bounds as horizontal lines "
                            "and the checked horizon as a vertical line.")


def path_figure(sample: dict, reference_t, reference_q, impl_name: str = "submission") -> str:
    """The submission's contact path against the reference's (the main report's figure)."""
    series = {"reference": {"t": list(map(float, reference_t)), "q": np.asarray(reference_q)},
              impl_name: {"t": list(map(float, sample["t"])), "q": np.asarray(sample["q"])}}
    engines = {"reference": {"color": "#000000", "linestyle": "-"},
               impl_name: {"color": "#d55e00", "linestyle": "--"}}
    return draw.path_figure(series, engines)


def _trajectory_section(c, report, params, samples, prefix: str = "") -> dict:
    p = c.details["profile"]
    scenario = c.name.split(":", 1)[1]
    title = f"{report.implementation}: {c.name}"
    out = {"name": c.name, "implementation": report.implementation,
           "id": prefix + _anchor(c.name) + "-figures", "status": c.status,
           "summary": grading.summary(p), "error_svg": Markup(error_figure(p, title)),
           "path_svg": None, "path_note": "", "facts": _profile_facts(p)}
    sample = _sample_of(samples, report.implementation, c.name)
    if sample is None:
        out["path_note"] = ("the submission's samples were not given: no contact-path figure "
                            "(crossval check --html records them for --trajectory and --impl)")
        return out
    traj, _ = ref.scenario_reference(scenario, report.quick, params)
    h = float(p["horizon_s"])
    k = max(2, int(np.searchsorted(traj.t, h + 1e-9, side="right")))
    ts = np.asarray(sample["t"], dtype=float)
    m = max(2, int(np.searchsorted(ts, h + 1e-9, side="right")))
    q = np.asarray(sample["q"], dtype=float)[:m]
    if not np.all(np.isfinite(q[:, 3:5])):
        out["path_note"] = "the submission's contact path is not finite: not drawn"
        return out
    out["path_svg"] = Markup(path_figure({"t": ts[:m], "q": q}, traj.t[:k], traj.q[:k]))
    return out


def _sample_of(samples, implementation: str, name: str):
    """``samples[name]`` or, for several implementations, ``samples[implementation][name]``."""
    samples = samples or {}
    inner = samples.get(implementation)
    if isinstance(inner, dict) and name in inner:
        return inner[name]
    return samples.get(name)


def _profile_facts(p: dict) -> list[tuple[str, str]]:
    facts = [("grade", p["grade"]), ("pass/fail tier", f"{p['tier']} ({p['bound']:.0e})"),
             ("checked", f"0-{_seconds(p['horizon_s'])}, {p['n_samples']} samples"),
             ("first above the chosen tier", "none" if p["first_divergence_s"] is None
              else _seconds(p["first_divergence_s"]))]
    facts += [(f"max {g} error", _fmt(v)) for g, v in p.get("groups", {}).items()]
    slip = p.get("slip") or {}
    if "max_speed" in slip:
        facts.append(("slip speed |A(q) qd|", f"{_fmt(slip['max_speed'])} m/s at "
                      f"{_seconds(slip['at_s'])} ({_fmt(slip['relative'])} of the rolling "
                      f"speed; qd from {slip['qd_source']})"))
    lift = p.get("lift_off") or {}
    if lift:
        text = ("none" if lift.get("reference_s") is None else _seconds(lift["reference_s"]))
        text = f"reference {text}"
        if lift.get("source") != "reference":
            sub = lift.get("submission_s")
            text += f"; submission ({lift['source']}) " + ("none" if sub is None else
                                                            _seconds(sub))
        facts.append(("lift-off", text))
    return facts


# -- the page -------------------------------------------------------------------------------------
def _robot_rows(params: RobotParams) -> list[tuple[str, str, str, str]]:
    from crossval.report.builder import PARAM_INFO

    rows = []
    for k, v in params.as_dict().items():
        unit, meaning = PARAM_INFO.get(k, ("", ""))
        rows.append((k, _fmt(v) if isinstance(v, float) else str(v), unit, meaning))
    return rows


def settings(reports, params: RobotParams, tier: str) -> dict:
    """The engine-independent settings of the checks (what the page's first screen lists and
    conformance.json holds under ``"conformance"``)."""
    from crossval import __version__, lagrangian
    from crossval.oracle.checks import DATA_VERSION

    quick = any(r.quick for r in reports)
    n_conf = sorted({c.details["n_configurations"] for r in reports for c in r.checks
                     if "n_configurations" in c.details})
    return {
        "crossval_version": __version__, "data_version": DATA_VERSION, "tier": tier,
        "tier_bounds": grading.tier_bounds(), "quick": quick, "robot": params.as_dict(),
        "reference": (f"crossval.lagrangian (DOP853, rtol {lagrangian.DEFAULT_RTOL:g}, atol "
                      f"{lagrangian.DEFAULT_ATOL:g}), evaluated at the checked times"),
        "sample_spacing_s": ref.SAMPLE_DT,
        "horizon": (f"quick: at most {ref.QUICK_HORIZON:g} s" if quick else "each scenario's "
                    "whole horizon") + ", ending before the reference's normal force falls "
                    "below 0.1 weight",
        "configurations": n_conf,
        "bounds": {n: tolerance(n).bound for n in SETTINGS_BOUNDS},
    }


def context(reports, params: RobotParams, tier: str, samples=None) -> dict:
    """Everything the page shows (the template only places it)."""
    from crossval.report.builder import _env

    checks = [c for r in reports for c in r.checks]
    counts = {s: sum(c.status == s for c in checks) for s in ("pass", "fail", "skip")}
    ok = all(r.passed for r in reports)
    st = settings(reports, params, tier)
    prefixes = [f"r{i}-" for i in range(len(reports))]
    trajectories = [_trajectory_section(c, r, params, samples, pre)
                    for r, pre in zip(reports, prefixes) for c in r.checks
                    if c.details.get("profile")]
    env = _env()
    main = env.loader.get_source(env, "report.html.j2")[0]
    css = re.search(r"<style>(.*?)</style>", main, flags=re.S)
    names = list(dict.fromkeys(r.implementation for r in reports))
    return {
        "title": f"crossval conformance report: {', '.join(names)}",
        "main_css": Markup(css.group(1) if css else ""),
        "ok": ok, "verdict": "PASS" if ok else "FAIL", "tier": tier,
        "tier_bound": f"{grading.tier_bounds()[tier]:.0e}", "counts": counts,
        "implementations": [{"name": r.implementation, "quick": r.quick, "passed": r.passed,
                             "n": len(r.checks), "id": pre + "checks",
                             "rows": [check_row(c, pre) for c in r.checks]}
                            for r, pre in zip(reports, prefixes)],
        "robot_name": params.name, "robot_rows": _robot_rows(params), "settings": st,
        "tier_rows": [(n, f"{b:.0e}", tolerance(f"oracle_tier_{n}").reason)
                      for n, b in grading.tier_bounds().items()],
        "bound_rows": [(n, f"{b:.0e}") for n, b in st["bounds"].items()],
        "tiers": list(grading.TIERS), "trajectories": trajectories,
        "failures": [failure(c, pre, r.implementation) for r, pre in zip(reports, prefixes)
                     for c in r.checks if c.status == "fail"],
    }


def build_html(reports, params: RobotParams = PAPER, tier: str | None = None,
               samples=None) -> str:
    from crossval.report.builder import _env

    return _env().get_template("conformance.html.j2").render(
        **context(reports, params, grading.tier_name(tier), samples))


def conformance_json(reports, params: RobotParams = PAPER, tier: str | None = None) -> str:
    """:func:`crossval.grading.tiers.reports_json`'s document plus ``"conformance"``: the
    settings of :func:`settings`."""
    doc = json.loads(grading.reports_json(reports))
    doc["conformance"] = jsonable(settings(reports, params, grading.tier_name(tier)))
    return json.dumps(doc, indent=1, allow_nan=False) + "\n"


def write_conformance(reports, directory, *, params: RobotParams = PAPER,
                      tier: str | None = None, samples: dict | None = None) -> Path:
    """Write DIR/index.html and DIR/conformance.json (both or neither: written to temporary
    files beside them, then renamed); returns the page's path.

    Args:
        reports: the :class:`crossval.oracle.checks.Report` of each input checked.
        params: the robot they were checked against.
        tier: the pass/fail tier the trajectory checks were judged at (None: "exact"); a
            trajectory check judged at another tier is a ParameterError.
        samples: {"trajectory:<scenario>": {"t": (n,), "q": (n, 9)}}, the submission's samples
            (:class:`RecordingImplementation`, :func:`samples_from_trajectory_file`), for the
            contact-path figures, or {implementation: {...}} per report when several reports
            have the same check; without them the page says it has none.
    """
    from crossval.report.files import write_atomically

    tier = grading.tier_name(tier)
    reports = list(reports)
    if not reports:
        raise ParameterError("conformance report: no report to write")
    for r in reports:
        for c in r.checks:
            p = c.details.get("profile")
            if p and p["tier"] != tier:
                raise ParameterError(f"conformance report: {c.name} was judged at tier "
                                     f"{p['tier']!r}, the report is for tier {tier!r}")
    out = Path(directory)
    html = build_html(reports, params, tier, samples)
    text = conformance_json(reports, params, tier)
    json_path, html_path = out / "conformance.json", out / "index.html"
    write_atomically({json_path: text, html_path: html})
    return html_path
