"""Fast unit tests of the symbolic derivation and of the code generator (crossval.lagrangian.symbolic).

The derivation's steps are evaluated at one point and compared with an independent numpy model
written in this file from the paper's geometry: the bob positions of Eq. 3-6 (with the mounting
rotations of ``params.motor_rotations``), exact rotation-matrix derivatives for the angular
velocities, the kinetic energy assembled from those velocities, its Hessian by polarization for
M, and central differences for V, G, Adot qd and the contact terms. The small building blocks
(rotations, the literal Eq. 18 formulas) are checked on hand-worked sympy inputs. The code
generator is run on a small stand-in derivation (tiny sympy expressions in every slot), its
output executed and compared with sympy's own evaluation of the same expressions, and its fixed
text (header, docstrings, argument unpacking) with the committed generated module.
"""

from __future__ import annotations

import ast
import math
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

sp = pytest.importorskip("sympy")

from crossval.foundations.params import motor_rotations  # noqa: E402
from crossval.lagrangian.symbolic import __main__ as symbolic_main  # noqa: E402
from crossval.lagrangian.symbolic import codegen, derivation, derivatives_codegen  # noqa: E402
from tests.rotations import rx, rz  # noqa: E402

#: Distinct parameter values, so that a swapped parameter shows.
PV = {"R": 0.31, "M": 2.3, "I_s": 0.071, "m": 0.43, "I_b": 0.017, "r_m": 0.052, "r_p": 0.113,
      "g": 9.37}
Q0 = np.array([0.4, 1.1, -0.7, 0.25, -0.15, 0.3, -1.2, 2.1, 0.8])
QD0 = np.array([0.9, -0.6, 1.3, 0.35, -0.45, 1.7, -0.8, 0.5, -1.4])
_B_R = motor_rotations()


# -- independent numpy model ----------------------------------------------------------------------
def _drz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[-s, -c, 0.0], [c, -s, 0.0], [0.0, 0.0, 0.0]])


def _drx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[0.0, 0.0, 0.0], [0.0, -s, -c], [0.0, c, -s]])


def _rot(q):
    return rz(q[0]) @ rx(q[1]) @ rz(q[2])


def _rot_dot(q, qd):
    return (qd[0] * _drz(q[0]) @ rx(q[1]) @ rz(q[2]) + qd[1] * rz(q[0]) @ _drx(q[1]) @ rz(q[2])
            + qd[2] * rz(q[0]) @ rx(q[1]) @ _drz(q[2]))


def _vee(S):
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def _local(q, i):
    a = q[5 + i]
    return np.array([PV["r_p"] * math.cos(a), PV["r_p"] * math.sin(a), PV["r_m"]])


def _local_d(q, i):
    a = q[5 + i]
    return np.array([-PV["r_p"] * math.sin(a), PV["r_p"] * math.cos(a), 0.0])


def _bob_world(q, i):
    return np.array([q[3], q[4], PV["R"]]) + _rot(q) @ _B_R[i] @ _local(q, i)


def _kin(q, qd):
    """Body-frame shell rate, bob velocities, pendulum rates (all in B) and bob positions in B."""
    R, Rd = _rot(q), _rot_dot(q, qd)
    W_w = _vee(Rd @ R.T)
    B_p = [_B_R[i] @ _local(q, i) for i in range(4)]
    v_c = np.array([qd[3], qd[4], 0.0])
    v_bob = [R.T @ (v_c + Rd @ B_p[i] + R @ _B_R[i] @ _local_d(q, i) * qd[5 + i])
             for i in range(4)]
    w_pend = []
    for i in range(4):
        Rp = R @ _B_R[i] @ rz(q[5 + i])
        Rpd = Rd @ _B_R[i] @ rz(q[5 + i]) + R @ _B_R[i] @ _drz(q[5 + i]) * qd[5 + i]
        w_pend.append(R.T @ _vee(Rpd @ Rp.T))
    return W_w, R.T @ W_w, v_bob, w_pend, B_p


def _K(q, qd, variant):
    """Eq. 19-24 from the velocities: shell, bobs, and the variant's bob term."""
    _, B_w, v_bob, w_pend, B_p = _kin(q, qd)
    m = PV["m"]
    K = 0.5 * PV["M"] * (qd[3] ** 2 + qd[4] ** 2) + 0.5 * PV["I_s"] * B_w @ B_w
    for i in range(4):
        K += 0.5 * m * v_bob[i] @ v_bob[i]
        if variant == "corrected":
            K += 0.5 * PV["I_b"] * w_pend[i] @ w_pend[i]
        else:  # Eq. 22-23: the printed tensor in motor frame i, turned into B by B_R_i
            X, Y, Z = _local(q, i)
            iI = m * np.array([[Y * Y + Z * Z, -X * Y, -X * Z], [-X * Y, X * X + Z * Z, -Y * Z],
                               [-X * Z, -Y * Z, X * X + Y * Y]])
            K += 0.5 * w_pend[i] @ (_B_R[i] @ iI @ _B_R[i].T) @ w_pend[i]
    return K


def _mass(q, variant):
    """M by polarization of the quadratic form K(q, .)."""
    E = np.eye(9)
    Kd = [_K(q, E[k], variant) for k in range(9)]
    M = np.empty((9, 9))
    for k in range(9):
        for j in range(9):
            M[k, j] = 2 * Kd[k] if k == j else _K(q, E[k] + E[j], variant) - Kd[k] - Kd[j]
    return M


def _coriolis(q, qd, variant, h=1e-5):
    """Eq. 18, V_k = sum_l (dM/dq_l qd)_k qd_l - 1/2 qd^T dM/dq_k qd, by central differences."""
    E = np.eye(9)
    dM = [(_mass(q + h * E[l], variant) - _mass(q - h * E[l], variant)) / (2 * h)
          for l in range(9)]
    Mdot = sum(dM[l] * qd[l] for l in range(9))
    return Mdot @ qd - 0.5 * np.array([qd @ dM[k] @ qd for k in range(9)])


def _U(q):
    return sum(PV["m"] * PV["g"] * (_bob_world(q, i)[2] - PV["R"]) for i in range(4))


def _grad(f, q, h=1e-6):
    E = np.eye(9)
    return np.array([(f(q + h * E[k]) - f(q - h * E[k])) / (2 * h) for k in range(9)])


