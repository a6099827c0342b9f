"""Unit tests of the closed loop family (crossval/families/closed_loop): the finding's figures
and text, the report's rows and captions, the figures' differences, the oracle's log reader,
tick and horizon checks, graded checks and diagnoses, the sweep's draws, cases and rows, and
the run part's jobs.

Every object is built inside its test from hand-made numbers (no engine runs): the expected
values are hand computations from those numbers and the documented formats.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from crossval.checks.results import make_result
from crossval.closedloop.loop import ClosedLoopRun
from crossval.errors import DataFileError, ParameterError
from crossval.families.closed_loop import figures, findings, oracle, report, run, sweep
from crossval.grading.bounds import tolerance

EXACT = 1e-7  #: the exact tier's bound (crossval/grading/tiers.py's table)
LOG_COLUMNS = ("t,x,y,z,encoder1,encoder2,encoder3,encoder4,encoder_rate1,encoder_rate2,"
               "encoder_rate3,encoder_rate4,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z")


# -- the oracle ------------------------------------------------------------------------------------
def _run(n: int = 5, model: str = "mujoco", scenario: str = "line", seed: int = 0) -> ClosedLoopRun:
    """A hand-made run on the 100-Hz grid: obs columns encoder(4), encoder_rate(4), gyro(3),
    accel(3), tracker(3); value of column j at tick k: 0.1 * j + 0.01 * k (+ a seeded wobble)."""
    t = np.arange(n + 1) / 100.0
    obs = np.array([[0.1 * j + 0.01 * k for j in range(17)] for k in range(n + 1)])
    obs += 1e-3 * np.random.default_rng(seed).standard_normal(obs.shape)
    obs[0] = np.nan
    z = np.zeros((n + 1, 3))
    return ClosedLoopRun(model, scenario, t, z, z, np.zeros((n + 1, 3, 3)), z,
                         np.zeros((n + 1, 4)), np.zeros((n + 1, 4)), obs, np.zeros((n + 1, 4)))


def _log_obs(r: ClosedLoopRun) -> np.ndarray:
    """The run's observations at ticks 1..n in the log's column order (tracker first)."""
    return np.concatenate([r.obs[1:, 14:17], r.obs[1:, :14]], axis=1)


def test_the_log_is_written_and_read_back_exactly_in_the_documented_layout(tmp_path):
    r = _run(4)
    path = oracle.write_closed_loop_log(r, tmp_path / "a.csv")
    lines = path.read_text(encoding="utf-8").split("\n")
    assert lines[0] == ("# crossval closed-loop log v1; scenario=line; units: rad, rad/s, R, s; "
                        "model mujoco")
    assert lines[1] == LOG_COLUMNS
    assert len(lines) == 2 + 4 + 1 and lines[-1] == ""
    first = lines[2].split(",")
    assert first[0] == "0.01" and float(first[1]) == r.obs[1, 14]  # x: the tracker's first
    assert float(first[4]) == r.obs[1, 0]  # encoder1
    got = oracle.read_closed_loop_log(path)
    assert got["scenario"] == "line" and got["header_row"] == 2 and got["rows"] == [3, 4, 5, 6]
    assert np.array_equal(got["t"], [0.01, 0.02, 0.03, 0.04])
    assert np.array_equal(got["obs"], _log_obs(r))


def test_the_reader_takes_the_columns_in_any_order_and_ignores_others(tmp_path):
    cols = LOG_COLUMNS.split(",")
    order = cols[::-1] + ["extra"]
    rows = [[(k + 1) / 100 if c == "t" else 10 * k + i for i, c in enumerate(cols)] for k in range(2)]
    text = "\n".join([",".join(order)] + [",".join(repr(float(row[cols.index(c)])) if c != "extra"
                                                    else "7" for c in order) for row in rows])
    p = tmp_path / "b.csv"
    p.write_text("# no scenario named here\n\n" + text + "\n# scenario=turn after the header\n")
    got = oracle.read_closed_loop_log(p, "line")
    assert got["scenario"] is None and got["header_row"] == 3 and got["rows"] == [4, 5]
    assert np.array_equal(got["t"], [0.01, 0.02])
    assert np.array_equal(got["obs"], [[10 * k + i for i in range(1, 18)] for k in range(2)])


def test_the_writer_refuses_ticks_off_the_100_hz_grid(tmp_path):
    r = _run(3)
    r.t[2] += 2e-9
    with pytest.raises(ParameterError, match=r"^write_closed_loop_log: run mujoco/line: its ticks "
                       r"are not the 100-Hz grid t_k = k/100 s$"):
        oracle.write_closed_loop_log(r, tmp_path / "c.csv")
    two = oracle.write_closed_loop_log(_run(1), tmp_path / "two.csv")
    assert len(two.read_text().splitlines()) == 3  # the comment, the header, tick 1
    edge = _run(2)
    edge.t[0] = 1e-9  # exactly the tolerance off t_0 = 0: still the grid
    oracle.write_closed_loop_log(edge, tmp_path / "edge.csv")
    ok = _run(3)
    ok.t[2] += 0.5e-9  # within 1e-9 s
    oracle.write_closed_loop_log(ok, tmp_path / "d.csv")
    with pytest.raises(ParameterError):
        oracle.write_closed_loop_log(_run(0), tmp_path / "e.csv")
    assert not (tmp_path / "e.csv").exists()


def _write(tmp_path, header: str, *rows: str, comment: str = "# scenario=line") -> str:
    p = tmp_path / "h.csv"
    p.write_text("\n".join([comment, header, *rows]) + "\n")
    return str(p)


def test_a_header_naming_a_column_twice_or_missing_one_is_a_one_line_error(tmp_path):
    cols = LOG_COLUMNS.split(",")
    p = _write(tmp_path, ",".join(cols + ["gyro_y"]))
    with pytest.raises(DataFileError, match=r"^.*h\.csv: row 2, column gyro_y: column named twice$"):
        oracle.read_closed_loop_log(p)
    p = _write(tmp_path, ",".join(c for c in cols if c != "accel_y"))
    with pytest.raises(DataFileError) as exc:
        oracle.read_closed_loop_log(p)
    assert str(exc.value) == (f"{p}: row 2, column accel_y: missing column (required: "
                              f"{LOG_COLUMNS})")
    p = _write(tmp_path, ",".join(["accely", "w"] + [c for c in cols if c != "accel_y"]))
    with pytest.raises(DataFileError) as exc:
        oracle.read_closed_loop_log(p)
    assert str(exc.value) == (f"{p}: row 2, column accel_y: missing column (required: "
                              f"{LOG_COLUMNS}; the header has unknown columns accely, w)")


def test_a_log_of_another_scenario_or_without_a_header_is_refused(tmp_path):
    row = ",".join(["0.01"] + ["0"] * 17)
    p = _write(tmp_path, LOG_COLUMNS, row, comment="# crossval closed-loop log v1; scenario = turn")
    assert oracle.read_closed_loop_log(p)["scenario"] == "turn"
    with pytest.raises(DataFileError, match="scenario=turn, checked as line"):
        oracle.read_closed_loop_log(p, "line")
    assert oracle.read_closed_loop_log(p, "turn")["t"].tolist() == [0.01]
    q = tmp_path / "empty.csv"
    q.write_text("# only\n# comments\n")
    with pytest.raises(DataFileError, match=r"row 2: no column header row \(expected t,x,y"):
        oracle.read_closed_loop_log(q)
    assert oracle.ClosedLoopOracle().file_scenario("closed-loop", p) == "turn"


def test_the_ticks_must_be_the_control_ticks_in_order_within_the_end():
    with pytest.raises(DataFileError) as exc:
        oracle._check_ticks("f.csv", np.array([0.01]), [3], 2, 6.0)
    assert str(exc.value) == ("f.csv: row 3, column t: 1 data rows: the check needs at least 2 "
                              "control ticks (t = 0.01, 0.02, ... s)")
    with pytest.raises(DataFileError, match=r"^f\.csv: row 2, column t: 0 data rows"):
        oracle._check_ticks("f.csv", np.array([]), [], 2, 6.0)
    with pytest.raises(DataFileError) as exc:
        oracle._check_ticks("f.csv", np.array([0.01, 0.02, 0.04]), [3, 4, 5], 2, 6.0)
    assert str(exc.value) == ("f.csv: row 5, column t: t = 0.04 s is not the control tick t_3 = "
                              "0.03 s: the rows must be the 100-Hz ticks t_k = k/100 s, k = 1, "
                              "2, ... in order")
    oracle._check_ticks("f.csv", np.array([0.01, 0.02 + 0.9e-9, 0.03]), [3, 4, 5], 2, 0.03)
    with pytest.raises(DataFileError, match=r"row 4, column t: t = 0.02000001 s is not"):
        oracle._check_ticks("f.csv", np.array([0.01, 0.02000001]), [3, 4], 2, 6.0)
    with pytest.raises(DataFileError) as exc:
        oracle._check_ticks("f.csv", np.array([0.01, 0.02, 0.03]), [3, 4, 5], 2, 0.02)
    assert str(exc.value) == "f.csv: row 5, column t: t = 0.03 s is beyond the scenario's end (0.02 s)"


def test_the_horizon_is_a_whole_number_of_control_periods_up_to_the_end():
    sc = SimpleNamespace(name="line", t_end=6.0)
    assert oracle._horizon(sc, None) == 6.0 and isinstance(oracle._horizon(sc, None), float)
    assert oracle._horizon(sc, 0.5) == 0.5
    assert oracle._horizon(sc, 6.0) == 6.0
    assert oracle._horizon(sc, 0.01) == 0.01
    assert oracle._horizon(sc, 0.3 + 1e-10) == 0.3  # rounded to its tick
    for bad in (0.0, -0.01, 0.505, 6.01):
        with pytest.raises(ParameterError) as exc:
            oracle._horizon(sc, bad)
        assert str(exc.value) == (f"t_end: {bad!r} s must be a whole number of control periods "
                                  f"(0.01 s) in (0, 6] (the line scenario's end)")


def _ref_and_obs(n: int = 6):
    """A reference run three ticks longer than the log, and the log's observations equal to
    the reference's first n ticks."""
    r = _run(n + 3, model="pinocchio")
    return r, _log_obs(r)[:n], np.arange(1, n + 1) / 100.0


