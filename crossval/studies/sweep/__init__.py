"""Validation at scale: seeded randomized sweeps on Dask, with shrinking of the failures found.

A sweep draws N random cases from one seed. Case k's own seed comes from
``numpy.random.SeedSequence(seed).spawn(N)[k]``, and :func:`make_case` rebuilds the case from that
seed alone, so any case can be reproduced without the sweep it came from. A case is a pure,
picklable :class:`Case` (:mod:`.cases`). It holds:

* pose: a uniformly random rotation (rejected while |sin theta| < ``MIN_SIN_THETA`` = 0.3, away
  from gimbal lock of the paper's z-x-z angles), x, y in [-2, 2] R, pendulum angles in [-pi, pi];
* rates: the world angular velocity of the shell, a rolling part of speed up to pi/2 R/s in a
  random horizontal direction plus a spin of up to 1 rad/s about the vertical, and pendulum rates
  up to 0.5 rad/s. The centre's velocity comes from the no-slip constraint
  (xd = R w_y, yd = -R w_x), so qd0 is on the rolling constraint by construction;
* constant motor torques |tau_i| <= 0.3 (all zero in 20 % of the cases, each zero w.p. 0.3);
* damping b_motor, b_roll in [0, 0.05], each zero in half of the cases;
* parameter variations in half of the cases, on levels so that a worker's engine cache is
  reused: bob mass m in {0.125, 0.25, 0.5} (M = 1), rod r_p in {0.5, 0.65, sqrt(2/3)}
  (r_m^2 + r_p^2 <= R^2 holds), bob inertia in {1e-12, 1e-4}.

Engines (:mod:`.engines`): by default every registered engine whose adapter loads
(:func:`crossval.engines.available_engines`), so a plugin engine registered by entry point runs
through the sweep unchanged; a named engine that does not load is an ``error`` row per case
with its reason. Each runs at its default settings.

Checks (:mod:`.runner`): every case runs on the reference (:data:`REFERENCE`,
:func:`crossval.lagrangian.simulate`) and on each engine, and each engine is checked by the
one pipeline, :func:`crossval.checks.pipeline.engine_checks`, with the bounds of
:mod:`crossval.checks.tolerances`: its window and quantities come from its capabilities
(:func:`crossval.checks.trajectories.horizon_for`; exact-rolling models up to the reference's
lift-off, flagged ``lift_off``; contact engines while the contact is safe, flagged
``contact_unsafe``), plus its lift-off time.

Damping. Every adapter applies ``params.b_motor`` and ``params.b_roll`` itself; a cached
adapter gets them through ``with_params``. Trajectory.work counts the motors' work only, so the
energy balance is not checked in damped cases: ``energy_drift`` is NaN there.

Execution (:mod:`.cluster`). Each case is one task, :func:`run_case_task`: a module-level
function that takes the case and returns a plain dict. It catches every exception, and a
per-case wall-clock limit (:mod:`.deadline`: a watchdog thread raising :class:`CaseTimeout` in
the task's thread) turns a stuck case into ``timeout`` rows. A task whose worker dies leaves
``error`` rows with that case's seed; on Dask, a task stuck in C code past its deadline (which
the exception cannot interrupt) leaves ``timeout`` rows with its seed and its worker restarted
(:mod:`.cluster`, which also keeps at most one task per worker thread in flight). A worker process loads each engine once per model
parameters (:func:`get_cached_engine`). ``scheduler=None`` starts a
``dask.distributed.LocalCluster`` (processes, one thread per worker). An address uses an
existing scheduler unchanged, and ``"serial"`` runs the same task function in this process.

Results (:mod:`.rows`, :mod:`.summary`): one row per case x model, the reference's own energy
and constraint rows included. Worst cases come first. They are written as ``sweep_results.csv``
and ``sweep_summary.json`` (:func:`sweep_summary`: per engine, quantity and case kind the min,
median, p90 and max of each error against its bound, plus the worst cases with the command that
reproduces them; non-finite numbers as "inf"/"nan" strings, :mod:`crossval.foundations.jsonio`).
Failures are shrunk by :func:`shrink` and printed as ready-to-paste pytest tests
(:func:`pytest_case`).

Planted bugs (``mutation=``), so that tests can check the sweep finds them: an adapter mutant
of :mod:`crossval.engines.adapter_mutants` (e.g. ``flipped_rolling_sign``) or ``bob_mass:<engine>``
(:mod:`.mutations`).
"""

from crossval.checks.trajectories import REFERENCE
from crossval.studies.sweep.cases import (
    BOB_INERTIA_LEVELS,
    DEFAULT_SEED,
    DEFAULT_T_END,
    MASS_LEVELS,
    MAX_DAMPING,
    MAX_PENDULUM_RATE,
    MAX_ROLL_SPEED,
    MAX_SPIN,
    MAX_TORQUE,
    MIN_SIN_THETA,
    ROD_LEVELS,
    SAMPLE_SPACING,
    Case,
    case_seeds,
    make_case,
    make_cases,
)
from crossval.studies.sweep.cli import add_cli
from crossval.studies.sweep.cluster import run_cases
from crossval.studies.sweep.deadline import DEFAULT_TIMEOUT, CaseTimeout, Deadline
from crossval.studies.sweep.engines import (
    default_engines,
    drop_cached,
    get_cached_engine,
    resolve_engines,
)
from crossval.studies.sweep.planted_failures import (
    BOB_MASS,
    MUTATION_MASS_FACTOR,
    check_mutation,
    describe_mutations,
)
from crossval.studies.sweep.rows import DISTANCES, QUANTITIES, STATUSES, sort_rows
from crossval.studies.sweep.runner import run_case, run_case_task
from crossval.studies.sweep.shrink import SHRINK_MIN_T_END, pytest_case, shrink
from crossval.studies.sweep.study import run_sweep
from crossval.studies.sweep.summary import (
    CSV_NAME,
    JSON_NAME,
    format_summary,
    reproduce_command,
    sweep_summary,
    write_outputs,
)

__all__ = [
    "BOB_INERTIA_LEVELS",
    "BOB_MASS",
    "CSV_NAME",
    "DEFAULT_SEED",
    "DEFAULT_TIMEOUT",
    "DEFAULT_T_END",
    "DISTANCES",
    "JSON_NAME",
    "MASS_LEVELS",
    "MAX_DAMPING",
    "MAX_PENDULUM_RATE",
    "MAX_ROLL_SPEED",
    "MAX_SPIN",
    "MAX_TORQUE",
    "MIN_SIN_THETA",
    "MUTATION_MASS_FACTOR",
    "QUANTITIES",
    "REFERENCE",
    "ROD_LEVELS",
    "SAMPLE_SPACING",
    "SHRINK_MIN_T_END",
    "STATUSES",
    "Case",
    "CaseTimeout",
    "Deadline",
    "add_cli",
    "case_seeds",
    "check_mutation",
    "default_engines",
    "describe_mutations",
    "drop_cached",
    "format_summary",
    "get_cached_engine",
    "make_case",
    "make_cases",
    "pytest_case",
    "reproduce_command",
    "resolve_engines",
    "run_case",
    "run_case_task",
    "run_cases",
    "run_sweep",
    "shrink",
    "sort_rows",
    "sweep_summary",
    "write_outputs",
]
