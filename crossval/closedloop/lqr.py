"""An LQR stabilizer of the resting robot, designed on each model's linearization and run in the
closed loop on every model.

Paper coordinates throughout: q = [phi, theta, psi, x, y, a1..a4] (z-x-z angles, rad; centre,
length), qd = d/dt q (9,), tau (4,) on a1..a4; the state x = (q, qd) (18,).

**The task: a stabilizer after a push.** The operating point is the scenarios' rest
(:func:`crossval.closedloop.scenarios.initial_state`: z-x-z angles (0, pi/2, 0), the centre at
the origin, each bob at the lowest point of its circle, qd = 0, tau = 0). It is an equilibrium
but not a stable one: the linearization has a real pair (+-0.755 1/s on the paper robot:
rolling with the pendulums following lowers the centre of mass). The robot is pushed
(:func:`push_velocity`: a horizontal impulse at the shell's centre, to ``push`` R/s) and the
controller brings it back to rest. This is the well posed one of the two tasks: rest is an
equilibrium, so a design on its linearization holds all along a small motion; rolling at a
speed is no equilibrium (the shell's orientation, and with it the linearization, changes along
the way), and the rest is isolated up to the neutral directions below (a rolled robot with
hanging pendulums is not at rest), so "stopped" means back at the rest orientation, the
centre back near its start.

**The reduction.** With A0 = A(q0) (2, 9) the rolling constraint at rest and N (9, 7) an
orthonormal basis of null(A0) (from the SVD of A0):

* velocities: A(q) qd = 0 gives, to first order at qd = 0, A0 dqd = 0: dqd = N v, v (7,);
  differentiating A(q) qdd + Adot(q, qd) qd = 0 at rest (Adot qd is quadratic in qd) gives
  A0 dqdd = 0, so the columns of J_q = dqdd/dq, J_qd, J_tau lie in null(A0);
* positions: the heading phi and the centre x, y are symmetries (gravity is vertical, the
  plane is uniform): A_x's columns along them are zero (:data:`SYMMETRIES`, checked to
  SYMMETRY_TOL), so the dynamics acts on the shape s = E_s^T dq = (theta, psi, a1..a4) and v
  alone (E_s (9, 6) the other columns of the identity), the quotient pair

      L = blkdiag(E_s^T, N^T) (13, 18),   A_q = L A_x L^T,   B_q = L B_x,

  exact on admissible states (dqd = N N^T dqd, J_q dq = J_q E_s s). The controller is then
  blind to where the robot is and which way it faces, as the dynamics is;
* heading momentum: about the vertical through the centre neither the contact force nor
  gravity has a moment (A's phi column is zero), so p_phi = (M qd)_phi is conserved, and the
  torques, internal, do not change it: an eigenvalue 0 of A_q that the torques do not reach.
  The controllable subspace S (13, 12) is found by the block Krylov staircase
  (:func:`controllable_subspace`: S_0 = orth(B_q), then the part of A_q S_k orthogonal to the
  columns so far, kept where a column's norm exceeds RANK_TOL |A_q|), and z = T^T x with
  T = L^T S (18, 12), orthonormal columns. The push leaves p_phi at 0
  (:func:`push_velocity`), so it starts in the controllable part.

Every model's linearization is reduced by this one basis T (the exact model's), so the gains
of the designs are comparable entry for entry: A_r = T^T A_x T, B_r = T^T B_x; a contact
engine's transition Jacobians (Phi, Gamma) over T (the period) reduce as T^T Phi T, T^T Gamma
(not exactly: the contact's compliance and the dropped vertical coordinate leave a part
outside span(T), which the projection drops).

Controllability of the reduced pair (:func:`controllability_margin`): the Popov-Belevitch-
Hautus margin, min over the eigenvalues lambda of A of sigma_min([A - lambda I, B]) /
|[A, B]|_2, must exceed PBH_THRESHOLD (1e-8): measured 1.1e-2 on the continuous and 4.8e-3 on
the discrete reduced pair of the paper robot at T = 0.02 s (1.3e-3 on the prototype); with the
heading kept (the 14 coordinates (N^T dq, N^T dqd)), 1e-16.

**The design.** Discrete LQR at the controller's period T (the closed loop's zero-order hold:
the torque computed at tick k is held over [t_k, t_k+1)): z_k+1 = A_d z_k + B_d u_k with, for
the exact model and the engines' continuous linearizations, the exact discretization
expm([[A_r, B_r], [0, 0]] T) = [[A_d, B_d], [0, I]]; for the contact engines, their own
transition Jacobians over T (:mod:`crossval.engines.transition_`). The weights
(:class:`Weights`, Bryson's rule: 1 / (the largest acceptable value)^2 per physical coordinate,
in the robot's own units: lengths in R, times in t0 = sqrt(R / g), torques in m g r_p, the bob's
largest gravity torque) are diagonal in x and tau and reduced as Q_r = T^T Q_x T; R (4, 4) must
be symmetric positive definite. P solves the discrete algebraic Riccati equation
(scipy.linalg.solve_discrete_are), K = (R + B_d^T P B_d)^-1 B_d^T P A_d (4, 12), u = -K z; in
paper coordinates K_x = K T^T (4, 18) (the gains compared, per block of :data:`GAIN_BLOCKS`).

**The controller** (:class:`LqrController`) reads the robot through the sensors, as the
closed loop's controllers do (:mod:`crossval.closedloop.controllers`): the orientation by the
gyro-integrating :class:`~crossval.closedloop.controllers.Estimator`, the centre from the
tracker, its velocity from the rolling kinematics, the pendulums from the encoders; the paper
(q, qd) from those (:func:`~crossval.foundations.conventions.floating_to_paper`), angles
relative to q0 wrapped to [-pi, pi); tau = tau0 - K T^T (q - q0, qd).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from crossval.closedloop.controllers import Estimator
from crossval.closedloop.loop import run_closed_loop
from crossval.closedloop.plants import open_plant
from crossval.closedloop.scenarios import get_closed_loop_scenario, initial_state
from crossval.engines import as_model
from crossval.errors import CrossvalError, ParameterError
from crossval.foundations.conventions import (
    FloatingState,
    euler_zxz_to_matrix,
    floating_to_paper,
    so3_exp,
    wrap_angle,
)
from crossval.foundations.params import RobotParams

#: A Krylov column counts as new where its norm exceeds RANK_TOL |A| (the uncontrollable
#: direction leaves <= 8e-17 |A| there, the controllable ones >= 4.5e-3 |A|: paper, prototype
#: and third robots).
RANK_TOL = 1e-9
#: The reduced pair is controllable where its PBH margin exceeds this (module docstring).
PBH_THRESHOLD = 1e-8
#: The coordinates of q the rolling dynamics does not depend on (phi, x, y: the heading and the
#: centre), and how far A_x's columns may be from zero along them (rounding: 1e-16 measured).
SYMMETRIES = (0, 3, 4)
SYMMETRY_TOL = 1e-12
#: The angle coordinates of q (compared modulo 2 pi): phi, theta, psi, a1..a4.
ANGLES = (0, 1, 2, 5, 6, 7, 8)
#: The blocks of K_x (4, 18) whose differences are reported: columns of x = (q, qd).
GAIN_BLOCKS = {"shell_angles": slice(0, 3), "pendulum_angles": slice(5, 9),
               "shell_rates": slice(9, 12), "centre_velocity": slice(12, 14),
               "pendulum_rates": slice(14, 18)}
#: The closed-loop scenario whose start is the rest point (every scenario starts there).
REST_SCENARIO = "line"
#: Defaults of the study: control period (s), horizon (s), push speed (R/s, along world x).
PERIOD, HORIZON, PUSH = 0.02, 2.5, 0.2
#: The robot counts as stopped once its centre's speed stays below STOP_FRACTION of the push.
STOP_FRACTION = 0.05
#: The slowest mode's decay is fitted while its coordinate is above this fraction of its start
#: (below, the motion's second-order terms, not the mode, set it).
DECAY_FLOOR = 1e-3


@dataclass(frozen=True)
class Weights:
    """Bryson's rule: the largest acceptable deviation of each group (module docstring; in R,
    t0 = sqrt(R / g), m g r_p units), Q_x = diag(1 / limit^2), R = I / tau_limit^2.

    Why these: the shell's tilt is held to 0.1 rad (the linearization's range); the pendulums,
    the means of shifting the centre of mass, may swing 0.5 rad; rates of 0.2 (shell, centre)
    and 1 (pendulums) per t0; torques of 0.5 m g r_p, below the bob's largest gravity torque.
    On the paper robot the slowest closed-loop mode then decays at 1.31 1/s (period 0.02 s),
    a push of 0.2 R/s stops (5 % of it) in 1.9 s with a peak torque of 0.38 m g r_p.

    Attributes:
        shell_angle (rad: theta, psi; the heading phi and the centre x, y are symmetries, out
        of the reduced state), pendulum_angle (rad), shell_rate (rad / t0), centre_velocity
        (R / t0), pendulum_rate (rad / t0), torque (m g r_p).
    """

    shell_angle: float = 0.1
    pendulum_angle: float = 0.5
    shell_rate: float = 0.2
    centre_velocity: float = 0.2
    pendulum_rate: float = 1.0
    torque: float = 0.5

    def matrices(self, params: RobotParams) -> tuple[np.ndarray, np.ndarray]:
        """(Q_x (18, 18), R (4, 4)) in the robot's units."""
        for name in ("shell_angle", "pendulum_angle", "shell_rate", "centre_velocity",
                     "pendulum_rate", "torque"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParameterError(f"lqr weights.{name}: {v!r} must be a number > 0")
        rate = 1.0 / math.sqrt(params.R / params.g)
        limits = ([self.shell_angle] * 3 + [params.R] * 2  # phi, x, y: no weight in T^T Q_x T
                  + [self.pendulum_angle] * 4 + [self.shell_rate * rate] * 3
                  + [self.centre_velocity * params.R * rate] * 2 + [self.pendulum_rate * rate] * 4)
        tau = self.torque * params.m * params.g * params.r_p
        return np.diag(1.0 / np.square(limits)), np.eye(4) / tau ** 2


# -- the operating point and the reduction ---------------------------------------------------------
def rest_point(params: RobotParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q0 (9,), qd0 = 0 (9,), tau0 = 0 (4,)): the closed-loop scenarios' start (module
    docstring), an equilibrium."""
    q0, qd0, _ = initial_state(get_closed_loop_scenario(REST_SCENARIO), params)
    return q0, qd0, np.zeros(4)


def push_velocity(params: RobotParams, q0: np.ndarray, speed: float) -> np.ndarray:
    """qd0 (9,): the velocity right after a horizontal impulse along world x at the shell's
    centre, scaled to the centre speed ``speed`` (R units per second): the constrained impulse
    response [[M, -A^T], [A, 0]] [qd0; Lambda] = [e_x; 0] at q0 (the exact model's M, A). The
    impulse and the contact's have no moment about the vertical through the centre (the
    contact's z column of A is zero), so the heading momentum p_phi = (M qd0)_phi is 0: the
    push leaves the uncontrollable, conserved direction at 0 (module docstring)."""
    from crossval.lagrangian import derivatives as exact

    if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed >= 0):
        raise ParameterError(f"lqr push: {speed!r} must be a number >= 0 (R/s)")
    t = exact.terms(q0, np.zeros(9), params)
    K = np.zeros((11, 11))
    K[:9, :9], K[:9, 9:], K[9:, :9] = t.M, -t.A.T, t.A
    rhs = np.zeros(11)
    rhs[3] = 1.0
    qd = np.linalg.solve(K, rhs)[:9]
    return qd * (speed * params.R / float(np.hypot(qd[3], qd[4])))


def constraint_null_space(params: RobotParams, q0: np.ndarray) -> np.ndarray:
    """N (9, 7): an orthonormal basis of null(A(q0)), the rolling constraint's admissible
    velocities (the exact model's kinematics)."""
    from crossval.lagrangian import derivatives as exact

    A0 = exact.terms(q0, np.zeros(9), params).A
    _, s, Vt = np.linalg.svd(A0)
    if s[-1] <= 1e-12 * s[0]:
        raise ParameterError("lqr reduction: the rolling constraint A(q0) is rank deficient")
    return Vt[2:].T.copy()


def controllable_subspace(A: np.ndarray, B: np.ndarray, tol: float = RANK_TOL) -> np.ndarray:
    """S (n, r): an orthonormal basis of span{B, A B, A^2 B, ...}, the block Krylov staircase
    (module docstring): each new block is A times the last one, orthogonalized (twice) against
    every column so far, its columns kept where their norm exceeds tol |A| (|B| for the
    first block)."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    S = _new_columns(np.zeros((A.shape[0], 0)), B, tol * np.linalg.norm(B, 2))
    last = S
    while last.shape[1] and S.shape[1] < A.shape[0]:
        last = _new_columns(S, A @ last, tol * np.linalg.norm(A, 2))
        S = np.hstack([S, last])
    return S


def _new_columns(S: np.ndarray, X: np.ndarray, floor: float) -> np.ndarray:
    """The orthonormal columns X adds to span(S) (rank decided against ``floor``)."""
    for _ in range(2):
        X = X - S @ (S.T @ X)
    U, s, _ = np.linalg.svd(X, full_matrices=False)
    return U[:, s > floor]


def controllability_margin(A: np.ndarray, B: np.ndarray) -> tuple[float, complex]:
    """(margin, lambda): the PBH margin min_lambda sigma_min([A - lambda I, B]) / |[A, B]|_2
    over the eigenvalues of A, and the eigenvalue where it is smallest (0 margin: that mode is
    uncontrollable)."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    scale = float(np.linalg.norm(np.hstack([A, B]), 2))
    worst, at = math.inf, 0j
    for lam in np.linalg.eigvals(A):
        s = np.linalg.svd(np.hstack([A - lam * np.eye(A.shape[0]), B]), compute_uv=False)[-1]
        if s / scale < worst:
            worst, at = float(s / scale), complex(lam)
    return worst, at


@dataclass(frozen=True)
class Reduction:
    """The reduced coordinates z = T^T x (module docstring): ``basis`` T (18, n), ``N`` (9, 7),
    the operating point (q0, qd0, tau0), the exact model's reduced continuous pair
    A_r = T^T A_x T (n, n), B_r = T^T B_x (n, 4) and its PBH margin."""

    basis: np.ndarray
    N: np.ndarray
    q0: np.ndarray
    qd0: np.ndarray
    tau0: np.ndarray
    A_r: np.ndarray
    B_r: np.ndarray
    margin: float

    def exact_pair(self, period: float) -> tuple[np.ndarray, np.ndarray]:
        """The exact model's (A_d, B_d) at ``period`` (:func:`zero_order_hold`)."""
        return zero_order_hold(self.A_r, self.B_r, period)


def reduction(params: RobotParams) -> Reduction:
    """The exact model's reduction at :func:`rest_point` (module docstring):
    T = L^T S, L = blkdiag(E_s^T, N^T) (13, 18), S the controllable subspace of the quotient
    pair (L A_x L^T, L B_x). ParameterError where phi, x or y is not a symmetry of the
    linearization (|A_x e| > SYMMETRY_TOL |A_x|)."""
    from crossval.lagrangian import derivatives as exact

    q0, qd0, tau0 = rest_point(params)
    A_x, B_x = exact.linearization(q0, qd0, tau0, params)
    moved = float(np.abs(A_x[:, list(SYMMETRIES)]).max())
    if moved > SYMMETRY_TOL * float(np.abs(A_x).max()):
        raise ParameterError(f"lqr reduction: phi, x, y are no symmetry of the linearization at "
                             f"rest (|A_x e| = {moved:.3g})")
    N = constraint_null_space(params, q0)
    E_s = np.eye(9)[:, [i for i in range(9) if i not in SYMMETRIES]]  # (9, 6)
    L = np.zeros((13, 18))
    L[:6, :9], L[6:, 9:] = E_s.T, N.T
    S = controllable_subspace(L @ A_x @ L.T, L @ B_x)
    basis = L.T @ S
    A_r, B_r = basis.T @ A_x @ basis, basis.T @ B_x
    margin, _ = controllability_margin(A_r, B_r)
    return Reduction(basis, N, q0, qd0, tau0, A_r, B_r, margin)


# -- the design --------------------------------------------------------------------------------------
def zero_order_hold(A: np.ndarray, B: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_d, B_d): the exact discretization of xdot = A x + B u with u held over ``period``,
    from expm([[A, B], [0, 0]] period) = [[A_d, B_d], [0, I]]."""
    n, m = B.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = A, B
    E = scipy.linalg.expm(aug * period)
    return E[:n, :n], E[:n, n:]


def dlqr(A_d: np.ndarray, B_d: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """K (m, n) of the discrete LQR, u = -K z minimizing sum z^T Q z + u^T R u: P from
    scipy.linalg.solve_discrete_are, K = (R + B^T P B)^-1 B^T P A. ParameterError (one line)
    for an R that is not symmetric positive definite, a Q that is not symmetric positive
    semi-definite, or a pair that is not controllable (:func:`controllability_margin`)."""
    Q, R = np.asarray(Q, dtype=float), np.asarray(R, dtype=float)
    _check_weights(Q, R, B_d.shape)
    margin, lam = controllability_margin(A_d, B_d)
    if not margin > PBH_THRESHOLD:
        raise ParameterError(f"lqr design: the reduced pair is not controllable (PBH margin "
                             f"{margin:.3g} <= {PBH_THRESHOLD:g} at eigenvalue {lam:.6g}, "
                             f"{A_d.shape[0]} states)")
    try:
        P = scipy.linalg.solve_discrete_are(A_d, B_d, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ParameterError(f"lqr design: the Riccati equation has no stabilizing solution "
                             f"({str(exc).splitlines()[0]})") from None
    return np.linalg.solve(R + B_d.T @ P @ B_d, B_d.T @ P @ A_d)


def _check_weights(Q: np.ndarray, R: np.ndarray, shape: tuple) -> None:
    n, m = shape
    for name, W, k in (("Q", Q, n), ("R", R, m)):
        if W.shape != (k, k) or not np.all(np.isfinite(W)) or not np.allclose(W, W.T, 0, 1e-12
                                                                              * np.abs(W).max()):
            raise ParameterError(f"lqr weights {name}: expected a finite symmetric ({k}, {k}) "
                                 f"matrix, got shape {W.shape}")
    low_r = float(np.linalg.eigvalsh(R)[0])
    if not low_r > 1e-12 * float(np.abs(R).max()):
        raise ParameterError(f"lqr weights R: not positive definite (smallest eigenvalue "
                             f"{low_r:.3g})")
    low_q = float(np.linalg.eigvalsh(Q)[0])
    if low_q < -1e-12 * float(np.abs(Q).max()):
        raise ParameterError(f"lqr weights Q: not positive semi-definite (smallest eigenvalue "
                             f"{low_q:.3g})")


@dataclass(frozen=True)
class Design:
    """One model's LQR: ``designer`` "<model>/<how>" (how: "exact", the reference's exact
    linearization; "derivatives", an engine's continuous one; "transition", a contact engine's
    transition Jacobians over the period), the reduced discrete pair A_d (n, n), B_d (n, 4), its
    PBH margin, the gains K (4, n) and K_x = K T^T (4, 18), and the closed loop's eigenvalues
    of A_d - B_d K (the design's own model)."""

    designer: str
    model: str
    how: str
    period: float
    A_d: np.ndarray
    B_d: np.ndarray
    margin: float
    K: np.ndarray
    K_x: np.ndarray
    eigenvalues: np.ndarray
    cpu_s: float = 0.0

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.eigenvalues)))

    @property
    def slowest_rate(self) -> float:
        """ln(spectral radius) / period (1/s): the decay rate of the slowest closed-loop mode
        (negative when stable)."""
        return math.log(self.spectral_radius) / self.period


