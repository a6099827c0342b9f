"""Every row of the computed Table 1, the prototype's variant rows and the figures behind them,
against computations written in this file by brute force from the designs' parameters.

Nothing here calls crossval.studies.table1's helpers (its support functions, samplers, reaches,
optimisers or inertia code); only the computed table itself (the session fixture, ``crossval
table --json``'s content) is read. The geometry is written from the docstrings of
crossval.foundations.params (the motor frames) and crossval.studies.table1.designs (the four
mechanisms); each method and the resolution it gives:

* support function h(d) = max_q CoM(q) . d: the maximum over each mechanism's actuators by
  brute force (a pendulum's angle on a 1-degree grid, then Newton on the stationarity condition to
  rounding; a slider box or cable tetrahedron at its vertices, where a linear function peaks);
  its extremes over the unit sphere from 4000 seeded Fibonacci directions (0.056 rad apart),
  each of the three best refined by 18 shrinking 21 x 21 tangent grids to 1e-12 rad. h is
  Lipschitz with constant max |CoM| <= R, so the extremes are resolved to ~1e-12 R; bound 1e-9 R;
* reach (the directionality's worst-direction rate): the 2-D zonotope's support on a 3600-point
  circle refined by 14 shrinking 41-point grids; the rest configurations of the four pendulums by
  least squares on the horizontal CoM from seeded starts;
* eccentricity: the inertia sum_k m (|p_k|^2 1 - p_k p_k^T) + I_s 1 built here, its uniform mean
  over 100 000 samples of a second seed (agreement within 5 combined standard errors), its
  maximum by Nelder-Mead from the best samples and its minimum by least squares on the deviator
  (isotropy);
* reading C (the CoM exactly along d): the stationary points of the Lagrangian, each bob at the
  top or the bottom of its circle along n = d - W^T mu, solved for mu over all 16 patterns.

The eccentricity rows of the four designs and the prototype's mean eccentricity are compared
with independent sampling and closed forms in tests/test_table1.py and are not repeated here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import fsolve, least_squares, minimize

from crossval.foundations.params import PAPER, PROTOTYPE
from tests.conftest import SEED
from tests.rotations import rz

#: One xdist worker runs the Table 1 tests (they share the session's computed table).
pytestmark = pytest.mark.xdist_group("table1")

# -- geometry, from the docstrings ---------------------------------------------------------------
EPS = math.acos(-1.0 / 3.0)  # the tetrahedral angle


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


#: B_R_1 = I, B_R_2 = Ry(eps), B_R_3 = Rz(+120 deg) Ry(eps), B_R_4 = Rz(-120 deg) Ry(eps)
BR = np.array([np.eye(3), _ry(EPS), rz(2 * math.pi / 3) @ _ry(EPS),
               rz(-2 * math.pi / 3) @ _ry(EPS)])
U = BR[:, :, 2]  # the motor axes (the sliders' spokes, the cable mounts' directions)
SUPPORT_TOL = 1e-9  # resolution of the brute-force extremes over directions (module docstring)


def _unit(D):
    D = np.atleast_2d(np.asarray(D, dtype=float))
    return D / np.linalg.norm(D, axis=1)[:, None]


def _fibonacci(n, rng):
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = i * math.pi * (3.0 - math.sqrt(5.0)) + rng.uniform(0.0, 2 * math.pi)
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)


def _tangent(d):
    a = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = np.cross(d, a)
    t1 /= np.linalg.norm(t1)
    return np.stack([t1, np.cross(d, t1)])


def _refine(f, d, sign, width=0.1, n=21, iters=18):
    """sign * min of sign * f around the unit direction d: shrinking n x n tangent grids."""
    x = np.linspace(-1.0, 1.0, n)
    X, Y = (g.ravel() for g in np.meshgrid(x, x))
    best = sign * f(d[None])[0]
    for _ in range(iters):
        t = _tangent(d)
        cand = _unit(d + width * (X[:, None] * t[0] + Y[:, None] * t[1]))
        v = sign * f(cand)
        k = int(np.argmin(v))
        if v[k] < best:
            best, d = v[k], cand[k]
        width /= 4.0
    return sign * best


def sphere_extremes(f, rng, n=4000, starts=3):
    """(min, max) of f over unit directions: Fibonacci sampling, then refinement."""
    D = _fibonacci(n, rng)
    h = f(D)
    lo = min(_refine(f, D[k], 1.0) for k in np.argsort(h)[:starts])
    hi = max(_refine(f, D[k], -1.0) for k in np.argsort(-h)[:starts])
    return lo, hi


GRID = np.linspace(0.0, 2 * math.pi, 361)[:-1]  # a pendulum's angle, 1 degree apart


def support_pendulums(D, r_m, r_p):
    """h(d) of the four pendulums (bob i at B_R_i (r_p cos a, r_p sin a, r_m), CoM their mean):
    each bob's best angle on GRID, then 4 Newton steps on d/da (p_i . d) = 0 (quadratic from
    within half a degree: the maximum to rounding)."""
    D = _unit(D)
    total = np.zeros(len(D))
    for i in range(4):
        x, y, z = D @ BR[i][:, 0], D @ BR[i][:, 1], D @ BR[i][:, 2]
        a = GRID[np.argmax(np.cos(GRID) * x[:, None] + np.sin(GRID) * y[:, None], 1)]
        for _ in range(4):
            f1, f2 = -np.sin(a) * x + np.cos(a) * y, -(np.cos(a) * x + np.sin(a) * y)
            a = a - np.where(f2 < 0, f1 / np.where(f2 < 0, f2, -1.0), 0.0)  # flat circle: stay
        total += r_m * z + r_p * (np.cos(a) * x + np.sin(a) * y)
    return total / 4


CORNERS = np.array([[(k >> j) & 1 for j in range(4)] for k in range(16)], dtype=float)


def support_sliders(D, R=1.0):
    """max over s in [0, R]^4 of (1/4) sum s_i u_i . d: linear, so at one of the 16 corners."""
    return (R / 4 * (CORNERS[None] * (_unit(D) @ U.T)[:, None, :]).sum(-1)).max(1)


def support_cable(D, R=1.0):
    """max over the tetrahedron of the mounts R u_i of p . d: at a vertex."""
    return R * (_unit(D) @ U.T).max(1)


def bobs(r_m, r_p, A):
    A = np.atleast_2d(A)
    loc = np.stack([r_p * np.cos(A), r_p * np.sin(A), np.full(A.shape, r_m)], -1)
    return np.einsum("kij,nkj->nki", BR, loc)


def com_pendulums(a, r_m=PAPER.r_m, r_p=PAPER.r_p):
    return bobs(r_m, r_p, a)[0].mean(0)


def jac_pendulums(a, r_m=PAPER.r_m, r_p=PAPER.r_p):
    """(3, 4): bob k moves on its circle with a_k only."""
    loc = np.stack([-r_p * np.sin(a), r_p * np.cos(a), np.zeros(4)], -1)
    return np.einsum("kij,kj->ik", BR, loc) / 4


def fd_jacobian(fun, q, h=1e-6):
    q = np.asarray(q, dtype=float)
    return np.stack([(fun(q + h * e) - fun(q - h * e)) / (2 * h) for e in np.eye(q.size)], -1)


THETA = np.linspace(0.0, 2 * math.pi, 3601)[:-1]


def reach(G):
    """min over unit 2-D d of max over |rate_k| <= 1 of d . G rate = sum_k |d . g_k| (every
    rate free: the rest configurations used are interior), on THETA then refined."""
    def h(th):
        return np.abs(np.stack([np.cos(th), np.sin(th)], 1) @ G).sum(1)

    v = h(THETA)
    best = np.inf
    for k in np.argsort(v)[:3]:
        c, w, b = THETA[k], THETA[1] - THETA[0], v[k]
        for _ in range(14):
            cand = c + np.linspace(-w, w, 41)
            hv = h(cand)
            j = int(np.argmin(hv))
            if hv[j] < b:
                b, c = hv[j], cand[j]
            w /= 8.0
        best = min(best, b)
    return float(best)


def inertia(P, m, static):
    """(N, 3, 3): sum_k m (|p_k|^2 1 - p_k p_k^T) + static 1, term by term."""
    eye = np.eye(3)
    out = np.tile(static * eye, (P.shape[0], 1, 1))
    for k in range(P.shape[1]):
        p = P[:, k]
        out += m * ((p * p).sum(1)[:, None, None] * eye - p[:, :, None] * p[:, None, :])
    return out


def eccentricity(P, m, static):
    w = np.linalg.eigvalsh(inertia(P, m, static))
    return np.sqrt(np.clip(1.0 - (w[:, 0] / w[:, 2]) ** 2, 0.0, 1.0))


@pytest.fixture(scope="module")
def table(table1_result):
    return table1_result


def test_geometry_is_the_documented_one():
    """The motor frames written here from the parameters' docstring are orthonormal, their axes
    tetrahedral (u_i . u_j = -1/3) and summing to zero (which the derivations below use)."""
    for R_ in BR:
        assert np.max(np.abs(R_.T @ R_ - np.eye(3))) <= 1e-15
    G = U @ U.T
    assert np.max(np.abs(G - (4 / 3 * np.eye(4) - 1 / 3))) <= 1e-15
    assert np.max(np.abs(U.sum(0))) <= 1e-15
    a = np.random.default_rng(SEED).uniform(0, 2 * math.pi, 4)
    assert np.max(np.abs(fd_jacobian(com_pendulums, a) - jac_pendulums(a))) <= 1e-9


# -- torque arm rows -----------------------------------------------------------------------------
def test_torque_arm_rows_against_brute_force_support(table):
    """A wrong support function, a wrong range over directions or a mislabelled min / max in any
    design's torque-arm row: each row's min and max equal the extremes over the unit sphere of the
    brute-force support function (module docstring; resolution 1e-12 R, bound 1e-9 R; measured
    6e-14 R at the worst, the cable's minimum)."""
    rng = np.random.default_rng(SEED + 11)
    D = table["designs"]
    brute = {"four_pendulums": lambda d: support_pendulums(d, PAPER.r_m, PAPER.r_p),
             "four_sliders": lambda d: support_sliders(d, PAPER.R),
             "cable_mass": lambda d: support_cable(d, PAPER.R)}
    for name, f in brute.items():
        lo, hi = sphere_extremes(f, rng)
        arm = D[name]["torque_arm"]
        assert abs(arm["min"] - lo / PAPER.R) <= SUPPORT_TOL, name
        assert abs(arm["max"] - hi / PAPER.R) <= SUPPORT_TOL, name
    # the single pendulum reaches L d for every unit d (psi = atan2(d_y, d_x), theta =
    # acos(-d_z)), and no configuration of a 1-degree grid gets beyond L: h = L everywhere
    L = PAPER.R
    for d in _fibonacci(200, rng):
        psi, th = math.atan2(d[1], d[0]), math.acos(-d[2])
        p = L * np.array([math.sin(th) * math.cos(psi), math.sin(th) * math.sin(psi),
                          -math.cos(th)])
        assert abs(p @ d - L) <= 1e-12
    psi, th = np.meshgrid(GRID, GRID[:181])
    P = L * np.stack([np.sin(th) * np.cos(psi), np.sin(th) * np.sin(psi), -np.cos(th)], -1)
    assert np.max(P.reshape(-1, 3) @ _fibonacci(200, rng).T) <= L + 1e-12
    arm = D["single_pendulum"]["torque_arm"]
    assert abs(arm["min"] - L / PAPER.R) <= 1e-12 and abs(arm["max"] - L / PAPER.R) <= 1e-12


def test_torque_arm_readings_against_brute_force(table):
    """A wrong reading of the torque arm on a circle of directions (the sliders' A2 and B) or of
    the radial function (the four pendulums' C): the sliders' readings are the extremes of the
    brute-force support on the circle d perpendicular to u1 x u2 (A2) and to u1 (B) (bound 1e-7 R:
    the table refines its 7201-point circle by scipy's bounded search, whose resolution in angle
    is sqrt(eps) |angle| ~ 4e-8 rad; measured 1.7e-9 R at A2's minimum, a kink); the four
    pendulums' C values are the largest stationary point of the Lagrangian along each axis
    (bound 1e-9 R; measured 1e-16 R), and C(-u1) = C(u1) (shifting every angle by pi maps the CoM c to -c, as sum
    u_i = 0)."""
    sl = table["designs"]["four_sliders"]["torque_arm"]["readings"]
    t = np.linspace(0.0, 2 * math.pi, 72_001)
    for key, normal in (("A2_two_axes_horizontal", np.cross(U[0], U[1])),
                        ("B_spoke_1_vertical", U[0])):
        W = _tangent(_unit(normal)[0])
        h = support_sliders(np.outer(np.cos(t), W[0]) + np.outer(np.sin(t), W[1]))
        # the circle's extremes: refined on the sphere restricted to the circle by a finer scan
        lo, hi = h.min(), h.max()
        for k, sign in ((int(np.argmin(h)), 1.0), (int(np.argmax(h)), -1.0)):
            tt = t[k] + np.linspace(-1e-4, 1e-4, 20_001)
            hh = support_sliders(np.outer(np.cos(tt), W[0]) + np.outer(np.sin(tt), W[1]))
            lo, hi = (min(lo, hh.min()), hi) if sign > 0 else (lo, max(hi, hh.max()))
        assert abs(sl[key]["min"] - lo) <= 1e-7 and abs(sl[key]["max"] - hi) <= 1e-7, key

    c = table["designs"]["four_pendulums"]["torque_arm"]["readings"]["C_radial_on_symmetry_axes"]
    face = np.cross(U[0], U[1])
    want = {"motor_axis_u1": U[0], "minus_motor_axis": -U[0],
            "edge_u1_plus_u2": U[0] + U[1], "face_u1_cross_u2": face}
    got = {key: radial_by_stationary_points(d) for key, d in want.items()}
    for key in want:
        assert abs(c[key] - got[key]) <= SUPPORT_TOL, (key, c[key], got[key])
    assert abs(got["motor_axis_u1"] - got["minus_motor_axis"]) <= 1e-12
    # along the edge and the face the support point lies on the axis: C = h there
    for key in ("edge_u1_plus_u2", "face_u1_cross_u2"):
        assert abs(got[key] - support_pendulums(want[key], PAPER.r_m, PAPER.r_p)[0]) <= 1e-12
    # along a motor axis it does not: a dimple below h(u1) = 1/sqrt 3
    assert got["motor_axis_u1"] < support_pendulums(U[0], PAPER.r_m, PAPER.r_p)[0] - 0.05


def radial_by_stationary_points(d, r_m=PAPER.r_m, r_p=PAPER.r_p):
    """max c . d over {c(a) : W c(a) = 0} (W the plane perpendicular to d): at a constrained
    stationary point each bob is stationary for n . p_i on its circle, n = d - W^T mu, i.e. at
    r_m u_i + s_i r_p P_i n / |P_i n| with s_i = +-1; for each of the 16 sign patterns solve
    W c(mu) = 0 for mu from a 7 x 7 grid of starts; the largest c . d found."""
    d = _unit(d)[0]
    W = _tangent(d)
    best = -np.inf
    for pattern in CORNERS * 2.0 - 1.0:
        def points(mu, pattern=pattern):
            n = d - W.T @ mu
            Pn = n[None, :] - (U @ n)[:, None] * U
            with np.errstate(invalid="ignore", divide="ignore"):  # n along an axis: no point
                return r_m * U + pattern[:, None] * r_p * Pn / np.linalg.norm(Pn, axis=1)[:, None]

        for mu0 in np.stack(np.meshgrid(*[np.linspace(-1.5, 1.5, 7)] * 2), -1).reshape(-1, 2):
            # full_output: no warning where fsolve stalls; a start at a solution stalls there
            mu = fsolve(lambda m: W @ points(m).mean(0), mu0, xtol=1e-14, full_output=True)[0]
            c = points(mu).mean(0)
            # a solution, whatever fsolve's flag says
            if np.all(np.isfinite(c)) and np.max(np.abs(W @ c)) <= 1e-13:
                best = max(best, float(c @ d))
    return best


# -- directionality rows -------------------------------------------------------------------------
def _rest_configs_pendulums(v, rng, n_starts=24, n_keep=3):
    """Up to n_keep rest configurations of the four pendulums for down = v: W c(a) = 0 with
    c . v > 0, by least squares from seeded uniform starts."""
    W = _tangent(v)
    out = []
    for a0 in rng.uniform(0.0, 2 * math.pi, (n_starts, 4)):
        if len(out) == n_keep:
            break
        r = least_squares(lambda a: W @ com_pendulums(a), a0, jac=lambda a: W @ jac_pendulums(a),
                          xtol=1e-15, ftol=1e-15, gtol=1e-15)
        c = com_pendulums(r.x)
        if np.max(np.abs(W @ c)) < 1e-12 and c @ v > 1e-3 * PAPER.R:
            out.append(r.x)
    return out


def test_directionality_rows_against_brute_force_reach(table):
    """A wrong directionality verdict or figure (the worst orientation's reach, the generic
    fraction, the steering gap, the singular value) for any design: recomputed here with the
    mechanisms' Jacobians written here and the brute-force reach.

    * four sliders and cable mass: their rest configurations are interior (all rates free) and
      their Jacobians constant (U^T / 4 and 1), so the worst reach over orientations is the
      minimum over unit d of sum_k |d . J e_k| (d is horizontal for some orientation): 1/sqrt 6
      and 1 (bound 1e-9; measured 1e-13); every singular value of the horizontal part is
      1/(2 sqrt 3) and 1;
    * single pendulum: hanging (down = -e_z) its horizontal Jacobian has rank 1 (reach 0); the
      one rolling axis is the heading psi, so 360 headings 1 degree apart leave a 1-degree gap
      (steered: below 1.5); the gimbal variant hanging has rank 2 and reach 1;
    * four pendulums: for 12 seeded orientations and the table's worst one, least squares finds a
      rest configuration with reach above 0.05 (measured 0.25 at the worst): omni.

    The generic fraction (uniform samples, each resting with its CoM down, with reach > 0) is
    100 % for every design (300 samples each here)."""
    D = table["designs"]
    rng = np.random.default_rng(SEED + 12)
    J_sliders, J_cable = U.T / 4, np.eye(3)
    for name, J, want in (("four_sliders", J_sliders, 1 / math.sqrt(6)),
                          ("cable_mass", J_cable, 1.0)):
        lo, _ = sphere_extremes(lambda d, J=J: np.abs(_unit(d) @ J).sum(1), rng, n=2000)
        dr = D[name]["directionality"]
        assert abs(lo - want) <= SUPPORT_TOL, name
        assert abs(dr["worst_orientation_best_reach"] - lo / PAPER.R) <= SUPPORT_TOL, name
        sigma = np.linalg.svd(_tangent(_unit(rng.normal(size=3))[0]) @ J, compute_uv=False)
        assert abs(dr["generic_rest_min_sigma"] - sigma.min() / PAPER.R) <= 1e-12, name
        assert dr["verdict"] == "omni"

    # single pendulum: p = L (sin th cos psi, sin th sin psi, -cos th)
    L = PAPER.R

    def com_single(q):
        psi, th = q
        return L * np.array([math.sin(th) * math.cos(psi), math.sin(th) * math.sin(psi),
                             -math.cos(th)])

    hang = _tangent(np.array([0.0, 0.0, -1.0]))
    lines = []
    for psi in np.linspace(0.0, 2 * math.pi, 361)[:-1]:
        G = hang @ fd_jacobian(com_single, [psi, 0.0])
        assert reach(G) <= 1e-9 and np.linalg.svd(G, compute_uv=False)[1] <= 1e-9
        g = G[:, np.argmax(np.linalg.norm(G, axis=0))]
        lines.append(math.atan2(g[1], g[0]) % math.pi)
    lines = np.sort(lines)
    gap = np.degrees(np.max(np.diff(np.concatenate([lines, [lines[0] + math.pi]]))))
    dr = D["single_pendulum"]["directionality"]
    assert dr["worst_orientation_best_reach"] <= 1e-9
    assert abs(dr["steering"]["max_heading_gap_deg"] - gap) <= 1e-6 and gap < 1.5
    assert dr["verdict"] == "steered"

    def com_gimbal(q):
        th, ph = q
        return L * np.array([-math.sin(th) * math.cos(ph), math.sin(ph),
                             -math.cos(th) * math.cos(ph)])

    G = hang @ fd_jacobian(com_gimbal, [0.0, 0.0])
    note = dr["gimbal_variant_at_hanging_rest"]
    assert note["rank"] == 2 == np.linalg.matrix_rank(G, 1e-6)
    assert abs(note["reach"] - reach(G) / PAPER.R) <= 1e-8

    # four pendulums: omni
    worst_v = np.array(D["four_pendulums"]["directionality"]["worst_orientation_down"])
    for v in list(_fibonacci(12, rng)) + [worst_v]:
        configs = _rest_configs_pendulums(v, rng)
        best = max(reach(_tangent(v) @ jac_pendulums(a)) for a in configs)
        assert best >= 0.05 * PAPER.R, v
    dr = D["four_pendulums"]["directionality"]
    # the table's worst is a positive reach, at most that of any 3 of the 4 generators (each of
    # length <= r_p / 4): reach <= 3 r_p / 4
    assert 0.0 < dr["worst_orientation_best_reach"] <= 3 * PAPER.r_p / (4 * PAPER.R)
    assert dr["verdict"] == "omni"

    # the generic fraction, by sampling here
    samplers = {
        "single_pendulum": (lambda n: rng.uniform(0, 2 * math.pi, (n, 2)), com_single),
        "four_sliders": (lambda n: rng.uniform(0, PAPER.R, (n, 4)),
                         lambda s: (s[:, None] * U).mean(0)),
        "cable_mass": (lambda n: PAPER.R * rng.dirichlet(np.ones(4), n) @ U, lambda p: p),
        "four_pendulums": (lambda n: rng.uniform(0, 2 * math.pi, (n, 4)), com_pendulums)}
    for name, (sample, com) in samplers.items():
        full = 0
        qs = sample(300)
        for q in qs:
            c = com(q)
            G = _tangent(c / np.linalg.norm(c)) @ fd_jacobian(com, q)
            full += reach(G) > 1e-9 * PAPER.R
        assert D[name]["directionality"]["generic_rest_fraction_full_rank"] == 1.0 == full / 300


# -- the prototype and its variants --------------------------------------------------------------
def _prototype_like(r_p, k):
    """(params, I_s) of the prototype with rod r_p and static inertia k M R^2."""
    p = PROTOTYPE.replace(r_p=r_p)
    return p, k * p.M * p.R**2


def _mean_eccentricity(p, static, rng, n=100_000):
    e = eccentricity(bobs(p.r_m, p.r_p, rng.uniform(0, 2 * math.pi, (n, 4))), p.m, static)
    return e.mean(), e.std(ddof=1) / math.sqrt(n), e


def _max_eccentricity(p, static, rng, n=20_000):
    """The largest eccentricity: Nelder-Mead from the 3 best of n uniform samples."""
    A = rng.uniform(0, 2 * math.pi, (n, 4))
    e = eccentricity(bobs(p.r_m, p.r_p, A), p.m, static)
    best = e.max()
    for k in np.argsort(-e)[:3]:
        r = minimize(lambda a: -eccentricity(bobs(p.r_m, p.r_p, a), p.m, static)[0], A[k],
                     method="Nelder-Mead", options={"xatol": 1e-11, "fatol": 1e-16,
                                                    "maxiter": 8000, "maxfev": 8000})
        best = max(best, -r.fun)
    return best


def _min_eccentricity(p, static, rng, n_starts=6):
    """The smallest eccentricity: least squares on the deviator of the bobs' second moment
    S = sum m p p^T (the static part is isotropic, so I is isotropic iff S is)."""
    iu = np.triu_indices(3)

    def dev(a):
        P = bobs(p.r_m, p.r_p, a)[0]
        S = p.m * P.T @ P
        return (S - np.trace(S) / 3 * np.eye(3))[iu] / np.trace(S)

    best = 1.0
    for a0 in rng.uniform(0, 2 * math.pi, (n_starts, 4)):
        r = least_squares(dev, a0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
        best = min(best, eccentricity(bobs(p.r_m, p.r_p, r.x), p.m, static)[0])
    return best


def test_prototype_rows_against_independent_figures(table):
    """A wrong prototype row (power factor, effective torque arm range, eccentricity extremes):
    4 m / M from the preset; the effective torque arm f h(d) / R with f = 4 m / (M + 4 m) and h
    the brute-force support of the prototype's geometry (bound 1e-9); the eccentricity's maximum
    by sampling and Nelder-Mead (bound 1e-9: measured 1e-16) and its minimum 0 by an isotropic
    configuration found here (e below 1e-6; measured 0)."""
    pr = table["prototype"]
    p = PROTOTYPE
    assert abs(pr["power_factor"] - 4 * p.m / p.M) <= 1e-15
    f = 4 * p.m / (p.M + 4 * p.m)
    lo, hi = sphere_extremes(lambda d: support_pendulums(d, p.r_m, p.r_p),
                             np.random.default_rng(SEED + 13))
    assert abs(pr["effective_torque_arm"]["min"] - f * lo / p.R) <= SUPPORT_TOL
    assert abs(pr["effective_torque_arm"]["max"] - f * hi / p.R) <= SUPPORT_TOL
    rng = np.random.default_rng(SEED + 14)
    ec = pr["eccentricity"]
    assert abs(ec["max"] - _max_eccentricity(p, p.I_s, rng)) <= 1e-9
    assert ec["min"] <= 1e-6 and _min_eccentricity(p, p.I_s, rng) <= 1e-6


VARIANTS = {"rp_0.10_solid_sphere": (PROTOTYPE.r_p, 2 / 5),
            "rp_0.10_thin_shell": (PROTOTYPE.r_p, 2 / 3),
            "rp_ideal_solid_sphere": (PROTOTYPE.R * math.sqrt(2 / 3), 2 / 5),
            "rp_ideal_thin_shell": (PROTOTYPE.R * math.sqrt(2 / 3), 2 / 3)}


@pytest.mark.parametrize("label", VARIANTS)
def test_prototype_variant_row(table, label):
    """A variant row computed with the wrong rod, static inertia, sample or direction: its r_p and
    k are the documented ones (the preset's 0.10 m or the ideal R sqrt(2/3); k = 2/5 solid sphere,
    2/3 thin shell); its mean eccentricity is that of 100 000 uniform samples drawn here (5
    combined standard errors, 0.003; measured within 0.75 of them); its maximum that of sampling
    and Nelder-Mead here (bound 1e-9; measured 1e-16); its minimum 0 (an isotropic configuration
    found here; e < 1e-6, measured 4e-8 at most); its effective torque arm maximum f h_max / R from
    the brute-force support (bound 1e-9)."""
    r_p, k = VARIANTS[label]
    v = table["prototype"]["variants"][label]
    p, static = _prototype_like(r_p, k)
    assert abs(v["r_p"] - r_p) <= 1e-15 and abs(v["k"] - k) <= 1e-15
    rng = np.random.default_rng(SEED + 20 + list(VARIANTS).index(label))
    mean, se, _ = _mean_eccentricity(p, static, rng)
    assert abs(v["mean"] - mean) <= 5 * math.hypot(se, v["std_error"]), (v["mean"], mean)
    assert abs(v["max"] - _max_eccentricity(p, static, rng)) <= 1e-9
    assert v["min"] <= 1e-6 and _min_eccentricity(p, static, rng) <= 1e-6
    f = 4 * p.m / (p.M + 4 * p.m)
    hi = sphere_extremes(lambda d: support_pendulums(d, p.r_m, p.r_p), rng, n=1000)[1]
    assert abs(v["effective_torque_arm_max"] - f * hi / p.R) <= SUPPORT_TOL


def test_what_it_takes_reaches_the_printed_figures(table):
    """A wrong root of 'what it takes': at the r_p it names (solid sphere) and at the k it names
    (the ideal r_p) the mean eccentricity of 100 000 samples drawn here is the printed 73 % (5
    combined standard errors: 0.003, i.e. 0.002 m of r_p or 0.01 of k; measured 0.5 of them), and
    at its r_p for the torque arm the effective maximum from the brute-force support is the printed
    20 %."""
    w = table["prototype"]["what_it_takes"]
    rng = np.random.default_rng(SEED + 30)
    n_common = table["prototype"]["what_it_takes_n_samples"]
    for r_p, k in ((w["r_p_for_mean_73_solid_sphere"], 2 / 5),
                   (PROTOTYPE.R * math.sqrt(2 / 3), w["k_for_mean_73_at_ideal_rp"])):
        p, static = _prototype_like(r_p, k)
        mean, se, e = _mean_eccentricity(p, static, rng)
        se_table = e.std(ddof=1) / math.sqrt(n_common)  # the table's common sample's error
        assert abs(mean - 0.73) <= 5 * math.hypot(se, se_table), (r_p, k, mean)
    p, _ = _prototype_like(w["r_p_for_torque_arm_20"], 2 / 5)
    f = 4 * p.m / (p.M + 4 * p.m)
    hi = sphere_extremes(lambda d: support_pendulums(d, p.r_m, p.r_p), rng, n=1000)[1]
    assert abs(f * hi / p.R - 0.20) <= SUPPORT_TOL
