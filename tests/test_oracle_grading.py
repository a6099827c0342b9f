"""Graded trajectory verdicts (crossval/grading/tiers.py): tiers, grade and first divergence
from planted error profiles whose answers are worked out here by hand; any horizon and any time
grid of a trajectory file; the grid rule's one-line errors; --scenario from the CSV header;
--json; the MuJoCo adapter graded with per-tier horizons."""

from __future__ import annotations

import importlib
import json
import math
import re

import numpy as np
import pytest

from crossval import cli
from crossval import lagrangian as L
from crossval.checks.tolerances import tolerance as table_tolerance
from crossval.errors import ParameterError
from crossval.families.scenarios import oracle as scenarios_oracle
from crossval.grading import reference as ref
from crossval.grading import tiers as grading
from crossval.oracle import adapters, checks, files

export_mod = importlib.import_module("crossval.oracle.export")


# -- planted error profiles ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def free1():
    """free_slow's reference over 1 s on the 0.01-s grid (101 samples, contact-safe)."""
    return ref.reference_trajectory("free_slow", 1.0)


def _growing(traj):
    """x off by e(t) = 3e-9 * 10**(5 t) (R), everything else exact. By hand: e(0.30) = 9.5e-8
    <= 1e-7 < e(0.31) = 1.06e-7; e(0.70) = 9.5e-6 <= 1e-5 < e(0.71) = 1.06e-5; e(1.0) = 3e-4
    <= 1e-3: exact until 0.30 s, tight_contact until 0.70 s, contact over the whole 1 s."""
    Q = traj.q.copy()
    Q[:, 3] += 3e-9 * 10.0 ** (5 * traj.t)
    return Q


def test_tiers_grade_and_first_divergence_of_a_growing_error(free1, monkeypatch):
    diagnosed = []
    real = scenarios_oracle.diagnose_trajectory
    monkeypatch.setattr(scenarios_oracle, "diagnose_trajectory",
                        lambda *a: diagnosed.append(a) or real(*a))
    Q = _growing(free1)
    chk = scenarios_oracle.trajectory_check("free_slow", free1.t, Q, None, free1, len(free1.t))
    p = chk.details["profile"]
    assert p["tier"] == "exact" and chk.status == "fail"  # the default tier
    assert (chk.tolerance, chk.tolerance_name) == (1e-7, "oracle_tier_exact")
    assert diagnosed, "a failing check is still diagnosed"
    t = p["tiers"]
    assert (t["exact"]["held_until_s"], t["exact"]["left_at_s"]) == (0.30, 0.31)
    assert (t["tight_contact"]["held_until_s"], t["tight_contact"]["left_at_s"]) == (0.70, 0.71)
    assert not t["exact"]["whole_horizon"] and not t["tight_contact"]["whole_horizon"]
    assert t["contact"] == {"bound": 1e-3, "held_until_s": 1.0, "left_at_s": None,
                            "whole_horizon": True}
    assert t["qualitative"]["whole_horizon"]
    assert [t[n]["bound"] for n in grading.TIERS] == [1e-7, 1e-5, 1e-3, 1e-1]
    assert p["grade"] == "contact" and p["horizon_s"] == 1.0
    assert p["first_divergence_s"] == 0.31 == chk.details["first_divergence_s"]
    assert p["groups"]["path"] == pytest.approx(3e-4, rel=1e-9)
    assert p["groups"]["orientation"] == 0.0 and p["groups"]["pendulum"] == 0.0
    assert "grade contact (exact until 0.3 s, tight_contact until 0.7 s, contact whole 1 s)" \
        in chk.message
    # the same samples judged at another tier
    diagnosed.clear()
    ok = scenarios_oracle.trajectory_check("free_slow", free1.t, Q, None, free1, len(free1.t),
                                 tier="contact")
    assert ok.passed and not diagnosed
    assert ok.details["profile"]["first_divergence_s"] is None
    assert ok.details["profile"]["tiers"] == t  # the profile does not depend on the tier
    tight = scenarios_oracle.trajectory_check("free_slow", free1.t, Q, None, free1, len(free1.t),
                                    tier="tight_contact")
    assert tight.status == "fail" and tight.details["first_divergence_s"] == 0.71
    with pytest.raises(ParameterError, match="tier 'soft': expected one of exact, "
                                             "tight_contact, contact, qualitative"):
        scenarios_oracle.trajectory_check("free_slow", free1.t, Q, None, free1, len(free1.t),
                                tier="soft")


