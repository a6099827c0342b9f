"""The shape of a check family: what `crossval run`, `crossval sweep`, the oracle and the report
need from one kind of check, and nothing they know of any kind by name.

A :class:`Family` has a name and up to five parts, each optional:

* ``run`` (:class:`RunPart`): the fixed cases of ``crossval run`` as :class:`Job` s, and the
  checks and results section made from their outputs;
* ``sweep`` (:class:`SweepPart`): seeded random cases for ``crossval sweep``, the task that runs
  one of them on the models, and its rows;
* ``oracle`` (:class:`OraclePart`): the checks a submission (a Python object) gets, graded on
  the oracle's tiers;
* ``report`` (:class:`ReportPart`): its report section (data for a template; nothing computed
  in the template);
* ``findings`` (:class:`FindingsPart`): where the paper is not reproduced or is wrong, read
  from the results, each with its evidence.

Jobs and sweep tasks run in worker processes (a process pool, Dask), so what they call is a
module-level function and its arguments are picklable. Built-in families are listed in
:data:`crossval.families.registry.BUILTIN`; an installed package adds one through the
``crossval.families`` entry-point group (an object or a function returning one).

Example, a family with one check of a model fact (the total mass, kg) on every model::

    from crossval.checks.results import make_result
    from crossval.families.base import Collected, Family, Job, Plan, RunPart

    def total_mass(name, params):
        from crossval.engines import get_engine
        return get_engine(name, params).total_mass()

    class MassRun(RunPart):
        def plan(self, ctx):
            return Plan([Job(("mass", m), total_mass, (m, ctx.params), label=f"mass on {m}")
                         for m in ctx.engines])
        def collect(self, ctx, plan, outputs, earlier):
            checks = [make_result("mass", "mass_error", key[1], "total mass",
                                  abs(out - ctx.params.total_mass)) for key, out in outputs.items()]
            return Collected(checks=checks, data={"mass": {k[1]: v for k, v in outputs.items()}})

    FAMILY = Family("mass", "Total mass", run=MassRun())
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from crossval.checks.results import CheckResult
from crossval.foundations.params import RobotParams


@dataclass(frozen=True)
class Job:
    """One unit of ``crossval run``'s work: ``fn(*args)``, picklable, returning the output that
    :meth:`RunPart.collect` receives under ``key`` (a tuple unique within the family).

    ``cost_s`` (wall seconds, an estimate) orders the pool's jobs, longest first; ``in_parent``
    runs the job in the run's own process while the pool works (what loads every engine once:
    the matrices, the models check), in family order."""

    key: tuple
    fn: Callable[..., Any]
    args: tuple = ()
    label: str = ""
    cost_s: float = 1.0
    in_parent: bool = False


@dataclass
class Plan:
    """A family's jobs for one run. ``options``: the run options it narrowed (e.g. the scenarios
    that can be checked for this robot), recorded in the results' ``options``; ``found``: what
    planning found that :meth:`RunPart.collect` needs (e.g. the cases not run, with why)."""

    jobs: list[Job] = field(default_factory=list)
    options: dict[str, Any] = field(default_factory=dict)
    found: dict[str, Any] = field(default_factory=dict)


@dataclass
class Collected:
    """What a family adds to the results of one run: its checks (in order), its sections of
    ``results.json`` ({top-level key: value}), entries of the results' ``summary`` (e.g. the
    cases not run, with why: named in the report, never counted as a pass), the report figures
    drawn in its jobs ({key: [svg]}), and provenance read from the engines it loaded
    ({"versions": {...}, "engine_settings": {...}})."""

    checks: list[CheckResult] = field(default_factory=list)
    data: dict[str, Any] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)
    svgs: dict[str, list[str]] = field(default_factory=dict)
    provenance: dict[str, dict] = field(default_factory=dict)


@dataclass(frozen=True)
class RunContext:
    """What every family's run part is given: the run's options (``crossval.studies.run.
    RunOptions``), the robot, the engines that run (the reference not among them), the
    reference's name, and whether jobs draw their report figures (``draw``)."""

    options: Any
    params: RobotParams
    engines: tuple[str, ...]
    reference: str
    draw: bool = False

    @property
    def models(self) -> tuple[str, ...]:
        """The reference and every engine that runs."""
        return (self.reference, *self.engines)


