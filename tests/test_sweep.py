"""Randomized sweeps (crossval.studies.sweep): seeded cases, Dask equals serial, planted bugs found and
shrunk, failures, timeouts and dead workers recorded, engines from the registry (plugins
included, an engine that does not load an error row), outputs and command line."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import gc
import json
import math
import os
import pickle
import sys
import types

import numpy as np
import pytest

from crossval import engines as engine_registry
from crossval import lagrangian
from crossval.checks import tolerances
from crossval.engines import available_engines
from crossval.engines.base import AdapterBase, Capabilities
from crossval.errors import ParameterError
from crossval.families.scenarios import sweep as scenarios
from crossval.foundations.params import PAPER
from crossval.studies import sweep

#: One xdist worker runs this module's tests (they share an expensive fixture).
pytestmark = pytest.mark.xdist_group("sweep")

N_CASES, T_END, SEED = 6, 0.5, 3


def _comparable(rows):
    """Rows without wall times, NaN made comparable, in case x engine order."""
    out = []
    for r in sorted(rows, key=lambda r: (r["case"], r["engine"])):
        out.append({k: ("nan" if isinstance(v, float) and math.isnan(v) else v)
                    for k, v in r.items() if k != "wall_s"})
    return out


@pytest.fixture(scope="module")
def serial_results():
    return sweep.run_sweep(N_CASES, seed=SEED, t_end=T_END, scheduler="serial", progress=False)


def test_cases_are_seeded_valid_and_picklable():
    a, b = scenarios.make_cases(40, seed=11), scenarios.make_cases(40, seed=11)
    assert a == b
    assert scenarios.make_cases(40, seed=12) != a
    assert len({c.seed for c in a}) == 40
    assert scenarios.make_case(a[7].seed, index=7) == a[7]  # a case is rebuilt from its own seed
    kinds = set()
    for c in a:
        assert abs(math.sin(c.q0[1])) >= scenarios.MIN_SIN_THETA
        assert max(abs(t) for t in c.tau) <= scenarios.MAX_TORQUE
        assert math.hypot(c.omega[0], c.omega[1]) * PAPER.R <= scenarios.MAX_ROLL_SPEED
        p = c.params
        assert p.r_m ** 2 + p.r_p ** 2 <= p.R ** 2 * (1 + 1e-12)
        A = lagrangian.constraint_matrix(np.asarray(c.q0), p)
        assert np.linalg.norm(A @ c.qd0) < 1e-12  # on the rolling constraint by construction
        assert pickle.loads(pickle.dumps(c)) == c
        kinds.add((c.kind, c.varied, c.damped))
    assert {k[0] for k in kinds} == {"free", "torque"}
    assert {k[1] for k in kinds} == {True, False} and {k[2] for k in kinds} == {True, False}


@pytest.mark.slow  # a two-worker LocalCluster sweep (~50 s; test_sweep_bookkeeping runs Dask by default)
def test_dask_local_cluster_equals_serial(serial_results):
    pytest.importorskip("dask.distributed")
    dask_results = sweep.run_sweep(N_CASES, seed=SEED, t_end=T_END, n_workers=2, progress=False)
    assert dask_results["execution"]["scheduler"] == "LocalCluster"
    assert dask_results["execution"]["n_workers"] == 2
    assert _comparable(dask_results["rows"]) == _comparable(serial_results["rows"])
    # the exact reference agrees with the Lagrangian on every case, within the table
    pin = [r for r in serial_results["rows"] if r["engine"] == "pinocchio"]
    assert len(pin) == N_CASES and all(r["status"] == "pass" for r in pin), pin
    # every engine ran every case (a cached engine broken by an earlier case shows up here)
    broken = [r for r in serial_results["rows"] if r["status"] in ("error", "timeout")]
    assert not broken, [(r["engine"], r["seed"], r["message"]) for r in broken]


def test_summary_and_outputs(serial_results, tmp_path):
    rows = serial_results["rows"]
    engines = serial_results["settings"]["engines"]  # default: every registered engine that loads
    assert engines == [n for n, why in available_engines().items() if why is None]
    assert {"pinocchio", "mujoco", "pybullet"} <= set(engines)
    assert len(rows) == N_CASES * (1 + len(engines))  # reference + each engine per case
    ranks = [(sweep.STATUSES.index(r["status"]),
              -(r["worst_ratio"] if math.isfinite(r["worst_ratio"]) else -1)) for r in rows]
    assert ranks == sorted(ranks)  # worst first
    s = serial_results["summary"]
    st = s["distributions"]["pinocchio"]["trajectory_state"]
    assert sum(v["n"] for v in st.values()) == N_CASES
    for v in st.values():
        assert v["min"] <= v["median"] <= v["p90"] <= v["max"] <= v["bound"] and v["holds"]
    assert s["worst"] and s["worst"][0]["command"].startswith("crossval sweep --case ")
    text = sweep.format_summary(s)
    assert "pinocchio" in text and "trajectory_state" in text and "worst cases" in text
    csv_path, json_path = sweep.write_outputs(serial_results, tmp_path)
    with csv_path.open() as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == len(rows) and table[0]["engine"] == rows[0]["engine"]
    assert {"seed", "status", "wall_s", "tau1", "m", "contact_path", "bound_contact_path"} <= set(table[0])
    assert int(table[0]["seed"]) == rows[0]["seed"] < 2 ** 63
    def no_bare_non_finite(token):
        raise AssertionError(f"{token} in {json_path.name}: the JSON policy writes strings")

    summary = json.loads(json_path.read_text(), parse_constant=no_bare_non_finite)
    assert summary["counts"]["pinocchio"]["total"] == N_CASES


@pytest.mark.slow  # a 1-D shrinking study over many sweep cases (~30 s)
def test_planted_bug_is_found_and_shrunk():
    mutation = "flipped_rolling_sign"
    res = sweep.run_sweep(10, seed=5, t_end=T_END, engines=("pinocchio",), scheduler="serial",
                          mutation=mutation, progress=False)
    failing = [r for r in res["rows"] if r["engine"] == "pinocchio" and r["status"] == "fail"]
    assert failing, "the planted bug went unnoticed"
    case = next(c for c in scenarios.make_cases(10, 5, T_END) if c.index == failing[0]["case"])
    shrunk = scenarios.shrink(case, "pinocchio", mutation=mutation)
    assert shrunk["nonzero_after"] < shrunk["nonzero_before"]
    assert shrunk["t_end_after"] < case.t_end
    assert "trajectory_state" in shrunk["failing"]
    small = scenarios.Case(**shrunk["case"])
    assert not any(small.tau) and small.t_end <= T_END / 4
    # the printed test reproduces the failure while the bug is planted ...
    namespace: dict = {}
    exec(shrunk["pytest"], namespace)
    test_fn = next(v for k, v in namespace.items() if k.startswith("test_"))
    with pytest.raises(AssertionError):
        test_fn()
    # ... and the same case passes without it
    row = next(r for r in scenarios.run_case(small, ("pinocchio",)) if r["engine"] == "pinocchio")
    assert row["status"] == "pass", row


def test_failures_and_timeouts_are_recorded_not_raised():
    case = scenarios.make_cases(1, seed=SEED, t_end=T_END)[0]
    # 2 ms: the reference alone needs ~10^3 right-hand sides of ~40 us (0.5 s at rtol 1e-12), so
    # the deadline passes before any engine has finished on any machine (at 0.05 s a fast one
    # finished the reference and Pinocchio in time)
    rows = scenarios.run_case(case, ("pinocchio", "mujoco"), timeout=0.002)
    status = {r["engine"]: r["status"] for r in rows}
    assert status["pinocchio"] == status["mujoco"] == "timeout"
    assert status["lagrangian"] in ("pass", "timeout")  # the reference may finish in time
    timed_out = [r for r in rows if r["status"] == "timeout"]
    assert all(r["seed"] == case.seed and "CaseTimeout" in r["message"] for r in timed_out)
    # the cache was left usable: the same case completes afterwards
    rows = scenarios.run_case(case, ("pinocchio",), timeout=60)
    assert [r["status"] for r in rows] == ["pass", "pass"]
    # contact-unsafe: rolling at 2 pi R/s lifts off at t = 0.43 s (paper_free); compared up to
    # the horizon and flagged
    fast = scenarios.Case(seed=0, q0=(0.0, math.pi / 2) + (0.0,) * 7, omega=(0.0, 2 * math.pi, 0.0),
                      alpha_d=(0.0,) * 4, tau=(0.0,) * 4, t_end=0.6)
    rows = {r["engine"]: r for r in scenarios.run_case(fast, ("pinocchio", "mujoco"))}
    assert rows["pinocchio"]["flag"].startswith("lift_off at t = 0.4")
    assert rows["mujoco"]["flag"].startswith("contact_unsafe: N < 0.1 weight")
    assert rows["mujoco"]["horizon"] < 0.43 and rows["mujoco"]["status"] == "pass"
    # a reference that cannot run (start at gimbal lock) is an error row, engines skipped
    bad = dataclasses.replace(case, q0=(0.0, 1e-5) + case.q0[2:])
    out = scenarios.run_case_task(bad, ("pinocchio",))
    statuses = {r["engine"]: r["status"] for r in out["rows"]}
    assert statuses == {"lagrangian": "error", "pinocchio": "skipped"}
    assert "SingularConfiguration" in out["rows"][0]["message"]


def test_cli_registers_and_runs_one_case(capsys):
    parser = argparse.ArgumentParser(prog="crossval")
    sweep.add_cli(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["sweep", "-n", "5", "--seed", "7", "--engines", "pinocchio",
                              "--workers", "3", "--t-end", "0.3", "--scheduler", "serial"])
    assert (args.n, args.seed, args.engines, args.workers, args.t_end, args.scheduler) == (
        5, 7, ["pinocchio"], 3, 0.3, "serial")
    seed = scenarios.case_seeds(1, 7)[0]
    args = parser.parse_args(["sweep", "--case", str(seed), "--engines", "pinocchio",
                              "--t-end", "0.2"])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "pinocchio" in out and str(seed) in out


def test_bad_arguments_raise_parameter_error():
    with pytest.raises(ParameterError, match="engine"):
        sweep.run_sweep(1, seed=1, engines=("bullet",), scheduler="serial")
    with pytest.raises(ParameterError, match="mutation"):
        sweep.run_sweep(1, seed=1, mutation="nope", scheduler="serial")
    with pytest.raises(ParameterError, match="mutation"):
        sweep.run_sweep(1, seed=1, mutation="bob_mass:bullet", scheduler="serial")
    with pytest.raises(ParameterError, match="n"):
        sweep.run_sweep(0, seed=1, scheduler="serial")
    parser = argparse.ArgumentParser(prog="crossval")
    sweep.add_cli(parser.add_subparsers(dest="command"))
    assert parser.parse_args(["sweep", "--mutation", "bob_mass:mujoco"]).mutation == "bob_mass:mujoco"
    with pytest.raises(SystemExit):
        parser.parse_args(["sweep", "--mutation", "bob_mass:bullet"])


def test_bob_mass_mutation_is_planted_in_that_engine_only():
    case = next(c for c in scenarios.make_cases(10, seed=SEED, t_end=T_END)
                if c.kind == "torque" and not c.varied)
    clean = sweep.get_cached_engine("pinocchio", case.params)
    mutated = sweep.get_cached_engine("pinocchio", case.params, "bob_mass:pinocchio")
    assert mutated is not clean and mutated.params == clean.params == case.params
    # another engine is not touched: the same cached adapter as without the mutation
    assert sweep.get_cached_engine("mujoco", case.params, "bob_mass:pinocchio") is \
        sweep.get_cached_engine("mujoco", case.params)
    rows = {r["engine"]: r for r in scenarios.run_case(case, ("pinocchio",),
                                                    mutation="bob_mass:pinocchio")}
    assert rows["lagrangian"]["status"] == "pass"
    assert rows["pinocchio"]["status"] == "fail" and "trajectory_state" in rows["pinocchio"]["failing"]


def test_cached_engines_are_never_changed_by_a_case():
    """Damping reaches a cached adapter through with_params: a copy, which lives as long as the
    adapter it shares its world with (PyBullet's finalizer disconnects its physics server)."""
    damped = PAPER.replace(b_motor=0.02, b_roll=0.01)
    q = np.array([0.3, 1.1, -0.4, 0.2, -0.1, 0.5, -0.6, 0.7, 0.1])
    for name in ("pinocchio", "mujoco", "pybullet"):
        eng = sweep.get_cached_engine(name, PAPER)
        copy = sweep.get_cached_engine(name, damped)
        assert copy is not eng and copy.params == damped and eng.params == PAPER
        assert sweep.get_cached_engine(name, damped) is copy
        del copy
        gc.collect()
        back = sweep.get_cached_engine(name, PAPER)
        assert back.params == PAPER and eng.params == PAPER
        for adapter in (eng, back):
            assert np.all(np.isfinite(adapter.mass_matrix(q)))  # still usable


def test_a_case_does_not_depend_on_the_cases_before_it():
    """The same case gives the same rows on a fresh cache and after damped and varied cases
    (what lets a Dask sweep equal a serial one, whichever worker ran what)."""
    cases = scenarios.make_cases(6, seed=SEED, t_end=0.1)
    assert {c.damped for c in cases[:-1]} == {True, False} and any(c.varied for c in cases)
    last = next(c for c in reversed(cases) if not c.damped and not c.varied)
    engines = ("mujoco", "pybullet")  # engines whose worlds keep state between runs
    assert cases[0].damped and not cases[0].varied  # a damped case first on a fresh cache
    sweep.drop_cached()
    first = _comparable(scenarios.run_case(last, engines))
    sweep.drop_cached()
    for c in cases:
        scenarios.run_case(c, engines)
    assert _comparable(scenarios.run_case(last, engines)) == first


def _patched_registry(monkeypatch, name: str, target: str) -> None:
    """Register ``name`` -> ``target`` for this test only (as an entry point would)."""
    monkeypatch.setitem(engine_registry.registry(), name, target)
    monkeypatch.setattr(engine_registry, "_CLASSES", dict(engine_registry._CLASSES))
    monkeypatch.setattr(tolerances, "TOLERANCES", dict(tolerances.TOLERANCES))


def test_a_plugin_engine_runs_through_the_sweep_unchanged(monkeypatch):
    """An engine the sweep has never heard of, registered like an entry-point plugin, is in the
    default engines and is checked by its capabilities and its own tolerance rows."""
    name = "sweep_twin"

    class Twin(AdapterBase):
        """The Lagrangian again, as an exact-rolling engine."""

        capabilities = Capabilities(exact_rolling=True, energy=True)
        TOLERANCES = (  # as tests/plugin_pkg's twin: each row with its measurement
            tolerances.Tolerance("trajectory_state", name, 1e-12,
                                 "the reference's own integration: measured 0",
                                 measured=0.0, resolution=tolerances.ULP_1, headroom=5000,
                                 measured_at="the twin plugin's row"),
            tolerances.Tolerance("energy_drift", name, 1e-9,
                                 "the reference's own integration: measured 3.9e-12",
                                 measured=3.868e-12, headroom=500,
                                 measured_at="the twin plugin's row"),
            tolerances.Tolerance("lift_off_time", name, 0,
                                 "the reference's own integration: the same sample, exactly 0",
                                 measured=0.0, measured_at="the twin plugin's row"),
        )

        def __init__(self, params=PAPER, files=None):
            self.params = params

        def simulate(self, initial, t_end=None, *, tau=None, dt=None, n_samples=501, **kw):
            tr = lagrangian.simulate(initial, t_end, tau=tau, params=self.params,
                                     n_samples=n_samples)
            tr.source = name
            return tr

    Twin.name = name
    module = types.ModuleType("crossval_sweep_test_twin")
    module.Twin = Twin
    monkeypatch.setitem(sys.modules, module.__name__, module)
    _patched_registry(monkeypatch, name, f"{module.__name__}:Twin")
    assert name in sweep.default_engines()
    res = sweep.run_sweep(1, seed=SEED, t_end=0.2, scheduler="serial", progress=False)
    assert name in res["settings"]["engines"]
    row = next(r for r in res["rows"] if r["engine"] == name)
    assert row["status"] == "pass", row
    assert row["bound_trajectory_state"] == 1e-12 and row["trajectory_state"] <= 1e-12
    assert math.isnan(row["contact_path"])  # exact rolling: held to every state, not the path


def test_an_engine_that_does_not_load_is_an_error_row_never_a_pass(monkeypatch, tmp_path):
    from crossval.studies import run

    name = "sweep_broken"
    _patched_registry(monkeypatch, name, "crossval_sweep_no_such_module:Engine")
    assert name not in sweep.default_engines()
    res = sweep.run_sweep(2, seed=SEED, t_end=0.2, engines=("pinocchio", name),
                          scheduler="serial", progress=False, out_dir=tmp_path)
    broken = [r for r in res["rows"] if r["engine"] == name]
    assert sorted(r["seed"] for r in broken) == sorted(scenarios.case_seeds(2, SEED))
    assert all(r["status"] == "error" and "EngineNotAvailable" in r["message"]
               and "cannot load" in r["message"] for r in broken), broken
    assert res["summary"]["counts"][name]["error"] == 2 and not res["summary"]["ok"]
    # ... also when the reference cannot run (then the engines that load are skipped)
    case = scenarios.make_cases(1, seed=SEED, t_end=0.2)[0]
    bad = dataclasses.replace(case, q0=(0.0, 1e-5) + case.q0[2:])
    status = {r["engine"]: r["status"] for r in scenarios.run_case(bad, ("pinocchio", name))}
    assert status == {"lagrangian": "error", "pinocchio": "skipped", name: "error"}
    # the summary's NaN (an error row's worst ratio) is a string, read back by the report
    loaded = run.load_sweep(tmp_path)
    worst = loaded["summary"]["worst"][0]
    assert worst["engine"] == name and worst["status"] == "error" and worst["worst_ratio"] == "nan"


@pytest.mark.dask_cluster
def test_a_killed_worker_leaves_error_rows_with_the_case_seed():
    """A task whose worker process dies is recorded (error rows with its seed); the other
    cases still run."""
    pytest.importorskip("dask.distributed")
    import dask

    cases = scenarios.make_cases(2, seed=SEED, t_end=0.05)
    doomed = cases[0].seed

    def task(case, engines, mutation, timeout):  # a local function: pickled by value
        if case.seed == doomed:
            os._exit(3)  # the worker process dies in the middle of the task
        return scenarios.run_case_task(case, engines, mutation, timeout)

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):  # no retries
        outs, info = sweep.run_cases(cases, engines=("pinocchio",), n_workers=2,
                                     progress=False, task=task)
    assert info["scheduler"] == "LocalCluster"
    lost, survivor = outs
    assert lost["seed"] == doomed and [r["engine"] for r in lost["rows"]] == ["lagrangian",
                                                                              "pinocchio"]
    assert all(r["status"] == "error" and r["seed"] == doomed and r["case"] == 0
               and "KilledWorker" in r["message"] for r in lost["rows"]), lost["rows"]
    assert survivor["seed"] == cases[1].seed
    assert [r["status"] for r in survivor["rows"]] == ["pass", "pass"], survivor["rows"]
