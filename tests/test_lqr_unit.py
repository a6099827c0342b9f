"""The LQR stabilizer's pieces (crossval/closedloop/lqr.py) on hand-made systems: no engine
run, well under a second each (the exact model's reduction, once per module, is the one
costly call).

Independent expectations, written here:

* Bryson's weights of the class docstring, in the robot's units, by hand for a robot whose
  R, g, m and r_p are all different from 1;
* the discrete LQR gains of a hand-made two-state pair from the Riccati difference equation
  iterated to its fixed point (not scipy's solver), the hold from scipy.signal.cont2discrete,
  the PBH margin from the eigenvalues of [A - lambda I, B] [A - lambda I, B]^H;
* the Krylov staircase on chains whose controllable subspace is known, its rank floor, and the
  re-orthogonalization against a nearly dependent block;
* the controller's state from an observed constant body rate (scipy's Rotation for the
  orientation, its z-x-z angles and, by central differences, their rates; the rolling
  velocity W_omega x R e_z);
* the closed-loop measures of a hand-made run whose centre speed decays geometrically (the
  stop tick, the log-slope of the decay, the deviation from a chosen linear loop);
* the documented figures of the module docstring (the PBH margins 1.1e-2 and 4.8e-3, the
  unstable pair +-0.755 1/s, the slowest closed-loop rate 1.31 1/s) and every one-line error.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.signal
from scipy.spatial.transform import Rotation

from crossval.closedloop import lqr
from crossval.closedloop.sensors import Observation
from crossval.errors import ParameterError
from crossval.foundations.conventions import FloatingState, euler_zxz_to_matrix
from crossval.foundations.params import PAPER, RobotParams
from crossval.lagrangian import derivatives as D

#: A robot whose R, g, m and r_p are all different (and none 1), so that a length, time or
#: torque unit mixed up in the weights shows.
ODD = RobotParams(name="odd", R=0.3, M=1.0, m=0.25, r_m=0.1, r_p=0.15, g=9.0)
#: The weight groups of :class:`lqr.Weights` in declaration order.
GROUPS = ("shell_angle", "pendulum_angle", "shell_rate", "centre_velocity", "pendulum_rate",
          "torque")


@pytest.fixture
def red():
    """Per test (0.02 s once the exact model is loaded), so that mutation testing runs every
    test that reads it against a mutant of the reduction."""
    return lqr.reduction(PAPER)


@pytest.fixture
def exact_lin(red):
    return D.linearization(red.q0, red.qd0, red.tau0, PAPER)


def _riccati_fixed_point(A, B, Q, R, n=1500):
    """K of the discrete LQR by iterating P <- Q + A^T P A - A^T P B (R + B^T P B)^-1 B^T P A."""
    P = np.array(Q, dtype=float)
    for _ in range(n):
        G = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        P = Q + A.T @ P @ A - A.T @ P @ B @ G
    return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)


def _pbh(A, B):
    """min over the eigenvalues of A of sigma_min([A - l I, B]) / |[A, B]|_2, from eigenvalues of
    the Gram matrices."""
    n = A.shape[0]
    scale = math.sqrt(max(np.linalg.eigvalsh(np.hstack([A, B]) @ np.hstack([A, B]).T)))
    out = []
    for lam in np.linalg.eigvals(A):
        M = np.hstack([A - lam * np.eye(n), B])
        out.append((math.sqrt(max(0.0, min(np.linalg.eigvalsh(M @ M.conj().T)))) / scale, lam))
    return min(out, key=lambda p: p[0])


# -- the weights ------------------------------------------------------------------------------------
def test_default_weights_are_the_documented_ones():
    w = lqr.Weights()
    assert dataclasses.astuple(w) == (0.1, 0.5, 0.2, 0.2, 1.0, 0.5)


def test_weights_in_the_robots_units():
    """Q_x = diag(1 / limit^2) over (phi, theta, psi, x, y, a1..a4, their rates), the rates per
    t0 = sqrt(R / g), lengths in R, torques in m g r_p; R = I / tau_limit^2."""
    w = lqr.Weights(shell_angle=0.11, pendulum_angle=0.52, shell_rate=0.23,
                    centre_velocity=0.29, pendulum_rate=1.7, torque=0.4)
    rate = math.sqrt(9.0 / 0.3)  # 1 / t0
    limits = ([0.11] * 3 + [0.3] * 2 + [0.52] * 4 + [0.23 * rate] * 3
              + [0.29 * 0.3 * rate] * 2 + [1.7 * rate] * 4)
    Q, R = w.matrices(ODD)
    np.testing.assert_allclose(Q, np.diag([1.0 / v ** 2 for v in limits]), rtol=1e-14)
    tau = 0.4 * 0.25 * 9.0 * 0.15
    np.testing.assert_allclose(R, np.eye(4) / tau ** 2, rtol=1e-14)
    Q0, R0 = lqr.Weights().matrices(PAPER)
    rate = math.sqrt(9.81)
    assert Q0[9, 9] == pytest.approx(1 / (0.2 * rate) ** 2, rel=1e-14)
    assert R0[0, 0] == pytest.approx(1 / (0.5 * 0.25 * 9.81 * PAPER.r_p) ** 2, rel=1e-14)
    assert lqr.Weights(shell_angle=1).matrices(ODD)[0][1, 1] == 1.0  # an int is a number


@pytest.mark.parametrize("name", GROUPS)
def test_a_bad_weight_is_refused_by_name(name):
    for bad in (0.0, -0.1, math.nan, math.inf, "0.1", None):
        with pytest.raises(ParameterError) as exc:
            lqr.Weights(**{name: bad}).matrices(ODD)
        assert str(exc.value) == f"lqr weights.{name}: {bad!r} must be a number > 0"


# -- the operating point, the push and the null space ---------------------------------------------
def test_rest_point_is_the_documented_rest():
    q0, qd0, tau0 = lqr.rest_point(PAPER)
    np.testing.assert_allclose(q0[:5], [0.0, math.pi / 2, 0.0, 0.0, 0.0], atol=1e-15)
    assert np.array_equal(qd0, np.zeros(9)) and np.array_equal(tau0, np.zeros(4))


def test_push_speed_zero_and_bad_speeds(red):
    assert np.array_equal(lqr.push_velocity(PAPER, red.q0, 0), np.zeros(9))
    qd = lqr.push_velocity(PAPER, red.q0, 0.4)
    np.testing.assert_allclose(qd, 2 * lqr.push_velocity(PAPER, red.q0, 0.2), rtol=1e-14)
    assert math.hypot(qd[3], qd[4]) == pytest.approx(0.4 * PAPER.R, rel=1e-14) and qd[3] > 0
    for bad in (-0.1, math.nan, math.inf, "0.2", None):
        with pytest.raises(ParameterError) as exc:
            lqr.push_velocity(PAPER, red.q0, bad)
        assert str(exc.value) == f"lqr push: {bad!r} must be a number >= 0 (R/s)"


def test_push_is_the_constrained_impulse_response(red):
    """[[M, -A^T], [A, 0]] [qd; Lambda] = [e_x; 0]: M qd - e_x lies in the row space of A and
    A qd = 0; on a robot of R = 0.3 the centre speed is push R."""
    q0 = lqr.rest_point(ODD)[0]
    qd = lqr.push_velocity(ODD, q0, 0.5)
    t = D.terms(q0, np.zeros(9), ODD)
    np.testing.assert_allclose(t.A @ qd, 0.0, atol=1e-14)
    rows = [i for i in range(9) if i != 3]
    lam, *_ = np.linalg.lstsq(t.A.T[rows], (t.M @ qd)[rows], rcond=None)
    e = t.M @ qd - t.A.T @ lam  # the impulse: along e_x only
    np.testing.assert_allclose(np.delete(e, 3), 0.0, atol=1e-13)
    assert e[3] > 0
    assert math.hypot(qd[3], qd[4]) == pytest.approx(0.5 * 0.3, rel=1e-14)


def test_constraint_null_space_is_an_orthonormal_basis_of_null_A(red):
    N = lqr.constraint_null_space(PAPER, red.q0)
    A0 = D.terms(red.q0, np.zeros(9), PAPER).A
    assert N.shape == (9, 7)
    np.testing.assert_allclose(N.T @ N, np.eye(7), atol=1e-14)
    np.testing.assert_allclose(A0 @ N, 0.0, atol=1e-14)
    assert np.linalg.matrix_rank(np.vstack([A0, N.T])) == 9


def _fake_terms(A):
    return lambda q, qd, params: SimpleNamespace(A=np.asarray(A, float), M=np.eye(9))


def test_a_rank_deficient_constraint_is_refused(red, monkeypatch):
    """s_min <= 1e-12 s_max refused; just above that, the 7 null columns."""
    A = np.zeros((2, 9))
    monkeypatch.setattr(D, "terms", _fake_terms(A))
    for big, small, refused in ((1.0, 1e-12, True), (1e3, 0.5e-9, True), (1.0, 2e-12, False),
                                (1e3, 2e-9, False)):
        A[0, 3], A[1, 4] = big, small
        if refused:
            with pytest.raises(ParameterError) as exc:
                lqr.constraint_null_space(PAPER, red.q0)
            assert str(exc.value) == ("lqr reduction: the rolling constraint A(q0) is rank "
                                      "deficient")
        else:
            N = lqr.constraint_null_space(PAPER, red.q0)
            assert N.shape == (9, 7) and np.abs(N[[3, 4]]).max() < 1e-15


# -- the Krylov staircase and the PBH margin -------------------------------------------------------
def test_controllable_subspace_of_a_chain():
    """x1' = x2, x2' = x3, x3' = u: all of R^3; a fourth, undriven, decoupled state is left out."""
    A = np.zeros((4, 4))
    A[0, 1] = A[1, 2] = 1.0
    A[3, 3] = -2.0
    B = np.array([[0.0], [0.0], [1.0], [0.0]])
    S = lqr.controllable_subspace(A, B)
    assert S.shape == (4, 3)
    np.testing.assert_allclose(S.T @ S, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(np.abs(S[:3]) @ np.ones(3), 1.0, atol=1e-15)
    assert np.abs(S[3]).max() < 1e-15
    # the chain fully driven and a 2-input pair reaching everything in one block
    assert lqr.controllable_subspace(A[:3, :3], B[:3]).shape == (3, 3)
    assert lqr.controllable_subspace(np.zeros((2, 2)), np.eye(2)).shape == (2, 2)


def test_controllable_subspace_rank_floors():
    """The first block's floor is tol |B|, a later block's tol |A|."""
    B = np.array([[1e3, 0.0], [0.0, 1e-8]])
    assert lqr.controllable_subspace(np.zeros((2, 2)), B).shape == (2, 1)
    assert lqr.controllable_subspace(np.zeros((2, 2)), B, tol=1e-12).shape == (2, 2)
    A = np.array([[0.0, 0.0], [1e-8, 1e3]])  # A e1 = 1e-8 e2 + 0: below 1e-9 |A| = 1e-6
    S = lqr.controllable_subspace(A, np.array([[1.0], [0.0]]))
    assert S.shape == (2, 1)
    A[1, 0] = 1e-5
    assert lqr.controllable_subspace(A, np.array([[1.0], [0.0]])).shape == (2, 2)
    # the spectral norm, not the Frobenius norm (2.0 here, twice the spectral one)
    B = np.diag([1.0, 1.0, 1.0, 1.0, 0.1])
    assert lqr.controllable_subspace(np.zeros((5, 5)), B, tol=0.07).shape == (5, 5)
    A = np.diag([0.0, 0.0, 1.0, 1.0, 1.0, 1.0])
    A[1, 0] = 0.1  # e1 -> 0.1 e2, above 0.07 |A|_2 = 0.07, below 0.07 |A|_F = 0.14
    assert lqr.controllable_subspace(A, np.eye(6)[:, :1], tol=0.07).shape == (6, 2)


def test_controllable_subspace_stops_at_full_rank():
    """At tol = 0 any rounding residual would count: the staircase stops once it has n columns."""
    rng = np.random.default_rng(11)
    A, B = rng.standard_normal((4, 4)), rng.standard_normal((4, 1))
    S = lqr.controllable_subspace(A, B, tol=0.0)
    assert S.shape == (4, 4)
    np.testing.assert_allclose(S.T @ S, np.eye(4), atol=1e-14)


def test_new_columns_are_orthogonal_to_a_nearly_dependent_block():
    """X = S c + 1e-7 w: one Gram-Schmidt pass leaves ~1e-9 of span(S) in the new column, the
    second pass rounding; zero columns add nothing even at floor 0."""
    rng = np.random.default_rng(3)
    S, _ = np.linalg.qr(rng.standard_normal((6, 3)))
    w = rng.standard_normal(6)
    w -= S @ (S.T @ w)
    X = (S @ np.array([3.0, -2.0, 1.0]) + 1e-7 * w / np.linalg.norm(w))[:, None]
    U = lqr._new_columns(S, X, 1e-12)
    assert U.shape == (6, 1)
    assert np.abs(S.T @ U).max() < 1e-12
    assert lqr._new_columns(S, np.zeros((6, 2)), 0.0).shape == (6, 0)
    U2 = lqr._new_columns(np.zeros((6, 0)), np.hstack([S[:, :1], 2 * S[:, :1]]), 1e-9)
    assert U2.shape == (6, 1)


def test_controllability_margin_of_hand_made_pairs():
    """A scalar pair: [a - a, b] / |[a, b]| = |b| / hypot(a, b). A diagonal pair with one mode
    undriven: 0 at that mode. Two modes: the smaller, at its eigenvalue."""
    m, lam = lqr.controllability_margin(np.array([[3.0]]), np.array([[4.0]]))
    assert m == pytest.approx(0.8, rel=1e-14) and lam == 3.0
    assert isinstance(m, float) and isinstance(lam, complex)
    m, lam = lqr.controllability_margin(np.diag([1.1, 0.5]), np.array([[1.0], [0.0]]))
    assert m == 0.0 and lam == 0.5
    A, B = np.diag([-1.0, 2.0, 0.3]), np.array([[1.0], [0.05], [0.4]])
    m, lam = lqr.controllability_margin(A, B)
    want, at = _pbh(A, B)
    assert m == pytest.approx(want, rel=1e-10) and lam == at == 2.0
    # two modes, both undriven (margin exactly 0 at each): the first eigenvalue is reported
    assert lqr.controllability_margin(np.diag([1.0, -1.0]), np.zeros((2, 1))) == (0.0, 1 + 0j)


def test_the_documented_margins_and_modes(red, exact_lin):
    """Module docstring: the PBH margin 1.1e-2 (continuous) and 4.8e-3 (discrete, T = 0.02 s);
    the linearization's real pair +-0.755 1/s; the slowest closed-loop mode 1.31 1/s."""
    assert round(red.margin, 3) == 0.011
    A_d, B_d = red.exact_pair(lqr.PERIOD)
    assert _pbh(A_d, B_d)[0] == pytest.approx(4.8e-3, abs=0.05e-3)
    assert red.margin == pytest.approx(_pbh(red.A_r, red.B_r)[0], rel=1e-9)
    ev = np.linalg.eigvals(red.A_r)
    assert round(float(ev.real.max()), 3) == 0.755 and round(float(ev.real.min()), 3) == -0.755
    d = lqr.continuous_design(*exact_lin, red, PAPER, designer="lagrangian/exact",
                              period=lqr.PERIOD)
    assert round(-d.slowest_rate, 2) == 1.31
    assert d.margin == pytest.approx(_pbh(A_d, B_d)[0], rel=1e-9)


# -- the reduction ------------------------------------------------------------------------------------
def test_reduction_basis_and_pair(exact_lin):
    red = lqr.reduction(PAPER)
    A_x, B_x = exact_lin
    T = red.basis
    np.testing.assert_allclose(red.A_r, T.T @ A_x @ T, atol=1e-15)
    np.testing.assert_allclose(red.B_r, T.T @ B_x, atol=1e-15)
    np.testing.assert_allclose(red.N, lqr.constraint_null_space(PAPER, red.q0), atol=0)
    q0, qd0, tau0 = lqr.rest_point(PAPER)
    assert np.array_equal(red.q0, q0) and np.array_equal(red.qd0, qd0)
    assert np.array_equal(red.tau0, tau0)
    # velocities in null(A0): the rate half of every column is admissible
    A0 = D.terms(red.q0, np.zeros(9), PAPER).A
    np.testing.assert_allclose(A0 @ T[9:], 0.0, atol=1e-14)
    # the shape coordinates (theta, psi, a1..a4) and the admissible rates: 6 + 7 - 1 heading
    assert np.linalg.matrix_rank(T[[1, 2, 5, 6, 7, 8]]) == 6
    A_d, B_d = red.exact_pair(0.03)
    ref = scipy.signal.cont2discrete((red.A_r, red.B_r, np.eye(12), np.zeros((12, 4))), 0.03)
    np.testing.assert_allclose(A_d, ref[0], atol=1e-13)
    np.testing.assert_allclose(B_d, ref[1], atol=1e-13)


@pytest.mark.parametrize("col", [0, 3, 4])
def test_a_linearization_moved_by_a_symmetry_is_refused(col, exact_lin, monkeypatch):
    A_x, B_x = exact_lin
    scale = float(np.abs(A_x).max())
    A = A_x.copy()
    A[13, col] = 2e-12 * scale
    monkeypatch.setattr(D, "linearization", lambda *a, **k: (A, B_x))
    with pytest.raises(ParameterError) as exc:
        lqr.reduction(PAPER)
    assert str(exc.value) == ("lqr reduction: phi, x, y are no symmetry of the linearization at "
                              f"rest (|A_x e| = {2e-12 * scale:.3g})")
    A[13, col] = 1e-12 * scale  # at the bound: accepted
    assert lqr.reduction(PAPER).basis.shape == (18, 12)


# -- the hold and the Riccati design -----------------------------------------------------------------
#: An inverted pendulum (w^2 = 2) driven through four motors of different authority.
A2 = np.array([[0.0, 1.0], [2.0, 0.0]])
B2 = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 0.5, -0.5, 0.2]])


