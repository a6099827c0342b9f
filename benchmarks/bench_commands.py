"""Wall time of the main commands as a newcomer runs them, against issue 15's targets (not a
test).

Each command runs in a fresh process (imports, model loading and the report included), in a
temporary folder, ``repeat`` times (best and all reported), with its CPU time (the process and
its children, from ``resource.getrusage``):

* ``crossval run`` (every engine that loads: the Lagrangian, Pinocchio, MuJoCo, PyBullet and
  Drake; target <= 90 s), and ``crossval run --engines pinocchio mujoco pybullet`` (the three
  turn-1 engines; target <= 60 s); Drake's share is the difference;
* ``crossval run --quick`` (target <= 15 s);
* ``crossval oracle export DIR`` (target <= 15 s);
* ``crossval table`` (target <= 10 s);

then the machine's yardstick, MuJoCo's raw ``mj_step`` rate on the suite's model (steps/s),
measured before and after each command and before and after them all in the same run, so that figures from another machine
can be compared as ratios, and once in two processes at once (the machine's own capacity for two
parallel jobs, which bounds what ``crossval run``'s two workers can give). Each run also shows
the hypervisor's steal share of the machine's CPU time while it ran (``/proc/stat``): on a
shared virtual machine it moves the figures by tens of per cent. A run's exit status 1 (a check failed) is reported, not fatal.

    python benchmarks/bench_commands.py [--repeat N] [--only NAME ...]
"""

from __future__ import annotations

import argparse
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _env import cpu_ticks, describe, steal_share  # noqa: E402
from bench_oracle import describe_pair, yardstick  # noqa: E402

CROSSVAL = [sys.executable, "-m", "crossval.cli"]

#: (label, arguments, target wall seconds)
COMMANDS = (
    ("run", ["run", "--out", "full"], 90.0),
    ("run, three turn-1 engines", ["run", "--engines", "pinocchio", "mujoco", "pybullet",
                                   "--out", "three"], 60.0),
    ("run --quick", ["run", "--quick", "--out", "quick"], 15.0),
    ("oracle export", ["oracle", "export", "oracle"], 15.0),
    ("table", ["table"], 10.0),
)


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def timed(args, cwd) -> tuple[float, float, int]:
    """(wall s, CPU s of the process and its children, exit status) of one fresh command."""
    cpu0, t0 = _children_cpu(), time.perf_counter()
    r = subprocess.run(CROSSVAL + args, cwd=cwd, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
    if r.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(args)} failed ({r.returncode}): {r.stderr.strip()[-500:]}")
    return wall, cpu, r.returncode


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--only", nargs="+", metavar="LABEL", help="labels to run (default all)")
    args = ap.parse_args(argv)
    print(describe())
    before = yardstick()
    print(f"yardstick before: MuJoCo raw mj_step {before:,.0f} steps/s")
    work = Path(tempfile.mkdtemp(prefix="crossval-bench-commands-"))
    best = {}
    try:
        for label, cmd, target in COMMANDS:
            if args.only and label not in args.only:
                continue
            runs = []
            for _ in range(args.repeat):
                y0, t0 = yardstick(), cpu_ticks()
                wall, cpu, rc = timed(cmd, work)
                st, y1 = steal_share(t0, cpu_ticks()), yardstick()
                runs.append((wall, cpu, rc, f"{st}, yardstick {y0 / 1000:.1f}k -> {y1 / 1000:.1f}k"))
            wall, cpu, rc, _ = min(runs)
            best[label] = wall
            flag = "meets" if wall <= target else "MISSES"
            print(f"{label:28s} best {wall:6.1f} s wall, {cpu:6.1f} s CPU  (target <= {target:g} s:"
                  f" {flag}; exit {rc})  all: "
                  + ", ".join(f"{w:.1f} ({st})" for w, _, _, st in runs))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if "run" in best and "run, three turn-1 engines" in best:
        print(f"Drake's share of crossval run: {best['run'] - best['run, three turn-1 engines']:.1f}"
              " s wall")
    after = yardstick()
    print(f"yardstick after: MuJoCo raw mj_step {after:,.0f} steps/s (this machine, this run)")
    print(describe_pair())
    return 0


if __name__ == "__main__":
    sys.exit(main())
