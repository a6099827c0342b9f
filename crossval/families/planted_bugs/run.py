"""``crossval run``'s planted physics bugs (:mod:`crossval.checks.planted_bugs`): each plants
one plausible mistake and the checks must catch it; one job in the run's own process. Beside
them, the committed mutation-testing score of the checking code (``mutation_testing/``)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from crossval.checks import planted_bugs
from crossval.checks.results import make_result
from crossval.errors import DataFileError
from crossval.families.base import Collected, Job, Plan, RunContext, RunPart

#: The committed mutation result of the checking code (written by
#: ``python mutation_testing/run.py``).
CHECKING_MUTATION_RESULT = Path(__file__).resolve().parents[3] / "mutation_testing" / "result.json"
#: Configurations each planted bug's matrices are checked at.
CONFIGS = 20


def checking_code_mutation(path: Path = CHECKING_MUTATION_RESULT) -> dict | None:
    """The checking code's committed mutation score, for the report beside the planted bugs:
    date, command, tool, killed / total, survivors. None when crossval runs from an installed
    copy without the repository's ``mutation_testing/`` folder; DataFileError if that file is
    broken."""
    if not path.exists():
        return None
    try:
        res = json.loads(path.read_text())
        out = {k: res[k] for k in ("date", "command", "tool", "total", "killed", "score",
                                   "target", "unexplained")}
        return {**out, "survivors": len(res["survivors"])}
    except (ValueError, KeyError, TypeError) as exc:
        raise DataFileError(f"{path}: not a mutation result ({type(exc).__name__}: {exc})") from None


def planted_bugs_job(params) -> dict:
    """Every planted bug on ``params``: {"checks": [the missed count], "rows": per bug}."""
    score, mres = planted_bugs.mutation_score(params, n=CONFIGS)
    ran = [r for r in mres if not r.skipped]
    where = f"{len(ran)} planted bugs" + (f" ({len(mres) - len(ran)} not run: engine missing)"
                                          if len(ran) < len(mres) else "")
    check = make_result("mutations", "mutations_missed", "*", where, sum(not r.caught for r in ran),
                        details={"score": score, "caught": sum(r.caught for r in ran),
                                 "planted": len(ran)})
    return {"checks": [check], "rows": [dataclasses.asdict(r) for r in mres]}


class PlantedBugsRun(RunPart):
    def plan(self, ctx: RunContext) -> Plan:
        if not ctx.options.mutations:
            return Plan()
        return Plan([Job(("planted",), planted_bugs_job, (ctx.params,), label="mutations",
                         in_parent=True)])

    def collect(self, ctx, plan, outputs, earlier) -> Collected:
        out = outputs.get(("planted",), {"checks": [], "rows": []})
        return Collected(checks=out["checks"], data={
            "mutations": out["rows"], "checking_code_mutation": checking_code_mutation()})


PART = PlantedBugsRun()