def _constraint_rows(q):
    """A (2, 9): f = (xd - R W_w_y, yd + R W_w_x) is linear in qd; column k is f(e_k)."""
    E = np.eye(9)
    A = np.empty((2, 9))
    for k in range(9):
        W_w = _vee(_rot_dot(q, E[k]) @ _rot(q).T)
        A[:, k] = [E[k][3] - PV["R"] * W_w[1], E[k][4] + PV["R"] * W_w[0]]
    return A


# -- evaluating the derivation ---------------------------------------------------------------------
def _rep(sym, q=Q0, qd=QD0):
    rep = {v: sp.Float(float(x), 30) for v, x in zip(sym.q, q)}
    rep.update({v: sp.Float(float(x), 30) for v, x in zip(sym.qd, qd)})
    rep.update({sym.params[n]: sp.Float(PV[n], 30) for n in derivation.PARAM_NAMES})
    return rep


def _num(expr, rep) -> np.ndarray:
    if isinstance(expr, sp.MatrixBase):
        return np.array(expr.xreplace(rep).evalf(20), dtype=float).reshape(expr.shape)
    return np.array(float(sp.sympify(expr).xreplace(rep).evalf(20)))


def _close(got, want, rel):
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape, (got.shape, want.shape)
    scale = max(1.0, float(np.max(np.abs(want))))
    assert np.max(np.abs(got - want)) <= rel * scale, (got, want)


# Function-scoped: mutmut attributes a call made in a fixture to the test that set it up, so a
# shared fixture would hide the steps from every later test that reads them.
@pytest.fixture
def steps():
    sym = derivation.coordinates()
    tf = derivation.transforms(sym)
    vel = derivation.velocities(sym, tf)
    return SimpleNamespace(sym=sym, tf=tf, vel=vel, rep=_rep(sym))


@pytest.fixture(params=derivation.VARIANTS)
def energy_steps(request, steps):
    en = derivation.energies(steps.sym, steps.tf, steps.vel, request.param)
    return SimpleNamespace(variant=request.param, en=en, **vars(steps))


# -- the building blocks ----------------------------------------------------------------------------
def test_coordinates_are_the_paper_symbols_with_their_assumptions():
    sym = derivation.coordinates()
    assert [v.name for v in sym.q] == ["phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4"]
    assert [v.name for v in sym.qd] == ["d" + v.name for v in sym.q]
    assert [v.name for v in sym.qdd] == ["dd" + v.name for v in sym.q]
    assert all(v.is_real for v in sym.q + sym.qd + sym.qdd)
    assert list(sym.params) == list(derivation.PARAM_NAMES)
    assert all(s.name == n and s.is_positive for n, s in sym.params.items())
    assert list(sym.forces) == ["tau1", "tau2", "tau3", "tau4", "b_roll", "b_motor"]
    assert all(s.name == n and s.is_real and s.is_positive is None for n, s in sym.forces.items())
    assert sym.alpha == sym.q[5:] and sym.alpha_d == sym.qd[5:]
    assert isinstance(sym.q, tuple) and isinstance(sym.qd, tuple) and isinstance(sym.qdd, tuple)


@pytest.mark.parametrize("angle", [0.3, -2.2])
def test_elementary_rotations_are_right_handed_and_orthogonal(angle):
    c, s = math.cos(angle), math.sin(angle)
    for rot, axis, want in [(derivation._rot_x, 0, rx(angle)),
                            (derivation._rot_z, 2, rz(angle)),
                            (derivation._rot_y, 1, np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]))]:
        R = np.array(rot(c, s), dtype=float)
        assert np.allclose(R, want, rtol=0, atol=1e-15)
        assert np.allclose(R.T @ R, np.eye(3), rtol=0, atol=1e-15)
        e = np.eye(3)
        # a quarter turn takes the next axis to the one after it (x -> y -> z -> x)
        quarter = np.array(rot(0, 1), dtype=float)
        assert np.array_equal(quarter @ e[(axis + 1) % 3], e[(axis + 2) % 3])
    t = sp.Symbol("t", real=True)
    Rx = derivation._rot_x(sp.cos(t), sp.sin(t))
    assert sp.simplify(Rx.T * Rx - sp.eye(3)) == sp.zeros(3, 3) and sp.simplify(Rx.det()) == 1


def test_transforms_are_the_paper_kinematics(steps):
    tf, rep = steps.tf, steps.rep
    _close(_num(tf.W_R_B, rep), _rot(Q0), 1e-14)
    assert len(tf.B_R) == len(tf.i_p) == len(tf.B_p) == len(tf.W_p) == len(tf.B_axis) == 4
    for i in range(4):
        _close(np.array(tf.B_R[i].evalf(20), dtype=float), _B_R[i], 1e-15)
        _close(_num(tf.i_p[i], rep).ravel(), _local(Q0, i), 1e-15)
        _close(_num(tf.B_p[i], rep).ravel(), _B_R[i] @ _local(Q0, i), 1e-15)
        _close(_num(tf.W_p[i], rep).ravel(), _bob_world(Q0, i), 1e-14)
        _close(np.array(tf.B_axis[i].evalf(20), dtype=float).ravel(), _B_R[i][:, 2], 1e-15)


def test_velocities_are_the_derivatives_of_the_positions(steps):
    vel, rep = steps.vel, steps.rep
    W_w, B_w, v_bob, w_pend, _ = _kin(Q0, QD0)
    _close(_num(vel.W_w, rep).ravel(), W_w, 1e-14)
    _close(_num(vel.B_w, rep).ravel(), B_w, 1e-14)
    _close(_num(vel.W_v_centre, rep).ravel(), [QD0[3], QD0[4], 0.0], 0)
    _close(_num(vel.B_v_centre, rep).ravel(), _rot(Q0).T @ [QD0[3], QD0[4], 0.0], 1e-14)
    # the bob's world velocity by central differences of its position, Eq. 6
    h = 1e-6
    for i in range(4):
        fd = (_bob_world(Q0 + h * QD0, i) - _bob_world(Q0 - h * QD0, i)) / (2 * h)
        _close(_rot(Q0) @ _num(vel.B_v_bob[i], rep).ravel(), fd, 1e-8)
        _close(_num(vel.B_v_bob[i], rep).ravel(), v_bob[i], 1e-14)
        _close(_num(vel.B_w_pend[i], rep).ravel(), w_pend[i], 1e-14)
        _close(_num(vel.B_v_rel[i], rep).ravel(),
               v_bob[i] - _rot(Q0).T @ [QD0[3], QD0[4], 0.0], 1e-14)


