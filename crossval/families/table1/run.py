"""``crossval run``'s Table 1: the paper's comparison table computed for the robot
(:mod:`crossval.studies.table1`), one pool job (the longest: submitted first), and the engines'
cross-check of its geometry as checks. Not run with ``--quick`` (its optimisations take about
20 s whatever the sample count; ``crossval table`` computes it alone)."""

from __future__ import annotations

from crossval.families.base import Collected, Job, Plan, RunContext, RunPart
from crossval.foundations.params import RobotParams

#: Wall seconds of the job (measured on the paper robot, 2 cores): it goes first.
JOB_COST_S = 25.0


def table1_job(params: RobotParams, seed: int, engines: tuple[str, ...]) -> dict:
    """Table 1 of a robot, with the engines' cross-check."""
    from crossval.studies import table1

    return table1.compute_table(params, seed=seed, engines=engines)


def table1_checks(result: dict) -> list:
    """The engines' cross-check of Table 1's geometry, as checks."""
    from crossval.studies.table1.cli import engine_crosscheck

    return engine_crosscheck(result)


class Table1Run(RunPart):
    def plan(self, ctx: RunContext) -> Plan:
        if ctx.options.quick:
            return Plan()
        return Plan([Job(("table1",), table1_job, (ctx.params, ctx.options.seed, ctx.engines),
                         label="table 1", cost_s=JOB_COST_S)])

    def collect(self, ctx, plan, outputs, earlier) -> Collected:
        table = outputs.get(("table1",))
        return Collected(checks=table1_checks(table) if table is not None else [],
                         data={"table1": table})


PART = Table1Run()
