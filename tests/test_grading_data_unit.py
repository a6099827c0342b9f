"""The oracle's published configurations as built (crossval/grading/reference.py), the texts of
dM's index orders (crossval/grading/diagnose_derivatives.py) and the small helpers of the
hypothesis search (crossval/grading/diagnose_search.py), against the values the documentation
states and hand computations.

``reference.CONFIGURATIONS`` is built once, on import; the tests here build the set again with
``reference._configurations()`` so that what is checked is the builder itself, and then require
the module's set to be that build.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from crossval.foundations.params import PAPER, PROTOTYPE
from crossval.foundations.sampling import random_configurations
from crossval.foundations.scenarios import PAPER_POSE, SCENARIOS
from crossval.grading import diagnose_derivatives as dd
from crossval.grading import diagnose_search as ds
from crossval.grading import reference as ref

#: The rest pose (phi, theta, psi, x, y, a1..a4) = (0, pi/2, 0, ...), as the docstring states.
REST = [0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
#: The paper's free-response velocity: psi_d = -2 pi, x_d = 2 pi.
FREE_QD = [0.0, 0.0, -2 * math.pi, 2 * math.pi, 0.0, 0.0, 0.0, 0.0, 0.0]
#: The generic orientation (phi, theta, psi, x, y) of the two symmetric pendulum sets.
GENERIC = [0.3, 1.1, -0.7, 0.5, -0.2]
#: The published named set: (name, q, note). A submitted matrices file is computed at these q,
#: and the export writes each note, so a changed value or note changes the published data.
NAMED = [
    ("paper_pose", REST, "rest pose PAPER_POSE, paper free-response velocity"),
    ("paper_pose_at_rest", REST, "rest pose PAPER_POSE at rest (bias = gravity)"),
    ("pendulums_zero", GENERIC + [0.0] * 4, "all a_i = 0 (tetrahedrally symmetric)"),
    ("pendulums_equal", GENERIC + [2 * math.pi / 3] * 4,
     "all a_i = 2 pi / 3 (tetrahedrally symmetric)"),
    ("near_singular_low", [0.4, 0.05, -1.2, 0.1, 0.2, 0.5, -0.3, 1.0, 2.0],
     "theta = 0.05, near gimbal lock"),
    ("near_singular_high", [-0.8, math.pi - 0.05, 2.1, -0.3, 0.4, -1.5, 0.7, 0.2, -2.4],
     "theta = pi - 0.05, near gimbal lock"),
]


def test_the_built_configurations_are_the_published_set():
    built = ref._configurations()
    assert len(built) == 18
    assert [c.name for c in built[:6]] == [n for n, _, _ in NAMED]
    for c, (name, q, note) in zip(built, NAMED):
        np.testing.assert_allclose(c.q, q, rtol=0, atol=1e-15, err_msg=name)
        assert c.q.shape == (9,) and c.qd.shape == (9,), name
        assert c.note == note
    np.testing.assert_allclose(built[0].qd, FREE_QD, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(built[1].qd, np.zeros(9))
    rng = np.random.default_rng(20162)  # the named ones' velocities, in the order listed
    for c in built[2:6]:
        np.testing.assert_array_equal(c.qd, rng.normal(size=9), err_msg=c.name)
    for k, (c, (q, qd)) in enumerate(zip(built[6:], random_configurations(12, 20161))):
        assert c.name == f"random_{k:02d}"
        np.testing.assert_array_equal(c.q, q)
        np.testing.assert_array_equal(c.qd, qd)
        assert c.note == f"crossval.foundations.sampling.random_configurations(12, 20161)[{k}]"


def test_the_built_arrays_are_read_only_copies():
    """Every q and qd is read-only, and making them so leaves the module constants they were
    copied from (PAPER_POSE, the paper_free scenario's qd0) as they were."""
    pose_writeable = PAPER_POSE.flags.writeable
    qd0 = SCENARIOS["paper_free"].qd0
    qd0_writeable = qd0.flags.writeable
    built = ref._configurations()
    for c in built:
        assert not c.q.flags.writeable and not c.qd.flags.writeable, c.name
    assert PAPER_POSE.flags.writeable == pose_writeable
    assert qd0.flags.writeable == qd0_writeable
    for c in built[:2]:
        assert not np.shares_memory(c.q, PAPER_POSE) and not np.shares_memory(c.qd, qd0)
    assert not np.shares_memory(built[0].q, built[1].q)


def test_the_module_set_is_the_built_one():
    for a, b in zip(ref.CONFIGURATIONS, ref._configurations(), strict=True):
        assert a.name == b.name and a.note == b.note
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.qd, b.qd)


# -- dM's index orders ------------------------------------------------------------------------------
def _dM(seed=3):
    """A dM with dM[k, j, l] = dM[j, k, l] (M symmetric) and no other symmetry."""
    A = np.random.default_rng(seed).normal(size=(9, 9, 9))
    return A + A.transpose(1, 0, 2)


@pytest.mark.parametrize("planted, at, where", [
    (lambda A: np.einsum("kjl->lkj", A), "[l, k, j]", "first"),
    (lambda A: np.einsum("kjl->klj", A), "[k, l, j]", "in the middle"),
], ids=["first", "middle"])
def test_an_index_order_is_named_by_where_it_holds_each_entry(planted, at, where):
    """The array holding d M_kj / d q_l at [l, k, j] (or [k, l, j]) is named so, and the text
    says what to return instead."""
    refs = [_dM(s) for s in (3, 4)]
    values = [planted(A) for A in refs]
    diag = dd.diagnose_mass_derivative(values, refs, 1.0, bound=1e-10)
    found = diag.diagnoses
    assert str(diag) == found[0]["text"] and diag.error_structure is None
    assert len(found) == 1 and found[0]["name"] == "transposed"
    assert found[0]["text"] == (
        f"transposed: dM's indices in another order: it holds d M_kj / d q_l at {at} (the "
        f"differentiated coordinate {where}); return dM[k, j, l] = d M_kj / d q_l (the "
        "differentiated coordinate last)")
    assert found[0]["residual"] == 0.0


# -- helpers of the search ----------------------------------------------------------------------
def test_ref_index_is_the_flattened_entry():
    """Entry (k, l) of a 9 x 9 M flattened row by row is at 9 k + l; a vector's k at k."""
    M = np.arange(81).reshape(9, 9)
    for k, m in ((2, 7), (8, 0), (0, 5)):
        assert ds._ref_index("mass_matrix", k, m) == M[k, m] == 9 * k + m
        assert ds._ref_index("gravity", k) == k
        assert ds._ref_index("bias", k, m) == k


