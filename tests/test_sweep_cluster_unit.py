"""The Dask runner's client-side logic (``crossval.studies.sweep.cluster``) against a fake client.

No cluster starts here: a fake client, scheduler and clock (the module's ``time`` replaced) play
what Dask does, so the loop that submits, collects, notices stuck tasks and restarts their
workers is pinned step by step, in simulated seconds: which keys are submitted and in what
order, how many tasks are in flight per worker thread, the rows of a raising, lost, cancelled or
stuck task, when a task counts as stuck (the thresholds of the module docstring, at their
boundaries), how a worker is restarted, and the progress lines.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import types
from asyncio import CancelledError

import pytest

from crossval.checks.trajectories import REFERENCE
from crossval.families.common.deadline import CaseTimeout
from crossval.studies.sweep import cluster as C

distributed = pytest.importorskip("distributed")
dask_distributed = pytest.importorskip("dask.distributed")

#: The topic the tasks' deadline notices are sent on (crossval.families.common.sweep_task).
TOPIC = "crossval-sweep-deadline"
#: Simulated seconds after which a runaway loop is stopped (a test then fails).
RUNAWAY_S = 5000.0


class FakeTime:
    """The module's clock: ``sleep`` advances it (by ``step`` when given, else by its argument)."""

    def __init__(self, t: float = 1000.0, step: float | None = None):
        self.t, self.step, self.sleeps, self.t_start = t, step, [], t

    def monotonic(self) -> float:
        return self.t

    perf_counter = monotonic

    def sleep(self, s) -> None:
        self.sleeps.append(s)
        self.advance(self.step if self.step is not None else s)

    def advance(self, s: float) -> None:
        self.t += s
        if self.t - self.t_start > RUNAWAY_S:
            raise RuntimeError("runaway loop")


@pytest.fixture
def clock(monkeypatch):
    fake = FakeTime()
    monkeypatch.setattr(C, "time", fake)
    return fake


class TaskState:
    """A scheduler's task (hashable, as Dask's are: a key of a worker's ``executing``)."""

    def __init__(self, key):
        self.key = key


class Case:
    """A case of the fake: ``run_s`` seconds of work (inf: stuck), a notice ``notice_s`` after it
    starts (None: none), ``raises`` an exception instead of its output, ``cancelled`` its result
    a CancelledError."""

    def __init__(self, index, seed, run_s=1.0, notice_s=None, raises=None, cancelled=False):
        self.index, self.seed, self.run_s, self.notice_s = index, seed, run_s, notice_s
        self.raises, self.cancelled = raises, cancelled

    def columns(self) -> dict:
        return {"case": self.index, "seed": self.seed}


def task(case, engines, mutation, timeout):
    """The fake task: its output (as a task returns it), or the case's exception."""
    if case.raises is not None:
        raise case.raises
    return {"case": case.index, "seed": case.seed, "case_wall_s": case.run_s, "pid": 1,
            "rows": [{"engine": e, "status": "pass", "seed": case.seed}
                     for e in (REFERENCE, *engines)]}


class Future:
    def __init__(self, key, case, address, start, outcome):
        self.key, self.case, self.address, self.start = key, case, address, start
        self.outcome, self.cancelled = outcome, False

    def done(self) -> bool:
        return C.time.monotonic() >= self.start + self.case.run_s

    def result(self):
        if self.case.cancelled:
            raise CancelledError(self.key)
        if isinstance(self.outcome, BaseException):
            raise self.outcome
        return self.outcome


