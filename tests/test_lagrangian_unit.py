"""Fast unit tests of crossval.lagrangian: the C translation of a generated kkt (compiled.py) and
the numeric evaluation, solves and simulation options of ``__init__.py``.

compiled.py is tested on small generated-style modules written here: the compiled function must
return the Python function's numbers bit for bit, and everything outside the translated subset
is refused with a reason naming the statement. The solver paths are checked against closed
forms and residuals: the KKT and elimination solves of a small random system (the residual of
M qdd + V + G = A^T lambda + F, A qdd = -Adot qd), the classical Runge-Kutta step on y' = -y,
the sample times, the gravity and torque arguments, and each documented bad input.
"""

from __future__ import annotations

import ast
import ctypes
import importlib.util
import math
import shutil
from types import SimpleNamespace

import numpy as np
import pytest

from crossval import lagrangian as lg
from crossval.errors import CrossvalError, NativeUnavailable, ParameterError, SingularConfiguration
from crossval.foundations import native
from crossval.foundations.params import PAPER
from crossval.lagrangian import compiled

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc")

_NAMES = (["phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4"]
          + ["dphi", "dtheta", "dpsi", "dx", "dy", "da1", "da2", "da3", "da4"]
          + ["R", "M", "I_s", "m", "I_b", "r_m", "r_p", "g"])
#: Expression shapes of the generated code (every operator and call the translator knows).
_SHAPES = ["t0*{a} + {b}", "{a} - {b}*SQRT2", "-{a}/({b} + 3)", "sin({a})*cos({b})",
           "sqrt({a}*{a} + 1)", "{a}**3", "((1/3))*{a} + 2*{b}", "({a}*{a} + 1)**{b}",
           "1.0/({a}*{a} + 0.5)", "(-{a})*(-t1)"]


def _kkt_source(n_K=121, n_b=11, ret="K, b0", extra=""):
    """A generated-style module: kkt(q, qd, P) -> (K, b0) over all 26 inputs."""
    items = [_SHAPES[k % len(_SHAPES)].format(a=_NAMES[k % 26], b=_NAMES[(7 * k + 3) % 26])
             for k in range(n_K + n_b)]
    lines = [
        "from math import cos, sin, sqrt", "", "VARIANT = 'unit_fake'", "SQRT2 = sqrt(2)",
        "scale = 2.0", "", "",
        "def kkt(q, qd, P):",
        '    """Doc."""',
        "    " + ", ".join(_NAMES[:9]) + " = q",
        "    " + ", ".join(_NAMES[9:18]) + " = qd",
        "    " + ", ".join(_NAMES[18:]) + " = P",
        "    t0 = sin(phi) + 2",
        "    t1 = cos(dtheta)*g",
        "    t2 = 3",
        extra,
        f"    K = ({', '.join(items[:n_K])})",
        f"    b0 = ({', '.join(items[n_K:])},)",
        f"    return {ret}",
    ]
    return "\n".join(line for line in lines if line) + "\n"


def _module(tmp_path, text, name="fake_generated"):
    path = tmp_path / f"{name}.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture
def fresh_native(tmp_path, monkeypatch):
    """No compiled kkt from before: an empty _CACHE and a private build folder."""
    monkeypatch.setattr(compiled, "_CACHE", {})
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path / "native"))
    monkeypatch.setenv(native.SWITCH_ENV, "auto")


def _P(k=0):
    return tuple(0.3 + 0.17 * i + 0.01 * k for i in range(8))


# -- compiled.py --------------------------------------------------------------------------------------
@needs_gcc
def test_compiled_kkt_of_a_generated_style_module_is_bit_for_bit(tmp_path, fresh_native):
    mod = _module(tmp_path, _kkt_source())
    kkt = compiled.compiled_kkt(mod)
    assert isinstance(kkt, compiled.CompiledKKT)
    assert compiled.compiled_kkt(mod) is kkt
    assert compiled.backend(mod) == "compiled C (gcc -O2 -ffp-contract=off)"
    built = list((tmp_path / "native").glob("lagrangian_unit_fake_kkt-*/lagrangian_unit_fake_kkt.so"))
    assert len(built) == 1  # the build is named after the module's variant
    rng = np.random.default_rng(3)
    for k in range(6):  # alternating parameter tuples: each call uses its own P
        q, qd = rng.normal(size=9), rng.normal(size=9)
        P = _P(k % 2)
        K, b0 = mod.kkt(q.tolist(), qd.tolist(), P)
        Kc, bc = kkt(q, qd, P)
        assert Kc.shape == (11, 11) and bc.shape == (11,)
        assert np.array_equal(np.array(K).reshape(11, 11), Kc)
        assert np.array_equal(np.array(b0), bc)
        Kc[0, 0] = bc[0] = np.nan  # fresh arrays: the next call is not affected
    assert not np.isnan(kkt(q, qd, P)[0][0, 0])


@needs_gcc
def test_a_literal_returned_tuple_of_lists_is_translated(tmp_path, fresh_native):
    text = _kkt_source().replace("    return K, b0", "    return [t0, t1, t2], (t0*t1, -t2)")
    mod = _module(tmp_path, text)
    src, n = compiled._c_source(mod.kkt)
    assert n == 5
    assert src.startswith("#include <math.h>\nvoid kkt(const double *q, const double *qd, "
                          "const double *P, double *out) {\n  const double phi = q[0];\n")
    assert "  const double da4 = qd[8];\n" in src and "  const double g = P[7];\n" in src
    assert "  const double t2 = 3.0;\n" in src  # an integer is written as a double
    assert src.endswith("  out[0] = t0;\n  out[1] = t1;\n  out[2] = t2;\n  out[3] = (t0 * t1);\n"
                        "  out[4] = (-t2);\n}\n")
    lib = native.load("unit_fake_literal", src, compiled.COMMAND)
    out = np.zeros(5)
    q, qd, P = np.linspace(0.1, 0.9, 9), np.linspace(-1, 1, 9), np.array(_P())
    fn = lib.kkt
    fn.restype, fn.argtypes = None, [ctypes.c_void_p] * 4
    fn(q.ctypes.data, qd.ctypes.data, P.ctypes.data, out.ctypes.data)
    t0, t1 = math.sin(q[0]) + 2, math.cos(qd[1]) * P[7]
    assert out.tolist() == [t0, t1, 3.0, t0 * t1, -3.0]


def test_translator_writes_each_operation_as_c():
    tr = compiled._Translator({"SQRT2": 2.0 ** 0.5})
    tr.names |= {"a", "b"}

    def c(text):
        return tr.expr(ast.parse(text, mode="eval").body)

    assert c("a + b") == "(a + b)" and c("a - b") == "(a - b)"
    assert c("a * b") == "(a * b)" and c("a / b") == "(a / b)"
    assert c("a ** b") == "pow(a, b)" and c("-a") == "(-a)"
    assert c("1/3") == "(1.0 / 3.0)" and c("0.25") == "0.25"
    assert c("SQRT2") == repr(2.0 ** 0.5)
    assert c("sin(a) + cos(b) * sqrt(a)") == "(sin(a) + (cos(b) * sqrt(a)))"


@pytest.mark.parametrize("text", ["a % b", "+a", "tan(a)", "sqrt(a, b)", "sqrt(a, x=1)",
                                  "'s'", "True", "unknown", "f(a)(b)", "a.real", "[a]"])
def test_translator_refuses_what_it_does_not_know(text):
    tr = compiled._Translator({})
    tr.names |= {"a", "b"}
    node = ast.parse(text, mode="eval").body
    with pytest.raises(NativeUnavailable) as err:
        tr.expr(node)
    assert str(err.value) == f"lagrangian compiled: cannot translate {ast.dump(node)[:80]}"


def _refused(tmp_path, text, name):
    mod = _module(tmp_path, text, name)
    with pytest.raises(NativeUnavailable) as err:
        compiled._c_source(mod.kkt)
    return str(err.value)


def test_c_source_refuses_other_signatures_and_endings(tmp_path):
    base = _kkt_source()
    msg = _refused(tmp_path, base.replace("def kkt(q, qd, P):", "def kkt(q, P, qd):"), "m1")
    assert msg == "lagrangian compiled: kkt takes ['q', 'P', 'qd']"
    msg = _refused(tmp_path, base.replace("    return K, b0", "    return K"), "m2")
    assert msg == "lagrangian compiled: kkt does not end in a return"
    msg = _refused(tmp_path, base.replace("    return K, b0\n", "    t9 = t0\n"), "m3")
    assert msg == "lagrangian compiled: kkt does not end in a return"
    msg = _refused(tmp_path, base.replace("    return K, b0", "    return K, t0"), "m4")
    assert msg == "lagrangian compiled: kkt returns a non-list"
    msg = _refused(tmp_path, base.replace("    return K, b0", "    return K, scale"), "m5")
    assert msg == "lagrangian compiled: kkt returns a non-list"


