"""Convergence study (benchmark, not a test): contact-engine error vs timestep and integrator.

For MuJoCo (RK4, implicitfast, Euler) and PyBullet, the contact-path error after the scenario's
horizon against the exact reference (the Lagrangian at its default rtol 1e-12), the cost in steps per second
of wall time, and the fitted order p in error ~ dt^p. Tells a user which settings reach a given
accuracy. Drake's study (discrete TAMSI and SAP, benchmarks/convergence_drake.py) follows, unless
--no-drake. Run: python benchmarks/convergence.py [--scenarios free_slow double_half] [--quick]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _env import describe  # noqa: E402

from crossval.checks import metrics  # noqa: E402
from crossval.checks.pipeline import reference_trajectory  # noqa: E402
from crossval.engines import get_engine  # noqa: E402

DTS = (1e-3, 5e-4, 2e-4, 1e-4)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["free_slow", "double_half"])
    ap.add_argument("--quick", action="store_true", help="dt 1e-3 and 5e-4 only")
    ap.add_argument("--no-drake", action="store_true", help="skip Drake's study")
    args = ap.parse_args()
    dts = DTS[:2] if args.quick else DTS
    print(describe())
    mj, pb = get_engine("mujoco"), get_engine("pybullet")
    runs = [("mujoco", "RK4"), ("mujoco", "implicitfast"), ("mujoco", "Euler"), ("pybullet", "-")]
    for sc in args.scenarios:
        ref = reference_trajectory(sc)
        print(f"\nscenario {sc} ({ref.t[-1]:g} s), contact-path error at the end vs the Lagrangian")
        print(f"{'engine':9s} {'integrator':13s} " + " ".join(f"{'dt=' + format(dt, 'g'):>18s}" for dt in dts) + "   order")
        for engine, integ in runs:
            errs, cells = [], []
            for dt in dts:
                if engine == "mujoco":
                    tr = mj.simulate(sc, dt=dt, integrator=integ)
                else:
                    tr = pb.simulate(sc, dt=dt)
                err = float(metrics.error_vs_time(tr, ref).max())
                sps = tr.meta["steps"] / tr.meta["wall_time_s"]
                errs.append(err)
                cells.append(f"{err:8.1e} ({sps / 1e3:5.1f}k/s)")
            p = np.polyfit(np.log(dts), np.log(errs), 1)[0]
            print(f"{engine:9s} {integ:13s} " + " ".join(f"{c:>18s}" for c in cells) + f"   {p:5.2f}")
    if not args.no_drake:
        from convergence_drake import convergence as drake_convergence

        print("\nDrake (discrete TAMSI and SAP; the contact path up to the comparison horizon)")
        drake_convergence(args.scenarios, dts)


if __name__ == "__main__":
    main()