@pytest.mark.parametrize("factor", [0.0, -1.0, 2.5])
def test_gravity_variant_params_scales_g_only(factor):
    p = ds.gravity_variant_params(PAPER, factor)
    assert p.g == factor * 9.81 == factor * PAPER.g
    assert PAPER.g == 9.81  # the original is left alone
    for f in ("R", "M", "m", "r_p", "r_m", "bob_inertia", "I_s"):
        assert getattr(p, f) == getattr(PAPER, f), f


def _sym3(seed=5):
    """A dM symmetric under every order of its indices (every transpose is itself)."""
    A = np.random.default_rng(seed).integers(-8, 9, size=(9, 9, 9)).astype(float)
    return sum(A.transpose(p) for p in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1),
                                        (2, 1, 0)))


def test_an_index_order_is_named_only_within_the_bound_and_far_closer_than_the_reference():
    """A submission 1.5 x the [l, k, j] order of dM: residual 0.5 exactly (scaling by powers
    of two is exact). Named when 0.5 <= bound and 0.5 < 1e-2 err_ref, and only then."""
    refs = [_dM(s) for s in (3, 4)]
    values = [1.5 * np.einsum("kjl->lkj", A) for A in refs]

    def named(bound, err_ref):
        d = dd.diagnose_mass_derivative(values, refs, err_ref, bound=bound)
        return [(x["name"], x["axes"], x["residual"]) for x in d.diagnoses]

    assert named(0.5, 100.0) == [("transposed", [2, 0, 1], 0.5)]  # at the bound: named
    assert named(1.0, 100.0) == [("transposed", [2, 0, 1], 0.5)]
    assert named(0.4999, 100.0) == []  # outside the bound
    assert named(1.0, 50.0) == []  # 0.5 is not below 1e-2 * 50 = 0.5
    assert named(1.0, 1.0) == []  # within the bound but not 100 x closer than the reference
    none = dd.diagnose_mass_derivative(values, refs, 1.0, bound=1.0)
    assert str(none) == "no recognised pattern"
    assert none.diagnoses == [] and none.error_structure is None


def test_both_index_orders_are_named_when_the_array_cannot_tell_them_apart():
    refs = [_sym3()]
    d = dd.diagnose_mass_derivative([refs[0].copy()], refs, 1.0, bound=1e-12)
    texts = [x["text"] for x in d.diagnoses]
    assert [x["axes"] for x in d.diagnoses] == [[2, 0, 1], [0, 2, 1]]
    assert str(d) == texts[0] + " | " + texts[1]


def test_constraint_column_error_is_the_refit_residual_over_one_plus_the_largest_entry():
    """A = W r with column y moved by delta: refitted on the other columns the row combination
    is W^-1 exactly, so column y's residual is |W^-1 delta| / (1 + max |r|), the worst over
    the configurations; every other column's is zero."""
    rng = np.random.default_rng(6)
    refs = [rng.normal(size=(2, 9)) for _ in range(3)]
    W = np.array([[2.0, 1.0], [-1.0, 3.0]])
    delta = np.array([0.3, -0.2])
    off = [W @ r for r in refs]
    for a in off:
        a[:, 4] += delta
    det, _ = ds.error_structure("constraint", off, refs, 1e-9)
    want = max(np.linalg.norm(np.linalg.solve(W, delta)) / (1.0 + np.abs(r).max())
               for r in refs)
    assert det["column_error"][4] == pytest.approx(want, rel=1e-10)
    assert max(e for i, e in enumerate(det["column_error"]) if i != 4) < 1e-12


def _full_fit_residual(V, R):
    """Per column, the worst over the configurations of |W v - r| / (1 + max |r|), W = R V^T
    (V V^T)^-1 the least-squares row combination over all nine columns (normal equations)."""
    out = np.zeros(9)
    for v, r in zip(V, R):
        W = r @ v.T @ np.linalg.inv(v @ v.T)
        out = np.maximum(out, np.linalg.norm(W @ v - r, axis=0) / (1.0 + np.abs(r).max()))
    return out


def test_constraint_structure_refits_only_when_more_than_one_column_is_off():
    """Column y moved: fitted over all columns the error smears onto the others (second
    largest ~0.016). With the bound between the largest and the second, one column is off and
    the full fit's errors are reported as they are; with it between the second and the third,
    two are off, and leaving y out of the fit shows that y alone is off."""
    rng = np.random.default_rng(6)
    refs = [rng.normal(size=(2, 9)) for _ in range(3)]
    W = np.array([[2.0, 1.0], [-1.0, 3.0]])
    off = [W @ r for r in refs]
    for a in off:
        a[:, 4] += np.array([0.3, -0.2])
    full = _full_fit_residual(off, refs)
    order = np.argsort(full)[::-1]
    assert order[0] == 4 and full[order[1]] > 1.2 * full[order[2]] > 1e-3
    one_off = 0.5 * (full[4] + full[order[1]])
    det, _ = ds.error_structure("constraint", off, refs, one_off)
    assert det["kind"] == "constraint" and det["columns_off"] == [4]
    np.testing.assert_allclose(det["column_error"], full, rtol=1e-9, atol=1e-15)
    two_off = math.sqrt(full[order[1]] * full[order[2]])
    det, s = ds.error_structure("constraint", off, refs, two_off)
    assert det["columns_off"] == [4] and s == "A columns 4 (y) off after the best row combination"
    assert max(e for i, e in enumerate(det["column_error"]) if i != 4) < 1e-12


def test_a_column_zero_in_both_is_never_off():
    """A column that is zero in the submission and the reference has residual exactly 0, which
    is not above a bound of 0."""
    rng = np.random.default_rng(8)
    refs = [rng.normal(size=(2, 9)) for _ in range(2)]
    for r in refs:
        r[:, 6] = 0.0
    det, _ = ds.error_structure("constraint", [r.copy() for r in refs], refs, 0.0)
    assert det["column_error"][6] == 0.0 and 6 not in det["columns_off"]


def _sym9(seed):
    A = np.random.default_rng(seed).normal(size=(9, 9))
    return A + A.T