@pytest.mark.parametrize("stmt", ["t5 = t6 = t0", "t0 += 1.0", "t5: float = t0", "K[0] = t0",
                                  "print(t0)", "t5 = scale * t0"])
def test_c_source_refuses_other_statements(tmp_path, stmt):
    msg = _refused(tmp_path, _kkt_source(extra="    " + stmt), "m_stmt")
    node = ast.parse(stmt).body[0]
    if stmt.startswith("t5 = scale"):  # a lower-case float global is not a constant
        node = node.value.left
    assert msg == f"lagrangian compiled: cannot translate {ast.dump(node)[:80]}"


def test_unpacking_is_from_q_qd_and_p_only(tmp_path):
    text = _kkt_source(extra="    u1, u2 = t0")
    msg = _refused(tmp_path, text, "m_unpack")
    assert msg.startswith("lagrangian compiled: cannot translate Assign(targets=[Tuple(")


def test_compiled_kkt_refuses_a_kkt_of_another_size(tmp_path, fresh_native):
    mod = _module(tmp_path, _kkt_source(n_K=120), "m_size")
    with pytest.raises(NativeUnavailable, match=r"^lagrangian compiled: kkt returns 131 numbers, "
                                                r"not 121 \+ 11$"):
        compiled.CompiledKKT(mod)
    assert compiled.compiled_kkt(mod) is None
    assert compiled.backend(mod) == ("python (lagrangian compiled: kkt returns 131 numbers, "
                                     "not 121 + 11)")


def test_the_switch_off_keeps_the_python_kkt(tmp_path, fresh_native, monkeypatch):
    monkeypatch.setenv(native.SWITCH_ENV, "0")
    mod = _module(tmp_path, _kkt_source(), "m_off")
    assert compiled.compiled_kkt(mod) is None
    assert compiled.backend(mod) == "python (CROSSVAL_NATIVE=0)"


# -- __init__.py: an independent kinematic model --------------------------------------------------------
PARAMS = PAPER.replace(bob_inertia=0.013, b_roll=0.21, b_motor=0.17)
Q1 = np.array([0.4, 1.1, -0.7, 0.25, -0.15, 0.3, -1.2, 2.1, 0.8])
QD1 = np.array([0.9, -0.6, 1.3, 0.0, 0.0, 1.7, -0.8, 0.5, -1.4])
TAU1 = np.array([0.3, -0.2, 0.5, 0.1])


def _on_manifold(q, qd, p=PARAMS):
    """qd with x_dot, y_dot set by the rolling constraint (Eq. 28-29)."""
    from crossval.foundations.conventions import euler_rates_to_world_omega_matrix

    w = euler_rates_to_world_omega_matrix(q[0], q[1]) @ qd[:3]
    out = np.array(qd, dtype=float)
    out[3], out[4] = p.R * w[1], -p.R * w[0]
    return out


QD1 = _on_manifold(Q1, QD1)


def _bob_z(q, p=PARAMS):
    """Heights above the centre of the four bobs: (W_R_B B_p_i)_z, Eq. 3-6."""
    from crossval.foundations.conventions import euler_zxz_to_matrix
    from crossval.foundations.params import bob_positions

    return (euler_zxz_to_matrix(q[0], q[1], q[2]) @ bob_positions(p, np.asarray(q[5:])).T)[2]


def _fd(f, q, h=1e-6):
    E = np.eye(len(q))
    return np.array([(f(q + h * E[k]) - f(q - h * E[k])) / (2 * h) for k in range(len(q))])


def _residual(q, qd, qdd, lam, tau, p=PARAMS, variant="corrected"):
    """(M qdd + V + G - F - A^T lambda, A qdd + Adot qd) from the term functions."""
    M = lg.mass_matrix(q, p, variant)
    A = lg.constraint_matrix(q, p)
    F = lg.generalized_forces(qd, tau, p)
    r1 = M @ qdd + lg.coriolis(q, qd, p, variant) + lg.gravity(q, p) - F - A.T @ lam
    return r1, A @ qdd + lg.constraint_drift(q, qd, p)


# -- __init__.py: terms and argument checks -----------------------------------------------------------
def test_unknown_variant_and_non_params_are_one_line_errors():
    for bad in ("other", ["corrected"]):
        with pytest.raises(ParameterError) as err:
            lg._gen(bad)
        assert str(err.value) == (f"variant: unknown variant {bad!r}; known variants: corrected, "
                                  "paper_literal")
    with pytest.raises(ParameterError, match=r"^params: expected a crossval.foundations.params."
                                             r"RobotParams, got 3$"):
        lg._ptuple(3)
    assert lg._ptuple_cached.__wrapped__(PARAMS) == (
        PARAMS.R, PARAMS.M, PARAMS.I_s, PARAMS.m, 0.013, PARAMS.r_m, PARAMS.r_p, PARAMS.g)


def test_q_guards_gimbal_lock_only_when_asked():
    q = Q1.copy()
    q[1] = 0.0
    assert np.array_equal(lg._q(q), q)
    with pytest.raises(SingularConfiguration, match=r"^q: theta = 0 rad is at gimbal lock"):
        lg._q(q, guard=True)
    with pytest.raises(SingularConfiguration, match=r"^q: theta = 0 rad is at gimbal lock"):
        lg.mass_matrix(q)
    with pytest.raises(ParameterError, match=r"^q0: expected shape \(9,\)"):
        lg._q(q[:8], "q0")
    assert np.array_equal(lg.gravity(q, PARAMS), lg.gravity(q, PARAMS))  # no guard


def test_energies_are_the_quadratic_form_and_the_bob_heights():
    for variant in lg.VARIANTS:
        M = lg.mass_matrix(Q1, PARAMS, variant)
        assert M.shape == (9, 9) and np.array_equal(M, M.T)
        K = lg.kinetic_energy(Q1, QD1, PARAMS, variant)
        assert K == pytest.approx(0.5 * QD1 @ M @ QD1, rel=1e-13)
        U = lg.potential_energy(Q1, PARAMS)
        assert U == pytest.approx(PARAMS.m * PARAMS.g * _bob_z(Q1).sum(), rel=1e-13)
        assert lg.energy(Q1, QD1, PARAMS, variant) == pytest.approx(K + U, rel=1e-15)
    assert lg.kinetic_energy(Q1, QD1, PARAMS, "paper_literal") > lg.kinetic_energy(
        Q1, QD1, PARAMS, "corrected") * 1.001  # the double-counted term shows


def test_gravity_is_the_gradient_of_the_potential():
    G = lg.gravity(Q1, PARAMS)
    assert G.shape == (9,)
    np.testing.assert_allclose(G, _fd(lambda q: lg.potential_energy(q, PARAMS), Q1),
                               rtol=0, atol=1e-8)


def test_coriolis_is_eq_18_for_each_variant():
    for variant in lg.VARIANTS:
        E = np.eye(9)
        h = 1e-6
        dM = [(lg.mass_matrix(Q1 + h * E[j], PARAMS, variant)
               - lg.mass_matrix(Q1 - h * E[j], PARAMS, variant)) / (2 * h) for j in range(9)]
        want = sum(dM[j] * QD1[j] for j in range(9)) @ QD1 - 0.5 * np.array(
            [QD1 @ dM[k] @ QD1 for k in range(9)])
        np.testing.assert_allclose(lg.coriolis(Q1, QD1, PARAMS, variant), want, rtol=0,
                                   atol=1e-7)


def test_constraint_rows_and_drift():
    from crossval.foundations.conventions import euler_rates_to_world_omega_matrix

    A = lg.constraint_matrix(Q1, PARAMS)
    E_W = euler_rates_to_world_omega_matrix(Q1[0], Q1[1])
    want = np.zeros((2, 9))
    want[0, :3], want[0, 3] = -PARAMS.R * E_W[1], 1.0
    want[1, :3], want[1, 4] = PARAMS.R * E_W[0], 1.0
    np.testing.assert_allclose(A, want, rtol=0, atol=1e-15)
    h = 1e-6
    drift = (lg.constraint_matrix(Q1 + h * QD1, PARAMS)
             - lg.constraint_matrix(Q1 - h * QD1, PARAMS)) / (2 * h) @ QD1
    np.testing.assert_allclose(lg.constraint_drift(Q1, QD1, PARAMS), drift, rtol=0, atol=1e-8)
    with pytest.raises(ParameterError, match=r"^qd: expected shape \(9,\)"):
        lg.constraint_drift(Q1, QD1[:3], PARAMS)


