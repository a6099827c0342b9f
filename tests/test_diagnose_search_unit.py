"""The coordinate- and output-permutation searches, their search order, the trajectory
structure and the time-shift window (crossval/grading/diagnose_search.py), on hand-made models
whose dependencies and permutations are worked out here.

The models replace the reference (``reference_fn``) and its dependency table (``dependency``)
by small closed forms: G_a = w_a q_a (entry a depends on q_a alone) and M_ab = c_ab q_a q_b, so
that which entry is checked when, the tolerance, the node budget and the configurations used
are each visible in the permutations found.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from crossval.grading import diagnose_search as ds
from crossval.grading import reference as ref

W = np.array([1.0, 2.0, 3.0, 5.0, 7.0, 11.0, 13.0, 17.0, 19.0])
C = np.arange(1.0, 82.0).reshape(9, 9) / 10.0
#: a pendulum swap: the submission's slot 5 holds paper coordinate a2, slot 6 a1
SWAP = (0, 1, 2, 3, 4, 6, 5, 7, 8)


def _configs(n):
    rng = np.random.default_rng(3)
    return [ref.Configuration(f"c{i}", rng.uniform(0.5, 1.5, 9), np.zeros(9), "generic")
            for i in range(n)]


def _model(monkeypatch, kind, f, D):
    monkeypatch.setattr(ds, "reference_fn", lambda k, params=None, variant=None: f)
    monkeypatch.setattr(ds, "dependency", lambda k, params=None: D)


def _gravity(monkeypatch):
    _model(monkeypatch, "gravity", lambda q, qd: W * np.asarray(q), np.eye(9, dtype=bool))


def _mass(monkeypatch):
    D = np.zeros((81, 9), dtype=bool)
    for a in range(9):
        for b in range(9):
            D[a * 9 + b, [a, b]] = True
    _model(monkeypatch, "mass_matrix", lambda q, qd: C * np.outer(q, q), D)


def _submitted(kind, p, configs):
    """What a model in permuted coordinates returns: q_paper[p[k]] = q_sub[k], and the
    output's entry k is the paper's entry p[k] (M: rows and columns)."""
    out = []
    for c in configs:
        qp = np.empty(9)
        qp[list(p)] = c.q
        out.append(C * np.outer(qp, qp) if kind == "mass_matrix" else W * qp)
        out[-1] = (out[-1][np.ix_(p, p)] if kind == "mass_matrix" else out[-1][list(p)])
    return out


# -- the search order ----------------------------------------------------------------------------
def test_search_order_of_the_mass_matrix_counts_the_pairs_made_checkable():
    """M_88 depends on a4 alone, M_83 and M_38 on nothing, M_00 on all but a4, every other
    entry on every coordinate. a4 first (M_88 becomes checkable), then x (M_83, M_38: pairs),
    then the rest in index order: every entry left depends on all, a tie broken by the
    number of entries depending on the coordinate (78 each), then the lowest index."""
    D = np.ones((81, 9), dtype=bool)
    D[8 * 9 + 8] = np.eye(9, dtype=bool)[8]
    D[8 * 9 + 3] = D[3 * 9 + 8] = False
    D[0, 8] = False
    assert ds._search_order("mass_matrix", D) == [8, 3, 0, 1, 2, 4, 5, 6, 7]


def test_search_order_of_gravity_counts_its_own_entry_only():
    """G_phi depends on phi and a1, every other G on all but a1: phi first (the most
    depended on), then the lowest index, a4 when it completes its own entry, a1 last."""
    D = np.ones((9, 9), dtype=bool)
    D[:, 5] = False
    D[0] = False
    D[0, [0, 5]] = True
    assert ds._search_order("gravity", D) == [0, 1, 2, 3, 4, 6, 7, 8, 5]


# -- the coordinate-permutation search -----------------------------------------------------------
@pytest.mark.parametrize("kind", ["gravity", "mass_matrix"])
def test_a_pendulum_swap_is_the_only_permutation_found(monkeypatch, kind):
    (_gravity if kind == "gravity" else _mass)(monkeypatch)
    configs = _configs(2)
    assert ds.search_coordinate_permutations(kind, _submitted(kind, SWAP, configs),
                                             configs) == [SWAP]


def test_the_last_two_configurations_are_searched(monkeypatch):
    """A first configuration that matches nothing is not used; with two, both are."""
    _gravity(monkeypatch)
    configs = _configs(3)
    values = _submitted("gravity", SWAP, configs)
    values[0] = values[0] + 1.0
    assert ds.search_coordinate_permutations("gravity", values, configs) == [SWAP]
    values = _submitted("gravity", SWAP, configs[:2])
    values[0] = values[0] + 1.0
    assert ds.search_coordinate_permutations("gravity", values, configs[:2]) == []


def test_an_entry_off_in_the_first_coordinate_placed_is_found_off(monkeypatch):
    """G_phi depends on phi alone and phi is placed first: it is checked then."""
    _gravity(monkeypatch)
    configs = _configs(2)
    values = _submitted("gravity", SWAP, configs)
    values[1][0] += 1e-3
    assert ds.search_coordinate_permutations("gravity", values, configs) == []


def test_a_mass_matrix_pair_is_checked_when_its_second_coordinate_is_placed(monkeypatch):
    """M_01 = c q_phi q_theta: checked when theta is placed after phi (both then known)."""
    _mass(monkeypatch)
    configs = _configs(2)
    values = _submitted("mass_matrix", SWAP, configs)
    values[1][0, 1] += 1e-3
    assert ds.search_coordinate_permutations("mass_matrix", values, configs) == []


@pytest.mark.parametrize("offset, found", [(0.5, True), (1.5, False)])
def test_an_entry_matches_within_rtol_times_one_plus_the_largest_submitted(monkeypatch, offset,
                                                                           found):
    """An entry off by 1e-8 (offset + max |G_sub|): within 1e-8 (1 + max |G_sub|) or not."""
    _gravity(monkeypatch)
    configs = _configs(2)
    values = _submitted("gravity", SWAP, configs)
    m = np.abs(values[1]).max()
    k = int(np.argmin(np.abs(values[1])))
    values[1][k] += 1e-8 * (offset + m)
    assert np.abs(values[1]).max() == m
    got = ds.search_coordinate_permutations("gravity", values, configs)
    assert got == ([SWAP] if found else [])


def _unconstrained(monkeypatch):
    """A reference that is zero everywhere: every permutation reproduces it."""
    _model(monkeypatch, "gravity", lambda q, qd: np.zeros(9), np.zeros((9, 9), dtype=bool))



@pytest.mark.parametrize("entry", [1, 2])
def test_a_gravity_entry_completed_by_a_later_coordinate_is_checked(entry):
    """The real gravity: G_theta and G_psi depend on the pendulums, which are placed after
    theta and psi, so they are checked when their last pendulum is placed. The planted pendulum
    swap is found; with G_theta or G_psi off by 1e-3 (far outside rtol) no permutation
    reproduces the submission."""
    configs = ref.configurations(quick=True)[6:8]
    f = ds.reference_fn("gravity")
    values = []
    for c in configs:
        qp = np.empty(9)
        qp[list(SWAP)] = c.q
        values.append(np.asarray(f(qp, None), dtype=float)[list(SWAP)])
    assert SWAP in ds.search_coordinate_permutations("gravity", values, configs)
    values[1][entry] += 1e-3
    assert ds.search_coordinate_permutations("gravity", values, configs) == []

def test_at_most_24_leaves_by_default(monkeypatch):
    _unconstrained(monkeypatch)
    configs = _configs(2)
    got = ds.search_coordinate_permutations("gravity", [np.zeros(9)] * 2, configs)
    assert len(got) == 24 and ds.IDENTITY not in got and len(set(got)) == 24


@pytest.mark.parametrize("max_nodes, expected", [(11, []), (12, [(0, 1, 2, 3, 4, 5, 6, 8, 7)])])
def test_the_node_budget_counts_every_call(monkeypatch, max_nodes, expected):
    """Depth-first in index order: the identity is the 10th node (not a leaf), the swap of
    the last two coordinates the 12th."""
    _unconstrained(monkeypatch)
    configs = _configs(2)
    assert ds.search_coordinate_permutations("gravity", [np.zeros(9)] * 2, configs,
                                             max_nodes=max_nodes) == expected


def test_the_first_leaf_follows_the_search_order(monkeypatch):
    """The first leaf places the search order's coordinates at slots 0, 1, ... in turn."""
    D = np.ones((81, 9), dtype=bool)
    D[8 * 9 + 8] = np.eye(9, dtype=bool)[8]
    D[8 * 9 + 3] = D[3 * 9 + 8] = False
    D[0, 8] = False
    _model(monkeypatch, "mass_matrix", lambda q, qd: np.zeros((9, 9)), D)
    configs = _configs(2)
    got = ds.search_coordinate_permutations("mass_matrix", [np.zeros((9, 9))] * 2, configs,
                                            max_leaves=1)
    assert got == [(8, 3, 0, 1, 2, 4, 5, 6, 7)]


