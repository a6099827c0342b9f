"""The LQR study's full matrix and its cost (not a test): every designer's gains on every
model's plant (crossval.closedloop.lqr.lqr_study(..., full=True)), on the paper, prototype and
third robots, at the default period, push and horizon; then the worst value of each tolerance
row of the LQR checks (the figures crossval/checks/tolerances.py records) and the CPU seconds
of the default (cheap) matrix. Writes the paper robot's full study to ``--out`` (default
``benchmarks/lqr_matrix.json``: date, command, machine and versions, commit, the study), which
the report's derivatives section shows beside the run's own (cheaper) matrix.

    python benchmarks/bench_lqr.py [--robots paper,prototype,third] [--out FILE]
"""

from __future__ import annotations

import argparse
import datetime
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _env import describe  # noqa: E402

from crossval.closedloop import lqr  # noqa: E402
from crossval.engines import model_names  # noqa: E402
from crossval.foundations import jsonio  # noqa: E402
from crossval.foundations.params import PAPER, PROTOTYPE, load_params  # noqa: E402
from crossval.foundations.provenance import git_commit  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "lqr_matrix.json"
ROBOTS = {"paper": lambda: PAPER, "prototype": lambda: PROTOTYPE,
          "third": lambda: load_params(ROOT / "tests" / "data" / "third_robot.toml")}


def _rows(study: dict, worst: dict) -> None:
    for check in lqr.lqr_checks(study):
        key = (check.quantity, check.engine if check.quantity.startswith("lqr_gains") else "*")
        if not math.isfinite(worst.get(key, 0.0)) or check.value > worst.get(key, -1.0):
            worst[key] = check.value


def _print(name: str, study: dict) -> None:
    print(f"\n{name}: {study['states']} states, PBH margin {study['pbh_margin']:.3g}, "
          f"CPU {study['cpu_s']:.2f} s; not designed {study['not_designed']}, "
          f"not run {study['not_run']}")
    for label, d in study["designs"].items():
        diff = d["gain_difference"]
        print(f"  {label:24s} radius {d['exact_radius']:.5f}  slowest {d['slowest_rate']:.4f} "
              f"1/s  cpu {d['cpu_s']:.3f} s  gains "
              + ("(reference)" if diff is None else
                 " ".join(f"{k} {v:.2e}" for k, v in diff.items())))
    for label, row in study["matrix"].items():
        for plant, m in row.items():
            print(f"    {label:24s} on {plant:10s} stop {m['time_to_stop']:.3g} s  peak tau "
                  f"{m['peak_torque']:.4f}  final ({m['final_position'][0]:+.2e}, "
                  f"{m['final_position'][1]:+.2e})  decay err {m['decay_error']:.2e}  "
                  f"linear dev {m['linear_deviation']:.2e}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default=",".join(ROBOTS))
    ap.add_argument("--out", type=Path, default=OUT, help="the paper robot's full study (JSON)")
    args = ap.parse_args()
    print(describe())
    models = {n: n for n in model_names()}
    worst: dict = {}
    for name in args.robots.split(","):
        params = ROBOTS[name]()
        study = lqr.lqr_study(params, models, full=True)
        _print(f"{name} (full matrix)", study)
        _rows(study, worst)
        if name == "paper":
            record = {"date": datetime.date.today().isoformat(),
                      "command": "python benchmarks/bench_lqr.py", "machine": describe(),
                      "commit": git_commit(ROOT), "robot": params.name,
                      "study": {**study, "matrix": {d: {p: {k: v for k, v in m.items()
                                                            if k not in ("t", "speed")}
                                                        for p, m in row.items()}
                                                    for d, row in study["matrix"].items()}}}
            args.out.write_text(jsonio.dumps(record, indent=1) + "\n")
            print(f"wrote {args.out}")
    start = time.process_time()
    lqr.lqr_study(PAPER, models)
    print(f"\ndefault (cheap) matrix, paper robot: {time.process_time() - start:.2f} s CPU")
    print("\nworst per tolerance row:")
    for (quantity, engine), value in sorted(worst.items()):
        print(f"  {quantity:28s} {engine:10s} {value:.4g}")


if __name__ == "__main__":
    main()
