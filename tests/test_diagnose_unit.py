"""crossval/grading/diagnose.py on a robot other than the paper one, and the rules of
``diagnose_matrices`` / ``diagnose_trajectory`` with stand-in hypotheses and measures.

Each planted mistake below is written from its description (the module docstring and TEXT)
with crossval.lagrangian and the conventions of crossval.foundations, for the robot OTHER; the
oracle must name it for that robot (a hypothesis evaluated for the paper robot would not match).
The rule tests give ``diagnose_matrices`` a measure and hypotheses whose every residual is known
by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.families.matrices import oracle as mo
from crossval.foundations import conventions as cv
from crossval.foundations.params import RobotParams
from crossval.grading import diagnose
from crossval.grading import diagnose_search as ds
from crossval.grading import reference as ref

OTHER = RobotParams("other_robot", R=1.3, M=0.8, m=0.4, r_m=0.5, r_p=0.6, g=7.5)
QUICK = ref.configurations(quick=True)
DEG = np.ones(9)
DEG[[0, 1, 2, 5, 6, 7, 8]] = math.pi / 180.0
SWAP = [0, 1, 2, 4, 3, 5, 6, 7, 8]
TRANS = [3, 4, 0, 1, 2, 5, 6, 7, 8]
PEND = [5, 6, 7, 8, 0, 1, 2, 3, 4]
P = OTHER


def _bias(q, qd, variant="corrected"):
    return L.coriolis(q, qd, P, variant) + L.gravity(q, P)


def _mw(q):
    """M with the free body's mass matrix mapped by E_W (world omega) where E_B belongs."""
    return ref.mass_matrix_world_omega(q, P)


def _signed(fn_kind, perm, signs=None):
    """The value of a model in coordinates q_sub with q_paper[perm[k]] = s_k q_sub[k]."""
    T = np.zeros((9, 9))
    for k, j in enumerate(perm):
        T[j, k] = 1.0 if signs is None else signs[k]
    return {"mass_matrix": lambda q, qd: T.T @ L.mass_matrix(T @ q, P) @ T,
            "gravity": lambda q, qd: T.T @ L.gravity(T @ q, P),
            "bias": lambda q, qd: T.T @ _bias(T @ q, T @ qd)}[fn_kind]


def _T(rep, q):
    """qd -> the free body's [v, omega, a_d] (10) in representation rep: W_v, B_omega for a
    free joint; W_omega for "mixed"; B_v for "body"."""
    T = np.zeros((10, 9))
    T[0, 3] = T[1, 4] = 1.0
    Rwb = cv.euler_zxz_to_matrix(*q[:3])
    T[3:6, 0:3] = (cv.euler_rates_to_world_omega_matrix(q[0], q[1]) if rep == "mixed"
                   else cv.euler_rates_to_body_omega_matrix(q[1], q[2]))
    if rep == "body":
        T[0:3] = Rwb.T @ T[0:3]
    T[6:, 5:] = np.eye(4)
    return T


def _M_in(rep, q):
    """The free body's M in representation rep from the free joint's: D^T M D."""
    D = np.eye(10)
    Rwb = cv.euler_zxz_to_matrix(*q[:3])
    if rep == "mixed":
        D[3:6, 3:6] = Rwb.T
    if rep == "body":
        D[0:3, 0:3] = Rwb
    return D.T @ ref.free_mass_matrix(q, P) @ D


def _rep_mass(lib, mapped):
    return lambda q: _T(mapped, q).T @ _M_in(lib, q) @ _T(mapped, q)


def _no_tdot_bias(rep):
    def b(q, qd, h=1e-6):
        Tdot_qd = (_T(rep, q + h * qd) - _T(rep, q - h * qd)) @ qd / (2 * h)
        return _bias(q, qd) - _T(rep, q).T @ _M_in(rep, q) @ Tdot_qd
    return b


def _zyx_map(q):
    """q read as z-y-x angles: the paper coordinates and the Jacobian d q_paper / d q."""
    qp = np.array(q, dtype=float)
    qp[:3] = cv.euler_to_zxz("zyx", *q[:3])
    J = np.eye(9)
    J[:3, :3] = np.linalg.solve(cv.euler_rates_to_body_omega_matrix(qp[1], qp[2]),
                                cv.euler_rates_to_body_omega_matrix_axes("zyx", *q[:3]))
    return qp, J


