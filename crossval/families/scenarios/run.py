"""``crossval run``'s scenarios: every named scenario (crossval/foundations/scenarios.py) on the
reference and every engine, one pool job per scenario, against the reference's trajectory
(trajectory, energy, contact and lift-off checks of :func:`crossval.checks.pipeline.run_scenario`),
with the plot data, the animation frames and, when the report is drawn, its figures."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from crossval import lagrangian
from crossval.checks import metrics
from crossval.checks.pipeline import run_scenario
from crossval.checks.results import CheckResult
from crossval.checks.trajectories import MIN_NORMAL_FRACTION
from crossval.engines import reference_engine
from crossval.errors import ParameterError
from crossval.families.base import Collected, Job, Plan, RunContext, RunPart
from crossval.families.common.loaded import engine_table, worker_engine
from crossval.foundations.conventions import euler_zxz_to_matrix
from crossval.foundations.params import RobotParams, bob_positions
from crossval.foundations.scenarios import SCENARIOS, get_scenario

#: Samples kept per trajectory in results.json (for the figures).
PLOT_SAMPLES = 201
#: ``--quick`` caps each horizon at QUICK_T_END s, sampled QUICK_SAMPLES times (else SAMPLES).
QUICK_T_END, QUICK_SAMPLES, SAMPLES = 1.0, 101, 501


def _downsample(n: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, PLOT_SAMPLES)).round().astype(int))


def series(traj, ref, params, lift_off_by: str = "normal_force") -> dict:
    """Plot data of one trajectory (downsampled), errors against the reference."""
    idx = _downsample(len(traj.t))
    err = metrics.error_vs_time(traj, ref)
    return {
        "t": traj.t[idx].tolist(),
        "q": traj.q[idx].tolist(),
        "energy_minus_e0": (traj.energy - traj.energy[0])[idx].tolist(),
        "work": traj.work[idx].tolist(),
        "path_error": err[idx].tolist(),
        "normal_force": [None if not math.isfinite(v) else v for v in traj.normal_force[idx]],
        "slip": traj.constraint_residual[idx].tolist(),
        "height_minus_r": (traj.height - params.R)[idx].tolist(),
        "lift_off_time": metrics.lift_off_time(traj, params, lift_off_by),
        "settings": traj.settings,
        "wall_time_s": traj.meta.get("wall_time_s"),
    }


def _frames(traj, params, idx) -> dict:
    centre, bobs = [], []
    for k in idx:
        q = traj.q[k]
        c = np.array([q[3], q[4], params.R])
        W = euler_zxz_to_matrix(*q[:3])
        centre.append(np.round(c, 5).tolist())
        bobs.append(np.round(c + bob_positions(params, q[5:]) @ W.T, 5).tolist())
    return {"centre": centre, "bobs": bobs}


def animation_frames(ref, params, trajectories: dict | None = None, n: int = 120) -> dict:
    """World positions (m, 5 decimals) of the centre and the four bobs at up to n samples of
    the reference and of each engine's trajectory (same sample grid), for the report's canvas."""
    idx = np.unique(np.linspace(0, len(ref.t) - 1, min(n, len(ref.t))).round().astype(int))
    models = {reference_engine(): _frames(ref, params, idx)}
    for name, tr in (trajectories or {}).items():
        if len(tr.t) == len(ref.t):
            models[name] = _frames(tr, params, idx)
    return {"scenario": ref.scenario, "source": ref.source, "t": ref.t[idx].tolist(),
            "R": params.R, "models": models}


def checkable_scenarios(names, params: RobotParams) -> tuple[tuple[str, ...], dict[str, str]]:
    """(scenarios whose exact reference starts in contact, {other: why}): a scenario whose
    normal force is below MIN_NORMAL_FRACTION of the weight at t = 0 for this robot (its
    torques and speeds are the paper robot's) has no sample to compare; it is named in the
    results and the report, never counted as a pass."""
    kept, not_run = [], {}
    weight = params.total_mass * params.g
    for name in names:
        tr = lagrangian.simulate(name, t_end=1e-3, n_samples=2, params=params)
        if tr.normal_force[0] < MIN_NORMAL_FRACTION * weight:
            not_run[name] = (f"the exact reference's normal force at t = 0 is "
                             f"{tr.normal_force[0]:.3g} < {MIN_NORMAL_FRACTION:g} weight for "
                             f"robot {params.name!r}: no sample in contact to compare")
        else:
            kept.append(name)
    return tuple(kept), not_run


def scenarios_to_check(options, params: RobotParams) -> tuple[tuple[str, ...], dict[str, str]]:
    """(the scenarios that can be checked, {scenario: why not run}); ParameterError when none."""
    names = options.scenario_names()
    kept, not_run = checkable_scenarios(names, params)
    if options.quick and options.scenarios is None:
        not_run.update({s: "not run with --quick (the paper's three scenarios only; crossval run "
                           "without --quick runs it)" for s in SCENARIOS if s not in names})
    if not kept:
        raise ParameterError("--scenarios: no scenario can be checked for robot "
                             f"{params.name!r}: " + "; ".join(f"{k}: {v}" for k, v in not_run.items()))
    return kept, not_run


def scenario_job(scenario: str, engines: tuple[str, ...], params: RobotParams, quick: bool,
                 draw: bool = False) -> dict:
    """One scenario on the reference and every engine (a pool job); with ``draw``, also its
    report figures, drawn here (out["svgs"])."""
    loaded = {name: worker_engine(name, params) for name in engines}
    sc = get_scenario(scenario)
    n_samples = SAMPLES
    if quick and sc.t_end > QUICK_T_END:
        sc = dataclasses.replace(sc, t_end=QUICK_T_END)
        n_samples = QUICK_SAMPLES
    start = time.perf_counter()
    outcome = run_scenario(sc, loaded, params, n_samples=n_samples)
    ref = outcome.reference
    out = {
        "scenario": scenario,
        "results": [r.as_dict() for r in outcome.results],
        "series": {reference_engine(): series(ref, ref, params),
                   **{name: series(tr, ref, params, loaded[name].capabilities.lift_off_by)
                      for name, tr in outcome.trajectories.items()}},
        "wall_time_s": time.perf_counter() - start,
        "t_end": sc.t_end,
        "setup": {"description": sc.description, "paper_ref": sc.paper_ref,
                  "q0": sc.q0.tolist(), "qd0": sc.qd0.tolist(), "tau": sc.tau.tolist(),
                  "b_motor": params.b_motor, "b_roll": params.b_roll,
                  "weight": params.total_mass * params.g},
    }
    ok = ref.normal_force > MIN_NORMAL_FRACTION * params.total_mass * params.g
    ratio = ref.friction_ratio[ok]
    out["friction_ratio_max"] = float(np.max(ratio)) if ratio.size else None
    out["animation"] = animation_frames(ref, params, outcome.trajectories)
    if draw:
        from crossval.families.scenarios.report import scenario_svgs

        out["svgs"] = scenario_svgs(scenario, out, engine_table(engines, {}))
    return out


class ScenariosRun(RunPart):
    def plan(self, ctx: RunContext) -> Plan:
        kept, not_run = scenarios_to_check(ctx.options, ctx.params)
        jobs = [Job(("scenario", s), scenario_job,
                    (s, ctx.engines, ctx.params, ctx.options.quick, ctx.draw),
                    label=f"scenario {s}", cost_s=get_scenario(s).t_end) for s in kept]
        return Plan(jobs, options={"scenarios": kept}, found={"not_run": not_run})

    def collect(self, ctx, plan, outputs, earlier) -> Collected:
        out = Collected(summary={"scenarios_not_run": plan.found["not_run"]})
        sections = {}
        for (_, name), o in outputs.items():
            figs = o.pop("svgs", None)
            if figs is not None:
                out.svgs[name] = figs
            out.checks += [CheckResult.from_dict(d) for d in o["results"]]
            sections[name] = {k: v for k, v in o.items() if k != "results"}
        out.data["scenarios"] = sections
        return out


PART = ScenariosRun()
