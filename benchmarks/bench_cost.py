"""Cost of each model against its engine's raw cost (not a test; issue 15, item 1).

Prints the machine and versions, then for one scenario (default double_half, 2 s):

* each model's wall seconds per simulated second through its crossval adapter (loading
  excluded; the best of three runs, as the raw loops), the engine's raw cost for the same work,
  and their ratio:
  - MuJoCo: a bare ``mj_step`` loop of the same number of steps on the adapter's compiled
    model (also as one ``mj_step(m, d, n)`` call, which the adapter makes per sample, and
    ``mujoco.rollout`` of them, when this MuJoCo has it);
  - PyBullet: a bare ``stepSimulation`` loop of the same number of steps on the adapter's
    client;
  - Pinocchio: its C++ ``crba`` + ``nonLinearEffects`` per evaluation, times the evaluations
    its integrator makes (``meta["nfev"]``) -- the work a compiled step could not avoid; ``aba``
    shown too, and every C++ call one evaluation makes (``forwardDynamics`` with the rolling
    rows, which runs computeAllTerms and the KKT solve; ``integrate``; ``Jexp6``); the default
    (RKMK-DOP853) and the fixed-step RKMK4 (dt 5e-4) both;
  - Lagrangian: one call of the generated right-hand side (``crossval.lagrangian.accelerations``)
    times the evaluations DOP853 made (its ``nfev``);
  - Drake: the adapter only (its raw loop is the simulator's own ``AdvanceTo``).
* the yardstick of this machine: MuJoCo's raw ``mj_step`` rate (steps/s), in the same run;
* with ``--results reports/results.json``: the main job's phases from that run.

    python benchmarks/bench_cost.py [--scenario NAME] [--t-end T] [--results FILE]

BLAS threads are pinned to one before numpy is imported. Timings on a shared machine are
noisy; run it on a quiet one.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from _env import describe  # noqa: E402

from crossval import lagrangian  # noqa: E402
from crossval.engines import available_engines, get_engine  # noqa: E402
from crossval.foundations.scenarios import get_scenario  # noqa: E402


def _best(fn, repeat: int = 3) -> float:
    """The smallest wall time of ``repeat`` calls of fn (s)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def raw_mujoco(eng, n_steps: int) -> tuple[float, float | None, str]:
    import mujoco

    m, d = eng.model, eng.data
    mujoco.mj_forward(m, d)
    state = None

    def loop():
        for _ in range(n_steps):
            mujoco.mj_step(m, d)

    step = _best(loop)
    in_c = _best(lambda: mujoco.mj_step(m, d, n_steps))  # the n steps in one call
    rollout_s, note = None, f"mj_step(m, d, n) {in_c / n_steps * 1e6:.1f} us a step; "
    try:
        from mujoco import rollout

        size = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        state = np.empty(size)
        mujoco.mj_getState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        rollout_s = _best(lambda: rollout.rollout(m, d, state[None, :], nstep=n_steps))
    except Exception as exc:  # noqa: BLE001 - reported, not fatal
        note += f"rollout n/a ({type(exc).__name__}: {str(exc).splitlines()[0][:60]})"
    return step, rollout_s, note


def raw_pybullet(eng, n_steps: int) -> float:
    import pybullet

    def loop():
        for _ in range(n_steps):
            pybullet.stepSimulation(physicsClientId=eng.cid)

    return _best(loop)


