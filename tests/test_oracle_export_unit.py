"""Unit tests of the oracle export (crossval/oracle/export.py), piece by piece and fast: fake
verifiers built on the Lagrangian (exact, or off by a known amount), the expected numbers and
messages written here or recomputed with numpy from the Lagrangian's own functions, and the
written files read back with the json and csv modules."""

from __future__ import annotations

import csv
import importlib
import io
import json
import math
from concurrent.futures import Future
from types import SimpleNamespace

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.checks import tolerances as table
from crossval.errors import CrossvalError, ParameterError
from crossval.families.derivatives import oracle as derivatives_oracle
from crossval.foundations.params import PAPER, PROTOTYPE
from crossval.foundations.scenarios import SCENARIOS
from crossval.grading import reference as ref
from crossval.grading.bounds import ORACLE_TOLERANCES, tolerance

E = importlib.import_module("crossval.oracle.export")  # the package's `export` is the function

ORACLE_NAMES = [t.quantity for t in ORACLE_TOLERANCES]


class FakePin:
    """A verifier that answers with the Lagrangian of ``params``, each answer changed by
    ``change[(what, configuration index)]`` (a function of the exact answer)."""

    def __init__(self, name="pinocchio", exact=True, params=PAPER, configs=(), change=None,
                 constraint=True):
        self.name, self.params, self.configs = name, params, list(configs)
        self.capabilities = SimpleNamespace(exact_rolling=exact)
        self.change = change or {}
        self.simulated = []
        if constraint:
            self.constraint_matrix = self._constraint_matrix

    def _changed(self, what, q, value):
        for k, c in enumerate(self.configs):
            if (what, k) in self.change and np.array_equal(c.q, q):
                return self.change[(what, k)](value)
        return value

    def mass_matrix(self, q):
        return self._changed("M", q, L.mass_matrix(q, self.params))

    def bias(self, q, qd):
        return self._changed("b", q, ref.bias(q, qd, self.params))

    def gravity(self, q):
        return self._changed("G", q, L.gravity(q, self.params))

    def _constraint_matrix(self, q):
        return self._changed("A", q, L.constraint_matrix(q, self.params))


def _configs(n=3):
    """n configurations of distinct q (paper_pose and paper_pose_at_rest share theirs)."""
    return ref.configurations(True)[1:1 + n]


# -- small pieces ---------------------------------------------------------------------------------
def test_numbers_are_written_by_repr_and_zero_as_0():
    assert [E._f(v) for v in (0, 0.0, -0.0, 1, 1.5, np.float64(0.1), -2.5e-17)] == \
        ["0", "0", "0", "1.0", "1.5", "0.1", "-2.5e-17"]


def test_verify_mode_accepts_the_three_modes_and_the_booleans():
    assert [E._verify_mode(v) for v in ("samples", "integration", "none", True, False)] == \
        ["samples", "integration", "none", "samples", "none"]
    with pytest.raises(ParameterError) as e:
        E._verify_mode("all")
    assert str(e.value) == "--verify: 'all' is not one of samples, integration, none"


def test_verifier_is_the_first_exact_rolling_engine_that_loads(monkeypatch):
    import crossval.engines as engines

    exact = {"a": True, "b": False, "c": True, "d": True}
    got = []
    monkeypatch.setattr(engines, "capabilities", lambda n: SimpleNamespace(exact_rolling=exact[n]))
    monkeypatch.setattr(engines, "get_engine", lambda n, p: got.append((n, p)) or n)
    monkeypatch.setattr(engines, "available_engines",
                        lambda: {"a": "not installed", "b": None, "c": None, "d": None})
    assert E.verifier_engine(PROTOTYPE) == "c" and got == [("c", PROTOTYPE)]
    monkeypatch.setattr(engines, "available_engines", lambda: {"a": "no", "b": None})
    assert E.verifier_engine() == "b" and got[-1] == ("b", PAPER)
    monkeypatch.setattr(engines, "available_engines", lambda: {"a": "no", "c": "no"})
    assert E.verifier_engine() is None and len(got) == 2


def test_generator_text_says_what_was_verified():
    src = (f"crossval.lagrangian (DOP853, rtol {L.DEFAULT_RTOL:g}, atol {L.DEFAULT_ATOL:g})")
    assert src == "crossval.lagrangian (DOP853, rtol 1e-12, atol 1e-14)"
    exact, loose = FakePin("eng"), FakePin("soft", exact=False)
    assert E._generator_text(None) == src + ", unverified"
    assert E._generator_text(exact, "none") == src + ", unverified"
    assert E._generator_text(loose, "samples") == src + ", verified against soft (matrices only)"
    assert E._generator_text(exact) == src + (", verified against eng (matrices, and the "
                                              "equations of motion at every exported sample)")
    assert E._generator_text(exact, "integration") == src + (
        ", verified against eng (matrices, the equations of motion at every exported sample, "
        "and its own integration of every scenario)")


def test_block_error_is_relative_to_the_largest_exact_entry():
    assert E._block_error([[1.0, 2.0]], [[1.0, 4.0]]) == 0.5
    assert E._block_error([1.0, -3.0], [2.0, -2.0]) == 0.5
    assert E._block_error([0.0, 3.0], [0.0, 0.0]) == 3.0  # exact vanishes: absolute
    assert E._block_error([1, 2], [1, 2]) == 0.0
    assert E._block_error(["1.5", "2"], [1.0, 4.0]) == 0.5  # any array of numbers
    assert E._block_error([1.5, 2.0], ["1", "4"]) == 0.5


def test_reference_rows_are_the_csv_columns_up_to_n():
    k = np.arange(4.0)
    tr = SimpleNamespace(t=k, q=np.outer(k, np.ones(9)) + np.arange(9), qd=-np.outer(k, np.ones(9)),
                         energy=k + 100, work=k + 200, normal_force=k + 300)
    rows = E.reference_rows(tr, 3)
    assert rows.shape == (3, len(E.COLUMNS)) == (3, 22)
    assert rows[2].tolist() == [2.0] + [2.0 + j for j in range(9)] + [-2.0] * 9 + [102, 202, 302]
    assert E.COLUMNS[:5] == ["t", "phi", "theta", "psi", "x"] and E.COLUMNS[10] == "phi_d"
    assert E.COLUMNS[-3:] == ["energy", "work", "normal_force"]


# -- the matrices ---------------------------------------------------------------------------------
def _bound(k):
    return table.bound(k, "pinocchio")


