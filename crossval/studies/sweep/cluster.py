"""Running cases as tasks: serially in this process, on a Dask LocalCluster, or on an existing
Dask scheduler (used unchanged).

Each case is one task, its family's (:meth:`crossval.families.base.SweepPart.task`). A task
never raises; a task whose worker dies (``KilledWorker``, after Dask's own retries) is recorded
as error rows carrying that case's seed, so nothing is lost from the results table.

A stuck task. The per-case Deadline (:mod:`crossval.families.common.deadline`) raises
CaseTimeout in the task's thread, which Python delivers only when that thread runs bytecode
again: a task stuck inside one call into C (a solver step that never returns, a sleep) outlives
it, and its future would never finish. So the Deadline's watchdog thread sends a notice (a Dask
event, DEADLINE_TOPIC) when the limit passes, and the client, which also watches what the
workers execute (their heartbeats, every ~0.5 s), takes a task still executing ``HUNG_GRACE_S``
after its notice as stuck: ``timeout`` rows with its case's seed; the task is cancelled and its
worker process killed by its nanny, which starts a fresh one (a thread cannot be stopped; a
worker without a nanny is closed). A task executing ``timeout + LOAD_ALLOWANCE_S`` without a
notice (stuck before its clock started) is treated the same. The serial scheduler has no such backstop: there, a case stuck in C code
stops the sweep.

At most one task per worker thread is in flight, so no case waits queued on a worker that
another case kills or that is restarted (Dask counts a worker's death against every task on it,
``distributed.scheduler.allowed-failures``, and would fail that case too once the count is out).
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import time

from crossval.checks.trajectories import REFERENCE
from crossval.families.common.deadline import DEFAULT_TIMEOUT, CaseTimeout
from crossval.families.common.sweep_engines import resolve_engines
from crossval.families.common.sweep_task import DEADLINE_TOPIC, lost_task_output

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: A task still executing this long after its deadline passed (it sends a notice then) is stuck
#: where the Deadline cannot reach it (module docstring): its rows become ``timeout`` and its
#: worker is restarted (s).
HUNG_GRACE_S = 30.0
#: A task that never reaches its deadline's clock (stuck loading its engines, which happens
#: before the clock starts) is taken as stuck after executing ``timeout`` + this long (s).
LOAD_ALLOWANCE_S = 600.0
#: How long the client waits for a task to finish before it looks for stuck ones again (s).
POLL_S = 0.5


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


class _CancelBeforeStartFilter(logging.Filter):
    """Drops one record: the NameError that ``distributed.utils.sync``'s ``cancel`` callback
    raises on the event loop when Ctrl-C lands before the awaited call has started (its
    ``future`` is not yet bound; distributed 2026.11), which tornado logs as an ERROR with a
    traceback. The interrupt itself is handled here (status 130, one line), so that record says
    nothing to the user; every other record of the logger passes."""

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        if not isinstance(exc, NameError):
            return True
        tb = exc.__traceback__
        while tb is not None and tb.tb_next is not None:
            tb = tb.tb_next
        code = tb.tb_frame.f_code if tb is not None else None
        return not (code is not None and code.co_name == "cancel"
                    and code.co_filename.replace("\\", "/").endswith("distributed/utils.py"))


#: The logger tornado reports exceptions of event-loop callbacks on.
_LOOP_LOGGER = "tornado.application"


def silence_cancel_before_start() -> None:
    """Install :class:`_CancelBeforeStartFilter` on tornado's callback logger, once per process
    (it stays: the loop may run the callback after the client has closed)."""
    log = logging.getLogger(_LOOP_LOGGER)
    if not any(isinstance(f, _CancelBeforeStartFilter) for f in log.filters):
        log.addFilter(_CancelBeforeStartFilter())


#: The module each worker process of a LocalCluster runs as it starts (SIGINT ignored there).
WORKER_SETUP = "crossval.studies.sweep.worker_setup"


@contextlib.contextmanager
def dask_client(scheduler: str | None, n_workers: int):
    """A Dask client: of a new LocalCluster (``scheduler`` None; ``n_workers`` processes, one
    thread each, BLAS pinned to one thread) or of the scheduler at that address."""
    from dask.distributed import Client, LocalCluster

    cluster = None
    silence_cancel_before_start()
    for var in _THREAD_VARS:
        os.environ.setdefault(var, "1")  # inherited by the worker processes
    if scheduler is None:
        import dask

        # no statistical profiler in the workers (it samples each task's stack every 10 ms, a
        # cost per task the sweep has no use for; the workers inherit this config)
        with dask.config.set({"distributed.worker.profile.enabled": False,
                              "distributed.worker.preload": [WORKER_SETUP]}):
            cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR,
                                   # no dashboard; its HTTP server on a free port, not 8787
                                   scheduler_kwargs={"dashboard_address": ":0"})
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        yield client
    except KeyboardInterrupt:
        if cluster is not None:  # Ctrl-C: the workers stopped now, not after their tasks
            kill_workers(cluster)
        raise
    finally:
        client.close(timeout=CLOSE_TIMEOUT_S)
        if cluster is not None:
            cluster.close(timeout=CLOSE_TIMEOUT_S)


#: Seconds the client and the cluster are given to close.
CLOSE_TIMEOUT_S = 10.0


def kill_workers(cluster) -> None:
    """SIGKILL every worker process of a LocalCluster (its nannies' processes)."""
    for nanny in list(getattr(cluster, "workers", {}).values()):
        proc = getattr(getattr(nanny, "process", None), "process", None)
        pid = getattr(proc, "pid", None)
        if pid:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, 9)