@pytest.mark.parametrize("n, more", [(8, ""), (9, " ...")])
def test_mass_matrix_structure_lists_eight_entries_then_an_ellipsis(n, more):
    """Entries (0, 0) .. (0, n - 1) (and their mirrors) off by 1 at one configuration (no
    pattern over one): the first eight are listed, and " ..." follows only when there are more
    than eight."""
    refs = [_sym9(1)]
    vals = [refs[0].copy()]
    for j in range(n):
        vals[0][0, j] += 1.0
        if j:
            vals[0][j, 0] += 1.0
    det, s = ds.error_structure("mass_matrix", vals, refs, 1e-10)
    assert det["kind"] == "mass_matrix" and len(det["entries_off"]) == n
    assert s.startswith("M rows/columns ")
    assert s.endswith("off: entries (0,0), (0,1), (0,2), (0,3), (0,4), (0,5), (0,6), (0,7)"
                      + more + ", not a constant factor or offset")


@pytest.mark.parametrize("kind", ["bias", "gravity", "mass_matrix"])
def test_an_entry_equal_in_both_is_not_off_at_a_bound_of_zero(kind):
    """|v - r| = 0 exactly is not above a bound of 0: only the changed entry is off."""
    refs = [_sym9(2) if kind == "mass_matrix" else np.arange(1.0, 10.0)]
    vals = [refs[0].copy()]
    if kind == "mass_matrix":
        vals[0][2, 5] += 0.5
        vals[0][5, 2] += 0.5
    else:
        vals[0][5] += 0.5
    det, _ = ds.error_structure(kind, vals, refs, 0.0)
    assert det["kind"] == kind
    assert det["entries_off"] == ([[2, 5]] if kind == "mass_matrix" else [5])


# -- the derivatives' error structure -----------------------------------------------------------
def _blocks(seed):
    rng = np.random.default_rng(seed)
    return {"dqdd_dq": rng.normal(size=(9, 9)), "dqdd_dqd": rng.normal(size=(9, 9)),
            "dqdd_dtau": rng.normal(size=(9, 4))}


def _copy(b):
    return {k: v.copy() for k, v in b.items()}


def test_derivative_error_structure_names_the_rows_and_columns_over_every_configuration():
    """dqdd/dtau off at (psi, tau2) in one configuration and dqdd/dqd at (a2, phi_d) in one
    and (theta, x_d) in the other: each block's rows and columns over both, nothing else (not
    the torque block's last column, which is not a length: no factor R there; the prototype's
    R is not 1)."""
    assert PROTOTYPE.R != 1.0
    refs = [_blocks(1), _blocks(2)]
    vals = [_copy(r) for r in refs]
    vals[0]["dqdd_dtau"][2, 1] += 1.0
    vals[0]["dqdd_dqd"][6, 0] += 1.0
    vals[1]["dqdd_dqd"][1, 3] += 1.0
    det, s = dd.error_structure(vals, refs, 1e-9, PROTOTYPE)
    assert det == {"dqdd_dqd": {"rows_off": [1, 6], "columns_off": [0, 3]},
                   "dqdd_dtau": {"rows_off": [2], "columns_off": [1]}}
    assert s == "dqdd/dqd rows theta, a2, columns phi_d, x_d; dqdd/dtau rows psi, columns tau2"
    det, s = dd.error_structure(refs, refs, 0.0, PROTOTYPE)  # equal entries are not above a bound of 0
    assert det == {} and s == "no single entry off by more than the bound"


def test_derivative_error_structure_measures_relative_to_the_largest_entry_plus_the_scale():
    """One dqdd/dqd entry off by e: its measure is e / (max |ref| + sqrt(g / R)) (x, y rows
    in radii, their columns times R), off just below that bound and not just above it."""
    refs = [_blocks(3)]
    vals = [_copy(refs[0])]
    vals[0]["dqdd_dqd"][7, 2] += 0.25
    ang = refs[0]["dqdd_dqd"].copy()
    ang[3:5] /= PAPER.R
    ang[:, 3:5] *= PAPER.R
    m = 0.25 / (np.abs(ang).max() + math.sqrt(PAPER.g / PAPER.R))
    assert dd.error_structure(vals, refs, 0.99 * m)[0] == {
        "dqdd_dqd": {"rows_off": [7], "columns_off": [2]}}
    assert dd.error_structure(vals, refs, 1.01 * m)[0] == {}


def test_mass_derivative_error_is_the_relative_frobenius_norm_at_the_largest_difference():
    exact = _dM(7)
    got = exact.copy()
    got[2, 5, 1] += 3.0
    got[5, 2, 1] += 1.0
    e, at = dd.mass_derivative_error(got, exact)
    assert e == pytest.approx(math.sqrt(10.0) / np.linalg.norm(exact), rel=1e-14)
    assert np.linalg.norm(exact) > 10.0 and at == (2, 5, 1)
    bad = exact.copy()
    bad[4, 0, 8] = math.nan
    assert dd.mass_derivative_error(bad, exact) == (math.inf, (4, 0, 8))


def test_short_names_a_hypothesis_by_its_representation_or_its_name():
    assert dd._short(dd._transposed(("dqdd_dq",))) == "transposed"
    assert dd._short(dd._unprojected(PAPER)) == "unprojected"
    rep = next(iter(dd.REPRESENTATIONS))
    assert dd._short(dd._velocity_map(rep, PAPER)) == (
        f"a floating base in {dd.REPRESENTATIONS[rep]}")


def test_prefer_takes_the_fewest_moved_not_the_first_in_order():
    """(0, 1, 3, 4, 2, ...) comes first in tuple order but moves three coordinates; (0, 2, 1,
    ...) moves two."""
    three = (0, 1, 3, 4, 2, 5, 6, 7, 8)
    two = (0, 2, 1, 3, 4, 5, 6, 7, 8)
    assert three < two and ds.prefer([three, two]) == two
    assert ds.prefer([two, three]) == two


# -- the residual a parameter is fitted to ------------------------------------------------------
def _configs(n=3):
    return ref.configurations(quick=True)[:n]


def test_residual_of_a_vector_is_the_difference_over_one_plus_the_largest_submitted_entry():
    """G is linear in g: the residual at g = x of submitted vectors v is (v - (x / g) G) / (1 +
    max |v|), configuration after configuration."""
    from crossval import lagrangian as L

    cs = _configs()
    vals = [1.5 * L.gravity(c.q) + 0.25 for c in cs]
    res = ds._residual_fn("gravity", vals, cs, PAPER, "g")
    for x in (PAPER.g, 3.0):
        want = np.concatenate([(v - x / PAPER.g * L.gravity(c.q)) / (1 + np.abs(v).max())
                               for v, c in zip(vals, cs)])
        np.testing.assert_allclose(res([x]), want, rtol=1e-12, atol=1e-14)