# (expected name, extras that must be there, kind, the planted model's value (q, qd) -> value)
PLANTED = [
    ("degrees", {}, "mass_matrix", lambda q, qd: L.mass_matrix(DEG * q, P)),
    ("degrees", {}, "bias", lambda q, qd: _bias(DEG * q, DEG * qd)),
    ("degrees", {}, "gravity", lambda q, qd: L.gravity(DEG * q, P)),
    ("degrees", {}, "energy", lambda q, qd: L.energy(DEG * q, DEG * qd, P)),
    ("degrees", {}, "constraint", lambda q, qd: L.constraint_matrix(DEG * q, P)),
    ("omega_frame", {}, "mass_matrix", lambda q, qd: _mw(q)),
    ("omega_frame", {}, "energy", lambda q, qd: 0.5 * qd @ _mw(q) @ qd + L.potential_energy(q, P)),
    ("omega_frame", {}, "bias", lambda q, qd: ref.numeric_coriolis(_mw, q, qd) + L.gravity(q, P)),
    ("omega_frame", {}, "constraint",
     lambda q, qd: ref.constraint_world_to_body(q, L.constraint_matrix(q, P))),
    ("xy_swap", {}, "bias", lambda q, qd: _bias(q[SWAP], qd[SWAP])[SWAP]),
    ("rolling_sign", {}, "constraint",
     lambda q, qd: L.constraint_matrix(q, P) * np.r_[-np.ones(3), np.ones(6)]),
    ("paper_literal", {}, "mass_matrix", lambda q, qd: L.mass_matrix(q, P, "paper_literal")),
    ("paper_literal", {}, "bias", lambda q, qd: _bias(q, qd, "paper_literal")),
    ("paper_literal", {}, "energy", lambda q, qd: L.energy(q, qd, P, "paper_literal")),
    ("block_layout", {}, "bias", lambda q, qd: _bias(q, qd)[TRANS]),
    ("block_layout", {}, "gravity", lambda q, qd: L.gravity(q, P)[PEND]),
    ("block_layout", {}, "constraint", lambda q, qd: L.constraint_matrix(q, P)[:, TRANS]),
    ("gravity_sign", {}, "gravity", lambda q, qd: -L.gravity(q, P)),
    ("gravity_sign", {}, "bias", lambda q, qd: L.coriolis(q, qd, P) - L.gravity(q, P)),
    ("gravity_sign", {}, "energy",
     lambda q, qd: L.kinetic_energy(q, qd, P) - L.potential_energy(q, P)),
    ("gravity_missing_from_bias", {}, "bias", lambda q, qd: L.coriolis(q, qd, P)),
    ("gravity_counted_twice", {}, "bias", lambda q, qd: L.coriolis(q, qd, P) + 2 * L.gravity(q, P)),
    ("axis_sign", {"axis": "a2", "index": 6}, "mass_matrix",
     _signed("mass_matrix", range(9), [1, 1, 1, 1, 1, 1, -1, 1, 1])),
    ("pendulums_permuted", {"permutation": [0, 1, 2, 3, 4, 6, 5, 7, 8],
                            "pendulum_order": [2, 1, 3, 4]}, "gravity",
     _signed("gravity", [0, 1, 2, 3, 4, 6, 5, 7, 8])),
    ("permuted_coordinates", {"permutation": TRANS, "order": [ref.COORDINATES[j] for j in TRANS]},
     "mass_matrix", _signed("mass_matrix", TRANS)),
    ("permuted_coordinates", {"permutation": [2, 0, 1, 4, 3, 8, 5, 6, 7]}, "mass_matrix",
     _signed("mass_matrix", [2, 0, 1, 4, 3, 8, 5, 6, 7])),
    ("block_layout", {"permutation": [2, 0, 1, 4, 3, 8, 5, 6, 7]}, "mass_matrix",
     lambda q, qd: L.mass_matrix(q, P)[np.ix_([2, 0, 1, 4, 3, 8, 5, 6, 7],
                                              [2, 0, 1, 4, 3, 8, 5, 6, 7])]),
    ("block_layout", {"permutation": [1, 0, 2, 3, 4, 5, 6, 7, 8]}, "bias",
     lambda q, qd: _bias(q, qd)[[1, 0, 2, 3, 4, 5, 6, 7, 8]]),
    ("block_layout", {"permutation": [0, 1, 3, 2, 4, 5, 6, 7, 8]}, "gravity",
     lambda q, qd: L.gravity(q, P)[[0, 1, 3, 2, 4, 5, 6, 7, 8]]),
    ("euler_convention", {"sequence": "zyx"}, "mass_matrix",
     lambda q, qd: (lambda qp, J: J.T @ L.mass_matrix(qp, P) @ J)(*_zyx_map(q))),
    ("velocity_representation", {"library": "body", "mapped_as": "mixed"}, "mass_matrix",
     lambda q, qd: _rep_mass("body", "mixed")(q)),
    ("velocity_representation", {"library": "mixed", "mapped_as": "body"}, "energy",
     lambda q, qd: 0.5 * qd @ _rep_mass("mixed", "body")(q) @ qd + L.potential_energy(q, P)),
    ("velocity_representation", {"library": "free_joint", "mapped_as": "body"}, "bias",
     lambda q, qd: ref.numeric_coriolis(_rep_mass("free_joint", "body"), q, qd)
     + L.gravity(q, P)),
    ("velocity_map_derivative", {"representation": "body"}, "bias", _no_tdot_bias("body")),
    ("wrong_parameter", {"parameter": "R", "fitted": 1.5, "reference": 1.3}, "constraint",
     lambda q, qd: L.constraint_matrix(q, RobotParams("r", R=1.5, M=0.8, m=0.4, r_m=0.5,
                                                          r_p=0.6, g=7.5))),
]


