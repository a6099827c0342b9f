"""Trajectory files and closed-loop logs whose angles are wrapped, as users' simulators often
write them: to (-pi, pi], to [0, 2 pi), or carrying whole turns.

crossval's rule (README's error-measure table, crossval.grading.tiers and
crossval.families.closed_loop.oracle): orientation is compared through the rotation matrices, pendulum
angles and encoders modulo 2 pi, and finite-difference rates unwrap the angles along time. So a
wrapped file must get exactly the grade of the unwrapped one. The tests take the reference of
a scenario whose angles pass +-pi (``double_half``: phi to 6.8 rad, psi to -3.4, the four
pendulums beyond +-pi; the closed-loop ``turn`` reference), perturb it by a known amount (so
that the errors are not zero: the pendulum angles by eps_i (t / t_end)^2, max 4e-6), write it
with the test's own writer, wrapped and unwrapped, and compare the two reports entry by entry
(statuses, grades, tier horizons, every error and slip figure to 1e-12, diagnoses); the
unwrapped report's value and first divergence are the perturbation's, computed here.

The oracle's own outputs must not wrap: the exported trajectory's angles are checked against
its own rates by the trapezoid rule (a wrap is a 2 pi jump), and the closed-loop log writer
and both file readers must keep angles beyond pi as they are.
"""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest

from crossval.closedloop.loop import ClosedLoopRun
from crossval.families.closed_loop.oracle import COLUMNS as LOG_COLUMNS
from crossval.families.closed_loop.oracle import read_closed_loop_log, reference_run
from crossval.families.scenarios import oracle as scenarios_oracle
from crossval.grading import reference as ref
from crossval.grading.tiers import check_as_dict
from crossval.oracle import check_closed_loop_file, files, write_closed_loop_log

export_mod = importlib.import_module("crossval.oracle.export")

SCENARIO = "double_half"
ANGLES = [0, 1, 2, 5, 6, 7, 8]  # phi, theta, psi, a1..a4 in q
RATES = [f"{c}_d" for c in ref.COORDINATES]
EPS = np.array([3e-6, -2e-6, 1e-6, -4e-6])  # pendulum perturbation at the horizon's end (rad)
EXACT_BOUND = 1e-7  # the "exact" tier's bound (README), the default pass/fail tier


def wrap_pm(a):
    """To (-pi, pi]."""
    return a - 2 * np.pi * np.ceil((a - np.pi) / (2 * np.pi))


def wrap_02(a):
    """To [0, 2 pi)."""
    return np.mod(a, 2 * np.pi)


WRAPS = {"(-pi, pi]": wrap_pm, "[0, 2 pi)": wrap_02}


def _same(a, b, where="report"):
    """a and b equal: numbers to 1e-12 (absolute), everything else exactly."""
    if isinstance(a, dict):
        assert set(a) == set(b), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and not isinstance(b, str):
        assert b is not None and (a == b or abs(a - b) <= 1e-12), (where, a, b)
    else:
        assert a == b, (where, a, b)


def _checks(report):
    out = []
    for c in report.checks:
        d = check_as_dict(c)
        d.pop("seconds")
        out.append(d)
    return out


# -- trajectory files --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def submission():
    """(t, Q, QD): the scenario's reference with the pendulum angles off by EPS (t / t_end)^2
    (rates consistent), over its whole 5-s check horizon."""
    tr, n = ref.scenario_reference(SCENARIO)
    assert n == len(tr.t) == 501
    t = tr.t.copy()
    s = (t / t[-1])[:, None]
    Q, QD = tr.q.copy(), tr.qd.copy()
    Q[:, 5:] += EPS * s**2
    QD[:, 5:] += EPS * 2 * s / t[-1]
    # the angles pass +-pi: phi, psi and every pendulum
    assert Q[:, 0].max() > 2 * math.pi and Q[:, 2].min() < -math.pi
    assert np.all(np.abs(Q[:, 5:]).max(axis=0) > math.pi)
    return t, Q, QD


def write_trajectory(path, t, Q, QD=None):
    """A trajectory CSV in the documented format, by this test's own writer."""
    cols = ["t", *ref.COORDINATES] + (RATES if QD is not None else [])
    lines = [f"# my simulator; scenario={SCENARIO}; units: rad, R, s", ",".join(cols)]
    for k in range(len(t)):
        vals = [t[k], *Q[k], *(QD[k] if QD is not None else [])]
        lines.append(",".join(repr(float(v)) for v in vals))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def _wrapped(Q, wrap):
    W = Q.copy()
    W[:, ANGLES] = wrap(Q[:, ANGLES])
    return W


