"""Closed-loop cases in the sweep (crossval.families.closed_loop.sweep): the draw is reproducible
from its seed and stays in its ranges, a short real case gives one row per model and check
against the table's bounds, planted failures fail, gimbal locks skip, and the CLI's errors."""

import dataclasses
import math

import numpy as np
import pytest

from crossval import cli
from crossval.checks.tolerances import tolerance
from crossval.closedloop import study as cl_study
from crossval.closedloop.compare import tracking_error
from crossval.closedloop.scenarios import PULSE
from crossval.errors import ParameterError
from crossval.families.closed_loop import sweep as closed_loop
from crossval.families.common.rows import sort_rows
from crossval.families.known.sweep import known_seeds
from crossval.families.scenarios.sweep import case_seeds
from crossval.foundations.params import PAPER
from crossval.studies.sweep import run_sweep
from crossval.studies.sweep.summary import format_summary, sweep_summary

CHECKS = ("closed_loop_completed", "closed_loop_tracking", "closed_loop_encoder",
          "closed_loop_encoder_rate", "closed_loop_gyro", "closed_loop_accel",
          "closed_loop_tracker", "closed_loop_path")


def test_draw_is_reproducible_from_its_seed():
    ccs = closed_loop.make_closed_loop_cases(20, seed=123)
    seeds = closed_loop.closed_loop_seeds(20, 123)
    assert [c.seed for c in ccs] == seeds and [c.index for c in ccs] == list(range(20))
    for k, s in enumerate(seeds):
        again = closed_loop.make_closed_loop_case(s, index=k)
        assert again == ccs[k]
        assert all(getattr(again, f.name) == getattr(ccs[k], f.name)
                   for f in dataclasses.fields(again))
        assert again.scenario().extra == ccs[k].scenario().extra
    assert closed_loop.make_closed_loop_cases(20, seed=123, first_index=5)[0] == \
        dataclasses.replace(ccs[0], index=5)
    assert len({c.parameters for c in ccs}) == 20  # different seeds, different cases
    assert closed_loop.make_closed_loop_cases(20, seed=124) != ccs
    # a stream of its own
    assert not set(seeds) & (set(case_seeds(20, 123)) | set(known_seeds(20, 123)))


def test_draw_stays_in_its_ranges():
    ccs = [closed_loop.make_closed_loop_case(s) for s in closed_loop.closed_loop_seeds(200, 9)]
    assert {c.closed_loop for c in ccs} == {"line", "turn", "stop", "disturbance"}
    pairs = set()
    for c in ccs:
        p, k = dict(c.parameters), c.closed_loop
        assert c.t_end == (8.0 if k == "stop" else 6.0) and c.params is PAPER
        assert 0.1 <= p["speed"] <= 0.3
        sc = c.scenario()
        assert (sc.name, sc.kind, sc.t_end, sc.extra["speed"]) == (k, k, c.t_end, p["speed"])
        if k == "stop":
            assert set(p) == {"speed", "goal_direction", "goal_distance"}
            assert 0.5 <= p["goal_distance"] <= 1.5 and -math.pi <= p["goal_direction"] <= math.pi
            assert math.isclose(math.hypot(*sc.extra["goal"]), p["goal_distance"])
            continue
        assert -math.pi <= p["heading"] <= math.pi
        if k == "line":
            assert set(p) == {"speed", "heading"} and sc.extra["heading"] == p["heading"]
        elif k == "turn":
            assert set(p) == {"speed", "heading", "turn"} and -1.2 <= p["turn"] <= 1.2
            assert sc.extra["final_heading"] == p["heading"] + p["turn"]
            h = sc.controller().heading  # the ramp: from the start heading at 0.5 rad/s
            assert h(1.4) == p["heading"] and h(20.0) == p["heading"] + p["turn"]
            assert math.isclose(h(1.5 + abs(p["turn"]) / 2) - p["heading"], p["turn"] / 4)
        else:
            assert 0.1 <= p["pulse"] <= 0.4 and 1 <= p["pulse_plus"] < p["pulse_minus"] <= 4
            pairs.add((p["pulse_plus"], p["pulse_minus"]))
            d = sc.disturbance(0.5 * (PULSE[0] + PULSE[1]))
            assert d[p["pulse_plus"] - 1] == p["pulse"] and d[p["pulse_minus"] - 1] == -p["pulse"]
            assert np.count_nonzero(d) == 2 and not sc.disturbance(PULSE[1]).any()
            assert sc.extra["pulse_start"] == PULSE[0]
    assert len(pairs) == 6
    forced = closed_loop.make_closed_loop_case(ccs[0].seed, closed_loop="stop", t_end=1.0)
    assert (forced.closed_loop, forced.t_end) == ("stop", 1.0)
    with pytest.raises(ParameterError, match="unknown kind 'spin'"):
        closed_loop.make_closed_loop_case(1, closed_loop="spin")


@pytest.fixture(scope="module")
def short_case():
    """A real 1-s disturbance case (its line off the x axis) on the Lagrangian, Pinocchio and
    MuJoCo."""
    cc = closed_loop.make_closed_loop_case(12345, closed_loop="disturbance", t_end=1.0)
    return cc, closed_loop.run_closed_loop_case(cc, ("mujoco",))