def test_a_log_equal_to_the_reference_passes_every_check_with_zero_error():
    ref, obs, t = _ref_and_obs()
    checks = oracle.closed_loop_checks(t, obs, ref, "exact", " (f.csv)")
    assert [c.name for c in checks] == ["closed_loop:path", "closed_loop:encoder",
                                        "closed_loop:encoder_rate", "closed_loop:gyro",
                                        "closed_loop:accel", "closed_loop:tracker"]
    for c in checks:
        assert c.status == "pass" and c.value == 0.0 and c.tolerance == EXACT
        assert c.tolerance_name == "oracle_tier_exact"
        assert c.note == "" and c.details["first_divergence_s"] is None
        assert c.details["horizon_s"] == 0.06 and c.details["n_samples"] == 6
        assert c.where.endswith(" (f.csv)")
        assert c.diagnosis == ""
    assert checks[0].quantity == "horizontal distance to the reference's tracker (R)"
    assert checks[3].quantity == "gyro (rad/s)"
    assert set(checks[1].details["per_column_max_error"]) == {f"encoder{i}" for i in range(1, 5)}


def test_an_offset_in_x_fails_the_path_and_tracker_and_is_diagnosed():
    ref, obs, t = _ref_and_obs()
    obs = obs.copy()
    obs[3:, 0] += 2e-3  # ticks 4..6
    obs[5, 1] += 1e-3  # y at tick 6: path sqrt(2e-3^2 + 1e-3^2) there
    checks = {c.name: c for c in oracle.closed_loop_checks(t, obs, ref, "exact", " (f.csv)")}
    path = checks["closed_loop:path"]
    assert path.status == "fail" and abs(path.value - math.hypot(2e-3, 1e-3)) < 1e-15
    assert path.where == "t = 0.06 s, column x (f.csv)"
    assert path.note == "first divergence at t = 0.04 s"
    assert path.details["first_divergence_s"] == 0.04
    cols = path.details["per_column_max_error"]
    assert abs(cols["x"] - 2e-3) < 1e-15 and abs(cols["y"] - 1e-3) < 1e-15
    assert path.diagnosis == ""  # neither a swap, a sign nor a constant offset explains it
    tracker = checks["closed_loop:tracker"]
    assert tracker.status == "fail" and abs(tracker.value - 2e-3) < 1e-15
    for name in ("encoder", "encoder_rate", "gyro", "accel"):
        assert checks[f"closed_loop:{name}"].status == "pass"


def test_a_constant_offset_a_swap_and_a_sign_are_each_named():
    ref, obs, t = _ref_and_obs()
    off = obs.copy()
    off[:, 16] += 0.25  # accel_z (log column 17)
    (accel,) = [c for c in oracle.closed_loop_checks(t, off, ref, "exact")
                if c.name == "closed_loop:accel"]
    assert accel.status == "fail" and accel.where == "t = 0.01 s, column accel_z"
    assert accel.diagnosis == "a constant offset of 0.25 in column accel_z"
    sw = obs.copy()
    sw[:, [11, 12]] = sw[:, [12, 11]]  # gyro_x and gyro_y
    (gyro,) = [c for c in oracle.closed_loop_checks(t, sw, ref, "exact") if c.name == "closed_loop:gyro"]
    assert gyro.diagnosis == "columns gyro_x and gyro_y swapped"
    neg = obs.copy()
    neg[:, 8] = -neg[:, 8]  # encoder_rate2
    (rate,) = [c for c in oracle.closed_loop_checks(t, neg, ref, "exact")
               if c.name == "closed_loop:encoder_rate"]
    assert rate.diagnosis == "column encoder_rate2 has the wrong sign"
    assert abs(rate.value - 2 * np.max(np.abs(obs[:, 8]))) < 1e-15


def test_an_encoder_a_whole_turn_off_passes_and_a_path_swap_is_named():
    ref, obs, t = _ref_and_obs()
    turned = obs.copy()
    turned[:, 3] += 2 * math.pi
    turned[:, 5] -= 4 * math.pi
    enc = oracle.closed_loop_checks(t, turned, ref, "exact")[1]
    assert enc.status == "pass" and enc.value < 1e-14
    sw = obs.copy()
    sw[:, [0, 1]] = sw[:, [1, 0]]
    path = oracle.closed_loop_checks(t, sw, ref, "exact")[0]
    assert path.status == "fail" and path.diagnosis == "columns x and y swapped"


def test_a_looser_tier_passes_what_the_exact_one_fails():
    ref, obs, t = _ref_and_obs()
    obs = obs.copy()
    obs[:, 11] += 1e-5  # gyro_x
    gyro = {c.name: c for c in oracle.closed_loop_checks(t, obs, ref, "contact")}["closed_loop:gyro"]
    assert gyro.status == "pass" and gyro.tolerance > 1e-5
    exact = {c.name: c for c in oracle.closed_loop_checks(t, obs, ref, "exact")}["closed_loop:gyro"]
    assert exact.status == "fail" and exact.tolerance == EXACT
    assert exact.diagnosis == "a constant offset of 1e-05 in column gyro_x"


def test_a_non_finite_value_fails_at_its_tick():
    ref, obs, t = _ref_and_obs()
    obs = obs.copy()
    obs[2, 12] = np.nan  # gyro_y at tick 3
    gyro = {c.name: c for c in oracle.closed_loop_checks(t, obs, ref, "exact")}["closed_loop:gyro"]
    assert gyro.status == "fail" and gyro.value == math.inf
    assert gyro.where == "t = 0.03 s, column gyro_y" and gyro.details["first_divergence_s"] == 0.03


def test_the_completed_check_counts_the_missing_ticks():
    t = np.arange(1, 51) / 100.0
    short = oracle._completed_check(t, 0.6, " (f.csv)")
    assert short.name == "closed_loop:completed" and short.status == "fail"
    assert short.value == 10.0 and short.tolerance == 0.0
    assert short.where == "t = 0.5 s (f.csv)" and short.quantity == "control ticks missing"
    assert short.note == ("incomplete: the log ends at t = 0.5 s, the horizon is 0.6 s (its ticks "
                          "are graded; a shorter run is never a pass)")
    assert short.diagnosis.startswith("the run ended early or the log was cut short")
    assert short.details == {"horizon_s": 0.6, "last_tick_s": 0.5, "n_ticks": 50}
    full = oracle._completed_check(t, 0.5, "")
    assert full.status == "pass" and full.value == 0.0 and full.note == "" and full.diagnosis == ""
    assert oracle._completed_check(t, 0.49, "").value == 0.0
    assert full.tolerance == tolerance("closed_loop_completed").bound


def test_a_controller_factory_must_give_a_controller():
    sc = SimpleNamespace(name="line")
    with pytest.raises(ParameterError, match=r"^controller_factory: 3 is not callable$"):
        oracle._check_factory(3, sc)
    with pytest.raises(ParameterError) as exc:
        oracle._check_factory(lambda s: object(), sc)
    assert str(exc.value) == ("controller_factory('line') returned object, not a controller "
                              "(missing rate_hz, reset, __call__)")
    ctrl = SimpleNamespace(rate_hz=100.0, reset=None, __call__=None)
    oracle._check_factory(lambda s: ctrl, sc)


def test_an_unknown_scenario_or_horizon_of_a_log_is_refused(tmp_path):
    p = _write(tmp_path, LOG_COLUMNS, ",".join(["0.01"] + ["0"] * 17))
    with pytest.raises(ParameterError, match=r"h\.csv: .*nowhere"):
        oracle.closed_loop_file_checks(p, "nowhere")
    with pytest.raises(ParameterError, match=r"^t_end: 0\.015 s must be a whole number"):
        oracle.closed_loop_file_checks(p, "line", t_end=0.015)
    with pytest.raises(DataFileError, match="1 data rows"):
        oracle.closed_loop_file_checks(p, "line")


def test_the_oracle_part_offers_its_format_and_functions():
    part = oracle.PART
    (fmt_,) = part.formats
    assert fmt_.kind == "closed-loop" and fmt_.units == "rad, rad/s, R, s"
    assert fmt_.columns == frozenset(LOG_COLUMNS.split(",")) - {"t", "x", "y", "z"}
    assert part.public() == {"check_controller": oracle.check_controller,
                             "write_closed_loop_log": oracle.write_closed_loop_log}
    assert oracle.COLUMNS == tuple(LOG_COLUMNS.split(","))


# -- the finding -----------------------------------------------------------------------------------
def _cl_model(value, path, accel, x):
    return {"tracking": {"cross_track_max": value}, "path_diff": path,
            "sensor_diff": {"accel": accel} if accel is not None else None,
            "series": {"x": x, "y": [0.0] * len(x)}}


