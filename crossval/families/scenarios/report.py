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

from markupsafe import Markup

from crossval.families.base import ReportPart, ReportSummary
from crossval.families.common import figures as draw
from crossval.families.common.figures import render
from crossval.families.common.format import check_rows, fmt
from crossval.families.scenarios import figures

#: The names of the nine coordinates, in the order of ``q``.
COORDS = ("phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4")
#: The keys of a scenario's figures in its part of the section, in the order of
#: :func:`scenario_figures`' jobs.
SCENARIO_FIGURES = ("path_svg", "states_svg", "energy_svg", "error_svg", "contact_svg")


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


def scenario_figures(results: dict, name: str, out: dict, engines: dict) -> list[tuple]:
    """The (figure function, args) jobs of a scenario's figures, in SCENARIO_FIGURES' order."""
    series = out["series"]
    window = windows(results, name, series)
    setup = out.get("setup")
    weight = setup["weight"] if setup else None
    args = (series, engines, window)
    return [(draw.path_figure, args), (figures.states_figure, args),
            (figures.energy_figure, args), (figures.error_figure, args),
            (figures.contact_figure, (*args, weight))]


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
    return {
        "name": name, "t_end": fmt(out["t_end"]), "wall_time": fmt(out["wall_time_s"]),
        "description": setup["description"] if setup else "",
        "paper_ref": setup["paper_ref"] if setup else "",
        "setup": setup_text(setup), "window": w,
        **{key: Markup(svg) for key, svg in zip(SCENARIO_FIGURES, svgs)},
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
        return {name: scenario_figures(results, name, out, results["engines"])
                for name, out in results.get("scenarios", {}).items() if name not in svgs}

    def section(self, results: dict, svgs: dict | None = None) -> dict | None:
        """{"scenarios": each scenario's part (:func:`scenario`)}; ``svgs``: {name: its
        figures} (those not given drawn here)."""
        if "scenarios" not in results:
            return None
        svgs = {**(svgs or {}), **self._draw(results, svgs or {})}
        return {"scenarios": [scenario(results, name, out, svgs[name])
                              for name, out in results["scenarios"].items()]}

    def _draw(self, results: dict, svgs: dict) -> dict:
        """{name: its figures} of the scenarios whose figures ``svgs`` lacks, drawn at once."""
        jobs = self.figures(results, svgs)
        drawn = render([job for js in jobs.values() for job in js])
        n = len(SCENARIO_FIGURES)
        return {name: drawn[n * k:n * k + n] for k, name in enumerate(jobs)}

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
