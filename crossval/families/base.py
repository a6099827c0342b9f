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

A complete family with all four places (run, sweep, oracle, report) and its own tolerance
row, checking M(q)[3, 3] against the total mass on every model, is the plugin package
``tests/family_plugin_pkg/crossval_massfact`` of crossval's repository.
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
    ``help``, ``case_help``: the help of those two options. ``noun``: what the summary's first
    line calls its cases ("3 known-answer"). ``default_count``: the default family's count when
    the command line gives no family's count. ``shrinks``: whether :meth:`shrink` applies.

    A row, a worst-case entry of the summary or a case is this family's when :meth:`owns` says
    so; the default family's are those no other family owns.
    """

    option: str | None = None
    kinds: tuple[str, ...] = ()
    help: str = ""
    case_help: str = ""
    noun: str = ""
    default_count: int = 0
    shrinks: bool = False

    @property
    def key(self) -> str | None:
        """``option`` as a Python name (``closed-loop``: ``closed_loop``): the key of its count in
        a sweep's settings and on the command line (its cases: ``<key>_cases``), and the row
        column naming its cases; None for the default family."""
        return None if self.option is None else self.option.replace("-", "_")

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
        """Settings of this family's part of a sweep, recorded in its results (added to, or
        replacing, ``n``, ``seed``, ``engines``, ``t_end`` None, ``timeout_s``, ``mutation``)."""
        return {}

    def engines(self, engines: tuple[str, ...]) -> tuple[str, ...]:
        """The models besides the reference that its cases run on, given the sweep's engines
        (the same by default)."""
        return tuple(engines)

    def run_case(self, case, engines=None, *, mutation: str | None = None,
                 timeout: float | None = None) -> list[dict]:
        """One case's rows, run in this process (what :meth:`task` runs in a worker; ``timeout``
        s, None: no limit). Never raises for a failing case."""
        raise NotImplementedError

    def shrink(self, case, engine: str, *, mutation: str | None = None,
               timeout: float | None = None) -> dict:
        """The smallest case that still fails like ``case`` on ``engine``, with a ready-to-paste
        test (``"pytest"``) and what was shrunk; only where :attr:`shrinks`."""
        raise NotImplementedError

    def owns(self, item) -> bool:
        """Whether a row or worst-case entry (a dict) or a case is this family's: by default,
        one whose :attr:`key` column or attribute is set (never, for the default family)."""
        if self.key is None:
            return False
        value = item.get(self.key) if isinstance(item, dict) else getattr(item, self.key, None)
        return bool(value)

    def command(self, seed: int, settings: dict) -> str:
        """``crossval sweep --<option>-case SEED`` (``--case SEED``): the command that reruns the
        case of ``seed`` in a sweep of ``settings`` (without its engines and mutation)."""
        option = "--case" if self.option is None else f"--{self.option}-case"
        return f"crossval sweep {option} {seed}"

    def worst_fields(self, row: dict) -> dict:
        """What a worst-case entry of the summary adds from this family's ``row``: by default its
        :attr:`key` column."""
        return {self.key: row[self.key]} if self.key and row.get(self.key) else {}

    def worst_text(self, entry: dict) -> tuple:
        """(case, what) of a worst-case line: the case number (with the entry's :attr:`key`
        value in brackets) and its failing quantities, else its message, else "pass"."""
        case = entry["case"]
        if self.key and entry.get(self.key):
            case = f"{case} ({entry[self.key]})"
        return case, entry["failing"] or entry["message"] or "pass"


@dataclass(frozen=True)
class FileFormat:
    """A kind of file a family's oracle part checks (``crossval check FILE``) and how its content
    tells it from the other kinds: a JSON object with the top-level key ``json_key``, or a CSV
    whose column header (the first line not blank or a comment) has one of ``columns`` (the
    columns only this kind has); a header with the columns of two kinds or of none is told by
    its ``# units: ...`` comment, ``units`` (compared without spaces)."""

    kind: str
    columns: frozenset[str] = frozenset()
    units: str | None = None
    json_key: str | None = None


@dataclass
class FileChecked:
    """What checking one file gives the oracle's report: the name it is reported under, its
    checks (:class:`crossval.grading.verdict.OracleCheck`, in order), whether the quick horizons
    were used and the name of the robot (``RobotParams.name``) it was checked against."""

    implementation: str
    checks: list
    quick: bool = False
    robot: str = "paper"


