"""Hypotheses that are searched or fitted rather than listed (used by :mod:`crossval.grading.diagnose`).

* coordinate maps of the reference: a signed permutation T (q_paper = T q_sub; permuted
  coordinates, pendulums in another order, one axis with its sign flipped) or another Euler
  sequence read where the paper's z-x-z belongs (q_paper = f(q_sub), J = df/dq):
  ``M_sub = J^T M(q') J``, ``b_sub = J^T (b(q', J qd) + M(q') Jdot qd)``, ``G_sub = J^T G(q')``,
  ``E_sub = E(q', J qd)``, ``A_sub = A(q') J``;
* :func:`search_coordinate_permutations`: the permutation p (submission coordinate k is paper
  coordinate p[k]) of M, G or bias, by branch and bound on the entries whose reference value
  depends only on already-assigned coordinates (dependency sets measured numerically once per
  kind and robot), never by trying the 9! candidates;
* :func:`search_output_permutations`: rows/columns reordered on output only (block layout);
* :func:`fit_parameter`: one robot parameter fitted by least squares;
* :func:`error_structure`: where the error sits when nothing explains it;
* :func:`fit_time_shift`: a trajectory's samples shifted by a constant time.
"""

from __future__ import annotations

import copy
import itertools
from functools import lru_cache

import numpy as np

from crossval import lagrangian
from crossval.errors import CrossvalError
from crossval.foundations.conventions import (
    euler_rates_to_body_omega_matrix,
    euler_rates_to_body_omega_matrix_axes,
    euler_to_zxz,
    wrap_angle,
)
from crossval.foundations.params import PAPER
from crossval.grading import reference as ref

COORDS = ref.COORDINATES
IDENTITY = tuple(range(9))
TRANSLATION_FIRST = (3, 4, 0, 1, 2, 5, 6, 7, 8)
PENDULUMS_FIRST = (5, 6, 7, 8, 0, 1, 2, 3, 4)
XY_SWAP = (0, 1, 2, 4, 3, 5, 6, 7, 8)
#: Parameters :func:`fit_parameter` tries, and the kinds each one can change.
FIT_FIELDS = ("R", "M", "m", "r_p", "r_m", "g", "bob_inertia")
INFLUENCE = {"mass_matrix": ("R", "M", "m", "r_p", "r_m", "bob_inertia"),
             "gravity": ("m", "r_p", "r_m", "g"), "bias": FIT_FIELDS, "energy": FIT_FIELDS,
             "constraint": ("R",)}
EULER_SEQUENCES = ("zyx", "zyz", "xyz")


# -- evaluation of the reference --------------------------------------------------------------
def reference_fn(kind: str, params=PAPER, variant: str = "corrected"):
    """(q, qd) -> the reference value of one kind for the robot ``params``."""
    L = lagrangian
    if kind == "mass_matrix":
        return lambda q, qd: L.mass_matrix(q, params, variant)
    if kind == "bias":
        return lambda q, qd: L.coriolis(q, qd, params, variant) + L.gravity(q, params)
    if kind == "gravity":
        return lambda q, qd: L.gravity(q, params)
    if kind == "energy":
        return lambda q, qd: L.energy(q, qd, params, variant)
    return lambda q, qd: L.constraint_matrix(q, params)


def with_field(params, field: str, value: float):
    """A copy of ``params`` with one field changed, NOT validated (a fitted r_p may put the
    bob outside the shell of the paper robot, whose bobs touch it: the point is to name it)."""
    p = copy.copy(params)
    object.__setattr__(p, field, float(value))
    return p


# -- coordinate maps -----------------------------------------------------------------------------
def signed_permutation(perm, signs=None) -> np.ndarray:
    """T with q_paper = T q_sub: q_paper[perm[k]] = signs[k] q_sub[k]."""
    T = np.zeros((9, 9))
    s = np.ones(9) if signs is None else np.asarray(signs, dtype=float)
    for k, j in enumerate(perm):
        T[j, k] = s[k]
    return T