class FakeClient:
    """Workers of one thread each at ``addresses``; ``no_workers_for`` nthreads() calls report
    none (an existing scheduler before its workers come)."""

    def __init__(self, addresses=("w1", "w2"), no_workers_for: int = 0):
        self.workers = list(addresses)
        self.no_workers_for = no_workers_for
        self.futures: list[Future] = []
        self.submits, self.topics, self.unsubscribed, self.cancels = [], [], [], []
        self.runs, self.restarts, self.killed, self.max_per_worker = [], [], [], 0
        self.handler, self.noticed = None, set()

    def nthreads(self) -> dict:
        if self.no_workers_for > 0:
            self.no_workers_for -= 1
            return {}
        return {a: 1 for a in self.workers}

    def running(self) -> list[Future]:
        return [f for f in self.futures if not f.done() and not f.cancelled
                and f.address in self.workers]

    def submit(self, fn, case, *args, key, pure):
        self.submits.append((key, pure, args))
        busy = {f.address for f in self.running()}
        address = next((a for a in self.workers if a not in busy), self.workers[0])
        try:
            outcome = fn(case, *args)
        except Exception as exc:  # noqa: BLE001 - the fake future holds it
            outcome = exc
        fut = Future(key, case, address, C.time.monotonic(), outcome)
        self.futures.append(fut)
        per = [sum(f.address == a for f in self.running()) for a in self.workers]
        self.max_per_worker = max(self.max_per_worker, *per)
        return fut

    def scheduler(self):
        now = C.time.monotonic()
        ws = {a: types.SimpleNamespace(address=a, executing={}) for a in self.workers}
        for f in self.running():
            ws[f.address].executing[TaskState(f.key)] = now - f.start
        tasks = {f.key for f in self.futures if not f.cancelled and not f.done()}
        return types.SimpleNamespace(workers=ws, tasks=tasks)

    def run_on_scheduler(self, fn, *args):
        return fn(*args, dask_scheduler=self.scheduler())

    def subscribe_topic(self, topic, handler):
        self.topics.append(topic)
        self.handler = handler

    def unsubscribe_topic(self, topic):
        self.unsubscribed.append(topic)

    def send_notices(self) -> None:
        now = C.time.monotonic()
        for f in self.running():
            n = f.case.notice_s
            if n is not None and now >= f.start + n and f.key not in self.noticed:
                self.noticed.add(f.key)
                self.handler((now, {"key": f.key, "worker": f.address}))

    def cancel(self, futs):
        self.cancels.append([f.key for f in futs])
        for f in futs:
            f.cancelled = True

    def run(self, fn, *, workers, nanny, on_error):
        self.runs.append((list(workers), nanny, on_error))
        for a in workers:
            proc = types.SimpleNamespace(kill=lambda a=a: self._kill(a))
            fn(dask_worker=types.SimpleNamespace(process=types.SimpleNamespace(process=proc)))
        return {a: None for a in workers}

    def _kill(self, address):
        self.killed.append(address)
        self.workers[self.workers.index(address)] = address + "-new"

    def restart_workers(self, workers, raise_for_error=True):
        self.restarts.append((list(workers), raise_for_error))


@pytest.fixture
def waits(monkeypatch, clock):
    """dask.distributed.wait replaced: it lets ``timeout`` simulated seconds pass (notices
    sent), and raises TimeoutError when no future it waits on is done (as Dask's does)."""
    calls = []

    def wait(futures, timeout=None, return_when="ALL_COMPLETED"):
        futures = list(futures)
        calls.append((len(futures), timeout, return_when))
        clock.advance(timeout)
        client = calls_client[0]
        if client.handler is not None:
            client.send_notices()
        if not any(f.done() for f in futures):
            raise TimeoutError

    calls_client: list = []
    monkeypatch.setattr(distributed, "wait", wait)
    monkeypatch.setattr(dask_distributed, "wait", wait)  # what the runner imports
    return types.SimpleNamespace(calls=calls, client=calls_client)


def _run(waits, client, cases, *, timeout=10.0, watch=True, mutation="m"):
    waits.client.append(client)
    reported = []
    w = C._Watch(client, timeout) if watch else None
    outs = C._collect(client, cases, (("e1",), mutation, timeout), task, reported.append, w)
    return outs, reported


