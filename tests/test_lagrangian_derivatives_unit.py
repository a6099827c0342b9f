"""Fast unit tests of crossval/lagrangian/derivatives.py against expectations computed here.

* Central finite differences (step H = 1e-6 in every coordinate: truncation ~H^2 |f'''|, rounding
  ~eps |f| / H, both far below the bound FD_TOL) of the model's own M, V + G, A and Adot qd
  (``crossval.lagrangian.mass_matrix`` etc., not the derivative file), with the KKT system
  K z = [F - h; -c (; 0)], K = [[M, -A^T (, -E^T)], [A, 0 (, 0)] (, [E, 0, 0])] and
  F = (0, 0, 0, -b_roll xd, -b_roll yd, tau - b_motor a_dot) written out and solved by numpy
  here: dM/dq, dh/dq, dh/dqd, qdd, the multipliers and all their Jacobians, free and
  constrained, on a damped robot other than the default one and on the other variant.
* Hand-built matrices with known eigenvalues (rotation blocks [[0, w], [-w, 0]]: +-i w) for the
  oscillation frequencies and eigenvalues, with ties, an eigenvalue at the floor and a
  single-precision input.
* Which backend evaluates the terms: a stand-in compiled function in the module's cache counts
  its calls, so a path that silently falls back to the Python terms (or uses the compiled ones
  when asked not to) is seen.
* Every documented bad input's one-line message.
"""

from __future__ import annotations

import ctypes
import math
import shutil

import numpy as np
import pytest
from scipy.linalg import block_diag

from crossval import lagrangian as L
from crossval.errors import ParameterError, SingularConfiguration
from crossval.foundations import native
from crossval.foundations.params import PAPER, PROTOTYPE
from crossval.lagrangian import compiled
from crossval.lagrangian import derivatives as D

H = 1e-6  #: central-difference step
FD_TOL = 1e-6  #: relative to the block's largest entry; measured errors are ~1e-9
DAMPED = PROTOTYPE.replace(b_roll=0.3, b_motor=0.05)
E_LOCK = np.hstack([np.zeros((4, 5)), np.eye(4)])


def _state(seed: int = 3, locked: bool = False):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-math.pi, math.pi, 9)
    q[1] = rng.uniform(0.5, 2.6)
    q[3:5] = rng.normal(size=2)
    qd = rng.normal(size=9)
    qd[3] += 1.0  # xd != yd: each rolling damping term is seen
    if locked:
        qd[5:] = 0.0
    return q, qd, rng.normal(size=4)


def _fd(fn, x):
    """Central differences: column l is (fn(x + H e_l) - fn(x - H e_l)) / (2 H)."""
    x = np.asarray(x, dtype=float)
    cols = [(np.asarray(fn(x + H * e)) - np.asarray(fn(x - H * e))) / (2 * H) for e in np.eye(x.size)]
    return np.stack(cols, axis=-1)


def _close(got, ref, tol=FD_TOL):
    got, ref = np.asarray(got), np.asarray(ref)
    assert got.shape == ref.shape, (got.shape, ref.shape)
    scale = max(float(np.max(np.abs(ref))), 1e-300)
    assert float(np.max(np.abs(got - ref))) <= tol * scale, float(np.max(np.abs(got - ref))) / scale


def _forces(qd, tau, p):
    F = np.zeros(9)
    F[3:5] = -p.b_roll * np.asarray(qd)[3:5]
    F[5:] = np.asarray(tau) - p.b_motor * np.asarray(qd)[5:]
    return F


def _bias(q, qd, p, variant):
    return L.coriolis(q, qd, p, variant) + L.gravity(q, p)


