"""Tests of the hand-derived Lagrangian (crossval.lagrangian), issue #3.

Independent reference: a numpy re-implementation of the kinematics written from the paper's
geometry (world bob positions, angular-velocity Jacobians from rotation-matrix derivatives),
complex-friendly so that complex-step differentiation gives exact (machine-precision)
derivatives. It shares nothing with crossval.lagrangian.symbolic except params.motor_rotations().
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.checks.tolerances import TOLERANCES
from crossval.errors import CrossvalError, ParameterError, SingularConfiguration
from crossval.foundations.conventions import euler_rates_to_world_omega_matrix
from crossval.foundations.params import PAPER, PROTOTYPE, motor_rotations
from crossval.foundations.scenarios import PAPER_POSE, SCENARIOS, get_scenario

#: One xdist worker runs this module's tests (they share an expensive fixture).
pytestmark = pytest.mark.xdist_group("lagrangian_runs")

SEED = int(os.environ.get("CROSSVAL_SEED", "20161"))

#: Bounds from the project's one tolerance table (crossval/checks/tolerances.py), reasons there.
TOL = {t.quantity[len("lagrangian_"):]: t.bound for t in TOLERANCES.values()
       if t.quantity.startswith("lagrangian_")}


# -- independent numpy model --------------------------------------------------------------------
def _rz(a):
    c, s = np.cos(a), np.sin(a)
    z, o = 0 * a, 1 + 0 * a
    return np.array([[c, -s, z], [s, c, z], [z, z, o]])


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    z, o = 0 * a, 1 + 0 * a
    return np.array([[o, z, z], [z, c, -s], [z, s, c]])


def _W_R_B(q):
    return _rz(q[0]) @ _rx(q[1]) @ _rz(q[2])


_B_R = motor_rotations()


def _local(p, a):
    return np.array([p.r_p * np.cos(a), p.r_p * np.sin(a), p.r_m + 0 * a])


def _bob_world(q, p, i):
    """World position of bob i, paper Eq. 3-6."""
    return np.array([q[3], q[4], p.R + 0 * q[3]]) + _W_R_B(q) @ (_B_R[i] @ _local(p, q[5 + i]))


def _complex_step(f, q, h=1e-30):
    """Exact Jacobian of f (R^9 -> R^n) at q by complex step."""
    q = np.asarray(q, dtype=float)
    cols = []
    for k in range(9):
        dq = q.astype(complex)
        dq[k] += 1j * h
        cols.append(np.imag(f(dq)) / h)
    return np.stack(cols, axis=-1)


def _omega_jacobian_cs(q):
    """World angular-velocity Jacobian of the shell (3, 9) from dR/dq_k R^T (complex step)."""
    R = _W_R_B(q)
    dR = _complex_step(lambda z: _W_R_B(z).reshape(9), q).reshape(3, 3, 9)
    Jw = np.zeros((3, 9))
    for k in range(9):
        S = dR[:, :, k] @ R.T
        Jw[:, k] = [S[2, 1], S[0, 2], S[1, 0]]
    return Jw


def _jacobians_analytic(q, p):
    """(Jw (3,9), [J_i (3,9)], [Jw_i (3,9)]) in closed form, complex-friendly."""
    R = _W_R_B(q)
    axes = [np.array([0, 0, 1 + 0 * q[0]]), _rz(q[0]) @ np.array([1, 0, 0]),
            R @ np.array([0, 0, 1])]
    Jw = np.zeros((3, 9), dtype=np.result_type(q, float))
    for k in range(3):
        Jw[:, k] = axes[k]
    Js, Jws = [], []
    for i in range(4):
        r = R @ (_B_R[i] @ _local(p, q[5 + i]))
        n = R @ _B_R[i][:, 2]
        J = np.zeros((3, 9), dtype=Jw.dtype)
        for k in range(3):
            J[:, k] = np.cross(axes[k], r)
        J[0, 3] = 1.0
        J[1, 4] = 1.0
        J[:, 5 + i] = np.cross(n, r)
        Jwi = Jw.copy()
        Jwi[:, 5 + i] = n
        Js.append(J)
        Jws.append(Jwi)
    return Jw, Js, Jws


def _mass_ref(q, p, variant, analytic=False):
    """M from bob Jacobians: M_shell + sum m J_i^T J_i + rotational parts."""
    if analytic:
        Jw, Js, Jws = _jacobians_analytic(q, p)
    else:
        Jw = _omega_jacobian_cs(q)
        Js = [_complex_step(lambda z, i=i: _bob_world(z, p, i), q) for i in range(4)]
        Jws = []
        R = _W_R_B(q)
        for i in range(4):
            Jwi = Jw.copy()
            Jwi[:, 5 + i] = R @ _B_R[i][:, 2]
            Jws.append(Jwi)
    M = np.zeros((9, 9), dtype=Jw.dtype)
    M[3, 3] = M[4, 4] = p.M
    M += p.I_s * Jw.T @ Jw
    R = _W_R_B(q)
    for i in range(4):
        M += p.m * Js[i].T @ Js[i]
        if variant == "corrected":
            M += p.bob_inertia * Jws[i].T @ Jws[i]
        else:  # Eq. 22-23 literally: tensor in motor frame, rotated by B_R_i, body-frame omega
            X, Y, Z = _local(p, q[5 + i])
            iI = p.m * np.array([[Y * Y + Z * Z, -X * Y, -X * Z],
                                 [-X * Y, X * X + Z * Z, -Y * Z],
                                 [-X * Z, -Y * Z, X * X + Y * Y]])
            B_J = R.T @ Jws[i]
            M += B_J.T @ (_B_R[i] @ iI @ _B_R[i].T) @ B_J
    return M


def _coriolis_ref(q, qd, p, variant):
    """V = Mdot qd - dK/dq with exact complex-step derivatives of the analytic M."""
    dM = _complex_step(lambda z: _mass_ref(z, p, variant, analytic=True).reshape(81), q)
    dM = dM.reshape(9, 9, 9)  # [k, j, l] = dM_kj/dq_l
    Mdot = dM @ qd
    return Mdot @ qd - 0.5 * np.einsum("j,jkl,k->l", qd, dM, qd), Mdot


def _potential_ref(q, p):
    return sum(p.m * p.g * (_bob_world(q, p, i)[2] - p.R) for i in range(4))


# -- sampling -----------------------------------------------------------------------------------
def _configs(n, seed_offset=0, qd=True):
    rng = np.random.default_rng(SEED + seed_offset)
    out = []
    for _ in range(n):
        q = rng.uniform(-math.pi, math.pi, 9)
        q[1] = rng.uniform(0.1, math.pi - 0.1)  # away from gimbal lock
        q[3:5] = rng.uniform(-5, 5, 2)
        out.append((q, rng.normal(size=9) * 2.0) if qd else q)
    return out


PRESETS = [pytest.param(PAPER, id="paper"), pytest.param(PROTOTYPE, id="prototype")]
VARIANTS = [pytest.param(v, id=v) for v in L.VARIANTS]


# -- M, V, G, A ---------------------------------------------------------------------------------
@pytest.mark.parametrize("params", PRESETS)
@pytest.mark.parametrize("variant", VARIANTS)
def test_mass_matrix_symmetric_positive_definite(params, variant):
    for q in _configs(200, qd=False):
        M = L.mass_matrix(q, params, variant)
        assert M.shape == (9, 9)
        assert np.array_equal(M, M.T), "M not exactly symmetric (same expression both sides)"
        lam = np.linalg.eigvalsh(M)
        assert lam[0] > 0, f"M not positive definite at q={q.tolist()}: min eig {lam[0]:.3e}"


def test_analytic_jacobians_match_complex_step():
    """The test's own closed-form Jacobians (used for exact dM/dq) against complex step."""
    for q in _configs(20, 1, qd=False):
        Jw, Js, _ = _jacobians_analytic(q, PAPER)
        assert np.allclose(Jw, _omega_jacobian_cs(q), rtol=0, atol=1e-14)
        for i in range(4):
            Jcs = _complex_step(lambda z, i=i: _bob_world(z, PAPER, i), q)
            assert np.allclose(Js[i], Jcs, rtol=0, atol=1e-14), f"bob {i + 1} Jacobian"