def _finding_results(models: dict, checks=(), reference="pinocchio", kind="line") -> dict:
    return {"closed_loop": {"scenarios": {"s1": {"kind": kind, "reference": reference,
                                                 "models": models}}},
            "checks": list(checks)}


def test_the_finding_reads_the_spread_paths_pair_and_accelerometer():
    models = {"pinocchio": _cl_model(0.04, None, None, [0.0, 1.0, 2.0]),
              "mujoco": _cl_model(0.041, 3e-4, 0.2, [0.0, 1.0, 2.0 + 4e-6]),
              "drake": _cl_model(0.0395, 1e-4, 0.7, [0.0, 1.0 + 3e-6, 2.0]),
              "pybullet": _cl_model(0.04, 2e-4, 0.1, [0.0, 1.0, 2.0 - 1e-6, 9.0])}
    f = findings.closed_loop(_finding_results(models))
    fig = f["figures"]
    assert abs(fig["tracking_spread"] - 1e-3) < 1e-15
    assert abs(fig["tracking_spread_relative"] - 0.025) < 1e-12
    assert fig["path_diff"] == {"mujoco": 3e-4, "drake": 1e-4, "pybullet": 2e-4}
    assert fig["accel_diff"] == {"mujoco": 0.2, "drake": 0.7, "pybullet": 0.1}
    # the two farthest: pybullet (2e-4) and mujoco (3e-4), the nearer named first: |4e-6 - (-1e-6)| at the third tick
    assert abs(fig["farthest_pair_path"] - 5e-6) < 1e-15
    assert f["verdict"] == "no: the tracking differs by at most 2.50% between models"
    ev = f["evidence"]
    assert ev.startswith("The same controller code and sensors on every model: the tracking "
                         "measures differ between models by at most 0.001 (2.50% of the exact "
                         "model's; s1, cross_track_max). Largest closed-loop path difference "
                         "from the exact reference: mujoco 3.0e-04 R, drake 1.0e-04 R, pybullet "
                         "2.0e-04 R. The two models farthest from the exact one, pybullet and "
                         "mujoco, agree with each other to 5.0e-06 R (stored ticks)")
    assert ("drake's differs by up to 0.7 R/s^2 (the largest of the others: mujoco 2.0e-01, "
            "pybullet 1.0e-01)") in ev
    assert ev.endswith("; a torque step (the end of a speed ramp) makes a compliant contact "
                       "ring for a few tens of ms, and the feedback keeps the paths together "
                       "anyway.")
    assert f["id"] == "closed_loop"
    assert f["title"] == ("Closed loop: does the simulator change the controller's measured "
                          "performance?")
    assert findings.PART.collect(_finding_results(models)) == [f]


def test_the_finding_takes_the_largest_over_scenarios_and_counts_failed_checks():
    a = {"pinocchio": _cl_model(0.02, None, None, [0.0]),
         "mujoco": _cl_model(0.021, 1e-4, 0.3, [0.0])}
    a["mujoco"]["path_diff"] = 5e-4  # larger in the first scenario: the maximum keeps it
    b = {"pinocchio": _cl_model(0.5, None, None, [0.0]),
         "mujoco": _cl_model(0.49, 1e-4, 0.1, [0.0])}
    r = {"closed_loop": {"scenarios": {
        "a": {"kind": "line", "reference": "pinocchio", "models": a},
        "b": {"kind": "turn", "reference": "pinocchio",
              "models": {m: {**e, "tracking": {"heading_error_end": e["tracking"]["cross_track_max"]}}
                         for m, e in b.items()}}}},
        "checks": [make_result("closed_loop", "closed_loop_path", "mujoco", "a: path", 1.0,
                               case="line").as_dict(),
                   make_result("closed_loop", "closed_loop_path", "mujoco", "b: path", 0.0,
                               case="turn").as_dict(),
                   make_result("closed_loop", "closed_loop_path", "drake", "c: path", 2.0,
                               case="line").as_dict(),
                   make_result("matrices", "mass_matrix", "drake", "q0", 1.0).as_dict()]}
    f = findings.closed_loop(r)
    fig = f["figures"]
    # a: 0.001 / 0.02 = 5 %; b: 0.01 / 0.5 = 2 %: the largest relative spread is a's
    assert abs(fig["tracking_spread_relative"] - 0.05) < 1e-12
    assert abs(fig["tracking_spread"] - 1e-3) < 1e-15
    assert fig["path_diff"] == {"mujoco": 5e-4} and fig["accel_diff"] == {"mujoco": 0.3}
    assert fig["farthest_pair_path"] is None  # one model besides the reference in each
    assert f["verdict"] == "2 closed-loop check(s) fail"
    assert "(5.00% of the exact model's; a, cross_track_max)" in f["evidence"]
    assert "The two models farthest" not in f["evidence"]
    assert "mujoco's differs by up to 0.3 R/s^2 (the largest of the others: );" in f["evidence"]


def test_a_zero_reference_measure_or_no_reference_in_the_finding():
    zero = {"pinocchio": _cl_model(0.0, None, None, [0.0]),
            "mujoco": _cl_model(1e-3, None, None, [0.0])}
    f = findings.closed_loop(_finding_results(zero))
    assert f["figures"]["tracking_spread_relative"] == math.inf
    assert f["figures"]["path_diff"] == {} and f["figures"]["accel_diff"] == {}
    assert f["evidence"].count(".") >= 1 and "Largest closed-loop path" not in f["evidence"]
    assert "accelerometer" not in f["evidence"]
    none = findings.closed_loop(_finding_results(zero, reference="lagrangian"))
    assert math.isnan(none["figures"]["tracking_spread"])
    assert "at most nan (nan% of the exact model's; -, -)" in none["evidence"]
    assert findings.closed_loop({"closed_loop": {"scenarios": {}}}) is None
    assert findings.closed_loop({"closed_loop": None}) is None
    assert findings.PART.collect({}) == []


def test_the_pair_path_is_the_largest_horizontal_distance_over_the_common_ticks():
    a = {"x": [0.0, 3.0, 1.0], "y": [0.0, 4.0, 0.0]}
    b = {"x": [0.0, 0.0], "y": [1.0, 0.0]}
    assert findings._pair_path(a, b) == 5.0
    assert findings._pair_path(b, a) == 5.0


# -- the report -----------------------------------------------------------------------------------
def _check(model, quantity, value, where="line: x", case="line", **kw) -> dict:
    return make_result("closed_loop", f"closed_loop_{quantity}", model, where, value, case=case,
                       **kw).as_dict()


def test_channel_units_and_figure_keys():
    assert report.channel_unit("accel") == "m/s^2" and report.channel_unit("tracker") == "m"
    assert report.channel_unit("gyro") == "rad/s" and report.channel_unit("nope") == ""
    assert report._with_unit("gyro", "rad/s") == "gyro (rad/s)" and report._with_unit("a", "") == "a"
    assert report.closed_loop_key("turn") == "(closed loop turn)"
    assert report.CLOSED_LOOP_FIGURES == ("differences_svg", "path_svg", "sensors_svg")


@pytest.mark.parametrize("dt, words", [(0.05, "every 5th control tick"), (0.01, "every control tick"),
                                       (0.02, "every 2nd control tick"), (0.03, "every 3rd control tick"),
                                       (0.11, "every 11th control tick"), (0.12, "every 12th control tick"),
                                       (0.13, "every 13th control tick"), (0.21, "every 21st control tick"),
                                       (0.22, "every 22nd control tick"), (0.23, "every 23rd control tick"),
                                       (1.12, "every 112th control tick"), (0.004, "every control tick")])
def test_the_stored_series_stride_in_words(dt, words):
    out = {"control_rate_hz": 100.0, "models": {"m": {"series": {"t": [0.0, dt, 2 * dt]}}}}
    assert report._cl_stride(out) == words


def test_the_stride_that_cannot_be_told():
    assert report._cl_stride({"models": {"m": {"series": {"t": [0.0, 1.0]}}}}) == \
        "the stored series' samples"
    assert report._cl_stride({"control_rate_hz": 100.0, "models": {"m": {"series": {"t": [0.0]}}}}) \
        == "the stored series' samples"
    assert report._cl_stride({"control_rate_hz": 100.0, "models": {}}) == "the stored series' samples"


def test_the_engine_order_then_the_others_sorted():
    assert report._ordered({"engines": {"lagrangian": {}, "pinocchio": {}, "mujoco": {}}},
                           ["zeta", "mujoco", "alpha", "lagrangian"]) == \
        ["lagrangian", "mujoco", "alpha", "zeta"]


def test_a_cell_without_its_check_shows_the_results_number_and_no_check():
    cell = report._cl_cell(None, 2.5e-5)
    assert cell["verdict"] == "NO CHECK" and cell["value"] == "2.50e-05"
    assert cell["reason"] == "no closed-loop check in the results"
    c = _check("mujoco", "path", 1.0)
    failed = report._cl_cell(c, 9.0)
    assert failed["verdict"] == "FAIL" and failed["value"] == "1"
    passed = report._cl_cell(_check("mujoco", "path", 0.0), 9.0)
    assert passed["verdict"] == "PASS" and passed["value"] == "0"


def _row_checks(model: str, values: dict) -> dict:
    return {q: _check(model, q, v, where=f"line: {w}")
            for q, (v, w) in values.items()}