def test_a_short_case_gives_a_row_per_model_and_check(short_case):
    cc, rows = short_case
    assert abs(dict(cc.parameters)["heading"]) > 0.5
    expected = ([("lagrangian", q) for q in CHECKS] + [("pinocchio", q) for q in CHECKS[:2]]
                + [("mujoco", q) for q in CHECKS])
    assert [(r["engine"], r["closed_loop_check"]) for r in rows] == expected
    for r in rows:
        q = r["closed_loop_check"]
        assert r["kind"] == "closed_loop:disturbance" and r["closed_loop"] == "disturbance"
        assert r["closed_loop_label"] == f"cl-{cc.seed}" and r["seed"] == cc.seed
        assert r["closed_loop_speed"] == dict(cc.parameters)["speed"]
        assert r["bound_" + q] == tolerance(q, r["engine"], "disturbance").bound
        assert r["status"] == "pass", r
        assert r["horizon"] == pytest.approx(1.0) and math.isfinite(r[q])
    track = {r["engine"]: r["closed_loop_tracking"] for r in rows
             if r["closed_loop_check"] == "closed_loop_tracking"}
    assert track["mujoco"] == pytest.approx(track["pinocchio"], abs=1e-8)
    s = sweep_summary({"settings": {"n": 1, "closed_loop": 1}, "rows": rows})
    assert s["ok"] and "closed_loop:disturbance" in s["distributions"]["mujoco"]["closed_loop_path"]
    assert s["worst"][0]["command"].startswith(f"crossval sweep --closed-loop-case {cc.seed}")
    assert "sweep: 1 cases (1 closed-loop)" in format_summary(s)


def test_the_tracking_error_uses_the_scenarios_own_line():
    cc = closed_loop.make_closed_loop_case(12345, closed_loop="line", t_end=2.0)
    run, _ = cl_study.model_run(cc.scenario(), "pinocchio", *_pinocchio())
    h = dict(cc.parameters)["heading"]
    p = run.W_p[-1, :2]
    assert tracking_error(run)["cross_track_end"] == pytest.approx(
        abs(-math.sin(h) * p[0] + math.cos(h) * p[1]), abs=1e-15)
    assert abs(p[1]) > 3 * tracking_error(run)["cross_track_end"]  # not the x axis


def _pinocchio():
    from crossval.families.common.sweep_engines import get_cached_engine

    return get_cached_engine("pinocchio", PAPER), PAPER


def test_a_planted_failure_fails_its_row(short_case):
    cc, rows = short_case
    check = {"quantity": "closed_loop_gyro", "engine": "mujoco", "where": "planted",
             "value": 3.0 * tolerance("closed_loop_gyro", "mujoco", "disturbance").bound}
    row = closed_loop.check_row(cc, check)
    assert row["status"] == "fail" and row["failing"] == "closed_loop_gyro"
    assert row["worst_ratio"] == pytest.approx(3.0)
    assert "closed_loop_gyro mismatch (mujoco, planted)" in row["message"]
    s = sweep_summary({"settings": {"n": 1, "closed_loop": 1}, "rows": sort_rows([*rows, row])})
    assert not s["ok"] and s["worst"][0]["closed_loop_check"] == "closed_loop_gyro"
    assert ("(closed_loop:disturbance) mujoco fail 3x the closed_loop_gyro bound closed_loop_gyro"
            in format_summary(s))


def test_a_planted_bug_fails_the_engine():
    # MuJoCo's model with 1.05 m bobs against the true robot's controller and reference
    cc = closed_loop.make_closed_loop_case(12345, closed_loop="disturbance", t_end=0.5)
    rows = closed_loop.run_closed_loop_case(cc, ("mujoco",), mutation="bob_mass:mujoco")
    failing = {r["closed_loop_check"] for r in rows if r["status"] == "fail"}
    assert {r["engine"] for r in rows if r["status"] == "fail"} == {"mujoco"}
    assert {"closed_loop_accel", "closed_loop_encoder_rate"} <= failing


def test_a_gimbal_lock_skips_the_lagrangian_and_other_stops_fail():
    cc = closed_loop.make_closed_loop_case(3, closed_loop="stop", t_end=0.2)
    sc = cc.scenario()
    done = {"lagrangian": cl_study.model_run(sc, "lagrangian", "lagrangian", PAPER),
            "pinocchio": cl_study.model_run(sc, "pinocchio", *_pinocchio())}
    stop = "lagrangian plant: gimbal lock at t = 0.2 s"
    done["lagrangian"][0].meta["stopped"] = stop  # as the plant records one
    out = cl_study.assemble(sc, done)
    runs = {n: r for n, (r, _) in done.items()}
    rows = closed_loop.assembled_rows(cc, out, runs)
    assert {r["status"] for r in rows["lagrangian"]} == {"skipped"}
    assert all(stop in r["message"] and "known limitation" in r["message"]
               for r in rows["lagrangian"])
    done["lagrangian"][0].meta["stopped"] = "SingularConfiguration: KKT matrix singular"
    rows = closed_loop.assembled_rows(cc, cl_study.assemble(sc, done), runs)
    completed = next(r for r in rows["lagrangian"]
                     if r["closed_loop_check"] == "closed_loop_completed")
    assert completed["status"] == "fail" and "KKT matrix singular" in completed["message"]


def test_cli_refuses_a_negative_count(tmp_path, capsys):
    assert cli.main(["sweep", "--closed-loop", "-1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--closed-loop: -1 must be an integer >= 0" in err
    with pytest.raises(ParameterError, match="must be an integer >= 1"):
        run_sweep(counts={"closed_loop": 0})