@pytest.mark.parametrize("params", PRESETS)
@pytest.mark.parametrize("variant", VARIANTS)
def test_mass_matrix_against_bob_jacobians(params, variant):
    worst = 0.0
    for q in _configs(50, 2, qd=False):
        M = L.mass_matrix(q, params, variant)
        M_ref = _mass_ref(q, params, variant)
        worst = max(worst, np.max(np.abs(M - M_ref)) / np.max(np.abs(M_ref)))
    assert worst <= TOL["M_independent"], f"M mismatch ({variant}, {params.name}): {worst:.2e}"


@pytest.mark.parametrize("params", PRESETS)
@pytest.mark.parametrize("variant", VARIANTS)
def test_coriolis_against_christoffel_of_independent_M(params, variant):
    """V against Mdot qd - dK/dq from exact (complex-step) derivatives of the reference M."""
    worst = 0.0
    for q, qd in _configs(15, 3):
        V = L.coriolis(q, qd, params, variant)
        V_ref, _ = _coriolis_ref(q, qd, params, variant)
        worst = max(worst, np.max(np.abs(V - V_ref)) / (np.max(np.abs(V_ref)) + 1.0))
    assert worst <= TOL["V_independent"], f"V mismatch ({variant}, {params.name}): {worst:.2e}"


