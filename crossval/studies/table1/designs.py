"""The four centre-of-mass designs of Table 1 as point-mass models (paper Eq. 38-39).

All are point masses with no static mass; q is the actuator vector, shape ``(n_act,)`` or
``(N, n_act)``, and the CoM is the mass-weighted average of the points.

* ``single_pendulum``: one mass on a rod of length L = R with two actuators, a *steer* angle psi
  about the body axis z (the axis through the centre and the hanging point) and a *drive* angle
  theta about the horizontal axle that turns with psi:
  ``p = L (sin(theta) cos(psi), sin(theta) sin(psi), -cos(theta))``. The mass reaches every point
  of the sphere of radius L (the surface, not the ball: the rod length is fixed), so it "can be
  moved out to the sphere's radius at any angle". Both angles are periodic.
* ``four_sliders``: one mass per spoke, spokes along the tetrahedral directions u_i (the motor
  axes of :func:`crossval.foundations.params.motor_axes`), mass i at ``s_i u_i`` with ``s_i`` in
  [0, R]; the CoM is the average of the four points.
* ``cable_mass``: one mass anywhere in the closed tetrahedron spanned by the four cable mounts
  ``R u_i`` on the shell (cables can only pull, so the mass stays inside the mounts' hull).
* ``four_pendulums``: the robot itself, bob i at ``B_R_i (r_p cos a_i, r_p sin a_i, r_m)`` with
  the geometry of :mod:`crossval.foundations.params` (four equal masses, CoM = average of the bobs).

Each design gives its points, CoM Jacobian J(q), closed-form support function
``h(d) = max_q CoM(q) . d`` (four pendulums ``1/4 sum_i (r_m u_i.d + r_p |P_i d|)`` with
``P_i = 1 - u_i u_i^T``; sliders ``R/4 sum_i max(0, u_i.d)``; cable ``R max_i u_i.d``; single
pendulum L), a uniform sampler of its actuators (angles uniform on [0, 2 pi)^k; sliders uniform on
[0, R]^4; cable mass uniform in the tetrahedron), unconstrained coordinates for Nelder-Mead
(periodic angles as they are; sliders ``s = R (1 + sin x)/2``; cable barycentric ``softmax(x)``),
its rest configurations for a body-frame down direction v (CoM along v), and a multi-start
maximiser of CoM . d that checks the closed-form support function.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from scipy.optimize import minimize

from crossval.foundations.params import PAPER, RobotParams, motor_axes, motor_rotations

DESIGNS = ("single_pendulum", "four_sliders", "cable_mass", "four_pendulums")

_U = motor_axes()
_BR = motor_rotations()


class _Design:
    """A point-mass centre-of-mass mechanism. q has shape (n_act,) or (N, n_act)."""

    name = ""
    n_act = 0
    periodic = True
    R = 1.0
    masses = np.ones(1)
    #: True when the minimum and the maximum of :meth:`support` over unit directions are
    #: attained at symmetry directions of the tetrahedral frame, all among the test directions
    #: of :func:`_test_orientations` (each design says why, in its ``support``):
    #: :func:`~crossval.studies.table1.optimise.support_range` then reads them off those
    #: directions, with no Nelder-Mead polish
    support_extremes_at_symmetry = False

    def points(self, q: np.ndarray) -> np.ndarray:  # (N, k, 3)
        raise NotImplementedError

    def com(self, q: np.ndarray) -> np.ndarray:
        q2 = np.atleast_2d(q)
        p = self.points(q2)
        c = np.einsum("k,nki->ni", self.masses, p) / self.masses.sum()
        return c if np.ndim(q) == 2 else c[0]

    def jacobian(self, q: np.ndarray) -> np.ndarray:  # (3, n_act)
        raise NotImplementedError

    def rate_kinds(self, q: np.ndarray) -> list[str]:
        """'free', 'up' (may only increase) or 'down' per actuator at q."""
        return ["free"] * self.n_act

    def support(self, d: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.uniform(0.0, 2.0 * np.pi, (n, self.n_act))

    def from_free(self, x: np.ndarray) -> np.ndarray:
        return x

    def to_free(self, q: np.ndarray) -> np.ndarray:
        return q

    def free_point_derivatives(self, x: np.ndarray):
        """(points (k, 3), d points / d x (n_free, k, 3)) at one free-coordinate vector x, or None
        when the design has no analytic derivative (the eccentricity optimiser then falls back to
        Nelder-Mead)."""
        return None

    def rest_configs(self, v: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
        raise NotImplementedError

    def steer_family(self, v: np.ndarray) -> list[np.ndarray] | None:
        """The rest configurations for down = v over a full turn of a steering actuator, or None
        when the design has no steering actuator."""
        return None

    def maximize_along(self, d: np.ndarray, rng: np.random.Generator, n_starts: int):
        """max_q com(q) . d by multi-start L-BFGS-B with the analytic gradient J^T d."""
        bounds = None if self.periodic else [(0.0, self.R)] * self.n_act
        best = (-np.inf, None)
        for q0 in self.sample(rng, n_starts):
            r = minimize(lambda q: -(self.com(q) @ d), q0, jac=lambda q: -(self.jacobian(q).T @ d),
                         method="L-BFGS-B", bounds=bounds,
                         options={"ftol": 1e-15, "gtol": 1e-13, "maxiter": 2000})
            if -r.fun > best[0]:
                best = (float(-r.fun), r.x)
        return best


class SinglePendulum(_Design):
    name = "single_pendulum"
    n_act = 2  # (psi steer about body z, theta drive about the turned axle)

    def __init__(self, R: float = 1.0, L: float | None = None):
        self.R, self.L = R, (R if L is None else L)
        self.masses = np.ones(1)

    def points(self, q):
        psi, th = q[:, 0], q[:, 1]
        return self.L * np.stack([np.sin(th) * np.cos(psi), np.sin(th) * np.sin(psi),
                                  -np.cos(th)], -1)[:, None, :]

    def jacobian(self, q):
        psi, th = q
        return self.L * np.array([[-np.sin(th) * np.sin(psi), np.cos(th) * np.cos(psi)],
                                  [np.sin(th) * np.cos(psi), np.cos(th) * np.sin(psi)],
                                  [0.0, np.sin(th)]])

    def free_point_derivatives(self, x):
        x = np.asarray(x, dtype=float)
        # one point, the CoM itself: d p / d q = the CoM Jacobian (free coordinates = q)
        return self.points(x[None])[0], self.jacobian(x).T[:, None, :]

    support_extremes_at_symmetry = True  # constant: every direction is extremal

    def support(self, d):
        return np.full(np.atleast_2d(d).shape[0], self.L)

    def rest_configs(self, v, rng):
        th = math.acos(float(np.clip(-v[2], -1.0, 1.0)))
        if math.sin(th) < 1e-12:  # at a pole psi is free: a whole family of rest configurations
            return [np.array([psi, th]) for psi in rng.uniform(0, 2 * np.pi, 8)]
        return [np.array([math.atan2(v[1], v[0]), th])]

    def steer_family(self, v):
        """psi over 360 headings (1 degree apart) at the drive angle theta that rests on v."""
        th = math.acos(float(np.clip(-v[2], -1.0, 1.0)))
        return [np.array([psi, th]) for psi in np.linspace(0, 2 * np.pi, 361)[:-1]]


class GimbalPendulum(SinglePendulum):
    """Variant for the note only: drive about body y, then a sideways tilt about the arm's x
    axis."""

    name = "single_pendulum_gimbal"

    def points(self, q):
        th, ph = q[:, 0], q[:, 1]
        return self.L * np.stack([-np.sin(th) * np.cos(ph), np.sin(ph), -np.cos(th) * np.cos(ph)],
                                 -1)[:, None, :]

    # free_point_derivatives: inherited (one point, d p / d q = this class's jacobian)

    def jacobian(self, q):
        th, ph = q
        return self.L * np.array([[-np.cos(th) * np.cos(ph), np.sin(th) * np.sin(ph)],
                                  [0.0, np.cos(ph)],
                                  [np.sin(th) * np.cos(ph), np.cos(th) * np.sin(ph)]])


class FourSliders(_Design):
    name = "four_sliders"
    n_act = 4
    periodic = False

    def __init__(self, R: float = 1.0):
        self.R = R
        self.masses = np.ones(4)

    def points(self, q):
        return q[:, :, None] * _U[None]

    def jacobian(self, q):
        return _U.T / 4.0

    def rate_kinds(self, q):
        tol = 1e-12 * self.R
        return ["up" if s <= tol else "down" if s >= self.R - tol else "free" for s in q]

    # With c = U d (sum c_i = 0, sum c_i^2 = 4/3 |d|^2: the u_i are a tight frame),
    # h = R/4 sum max(0, c_i) = R/8 |U d|_1. Max: |c|_1 <= 2 |c|_2 = 4/sqrt(3), equality iff
    # all |c_i| = 1/sqrt(3), at d = (u_i + u_j)/|u_i + u_j|: h = R/(2 sqrt 3). Min: |U d|_1 is
    # a norm, linear on each cone of the planes u_i . d = 0, so its minimum on the sphere is at
    # a vertex of that arrangement, d along u_i x u_j (c_i = c_j = 0, |c_k| = |c_l| =
    # sqrt(2/3)): h = R sqrt(2/3) / 4.
    support_extremes_at_symmetry = True

    def support(self, d):
        d = _unit(d)
        return self.R / 4.0 * np.clip(d @ _U.T, 0.0, None).sum(-1)

    def sample(self, rng, n):
        return rng.uniform(0.0, self.R, (n, 4))

    def from_free(self, x):
        return self.R * (1.0 + np.sin(x)) / 2.0

    def free_point_derivatives(self, x):
        x = np.asarray(x, dtype=float)
        p = self.points(self.from_free(x)[None])[0]
        dp = np.zeros((4, 4, 3))
        dp[np.arange(4), np.arange(4)] = (self.R * np.cos(x) / 2.0)[:, None] * _U
        return p, dp

    def to_free(self, q):
        return np.arcsin(np.clip(2.0 * np.asarray(q) / self.R - 1.0, -1.0, 1.0))

    def rest_configs(self, v, rng):
        # s_i = R (1/2 + u_i.v / 4): interior, CoM = (R/4) sum s_i u_i = R v / 12 (tight frame).
        return [self.R * (0.5 + 0.25 * (_U @ v))]


class CableMass(_Design):
    name = "cable_mass"
    n_act = 3  # the mass position itself (the cable lengths are a smooth function of it)
    periodic = False

    def __init__(self, R: float = 1.0):
        self.R = R
        self.masses = np.ones(1)

    def points(self, q):
        return q[:, None, :]

    def jacobian(self, q):
        return np.eye(3)

    # h = R max_i c_i, c = U d: max R at d = u_i (c_i <= 1). Min R/3 at d = -u_i: if
    # M = max c_i < 1/3, then with sum c_i = 0 and c_i >= -1, sum c_i^2 <= (M + 1) sum c_i^+
    # <= (M + 1) 3 M < 4/3, against sum c_i^2 = 4/3.
    support_extremes_at_symmetry = True

    def support(self, d):
        return self.R * (_unit(d) @ _U.T).max(-1)

    def sample(self, rng, n):  # uniform in the tetrahedron: Dirichlet(1,1,1,1) barycentric weights
        return self.R * rng.dirichlet(np.ones(4), n) @ _U

    def from_free(self, x):
        x = np.atleast_2d(x)
        w = np.exp(x - x.max(-1, keepdims=True))
        q = self.R * (w / w.sum(-1, keepdims=True)) @ _U
        return q if np.ndim(x) == 2 and x.shape[0] > 1 else q[0]

    def free_point_derivatives(self, x):
        x = np.asarray(x, dtype=float)
        w = np.exp(x - x.max())
        w /= w.sum()
        c = w @ _U  # p = R sum_i w_i u_i, w = softmax(x): d p / d x_j = R w_j (u_j - c)
        return self.R * c[None], (self.R * w[:, None] * (_U - c))[:, None, :]

    def to_free(self, q):
        # barycentric weights w with sum w_i u_i = q / R, sum w_i = 1: w_i = 1/4 + (3/4) u_i.q/R
        w = np.clip(0.25 + 0.75 * (_U @ np.asarray(q)) / self.R, 1e-12, None)
        return np.log(w)

    def rest_configs(self, v, rng):
        return [self.R * v / 6.0]  # inradius is R/3: interior

    def maximize_along(self, d, rng, n_starts):
        """max over the tetrahedron of p . d by multi-start SLSQP (faces u_i . p >= -R/3)."""
        cons = [{"type": "ineq", "fun": lambda p, i=i: self.R / 3.0 + _U[i] @ p,
                 "jac": lambda p, i=i: _U[i]} for i in range(4)]
        best = (-np.inf, None)
        for p0 in self.sample(rng, n_starts):
            r = minimize(lambda p: -(p @ d), p0, jac=lambda p: -d, method="SLSQP",
                         constraints=cons, options={"ftol": 1e-15, "maxiter": 500})
            feasible = np.all(self.R / 3.0 + _U @ r.x >= -1e-12)
            if feasible and -r.fun > best[0]:
                best = (float(-r.fun), r.x)
        return best


class FourPendulums(_Design):
    name = "four_pendulums"
    n_act = 4

    def __init__(self, params: RobotParams = PAPER):
        self.params = params
        self.R, self.r_m, self.r_p = params.R, params.r_m, params.r_p
        self.masses = np.full(4, params.m)

    def points(self, q):
        loc = _stack3(self.r_p * np.cos(q), self.r_p * np.sin(q), self.r_m)
        if q.shape[0] < 256:  # the optimisers' single configurations: as always computed
            return np.einsum("kij,nkj->nki", _BR, loc)
        out = np.empty_like(loc)
        for k in range(4):  # large samples: bob k's B_R_k loc_k as one (N, 3) @ (3, 3) product
            out[:, k] = loc[:, k] @ _BR[k].T
        return out

    def jacobian(self, q):
        loc = _stack3(-self.r_p * np.sin(q), self.r_p * np.cos(q), 0.0)
        return np.einsum("kij,kj->ik", _BR, loc) / 4.0

    def jacobian_derivative(self, q):
        """(3, 4): d^2 CoM / d a_k^2 (bob k moves with a_k only, so the Hessian is diagonal)."""
        loc = _stack3(-self.r_p * np.cos(q), -self.r_p * np.sin(q), 0.0)
        return np.einsum("kij,kj->ik", _BR, loc) / 4.0

    def free_point_derivatives(self, x):
        x = np.asarray(x, dtype=float)
        c, s = np.cos(x), np.sin(x)
        p = np.einsum("kij,kj->ki", _BR, _stack3(self.r_p * c, self.r_p * s, self.r_m))
        dp = np.zeros((4, 4, 3))  # bob k moves with a_k only
        dp[np.arange(4), np.arange(4)] = np.einsum(
            "kij,kj->ki", _BR, _stack3(-self.r_p * s, self.r_p * c, 0.0))
        return p, dp

    # h = 1/4 sum (r_m c_i + r_p sin theta_i), c_i = u_i . d = cos theta_i, and sum c_i = 0:
    # the r_m term vanishes. Max: sum sqrt(1 - c_i^2) is concave in c_i^2 with sum c_i^2 = 4/3,
    # so <= 4 sqrt(2/3) (Jensen), equality iff all c_i^2 = 1/3, at d = (u_i + u_j)/|u_i + u_j|:
    # h = r_p sqrt(2/3). Min: at d = ±u_i, h = 3 r_p sqrt(8/9) / 4, the closed-form minimum
    # (the Nelder-Mead search from the best of the test directions finds no lower value; tests
    # check it against that search).
    support_extremes_at_symmetry = True

    def support(self, d):
        """h(d) = 1/4 sum_i (r_m c_i + r_p sin theta_i), with sin theta_i = |d x u_i| rather than
        sqrt(1 - c_i^2): at d = ±u_i, where the minimum is, c_i = 1 up to an ulp and
        sqrt(1 - c_i^2) turns that ulp into 1.5e-8 (3e-9 of h), which a BLAS kernel's rounding
        of d . u_i decides (one direction and a batch of them differed so on an AMD EPYC); the
        cross product's norm is accurate to an ulp at every angle."""
        d = _unit(d)
        c = d @ _U.T
        sin = np.linalg.norm(np.cross(d[:, None, :], _U[None, :, :]), axis=-1)
        return 0.25 * (self.r_m * c.sum(-1) + self.r_p * sin.sum(-1))

    def rest_configs(self, v, rng):
        """Up to three rest configurations, each the Moore-Penrose Newton limit
        (:meth:`rest_newton`) from one of 12 seeded uniform starts (stops at the first whose
        horizontal Jacobian has rank 2).

        The rest set ``{q : W c(q) = 0}`` (W the horizontal basis of v) is a 2-dimensional
        surface in the 4 angles, so *which* member a solver returns is a matter of definition.
        The member used here is the limit of full Newton steps with the minimum-norm
        (pseudo-inverse) correction from the start, converged to machine precision: a
        deterministic function of the start, independent of solver tolerances and trust-region
        heuristics. (The scipy ``least_squares`` solution used before depended on the solver's
        path: from the same starts and acceptance test, ``method="trf"`` gave a worst reach of
        0.114987, ``method="dogbox"`` 0.113858 at another orientation; this definition gives
        0.016424 at the edge direction v = (u_2 + u_4) / |u_2 + u_4|, still ``omni``.)"""
        w1, w2 = _horizontal_basis(v)
        W = np.stack([w1, w2])
        out = []
        for q0 in self.sample(rng, 12):
            q = self.rest_newton(W, q0)
            if q is None or self.com(q) @ v <= 1e-3 * self.R:
                continue
            out.append(q)
            if np.linalg.svd(W @ self.jacobian(q), compute_uv=False)[1] > 1e-6 * self.R \
                    or len(out) >= 3:
                break
        return out

    def rest_newton(self, W: np.ndarray, q0: np.ndarray, max_iter: int = 60):
        """The limit of ``q <- q - (W J)^+ W c(q)`` from q0 (Newton with the minimum-norm step,
        analytic Jacobian), or None when it does not reach ``max |W c| < 1e-12 R``.

        Iterates until the residual stops decreasing (machine precision; convergence is
        quadratic near the surface), at most ``max_iter`` steps."""
        q = np.array(q0, dtype=float)
        res = W @ self.com(q)
        size = float(np.max(np.abs(res)))
        for _ in range(max_iter):
            A = W @ self.jacobian(q)
            try:  # the minimum-norm solution of A step = res
                step = A.T @ np.linalg.solve(A @ A.T, res)
            except np.linalg.LinAlgError:
                return None
            q_new = q - step
            res_new = W @ self.com(q_new)
            size_new = float(np.max(np.abs(res_new)))
            if size < 1e-14 * self.R and not size_new < size:
                break  # at machine precision: the step no longer reduces the residual
            q, res, size = q_new, res_new, size_new
            if size == 0.0:
                break
        return q if size < 1e-12 * self.R else None


