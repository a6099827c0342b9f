"""The defaults of a check family's parts (crossval.families.base), which a family that does not
override them relies on: what a sweep's rows, worst-case lines and rerun commands say, and what
the oracle's and the report's parts give when a family has nothing of its own. Expected values
are written out by hand from the documented behaviour."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from crossval.families.base import (
    FindingsPart,
    OraclePart,
    ReportPart,
    ReportSummary,
    RunPart,
    SweepPart,
)


def _sweep(option):
    part = SweepPart()
    part.option = option
    return part


def test_a_sweep_part_key_is_its_option_as_a_python_name():
    assert _sweep("closed-loop").key == "closed_loop"
    assert _sweep("known").key == "known"
    assert _sweep("a-b-c").key == "a_b_c"
    assert _sweep(None).key is None


@pytest.mark.parametrize("item, owned", [
    ({"closed_loop": "line"}, True),
    ({"closed_loop": 3}, True),
    ({"closed_loop": ""}, False),
    ({"closed_loop": None}, False),
    ({"closed_loop": 0}, False),
    ({"known": "x"}, False),
    ({}, False),
    (SimpleNamespace(closed_loop="line"), True),
    (SimpleNamespace(closed_loop=""), False),
    (SimpleNamespace(other="line"), False),
], ids=["row", "row-number", "row-empty", "row-none", "row-zero", "other-column", "empty-row",
        "case", "case-empty", "case-without"])
def test_a_family_owns_the_rows_and_cases_whose_key_is_set(item, owned):
    assert _sweep("closed-loop").owns(item) is owned


@pytest.mark.parametrize("item", [{"None": 1, None: 1}, {"": 1}, SimpleNamespace(x=1), {}])
def test_the_default_family_owns_nothing_by_itself(item):
    assert _sweep(None).owns(item) is False


def test_the_rerun_command_names_the_family_option_and_seed():
    assert _sweep("closed-loop").command(1234, {}) == "crossval sweep --closed-loop-case 1234"
    assert _sweep("known").command(7, {"n": 3}) == "crossval sweep --known-case 7"
    assert _sweep(None).command(99, {}) == "crossval sweep --case 99"


def test_a_worst_case_entry_adds_the_family_column_only_when_set():
    part = _sweep("closed-loop")
    assert part.worst_fields({"closed_loop": "line", "case": 2}) == {"closed_loop": "line"}
    assert part.worst_fields({"closed_loop": "", "case": 2}) == {}
    assert part.worst_fields({"case": 2}) == {}
    assert _sweep(None).worst_fields({"None": "x", "case": 2}) == {}


@pytest.mark.parametrize("entry, text", [
    ({"case": 3, "closed_loop": "line", "failing": "q_error", "message": "boom"},
     ("3 (line)", "q_error")),
    ({"case": 3, "closed_loop": "line", "failing": "", "message": "boom"}, ("3 (line)", "boom")),
    ({"case": 4, "closed_loop": "", "failing": "", "message": ""}, (4, "pass")),
    ({"case": 5, "failing": None, "message": None}, (5, "pass")),
], ids=["failing", "message", "pass", "no-column"])
def test_a_worst_case_line_reads_case_and_what_failed(entry, text):
    assert _sweep("closed-loop").worst_text(entry) == text


def test_the_default_family_worst_case_line_has_no_brackets():
    assert _sweep(None).worst_text({"case": 8, "failing": "", "message": "timed out"}) == (
        8, "timed out")


def test_a_sweep_part_defaults_add_no_settings_and_keep_the_engines():
    part = _sweep("known")
    assert part.settings(5, None) == {} and part.settings(5, 2.0) == {}
    assert part.engines(["mujoco", "drake"]) == ("mujoco", "drake")
    assert isinstance(part.engines(["mujoco"]), tuple)
    assert part.engines(()) == ()


def test_the_parts_that_must_be_written_say_so():
    part = SweepPart()
    for call in (lambda: part.cases(1, 0), lambda: part.case(0), part.task,
                 lambda: part.run_case(None), lambda: part.shrink(None, "mujoco")):
        with pytest.raises(NotImplementedError):
            call()
    with pytest.raises(NotImplementedError):
        RunPart().plan(None)
    with pytest.raises(NotImplementedError):
        RunPart().collect(None, None, {}, [])
    with pytest.raises(NotImplementedError):
        OraclePart().run(None, "x")
    with pytest.raises(NotImplementedError):
        OraclePart().check_file("kind", "path")
    assert RunPart().followups(None, None, ("k",), {}) == []


def test_an_oracle_part_offers_exactly_its_names():
    class Two(OraclePart):
        def names(self, scenarios=None):
            return ["mass_matrix", "energy"]

    part = Two()
    assert part.offers("energy") and part.offers("mass_matrix")
    assert not part.offers("Energy") and not part.offers("") and not part.offers("known")
    empty = OraclePart()
    assert empty.names() == [] and not empty.offers("energy")
    assert empty.required("energy") == ()
    assert empty.file_scenario("kind", "p") is None
    assert empty.file_samples("kind", "p") == {}
    assert empty.public() == {}
    assert (empty.option, empty.mandatory, empty.formats) == (None, (), ())


def test_a_report_part_has_nothing_by_default():
    part = ReportPart()
    assert part.section({}) is None and part.section({"checks": []}, {"k": "<svg/>"}) is None
    assert part.figures({}, {}) == {}
    assert part.summary({}) == ReportSummary(verdict="", areas={}, area_links={}, rows=[],
                                             not_run={}, quick="", data=None)
    assert part.links({"title": "x"}, {}) == []
    assert part.frames({}) == {}
    assert (part.anchor, part.title, part.template, part.template_dir, part.agreement,
            part.summary_template) == ("", "", "", None, (), "")
    assert FindingsPart().collect({"checks": []}) == []
