"""Cross-validation: every engine against the hand-derived Lagrangian.

Every check reads its bound from crossval/checks/tolerances.py; a failure reads like
"contact_path mismatch (pybullet, single_reduced, 0-5 s): 1.2e-01 > 1e-01".
"""

import functools

import pytest

from crossval.checks import planted_bugs
from crossval.checks.matrices import check_matrices
from crossval.checks.pipeline import reference_trajectory, run_scenario
from crossval.checks.trajectories import check_trajectory
from crossval.foundations.params import PRESETS
from crossval.foundations.scenarios import SCENARIOS
from tests.conftest import ENGINE_NAMES, SEED, engine_for

#: What each engine is checked on, written out by hand (not derived from the capabilities, so a
#: capability that silently drops a check fails here).
QUANTITIES = {
    "lagrangian": ("energy_drift", "constraint_residual"),
    "pinocchio": ("trajectory_state", "energy_drift", "lift_off_time"),
    "mujoco": ("contact_path", "orientation", "slip", "penetration", "engine_warnings",
               "energy_drift", "lift_off_time"),
    "pybullet": ("contact_path", "orientation", "slip", "penetration", "energy_drift", "lift_off_time"),
    "drake": ("contact_path", "orientation", "slip", "penetration", "energy_drift", "lift_off_time"),
}
#: Engines the scenario checks run (Drake's 5-s contact runs are the slowest part of the suite;
#: they run once, in the main-job test and in tests/test_drake.py's short horizons).
SCENARIO_ENGINES = ("pinocchio", "mujoco", "pybullet", "drake")


@functools.cache
def scenario_results(scenario: str):
    """All checks of one scenario on every engine (run once per test session)."""
    engines = {name: engine_for(name) for name in SCENARIO_ENGINES}
    return run_scenario(scenario, engines).results


@pytest.mark.parametrize("engine_name_", ENGINE_NAMES)
def test_matrices_against_lagrangian(engine_name_, preset):
    """M, V + G, G at 200 seeded configurations: <= 1e-12 relative."""
    results = check_matrices(engine_for(engine_name_, preset), PRESETS[preset], n=200, seed=SEED)
    assert len(results) == 3
    for r in results:
        assert r.passed, r.message


@pytest.mark.parametrize("engine_name_", ENGINE_NAMES)
def test_paper_literal_variant_disagrees(engine_name_):
    """The paper's Eq. 22-24 (rotational term on top of the point mass) is not what any engine
    computes: its M differs from every engine's by far more than round-off."""
    (r,) = check_matrices(engine_for(engine_name_), n=50, seed=SEED, variant="paper_literal")
    assert r.expect_above and r.passed, r.message
    # and the corrected variant agrees, so the disagreement is the variant's, not the engine's
    (m, *_) = check_matrices(engine_for(engine_name_), n=50, seed=SEED)
    assert m.passed and m.value < 1e-6 * r.value


#: One xdist worker per scenario (its checks are computed once, by scenario_results).
CASES = [pytest.param(sc, eng, qty, id=f"{sc}-{eng}-{qty}", marks=pytest.mark.xdist_group(sc))
         for sc in SCENARIOS for eng, qtys in QUANTITIES.items() for qty in qtys]


@pytest.mark.parametrize("scenario, engine, quantity", CASES)
def test_scenario(scenario, engine, quantity):
    matches = [r for r in scenario_results(scenario) if r.engine == engine and r.quantity == quantity]
    assert len(matches) == 1, f"expected one {quantity} check for {engine} in {scenario}"
    assert matches[0].passed, matches[0].message


@pytest.mark.xdist_group("paper_free")
def test_paper_free_loses_contact_near_0_43_s():
    """Known measurement reproduced: with g = 9.81 the free response needs a negative normal
    force from t = 0.43 s; every model sees the lift-off there."""
    times = {r.engine: r.details["t"] for r in scenario_results("paper_free") if r.quantity == "lift_off_time"}
    ref = next(r.details["t_reference"] for r in scenario_results("paper_free") if r.quantity == "lift_off_time")
    assert 0.42 <= ref <= 0.44
    assert set(times) == set(SCENARIO_ENGINES) and all(t is not None for t in times.values())


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xdist_group(n))
                                  for n in SCENARIOS])
def test_contact_safe_scenarios_stay_on_the_ground(name):
    ref = next(r for r in scenario_results(name) if r.quantity == "lift_off_time")
    assert (ref.details["t_reference"] is None) == SCENARIOS[name].contact_safe, name


@pytest.mark.parametrize("name", list(planted_bugs.MUTATIONS))
def test_mutation_is_caught(name):
    result = planted_bugs.run_mutation(name)
    assert result.caught, f"mutation {name!r} ({result.description}) passed all {result.checks_run} checks"
    quantities = {"mass_matrix", "bias", "gravity", "trajectory_state", "contact_path", "energy_drift"}
    assert any(msg.split()[0] in quantities and "mismatch" in msg for msg in result.failing), result.failing


def test_every_engine_applies_the_damping():
    """b_motor, b_roll (paper Eq. 30) reach every engine: damped runs follow the damped
    reference, and are at least 100 times farther from the undamped one."""
    import dataclasses

    from crossval.foundations.params import PAPER

    damped = PAPER.replace(b_motor=0.05, b_roll=0.3)
    sc = dataclasses.replace(SCENARIOS["single_reduced"], t_end=1.0)
    ref = reference_trajectory(sc, damped, n_samples=101)
    undamped_ref = reference_trajectory(sc, PAPER, n_samples=101)
    for name in ENGINE_NAMES:
        eng = engine_for(name).with_params(damped)
        tr = eng.simulate(sc, n_samples=101)
        results = check_trajectory(tr, ref, eng.capabilities, damped)
        assert all(r.passed for r in results), [r.message for r in results if not r.passed]
        assert not any(r.quantity == "energy_drift" for r in results)  # W(t) has no damping losses
        main = results[0]
        against_undamped = check_trajectory(tr, undamped_ref, eng.capabilities, damped)[0]
        assert against_undamped.value > 100 * main.value, (name, main.message, against_undamped.message)
