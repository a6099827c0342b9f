"""The hand-derived Lagrangian of the paper (Eq. 15-34), evaluated from generated code.

Everything is in paper coordinates (see :mod:`crossval.foundations.conventions`)::

    q  = [phi, theta, psi, x, y, a1, a2, a3, a4]     rad and length units
    qd = d/dt q                                       (9,) each

Equations of motion (Eq. 17, 28-29)::

    M(q) qdd + V(q, qd) + G(q) = A(q)^T lambda + F(qd, tau),      A(q) qd = 0

with F = [0, 0, 0, -b_roll xd, -b_roll yd, tau_i - b_motor a_i_dot] (Eq. 30). Two variants of
the kinetic energy (see :mod:`crossval.lagrangian.symbolic.derivation`): ``"corrected"`` (point-mass bobs
plus the tiny isotropic bob inertia ``params.bob_inertia`` the model files use) and
``"paper_literal"`` (Eq. 20-24 as printed, with the double-counted rotational term).

The numeric terms come from ``crossval/lagrangian/_generated/`` (math only; importing this module does not
import sympy). Potential energy is measured from the plane through the shell centre (Eq. 25:
U_s = 0): ``U = sum_i m g (z_i - R)``.

Gimbal lock. M is singular at theta = 0 or pi (phi and psi become the same rotation).
:func:`mass_matrix` and :func:`accelerations` raise :class:`SingularConfiguration` when
``|sin theta| < conventions.GIMBAL_LOCK_SIN`` (1e-6). :func:`simulate` is stricter: it refuses to
start, and stops with SingularConfiguration (a terminal ``solve_ivp`` event), when
``|sin theta| < SIMULATE_MIN_SIN`` (1e-3), where cond(M) ~ 6/sin^2(theta) ~ 6e6 (measured on
the paper robot; 6e10 at 1e-5) and accuracy in phi, psi degrades accordingly; the message names
the time and theta.

Locked pendulums (``simulate(..., locked=True)``). Four more constraint rows E qd = 0 with
E = [0_{4x5}, I_4] (a_dot = 0) are added to the rolling rows; their multipliers mu (4,) are the
holding torques, and the solve is [[M, -A^T, -E^T], [A, 0, 0], [E, 0, 0]] [qdd; lambda; mu] =
[F - V - G; -Adot qd; 0] (E is constant: no drift term). No Baumgarte, same integrator.

Tilted gravity (``simulate(..., gravity=(gx, gy, gz))``, gz < 0). The generated code has gravity
-g e_z; it is evaluated with g = -gz, and the horizontal part h = (gx, gy, 0) enters as the
generalized force Q = sum_b m_b J_b^T h of the potential U_h = -h . sum_b m_b p_b. With the shell
mass at the centre p_c = (x, y, R) and the bobs at p_c + W_R_B B_p_i(a_i)::

    sum_b m_b p_b = (M + 4m) p_c + W_R_B c(a),     c(a) = m sum_i B_p_i(a_i)
    Q_x = (M + 4m) gx,   Q_y = (M + 4m) gy
    Q_j = h . (dW_R_B/dq_j) c = h . (w_j x W_R_B c) = w_j . ((W_R_B c) x h),   j = phi, theta, psi
    Q_a_i = h . W_R_B m dB_p_i/da_i,   dB_p_i/da_i = B_R_i (-r_p sin a_i, r_p cos a_i, 0)

where W_R_B = Rz(phi) Rx(theta) Rz(psi) and w_j, the columns of E_W (Eq. 11, W_omega = E_W
(phi_d, theta_d, psi_d)), give dW_R_B/dq_j = [w_j]x W_R_B. The energy adds U_h, so
E - E(0) = work still holds; the normal force stays (M + 4m)(g + z_com_dd), along world +z.
"""

from __future__ import annotations

import math
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy
from scipy.linalg.lapack import dgesv as _dgesv

from crossval.errors import CrossvalError, ParameterError, SingularConfiguration
from crossval.foundations.conventions import (
    GIMBAL_LOCK_SIN,
    check_not_gimbal_locked,
    euler_rates_to_world_omega_matrix,
    euler_zxz_to_matrix,
)
from crossval.foundations.params import PAPER, RobotParams, motor_rotations
from crossval.foundations.scenarios import Scenario, get_scenario, resolve  # noqa: F401 (re-exported)
from crossval.foundations.trajectory import Trajectory
from crossval.foundations.validation import gravity_vector, lock_requested, vector
from crossval.lagrangian._generated import lagrangian_corrected as _gen_corrected
from crossval.lagrangian._generated import lagrangian_paper_literal as _gen_paper_literal

