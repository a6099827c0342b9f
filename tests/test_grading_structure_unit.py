"""The oracle's documented configurations and its error-structure summaries, against the values
the documentation states and hand-planted differences (crossval/grading/reference.py,
crossval/grading/diagnose_search.py).

The configurations are the oracle's published data set: a submitted matrices file names them and
the export writes them, so each one must be what the module docstring says it is. The error
structure is what a user reads when no diagnosis matches: each planted difference below has its
summary written out by hand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from crossval.grading import diagnose_search as ds
from crossval.grading import reference as ref

PAPER_POSE = [0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
#: the paper's free-response velocity (psi_d = -2 pi, x_d = 2 pi), as the docstring states
PAPER_FREE_QD = [0.0, 0.0, -2 * math.pi, 2 * math.pi, 0.0, 0.0, 0.0, 0.0, 0.0]


def _by_name():
    return {c.name: c for c in ref.CONFIGURATIONS}


def test_the_named_configurations_are_what_the_docstring_says():
    c = _by_name()
    names = ["paper_pose", "paper_pose_at_rest", "pendulums_zero", "pendulums_equal",
             "near_singular_low", "near_singular_high"] + [f"random_{k:02d}" for k in range(12)]
    assert [x.name for x in ref.CONFIGURATIONS] == names and ref.N_NAMED == 6
    np.testing.assert_array_equal(c["paper_pose"].q, PAPER_POSE)
    np.testing.assert_allclose(c["paper_pose"].qd, PAPER_FREE_QD, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(c["paper_pose_at_rest"].q, PAPER_POSE)
    np.testing.assert_array_equal(c["paper_pose_at_rest"].qd, np.zeros(9))
    np.testing.assert_array_equal(c["pendulums_zero"].q[5:], np.zeros(4))
    np.testing.assert_allclose(c["pendulums_equal"].q[5:], np.full(4, 2 * math.pi / 3),
                               rtol=0, atol=1e-15)
    assert abs(c["near_singular_low"].q[1] - 0.05) < 1e-15
    assert abs(c["near_singular_high"].q[1] - (math.pi - 0.05)) < 1e-15
    # "a generic orientation": not on a symmetry of the z-x-z angles, not near gimbal lock
    for name in ("pendulums_zero", "pendulums_equal"):
        q = c[name].q
        assert 0.3 < q[1] < math.pi - 0.3 and np.all(np.abs(q[[0, 2, 3, 4]]) > 0.1), name
    # the two near-singular ones are generic elsewhere: every other coordinate non-zero and
    # the pendulum angles distinct
    for name in ("near_singular_low", "near_singular_high"):
        q = c[name].q
        assert np.all(np.abs(q[[0, 2, 3, 4, 5, 6, 7, 8]]) > 0.05), name
        assert len(set(np.round(q[5:], 6))) == 4, name


def test_the_seeded_velocities_are_the_documented_draws():
    """The named ones' qd (except the paper poses) are numpy.random.default_rng(20162) normal
    draws, in the order listed."""
    rng = np.random.default_rng(20162)
    c = _by_name()
    for name in ("pendulums_zero", "pendulums_equal", "near_singular_low", "near_singular_high"):
        np.testing.assert_array_equal(c[name].qd, rng.normal(size=9), err_msg=name)


def test_the_random_ones_are_the_documented_sampler_and_seed():
    from crossval.foundations.sampling import random_configurations

    c = _by_name()
    for k, (q, qd) in enumerate(random_configurations(12, 20161)):
        np.testing.assert_array_equal(c[f"random_{k:02d}"].q, q)
        np.testing.assert_array_equal(c[f"random_{k:02d}"].qd, qd)
        assert "random_configurations(12, 20161)" in c[f"random_{k:02d}"].note


def test_quick_is_the_named_six_and_four_random_and_all_are_read_only():
    quick = ref.configurations(quick=True)
    assert [x.name for x in quick] == [x.name for x in ref.CONFIGURATIONS[:6]] + [
        f"random_{k:02d}" for k in range(4)]
    assert len(ref.configurations()) == 18
    for x in ref.CONFIGURATIONS:
        assert not x.q.flags.writeable and not x.qd.flags.writeable, x.name
        with pytest.raises(ValueError):
            x.q[0] = 1.0


def test_describe_q_four_significant_digits():
    assert ref.describe_q([math.pi, 0.0, -1.23456, 12345.6, 1e-5]) == (
        "q = [3.142, 0, -1.235, 1.235e+04, 1e-05]")


# -- the error-structure summaries --------------------------------------------------------------
def test_ranges_and_names():
    assert ds._ranges([]) == ""
    assert ds._ranges([4]) == "4"
    assert ds._ranges([3, 4]) == "3, 4"
    assert ds._ranges([7, 5, 6, 0, 2]) == "0, 2, 5..7"
    assert ds._names([8, 0, 3]) == "phi, x, a4"


def test_ratio_pattern_offset_factor_and_neither():
    r = np.array([1.0, -2.0, 3.0])
    assert ds._ratio_pattern(r + 0.25, r) == "constant offset 0.25"
    assert ds._ratio_pattern(1.5 * r, r) == "constant factor 1.5"
    assert ds._ratio_pattern(r ** 2, r) == ""
    # one sample: an offset cannot be told from anything else, a factor can
    assert ds._ratio_pattern([3.0], [2.0]) == "constant factor 1.5"
    # zero references: a factor needs the values there to be zero too
    assert ds._ratio_pattern([0.0, 4.0], [0.0, 2.0]) == "constant factor 2"
    assert ds._ratio_pattern([1.0, 4.0], [0.0, 2.0]) == ""
    assert ds._ratio_pattern([0.0, 0.0], [0.0, 0.0]) == "constant offset 0"


def _sym(rng, n=9):
    a = rng.normal(size=(n, n))
    return a + a.T + 20 * np.eye(n)


def test_mass_matrix_structure_names_entries_rows_and_the_factor():
    rng = np.random.default_rng(3)
    refs = [_sym(rng) for _ in range(3)]
    vals = [m.copy() for m in refs]
    for m in vals:  # entry (3, 4) and its mirror too heavy by 10 %
        m[3, 4] *= 1.1
        m[4, 3] *= 1.1
    det, s = ds.error_structure("mass_matrix", vals, refs, 1e-10)
    assert det["entries_off"] == [[3, 4]] and det["rows_off"] == [3, 4]
    assert det["pattern"] == "constant factor 1.1" and det["entry_patterns"] == {
        "3,4": "constant factor 1.1"}
    worst = max(abs(0.1 * r[3, 4]) / (1 + np.abs(r).max()) for r in refs)
    assert det["worst_entry_error"] == pytest.approx(worst, rel=1e-12)
    assert s == "M rows/columns 3, 4 (x, y) off: entries (3,4), by a constant factor 1.1"


def test_mass_matrix_structure_without_a_common_pattern_and_many_entries():
    rng = np.random.default_rng(4)
    refs = [_sym(rng) for _ in range(2)]
    vals = [m + np.triu(np.full((9, 9), 1.0)) + np.triu(np.full((9, 9), 1.0), 1).T for m in refs]
    vals[1][0, 0] += 0.5  # the (0, 0) offset is not constant: no common pattern
    det, s = ds.error_structure("mass_matrix", vals, refs, 1e-10)
    assert len(det["entries_off"]) == 45 and det["rows_off"] == list(range(9))
    assert det["pattern"] == "" and det["entry_patterns"]["0,1"] == "constant offset 1"
    assert s.startswith("M rows/columns 0..8 (phi, theta, psi, x, y, a1, a2, a3, a4) off: "
                        "entries (0,0), (0,1), (0,2), (0,3), (0,4), (0,5), (0,6), (0,7) ...")
    assert s.endswith(", not a constant factor or offset")


def test_vector_structure_bias_and_gravity():
    rng = np.random.default_rng(5)
    refs = [rng.normal(size=9) for _ in range(4)]
    vals = [r.copy() for r in refs]
    for v in vals:
        v[[5, 6, 7]] += 0.125
    det, s = ds.error_structure("bias", vals, refs, 1e-10)
    assert det["entries_off"] == [5, 6, 7] and det["pattern"] == "constant offset 0.125"
    assert det["entry_patterns"] == {"5": "constant offset 0.125", "6": "constant offset 0.125",
                                     "7": "constant offset 0.125"}
    worst = max(0.125 / (1 + np.abs(r).max()) for r in refs)
    assert det["worst_entry_error"] == pytest.approx(worst, rel=1e-12)
    assert s == "bias rows 5..7 (a1, a2, a3) off by a constant offset 0.125"
    vals[0][5] += 1.0  # now no common pattern
    _, s = ds.error_structure("gravity", vals, refs, 1e-10)
    assert s == "G rows 5..7 (a1, a2, a3) off, not by a constant factor or offset"


def test_vector_structure_below_the_tolerance_is_nothing_off():
    refs = [np.arange(9.0)]
    det, s = ds.error_structure("bias", [refs[0] + 1e-12], refs, 1e-10)
    assert det["entries_off"] == [] and s == "no single bias row off by more than the tolerance"
    m = np.eye(9)
    det, s = ds.error_structure("mass_matrix", [m], [m], 1e-10)
    assert det["entries_off"] == [] and s == "no single M entry off by more than the tolerance"


def test_energy_structure_spread():
    det, s = ds.error_structure("energy", [1.0, 2.5, 3.0], [1.0, 2.0, 2.0], 1e-10)
    assert det == {"kind": "energy", "spread_of_difference": 1.0}
    assert s == "energy differs by a non-constant amount (spread 1 over 3 configurations)"


def test_constraint_structure_finds_the_column_off_after_any_row_combination():
    rng = np.random.default_rng(6)
    refs = [rng.normal(size=(2, 9)) for _ in range(3)]
    W = np.array([[2.0, 1.0], [-1.0, 3.0]])  # another basis of the same row space: not off
    same = [W @ r for r in refs]
    det, s = ds.error_structure("constraint", same, refs, 1e-9)
    assert det["columns_off"] == [] and s == "A differs (row space) with no single column off"
    assert max(det["column_error"]) < 1e-12
    off = [w.copy() for w in same]
    for a in off:
        a[:, 4] += np.array([0.3, -0.2])  # column y off
    det, s = ds.error_structure("constraint", off, refs, 1e-9)
    assert det["columns_off"] == [4], det
    assert s == "A columns 4 (y) off after the best row combination"
    assert len(det["column_error"]) == 9 and det["column_error"][4] > 1e-3
    assert max(e for i, e in enumerate(det["column_error"]) if i != 4) < 1e-12
    two = [a.copy() for a in off]
    for a in two:
        a[:, 7] -= np.array([0.1, 0.4])  # a second column off: both reported
    det, s = ds.error_structure("constraint", two, refs, 1e-9)
    assert {4, 7} <= set(det["columns_off"]), det


# -- permutations, fitted parameters, time shifts ---------------------------------------------
def test_classify_permutation_names_each_kind():
    assert ds.classify_permutation((0, 1, 2, 4, 3, 5, 6, 7, 8)) == ("xy_swap", "x and y exchanged")
    name, text = ds.classify_permutation((0, 1, 2, 3, 4, 5, 6, 8, 7))
    assert name == "pendulums_permuted"
    assert text == "pendulums in the order a1, a2, a4, a3 (submission slot a1..a4 holds these)"
    name, text = ds.classify_permutation((3, 4, 0, 1, 2, 5, 6, 7, 8))
    assert name == "permuted_coordinates" and text.startswith(
        "coordinates ordered [x, y, phi, theta, psi, a1..a4] (translation first")
    assert ds.classify_permutation((5, 6, 7, 8, 0, 1, 2, 3, 4)) == (
        "permuted_coordinates", "coordinates ordered [a1..a4, phi, theta, psi, x, y]")
    assert ds.classify_permutation((1, 0, 2, 3, 4, 5, 6, 7, 8)) == (
        "permuted_coordinates", "coordinates ordered [theta, phi, psi, x, y, a1, a2, a3, a4]")
    # a permutation touching a pendulum and a base coordinate is not "pendulums permuted"
    assert ds.classify_permutation((5, 1, 2, 3, 4, 0, 6, 7, 8))[0] == "permuted_coordinates"


def test_signed_permutation_is_the_documented_matrix():
    """q_paper = T q_sub with q_paper[perm[k]] = signs[k] q_sub[k]."""
    perm = (3, 4, 0, 1, 2, 5, 6, 7, 8)
    signs = (1, -1, 1, 1, 1, 1, 1, -1, 1)
    q_sub = np.arange(1.0, 10.0)
    want = np.empty(9)
    for k in range(9):
        want[perm[k]] = signs[k] * q_sub[k]
    np.testing.assert_array_equal(ds.signed_permutation(perm, signs) @ q_sub, want)
    np.testing.assert_array_equal(ds.signed_permutation(ds.IDENTITY), np.eye(9))


def _reference_terms(kind, configs):
    f = ds.reference_fn(kind)
    return [np.asarray(f(np.array(c.q), np.array(c.qd)), dtype=float) for c in configs]


def test_output_permutation_of_a_pendulum_swap_in_the_mass_matrix_and_gravity():
    configs = ref.configurations(quick=True)[6:]
    perm = (0, 1, 2, 3, 4, 5, 7, 6, 8)  # submission row k holds reference row perm[k]
    for kind in ("mass_matrix", "gravity"):
        refs = _reference_terms(kind, configs)
        vals = [r[np.ix_(perm, perm)] if kind == "mass_matrix" else r[list(perm)] for r in refs]
        found = ds.search_output_permutations(kind, vals, refs)
        assert perm in found and ds.IDENTITY not in found, (kind, found)
        # the reference itself: never the identity (rows that coincide, such as G_x = G_y = 0,
        # still allow other orders)
        assert ds.IDENTITY not in ds.search_output_permutations(kind, refs, refs), kind
    # a value that matches no reference row anywhere: nothing found
    refs = _reference_terms("gravity", configs)
    vals = [r.copy() for r in refs]
    for v in vals:
        v[6] += 1.0
    assert ds.search_output_permutations("gravity", vals, refs) == []


def test_coordinate_permutation_search_finds_x_and_y_exchanged_in_gravity_and_m():
    configs = ref.configurations(quick=True)[6:]
    f_g, f_m = ds.reference_fn("gravity"), ds.reference_fn("mass_matrix")
    p = list(ds.XY_SWAP)
    for kind, f in (("gravity", f_g), ("mass_matrix", f_m)):
        vals = []
        for c in configs:  # the submission's coordinate k is the paper's p[k], in and out
            qp = np.empty(9)
            qp[p] = np.array(c.q)
            r = np.asarray(f(qp, None), dtype=float)
            vals.append(r[np.ix_(p, p)] if kind == "mass_matrix" else r[p])
        found = ds.search_coordinate_permutations(kind, vals, configs)
        assert ds.XY_SWAP in found and ds.IDENTITY not in found, (kind, found)
        assert ds.prefer(found) == ds.XY_SWAP
    assert ds.search_coordinate_permutations("bias", vals, configs) == []


def test_prefer_named_orders_then_fewest_moved():
    a = (1, 0, 2, 3, 4, 5, 6, 7, 8)
    b = (2, 1, 0, 4, 3, 5, 6, 7, 8)
    assert ds.prefer([b, ds.PENDULUMS_FIRST, ds.TRANSLATION_FIRST]) == ds.TRANSLATION_FIRST
    assert ds.prefer([b, ds.XY_SWAP]) == ds.XY_SWAP
    assert ds.prefer([b, a]) == a


@pytest.mark.parametrize("kind, field, factor", [
    ("mass_matrix", "m", 1.25), ("gravity", "g", 0.5), ("mass_matrix", "R", 1.1),
    ("gravity", "r_p", 0.9)])
def test_fit_parameter_recovers_a_planted_parameter(kind, field, factor):
    from crossval.foundations.params import PAPER

    configs = ref.configurations(quick=True)
    true = ds.with_field(PAPER, field, factor * getattr(PAPER, field))
    f = ds.reference_fn(kind, true)
    vals = [np.asarray(f(np.array(c.q), np.array(c.qd)), dtype=float) for c in configs]
    got = ds.fit_parameter(kind, vals, configs, PAPER, field)
    assert got == pytest.approx(factor * getattr(PAPER, field), rel=1e-9)
    # a field the quantity does not depend on has no slope: no fit
    if kind == "gravity":
        assert ds.fit_parameter(kind, vals, configs, PAPER, "R") is None


def test_fit_time_shift_recovers_a_planted_delay():
    t = np.arange(0, 2.0, 0.01)
    Qref = np.column_stack([np.sin(1.3 * t + k) for k in range(9)])
    delta = 0.0237
    Q = np.column_stack([np.sin(1.3 * (t + delta) + k) for k in range(9)])

    def err(a, b):
        return float(np.abs(a - b).max())

    got = ds.fit_time_shift(t, Q, Qref, err)
    assert got is not None and got[0] == pytest.approx(delta, abs=1e-6) and got[1] < 1e-5
    got = ds.fit_time_shift(t, Qref, Qref, err)  # no delay: the fit is at 0
    assert abs(got[0]) < 1e-6 and got[1] < 1e-8
    assert ds.fit_time_shift(t[:7], Q[:7], Qref[:7], err) is None


def test_trajectory_structure_names_states_times_and_patterns():
    t = np.arange(0, 1.0, 0.1)
    Qref = np.ones((10, 9)) + t[:, None]
    Q = Qref.copy()
    Q[4:, 6] += 0.013  # a2 off from t = 0.4 s, by 0.013
    Q[:, 3] *= 1.5  # x off by a factor 1.5 from t = 0
    det, s = ds.trajectory_structure(t, Q, Qref, 1e-7)
    assert det["states_off"] == ["x", "a2"]
    assert det["states"]["a2"]["first_above_s"] == pytest.approx(0.4)
    assert det["states"]["a2"]["max_error"] == pytest.approx(0.013)
    assert det["states"]["x"]["pattern"] == "constant factor 1.5"
    assert s == ("states x (max 0.95; above 1e-07 from t = 0 s, constant factor 1.5), "
                 "a2 (max 0.013; above 1e-07 from t = 0.4 s) off")
    # an angle off by 2 pi is not off
    Q2 = Qref.copy()
    Q2[:, 0] += 2 * math.pi
    det, s = ds.trajectory_structure(t, Q2, Qref, 1e-7)
    assert det["states_off"] == [] and s.startswith("no single state off")


# -- the reference's helpers --------------------------------------------------------------------
def test_numeric_coriolis_of_a_closed_form_mass_matrix():
    """M(q) = diag(1 + q_0^2, 2 + sin q_1, 1, ...): V_k = sum_l dM_kk/dq_l qd_l qd_k
    - 1/2 sum_i dM_ii/dq_k qd_i^2, written out by hand."""
    def M(q):
        d = np.ones(9)
        d[0] = 1 + q[0] ** 2
        d[1] = 2 + math.sin(q[1])
        return np.diag(d)

    q = np.array([0.7, 0.3, 0, 0, 0, 0, 0, 0, 0.0])
    qd = np.array([1.5, -2.0, 0.5, 0, 0, 0, 0, 0, 1.0])
    want = np.zeros(9)
    want[0] = 2 * q[0] * qd[0] * qd[0] - 0.5 * 2 * q[0] * qd[0] ** 2
    want[1] = math.cos(q[1]) * qd[1] * qd[1] - 0.5 * math.cos(q[1]) * qd[1] ** 2
    np.testing.assert_allclose(ref.numeric_coriolis(M, q, qd), want, rtol=0, atol=1e-9)


def test_sample_grid_and_horizons():
    assert ref.n_samples_for(0.5) == 51 and ref.n_samples_for(5.0) == 501
    g = ref.grid(4)
    assert list(g) == [0.0, 0.01, 0.02, 0.03]

    class Tr:
        t = np.arange(6) * 0.01
        normal_force = np.array([50.0, 40.0, 0.0, -1.0, 5.0, -2.0])

    assert ref.export_horizon(Tr) == 3  # the first N < 0 (N = 0 is still in contact)
    from crossval.foundations.params import PAPER

    w = PAPER.total_mass * PAPER.g
    Tr.normal_force = np.array([w, 0.2 * w, 0.09 * w, w, w, w])
    assert ref.check_horizon(Tr) == 2  # first below a tenth of the weight
    Tr.normal_force = np.full(6, w)
    assert ref.check_horizon(Tr) == 6 and ref.export_horizon(Tr) == 6


def test_constraint_world_to_body_swaps_the_euler_rate_map():
    """A = [S E_W | rest] becomes [S E_B | rest]: rows built on the world angular velocity now
    read the body one; columns 3.. unchanged."""
    from crossval.foundations.conventions import (
        euler_rates_to_body_omega_matrix,
        euler_rates_to_world_omega_matrix,
    )

    q = np.array([0.4, 1.1, -0.6, 0, 0, 0.1, 0.2, 0.3, 0.4])
    S = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    rest = np.arange(12.0).reshape(2, 6)
    A = np.hstack([S @ euler_rates_to_world_omega_matrix(q[0], q[1]), rest])
    got = ref.constraint_world_to_body(q, A)
    np.testing.assert_allclose(got[:, :3], S @ euler_rates_to_body_omega_matrix(q[1], q[2]),
                               rtol=0, atol=1e-14)
    np.testing.assert_array_equal(got[:, 3:], rest)