def test_zero_order_hold_is_scipys_and_keeps_the_input_count():
    A_d, B_d = lqr.zero_order_hold(A2, B2, 0.07)
    ref = scipy.signal.cont2discrete((A2, B2, np.eye(2), np.zeros((2, 4))), 0.07)
    assert A_d.shape == (2, 2) and B_d.shape == (2, 4)
    np.testing.assert_allclose(A_d, ref[0], rtol=1e-13)
    np.testing.assert_allclose(B_d, ref[1], rtol=1e-13, atol=1e-16)


def test_dlqr_is_the_riccati_fixed_point():
    A_d, B_d = lqr.zero_order_hold(A2, B2, 0.05)
    Q, R = np.diag([3.0, 0.7]), np.diag([1.0, 2.0, 0.5, 4.0])
    K = lqr.dlqr(A_d, B_d, Q, R)
    np.testing.assert_allclose(K, _riccati_fixed_point(A_d, B_d, Q, R), rtol=1e-9, atol=1e-12)
    assert max(abs(np.linalg.eigvals(A_d - B_d @ K))) < 1


def test_an_uncontrollable_pair_is_refused_in_one_line():
    with pytest.raises(ParameterError) as exc:
        lqr.dlqr(np.diag([1.1, 0.5]), np.array([[1.0], [0.0]]), np.eye(2), np.eye(1))
    assert str(exc.value) == ("lqr design: the reduced pair is not controllable (PBH margin 0 "
                              "<= 1e-08 at eigenvalue 0.5+0j, 2 states)")