def test_grade_none_and_a_tier_never_held(free1, monkeypatch):
    monkeypatch.setattr(scenarios_oracle, "diagnose_trajectory", lambda *a: "")
    Q = free1.q.copy()
    Q[:, 6] += 0.2  # a2 0.2 rad off from t = 0: above every tier
    Q[50:, 6] -= 0.2 - 5e-4  # from t = 0.5 s: 5e-4 only
    p = scenarios_oracle.trajectory_check("free_slow", free1.t, Q, None, free1, 101).details["profile"]
    assert p["grade"] == "none"
    assert all(p["tiers"][n]["left_at_s"] == 0.0 and p["tiers"][n]["held_until_s"] == 0.0
               for n in grading.TIERS)
    assert grading.summary(p) == ("grade none (exact never, tight_contact never, contact never, "
                                  "qualitative never); checked 0-1 s")
    assert p["groups"]["pendulum"] == pytest.approx(0.2, rel=1e-12)
    s = p["series"]
    assert len(s["t"]) == 101 and s["pendulum"][0] == pytest.approx(0.2, rel=1e-12)
    assert s["pendulum"][60] == pytest.approx(5e-4, rel=1e-9)


def test_series_is_compact_and_keeps_every_peak():
    t = np.arange(5001) / 1000
    err = np.zeros(5001)
    err[1234] = 7.0  # one peak between sampled points
    s = grading.compact_series(t, {"path": err})
    assert len(s["t"]) == 500 and s["t"][-1] == 5.0
    assert max(s["path"]) == 7.0 and sum(v > 0 for v in s["path"]) == 1
    k = s["path"].index(7.0)
    assert s["t"][k - 1] < 1.234 <= s["t"][k]


# -- slip and lift-off --------------------------------------------------------------------------
def test_slip_from_finite_differences_sees_a_planted_slip(free1):
    """x advanced by 1e-2 t on top of the exact motion: the contact point slips at 1e-2 R/s
    (finite differences of a linear term are exact; the rest is the differencing floor,
    measured 2.8e-4 R/s at 0.01-s samples of free_slow)."""
    Q = free1.q.copy()
    Q[:, 3] += 1e-2 * free1.t
    s = grading.slip_profile(free1.t, Q, None, free1.q)
    assert s["qd_source"] == "finite differences of q"
    floor = s["reference_fd_speed"]
    assert 0 < floor < 1e-3  # differencing the exact rolling motion at 0.01 s
    assert abs(s["max_speed"] - 1e-2) <= floor + 1e-12
    rolling = float(np.max(np.hypot(free1.qd[:, 3], free1.qd[:, 4])))
    assert abs(s["rolling_speed"] - rolling) <= 1e-2 + floor  # plus the planted slip
    assert s["relative"] == pytest.approx(s["max_speed"] / s["rolling_speed"], rel=1e-12)
    exact = grading.slip_profile(free1.t, free1.q, free1.qd, free1.q)
    assert exact["qd_source"] == "rates given" and exact["max_speed"] < 1e-9
    assert "reference_fd_speed" not in exact


@pytest.fixture(scope="module")
def paper_free_rows():
    tr, n = ref.scenario_reference("paper_free")
    return tr, n, export_mod.reference_rows(tr, len(tr.t))