@pytest.mark.parametrize("variant", VARIANTS)
def test_power_identity(variant):
    """qd^T (Mdot - 2C) qd = 0, i.e. qd . V = qd^T Mdot qd / 2 (Mdot exact by complex step)."""
    for q, qd in _configs(30, 4):
        V = L.coriolis(q, qd, PAPER, variant)
        _, Mdot = _coriolis_ref(q, qd, PAPER, variant)
        lhs, rhs = qd @ V, 0.5 * qd @ Mdot @ qd
        scale = np.linalg.norm(qd) * np.linalg.norm(V) + qd @ qd * np.abs(Mdot).max()
        assert abs(lhs - rhs) <= TOL["power_identity"] * scale, (lhs, rhs)


@pytest.mark.parametrize("variant", VARIANTS)
def test_kinetic_energy_is_quadratic_form_of_M(variant):
    """K as printed (paper_literal: Eq. 22-23 tensor form) equals qd^T M qd / 2."""
    for q, qd in _configs(50, 5):
        K = L.kinetic_energy(q, qd, PAPER, variant)
        K_M = 0.5 * qd @ L.mass_matrix(q, PAPER, variant) @ qd
        assert abs(K - K_M) <= TOL["kinetic_identity"] * K


def test_gravity_and_potential_against_bob_heights():
    for q in _configs(30, 6, qd=False):
        G_ref = _complex_step(lambda z: np.array([_potential_ref(z, PAPER)]), q)[0]
        G = L.gravity(q, PAPER)
        assert np.max(np.abs(G - G_ref)) <= TOL["G_independent"] * np.max(np.abs(G_ref))
        assert math.isclose(L.potential_energy(q, PAPER), float(_potential_ref(q, PAPER)),
                            rel_tol=1e-13, abs_tol=1e-13)


def test_constraint_matrix_and_drift():
    """A qd = (xd - R W_w_y, yd + R W_w_x) with W_w from conventions (Eq. 11); Adot qd exact."""
    for q, qd in _configs(30, 7):
        W_w = euler_rates_to_world_omega_matrix(q[0], q[1]) @ qd[:3]
        f = np.array([qd[3] - PAPER.R * W_w[1], qd[4] + PAPER.R * W_w[0]])
        A = L.constraint_matrix(q, PAPER)
        assert np.allclose(A @ qd, f, rtol=0, atol=1e-13)
        assert np.array_equal(A[:, 3:5], np.eye(2)) and not A[:, 5:].any()
        # Adot qd = d/ds [A(q + s qd) qd] at s = 0; A is built from phi, theta only: complex step
        h = 1e-30
        z = q.astype(complex) + 1j * h * qd
        E = np.array([[0, np.cos(z[0]), np.sin(z[0]) * np.sin(z[1])],
                      [0, np.sin(z[0]), -np.cos(z[0]) * np.sin(z[1])]])
        Aqd = np.array([qd[3] - PAPER.R * (E[1] @ qd[:3]), qd[4] + PAPER.R * (E[0] @ qd[:3])])
        assert np.allclose(L.constraint_drift(q, qd, PAPER), np.imag(Aqd) / h, rtol=0,
                           atol=1e-13)