@pytest.mark.parametrize("what, key", [("M", "mass_matrix"), ("b", "bias"), ("G", "gravity")])
def test_matrices_disagreement_names_the_matrix_and_configuration(what, key):
    """1e-3 relative off (by the error's definition) at the second configuration only."""
    configs = _configs()
    c = configs[1]
    G = L.gravity(c.q, PAPER)
    scale = {"M": None, "b": np.linalg.norm(ref.bias(c.q, c.qd)) + np.linalg.norm(G),
             "G": np.linalg.norm(G) + PAPER.m * PAPER.g * PAPER.r_p}[what]
    e1 = np.eye(9)[5]
    change = {"M": lambda v: v * (1 + 1e-3), "b": lambda v: v + 1e-3 * scale * e1,
              "G": lambda v: v + 1e-3 * scale * e1}[what]
    E._verify_matrices(FakePin(configs=configs), configs)  # exact: passes
    with pytest.raises(CrossvalError) as e:
        E._verify_matrices(FakePin(configs=configs, change={(what, 1): change}), configs)
    assert str(e.value) == (f"oracle export: pinocchio and the Lagrangian disagree on {key} at "
                            f"configuration {c.name!r}: 1.000e-03 > {_bound(key):.0e}; nothing "
                            "written")


def test_matrices_error_at_the_bound_passes(monkeypatch):
    configs = _configs(2)
    seen = []

    def at_bound(kind, got, exact, G, params):
        seen.append((kind, params))
        return _bound(kind)

    monkeypatch.setattr(E, "relative_error", at_bound)
    monkeypatch.setattr(E, "rowspace_distance", lambda a, r: tolerance("oracle_constraint").bound)
    E._verify_matrices(FakePin(configs=configs), configs)
    assert seen == [(k, PAPER) for _ in configs for k in ("mass_matrix", "bias", "gravity")]


@pytest.mark.parametrize("key", ["mass_matrix", "bias", "gravity"])
def test_matrices_bound_is_the_verifiers_own_row(monkeypatch, key):
    """A row of the table for the verifier's engine (tighter than the "*" row) is the one
    applied, and the message gives it."""
    import dataclasses

    row = dataclasses.replace(table.tolerance(key), engine="strict", bound=1e-30)
    monkeypatch.setitem(table.TOLERANCES, (key, "strict", "*"), row)
    configs = _configs(1)
    monkeypatch.setattr(E, "relative_error", lambda kind, *a: 1e-20 if kind == key else 0.0)
    E._verify_matrices(FakePin("other", constraint=False), configs)
    with pytest.raises(CrossvalError) as e:
        E._verify_matrices(FakePin("strict", constraint=False), configs)
    assert str(e.value).endswith(f"disagree on {key} at configuration {configs[0].name!r}: "
                                 "1.000e-20 > 1e-30; nothing written")


def test_matrices_given_as_any_array_of_numbers():
    configs = _configs(2)
    as_objects = {("A", k): (lambda a: np.array(a, dtype=object)) for k in range(2)}
    E._verify_matrices(FakePin(configs=configs, change=as_objects), configs)
    as_text = {("A", k): (lambda a: a.astype(str)) for k in range(2)}
    E._verify_matrices(FakePin(configs=configs, change=as_text), configs)


def test_matrices_of_another_robot_are_its_own():
    configs = _configs(2)
    E._verify_matrices(FakePin(params=PROTOTYPE), configs, PROTOTYPE)
    with pytest.raises(CrossvalError, match="disagree on mass_matrix at configuration 'paper_pose_at_rest'"):
        E._verify_matrices(FakePin(params=PAPER), configs, PROTOTYPE)


def test_contact_jacobian_checked_by_row_space_at_the_worst_configuration():
    configs = _configs()
    mix = np.array([[2.0, 1.0], [-1.0, 3.0]])  # an invertible row combination: same row space
    E._verify_matrices(FakePin(configs=configs, change={("A", 0): lambda a: mix @ a}), configs)
    E._verify_matrices(FakePin(constraint=False, configs=configs,
                               change={("A", 0): lambda a: 2 * a + 1}), configs)  # not asked
    bad = {("A", 0): lambda a: a + 1e-9 * np.ones_like(a), ("A", 2): lambda a: a + 1e-3}
    with pytest.raises(CrossvalError) as e:
        E._verify_matrices(FakePin(configs=configs, change=bad), configs)
    msg = str(e.value)
    assert msg.startswith("oracle export: pinocchio's contact Jacobian and the Lagrangian's A "
                          f"disagree at configuration {configs[2].name!r}: ")
    assert msg.endswith(" > 1e-10; nothing written")


def test_contact_jacobian_nan_distance_never_passes(monkeypatch):
    configs = _configs()
    errs = iter([1e-12, math.nan, 1e-11])
    monkeypatch.setattr(E, "rowspace_distance", lambda a, r: next(errs))
    with pytest.raises(CrossvalError, match=f"configuration {configs[1].name!r}: inf > 1e-10"):
        E._verify_matrices(FakePin(), configs)


# -- the accelerations at the exported samples ---------------------------------------------------
def _expected_acceleration_error(tr, n, tau, d, params):
    """max_k |W dqdd| / (|W qdd| + g / R), dqdd the constrained response to a bias error d:
    -(P M^-1) d with P = I - M^-1 A^T (A M^-1 A^T)^-1 A (not the KKT solve)."""
    w = np.array([1, 1, 1, 1 / params.R, 1 / params.R, 1, 1, 1, 1])
    worst = []
    for k in range(n):
        q, qd = tr.q[k], tr.qd[k]
        Mi = np.linalg.inv(L.mass_matrix(q, params))
        A = L.constraint_matrix(q, params)
        P = np.eye(9) - Mi @ A.T @ np.linalg.inv(A @ Mi @ A.T) @ A
        dqdd = -P @ Mi @ d(k)
        qdd = L.accelerations(q, qd, tau, params)
        worst.append(np.linalg.norm(w * dqdd) / (np.linalg.norm(w * qdd) + params.g / params.R))
    return max(worst), worst


class BiasOffPin(FakePin):
    """The bias off by d(k) at the trajectory's k-th sample."""

    def __init__(self, tr, d, **kw):
        super().__init__(**kw)
        self.tr, self.d = tr, d

    def bias(self, q, qd):
        k = int(np.flatnonzero(np.all(self.tr.q == q, axis=1))[0])
        return ref.bias(q, qd, self.params) + self.d(k)


