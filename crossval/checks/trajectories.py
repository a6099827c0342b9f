"""Trajectory checks: one engine's trajectory against the Lagrangian reference, the reference's
own energy balance, and lift-off times. Which checks apply, over which window, and how lift-off
is detected follow from the engine's :class:`~crossval.engines.base.Capabilities`."""

from __future__ import annotations

import math

import numpy as np

from crossval.checks import metrics
from crossval.checks.grades import relative_scales
from crossval.checks.results import CheckResult, make_result
from crossval.engines import reference_engine
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.scenarios import get_scenario
from crossval.foundations.trajectory import Trajectory

#: The reference's name in results: the registered model whose capabilities declare
#: ``reference`` (the hand-derived Lagrangian).
REFERENCE = reference_engine()
#: Contact engines are compared with the ideal reference while its normal force exceeds this
#: fraction of the weight: near lift-off every compliant contact separates a little early
#: (PyBullet leaves the ground ~0.01 s before the reference, with N_ref still 5 % of the weight).
MIN_NORMAL_FRACTION = 0.1


def comparison_horizon(ref: Trajectory, params: RobotParams, friction: float | None = None
                       ) -> tuple[float | None, str]:
    """(time, why) up to which a contact engine can follow the ideal rolling reference.

    The first sample where the reference's normal force falls below MIN_NORMAL_FRACTION of the
    weight (it reaches 0 at lift-off), or, for a contact engine with friction coefficient
    ``friction``, where the friction ratio |F_t| / N that no-slip rolling needs exceeds it.
    None = the whole horizon.
    """
    candidates = []
    low = np.flatnonzero(ref.normal_force < MIN_NORMAL_FRACTION * params.total_mass * params.g)
    if low.size:
        candidates.append((float(ref.t[low[0]]), f"N < {MIN_NORMAL_FRACTION:g} weight"))
    if friction is not None and np.any(np.isfinite(ref.tangential_force)):
        idx = np.flatnonzero(ref.friction_ratio > friction)
        if idx.size:
            candidates.append((float(ref.t[idx[0]]), f"needs friction > {friction:g}"))
    return min(candidates) if candidates else (None, "")


def horizon_for(capabilities, ref: Trajectory, params: RobotParams) -> tuple[float | None, str]:
    """(time, why) an engine is compared up to: the reference's lift-off for exact models, the
    contact rule of :func:`comparison_horizon` for contact engines. None = the whole horizon."""
    if capabilities.contact:
        return comparison_horizon(ref, params, capabilities.friction)
    return ref.lift_off_time, "lift-off"


def scenario_case(scenario_name: str) -> str:
    """"free" (no motor torque) or "torque": picks the contact engines' tolerance rows."""
    return "free" if not np.any(get_scenario(scenario_name).tau) else "torque"


def check_trajectory(traj: Trajectory, ref: Trajectory, capabilities, params: RobotParams = PAPER,
                     *, case: str | None = None) -> list[CheckResult]:
    """One engine trajectory against the Lagrangian reference over :func:`horizon_for`'s window.

    The quantities are ``capabilities.trajectory_quantities`` (every state for exact models;
    contact path, orientation, slip and penetration for contact engines), engine warning
    counters where the engine has them, and the engine's own energy drift (undamped runs only:
    the applied work W(t) counts the motors, not the damping losses). ``case`` ("free" or
    "torque") defaults to the named scenario's.
    """
    t_stop, why = horizon_for(capabilities, ref, params)
    until = metrics.samples_before(ref, t_stop)
    horizon = ref.t[-1] if until is None else ref.t[max(until - 1, 0)]
    where = f"{ref.scenario}, 0-{horizon:.3g} s" + ("" if t_stop is None else f" (until {why})")
    case = case or scenario_case(ref.scenario)
    d = metrics.trajectory_distance(traj, ref, until)
    details = {"distances": d, "settings": traj.settings, "horizon": horizon, "case": case,
               **relative_scales(traj, ref, params, until)}
    values = {
        "trajectory_state": lambda: d["state"],
        "contact_path": lambda: d["path"],
        "orientation": lambda: d["orientation"],
        "slip": lambda: metrics.slip_speed(traj, until),
        "penetration": lambda: metrics.penetration(traj, params, until),
    }
    area = {"trajectory_state": "trajectory", "contact_path": "trajectory",
            "orientation": "trajectory", "slip": "contact", "penetration": "contact"}
    out = [make_result(area[q], q, traj.source, where, values[q](), details=details, case=case)
           for q in capabilities.trajectory_quantities]
    if capabilities.warning_counters:  # engine warnings are failures (MuJoCo's counters)
        counts = traj.meta.get("warnings", {})
        out.append(make_result("contact", "engine_warnings", traj.source, where,
                               sum(counts.values()), details={"warnings": counts}))
    if not (params.b_motor or params.b_roll):  # W(t) is motor work only: no damping losses
        out.append(make_result("energy", "energy_drift", traj.source, where,
                               metrics.energy_drift(traj, params, until), details=details,
                               case=case))
    return out


def check_reference_energy(ref: Trajectory, params: RobotParams = PAPER) -> list[CheckResult]:
    """The Lagrangian's own energy balance and constraint residual over the whole horizon."""
    where = f"{ref.scenario}, 0-{ref.t[-1]:.3g} s"
    out = [make_result("energy", "constraint_residual", REFERENCE, where, metrics.slip_speed(ref))]
    if not (params.b_motor or params.b_roll):  # W(t) does not count damping losses
        out.insert(0, make_result("energy", "energy_drift", REFERENCE, where,
                                  metrics.energy_drift(ref, params),
                                  details=relative_scales(ref, ref, params)))
    return out


def lift_off_error(t: float | None, t_ref: float | None) -> float:
    """|t - t_ref|; 0 when neither lifts off; inf when only one does (a one-sided event)."""
    if t_ref is None and t is None:
        return 0.0
    if t_ref is None or t is None:
        return math.inf
    return abs(t - t_ref)


def check_lift_off(traj: Trajectory, ref: Trajectory, capabilities,
                   params: RobotParams = PAPER) -> CheckResult:
    """Lift-off time of one model (detected as its capabilities say) against the Lagrangian's
    first N < 0."""
    t = metrics.lift_off_time(traj, params, capabilities.lift_off_by)
    t_ref = ref.lift_off_time
    return make_result("contact", "lift_off_time", traj.source, f"{ref.scenario}",
                       lift_off_error(t, t_ref), details={"t": t, "t_reference": t_ref})
