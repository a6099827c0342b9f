"""crossval.oracle.files: telling a file's kind from its content (``crossval check FILE``) and
handing a file of a kind to the oracle part that checks it.

file_kind's expectations are the rules of its docstring and of FileFormat's: a JSON object is
the kind whose ``json_key`` it has at the top level (a JSON file that does not parse is still
named by the key it mentions, so that the kind's reader reports the syntax error); a CSV is told
by its column header (the first line not blank or a comment) when the header has the
distinctive columns of exactly one kind, else by its ``# units:`` comment compared without
spaces. The registered kinds are matrices (``configurations``), derivatives (``derivatives``),
trajectory (phi..a4 and rates; units ``rad, R, s``) and closed-loop (encoders, gyro, accel;
units ``rad, rad/s, R, s``).

The dispatch tests put a recording oracle part in place of the registry and check that
check_file / file_samples / file_scenario and the three typed wrappers hand it the path, the
kind and every option unchanged, and report what it returns.
"""

from __future__ import annotations

import pytest

from crossval.errors import DataFileError, ParameterError
from crossval.families.base import FileChecked, FileFormat, OraclePart
from crossval.foundations.params import PAPER, PROTOTYPE
from crossval.oracle import files

TRAJ_HEADER = "t,phi,theta,psi,x,y,a1,a2,a3,a4"
LOOP_HEADER = ("t,encoder1,encoder2,encoder3,encoder4,encoder_rate1,encoder_rate2,encoder_rate3,"
               "encoder_rate4,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z")


def _kind(tmp_path, text, name="f.txt"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return files.file_kind(p)


# -- JSON ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("text,kind", [
    ('{"configurations": []}', "matrices"),
    ('{"derivatives": [], "other": 1}', "derivatives"),
    ('{"params": {"name": "paper"}, "derivatives": {}}', "derivatives"),
    ('\n   {"configurations": [{"q": [0]}]}', "matrices"),  # leading blank space
    ('{"something": 1}', None),
    ('{}', None),
])
def test_json_object_is_the_kind_of_its_top_level_key(tmp_path, text, kind):
    assert _kind(tmp_path, text, "f.json") == kind


def test_json_key_below_the_top_level_names_no_kind(tmp_path):
    assert _kind(tmp_path, '{"a": {"configurations": [], "derivatives": []}}') is None


@pytest.mark.parametrize("text,kind", [
    ('{"configurations": [1, 2,]}', "matrices"),
    ('{"derivatives": [1,, 2]', "derivatives"),
    ('{"neither": ', None),
])
def test_invalid_json_is_named_by_the_key_it_mentions(tmp_path, text, kind):
    assert _kind(tmp_path, text, "f.json") == kind


# -- CSV ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("lines,kind", [
    # the distinctive columns decide, with or without a units comment
    ([TRAJ_HEADER, "0,0,1,0,0,0,0,0,0,0"], "trajectory"),
    (["# crossval oracle data v2; scenario=paper_free; units: rad, R, s", TRAJ_HEADER], "trajectory"),
    (["", "  # a comment", "", LOOP_HEADER, "0" + ",0" * 14], "closed-loop"),
    (["# units: rad, R, s", LOOP_HEADER], "closed-loop"),  # the header wins over the units
    (["t, phi_d , x"], "trajectory"),
    (["# units: rad, rad/s, R, s", " t , theta "], "trajectory"),
    (["t,gyro_z"], "closed-loop"),
])
def test_csv_is_told_by_its_distinctive_columns(tmp_path, lines, kind):
    assert _kind(tmp_path, "\n".join(lines) + "\n", "f.csv") == kind


@pytest.mark.parametrize("lines,kind", [
    # columns of both kinds, or of none: the units comment decides (compared without spaces)
    (["# crossval; units: rad, R, s", "t,phi,encoder1"], "trajectory"),
    (["# crossval; units: rad, rad/s, R, s", "t,phi,encoder1"], "closed-loop"),
    (["# units: rad,rad/s,R,s", "t,x,y"], "closed-loop"),
    (["# units:rad,R,s;scenario=line", "t,x,y"], "trajectory"),
    (["#units:  r a d ,  R ,  s  ", "t,x,y"], "trajectory"),
    (["# a first comment without them", "# units: rad, rad/s, R, s", "t,x,y"], "closed-loop"),
    (["# units: rad, m, s", "t,x,y"], None),  # units of no kind
    (["t,x,y"], None),
    (["t,phi,encoder1"], None),
    (["# UNITS: rad, R, s", "t,x,y"], None),  # the key is lower-case
])
def test_csv_without_one_kinds_columns_is_told_by_its_units(tmp_path, lines, kind):
    assert _kind(tmp_path, "\n".join(lines) + "\n", "f.csv") == kind