# -- accelerations ------------------------------------------------------------------------------
@pytest.mark.parametrize("variant", VARIANTS)
def test_kkt_and_elimination_agree(variant):
    rng = np.random.default_rng(SEED + 8)
    worst = 0.0
    for q, qd in _configs(100, 8):
        tau = rng.normal(size=4)
        a = L.accelerations(q, qd, tau, PAPER, variant, method="kkt")
        b = L.accelerations(q, qd, tau, PAPER, variant, method="elimination")
        worst = max(worst, np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(a))))
    assert worst <= TOL["kkt_vs_elimination"], f"kkt vs elimination: {worst:.2e}"


def test_accelerations_satisfy_the_equations_of_motion():
    params = PAPER.replace(b_roll=0.3, b_motor=0.2)
    rng = np.random.default_rng(SEED + 9)
    for q, qd in _configs(30, 9):
        tau = rng.normal(size=4)
        qdd, lam = L.accelerations(q, qd, tau, params, return_multipliers=True)
        M, V, G = L.mass_matrix(q, params), L.coriolis(q, qd, params), L.gravity(q, params)
        A = L.constraint_matrix(q, params)
        F = L.generalized_forces(qd, tau, params)
        assert np.allclose(F[3:5], -0.3 * qd[3:5]) and np.allclose(F[5:], tau - 0.2 * qd[5:])
        r = M @ qdd + V + G - A.T @ lam - F
        scale = np.abs(M @ qdd).max() + np.abs(V).max() + np.abs(G).max() + 1.0
        assert np.max(np.abs(r)) <= TOL["eom_residual"] * scale
        c = A @ qdd + L.constraint_drift(q, qd, params)
        assert np.max(np.abs(c)) <= TOL["eom_residual"] * (np.abs(qdd).max() + 1.0)


def test_contact_normal_force_against_bob_accelerations():
    """N = total weight + sum_i m z_i_dd, z_i_dd from the analytic Jacobian and complex step."""
    rng = np.random.default_rng(SEED + 10)
    for q, qd in _configs(30, 10):
        qdd = rng.normal(size=9)
        zdd = 0.0
        for i in range(4):
            Jz = _jacobians_analytic(q, PAPER)[1][i][2]
            h = 1e-30
            dJz = np.imag(_jacobians_analytic(q + 1j * h * qd, PAPER)[1][i][2]) / h
            zdd += PAPER.m * (Jz @ qdd + dJz @ qd)
        N_ref = PAPER.total_mass * PAPER.g + zdd
        N = L.contact_normal_force(q, qd, qdd, PAPER)
        assert abs(N - N_ref) <= TOL["normal_force"] * PAPER.total_mass * PAPER.g
    assert L.contact_normal_force(PAPER_POSE, np.zeros(9), np.zeros(9)) == pytest.approx(
        PAPER.total_mass * PAPER.g, rel=1e-15)


def test_multipliers_are_the_horizontal_ground_force():
    """lambda = M_total a_com,xy (Newton), with the bobs' accelerations from the analytic
    Jacobians; simulate() reports it as tangential_force."""
    rng = np.random.default_rng(SEED + 11)
    for q, qd in _configs(30, 11):
        tau = rng.normal(size=4)
        qdd, lam = L.accelerations(q, qd, tau, PAPER, return_multipliers=True)
        F = PAPER.M * qdd[3:5]
        h = 1e-30
        for i in range(4):
            J = _jacobians_analytic(q, PAPER)[1][i][:2]
            dJ = np.imag(_jacobians_analytic(q + 1j * h * qd, PAPER)[1][i][:2]) / h
            F = F + PAPER.m * (J @ qdd + dJ @ qd)
        assert np.max(np.abs(lam - F)) <= TOL["normal_force"] * PAPER.total_mass * PAPER.g * (
            1.0 + np.abs(qdd).max())
    tr = L.simulate("paper_single", t_end=0.1, n_samples=3)
    sc = get_scenario("paper_single")
    _, lam = L.accelerations(tr.q[-1], tr.qd[-1], sc.tau, return_multipliers=True)
    assert np.allclose(tr.tangential_force[-1], lam, rtol=1e-12, atol=1e-12)