def test_every_case_is_collected_its_rows_and_keys_in_case_order(waits, clock):
    """Four cases on two one-thread workers: one finishes, one raises, one is stuck outside
    Python (its notice at its 10 s deadline, then still running past the 30 s grace), one
    finishes after the stuck one's worker was restarted."""
    cases = [Case(0, 11, run_s=1.0), Case(1, 12, raises=ValueError("boom")),
             Case(2, 13, run_s=math.inf, notice_s=10.0), Case(3, 14, run_s=2.0)]
    client = FakeClient()
    outs, reported = _run(waits, client, cases)
    assert sorted(outs) == [0, 1, 2, 3]
    assert [k for k, pure, _ in client.submits] == [f"crossval-sweep-{s}-{k}-m"
                                                    for k, s in enumerate((11, 12, 13, 14))]
    assert all(pure is False for _, pure, _ in client.submits)
    assert all(args == (("e1",), "m", 10.0) for _, _, args in client.submits)
    assert client.max_per_worker == 1  # never a task queued behind another on a worker
    assert outs[0] == task(cases[0], ("e1",), "m", 10.0)
    assert outs[3] == task(cases[3], ("e1",), "m", 10.0)
    err = outs[1]
    assert (err["case"], err["seed"]) == (1, 12)
    assert [(r["engine"], r["status"], r["seed"]) for r in err["rows"]] == [
        (REFERENCE, "error", 12), ("e1", "error", 12)]
    assert all(r["message"] == "ValueError: boom" for r in err["rows"])
    stuck = outs[2]
    assert (stuck["case"], stuck["seed"]) == (2, 13)
    assert [(r["engine"], r["status"]) for r in stuck["rows"]] == [(REFERENCE, "timeout"),
                                                                    ("e1", "timeout")]
    msg = stuck["rows"][0]["message"]
    assert msg == ("CaseTimeout: case over 10 s and still running 30 s later (stuck outside "
                   "Python); its worker was restarted")
    assert client.cancels == [["crossval-sweep-13-2-m"]]
    assert client.runs == [(["w1"], True, "return")] and client.killed == ["w1"]
    assert client.restarts == []
    assert len(reported) == 4 and [id(o) for o in reported] == [id(outs[k]) for k in (0, 1, 3, 2)]
    assert {(n, t, rw) for n, t, rw in waits.calls} <= {(1, 0.5, "FIRST_COMPLETED"),
                                                        (2, 0.5, "FIRST_COMPLETED")}
    # the stuck case: started at 1001 (a thread free), its notice at 1011, stuck after 1041
    assert 1041.0 < clock.t <= 1042.0


def test_a_cancelled_future_and_a_raising_result_are_error_rows(waits, clock):
    cases = [Case(0, 5, cancelled=True), Case(1, 6, raises=KeyError("k"))]
    outs, reported = _run(waits, FakeClient(), cases, watch=False)
    assert [r["status"] for k in (0, 1) for r in outs[k]["rows"]] == ["error"] * 4
    assert outs[0]["rows"][0]["message"].startswith("CancelledError")
    assert outs[1]["rows"][1]["message"] == "KeyError: 'k'"
    assert [o["seed"] for o in reported] == [5, 6]


def test_without_workers_the_loop_waits_and_submits_once_they_come(waits, clock):
    """No worker for the first three looks (an existing scheduler): it sleeps POLL_S each time
    and then runs every case."""
    client = FakeClient(addresses=("w1",), no_workers_for=3)
    outs, reported = _run(waits, client, [Case(0, 1), Case(1, 2)], watch=False)
    assert clock.sleeps == [0.5, 0.5, 0.5]
    assert sorted(outs) == [0, 1] and len(reported) == 2
    assert [k for k, _, _ in client.submits] == ["crossval-sweep-1-0-m", "crossval-sweep-2-1-m"]
    assert client.max_per_worker == 1


def test_run_dask_watches_only_with_a_positive_timeout(waits, clock):
    for timeout, watched in ((None, False), (0, False), (0.0, False), (0.5, True), (10.0, True)):
        client = FakeClient()
        waits.client.insert(0, client)
        outs = C._run_dask(client, [Case(0, 3), Case(1, 4)], (("e1",), None, timeout), task,
                           lambda out: None)
        assert [outs[k]["seed"] for k in (0, 1)] == [3, 4]
        assert [r["status"] for k in (0, 1) for r in outs[k]["rows"]] == ["pass"] * 4
        assert [k for k, _, _ in client.submits] == ["crossval-sweep-3-0-None",
                                                     "crossval-sweep-4-1-None"]
        assert client.topics == ([TOPIC] if watched else [])
        assert client.unsubscribed == ([TOPIC] if watched else [])


def test_run_dask_releases_a_stuck_task(waits, clock):
    client = FakeClient()
    waits.client.insert(0, client)
    reported = []
    outs = C._run_dask(client, [Case(0, 7, run_s=math.inf, notice_s=4.0)], (("e1",), None, 4.0),
                       task, reported.append)
    assert [r["status"] for r in outs[0]["rows"]] == ["timeout", "timeout"]
    assert reported == [outs[0]] and client.killed == ["w1"]


# ---- _Watch ------------------------------------------------------------------------------------

