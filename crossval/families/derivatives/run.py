"""``crossval run``'s derivatives: one pool job per model, each loading its model once.

* The reference (the exact model): its derivatives against complex steps
  (:func:`crossval.families.derivatives.measure.complex_step_blocks`) at the oracle's reference
  configurations with the oracle's torques there (the quick set with ``--quick``), one check
  per block against ``derivatives_complex_step``; the rocking frequencies of its locked
  linearization against the closed forms (and, no check, the literal Eq. 22-24 variant's).
* Each engine (:func:`model_job`): with derivatives (:mod:`crossval.engines.derivatives_`),
  its six blocks against the exact ones at the same states, one check per block against its
  ``derivatives`` row, and the rocking frequencies of its own linearization against its
  ``known_answer`` row of the case; a contact engine, its transition Jacobians against the
  exact variational flow and its locked map's rocking frequencies
  (``crossval.known.transitions.transition_checks``; with ``--quick`` the rolling state over
  the horizon only), each against the row it names.
* The LQR study (``crossval.closedloop.lqr.lqr_study``, one job; not with ``--quick``): a
  design on each model's linearization run on the plants, its checks
  (``crossval.closedloop.lqr.lqr_checks``).

A model or part the family has nothing for is named in ``results["derivatives"]``
(``not_run``, ``parts_not_run``, ``transition_not_run``) with why, never counted as a pass.
"""

from __future__ import annotations

import time

from crossval.checks.results import CheckResult, make_result
from crossval.closedloop.lqr import lqr_checks, lqr_study
from crossval.engines import engine_class
from crossval.families.base import Collected, Job, Plan, RunContext, RunPart
from crossval.families.common.loaded import worker_engine
from crossval.families.derivatives import measure, oracle
from crossval.known.transitions import transition_checks

#: The check quantity of a rocking frequency read from a linearization (its bound: the model's
#: ``known_answer`` row of the case, the one its simulated rocking meets).
ROCKING_QUANTITY = "linearized_rocking"
#: The quantity of a contact engine's rocking frequency from its locked transition map.
TRANSITION_EIGENVALUES = "transition_eigenvalues"
#: The tolerance row of the reference's derivatives against the complex step.
COMPLEX_STEP_ROW = "derivatives_complex_step"
#: The tolerance row of an engine's derivatives against the exact ones.
ENGINE_ROW = "derivatives"
#: Relative wall seconds of each job (paper robot, quick configurations): the pool's order only.
JOB_COST_S = {"reference": 0.8, "engine": 0.6, "transition": 2.5, "lqr": 9.0}
#: How a block check's ``where`` names the states it is the worst over.
STATES_TEXT = "{n} reference configurations"


def where_text(block: str, n: int) -> str:
    """A block check's ``where``: the block and the states it is the worst over."""
    return f"{measure.BLOCKS[block]}, {STATES_TEXT.format(n=n)}"


def reference_job(name: str, params, quick: bool) -> dict:
    """The exact model against complex steps, and its rocking frequencies (a pool job)."""
    start = time.perf_counter()
    states = measure.reference_states(quick, params)
    per = {s: measure.block_errors(measure.exact_blocks(q, qd, tau, params),
                                   measure.complex_step_blocks(q, qd, tau, params))
           for s, q, qd, tau in states}
    out = {"model": name, "against": "complex steps", "row": COMPLEX_STEP_ROW,
           "errors": measure.worst_errors(per), "n_states": len(states),
           "rocking": measure.rocking(measure.exact_linearization(params), params),
           "rocking_paper_literal": measure.rocking(
               measure.exact_linearization(params, "paper_literal"), params)}
    out["wall_time_s"] = time.perf_counter() - start
    return out


def engine_job(name: str, params, quick: bool) -> dict:
    """An engine's derivatives against the exact ones, and its rocking frequencies (a pool
    job; the engine is loaded here, once per worker)."""
    adapter = worker_engine(name, params)
    start = time.perf_counter()
    states = measure.reference_states(quick, params)
    per = {s: measure.block_errors(measure.engine_blocks(adapter, q, qd, tau),
                                   measure.exact_blocks(q, qd, tau, params))
           for s, q, qd, tau in states}
    out = {"model": name, "against": "the exact model", "row": ENGINE_ROW,
           "errors": measure.worst_errors(per), "n_states": len(states),
           "rocking": measure.rocking(measure.engine_linearization(adapter), params)}
    out["wall_time_s"] = time.perf_counter() - start
    return out