def test_generalized_forces_are_eq_30():
    F = lg.generalized_forces(QD1, TAU1, PARAMS)
    want = np.concatenate([[0, 0, 0], -0.21 * QD1[3:5], TAU1 - 0.17 * QD1[5:]])
    np.testing.assert_allclose(F, want, rtol=0, atol=1e-15)
    for name, args in (("qd", (QD1[:4], TAU1)), ("tau", (QD1, TAU1[:3]))):
        with pytest.raises(ParameterError, match=rf"^{name}: expected shape"):
            lg.generalized_forces(*args, PARAMS)


def test_contact_normal_force_is_the_weight_plus_the_vertical_acceleration():
    qdd = np.linspace(-1.0, 1.3, 9)
    h = 1e-4

    def z(t):
        return _bob_z(Q1 + t * QD1 + 0.5 * t * t * qdd).sum()

    z_dd = (z(h) - 2 * z(0.0) + z(-h)) / (h * h)
    want = PARAMS.total_mass * PARAMS.g + PARAMS.m * z_dd
    assert lg.contact_normal_force(Q1, QD1, qdd, PARAMS) == pytest.approx(want, rel=1e-7)
    for name, args in (("qd", (Q1, QD1[:3], qdd)), ("qdd", (Q1, QD1, qdd[:3]))):
        with pytest.raises(ParameterError, match=rf"^{name}: expected shape"):
            lg.contact_normal_force(*args, PARAMS)


# -- __init__.py: constrained accelerations -------------------------------------------------------------
@pytest.mark.parametrize("method", lg.METHODS)
@pytest.mark.parametrize("variant", lg.VARIANTS)
def test_accelerations_solve_the_constrained_equations(method, variant):
    qdd, lam = lg.accelerations(Q1, QD1, TAU1, PARAMS, variant, method, return_multipliers=True)
    r1, r2 = _residual(Q1, QD1, qdd, lam, TAU1, variant=variant)
    assert np.max(np.abs(r1)) < 1e-10 and np.max(np.abs(r2)) < 1e-10
    assert np.array_equal(lg.accelerations(Q1, QD1, TAU1, PARAMS, variant, method), qdd)
    other = "elimination" if method == "kkt" else "kkt"
    np.testing.assert_allclose(
        lg.accelerations(Q1, QD1, TAU1, PARAMS, variant, other), qdd, rtol=0, atol=1e-10)


def test_accelerations_python_kkt_is_the_compiled_one(monkeypatch):
    fast = lg.accelerations(Q1, QD1, TAU1, PARAMS, return_multipliers=True)
    monkeypatch.setattr(compiled, "_CACHE", {})
    monkeypatch.setenv(native.SWITCH_ENV, "0")
    slow = lg.accelerations(Q1, QD1, TAU1, PARAMS, return_multipliers=True)
    assert np.array_equal(fast[0], slow[0]) and np.array_equal(fast[1], slow[1])


def test_accelerations_errors(monkeypatch):
    with pytest.raises(ParameterError, match=r"^method: unknown method 'lu'; known: kkt, "
                                             r"elimination$"):
        lg.accelerations(Q1, QD1, method="lu")
    q = Q1.copy()
    q[1] = math.pi
    with pytest.raises(SingularConfiguration, match=r"^q: theta = 3.14159 rad"):
        lg.accelerations(q, QD1)
    monkeypatch.setattr(lg, "_dgesv", lambda K, b, **kw: (K, None, b, 3))
    with pytest.raises(SingularConfiguration, match=r"^accelerations: singular system at theta = "
                                                    r"1.1 rad$"):
        lg.accelerations(Q1, QD1)

    def singular(*args, **kw):
        raise np.linalg.LinAlgError

    monkeypatch.setattr(lg, "_solve", singular)
    with pytest.raises(SingularConfiguration, match=r"^accelerations: singular system at theta = "
                                                    r"1.1 rad$"):
        lg.accelerations(Q1, QD1, method="elimination")


def _small_system(seed=5, rolling=True):
    rng = np.random.default_rng(seed)
    B = rng.normal(size=(9, 9))
    M = B @ B.T + 9 * np.eye(9)
    A = rng.normal(size=(2, 9))
    if rolling:  # the rolling rows have unit entries on x, y (what elimination relies on)
        A[:, 3:5] = np.eye(2)
    return (M, rng.normal(size=9), rng.normal(size=9), A, rng.normal(size=2),
            rng.normal(size=9))


@pytest.mark.parametrize("method, rolling", [("kkt", True), ("kkt", False),
                                             ("elimination", True)])
def test_solve_satisfies_the_kkt_system(method, rolling):
    M, V, G, A, Adq, F = _small_system(rolling=rolling)
    qdd, lam = lg._solve(M.ravel().tolist(), V, G, A.ravel().tolist(), Adq, F, method)
    np.testing.assert_allclose(M @ qdd + V + G - A.T @ lam, F, rtol=0, atol=1e-12)
    np.testing.assert_allclose(A @ qdd, -Adq, rtol=0, atol=1e-12)
    K = np.block([[M, -A.T], [A, np.zeros((2, 2))]])
    want = np.linalg.solve(K, np.concatenate([F - V - G, -Adq]))
    np.testing.assert_allclose(np.concatenate([qdd, lam]), want, rtol=0, atol=1e-12)


def test_solve_elimination_locked_holds_the_pendulums():
    M, V, G, A, Adq, F = _small_system(8)
    qdd, lam = lg._solve(M, V, G, A, Adq, F, "elimination", locked=True)
    assert np.array_equal(qdd[5:], np.zeros(4))
    r = M @ qdd + V + G - A.T @ lam - F
    np.testing.assert_allclose(r[:5], 0, rtol=0, atol=1e-12)  # rows 5-8: the holding torques
    np.testing.assert_allclose(A @ qdd, -Adq, rtol=0, atol=1e-12)
    # the same as the KKT system with the lock rows E qd = 0
    E = np.hstack([np.zeros((4, 5)), np.eye(4)])
    K = np.block([[M, -A.T, -E.T], [A, np.zeros((2, 6))], [E, np.zeros((4, 6))]])
    want = np.linalg.solve(K, np.concatenate([F - V - G, -Adq, np.zeros(4)]))
    np.testing.assert_allclose(qdd, want[:9], rtol=0, atol=1e-12)
    np.testing.assert_allclose(lam, want[9:11], rtol=0, atol=1e-12)


def test_kkt_solution_returns_the_first_eleven_entries():
    rng = np.random.default_rng(2)
    for n in (11, 15):
        K = rng.normal(size=(n, n)) + n * np.eye(n)
        b = rng.normal(size=n)
        want = np.linalg.solve(K, b)
        qdd, lam = lg._kkt_solution(np.asfortranarray(K.copy()), b.copy())
        np.testing.assert_allclose(qdd, want[:9], rtol=0, atol=1e-12)
        np.testing.assert_allclose(lam, want[9:11], rtol=0, atol=1e-12)
    with pytest.raises(np.linalg.LinAlgError):
        lg._kkt_solution(np.zeros((11, 11)), np.ones(11))


def test_project_velocity_is_the_m_orthogonal_projection():
    gen, P = lg._gen("corrected"), lg._ptuple(PARAMS)
    qd = QD1 + np.array([0, 0, 0, 0.3, -0.2, 0, 0, 0, 0])
    M, A = lg.mass_matrix(Q1, PARAMS), lg.constraint_matrix(Q1, PARAMS)
    out = lg._project_velocity(gen, Q1, qd, P)
    np.testing.assert_allclose(A @ out, 0, rtol=0, atol=1e-13)
    # M (qd - out) = A^T mu for some mu: the impulse is a constraint force
    mu = np.linalg.lstsq(A.T, M @ (qd - out), rcond=None)[0]
    np.testing.assert_allclose(A.T @ mu, M @ (qd - out), rtol=0, atol=1e-12)
    locked = lg._project_velocity(gen, Q1, qd, P, locked=True)
    assert np.array_equal(locked[5:], np.zeros(4))
    np.testing.assert_allclose(A @ locked, 0, rtol=0, atol=1e-13)
    mu = np.linalg.lstsq(A[:, :5].T, M[:5, :5] @ (qd[:5] - locked[:5]), rcond=None)[0]
    np.testing.assert_allclose(A[:, :5].T @ mu, M[:5, :5] @ (qd[:5] - locked[:5]), rtol=0,
                               atol=1e-12)
    assert not np.allclose(locked[:5], out[:5])