class ScriptedClient:
    """run_on_scheduler answers with ``executing`` ({key: (address, seconds)}, or an exception
    to raise); records subscriptions."""

    def __init__(self, executing=None):
        self.executing, self.topics, self.unsubscribed = executing, [], []
        self.handler = None

    def run_on_scheduler(self, fn):
        if isinstance(self.executing, BaseException):
            raise self.executing
        ws = {}
        for key, (address, seconds) in self.executing.items():
            w = ws.setdefault(address, types.SimpleNamespace(address=address, executing={}))
            w.executing[TaskState(key)] = seconds
        return fn(dask_scheduler=types.SimpleNamespace(workers=ws))

    def subscribe_topic(self, topic, handler):
        self.topics.append(topic)
        self.handler = handler

    def unsubscribe_topic(self, topic):
        self.unsubscribed.append(topic)
        raise OSError("scheduler gone")


def _fut(key):
    return types.SimpleNamespace(key=key)


def test_executing_maps_keys_to_worker_and_seconds():
    c = ScriptedClient({"a": ("w1", 2), "b": ("w2", 0.25)})
    got = C._executing(c)
    assert got == {"a": ("w1", 2.0), "b": ("w2", 0.25)} and isinstance(got["a"][1], float)
    assert C._executing(ScriptedClient(RuntimeError("busy"))) is None


def test_watch_subscribes_and_its_notices_are_kept_per_worker(clock):
    c = ScriptedClient({})
    w = C._Watch(c, 10.0)
    assert c.topics == [TOPIC] and w.timeout == 10.0 and w.client is c
    assert w.noticed == {} and w.started == {}
    clock.t = 5.0
    c.handler((0.0, {"key": "k", "worker": "w1"}))
    assert w.noticed == {"k": (5.0, "w1")}
    clock.t = 9.0
    c.handler((0.0, {"key": "k", "worker": "w1"}))  # the same try again: the first time kept
    assert w.noticed == {"k": (5.0, "w1")}
    clock.t = 12.0
    c.handler((0.0, {"key": "k", "worker": "w2"}))  # a retry on another worker: anew
    c.handler((0.0, {"key": "j", "worker": "w1"}))
    assert w.noticed == {"k": (12.0, "w2"), "j": (12.0, "w1")}
    w.close()  # the scheduler's error on unsubscribing is swallowed
    assert c.unsubscribed == [TOPIC]


def test_a_task_executing_past_timeout_plus_the_load_allowance_is_stuck(clock):
    """Timeout 10 s: stuck once executing more than 10 + 600 s, without any notice; at exactly
    610 s not yet. Several stuck tasks are all reported, each with its worker."""
    c = ScriptedClient({"a": ("w1", 610.0), "b": ("w2", 611.0), "c": ("w3", 612.0)})
    w = C._Watch(c, 10.0)
    futs = [_fut("a"), _fut("b"), _fut("c"), _fut("d")]
    got = w.stuck(futs)
    assert [(f.key, a) for f, a, _ in got] == [("b", "w2"), ("c", "w3")]
    assert got[0][2] == "executing for over 10 + 600 s (stuck before its clock)"
    assert w.started == {"a": 390.0, "b": 389.0, "c": 388.0}
    c.executing = {"a": ("w1", 20.0)}  # later heartbeats: the first start is kept
    clock.t = 1001.0
    assert [f.key for f, _, _ in w.stuck(futs[:1])] == ["a"]


def test_a_short_run_is_not_stuck_and_a_retry_starts_its_clock_afresh(clock):
    c = ScriptedClient({"a": ("w1", 20.0)})
    w = C._Watch(c, 10.0)
    assert w.stuck([_fut("a")]) == [] and w.started == {"a": 980.0}
    c.executing = {}
    clock.t = 1100.0
    assert w.stuck([_fut("a")]) == [] and w.started == {}  # not executing: forgotten
    c.executing = {"a": ("w2", 1.0)}
    clock.t = 1700.0  # 720 s after the first try started; the retry 1 s in
    assert w.stuck([_fut("a")]) == [] and w.started == {"a": 1699.0}


def test_a_noticed_task_is_stuck_after_the_grace_on_the_noticed_worker_only(clock):
    c = ScriptedClient({"a": ("w1", 5.0), "b": ("w9", 5.0), "c": ("w1", 5.0)})
    w = C._Watch(c, 10.0)
    w.noticed = {"a": (900.0, "w1"), "b": (900.0, "w1"), "c": (980.0, "w1"),
                 "d": (900.0, "w1")}
    got = w.stuck([_fut(k) for k in "abcd"])
    # a: 100 s after its notice on its worker; b: a retry on another worker; c: 20 s only;
    # d: noticed but no longer executing
    assert [(f.key, a) for f, a, _ in got] == [("a", "w1")]
    assert got[0][2] == "case over 10 s and still running 30 s later (stuck outside Python)"