def linear_map_values(kind: str, T: np.ndarray, params=PAPER):
    """(q, qd) -> the value a model in coordinates q_sub (q_paper = T q_sub) returns."""
    f = reference_fn(kind, params)
    if kind == "mass_matrix":
        return lambda q, qd: T.T @ f(T @ q, None) @ T
    if kind in ("bias", "gravity"):
        return lambda q, qd: T.T @ f(T @ q, None if qd is None else T @ qd)
    if kind == "energy":
        return lambda q, qd: f(T @ q, T @ qd)
    return lambda q, qd: f(T @ q, None) @ T


def euler_map(axes: str):
    """(f, J) of the map from a model reading q[:3] as ``axes`` angles to paper coordinates."""
    def f(q):
        out = np.array(q, dtype=float)
        out[:3] = euler_to_zxz(axes, *q[:3])
        return out

    def J(q, qp):
        out = np.eye(9)
        EB = euler_rates_to_body_omega_matrix(qp[1], qp[2])
        out[:3, :3] = np.linalg.solve(EB, euler_rates_to_body_omega_matrix_axes(axes, *q[:3]))
        return out
    return f, J


def euler_map_values(kind: str, axes: str, params=PAPER, h: float = 1e-5):
    fmap, Jfn = euler_map(axes)
    fr = reference_fn(kind, params)

    def terms(q):
        qp = fmap(q)
        return qp, Jfn(q, qp)

    if kind == "mass_matrix":
        def val(q, qd):
            qp, J = terms(q)
            return J.T @ fr(qp, None) @ J
    elif kind == "gravity":
        def val(q, qd):
            qp, J = terms(q)
            return J.T @ fr(qp, None)
    elif kind == "bias":
        def val(q, qd):
            qp, J = terms(q)
            Jp = Jfn(q + h * qd, fmap(q + h * qd))
            Jm = Jfn(q - h * qd, fmap(q - h * qd))
            Jdot_qd = (Jp - Jm) @ qd / (2 * h)
            return J.T @ (fr(qp, J @ qd) + lagrangian.mass_matrix(qp, params) @ Jdot_qd)
    elif kind == "energy":
        def val(q, qd):
            qp, J = terms(q)
            return fr(qp, J @ qd)
    else:
        def val(q, qd):
            qp, J = terms(q)
            return fr(qp, None) @ J
    return val


# -- naming of a permutation -------------------------------------------------------------------
def perm_names(perm) -> str:
    return "[" + ", ".join(COORDS[j] for j in perm) + "]"


def classify_permutation(perm) -> tuple[str, str]:
    """(name, short description) of an input-and-output permutation."""
    perm = tuple(int(j) for j in perm)
    moved = [k for k in range(9) if perm[k] != k]
    if perm == XY_SWAP:
        return "xy_swap", "x and y exchanged"
    if moved and all(k >= 5 for k in moved):
        return "pendulums_permuted", "pendulums in the order " + ", ".join(
            f"a{j - 4}" for j in perm[5:]) + " (submission slot a1..a4 holds these)"
    if perm == TRANSLATION_FIRST:
        return "permuted_coordinates", ("coordinates ordered [x, y, phi, theta, psi, a1..a4] "
                                        "(translation first, floating-base style; also Drake's "
                                        "and PyBullet's joint order for "
                                        "four_pendulum_sphere_paper_coords.urdf)")
    if perm == PENDULUMS_FIRST:
        return "permuted_coordinates", "coordinates ordered [a1..a4, phi, theta, psi, x, y]"
    return "permuted_coordinates", "coordinates ordered " + perm_names(perm)


# -- branch and bound over input-and-output permutations --------------------------------------
def _flat(kind, v):
    return np.asarray(v, dtype=float).reshape(-1)


def _ref_index(kind, perm_k, perm_l=None):
    return perm_k * 9 + perm_l if kind == "mass_matrix" else perm_k


@lru_cache(maxsize=16)
def dependency(kind: str, params=PAPER) -> np.ndarray:
    """(n_out, 9) bool: output entry e of the reference depends on coordinate i (q_i or, for
    the bias, qd_i), by finite differences at two generic states."""
    rng = np.random.default_rng(7)
    f = reference_fn(kind, params)
    n_out = 81 if kind == "mass_matrix" else 9
    D = np.zeros((n_out, 9), dtype=bool)
    for _ in range(2):
        q = rng.uniform(-2, 2, 9)
        q[1] = rng.uniform(0.6, 2.5)
        qd = rng.normal(size=9)
        base = _flat(kind, f(q, qd))
        scale = 1.0 + np.abs(base).max()
        for i in range(9):
            for which in ("q", "qd") if kind == "bias" else ("q",):
                q2, qd2 = q.copy(), qd.copy()
                (q2 if which == "q" else qd2)[i] += 0.1
                D[:, i] |= np.abs(_flat(kind, f(q2, qd2)) - base) > 1e-12 * scale
    return D