def _configs(fn):
    out = []
    for c in QUICK:
        try:
            fn(np.array(c.q), np.array(c.qd))
            out.append(c)
        except Exception:  # a z-y-x reader at its own gimbal lock
            pass
    return out


@pytest.mark.parametrize("name,extras,kind,fn", PLANTED,
                         ids=[f"{p[0]}-{p[2]}-{i}" for i, p in enumerate(PLANTED)])
def test_a_planted_mistake_on_another_robot_is_named(name, extras, kind, fn):
    cfg = _configs(fn)
    values = [fn(np.array(c.q), np.array(c.qd)) for c in cfg]
    chk = mo.matrix_check(kind, values, cfg, params=OTHER)
    assert chk.status == "fail"
    got = chk.details["diagnoses"]
    assert got and got[0]["name"] == name, chk.diagnosis
    for k, want in extras.items():
        if isinstance(want, float):
            assert got[0][k] == pytest.approx(want, rel=1e-6), k
        else:
            assert got[0][k] == want, (k, got[0])


@pytest.mark.parametrize("kind,fn", [
    ("bias", lambda q, qd: _bias(q, qd)[TRANS]),
    ("gravity", lambda q, qd: L.gravity(q, P)[PEND]),
    ("mass_matrix", lambda q, qd: L.mass_matrix(q, P)[np.ix_(PEND, PEND)])])
def test_the_two_documented_block_layouts_are_named_by_the_listed_hypothesis(kind, fn):
    """Translation first and pendulums first are listed hypotheses: named as such (no searched
    permutation in the entry; the search's same order is not named again)."""
    values = [fn(np.array(c.q), np.array(c.qd)) for c in QUICK]
    (d,) = mo.matrix_check(kind, values, QUICK, params=OTHER).details["diagnoses"]
    assert d["name"] == "block_layout" and set(d) == {"name", "text", "residual"}


def test_the_mixed_bias_without_its_map_derivative_is_the_free_joints_equivalent():
    """T^T M Tdot qd is the same for [W_v, B_omega] and [W_v, W_omega] (to 4e-11 here): the
    mixed one is listed under the free joint's."""
    fn = _no_tdot_bias("mixed")
    values = [fn(np.array(c.q), np.array(c.qd)) for c in QUICK]
    (d,) = mo.matrix_check("bias", values, QUICK, params=OTHER).details["diagnoses"]
    assert (d["name"], d["representation"]) == ("velocity_map_derivative", "free_joint")
    (e,) = d["equivalent"]
    assert (e["name"], e["representation"]) == ("velocity_map_derivative", "mixed")
    assert e["residual"] < 1e-12


