"""The sweep's bookkeeping (crossval.studies.sweep): every case drawn from its own recorded seed,
every case x model a row, the summary counting exactly the rows, and no case lost when its task
raises, hangs past its deadline, or kills its worker process.

Everything here is short: horizons of 0.02 s (3 samples) and the one cheap engine (Pinocchio).
"""

from __future__ import annotations

import collections
import contextlib
import math
import random
import signal
import threading

import numpy as np
import pytest

from crossval import lagrangian
from crossval.engines.pinocchio_ import PinocchioEngine
from crossval.families.common import rows as sweep_rows
from crossval.families.scenarios import sweep as scenarios
from crossval.studies import sweep
from crossval.studies.sweep import cluster

pytestmark = pytest.mark.xdist_group("sweep")

SEED, T_END, N = 41, 0.02, 3
ENGINES = ("pinocchio",)
MODELS = (sweep.REFERENCE, *ENGINES)


@contextlib.contextmanager
def fail_after(seconds: float):
    """Fail (instead of hanging the suite) if the block takes longer than ``seconds`` (a no-op
    where SIGALRM cannot be used: off the main thread, or without it)."""
    def expired(signum, frame):
        raise AssertionError(f"still running after {seconds:g} s: the sweep hangs")

    if not hasattr(signal, "SIGALRM") or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture(scope="module")
def traced_sweep():
    """A serial sweep of N cases, with the initial state every model was started from (the
    reference's ``lagrangian.simulate`` and Pinocchio's ``simulate`` wrapped: they still run)."""
    seen = collections.defaultdict(list)
    real_ref, real_pin = lagrangian.simulate, PinocchioEngine.simulate

    def ref(initial, *args, **kw):
        seen[sweep.REFERENCE].append(tuple(np.array(x, copy=True) for x in initial))
        return real_ref(initial, *args, **kw)

    def pin(self, initial, *args, **kw):
        seen["pinocchio"].append(tuple(np.array(x, copy=True) for x in initial))
        return real_pin(self, initial, *args, **kw)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(lagrangian, "simulate", ref)
        mp.setattr(PinocchioEngine, "simulate", pin)
        res = sweep.run_sweep(N, seed=SEED, t_end=T_END, engines=ENGINES, scheduler="serial",
                              progress=False)
    return res, seen


# -- case generation ----------------------------------------------------------------------------
def test_case_seeds_follow_the_documented_seed_sequence():
    seeds = scenarios.case_seeds(30, SEED)
    assert seeds == scenarios.case_seeds(30, SEED)  # deterministic
    assert len(set(seeds)) == 30  # one seed per case
    assert set(seeds).isdisjoint(scenarios.case_seeds(30, SEED + 1))
    # SeedSequence(seed).spawn(n)[k], as 63 bits: case k does not depend on how many cases follow
    children = np.random.SeedSequence(SEED).spawn(30)
    assert seeds == [int(c.generate_state(1, np.uint64)[0]) >> 1 for c in children]
    assert scenarios.case_seeds(4, SEED) == seeds[:4]
    assert all(0 <= s < 2 ** 63 for s in seeds)
    cases = scenarios.make_cases(30, SEED, T_END)
    assert cases == scenarios.make_cases(30, SEED, T_END)
    assert [c.seed for c in cases] == seeds and [c.index for c in cases] == list(range(30))
    # a case is rebuilt from its seed alone, independent of every draw before it
    random.seed(0)
    np.random.seed(0)
    k = 17
    assert scenarios.make_case(seeds[k], T_END, index=k) == cases[k]
    assert scenarios.make_case(seeds[k], T_END) == scenarios.make_case(seeds[k], T_END)
    assert len({c.q0 for c in cases}) == 30


