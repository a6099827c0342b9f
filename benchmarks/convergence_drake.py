"""Drake convergence study (benchmark, not a test): contact error vs timestep and discrete solver.

For Drake's discrete TAMSI and SAP contact solvers, the contact-path error against the exact
reference (the Lagrangian at its default rtol 1e-12) up to the comparison horizon, the cost in
steps per second of wall time, and the fitted order p in error ~ dt^p. With ``--checks``, every
trajectory check value of the given scenarios (contact path, orientation, slip, penetration,
energy drift, lift-off time) at one setting, with the wall time: the study behind the adapter's
defaults. Run: python benchmarks/convergence_drake.py [--scenarios free_slow double_half] [--quick]
       python benchmarks/convergence_drake.py --checks [--solver tamsi] [--dt 1e-4]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _env import describe

from crossval import models
from crossval.checks import metrics
from crossval.checks.pipeline import reference_trajectory
from crossval.checks.trajectories import comparison_horizon
from crossval.engines import get_engine
from crossval.foundations.params import PAPER
from crossval.foundations.scenarios import SCENARIOS

DTS = (1e-3, 5e-4, 2e-4, 1e-4)
SOLVERS = ("tamsi", "sap")
CHECK_SCENARIOS = ("paper_free", "paper_single", "paper_double", "free_slow", "single_reduced",
                   "double_half")


def horizon(ref):
    """(samples before the comparison horizon or None, its time or None) as the main job uses."""
    t_stop, _ = comparison_horizon(ref, PAPER, models.CONTACT_FRICTION)
    return metrics.samples_before(ref, t_stop), t_stop


def check_values(tr, ref) -> dict[str, float]:
    """The values crossval.checks.trajectories.check_trajectory compares for a contact engine, plus lift-off."""
    until, _ = horizon(ref)
    d = metrics.trajectory_distance(tr, ref, until)
    t_ref, t_eng = ref.lift_off_time, metrics.lift_off_time(tr, PAPER, "height")
    lift = (0.0 if t_ref is None and t_eng is None else np.inf if t_ref is None or t_eng is None
            else abs(t_eng - t_ref))
    return {"contact_path": d["path"], "orientation": d["orientation"],
            "slip": metrics.slip_speed(tr, until),
            "penetration": metrics.penetration(tr, PAPER, until),
            "energy_drift": metrics.energy_drift(tr, PAPER, until), "lift_off_time": lift,
            "t_lift": t_eng, "t_lift_ref": t_ref}


def convergence(scenarios, dts) -> None:
    eng = get_engine("drake")
    for sc in scenarios:
        ref = reference_trajectory(sc)
        until, t_stop = horizon(ref)
        span = f"0-{t_stop:g} s" if t_stop is not None else f"{ref.t[-1]:g} s"
        print(f"\nscenario {sc} ({span}), max contact-path error vs the Lagrangian")
        print(f"{'solver':7s} " + " ".join(f"{'dt=' + format(dt, 'g'):>19s}" for dt in dts)
              + "   order")
        for solver in SOLVERS:
            errs, cells = [], []
            for dt in dts:
                tr = eng.simulate(sc, dt=dt, approximation=solver)
                err = float(metrics.error_vs_time(tr, ref)[slice(0, until)].max())
                sps = tr.meta["steps"] / tr.meta["wall_time_s"]
                errs.append(err)
                cells.append(f"{err:8.1e} ({sps / 1e3:5.1f}k/s)")
            p = np.polyfit(np.log(dts), np.log(errs), 1)[0]
            print(f"{solver:7s} " + " ".join(f"{c:>19s}" for c in cells) + f"   {p:5.2f}")


def checks(scenarios, solver: str, dt: float, overrides: dict) -> None:
    eng = get_engine("drake")
    keys = ("contact_path", "orientation", "slip", "penetration", "energy_drift", "lift_off_time")
    print(f"\nsolver {solver}, dt {dt:g}, overrides {overrides or '-'}")
    print(f"{'scenario':15s} {'horizon':>8s} " + " ".join(f"{k:>13s}" for k in keys)
          + f" {'t_lift':>7s} {'wall s':>7s} {'steps':>7s}")
    total = 0.0
    for sc in scenarios:
        ref = reference_trajectory(sc)
        tr = eng.simulate(sc, dt=dt, approximation=solver, **overrides)
        v = check_values(tr, ref)
        _, t_stop = horizon(ref)
        wall = tr.meta["wall_time_s"]
        total += wall
        t_lift = "-" if v["t_lift"] is None else f"{v['t_lift']:.3f}"
        span = f"{t_stop:.3g}" if t_stop else "all"
        print(f"{sc:15s} {span:>8s} "
              + " ".join(f"{v[k]:13.2e}" for k in keys)
              + f" {t_lift:>7s} {wall:7.2f} {tr.meta['steps']:7d}", flush=True)
    print(f"total wall time {total:.1f} s")


def _overrides(pairs) -> dict:
    out = {}
    for item in pairs or ():
        key, _, value = item.partition("=")
        out[key] = value if key in ("start",) else float(value)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=None)
    ap.add_argument("--quick", action="store_true", help="dt 1e-3 and 5e-4 only")
    ap.add_argument("--checks", action="store_true", help="all check values at one setting")
    ap.add_argument("--solver", default="tamsi", choices=SOLVERS + ("lagged", "similar"))
    ap.add_argument("--dt", type=float, default=None, help="default: the adapter's DEFAULT_DT")
    ap.add_argument("--set", nargs="*", metavar="KEY=VALUE",
                    help="contact overrides, e.g. point_stiffness=1e6 start=touching")
    args = ap.parse_args()
    print(describe())
    if args.checks:
        from crossval.engines.drake_ import DEFAULT_DT

        scenarios = args.scenarios or [s for s in CHECK_SCENARIOS if s in SCENARIOS]
        checks(scenarios, args.solver, args.dt or DEFAULT_DT, _overrides(args.set))
    else:
        convergence(args.scenarios or ["free_slow", "double_half"], DTS[:2] if args.quick else DTS)


if __name__ == "__main__":
    main()
