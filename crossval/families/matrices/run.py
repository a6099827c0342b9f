"""``crossval run``'s matrices: M, V + G and G of each engine against the reference at random
configurations, and the paper_literal variant's disagreement (the Eq. 22-24 erratum). One job in
the run's own process: it loads each engine once and reads its settings and versions there."""

from __future__ import annotations

from crossval.checks.matrices import check_matrices
from crossval.engines import get_engine, reference_engine
from crossval.families.base import Collected, Job, Plan, RunContext, RunPart

#: Configurations with ``--quick`` (else the run's ``n_configs``).
QUICK_CONFIGS = 20


def n_configs(options) -> int:
    """The configurations this run checks the matrices at."""
    return QUICK_CONFIGS if options.quick else options.n_configs


def matrices_job(params, engines: tuple[str, ...], n: int, seed: int, draw: bool) -> dict:
    """Checks, heat maps (entrywise max |difference| per engine), the paper_literal minimum
    relative disagreement, the engines' settings and versions; with ``draw`` the heat map's
    report figure (drawn here, while the pool works)."""
    out = {"checks": [], "heatmaps": {}, "literal": {}, "settings": {}, "versions": {}}
    for name in engines:
        eng = get_engine(name, params)
        try:
            res = check_matrices(eng, params, n=n, seed=seed)
            out["heatmaps"][name] = res[0].details["entrywise_max_abs"]
            lit = check_matrices(eng, params, n=n, seed=seed, variant="paper_literal")
            out["literal"][name] = lit[0].value
            out["checks"] += res + lit
            out["settings"][name] = eng.settings()
            out["versions"].update(eng.versions())
        finally:
            eng.close()
    if draw:
        from crossval.families.matrices.report import heatmap_svgs

        out["svgs"] = heatmap_svgs(out["heatmaps"])
    return out


class MatricesRun(RunPart):
    def plan(self, ctx: RunContext) -> Plan:
        args = (ctx.params, ctx.engines, n_configs(ctx.options), ctx.options.seed, ctx.draw)
        return Plan([Job(("matrices",), matrices_job, args, label="M, V, G against the reference",
                         in_parent=True)], options={"n_configs": n_configs(ctx.options)})

    def collect(self, ctx, plan, outputs, earlier) -> Collected:
        out = outputs[("matrices",)]
        reference = reference_engine()
        settings = {reference: get_engine(reference, ctx.params).settings(), **out["settings"]}
        return Collected(
            checks=out["checks"],
            data={"matrices": {"entrywise_max_abs": out["heatmaps"],
                               "paper_literal_min_rel": out["literal"],
                               "n_configs": n_configs(ctx.options)}},
            svgs=out.get("svgs", {}),
            provenance={"versions": out["versions"], "engine_settings": settings})


PART = MatricesRun()