def test_a_models_row_passes_fails_or_says_no_check():
    entry = {"tracking": {"cross_track_max": 0.01, "speed_error_end": 0.002},
             "sensor_diff": {"gyro": 1e-9}, "path_diff": 2e-9, "stopped": None,
             "wall_time_s": 4.25}
    got = _row_checks("mujoco", {"tracking": (0.01, "cross_track_max"), "completed": (0.0, "x"),
                                 "path": (0.0, "path"), "gyro": (0.0, "gyro")})
    row = report._cl_row("mujoco", entry, got, ["gyro"], "pinocchio")
    assert row["verdict"] == "PASS (4 checks)" and row["severity"] in ("pass", "near")
    assert row["measure"] == "cross_track_max" and row["measure_unit"] == "R"
    assert row["others"] == ["speed_error_end 0.002 R/s"]
    assert row["completed"]["text"] == "to the end" and row["wall_time"] == "4.25"
    assert row["reference"] is False and row["path"]["verdict"] == "PASS"
    assert [c["verdict"] for c in row["sensors"]] == ["PASS"]
    missing = report._cl_row("mujoco", entry, {k: v for k, v in got.items() if k != "gyro"},
                             ["gyro"], "pinocchio")
    assert missing["verdict"] == "NO CHECK" and missing["severity"] == "near"
    assert missing["sensors"][0]["value"] == "1.00e-09"
    bad = dict(got, path=_check("mujoco", "path", 1.0), completed=_check("mujoco", "completed", 3.0))
    failing = report._cl_row("mujoco", {**entry, "stopped": "engine failed"}, bad, ["gyro"],
                             "pinocchio")
    assert failing["verdict"] == "FAIL: completed, path" and failing["severity"] == "fail"
    assert failing["completed"]["text"] == "stopped: engine failed"


def test_the_reference_row_has_no_differences_and_an_unchecked_measure():
    entry = {"tracking": {"goal_distance_end": 0.3, "speed_end": 0.01}, "stopped": None}
    row = report._cl_row("pinocchio", entry, {}, ["gyro"], "pinocchio")
    assert row["reference"] is True and row["path"] is None and row["sensors"] == []
    assert row["measure"] == "goal_distance_end" and row["tracking"]["value"] == "0.3"
    assert row["others"] == ["speed_end 0.01 R/s"] and row["verdict"] == "NO CHECK"
    assert row["wall_time"] == "-"
    bare = report._cl_row("pinocchio", {}, {}, [], "pinocchio")
    assert bare["measure"] == "-" and bare["measure_unit"] == "" and bare["others"] == []
    odd = report._cl_row("pinocchio", {"tracking": {"odd": 1, "cross_track_end": 2}}, {}, [],
                         "pinocchio")
    assert odd["others"] == ["cross_track_end 2 R"] and odd["measure_unit"] == ""
    odd = report._cl_row("pinocchio", {"tracking": {"cross_track_end": 2, "odd": 1}}, {}, [],
                         "pinocchio")
    assert odd["others"] == ["odd 1"] and odd["measure_unit"] == "R"


def _section_results() -> dict:
    def model(track, diffs, path, t):
        return {"tracking": {"cross_track_max": track}, "sensor_diff": diffs, "path_diff": path,
                "stopped": None, "wall_time_s": 5.0,
                "series": {"t": t, "x": [0.0] * len(t), "y": [0.0] * len(t)}}
    t = [0.0, 0.05, 0.1]
    checks = [_check("pinocchio", "tracking", 0.02, where="line: cross_track_max"),
              _check("pinocchio", "completed", 0.0, where="line: heading 0"),
              _check("mujoco", "tracking", 0.02, where="line: cross_track_max"),
              _check("mujoco", "completed", 0.0, where="line: heading 0"),
              _check("mujoco", "path", 1.0, where="line: path against pinocchio"),
              _check("mujoco", "gyro", 0.0, where="line: gyro against pinocchio"),
              _check("mujoco", "accel", 0.0, where="line: accel against pinocchio"),
              _check("mujoco", "tracking", 0.5, where="turn: heading_error_end", case="turn"),
              _check("mujoco", "encoder", 0.0, where="turn: encoder against pinocchio", case="turn"),
              make_result("matrices", "mass_matrix", "mujoco", "line: q0", 0.0).as_dict()]
    return {"engines": {"lagrangian": {}, "pinocchio": {}, "mujoco": {}}, "params": {"R": 0.15},
            "checks": checks,
            "closed_loop": {"scenarios": {"line": {
                "reference": "pinocchio", "t_end": 6.0, "control_rate_hz": 100.0,
                "description": "heading 0", "not_run": {"pybullet": "no plant"},
                "models": {"mujoco": model(0.02, {"gyro": 1e-9}, 1e-9, t),
                           "pinocchio": model(0.02, None, None, t)}}},
                "not_run": {"turn": "quick", "stop": "quick", "disturbance": "other"}}}


def test_the_section_rows_counts_and_captions_from_the_checks():
    r = _section_results()
    svgs = ["<svg>d</svg>", "<svg>p</svg>", "<svg>s</svg>"]
    sec = report.closed_loop_section(r, svgs)
    assert sec["counts"] == {"passed": 6, "failed": 1}  # the turn check: its scenario is not shown
    assert sec["not_run"] == [(["turn", "stop"], "quick"), (["disturbance"], "other")]
    (s,) = sec["scenarios"]
    assert s["name"] == "line" and s["description"] == "heading 0" and s["t_end"] == "6"
    assert s["rate"] == "100" and s["reference"] == "pinocchio" and s["radius"] == "0.15 m"
    assert s["channels"] == ["gyro", "accel"]
    assert s["channel_heads"] == ["gyro (rad/s)", "accel (m/s^2)"]
    assert [row["model"] for row in s["rows"]] == ["pinocchio", "mujoco"]
    assert s["rows"][1]["verdict"] == "FAIL: path"
    assert s["not_run"] == [{"model": "pybullet", "reason": "no plant"}]
    assert (str(s["differences_svg"]), str(s["path_svg"]), str(s["sensors_svg"])) == tuple(svgs)
    caps = s["captions"]
    assert caps["path"].startswith("Path of the shell's centre in the plane (pinocchio, mujoco), "
                                   "equal scales; the reference pinocchio drawn over the others")
    assert "(the reference pinocchio on top)" in caps["sensors"]
    assert caps["differences"].startswith("Difference from the reference pinocchio against time, "
                                          "log scale, one line per model (mujoco): above")
    assert "at every 5th control tick, so a peak" in caps["differences"]
    assert caps["differences"].endswith("A difference below 1e-16 (an exact match: 0) is drawn "
                                        "at 1e-16.")


def test_the_section_of_results_without_a_closed_loop_is_none():
    assert report.closed_loop_section({"checks": []}) is None
    assert report.closed_loop_section({"closed_loop": {"scenarios": {}, "not_run": {}}}) is None
    only = report.closed_loop_section({"checks": [], "engines": {},
                                       "closed_loop": {"not_run": {"line": "quick"}}}, [])
    assert only == {"scenarios": [], "not_run": [(["line"], "quick")],
                    "counts": {"passed": 0, "failed": 0}}
    assert report.PART.section({"closed_loop": None}) is None


def test_the_checks_are_keyed_by_model_scenario_and_quantity():
    r = _section_results()
    keyed = report._closed_loop_checks(r)
    assert ("mujoco", "turn", "tracking") in keyed and ("mujoco", "line", "path") in keyed
    assert keyed[("mujoco", "turn", "tracking")]["value"] == 0.5
    assert len(keyed) == 9  # the matrices check is not the closed loop's


def test_the_figure_jobs_per_scenario_and_the_parts_hooks():
    r = _section_results()
    (out,) = r["closed_loop"]["scenarios"].values()
    jobs = report.closed_loop_figures(out, r["engines"])
    assert [fn for fn, _ in jobs] == [figures.closed_loop_difference_figure,
                                      figures.closed_loop_path_figure,
                                      figures.closed_loop_sensor_figure]
    series, engines, ref = jobs[0][1]
    assert series == {m: e["series"] for m, e in out["models"].items()} and ref == "pinocchio"
    assert engines is r["engines"]
    assert len(report.closed_loop_jobs(r)) == 3 and report.closed_loop_jobs(r, skip=("line",)) == []
    assert report.closed_loop_jobs({"engines": {}}) == []
    part = report.PART
    assert part.anchor == "closed-loop"
    assert list(part.figures(r, {})) == ["(closed loop line)"]
    assert part.figures(r, {"(closed loop line)": ["a", "b", "c"]}) == {}
    assert part.figures({"engines": {}}, {}) == {}
    given = part.section(r, {"(closed loop line)": ["<i>1</i>", "<i>2</i>", "<i>3</i>"]})
    assert str(given["scenarios"][0]["sensors_svg"]) == "<i>3</i>"
    assert part.links({"id": "closed_loop"}, r) == [("closed loop", "#closed-loop")]
    assert part.links({"id": "other"}, r) == []


# -- the figures ------------------------------------------------------------------------------------
def test_the_differences_from_the_reference_by_hand():
    nan = float("nan")
    ref = {"t": [0.0, 0.1, 0.2, 0.3], "x": [0.0, 1.0, 2.0, 3.0], "y": [0.0, 0.0, 0.0, 0.0],
           "accel": [[nan, 1.0, 1.0, 1.0], [nan, 0.0, 0.0, 0.0], [nan, 2.0, 2.0, 2.0]]}
    other = {"t": [0.0, 0.1, 0.2], "x": [0.0, 4.0, 2.0], "y": [0.0, 4.0, 0.0],
             "accel": [[nan, 1.5, 1.0], [nan, -2.0, 0.0], [nan, 2.0, 2.0]]}
    d = figures.closed_loop_differences({"ref": ref, "other": other}, "ref")
    assert list(d) == ["other"]
    t, path, accel = d["other"]
    assert t.tolist() == [0.0, 0.1, 0.2]
    assert path.tolist() == [1e-16, 5.0, 1e-16]  # |(3, 4)| at 0.1; exact matches at the floor
    assert math.isnan(accel[0]) and accel[1:].tolist() == [2.0, 1e-16]
    assert figures.closed_loop_differences({"other": other}, "ref") == {}


