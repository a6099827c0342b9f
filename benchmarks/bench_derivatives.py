"""Cost of the derivatives of the constrained rolling dynamics (not a test).

Prints the machine and versions, then the time per call (best of five repeats, one BLAS
thread) of, on the paper robot at a few seeded states:

* one qdd evaluation, ``crossval.lagrangian.accelerations`` (the KKT solve; the unit);
* the exact derivatives, ``crossval.lagrangian.derivatives.acceleration_derivatives``: qdd,
  dqdd/dq, dqdd/dqd, dqdd/dtau (compiled terms, and the generated Python);
* the generated terms alone (M, h, A, c and their first derivatives; compiled);
* what the same Jacobians cost by central differences of qdd (2 x 22 evaluations);
* the engines' routes (crossval/engines/derivatives_.py): Pinocchio's RNEA derivatives and
  Drake's AutoDiffXd, each through the same KKT elimination.

    python benchmarks/bench_derivatives.py
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
import timeit  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _env import describe  # noqa: E402

from crossval import lagrangian as L  # noqa: E402
from crossval.errors import EngineNotAvailable  # noqa: E402
from crossval.foundations.params import PAPER  # noqa: E402
from crossval.lagrangian import derivatives as D  # noqa: E402


def _per_call(fn) -> float:
    timer = timeit.Timer(fn)
    n, _ = timer.autorange()
    return min(timer.repeat(repeat=5, number=n)) / n


def _central_differences(q, qd, tau, h=1e-6):
    cols = []
    for x, k in ((q, 0), (qd, 1), (tau, 2)):
        for e in np.eye(x.size):
            args_p, args_m = [q, qd, tau], [q, qd, tau]
            args_p[k], args_m[k] = x + h * e, x - h * e
            cols.append((L.accelerations(*args_p) - L.accelerations(*args_m)) / (2 * h))
    return np.array(cols).T


def _states(n=3):
    rng = np.random.default_rng(20161)
    out = []
    for _ in range(n):
        q = rng.uniform(-np.pi, np.pi, 9)
        q[1] = rng.uniform(0.5, np.pi - 0.5)
        out.append((q, rng.normal(size=9), rng.normal(size=4)))
    return out


def _engine_rows():
    from crossval.engines import derivatives_ as ED
    from crossval.engines import get_engine

    rows = []
    for name in ED.DERIVATIVES:
        try:
            eng = get_engine(name, PAPER)
        except EngineNotAvailable as exc:
            rows.append((f"{name}: not available ({exc})", None))
            continue
        rows.append((f"{name} constrained derivatives (engine route)",
                     lambda e=eng: [ED.acceleration_derivatives(e, *s) for s in STATES]))
    return rows


STATES = _states()


def main() -> None:
    print(describe())
    print(f"terms backend: {D.backend()}")
    n = len(STATES)
    unit = _per_call(lambda: [L.accelerations(*s) for s in STATES]) / n
    rows = [
        ("exact derivatives (compiled terms)",
         lambda: [D.acceleration_derivatives(*s) for s in STATES]),
        ("exact derivatives (generated Python)",
         lambda: [D.acceleration_derivatives(*s, compiled=False) for s in STATES]),
        ("exact derivatives, locked", lambda: [D.acceleration_derivatives(*s, locked=True)
                                              for s in STATES]),
        ("generated terms alone (compiled)", lambda: [D.terms(s[0], s[1]) for s in STATES]),
        ("central differences of qdd (44 evaluations)",
         lambda: [_central_differences(*s) for s in STATES]),
        *_engine_rows(),
    ]
    print(f"{'one qdd evaluation (accelerations, KKT)':55s} {unit * 1e6:9.1f} us   1.0 x")
    for label, fn in rows:
        if fn is None:
            print(label)
            continue
        t = _per_call(fn) / n
        print(f"{label:55s} {t * 1e6:9.1f} us {t / unit:5.1f} x")


if __name__ == "__main__":
    main()