def test_energies_are_eq_19_to_27(energy_steps):
    s = energy_steps
    en, rep = s.en, s.rep
    assert en.variant == s.variant
    _close(_num(en.K, rep), _K(Q0, QD0, s.variant), 1e-13)
    _close(_num(en.U, rep), _U(Q0), 1e-13)
    K_st = 0.5 * PV["M"] * (QD0[3] ** 2 + QD0[4] ** 2)
    _close(_num(en.K_shell_translation, rep), K_st, 1e-15)
    # the terms add up to K - K_st, each 1/2 c |u|^2 with u the named velocity
    total = K_st + sum(0.5 * _num(t.coeff, rep) * float(np.sum(_num(t.u, rep) ** 2))
                       for t in en.terms)
    _close(total, _K(Q0, QD0, s.variant), 1e-13)
    _, B_w, v_bob, w_pend, _ = _kin(Q0, QD0)
    v_c = _rot(Q0).T @ [QD0[3], QD0[4], 0.0]
    P = s.sym.params
    if s.variant == "corrected":
        want = [("shell_rotation", P["I_s"], B_w, "Eq. 21")]
        for i in range(4):
            want += [(f"bob{i + 1}_translation", P["m"], v_bob[i], "Eq. 20"),
                     (f"bob{i + 1}_spin", P["I_b"], w_pend[i], "bob inertia")]
    else:
        want = [("shell_rotation", P["I_s"], B_w, "Eq. 21")]
        for i in range(4):
            want += [(f"bob{i + 1}_translation", P["m"], v_bob[i], "Eq. 20"),
                     (f"bob{i + 1}_rotation_eq22", P["m"], v_bob[i] - v_c, "Eq. 22-23")]
    assert [(t.name, t.coeff, t.equation) for t in en.terms] == [w[:2] + w[3:] for w in want]
    for t, w in zip(en.terms, want):
        _close(_num(t.u, rep).ravel(), w[2], 1e-14)


def test_energies_refuse_an_unknown_variant(steps):
    with pytest.raises(ValueError, match=r"variant: 'other' is not one of \('corrected', "
                                         r"'paper_literal'\)"):
        derivation.energies(steps.sym, steps.tf, steps.vel, "other")


def test_constraints_are_eq_28_to_30(steps):
    sym, rep = steps.sym, steps.rep
    con = derivation.constraints(sym, steps.vel)
    W_w = _kin(Q0, QD0)[0]
    _close(_num(con.f, rep).ravel(),
           [QD0[3] - PV["R"] * W_w[1], QD0[4] + PV["R"] * W_w[0]], 1e-14)
    A = _constraint_rows(Q0)
    _close(_num(con.A, rep), A, 1e-14)
    h = 1e-6
    Adot_qd = (_constraint_rows(Q0 + h * QD0) - _constraint_rows(Q0 - h * QD0)) / (2 * h) @ QD0
    _close(_num(con.Adot_qd, rep).ravel(), Adot_qd, 1e-8)
    Fs = sym.forces
    want = [0, 0, 0, -Fs["b_roll"] * sym.qd[3], -Fs["b_roll"] * sym.qd[4]] + [
        Fs[f"tau{i + 1}"] - Fs["b_motor"] * sym.qd[5 + i] for i in range(4)]
    assert con.F.shape == (9, 1) and list(con.F) == want


def test_mass_matrix_from_terms_is_the_hessian_of_the_kinetic_energy(energy_steps):
    s = energy_steps
    M = derivation.mass_matrix_from_terms(s.sym, s.en)
    got = _num(M, s.rep)
    _close(got, _mass(Q0, s.variant), 1e-12)
    assert np.array_equal(got, got.T)


def test_mass_matrix_from_terms_on_hand_worked_terms():
    sym = derivation.coordinates()
    phd, thd, psd, xd, yd, a1d = sym.qd[:6]
    th = sym.q[1]
    c1, c2 = sp.symbols("c1 c2", positive=True)
    terms = (derivation.KineticTerm("a", c1, sp.Matrix([phd, 0, 0]), "-"),
             derivation.KineticTerm("b", c2, sp.Matrix([xd + th * psd, a1d, 0]), "-"))
    en = SimpleNamespace(terms=terms)
    M = derivation.mass_matrix_from_terms(sym, en)
    Mass = sym.params["M"]
    want = sp.zeros(9, 9)
    want[0, 0] = c1
    want[2, 2], want[2, 3], want[3, 2] = c2 * th**2, c2 * th, c2 * th
    want[3, 3], want[4, 4], want[5, 5] = Mass + c2, Mass, c2
    assert sp.expand(M - want) == sp.zeros(9, 9)


def test_mass_matrix_is_the_literal_hessian_of_k():
    """mass_matrix on K = 1/2 qd^T M0 qd returns M0 (symmetric, q-dependent entries)."""
    sym = derivation.coordinates()
    M0 = sp.zeros(9, 9)
    for k in range(9):
        M0[k, k] = 1 + k + sp.cos(sym.q[k]) ** 2
    M0[0, 2] = M0[2, 0] = sp.sin(sym.q[1])
    M0[3, 7] = M0[7, 3] = sym.q[4] * sym.params["m"]
    M0[8, 1] = M0[1, 8] = sp.Rational(2, 7)
    qd = sp.Matrix(sym.qd)
    en = SimpleNamespace(K=sp.expand(sp.Rational(1, 2) * (qd.T * M0 * qd)[0, 0]))
    assert sp.expand(derivation.mass_matrix(sym, en) - M0) == sp.zeros(9, 9)


def test_coriolis_is_eq_18(energy_steps):
    s = energy_steps
    V = derivation.coriolis(s.sym, s.vel, s.en)
    assert V.shape == (9, 1)
    _close(_num(V, s.rep).ravel(), _coriolis(Q0, QD0, s.variant), 1e-7)