def _search_order(kind: str, D: np.ndarray) -> list[int]:
    """Paper coordinates in the order that makes the most entries checkable earliest."""
    order: list[int] = []
    n_out = D.shape[0]
    entries = ([(a, b) for a in range(9) for b in range(9)] if kind == "mass_matrix"
               else [(a, a) for a in range(9)])
    while len(order) < 9:
        def gain(j):
            known = set(order) | {j}
            n = sum(1 for (a, b) in entries if j in (a, b) and {a, b} <= known
                    and set(np.flatnonzero(D[a * 9 + b if n_out == 81 else a])) <= known)
            return (n, int(D[:, j].sum()), -j)  # ties: what most entries depend on
        order.append(max((j for j in range(9) if j not in order), key=gain))
    return order


def search_coordinate_permutations(kind: str, values, configs, params=PAPER, *,
                                   max_leaves: int = 24, max_nodes: int = 2000, rtol=1e-8):
    """Permutations p (submission coordinate k = paper coordinate p[k], in and out) under which
    the reference reproduces the submission's M or G at two configurations. Branch and bound
    over the paper coordinates in :func:`_search_order` (G: theta, psi, then each pendulum,
    whose G_ai depends on theta, psi, a_i only), each placed at a submission slot, an entry
    checked as soon as the coordinates it depends on are placed. Complete permutations
    (tuples), identity excluded, at most max_leaves. The bias is not searched (its pendulum
    entries depend on phi, theta and psi together: 504 branches before the first check);
    the listed orders cover it."""
    if kind not in ("mass_matrix", "gravity") or not configs:
        return []
    f = reference_fn(kind, params)
    D = dependency(kind, params)
    deps = [set(np.flatnonzero(D[e])) for e in range(D.shape[0])]
    order = _search_order(kind, D)
    idx = list(range(len(configs)))[-2:]
    V = [_flat(kind, values[i]) for i in idx]
    scales = [1.0 + np.abs(v).max() for v in V]
    Q = [np.array(configs[i].q, dtype=float) for i in idx]
    leaves: list[tuple] = []
    nodes = [0]

    def consistent(place: dict, j: int, k: int) -> bool:
        known = set(place) | {j}
        pairs = []
        if kind == "mass_matrix":
            for jl, kl in list(place.items()) + [(j, k)]:
                for ja, jb, ka, kb in ((j, jl, k, kl), (jl, j, kl, k)):
                    if deps[ja * 9 + jb] <= known:
                        pairs.append((ka * 9 + kb, ja * 9 + jb))
        else:  # every placed entry whose dependencies j completes (j's own among them)
            for e, ke in {**place, j: k}.items():
                if deps[e] <= known and (e == j or j in deps[e]):
                    pairs.append((ke, e))
        if not pairs:
            return True
        sub = np.array([a for a, _ in pairs])
        rf = np.array([b for _, b in pairs])
        for v, sc, q in zip(V, scales, Q):
            qp = np.full(9, 0.7)
            for jl, kl in place.items():
                qp[jl] = q[kl]
            qp[j] = q[k]
            try:
                r = _flat(kind, f(qp, None))
            except CrossvalError:
                return False
            if np.any(np.abs(v[sub] - r[rf]) > rtol * sc):
                return False
        return True

    def dfs(place: dict, depth: int):
        nodes[0] += 1
        if len(leaves) >= max_leaves or nodes[0] > max_nodes:
            return
        if depth == 9:
            perm = [0] * 9
            for jj, kk in place.items():
                perm[kk] = jj
            if tuple(perm) != IDENTITY:
                leaves.append(tuple(perm))
            return
        j = order[depth]
        used = set(place.values())
        for k in range(9):
            if k not in used and consistent(place, j, k):
                dfs({**place, j: k}, depth + 1)

    dfs({}, 0)
    return leaves