def test_initial_velocity_projects_or_refuses():
    gen, P = lg._gen("corrected"), lg._ptuple(PARAMS)
    qd, res, projected = lg._initial_velocity(gen, Q1, QD1, P, True)
    assert qd is QD1 and res < 1e-14 and projected is False
    off = QD1.copy()
    off[3] += 1e-9
    qd, res, projected = lg._initial_velocity(gen, Q1, off, P, True)
    assert projected is True and res == pytest.approx(1e-9, rel=1e-6)
    np.testing.assert_allclose(lg.constraint_matrix(Q1, PARAMS) @ qd, 0, atol=1e-15)
    assert np.array_equal(lg._initial_velocity(gen, Q1, off, P, True, locked=True)[0][5:],
                          np.zeros(4))
    tiny = QD1.copy()
    tiny[3] += 0.5e-12 * (1.0 + np.linalg.norm(QD1))  # within the relative 1e-12
    assert lg._initial_velocity(gen, Q1, tiny, P, True)[2] is False
    tiny[3] = QD1[3] + 1.1e-12 * (1.0 + np.linalg.norm(QD1))  # just past it
    assert lg._initial_velocity(gen, Q1, tiny, P, True)[2] is True
    with pytest.raises(ParameterError) as err:
        lg._initial_velocity(gen, Q1, off, P, False)
    assert str(err.value) == ("qd0: violates the rolling constraint, |A(q0) qd0| = 1.000e-09 "
                              "(pass project_velocity=True to project it)")


# -- __init__.py: integration and simulation options ----------------------------------------------------
def test_rk4_is_the_classical_step():
    """y0' = -y0 (one step multiplies by 1 - h + h^2/2 - h^3/6 + h^4/24), y1' = t^3 (Simpson's
    rule is exact for cubics), y2' = -2 t y0 (the stage times enter)."""
    def fun(t, y):
        return np.array([-y[0], t ** 3, -2.0 * t * y[0]])

    for t_end, dt, n in [(1.0, 0.3, 3), (0.6, 0.6, 1), (0.5, 2.0, 1), (1.0, 0.26, 4)]:
        ts, ys, nfev = lg._rk4(fun, np.array([1.0, 1.0, 0.0]), t_end, dt)
        h = t_end / n
        assert nfev == 4 * n and ys.shape == (n + 1, 3)
        np.testing.assert_allclose(ts, np.linspace(0.0, t_end, n + 1), rtol=0, atol=1e-15)
        step = 1 - h + h ** 2 / 2 - h ** 3 / 6 + h ** 4 / 24
        np.testing.assert_allclose(ys[:, 0], step ** np.arange(n + 1), rtol=1e-14, atol=0)
        np.testing.assert_allclose(ys[:, 1], 1 + ts ** 4 / 4, rtol=1e-14, atol=0)
    # y2 by hand for one step of h = 0.5 from (1, 1, 0): stages at t = 0, h/2, h/2, h
    h = 0.5
    k1 = np.array([-1.0, 0.0, 0.0])
    y2 = np.array([1.0, 1.0, 0.0]) + h / 2 * k1
    k2 = fun(h / 2, y2)
    y3 = np.array([1.0, 1.0, 0.0]) + h / 2 * k2
    k3 = fun(h / 2, y3)
    k4 = fun(h, np.array([1.0, 1.0, 0.0]) + h * k3)
    want = np.array([1.0, 1.0, 0.0]) + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(lg._rk4(fun, np.array([1.0, 1.0, 0.0]), h, h)[1][1], want,
                               rtol=1e-15, atol=1e-16)
    y0 = np.array([1.0, 1.0, 0.0])
    lg._rk4(fun, y0, 0.5, 0.1)
    assert np.array_equal(y0, [1.0, 1.0, 0.0])  # the start is copied


def test_rk4_stops_at_gimbal_lock():
    def fun(t, y):
        return np.array([0.0, -1.0])

    at_bound = np.array([0.0, math.asin(1e-3)])  # |sin theta| = 1e-3 exactly: not below it
    assert lg._rk4(lambda t, y: np.zeros(2), at_bound, 0.02, 0.01)[1].shape == (3, 2)
    with pytest.raises(SingularConfiguration) as err:
        lg._rk4(fun, np.array([0.0, 0.0305]), 1.0, 0.01)
    assert str(err.value) == ("simulate: gimbal lock at t = 0.03, theta = 0.0005 rad "
                              "(|sin theta| < 0.001)")


def test_sample_times():
    np.testing.assert_array_equal(lg._sample_times(None, 5, 2.0), [0.0, 0.5, 1.0, 1.5, 2.0])
    np.testing.assert_array_equal(lg._sample_times(None, np.int64(2), 1.0), [0.0, 1.0])
    t = lg._sample_times([0, 1, 2], 7, 2.0)
    assert t.dtype == float and t.tolist() == [0.0, 1.0, 2.0]
    assert lg._sample_times((0.5,), 7, 2.0).tolist() == [0.5]
    assert lg._sample_times([0.0, 2.0], 7, 2.0).tolist() == [0.0, 2.0]
    msg = "t_eval: must be a strictly increasing 1-D array in [0, t_end]"
    for bad in ([], [[0.0, 1.0]], [0.0, np.nan], [0.0, np.inf], [0.0, 1.0, 1.0], [1.0, 0.5],
                [-0.1, 1.0], [0.0, 2.1], [2.5], ["a"]):
        with pytest.raises((ParameterError, ValueError)) as err:
            lg._sample_times(bad, 7, 2.0)
        if err.type is ParameterError:
            assert str(err.value) == msg
    for bad in (1, 0, True, 2.0, "3", None):
        with pytest.raises(ParameterError) as err:
            lg._sample_times(None, bad, 1.0)
        assert str(err.value) == f"n_samples: {bad!r} must be an integer >= 2"


def test_settings_record_what_ran():
    tau = np.array([0.1, 0.2, 0.3, 0.4])
    s = lg._settings("DOP853", 1e-9, 1e-11, None, 2.0, "kkt", "corrected", PARAMS, tau,
                     np.array([0.0, 0.0, -9.81]), False)
    assert s == {"integrator": "DOP853", "rtol": 1e-9, "atol": 1e-11, "dt": None, "method": "kkt",
                 "variant": "corrected", "params": PARAMS.as_dict(), "tau": [0.1, 0.2, 0.3, 0.4],
                 "simulate_min_sin": 1e-3, "gimbal_lock_sin": 1e-6, "gravity": [0.0, 0.0, -9.81],
                 "lock": "none"}
    s = lg._settings("rk4", 1e-9, 1e-11, 0.3, 1.0, "elimination", "paper_literal", PARAMS, None,
                     np.array([0.5, 0.0, -9.0]), True)
    assert s["rtol"] is None and s["atol"] is None and s["dt"] == pytest.approx(1.0 / 3, abs=1e-15)
    assert s["tau"] == "callable" and s["lock"] == lg.LOCK_MECHANISM
    assert s["lock"] == "exact: KKT rows a_dot = 0 (multipliers = holding torques)"
    assert (s["method"], s["variant"], s["gravity"]) == ("elimination", "paper_literal",
                                                         [0.5, 0.0, -9.0])
    assert lg._settings("rk4", 1, 1, 2.0, 1.0, "kkt", "corrected", PARAMS, None,
                        np.zeros(3), False)["dt"] == 1.0  # one step at least


def test_meta_records_versions_cost_and_the_kkt_backend():
    import platform

    import scipy

    m = lg._meta(1.5, 42, 1e-3, True)
    assert m == {"numpy": np.__version__, "scipy": scipy.__version__,
                 "python": platform.python_version(), "wall_time_s": 1.5, "nfev": 42,
                 "initial_constraint_residual": 1e-3, "initial_velocity_projected": True}
    gen = lg._gen("corrected")
    assert lg._meta(0.0, 1, 0.0, False, gen)["kkt_backend"] == compiled.backend(gen)


