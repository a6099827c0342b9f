"""Table 1's fast paths, each against the method it replaces.

* the support-function range read off the symmetry directions (designs with
  ``support_extremes_at_symmetry``) against the Nelder-Mead search it replaces: a minimum no
  higher and a maximum no lower, up to rounding;
* the batched and cached evaluations (generic rest configurations, the steering family's axes,
  row norms and horizontal bases, the partial argsort, the point sums, the Levenberg-Marquardt
  and SLSQP caches) against the one-by-one computation: the same numbers, bit for bit;
* ``crossval table`` parses without importing the other commands' modules.
"""

from __future__ import annotations

import importlib
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import least_squares

from crossval.foundations.params import PAPER, PROTOTYPE
from crossval.studies import table1
from crossval.studies.table1 import designs as dz
from crossval.studies.table1 import sampling

# the package exports functions of these modules' names: the modules themselves
optimise = importlib.import_module("crossval.studies.table1.optimise")
directionality = importlib.import_module("crossval.studies.table1.directionality")

DESIGNS = [*((name, PAPER) for name in table1.DESIGNS), ("four_pendulums", PROTOTYPE)]


def _design(name, params, symmetric=True):
    d = table1.make_designs(params)[name]
    d.support_extremes_at_symmetry = symmetric  # the instance's own switch: False = Nelder-Mead
    return d


# -- support-function range: symmetry directions vs Nelder-Mead -----------------------------------
@pytest.mark.parametrize("name, params", DESIGNS, ids=[f"{n}-{p.name}" for n, p in DESIGNS])
def test_symmetric_support_range_is_the_nelder_mead_range_or_better(name, params):
    fast = optimise.support_range(_design(name, params), np.random.default_rng(7))
    slow = optimise.support_range(_design(name, params, symmetric=False),
                                  np.random.default_rng(7))
    ulp = 4 * np.finfo(float).eps
    assert fast["min"] <= slow["min"] + ulp and fast["max"] >= slow["max"] - ulp
    assert abs(fast["min"] - slow["min"]) <= 1e-12 and abs(fast["max"] - slow["max"]) <= 1e-12
    # each extreme is attained at its direction, a unit test direction: exactly the batch's
    # value there, and the one direction's own evaluation to rounding (a BLAS kernel may round
    # d . u_i of one row and of a 400-row batch differently)
    design = _design(name, params)
    cand = dz._test_orientations(np.random.default_rng(7), 400)
    h = design.support(cand)
    for key in ("min", "max"):
        d = np.array(fast[key + "_direction"])
        at = np.flatnonzero(np.all(cand == d, axis=1))
        assert at.size
        assert float(h[at[0]]) / design.R == fast[key]
        assert abs(float(design.support(d)[0]) / design.R - fast[key]) <= ulp


def test_symmetric_support_range_draws_as_the_search_does():
    """The fast path takes the same draws from the generator (later numbers unchanged)."""
    rngs = [np.random.default_rng(3), np.random.default_rng(3)]
    optimise.support_range(_design("four_sliders", PAPER), rngs[0])
    optimise.support_range(_design("four_sliders", PAPER, symmetric=False), rngs[1])
    assert rngs[0].uniform() == rngs[1].uniform()


def test_symmetric_support_range_closed_forms():
    """The extremes the designs' comments derive (R = 1): sliders sqrt(2/3)/4 at u_i x u_j,
    1/(2 sqrt 3) at u_i + u_j; cable 1/3 at -u_i, 1 at u_i; four pendulums r_p sqrt(8/9) 3/4 at
    +-u_i, r_p sqrt(2/3) at u_i + u_j."""
    U = dz._U
    edges = [U[i] + U[j] for i in range(4) for j in range(i + 1, 4)]
    edges = dz._unit(np.array(edges + [-e for e in edges]))
    faces = [np.cross(U[i], U[j]) for i in range(4) for j in range(i + 1, 4)]
    faces = dz._unit(np.array(faces + [-f for f in faces]))
    axes = np.concatenate([U, -U])

    def on(d, family):
        return np.min(np.linalg.norm(family - np.array(d), axis=1)) <= 1e-12

    expect = {  # name -> (min, directions of the min, max, directions of the max)
        "four_sliders": (math.sqrt(2 / 3) / 4, faces, 1 / (2 * math.sqrt(3)), edges),
        "cable_mass": (1 / 3, -U, 1.0, U),
        "four_pendulums": (0.75 * PAPER.r_p * math.sqrt(8 / 9), axes, PAPER.r_p * math.sqrt(2 / 3),
                           edges)}
    for name, (lo, lo_dirs, hi, hi_dirs) in expect.items():
        r = optimise.support_range(_design(name, PAPER), np.random.default_rng(1))
        assert abs(r["min"] - lo) <= 1e-15 and abs(r["max"] - hi) <= 1e-15, name
        assert on(r["min_direction"], lo_dirs) and on(r["max_direction"], hi_dirs), name


