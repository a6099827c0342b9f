"""The paper's comparison table (Table 1, Sect. 5), computed from small parametric models.

Four centre-of-mass designs, all point masses with no static mass (paper Eq. 38-39):

* ``single_pendulum``: one mass on a rod of length L = R with two actuators, a *steer* angle psi
  about the body axis z (the axis through the centre and the hanging point) and a *drive* angle
  theta about the horizontal axle that turns with psi:
  ``p = L (sin(theta) cos(psi), sin(theta) sin(psi), -cos(theta))``. The mass reaches every point
  of the sphere of radius L (the surface, not the ball: the rod length is fixed), so it "can be
  moved out to the sphere's radius at any angle". Both angles are periodic.
* ``four_sliders``: one mass per spoke, spokes along the tetrahedral directions u_i (the motor axes
  of :func:`crossval.foundations.params.motor_axes`), mass i at ``s_i u_i`` with ``s_i`` in [0, R]; the CoM is
  the average of the four points.
* ``cable_mass``: one mass anywhere in the closed tetrahedron spanned by the four cable mounts
  ``R u_i`` on the shell (cables can only pull, so the mass stays inside the mounts' hull).
* ``four_pendulums``: the robot itself, bob i at ``B_R_i (r_p cos a_i, r_p sin a_i, r_m)`` with
  the geometry of :mod:`crossval.foundations.params` (four equal masses, CoM = average of the bobs).

Definitions (the paper gives none precisely; these are the readings computed here)
---------------------------------------------------------------------------------

Directionality.
    A *rest configuration* is an actuator configuration together with a body orientation in which
    the moving-mass CoM lies directly below the centre (the down direction v is a body-frame unit
    vector). The instantly available horizontal CoM velocities are the image of the feasible
    actuator-rate set (``|rate_k| <= 1``, one-sided at an actuator bound) under ``P_v J(q)``, with J
    the CoM Jacobian and ``P_v = 1 - v v^T``. Its worst-direction *reach*
    ``min_{|d|=1, d.v=0} max_rate d . P_v J rate`` is computed exactly (support function of a 2-D
    zonotope, minimised over its edge normals). A design is

    * ``omni`` when for EVERY resting orientation v there is a rest configuration with reach > 0
      (a rolling torque can then be started instantly in every horizontal direction);
    * ``steered`` when for some orientation every rest configuration has rank 1 (one rolling axis
      only), and the other actuator turns that axis through every heading;
    * ``restricted`` otherwise.

    Orientations tested: a seeded Fibonacci sphere plus the symmetry directions (±e_x, ±e_y, ±e_z,
    ±u_i, edge and face directions). The single pendulum resting upright on its steering axis
    (v = -e_z) has rank 1 (d p / d psi = 0 at the bottom), hence ``steered``. A gimbal pendulum
    (drive about the axle plus a sideways tilt) is rank 2 there: it would be ``omni`` under the same
    definition (recorded in the result as a note). The four pendulums do have isolated singular rest
    configurations (rank 1, found by optimisation and recorded), but not a whole orientation of them.

Torque arm.
    ``r_T(d) = h(d) / R`` with ``h(d) = max_config CoM . d`` the support function of the
    moving-mass CoM set, for a horizontal direction d. Horizontal is relative to the body's
    orientation; reading A (primary) lets the body take every orientation, so d ranges over the
    whole unit sphere of body directions; this is also what one fixed orientation with two motor
    axes horizontal gives (its horizontal circle passes through all the extremal directions).
    Reading B fixes motor axis 1 vertical (d ⊥ u_1). Reading C replaces the support function by the
    radial function (the CoM exactly along d), evaluated on the symmetry axes. Support functions
    are computed in closed form (four pendulums: ``h(d) = 1/4 sum_i (r_m u_i.d + r_p |P_i d|)``;
    sliders ``R/4 sum_i max(0, u_i.d)``; cable ``R max_i u_i.d``; single pendulum L) and, per
    direction, by a seeded multi-start optimiser over the actuators.

Eccentricity.
    ``e = sqrt(1 - (I_min/I_max)^2)`` of the point-mass inertia ``sum m (|p|^2 1 - p p^T)`` about
    the centre (plus the static isotropic inertia for the prototype). Extremes by seeded
    multi-start Nelder-Mead over unconstrained coordinates (periodic angles; sliders
    ``s = R (1 + sin x)/2``; cable barycentric ``softmax(x)``) started from the best samples, and the
    mean under uniform sampling of the actuator positions (angles uniform on [0, 2 pi)^k; sliders
    uniform on [0, R]^4; cable mass uniform in the tetrahedron) with its Monte-Carlo standard
    error. A zero inertia tensor (the cable mass at the centre) has no axis; the paper's 0 % there
    is recorded as a convention.

Verdicts: a printed integer percentage p is reproduced by values in [p - 0.5, p + 0.5) %;
"about 20 %" (prototype torque arm) is read to one significant figure, [15, 25) %.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import platform
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy
from scipy.optimize import brentq, least_squares, minimize, minimize_scalar

from crossval.errors import CrossvalError, ParameterError
from crossval.foundations.params import PAPER, PROTOTYPE, RobotParams, motor_axes, motor_rotations
from crossval.checks.tolerances import TOLERANCES, Tolerance  # noqa: F401 (Tolerance re-exported)

#: This module's entries of the project's one tolerance table (crossval/tolerances.py).
TABLE1_TOLERANCES = [t for t in TOLERANCES.values() if t.quantity.startswith("table1_")]

DEFAULT_SEED = 20161
DEFAULT_N_SAMPLES = 200_000
DESIGNS = ("single_pendulum", "four_sliders", "cable_mass", "four_pendulums")

_U = motor_axes()
_BR = motor_rotations()


# ---------------------------------------------------------------------------------------------
# the four designs
# ---------------------------------------------------------------------------------------------
class _Design:
    """A point-mass centre-of-mass mechanism. q has shape (n_act,) or (N, n_act)."""

    name = ""
    n_act = 0
    periodic = True
    R = 1.0
    masses = np.ones(1)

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

    def rest_configs(self, v: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
        raise NotImplementedError

    def maximize_along(self, d: np.ndarray, rng: np.random.Generator, n_starts: int):
        """max_q com(q) . d by multi-start L-BFGS-B with the analytic gradient J^T d."""
        bounds = None if self.periodic else [(0.0, self.R)] * self.n_act
        best = (-np.inf, None)
        for q0 in self.sample(rng, n_starts):
            r = minimize(lambda q: -(self.com(q) @ d), q0, jac=lambda q: -(self.jacobian(q).T @ d),
                         method="L-BFGS-B", bounds=bounds,
                         options=dict(ftol=1e-15, gtol=1e-13, maxiter=2000))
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
        return self.L * np.stack([np.sin(th) * np.cos(psi), np.sin(th) * np.sin(psi), -np.cos(th)],
                                 -1)[:, None, :]

    def jacobian(self, q):
        psi, th = q
        return self.L * np.array([[-np.sin(th) * np.sin(psi), np.cos(th) * np.cos(psi)],
                                  [np.sin(th) * np.cos(psi), np.cos(th) * np.sin(psi)],
                                  [0.0, np.sin(th)]])

    def support(self, d):
        return np.full(np.atleast_2d(d).shape[0], self.L)

    def rest_configs(self, v, rng):
        th = math.acos(float(np.clip(-v[2], -1.0, 1.0)))
        if math.sin(th) < 1e-12:  # at a pole psi is free: a whole family of rest configurations
            return [np.array([psi, th]) for psi in rng.uniform(0, 2 * np.pi, 8)]
        return [np.array([math.atan2(v[1], v[0]), th])]


class GimbalPendulum(SinglePendulum):
    """Variant for the note only: drive about body y, then a sideways tilt about the arm's x axis."""

    name = "single_pendulum_gimbal"

    def points(self, q):
        th, ph = q[:, 0], q[:, 1]
        return self.L * np.stack([-np.sin(th) * np.cos(ph), np.sin(ph), -np.cos(th) * np.cos(ph)],
                                 -1)[:, None, :]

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

    def support(self, d):
        d = _unit(d)
        return self.R / 4.0 * np.clip(d @ _U.T, 0.0, None).sum(-1)

    def sample(self, rng, n):
        return rng.uniform(0.0, self.R, (n, 4))

    def from_free(self, x):
        return self.R * (1.0 + np.sin(x)) / 2.0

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

    def support(self, d):
        return self.R * (_unit(d) @ _U.T).max(-1)

    def sample(self, rng, n):  # uniform in the tetrahedron: Dirichlet(1,1,1,1) barycentric weights
        return self.R * rng.dirichlet(np.ones(4), n) @ _U

    def from_free(self, x):
        x = np.atleast_2d(x)
        w = np.exp(x - x.max(-1, keepdims=True))
        q = self.R * (w / w.sum(-1, keepdims=True)) @ _U
        return q if np.ndim(x) == 2 and x.shape[0] > 1 else q[0]

    def to_free(self, q):
        # barycentric weights w with sum w_i u_i = q / R, sum w_i = 1: w_i = 1/4 + (3/4) u_i.q/R
        w = np.clip(0.25 + 0.75 * (_U @ np.asarray(q)) / self.R, 1e-12, None)
        return np.log(w)

    def rest_configs(self, v, rng):
        return [self.R * v / 6.0]  # inradius is R/3: interior

    def maximize_along(self, d, rng, n_starts):
        cons = [{"type": "ineq", "fun": lambda p, i=i: self.R / 3.0 + _U[i] @ p,
                 "jac": lambda p, i=i: _U[i]} for i in range(4)]
        best = (-np.inf, None)
        for p0 in self.sample(rng, n_starts):
            r = minimize(lambda p: -(p @ d), p0, jac=lambda p: -d, method="SLSQP",
                         constraints=cons, options=dict(ftol=1e-15, maxiter=500))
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
        loc = np.stack([self.r_p * np.cos(q), self.r_p * np.sin(q), np.full(q.shape, self.r_m)], -1)
        return np.einsum("kij,nkj->nki", _BR, loc)

    def jacobian(self, q):
        loc = np.stack([-self.r_p * np.sin(q), self.r_p * np.cos(q), np.zeros(4)], -1)
        return np.einsum("kij,kj->ik", _BR, loc) / 4.0

    def support(self, d):
        d = _unit(d)
        c = d @ _U.T
        return 0.25 * (self.r_m * c.sum(-1) + self.r_p * np.sqrt(np.clip(1.0 - c**2, 0, None)).sum(-1))

    def rest_configs(self, v, rng):
        w1, w2 = _horizontal_basis(v)
        out = []
        for q0 in self.sample(rng, 12):
            r = least_squares(lambda q: np.array([self.com(q) @ w1, self.com(q) @ w2]), q0,
                              jac=lambda q: np.array([w1 @ self.jacobian(q), w2 @ self.jacobian(q)]),
                              xtol=1e-15, ftol=1e-15, gtol=1e-15)
            c = self.com(r.x)
            if np.max(np.abs(r.fun)) < 1e-12 * self.R and c @ v > 1e-3 * self.R:
                out.append(r.x)
                w = np.stack([w1, w2]) @ self.jacobian(r.x)
                if np.linalg.svd(w, compute_uv=False)[1] > 1e-6 * self.R or len(out) >= 3:
                    break
        return out