def test_residual_of_the_energy_is_relative_and_free_of_a_constant():
    """An energy is defined up to a constant: the residual is d - median(d), d = (E_sub -
    E_ref) / (1 + |E_sub|)."""
    from crossval import lagrangian as L

    cs = _configs()
    vals = [2.0 * L.energy(c.q, c.qd) + 7.0 for c in cs]
    d = np.array([(v - L.energy(c.q, c.qd)) / (1 + abs(v)) for v, c in zip(vals, cs)])
    got = ds._residual_fn("energy", vals, cs, PAPER, "g")([PAPER.g])
    np.testing.assert_allclose(got, d - np.median(d), rtol=1e-12, atol=1e-14)
    assert abs(np.median(d)) > 0.1


def test_residual_of_the_constraint_compares_row_spaces():
    """Rows are compared after normalising each A by its (x, y) block: W A (any W, det 0.5
    or 7) has zero residual against A, another R a non-zero one; a submitted A whose (x, y)
    block is singular is compared as it is."""
    from crossval import lagrangian as L

    cs = _configs()
    for W in (np.array([[0.5, 0.0], [0.0, 1.0]]), np.array([[2.0, 1.0], [-1.0, 3.0]])):
        vals = [W @ L.constraint_matrix(c.q) for c in cs]
        res = ds._residual_fn("constraint", vals, cs, PAPER, "R")
        assert np.abs(res([PAPER.R])).max() < 1e-14
        other = ds.with_field(PAPER, "R", 1.3)
        want = np.concatenate([
            (np.linalg.solve(v[:, 3:5], v) - L.constraint_matrix(c.q, other))
            / (1 + np.abs(v).max()) for v, c in zip(vals, cs)])
        np.testing.assert_allclose(res([1.3]), want.ravel(), rtol=1e-12, atol=1e-14)
    flat = [L.constraint_matrix(c.q) for c in cs]
    for v in flat:
        v[:, 3:5] = 0.0
    res = ds._residual_fn("constraint", flat, cs, PAPER, "R")
    want = np.concatenate([((v - L.constraint_matrix(c.q)) / (1 + np.abs(v).max())).ravel()
                           for v, c in zip(flat, cs)])
    np.testing.assert_allclose(res([PAPER.R]), want, rtol=1e-12, atol=1e-14)


def test_fit_parameter_recovers_the_radius_from_a_row_combined_constraint():
    from crossval import lagrangian as L

    cs = _configs()
    true = ds.with_field(PAPER, "R", 1.3)
    W = np.array([[2.0, 1.0], [-1.0, 3.0]])
    vals = [W @ L.constraint_matrix(c.q, true) for c in cs]
    assert ds.fit_parameter("constraint", vals, cs, PAPER, "R") == pytest.approx(1.3, rel=1e-9)


# -- fitting one parameter ------------------------------------------------------------------------
def _gravity_values(g):
    from crossval import lagrangian as L

    p = ds.with_field(PAPER, "g", g)
    return [L.gravity(c.q, p) for c in _configs()]


@pytest.mark.parametrize("factor", [0.7, -1.0])
def test_fit_parameter_starts_least_squares_from_the_gauss_newton_step(monkeypatch, factor):
    """G is linear in g, so one Gauss-Newton step from the reference's g lands on the planted
    g (0.7 g; -g, gravity reversed: g alone is not bounded below by 0); least_squares starts
    there."""
    import scipy.optimize

    starts = []
    real = scipy.optimize.least_squares

    def spy(fun, x0, **kw):
        starts.append(float(x0[0]))
        return real(fun, x0, **kw)

    monkeypatch.setattr(scipy.optimize, "least_squares", spy)
    g = factor * PAPER.g
    got = ds.fit_parameter("gravity", _gravity_values(g), _configs(), PAPER, "g")
    assert starts == [pytest.approx(g, rel=1e-9)]
    assert got == pytest.approx(g, rel=1e-12)


def test_fit_parameter_fits_reversed_gravity_and_keeps_other_fields_positive():
    """g alone may come out negative (gravity reversed); every other field is bounded below
    by 0, and a best value below 0 (the mass planted at -0.2 m) gives the bound, not None."""
    cs = _configs()
    got = ds.fit_parameter("gravity", _gravity_values(-PAPER.g), cs, PAPER, "g")
    assert got == pytest.approx(-PAPER.g, rel=1e-12)
    f = ds.reference_fn("mass_matrix", ds.with_field(PAPER, "m", -0.2 * PAPER.m))
    vals = [f(np.array(c.q), None) for c in cs]
    m = ds.fit_parameter("mass_matrix", vals, cs, PAPER, "m")
    assert m is not None and 0.0 <= m < 1e-6 * PAPER.m


# -- the ratio or difference of paired samples --------------------------------------------------
def test_ratio_pattern_offset_is_constant_to_1e_10_of_one_plus_the_largest_reference():
    """Offsets spread by 2.5e-10 around references of size 1: above 1e-10 (1 + 1) = 2e-10, not
    constant; spread by 1e-9 around references of size 1000: below 1e-10 (1 + 1000), constant."""
    r = np.array([1.0, -0.5])
    assert ds._ratio_pattern(r + np.array([0.25, 0.25 + 2.5e-10]), r) == ""
    big = np.array([1000.0, -400.0])
    assert ds._ratio_pattern(big + np.array([0.5, 0.5 + 1e-9]), big).startswith(
        "constant offset 0.5")


def test_ratio_pattern_treats_references_below_1e_9_of_the_scale_as_zero():
    """References [1000, 1e-8]: 1e-8 is below 1e-9 (1 + 1000) ~ 1e-6, so it counts as zero,
    and a value of 0 there keeps the factor 2 of the other sample."""
    assert ds._ratio_pattern([2000.0, 0.0], [1000.0, 1e-8]) == "constant factor 2"