def test_the_reference_is_drawn_last_thinner_and_labelled():
    got = list(figures._reference_last({"ref": 1, "a": 2, "b": 3}, {}, "ref"))
    assert [(n, s) for n, s, _ in got] == [("a", 2), ("b", 3), ("ref", 1)]
    assert got[0][2] == {"lw": 1.8, "zorder": 2, "label": "a"}
    assert got[2][2] == {"lw": 1.1, "zorder": 3, "label": "ref (reference)"}


# -- the sweep --------------------------------------------------------------------------------------
def test_the_turn_heading_and_the_pulse_by_hand():
    assert sweep._turn_heading(1.0, 0.3, 1.0) == 0.3
    assert sweep._turn_heading(1.5, 0.3, 1.0) == 0.3
    assert abs(sweep._turn_heading(2.5, 0.3, 1.0) - 0.8) < 1e-15  # 0.5 rad/s for 1 s
    assert abs(sweep._turn_heading(2.5, 0.3, -1.0) - (-0.2)) < 1e-15
    assert abs(sweep._turn_heading(9.0, 0.3, -1.0) - (-0.7)) < 1e-15  # the whole change
    assert abs(sweep._turn_heading(9.0, 0.0, 0.2) - 0.2) < 1e-15
    assert sweep._pulse(0.2, 2, 4, 1.99).tolist() == [0.0] * 4
    assert sweep._pulse(0.2, 2, 4, 2.0).tolist() == [0.0, 0.2, 0.0, -0.2]
    assert sweep._pulse(0.2, 1, 3, 2.29).tolist() == [0.2, 0.0, -0.2, 0.0]
    assert sweep._pulse(0.2, 1, 3, 2.3).tolist() == [0.0] * 4


def _draws_by_hand(seed: int, kind: str | None = None) -> tuple[str, dict]:
    """The documented draws in their documented order, with numpy's generator."""
    rng = np.random.default_rng(seed)
    kinds = ("line", "turn", "stop", "disturbance")
    drawn = kinds[int(rng.integers(4))]
    kind = kind or drawn
    p = {"speed": rng.uniform(0.1, 0.3)}
    if kind == "stop":
        p["goal_direction"] = rng.uniform(-math.pi, math.pi)
        p["goal_distance"] = rng.uniform(0.5, 1.5)
        return kind, p
    p["heading"] = rng.uniform(-math.pi, math.pi)
    if kind == "turn":
        p["turn"] = rng.uniform(-1.2, 1.2)
    elif kind == "disturbance":
        p["pulse"] = rng.uniform(0.1, 0.4)
        pairs = [(1, 2), (1, 3), (1, 4), (2, 3), (2, 4), (3, 4)]
        p["pulse_plus"], p["pulse_minus"] = pairs[int(rng.integers(6))]
    return kind, p


@pytest.mark.parametrize("kind", ["line", "turn", "stop", "disturbance"])
def test_a_case_is_its_seeds_documented_draws(kind):
    for seed in range(40):
        kind_, p = _draws_by_hand(seed, kind)
        cc = sweep.make_closed_loop_case(seed, index=3, closed_loop=kind)
        assert cc.closed_loop == kind and cc.index == 3 and cc.seed == seed
        assert dict(cc.parameters) == p and [k for k, _ in cc.parameters] == list(p)
        assert cc.t_end == {"stop": 8.0}.get(kind, 6.0)
    seen = set()
    for seed in range(40):
        kind_, p = _draws_by_hand(seed)
        cc = sweep.make_closed_loop_case(seed)
        seen.add(cc.closed_loop)
        assert cc.closed_loop == kind_ and dict(cc.parameters) == p and cc.index == -1
    assert seen == {"line", "turn", "stop", "disturbance"}


def test_the_sweeps_seeds_and_cases_in_order():
    seeds = [int(c.generate_state(1, np.uint64)[0]) >> 1
             for c in np.random.SeedSequence([19, 5]).spawn(3)]
    assert sweep.closed_loop_seeds(3, 5) == seeds
    cases = sweep.make_closed_loop_cases(3, 5, first_index=10)
    assert [c.seed for c in cases] == seeds and [c.index for c in cases] == [10, 11, 12]
    assert sweep.PART.cases(3, 5, 10) == cases
    assert sweep.PART.case(seeds[1]) == sweep.make_closed_loop_case(seeds[1])


def test_a_bad_kind_or_horizon_is_one_line():
    with pytest.raises(ParameterError) as exc:
        sweep.make_closed_loop_case(1, closed_loop="loop")
    assert str(exc.value) == "closed_loop: unknown kind 'loop'; known: line, turn, stop, disturbance"
    for bad in (0, -1.0, math.inf, math.nan, "2"):
        with pytest.raises(ParameterError) as exc:
            sweep.make_closed_loop_case(1, t_end=bad)
        assert str(exc.value) == f"t_end: {bad!r} must be a number > 0"
    cc = sweep.make_closed_loop_case(1, t_end=2)
    assert cc.t_end == 2.0 and isinstance(cc.t_end, float)
    assert sweep.make_closed_loop_case(1, t_end=0.01).t_end == 0.01


def test_the_cases_names_columns_and_goal():
    cc = sweep.ClosedLoopCase(seed=42, closed_loop="stop", index=7, t_end=8.0,
                              parameters=(("speed", 0.2), ("goal_direction", math.pi / 2),
                                          ("goal_distance", 1.5)))
    assert cc.kind == "closed_loop:stop" and cc.label == "cl-42"
    gx, gy = cc.goal
    assert abs(gx) < 1e-15 and abs(gy - 1.5) < 1e-15
    from crossval.foundations.params import PAPER
    assert cc.params is PAPER
    cols = cc.columns()
    assert cols == {"case": 7, "seed": 42, "t_end": 8.0, "kind": "closed_loop:stop",
                    "closed_loop": "stop", "closed_loop_label": "cl-42", "closed_loop_check": "",
                    "closed_loop_speed": 0.2, "closed_loop_goal_direction": math.pi / 2,
                    "closed_loop_goal_distance": 1.5, "m": PAPER.m, "r_p": PAPER.r_p,
                    "bob_inertia": PAPER.bob_inertia, "b_motor": 0.0, "b_roll": 0.0,
                    "varied": False}
    assert cc.as_dict() == {"seed": 42, "closed_loop": "stop", "t_end": 8.0, "index": 7,
                            "parameters": cc.parameters}
    sc = cc.scenario()
    assert sc.name == "stop" and sc.t_end == 8.0
    assert sc.description == "cl-42: point to point to (9.185e-17, 1.5) R at up to 0.2 R/s"
    assert sc.extra["speed"] == 0.2 and sc.extra["goal"] == cc.goal


def test_the_line_turn_and_disturbance_scenarios_say_their_commands():
    line = sweep.ClosedLoopCase(1, "line", (("speed", 0.25), ("heading", 0.5)), 6.0).scenario()
    assert line.description == "cl-1: heading 0.5 rad at 0.25 R/s along the line through the origin"
    assert line.extra == {"speed": 0.25, "heading": 0.5}
    turn = sweep.ClosedLoopCase(2, "turn", (("speed", 0.2), ("heading", 0.1), ("turn", -0.6)),
                                 3.0).scenario()
    assert turn.description == "cl-2: 0.2 R/s, heading 0.1 rad ramped by -0.6 rad at 0.5 rad/s from 1.5 s"
    assert turn.extra == {"speed": 0.2, "final_heading": 0.1 - 0.6} and turn.t_end == 3.0
    d = sweep.ClosedLoopCase(3, "disturbance", (("speed", 0.2), ("heading", 0.0), ("pulse", 0.3),
                                                  ("pulse_plus", 2), ("pulse_minus", 3)), 6.0)
    sc = d.scenario()
    assert sc.description == ("cl-3: heading 0 rad at 0.2 R/s along the line through the origin, "
                              "a +-0.3 pulse on pendulums 2 and 3 from 2.0 to 2.3 s")
    assert sc.extra == {"speed": 0.2, "heading": 0.0, "pulse_start": 2.0}
    assert sc.disturbance(2.1).tolist() == [0.0, 0.3, -0.3, 0.0]
    assert sc.disturbance(1.0).tolist() == [0.0] * 4
    assert line.kind == "line" and turn.kind == "turn" and sc.kind == "disturbance"


def test_the_comparator_is_added_to_the_sweeps_engines_once():
    assert sweep.with_reference(["mujoco"]) == ("pinocchio", "mujoco")
    assert sweep.with_reference(["mujoco", "pinocchio"]) == ("mujoco", "pinocchio")
    assert sweep.with_reference([]) == ("pinocchio",)
    assert sweep.PART.engines(("drake",)) == ("pinocchio", "drake")


