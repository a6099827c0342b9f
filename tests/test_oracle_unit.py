"""Fast unit tests of the reference oracle's comparison, file-reading and diagnosis code
(crossval/oracle/checks.py, files.py, the oracle parts crossval/families/matrices/oracle.py and
crossval/families/scenarios/oracle.py, diagnose.py, bounds.py, schema.py).

These are the fast test selection for mutation testing: every comparison, index, bound and
message in those modules is pinned by a test here, mostly with small hand-built inputs
(synthetic trajectories whose errors are exact, a few configurations, short horizons). The slow
end-to-end runs (plugin, whole fakes, export) stay in tests/test_oracle.py.
"""

from __future__ import annotations

import functools
import importlib
import json
import locale
import math
import time
from decimal import Decimal
from fractions import Fraction
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from crossval import lagrangian as L
from crossval.checks.tolerances import TOLERANCES, Tolerance
from crossval.errors import CrossvalError, DataFileError, ParameterError
from crossval.families.common.measures import rowspace_distance
from crossval.families.derivatives.oracle import DERIVATIVE_CHECKS
from crossval.families.known.oracle import KNOWN_CHECKS
from crossval.families.matrices import oracle as matrices_oracle
from crossval.families.scenarios import oracle as scenarios_oracle
from crossval.foundations.conventions import euler_zxz_to_matrix
from crossval.foundations.params import PAPER, PRESETS
from crossval.grading import bounds, diagnose, verdict
from crossval.grading import reference as ref
from crossval.grading.schema import SCHEMA
from crossval.oracle import checks, files
from crossval.oracle.checks import OracleCheck, Report
from tests import oracle_fakes as fakes

export_mod = importlib.import_module("crossval.oracle.export")

COORDS = ("phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4")
KINDS = ("mass_matrix", "bias", "gravity", "energy", "constraint")
METHOD = {"mass_matrix": "mass_matrix", "bias": "bias", "gravity": "gravity", "energy": "energy",
          "constraint": "constraint_matrix"}
#: three configurations: the rest pose, a symmetric pendulum set, a random one
CFG3 = (ref.CONFIGURATIONS[0], ref.CONFIGURATIONS[2], ref.CONFIGURATIONS[6])
SCALE_G = PAPER.m * PAPER.g * PAPER.r_p  # gravity's offset: 0.25 * 9.81 * sqrt(2/3)
SCALE_E = (PAPER.M + 4 * PAPER.m) * PAPER.g * PAPER.R  # energy scale (M + 4m) g R = 19.62
TRAJ_LABEL = {i: ("orientation (phi, theta, psi)" if i < 3 else "contact path (x, y)" if i < 5
                  else f"pendulum angle a{i - 4}") for i in range(9)}
PENDULUMS_FIRST = [5, 6, 7, 8, 0, 1, 2, 3, 4]
TRANSLATION_FIRST = [3, 4, 0, 1, 2, 5, 6, 7, 8]


def _label(c) -> str:
    return f"config {c.name!r} ({c.note})"


def _reference(kind, c):
    return {"mass_matrix": lambda: L.mass_matrix(c.q),
            "bias": lambda: L.coriolis(c.q, c.qd) + L.gravity(c.q),
            "gravity": lambda: L.gravity(c.q),
            "energy": lambda: L.energy(c.q, c.qd),
            "constraint": lambda: L.constraint_matrix(c.q)}[kind]()


def _values(impl, kind, configs=CFG3):
    fn = getattr(impl, METHOD[kind])
    return [fn(c.q, c.qd) if kind in ("bias", "energy") else fn(c.q) for c in configs]


def _synthetic(n: int = 6):
    """A reference trajectory whose errors are exact: q = [0, pi/2, 0, ..., 0], rates 0."""
    q = np.zeros((n, 9))
    q[:, 1] = math.pi / 2
    return SimpleNamespace(t=ref.grid(n), q=q, qd=np.zeros((n, 9)), energy=np.zeros(n),
                           work=np.zeros(n), normal_force=np.full(n, 19.62))


def _fixed_tolerance(monkeypatch, value):
    """Every bound the matrix checks' tolerance() gives is `value` (their bound() is left
    alone)."""
    monkeypatch.setattr(matrices_oracle, "tolerance",
                        lambda name: Tolerance(name, "*", value, "test"))


# == bounds.py ==================================================================================
def test_bounds_are_the_oracle_entries_of_the_one_table():
    names = sorted(t.quantity for t in bounds.ORACLE_TOLERANCES)
    assert names == sorted(["oracle_mass_matrix", "oracle_bias", "oracle_gravity",
                            "oracle_energy", "oracle_constraint", "oracle_tier_exact",
                            "oracle_tier_tight_contact", "oracle_tier_contact",
                            "oracle_tier_qualitative", "oracle_export_accelerations",
                            "oracle_diagnosis", "oracle_diagnosis_trajectory"])
    t = bounds.tolerance("oracle_tier_exact")
    assert t is TOLERANCES[("oracle_tier_exact", "*", "*")]
    assert (t.quantity, t.engine, t.case, t.bound) == ("oracle_tier_exact", "*", "*", 1e-7)
    assert [bounds.bound(f"oracle_tier_{n}") for n in ("tight_contact", "contact",
                                                        "qualitative")] == [1e-5, 1e-3, 1e-1]
    assert bounds.bound("oracle_mass_matrix") == 1e-10
    assert bounds.bound("oracle_diagnosis") == 1e-6
    assert bounds.bound("oracle_diagnosis_trajectory") == 1e-3
    with pytest.raises(KeyError):
        bounds.tolerance("no_such_bound")


# == schema.py ==================================================================================
class _StandInVerifier:
    """The export's verifier replaced by the Lagrangian itself (matrices only): the schema
    tests need the document, not Pinocchio, and a verified document carries the verifier's
    ``trajectory_state`` bound."""

    name = "pinocchio"
    capabilities = SimpleNamespace(exact_rolling=False)

    def __init__(self, params=None):
        self.params = params

    def mass_matrix(self, q):
        return L.mass_matrix(q)

    def bias(self, q, qd):
        return L.coriolis(q, qd) + L.gravity(q)

    def gravity(self, q):
        return L.gravity(q)


@pytest.fixture(scope="module")
def oracle_doc():
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(export_mod, "verifier_engine", _StandInVerifier)
        doc, _ = export_mod.build(quick=True, scenarios=("paper_free",), table1=False)
    doc = json.loads(json.dumps(doc))
    doc["scenarios"]["paper_free"]["rows"] = doc["scenarios"]["paper_free"]["rows"][:2]  # speed
    return doc


def test_unverified_export_records_no_verifier_bound():
    """build(verify=False) works (it looked up a 'trajectory_state' bound for engine '*', which
    has none) and says it is unverified instead of quoting a verifier's bound."""
    doc, _ = export_mod.build(quick=True, verify=False, scenarios=("free_slow",), table1=False)
    assert "trajectory_state" not in doc["tolerances"]
    assert doc["generator"]["source"].endswith("unverified")


@pytest.fixture
def no_diagnosis(monkeypatch):
    """Skip the (tested elsewhere, slower) diagnosis of failures."""
    monkeypatch.setattr(matrices_oracle, "diagnose_matrices", lambda *a: "")
    monkeypatch.setattr(scenarios_oracle, "diagnose_trajectory", lambda *a: "")


@functools.cache
def _validator():
    import jsonschema

    return jsonschema.Draft202012Validator(SCHEMA)


def _errors(doc):
    return list(_validator().iter_errors(doc))


def test_schema_is_valid_and_accepts_the_export(oracle_doc):
    import jsonschema

    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    assert _errors(oracle_doc) == []
    assert oracle_doc["table1"] is None  # null is allowed


def _set(path, value):
    def edit(doc):
        d = doc
        for k in path[:-1]:
            d = d[k]
        if value is _DELETE:
            del d[path[-1]]
        else:
            d[path[-1]] = value
    return edit


_DELETE = object()


@pytest.mark.parametrize("edit", [
    *[_set([k], _DELETE) for k in ("format", "data_version", "coordinates", "units", "params",
                                   "tolerances", "configurations", "scenarios", "table1")],
    _set(["format"], "other"),
    _set(["data_version"], 1),
    _set(["coordinates"], list(COORDS[:8])),
    _set(["configurations"], []),
    _set(["configurations", 0, "q"], [0.0] * 8),
    _set(["configurations", 0, "qd"], [0.0] * 10),
    _set(["configurations", 0, "M"], [[0.0] * 9] * 8),
    _set(["configurations", 0, "M"], [[0.0] * 8] * 9),
    _set(["configurations", 0, "bias"], ["x"] * 9),
    _set(["configurations", 0, "energy"], [1.0]),
    _set(["configurations", 0, "constraint_matrix"], [[0.0] * 9] * 3),
    _set(["configurations", 0, "constraint_matrix"], [[0.0] * 2] * 9),
    *[_set(["configurations", 0, k], _DELETE) for k in ("name", "note", "q", "qd", "M", "bias",
                                                       "gravity", "V", "energy",
                                                       "constraint_matrix")],
    _set(["tolerances", "oracle_bias", "reason"], _DELETE),
    _set(["tolerances", "oracle_bias", "bound"], "1e-10"),
    _set(["scenarios", "paper_free", "n_check"], 0),
    _set(["scenarios", "paper_free", "n_samples"], 1.5),
    _set(["scenarios", "paper_free", "tau"], [0.0] * 3),
    _set(["scenarios", "paper_free", "lift_off_time"], "never"),
    _set(["scenarios", "paper_free", "contact_safe"], 1),
    _set(["scenarios", "paper_free", "rows"], [["a"]]),
    _set(["scenarios", "paper_free", "csv"], _DELETE),
    _set(["table1"], "none"),
])
def test_schema_rejects(oracle_doc, edit):
    doc = json.loads(json.dumps(oracle_doc))
    edit(doc)
    assert _errors(doc)


def test_schema_allows_a_null_lift_off_and_a_table(oracle_doc):
    doc = json.loads(json.dumps(oracle_doc))
    doc["scenarios"]["paper_free"]["lift_off_time"] = None
    doc["table1"] = {"n_samples": 10, "seed": 1, "cells": [], "values": []}
    assert _errors(doc) == []


# == checks.py: small helpers ===================================================================
def test_check_message_and_dict():
    skip = OracleCheck("energy", "skip", note="the implementation has no energy()")
    assert skip.message == "SKIP energy: the implementation has no energy()"
    assert not skip.passed
    edge = OracleCheck("bias", "pass", 1e-10, 1e-10, "oracle_bias", "b[3] (x)", "config 'a' (n)")
    assert edge.passed
    assert edge.message == "PASS bias: b[3] (x) error 1e-10 <= 1e-10 (oracle_bias) at config 'a' (n)"
    fail = OracleCheck("trajectory:s", "fail", 0.002, 1e-4, "oracle_trajectory", "contact path (x, y)",
                       "t = 0.5 s", diagnosis="D", note="N", details={"k": 1})
    assert not fail.passed
    assert fail.message == ("FAIL trajectory:s: contact path (x, y) error 0.002 > 1e-04 "
                            "(oracle_trajectory) at t = 0.5 s; N; likely cause: D")
    d = fail.as_dict()
    assert d["message"] == fail.message
    assert (d["name"], d["status"], d["value"], d["details"]) == ("trajectory:s", "fail", 0.002,
                                                                  {"k": 1})


def test_report_pass_fail_lookup_and_text():
    a = OracleCheck("a", "pass", 0.0, 1.0, "t", "q", "w")
    b = OracleCheck("b", "skip", note="n")
    c = OracleCheck("c", "fail", 2.0, 1.0, "t", "q", "w")
    assert Report("x", [a, b]).passed
    assert Report("x", [a, b]).failed == []
    r = Report("x", [a, b, c])
    assert not r.passed and r.failed == [c]
    assert r["b"] is b and r["c"] is c
    with pytest.raises(KeyError) as exc:
        r["nope"]
    assert exc.value.args == ("nope",)
    assert str(r) == checks.format_report(r)


def test_format_report_exactly():
    r = Report("impl", [
        OracleCheck("mass_matrix", "pass", 1e-12, 1e-10, "oracle_mass_matrix", "M[0,0] (phi, phi)",
                    "config 'a' (n)"),
        OracleCheck("gravity", "pass", 1e-10, 1e-10, "oracle_gravity", "G[1] (theta)", "here"),
        OracleCheck("bias", "fail", 0.5, 1e-10, "oracle_bias", "b[3] (x)", "config 'b' (n)",
                    diagnosis="D", note="N",
                    details={"per_column_max_error": {"x": 0.5, "y": 0.25}}),
        OracleCheck("constraint", "fail", math.inf, 1e-10, "oracle_constraint", "constraint_matrix",
                    "config 'c' (n)", details={"per_column_max_error": {}}),
        OracleCheck("energy", "skip", note="no energy"),
        OracleCheck("trajectory:a", "pass", 0.0, 1e-4, "oracle_trajectory", "contact path (x, y)",
                    "t = 0 s"),
    ], quick=True)
    assert checks.format_report(r).split("\n") == [
        "crossval oracle v2: impl (quick): 3 passed, 2 failed, 1 skipped",
        "  PASS mass_matrix: worst M[0,0] (phi, phi) 1e-12 <= 1e-10 at config 'a' (n)",
        "  PASS gravity: worst G[1] (theta) 1e-10 <= 1e-10 at here",
        "  FAIL bias: worst b[3] (x) 0.5 > 1e-10 at config 'b' (n)",
        "       N",
        "       per-column max error: x 0.5, y 0.25",
        "       likely cause: D",
        "  FAIL constraint: worst constraint_matrix inf > 1e-10 at config 'c' (n)",
        "       likely cause: no recognised pattern",
        "  SKIP energy: no energy",
        "  PASS trajectory:a: worst contact path (x, y) 0 <= 1e-04 at t = 0 s",
    ]
    r.quick = False
    assert checks.format_report(r).split("\n")[0] == \
        "crossval oracle v2: impl: 3 passed, 2 failed, 1 skipped"