def _z(q, qd, tau, p=DAMPED, variant="paper_literal", locked=False):
    """[qdd; lambda (; mu)] of the KKT system assembled and solved here."""
    M, A = L.mass_matrix(q, p, variant), L.constraint_matrix(q, p)
    n = 15 if locked else 11
    K = np.zeros((n, n))
    K[:9, :9], K[:9, 9:11], K[9:11, :9] = M, -A.T, A
    if locked:
        K[:9, 11:], K[11:, :9] = -E_LOCK.T, E_LOCK
    b = np.zeros(n)
    b[:9] = _forces(qd, tau, p) - _bias(q, qd, p, variant)
    b[9:11] = -L.constraint_drift(q, qd, p)
    return np.linalg.solve(K, b)


def _free_qdd(q, qd, tau, p=DAMPED, variant="paper_literal"):
    return np.linalg.solve(L.mass_matrix(q, p, variant), _forces(qd, tau, p) - _bias(q, qd, p, variant))


# -- the terms' derivatives ------------------------------------------------------------------
@pytest.mark.parametrize("args", [(), (PROTOTYPE, "paper_literal")], ids=["default", "prototype"])
def test_mass_matrix_derivative_is_the_difference_quotient_of_the_mass_matrix(args):
    q, _, _ = _state(1)
    p, variant = args or (PAPER, "corrected")
    ref = _fd(lambda x: L.mass_matrix(x, p, variant), q)  # [k, j, l] = dM_kj / dq_l
    _close(D.mass_matrix_derivative(q, *args), ref)


@pytest.mark.parametrize("args", [(), (PROTOTYPE, "paper_literal")], ids=["default", "prototype"])
def test_bias_derivatives_are_the_difference_quotients_of_v_plus_g(args):
    q, qd, _ = _state(2)
    p, variant = args or (PAPER, "corrected")
    dh_dq, dh_dqd = D.bias_derivatives(q, qd, *args)
    _close(dh_dq, _fd(lambda x: _bias(x, qd, p, variant), q))
    _close(dh_dqd, _fd(lambda x: _bias(q, x, p, variant), qd))


# -- the constrained and free accelerations and their Jacobians ------------------------------
@pytest.mark.parametrize("locked", [False, True], ids=["rolling", "locked"])
def test_multipliers_and_their_jacobians_are_the_kkt_solution_here(locked):
    """qdd and the multipliers (lambda, then mu when locked, with K's -A^T and -E^T columns)
    equal the KKT solution assembled here; their Jacobians in q, qd and tau its differences."""
    q, qd, tau = _state(4, locked)
    d = D.acceleration_derivatives(q, qd, tau, DAMPED, "paper_literal", locked=locked)
    z = _z(q, qd, tau, locked=locked)
    n = z.size - 9
    _close(d.qdd, z[:9], 1e-12)
    _close(d.multipliers, z[9:], 1e-12)
    _close(d.dmult_dq, _fd(lambda x: _z(x, qd, tau, locked=locked)[9:], q))
    _close(d.dmult_dqd, _fd(lambda x: _z(q, x, tau, locked=locked)[9:], qd))
    _close(d.dmult_dtau, _fd(lambda x: _z(q, qd, x, locked=locked)[9:], tau))
    assert d.dmult_dq.shape == d.dmult_dqd.shape == (n, 9) and d.dmult_dtau.shape == (n, 4)
    if locked:  # the holding torques: M qdd + h - F - A^T lambda on a1..a4, with a_dot = 0
        M, A = L.mass_matrix(q, DAMPED, "paper_literal"), L.constraint_matrix(q, DAMPED)
        hold = M @ d.qdd + _bias(q, qd, DAMPED, "paper_literal") - _forces(qd, tau, DAMPED) \
            - A.T @ d.multipliers[:2]
        _close(d.multipliers[2:], hold[5:], 1e-10)
        assert np.max(np.abs(hold[:5])) <= 1e-10 * np.max(np.abs(hold))


def test_acceleration_derivatives_default_to_the_rolling_robot():
    q, qd, tau = _state(5)
    d = D.acceleration_derivatives(q, qd, tau, DAMPED, "paper_literal")
    z = _z(q, qd, tau)
    _close(d.qdd, z[:9], 1e-12)
    assert d.multipliers.shape == (2,)
    _close(d.dqdd_dq, _fd(lambda x: _z(x, qd, tau)[:9], q))


