"""Torque arm (support function) and eccentricity extremes, by closed form and optimisation.

Torque arm.
    ``r_T(d) = h(d) / R`` with ``h(d) = max_q CoM(q) . d`` the support function of the
    moving-mass CoM set, for a horizontal direction d. Horizontal is relative to the body's
    orientation; reading A (primary, :func:`support_range`) lets the body take every orientation,
    so d ranges over the whole unit sphere of body directions (min and max by Nelder-Mead in
    spherical angles from the best of 400 test directions); this is also what one fixed
    orientation with two motor axes horizontal gives (reading A2: its horizontal circle passes
    through all the extremal directions). Reading B fixes motor axis 1 vertical (d ⊥ u_1,
    :func:`support_range_on_circle`: a 7201-point circle, refined by a bounded scalar search).
    Reading C replaces the support function by the radial function ``max {t : t d in CoM set}``
    (the CoM exactly along d, :func:`radial_extent`, multi-start SLSQP with the horizontal CoM as
    equality constraint), evaluated on the symmetry axes. The closed-form support functions of
    :mod:`~crossval.studies.table1.designs` are checked, per direction, against the design's
    seeded multi-start optimiser over the actuators (:func:`torque_arm`).

Eccentricity.
    ``e = sqrt(1 - (I_min/I_max)^2)`` (:mod:`~crossval.studies.table1.sampling`). Extremes by
    seeded multi-start Nelder-Mead over the design's unconstrained coordinates, half the starts
    from the best uniform samples and half fresh samples; the maximum minimises
    ``(I_min/I_max)^2`` directly (``1 - r^2`` would round to 1 long before r reaches 0), and an
    optimised extreme is never worse than the sampled one it started from.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from crossval.studies.table1.designs import (
    _U,
    FourPendulums,
    FourSliders,
    _Design,
    _horizontal_basis,
    _test_orientations,
    _unit,
)
from crossval.studies.table1.sampling import sampled_eccentricity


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
        def f(x, sign=sign):
            return sign * float(design.support(_sphere_dir(x))[0])

        best = (np.inf, None)
        for k in np.argsort(sign * h)[:n_starts]:
            dk = cand[k]
            x0 = np.array([math.acos(np.clip(dk[2], -1, 1)), math.atan2(dk[1], dk[0])])
            r = minimize(f, x0, method="Nelder-Mead", options={"xatol": 1e-12, "fatol": 1e-15})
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

        def f(a, sign=sign):
            return sign * float(design.support(math.cos(a) * w1 + math.sin(a) * w2)[0])

        r = minimize_scalar(f, bounds=(t[k] - 0.002, t[k] + 0.002), method="bounded",
                            options={"xatol": 1e-12})
        out[key] = float(sign * min(r.fun, sign * h[k])) / design.R
    return out


def radial_extent(design: FourPendulums, d: np.ndarray, rng: np.random.Generator,
                  n_starts: int = 12) -> float:
    """max t with t d in the CoM set (CoM exactly along d): reading C, by multi-start SLSQP."""
    d = _unit(d)[0]
    w1, w2 = _horizontal_basis(d)
    cons = {"type": "eq", "fun": lambda q: np.array([design.com(q) @ w1, design.com(q) @ w2]),
            "jac": lambda q: np.array([w1 @ design.jacobian(q), w2 @ design.jacobian(q)])}
    best = -np.inf
    for q0 in design.sample(rng, n_starts):
        r = minimize(lambda q: -(design.com(q) @ d), q0, jac=lambda q: -(design.jacobian(q).T @ d),
                     method="SLSQP", constraints=[cons], options={"ftol": 1e-15, "maxiter": 1000})
        if np.max(np.abs(cons["fun"](r.x))) < 1e-10 * design.R:
            best = max(best, float(-r.fun))
    return best / design.R


def torque_arm(design: _Design, rng: np.random.Generator, n_check: int = 6, n_starts: int = 8):
    """Reading A range, plus the optimiser vs the closed form at the extremal and n_check random
    directions (each check keeps the optimiser's maximising configuration)."""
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
                       "optimised": opt / design.R,
                       "config": None if q is None else np.asarray(q).tolist()})
    return {"min": rng_a["min"], "max": rng_a["max"], "min_direction": rng_a["min_direction"],
            "max_direction": rng_a["max_direction"],
            "closed_form_vs_optimiser_max_abs": worst / design.R, "checks": checks}


