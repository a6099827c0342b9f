"""Cost model of a randomized sweep (not a test).

Prints the machine and versions, then:

1. MEASURED: wall seconds per simulated second for each model at its default settings
   (Lagrangian DOP853 rtol 1e-12; Pinocchio RKMK-DOP853 rtol 1e-12; MuJoCo RK4 dt 1e-4; PyBullet
   dt 1e-4; Drake dt 1e-4), over the N cases of the sweep below (crossval.studies.sweep
   .make_cases), engine loading excluded; the engines are the sweep's defaults (every registered
   engine that loads); and their sum over the cases: the models' own simulation cost;
2. MEASURED: the wall time of the same sweep of N cases run serially in-process, and on a
   LocalCluster with 1 and with 2 workers (cluster start-up included and also shown on its own),
   in cases per minute, and each as a ratio to the models' own simulation cost (1 worker: the
   sweep's overhead per case; 2 workers: wall x 2 against it), and the speed-up from 1 to 2
   workers; and the same sweeps against the simulation their own tasks measured (the sum of
   the rows' simulation wall times, in the same worker processes at the same moment: the
   overhead of loading, checking and scheduling, free of the machine's speed drifting between
   the cost measurement of (1) and the sweeps, which on a shared machine moves by 20-50 %);
   and the machine's own capacity for two processes at once (MuJoCo's raw step rate in two
   processes against one alone), against which the 2-worker figure is also shown;
3. PROJECTED (not measured): a 10,000-case sweep on 1, 8 and 64 workers. Per-case cost comes
   from (2), and the 1 -> 2 worker parallel efficiency is assumed to hold at every size (cases
   are independent tasks, so scheduler overhead stays ~ms per task), plus the measured start-up.

    python benchmarks/bench_sweep.py [--sweep N] [--t-end T]

BLAS threads are pinned to one before numpy is imported (also in the workers, through the
environment). Timings on a shared machine are noisy; run it on a quiet one.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from _env import describe  # noqa: E402
from bench_oracle import yardstick_pair  # noqa: E402

from crossval import lagrangian  # noqa: E402
from crossval.families.scenarios.sweep import make_cases  # noqa: E402
from crossval.studies import sweep  # noqa: E402


def per_engine_cost(cases, engines) -> dict[str, list[float]]:
    """Wall seconds per simulated second, per model, over the cases (loading excluded)."""
    out: dict[str, list[float]] = {sweep.REFERENCE: []}
    for name in engines:
        out[name] = []
        for c in cases:
            sweep.get_cached_engine(name, c.params)  # load outside the timing
    for c in cases:
        initial = (np.asarray(c.q0), c.qd0)
        t0 = time.perf_counter()
        lagrangian.simulate(initial, c.t_end, tau=np.asarray(c.tau), params=c.params,
                            n_samples=c.n_samples)
        out[sweep.REFERENCE].append((time.perf_counter() - t0) / c.t_end)
        for name in engines:
            eng = sweep.get_cached_engine(name, c.params)
            t0 = time.perf_counter()
            eng.simulate(initial, c.t_end, tau=np.asarray(c.tau), n_samples=c.n_samples)
            out[name].append((time.perf_counter() - t0) / c.t_end)
    return out


def timed_sweep(n, t_end, **kw) -> tuple[float, dict]:
    """(wall s, execution info with ``sim_s``: the sum of the rows' own simulation wall times,
    measured inside the sweep's tasks, in the same processes at the same moment)."""
    t0 = time.perf_counter()
    res = sweep.run_sweep(n, seed=sweep.DEFAULT_SEED, t_end=t_end, progress=False, **kw)
    wall = time.perf_counter() - t0
    sim = sum(r["wall_s"] for r in res["rows"] if np.isfinite(r.get("wall_s", np.nan)))
    return wall, {**res["execution"], "sim_s": sim}


def in_run_line(label: str, wall: float, ex: dict, workers: int) -> str:
    """The sweep against the simulation its own tasks measured: wall x workers (start-up left
    out) and the tasks' own time, each over the sum of the rows' simulation times."""
    sim = ex["sim_s"]
    busy = sum(ex.get("case_wall_s", [])) or float("nan")
    return (f"  {label:<22} simulation {sim:5.1f} s in the tasks; tasks {busy / sim:.2f}x it; "
            f"wall x {workers} {workers * (wall - ex.get('startup_s', 0.0)) / sim:.2f}x it")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", type=int, default=12, help="cases (the costs and the sweeps)")
    ap.add_argument("--t-end", type=float, default=sweep.DEFAULT_T_END, dest="t_end")
    args = ap.parse_args()
    print(describe())
    import dask
    import distributed

    print(f"dask {dask.__version__}, distributed {distributed.__version__}")
    print()

    engines = sweep.default_engines()  # every registered engine that loads, as the sweep's
    cases = make_cases(args.sweep, seed=sweep.DEFAULT_SEED, t_end=args.t_end)
    cost = per_engine_cost(cases, engines)
    print(f"MEASURED wall s per simulated s (median [min-max] over {len(cases)} cases, "
          f"t_end {args.t_end:g} s, default settings, 1 process):")
    for name, v in cost.items():
        print(f"  {name:<11} {statistics.median(v):7.3f}  [{min(v):.3f}-{max(v):.3f}]")
    sim_total = sum(sum(v) for v in cost.values()) * args.t_end
    print(f"  the models' own simulation cost, all {len(cases)} cases: {sim_total:.1f} s "
          f"({sim_total / len(cases):.2f} s per case)")
    print()

    n = args.sweep
    serial_s, ex0 = timed_sweep(n, args.t_end, scheduler="serial")
    one_s, ex1 = timed_sweep(n, args.t_end, n_workers=1)
    two_s, ex2 = timed_sweep(n, args.t_end, n_workers=2)
    start = statistics.mean([ex1.get("startup_s", 0.0), ex2.get("startup_s", 0.0)])
    print(f"MEASURED sweep of {n} cases x {len(engines)} engines, t_end {args.t_end:g} s "
          "(wall, cluster start-up and worker engine loading included):")
    st1, st2 = ex1.get("startup_s", 0.0), ex2.get("startup_s", 0.0)
    print(f"  serial, in-process   {serial_s:7.1f} s   {60 * n / serial_s:5.1f} cases/min   "
          f"{serial_s / sim_total:.2f}x the simulation cost")
    print(f"  LocalCluster 1 worker {one_s:6.1f} s   {60 * n / one_s:5.1f} cases/min   "
          f"{one_s / sim_total:.2f}x ({(one_s - st1) / sim_total:.2f}x without start-up)")
    print(f"  LocalCluster 2 workers {two_s:5.1f} s   {60 * n / two_s:5.1f} cases/min   "
          f"{2 * two_s / sim_total:.2f}x ({2 * (two_s - st2) / sim_total:.2f}x without "
          "start-up), wall x 2")
    print(f"  cluster start-up ~{start:.1f} s; speed-up 1 -> 2 workers: {one_s / two_s:.2f}x "
          f"(parallel efficiency {one_s / two_s / 2:.0%})")
    print("  against the simulation measured inside the same sweep (no drift of the machine's "
          "speed between two measurements; contention between the workers is in both):")
    print(in_run_line("serial, in-process", serial_s, ex0, 1))
    print(in_run_line("LocalCluster 1 worker", one_s, ex1, 1))
    print(in_run_line("LocalCluster 2 workers", two_s, ex2, 2))
    print()

    alone, a, b = yardstick_pair()
    capacity = (a + b) / alone
    print(f"  the machine's own capacity, same run: MuJoCo raw mj_step {alone:,.0f} steps/s alone, "
          f"{a:,.0f} and {b:,.0f} in two processes at once: {capacity:.2f} of 2 cores; the 2-worker "
          f"figure against it: {2 * (two_s - st2) / sim_total * capacity / 2:.2f}x")
    print()

    per_case_1 = (one_s - ex1.get("startup_s", 0.0)) / n
    eff = min(1.0, one_s / two_s / 2)
    print("PROJECTED 10,000-case sweep (per-case cost from the 1-worker run, "
          f"{per_case_1:.2f} s/case; efficiency {eff:.0%} assumed at every size; not measured):")
    for w in (1, 8, 64):
        e = 1.0 if w == 1 else eff
        t = 10_000 * per_case_1 / (w * e) + start
        print(f"  {w:>3} workers: {t:9.0f} s = {t / 3600:6.2f} h")


if __name__ == "__main__":
    main()