def test_constrained_solve_and_derivatives_called_directly():
    """constrained_solve (rolling by default) gives the KKT solution here; constrained_derivatives
    (rolling by default) from its factors and this model's D_q, D_qd and constraint terms gives
    the differences of qdd and lambda."""
    q, qd, tau = _state(6)
    t = D.terms(q, qd, DAMPED, "paper_literal")
    lu, z = D.constrained_solve(t.M, t.h, t.A, t.c, _forces(qd, tau, DAMPED))
    _close(z, _z(q, qd, tau), 1e-12)
    D_q = np.einsum("kjl,j->kl", t.dM, z[:9]) + t.dh_dq
    d = D.constrained_derivatives(lu, z, D_q, t.dh_dqd, t.dA, t.dc_dq, t.dc_dqd, DAMPED)
    _close(d.dqdd_dq, _fd(lambda x: _z(x, qd, tau)[:9], q))
    _close(d.dqdd_dqd, _fd(lambda x: _z(q, x, tau)[:9], qd))
    _close(d.dqdd_dtau, _fd(lambda x: _z(q, qd, x)[:9], tau))
    _close(d.dmult_dq, _fd(lambda x: _z(x, qd, tau)[9:], q))
    _close(d.multipliers, z[9:], 0.0)


def test_constrained_solve_forms_f_minus_h_in_double_precision():
    """Single-precision F and h are subtracted in double: z is the double solve of the same
    (exactly widened) numbers, not one of F - h rounded to single precision (~1e-7 off)."""
    q, qd, tau = _state(7)
    M, A = L.mass_matrix(q), L.constraint_matrix(q)
    h32 = _bias(q, qd, PAPER, "corrected").astype(np.float32)
    F32 = _forces(qd, tau, DAMPED).astype(np.float32)
    c = L.constraint_drift(q, qd)
    _, z = D.constrained_solve(M, h32, A, c, F32)
    K = np.block([[M, -A.T], [A, np.zeros((2, 2))]])
    ref = np.linalg.solve(K, np.concatenate([F32.astype(float) - h32.astype(float), -c]))
    _close(z, ref, 1e-13)


def test_a_singular_kkt_system_is_named():
    with pytest.raises(SingularConfiguration) as err:
        D.constrained_solve(np.zeros((9, 9)), np.zeros(9), np.zeros((2, 9)), np.zeros(2), np.zeros(9))
    assert str(err.value) == "acceleration derivatives: singular KKT system"


def test_linearization_defaults_to_the_rolling_robot_and_keeps_the_variant():
    q, qd, tau = _state(8)
    A_x, B_x = D.linearization(q, qd, tau, DAMPED, "paper_literal")
    assert np.array_equal(A_x[:9, :9], np.zeros((9, 9))) and np.array_equal(A_x[:9, 9:], np.eye(9))
    _close(A_x[9:, :9], _fd(lambda x: _z(x, qd, tau)[:9], q))
    _close(A_x[9:, 9:], _fd(lambda x: _z(q, x, tau)[:9], qd))
    _close(B_x[9:], _fd(lambda x: _z(q, qd, x)[:9], tau))


def test_free_dynamics_and_their_jacobians_on_a_damped_robot():
    """qdd = M^-1 (F - h) with F's damping written out here, its differences, and no multipliers
    (empty arrays of the documented shapes)."""
    q, qd, tau = _state(9)
    f = D.free_acceleration_derivatives(q, qd, tau, DAMPED, "paper_literal")
    _close(f.qdd, _free_qdd(q, qd, tau), 1e-12)
    _close(f.dqdd_dq, _fd(lambda x: _free_qdd(x, qd, tau), q))
    _close(f.dqdd_dqd, _fd(lambda x: _free_qdd(q, x, tau), qd))
    _close(f.dqdd_dtau, _fd(lambda x: _free_qdd(q, qd, x), tau))
    assert isinstance(f.multipliers, np.ndarray) and f.multipliers.shape == (0,)
    for name, shape in (("dmult_dq", (0, 9)), ("dmult_dqd", (0, 9)), ("dmult_dtau", (0, 4))):
        got = getattr(f, name)
        assert isinstance(got, np.ndarray) and got.shape == shape, name