def four_pendulum_readings(design: FourPendulums, arm: dict,
                           rng: np.random.Generator) -> dict[str, Any]:
    """Readings A (from ``arm``, the :func:`torque_arm` result), A2, B and C of the four-pendulum
    torque arm."""
    face = np.cross(_U[0], _U[1])
    return {
        "A_all_orientations": {"min": arm["min"], "max": arm["max"]},
        "A2_two_axes_horizontal": support_range_on_circle(design, face),
        "B_motor_axis_1_vertical": support_range_on_circle(design, _U[0]),
        "C_radial_on_symmetry_axes": {
            "motor_axis_u1": radial_extent(design, _U[0], rng),
            "minus_motor_axis": radial_extent(design, -_U[0], rng),
            "edge_u1_plus_u2": radial_extent(design, _U[0] + _U[1], rng),
            "face_u1_cross_u2": radial_extent(design, face, rng)},
    }


def slider_readings(design: FourSliders) -> dict[str, Any]:
    """Readings A2 and B of the four-slider torque arm."""
    return {"A2_two_axes_horizontal": support_range_on_circle(design, np.cross(_U[0], _U[1])),
            "B_spoke_1_vertical": support_range_on_circle(design, _U[0])}


# ---------------------------------------------------------------------------------------------
# eccentricity
# ---------------------------------------------------------------------------------------------
def _ratio2(design: _Design, static: float):
    """x (free coordinates) -> (I_min / I_max)^2 = 1 - e^2, NaN where I = 0."""
    m = design.masses
    eye = np.eye(3)

    def ratio2(x):
        p = design.points(np.atleast_2d(design.from_free(np.asarray(x))))[0]
        mp = p * m[:, None]
        w = np.linalg.eigvalsh((np.sum(mp * p) + static) * eye - mp.T @ p)
        return (w[0] / w[2]) ** 2 if w[2] > 0 else np.nan

    return ratio2


def _extreme(design: _Design, ratio2, starts: list, sign: float) -> tuple[float, np.ndarray]:
    """Nelder-Mead from each start: the best e (min if sign > 0, else max) and its config."""
    def f(x):
        v = ratio2(x)
        if not np.isfinite(v):
            return np.inf
        return 1.0 - v if sign > 0 else v

    best = (np.inf, None)
    for x0 in starts:
        r = minimize(f, x0, method="Nelder-Mead",
                     options={"xatol": 1e-10, "fatol": 1e-16, "maxiter": 4000, "maxfev": 4000})
        if r.fun < best[0]:
            best = (float(r.fun), r.x)
    val = math.sqrt(min(max(best[0] if sign > 0 else 1.0 - best[0], 0.0), 1.0))
    return val, np.asarray(design.from_free(best[1]), dtype=float).reshape(-1)


def eccentricity(design: _Design, rng: np.random.Generator, n_samples: int, static: float = 0.0,
                 n_starts: int = 8) -> dict[str, Any]:
    """Sampled mean (with standard error) and optimised extremes of the eccentricity."""
    out, e, qs = sampled_eccentricity(design, rng, n_samples, static)
    ratio2 = _ratio2(design, static)
    for sign, key, order in ((1.0, "min", np.argsort(e)), (-1.0, "max", np.argsort(-e))):
        starts = [design.to_free(qs[k]) for k in order[: n_starts // 2]]
        starts += [design.to_free(qq) for qq in design.sample(rng, n_starts - len(starts))]
        val, qbest = _extreme(design, ratio2, starts, sign)
        # an optimiser must never do worse than the samples it started from
        val = min(val, out["sampled_min"]) if key == "min" else max(val, out["sampled_max"])
        out[key] = val
        out[key + "_config"] = qbest.tolist()
    return out
