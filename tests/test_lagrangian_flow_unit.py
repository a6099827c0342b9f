"""Fast unit tests of the exact model's variational flow (crossval/lagrangian/flow.py) and of
the simulation options of crossval/lagrangian/__init__.py that its tests do not reach.

Expectations from outside the code under test:

* what the flow hands to scipy's ``solve_ivp`` and what its Transition records, read from a spy
  that wraps the real ``solve_ivp`` (the module docstring's DOP853 at the given rtol and atol,
  Phi(0) = I, Gamma(0) = 0, one interval of ``duration``);
* the flow's end state for the paper_literal energy against the nonlinear model's own
  integration (``crossval.lagrangian.simulate``, DOP853 at rtol 1e-13);
* the constraint rows against central differences (h = 1e-6) of the contact point's velocity
  written here: v_c = v_centre + omega x (-R e_z), omega of the z-x-z Euler rates in closed form,
  on the prototype robot (R = 0.165 m, not the paper's 1);
* the branch of arg(mu) against the brute-force nearest of (+-arg mu + 2 pi k) / T, and the
  eigenvalues of written maps (a rotation with the exact rationals 3/5, 4/5);
* each bad argument's message naming the argument it documents.
"""

from __future__ import annotations

import math
from fractions import Fraction
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.integrate

from crossval import lagrangian as L
from crossval.errors import ParameterError
from crossval.foundations.params import PAPER, PRESETS
from crossval.known import transitions as KT
from crossval.lagrangian import flow

PROTO = PRESETS["prototype"]
#: A generic state: no angle at a multiple of pi / 2, every rate nonzero.
Q_GEN = np.array([0.3, 1.1, -0.7, 0.2, -0.4, 0.5, -1.2, 2.0, 0.9])
QD_GEN = np.array([0.4, -0.3, 0.8, 0.1, -0.2, 1.5, -0.6, 0.7, -1.1])


def _spy(monkeypatch, result=None):
    """Replace scipy.integrate.solve_ivp by a recorder of its calls (and their solutions), or
    by one that returns ``result`` without integrating."""
    calls = []
    real = scipy.integrate.solve_ivp

    def spy(fun, t_span, y0, **kw):
        sol = real(fun, t_span, y0, **kw) if result is None else result
        calls.append(SimpleNamespace(t_span=t_span, y0=np.array(y0), kw=kw, sol=sol))
        return sol

    monkeypatch.setattr(scipy.integrate, "solve_ivp", spy)
    return calls


# -- exact_transition ------------------------------------------------------------------------
def test_exact_transition_runs_dop853_with_its_settings_and_records_them(monkeypatch):
    """The module docstring's integration: one DOP853 run over (0, duration) of (x, Phi, Gamma)
    from (x0, I, 0), at the rtol and atol given; the Transition is that run's end, one interval
    (steps 1, dt = duration), eps 0 (no perturbation), its settings what ran."""
    calls = _spy(monkeypatch)
    q = flow.resting_state()
    X = flow.exact_transition(q, np.zeros(9), np.zeros(4), 0.004, PAPER, locked=True,
                              rtol=1e-10, atol=1e-11)
    assert len(calls) == 1
    c = calls[0]
    assert c.kw == {"method": "DOP853", "rtol": 1e-10, "atol": 1e-11}
    assert tuple(c.t_span) == (0.0, 0.004)
    assert np.array_equal(c.y0, np.concatenate([q, np.zeros(9), np.eye(18).ravel(), np.zeros(72)]))
    y = c.sol.y[:, -1]
    assert np.array_equal(X.A, y[18:342].reshape(18, 18)) and np.array_equal(X.B, y[342:].reshape(18, 4))
    assert np.array_equal(X.x0, np.r_[q, np.zeros(9)]) and np.array_equal(X.x1, y[:18])
    assert (X.dt, X.steps, X.duration) == (0.004, 1, 0.004)
    assert X.eps == 0.0 and isinstance(X.eps, float)
    assert X.method == "variational equations, DOP853"
    assert X.settings == {"integrator": "DOP853", "rtol": 1e-10, "atol": 1e-11,
                          "variant": "corrected", "locked": True, "nfev": int(c.sol.nfev)}
    assert X.settings["nfev"] > 0


