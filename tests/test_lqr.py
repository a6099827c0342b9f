"""The LQR stabilizer designed on each model's linearization (crossval/closedloop/lqr.py).

Independent expectations:

* the zero-order hold and the discrete Riccati solution against their closed forms (a scalar
  system, the double integrator), written here;
* the reduction's claims: orthonormal columns, no heading or centre in it, A_x's restriction
  exact, the push admissible (the rolling constraint v = W_omega x R e_z written here) with no
  heading momentum ((M qd)_phi with M from crossval.lagrangian.mass_matrix);
* the closed loop on Pinocchio's exact plant (a different implementation of the physics than
  the design's linearization) decays at the rate of the slowest eigenvalue of A_d - B_d K;
* planted mistakes (K's sign flipped, the motors' order reversed) destabilize the loop and
  the checks fail.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.checks.tolerances import TOLERANCES
from crossval.closedloop import lqr
from crossval.errors import ParameterError
from crossval.foundations.conventions import euler_rates_to_world_omega_matrix
from crossval.foundations.params import PAPER
from crossval.lagrangian import derivatives as D

#: Bounds from the one tolerance table (reasons and measurements there).
TOL = {"pinocchio": TOLERANCES[("lqr_gains", "pinocchio", "*")].bound,
       "mujoco": TOLERANCES[("lqr_gains_transition", "mujoco", "*")].bound,
       "decay": TOLERANCES[("lqr_closed_loop_decay", "*", "*")].bound,
       "decay_linear": TOLERANCES[("lqr_closed_loop_decay_linear", "*", "*")].bound}
#: The small push of the linear decay test (R/s): its second-order terms are 1/200 of the
#: default push's.
SMALL_PUSH = 0.001


#: How long the planted unstable loops run (s): their speed has grown past the push's.
UNSTABLE_HORIZON = 0.6


@pytest.fixture(scope="module")
def red():
    return lqr.reduction(PAPER)


@pytest.fixture(scope="module")
def exact_design(red):
    A_x, B_x = D.linearization(red.q0, red.qd0, red.tau0, PAPER)
    return lqr.continuous_design(A_x, B_x, red, PAPER, designer="lagrangian/exact",
                                 period=lqr.PERIOD)


# -- the pieces against closed forms ------------------------------------------------------------------
def test_zero_order_hold_matches_the_closed_forms():
    a, b, T = -0.7, 2.0, 0.05
    A_d, B_d = lqr.zero_order_hold(np.array([[a]]), np.array([[b]]), T)
    assert A_d[0, 0] == pytest.approx(math.exp(a * T), rel=1e-14)
    assert B_d[0, 0] == pytest.approx((math.exp(a * T) - 1) / a * b, rel=1e-13)
    A_d, B_d = lqr.zero_order_hold(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), T)
    np.testing.assert_allclose(A_d, [[1.0, T], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(B_d, [[T * T / 2], [T]], rtol=1e-13)


def test_dlqr_matches_the_scalar_riccati_closed_form():
    """x+ = a x + b u, cost q x^2 + r u^2: P solves b^2 P^2 + (r - a^2 r - q b^2) P - q r = 0
    (P > 0), K = a b P / (r + b^2 P)."""
    a, b, q, r = 1.05, 0.3, 2.0, 0.5
    c = r - a * a * r - q * b * b
    P = (-c + math.sqrt(c * c + 4 * b * b * q * r)) / (2 * b * b)
    K = lqr.dlqr(np.array([[a]]), np.array([[b]]), np.array([[q]]), np.array([[r]]))
    assert K[0, 0] == pytest.approx(a * b * P / (r + b * b * P), rel=1e-12)
    assert abs(a - b * K[0, 0]) < 1


def test_controllable_subspace_of_a_decoupled_pair():
    """Two integrators, only the first driven: the subspace is the first axis."""
    A = np.diag([0.0, 0.0])
    S = lqr.controllable_subspace(A, np.array([[1.0], [0.0]]))
    np.testing.assert_allclose(np.abs(S), [[1.0], [0.0]], atol=1e-15)


# -- the reduction -----------------------------------------------------------------------------------
def test_reduction_drops_heading_and_centre_and_is_exact(red):
    T = red.basis
    assert T.shape == (18, 12)
    np.testing.assert_allclose(T.T @ T, np.eye(12), atol=1e-13)
    assert np.abs(T[list(lqr.SYMMETRIES)]).max() == 0.0  # phi, x, y positions out
    A_x, B_x = D.linearization(red.q0, red.qd0, red.tau0, PAPER)
    scale = np.abs(A_x).max()
    # phi, x, y are symmetries: A_x does not depend on them ...
    assert np.abs(A_x[:, list(lqr.SYMMETRIES)]).max() < 1e-12 * scale
    # ... so the restriction is exact up to motion along them (rows phi, x, y of A_x T)
    others = [i for i in range(18) if i not in lqr.SYMMETRIES]
    assert np.abs((A_x @ T - T @ red.A_r)[others]).max() < 1e-12 * scale
    assert np.abs(B_x - T @ red.B_r).max() < 1e-12 * np.abs(B_x).max()
    assert red.margin > lqr.PBH_THRESHOLD


def test_the_push_rolls_without_heading_momentum(red):
    qd = lqr.push_velocity(PAPER, red.q0, 0.2)
    W_w = euler_rates_to_world_omega_matrix(red.q0[0], red.q0[1]) @ qd[:3]
    np.testing.assert_allclose(qd[3:5], PAPER.R * np.array([W_w[1], -W_w[0]]), atol=1e-14)
    assert math.hypot(qd[3], qd[4]) == pytest.approx(0.2 * PAPER.R, rel=1e-14)
    assert qd[3] > 0  # along +x
    M = L.mass_matrix(red.q0, PAPER)
    assert abs((M @ qd)[0]) < 1e-14


def test_the_heading_pair_is_uncontrollable(red):
    """Keeping heading (the 14 null-space coordinates): the design refuses, one line."""
    A_x, B_x = D.linearization(red.q0, red.qd0, red.tau0, PAPER)
    TN = np.kron(np.eye(2), red.N)
    A_d, B_d = lqr.zero_order_hold(TN.T @ A_x @ TN, TN.T @ B_x, lqr.PERIOD)
    with pytest.raises(ParameterError, match="not controllable") as exc:
        lqr.dlqr(A_d, B_d, np.eye(14), np.eye(4))
    assert "\n" not in str(exc.value)
    assert lqr.controllability_margin(A_d, B_d)[0] < 1e-14


# -- the designs ------------------------------------------------------------------------------------
def test_exact_closed_loop_is_stable(exact_design):
    assert exact_design.spectral_radius < 1
    assert exact_design.slowest_rate < 0


def test_pinocchio_gains_match_the_exact_ones(red, exact_design):
    from crossval.engines import derivatives_, get_engine

    A_x, B_x = derivatives_.linearization(get_engine("pinocchio", PAPER), red.q0, red.qd0,
                                          red.tau0)
    d = lqr.continuous_design(A_x, B_x, red, PAPER, designer="pinocchio/derivatives",
                              period=lqr.PERIOD)
    assert lqr.gain_difference(d.K_x, exact_design.K_x)["total"] < TOL["pinocchio"]


# -- the closed loop -----------------------------------------------------------------------------------
def _exact_run(red, d, push, horizon=lqr.HORIZON):
    return lqr.run_design(d, red, "pinocchio", PAPER, horizon=horizon, push=push,
                          exact_pair=red.exact_pair(d.period))


def test_simulated_decay_is_the_slowest_eigenvalues(red, exact_design):
    """At a small push the motion is linear: the slowest mode's simulated decay rate is
    ln |lambda_1| / T; at the default push within the second-order terms' bound."""
    m = _exact_run(red, exact_design, SMALL_PUSH)
    assert m["predicted_decay_rate"] == pytest.approx(exact_design.slowest_rate, rel=1e-12)
    assert m["decay_error"] < TOL["decay_linear"]
    m = _exact_run(red, exact_design, lqr.PUSH)
    assert m["decay_error"] < TOL["decay"]
    assert m["time_to_stop"] < lqr.HORIZON
    assert m["final_speed"] < lqr.STOP_FRACTION * lqr.PUSH * PAPER.R