def search_output_permutations(kind: str, values, refs, *, max_leaves: int = 24, rtol=1e-8):
    """Row/column orders p (submission row k = reference row p[k]) with values = reference
    rows reordered (M: rows and columns), identity excluded."""
    if kind not in ("mass_matrix", "gravity", "bias") or not refs:
        return []
    if kind == "mass_matrix":
        d_sub = np.array([np.diag(np.asarray(v, dtype=float)) for v in values])
        d_ref = np.array([np.diag(r) for r in refs])
    else:
        d_sub = np.array([np.asarray(v, dtype=float) for v in values])
        d_ref = np.array([np.asarray(r, dtype=float) for r in refs])
    scale = (1.0 + np.abs(d_ref).max(axis=1))[:, None]
    cands = [[j for j in range(9)
              if np.all(np.abs(d_sub[:, k] - d_ref[:, j]) <= rtol * scale[:, 0])]
             for k in range(9)]
    if any(not c for c in cands):
        return []
    out = []
    for perm in itertools.product(*cands):
        if len(set(perm)) < 9 or perm == IDENTITY:
            continue
        if kind == "mass_matrix":
            ok = all(np.abs(np.asarray(v) - r[np.ix_(perm, perm)]).max() <= rtol * (
                1.0 + np.abs(r).max()) for v, r in zip(values, refs))
        else:
            ok = True
        if ok:
            out.append(tuple(perm))
        if len(out) >= max_leaves:
            break
    return out


def prefer(perms, named=(TRANSLATION_FIRST, PENDULUMS_FIRST, XY_SWAP)):
    """The named order if among perms, else the one moving fewest coordinates."""
    for n in named:
        if n in perms:
            return n
    return min(perms, key=lambda p: (sum(p[k] != k for k in range(9)), p))


# -- one parameter fitted --------------------------------------------------------------------
def _residual_fn(kind, values, configs, params, field):
    V = [np.asarray(v, dtype=float) for v in values]
    scales = [1.0 + float(np.abs(v).max()) for v in V]

    def normalise_rows(A):
        W = A[:, 3:5]
        return np.linalg.solve(W, A) if abs(np.linalg.det(W)) > 1e-12 else A

    def res(x):
        f = reference_fn(kind, with_field(params, field, float(x[0])))
        out = []
        for c, v, s in zip(configs, V, scales):
            r = np.asarray(f(np.array(c.q), np.array(c.qd)), dtype=float)
            if kind == "constraint":
                out.append(((normalise_rows(v) - normalise_rows(r)) / s).ravel())
            else:
                out.append(np.atleast_1d((v - r) / s).ravel())
        out = np.concatenate(out)
        if kind == "energy":
            out = out - np.median(out)
        return out
    return res


def fit_parameter(kind: str, values, configs, params, field: str) -> float | None:
    """Least-squares value of one field of params making the reference reproduce values (a
    Gauss-Newton step from the reference value, then scipy.optimize.least_squares)."""
    from scipy.optimize import least_squares

    x0 = float(getattr(params, field))
    res = _residual_fn(kind, values, configs, params, field)
    try:
        r0 = res([x0])
        dx = 1e-6 * max(abs(x0), 1e-6)
        slope = (res([x0 + dx]) - r0) / dx
        if not np.any(slope):
            return None
        x1 = x0 - float(slope @ r0) / float(slope @ slope)
        lo = 0.0 if field != "g" else -np.inf
        x1 = max(x1, 1e-12 * max(abs(x0), 1.0)) if lo == 0.0 else x1
        sol = least_squares(res, [x1], bounds=([lo], [np.inf]), x_scale=[max(abs(x1), 1e-15)],
                            xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=60)
        return float(sol.x[0])
    except (CrossvalError, ValueError, np.linalg.LinAlgError, ZeroDivisionError):
        return None


# -- structure of an unexplained error --------------------------------------------------------
def _ranges(idx) -> str:
    idx = sorted(int(i) for i in idx)
    parts, runs = [], []
    for i in idx:
        if runs and i == runs[-1][1] + 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    for a, b in runs:
        parts.append(f"{a}" if a == b else f"{a}, {b}" if b == a + 1 else f"{a}..{b}")
    return ", ".join(parts)