def test_start_and_option_checks():
    q = Q1.copy()
    for dt in (None, 0.0, -0.1, 1.5, math.inf, math.nan):
        with pytest.raises(ParameterError) as err:
            lg._check_start("rk4", dt, 1.0, q)
        assert str(err.value) == f"dt: {dt!r} must be in (0, t_end] for integrator 'rk4'"
    lg._check_start("rk4", 1.0, 1.0, q)
    lg._check_start("DOP853", None, 1.0, q)
    q[1] = 5e-4
    with pytest.raises(SingularConfiguration) as err:
        lg._check_start("DOP853", None, 1.0, q)
    assert str(err.value) == ("q0: theta = 0.0005 rad is within |sin theta| < 0.001 of gimbal "
                              "lock of the z-x-z Euler angles")
    q[1] = math.asin(1e-3)  # |sin theta| = 1e-3 exactly: not below the bound
    assert abs(math.sin(q[1])) == 1e-3
    lg._check_start("DOP853", None, 1.0, q)
    with pytest.raises(ParameterError, match=r"^method: unknown method 'x'; known: kkt, "
                                             r"elimination$"):
        lg._check_simulate_options("x", "DOP853", 1e-9, 1e-9)
    with pytest.raises(ParameterError, match=r"^integrator: unknown integrator 'euler'; known: "
                                             r"DOP853, rk4$"):
        lg._check_simulate_options("kkt", "euler", 1e-9, 1e-9)
    for label, args in (("rtol", (0.0, 1e-9)), ("atol", (1e-9, -1.0)), ("rtol", ("1", 1e-9)),
                        ("atol", (1e-9, math.inf))):
        with pytest.raises(ParameterError) as err:
            lg._check_simulate_options("kkt", "rk4", *args)
        val = args[0] if label == "rtol" else args[1]
        assert str(err.value) == f"{label}: {val!r} must be a finite number > 0"
    lg._check_simulate_options("elimination", "rk4", 1, 1e-30)


def test_gravity_argument():
    g, p, h = lg._gravity(None, PARAMS)
    assert g.tolist() == [0.0, 0.0, -PARAMS.g] and p is PARAMS and h is None
    g, p, h = lg._gravity((0.0, 0.0, -PARAMS.g), PARAMS)
    assert g.tolist() == [0.0, 0.0, -PARAMS.g] and p is PARAMS and h is None
    g, p, h = lg._gravity([0, 0, -5.0], PARAMS)
    assert p.g == 5.0 and p.replace(g=PARAMS.g) == PARAMS and h is None
    for vec, want in (((1.5, 0.0, -9.0), [1.5, 0.0, 0.0]), ((0.0, -0.5, -9.0), [0.0, -0.5, 0.0]),
                      ((0.3, 0.4, -2.0), [0.3, 0.4, 0.0])):
        g, p, h = lg._gravity(vec, PARAMS)
        assert g.tolist() == list(vec) and p.g == -vec[2] and h.tolist() == want
    with pytest.raises(ParameterError, match=r"^gravity: gravity\[2\] = 1\.0 must be < 0"):
        lg._gravity((0.0, 0.0, 1.0), PARAMS)


def test_torque_argument():
    seen = []

    def tau(t, q, qd):
        seen.append((t, q, qd))
        q[0] = qd[0] = 99.0  # the caller's arrays are copies
        return [1, 2, 3, 4]

    q0, qd0 = Q1.copy(), QD1.copy()
    const, fn = lg._torque(tau, q0, qd0)
    assert const is None and fn is tau and seen[0][0] == 0.0 and isinstance(seen[0][0], float)
    assert np.array_equal(q0, Q1) and np.array_equal(qd0, QD1)
    np.testing.assert_array_equal(seen[0][1][1:], Q1[1:])
    np.testing.assert_array_equal(seen[0][2][1:], QD1[1:])
    for bad in (lambda t, q, qd: [1, 2, 3], lambda t, q, qd: [1, 2, 3, math.nan],
                lambda t, q, qd: [[1, 2, 3, 4]]):
        with pytest.raises(ParameterError, match=r"^tau: callable must return 4 finite numbers, "
                                                 r"got array\("):
            lg._torque(bad, q0, qd0)
    const, fn = lg._torque((1, 2, 3, 4), q0, qd0)
    assert fn is None and const.dtype == float and const.tolist() == [1.0, 2.0, 3.0, 4.0]
    with pytest.raises(ParameterError, match=r"^tau: expected shape \(4,\)"):
        lg._torque((1, 2), q0, qd0)


def test_solve_ivp_is_scipys_imported_on_first_use(monkeypatch):
    from scipy.integrate import solve_ivp

    monkeypatch.delitem(vars(lg), "solve_ivp", raising=False)
    assert lg.solve_ivp is solve_ivp and vars(lg)["solve_ivp"] is solve_ivp
    with pytest.raises(AttributeError, match=r"^module 'crossval.lagrangian' has no attribute "
                                             r"'nothing'$"):
        lg.nothing  # noqa: B018


class _Recorder:
    """scipy's solve_ivp, recording each call's arguments and result."""

    def __init__(self):
        from scipy.integrate import solve_ivp

        self.solve_ivp, self.calls, self.nfev = solve_ivp, [], []

    def __call__(self, *args, **kwargs):
        sol = self.solve_ivp(*args, **kwargs)
        self.calls.append((args, kwargs, sol))
        self.nfev.append(sol.nfev)
        return sol


def _line_problem(rate):
    """A stand-in problem: theta = y[1] moves at ``rate``, nothing else."""
    def rhs(t, y):
        dy = np.zeros_like(y)
        dy[1] = rate
        return dy
    return SimpleNamespace(rhs=rhs)


def test_dop853_options_and_the_gimbal_event(monkeypatch):
    rec = _Recorder()
    monkeypatch.setattr(lg, "solve_ivp", rec, raising=False)
    y0 = np.zeros(19)
    y0[1] = 0.5
    t_eval = np.linspace(0.0, 0.2, 5)
    ts, ys, nfev = lg._integrate_dop853(_line_problem(-1.0), y0, 0.2, t_eval, 1e-9, 1e-11)
    (args, kwargs, sol), = rec.calls
    assert args[1:] == ((0.0, 0.2),) + (y0,) or args[1] == (0.0, 0.2)
    assert kwargs["method"] == "DOP853" and kwargs["rtol"] == 1e-9 and kwargs["atol"] == 1e-11
    assert kwargs["t_eval"] is t_eval
    gimbal, = kwargs["events"]
    assert gimbal.terminal is True and gimbal.direction == -1
    y = np.zeros(19)
    y[1] = 0.25
    assert gimbal(0.0, y) == abs(math.sin(0.25)) - 1e-3
    np.testing.assert_allclose(ts, t_eval, rtol=0, atol=0)
    assert ys.shape == (5, 19) and nfev == sol.nfev
    np.testing.assert_allclose(ys[:, 1], 0.5 - t_eval, rtol=0, atol=1e-14)
    with pytest.raises(SingularConfiguration) as err:
        lg._integrate_dop853(_line_problem(-1.0), y0, 0.5, np.linspace(0, 0.5, 3), 1e-10, 1e-12)
    te = 0.5 - math.asin(1e-3)
    assert str(err.value) == (f"simulate: gimbal lock at t = {te:.6g}, theta = {math.asin(1e-3):.6g}"
                              " rad (|sin theta| < 0.001; z-x-z Euler angles)")


def test_dop853_failure_is_one_line(monkeypatch):
    def failed(*args, **kwargs):
        return SimpleNamespace(status=-1, message="Required step size is less than spacing",
                               t_events=[np.array([])], t=np.zeros(1), y=np.zeros((19, 1)),
                               nfev=3)

    monkeypatch.setattr(lg, "solve_ivp", failed, raising=False)
    with pytest.raises(CrossvalError) as err:
        lg._integrate_dop853(_line_problem(0.0), np.ones(19), 1.0, np.array([0.0, 1.0]), 1, 1)
    assert str(err.value) == ("simulate: integration failed (Required step size is less than "
                              "spacing)")


def test_lift_off_ends_at_the_first_sample_after_it(monkeypatch):
    """paper_free's normal force turns negative at t = 0.431 s (its scenario's description)."""
    rec = _Recorder()
    monkeypatch.setattr(lg, "solve_ivp", rec, raising=False)
    t = np.linspace(0.0, 0.6, 13)
    tr = lg.simulate("paper_free", t_end=0.6, t_eval=t, stop_at_lift_off=True)
    np.testing.assert_array_equal(tr.t, t[:10])
    assert tr.normal_force[-1] < 0 and np.all(tr.normal_force[:-1] > 0)
    (a1, k1, s1), (a2, k2, s2) = rec.calls
    gimbal, lift_off = k1["events"]
    assert lift_off.terminal is True and lift_off.direction == -1
    y0 = a1[2]
    q0, qd0 = y0[:9], y0[9:18]
    assert lift_off(0.0, y0) == pytest.approx(
        lg.contact_normal_force(q0, qd0, lg.accelerations(q0, qd0)), rel=1e-12)
    te = float(s1.t_events[1][0])
    assert 0.43 < te < 0.432
    assert a2[1] == (te, 0.45) or a2[1] == (te, float(t[9]))
    np.testing.assert_array_equal(a2[2], s1.y_events[1][0])
    assert k2["method"] == "DOP853" and k2["rtol"] == lg.DEFAULT_RTOL
    assert k2["atol"] == lg.DEFAULT_ATOL and k2["t_eval"].tolist() == [t[9]]
    assert tr.meta["nfev"] == rec.nfev[0] + rec.nfev[1]
    np.testing.assert_array_equal(tr.q[-1], s2.y[:9, -1])
    # without the stop, the same samples before the lift-off
    full = lg.simulate("paper_free", t_end=0.6, t_eval=t)
    np.testing.assert_array_equal(full.q[:9], tr.q[:9])