def test_no_configurations_no_search():
    assert ds.search_coordinate_permutations("mass_matrix", [], []) == []
    assert ds.search_coordinate_permutations("gravity", [], []) == []


# -- the output-permutation search --------------------------------------------------------------
def test_output_permutations_at_most_24_by_default():
    """Entries equal in threes: 6^3 - 1 row orders reproduce the reference."""
    r = np.array([1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 3.0, 3.0, 3.0])
    got = ds.search_output_permutations("gravity", [r.copy()], [r])
    assert len(got) == 24 and len(set(got)) == 24 and ds.IDENTITY not in got
    assert len(ds.search_output_permutations("gravity", [r.copy()], [r], max_leaves=300)) == 215


@pytest.mark.parametrize("factor, found", [(0.5, True), (1.5, False)])
def test_a_mass_matrix_order_matches_within_rtol_times_one_plus_the_largest_reference(factor,
                                                                                    found):
    """An off-diagonal entry off by factor * 1e-8 (1 + max |M_ref|), the diagonal exact."""
    r = np.diag(np.arange(1.0, 10.0) / 10.0) + 0.01 * np.ones((9, 9))
    v = r[np.ix_(SWAP, SWAP)].copy()
    v[0, 1] += factor * 1e-8 * (1.0 + np.abs(r).max())
    got = ds.search_output_permutations("mass_matrix", [v], [r])
    assert got == ([SWAP] if found else [])


