"""Running cases as tasks: serially in this process, on a Dask LocalCluster, or on an existing
Dask scheduler (used unchanged).

Each case is one task (:func:`~crossval.studies.sweep.runner.run_case_task` by default). A task
never raises; a task whose worker dies (``KilledWorker``, after Dask's own retries) is recorded
as error rows carrying that case's seed, so nothing is lost from the results table.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import time

from crossval.checks.trajectories import REFERENCE
from crossval.studies.sweep.cases import Case
from crossval.studies.sweep.deadline import DEFAULT_TIMEOUT
from crossval.studies.sweep.engines import resolve_engines
from crossval.studies.sweep.runner import lost_task_output, run_case_task

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class Progress:
    """One line per finished case on ``stream`` (stderr by default)."""

    def __init__(self, total: int, stream=None):
        self.total, self.done, self.stream = total, 0, stream or sys.stderr
        self.t0 = time.perf_counter()

    def __call__(self, out: dict) -> None:
        self.done += 1
        parts = [f"{r['engine']} {r['status']}" for r in out["rows"] if r["engine"] != REFERENCE]
        ref = next((r for r in out["rows"] if r["engine"] == REFERENCE), None)
        if ref is not None and ref["status"] != "pass":
            parts.insert(0, f"reference {ref['status']}")
        self.stream.write(f"[{self.done}/{self.total}] case {out['case']} (seed {out['seed']}): "
                          f"{', '.join(parts)} ({out['case_wall_s']:.1f} s; "
                          f"{time.perf_counter() - self.t0:.0f} s elapsed)\n")
        self.stream.flush()


@contextlib.contextmanager
def dask_client(scheduler: str | None, n_workers: int):
    """A Dask client: of a new LocalCluster (``scheduler`` None; ``n_workers`` processes, one
    thread each, BLAS pinned to one thread) or of the scheduler at that address."""
    from dask.distributed import Client, LocalCluster

    cluster = None
    for var in _THREAD_VARS:
        os.environ.setdefault(var, "1")  # inherited by the worker processes
    if scheduler is None:
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR,
                               # no dashboard; its HTTP server on a free port, not 8787
                               scheduler_kwargs={"dashboard_address": ":0"})
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _run_dask(client, cases, args: tuple, task, report) -> dict[int, dict]:
    """Submit every case, collect as they finish; a lost task becomes error rows."""
    from dask.distributed import as_completed

    mutation = args[1]
    futures = {}
    for k, case in enumerate(cases):
        f = client.submit(task, case, *args, key=f"crossval-sweep-{case.seed}-{k}-{mutation}",
                          pure=False)
        futures[f] = k
    outs: dict[int, dict] = {}
    for fut in as_completed(futures):
        k = futures[fut]
        try:
            outs[k] = fut.result()
        except Exception as exc:  # noqa: BLE001 - a dead worker (KilledWorker) or a lost task
            outs[k] = lost_task_output(cases[k], args[0], exc)
        report(outs[k])
    return outs


def run_cases(cases: list[Case], *, engines=None, scheduler: str | None = None,
              n_workers: int = 2, mutation: str | None = None,
              timeout: float | None = DEFAULT_TIMEOUT, progress: bool = True,
              task=run_case_task) -> tuple[list[dict], dict]:
    """Run cases as tasks: (outputs in case order, execution info).

    ``scheduler``: None for a LocalCluster of ``n_workers`` processes, an address for an
    existing scheduler, "serial" for this process. ``task(case, engines, mutation, timeout)``
    returns a task output (:func:`~crossval.studies.sweep.runner.run_case_task`; tests pass
    one that kills its worker).
    """
    engines = resolve_engines(engines)
    report = Progress(len(cases)) if progress else (lambda out: None)
    serial = scheduler == "serial"
    info = {"scheduler": "serial" if serial else (scheduler or "LocalCluster"),
            "n_workers": 1 if serial else n_workers}
    args = (engines, mutation, timeout)
    t0 = time.perf_counter()
    if serial:
        outs = {}
        for k, case in enumerate(cases):
            outs[k] = task(case, *args)
            report(outs[k])
    else:
        with dask_client(scheduler, n_workers) as client:
            info["n_workers"] = len(client.scheduler_info().get("workers", {})) or n_workers
            info["startup_s"] = time.perf_counter() - t0
            outs = _run_dask(client, cases, args, task, report)
    info["wall_s"] = time.perf_counter() - t0
    return [outs[k] for k in range(len(cases))], info
