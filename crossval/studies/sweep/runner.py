"""One case: the reference, then every engine through the one check pipeline, as rows.

Each engine's window and checks come from its adapter's capabilities
(:func:`crossval.checks.trajectories.horizon_for`, :func:`crossval.checks.pipeline.engine_checks`),
as in ``crossval run`` and the tests; nothing here looks at an engine's name.
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

from crossval.checks.trajectories import REFERENCE, check_reference_energy, horizon_for
from crossval.studies.sweep.cases import Case
from crossval.studies.sweep.deadline import DEFAULT_TIMEOUT, CaseTimeout, Deadline
from crossval.studies.sweep.engines import drop_cached, get_cached_engine, resolve_engines
from crossval.studies.sweep.planted_failures import check_mutation
from crossval.studies.sweep.rows import error_rows, fill_row, make_row, one_line

#: Topic of the Dask event a task sends when its deadline passes (:mod:`.cluster` watches it to
#: tell a task stuck in C code, which the deadline cannot interrupt).
DEADLINE_TOPIC = "crossval-sweep-deadline"


def _deadline_notice():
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


def _flag(capabilities, t_stop: float | None, why: str) -> str:
    """Why a row was compared over less than the whole horizon ("" if it was not)."""
    if t_stop is None:
        return ""
    if capabilities.contact:
        return f"contact_unsafe: {why} at t = {t_stop:.3g} s"
    return f"lift_off at t = {t_stop:.3g} s"


def _reference(case: Case, params):
    from crossval import lagrangian

    q0, qd0 = case.initial
    ref = lagrangian.simulate((q0, qd0), case.t_end, tau=np.asarray(case.tau, dtype=float),
                              params=params, n_samples=case.n_samples)
    ref.scenario = f"sweep_{case.seed}"
    return ref


def _engine_row(case: Case, name: str, eng, ref, params) -> dict:
    """One engine's row: simulated and checked over its capability-defined window (an
    ``error`` row if anything but the deadline raises)."""
    from crossval.checks import metrics
    from crossval.checks.pipeline import engine_checks

    t1 = time.perf_counter()
    try:
        t_stop, why = horizon_for(eng.capabilities, ref, params)
        flag = _flag(eng.capabilities, t_stop, why)
        until = metrics.samples_before(ref, t_stop)
        if until is not None and until < 2:
            return make_row(case, name, "skipped", flag=flag, horizon=0.0,
                            message="nothing to compare before " + why)
        tr = eng.simulate(case.initial, case.t_end, tau=np.asarray(case.tau, dtype=float),
                          n_samples=case.n_samples)
        results = engine_checks(eng, tr, ref, params, case=case.kind)
        row = make_row(case, name, "pass", flag=flag,
                       wall_s=float(tr.meta.get("wall_time_s", math.nan)))
        return fill_row(row, results)
    except CaseTimeout:
        raise
    except Exception as exc:  # noqa: BLE001 - an engine's failure is its error row
        return make_row(case, name, "error", message=one_line(exc),
                        wall_s=time.perf_counter() - t1)


def _load(case: Case, engines, mutation) -> tuple[dict, dict]:
    """(name -> adapter, name -> error row) for the engines that load and those that do not.

    Loading (imports included) happens before the clock starts: an asynchronous CaseTimeout in
    the middle of an import would leave a half-initialized module behind for later cases."""
    # the reference's and the checks' modules too (imported lazily by _reference and
    # _engine_row): the Lagrangian's import (scipy, generated code) takes seconds in a fresh worker
    import crossval.checks.pipeline  # noqa: F401
    import crossval.lagrangian  # noqa: F401

    loaded, failed = {}, {}
    for name in engines:
        try:
            loaded[name] = get_cached_engine(name, case.params, mutation)
        except Exception as exc:  # noqa: BLE001 - EngineNotAvailable (its reason), a model error
            failed[name] = make_row(case, name, "error", message=one_line(exc))
    return loaded, failed


def run_case(case: Case, engines=None, *, mutation: str | None = None,
             timeout: float | None = DEFAULT_TIMEOUT) -> list[dict]:
    """Run one case on the reference and the engines (None: every engine that loads); one row
    per model, the reference first, then the engines in order.

    Never raises for a failing case: exceptions become ``error`` rows with the one-line message
    (an engine that does not load: its reason), the wall-clock limit ``timeout`` rows, and a
    reference that cannot run an ``error`` row with the engines ``skipped``.
    """
    engines = resolve_engines(engines)
    check_mutation(mutation)
    params = case.params
    loaded, rows = _load(case, engines, mutation)
    t0 = time.perf_counter()
    current = REFERENCE
    try:
        with Deadline(timeout, on_fire=_deadline_notice()):
            ref = _reference(case, params)
            row = make_row(case, REFERENCE, "pass", wall_s=time.perf_counter() - t0,
                           horizon=case.t_end)
            rows[REFERENCE] = fill_row(row, check_reference_energy(ref, params))
            for name, eng in loaded.items():
                current = name
                rows[name] = _engine_row(case, name, eng, ref, params)
    except CaseTimeout:
        drop_cached(params)
        message = f"CaseTimeout: case over {timeout:g} s (in {current})"
        for name in (REFERENCE, *engines):
            if name not in rows:
                rows[name] = make_row(case, name, "timeout", message=message,
                                      wall_s=time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - the reference failed: nothing to compare with
        msg = one_line(exc)
        rows[REFERENCE] = make_row(case, REFERENCE, "error", message=msg,
                                   wall_s=time.perf_counter() - t0)
        for name in engines:
            rows.setdefault(name, make_row(case, name, "skipped",
                                           message="reference failed: " + msg))
    return [rows[name] for name in (REFERENCE, *engines)]


def task_output(case: Case, rows: list[dict], case_wall_s: float = math.nan,
                pid: int | None = None) -> dict:
    """What a task returns (and what stands in for a task whose worker died)."""
    return {"case": case.index, "seed": case.seed, "rows": rows, "case_wall_s": case_wall_s,
            "pid": pid}


def lost_task_output(case: Case, engines, exc: BaseException, status: str = "error") -> dict:
    """Rows with the case's seed for a task that never returned: ``error`` (its worker died, the
    task itself raised) or ``timeout`` (stuck past its deadline, :mod:`.cluster`)."""
    return task_output(case, error_rows(case, (REFERENCE, *engines), one_line(exc), status))


def run_case_task(case: Case, engines=None, mutation: str | None = None,
                  timeout: float | None = DEFAULT_TIMEOUT) -> dict:
    """The Dask task: a case in, a plain dict out (picklable; never raises)."""
    return guarded_task(run_case, case, engines, mutation, timeout)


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