def test_small_helpers():
    assert matrices_oracle._coord_pair(3, 8) == "(x, a4)"
    assert matrices_oracle._coord_pair(0, 1) == "(phi, theta)"
    c = ref.CONFIGURATIONS[1]
    assert matrices_oracle._label(c) == "config 'paper_pose_at_rest' (rest pose PAPER_POSE at rest (bias = gravity))"
    assert verdict._failure_text(RuntimeError("  first line\nsecond line")) == "RuntimeError: first line"
    assert verdict._failure_text(ValueError()) == "ValueError: "
    long = verdict._failure_text(KeyError("k" * 400))
    assert len(long) == 300 and long.startswith("KeyError: 'kkk")
    assert matrices_oracle._energy_scale() == pytest.approx(19.62, rel=1e-15)
    proto = PRESETS["prototype"]  # R != 1
    assert matrices_oracle._energy_scale(proto) == pytest.approx(proto.total_mass * proto.g * proto.R,
                                                        rel=1e-15)
    spec = matrices_oracle._MatrixSpec("n", "m", "t", (2, 9))
    assert (spec.name, spec.method, spec.tol_name, spec.shape) == ("n", "m", "t", (2, 9))
    assert [(s.name, s.method, s.tol_name, s.shape) for s in matrices_oracle.SPECS.values()] == [
        ("mass_matrix", "mass_matrix", "oracle_mass_matrix", (9, 9)),
        ("bias", "bias", "oracle_bias", (9,)), ("gravity", "gravity", "oracle_gravity", (9,)),
        ("energy", "energy", "oracle_energy", ()),
        ("constraint", "constraint_matrix", "oracle_constraint", (2, 9))]


def test_check_names_missing_methods_and_unknown_check():
    matrix = ["mass_matrix", "bias", "gravity", "energy", "constraint"]
    every = matrix + [f"trajectory:{s}" for s in ref.SCENARIO_NAMES]
    assert checks.check_names() == every + list(KNOWN_CHECKS) + list(DERIVATIVE_CHECKS)
    assert checks.check_names(known=False, derivatives=False) == every
    assert checks.check_names(["paper_free"], known=False, derivatives=False) == \
        matrix + ["trajectory:paper_free"]
    assert checks.check_names([], known=False, derivatives=False) == matrix
    impl = SimpleNamespace(mass_matrix=3, gravity=lambda q: q)
    assert checks.missing_methods(impl) == ["mass_matrix", "bias"]
    assert checks.missing_methods(fakes.LagrangianImplementation()) == []
    with pytest.raises(KeyError) as exc:
        checks.run_check(impl, "nope")
    assert exc.value.args[0] == ("unknown oracle check 'nope'; known: "
                                 + ", ".join(every + list(KNOWN_CHECKS)
                                             + list(DERIVATIVE_CHECKS)))
    with pytest.raises(TypeError) as exc:
        checks.check(impl)
    assert str(exc.value) == ("SimpleNamespace is not a crossval.oracle.Implementation: "
                              "missing mass_matrix, bias")


def test_run_check_splits_the_scenario_at_the_first_colon():
    impl = SimpleNamespace(mass_matrix=None, bias=None, gravity=None)  # no simulate, no energy
    chk = checks.run_check(impl, "trajectory:paper_free:x")
    assert (chk.name, chk.status) == ("trajectory:paper_free:x", "skip")
    assert chk.note == "the implementation has no simulate()"
    chk = checks.run_check(impl, "energy")
    assert (chk.name, chk.status, chk.note) == ("energy", "skip", "the implementation has no energy()")


# == matrices/oracle.py: the matrix comparisons =================================================
def test_reference_value_of_every_kind():
    c = CFG3[2]
    for kind in KINDS:
        got = matrices_oracle.reference_value(kind, c.q, c.qd)
        assert np.array_equal(got, _reference(kind, c)), kind


def test_hyp_value_calls_with_the_right_arguments():
    h = diagnose.Hypothesis("n", "t", mass_matrix=lambda q: ("M", q), bias=lambda q, qd: ("b", q, qd),
                            gravity=lambda q: ("G", q), energy=lambda q, qd: ("E", q, qd),
                            constraint=lambda q: ("A", q))
    assert matrices_oracle._hyp_value(h, "mass_matrix", 1, 2) == ("M", 1)
    assert matrices_oracle._hyp_value(h, "bias", 1, 2) == ("b", 1, 2)
    assert matrices_oracle._hyp_value(h, "gravity", 1, 2) == ("G", 1)
    assert matrices_oracle._hyp_value(h, "energy", 1, 2) == ("E", 1, 2)
    assert matrices_oracle._hyp_value(h, "constraint", 1, 2) == ("A", 1)
    assert matrices_oracle._hyp_value(diagnose.Hypothesis("n", "t"), "bias", 1, 2) is None


def test_rowspace_distance():
    e = np.eye(9)
    A = np.array([2 * e[0], 3 * e[1] + 4 * e[2]])
    B = np.array([e[0], e[1]])
    assert rowspace_distance(A, B) == pytest.approx(0.8, rel=1e-12)  # sin of the angle
    assert rowspace_distance(B, A) == pytest.approx(0.8, rel=1e-12)
    mix = np.array([[1.0, 2.0], [-3.0, 0.5]]) @ A  # any invertible row combination
    assert rowspace_distance(mix, A) < 1e-15
    assert rowspace_distance(1e-12 * A, A) < 1e-15  # scale-free, tiny entries included
    assert rowspace_distance(np.array([e[0], 2 * e[0]]), B) == math.inf  # rank 1
    assert rowspace_distance(np.array([e[0], 1e-10 * e[1]]), B) == math.inf  # numerically
    assert rowspace_distance(B, np.array([e[0], 0 * e[1]])) == math.inf  # a zero row


def test_compare_energy_single_configuration_error_and_offset():
    refs = [1.0, -3.0, 2.0]
    values = [8.0, 4.0, 9.5]  # offset 7 everywhere, 0.5 more at configuration 2
    err, k, quantity = matrices_oracle.compare_values("energy", CFG3, values, refs)
    assert err == pytest.approx(0.5 / (SCALE_E + 3.0), rel=1e-12)
    assert (k, quantity) == (2, "energy (offset 7)")
    err, k, quantity = matrices_oracle.compare_values("energy", CFG3, [0.1234567] * 3, [0.0] * 3)
    assert (err, k, quantity) == (0.0, 0, "energy (offset 0.123457)")


@pytest.mark.parametrize("i", range(9))
def test_compare_mass_matrix_single_entry_single_configuration(i):
    refs = [L.mass_matrix(c.q) for c in CFG3]
    values = [r.copy() for r in refs]
    j = 8 - i
    values[1][i, j] += 1e-3
    err, k, quantity = matrices_oracle.compare_values("mass_matrix", CFG3, values, refs)
    assert err == pytest.approx(1e-3 / np.linalg.norm(refs[1]), rel=1e-9)
    assert (k, quantity) == (1, f"M[{i},{j}] ({COORDS[i]}, {COORDS[j]})")


@pytest.mark.parametrize("kind", ["bias", "gravity"])
@pytest.mark.parametrize("i", range(9))
def test_compare_vector_single_component_single_configuration(kind, i):
    refs = [_reference(kind, c) for c in CFG3]
    values = [list(r) for r in refs]  # lists are accepted
    values[2][i] += 1e-3
    err, k, quantity = matrices_oracle.compare_values(kind, CFG3, values, refs)
    r = refs[2]
    scale = (np.linalg.norm(r) + np.linalg.norm(L.gravity(CFG3[2].q)) if kind == "bias"
             else np.linalg.norm(r) + SCALE_G)
    assert err == pytest.approx(1e-3 / scale, rel=1e-9)
    assert (k, quantity) == (2, f"{'b' if kind == 'bias' else 'G'}[{i}] ({COORDS[i]})")


def test_compare_gravity_scale_where_gravity_vanishes():
    err, k, _ = matrices_oracle.compare_values("gravity", CFG3[:1], [np.full(9, 0.0) + np.eye(9)[5]],
                                      [np.zeros(9)])
    assert err == pytest.approx(1 / SCALE_G, rel=1e-12) and k == 0


def test_compare_constraint():
    refs = [L.constraint_matrix(c.q) for c in CFG3]
    values = [np.array([[2.0, 0.0], [1.0, -1.0]]) @ r for r in refs]  # row combinations
    err, k, quantity = matrices_oracle.compare_values("constraint", CFG3, values, refs)
    assert err < 1e-14 and quantity == "row space of A"
    values[1] = values[1].copy()
    values[1][0, 7] += 0.5
    err, k, _ = matrices_oracle.compare_values("constraint", CFG3, values, refs)
    assert k == 1 and err > 0.1


@pytest.mark.parametrize("kind", ["mass_matrix", "bias", "gravity", "energy"])
def test_compare_nan_never_passes(no_diagnosis, kind):
    refs = [_reference(kind, c) for c in CFG3]
    values = [np.array(r, dtype=float) for r in refs]
    values[1] = values[1] * np.nan
    err, k, _ = matrices_oracle.compare_values(kind, CFG3, values, refs)
    if kind == "energy":  # the median offset is NaN: every error is NaN, which never passes
        assert math.isnan(err) and k == 0
    else:
        assert err == math.inf and k == 1  # a NaN error counts as infinite
    chk = matrices_oracle.matrix_check(kind, values, CFG3)
    assert chk.status == "fail"
    values = [v * np.nan for v in values]  # all NaN
    assert matrices_oracle.matrix_check(kind, values, CFG3).status == "fail"



_DECIMAL = np.frompyfunc(lambda x: Decimal(repr(float(x))), 1, 1)


@pytest.mark.parametrize("kind", ["mass_matrix", "bias", "gravity", "constraint"])
def test_compare_values_converts_any_real_numbers_to_float(kind):
    """Values are taken as floats, for the error and for locating the worst entry: Decimal
    numbers (which do not mix with numpy floats) are compared like the floats they equal."""
    refs = [_reference(kind, c) for c in CFG3]
    floats = [np.array(r, dtype=float) for r in refs]
    floats[1][(2, 6) if kind == "mass_matrix" else (1, 6) if kind == "constraint" else 6] += 0.5
    decimals = [_DECIMAL(v) for v in floats]
    assert decimals[1].dtype == object and isinstance(decimals[1].flat[0], Decimal)
    got = matrices_oracle.compare_values(kind, CFG3, decimals, refs)
    assert got == matrices_oracle.compare_values(kind, CFG3, floats, refs)
    assert got[1] == 1 and got[0] > 1e-3
    assert got[2] == {"mass_matrix": "M[2,6] (psi, a2)", "bias": "b[6] (a2)",
                      "gravity": "G[6] (a2)", "constraint": "row space of A"}[kind]


def test_compare_energy_rejects_complex_values():
    """An energy is a real number: complex values are refused, not cut to their real part."""
    refs = [L.energy(c.q, c.qd) for c in CFG3]
    with pytest.raises(TypeError, match="not 'complex'"):
        matrices_oracle.compare_values("energy", CFG3, [complex(r + 1.0) for r in refs], refs)


# == matrices/oracle.py: matrix_check / run_matrix_check ========================================
@pytest.mark.parametrize("i", range(9))
def test_matrix_check_each_coordinate_of_each_matrix_fails(no_diagnosis, i):
    """A submission wrong in one coordinate only, at one configuration only, fails."""
    for kind, delta in (("mass_matrix", 1e-7), ("bias", 1e-7), ("gravity", 1e-7),
                        ("constraint", 1e-6)):
        values = [np.array(_reference(kind, c)) for c in CFG3]
        if kind == "mass_matrix":
            values[2][i, i] += delta
            quantity = f"M[{i},{i}] ({COORDS[i]}, {COORDS[i]})"
        elif kind == "constraint":
            values[2][1, i] += delta
            quantity = "row space of A"
        else:
            values[2][i] += delta
            quantity = f"{kind[0] if kind == 'bias' else 'G'}[{i}] ({COORDS[i]})"
        chk = matrices_oracle.matrix_check(kind, values, CFG3)
        assert chk.status == "fail", (kind, chk.message)
        assert (chk.quantity, chk.where) == (quantity, _label(CFG3[2])), kind
        assert chk.details == {"n_configurations": 3, "worst_config": CFG3[2].name}


def test_matrix_check_fields_and_source():
    values = [L.mass_matrix(c.q) for c in CFG3]
    values[0] = values[0] + 1e-6 * np.eye(9)[[0]].T @ np.eye(9)[[4]]  # M[0, 4] only
    chk = matrices_oracle.matrix_check("mass_matrix", values, CFG3, source=" (m.json)")
    assert chk.name == "mass_matrix" and chk.status == "fail"
    assert chk.value == pytest.approx(1e-6 / np.linalg.norm(L.mass_matrix(CFG3[0].q)), rel=1e-9)
    assert (chk.tolerance, chk.tolerance_name) == (1e-10, "oracle_mass_matrix")
    assert chk.quantity == "M[0,4] (phi, y)"
    assert chk.where == _label(CFG3[0]) + " (m.json)"
    assert chk.diagnosis.startswith("no recognised pattern; error structure: M rows/columns 0, 4")
    assert chk.details["diagnoses"] == [] and chk.details["error_structure"]["entries_off"] == [[0, 4]]
    assert {k: chk.details[k] for k in ("n_configurations", "worst_config")} == \
        {"n_configurations": 3, "worst_config": "paper_pose"}