def test_paper_literal_differs_from_corrected():
    """Eq. 22-23 double counts the bobs' motion: M differs by O(1), not by round-off."""
    q = np.array([0.3, 1.2, -0.4, 0.0, 0.0, 0.5, -1.0, 2.0, 0.1])
    Mc = L.mass_matrix(q, PAPER, "corrected")
    Ml = L.mass_matrix(q, PAPER, "paper_literal")
    rel = np.linalg.norm(Ml - Mc) / np.linalg.norm(Mc)
    assert rel > 0.1, rel
    # the extra term is sum_i m J_rel^T J_rel: positive semi-definite
    assert np.linalg.eigvalsh(Ml - Mc + PAPER.bob_inertia * 4 * np.eye(9))[0] > -1e-12


# -- trajectories -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def runs():
    """Every scenario once (paper robot, corrected, DOP853 rtol 1e-10)."""
    return {name: L.simulate(name) for name in SCENARIOS}


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_energy_and_constraint_along_scenarios(runs, name):
    tr = runs[name]
    sc = get_scenario(name)
    assert tr.t[-1] == pytest.approx(sc.t_end)
    if not sc.tau.any():
        err = np.max(np.abs(tr.energy - tr.energy[0])) / abs(tr.energy[0])
        assert np.all(tr.work == 0.0)
        assert err <= TOL["energy_free"], f"energy drift ({name}): {err:.2e}"
    else:
        err = np.max(np.abs(tr.energy - tr.energy[0] - tr.work)) / np.max(np.abs(tr.energy))
        assert err <= TOL["energy_torque"], f"energy - work drift ({name}): {err:.2e}"
    res = tr.constraint_residual.max()
    assert res <= TOL["constraint_residual"], f"constraint residual ({name}): {res:.2e}"


def test_trajectory_record(runs):
    tr = runs["paper_single"]
    assert tr.source == "lagrangian" and tr.scenario == "paper_single"
    assert tr.q.shape == (501, 9) and np.all(tr.height == PAPER.R)
    for key in ("rtol", "atol", "method", "variant", "integrator"):
        assert key in tr.settings
    assert tr.settings["rtol"] == L.DEFAULT_RTOL == 1e-12 and tr.settings["variant"] == "corrected"
    assert "numpy" in tr.meta and "scipy" in tr.meta
    assert tr.meta["initial_velocity_projected"] is False


def test_variant_paper_literal_also_conserves_energy():
    """The literal variant is a (wrong but) consistent Lagrangian: its own energy is conserved."""
    tr = L.simulate("free_slow", t_end=2.0, variant="paper_literal", n_samples=101)
    err = np.max(np.abs(tr.energy - tr.energy[0])) / tr.energy[0]
    assert err <= TOL["energy_free"]
    ref = L.simulate("free_slow", t_end=2.0, n_samples=101)
    assert np.max(np.abs(tr.q[:, 3:5] - ref.q[:, 3:5])) > 1e-2  # and it moves differently


def test_prototype_preset_conserves_energy():
    omega = 2.0  # rad/s roll rate about world y: x_dot = omega R (consistent with the constraint)
    qd0 = np.array([0.0, 0.0, -omega, omega * PROTOTYPE.R, 0.0, 0.0, 0.0, 0.0, 0.0])
    tr = L.simulate((PAPER_POSE, qd0), 3.0, params=PROTOTYPE, n_samples=301)
    assert tr.meta["initial_velocity_projected"] is False
    err = np.max(np.abs(tr.energy - tr.energy[0])) / np.max(np.abs(tr.energy))
    assert err <= TOL["energy_free"]
    assert tr.constraint_residual.max() <= TOL["constraint_residual"]
    tr2 = L.simulate("single_reduced", params=PROTOTYPE, t_end=2.0, n_samples=201)
    err = np.max(np.abs(tr2.energy - tr2.energy[0] - tr2.work)) / np.max(np.abs(tr2.energy))
    assert err <= TOL["energy_torque"]