# -- the backend -------------------------------------------------------------------------------
class _Stand_in:
    """A compiled terms function that evaluates the generated Python and counts its calls."""

    def __init__(self, variant):
        self.dgen, self.calls = D._DGEN[variant], 0

    def __call__(self, q, qd, P):
        self.calls += 1
        return np.array([v for part in self.dgen.terms(list(q), list(qd), P) for v in part])


def test_the_compiled_terms_are_used_unless_declined(monkeypatch):
    spy = _Stand_in("corrected")
    monkeypatch.setattr(D, "_CACHE", {"corrected": spy})
    q, qd, tau = _state(10)
    D.terms(q, qd)
    assert spy.calls == 1
    D.terms(q, qd, compiled=False)
    assert spy.calls == 1
    D.acceleration_derivatives(q, qd, tau)
    assert spy.calls == 2
    D.free_acceleration_derivatives(q, qd, tau)
    assert spy.calls == 3
    assert D.backend() == "compiled C (gcc -O2 -ffp-contract=off)"


def test_without_compiled_terms_every_path_uses_the_python_terms(monkeypatch):
    monkeypatch.setattr(D, "_CACHE", {"paper_literal": "python (no compiler here)"})
    q, qd, tau = _state(11)
    assert D.backend("paper_literal") == "python (no compiler here)"
    f = D.free_acceleration_derivatives(q, qd, tau, DAMPED, "paper_literal")
    _close(f.qdd, _free_qdd(q, qd, tau), 1e-12)
    d = D.acceleration_derivatives(q, qd, tau, DAMPED, "paper_literal")
    _close(d.qdd, _z(q, qd, tau)[:9], 1e-12)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc")
def test_an_empty_cache_builds_the_compiled_terms(monkeypatch):
    """Built once, as the library lagrangian_<variant>_derivatives, and called as the C function
    its source declares: void terms(const double *q, *qd, *P, double *out), four pointers (a
    wrong declaration passes 32-bit ints or misreads the result: checked before any call)."""
    monkeypatch.setattr(D, "_CACHE", {})
    monkeypatch.setattr(native, "_LOADED", {})
    monkeypatch.delenv(native.SWITCH_ENV, raising=False)
    got = D._compiled("paper_literal")
    assert isinstance(got, D._CompiledTerms) and D._CACHE["paper_literal"] is got
    assert D._compiled("paper_literal") is got
    assert [p.name for p in native._LOADED] == ["lagrangian_paper_literal_derivatives.so"]
    source, _ = compiled._c_source(D._DGEN["paper_literal"].terms)
    assert "\nvoid terms(const double *q, const double *qd, const double *P, double *out) {" in source
    assert got._fn.restype is None and tuple(got._fn.argtypes) == (ctypes.c_void_p,) * 4


# -- oscillation frequencies and eigenvalues of hand-built matrices ----------------------------
def _rotations(ws, *extra):
    """Block diagonal of [[0, w], [-w, 0]] (eigenvalues +-i w) and the given 1x1 blocks."""
    return block_diag(*[np.array([[0.0, w], [-w, 0.0]]) for w in ws], *[np.array([[x]]) for x in extra])


WS = [3.0, 2.0, 1.0, 3.0, 2.0, 0.5, 3.0, 2.0, 1.0]