def test_the_texts_name_what_was_found():
    texts = {h.name + str(h.extras.get("sequence", "")): h.text
             for h in diagnose.extra_hypotheses(OTHER)}
    assert "q[0:3] read as z-y-x angles" in texts["euler_conventionzyx"]
    assert "euler_to_zxz('zyx', ...)" in texts["euler_conventionzyx"]
    name, text, extras = diagnose.permutation_text([0, 1, 2, 4, 3, 5, 6, 7, 8])
    assert (name, text, extras) == ("xy_swap", diagnose.TEXT["xy_swap"],
                                    {"permutation": [0, 1, 2, 4, 3, 5, 6, 7, 8]})
    name, text, extras = diagnose.permutation_text([0, 1, 2, 3, 4, 6, 5, 7, 8])
    assert name == "pendulums_permuted"
    assert text == ("pendulums permuted (in and out): pendulums in the order a2, a1, a3, a4 "
                    "(submission slot a1..a4 holds these); number the pendulums as the paper "
                    "does (Eq. 4-5)")
    name, text, extras = diagnose.permutation_text([1, 0, 2, 3, 4, 5, 6, 7, 8])
    assert text == ("permuted coordinates (in and out): coordinates ordered [theta, phi, psi, "
                    "x, y, a1, a2, a3, a4]; read and return paper order [phi, theta, psi, x, y, "
                    "a1..a4]")
    assert extras["order"] == ["theta", "phi", "psi", "x", "y", "a1", "a2", "a3", "a4"]


def test_the_output_orders_of_the_search_have_their_texts():
    h = diagnose._output_perm_hypothesis(TRANS, OTHER)
    assert h.text == diagnose.TEXT["translation_first"]
    assert diagnose._output_perm_hypothesis(PEND, OTHER).text == diagnose.TEXT["pendulums_first"]
    perm = [2, 0, 1, 4, 3, 8, 5, 6, 7]
    h = diagnose._output_perm_hypothesis(perm, OTHER)
    assert h.text == ("block layout: rows/columns ordered [psi, phi, theta, y, x, a4, a1, a2, "
                      "a3] (inputs read in paper order); return paper order [phi, theta, psi, "
                      "x, y, a1..a4]")
    assert h.extras == {"permutation": perm, "order": [ref.COORDINATES[j] for j in perm]}
    q, qd = np.array(QUICK[3].q), np.array(QUICK[3].qd)
    assert np.allclose(h.bias(q, qd), _bias(q, qd)[perm], rtol=0, atol=1e-12)
    assert np.allclose(h.gravity(q), L.gravity(q, P)[perm], rtol=0, atol=1e-12)
    assert np.allclose(h.mass_matrix(q), L.mass_matrix(q, P)[np.ix_(perm, perm)], atol=1e-12)


def test_the_bound_lagrangian_passes_the_variant_and_the_robot():
    b = diagnose._BoundLagrangian(OTHER)
    q, qd = np.array(QUICK[2].q), np.array(QUICK[2].qd)
    assert np.array_equal(b.coriolis(q, qd, "paper_literal"),
                          L.coriolis(q, qd, OTHER, "paper_literal"))
    assert np.array_equal(b.constraint_matrix(q), L.constraint_matrix(q, OTHER))
    assert np.array_equal(b.gravity(q), L.gravity(q, OTHER))


def test_each_representation_pair_has_its_hypothesis_except_the_omega_frame_one():
    pairs = [(h.extras["library"], h.extras["mapped_as"])
             for h in diagnose.representation_hypotheses(OTHER)
             if h.name == "velocity_representation"]
    assert sorted(pairs) == sorted([("free_joint", "body"), ("mixed", "free_joint"),
                                    ("mixed", "body"), ("body", "free_joint"),
                                    ("body", "mixed")])
    # distinct texts (test() names one hypothesis per text) naming both representations
    texts = {}
    for h in diagnose.representation_hypotheses(OTHER):
        texts.setdefault(h.text, []).append(h)
        if h.name == "velocity_representation":
            lib, mapped = h.extras["library"], h.extras["mapped_as"]
            assert h.text.startswith("velocity representation: the matrices match a floating "
                                     f"base in {diagnose.REPRESENTATIONS[lib]} mapped")
            assert f"as if it were {diagnose.REPRESENTATIONS[mapped]};" in h.text
            assert "docs/conventions.md" in h.text
    assert all(len(hs) == 1 for hs in texts.values())


def test_the_velocity_maps_match_their_definitions():
    q = np.array(QUICK[4].q)
    for rep in ("free_joint", "mixed", "body"):
        assert np.allclose(diagnose.velocity_map_in(rep, q)[:, :9], _T(rep, q), atol=1e-14), rep
        assert np.allclose(diagnose.free_mass_matrix_in(rep, q, OTHER), _M_in(rep, q),
                           atol=1e-12), rep


# -- diagnose_matrices: its rules, with a hand-made measure and stand-in hypotheses ----------------
class _C:
    def __init__(self, k):
        self.q, self.qd, self.name = np.full(9, 0.1 * k), np.zeros(9), f"c{k}"


