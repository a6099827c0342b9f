"""Closed-loop comparisons: each model against the exact reference, sample by sample at the
control ticks, and each model's tracking error.

* **sensor agreement** (:func:`sensor_differences`): per channel (encoder, encoder_rate, gyro,
  accel, tracker; :data:`~crossval.closedloop.sensors.CHANNELS`), the largest absolute
  difference over the ticks both runs reached, of every component (encoder angles compared
  modulo 2 pi);
* **path agreement** (:func:`path_difference`): the largest horizontal distance between the two
  shell centres at the same tick;
* **tracking error** (:func:`tracking_error`): what the scenario's ``kind`` measures
  (:mod:`crossval.closedloop.scenarios`).

Both runs share the tick grid t_k = k T (the loop's clock), so no interpolation is involved.
"""

from __future__ import annotations

import math

import numpy as np

from crossval.closedloop.loop import ClosedLoopRun
from crossval.closedloop.scenarios import GOAL, PULSE, SPEED, get_closed_loop_scenario
from crossval.closedloop.sensors import CHANNELS
from crossval.errors import CrossvalError
from crossval.foundations.conventions import wrap_angle

#: Tracking settles for this long before the line's cross-track error is measured (s).
LINE_SETTLE_S = 3.0


def _common(run: ClosedLoopRun, ref: ClosedLoopRun) -> int:
    n = min(len(run.t), len(ref.t))
    if n < 2:
        raise CrossvalError(f"closed loop {run.scenario}: {run.model} and {ref.model} share "
                            f"fewer than 2 ticks")
    if not np.allclose(run.t[:n], ref.t[:n], rtol=0.0, atol=1e-9):
        raise CrossvalError(f"closed loop {run.scenario}: {run.model}'s ticks differ from "
                            f"{ref.model}'s")
    return n


def sensor_differences(run: ClosedLoopRun, ref: ClosedLoopRun) -> dict[str, float]:
    """{channel: largest |difference|} over ticks 1..n-1 (tick 0 has no reading)."""
    n = _common(run, ref)
    out, col = {}, 0
    for name, width, _ in CHANNELS:
        d = run.obs[1:n, col:col + width] - ref.obs[1:n, col:col + width]
        if name == "encoder":
            d = wrap_angle(d)
        out[name] = float(np.max(np.abs(d))) if d.size else 0.0
        col += width
    return out


def path_difference(run: ClosedLoopRun, ref: ClosedLoopRun) -> float:
    """Largest horizontal distance between the shell centres at the same tick."""
    n = _common(run, ref)
    return float(np.max(np.hypot(*(run.W_p[:n, :2] - ref.W_p[:n, :2]).T)))


def tracking_error(run: ClosedLoopRun) -> dict[str, float]:
    """The scenario's tracking measures (module docstring of the scenarios), length in R,
    speed in R/s, angles in rad; against the scenario's own parameters (its ``extra``,
    recorded in the run's meta by :func:`~crossval.closedloop.scenarios.run_scenario`; else
    the scenario of the run's name), the built-in constants where it has none."""
    if "scenario_kind" in run.meta:
        kind, extra = run.meta["scenario_kind"], run.meta.get("scenario_extra", {})
    else:
        sc = get_closed_loop_scenario(run.scenario)
        kind, extra = sc.kind, sc.extra
    target = extra.get("speed", SPEED)
    t, p, v = run.t, run.W_p[:, :2], run.W_v[-1, :2]
    speed = float(np.hypot(*v))
    if kind in ("line", "disturbance"):
        after = LINE_SETTLE_S if kind == "line" else extra.get("pulse_start", PULSE[0])
        late = t >= after - 1e-9
        h = extra.get("heading", 0.0)  # the line through the origin along h
        cross = math.cos(h) * p[:, 1] - math.sin(h) * p[:, 0]  # exactly p[:, 1] for h = 0
        return {"cross_track_max": float(np.max(np.abs(cross[late]))) if late.any() else math.nan,
                "cross_track_end": float(abs(cross[-1])), "speed_error_end": abs(speed - target)}
    if kind == "turn":
        heading = math.atan2(v[1], v[0])
        return {"heading_error_end": abs(float(wrap_angle(heading - extra["final_heading"]))),
                "speed_error_end": abs(speed - target)}
    goal = extra.get("goal", GOAL)
    return {"goal_distance_end": float(np.hypot(*(p[-1] - np.asarray(goal)))),
            "speed_end": speed}