@pytest.mark.parametrize("params", [PAPER, PROTOTYPE], ids=["paper", "prototype"])
def test_sample_acceleration_error_is_the_constrained_response(params):
    tr = ref.reference_trajectory("paper_single", 0.5, params=params)
    tau = SCENARIOS["paper_single"].tau
    assert E.sample_acceleration_error(FakePin(params=params), tr, 6, tau, params) < 1e-13
    scale = params.m * params.g * params.r_p

    def d(k):
        return scale * 1e-6 * 10.0 ** k * np.array([0.3, -0.2, 0.1, 0.5, -0.7, 0.4, 0.0, 0.2, -0.1])

    pin = BiasOffPin(tr, d, params=params)
    expected, per = _expected_acceleration_error(tr, 4, tau, d, params)
    assert per[-1] > 1.5 * per[-2]  # the last sample is the worst: the max, not the first
    assert E.sample_acceleration_error(pin, tr, 4, tau, params) == pytest.approx(expected,
                                                                                  rel=1e-6)
    assert E.sample_acceleration_error(pin, tr, 3, tau, params) == pytest.approx(
        max(per[:3]), rel=1e-6)


def test_sample_acceleration_error_of_a_damped_robot():
    """Damping enters the generalised forces: the verifier's accelerations include the robot's."""
    import dataclasses

    damped = dataclasses.replace(PAPER, name="damped", b_roll=0.3, b_motor=0.05)
    tr = ref.reference_trajectory("paper_free", 0.5, params=damped)
    assert E.sample_acceleration_error(FakePin(params=damped), tr, 5, np.zeros(4), damped) < 1e-13


# -- one scenario -------------------------------------------------------------------------------
def test_scenario_data_verified_records_what_was_checked(monkeypatch):
    tr = ref.reference_trajectory("paper_free", 0.5)
    n, n_check = ref.export_horizon(tr), ref.check_horizon(tr)
    seen = {}

    def acc(pin, traj, nn, tau, params):
        seen["acc"] = (traj, nn, tuple(tau), params)
        return 2e-10

    monkeypatch.setattr(E, "sample_acceleration_error", acc)
    out = E._scenario_data("paper_free", 0.5, FakePin(), PAPER, "samples")
    assert np.array_equal(out[0].q, tr.q) and out[1:3] == (n, n_check)
    assert np.array_equal(seen["acc"][0].q, tr.q) and seen["acc"][1:] == (n, (0.0,) * 4, PAPER)
    rows = np.column_stack([tr.t, tr.q, tr.qd, tr.energy, tr.work, tr.normal_force])[:n]
    assert np.array_equal(out[3], rows)
    drift = np.max(np.abs(tr.energy[:n] - tr.energy[0] - tr.work[:n])) / (
        (PAPER.M + 4 * PAPER.m) * PAPER.g * PAPER.R)
    assert out[4] == {"mode": "samples", "max_acceleration_error": 2e-10,
                      "energy_work_balance": pytest.approx(drift, rel=1e-9, abs=1e-18),
                      "samples_verified": n}
    assert type(out[4]["samples_verified"]) is int


def test_scenario_data_verifies_samples_by_default(monkeypatch):
    monkeypatch.setattr(E, "sample_acceleration_error", lambda *a: 0.0)
    assert E._scenario_data("paper_free", 0.5, FakePin())[4]["mode"] == "samples"


def test_scenario_data_unverified_and_matrices_only_record_nothing_more(monkeypatch):
    monkeypatch.setattr(E, "sample_acceleration_error", lambda *a: 1.0)  # never asked
    tr = ref.reference_trajectory("paper_free", 0.5)
    for pin, mode, expected in ((None, "samples", "none"), (FakePin(), "none", "none"),
                                (FakePin(exact=False), "samples", "samples")):
        out = E._scenario_data("paper_free", 0.5, pin, PAPER, mode)
        assert out[4] == {"mode": expected} and out[3].shape == (ref.export_horizon(tr), 22)


def test_scenario_data_accelerations_at_the_bound_pass_above_fail(monkeypatch):
    lim = tolerance("oracle_export_accelerations").bound
    monkeypatch.setattr(E, "sample_acceleration_error", lambda *a: lim)
    E._scenario_data("paper_free", 0.5, FakePin(), PAPER, "samples")
    monkeypatch.setattr(E, "sample_acceleration_error", lambda *a: 1.5 * lim)
    with pytest.raises(CrossvalError) as e:
        E._scenario_data("paper_free", 0.5, FakePin("eng"), PAPER, "samples")
    assert str(e.value) == ("oracle export: eng's equations of motion and the Lagrangian's "
                            "disagree on scenario 'paper_free': acceleration error 1.500e-09 > "
                            "1e-09; nothing written")


def test_scenario_data_energy_balance_at_the_bound_passes_above_fails(monkeypatch):
    lim = table.bound("energy_drift", "lagrangian")
    seen = []
    monkeypatch.setattr(E, "sample_acceleration_error", lambda *a: 0.0)
    monkeypatch.setattr(E, "energy_drift", lambda tr, p, until: seen.append((p, until)) or lim)
    E._scenario_data("paper_free", 0.5, FakePin(), PAPER, "samples")
    n = ref.export_horizon(ref.reference_trajectory("paper_free", 0.5))
    assert seen == [(PAPER, n)]
    monkeypatch.setattr(E, "energy_drift", lambda tr, p, until: 3 * lim)
    with pytest.raises(CrossvalError) as e:
        E._scenario_data("paper_free", 0.5, FakePin(), PAPER, "samples")
    assert str(e.value) == (f"oracle export: scenario 'paper_free' breaks the energy-work "
                            f"balance: {3 * lim:.3e} > {lim:.0e}; nothing written")


class SimulatingPin(FakePin):
    """Pinocchio's own integration: the reference, angles turned by whole turns, plus
    ``offset`` at one sample and coordinate."""

    def __init__(self, tr, offset=0.0, at=(0, 3), **kw):
        super().__init__(**kw)
        self.tr, self.offset, self.at = tr, offset, at

    def simulate(self, name, t_end, n_samples):
        self.simulated.append((name, t_end, n_samples))
        q = self.tr.q.copy()
        q[:, list(ref.ANGLE_INDEX)] += 2 * np.pi * np.array([1, -1, 2, 1, -3, 1, 1])
        q[self.at] = self.tr.q[self.at] + self.offset
        return SimpleNamespace(q=q)


def test_scenario_data_integration_compares_states_modulo_whole_turns(monkeypatch):
    monkeypatch.setattr(E, "sample_acceleration_error", lambda *a: 0.0)
    tr = ref.reference_trajectory("paper_free", 0.5)
    n = ref.export_horizon(tr)
    lim = table.bound("trajectory_state", "pinocchio")
    at = (0, 3)
    assert tr.q[at] == 0.0  # x(0) = 0: the offset is exactly the bound
    pin = SimulatingPin(tr, lim, at)
    out = E._scenario_data("paper_free", 0.5, pin, PAPER, "integration")
    assert pin.simulated == [("paper_free", float(tr.t[-1]), len(tr.t))]
    assert out[4]["mode"] == "integration" and out[4]["max_state_error"] == lim
    assert E._scenario_data("paper_free", 0.5, SimulatingPin(tr, 5.0, (n, 3)), PAPER,
                            "integration")[4]["max_state_error"] < 1e-12  # after the horizon
    big = lim * 1.5
    with pytest.raises(CrossvalError) as e:
        E._scenario_data("paper_free", 0.5, SimulatingPin(tr, big, (2, 4)), PAPER, "integration")
    assert str(e.value) == (f"oracle export: pinocchio and the Lagrangian disagree on scenario "
                            f"'paper_free': state error {big:.3e} > {lim:.0e}; nothing written")
    assert "max_state_error" not in E._scenario_data("paper_free", 0.5, SimulatingPin(tr, big),
                                                     PAPER, "samples")[4]