def _planted(d, **change):
    import dataclasses

    return dataclasses.replace(d, **change)


def test_planted_mistakes_destabilize_and_fail_the_checks(red, exact_design):
    """K with its sign flipped; a design whose B has the motors in reverse order."""
    A_d, B_d = red.exact_pair(exact_design.period)
    flipped = _planted(exact_design, designer="pinocchio/derivatives", model="pinocchio",
                       how="derivatives", K=-exact_design.K, K_x=-exact_design.K_x)
    reversed_B = lqr.design(A_d, B_d[:, ::-1], red, PAPER, designer="pinocchio/derivatives",
                            period=exact_design.period)
    for bad in (flipped, reversed_B):  # reversed_B's gains drive the motors in their true order
        assert np.max(np.abs(np.linalg.eigvals(A_d - B_d @ bad.K))) > 1
        m = _exact_run(red, bad, lqr.PUSH, horizon=UNSTABLE_HORIZON)  # before it falls over
        assert math.isinf(m["time_to_stop"]) and m["final_speed"] > lqr.PUSH * PAPER.R
        study = _study_of({"lagrangian/exact": exact_design, "pinocchio/derivatives": bad}, red,
                          {"pinocchio/derivatives": {"pinocchio": m}})
        failed = {c.quantity for c in lqr.lqr_checks(study) if not c.passed}
        assert {"lqr_gains", "lqr_closed_loop_radius", "lqr_closed_loop_stop_time"} <= failed