@pytest.mark.parametrize("rates", [True, False], ids=["with rates", "finite-difference rates"])
@pytest.mark.parametrize("wrap", WRAPS)
def test_a_wrapped_trajectory_file_is_graded_as_the_unwrapped_one(tmp_path, submission, wrap,
                                                                   rates):
    """Catches angles compared without their 2 pi period (state error, per-column errors,
    pendulum group, the worst column named), and finite-difference rates (slip profile) that
    difference wrapped angles: the same report, numbers to 1e-12; the unwrapped file's error
    is the perturbation (4e-6 at the end), first above the exact tier at the first sample
    with 4e-6 (t / 5)^2 > 1e-7 (t = 0.80 s)."""
    t, Q, QD = submission
    W = _wrapped(Q, WRAPS[wrap])
    lo, hi = (-math.pi, math.pi) if wrap == "(-pi, pi]" else (0.0, 2 * math.pi)
    assert W[:, ANGLES].min() >= lo and W[:, ANGLES].max() <= hi
    jumps = np.abs(np.diff(W[:, ANGLES], axis=0)).max(axis=0)
    assert np.sum(jumps > math.pi) >= 5  # phi, psi and pendulums jump in the file
    plain = files.check_trajectory_file(write_trajectory(tmp_path / "a" / "sub.csv", t, Q,
                                                         QD if rates else None))
    wrapped = files.check_trajectory_file(write_trajectory(tmp_path / "b" / "sub.csv", t, W,
                                                           QD if rates else None))
    (chk,) = plain.checks
    assert chk.value == pytest.approx(4e-6, abs=1e-12)
    first = t[np.flatnonzero(4e-6 * (t / t[-1]) ** 2 > EXACT_BOUND)[0]]
    assert first == pytest.approx(0.80, abs=1e-12)
    assert chk.details["first_divergence_s"] == first and chk.status == "fail"
    assert chk.details["profile"]["grade"] == "tight_contact"
    assert wrapped.passed == plain.passed
    _same(_checks(wrapped), _checks(plain))


def test_a_wrapped_file_with_a_recognised_mistake_gets_the_same_diagnosis(tmp_path, submission):
    """Catches a diagnosis that compares wrapped angles without their period: x and y swapped
    in a file wrapped to (-pi, pi] is still diagnosed "x/y swapped" (the README's name), with
    the same report as unwrapped."""
    t, Q, _ = submission
    S = Q[:, [0, 1, 2, 4, 3, 5, 6, 7, 8]]
    plain = files.check_trajectory_file(write_trajectory(tmp_path / "a" / "s.csv", t, S))
    wrapped = files.check_trajectory_file(write_trajectory(tmp_path / "b" / "s.csv", t,
                                                           _wrapped(S, wrap_pm)))
    assert "x/y swapped" in plain.checks[0].diagnosis
    _same(_checks(wrapped), _checks(plain))


def test_the_reader_keeps_angles_beyond_pi(tmp_path, submission):
    """Catches a trajectory reader that wraps (or otherwise alters) the angle columns: an
    unwrapped file's values come back exactly as written (phi beyond 2 pi)."""
    t, Q, QD = submission
    data = scenarios_oracle.read_trajectory_csv(write_trajectory(tmp_path / "s.csv", t, Q, QD))
    got = np.column_stack([data["columns"][c] for c in ref.COORDINATES])
    assert np.array_equal(got, Q) and got[:, 0].max() > 2 * math.pi


@pytest.fixture(scope="module")
def exported():
    """The export's data of the scenario (unverified: the verification is tested elsewhere and
    changes no number)."""
    return export_mod.build(scenarios=[SCENARIO], verify="none", jobs=1)


def _parse_csv(text):
    lines = [s for s in text.splitlines() if s and not s.startswith("#")]
    header = lines[0].split(",")
    return header, np.array([[float(x) for x in s.split(",")] for s in lines[1:]])


def _trapezoid_residual(rows, header):
    """max over steps and angle columns of |q_k+1 - q_k - dt (qd_k + qd_k+1) / 2|."""
    t = rows[:, header.index("t")]
    worst = 0.0
    for c in (ref.COORDINATES[i] for i in ANGLES):
        q, qd = rows[:, header.index(c)], rows[:, header.index(f"{c}_d")]
        r = np.diff(q) - np.diff(t) * (qd[1:] + qd[:-1]) / 2
        worst = max(worst, float(np.abs(r).max()))
    return worst


def test_the_export_writes_continuous_angles(exported):
    """Catches an export that wraps its angles (in the CSV or in oracle.json's rows): each
    angle's step between samples is its rates' trapezoid integral, to dt^3 / 12 max |q'''|
    (dt = 0.01 s; bound 1e-3, measured 9.9e-5); a wrap is a 2 pi jump. The angles pass +-pi."""
    doc, csvs = exported
    header, rows = _parse_csv(csvs[f"trajectories/{SCENARIO}.csv"])
    assert len(rows) == 501
    assert _trapezoid_residual(rows, header) < 1e-3
    json_rows = np.array(doc["scenarios"][SCENARIO]["rows"])
    assert _trapezoid_residual(json_rows, list(doc["scenarios"][SCENARIO]["columns"])) < 1e-3
    phi, a1 = rows[:, header.index("phi")], rows[:, header.index("a1")]
    assert phi.max() > 2 * math.pi and np.abs(a1).max() > math.pi


