"""The closed-loop study's bookkeeping (crossval.closedloop.study) and the comparisons' edges
(crossval.closedloop.compare) on hand-made runs and a stand-in model: no engine, seconds.

Expectations are written here: the tick grid's tolerance (1e-9 s, absolute), the series every
SERIES_STRIDE-th tick of the documented columns, the output's keys as the study's module
docstring lists them, the scenarios' documented parameters where a run carries none."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from crossval.checks.tolerances import bound
from crossval.closedloop.compare import path_difference, sensor_differences, tracking_error
from crossval.closedloop.loop import ClosedLoopRun
from crossval.closedloop.scenarios import SCENARIOS
from crossval.closedloop.study import (
    SERIES_STRIDE,
    assemble,
    closed_loop_job,
    closed_not_run,
    model_run,
)
from crossval.engines.base import PlantBase
from crossval.errors import CrossvalError
from crossval.foundations.conventions import FloatingState
from crossval.foundations.params import PAPER


def _run(n=13, model="pinocchio", scenario="line", dt=0.01, **meta) -> ClosedLoopRun:
    """A run whose every column holds a value of its own (tick k, column j: k + j / 100)."""
    t = np.arange(n) * dt
    k = np.arange(n)[:, None]
    W_p = k * 0.01 + np.array([0.001, 0.002, 1.0])
    W_v = k * 0.001 + np.array([0.3, 0.4, 0.0])
    obs = k + np.arange(17)[None, :] / 100.0
    obs[0] = np.nan
    tau = (k + 1.0) * np.array([0.1, -0.7, 0.2, 0.05])
    return ClosedLoopRun(model, scenario, t, W_p, W_v, np.tile(np.eye(3), (n, 1, 1)),
                         np.zeros((n, 3)), np.zeros((n, 4)), np.zeros((n, 4)), obs, tau,
                         {"integrator": "planted"}, {"stopped": None, **meta})


# -- compare: the common tick grid --------------------------------------------------------------
@pytest.mark.parametrize("shift", [5e-9, 1e-6])
def test_ticks_off_by_more_than_1e_9_s_are_refused_at_any_time(shift):
    """The grids agree to 1e-9 s absolute (no relative slack: a late tick at 0.12 s is not
    allowed 1e-5 of 0.12 s); 5e-9 and 1e-6 s off are refused, 5e-10 s off is accepted."""
    ref, run = _run(), _run()
    run.t[-1] += shift
    with pytest.raises(CrossvalError, match="ticks differ"):
        path_difference(run, ref)
    run.t[-1] = ref.t[-1] + 5e-10
    assert path_difference(run, ref) == 0.0


def test_two_common_ticks_are_enough():
    ref, run = _run(n=2), _run(n=2)
    run.obs[1, 9] += 0.25  # gyro y at tick 1, the only compared tick
    run.W_p[1, 0] += 3e-3
    assert sensor_differences(run, ref)["gyro"] == pytest.approx(0.25, abs=1e-15)
    assert path_difference(run, ref) == pytest.approx(3e-3, abs=1e-15)


# -- compare: the scenario's documented parameters where a run records none ---------------------
def _straight(kind, extra=None, n=601) -> ClosedLoopRun:
    run = _run(n=n, scenario="custom", scenario_kind=kind,
               **({} if extra is None else {"scenario_extra": extra}))
    run.W_p[:] = 0.0
    run.W_v[:] = 0.0
    return run


def test_line_kind_without_extra_measures_the_x_axis_at_0_25():
    """No ``scenario_extra``: the line is the x axis (heading 0), the speed 0.25 R/s."""
    run = _straight("line")
    run.W_p[:, 0] = np.linspace(0.0, 1.5, len(run.t))
    run.W_p[400, 1] = -0.03
    run.W_v[-1, :2] = (0.2, 0.0)
    e = tracking_error(run)
    assert e["cross_track_max"] == pytest.approx(0.03, abs=1e-15)
    assert e["speed_error_end"] == pytest.approx(0.05, abs=1e-15)


def test_a_line_at_45_degrees_measures_the_perpendicular_distance():
    run = _straight("line", {"speed": 0.25, "heading": math.pi / 4})
    s = np.linspace(0.0, 1.0, len(run.t))
    run.W_p[:, 0] = run.W_p[:, 1] = s  # on the line y = x
    run.W_p[500, :2] += (-0.01, 0.01)  # sqrt(2) 1e-2 off it, to its left
    e = tracking_error(run)
    assert e["cross_track_max"] == pytest.approx(math.sqrt(2) * 0.01, abs=1e-15)
    assert e["cross_track_end"] == pytest.approx(0.0, abs=1e-15)


def test_disturbance_kind_without_extra_measures_from_2_s():
    """The documented pulse starts at 2 s: a peak at 2.1 s (inside the pulse) counts."""
    run = _straight("disturbance", {})
    run.W_p[210, 1] = 0.05
    run.W_p[199, 1] = 0.9  # before the pulse
    run.W_p[300:, 1] = 0.01
    assert tracking_error(run)["cross_track_max"] == pytest.approx(0.05, abs=1e-15)


def test_a_scenarios_own_pulse_start_and_goal_are_used():
    run = _straight("disturbance", {"pulse_start": 3.0})
    run.W_p[250, 1] = 0.5  # after the default 2 s, before this scenario's 3 s
    run.W_p[300:, 1] = 0.01
    assert tracking_error(run)["cross_track_max"] == pytest.approx(0.01, abs=1e-15)
    stop = _straight("stop", {"goal": (0.5, -0.5)})
    stop.W_p[-1, :2] = (0.5 + 0.03, -0.5 + 0.04)
    assert tracking_error(stop)["goal_distance_end"] == pytest.approx(0.05, abs=1e-15)


def test_a_tick_within_1e_9_s_of_the_settling_time_is_measured():
    run = _straight("disturbance", {"pulse_start": 2.0})
    run.t[150] = 2.0 - 1e-9  # the window's edge: included
    run.W_p[150, 1] = 0.07
    run.W_p[300:, 1] = 0.01
    assert tracking_error(run)["cross_track_max"] == pytest.approx(0.07, abs=1e-15)


def test_stop_kind_without_extra_measures_against_1_0_4():
    run = _straight("stop", {})
    run.W_p[-1, :2] = (1.0 + 0.03, 0.4 + 0.04)
    run.W_v[-1, :2] = (0.0, 0.02)
    e = tracking_error(run)
    assert e["goal_distance_end"] == pytest.approx(0.05, abs=1e-15)
    assert e["speed_end"] == pytest.approx(0.02, abs=1e-15)


def test_turn_kind_without_speed_measures_against_0_25():
    run = _straight("turn", {"final_heading": 1.0})
    run.W_v[-1, :2] = (0.3 * math.cos(1.0), 0.3 * math.sin(1.0))
    e = tracking_error(run)
    assert e["speed_error_end"] == pytest.approx(0.05, abs=1e-12)
    assert e["heading_error_end"] == pytest.approx(0.0, abs=1e-12)


# -- study: the series and the output -----------------------------------------------------------
def test_series_holds_every_fifth_tick_of_each_documented_column():
    n = 13
    ref = _run(n=n)
    out = assemble("line", {"pinocchio": (ref, 1.5)})
    s = out["models"]["pinocchio"]["series"]
    idx = [0, 5, 10]
    assert SERIES_STRIDE == 5
    assert set(s) == {"t", "x", "y", "speed", "tau_max", "gyro", "accel", "encoder"}
    assert s["t"] == pytest.approx([0.0, 0.05, 0.10], abs=1e-15)
    assert s["x"] == pytest.approx([0.001 + 0.01 * k for k in idx], abs=1e-15)
    assert s["y"] == pytest.approx([0.002 + 0.01 * k for k in idx], abs=1e-15)
    assert s["speed"] == pytest.approx([math.hypot(0.3 + 1e-3 * k, 0.4 + 1e-3 * k)
                                        for k in idx], abs=1e-15)
    assert s["tau_max"] == pytest.approx([0.7 * (k + 1) for k in idx], abs=1e-14)
    # the observation's columns: encoder 0-3, rates 4-7, gyro 8-10, accel 11-13, tracker 14-16
    for name, first, width in (("encoder", 0, 4), ("gyro", 8, 3), ("accel", 11, 3)):
        assert len(s[name]) == width
        for i in range(width):
            assert np.isnan(s[name][i][0])
            assert s[name][i][1:] == pytest.approx([k + (first + i) / 100 for k in idx[1:]],
                                                   abs=1e-12), (name, i)


def _by(out):
    return {(r["engine"], r["quantity"]): r for r in out["results"]}


def test_assemble_output_has_the_documented_keys_and_checks():
    ref = _run()
    other = _run(model="mujoco")
    other.obs[3, 12] += 0.25 * bound("closed_loop_accel", "mujoco")
    other.W_p[4, 1] += 3 * bound("closed_loop_path", "mujoco")
    stopped = _run(model="pybullet")
    stopped.meta["stopped"] = "planted stop"
    out = assemble("line", {"pinocchio": (ref, 1.5), "mujoco": (other, 2.5),
                            "pybullet": (stopped, 0.5)})
    sc = SCENARIOS["line"]
    assert {k: out[k] for k in ("scenario", "description", "t_end", "reference",
                                "control_rate_hz", "kind", "not_run")} == {
        "scenario": "line", "description": sc.description, "t_end": 6.0,
        "reference": "pinocchio", "control_rate_hz": 100.0, "kind": "line", "not_run": {}}
    m = out["models"]["mujoco"]
    assert set(m) == {"stopped", "wall_time_s", "settings", "tracking", "sensor_diff",
                      "path_diff", "series"}
    assert m["settings"] == {"integrator": "planted"} and m["wall_time_s"] == 2.5
    c = _by(out)
    assert all(r["area"] == "closed_loop" for r in out["results"])
    done = c[("pybullet", "closed_loop_completed")]
    assert done["value"] == 1.0 and done["details"] == {"stopped": "planted stop"}
    assert done["where"] == f"line: {sc.description}"
    assert c[("mujoco", "closed_loop_completed")]["details"] == {"stopped": None}
    track = c[("mujoco", "closed_loop_tracking")]
    assert track["where"] == "line: cross_track_max"
    d = track["details"]  # the run is shorter than the 3 s of settling: no maximum
    assert set(d) == {"cross_track_max", "cross_track_end", "speed_error_end"}
    assert d["cross_track_end"] == pytest.approx(0.002 + 0.12, abs=1e-15)
    assert d["speed_error_end"] == pytest.approx(math.hypot(0.312, 0.412) - 0.25, abs=1e-15)
    assert track["bound"] == bound("closed_loop_tracking", "mujoco", "line")
    accel = c[("mujoco", "closed_loop_accel")]
    assert accel["where"] == "line: accel against pinocchio"
    assert accel["value"] == pytest.approx(0.25 * bound("closed_loop_accel", "mujoco"))
    path = c[("mujoco", "closed_loop_path")]
    assert path["where"] == "line: path against pinocchio" and not path["passed"]


class _Plant(PlantBase):
    """Moves the centre at 0.1 R/s along x, the orientation fixed; records what it is given."""

    name = "standin"

    def __init__(self, log):
        self.t, self.log = 0.0, log

    def advance(self, tau, duration):
        self.log.append(np.array(tau, dtype=float))
        self.t += duration

    def state(self):
        return FloatingState(self.t, [0.1 * self.t, 0.0, 1.0], np.eye(3), [0.1, 0.0, 0.0],
                             np.zeros(3), np.zeros(4), np.zeros(4))


class _Model:
    class capabilities:  # noqa: N801 - an adapter's attribute
        closed_loop = True

    name = "standin"

    def __init__(self):
        self.log = []

    def closed_loop_plant(self, q0, qd0, **options):
        return _Plant(self.log)


class _Constant:
    rate_hz = 100.0

    def __init__(self, tau):
        self.tau = np.asarray(tau, dtype=float)

    def reset(self, params, W_R_B0):
        pass

    def __call__(self, obs):
        return self.tau


def test_model_run_uses_the_factorys_controller_and_times_the_run():
    model = _Model()
    tau = [0.1, -0.2, 0.3, -0.4]
    start = time.perf_counter()
    run, wall = model_run("line", "standin", model, PAPER,
                          controller_factory=lambda sc: _Constant(tau))
    elapsed = time.perf_counter() - start
    assert 0.0 < wall <= elapsed
    assert len(run.t) == 601 and np.array_equal(run.tau[1:], np.tile(tau, (600, 1)))


def test_closed_loop_job_hands_the_factory_on():
    out = closed_loop_job("line", {"standin": _Model()}, PAPER,
                          controller_factory=lambda sc: _Constant([0.0, 0.0, 0.0, 0.5]))
    assert out["models"]["standin"]["series"]["tau_max"][1:] == pytest.approx(
        [0.5] * (len(out["models"]["standin"]["series"]["tau_max"]) - 1))


def test_a_model_without_the_closed_loop_capability_is_not_run():
    class NoCaps:
        name = "nocaps"

    class NoFlag:
        name = "noflag"

        class capabilities:  # noqa: N801
            pass

    for model in (NoCaps(), NoFlag()):
        run, why = model_run("line", model.name, model, PAPER)
        assert run is None
        assert why == "no closed_loop_plant (capabilities.closed_loop is False)"


def test_closed_not_run_names_the_left_out_scenarios_and_why():
    quick = closed_not_run(["line"], quick=True)
    assert set(quick) == {"turn", "stop", "disturbance"}
    assert all(w.startswith("not run with --quick") and "--closed-loop NAME" in w
               for w in quick.values())
    named = closed_not_run({"turn", "stop"})
    assert named == {"line": "not run: --closed-loop named others",
                     "disturbance": "not run: --closed-loop named others"}
    assert closed_not_run(list(SCENARIOS), quick=True) == {}


def test_a_models_name_is_loaded_for_the_runs_parameters(monkeypatch):
    import crossval.closedloop.study as study
    from crossval.foundations.params import PROTOTYPE

    asked = []

    def load(model, params=PAPER):
        asked.append((model, params))
        return _Model()

    monkeypatch.setattr(study, "as_model", load)
    run, _ = model_run("line", "standin", "standin", PROTOTYPE,
                       controller_factory=lambda sc: _Constant(np.zeros(4)))
    assert asked[0] == ("standin", PROTOTYPE) and run is not None