def test_a_check_row_is_its_value_against_the_tables_bound():
    cc = sweep.ClosedLoopCase(5, "line", (("speed", 0.2), ("heading", 0.0)), 6.0, index=2)
    bound = make_result("closed_loop", "closed_loop_path", "mujoco", "line: path", 0.0,
                        case="line").bound
    check = {"quantity": "closed_loop_path", "engine": "mujoco", "where": "line: path",
             "value": 0.5 * bound}
    row = sweep.check_row(cc, check)
    assert row["status"] == "pass" and row["engine"] == "mujoco"
    assert row["closed_loop_path"] == 0.5 * bound and row["bound_closed_loop_path"] == bound
    assert row["closed_loop_check"] == "closed_loop_path" and math.isnan(row["horizon"])
    assert math.isnan(row["wall_s"]) and row["case"] == 2 and row["message"] == ""
    failing = sweep.check_row(cc, {**check, "value": 3.0 * bound})
    assert failing["status"] == "fail" and failing["failing"] == "closed_loop_path"
    expected = make_result("closed_loop", "closed_loop_path", "mujoco", "line: path",
                           3.0 * bound, case="line").message
    assert failing["message"] == expected
    r = _run(4, model="mujoco")
    r.meta.update(wall_time_s=1.5, stopped="plant failed at t = 0.04 s")
    stopped = sweep.check_row(cc, {**check, "value": 3.0 * bound}, r)
    assert stopped["message"] == expected + "; stopped: plant failed at t = 0.04 s"
    assert stopped["horizon"] == 0.04 and stopped["wall_s"] == 1.5
    r.meta.pop("wall_time_s")
    assert math.isnan(sweep.check_row(cc, check, r)["wall_s"])


def test_a_gimbal_lock_skips_only_the_model_that_declares_it():
    cc = sweep.ClosedLoopCase(5, "line", (("speed", 0.2), ("heading", 0.0)), 6.0)
    check = {"quantity": "closed_loop_completed", "engine": "lagrangian", "where": "line: x",
             "value": 1.0}
    r = _run(3, model="lagrangian")
    r.meta["stopped"] = "lagrangian plant: gimbal lock at t = 0.03 s"
    row = sweep.check_row(cc, check, r)
    assert row["status"] == "skipped" and row["failing"] == ""
    assert row["message"] == ("gimbal lock of the paper's coordinates (a known limitation): "
                              "lagrangian plant: gimbal lock at t = 0.03 s")
    other = sweep.check_row(cc, {**check, "engine": "mujoco"}, r)
    assert other["status"] == "fail"
    assert other["message"].endswith("; stopped: lagrangian plant: gimbal lock at t = 0.03 s")
    r.meta["stopped"] = "lagrangian plant: diverged"
    assert sweep.check_row(cc, check, r)["status"] == "fail"
    rows = sweep.assembled_rows(cc, {"results": [check, {**check, "engine": "mujoco"},
                                                 {**check, "quantity": "closed_loop_path",
                                                  "value": 0.0}]}, {"lagrangian": r})
    assert list(rows) == ["lagrangian", "mujoco"] and len(rows["lagrangian"]) == 2
    assert rows["lagrangian"][1]["horizon"] == 0.03 and math.isnan(rows["mujoco"][0]["horizon"])


def test_the_sweep_parts_options_and_worst_lines():
    part = sweep.PART
    assert part.option == "closed-loop" and part.noun == "closed-loop"
    assert part.kinds == ("closed_loop:line", "closed_loop:turn", "closed_loop:stop",
                          "closed_loop:disturbance")
    assert part.task() is sweep.run_closed_loop_task
    assert part.worst_fields({"closed_loop": ""}) == {}
    assert part.worst_fields({"closed_loop": "turn", "kind": "closed_loop:turn",
                              "closed_loop_check": "closed_loop_path"}) == \
        {"closed_loop": "closed_loop:turn", "closed_loop_check": "closed_loop_path"}
    entry = {"case": 4, "failing": "", "message": "", "closed_loop_check": "closed_loop_gyro"}
    assert part.worst_text(entry)[1] == "closed_loop_gyro: pass"
    assert part.worst_text({**entry, "message": "boom"})[1] == "closed_loop_gyro: boom"
    assert part.worst_text({**entry, "failing": "closed_loop_gyro x"})[1] == "closed_loop_gyro x"


def test_the_sweeps_constants():
    assert sweep.CLOSED_LOOP_ENTROPY == 19 and sweep.DRAWN == ("line", "turn", "stop", "disturbance")
    assert sweep.PULSE_PAIRS == ((1, 2), (1, 3), (1, 4), (2, 3), (2, 4), (3, 4))
    assert sweep.HORIZON == {"line": 6.0, "turn": 6.0, "stop": 8.0, "disturbance": 6.0}


# -- the run part ----------------------------------------------------------------------------------
def test_the_run_plans_a_job_per_scenario_and_model_and_figures_after_the_last():
    ctx = SimpleNamespace(options=SimpleNamespace(closed_loop_names=lambda: ["line", "turn"]),
                          models=("lagrangian", "mujoco"), params="P", draw=True,
                          engines=("mujoco",))
    plan = run.PART.plan(ctx)
    assert [j.key for j in plan.jobs] == [("closed", "line", "lagrangian"), ("closed", "line", "mujoco"),
                                          ("closed", "turn", "lagrangian"), ("closed", "turn", "mujoco")]
    assert plan.jobs[1].args == ("line", "mujoco", "P") and plan.jobs[1].fn is run.closed_loop_job
    assert plan.jobs[1].label == "closed loop line on mujoco" and plan.jobs[1].cost_s == 9.0
    assert plan.found == {"scenarios": ["line", "turn"]}
    one = {("closed", "line", "lagrangian"): "a"}
    assert run.PART.followups(ctx, plan, ("closed", "line", "lagrangian"), one) == []
    both = {**one, ("closed", "line", "mujoco"): "b", ("closed", "turn", "mujoco"): "c"}
    (job,) = run.PART.followups(ctx, plan, ("closed", "line", "mujoco"), both)
    assert job.key == ("figures", "line") and job.fn is run.figures_job and job.cost_s == 1.0
    assert job.args == ("line", {"lagrangian": "a", "mujoco": "b"}, ctx.models, ctx.engines)
    assert run.PART.followups(ctx, plan, ("figures", "line"), both) == []
    ctx.draw = False
    assert run.PART.followups(ctx, plan, ("closed", "line", "mujoco"), both) == []


def _figure_series() -> dict:
    nan = float("nan")
    t = [0.0, 0.05, 0.1]
    ref = {"t": t, "x": [0.0, 0.1, 0.2], "y": [0.0, 0.0, 0.0],
           "accel": [[nan, 0.0, 0.0], [nan, 0.0, 0.0], [nan, 9.0, 9.0]],
           "gyro": [[nan, 0.1, 0.2], [nan, 0.0, 0.0], [nan, 0.0, 0.0]]}
    other = {**ref, "x": [0.0, 0.1, 0.25], "accel": [[nan, 0.5, 0.0], [nan, 0.0, 0.0],
                                                     [nan, 9.0, 9.0]]}
    return {"pinocchio": ref, "mujoco": other}


def test_the_three_figures_name_every_model_and_say_what_they_draw():
    import html

    series = _figure_series()
    engines = {"pinocchio": {"kind": "exact"}, "mujoco": {"kind": "contact"}}
    path = html.unescape(figures.closed_loop_path_figure(series, engines, "pinocchio"))
    assert path.startswith('<svg role="img" aria-label="Closed loop: path of the shell\'s centre '
                           'in the plane, x against y in metres, one line per model, the '
                           'reference on top."')
    for label in ("pinocchio (reference)", "mujoco", "start", "x (m)", "y (m)"):
        assert f">{label}<" in path, label
    sensors = html.unescape(figures.closed_loop_sensor_figure(series, engines, "pinocchio"))
    assert 'aria-label="Closed loop: accelerometer z in metres per second squared and' in sensors
    for label in ("accel z (m/s^2)", "gyro x (rad/s)", "gyro y (rad/s)", "gyro z (rad/s)",
                  "pinocchio (reference)", "mujoco"):
        assert f">{label}<" in sensors, label
    assert sensors.count(">mujoco<") == 1  # in the first panel's legend only
    diff = html.unescape(figures.closed_loop_difference_figure(series, engines, "pinocchio"))
    assert 'aria-label="Closed loop: difference from the reference against time on a log' in diff
    for label in ("path diff. (m)", "accel diff. (m/s^2)", "mujoco"):
        assert f">{label}<" in diff, label
    assert ">pinocchio<" not in diff and ">pinocchio (reference)<" not in diff
    assert diff.count(">mujoco<") == 1
    assert figures.SENSOR_TRACES == (("accel", 2, "accel z (m/s^2)"), ("gyro", 0, "gyro x (rad/s)"),
                                     ("gyro", 1, "gyro y (rad/s)"), ("gyro", 2, "gyro z (rad/s)"))
    assert figures.DIFF_FLOOR == 1e-16