#: Kinetic-energy variants.
VARIANTS = ("corrected", "paper_literal")
#: Ways to solve the constrained system for qdd.
METHODS = ("kkt", "elimination")
#: Integrators accepted by :func:`simulate`.
INTEGRATORS = ("DOP853", "rk4")
#: Default DOP853 tolerances of :func:`simulate`. 1e-10 (the first default) kept the paper's
#: scenarios to ~1e-9, but a 5-s sweep case with heavier bobs drifted 1.8e-7 from the same run at
#: 1e-12 (and the constraint residual reached 0.9 of its 1e-9 bound): the reference is the
#: one model whose error must be negligible, and 1e-12 costs only 1.5x the time.
DEFAULT_RTOL = 1e-12
DEFAULT_ATOL = 1e-14
#: :func:`simulate` stops (SingularConfiguration) when |sin theta| falls below this.
SIMULATE_MIN_SIN = 1e-3

_GENERATED = {"corrected": _gen_corrected, "paper_literal": _gen_paper_literal}
#: E (4, 9) of the lock rows E qd = 0 (a_dot = 0).
_E_LOCK = np.hstack([np.zeros((4, 5)), np.eye(4)])
#: settings["lock"] of a locked run.
LOCK_MECHANISM = "exact: KKT rows a_dot = 0 (multipliers = holding torques)"
_K_LOCK = np.zeros((15, 15))  # the lock blocks of the 15 x 15 KKT matrix
_K_LOCK[:9, 11:] = -_E_LOCK.T
_K_LOCK[11:, :9] = _E_LOCK
_B_R = motor_rotations()  # B_R_i (4, 3, 3), the frames of params.bob_positions

TauLike = Sequence[float] | np.ndarray | Callable[[float, np.ndarray, np.ndarray], np.ndarray]


# -- argument checking --------------------------------------------------------------------------
def _gen(variant: str):
    try:
        return _GENERATED[variant]
    except (KeyError, TypeError):
        raise ParameterError(
            f"variant: unknown variant {variant!r}; known variants: {', '.join(VARIANTS)}"
        ) from None


@lru_cache(maxsize=64)
def _ptuple_cached(params: RobotParams) -> tuple:
    return (float(params.R), float(params.M), float(params.I_s), float(params.m),
            float(params.bob_inertia), float(params.r_m), float(params.r_p), float(params.g))


def _ptuple(params: RobotParams) -> tuple:
    if not isinstance(params, RobotParams):
        raise ParameterError(f"params: expected a crossval.foundations.params.RobotParams, got {params!r}")
    return _ptuple_cached(params)


_vec = vector  # the project's one vector check (crossval.foundations.validation)


def _q(q, name: str = "q", *, guard: bool = False) -> np.ndarray:
    arr = _vec(q, 9, name)
    if guard:
        check_not_gimbal_locked(float(arr[1]), where=name)
    return arr


# -- terms -------------------------------------------------------------------------------------
def mass_matrix(q, params: RobotParams = PAPER, variant: str = "corrected") -> np.ndarray:
    """Mass matrix M(q) (9, 9), Eq. 18: M_kj = d(dK/dqd_k)/dqd_j.

    Raises SingularConfiguration at gimbal lock (|sin theta| < GIMBAL_LOCK_SIN).
    """
    gen = _gen(variant)
    q = _q(q, guard=True)
    return np.array(gen.mass_matrix(q.tolist(), _ptuple(params))).reshape(9, 9)


def coriolis(q, qd, params: RobotParams = PAPER, variant: str = "corrected") -> np.ndarray:
    """Coriolis and centripetal vector V(q, qd) = Mdot qd - dK/dq (9,), Eq. 18."""
    gen = _gen(variant)
    q, qd = _q(q), _vec(qd, 9, "qd")
    return np.array(gen.dynamics(q.tolist(), qd.tolist(), _ptuple(params))[1])


def gravity(q, params: RobotParams = PAPER) -> np.ndarray:
    """Gravity vector G(q) = dU/dq (9,), Eq. 18 (the same for both variants)."""
    return np.array(_gen_corrected.gravity(_q(q).tolist(), _ptuple(params)))


def constraint_matrix(q, params: RobotParams = PAPER) -> np.ndarray:
    """A(q) (2, 9) of the rolling constraint A qd = 0, rows a_1, a_2 of Eq. 28-30."""
    A, _ = _gen_corrected.constraint(_q(q).tolist(), [0.0] * 9, _ptuple(params))
    return np.array(A).reshape(2, 9)


def constraint_drift(q, qd, params: RobotParams = PAPER) -> np.ndarray:
    """Adot qd = [qd^T (da_j/dq) qd]_j (2,), Eq. 33: d/dt(A qd) = A qdd + Adot qd."""
    _, Adq = _gen_corrected.constraint(_q(q).tolist(), _vec(qd, 9, "qd").tolist(),
                                       _ptuple(params))
    return np.array(Adq)