# -- the checks --------------------------------------------------------------------------------
def block_checks(out: dict) -> list[CheckResult]:
    """One check per block of a model job's output, against the job's row."""
    return [make_result("derivatives", out["row"], out["model"],
                        where_text(block, out["n_states"]), e["value"],
                        details={"worst_state": e["where"], "values": e["values"],
                                 "against": out["against"]})
            for block, e in out["errors"].items()]


def rocking_checks(model: str, rock: dict) -> list[CheckResult]:
    """One check per rocking case of a model, against its ``known_answer`` row of the case."""
    return [make_result("derivatives", ROCKING_QUANTITY, model,
                        f"{case}: eigenvalues of the locked linearization at rest", r["error"],
                        tol_name="known_answer", case=case,
                        details={"omega": r["omega"], "expected": r["expected"],
                                 "formula": r["formula"], "problem": r["problem"]})
            for case, r in rock["cases"].items()]


#: The transition comparisons of a quick run: the rolling state over the horizon, without the
#: one step and the eigenvalues (a full run: every state, horizon and rocking case).
QUICK_TRANSITION = {"state_names": ("rolling",), "horizons": ("horizon",), "eigenvalues": False}


def transition_job(name: str, params, quick: bool) -> dict:
    """A contact engine's transition Jacobians against the exact flow, and the rocking
    frequencies of its locked map (a pool job): {"rows": the comparisons of
    :func:`crossval.known.transitions.transition_checks`, "wall_time_s"}, or {"not_run": why}
    for an engine without transition Jacobians."""
    from crossval.errors import ParameterError

    start = time.perf_counter()
    try:
        rows = transition_checks(worker_engine(name, params), params,
                                 **(QUICK_TRANSITION if quick else {}))
    except ParameterError as exc:
        return {"not_run": str(exc)}
    return {"rows": rows, "wall_time_s": time.perf_counter() - start}


def transition_where(row: dict) -> str:
    """A transition comparison's check ``where``: its name and interval."""
    return f"{row['name']}, {row['steps']} step{'s' if row['steps'] != 1 else ''}"


def transition_part(outputs: dict) -> tuple[list[CheckResult], dict, dict, dict]:
    """(checks, {engine: its comparison rows}, {engine: its rocking as :func:`crossval.families.
    derivatives.measure.rocking` gives it}, {engine: why not}) of the transition jobs' outputs;
    each row's check is made against the row it names (``bound_row``)."""
    checks, rows, rock, not_run = [], {}, {}, {}
    for key, out in outputs.items():
        if key[0] != "transition":
            continue
        name = key[1]
        if "not_run" in out:
            not_run[name] = out["not_run"]
            continue
        rows[name] = [r for r in out["rows"] if r["quantity"] != TRANSITION_EIGENVALUES]
        for r in out["rows"]:
            if r.get("bound_row") is None:
                not_run[f"{name}: {r['name']}"] = "no tolerance row"
                continue
            tol_q, _, tol_case = r["bound_row"]
            where = (f"{r['case']}: eigenvalues of the locked {r['steps']}-step transition map"
                     if r["quantity"] == TRANSITION_EIGENVALUES
                     else transition_where(r))
            checks.append(make_result(
                "derivatives", r["quantity"], name, where,
                r["value"], tol_name=tol_q, case=tol_case,
                details={k: v for k, v in r.items() if k not in ("value", "bound", "passed")}))
            if r["quantity"] == TRANSITION_EIGENVALUES:
                label = f"{name} ({r['steps']}-step map)"
                entry = rock.setdefault(label, {"engine": name, "quantity": r["quantity"],
                                                "cases": {}, "not_run": {}})
                entry["cases"][r["case"]] = {
                    "omega": r["omega"], "expected": r["expected"], "error": r["value"],
                    "formula": f"eigenvalues of the locked {r['steps']}-step map",
                    "problem": "", "modes": None}
    return checks, rows, rock, not_run