def test_ratio_pattern_bounds_of_the_factor():
    """A value of 1e-8 where the reference is 0 still counts as zero next to references of
    1000 (below 1e-9 (1 + 1000)); a ratio spread of 1e-7 about 1000 is constant (below 1e-8 x
    1000); one of 1.5e-8 about 1 is not (above 1e-8 x max(1, 1))."""
    assert ds._ratio_pattern([2000.0, 1e-8], [1000.0, 0.0]) == "constant factor 2"
    r = np.array([1000.0, 250.0])
    assert ds._ratio_pattern(1000.0 * r * np.array([1.0, 1.0 + 1e-10]), r).startswith(
        "constant factor 1000")
    r = np.array([1.0, 2.0])
    assert ds._ratio_pattern(r * np.array([1.0, 1.0 + 1.5e-8]), r) == ""


# -- the order of the permutation search -------------------------------------------------------
def _gravity_dependency():
    """G_phi = G_x = G_y = 0; G_theta and G_psi depend on theta, psi and every pendulum; G_ai
    on theta, psi and a_i only (the bob's height)."""
    D = np.zeros((9, 9), dtype=bool)
    for e in (1, 2):
        D[e, [1, 2, 5, 6, 7, 8]] = True
    for i in range(5, 9):
        D[i, [1, 2, i]] = True
    return D


def test_gravity_dependency_is_the_documented_one():
    np.testing.assert_array_equal(ds.dependency.__wrapped__("gravity", PAPER),
                                  _gravity_dependency())


def test_gravity_search_order_by_hand():
    """Greedy on (entries made checkable, entries depending on it, -index): phi, x and y make
    their zero entry checkable at once (ties by index); then theta and psi, on which six
    entries depend (theta first by index) though neither makes an entry checkable yet; then
    each pendulum, whose G_ai is checkable once theta and psi are placed."""
    assert ds._search_order("gravity", _gravity_dependency()) == [0, 3, 4, 1, 2, 5, 6, 7, 8]


# -- naming a permutation ----------------------------------------------------------------------
def test_a_swap_of_the_first_two_pendulums_is_named_pendulums_permuted():
    name, text = ds.classify_permutation((0, 1, 2, 3, 4, 6, 5, 7, 8))
    assert name == "pendulums_permuted"
    assert text == "pendulums in the order a2, a1, a3, a4 (submission slot a1..a4 holds these)"


def test_translation_first_names_the_urdf_whose_joint_order_it_is():
    """The text says the translation-first order is the joint order of
    four_pendulum_sphere_paper_coords.urdf for Drake and PyBullet: that file's joints, in order,
    are x, y, phi, theta, psi, then the four pendulums."""
    import re
    from pathlib import Path

    _, text = ds.classify_permutation(ds.TRANSLATION_FIRST)
    assert text.endswith("(translation first, floating-base style; also Drake's and "
                         "PyBullet's joint order for four_pendulum_sphere_paper_coords.urdf)")
    urdf = Path(__file__).resolve().parents[1] / "models" / "urdf" / (
        "four_pendulum_sphere_paper_coords.urdf")
    joints = re.findall(r'<joint name="([^"]+)" type="(?:prismatic|revolute)"', urdf.read_text())
    assert joints == ["root_x", "root_y", "root_phi", "root_theta", "root_psi", "pendulum_1",
                      "pendulum_2", "pendulum_3", "pendulum_4"]
    assert [ref.COORDINATES[j] for j in ds.TRANSLATION_FIRST] == [
        j.split("_", 1)[1] if j.startswith("root") else "a" + j[-1] for j in joints]


# -- another Euler sequence ----------------------------------------------------------------------
def test_euler_map_of_integer_angles_is_the_float_conversion():
    from crossval.foundations.conventions import euler_to_zxz

    f, _ = ds.euler_map("zyx")
    got = f([1, 2, -1, 3, 0, 1, 0, 0, 2])
    np.testing.assert_allclose(got[:3], euler_to_zxz("zyx", 1.0, 2.0, -1.0), rtol=0,
                               atol=1e-15)
    np.testing.assert_array_equal(got[3:], [3, 0, 1, 0, 0, 2])


def _potential(q, params):
    from crossval import lagrangian as L

    return L.energy(q, np.zeros(9), params)


def test_euler_map_values_are_the_reference_in_the_other_angles():
    """For a model reading q[:3] as z-y-x angles (the prototype robot, whose parameters are
    not the paper's): G_sub is the gradient of the potential V(f(q)) and M_sub q_d . q_d / 2
    the kinetic energy T(f(q), J qd), both by central differences; the bias is
    V_sub + G_sub with V_sub the Coriolis vector of M_sub (reference.numeric_coriolis)."""
    from crossval.foundations.params import PROTOTYPE

    P = PROTOTYPE
    q = np.array([0.4, 0.3, -0.5, 0.02, -0.01, 0.6, -0.2, 1.1, 2.0])
    qd = np.array([0.3, -0.4, 0.5, 0.02, 0.01, 1.0, -0.5, 0.2, 0.7])
    fmap, _ = ds.euler_map("zyx")
    G = ds.euler_map_values("gravity", "zyx", P)(q, None)
    h = 1e-6
    fd = np.array([(_potential(fmap(q + h * e), P) - _potential(fmap(q - h * e), P)) / (2 * h)
                   for e in np.eye(9)])
    np.testing.assert_allclose(G, fd, rtol=0, atol=1e-7 * (1 + np.abs(fd).max()))
    Msub = ds.euler_map_values("mass_matrix", "zyx", P)
    V = ref.numeric_coriolis(lambda x: Msub(x, None), q, qd)
    bias = ds.euler_map_values("bias", "zyx", P)(q, qd)
    np.testing.assert_allclose(bias, V + G, rtol=0, atol=1e-6 * (1 + np.abs(V + G).max()))


# -- a time shift ----------------------------------------------------------------------------------
def test_fit_time_shift_recovers_an_advance():
    """A submission ahead of the reference (Q(t) = Qref(t - 0.0342)): the fit is negative."""
    t = np.arange(0, 2.0, 0.01)
    Qref = np.column_stack([np.sin(1.3 * t + k) for k in range(9)])
    Q = np.column_stack([np.sin(1.3 * (t - 0.0342) + k) for k in range(9)])
    got = ds.fit_time_shift(t, Q, Qref, lambda a, b: float(np.abs(a - b).max()))
    assert got is not None and got[0] == pytest.approx(-0.0342, abs=1e-6) and got[1] < 1e-5