def kinetic_energy(q, qd, params: RobotParams = PAPER, variant: str = "corrected") -> float:
    """Kinetic energy K (Eq. 24 in the variant's form; equals 1/2 qd^T M qd)."""
    gen = _gen(variant)
    return float(gen.energy(_q(q).tolist(), _vec(qd, 9, "qd").tolist(), _ptuple(params))[0])


def potential_energy(q, params: RobotParams = PAPER) -> float:
    """Potential energy U = sum_i m g (z_i - R) (Eq. 26-27; heights from the centre's plane)."""
    return float(_gen_corrected.energy(_q(q).tolist(), [0.0] * 9, _ptuple(params))[1])


def energy(q, qd, params: RobotParams = PAPER, variant: str = "corrected") -> float:
    """Total mechanical energy K + U."""
    gen = _gen(variant)
    K, U = gen.energy(_q(q).tolist(), _vec(qd, 9, "qd").tolist(), _ptuple(params))
    return float(K + U)


def generalized_forces(qd, tau, params: RobotParams = PAPER) -> np.ndarray:
    """F (9,) of Eq. 30: [0, 0, 0, -b_roll xd, -b_roll yd, tau_i - b_motor a_i_dot]."""
    qd = _vec(qd, 9, "qd")
    tau = _vec(tau, 4, "tau")
    F = np.zeros(9)
    F[3:5] = -params.b_roll * qd[3:5]
    F[5:] = tau - params.b_motor * qd[5:]
    return F


def contact_normal_force(q, qd, qdd, params: RobotParams = PAPER) -> float:
    """Normal ground force N = (M + 4 m) g + (M + 4 m) z_com_dd (force units).

    The vertical CoM acceleration is exact: ``(M + 4m) z_com_dd = sum_i m z_i_dd`` with
    ``z_i_dd = dz_i/dq . qdd + qd^T (d^2 z_i/dq^2) qd`` (generated). N < 0 means the bilateral
    model pulls the sphere onto the ground: a real robot would lose contact.
    """
    q, qd, qdd = _q(q), _vec(qd, 9, "qd"), _vec(qdd, 9, "qdd")
    P = _ptuple(params)
    Jz, hz = _gen_corrected.contact(q.tolist(), qd.tolist(), P)
    return float(params.total_mass * params.g + np.dot(Jz, qdd) + hz)


# -- constrained accelerations -----------------------------------------------------------------
def _solve(M, V, G, A, Adq, F, method: str, locked: bool = False):
    """qdd, lambda from the terms (flat tuples from the generated code); ``locked`` adds the
    rows qdd[5:] = 0 (elimination: in place of the pendulum rows, which alone carry the holding
    torques)."""
    M = np.reshape(M, (9, 9))
    A = np.reshape(A, (2, 9))
    r = F - V - G
    if method == "kkt":
        K = np.zeros((11, 11))
        K[:9, :9] = M
        K[:9, 9:] = -A.T
        K[9:, :9] = A
        b = np.empty(11)
        b[:9] = r
        b[9:] = np.negative(Adq)
        sol = np.linalg.solve(K, b)
        return sol[:9], sol[9:]
    # Eq. 31-34: the x and y rows (A[:, 3:5] = I) give lambda; substitute into the other seven
    # rows and append the differentiated constraints.
    rows = [0, 1, 2] if locked else [0, 1, 2, 5, 6, 7, 8]
    B = M - np.outer(A[0], M[3]) - np.outer(A[1], M[4])
    c = r - A[0] * r[3] - A[1] * r[4]
    if locked:
        S = np.vstack([B[rows], A, _E_LOCK])
        rhs = np.concatenate([c[rows], np.negative(Adq), np.zeros(4)])
    else:
        S = np.vstack([B[rows], A])
        rhs = np.concatenate([c[rows], np.negative(Adq)])
    qdd = np.linalg.solve(S, rhs)
    lam = M[3:5] @ qdd - r[3:5]
    return qdd, lam