def test_matrix_check_energy_single_configuration():
    values = [L.energy(c.q, c.qd) + 5.0 for c in CFG3]
    ok = matrices_oracle.matrix_check("energy", values, CFG3)
    assert ok.status == "pass" and ok.value < 1e-14  # any zero of potential energy
    values[1] += 1e-6
    chk = matrices_oracle.matrix_check("energy", values, CFG3)
    assert chk.status == "fail" and chk.where == _label(CFG3[1])
    scale = SCALE_E + max(abs(L.energy(c.q, c.qd)) for c in CFG3)
    assert chk.value == pytest.approx(1e-6 / scale, rel=1e-6)


def test_matrix_check_bound_is_inclusive(monkeypatch):
    values = [L.gravity(c.q) for c in CFG3]
    values[1] = values[1] + 1e-3
    err, _, _ = matrices_oracle.compare_values("gravity", CFG3, values,
                                      [L.gravity(c.q) for c in CFG3])
    _fixed_tolerance(monkeypatch, err)
    chk = matrices_oracle.matrix_check("gravity", values, CFG3)
    assert chk.status == "pass" and chk.value == err == chk.tolerance
    _fixed_tolerance(monkeypatch, err * (1 - 1e-12))
    assert matrices_oracle.matrix_check("gravity", values, CFG3).status == "fail"


def test_matrix_check_diagnoses_only_failures(monkeypatch):
    values = _values(fakes.DegreesModel(), "gravity")
    assert matrices_oracle.matrix_check("gravity", values, CFG3).diagnosis == diagnose.TEXT["degrees"]
    _fixed_tolerance(monkeypatch, 10.0)  # now the same values pass
    chk = matrices_oracle.matrix_check("gravity", values, CFG3)
    assert chk.status == "pass" and chk.diagnosis == ""


class _Recorder:
    """Exact Lagrangian; checks that it is called with (copies of) the configuration's arrays."""

    def __init__(self, wrong=None):
        self.calls, self.wrong = [], wrong or {}

    def _q(self, q, qd=None):
        assert isinstance(q, np.ndarray) and q.shape == (9,) and q.flags.writeable
        if qd is not None:
            assert isinstance(qd, np.ndarray) and qd.shape == (9,)
        self.calls.append((q.copy(), None if qd is None else qd.copy()))

    def _out(self, method, value):
        k = len(self.calls) - 1
        return self.wrong.get((method, k), value)

    def mass_matrix(self, q):
        self._q(q)
        return self._out("mass_matrix", L.mass_matrix(q))

    def bias(self, q, qd):
        self._q(q, qd)
        return self._out("bias", L.coriolis(q, qd) + L.gravity(q))

    def gravity(self, q):
        self._q(q)
        return self._out("gravity", L.gravity(q))

    def energy(self, q, qd):
        self._q(q, qd)
        return self._out("energy", np.float64(L.energy(q, qd)))

    def constraint_matrix(self, q):
        self._q(q)
        return self._out("constraint_matrix", L.constraint_matrix(q))


@pytest.mark.parametrize("kind", KINDS)
def test_run_matrix_check_passes_the_exact_model_with_the_configurations(kind):
    impl = _Recorder()
    before = time.perf_counter()
    chk = matrices_oracle.run_matrix_check(impl, kind, quick=True)
    after = time.perf_counter()
    assert chk.status == "pass" and chk.name == kind and chk.diagnosis == ""
    assert 0 < chk.seconds <= after - before
    configs = ref.configurations(quick=True)
    assert chk.details["n_configurations"] == len(configs) == 10
    assert len(impl.calls) == 10
    for (q, qd), c in zip(impl.calls, configs):
        assert np.array_equal(q, c.q)
        if kind in ("bias", "energy"):
            assert np.array_equal(qd, c.qd)


def test_run_matrix_check_uses_every_configuration_unless_quick():
    assert matrices_oracle.run_matrix_check(_Recorder(), "gravity").details["n_configurations"] == 18
    assert checks.run_check(_Recorder(), "gravity", quick=True).details["n_configurations"] == 10
    assert checks.run_check(_Recorder(), "gravity").details["n_configurations"] == 18


@pytest.mark.parametrize("kind,bad,note", [
    ("mass_matrix", np.zeros((9, 8)),
     "mass_matrix raised ValueError: mass_matrix returned shape (9, 8), expected (9, 9)"),
    ("bias", np.zeros(10), "bias raised ValueError: bias returned shape (10,), expected (9,)"),
    ("gravity", np.full(9, np.nan), "gravity raised ValueError: gravity returned NaN or infinity"),
    ("energy", math.inf, "energy raised ValueError: energy returned NaN or infinity"),
    ("energy", -math.inf, "energy raised ValueError: energy returned NaN or infinity"),
    ("constraint", np.where(np.eye(9)[[0, 1]] == 1, np.inf, 0.0),
     "constraint_matrix raised ValueError: constraint_matrix returned NaN or infinity"),
    ("constraint", np.zeros((9, 2)),
     "constraint_matrix raised ValueError: constraint_matrix returned shape (9, 2), expected (2, 9)"),
])
def test_run_matrix_check_bad_output_fails_at_that_configuration(kind, bad, note):
    impl = _Recorder(wrong={(METHOD[kind], 3): bad})
    before = time.perf_counter()
    chk = matrices_oracle.run_matrix_check(impl, kind, quick=True)
    after = time.perf_counter()
    c = ref.configurations(True)[3]
    assert (chk.name, chk.status, chk.value, chk.tolerance) == (kind, "fail", math.inf, 1e-10)
    assert (chk.tolerance_name, chk.quantity, chk.where) == (f"oracle_{kind}", METHOD[kind], _label(c))
    assert chk.note == note
    assert 0 < chk.seconds <= after - before


def test_run_matrix_check_output_types():
    class Exact(_Recorder):  # exact arithmetic: any real numbers are accepted
        def gravity(self, q):
            return [Fraction(float(v)) for v in super().gravity(q)]

        def energy(self, q, qd):
            return Fraction(float(super().energy(q, qd)))
    assert matrices_oracle.run_matrix_check(Exact(), "gravity", quick=True).status == "pass"
    assert matrices_oracle.run_matrix_check(Exact(), "energy", quick=True).status == "pass"

    class ListEnergy(_Recorder):
        def energy(self, q, qd):
            return [L.energy(q, qd)]
    chk = matrices_oracle.run_matrix_check(ListEnergy(), "energy", quick=True)
    assert chk.status == "fail" and chk.note.startswith("energy raised TypeError: float() argument")


def test_run_matrix_check_an_exception_is_a_failure():
    class Raises(_Recorder):
        def gravity(self, q):
            raise ZeroDivisionError("oops\ntraceback text")
    chk = matrices_oracle.run_matrix_check(Raises(), "gravity", quick=True)
    assert chk.status == "fail" and chk.note == "gravity raised ZeroDivisionError: oops"
    assert chk.where == _label(ref.CONFIGURATIONS[0])


def test_check_the_exact_model_and_its_name():
    impl = fakes.LagrangianImplementation()
    report = checks.check(impl, quick=True, scenarios=[], known=False, derivatives=False)
    assert report.passed and report.quick and report.implementation == "lagrangian"
    assert report["gravity"].details["n_configurations"] == 10
    assert [c.name for c in report.checks] == list(KINDS)
    assert all(c.status == "pass" for c in report.checks)

    class Unnamed(_Recorder):
        pass
    report = checks.check(Unnamed(), scenarios=[])
    assert report.implementation == "Unnamed" and not report.quick
    assert report["gravity"].details["n_configurations"] == 18


# == matrices/oracle.py: diagnose_matrices ======================================================
def _pendulums_first(kind, c):
    v = _reference(kind, c)
    P = PENDULUMS_FIRST
    return v[np.ix_(P, P)] if kind == "mass_matrix" else v[:, P] if kind == "constraint" else v[P]


MATRIX_MISTAKES = (
    [("DegreesModel", k, "degrees") for k in KINDS]
    + [("WorldOmegaModel", k, "omega_frame_dynamics") for k in ("mass_matrix", "bias", "energy")]
    + [("WorldOmegaModel", "constraint", "omega_frame_constraint")]
    + [("BlockLayoutModel", k, "translation_first") for k in ("mass_matrix", "bias", "gravity")]
    + [("XYSwapModel", k, "xy_swap") for k in ("mass_matrix", "bias", "energy", "constraint")]
    + [("RollingSignModel", "constraint", "rolling_sign")]
    + [("PaperLiteralModel", k, "paper_literal") for k in ("mass_matrix", "bias", "energy")]
    + [("pendulums_first", k, "pendulums_first") for k in ("mass_matrix", "bias", "gravity",
                                                           "constraint")]
    + [("translation_first", "constraint", "translation_first")]
)


@pytest.mark.parametrize("fake,kind,text", MATRIX_MISTAKES)
def test_matrix_mistake_is_diagnosed(fake, kind, text):
    if fake == "pendulums_first":
        values = [_pendulums_first(kind, c) for c in CFG3]
    elif fake == "translation_first":
        values = [L.constraint_matrix(c.q)[:, TRANSLATION_FIRST] for c in CFG3]
    else:
        values = _values(getattr(fakes, fake)(), kind)
    chk = matrices_oracle.matrix_check(kind, values, CFG3)
    assert chk.status == "fail"
    assert chk.diagnosis == diagnose.TEXT[text]
    if kind != "energy":  # one configuration is enough (energy: an offset absorbs one)
        assert matrices_oracle.diagnose_matrices(kind, values[2:], CFG3[2:], chk.value) == \
            diagnose.TEXT[text]


@pytest.mark.parametrize("kind", KINDS)
def test_correct_matrices_get_no_diagnosis(kind):
    values = [_reference(kind, c) for c in CFG3]
    chk = matrices_oracle.matrix_check(kind, values, CFG3)
    assert chk.status == "pass" and chk.diagnosis == ""


def test_a_near_miss_is_not_diagnosed_as_a_hypothesis_equal_to_the_reference():
    # x/y swapped leaves G unchanged: it matches the reference as closely as the submission
    # does, so it is not 100 times closer and is not named
    values = [L.gravity(c.q) + 1e-7 for c in CFG3]
    chk = matrices_oracle.matrix_check("gravity", values, CFG3)
    assert chk.status == "fail" and chk.value < 1e-6 and chk.details["diagnoses"] == []
    assert chk.diagnosis.startswith("no recognised pattern; error structure: G rows 0..8")
    assert "constant offset 1e-07" in chk.diagnosis


def test_diagnose_matrices_control_flow(monkeypatch):
    H = diagnose.Hypothesis
    hyps = [H("r", "R", gravity=lambda q: 1 / 0),          # raises: skipped
            H("n", "N", mass_matrix=L.mass_matrix),         # nothing for gravity: skipped
            H("a", "A", gravity=L.gravity),
            H("a2", "A", gravity=L.gravity),                # same text: named once
            H("b", "B", gravity=L.gravity)]
    monkeypatch.setattr(diagnose, "matrix_hypotheses", lambda *a: hyps)
    values = [L.gravity(c.q) for c in CFG3]
    assert matrices_oracle.diagnose_matrices("gravity", values, CFG3, 1.0) == \
        "A (residual 0) | B (residual 0)"
    assert matrices_oracle.diagnose_matrices("gravity", values, CFG3, 0.0).startswith(
        "no recognised pattern")  # not 100 times closer


def test_diagnose_matrices_bounds(monkeypatch):
    H = diagnose.Hypothesis
    monkeypatch.setattr(diagnose, "matrix_hypotheses", lambda *a: [H("a", "A", gravity=L.gravity)])
    values = [L.gravity(c.q) for c in CFG3]
    values[1] = values[1] + 1e-8
    e, _, _ = matrices_oracle.compare_values("gravity", CFG3, values, [L.gravity(c.q) for c in CFG3])
    assert 1e-10 < e < 1e-6
    assert matrices_oracle.diagnose_matrices("gravity", values, CFG3, e / 0.005) == "A"
    assert matrices_oracle.diagnose_matrices("gravity", values, CFG3, e / 0.01).startswith("no recognised pattern")  # e < 1e-2 err: strict
    assert matrices_oracle.diagnose_matrices("gravity", values, CFG3, 2 * e).startswith("no recognised pattern")
    real_bound = matrices_oracle.bound

    def bound_is(value):
        return lambda name: value if name == "oracle_diagnosis" else real_bound(name)
    monkeypatch.setattr(matrices_oracle, "bound", bound_is(e))
    assert matrices_oracle.diagnose_matrices("gravity", values, CFG3, 1.0) == "A"  # e <= bound: inclusive
    monkeypatch.setattr(matrices_oracle, "bound", bound_is(e * (1 - 1e-9)))
    assert matrices_oracle.diagnose_matrices("gravity", values, CFG3, 1.0).startswith("no recognised pattern")


# == scenarios/oracle.py: trajectories ==========================================================
def test_rotations_are_the_z_x_z_matrices(rng):
    E = rng.uniform(-4, 4, size=(7, 3))
    R = scenarios_oracle._rotations(E)
    assert R.shape == (7, 3, 3)
    for e, r in zip(E, R):
        assert np.abs(r - euler_zxz_to_matrix(*e)).max() < 1e-15


@pytest.mark.parametrize("i", range(9))
def test_trajectory_errors_of_one_coordinate(i):
    tr = _synthetic(4)
    Q = tr.q.copy()
    Q[2, i] += 3e-3
    e = scenarios_oracle.trajectory_errors(Q, tr.q)
    expected = np.array([0, 0, 3e-3, 0])
    assert e["per_sample"] == pytest.approx(expected, rel=1e-9, abs=1e-15)
    for key, cols in (("path", (3, 4)), ("orientation", (0, 1, 2)), ("pendulum", (5, 6, 7, 8))):
        assert e[key] == pytest.approx(expected if i in cols else 0 * expected, rel=1e-9, abs=1e-15)
    assert e["columns"] == pytest.approx({c: 3e-3 if j == i else 0.0 for j, c in enumerate(COORDS)},
                                         rel=1e-9, abs=1e-15)


