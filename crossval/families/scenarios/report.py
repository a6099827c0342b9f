"""The scenario trajectories family's report part: a section per scenario (its set-up, compared
window, figures and checks), the first screen's lift-off table and the scenarios not run, the
trajectory quantities of the agreement table, the findings' links to the scenarios they name,
and the scenarios' animation frames.

A scenario's output (``results["scenarios"][name]``): ``series`` {model: series} (see
:mod:`crossval.families.scenarios.figures`), ``setup`` (``q0``, ``qd0`` in rad and m, rad/s
and m/s; ``tau`` in N m; ``b_motor``, ``b_roll``; ``weight`` in N; ``description``,
``paper_ref``), ``t_end`` and ``wall_time_s`` in s, ``friction_ratio_max``, ``animation``.
``crossval run`` draws a scenario's figures in its worker (:func:`scenario_svgs`) and hands them
to the report under the scenario's name; the report draws those not given.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from markupsafe import Markup

from crossval.errors import DataFileError
from crossval.families.base import ReportPart, ReportSummary
from crossval.families.common import figures as draw
from crossval.families.common.figures import render
from crossval.families.common.format import check_rows, fmt
from crossval.families.scenarios import figures

#: The names of the nine coordinates, in the order of ``q``.
COORDS = ("phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4")
#: The keys of a scenario's figures in its part of the section, in the order of
#: :func:`scenario_figures`' jobs.
SCENARIO_FIGURES = ("error_svg", "states_svg", "energy_svg", "contact_svg", "path_svg")
#: Units of the coordinates' values and rates (the order of ``q``).
UNITS = ("rad", "rad", "rad", "m", "m", "rad", "rad", "rad", "rad")


#: The recorded convergence study the section draws (``python benchmarks/convergence.py`` writes
#: it; absent from a copy without the repository's benchmarks/ folder).
CONVERGENCE_RECORD = Path(__file__).resolve().parents[3] / "benchmarks" / "convergence.json"
#: The key of ``svgs`` for the convergence figure.
CONVERGENCE_SVG = "(convergence figure)"


def convergence_study(path: Path | None = None) -> dict | None:
    """The recorded convergence study (None when there is no record); DataFileError naming the
    file and what is wrong when it is not one."""
    path = CONVERGENCE_RECORD if path is None else Path(path)
    if not path.is_file():
        return None
    try:
        study = json.loads(path.read_text())
        for s in study["scenarios"].values():
            for r in s["runs"]:
                if not len(r["dt_s"]) == len(r["error_m"]) > 1:
                    raise ValueError(f"run {r['engine']} {r['setting']}: dt_s and error_m "
                                     "differ in length or have fewer than two points")
        missing = [k for k in ("date", "versions", "machine") if k not in study]
        if missing:
            raise KeyError(", ".join(missing))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DataFileError(f"{path}: not a convergence study ({type(exc).__name__}: {exc})") \
            from None
    return study


def convergence_part(study: dict | None, svg: str) -> dict | None:
    """The convergence subsection: the figure, the fitted order of every run in every scenario
    (a table), and the record's date, command, machine and versions."""
    if study is None:
        return None
    scenarios = list(study["scenarios"])
    runs = {figures.run_label(r): {} for s in study["scenarios"].values() for r in s["runs"]}
    for name, s in study["scenarios"].items():
        for r in s["runs"]:
            runs[figures.run_label(r)][name] = (f"{r['order']:.2f}", fmt(r["error_m"][-1]),
                                                fmt(r["dt_s"][-1]))
    m = study.get("machine", {})
    return {"svg": Markup(svg), "date": study["date"], "command": study.get("command", "").strip(),
            "machine": f"{m.get('cpu', '?')}, {m.get('cpu_count', '?')} cores, "
                       f"{m.get('platform', '?')}",
            "versions": ", ".join(f"{k} {v}" for k, v in study["versions"].items()),
            "scenarios": scenarios,
            "rows": [{"run": k, "cells": [v.get(n, ("-", "-", "-")) for n in scenarios]}
                     for k, v in runs.items()]}


def scenario_of(where: str, names) -> str | None:
    """The scenario among ``names`` that heads a check's ``where`` ("name, ..."), else None."""
    head = where.split(",", 1)[0]
    return head if head in names else None


def windows(results: dict, name: str, series: dict) -> dict:
    """The compared window of each model in a scenario: the end of its checks' horizon."""
    horizon: dict[str, float | None] = {e: None for e in series}
    for c in results["checks"]:
        h = c.get("details", {}).get("horizon")
        if h is None or scenario_of(c["where"], [name]) is None or c["engine"] not in horizon:
            continue
        horizon[c["engine"]] = h if horizon[c["engine"]] is None else min(h, horizon[c["engine"]])
    return {"t_end": results["scenarios"][name]["t_end"], "horizon": horizon}