def _unit(d: np.ndarray) -> np.ndarray:
    d = np.atleast_2d(np.asarray(d, dtype=float))
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _horizontal_basis(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([1.0, 0.0, 0.0]) if abs(v[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    w1 = np.cross(v, a)
    w1 /= np.linalg.norm(w1)
    return w1, np.cross(v, w1)


def make_designs(params: RobotParams = PAPER) -> dict[str, _Design]:
    """The four designs, the point-mass ones scaled to the robot's radius."""
    return {"single_pendulum": SinglePendulum(params.R), "four_sliders": FourSliders(params.R),
            "cable_mass": CableMass(params.R), "four_pendulums": FourPendulums(params)}


# ---------------------------------------------------------------------------------------------
# directionality
# ---------------------------------------------------------------------------------------------
def planar_reach(G: np.ndarray, kinds: list[str]) -> float:
    """min over unit d of max over feasible rates of d . (G rate); G is (2, n), |rate_k| <= 1.

    The inner max is the support function of the zonotope sum_k segment_k (segment [-g, g] for a
    free actuator, [0, g] for one at its lower bound, [-g, 0] at its upper bound); the minimum of a
    polygon's support function over the circle lies on an edge normal, i.e. perpendicular to a g_k.
    Positive iff every horizontal direction is instantly available.
    """
    norms = np.linalg.norm(G, axis=0)
    live = norms > 1e-14 * max(1.0, norms.max(initial=0.0))
    if not np.any(live):
        return 0.0
    perp = np.stack([-G[1, live], G[0, live]], 0) / norms[live]
    D = np.concatenate([perp, -perp], 1).T  # candidate directions (m, 2)
    x = D @ G  # (m, n)
    h = np.zeros(D.shape[0])
    for k, kind in enumerate(kinds):
        h += np.abs(x[:, k]) if kind == "free" else np.clip(x[:, k] if kind == "up" else -x[:, k], 0, None)
    return float(h.min())


def _rest_analysis(design: _Design, q: np.ndarray, v: np.ndarray) -> dict[str, Any]:
    w1, w2 = _horizontal_basis(v)
    G = np.stack([w1, w2]) @ design.jacobian(q)
    s = np.linalg.svd(G, compute_uv=False)
    rank = int(np.sum(s > 1e-9 * max(s[0], 1e-300))) if s[0] > 1e-14 else 0
    reach = planar_reach(G, design.rate_kinds(q)) / design.R
    line = None
    if rank == 1:  # the one available horizontal axis, as a heading angle mod pi
        u, _, _ = np.linalg.svd(G)
        line = math.atan2(u[1, 0], u[0, 0]) % math.pi
    return {"rank": rank, "reach": reach, "sigma_min": float(s[-1] / design.R), "line": line,
            "basis": (w1, w2)}


def _test_orientations(rng: np.random.Generator, n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = i * math.pi * (3.0 - math.sqrt(5.0)) + rng.uniform(0, 2 * np.pi)
    fib = np.stack([np.sqrt(1 - z**2) * np.cos(phi), np.sqrt(1 - z**2) * np.sin(phi), z], 1)
    special = [np.eye(3), -np.eye(3), _U, -_U]
    for i, j in itertools.combinations(range(4), 2):
        special.append(_unit(np.array([_U[i] + _U[j], -_U[i] - _U[j], np.cross(_U[i], _U[j]),
                                       -np.cross(_U[i], _U[j])])))
    return np.concatenate([fib] + special, 0)


def directionality(design: _Design, rng: np.random.Generator, n_orient: int = 48,
                   n_generic: int = 2000) -> dict[str, Any]:
    """Directionality of a design (see the module docstring for the definition)."""
    tol = 1e-9
    worst = None
    for v in _test_orientations(rng, n_orient):
        configs = design.rest_configs(v, rng)
        if not configs:
            raise CrossvalError(f"{design.name}: no rest configuration found for down = {v}")
        results = [_rest_analysis(design, q, v) for q in configs]
        best = max(results, key=lambda r: r["reach"])
        if worst is None or best["reach"] < worst["best"]["reach"]:
            worst = {"v": v, "best": best, "all": results}
    verdict = "omni"
    steer = None
    if worst["best"]["reach"] <= tol:
        ranks = [r["rank"] for r in worst["all"]]
        verdict = "restricted"
        if min(ranks) >= 1 and design.name.startswith("single_pendulum"):
            # the one rolling axis at this orientation, over the family turned by the steer angle
            v = worst["v"]
            th = math.acos(float(np.clip(-v[2], -1.0, 1.0)))
            lines = np.sort([_rest_analysis(design, np.array([psi, th]), v)["line"]
                             for psi in np.linspace(0, 2 * np.pi, 361)[:-1]])
            gaps = np.diff(np.concatenate([lines, [lines[0] + math.pi]]))
            steer = {"headings_tested": 360, "max_heading_gap_deg": float(np.degrees(gaps.max()))}
            if gaps.max() < math.radians(1.5):
                verdict = "steered"
    # generic rest configurations: uniform actuator samples, each resting with its CoM down
    q = design.sample(rng, n_generic)
    c = design.com(q)
    full = 0
    counted = 0
    min_sigma = np.inf
    for qi, ci in zip(q, c):
        n = np.linalg.norm(ci)
        if n < 1e-9 * design.R:
            continue
        r = _rest_analysis(design, qi, ci / n)
        counted += 1
        full += r["reach"] > tol
        min_sigma = min(min_sigma, r["sigma_min"])
    return {
        "verdict": verdict,
        "definition": "omni iff for every resting orientation some rest configuration has full "
                      "horizontal reach (rank 2 image of the feasible actuator rates)",
        "worst_orientation_down": worst["v"].tolist(),
        "worst_orientation_best_reach": worst["best"]["reach"],
        "worst_orientation_ranks": [r["rank"] for r in worst["all"]],
        "orientations_tested": int(_test_orientations(rng, n_orient).shape[0]),
        "steering": steer,
        "generic_rest_fraction_full_rank": full / max(counted, 1),
        "generic_rest_min_sigma": float(min_sigma),
        "generic_rest_samples": counted,
    }


def four_pendulum_singular_rest(params: RobotParams, rng: np.random.Generator, n_starts: int = 6):
    """The smallest second singular value of P_v J over rest configurations (Nelder-Mead)."""
    d = FourPendulums(params)

    def s2(q):
        c = d.com(q)
        n = np.linalg.norm(c)
        if n < 1e-6 * d.R:
            return 1.0
        w1, w2 = _horizontal_basis(c / n)
        return np.linalg.svd(np.stack([w1, w2]) @ d.jacobian(q), compute_uv=False)[1] / d.R

    best = (np.inf, None)
    for q0 in d.sample(rng, n_starts):
        r = minimize(s2, q0, method="Nelder-Mead", options=dict(xatol=1e-10, fatol=1e-15, maxiter=4000))
        if r.fun < best[0]:
            best = (float(r.fun), r.x)
    return {"min_sigma2": best[0], "alpha": best[1].tolist(),
            "com_offset": float(np.linalg.norm(d.com(best[1])) / d.R)}


# ---------------------------------------------------------------------------------------------
# torque arm
# ---------------------------------------------------------------------------------------------
def _sphere_dir(x):
    th, ph = x
    return np.array([math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)])


def support_range(design: _Design, rng: np.random.Generator, n_starts: int = 24) -> dict[str, Any]:
    """min and max over all unit directions of the closed-form support function (reading A)."""
    cand = _test_orientations(rng, 400)
    h = design.support(cand)
    out = {}
    for sign, key in ((1.0, "min"), (-1.0, "max")):
        f = lambda x: sign * float(design.support(_sphere_dir(x))[0])
        order = np.argsort(sign * h)[:n_starts]
        best = (np.inf, None)
        for k in order:
            dk = cand[k]
            x0 = np.array([math.acos(np.clip(dk[2], -1, 1)), math.atan2(dk[1], dk[0])])
            r = minimize(f, x0, method="Nelder-Mead", options=dict(xatol=1e-12, fatol=1e-15))
            if r.fun < best[0]:
                best = (r.fun, _sphere_dir(r.x))
            if sign * h[k] < best[0]:
                best = (sign * h[k], cand[k])
        out[key] = float(sign * best[0]) / design.R
        out[key + "_direction"] = best[1].tolist()
    return out


def support_range_on_circle(design: _Design, v: np.ndarray) -> dict[str, float]:
    """min and max of the support function over the horizontal circle d ⊥ v (reading B)."""
    w1, w2 = _horizontal_basis(_unit(v)[0])
    t = np.linspace(0, 2 * np.pi, 7201)
    D = np.outer(np.cos(t), w1) + np.outer(np.sin(t), w2)
    h = design.support(D)
    out = {}
    for sign, key in ((1.0, "min"), (-1.0, "max")):
        k = int(np.argmin(sign * h))
        f = lambda a: sign * float(design.support(math.cos(a) * w1 + math.sin(a) * w2)[0])
        r = minimize_scalar(f, bounds=(t[k] - 0.002, t[k] + 0.002), method="bounded",
                            options=dict(xatol=1e-12))
        out[key] = float(sign * min(r.fun, sign * h[k])) / design.R
    return out


def radial_extent(design: FourPendulums, d: np.ndarray, rng: np.random.Generator, n_starts: int = 12):
    """max t with t d in the CoM set (CoM exactly along d): reading C, by multi-start SLSQP."""
    d = _unit(d)[0]
    w1, w2 = _horizontal_basis(d)
    cons = {"type": "eq", "fun": lambda q: np.array([design.com(q) @ w1, design.com(q) @ w2]),
            "jac": lambda q: np.array([w1 @ design.jacobian(q), w2 @ design.jacobian(q)])}
    best = -np.inf
    for q0 in design.sample(rng, n_starts):
        r = minimize(lambda q: -(design.com(q) @ d), q0, jac=lambda q: -(design.jacobian(q).T @ d),
                     method="SLSQP", constraints=[cons], options=dict(ftol=1e-15, maxiter=1000))
        if np.max(np.abs(cons["fun"](r.x))) < 1e-10 * design.R:
            best = max(best, float(-r.fun))
    return best / design.R


def torque_arm(design: _Design, rng: np.random.Generator, n_check: int = 6, n_starts: int = 8):
    """Reading A range, plus the optimiser vs the closed form at the extremal and random directions."""
    rng_a = support_range(design, rng)
    dirs = [np.array(rng_a["min_direction"]), np.array(rng_a["max_direction"])]
    dirs += list(_unit(rng.normal(size=(n_check, 3))))
    worst = 0.0
    checks = []
    for d in dirs:
        d = _unit(d)[0]
        closed = float(design.support(d)[0])
        opt, q = design.maximize_along(d, rng, n_starts)
        worst = max(worst, abs(closed - opt))
        checks.append({"direction": d.tolist(), "closed_form": closed / design.R,
                       "optimised": opt / design.R, "config": None if q is None else np.asarray(q).tolist()})
    out = {"min": rng_a["min"], "max": rng_a["max"], "min_direction": rng_a["min_direction"],
           "max_direction": rng_a["max_direction"],
           "closed_form_vs_optimiser_max_abs": worst / design.R, "checks": checks}
    return out


# ---------------------------------------------------------------------------------------------
# eccentricity
# ---------------------------------------------------------------------------------------------
def inertia_tensors(design: _Design, q: np.ndarray, static: float = 0.0) -> np.ndarray:
    """sum m (|p|^2 1 - p p^T) (+ static 1) about the centre, shape (N, 3, 3)."""
    p = design.points(np.atleast_2d(q))
    m = design.masses
    r2 = np.einsum("k,nki,nki->n", m, p, p)
    return (r2[:, None, None] * np.eye(3) - np.einsum("k,nki,nkj->nij", m, p, p)
            + static * np.eye(3))


def eccentricity_of(I: np.ndarray) -> np.ndarray:
    """sqrt(1 - (I_min/I_max)^2) per tensor; NaN where I_max == 0 (no axis defined)."""
    w = np.linalg.eigvalsh(np.asarray(I).reshape(-1, 3, 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where(w[:, 2] > 0, w[:, 0] / np.where(w[:, 2] > 0, w[:, 2], 1.0), np.nan)
    return np.sqrt(np.clip(1.0 - r**2, 0.0, 1.0))


def eccentricity(design: _Design, rng: np.random.Generator, n_samples: int, static: float = 0.0,
                 n_starts: int = 8) -> dict[str, Any]:
    """Sampled mean (with standard error) and optimised extremes of the eccentricity."""
    q = design.sample(rng, n_samples)
    e_all = np.concatenate([eccentricity_of(inertia_tensors(design, chunk, static))
                            for chunk in np.array_split(q, max(1, n_samples // 50_000))])
    ok = np.isfinite(e_all)
    e = e_all[ok]
    qs = q[ok]
    out = {"mean": float(e.mean()), "std_error": float(e.std(ddof=1) / math.sqrt(e.size)) if e.size > 1 else 0.0,
           "sampled_min": float(e.min()), "sampled_max": float(e.max()), "n_samples": int(e.size),
           "undefined_samples": int((~ok).sum())}

    m = design.masses
    eye = np.eye(3)

    def ratio2(x):  # (I_min / I_max)^2 = 1 - e^2; minimised directly for the maximum, where
        # 1 - r^2 would round to 1 long before r reaches 0
        p = design.points(np.atleast_2d(design.from_free(np.asarray(x))))[0]
        mp = p * m[:, None]
        w = np.linalg.eigvalsh((np.sum(mp * p) + static) * eye - mp.T @ p)
        return (w[0] / w[2]) ** 2 if w[2] > 0 else np.nan

    for sign, key, order in ((1.0, "min", np.argsort(e)), (-1.0, "max", np.argsort(-e))):
        starts = [design.to_free(qs[k]) for k in order[: n_starts // 2]]
        starts += [design.to_free(qq) for qq in design.sample(rng, n_starts - len(starts))]
        best = (np.inf, None)
        for x0 in starts:
            def f(x, sign=sign):
                v = ratio2(x)
                if not np.isfinite(v):
                    return np.inf
                return 1.0 - v if sign > 0 else v

            r = minimize(f, x0, method="Nelder-Mead",
                         options=dict(xatol=1e-10, fatol=1e-16, maxiter=4000, maxfev=4000))
            if r.fun < best[0]:
                best = (float(r.fun), r.x)
        val = math.sqrt(min(max(best[0] if sign > 0 else 1.0 - best[0], 0.0), 1.0))
        qbest = np.asarray(design.from_free(best[1]), dtype=float).reshape(-1)
        # an optimiser must never do worse than the samples it started from
        val = min(val, out["sampled_min"]) if key == "min" else max(val, out["sampled_max"])
        out[key] = val
        out[key + "_config"] = qbest.tolist()
    return out


# ---------------------------------------------------------------------------------------------
# engines
# ---------------------------------------------------------------------------------------------
def engine_crosscheck(params: RobotParams, alphas: np.ndarray, engines=("pinocchio", "mujoco")):
    """The four-pendulum quantities through the engines vs table1's geometry, same angles.

    Moving-mass CoM = facts.com * total_mass / (4 m) (facts.com includes the static mass at the
    centre); moving inertia = facts.inertia - (I_s + 4 bob_inertia) 1. Differences are reported
    relative to R and 4 m R^2; the eccentricities (moving masses alone, and with the static
    inertia) are compared as they are.
    """
    from crossval.engines import get_engine
    from crossval.errors import EngineNotAvailable

    design = FourPendulums(params)
    alphas = np.atleast_2d(np.asarray(alphas, dtype=float))
    com_g = design.com(alphas)
    I_g = inertia_tensors(design, alphas)
    e_g = eccentricity_of(I_g)
    es_g = eccentricity_of(I_g + params.I_s * np.eye(3))
    out: dict[str, Any] = {}
    for name in engines:
        try:
            eng = get_engine(name, params)
        except EngineNotAvailable as exc:
            out[name] = {"skipped": str(exc)}
            continue
        com_e, I_e = [], []
        for a in alphas:
            f = eng.facts(a)
            com_e.append(np.asarray(f.com) * f.total_mass / (4.0 * params.m))
            I_e.append(np.asarray(f.inertia) - (params.I_s + 4.0 * params.bob_inertia) * np.eye(3))
        com_e, I_e = np.array(com_e), np.array(I_e)
        e_e = eccentricity_of(I_e)
        es_e = eccentricity_of(I_e + params.I_s * np.eye(3))
        out[name] = {
            "n_configs": int(alphas.shape[0]),
            "com_max_abs_over_R": float(np.max(np.abs(com_e - com_g))) / params.R,
            "inertia_max_abs_over_4mR2": float(np.max(np.abs(I_e - I_g))) / (4 * params.m * params.R**2),
            "eccentricity_max_abs": float(np.max(np.abs(e_e - e_g))),
            "eccentricity_squared_max_abs": float(np.max(np.abs(e_e**2 - e_g**2))),
            "eccentricity_squared_with_static_max_abs": float(np.max(np.abs(es_e**2 - es_g**2))),
            "eccentricity_with_static_max_abs": float(np.max(np.abs(es_e - es_g))),
            "eccentricity": e_e.tolist(),
            "eccentricity_with_static": es_e.tolist(),
            "com_moving": com_e.tolist(),
            "versions": eng.versions(),
        }
    return out


# ---------------------------------------------------------------------------------------------
# verdicts and the table
# ---------------------------------------------------------------------------------------------
def _check(label: str, value: float, printed: float, half: float = 0.5, scale: float = 100.0):
    v = value * scale
    ok = bool(printed - half <= v < printed + half)
    return {"label": label, "computed": v, "printed": printed,
            "interval": [printed - half, printed + half], "ok": ok}


def _verdict(checks: list[dict], extra_reason: str = "") -> dict[str, Any]:
    bad = [c for c in checks if not c["ok"]]
    if not bad:
        return {"verdict": "reproduced", "checks": checks}
    reason = "; ".join(f"{c['label']}: computed {c['computed']:.4g} vs printed {c['printed']:g} "
                       f"(needs [{c['interval'][0]:g}, {c['interval'][1]:g}))" for c in bad)
    if extra_reason:
        reason += "; " + extra_reason
    return {"verdict": "not reproduced", "checks": checks, "reason": reason}


PRINTED = {
    "single_pendulum": {"directionality": "Steered", "torque_arm": "<100 % (any angle)",
                        "eccentricity": "100 %"},
    "four_sliders": {"directionality": "Omni", "torque_arm": "<29 % (20-29 % by direction)",
                     "eccentricity": "0-20 %"},
    "cable_mass": {"directionality": "Omni", "torque_arm": "<100 % (not at any angle)",
                   "eccentricity": "0, 100 %"},
    "four_pendulums": {"directionality": "Omni", "torque_arm": "<67 % (56-67 % by angle)",
                       "eccentricity": "36-100 %, average 84 %"},
    "prototype": {"power_factor": "0.615", "torque_arm": "closer to 20 %",
                  "eccentricity": "30-92 %, average 73 %"},
}


def _validate(params, seed, n_samples):
    if not isinstance(params, RobotParams):
        raise ParameterError(f"params: {params!r} is not a RobotParams")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed: {seed!r} must be a non-negative integer")
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or n_samples <= 0:
        raise ParameterError(f"n_samples: {n_samples!r} must be a positive integer")
    if n_samples < 100:
        raise ParameterError(f"n_samples: {n_samples!r} is too few for a mean (need >= 100)")


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def prototype_figures(prototype: RobotParams, rng: np.random.Generator, n_samples: int) -> dict[str, Any]:
    """Sect. 5.4: power factor, effective torque arm and eccentricity with the static mass."""
    p = prototype
    frac = 4 * p.m / p.total_mass
    design = FourPendulums(p)
    sr = support_range(design, rng, n_starts=8)
    eff = {"min": frac * sr["min"], "max": frac * sr["max"], "moving_mass_fraction": frac}
    ecc = eccentricity(design, rng, n_samples, static=p.I_s)
    ideal_rp = p.R * math.sqrt(2.0 / 3.0)
    ideal = p.replace(r_p=ideal_rp, r_m=p.R / math.sqrt(3.0))
    variants = {}
    q_common = design.sample(np.random.default_rng(rng.integers(2**32)), min(n_samples, 20_000))
    for label, prm in (("rp_0.10_solid_sphere", p.replace(static_inertia="solid_sphere")),
                       ("rp_0.10_thin_shell", p.replace(static_inertia="thin_shell")),
                       ("rp_ideal_solid_sphere", ideal.replace(static_inertia="solid_sphere")),
                       ("rp_ideal_thin_shell", ideal.replace(static_inertia="thin_shell"))):
        d = FourPendulums(prm)
        ev = eccentricity(d, rng, min(n_samples, 50_000), static=prm.I_s, n_starts=4)
        variants[label] = {"r_p": prm.r_p, "static_inertia": prm.static_inertia, "k": prm.I_s / (prm.M * prm.R**2),
                           "min": ev["min"], "max": ev["max"], "mean": ev["mean"], "std_error": ev["std_error"],
                           "effective_torque_arm_max": frac * float(d.support(
                               np.array(sr["max_direction"]))[0]) / prm.R}

    def mean_e(r_p, k):
        d = FourPendulums(p.replace(r_p=r_p))
        return float(eccentricity_of(inertia_tensors(d, q_common, k * p.M * p.R**2)).mean())

    need = {}
    need["r_p_for_torque_arm_20"] = brentq(
        lambda rp: frac * float(FourPendulums(p.replace(r_p=rp)).support(np.array(sr["max_direction"]))[0]) / p.R - 0.20,
        0.01, ideal_rp)
    try:
        need["k_for_mean_73_at_ideal_rp"] = brentq(lambda k: mean_e(ideal_rp, k) - 0.73, 0.3, 1.0, xtol=1e-4)
    except ValueError:
        need["k_for_mean_73_at_ideal_rp"] = None
    need["r_p_for_mean_73_solid_sphere"] = brentq(lambda rp: mean_e(rp, 0.4) - 0.73, 0.05, ideal_rp, xtol=1e-5)
    return {"power_factor": p.power_factor, "effective_torque_arm": eff, "eccentricity": ecc,
            "variants": variants, "what_it_takes": need, "ideal_r_p": ideal_rp,
            "static_model": f"static mass {p.M} as {p.static_inertia} (I_s = {p.I_s:.6g}); bobs {p.m} "
                            f"at r_p = {p.r_p}, r_m = R/sqrt(3) = {p.r_m:.6g}"}


def compute_table(params: RobotParams = PAPER, seed: int = DEFAULT_SEED,
                  n_samples: int = DEFAULT_N_SAMPLES, prototype: RobotParams = PROTOTYPE,
                  engines: tuple[str, ...] = ("pinocchio", "mujoco"), n_engine: int = 20) -> dict:
    """Every Table 1 cell and the Sect. 5.4 prototype figures, with verdicts (JSON-serialisable)."""
    _validate(params, seed, n_samples)
    if not isinstance(prototype, RobotParams):
        raise ParameterError(f"prototype: {prototype!r} is not a RobotParams")
    if isinstance(n_engine, bool) or not isinstance(n_engine, (int, np.integer)) or n_engine < 0:
        raise ParameterError(f"n_engine: {n_engine!r} must be a non-negative integer")
    rng = np.random.default_rng(seed)
    designs = make_designs(params)
    result: dict[str, Any] = {
        "meta": {"seed": int(seed), "n_samples": int(n_samples), "numpy": np.__version__,
                 "scipy": scipy.__version__, "python": platform.python_version(),
                 "params": params.as_dict(), "prototype": prototype.as_dict(),
                 "verdict_rule": "printed integer p % reproduced by [p-0.5, p+0.5) %; 'about 20 %' "
                                 "by [15, 25) %; power factor 0.615 by [0.6145, 0.6155)"},
        "designs": {},
    }
    for name, design in designs.items():
        dr = directionality(design, rng)
        ta = torque_arm(design, rng)
        ec = eccentricity(design, rng, n_samples)
        result["designs"][name] = {"directionality": dr, "torque_arm": ta, "eccentricity": ec}

    D = result["designs"]
    # -- verdicts ------------------------------------------------------------------------------
    for name, want in (("single_pendulum", "steered"), ("four_sliders", "omni"),
                       ("cable_mass", "omni"), ("four_pendulums", "omni")):
        got = D[name]["directionality"]["verdict"]
        D[name]["directionality"].update(
            {"printed": PRINTED[name]["directionality"],
             "result": {"verdict": "reproduced"} if got == want else
             {"verdict": "not reproduced", "reason": f"computed {got}, printed {want}"}})
    ta, ec = (lambda n: D[n]["torque_arm"]), (lambda n: D[n]["eccentricity"])
    D["single_pendulum"]["torque_arm"]["result"] = _verdict(
        [_check("max", ta("single_pendulum")["max"], 100), _check("min (any angle)", ta("single_pendulum")["min"], 100)])
    D["four_sliders"]["torque_arm"]["result"] = _verdict(
        [_check("min", ta("four_sliders")["min"], 20), _check("max", ta("four_sliders")["max"], 29)])
    cm = ta("cable_mass")
    D["cable_mass"]["torque_arm"]["result"] = _verdict(
        [_check("max", cm["max"], 100),
         {"label": "direction-dependent (min < max)", "computed": cm["min"] * 100, "printed": "< 100",
          "interval": [0, 99.5], "ok": bool(cm["min"] * 100 < 99.5)}])
    fp = D["four_pendulums"]
    fp["torque_arm"]["result"] = _verdict(
        [_check("min", fp["torque_arm"]["min"], 56), _check("max", fp["torque_arm"]["max"], 67)],
        f"the closed-form support function's minimum is at a motor-axis direction, "
        f"h(u_i) = 3 r_p sqrt(8/9) / (4 R) = {100 * 3 * params.r_p * math.sqrt(8 / 9) / (4 * params.R):.2f} %; "
        f"no tested reading (A, B, C) gives 56 %")
    fpd = FourPendulums(params)
    fp["torque_arm"]["readings"] = {
        "A_all_orientations": {"min": fp["torque_arm"]["min"], "max": fp["torque_arm"]["max"]},
        "A2_two_axes_horizontal": support_range_on_circle(fpd, np.cross(_U[0], _U[1])),
        "B_motor_axis_1_vertical": support_range_on_circle(fpd, _U[0]),
        "C_radial_on_symmetry_axes": {
            "motor_axis_u1": radial_extent(fpd, _U[0], rng),
            "minus_motor_axis": radial_extent(fpd, -_U[0], rng),
            "edge_u1_plus_u2": radial_extent(fpd, _U[0] + _U[1], rng),
            "face_u1_cross_u2": radial_extent(fpd, np.cross(_U[0], _U[1]), rng)},
    }
    sl = FourSliders(params.R)
    D["four_sliders"]["torque_arm"]["readings"] = {
        "A2_two_axes_horizontal": support_range_on_circle(sl, np.cross(_U[0], _U[1])),
        "B_spoke_1_vertical": support_range_on_circle(sl, _U[0])}
    D["single_pendulum"]["eccentricity"]["result"] = _verdict(
        [_check("min", ec("single_pendulum")["min"], 100), _check("max", ec("single_pendulum")["max"], 100)])
    D["four_sliders"]["eccentricity"]["result"] = _verdict(
        [_check("min", ec("four_sliders")["min"], 0), _check("max", ec("four_sliders")["max"], 20)],
        "one slider at the shell with the other three at the centre is a single point mass (e = 100 %)")
    c = ec("cable_mass")
    c["at_centre"] = {"inertia": 0.0, "eccentricity": None,
                      "note": "I = 0 at the centre: no axis, e undefined; the paper prints 0 % there"}
    D["cable_mass"]["eccentricity"]["result"] = _verdict(
        [_check("off-centre min", c["min"], 100), _check("off-centre max", c["max"], 100),
         {"label": "at centre (convention)", "computed": 0.0, "printed": 0, "interval": [-0.5, 0.5], "ok": True}])
    e4 = ec("four_pendulums")
    fp["eccentricity"]["result"] = _verdict(
        [_check("min", e4["min"], 36), _check("max", e4["max"], 100), _check("mean", e4["mean"], 84)],
        f"an isotropic configuration exists (e = {e4['min']:.2g}); sampled minimum over "
        f"{e4['n_samples']} uniform samples {100 * e4['sampled_min']:.1f} %, so a sampled minimum "
        f"explains 36 %; the uniform mean {100 * e4['mean']:.2f} ± {100 * e4['std_error']:.2f} % is not 84 %")
    # -- the four-pendulum column again, through the engines ------------------------------------
    alphas = np.concatenate([rng.uniform(0, 2 * np.pi, (n_engine, 4)),
                             np.array([e4["min_config"], e4["max_config"]])])
    alphas = np.concatenate([alphas] + [np.array([ch["config"]]) for ch in fp["torque_arm"]["checks"]
                                        if ch["config"] is not None])
    eng = engine_crosscheck(params, alphas, engines)
    for name, r in eng.items():
        if "skipped" not in r:
            r["eccentricity_at_geometry_min_config"] = r["eccentricity"][n_engine]
            r["eccentricity_at_geometry_max_config"] = r["eccentricity"][n_engine + 1]
            # CoM . d from the engine at the optimiser's maximisers (rows n_engine + 2 onwards)
            r["support_at_geometry_maximisers"] = [
                float(np.asarray(c) @ np.array(ch["direction"]) / params.R)
                for c, ch in zip(r["com_moving"][n_engine + 2:], [ch for ch in fp["torque_arm"]["checks"]
                                                                  if ch["config"] is not None])]
            del r["eccentricity"], r["eccentricity_with_static"], r["com_moving"]
            s = r["support_at_geometry_maximisers"]
            r["column"] = {"torque_arm_min": s[0], "torque_arm_max": s[1],
                           "eccentricity_min": r["eccentricity_at_geometry_min_config"],
                           "eccentricity_max": r["eccentricity_at_geometry_max_config"]}
    fp["engines"] = eng
    fp["singular_rest_configuration"] = four_pendulum_singular_rest(params, rng)
    # -- notes ---------------------------------------------------------------------------------
    gim = GimbalPendulum(params.R)
    hang = _rest_analysis(gim, np.array([0.0, 0.0]), np.array([0.0, 0.0, -1.0]))
    D["single_pendulum"]["directionality"]["gimbal_variant_at_hanging_rest"] = {
        "rank": hang["rank"], "reach": hang["reach"],
        "note": "drive about the axle plus a sideways tilt is rank 2 when hanging: omni by this definition"}
    # -- prototype -----------------------------------------------------------------------------
    pr = prototype_figures(prototype, rng, n_samples)
    pr["power_factor_result"] = _verdict([_check("4m/M", pr["power_factor"], 0.615, 0.0005, 1.0)])
    pr["torque_arm_result"] = _verdict(
        [_check("max effective", pr["effective_torque_arm"]["max"], 20, 5.0)])
    pe = pr["eccentricity"]
    pr["eccentricity_result"] = _verdict(
        [_check("min", pe["min"], 30), _check("max", pe["max"], 92), _check("mean", pe["mean"], 73)],
        "with the preset (r_p = 0.10 m, solid sphere); see variants and what_it_takes")
    result["prototype"] = pr
    return _jsonable(result)


def _pct(x, nd=1):
    return "n/a" if x is None else f"{100 * x:.{nd}f}"


def cells(result: dict) -> list[dict]:
    """The table's cells as rows: design, cell, computed (text), paper (printed), verdict, reason."""
    D = result["designs"]
    rows = []
    for name in DESIGNS:
        d = D[name]
        dr, t, e = d["directionality"], d["torque_arm"], d["eccentricity"]
        rows += [
            {"design": name, "cell": "directionality",
             "computed": f"{dr['verdict']} (worst reach {dr['worst_orientation_best_reach']:.3g}, "
                         f"generic full {100 * dr['generic_rest_fraction_full_rank']:.0f} %)",
             "paper": PRINTED[name]["directionality"], **_cell_verdict(dr["result"])},
            {"design": name, "cell": "torque arm",
             "computed": f"{_pct(t['min'], 2)}-{_pct(t['max'], 2)} % over directions",
             "paper": PRINTED[name]["torque_arm"], **_cell_verdict(t["result"])},
            {"design": name, "cell": "eccentricity",
             "computed": f"{_pct(e['min'], 2)}-{_pct(e['max'], 2)} %, mean {_pct(e['mean'], 2)}"
                         f"±{_pct(e['std_error'], 2)} %",
             "paper": PRINTED[name]["eccentricity"], **_cell_verdict(e["result"])},
        ]
    p = result["prototype"]
    t, e = p["effective_torque_arm"], p["eccentricity"]
    rows += [
        {"design": "prototype", "cell": "power factor", "computed": f"{p['power_factor']:.4f}",
         "paper": "0.615", **_cell_verdict(p["power_factor_result"])},
        {"design": "prototype", "cell": "torque arm",
         "computed": f"{_pct(t['min'], 2)}-{_pct(t['max'], 2)} % (effective)",
         "paper": PRINTED["prototype"]["torque_arm"], **_cell_verdict(p["torque_arm_result"])},
        {"design": "prototype", "cell": "eccentricity",
         "computed": f"{_pct(e['min'], 2)}-{_pct(e['max'], 2)} %, mean {_pct(e['mean'], 2)}"
                     f"±{_pct(e['std_error'], 2)} %",
         "paper": PRINTED["prototype"]["eccentricity"], **_cell_verdict(p["eccentricity_result"])},
    ]
    return rows


def _cell_verdict(r: dict) -> dict:
    return {"verdict": r["verdict"], "reason": r.get("reason", "")}


def engine_checks(result: dict) -> list[dict]:
    """The four-pendulum column's engine cross-check as (engine, where, value): the largest of the
    CoM (/R), inertia (/4 m R^2) and e^2 differences between the engine and the geometry."""
    out = []
    for name, r in result["designs"]["four_pendulums"]["engines"].items():
        if "skipped" in r:
            out.append({"engine": name, "where": f"skipped: {r['skipped']}", "value": float("inf")})
            continue
        value = max(r["com_max_abs_over_R"], r["inertia_max_abs_over_4mR2"],
                    r["eccentricity_squared_max_abs"])
        out.append({"engine": name, "where": f"four pendulums, {r['n_configs']} angle sets",
                    "value": float(value)})
    return out


def format_table(result: dict) -> str:
    """The table side by side with the paper's printed values and the verdicts."""
    D = result["designs"]
    p = result["prototype"]
    lines = [f"Table 1 (DeJong et al. 2016), computed: seed {result['meta']['seed']}, "
             f"n_samples {result['meta']['n_samples']}, numpy {result['meta']['numpy']}, "
             f"scipy {result['meta']['scipy']}", ""]
    row = "{:<16} {:<15} {:<44} {:<26} {}"
    lines.append(row.format("design", "cell", "computed", "paper", "verdict"))
    lines.append("-" * 118)
    previous = None
    for c in cells(result):
        lines.append(row.format(c["design"] if c["design"] != previous else "", c["cell"],
                                c["computed"], c["paper"], c["verdict"]))
        previous = c["design"]
    lines.append("")
    lines.append("not reproduced:")
    for name in DESIGNS:
        for cell in ("directionality", "torque_arm", "eccentricity"):
            r = D[name][cell]["result"]
            if r["verdict"] != "reproduced":
                lines.append(f"  {name} {cell}: {r['reason']}")
    for cell in ("power_factor_result", "torque_arm_result", "eccentricity_result"):
        r = p[cell]
        if r["verdict"] != "reproduced":
            lines.append(f"  prototype {cell[:-7]}: {r['reason']}")
    rd = D["four_pendulums"]["torque_arm"]["readings"]
    lines.append("")
    lines.append("four-pendulum torque arm readings: "
                 f"A all orientations {_pct(rd['A_all_orientations']['min'], 2)}-{_pct(rd['A_all_orientations']['max'], 2)} %, "
                 f"B motor 1 vertical {_pct(rd['B_motor_axis_1_vertical']['min'], 2)}-{_pct(rd['B_motor_axis_1_vertical']['max'], 2)} %, "
                 f"C radial on symmetry axes {_pct(min(rd['C_radial_on_symmetry_axes'].values()), 2)}-"
                 f"{_pct(max(rd['C_radial_on_symmetry_axes'].values()), 2)} %")
    for name, r in D["four_pendulums"]["engines"].items():
        if "skipped" in r:
            lines.append(f"engine {name}: skipped ({r['skipped']})")
        else:
            lines.append(f"engine {name}: {r['n_configs']} configs, CoM {r['com_max_abs_over_R']:.2g}, "
                         f"inertia {r['inertia_max_abs_over_4mR2']:.2g}, e^2 {r['eccentricity_squared_max_abs']:.2g}; column "
                         f"{_pct(r['column']['torque_arm_min'], 2)}-{_pct(r['column']['torque_arm_max'], 2)} %, "
                         f"e {_pct(r['column']['eccentricity_min'], 2)}-{_pct(r['column']['eccentricity_max'], 2)} %")
    lines.append("prototype variants (min / max / mean eccentricity %): " + "; ".join(
        f"{k} {_pct(v['min'])}/{_pct(v['max'])}/{_pct(v['mean'])}" for k, v in p["variants"].items()))
    w = p["what_it_takes"]
    lines.append(f"prototype: 20 % torque arm needs r_p = {w['r_p_for_torque_arm_20']:.4f} m; mean 73 % needs "
                 f"r_p = {w['r_p_for_mean_73_solid_sphere']:.4f} m (solid sphere) or k = "
                 f"{'n/a' if w['k_for_mean_73_at_ideal_rp'] is None else format(w['k_for_mean_73_at_ideal_rp'], '.4f')}"
                 f" at the ideal r_p")
    return "\n".join(lines)


def _cli_table(args: argparse.Namespace) -> int:
    result = compute_table(seed=args.seed, n_samples=args.n_samples)
    print(json.dumps(result, indent=2) if args.json else format_table(result))
    return 0


def add_cli(subparsers) -> argparse.ArgumentParser:
    """Register ``crossval table [--json] [--seed N] [--n-samples N]`` on an argparse subparsers."""
    p = subparsers.add_parser("table", help="the paper's Table 1, computed and checked")
    p.add_argument("--json", action="store_true", help="print the full result as JSON")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED)
    p.add_argument("--n-samples", type=int, default=DEFAULT_N_SAMPLES, dest="n_samples")
    p.set_defaults(func=_cli_table)
    return p
