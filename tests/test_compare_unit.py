"""The parts of ``crossval compare`` (crossval/studies/compare.py) one at a time, against values
written out by hand: how a JSON or CSV value is read as a double and printed, how two trees are
walked and their differences folded and counted, how checks and rows are named, and every line
the command prints for a malformed file, an unreadable one or a pair of folders.

Each expected line is the module's documented format spelled out in full, so a changed word,
count, separator or side (OLD/NEW) fails.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys

import pytest

from crossval.errors import DataFileError
from crossval.studies import compare as cmp

TINY = 5e-324  # the smallest subnormal: the last bit of 0.0


# -- values ---------------------------------------------------------------------------------
def test_as_double_reads_numbers_and_the_non_finite_names_only():
    assert cmp.as_double(True) is None and cmp.as_double(False) is None
    assert cmp.as_double(3) == 3.0 and type(cmp.as_double(3)) is float
    assert cmp.as_double(10 ** 400) is None  # no double stands for it
    assert cmp.as_double(-2.5) == -2.5
    assert cmp.as_double("inf") == math.inf and cmp.as_double("-inf") == -math.inf
    assert math.isnan(cmp.as_double("nan"))
    for other in ("1.0", "Infinity", "NaN", None, [1.0], {"a": 1}):
        assert cmp.as_double(other) is None, other


def test_same_is_bit_for_bit_on_doubles_and_exact_on_integers():
    assert cmp.same(math.nan, math.nan) and cmp.same("nan", math.nan)
    assert not cmp.same(math.nan, 1.0) and not cmp.same(1.0, math.nan)
    assert not cmp.same(0.0, TINY) and not cmp.same(TINY, 0.0)
    assert cmp.same(TINY, TINY) and cmp.same(-0.0, -0.0)
    assert not cmp.same(-0.0, 0.0)
    assert cmp.same(2, 2.0) and cmp.same(2.0, 2)
    assert cmp.same(2 ** 53 + 1, 2 ** 53 + 1)
    assert not cmp.same(2 ** 53 + 1, 2 ** 53)  # one double, two integers
    assert not cmp.same(2, 3)
    assert cmp.same(True, True) and not cmp.same(True, False)
    assert not cmp.same(True, 1) and not cmp.same(1, True) and not cmp.same(1.0, True)
    assert not cmp.same(False, 0) and not cmp.same(0, False)
    assert cmp.same("inf", math.inf) and not cmp.same("inf", "-inf")
    assert cmp.same("a", "a") and not cmp.same("a", "b")
    assert cmp.same(None, None) and not cmp.same(None, 0)
    assert cmp.same([1, 2], [1, 2]) and not cmp.same([1, 2], (1, 2))
    assert not cmp.same({"a": 1}, {"a": 2})


def test_show_prints_the_last_bit_and_cuts_long_values_at_80_characters():
    assert cmp.show(0.1 + 0.2) == "0.30000000000000004"
    assert cmp.show(1e-300) == "1e-300"
    assert cmp.show("abc") == "'abc'"
    assert cmp.show("inf") == "inf" and cmp.show("nan") == "nan" and cmp.show("-inf") == "-inf"
    assert cmp.show("x" * 80) == "'" + "x" * 80 + "'"
    assert cmp.show("x" * 81) == "'" + "x" * 77 + "'..."
    assert cmp.show(True) == "true" and cmp.show(False) == "false" and cmp.show(None) == "null"
    assert cmp.show({"a": [1, 2]}) == '{"a": [1, 2]}'
    assert cmp.show(12) == "12"
    text = json.dumps(list(range(30)))  # 110 characters
    assert cmp.show(list(range(30))) == text[:77] + "..."
    exact = [1] * 25 + [123]  # "[1, 1, ..., 123]": 80 characters
    assert len(json.dumps(exact)) == 80 and cmp.show(exact) == json.dumps(exact)
    longer = [1] * 25 + [1234]  # 81 characters
    assert cmp.show(longer) == json.dumps(longer)[:77] + "..."


def test_difference_is_the_absolute_gap_of_two_finite_numbers():
    assert cmp._difference(1, 3.5) == 2.5 and cmp._difference(3.5, 1) == 2.5
    assert cmp._difference("nan", 1.0) is None and cmp._difference(1.0, "inf") is None
    assert cmp._difference(math.inf, 1.0) is None and cmp._difference(1.0, math.nan) is None
    assert cmp._difference("a", 1.0) is None and cmp._difference(1.0, "a") is None


# -- the lines of one comparison ------------------------------------------------------------
def test_comparison_counts_and_lines():
    c = cmp.Comparison("f.json")
    assert c.lines() == ["f.json: identical (nothing compared)"]
    c.count("checks")
    c.count("checks", 2)
    c.count("rows", 5)
    assert c.compared == {"checks": 3, "rows": 5}
    assert c.lines() == ["f.json: identical (3 checks, 5 rows compared)"]
    c.differences.append("one")
    assert c.lines() == ["f.json: 1 difference (3 checks, 5 rows compared)", "  one"]
    c.differences.append("two")
    assert c.lines() == ["f.json: 2 differences (3 checks, 5 rows compared)", "  one", "  two"]


def test_path_text_and_pattern():
    assert cmp._path_text(()) == "(top)"
    assert cmp._path_text(("a",)) == "a"
    assert cmp._path_text(("a", "b", 3, None, slice(2, None), "c")) == "a.b[3][][2:].c"
    assert cmp._path_text((0, "x")) == "[0].x"
    assert cmp._pattern(("a", 3, slice(1, None), "b", None)) == ("a", None, None, "b", None)


def test_absolute_path_keys_are_made_relative_to_their_common_folder():
    d = {"/co/models/urdf/a.urdf": 1, "/co/models/mjcf/b.xml": 2}
    assert cmp._relative_keys(d) == {"urdf/a.urdf": 1, "mjcf/b.xml": 2}
    assert cmp._relative_keys({"/co/models/a.urdf": 1}) == {"a.urdf": 1}
    for kept in ({}, {"/co/a": 1, "b": 2}, {1: 2}, {"a/b": 1}):
        assert cmp._relative_keys(kept) is kept


def test_kept_drops_ignored_keys_everywhere_and_ignored_places_only_there():
    d = {"created": 1, "versions": 2, "execution": 3, "wall_s": 4, "numpy": 5, "seed": 6}
    assert cmp._kept(d, ()) == {"numpy": 5, "seed": 6}
    assert cmp._kept(d, ("table1", "meta")) == {"seed": 6}
    assert cmp._kept({"numpy": 1}, ("table1",)) == {"numpy": 1}
    assert cmp._kept({"/x/y/a": 1}, ()) == {"a": 1}


def test_size_counts_the_values_compared():
    assert cmp._size(3) == 1 and cmp._size({}) == 1 and cmp._size([]) == 1
    assert cmp._size({"a": 1, "b": [1, 2, []], "c": {}}) == 5
    assert cmp._size({"a": 1, "timings_s": {"x": 1, "y": 2}}) == 1
    assert cmp._size([{"a": 1, "b": 2}, 3]) == 3
    assert cmp._size({"meta": {"numpy": "2", "seed": 7, "python": "3"}}, ("table1",)) == 1
    assert cmp._size({"table1": {"meta": {"numpy": "2", "seed": 7}}}) == 1


def test_walk_pairs_the_common_places_and_lists_the_rest():
    w = cmp._Walk()
    w.walk({"b": 1, "a": {"x": [1, 2, 3]}, "o": 5, "created": 0},
           {"a": {"x": [1, 9]}, "b": 2, "n": {"p": 1, "q": 2}, "created": 1})
    assert w.pairs == [(("b",), 1, 2), (("a", "x", 0), 1, 1), (("a", "x", 1), 2, 9)]
    assert w.only == [("OLD", ("a", "x", slice(2, None)), 1), ("OLD", ("o",), 1),
                      ("NEW", ("n",), 2)]
    w = cmp._Walk()
    w.walk({}, {"x": 1})
    assert w.pairs == [] and w.only == [("NEW", ("x",), 1)]
    w = cmp._Walk()
    w.walk([], [4, [5, 6]], ("r",))
    assert w.pairs == [] and w.only == [("NEW", ("r", slice(0, None)), 3)]
    w = cmp._Walk()
    w.walk({}, {}, ("e",))
    w.walk([], [], ("f",))
    w.walk({"a": 1}, [1], ("g",))
    assert w.pairs == [(("e",), {}, {}), (("f",), [], []), (("g",), {"a": 1}, [1])]
    assert w.only == []


def _tree_lines(old, new, root=()) -> tuple[list[str], dict]:
    c = cmp.Comparison("t")
    cmp.compare_trees(old, new, c, root)
    return c.differences, c.compared


def test_compare_trees_folds_positions_and_names_the_largest_difference():
    old = {"s": {"q": [[0.0, 1.0], [2.0, 3.0]], "k": "a"}, "n": 1}
    new = {"s": {"q": [[0.0, 1.5], [2.0, 0.0]], "k": "b"}, "n": 1}
    lines, compared = _tree_lines(old, new)
    assert compared == {"other values": 6}
    assert lines == ["s.q[][]: 2 of 4 differ; first at [0][1]: 1.0 -> 1.5; largest |difference| 3",
                     "s.k: 'a' -> 'b'"]
    lines, _ = _tree_lines({"q": ["a", 1.0]}, {"q": ["b", "nan"]})
    assert lines == ["q[]: 2 of 2 differ; first at [0]: 'a' -> 'b'"]
    lines, _ = _tree_lines({"q": [1.0, 2.0]}, {"q": [1.0, 2.0]})
    assert lines == []


def test_compare_trees_groups_the_parts_in_one_file_only():
    old = {"r": [{"a": 1}, {"a": 2, "x": [1, 2]}, {"a": 3, "x": {"y": 1}}], "o": 1}
    new = {"r": [{"a": 1}, {"a": 2}, {"a": 3}], "n": {"p": 1}}
    lines, compared = _tree_lines(old, new)
    assert compared == {"other values": 3}
    assert lines == ["only in OLD: r[].x at 2 places, first r[1].x (3 values)",
                     "only in OLD: o (1 value)", "only in NEW: n (1 value)"]
    lines, _ = _tree_lines({"r": [1]}, {"r": [1, 2, 3]}, ("top",))
    assert lines == ["only in NEW: top.r[1:] (2 values)"]


# -- results.json ---------------------------------------------------------------------------
def _check(engine="e", quantity="q", where="w", value=1.0, bound=2.0, passed=True, **extra):
    return {"engine": engine, "quantity": quantity, "where": where, "value": value,
            "bound": bound, "passed": passed, **extra}


def test_keyed_numbers_repeated_names():
    items = [{"n": "a"}, {"n": "b"}, {"n": "a"}, {"n": "a"}]
    keyed = cmp._keyed(items, lambda x: x["n"])
    assert list(keyed) == ["a", "b", "a #2", "a #3"]
    assert [keyed[k] is items[i] for i, k in enumerate(keyed)] == [True] * 4


@pytest.mark.parametrize("check, field", [
    ("not a dict", "engine"), ({}, "engine"),
    ({"engine": "e"}, "quantity"), ({"engine": "e", "quantity": "q"}, "where"),
    ({"engine": "e", "quantity": "q", "where": "w"}, "value"),
    ({"engine": "e", "quantity": "q", "where": "w", "value": 1}, "bound"),
    ({"engine": "e", "quantity": "q", "where": "w", "value": 1, "bound": 1}, "passed"),
])
def test_a_check_without_a_field_names_the_first_missing_one(tmp_path, check, field):
    with pytest.raises(DataFileError) as exc:
        cmp._checks({"checks": [_check(), check]}, tmp_path / "r.json")
    assert str(exc.value) == f"{tmp_path / 'r.json'}: check 1 has no {field!r}"


def test_checks_are_named_by_engine_quantity_and_where(tmp_path):
    a, b = _check(), _check(quantity="p")
    assert cmp._checks({"checks": [a, b, a]}, tmp_path) == {
        "(e, q, w)": a, "(e, p, w)": b, "(e, q, w) #2": a}
    for doc in ({}, {"checks": {"a": 1}}):
        with pytest.raises(DataFileError) as exc:
            cmp._checks(doc, tmp_path / "r.json")
        assert str(exc.value) == f"{tmp_path / 'r.json'}: not a results.json: no list of checks"


def test_check_line_names_each_changed_field_in_order():
    old = _check(expect_above=False)
    new = _check(value=1.5, bound="inf", expect_above=True, passed=False)
    assert cmp._check_line("C", old, new) == (
        "check C: value 1.0 -> 1.5; bound 2.0 -> inf; expect_above false -> true; "
        "passed true -> false")
    assert cmp._check_line("C", old, dict(old, severity="fail", message="m")) is None
    assert cmp._check_line("C", _check(), _check(expect_above=False)) == (
        "check C: expect_above null -> false")


def test_compare_results_names_checks_then_their_other_fields_then_the_rest(tmp_path):
    old = {"checks": [_check(details={"t": 1}, severity="pass", message="a", reason="r"),
                      _check(engine="x", value=3.0), _check(engine="y")],
           "findings": [{"id": "f1", "v": 1}, {"v": 2}], "top": 1}
    new = {"checks": [_check(details={"t": 2}, severity="fail", message="b", reason="r"),
                      _check(engine="y", passed=False), _check(engine="z", bound=5.0)],
           "findings": [{"v": 3}, {"id": "f1", "v": 1}], "top": 2}
    c = cmp.Comparison("results.json")
    cmp.compare_results(old, new, (tmp_path / "a", tmp_path / "b"), c)
    assert c.compared == {"checks": 2, "other values": 7}  # 3 in the checks, 4 elsewhere
    assert c.differences == [
        "check only in OLD (x, q, w): value 3.0, bound 2.0, passed true",
        "check (y, q, w): passed true -> false",
        "check only in NEW (z, q, w): value 1.0, bound 5.0, passed true",
        "checks.(e, q, w).details.t: 1 -> 2",
        "findings.?.v: 2 -> 3",
        "top: 1 -> 2"]


def test_compare_results_names_the_file_whose_checks_are_malformed(tmp_path):
    good, bad = {"checks": [_check()]}, {"checks": [_check(), {"engine": "e"}]}
    paths = (tmp_path / "old.json", tmp_path / "new.json")
    for old, new, named in ((bad, good, paths[0]), (good, bad, paths[1])):
        with pytest.raises(DataFileError) as exc:
            cmp.compare_results(old, new, paths, cmp.Comparison("results.json"))
        assert str(exc.value) == f"{named}: check 1 has no 'quantity'"


def test_by_id_keys_the_findings_and_leaves_the_checks_out():
    doc = {"checks": [1], "findings": [{"id": 7}, {"x": 1}], "a": 2}
    assert cmp._by_id(doc) == {"findings": {"7": {"id": 7}, "?": {"x": 1}}, "a": 2}
    assert cmp._by_id({"findings": "none"}) == {"findings": "none"}
    assert doc["findings"] == [{"id": 7}, {"x": 1}]  # the document itself is unchanged


# -- sweep rows -----------------------------------------------------------------------------
def test_cell_reads_integers_then_doubles_then_text():
    assert cmp._cell("12") == 12 and type(cmp._cell("12")) is int
    assert cmp._cell("8058687609342330725") == 8058687609342330725
    assert cmp._cell("1e3") == 1000.0 and type(cmp._cell("1e3")) is float
    assert math.isnan(cmp._cell("nan"))
    assert cmp._cell("pass") == "pass" and cmp._cell("") == ""


def test_row_name_leaves_out_empty_and_nan_keys():
    assert cmp._row_name({"case": "0", "seed": "5", "engine": "mujoco",
                          "closed_loop_check": "p", "x": "1"}) == (
        "row case 0, seed 5, engine mujoco, closed_loop_check p")
    assert cmp._row_name({"case": "3", "seed": "nan", "engine": "",
                          "closed_loop_check": None}) == "row case 3"
    assert cmp._row_name({"engine": "d"}) == "row engine d"


def test_compare_rows_names_columns_rows_and_values():
    old_cols = ["case", "engine", "status", "a", "wall_s", "gone"]
    new_cols = ["case", "engine", "status", "new", "a", "wall_s"]
    old = [{"case": "0", "engine": "m", "status": "pass", "a": "1", "wall_s": "1", "gone": "x"},
           {"case": "1", "engine": "m", "status": "fail", "a": "2", "wall_s": "1", "gone": "x"}]
    new = [{"case": "2", "engine": "m", "status": "error", "new": "5", "a": "1", "wall_s": "2"},
           {"case": "0", "engine": "m", "status": "pass", "new": "5", "a": "1.0",
            "wall_s": "9"}]
    c = cmp.Comparison("rows")
    cmp.compare_rows((old_cols, old), (new_cols, new), c)
    assert c.compared == {"rows": 1}
    assert c.differences == ["column only in OLD: gone", "column only in NEW: new",
                             "row case 1, engine m only in OLD: status fail",
                             "row case 2, engine m only in NEW: status error"]
    new[1]["a"], new[1]["status"] = "1.5", "fail"
    c = cmp.Comparison("rows")
    cmp.compare_rows((old_cols, old[:1]), (new_cols, new[1:]), c)
    assert c.differences == ["column only in OLD: gone", "column only in NEW: new",
                             "row case 0, engine m: status 'pass' -> 'fail'",
                             "row case 0, engine m: a 1 -> 1.5"]


# -- files ----------------------------------------------------------------------------------
def _error(fn, *args) -> str:
    with pytest.raises(DataFileError) as exc:
        fn(*args)
    return str(exc.value)


def test_text_names_why_a_file_cannot_be_read(tmp_path):
    (tmp_path / "bin.json").write_bytes(b"\xff\xfe\x00")
    assert _error(cmp._text, tmp_path / "no.json") == f"{tmp_path / 'no.json'}: no such file or folder"
    assert _error(cmp._text, tmp_path / "bin.json") == (
        f"{tmp_path / 'bin.json'}: not a text file (not UTF-8)")
    assert _error(cmp._text, tmp_path) == f"{tmp_path}: cannot be read (Is a directory)"
    (tmp_path / "u.json").write_bytes("{\"\u00e9\": 1}".encode())
    assert cmp._text(tmp_path / "u.json") == "{\"\u00e9\": 1}"


def test_files_are_read_as_utf8_whatever_the_locale(tmp_path):
    """The files crossval writes are UTF-8: read in an ASCII locale (a child process under
    LC_ALL=C without Python's UTF-8 mode) a non-ASCII text still reads as written."""
    path = tmp_path / "u.json"
    path.write_bytes("{\"\u00e9\": 1}".encode())
    assert cmp._text(path) == "{\"\u00e9\": 1}"
    env = {**os.environ, "LC_ALL": "C", "LANG": "C", "PYTHONUTF8": "0",
           "PYTHONCOERCECLOCALE": "0"}
    code = ("import locale, pathlib, sys; from crossval.studies.compare import _text; "
            "print(locale.getpreferredencoding(False)); print(ascii(_text(pathlib.Path("
            "sys.argv[1]))))")
    done = subprocess.run([sys.executable, "-c", code, str(path)], env=env, cwd=os.getcwd(),
                          capture_output=True, text=True, timeout=60)
    encoding, text = done.stdout.splitlines()[:2] if done.returncode == 0 else (None, done.stderr)
    if encoding is not None and encoding.lower().replace("-", "") == "utf8":
        pytest.skip("this platform's C locale is UTF-8")
    assert text == ascii("{\"\u00e9\": 1}"), text


def test_read_rows_reads_the_header_and_rows(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text('case,engine,x\n0,"m,j",1\n1,d,\n')
    assert cmp.read_rows(path) == (["case", "engine", "x"],
                                   [{"case": "0", "engine": "m,j", "x": "1"},
                                    {"case": "1", "engine": "d", "x": ""}])
    path.write_text("case,x\n")
    assert _error(cmp.read_rows, path) == f"{path}: not a sweep's rows file: no column 'engine'"
    path.write_text("x,engine\n")
    assert _error(cmp.read_rows, path) == f"{path}: not a sweep's rows file: no column 'case'"
    path.write_text("case,engine\n0,m\n1\n")
    assert _error(cmp.read_rows, path) == f"{path}: row 3 has 1 cells, the header 2"


def test_read_rows_names_text_that_is_not_csv(tmp_path):
    path = tmp_path / "r.csv"
    huge = "x" * 200_000  # longer than the csv module's field limit
    path.write_text(f'"{huge}",case,engine\n')
    assert _error(cmp.read_rows, path) == (
        f"{path}: not CSV (field larger than field limit (131072))")
    path.write_text(f"case,engine\n0,m\n1,{huge}\n")
    assert _error(cmp.read_rows, path) == (
        f"{path}: row 3: not CSV (field larger than field limit (131072))")


def test_read_document_tells_the_kinds_apart(tmp_path):
    rows = tmp_path / "any.CSV"
    rows.write_text("case,engine\n0,m\n")
    assert cmp.read_document(rows) == ("sweep_results.csv", (["case", "engine"],
                                                             [{"case": "0", "engine": "m"}]))
    res = tmp_path / "res.txt"
    res.write_text(json.dumps({"checks": [_check()]}))
    assert cmp.read_document(res) == ("results.json", {"checks": [_check()]})
    summ = tmp_path / "s.json"
    summ.write_text(json.dumps({"counts": {}, "distributions": []}))
    assert cmp.read_document(summ) == ("sweep_summary.json", {"counts": {}, "distributions": []})
    neither = (f"{summ}: neither a results.json (no 'checks') nor a sweep summary "
               f"(no 'counts' and 'distributions')")
    for doc in ({"counts": {}}, {"distributions": []}, [], {"x": 1}, ["checks"],
                ["counts", "distributions"]):
        summ.write_text(json.dumps(doc))
        assert _error(cmp.read_document, summ) == neither
    summ.write_text('{\n"a": }')
    assert _error(cmp.read_document, summ) == f"{summ}: not JSON (Expecting value at line 2)"
    summ.write_text(json.dumps({"checks": [{"engine": "e"}]}))
    assert _error(cmp.read_document, summ) == f"{summ}: check 0 has no 'quantity'"


def _results_file(path, **check):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"checks": [_check(**check)]}))
    return path