def test_trajectory_errors_wrap_angles_not_lengths():
    tr = _synthetic(3)
    Q = tr.q.copy()
    Q[1, [0, 1, 2, 5, 6, 7, 8]] += 2 * math.pi  # the same angles
    e = scenarios_oracle.trajectory_errors(Q, tr.q)
    assert e["per_sample"].max() < 1e-12 and max(e["columns"].values()) < 1e-12
    Q[1, 3] += 2 * math.pi
    Q[1, 4] -= 2 * math.pi
    e = scenarios_oracle.trajectory_errors(Q, tr.q)
    assert e["path"][1] == pytest.approx(2 * math.pi * math.sqrt(2), rel=1e-12)
    assert e["columns"]["x"] == e["columns"]["y"] == pytest.approx(2 * math.pi, rel=1e-12)


def test_trajectory_errors_half_turn_and_non_finite():
    Q = np.zeros((3, 9))
    # the last: |R_a - R_b|_F / (2 sqrt 2) rounds to 1 + 2e-16 (clamped to 1 for arcsin)
    Q[:, :3] = [[0.3, 1.1, -0.7], [0.0, 1.2, 0.0],
                [-0.8259849027725981, -2.382655248196123, 3.5032408690879144]]
    Q2 = Q.copy()
    Q2[:, 0] += math.pi  # a half turn about world z
    e = scenarios_oracle.trajectory_errors(Q2, Q)
    assert e["orientation"] == pytest.approx([math.pi] * 3, rel=1e-7)
    Q2 = Q.copy()
    Q2[0, 5], Q2[1, 3], Q2[2, 0] = np.nan, np.inf, -np.inf
    with np.errstate(invalid="ignore"):  # wrap_angle(inf), cos(inf)
        assert list(scenarios_oracle.trajectory_errors(Q2, Q)["per_sample"]) == [math.inf] * 3


@pytest.mark.parametrize("i", range(9))
def test_trajectory_check_one_coordinate_at_the_last_sample_of_the_window(no_diagnosis, i):
    tr = _synthetic(7)
    Q = tr.q.copy()
    Q[5, i] += 3e-4  # the last sample the check uses (n = 6)
    chk = scenarios_oracle.trajectory_check("paper_free", tr.t, Q, None, tr, 6)
    assert (chk.name, chk.status, chk.tolerance, chk.tolerance_name) == (
        "trajectory:paper_free", "fail", 1e-7, "oracle_tier_exact")  # the default tier
    assert chk.value == pytest.approx(3e-4, rel=1e-9)
    assert (chk.quantity, chk.where) == (TRAJ_LABEL[i], "t = 0.05 s")
    assert chk.note == "first divergence at t = 0.05 s"
    d = chk.details
    assert d["first_divergence_s"] == 0.05
    assert (d["horizon_s"], d["n_samples"]) == (0.05, 6)
    assert d["per_column_max_error"] == pytest.approx(
        {c: 3e-4 if j == i else 0.0 for j, c in enumerate(COORDS)}, rel=1e-9, abs=1e-15)
    # just outside the window: not compared
    Q = tr.q.copy()
    Q[6, i] += 3e-4
    ok = scenarios_oracle.trajectory_check("paper_free", tr.t, Q, None, tr, 6)
    assert ok.status == "pass" and ok.value == 0.0 and ok.note == ""
    assert ok.details["first_divergence_s"] is None
    assert ok.where == "t = 0 s"


def test_trajectory_check_worst_first_and_per_quantity_maxima(no_diagnosis):
    tr = _synthetic(6)
    Q = tr.q.copy()
    Q[1, 3] = 3e-4   # x: path 3e-4 at t = 0.01
    Q[2, 0] = 5e-4   # phi: orientation 5e-4 at t = 0.02 (the worst)
    Q[3, 6] = -4e-4  # a2: pendulum 4e-4 at t = 0.03
    chk = scenarios_oracle.trajectory_check("paper_free", tr.t, Q, None, tr, 6, source=" (f.csv)")
    assert chk.value == pytest.approx(5e-4, rel=1e-9)
    assert chk.quantity == "orientation (phi, theta, psi)"
    assert chk.where == "t = 0.02 s (f.csv)"
    assert chk.note == "first divergence at t = 0.01 s"
    d = chk.details
    assert d["path"] == pytest.approx(3e-4, rel=1e-12)
    assert d["orientation"] == pytest.approx(5e-4, rel=1e-9)
    assert d["pendulum"] == pytest.approx(4e-4, rel=1e-12)
    assert d["per_column_max_error"]["a2"] == pytest.approx(4e-4, rel=1e-12)


def test_trajectory_check_bound_is_inclusive(no_diagnosis):
    tr = _synthetic(6)
    Q = tr.q.copy()
    Q[4, 3] = 1e-7  # path exactly the bound of the default tier (exact)
    chk = scenarios_oracle.trajectory_check("paper_free", tr.t, Q, None, tr, 6)
    assert chk.value == 1e-7 and chk.status == "pass"
    assert chk.note == "" and chk.details["first_divergence_s"] is None
    Q[4, 3] = np.nextafter(1e-7, 1)
    chk = scenarios_oracle.trajectory_check("paper_free", tr.t, Q, None, tr, 6)
    assert chk.status == "fail" and chk.details["first_divergence_s"] == 0.04
    Q[4, 3] = 1e-3  # a chosen tier's bound is inclusive too
    chk = scenarios_oracle.trajectory_check("paper_free", tr.t, Q, None, tr, 6, tier="contact")
    assert (chk.status, chk.tolerance, chk.tolerance_name) == ("pass", 1e-3,
                                                               "oracle_tier_contact")
    Q[4, 3] = np.nextafter(1e-3, 1)
    chk = scenarios_oracle.trajectory_check("paper_free", tr.t, Q, None, tr, 6, tier="contact")
    assert chk.status == "fail" and chk.details["profile"]["grade"] == "qualitative"


@pytest.mark.parametrize("i", range(9))
def test_trajectory_check_reports_each_rate_column(i):
    tr = _synthetic(7)
    QD = tr.qd.copy()
    QD[5, i] = -0.25
    QD[6, i] = 9.0  # outside the window
    chk = scenarios_oracle.trajectory_check("paper_free", tr.t, tr.q, QD, tr, 6)
    cols = chk.details["per_column_max_error"]
    assert list(cols) == list(COORDS) + [f"{c}_d" for c in COORDS]
    assert cols == {**{c: 0.0 for c in COORDS},
                    **{f"{c}_d": 0.25 if j == i else 0.0 for j, c in enumerate(COORDS)}}


def test_trajectory_check_extra_columns_in_the_window():
    tr = _synthetic(7)
    vals = np.zeros(7)
    vals[5], vals[6] = 0.5, 7.0
    chk = scenarios_oracle.trajectory_check("paper_free", tr.t, tr.q, None, tr, 6,
                                  extra_columns={"work": (vals, np.full(7, 0.25))})
    assert chk.details["per_column_max_error"]["work"] == 0.25
    assert "phi_d" not in chk.details["per_column_max_error"]


def test_trajectory_check_nan_never_passes(no_diagnosis):
    tr = _synthetic(6)
    Q = tr.q.copy()
    Q[4, 7] = np.nan
    chk = scenarios_oracle.trajectory_check("paper_free", tr.t, Q, None, tr, 6)
    assert chk.status == "fail" and chk.value == math.inf
    assert chk.details["first_divergence_s"] == 0.04


# -- run_trajectory_check ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def free_ref():
    tr, n = ref.scenario_reference("paper_free", quick=True)
    assert n == 43
    return tr, n


class _Replay:
    def __init__(self, fn):
        self.fn = fn
        self.calls = []

    def simulate(self, scenario, t):
        self.calls.append((scenario, np.array(t)))
        return self.fn(scenario, t)


def test_run_trajectory_check_passes_the_reference(free_ref):
    tr, n = free_ref
    impl = _Replay(lambda s, t: np.hstack([tr.q[:n], tr.qd[:n]]))
    before = time.perf_counter()
    chk = scenarios_oracle.run_trajectory_check(impl, "paper_free", quick=True)
    after = time.perf_counter()
    assert chk.name == "trajectory:paper_free"
    assert chk.status == "pass" and chk.value < 1e-15
    assert 0 < chk.seconds <= after - before
    assert impl.calls[0][0] == "paper_free" and np.array_equal(impl.calls[0][1], tr.t[:n])
    assert chk.details["n_samples"] == 43 and chk.details["horizon_s"] == 0.42
    assert "a4_d" in chk.details["per_column_max_error"]
    nine = checks.run_check(_Replay(lambda s, t: tr.q[:n]), "trajectory:paper_free", quick=True)
    assert nine.status == "pass" and "phi_d" not in nine.details["per_column_max_error"]
    assert nine.details["n_samples"] == 43
    # exact numbers are accepted
    exact = scenarios_oracle.run_trajectory_check(
        _Replay(lambda s, t: [[Fraction(float(v)) for v in row] for row in tr.q[:n]]),
        "paper_free", quick=True)
    assert exact.status == "pass" and exact.value == 0.0


def test_run_check_passes_quick_on(monkeypatch, free_ref):
    tr, n = free_ref
    seen = []

    def scenario_reference(name, quick=False, params=PAPER):
        assert params is PAPER
        seen.append((name, quick))
        return free_ref
    monkeypatch.setattr(ref, "scenario_reference", scenario_reference)
    impl = _Replay(lambda s, t: tr.q[:n])
    scenarios_oracle.run_trajectory_check(impl, "paper_free")
    scenarios_oracle.run_trajectory_check(impl, "paper_free", quick=True)
    checks.run_check(impl, "trajectory:paper_free")
    checks.run_check(impl, "trajectory:paper_free", quick=True)
    impl.mass_matrix = impl.bias = impl.gravity = lambda *a: None
    report = checks.check(impl, quick=True, scenarios=["paper_free"])
    assert report["trajectory:paper_free"].passed
    assert seen == [("paper_free", False), ("paper_free", True)] * 2 + [("paper_free", True)]
    assert all(type(quick) is bool for _, quick in seen)


@pytest.mark.parametrize("shape", [(43,), (42, 9), (44, 9), (43, 10), (43, 19), (43, 8)])
def test_run_trajectory_check_wrong_shape(free_ref, shape):
    tr, n = free_ref
    full = np.hstack([tr.q, tr.qd, tr.q[:, :1]])  # right values in the first columns

    def out(s, t):
        return full[:shape[0], :shape[1]] if len(shape) == 2 else tr.q[:shape[0], 0]
    before = time.perf_counter()
    chk = scenarios_oracle.run_trajectory_check(_Replay(out), "paper_free", quick=True)
    after = time.perf_counter()
    assert (chk.name, chk.status, chk.value, chk.tolerance, chk.tolerance_name) == (
        "trajectory:paper_free", "fail", math.inf, 1e-7, "oracle_tier_exact")
    assert (chk.quantity, chk.where) == ("simulate", "paper_free, 0-0.42 s")
    assert chk.note == (f"simulate raised ValueError: simulate returned shape {shape}, "
                        "expected (43, 9) or (43, 18)")
    assert 0 < chk.seconds <= after - before


def test_run_trajectory_check_simulate_raises():
    def boom(s, t):
        raise RuntimeError("boom\nmore")
    chk = scenarios_oracle.run_trajectory_check(_Replay(boom), "paper_free", quick=True)
    assert chk.status == "fail" and chk.note == "simulate raised RuntimeError: boom"


@pytest.mark.parametrize("row,col,value,name", [(5, 7, np.nan, "a3"), (42, 0, np.inf, "phi"),
                                                (2, 13, -np.inf, "y_d"), (0, 17, np.nan, "a4_d")])
def test_run_trajectory_check_non_finite_output(no_diagnosis, free_ref, row, col, value, name):
    tr, n = free_ref
    out = np.hstack([tr.q[:n], tr.qd[:n]])
    out[row, col] = value
    out[row + 1:, :] = np.nan  # later ones are not the first
    before = time.perf_counter()
    chk = scenarios_oracle.run_trajectory_check(_Replay(lambda s, t: out), "paper_free", quick=True)
    after = time.perf_counter()
    assert (chk.name, chk.status, chk.value, chk.tolerance, chk.tolerance_name) == (
        "trajectory:paper_free", "fail", math.inf, 1e-7, "oracle_tier_exact")
    assert (chk.quantity, chk.where) == (name, f"t = {tr.t[row]:.4g} s")
    assert chk.note == "simulate returned NaN or infinity"
    assert 0 < chk.seconds <= after - before


# -- trajectory diagnoses ----------------------------------------------------------------------
N_DIAG = 21  # 0.2 s of paper_free


def _wxyz_read_as_xyzw(Q):
    out = Q.copy()
    for k in range(len(Q)):
        x, y, z, w = Rotation.from_matrix(euler_zxz_to_matrix(*Q[k, :3])).as_quat()
        out[k, :3] = diagnose.euler_robust(Rotation.from_quat([w, x, y, z]).as_matrix())
    return out


TRAJECTORY_MISTAKES = [
    ("DegreesModel", diagnose.TEXT["degrees"]),
    ("XYSwapModel", diagnose.TEXT["xy_swap"]),
    ("RollingSignModel", diagnose.TEXT["rolling_sign"]),
    ("QuaternionOrderModel", diagnose.TEXT["quaternion_order"]),
    ("wxyz_read_as_xyzw", diagnose.TEXT["quaternion_order"]),
    ("PaperLiteralModel", diagnose.TEXT["paper_literal"]),
    ("WorldOmegaModel", diagnose.TEXT["omega_frame_constraint"] + " (relative no-slip residual "),
]