def _write(path, scenario, rows, columns=None):
    text = export_mod.csv_text(scenario, rows, 0)
    lines = text.splitlines()
    hdr = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    if columns is not None:
        keep = [export_mod.COLUMNS.index(c) for c in columns]
        lines = lines[:hdr] + [",".join(line.split(",")[k] for k in keep) for line in lines[hdr:]]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_lift_off_from_the_normal_force_or_height_column(tmp_path, paper_free_rows):
    tr, n, rows = paper_free_rows
    t_ref = tr.lift_off_time
    assert 0.42 < t_ref < 0.46  # the scenario's lift-off near 0.43 s
    bad = rows[:60].copy()
    bad[40:, 21] = -1.0  # the submission's normal force turns negative at 0.40 s
    chk = files.check_trajectory_file(_write(tmp_path / "nf.csv", "paper_free", bad)).checks[0]
    lo = chk.details["profile"]["lift_off"]
    assert (lo["source"], lo["submission_s"], lo["reference_s"]) == ("normal_force column",
                                                                     0.40, t_ref)
    assert lo["difference_s"] == pytest.approx(0.40 - t_ref, abs=1e-12)
    assert chk.passed  # the states are exact (the normal force column is compared only)
    assert chk.details["per_column_max_error"]["normal_force"] > 1.0
    # a height column instead (the centre 2e-5 R above R from 0.43 s)
    cols = ["t", *ref.COORDINATES]
    p = _write(tmp_path / "h.csv", "paper_free", bad, cols)
    lines = p.read_text().splitlines()
    hdr = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    lines[hdr] += ",height"
    for k in range(hdr + 1, len(lines)):
        lines[k] += ",1.00002" if k - hdr - 1 >= 43 else ",1.0"
    p.write_text("\n".join(lines) + "\n")
    lo = files.check_trajectory_file(p).checks[0].details["profile"]["lift_off"]
    assert (lo["source"], lo["submission_s"]) == ("height column", 0.43)
    # no column: the reference's time only
    lo = files.check_trajectory_file(_write(tmp_path / "q.csv", "paper_free", bad, cols)
                                     ).checks[0].details["profile"]["lift_off"]
    assert (lo["source"], lo["submission_s"], lo["reference_s"]) == ("reference", None, t_ref)
    assert "0-0.42 s" in lo["note"]


# -- horizons and time grids --------------------------------------------------------------------
@pytest.fixture(scope="module")
def free_slow_csv(tmp_path_factory):
    """The export's free_slow CSV (the full 5-s scenario) and its rows."""
    tr, n = ref.scenario_reference("free_slow")
    assert n == len(tr.t) == 501
    rows = export_mod.reference_rows(tr, len(tr.t))
    p = tmp_path_factory.mktemp("export") / "free_slow.csv"
    p.write_text(export_mod.csv_text("free_slow", rows, n))
    return p, rows


def test_a_two_second_slice_is_checked_over_two_seconds(free_slow_csv, tmp_path):
    p, rows = free_slow_csv
    lines = p.read_text().splitlines()
    hdr = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    sliced = tmp_path / "free_slow_2s.csv"
    sliced.write_text("\n".join(lines[:hdr + 1 + 201]) + "\n")  # t = 0 ... 2 s
    report = files.check_trajectory_file(sliced)  # the scenario from the header
    (chk,) = report.checks
    assert chk.passed and chk.name == "trajectory:free_slow", report
    assert chk.details["horizon_s"] == 2.0 and chk.details["n_samples"] == 201
    p2 = chk.details["profile"]
    assert (p2["horizon_s"], p2["grade"]) == (2.0, "exact")
    assert "grade exact (exact whole 2 s); checked 0-2 s" in chk.message
    assert "checked 0-2 s" in checks.format_report(report)


def test_a_file_every_0_02_s_is_accepted(free_slow_csv, tmp_path):
    _, rows = free_slow_csv
    p = _write(tmp_path / "every2.csv", "free_slow", rows[:201:2])
    chk = files.check_trajectory_file(p, "free_slow").checks[0]
    assert chk.passed and chk.details["n_samples"] == 101 and chk.details["horizon_s"] == 2.0