def test_units_comment_after_the_header_is_not_read(tmp_path):
    assert _kind(tmp_path, "t,x,y\n# units: rad, R, s\n") is None


def test_file_kind_of_a_missing_file_names_it(tmp_path):
    with pytest.raises(DataFileError, match="nope.csv"):
        files.file_kind(tmp_path / "nope.csv")


def test_file_kind_takes_a_str_path(tmp_path):
    p = tmp_path / "f.csv"
    p.write_text(TRAJ_HEADER + "\n", encoding="utf-8")
    assert files.file_kind(str(p)) == "trajectory"


# -- dispatch to the oracle part ----------------------------------------------------------------
class _Recorder(OraclePart):
    """An oracle part that records what it is handed and answers marked values."""

    def __init__(self):
        self.calls = []

    def check_file(self, kind, path, **options):
        self.calls.append(("check_file", kind, path, options))
        return FileChecked(f"checked {path}", ["c1", "c2"], quick=True, robot="prototype")

    def file_samples(self, kind, path, **options):
        self.calls.append(("file_samples", kind, path, options))
        return {"s": {"t": [0.0], "q": [[1.0]]}}

    def file_scenario(self, kind, path):
        self.calls.append(("file_scenario", kind, path))
        return "sc_" + str(path)


@pytest.fixture
def recorder(monkeypatch):
    rec, other = _Recorder(), _Recorder()
    monkeypatch.setattr(files, "formats", lambda: [
        (FileFormat("alpha"), other), (FileFormat("trajectory"), rec),
        (FileFormat("matrices"), rec), (FileFormat("closed-loop"), rec), (FileFormat("beta"), rec)])
    return rec, other


def test_check_file_hands_the_kind_path_and_options_to_its_part(recorder):
    rec, other = recorder
    r = files.check_file("p.csv", "beta", scenario="s1", tier="contact", extra=3)
    assert rec.calls == [("check_file", "beta", "p.csv",
                          {"scenario": "s1", "tier": "contact", "extra": 3})]
    assert other.calls == []
    assert (r.implementation, r.checks, r.quick, r.robot) == ("checked p.csv", ["c1", "c2"], True,
                                                              "prototype")


def test_file_samples_and_scenario_hand_the_kind_and_path_to_its_part(recorder):
    rec, _ = recorder
    assert files.file_samples("p.csv", "beta", scenario="s2") == {"s": {"t": [0.0], "q": [[1.0]]}}
    assert files.file_scenario("q.csv", "beta") == "sc_q.csv"
    assert rec.calls == [("file_samples", "beta", "p.csv", {"scenario": "s2"}),
                         ("file_scenario", "beta", "q.csv")]


def test_unknown_kind_is_refused_naming_the_known_ones(recorder):
    msg = "no registered check family checks 'gamma' files; known: " \
          "alpha, trajectory, matrices, closed-loop, beta"
    for call in (lambda: files.check_file("p", "gamma"), lambda: files.file_samples("p", "gamma"),
                 lambda: files.file_scenario("p", "gamma")):
        with pytest.raises(ParameterError) as exc:
            call()
        assert str(exc.value) == msg


def test_typed_wrappers_pass_every_option(recorder):
    rec, _ = recorder
    files.check_trajectory_file("t.csv", "paper_free", quick=True, tier="contact", params=PROTOTYPE)
    files.check_trajectory_file("u.csv")
    files.check_matrices_file("m.json", params=PROTOTYPE)
    files.check_matrices_file("n.json")
    files.check_closed_loop_file("l.csv", "line", tier="loose", t_end=2.0)
    files.check_closed_loop_file("k.csv", "turn")
    assert rec.calls == [
        ("check_file", "trajectory", "t.csv",
         {"scenario": "paper_free", "quick": True, "tier": "contact", "params": PROTOTYPE}),
        ("check_file", "trajectory", "u.csv",
         {"scenario": None, "quick": False, "tier": None, "params": PAPER}),
        ("check_file", "matrices", "m.json", {"params": PROTOTYPE}),
        ("check_file", "matrices", "n.json", {"params": PAPER}),
        ("check_file", "closed-loop", "l.csv", {"scenario": "line", "tier": "loose", "t_end": 2.0}),
        ("check_file", "closed-loop", "k.csv", {"scenario": "turn", "tier": None, "t_end": None}),
    ]