def test_the_grace_boundary_and_a_scheduler_that_cannot_tell(clock):
    """Executing unknown (the scheduler call fails): the notice alone counts, after more than
    30 s; at exactly 30 s not yet."""
    c = ScriptedClient(RuntimeError("busy"))
    w = C._Watch(c, 10.0)
    w.noticed = {"a": (970.0, "w1"), "b": (969.0, "w2")}
    got = w.stuck([_fut("a"), _fut("b")])
    assert [(f.key, a) for f, a, _ in got] == [("b", "w2")]


# ---- releasing a stuck task ----------------------------------------------------------------------

class RestartClient:
    def __init__(self, run_result=None, run_raises=None, restart_raises=None, held=(),
                 nthreads=None):
        self.run_result, self.run_raises, self.restart_raises = run_result, run_raises, \
            restart_raises
        self.calls, self.held, self._nthreads = [], set(held), nthreads or {}
        self.killed = 0

    def cancel(self, futs):
        self.calls.append(("cancel", [f.key for f in futs]))
        raise RuntimeError("already gone")

    def run(self, fn, *, workers, nanny, on_error):
        self.calls.append(("run", list(workers), nanny, on_error))
        if self.run_raises:
            raise self.run_raises
        proc = types.SimpleNamespace(kill=lambda: setattr(self, "killed", self.killed + 1))
        fn(dask_worker=types.SimpleNamespace(process=types.SimpleNamespace(process=proc)))
        return self.run_result

    def restart_workers(self, workers, raise_for_error=True):
        self.calls.append(("restart_workers", list(workers), raise_for_error))
        if self.restart_raises:
            raise self.restart_raises

    def run_on_scheduler(self, fn, *args):
        self.calls.append(("held?",) + args)
        return fn(*args, dask_scheduler=types.SimpleNamespace(tasks=self.held))

    def nthreads(self):
        self.calls.append(("nthreads",))
        return self._nthreads


def test_restart_kills_from_the_nanny_and_falls_back_to_restart_workers():
    ok = RestartClient(run_result={"w1": None})
    C._restart(ok, "w1")
    assert ok.calls == [("run", ["w1"], True, "return")] and ok.killed == 1
    for client in (RestartClient(run_result={"w1": OSError("no nanny")}),
                   RestartClient(run_result={}), RestartClient(run_result=None),
                   RestartClient(run_raises=RuntimeError("gone")),
                   RestartClient(run_result={"w1": None, "w2": ValueError()}),
                   RestartClient(run_result={}, restart_raises=RuntimeError("closed"))):
        C._restart(client, "w1")
        assert client.calls[0] == ("run", ["w1"], True, "return")
        assert client.calls[1:] == [("restart_workers", ["w1"], False)]
        assert client.calls[1][2] is False


def test_release_cancels_waits_restarts_and_waits_for_the_old_worker(monkeypatch):
    monkeypatch.setattr(C, "time", FakeTime(step=1.0))
    c = RestartClient(run_result={"w1": None}, nthreads={"w2": 1})
    C._release_stuck(c, _fut("k"), "w1")
    assert c.calls == [("cancel", ["k"]), ("held?", "k"), ("run", ["w1"], True, "return"),
                       ("nthreads",)]
    assert c.killed == 1
    fake = FakeTime(t=0.0, step=2.5)
    monkeypatch.setattr(C, "time", fake)
    still = RestartClient(run_result={"w1": None}, nthreads={"w1": 1})
    C._release_stuck(still, _fut("k"), "w1")  # the old address stays: it waits the 10 s out
    assert fake.sleeps == [0.1] * 4 and still.calls[-1] == ("nthreads",)


def test_wait_until_forgotten_polls_every_50_ms_for_at_most_10_s(monkeypatch):
    fake = FakeTime(t=100.0, step=2.5)  # each sleep: 2.5 simulated s
    monkeypatch.setattr(C, "time", fake)
    C._wait_until_forgotten(RestartClient(held={"k"}), "k")
    assert fake.sleeps == [0.05] * 4 and fake.t == 110.0  # 100 + 10 s, then no more
    fake.sleeps.clear()
    C._wait_until_forgotten(RestartClient(held={"j"}), "k")  # dropped already
    assert fake.sleeps == []
    C._wait_until_forgotten(RestartClient(held={"k"}), "k", seconds=5.0)
    assert fake.sleeps == [0.05] * 2