def test_exact_transition_follows_the_energy_variant():
    """paper_literal's flow ends where the nonlinear model's own paper_literal integration does,
    which is 1e3 times the agreement away from the corrected model's end state."""
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    X = flow.exact_transition(q, qd, tau, 0.01, variant="paper_literal")
    ends = {}
    for variant in ("paper_literal", "corrected"):
        tr = L.simulate((q, qd), 0.01, tau, PAPER, variant, n_samples=2, rtol=1e-13, atol=1e-14)
        ends[variant] = np.r_[tr.q[-1], tr.qd[-1]]
    assert np.max(np.abs(X.x1 - ends["paper_literal"])) <= 1e-11
    assert np.max(np.abs(ends["paper_literal"] - ends["corrected"])) >= 1e-8
    assert X.settings["variant"] == "paper_literal" and X.settings["locked"] is False


def test_exact_transition_reports_a_failed_integration(monkeypatch):
    failed = SimpleNamespace(success=False, message="Required step size is less than spacing")
    _spy(monkeypatch, failed)
    q, qd, tau = KT.states(PAPER)["rolling"]
    with pytest.raises(ParameterError, match=r"^exact_transition: the integration failed "
                                             r"\(Required step size is less than spacing\)$"):
        flow.exact_transition(q, qd, tau, 0.01)


def test_bad_arguments_name_themselves():
    q, qd, tau = KT.states(PAPER)["rolling"]
    cases = [
        (lambda: flow.exact_transition(q[:8], qd, tau, 0.01), r"^q: expected shape"),
        (lambda: flow.exact_transition(q, qd[:8], tau, 0.01), r"^qd: expected shape"),
        (lambda: flow.exact_transition(q, qd, tau[:3], 0.01), r"^tau: expected shape"),
        (lambda: flow.exact_transition(q, qd, tau, 0.0), r"^duration: 0\.0 must be"),
        (lambda: flow.exact_transition(q, qd, tau, 0.01, locked="yes"),
         r"^locked: 'yes' must be True or False$"),
        (lambda: flow.constraint_rows(q[:8], qd), r"^q: expected shape"),
        (lambda: flow.constraint_rows(q, qd[:8]), r"^qd: expected shape"),
        (lambda: flow.discrete_eigenvalues(np.eye(2), -1.0), r"^dt: -1\.0 must be"),
        (lambda: flow.discrete_frequency(1j, -2.0), r"^duration: -2\.0 must be"),
        (lambda: flow.resting_state((0.0, 1.0)), r"^angles: expected shape"),
    ]
    for fn, pattern in cases:
        with pytest.raises(ParameterError, match=pattern):
            fn()


# -- the admissible directions -----------------------------------------------------------------
def _contact_velocity(x: np.ndarray, R: float) -> np.ndarray:
    """(2,) the horizontal velocity of the shell's lowest point, v + omega x (-R e_z), with
    omega = dphi e_z + dtheta Rz(phi) e_x + dpsi Rz(phi) Rx(theta) e_z (z-x-z angles)."""
    ph, th = x[0], x[1]
    dph, dth, dps = x[9:12]
    w = np.array([dth * math.cos(ph) + dps * math.sin(ph) * math.sin(th),
                  dth * math.sin(ph) - dps * math.cos(ph) * math.sin(th),
                  dph + dps * math.cos(th)])
    return np.array([x[12] - R * w[1], x[13] + R * w[0]])


def _contact_jacobian(q, qd, R: float, h: float = 1e-6) -> np.ndarray:
    x = np.r_[q, qd]
    return np.column_stack([(_contact_velocity(x + h * e, R) - _contact_velocity(x - h * e, R))
                            / (2 * h) for e in np.eye(18)])