def raw_pinocchio(eng, n_eval: int) -> tuple[float, float, float]:
    """(crba + nonLinearEffects, aba, all C++ calls of one evaluation) cost of n_eval
    evaluations on the rolling model; the last is forwardDynamics with three constraint rows,
    integrate and Jexp6, the C++ calls the adapter's right-hand side makes."""
    import pinocchio as pin

    model, data = eng.fmodel, eng.fdata
    rng = np.random.default_rng(0)
    q = pin.randomConfiguration(model)
    v, tau = rng.normal(size=model.nv), rng.normal(size=model.nv)
    J, gamma, u = rng.normal(size=(3, model.nv)), rng.normal(size=3), 1e-3 * rng.normal(size=10)

    def dyn():
        for _ in range(n_eval):
            pin.crba(model, data, q)
            pin.nonLinearEffects(model, data, q, v)

    def aba():
        for _ in range(n_eval):
            pin.aba(model, data, q, v, tau)

    def calls():
        for _ in range(n_eval):
            pin.integrate(model, q, u)
            pin.Jexp6(u[:6])
            pin.forwardDynamics(model, data, q, v, tau, J, gamma, 0.0)

    return _best(dyn), _best(aba), _best(calls)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="double_half")
    ap.add_argument("--t-end", type=float, default=2.0)
    ap.add_argument("--results", help="a crossval run's results.json: print its phases")
    args = ap.parse_args(argv)
    sc = get_scenario(args.scenario)
    T = args.t_end
    n_samples = int(round(T / 0.01)) + 1
    print(describe())
    print(f"scenario {sc.name}, {T:g} s simulated, {n_samples} samples; "
          "s = wall seconds per simulated second")
    rows = []
    tr = lagrangian.simulate(sc, t_end=T, n_samples=n_samples)  # warm (imports, generated code)
    lag = _best(lambda: lagrangian.simulate(sc, t_end=T, n_samples=n_samples), 2) / T
    nfev = int(tr.meta["nfev"])
    q, qd = sc.q0, sc.qd0
    one = _best(lambda: [lagrangian.accelerations(q, qd, sc.tau) for _ in range(200)]) / 200
    rows.append(("lagrangian (DOP853)", lag, nfev * one / T,
                 f"{nfev} right-hand sides x {one * 1e6:.0f} us"))
    yardstick = None
    for name, why in available_engines().items():
        if why is not None:
            rows.append((name, None, None, f"not run: {why}"))
            continue
        eng = get_engine(name)
        eng.simulate(sc, t_end=min(T, 0.05), n_samples=3)  # warm: lazy set-up outside the timing
        runs = []
        for _ in range(3):  # best of 3, as the raw loops
            t0 = time.perf_counter()
            out = eng.simulate(sc, t_end=T, n_samples=n_samples)
            runs.append(time.perf_counter() - t0)
        cost = min(runs) / T
        dt = float(out.settings.get("dt") or 0.0) or None
        caps = getattr(eng, "name", name)
        if caps == "mujoco" and dt:
            n = int(round(T / dt))
            step, roll, note = raw_mujoco(eng, n)
            yardstick = n / step
            extra = f"raw mj_step {n / step:,.0f} steps/s; {note}" + (
                f"rollout {roll / T:.3f} s/s" if roll is not None else "")
            rows.append((name, cost, step / T, extra))
        elif caps == "pybullet" and dt:
            n = int(round(T / dt))
            raw = raw_pybullet(eng, n)
            rows.append((name, cost, raw / T, f"raw stepSimulation {n / raw:,.0f} steps/s"))
        elif caps == "pinocchio":
            for label, o, c in ((name, out, cost), (f"{name} (RKMK4)", None, None)):
                if o is None:
                    t0 = time.perf_counter()
                    o = eng.simulate(sc, t_end=T, n_samples=n_samples, integrator="rkmk4")
                    c = (time.perf_counter() - t0) / T
                n_eval = int(o.meta["nfev"])
                dyn, aba, calls = raw_pinocchio(eng, n_eval)
                rows.append((label, c, dyn / T,
                             f"{n_eval} evaluations: crba + nonLinearEffects "
                             f"{dyn / n_eval * 1e6:.1f} us, aba {aba / n_eval * 1e6:.1f} us, "
                             f"all C++ calls {calls / n_eval * 1e6:.1f} us each "
                             f"(adapter {c / (calls / T):.1f}x them)"))
        else:
            rows.append((name, cost, None, "adapter only"))
        eng.close()
    print(f"\n{'model':<22}{'adapter s':>11}{'raw s':>9}{'ratio':>8}  raw cost")
    for name, cost, raw, note in rows:
        c = "-" if cost is None else f"{cost:.3f}"
        r = "-" if raw is None else f"{raw:.3f}"
        ratio = "-" if cost is None or not raw else f"{cost / raw:.1f}x"
        print(f"{name:<22}{c:>11}{r:>9}{ratio:>8}  {note}")
    if yardstick:
        print(f"\nyardstick: MuJoCo raw mj_step {yardstick:,.0f} steps/s on this machine, this run")
    if args.results:
        res = json.loads(Path(args.results).read_text())
        print("\nmain job phases (" + args.results + "): " + ", ".join(
            f"{k} {v:.1f} s" for k, v in res["timings_s"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