class RunPart:
    """A family's part of ``crossval run``. Override :meth:`plan` and :meth:`collect`."""

    def plan(self, ctx: RunContext) -> Plan:
        raise NotImplementedError

    def followups(self, ctx: RunContext, plan: Plan, key: tuple, outputs: dict) -> list[Job]:
        """Jobs to add once the job ``key`` is done (``outputs``: the family's outputs so far),
        e.g. the figures of a case whose last model is done. None by default."""
        return []

    def collect(self, ctx: RunContext, plan: Plan, outputs: dict[tuple, Any],
                earlier: list[CheckResult]) -> Collected:
        """The family's checks and sections from its jobs' outputs ({job key: output}, in the
        order of ``plan``'s jobs); ``earlier``: the checks of the families before it."""
        raise NotImplementedError


class SweepPart:
    """A family's part of ``crossval sweep``: seeded random cases and the task running one.

    ``option``: the command-line name of its case count (``--known N``) and of its single cases
    by seed (``--known-case SEED``); None for the sweep's default family (``-n``, ``--case``).
    ``kinds``: the row kinds its cases have (the summary's distributions, in this order).
    """

    option: str | None = None
    kinds: tuple[str, ...] = ()
    help: str = ""

    def cases(self, n: int, seed: int, first_index: int = 0, t_end: float | None = None) -> list:
        """``n`` cases drawn from ``seed`` (indices from ``first_index``); each has ``index``,
        ``seed`` and ``as_dict()``."""
        raise NotImplementedError

    def case(self, case_seed: int, t_end: float | None = None):
        """The one case of ``case_seed`` (``--<option>-case SEED``)."""
        raise NotImplementedError

    def task(self) -> Callable:
        """The module-level function (picklable) run per case: ``task(case, engines, mutation,
        timeout) -> {"case", "rows", "case_wall_s", ...}``."""
        raise NotImplementedError

    def settings(self, n: int, t_end: float | None) -> dict:
        """Settings of this family's part of a sweep, recorded in its results."""
        return {}


class OraclePart:
    """A family's part of the oracle: the checks it offers a Python submission."""

    def names(self, scenarios: Sequence[str] | None = None) -> list[str]:
        """The check names (``crossval.oracle.check_names``); ``scenarios`` narrows the
        trajectory-like ones."""
        return []

    def offers(self, name: str) -> bool:
        return name in self.names()

    def required(self, name: str) -> tuple[str, ...]:
        """The submission's methods the check ``name`` needs."""
        return ()

    def run(self, impl, name: str, quick: bool = False, *, tier: str | None = None, **kw):
        """The :class:`crossval.grading.verdict.OracleCheck` of ``name`` on ``impl``."""
        raise NotImplementedError


class ReportPart:
    """A family's part of the report: one section (``anchor``, ``title``, a Jinja template
    ``template``: a file name under a template folder or the source text itself)."""

    anchor: str = ""
    title: str = ""
    template: str = ""
    #: a folder of templates (None: crossval's own report/templates/sections)
    template_dir: str | None = None

    def section(self, results: dict, svgs: dict | None = None) -> dict | None:
        """The template's data for these results (None: nothing to show in this run)."""
        return None


class FindingsPart:
    """A family's findings: where the paper is not reproduced or is wrong."""

    def collect(self, results: dict) -> list[dict]:
        """The findings these results support, each {"title", "verdict", "evidence", ...}."""
        return []


@dataclass(frozen=True)
class Family:
    """One kind of check: a name (lowercase, ``[a-z0-9_]``), a title, and its parts."""

    name: str
    title: str
    run: RunPart | None = None
    sweep: SweepPart | None = None
    oracle: OraclePart | None = None
    report: ReportPart | None = None
    findings: FindingsPart | None = None
    #: where the family comes from: "crossval" or the distribution that registered it
    source: str = "crossval"