def test_the_recorded_seed_is_the_one_the_case_was_drawn_from(traced_sweep):
    res, seen = traced_sweep
    rows = res["rows"]
    assert res["settings"]["seed"] == SEED
    by_case = collections.defaultdict(list)
    for r in rows:
        by_case[r["case"]].append(r)
    assert sorted(by_case) == list(range(N))
    for k, case_rows in by_case.items():
        seeds = {r["seed"] for r in case_rows}
        assert seeds == {scenarios.case_seeds(N, SEED)[k]}, case_rows  # one seed per case, its own
        redrawn = scenarios.make_case(seeds.pop(), T_END, index=k)
        cols = redrawn.columns()
        for r in case_rows:  # every recorded case column is what the seed draws, exactly
            assert {c: r[c] for c in cols} == cols
    # ... and the state every model started from (in case order) is the one the recorded seed
    # draws, exactly
    recorded = {r["case"]: r["seed"] for r in rows}
    starts = [scenarios.make_case(recorded[k], T_END).initial for k in range(N)]
    for model in MODELS:
        assert len(seen[model]) == N
        for (q0, qd0), (want_q0, want_qd0) in zip(seen[model], starts):
            assert np.array_equal(q0, want_q0) and np.array_equal(qd0, want_qd0)
    # the command printed for the worst case reruns that seed
    for w in res["summary"]["worst"]:
        assert w["command"].startswith(f"crossval sweep --case {w['seed']} ")


# -- result collection --------------------------------------------------------------------------
def test_every_case_has_a_row_per_model_and_the_summary_counts_them(traced_sweep):
    res, _ = traced_sweep
    rows, summary = res["rows"], res["summary"]
    assert res["settings"]["engines"] == list(ENGINES)
    assert len(rows) == N * len(MODELS)
    assert collections.Counter((r["case"], r["engine"]) for r in rows) == {
        (k, m): 1 for k in range(N) for m in MODELS}
    assert all(r["status"] == "pass" for r in rows), [(r["engine"], r["message"]) for r in rows]
    assert_counts_match(rows, summary)
    assert len(res["execution"]["case_wall_s"]) == N


def assert_counts_match(rows, summary):
    assert set(summary["counts"]) == {r["engine"] for r in rows}
    for engine, counts in summary["counts"].items():
        mine = [r for r in rows if r["engine"] == engine]
        assert counts["total"] == len(mine)
        assert sum(counts[s] for s in sweep.STATUSES) == counts["total"]
        for s in sweep.STATUSES:
            assert counts[s] == sum(r["status"] == s for r in mine), (engine, s)
        assert counts["flagged"] == sum(bool(r["flag"]) for r in mine)
    bad = sum(c[s] for c in summary["counts"].values() for s in ("error", "timeout", "fail"))
    assert summary["ok"] == (bad == 0)


def test_rows_are_ranked_worst_first():
    assert sweep.STATUSES == ("error", "timeout", "fail", "pass", "skipped")
    case = scenarios.make_case(1, T_END, index=0)
    rows = [sweep_rows.make_row(case, f"e{i}", status, worst_ratio=ratio)
            for i, (status, ratio) in enumerate(
                [("pass", 0.1), ("skipped", math.nan), ("fail", 3.0), ("pass", 0.9),
                 ("timeout", math.nan), ("error", math.nan), ("fail", 7.0), ("pass", math.nan)])]
    random.Random(3).shuffle(rows)
    ranked = [(r["status"], r["worst_ratio"]) for r in sweep.sort_rows(rows)]
    assert [s for s, _ in ranked] == ["error", "timeout", "fail", "fail", "pass", "pass", "pass",
                                      "skipped"]
    assert [x for _, x in ranked[2:4]] == [7.0, 3.0]  # the larger value/bound first
    assert ranked[4][1] == 0.9 and ranked[5][1] == 0.1 and math.isnan(ranked[6][1])


