"""Table 1 (paper Sect. 5): every computed cell against an independent reference.

References used here are written in this file, not taken from crossval.studies.table1: closed-form
support functions, hand-derived extremal values, finite-difference Jacobians, dense seeded
sampling with an inertia tensor built here, and the engines' own model facts.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from crossval.checks.tolerances import Tolerance
from crossval.errors import ParameterError
from crossval.foundations.params import PAPER, PROTOTYPE, motor_axes, motor_rotations
from crossval.studies import table1
from tests.conftest import SEED, engine_for

#: One xdist worker runs this module's tests (they share an expensive fixture).
pytestmark = pytest.mark.xdist_group("table1")

TOL = {t.quantity: t.bound for t in table1.TABLE1_TOLERANCES}
U = motor_axes()
N_TABLE = 20_000


@pytest.fixture(scope="module")
def table(table1_result):
    return table1_result


# -- independent references ---------------------------------------------------------------------
def ref_bobs(params, A):
    """Bob positions B_R_i (r_p cos a, r_p sin a, r_m), A (N, 4) -> (N, 4, 3)."""
    BR = motor_rotations()
    out = np.empty(A.shape + (3,))
    for i in range(4):
        local = np.stack([params.r_p * np.cos(A[:, i]), params.r_p * np.sin(A[:, i]),
                          np.full(A.shape[0], params.r_m)], 1)
        out[:, i] = local @ BR[i].T
    return out


def ref_ecc(P, m=1.0, static=0.0):
    """e = sqrt(1 - (I_min/I_max)^2) of point masses P (N, k, 3), built term by term."""
    N = P.shape[0]
    I = np.tile(static * np.eye(3), (N, 1, 1))
    for k in range(P.shape[1]):
        p = P[:, k]
        I += m * ((p * p).sum(1)[:, None, None] * np.eye(3) - p[:, :, None] * p[:, None, :])
    w = np.linalg.eigvalsh(I)
    return np.sqrt(np.clip(1 - (w[:, 0] / w[:, 2]) ** 2, 0, 1))


def ref_support_four(d, params=PAPER):
    d = np.atleast_2d(d) / np.linalg.norm(np.atleast_2d(d), axis=1)[:, None]
    total = np.zeros(d.shape[0])
    for u in U:
        c = d @ u
        total += params.r_m * c + params.r_p * np.linalg.norm(d - c[:, None] * u, axis=1)
    return total / 4


def ref_support_sliders(d, R=1.0):
    d = np.atleast_2d(d) / np.linalg.norm(np.atleast_2d(d), axis=1)[:, None]
    return R / 4 * sum(np.maximum(0.0, d @ u) for u in U)


def ref_support_cable(d, R=1.0):
    d = np.atleast_2d(d) / np.linalg.norm(np.atleast_2d(d), axis=1)[:, None]
    return R * np.max(d @ U.T, axis=1)


REF_SUPPORT = {"four_pendulums": ref_support_four, "four_sliders": ref_support_sliders,
               "cable_mass": ref_support_cable,
               "single_pendulum": lambda d: np.ones(np.atleast_2d(d).shape[0])}


def random_dirs(rng, n):
    d = rng.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1)[:, None]


# -- torque arm ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", table1.DESIGNS)
def test_optimiser_matches_closed_form_support(name, rng):
    design = table1.make_designs(PAPER)[name]
    for d in random_dirs(rng, 5):
        opt, q = design.maximize_along(d, rng, 8)
        assert abs(opt - REF_SUPPORT[name](d)[0]) <= TOL["table1_support_closed_form"]
        # the maximiser is a real configuration: its CoM . d is the optimum
        assert abs(design.com(np.asarray(q)) @ d - opt) <= 1e-12


@pytest.mark.parametrize("name", table1.DESIGNS)
def test_sampled_com_never_beyond_support(name, rng):
    design = table1.make_designs(PAPER)[name]
    c = design.com(design.sample(rng, 20_000))
    D = random_dirs(rng, 50)
    assert np.all((c @ D.T).max(0) <= REF_SUPPORT[name](D) + 1e-12)
    # and the samples come close to it (the closed form is not a loose bound)
    assert np.all((c @ D.T).max(0) >= REF_SUPPORT[name](D) - 0.1)


def test_torque_arm_ranges_closed_form(table):
    D = table["designs"]
    # hand-derived extremes (R = 1): sliders 1/(2 sqrt 6) at the 12 face normals, 1/(2 sqrt 3) at the
    # 6 cube-axis directions; four pendulums 1/sqrt 3 along a motor axis, 2/3 at the cube axes;
    # cable mass 1/3 opposite a mount, 1 at a mount; single pendulum 1 everywhere
    expect = {"single_pendulum": (1.0, 1.0), "four_sliders": (1 / (2 * math.sqrt(6)), 1 / (2 * math.sqrt(3))),
              "four_pendulums": (1 / math.sqrt(3), 2 / 3), "cable_mass": (1 / 3, 1.0)}
    for name, (lo, hi) in expect.items():
        assert abs(D[name]["torque_arm"]["min"] - lo) <= 1e-9, name
        assert abs(D[name]["torque_arm"]["max"] - hi) <= 1e-9, name
        assert D[name]["torque_arm"]["closed_form_vs_optimiser_max_abs"] <= TOL["table1_support_closed_form"]


@pytest.mark.parametrize("name", ["four_sliders", "four_pendulums", "cable_mass"])
def test_torque_arm_range_is_the_true_range(name, table, rng):
    h = REF_SUPPORT[name](random_dirs(rng, 100_000))
    t = table["designs"][name]["torque_arm"]
    assert h.min() >= t["min"] - 1e-12 and h.max() <= t["max"] + 1e-12
    assert h.min() <= t["min"] + 2e-3 and h.max() >= t["max"] - 2e-3


def test_four_pendulum_torque_arm_readings(table):
    r = table["designs"]["four_pendulums"]["torque_arm"]["readings"]
    # B: d in the plane perpendicular to u1; reference: dense circle of the closed form
    e1, e2 = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])  # u1 = e_z
    t = np.linspace(0, 2 * np.pi, 200_001)
    h = ref_support_four(np.outer(np.cos(t), e1) + np.outer(np.sin(t), e2))
    assert abs(r["B_motor_axis_1_vertical"]["min"] - h.min()) <= 1e-9
    assert abs(r["B_motor_axis_1_vertical"]["max"] - h.max()) <= 1e-9
    # A2 (two motor axes horizontal) spans the whole range of A
    assert abs(r["A2_two_axes_horizontal"]["min"] - 1 / math.sqrt(3)) <= 1e-9
    assert abs(r["A2_two_axes_horizontal"]["max"] - 2 / 3) <= 1e-9
    # C (radial function): never beyond the support function; the edge direction is attained
    c = r["C_radial_on_symmetry_axes"]
    assert c["motor_axis_u1"] <= 1 / math.sqrt(3) + 1e-12
    assert c["motor_axis_u1"] < 1 / math.sqrt(3) - 0.05  # a dimple: the set is not convex there
    assert abs(c["edge_u1_plus_u2"] - 2 / 3) <= 1e-9


# -- eccentricity -------------------------------------------------------------------------------
def test_single_point_mass_eccentricity_is_one(table, rng):
    for name in ("single_pendulum", "cable_mass"):
        design = table1.make_designs(PAPER)[name]
        e = ref_ecc(design.points(design.sample(rng, 5000)))
        assert np.all(np.abs(e - 1.0) <= 1e-12)
        ec = table["designs"][name]["eccentricity"]
        assert abs(ec["min"] - 1) <= 1e-12 and abs(ec["max"] - 1) <= 1e-12 and abs(ec["mean"] - 1) <= 1e-12


@pytest.mark.parametrize("name", ["four_sliders", "four_pendulums"])
def test_eccentricity_extremes_bound_dense_sampling(name, table, rng):
    design = table1.make_designs(PAPER)[name]
    e = ref_ecc(design.points(design.sample(rng, 100_000)))
    ec = table["designs"][name]["eccentricity"]
    assert e.min() >= ec["min"] - TOL["table1_sampling_bound"]
    assert e.max() <= ec["max"] + TOL["table1_sampling_bound"]
    # the optimiser's configurations really have the reported eccentricities
    for key in ("min", "max"):
        q = np.array(ec[key + "_config"])[None]
        assert abs(ref_ecc(design.points(q))[0] - ec[key]) <= TOL["table1_isotropic"]


def test_four_pendulum_extreme_configurations(table):
    ec = table["designs"]["four_pendulums"]["eccentricity"]
    P = ref_bobs(PAPER, np.array([ec["min_config"]]))[0]
    I = sum((p @ p) * np.eye(3) - np.outer(p, p) for p in P)
    # isotropic: deviatoric part vanishes, so e = 0 exactly (up to rounding)
    assert np.max(np.abs(I - np.trace(I) / 3 * np.eye(3))) <= 1e-12 * np.trace(I)
    assert ec["min"] <= TOL["table1_isotropic"]
    # e = 1 needs I_min = 0: all four bobs on one line through the centre
    P = ref_bobs(PAPER, np.array([ec["max_config"]]))[0]
    s = np.linalg.svd(P, compute_uv=False)
    assert s[1] <= 1e-6 * s[0]


def test_slider_eccentricity_range_closed_form(table):
    # equal slider positions: sum u_i u_i^T = 4/3 1, isotropic (e = 0); one slider out: one mass (e = 1)
    assert ref_ecc((0.5 * U)[None])[0] <= 1e-7
    assert abs(ref_ecc(np.array([[U[0], 0 * U[1], 0 * U[2], 0 * U[3]]]))[0] - 1) <= 1e-12
    ec = table["designs"]["four_sliders"]["eccentricity"]
    assert ec["min"] <= 1e-7 and abs(ec["max"] - 1) <= 1e-9


@pytest.mark.parametrize("name", ["four_sliders", "four_pendulums"])
def test_eccentricity_mean_against_independent_sampling(name, table):
    design = table1.make_designs(PAPER)[name]
    rng2 = np.random.default_rng(SEED + 1)
    e = ref_ecc(design.points(design.sample(rng2, 200_000)))
    se = e.std(ddof=1) / math.sqrt(e.size)
    ec = table["designs"][name]["eccentricity"]
    assert abs(ec["mean"] - e.mean()) <= 5 * math.hypot(se, ec["std_error"])
    assert ec["std_error"] == pytest.approx(e.std() / math.sqrt(N_TABLE), rel=0.1)


def _fd(fun, x, h=1e-6):
    """Central finite differences of fun (scalar or array valued) at x, stacked on the last axis."""
    return np.stack([(np.asarray(fun(x + h * e)) - np.asarray(fun(x - h * e))) / (2 * h)
                     for e in np.eye(x.size)], -1)


@pytest.mark.parametrize("name", table1.DESIGNS)
def test_eccentricity_gradient_against_finite_differences(name, rng):
    from crossval.studies.table1 import optimise

    design = table1.make_designs(PAPER)[name]
    for static in (0.0, 0.3 * design.masses.sum() * design.R**2):
        r2 = optimise._ratio2(design, static)
        assert r2.analytic
        for q in design.sample(rng, 4):
            x = np.asarray(design.to_free(q), dtype=float)
            # the points' derivatives, against the design's own points
            p, dp = design.free_point_derivatives(x)
            assert np.max(np.abs(p - design.points(np.atleast_2d(design.from_free(x)))[0])) <= 1e-14
            fd = _fd(lambda y: design.points(np.atleast_2d(design.from_free(y)))[0], x)
            assert np.max(np.abs(np.moveaxis(fd, -1, 0) - dp)) <= 1e-8
            # (I_min/I_max)^2: value as the plain evaluation, gradient as finite differences
            v, g = r2.value_and_grad(x)
            assert abs(v - r2(x)) <= 1e-14
            assert np.max(np.abs(g - _fd(r2, x))) <= 1e-7 * max(1.0, np.max(np.abs(g)))
            # the isotropy residual: zero iff isotropic, Jacobian as finite differences
            res, jac = r2.deviator(x)
            assert np.max(np.abs(jac - _fd(lambda y, r2=r2: r2.deviator(y)[0], x))) <= 1e-7
            e = ref_ecc(design.points(np.atleast_2d(design.from_free(x))), m=design.masses[0],
                        static=static)[0]
            assert (np.linalg.norm(res) <= 1e-12) == (e <= 1e-6)


def test_gradient_extremes_match_nelder_mead():
    """The gradient optimiser (min: isotropy residual then L-BFGS; max: L-BFGS) against the
    derivative-free Nelder-Mead it replaces, same starts, on the prototype with its static mass
    (an interior maximum) and the four pendulums (e = 0 and e = 1 reached)."""
    from crossval.studies.table1 import optimise

    for params, static in ((PROTOTYPE, PROTOTYPE.I_s), (PAPER, 0.0)):
        design = table1.FourPendulums(params)
        r2 = optimise._ratio2(design, static)
        starts = [design.to_free(q) for q in design.sample(np.random.default_rng(SEED), 2)]
        for sign in (1.0, -1.0):
            new, q_new = optimise._extreme(design, r2, starts, sign)
            old, _ = optimise._extreme_nelder_mead(design, r2, starts, sign)
            # never worse than Nelder-Mead (beyond rounding), and at the same optimum; compared as
            # e^2 = 1 - (I_min/I_max)^2, what both optimise (e = 0 is reached to a few ulps of e^2)
            assert sign * (new**2 - old**2) <= 1e-14
            assert abs(new**2 - old**2) <= 1e-12
            # the configuration really has the reported eccentricity
            assert abs(ref_ecc(design.points(q_new[None]), m=1.0, static=static / params.m)[0]
                       - new) <= 1e-7
    # the prototype's maximum is interior (neither 0 nor 1): a genuine optimum to agree on
    design = table1.FourPendulums(PROTOTYPE)
    r2 = optimise._ratio2(design, PROTOTYPE.I_s)
    starts = [design.to_free(q) for q in design.sample(np.random.default_rng(SEED), 2)]
    assert 0.5 < optimise._extreme(design, r2, starts, -1.0)[0] < 0.99


# -- directionality -----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["single_pendulum", "four_sliders", "cable_mass", "four_pendulums"])
def test_jacobians_match_finite_differences(name, rng):
    design = table1.make_designs(PAPER)[name]
    for q in design.sample(rng, 5):
        h = 1e-6
        fd = np.stack([(design.com(q + h * e) - design.com(q - h * e)) / (2 * h)
                       for e in np.eye(design.n_act)], 1)
        assert np.max(np.abs(fd - design.jacobian(q))) <= 1e-8


def test_planar_reach_known_zonotopes():
    # free unit square generators: h(d) = |d1| + |d2|, min 1 on the axes
    assert abs(table1.planar_reach(np.eye(2), ["free", "free"]) - 1.0) <= 1e-12
    # one-sided three generators at 120 deg: reference from a dense scan
    g = np.array([[math.cos(t), math.sin(t)] for t in (0, 2 * math.pi / 3, 4 * math.pi / 3)]).T
    t = np.linspace(0, 2 * np.pi, 720_001)
    D = np.stack([np.cos(t), np.sin(t)], 1)
    scan = np.maximum(D @ g, 0).sum(1).min()
    assert abs(table1.planar_reach(g, ["up"] * 3) - scan) <= 1e-9
    # a single generator (rank 1) cannot roll sideways
    assert table1.planar_reach(np.array([[1.0], [0.0]]), ["free"]) == 0.0


def test_directionality_verdicts(table):
    D = table["designs"]
    assert D["single_pendulum"]["directionality"]["verdict"] == "steered"
    for name in ("four_sliders", "cable_mass", "four_pendulums"):
        assert D[name]["directionality"]["verdict"] == "omni", name
        assert D[name]["directionality"]["worst_orientation_best_reach"] > 1e-3
    assert D["single_pendulum"]["directionality"]["gimbal_variant_at_hanging_rest"]["rank"] == 2


def test_single_pendulum_hanging_is_rank_one():
    # p = L (sin th cos psi, sin th sin psi, -cos th): at th = 0 dp/dpsi = 0 (finite differences)
    d = table1.SinglePendulum(1.0)
    for psi in np.linspace(0, 2 * np.pi, 7):
        q = np.array([psi, 0.0])
        h = 1e-6
        fd = np.stack([(d.com(q + h * e) - d.com(q - h * e)) / (2 * h) for e in np.eye(2)], 1)
        assert np.linalg.matrix_rank(fd[:2], tol=1e-6) == 1
        # the one direction is the heading psi: every heading is reachable by steering
        assert abs(abs(fd[:2, 1] @ np.array([math.cos(psi), math.sin(psi)])) - 1.0) <= 1e-8


def test_four_pendulum_singular_rest_configuration_exists(table):
    s = table["designs"]["four_pendulums"]["singular_rest_configuration"]
    a = np.array(s["alpha"])
    des = table1.FourPendulums(PAPER)
    c = ref_bobs(PAPER, a[None])[0].mean(0)
    v = c / np.linalg.norm(c)
    h = 1e-6
    fd = np.stack([(ref_bobs(PAPER, (a + h * e)[None])[0].mean(0) - ref_bobs(PAPER, (a - h * e)[None])[0].mean(0))
                   / (2 * h) for e in np.eye(4)], 1)
    P = np.eye(3) - np.outer(v, v)
    sv = np.linalg.svd(P @ fd, compute_uv=False)
    assert np.linalg.norm(c) > 1e-3 and sv[1] <= 1e-7 * sv[0]
    assert np.linalg.norm(des.com(a) - c) <= 1e-14


# -- engines ------------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ["pinocchio", "mujoco"])
def test_engine_facts_match_table1_geometry(engine, rng):
    eng = engine_for(engine, "paper")
    des = table1.FourPendulums(PAPER)
    p = PAPER
    bound = TOL["table1_engine_geometry"]
    for a in rng.uniform(0, 2 * np.pi, (20, 4)):
        f = eng.facts(a)
        com = np.asarray(f.com) * f.total_mass / (4 * p.m)
        I = np.asarray(f.inertia) - (p.I_s + 4 * p.bob_inertia) * np.eye(3)
        assert np.max(np.abs(com - des.com(a))) <= bound * p.R
        assert np.max(np.abs(I - table1.inertia_tensors(des, a[None])[0])) <= bound * 4 * p.m * p.R**2


def test_engine_column_in_table(table):
    for name in ("pinocchio", "mujoco"):
        r = table["designs"]["four_pendulums"]["engines"][name]
        assert r["n_configs"] >= 22
        assert r["com_max_abs_over_R"] <= TOL["table1_engine_geometry"]
        assert r["inertia_max_abs_over_4mR2"] <= TOL["table1_engine_geometry"]
        assert r["eccentricity_squared_max_abs"] <= TOL["table1_engine_geometry"]
        col = r["column"]
        assert abs(col["torque_arm_min"] - 1 / math.sqrt(3)) <= 1e-9
        assert abs(col["torque_arm_max"] - 2 / 3) <= 1e-9
        assert col["eccentricity_min"] <= TOL["table1_isotropic"] and col["eccentricity_max"] >= 1 - 1e-9


def test_engine_crosscheck_prototype():
    out = table1.engine_crosscheck(PROTOTYPE, np.random.default_rng(SEED).uniform(0, 7, (20, 4)))
    for r in out.values():
        assert r["com_max_abs_over_R"] <= TOL["table1_engine_geometry"]
        assert r["eccentricity_squared_with_static_max_abs"] <= TOL["table1_engine_geometry"]


# -- prototype ----------------------------------------------------------------------------------
def test_prototype_figures(table, rng):
    pr = table["prototype"]
    assert abs(pr["power_factor"] - 1.6 / 2.6) <= 1e-15
    frac = 1.6 / 4.2
    # max of the moving-mass support function: r_p sqrt(2/3) (cube-axis direction, |u_i.d| = 1/sqrt 3)
    hmax = PROTOTYPE.r_p * math.sqrt(2 / 3) / PROTOTYPE.R
    assert abs(pr["effective_torque_arm"]["max"] - frac * hmax) <= 1e-9
    rp20 = 0.2 * PROTOTYPE.R / frac / math.sqrt(2 / 3)
    assert abs(pr["what_it_takes"]["r_p_for_torque_arm_20"] - rp20) <= 1e-9
    e = ref_ecc(ref_bobs(PROTOTYPE, rng.uniform(0, 2 * np.pi, (100_000, 4))), m=PROTOTYPE.m,
                static=0.4 * PROTOTYPE.M * PROTOTYPE.R**2)
    ec = pr["eccentricity"]
    assert e.max() <= ec["max"] + TOL["table1_sampling_bound"] and e.max() >= ec["max"] - 0.01
    assert abs(ec["mean"] - e.mean()) <= 5 * math.hypot(ec["std_error"], e.std() / math.sqrt(e.size))
    ideal = pr["variants"]["rp_ideal_solid_sphere"]
    assert 0.915 <= ideal["max"] < 0.925  # the ideal rod and a solid sphere give the printed 92 %


# -- verdicts and output ------------------------------------------------------------------------
def test_verdicts(table):
    D = table["designs"]
    v = {(n, c): D[n][c]["result"]["verdict"] for n in table1.DESIGNS
         for c in ("directionality", "torque_arm", "eccentricity")}
    not_reproduced = {k for k, x in v.items() if x != "reproduced"}
    assert not_reproduced == {("four_sliders", "eccentricity"), ("four_pendulums", "torque_arm"),
                              ("four_pendulums", "eccentricity")}
    pr = table["prototype"]
    assert pr["power_factor_result"]["verdict"] == "reproduced"
    assert pr["torque_arm_result"]["verdict"] == "reproduced"
    assert pr["eccentricity_result"]["verdict"] == "not reproduced"
    assert "57.7" in D["four_pendulums"]["torque_arm"]["result"]["reason"]


def test_rounding_rule():
    assert table1._check("x", 0.665, 67)["ok"] and not table1._check("x", 0.675, 67)["ok"]
    assert table1._check("x", 0.6749, 67)["ok"] and not table1._check("x", 0.6649, 67)["ok"]


def test_result_is_json_and_records_settings(table):
    s = json.dumps(table)
    meta = json.loads(s)["meta"]
    assert meta["seed"] == SEED and meta["n_samples"] == N_TABLE
    assert meta["numpy"] == np.__version__ and "scipy" in meta
    text = table1.format_table(table)
    for name in table1.DESIGNS:
        assert name in text
    assert "not reproduced" in text and "Steered" in text


def test_cli_handler(table, monkeypatch, capsys):
    from crossval.studies.table1.cli import add_cli

    parser = argparse.ArgumentParser()
    add_cli(parser.add_subparsers(dest="command"))
    seen = {}

    def fake(seed, n_samples, progress):
        seen.update(seed=seed, n_samples=n_samples)
        progress("Table 1: a step", 0, 1)
        return table

    monkeypatch.setattr(table1, "compute_table", fake)
    args = parser.parse_args(["table", "--json", "--seed", "7"])
    assert args.func(args) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["meta"]["seed"] == SEED
    assert seen["seed"] == 7
    assert captured.err.splitlines() == [
        "[............................] 0/1 Table 1: a step"]  # progress on stderr, not in the JSON
    args = parser.parse_args(["table"])
    assert args.func(args) == 0
    assert "four_pendulums" in capsys.readouterr().out


def test_progress_reports_every_step_in_order(table):
    from tests.conftest import TABLE1_PROGRESS

    designs = list(table["designs"])
    n = len(designs) + 2
    assert TABLE1_PROGRESS == (
        [(f"Table 1: {d.replace('_', ' ')}", k, n) for k, d in enumerate(designs)]
        + [("Table 1: engine cross-check", n - 2, n), ("Table 1: prototype", n - 1, n),
           ("Table 1: done", n, n)])


@pytest.mark.parametrize("kwargs", [dict(n_samples=0), dict(n_samples=-5), dict(n_samples=True),
                                    dict(n_samples=1.5), dict(n_samples=10), dict(seed=-1),
                                    dict(seed="x"), dict(params="paper"), dict(n_engine=-1)])
def test_bad_input(kwargs):
    with pytest.raises(ParameterError):
        table1.compute_table(**kwargs)


def test_tolerance_entries_are_in_the_one_table():
    assert all(isinstance(t, Tolerance) and t.reason for t in table1.TABLE1_TOLERANCES)
    assert {t.quantity for t in table1.TABLE1_TOLERANCES} == {
        "table1_support_closed_form", "table1_engine_geometry", "table1_sampling_bound",
        "table1_isotropic", "table1_engine_crosscheck"}


# -- rest configurations, reading C and batched reaches (closed forms / Newton vs references) ----
def _horizontal(v):
    v = v / np.linalg.norm(v)
    a = np.array([1.0, 0.0, 0.0]) if abs(v[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    w1 = np.cross(v, a)
    w1 /= np.linalg.norm(w1)
    return np.stack([w1, np.cross(v, w1)])


def test_four_pendulum_rest_newton_satisfies_rest_condition(rng):
    d = table1.FourPendulums(PAPER)
    found = 0
    for v in table1.designs._unit(rng.normal(size=(20, 3))):
        configs = d.rest_configs(v, rng)
        assert configs, v
        W = _horizontal(v)  # a basis built here: the rest condition does not depend on it
        for q in configs:
            c = ref_bobs(PAPER, q[None])[0].mean(0)
            assert np.max(np.abs(W @ c)) <= 1e-12 * PAPER.R
            assert c @ v > 1e-3 * PAPER.R
            found += 1
            # a limit of the Newton iteration: a fixed point of it (to rounding)
            again = d.rest_newton(W, q)
            assert again is not None and np.max(np.abs(again - q)) <= 1e-12
    assert found >= 20


def test_four_pendulum_rest_newton_rejects_unreachable():
    # a CoM shifted 10 R sideways can never be vertical (|CoM| < R): Newton must give up (None)
    class Shifted(table1.FourPendulums):
        def com(self, q):
            return super().com(q) + np.array([10.0, 0.0, 0.0]) * self.R

    d = Shifted(PAPER)
    W = _horizontal(np.array([0.0, 0.0, 1.0]))
    assert d.rest_newton(W, np.zeros(4)) is None


def test_four_pendulum_jacobian_derivative_finite_differences(rng):
    d = table1.FourPendulums(PAPER)
    q = rng.uniform(0, 2 * np.pi, 4)
    h = 1e-6
    fd = np.stack([(d.jacobian(q + h * e)[:, k] - d.jacobian(q - h * e)[:, k]) / (2 * h)
                   for k, e in enumerate(np.eye(4))], 1)
    assert np.max(np.abs(fd - d.jacobian_derivative(q))) <= 1e-8


def test_radial_extent_matches_tight_slsqp(rng):
    from scipy.optimize import minimize

    d = table1.FourPendulums(PAPER)
    for axis in (U[0], -U[0], U[0] + U[1], np.cross(U[0], U[1])):
        got = table1.radial_extent(d, axis, rng)
        u = axis / np.linalg.norm(axis)
        W = _horizontal(u)
        best = -np.inf
        def com(q):
            return ref_bobs(PAPER, q[None])[0].mean(0)

        for q0 in rng.uniform(0, 2 * np.pi, (12, 4)):
            r = minimize(lambda q, u=u: -(com(q) @ u), q0, method="SLSQP",
                         constraints=[{"type": "eq", "fun": lambda q, W=W: W @ com(q)}],
                         options={"ftol": 1e-14, "maxiter": 2000})
            if np.max(np.abs(W @ com(r.x))) < 1e-9:
                best = max(best, -r.fun)
        assert abs(got - best / PAPER.R) <= 1e-7, axis


def test_batched_planar_reaches_equal_one_by_one(rng):
    from crossval.studies.table1.directionality import _planar_reaches

    Gs = rng.normal(size=(50, 2, 4))
    Gs[3, :, 2] = 0.0  # a dead column: the one-by-one path
    Gs[7] = np.outer([1.0, 2.0], [1.0, -1.0, 0.5, 2.0])  # rank 1: reach 0
    kinds = [["free", "up", "down", "free"] if i % 2 else ["free"] * 4 for i in range(50)]
    ref = np.array([table1.planar_reach(G, k) for G, k in zip(Gs, kinds)])
    got = _planar_reaches(Gs, kinds)
    assert np.max(np.abs(got - ref)) <= 1e-12
    assert abs(got[7]) <= 1e-12


# -- fast paths against the methods they replace --------------------------------------------------
def _random_inertias(rng, n):
    """Inertia tensors of 4 random point masses (PSD, generic eigenvalue gaps)."""
    p = rng.normal(size=(n, 4, 3))
    m = rng.uniform(0.5, 2.0, (n, 4))
    s = np.einsum("nk,nki,nkj->nij", m, p, p)
    return np.trace(s, axis1=1, axis2=2)[:, None, None] * np.eye(3) - s


def test_closed_form_eigenvalues_match_lapack():
    from crossval.studies.table1.sampling import extreme_eigenvalues

    A = _random_inertias(np.random.default_rng(3), 20_000)
    lo, hi, ok = extreme_eigenvalues(A)
    w = np.linalg.eigvalsh(A)
    assert ok.mean() > 0.99
    assert np.max(np.abs(lo - w[:, 0])[ok] / w[ok, 2]) < 1e-13
    assert np.max(np.abs(hi - w[:, 2])[ok] / w[ok, 2]) < 1e-13


def test_eccentricity_of_many_matches_lapack_including_degenerate_tensors():
    from crossval.studies.table1.sampling import CLOSED_FORM_MIN, _eccentricity_from

    rng = np.random.default_rng(5)
    A = _random_inertias(rng, 3 * CLOSED_FORM_MIN)
    p = rng.normal(size=(CLOSED_FORM_MIN, 3))  # single point masses: eigenvalues 0, |p|^2, |p|^2
    single = np.sum(p * p, 1)[:, None, None] * np.eye(3) - p[:, :, None] * p[:, None, :]
    A = np.concatenate([A, single, np.eye(3)[None] * 2.0,  # isotropic: e = 0
                        np.zeros((1, 3, 3)),  # no axis: NaN
                        np.diag([1.0, 1.0, 1.5])[None], np.diag([1.0, 1.5, 1.5])[None]])
    w = np.linalg.eigvalsh(A)
    ref = _eccentricity_from(w[:, 0], w[:, 2])
    e = table1.eccentricity_of(A)
    fin = np.isfinite(ref)
    assert np.array_equal(fin, np.isfinite(e)) and not fin[-3]
    assert np.all(np.abs(e[fin] - ref[fin]) <= 1e-12 * ref[fin])
    assert np.all(e[3 * CLOSED_FORM_MIN:4 * CLOSED_FORM_MIN] == 1.0) and e[-4] == 0.0
    assert e[-2] == ref[-2] and e[-1] == ref[-1]
    # fewer tensors: LAPACK as it is
    assert np.array_equal(table1.eccentricity_of(A[:10]), ref[:10])


def test_inertia_tensors_of_many_match_the_batched_product():
    from crossval.studies.table1.sampling import CLOSED_FORM_MIN

    for d in (table1.FourPendulums(PAPER), table1.FourSliders(PAPER.R)):
        q = d.sample(np.random.default_rng(6), CLOSED_FORM_MIN)
        many = table1.inertia_tensors(d, q, 0.3)
        few = np.concatenate([table1.inertia_tensors(d, c, 0.3) for c in np.array_split(q, 4)])
        assert np.array_equal(many, many.transpose(0, 2, 1))
        assert np.max(np.abs(many - few)) < 1e-15 * np.max(np.abs(few))