CFG = [_C(k) for k in range(10)]
DATA = [float(k) for k in range(10)]


def _mean(cs, vs, rs):
    return float(np.mean([abs(float(v) - float(r)) for v, r in zip(vs, rs)]))


def _max(cs, vs, rs):
    return float(np.max([abs(float(v) - float(r)) for v, r in zip(vs, rs)]))


def _h(name, offsets, raise_at=()):
    """A hypothesis giving DATA + offsets[k] at configuration k; raising at raise_at."""
    def value(q, qd):
        k = int(round(q[0] / 0.1))
        if k in raise_at:
            raise ValueError("not defined here")
        return DATA[k] + offsets[k]
    return diagnose.Hypothesis(name, f"text of {name}", gravity=lambda q: value(q, None),
                               energy=value, extras={"tag": name})


def _run(kind, hyps, compare=_mean, bound=1.0):
    d = diagnose.diagnose_matrices(kind, DATA, CFG, 1e6, compare=compare, bound=bound,
                                   check_tol=1.0, hypotheses=hyps)
    return [e["name"] for e in d.diagnoses]


def test_a_miss_at_the_first_configuration_rules_a_hypothesis_out_except_for_energy(
        monkeypatch):
    """The mean of |error| is 0.3 (within the bound 1) but the first configuration is off by
    3: for a per-configuration quantity one miss is enough; energy (defined up to a constant)
    is judged over all configurations only."""
    monkeypatch.setattr(ds, "search_coordinate_permutations", lambda *a, **k: [])
    monkeypatch.setattr(ds, "search_output_permutations", lambda *a, **k: [])
    monkeypatch.setattr(diagnose, "_parameter_hypotheses", lambda *a: [])
    off_first = [3.0] + [0.0] * 9
    off_later = [0.0, 3.0] + [0.0] * 8
    assert _run("gravity", [_h("first", off_first)]) == []
    assert _run("gravity", [_h("later", off_later)]) == ["later"]
    assert _run("energy", [_h("first", off_first)]) == ["first"]
    assert _run("gravity", [_h("edge", [1.0] * 10)]) == ["edge"]  # within: <= the bound


def test_a_hypothesis_must_be_defined_on_half_the_configurations(monkeypatch):
    monkeypatch.setattr(diagnose, "_parameter_hypotheses", lambda *a: [])
    zero = [0.0] * 10
    assert _run("energy", [_h("h0", zero, raise_at=(0,))]) == ["h0"]  # skipped, not stopped
    assert _run("energy", [_h("h5", zero, raise_at=(1, 3, 5, 7, 9))]) == ["h5"]
    assert _run("energy", [_h("h6", zero, raise_at=(1, 2, 3, 5, 7, 9))]) == []
    assert _run("energy", [_h("h4", zero, raise_at=(0, 1, 2, 3, 5, 7))]) == []


def test_given_hypotheses_replace_the_listed_and_extra_ones():
    d = diagnose.diagnose_matrices("energy", DATA, CFG, 1e6, compare=_max, bound=1.0,
                                   check_tol=1.0, hypotheses=[_h("mine", [0.5] * 10)])
    assert [e["name"] for e in d.diagnoses] == ["mine"]
    assert d.diagnoses[0] == {"name": "mine", "text": "text of mine", "residual": 0.5,
                              "tag": "mine"}


def _extras_only(monkeypatch, hyps):
    monkeypatch.setattr(diagnose, "matrix_hypotheses", lambda params: [])
    monkeypatch.setattr(diagnose, "representation_hypotheses", lambda params: [])
    monkeypatch.setattr(diagnose, "extra_hypotheses", lambda params: hyps)
    monkeypatch.setattr(diagnose, "_parameter_hypotheses", lambda *a: [])
    return diagnose.diagnose_matrices("energy", DATA, CFG, 1e6, compare=_max, bound=1.0,
                                      check_tol=1.0)


def test_an_extra_hypothesis_with_the_same_values_is_listed_as_equivalent(monkeypatch):
    """+0.5 and -0.5: each within the bound 1 of the data and exactly 1 from each other, so the
    second is the first's equivalent; +0.9 and -0.9 are 1.8 apart: both named."""
    d = _extras_only(monkeypatch, [_h("up", [0.5] * 10), _h("down", [-0.5] * 10)])
    assert d.diagnoses == [{"name": "up", "text": "text of up", "residual": 0.5, "tag": "up",
                            "equivalent": [{"name": "down", "residual": 0.5, "tag": "down"}]}]
    d = _extras_only(monkeypatch, [_h("up", [0.9] * 10), _h("down", [-0.9] * 10)])
    assert [e["name"] for e in d.diagnoses] == ["up", "down"]
    assert "equivalent" not in d.diagnoses[0]


