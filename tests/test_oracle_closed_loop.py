"""The oracle's closed-loop checks: a log file from a real MuJoCo closed-loop run against the
exact reference (Pinocchio), planted errors, bad input, the CLI, a user's controller."""

from __future__ import annotations

import pytest

from crossval import cli
from crossval.errors import DataFileError, ParameterError
from crossval.families.closed_loop.oracle import COLUMNS
from crossval.oracle import check_closed_loop_file, check_controller, write_closed_loop_log

pytest.importorskip("mujoco")
pytest.importorskip("pinocchio")

CHANNEL_CHECKS = ("closed_loop:path", "closed_loop:encoder", "closed_loop:encoder_rate",
                  "closed_loop:gyro", "closed_loop:accel", "closed_loop:tracker")


@pytest.fixture(scope="module")
def mujoco_log(tmp_path_factory):
    from crossval.closedloop.scenarios import run_scenario
    from crossval.engines import get_engine
    from crossval.foundations.params import PAPER

    run = run_scenario("line", get_engine("mujoco", PAPER), PAPER, t_end=2.0)
    return write_closed_loop_log(run, tmp_path_factory.mktemp("cl") / "line.csv")


def _lines(path):
    return path.read_text().splitlines()


def _write(tmp_path, lines, name="bad.csv"):
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def _edit_column(lines, column, fn):
    header = lines[1].split(",")
    i = header.index(column)
    out = lines[:2]
    for line in lines[2:]:
        cells = line.split(",")
        cells[i] = repr(fn(float(cells[i])))
        out.append(",".join(cells))
    return out


def test_header_is_the_documented_one(mujoco_log):
    assert _lines(mujoco_log)[1] == ",".join(COLUMNS)
    assert COLUMNS[:4] == ("t", "x", "y", "z") and COLUMNS[-1] == "accel_z" and len(COLUMNS) == 18


def test_mujoco_log_passes_at_the_contact_tier_on_its_horizon(mujoco_log):
    r = check_closed_loop_file(mujoco_log, "line", tier="contact", t_end=2.0)
    assert r.passed, str(r)
    assert [c.name for c in r.checks] == ["closed_loop:completed", *CHANNEL_CHECKS]
    for name in CHANNEL_CHECKS:
        prof = r[name].details["profile"]
        assert prof["horizon_s"] == pytest.approx(2.0) and prof["n_samples"] == 200
        assert prof["grade"] in ("exact", "tight_contact"), (name, prof["grade"])
    assert r["closed_loop:path"].value < 1e-7
    assert not check_closed_loop_file(mujoco_log, "line", tier="exact", t_end=2.0).passed  # accel


def test_a_short_log_is_graded_on_its_ticks_but_incomplete(mujoco_log):
    r = check_closed_loop_file(mujoco_log, "line", tier="contact")
    assert [c.name for c in r.failed] == ["closed_loop:completed"]
    assert r["closed_loop:completed"].value == 400 and "incomplete" in r["closed_loop:completed"].note
    assert all(r[n].passed for n in CHANNEL_CHECKS)


def test_shifted_x_fails_the_path_and_tracker(mujoco_log, tmp_path):
    p = _write(tmp_path, _edit_column(_lines(mujoco_log), "x", lambda v: v + 0.01))
    r = check_closed_loop_file(p, "line", tier="contact", t_end=2.0)
    assert sorted(c.name for c in r.failed) == ["closed_loop:path", "closed_loop:tracker"]
    assert r["closed_loop:path"].value == pytest.approx(0.01, rel=1e-6)
    assert "column x" in r["closed_loop:path"].where
    assert "constant offset of 0.01 in column x" in r["closed_loop:path"].diagnosis


def test_swapped_gyro_columns_fail_the_gyro_only(mujoco_log, tmp_path):
    lines = _lines(mujoco_log)
    header = lines[1].split(",")
    i, j = header.index("gyro_x"), header.index("gyro_y")
    header[i], header[j] = header[j], header[i]
    p = _write(tmp_path, [lines[0], ",".join(header)] + lines[2:])
    r = check_closed_loop_file(p, "line", tier="contact", t_end=2.0)
    assert [c.name for c in r.failed] == ["closed_loop:gyro"]
    assert r["closed_loop:gyro"].diagnosis == "columns gyro_x and gyro_y swapped"


