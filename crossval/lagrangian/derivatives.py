"""Exact first derivatives of the constrained rolling dynamics, and its linearization.

Paper coordinates throughout (:mod:`crossval.lagrangian`): q, qd (9,), tau (4,) on a1..a4.

Terms. The generated module ``_generated/derivatives_<variant>.py`` (sympy's derivatives of
the very expressions the model's generated code evaluates; ``python -m
crossval.lagrangian.symbolic.derivatives_codegen``) returns, in one pass, M (9, 9), the bias
h = V + G (9,), the rolling constraint A (2, 9), its drift c = Adot qd (2,) and::

    dM[k, j, l] = dM_kj/dq_l (9, 9, 9),   dh/dq, dh/dqd (9, 9),
    dA[j, k, l] = dA_jk/dq_l (2, 9, 9),   dc/dq, dc/dqd (2, 9).

It is compiled to C where it builds (:func:`backend`; the same expressions, bit for bit).

Constrained accelerations (the KKT system of :func:`crossval.lagrangian.accelerations`)::

    K(q) z = b(q, qd, tau),   K = [[M, -A^T], [A, 0]],   z = [qdd; lambda],
                              b = [F(qd, tau) - h(q, qd); -c(q, qd)]

with F = [0, 0, 0, -b_roll xd, -b_roll yd, tau - b_motor a_dot] (Eq. 30). Locked pendulums
add the rows E qd = 0, E = [0_{4x5}, I_4] (K 15 x 15, z = [qdd; lambda; mu], b gains four
zeros; E is constant). Differentiating K z = b (implicit differentiation, exact)::

    K dz/dq_l   = [-(dM/dq_l qdd + dh/dq_l) + dA/dq_l^T lambda;  -(dA/dq_l qdd + dc/dq_l); 0]
    K dz/dqd_l  = [dF/dqd_l - dh/dqd_l;  -dc/dqd_l;  0]
    K dz/dtau_i = [e_{5+i};  0;  0]

so one LU factorization of K serves qdd, lambda and all 22 derivative columns. The dynamics
part of the first right-hand side, D_q = dM/dq . qdd + dh/dq (9, 9), is the derivative of the
inverse dynamics M(q) a + h(q, qd) at a = qdd held fixed, which is what an engine's RNEA
derivatives return: :func:`constrained_derivatives` takes D_q and D_qd = dh/dqd from any
model, with this model's constraint terms (``crossval/engines/derivatives_.py``).

Linearization (:func:`linearization`): the state x = (q, qd) (18,), xdot = (qd, qdd(q, qd, tau)),
A_x = [[0, I], [dqdd/dq, dqdd/dqd]], B_x = [[0], [dqdd/dtau]]. At the locked robot's resting
equilibrium the nonzero eigenvalues of A_x are the rocking modes +-i omega
(:func:`oscillation_frequencies`); the velocity directions the constraints forbid and the
neutral directions (x, y, heading) give zeros.

Not covered: tilted gravity (``simulate(gravity=...)``'s horizontal force).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg.lapack import dgetrf as _dgetrf
from scipy.linalg.lapack import dgetrs as _dgetrs

from crossval.errors import NativeUnavailable, ParameterError, SingularConfiguration
from crossval.foundations import native
from crossval.foundations.conventions import check_not_gimbal_locked
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.validation import vector
from crossval.lagrangian import VARIANTS, _ptuple
from crossval.lagrangian._generated import derivatives_corrected as _dgen_corrected
from crossval.lagrangian._generated import derivatives_paper_literal as _dgen_paper_literal
from crossval.lagrangian.compiled import cached

_DGEN = {"corrected": _dgen_corrected, "paper_literal": _dgen_paper_literal}
#: (name, shape) of the generated function's outputs, in order.
_LAYOUT = (("M", (9, 9)), ("h", (9,)), ("A", (2, 9)), ("c", (2,)), ("dM", (9, 9, 9)),
           ("dh_dq", (9, 9)), ("dh_dqd", (9, 9)), ("dA", (2, 9, 9)), ("dc_dq", (2, 9)),
           ("dc_dqd", (2, 9)))
_SIZES = [int(np.prod(s)) for _, s in _LAYOUT]
_N_OUT = sum(_SIZES)  # 1199
_SLICES = tuple(((int(a), int(a + n)), shape) for a, n, (_, shape)
                in zip(np.cumsum([0] + _SIZES[:-1]), _SIZES, _LAYOUT))
#: E (4, 9) of the lock rows E qd = 0.
_E_LOCK = np.hstack([np.zeros((4, 5)), np.eye(4)])


@dataclass(frozen=True)
class Terms:
    """M, h = V + G, A, c = Adot qd and their first derivatives at one state (module docstring
    for the index order: the differentiated coordinate is the last index)."""

    M: np.ndarray
    h: np.ndarray
    A: np.ndarray
    c: np.ndarray
    dM: np.ndarray
    dh_dq: np.ndarray
    dh_dqd: np.ndarray
    dA: np.ndarray
    dc_dq: np.ndarray
    dc_dqd: np.ndarray


@dataclass(frozen=True)
class AccelerationDerivatives:
    """qdd (9,), the multipliers (lambda (2,), then mu (4,) when locked) and their derivatives:
    dqdd_dq, dqdd_dqd (9, 9), dqdd_dtau (9, 4); dmult_dq, dmult_dqd (n, 9), dmult_dtau (n, 4)."""

    qdd: np.ndarray
    multipliers: np.ndarray
    dqdd_dq: np.ndarray
    dqdd_dqd: np.ndarray
    dqdd_dtau: np.ndarray
    dmult_dq: np.ndarray
    dmult_dqd: np.ndarray
    dmult_dtau: np.ndarray


# -- the generated terms, compiled where they build -----------------------------------------
class _CompiledTerms:
    """The generated ``terms(q, qd, P)`` compiled to C (crossval.lagrangian.compiled's
    translation): call(q, qd, P) -> (1199,) array, fresh per call."""

    def __init__(self, dgen):
        from crossval.lagrangian.compiled import COMMAND, _c_source

        source, n = _c_source(dgen.terms)
        if n != _N_OUT:
            raise NativeUnavailable(f"lagrangian derivatives: terms returns {n} numbers, "
                                    f"not {_N_OUT}")
        lib = native.load(f"lagrangian_{dgen.VARIANT}_derivatives", source, COMMAND)
        self._fn = lib.terms
        self._fn.restype = None
        self._fn.argtypes = [ctypes.c_void_p] * 4
        self._in, self._P, self._out = np.zeros(18), np.zeros(8), np.zeros(_N_OUT)
        base = self._in.ctypes.data
        self._ptrs = (base, base + 9 * self._in.itemsize, self._P.ctypes.data,
                      self._out.ctypes.data)

    def __call__(self, q, qd, P) -> np.ndarray:
        self._in[:9], self._in[9:] = q, qd
        self._P[:] = P
        self._fn(*self._ptrs)
        return self._out.copy()


_CACHE: dict[str, _CompiledTerms | str] = {}


def _compiled(variant: str) -> _CompiledTerms | None:
    """The compiled terms of ``variant``, or None where they do not build or with
    CROSSVAL_NATIVE=0 (the reason kept for :func:`backend`); CROSSVAL_NATIVE=require raises."""
    return cached(_CACHE, variant, lambda: _CompiledTerms(_DGEN[variant]))


def backend(variant: str = "corrected") -> str:
    """How the terms are evaluated: "compiled C (gcc ...)" or "python (<why>)"."""
    from crossval.lagrangian.compiled import COMMAND

    _variant(variant)
    got = _compiled(variant)
    return f"compiled C ({' '.join(COMMAND[:3])})" if got is not None else _CACHE[variant]


def _variant(variant: str):
    if variant not in _DGEN:
        raise ParameterError(f"variant: unknown variant {variant!r}; known variants: "
                             f"{', '.join(VARIANTS)}")
    return _DGEN[variant]


def _unflatten(flat: np.ndarray) -> Terms:
    """Terms as views of one flat (1199,) array."""
    return Terms(*(flat[a:b].reshape(shape) for (a, b), shape in _SLICES))


def terms(q, qd, params: RobotParams = PAPER, variant: str = "corrected", *,
          compiled: bool = True) -> Terms:
    """M, h, A, c and their first derivatives at (q, qd) (:class:`Terms`); ``compiled=False``
    evaluates the generated Python (the same numbers). SingularConfiguration at gimbal lock."""
    dgen = _variant(variant)
    q, qd = vector(q, 9, "q"), vector(qd, 9, "qd")
    check_not_gimbal_locked(float(q[1]), where="q")
    return _terms(dgen, variant, q, qd, _ptuple(params), compiled)


def _terms(dgen, variant: str, q: np.ndarray, qd: np.ndarray, P: tuple, compiled: bool) -> Terms:
    fn = _compiled(variant) if compiled else None
    if fn is not None:
        return _unflatten(fn(q, qd, P))
    parts = dgen.terms(q.tolist(), qd.tolist(), P)
    return _unflatten(np.array([v for part in parts for v in part], dtype=float))


def mass_matrix_derivative(q, params: RobotParams = PAPER, variant: str = "corrected") -> np.ndarray:
    """dM/dq (9, 9, 9): [k, j, l] = dM_kj/dq_l."""
    return terms(q, np.zeros(9), params, variant).dM


def bias_derivatives(q, qd, params: RobotParams = PAPER,
                     variant: str = "corrected") -> tuple[np.ndarray, np.ndarray]:
    """(dh/dq, dh/dqd), each (9, 9) with [k, l] = dh_k/dq_l, of the bias h = V + G."""
    t = terms(q, qd, params, variant)
    return t.dh_dq, t.dh_dqd


# -- the constrained solve and its implicit derivatives -------------------------------------
def _kkt(M: np.ndarray, A: np.ndarray, locked: bool) -> np.ndarray:
    n = 15 if locked else 11
    K = np.zeros((n, n))
    K[:9, :9] = M
    K[:9, 9:11] = -A.T
    K[9:11, :9] = A
    if locked:
        K[:9, 11:] = -_E_LOCK.T
        K[11:, :9] = _E_LOCK
    return K


@lru_cache(maxsize=64)
def _force_derivatives(params: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    dF_dqd = -np.diag([0.0, 0.0, 0.0, params.b_roll, params.b_roll] + [params.b_motor] * 4)
    dF_dtau = np.vstack([np.zeros((5, 4)), np.eye(4)])
    dF_dqd.flags.writeable = dF_dtau.flags.writeable = False
    return dF_dqd, dF_dtau


def force_derivatives(params: RobotParams = PAPER) -> tuple[np.ndarray, np.ndarray]:
    """(dF/dqd (9, 9), dF/dtau (9, 4)) of the generalized forces of Eq. 30 (constant; read-only
    arrays)."""
    _ptuple(params)  # ParameterError for anything but RobotParams
    return _force_derivatives(params)


def constrained_solve(M, h, A, c, F, locked: bool = False):
    """(LU factors of K, z): z = [qdd; lambda (; mu)] of K z = [F - h; -c (; 0)] (module
    docstring); SingularConfiguration where K is singular."""
    K = _kkt(np.asarray(M, dtype=float), np.asarray(A, dtype=float), locked)
    b = np.zeros(K.shape[0])
    b[:9] = np.asarray(F, dtype=float) - h
    b[9:11] = -np.asarray(c, dtype=float)
    lu, piv, info = _dgetrf(K)
    if info != 0:
        raise SingularConfiguration("acceleration derivatives: singular KKT system")
    z, info = _dgetrs(lu, piv, b)
    return (lu, piv), z


def constrained_derivatives(lu, z, D_q, D_qd, dA, dc_dq, dc_dqd,
                            params: RobotParams = PAPER, locked: bool = False) -> AccelerationDerivatives:
    """The derivatives of z = [qdd; multipliers] from the factors of K and z
    (:func:`constrained_solve`), the inverse dynamics' D_q = dM/dq . qdd + dh/dq and
    D_qd = dh/dqd (9, 9) of any model, and the constraint terms dA (2, 9, 9), dc/dq, dc/dqd
    (2, 9) (module docstring for the three right-hand sides)."""
    n = 15 if locked else 11
    qdd, lam = z[:9], z[9:11]
    dF_dqd, dF_dtau = _force_derivatives(params)
    rhs = np.zeros((n, 22), order="F")  # LAPACK's layout: no copy in dgetrs
    rhs[:9, :9] = lam[0] * dA[0] + lam[1] * dA[1] - D_q
    rhs[9:11, :9] = -(np.einsum("jkl,k->jl", dA, qdd) + dc_dq)
    rhs[:9, 9:18] = dF_dqd - D_qd
    rhs[9:11, 9:18] = -dc_dqd
    rhs[:9, 18:] = dF_dtau
    dz, info = _dgetrs(lu[0], lu[1], rhs)
    return AccelerationDerivatives(qdd.copy(), z[9:].copy(), dz[:9, :9], dz[:9, 9:18],
                                   dz[:9, 18:], dz[9:, :9], dz[9:, 9:18], dz[9:, 18:])


def acceleration_derivatives(q, qd, tau=(0.0, 0.0, 0.0, 0.0), params: RobotParams = PAPER,
                             variant: str = "corrected", *, locked: bool = False,
                             compiled: bool = True) -> AccelerationDerivatives:
    """qdd(q, qd, tau) of the constrained rolling dynamics (the KKT system of
    :func:`crossval.lagrangian.accelerations`; with ``locked``, also a_dot = 0's rows) and its
    exact derivatives: dqdd/dq, dqdd/dqd (9, 9), dqdd/dtau (9, 4), and the multipliers'
    (:class:`AccelerationDerivatives`). SingularConfiguration at gimbal lock."""
    dgen = _variant(variant)
    q, qd, tau = vector(q, 9, "q"), vector(qd, 9, "qd"), vector(tau, 4, "tau")
    check_not_gimbal_locked(float(q[1]), where="q")
    P = _ptuple(params)
    t = _terms(dgen, variant, q, qd, P, compiled)
    F = np.zeros(9)  # Eq. 30
    F[3:5] = -params.b_roll * qd[3:5]
    F[5:] = tau - params.b_motor * qd[5:]
    lu, z = constrained_solve(t.M, t.h, t.A, t.c, F, locked)
    D_q = np.einsum("kjl,j->kl", t.dM, z[:9]) + t.dh_dq
    return constrained_derivatives(lu, z, D_q, t.dh_dqd, t.dA, t.dc_dq, t.dc_dqd, params, locked)


# -- linearization ---------------------------------------------------------------------------
def state_matrices(d: AccelerationDerivatives) -> tuple[np.ndarray, np.ndarray]:
    """(A_x (18, 18), B_x (18, 4)) of x = (q, qd): [[0, I], [dqdd/dq, dqdd/dqd]], [[0], [dqdd/dtau]]."""
    A_x = np.zeros((18, 18))
    A_x[:9, 9:] = np.eye(9)
    A_x[9:, :9] = d.dqdd_dq
    A_x[9:, 9:] = d.dqdd_dqd
    B_x = np.zeros((18, 4))
    B_x[9:] = d.dqdd_dtau
    return A_x, B_x


def linearization(q, qd, tau=(0.0, 0.0, 0.0, 0.0), params: RobotParams = PAPER,
                  variant: str = "corrected", *, locked: bool = False):
    """(A_x (18, 18), B_x (18, 4)): the exact linearization of xdot = (qd, qdd) at (q, qd, tau)."""
    return state_matrices(acceleration_derivatives(q, qd, tau, params, variant, locked=locked))


def oscillation_frequencies(A_x: np.ndarray, floor: float) -> np.ndarray:
    """The angular frequencies (rad/s, ascending) of A_x's oscillatory modes: |Im lambda| of
    the eigenvalues with Im lambda > floor (one of each conjugate pair). ``floor`` (rad/s)
    keeps out the zero eigenvalues, which a defective zero block spreads by about
    sqrt(eps) |A_x|."""
    lam = np.linalg.eigvals(np.asarray(A_x, dtype=float))
    return np.sort(lam.imag[lam.imag > floor])


def oscillation_eigenvalues(A_x: np.ndarray, floor: float) -> np.ndarray:
    """The eigenvalues of A_x with |lambda| > floor (complex, sorted by |lambda|)."""
    lam = np.linalg.eigvals(np.asarray(A_x, dtype=float))
    lam = lam[np.abs(lam) > floor]
    return lam[np.argsort(np.abs(lam), kind="stable")]


def free_acceleration_derivatives(q, qd, tau=(0.0, 0.0, 0.0, 0.0), params: RobotParams = PAPER,
                                  variant: str = "corrected") -> AccelerationDerivatives:
    """The unconstrained dynamics qdd = M^-1 (F - h) (no rolling rows: the robot's own
    Lagrangian with the ground removed) and its derivatives, d/dq = -M^-1 (dM/dq . qdd + dh/dq),
    d/dqd = M^-1 (dF/dqd - dh/dqd), d/dtau = M^-1 dF/dtau; no multipliers (empty arrays)."""
    dgen = _variant(variant)
    q, qd, tau = vector(q, 9, "q"), vector(qd, 9, "qd"), vector(tau, 4, "tau")
    check_not_gimbal_locked(float(q[1]), where="q")
    t = _terms(dgen, variant, q, qd, _ptuple(params), True)
    F = np.zeros(9)
    F[3:5] = -params.b_roll * qd[3:5]
    F[5:] = tau - params.b_motor * qd[5:]
    dF_dqd, dF_dtau = _force_derivatives(params)
    qdd = np.linalg.solve(t.M, F - t.h)
    rhs = np.hstack([-(np.einsum("kjl,j->kl", t.dM, qdd) + t.dh_dq), dF_dqd - t.dh_dqd, dF_dtau])
    dz = np.linalg.solve(t.M, rhs)
    none = np.zeros((0, 9))
    return AccelerationDerivatives(qdd, np.zeros(0), dz[:, :9], dz[:, 9:18], dz[:, 18:], none,
                                   none, np.zeros((0, 4)))
