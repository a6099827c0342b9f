"""Convergence study (benchmark, not a test): contact-engine error vs timestep and integrator.

For MuJoCo (RK4, implicitfast, Euler), PyBullet and Drake (discrete TAMSI and SAP), the largest
contact-path error |(x, y) - (x, y)_ref| (m) up to the comparison horizon (the whole horizon when
the reference stays in contact, as both default scenarios do) against the exact reference (the
Lagrangian at its default rtol 1e-12), the cost in steps per second of wall time, and the fitted
order p in error ~ dt^p (least squares in log-log over every dt). Tells a user which settings
reach a given accuracy.

Writes the study to ``--out`` (default ``benchmarks/convergence.json``: date, command, machine,
versions, and per scenario and run the dts in s, errors in m, steps/s and the order), which the
report's scenarios section reads and draws (error against dt, the fitted order per run), and
prints it as a table.

Run: python benchmarks/convergence.py [--scenarios free_slow double_half] [--quick] [--no-drake]
     [--out benchmarks/convergence.json]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _env import cpu_model, describe  # noqa: E402

from crossval import models  # noqa: E402
from crossval.checks import metrics  # noqa: E402
from crossval.checks.pipeline import reference_trajectory  # noqa: E402
from crossval.checks.trajectories import comparison_horizon  # noqa: E402
from crossval.engines import get_engine  # noqa: E402
from crossval.foundations.params import PAPER  # noqa: E402
from crossval.studies.run import versions  # noqa: E402

DTS = (1e-3, 5e-4, 2e-4, 1e-4)
#: (engine, integrator or contact solver, keyword of the adapter's simulate) of every run.
RUNS = (("mujoco", "RK4", "integrator"), ("mujoco", "implicitfast", "integrator"),
        ("mujoco", "Euler", "integrator"), ("pybullet", "-", None),
        ("drake", "tamsi", "approximation"), ("drake", "sap", "approximation"))
OUT = Path(__file__).resolve().parent / "convergence.json"


def fitted_order(dts, errors) -> float:
    """p of the least-squares line log(error) = p log(dt) + c over every (dt, error)."""
    return float(np.polyfit(np.log(dts), np.log(errors), 1)[0])


def run(engine: str, setting: str, keyword: str | None, scenario: str, dts, ref) -> dict:
    """One run's errors (m, up to the comparison horizon) and cost at every dt."""
    eng = get_engine(engine)
    t_stop, _ = comparison_horizon(ref, PAPER, models.CONTACT_FRICTION)
    until = metrics.samples_before(ref, t_stop)
    errors, rates = [], []
    for dt in dts:
        tr = eng.simulate(scenario, dt=dt, **({keyword: setting} if keyword else {}))
        errors.append(float(metrics.error_vs_time(tr, ref)[slice(0, until)].max()))
        rates.append(tr.meta["steps"] / tr.meta["wall_time_s"])
    return {"engine": engine, "setting": setting, "dt_s": list(dts), "error_m": errors,
            "steps_per_s": rates, "order": fitted_order(dts, errors)}


def study(scenarios, dts, drake: bool = True) -> dict:
    """The study's JSON (see the module's docstring)."""
    out = {"date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
           "command": "python benchmarks/convergence.py " + " ".join(sys.argv[1:]),
           "machine": {"platform": platform.platform(), "cpu": cpu_model(),
                       "cpu_count": os.cpu_count()},
           "versions": {**versions(), **{k: v for e in ("pinocchio", "mujoco", "pybullet", "drake")
                                         for k, v in _engine_versions(e).items()}},
           "quantity": "largest contact-path error |(x, y) - (x, y)_ref| up to the comparison "
                       "horizon, m",
           "scenarios": {}}
    for sc in scenarios:
        ref = reference_trajectory(sc)
        t_stop, _ = comparison_horizon(ref, PAPER, models.CONTACT_FRICTION)
        runs = [run(e, s, k, sc, dts, ref) for e, s, k in RUNS if drake or e != "drake"]
        out["scenarios"][sc] = {"t_end_s": float(ref.t[-1]),
                                "horizon_s": None if t_stop is None else float(t_stop),
                                "runs": runs}
    return out


def _engine_versions(name: str) -> dict:
    try:
        return get_engine(name).versions()
    except Exception as exc:  # an engine that does not load is recorded as such  # noqa: BLE001
        return {name: f"not loaded ({type(exc).__name__})"}


def table(result: dict) -> str:
    """The study as text: per scenario a row per run, error (m) and k steps/s at each dt."""
    lines = []
    for sc, s in result["scenarios"].items():
        dts = s["runs"][0]["dt_s"] if s["runs"] else []
        lines.append(f"\nscenario {sc} (0-{s['t_end_s']:g} s, compared to "
                     f"{s['horizon_s'] if s['horizon_s'] is not None else s['t_end_s']:g} s), "
                     "largest contact-path error (m) vs the Lagrangian")
        lines.append(f"{'engine':9s} {'setting':13s} "
                     + " ".join(f"{'dt=' + format(dt, 'g'):>18s}" for dt in dts) + "   order")
        for r in s["runs"]:
            cells = [f"{e:8.1e} ({k / 1e3:5.1f}k/s)" for e, k in zip(r["error_m"], r["steps_per_s"])]
            lines.append(f"{r['engine']:9s} {r['setting']:13s} "
                         + " ".join(f"{c:>18s}" for c in cells) + f"   {r['order']:5.2f}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["free_slow", "double_half"])
    ap.add_argument("--quick", action="store_true", help="dt 1e-3 and 5e-4 only")
    ap.add_argument("--no-drake", action="store_true", help="skip Drake's runs")
    ap.add_argument("--out", type=Path, default=OUT, help=f"the study's JSON (default {OUT})")
    args = ap.parse_args()
    print(describe())
    result = study(args.scenarios, DTS[:2] if args.quick else DTS, drake=not args.no_drake)
    print(table(result))
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
