"""What every family's sweep task shares: loading a case's engines before its clock starts, the
Dask notice of a passed deadline, the rows of a timed-out model, and the task wrapper that never
raises.

A family's task is a module-level function ``task(case, engines, mutation, timeout) -> dict``
(picklable, for Dask): :func:`guarded_task` around the family's ``run_case``, returning
:func:`task_output`. A task that never returns (its worker died, it hung in C code past its
deadline) is replaced by :func:`lost_task_output` in ``crossval.studies.sweep.cluster``.
"""

from __future__ import annotations

import math
import os
import sys
import time

from crossval.checks.trajectories import REFERENCE
from crossval.families.common.rows import error_rows, make_row, one_line
from crossval.families.common.sweep_engines import drop_cached, get_cached_engine, resolve_engines
from crossval.families.common.sweep_planted_failures import check_mutation

#: Topic of the Dask event a task sends when its deadline passes (``crossval.studies.sweep.
#: cluster`` watches it to tell a task stuck in C code, which the deadline cannot interrupt).
DEADLINE_TOPIC = "crossval-sweep-deadline"


def deadline_notice():
    """In a Dask worker, a callback that logs this task's key and worker under DEADLINE_TOPIC
    (called by the Deadline's watchdog thread); None elsewhere."""
    if "distributed" not in sys.modules:  # serial: Dask is not even imported
        return None
    try:
        from distributed import get_worker

        worker = get_worker()
        msg = {"key": worker.get_current_task(), "worker": worker.address}
    except Exception:  # noqa: BLE001 - not in a task of a Dask worker
        return None
    return lambda: worker.log_event(DEADLINE_TOPIC, msg)


def load_engines(case, engines, mutation) -> tuple[dict, dict]:
    """(name -> adapter, name -> error row) for the engines that load and those that do not,
    each adapter this process's cached one for ``case.params``.

    Loading (imports included) happens before the clock starts: an asynchronous CaseTimeout in
    the middle of an import would leave a half-initialized module behind for later cases."""
    # the reference's and the checks' modules too (imported lazily by the families' runs): the
    # Lagrangian's import (scipy, generated code) takes seconds in a fresh worker
    import crossval.checks.pipeline  # noqa: F401
    import crossval.lagrangian  # noqa: F401

    loaded, failed = {}, {}
    for name in engines:
        try:
            loaded[name] = get_cached_engine(name, case.params, mutation)
        except Exception as exc:  # noqa: BLE001 - EngineNotAvailable (its reason), a model error
            failed[name] = make_row(case, name, "error", message=one_line(exc))
    return loaded, failed


def start_case(case, engines, mutation) -> tuple[tuple[str, ...], dict, dict]:
    """What a family's run of one case starts with: (the engine names, None: every engine that
    loads; name -> adapter; name -> error row), the mutation checked and the engines loaded
    (:func:`load_engines`)."""
    engines = resolve_engines(engines)
    check_mutation(mutation)
    return (engines, *load_engines(case, engines, mutation))


def timed_out(case, names, done, timeout: float, current: str, t0: float) -> dict:
    """After the case's deadline (``timeout`` s) passed while ``current`` ran: this process's
    cached engines of the case's robot dropped (one of them was interrupted mid-run), and
    {name: its ``timeout`` row} of each model of ``names`` not in ``done`` (``t0``:
    ``time.perf_counter()`` when the clock started)."""
    drop_cached(case.params)
    message = f"CaseTimeout: case over {timeout:g} s (in {current})"
    return {name: make_row(case, name, "timeout", message=message,
                           wall_s=time.perf_counter() - t0)
            for name in names if name not in done}


def task_output(case, rows: list[dict], case_wall_s: float = math.nan,
                pid: int | None = None) -> dict:
    """What a task returns (and what stands in for a task whose worker died)."""
    return {"case": case.index, "seed": case.seed, "rows": rows, "case_wall_s": case_wall_s,
            "pid": pid}


def lost_task_output(case, engines, exc: BaseException, status: str = "error") -> dict:
    """Rows with the case's seed for a task that never returned: ``error`` (its worker died, the
    task itself raised) or ``timeout`` (stuck past its deadline)."""
    return task_output(case, error_rows(case, (REFERENCE, *engines), one_line(exc), status))


def guarded_task(run, case, engines, mutation, timeout) -> dict:
    """``run(case, engines, mutation=, timeout=)``'s rows as a task output; any exception, even a
    KeyboardInterrupt in the worker, becomes an error row per model (a task must never take the
    sweep down)."""
    t0 = time.perf_counter()
    try:
        rows = run(case, engines, mutation=mutation, timeout=timeout)
    except BaseException as exc:  # noqa: BLE001 - a task must never take the sweep down
        rows = error_rows(case, (REFERENCE, *(engines or ())), one_line(exc))
    return task_output(case, rows, time.perf_counter() - t0, os.getpid())