def _rows_file(path, text="case,engine\n0,m\n"):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _summary_file(path, counts=1):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"counts": {"pass": counts}, "distributions": [],
                                "execution": {"wall_s": counts}}))
    return path


def test_in_folder_finds_the_three_names_in_order(tmp_path):
    _summary_file(tmp_path / "sweep_summary.json")
    _rows_file(tmp_path / "sweep_results.csv")
    (tmp_path / "results.json").mkdir()  # a folder of that name is not the file
    assert cmp._in_folder(tmp_path) == {"sweep_results.csv": tmp_path / "sweep_results.csv",
                                        "sweep_summary.json": tmp_path / "sweep_summary.json"}
    (tmp_path / "e").mkdir()
    assert _error(cmp._in_folder, tmp_path / "e") == (
        f"{tmp_path / 'e'}: holds none of results.json, sweep_results.csv, sweep_summary.json")


def test_pairs_of_two_folders(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    _results_file(a / "results.json")
    _summary_file(a / "sweep_summary.json")
    _rows_file(b / "sweep_results.csv")
    _summary_file(b / "sweep_summary.json")
    assert cmp.pairs(a, b) == ([("results.json", a / "results.json", None),
                                ("sweep_results.csv", None, b / "sweep_results.csv"),
                                ("sweep_summary.json", a / "sweep_summary.json",
                                 b / "sweep_summary.json")], {})
    (b / "sweep_summary.json").unlink()
    assert _error(cmp.pairs, a, b) == (f"{b}: holds sweep_results.csv, and {a} results.json, "
                                       f"sweep_summary.json: nothing to compare")
    assert _error(cmp.pairs, b, a) == (f"{a}: holds results.json, sweep_summary.json, and {b} "
                                       f"sweep_results.csv: nothing to compare")


def test_pairs_of_a_file_and_a_folder(tmp_path):
    folder = tmp_path / "f"
    _results_file(folder / "results.json")
    _rows_file(folder / "sweep_results.csv")
    file = _rows_file(tmp_path / "mine.csv", "case,engine\n1,d\n")
    read = {file: ("sweep_results.csv", (["case", "engine"], [{"case": "1", "engine": "d"}]))}
    assert cmp.pairs(folder, file) == ([("sweep_results.csv", folder / "sweep_results.csv",
                                         file)], read)
    assert cmp.pairs(file, folder) == ([("sweep_results.csv", file,
                                         folder / "sweep_results.csv")], read)
    summ = _summary_file(tmp_path / "s.json")
    assert _error(cmp.pairs, summ, folder) == (
        f"{folder}: holds no sweep_summary.json to compare with {summ}")
    assert _error(cmp.pairs, folder, summ) == (
        f"{folder}: holds no sweep_summary.json to compare with {summ}")


def test_pairs_of_two_files(tmp_path):
    rows, summ = _rows_file(tmp_path / "r.csv"), _summary_file(tmp_path / "s.json")
    assert _error(cmp.pairs, rows, summ) == (
        f"{summ}: a sweep_summary.json, and {rows} a sweep_results.csv: nothing to compare")
    other = _summary_file(tmp_path / "t.json", 2)
    todo, read = cmp.pairs(summ, other)
    assert todo == [("sweep_summary.json", summ, other)]
    assert read == {summ: cmp.read_document(summ), other: cmp.read_document(other)}


def test_compare_reads_each_pair_and_compares_it_by_kind(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    _results_file(a / "results.json")
    _results_file(b / "results.json", value=2.0)
    _rows_file(a / "sweep_results.csv")
    _summary_file(a / "sweep_summary.json", 1)
    _summary_file(b / "sweep_summary.json", 2)
    out = cmp.compare(str(a), str(b))
    assert [(r.name, r.differences, r.compared) for r in out] == [
        ("results.json", ["check (e, q, w): value 1.0 -> 2.0"],
         {"checks": 1, "other values": 2}),  # the check's empty rest, the rest of the file
        ("sweep_results.csv", [f"only in OLD: {a / 'sweep_results.csv'}"], {}),
        ("sweep_summary.json", ["counts.pass: 1 -> 2"], {"other values": 2})]
    _rows_file(b / "sweep_results.csv", "case,engine\n0,d\n")
    (a / "results.json").unlink()
    out = cmp.compare(a, b)
    assert [(r.name, r.differences) for r in out] == [
        ("results.json", [f"only in NEW: {b / 'results.json'}"]),
        ("sweep_results.csv", ["row case 0, engine m only in OLD: status None",
                               "row case 0, engine d only in NEW: status None"]),
        ("sweep_summary.json", ["counts.pass: 1 -> 2"])]


def test_compare_of_folders_names_a_file_of_the_wrong_kind(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    _summary_file(a / "sweep_summary.json")
    _rows_file(b / "sweep_summary.json", "")  # not JSON
    assert _error(cmp.compare, a, b) == (
        f"{b / 'sweep_summary.json'}: not JSON (Expecting value at line 1)")
    _results_file(b / "sweep_summary.json")  # a results.json under the summary's name
    assert _error(cmp.compare, a, b) == (
        f"{b / 'sweep_summary.json'}: a results.json, and {a / 'sweep_summary.json'} a "
        f"sweep_summary.json: nothing to compare")


# -- command line ---------------------------------------------------------------------------
def test_cli_prints_every_comparison_then_what_is_not_compared(tmp_path, capsys):
    a = _summary_file(tmp_path / "a.json", 1)
    b = _summary_file(tmp_path / "b.json", 2)
    not_compared = ("not compared: timings, dates, versions and provenance: the keys created, "
                    "date, execution, machine, timings_s, versions, wall_s, wall_time_s "
                    "wherever they are, table1.meta.numpy, table1.meta.python, "
                    "table1.meta.scipy, and the sweep rows' wall_s")
    assert cmp.IGNORED_TEXT == not_compared[len("not compared: "):]
    assert cmp._cli(argparse.Namespace(old=str(a), new=str(b))) == 1
    assert capsys.readouterr().out == ("sweep_summary.json: 1 difference (2 other values "
                                       "compared)\n  counts.pass: 1 -> 2\n" + not_compared + "\n")
    assert cmp._cli(argparse.Namespace(old=str(a), new=str(a))) == 0
    assert capsys.readouterr().out == ("sweep_summary.json: identical (2 other values "
                                       "compared)\n" + not_compared + "\n")


def test_add_cli_registers_compare_with_its_arguments_and_help():
    parser = argparse.ArgumentParser(prog="crossval")
    sub = parser.add_subparsers()
    p = cmp.add_cli(sub)
    assert sub.choices["compare"] is p
    args = parser.parse_args(["compare", "x", "y"])
    assert (args.old, args.new, args.func) == ("x", "y", cmp._cli)
    assert sub._choices_actions[0].help == "what differs between two runs' results"
    assert p.description == (
        "Print every check (engine, quantity, where) whose value, bound or pass/fail differs "
        "between OLD and NEW, every check in one of them only, every other value of the files "
        "that differs, and for sweeps every row value that differs. Numbers are compared as "
        "doubles, bit for bit (NaN equal to NaN). Exit status 0 when nothing differs, 1 when "
        "anything does, 2 for a file that cannot be read.")
    assert p.epilog == f"Not compared: {cmp.IGNORED_TEXT}."
    helps = {a.dest: (a.metavar, a.help) for a in p._actions if a.dest in ("old", "new")}
    assert helps == {"old": ("OLD", "a results.json, a sweep's sweep_results.csv or "
                                    "sweep_summary.json, or a folder holding them"),
                     "new": ("NEW", "the same kind of file, or a folder (its file of the "
                                    "same kind)")}