def design(A_d: np.ndarray, B_d: np.ndarray, red: Reduction, params: RobotParams, *,
           designer: str, period: float, weights: Weights | None = None) -> Design:
    """The :class:`Design` of a reduced discrete pair (module docstring)."""
    Q_x, R = (weights or Weights()).matrices(params)
    T = red.basis
    K = dlqr(A_d, B_d, T.T @ Q_x @ T, R)
    model, _, how = designer.rpartition("/")
    margin, _ = controllability_margin(A_d, B_d)
    return Design(designer, model, how, float(period), A_d, B_d, margin, K, K @ T.T,
                  np.linalg.eigvals(A_d - B_d @ K))


def continuous_design(A_x: np.ndarray, B_x: np.ndarray, red: Reduction, params: RobotParams, *,
                      designer: str, period: float, weights: Weights | None = None) -> Design:
    """The design of a continuous linearization (A_x (18, 18), B_x (18, 4)): reduced by T,
    discretized exactly at ``period`` (:func:`zero_order_hold`)."""
    _check_period(period)
    T = red.basis
    A_d, B_d = zero_order_hold(T.T @ A_x @ T, T.T @ B_x, period)
    return design(A_d, B_d, red, params, designer=designer, period=period, weights=weights)


def transition_design(Phi: np.ndarray, Gamma: np.ndarray, red: Reduction, params: RobotParams, *,
                      designer: str, period: float, weights: Weights | None = None) -> Design:
    """The design of a transition over one period, x_k+1 = Phi x_k + Gamma tau_k (18, 18),
    (18, 4): reduced by T (T^T Phi T, T^T Gamma)."""
    _check_period(period)
    T = red.basis
    return design(T.T @ np.asarray(Phi, float) @ T, T.T @ np.asarray(Gamma, float), red, params,
                  designer=designer, period=period, weights=weights)