def test_coriolis_brute_force_on_a_hand_worked_mass_matrix():
    """M00 = q1^2, M01 = M10 = cos q2: V0 = 2 q1 qd1 qd0 - sin q2 qd2 qd1,
    V1 = -q1 qd0^2 - sin q2 qd2 qd0, V2 = sin q2 qd0 qd1 (Eq. 18 by hand)."""
    sym = derivation.coordinates()
    q, qd = sym.q, sym.qd
    Mm = sp.zeros(9, 9)
    Mm[0, 0] = q[1] ** 2
    Mm[0, 1] = Mm[1, 0] = sp.cos(q[2])
    for k in range(3, 9):
        Mm[k, k] = 1 + q[k] ** 2
    V = derivation.coriolis_brute_force(sym, Mm)
    want = sp.zeros(9, 1)
    want[0] = 2 * q[1] * qd[1] * qd[0] - sp.sin(q[2]) * qd[2] * qd[1]
    want[1] = -q[1] * qd[0] ** 2 - sp.sin(q[2]) * qd[2] * qd[0]
    want[2] = sp.sin(q[2]) * qd[0] * qd[1]
    for k in range(3, 9):  # M_kk(q_k): 2 q_k qd_k^2 - q_k qd_k^2
        want[k] = q[k] * qd[k] ** 2
    assert sp.expand(V - want) == sp.zeros(9, 1)


def test_gravity_is_du_dq(energy_steps):
    s = energy_steps
    G = derivation.gravity(s.sym, s.en)
    assert G.shape == (9, 1)
    _close(_num(G, s.rep).ravel(), _grad(_U, Q0), 1e-8)


def test_equations_of_motion_collect_m_v_g(steps):
    s = steps
    en = derivation.energies(s.sym, s.tf, s.vel, "corrected")
    eom = derivation.equations_of_motion(s.sym, s.vel, en)
    _close(_num(eom.M, s.rep), _mass(Q0, "corrected"), 1e-12)
    _close(_num(eom.V, s.rep).ravel(), _coriolis(Q0, QD0, "corrected"), 1e-7)
    _close(_num(eom.G, s.rep).ravel(), _grad(_U, Q0), 1e-8)


def test_contact_terms_are_the_vertical_bob_accelerations(steps):
    ct = derivation.contact(steps.sym, steps.tf)
    m = PV["m"]
    z = [lambda q, i=i: _bob_world(q, i)[2] for i in range(4)]
    Jz = m * sum(_grad(z[i], Q0) for i in range(4))
    h = 1e-4
    hz = m * sum((z[i](Q0 + h * QD0) - 2 * z[i](Q0) + z[i](Q0 - h * QD0)) / h**2
                 for i in range(4))
    assert ct.Jz.shape == (9, 1)
    _close(_num(ct.Jz, steps.rep).ravel(), Jz, 1e-8)
    _close(_num(ct.hz, steps.rep), hz, 1e-6)


def test_derive_runs_every_step_for_its_variant():
    """The whole derivation (about a second): each part against the numpy model."""
    der = derivation.derive("paper_literal")
    rep = _rep(der.sym)
    assert der.variant == "paper_literal" and der.en.variant == "paper_literal"
    _close(_num(der.tf.W_p[2], rep).ravel(), _bob_world(Q0, 2), 1e-14)
    _close(_num(der.vel.B_w_pend[3], rep).ravel(), _kin(Q0, QD0)[3][3], 1e-14)
    _close(_num(der.en.K, rep), _K(Q0, QD0, "paper_literal"), 1e-13)
    _close(_num(der.con.A, rep), _constraint_rows(Q0), 1e-14)
    _close(_num(der.eom.M, rep), _mass(Q0, "paper_literal"), 1e-12)
    _close(_num(der.eom.G, rep).ravel(), _grad(_U, Q0), 1e-8)
    _close(_num(der.contact.Jz, rep).ravel(),
           PV["m"] * sum(_grad(lambda q, i=i: _bob_world(q, i)[2], Q0) for i in range(4)), 1e-8)
    V = _num(der.eom.V, rep).ravel()
    _close(V, _coriolis(Q0, QD0, "paper_literal"), 1e-7)


# -- the code generator -------------------------------------------------------------------------------
_PRINTER = codegen._Printer({"fully_qualified_modules": False, "standard": "python3"})


@pytest.mark.parametrize("expr, text", [
    ("x**2", "x*x"), ("x**3", "x*x*x"), ("x**4", "x*x*x*x"), ("x**5", "x**5"),
    ("(x + y)**2", "(x + y)**2"), ("(x + y)**4", "(x + y)**4"), ("1/x", "1.0/x"),
    ("1/(x + y)", "1.0/(x + y)"), ("x**(-2)", "x**(-2)"), ("sqrt(x)", "sqrt(x)"),
    ("x/3", "((1/3))*x"), ("x/2", "(0.5)*x"), ("sin(x) + cos(y)", "sin(x) + cos(y)"),
    ("x**(3/2)", "x**((3/2))"), ("sin(x + y)**2", "(sin(x + y))**2"),
])
def test_printer_writes_the_documented_forms(expr, text):
    x, y = sp.symbols("x y", real=True)
    e = sp.sympify(expr, locals={"x": x, "y": y})
    got = _PRINTER.doprint(e)
    assert got == text
    vals = {"x": 0.7, "y": 1.9}
    value = eval(got, {"sin": math.sin, "cos": math.cos, "sqrt": math.sqrt}, vals)
    assert value == pytest.approx(float(e.subs({x: 0.7, y: 1.9})), rel=1e-15)


@pytest.mark.parametrize("expr,text", [
    ("x/y**2", "x/(y*y)"), ("sin(x)/y**3", "sin(x)/(y*y*y)"), ("-2*x/y**4", "-2*x/(y*y*y*y)"),
    ("x/(y**2*z)", "x/(y*y*z)"), ("x*y**2", "x*y*y"), ("x/y", "x/y"), ("x/(3*y**2)", "((1/3))*x/(y*y)"),
    ("x/(y**2 + z)", "x/(y*y + z)"), ("(x/y**2 + 1)/z**2", "(x/(y*y) + 1)/(z*z)")])