def _same(got, ref):
    """Equal in order to rounding (LAPACK's 2x2 standardization rounds w by an ulp or two)."""
    ref = np.asarray(ref)
    assert got.shape == ref.shape and np.max(np.abs(got - ref)) <= 1e-14 * np.max(np.abs(ref)), got


def test_oscillation_frequencies_are_the_imaginary_parts_above_the_floor():
    A_x = _rotations(WS, -5.0, 0.0)
    _same(D.oscillation_frequencies(A_x, 0.25), [0.5, 1.0, 1.0, 2.0, 2.0, 2.0, 3.0, 3.0, 3.0])
    assert D.oscillation_eigenvalues(A_x, 0.25)[2:4].tolist() == [1j, -1j]  # w = 1 exactly
    _same(D.oscillation_frequencies(A_x, 1.0), [2.0, 2.0, 2.0, 3.0, 3.0, 3.0])  # strict
    _same(D.oscillation_frequencies(A_x.tolist(), 2.5), [3.0, 3.0, 3.0])


def test_oscillation_eigenvalues_sorted_by_modulus_with_pairs_kept_together():
    """|lambda| > floor, ascending, ties in LAPACK's order (each conjugate pair with the positive
    imaginary part first), the real one last."""
    A_x = _rotations(WS, -5.0, 0.0)
    pairs = [1j * w * s for w in (2.0, 2.0, 2.0, 3.0, 3.0, 3.0) for s in (1, -1)]
    _same(D.oscillation_eigenvalues(A_x, 1.0), pairs + [-5.0])  # |lambda| = 1 is not above 1
    got = D.oscillation_eigenvalues(A_x.tolist(), 0.25)
    _same(got, [0.5j, -0.5j, 1j, -1j, 1j, -1j] + pairs + [-5.0])


def test_oscillation_of_a_single_precision_matrix_is_computed_in_double():
    A32 = _rotations([math.sqrt(2.0)]).astype(np.float32)  # +-i sqrt(2) to single precision
    w = float(np.float32(math.sqrt(2.0)))
    f = D.oscillation_frequencies(A32, 0.1)
    assert f.dtype == np.float64 and abs(f[0] - w) <= 1e-14 * w  # single precision: ~1e-8
    lam = D.oscillation_eigenvalues(A32, 0.1)
    assert lam.dtype == np.complex128 and np.max(np.abs(lam - [1j * w, -1j * w])) <= 1e-14 * w


# -- bad input ---------------------------------------------------------------------------------
def _bad(name: str):
    q, qd, tau = _state(12)
    if name == "q":
        return q[:8], qd, tau
    if name == "qd":
        return q, qd[:8], tau
    return q, qd, tau[:3]


CALLS = {"terms": lambda q, qd, tau: D.terms(q, qd),
         "acceleration_derivatives": D.acceleration_derivatives,
         "free_acceleration_derivatives": D.free_acceleration_derivatives}


@pytest.mark.parametrize("fn,name", [(f, n) for f in CALLS for n in ("q", "qd", "tau")
                                     if not (f == "terms" and n == "tau")])
def test_a_wrong_length_is_named(fn, name):
    n = 4 if name == "tau" else 9
    with pytest.raises(ParameterError) as err:
        CALLS[fn](*_bad(name))
    assert str(err.value).startswith(f"{name}: expected shape ({n},), got shape ({n - 1},)")


@pytest.mark.parametrize("fn", list(CALLS))
def test_gimbal_lock_is_named_on_q(fn):
    q, qd, tau = _state(13)
    q[1], q[2] = 0.0, 0.7
    with pytest.raises(SingularConfiguration) as err:
        CALLS[fn](q, qd, tau)
    assert str(err.value).startswith("q: theta = 0 rad is at gimbal lock")


def test_an_unknown_variant_lists_the_known_ones():
    q, qd, _ = _state(14)
    with pytest.raises(ParameterError) as err:
        D.terms(q, qd, variant="nope")
    assert str(err.value) == "variant: unknown variant 'nope'; known variants: corrected, paper_literal"
