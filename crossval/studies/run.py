"""`crossval run`: the whole validation, as data (no printing, no files; see cli.py, report/).

Areas, each a list of :class:`crossval.checks.results.CheckResult`:

* ``models``: engine parity with the parameters, lint, freshness, MuJoCo warnings;
* ``matrices``: M, V + G, G of each engine against the Lagrangian; the paper_literal variant's
  disagreement (the Eq. 22-24 erratum);
* ``trajectory`` / ``energy`` / ``contact``: every scenario on every engine against the
  Lagrangian reference (scenarios run in parallel processes with ``jobs`` > 1);
* ``mutations``: planted bugs that the checks must catch;
* ``table1``: the comparison table's engine cross-check (its verdicts are findings, not checks).

The result is a JSON-serialisable dict whose layout is described by ``report/schema.json``
(``SCHEMA_VERSION``).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import datetime as _dt
import hashlib
import importlib.metadata
import json
import math
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crossval import __version__, lagrangian, models
from crossval.checks import metrics, planted_bugs
from crossval.checks import model_parity as modelcheck
from crossval.checks.matrices import DEFAULT_SEED, check_matrices
from crossval.checks.pipeline import run_scenario
from crossval.checks.results import CheckResult, make_result, summarize
from crossval.checks.tolerances import TOLERANCES
from crossval.checks.trajectories import MIN_NORMAL_FRACTION, REFERENCE
from crossval.engines import available_engines, engine_class, engine_names, get_engine
from crossval.errors import DataFileError, ParameterError
from crossval.foundations.conventions import euler_zxz_to_matrix
from crossval.foundations.interrupt import check as check_interrupt
from crossval.foundations.params import RobotParams, bob_positions, resolve_params
from crossval.foundations.scenarios import SCENARIOS, get_scenario
from crossval.foundations.workers import terminate, worker_initializer

SCHEMA_VERSION = "1.1"
#: Samples kept per trajectory in results.json (for the figures).
PLOT_SAMPLES = 201
#: Relative wall seconds of each known-answer job on every model (paper robot): only the order
#: in which crossval run submits them (longest first).
KNOWN_JOB_COST_S = {"rocking_1": 12.7, "rocking_2": 11.7, "routh": 4.9, "straight_line": 2.4,
                    "slope": 2.3, "sliding": 0.5}
#: ``crossval run --quick``'s scenarios: the paper's own three (Sect. 4, Figs. 4-6).
QUICK_SCENARIOS = ("paper_free", "paper_single", "paper_double")


@dataclass
class RunOptions:
    """What to run. ``quick`` caps scenario horizons at 1 s, uses 20 configurations and, unless
    ``scenarios`` names them, runs the paper's three scenarios (QUICK_SCENARIOS; the others are
    named as not run).

    ``engines`` None: every registered engine whose package loads (a missing one is named in
    the results with its reason and never counted as a pass); a tuple: exactly those, each of
    which must load.
    """

    engines: tuple[str, ...] | None = None
    #: None: every named scenario (QUICK_SCENARIOS with ``quick``)
    scenarios: tuple[str, ...] | None = None
    preset: str = "paper"
    #: a TOML parameter file (:func:`crossval.foundations.params.load_params`); replaces
    #: ``preset`` when given
    params_file: str | None = None
    jobs: int = 1
    quick: bool = False
    seed: int = DEFAULT_SEED
    n_configs: int = 200
    mutations: bool = True
    animation_scenario: str = "double_half"  #: shown first by the report's animation
    #: the closed-loop scenarios (crossval/closedloop/scenarios.py) to run; None: every one,
    #: none with ``quick`` (their 26 simulated seconds on each model are most of a quick run)
    closed_loop: tuple[str, ...] | None = None

    def scenario_names(self) -> tuple[str, ...]:
        """The scenarios asked for: ``scenarios``, else every one (the paper's with quick)."""
        if self.scenarios is not None:
            return tuple(self.scenarios)
        return QUICK_SCENARIOS if self.quick else tuple(SCENARIOS)

    def closed_loop_names(self) -> tuple[str, ...]:
        """The closed-loop scenarios asked for: ``closed_loop``, else every one (none with
        quick)."""
        from crossval.closedloop.scenarios import SCENARIOS as CLOSED

        if self.closed_loop is not None:
            return tuple(self.closed_loop)
        return () if self.quick else tuple(CLOSED)

    def robot(self) -> RobotParams:
        """The robot this run checks: the parameter file's, else the preset's."""
        return resolve_params(self.preset, self.params_file)

    def validate(self) -> None:
        self.robot()
        if self.engines is not None:
            known = engine_names()
            for e in self.engines:
                if e not in known:
                    raise ParameterError(f"--engines: unknown engine {e!r}; known: {', '.join(known)}")
            if not self.engines:
                raise ParameterError("--engines: at least one engine is needed")
        for s in self.scenario_names():
            get_scenario(s)
        if not self.scenario_names():
            raise ParameterError("--scenarios: at least one scenario is needed")
        if not isinstance(self.jobs, int) or self.jobs < 1:
            raise ParameterError(f"--jobs: {self.jobs!r} must be an integer >= 1")
        from crossval.closedloop.scenarios import SCENARIOS as CLOSED

        for c in self.closed_loop_names():
            if c not in CLOSED:
                raise ParameterError(f"--closed-loop: unknown closed-loop scenario {c!r}; "
                                     f"known: {', '.join(CLOSED)}")


Progress = Callable[[str, int, int], None]


def _noop(label: str, done: int, total: int) -> None:  # pragma: no cover - trivial
    pass


# -- helpers ---------------------------------------------------------------------------------------
CORE_PACKAGES = ("numpy", "scipy", "sympy", "jinja2", "matplotlib")


def versions() -> dict[str, str]:
    """crossval, Python and the core packages (each engine reports its own: versions())."""
    out = {"crossval": __version__, "python": platform.python_version()}
    for pkg in CORE_PACKAGES:
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            out[pkg] = "absent"
    return out


def resolve_engines(options: RunOptions) -> tuple[tuple[str, ...], dict[str, str]]:
    """(engines to run, missing engine -> reason). With ``options.engines`` None every
    registered engine that loads runs; a named engine that does not load is an error."""
    if options.engines is None:
        status = available_engines()
        missing = {n: why for n, why in status.items() if why is not None}
        return tuple(n for n, why in status.items() if why is None), missing
    for name in options.engines:
        engine_class(name)  # raises EngineNotAvailable (one line) for a named, missing engine
    others = [n for n in engine_names() if n not in options.engines]
    missing = {n: why for n, why in available_engines(others).items() if why is not None}
    return tuple(options.engines), missing


def engine_table(ran: tuple[str, ...], missing: dict[str, str]) -> dict:
    """Per registered engine: whether it ran (or why not) and its declared capabilities."""
    ref = engine_class(REFERENCE).capabilities
    out = {REFERENCE: {"ran": True, "reason": "", "kind": "reference", "color": ref.color,
                       "linestyle": ref.linestyle, "lift_off_by": ref.lift_off_by,
                       "notes": list(ref.notes)}}
    for name in engine_names():
        entry = {"ran": name in ran, "reason": missing.get(name, "" if name in ran else "not selected")}
        if name in ran:
            caps = engine_class(name).capabilities
            entry.update(caps.recorded(), kind=caps.kind, lift_off_by=caps.lift_off_by,
                         notes=list(caps.notes))
        out[name] = entry
    return out


def model_hashes(params: RobotParams) -> dict[str, str]:
    """sha256 of each model file the engines load for ``params`` (named by its path in the
    repository for a preset's committed files, by its file name for generated ones)."""
    from crossval.engines.base import ModelFiles

    files = ModelFiles.for_params(params)
    out = {}
    for path in (files.floating_urdf, files.paper_urdf, files.mjcf):
        try:
            name = str(path.relative_to(models.MODELS_DIR.parent))
        except ValueError:
            name = f"generated for {params.name!r}: {path.name}"
        if path.exists():
            out[name] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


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
    models = {REFERENCE: _frames(ref, params, idx)}
    for name, tr in (trajectories or {}).items():
        if len(tr.t) == len(ref.t):
            models[name] = _frames(tr, params, idx)
    return {"scenario": ref.scenario, "source": ref.source, "t": ref.t[idx].tolist(),
            "R": params.R, "models": models}


# -- scenario worker (runs in a subprocess with jobs > 1) -------------------------------------------
_WORKER_ENGINES: dict = {}


def _worker_engine(name: str, params: RobotParams):
    """The model ``name`` loaded for ``params``, once per process (the reference included)."""
    key = (name, params)
    if key not in _WORKER_ENGINES:
        _WORKER_ENGINES[key] = get_engine(name, params)
    return _WORKER_ENGINES[key]


def checkable_scenarios(names, params: RobotParams) -> tuple[tuple[str, ...], dict[str, str]]:
    """(scenarios whose exact reference starts in contact, {other: why}): a scenario whose
    normal force is below MIN_NORMAL_FRACTION of the weight at t = 0 for this robot (its
    torques and speeds are the paper robot's) has no sample to compare; it is named in the
    results and the report, never counted as a pass."""
    from crossval import lagrangian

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


def _scenario_job(scenario: str, engines: tuple[str, ...], params: RobotParams,
                  quick: bool, draw: Callable | None = None) -> dict:
    """One scenario on the Lagrangian and every engine (a pool job); with ``draw`` (the
    report's ``scenario_svgs``), also its report figures, drawn here (out["svgs"])."""
    loaded = {name: _worker_engine(name, params) for name in engines}
    sc = get_scenario(scenario)
    n_samples = 501
    if quick and sc.t_end > 1.0:
        sc = dataclasses.replace(sc, t_end=1.0)
        n_samples = 101
    start = time.perf_counter()
    outcome = run_scenario(sc, loaded, params, n_samples=n_samples)
    ref = outcome.reference
    out = {
        "scenario": scenario,
        "results": [r.as_dict() for r in outcome.results],
        "series": {REFERENCE: series(ref, ref, params),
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
    if draw is not None:
        out["svgs"] = draw(scenario, out, engine_table(engines, {}))
    return out


def _known_job(case: str, engines: tuple[str, ...], params: RobotParams) -> dict:
    """One known-answer case on the Lagrangian and every engine (a pool job); {"case",
    "not_run": why} when the robot has no body of the case's shape (the search runs here, in the
    worker, once: the set-ups reuse it)."""
    from crossval.known import cases as known_cases

    try:
        known_cases.body_of(case, params)
    except ParameterError as exc:
        return {"case": case, "not_run": str(exc)}

    loaded = {name: _worker_engine(name, params) for name in (REFERENCE, *engines)}
    start = time.perf_counter()
    out = known_cases.run_on_models(case, loaded, params)
    out["wall_time_s"] = time.perf_counter() - start
    return out


def _closed_loop_job(scenario: str, name: str, params: RobotParams):
    """One closed-loop scenario on one model (a pool job): crossval.closedloop.study.model_run."""
    from crossval.closedloop.study import model_run

    return model_run(scenario, name, _worker_engine(name, params), params)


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


# -- the run ---------------------------------------------------------------------------------------
class _Steps:
    """Progress over the run's steps: ``start(label)`` before a step, ``done(label)`` after it,
    with each step's wall time recorded under its key."""

    def __init__(self, progress: Progress, total: int):
        self.progress, self.total, self.count = progress, total, 0
        self.timings: dict[str, float] = {}

    def start(self, label: str) -> float:
        self.progress(label, self.count, self.total)
        return time.perf_counter()

    def done(self, label: str, key: str | None = None, t0: float | None = None) -> None:
        self.count += 1
        if key is not None and t0 is not None:
            self.timings[key] = time.perf_counter() - t0
        self.progress(label, self.count, self.total)

    def job(self, kind: str, seconds: float) -> None:
        """Add a job's own wall time (in its worker) to its kind's sum, under ``JOBS_PREFIX`` and
        the kind's label: where a parallel phase's time goes."""
        key = f"{JOBS_PREFIX}{JOB_KINDS[kind]}"
        self.timings[key] = self.timings.get(key, 0.0) + seconds


#: The prefix of the per-kind job sums in ``timings_s`` (they exceed the phase's wall time when
#: the jobs run side by side).
JOBS_PREFIX = "jobs, summed over the workers: "

#: The job kinds of the scenarios phase (the first element of a job's tag) -> their timings label.
JOB_KINDS = {"table1": "table 1", "closed": "closed loop", "closed figures": "closed-loop figures",
             "known": "known answers", "scenario": "scenarios"}


def _timed(fn, *args):
    """Run a job: (fn(*args), its wall time in s), measured where it runs."""
    t0 = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t0


def _models_phase(params, engines, options, checks: list[CheckResult]) -> None:
    mc = modelcheck.run(presets=[params], n_samples=10 if options.quick else 50, seed=options.seed,
                        engines=engines)
    for p in mc.parity:
        checks.append(make_result("models", "model_parity", p.engine,
                                  f"{p.preset}, {mc.n_samples} angle sets", p.max_error,
                                  details={"worst": p.worst}))
    checks.append(make_result("models", "lint_problems", "*", "all model files",
                              sum(len(v) for v in mc.lint.values()), details={"problems": mc.lint}))
    checks.append(make_result("models", "stale_model_files", "*", "models/", len(mc.stale),
                              details={"stale": mc.stale}))
    for (preset, name), w in mc.rest_warnings.items():
        checks.append(make_result("models", "engine_warnings", name, f"{preset}, 1 s at rest",
                                  sum(w.values()), details={"warnings": w}))


def _matrices_phase(params, engines, n_configs, seed, checks: list[CheckResult]) -> dict:
    """M, V + G, G and the paper_literal disagreement per engine; the engines' settings and
    versions are read from the adapters here (each is loaded once in this process)."""
    out = {"heatmaps": {}, "literal": {}, "settings": {}, "versions": {}}
    for name in engines:
        eng = get_engine(name, params)
        try:
            res = check_matrices(eng, params, n=n_configs, seed=seed)
            out["heatmaps"][name] = res[0].details["entrywise_max_abs"]
            lit = check_matrices(eng, params, n=n_configs, seed=seed, variant="paper_literal")
            out["literal"][name] = lit[0].value
            checks += res + lit
            out["settings"][name] = eng.settings()
            out["versions"].update(eng.versions())
        finally:
            eng.close()
    return out


def _run_serially(args, known, cl_jobs, engines, params, steps, scen_out, known_out,
                  closed) -> None:
    """The scenario, known-answer and closed-loop jobs one after another, here (one job)."""
    for a in args:
        steps.start(f"scenario {a[0]}")
        scen_out[a[0]], secs = _timed(_scenario_job, *a)
        steps.job("scenario", secs)
        steps.done(f"scenario {a[0]}")
    for c in known:
        steps.start(f"known answer {c}")
        known_out[c], secs = _timed(_known_job, c, engines, params)
        steps.job("known", secs)
        steps.done(f"known answer {c}")
    for c, m in cl_jobs:
        steps.start(f"closed loop {c} on {m}")
        closed[c][m], secs = _timed(_closed_loop_job, c, m, params)
        steps.job("closed", secs)
        steps.done(f"closed loop {c} on {m}")


def _collect(pool, futures: dict, steps, engines, svgs, closed, known_out, scen_out,
             figures=None):
    """Wait for every pool job ({future: tag}), filing each output where it belongs; returns
    Table 1's result (None when it did not run). When ``svgs`` is wanted, a closed-loop
    scenario whose last model is done adds a job drawing its figures (``figures``, the
    report's drawing functions), beside the others."""
    table = None
    while futures:
        done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
        check_interrupt()  # a Ctrl-C swallowed since the last job (foundations/interrupt.py)
        for fut in done:
            tag = futures.pop(fut)
            out, secs = fut.result()
            steps.job(tag[0], secs)
            if tag[0] == "table1":
                table = out
                steps.done("table 1 (beside the scenarios)")
            elif tag[0] == "closed":
                closed[tag[1]][tag[2]] = out
                steps.done(f"closed loop {tag[1]} on {tag[2]}")
                if svgs is not None and len(closed[tag[1]]) == 1 + len(engines):
                    futures[pool.submit(_timed, _closed_figures_job, tag[1], closed[tag[1]],
                                        engines, figures.closed_loop_svgs)] = (
                        "closed figures", tag[1])
            elif tag[0] == "closed figures":
                svgs[figures.closed_loop_key(tag[1])] = out
            elif tag[0] == "known":
                known_out[tag[1]] = out
                steps.done(f"known answer {tag[1]}")
            else:
                scen_out[out["scenario"]] = out
                steps.done(f"scenario {out['scenario']}")
    return table


def _closed_figures_job(scenario: str, done: dict, engines: tuple[str, ...],
                        draw: Callable) -> list[str]:
    """A closed-loop scenario's report figures (a pool job), from its models' runs: what the
    report would draw from the assembled results (``draw``: the report's closed_loop_svgs)."""
    from crossval.closedloop.study import assemble

    out = assemble(scenario, {m: done[m] for m in (REFERENCE, *engines)})
    return draw(out, engine_table(engines, {}))


def _prefork_imports(figures=None) -> None:
    """Import, before the pool forks its workers, what every worker would import again for
    itself: scipy.integrate (with scipy.optimize: 0.9-1.1 s a process here; the Lagrangian's
    integrator, the known cases' body search, and the parent's planted-bug trajectory need it)
    and, when the workers draw report figures (``figures``, the report's drawing functions),
    what drawing needs (``figures.prepare()``: matplotlib's pyplot, 1-1.9 s). Forked workers
    inherit the imported modules, so the work is done once instead of once per process."""
    import scipy.integrate  # noqa: F401

    if figures is not None:
        figures.prepare()


def _scenarios_phase(engines, options, steps: _Steps, checks: list[CheckResult],
                     table1_job: bool = False,
                     known: tuple[str, ...] = (),
                     known_not_run: dict | None = None,
                     svgs: dict | None = None,
                     closed: dict | None = None,
                     meanwhile: Callable[[], None] | None = None,
                     figures=None) -> tuple[dict, dict | None, dict]:
    """Every scenario on every engine, in ``options.jobs`` processes, and the ``known``
    known-answer cases beside them; with ``table1_job``, Table 1 too, as one more job submitted
    first (the longest one: the pool packs the others around it). Returns (scenario outputs,
    Table 1 result or None, known-answer outputs; a case whose job found no body of its shape
    is left out of them and named in ``known_not_run``). With ``svgs`` (a dict) and ``figures``
    (the report's drawing functions, :mod:`crossval.report.run_figures`), each scenario's
    report figures are drawn in its job and put there, {scenario: figures}. ``closed``:
    {closed-loop scenario: {}} to fill with {model: model_run's result}, one job per scenario
    and model (crossval.closedloop.study). ``meanwhile``: the parent's own work, called once the
    jobs are submitted (before them without a pool); a failure in it stops the workers."""
    scen_out, table, known_out = {}, None, {}
    closed = {} if closed is None else closed
    cl_jobs = [(c, m) for c in closed for m in (REFERENCE, *engines)]
    params = options.robot()  # the parameter file read once, not once per job
    figures = figures if svgs is not None else None
    draw = None if figures is None else figures.scenario_svgs
    args = [(s, engines, params, options.quick, draw) for s in options.scenarios]
    if options.jobs > 1 and len(args) + len(known) + len(cl_jobs) > 1:
        _prefork_imports(figures)
        pool = cf.ProcessPoolExecutor(max_workers=options.jobs, initializer=worker_initializer)
        try:
            futures = {}
            if table1_job:
                futures[pool.submit(_timed, _table1_result, params, options.seed,
                                    engines)] = ("table1",)
            # longest first (the pool then packs the short ones at the end): scenarios by
            # horizon, then the known-answer cases by their cost here; only the order changes
            for c, m in cl_jobs:  # about 4-9 s each: before the short ones
                futures[pool.submit(_timed, _closed_loop_job, c, m, params)] = ("closed", c, m)
            for a in sorted(args, key=lambda a: -get_scenario(a[0]).t_end):
                futures[pool.submit(_timed, _scenario_job, *a)] = ("scenario", a[0])
            for c in sorted(known, key=lambda c: -KNOWN_JOB_COST_S.get(c, 0.0)):
                futures[pool.submit(_timed, _known_job, c, engines, params)] = ("known", c)
            if meanwhile is not None:
                meanwhile()
            table = _collect(pool, futures, steps, engines, svgs, closed, known_out, scen_out,
                             figures)
        except BaseException:  # Ctrl-C or a failed job: stop the workers now, not after their jobs
            terminate(pool)
            raise
        pool.shutdown()
    else:
        if meanwhile is not None:
            meanwhile()
        _run_serially(args, known, cl_jobs, engines, params, steps, scen_out, known_out, closed)
    scen_out = {s: scen_out[s] for s in options.scenarios}
    for s, out in scen_out.items():
        figs = out.pop("svgs", None)
        if svgs is not None and figs is not None:
            svgs[s] = figs
    if known_not_run is not None:
        known_not_run.update({c: o["not_run"] for c, o in known_out.items() if "not_run" in o})
    known_out = {c: known_out[c] for c in known if "not_run" not in known_out[c]}
    for out in scen_out.values():
        checks += [CheckResult.from_dict(d) for d in out["results"]]
    checks += known_checks(known_out)
    return scen_out, table, known_out


#: The committed mutation result of the checking code (written by ``python mutation_testing/run.py``).
CHECKING_MUTATION_RESULT = Path(__file__).resolve().parents[2] / "mutation_testing" / "result.json"


def checking_code_mutation(path: Path = CHECKING_MUTATION_RESULT) -> dict | None:
    """The checking code's committed mutation score, for the report beside the physics mutants:
    date, command, tool, killed / total, survivors. None when crossval runs from an installed
    copy without the repository's ``mutation/`` folder; DataFileError if that file is broken."""
    if not path.exists():
        return None
    try:
        res = json.loads(path.read_text())
        out = {k: res[k] for k in ("date", "command", "tool", "total", "killed", "score",
                                   "target", "unexplained")}
        return {**out, "survivors": len(res["survivors"])}
    except (ValueError, KeyError, TypeError) as exc:
        raise DataFileError(f"{path}: not a mutation result ({type(exc).__name__}: {exc})") from None


def _mutations_phase(params, checks: list[CheckResult]) -> list[dict]:
    score, mres = planted_bugs.mutation_score(params, n=20)
    ran = [r for r in mres if not r.skipped]
    where = f"{len(ran)} planted bugs" + (f" ({len(mres) - len(ran)} not run: engine missing)"
                                          if len(ran) < len(mres) else "")
    checks.append(make_result("mutations", "mutations_missed", "*", where,
                              sum(not r.caught for r in ran),
                              details={"score": score, "caught": sum(r.caught for r in ran),
                                       "planted": len(ran)}))
    return [dataclasses.asdict(r) for r in mres]


def _scenarios_to_check(options: RunOptions, params: RobotParams) -> tuple[RunOptions, dict]:
    """(options with the scenarios that can be checked, {scenario: why not run})."""
    kept, not_run = checkable_scenarios(options.scenario_names(), params)
    if options.quick and options.scenarios is None:
        not_run.update({s: "not run with --quick (the paper's three scenarios only; crossval run "
                           "without --quick runs it)" for s in SCENARIOS if s not in QUICK_SCENARIOS})
    if not kept:
        raise ParameterError("--scenarios: no scenario can be checked for robot "
                             f"{params.name!r}: " + "; ".join(f"{k}: {v}" for k, v in not_run.items()))
    return dataclasses.replace(options, scenarios=kept), not_run


def _parent_phases(params, engines, options, n_configs, steps, checks, parent: dict,
                   svgs: dict | None, figures=None) -> None:
    """The parent's own phases, which no pool job depends on, run while the pool works: the
    models check and the matrices (their checks into ``checks``, before the scenarios'), the
    planted-bug mutations (into ``parent``, added after the closed loop's), and, with ``svgs``,
    the report's robot drawing and heat map (``figures.early_svgs``)."""
    t0 = steps.start("models check")
    _models_phase(params, engines, options, checks)
    steps.done("models check", "models", t0)
    t0 = steps.start("M, V, G against the Lagrangian")
    parent["mat"] = _matrices_phase(params, engines, n_configs, options.seed, checks)
    steps.done("M, V, G against the Lagrangian", "matrices", t0)
    if options.mutations:
        t0 = steps.start("mutations")
        parent["mutation_rows"] = _mutations_phase(params, parent["mutation_checks"])
        steps.done("mutations", "mutations", t0)
    if svgs is not None:  # the report's first figures (and its imports: matplotlib 1.5 s)
        svgs.update(figures.early_svgs(params.as_dict(), parent["mat"]["heatmaps"]))


def run_validation(options: RunOptions, progress: Progress = _noop,
                   svgs: dict | None = None, figures=None) -> dict:
    """Run every area; returns the results dict (see report/schema.json). With ``svgs`` (a
    dict) and ``figures`` (the report's drawing functions: :mod:`crossval.report.run_figures`),
    each scenario's report figures are drawn in its worker, beside the other jobs, and put
    there for :func:`crossval.report.write_outputs` (they are not part of the results)."""
    if (svgs is None) != (figures is None):
        raise ValueError("run_validation: svgs and figures go together (the figures drawn, "
                         "and the report's functions drawing them)")
    options.validate()
    params = options.robot()
    options, not_run = _scenarios_to_check(options, params)
    engines, missing = resolve_engines(options)
    n_configs = 20 if options.quick else options.n_configs
    started = time.perf_counter()
    checks: list[CheckResult] = []
    known, known_not_run = known_cases_for(options)
    from crossval.closedloop.study import assemble, closed_not_run

    closed: dict = {c: {} for c in options.closed_loop_names()}
    steps = _Steps(progress, 2 + len(options.scenarios) + len(known) + int(options.mutations) + 1
                   + len(closed) * (1 + len(engines)))

    parent: dict = {"mutation_rows": [], "mutation_checks": []}

    def meanwhile() -> None:
        _parent_phases(params, engines, options, n_configs, steps, checks, parent, svgs, figures)

    t0 = time.perf_counter()
    beside = not options.quick and options.jobs > 1 and len(options.scenarios) > 1
    scen_out, table, known_out = _scenarios_phase(engines, options, steps, checks,
                                                  table1_job=beside, known=known,
                                                  known_not_run=known_not_run, svgs=svgs,
                                                  closed=closed, meanwhile=meanwhile,
                                                  figures=figures)
    mat, mutation_rows = parent["mat"], parent["mutation_rows"]
    closed_out = {c: assemble(c, {m: done[m] for m in (REFERENCE, *engines)})
                  for c, done in closed.items()}
    for out in closed_out.values():
        checks += [CheckResult.from_dict(d) for d in out.pop("results")]
    checks += parent["mutation_checks"]
    steps.timings["scenarios, known answers" + (" and table1" if beside else "")
                  + " (the models, matrices and mutations beside them)"] = time.perf_counter() - t0
    if beside:
        _table1_checks(table, checks)
    else:
        t0 = steps.start("table 1")
        table = _table1(options, checks, engines)
        steps.done("table 1", "table1", t0)
    timings = {**steps.timings, "total": time.perf_counter() - started}
    results = {
        "schema_version": SCHEMA_VERSION,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "options": {**dataclasses.asdict(options), "engines": list(engines), "n_configs": n_configs},
        "versions": {**versions(), **mat["versions"]},
        "engines": engine_table(engines, missing),
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count()},
        "params": params.as_dict(),
        "model_hashes": model_hashes(params),
        "engine_settings": {REFERENCE: reference_settings(), **mat["settings"]},
        "tolerances": [dataclasses.asdict(t) for t in TOLERANCES.values()],
        "checks": [c.as_dict() for c in checks],
        "summary": {**summarize(checks), "engines_run": list(engines), "engines_missing": missing,
                    "scenarios_not_run": not_run},
        "matrices": {"entrywise_max_abs": mat["heatmaps"], "paper_literal_min_rel": mat["literal"],
                     "n_configs": n_configs},
        "scenarios": {s: {k: v for k, v in out.items() if k != "results"}
                      for s, out in scen_out.items()},
        "known_answers": {"cases": known_out, "not_run": known_not_run,
                          "energy_work": energy_work_summary(checks)},
        "closed_loop": {"scenarios": closed_out, "not_run": closed_not_run(closed, options.quick)},
        "mutations": mutation_rows,
        "checking_code_mutation": checking_code_mutation(),
        "table1": table,
        "timings_s": timings,
    }
    results["findings"] = findings(results)
    return results


def known_cases_for(options: RunOptions) -> tuple[tuple[str, ...], dict]:
    """(the known-answer cases this run runs, {case: why not} for the others): ``--quick`` runs
    :data:`crossval.known.cases.QUICK_CASES`. A robot without the shape a case needs (no
    pendulum angles give it) is found by the case's job (:func:`_known_job`) and named with the
    reason there, never counted as a pass."""
    from crossval.known import cases as known_cases

    kept, not_run = [], {}
    for case in known_cases.CASES:
        if options.quick and case not in known_cases.QUICK_CASES:
            not_run[case] = "not run with --quick (crossval run without --quick runs it)"
        else:
            kept.append(case)
    return tuple(kept), not_run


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


def load_sweep(out_dir) -> dict | None:
    """The summary of an earlier ``crossval sweep --out DIR`` in the same folder, if any, for
    the report's sweep section (its figures are the sweep's own, with their settings)."""
    path = Path(out_dir) / "sweep_summary.json"
    if not path.exists():
        return None
    try:
        summary = json.loads(path.read_text())
        summary["distributions"], summary["worst"]  # noqa: B018 - the keys the report reads
    except (ValueError, KeyError, TypeError) as exc:
        raise DataFileError(f"{path}: not a crossval sweep summary ({exc})") from None
    return {"source": str(path), "summary": summary}


def _table1(options: RunOptions, checks: list[CheckResult], engines: tuple[str, ...]):
    """Table 1 with its engine cross-check; skipped with --quick (its optimisations take ~20 s
    whatever the sample count; ``crossval table`` computes it alone)."""
    if options.quick:
        return None
    result = _table1_result(options.robot(), options.seed, engines)
    _table1_checks(result, checks)
    return result


def _table1_result(params: RobotParams, seed: int, engines: tuple[str, ...]) -> dict:
    """Table 1 of a robot (a pool job in ``crossval run``, or called in this process)."""
    from crossval.studies import table1

    return table1.compute_table(params, seed=seed, engines=engines)


def _table1_checks(result: dict, checks: list[CheckResult]) -> None:
    """The engines' cross-check of Table 1's geometry, as checks."""
    from crossval.studies import table1

    for item in table1.engine_checks(result):
        checks.append(make_result("table1", "table1_engine_crosscheck", item["engine"],
                                  item["where"], item["value"]))


def reference_settings() -> dict:
    """The Lagrangian reference's integrator settings (read from crossval.lagrangian)."""
    return {"integrator": "DOP853", "rtol": lagrangian.DEFAULT_RTOL, "atol": lagrangian.DEFAULT_ATOL}


def findings(results: dict) -> list[dict]:
    """Where the paper is not reproduced or is wrong, each with its evidence (from results)."""
    from crossval.studies import findings as findings_module

    return findings_module.collect(results)
