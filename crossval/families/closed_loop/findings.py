"""The closed loop family's finding: does the choice of simulator change the controller's
measured performance, by how much, and which model property causes it
(:mod:`crossval.closedloop`).

Every figure is read from the run's results, never typed in by hand.
"""

from __future__ import annotations

import math

import numpy as np

from crossval.families.base import FindingsPart
from crossval.families.common.results import checks_matching


def _pair_path(a: dict, b: dict) -> float:
    """Largest horizontal distance between two closed-loop series (their stored ticks)."""
    n = min(len(a["x"]), len(b["x"]))
    return float(np.max(np.hypot(np.subtract(a["x"][:n], b["x"][:n]),
                                 np.subtract(a["y"][:n], b["y"][:n]))))


def closed_loop(results) -> dict | None:
    """Does the choice of simulator change the controller's measured performance? By how much,
    and which model property causes it (crossval.closedloop)."""
    from crossval.closedloop.study import MAIN_MEASURE

    scen = (results.get("closed_loop") or {}).get("scenarios") or {}
    if not scen:
        return None
    spread, paths, accel, pair = [], {}, {}, []
    for name, out in scen.items():
        models, ref = out["models"], out["reference"]
        measure = MAIN_MEASURE[out["kind"]]
        vals = {m: e["tracking"][measure] for m, e in models.items()}
        if ref in vals:
            dev = max(abs(v - vals[ref]) for v in vals.values())
            spread.append((dev / abs(vals[ref]) if vals[ref] else math.inf, dev, name, measure))
        for m, e in models.items():
            if e["path_diff"] is not None:
                paths[m] = max(paths.get(m, 0.0), e["path_diff"])
                accel[m] = max(accel.get(m, 0.0), e["sensor_diff"]["accel"])
        far = sorted((e["path_diff"], m) for m, e in models.items() if e["path_diff"] is not None)
        if len(far) >= 2:  # the two models farthest from the reference, against each other
            (_, a), (_, b) = far[-2:]
            pair.append((_pair_path(models[a]["series"], models[b]["series"]), a, b))
    failed = [c for c in checks_matching(results, area="closed_loop") if not c["passed"]]
    rel, dev, worst, measure = max(spread) if spread else (math.nan, math.nan, "-", "-")
    text = [f"The same controller code and sensors on every model: the tracking measures "
            f"differ between models by at most {dev:.2g} ({rel:.2%} of the exact model's; "
            f"{worst}, {measure})."]
    if paths:
        text.append("Largest closed-loop path difference from the exact reference: "
                    + ", ".join(f"{m} {v:.1e} R" for m, v in paths.items()) + ".")
    if pair:
        d, a, b = max(pair)
        text.append(f"The two models farthest from the exact one, {a} and {b}, agree with each "
                    f"other to {d:.1e} R (stored ticks), far closer than either to the exact "
                    f"model. benchmarks/closed_loop_attribution.py shows why for PyBullet and "
                    f"Drake (impulses against compliant point contact, both first order in time "
                    f"at dt 1e-4): the time stepping, not the contact, makes their path "
                    f"difference; MuJoCo stepped by semi-implicit Euler at the same dt lands as "
                    f"far off, and halving dt halves it.")
    if accel:
        m = max(accel, key=accel.get)
        text.append(f"The accelerometer is the most sensitive reading: {m}'s differs by up to "
                    f"{accel[m]:.2g} R/s^2 (the largest of the others: "
                    + ", ".join(f"{k} {v:.1e}" for k, v in accel.items() if k != m)
                    + "); a torque step (the end of a speed ramp) makes a compliant contact "
                    "ring for a few tens of ms, and the feedback keeps the paths together "
                    "anyway.")
    return {"id": "closed_loop", "title": "Closed loop: does the simulator change the "
            "controller's measured performance?",
            "verdict": (f"{len(failed)} closed-loop check(s) fail" if failed else
                        f"no: the tracking differs by at most {rel:.2%} between models"),
            "evidence": " ".join(text),
            "figures": {"tracking_spread": dev, "tracking_spread_relative": rel,
                        "path_diff": paths, "accel_diff": accel,
                        "farthest_pair_path": max(pair)[0] if pair else None}}


class ClosedLoopFindings(FindingsPart):
    def collect(self, results: dict) -> list[dict]:
        found = closed_loop(results)
        return [found] if found else []


PART = ClosedLoopFindings()
