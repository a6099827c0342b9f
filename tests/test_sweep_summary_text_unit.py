"""The sweep summary's text (crossval/studies/sweep/summary.py): the first line of a sweep of
several families, the width of the quantity column, and a worst-case line of a family's case.

Expected lines are written out by hand from the families' documented nouns ("known-answer",
"closed-loop", "derivatives", SweepPart.noun) and the layout of the lines: the quantity column
20 wide, or one more than the longest quantity name.
"""

from __future__ import annotations

from crossval.studies.sweep import summary as sm

ENGINES = ["mujoco", "drake"]


def _settings(**kw) -> dict:
    s = {"n": 7, "seed": 3, "t_end": None, "engines": ENGINES}
    s.update(kw)
    return s


def test_a_sweep_of_several_families_names_each_count():
    got = sm._header_lines({"settings": _settings(known=2, closed_loop=4)})
    assert got == ["sweep: 7 cases (2 known-answer, 4 closed-loop), seed 3, t_end per case, "
                   "engines mujoco drake"]
    got = sm._header_lines({"settings": _settings(derivatives=1, t_end=0.5)})
    assert got == ["sweep: 7 cases (1 derivatives), seed 3, t_end 0.5 s, engines mujoco drake"]


def test_a_sweep_of_random_cases_only_has_no_counts():
    # a count of 0 is not named; without another family, t_end is the sweep's own
    assert sm._header_lines({"settings": _settings(known=0)}) == [
        "sweep: 7 cases, seed 3, t_end None s, engines mujoco drake"]
    assert sm._header_lines({"settings": _settings(t_end=1.0)}) == [
        "sweep: 7 cases, seed 3, t_end 1.0 s, engines mujoco drake"]


def _st() -> dict:
    return {"n": 2, "min": 1e-9, "median": 2e-9, "p90": 3e-9, "max": 4e-9, "bound": 1e-6,
            "exceed": 0, "holds": True, "max_over_bound": 0.004}


def test_a_long_quantity_widens_its_column_and_keeps_a_space_after_it():
    long_q = "closed_loop_heading_rms_x"  # 25 characters: a column of 26
    assert len(long_q) == 25
    lines = sm._distribution_lines({"distributions": {"pinocchio": {long_q: {"free": _st()}}}})
    assert lines[0].startswith("model      quantity" + " " * 18 + "kind")
    assert lines[1] == ("pinocchio  closed_loop_heading_rms_x free      2  1.00e-09  2.00e-09"
                        "  3.00e-09  4.00e-09    1e-06  yes")
    short = sm._distribution_lines({"distributions": {"pinocchio": {"slip": {"free": _st()}}}})
    assert short[1].startswith("pinocchio  slip" + " " * 16 + "free")


def test_a_worst_line_of_a_known_case_names_it():
    w = {"case": -1, "known": "rocking_1", "engine": "mujoco", "status": "fail",
         "failing": "q_err", "flag": "", "worst_ratio": 2.0, "worst_quantity": "q_err",
         "message": "", "command": "crossval sweep --known-case 5 --engines mujoco"}
    assert sm._worst_lines({"worst": [w]}) == [
        "worst cases:",
        "  case -1 (rocking_1) mujoco fail 2x the q_err bound q_err\n"
        "    crossval sweep --known-case 5 --engines mujoco"]