def _check_period(period) -> None:
    if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
        raise ParameterError(f"lqr period: {period!r} must be a number > 0 (s)")


def whole_steps(period: float, dt: float, where: str) -> int:
    """period / dt as a whole number of a plant's steps (dt = 0: an adaptive plant, 1);
    ParameterError naming ``where`` otherwise."""
    _check_period(period)
    if not dt:
        return 1
    n = int(round(period / dt))
    if n < 1 or abs(n * dt - period) > 1e-9 * period:
        raise ParameterError(f"lqr period: {period:.9g} s is not a whole number of {where}'s "
                             f"steps dt = {dt:g} s")
    return n


# -- the controller ------------------------------------------------------------------------------
class LqrController:
    """tau = tau0 - K_x (q - q0, qd) at ``1 / period`` Hz, (q, qd) read through the sensors
    (module docstring): the closed loop's controller interface
    (:mod:`crossval.closedloop.controllers`). ``K_x`` (4, 18) in paper coordinates."""

    def __init__(self, K_x: np.ndarray, q0: np.ndarray, tau0: np.ndarray, period: float):
        _check_period(period)
        self.K_x = np.asarray(K_x, dtype=float).reshape(4, 18)
        self.q0, self.tau0 = np.asarray(q0, float).reshape(9), np.asarray(tau0, float).reshape(4)
        self.period = float(period)
        self.rate_hz = 1.0 / self.period

    @classmethod
    def of(cls, d: Design, red: Reduction) -> LqrController:
        return cls(d.K_x, red.q0, red.tau0, d.period)

    def reset(self, params: RobotParams, W_R_B0: np.ndarray) -> None:
        self.R = params.R
        self.estimator = Estimator(W_R_B0, self.period, params.R)
        self._first = True

    def state(self, obs) -> np.ndarray:
        """x - x0 (18,): the estimated paper (q - q0, qd), angles wrapped."""
        if self._first:  # the first tick is at t = T: the pose W_R_B0 is the one at t = 0
            self.estimator.W_R_B = self.estimator.W_R_B @ so3_exp(obs.gyro * self.period)
            self._first = False
        W_R_B, v, p = self.estimator.update(obs)
        q, qd = floating_to_paper(np.array([p[0], p[1], self.R]), W_R_B, np.array([v[0], v[1], 0.0]),
                                  obs.gyro, obs.alpha, obs.alpha_d, where=f"lqr t = {obs.t:.6g} s")
        dq = q - self.q0
        dq[list(ANGLES)] = wrap_angle(dq[list(ANGLES)])
        return np.concatenate([dq, qd])

    def __call__(self, obs) -> np.ndarray:
        return self.tau0 - self.K_x @ self.state(obs)