def test_printer_keeps_a_small_power_in_the_denominator(expr, text):
    """A power written t*t keeps its parentheses as a product's lone denominator (x/y**2 is
    x/(y*y), not x/y*y = x); numerators and several denominators are written as before. The
    value is sympy's own evaluation."""
    x, y, z = sp.symbols("x y z", real=True)
    e = sp.sympify(expr, locals={"x": x, "y": y, "z": z})
    printed = _PRINTER.doprint(e)
    point = {"x": 2.0, "y": 3.0, "z": 5.0}
    value = eval(printed, {"sin": math.sin}, dict(point))
    assert value == pytest.approx(float(e.subs({x: 2.0, y: 3.0, z: 5.0})), rel=1e-15)
    assert printed == text


def test_committed_generated_code_has_no_bare_power_as_a_denominator():
    """The printer's known gap (above) does not reach the committed files."""
    for path in codegen.GENERATED_DIR.glob("*.py"):
        assert not re.search(r"/([A-Za-z_]\w*)\*\1\b", path.read_text()), path


def test_printer_pow_passes_rational_through():
    x = sp.Symbol("x", real=True)
    assert _PRINTER._print_Pow(sp.sqrt(x)) == "sqrt(x)"
    assert _PRINTER._print_Pow(sp.sqrt(x), rational=True) == "x**(0.5)"


def test_trig_symbols_name_the_angles_only():
    sym = derivation.coordinates()
    subs, lines = codegen._trig_symbols(SimpleNamespace(sym=sym))
    angles = ["phi", "theta", "psi", "a1", "a2", "a3", "a4"]
    assert lines == [pair for a in angles for pair in ((f"s_{a}", f"sin({a})"),
                                                        (f"c_{a}", f"cos({a})"))]
    assert len(subs) == 14
    for v in sym.q[:3] + sym.q[5:]:
        s, c = subs[sp.sin(v)], subs[sp.cos(v)]
        assert (s.name, c.name) == (f"s_{v.name}", f"c_{v.name}") and s.is_real and c.is_real


def test_surd_symbols_replace_integer_square_roots():
    x = sp.Symbol("x", real=True)
    inv3 = sp.Pow(3, sp.Rational(-1, 2), evaluate=False)
    exprs = [sp.sqrt(2) * x + sp.sqrt(x), inv3, x + sp.sqrt(6), x ** sp.Rational(3, 2)]
    subs = codegen._surd_symbols(exprs)
    assert subs == {sp.sqrt(2): sp.Symbol("SQRT2"), sp.sqrt(6): sp.Symbol("SQRT6"),
                    inv3: 1 / sp.Symbol("SQRT3")}
    assert codegen._surd_symbols([x + 1]) == {}


@pytest.mark.parametrize("width", [24, 40, 100])
def test_wrap_breaks_long_assignments_into_valid_python(width):
    names = [f"v{i}" for i in range(40)]
    rhs = " + ".join(f"{n}*{n}" for n in names[:20]) + " - " + ", ".join(names[20:])
    line = f"    t1 = f({rhs})"
    out = codegen._wrap(line, width)
    rows = out.split("\n")
    assert len(rows) > 1 and rows[0].startswith("    t1 = (f(")
    assert all(r.startswith("        ") for r in rows[1:])
    assert all(len(r) <= width for r in rows[1:-1])
    ns = {n: i + 1.0 for i, n in enumerate(names)}
    ns["f"] = lambda *a: a

    def value(text):
        env = dict(ns)
        exec("def _w():\n" + text + "\n    return t1\n", env)
        return env["_w"]()

    assert value(out) == value(line)


def test_wrap_leaves_short_lines_alone():
    line = "    t1 = " + "a + " * 22 + "bcd"
    assert len(line) == 100 and codegen._wrap(line) == line
    longer = line + "c"
    assert codegen._wrap(longer) != longer
    assert codegen._wrap("t1 = a + b", 8) == "t1 = (\n    a +\n    b)"  # a piece per line
    assert codegen._wrap("    t1 = a + b + c", 16) == "    t1 = (a +\n        b +\n        c)"
    assert codegen._wrap("t = f(a, b)", 10) == "t = (f(a,\n    b))"


def _fake_derivation(variant="corrected", reciprocals=True):
    """A stand-in for derive(): small expressions in every slot the generator reads (without
    ``reciprocals``, no division, whose derivatives would divide by a squared symbol)."""
    sym = derivation.coordinates()
    q, qd, P = sym.q, sym.qd, sym.params
    phi, theta, psi, x, y = q[:5]
    M = sp.zeros(9, 9)
    for k in range(9):
        M[k, k] = P["M"] + (k + 1) * sp.cos(q[k]) ** 2 if k in (0, 1, 2, 5, 6, 7, 8) \
            else P["M"] + (k + 1) * q[k] ** 2
    M[0, 1] = M[1, 0] = P["r_p"] * sp.sin(theta)
    M[2, 5] = M[5, 2] = sp.sqrt(2) * P["m"]
    M[4, 6] = M[6, 4] = sp.sqrt(3) / (P["R"] + x**2) if reciprocals else sp.sqrt(3) * x**2
    V = sp.Matrix([qd[k] ** 2 * P["I_s"] * sp.sin(q[k] if k != 3 else x) for k in range(9)])
    V[1] = (1 / (P["R"] + y**2) if reciprocals else y) + sum((qd[k] * qd[k + 1] * sp.cos(psi) for k in range(8)),
                                    sp.S(0))
    V[2] = x**5 * sp.sqrt(6) + (x + y) ** 3
    G = sp.Matrix([P["g"] * P["m"] * sp.sin(q[k]) * (k + 1) for k in range(9)])
    A = sp.zeros(2, 9)
    A[0, 3], A[1, 4] = 1, 1
    A[0, 1], A[1, 0] = -P["R"] * sp.cos(phi), P["R"] * sp.sin(theta) * sp.sin(phi)
    A[0, 2] = -P["R"] * sp.sin(phi) * sp.sin(theta)
    Adot = sp.Matrix([qd[0] * qd[1] * P["R"] * sp.sin(phi), -qd[0] ** 2 * sp.cos(theta) / 2])
    K = sp.Rational(1, 2) * (sp.Matrix(qd).T * M * sp.Matrix(qd))[0, 0]
    U = P["m"] * P["g"] * P["r_m"] * (sp.cos(q[5]) + sp.cos(q[6]) + sp.cos(q[7]) + sp.cos(q[8]))
    Jz = sp.Matrix([P["m"] * sp.sin(q[k]) / (k + 2) for k in range(9)])
    hz = P["m"] * qd[5] ** 2 * P["r_p"] * sp.cos(q[5]) + sp.sqrt(2) * P["I_b"]
    return SimpleNamespace(
        variant=variant, sym=sym, eom=SimpleNamespace(M=M, V=V, G=G),
        con=SimpleNamespace(A=A, Adot_qd=Adot), en=SimpleNamespace(K=K, U=U),
        contact=SimpleNamespace(Jz=Jz, hz=hz))