class OraclePart:
    """A family's part of the oracle: the checks it offers a Python submission
    (``crossval.oracle.check``, ``run_check``, the pytest plugin) and the files it checks
    (``crossval check FILE``).

    ``option``: the keyword of ``crossval.oracle.check`` and ``check_names`` that leaves this
    family's checks out when False (``check(impl, known=False)``); None: always in.
    ``mandatory``: the methods every submission must have (``check`` refuses one without them,
    naming them). ``formats``: the kinds of file :meth:`check_file` checks.
    """

    option: str | None = None
    mandatory: tuple[str, ...] = ()
    formats: tuple[FileFormat, ...] = ()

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

    def check_file(self, kind: str, path, **options) -> FileChecked:
        """Check the file ``path`` of one of :attr:`formats` (``kind``); ``options``: that
        kind's (``scenario``, ``quick``, ``tier``, ``params``, ...). A file that cannot be used
        raises a one-line ``crossval.errors.DataFileError`` naming the file, row and column."""
        raise NotImplementedError

    def file_scenario(self, kind: str, path) -> str | None:
        """The scenario the header of the file ``path`` (``kind``) names (``scenario=NAME``),
        None when it names none; DataFileError for a file that cannot be used."""
        return None

    def file_samples(self, kind: str, path, **options) -> dict:
        """The submission's samples in the file ``path`` (``kind``) for the conformance page's
        figures: {check name: {"t": (n,) s, "q": (n, 9)}}; {} when it has none."""
        return {}

    def public(self) -> dict[str, Callable]:
        """Functions this family adds to :mod:`crossval.oracle` by name (``from crossval.oracle
        import NAME``), e.g. a writer of the files it checks."""
        return {}


class ReportPart:
    """A family's part of the report: one section (``anchor``, ``title``, a Jinja template
    ``template``: a file name under a template folder or the source text itself). The
    template is the section's body, rendered with :meth:`section`'s data; the report puts it
    in ``<section id="ANCHOR" data-section="ANCHOR"><h2>TITLE</h2> ... </section>`` and names
    the anchor in its navigation."""

    anchor: str = ""
    title: str = ""
    template: str = ""
    #: a folder of templates (None: crossval's own report/templates/sections)
    template_dir: str | None = None
    #: the check quantities of this family in the first screen's agreement table (per quantity
    #: and engine the check nearest its bound), in order
    agreement: tuple[str, ...] = ()
    #: a template (as :attr:`template`) of this family's part of the first screen, placed after
    #: the agreement table and rendered with :attr:`ReportSummary.data`; "" for none
    summary_template: str = ""

    def section(self, results: dict, svgs: dict | None = None) -> dict | None:
        """The template's data for these results (None: nothing to show in this run).
        ``svgs``: the figures already drawn, by key (those of :meth:`figures` among them)."""
        return None

    def figures(self, results: dict, svgs: dict) -> dict:
        """The figures :meth:`section` shows that ``svgs`` lacks, to be drawn: {key: (figure
        function, args)} for a key of one figure, {key: [(function, args), ...]} for a key of
        several. The report draws every family's at once (in worker processes when each
        function is a module-level one) and hands them to :meth:`section` in ``svgs`` under
        the same keys (an SVG string, or a list in the jobs' order); none by default."""
        return {}

    def summary(self, results: dict) -> ReportSummary:
        """This family's part of the report's first screen (nothing by default)."""
        return ReportSummary()

    def links(self, finding: dict, results: dict) -> list[tuple[str, str]]:
        """(label, "#anchor") of the places in this family's section that a finding's evidence
        comes from (``finding``: one of ``results["findings"]``); none by default."""
        return []

    def frames(self, results: dict) -> dict:
        """{case: its animation} of the cases this family animates, for the report's animation:
        {"t": [s], "R": m, "source": str, "models": {model: {"centre": [[x, y, z]] m, "bobs":
        [[[x, y, z] per bob]] m}}}; none by default."""
        return {}


@dataclass
class ReportSummary:
    """A family's part of the report's first screen, each part optional: ``verdict``, its
    sentence in the verdict paragraph; ``areas``, {check area: what its count means, in
    words} for the per-area table, and ``area_links``, {area: "#anchor"} for the areas named
    with a link to the section; ``rows``, rows added under that table, each {"label", "href"
    ("" for none), "text", "meaning", "severity"}; ``not_run``, {case: why} of its cases not
    run, named under the verdict ("<title> not run (not a pass)"); ``quick``, what
    ``crossval run --quick`` changes in this family, a clause of the quick run's note (text or
    ``markupsafe.Markup``); ``data``, the data of :attr:`ReportPart.summary_template`."""

    verdict: str = ""
    areas: dict[str, str] = field(default_factory=dict)
    area_links: dict[str, str] = field(default_factory=dict)
    rows: list[dict] = field(default_factory=list)
    not_run: dict[str, str] = field(default_factory=dict)
    quick: str = ""
    data: dict | None = None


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
    #: tolerance rows of the family's own quantities (:class:`crossval.checks.tolerances.
    #: Tolerance`), added to the one table when the family is registered
    tolerances: tuple = ()
    #: where the family comes from: "crossval" or the distribution that registered it
    source: str = "crossval"