def test_four_pendulums_support_is_accurate_at_its_minimum_directions():
    """At d = ±u_i (the minimum) c_i = ±1 up to an ulp, where sqrt(1 - c_i^2) would turn that ulp
    into 3e-9 of h: each direction alone, and perturbed by 1e-9 rad, has h within rounding of
    the closed form 3 r_p sqrt(8/9)/4 (and of its first-order change: h moves by r_p/4 |delta|
    at the kink, so 1e-9 rad adds at most 2.1e-10)."""
    design = _design("four_pendulums", PAPER)
    lo = 0.75 * PAPER.r_p * math.sqrt(8 / 9)
    for d in np.concatenate([dz._U, -dz._U]):
        assert abs(float(design.support(d)[0]) - lo) <= 4 * np.finfo(float).eps
        e = np.cross(d, [0.0, 0.0, 1.0] if abs(d[2]) < 0.9 else [1.0, 0.0, 0.0])
        tilted = d + 1e-9 * e / np.linalg.norm(e)
        assert 0.0 <= float(design.support(tilted)[0]) - lo <= 0.25 * PAPER.r_p * 1.01e-9


# -- batched and cached evaluations: the same numbers ---------------------------------------------
def _generic_rest_one_by_one(design, rng, n_generic):
    """The loop :func:`directionality._generic_rest` replaced (one sample at a time)."""
    q = design.sample(rng, n_generic)
    c = design.com(q)
    Gs, kinds = [], []
    for qi, ci in zip(q, c):
        n = np.linalg.norm(ci)
        if n < 1e-9 * design.R:
            continue
        w1, w2 = dz._horizontal_basis(ci / n)
        Gs.append(np.stack([w1, w2]) @ design.jacobian(qi))
        kinds.append(design.rate_kinds(qi))
    Gs = np.array(Gs)
    reach = directionality._planar_reaches(Gs, kinds) / design.R
    sigma = np.linalg.svd(Gs, compute_uv=False)[:, -1] / design.R
    return {"generic_rest_fraction_full_rank": int(np.sum(reach > directionality.REACH_TOL))
            / len(Gs), "generic_rest_min_sigma": float(sigma.min()),
            "generic_rest_samples": len(Gs)}


@pytest.mark.parametrize("name, params", DESIGNS, ids=[f"{n}-{p.name}" for n, p in DESIGNS])
def test_batched_generic_rest_equals_one_by_one(name, params):
    design = _design(name, params)
    for seed in range(3):
        assert directionality._generic_rest(design, np.random.default_rng(seed), 500) == \
            _generic_rest_one_by_one(design, np.random.default_rng(seed), 500)


def test_row_norms_and_horizontal_bases_equal_one_by_one():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5000, 3)) * rng.uniform(1e-3, 10, (5000, 1))
    x[:10, 1:] = 0.0  # along e_x: the other helper vector
    assert np.array_equal(dz._row_norms(x), [np.linalg.norm(r) for r in x])
    v = x / dz._row_norms(x)[:, None]
    assert np.array_equal(dz._horizontal_bases(v), [np.stack(dz._horizontal_basis(r)) for r in v])


def test_stack3_equals_np_stack():
    rng = np.random.default_rng(1)
    for shape in [(4,), (1, 4), (300, 4)]:
        a, b = rng.normal(size=shape), rng.normal(size=shape)
        assert np.array_equal(dz._stack3(a, b, 0.5), np.stack([a, b, np.full(shape, 0.5)], -1))
        assert dz._stack3(a, b, 0.5).flags.c_contiguous