def _names(idx) -> str:
    return ", ".join(COORDS[i] for i in sorted(idx))


def _ratio_pattern(vs: np.ndarray, rs: np.ndarray) -> str:
    """'constant offset d', 'constant factor f' or '' for paired samples of one quantity."""
    vs, rs = np.asarray(vs, dtype=float).ravel(), np.asarray(rs, dtype=float).ravel()
    d = vs - rs
    scale = 1.0 + np.abs(rs).max()
    if len(d) > 1 and np.ptp(d) <= 1e-10 * scale:
        return f"constant offset {d.mean():.6g}"
    nz = np.abs(rs) > 1e-9 * scale
    if nz.sum() >= 1 and np.all(np.abs(vs[~nz]) <= 1e-9 * scale):
        ratio = vs[nz] / rs[nz]
        if np.ptp(ratio) <= 1e-8 * max(1.0, abs(ratio.mean())):
            return f"constant factor {ratio.mean():.6g}"
    return ""


def _row_space_residual(V, R, fit_columns) -> np.ndarray:
    """Per column of A (9,), the largest residual over the configurations of r - W v, W the
    best row combination (least squares) of v fitted on ``fit_columns`` only, relative to
    1 + max |r|."""
    cols = list(fit_columns)
    res = np.zeros(9)
    for v, r in zip(V, R):
        W = np.linalg.lstsq(v[:, cols].T, r[:, cols].T, rcond=None)[0].T
        res = np.maximum(res, np.linalg.norm(W @ v - r, axis=0) / (1.0 + np.abs(r).max()))
    return res


def error_structure(kind: str, values, refs, tol: float) -> tuple[dict, str]:
    """(details, one-line summary) of where values differ from refs by more than tol (the
    check's own relative measure per configuration), and whether the ratio or difference is
    constant over the configurations."""
    V = [np.asarray(v, dtype=float) for v in values]
    R = [np.asarray(r, dtype=float) for r in refs]
    if kind == "energy":
        d = np.array([float(v) - float(r) for v, r in zip(V, R)])
        return ({"kind": kind, "spread_of_difference": float(np.ptp(d))},
                f"energy differs by a non-constant amount (spread {np.ptp(d):.3g} over "
                f"{len(d)} configurations)")
    if kind == "constraint":
        col = _row_space_residual(V, R, range(9))
        off = [i for i in range(9) if col[i] > tol]
        if len(off) > 1:  # one wrong column smears over the others in the fit: leave it out
            for j in off:
                rest = [i for i in range(9) if i != j]
                col_j = _row_space_residual(V, R, rest)
                if all(col_j[i] <= tol for i in rest):
                    col, off = col_j, [j]
                    break
        return ({"kind": kind, "columns_off": off,
                 "column_error": [float(x) for x in col]},
                f"A columns {_ranges(off)} ({_names(off)}) off after the best row combination"
                if off else "A differs (row space) with no single column off")
    scale = np.array([1.0 + np.abs(r).max() for r in R])
    E = np.array([np.abs(v - r) for v, r in zip(V, R)]) / scale.reshape((-1,) + (1,) * V[0].ndim)
    emax = E.max(axis=0)
    label = {"mass_matrix": "M", "bias": "bias", "gravity": "G"}[kind]
    if kind == "mass_matrix":
        off = [(int(i), int(j)) for i, j in zip(*np.nonzero(emax > tol)) if i <= j]
        rows = sorted({i for i, _ in off} | {j for _, j in off})
        pats = {e: _ratio_pattern([v[e] for v in V], [r[e] for r in R]) for e in off}
        common = set(pats.values())
        pat = common.pop() if len(common) == 1 else ""
        det = {"kind": kind, "entries_off": [list(e) for e in off], "rows_off": rows,
               "worst_entry_error": float(emax.max()),
               "pattern": pat, "entry_patterns": {f"{i},{j}": p for (i, j), p in pats.items()}}
        if not off:
            return det, f"no single {label} entry off by more than the tolerance"
        ent = ", ".join(f"({i},{j})" for i, j in off[:8]) + (" ..." if len(off) > 8 else "")
        s = (f"{label} rows/columns {_ranges(rows)} ({_names(rows)}) off: entries {ent}"
             + (f", by a {pat}" if pat else ", not a constant factor or offset"))
        return det, s
    off = [int(i) for i in np.flatnonzero(emax > tol)]
    pats = {i: _ratio_pattern([v[i] for v in V], [r[i] for r in R]) for i in off}
    common = set(pats.values())
    pat = common.pop() if len(common) == 1 else ""
    det = {"kind": kind, "entries_off": off, "worst_entry_error": float(emax.max()),
           "pattern": pat, "entry_patterns": {str(i): p for i, p in pats.items()}}
    if not off:
        return det, f"no single {label} row off by more than the tolerance"
    s = (f"{label} rows {_ranges(off)} ({_names(off)}) off"
         + (f" by a {pat}" if pat else ", not by a constant factor or offset"))
    return det, s