def test_wait_until_gone_polls_every_100_ms_for_at_most_10_s(monkeypatch):
    fake = FakeTime(t=100.0, step=2.5)
    monkeypatch.setattr(C, "time", fake)
    C._wait_until_gone(RestartClient(nthreads={"w1": 1}), "w1")
    assert fake.sleeps == [0.1] * 4 and fake.t == 110.0
    fake.sleeps.clear()
    C._wait_until_gone(RestartClient(nthreads={"w2": 1}), "w1")
    assert fake.sleeps == []


def test_the_waits_swallow_the_schedulers_errors(monkeypatch):
    monkeypatch.setattr(C, "time", FakeTime())

    class Broken:
        def run_on_scheduler(self, *a):
            raise OSError("gone")

        nthreads = run_on_scheduler

    C._wait_until_forgotten(Broken(), "k")
    C._wait_until_gone(Broken(), "w1")


def test_free_threads():
    c = types.SimpleNamespace(nthreads=lambda: {"a": 1, "b": 2})
    assert C._free_threads(c, 1) == 2 and C._free_threads(c, 0) == 3

    def broken():
        raise OSError("busy")

    b = types.SimpleNamespace(nthreads=broken)
    assert C._free_threads(b, 0) == 1 and C._free_threads(b, 1) == 0


def test_kill_workers_sigkills_each_nanny_process(monkeypatch):
    sent = []

    def kill(pid, sig):
        sent.append((pid, sig))
        if pid == 13:
            raise ProcessLookupError
        if pid == 14:
            raise PermissionError

    monkeypatch.setattr(os, "kill", kill)

    def nanny(pid):
        return types.SimpleNamespace(process=types.SimpleNamespace(
            process=types.SimpleNamespace(pid=pid)))

    cluster = types.SimpleNamespace(workers={
        "a": nanny(11), "b": types.SimpleNamespace(process=None), "c": nanny(None),
        "d": nanny(13), "e": nanny(14), "f": types.SimpleNamespace(), "g": nanny(12)})
    C.kill_workers(cluster)
    assert sent == [(11, 9), (13, 9), (14, 9), (12, 9)]  # 9: SIGKILL
    C.kill_workers(object())  # no workers: nothing
    assert len(sent) == 4


# ---- progress ------------------------------------------------------------------------------------

def test_progress_lines(clock):
    stream = io.StringIO()
    p = C.Progress(3, stream)
    assert (p.total, p.done, p.stream) == (3, 0, stream)
    clock.t += 7.4
    p({"case": 4, "seed": 9, "case_wall_s": 0.26, "rows": [
        {"engine": "pinocchio", "status": "pass"}, {"engine": REFERENCE, "status": "fail"},
        {"engine": "mujoco", "status": "fail"}]})
    clock.t += 5.0
    p({"case": 5, "seed": 10, "case_wall_s": 1.0, "rows": [
        {"engine": REFERENCE, "status": "pass"}, {"engine": "pinocchio", "status": "error"}]})
    p({"case": 6, "seed": 11, "case_wall_s": 2.0, "rows": [
        {"engine": "drake", "status": "pass"}]})
    assert stream.getvalue().splitlines() == [
        "[1/3] case 4 (seed 9): reference fail, pinocchio pass, mujoco fail (0.3 s; 7 s elapsed)",
        "[2/3] case 5 (seed 10): pinocchio error (1.0 s; 12 s elapsed)",
        "[3/3] case 6 (seed 11): drake pass (2.0 s; 12 s elapsed)"]


def test_progress_writes_to_stderr_by_default(clock, capsys):
    C.Progress(1)({"case": 0, "seed": 1, "case_wall_s": 0.0, "rows": []})
    assert capsys.readouterr().err == "[1/1] case 0 (seed 1):  (0.0 s; 0 s elapsed)\n"


def test_case_timeout_is_the_stuck_rows_exception():
    assert issubclass(CaseTimeout, BaseException)


def test_worker_setup_ignores_sigint_in_the_main_thread_only(monkeypatch):
    import signal
    import threading

    from crossval.studies.sweep import worker_setup

    calls = []
    monkeypatch.setattr(signal, "signal", lambda sig, handler: calls.append((sig, handler)))
    worker_setup.dask_setup(None)
    assert calls == [(signal.SIGINT, signal.SIG_IGN)]
    t = threading.Thread(target=worker_setup.dask_setup, args=(None,))
    t.start()
    t.join()
    assert calls == [(signal.SIGINT, signal.SIG_IGN)]  # not from another thread