def test_the_run_collects_each_scenarios_checks_figures_and_the_scenarios_not_run():
    from crossval.families.base import Plan

    ctx = SimpleNamespace(models=("pinocchio", "mujoco"), options=SimpleNamespace(quick=True))
    plan = Plan([], found={"scenarios": ["line"]})
    outputs = {("closed", "line", "pinocchio"): (_run(5, "pinocchio"), 1.0),
               ("closed", "line", "mujoco"): (_run(5, "mujoco", seed=1), 2.0),
               ("closed", "turn", "mujoco"): (None, "not this one"),
               ("figures", "line"): ["<a/>", "<b/>", "<c/>"]}
    got = run.PART.collect(ctx, plan, outputs, {})
    # per model completed and tracking; against the comparator pinocchio its five channels and
    # the path
    assert [(c.engine, c.quantity) for c in got.checks] == [
        ("pinocchio", "closed_loop_completed"), ("pinocchio", "closed_loop_tracking"),
        ("mujoco", "closed_loop_completed"), ("mujoco", "closed_loop_tracking"),
        ("mujoco", "closed_loop_encoder"), ("mujoco", "closed_loop_encoder_rate"),
        ("mujoco", "closed_loop_gyro"), ("mujoco", "closed_loop_accel"),
        ("mujoco", "closed_loop_tracker"), ("mujoco", "closed_loop_path")]
    assert all(c.area == "closed_loop" for c in got.checks)
    assert got.svgs == {"(closed loop line)": ["<a/>", "<b/>", "<c/>"]}
    cl = got.data["closed_loop"]
    line = cl["scenarios"]["line"]
    assert "results" not in line and line["reference"] == "pinocchio"
    assert list(line["models"]) == ["pinocchio", "mujoco"]
    assert line["models"]["mujoco"]["wall_time_s"] == 2.0
    why = "not run with --quick (crossval run without --quick runs it, or --closed-loop NAME)"
    assert cl["not_run"] == {"turn": why, "stop": why, "disturbance": why}
    ctx.options.quick = False
    del outputs[("figures", "line")]
    again = run.PART.collect(ctx, plan, outputs, {})
    assert again.svgs == {}
    assert set(again.data["closed_loop"]["not_run"].values()) == {"not run: --closed-loop named others"}


def test_the_figures_job_draws_the_three_figures_in_order():
    import html

    svgs = run.figures_job("line", {"mujoco": (None, "no plant"), "drake": (None, "other")},
                           ("mujoco",), ("mujoco",))
    labels = [html.unescape(s).split('aria-label="', 1)[1].split(",", 1)[0] for s in svgs]
    assert labels == ["Closed loop: difference from the reference against time on a log scale",
                      "Closed loop: path of the shell's centre in the plane",
                      "Closed loop: accelerometer z in metres per second squared and the three "
                      "gyro components in radians per second against time"]
    assert run.JOB_COST_S == 9.0


def test_a_checks_profile_gives_each_tiers_horizon_and_the_grade():
    ref, obs, t = _ref_and_obs()
    obs = obs.copy()
    obs[3:5, 11] += 1e-4  # gyro_x at ticks 4 and 5 only: above exact and tight_contact
    gyro = {c.name: c for c in oracle.closed_loop_checks(t, obs, ref, "exact")}["closed_loop:gyro"]
    prof = gyro.details["profile"]
    assert prof["tier"] == "exact" and prof["bound"] == EXACT and prof["grade"] == "contact"
    assert prof["horizon_s"] == 0.06 and prof["n_samples"] == 6
    assert prof["first_divergence_s"] == 0.04
    assert prof["tiers"]["exact"]["held_until_s"] == 0.03
    assert prof["tiers"]["contact"]["whole_horizon"] is True
    assert "series" in prof
    assert gyro.where == "t = 0.04 s, column gyro_x" and gyro.diagnosis == ""
    assert abs(gyro.value - 1e-4) < 1e-15
    loose = {c.name: c for c in oracle.closed_loop_checks(t, obs, ref, "contact")}["closed_loop:gyro"]
    assert loose.status == "pass" and loose.details["profile"]["tier"] == "contact"
    assert loose.details["first_divergence_s"] is None and loose.note == ""


def test_each_scenario_of_the_section_gets_its_own_three_figures():
    import copy

    r = _section_results()
    scen = r["closed_loop"]["scenarios"]
    scen["turn"] = copy.deepcopy(scen["line"])
    scen["turn"]["description"] = "the turn"
    svgs = [f"<svg>{k}</svg>" for k in range(6)]
    sec = report.closed_loop_section(r, svgs)
    assert [s["name"] for s in sec["scenarios"]] == ["line", "turn"]
    got = [[str(s[key]) for key in report.CLOSED_LOOP_FIGURES] for s in sec["scenarios"]]
    assert got == [svgs[:3], svgs[3:]]
    assert sec["scenarios"][1]["channels"] == ["gyro", "encoder"]  # turn's own encoder check
    # line: 6 passed and 1 failed as before; turn: its tracking (0.5 rad, beyond the turn's
    # bound) fails, its encoder passes
    assert sec["counts"] == {"passed": 7, "failed": 2}
    part = report.PART.section(r, {"(closed loop line)": svgs[:3], "(closed loop turn)": svgs[3:]})
    assert [[str(s[key]) for key in report.CLOSED_LOOP_FIGURES] for s in part["scenarios"]] == got


def test_a_path_just_outside_its_bound_with_each_component_inside_is_not_misdiagnosed():
    ref, obs, t = _ref_and_obs()
    obs = obs.copy()
    obs[:, 0] += 0.8e-7
    obs[:, 1] += 0.8e-7  # |(dx, dy)| = 1.13e-7 > 1e-7, each component within it
    path = oracle.closed_loop_checks(t, obs, ref, "exact")[0]
    assert path.status == "fail" and abs(path.value - math.hypot(0.8e-7, 0.8e-7)) < 1e-15
    assert path.diagnosis == ""


def test_an_error_of_exactly_the_bound_passes():
    z = np.zeros((7, 17))
    z[0] = np.nan
    ref = ClosedLoopRun("pinocchio", "line", np.arange(7) / 100.0, z[:, :3], z[:, :3],
                        np.zeros((7, 3, 3)), z[:, :3], z[:, :4], z[:, :4], z, z[:, :4])
    obs = np.zeros((6, 17))
    obs[2, 11] = EXACT  # gyro_x at tick 3: exactly the exact tier's bound
    gyro = {c.name: c for c in oracle.closed_loop_checks(np.arange(1, 7) / 100.0, obs, ref,
                                                         "exact")}["closed_loop:gyro"]
    assert gyro.value == EXACT and gyro.status == "pass"
    assert gyro.details["first_divergence_s"] is None and gyro.note == ""
    obs[2, 11] = np.nextafter(EXACT, 1.0)
    above = {c.name: c for c in oracle.closed_loop_checks(np.arange(1, 7) / 100.0, obs, ref,
                                                          "exact")}["closed_loop:gyro"]
    assert above.status == "fail" and above.details["first_divergence_s"] == 0.03


def test_a_log_with_a_header_and_no_rows_reads_as_empty(tmp_path):
    p = _write(tmp_path, LOG_COLUMNS)
    got = oracle.read_closed_loop_log(p)
    assert got["t"].shape == (0,) and got["obs"].shape == (0, 17) and got["rows"] == []
    assert got["header_row"] == 2


def test_a_short_case_gives_each_models_rows_lagrangian_first():
    """A 0.05-s line case on the Lagrangian, Pinocchio (the comparator, added) and MuJoCo: per
    model its completed and tracking rows, and against Pinocchio its five channels and path."""
    cc = sweep.make_closed_loop_case(7, closed_loop="line", t_end=0.05)
    own = ["closed_loop_completed", "closed_loop_tracking"]
    against = [f"closed_loop_{c}" for c in ("encoder", "encoder_rate", "gyro", "accel",
                                            "tracker", "path")]
    want = ([("lagrangian", q) for q in own + against] + [("pinocchio", q) for q in own]
            + [("mujoco", q) for q in own + against])
    task = sweep.run_closed_loop_task(cc, ("mujoco",), None, None)
    assert [(r["engine"], r["closed_loop_check"]) for r in task["rows"]] == want
    assert all(r["closed_loop_label"] == "cl-7" and r["horizon"] == pytest.approx(0.05)
               for r in task["rows"])


def _figure_data(svg: str) -> dict:
    """The figure's own record of what it draws (``<metadata class="cv-figure-data">``)."""
    import html
    import json
    import re

    (text,) = re.findall(r'<metadata class="cv-figure-data">(.*?)</metadata>', svg, re.S)
    return json.loads(html.unescape(text))


def test_the_figures_draw_each_models_data_on_its_axes():
    series = _figure_series()
    engines = {"pinocchio": {"kind": "exact"}, "mujoco": {"kind": "contact"}}
    (ax,) = _figure_data(figures.closed_loop_path_figure(series, engines, "pinocchio"))["axes"]
    assert (ax["xlabel"], ax["ylabel"]) == ("x (m)", "y (m)")
    assert [(ln["label"], ln["model"], ln["n"]) for ln in ax["lines"]] == [
        ("mujoco", "mujoco", 3), ("pinocchio (reference)", "pinocchio", 3), ("start", None, 1)]
    start = ax["lines"][2]
    assert start["marker"] == "o" and start["dash"] == "None" and start["color"] == "#777777"
    assert ax["xlim"][0] <= 0.0 and ax["xlim"][1] >= 0.25  # x from 0 to 0.25 m
    axes = _figure_data(figures.closed_loop_sensor_figure(series, engines, "pinocchio"))["axes"]
    assert [a["ylabel"] for a in axes] == ["accel z (m/s^2)", "gyro x (rad/s)", "gyro y (rad/s)",
                                           "gyro z (rad/s)"]
    assert [[ln["model"] for ln in a["lines"]] for a in axes] == [["mujoco", "pinocchio"]] * 4
    assert [ln["label"] for ln in axes[0]["lines"]] == ["mujoco", "pinocchio (reference)"]
    assert all(ln["label"].startswith("_") for a in axes[1:] for ln in a["lines"])
    lo, hi = axes[0]["ylim"]
    assert 0.0 < lo < 9.0 < hi  # accel z: 9 m/s^2 (x and y are 0 and 0.5)
    lo, hi = axes[1]["ylim"]
    assert 0.0 < lo < 0.1 and 0.2 < hi < 0.3  # gyro x: 0.1 to 0.2 rad/s (y and z are 0)
    assert all(a["ylim"][0] < 0.0 < a["ylim"][1] for a in axes[2:])
    axes = _figure_data(figures.closed_loop_difference_figure(series, engines, "pinocchio"))["axes"]
    assert [(a["ylabel"], a["yscale"]) for a in axes] == [("path diff. (m)", "log"),
                                                          ("accel diff. (m/s^2)", "log")]
    assert [[(ln["label"], ln["model"], ln["n"]) for ln in a["lines"]] for a in axes] == [
        [("mujoco", "mujoco", 3)], [("_child0", "mujoco", 3)]]
    assert axes[0]["ylim"][0] < 1e-16 and 0.05 < axes[0]["ylim"][1] < 0.5  # |dx| 0.05 m at most
    assert axes[1]["ylim"][0] < 1e-16 and 0.5 < axes[1]["ylim"][1] < 5.0  # |d accel x| 0.5