def test_fit_time_shift_on_short_grids():
    """Eight samples are enough (m = 2 whole samples searched); on 24 samples the search
    reaches n // 4 = 6 whole samples, so a delay of 5.3 samples is found."""
    def err(a, b):
        return float(np.abs(a - b).max())

    for n, delay in ((8, 0.012), (24, 0.053)):
        t = np.arange(n) * 0.01
        Qref = np.column_stack([np.sin(1.3 * t + k) for k in range(9)])
        Q = np.column_stack([np.sin(1.3 * (t + delay) + k) for k in range(9)])
        got = ds.fit_time_shift(t, Q, Qref, err)
        assert got is not None and got[0] == pytest.approx(delay, abs=1e-6), n


def test_fit_time_shift_scores_only_the_samples_inside_the_span():
    """error_fn sees the samples whose shifted time lies in [t_0, t_end]: delayed by 0.0237 s
    on 200 samples at 0.01 s, t <= 1.99 - 0.0237 (197 samples); advanced by 0.0342 s, t >=
    0.0342 (196 samples)."""
    t = np.arange(200) * 0.01
    Qref = np.column_stack([np.sin(1.3 * t + k) for k in range(9)])
    for delay, count in ((0.0237, 197), (-0.0342, 196)):
        Q = np.column_stack([np.sin(1.3 * (t + delay) + k) for k in range(9)])
        got = ds.fit_time_shift(t, Q, Qref, lambda a, b: len(a))
        assert got[0] == pytest.approx(delay, abs=1e-6) and got[1] == count


def test_fit_time_shift_unwraps_angles_only():
    """x rolls 4 R per sample (far more than pi): it is not an angle and is neither unwrapped
    nor wrapped; the delay is found and the shifted reference matches."""
    t = np.arange(200) * 0.01
    delay = 0.0237

    def states(s):
        Q = np.column_stack([np.sin(1.3 * s + k) for k in range(9)])
        Q[:, 3] = 400.0 * s
        return Q

    got = ds.fit_time_shift(t, states(t + delay), states(t),
                            lambda a, b: float(np.abs(a - b).max()))
    assert got[0] == pytest.approx(delay, abs=1e-6) and got[1] < 1e-4


# -- the reference in other coordinates --------------------------------------------------------
def test_reference_fn_passes_the_variant_on():
    from crossval import lagrangian as L

    c = ref.CONFIGURATIONS[8]
    q, qd = np.array(c.q), np.array(c.qd)
    for kind, want in (("mass_matrix", L.mass_matrix(q, PAPER, "paper_literal")),
                       ("bias", L.coriolis(q, qd, PAPER, "paper_literal") + L.gravity(q)),
                       ("energy", L.energy(q, qd, PAPER, "paper_literal"))):
        got = ds.reference_fn(kind, PAPER, "paper_literal")(q, qd)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13, err_msg=kind)
        assert np.abs(np.asarray(got) - np.asarray(ds.reference_fn(kind)(q, qd))).max() > 1e-6


def test_linear_map_gravity_is_the_gradient_of_the_potential():
    """q_paper = T q_sub (x and y exchanged, psi's sign flipped), the prototype robot: G_sub is
    the gradient of V(T q) by central differences."""
    from crossval.foundations.params import PROTOTYPE

    signs = np.ones(9)
    signs[2] = -1.0
    T = ds.signed_permutation(ds.XY_SWAP, signs)
    q = np.array([0.4, 1.1, -0.5, 0.02, -0.01, 0.6, -0.2, 1.1, 2.0])
    G = ds.linear_map_values("gravity", T, PROTOTYPE)(q, None)
    h = 1e-6
    fd = np.array([(_potential(T @ (q + h * e), PROTOTYPE) - _potential(T @ (q - h * e),
                                                                        PROTOTYPE)) / (2 * h)
                   for e in np.eye(9)])
    np.testing.assert_allclose(G, fd, rtol=0, atol=1e-7 * (1 + np.abs(fd).max()))


# -- output-only orders ---------------------------------------------------------------------------
def test_output_permutation_is_searched_for_the_bias_and_not_for_energy_or_constraint():
    rng = np.random.default_rng(11)
    refs = [rng.normal(size=9) for _ in range(2)]
    perm = (0, 1, 2, 3, 4, 5, 7, 6, 8)
    assert ds.search_output_permutations("bias", [r[list(perm)] for r in refs], refs) == [perm]
    assert ds.search_output_permutations("energy", [1.0, 2.0], [1.0, 2.0]) == []
    A = [rng.normal(size=(2, 9))]
    assert ds.search_output_permutations("constraint", A, A) == []


def test_output_permutation_stops_at_max_leaves():
    """Rows equal in pairs match 2^4 - 1 orders besides the identity (each pair swapped or
    not): the search returns the first max_leaves of them."""
    g = np.array([1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0, 5.0])
    assert len(ds.search_output_permutations("gravity", [g], [g])) == 15
    got = ds.search_output_permutations("gravity", [g], [g], max_leaves=3)
    assert isinstance(got, list) and len(got) == 3 and ds.IDENTITY not in got


@pytest.mark.parametrize("kind", ["gravity", "mass_matrix"])
def test_output_permutation_tolerance_is_rtol_times_one_plus_the_largest_entry(kind):
    """References of largest entry 1 (scale 2): a row off by 1.9e-8 still matches at rtol
    1e-8, one off by 2.5e-8 does not."""
    base = np.array([1.0, -0.5, 0.25, 0.125, -0.75, 0.375, 0.625, -0.875, 0.0625])
    perm = (1, 0, 2, 3, 4, 5, 6, 7, 8)
    for off, found in ((1.9e-8, [perm]), (2.5e-8, [])):
        if kind == "gravity":
            refs = [base.copy()]
            vals = [base[list(perm)]]
            vals[0][3] += off
        else:
            refs = [np.diag(base)]
            vals = [np.diag(base)[np.ix_(perm, perm)]]
            vals[0][3, 3] += off
        assert ds.search_output_permutations(kind, vals, refs, rtol=1e-8) == found, off


def test_trajectory_structure_at_a_bound_of_zero_names_only_the_states_that_differ():
    t = np.arange(5) * 0.01
    Qref = np.tile(np.linspace(0.1, 0.9, 9), (5, 1))
    Q = Qref.copy()
    Q[2:, 3] += 0.5
    det, s = ds.trajectory_structure(t, Q, Qref, 0.0)
    assert det["states_off"] == ["x"] and det["states"]["x"]["first_above_s"] == 0.02