def _stack3(x: np.ndarray, y: np.ndarray, z) -> np.ndarray:
    """``np.stack([x, y, z], -1)`` for arrays x, y of one shape and z an array of that shape
    or a scalar (the same array, without np.stack's overhead: the optimisers call it often)."""
    out = np.empty(x.shape + (3,))
    out[..., 0], out[..., 1], out[..., 2] = x, y, z
    return out


def _unit(d: np.ndarray) -> np.ndarray:
    d = np.atleast_2d(np.asarray(d, dtype=float))
    # np.linalg.norm(d, axis=-1, keepdims=True) written out: the same reduction
    return d / np.sqrt(np.add.reduce(d * d, axis=-1, keepdims=True))


def _horizontal_basis(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An orthonormal basis (w1, w2) of the plane perpendicular to the unit vector v."""
    # the cross products written out (the same operations as np.cross, without its overhead)
    v0, v1, v2 = np.asarray(v, dtype=float).tolist()
    b0, b1, b2 = (1.0, 0.0, 0.0) if abs(v0) < 0.9 else (0.0, 1.0, 0.0)
    w1 = np.array([v1 * b2 - v2 * b1, v2 * b0 - v0 * b2, v0 * b1 - v1 * b0])
    w1 /= math.sqrt(w1.dot(w1))  # np.linalg.norm(w1), without its overhead: the same dot
    a0, a1, a2 = w1.tolist()
    return w1, np.array([v1 * a2 - v2 * a1, v2 * a0 - v0 * a2, v0 * a1 - v1 * a0])


def _row_norms(x: np.ndarray) -> np.ndarray:
    """|x_i| of each row of x (N, 3), each as ``np.linalg.norm`` of that row gives it (the same
    dot product: a batched (1, 3) @ (3, 1) product is one BLAS dot per row)."""
    return np.sqrt((x[:, None, :] @ x[:, :, None])[:, 0, 0])


def _horizontal_bases(v: np.ndarray) -> np.ndarray:
    """:func:`_horizontal_basis` of each row of v (N, 3), stacked (N, 2, 3): the same
    operations elementwise, so the same numbers."""
    v0, v1, v2 = v[:, 0], v[:, 1], v[:, 2]
    first = np.abs(v0) < 0.9
    b0, b1, b2 = np.where(first, 1.0, 0.0), np.where(first, 0.0, 1.0), 0.0
    w1 = np.stack([v1 * b2 - v2 * b1, v2 * b0 - v0 * b2, v0 * b1 - v1 * b0], 1)
    w1 /= _row_norms(w1)[:, None]
    a0, a1, a2 = w1[:, 0], w1[:, 1], w1[:, 2]
    w2 = np.stack([v1 * a2 - v2 * a1, v2 * a0 - v0 * a2, v0 * a1 - v1 * a0], 1)
    return np.stack([w1, w2], 1)


def _test_orientations(rng: np.random.Generator, n: int) -> np.ndarray:
    """n seeded Fibonacci-sphere directions plus the symmetry directions of the tetrahedral frame
    (±e_x, ±e_y, ±e_z, ±u_i, ±(u_i + u_j) and ±u_i x u_j, normalised)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = i * math.pi * (3.0 - math.sqrt(5.0)) + rng.uniform(0, 2 * np.pi)
    fib = np.stack([np.sqrt(1 - z**2) * np.cos(phi), np.sqrt(1 - z**2) * np.sin(phi), z], 1)
    special = [np.eye(3), -np.eye(3), _U, -_U]
    for i, j in itertools.combinations(range(4), 2):
        special.append(_unit(np.array([_U[i] + _U[j], -_U[i] - _U[j], np.cross(_U[i], _U[j]),
                                       -np.cross(_U[i], _U[j])])))
    return np.concatenate([fib] + special, 0)


def make_designs(params: RobotParams = PAPER) -> dict[str, _Design]:
    """The four designs, the point-mass ones scaled to the robot's radius."""
    return {"single_pendulum": SinglePendulum(params.R), "four_sliders": FourSliders(params.R),
            "cable_mass": CableMass(params.R), "four_pendulums": FourPendulums(params)}