def accelerations(
    q,
    qd,
    tau=(0.0, 0.0, 0.0, 0.0),
    params: RobotParams = PAPER,
    variant: str = "corrected",
    method: str = "kkt",
    *,
    return_multipliers: bool = False,
):
    """Constrained accelerations qdd (9,) (and, optionally, the multipliers lambda (2,)).

    Args:
        q, qd: (9,) paper coordinates and rates.
        tau: (4,) motor torques on a1..a4.
        method: ``"kkt"``: solve [[M, -A^T], [A, 0]] [qdd; lambda] = [F - V - G; -Adot qd];
            ``"elimination"``: the paper's Eq. 31-34 (multipliers from the x, y rows).
        return_multipliers: also return lambda (2,): the horizontal ground (friction) force on
            the robot in world x, y (A has unit entries on x, y), force units.
    Raises SingularConfiguration at gimbal lock or when the linear system is singular.
    """
    gen = _gen(variant)
    if method not in METHODS:
        raise ParameterError(f"method: unknown method {method!r}; known: {', '.join(METHODS)}")
    q, qd = _q(q, guard=True), _vec(qd, 9, "qd")
    F = generalized_forces(qd, tau, params)
    if method == "kkt":
        from crossval.lagrangian.compiled import compiled_kkt

        kkt = compiled_kkt(gen)  # the same numbers as gen.kkt, bit for bit
        if kkt is not None:
            K, b = kkt(q, qd, _ptuple(params))
        else:
            K0, b0 = gen.kkt(q.tolist(), qd.tolist(), _ptuple(params))
            K, b = np.array(K0).reshape(11, 11), np.array(b0)
        b[:9] += F
        _, _, sol, info = _dgesv(K, b, overwrite_a=1, overwrite_b=1)
        if info != 0:
            raise SingularConfiguration(
                f"accelerations: singular system at theta = {q[1]:.6g} rad")
        qdd, lam = sol[:9], sol[9:]
    else:
        M, V, G, A, Adq = gen.dynamics(q.tolist(), qd.tolist(), _ptuple(params))
        try:
            qdd, lam = _solve(M, np.array(V), np.array(G), A, np.array(Adq), F, method)
        except np.linalg.LinAlgError:
            raise SingularConfiguration(
                f"accelerations: singular system at theta = {q[1]:.6g} rad"
            ) from None
    return (qdd, lam) if return_multipliers else qdd