def test_an_error_structure_that_cannot_be_analysed_says_so(monkeypatch):
    def boom(*a):
        raise ValueError("x" * 300)
    monkeypatch.setattr(ds, "error_structure", boom)
    d = diagnose.diagnose_matrices("energy", DATA, CFG, 1e6, compare=_max, bound=1.0,
                                   check_tol=1.0, hypotheses=[])
    assert str(d) == "no recognised pattern; error structure: not analysed"
    assert d.error_structure == {"error": ("ValueError: " + "x" * 300)[:200]}
    assert len(d.error_structure["error"]) == 200


def test_the_error_structure_of_a_bias_is_against_the_robots_own_bias():
    """One bias entry off on OTHER: the structure names that entry alone (the reference bias
    needs qd, and is the robot's)."""
    values = []
    for c in QUICK:
        b = _bias(np.array(c.q), np.array(c.qd))
        b[6] += 0.3
        values.append(b)
    chk = mo.matrix_check("bias", values, QUICK, params=OTHER)
    assert chk.details["diagnoses"] == []
    assert chk.details["error_structure"]["entries_off"] == [6]


def test_a_gravity_fitted_at_zero_is_not_named():
    """G = 0 everywhere: the least-squares g (unbounded) is exactly 0, not a robot's gravity;
    ``wrong_parameter`` never names g there."""
    values = [np.zeros(9) for _ in QUICK]
    assert ds.fit_parameter("gravity", values, QUICK, OTHER, "g") == 0.0
    chk = mo.matrix_check("gravity", values, QUICK, params=OTHER)
    assert "g" not in [d.get("parameter") for d in chk.details["diagnoses"]]


def test_a_wrong_g_is_named_with_every_parameter_it_is_also():
    """G = m g r_p f(orientation) (r_m drops out: the motor axes sum to zero, so it is not
    fitted): g = 9 for 7.5 is also m = 0.48 or r_p = 0.72, each ratio 1.2."""
    g9 = RobotParams("g9", R=1.3, M=0.8, m=0.4, r_m=0.5, r_p=0.6, g=9.0)
    chk = mo.matrix_check("gravity", [L.gravity(np.array(c.q), g9) for c in QUICK], QUICK,
                          params=OTHER)
    got = {d["parameter"]: d for d in chk.details["diagnoses"]}
    assert list(got) == ["m", "r_p", "g"]
    assert got["g"]["fitted"] == pytest.approx(9.0, rel=1e-12) and got["g"]["reference"] == 7.5
    assert got["g"]["text"] == ("wrong parameter: g = 9 explains the data (the reference has "
                                "g = 7.5, ratio 1.2)")
    assert got["m"]["fitted"] == pytest.approx(0.48, rel=1e-12)


def test_a_parameter_fitted_where_the_reference_has_zero_has_an_infinite_ratio():
    zero = RobotParams("zero", R=1.3, M=0.8, m=0.4, r_m=0.5, r_p=0.6, g=7.5, bob_inertia=0.0)
    bobs = RobotParams("bobs", R=1.3, M=0.8, m=0.4, r_m=0.5, r_p=0.6, g=7.5, bob_inertia=0.01)
    chk = mo.matrix_check("mass_matrix", [L.mass_matrix(np.array(c.q), bobs) for c in QUICK],
                          QUICK, params=zero)
    (d,) = chk.details["diagnoses"]
    assert (d["name"], d["parameter"], d["reference"]) == ("wrong_parameter", "bob_inertia", 0.0)
    assert d["text"] == ("wrong parameter: bob_inertia = 0.01 explains the data (the reference "
                         "has bob_inertia = 0, ratio inf)")


@pytest.mark.parametrize("name,fn", [
    ("permuted_coordinates", _signed("mass_matrix", [2, 0, 1, 4, 3, 8, 5, 6, 7])),
    ("block_layout", lambda q, qd: L.mass_matrix(q, P)[np.ix_([2, 0, 1, 4, 3, 8, 5, 6, 7],
                                                              [2, 0, 1, 4, 3, 8, 5, 6, 7])])])
