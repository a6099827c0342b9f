"""``crossval run``'s model checks: each engine's model files against the parameters (parity
over random angle sets), the files' lint, their freshness, and each engine's warnings over 1 s
at rest. One job in the run's own process (it loads every engine)."""

from __future__ import annotations

from crossval.checks import model_parity
from crossval.checks.results import CheckResult, make_result
from crossval.families.base import Collected, Job, Plan, RunContext, RunPart

#: Angle sets of the parity check (``--quick``: QUICK_SAMPLES).
SAMPLES, QUICK_SAMPLES = 50, 10


def models_checks(params, engines: tuple[str, ...], quick: bool, seed: int) -> list[CheckResult]:
    """The model checks of ``engines`` for ``params`` (a job)."""
    mc = model_parity.run(presets=[params], n_samples=QUICK_SAMPLES if quick else SAMPLES,
                          seed=seed, engines=engines)
    checks = [make_result("models", "model_parity", p.engine, f"{p.preset}, {mc.n_samples} angle sets",
                          p.max_error, details={"worst": p.worst}) for p in mc.parity]
    checks.append(make_result("models", "lint_problems", "*", "all model files",
                              sum(len(v) for v in mc.lint.values()), details={"problems": mc.lint}))
    checks.append(make_result("models", "stale_model_files", "*", "models/", len(mc.stale),
                              details={"stale": mc.stale}))
    for (preset, name), w in mc.rest_warnings.items():
        checks.append(make_result("models", "engine_warnings", name, f"{preset}, 1 s at rest",
                                  sum(w.values()), details={"warnings": w}))
    return checks


class ModelsRun(RunPart):
    def plan(self, ctx: RunContext) -> Plan:
        args = (ctx.params, ctx.engines, ctx.options.quick, ctx.options.seed)
        return Plan([Job(("models",), models_checks, args, label="models check", in_parent=True)])

    def collect(self, ctx, plan, outputs, earlier) -> Collected:
        return Collected(checks=list(outputs[("models",)]))


PART = ModelsRun()
