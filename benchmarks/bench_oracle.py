"""Wall time of the oracle's commands as a newcomer runs them (not a test; issue 12).

Each command runs in a fresh process (imports and model loading included), in a temporary
folder, ``repeat`` times (best and all reported):

* ``crossval oracle export DIR`` (the paper preset; default verification ``samples``);
* ``crossval oracle export DIR --params tests/data/third_robot.toml`` (another robot);
* ``crossval check --matrices DIR/oracle.json`` and ``crossval check --trajectory
  DIR/trajectories/double_half.csv`` on the export;

then the machine's yardstick, MuJoCo's raw ``mj_step`` rate on the suite's model (steps/s), in
the same run, so that figures from another machine can be compared as ratios.

    python benchmarks/bench_oracle.py [--repeat N]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _env import describe  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CROSSVAL = [sys.executable, "-m", "crossval.cli"]


def _timed(args, cwd) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(CROSSVAL + args, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed ({r.returncode}): {r.stderr.strip()[-500:]}")
    return wall


def yardstick(n_steps: int = 20000) -> float:
    """MuJoCo raw mj_step steps per second on the committed paper model (best of 3)."""
    import mujoco

    from crossval import models

    model = mujoco.MjModel.from_xml_path(str(models.model_path("mjcf", "paper")))
    data = mujoco.MjData(model)
    best = 0.0
    for _ in range(3):
        mujoco.mj_resetData(model, data)
        t0 = time.perf_counter()
        for _ in range(n_steps):
            mujoco.mj_step(model, data)
        best = max(best, n_steps / (time.perf_counter() - t0))
    return best


def yardstick_pair(n_steps: int = 20000) -> tuple[float, float, float]:
    """(alone, pair_1, pair_2): :func:`yardstick` in one process, then in two processes at
    once. On a 2-core machine the pair's sum against twice ``alone`` is the machine's own
    parallel capacity: what two workers can give at best (on this machine's 2 vCPUs each of
    two simultaneous processes ran 20-30 % slower than one alone, 2026-12-17)."""
    import multiprocessing

    alone = yardstick(n_steps)
    with multiprocessing.get_context("fork").Pool(2) as pool:
        pair = pool.map(yardstick, [n_steps, n_steps])
    return alone, pair[0], pair[1]


def describe_pair(n_steps: int = 20000) -> str:
    """One line: the yardstick alone and two at once, and the pair's capacity."""
    alone, a, b = yardstick_pair(n_steps)
    return (f"yardstick: MuJoCo raw mj_step {alone:,.0f} steps/s alone; two processes at once "
            f"{a:,.0f} and {b:,.0f} (capacity {(a + b) / alone:.2f} of 2 cores)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args(argv)
    print(describe())
    third = str(ROOT / "tests" / "data" / "third_robot.toml")
    work = Path(tempfile.mkdtemp(prefix="crossval-bench-oracle-"))
    try:
        rows = [
            ("oracle export (paper)", lambda k: ["oracle", "export", f"paper{k}"]),
            ("oracle export --params third_robot", lambda k: ["oracle", "export", f"third{k}",
                                                              "--params", third]),
            ("check --matrices", lambda k: ["check", "--matrices", "paper0/oracle.json"]),
            ("check --trajectory double_half", lambda k: [
                "check", "--trajectory", "paper0/trajectories/double_half.csv"]),
        ]
        for label, make in rows:
            walls = [_timed(make(k), work) for k in range(args.repeat)]
            print(f"{label:40s} best {min(walls):6.1f} s   all " +
                  ", ".join(f"{w:.1f}" for w in walls))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"yardstick: MuJoCo raw mj_step {yardstick():,.0f} steps/s on this machine, this run")
    return 0


if __name__ == "__main__":
    sys.exit(main())