def test_a_first_order_discretization_fails_the_gains_check(red, exact_design):
    """A_d = I + A_r T, B_d = B_r T (Euler) in place of the exact hold: still stable, but its
    gains are 10 % off, far beyond even the contact engines' bounds."""
    euler = lqr.design(np.eye(12) + red.A_r * lqr.PERIOD, red.B_r * lqr.PERIOD, red, PAPER,
                       designer="pinocchio/derivatives", period=lqr.PERIOD)
    assert lqr.gain_difference(euler.K_x, exact_design.K_x)["total"] > 100 * TOL["mujoco"]
    study = _study_of({"lagrangian/exact": exact_design, "pinocchio/derivatives": euler}, red,
                      {})
    failed = {c.quantity for c in lqr.lqr_checks(study) if not c.passed}
    assert failed == {"lqr_gains"}


def _study_of(designs, red, matrix):
    pair = red.exact_pair(lqr.PERIOD)
    return {"push": lqr.PUSH, "horizon": lqr.HORIZON, "reference": "lagrangian/exact",
            "designs": {k: lqr._design_entry(d, designs["lagrangian/exact"], pair)
                        for k, d in designs.items()},
            "matrix": matrix}


def test_matrix_on_the_exact_model_and_a_contact_engine():
    """Every designer on both plants, the gains and the closed-loop checks pass, the result
    is JSON-ready, and the contact engine's design differs from the exact one within its
    bound."""
    from crossval.foundations import jsonio

    models = {"lagrangian": "lagrangian", "pinocchio": "pinocchio", "mujoco": "mujoco"}
    designers = ["lagrangian/exact", "pinocchio/derivatives", "mujoco/transition"]
    study = lqr.lqr_study(PAPER, models, plants={"pinocchio": designers,
                                                 "mujoco": ["lagrangian/exact",
                                                            "mujoco/transition"]})
    assert set(study["designs"]) == set(designers), study["not_designed"]
    assert set(study["matrix"]["lagrangian/exact"]) == {"pinocchio", "mujoco"}
    checks = lqr.lqr_checks(study)
    assert checks and all(c.passed for c in checks), [c for c in checks if not c.passed]
    assert study["designs"]["mujoco/transition"]["gain_difference"]["total"] < TOL["mujoco"]
    for row in study["matrix"].values():
        for m in row.values():
            assert math.hypot(*m["final_position"]) < 0.05 * PAPER.R
    json.loads(jsonio.dumps(study))


# -- bad input ----------------------------------------------------------------------------------------
def test_bad_input_is_one_line(red, exact_design):
    A_d, B_d = red.exact_pair(lqr.PERIOD)
    Q = np.eye(12)
    for R, what in ((np.diag([1.0, 1.0, 1.0, 0.0]), "R: not positive definite"),
                    (-np.eye(4), "R: not positive definite"),
                    (np.eye(3), "R: expected")):
        with pytest.raises(ParameterError, match=f"lqr weights {what}") as exc:
            lqr.dlqr(A_d, B_d, Q, R)
        assert "\n" not in str(exc.value)
    with pytest.raises(ParameterError, match="lqr weights Q: not positive semi-definite"):
        lqr.dlqr(A_d, B_d, -Q, np.eye(4))
    odd = _planted(exact_design, period=0.01234)
    with pytest.raises(ParameterError, match=r"0\.01234 s is not a whole number of mujoco's "
                                             r"steps dt = 0\.0001 s") as exc:
        lqr.run_design(odd, red, "mujoco", PAPER, horizon=0.1234, push=0.1,
                       exact_pair=(A_d, B_d))
    assert "\n" not in str(exc.value)
    for bad in (0.0, -0.02, math.nan):
        with pytest.raises(ParameterError, match="lqr period"):
            lqr.whole_steps(bad, 1e-4, "mujoco")
    with pytest.raises(ParameterError, match="lqr push"):
        lqr.push_velocity(PAPER, red.q0, -1.0)
    with pytest.raises(ParameterError, match="lqr weights.torque"):
        lqr.Weights(torque=0.0).matrices(PAPER)
