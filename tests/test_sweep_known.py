"""Known-answer cases in the sweep (crossval.families.known.sweep): the set-ups' keyword
parameters keep today's defaults, the draw is reproducible from its seed and stays in its
ranges, rows carry the table's bounds, planted bugs fail, and ``crossval sweep --known``."""

import csv
import dataclasses
import itertools
import json
import math

import numpy as np
import pytest

from crossval import cli, lagrangian
from crossval.checks.tolerances import tolerance
from crossval.errors import ParameterError
from crossval.families.common.sweep_cases import BOB_INERTIA_LEVELS, MASS_LEVELS, ROD_LEVELS
from crossval.families.known import sweep as known
from crossval.families.scenarios.sweep import case_seeds
from crossval.foundations.params import PAPER
from crossval.known import cases
from crossval.studies.sweep.summary import format_summary, sweep_summary

#: A sweep seed whose first three known-answer cases are on the paper robot (no shape search
#: for a new robot: the CLI test stays fast): routh, straight_line, sliding.
FAST_SEED = 4


def _same(a, b) -> bool:
    """Exact equality of set-up values (arrays, tuples, dicts, floats)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if dataclasses.is_dataclass(a):
        return all(_same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    return a == b


# -- set-up parameters -----------------------------------------------------------------------------
def test_default_parameters_give_todays_setups():
    explicit = {"straight_line": cases.straight_line(PAPER, speed=1.0),
                "rocking_1": cases.rocking(PAPER, 1, amplitude=2e-3),
                "rocking_2": cases.rocking(PAPER, 2, amplitude=2e-3),
                "slope": cases.slope(PAPER, beta=0.1),
                "routh": cases.routh(PAPER, tilt=0.5, spin=4.0, roll=1.0)}
    for name, s in explicit.items():
        assert _same(cases.setup(name, PAPER, "exact"), s), name
        assert _same(cases.setup(name, PAPER, "exact", **dict(
            known.make_known_case(1, known=name).parameters)), s) == name.startswith("rocking")
    # today's values, written out
    assert explicit["straight_line"].extra == {"v0": 1.0 * PAPER.R}
    assert explicit["rocking_1"].extra["amplitudes"] == [2e-3, 1e-3]
    g = PAPER.g
    assert explicit["slope"].gravity == (g * math.sin(0.1), 0.0, -g * math.cos(0.1))
    assert _same(cases.setup("sliding", PAPER, "contact", 0.8), cases.sliding(PAPER, 0.8))


def test_parameters_change_the_setup_and_are_checked():
    s = cases.setup("straight_line", PAPER, "exact", speed=2.0)
    assert s.extra["v0"] == 2.0 * PAPER.R and s.runs[0][1][3] == 2.0 * PAPER.R
    s = cases.setup("slope", PAPER, "exact", beta=0.25)
    assert s.expected["acceleration"] > 2.4 * cases.slope(PAPER).expected["acceleration"]
    s = cases.setup("routh", PAPER, "exact", tilt=0.5, spin=-4.0, roll=1.0)
    assert not _same(s.runs, cases.routh(PAPER).runs)
    with pytest.raises(ParameterError, match="unknown parameter 'beta'"):
        cases.setup("straight_line", PAPER, "exact", beta=0.2)
    with pytest.raises(ParameterError, match="it takes: none"):
        cases.setup("sliding", PAPER, "contact", 0.8, speed=1.0)
    with pytest.raises(ParameterError, match="speed=nan must be a finite number"):
        cases.setup("straight_line", PAPER, "exact", speed=math.nan)


# -- the draw --------------------------------------------------------------------------------------
def test_draw_is_reproducible_from_its_seed():
    kcs = known.make_known_cases(20, seed=123)
    seeds = known.known_seeds(20, 123)
    assert [k.seed for k in kcs] == seeds and [k.index for k in kcs] == list(range(20))
    for k, s in enumerate(seeds):
        assert known.make_known_case(s, index=k) == kcs[k]
    assert known.make_known_cases(20, seed=123, first_index=5)[0] == dataclasses.replace(kcs[0],
                                                                                       index=5)
    assert known.make_known_cases(20, seed=124) != kcs
    assert not set(seeds) & set(case_seeds(20, 123))  # not the random scenarios' seeds


def test_draw_stays_in_its_ranges():
    kcs = known.make_known_cases(300, seed=9)
    assert {k.known for k in kcs} == set(cases.CASES)
    assert 0.3 < np.mean([k.varied for k in kcs]) < 0.7
    for k in kcs:
        p = k.overrides
        assert set(p) == set(cases.PARAMETERS[k.known])
        if k.varied:
            assert k.m in MASS_LEVELS and k.r_p in ROD_LEVELS and k.bob_inertia in BOB_INERTIA_LEVELS
        if k.known == "straight_line":
            assert known.SPEED_RANGE[0] <= p["speed"] <= known.SPEED_RANGE[1]
        elif k.known == "slope":
            assert 0.02 <= p["beta"] <= 0.3
        elif k.known.startswith("rocking"):
            assert p["amplitude"] == cases.ROCKING_AMPLITUDE
        elif k.known == "routh":
            assert known.ROUTH_TILT_RANGE[0] <= p["tilt"] <= known.ROUTH_TILT_RANGE[1]
            assert known.ROUTH_SPIN_RANGE[0] <= abs(p["spin"]) <= known.ROUTH_SPIN_RANGE[1]
            assert known.ROUTH_ROLL_RANGE[0] <= p["roll"] <= known.ROUTH_ROLL_RANGE[1]
    # a forced case keeps the robot of the seed's stream
    forced = known.make_known_case(kcs[0].seed, known="slope")
    assert (forced.m, forced.r_p, forced.known) == (kcs[0].m, kcs[0].r_p, "slope")
    with pytest.raises(ParameterError, match="unknown case 'bowling'"):
        known.make_known_case(1, known="bowling")


def test_routh_corners_keep_motor_axis_1_clear_of_the_vertical():
    # the corners of the draw's box (largest tilt and roll, smallest and largest spin) on the
    # paper robot; 50 random draws over the robot levels at the default tolerances measured
    # min |sin theta| = 0.46 (module docstring); rtol 1e-9 keeps this test fast
    tilt, roll = known.ROUTH_TILT_RANGE[1], max(map(abs, known.ROUTH_ROLL_RANGE))
    for spin, sign in itertools.product(known.ROUTH_SPIN_RANGE, (1.0, -1.0)):
        s = cases.setup("routh", PAPER, "exact", tilt=tilt, spin=spin, roll=sign * roll)
        tr = lagrangian.simulate(s.runs[0], s.t_end, params=PAPER, n_samples=401, locked=True,
                                 rtol=1e-9, atol=1e-11)
        assert tr.t[-1] == s.t_end
        assert np.min(np.abs(np.sin(tr.q[:, 1]))) >= known.ROUTH_MIN_SIN, (spin, sign)


# -- rows ------------------------------------------------------------------------------------------
def test_rows_carry_the_table_bounds():
    kc = known.KnownCase(seed=7, known="rocking_1", parameters=(("amplitude", 2e-3),),
                         m=0.5, r_p=0.5, index=3)  # a robot other than the presets: same bound
    rows = known.run_known_case(kc, ("mujoco",))
    assert [r["engine"] for r in rows] == ["lagrangian", "mujoco"]
    for r in rows:
        assert r["bound_known_answer"] == tolerance("known_answer", r["engine"], "rocking_1").bound
        assert r["status"] == "pass" and r["failing"] == ""
        assert 0 < r["known_answer"] <= r["bound_known_answer"]
        assert r["worst_ratio"] == r["known_answer"] / r["bound_known_answer"]
        assert (r["kind"], r["known"], r["case"], r["seed"]) == ("rocking_1", "rocking_1", 3, 7)
        assert abs(r["known_d"] - 0.2722) < 1e-4 * PAPER.R  # 4 m r_p |...| / M_t, this robot
        assert json.loads(r["known_expected"])["omega"] > 0 and r["t_end"] > 0
    # sliding applies to contact models only: the exact reference is a skipped row
    rows = known.run_known_case(known.KnownCase(seed=8, known="sliding"), ("mujoco",))
    assert [r["status"] for r in rows] == ["skipped", "pass"]
    assert math.isnan(rows[0]["bound_known_answer"])
    assert rows[1]["bound_known_answer"] == tolerance("known_answer", "mujoco", "sliding").bound
    s = sweep_summary({"settings": {"n": 1, "known": 1}, "rows": rows})
    assert s["distributions"]["mujoco"]["known_answer"]["sliding"]["bound"] == 0.2
    assert "lagrangian" not in s["distributions"] or not s["distributions"]["lagrangian"]


def test_a_planted_bug_fails_its_row():
    # the engine's model with 1.05 m bobs, the formula with the true robot
    kc = known.KnownCase(seed=5, known="rocking_1", parameters=(("amplitude", 2e-3),))
    rows = known.run_known_case(kc, ("mujoco",), mutation="bob_mass:mujoco")
    assert [r["status"] for r in rows] == ["pass", "fail"]
    assert rows[1]["failing"] == "known_answer" and rows[1]["known_answer"] > 1e-3
    assert "known_answer mismatch (mujoco, rocking_1" in rows[1]["message"]
    s = sweep_summary({"settings": {"n": 1, "known": 1}, "rows": rows})
    assert not s["ok"] and s["worst"][0]["command"] == "crossval sweep --known-case 5"
    assert "case -1 (rocking_1) mujoco fail" in format_summary(s)


def test_a_wrong_formula_value_fails_its_row():
    from crossval.families.common.sweep_engines import get_cached_engine

    kc = known.KnownCase(seed=6, known="slope", parameters=(("beta", 0.2),))
    res = cases.run_case("slope", get_cached_engine("mujoco", PAPER), PAPER, beta=0.2)
    assert known.known_row(kc, "mujoco", res)["status"] == "pass"
    a, a_wrong = res["measured"]["acceleration"], 1.000001 * res["expected"]["acceleration"]
    wrong = {**res, "error": abs(a - a_wrong) / a_wrong}  # the formula off by 1e-6
    row = known.known_row(kc, "mujoco", wrong)
    assert row["status"] == "fail" and row["known_answer"] > 1e-7
    nan = known.known_row(kc, "mujoco", {**res, "error": math.nan})  # no measurement
    assert nan["status"] == "fail" and nan["worst_ratio"] == math.inf


# -- the command line ------------------------------------------------------------------------------
def test_cli_runs_known_cases(tmp_path, capsys):
    argv = ["sweep", "--known", "3", "--seed", str(FAST_SEED), "--engines", "mujoco",
            "--scheduler", "serial", "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert "sweep: 3 cases (3 known-answer), seed 4, t_end per case" in out
    with (tmp_path / "sweep_results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6 and {r["engine"] for r in rows} == {"lagrangian", "mujoco"}
    assert sorted(r["known"] for r in rows) == sorted(2 * [k.known for k in
                                                           known.make_known_cases(3, FAST_SEED)])
    summary = json.loads((tmp_path / "sweep_summary.json").read_text())
    assert summary["ok"] and summary["settings"]["known"] == 3
    assert set(summary["distributions"]["mujoco"]["known_answer"]) == {"routh", "straight_line",
                                                                        "sliding"}
    assert all(w["command"].startswith("crossval sweep --known-case ") for w in summary["worst"])
    # the worst row's command reruns it alone, to the same error
    row = next(r for r in rows if r["known"] == "straight_line" and r["engine"] == "mujoco")
    assert cli.main(["sweep", "--known-case", row["seed"], "--engines", "mujoco"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[0])["known"] == "straight_line"
    again = known.run_known_case(known.make_known_case(int(row["seed"])), ("mujoco",))[1]
    assert again["known_answer"] == float(row["known_answer"])


def test_cli_runs_scenarios_and_known_cases_together(tmp_path, capsys):
    argv = ["sweep", "-n", "1", "--t-end", "0.1", "--known", "1", "--seed", str(FAST_SEED),
            "--engines", "mujoco", "--scheduler", "serial", "--shrink", "0", "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    assert "sweep: 2 cases (1 known-answer)" in capsys.readouterr().out
    with (tmp_path / "sweep_results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert sorted((r["case"], r["kind"]) for r in rows) == sorted(
        2 * [("0", sweep_kind(FAST_SEED)), ("1", "routh")])
    summary = json.loads((tmp_path / "sweep_summary.json").read_text())
    assert (summary["settings"]["n"], summary["settings"]["known"]) == (2, 1)
    assert cli.main(["sweep", "--known", "-1", "--out", str(tmp_path)]) == 2


def sweep_kind(seed: int) -> str:
    from crossval.families.scenarios.sweep import make_cases

    return make_cases(1, seed, 0.1)[0].kind
