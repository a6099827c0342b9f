"""Benchmark of the hand-derived Lagrangian (not a test).

Prints the machine and versions, then: time per mass-matrix evaluation (public API and raw
generated function), per ODE right-hand side, per `accelerations` call (KKT and elimination),
and the wall time of every scenario at the default rtol (DOP853). Goal: a 5-s scenario < 2 s on one
core. BLAS threads are pinned to one before numpy is imported.

    python benchmarks/bench_lagrangian.py [--regen]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import timeit  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402

from crossval import lagrangian as L  # noqa: E402
from crossval.foundations.params import PAPER  # noqa: E402
from crossval.foundations.scenarios import SCENARIOS  # noqa: E402


def _per_call(fn, min_time: float = 0.3) -> float:
    timer = timeit.Timer(fn)
    n, _ = timer.autorange()
    best = min(timer.repeat(repeat=5, number=max(n, int(n * min_time / 0.2))))
    return best / max(n, int(n * min_time / 0.2))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--regen", action="store_true",
                        help="also time `python -m crossval.lagrangian.symbolic --check` (full regeneration)")
    args = parser.parse_args()

    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} logical CPUs")
    print(f"python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}")

    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, 9)
    q[1] = 1.2
    qd = rng.normal(size=9)
    gen = L._GENERATED["corrected"]
    P = L._ptuple(PAPER)
    prob = L._Problem(gen, P, PAPER, "kkt", np.zeros(4), None)
    y = np.concatenate([q, qd, [0.0]])
    ql, qdl = q.tolist(), qd.tolist()
    rows = [
        ("mass_matrix (public, -> ndarray)", lambda: L.mass_matrix(q)),
        ("mass_matrix (generated, tuple)", lambda: gen.mass_matrix(ql, P)),
        ("kkt terms (generated, tuple)", lambda: gen.kkt(ql, qdl, P)),
        ("ODE right-hand side (KKT)", lambda: prob.rhs(0.0, y)),
        ("accelerations, method=kkt", lambda: L.accelerations(q, qd)),
        ("accelerations, method=elimination", lambda: L.accelerations(q, qd, method="elimination")),
    ]
    print("\nper call (best of 5):")
    for label, fn in rows:
        print(f"  {label:36s} {_per_call(fn) * 1e6:8.1f} us")

    print(f"\nscenarios (paper robot, corrected, DOP853 rtol {L.DEFAULT_RTOL:g} atol {L.DEFAULT_ATOL:g}, 501 samples):")
    print(f"  {'scenario':14s} {'t_end':>5s} {'wall s':>7s} {'integr. s':>9s} {'nfev':>6s} "
          f"{'max|dE|':>9s} {'max|A qd|':>9s} {'lift-off':>8s}")
    for name, sc in SCENARIOS.items():
        t0 = time.perf_counter()
        tr = L.simulate(name)
        wall = time.perf_counter() - t0
        if sc.tau.any():
            dE = np.max(np.abs(tr.energy - tr.energy[0] - tr.work)) / np.max(np.abs(tr.energy))
        else:
            dE = np.max(np.abs(tr.energy - tr.energy[0])) / abs(tr.energy[0])
        lo = tr.lift_off_time
        print(f"  {name:14s} {sc.t_end:5.1f} {wall:7.3f} {tr.meta['wall_time_s']:9.3f} "
              f"{tr.meta['nfev']:6d} {dE:9.2e} {tr.constraint_residual.max():9.2e} "
              f"{'-' if lo is None else f'{lo:.3f}':>8s}")

    if args.regen:
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "crossval.lagrangian.symbolic", "--check"],
                              capture_output=True, text=True)
        print(f"\nregeneration (--check, both variants): {time.perf_counter() - t0:.1f} s, "
              f"exit {proc.returncode}")


if __name__ == "__main__":
    main()