# -- the designs of every model ----------------------------------------------------------------------
def _linearization_sources(name: str, adapter):
    """[(how, fn(red, period) -> ("continuous", A_x, B_x) | ("transition", Phi, Gamma))] of a
    model, by what
    it has: the reference's exact linearization, an engine's derivatives
    (:data:`crossval.engines.derivatives_.DERIVATIVES`), a contact engine's transition
    Jacobians (:func:`crossval.engines.transition_.transition_jacobians`)."""
    from crossval.engines import derivatives_
    from crossval.lagrangian import derivatives as exact

    out = []
    if getattr(adapter.capabilities, "reference", False):
        out.append(("exact", lambda red, period: ("continuous",) + exact.linearization(
            red.q0, red.qd0, red.tau0, adapter.params)))
    if name in derivatives_.DERIVATIVES:
        out.append(("derivatives", lambda red, period: ("continuous",)
                    + derivatives_.linearization(adapter, red.q0, red.qd0, red.tau0)))
    if _has_transition(name):
        out.append(("transition", lambda red, period: _transition(adapter, red, period)))
    return out


def _has_transition(name: str) -> bool:
    try:
        from crossval.engines import transition_
    except ImportError:  # pragma: no cover - the module is part of crossval
        return False
    return name in getattr(transition_, "_RUNNERS", {})


