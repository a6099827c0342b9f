"""crossval.oracle.checks without running any check (its family parts replaced by a recording
stand-in): ``check`` and ``run_check`` hand the tier and the robot to the part that runs the
check, the report names the robot, a bad keyword or tier is refused before any work, and
``format_report`` prints a check's tier line; plus the one-line file errors of
crossval/families/common/submissions.py."""

from __future__ import annotations

import pytest

from crossval.errors import DataFileError, ParameterError
from crossval.families.base import OraclePart
from crossval.families.common import submissions
from crossval.foundations.params import PAPER, RobotParams
from crossval.grading.reference import DATA_VERSION
from crossval.grading.verdict import OracleCheck
from crossval.oracle import checks

OTHER = RobotParams("other_robot", R=1.3, M=0.8, m=0.4, r_m=0.5, r_p=0.6, g=7.5)


class _Recorder(OraclePart):
    """A family part offering the checks ``names``; every run is recorded and passes."""

    def __init__(self, names, option=None, mandatory=()):
        self._names, self.option, self.mandatory = list(names), option, tuple(mandatory)
        self.runs = []

    def names(self, scenarios=None):
        return list(self._names)

    def run(self, impl, name, quick=False, *, tier=None, **kw):
        self.runs.append({"name": name, "quick": quick, "tier": tier, **kw})
        return OracleCheck(name, "pass", 0.0, 1.0)


class _Impl:
    name = "recorded"

    def mass_matrix(self, q):
        return None


@pytest.fixture
def parts(monkeypatch):
    out = [_Recorder(["a", "b"]), _Recorder(["k"], option="known")]
    monkeypatch.setattr(checks, "_parts", lambda: out)
    return out


def test_check_hands_tier_and_robot_to_every_run_and_names_the_robot(parts):
    rep = checks.check(_Impl(), quick=True, tier="contact", params=OTHER)
    assert [c.name for c in rep.checks] == ["a", "b", "k"]
    assert [r["name"] for p in parts for r in p.runs] == ["a", "b", "k"]
    for p in parts:
        for r in p.runs:
            assert r["tier"] == "contact" and r["params"] is OTHER and r["quick"] is True
    assert rep.robot == "other_robot" and rep.implementation == "recorded" and rep.quick


def test_check_without_params_checks_against_the_paper_robot(parts):
    rep = checks.check(_Impl())
    assert rep.robot == "paper"
    assert all(r["params"] is PAPER and r["tier"] is None for p in parts for r in p.runs)


def test_an_option_set_false_leaves_its_family_out(parts):
    rep = checks.check(_Impl(), known=False)
    assert [c.name for c in rep.checks] == ["a", "b"] and parts[1].runs == []


def test_a_bad_tier_is_refused_before_any_check_runs(parts):
    with pytest.raises(ParameterError, match="tier 'loose': expected one of exact, "):
        checks.check(_Impl(), tier="loose")
    assert all(p.runs == [] for p in parts)


def test_run_check_hands_tier_and_robot_to_the_part(parts):
    chk = checks.run_check(_Impl(), "k", True, tier="qualitative", params=OTHER)
    assert chk.name == "k"
    assert parts[1].runs == [{"name": "k", "quick": True, "tier": "qualitative", "params": OTHER}]


def test_an_unknown_switch_is_a_type_error_naming_it_and_the_switches(parts):
    with pytest.raises(TypeError) as e:
        checks.check_names(nope=True)
    assert str(e.value) == ("unexpected keyword argument 'nope' (the families' switches: "
                            "known)")
    parts.append(_Recorder(["d"], option="derivatives"))
    with pytest.raises(TypeError) as e:
        checks.check_names(known=True, zzz=False)
    assert str(e.value) == ("unexpected keyword argument 'zzz' (the families' switches: "
                            "known, derivatives)")