def test_a_pair_at_the_pbh_threshold_is_refused():
    """x+ = x + b u: margin |b| / hypot(1, b), exactly 1e-8 at b = 1e-8 (refused), 2e-8 above."""
    with pytest.raises(ParameterError) as exc:
        lqr.dlqr(np.eye(1), np.array([[1e-8]]), np.eye(1), np.eye(1))
    assert str(exc.value) == ("lqr design: the reduced pair is not controllable (PBH margin 1e-08 "
                              "<= 1e-08 at eigenvalue 1+0j, 1 states)")
    assert np.isfinite(lqr.dlqr(np.eye(1), np.array([[2e-8]]), np.eye(1), np.eye(1))).all()


def test_a_riccati_without_stabilizing_solution_is_refused_in_one_line():
    """A mode on the unit circle that Q does not see: the symplectic pencil has eigenvalues on
    it."""
    with pytest.raises(ParameterError) as exc:
        lqr.dlqr(np.diag([2.0, 1.0]), np.array([[1.0], [1.0]]), np.zeros((2, 2)), np.eye(1))
    msg = str(exc.value)
    assert msg.startswith("lqr design: the Riccati equation has no stabilizing solution (")
    assert msg.endswith(")") and "\n" not in msg and len(msg) > 70


def test_weight_matrices_are_checked():
    A_d, B_d = lqr.zero_order_hold(A2, B2, 0.05)
    good_Q, good_R = np.eye(2), np.eye(4)
    bad = [(np.eye(3), good_R, "lqr weights Q: expected a finite symmetric (2, 2) matrix, got "
                               "shape (3, 3)"),
           (good_Q, np.eye(3), "lqr weights R: expected a finite symmetric (4, 4) matrix, got "
                               "shape (3, 3)"),
           (np.array([[1.0, math.nan], [math.nan, 1.0]]), good_R, "lqr weights Q: expected"),
           (good_Q, np.diag([1.0, 1.0, math.inf, 1.0]), "lqr weights R: expected"),
           (np.array([[1.0, 0.5 + 2e-12], [0.5, 1.0]]), good_R, "lqr weights Q: expected"),
           (good_Q, np.diag([1.0, 1.0, 1.0, 1e-13]),
            "lqr weights R: not positive definite (smallest eigenvalue 1e-13)"),
           (good_Q, np.diag([1.0, 1.0, 1.0, 1e-12]),  # at the bound: refused
            "lqr weights R: not positive definite (smallest eigenvalue 1e-12)"),
           (np.diag([1.0, -1e-11]), good_R,
            "lqr weights Q: not positive semi-definite (smallest eigenvalue -1e-11)")]
    for Q, R, msg in bad:
        with pytest.raises(ParameterError) as exc:
            lqr.dlqr(A_d, B_d, Q, R)
        assert str(exc.value).startswith(msg), (msg, str(exc.value))
    # within the tolerances: asymmetric by rounding, R just positive, Q just not negative
    for Q, R in ((np.array([[1.0, 0.5e-12], [0.0, 1.0]]), good_R),
                 (good_Q, np.diag([1.0, 1.0, 1.0, 1e-11])),
                 (np.diag([1.0, -1e-13]), good_R), (np.diag([1.0, 0.0]), good_R),
                 (np.diag([1.0, -1e-12]), good_R),  # at the bound: accepted
                 (good_Q * 1e6, np.eye(4) * 1e-6)):
        assert lqr._check_weights(Q, R, (2, 4)) is None
    assert np.all(np.isfinite(lqr.dlqr(A_d, B_d, np.diag([1.0, 0.0]), np.eye(4) * 1e-6)))
    # asymmetric within crossval's rounding allowance but not within scipy's: one line
    with pytest.raises(ParameterError) as exc:
        lqr.dlqr(A_d, B_d, np.array([[1.0, 0.5 + 0.5e-12], [0.5, 1.0]]), good_R)
    assert str(exc.value) == ("lqr design: the Riccati equation has no stabilizing solution "
                              "(Matrix q should be symmetric/hermitian.)")
    with pytest.raises(ParameterError, match="R: not positive definite"):
        lqr.dlqr(A_d, B_d, good_Q, np.diag([1e6, 1.0, 1.0, 1e-7]))
    with pytest.raises(ParameterError, match="Q: not positive semi-definite"):
        lqr.dlqr(A_d, B_d, np.diag([1e6, -1e-5]), good_R)
    with pytest.raises(ParameterError, match="Q: expected"):
        lqr.dlqr(A_d, B_d, np.array([[1e6, 1e-5], [0.0, 1.0]]), good_R)


#: The reduced coordinates of the hand-made designs: theta and its rate (columns 1 and 10).
PICK = [1, 10]


def _fake_red(T, q0=None):
    n = T.shape[1]
    return lqr.Reduction(T, np.zeros((9, 7)), np.zeros(9) if q0 is None else q0, np.zeros(9),
                         np.array([0.1, -0.2, 0.3, -0.4]), np.zeros((n, n)), np.zeros((n, 4)),
                         1.0)


