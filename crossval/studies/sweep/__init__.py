"""Validation at scale: seeded randomized sweeps on Dask, over every check family with a sweep
part, with shrinking of the failures found.

A sweep draws each family's random cases from one seed (``crossval sweep -n N`` the default
family's, the random scenarios; ``--known K``, ``--closed-loop K`` the others'; the families
and their cases: :class:`crossval.families.base.SweepPart`, e.g.
:mod:`crossval.families.scenarios.sweep`). A case's own seed comes from a
``numpy.random.SeedSequence`` of the sweep seed, and its family rebuilds the case from that seed
alone (``--case SEED``, ``--known-case SEED``), so any case can be reproduced without the sweep
it came from. Cases are pure and picklable.

Engines (:mod:`crossval.families.common.sweep_engines`): by default every registered engine
whose adapter loads (:func:`crossval.engines.available_engines`), so a plugin engine registered
by entry point runs through the sweep unchanged; a named engine that does not load is an
``error`` row per case with its reason. Each runs at its default settings, and every case runs
on the reference (:data:`REFERENCE`) too.

Execution (:mod:`.study`, :mod:`.cluster`). One runner for every family: each case is one task,
its family's module-level task function, which takes the case and returns a plain dict. It
catches every exception, and a per-case wall-clock limit
(:mod:`crossval.families.common.deadline`: a watchdog thread raising ``CaseTimeout`` in the
task's thread) turns a stuck case into ``timeout`` rows. A task whose worker dies leaves
``error`` rows with that case's seed; on Dask, a task stuck in C code past its deadline (which
the exception cannot interrupt) leaves ``timeout`` rows with its seed and its worker restarted
(:mod:`.cluster`, which also keeps at most one task per worker thread in flight). A worker
process loads each engine once per model parameters (:func:`get_cached_engine`).
``scheduler=None`` starts a ``dask.distributed.LocalCluster`` (processes, one thread per
worker). An address uses an existing scheduler unchanged, and ``"serial"`` runs the same task
function in this process.

Results (:mod:`crossval.families.common.rows`, :mod:`.summary`): one row per case x model (a
closed-loop case: per model and check), the reference's own rows included, worst first, the
families' rows in one table. They are written as ``sweep_results.csv`` and
``sweep_summary.json`` (:func:`sweep_summary`: per engine, quantity and case kind the min,
median, p90 and max of each error against its bound, plus the worst cases with the command
that reproduces them; non-finite numbers as "inf"/"nan" strings,
:mod:`crossval.foundations.jsonio`). Failures of the families that shrink are shrunk and
printed as ready-to-paste pytest tests.

Planted bugs (``mutation=``), so that tests can check the sweep finds them: an adapter mutant
of :mod:`crossval.engines.adapter_mutants` (e.g. ``flipped_rolling_sign``) or
``bob_mass:<engine>`` (:mod:`crossval.families.common.sweep_planted_failures`).
"""

from crossval.checks.trajectories import REFERENCE
from crossval.families.common.deadline import DEFAULT_TIMEOUT, CaseTimeout, Deadline
from crossval.families.common.rows import DISTANCES, QUANTITIES, STATUSES, sort_rows
from crossval.families.common.sweep_cases import DEFAULT_SEED, DEFAULT_T_END
from crossval.families.common.sweep_engines import (
    default_engines,
    drop_cached,
    get_cached_engine,
    resolve_engines,
)
from crossval.families.common.sweep_planted_failures import (
    BOB_MASS,
    MUTATION_MASS_FACTOR,
    check_mutation,
    describe_mutations,
)
from crossval.studies.sweep.cli import add_cli
from crossval.studies.sweep.cluster import run_cases
from crossval.studies.sweep.study import run_family, run_sweep
from crossval.studies.sweep.summary import (
    CSV_NAME,
    JSON_NAME,
    format_summary,
    reproduce_command,
    sweep_summary,
    write_outputs,
)

__all__ = [
    "BOB_MASS",
    "CSV_NAME",
    "DEFAULT_SEED",
    "DEFAULT_TIMEOUT",
    "DEFAULT_T_END",
    "DISTANCES",
    "JSON_NAME",
    "MUTATION_MASS_FACTOR",
    "QUANTITIES",
    "REFERENCE",
    "STATUSES",
    "CaseTimeout",
    "Deadline",
    "add_cli",
    "check_mutation",
    "default_engines",
    "describe_mutations",
    "drop_cached",
    "format_summary",
    "get_cached_engine",
    "reproduce_command",
    "resolve_engines",
    "run_cases",
    "run_family",
    "run_sweep",
    "sort_rows",
    "sweep_summary",
    "write_outputs",
]