def _transition(adapter, red: Reduction, period: float):
    from crossval.engines import transition_

    plant = open_plant(adapter, adapter.params, red.q0, red.qd0)
    try:
        dt = float(plant.dt)
    finally:
        plant.close()
    steps = whole_steps(period, dt, getattr(adapter, "name", "the plant"))
    tr = transition_.transition_jacobians(adapter, red.q0, red.qd0, red.tau0, steps=steps)
    return "transition", tr.A, tr.B


def model_designs(params: RobotParams, models: dict, *, period: float = PERIOD,
                  weights: Weights | None = None, red: Reduction | None = None):
    """({designer: Design}, {designer or model: why not}, Reduction) for ``models`` ({name: an
    adapter or a registered name}): every linearization each model has (designer
    "<model>/<how>", :class:`Design`), each reduced by the exact model's basis."""
    _check_period(period)
    red = red or reduction(params)
    done, why_not = {}, {}
    for name, model in models.items():
        try:
            adapter = as_model(model, params)
        except CrossvalError as exc:
            why_not[name] = str(exc)
            continue
        for how, source in _linearization_sources(name, adapter):
            label = f"{name}/{how}"
            t0 = time.process_time()
            try:
                kind, A, B = source(red, period)
                make = continuous_design if kind == "continuous" else transition_design
                done[label] = make(A, B, red, params, designer=label, period=period,
                                   weights=weights)
            except CrossvalError as exc:
                why_not[label] = str(exc)
                continue
            done[label] = dataclasses.replace(done[label], cpu_s=time.process_time() - t0)
    return done, why_not, red