def test_rk4_converges_at_fourth_order():
    T = 0.5
    ref = L.simulate("paper_free", t_end=T, rtol=1e-13, atol=1e-14, n_samples=2)
    dts, errs = [], []
    for n in (25, 50, 100, 200):
        tr = L.simulate("paper_free", t_end=T, integrator="rk4", dt=T / n)
        assert tr.t.size == n + 1 and tr.settings["integrator"] == "rk4"
        errs.append(np.max(np.abs(np.r_[tr.q[-1] - ref.q[-1], tr.qd[-1] - ref.qd[-1]])))
        dts.append(T / n)
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(slope - 4.0) <= TOL["rk4_order_deviation"], f"RK4 order {slope:.2f}, errors {errs}"


def test_elimination_trajectory_matches_kkt(runs):
    tr = L.simulate("paper_double", t_end=1.0, method="elimination", n_samples=11)
    ref = L.simulate("paper_double", t_end=1.0, n_samples=11)
    assert tr.settings["method"] == "elimination"
    assert np.max(np.abs(tr.q - ref.q)) <= TOL["kkt_vs_elim_trajectory"]


def test_callable_torque_equals_constant_torque():
    a = L.simulate("paper_single", t_end=0.5, n_samples=6)
    b = L.simulate("paper_single", t_end=0.5, n_samples=6, tau=lambda t, q, qd: [-1.0, 0, 0, 0])
    assert np.array_equal(a.q, b.q) and b.settings["tau"] == "callable"


def test_inconsistent_initial_velocity_is_projected():
    qd0 = np.array([0.0, 0.0, -1.0, 0.5, 0.2, 0.0, 0.0, 0.0, 0.0])  # violates A qd = 0
    with pytest.raises(ParameterError, match="qd0"):
        L.simulate((PAPER_POSE, qd0), 0.1, project_velocity=False)
    tr = L.simulate((PAPER_POSE, qd0), 0.1, n_samples=3)
    assert tr.meta["initial_velocity_projected"] is True
    assert tr.meta["initial_constraint_residual"] > 0.1
    assert tr.constraint_residual[0] <= 1e-14


# -- the paper's qualitative claims (Sect. 4), as measured for the inferred pose ----------------
def test_free_response_rolls_toward_plus_x_with_wobble(runs):
    """Fig. 4: rolls toward +x with wobble; pendulum angles grow. True for the inferred pose.

    "The pendulums do not spin" is not asserted: with Eq. 35's a_dot = 0 they start
    co-rotating with the shell (world spin rate of pendulum 1 = 2 pi at t = 0)."""
    tr = runs["paper_free"]
    x, y = tr.q[:, 3], tr.q[:, 4]
    assert x[-1] > 10.0 and np.all(np.diff(x) > 0)  # measured x(3) = 14.6
    assert np.max(np.abs(y)) < 0.1 * x[-1]  # measured max |y| = 0.92
    assert np.ptp(tr.q[:, 1]) > 1.0  # wobble: theta spans 0.71 .. 3.12
    assert np.max(np.abs(tr.q[-1, 5:])) > 2 * math.pi  # angles grow (to 4 .. 20 rad)


def test_single_torque_starts_toward_minus_x_and_plus_y(runs):
    """Fig. 5: 'rolls towards negative x ... and towards positive y'. True at the start
    (xdd(0) < 0, ydd(0) > 0, x < 0 until t = 0.228 s); afterwards the swinging pendulums take
    over (x(5) = +2.5), so over 5 s the claim about x does not hold for the inferred pose."""
    sc = get_scenario("paper_single")
    qdd0 = L.accelerations(sc.q0, sc.qd0, sc.tau)
    assert qdd0[3] < 0 < qdd0[4]
    tr = runs["paper_single"]
    early = (tr.t > 0) & (tr.t <= 0.2)
    assert np.all(tr.q[early, 3] < 0) and np.all(tr.q[early, 4] > 0)
    assert tr.q[np.searchsorted(tr.t, 1.0), 4] > 0.3


def test_double_torque_goes_toward_plus_y_but_not_straight(runs):
    """Fig. 6: toward +y: true (y(5) = 8.7). Straight (x = 0 by symmetry): false, since equal
    torques on a3, a4 are not mirror symmetric (mirror maps tau3 -> -tau4)."""
    tr = runs["paper_double"]
    assert tr.q[-1, 4] > 5.0
    assert np.max(np.abs(tr.q[:, 3])) > 1e-2  # measured 0.34