# -- rounding noise -----------------------------------------------------------------------------
def test_spread_is_the_share_of_entries_within_1e_3_of_the_largest():
    assert dd._spread(np.array([10.0, -0.01, 0.001, 0.0])) == 0.5  # 0.01 = 1e-3 x 10 counts
    assert dd._spread(np.array([])) == 0.0
    assert dd._spread(np.zeros(4)) == 0.0


def test_cosine_is_the_absolute_cosine_and_zero_for_a_zero_vector():
    a, b = np.array([0.3, 0.4]), np.array([-0.3, -0.4])
    assert dd._cosine(a, b) == pytest.approx(1.0, rel=1e-15)  # |b| = 0.5 < 1
    assert dd._cosine(a, np.array([0.4, -0.3])) == 0.0
    assert dd._cosine(np.zeros(2), b) == 0.0 and dd._cosine(a, np.zeros(2)) == 0.0


def _state(params):
    c = ref.configurations(quick=True)[6]
    return np.array(c.q), np.array(c.qd), np.array([0.1, -0.2, 0.05, 0.3]) * params.m


def test_noise_signature_of_the_references_own_differences():
    """A submission that is the reference's own central differences at h_s (prototype robot,
    R != 1): its error is that noise, so the step is h_s, its spread the reference's, and the
    entries compared are those whose differences carry rounding (non-zero noise)."""
    from crossval.foundations.params import PROTOTYPE

    P = PROTOTYPE
    s = _state(P)
    r = dd.reference_blocks(*s, P)
    v = {b: dd.finite_difference(b, *s, dd.NOISE_STEP, "central", P) for b in dd.BLOCKS}
    sig = dd.noise_signature([v], [r], [s], dd.BLOCKS, P)
    assert sig["step"] == pytest.approx(dd.NOISE_STEP, rel=1e-12)
    assert sig["spread"] == sig["reference_spread"]
    assert sig["entries"] == sum(int(np.count_nonzero(v[b] - r[b])) for b in dd.BLOCKS)
    assert sig["entries"] < sum(v[b].size for b in dd.BLOCKS)


def test_noise_signature_structure_of_a_scaled_reference_is_one():
    """An error proportional to the reference (the torque block 1e-6 too large) has cosine 1
    with it: all structure, no noise."""
    from crossval.foundations.params import PROTOTYPE

    P = PROTOTYPE
    s = _state(P)
    r = dd.reference_blocks(*s, P)
    v = {**r, "dqdd_dtau": r["dqdd_dtau"] * (1 + 1e-6)}
    sig = dd.noise_signature([v], [r], [s], ["dqdd_dtau"], P)
    assert sig["structure"] == pytest.approx(1.0, rel=1e-9)


# -- the reference's terms ----------------------------------------------------------------------
Q_GENERIC = np.array([0.4, 1.1, -0.6, 0.1, 0.2, 0.5, -0.3, 1.0, 2.0])


def test_bias_at_rest_is_the_gradient_of_the_robots_potential():
    from crossval.foundations.params import PROTOTYPE

    h = 1e-6
    fd = np.array([(_potential(Q_GENERIC + h * e, PROTOTYPE)
                    - _potential(Q_GENERIC - h * e, PROTOTYPE)) / (2 * h) for e in np.eye(9)])
    got = ref.bias(Q_GENERIC, np.zeros(9), PROTOTYPE)
    np.testing.assert_allclose(got, fd, rtol=0, atol=1e-7 * (1 + np.abs(fd).max()))


@pytest.mark.parametrize("params", ["paper", "prototype", "heavy_bobs"])
def test_free_mass_matrix_maps_to_the_paper_mass_matrix(params):
    """T^T M_free T is the paper M (the module's docstring), bobs' own inertia included: here
    also 0.01 (1e4 x the presets'), so a misplaced or sign-flipped inertia term shows."""
    from crossval import lagrangian as L
    from crossval.foundations.conventions import paper_velocity_jacobian
    from crossval.foundations.params import PROTOTYPE

    P = {"paper": PAPER, "prototype": PROTOTYPE,
         "heavy_bobs": ds.with_field(PAPER, "bob_inertia", 0.01)}[params]
    T = paper_velocity_jacobian(Q_GENERIC)
    np.testing.assert_allclose(T.T @ ref.free_mass_matrix(Q_GENERIC, P) @ T,
                               L.mass_matrix(Q_GENERIC, P), rtol=0, atol=1e-14)
    W = ref.world_omega_jacobian(Q_GENERIC)
    np.testing.assert_allclose(ref.mass_matrix_world_omega(Q_GENERIC, P),
                               W.T @ ref.free_mass_matrix(Q_GENERIC, P) @ W, rtol=0, atol=1e-14)


def test_world_omega_jacobian_puts_the_world_rate_map_in_the_omega_rows():
    """The z-x-z world map: omega_W = e_z phi_d + (cos phi, sin phi, 0) theta_d + (sin phi sin
    theta, -cos phi sin theta, cos theta) psi_d; the other rows are T's."""
    from crossval.foundations.conventions import paper_velocity_jacobian

    phi, th = Q_GENERIC[0], Q_GENERIC[1]
    EW = np.array([[0.0, math.cos(phi), math.sin(phi) * math.sin(th)],
                   [0.0, math.sin(phi), -math.cos(phi) * math.sin(th)],
                   [1.0, 0.0, math.cos(th)]])
    W = ref.world_omega_jacobian(Q_GENERIC)
    np.testing.assert_allclose(W[3:6, 0:3], EW, rtol=0, atol=1e-15)
    T = paper_velocity_jacobian(Q_GENERIC)
    W[3:6, 0:3] = T[3:6, 0:3]
    np.testing.assert_array_equal(W, T)


def test_constraint_world_to_body_of_an_integer_matrix_is_its_float_conversion():
    from crossval.foundations.conventions import (
        euler_rates_to_body_omega_matrix,
        euler_rates_to_world_omega_matrix,
    )

    A = np.array([[1, 0, 2, 1, 0, 0, 0, 0, 0], [0, 1, 1, 0, 1, 0, 0, 0, 0]])
    got = ref.constraint_world_to_body(Q_GENERIC, A)
    want = A[:, :3] @ np.linalg.inv(euler_rates_to_world_omega_matrix(*Q_GENERIC[:2])) \
        @ euler_rates_to_body_omega_matrix(*Q_GENERIC[1:3])
    np.testing.assert_allclose(got[:, :3], want, rtol=0, atol=1e-14)


