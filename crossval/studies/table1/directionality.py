"""Directionality: which horizontal rolling directions a design can start instantly at rest.

A *rest configuration* is an actuator configuration q together with a body orientation in which
the moving-mass CoM lies directly below the centre (the down direction v is a body-frame unit
vector). The instantly available horizontal CoM velocities are the image of the feasible
actuator-rate set (``|rate_k| <= 1``, one-sided at an actuator bound) under ``G = P_v J(q)``, with
J the CoM Jacobian and ``P_v = 1 - v v^T`` (written in a basis (w1, w2) of the horizontal plane).
Its worst-direction *reach*

    ``reach(q, v) = min_{|d|=1, d.v=0} max_rate d . G rate``   (divided by R)

is computed exactly by :func:`planar_reach` (support function of a 2-D zonotope, minimised over
its edge normals). A design is

* ``omni`` when for EVERY resting orientation v there is a rest configuration with reach > 0
  (a rolling torque can then be started instantly in every horizontal direction);
* ``steered`` when for some orientation every rest configuration has rank 1 (one rolling axis
  only), and the steering actuator turns that axis through every heading (largest gap between
  the 360 tested headings' axes below 1.5 degrees);
* ``restricted`` otherwise.

Orientations tested: a seeded Fibonacci sphere plus the symmetry directions (±e_x, ±e_y, ±e_z,
±u_i, edge and face directions). The single pendulum resting upright on its steering axis
(v = -e_z) has rank 1 (d p / d psi = 0 at the bottom), hence ``steered``. A gimbal pendulum
(drive about the axle plus a sideways tilt) is rank 2 there: it would be ``omni`` under the same
definition (recorded in the result as a note). The four pendulums do have isolated singular rest
configurations (rank 1, found by :func:`four_pendulum_singular_rest` minimising the second
singular value of G and recorded), but not a whole orientation of them.

Also reported: over uniformly sampled configurations, each resting with its CoM down, the
fraction with reach > 0 and the smallest singular value of G / R.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import minimize

from crossval.errors import CrossvalError
from crossval.foundations.params import RobotParams
from crossval.studies.table1.designs import (
    FourPendulums,
    GimbalPendulum,
    _Design,
    _horizontal_bases,
    _horizontal_basis,
    _row_norms,
    _test_orientations,
)

#: reach at or below this (relative to R) counts as zero
REACH_TOL = 1e-9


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
        if kind == "free":
            h += np.abs(x[:, k])
        else:
            h += np.clip(x[:, k] if kind == "up" else -x[:, k], 0, None)
    return float(h.min())


def _rest_analysis(design: _Design, q: np.ndarray, v: np.ndarray) -> dict[str, Any]:
    """Rank, reach / R, smallest singular value / R of G = P_v J(q), and for rank 1 the one
    available horizontal axis as a heading angle mod pi."""
    w1, w2 = _horizontal_basis(v)
    G = np.array([w1, w2]) @ design.jacobian(q)
    s = np.linalg.svd(G, compute_uv=False)
    rank = int(np.sum(s > 1e-9 * max(s[0], 1e-300))) if s[0] > 1e-14 else 0
    reach = planar_reach(G, design.rate_kinds(q)) / design.R
    line = None
    if rank == 1:
        u, _, _ = np.linalg.svd(G)
        line = math.atan2(u[1, 0], u[0, 0]) % math.pi
    return {"rank": rank, "reach": reach, "sigma_min": float(s[-1] / design.R), "line": line,
            "basis": (w1, w2)}


def _worst_orientation(design: _Design, rng: np.random.Generator, n_orient: int) -> dict:
    """The tested orientation whose best rest configuration has the smallest reach."""
    worst = None
    for v in _test_orientations(rng, n_orient):
        configs = design.rest_configs(v, rng)
        if not configs:
            raise CrossvalError(f"{design.name}: no rest configuration found for down = {v}")
        results = [_rest_analysis(design, q, v) for q in configs]
        best = max(results, key=lambda r: r["reach"])
        if worst is None or best["reach"] < worst["best"]["reach"]:
            worst = {"v": v, "best": best, "all": results}
    return worst


def _family_lines(design: _Design, family: list[np.ndarray], v: np.ndarray) -> list | None:
    """The ``line`` of :func:`_rest_analysis` for each configuration of the family at down = v,
    batched (the same products, one BLAS product and one LAPACK SVD per configuration, and
    nothing else: the reach is not needed here), or None unless every one has rank 1."""
    G = np.array(_horizontal_basis(v)) @ np.array([design.jacobian(q) for q in family])
    s = np.linalg.svd(G, compute_uv=False)
    big = s[:, 0] > 1e-14
    rank = np.where(big, (s > 1e-9 * np.maximum(s[:, :1], 1e-300)).sum(1), 0)
    if not np.all(rank == 1):
        return None
    u = np.linalg.svd(G)[0]
    return [math.atan2(ui[1, 0], ui[0, 0]) % math.pi for ui in u]


def _classify(design: _Design, worst: dict) -> tuple[str, dict | None]:
    """(verdict, steering record or None) from the worst orientation."""
    if worst["best"]["reach"] > REACH_TOL:
        return "omni", None
    ranks = [r["rank"] for r in worst["all"]]
    family = design.steer_family(worst["v"]) if min(ranks) >= 1 else None
    if family is None:
        return "restricted", None
    # the one rolling axis at this orientation, over the family turned by the steering actuator
    lines = _family_lines(design, family, worst["v"])
    if lines is None:  # not all of rank 1: one by one (np.sort fails on a missing line)
        lines = [_rest_analysis(design, q, worst["v"])["line"] for q in family]
    lines = np.sort(lines)
    gaps = np.diff(np.concatenate([lines, [lines[0] + math.pi]]))
    steer = {"headings_tested": len(family), "max_heading_gap_deg": float(np.degrees(gaps.max()))}
    return ("steered" if gaps.max() < math.radians(1.5) else "restricted"), steer


def _planar_reaches(Gs: np.ndarray, kinds: list[list[str]]) -> np.ndarray:
    """:func:`planar_reach` of each G in the stack Gs (N, 2, n), batched over the samples whose
    columns are all live (the others one by one). The same candidate directions and sums; the
    products may round differently from the one-by-one matrix product (used where only the sign
    of the reach against :data:`REACH_TOL` matters)."""
    out = np.empty(len(Gs))
    norms = np.linalg.norm(Gs, axis=1)  # (N, n)
    live = norms > 1e-14 * np.maximum(1.0, norms.max(axis=1, initial=0.0))[:, None]
    batch = live.all(axis=1)
    for i in np.flatnonzero(~batch):
        out[i] = planar_reach(Gs[i], kinds[i])
    idx = np.flatnonzero(batch)
    if idx.size:
        G, nrm = Gs[idx], norms[idx]
        perp = np.stack([-G[:, 1], G[:, 0]], 1) / nrm[:, None, :]  # (M, 2, n)
        D = np.concatenate([perp, -perp], 2)  # (M, 2, 2n) candidate directions
        x = D[:, 0, :, None] * G[:, 0, None, :] + D[:, 1, :, None] * G[:, 1, None, :]
        sign = np.array([[{"free": 0.0, "up": 1.0}.get(k, -1.0) for k in kinds[i]]
                         for i in idx])[:, None, :]  # (M, 1, n)
        h = np.where(sign == 0.0, np.abs(x), np.clip(sign * x, 0, None)).sum(-1)
        out[idx] = h.min(-1)
    return out


def _generic_rest(design: _Design, rng: np.random.Generator, n_generic: int) -> dict:
    """Uniform actuator samples, each resting with its CoM down: full-reach fraction, min sigma
    (the reaches batched by :func:`_planar_reaches`)."""
    q = design.sample(rng, n_generic)
    c = design.com(q)
    n = _row_norms(c)
    rest = ~(n < 1e-9 * design.R)  # the CoM off the centre: it rests below it
    counted = int(rest.sum())
    if not counted:
        return {"generic_rest_fraction_full_rank": 0.0, "generic_rest_min_sigma": float(np.inf),
                "generic_rest_samples": 0}
    q = q[rest]
    # G = (w1; w2) J(q) per sample, the bases and products batched (the same numbers as one by
    # one: elementwise operations and one BLAS product per sample)
    Gs = _horizontal_bases(c[rest] / n[rest][:, None]) @ np.array([design.jacobian(qi)
                                                                  for qi in q])
    kinds = [design.rate_kinds(qi) for qi in q]
    reach = _planar_reaches(Gs, kinds) / design.R
    sigma = np.linalg.svd(Gs, compute_uv=False)[:, -1] / design.R
    full = int(np.sum(reach > REACH_TOL))
    return {"generic_rest_fraction_full_rank": full / max(counted, 1),
            "generic_rest_min_sigma": float(sigma.min()), "generic_rest_samples": counted}


def directionality(design: _Design, rng: np.random.Generator, n_orient: int = 48,
                   n_generic: int = 2000) -> dict[str, Any]:
    """Directionality of a design (see the module docstring for the definition)."""
    worst = _worst_orientation(design, rng, n_orient)
    verdict, steer = _classify(design, worst)
    generic = _generic_rest(design, rng, n_generic)
    # regenerates the orientation set to count it: one more draw from rng, kept so that every
    # later number of the table stays as published
    n_tested = int(_test_orientations(rng, n_orient).shape[0])
    return {
        "verdict": verdict,
        "definition": "omni iff for every resting orientation some rest configuration has full "
                      "horizontal reach (rank 2 image of the feasible actuator rates)",
        "worst_orientation_down": worst["v"].tolist(),
        "worst_orientation_best_reach": worst["best"]["reach"],
        "worst_orientation_ranks": [r["rank"] for r in worst["all"]],
        "orientations_tested": n_tested,
        "steering": steer,
        **generic,
    }


def four_pendulum_singular_rest(params: RobotParams, rng: np.random.Generator,
                                n_starts: int = 6) -> dict[str, Any]:
    """The smallest second singular value of P_v J over rest configurations (Nelder-Mead)."""
    d = FourPendulums(params)

    def s2(q):
        c = d.com(q)
        n = math.sqrt(c.dot(c))  # np.linalg.norm(c), without its overhead: the same dot
        if n < 1e-6 * d.R:
            return 1.0
        w1, w2 = _horizontal_basis(c / n)
        return np.linalg.svd(np.array([w1, w2]) @ d.jacobian(q), compute_uv=False)[1] / d.R

    best = (np.inf, None)
    for q0 in d.sample(rng, n_starts):
        r = minimize(s2, q0, method="Nelder-Mead",
                     options={"xatol": 1e-10, "fatol": 1e-15, "maxiter": 4000})
        if r.fun < best[0]:
            best = (float(r.fun), r.x)
    return {"min_sigma2": best[0], "alpha": best[1].tolist(),
            "com_offset": float(np.linalg.norm(d.com(best[1])) / d.R)}


def gimbal_hanging_note(R: float) -> dict[str, Any]:
    """Rank and reach of the gimbal variant hanging straight down (both angles 0, v = -e_z)."""
    hang = _rest_analysis(GimbalPendulum(R), np.array([0.0, 0.0]), np.array([0.0, 0.0, -1.0]))
    return {"rank": hang["rank"], "reach": hang["reach"],
            "note": "drive about the axle plus a sideways tilt is rank 2 when hanging: omni by "
                    "this definition"}