def test_constraint_rows_are_the_jacobian_of_the_contact_velocity_of_that_robot():
    """C = d(A qd)/d(q, qd): the central differences of the contact velocity written here, on the
    prototype (R = 0.165 m); the paper robot's rows (R = 1) are far from them."""
    J = _contact_jacobian(Q_GEN, QD_GEN, PROTO.R)
    C = flow.constraint_rows(Q_GEN, QD_GEN, PROTO)
    assert np.max(np.abs(C - J)) <= 1e-8
    assert np.max(np.abs(flow.constraint_rows(Q_GEN, QD_GEN) - J)) >= 0.1


def test_admissible_basis_of_that_robot_spans_the_null_space_of_the_contact_jacobian():
    J = _contact_jacobian(Q_GEN, QD_GEN, PROTO.R)
    V = flow.admissible_basis(Q_GEN, QD_GEN, PROTO)
    assert V.shape == (18, 16)
    assert np.allclose(V.T @ V, np.eye(16), atol=1e-13)
    assert np.max(np.abs(J @ V)) <= 1e-8


# -- eigenvalues, frequencies, the reduced map -----------------------------------------------------
_ROT = [[Fraction(3, 5), Fraction(-4, 5)], [Fraction(4, 5), Fraction(3, 5)]]
#: log(3/5 +- 4/5 i): |mu| = 1, arg mu = atan2(4, 3).
_ARG = math.atan2(4.0, 3.0)


def test_discrete_eigenvalues_of_a_map_written_in_exact_rationals():
    dt = 0.1
    lam = flow.discrete_eigenvalues(_ROT, dt)
    assert np.allclose(np.sort_complex(lam), [-1j * _ARG / dt, 1j * _ARG / dt], atol=1e-12)


def test_oscillation_frequencies_with_a_zero_floor_leave_out_the_real_modes():
    """floor = 0 is allowed (">= 0"); the decaying and the neutral mode have Im lambda = 0,
    which is not above the floor: only the rotation's +omega remains."""
    omega, dt = 2.5, 1e-3
    c, s = math.cos(omega * dt), math.sin(omega * dt)
    Phi = np.diag([1.0, 1.0, math.exp(-2 * dt), 1.0])
    Phi[:2, :2] = [[c, -s], [s, c]]
    got = flow.discrete_oscillation_frequencies(Phi, dt, floor=0.0)
    assert got.shape == (1,) and abs(got[0] - omega) <= 1e-12 * omega
    assert flow.discrete_oscillation_frequencies(Phi, dt, floor=0).shape == (1,)


def _nearest_branch(mu: complex, T: float, guess: float) -> float:
    a = abs(math.atan2(mu.imag, mu.real))
    branches = [(s * a + 2 * math.pi * k) / T for s in (1.0, -1.0) for k in range(-30, 31)]
    return min(branches, key=lambda w: abs(w - guess))


def test_discrete_frequency_with_a_guess_is_the_nearest_branch():
    """(+-arg mu + 2 pi k) / T nearest the guess, for maps of 0 to 6 whole turns, both members of
    each conjugate pair, and guesses near and far from the truth (random, seeded: no ties);
    |arg mu| from 0.18 (below 1 / pi) to 2.8."""
    rng = np.random.default_rng(7)
    T = 1.5
    for turns in range(7):
        for frac in (0.2, 0.37, 1.9, 2.8, 5.1, 6.1):
            w = (2 * math.pi * turns + frac) / T
            for mu in (np.exp(1j * w * T), np.exp(-1j * w * T)):
                assert flow.discrete_frequency(mu, T, w + 0.05 / T) == pytest.approx(w, rel=1e-12)
                for guess in rng.uniform(0.0, 30.0, 12):
                    assert flow.discrete_frequency(mu, T, guess) == pytest.approx(
                        _nearest_branch(mu, T, guess), rel=1e-12, abs=1e-12)