def test_without_any_switch_the_type_error_says_none(monkeypatch):
    monkeypatch.setattr(checks, "_parts", lambda: [_Recorder(["a"])])
    with pytest.raises(TypeError) as e:
        checks.check_names(known=False)
    assert str(e.value) == ("unexpected keyword argument 'known' (the families' switches: "
                            "none)")


# -- format_report -------------------------------------------------------------------------------
def test_the_header_names_a_robot_other_than_the_paper_one():
    rep = checks.Report("impl", [], robot="other_robot")
    assert checks.format_report(rep) == (f"crossval oracle v{DATA_VERSION}: impl against robot "
                                         "'other_robot': 0 passed, 0 failed, 0 skipped")
    assert checks.format_report(checks.Report("impl", [], quick=True)) == (
        f"crossval oracle v{DATA_VERSION}: impl (quick): 0 passed, 0 failed, 0 skipped")


def test_a_check_with_a_profile_prints_its_tier_line():
    """The profile's summary by hand (crossval.grading.tiers.summary): the first tier held over
    the whole horizon ends the list."""
    tiers = {"exact": {"whole_horizon": False, "left_at_s": 0.0, "held_until_s": 0.0},
             "tight_contact": {"whole_horizon": False, "left_at_s": 0.3, "held_until_s": 0.25},
             "contact": {"whole_horizon": True, "left_at_s": None, "held_until_s": 0.5}}
    profile = {"tier": "contact", "grade": "contact", "horizon_s": 0.5, "tiers": tiers}
    c = OracleCheck("trajectory:x", "pass", 1e-4, 1e-3, quantity="q", where="t = 0.1 s",
                    details={"profile": profile})
    lines = checks.format_report(checks.Report("impl", [c])).splitlines()
    assert lines[1:] == [
        "  PASS trajectory:x: worst q 0.0001 <= 1e-03 at t = 0.1 s",
        "       tier contact: grade contact (exact never, tight_contact until 0.25 s, "
        "contact whole 0.5 s); checked 0-0.5 s"]


def test_a_check_without_a_profile_has_no_tier_line():
    c = OracleCheck("mass_matrix", "pass", 1e-12, 1e-9, quantity="M", where="cfg",
                    details={"profile": {}})
    assert checks.format_report(checks.Report("impl", [c])).splitlines()[1:] == [
        "  PASS mass_matrix: worst M 1e-12 <= 1e-09 at cfg"]


# -- submissions: the one-line file errors --------------------------------------------------------
def test_a_file_error_without_row_or_column_names_only_the_file():
    assert str(submissions.file_error("a.csv", "-", "-", "empty")) == "a.csv: empty"
    assert str(submissions.file_error("a.csv", 3, "-", "bad")) == "a.csv: row 3: bad"
    assert str(submissions.file_error("a.csv", "-", "x", "bad")) == "a.csv: column x: bad"
    assert str(submissions.file_error("a.csv", 3, "x", "bad")) == "a.csv: row 3, column x: bad"
    assert isinstance(submissions.file_error("a.csv", 1, 1, "b"), DataFileError)


def test_an_unreadable_file_without_an_os_reason_names_the_exception_type():
    assert str(submissions.unreadable("a.csv", OSError())) == \
        "a.csv: cannot read the file (OSError)"
    assert str(submissions.unreadable("a.csv", IsADirectoryError(21, "Is a directory"))) == \
        "a.csv: cannot read the file (Is a directory)"
    assert str(submissions.unreadable("a.csv", ValueError("x"))) == \
        "a.csv: cannot read the file (ValueError)"
    bad = UnicodeDecodeError("utf-8", b"\xff", 0, 1, "invalid start byte")
    assert str(submissions.unreadable("a.csv", bad)) == "a.csv: cannot read the file (not UTF-8 text)"


def test_read_text_reads_utf8(tmp_path):
    p = tmp_path / "a.csv"
    p.write_bytes("t,\u03c6\n".encode())
    assert submissions.read_text(p) == "t,\u03c6\n"
