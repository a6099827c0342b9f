"""Which model property makes a contact engine's closed loop differ from the exact one?

Runs one closed-loop scenario (default ``line``, 6 s, the reference heading controller) on the
exact reference (Pinocchio) and on the contact engines at several settings, and prints each
run's largest horizontal path difference from the reference at the control ticks, its largest
accelerometer difference, and its tracking measure. The variants separate the two candidate
causes:

* the time-stepping scheme: MuJoCo at dt 1e-4 with RK4 (its default) and with semi-implicit
  Euler; PyBullet and Drake (both first order) at dt 1e-4 and 5e-5: a first-order scheme's
  difference halves with dt;
* the contact model: PyBullet (impulses) against Drake (compliant point contact) at the same
  dt: if the time stepping dominates, they agree with each other far better than either
  agrees with the exact model.

Usage: python benchmarks/closed_loop_attribution.py [--scenario line] [--quick]
(--quick: dt 1e-4 only, no halving). Prints the machine and versions first.
"""

from __future__ import annotations

import argparse
import time

from _env import describe

from crossval.closedloop.compare import path_difference, sensor_differences, tracking_error
from crossval.closedloop.scenarios import run_scenario
from crossval.closedloop.study import MAIN_MEASURE
from crossval.engines import get_engine
from crossval.foundations.params import PAPER


def variants(quick: bool) -> list[tuple[str, str, dict]]:
    out = [("mujoco", "RK4, dt 1e-4 (default)", {}),
           ("mujoco", "Euler, dt 1e-4", {"integrator": "Euler"}),
           ("pybullet", "dt 1e-4 (default)", {}), ("drake", "dt 1e-4 (default)", {})]
    if not quick:
        out += [("pybullet", "dt 5e-5", {"dt": 5e-5}), ("drake", "dt 5e-5", {"dt": 5e-5})]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="line")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    print(describe())
    engines = {n: get_engine(n) for n in ("pinocchio", "mujoco", "pybullet", "drake")}
    t0 = time.perf_counter()
    ref = run_scenario(args.scenario, engines["pinocchio"], PAPER)
    measure = MAIN_MEASURE[ref.meta.get("scenario_kind", args.scenario)]
    print(f"scenario {args.scenario}: reference pinocchio {measure} "
          f"{tracking_error(ref)[measure]:.6g} ({time.perf_counter() - t0:.1f} s)")
    runs = {}
    print(f"\n{'engine':<10}{'settings':<26}{'path diff':>12}{'accel diff':>12}"
          f"{measure:>20}{'wall s':>8}")
    for name, label, opts in variants(args.quick):
        t0 = time.perf_counter()
        run = run_scenario(args.scenario, engines[name], PAPER, plant_options=opts)
        runs[(name, label)] = run
        print(f"{name:<10}{label:<26}{path_difference(run, ref):>12.3e}"
              f"{sensor_differences(run, ref)['accel']:>12.3e}"
              f"{tracking_error(run)[measure]:>20.6g}{time.perf_counter() - t0:>8.1f}")
    pb, dr = runs[("pybullet", "dt 1e-4 (default)")], runs[("drake", "dt 1e-4 (default)")]
    print(f"\npybullet against drake, both dt 1e-4: path {path_difference(pb, dr):.3e}, "
          f"accel {sensor_differences(pb, dr)['accel']:.3e}")
    for e in engines.values():
        e.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