def test_a_searched_order_is_found_within_the_bound_not_only_exactly(name, fn):
    """M off by a factor 1 + 3e-7 besides its order: within the diagnosis bound (1e-6), so the
    search (pruning at ten times the bound) must still find the order."""
    cfg = _configs(fn)
    values = [fn(np.array(c.q), np.array(c.qd)) * (1 + 3e-7) for c in cfg]
    (d,) = mo.matrix_check("mass_matrix", values, cfg, params=OTHER).details["diagnoses"]
    assert (d["name"], d["permutation"]) == (name, [2, 0, 1, 4, 3, 8, 5, 6, 7])
    assert d["residual"] == pytest.approx(3e-7, rel=1e-3)
    assert "equivalent_permutations" not in d  # the one order that fits


def test_a_tiny_wrong_parameter_is_still_fitted():
    """m off by 7e-10 (relative 1.75e-9, above the fit's 1e-9 relative no-change threshold;
    m < 1, so the threshold is relative to m itself)."""
    m2 = RobotParams("m2", R=1.3, M=0.8, m=0.4 + 7e-10, r_m=0.5, r_p=0.6, g=7.5)
    values = [L.gravity(np.array(c.q), m2) for c in QUICK]
    err, _, _ = mo.compare_values("gravity", QUICK, values,
                                  [L.gravity(np.array(c.q), OTHER) for c in QUICK], OTHER)
    d = diagnose.diagnose_matrices(
        "gravity", values, QUICK, err, params=OTHER, bound=1e-14, check_tol=1e-14,
        compare=lambda cs, vs, rs: mo.compare_values("gravity", cs, vs, rs, OTHER)[0])
    fitted = {e["parameter"]: e for e in d.diagnoses if e["name"] == "wrong_parameter"}
    assert "m" in fitted and fitted["m"]["fitted"] == pytest.approx(0.4 + 7e-10, abs=1e-13)
    assert fitted["m"]["reference"] == 0.4


# -- diagnose_trajectory: synthetic samples and a max-abs measure ------------------------------------
TT = np.arange(40) * 0.01


def _errors(Qa, Qb):
    return {"per_sample": np.max(np.abs(np.asarray(Qa) - np.asarray(Qb)), axis=1)}


def _qref(period=0.37, t=TT):
    """phi, theta, psi slowly varying (theta far from gimbal lock), x, y on a circle of radius 3
    with the period given, a1..a4 = 0, 0.5, 5, 10; at the times t."""
    w = 2 * np.pi / period
    Q = np.zeros((len(t), 9))
    Q[:, 0] = 0.3 + 0.1 * t
    Q[:, 1] = 1.0
    Q[:, 2] = 0.2 - 0.05 * t
    Q[:, 3], Q[:, 4] = 3 * np.sin(w * t), 3 * np.cos(w * t)
    Q[:, 5:9] = [0.0, 0.5, 5.0, 10.0]
    return Q


def _traj(Q, Qref, QD=None, *, lim=1e-6, err_ref=10.0, check_tol=None, params=OTHER,
          scenario="no_such_scenario"):
    return diagnose.diagnose_trajectory(scenario, TT, Q, QD, Qref, err_ref, errors=_errors,
                                        lim=lim, check_tol=check_tol, params=params)


def test_a_transform_found_stops_the_search():
    """x, y negated (rolling_sign) is also the reference half a period (5 samples) later: the
    transform is named and no time shift is fitted after it (phi, psi held constant, so the
    shift fits to 2e-8)."""
    Qref = _qref(period=0.1)
    Qref[:, [0, 2]] = [0.3, 0.2]
    Q = Qref.copy()
    Q[:, 3:5] *= -1.0
    d = _traj(Q, Qref)
    assert [e["name"] for e in d.diagnoses] == ["rolling_sign"]
    assert d.diagnoses[0]["text"] == diagnose.TEXT["rolling_sign"]


def test_a_time_shift_is_named_with_its_samples():
    d = _traj(_qref(t=TT + 0.03), _qref(), lim=1e-6)
    (e,) = d.diagnoses
    assert e["name"] == "time_shift" and e["shift_s"] == pytest.approx(0.03, abs=1e-7)
    assert str(d) == ("time shift: the samples match the reference at t + 0.03 s (off by a "
                      "constant 0.03 s; 3 samples)")


def test_a_time_shift_fit_that_fails_is_skipped(monkeypatch):
    def boom(*a, **k):
        raise ValueError("no fit")
    monkeypatch.setattr(ds, "fit_time_shift", boom)
    Qref = _qref()
    Q = Qref + 1.0
    d = _traj(Q, Qref)
    assert d.diagnoses == [] and str(d).startswith("no recognised pattern; error structure: ")


