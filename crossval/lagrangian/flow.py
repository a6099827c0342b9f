"""The exact model's variational flow: the transition Jacobians of xdot = f(x, tau) over an interval.

Paper coordinates (:mod:`crossval.lagrangian`): the state x = (q, qd) (18,), tau (4,) on a1..a4,
held constant over the interval. With A_x = df/dx and B_x = df/dtau the exact linearization
(:func:`crossval.lagrangian.derivatives.linearization`), the flow's Jacobians
Phi(t) = dx(t)/dx(0) (18, 18) and Gamma(t) = dx(t)/dtau (18, 4) solve the variational equations

    x' = f(x, tau),   Phi' = A_x(x(t)) Phi,   Gamma' = A_x(x(t)) Gamma + B_x(x(t)),
    Phi(0) = I,       Gamma(0) = 0,

integrated together (414 states) by solve_ivp's DOP853 (:func:`exact_transition`).

The admissible states. f is defined on all of R^18 (the KKT rows A qdd + Adot qd = 0 keep
d/dt (A(q) qd) = 0, whatever A qd is), but the rolling model's states are those of the manifold
S = {(q, qd): A(q) qd = 0} (2 rows; locked, also E qd = 0 and the pendulum angles fixed). The
first-order admissible directions at x = (q, qd) are the null space of the 2 x 18 matrix

    C(q, qd) = [ d(A qd)/dq,  A(q) ],   d(A qd)/dq [j, l] = sum_k dA_jk/dq_l qd_k,

16 directions (all 9 q directions and qd in null(A) at qd = 0); locked, C gains the rows
[0, E] (a_dot = 0) and [E, 0] (the angles held: the lock's angles are the body's shape, not
a state), 8 directions. :func:`admissible_basis` returns an orthonormal basis V of it (SVD).
The exact flow maps S into S, so Phi V lies in the admissible directions at x(t).

Discrete eigenvalues (:func:`discrete_oscillation_frequencies`): a one-step map Phi over dt
has eigenvalues mu = exp(lambda dt); lambda = log(mu) / dt (principal branch) gives the
continuous eigenvalues, and the oscillatory modes are those with Im lambda > floor, in the
conventions of :func:`crossval.lagrangian.derivatives.oscillation_frequencies`. A map over a
duration T longer than half a period needs the branch: (arg mu + 2 pi k) / T with k the whole
turns (:func:`discrete_frequency`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from crossval.errors import ParameterError
from crossval.foundations.conventions import euler_zxz_to_matrix
from crossval.foundations.params import PAPER, RobotParams, motor_rotations
from crossval.foundations.validation import positive_time, vector
from crossval.lagrangian import derivatives as D

#: DOP853 tolerances of :func:`exact_transition` (Phi's entries are O(1), |x| O(10)).
RTOL = 1e-12
ATOL = 1e-12
#: E (4, 9): the pendulum rows of the lock.
_E = np.hstack([np.zeros((4, 5)), np.eye(4)])


@dataclass(frozen=True)
class Transition:
    """The Jacobians of one interval of a model's motion, in paper coordinates x = (q, qd).

    Attributes:
        A: (18, 18) d x_{k+steps} / d x_k.
        B: (18, 4) d x_{k+steps} / d tau (tau held over the interval).
        dt: the step (s); ``steps``: how many; ``duration`` = dt * steps.
        method: how A and B were obtained; ``eps``: its perturbation size (paper units; 0 for
            an integration of the variational equations).
        settings: the model's settings that ran (integrator, contact, tolerances).
        x0, x1: (18,) the state at the start and at the end of the interval.
    """

    A: np.ndarray
    B: np.ndarray
    dt: float
    steps: int
    method: str
    eps: float
    settings: dict = field(default_factory=dict)
    x0: np.ndarray | None = None
    x1: np.ndarray | None = None

    @property
    def duration(self) -> float:
        return self.dt * self.steps


def _rhs(tau: np.ndarray, params: RobotParams, locked: bool, variant: str):
    def rhs(t, y):
        q, qd = y[:9], y[9:18]
        d = D.acceleration_derivatives(q, qd, tau, params, variant, locked=locked)
        A_x, B_x = D.state_matrices(d)
        Phi = y[18:342].reshape(18, 18)
        Gam = y[342:].reshape(18, 4)
        return np.concatenate([qd, d.qdd, (A_x @ Phi).ravel(), (A_x @ Gam + B_x).ravel()])
    return rhs


def exact_transition(q, qd, tau, duration: float, params: RobotParams = PAPER, *,
                     locked: bool = False, variant: str = "corrected", rtol: float = RTOL,
                     atol: float = ATOL) -> Transition:
    """The exact model's Transition over ``duration`` (s) from (q, qd) with constant ``tau``:
    the variational equations (module docstring) by DOP853 at ``rtol``, ``atol``. ``dt`` is
    ``duration`` (one interval, steps = 1). SingularConfiguration at gimbal lock."""
    from scipy.integrate import solve_ivp

    q, qd, tau = vector(q, 9, "q"), vector(qd, 9, "qd"), vector(tau, 4, "tau")
    duration = positive_time(duration, "duration")
    if not isinstance(locked, (bool, np.bool_)):
        raise ParameterError(f"locked: {locked!r} must be True or False")
    y0 = np.concatenate([q, qd, np.eye(18).ravel(), np.zeros(72)])
    sol = solve_ivp(_rhs(tau, params, bool(locked), variant), (0.0, duration), y0,
                    method="DOP853", rtol=rtol, atol=atol)
    if not sol.success:
        raise ParameterError(f"exact_transition: the integration failed ({sol.message})")
    y = sol.y[:, -1]
    return Transition(y[18:342].reshape(18, 18).copy(), y[342:].reshape(18, 4).copy(),
                      duration, 1, "variational equations, DOP853", 0.0,
                      {"integrator": "DOP853", "rtol": rtol, "atol": atol, "variant": variant,
                       "locked": bool(locked), "nfev": int(sol.nfev)},
                      np.concatenate([q, qd]), y[:18].copy())


def resting_state(angles=(0.0, math.pi / 2, 0.0)) -> np.ndarray:
    """q (9,) at rest on the ground with the shell at z-x-z ``angles`` and the pendulums
    hanging: bob i at the lowest point of its circle, a_i = atan2(y_i . d_B, x_i . d_B) with
    d_B = W_R_B^T (0, 0, -1) and x_i, y_i the first two axes of motor frame i (paper Eq. 3-5:
    the bob sits at r_p (cos a_i x_i + sin a_i y_i) + r_m z_i). Each bob's gravity torque about
    its axis is then zero and the centre of mass lies below the centre: an equilibrium
    (qdd = 0 at qd = 0, tau = 0) of every robot (the angles depend on the motor frames alone)."""
    a = vector(angles, 3, "angles")
    d_B = euler_zxz_to_matrix(*a).T @ np.array([0.0, 0.0, -1.0])
    R_i = motor_rotations()
    alpha = np.arctan2(R_i[:, :, 1] @ d_B, R_i[:, :, 0] @ d_B)
    return np.concatenate([a, [0.0, 0.0], alpha])


def constraint_rows(q, qd, params: RobotParams = PAPER, *, locked: bool = False) -> np.ndarray:
    """C (2, 18) (locked: (10, 18)) whose null space is the admissible directions at (q, qd)
    (module docstring)."""
    q, qd = vector(q, 9, "q"), vector(qd, 9, "qd")
    t = D.terms(q, qd, params)
    C = np.hstack([np.einsum("jkl,k->jl", t.dA, qd), t.A])
    if locked:
        C = np.vstack([C, np.hstack([np.zeros((4, 9)), _E]), np.hstack([_E, np.zeros((4, 9))])])
    return C


def admissible_basis(q, qd, params: RobotParams = PAPER, *, locked: bool = False) -> np.ndarray:
    """An orthonormal basis V (18, 16) (locked: (18, 8)) of the first-order admissible
    directions at (q, qd): the null space of :func:`constraint_rows` by SVD."""
    C = constraint_rows(q, qd, params, locked=locked)
    _, s, Vt = np.linalg.svd(C)
    rank = int(np.sum(s > 1e-12 * s[0]))
    return Vt[rank:].T.copy()


def discrete_eigenvalues(Phi: np.ndarray, dt: float) -> np.ndarray:
    """lambda = log(mu) / dt (complex, principal branch) of the eigenvalues mu of ``Phi``."""
    dt = positive_time(dt, "dt")
    mu = np.linalg.eigvals(np.asarray(Phi, dtype=float))
    return np.log(mu.astype(complex)) / dt


def discrete_oscillation_frequencies(Phi: np.ndarray, dt: float, floor: float) -> np.ndarray:
    """The angular frequencies (rad/s, ascending) of a one-step map's oscillatory modes:
    Im lambda of lambda = log(mu) / dt with Im lambda > ``floor`` (rad/s; one of each
    conjugate pair), as :func:`crossval.lagrangian.derivatives.oscillation_frequencies` does
    for A_x. ``floor`` keeps out the neutral modes (mu near 1)."""
    if not (isinstance(floor, (int, float)) and math.isfinite(floor) and floor >= 0):
        raise ParameterError(f"floor: {floor!r} must be a finite number >= 0")
    lam = discrete_eigenvalues(Phi, dt)
    return np.sort(lam.imag[lam.imag > floor])


def discrete_frequency(mu: complex, duration: float, guess: float | None = None) -> float:
    """The angular frequency (rad/s, >= 0) of the mode of a map over ``duration`` (s) with
    eigenvalue ``mu`` (one of a conjugate pair): |arg mu| / duration (the principal branch,
    right while the frequency is below pi / duration), or with ``guess`` (rad/s) the branch
    (+-arg mu + 2 pi k) / duration nearest it (a map longer than half the period: k is the
    number of whole turns, which a shorter map's estimate fixes; right where the guess is within
    min(|arg mu|, pi - |arg mu|) / duration of the frequency, the sign of arg mu being the
    conjugate pair's)."""
    duration = positive_time(duration, "duration")
    a = abs(float(np.angle(complex(mu))))
    if guess is None:
        return a / duration
    turns = guess * duration / (2 * math.pi)
    cands = [(s * a + 2 * math.pi * round(turns - s * a / (2 * math.pi))) / duration
             for s in (1.0, -1.0)]
    return min(cands, key=lambda w: abs(w - guess))


def reduced(Phi: np.ndarray, V0: np.ndarray, V1: np.ndarray | None = None) -> np.ndarray:
    """V1^+ Phi V0: a map restricted to the admissible directions V0 at its start, read in the
    basis V1 at its end (default V0; orthonormal bases, so V1^+ = V1^T)."""
    V1 = V0 if V1 is None else V1
    return V1.T @ np.asarray(Phi, dtype=float) @ V0