@pytest.fixture
def generated(monkeypatch):
    """(text, its namespace, the stand-in derivation) of generate_source('corrected')."""
    der = _fake_derivation()
    monkeypatch.setattr(codegen, "derive", lambda variant: der if variant == "corrected" else None)
    text = codegen.generate_source("corrected")
    ns: dict = {}
    exec(compile(text, "generated", "exec"), ns)
    return text, ns, der


def _values(der, exprs, q, qd, P):
    rep = {v: sp.Float(a, 30) for v, a in zip(der.sym.q, q)}
    rep.update({v: sp.Float(a, 30) for v, a in zip(der.sym.qd, qd)})
    rep.update({der.sym.params[n]: sp.Float(a, 30) for n, a in zip(derivation.PARAM_NAMES, P)})
    return np.array([float(sp.sympify(e).xreplace(rep).evalf(20)) for e in exprs])


def test_generated_functions_return_the_expressions_values(generated):
    text, ns, der = generated
    q, qd = Q0.tolist(), QD0.tolist()
    P = tuple(PV[n] for n in derivation.PARAM_NAMES)
    M = _values(der, list(der.eom.M), q, qd, P).reshape(9, 9)
    V = _values(der, list(der.eom.V), q, qd, P)
    G = _values(der, list(der.eom.G), q, qd, P)
    A = _values(der, list(der.con.A), q, qd, P).reshape(2, 9)
    Adq = _values(der, list(der.con.Adot_qd), q, qd, P)
    K_kkt = np.zeros((11, 11))
    K_kkt[:9, :9], K_kkt[:9, 9:], K_kkt[9:, :9] = M, -A.T, A
    K, b0 = ns["kkt"](q, qd, P)
    assert isinstance(K, tuple) and len(K) == 121 and len(b0) == 11
    _close(np.reshape(K, (11, 11)), K_kkt, 1e-14)
    _close(b0, np.concatenate([-(V + G), -Adq]), 1e-14)
    dyn = ns["dynamics"](q, qd, P)
    assert [len(part) for part in dyn] == [81, 9, 9, 18, 2]
    for got, want in zip(dyn, [M.ravel(), V, G, A.ravel(), Adq]):
        _close(got, want, 1e-14)
    _close(ns["mass_matrix"](q, P), M.ravel(), 1e-14)
    _close(ns["gravity"](q, P), G, 1e-14)
    A2, Adq2 = ns["constraint"](q, qd, P)
    _close(A2, A.ravel(), 1e-14)
    _close(Adq2, Adq, 1e-14)
    Ke, Ue = ns["energy"](q, qd, P)
    assert isinstance(Ke, float) and isinstance(Ue, float)
    _close(Ke, _values(der, [der.en.K], q, qd, P)[0], 1e-14)
    _close(Ue, _values(der, [der.en.U], q, qd, P)[0], 1e-14)
    Jz, hz = ns["contact"](q, qd, P)
    assert isinstance(Jz, tuple) and isinstance(hz, float)
    _close(Jz, _values(der, list(der.contact.Jz), q, qd, P), 1e-14)
    _close(hz, _values(der, [der.contact.hz], q, qd, P)[0], 1e-14)
    assert ns["VARIANT"] == "corrected" and ns["PARAM_NAMES"] == derivation.PARAM_NAMES
    assert (ns["SQRT2"], ns["SQRT3"], ns["SQRT6"]) == (math.sqrt(2), math.sqrt(3), math.sqrt(6))


def _shape(text):
    """Per function: name, arguments, docstring, unpacking, output labels and return."""
    out = []
    for node in ast.parse(text).body:
        if not isinstance(node, ast.FunctionDef):
            continue
        body = node.body[1:]
        unpack = [ast.dump(s) for s in body if isinstance(s, ast.Assign)
                  and isinstance(s.targets[0], ast.Tuple)]
        names = [s.targets[0].id for s in body if isinstance(s, ast.Assign)
                 and isinstance(s.targets[0], ast.Name)]
        labels = [n for n in names if not (n[:2] in ("s_", "c_") or n[0] == "t" and n[1:].isdigit())]
        temps = [n for n in names if n[0] == "t" and n[1:].isdigit()]
        out.append((node.name, [a.arg for a in node.args.args], ast.get_docstring(node, clean=False),
                    unpack, labels, ast.dump(body[-1]), temps == [f"t{i}" for i in range(len(temps))]))
    return out


def test_generated_text_has_the_committed_modules_fixed_parts(generated):
    """Header, module docstring, imports, constants, docstrings, unpacking, labels and returns
    are those of the committed lagrangian_corrected.py (the expressions aside)."""
    text, _, _ = generated
    committed = codegen.target_path("corrected").read_text()
    committed = re.sub(r"\(sympy [^)]*\)", f"(sympy {sp.__version__})", committed, count=1)
    head = committed[:committed.index("\ndef ")]
    assert text[:text.index("\ndef ")] == head
    assert text.startswith(codegen.HEADER.format(version=sp.__version__))
    assert _shape(text) == _shape(committed)
    assert text.endswith("\n    return Jz, hz\n")
    # several values make a plain tuple (no group here has one value)
    assert not [line for line in text.split("\n") if re.search(r",\)+$", line)]
    assert all(len(line) <= 100 for line in text.split("\n"))
    # a function unpacks only its own arguments and computes only the sines and cosines it uses
    gravity = text[text.index("def gravity"):text.index("def constraint")]
    assert "= qd" not in gravity and "s_a1 = sin(a1)" in gravity and "c_a1 =" not in gravity


