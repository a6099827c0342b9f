"""Randomized sweeps (crossval.studies.sweep): seeded cases, Dask equals serial, planted bugs found and
shrunk, failures and timeouts recorded, outputs and command line."""

from __future__ import annotations

import argparse
import csv
import json
import math
import pickle

import numpy as np
import pytest

from crossval import lagrangian
from crossval.studies import sweep
from crossval.foundations.params import PAPER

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
    a, b = sweep.make_cases(40, seed=11), sweep.make_cases(40, seed=11)
    assert a == b
    assert sweep.make_cases(40, seed=12) != a
    assert len({c.seed for c in a}) == 40
    assert sweep.make_case(a[7].seed, index=7) == a[7]  # a case is rebuilt from its own seed
    kinds = set()
    for c in a:
        assert abs(math.sin(c.q0[1])) >= sweep.MIN_SIN_THETA
        assert max(abs(t) for t in c.tau) <= sweep.MAX_TORQUE
        assert math.hypot(c.omega[0], c.omega[1]) * PAPER.R <= sweep.MAX_ROLL_SPEED
        p = c.params
        assert p.r_m ** 2 + p.r_p ** 2 <= p.R ** 2 * (1 + 1e-12)
        A = lagrangian.constraint_matrix(np.asarray(c.q0), p)
        assert np.linalg.norm(A @ c.qd0) < 1e-12  # on the rolling constraint by construction
        assert pickle.loads(pickle.dumps(c)) == c
        kinds.add((c.kind, c.varied, c.damped))
    assert {k[0] for k in kinds} == {"free", "torque"}
    assert {k[1] for k in kinds} == {True, False} and {k[2] for k in kinds} == {True, False}


def test_dask_local_cluster_equals_serial(serial_results):
    pytest.importorskip("dask.distributed")
    dask_results = sweep.run_sweep(N_CASES, seed=SEED, t_end=T_END, n_workers=2, progress=False)
    assert dask_results["execution"]["scheduler"] == "LocalCluster"
    assert dask_results["execution"]["n_workers"] == 2
    assert _comparable(dask_results["rows"]) == _comparable(serial_results["rows"])
    # the exact reference agrees with the Lagrangian on every case, within the table
    pin = [r for r in serial_results["rows"] if r["engine"] == "pinocchio"]
    assert len(pin) == N_CASES and all(r["status"] == "pass" for r in pin), pin


def test_summary_and_outputs(serial_results, tmp_path):
    rows = serial_results["rows"]
    assert len(rows) == N_CASES * 4  # reference + 3 engines per case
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
    assert json.loads(json_path.read_text())["counts"]["pinocchio"]["total"] == N_CASES


def test_planted_bug_is_found_and_shrunk():
    mutation = "flipped_rolling_sign"
    res = sweep.run_sweep(10, seed=5, t_end=T_END, engines=("pinocchio",), scheduler="serial",
                          mutation=mutation, progress=False)
    failing = [r for r in res["rows"] if r["engine"] == "pinocchio" and r["status"] == "fail"]
    assert failing, "the planted bug went unnoticed"
    case = next(c for c in sweep.make_cases(10, 5, T_END) if c.index == failing[0]["case"])
    shrunk = sweep.shrink(case, "pinocchio", mutation=mutation)
    assert shrunk["nonzero_after"] < shrunk["nonzero_before"]
    assert shrunk["t_end_after"] < case.t_end
    assert "trajectory_state" in shrunk["failing"]
    small = sweep.Case(**shrunk["case"])
    assert not any(small.tau) and small.t_end <= T_END / 4
    # the printed test reproduces the failure while the bug is planted ...
    namespace: dict = {}
    exec(shrunk["pytest"], namespace)
    test_fn = next(v for k, v in namespace.items() if k.startswith("test_"))
    with pytest.raises(AssertionError):
        test_fn()
    # ... and the same case passes without it
    row = next(r for r in sweep.run_case(small, ("pinocchio",)) if r["engine"] == "pinocchio")
    assert row["status"] == "pass", row


def test_failures_and_timeouts_are_recorded_not_raised():
    case = sweep.make_cases(1, seed=SEED, t_end=T_END)[0]
    rows = sweep.run_case(case, ("pinocchio", "mujoco"), timeout=0.05)
    status = {r["engine"]: r["status"] for r in rows}
    assert status["pinocchio"] == status["mujoco"] == "timeout"
    assert status["lagrangian"] in ("pass", "timeout")  # the reference may finish in time
    timed_out = [r for r in rows if r["status"] == "timeout"]
    assert all(r["seed"] == case.seed and "CaseTimeout" in r["message"] for r in timed_out)
    # the cache was left usable: the same case completes afterwards
    rows = sweep.run_case(case, ("pinocchio",), timeout=60)
    assert [r["status"] for r in rows] == ["pass", "pass"]
    # contact-unsafe: rolling at 2 pi R/s lifts off at t = 0.43 s (paper_free); compared up to
    # the horizon and flagged
    fast = sweep.Case(seed=0, q0=(0.0, math.pi / 2) + (0.0,) * 7, omega=(0.0, 2 * math.pi, 0.0),
                      alpha_d=(0.0,) * 4, tau=(0.0,) * 4, t_end=0.6)
    rows = {r["engine"]: r for r in sweep.run_case(fast, ("pinocchio", "mujoco"))}
    assert rows["pinocchio"]["flag"].startswith("lift_off at t = 0.4")
    assert rows["mujoco"]["flag"].startswith("contact_unsafe: N < 0.1 weight")
    assert rows["mujoco"]["horizon"] < 0.43 and rows["mujoco"]["status"] == "pass"
    # a reference that cannot run (start at gimbal lock) is an error row, engines skipped
    import dataclasses

    bad = dataclasses.replace(case, q0=(0.0, 1e-5) + case.q0[2:])
    out = sweep.run_case_task(bad, ("pinocchio",))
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
    seed = sweep.case_seeds(1, 7)[0]
    args = parser.parse_args(["sweep", "--case", str(seed), "--engines", "pinocchio",
                              "--t-end", "0.2"])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "pinocchio" in out and str(seed) in out


def test_bad_arguments_raise_parameter_error():
    from crossval.errors import ParameterError

    with pytest.raises(ParameterError, match="engine"):
        sweep.run_sweep(1, seed=1, engines=("bullet",), scheduler="serial")
    with pytest.raises(ParameterError, match="mutation"):
        sweep.run_sweep(1, seed=1, mutation="nope", scheduler="serial")
    with pytest.raises(ParameterError, match="n"):
        sweep.run_sweep(0, seed=1, scheduler="serial")