def test_reduced_reads_the_map_in_the_bases_given():
    """V1^T Phi V0 with V1 given, V0^T Phi V0 without; a map of exact rationals gives a float
    map whose eigenvalues are the rotation's."""
    rng = np.random.default_rng(3)
    Phi = rng.normal(size=(4, 4))
    V0 = np.linalg.qr(rng.normal(size=(4, 2)))[0]
    V1 = np.linalg.qr(rng.normal(size=(4, 2)))[0]
    assert np.allclose(flow.reduced(Phi, V0, V1), V1.T @ Phi @ V0, atol=1e-14)
    assert np.allclose(flow.reduced(Phi, V0), V0.T @ Phi @ V0, atol=1e-14)
    assert np.max(np.abs(V1.T @ Phi @ V0 - V0.T @ Phi @ V0)) > 0.1
    Q = np.array([[0.6, 0.8], [-0.8, 0.6]])
    red = flow.reduced(_ROT, Q)
    assert red.dtype == np.float64
    mu = np.sort_complex(np.linalg.eigvals(red))
    assert np.allclose(mu, [0.6 - 0.8j, 0.6 + 0.8j], atol=1e-14)


# -- simulate's torque and solve options ---------------------------------------------------------
def test_simulate_with_kkt_never_takes_the_elimination_solve(monkeypatch):
    """method="kkt" solves the KKT system (the rows of Eq. 31-34 are the elimination's): the
    elimination solve ``_solve`` sees no method other than "kkt", free or locked, while
    method="elimination" does reach it (the recorder is in the path)."""
    seen = []
    real = L._solve

    def recorder(M, V, G, A, Adq, F, method, locked=False):
        seen.append(method)
        return real(M, V, G, A, Adq, F, method, locked)

    monkeypatch.setattr(L, "_solve", recorder)
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    L.simulate((q, qd), 0.005, tau, n_samples=2)
    L.simulate((flow.resting_state(), np.zeros(9)), 0.005, n_samples=2, locked=True)
    assert all(m == "kkt" for m in seen), sorted(set(map(str, seen)))
    L.simulate((q, qd), 0.005, tau, n_samples=2, method="elimination")
    assert "elimination" in seen


def test_callable_torque_under_tilted_gravity_is_the_constant_torque():
    """A callable returning a constant drives the same motion, bit for bit, as the constant, with
    a horizontal gravity part too (the extended problem)."""
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    g = PAPER.g
    gravity = (0.05 * g, -0.03 * g, -g)
    const = L.simulate((q, qd), 0.01, tau, n_samples=3, gravity=gravity)
    called = L.simulate((q, qd), 0.01, lambda t, q_, qd_: tuple(tau), n_samples=3, gravity=gravity)
    assert np.array_equal(const.q, called.q) and np.array_equal(const.qd, called.qd)
    assert np.max(np.abs(const.q - L.simulate((q, qd), 0.01, tau, n_samples=3).q)) > 1e-9


def test_callable_torque_returning_none_is_a_parameter_error():
    q, qd, _ = KT.states(PAPER)["rolling"]
    with pytest.raises(ParameterError, match=r"^tau: callable must return 4 finite numbers"):
        L.simulate((q, qd), 0.01, lambda t, q_, qd_: [None] * 4, n_samples=2)


def test_initial_velocity_projects_m_orthogonally_by_default():
    """Without ``locked`` the projection is the free one: the qd nearest qd0 in the kinetic
    metric with A qd = 0, from the KKT system [[M, A^T], [A, 0]] [qd; nu] = [M qd0; 0] solved
    here (the pendulum rates move but are not zeroed)."""
    gen, P = L._gen("corrected"), L._ptuple(PAPER)
    M, A = L.mass_matrix(Q_GEN), L.constraint_matrix(Q_GEN)
    K = np.block([[M, A.T], [A, np.zeros((2, 2))]])
    want = np.linalg.solve(K, np.r_[M @ QD_GEN, 0.0, 0.0])[:9]
    qd, res, projected = L._initial_velocity(gen, Q_GEN, QD_GEN, P, True)
    assert projected is True and res == pytest.approx(np.linalg.norm(A @ QD_GEN), rel=1e-12)
    assert np.max(np.abs(qd - want)) <= 1e-12
    assert np.min(np.abs(want[5:])) > 0.1