def test_lift_off_from_the_start_keeps_two_samples(monkeypatch):
    start = lg.simulate("paper_free", t_end=0.45, n_samples=2)
    q0, qd0 = start.q[-1], start.qd[-1]
    assert start.normal_force[-1] < 0
    rec = _Recorder()
    monkeypatch.setattr(lg, "solve_ivp", rec, raising=False)
    tr = lg.simulate((q0, qd0), t_end=0.5, t_eval=[0.0, 0.001, 0.002, 0.5], stop_at_lift_off=True)
    assert tr.t.tolist() == [0.0, 0.001]
    (args, kwargs, _), = rec.calls
    assert args[1] == (0.0, 0.001) and kwargs["t_eval"].tolist() == [0.0, 0.001]
    one = lg.simulate((q0, qd0), t_end=0.5, t_eval=[0.5], stop_at_lift_off=True)
    assert one.t.tolist() == [0.5]


# -- __init__.py: the problem classes ---------------------------------------------------------------------
def _problem(method="kkt", params=PARAMS, tau=TAU1, cls=None, **kw):
    gen, P = lg._gen("corrected"), lg._ptuple(params)
    const, fn = (None, tau) if callable(tau) else (np.asarray(tau, dtype=float), None)
    if cls is None:
        return lg._Problem(gen, P, params, method, const, fn)
    return cls(gen, P, params, method, const, fn, **kw)


@pytest.mark.parametrize("method", lg.METHODS)
def test_problem_rhs_is_qd_qdd_and_the_power(method):
    prob = _problem(method)
    y = np.concatenate([Q1, QD1, [7.0]])
    dy = prob.rhs(0.3, y)
    qdd = lg.accelerations(Q1, QD1, TAU1, PARAMS, method=method)
    assert dy.shape == (19,) and np.array_equal(dy[:9], QD1)
    np.testing.assert_allclose(dy[9:18], qdd, rtol=0, atol=1e-11)
    assert dy[18] == pytest.approx(TAU1 @ QD1[5:], rel=1e-15)
    qdd2, lam = prob.qdd(0.3, Q1, QD1, TAU1)
    r1, r2 = _residual(Q1, QD1, qdd2, lam, TAU1)
    assert np.max(np.abs(r1)) < 1e-10 and np.max(np.abs(r2)) < 1e-10
    assert prob._kkt is (compiled.compiled_kkt(prob.gen) if method == "kkt" else None)


def test_problem_python_kkt_and_callable_torque(monkeypatch):
    fast = _problem()
    monkeypatch.setattr(compiled, "_CACHE", {})
    monkeypatch.setenv(native.SWITCH_ENV, "0")
    seen = []

    def tau(t, q, qd):
        seen.append(t)
        return [list(TAU1)]  # any shape of 4 numbers

    slow = _problem(tau=tau)
    assert slow._kkt is None
    assert slow.tau(0.7, Q1, QD1).shape == (4,) and seen == [0.7]
    a, b = fast.qdd(0.0, Q1, QD1, TAU1), slow.qdd(0.0, Q1, QD1, slow.tau(0.0, Q1, QD1))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert fast.tau(0.0, Q1, QD1) is fast.tau_const


def test_problem_qdd_errors(monkeypatch):
    prob = _problem()

    def singular(K, b):
        raise np.linalg.LinAlgError

    monkeypatch.setattr(lg, "_kkt_solution", singular)
    with pytest.raises(SingularConfiguration) as err:
        prob.qdd(0.5, Q1, QD1, TAU1)
    assert str(err.value) == "simulate: singular mass matrix at t = 0.5, theta = 1.1 rad"
    monkeypatch.setattr(lg, "_kkt_solution", lambda K, b: (np.full(9, np.nan), np.zeros(2)))
    with pytest.raises(SingularConfiguration) as err:
        prob.qdd(0.5, Q1, QD1, TAU1)
    assert str(err.value) == "simulate: non-finite acceleration at t = 0.5, theta = 1.1 rad"
    monkeypatch.setattr(lg, "_kkt_solution", lambda K, b: (np.ones(9), np.zeros(2)))
    assert prob.qdd(0.5, Q1, QD1, TAU1)[0].tolist() == [1.0] * 9


def test_horizontal_gravity_is_the_force_of_its_potential():
    from crossval.foundations.conventions import euler_zxz_to_matrix
    from crossval.foundations.params import bob_positions

    h = np.array([0.7, -0.4, 0.0])
    prob = _problem(cls=lg._ExtendedProblem, locked=False, h=h)

    def U_h(q):
        p = PARAMS
        centre = np.array([q[3], q[4], p.R])
        bobs = (euler_zxz_to_matrix(q[0], q[1], q[2]) @ bob_positions(p, q[5:]).T).T + centre
        return -h @ (p.M * centre + p.m * bobs.sum(axis=0))

    Q, U = prob.horizontal_gravity(Q1)
    assert U == pytest.approx(U_h(Q1), rel=1e-13)
    np.testing.assert_allclose(Q, -_fd(U_h, Q1), rtol=0, atol=1e-8)


@pytest.mark.parametrize("locked", [False, True])
def test_extended_problem_solves_with_the_lock_rows_and_h(locked):
    h = np.array([0.7, -0.4, 0.0])
    tau = np.zeros(4) if locked else TAU1
    qd = QD1.copy()
    if locked:
        qd[5:] = 0.0
        qd = _on_manifold(Q1, qd)
    kkt = _problem(tau=tau, cls=lg._ExtendedProblem, locked=locked, h=h)
    elim = _problem("elimination", tau=tau, cls=lg._ExtendedProblem, locked=locked, h=h)
    qdd, lam = kkt.qdd(0.0, Q1, qd, tau)
    qdd2, lam2 = elim.qdd(0.0, Q1, qd, tau)
    np.testing.assert_allclose(qdd, qdd2, rtol=0, atol=1e-10)
    np.testing.assert_allclose(lam, lam2, rtol=0, atol=1e-10)
    Q = kkt.horizontal_gravity(Q1)[0]
    r1, r2 = _residual(Q1, qd, qdd, lam, tau)
    r1 -= Q
    np.testing.assert_allclose(r1[:5], 0, rtol=0, atol=1e-10)
    np.testing.assert_allclose(r2, 0, rtol=0, atol=1e-10)
    if locked:
        assert np.max(np.abs(qdd[5:])) < 1e-12
    else:
        np.testing.assert_allclose(r1[5:], 0, rtol=0, atol=1e-10)
    bare = _problem(tau=tau, cls=lg._ExtendedProblem, locked=locked, h=None)
    assert np.array_equal(bare._generalized_force(Q1, qd, tau),
                          lg.generalized_forces(qd, tau, PARAMS))
    np.testing.assert_allclose(elim._generalized_force(Q1, qd, tau),
                               lg.generalized_forces(qd, tau, PARAMS) + Q, rtol=0, atol=1e-15)
    if not locked:
        np.testing.assert_allclose(bare.qdd(0.0, Q1, qd, tau)[0],
                                   lg.accelerations(Q1, qd, tau, PARAMS), rtol=0, atol=1e-11)