def window_text(window: dict) -> str:
    """The compared window in words: the whole horizon, or where each model's ends early."""
    cut = {e: h for e, h in window["horizon"].items() if h is not None and h < window["t_end"]}
    whole = f"0-{fmt(window['t_end'])} s"
    if not cut:
        return f"every model is compared over the whole horizon, {whole}"
    ends = ", ".join(f"{e} to {fmt(h)} s" for e, h in cut.items())
    return (f"compared over {whole} except {ends} (after lift-off or once the contact is "
            "unsafe; shaded)")


def setup_text(setup: dict | None) -> str:
    """A scenario's start, initial rates, torques and damping in one sentence ("" without)."""
    if not setup:
        return ""
    q0 = ", ".join(f"{c} = {fmt(float(v))}" for c, v in zip(COORDS, setup["q0"]))
    nz = [(c, v) for c, v in zip(COORDS, setup["qd0"]) if v]
    qd0 = ", ".join(f"d{c}/dt = {fmt(float(v))}" for c, v in nz) or "at rest"
    tau = setup["tau"]
    torques = ("no motor torque" if not any(tau) else
               "constant torques " + ", ".join(f"tau{i + 1} = {fmt(float(v))} N m"
                                              for i, v in enumerate(tau) if v))
    damping = ("no damping" if not (setup["b_motor"] or setup["b_roll"]) else
               f"damping b_motor = {fmt(setup['b_motor'])}, b_roll = {fmt(setup['b_roll'])}")
    return f"Start: {q0} (rad, m); initial rates: {qd0} (rad/s, m/s); {torques}; {damping}."


def setup_table(setup: dict | None) -> dict | None:
    """A scenario's start as tables: per coordinate (with its unit) the initial value and rate;
    the motor torques (N m) and the damping (each with its unit). None without a setup."""
    if not setup:
        return None
    return {"coords": [f"{c} ({u})" for c, u in zip(COORDS, UNITS)],
            "q0": [fmt(float(v)) for v in setup["q0"]],
            "qd0": [fmt(float(v)) for v in setup["qd0"]],
            "rates": [f"d{c}/dt ({u}/s)" for c, u in zip(COORDS, UNITS)],
            "tau": [fmt(float(v)) for v in setup["tau"]],
            "damping": [("b_motor", fmt(setup["b_motor"]), "N m s/rad"),
                        ("b_roll", fmt(setup["b_roll"]), "N s/m")]}


def cut_text(window: dict, series: dict) -> str:
    """Where the time axes end, in words ("" for the whole horizon; draw.shown_until)."""
    t_show = draw.shown_until(window, series)
    if t_show is None or t_show >= window["t_end"]:
        return ""
    return (f" Time axes drawn to {fmt(t_show)} s of 0-{fmt(window['t_end'])} s: the last "
            f"compared instant or lift-off, then {draw.TAIL_FRACTION:.0%} of the axis (the rest "
            "of the horizon, after lift-off, is in results.json and the animation).")


def scenario_figures(results: dict, name: str, out: dict, engines: dict) -> list[tuple]:
    """The (figure function, args) jobs of a scenario's figures, in SCENARIO_FIGURES' order."""
    series = out["series"]
    window = windows(results, name, series)
    setup = out.get("setup")
    weight = setup["weight"] if setup else None
    args = (series, engines, window)
    return [(figures.error_figure, args), (figures.states_figure, args),
            (figures.energy_figure, args), (figures.contact_figure, (*args, weight)),
            (draw.path_figure, args)]


def scenario_svgs(name: str, out: dict, engines: dict) -> list[str]:
    """A scenario's figures (SCENARIO_FIGURES' order), drawn here from its job's own output
    (series, setup, t_end and its checks, ``out["results"]``, which are the results' checks of
    that scenario): what the report would draw for it. ``crossval run`` calls this in the
    scenario's worker process, beside the other jobs, and hands the figures to the report."""
    own = {"checks": out["results"], "scenarios": {name: out}}
    return [fn(*args) for fn, args in scenario_figures(own, name, out, engines)]


def lift_off_rows(results: dict) -> dict:
    """Lift-off time of every model in every scenario ("-": none within the horizon)."""
    engines = [e for e in results["engines"]
               if any(e in out["series"] for out in results["scenarios"].values())]
    rows = [{"scenario": name, "t_end": fmt(out["t_end"]),
             "times": [fmt(out["series"][e].get("lift_off_time")) if e in out["series"]
                       else "not run" for e in engines]}
            for name, out in results["scenarios"].items()]
    return {"engines": engines, "rows": rows}