# -- failures -----------------------------------------------------------------------------------
def test_raising_and_hanging_cases_are_rows_with_their_seed(monkeypatch):
    """In one serial sweep: an engine that raises, a reference stuck in a Python loop (the
    per-case deadline), a task that raises; the remaining case still passes."""
    cases = scenarios.make_cases(4, SEED, T_END)
    real_ref, real_pin = scenarios._reference, PinocchioEngine.simulate

    def reference(case, params):
        if case.index == 1:
            while True:  # a case that never finishes
                pass
        return real_ref(case, params)

    def pin(self, initial, *args, **kw):
        if np.array_equal(initial[0], cases[0].initial[0]):
            raise ValueError("boom\nsecond line of the message")
        return real_pin(self, initial, *args, **kw)

    def task(case, engines, mutation, timeout):
        if case.index == 2:
            raise RuntimeError("the task itself broke\nnot this line")
        return scenarios.run_case_task(case, engines, mutation, timeout)

    monkeypatch.setattr(scenarios, "_reference", reference)
    monkeypatch.setattr(PinocchioEngine, "simulate", pin)
    with fail_after(60):
        outs, info = sweep.run_cases(cases, engines=ENGINES, scheduler="serial", timeout=1.0,
                                     progress=False, task=task)
    assert info["scheduler"] == "serial"
    assert [o["seed"] for o in outs] == [c.seed for c in cases]
    status = [{r["engine"]: r["status"] for r in o["rows"]} for o in outs]
    assert status == [{"lagrangian": "pass", "pinocchio": "error"},
                      {"lagrangian": "timeout", "pinocchio": "timeout"},
                      {"lagrangian": "error", "pinocchio": "error"},
                      {"lagrangian": "pass", "pinocchio": "pass"}]
    for case, out in zip(cases, outs):
        assert [r["engine"] for r in out["rows"]] == list(MODELS)
        assert all(r["seed"] == case.seed and r["case"] == case.index for r in out["rows"])
    assert outs[0]["rows"][1]["message"] == "ValueError: boom"
    assert all(r["message"] == "CaseTimeout: case over 1 s (in lagrangian)"
               for r in outs[1]["rows"])
    assert all(r["message"] == "RuntimeError: the task itself broke" for r in outs[2]["rows"])
    # the summary counts these rows as they are
    rows = sweep.sort_rows([r for o in outs for r in o["rows"]])
    summary = sweep.sweep_summary({"rows": rows, "settings": {"t_end": T_END}})
    assert_counts_match(rows, summary)
    assert summary["counts"]["pinocchio"] == {"error": 2, "timeout": 1, "fail": 0, "pass": 1,
                                              "skipped": 0, "flagged": 0, "total": 4}
    assert not summary["ok"] and [r["status"] for r in rows[:3]] == ["error"] * 3


@pytest.mark.dask_cluster
def test_a_killed_or_stuck_worker_leaves_rows_with_its_seed_on_dask(monkeypatch):
    """On a LocalCluster: a case whose process is SIGKILLed, a case stuck in a C call (which the
    in-task deadline cannot interrupt), and a task that raises each leave rows with their seed,
    counted in the summary; the other case completes, and the sweep returns."""
    pytest.importorskip("dask.distributed")
    import dask

    plan = {0: "raise", 1: "kill", 3: "stuck"}  # case 2 is left alone

    def task(case, engines, mutation, timeout):  # local: pickled by value, runs in a worker
        import os
        import time

        what = plan.get(case.index)
        if what == "raise":
            raise RuntimeError("the task itself broke\nnot this line")
        if what == "kill":
            os.kill(os.getpid(), signal.SIGKILL)
        from crossval.families.scenarios import sweep as worker_runner

        real = worker_runner._reference

        def sabotaged(case_, params):
            time.sleep(600)  # one C call: the Deadline's CaseTimeout waits for it to return

        worker_runner._reference = sabotaged if what else real
        try:
            return worker_runner.run_case_task(case, engines, mutation, timeout)
        finally:
            worker_runner._reference = real

    # stuck: still running 1 s after its deadline passed; no retry of the killed task (Dask's
    # allowed-failures). Two workers for four cases: each case runs alone on its worker, so the
    # death and the restart cost no other case anything. The deadline, 10 s, is the one case 2
    # (a fresh worker's imports, then a 0.02-s case) must meet on a loaded machine.
    monkeypatch.setattr(cluster, "HUNG_GRACE_S", 1.0)
    monkeypatch.setattr(scenarios.PART, "task", lambda: task)
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), fail_after(120):
        res = sweep.run_sweep(4, seed=SEED, t_end=T_END, engines=ENGINES, n_workers=2,
                              timeout=10.0, progress=True)
    assert res["execution"]["scheduler"] == "LocalCluster"
    rows, seeds = res["rows"], scenarios.case_seeds(4, SEED)
    by_case = collections.defaultdict(dict)
    for r in rows:
        assert r["seed"] == seeds[r["case"]]
        by_case[r["case"]][r["engine"]] = r
    assert sorted(by_case) == [0, 1, 2, 3] and all(set(v) == set(MODELS) for v in by_case.values())
    status = {k: {m: r["status"] for m, r in v.items()} for k, v in by_case.items()}
    assert status == {0: {"lagrangian": "error", "pinocchio": "error"},
                      1: {"lagrangian": "error", "pinocchio": "error"},
                      2: {"lagrangian": "pass", "pinocchio": "pass"},
                      3: {"lagrangian": "timeout", "pinocchio": "timeout"}}
    for m in MODELS:
        assert by_case[0][m]["message"] == "RuntimeError: the task itself broke"
        assert by_case[1][m]["message"].startswith("KilledWorker: ")
        assert by_case[3][m]["message"].startswith("CaseTimeout: case over 10 s and still running")
    summary = res["summary"]
    assert_counts_match(rows, summary)
    for m in MODELS:
        assert summary["counts"][m] == {"error": 2, "timeout": 1, "fail": 0, "pass": 1,
                                        "skipped": 0, "flagged": 0, "total": 4}
    assert not summary["ok"]
    assert {w["seed"] for w in summary["worst"][:6]} == {seeds[0], seeds[1], seeds[3]}


