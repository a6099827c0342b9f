"""`crossval run`: the whole validation, as data (no printing, no files; see cli.py, report/).

Every registered check family with a run part (:mod:`crossval.families.registry`) plans its
jobs (:class:`crossval.families.base.Job`); the jobs run in ``jobs`` processes (longest first,
so the pool packs the short ones at the end), those marked ``in_parent`` here while the pool
works; each family then collects its checks and its sections of the results, in family order.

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
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from crossval import __version__, models
from crossval.checks.matrices import DEFAULT_SEED
from crossval.checks.results import CheckResult, summarize
from crossval.checks.tolerances import TOLERANCES
from crossval.engines import (
    available_engines,
    engine_class,
    engine_names,
    reference_engine,
)
from crossval.errors import DataFileError, ParameterError
from crossval.families.base import Job, RunContext
from crossval.families.common.loaded import engine_table
from crossval.families.registry import with_part
from crossval.foundations.interrupt import check as check_interrupt
from crossval.foundations.params import RobotParams, resolve_params
from crossval.foundations.scenarios import SCENARIOS, get_scenario
from crossval.foundations.workers import terminate, worker_initializer

SCHEMA_VERSION = "1.1"
#: ``crossval run --quick``'s scenarios: the paper's own three (Sect. 4, Figs. 4-6).
QUICK_SCENARIOS = ("paper_free", "paper_single", "paper_double")


@dataclass
class RunOptions:
    """What to run. ``quick`` caps scenario horizons at 1 s, uses 20 configurations, runs the
    paper's three scenarios unless ``scenarios`` names them (QUICK_SCENARIOS; the others are
    named as not run), the quick known-answer cases, no closed loop and no Table 1.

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


# -- provenance ------------------------------------------------------------------------------------
CORE_PACKAGES = ("numpy", "scipy", "sympy", "jinja2", "matplotlib")


def versions() -> dict[str, str]:
    """crossval (and the git commit it runs from, :func:`git_commit`), Python and the core
    packages (each engine reports its own: versions())."""
    from crossval.foundations.provenance import git_commit

    out = {"crossval": __version__, "crossval_commit": git_commit(),
           "python": platform.python_version()}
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



# -- the jobs --------------------------------------------------------------------------------------
#: The prefix of the per-family job sums in ``timings_s`` (they exceed the run's wall time when
#: the jobs run side by side).
JOBS_PREFIX = "jobs, summed over the workers: "


class _Steps:
    """Progress over the run's jobs and each family's job seconds, summed where they ran."""

    def __init__(self, progress: Progress, total: int):
        self.progress, self.total, self.count = progress, total, 0
        self.timings: dict[str, float] = {}

    def start(self, job: Job) -> None:
        if job.label:
            self.progress(job.label, self.count, self.total)

    def done(self, family: str, job: Job, seconds: float, in_parent: bool) -> None:
        key = family if in_parent else f"{JOBS_PREFIX}{family}"
        self.timings[key] = self.timings.get(key, 0.0) + seconds
        if job.label:
            self.count += 1
            self.progress(job.label, self.count, self.total)


def _timed(fn, *args):
    """Run a job: (fn(*args), its wall time in s), measured where it runs."""
    t0 = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t0


def _prefork_imports(draw: bool) -> None:
    """Import, before the pool forks its workers, what every worker would import again for
    itself: scipy.integrate (with scipy.optimize: 0.9-1.1 s a process; the reference's
    integrator and the known cases' body search need it) and, when the jobs draw report figures,
    matplotlib's pyplot (1-1.9 s). Forked workers inherit the imported modules."""
    import scipy.integrate  # noqa: F401

    if draw:
        from crossval.families.common.figures import prepare

        prepare()


