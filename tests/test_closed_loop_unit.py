"""Unit tests of the closed loop's checking code (crossval.closedloop.compare and the checks of
crossval.closedloop.study.assemble) on hand-made runs: no engine, seconds (mutation testing runs
them against every mutant of compare.py)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from crossval.checks.tolerances import bound
from crossval.closedloop.compare import (
    LINE_SETTLE_S,
    path_difference,
    sensor_differences,
    tracking_error,
)
from crossval.closedloop.loop import ClosedLoopRun
from crossval.closedloop.scenarios import GOAL, PULSE, SPEED
from crossval.closedloop.study import assemble
from crossval.errors import CrossvalError


def _run(scenario="line", n=601, model="pinocchio", **meta) -> ClosedLoopRun:
    t = np.arange(n) * 0.01
    W_p = np.zeros((n, 3))
    W_p[:, 0] = SPEED * t
    W_p[:, 2] = 1.0
    W_v = np.zeros((n, 3))
    W_v[:, 0] = SPEED
    obs = np.zeros((n, 17))
    obs[0] = np.nan
    obs[1:, 14:17] = W_p[1:]
    return ClosedLoopRun(model, scenario, t, W_p, W_v, np.tile(np.eye(3), (n, 1, 1)),
                         np.zeros((n, 3)), np.zeros((n, 4)), np.zeros((n, 4)), obs,
                         np.zeros((n, 4)), {}, {"stopped": None, **meta})


CHANNEL_COLUMNS = {"encoder": 0, "encoder_rate": 4, "gyro": 8, "accel": 11, "tracker": 14}


@pytest.mark.parametrize("channel, col", CHANNEL_COLUMNS.items())
def test_each_channel_reads_its_own_columns(channel, col):
    ref, other = _run(), _run()
    other.obs[5, col + 1] += 2.5e-3  # the channel's second component, one tick
    d = sensor_differences(other, ref)
    assert d[channel] == pytest.approx(2.5e-3, abs=1e-15)
    assert all(v == 0.0 for k, v in d.items() if k != channel)


def test_encoders_compare_modulo_two_pi_and_other_channels_do_not():
    ref, other = _run(), _run()
    other.obs[3, 0] += 2 * math.pi - 1e-3
    other.obs[3, 4] += 2 * math.pi
    d = sensor_differences(other, ref)
    assert d["encoder"] == pytest.approx(1e-3, abs=1e-12)
    assert d["encoder_rate"] == pytest.approx(2 * math.pi, abs=1e-12)


def test_tick_zero_has_no_reading_and_is_not_compared():
    ref, other = _run(), _run()
    other.obs[0] = 7.0
    assert max(sensor_differences(other, ref).values()) == 0.0


def test_path_is_the_horizontal_distance_at_the_same_tick():
    ref, other = _run(), _run()
    other.W_p[10, :2] += (3e-3, 4e-3)
    other.W_p[20, 2] += 1.0  # height is not the path
    assert path_difference(other, ref) == pytest.approx(5e-3, abs=1e-15)


def test_runs_compare_on_their_common_ticks_and_refuse_other_grids():
    ref, short = _run(), _run(n=101)
    short.W_p[100, 1] = 0.1
    ref.W_p[300, 1] = 9.0  # beyond the short run: not compared
    assert path_difference(short, ref) == pytest.approx(0.1)
    moved = _run()
    moved.t = moved.t + 0.005
    with pytest.raises(CrossvalError, match="ticks differ"):
        path_difference(moved, ref)
    with pytest.raises(CrossvalError, match="fewer than 2 ticks"):
        sensor_differences(_run(n=1), ref)


def test_line_tracking_measures_after_settling():
    run = _run()
    run.W_p[int(LINE_SETTLE_S * 100) - 1, 1] = 0.5  # before settling: not counted
    run.W_p[400, 1] = -0.03
    run.W_p[-1, 1] = 0.01
    run.W_v[-1, :2] = (SPEED + 0.02, 0.0)
    e = tracking_error(run)
    assert e["cross_track_max"] == pytest.approx(0.03)
    assert e["cross_track_end"] == pytest.approx(0.01)
    assert e["speed_error_end"] == pytest.approx(0.02)


def test_disturbance_tracking_starts_at_the_pulse():
    run = _run("disturbance")
    run.W_p[int(PULSE[0] * 100), 1] = 0.04
    run.W_p[int(PULSE[0] * 100) - 1, 1] = 0.9
    e = tracking_error(run)
    assert e["cross_track_max"] == pytest.approx(0.04)


def test_turn_and_stop_tracking():
    turn = _run("turn")
    turn.W_v[-1, :2] = (SPEED * math.cos(0.9), SPEED * math.sin(0.9))
    e = tracking_error(turn)
    assert e["heading_error_end"] == pytest.approx(0.1, abs=1e-12)
    assert e["speed_error_end"] == pytest.approx(0.0, abs=1e-15)
    stop = _run("stop")
    stop.W_p[-1, :2] = (GOAL[0] + 0.03, GOAL[1] - 0.04)
    stop.W_v[-1, :2] = (0.0, 0.01)
    e = tracking_error(stop)
    assert e["goal_distance_end"] == pytest.approx(0.05)
    assert e["speed_end"] == pytest.approx(0.01)


def test_a_scenarios_own_parameters_are_used():
    run = _run("line", scenario_kind="line", scenario_extra={"speed": 0.1, "heading": math.pi / 2})
    run.W_p[:, :2] = 0.0
    run.W_p[400:, 0] = 0.02  # 0.02 off a line along y
    run.W_v[-1, :2] = (0.0, 0.1)
    e = tracking_error(run)
    assert e["cross_track_max"] == pytest.approx(0.02) and e["speed_error_end"] == pytest.approx(0.0)


def _checks(out):
    return {(r["engine"], r["quantity"]): r for r in out["results"]}


def test_assemble_checks_every_channel_against_its_row_and_fails_a_stopped_run():
    ref = _run()
    good = copy.deepcopy(ref)
    good.model = "mujoco"
    good.obs[1:, 11] += 0.5 * bound("closed_loop_accel", "mujoco")
    bad = copy.deepcopy(ref)
    bad.model = "pybullet"
    bad.W_p[:, 1] += 3 * bound("closed_loop_path", "pybullet")
    bad.meta["stopped"] = "planted stop at t = 1 s"
    out = assemble("line", {"pinocchio": (ref, 1.0), "mujoco": (good, 1.0),
                            "pybullet": (bad, 1.0), "drake": (None, "no closed_loop_plant")})
    c = _checks(out)
    assert c[("mujoco", "closed_loop_accel")]["passed"]
    assert c[("mujoco", "closed_loop_accel")]["value"] == pytest.approx(
        0.5 * bound("closed_loop_accel", "mujoco"))
    assert not c[("pybullet", "closed_loop_path")]["passed"]
    assert not c[("pybullet", "closed_loop_completed")]["passed"]
    assert c[("mujoco", "closed_loop_completed")]["passed"]
    assert ("pinocchio", "closed_loop_path") not in c  # the reference is not compared with itself
    assert out["not_run"] == {"drake": "no closed_loop_plant"}
    assert out["models"]["pinocchio"]["sensor_diff"] is None
    assert out["models"]["mujoco"]["path_diff"] == 0.0
    assert len([k for k in c if k[0] == "mujoco"]) == 2 + 5 + 1  # completed, tracking, 5 channels, path


def test_assemble_without_the_reference_checks_tracking_only():
    run = _run(model="mujoco")
    out = assemble("line", {"mujoco": (run, 1.0)})
    assert sorted(r["quantity"] for r in out["results"]) == ["closed_loop_completed",
                                                            "closed_loop_tracking"]


def test_without_pinocchio_the_lagrangian_is_the_reference():
    lag, other = _run(model="lagrangian"), _run(model="mujoco")
    other.W_p[50, 1] += 1e-9
    out = assemble("line", {"lagrangian": (lag, 1.0), "mujoco": (other, 1.0)})
    assert out["reference"] == "lagrangian"
    assert out["models"]["mujoco"]["path_diff"] == pytest.approx(1e-9, rel=1e-6)
    assert out["models"]["lagrangian"]["path_diff"] is None
    where = {r["where"] for r in out["results"] if r["quantity"] == "closed_loop_path"}
    assert where == {"line: path against lagrangian"}
