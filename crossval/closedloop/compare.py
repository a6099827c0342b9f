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
    speed in R/s, angles in rad."""
    sc = get_closed_loop_scenario(run.scenario)
    t, p, v = run.t, run.W_p[:, :2], run.W_v[-1, :2]
    speed = float(np.hypot(*v))
    if sc.kind in ("line", "disturbance"):
        after = LINE_SETTLE_S if sc.kind == "line" else PULSE[0]
        late = t >= after - 1e-9
        return {"cross_track_max": float(np.max(np.abs(p[late, 1]))) if late.any() else math.nan,
                "cross_track_end": float(abs(p[-1, 1])), "speed_error_end": abs(speed - SPEED)}
    if sc.kind == "turn":
        heading = math.atan2(v[1], v[0])
        return {"heading_error_end": abs(float(wrap_angle(heading - sc.extra["final_heading"]))),
                "speed_error_end": abs(speed - SPEED)}
    return {"goal_distance_end": float(np.hypot(*(p[-1] - np.asarray(GOAL)))),
            "speed_end": speed}