def gain_difference(K_x: np.ndarray, K_ref: np.ndarray) -> dict[str, float]:
    """{"total": |K_x - K_ref|_F / |K_ref|_F, block: the same per :data:`GAIN_BLOCKS` block
    (|dK_block|_F / |K_ref,block|_F; the absolute difference where the block is zero)}."""
    K_x, K_ref = np.asarray(K_x, float), np.asarray(K_ref, float)
    out = {"total": _rel(K_x - K_ref, K_ref)}
    for block, cols in GAIN_BLOCKS.items():
        out[block] = _rel(K_x[:, cols] - K_ref[:, cols], K_ref[:, cols])
    return out


def _rel(d: np.ndarray, ref: np.ndarray) -> float:
    scale = float(np.linalg.norm(ref))
    return float(np.linalg.norm(d)) / scale if scale > 0 else float(np.linalg.norm(d))


# -- the closed loop ---------------------------------------------------------------------------------
def reduced_states(run, red: Reduction) -> np.ndarray:
    """z_k = T^T (x_k - x0) (n_ticks, n) of a closed-loop run's recorded (true) states."""
    out = np.empty((len(run.t), red.basis.shape[1]))
    for k in range(len(run.t)):
        s = FloatingState(run.t[k], run.W_p[k], run.W_R_B[k], run.W_v[k], run.B_omega[k],
                          run.alpha[k], run.alpha_d[k])
        q, qd = s.to_paper()
        dq = q - red.q0
        dq[list(ANGLES)] = wrap_angle(dq[list(ANGLES)])
        out[k] = red.basis.T @ np.concatenate([dq, qd])
    return out


def linear_prediction(A_d: np.ndarray, B_d: np.ndarray, K: np.ndarray, z0: np.ndarray,
                      n: int) -> np.ndarray:
    """z_k (n, len(z0)) of the linear closed loop as the loop runs it: z_1 = A_d z_0 (the first
    period's torque is 0, no tick yet), then z_k+1 = (A_d - B_d K) z_k."""
    out = np.empty((n, len(z0)))
    out[0] = z0
    if n > 1:
        out[1] = A_d @ z0
    A_cl = A_d - B_d @ K
    for k in range(2, n):
        out[k] = A_cl @ out[k - 1]
    return out


def modal_decay(Z: np.ndarray, A_cl: np.ndarray, period: float) -> tuple[float, float]:
    """(fitted, predicted) decay rates (1/s) of the slowest closed-loop mode: its modal
    coordinate y_k = w^T z_k (w the left eigenvector of A_cl for the eigenvalue lambda_1 of
    largest modulus), which the linear closed loop multiplies by lambda_1 each period: the
    least-squares slope of ln |y_k| against t_k over the ticks k >= 1 (the first period runs
    without a command) up to the last where |y_k| >= DECAY_FLOOR |y_1|; predicted
    ln |lambda_1| / period. The speed is a sum of all the modes (the two slowest pairs decay
    within a factor 1.3 of each other), so its own envelope does not isolate lambda_1."""
    lam, W = np.linalg.eig(A_cl.T)
    i = int(np.argmax(np.abs(lam)))
    y = np.abs(Z @ W[:, i])
    predicted = math.log(abs(lam[i])) / period
    k = np.arange(1, len(y))
    if len(k) < 2 or not y[1] > 0:
        return math.nan, predicted
    above = np.flatnonzero(y[1:] < DECAY_FLOOR * y[1])
    last = len(y) if not above.size else int(above[0]) + 1
    k = np.arange(1, last)
    if len(k) < 2:
        return math.nan, predicted
    return float(np.polyfit(k * period, np.log(y[k]), 1)[0]), predicted