def trajectory_structure(t, Q, Qref, tol: float) -> tuple[dict, str]:
    """Which states are off (max error and first time above tol), and whether a column's error
    is a constant offset or factor in time. The summary says "a2 (max 0.013; above 1e-07 from
    t = 0.42 s)": the state's largest error, and the first sample at which it exceeded ``tol``
    (the check's tier bound, or a thousandth of its worst error if larger), whatever it does
    after."""
    d = np.asarray(Q, dtype=float) - Qref
    ai = list(ref.ANGLE_INDEX)
    d[:, ai] = wrap_angle(d[:, ai])
    cols = {}
    for i, name in enumerate(COORDS):
        err = np.abs(d[:, i])
        if not np.any(err > tol):
            continue
        k = int(np.flatnonzero(err > tol)[0])
        pat = _ratio_pattern(Qref[:, i] + d[:, i], Qref[:, i])
        cols[name] = {"max_error": float(err.max()), "first_above_s": float(t[k]),
                      "pattern": pat}
    det = {"states_off": list(cols), "states": cols}
    if not cols:
        return det, "no single state off by more than the tolerance (combined path/orientation)"
    s = "states " + ", ".join(
        f"{n} (max {c['max_error']:.2g}; above {tol:.2g} from t = {c['first_above_s']:.3g} s"
        + (f", {c['pattern']}" if c["pattern"] else "") + ")" for n, c in cols.items())
    return det, s + " off"


# -- time shift ----------------------------------------------------------------------------------
def fit_time_shift(t, Q, Qref, error_fn, max_shift_samples: int = 10):
    """(delta, error) with Q(t) ~ Qref(t + delta) (cubic spline through the reference samples,
    angles unwrapped), delta fitted by least squares after a coarse search over whole
    samples; error by ``error_fn(Q_part, Qh_part)`` on the samples inside the reference's span.
    None when fewer than half the samples remain."""
    from scipy.interpolate import CubicSpline
    from scipy.optimize import minimize_scalar

    t = np.asarray(t, dtype=float)
    n = len(t)
    if n < 8:
        return None
    dt = float(np.median(np.diff(t)))
    ai = list(ref.ANGLE_INDEX)
    U = np.array(Qref, dtype=float)
    U[:, ai] = np.unwrap(U[:, ai], axis=0)
    spl = CubicSpline(t, U, axis=0)
    m = min(max_shift_samples, n // 4)

    def mask_for(lo, hi):
        return (t + lo >= t[0] - 1e-12) & (t + hi <= t[-1] + 1e-12)

    def sse(delta, mask):
        dd = Q[mask] - spl(t[mask] + delta)
        dd[:, ai] = wrap_angle(dd[:, ai])
        return float(np.sum(dd * dd))

    best = None
    for s in range(-m, m + 1):
        if s == 0:
            continue
        mask = mask_for(s * dt, s * dt)
        v = sse(s * dt, mask) / max(1, mask.sum())
        if best is None or v < best[1]:
            best = (s * dt, v)
    lo, hi = best[0] - dt, best[0] + dt
    mask = mask_for(lo, hi)
    if mask.sum() < n // 2:
        return None
    r = minimize_scalar(lambda x: sse(x, mask), bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-12})
    delta = float(r.x)
    mask = mask_for(delta, delta)
    return delta, float(error_fn(Q[mask], spl(t[mask] + delta)))


def gravity_variant_params(params, factor: float):
    """params with g scaled by factor (0: no gravity, -1: gravity reversed), not validated."""
    return with_field(params, "g", factor * params.g)

