"""``crossval run``'s known answers: each case of :mod:`crossval.known.cases` on the reference
and every engine (one pool job per case), each model's measured value against the case's closed
form; the energy-work balance of the torque scenarios, read from their ``energy_drift``
checks; and, once every case is done, the settings study (one more pool job,
:mod:`crossval.families.known.settings_study`): each soft-contact model's worst case again at
the settings its users turn."""

from __future__ import annotations

import time

import numpy as np

from crossval.checks.results import CheckResult, make_result
from crossval.engines import engine_class
from crossval.errors import ParameterError
from crossval.families.base import Collected, Job, Plan, RunContext, RunPart
from crossval.families.common.loaded import worker_engine
from crossval.families.known.settings_study import settings_study_job, studied
from crossval.foundations.params import RobotParams
from crossval.foundations.scenarios import SCENARIOS
from crossval.known import cases as known_cases

#: Relative wall seconds of each case's job on every model (paper robot): only the order in
#: which crossval run submits them (longest first).
JOB_COST_S = {"rocking_1": 12.7, "rocking_2": 11.7, "routh": 4.9, "straight_line": 2.4,
              "slope": 2.3, "sliding": 0.5}
#: The settings study's job key (its output is ``results["known_answers"]["settings_study"]``).
STUDY_KEY = ("known_study", "settings")


def known_cases_for(options) -> tuple[tuple[str, ...], dict]:
    """(the known-answer cases this run runs, {case: why not} for the others): ``--quick`` runs
    :data:`crossval.known.cases.QUICK_CASES`. A robot without the shape a case needs (no
    pendulum angles give it) is found by the case's job (:func:`known_job`) and named with the
    reason there, never counted as a pass."""
    kept, not_run = [], {}
    for case in known_cases.CASES:
        if options.quick and case not in known_cases.QUICK_CASES:
            not_run[case] = "not run with --quick (crossval run without --quick runs it)"
        else:
            kept.append(case)
    return tuple(kept), not_run


def known_job(case: str, models: tuple[str, ...], params: RobotParams) -> dict:
    """One known-answer case on ``models`` (a pool job); {"case", "not_run": why} when the robot
    has no body of the case's shape (the search runs here, in the worker, once: the set-ups reuse
    it)."""
    try:
        known_cases.body_of(case, params)
    except ParameterError as exc:
        return {"case": case, "not_run": str(exc)}
    loaded = {name: worker_engine(name, params) for name in models}
    start = time.perf_counter()
    out = known_cases.run_on_models(case, loaded, params)
    out["wall_time_s"] = time.perf_counter() - start
    return out


def known_checks(known: dict) -> list[CheckResult]:
    """The known-answer results as checks: one per case and model, against its
    ``known_answer`` row (engine, case)."""
    out = []
    for case, res in known.items():
        for name, r in res["models"].items():
            out.append(make_result("known", "known_answer", name, f"{case}: {r['formula']}",
                                   r["error"], case=case,
                                   details={"expected": r["expected"], "measured": r["measured"]}))
    return out


def energy_work_summary(checks: list[CheckResult]) -> dict:
    """The energy-work balance under constant motor torques, E(t) - E(0) = sum_i tau_i
    (a_i(t) - a_i(0)), per engine: the ``energy_drift`` checks of the torque scenarios (their
    rows give the bounds), for the report's known-answers section."""
    out: dict = {}
    for c in checks:
        if c.quantity != "energy_drift":
            continue
        scen = c.where.split(",")[0].split(" ")[0]
        sc = SCENARIOS.get(scen)
        if sc is None or not np.any(sc.tau):
            continue
        e = out.setdefault(c.engine, {"worst": 0.0, "bound": c.bound, "scenarios": []})
        e["scenarios"].append(scen)
        if c.value > e["worst"]:
            e["worst"], e["bound"], e["where"] = c.value, c.bound, c.where
    return out


def worst_cases(outputs: dict) -> dict[str, str]:
    """{model: the case it misses most} over the case jobs' ``outputs`` ({("known", case):
    :func:`known_job`'s output}), for the models :func:`~crossval.families.known.
    settings_study.studied` takes (their classes' capabilities and simulate keywords)."""
    errors: dict[str, dict[str, float]] = {}
    for (_, case), out in outputs.items():
        for name, r in out.get("models", {}).items():
            errors.setdefault(name, {})[case] = r["error"]
    return {name: max(e, key=e.__getitem__) for name, e in errors.items()
            if studied(engine_class(name))}


class KnownRun(RunPart):
    def plan(self, ctx: RunContext) -> Plan:
        kept, not_run = known_cases_for(ctx.options)
        jobs = [Job(("known", c), known_job, (c, ctx.models, ctx.params),
                    label=f"known answer {c}", cost_s=JOB_COST_S.get(c, 1.0)) for c in kept]
        return Plan(jobs, found={"not_run": not_run})

    def followups(self, ctx, plan, key, outputs) -> list[Job]:
        """The settings study, once every case job is done (and one model to study ran)."""
        cases = {k: v for k, v in outputs.items() if k[0] == "known"}
        if key == STUDY_KEY or len(cases) < len(plan.jobs):
            return []
        worst = worst_cases(cases)
        return [Job(STUDY_KEY, settings_study_job, (worst, ctx.params))] if worst else []

    def collect(self, ctx, plan, outputs, earlier) -> Collected:
        study = outputs.get(STUDY_KEY, {})
        outputs = {k: v for k, v in outputs.items() if k[0] == "known"}
        not_run = dict(plan.found["not_run"])
        not_run.update({c: o["not_run"] for (_, c), o in outputs.items() if "not_run" in o})
        cases = {c: o for (_, c), o in outputs.items() if "not_run" not in o}
        checks = known_checks(cases)
        return Collected(checks=checks, data={"known_answers": {
            "cases": cases, "not_run": not_run,
            "energy_work": energy_work_summary([*earlier, *checks]),
            "settings_study": study}})


PART = KnownRun()
