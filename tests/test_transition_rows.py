"""The rows of crossval/known/transitions.py and its choice of the rocking modes, on maps whose
eigenvalues and eigenvectors are written in the test, and on MuJoCo called by name for the
prototype robot (nothing cached between tests: every call here is the code's own).

Expectations from outside the code under test:

* a map built as P diag(blocks) P^-1 with chosen eigenvectors: a complex pair exp(+-i w d) on
  the plane span(a, b) is a mode of frequency w turning the shell by E_W (a + i b)[:3]
  (paper Eq. 11 at the written pose phi = 0, theta = pi / 2: E_W = [[0, 1, 0], [0, 0, -1],
  [1, 0, 0]], so theta turns the shell about world x, psi about world y); the modes the
  docstring excludes (a frequency at or below 1e-2 sqrt(g / R), an eigenvector mostly outside
  the locked admissible directions, a real eigenvalue) are written to turn it more exactly
  about world x than the rocking mode, so choosing any of them changes the answer;
* the rows' fields against the values written into the maps (steps, dt, method, eps), the
  errors computed by hand on maps with entries exact in binary, and the table's rows looked
  up by hand;
* MuJoCo on the prototype against the prototype's own closed forms and exact flow, within the
  engine's rows (the slow ``test_transition_checks_on_the_prototype`` runs every engine).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest

from crossval.checks.tolerances import TOLERANCES
from crossval.foundations.params import PAPER, PRESETS
from crossval.known import cases
from crossval.known import transitions as KT
from crossval.lagrangian import flow

PROTO = PRESETS["prototype"]
#: The written pose: phi = 0, theta = pi / 2, psi = 0, centre at the origin, pendulums anywhere
#: (the lock holds them), at rest.
X0 = np.r_[0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.3, -0.2, 0.1, 0.4, np.zeros(9)]
DURATION = 0.01  #: s: 100 steps of 1e-4


def _e(i: int) -> np.ndarray:
    v = np.zeros(18)
    v[i] = 1.0
    return v


PHI, THETA, PSI, X, Y, P5, P6 = 0, 1, 2, 3, 4, 5, 6  # coordinates of x = (q, qd)


def written_map(pairs, reals=(), duration=DURATION, x0=X0, steps=100) -> flow.Transition:
    """The map over ``duration`` with eigenvalues exp(+-i w duration) on span(a, b) for each
    (w, a, b) of ``pairs``, mu on a for each (mu, a) of ``reals``, and 0.9 on an orthonormal
    complement of those vectors."""
    cols, blocks = [], []
    for w, a, b in pairs:
        c, s = math.cos(w * duration), math.sin(w * duration)
        cols += [a, b]
        blocks.append(np.array([[c, s], [-s, c]]))
    for mu, a in reals:
        cols.append(a)
        blocks.append(np.array([[mu]]))
    P = np.column_stack(cols)
    Q, _ = np.linalg.qr(np.column_stack([P, np.eye(18)]))
    P = np.column_stack([P, Q[:, P.shape[1]:]])
    M = np.zeros((18, 18))
    k = 0
    for blk in blocks:
        n = blk.shape[0]
        M[k:k + n, k:k + n] = blk
        k += n
    M[k:, k:] = 0.9 * np.eye(18 - k)
    A = P @ M @ np.linalg.inv(P)
    return flow.Transition(A, np.zeros((18, 4)), duration / steps, steps, "written", 5e-4, {},
                           x0.copy(), x0.copy())


def _floor(params) -> float:
    return 1e-2 * math.sqrt(params.g / params.R)


# the rocking modes: about world x (theta, with a little phi: share 1 / sqrt(1.01) = 0.995) at
# 2 rad/s, about world y (psi) at 1.5 rad/s; each with a centre shift in its plane
ROCK_X = (2.0, _e(THETA) + 0.1 * _e(PHI), 3.0 * _e(X))
ROCK_Y = (1.5, _e(PSI), _e(Y))


def test_the_rocking_modes_are_the_written_ones_and_the_excluded_modes_are_not_chosen():
    """Each excluded mode turns the shell exactly about world x (share 1 > ROCK_X's 0.995): a
    frequency of half the floor; an eigenvector 0.21 in the locked admissible directions (a
    pendulum swing with a little theta); a real eigenvalue -0.5 (a flip each step: pi / d if
    read as a frequency). A mode of 2.5 rad/s turns the shell about x with less share (0.857)
    but a larger rotation part than ROCK_X (whose plane is mostly the centre's shift): the
    share, not the size, decides. In whichever order the modes are written (so in whichever
    order numpy returns them), the answer is the rocking pair's."""
    slow = (0.5 * _floor(PROTO), _e(THETA), _e(9))  # b: phi's rate, admissible at rest
    outside = (3.0, _e(P5) + 0.3 * _e(THETA), _e(P6))
    big = (2.5, _e(THETA) + 0.6 * _e(PSI), 0.1 * _e(9))
    maps = [written_map(order) for extra in (slow, outside, big)
            for order in ((extra, ROCK_X, ROCK_Y), (ROCK_Y, extra, ROCK_X), (ROCK_X, ROCK_Y, extra))]
    maps += [written_map((ROCK_X, ROCK_Y), reals=((-0.5, _e(THETA) + 0.5 * _e(9)),))]
    for T in maps:
        wx, wy = KT.rocking_frequencies(T, PROTO)
        assert wx == pytest.approx(2.0, rel=1e-10)
        assert wy == pytest.approx(1.5, rel=1e-10)
    # the outside mode is admissible when the pendulums are free: the lock is what keeps it out
    V = flow.admissible_basis(X0[:9], X0[9:], PROTO)
    v = outside[1] + 1j * outside[2]
    assert np.linalg.norm(V.T @ v) == pytest.approx(np.linalg.norm(v), rel=1e-12)


def test_the_admissible_directions_are_the_robots():
    """A mode whose velocity part rolls the prototype's shell (at this pose theta's rate turns
    it about world x, omega = theta_d e_x, so the centre moves at omega x R e_z: y_d =
    -R theta_d, R = 0.165 m), with a pendulum swing and a little theta: 0.553 of it lies in the
    prototype's locked admissible directions, 0.451 in those of a robot of R = 1 (the paper's).
    It is a rocking mode of the prototype's map, and turns the shell about x more exactly than
    ROCK_X: x reads its 3 rad/s."""
    R = PROTO.R
    rolls = (_e(10) - R * _e(13)) / math.hypot(1.0, R)
    mode = (3.0, 0.1 * _e(THETA) + 1.07 * _e(P5), rolls + 1.07 * _e(P6))
    v = mode[1] + 1j * mode[2]
    for params, share in ((PROTO, 0.553), (PAPER, 0.451)):
        V0 = flow.admissible_basis(X0[:9], X0[9:], params, locked=True)
        assert np.linalg.norm(V0.T @ v) / np.linalg.norm(v) == pytest.approx(share, abs=1e-3)
    T = written_map((ROCK_X, mode, ROCK_Y))
    wx, wy = KT.rocking_frequencies(T, PROTO)
    assert wx == pytest.approx(3.0, rel=1e-10) and wy == pytest.approx(1.5, rel=1e-10)


def test_a_mode_just_above_the_floor_counts():
    """2 x the floor is a mode (the only oscillatory one here)."""
    w = 2.0 * _floor(PROTO)
    T = written_map([(w, _e(THETA), _e(X))], reals=((-0.5, _e(PSI)),))
    assert KT.rocking_frequencies(T, PROTO)[0] == pytest.approx(w, rel=1e-9)


def test_a_single_precision_map_is_read_in_double():
    """A float32 map (a single-precision engine's) gives the frequencies of the same numbers in
    float64 (numpy computes a float32 matrix's eigenvalues in single precision: 1e-6 off)."""
    T = written_map([ROCK_X, ROCK_Y])
    T32 = dataclasses.replace(T, A=T.A.astype(np.float32))
    T64 = dataclasses.replace(T, A=T32.A.astype(np.float64))
    got, want = KT.rocking_frequencies(T32, PROTO), KT.rocking_frequencies(T64, PROTO)
    assert np.max(np.abs(np.subtract(got, want))) <= 1e-12, (got, want)


def test_a_map_longer_than_half_a_period_uses_the_guessed_branch():
    """Over 2 s a 2 rad/s mode turns 4 rad: the principal branch reads (2 pi - 4) / 2 = 1.1416,
    the branch nearest a guess of 2.1 reads 2 (flow.discrete_frequency)."""
    T = written_map([ROCK_X, (0.4, _e(PSI), _e(Y))], duration=2.0, steps=20000)
    assert KT.rocking_frequencies(T, PROTO)[0] == pytest.approx(math.pi - 2.0, rel=1e-10)
    assert KT.rocking_frequencies(T, PROTO, 2.1)[0] == pytest.approx(2.0, rel=1e-10)
    row = KT.judge_eigenvalue(T, 2.0, PROTO, "mujoco", "rocking_1", 0, guess=2.1)
    assert row["omega"] == pytest.approx(2.0, rel=1e-10) and row["passed"], row


def test_eigenvalue_row_fields():
    """Every field of the row, from the values written into the map and the table's row looked
    up by hand; the extra fields passed through."""
    T = written_map([ROCK_X, ROCK_Y])
    tol = TOLERANCES[("transition_eigenvalues", "drake", "*")]
    for axis, case, omega, got in ((0, "rocking_1", 2.0 * (1 + 1e-5), 2.0),
                                   (1, "rocking_2", 1.5 * (1 - 1e-4), 1.5)):
        row = KT.judge_eigenvalue(T, omega, PROTO, "drake", case, axis, state="here", cost_s=0.25)
        want_err = abs(got - omega) / omega
        assert row["value"] == pytest.approx(want_err, rel=1e-6)
        assert row["omega"] == pytest.approx(got, rel=1e-12) and row["expected"] == omega
        rest = {k: v for k, v in row.items() if k not in ("value", "omega", "expected")}
        assert rest == {"name": f"rocking eigenvalue {case}", "quantity": "transition_eigenvalues",
                        "engine": "drake", "case": case, "bound": tol.bound,
                        "bound_row": ["transition_eigenvalues", "drake", "*"],
                        "passed": want_err <= tol.bound, "steps": 100, "duration_s": T.dt * 100,
                        "method": "written", "eps": 5e-4, "state": "here", "cost_s": 0.25}, row
    assert [r["passed"] for r in (KT.judge_eigenvalue(T, 2.0 * (1 + 1e-5), PROTO, "drake",
                                                      "rocking_1"),
                                  KT.judge_eigenvalue(T, 1.5 * (1 - 1e-4), PROTO, "drake",
                                                      "rocking_2", 1))] == [True, False]


def test_no_rocking_mode_is_nan_and_an_infinite_error():
    """A map whose only modes are excluded ones (below the floor, a real eigenvalue): no
    frequency about either axis, and the row's error is infinite, not NaN."""
    T = written_map([(0.5 * _floor(PROTO), _e(THETA), _e(X))], reals=((-0.5, _e(PSI)),))
    assert all(math.isnan(w) for w in KT.rocking_frequencies(T, PROTO))
    row = KT.judge_eigenvalue(T, 2.0, PROTO, "mujoco", "rocking_1", 0)
    assert math.isnan(row["omega"]) and row["value"] == math.inf and not row["passed"], row


def test_eigenvalue_row_prefers_the_case_then_any_case_then_the_known_answer(monkeypatch):
    """The docstring's order, on a table with a row of the case added and the engine's
    transition_eigenvalues rows removed in turn."""
    any_case = TOLERANCES[("transition_eigenvalues", "mujoco", "*")]
    known = TOLERANCES[("known_answer", "mujoco", "rocking_1")]
    own = dataclasses.replace(any_case, case="rocking_1", bound=3e-8)
    monkeypatch.setitem(TOLERANCES, ("transition_eigenvalues", "mujoco", "rocking_1"), own)
    assert KT.eigenvalue_row("mujoco", "rocking_1") is own
    assert KT.eigenvalue_row("mujoco", "rocking_2") is any_case
    monkeypatch.delitem(TOLERANCES, ("transition_eigenvalues", "mujoco", "rocking_1"))
    monkeypatch.delitem(TOLERANCES, ("transition_eigenvalues", "mujoco", "*"))
    assert KT.eigenvalue_row("mujoco", "rocking_1") is known
    assert KT.eigenvalue_row("no_such_engine", "rocking_1") is None
    row = KT.judge_eigenvalue(written_map([ROCK_X, ROCK_Y]), 2.0, PROTO, "mujoco", "rocking_1")
    assert row["bound"] == known.bound and row["bound_row"] == ["known_answer", "mujoco",
                                                                 "rocking_1"], row


# -- the A and B rows ------------------------------------------------------------------------------
def _pair(dA: float, dB: float):
    """An exact map 2 I (so Phi_ex V - V = V, max 1 on V = I) and B_ex = 1, and an engine's with
    A[0, 0] and B[3, 1] moved by dA and dB (powers of two: e_A = dA and e_B = dB exactly)."""
    X = flow.Transition(2.0 * np.eye(18), np.ones((18, 4)), 1e-4, 1, "exact", 0.0, {}, X0, X0)
    A, B = X.A.copy(), X.B.copy()
    A[0, 0] += dA
    B[3, 1] += dB
    return flow.Transition(A, B, 1e-4, 3, "written", 2.5e-4, {}, X0, X0), X, np.eye(18)


def test_judge_rows_fields():
    """e_A = 2^-13 (1.2e-4: below MuJoCo's one-step row 2e-4), e_B = 2^-12 (2.4e-4: above)."""
    T, X, V = _pair(2.0 ** -13, 2.0 ** -12)
    tol = TOLERANCES[("transition_one_step", "mujoco", "*")]
    rows = KT.judge(T, X, V, "mujoco", "one_step")
    common = {"quantity": "transition_one_step", "engine": "mujoco", "case": "*",
              "bound": tol.bound, "bound_row": ["transition_one_step", "mujoco", "*"],
              "steps": 3, "duration_s": 1e-4 * 3, "method": "written", "eps": 2.5e-4}
    assert rows == [{"name": "transition one_step A", "value": 2.0 ** -13, "passed": True,
                     "matrix": "A", **common},
                    {"name": "transition one_step B", "value": 2.0 ** -12, "passed": False,
                     "matrix": "B", **common}], rows
    named = KT.judge(T, X, V, "mujoco", "one_step", state="rolling", cost_s=1.0)
    assert [r["name"] for r in named] == ["transition rolling one_step A",
                                          "transition rolling one_step B"]
    assert all(r["state"] == "rolling" and r["cost_s"] == 1.0 for r in named), named


def test_a_value_at_its_bound_passes_and_no_row_fails(monkeypatch):
    """passed is value <= bound (crossval's rule for every row); an engine without a row has no
    bound and does not pass."""
    T, X, V = _pair(2.0 ** -13, 2.0 ** -13)
    key = ("transition_one_step", "mujoco", "*")
    monkeypatch.setitem(TOLERANCES, key, dataclasses.replace(TOLERANCES[key], bound=2.0 ** -13))
    assert [r["passed"] for r in KT.judge(T, X, V, "mujoco", "one_step")] == [True, True]
    none = KT.judge(T, X, V, "no_such_engine", "one_step")
    assert [(r["bound"], r["bound_row"], r["passed"]) for r in none] == [(None, None, False)] * 2


# -- the engine called by name for the prototype ----------------------------------------------------
def test_transition_checks_by_name_on_the_prototype():
    """MuJoCo loaded by name for the prototype (R = 0.165 m): its transitions at the rolling
    state with double_half's torque, one step and 100 steps, and its rocking eigenvalues against
    the prototype's closed forms, every row within MuJoCo's bounds; the fields as run."""
    pytest.importorskip("mujoco")
    start = time.perf_counter()
    rows = KT.transition_checks("mujoco", PROTO, state_names=("rolling_torque",),
                                horizons=("one_step", "horizon"))
    wall = time.perf_counter() - start
    assert [r["name"] for r in rows] == [
        "transition rolling_torque one_step A", "transition rolling_torque one_step B",
        "transition rolling_torque horizon A", "transition rolling_torque horizon B",
        "rocking eigenvalue rocking_1", "rocking eigenvalue rocking_2"]
    assert all(r["passed"] for r in rows), rows
    assert [r["steps"] for r in rows] == [1, 1, 100, 100, KT.EIG_STEPS, KT.EIG_STEPS]
    assert all(0 <= r["cost_s"] <= wall for r in rows), [r["cost_s"] for r in rows]
    omega = [cases.setup(c, PROTO, "contact", 10.0).expected["omega"]
             for c in ("rocking_1", "rocking_2")]
    assert [r["expected"] for r in rows[4:]] == omega
    assert omega != [cases.setup(c, PAPER, "contact", 10.0).expected["omega"]
                     for c in ("rocking_1", "rocking_2")]
    assert [r["state"] for r in rows] == ["rolling_torque"] * 4 + ["locked rest, rocking_1's pose"] * 2
    only = KT.transition_checks("mujoco", PROTO, state_names=("rest",), horizons=("one_step",),
                                eigenvalues=False)
    assert [r["name"] for r in only] == ["transition rest one_step A", "transition rest one_step B"]