def scenario(results: dict, name: str, out: dict, svgs: list[str]) -> dict:
    """A scenario's part of the section; ``svgs``: its figures (in SCENARIO_FIGURES' order)."""
    series = out["series"]
    window = windows(results, name, series)
    setup = out.get("setup")
    checks = [r for r in check_rows(results)
              if r["where"].startswith(name + ",") or r["where"] == name]
    models = ", ".join(series)
    w = window_text(window)
    cut = cut_text(window, series)
    return {
        "name": name, "t_end": fmt(out["t_end"]), "wall_time": fmt(out["wall_time_s"]),
        "description": setup["description"] if setup else "",
        "paper_ref": setup["paper_ref"] if setup else "",
        "setup": setup_text(setup), "setup_table": setup_table(setup), "window": w,
        "cut": cut,
        **{key: Markup(svg) for key, svg in zip(SCENARIO_FIGURES, svgs)},
        "captions": {
            "path": f"Path of the contact point ({models}); each engine's against the "
                    "Lagrangian's, " + ("the whole horizon drawn." if not cut else
                                        "faded after the first compared window ends, the axes "
                                        "zoomed to the part the time axes show."),
            "states": f"The nine coordinates against time, one panel each, every model "
                      f"overlaid; {w}.{cut}",
            "energy": "Energy change E - E0 and the motors' work W; below, the balance error "
                      f"|E - E0 - W| that the energy_drift check bounds; {w}.{cut}",
            "error": "Distance of each engine's contact point from the Lagrangian's (the "
                     f"contact_path check); {w}.{cut}",
            "contact": "Ground normal force, on the Lagrangian's scale (a contact engine's bounce "
                       "beyond it is marked at the edge with its value; the reference lifts off "
                       "where it reaches 0) and the contact engines' slip speed (the slip "
                       f"check); {w}.{cut}",
        },
        "lift_off": {k: fmt(v.get("lift_off_time")) for k, v in series.items()},
        "friction_ratio_max": fmt(out.get("friction_ratio_max")),
        "checks": checks,
    }


class ScenariosReport(ReportPart):
    anchor = "scenarios"
    title = "Scenarios"
    template = "scenarios.html.j2"
    summary_template = "scenarios_summary.html.j2"
    agreement = ("trajectory_state", "contact_path", "orientation", "slip", "penetration",
                 "energy_drift", "constraint_residual", "lift_off_time")

    def figures(self, results: dict, svgs: dict) -> dict:
        jobs = {name: scenario_figures(results, name, out, results["engines"])
                for name, out in results.get("scenarios", {}).items() if name not in svgs}
        study = convergence_study() if "scenarios" in results else None
        if study is not None and CONVERGENCE_SVG not in svgs:
            jobs[CONVERGENCE_SVG] = [(figures.convergence_figure, (study, results["engines"]))]
        return jobs

    def section(self, results: dict, svgs: dict | None = None) -> dict | None:
        """{"scenarios": each scenario's part (:func:`scenario`)}; ``svgs``: {name: its
        figures} (those not given drawn here)."""
        if "scenarios" not in results:
            return None
        svgs = {**(svgs or {}), **self._draw(results, svgs or {})}
        conv = svgs.get(CONVERGENCE_SVG)
        return {"scenarios": [scenario(results, name, out, svgs[name])
                              for name, out in results["scenarios"].items()],
                "convergence": convergence_part(convergence_study(), conv[0]) if conv else None}

    def _draw(self, results: dict, svgs: dict) -> dict:
        """{key: its figures} of the figures ``svgs`` lacks (:meth:`figures`), drawn at once."""
        jobs = self.figures(results, svgs)
        drawn = render([job for js in jobs.values() for job in js])
        out = {}
        for key, js in jobs.items():
            out[key], drawn = drawn[:len(js)], drawn[len(js):]
        return out

    def summary(self, results: dict) -> ReportSummary:
        """The scenarios not run, the quick run's horizons and scenarios, the lift-off table."""
        if "scenarios" not in results:
            return ReportSummary()
        return ReportSummary(
            not_run=results["summary"].get("scenarios_not_run", {}),
            quick=Markup("1-s horizons, the paper's three scenarios unless "
                         "<code>--scenarios</code> names others"),
            data={"lift_off_table": lift_off_rows(results)})

    def links(self, finding: dict, results: dict) -> list[tuple[str, str]]:
        """The scenarios a finding's evidence or figures name (as a whole word)."""
        text = json.dumps(finding.get("figures", {})) + " " + finding.get("evidence", "")
        return [(f"scenario {s}", f"#scenario-{s}") for s in results.get("scenarios", {})
                if re.search(rf"(?<![A-Za-z0-9_]){re.escape(s)}(?![A-Za-z0-9_])", text)]

    def frames(self, results: dict) -> dict:
        """Every scenario's frames, each model's (older results hold the reference's only, as
        ``centre`` and ``bobs``)."""
        out = {}
        for name, s in results.get("scenarios", {}).items():
            a = s.get("animation")
            if not a:
                continue
            models = a.get("models") or {a.get("source", "reference"): {"centre": a["centre"],
                                                                        "bobs": a["bobs"]}}
            out[name] = {"t": a["t"], "R": a["R"], "source": a.get("source", ""),
                         "models": models}
        return out


PART = ScenariosReport()