# -- the trajectory structure and the time shift ------------------------------------------------
def test_trajectory_structure_wraps_angles_only_and_measures_integers_as_floats():
    """x off by 4 (a length: not wrapped) and a1 off by 4 rad (wrapped to 4 - 2 pi)."""
    t = np.arange(5.0)
    Qref = np.zeros((5, 9), dtype=int)
    Q = Qref.copy()
    Q[2:, 3] = 4
    Q[3:, 5] = 4
    det, _ = ds.trajectory_structure(t, Q, Qref, 0.5)
    assert det["states_off"] == [ref.COORDINATES[3], ref.COORDINATES[5]]
    assert det["states"][ref.COORDINATES[3]]["max_error"] == 4.0
    assert det["states"][ref.COORDINATES[3]]["first_above_s"] == 2.0
    assert det["states"][ref.COORDINATES[5]]["max_error"] == pytest.approx(2 * math.pi - 4,
                                                                          rel=1e-14)


def test_time_shift_search_window_is_ten_samples():
    """A delay of 11.4 samples is outside the default window: the fit stays within one
    sample of its edge; with a window of 12 it is recovered."""
    t = np.linspace(0.0, 9.9, 100)
    dt = t[1] - t[0]

    def traj(tt):
        Q = np.zeros((len(tt), 9))
        Q[:, 3] = np.sin(0.7 * tt) + 0.1 * tt ** 2
        return Q

    Qref = traj(t)
    Q = traj(t + 11.4 * dt)

    def rms(a, b):
        return float(np.sqrt(np.mean((a - b) ** 2)))

    delta, _ = ds.fit_time_shift(t, Q, Qref, rms)
    assert delta <= 11.0 * dt + 1e-9
    delta, err = ds.fit_time_shift(t, Q, Qref, rms, max_shift_samples=12)
    assert delta == pytest.approx(11.4 * dt, rel=1e-4) and err < 1e-4