# -- simulation --------------------------------------------------------------------------------
@dataclass
class _Problem:
    gen: object
    P: tuple
    params: RobotParams
    method: str
    tau_const: np.ndarray | None
    tau_fn: Callable | None
    #: the pendulums held (a field of :class:`_ExtendedProblem`); never here
    locked = False

    def __post_init__(self) -> None:
        from crossval.lagrangian.compiled import compiled_kkt

        # gen.kkt compiled to C where it builds (bit for bit the same numbers), else None
        self._kkt = compiled_kkt(self.gen) if self.method == "kkt" else None

    def tau(self, t, q, qd) -> np.ndarray:
        if self.tau_const is not None:
            return self.tau_const
        return np.asarray(self.tau_fn(t, q, qd), dtype=float).reshape(4)

    def qdd(self, t: float, q: np.ndarray, qd: np.ndarray, tau: np.ndarray):
        """(qdd (9,), lambda (2,)) at one state (the ODE hot path); SingularConfiguration where
        the system is singular or the acceleration is not finite."""
        try:
            if self.method == "kkt":
                qdd, lam = self._solve_kkt(q, qd, tau)
            else:
                M, V, G, A, Adq = self.gen.dynamics(q.tolist(), qd.tolist(), self.P)
                qdd, lam = _solve(M, np.array(V), np.array(G), A, np.array(Adq),
                                  self._generalized_force(q, qd, tau), self.method, self.locked)
        except np.linalg.LinAlgError:
            raise SingularConfiguration(
                f"simulate: singular mass matrix at t = {t:.6g}, theta = {q[1]:.6g} rad"
            ) from None
        if not np.all(np.isfinite(qdd)):
            raise SingularConfiguration(
                f"simulate: non-finite acceleration at t = {t:.6g}, theta = {q[1]:.6g} rad"
            )
        return qdd, lam

    def _generalized_force(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """F (9,): the motor torques and the damping."""
        return generalized_forces(qd, tau, self.params)

    def _solve_kkt(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray):
        """(qdd (9,), lambda (2,)) from the generated KKT system (compiled where it builds);
        LinAlgError where it is singular."""
        if self._kkt is not None:
            K, b = self._kkt(q, qd, self.P)  # fresh arrays
        else:
            K, b0 = self.gen.kkt(q.tolist(), qd.tolist(), self.P)
            K, b = np.array(K).reshape(11, 11), np.array(b0)
        b[5:9] += tau
        p = self.params
        if p.b_roll or p.b_motor:
            b[3:5] -= p.b_roll * qd[3:5]
            b[5:9] -= p.b_motor * qd[5:]
        return _kkt_solution(K, b)

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        q, qd = y[:9], y[9:18]
        tau = self.tau(t, q, qd)
        dy = np.empty(19)
        dy[:9] = qd
        dy[9:18] = self.qdd(t, q, qd, tau)[0]
        dy[18] = float(np.dot(tau, qd[5:]))
        return dy


@dataclass
class _ExtendedProblem(_Problem):
    """_Problem with locked pendulums and/or a horizontal gravity part h = (gx, gy, 0)
    (module docstring); a separate class so that the default hot path stays as it is."""

    locked: bool = False
    h: np.ndarray | None = None

    def horizontal_gravity(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        """(Q (9,), U_h): the generalized force of h and its potential -h . sum_b m_b p_b."""
        p, h = self.params, self.h
        W_R_B = euler_zxz_to_matrix(q[0], q[1], q[2])
        ca, sa = np.cos(q[5:]), np.sin(q[5:])
        # c(a) = m sum_i B_R_i (r_p cos a_i, r_p sin a_i, r_m)
        c = p.m * (p.r_p * (ca @ _B_R[:, :, 0] + sa @ _B_R[:, :, 1]) + p.r_m * _B_R[:, :, 2].sum(0))
        Wc = W_R_B @ c
        Q = np.empty(9)
        Q[:3] = euler_rates_to_world_omega_matrix(q[0], q[1]).T @ np.array(
            [Wc[1] * h[2] - Wc[2] * h[1], Wc[2] * h[0] - Wc[0] * h[2], Wc[0] * h[1] - Wc[1] * h[0]])
        Q[3:5] = p.total_mass * h[:2]
        Bu = _B_R.transpose(0, 2, 1) @ (W_R_B.T @ h)  # rows B_R_i^T W_R_B^T h (4, 3)
        Q[5:] = p.m * p.r_p * (ca * Bu[:, 1] - sa * Bu[:, 0])
        U_h = -(p.total_mass * (h[0] * q[3] + h[1] * q[4]) + float(h @ Wc))
        return Q, U_h

    def _generalized_force(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """F (9,): the motor torques, the damping and the force Q of h."""
        F = generalized_forces(qd, tau, self.params)
        return F if self.h is None else F + self.horizontal_gravity(q)[0]

    def _solve_kkt(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray):
        """(qdd (9,), lambda (2,)) from the KKT system with the lock rows and the force Q of h;
        LinAlgError where it is singular."""
        Q = None if self.h is None else self.horizontal_gravity(q)[0]
        p = self.params
        K, b0 = self.gen.kkt(q.tolist(), qd.tolist(), self.P)
        if self.locked:
            Kx = _K_LOCK.copy()
            Kx[:11, :11] = np.array(K).reshape(11, 11)
            b = np.zeros(15)
            b[:11] = b0
        else:
            Kx, b = np.array(K).reshape(11, 11), np.array(b0)
        b[5:9] += tau
        b[3:5] -= p.b_roll * qd[3:5]
        b[5:9] -= p.b_motor * qd[5:]
        if Q is not None:
            b[:9] += Q
        return _kkt_solution(Kx, b)


def _kkt_solution(K: np.ndarray, b: np.ndarray):
    """(qdd (9,), lambda (2,)): the first 11 entries of the solution of K x = b (K and b
    overwritten; any rows past 11 are the lock rows); LinAlgError where K is singular."""
    _, _, sol, info = _dgesv(K, b, overwrite_a=1, overwrite_b=1)
    if info != 0:
        raise np.linalg.LinAlgError
    return sol[:9], sol[9:11]


def _project_velocity(gen, q, qd, P, locked: bool = False):
    """M-orthogonal projection of qd onto A(q) qd = 0 (the velocity after a constraint impulse);
    with ``locked`` onto A qd = 0 and a_dot = 0 together: a_dot = 0 and the first five rates
    projected with M[:5, :5], A[:, :5] (the same projection, with exact zeros)."""
    M = np.reshape(gen.mass_matrix(q.tolist(), P), (9, 9))
    A = np.reshape(gen.constraint(q.tolist(), qd.tolist(), P)[0], (2, 9))
    if locked:
        out = np.zeros(9)
        out[:5] = _project_velocity_on(M[:5, :5], A[:, :5], qd[:5])
        return out
    return _project_velocity_on(M, A, qd)


def _project_velocity_on(M, A, qd):
    """qd - M^-1 A^T (A M^-1 A^T)^-1 A qd."""
    MiAT = np.linalg.solve(M, A.T)
    return qd - MiAT @ np.linalg.solve(A @ MiAT, A @ qd)


def _rk4(fun, y0, t_end, dt):
    n = max(1, int(round(t_end / dt)))
    h = t_end / n
    ts = np.linspace(0.0, t_end, n + 1)
    ys = np.empty((n + 1, y0.size))
    ys[0] = y = y0.copy()
    for k in range(n):
        t = ts[k]
        k1 = fun(t, y)
        k2 = fun(t + h / 2, y + h / 2 * k1)
        k3 = fun(t + h / 2, y + h / 2 * k2)
        k4 = fun(t + h, y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        ys[k + 1] = y
        if abs(math.sin(y[1])) < SIMULATE_MIN_SIN:
            raise SingularConfiguration(
                f"simulate: gimbal lock at t = {ts[k + 1]:.6g}, theta = {y[1]:.6g} rad "
                f"(|sin theta| < {SIMULATE_MIN_SIN:g})"
            )
    return ts, ys, 4 * n


def simulate(
    initial,
    t_end: float | None = None,
    tau: TauLike | None = None,
    params: RobotParams = PAPER,
    variant: str = "corrected",
    *,
    method: str = "kkt",
    integrator: str = "DOP853",
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    dt: float | None = None,
    n_samples: int = 501,
    t_eval=None,
    project_velocity: bool = True,
    stop_at_lift_off: bool = False,
    locked: bool = False,
    gravity: Sequence[float] | None = None,
) -> Trajectory:
    """Integrate the constrained equations of motion; returns a Trajectory (source "lagrangian").

    Args:
        initial: a scenario name, a Scenario, or a ``(q0, qd0)`` pair of (9,) arrays.
        t_end: horizon (s); defaults to the scenario's.
        tau: constant (4,) torques, or a callable ``(t, q, qd) -> (4,)``; defaults to the
            scenario's torque (zero for a pair).
        params, variant: robot parameters and kinetic-energy variant.
        method: acceleration solve, ``"kkt"`` or ``"elimination"`` (Eq. 31-34).
        integrator: ``"DOP853"`` (scipy solve_ivp, adaptive, rtol/atol) or ``"rk4"`` (classical
            fixed-step Runge-Kutta with step ``dt``; samples at every step, n_samples/t_eval
            are ignored; for convergence-order studies).
        n_samples: number of equally spaced samples on [0, t_end] (DOP853), unless t_eval.
        stop_at_lift_off: end at the first sample after N < 0 (DOP853; same doubles before).
        project_velocity: project qd0 onto A(q0) qd = 0 (M-orthogonally, i.e. as an impulsive
            constraint force would) when it violates the constraint by more than 1e-12 (relative);
            with False such a qd0 raises ParameterError.
        locked: hold a1..a4 at a(0) by the exact rows a_dot = 0 in the acceleration solve
            (module docstring); needs qd0[5:] = 0 and zero torque. ``settings["lock"]``.
        gravity: world gravity (3,), gravity[2] < 0; None: (0, 0, -params.g), the default
            path. Tilted: g = -gravity[2] in the generated terms plus the closed-form force of
            h = (gx, gy, 0) (module docstring). ``settings["gravity"]``.

    The state is (q, qd, W) with the applied work W(t) = int tau . a_dot dt as an extra ODE
    state. The horizontal ground force (``tangential_force``) is the multiplier lambda: the
    constraint rows have a unit entry on x and y, so A^T lambda puts lambda_1, lambda_2 on x, y.
    The velocity constraint is kept by the index-1 formulation (A qdd = -Adot qd) without
    Baumgarte stabilization; its residual |A qd| is returned per sample.

    Raises:
        ParameterError: bad shapes, NaN, t_end <= 0, unknown variant/method/scenario, ...
        SingularConfiguration: theta0 or theta(t) with |sin theta| < SIMULATE_MIN_SIN.
    """
    gen = _gen(variant)
    _check_simulate_options(method, integrator, rtol, atol)
    P = _ptuple(params)
    g_vec, params_g, h = _gravity(gravity, params)
    if params_g is not params:
        P = _ptuple(params_g)
    name, q0, qd0, tau, t_end = resolve(initial, t_end, tau, params)
    locked = lock_requested(locked, qd0, tau)
    _check_start(integrator, dt, t_end, q0)
    tau_const, tau_fn = _torque(tau, q0, qd0)
    t_eval = _sample_times(t_eval, n_samples, t_end)
    qd0, res0, projected = _initial_velocity(gen, q0, qd0, P, project_velocity, bool(locked))
    if locked or h is not None:
        prob = _ExtendedProblem(gen, P, params_g, method, tau_const, tau_fn, bool(locked), h)
    else:
        prob = _Problem(gen, P, params_g, method, tau_const, tau_fn)
    y0 = np.concatenate([q0, qd0, [0.0]])
    wall0 = time.perf_counter()
    if integrator == "DOP853":
        ts, ys, nfev = _integrate_dop853(prob, y0, t_end, t_eval, rtol, atol,
                                         stop_at_lift_off)
    else:
        ts, ys, nfev = _rk4(prob.rhs, y0, t_end, float(dt))
    wall = time.perf_counter() - wall0
    settings = _settings(integrator, rtol, atol, dt, t_end, method, variant, params, tau_const,
                         g_vec, locked)
    meta = _meta(wall, nfev, res0, projected, gen if method == "kkt" else None)
    return _trajectory(prob, gen, P, params_g, name, ts, ys, settings, meta)


def _settings(integrator, rtol, atol, dt, t_end, method, variant, params, tau_const, g_vec,
              locked) -> dict:
    """The settings a simulation ran with (Trajectory.settings)."""
    dop = integrator == "DOP853"
    return {
        "integrator": integrator, "rtol": rtol if dop else None, "atol": atol if dop else None,
        "dt": None if dop else t_end / max(1, int(round(t_end / dt))), "method": method,
        "variant": variant, "params": params.as_dict(),
        "tau": tau_const.tolist() if tau_const is not None else "callable",
        "simulate_min_sin": SIMULATE_MIN_SIN, "gimbal_lock_sin": GIMBAL_LOCK_SIN,
        "gravity": g_vec.tolist(), "lock": LOCK_MECHANISM if locked else "none",
    }


def _meta(wall: float, nfev: int, res0: float, projected: bool, kkt_gen=None) -> dict:
    """A simulation's versions, cost and initial-state facts (Trajectory.meta); with the
    generated module of a kkt run, how its hot path ran (``kkt_backend``: compiled C or
    Python, the same numbers either way)."""
    meta = {"numpy": np.__version__, "scipy": scipy.__version__,
            "python": platform.python_version(), "wall_time_s": wall, "nfev": nfev,
            "initial_constraint_residual": res0, "initial_velocity_projected": projected}
    if kkt_gen is not None:
        from crossval.lagrangian.compiled import backend

        meta["kkt_backend"] = backend(kkt_gen)
    return meta


def _check_start(integrator: str, dt, t_end: float, q0: np.ndarray) -> None:
    """ParameterError for an rk4 run without a step in (0, t_end]; SingularConfiguration for a
    start within SIMULATE_MIN_SIN of gimbal lock."""
    if integrator == "rk4" and not (dt is not None and math.isfinite(dt) and 0 < dt <= t_end):
        raise ParameterError(f"dt: {dt!r} must be in (0, t_end] for integrator 'rk4'")
    if abs(math.sin(q0[1])) < SIMULATE_MIN_SIN:
        raise SingularConfiguration(
            f"q0: theta = {q0[1]:.6g} rad is within |sin theta| < {SIMULATE_MIN_SIN:g} of "
            "gimbal lock of the z-x-z Euler angles"
        )


def _check_simulate_options(method, integrator, rtol, atol) -> None:
    if method not in METHODS:
        raise ParameterError(f"method: unknown method {method!r}; known: {', '.join(METHODS)}")
    if integrator not in INTEGRATORS:
        raise ParameterError(
            f"integrator: unknown integrator {integrator!r}; known: {', '.join(INTEGRATORS)}"
        )
    for label, val in (("rtol", rtol), ("atol", atol)):
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
            raise ParameterError(f"{label}: {val!r} must be a finite number > 0")


def _gravity(gravity, params: RobotParams):
    """(gravity vector (3,), params with g = -gravity[2], h (3,) or None if gx = gy = 0).

    None gives ((0, 0, -params.g), params, None): the default path, unchanged."""
    if gravity is None:
        return np.array([0.0, 0.0, -params.g]), params, None
    g_vec = gravity_vector(gravity, params.g)
    gz = -float(g_vec[2])
    params_g = params if gz == params.g else params.replace(g=gz)
    h = None if g_vec[0] == 0 and g_vec[1] == 0 else np.array([g_vec[0], g_vec[1], 0.0])
    return g_vec, params_g, h


def _torque(tau, q0, qd0):
    """(constant (4,) or None, callable or None), a callable tried once at t = 0."""
    if callable(tau):
        test = np.asarray(tau(0.0, q0.copy(), qd0.copy()), dtype=float)
        if test.shape != (4,) or not np.all(np.isfinite(test)):
            raise ParameterError(f"tau: callable must return 4 finite numbers, got {test!r}")
        return None, tau
    return _vec(tau, 4, "tau"), None


def _sample_times(t_eval, n_samples, t_end) -> np.ndarray:
    if t_eval is not None:
        t_eval = np.asarray(t_eval, dtype=float)
        if t_eval.ndim != 1 or t_eval.size < 1 or not np.all(np.isfinite(t_eval)) or np.any(
            np.diff(t_eval) <= 0) or t_eval[0] < 0 or t_eval[-1] > t_end:
            raise ParameterError("t_eval: must be a strictly increasing 1-D array in [0, t_end]")
        return t_eval
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) \
            or n_samples < 2:
        raise ParameterError(f"n_samples: {n_samples!r} must be an integer >= 2")
    return np.linspace(0.0, t_end, int(n_samples))


def _initial_velocity(gen, q0, qd0, P, project_velocity, locked=False):
    """(qd0 on the constraint manifold, the initial residual |A qd0|, whether it was projected)."""
    A0 = np.reshape(gen.constraint(q0.tolist(), qd0.tolist(), P)[0], (2, 9))
    res0 = float(np.linalg.norm(A0 @ qd0))
    if res0 <= 1e-12 * (1.0 + float(np.linalg.norm(qd0))):
        return qd0, res0, False
    if not project_velocity:
        raise ParameterError(
            f"qd0: violates the rolling constraint, |A(q0) qd0| = {res0:.3e} "
            "(pass project_velocity=True to project it)"
        )
    return _project_velocity(gen, q0, qd0, P, locked), res0, True


def _solve_ivp():
    """scipy's solve_ivp, imported on first use (scipy.integrate takes 1.4 s to import, and
    a process that only evaluates M, V and G never needs it); the module attribute
    ``solve_ivp`` once set (a test may replace it)."""
    g = globals()
    if "solve_ivp" not in g:
        from scipy.integrate import solve_ivp

        g["solve_ivp"] = solve_ivp
    return g["solve_ivp"]


def __getattr__(name: str):
    if name == "solve_ivp":
        return _solve_ivp()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _integrate_dop853(prob, y0, t_end, t_eval, rtol, atol, stop_at_lift_off=False):
    """(t, y, nfev) by scipy's DOP853 with a terminal event at gimbal lock (and, with
    ``stop_at_lift_off``, one where the normal force turns negative)."""
    def gimbal(t, y):
        return abs(math.sin(y[1])) - SIMULATE_MIN_SIN

    gimbal.terminal = True
    gimbal.direction = -1
    events = [gimbal]
    if stop_at_lift_off:
        def lift_off(t, y):
            q, qd = y[:9], y[9:18]
            qdd = prob.qdd(t, q, qd, prob.tau(t, q, qd))[0]
            return contact_normal_force(q, qd, qdd, prob.params)

        lift_off.terminal = True
        lift_off.direction = -1
        events.append(lift_off)
        if lift_off(0.0, y0) < 0.0 and len(t_eval) > 1:  # off the ground from the start
            t_eval = t_eval[:2]
            t_end = float(t_eval[1])
    solve_ivp = _solve_ivp()
    sol = solve_ivp(prob.rhs, (0.0, t_end), y0, method="DOP853", rtol=rtol, atol=atol,
                    t_eval=t_eval, events=events)
    if stop_at_lift_off and sol.status == 1 and sol.t_events[1].size:
        # one more sample, the first after the event, so that the trajectory shows the lift-off
        te, ye = float(sol.t_events[1][0]), sol.y_events[1][0]
        later = t_eval[t_eval > te]
        if later.size:
            more = solve_ivp(prob.rhs, (te, float(later[0])), ye, method="DOP853", rtol=rtol,
                             atol=atol, t_eval=later[:1])
            sol.t = np.concatenate([sol.t, more.t])
            sol.y = np.hstack([sol.y, more.y])
            sol.nfev += more.nfev
    if sol.status == 1 and sol.t_events[0].size:
        te = float(sol.t_events[0][0])
        th = float(sol.y_events[0][0][1])
        raise SingularConfiguration(
            f"simulate: gimbal lock at t = {te:.6g}, theta = {th:.6g} rad "
            f"(|sin theta| < {SIMULATE_MIN_SIN:g}; z-x-z Euler angles)"
        )
    if sol.status not in (0, 1):
        raise CrossvalError(f"simulate: integration failed ({sol.message})")
    return sol.t, sol.y.T, int(sol.nfev)


def _trajectory(prob, gen, P, params, name, ts, ys, settings, meta) -> Trajectory:
    """The Trajectory of integrated states: energy, constraint residual, normal and
    tangential ground force per sample."""
    n = ts.size
    q, qd, W = ys[:, :9], ys[:, 9:18], ys[:, 18]
    E = np.empty(n)
    res = np.empty(n)
    N = np.empty(n)
    Ft = np.empty((n, 2))
    for k in range(n):
        ql, qdl = q[k].tolist(), qd[k].tolist()
        Kk, Uk = gen.energy(ql, qdl, P)
        E[k] = Kk + Uk
        A, _ = gen.constraint(ql, qdl, P)
        res[k] = float(np.linalg.norm(np.reshape(A, (2, 9)) @ qd[k]))
        qdd, Ft[k] = prob.qdd(float(ts[k]), q[k], qd[k], prob.tau(float(ts[k]), q[k], qd[k]))
        Jz, hz = gen.contact(ql, qdl, P)
        N[k] = params.total_mass * params.g + float(np.dot(Jz, qdd)) + hz
    if getattr(prob, "h", None) is not None:  # tilted gravity: U_h = -h . sum_b m_b p_b
        E += [prob.horizontal_gravity(q[k])[1] for k in range(n)]
    return Trajectory(source="lagrangian", scenario=name, t=ts, q=q, qd=qd, energy=E, work=W,
                      constraint_residual=res, normal_force=N, height=np.full(n, params.R),
                      tangential_force=Ft, settings=settings, meta=meta)