# -- closed-loop logs --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def turn_log():
    """(t, obs): the turn reference's ticks 1..n and observations ([encoders (4), rates (4),
    gyro, accel, tracker], crossval.closedloop.sensors' order)."""
    run = reference_run("turn")
    return run.t[1:].copy(), run.obs[1:].copy()


def write_log(path, t, obs, enc):
    """A closed-loop log in the documented format (COLUMNS: t, x, y, z, encoder1..4,
    encoder_rate1..4, gyro_x..z, accel_x..z), encoders ``enc``, by this test's own writer."""
    lines = ["# my simulator; scenario=turn; units: rad, rad/s, R, s", ",".join(LOG_COLUMNS)]
    for k in range(len(t)):
        vals = [t[k], *obs[k, 14:17], *enc[k], *obs[k, 4:14]]
        lines.append(",".join(repr(float(v)) for v in vals))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def _turns(t):
    """Whole turns a simulator's angle counter may carry: encoder1 -2 turns after 1 s,
    encoder3 +3 after 4.5 s, encoder4 +1 after 3 s."""
    k = np.zeros((len(t), 4))
    k[t > 1.0, 0], k[t > 4.5, 2], k[t > 3.0, 3] = -2, 3, 1
    return 2 * np.pi * k


LOG_WRAPS = {"[0, 2 pi)": lambda t, e: wrap_02(e), "whole turns": lambda t, e: e + _turns(t)}


@pytest.mark.parametrize("wrap", LOG_WRAPS)
def test_a_wrapped_closed_loop_log_is_graded_as_the_unwrapped_one(tmp_path, turn_log, wrap):
    """Catches encoders compared without their 2 pi period: the same report, numbers to
    1e-12; the encoder error is the perturbation (4e-6 at the end). (The turn reference's
    encoders stay within (-1.8, 2.1) rad, so (-pi, pi] would change nothing; [0, 2 pi) moves
    three encoders by a turn and makes encoder3 jump where it crosses 0.)"""
    t, obs = turn_log
    enc = obs[:, :4] + EPS * (t[:, None] / t[-1]) ** 2
    w = LOG_WRAPS[wrap](t, enc)
    assert np.sum(np.abs(np.diff(w, axis=0)) > math.pi) >= 1
    plain = check_closed_loop_file(write_log(tmp_path / "a" / "log.csv", t, obs, enc), "turn")
    wrapped = check_closed_loop_file(write_log(tmp_path / "b" / "log.csv", t, obs, w), "turn")
    chk = next(c for c in plain.checks if c.name == "closed_loop:encoder")
    assert chk.value == pytest.approx(4e-6, abs=1e-12) and chk.status == "fail"
    _same(_checks(wrapped), _checks(plain))


def test_a_constant_encoder_offset_is_diagnosed_in_a_wrapped_log(tmp_path, turn_log):
    """Catches the closed-loop diagnosis comparing wrapped encoders without their period: a
    0.01-rad offset on encoder2 is "a constant offset of 0.01 in column encoder2" (the
    documented text) in the log wrapped to [0, 2 pi) as in the plain one."""
    t, obs = turn_log
    enc = obs[:, :4].copy()
    enc[:, 1] += 0.01
    for name, e in (("plain", enc), ("wrapped", wrap_02(enc))):
        r = check_closed_loop_file(write_log(tmp_path / name / "log.csv", t, obs, e), "turn")
        chk = next(c for c in r.checks if c.name == "closed_loop:encoder")
        assert chk.value == pytest.approx(0.01, abs=1e-9)
        assert chk.diagnosis == "a constant offset of 0.01 in column encoder2", name


def test_the_log_writer_and_reader_keep_encoders_beyond_pi(tmp_path):
    """Catches a closed-loop log writer (or reader) that wraps the encoders: a run whose
    pendulums turn past +-pi (a_i = c_i + d_i t, closed form) is written and read back with
    the encoder columns exactly as given."""
    n = 201
    t = np.arange(n) / 100.0
    alpha = np.array([2.8, -2.9, 0.3, 1.0]) + np.array([1.5, -2.0, 4.0, 0.5]) * t[:, None]
    obs = np.zeros((n, 17))
    obs[:, :4] = alpha
    obs[:, 4:8] = [1.5, -2.0, 4.0, 0.5]
    obs[:, 14:17] = [0.0, 0.0, 1.0]
    obs[0] = np.nan
    z3, z4 = np.zeros((n, 3)), np.zeros((n, 4))
    run = ClosedLoopRun("mine", "turn", t, z3, z3, np.tile(np.eye(3), (n, 1, 1)), z3, alpha, z4,
                        obs, z4, {}, {"stopped": None})
    p = write_closed_loop_log(run, tmp_path / "log.csv")
    header, rows = _parse_csv(p.read_text())
    enc = rows[:, [header.index(f"encoder{i}") for i in range(1, 5)]]
    assert np.array_equal(enc, alpha[1:])
    assert enc[:, 0].max() > math.pi and enc[:, 1].min() < -math.pi
    assert np.array_equal(read_closed_loop_log(p, "turn")["obs"][:, 3:7], alpha[1:])