# --- the row values, by hand (serial, no simulation: rows.fill_row / make_row / error_rows) ----
def test_fill_row_writes_each_value_bound_and_verdict_exactly():
    from crossval.checks.results import CheckResult
    from crossval.families.common import rows as R
    from crossval.families.scenarios.sweep import make_case

    case = make_case(7)
    row = R.make_row(case, "mujoco", "pass")
    assert row["engine"] == "mujoco" and row["status"] == "pass" and row["seed"] == case.seed
    assert all(math.isnan(row[q]) and math.isnan(row[f"bound_{q}"]) for q in R.QUANTITIES)
    dist = {d: float(i + 1) for i, d in enumerate(R.DISTANCES)}
    results = [
        CheckResult("trajectory", "contact_path", "mujoco", "w", 2e-6, 1e-5,
                    details={"distances": dist, "horizon": 0.75}),
        CheckResult("contact", "slip", "mujoco", "w", 3e-6, 1e-6),
        CheckResult("energy", "energy_drift", "mujoco", "w", math.nan, 1e-6),
    ]
    out = R.fill_row(row, results)
    assert out is row
    assert (row["contact_path"], row["bound_contact_path"]) == (2e-6, 1e-5)
    assert (row["slip"], row["bound_slip"]) == (3e-6, 1e-6)
    assert math.isnan(row["energy_drift"]) and row["bound_energy_drift"] == 1e-6
    assert [row[f"d_{d}"] for d in R.DISTANCES] == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert row["horizon"] == 0.75
    assert row["failing"] == "slip energy_drift" and row["status"] == "fail"
    assert row["worst_ratio"] == math.inf  # the diverged (NaN) check sorts first
    ok = R.fill_row(R.make_row(case, "mujoco", "pass"), results[:1])
    assert ok["status"] == "pass" and ok["failing"] == "" and ok["worst_ratio"] == 2e-6 / 1e-5
    assert math.isnan(R.fill_row(R.make_row(case, "x", "pass"), [])["worst_ratio"])
    errs = R.error_rows(case, ["a", "b"], "boom", status="timeout", flag="f")
    assert [(r["engine"], r["status"], r["message"], r["flag"], r["seed"]) for r in errs] == [
        ("a", "timeout", "boom", "f", case.seed), ("b", "timeout", "boom", "f", case.seed)]
    assert (R.ratio(1.0, 4.0), R.ratio(0.0, 0.0), R.ratio(1.0, 0.0), R.ratio(math.nan, 1.0)) == (
        0.25, 0.0, math.inf, math.inf)