def test_emit_function_without_qd_and_with_one_output():
    der = _fake_derivation()
    subs, lines = codegen._trig_symbols(der)
    fn = codegen._Function("f", ("q", "P"), "Doc.", (("G", [der.eom.G[0]]),))
    src = codegen._emit_function(fn, der, subs, lines, _PRINTER)
    assert src.startswith('def f(q, P):\n    """Doc.\n    """\n    phi, theta')
    assert "qd" not in src and src.endswith("    G = (g*m*s_phi,)\n    return G\n")
    assert "    s_phi = sin(phi)\n" in src and "c_phi" not in src
    ns = {"sin": math.sin, "cos": math.cos}
    exec(src, ns)
    P = tuple(PV[n] for n in derivation.PARAM_NAMES)
    assert ns["f"](Q0.tolist(), P) == (PV["g"] * PV["m"] * math.sin(Q0[0]),)


def test_target_path_and_init_text_are_the_committed_files():
    for v in derivation.VARIANTS:
        assert codegen.target_path(v) == codegen.GENERATED_DIR / f"lagrangian_{v}.py"
        assert codegen.target_path(v).is_file()
    assert codegen.GENERATED_DIR == Path(codegen.__file__).resolve().parent.parent / "_generated"
    assert (codegen.GENERATED_DIR / "__init__.py").read_text() == codegen.INIT_TEXT


def test_normalize_ignores_the_first_sympy_version_only():
    a = "x (sympy 1.2.3) y (sympy 9)"
    assert codegen._normalize(a) == "x (sympy *) y (sympy 9)"
    assert codegen._normalize("(sympy 0.1)") == codegen._normalize("(sympy 7.7.7)")
    assert codegen._normalize("no version") == "no version"


def test_sync_writes_what_differs_and_check_reports_stale_files(tmp_path):
    same, stale, missing = tmp_path / "same.py", tmp_path / "stale.py", tmp_path / "new.py"
    same.write_text("# (sympy 1.0)\nA = 1\n")
    stale.write_text("A = 1\nB = 2\n")
    wanted = {same: "# (sympy 2.0)\nA = 1\n", stale: "A = 1\nB = 3\n", missing: "C = 1\n"}
    got = codegen.sync(wanted, check=True)
    assert len(got) == 2 and not missing.exists() and stale.read_text() == "A = 1\nB = 2\n"
    assert got[0].startswith(f"{stale}\n--- {stale}\n+++ regenerated\n")
    assert "-B = 2\n+B = 3" in got[0]
    assert got[1] == f"{missing}\n--- {missing}\n+++ regenerated\n@@ -0,0 +1 @@\n+C = 1"
    assert codegen.sync({same: "# (sympy 1.0)\nA = 1\n"}, check=True) == []
    written = codegen.sync(wanted, check=False)
    assert written == [str(same), str(stale), str(missing)]
    assert [p.read_text() for p in (same, stale, missing)] == list(wanted.values())
    assert codegen.sync(wanted, check=False) == []


def test_sync_check_diff_has_one_line_of_context(tmp_path):
    path = tmp_path / "five.py"
    path.write_text("a\nb\nc\nd\ne\n")
    got = codegen.sync({path: "a\nb\nX\nd\ne\n"}, check=True)
    assert got == [f"{path}\n--- {path}\n+++ regenerated\n@@ -2,3 +2,3 @@\n b\n-c\n+X\n d"]


def test_sync_check_diff_is_cut_to_twenty_lines(tmp_path):
    path = tmp_path / "long.py"
    path.write_text("".join(f"a{i} = {i}\n" for i in range(40)))
    got = codegen.sync({path: "".join(f"a{i} = {i + 1}\n" for i in range(40))}, check=True)
    assert len(got) == 1 and got[0].count("\n") == 20


def test_regenerate_writes_the_init_and_each_variant(tmp_path, monkeypatch):
    monkeypatch.setattr(codegen, "generate_source", lambda v: f"VARIANT = {v!r}\n")
    target = tmp_path / "gen"
    assert codegen.regenerate(check=True, directory=target) != [] and not target.exists()
    written = codegen.regenerate(directory=str(target))
    assert written == [str(target / "__init__.py"), str(target / "lagrangian_corrected.py"),
                       str(target / "lagrangian_paper_literal.py")]
    assert (target / "__init__.py").read_text() == codegen.INIT_TEXT
    assert (target / "lagrangian_paper_literal.py").read_text() == "VARIANT = 'paper_literal'\n"
    assert codegen.regenerate(check=True, directory=target) == []
    assert codegen.regenerate(check=False, variants=("corrected",), directory=target) == []
    seen = {}
    monkeypatch.setattr(codegen, "sync", lambda wanted, check: seen.update(w=wanted, c=check))
    codegen.regenerate(check=True, variants=())
    assert seen == {"w": {codegen.GENERATED_DIR / "__init__.py": codegen.INIT_TEXT}, "c": True}


def _recorder(result):
    calls = []

    def fn(check, variants, directory):
        calls.append((check, variants, directory))
        return result
    return fn, calls


def test_command_line_check_and_write(capsys):
    fn, calls = _recorder(["a.py\n-diff", "b.py"])
    assert codegen.command_line("prog", "lab", "desc", fn, ["--check"]) == 1
    assert calls == [(True, derivation.VARIANTS, None)]
    assert capsys.readouterr().out == "lab: generated code is stale:\na.py\n-diff\nb.py\n"
    fn, calls = _recorder([])
    assert codegen.command_line("prog", "lab", "desc", fn,
                                ["--check", "--variant", "paper_literal", "--directory", "d"]) == 0
    assert calls == [(True, ("paper_literal",), "d")]
    fresh = re.fullmatch(r"lab: generated code is fresh \((\d+\.\d) s\)\n", capsys.readouterr().out)
    assert fresh and float(fresh.group(1)) < 60.0  # the time it took
    fn, calls = _recorder(["x.py", "y.py"])
    assert codegen.command_line("prog", "lab", "desc", fn,
                                ["--variant", "corrected", "--variant", "paper_literal"]) == 0
    assert calls == [(False, ("corrected", "paper_literal"), None)]
    wrote = re.fullmatch(r"wrote x.py\nwrote y.py\nlab: 2 file\(s\) written \((\d+\.\d) s\)\n",
                         capsys.readouterr().out)
    assert wrote and float(wrote.group(1)) < 60.0