def test_irregular_times_are_checked_against_the_reference_at_those_times(tmp_path):
    """Seeded irregular times on 0-1 s; the submission integrated at rtol 1e-10 (not the
    reference's 1e-12): accepted and exact. The same values labelled 3 ms late: the reference
    is evaluated at the file's own times, so they are ~1e-3 off and fail."""
    rng = np.random.default_rng(20161)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.002, 0.045, 60))])
    t = t[t <= 1.0]
    assert np.max(np.diff(t)) <= scenarios_oracle.MAX_SPACING and len(t) > 30
    sub = L.simulate("free_slow", t_end=float(t[-1]), t_eval=t, rtol=1e-10, atol=1e-12)
    rows = np.column_stack([t, sub.q, sub.qd])
    cols = ["t", *ref.COORDINATES, *scenarios_oracle.RATE_COLUMNS]
    p = tmp_path / "irregular.csv"
    head = "# crossval oracle data v1; scenario=free_slow; units: rad, R, s\n" + ",".join(cols)
    p.write_text(head + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")
    chk = files.check_trajectory_file(p).checks[0]
    assert chk.passed and 0 < chk.value < 1e-8, chk.message
    assert chk.details["n_samples"] == len(t) and chk.details["horizon_s"] == float(t[-1])
    late = rows.copy()
    late[1:, 0] += 3e-3
    p.write_text(head + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in late)
                 + "\n")
    bad = files.check_trajectory_file(p, tier="contact").checks[0]
    assert bad.status == "fail" and bad.value > 1e-3, bad.message