def test_mirror_symmetric_torques_roll_straight():
    """The symmetry the paper invokes, where it holds: body y horizontal (psi = pi/2), pendulums
    at 0 and tau3 = -tau4: the motion stays in the mirror plane x = 0 (until gimbal lock)."""
    q0 = np.array([0.0, math.pi / 2, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    tr = L.simulate((q0, np.zeros(9)), 1.2, tau=(0.0, 0.0, -1.0, 1.0), n_samples=61)
    y = tr.q[:, 4]
    assert y[-1] > 0.5 and np.all(np.diff(y) > 0)
    assert np.max(np.abs(tr.q[:, 3])) <= TOL["symmetry_x"] * np.max(np.abs(y))


# -- singular and invalid input -----------------------------------------------------------------
def test_gimbal_lock_initial_state_raises():
    q0 = PAPER_POSE.copy()
    q0[1] = 1e-9
    with pytest.raises(SingularConfiguration, match="theta"):
        L.simulate((q0, np.zeros(9)), 1.0)
    with pytest.raises(SingularConfiguration, match="theta"):
        L.mass_matrix(q0)
    with pytest.raises(SingularConfiguration, match="theta"):
        L.accelerations(q0, np.zeros(9))
    q0[1] = math.pi
    with pytest.raises(SingularConfiguration):
        L.mass_matrix(q0)


@pytest.mark.parametrize("integrator", ["DOP853", "rk4"])
def test_gimbal_lock_reached_during_integration_raises(integrator):
    """Rolling straight along y at phi = 0 turns theta to 0 after a quarter turn (t = 1.467)."""
    q0 = np.array([0.0, math.pi / 2, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(SingularConfiguration, match=r"t = 1\.46\d*, theta = ") as err:
        L.simulate((q0, np.zeros(9)), 2.0, tau=(0.0, 0.0, -1.0, 1.0), integrator=integrator,
                   dt=1e-3)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(initial=(np.zeros(8), np.zeros(9)), t_end=1.0), "q0"),
        (dict(initial=(PAPER_POSE, np.zeros(10)), t_end=1.0), "qd0"),
        (dict(initial=(np.r_[PAPER_POSE[:8], np.nan], np.zeros(9)), t_end=1.0), "q0"),
        (dict(initial="paper_free", t_end=-1.0), "t_end"),
        (dict(initial="paper_free", t_end=float("nan")), "t_end"),
        (dict(initial=(PAPER_POSE, np.zeros(9))), "t_end"),
        (dict(initial="paper_free", variant="nope"), "variant"),
        (dict(initial="no_such_scenario"), "scenario"),
        (dict(initial=42), "initial"),
        (dict(initial="paper_free", method="lu"), "method"),
        (dict(initial="paper_free", integrator="euler"), "integrator"),
        (dict(initial="paper_free", integrator="rk4"), "dt"),
        (dict(initial="paper_free", tau=(1.0, 2.0)), "tau"),
        (dict(initial="paper_free", tau=lambda t, q, qd: [0.0]), "tau"),
        (dict(initial="paper_free", rtol=0.0), "rtol"),
        (dict(initial="paper_free", n_samples=1), "n_samples"),
        (dict(initial="paper_free", t_eval=[0.0, 5.0]), "t_eval"),
        (dict(initial="paper_free", params="paper"), "params"),
    ],
)
def test_invalid_simulate_input_raises_parameter_error(kwargs, match):
    with pytest.raises(ParameterError, match=match) as err:
        L.simulate(**kwargs)
    assert isinstance(err.value, CrossvalError) and "\n" not in str(err.value)


def test_invalid_term_input_raises_parameter_error():
    with pytest.raises(ParameterError, match="q:"):
        L.mass_matrix(np.zeros(3))
    with pytest.raises(ParameterError, match="variant"):
        L.mass_matrix(PAPER_POSE, variant="exact")
    with pytest.raises(ParameterError, match="qd"):
        L.coriolis(PAPER_POSE, [1.0, float("nan")] + [0.0] * 7)
    with pytest.raises(ParameterError, match="method"):
        L.accelerations(PAPER_POSE, np.zeros(9), method="qr")
    with pytest.raises(ParameterError, match="qdd"):
        L.contact_normal_force(PAPER_POSE, np.zeros(9), np.zeros(2))