def test_command_line_refuses_an_unknown_variant_and_documents_its_options(capsys):
    fn, calls = _recorder([])
    with pytest.raises(SystemExit) as err:
        codegen.command_line("prog", "lab", "desc", fn, ["--variant", "other"])
    assert err.value.code == 2 and calls == [] and "invalid choice: 'other'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        codegen.command_line("prog", "lab", "the description", fn, ["--help"])
    out = capsys.readouterr().out
    assert out.startswith("usage: prog [-h] [--check] [--variant {corrected,paper_literal}]")
    assert "\n\nthe description\n\n" in out
    assert " ".join(out.split()).endswith(
        "--check do not write; exit 1 if regeneration would change a file "
        "--variant {corrected,paper_literal} only this variant (repeatable; default: all) "
        "--directory DIRECTORY target directory (default: the package's "
        "crossval/lagrangian/_generated)")


def test_main_is_the_regeneration_command(monkeypatch, capsys):
    fn, calls = _recorder([])
    monkeypatch.setattr(symbolic_main, "regenerate", fn)
    assert symbolic_main.main(["--check"]) == 0
    assert calls == [(True, derivation.VARIANTS, None)]
    assert capsys.readouterr().out.startswith("crossval.lagrangian.symbolic: generated code is fresh")
    with pytest.raises(SystemExit):
        symbolic_main.main(["--help"])
    out = capsys.readouterr().out
    assert out.startswith("usage: python -m crossval.lagrangian.symbolic ")
    assert "\n\nRegenerate crossval/lagrangian/_generated/ from the symbolic derivation.\n\n" in out
    assert symbolic_main.command_line is codegen.command_line


# -- the derivatives' code generator ------------------------------------------------------------------
@pytest.fixture
def generated_derivatives(monkeypatch):
    der = _fake_derivation(reciprocals=False)
    monkeypatch.setattr(derivatives_codegen, "derive",
                        lambda variant: der if variant == "corrected" else None)
    text = derivatives_codegen.generate_source("corrected")
    ns: dict = {}
    exec(compile(text, "generated_derivatives", "exec"), ns)
    return text, ns, der


def test_generated_derivatives_are_the_finite_differences_of_the_terms(generated_derivatives):
    text, ns, der = generated_derivatives
    P = tuple(PV[n] for n in derivation.PARAM_NAMES)
    gen: dict = {}
    mp = pytest.MonkeyPatch()
    mp.setattr(codegen, "derive", lambda variant: der)
    try:
        exec(compile(codegen.generate_source("corrected"), "generated", "exec"), gen)
    finally:
        mp.undo()

    def terms(q, qd):  # M, h = V + G, A, c from the (separately tested) generated terms
        M, V, G, A, c = gen["dynamics"](list(q), list(qd), P)
        return [np.array(M), np.array(V) + np.array(G), np.array(A), np.array(c)]

    out = ns["terms"](Q0.tolist(), QD0.tolist(), P)
    assert [len(o) for o in out] == [81, 9, 18, 2, 729, 81, 81, 162, 18, 18]
    base = terms(Q0, QD0)
    for got, want in zip(out[:4], base):
        _close(got, want, 1e-14)
    h, E = 1e-6, np.eye(9)
    dq = [[(a - b) / (2 * h) for a, b in zip(terms(Q0 + h * E[l], QD0), terms(Q0 - h * E[l], QD0))]
          for l in range(9)]
    dqd = [[(a - b) / (2 * h) for a, b in zip(terms(Q0, QD0 + h * E[l]), terms(Q0, QD0 - h * E[l]))]
           for l in range(9)]
    # the differentiated coordinate last: [..., l]
    _close(out[4], np.stack([d[0] for d in dq], axis=-1).ravel(), 1e-7)
    _close(out[5], np.stack([d[1] for d in dq], axis=-1).ravel(), 1e-7)
    _close(out[6], np.stack([d[1] for d in dqd], axis=-1).ravel(), 1e-7)
    _close(out[7], np.stack([d[2] for d in dq], axis=-1).ravel(), 1e-7)
    _close(out[8], np.stack([d[3] for d in dq], axis=-1).ravel(), 1e-7)
    _close(out[9], np.stack([d[3] for d in dqd], axis=-1).ravel(), 1e-7)


def test_generated_derivatives_text_has_the_committed_modules_fixed_parts(generated_derivatives):
    text, _, _ = generated_derivatives
    committed = derivatives_codegen.target_path("corrected").read_text()
    committed = re.sub(r"\(sympy [^)]*\)", f"(sympy {sp.__version__})", committed, count=1)
    assert text[:text.index("\ndef ")] == committed[:committed.index("\ndef ")]
    assert _shape(text) == _shape(committed)
    assert all(len(line) <= 100 for line in text.split("\n"))


def test_derivatives_target_path_regenerate_and_main(tmp_path, monkeypatch, capsys):
    assert derivatives_codegen.target_path("paper_literal") == (
        codegen.GENERATED_DIR / "derivatives_paper_literal.py")
    assert derivatives_codegen.target_path("corrected", str(tmp_path)) == (
        tmp_path / "derivatives_corrected.py")
    monkeypatch.setattr(derivatives_codegen, "generate_source", lambda v: f"V = {v!r}\n")
    assert derivatives_codegen.regenerate(check=True, directory=tmp_path) != []
    assert derivatives_codegen.regenerate(directory=tmp_path) == [
        str(tmp_path / "derivatives_corrected.py"), str(tmp_path / "derivatives_paper_literal.py")]
    assert (tmp_path / "derivatives_corrected.py").read_text() == "V = 'corrected'\n"
    assert derivatives_codegen.regenerate(check=True, variants=("corrected",),
                                          directory=tmp_path) == []
    assert derivatives_codegen.main(["--check", "--directory", str(tmp_path)]) == 0
    assert capsys.readouterr().out.startswith("derivatives_codegen: generated code is fresh (")
    with pytest.raises(SystemExit):
        derivatives_codegen.main(["--help"])
    out = capsys.readouterr().out
    assert out.startswith("usage: python -m crossval.lagrangian.symbolic.derivatives_codegen\n")
    assert "\n\nRegenerate crossval/lagrangian/_generated/derivatives_<variant>.py.\n\n" in out