# -- __init__.py: simulate ----------------------------------------------------------------------------------
def test_simulate_records_each_samples_quantities():
    tr = lg.simulate((Q1, QD1), t_end=0.2, tau=TAU1, params=PARAMS, n_samples=41)
    assert tr.source == "lagrangian" and tr.scenario == "custom" and tr.t.size == 41
    for k in (0, 17, 40):
        q, qd = tr.q[k], tr.qd[k]
        assert tr.energy[k] == pytest.approx(lg.energy(q, qd, PARAMS), rel=1e-14)
        A = lg.constraint_matrix(q, PARAMS)
        assert tr.constraint_residual[k] == pytest.approx(np.linalg.norm(A @ qd), abs=1e-15)
        qdd, lam = lg.accelerations(q, qd, TAU1, PARAMS, return_multipliers=True)
        assert tr.normal_force[k] == pytest.approx(
            lg.contact_normal_force(q, qd, qdd, PARAMS), rel=1e-10)
        np.testing.assert_allclose(tr.tangential_force[k], lam, rtol=1e-10, atol=1e-12)
    assert np.all(tr.height == PARAMS.R)
    power = tr.qd[:, 5:] @ TAU1
    work = np.concatenate([[0.0], np.cumsum((power[1:] + power[:-1]) / 2 * np.diff(tr.t))])
    np.testing.assert_allclose(tr.work, work, rtol=0, atol=1e-4 * np.max(np.abs(work)))
    assert tr.settings["tau"] == TAU1.tolist() and tr.settings["variant"] == "corrected"
    assert tr.settings["rtol"] == lg.DEFAULT_RTOL and tr.settings["atol"] == lg.DEFAULT_ATOL
    assert tr.meta["kkt_backend"] == compiled.backend(lg._gen("corrected"))
    assert 0.0 <= tr.meta["wall_time_s"] < 60.0 and tr.meta["nfev"] > 10
    assert tr.meta["initial_velocity_projected"] is False


def test_simulate_defaults_and_a_scaled_scenario():
    from crossval.foundations.scenarios import get_scenario, scaled_state

    p = PAPER.replace(R=1.3)
    tr = lg.simulate("paper_free", t_end=0.01, params=p)
    assert tr.t.size == 501 and tr.scenario == "paper_free"
    sc = get_scenario("paper_free")
    q0, qd0 = scaled_state(sc.q0, sc.qd0, 1.3)
    assert np.array_equal(tr.q[0], q0) and np.array_equal(tr.qd[0], qd0)
    assert not np.array_equal(qd0, sc.qd0) and np.all(tr.height == 1.3) and tr.settings["params"] == p.as_dict()


def test_simulate_callable_torque_and_elimination_and_paper_literal():
    const = lg.simulate((Q1, QD1), t_end=0.05, tau=TAU1, params=PARAMS, n_samples=3)
    call = lg.simulate((Q1, QD1), t_end=0.05, tau=lambda t, q, qd: TAU1, params=PARAMS,
                       n_samples=3)
    assert np.array_equal(const.q, call.q) and call.settings["tau"] == "callable"
    elim = lg.simulate((Q1, QD1), t_end=0.05, tau=TAU1, params=PARAMS, n_samples=3,
                       method="elimination")
    np.testing.assert_allclose(elim.q, const.q, rtol=0, atol=1e-10)
    assert elim.settings["method"] == "elimination" and "kkt_backend" not in elim.meta
    lit = lg.simulate((Q1, QD1), t_end=0.05, tau=TAU1, params=PARAMS, n_samples=3,
                      variant="paper_literal", rtol=1e-8, atol=1e-10)
    assert lit.settings["variant"] == "paper_literal" and lit.settings["rtol"] == 1e-8
    assert lit.settings["atol"] == 1e-10
    assert lit.energy[0] == pytest.approx(lg.energy(Q1, QD1, PARAMS, "paper_literal"), rel=1e-14)
    assert np.max(np.abs(lit.q - const.q)) > 1e-6


def test_simulate_rk4():
    tr = lg.simulate((Q1, QD1), t_end=0.1, tau=TAU1, params=PARAMS, integrator="rk4", dt=0.025)
    np.testing.assert_allclose(tr.t, [0.0, 0.025, 0.05, 0.075, 0.1], rtol=0, atol=1e-15)
    assert tr.meta["nfev"] == 16 and tr.settings["dt"] == 0.025 and tr.settings["rtol"] is None
    ref = lg.simulate((Q1, QD1), t_end=0.1, tau=TAU1, params=PARAMS, t_eval=tr.t)
    np.testing.assert_allclose(tr.q, ref.q, rtol=0, atol=1e-6)


def test_simulate_projects_or_refuses_the_initial_velocity():
    off = QD1 + np.array([0, 0, 0, 0.01, 0, 0, 0, 0, 0])
    tr = lg.simulate((Q1, off), t_end=0.01, n_samples=2, params=PARAMS)
    assert tr.meta["initial_velocity_projected"] is True
    assert tr.meta["initial_constraint_residual"] == pytest.approx(0.01, rel=1e-9)
    assert tr.constraint_residual[0] < 1e-14
    with pytest.raises(ParameterError, match=r"^qd0: violates the rolling constraint"):
        lg.simulate((Q1, off), t_end=0.01, n_samples=2, project_velocity=False)


def test_simulate_locked_holds_the_pendulums():
    kkt = lg.simulate("paper_free", t_end=0.1, n_samples=5, locked=True)
    elim = lg.simulate("paper_free", t_end=0.1, n_samples=5, locked=True, method="elimination")
    q0 = kkt.q[0]
    assert np.max(np.abs(kkt.q[:, 5:] - q0[5:])) < 1e-12
    np.testing.assert_allclose(elim.q, kkt.q, rtol=0, atol=1e-9)
    assert kkt.settings["lock"] == lg.LOCK_MECHANISM
    free = lg.simulate("paper_free", t_end=0.1, n_samples=5)
    assert np.max(np.abs(free.q[:, 5:] - q0[5:])) > 1e-4 and free.settings["lock"] == "none"


def test_simulate_with_tilted_gravity():
    q0 = Q1.copy()
    tr = lg.simulate((q0, np.zeros(9)), t_end=0.3, n_samples=4, gravity=(1.2, -0.8, -9.0))
    assert tr.settings["gravity"] == [1.2, -0.8, -9.0]
    assert np.ptp(tr.energy) < 1e-8  # E includes U_h
    assert tr.q[-1, 3] > q0[3] + 1e-3 and tr.q[-1, 4] < q0[4] - 1e-3  # rolls along h
    prob = lg._ExtendedProblem(lg._gen("corrected"), lg._ptuple(PAPER.replace(g=9.0)),
                               PAPER.replace(g=9.0), "kkt", np.zeros(4), None, False,
                               np.array([1.2, -0.8, 0.0]))
    U_h = prob.horizontal_gravity(tr.q[2])[1]
    assert tr.energy[2] == pytest.approx(lg.energy(tr.q[2], tr.qd[2], PAPER.replace(g=9.0)) + U_h,
                                         rel=1e-12)
    assert tr.normal_force[0] == pytest.approx(
        lg.contact_normal_force(q0, np.zeros(9), prob.qdd(0.0, q0, np.zeros(9), np.zeros(4))[0],
                                PAPER.replace(g=9.0)), rel=1e-12)
    vertical = lg.simulate((q0, np.zeros(9)), t_end=0.3, n_samples=4, gravity=(0.0, 0.0, -5.0))
    same = lg.simulate((q0, np.zeros(9)), t_end=0.3, n_samples=4, params=PAPER.replace(g=5.0))
    assert np.array_equal(vertical.q, same.q) and np.array_equal(vertical.energy, same.energy)


def test_every_term_function_names_its_bad_argument():
    bad9, bad4 = np.zeros(8), np.zeros(3)
    calls = {
        "q": [lambda: lg.mass_matrix(bad9), lambda: lg.coriolis(bad9, QD1),
              lambda: lg.gravity(bad9), lambda: lg.constraint_matrix(bad9),
              lambda: lg.constraint_drift(bad9, QD1), lambda: lg.kinetic_energy(bad9, QD1),
              lambda: lg.potential_energy(bad9), lambda: lg.energy(bad9, QD1),
              lambda: lg.contact_normal_force(bad9, QD1, QD1), lambda: lg.accelerations(bad9, QD1)],
        "qd": [lambda: lg.coriolis(Q1, bad9), lambda: lg.constraint_drift(Q1, bad9),
               lambda: lg.kinetic_energy(Q1, bad9), lambda: lg.energy(Q1, bad9),
               lambda: lg.generalized_forces(bad9, TAU1), lambda: lg.accelerations(Q1, bad9),
               lambda: lg.contact_normal_force(Q1, bad9, QD1)],
        "qdd": [lambda: lg.contact_normal_force(Q1, QD1, bad9)],
        "tau": [lambda: lg.generalized_forces(QD1, bad4), lambda: lg.accelerations(Q1, QD1, bad4)],
    }
    for name, fns in calls.items():
        for fn in fns:
            with pytest.raises(ParameterError) as err:
                fn()
            assert str(err.value).startswith(f"{name}: expected shape ("), str(err.value)
    for fn in (lg.mass_matrix, lg.kinetic_energy, lg.energy, lg.coriolis):
        with pytest.raises(ParameterError, match=r"^variant: unknown variant 'x'"):
            fn(*([Q1] if fn is lg.mass_matrix else [Q1, QD1]), PARAMS, "x")


