"""The closed-loop scenarios, and running one on a model.

Every scenario starts the robot at rest with the shell at z-x-z angles (0, pi/2, 0) (the body z
axis horizontal, along -y: straight rolling along x keeps theta = pi/2, far from the paper
coordinates' gimbal lock, so the Lagrangian runs them too) and the pendulums hanging
(:meth:`CentreOfMassShift.hanging_angles`: each bob at the lowest point of its circle, the
centre of mass straight below the shell centre: an equilibrium). The controller runs at
100 Hz; the sensors are noise-free unless a run asks for noise.

* ``line``: heading 0 at 0.25 R/s, with the cross-track term toward the x axis (the heading
  controller); tracking error: the largest distance from the line after 3 s, and the speed
  error at the end.
* ``turn``: heading 0 at 0.25 R/s, then the heading ramps at 0.5 rad/s from t = 1.5 s to
  1 rad (no line: heading and speed only); tracking error: the heading error of the velocity at
  the end, and the speed error.
* ``stop``: point to point to (1.0, 0.4) R at up to 0.25 R/s; tracking error: the distance
  from the goal at the end, and the speed there.
* ``disturbance``: ``line`` with an unmodelled torque pulse of +-0.3 (force x length) on
  pendulums 1 and 3 for 0.3 s from t = 2 s; tracking error: the largest distance from the line
  after the pulse and at the end.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from crossval.closedloop.controllers import (
    CentreOfMassShift,
    Gains,
    HeadingSpeedController,
    PointToPointController,
)
from crossval.closedloop.loop import ClosedLoopRun, run_closed_loop, zero_disturbance
from crossval.closedloop.plants import open_plant
from crossval.closedloop.sensors import SensorSpec
from crossval.engines import as_model
from crossval.errors import ParameterError
from crossval.foundations.conventions import euler_zxz_to_matrix
from crossval.foundations.params import RobotParams

#: The start orientation of every scenario (z-x-z Euler angles, rad).
START_ANGLES = (0.0, math.pi / 2, 0.0)
SPEED = 0.25
GOAL = (1.0, 0.4)
PULSE = (2.0, 2.3, 0.3)  # start, end (s), torque


def _turn_heading(t: float) -> float:
    return 0.0 if t < 1.5 else min(1.0, 0.5 * (t - 1.5))


def _pulse(t: float) -> np.ndarray:
    t0, t1, tq = PULSE
    return np.array([tq, 0.0, -tq, 0.0]) if t0 <= t < t1 else np.zeros(4)


@dataclass(frozen=True)
class ClosedLoopScenario:
    """A closed-loop scenario: a controller factory, a horizon, a disturbance, and what its
    tracking error measures (``kind``: line, turn, stop or disturbance; ``extra``: the
    parameters it measures against: ``speed`` (R/s), ``heading`` (rad, of the line through the
    origin: line, disturbance), ``final_heading`` (rad: turn), ``goal`` ((x, y) R: stop),
    ``pulse_start`` (s: disturbance))."""

    name: str
    description: str
    t_end: float
    make_controller: Callable[[Gains], CentreOfMassShift]
    kind: str
    disturbance: Callable[[float], np.ndarray] = zero_disturbance
    start: tuple = START_ANGLES
    extra: dict = field(default_factory=dict)

    def controller(self, gains: Gains | None = None):
        return self.make_controller(gains or Gains())


SCENARIOS: dict[str, ClosedLoopScenario] = {s.name: s for s in (
    ClosedLoopScenario("line", f"heading 0 at {SPEED} R/s along the x axis (cross-track term)",
                       6.0, lambda g: HeadingSpeedController(SPEED, 0.0, (0.0, 0.0), g), "line",
                       extra={"speed": SPEED, "heading": 0.0}),
    ClosedLoopScenario("turn", f"{SPEED} R/s, heading ramped 0 -> 1 rad at 0.5 rad/s from 1.5 s",
                       6.0, lambda g: HeadingSpeedController(SPEED, _turn_heading, None, g),
                       "turn", extra={"speed": SPEED, "final_heading": 1.0}),
    ClosedLoopScenario("stop", f"point to point to {GOAL} R at up to {SPEED} R/s", 8.0,
                       lambda g: PointToPointController(GOAL, SPEED, g), "stop",
                       extra={"speed": SPEED, "goal": GOAL}),
    ClosedLoopScenario("disturbance", f"line, with a +-{PULSE[2]} torque pulse on pendulums 1 "
                       f"and 3 from {PULSE[0]} to {PULSE[1]} s", 6.0,
                       lambda g: HeadingSpeedController(SPEED, 0.0, (0.0, 0.0), g),
                       "disturbance", disturbance=_pulse,
                       extra={"speed": SPEED, "heading": 0.0, "pulse_start": PULSE[0]}),
)}


def get_closed_loop_scenario(name) -> ClosedLoopScenario:
    if isinstance(name, ClosedLoopScenario):
        return name
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ParameterError(f"closed-loop scenario: unknown {name!r}; known: "
                             f"{', '.join(SCENARIOS)}") from None


def initial_state(scenario: ClosedLoopScenario, params: RobotParams):
    """(q0, qd0, W_R_B0): at rest, the start angles, the pendulums hanging."""
    W_R_B0 = euler_zxz_to_matrix(*scenario.start)
    probe = CentreOfMassShift()
    probe.reset(params, W_R_B0)
    a0 = probe.hanging_angles(W_R_B0, np.zeros(2))
    q0 = np.concatenate([scenario.start, [0.0, 0.0], a0])
    return q0, np.zeros(9), W_R_B0


def run_scenario(scenario, model, params: RobotParams, *, controller=None,
                 sensors: SensorSpec | None = None, t_end: float | None = None,
                 plant_options: dict | None = None) -> ClosedLoopRun:
    """One closed-loop run of ``scenario`` on ``model`` (an adapter with ``closed_loop_plant``,
    or a registered model's name: loaded for ``params``); ``controller`` replaces the scenario's
    (a user's own); ``plant_options`` go to the plant
    (:func:`crossval.closedloop.plants.open_plant`)."""
    sc = get_closed_loop_scenario(scenario)
    sensors = sensors or SensorSpec()
    q0, qd0, W_R_B0 = initial_state(sc, params)
    model = as_model(model, params)
    plant = open_plant(model, params, q0, qd0, **(plant_options or {}))
    name = getattr(model, "name", type(model).__name__)
    try:
        run = run_closed_loop(plant, controller or sc.controller(), params=params,
                              W_R_B0=W_R_B0, t_end=t_end or sc.t_end,
                              disturbance=sc.disturbance, sensors=sensors,
                              model_name=name, scenario=sc.name)
    finally:
        plant.close()
    # what tracking_error measures against (a scenario built with its own parameters shares
    # its kind's name, so the name alone does not say)
    run.meta.update(scenario_kind=sc.kind, scenario_extra=dict(sc.extra))
    return run