# ---- run_cases -----------------------------------------------------------------------------------

def _serial_task(case, engines, mutation, timeout):
    if case.raises is not None:
        raise case.raises
    C.time.advance(case.run_s)
    out = task(case, engines, mutation, timeout)
    out["args"] = (engines, mutation, timeout)
    return out


@pytest.fixture
def engines_as_given(monkeypatch):
    monkeypatch.setattr(C, "resolve_engines",
                        lambda engines: ("all",) if engines is None else tuple(engines))


def test_run_cases_serially_in_case_order_with_progress(clock, engines_as_given, capsys):
    cases = [Case(0, 11, run_s=1.5), Case(1, 12, raises=RuntimeError("x")), Case(2, 13, run_s=2.0)]
    outs, info = C.run_cases(cases, engines=["e1"], scheduler="serial", mutation="m",
                             timeout=4.0, task=_serial_task)
    assert [o["seed"] for o in outs] == [11, 12, 13]
    assert outs[0]["args"] == (("e1",), "m", 4.0) and outs[2]["case_wall_s"] == 2.0
    assert [(r["engine"], r["status"], r["message"]) for r in outs[1]["rows"]] == [
        (REFERENCE, "error", "RuntimeError: x"), ("e1", "error", "RuntimeError: x")]
    assert info == {"scheduler": "serial", "n_workers": 1, "wall_s": 3.5}
    err = capsys.readouterr().err.splitlines()
    assert [line.split(":")[0] for line in err] == ["[1/3] case 0 (seed 11)",
                                                    "[2/3] case 1 (seed 12)",
                                                    "[3/3] case 2 (seed 13)"]
    outs, info = C.run_cases(cases[:1], scheduler="serial", progress=False, task=_serial_task)
    assert outs[0]["args"] == (("all",), None, 300.0)  # the default timeout
    assert capsys.readouterr().err == ""


@pytest.fixture
def fake_dask(monkeypatch, clock):
    rec = types.SimpleNamespace(clients=[], runs=[], workers={"w1": {}, "w2": {}, "w3": {}})

    @contextlib.contextmanager
    def dask_client(scheduler, n_workers):
        rec.clients.append((scheduler, n_workers))
        clock.advance(4.0)  # starting the cluster
        rec.client = types.SimpleNamespace(scheduler_info=lambda: {"workers": rec.workers})
        yield rec.client

    def run_dask(client, cases, args, task, report):
        rec.runs.append((client, [c.seed for c in cases], args, task))
        clock.advance(6.0)
        outs = {k: {"case": k, "seed": c.seed, "rows": [], "case_wall_s": 0.0}
                for k, c in enumerate(cases)}
        for k in sorted(outs, reverse=True):  # as they finish, not in case order
            report(outs[k])
        return outs

    monkeypatch.setattr(C, "dask_client", dask_client)
    monkeypatch.setattr(C, "_run_dask", run_dask)
    return rec


def test_run_cases_on_dask(fake_dask, engines_as_given, capsys):
    outs, info = C.run_cases([Case(0, 1), Case(1, 2)], engines=["e1"], mutation="m",
                             timeout=5.0, task=_serial_task)
    assert [o["seed"] for o in outs] == [1, 2]
    assert fake_dask.clients == [(None, 2)]  # a LocalCluster of 2 workers by default
    ((client, seeds, args, t),) = fake_dask.runs
    assert seeds == [1, 2] and args == (("e1",), "m", 5.0) and t is _serial_task
    assert client is fake_dask.client
    assert info == {"scheduler": "LocalCluster", "n_workers": 3, "startup_s": 4.0,
                    "wall_s": 10.0}
    assert [line[:5] for line in capsys.readouterr().err.splitlines()] == ["[1/2]", "[2/2]"]
    fake_dask.workers = {}
    outs, info = C.run_cases([Case(0, 1)], scheduler="tcp://h:1", n_workers=4, progress=False,
                             task=_serial_task)
    assert fake_dask.clients[-1] == ("tcp://h:1", 4)
    assert info == {"scheduler": "tcp://h:1", "n_workers": 4, "startup_s": 4.0, "wall_s": 10.0}
    assert capsys.readouterr().err == ""