def test_scenario_data_without_a_checkable_sample_exports_nothing(monkeypatch):
    monkeypatch.setattr(E, "sample_acceleration_error", lambda *a: 1.0)  # never asked
    for n_check, rows in ((1, None), (0, None), (2, 2)):
        monkeypatch.setattr(E.ref, "check_horizon", lambda tr, p, k=n_check: k)
        tr, n, got_check, got_rows, verification = E._scenario_data(
            "paper_free", 0.5, None if rows is None else FakePin(exact=False), PAPER, "samples")
        assert got_check == n_check and verification["mode"] in ("none", "samples")
        assert got_rows is None if rows is None else got_rows.shape[0] == n


def test_scenario_data_is_the_robots_own():
    out = E._scenario_data("paper_free", 0.5, None, PROTOTYPE, "none")
    tr = ref.reference_trajectory("paper_free", 0.5, params=PROTOTYPE)
    assert np.array_equal(out[0].q, tr.q) and out[2] == ref.check_horizon(tr, PROTOTYPE)


# -- Table 1 ------------------------------------------------------------------------------------
def test_table1_values_cells_and_seed(monkeypatch):
    from crossval.studies import table1

    calls = []
    designs = {"A": {"torque_arm": {"min": 1, "max": 2.5}, "eccentricity":
                     {"min": 0.1, "max": None, "mean": 0.2, "std_error": 0.01}},
               "B": {"torque_arm": {"max": 3.0}, "eccentricity": {"max": 0.9, "mean": None}}}
    result = {"designs": designs, "meta": {"seed": np.int64(7)}}
    monkeypatch.setattr(table1, "DESIGNS", ("A", "B"))
    monkeypatch.setattr(table1, "compute_table",
                        lambda p, n_samples, n_engine: calls.append((p, n_samples, n_engine))
                        or result)
    monkeypatch.setattr(table1, "cells", lambda r: ["cells of", r is result])
    out = E._table1(np.int64(12), PROTOTYPE)
    assert calls == [(PROTOTYPE, 12, 0)]
    sup, iso = "table1_support_closed_form", "table1_isotropic"
    assert out == {"n_samples": 12, "seed": 7, "cells": ["cells of", True], "values": [
        {"design": "A", "quantity": "torque_arm_min", "value": 1.0, "tolerance": sup},
        {"design": "A", "quantity": "torque_arm_max", "value": 2.5, "tolerance": sup},
        {"design": "A", "quantity": "eccentricity_min", "value": 0.1, "tolerance": iso},
        {"design": "A", "quantity": "eccentricity_mean", "value": 0.2, "std_error": 0.01,
         "tolerance": "3 standard errors (Monte-Carlo mean)"},
        {"design": "B", "quantity": "torque_arm_max", "value": 3.0, "tolerance": sup},
        {"design": "B", "quantity": "eccentricity_max", "value": 0.9, "tolerance": iso}]}
    assert type(out["n_samples"]) is int and type(out["seed"]) is int
    assert type(out["values"][0]["value"]) is float
    assert json.loads(json.dumps(out)) == out