@pytest.mark.parametrize("fake,text", TRAJECTORY_MISTAKES)
def test_trajectory_mistake_is_diagnosed(free_ref, fake, text):
    tr, _ = free_ref
    t = tr.t[:N_DIAG]
    if fake == "wxyz_read_as_xyzw":
        Q = _wxyz_read_as_xyzw(tr.q[:N_DIAG])
    else:
        Q = np.asarray(getattr(fakes, fake)().simulate("paper_free", t))[:, :9]
    chk = scenarios_oracle.trajectory_check("paper_free", t, Q, None, tr, N_DIAG)
    assert chk.status == "fail"
    if fake == "WorldOmegaModel":
        assert chk.diagnosis.startswith(text) and chk.diagnosis.endswith(" with A(q))")
        assert " | " not in chk.diagnosis
    else:
        assert chk.diagnosis == text


def test_correct_trajectory_gets_no_diagnosis(free_ref):
    tr, _ = free_ref
    t = tr.t[:N_DIAG]
    out = fakes.LagrangianImplementation().simulate("paper_free", t)
    chk = scenarios_oracle.trajectory_check("paper_free", t, out[:, :9], out[:, 9:], tr, N_DIAG)
    assert chk.status == "pass" and chk.diagnosis == ""
    Q = out[:, :9].copy()
    Q[10, 7] += 0.05  # a single bad pendulum sample: no recognised pattern
    chk = scenarios_oracle.trajectory_check("paper_free", t, Q, out[:, 9:], tr, N_DIAG)
    assert chk.status == "fail" and chk.details["diagnoses"] == []
    assert chk.diagnosis.startswith("no recognised pattern; error structure: states a3")


def _shift_x(c):
    def fn(Q):
        out = Q.copy()
        out[:, 3] += c
        return out
    return fn


def _no_signature(monkeypatch, calls=None):
    def sig(t, Q, QD, *params):
        if calls is not None:
            calls.append(1)
        raise RuntimeError("not here")
    monkeypatch.setattr(diagnose, "kinematic_signature", sig)


def test_diagnose_trajectory_transforms_control_flow(monkeypatch):
    tr = _synthetic(6)
    calls = []
    _no_signature(monkeypatch, calls)

    def raises(Q):
        raise ValueError("no")
    monkeypatch.setattr(diagnose, "trajectory_transforms", lambda: [
        ("r", "R", raises), ("a", "A", _shift_x(0.0)), ("a2", "A", _shift_x(0.0)),
        ("b", "B", _shift_x(0.0)), ("c", "C", _shift_x(0.5))])
    assert scenarios_oracle.diagnose_trajectory("paper_free", tr.t, tr.q, None, tr.q, 1.0) == \
        "A (residual 0) | B (residual 0)"
    assert calls == []  # found by a transform: no kinematic signature


def test_diagnose_trajectory_transform_bounds(monkeypatch):
    tr = _synthetic(6)
    _no_signature(monkeypatch)
    lim = 1e-3
    for shift, err_ref, named in ((lim, 1.0, True),           # e <= lim: inclusive
                                  (np.nextafter(lim, 1), 1.0, False),
                                  (lim, 0.1, False),          # e < 1e-2 err_ref: strict
                                  (lim, np.nextafter(0.1, 1), True),
                                  (0.5 * lim, 0.05, False)):
        monkeypatch.setattr(diagnose, "trajectory_transforms",
                            lambda s=shift: [("a", "A", _shift_x(s))])
        got = scenarios_oracle.diagnose_trajectory("paper_free", tr.t, tr.q, None, tr.q, err_ref)
        assert got == "A" if named else got.startswith("no recognised pattern"), (shift, err_ref)


@pytest.mark.parametrize("sig,expected", [
    ({"correct": 1.0, "rolling_sign": 0.019, "omega_frame": 0.5}, ["rolling_sign"]),
    ({"correct": 1.0, "rolling_sign": 0.02, "omega_frame": 0.5}, []),
    ({"correct": 1.0, "rolling_sign": 0.5, "omega_frame": 0.0}, ["omega_frame"]),
    ({"correct": 0.06, "rolling_sign": 0.0059, "omega_frame": 0.5}, ["rolling_sign"]),
    ({"correct": 0.06, "rolling_sign": 0.1 * 0.06, "omega_frame": 0.5}, []),
    ({"correct": 0.06, "rolling_sign": 0.01, "omega_frame": 0.5}, []),
    ({"correct": 0.05, "rolling_sign": 0.0, "omega_frame": 0.0}, []),
    ({"correct": np.nextafter(0.05, 1), "rolling_sign": 0.0, "omega_frame": 0.0},
     ["rolling_sign", "omega_frame"]),
    ({}, []),
])
def test_diagnose_trajectory_kinematic_signature_rule(monkeypatch, sig, expected):
    tr = _synthetic(6)
    monkeypatch.setattr(diagnose, "trajectory_transforms", lambda: [])
    seen = []

    def fake_sig(t, Q, QD, *params):
        seen.append((t, Q, QD))
        return sig
    monkeypatch.setattr(diagnose, "kinematic_signature", fake_sig)
    QD = np.ones((6, 9))
    got = scenarios_oracle.diagnose_trajectory("paper_free", tr.t, tr.q, QD, tr.q, 1.0)
    assert got == " | ".join(
        diagnose.KINEMATIC_TEXT[n] + f" (relative no-slip residual {sig[n]:.1e} with it, "
        f"{sig['correct']:.1e} with A(q))" for n in expected) or (
        not expected and got.startswith("no recognised pattern"))
    assert len(seen) == 1 and seen[0][2] is QD and seen[0][1] is tr.q


def test_diagnose_trajectory_signature_failure_and_non_finite(monkeypatch):
    tr = _synthetic(6)
    monkeypatch.setattr(diagnose, "trajectory_transforms", lambda: [])
    calls = []
    _no_signature(monkeypatch, calls)
    assert scenarios_oracle.diagnose_trajectory("paper_free", tr.t, tr.q, None, tr.q, 1.0).startswith("no recognised pattern")
    assert calls == [1]
    Q = tr.q.copy()
    Q[2, 2] = np.nan
    assert scenarios_oracle.diagnose_trajectory("paper_free", tr.t, Q, None, tr.q, 1.0).startswith("no recognised pattern")
    assert calls == [1]  # not called with a NaN
    # the paper-literal simulation failing (unknown scenario) is no diagnosis either
    assert scenarios_oracle.diagnose_trajectory("no_such_scenario", tr.t, tr.q, None, tr.q, 1.0).startswith("no recognised pattern")


def test_diagnose_trajectory_simulates_paper_literal_over_the_window_only(monkeypatch):
    """The paper-literal hypothesis is integrated to the last checked time, not the scenario's
    whole horizon (slower, and a gimbal lock or lift-off after the window would lose it)."""
    tr = _synthetic(6)
    monkeypatch.setattr(diagnose, "trajectory_transforms", lambda: [])
    _no_signature(monkeypatch)
    seen = []

    def simulate(scenario, **kwargs):
        seen.append((scenario, kwargs))
        return SimpleNamespace(q=tr.q)
    monkeypatch.setattr(L, "simulate", simulate)
    got = scenarios_oracle.diagnose_trajectory("paper_free", tr.t, tr.q, None, tr.q, 1.0)
    assert got == diagnose.TEXT["paper_literal"]
    ((scenario, kwargs),) = seen
    assert scenario == "paper_free" and kwargs["variant"] == "paper_literal"
    assert kwargs["t_end"] == tr.t[-1] == 0.05 and kwargs["t_eval"] is tr.t


def test_trajectory_check_passes_rates_to_the_diagnosis(monkeypatch, free_ref):
    tr, _ = free_ref
    t = tr.t[:N_DIAG]
    seen = []
    monkeypatch.setattr(scenarios_oracle, "diagnose_trajectory",
                        lambda *a: seen.append(a) or "D")
    Q = tr.q[:N_DIAG + 2] + 1.0
    QD = tr.qd[:N_DIAG + 2]
    chk = scenarios_oracle.trajectory_check("paper_free", tr.t[:N_DIAG + 2], Q, QD, tr, N_DIAG)
    assert chk.diagnosis == "D"
    scen, tt, QQ, QQD, Qref, value, params, tier = seen[0]
    assert scen == "paper_free" and np.array_equal(tt, t) and value == chk.value
    assert np.array_equal(QQ, Q[:N_DIAG]) and np.array_equal(QQD, QD[:N_DIAG])
    assert np.array_equal(Qref, tr.q[:N_DIAG])
    assert params is PAPER and tier is None  # the check's tier (None: the default)
    scenarios_oracle.trajectory_check("paper_free", tr.t, Q, None, tr, N_DIAG, tier="contact")
    assert seen[1][3] is None and seen[1][7] == "contact"


# == diagnose.py ================================================================================
def test_hypothesis_and_transform_names():
    hyps = diagnose.matrix_hypotheses()
    assert [h.name for h in hyps] == ["degrees", "omega_frame", "omega_frame", "xy_swap",
                                      "rolling_sign", "paper_literal", "block_layout",
                                      "block_layout"]
    T = diagnose.TEXT
    assert [h.text for h in hyps] == [T["degrees"], T["omega_frame_dynamics"],
                                      T["omega_frame_constraint"], T["xy_swap"],
                                      T["rolling_sign"], T["paper_literal"],
                                      T["translation_first"], T["pendulums_first"]]
    tf = diagnose.trajectory_transforms()
    assert [(n, text) for n, text, _ in tf] == [
        ("degrees", T["degrees"]), ("xy_swap", T["xy_swap"]),
        ("rolling_sign", T["rolling_sign"]), ("quaternion_order", T["quaternion_order"]),
        ("quaternion_order", T["quaternion_order"])]


def _expected_hypothesis_values(c):
    """Independent expressions of each mistake (the fakes where they exist)."""
    q, qd = c.q, c.qd
    deg, world, swap, lit = (fakes.DegreesModel(), fakes.WorldOmegaModel(), fakes.XYSwapModel(),
                             fakes.PaperLiteralModel())
    A = L.constraint_matrix(q)
    flipped = A.copy()
    flipped[:, :3] *= -1
    out = {
        0: {"mass_matrix": deg.mass_matrix(q), "bias": deg.bias(q, qd),
            "gravity": deg.gravity(q), "energy": deg.energy(q, qd),
            "constraint": deg.constraint_matrix(q)},
        1: {"mass_matrix": world.mass_matrix(q), "bias": world.bias(q, qd),
            "energy": world.energy(q, qd)},
        2: {"constraint": world.constraint_matrix(q)},
        3: {"mass_matrix": swap.mass_matrix(q), "bias": swap.bias(q, qd),
            "gravity": L.gravity(q), "energy": swap.energy(q, qd),
            "constraint": swap.constraint_matrix(q)},
        4: {"constraint": flipped},
        5: {"mass_matrix": lit.mass_matrix(q), "bias": lit.bias(q, qd),
            "energy": lit.energy(q, qd)},
    }
    for k, P in ((6, TRANSLATION_FIRST), (7, PENDULUMS_FIRST)):
        out[k] = {"mass_matrix": L.mass_matrix(q)[np.ix_(P, P)],
                  "bias": (L.coriolis(q, qd) + L.gravity(q))[P], "gravity": L.gravity(q)[P],
                  "constraint": A[:, P]}
    return out


@pytest.mark.parametrize("c", [CFG3[1], CFG3[2]], ids=lambda c: c.name)
def test_matrix_hypotheses_values(c):
    expected = _expected_hypothesis_values(c)
    for k, h in enumerate(diagnose.matrix_hypotheses()):
        for kind in KINDS:
            got = matrices_oracle._hyp_value(h, kind, np.array(c.q), np.array(c.qd))
            if kind not in expected[k]:
                assert got is None, (h.name, kind)
                continue
            want = expected[k][kind]
            tol = 1e-8 if (k == 1 and kind == "bias") else 1e-12  # numeric Christoffel symbols
            assert np.shape(got) == np.shape(want), (h.name, kind)
            assert np.abs(np.asarray(got) - want).max() <= tol * (1 + np.abs(want).max()), \
                (h.name, kind)


def test_perm_and_energy_helpers():
    P = [2, 0, 1, 3, 4, 5, 6, 7, 8]
    q = np.arange(9.0)
    base = lambda q: np.outer(q, q) + np.diag(q)
    assert np.array_equal(diagnose._perm_matrix_fn(base, P)(q), base(q)[np.ix_(P, P)])
    c = CFG3[2]
    E = diagnose._energy_of_mass(lambda q: 2 * np.eye(9))(c.q, c.qd)
    assert E == pytest.approx(c.qd @ c.qd + L.potential_energy(c.q), rel=1e-14)
    assert L.potential_energy(c.q) != 0


def test_euler_robust():
    R = euler_zxz_to_matrix(0.4, 1.0, -0.3)
    assert diagnose.euler_robust(R) == pytest.approx([0.4, 1.0, -0.3], abs=1e-14)
    assert list(diagnose.euler_robust(euler_zxz_to_matrix(0.4, 0.0, 0.3))) == \
        pytest.approx([0.7, 0.0, 0.0], abs=1e-14)  # gimbal lock, theta = 0: phi takes it all
    assert list(diagnose.euler_robust(euler_zxz_to_matrix(0.4, math.pi, 0.3))) == \
        pytest.approx([0.1, math.pi, 0.0], abs=1e-14)  # theta = pi: phi - psi