class _Jobs:
    """Every family's planned jobs, run, their outputs filed per family ({name: {key: out}})."""

    def __init__(self, ctx: RunContext, plans: dict, parts: dict, steps: _Steps):
        self.ctx, self.plans, self.parts, self.steps = ctx, plans, parts, steps
        self.outputs: dict[str, dict] = {name: {} for name in plans}

    def _file(self, family: str, job: Job, out, seconds: float, in_parent: bool) -> list:
        self.outputs[family][job.key] = out
        self.steps.done(family, job, seconds, in_parent)
        follow = self.parts[family].followups(self.ctx, self.plans[family], job.key,
                                              self.outputs[family])
        return [(family, j) for j in follow]

    def _serially(self, jobs: list) -> None:
        while jobs:
            family, job = jobs.pop(0)
            self.steps.start(job)
            out, secs = _timed(job.fn, *job.args)
            check_interrupt()
            jobs += self._file(family, job, out, secs, job.in_parent)

    def run(self, n_workers: int) -> None:
        here = [(f, j) for f, p in self.plans.items() for j in p.jobs if j.in_parent]
        pool_jobs = [(f, j) for f, p in self.plans.items() for j in p.jobs if not j.in_parent]
        pool_jobs.sort(key=lambda fj: -fj[1].cost_s)  # stable: plan order among equal costs
        if n_workers < 2 or len(pool_jobs) < 2:
            self._serially(here + pool_jobs)
            return
        _prefork_imports(self.ctx.draw)
        pool = cf.ProcessPoolExecutor(max_workers=n_workers, initializer=worker_initializer)
        try:
            futures = {pool.submit(_timed, j.fn, *j.args): (f, j) for f, j in pool_jobs}
            self._serially(here)
            while futures:
                done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
                check_interrupt()  # a Ctrl-C swallowed since the last job (foundations/interrupt.py)
                for fut in done:
                    family, job = futures.pop(fut)
                    out, secs = fut.result()
                    for f, j in self._file(family, job, out, secs, False):
                        futures[pool.submit(_timed, j.fn, *j.args)] = (f, j)
        except BaseException:  # Ctrl-C or a failed job: stop the workers now, not after their jobs
            terminate(pool)
            raise
        pool.shutdown()


# -- the run ---------------------------------------------------------------------------------------
def run_validation(options: RunOptions, progress: Progress = _noop,
                   svgs: dict | None = None) -> dict:
    """Run every family; returns the results dict (see report/schema.json). With ``svgs`` (a
    dict) the jobs also draw their report figures and put them there for
    :func:`crossval.report.write_outputs` (they are not part of the results)."""
    options.validate()
    params = options.robot()
    engines, missing = resolve_engines(options)
    started = time.perf_counter()
    ctx = RunContext(options, params, engines, reference_engine(), draw=svgs is not None)
    parts = {f.name: f.run for f in with_part("run")}
    plans = {name: part.plan(ctx) for name, part in parts.items()}
    recorded = {**dataclasses.asdict(options), "engines": list(engines)}
    for plan in plans.values():
        recorded.update(plan.options)
    steps = _Steps(progress, sum(bool(j.label) for p in plans.values() for j in p.jobs))
    jobs = _Jobs(ctx, plans, parts, steps)
    jobs.run(options.jobs)

    checks: list[CheckResult] = []
    results: dict = {}
    summary: dict = {}
    provenance: dict = {"versions": versions(), "engine_settings": {}}
    for name, part in parts.items():
        keys = [j.key for j in plans[name].jobs]
        outs = jobs.outputs[name]
        ordered = {k: outs[k] for k in keys if k in outs} | {k: v for k, v in outs.items()
                                                              if k not in keys}
        got = part.collect(ctx, plans[name], ordered, list(checks))
        checks += got.checks
        results.update(got.data)
        summary.update(got.summary)
        if svgs is not None:
            svgs.update(got.svgs)
        for key, value in got.provenance.items():
            provenance.setdefault(key, {}).update(value)
    out = {
        "schema_version": SCHEMA_VERSION,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "options": recorded,
        "versions": provenance["versions"],
        "engines": engine_table(engines, missing),
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count()},
        "params": params.as_dict(),
        "model_hashes": model_hashes(params),
        "engine_settings": provenance["engine_settings"],
        "tolerances": [dataclasses.asdict(t) for t in TOLERANCES.values()],
        "checks": [c.as_dict() for c in checks],
        "summary": {**summarize(checks), "engines_run": list(engines), "engines_missing": missing,
                    **summary},
        **results,
        "timings_s": {**steps.timings, "total": time.perf_counter() - started},
    }
    out["findings"] = findings(out)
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


def findings(results: dict) -> list[dict]:
    """Where the paper is not reproduced or is wrong, each with its evidence (from results)."""
    from crossval.studies import findings as findings_module

    return findings_module.collect(results)