def lqr_job(models: tuple[str, ...], params) -> dict:
    """The LQR study (a pool job): designed on each model's linearization, run on the plants of
    its default matrix (:func:`crossval.closedloop.lqr.lqr_study`: every design on the exact
    comparator's plant, the exact and its own design on the first contact engine's; every
    design on every plant costs 11-14 s more, so the full matrix is recorded by
    ``benchmarks/bench_lqr.py`` and shown beside it), the models loaded here."""
    start = time.perf_counter()
    out = lqr_study(params, {name: worker_engine(name, params) for name in models})
    out["wall_time_s"] = time.perf_counter() - start
    return out


def model_job(name: str, params, quick: bool, derivatives: bool, transition: bool) -> dict:
    """One engine's parts in one pool job (the engine loaded once): {"derivatives":
    :func:`engine_job` or None, "transition": :func:`transition_job` or None}."""
    return {"derivatives": engine_job(name, params, quick) if derivatives else None,
            "transition": transition_job(name, params, quick) if transition else None}


def unpacked(outputs: dict) -> dict:
    """The jobs' outputs with each :func:`model_job`'s parts under keys of their own:
    ("derivatives", name), ("transition", name)."""
    out = {}
    for key, value in outputs.items():
        if key[0] != "engine":
            out[key] = value
            continue
        for part in ("derivatives", "transition"):
            if value[part] is not None:
                out[(part, key[1])] = value[part]
    return out


class DerivativesRun(RunPart):
    def plan(self, ctx: RunContext) -> Plan:
        quick = bool(ctx.options.quick)
        jobs = [Job(("derivatives", ctx.reference), reference_job,
                    (ctx.reference, ctx.params, quick),
                    label=f"derivatives of {ctx.reference}", cost_s=JOB_COST_S["reference"])]
        not_run, parts_not_run = {}, {}
        for name in ctx.engines:
            has = measure.has_derivatives(name)
            contact = engine_class(name).capabilities.contact
            if not has:
                not_run[name] = ("no derivatives of the rolling dynamics "
                                 "(crossval.engines.derivatives_)"
                                 + ("; its transition Jacobians are below" if contact else ""))
            if has or contact:
                cost = JOB_COST_S["engine"] * has + JOB_COST_S["transition"] * contact
                jobs.append(Job(("engine", name), model_job,
                                (name, ctx.params, quick, has, contact),
                                label=f"derivatives of {name}", cost_s=cost))
        if quick:
            parts_not_run["lqr"] = "not run with --quick (crossval run without --quick runs it)"
        else:
            jobs.append(Job(("lqr",), lqr_job, (ctx.models, ctx.params),
                            label="LQR designed on each model, run on the plants",
                            cost_s=JOB_COST_S["lqr"]))
        return Plan(jobs, found={"not_run": not_run, "parts_not_run": parts_not_run})

    def collect(self, ctx, plan, outputs, earlier) -> Collected:
        checks: list[CheckResult] = []
        models, rock, literal = {}, {}, None
        outputs = unpacked(outputs)
        for key, out in outputs.items():
            if key[0] != "derivatives":
                continue
            checks += block_checks(out)
            models[key[1]] = {k: out[k] for k in ("against", "row", "errors", "n_states",
                                                  "wall_time_s")}
            checks += rocking_checks(key[1], out["rocking"])
            rock[key[1]] = {"engine": key[1], "quantity": ROCKING_QUANTITY, **out["rocking"]}
            literal = out.get("rocking_paper_literal", literal)
        parts_not_run = dict(plan.found["parts_not_run"])
        got, transition, contact_rock, transition_not_run = transition_part(outputs)
        checks += got
        rock.update(contact_rock)
        lqr = outputs.get(("lqr",))
        if lqr is not None:
            checks += lqr_checks(lqr, area="derivatives")
        states = measure.reference_states(bool(ctx.options.quick), ctx.params)
        return Collected(checks=checks, data={"derivatives": {
            "states": [{"name": s, "tau": tau.tolist()} for s, _, _, tau in states],
            "torque_seed": oracle.TORQUE_SEED,
            "models": models, "rocking": rock, "rocking_paper_literal": literal,
            "transition": transition, "transition_not_run": transition_not_run,
            "lqr": lqr, "not_run": dict(plan.found["not_run"]),
            "parts_not_run": parts_not_run}})


PART = DerivativesRun()