@pytest.mark.parametrize("edit,expected", [
    (lambda r: r.__setitem__((0, 0), 0.5), r"row (\d+), column t: the first sample is at "
                                           r"t = 0.5 s; the samples must start at t = 0"),
    (lambda r: r.__setitem__((3, 0), 0.01), r"row (\d+), column t: t = 0.01 s does not "
                                            r"increase \(the row before has t = 0.02 s\)"),
    (lambda r: r.__setitem__((4, 0), 0.1), r"row (\d+), column t: t jumps from 0.03 to 0.1 s; "
                                           r"samples must be at most 0.05 s apart"),
])
def test_bad_time_grids_are_one_line_errors_through_the_cli(tmp_path, capsys, free1, edit,
                                                            expected):
    rows = np.column_stack([free1.t, free1.q])
    edit(rows)
    p = _write(tmp_path / "bad.csv", "free_slow", np.column_stack(
        [rows, np.zeros((len(rows), len(export_mod.COLUMNS) - 10))]), ["t", *ref.COORDINATES])
    assert cli.main(["check", "--trajectory", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"crossval: {p}: "), err
    assert re.search(expected, err), err


# -- command line: --scenario from the header, --tier, --json -----------------------------------
def test_scenario_from_the_header_and_a_conflict(tmp_path, capsys, free1):
    p = _write(tmp_path / "f.csv", "free_slow", np.column_stack(
        [free1.t, free1.q, np.zeros((101, len(export_mod.COLUMNS) - 10))]),
        ["t", *ref.COORDINATES])
    assert cli.main(["check", "--trajectory", str(p)]) == 0
    out = capsys.readouterr().out
    assert "PASS trajectory:free_slow" in out and "tier exact: grade exact" in out
    assert cli.main(["check", "--trajectory", str(p), "--scenario", "paper_free"]) == 2
    err = capsys.readouterr().err
    assert err == (f"crossval: {p}: row 1: the header says scenario=free_slow, "
                   "checked as paper_free\n")
    text = p.read_text().replace("scenario=free_slow; ", "")
    p.write_text(text)
    assert cli.main(["check", "--trajectory", str(p)]) == 2
    assert capsys.readouterr().err == (f"crossval: {p}: no scenario: give --scenario NAME or a "
                                       "header line '# ... scenario=NAME ...'\n")
    assert cli.main(["check", "--trajectory", str(p), "--scenario", "free_slow"]) == 0


def test_json_report_has_the_contract_fields(tmp_path, capsys, free1, monkeypatch):
    monkeypatch.setattr(scenarios_oracle, "diagnose_trajectory", lambda *a: "D")
    Q = _growing(free1)
    p = _write(tmp_path / "g.csv", "free_slow", np.column_stack(
        [free1.t, Q, np.zeros((101, len(export_mod.COLUMNS) - 10))]), ["t", *ref.COORDINATES])
    assert cli.main(["check", "--trajectory", str(p), "--json"]) == 1  # exit status unchanged
    doc = json.loads(capsys.readouterr().out)
    assert doc["passed"] is False and len(doc["reports"]) == 1
    (c,) = doc["reports"][0]["checks"]
    assert {"name", "status", "value", "tolerance", "tier", "grade", "tiers", "diagnosis",
            "details", "message", "horizon_s"} <= set(c)
    assert (c["status"], c["tier"], c["grade"], c["tolerance"]) == ("fail", "exact", "contact",
                                                                    1e-7)
    assert c["diagnosis"].startswith("D")
    assert c["tiers"]["tight_contact"] == {"bound": 1e-5, "held_until_s": 0.7,
                                           "left_at_s": 0.71, "whole_horizon": False}
    prof = c["details"]["profile"]
    for key in ("tiers", "grade", "tier", "horizon_s", "first_divergence_s", "groups", "slip",
                "lift_off", "series"):
        assert key in prof, key
    assert set(prof["groups"]) == {"path", "orientation", "pendulum"}
    assert prof["first_divergence_s"] == 0.31 and prof["horizon_s"] == 1.0
    assert len(prof["series"]["t"]) <= grading.SERIES_POINTS
    assert set(prof["series"]) == {"t", "state", "path", "orientation", "pendulum"}
    assert prof["slip"]["qd_source"] == "finite differences of q"
    assert cli.main(["check", "--trajectory", str(p), "--json", "--tier", "contact"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["passed"] is True and doc["reports"][0]["checks"][0]["tier"] == "contact"


def test_json_writes_non_finite_numbers_by_name():
    """The project's one JSON policy: an infinite error is a verdict, not a missing value."""
    chk = checks.OracleCheck("trajectory:x", "fail", math.inf, 1e-7, "oracle_tier_exact",
                             details={"a": np.float64(np.nan), "b": [np.int64(3)]})
    d = grading.check_as_dict(chk)
    assert d["value"] == "inf" and d["details"] == {"a": "nan", "b": [3]} and d["grade"] is None
    json.dumps(d, allow_nan=False)


def test_plugin_offers_the_tiers():
    from crossval.oracle import pytest_plugin

    seen = {}

    class _Group:
        def addoption(self, name, **kw):
            seen[name] = kw

    pytest_plugin.pytest_addoption(type("P", (), {"getgroup": lambda self, *a: _Group()})())
    assert tuple(seen["--crossval-tier"]["choices"]) == grading.TIERS
    assert seen["--crossval-tier"]["default"] is None  # grading.DEFAULT_TIER


# -- an engine: MuJoCo's soft contact -----------------------------------------------------------
def test_mujoco_adapter_is_graded_with_per_tier_horizons():
    pytest.importorskip("mujoco")
    chk = scenarios_oracle.run_trajectory_check(adapters.mujoco(), "paper_free", quick=True,
                                      tier="tight_contact")
    p = chk.details["profile"]
    assert chk.passed and chk.tolerance_name == "oracle_tier_tight_contact", chk.message
    assert p["grade"] == "tight_contact" and p["horizon_s"] == 0.42
    # measured: above 1e-7 from 0.25 s (2.7e-7 at most, oracle_tier_exact's reason)
    assert not p["tiers"]["exact"]["whole_horizon"]
    assert 0.1 <= p["tiers"]["exact"]["held_until_s"] < 0.42
    assert p["tiers"]["tight_contact"]["whole_horizon"]
    assert re.search(r"grade tight_contact \(exact until 0\.\d+ s, tight_contact whole 0\.42 s\)",
                     chk.message), chk.message
    assert p["slip"]["qd_source"] == "rates given"
    assert p["slip"]["max_speed"] <= table_tolerance("slip", "mujoco").bound
    assert p["lift_off"]["source"] == "reference"
