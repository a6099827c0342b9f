"""A crossval check-family plugin: a fact every model must get exactly, the total mass.

In the paper's coordinates q = (phi, theta, psi, x, y, a1..a4) moving x alone translates every
body with the shell centre, so the kinetic energy is 1/2 m_total xdot^2 and M(q)[3, 3] is the
total mass (kg) at every configuration. The family checks |M[3, 3] - m_total| / m_total:

* in ``crossval run``, on every model at seeded random configurations (one pool job per model);
* in ``crossval sweep --mass-fact N``, at N seeded random configurations, one row per model;
* in the oracle, on a submission's ``mass_matrix``;
* in the report, as one section (a table per model).

It shows what a family provides (crossval's README, "Add a check family").
"""

from __future__ import annotations

import time

import numpy as np

from crossval.checks.results import make_result
from crossval.checks.tolerances import Tolerance
from crossval.families.base import (
    Collected,
    Family,
    Job,
    OraclePart,
    Plan,
    ReportPart,
    RunPart,
    SweepPart,
)
from crossval.foundations.sampling import random_configurations

QUANTITY = "mass_fact_error"
CONFIGS = 10

TOLERANCES = (Tolerance(QUANTITY, "*", 1e-12,
                        "M[3, 3] is the total mass in closed form: a model's only error is the "
                        "rounding of its mass-matrix assembly (one unit in the last place of "
                        "2 kg measured)",
                        measured=2.220446049250313e-16, headroom=5000,
                        measured_at="every built-in model, paper robot, 50 random "
                                    "configurations (seed 1)"),)


def mass_error(model, params, configs) -> float:
    """The largest |M[3, 3] - m_total| / m_total of ``model`` over ``configs``."""
    return max(abs(model.mass_matrix(q)[3, 3] - params.total_mass) / params.total_mass
               for q, _ in configs)


def run_job(name: str, params, seed: int) -> float:
    from crossval.engines import get_engine

    return mass_error(get_engine(name, params), params, random_configurations(CONFIGS, seed))


class MassRun(RunPart):
    def plan(self, ctx):
        return Plan([Job(("mass", m), run_job, (m, ctx.params, ctx.options.seed),
                         label=f"mass fact on {m}") for m in ctx.models])

    def collect(self, ctx, plan, outputs, earlier):
        checks = [make_result("mass_fact", QUANTITY, key[1], f"{CONFIGS} configurations", value)
                  for key, value in outputs.items()]
        return Collected(checks=checks, data={"mass_fact": {
            "total_mass_kg": ctx.params.total_mass,
            "errors": {key[1]: value for key, value in outputs.items()}}})


class MassCase:
    """One sweep case: CONFIGS configurations drawn from ``seed`` on the paper robot."""

    def __init__(self, index: int, seed: int):
        from crossval.foundations.params import PAPER

        self.index, self.seed, self.params = index, seed, PAPER

    def as_dict(self) -> dict:
        return {"index": self.index, "seed": self.seed}

    def columns(self) -> dict:
        return {"case": self.index, "seed": self.seed, "kind": "mass_fact",
                "mass_fact": f"seed {self.seed}"}


def run_mass_case(case: MassCase, engines=None, *, mutation=None, timeout=None) -> list[dict]:
    """One row per model: its relative error and bound (``mass_fact_error``)."""
    from crossval.engines import get_engine, reference_engine
    from crossval.families.common.rows import fill_row, make_row
    from crossval.families.common.sweep_engines import resolve_engines

    configs = random_configurations(CONFIGS, case.seed)
    rows = []
    for name in (reference_engine(), *resolve_engines(engines)):
        value = mass_error(get_engine(name, case.params), case.params, configs)
        check = make_result("mass_fact", QUANTITY, name, f"seed {case.seed}", value)
        rows.append(fill_row(make_row(case, name, "pass"), [check]))
    return rows


def mass_task(case, engines=None, mutation=None, timeout=None) -> dict:
    """The sweep task of one case (picklable; never raises)."""
    from crossval.families.common.sweep_task import guarded_task

    return guarded_task(run_mass_case, case, engines, mutation, timeout)


class MassSweep(SweepPart):
    option = "mass-fact"
    kinds = ("mass_fact",)
    help = "K random configuration sets on which M[3, 3] must equal the total mass"
    case_help = "run only the mass-fact case of this seed (repeatable), serially"
    noun = "mass-fact"

    def cases(self, n, seed, first_index=0, t_end=None):
        seeds = np.random.SeedSequence([seed, 31]).generate_state(n)
        return [MassCase(first_index + k, int(s)) for k, s in enumerate(seeds)]

    def case(self, case_seed, t_end=None):
        return MassCase(-1, case_seed)

    def task(self):
        return mass_task

    def run_case(self, case, engines=None, *, mutation=None, timeout=None):
        return run_mass_case(case, engines, mutation=mutation, timeout=timeout)


class MassOracle(OraclePart):
    def names(self, scenarios=None):
        return ["mass_fact"]

    def required(self, name):
        return ("mass_matrix",)

    def run(self, impl, name, quick=False, *, tier=None, **kw):
        from crossval.checks.tolerances import bound
        from crossval.foundations.params import PAPER
        from crossval.grading.verdict import OracleCheck

        start = time.perf_counter()
        value = mass_error(impl, PAPER, random_configurations(CONFIGS, 1))
        tol = bound(QUANTITY)
        return OracleCheck(name, "pass" if value <= tol else "fail", value=value, tolerance=tol,
                           tolerance_name=QUANTITY, quantity="M[3, 3] against the total mass",
                           where=f"{CONFIGS} configurations",
                           seconds=time.perf_counter() - start)


class MassReport(ReportPart):
    anchor = "mass-fact"
    title = "Total mass from M(q)"
    template = """<p>M[3, 3] against the total mass, {{ total }} kg: relative error per model.</p>
<table id="mass-fact-table"><tr><th>model</th><th>relative error</th></tr>
{% for row in rows %}<tr><td>{{ row.model }}</td><td>{{ row.error }}</td></tr>{% endfor %}
</table>"""

    def section(self, results, svgs=None):
        got = results.get("mass_fact")
        if not got:
            return None
        return {"total": got["total_mass_kg"],
                "rows": [{"model": m, "error": f"{e:.2g}"} for m, e in got["errors"].items()]}


FAMILY = Family("mass_fact", "Total mass from M(q)", run=MassRun(), sweep=MassSweep(),
                oracle=MassOracle(),
                report=MassReport(), tolerances=TOLERANCES)