def closed_loop_measures(run, d: Design, red: Reduction, exact_pair, push_speed: float) -> dict:
    """What one designer's gains do on one plant (JSON-ready): the centre's speed at every tick
    (length/s), the time it stays below STOP_FRACTION of the push's ``push_speed`` (length/s)
    from (inf: not within the run), the peak
    torque, the final position and speed; the slowest mode's fitted and predicted decay rates
    (:func:`modal_decay`, predicted by the exact pair (A_d, B_d) with these gains); and
    ``linear_deviation``, max_k |z_k - z_k,lin| / max_k |z_k,lin| against the exact pair's linear
    closed loop from the same start (:func:`linear_prediction`)."""
    A_d, B_d = exact_pair
    speed = np.hypot(run.W_v[:, 0], run.W_v[:, 1])
    below = speed < STOP_FRACTION * push_speed
    moving = np.flatnonzero(~below)
    if not below[-1] or run.stopped:
        t_stop = math.inf
    else:
        t_stop = float(run.t[moving[-1] + 1]) if moving.size else 0.0
    Z = reduced_states(run, red)
    Z_lin = linear_prediction(A_d, B_d, d.K, Z[0], len(Z))
    fitted, predicted = modal_decay(Z, A_d - B_d @ d.K, d.period)
    return {"stopped": run.stopped, "t": run.t.tolist(), "speed": speed.tolist(),
            "time_to_stop": t_stop, "peak_torque": float(np.max(np.abs(run.tau))),
            "final_position": run.W_p[-1, :2].tolist(), "final_speed": float(speed[-1]),
            "decay_rate": fitted, "predicted_decay_rate": predicted,
            "decay_error": abs(fitted - predicted) / abs(predicted) if math.isfinite(fitted)
            else math.inf,
            "linear_deviation": _rel_max(Z - Z_lin, Z_lin),
            "wall_time_s": run.meta.get("wall_time_s")}


def _rel_max(d: np.ndarray, ref: np.ndarray) -> float:
    scale = float(np.max(np.abs(ref)))
    err = float(np.max(np.abs(d)))
    if not np.isfinite(err):
        return math.inf
    return err / scale if scale > 0 else err


def run_design(d: Design, red: Reduction, plant_model, params: RobotParams, *, horizon: float,
               push: float, exact_pair) -> dict:
    """:func:`closed_loop_measures` of ``d``'s controller on ``plant_model``'s plant (an adapter
    or a registered name) from the rest pushed to ``push`` R/s (:func:`push_velocity`), for
    ``horizon`` s."""
    model = as_model(plant_model, params)
    name = getattr(model, "name", type(model).__name__)
    qd0 = push_velocity(params, red.q0, push)
    plant = open_plant(model, params, red.q0, qd0)
    try:
        whole_steps(d.period, plant.dt, name)
        run = run_closed_loop(plant, LqrController.of(d, red), params=params,
                              W_R_B0=euler_zxz_to_matrix(*red.q0[:3]), t_end=horizon,
                              model_name=name, scenario=f"lqr {d.designer}")
    finally:
        plant.close()
    return closed_loop_measures(run, d, red, exact_pair, push * params.R)


# -- the study -----------------------------------------------------------------------------------------
def default_matrix(models: dict, designers, params: RobotParams, *, full: bool = False) -> dict:
    """{plant model: [designers]}: with ``full``, every designer on every model with a
    closed-loop plant; else (the cheap default) every designer on the closed loop's exact
    comparator (:func:`crossval.engines.closed_loop_comparator`: Pinocchio's adaptive plant)
    and, on the first contact engine's plant (its 1e-4 s steps cost most), the exact model's
    design and that engine's own."""
    from crossval.engines import closed_loop_comparator

    caps = {n: getattr(as_model(m, params), "capabilities", None) for n, m in models.items()}
    runnable = [n for n, c in caps.items() if getattr(c, "closed_loop", False)]
    designers = list(designers)
    if full:
        return {n: designers for n in runnable}
    out = {}
    if runnable:
        out[closed_loop_comparator(runnable)] = designers
    contact = [n for n in runnable if getattr(caps[n], "kind", "") == "contact"]
    if contact:
        exact = [d for d in designers if d.endswith("/exact")]
        out[contact[0]] = exact + [d for d in designers if d.rpartition("/")[0] == contact[0]]
    return out


