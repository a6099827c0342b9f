"""``crossval run``'s closed loop: each closed-loop scenario (crossval/closedloop/scenarios.py)
on every model, one pool job per scenario and model; once a scenario's last model is done, its
report figures (when drawn) are one more job. Each scenario is assembled against the exact
comparator (:func:`crossval.closedloop.study.assemble`)."""

from __future__ import annotations

from crossval.checks.results import CheckResult
from crossval.closedloop.study import assemble, closed_not_run, model_run
from crossval.families.base import Collected, Job, Plan, RunContext, RunPart
from crossval.families.common.loaded import engine_table, worker_engine
from crossval.foundations.params import RobotParams

#: Wall seconds of one scenario on one model (4-9 s measured): its jobs go before the short ones.
JOB_COST_S = 9.0


def closed_loop_job(scenario: str, name: str, params: RobotParams):
    """One closed-loop scenario on one model (a pool job): :func:`model_run`."""
    return model_run(scenario, name, worker_engine(name, params), params)


def figures_job(scenario: str, done: dict, models: tuple[str, ...],
                engines: tuple[str, ...]) -> list[str]:
    """A closed-loop scenario's report figures from its models' runs (a pool job)."""
    from crossval.families.closed_loop.report import closed_loop_svgs

    out = assemble(scenario, {m: done[m] for m in models})
    return closed_loop_svgs(out, engine_table(engines, {}))


class ClosedLoopRun(RunPart):
    def plan(self, ctx: RunContext) -> Plan:
        names = ctx.options.closed_loop_names()
        return Plan([Job(("closed", c, m), closed_loop_job, (c, m, ctx.params),
                         label=f"closed loop {c} on {m}", cost_s=JOB_COST_S)
                     for c in names for m in ctx.models], found={"scenarios": names})

    def followups(self, ctx, plan, key, outputs) -> list[Job]:
        if not ctx.draw or key[0] != "closed":
            return []
        done = {k[2]: v for k, v in outputs.items() if k[0] == "closed" and k[1] == key[1]}
        if len(done) < len(ctx.models):
            return []
        return [Job(("figures", key[1]), figures_job, (key[1], done, ctx.models, ctx.engines),
                    cost_s=1.0)]

    def collect(self, ctx, plan, outputs, earlier) -> Collected:
        out = Collected()
        scenarios = {}
        for c in plan.found["scenarios"]:
            done = {m: outputs[("closed", c, m)] for m in ctx.models}
            scenarios[c] = assemble(c, done)
            out.checks += [CheckResult.from_dict(d) for d in scenarios[c].pop("results")]
            if ("figures", c) in outputs:
                from crossval.families.closed_loop.report import closed_loop_key

                out.svgs[closed_loop_key(c)] = outputs[("figures", c)]
        out.data["closed_loop"] = {"scenarios": scenarios,
                                   "not_run": closed_not_run(scenarios, ctx.options.quick)}
        return out


PART = ClosedLoopRun()
