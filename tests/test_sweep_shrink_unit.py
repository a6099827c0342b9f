"""The scenario sweep's shrinking, its input counts and its pytest text, driven by a fake case
runner (crossval/families/scenarios/sweep.py: ``nonzero_inputs``, ``_zeroed``,
``simplifications``, ``_Shrinker``, ``shrink``, ``pytest_case`` and the part's methods).

The fake replaces the module's ``run_case``: a case "fails" by a rule written in each test, so
every run of the search, the case it ends on and its run count are worked out by hand in the
test from the order the module docstring and ``shrink``'s docstring give (torques, the shell's
rates, the pendulum rates, damping, the robot's parameters, then the pose; t_end halved down to
1/64 s). No simulation runs.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from crossval.errors import ParameterError
from crossval.families.scenarios import sweep
from crossval.families.scenarios.sweep import Case
from crossval.foundations.params import PAPER

ENGINE = "fake"
#: The reference's row the fake puts first: failing, on a quantity no rule below uses, so a
#: shrinker that read it instead of the engine's row would see a failure everywhere.
_REF_ROW = {"engine": "lagrangian", "status": "fail", "failing": "ref_only", "message": ""}


class _Runner:
    """run_case's stand-in: the engine's row fails on ``rule(case)`` (a set; empty: pass)."""

    def __init__(self, rule):
        self.rule, self.calls = rule, []

    def __call__(self, case, engines=None, *, mutation=None, timeout=None):
        self.calls.append({"case": case, "engines": engines, "mutation": mutation,
                           "timeout": timeout})
        failing = sorted(self.rule(case))
        row = {"engine": ENGINE, "status": "fail" if failing else "pass",
               "failing": " ".join(failing), "message": ""}
        return [dict(_REF_ROW), row]


@pytest.fixture
def runner(monkeypatch):
    def install(rule):
        r = _Runner(rule)
        monkeypatch.setattr(sweep, "run_case", r)
        return r
    return install


def _bare(**kw) -> Case:
    """A case with every input zero (theta 1.2: away from gimbal lock), the paper's robot."""
    base = dict(seed=17, q0=(0.0, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                omega=(0.0, 0.0, 0.0), alpha_d=(0.0, 0.0, 0.0, 0.0),
                tau=(0.0, 0.0, 0.0, 0.0), t_end=1.0)
    base.update(kw)
    return Case(**base)


def _rich() -> Case:
    """Eleven inputs set: q0[0], q0[3], q0[8]; omega x, z; alpha_d2; tau1, tau3; b_motor; m and
    bob_inertia off the paper's (r_p and b_roll left at theirs)."""
    return _bare(q0=(0.4, 1.2, 0.0, 0.7, 0.0, 0.0, 0.0, 0.0, -0.3), omega=(0.3, 0.0, 0.5),
                 alpha_d=(0.0, 0.4, 0.0, 0.0), tau=(0.1, 0.0, 0.2, 0.0), t_end=2.0, m=0.5,
                 bob_inertia=1e-4, b_motor=0.01, index=4)


# -- nonzero_inputs, _zeroed, simplifications ------------------------------------------------
def test_nonzero_inputs_counts_each_input_once_and_never_theta():
    assert sweep.nonzero_inputs(_bare()) == 0  # theta 1.2 is not counted
    singles = [dict(q0=(0.0, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5)),
               dict(q0=(-0.5, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
               dict(q0=(0.0, 1.2, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
               dict(omega=(0.0, 0.0, -0.2)), dict(alpha_d=(0.0, 0.0, 0.3, 0.0)),
               dict(tau=(0.0, 0.0, 0.0, 0.1)), dict(b_motor=0.02), dict(b_roll=0.03),
               dict(m=0.125), dict(r_p=0.5), dict(bob_inertia=1e-4)]
    for kw in singles:
        assert sweep.nonzero_inputs(_bare(**kw)) == 1, kw
    # 1.0 is an input like any other (not "the default")
    assert sweep.nonzero_inputs(_bare(tau=(1.0, 1.0, 0.0, 0.0), omega=(1.0, 0.0, 0.0))) == 3
    assert sweep.nonzero_inputs(_rich()) == 11
    every = _bare(q0=(0.1, 1.2, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8), omega=(0.1, 0.2, 0.3),
                  alpha_d=(0.1, 0.2, 0.3, 0.4), tau=(0.1, 0.2, 0.3, 0.1), b_motor=0.01,
                  b_roll=0.01, m=0.5, r_p=0.65, bob_inertia=1e-4)
    assert sweep.nonzero_inputs(every) == 8 + 3 + 4 + 4 + 2 + 3
    assert type(sweep.nonzero_inputs(every)) is int


def test_zeroed_zeroes_only_entry_k():
    assert sweep._zeroed((1.5, 2.5, 3.5), 1) == (1.5, 0.0, 3.5)
    assert sweep._zeroed((1.5, 2.5, 3.5), 0) == (0.0, 2.5, 3.5)
    assert sweep._zeroed((1.5, 2.5, 3.5), 2) == (1.5, 2.5, 0.0)
    assert sweep._zeroed((1.5,), 5) == (1.5,)


def test_simplifications_in_the_documented_order_one_input_each():
    case = _rich()
    got = list(sweep.simplifications(case))
    assert [label for label, _ in got] == [
        "tau1", "tau3", "omega_x", "omega_z", "alpha_d2", "b_motor", "m", "bob_inertia",
        "q0[0]", "q0[3]", "q0[8]"]
    want = {
        "tau1": dict(tau=(0.0, 0.0, 0.2, 0.0)), "tau3": dict(tau=(0.1, 0.0, 0.0, 0.0)),
        "omega_x": dict(omega=(0.0, 0.0, 0.5)), "omega_z": dict(omega=(0.3, 0.0, 0.0)),
        "alpha_d2": dict(alpha_d=(0.0, 0.0, 0.0, 0.0)), "b_motor": dict(b_motor=0.0),
        "m": dict(m=0.25), "bob_inertia": dict(bob_inertia=1e-12),
        "q0[0]": dict(q0=(0.0, 1.2, 0.0, 0.7, 0.0, 0.0, 0.0, 0.0, -0.3)),
        "q0[3]": dict(q0=(0.4, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.3)),
        "q0[8]": dict(q0=(0.4, 1.2, 0.0, 0.7, 0.0, 0.0, 0.0, 0.0, 0.0))}
    for label, cand in got:
        assert cand == dataclasses.replace(case, **want[label]), label
    assert PAPER.m == 0.25 and PAPER.bob_inertia == 1e-12  # the values written above


def test_simplifications_of_the_other_inputs():
    case = _bare(q0=(0.0, 1.2, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), omega=(0.0, 0.7, 0.0),
                 alpha_d=(0.1, 0.0, 0.0, 0.2), tau=(0.0, 0.3, 0.0, 0.4), b_roll=0.02, r_p=0.5)
    got = list(sweep.simplifications(case))
    assert [label for label, _ in got] == [
        "tau2", "tau4", "omega_y", "alpha_d1", "alpha_d4", "b_roll", "r_p", "q0[2]"]
    assert got[2][1].omega == (0.0, 0.0, 0.0)
    assert got[4][1].alpha_d == (0.1, 0.0, 0.0, 0.0)
    assert got[5][1].b_roll == 0.0 and got[5][1].b_motor == 0.0
    assert got[6][1].r_p == PAPER.r_p == pytest.approx(math.sqrt(2.0 / 3.0))
    assert got[7][1].q0 == (0.0, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert list(sweep.simplifications(_bare())) == []


# -- _Shrinker -----------------------------------------------------------------------------------
def test_failing_reads_the_engines_row_and_only_a_fail(runner, monkeypatch):
    r = runner(lambda c: {"q_err", "energy"} if c.tau[0] else set())
    s = sweep._Shrinker(ENGINE, "m1", 7.0, 50)
    assert (s.runs, s.removed, s.max_runs) == (0, [], 50)
    assert s.failing(_bare(tau=(0.1, 0.0, 0.0, 0.0))) == {"q_err", "energy"}
    assert s.failing(_bare()) == set()
    assert s.runs == 2
    assert [(c["engines"], c["mutation"], c["timeout"]) for c in r.calls] == \
        [((ENGINE,), "m1", 7.0)] * 2
    # an error row names what it could not check: it is not a failure to shrink
    monkeypatch.setattr(sweep, "run_case", lambda case, engines, **kw: [
        dict(_REF_ROW), {"engine": ENGINE, "status": "error", "failing": "q_err"}])
    assert s.failing(_bare()) == set()
    assert s.runs == 3


def test_exhausted_at_max_runs():
    s = sweep._Shrinker(ENGINE, None, None, 2)
    assert not s.exhausted
    s.runs = 1
    assert not s.exhausted
    s.runs = 2
    assert s.exhausted


def test_drop_one_input_takes_the_first_that_still_fails(runner):
    # fails on q_err while tau3 is set; zeroing tau1 keeps that, so it goes first
    runner(lambda c: {"q_err"} if c.tau[2] else set())
    s = sweep._Shrinker(ENGINE, None, None, 50)
    cand, target = s.drop_one_input(_rich(), {"q_err"})
    assert cand == dataclasses.replace(_rich(), tau=(0.0, 0.0, 0.2, 0.0))
    assert (target, s.removed, s.runs) == ({"q_err"}, ["tau1"], 1)
    # from the bare tau3 case nothing can go: one run, None
    s = sweep._Shrinker(ENGINE, None, None, 50)
    assert s.drop_one_input(_bare(tau=(0.0, 0.0, 0.2, 0.0)), {"q_err"}) is None
    assert (s.removed, s.runs) == ([], 1)


def test_drop_one_input_keeps_only_the_target_quantities(runner):
    runner(lambda c: {"q_err", "extra"} if c.tau[2] else set())
    s = sweep._Shrinker(ENGINE, None, None, 50)
    case = _bare(tau=(0.1, 0.0, 0.2, 0.0))
    assert s.drop_one_input(case, {"q_err"}) == (_bare(tau=(0.0, 0.0, 0.2, 0.0)), {"q_err"})
    # a candidate failing on other quantities only does not count
    s = sweep._Shrinker(ENGINE, None, None, 50)
    assert s.drop_one_input(case, {"energy"}) is None
    assert s.runs == 2  # tau1 and tau3 both tried


def test_drop_one_input_stops_when_exhausted(runner):
    runner(lambda c: set())
    s = sweep._Shrinker(ENGINE, None, None, 3)
    assert s.drop_one_input(_rich(), {"q_err"}) is None
    assert s.runs == 3  # three of the eleven candidates


def test_halve_horizon_halves_while_it_fails(runner):
    runner(lambda c: {"q_err"} if c.t_end > 0.3 else set())
    s = sweep._Shrinker(ENGINE, None, None, 50)
    cur, target, changed = s.halve_horizon(_bare(t_end=2.0), {"q_err"})
    # 1.0 and 0.5 fail, 0.25 passes
    assert (cur, target, changed) == (_bare(t_end=0.5), {"q_err"}, True)
    assert (s.removed, s.runs) == (["t_end/2", "t_end/2"], 3)
    s = sweep._Shrinker(ENGINE, None, None, 50)
    assert s.halve_horizon(_bare(t_end=0.5), {"q_err"}) == (_bare(t_end=0.5), {"q_err"}, False)
    assert (s.removed, s.runs) == ([], 1)


def test_halve_horizon_down_to_one_64th_and_narrows_the_target(runner):
    runner(lambda c: {"q_err"} | ({"energy"} if c.t_end > 0.2 else set()))
    s = sweep._Shrinker(ENGINE, None, None, 50)
    cur, target, changed = s.halve_horizon(_bare(t_end=1.0), {"q_err", "energy"})
    # 0.5, 0.25, 0.125, 1/16, 1/32, 1/64 all fail (on q_err); 1/128 is below the shortest
    assert cur == _bare(t_end=1.0 / 64.0) and changed
    assert target == {"q_err"}
    assert s.runs == 6 and s.removed == ["t_end/2"] * 6
    assert sweep.SHRINK_MIN_T_END == 1.0 / 64.0
    # at the shortest horizon nothing runs
    s = sweep._Shrinker(ENGINE, None, None, 50)
    assert s.halve_horizon(_bare(t_end=1.0 / 64.0), {"q_err"})[2] is False and s.runs == 0


def test_halve_horizon_stops_when_exhausted(runner):
    runner(lambda c: {"q_err"})
    s = sweep._Shrinker(ENGINE, None, None, 2)
    cur, _, changed = s.halve_horizon(_bare(t_end=1.0), {"q_err"})
    assert (cur.t_end, changed, s.runs) == (0.25, True, 2)


# -- shrink --------------------------------------------------------------------------------------
def test_shrink_walks_the_inputs_then_the_horizon(runner):
    """Fails (q_err) while tau3 and q0[3] are set and t_end > 0.3. Runs, in order: the case (1);
    each of tau1, omega_x, omega_z, alpha_d2, b_motor, m, bob_inertia, q0[0] goes, each after
    tau3 is tried again first (2-16); tau3, q0[3] stay and q0[8] goes (17-19); tau3, q0[3]
    (20, 21); t_end 1.0 and 0.5 fail, 0.25 passes (22-24); tau3, q0[3] again (25, 26); 0.25
    again (27)."""
    r = runner(lambda c: {"q_err"} if c.tau[2] and c.q0[3] and c.t_end > 0.3 else set())
    case = _rich()
    got = sweep.shrink(case, ENGINE, mutation="m1", timeout=7.0)
    want_case = _bare(q0=(0.0, 1.2, 0.0, 0.7, 0.0, 0.0, 0.0, 0.0, 0.0),
                      tau=(0.0, 0.0, 0.2, 0.0), t_end=0.5)
    assert got["case"] == dataclasses.asdict(want_case)
    assert got["case"]["index"] == -1
    assert got["removed"] == ["tau1", "omega_x", "omega_z", "alpha_d2", "b_motor", "m",
                              "bob_inertia", "q0[0]", "q0[8]", "t_end/2", "t_end/2"]
    assert got["runs"] == 27 == len(r.calls)
    assert {k: got[k] for k in ("engine", "seed", "mutation", "failing", "nonzero_before",
                                "nonzero_after", "t_end_before", "t_end_after")} == {
        "engine": ENGINE, "seed": 17, "mutation": "m1", "failing": ["q_err"],
        "nonzero_before": 11, "nonzero_after": 2, "t_end_before": 2.0, "t_end_after": 0.5}
    assert all((c["engines"], c["mutation"], c["timeout"]) == ((ENGINE,), "m1", 7.0)
               for c in r.calls)
    assert r.calls[0]["case"] == case
    assert got["pytest"] == sweep.pytest_case(want_case, ENGINE, mutation="m1",
                                              name="sweep_17")


def test_shrink_starts_over_after_halving(runner):
    """Fails while tau3 is set and 0.25 <= t_end, and with omega_x zero only once t_end <= 0.5:
    the case (1); tau3, omega_x stay (2, 3); 0.5 and 0.25 fail, 0.125 passes (4-6); then tau3
    stays and omega_x goes (7, 8); tau3 (9); 0.125 (10)."""
    runner(lambda c: {"q_err"} if c.tau[2] and (c.omega[0] or c.t_end <= 0.5)
           and c.t_end >= 0.25 else set())
    got = sweep.shrink(_bare(tau=(0.0, 0.0, 0.2, 0.0), omega=(0.3, 0.0, 0.0)), ENGINE)
    assert got["removed"] == ["t_end/2", "t_end/2", "omega_x"]
    assert got["runs"] == 10
    assert got["case"] == dataclasses.asdict(_bare(tau=(0.0, 0.0, 0.2, 0.0), t_end=0.25))
    assert (got["nonzero_before"], got["nonzero_after"]) == (2, 1)
    assert got["mutation"] is None


def test_shrink_keeps_a_failure_of_the_original_quantities(runner):
    """q_err while tau3 is set, energy while omega_z is, extra once tau1 is zero (not an original
    failure), each only while t_end >= 0.5: tau1 goes (q_err, energy kept: 2), tau3 goes
    (energy: 3), omega_z stays (4); 0.5 fails, 0.25 not (5, 6); omega_z (7); 0.25 (8)."""
    def rule(c):
        if c.t_end < 0.5:
            return set()
        return ({"q_err"} if c.tau[2] else set()) | ({"energy"} if c.omega[2] else set()) \
            | ({"extra"} if not c.tau[0] else set())
    r = runner(rule)
    got = sweep.shrink(_bare(tau=(0.1, 0.0, 0.2, 0.0), omega=(0.0, 0.0, 0.5)), ENGINE)
    assert got["failing"] == ["energy"]
    assert got["removed"] == ["tau1", "tau3", "t_end/2"]
    assert got["runs"] == 8 == len(r.calls)
    assert got["case"]["omega"] == (0.0, 0.0, 0.5) and got["case"]["t_end"] == 0.5


def test_shrink_stops_at_max_runs(runner):
    """A case fails while its set inputs are a leading run of the simplification order, so each
    step tries every input and only the last goes: 24 + 23 + ... runs, cut off at 200 by default
    (and at the max_runs given)."""
    case = _bare(q0=(0.1, 1.2, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8), omega=(0.1, 0.2, 0.3),
                 alpha_d=(0.1, 0.2, 0.3, 0.4), tau=(0.1, 0.2, 0.3, 0.1), b_motor=0.01,
                 b_roll=0.01, m=0.5, r_p=0.65, bob_inertia=1e-4)
    order = [label for label, _ in sweep.simplifications(case)]
    assert len(order) == 24

    def rule(c):
        left = {label for label, _ in sweep.simplifications(c)}
        flags = [label in left for label in order]
        return {"q_err"} if flags == sorted(flags, reverse=True) else set()
    runner(rule)
    got = sweep.shrink(case, ENGINE)
    assert got["runs"] == 200
    # 1 + 24 + 23 + ... + 15 = 196 runs took the last 10 inputs; 4 of the next 14 runs are left
    assert got["removed"] == order[::-1][:10]
    assert sweep.shrink(case, ENGINE, max_runs=26)["runs"] == 26
    assert sweep.shrink(case, ENGINE, max_runs=26)["removed"] == order[-1:]


def test_shrink_of_a_passing_case_says_which(runner):
    runner(lambda c: set())
    with pytest.raises(ValueError, match=r"^shrink: case seed 17 does not fail on fake$"):
        sweep.shrink(_bare(), ENGINE)


def test_shrink_default_timeout_is_the_documented_one(runner):
    r = runner(lambda c: {"q_err"} if c.tau[2] else set())
    sweep.shrink(_bare(tau=(0.0, 0.0, 0.2, 0.0)), ENGINE)
    assert {c["timeout"] for c in r.calls} == {300.0}  # docs: the default --timeout, 300 s
    assert {c["mutation"] for c in r.calls} == {None}


# -- pytest_case ---------------------------------------------------------------------------------
def test_pytest_case_is_the_documented_text():
    case = _bare(tau=(0.0, 0.0, 0.2, 0.0), t_end=0.5, index=3)
    got = sweep.pytest_case(case, "my-engine", mutation="bob_mass", name="sweep_17")
    assert got == (
        "def test_sweep_17_my_engine():\n"
        '    """Shrunk from crossval sweep case seed 17 (planted bug bob_mass)."""\n'
        "    from crossval.families.scenarios.sweep import Case, run_case\n"
        "\n"
        "    case = Case(\n"
        "        seed=17,\n"
        "        q0=(0.0, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),\n"
        "        omega=(0.0, 0.0, 0.0),\n"
        "        alpha_d=(0.0, 0.0, 0.0, 0.0),\n"
        "        tau=(0.0, 0.0, 0.2, 0.0),\n"
        "        t_end=0.5,\n"
        "        m=0.25,\n"
        "        r_p=0.816496580927726,\n"
        "        bob_inertia=1e-12,\n"
        "        b_motor=0.0,\n"
        "        b_roll=0.0)\n"
        "    rows = run_case(case, ('my-engine',), mutation='bob_mass')\n"
        "    row = next(r for r in rows if r['engine'] == 'my-engine')\n"
        "    assert row['status'] == 'pass', (row['failing'], row['message'])\n")
    plain = sweep.pytest_case(case, "e2")
    assert plain.startswith("def test_sweep_case_e2():\n"
                            '    """Shrunk from crossval sweep case seed 17."""\n')
    assert "    rows = run_case(case, ('e2',))\n" in plain


def test_pytest_case_runs_and_rebuilds_the_case(runner):
    case = _rich()
    r = runner(lambda c: set())
    for mutation in ("m1", None):
        ns: dict = {}
        exec(sweep.pytest_case(case, ENGINE, mutation=mutation, name="sweep_17"), ns)
        ns["test_sweep_17_fake"]()
        assert r.calls[-1]["case"] == dataclasses.replace(case, index=-1)
        assert (r.calls[-1]["engines"], r.calls[-1]["mutation"]) == ((ENGINE,), mutation)
    runner(lambda c: {"q_err"})
    ns = {}
    exec(sweep.pytest_case(case, ENGINE), ns)
    with pytest.raises(AssertionError):
        ns["test_sweep_case_fake"]()


# -- the part -----------------------------------------------------------------------------------
def test_part_case_and_cases_keep_the_horizon_and_the_indices():
    part = sweep.PART
    assert part.case(12345) == sweep.make_case(12345, 1.0)  # the default t_end, 1 s
    assert part.case(12345, 0.5) == sweep.make_case(12345, 0.5)
    assert part.case(12345, 0.5).t_end == 0.5
    assert [c.index for c in part.cases(2, 7)] == [0, 1]
    assert [c.t_end for c in part.cases(2, 7)] == [1.0, 1.0]
    got = part.cases(2, 7, first_index=3, t_end=0.25)
    assert [c.index for c in got] == [3, 4] and [c.t_end for c in got] == [0.25, 0.25]
    assert [c.seed for c in got] == sweep.case_seeds(2, 7)


@pytest.mark.parametrize("t_end", [0, 0.0, -1.0, math.inf, math.nan, "1"])
def test_part_cases_refuse_a_horizon_that_is_not_positive_and_finite(t_end):
    with pytest.raises(ParameterError, match=r"^t_end: .* must be a finite number > 0$"):
        sweep.PART.cases(1, 7, t_end=t_end)


def test_part_settings_give_the_samples_and_their_spacing():
    part = sweep.PART
    assert part.settings(5, None) == {"t_end": 1.0, "n_samples": 101, "sample_spacing_s": 0.01}
    got = part.settings(5, 0.125)  # 13 samples (12.5 rounds to even), 0.125 / 12 s apart
    assert got == {"t_end": 0.125, "n_samples": 13, "sample_spacing_s": 0.125 / 12}
    assert part.settings(5, 2.0)["sample_spacing_s"] == pytest.approx(0.01, rel=1e-12)


def test_part_run_case_and_shrink_pass_everything_on(monkeypatch):
    calls = []
    monkeypatch.setattr(sweep, "run_case", lambda *a, **kw: calls.append(("run", a, kw)) or [])
    monkeypatch.setattr(sweep, "shrink", lambda *a, **kw: calls.append(("shrink", a, kw)) or {})
    case = _bare()
    sweep.PART.run_case(case, ("e1",), mutation="m", timeout=9.0)
    sweep.PART.shrink(case, "e1", mutation="m", timeout=9.0)
    sweep.PART.run_case(case)
    assert calls == [("run", (case, ("e1",)), {"mutation": "m", "timeout": 9.0}),
                     ("shrink", (case, "e1"), {"mutation": "m", "timeout": 9.0}),
                     ("run", (case, None), {"mutation": None, "timeout": 300.0})]