@pytest.mark.parametrize("which", ["xyzw_as_wxyz", "wxyz_as_xyzw"])
def test_reorder_orientation_is_the_quaternion_mistake(which):
    n = 40
    Q = np.zeros((n, 9))
    Q[:, 0] = np.linspace(0, 4 * math.pi, n)
    Q[:, 1] = 1.0 + 0.3 * np.sin(np.linspace(0, 3, n))
    Q[:, 2] = np.linspace(0, -3, n)
    Q[:, 3:] = np.arange(6) + 0.5
    before = Q.copy()
    out = diagnose._reorder_orientation(Q, which)
    assert np.array_equal(Q, before) and np.array_equal(out[:, 3:], Q[:, 3:])
    for k in range(n):
        x, y, z, w = Rotation.from_matrix(euler_zxz_to_matrix(*Q[k, :3])).as_quat()
        # xyzw_as_wxyz: (x, y, z, w) taken as (w, x, y, z); the other: (w, x, y, z) as (x, y, z, w)
        wrong = [y, z, w, x] if which == "xyzw_as_wxyz" else [w, x, y, z]
        R = Rotation.from_quat(wrong).as_matrix()
        assert np.abs(euler_zxz_to_matrix(*out[k, :3]) - R).max() < 1e-12, k
    assert np.abs(np.diff(out[:, :3], axis=0)).max() < 1.5  # unwrapped: continuous
    assert np.abs(out[:, :3]).max() > math.pi + 0.5


def test_trajectory_transforms_values():
    rng = np.random.default_rng(3)
    Q = rng.normal(size=(5, 9))
    deg, swap, neg, quat1, quat2 = [fn for _, _, fn in diagnose.trajectory_transforms()]
    expected = Q.copy()
    expected[:, [0, 1, 2, 5, 6, 7, 8]] *= 180 / math.pi
    assert np.allclose(deg(Q), expected, rtol=1e-15, atol=0)
    assert np.array_equal(swap(Q), Q[:, [0, 1, 2, 4, 3, 5, 6, 7, 8]])
    expected = Q.copy()
    expected[:, 3:5] = -Q[:, 3:5]
    assert np.array_equal(neg(Q), expected)
    assert np.array_equal(quat1(Q), diagnose._reorder_orientation(Q, "xyzw_as_wxyz"))
    assert np.array_equal(quat2(Q), diagnose._reorder_orientation(Q, "wxyz_as_xyzw"))
    assert not np.allclose(quat1(Q), quat2(Q))


# -- kinematic signature: rolling at q = [0, pi/2, 0.5, 0...] ---------------------------------
Q_ROLL = np.array([0.0, math.pi / 2, 0.5, 0, 0, 0, 0, 0, 0])
QD_ROLL = np.array([0.0, 1.0, 0, 0, -1.0, 0, 0, 0, 0])  # yd = -R W_omega_x: rolls correctly
QD_SLIDE = np.eye(9)[3]  # sliding along x at unit speed


def test_kinematic_signature_hand_values():
    t = np.array([0.0])
    sig = diagnose.kinematic_signature(t, Q_ROLL[None], QD_ROLL[None])
    # rolling_sign: 2 |(xd, yd)|; omega_frame: body omega (-sin .5, -cos .5) R theta_d in the rows
    assert sig == pytest.approx({"correct": 0.0, "rolling_sign": 2.0,
                                 "omega_frame": 2 * math.sin(0.25)}, abs=1e-15)
    assert diagnose.kinematic_signature(t, Q_ROLL[None], QD_SLIDE[None]) == \
        pytest.approx({"correct": 1.0, "rolling_sign": 1.0, "omega_frame": 1.0}, abs=1e-15)
    assert diagnose.kinematic_signature(t, Q_ROLL[None], np.eye(9)[None, 4]) == \
        pytest.approx({"correct": 1.0, "rolling_sign": 1.0, "omega_frame": 1.0}, abs=1e-15)
    # turning in place (no translation): the scale is the rolling speed R |omega_xy|
    sig = diagnose.kinematic_signature(t, Q_ROLL[None], np.eye(9)[None, 1])
    assert sig == pytest.approx({"correct": 1.0, "rolling_sign": 1.0, "omega_frame": 1.0},
                                abs=1e-15)
    # rolling with x_d and y_d: world omega (theta_d, -psi_d, phi_d) at phi = 0, theta = pi/2;
    # body omega (cos psi theta_d, -sin psi theta_d, psi_d)
    qd = np.array([0.0, 1.0, 0.5, -0.5, -1.0, 0.3, 0, 0, 0])
    sig = diagnose.kinematic_signature(t, Q_ROLL[None], qd[None])
    assert sig == pytest.approx({"correct": 0.0, "rolling_sign": 2.0, "omega_frame": math.hypot(
        math.sin(0.5) - 0.5, math.cos(0.5) - 1) / math.hypot(0.5, 1.0)}, abs=1e-15)
    # maxima over samples, one scale; a sample at gimbal lock is left out
    lock = Q_ROLL.copy()
    lock[1] = 5e-4
    edge = Q_ROLL.copy()
    edge[1] = math.asin(1e-3)  # |sin theta| = 1e-3 exactly: used
    assert math.sin(edge[1]) == 1e-3
    assert diagnose.kinematic_signature(t, edge[None], QD_SLIDE[None])["correct"] > 0.5
    sig = diagnose.kinematic_signature(np.arange(3.0), np.array([lock, Q_ROLL, Q_ROLL]),
                                       np.array([100 * QD_SLIDE, QD_ROLL, 0.5 * QD_SLIDE]))
    assert sig == pytest.approx({"correct": 0.5, "rolling_sign": 2.0, "omega_frame": 0.5},
                                abs=1e-15)


def test_kinematic_signature_without_motion():
    t = np.array([0.0, 1.0])
    Q = np.array([Q_ROLL, Q_ROLL])
    zeros = {"correct": 0.0, "rolling_sign": 0.0, "omega_frame": 0.0}
    assert diagnose.kinematic_signature(t, Q, np.zeros((2, 9))) == zeros
    assert diagnose.kinematic_signature(t, Q, 1e-9 * np.array([QD_SLIDE] * 2)) == zeros  # scale <= 1e-9
    sig = diagnose.kinematic_signature(t, Q, 2e-9 * np.array([QD_SLIDE] * 2))
    assert sig == pytest.approx({"correct": 1.0, "rolling_sign": 1.0, "omega_frame": 1.0}, rel=1e-12)


def test_kinematic_signature_finite_differences_with_wrapped_angles():
    t = np.array([0.0, 0.1, 0.3])  # not uniform
    q0 = np.array([3.0, 1.0, -0.2, 0.1, 0.2, 0.3, 3.1, -0.4, 0.5])
    v = np.array([2.0, 0.3, -1.0, 0.5, -0.7, 1.0, 2.0, -1.0, 0.2])
    a = np.array([1.0, -0.5, 2.0, 0.0, 1.0, 3.0, -2.0, 1.0, 0.5])
    Q = q0 + np.outer(t, v) + 0.5 * np.outer(t ** 2, a)
    QD = v + np.outer(t, a)
    wrapped = Q.copy()
    wrapped[:, [0, 1, 2, 5, 6, 7, 8]] = (Q[:, [0, 1, 2, 5, 6, 7, 8]] + math.pi) % (2 * math.pi) - math.pi
    assert not np.allclose(wrapped, Q)
    exact = diagnose.kinematic_signature(t, Q, QD)
    assert exact["correct"] > 0.1
    assert diagnose.kinematic_signature(t, wrapped, None) == pytest.approx(exact, rel=1e-9)
    assert diagnose.kinematic_signature(t, list(map(list, wrapped)), None) == \
        pytest.approx(exact, rel=1e-9)
    # integers are numbers too (unwrapped as floats: steps of 4 rad are -2.28 rad)
    ints = np.zeros((3, 9), dtype=int)
    ints[:, 1] = 1
    ints[:, 0] = [0, 4, 8]
    ints[:, 3] = [0, 1, 3]
    floats = ints.astype(float)
    floats[:, 0] = [0, 4 - 2 * math.pi, 8 - 4 * math.pi]
    assert diagnose.kinematic_signature(t, ints, None) == pytest.approx(
        diagnose.kinematic_signature(t, floats, None), rel=1e-12)


# == scenarios/oracle.py: trajectory CSV ========================================================
HEADER = "t,phi,theta,psi,x,y,a1,a2,a3,a4"
UNITS = "# crossval oracle data v1; scenario=paper_free; units: rad, R, s"


def _row(t, x=0.0):
    return f"{t},0,1.5707963267948966,0,{x},0,0,0,0,0"


def _write(tmp_path, lines, name="traj.csv") -> Path:
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def _raises(p, fn=scenarios_oracle.read_trajectory_csv, *args, exc=DataFileError, **kwargs) -> str:
    with pytest.raises(exc) as e:
        fn(p, *args, **kwargs)
    msg = str(e.value)
    assert "\n" not in msg
    return msg


def test_read_trajectory_csv_minimal(tmp_path):
    p = _write(tmp_path, [UNITS, "", "# another comment", HEADER, _row(0), "", _row(0.01, 0.5),
                          "# a comment between rows", _row(0.02, 0.25)])
    d = scenarios_oracle.read_trajectory_csv(p, "paper_free")
    assert d["scenario"] == "paper_free"
    assert d["rows"] == [5, 7, 9] and d["header_row"] == 4
    assert list(d["t"]) == [0.0, 0.01, 0.02]
    assert list(d["columns"]) == HEADER.split(",")
    assert list(d["columns"]["x"]) == [0.0, 0.5, 0.25]
    assert list(d["columns"]["theta"]) == [math.pi / 2] * 3
    assert scenarios_oracle.read_trajectory_csv(p)["scenario"] == "paper_free"


def test_read_trajectory_csv_any_column_order_and_extras(tmp_path):
    p = _write(tmp_path, ["# units:rad,R,s", "x, foo ,a4,a3,a2,a1,y,psi,theta,phi,t",
                          "1,2,3,4,5,6,7,8,9,10,0.5", "11,12,13,14,15,16,17,18,19,20,0.75"])
    d = scenarios_oracle.read_trajectory_csv(p, "paper_free")  # no scenario in the file: fine
    assert d["scenario"] is None
    assert list(d["t"]) == [0.5, 0.75] and list(d["columns"]["foo"]) == [2.0, 12.0]
    assert list(d["columns"]["x"]) == [1.0, 11.0]


def test_read_trajectory_csv_header_only(tmp_path):
    d = scenarios_oracle.read_trajectory_csv(_write(tmp_path, [UNITS, HEADER]))
    assert d["t"].shape == (0,) and d["rows"] == [] and d["header_row"] == 2
    assert d["columns"]["a4"].shape == (0,)


@pytest.mark.parametrize("col", ["t", *COORDS])
def test_read_trajectory_csv_missing_column(tmp_path, col):
    names = [c for c in HEADER.split(",") if c != col]
    p = _write(tmp_path, [UNITS, ",".join(names), ",".join(["0"] * 9)])
    assert _raises(p) == (f"{p}: row 2, column {col}: missing column "
                          "(required: t,phi,theta,psi,x,y,a1,a2,a3,a4)")


@pytest.mark.parametrize("lines,row,col,what", [
    ([UNITS.replace("rad, R, s", "deg, m, s"), HEADER], 1, "-",
     "units header says 'deg, m, s'; expected 'rad, R, s' (angles in rad, lengths in R, time in s)"),
    (["# c", "# units: rad, R, s, deg", HEADER], 2, "-",
     "units header says 'rad, R, s, deg'; expected 'rad, R, s' (angles in rad, lengths in R, time in s)"),
    (["# no units here", HEADER, _row(0)], 2, "-",
     "no units header before the column names; expected a comment line '# units: rad, R, s'"),
    ([UNITS, HEADER + ",y,foo"], 2, "y", "column named twice"),
    ([UNITS, HEADER, _row(0), "0.01,0,0,0,0,0,0,0,0"], 4, "-", "9 values, the header names 10"),
    ([UNITS, HEADER, _row(0), _row(0.01) + ",1"], 4, "-", "11 values, the header names 10"),
    ([UNITS, HEADER, _row(0), _row(0.01, "abc")], 4, "x", "'abc' is not a number"),
    ([UNITS, HEADER, _row(0), _row(0.01, "")], 4, "x", "'' is not a number"),
    ([UNITS, HEADER, _row(0.0, "nan")], 3, "x", "nan (NaN or infinity)"),
    ([UNITS, HEADER, _row(0.0), "0.01,0,1.5,0,0,0,0,0,0,inf"], 4, "a4", "inf (NaN or infinity)"),
    ([UNITS, HEADER, "-inf,0,1.5,0,0,0,0,0,0,0"], 3, "t", "-inf (NaN or infinity)"),
    ([UNITS, HEADER, "0,1e999,1.5,0,0,0,0,0,0,0"], 3, "phi", "1e999 (NaN or infinity)"),
    ([UNITS, "# only comments"], 2, "-",
     "no column header row (expected t,phi,theta,psi,x,y,a1,a2,a3,a4)"),
    ([UNITS.replace("paper_free", "double_half"), HEADER], 1, "-",
     "the header says scenario=double_half, checked as paper_free"),
    ([UNITS.replace("paper_free", "Paper_Free2"), HEADER], 1, "-",
     "the header says scenario=Paper_Free2, checked as paper_free"),
])
def test_read_trajectory_csv_bad_file(tmp_path, lines, row, col, what):
    p = _write(tmp_path, lines)
    where = f"row {row}" if col == "-" else f"row {row}, column {col}"  # "-": no column
    assert _raises(p, scenarios_oracle.read_trajectory_csv, "paper_free") == f"{p}: {where}: {what}"


def test_read_trajectory_csv_scenario_is_checked_only_when_both_are_named(tmp_path):
    p = _write(tmp_path, [UNITS.replace("paper_free", "double_half"), HEADER])
    assert scenarios_oracle.read_trajectory_csv(p)["scenario"] == "double_half"
    p = _write(tmp_path, ["# units: rad, R, s", HEADER], name="b.csv")
    assert scenarios_oracle.read_trajectory_csv(p, "paper_free")["scenario"] is None