def lqr_study(params: RobotParams, models: dict, *, period: float = PERIOD,
              horizon: float = HORIZON, push: float = PUSH, plants: dict | None = None,
              full: bool = False, weights: Weights | None = None) -> dict:
    """The LQR designed on each model's linearization and run on every model (module
    docstring), JSON-ready (inf for a robot that did not stop)::

        {"period", "horizon", "push", "weights", "states": n, "pbh_margin": the exact pair's,
         "reference": the exact designer, "designs": {designer: {"model", "how", "K_x" (4 x 18),
           "eigenvalues" ([re, im] of A_d - B_d K, its own pair), "spectral_radius",
           "slowest_rate", "exact_radius" (its K on the exact pair), "pbh_margin", "cpu_s",
           "gain_difference": :func:`gain_difference` against the reference (None for it)}},
         "not_designed": {designer or model: why},
         "matrix": {designer: {plant: :func:`closed_loop_measures`}}, "not_run": {plant: why},
         "cpu_s": the whole study's CPU seconds}

    ``plants``: {plant model: [designers]} (None: :func:`default_matrix`, ``full`` as there).

    Cost (paper robot, the five built-in models, a 2-core machine shared with other work): the
    default matrix 2.0-2.4 s CPU (each contact engine's transition Jacobians ~0.2 s, the two
    runs on the first contact engine's plant ~0.45 s each at its 1e-4 s steps, each designer
    on Pinocchio's plant ~0.03 s); ``full=True`` 11-14 s (benchmarks/bench_lqr.py)."""
    start = time.process_time()
    models, not_designed = _adapters(models, params)
    designs, why_not, red = model_designs(params, models, period=period, weights=weights)
    not_designed.update(why_not)
    exact_pair = red.exact_pair(period)
    ref = next((k for k, d in designs.items() if d.how == "exact"), None)
    plants = default_matrix(models, designs, params, full=full) if plants is None else plants
    matrix, not_run = {k: {} for k in designs}, {}
    for plant, chosen in plants.items():
        if plant not in models:
            not_run[plant] = not_designed.get(plant, "not among the models")
            continue
        for designer in chosen:
            if designer not in designs:
                continue
            try:
                matrix[designer][plant] = run_design(
                    designs[designer], red, models[plant], params, horizon=horizon,
                    push=push, exact_pair=exact_pair)
            except CrossvalError as exc:
                not_run[plant] = str(exc)
    return {"period": float(period), "horizon": float(horizon), "push": float(push),
            "weights": dataclasses.asdict(weights or Weights()), "states": red.basis.shape[1],
            "pbh_margin": red.margin, "reference": ref,
            "designs": {k: _design_entry(d, designs.get(ref), exact_pair)
                        for k, d in designs.items()},
            "not_designed": not_designed, "matrix": matrix, "not_run": not_run,
            "cpu_s": time.process_time() - start}


def _adapters(models: dict, params: RobotParams) -> tuple[dict, dict]:
    """({name: adapter} loaded once, {name: why not loaded})."""
    out, why = {}, {}
    for name, model in models.items():
        try:
            out[name] = as_model(model, params)
        except CrossvalError as exc:
            why[name] = str(exc)
    return out, why


def _design_entry(d: Design, ref: Design | None, exact_pair) -> dict:
    A_d, B_d = exact_pair
    exact_radius = float(np.max(np.abs(np.linalg.eigvals(A_d - B_d @ d.K))))
    return {"model": d.model, "how": d.how, "K_x": d.K_x.tolist(),
            "eigenvalues": [[float(e.real), float(e.imag)] for e in d.eigenvalues],
            "spectral_radius": d.spectral_radius, "slowest_rate": d.slowest_rate,
            "exact_radius": exact_radius, "pbh_margin": d.margin, "cpu_s": d.cpu_s,
            "gain_difference": None if ref is None or d is ref
            else gain_difference(d.K_x, ref.K_x)}


# -- the checks ----------------------------------------------------------------------------------------
def lqr_checks(study: dict, area: str = "derivatives") -> list:
    """CheckResults of a :func:`lqr_study` (bounds and reasons from the tolerance table):

    * ``lqr_gains`` (a continuous linearization's design) and ``lqr_gains_transition`` (a
      contact engine's), engine = the designer's model: |K_x - K_x,ref|_F / |K_x,ref|_F of
      each design against the exact model's, from the gains themselves;
    * ``lqr_closed_loop_radius`` (every design): the spectral radius of the exact pair's
      closed loop with the design's gains (< 1: stable);
    * per matrix entry (engine = the plant, the designer in ``where``):
      ``lqr_closed_loop_decay``, the slowest mode's simulated decay rate against its
      eigenvalue's (relative); ``lqr_closed_loop_linear``, the deviation from the exact linear
      closed loop; ``lqr_closed_loop_stop_time``, the time to stop over the horizon (inf: the
      robot did not stop)."""
    from crossval.checks.results import make_result

    designs, ref = study["designs"], study.get("reference")
    out = []
    for label, d in designs.items():
        if ref is not None and label != ref:
            value = gain_difference(d["K_x"], designs[ref]["K_x"])["total"]
            quantity = "lqr_gains" if d["how"] == "derivatives" else f"lqr_gains_{d['how']}"
            out.append(make_result(area, quantity, d["model"], f"LQR gains of {label} "
                                   f"against {ref}", value))
        out.append(make_result(area, "lqr_closed_loop_radius", d["model"],
                               f"{label}'s gains on the exact model", d["exact_radius"]))
    for label, row in study["matrix"].items():
        for plant, m in row.items():
            where = f"{label}'s LQR on {plant}, pushed at {study['push']:g} R/s"
            details = {"designer": label, "time_to_stop": m["time_to_stop"]}
            out.append(make_result(area, "lqr_closed_loop_decay", plant, where,
                                   m["decay_error"], details=details))
            out.append(make_result(area, "lqr_closed_loop_linear", plant, where,
                                   m["linear_deviation"], details=details))
            out.append(make_result(area, "lqr_closed_loop_stop_time", plant, where,
                                   m["time_to_stop"] / study["horizon"], details=details))
    return out
