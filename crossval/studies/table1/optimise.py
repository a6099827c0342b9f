"""Torque arm (support function) and eccentricity extremes, by closed form and optimisation.

Torque arm.
    ``r_T(d) = h(d) / R`` with ``h(d) = max_q CoM(q) . d`` the support function of the
    moving-mass CoM set, for a horizontal direction d. Horizontal is relative to the body's
    orientation; reading A (primary, :func:`support_range`) lets the body take every orientation,
    so d ranges over the whole unit sphere of body directions (min and max over 400 test
    directions and the frame's symmetry directions: read off them for the four designs, whose
    extremes are at symmetry directions, see each ``support``; else by Nelder-Mead in
    spherical angles from the best test directions); this is also what one fixed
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
    seeded multi-start optimisation over the design's unconstrained coordinates, half the starts
    from the best uniform samples and half fresh samples: with the analytic gradient (eigenvalue
    derivative ``v^T dI v``) by L-BFGS, the minimum first through the isotropy residual (see
    :func:`_extreme`; Nelder-Mead, :func:`_extreme_nelder_mead`, for a design without point
    derivatives); the maximum minimises ``I_min/I_max`` directly (``1 - r^2`` would round to 1
    long before r reaches 0), and an optimised extreme is never worse than the sampled one it
    started from.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import least_squares, minimize, minimize_scalar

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
    """min and max over all unit directions of the closed-form support function (reading A).

    A design whose extremes are at symmetry directions (``support_extremes_at_symmetry``) has
    them read off the test directions, which include those (:func:`_support_range_symmetric`);
    others by Nelder-Mead from the best ``n_starts`` test directions."""
    cand = _test_orientations(rng, 400)
    h = design.support(cand)
    if design.support_extremes_at_symmetry:
        return _support_range_symmetric(design, cand, h)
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


def _support_range_symmetric(design: _Design, cand: np.ndarray, h: np.ndarray) -> dict[str, Any]:
    """min and max of the support values h at the test directions cand (the first in the
    ``argsort`` order among equal values, the test direction :func:`support_range`'s polish
    starts from and keeps unless it finds a strictly better value)."""
    out = {}
    for sign, key in ((1.0, "min"), (-1.0, "max")):
        k = int(np.argsort(sign * h)[0])
        out[key] = float(h[k]) / design.R
        out[key + "_direction"] = cand[k].tolist()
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
    """max t with t d in the CoM set (CoM exactly along d): reading C, by multi-start SLSQP
    (``ftol`` 1e-10), each result polished to machine precision by Newton on the optimality
    conditions (:func:`_radial_kkt`; the SLSQP point is kept when the polish does not converge
    nearby).

    The polish replaces SLSQP at ``ftol`` 1e-15, whose evaluation count varied from 14 to
    10 800 per start at the same optimum; SLSQP stopped at 1e-10 is within ~1e-10 of the
    constraint and the optimum, and the Newton polish converges quadratically from there."""
    d = _unit(d)[0]
    W = np.stack(_horizontal_basis(d))
    com, jacobian = _LastCall(design.com), _LastCall(design.jacobian)  # each once per x
    best = -np.inf
    for q0 in design.sample(rng, n_starts):
        r = minimize(lambda q: -(com(q) @ d), q0, jac=lambda q: -(jacobian(q).T @ d),
                     method="SLSQP", constraints=[{"type": "eq", "fun": lambda q: W @ com(q),
                                                   "jac": lambda q: W @ jacobian(q)}],
                     options={"ftol": 1e-10, "maxiter": 1000})
        q = _radial_kkt(design, d, W, r.x)
        if q is None:
            q = r.x
            if np.max(np.abs(W @ design.com(q))) >= 1e-10 * design.R:
                continue
        best = max(best, float(design.com(q) @ d))
    return best / design.R


def _radial_kkt(design: FourPendulums, d: np.ndarray, W: np.ndarray, q: np.ndarray,
                max_iter: int = 30):
    """Newton on the optimality conditions of max c(q).d s.t. W c(q) = 0 from q: stationarity
    ``J^T (d - W^T mu) = 0`` and feasibility ``W c = 0`` (6 equations in q, mu; the Hessian of
    c along any n is diagonal, ``diag(n . d^2c/da_k^2)``). Returns the converged q (residual at
    rounding level, within 1e-3 of the start), or None."""
    q = np.array(q, dtype=float)
    J = design.jacobian(q)
    mu = np.linalg.lstsq((W @ J).T, J.T @ d, rcond=None)[0]

    def residual(q, mu):
        J = design.jacobian(q)
        return np.concatenate([J.T @ (d - W.T @ mu), W @ design.com(q)]), J

    F, J = residual(q, mu)
    size = float(np.max(np.abs(F)))
    start = q.copy()
    for _ in range(max_iter):
        n = d - W.T @ mu
        K = np.zeros((6, 6))
        K[:4, :4] = np.diag(n @ design.jacobian_derivative(q))
        K[:4, 4:] = -(W @ J).T
        K[4:, :4] = W @ J
        try:
            step = np.linalg.solve(K, F)
        except np.linalg.LinAlgError:
            return None
        q_new, mu_new = q - step[:4], mu - step[4:]
        F_new, J_new = residual(q_new, mu_new)
        size_new = float(np.max(np.abs(F_new)))
        if size < 1e-15 * design.R and not size_new < size:
            break  # at rounding level
        q, mu, F, J, size = q_new, mu_new, F_new, J_new, size_new
        if size == 0.0:
            break
    if size >= 1e-13 * design.R or np.max(np.abs(q - start)) > 1e-3:
        return None
    return q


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
#: constants of :class:`_Ratio2` (made once: its methods run at every optimiser step)
_EYE3 = np.eye(3)
_IU = np.triu_indices(3)  # the 6 independent components of a symmetric 3 x 3 tensor
_IU_WEIGHT = np.where(_IU[0] == _IU[1], 1.0, math.sqrt(2.0))


class _Ratio2:
    """x (free coordinates) -> (I_min / I_max)^2 = 1 - e^2, NaN where I = 0; callable.

    With the design's point derivatives (``free_point_derivatives``) it also gives the analytic
    gradient (:meth:`value_and_grad`) and the isotropy residual (:meth:`deviator`).

    Gradient: with ``I(x) = sum_k m_k (|p_k|^2 1 - p_k p_k^T) + I_s 1``,
    ``dI/dx_j = sum_k m_k (2 p_k . dp_kj 1 - dp_kj p_k^T - p_k dp_kj^T)``; a simple eigenvalue
    w with unit eigenvector v has ``dw/dx_j = v^T (dI/dx_j) v`` (first-order perturbation), so
    ``d (w_0/w_2)^2 = 2 (w_0/w_2) (w_2 dw_0 - w_0 dw_2) / w_2^2``.
    """

    def __init__(self, design: _Design, static: float):
        self.design, self.static, self.m = design, static, design.masses
        self.analytic = design.free_point_derivatives(
            np.asarray(design.to_free(design.sample(np.random.default_rng(0), 1)[0]))) is not None

    def __call__(self, x):
        design, m = self.design, self.m
        p = design.points(np.atleast_2d(design.from_free(np.asarray(x))))[0]
        mp = p * m[:, None]
        w = np.linalg.eigvalsh((np.sum(mp * p) + self.static) * _EYE3 - mp.T @ p)
        return (w[0] / w[2]) ** 2 if w[2] > 0 else np.nan

    def _inertia_and_derivative(self, x):
        p, dp = self.design.free_point_derivatives(x)
        m = self.m
        mp = p * m[:, None]
        inertia = (np.sum(mp * p) + self.static) * _EYE3 - mp.T @ p
        # dI_j = sum_k m_k (2 p_k.dp_kj 1 - dp_kj p_k^T - p_k dp_kj^T), shape (n_free, 3, 3)
        a = np.einsum("ki,jki->j", mp, dp)
        b = np.einsum("jki,kl->jil", dp, mp)
        d_inertia = 2.0 * a[:, None, None] * _EYE3 - b - b.transpose(0, 2, 1)
        return inertia, d_inertia

    def ratio_and_grad(self, x):
        """(I_min/I_max, its gradient in x); (NaN, 0) where I = 0."""
        inertia, d_inertia = self._inertia_and_derivative(x)
        w, v = np.linalg.eigh(inertia)
        if not w[2] > 0:
            return np.nan, np.zeros(len(x))
        dw0 = np.einsum("i,jil,l->j", v[:, 0], d_inertia, v[:, 0])
        dw2 = np.einsum("i,jil,l->j", v[:, 2], d_inertia, v[:, 2])
        return w[0] / w[2], (w[2] * dw0 - w[0] * dw2) / w[2] ** 2

    def value_and_grad(self, x):
        """((I_min/I_max)^2, its gradient in x); (NaN, 0) where I = 0."""
        r, dr = self.ratio_and_grad(x)
        return r * r, 2.0 * r * dr

    def deviator(self, x):
        """(residual, Jacobian) of isotropy: the 6 independent components of
        ``(I - t 1) / t``, t = tr(I) / 3 (off-diagonal ones weighted sqrt 2, so that the squared
        residual is the squared Frobenius norm); zero iff I is isotropic (e = 0)."""
        inertia, d_inertia = self._inertia_and_derivative(x)
        t = np.trace(inertia) / 3.0
        dt = np.trace(d_inertia, axis1=1, axis2=2) / 3.0
        dev = inertia - t * _EYE3
        d_dev = d_inertia - dt[:, None, None] * _EYE3
        iu, wgt = _IU, _IU_WEIGHT
        res = wgt * dev[iu] / t
        jac = wgt * (d_dev[:, iu[0], iu[1]] / t - np.outer(dt, dev[iu]) / t**2)
        return res, jac.T


def _ratio2(design: _Design, static: float) -> _Ratio2:
    """x (free coordinates) -> (I_min / I_max)^2 = 1 - e^2, NaN where I = 0 (:class:`_Ratio2`)."""
    return _Ratio2(design, static)


#: below this e^2 a configuration counts as isotropic (e = 0 up to rounding): a minimum, since
#: e >= 0, so the gradient polish of the minimum is skipped
ISOTROPIC_E2 = 1e-14


def _extreme_nelder_mead(design: _Design, ratio2, starts: list,
                         sign: float) -> tuple[float, np.ndarray]:
    """Nelder-Mead from each start: the best e (min if sign > 0, else max) and its config (the
    derivative-free reference of :func:`_extreme`)."""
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


class _LastCall:
    """``fn`` remembering its last argument and result (an array or a tuple of arrays): a call
    with the same x (bit for bit) returns copies of that result without evaluating again.
    Levenberg-Marquardt asks for the Jacobian at the x whose residual it has just evaluated
    (:meth:`_Ratio2.deviator` gives both from one inertia tensor and its derivative); SLSQP
    evaluates the objective and the constraints at the same x, both from one CoM."""

    def __init__(self, fn):
        self.fn, self.key, self.value = fn, None, None

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        key = x.tobytes()
        if key != self.key:
            self.key, self.value = key, self.fn(x.copy())
        if isinstance(self.value, tuple):
            return tuple(np.array(v, copy=True) for v in self.value)
        return np.array(self.value, copy=True)


def _extreme(design: _Design, ratio2, starts: list, sign: float) -> tuple[float, np.ndarray]:
    """From each start, the best e (min if sign > 0, else max) and its config.

    With an analytic gradient (:class:`_Ratio2` of a design with point derivatives): the maximum
    by L-BFGS on ``I_min/I_max`` with its gradient; the minimum first by Levenberg-Marquardt
    on the isotropy residual (:meth:`_Ratio2.deviator`: smooth, where ``1 - (I_min/I_max)^2`` has
    a cone-like kink at an isotropic configuration, and zero there: then ``e = 0`` up to rounding
    is the global minimum since e >= 0), then, unless isotropic (e^2 < :data:`ISOTROPIC_E2`),
    L-BFGS on ``1 - (I_min/I_max)^2`` from that point. Every candidate (start, intermediate and
    final point) is scored by the same ``ratio2`` evaluation. Without a gradient: Nelder-Mead
    (:func:`_extreme_nelder_mead`)."""
    if not getattr(ratio2, "analytic", False):
        return _extreme_nelder_mead(design, ratio2, starts, sign)

    def f(x):
        v = ratio2(x)
        return np.inf if not np.isfinite(v) else (1.0 - v if sign > 0 else v)

    def f_and_grad(x):
        # min: 1 - (I_min/I_max)^2; max: I_min/I_max itself, not its square (the same maximiser,
        # and where the maximum is e = 1 the square is flat to fourth order about it: its
        # optimiser would stop with I_min/I_max ~ 1e-8, the configuration only roughly collinear)
        if sign > 0:
            v, g = ratio2.value_and_grad(x)
            return (1e300, np.zeros_like(x)) if not np.isfinite(v) else (1.0 - v, -g)
        r, dr = ratio2.ratio_and_grad(x)
        return (1e300, np.zeros_like(x)) if not np.isfinite(r) else (r, dr)

    deviator = _LastCall(ratio2.deviator)  # residual and Jacobian from one evaluation
    best = (np.inf, None)
    for x0 in starts:
        x0 = np.asarray(x0, dtype=float)
        cands = [x0]
        x = x0
        if sign > 0:
            ls = least_squares(lambda x: deviator(x)[0], x0, jac=lambda x: deviator(x)[1],
                               method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=400)
            x = ls.x
            cands.append(x)
        if not (sign > 0 and f(x) < ISOTROPIC_E2):
            r = minimize(f_and_grad, x, jac=True, method="L-BFGS-B",
                         options={"ftol": 1e-16, "gtol": 1e-14, "maxiter": 3000, "maxcor": 20})
            cands.append(r.x)
        for c in cands:
            fc = f(c)
            if fc < best[0]:
                best = (float(fc), np.asarray(c))
    val = math.sqrt(min(max(best[0] if sign > 0 else 1.0 - best[0], 0.0), 1.0))
    return val, np.asarray(design.from_free(best[1]), dtype=float).reshape(-1)


def _argsort_head(x: np.ndarray, k: int) -> np.ndarray:
    """``np.argsort(x)[:k]``: by a partial sort when the k + 1 smallest values are distinct (the
    k smallest and their order are then unambiguous), else by np.argsort itself (its order
    among equal values is its own)."""
    if k + 1 >= x.size:
        return np.argsort(x)[:k]
    part = np.argpartition(x, k)[: k + 1]
    part = part[np.argsort(x[part])]
    v = x[part]
    if not np.all(v[1:] > v[:-1]):
        return np.argsort(x)[:k]
    return part[:k]


def eccentricity(design: _Design, rng: np.random.Generator, n_samples: int, static: float = 0.0,
                 n_starts: int = 8) -> dict[str, Any]:
    """Sampled mean (with standard error) and optimised extremes of the eccentricity."""
    out, e, qs = sampled_eccentricity(design, rng, n_samples, static)
    ratio2 = _ratio2(design, static)
    for sign, key, x in ((1.0, "min", e), (-1.0, "max", -e)):
        starts = [design.to_free(qs[k]) for k in _argsort_head(x, n_starts // 2)]
        starts += [design.to_free(qq) for qq in design.sample(rng, n_starts - len(starts))]
        val, qbest = _extreme(design, ratio2, starts, sign)
        # an optimiser must never do worse than the samples it started from
        val = min(val, out["sampled_min"]) if key == "min" else max(val, out["sampled_max"])
        out[key] = val
        out[key + "_config"] = qbest.tolist()
    return out