def test_a_pendulum_swap_within_the_bound_in_the_reference_is_not_named():
    """a1 and a2 differ by exactly the bound 0.5 in the reference: swapping them "does not show"
    there (the error must exceed the bound), so a file with them swapped is not named for it."""
    Qref = _qref()
    Q = Qref.copy()
    Q[:, [5, 6]] = Q[:, [6, 5]]
    d = _traj(Q, Qref, lim=0.5, err_ref=100.0)
    assert "pendulums_permuted" not in [e["name"] for e in d.diagnoses]
    Q = Qref.copy()
    Q[:, [7, 8]] = Q[:, [8, 7]]  # a3, a4: 5 apart
    d = _traj(Q, Qref, lim=0.5, err_ref=100.0)
    assert (d.diagnoses[0]["name"], d.diagnoses[0]["pendulum_order"]) == \
        ("pendulums_permuted", [1, 2, 4, 3])


def test_the_no_slip_signature_is_the_robots():
    """qd with xd, yd solving the rolling-sign rows of OTHER's A(q) (R = 1.3): the signature
    names rolling_sign; for the paper robot's R these samples would not fit."""
    rng = np.random.default_rng(5)
    Q = np.zeros((len(TT), 9))
    QD = np.zeros((len(TT), 9))
    for k in range(len(TT)):
        q = np.r_[rng.uniform(-1, 1), rng.uniform(0.5, 2.5), rng.uniform(-1, 1), 0, 0,
                  rng.uniform(-1, 1, 4)]
        qd = rng.uniform(-2, 2, 9)
        A = L.constraint_matrix(q, OTHER) * np.r_[-np.ones(3), np.ones(6)]
        others = [0, 1, 2, 5, 6, 7, 8]
        qd[3:5] = np.linalg.solve(A[:, 3:5], -A[:, others] @ qd[others])
        Q[k], QD[k] = q, qd
    d = _traj(Q, Q + 5.0, QD)
    (e,) = d.diagnoses
    assert e["name"] == "rolling_sign" and e["residual"] < 1e-12
    assert e["text"].startswith(diagnose.TEXT["rolling_sign"] + " (relative no-slip residual ")


@pytest.fixture(scope="module")
def literal_other():
    t = np.linspace(0.0, 0.1, 21)
    lit = L.simulate("paper_free", t_end=0.1, t_eval=t, params=OTHER, variant="paper_literal")
    cor = L.simulate("paper_free", t_end=0.1, t_eval=t, params=OTHER)
    return t, lit.q, cor.q


def test_the_paper_literal_trajectory_is_simulated_for_the_robot(literal_other):
    t, Q, Qref = literal_other
    err_ref = float(np.max(_errors(Q, Qref)["per_sample"]))
    assert err_ref > 1e-3
    d = diagnose.diagnose_trajectory("paper_free", t, Q, None, Qref, err_ref, errors=_errors,
                                     lim=1e-9, params=OTHER)
    assert [(e["name"], e["text"]) for e in d.diagnoses] == \
        [("paper_literal", diagnose.TEXT["paper_literal"])]


@pytest.mark.parametrize("check_tol,err_ref,states", [
    (0.5, 1.0, ["a2"]),          # the tier's bound 0.5 > a thousandth of the error
    (None, 1.0, ["a2", "a3"]),   # no bound: a thousandth of the error, 1e-3
    (0.05, math.inf, ["a2", "a3"]),  # an infinite error: the bound alone
])
def test_the_states_off_are_those_above_the_larger_of_bound_and_error(check_tol, err_ref,
                                                                       states):
    Qref = _qref()
    Q = Qref.copy()
    Q[:, 6] += 1.0
    Q[:, 7] += 0.1
    d = _traj(Q, Qref, err_ref=err_ref, check_tol=check_tol)
    assert d.diagnoses == [] and d.error_structure["states_off"] == states


def test_a_trajectory_structure_that_cannot_be_analysed_says_so(monkeypatch):
    def boom(*a):
        raise ValueError("y" * 300)
    monkeypatch.setattr(ds, "trajectory_structure", boom)
    Qref = _qref()
    d = _traj(Qref + 1.0, Qref)
    assert str(d) == "no recognised pattern; error structure: not analysed"
    assert d.error_structure == {"error": ("ValueError: " + "y" * 300)[:200]}