def test_read_trajectory_csv_unreadable(tmp_path):
    p = tmp_path / "empty.csv"
    p.write_text("")
    assert _raises(p) == f"{p}: row 0: no column header row (expected t,phi,theta,psi,x,y,a1,a2,a3,a4)"
    p = tmp_path / "missing.csv"
    assert _raises(p) == f"{p}: cannot read the file (No such file or directory)"
    p = tmp_path / "latin1.csv"
    p.write_bytes(b"# units: rad, R, s\n\xff\xfe\n")
    assert _raises(p) == f"{p}: cannot read the file (not UTF-8 text)"



@pytest.fixture
def ascii_locale():
    """The C locale (ASCII) as the locale encoding, which reading a file without an explicit
    encoding would use (unless Python runs in UTF-8 mode)."""
    old = locale.setlocale(locale.LC_CTYPE)
    locale.setlocale(locale.LC_CTYPE, "C")
    try:
        yield
    finally:
        locale.setlocale(locale.LC_CTYPE, old)


def test_data_files_are_read_as_utf8_whatever_the_locale(ascii_locale, tmp_path):
    p = _write(tmp_path, [UNITS + "; Kugel \u00f8 1 R", HEADER + ",\u0394x", _row(0) + ",1.5"])
    d = scenarios_oracle.read_trajectory_csv(p, "paper_free")
    assert list(d["columns"]["\u0394x"]) == [1.5] and d["scenario"] == "paper_free"
    doc = _doc(configs=CFG3[:1])
    doc["configurations"][0]["name"] = "Pose \u00fc"
    p = tmp_path / "m.json"
    p.write_text(json.dumps(doc, ensure_ascii=False), encoding="utf-8")
    assert matrices_oracle.read_matrices_json(p)[0]["name"] == "Pose \u00fc"


# -- check_trajectory_file ---------------------------------------------------------------------
def _export_rows(scenario):
    tr, n = ref.scenario_reference(scenario, quick=True)
    return export_mod.reference_rows(tr, len(tr.t)), n


def _csv_file(tmp_path, scenario="paper_free", rows=None, columns=None, name=None) -> Path:
    if rows is None:
        rows, _ = _export_rows(scenario)
    p = tmp_path / (name or f"{scenario}.csv")
    text = export_mod.csv_text(scenario, rows, 0)
    if columns is not None:  # keep only these columns
        lines = text.splitlines()
        keep = [export_mod.COLUMNS.index(c) for c in columns]
        hdr = next(i for i, line in enumerate(lines) if not line.startswith("#"))
        lines = lines[:hdr] + [",".join(line.split(",")[k] for k in keep)
                               for line in lines[hdr:]]
        text = "\n".join(lines) + "\n"
    p.write_text(text)
    return p


def test_trajectory_file_of_the_reference(tmp_path):
    p = _csv_file(tmp_path)
    report = files.check_trajectory_file(p, "paper_free", quick=True)
    assert report.passed and report.quick and report.implementation == str(p)
    (chk,) = report.checks
    assert chk.name == "trajectory:paper_free" and chk.value < 1e-15
    assert chk.where.endswith(" s (paper_free.csv)")
    assert chk.details["n_samples"] == 43
    cols = chk.details["per_column_max_error"]
    assert list(cols) == (list(COORDS) + [f"{c}_d" for c in COORDS]
                          + ["energy", "work", "normal_force"])
    assert max(cols.values()) < 1e-12


def test_trajectory_file_with_positions_only(tmp_path):
    p = _csv_file(tmp_path, columns=["t", *COORDS, "phi_d"])  # one rate alone: no rates
    chk = files.check_trajectory_file(p, "paper_free", quick=True).checks[0]
    assert chk.passed and list(chk.details["per_column_max_error"]) == list(COORDS)


@pytest.mark.parametrize("i", range(9))
def test_trajectory_file_wrong_in_one_coordinate_at_the_last_checked_row(no_diagnosis, tmp_path, i):
    rows, n = _export_rows("paper_free")
    assert len(rows) > n  # the file goes on past the window
    bad = rows.copy()
    bad[n - 1, 1 + i] += 2e-4
    bad[n:, 1 + i] += 1.0  # after the window: ignored
    chk = files.check_trajectory_file(_csv_file(tmp_path, rows=bad), "paper_free",
                                      quick=True).checks[0]
    assert chk.status == "fail" and chk.quantity == TRAJ_LABEL[i]
    assert chk.value == pytest.approx(2e-4, rel=1e-6)
    assert chk.note == "first divergence at t = 0.42 s"
    assert chk.details["per_column_max_error"][COORDS[i]] == pytest.approx(2e-4, rel=1e-6)
    # the rate of that coordinate is reported too
    bad = rows.copy()
    bad[n - 1, 10 + i] += 0.125
    bad[n:, 10 + i] += 1.0
    chk = files.check_trajectory_file(_csv_file(tmp_path, rows=bad), "paper_free",
                                      quick=True).checks[0]
    assert chk.details["per_column_max_error"][f"{COORDS[i]}_d"] == pytest.approx(0.125, rel=1e-9)


def test_trajectory_file_energy_up_to_a_constant_and_extra_columns(tmp_path):
    for scenario in ("paper_free", "paper_single"):  # energy(0) != 0; energy not constant
        rows, n = _export_rows(scenario)
        bad = rows.copy()
        bad[:, 19] += 5.0  # another zero of potential energy
        bad[1, 19] += 0.1
        bad[5, 19] += 0.3
        bad[3, 20] += 0.0625  # work
        bad[n - 1, 21] -= 0.5  # normal force, last checked row
        bad[n:, 20:] += 9.0  # after the window
        chk = files.check_trajectory_file(_csv_file(tmp_path, scenario, rows=bad), scenario,
                                          quick=True).checks[0]
        cols = chk.details["per_column_max_error"]
        assert cols["energy"] == pytest.approx(0.3, rel=1e-9), scenario
        assert cols["work"] == pytest.approx(0.0625, rel=1e-9)
        assert cols["normal_force"] == pytest.approx(0.5, rel=1e-9)
        assert chk.passed  # positions are right


def _first_data_row(p) -> int:
    """File line number of the first data row."""
    lines = p.read_text().splitlines()
    return 2 + next(i for i, line in enumerate(lines) if not line.startswith("#"))


def test_trajectory_file_time_grid(no_diagnosis, tmp_path):
    """The grid rule of trajectory files: from 0 (to 1e-9 s), increasing, within t_end, <= 0.05 s
    apart; times beyond the check horizon are not checked; off-grid times are accepted."""
    rows, n = _export_rows("paper_free")
    ok = rows.copy()
    ok[0, 0] = 1e-9  # within 1e-9 s
    ok[n:, 0] += 0.005  # after the window: not checked (still increasing, <= 0.05 s apart)
    chk = files.check_trajectory_file(_csv_file(tmp_path, rows=ok), "paper_free",
                                      quick=True).checks[0]
    assert chk.passed and chk.details["n_samples"] == n and chk.details["horizon_s"] == 0.42
    bad = rows.copy()
    bad[0, 0] = 2e-9
    p = _csv_file(tmp_path, rows=bad)
    r0 = _first_data_row(p)
    assert _raises(p, files.check_trajectory_file, "paper_free", quick=True) == (
        f"{p}: row {r0}, column t: the first sample is at t = 2e-09 s; the samples must start "
        "at t = 0 (to 1e-09 s)")
    bad = rows.copy()
    bad[7, 0] = bad[6, 0]
    p = _csv_file(tmp_path, rows=bad)
    assert _raises(p, files.check_trajectory_file, "paper_free", quick=True) == (
        f"{p}: row {r0 + 7}, column t: t = 0.06 s does not increase (the row before has "
        "t = 0.06 s)")
    bad = np.delete(rows, range(6, 12), axis=0)  # 0.05 -> 0.12 s
    p = _csv_file(tmp_path, rows=bad)
    assert _raises(p, files.check_trajectory_file, "paper_free", quick=True) == (
        f"{p}: row {r0 + 6}, column t: t jumps from 0.05 to 0.12 s; samples must be at most "
        "0.05 s apart")
    t = np.append(np.arange(301) / 100, 3.0 + 2e-9)  # paper_free ends at 3 s (to 1e-9 s)
    bad = np.column_stack([t, np.repeat(rows[:1, 1:], len(t), axis=0)])
    p = _csv_file(tmp_path, rows=bad)
    assert _raises(p, files.check_trajectory_file, "paper_free", quick=True) == (
        f"{p}: row {r0 + 301}, column t: t = 3.000000002 s is beyond the scenario's end (3 s)")


def test_trajectory_file_length(tmp_path):
    rows, n = _export_rows("paper_free")
    assert files.check_trajectory_file(_csv_file(tmp_path, rows=rows[:n]), "paper_free",
                                       quick=True).passed  # exactly the window
    chk = files.check_trajectory_file(_csv_file(tmp_path, rows=rows[:n - 1]), "paper_free",
                                      quick=True).checks[0]
    assert chk.passed and chk.details["horizon_s"] == 0.41  # a shorter file: its own horizon
    assert chk.details["profile"]["horizon_s"] == 0.41
    p = _csv_file(tmp_path, rows=rows[:0])
    assert _raises(p, files.check_trajectory_file, "paper_free", quick=True) == (
        f"{p}: row {_first_data_row(p) - 1}, column t: the file has no data rows (samples from "
        "t = 0 s, at most 0.05 s apart, are needed)")
    p = _csv_file(tmp_path, rows=rows[:1])
    assert _raises(p, files.check_trajectory_file, "paper_free", quick=True) == (
        f"{p}: row {_first_data_row(p)}, column t: only the sample at t = 0: the check needs "
        "samples after it (at most 0.05 s apart)")


def test_trajectory_file_scenario(tmp_path):
    p = _csv_file(tmp_path)
    assert _raises(p, files.check_trajectory_file, "double_half", quick=True) == (
        f"{p}: row 1: the header says scenario=paper_free, checked as double_half")
    # an unknown scenario is a ParameterError (naming it) before the file is read
    with pytest.raises(ParameterError, match="unknown scenario 'no_such_scenario'"):
        files.check_trajectory_file(p, "no_such_scenario")
    with pytest.raises(ParameterError, match="unknown scenario 'no_such_scenario'"):
        files.check_trajectory_file(tmp_path / "missing.csv", "no_such_scenario")


def test_trajectory_file_horizon_follows_quick(tmp_path, monkeypatch):
    p = _csv_file(tmp_path)
    real, seen = ref.scenario_reference, []

    def scenario_reference(name, quick=False, **kw):
        seen.append(quick)
        return real(name, True, **kw)
    monkeypatch.setattr(ref, "scenario_reference", scenario_reference)
    assert not files.check_trajectory_file(p, "paper_free").quick
    assert files.check_trajectory_file(p, "paper_free", quick=True).quick
    assert seen == [False, True] and all(type(q) is bool for q in seen)


# == matrices/oracle.py: matrices JSON ==========================================================
def _doc(configs=CFG3, energy=True, constraint=True) -> dict:
    out = []
    for c in configs:
        e = {"name": c.name, "q": c.q.tolist(), "qd": c.qd.tolist(),
             "M": L.mass_matrix(c.q).tolist(),
             "bias": (L.coriolis(c.q, c.qd) + L.gravity(c.q)).tolist(),
             "gravity": L.gravity(c.q).tolist()}
        if energy:
            e["energy"] = L.energy(c.q, c.qd) + 3.0
        if constraint:
            e["constraint_matrix"] = (2 * L.constraint_matrix(c.q)).tolist()
        out.append(e)
    return {"configurations": out}


def _json(tmp_path, doc, name="m.json") -> Path:
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def test_matrices_file_passes_and_names_rows(tmp_path):
    p = _json(tmp_path, _doc())
    report = files.check_matrices_file(p)
    assert report.implementation == str(p) and report.passed
    assert [c.name for c in report.checks] == list(KINDS)
    assert all(c.status == "pass" for c in report.checks)
    assert report["gravity"].where.startswith("config '")
    entries = matrices_oracle.read_matrices_json(p)
    assert [e["name"] for e in entries] == [c.name for c in CFG3]
    assert entries[1]["M"].shape == (9, 9) and entries[1]["energy"].shape == ()
    assert np.array_equal(entries[2]["q"], CFG3[2].q)


def test_matrices_file_where_and_default_names(no_diagnosis, tmp_path):
    doc = _doc()
    del doc["configurations"][1]["name"]
    doc["configurations"][1]["gravity"][6] += 1e-6
    report = files.check_matrices_file(_json(tmp_path, doc))
    chk = report["gravity"]
    assert chk.status == "fail" and chk.quantity == "G[6] (a2)"
    assert chk.where == "config '#1' (row 1 of m.json)"
    assert chk.details["worst_config"] == "#1"


@pytest.mark.parametrize("i", range(9))
def test_matrices_file_wrong_in_one_coordinate(no_diagnosis, tmp_path, i):
    doc = _doc()
    doc["configurations"][2]["M"][i][i] += 1e-7
    doc["configurations"][2]["bias"][i] -= 1e-7
    doc["configurations"][2]["constraint_matrix"][0][i] += 1e-6
    report = files.check_matrices_file(_json(tmp_path, doc))
    assert report["mass_matrix"].status == "fail"
    assert report["mass_matrix"].quantity == f"M[{i},{i}] ({COORDS[i]}, {COORDS[i]})"
    assert report["bias"].status == "fail" and report["bias"].quantity == f"b[{i}] ({COORDS[i]})"
    assert report["constraint"].status == "fail"
    assert report["gravity"].status == "pass" and report["energy"].status == "pass"