def test_continuous_design_of_a_hand_made_pair():
    """A_x = T A2 T^T, B_x = T B2: the hold, Q_r = diag(Q_x[1, 1], Q_x[10, 10]), the fixed point
    of the Riccati difference equation; K_x = K T^T; the closed loop's eigenvalues."""
    T = np.eye(18)[:, PICK]
    red = _fake_red(T)
    w = lqr.Weights(shell_angle=0.3, shell_rate=0.4, torque=0.7)
    d = lqr.continuous_design(T @ A2 @ T.T, T @ B2, red, ODD, designer="pinocchio/derivatives",
                              period=0.04, weights=w)
    A_d, B_d = scipy.signal.cont2discrete((A2, B2, np.eye(2), np.zeros((2, 4))), 0.04)[:2]
    rate = math.sqrt(9.0 / 0.3)
    Q = np.diag([1 / 0.3 ** 2, 1 / (0.4 * rate) ** 2])
    R = np.eye(4) / (0.7 * 0.25 * 9.0 * 0.15) ** 2
    K = _riccati_fixed_point(A_d, B_d, Q, R)
    assert (d.designer, d.model, d.how, d.period) == ("pinocchio/derivatives", "pinocchio",
                                                      "derivatives", 0.04)
    assert isinstance(d.period, float) and d.cpu_s == 0.0
    np.testing.assert_allclose(d.A_d, A_d, rtol=1e-13)
    np.testing.assert_allclose(d.B_d, B_d, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(d.K, K, rtol=1e-9)
    K_x = np.zeros((4, 18))
    K_x[:, PICK] = K
    np.testing.assert_allclose(d.K_x, K_x, rtol=1e-9, atol=0)
    assert d.margin == pytest.approx(_pbh(A_d, B_d)[0], rel=1e-9)
    ev = np.sort_complex(np.linalg.eigvals(A_d - B_d @ K))
    np.testing.assert_allclose(np.sort_complex(d.eigenvalues), ev, rtol=1e-9)
    rho = float(max(abs(ev)))
    assert d.spectral_radius == pytest.approx(rho, rel=1e-9) and rho < 1
    assert d.slowest_rate == pytest.approx(math.log(rho) / 0.04, rel=1e-9)
    # the default weights: Weights()
    d0 = lqr.continuous_design(T @ A2 @ T.T, T @ B2, red, ODD, designer="x/y", period=0.04)
    Q0 = np.diag([1 / 0.1 ** 2, 1 / (0.2 * rate) ** 2])
    R0 = np.eye(4) / (0.5 * 0.25 * 9.0 * 0.15) ** 2
    np.testing.assert_allclose(d0.K, _riccati_fixed_point(A_d, B_d, Q0, R0), rtol=1e-9)


def test_transition_design_reduces_by_the_basis():
    """Phi = T Phi_r T^T + (a part outside span(T), dropped): the design of (Phi_r, Gamma_r)."""
    T = np.eye(18)[:, PICK]
    A_d, B_d = lqr.zero_order_hold(A2, B2, 0.02)
    outside = np.eye(18)[:, [0, 12]]
    Phi = T @ A_d @ T.T + outside @ np.array([[0.5, 0.1], [0.2, 0.7]]) @ outside.T
    Gamma = T @ B_d + outside @ np.ones((2, 4))
    d = lqr.transition_design(Phi.tolist(), Gamma.tolist(), _fake_red(T), ODD,
                              designer="mujoco/transition", period=0.02,
                              weights=lqr.Weights(torque=0.2))
    np.testing.assert_array_equal(d.A_d, A_d)
    np.testing.assert_array_equal(d.B_d, B_d)
    rate = math.sqrt(9.0 / 0.3)
    Q = np.diag([1 / 0.1 ** 2, 1 / (0.2 * rate) ** 2])
    R = np.eye(4) / (0.2 * 0.25 * 9.0 * 0.15) ** 2
    np.testing.assert_allclose(d.K, _riccati_fixed_point(A_d, B_d, Q, R), rtol=1e-9)
    assert (d.model, d.how, d.period) == ("mujoco", "transition", 0.02)


def test_a_bad_period_is_refused_everywhere():
    T = np.eye(18)[:, PICK]
    red = _fake_red(T)
    for bad in (0.0, -0.02, math.nan, math.inf, "0.02", None):
        msg = f"lqr period: {bad!r} must be a number > 0 (s)"
        for call, args in ((lqr.continuous_design, (T @ A2 @ T.T, T @ B2, red, ODD)),
                           (lqr.transition_design, (np.eye(18), T @ B2, red, ODD))):
            with pytest.raises(ParameterError) as exc:
                call(*args, designer="a/b", period=bad)
            assert str(exc.value) == msg
        for call, args in ((lqr.whole_steps, (bad, 0.0, "x")),
                           (lqr.LqrController, (np.zeros((4, 18)), np.zeros(9), np.zeros(4),
                                                bad))):
            with pytest.raises(ParameterError) as exc:
                call(*args)
            assert str(exc.value) == msg


def test_whole_steps():
    assert lqr.whole_steps(0.02, 0.0, "x") == 1
    assert lqr.whole_steps(0.02, 1e-4, "x") == 200
    assert lqr.whole_steps(1, 0.5, "x") == 2
    assert lqr.whole_steps(0.02, 0.02, "x") == 1
    assert lqr.whole_steps(0.02, 0.02 / 3 * (1 + 0.5e-9), "x") == 3
    assert lqr.whole_steps(1e9, 1e9 + 1.0, "x") == 1  # off by exactly 1e-9 of the period
    for dt in (0.03, 0.05, 0.0075, 0.02 / 3 * (1 + 2e-9)):
        with pytest.raises(ParameterError) as exc:
            lqr.whole_steps(0.02, dt, "the plant")
        assert str(exc.value) == (f"lqr period: 0.02 s is not a whole number of the plant's "
                                  f"steps dt = {dt:g} s")


# -- the controller -----------------------------------------------------------------------------------
#: The controller test's start pose, body rate (rad/s) and period (s).
START, GYRO, PERIOD = (0.3, 1.2, -0.4), np.array([0.2, -0.1, 0.3]), 0.02


def _zxz(rot):
    return rot.as_euler("ZXZ")


def _expected_state(R0, q0, t, tracker, alpha, alpha_d, R):
    """x - x0 at time t of a constant body rate from R0: scipy's rotation, its z-x-z angles and
    their rates by central differences, the rolling velocity W_omega x R e_z."""
    rot = lambda s: Rotation.from_matrix(R0) * Rotation.from_rotvec(GYRO * s)  # noqa: E731
    h = 1e-6
    after, before = np.unwrap([_zxz(rot(t + h)), _zxz(rot(t - h))], axis=0)
    rates = (after - before) / (2 * h)
    W_w = rot(t).as_matrix() @ GYRO
    wrap = lambda a: (a + math.pi) % (2 * math.pi) - math.pi  # noqa: E731
    dq = np.concatenate([wrap(_zxz(rot(t)) - q0[:3]), tracker[:2] - q0[3:5],
                         wrap(alpha - q0[5:])])
    return np.concatenate([dq, rates, R * np.array([W_w[1], -W_w[0]]), alpha_d])


def test_controller_state_and_torque_from_the_sensors():
    q0 = lqr.rest_point(ODD)[0]
    R0 = euler_zxz_to_matrix(*START)
    rng = np.random.default_rng(5)
    K_x, tau0 = rng.standard_normal(72), np.array([0.1, -0.2, 0.3, -0.4])
    c = lqr.LqrController(K_x, q0.reshape(3, 3), tau0.reshape(2, 2), 0.02)
    assert c.rate_hz == 50.0 and c.period == 0.02 and c.K_x.shape == (4, 18)
    assert c.q0.shape == (9,) and c.tau0.shape == (4,)
    alpha = q0[5:] + np.array([0.1, -0.2, 2 * math.pi + 0.05, -2 * math.pi - 0.3])
    alpha_d = np.array([0.5, -0.4, 0.3, 0.2])
    tracker = np.array([0.05, -0.02, 0.3])
    for _ in range(2):  # a reset starts over
        c.reset(ODD, R0)
        for k in (1, 2, 3):
            obs = Observation(k * PERIOD, alpha, alpha_d, GYRO.copy(), np.zeros(3), tracker)
            want = _expected_state(R0, q0, k * PERIOD, tracker, alpha, alpha_d, 0.3)
            x = c.state(obs)
            np.testing.assert_allclose(x, want, atol=1e-8)
        c.reset(ODD, R0)
        obs = Observation(PERIOD, alpha, alpha_d, GYRO.copy(), np.zeros(3), tracker)
        want = _expected_state(R0, q0, PERIOD, tracker, alpha, alpha_d, 0.3)
        np.testing.assert_allclose(c(obs), tau0 - K_x.reshape(4, 18) @ want, atol=1e-7)


def test_controller_of_a_design_and_its_gimbal_lock():
    from crossval.errors import SingularConfiguration

    d = SimpleNamespace(K_x=np.ones((4, 18)), period=0.05)
    red = SimpleNamespace(q0=np.arange(9.0), tau0=np.array([1.0, 2.0, 3.0, 4.0]))
    c = lqr.LqrController.of(d, red)
    assert c.period == 0.05 and c.rate_hz == 20.0
    assert np.array_equal(c.q0, np.arange(9.0)) and np.array_equal(c.tau0, [1.0, 2.0, 3.0, 4.0])
    assert np.array_equal(c.K_x, np.ones((4, 18)))
    c.reset(PAPER, np.eye(3))
    obs = Observation(0.05, np.zeros(4), np.zeros(4), np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(SingularConfiguration, match=r"^lqr t = 0\.05 s: theta = "):
        c(obs)


# -- the designs of every model ------------------------------------------------------------------
def test_model_designs_of_the_exact_model_and_a_bad_name(red):
    w = lqr.Weights(torque=0.2)
    done, why_not, r = lqr.model_designs(PAPER, {"bogus": "bogus", "lagrangian": "lagrangian"},
                                         period=0.04, weights=w, red=red)
    assert r is red and set(done) == {"lagrangian/exact"}
    assert why_not == {"bogus": "engine: unknown engine 'bogus'; known: pinocchio, mujoco, "
                                "pybullet, drake"}
    d = done["lagrangian/exact"]
    assert (d.model, d.how, d.period) == ("lagrangian", "exact", 0.04)
    assert 0 < d.cpu_s < 1.0  # this design's CPU time, not the process's
    A_d, B_d = scipy.signal.cont2discrete((red.A_r, red.B_r, np.eye(12), np.zeros((12, 4))),
                                          0.04)[:2]
    np.testing.assert_allclose(d.A_d, A_d, atol=1e-13)
    Q_x, R = w.matrices(PAPER)
    K = _riccati_fixed_point(A_d, B_d, red.basis.T @ Q_x @ red.basis, R, n=3000)
    np.testing.assert_allclose(d.K, K, rtol=1e-7, atol=1e-9 * np.abs(K).max())
    done, why_not, _ = lqr.model_designs(PAPER, {"lagrangian": "lagrangian"}, red=red,
                                         weights=lqr.Weights(torque=-1.0))
    assert done == {} and why_not == {
        "lagrangian/exact": "lqr weights.torque: -1.0 must be a number > 0"}
    with pytest.raises(ParameterError, match="lqr period"):
        lqr.model_designs(PAPER, {}, period=0.0, red=red)


def test_model_designs_go_on_after_a_failed_source(red, exact_lin, monkeypatch):
    def bad(red, period):
        raise ParameterError("no such linearization")

    def good(red, period):
        return ("continuous",) + exact_lin

    monkeypatch.setattr(lqr, "_linearization_sources", lambda name, adapter: [("bad", bad),
                                                                              ("good", good)])
    done, why_not, _ = lqr.model_designs(PAPER, {"m": SimpleNamespace()}, red=red)
    assert set(done) == {"m/good"} and why_not == {"m/bad": "no such linearization"}
    np.testing.assert_allclose(done["m/good"].A_d, red.exact_pair(0.02)[0], atol=1e-14)


class _Engine:
    """A stand-in engine adapter: a plant stepping at 0.1 ms, the given capabilities."""

    def __init__(self, name, params=PAPER):
        self.name, self.params = name, params
        self.capabilities = SimpleNamespace()
        self.opened = []

    def closed_loop_plant(self, q0, qd0, **options):
        self.opened.append((np.array(q0), np.array(qd0)))
        return SimpleNamespace(dt=1e-4, close=lambda: None)


def test_engine_linearizations_at_the_reductions_operating_point(red, exact_lin, monkeypatch):
    """An engine's derivatives and a contact engine's transition over the period (200 steps of
    0.1 ms) are taken at the reduction's (q0, qd0, tau0), its torque included."""
    from crossval.engines import derivatives_, transition_

    red = dataclasses.replace(red, tau0=np.array([0.1, -0.2, 0.3, -0.4]))
    calls = []

    def linearization(adapter, q, qd, tau=(0.0, 0.0, 0.0, 0.0)):
        calls.append(("derivatives", adapter, q, qd, tau, None))
        return exact_lin

    def transition(adapter, q, qd, tau=(0.0, 0.0, 0.0, 0.0), *, steps=1):
        calls.append(("transition", adapter, q, qd, tau, steps))
        A_d, B_d = red.exact_pair(0.02)
        return SimpleNamespace(A=red.basis @ A_d @ red.basis.T, B=red.basis @ B_d)

    monkeypatch.setattr(derivatives_, "linearization", linearization)
    monkeypatch.setattr(transition_, "transition_jacobians", transition)
    pin, muj = _Engine("pinocchio"), _Engine("mujoco")
    done, why_not, _ = lqr.model_designs(PAPER, {"pinocchio": pin, "mujoco": muj}, red=red)
    assert why_not == {} and set(done) == {"pinocchio/derivatives", "mujoco/transition"}
    assert [c[0] for c in calls] == ["derivatives", "transition"]
    for how, adapter, q, qd, tau, _ in calls:
        assert adapter is (pin if how == "derivatives" else muj)
        assert q is red.q0 and qd is red.qd0 and tau is red.tau0
    assert calls[1][5] == 200
    (q0, qd0), = muj.opened
    assert np.array_equal(q0, red.q0) and np.array_equal(qd0, red.qd0)
    for d in done.values():  # both the exact pair, through their own paths
        np.testing.assert_allclose(d.A_d, red.exact_pair(0.02)[0], atol=1e-13)
    nameless = _Engine("x")
    del nameless.name
    _, why_not, _ = lqr.model_designs(PAPER, {"mujoco": nameless}, period=0.01234, red=red)
    assert why_not == {"mujoco/transition": "lqr period: 0.01234 s is not a whole number of "
                                            "the plant's steps dt = 0.0001 s"}


def test_model_designs_load_names_for_the_robot():
    r = lqr.reduction(ODD)
    done, _, _ = lqr.model_designs(ODD, {"lagrangian": "lagrangian"}, red=r)
    np.testing.assert_allclose(done["lagrangian/exact"].A_d, r.exact_pair(0.02)[0], atol=1e-13)


def test_model_designs_defaults(red):
    done, _, r = lqr.model_designs(PAPER, {"lagrangian": "lagrangian"})
    d = done["lagrangian/exact"]
    assert d.period == 0.02 and r.basis.shape == (18, 12)
    np.testing.assert_allclose(d.A_d, red.exact_pair(0.02)[0], atol=1e-14)
    assert round(-d.slowest_rate, 2) == 1.31  # the default weights (class docstring)


def test_linearization_sources_by_capability():
    ref = SimpleNamespace(capabilities=SimpleNamespace(reference=True), params=PAPER)
    assert [h for h, _ in lqr._linearization_sources("mine", ref)] == ["exact"]
    eng = SimpleNamespace(capabilities=SimpleNamespace())
    assert [h for h, _ in lqr._linearization_sources("pinocchio", eng)] == ["derivatives"]
    assert [h for h, _ in lqr._linearization_sources("mujoco", eng)] == ["transition"]
    assert [h for h, _ in lqr._linearization_sources("drake", eng)] == ["derivatives",
                                                                       "transition"]
    assert lqr._linearization_sources("other", eng) == []
    assert lqr._has_transition("pybullet") and not lqr._has_transition("pinocchio")


# -- gains and closed-loop measures ------------------------------------------------------------------
def test_gain_difference_by_block():
    K_ref = 2.0 * np.ones((4, 18))
    K_ref[:, 14:18] = 0.0  # a zero block: its absolute difference
    K = K_ref.copy()
    K[:, 0] += 1.0
    K[:, 14:18] += 0.5
    K[0, 3] += 3.0  # x: in no block, in the total
    g = lqr.gain_difference(K.tolist(), K_ref.tolist())
    assert set(g) == {"total", "shell_angles", "pendulum_angles", "shell_rates",
                      "centre_velocity", "pendulum_rates"}
    assert g["total"] == pytest.approx(math.sqrt(4 + 4 + 9) / math.sqrt(4 * 4 * 14), rel=1e-14)
    assert g["shell_angles"] == pytest.approx(2 / math.sqrt(48), rel=1e-14)
    assert g["pendulum_rates"] == pytest.approx(2.0, rel=1e-14)
    assert g["pendulum_angles"] == g["shell_rates"] == g["centre_velocity"] == 0.0
    K2 = K_ref.copy()
    K2[:, 12] = -1.0  # centre velocity columns 12, 13
    assert lqr.gain_difference(K2, K_ref)["centre_velocity"] == pytest.approx(
        math.sqrt(4 * 9) / math.sqrt(32), rel=1e-14)
    K3 = K_ref.copy()
    K3[1, 8], K3[2, 11] = 4.0, 6.0  # a4's angle (column 8), psi's rate (column 11)
    g3 = lqr.gain_difference(K3, K_ref)
    assert g3["pendulum_angles"] == pytest.approx(2 / math.sqrt(64), rel=1e-14)
    assert g3["shell_rates"] == pytest.approx(4 / math.sqrt(48), rel=1e-14)


def _run(q0, states, t, tau=None, stopped=None, meta=None):
    """A closed-loop run (the fields lqr reads) through the paper states [(q, qd)]."""
    fs = [FloatingState.from_paper(q, qd, PAPER.R, t=tk) for (q, qd), tk in zip(states, t)]
    get = lambda name: np.array([getattr(s, name) for s in fs])  # noqa: E731
    return SimpleNamespace(t=np.asarray(t, float), W_p=get("W_p"), W_R_B=get("W_R_B"),
                           W_v=get("W_v"), B_omega=get("B_omega"), alpha=get("alpha"),
                           alpha_d=get("alpha_d"),
                           tau=np.zeros((len(t), 4)) if tau is None else tau,
                           stopped=stopped, meta=meta or {})


def test_reduced_states_wrap_the_angles_not_the_centre(red):
    rng = np.random.default_rng(7)
    T, _ = np.linalg.qr(rng.standard_normal((18, 5)))
    r = _fake_red(T, q0=red.q0)
    dqs = [np.array([0.3, 0.2, -0.25, 7.0, -4.0, 0.1, -0.2, 0.3, -0.4]),
           np.array([-0.2, -0.1, 0.4, 0.5, 9.0, 1.0, 2.0, -3.0, 0.2])]
    shift = np.array([2 * math.pi, 0, -2 * math.pi, 0, 0, 2 * math.pi, -4 * math.pi, 0, 0])
    qds = [rng.standard_normal(9) for _ in dqs]
    run = _run(red.q0, [(red.q0 + dq + shift, qd) for dq, qd in zip(dqs, qds)], [0.0, 0.1])
    Z = lqr.reduced_states(run, r)
    want = np.array([T.T @ np.concatenate([dq, qd]) for dq, qd in zip(dqs, qds)])
    np.testing.assert_allclose(Z, want, atol=1e-12)


def test_linear_prediction_holds_the_first_period():
    A, B, K = np.array([[0.9]]), np.array([[2.0]]), np.array([[0.2]])  # A - B K = 0.5
    np.testing.assert_allclose(lqr.linear_prediction(A, B, K, np.array([1.0]), 4),
                               [[1.0], [0.9], [0.45], [0.225]], rtol=1e-15)
    np.testing.assert_array_equal(lqr.linear_prediction(A, B, K, np.array([1.0]), 1), [[1.0]])
    np.testing.assert_array_equal(lqr.linear_prediction(A, B, K, np.array([2.0]), 2),
                                  [[2.0], [1.8]])


def _slope(t, y):
    t, ly = np.asarray(t, float), np.log(np.asarray(y, float))
    return float(((t - t.mean()) * (ly - ly.mean())).sum() / ((t - t.mean()) ** 2).sum())


def test_modal_decay_follows_the_slowest_left_eigenvector():
    """A non-normal A_cl = V diag(0.5, 0.8) V^-1: the modal coordinate of 0.8 (left
    eigenvector) decays at ln 0.8 / T exactly."""
    V = np.array([[1.0, 1.0], [0.0, 1.0]])
    A_cl = V @ np.diag([0.5, 0.8]) @ np.linalg.inv(V)
    Z = np.array([np.linalg.matrix_power(A_cl, k) @ [1.0, 1.0] for k in range(20)])
    fitted, predicted = lqr.modal_decay(Z, A_cl, 0.05)
    assert predicted == pytest.approx(math.log(0.8) / 0.05, rel=1e-12)
    assert fitted == pytest.approx(math.log(0.8) / 0.05, rel=1e-9)
    Z[0] = [50.0, -30.0]  # tick 0 (no command yet) is not fitted
    assert lqr.modal_decay(Z, A_cl, 0.05)[0] == pytest.approx(math.log(0.8) / 0.05, rel=1e-9)
    fitted, predicted = lqr.modal_decay(-Z, -A_cl, 0.05)  # |lambda|, |y|
    assert fitted == pytest.approx(math.log(0.8) / 0.05, rel=1e-9)
    assert predicted == pytest.approx(math.log(0.8) / 0.05, rel=1e-12)


def test_modal_decay_stops_at_the_floor():
    """Fitted while |y_k| >= 1e-3 |y_1| (the tick at the floor itself included), over k >= 1."""
    A = np.array([[0.5]])
    y = [100.0, 1.0, 0.1, 0.03, 0.001, 1e-7, 5.0, 5.0]
    fitted, _ = lqr.modal_decay(np.array(y)[:, None], A, 0.1)
    assert fitted == pytest.approx(_slope([0.1, 0.2, 0.3, 0.4], y[1:5]), rel=1e-12)
    y = [1.0] + [0.5 ** k for k in range(1, 12)] + [1.0, 1.0]  # 0.5^11 < 1e-3 / 2
    assert lqr.modal_decay(np.array(y)[:, None], A, 0.1)[0] == pytest.approx(
        math.log(0.5) / 0.1, rel=1e-12)
    for y in ([1.0, 0.5], [1.0, 0.0, 0.5, 0.25], [1.0, 1.0, 1e-5, 1e-6]):
        fitted, predicted = lqr.modal_decay(np.array(y)[:, None], A, 0.1)
        assert math.isnan(fitted) and predicted == pytest.approx(math.log(0.5) / 0.1)
    fitted, _ = lqr.modal_decay(np.array([1.0, 1.0, 0.5])[:, None], A, 0.1)
    assert fitted == pytest.approx(math.log(0.5) / 0.1, rel=1e-12)


def test_rel_max():
    assert lqr._rel_max(np.array([1.0, -3.0]), np.array([2.0, -4.0])) == 0.75
    assert lqr._rel_max(np.array([1.0, -3.0]), np.zeros(2)) == 3.0
    assert lqr._rel_max(np.array([1.0, -3.0]), np.array([0.5, -0.25])) == 6.0
    assert lqr._rel_max(np.array([1.0, math.inf]), np.ones(2)) == math.inf
    assert lqr._rel_max(np.array([1.0, math.nan]), np.ones(2)) == math.inf
    assert lqr._rel(np.array([3.0, 4.0]), np.zeros(2)) == 5.0
    assert lqr._rel(np.array([3.0, 4.0]), np.array([0.0, 10.0])) == 0.5
    assert lqr._rel(np.array([3.0, 4.0]), np.array([0.0, 0.5])) == 10.0


def _decaying_run(red, n=12, ratio=0.6, **kw):
    """The rest, the centre rolling at vx_k = ratio^(k-1) (vx_0 = 1), vy = 0.75 vx: speed 1.25
    vx; ticks every 0.1 s."""
    vx = np.array([1.0] + [ratio ** (k - 1) for k in range(1, n)])
    states = []
    for k in range(n):
        q, qd = red.q0.copy(), np.zeros(9)
        q[3:5] = [0.01 * k, -0.02 * k]
        qd[3:5] = [vx[k], 0.75 * vx[k]]
        states.append((q, qd))
    return _run(red.q0, states, 0.1 * np.arange(n), **kw), vx


def test_closed_loop_measures_of_a_hand_made_run(red):
    """z = the centre's x velocity (basis e_12); the design's pair (1, 1), K = 0.5: A_cl = 0.5,
    the run decays at 0.6 per tick. Push 2.0: 5 % is 0.1, first below at tick 6."""
    tau = np.zeros((12, 4))
    tau[3, 2], tau[4, 1] = -0.7, 0.5
    run, vx = _decaying_run(red, tau=tau, meta={"wall_time_s": 1.5})
    r = _fake_red(np.eye(18)[:, [12]], q0=red.q0)
    d = SimpleNamespace(K=np.array([[0.5]]), period=0.1)
    pair = (np.array([[1.0]]), np.array([[1.0]]))
    m = lqr.closed_loop_measures(run, d, r, pair, 2.0)
    assert m["stopped"] is None and m["wall_time_s"] == 1.5
    assert m["t"] == pytest.approx(list(0.1 * np.arange(12)), abs=1e-15)
    np.testing.assert_allclose(m["speed"], 1.25 * vx, rtol=1e-14)
    assert m["time_to_stop"] == pytest.approx(0.6, abs=1e-15)
    assert m["peak_torque"] == 0.7
    assert m["final_position"] == pytest.approx([0.11, -0.22], abs=1e-15)
    assert m["final_speed"] == pytest.approx(1.25 * 0.6 ** 10, rel=1e-13)
    assert m["decay_rate"] == pytest.approx(math.log(0.6) / 0.1, rel=1e-9)
    assert m["predicted_decay_rate"] == pytest.approx(math.log(0.5) / 0.1, rel=1e-12)
    assert m["decay_error"] == pytest.approx(abs(math.log(0.6 / 0.5) / math.log(0.5)), rel=1e-9)
    lin = np.array([1.0] + [0.5 ** (k - 1) for k in range(1, 12)])
    assert m["linear_deviation"] == pytest.approx(np.abs(vx - lin).max(), rel=1e-12)
    # stopped early, never below, always below
    assert math.isinf(lqr.closed_loop_measures(
        _decaying_run(red, stopped="gimbal lock")[0], d, r, pair, 2.0)["time_to_stop"])
    assert math.isinf(lqr.closed_loop_measures(run, d, r, pair, 0.1)["time_to_stop"])
    assert lqr.closed_loop_measures(run, d, r, pair, 100.0)["time_to_stop"] == 0.0
    # the stop threshold itself counts as moving; below from the last tick only
    for v, t_stop in (([1.0, 0.5, 0.25, 0.125, 0.1, 0.05, 0.01], 0.5), ([1.0, 0.5, 0.3, 0.05], 0.3)):
        states = [(red.q0, np.eye(9)[3] * vk) for vk in v]
        m = lqr.closed_loop_measures(_run(red.q0, states, 0.1 * np.arange(len(v))), d, r, pair,
                                     2.0)  # 5 % of 2.0: 0.1
        assert m["time_to_stop"] == pytest.approx(t_stop, abs=1e-15)
    # a run too short to fit: decay error inf
    short = lqr.closed_loop_measures(_decaying_run(red, n=2)[0], d, r, pair, 2.0)
    assert math.isnan(short["decay_rate"]) and short["decay_error"] == math.inf


# -- the study -----------------------------------------------------------------------------------
def _model(closed_loop, kind="exact"):
    return SimpleNamespace(capabilities=SimpleNamespace(closed_loop=closed_loop, kind=kind))


def test_default_matrix():
    models = {"lagrangian": _model(True), "pinocchio": _model(True),
              "mujoco": _model(True, "contact"), "pybullet": _model(True, "contact"),
              "drake": _model(False, "contact"), "bare": SimpleNamespace(),
              "nokind": SimpleNamespace(capabilities=SimpleNamespace(closed_loop=True))}
    designers = ["lagrangian/exact", "pinocchio/derivatives", "mujoco/transition",
                 "pybullet/transition", "drake/transition"]
    assert lqr.default_matrix(models, iter(designers), PAPER) == {
        "pinocchio": designers, "mujoco": ["lagrangian/exact", "mujoco/transition"]}
    full = lqr.default_matrix(models, designers, PAPER, full=True)
    assert full == {n: designers for n in ("lagrangian", "pinocchio", "mujoco", "pybullet",
                                           "nokind")}
    assert lqr.default_matrix({"drake": _model(False)}, designers, PAPER) == {}
    assert lqr.default_matrix({"lagrangian": _model(True)}, designers, PAPER) == {
        "lagrangian": designers}



def test_a_model_name_with_a_slash_keeps_its_designs():
    """A user's model may be named with a '/' ("acme/sim"): its designer labels are
    f"{name}/{how}", so the label splits at its last '/', and the contact model's own designs
    are found by that name."""
    models = {"lagrangian": _model(True), "acme/sim": _model(True, "contact")}
    designers = ["lagrangian/exact", "acme/sim/transition", "acme/transition"]
    matrix = lqr.default_matrix(models, designers, PAPER)
    assert matrix["acme/sim"] == ["lagrangian/exact", "acme/sim/transition"]
    T = np.eye(18)[:, PICK]
    A_d, B_d = lqr.zero_order_hold(A2, B2, 0.02)
    d = lqr.design(A_d, B_d, _fake_red(T), ODD, designer="acme/sim/transition", period=0.02)
    assert (d.model, d.how) == ("acme/sim", "transition")

def test_default_matrix_and_designs_of_registered_names(red):
    """Names are loaded for the given robot; a period that is no whole number of MuJoCo's steps
    leaves its transition undesigned, the reason naming it."""
    assert lqr.default_matrix({"pinocchio": "pinocchio"}, ["a/exact"], PAPER) == {
        "pinocchio": ["a/exact"]}
    done, why_not, _ = lqr.model_designs(PAPER, {"mujoco": "mujoco"}, period=0.01234, red=red)
    assert done == {} and why_not == {"mujoco/transition": "lqr period: 0.01234 s is not a "
                                      "whole number of mujoco's steps dt = 0.0001 s"}


def test_a_study_without_runs(red):
    """The exact design only; plants that are not models or not loaded, designers that were not
    designed: recorded, not run. The defaults are the documented ones."""
    study = lqr.lqr_study(PAPER, {"lagrangian": "lagrangian", "bogus": "bogus"},
                          plants={"nosuch": ["lagrangian/exact"], "bogus": ["lagrangian/exact"],
                                  "lagrangian": ["nosuch/x"]})
    bogus = "engine: unknown engine 'bogus'; known: pinocchio, mujoco, pybullet, drake"
    assert study["not_designed"] == {"bogus": bogus}
    assert study["not_run"] == {"nosuch": "not among the models", "bogus": bogus}
    assert study["matrix"] == {"lagrangian/exact": {}}
    assert (study["period"], study["horizon"], study["push"]) == (0.02, 2.5, 0.2)
    assert study["weights"] == {"shell_angle": 0.1, "pendulum_angle": 0.5, "shell_rate": 0.2,
                                "centre_velocity": 0.2, "pendulum_rate": 1.0, "torque": 0.5}
    assert study["states"] == 12 and study["reference"] == "lagrangian/exact"
    assert study["pbh_margin"] == pytest.approx(red.margin, rel=1e-12)
    assert 0 < study["cpu_s"] < 5.0
    e = study["designs"]["lagrangian/exact"]
    assert e["gain_difference"] is None and (e["model"], e["how"]) == ("lagrangian", "exact")
    assert e["exact_radius"] == pytest.approx(e["spectral_radius"], rel=1e-12)
    assert round(e["exact_radius"], 4) == 0.9742  # docs/tolerances.md's measured radius
    assert e["pbh_margin"] == pytest.approx(4.8e-3, abs=0.05e-3) and 0 < e["cpu_s"] < 1.0
    assert e["slowest_rate"] == pytest.approx(math.log(e["spectral_radius"]) / 0.02, rel=1e-12)
    assert np.array(e["K_x"]).shape == (4, 18) and len(e["eigenvalues"]) == 12
    ev = np.array(e["eigenvalues"])
    assert max(np.hypot(ev[:, 0], ev[:, 1])) == pytest.approx(e["spectral_radius"], rel=1e-12)
    assert np.abs(ev[:, 1]).max() > 0  # complex pairs: [re, im]
    other = lqr.lqr_study(PAPER, {"lagrangian": "lagrangian"}, period=0.04, horizon=1.0,
                          push=0.1, plants={}, weights=lqr.Weights(torque=0.2))
    assert (other["period"], other["horizon"], other["push"]) == (0.04, 1.0, 0.1)
    assert other["weights"]["torque"] == 0.2 and other["not_run"] == {}
    o = other["designs"]["lagrangian/exact"]
    # a designer not designed is skipped, the next one runs (and fails on the bad push)
    bad = lqr.lqr_study(PAPER, {"lagrangian": "lagrangian"}, push=-1.0,
                        plants={"lagrangian": ["nosuch/x", "lagrangian/exact"]})
    assert bad["not_run"] == {"lagrangian": "lqr push: -1.0 must be a number >= 0 (R/s)"}
    assert o["exact_radius"] == pytest.approx(o["spectral_radius"], rel=1e-12)
    assert o["slowest_rate"] == pytest.approx(math.log(o["spectral_radius"]) / 0.04, rel=1e-12)


def test_design_entry_against_a_reference():
    T = np.eye(18)[:, PICK]
    A_d, B_d = lqr.zero_order_hold(A2, B2, 0.02)
    ref = lqr.design(A_d, B_d, _fake_red(T), ODD, designer="a/exact", period=0.02)
    d = dataclasses.replace(ref, K=1.1 * ref.K, K_x=1.1 * ref.K_x)
    e = lqr._design_entry(d, ref, (A_d, B_d))
    assert e["gain_difference"]["total"] == pytest.approx(0.1, rel=1e-12)
    radius = max(abs(np.linalg.eigvals(A_d - 1.1 * B_d @ ref.K)))
    assert e["exact_radius"] == pytest.approx(radius, rel=1e-12)
    assert e["spectral_radius"] == pytest.approx(ref.spectral_radius, rel=1e-15)
    assert lqr._design_entry(d, None, (A_d, B_d))["gain_difference"] is None
    assert lqr._design_entry(ref, ref, (A_d, B_d))["gain_difference"] is None


def _entry(model, how, K_x, radius):
    return {"model": model, "how": how, "K_x": K_x, "exact_radius": radius}


def test_lqr_checks_of_a_hand_made_study():
    K = np.ones((4, 18))
    study = {"push": 0.25, "horizon": 2.0, "reference": "lagrangian/exact",
             "designs": {"lagrangian/exact": _entry("lagrangian", "exact", K.tolist(), 0.97),
                         "pinocchio/derivatives": _entry("pinocchio", "derivatives",
                                                         (1.5 * K).tolist(), 0.98),
                         "mujoco/transition": _entry("mujoco", "transition", (1 + 1e-7) * K,
                                                     1.2)},
             "matrix": {"lagrangian/exact": {"mujoco": {"decay_error": 0.004,
                                                        "linear_deviation": 0.03,
                                                        "time_to_stop": 1.5}}}}
    got = {(c.quantity, c.engine, c.where): c for c in lqr.lqr_checks(study)}
    where = "lagrangian/exact's LQR on mujoco, pushed at 0.25 R/s"
    assert set(got) == {
        ("lqr_gains", "pinocchio", "LQR gains of pinocchio/derivatives against lagrangian/exact"),
        ("lqr_gains_transition", "mujoco",
         "LQR gains of mujoco/transition against lagrangian/exact"),
        ("lqr_closed_loop_radius", "lagrangian", "lagrangian/exact's gains on the exact model"),
        ("lqr_closed_loop_radius", "pinocchio",
         "pinocchio/derivatives's gains on the exact model"),
        ("lqr_closed_loop_radius", "mujoco", "mujoco/transition's gains on the exact model"),
        ("lqr_closed_loop_decay", "mujoco", where), ("lqr_closed_loop_linear", "mujoco", where),
        ("lqr_closed_loop_stop_time", "mujoco", where)}
    assert all(c.area == "derivatives" for c in got.values())
    v = {k[:2]: c.value for k, c in got.items()}
    assert v[("lqr_gains", "pinocchio")] == pytest.approx(0.5, rel=1e-14)
    assert v[("lqr_gains_transition", "mujoco")] == pytest.approx(1e-7, rel=1e-6)
    assert v[("lqr_closed_loop_radius", "mujoco")] == 1.2
    assert v[("lqr_closed_loop_decay", "mujoco")] == 0.004
    assert v[("lqr_closed_loop_linear", "mujoco")] == 0.03
    assert v[("lqr_closed_loop_stop_time", "mujoco")] == 0.75
    details = got[("lqr_closed_loop_decay", "mujoco", where)].details
    assert details == {"designer": "lagrangian/exact", "time_to_stop": 1.5}
    assert got[("lqr_closed_loop_stop_time", "mujoco", where)].details == details
    assert got[("lqr_closed_loop_linear", "mujoco", where)].details == details
    failed = {k[:2] for k, c in got.items() if not c.passed}
    assert failed == {("lqr_gains", "pinocchio"), ("lqr_closed_loop_radius", "mujoco")}
    study["reference"] = None
    assert {c.quantity for c in lqr.lqr_checks(study, area="x")} == {
        "lqr_closed_loop_radius", "lqr_closed_loop_decay", "lqr_closed_loop_linear",
        "lqr_closed_loop_stop_time"}
    assert {c.area for c in lqr.lqr_checks(study, area="x")} == {"x"}
    del study["reference"]
    assert len(lqr.lqr_checks(study)) == 6


class _Bare:
    """A plant model without a name, whose plant steps at 3 ms."""

    closed = False

    def closed_loop_plant(self, q0, qd0, **options):
        return SimpleNamespace(dt=0.003, close=self.close)

    def close(self):
        self.closed = True


def test_run_design_names_a_nameless_plant_by_its_type(red):
    bare = _Bare()
    with pytest.raises(ParameterError) as exc:
        lqr.run_design(SimpleNamespace(period=0.02), red, bare, PAPER, horizon=0.1, push=0.1,
                       exact_pair=None)
    assert str(exc.value) == ("lqr period: 0.02 s is not a whole number of _Bare's steps "
                              "dt = 0.003 s")
    assert bare.closed


def test_run_design_on_a_robot_of_radius_0_3():
    """The push in R/s: the centre starts at 0.2 R/s = 0.06 length/s, and stops (5 % of that)
    where its speed stays below 0.003."""
    red = lqr.reduction(ODD)
    A_x, B_x = D.linearization(red.q0, red.qd0, red.tau0, ODD)
    np.testing.assert_allclose(red.A_r, red.basis.T @ A_x @ red.basis, atol=1e-13)
    d = lqr.continuous_design(A_x, B_x, red, ODD, designer="lagrangian/exact", period=0.02)
    m = lqr.run_design(d, red, "pinocchio", ODD, horizon=1.6, push=0.2,
                       exact_pair=red.exact_pair(0.02))
    t, speed = np.array(m["t"]), np.array(m["speed"])
    assert speed[0] == pytest.approx(0.06, rel=1e-12) and t[-1] == pytest.approx(1.6)
    last = int(np.flatnonzero(speed >= 0.05 * 0.06)[-1])
    assert last < len(t) - 1 and m["time_to_stop"] == pytest.approx(t[last + 1], abs=1e-12)
    assert m["stopped"] is None and m["decay_error"] < 0.01
    assert m["linear_deviation"] < 0.05  # the plant is this robot's: the design's linear loop


def test_study_passes_its_settings_on(red, monkeypatch):
    """The default plant matrix gets the loaded models, the designs, the robot and ``full``
    (False by default); the weights reach the design; no models: no reference."""
    seen = []

    def matrix(models, designs, params, *, full=False):
        seen.append((dict(models), dict(designs), params, full))
        return {}

    monkeypatch.setattr(lqr, "default_matrix", matrix)
    study = lqr.lqr_study(ODD, {"lagrangian": "lagrangian"})
    (models, designs, params, full), = seen
    assert params is ODD and full is False and set(designs) == {"lagrangian/exact"}
    assert set(models) == {"lagrangian"} and models["lagrangian"].params is ODD
    lqr.lqr_study(ODD, {"lagrangian": "lagrangian"}, full=True)
    assert seen[-1][3] is True
    # the design is the robot's own: K of the Riccati fixed point on ODD's exact pair
    r = lqr.reduction(ODD)
    Q_x, R = lqr.Weights().matrices(ODD)
    K = _riccati_fixed_point(*r.exact_pair(0.02), r.basis.T @ Q_x @ r.basis, R)
    K_x = np.array(study["designs"]["lagrangian/exact"]["K_x"])
    np.testing.assert_allclose(K_x, K @ r.basis.T, rtol=1e-7, atol=1e-9 * np.abs(K).max())
    w = lqr.Weights(torque=0.2)
    study = lqr.lqr_study(PAPER, {"lagrangian": "lagrangian"}, plants={}, weights=w)
    Q_x, R = w.matrices(PAPER)
    K = _riccati_fixed_point(*red.exact_pair(0.02), red.basis.T @ Q_x @ red.basis, R)
    K_x = np.array(study["designs"]["lagrangian/exact"]["K_x"])
    np.testing.assert_allclose(K_x, K @ red.basis.T, rtol=1e-7, atol=1e-9 * np.abs(K).max())
    empty = lqr.lqr_study(PAPER, {}, plants={})
    assert empty["reference"] is None and empty["designs"] == {} and empty["matrix"] == {}


def test_cpu_times_are_differences_of_the_process_clock(monkeypatch):
    """A clock that ticks 1 s per reading from 1000 s: each design's CPU time and the study's are
    differences of readings (a few seconds), not sums (2000 s and more)."""
    clock = itertools.count(1000.0, 1.0)
    monkeypatch.setattr(lqr.time, "process_time", lambda: next(clock))
    study = lqr.lqr_study(PAPER, {"lagrangian": "lagrangian"}, plants={})
    assert 0 < study["designs"]["lagrangian/exact"]["cpu_s"] < 100
    assert 0 < study["cpu_s"] < 100
