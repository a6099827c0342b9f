"""The one check pipeline: reference, then engines, then each engine's window, then its checks.

Used by ``crossval run`` (one scenario per job), the sweep (one case per task) and the tests.
Callers pass engine adapters; nothing here looks at an engine's name.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from crossval import lagrangian
from crossval.checks.results import CheckResult
from crossval.checks.trajectories import (
    check_lift_off,
    check_reference_energy,
    check_trajectory,
)
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.scenarios import get_scenario
from crossval.foundations.trajectory import Trajectory


@dataclass
class ScenarioOutcome:
    """Everything one scenario produced: the reference, each engine's trajectory, the checks."""

    scenario: str
    reference: Trajectory
    trajectories: dict[str, Trajectory] = field(default_factory=dict)
    results: list[CheckResult] = field(default_factory=list)


def reference_trajectory(scenario, params: RobotParams = PAPER, n_samples: int = 501) -> Trajectory:
    """The Lagrangian at its default tolerances, DOP853 rtol 1e-12 (the exact reference in
    paper coordinates)."""
    return lagrangian.simulate(scenario, params=params, n_samples=n_samples)


def engine_checks(engine, traj: Trajectory, ref: Trajectory, params: RobotParams = PAPER, *,
                  case: str | None = None) -> list[CheckResult]:
    """Every check of one engine's trajectory: its quantities over its window, and lift-off."""
    caps = engine.capabilities
    return (check_trajectory(traj, ref, caps, params, case=case)
            + [check_lift_off(traj, ref, caps, params)])


def run_scenario(scenario, engines: dict, params: RobotParams = PAPER, n_samples: int = 501,
                 overrides: dict | None = None, reference: Trajectory | None = None
                 ) -> ScenarioOutcome:
    """Every trajectory check of one scenario on the given engines (name -> adapter).

    ``overrides``: engine name -> keyword settings for its ``simulate`` (None: the adapter's
    defaults). ``reference``: a reference already computed for this scenario (else computed).
    """
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    ref = reference if reference is not None else reference_trajectory(sc, params, n_samples)
    out = ScenarioOutcome(scenario=sc.name, reference=ref,
                          results=check_reference_energy(ref, params))
    for name, eng in engines.items():
        tr = eng.simulate(sc, n_samples=n_samples, **(overrides or {}).get(name, {}))
        out.trajectories[name] = tr
        out.results += engine_checks(eng, tr, ref, params)
    return out
