"""``crossval compare OLD NEW`` (crossval/studies/compare.py) against small hand-made results
files: a results.json of three checks and a short series, a sweep's rows file of three rows.

Each test changes one thing in a copy and asserts the exit status and the line naming it: a
value changed in its last bit (np.nextafter), a check missing, a bound changed, a pass turned
into a fail, a series entry, a row value; ignored fields changed (exit 0); malformed files (exit
2, one line naming the file); folders as arguments.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from crossval import cli
from crossval.studies import compare

NEXT = float(np.nextafter(1.5e-9, 1.0))  # 1.5e-9 changed in its last bit


def _results() -> dict:
    """A results.json with every kind of value: three checks (one NaN), nested series, the
    ignored provenance and timings, a dict keyed by absolute paths."""
    def check(engine, quantity, where, value, bound, passed):
        return {"area": "trajectory", "quantity": quantity, "engine": engine, "where": where,
                "value": value, "bound": bound, "reason": "why", "expect_above": False,
                "details": {"t_max": 0.25, "problems": {f"/checkout/models/{engine}.xml": []}},
                "passed": passed, "severity": "pass" if passed else "fail",
                "message": f"{quantity} ({engine})"}

    return {
        "schema_version": "1.1", "created": "2026-01-01T00:00:00+00:00",
        "versions": {"crossval": "0.1.0", "numpy": "2.0"}, "machine": {"cpu_count": 2},
        "options": {"seed": 20161, "quick": True},
        "checks": [check("pinocchio", "trajectory_state", "paper_free, 0-1 s", 1.5e-9, 1e-7, True),
                   check("mujoco", "contact_path", "paper_free, 0-1 s", 2.0e-6, 1e-5, True),
                   check("drake", "slip", "paper_free, 0-1 s", "nan", 1e-4, False)],
        "scenarios": {"paper_free": {"series": {"mujoco": {"t": [0.0, 0.5, 1.0],
                                                           "q": [[0.0, 1.0], [0.5, 1.5]],
                                                           "wall_time_s": 1.25}},
                                     "wall_time_s": 2.5}},
        "table1": {"meta": {"numpy": "2.0", "seed": 7}},
        "timings_s": {"total": 12.0},
    }


ROWS_HEADER = "case,seed,engine,closed_loop_check,status,contact_path,bound_contact_path,wall_s"
ROWS = ["0,8058687609342330725,mujoco,,pass,2e-06,1e-05,0.25",
        "0,8058687609342330725,drake,,fail,nan,1e-05,0.5",
        "1,202,mujoco,closed_loop_path,pass,1.5e-09,5e-09,0.75"]


def _write(path, doc) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1) if isinstance(doc, dict) else doc)
    return str(path)


def _rows(path, rows=ROWS, header=ROWS_HEADER) -> str:
    return _write(path, "\n".join([header, *rows]) + "\n")


def _compare(capsys, old, new) -> tuple[int, str, str]:
    code = cli.main(["compare", str(old), str(new)])
    out = capsys.readouterr()
    return code, out.out, out.err


def _changed(tmp_path, edit) -> tuple[str, str]:
    """(old, new) results.json files, new = old after ``edit(doc)``."""
    doc = _results()
    new = copy.deepcopy(doc)
    edit(new)
    return _write(tmp_path / "old" / "results.json", doc), _write(tmp_path / "new" /
                                                                  "results.json", new)


def test_identical_results_exit_0_and_say_what_was_compared(tmp_path, capsys):
    old, new = _changed(tmp_path, lambda d: None)
    code, out, err = _compare(capsys, old, new)
    assert code == 0 and err == ""
    assert "results.json: identical (3 checks, " in out
    assert "not compared: timings, dates, versions and provenance" in out


def test_a_value_changed_in_its_last_bit_is_named(tmp_path, capsys):
    old, new = _changed(tmp_path, lambda d: d["checks"][0].update(value=NEXT))
    code, out, _ = _compare(capsys, old, new)
    assert code == 1
    assert (f"check (pinocchio, trajectory_state, paper_free, 0-1 s): value 1.5e-09 -> "
            f"{NEXT!r}") in out
    assert "1 difference " in out  # that check only: the others and the rest are the same


def test_nan_equals_nan_and_minus_zero_differs_from_zero():
    assert compare.same(math.nan, "nan") and compare.same("nan", float("nan"))
    assert not compare.same(0.0, -0.0)
    assert compare.same(1, 1.0) and not compare.same(1.0, NEXT)
    assert compare.same(8058687609342330725, 8058687609342330725)
    assert not compare.same(8058687609342330725, 8058687609342330724)  # the same double
    assert not compare.same(True, 1) and not compare.same("1", 1)


def test_a_missing_check_is_named(tmp_path, capsys):
    old, new = _changed(tmp_path, lambda d: d["checks"].pop(1))
    code, out, _ = _compare(capsys, old, new)
    assert code == 1
    assert ("check only in OLD (mujoco, contact_path, paper_free, 0-1 s): value 2e-06, bound "
            "1e-05, passed true") in out
    code, out, _ = _compare(capsys, new, old)
    assert code == 1 and "check only in NEW (mujoco, contact_path, paper_free, 0-1 s)" in out


def test_a_changed_bound_is_named(tmp_path, capsys):
    old, new = _changed(tmp_path, lambda d: d["checks"][1].update(bound=2e-5))
    code, out, _ = _compare(capsys, old, new)
    assert code == 1
    assert "check (mujoco, contact_path, paper_free, 0-1 s): bound 1e-05 -> 2e-05" in out


def test_a_changed_verdict_is_named(tmp_path, capsys):
    old, new = _changed(tmp_path, lambda d: d["checks"][2].update(passed=True))
    code, out, _ = _compare(capsys, old, new)
    assert code == 1 and "check (drake, slip, paper_free, 0-1 s): passed false -> true" in out


def test_other_values_are_compared_too_with_positions_folded(tmp_path, capsys):
    def edit(d):
        d["scenarios"]["paper_free"]["series"]["mujoco"]["q"][1][0] = float(np.nextafter(0.5, 1))
        d["checks"][1]["details"]["t_max"] = 0.5
        d["options"]["seed"] = 1

    code, out, _ = _compare(capsys, *_changed(tmp_path, edit))
    assert code == 1
    assert ("scenarios.paper_free.series.mujoco.q[][]: 1 of 4 differ; first at [1][0]: 0.5 -> "
            "0.5000000000000001; largest |difference| 1.11e-16") in out
    assert ("checks.(mujoco, contact_path, paper_free, 0-1 s).details.t_max: 0.25 -> 0.5"
            in out)
    assert "options.seed: 20161 -> 1" in out


def test_entries_in_one_file_only_are_named(tmp_path, capsys):
    def edit(d):
        d["scenarios"]["paper_free"]["series"]["mujoco"]["t"].append(1.5)
        del d["table1"]

    code, out, _ = _compare(capsys, *_changed(tmp_path, edit))
    assert code == 1
    assert "only in NEW: scenarios.paper_free.series.mujoco.t[3:] (1 value)" in out
    assert "only in OLD: table1 (1 value)" in out  # its numpy version is not compared


def test_timings_dates_versions_and_provenance_are_not_compared(tmp_path, capsys):
    def edit(d):
        d["created"] = "2027-02-02T00:00:00+00:00"
        d["versions"]["numpy"] = d["table1"]["meta"]["numpy"] = "2.4"
        d["machine"]["cpu_count"] = 64
        d["timings_s"]["total"] = 99.0
        d["scenarios"]["paper_free"]["wall_time_s"] = 3.0
        d["scenarios"]["paper_free"]["series"]["mujoco"]["wall_time_s"] = 0.5
        for c in d["checks"]:  # another checkout's location
            c["details"]["problems"] = {f"/elsewhere/x/models/{c['engine']}.xml": []}

    code, out, _ = _compare(capsys, *_changed(tmp_path, edit))
    assert code == 0, out


def test_sweep_rows_compared_value_by_value(tmp_path, capsys):
    old = _rows(tmp_path / "old.csv")
    changed = [ROWS[0], ROWS[1], ROWS[2].replace("1.5e-09", repr(NEXT))]
    code, out, _ = _compare(capsys, old, _rows(tmp_path / "new.csv", changed))
    assert code == 1
    assert (f"row case 1, seed 202, engine mujoco, closed_loop_check closed_loop_path: "
            f"contact_path 1.5e-09 -> {NEXT!r}") in out
    code, out, _ = _compare(capsys, old, _rows(tmp_path / "missing.csv", ROWS[:2]))
    assert code == 1
    assert ("row case 1, seed 202, engine mujoco, closed_loop_check closed_loop_path only in "
            "OLD: status pass") in out
    walls = [r.rsplit(",", 1)[0] + ",9.0" for r in ROWS]  # every wall time, reordered rows
    code, out, _ = _compare(capsys, old, _rows(tmp_path / "walls.csv", walls[::-1]))
    assert code == 0 and "sweep_results.csv: identical (3 rows compared)" in out


def test_a_column_in_one_file_only_is_named(tmp_path, capsys):
    new = _rows(tmp_path / "new.csv", [r + ",1" for r in ROWS], ROWS_HEADER + ",spin")
    code, out, _ = _compare(capsys, _rows(tmp_path / "old.csv"), new)
    assert code == 1 and "column only in NEW: spin" in out


@pytest.mark.parametrize("name, text, message", [
    ("results.json", '{"checks": [', "results.json: not JSON (Expecting value at line 1)"),
    ("results.json", '{"checks": [{"engine": "e", "quantity": "q", "value": 1, "bound": 1, '
                     '"passed": true}]}', "results.json: check 0 has no 'where'"),
    ("results.json", '{"checks": 3}', "results.json: not a results.json: no list of checks"),
    ("results.json", "[1, 2]", "results.json: neither a results.json (no 'checks') nor"),
    ("sweep_results.csv", "", "sweep_results.csv: empty (no header row)"),
    ("sweep_results.csv", "case,engine\n0,mujoco,extra\n",
     "sweep_results.csv: row 2 has 3 cells, the header 2"),
    ("sweep_results.csv", "a,b\n1,2\n",
     "sweep_results.csv: not a sweep's rows file: no column 'case'"),
])
def test_a_malformed_file_is_one_line_naming_it_and_status_2(tmp_path, capsys, name, text,
                                                             message):
    bad = _write(tmp_path / "bad" / name, text)
    good = (_write(tmp_path / "good" / name, _results()) if name.endswith(".json")
            else _rows(tmp_path / "good" / name))
    for old, new in ((bad, good), (good, bad)):
        code, out, err = _compare(capsys, old, new)
        assert code == 2 and out == ""
        assert err.count("\n") == 1 and err.startswith(f"crossval: {bad}"), err
        assert message in err, err


def test_unreadable_arguments_are_one_line_and_status_2(tmp_path, capsys):
    good = _write(tmp_path / "good" / "results.json", _results())
    rows = _rows(tmp_path / "sweep" / "sweep_results.csv")
    (tmp_path / "empty").mkdir()
    cases = [(tmp_path / "nothing.json", "nothing.json: no such file or folder"),
             (tmp_path / "empty", "empty: holds none of results.json, sweep_results.csv"),
             (rows, "sweep_results.csv: a sweep_results.csv, and"),
             (tmp_path / "sweep", "sweep: holds no results.json to compare with")]
    for new, message in cases:
        code, out, err = _compare(capsys, good, new)
        assert code == 2 and err.count("\n") == 1 and message in err, err


def test_folders_compare_the_files_they_hold(tmp_path, capsys):
    for side in ("old", "new"):
        _write(tmp_path / side / "results.json", _results())
        _rows(tmp_path / side / "sweep_results.csv")
    code, out, _ = _compare(capsys, tmp_path / "old", tmp_path / "new")
    assert code == 0
    assert "results.json: identical" in out and "sweep_results.csv: identical" in out
    code, out, _ = _compare(capsys, tmp_path / "old" / "results.json", tmp_path / "new")
    assert code == 0 and "sweep_results.csv" not in out  # a file against its folder's twin
    _rows(tmp_path / "new" / "sweep_results.csv", ROWS[:2])
    (tmp_path / "new" / "results.json").unlink()
    code, out, _ = _compare(capsys, tmp_path / "old", tmp_path / "new")
    assert code == 1
    assert f"only in OLD: {tmp_path / 'old' / 'results.json'}" in out
    assert "sweep_results.csv: 1 difference (2 rows compared)" in out


def test_the_file_names_are_the_sweeps_own():
    from crossval.studies.sweep import summary

    assert (compare.ROWS_NAME, compare.SUMMARY_NAME) == (summary.CSV_NAME, summary.JSON_NAME)


def test_help_lists_what_is_not_compared(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["compare", "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "Not compared: timings, dates, versions and provenance" in text
    assert "created, date, execution, machine, timings_s, versions, wall_s, wall_time_s" in text


def test_findings_are_named_by_id_whatever_their_order(tmp_path, capsys):
    """The findings' order is the report's layout: the same findings in another order are
    identical; a changed verdict is named by the finding's id."""
    findings = [{"id": "eq22_24", "verdict": "confirmed", "evidence": "2.0"},
                {"id": "table1", "verdict": "4 of 15 cells", "evidence": "x"}]

    def reordered(d):
        d["findings"] = findings[::-1]

    doc = _results()
    doc["findings"] = findings
    old = _write(tmp_path / "old" / "results.json", doc)
    new_doc = copy.deepcopy(doc)
    reordered(new_doc)
    new = _write(tmp_path / "new" / "results.json", new_doc)
    code, out, _ = _compare(capsys, old, new)
    assert code == 0 and "identical" in out
    new_doc["findings"][0]["verdict"] = "5 of 15 cells"
    _write(tmp_path / "new" / "results.json", new_doc)
    code, out, _ = _compare(capsys, old, new)
    assert code == 1 and "findings.table1.verdict" in out and "'4 of 15 cells' -> '5 of 15 cells'" in out