def test_matrices_file_optional_fields(no_diagnosis, tmp_path):
    doc = _doc(constraint=False)
    del doc["configurations"][1]["energy"]
    report = files.check_matrices_file(_json(tmp_path, doc))
    assert report.passed
    assert (report["energy"].status, report["energy"].note) == (
        "skip", "'energy' not in every configuration")
    assert (report["constraint"].status, report["constraint"].note) == (
        "skip", "'constraint_matrix' not in every configuration")
    doc = _doc()
    del doc["configurations"][0]["energy"]  # optional fields after it are still read
    assert matrices_oracle.read_matrices_json(_json(tmp_path, doc))[0]["constraint_matrix"].shape == (2, 9)
    report = files.check_matrices_file(_json(tmp_path, doc))
    assert report["energy"].status == "skip" and report["constraint"].status == "pass"
    doc = _doc()
    doc["configurations"][0]["energy"] += 1e-6  # one configuration's energy off
    assert files.check_matrices_file(_json(tmp_path, doc))["energy"].status == "fail"


def test_matrices_file_energy_needs_two_configurations(tmp_path):
    doc = _doc(configs=CFG3[:1])
    doc["configurations"][0]["energy"] = 1234.5  # any single value matches up to a constant
    report = files.check_matrices_file(_json(tmp_path, doc))
    assert report["energy"].status == "skip"
    assert report["energy"].note == ("energy is compared up to a constant: it needs at least "
                                     "2 configurations")
    assert report["gravity"].status == "pass" and report["constraint"].status == "pass"
    assert files.check_matrices_file(_json(tmp_path, _doc(configs=CFG3[:2])))["energy"].passed


_C = "row 1 (configurations[1])"


@pytest.mark.parametrize("edit,where,what", [
    *[(lambda d, f=f: d["configurations"][1].pop(f), f"{_C}, column {f}", "missing field")
      for f in ("q", "qd", "M", "bias", "gravity")],
    (lambda d: d["configurations"][1].__setitem__("q", [0.0] * 8), f"{_C}, column q",
     "expected shape (9,), got (8,)"),
    (lambda d: d["configurations"][1].__setitem__("qd", [[0.0] * 9]), f"{_C}, column qd",
     "expected shape (9,), got (1, 9)"),
    (lambda d: d["configurations"][1].__setitem__("M", [[0.0] * 8] * 9), f"{_C}, column M",
     "expected shape (9, 9), got (9, 8)"),
    (lambda d: d["configurations"][1].__setitem__("M", [[0.0] * 9] * 10), f"{_C}, column M",
     "expected shape (9, 9), got (10, 9)"),
    (lambda d: d["configurations"][1].__setitem__("bias", [0.0] * 10), f"{_C}, column bias",
     "expected shape (9,), got (10,)"),
    (lambda d: d["configurations"][1].__setitem__("gravity", 0.0), f"{_C}, column gravity",
     "expected shape (9,), got ()"),
    (lambda d: d["configurations"][1].__setitem__("energy", [1.0]), f"{_C}, column energy",
     "expected shape (), got (1,)"),
    (lambda d: d["configurations"][1].__setitem__("constraint_matrix", [[0.0] * 2] * 9),
     f"{_C}, column constraint_matrix", "expected shape (2, 9), got (9, 2)"),
    (lambda d: d["configurations"][1].__setitem__("M", "abc"), f"{_C}, column M",
     "expected numbers of shape (9, 9)"),
    (lambda d: d["configurations"][1].__setitem__("q", [[1.0, 2.0], [3.0]]), f"{_C}, column q",
     "expected numbers of shape (9,)"),
    (lambda d: d["configurations"][1].__setitem__("gravity", {"a": 1}), f"{_C}, column gravity",
     "expected numbers of shape (9,)"),
    (lambda d: d["configurations"][1]["bias"].__setitem__(3, None), f"{_C}, column bias",
     "NaN or infinity at index (3,)"),
    (lambda d: d["configurations"][1]["M"][2].__setitem__(5, math.nan), f"{_C}, column M",
     "NaN or infinity at index (2, 5)"),
    (lambda d: d["configurations"][1]["constraint_matrix"][1].__setitem__(8, -math.inf),
     f"{_C}, column constraint_matrix", "NaN or infinity at index (1, 8)"),
    (lambda d: d["configurations"][1].__setitem__("energy", math.inf), f"{_C}, column energy",
     "NaN or infinity at index ()"),
    (lambda d: d["configurations"][1]["q"].__setitem__(1, 0.0), f"{_C}, column q",
     "theta = 0 is at gimbal lock"),
    (lambda d: d["configurations"][1]["q"].__setitem__(1, math.pi), f"{_C}, column q",
     "theta = 3.14 is at gimbal lock"),
    (lambda d: d["configurations"].__setitem__(1, [1, 2]), f"{_C}", "expected an object"),
    (lambda d: d.pop("configurations"), "column configurations",
     "expected an object with a non-empty list 'configurations'"),
    (lambda d: d.__setitem__("configurations", []), "column configurations",
     "expected an object with a non-empty list 'configurations'"),
    (lambda d: d.__setitem__("configurations", {"a": 1}), "column configurations",
     "expected an object with a non-empty list 'configurations'"),
])
def test_bad_matrices_file(tmp_path, edit, where, what):
    doc = _doc()
    edit(doc)
    p = _json(tmp_path, doc)
    assert _raises(p, files.check_matrices_file) == f"{p}: {where}: {what}"


@pytest.mark.parametrize("token,index", [("NaN", "(4,)"), ("Infinity", "(4,)"),
                                         ("-Infinity", "(4,)"), ("1e999", "(4,)")])
def test_matrices_file_non_finite_json_tokens(tmp_path, token, index):
    doc = _doc()
    doc["configurations"][0]["gravity"][4] = "@"
    p = _json(tmp_path, json.dumps(doc).replace('"@"', token))
    assert _raises(p, matrices_oracle.read_matrices_json) == (
        f"{p}: row 0 (configurations[0]), column gravity: NaN or infinity at index {index}")


def test_matrices_file_theta_just_off_gimbal_lock_is_read(tmp_path):
    doc = _doc()
    theta = math.asin(1e-6)
    doc["configurations"][0]["q"][1] = theta
    entries = matrices_oracle.read_matrices_json(_json(tmp_path, doc))
    assert entries[0]["q"][1] == theta
    if math.sin(theta) == 1e-6:  # exactly the bound: allowed
        doc["configurations"][0]["q"][1] = np.nextafter(theta, 0)
        with pytest.raises(DataFileError, match="gimbal lock"):
            matrices_oracle.read_matrices_json(_json(tmp_path, doc))


def test_matrices_file_not_an_object_or_not_json(tmp_path):
    p = _json(tmp_path, [1, 2])
    assert _raises(p, matrices_oracle.read_matrices_json) == (
        f"{p}: column configurations: expected an object with a non-empty list "
        "'configurations'")
    p = _json(tmp_path, '{"configurations": [\n  {"q": [1, 2,,]}]}')
    assert _raises(p, matrices_oracle.read_matrices_json) == (
        f"{p}: row 2, column 15: not valid JSON (Expecting value)")
    p = tmp_path / "bad.json"
    p.write_bytes(b'{"configurations": "\xff"}')
    assert _raises(p, matrices_oracle.read_matrices_json) == (
        f"{p}: cannot read the file (not UTF-8 text)")
    p = tmp_path / "missing.json"
    assert _raises(p, matrices_oracle.read_matrices_json) == (
        f"{p}: cannot read the file (No such file or directory)")
    assert issubclass(DataFileError, CrossvalError)


def test_trajectory_file_with_a_normal_force_clamped_at_zero_gets_its_lift_off(tmp_path):
    """A one-sided contact's normal force falls to 0 at lift-off and stays there (an LCP
    library's): the file's lift-off is that first zero after contact, the reference's own time
    here, and the one-line message states it."""
    rows, _ = _export_rows("paper_free")
    rows = np.array(rows, dtype=float)
    k = export_mod.COLUMNS.index("normal_force")
    first_negative = float(rows[np.flatnonzero(rows[:, k] < 0)[0], 0])  # the bilateral reference's
    rows[:, k] = np.maximum(rows[:, k], 0.0)
    chk = files.check_trajectory_file(_csv_file(tmp_path, rows=rows), "paper_free",
                                      quick=True).checks[0]
    lift = chk.details["profile"]["lift_off"]
    assert (lift["source"], lift["rule"]) == ("normal_force column", "first N < 0, or N = 0 after contact")
    assert lift["submission_s"] == first_negative == pytest.approx(0.432, abs=0.02)
    assert f"lift-off {first_negative:.4g} s by its normal_force column" in chk.message
    # a column written as 0 (no contact in it) is not read as a lift-off at t = 0
    rows[:, k] = 0.0
    chk = files.check_trajectory_file(_csv_file(tmp_path, rows=rows, name="zero.csv"),
                                      "paper_free", quick=True).checks[0]
    assert chk.details["profile"]["lift_off"]["source"] == "reference"
    assert "lift-off" not in chk.message


class _FirstOrder:
    """A fixed-step model whose only error is first order in its time step: the exact
    reference with the contact point displaced by C dt t along x (C in R per s per s)."""

    C = 2.0

    def simulate(self, scenario, t, dt=1e-3):
        from crossval.grading.tiers import reference_at

        q = reference_at(scenario, t).q.copy()
        q[:, 3] += self.C * dt * np.asarray(t)
        return q


def test_a_first_order_time_step_error_gets_its_order_and_the_dt_of_each_tier():
    """The failing check is run again at dt/2 and dt/4: the fitted order is 1, each dt's grade
    is the one its error C dt t_end gives against the tier bounds, and the dt named for the
    next tier does reach it (run at that dt, just below and just above)."""
    from crossval.families.scenarios import oracle as scen
    from crossval.grading import tiers as grading

    impl = _FirstOrder()
    chk = scen.run_trajectory_check(impl, "paper_free", quick=True)
    s = chk.details["time_step"]
    t_end = chk.details["horizon_s"]
    assert s["dt_s"] == [1e-3, 5e-4, 2.5e-4]
    # path error C dt t (R = 1): its largest value, at t_end
    assert s["error"] == pytest.approx([impl.C * dt * t_end for dt in s["dt_s"]], rel=1e-9)
    assert s["order"] == pytest.approx(1.0, abs=1e-6)
    tier_bound = grading.tier_bounds()
    expected = [next(n for n in grading.TIERS if impl.C * dt * t_end <= tier_bound[n])
                for dt in s["dt_s"]]
    assert s["grade"] == expected == ["contact"] * 3
    assert s["next_tier"] == "tight_contact"
    dt_next = tier_bound["tight_contact"] / (impl.C * t_end)  # where C dt t_end meets the bound
    assert s["dt_for_next_tier_s"] == pytest.approx(dt_next, rel=1e-6)
    for factor, grade in ((0.99, "tight_contact"), (1.01, "contact")):
        impl_dt = _FirstOrder()
        impl_dt.simulate = lambda sc, t, dt=dt_next * factor, f=impl.simulate: f(sc, t, dt)
        got = scen.run_trajectory_check(impl_dt, "paper_free", quick=True, tier="contact")
        assert got.details["profile"]["grade"] == grade
    assert chk.diagnosis.startswith("time step: order 1 in dt (fitted 1.00); dt 0.001 s: contact")
    assert f"dt <= {dt_next:.2g} s reaches tight_contact" in chk.diagnosis


def test_no_time_step_study_without_a_default_dt():
    """simulate without a dt keyword (or a dt without a usable default) is not re-run."""
    from crossval.families.scenarios import oracle as scen

    class NoDefault(_FirstOrder):
        def simulate(self, scenario, t, dt=None):
            return _FirstOrder.simulate(self, scenario, t, 1e-3)

    assert scen.default_dt(NoDefault()) is None and scen.default_dt(_FirstOrder()) == 1e-3
    chk = scen.run_trajectory_check(NoDefault(), "paper_free", quick=True)
    assert not chk.passed and "time_step" not in chk.details


@pytest.mark.parametrize("scenario", ["paper_single", "paper_double"])
def test_a_trajectory_file_with_two_pendulum_columns_swapped_is_named(tmp_path, scenario):
    """The file's columns a3 and a4 (and their rates) exchanged: "pendulums_permuted", with the
    order the file holds them in."""
    rows, _ = _export_rows(scenario)
    rows = np.array(rows, dtype=float)
    cols = [export_mod.COLUMNS.index(c) for c in ("a3", "a4", "a3_d", "a4_d")]
    assert np.max(np.abs(rows[:, cols[0]] - rows[:, cols[1]])) > 1e-3  # the swap shows
    rows[:, cols] = rows[:, [cols[1], cols[0], cols[3], cols[2]]]
    chk = files.check_trajectory_file(_csv_file(tmp_path, scenario, rows=rows), scenario,
                                      quick=True).checks[0]
    assert not chk.passed
    (d,) = chk.details["diagnoses"]
    assert (d["name"], d["pendulum_order"]) == ("pendulums_permuted", [1, 2, 4, 3])
    assert "the file's a1, a2, a3, a4 are the reference's a1, a2, a4, a3" in chk.diagnosis


def test_the_report_marks_the_columns_it_does_not_grade():
    """The grade is the states' (path, orientation, pendulums): a failing trajectory's rates,
    energy, work and normal force are listed apart, as reported only (a normal force written as
    0 is no alarm)."""
    cols = {"x": 0.5, "a1": 0.25, "x_d": 1.0, "energy": 2.0, "normal_force": 19.6}
    r = checks.Report("impl", [OracleCheck("trajectory:paper_free", "fail", 0.5, 1e-7,
                                           "oracle_tier_exact", "contact path (x, y)", "t = 1 s",
                                           details={"per_column_max_error": cols})])
    line = next(ln for ln in checks.format_report(r).splitlines() if "per-column" in ln)
    assert line.strip() == ("per-column max error: x 0.5, a1 0.25; not graded, reported only: "
                            "x_d 1, energy 2, normal_force 20")
