"""Tests of crossval.foundations.scenarios: definitions, consistency with the constraint, contact safety."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.checks.tolerances import TOLERANCES
from crossval.errors import ParameterError
from crossval.foundations.conventions import euler_rates_to_world_omega_matrix
from crossval.foundations.params import PAPER
from crossval.foundations.scenarios import PAPER_POSE, SCENARIOS, Scenario, get_scenario

#: Tolerances / measured figures, each with its reason.
#: Bounds from the project's one tolerance table (crossval/checks/tolerances.py), reasons there.
TOL = {t.quantity[len("scenarios_"):]: t.bound for t in TOLERANCES.values()
       if t.quantity.startswith("scenarios_")}
#: First time with N < 0 (g = 9.81), measured with 0.5 ms samples; None: never within t_end.
MEASURED_LIFT_OFF = {
    "paper_free": 0.431,  # reproduces the known "loses contact near t = 0.43 s"
    "paper_single": 1.405,
    "paper_double": None,
    "free_slow": None,
    "single_reduced": None,
    "double_half": None,
}


def test_registry_and_lookup():
    assert list(SCENARIOS) == ["paper_free", "paper_single", "paper_double", "free_slow",
                               "single_reduced", "double_half"]
    assert set(MEASURED_LIFT_OFF) == set(SCENARIOS)
    assert get_scenario("paper_free") is SCENARIOS["paper_free"]
    with pytest.raises(ParameterError, match="'nope'"):
        get_scenario("nope")


def test_scenarios_are_frozen():
    sc = get_scenario("paper_free")
    with pytest.raises(AttributeError):
        sc.t_end = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        sc.q0[0] = 1.0
    with pytest.raises(ParameterError, match="q0"):
        Scenario("bad", np.zeros(8), np.zeros(9), np.zeros(4), 1.0, "")
    with pytest.raises(ParameterError, match="t_end"):
        Scenario("bad", np.zeros(9), np.zeros(9), np.zeros(4), -1.0, "")


def test_paper_free_initial_state():
    """Eq. 35 read as the velocity; theta0 = pi/2, phi0 = 0 make it a rolling motion toward +x."""
    sc = get_scenario("paper_free")
    assert np.array_equal(sc.qd0, [0, 0, -2 * math.pi, 2 * math.pi, 0, 0, 0, 0, 0])
    assert np.array_equal(sc.q0, PAPER_POSE)
    W_w = euler_rates_to_world_omega_matrix(sc.q0[0], sc.q0[1]) @ sc.qd0[:3]
    assert np.allclose(W_w, [0.0, 2 * math.pi, 0.0], rtol=0, atol=1e-15)
    assert sc.qd0[3] == pytest.approx(PAPER.R * W_w[1])  # x_dot = R W_w_y: rolling toward +x
    assert sc.t_end == 3.0
    assert get_scenario("paper_single").tau.tolist() == [-1, 0, 0, 0]
    assert get_scenario("paper_double").tau.tolist() == [0, 0, -1, -1]


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_initial_velocity_satisfies_rolling_constraint(name):
    sc = get_scenario(name)
    res = np.abs(L.constraint_matrix(sc.q0, PAPER) @ sc.qd0).max()
    assert res <= TOL["constraint_qd0"], f"{name}: |A qd0| = {res:.2e}"


@pytest.mark.slow  # 5-s references at 1-ms samples (~10 s each on 2 cores)
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_contact_safety_as_measured(name):
    """contact_safe <=> N > 0 over [0, t_end] (g = 9.81), at 1 ms resolution."""
    sc = get_scenario(name)
    tr = L.simulate(sc, n_samples=int(round(sc.t_end * 1000)) + 1)
    assert sc.contact_safe == (tr.lift_off_time is None), (name, tr.lift_off_time)
    expected = MEASURED_LIFT_OFF[name]
    if expected is None:
        assert tr.lift_off_time is None and tr.normal_force.min() > 0
    else:
        assert tr.lift_off_time == pytest.approx(expected, abs=TOL["lift_off_s"])
    assert tr.normal_force[0] > 0