def _loop_errors_of_a_sync_interrupted_before_start(monkeypatch) -> list:
    """Run distributed's own ``sync`` on a real event loop with Ctrl-C landing in its first
    wait, before the awaited call has started; return the records tornado's callback logger
    then passes to its handlers. The loop is held busy until ``sync`` has raised, so that its
    cancel callback is queued before the call starts whatever the machine's load (a free loop
    thread can start the call first, and then there is no NameError to log)."""
    import asyncio
    import logging
    import threading

    from distributed import utils as dutils

    class InterruptedEvent(threading.Event):
        def wait(self, timeout=None):
            raise KeyboardInterrupt

    async def never():
        await asyncio.sleep(60)

    log = logging.getLogger("tornado.application")
    seen: list = []
    handler = logging.Handler()
    handler.emit = seen.append
    log.addHandler(handler)
    runner = dutils.LoopRunner(asynchronous=False)
    runner.start()
    held, release = threading.Event(), threading.Event()

    def hold():
        held.set()
        release.wait(10)

    try:
        runner.loop.add_callback(hold)
        assert held.wait(10)
        with monkeypatch.context() as m:
            m.setattr(dutils, "threading", types.SimpleNamespace(
                Event=InterruptedEvent, get_ident=threading.get_ident))
            with pytest.raises(KeyboardInterrupt):
                dutils.sync(runner.loop, never)
        release.set()
        drained = threading.Event()
        runner.loop.add_callback(drained.set)  # after the cancel callback: the loop ran it
        assert drained.wait(10)
    finally:
        release.set()
        runner.stop()
        log.removeHandler(handler)
    return seen


def test_a_ctrl_c_before_a_dask_call_starts_logs_no_traceback(monkeypatch):
    """distributed's ``sync`` raises NameError in its cancel callback when Ctrl-C lands before
    the call it waits for has started, and tornado logs that with a traceback (seen on stderr of
    an interrupted sweep). Without the filter the record is there (this distributed still has
    the race; if not, the filter can go); with it the record is dropped."""
    import logging

    log = logging.getLogger("tornado.application")
    monkeypatch.setattr(log, "filters", [])
    bare = _loop_errors_of_a_sync_interrupted_before_start(monkeypatch)
    assert [type(r.exc_info[1]) for r in bare] == [NameError], bare
    C.silence_cancel_before_start()
    C.silence_cancel_before_start()  # once per process
    assert sum(isinstance(f, C._CancelBeforeStartFilter) for f in log.filters) == 1
    assert _loop_errors_of_a_sync_interrupted_before_start(monkeypatch) == []


def test_the_cancel_filter_passes_every_other_loop_error(monkeypatch):
    """Only that NameError from distributed/utils.py's ``cancel`` is dropped: another error of
    the same logger, a NameError elsewhere, or a record without an exception passes."""
    import logging

    filt = C._CancelBeforeStartFilter()

    def record_of(source: str, name: str, filename: str):
        namespace: dict = {}
        exec(compile(source, filename, "exec"), namespace)
        try:
            namespace[name]()
        except Exception as exc:  # noqa: BLE001 - the record carries it
            return logging.LogRecord("tornado.application", logging.ERROR, filename, 1,
                                     "Exception in callback", None,
                                     (type(exc), exc, exc.__traceback__))
        raise AssertionError("the source did not raise")

    cancel_src = "def cancel():\n    return future\n"
    utils_path = "/site-packages/distributed/utils.py"
    assert not filt.filter(record_of(cancel_src, "cancel", utils_path))
    assert filt.filter(record_of(cancel_src, "cancel", "/site-packages/distributed/client.py"))
    assert filt.filter(record_of("def other():\n    return future\n", "other", utils_path))
    assert filt.filter(record_of("def cancel():\n    raise ValueError\n", "cancel", utils_path))
    assert filt.filter(logging.LogRecord("tornado.application", logging.ERROR, "x", 1,
                                         "no exception", None, None))
    # a Windows path of the same file is the same file
    assert not filt.filter(record_of(cancel_src, "cancel",
                                     "C:\\Python\\Lib\\site-packages\\distributed\\utils.py"))
    # a NameError that was never raised has no traceback to look into: it passes
    never_raised = NameError("future")
    assert filt.filter(logging.LogRecord("tornado.application", logging.ERROR, "x", 1, "m", None,
                                         (NameError, never_raised, None)))