def _executing(client) -> dict | None:
    """Key -> (worker address, seconds executing) of the tasks the workers' heartbeats report
    as executing now (every ~0.5 s); None if the scheduler cannot tell."""
    def on_scheduler(dask_scheduler=None):  # nested: pickled by value for a remote scheduler
        return {ts.key: (ws.address, float(duration)) for ws in dask_scheduler.workers.values()
                for ts, duration in ws.executing.items()}

    try:
        return client.run_on_scheduler(on_scheduler)
    except Exception:  # noqa: BLE001 - then only the tasks' own deadline notices count
        return None


class _Watch:
    """Which tasks in flight are stuck (module docstring): a task whose deadline has passed, by
    its own notice (DEADLINE_TOPIC, sent from the task's watchdog thread), and that is still
    executing HUNG_GRACE_S later; or a task executing for ``timeout + LOAD_ALLOWANCE_S`` without
    a notice (stuck before its clock started: loading its engines)."""

    def __init__(self, client, timeout: float):
        self.client, self.timeout = client, timeout
        self.noticed: dict = {}  # key -> (monotonic time the notice arrived, worker address)
        self.started: dict = {}  # key -> monotonic time it started executing (its latest try)
        client.subscribe_topic(DEADLINE_TOPIC, self._notice)

    def _notice(self, event) -> None:  # on the client's event loop thread
        _, msg = event
        if self.noticed.get(msg["key"], (None, None))[1] != msg["worker"]:  # a retry's anew
            self.noticed[msg["key"]] = (time.monotonic(), msg["worker"])

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.client.unsubscribe_topic(DEADLINE_TOPIC)

    def stuck(self, futures) -> list:
        """(future, worker address, why) of each stuck task among ``futures``."""
        executing, now = _executing(self.client), time.monotonic()
        out = []
        for fut in futures:
            running = None if executing is None else executing.get(fut.key)
            if running is None:  # not executing (yet, or any more: a retry starts afresh)
                self.started.pop(fut.key, None)
            else:
                t0 = self.started.setdefault(fut.key, now - running[1])
                if now - t0 > self.timeout + LOAD_ALLOWANCE_S:
                    out.append((fut, running[0], f"executing for over {self.timeout:g} + "
                                                 f"{LOAD_ALLOWANCE_S:g} s (stuck before its clock)"))
                    continue
            if fut.key in self.noticed:
                t_notice, address = self.noticed[fut.key]
                on_it = executing is None or (running is not None and running[0] == address)
                if on_it and now - t_notice > HUNG_GRACE_S:
                    out.append((fut, address, f"case over {self.timeout:g} s and still running "
                                              f"{HUNG_GRACE_S:g} s later (stuck outside Python)"))
        return out


def _release_stuck(client, fut, address: str) -> None:
    """Forget a stuck task and restart its worker (its thread is still in the task)."""
    with contextlib.suppress(Exception):  # best effort: the rows are recorded already
        client.cancel([fut])  # first, so that the restart does not reschedule it
    _wait_until_forgotten(client, fut.key)
    _restart(client, address)
    _wait_until_gone(client, address)


def _restart(client, address: str) -> None:
    """Kill a worker's process from its nanny, which starts a new one as after any crash.

    Not ``Client.restart_workers``: its graceful close waits for the stuck thread, and once the
    stuck task is cancelled the nanny closes for good instead of restarting (measured,
    distributed 2026.11). A worker without a nanny gets restart_workers (which closes it)."""
    def kill(dask_worker=None):  # runs in the nanny (pickled by value)
        dask_worker.process.process.kill()  # SIGKILL (TerminateProcess on Windows)

    try:
        out = client.run(kill, workers=[address], nanny=True, on_error="return")
        killed = bool(out) and not any(isinstance(v, BaseException) for v in out.values())
    except Exception:  # noqa: BLE001
        killed = False
    if not killed:
        with contextlib.suppress(Exception):
            client.restart_workers([address], raise_for_error=False)