# -- the CSV ------------------------------------------------------------------------------------
def test_csv_text_header_and_rows_read_back():
    rows = np.array([[0.0, *np.linspace(-1, 1, 21)], [0.01, *np.linspace(2, 3, 21)],
                     [0.02, *([0.1] * 21)]])
    text = E.csv_text("paper_free", rows, 2, PROTOTYPE)
    lines = text.split("\n")
    assert text.endswith("\n") and lines[-1] == "" and len(lines) == 5 + 3 + 1
    R = PROTOTYPE.R
    q0 = [0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    qd0 = [0.0, 0.0, -2 * math.pi, 2 * math.pi * R, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert lines[0] == "# crossval oracle data v2; scenario=paper_free; units: rad, R, s"
    assert lines[1] == f"# q0={q0}; qd0={qd0}; tau=[0.0, 0.0, 0.0, 0.0]"
    assert lines[2].startswith("# robot 'prototype': R=0.165, M=2.6, m=0.4, r_m=")
    assert "name=" not in lines[2] and ", b_roll=0.0, b_motor=0.0, I_s=" in lines[2]
    assert lines[3] == ("# samples every 0.01 s; 3 rows (until lift-off when the normal force "
                        "turns negative); checks use the first 2 (normal force >= 0.1 weight); "
                        "energy: K + U, U = sum m g (z_i - R); work: int tau . a_d dt; "
                        "normal_force: ground normal force (force units)")
    table_rows = list(csv.reader(io.StringIO("\n".join(lines[4:]))))
    assert table_rows[0] == E.COLUMNS
    assert [[float(v) for v in r] for r in table_rows[1:]] == rows.tolist()
    assert table_rows[1][0] == "0" and table_rows[3][1] == "0.1"


def test_csv_text_of_a_scenario_with_torques():
    text = E.csv_text("paper_double", np.zeros((1, 22)), 1)
    assert text.split("\n")[1].endswith("; tau=[0.0, 0.0, -1.0, -1.0]")
    assert "# robot 'paper': R=1.0, M=1.0, m=0.25," in text
    assert text.split("\n")[5] == ",".join(["0"] * 22)


# -- the pool's job -----------------------------------------------------------------------------
def test_scenario_job_loads_the_verifier_once_per_robot(monkeypatch):
    loaded, ran = [], []
    monkeypatch.setattr(E, "_WORKER", {})
    monkeypatch.setattr(E, "verifier_engine", lambda p: loaded.append(p) or f"pin of {p.name}")

    def data(name, t_end, pin, params, mode):
        ran.append((name, t_end, pin, params, mode))
        return SimpleNamespace(lift_off_time=0.25), 5, 4, "rows", {"mode": mode}

    monkeypatch.setattr(E, "_scenario_data", data)
    assert E._scenario_job("s1", 0.5, PAPER, "samples") == ("s1", 0.25, 5, 4, "rows",
                                                            {"mode": "samples"})
    E._scenario_job("s2", 1.5, PAPER, "integration")
    E._scenario_job("s3", 2.5, PROTOTYPE, "samples")
    E._scenario_job("s4", 3.5, PROTOTYPE, "none")
    assert loaded == [PAPER, PROTOTYPE]
    assert ran == [("s1", 0.5, "pin of paper", PAPER, "samples"),
                   ("s2", 1.5, "pin of paper", PAPER, "integration"),
                   ("s3", 2.5, "pin of prototype", PROTOTYPE, "samples"),
                   ("s4", 3.5, None, PROTOTYPE, "none")]
    monkeypatch.setattr(E, "_WORKER", {})
    E._scenario_job("s5", 1.0, PAPER, "none")
    assert loaded == [PAPER, PROTOTYPE] and E._WORKER == {} and ran[-1][2] is None


# -- the tolerances written ---------------------------------------------------------------------
def _entry(t):
    return {"name": t.quantity, "bound": t.bound, "reason": t.reason}


def test_tolerances_of_an_unverified_export_are_the_oracle_bounds():
    expected = {n: _entry(tolerance(n)) for n in ORACLE_NAMES
                if n != "oracle_export_accelerations"}
    for pin, mode in ((None, "samples"), (FakePin(), "none"), (FakePin(exact=False), "samples")):
        got = E._tolerances(pin, mode, False, {"engine": None, "note": "unverified"})
        assert got == expected and list(got) == list(expected)
    assert E._tolerances(None, "none", False) == expected


def test_tolerances_of_a_verified_export_add_what_the_verification_applied():
    oracle = {n: _entry(tolerance(n)) for n in ORACLE_NAMES}
    energy = {"energy_drift": _entry(table.tolerance("energy_drift", "lagrangian"))}
    state = {"trajectory_state": _entry(table.tolerance("trajectory_state", "pinocchio"))}
    derivatives = {"derivatives": _entry(table.tolerance("derivatives", "drake"))}
    t1 = {"table1_support_closed_form": _entry(table.tolerance("table1_support_closed_form")),
          "table1_isotropic": _entry(table.tolerance("table1_isotropic"))}
    pin = FakePin("pinocchio")
    assert E._tolerances(pin, "samples", False) == {**oracle, **energy}
    assert E._tolerances(pin, "integration", False) == {**oracle, **energy, **state}
    got = E._tolerances(pin, "integration", True, {"engine": "drake", "bound": 1.0})
    assert got == {**oracle, **energy, **state, **t1, **derivatives}
    assert E._tolerances(None, "none", True) == {
        **{n: oracle[n] for n in ORACLE_NAMES if n != "oracle_export_accelerations"}, **t1}
    assert "derivatives" not in E._tolerances(pin, "samples", False, {"engine": "drake"})
    assert table.tolerance("derivatives", "drake") != table.tolerance("derivatives", "pinocchio")
    assert energy["energy_drift"] != _entry(table.tolerance("energy_drift", "pinocchio"))


# -- the configurations -------------------------------------------------------------------------
def test_configuration_entries_are_the_lagrangians_matrices():
    configs = _configs(2)
    taus = derivatives_oracle.torques(configs, PROTOTYPE)
    out = E._configuration_entries(configs, PROTOTYPE)
    assert len(out) == 2
    for c, tau, e in zip(configs, taus, out):
        V, G = L.coriolis(c.q, c.qd, PROTOTYPE), L.gravity(c.q, PROTOTYPE)
        assert e == {"name": c.name, "note": c.note, "q": c.q.tolist(), "qd": c.qd.tolist(),
                     "M": L.mass_matrix(c.q, PROTOTYPE).tolist(), "V": V.tolist(),
                     "gravity": G.tolist(), "bias": (V + G).tolist(),
                     "energy": L.energy(c.q, c.qd, PROTOTYPE),
                     "constraint_matrix": L.constraint_matrix(c.q, PROTOTYPE).tolist(),
                     "derivatives": derivatives_oracle.reference_entry(c.q, c.qd, tau,
                                                                       PROTOTYPE)}
        assert e["derivatives"]["tau"] == [float(v) for v in tau]
    assert taus[0].tolist() != taus[1].tolist()
    assert json.loads(json.dumps(out)) == out


# -- the derivatives' verification --------------------------------------------------------------
def test_derivatives_unverified_without_an_exact_rolling_route():
    assert E._verify_derivatives(None, _configs()) == {"engine": None, "note": "unverified"}
    note = " has no exact-rolling derivatives route: unverified"
    assert E._verify_derivatives(FakePin("soft", exact=False), _configs()) == {
        "engine": "soft", "note": "soft" + note}
    assert E._verify_derivatives(FakePin("pinocchio", exact=False), _configs()) == {
        "engine": "pinocchio", "note": "pinocchio" + note}
    assert E._verify_derivatives(FakePin("mujoco"), _configs()) == {
        "engine": "mujoco", "note": "mujoco" + note}


def _route(monkeypatch, off):
    """The engine's derivatives route: the exact ones, block b at configuration k times
    1 + off[(b, k)] (so that its error is off[(b, k)])."""
    from crossval.engines import derivatives_
    from crossval.lagrangian import derivatives as D

    configs = _configs()
    seen = []

    def index(q):
        return next(k for k, c in enumerate(configs) if np.array_equal(c.q, q))

    def acc(pin, q, qd, tau):
        seen.append((pin.name, index(q), tuple(tau)))
        ex = D.acceleration_derivatives(q, qd, tau, pin.params)
        k = index(q)
        return SimpleNamespace(**{b: getattr(ex, b) * (1 + off.get((b, k), 0.0))
                                  for b in ("dqdd_dq", "dqdd_dqd", "dqdd_dtau")})

    def terms(pin, q, qd):
        assert np.array_equal(qd, np.zeros(9))
        return {"dM": D.mass_matrix_derivative(q, pin.params) * (1 + off.get(("dM", index(q)),
                                                                              0.0))}

    monkeypatch.setattr(derivatives_, "acceleration_derivatives", acc)
    monkeypatch.setattr(derivatives_, "term_derivatives", terms)
    return configs, seen


def test_derivatives_verified_record_the_worst_error(monkeypatch):
    lim = table.bound("derivatives", "drake")
    off = {("dqdd_dq", 0): 0.2 * lim, ("dqdd_dtau", 1): 0.7 * lim, ("dM", 2): 0.4 * lim,
           ("dqdd_dqd", 2): 0.1 * lim}
    configs, seen = _route(monkeypatch, off)
    pin = FakePin("drake", params=PROTOTYPE)
    got = E._verify_derivatives(pin, configs, PROTOTYPE)
    assert got == {"engine": "drake", "tolerance": "derivatives", "bound": lim,
                   "max_error": pytest.approx(0.7 * lim, rel=1e-6), "configurations": 3}
    taus = derivatives_oracle.torques(configs, PROTOTYPE)
    assert seen == [("drake", k, tuple(taus[k])) for k in range(3)]


@pytest.mark.parametrize("block", ["dqdd_dq", "dqdd_dqd", "dqdd_dtau", "dM"])
def test_derivatives_disagreement_names_the_block_and_configuration(monkeypatch, block):
    lim = table.bound("derivatives", "pinocchio")
    configs, _ = _route(monkeypatch, {(block, 1): 4 * lim, ("dqdd_dq", 0): 0.5 * lim})
    with pytest.raises(CrossvalError) as e:
        E._verify_derivatives(FakePin("pinocchio"), configs)
    msg = str(e.value)
    assert msg.startswith(f"oracle export: pinocchio's derivatives and the Lagrangian's disagree "
                          f"on {block} at configuration {configs[1].name!r}: 4.0")
    assert msg.endswith(f"e-10 > {lim:.0e}; nothing written") and lim == 1e-10


def test_derivatives_error_at_the_bound_passes(monkeypatch):
    lim = table.bound("derivatives", "pinocchio")
    configs, _ = _route(monkeypatch, {})
    monkeypatch.setattr(E, "_block_error", lambda got, exact: lim)
    assert E._verify_derivatives(FakePin("pinocchio"), configs)["max_error"] == lim


# -- the scenarios, in this process or a pool ---------------------------------------------------
def _fake_results(monkeypatch):
    ran = []

    def data(name, t_end, pin, params, mode):
        ran.append((name, t_end, pin, params, mode))
        return SimpleNamespace(lift_off_time=t_end / 2), 3, 2, f"rows {name}", {"mode": mode}

    monkeypatch.setattr(E, "_scenario_data", data)
    return ran


def test_compute_scenarios_in_this_process(monkeypatch):
    ran = _fake_results(monkeypatch)
    monkeypatch.setattr(E, "cf", SimpleNamespace(ProcessPoolExecutor=lambda **kw: pytest.fail(
        "a pool for one scenario")))
    steps = []
    horizons = {"a": 1.0, "b": 3.0}
    for jobs in (1, 0, 2):
        names = ["a", "b"] if jobs < 2 else ["b"]
        out = E._compute_scenarios(names, horizons, "pin", PROTOTYPE, "samples", jobs,
                                   steps.append)
        assert out == {n: (n, horizons[n] / 2, 3, 2, f"rows {n}", {"mode": "samples"})
                       for n in names}
    assert steps == ["a", "b", "a", "b", "b"]
    assert ran[:2] == [("a", 1.0, "pin", PROTOTYPE, "samples"),
                       ("b", 3.0, "pin", PROTOTYPE, "samples")]


class FakePool:
    """A process pool that runs each job at once, in this process; what it was asked is kept."""

    made: list = []

    def __init__(self, max_workers, initializer):
        self.args, self.submitted, self.shut = (max_workers, initializer), [], False
        FakePool.made.append(self)

    def submit(self, fn, *args):
        self.submitted.append(args)
        fut = Future()
        try:
            fut.set_result(fn(*args))
        except Exception as exc:  # noqa: BLE001 - the future carries it, as a pool's would
            fut.set_exception(exc)
        return fut

    def shutdown(self):
        self.shut = True


def test_compute_scenarios_in_a_pool_longest_first(monkeypatch):
    import concurrent.futures as cf

    from crossval.foundations.workers import worker_initializer

    jobs_run, terminated = [], []
    monkeypatch.setattr(FakePool, "made", [])
    monkeypatch.setattr(E, "cf", SimpleNamespace(ProcessPoolExecutor=FakePool,
                                                 as_completed=cf.as_completed))
    monkeypatch.setattr(E, "terminate", terminated.append)
    monkeypatch.setattr(E, "_scenario_job", lambda n, t, p, m: jobs_run.append(n)
                        or (n, t, p.name, m))
    horizons = {"a": 1.0, "b": 3.0, "c": 2.0}
    steps = []
    out = E._compute_scenarios(["a", "b", "c"], horizons, None, PROTOTYPE, "none", 3,
                               steps.append)
    assert out == {"a": ("a", 1.0, "prototype", "none"), "b": ("b", 3.0, "prototype", "none"),
                   "c": ("c", 2.0, "prototype", "none")}
    pool = FakePool.made[0]
    assert pool.args == (3, worker_initializer) and pool.shut and not terminated
    assert pool.submitted == [("b", 3.0, PROTOTYPE, "none"), ("c", 2.0, PROTOTYPE, "none"),
                              ("a", 1.0, PROTOTYPE, "none")]
    assert sorted(steps) == ["a", "b", "c"] and len(steps) == 3

    def failing(n, t, p, m):
        raise CrossvalError(f"job {n} failed")

    monkeypatch.setattr(E, "_scenario_job", failing)
    with pytest.raises(CrossvalError, match="failed"):
        E._compute_scenarios(["a", "b"], horizons, None, PAPER, "none", 2, steps.append)
    assert terminated == [FakePool.made[1]] and not FakePool.made[1].shut


def test_scenario_entry_describes_the_scenario():
    rows = np.arange(44.0).reshape(2, 22)
    result = ("paper_free", 0.42, 2, 1, rows, {"mode": "none"})
    got = E._scenario_entry("paper_free", np.float64(0.5), result, PROTOTYPE)
    sc = SCENARIOS["paper_free"]
    assert got == {"description": sc.description,
                   "q0": [0.0, math.pi / 2] + [0.0] * 7,
                   "qd0": [0.0, 0.0, -2 * math.pi, 2 * math.pi * PROTOTYPE.R] + [0.0] * 5,
                   "tau": [0.0] * 4, "t_end": 0.5, "contact_safe": False, "sample_dt": 0.01,
                   "n_samples": 2, "n_check": 1, "lift_off_time": 0.42,
                   "csv": "trajectories/paper_free.csv", "columns": E.COLUMNS,
                   "tolerance": "oracle_tier_* (the grade's tiers)",
                   "verification": {"mode": "none"}, "rows": rows.tolist()}
    assert type(got["t_end"]) is float and json.loads(json.dumps(got)) == got
    assert E._scenario_entry("double_half", 5, result, PAPER)["contact_safe"] is True


# -- the document ---------------------------------------------------------------------------------
CONVENTIONS = ("q = [phi, theta, psi, x, y, a1..a4]; W_R_B = Rz(phi) Rx(theta) Rz(psi); "
               "M qdd + V + G = A^T lambda + F; bias = V + G; A qd = 0 (rolling); "
               "F = [0, 0, 0, 0, 0, tau1..tau4] (motor torques on a1..a4); "
               "U = sum m g (z_i - R) (energy compared up to a constant)")


def _fake_verifier(monkeypatch, **kw):
    asked = []
    monkeypatch.setattr(E, "verifier_engine", lambda p: asked.append(p) or FakePin("fake", **kw,
                                                                                   params=p))
    return asked


def test_build_document_of_a_quick_verified_export(monkeypatch):
    import scipy

    asked = _fake_verifier(monkeypatch)
    steps = []
    doc, csvs = E.build(quick=True, scenarios=("double_half", "paper_free"), jobs=1,
                        progress=lambda *a: steps.append(a))
    assert asked == [PAPER]
    assert steps == [("matrices at the configurations", 0, 3), ("scenarios (2)", 1, 3),
                     ("scenario paper_free", 2, 3), ("scenario double_half", 3, 3),
                     ("done", 3, 3)]
    assert list(doc) == ["format", "data_version", "generator", "coordinates", "units",
                         "conventions", "params", "tolerances", "configurations",
                         "derivatives_verification", "scenarios", "scenarios_not_exported",
                         "table1"]
    assert doc["format"] == "crossval-oracle" and doc["data_version"] == 2
    assert doc["generator"] == {
        "source": "crossval.lagrangian (DOP853, rtol 1e-12, atol 1e-14), verified against fake "
                  "(matrices, and the equations of motion at every exported sample)",
        "verify": "samples", "quick": True, "numpy": np.__version__, "scipy": scipy.__version__}
    assert doc["coordinates"] == ["phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4"]
    assert doc["units"] == {"phi": "rad", "theta": "rad", "psi": "rad", "x": "R", "y": "R",
                            "a1": "rad", "a2": "rad", "a3": "rad", "a4": "rad", "t": "s",
                            "lengths": "R (shell radius)", "angles": "rad"}
    assert doc["conventions"] == CONVENTIONS and doc["params"] == PAPER.as_dict()
    assert "energy_drift" in doc["tolerances"] and "oracle_export_accelerations" in doc["tolerances"]
    assert [c["name"] for c in doc["configurations"]] == [c.name for c in ref.configurations(True)]
    assert doc["derivatives_verification"] == {
        "engine": "fake", "note": "fake has no exact-rolling derivatives route: unverified"}
    assert list(doc["scenarios"]) == ["paper_free", "double_half"]  # the registry's order
    assert doc["scenarios_not_exported"] == {} and doc["table1"] is None
    assert list(csvs) == ["trajectories/paper_free.csv", "trajectories/double_half.csv"]
    for name in ("paper_free", "double_half"):
        s = doc["scenarios"][name]
        assert s["t_end"] == 0.5 and s["verification"]["mode"] == "samples"
        assert s["verification"]["samples_verified"] == s["n_samples"] == len(s["rows"])
        lines = csvs[f"trajectories/{name}.csv"].splitlines()
        assert lines[0] == f"# crossval oracle data v2; scenario={name}; units: rad, R, s"
        assert f"; checks use the first {s['n_check']} (" in lines[3]
        assert [[float(v) for v in r.split(",")] for r in lines[5:]] == s["rows"]


def test_build_of_another_robot_in_full(monkeypatch):
    asked = _fake_verifier(monkeypatch, exact=False)
    quick_asked, horizons_got = [], []
    monkeypatch.setattr(E.ref, "configurations",
                        lambda quick: quick_asked.append(quick) or ref.CONFIGURATIONS[1:3])

    def scenarios(names, horizons, pin, params, mode, jobs, step):
        horizons_got.append((dict(horizons), pin.name, params, mode, jobs))
        return {n: (n, 0.1, 2, 2, np.zeros((2, 22)), {"mode": mode}) for n in reversed(names)}

    monkeypatch.setattr(E, "_compute_scenarios", scenarios)
    doc, csvs = E.build(params=PROTOTYPE, jobs=3, verify="integration")
    names = list(SCENARIOS)
    assert asked == [PROTOTYPE] and quick_asked == [False]
    assert horizons_got == [({n: SCENARIOS[n].t_end for n in names}, "fake", PROTOTYPE,
                             "integration", 3)]
    assert doc["generator"]["quick"] is False and doc["generator"]["verify"] == "integration"
    assert doc["generator"]["source"].endswith(", verified against fake (matrices only)")
    assert doc["params"] == PROTOTYPE.as_dict()
    assert doc["configurations"][0]["M"] == L.mass_matrix(ref.CONFIGURATIONS[1].q,
                                                          PROTOTYPE).tolist()
    assert list(doc["scenarios"]) == names and list(csvs) == [f"trajectories/{n}.csv"
                                                              for n in names]
    assert [doc["scenarios"][n]["t_end"] for n in names] == [SCENARIOS[n].t_end for n in names]
    assert "# robot 'prototype': R=0.165," in csvs["trajectories/free_slow.csv"]


def test_build_default_jobs_follow_the_cores(monkeypatch):
    _fake_verifier(monkeypatch)
    got = []
    monkeypatch.setattr(E.ref, "configurations", lambda quick: ref.CONFIGURATIONS[1:2])
    monkeypatch.setattr(E, "_compute_scenarios",
                        lambda names, h, pin, p, mode, jobs, step: got.append(jobs) or {})
    for cores in (1, 2, 8, None):
        monkeypatch.setattr(E.os, "cpu_count", lambda c=cores: c)
        E.build(scenarios=(), verify="none")
    assert got == [1, 2, 2, 1]


def test_build_unverified_never_loads_an_engine(monkeypatch):
    monkeypatch.setattr(E, "verifier_engine", lambda p: pytest.fail("loaded a verifier"))
    doc, _ = E.build(quick=True, scenarios=["paper_free"], verify=False, jobs=1)
    assert doc["generator"]["verify"] == "none"
    assert doc["generator"]["source"].endswith("atol 1e-14), unverified")
    assert doc["derivatives_verification"] == {"engine": None, "note": "unverified"}
    assert doc["scenarios"]["paper_free"]["verification"] == {"mode": "none"}
    assert "oracle_export_accelerations" not in doc["tolerances"]


def test_build_without_an_engine_to_verify_is_an_error(monkeypatch):
    monkeypatch.setattr(E, "verifier_engine", lambda p: None)
    monkeypatch.setattr(E, "_compute_scenarios", lambda *a: pytest.fail("computed scenarios"))
    for verify in ("samples", "integration", True):
        with pytest.raises(CrossvalError) as e:
            E.build(quick=True, verify=verify)
        assert str(e.value) == ("oracle export: no engine loads to verify the data (use "
                                "--verify none to export unverified)")
    with pytest.raises(ParameterError, match="--verify: 'some' is not one of"):
        E.build(verify="some")


def test_build_says_why_a_scenario_is_not_exported(monkeypatch):
    def scenarios(names, horizons, pin, params, mode, jobs, step):
        return {n: (n, 0.05 if n == "paper_single" else 1.0, 2, 2,
                    None if n == "paper_single" else np.zeros((2, 22)), {"mode": mode})
                for n in names}

    monkeypatch.setattr(E, "_compute_scenarios", scenarios)
    doc, csvs = E.build(quick=True, verify="none", scenarios=["paper_single", "paper_double"],
                        params=PROTOTYPE)
    assert doc["scenarios_not_exported"] == {"paper_single": (
        "the reference's normal force is below 0.1 weight from t = 0 (lift-off at 0.05 s) for "
        "robot 'prototype': no sample to check")}
    assert list(doc["scenarios"]) == ["paper_double"]
    assert list(csvs) == ["trajectories/paper_double.csv"]


def test_build_with_table1(monkeypatch):
    seen, steps = [], []
    monkeypatch.setattr(E, "_table1", lambda n, p: seen.append((n, p)) or {"table": n})
    monkeypatch.setattr(E, "_compute_scenarios", lambda *a: {})
    doc, _ = E.build(quick=True, verify="none", scenarios=[], table1=True, params=PROTOTYPE,
                     progress=lambda *a: steps.append(a))
    assert seen == [(2000, PROTOTYPE)] and doc["table1"] == {"table": 2000}
    assert steps == [("matrices at the configurations", 0, 2), ("scenarios (0)", 1, 2),
                     ("Table 1", 1, 2), ("done", 2, 2)]
    assert "table1_isotropic" in doc["tolerances"]
    doc, _ = E.build(quick=True, verify="none", scenarios=[], table1=True, table1_samples=7)
    assert seen[-1] == (7, PAPER)


def test_build_verifies_with_pinocchio():
    """The real verifier on one quick scenario: the derivatives route and every bound applied."""
    doc, _ = E.build(quick=True, scenarios=["paper_free"], jobs=1)
    d = doc["derivatives_verification"]
    assert d["engine"] == "pinocchio" and d["configurations"] == 10
    assert d["max_error"] < d["bound"] == table.bound("derivatives", "pinocchio")
    v = doc["scenarios"]["paper_free"]["verification"]
    assert v["max_acceleration_error"] < tolerance("oracle_export_accelerations").bound
    assert v["samples_verified"] == doc["scenarios"]["paper_free"]["n_samples"]
    assert doc["tolerances"]["derivatives"]["bound"] == d["bound"]


# -- the files ------------------------------------------------------------------------------------
def test_export_writes_the_documents_atomically(monkeypatch, tmp_path):
    from crossval.grading.schema import SCHEMA

    got = {}

    def build(**kw):
        got.update(kw)
        return {"a": [1, 2]}, {"trajectories/s.csv": "x,y\n1,2\n"}

    monkeypatch.setattr(E, "build", build)
    marker = object()
    files = E.export(tmp_path / "new" / "dir", quick=True, table1=True, verify="none",
                     scenarios=["s"], params=PROTOTYPE, jobs=5, progress=marker)
    out = tmp_path / "new" / "dir"
    assert got == {"quick": True, "table1": True, "verify": "none", "scenarios": ["s"],
                   "params": PROTOTYPE, "jobs": 5, "progress": marker}
    assert files == [out / "oracle.json", out / "oracle.schema.json", out / "trajectories" / "s.csv"]
    assert (out / "oracle.json").read_text(encoding="utf-8") == '{\n "a": [\n  1,\n  2\n ]\n}\n'
    schema = (out / "oracle.schema.json").read_text(encoding="utf-8")
    assert json.loads(schema) == SCHEMA and schema.startswith('{\n "') and schema.endswith("}\n")
    assert (out / "trajectories" / "s.csv").read_text() == "x,y\n1,2\n"
    assert sorted(p.name for p in out.rglob("*")) == ["oracle.json", "oracle.schema.json", "s.csv",
                                                      "trajectories"]
    (out / "oracle.json.tmp").write_text("left by an interrupted export")
    E.export(out)
    assert got["verify"] == "samples" and not (out / "oracle.json.tmp").exists()
    assert got["quick"] is False and got["table1"] is False and got["scenarios"] is None
    assert got["params"] is PAPER and got["jobs"] is None and got["progress"] is E._no_progress


def test_export_refuses_an_unwritable_folder_before_any_work(monkeypatch, tmp_path):
    monkeypatch.setattr(E, "build", lambda **kw: pytest.fail("built the data"))
    (tmp_path / "file").write_text("")
    with pytest.raises(ParameterError) as e:
        E.export(tmp_path / "file")
    assert str(e.value) == (f"oracle export DIRECTORY: cannot write to {tmp_path / 'file'} "
                            "(it exists and is not a folder)")
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "trajectories").write_text("")
    with pytest.raises(ParameterError) as e:
        E.export(tmp_path / "d")
    assert str(e.value) == (f"oracle export DIRECTORY: cannot write to "
                            f"{tmp_path / 'd' / 'trajectories'} (it exists and is not a folder)")


def test_progress_default_does_nothing():
    assert E._no_progress("x", 0, 1) is None


def test_build_passes_its_robot_and_settings_on(monkeypatch):
    """An exact-rolling verifier, integration mode, Table 1: every bound the verification
    applies is written, and the verifications are the robot's."""
    monkeypatch.setattr(E, "verifier_engine", lambda p: FakePin("pinocchio", params=p))
    configs = ref.CONFIGURATIONS[1:3]
    monkeypatch.setattr(E.ref, "configurations", lambda quick: configs)
    seen = []
    record = {"engine": "drake", "bound": 1.0}
    monkeypatch.setattr(E, "_verify_derivatives", lambda pin, c, p: seen.append(
        (pin.name, c, p)) or record)
    monkeypatch.setattr(E, "_table1", lambda n, p: {"n": n})
    monkeypatch.setattr(E, "_compute_scenarios", lambda *a: {})
    doc, _ = E.build(quick=True, scenarios=[], verify="integration", table1=True,
                     params=PROTOTYPE)
    assert seen == [("pinocchio", configs, PROTOTYPE)]
    assert doc["derivatives_verification"] is record
    assert doc["generator"]["source"].endswith("verified against pinocchio (matrices, the "
                                               "equations of motion at every exported sample, "
                                               "and its own integration of every scenario)")
    assert list(doc["tolerances"]) == ORACLE_NAMES + [
        "energy_drift", "trajectory_state", "table1_support_closed_form", "table1_isotropic",
        "derivatives"]
    assert doc["tolerances"]["derivatives"]["reason"] == table.tolerance("derivatives",
                                                                         "drake").reason