def test_check_horizon_keeps_a_sample_at_exactly_a_tenth_of_the_weight():
    class Tr:
        t = np.arange(3) * 0.01
        normal_force = np.array([1.0, 0.1, 0.05]) * PAPER.total_mass * PAPER.g

    Tr.normal_force[1] = 0.1 * PAPER.total_mass * PAPER.g
    assert ref.check_horizon(Tr) == 2


def test_scenario_reference_is_of_the_robot_and_its_weight():
    """The quick reference ends at 0.5 s (free_slow, 5 s long); for a robot with 0.5 bobs (weight 3 g) the horizon is
    the first sample below 0.1 x 3 g, not below a tenth of the paper robot's weight (2 g)."""
    P = ds.with_field(PAPER, "m", 0.5)
    tr, n = ref.scenario_reference("paper_free", quick=True, params=P)
    own = ref.reference_trajectory.__wrapped__("paper_free", 0.5, params=P)
    np.testing.assert_array_equal(tr.q, own.q)
    low = np.flatnonzero(tr.normal_force < 0.1 * 3.0 * P.g)
    assert n == int(low[0]) and n != int(np.flatnonzero(tr.normal_force < 0.2 * P.g)[0])
    tr, n = ref.scenario_reference("free_slow", quick=True)  # t_end 5 s, in contact
    assert tr.t[-1] == pytest.approx(0.5, abs=1e-12) and n == len(tr.t) == 51


@pytest.mark.parametrize("scheme, h", [("forward", 1e-6), ("central", 1e-4)])
def test_truncation_error_is_not_called_rounding_noise(scheme, h):
    """Forward differences at 1e-6 (prototype robot) leave an error that looks like noise by
    size, spread and structure alone (checked below); the truncation fit explains it, so no
    "step too small" is named. Central differences at 1e-4 likewise."""
    from crossval.foundations.params import PROTOTYPE

    P = PROTOTYPE
    cs = ref.configurations(quick=True)[6:8]
    states = [(np.array(c.q), np.array(c.qd), np.array([0.1, -0.2, 0.05, 0.3]) * P.m)
              for c in cs]
    refs = [dd.reference_blocks(*s, P) for s in states]
    vals = [{**r, "dqdd_dq": dd.finite_difference("dqdd_dq", *s, h, scheme, P)}
            for s, r in zip(states, refs)]

    def compare(vs, hs):
        return dd.worst(vs, hs, P)[0]

    err = compare(vals, refs)
    if scheme == "forward":
        sig = dd.noise_signature(vals, refs, states, ["dqdd_dq"], P)
        assert sig["step"] <= dd.SMALL_STEP and sig["structure"] <= dd.MAX_STRUCTURE
        assert sig["spread"] >= 0.5 * sig["reference_spread"]
    assert dd._fd_small(vals, refs, states, ["dqdd_dq"], compare, err, 1e-9, P) == []


def test_noise_signature_of_an_exact_submission_is_none():
    """No error on the entries that carry rounding: nothing to compare with the noise."""
    from crossval.foundations.params import PROTOTYPE

    s = _state(PROTOTYPE)
    r = dd.reference_blocks(*s, PROTOTYPE)
    assert dd.noise_signature([dict(r)], [r], [s], dd.BLOCKS, PROTOTYPE) is None


def test_fd_small_names_nothing_for_an_exact_submission():
    from crossval.foundations.params import PROTOTYPE

    s = _state(PROTOTYPE)
    r = dd.reference_blocks(*s, PROTOTYPE)
    assert dd._fd_small([dict(r)], [r], [s], ["dqdd_dq"], lambda vs, hs: 0.0, 1e-3, 1e-9,
                        PROTOTYPE) == []


# -- the coordinate permutation search ---------------------------------------------------------
def _orders_of_phi_x_y():
    """Every order of phi, x and y among their slots but the identity: G does not depend on
    them and G_phi = G_x = G_y = 0, so gravity cannot tell them apart."""
    import itertools

    out = set()
    for a in itertools.permutations((0, 3, 4)):
        p = list(range(9))
        p[0], p[3], p[4] = a
        out.add(tuple(p))
    return out - {ds.IDENTITY}


def test_coordinate_search_of_gravity_finds_the_orders_it_cannot_tell_apart():
    """The prototype robot's own G (its parameters reach the search): exactly the five other
    orders of phi, x, y; with max_leaves = 2 the first two of them."""
    from crossval.foundations.params import PROTOTYPE

    cs = ref.configurations(quick=True)[6:]
    f = ds.reference_fn("gravity", PROTOTYPE)
    vals = [f(np.array(c.q), None) for c in cs]
    got = ds.search_coordinate_permutations("gravity", vals, cs, PROTOTYPE)
    assert set(got) == _orders_of_phi_x_y() and len(got) == 5
    two = ds.search_coordinate_permutations("gravity", vals, cs, PROTOTYPE, max_leaves=2)
    assert len(two) == 2 and set(two) <= _orders_of_phi_x_y()
    assert ds.search_coordinate_permutations("gravity", vals, cs, PROTOTYPE, max_nodes=1) == []


# -- the profile's one-line summary -------------------------------------------------------------
def _profile(lift):
    tiers = {name: {"whole_horizon": name == "contact", "left_at_s": 0.12, "held_until_s": 0.12}
             for name in ("exact", "tight_contact", "contact", "qualitative")}
    return {"tiers": tiers, "grade": "contact", "horizon_s": 5.0, "lift_off": lift}


def test_summary_with_a_lift_off_from_the_submissions_column():
    """The docstring's form: "; lift-off 0.45 s by its height column (first height > R (1 +
    1e-05)), reference 0.44 s", and "none" for a side without lift-off."""
    from crossval.grading import tiers

    rule = "first height > R (1 + 1e-05)"
    lift = {"source": "height column", "rule": rule, "submission_s": 0.45, "reference_s": 0.44}
    text = tiers.summary(_profile(lift))
    assert text.endswith("checked 0-5 s; lift-off 0.45 s by its height column (first height > "
                         "R (1 + 1e-05)), reference 0.44 s")
    none = tiers.summary(_profile({**lift, "submission_s": None, "reference_s": None}))
    assert none.endswith("; lift-off none by its height column (first height > R (1 + 1e-05)), "
                         "reference none")
    assert tiers.summary(_profile({"source": "reference", "reference_s": 0.44})).endswith(
        "checked 0-5 s")