@pytest.mark.parametrize("edit, match", [
    (lambda ls: ls[:1] + [ls[1].replace(",gyro_z", ",gyroz")] + ls[2:],
     r"bad\.csv: row 2, column gyro_z: missing column .*unknown columns gyroz"),
    (lambda ls: ls[:1] + [ls[1].replace(",accel_z", "")] + [",".join(r.split(",")[:-1])
                                                             for r in ls[2:]],
     r"bad\.csv: row 2, column accel_z: missing column"),
    (lambda ls: ls[:4] + [ls[4].replace(ls[4].split(",")[5], "abc", 1)] + ls[5:],
     r"bad\.csv: row 5, column encoder2: 'abc' is not a number"),
    (lambda ls: ls[:4] + [ls[4].replace("0.03,", "0.035,", 1)] + ls[5:],
     r"bad\.csv: row 5, column t: t = 0.035 s is not the control tick t_3 = 0.03 s"),
    (lambda ls: ls[:5] + [",".join(ls[5].split(",")[:12] + ["nan"] + ls[5].split(",")[13:])]
     + ls[6:],
     r"bad\.csv: row 6, column gyro_x: nan \(NaN or infinity\)"),
    (lambda ls: ls[:1] + [ls[1].replace(",z,", ",x,")] + ls[2:],
     r"bad\.csv: row 2, column x: column named twice"),
    (lambda ls: ls[:3] + ls[4:], r"bad\.csv: row 4, column t: t = 0.03 s is not the control"),
    (lambda ls: ls[:3], r"bad\.csv: row 3, column t: 1 data rows"),
])
def test_bad_input_is_a_one_line_error(mujoco_log, tmp_path, edit, match):
    p = _write(tmp_path, edit(_lines(mujoco_log)))
    with pytest.raises(DataFileError, match=match) as info:
        check_closed_loop_file(p, "line")
    assert "\n" not in str(info.value)


def test_missing_file_unknown_scenario_and_tier(mujoco_log, tmp_path):
    with pytest.raises(DataFileError, match=r"nope\.csv: cannot read the file \(No such file or directory\)"):
        check_closed_loop_file(tmp_path / "nope.csv", "line")
    with pytest.raises(ParameterError, match=r"line\.csv: closed-loop scenario: unknown 'zig'"):
        check_closed_loop_file(mujoco_log, "zig")
    with pytest.raises(ParameterError, match="tier 'loose'"):
        check_closed_loop_file(mujoco_log, "line", tier="loose")
    with pytest.raises(DataFileError, match="scenario=line, checked as stop"):
        check_closed_loop_file(mujoco_log, "stop")


def test_cli_exit_codes(mujoco_log, tmp_path, capsys):
    argv = ["check", "closed-loop", str(mujoco_log), "--scenario", "line", "--tier", "contact"]
    assert cli.main(argv + ["--t-end", "2"]) == 0
    assert "7 passed, 0 failed" in capsys.readouterr().out
    assert cli.main(argv) == 1
    assert "FAIL closed_loop:completed" in capsys.readouterr().out
    assert cli.main(["check", "closed-loop", str(tmp_path / "x.csv"), "--scenario", "line"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("crossval: ") and err.count("\n") == 1


def test_check_controller_runs_a_users_controller_on_every_model():
    out = check_controller(lambda sc: sc.controller(), "line", engines=["mujoco"], t_end=1.0)
    assert set(out["models"]) == {"lagrangian", "pinocchio", "mujoco"}
    assert out["models"]["pinocchio"]["sensor_diff"] is None
    assert out["models"]["mujoco"]["path_diff"] < 1e-6
    assert set(out["models"]["mujoco"]["sensor_diff"]) == {
        "encoder", "encoder_rate", "gyro", "accel", "tracker"}
    assert "cross_track_max" in out["models"]["lagrangian"]["tracking"]
    with pytest.raises(ParameterError, match="not a controller"):
        check_controller(lambda sc: object(), "line", engines=[], t_end=1.0)
