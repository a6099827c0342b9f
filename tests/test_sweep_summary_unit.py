"""Unit tests of the sweep's summary (crossval/studies/sweep/summary.py) and of ``Case.as_dict``.

Hand-built rows only (:func:`crossval.families.common.rows.make_row`), no simulation and no Dask:
the whole file runs in about a second. The fixture is a sweep of 3 cases x 3 models (the
Lagrangian reference, pinocchio and drake) with one ``error`` row, one ``timeout``, one
``fail``, passes and one flagged ``skipped`` row, values sitting exactly ON their bound (so that
``<`` / ``<=`` and ``>`` / ``>=`` differ), two different bounds in one distribution, a check the
pipeline added (``spin_rate``) and a column that is not a check (``scale_m``).

This file is the fast test selection of mutation testing of summary.py: every formatted line is
pinned character for character, every count and statistic exactly (the statistics are computed
by hand, numpy's default linear quantile: x[k] + f (x[k+1] - x[k]) at position 0.9 (n - 1)), and
every branch is taken both ways (no execution / no settings / no shrunk failures, empty input).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math

import numpy as np
import pytest

from crossval.families.common.rows import make_row, sort_rows
from crossval.families.common.sweep_cases import DEFAULT_T_END
from crossval.families.scenarios.sweep import KINDS, Case, make_case
from crossval.foundations import jsonio
from crossval.studies.sweep import summary as sm

NAN, INF = math.nan, math.inf

# ---------------------------------------------------------------------------------------------
# The synthetic sweep
# ---------------------------------------------------------------------------------------------

SEED0, SEED1, SEED2 = 8058687609342330725, 202, 303  # case 0 has a full 63-bit seed
SETTINGS = {"n": 3, "seed": 7, "engines": ["pinocchio", "drake"], "t_end": 0.5,
            "timeout_s": 5.0, "mutation": None}
EXECUTION = {"scheduler": "serial", "n_workers": 1, "wall_s": 12.34, "cases_per_s": 0.2431,
             "case_wall_s": [1.0, 2.0, 3.0]}
FLAG = "contact_unsafe: lift-off at t = 0 s"


def case(seed: int, tau: tuple, index: int) -> Case:
    return Case(seed=seed, q0=(0.1, 1.2, 0.3, 0.0, 0.0, 0.5, -0.5, 1.0, -1.0),
                omega=(0.5, -0.25, 0.125), alpha_d=(0.1, 0.0, -0.1, 0.2), tau=tau, t_end=0.5,
                index=index)


C0 = case(SEED0, (0.0, 0.0, 0.0, 0.0), 0)  # free
C1 = case(SEED1, (0.1, 0.0, -0.2, 0.3), 1)  # torque
C2 = case(SEED2, (0.0, 0.25, 0.0, 0.0), 2)  # torque


def sweep_rows() -> list[dict]:
    """Nine rows, worst first (as :func:`sort_rows` leaves them)."""
    return [
        make_row(C0, "drake", "error", message="ValueError: bad input, x < 0"),
        make_row(C1, "drake", "timeout", message="CaseTimeout: case over 5 s (in drake)"),
        make_row(C1, "pinocchio", "fail", failing="trajectory_state", worst_ratio=1.5,
                 horizon=0.5, trajectory_state=3e-6, bound_trajectory_state=2e-6,
                 spin_rate=0.25, bound_spin_rate=0.5),
        make_row(C2, "lagrangian", "pass", worst_ratio=1.0, horizon=0.5, energy_drift=5e-7,
                 bound_energy_drift=1e-6, constraint_residual=1e-9,  # ON its bound
                 bound_constraint_residual=1e-9),
        make_row(C2, "pinocchio", "pass", worst_ratio=1.0, horizon=0.5,
                 trajectory_state=1e-6, bound_trajectory_state=1e-6,  # ON its (other) bound
                 spin_rate=0.125, bound_spin_rate=0.5, scale_m=2.0),
        make_row(C1, "lagrangian", "pass", worst_ratio=0.2, horizon=0.5, energy_drift=2e-7,
                 bound_energy_drift=1e-6, constraint_residual=3e-12,
                 bound_constraint_residual=1e-9),
        make_row(C0, "pinocchio", "pass", worst_ratio=0.1, horizon=0.5, trajectory_state=1e-7,
                 bound_trajectory_state=1e-6),
        make_row(C0, "lagrangian", "pass", worst_ratio=0.04, horizon=0.5, energy_drift=4e-8,
                 bound_energy_drift=1e-6, constraint_residual=1e-12,
                 bound_constraint_residual=1e-9),
        make_row(C2, "drake", "skipped", flag=FLAG, horizon=0.0,
                 message="nothing to compare before lift-off"),
    ]


def sweep_results() -> dict:
    return {"settings": dict(SETTINGS), "execution": dict(EXECUTION), "rows": sweep_rows()}


def assert_same(actual, expected, where="value"):
    """Equal with the same types and key order; NaN equals NaN; floats to 1e-12 relative."""
    assert type(actual) is type(expected), (where, actual, expected)
    if isinstance(expected, dict):
        assert list(actual) == list(expected), (where, list(actual), list(expected))
        for k in expected:
            assert_same(actual[k], expected[k], f"{where}[{k!r}]")
    elif isinstance(expected, (list, tuple)):
        assert len(actual) == len(expected), (where, actual, expected)
        for i, (a, e) in enumerate(zip(actual, expected)):
            assert_same(a, e, f"{where}[{i}]")
    elif isinstance(expected, float) and math.isnan(expected):
        assert math.isnan(actual), (where, actual)
    elif isinstance(expected, float):
        assert actual == pytest.approx(expected, rel=1e-12, abs=0.0), (where, actual, expected)
    else:
        assert actual == expected, (where, actual, expected)


def st(n, mn, med, p90, mx, bound, exceed, holds, over) -> dict:
    return {"n": n, "min": mn, "median": med, "p90": p90, "max": mx, "bound": bound,
            "exceed": exceed, "holds": holds, "max_over_bound": over}


def one(v, bound) -> dict:
    """The distribution of a single compared value."""
    return st(1, v, v, v, v, bound, int(v > bound), v <= bound, v / bound)


#: The fixture's counts, hand-counted from sweep_rows().
COUNTS = {
    "lagrangian": {"error": 0, "timeout": 0, "fail": 0, "pass": 3, "skipped": 0, "flagged": 0,
                   "total": 3},
    "drake": {"error": 1, "timeout": 1, "fail": 0, "pass": 0, "skipped": 1, "flagged": 1,
              "total": 3},
    "pinocchio": {"error": 0, "timeout": 0, "fail": 1, "pass": 2, "skipped": 0, "flagged": 0,
                  "total": 3},
}

#: The fixture's distributions, by hand: torque rows of case 1 and case 2, free rows of case 0.
DISTRIBUTIONS = {
    "lagrangian": {
        "energy_drift": {
            "free": one(4e-8, 1e-6),
            "torque": st(2, 2e-7, (2e-7 + 5e-7) / 2, 2e-7 + 0.9 * (5e-7 - 2e-7), 5e-7, 1e-6, 0,
                         True, 0.5)},
        "constraint_residual": {
            "free": one(1e-12, 1e-9),
            "torque": st(2, 3e-12, (3e-12 + 1e-9) / 2, 3e-12 + 0.9 * (1e-9 - 3e-12), 1e-9, 1e-9,
                         0, True, 1.0)},  # the value on the bound holds and does not exceed
    },
    "drake": {},  # nothing compared: an error, a timeout, a skipped row
    "pinocchio": {
        "trajectory_state": {
            "free": one(1e-7, 1e-6),
            "torque": st(2, 1e-6, 2e-6, 1e-6 + 0.9 * 2e-6, 3e-6, [1e-6, 2e-6], 1, False, 1.5)},
        "spin_rate": {  # a check the pipeline added: after the built-in quantities
            "torque": st(2, 0.125, 0.1875, 0.125 + 0.9 * 0.125, 0.25, 0.5, 0, True, 0.5)},
    },
}


def worst_entry(c: Case, engine, status, failing="", flag="", worst_ratio=NAN, message="",
                command="", quantity="") -> dict:
    return {"case": c.index, "seed": c.seed, "engine": engine, "status": status,
            "failing": failing, "flag": flag, "worst_ratio": worst_ratio,
            "worst_quantity": quantity, "message": message, "command": command}


WORST = [
    worst_entry(C0, "drake", "error", message="ValueError: bad input, x < 0",
                command=f"crossval sweep --case {SEED0} --t-end 0.5 --engines drake"),
    worst_entry(C1, "drake", "timeout", message="CaseTimeout: case over 5 s (in drake)",
                command="crossval sweep --case 202 --t-end 0.5 --engines drake"),
    worst_entry(C1, "pinocchio", "fail", failing="trajectory_state", worst_ratio=1.5,
                command="crossval sweep --case 202 --t-end 0.5 --engines pinocchio",
                quantity="trajectory_state"),
    worst_entry(C2, "lagrangian", "pass", worst_ratio=1.0,
                command="crossval sweep --case 303 --t-end 0.5", quantity="constraint_residual"),
    worst_entry(C2, "pinocchio", "pass", worst_ratio=1.0,
                command="crossval sweep --case 303 --t-end 0.5 --engines pinocchio",
                quantity="trajectory_state"),
    worst_entry(C1, "lagrangian", "pass", worst_ratio=0.2,
                command="crossval sweep --case 202 --t-end 0.5", quantity="energy_drift"),
    worst_entry(C0, "pinocchio", "pass", worst_ratio=0.1,
                command=f"crossval sweep --case {SEED0} --t-end 0.5 --engines pinocchio",
                quantity="trajectory_state"),
    worst_entry(C0, "lagrangian", "pass", worst_ratio=0.04,
                command=f"crossval sweep --case {SEED0} --t-end 0.5", quantity="energy_drift"),
    worst_entry(C2, "drake", "skipped", flag=FLAG, message="nothing to compare before lift-off",
                command="crossval sweep --case 303 --t-end 0.5 --engines drake"),
]

HEADER_LINES = [
    "sweep: 3 cases, seed 7, t_end 0.5 s, engines pinocchio drake",
    "ran on serial with 1 worker(s) in 12.3 s (0.24 cases/s)",
]
COUNT_LINES = [
    "model        pass  fail error timeout skipped flagged",
    "lagrangian      3     0     0       0       0       0",
    "drake           0     0     1       1       1       1",
    "pinocchio       2     1     0       0       0       0",
]
DISTRIBUTION_LINES = [
    "model      quantity            kind      n       min    median       p90       max    bound  holds",
    "lagrangian energy_drift        free      1  4.00e-08  4.00e-08  4.00e-08  4.00e-08    1e-06  yes",
    "lagrangian energy_drift        torque    2  2.00e-07  3.50e-07  4.70e-07  5.00e-07    1e-06  yes",
    "lagrangian constraint_residual free      1  1.00e-12  1.00e-12  1.00e-12  1.00e-12    1e-09  yes",
    "lagrangian constraint_residual torque    2  3.00e-12  5.02e-10  9.00e-10  1.00e-09    1e-09  yes",
    "pinocchio  trajectory_state    free      1  1.00e-07  1.00e-07  1.00e-07  1.00e-07    1e-06  yes",
    "pinocchio  trajectory_state    torque    2  1.00e-06  2.00e-06  2.80e-06  3.00e-06 1e-06/2e-06"
    "  NO (1 over, max 1.5x)",
    "pinocchio  spin_rate           torque    2  1.25e-01  1.88e-01  2.37e-01  2.50e-01    5e-01  yes",
]
WORST_LINES = [
    "worst cases:",
    f"  case 0 drake error  ValueError: bad input, x < 0\n"
    f"    crossval sweep --case {SEED0} --t-end 0.5 --engines drake",
    "  case 1 drake timeout  CaseTimeout: case over 5 s (in drake)\n"
    "    crossval sweep --case 202 --t-end 0.5 --engines drake",
    "  case 1 pinocchio fail 1.5x the trajectory_state bound trajectory_state\n"
    "    crossval sweep --case 202 --t-end 0.5 --engines pinocchio",
    "  case 2 lagrangian pass 1x the constraint_residual bound pass\n"
    "    crossval sweep --case 303 --t-end 0.5",
    "  case 2 pinocchio pass 1x the trajectory_state bound pass\n"
    "    crossval sweep --case 303 --t-end 0.5 --engines pinocchio",
    "  case 1 lagrangian pass 0.2x the energy_drift bound pass\n"
    "    crossval sweep --case 202 --t-end 0.5",
    "  case 0 pinocchio pass 0.1x the trajectory_state bound pass\n"
    f"    crossval sweep --case {SEED0} --t-end 0.5 --engines pinocchio",
    "  case 0 lagrangian pass 0.04x the energy_drift bound pass\n"
    f"    crossval sweep --case {SEED0} --t-end 0.5",
    "  case 2 drake skipped  nothing to compare before lift-off"
    " [contact_unsafe: lift-off at t = 0 s]\n"
    "    crossval sweep --case 303 --t-end 0.5 --engines drake",
]

SHRUNK = {"engine": "pinocchio", "seed": SEED1, "mutation": None, "case": {}, "runs": 17,
          "failing": ["trajectory_state"], "removed": [], "nonzero_before": 9,
          "nonzero_after": 2, "t_end_before": 0.5, "t_end_after": 0.125,
          "pytest": "def test_sweep_202_pinocchio():\n    pass\n"}
SHRUNK_LINES = [
    "shrunk failure (pinocchio, case seed 202, 17 runs): 9 -> 2 nonzero inputs, "
    "t_end 0.5 -> 0.125 s; fails ['trajectory_state']",
    "def test_sweep_202_pinocchio():\n    pass\n",
]


def test_the_fixture_is_worst_first_as_sort_rows_leaves_it():
    rows = sweep_rows()
    assert [(r["case"], r["engine"]) for r in sort_rows(rows)] == \
        [(r["case"], r["engine"]) for r in rows]
    assert [r["kind"] for r in rows] == ["free", "torque", "torque", "torque", "torque",
                                         "torque", "free", "free", "torque"]
    assert (sm.CSV_NAME, sm.JSON_NAME, KINDS) == \
        ("sweep_results.csv", "sweep_summary.json", ("free", "torque"))


# ---------------------------------------------------------------------------------------------
# counts, statistics, distributions
# ---------------------------------------------------------------------------------------------

def test_counts_per_status_flagged_and_total():
    rows = sweep_rows()
    for engine, expected in COUNTS.items():
        assert_same(sm._counts([r for r in rows if r["engine"] == engine]), expected, engine)
    assert_same(sm._counts(rows), {"error": 1, "timeout": 1, "fail": 1, "pass": 5,
                                   "skipped": 1, "flagged": 1, "total": 9})
    assert_same(sm._counts([]), {"error": 0, "timeout": 0, "fail": 0, "pass": 0, "skipped": 0,
                                 "flagged": 0, "total": 0})


def test_finite():
    assert sm._finite(0.0) and sm._finite(-2) and sm._finite(1e300) and sm._finite(np.float64(1))
    for x in (NAN, INF, -INF, None, "1.0", np.float64("nan")):
        assert not sm._finite(x), x


def test_stats_by_hand():
    # sorted 1 2 3 4 10: median the middle one, p90 at position 0.9 * 4 = 3.6 (4 + 0.6 * 6)
    assert_same(sm._stats([10.0, 2.0, 4.0, 1.0, 3.0]),
                {"n": 5, "min": 1.0, "median": 3.0, "p90": 7.6, "max": 10.0})
    # an even count: the median between the middle two; p90 at 0.9 * 3 = 2.7 (3 + 0.7 * 1)
    assert_same(sm._stats([4, 1, 3, 2]), {"n": 4, "min": 1.0, "median": 2.5, "p90": 3.7,
                                          "max": 4.0})
    assert_same(sm._stats([0.5]), {"n": 1, "min": 0.5, "median": 0.5, "p90": 0.5, "max": 0.5})
    # taken as floats (numpy's quantile cannot interpolate booleans)
    assert_same(sm._stats([True, False, True]),
                {"n": 3, "min": 0.0, "median": 1.0, "p90": 1.0, "max": 1.0})


def slip_row(kind: str, status: str, value, bound=5.0, **extra) -> dict:
    c = C1 if kind == "torque" else C0
    return make_row(c, "mujoco", status, slip=value, bound_slip=bound, **extra)


def test_distribution_over_the_compared_rows_of_one_kind():
    rows = [
        slip_row("torque", "pass", 1.0), slip_row("torque", "fail", 10.0),
        slip_row("torque", "pass", 3.0), slip_row("torque", "fail", 4.0),  # failed elsewhere
        slip_row("torque", "pass", 2.0),
        slip_row("torque", "pass", NAN, bound=NAN),  # not checked in this row (as make_row)
        slip_row("torque", "error", 50.0), slip_row("torque", "timeout", 60.0),
        slip_row("torque", "skipped", 70.0), slip_row("torque", "broken", 80.0),
        slip_row("free", "pass", 0.5), slip_row("free", "fail", 0.25),
    ]
    assert_same(sm._distribution(rows, "slip", "torque"),
                st(5, 1.0, 3.0, 7.6, 10.0, 5.0, 1, False, 2.0))
    assert_same(sm._distribution(rows, "slip", "free"),
                st(2, 0.25, 0.375, 0.25 + 0.9 * 0.25, 0.5, 5.0, 0, True, 0.1))
    assert sm._distribution(rows, "orientation", "torque") is None  # NaN in every row
    assert sm._distribution(rows, "no_such_check", "torque") is None  # no such column
    assert sm._distribution([], "slip", "free") is None
    # a check that ran and gave NaN (diverged) or inf (one-sided event) failed: it counts as
    # +inf, exceeds the bound, and the bound does not hold
    for bad in (NAN, math.inf):
        diverged = [slip_row("free", "pass", 0.5), slip_row("free", "fail", bad)]
        assert_same(sm._distribution(diverged, "slip", "free"),
                    st(2, 0.5, math.inf, math.inf, math.inf, 5.0, 1, False, math.inf))
    only_errors = [slip_row("free", s, 1.0) for s in ("error", "timeout", "skipped")]
    assert sm._distribution(only_errors, "slip", "free") is None


def test_distribution_bounds_ties_and_zero_bounds():
    # on the bound: holds, not over it
    on = [slip_row("torque", "pass", 5.0), slip_row("torque", "pass", 1.0)]
    assert_same(sm._distribution(on, "slip", "torque"),
                st(2, 1.0, 3.0, 1.0 + 0.9 * 4.0, 5.0, 5.0, 0, True, 1.0))
    # different bounds: the sorted list of them; the ratio is per row
    two = [slip_row("torque", "pass", 1.0, bound=4.0), slip_row("torque", "pass", 1.0, bound=2.0),
           slip_row("torque", "pass", 3.0, bound=4.0)]
    assert_same(sm._distribution(two, "slip", "torque"),
                st(3, 1.0, 1.0, 1.0 + 0.8 * 2.0, 3.0, [2.0, 4.0], 0, True, 0.75))
    # a zero bound: 0 / 0 is within it (ratio 0), anything above is infinitely over
    zero = [slip_row("free", "pass", 0.0, bound=0.0), slip_row("free", "fail", 2.0, bound=0.0)]
    assert_same(sm._distribution(zero, "slip", "free"),
                st(2, 0.0, 1.0, 1.8, 2.0, 0.0, 1, False, INF))
    zeros = [slip_row("free", "pass", 0.0, bound=0.0)] * 2
    assert_same(sm._distribution(zeros, "slip", "free"),
                st(2, 0.0, 0.0, 0.0, 0.0, 0.0, 0, True, 0.0))


def test_distributions_in_quantity_then_kind_order_with_added_checks_last():
    rows = sweep_rows()
    for engine, expected in DISTRIBUTIONS.items():
        assert_same(sm._distributions([r for r in rows if r["engine"] == engine]), expected,
                    engine)
    # a check the pipeline added, seen in a later row than a built-in one; only bound_ columns
    # name checks (scale_m is a plain column, with a name that slices to the column "m")
    rows = [slip_row("free", "pass", 1.0, tilt=0.5, bound_tilt=1.0, scale_m=2.0),
            slip_row("torque", "pass", 2.0, spin=0.25, bound_spin=0.5, tilt=0.75,
                     bound_tilt=1.0)]
    out = sm._distributions(rows)
    assert list(out) == ["slip", "tilt", "spin"]
    assert {q: list(k) for q, k in out.items()} == \
        {"slip": ["free", "torque"], "tilt": ["free", "torque"], "spin": ["torque"]}
    assert_same(out["tilt"]["torque"], one(0.75, 1.0))
    assert_same(out["spin"]["torque"], one(0.25, 0.5))
    assert sm._distributions([]) == {}


# ---------------------------------------------------------------------------------------------
# commands, worst rows, the summary dict
# ---------------------------------------------------------------------------------------------

def test_reproduce_command():
    s = {"t_end": 0.5}
    assert sm.reproduce_command({"seed": SEED0}, s) == f"crossval sweep --case {SEED0} --t-end 0.5"
    assert sm.reproduce_command(C1, s, "mujoco") == \
        "crossval sweep --case 202 --t-end 0.5 --engines mujoco"
    assert sm.reproduce_command(C2, {"t_end": 0.125, "mutation": "flipped_rolling_sign"},
                                "pinocchio") == ("crossval sweep --case 303 --t-end 0.125 "
                                                 "--engines pinocchio --mutation flipped_rolling_sign")
    assert sm.reproduce_command({"seed": 5}, {"t_end": 2.0, "mutation": "heavy_bob"}) == \
        "crossval sweep --case 5 --t-end 2 --mutation heavy_bob"
    # defaults: DEFAULT_T_END (1 s), no engine, no mutation
    assert DEFAULT_T_END == 1.0
    assert sm.reproduce_command({"seed": 5}, {}) == "crossval sweep --case 5 --t-end 1"
    assert sm.reproduce_command({"seed": 5}, {"t_end": 1e-5, "mutation": None}, "") == \
        "crossval sweep --case 5 --t-end 1e-05"
    assert sm.reproduce_command({"seed": 5}, {"mutation": ""}, None) == \
        "crossval sweep --case 5 --t-end 1"


def test_worst_keeps_the_first_rows_with_their_commands():
    rows = sweep_rows()
    assert_same(sm._worst(rows, SETTINGS, 10), WORST)
    assert_same(sm._worst(rows, SETTINGS, 3), WORST[:3])
    assert sm._worst(rows, SETTINGS, 0) == [] and sm._worst([], SETTINGS, 10) == []
    # no t_end in the settings: the default horizon in the command
    assert [w["command"] for w in sm._worst(rows[2:4], {}, 10)] == [
        "crossval sweep --case 202 --t-end 1 --engines pinocchio",
        "crossval sweep --case 303 --t-end 1"]


def test_sweep_summary_of_the_fixture():
    res = sweep_results()
    s = sm.sweep_summary(res)
    assert_same(s, {"settings": SETTINGS,
                    "execution": {"scheduler": "serial", "n_workers": 1, "wall_s": 12.34,
                                  "cases_per_s": 0.2431},  # without the per-case wall times
                    "counts": COUNTS, "distributions": DISTRIBUTIONS, "worst": WORST,
                    "ok": False})
    assert res["execution"]["case_wall_s"] == [1.0, 2.0, 3.0]  # the input is left alone
    assert_same(sm.sweep_summary(res, n_worst=2)["worst"], WORST[:2])
    # every row is counted once: the totals add up to the rows
    assert sum(c["total"] for c in s["counts"].values()) == len(res["rows"])


def test_sweep_summary_without_settings_or_execution():
    rows = sweep_rows()
    s = sm.sweep_summary({"rows": rows[2:4]})
    assert s["settings"] == {} and s["execution"] == {}
    assert list(s["counts"]) == ["lagrangian", "pinocchio"]
    assert [w["command"] for w in s["worst"]] == [
        "crossval sweep --case 202 --t-end 1 --engines pinocchio",
        "crossval sweep --case 303 --t-end 1"]
    assert s["ok"] is False


def test_sweep_summary_empty():
    s = sm.sweep_summary({"rows": []})
    assert_same(s, {"settings": {}, "execution": {}, "counts": {}, "distributions": {},
                    "worst": [], "ok": True})
    assert sm.format_summary(s) == "\n".join([
        "sweep: None cases, seed None, t_end None s, engines ", "", COUNT_LINES[0], "",
        DISTRIBUTION_LINES[0]])


def test_sweep_summary_models_in_order_reference_first_and_ten_worst_by_default():
    names = ["zeta", "drake", "mujoco", "lagrangian", "alpha", "yaw", "bullet", "pinocchio"]
    rows = [make_row(C0, e, "pass") for e in names] + \
        [make_row(C1, e, "pass") for e in names[:4]]
    s = sm.sweep_summary({"rows": rows, "settings": SETTINGS})
    order = ["lagrangian", "alpha", "bullet", "drake", "mujoco", "pinocchio", "yaw", "zeta"]
    assert list(s["counts"]) == order and list(s["distributions"]) == order
    assert [c["total"] for c in s["counts"].values()] == [2, 1, 1, 2, 2, 1, 1, 2]
    assert [(w["case"], w["engine"]) for w in s["worst"]] == \
        [(r["case"], r["engine"]) for r in rows[:10]]
    assert s["ok"] is True


@pytest.mark.parametrize(("statuses", "ok"), [
    (("pass",), True), (("pass", "skipped"), True), (("skipped",), True),
    (("pass", "fail"), False), (("error",), False), (("timeout",), False),
    (("fail", "timeout"), False), (("fail", "error"), False), (("error", "timeout"), False),
    (("fail", "error", "timeout"), False),
])
def test_sweep_summary_ok_only_without_fail_error_or_timeout(statuses, ok):
    rows = [make_row(C0, "pinocchio", s) for s in statuses] + [make_row(C0, "lagrangian", "pass")]
    assert sm.sweep_summary({"rows": rows})["ok"] is ok


# ---------------------------------------------------------------------------------------------
# the text report
# ---------------------------------------------------------------------------------------------

def fixture_summary() -> dict:
    return sm.sweep_summary(sweep_results())


def test_header_lines():
    s = fixture_summary()
    assert sm._header_lines(s) == HEADER_LINES
    s["settings"]["mutation"] = "flipped_rolling_sign"
    assert sm._header_lines(s)[0] == ("sweep: 3 cases, seed 7, t_end 0.5 s, engines pinocchio "
                                      "drake, mutation flipped_rolling_sign")
    # no execution, an empty one, a partial one (an existing cluster: no wall time yet)
    assert sm._header_lines({"settings": SETTINGS}) == HEADER_LINES[:1]
    assert sm._header_lines({"settings": SETTINGS, "execution": {}}) == HEADER_LINES[:1]
    assert sm._header_lines({"settings": {}, "execution": {"scheduler": "tcp://host:8786"}}) == [
        "sweep: None cases, seed None, t_end None s, engines ",
        "ran on tcp://host:8786 with None worker(s) in nan s (nan cases/s)"]
    assert sm._header_lines({"settings": {"n": 1, "seed": 0, "t_end": 1.0, "engines": ["a"]},
                             "execution": {"scheduler": "LocalCluster", "n_workers": 2,
                                           "wall_s": 0.96, "cases_per_s": 1.046}}) == [
        "sweep: 1 cases, seed 0, t_end 1.0 s, engines a",
        "ran on LocalCluster with 2 worker(s) in 1.0 s (1.05 cases/s)"]


def test_count_lines():
    assert sm._count_lines(fixture_summary()) == COUNT_LINES
    assert sm._count_lines({"counts": {}}) == COUNT_LINES[:1]
    wide = {"error": 12, "timeout": 1234, "fail": 5, "pass": 100000, "skipped": 7, "flagged": 3}
    assert sm._count_lines({"counts": {"a_longer_name": wide}})[1] == \
        "a_longer_name100000     5    12    1234       7       3"


def test_distribution_lines():
    assert sm._distribution_lines(fixture_summary()) == DISTRIBUTION_LINES
    assert sm._distribution_lines({"distributions": {"drake": {}}}) == DISTRIBUTION_LINES[:1]
    other = {"distributions": {"x": {
        "slip": {"free": st(2, 0.0, 1.0, 1.8, 2.0, 0.0, 1, False, INF)},  # a zero bound
        "penetration": {"torque": st(3, -1e-3, 0.0, 2.5e-2, 3e-2, [1e-2, 5e-2, 1.0], 2, False,
                                     3.0)}}}}
    assert sm._distribution_lines(other)[1:] == [
        "x          slip                free      2  0.00e+00  1.00e+00  1.80e+00  2.00e+00"
        "    0e+00  NO (1 over, max infx)",
        "x          penetration         torque    3 -1.00e-03  0.00e+00  2.50e-02  3.00e-02"
        " 1e-02/5e-02/1e+00  NO (2 over, max 3x)"]


def test_worst_lines():
    assert sm._worst_lines(fixture_summary()) == WORST_LINES
    assert sm._worst_lines({"worst": []}) == ["worst cases:"]
    # failing quantities come before the message; a flag after both; an infinite ratio is shown
    w = worst_entry(C1, "mujoco", "fail", failing="slip penetration", flag="lift_off at t = 0.3 s",
                    worst_ratio=INF, message="also this", command="crossval sweep --case 202")
    assert sm._worst_lines({"worst": [w]})[1] == (
        "  case 1 mujoco fail  slip penetration [lift_off at t = 0.3 s]\n"
        "    crossval sweep --case 202")
    w.update(failing="", worst_ratio=2.0 / 3.0)
    assert sm._worst_lines({"worst": [w]})[1] == (
        "  case 1 mujoco fail 0.667x bound also this [lift_off at t = 0.3 s]\n"
        "    crossval sweep --case 202")


def test_shrunk_lines():
    assert sm._shrunk_lines(SHRUNK) == SHRUNK_LINES
    sh = {**SHRUNK, "engine": "drake", "seed": 1, "runs": 1, "nonzero_before": 3,
          "nonzero_after": 3, "t_end_before": 1.0, "t_end_after": 1.0,
          "failing": ["slip", "penetration"], "pytest": "code"}
    assert sm._shrunk_lines(sh) == [
        "shrunk failure (drake, case seed 1, 1 runs): 3 -> 3 nonzero inputs, t_end 1 -> 1 s; "
        "fails ['slip', 'penetration']", "code"]


def test_format_summary_whole_text():
    s = fixture_summary()
    body = HEADER_LINES + [""] + COUNT_LINES + [""] + DISTRIBUTION_LINES
    assert sm.format_summary(s) == "\n".join(body + [""] + WORST_LINES)
    s["shrunk"] = [SHRUNK, {**SHRUNK, "seed": 1, "pytest": "second"}]
    assert sm.format_summary(s) == "\n".join(
        body + [""] + WORST_LINES + [""] + SHRUNK_LINES + [""] + [
            SHRUNK_LINES[0].replace("case seed 202", "case seed 1"), "second"])
    s["worst"] = []
    assert sm.format_summary(s) == "\n".join(
        body + [""] + SHRUNK_LINES + [""] + [
            SHRUNK_LINES[0].replace("case seed 202", "case seed 1"), "second"])
    s["shrunk"] = []
    assert sm.format_summary(s) == "\n".join(body)


# ---------------------------------------------------------------------------------------------
# the output files
# ---------------------------------------------------------------------------------------------

#: make_row's columns in order (Case.columns, then the row's own, the checks, the distances).
BASE_COLUMNS = [
    "case", "seed", "t_end", "kind", "q0_phi", "q0_theta", "q0_psi", "q0_x", "q0_y", "q0_a1",
    "q0_a2", "q0_a3", "q0_a4", "omega_x", "omega_y", "omega_z", "alpha_d1", "alpha_d2",
    "alpha_d3", "alpha_d4", "tau1", "tau2", "tau3", "tau4", "roll_speed", "m", "r_p",
    "bob_inertia", "b_motor", "b_roll", "varied", "engine", "status", "flag", "horizon",
    "failing", "message", "worst_ratio", "wall_s", "trajectory_state", "bound_trajectory_state",
    "contact_path", "bound_contact_path", "orientation", "bound_orientation", "slip", "bound_slip",
    "penetration", "bound_penetration", "energy_drift", "bound_energy_drift",
    "constraint_residual", "bound_constraint_residual", "engine_warnings",
    "bound_engine_warnings", "lift_off_time", "bound_lift_off_time", "d_path", "d_orientation",
    "d_pendulum", "d_state", "d_velocity"]
#: ... and the columns only some rows have, in the order they are first seen.
COLUMNS = BASE_COLUMNS + ["spin_rate", "bound_spin_rate", "scale_m"]


def written(r: dict, k: str) -> str:
    """What the CSV holds for column k of row r."""
    if k not in r:
        return "nan"
    v = r[k]
    return repr(float(v)) if isinstance(v, float) else str(v)


def test_write_outputs(tmp_path):
    res = sweep_results()
    res["summary"] = sm.sweep_summary(res)
    out = tmp_path / "reports" / "sweep"  # created with its parents
    csv_path, json_path = sm.write_outputs(res, out)
    assert (csv_path, json_path) == (out / "sweep_results.csv", out / "sweep_summary.json")
    assert sorted(p.name for p in out.iterdir()) == ["sweep_results.csv", "sweep_summary.json"]

    text = csv_path.read_bytes().decode()
    lines = text.split("\r\n")
    assert lines[0] == ",".join(COLUMNS) and lines[-1] == "" and len(lines) == 11
    # the error row: its message quoted (a comma), and no added check: "nan" columns
    assert lines[1] == (
        f"0,{SEED0},0.5,free,0.1,1.2,0.3,0.0,0.0,0.5,-0.5,1.0,-1.0,0.5,-0.25,0.125,0.1,0.0,-0.1,"
        f"0.2,0.0,0.0,0.0,0.0,{C0.columns()['roll_speed']!r},{C0.m!r},{C0.r_p!r},"
        f"{C0.bob_inertia!r},0.0,0.0,False,drake,error,,nan,,\"ValueError: bad input, x < 0\","
        "nan,nan" + ",nan" * 23 + ",nan,nan,nan")
    with csv_path.open(newline="") as fh:
        table = list(csv.DictReader(fh))
    rows = res["rows"]
    assert len(table) == len(rows) == 9  # nothing lost, in the rows' (worst first) order
    for r, t in zip(rows, table):
        assert list(t) == COLUMNS
        assert t == {k: written(r, k) for k in COLUMNS}, r["engine"]
    assert [(t["case"], t["engine"], t["status"]) for t in table] == [
        ("0", "drake", "error"), ("1", "drake", "timeout"), ("1", "pinocchio", "fail"),
        ("2", "lagrangian", "pass"), ("2", "pinocchio", "pass"), ("1", "lagrangian", "pass"),
        ("0", "pinocchio", "pass"), ("0", "lagrangian", "pass"), ("2", "drake", "skipped")]
    assert [int(t["seed"]) for t in table] == [r["seed"] for r in rows]
    assert {int(t["seed"]) for t in table} == {SEED0, SEED1, SEED2}
    fail = table[2]
    assert (fail["trajectory_state"], fail["bound_trajectory_state"], fail["failing"],
            fail["worst_ratio"], fail["spin_rate"], fail["bound_spin_rate"], fail["scale_m"]) == \
        ("3e-06", "2e-06", "trajectory_state", "1.5", "0.25", "0.5", "nan")
    assert (table[4]["scale_m"], table[8]["flag"], table[8]["horizon"]) == ("2.0", FLAG, "0.0")

    jtext = json_path.read_text()
    assert jtext == jsonio.dumps(res["summary"], indent=1) + "\n"
    assert jtext.startswith('{\n "settings": {\n  "n": 3,\n  "seed": 7,\n  "engines": [\n')

    def no_bare_non_finite(token):
        raise AssertionError(f"{token} in the JSON summary: non-finite numbers are strings")

    summary = json.loads(jtext, parse_constant=no_bare_non_finite)
    assert list(summary) == ["settings", "execution", "counts", "distributions", "worst", "ok"]
    assert summary["counts"] == COUNTS and summary["ok"] is False
    assert summary["execution"] == {"scheduler": "serial", "n_workers": 1, "wall_s": 12.34,
                                    "cases_per_s": 0.2431}
    assert summary["distributions"]["pinocchio"]["trajectory_state"]["torque"]["bound"] == \
        [1e-6, 2e-6]
    assert [w["worst_ratio"] for w in summary["worst"]] == \
        ["nan", "nan", 1.5, 1.0, 1.0, 0.2, 0.1, 0.04, "nan"]
    assert [(w["seed"], w["engine"]) for w in summary["worst"]] == \
        [(r["seed"], r["engine"]) for r in rows]  # every case's seed, every row
    assert {str(s) for s in (SEED0, SEED1, SEED2)} <= \
        {w["command"].split()[3] for w in summary["worst"]}

    # written again into the existing folder: the same files
    res["rows"] = rows[:1]
    sm.write_outputs(res, out)
    assert lines[1].endswith(",nan,nan,nan")  # the three columns the first row lacks
    assert csv_path.read_bytes().decode() == \
        ",".join(BASE_COLUMNS) + "\r\n" + lines[1][:-len(",nan,nan,nan")] + "\r\n"
    assert json_path.read_text() == jtext


def test_write_outputs_numpy_and_missing_values(tmp_path):
    """numpy floats (a trajectory's time stamps as a horizon) are written as plain numbers,
    an empty sweep as the header line alone."""
    row = make_row(C2, "mujoco", "pass", horizon=np.float64(0.5), slip=np.float64(1e-7),
                   bound_slip=1e-3, engine_warnings=np.int64(3), wall_s=INF)
    csv_path, json_path = sm.write_outputs({"rows": [row], "summary": {"ok": True}}, tmp_path)
    with csv_path.open(newline="") as fh:
        (t,) = list(csv.DictReader(fh))
    assert (t["horizon"], t["slip"], t["bound_slip"], t["engine_warnings"], t["wall_s"]) == \
        ("0.5", "1e-07", "0.001", "3", "inf")
    assert float(t["horizon"]) == 0.5 and json_path.read_text() == '{\n "ok": true\n}\n'
    csv_path, _ = sm.write_outputs({"rows": [], "summary": {}}, tmp_path / "empty")
    assert csv_path.read_bytes() == b"\r\n"  # no columns: an empty header line


# ---------------------------------------------------------------------------------------------
# Case.as_dict
# ---------------------------------------------------------------------------------------------

def test_case_as_dict_round_trip():
    d = C1.as_dict()
    assert d == {"seed": 202, "q0": (0.1, 1.2, 0.3, 0.0, 0.0, 0.5, -0.5, 1.0, -1.0),
                 "omega": (0.5, -0.25, 0.125), "alpha_d": (0.1, 0.0, -0.1, 0.2),
                 "tau": (0.1, 0.0, -0.2, 0.3), "t_end": 0.5, "m": C1.m, "r_p": C1.r_p,
                 "bob_inertia": C1.bob_inertia, "b_motor": 0.0, "b_roll": 0.0, "index": 1}
    assert list(d) == [f.name for f in dataclasses.fields(Case)]
    assert Case(**d) == C1
    c = make_case(SEED0, t_end=0.25, index=4)
    d = c.as_dict()
    assert Case(**d) == c and d["seed"] == SEED0 and d["index"] == 4 and d["t_end"] == 0.25
    assert Case(**json.loads(jsonio.dumps(d))) != c  # JSON makes lists of the tuples ...
    back = {k: tuple(v) if isinstance(v, list) else v for k, v in json.loads(jsonio.dumps(d)).items()}
    assert Case(**back) == c  # ... and nothing else is lost