def test_term_functions_default_to_the_paper_robot_and_the_corrected_variant():
    assert lg.kinetic_energy(Q1, QD1) == lg.kinetic_energy(Q1, QD1, PAPER, "corrected")
    assert lg.energy(Q1, QD1) == lg.energy(Q1, QD1, PAPER, "corrected")
    assert np.array_equal(lg.coriolis(Q1, QD1), lg.coriolis(Q1, QD1, PAPER, "corrected"))
    assert np.array_equal(lg.mass_matrix(Q1), lg.mass_matrix(Q1, PAPER, "corrected"))
    assert lg.energy(Q1, QD1, PAPER, "paper_literal") != lg.energy(Q1, QD1)
    assert np.array_equal(lg.accelerations(Q1, QD1), lg.accelerations(Q1, QD1, np.zeros(4), PAPER,
                                                                      "corrected", "kkt"))


@pytest.mark.parametrize("b_roll, b_motor", [(0.3, 0.0), (0.0, 0.4)])
def test_problem_applies_each_damping_alone(b_roll, b_motor):
    p = PAPER.replace(b_roll=b_roll, b_motor=b_motor)
    qd = QD1.copy()
    qd[3] += 0.2  # off the manifold is fine for the accelerations
    for cls in (None, lg._ExtendedProblem):
        kw = {} if cls is None else {"locked": False, "h": None}
        prob = _problem(params=p, cls=cls, **kw)
        np.testing.assert_allclose(prob.qdd(0.0, Q1, qd, TAU1)[0],
                                   lg.accelerations(Q1, qd, TAU1, p), rtol=0, atol=1e-11)


def test_problem_rhs_with_a_time_and_state_dependent_torque(monkeypatch):
    def tau(t, q, qd):
        return TAU1 * (1.0 + t) + 0.1 * q[5:] + 0.2 * qd[5:]

    prob = _problem(tau=tau)
    y = np.concatenate([Q1, QD1, [0.0]])
    t = 0.4
    want_tau = tau(t, Q1, QD1)
    assert prob.tau(t, Q1, QD1).dtype == float
    np.testing.assert_array_equal(prob.tau(t, Q1, QD1), want_tau)
    dy = prob.rhs(t, y)
    np.testing.assert_allclose(dy[9:18], lg.accelerations(Q1, QD1, want_tau, PARAMS), rtol=0,
                               atol=1e-11)
    assert dy[18] == pytest.approx(want_tau @ QD1[5:], rel=1e-15)
    int_prob = _problem(tau=lambda t, q, qd: [1, 2, 3, 4])
    assert int_prob.tau(0.0, Q1, QD1).dtype == float

    def singular(K, b):
        raise np.linalg.LinAlgError

    monkeypatch.setattr(lg, "_kkt_solution", singular)
    with pytest.raises(SingularConfiguration, match=r"^simulate: singular mass matrix at t = 0.4, "):
        prob.rhs(t, y)


def test_simulate_samples_a_time_dependent_torque_at_each_sample():
    def tau(t, q, qd):
        return TAU1 * (1.0 + 10.0 * t) + 0.3 * np.sin(q[5:]) + 0.2 * qd[5:]

    tr = lg.simulate((Q1, QD1), t_end=0.1, tau=tau, params=PARAMS, n_samples=3)
    k = 2
    qdd, lam = lg.accelerations(tr.q[k], tr.qd[k], tau(tr.t[k], tr.q[k], tr.qd[k]), PARAMS,
                                return_multipliers=True)
    assert tr.normal_force[k] == pytest.approx(
        lg.contact_normal_force(tr.q[k], tr.qd[k], qdd, PARAMS), rel=1e-10)
    np.testing.assert_allclose(tr.tangential_force[k], lam, rtol=1e-10, atol=1e-12)


def test_lift_off_event_is_the_normal_force_with_the_torque_of_that_instant(monkeypatch):
    p = PAPER.replace(m=0.3, g=9.5)

    def tau(t, q, qd):
        return TAU1 * (1.0 + 5.0 * t) + 0.3 * np.sin(q[5:]) + 0.2 * qd[5:]

    rec = _Recorder()
    monkeypatch.setattr(lg, "solve_ivp", rec, raising=False)
    lg.simulate((Q1, QD1), t_end=0.02, tau=tau, params=p, n_samples=2, stop_at_lift_off=True)
    lift_off = rec.calls[0][1]["events"][1]
    y = np.concatenate([Q1 + 0.01, QD1 - 0.02, [0.0]])
    q, qd = y[:9], y[9:18]
    qdd = lg.accelerations(q, qd, tau(0.3, q, qd), p)
    assert lift_off(0.3, y) == pytest.approx(lg.contact_normal_force(q, qd, qdd, p), rel=1e-10)


def test_lift_off_just_ahead_is_not_a_start_off_the_ground(monkeypatch):
    """From a state with 0 < N < 1 (paper_free shortly before its lift-off) the run goes on to
    the event and one sample after it."""
    before = lg.simulate("paper_free", t_eval=[0.0, 0.4288], t_end=0.5)
    q0, qd0 = before.q[-1], before.qd[-1]
    assert 0.0 < before.normal_force[-1] < 1.0
    tr = lg.simulate((q0, qd0), t_end=0.5, t_eval=[0.0, 1e-4, 0.01], stop_at_lift_off=True)
    assert tr.t.tolist() == [0.0, 1e-4, 0.01] and tr.normal_force[-1] < 0

    def later_torque(t, q, qd):  # none until 0.5 s, then one that would pull it off (N < 0)
        return np.zeros(4) if t < 0.5 else 20.0 * np.array([1.0, -1.0, -1.0, -1.0])

    same = lg.simulate((q0, qd0), t_end=0.5, t_eval=[0.0, 1e-4, 0.01], tau=later_torque,
                       stop_at_lift_off=True)  # the start is judged with the torque at t = 0
    assert same.t.tolist() == [0.0, 1e-4, 0.01]
    start = lg.simulate("paper_free", t_end=0.45, n_samples=2)
    rec = _Recorder()
    monkeypatch.setattr(lg, "solve_ivp", rec, raising=False)
    two = lg.simulate((start.q[-1], start.qd[-1]), t_end=0.5, t_eval=[0.0, 0.001],
                      stop_at_lift_off=True)
    assert two.t.tolist() == [0.0, 0.001] and rec.calls[0][0][1] == (0.0, 0.001)


# -- the derivatives' compiled terms, built in the test (not taken from a cache) ---------------------
def test_compiled_derivative_terms_built_anew_are_the_generated_python_terms():
    """_CompiledTerms built here (mutmut's fork parent may hold a filled cache): at random
    states of the paper robot its (1199,) output equals the generated Python's flattened terms
    to rounding, a fresh array per call, and inputs are not kept between calls."""
    from crossval.lagrangian import derivatives as dv

    dgen = dv._DGEN["corrected"]
    ct = dv._CompiledTerms(dgen)
    rng = np.random.default_rng(7)
    P = lg._ptuple(PAPER)
    outs = []
    for _ in range(3):
        q, qd = rng.uniform(-1.0, 1.0, 9), rng.uniform(-2.0, 2.0, 9)
        q[1] = rng.uniform(0.3, 2.8)  # away from gimbal lock
        ref = np.array([v for part in dgen.terms(q.tolist(), qd.tolist(), P) for v in part])
        got = ct(q, qd, P)
        assert got.shape == (1199,) == ref.shape
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
        outs.append(got)
    assert not np.shares_memory(outs[0], outs[1])
    assert not np.array_equal(outs[0], outs[1])


def test_compiled_derivative_terms_refuse_a_terms_function_of_another_size(tmp_path):
    from crossval.lagrangian import derivatives as dv

    mod = _module(tmp_path, "def terms(q, qd, P):\n"
                  "    " + ", ".join(_NAMES[:9]) + " = q\n"
                  "    return ((phi, theta),)\n", name="unit_fake_terms")
    fake = SimpleNamespace(terms=mod.terms, VARIANT="unit_fake")
    with pytest.raises(NativeUnavailable) as err:
        dv._CompiledTerms(fake)
    assert str(err.value) == "lagrangian derivatives: terms returns 2 numbers, not 1199"