def test_steering_family_lines_equal_one_by_one():
    design = table1.SinglePendulum(PAPER.R)
    for v in (np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0])):
        family = design.steer_family(v)
        assert directionality._family_lines(design, family, v) == \
            [directionality._rest_analysis(design, q, v)["line"] for q in family]
    # not of rank 1 everywhere: None (the caller then goes one by one)
    v = dz._unit(np.array([1.0, 0.5, -0.3]))[0]
    assert directionality._family_lines(design, design.steer_family(v), v) is None


def test_argsort_head_equals_argsort():
    rng = np.random.default_rng(2)
    for t in range(300):
        x = rng.normal(size=int(rng.integers(1, 3000)))
        if t % 3 == 0:
            x = np.round(x, 1)  # ties
        if t % 7 == 0:
            x[:] = 1.0
        k = int(rng.integers(0, 6))
        for y in (x, -x):
            assert np.array_equal(optimise._argsort_head(y, k), np.argsort(y)[:k])


def test_point_sums_give_the_inertia_tensors():
    design = table1.FourPendulums(PROTOTYPE)
    for n in (10, 3000):  # both branches of the sums
        q = design.sample(np.random.default_rng(n), n)
        for static in (0.0, PROTOTYPE.I_s):
            assert np.array_equal(sampling.inertia_from_sums(sampling.point_sums(design, q), static),
                                  sampling.inertia_tensors(design, q, static))


def test_last_call_cache_leaves_levenberg_marquardt_unchanged():
    design = table1.FourSliders(PAPER.R)
    ratio2 = optimise._ratio2(design, 0.0)
    calls = []

    def counted(x):
        calls.append(1)
        return ratio2.deviator(x)

    cached = optimise._LastCall(counted)
    for x0 in design.sample(np.random.default_rng(4), 3):
        x0 = design.to_free(x0)
        kw = {"method": "lm", "xtol": 1e-15, "ftol": 1e-15, "gtol": 1e-15, "max_nfev": 400}
        plain = least_squares(lambda x: ratio2.deviator(x)[0], x0,
                              jac=lambda x: ratio2.deviator(x)[1], **kw)
        n0 = len(calls)
        fast = least_squares(lambda x: cached(x)[0], x0, jac=lambda x: cached(x)[1], **kw)
        assert np.array_equal(plain.x, fast.x) and plain.nfev == fast.nfev
        assert len(calls) - n0 < fast.nfev + fast.njev  # the Jacobian came from the cache


def test_radial_extent_with_cached_evaluations_equals_uncached(monkeypatch):
    design = table1.FourPendulums(PAPER)
    d = dz._U[0] + dz._U[1]
    fast = optimise.radial_extent(design, d, np.random.default_rng(5), n_starts=3)
    monkeypatch.setattr(optimise, "_LastCall", lambda fn: fn)  # every evaluation made
    assert optimise.radial_extent(design, d, np.random.default_rng(5), n_starts=3) == fast


# -- the command line -----------------------------------------------------------------------------
def test_table_parses_without_the_other_commands_modules():
    code = ("import sys\nfrom crossval import cli\n"
            "cli.build_parser().parse_args(['table', '--json'])\n"
            "heavy = [m for m in ('crossval.oracle', 'crossval.lagrangian', "
            "'crossval.studies.sweep') if m in sys.modules]\n"
            "print(heavy)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stderr


def test_lazy_commands_fill_their_parsers():
    """Every command registered before its module is imported gets its module's arguments (and
    the help it was registered with is the one its add_cli gives: else RuntimeError)."""
    from crossval import cli

    parser = cli.build_parser()
    assert parser.parse_args(["table", "--seed", "3"]).seed == 3
    assert parser.parse_args(["oracle", "export", "somewhere"]).directory == "somewhere"
    assert parser.parse_args(["check", "--matrices", "m.json"]).matrices == "m.json"
    assert parser.parse_args(["sweep", "-n", "2"]).n == 2