def test_the_path_figures_height_follows_the_paths_aspect_within_its_limits():
    import re

    def height(dx: float, dy: float) -> float:
        s = {"pinocchio": {"x": [0.0, dx], "y": [0.0, dy]}}
        svg = figures.closed_loop_path_figure(s, {"pinocchio": {}}, "pinocchio")
        return float(re.search(r'height="([0-9.]+)pt"', svg).group(1))

    flat, wide, square, tall, taller = (height(1.0, 0.0), height(1.0, 0.2), height(1.0, 1.0),
                                        height(1.0, 5.0), height(1.0, 50.0))
    assert flat == wide < square < tall == taller  # aspect clipped to [0.35, 1.3]
    # a point: both spans floored alike (a square); a vertical line: x floored at 5 % of y
    assert height(0.0, 0.0) == square and height(0.0, 1.0) == tall
    assert flat < height(1.0, 0.6) < square  # aspect 0.6: within the limits


def test_the_section_reads_channels_from_the_differences_and_defaults_what_is_missing():
    r = _section_results()
    line = r["closed_loop"]["scenarios"]["line"]
    line["models"]["mujoco"]["sensor_diff"] = {"gyro": 1e-9, "tracker": 2e-9}  # tracker unchecked
    del line["description"], line["not_run"], r["closed_loop"]["not_run"], r["params"]
    sec = report.closed_loop_section(r, ["a", "b", "c"])
    (s,) = sec["scenarios"]
    assert s["channels"] == ["gyro", "tracker", "accel"]
    assert s["channel_heads"] == ["gyro (rad/s)", "tracker (m)", "accel (m/s^2)"]
    assert [c["verdict"] for c in s["rows"][1]["sensors"]] == ["PASS", "NO CHECK", "PASS"]
    assert s["description"] == "" and s["not_run"] == [] and s["radius"] == "- m"
    assert sec["not_run"] == []
    caps = s["captions"]
    assert caps["path"] == ("Path of the shell's centre in the plane (pinocchio, mujoco), equal "
                            "scales; the reference pinocchio drawn over the others (where the "
                            "lines coincide at this scale, the table gives the differences).")
    assert caps["sensors"] == ("What the controller read: the accelerometer's z component and the "
                               "gyro's three components against time, every model overlaid (the "
                               "reference pinocchio on top); their differences are in the table.")
    assert caps["differences"] == (
        "Difference from the reference pinocchio against time, log scale, one line per model "
        "(mujoco): above, the horizontal distance |(x, y) - (x_ref, y_ref)| of the shell's centre "
        "(m); below, the largest of the accelerometer's three components' |difference| (m/s^2). "
        "Drawn from the stored series, at every 5th control tick, so a peak between them can be "
        "higher: the largest differences over every tick and their bounds are in the table. A "
        "difference below 1e-16 (an exact match: 0) is drawn at 1e-16.")


def test_the_figures_are_drawn_for_the_section_when_not_given():
    import html

    r = _section_results()
    for out in r["closed_loop"]["scenarios"].values():
        for e in out["models"].values():
            e["series"] = {**_figure_series()[("pinocchio" if e["sensor_diff"] is None
                                                else "mujoco")]}
    (s,) = report.PART.section(r, {"(closed loop other)": ["x"]})["scenarios"]
    labels = [html.unescape(str(s[k])).split('aria-label="', 1)[1][:40]
              for k in report.CLOSED_LOOP_FIGURES]
    assert labels == ["Closed loop: difference from the referen",
                      "Closed loop: path of the shell's centre ",
                      "Closed loop: accelerometer z in metres p"]
    jobs = report.closed_loop_jobs(r)
    assert all(args[1] is r["engines"] for _, args in jobs)
    assert all(args[1] is r["engines"] for _, args in report.PART.figures(r, {})["(closed loop line)"])


def test_the_section_of_scenarios_without_a_not_run_entry():
    r = _section_results()
    del r["closed_loop"]["not_run"]
    sec = report.closed_loop_section(r, ["a", "b", "c"])
    assert sec is not None and sec["not_run"] == [] and len(sec["scenarios"]) == 1


def test_the_sweep_parts_run_case_runs_the_case():
    cc = sweep.make_closed_loop_case(8, closed_loop="line", t_end=0.03)
    rows = sweep.PART.run_case(cc, ("mujoco",))
    assert [r["engine"] for r in rows if r["closed_loop_check"] == "closed_loop_completed"] == [
        "lagrangian", "pinocchio", "mujoco"]
    assert all(r["horizon"] == pytest.approx(0.03) for r in rows)
    assert sweep.PART.cases(2, 9) == sweep.make_closed_loop_cases(2, 9, 0)


def test_a_rows_measure_is_its_checks_and_its_severity_the_worst_cell():
    from crossval.checks.results import NEAR_FRACTION

    entry = {"tracking": {"speed_error_end": 0.002, "cross_track_max": 0.01},
             "sensor_diff": {"gyro": 1e-12}, "path_diff": 3e-9, "stopped": None}
    path_bound = _check("mujoco", "path", 0.0)["bound"]
    near = 0.5 * (1.0 + NEAR_FRACTION) * path_bound  # between the near fraction and the bound
    got = _row_checks("mujoco", {"tracking": (0.01, "cross_track_max"), "completed": (0.0, "x"),
                                 "path": (near, "path"), "gyro": (1e-12, "gyro")})
    row = report._cl_row("mujoco", entry, got, ["gyro"], "pinocchio")
    assert row["measure"] == "cross_track_max" and row["others"] == ["speed_error_end 0.002 R/s"]
    assert row["path"]["severity"] == "near" and row["severity"] == "near"
    assert row["path"]["value"] == f"{near:.2e}" and row["sensors"][0]["value"] == "1.00e-12"
    assert row["verdict"] == "PASS (4 checks)"
    unchecked = report._cl_row("mujoco", entry, {k: v for k, v in got.items() if k != "path"},
                               ["gyro"], "pinocchio")
    assert unchecked["path"]["value"] == "3.00e-09" and unchecked["path"]["verdict"] == "NO CHECK"


def test_the_stride_of_two_samples_off_zero():
    out = {"control_rate_hz": 100.0, "models": {"m": {"series": {"t": [1.0, 1.04]}}}}
    assert report._cl_stride(out) == "every 4th control tick"


def test_the_cases_controllers_take_the_gains_given():
    from crossval.closedloop.controllers import Gains

    gains = Gains(rate_hz=50.0)
    for kind, params in (("line", (("speed", 0.2), ("heading", 0.1))),
                         ("turn", (("speed", 0.2), ("heading", 0.1), ("turn", 0.5))),
                         ("stop", (("speed", 0.2), ("goal_direction", 0.0), ("goal_distance", 1.0))),
                         ("disturbance", (("speed", 0.2), ("heading", 0.0), ("pulse", 0.2),
                                          ("pulse_plus", 1), ("pulse_minus", 3)))):
        sc = sweep.ClosedLoopCase(1, kind, params, 2.0).scenario()
        assert sc.controller(gains).gains is gains and sc.controller(gains).rate_hz == 50.0
        assert sc.controller().rate_hz == Gains().rate_hz


def test_a_model_that_raises_is_its_error_row():
    """A speed of NaN: every model's controller refuses it (ParameterError), so each model has
    one error row naming it and its own wall time; nothing is compared."""
    cc = sweep.ClosedLoopCase(9, "line", (("speed", math.nan), ("heading", 0.0)), 0.05)
    rows = sweep.run_closed_loop_case(cc, ("mujoco",))
    assert [(r["engine"], r["status"], r["closed_loop_check"]) for r in rows] == [
        ("lagrangian", "error", ""), ("pinocchio", "error", ""), ("mujoco", "error", "")]
    assert all(r["message"] == "ParameterError: speed: nan must be a number >= 0" for r in rows)
    assert all(0.0 <= r["wall_s"] < 60.0 for r in rows)
    assert all(r["closed_loop_label"] == "cl-9" for r in rows)


def test_a_case_over_its_time_limit_stops_in_the_reference():
    """A 1-s case (hundreds of ms of work) under a 1-ms limit: the limit passes during the
    Lagrangian's run, and every model has one timeout row naming it."""
    cc = sweep.ClosedLoopCase(10, "line", (("speed", 0.2), ("heading", 0.0)), 1.0)
    rows = sweep.run_closed_loop_case(cc, ("mujoco",), timeout=1e-3)
    assert [(r["engine"], r["status"]) for r in rows] == [
        ("lagrangian", "timeout"), ("pinocchio", "timeout"), ("mujoco", "timeout")]
    assert all(r["message"] == "CaseTimeout: case over 0.001 s (in lagrangian)" for r in rows)