def _wait_until_forgotten(client, key, seconds: float = 10.0) -> None:
    """Wait (up to ``seconds``) until the scheduler has dropped a cancelled key: the cancel goes
    on the client's batched stream, which a restart request (an RPC of its own) can overtake, and
    a restart before it would send the stuck task to another worker."""
    def held(key, dask_scheduler=None):  # nested: pickled by value for a remote scheduler
        return key in dask_scheduler.tasks

    t_end = time.monotonic() + seconds
    with contextlib.suppress(Exception):
        while client.run_on_scheduler(held, key) and time.monotonic() < t_end:
            time.sleep(0.05)


def _free_threads(client, in_flight: int) -> int:
    """Worker threads (of the workers registered now) minus the tasks in flight."""
    try:
        return sum(client.nthreads().values()) - in_flight
    except Exception:  # noqa: BLE001 - scheduler busy or gone: one at a time
        return 1 - in_flight


def _wait_until_gone(client, address: str, seconds: float = 10.0) -> None:
    """Wait (up to ``seconds``) for a restarted worker's old address to leave the scheduler, so
    that no new task is sent to it while it goes."""
    t_end = time.monotonic() + seconds
    with contextlib.suppress(Exception):
        while address in client.nthreads() and time.monotonic() < t_end:
            time.sleep(0.1)


def _run_dask(client, cases, args: tuple, task, report) -> dict[int, dict]:
    """Run every case, collecting as they finish; a lost task becomes error rows, a stuck one
    timeout rows (module docstring).

    At most one task per worker thread is in flight (submitted as threads free up, so the
    scheduler sends each to an idle worker): no case waits queued on a worker that another case
    kills or that is restarted, where Dask would count that worker's death against it too
    (``allowed-failures``)."""
    timeout = args[2]
    watch = _Watch(client, timeout) if timeout is not None and timeout > 0 else None
    try:
        return _collect(client, cases, args, task, report, watch)
    finally:
        if watch:
            watch.close()


def _collect(client, cases, args: tuple, task, report, watch) -> dict[int, dict]:
    """_run_dask's loop: submit while threads are free, collect what finished, release what is
    stuck."""
    from asyncio import CancelledError

    from dask.distributed import wait

    engines, mutation, timeout = args
    pending = list(enumerate(cases))[::-1]  # popped from the end: in case order
    futures: dict = {}
    outs: dict[int, dict] = {}
    while pending or futures:
        for _ in range(min(len(pending), _free_threads(client, len(futures)))):
            k, case = pending.pop()
            f = client.submit(task, case, *args, key=f"crossval-sweep-{case.seed}-{k}-{mutation}",
                              pure=False)
            futures[f] = k
        if not futures:  # no worker yet (an existing scheduler) or all of them restarting
            time.sleep(POLL_S)
            continue
        try:
            wait(list(futures), timeout=POLL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:  # nothing finished within POLL_S: submit, look for stuck tasks
            pass
        for fut in [f for f in futures if f.done()]:
            k = futures.pop(fut)
            try:
                outs[k] = fut.result()
            except (Exception, CancelledError) as exc:  # noqa: BLE001 - a dead worker
                # (KilledWorker), a task that raised, a lost or cancelled future
                outs[k] = lost_task_output(cases[k], engines, exc)
            report(outs[k])
        for fut, address, why in (watch.stuck(futures) if watch and futures else ()):
            k = futures.pop(fut)
            exc = CaseTimeout(f"{why}; its worker was restarted")
            outs[k] = lost_task_output(cases[k], engines, exc, status="timeout")
            _release_stuck(client, fut, address)
            report(outs[k])
    return outs


def run_cases(cases: list, *, engines=None, scheduler: str | None = None,
              n_workers: int = 2, mutation: str | None = None,
              timeout: float | None = DEFAULT_TIMEOUT, progress: bool = True,
              task) -> tuple[list[dict], dict]:
    """Run cases as tasks: (outputs in case order, execution info).

    ``scheduler``: None for a LocalCluster of ``n_workers`` processes, an address for an
    existing scheduler, "serial" for this process. ``task(case, engines, mutation, timeout)``
    returns a task output (a family's :meth:`~crossval.families.base.SweepPart.task`, a
    module-level function; tests pass one that kills its worker); each case has ``index`` and
    ``seed``.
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
            try:
                outs[k] = task(case, *args)
            except Exception as exc:  # noqa: BLE001 - as on Dask: a raising task is error rows
                outs[k] = lost_task_output(case, engines, exc)
            report(outs[k])
    else:
        with dask_client(scheduler, n_workers) as client:
            info["n_workers"] = len(client.scheduler_info().get("workers", {})) or n_workers
            info["startup_s"] = time.perf_counter() - t0
            outs = _run_dask(client, cases, args, task, report)
    info["wall_s"] = time.perf_counter() - t0
    return [outs[k] for k in range(len(cases))], info
