"""Validation at scale: seeded randomized sweeps on Dask, with shrinking of the failures found.

A sweep draws N random cases from one seed. Case k's own seed comes from
``numpy.random.SeedSequence(seed).spawn(N)[k]``, and :func:`make_case` rebuilds the case from that
seed alone, so any case can be reproduced without the sweep it came from. A case is a pure,
picklable :class:`Case`. It holds:

* pose: a uniformly random rotation (rejected while |sin theta| < ``MIN_SIN_THETA`` = 0.3, away
  from gimbal lock of the paper's z-x-z angles), x, y in [-2, 2] R, pendulum angles in [-pi, pi];
* rates: the world angular velocity of the shell, a rolling part of speed up to pi/2 R/s in a
  random horizontal direction plus a spin of up to 1 rad/s about the vertical, and pendulum rates
  up to 0.5 rad/s. The centre's velocity comes from the no-slip constraint
  (xd = R w_y, yd = -R w_x), so qd0 is on the rolling constraint by construction;
* constant motor torques |tau_i| <= 0.3 (all zero in 20 % of the cases, each zero w.p. 0.3);
* damping b_motor, b_roll in [0, 0.05], each zero in half of the cases;
* parameter variations in half of the cases, on levels so that a worker's engine cache is
  reused: bob mass m in {0.125, 0.25, 0.5} (M = 1), rod r_p in {0.5, 0.65, sqrt(2/3)}
  (r_m^2 + r_p^2 <= R^2 holds), bob inertia in {1e-12, 1e-4}.

Every case runs on the reference (:func:`crossval.lagrangian.simulate`) and on the chosen engines
at their default settings. It is then compared with :func:`crossval.checks.compare.check_trajectory`
against the bounds of :mod:`crossval.checks.tolerances`. Pinocchio (exact rolling) is compared up to the
reference's lift-off. The contact engines are compared up to
:func:`crossval.checks.compare.comparison_horizon`, and cases cut short there are flagged
``contact_unsafe``.

Damping. Every adapter applies ``params.b_motor`` and ``params.b_roll`` itself (MuJoCo as its own
dof damping, evaluated at every RK4 stage; PyBullet from the state at the start of each step;
Pinocchio and the Lagrangian in their generalized forces). Trajectory.work counts the motors'
work only, so the energy balance is not checked in damped cases: ``energy_drift`` is recorded as
NaN there.

Execution. Each case is one task, :func:`run_case_task`: a module-level function that takes the
case and returns a plain dict. It catches every exception, and a per-case wall-clock limit (a
watchdog thread raising :class:`CaseTimeout` in the task's thread) turns a stuck case into a
``timeout`` row. A worker process loads each engine once, caching it by parameters in
``_ENGINE_CACHE``. ``scheduler=None`` starts a ``dask.distributed.LocalCluster`` (processes,
one thread per worker). An address uses an existing scheduler unchanged, and ``"serial"`` runs
the same task function in this process.

Results: one row per case x model, the ``lagrangian`` reference's own energy and constraint rows
included. Worst cases come first. They are written as ``sweep_results.csv`` and
``sweep_summary.json`` (:func:`sweep_summary`: per engine, quantity and case kind the min, median,
p90 and max of each error against its bound, plus the worst cases with the command that
reproduces them). Failures are shrunk by :func:`shrink` and printed as ready-to-paste pytest tests
(:func:`pytest_case`).

Planted bugs (``mutation=``), so that tests can check the sweep finds them: see :data:`MUTATIONS`.
"""

from __future__ import annotations

import argparse
import atexit
import csv
import ctypes
import dataclasses
import hashlib
import json
import math
import os
import shutil
import sys
import tempfile
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crossval.foundations.params import PAPER, RobotParams

#: Default sweep seed, horizon and per-case wall-clock limit.
DEFAULT_SEED = 20161
DEFAULT_T_END = 1.0
DEFAULT_TIMEOUT = 300.0
#: Sample spacing of every trajectory (s); n_samples = t_end / spacing + 1.
SAMPLE_SPACING = 0.01
#: Rejection bound on |sin theta| of the random initial orientation.
MIN_SIN_THETA = 0.3
MAX_ROLL_SPEED = math.pi / 2  #: R/s
MAX_SPIN = 1.0  #: rad/s about the vertical
MAX_PENDULUM_RATE = 0.5  #: rad/s
MAX_TORQUE = 0.3
MAX_DAMPING = 0.05
MASS_LEVELS = (0.125, 0.25, 0.5)
ROD_LEVELS = (0.5, 0.65, math.sqrt(2.0 / 3.0))
BOB_INERTIA_LEVELS = (PAPER.bob_inertia, 1e-4)
#: Shortest horizon :func:`shrink` tries (s).
SHRINK_MIN_T_END = 1.0 / 64.0

ENGINES = ("pinocchio", "mujoco", "pybullet")
CONTACT_ENGINES = ("mujoco", "pybullet")
#: Every quantity a row can carry, in column order.
QUANTITIES = ("trajectory_state", "contact_path", "orientation", "slip", "penetration",
              "energy_drift", "constraint_residual")
DISTANCES = ("path", "orientation", "pendulum", "state", "velocity")
STATUSES = ("error", "timeout", "fail", "pass", "skipped")  #: worst first

#: Planted bugs: name -> (engine, description).
MUTATIONS = {
    "flipped_rolling_sign": ("pinocchio", "no-slip constraint at +R e_z instead of -R e_z "
                                          "(crossval.checks.mutations._FlippedRolling)"),
    "bob_mass_pinocchio": ("pinocchio", "Pinocchio's URDFs written with bob mass 1.05 m"),
    "bob_mass_mujoco": ("mujoco", "MuJoCo's MJCF written with bob mass 1.05 m"),
}
MUTATION_MASS_FACTOR = 1.05

#: Tolerance entries for the sweep (merged into crossval.checks.tolerances by the maintainer).
SWEEP_TOLERANCES: list = []


class CaseTimeout(BaseException):
    """Raised inside a task whose wall-clock limit has passed (a BaseException, so that an
    engine's own ``except Exception`` cannot swallow it)."""


# -- cases -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    """One random case: a pure, picklable description (tuples and floats only).

    Attributes:
        seed: the case's own seed (:func:`make_case` rebuilds the case from it).
        q0: (9,) initial paper coordinates [phi, theta, psi, x, y, a1..a4].
        omega: (3,) initial world angular velocity of the shell (rad/s); the centre's velocity
            follows from rolling without slipping.
        alpha_d: (4,) initial pendulum rates (rad/s).
        tau: (4,) constant motor torques.
        t_end: horizon (s).
        m, r_p, bob_inertia: robot parameters (the paper preset's unless varied).
        b_motor, b_roll: damping (paper Eq. 30).
        index: position in its sweep (-1 when built by hand).
    """

    seed: int
    q0: tuple
    omega: tuple
    alpha_d: tuple
    tau: tuple
    t_end: float = DEFAULT_T_END
    m: float = PAPER.m
    r_p: float = PAPER.r_p
    bob_inertia: float = PAPER.bob_inertia
    b_motor: float = 0.0
    b_roll: float = 0.0
    index: int = -1

    @property
    def params(self) -> RobotParams:
        """The robot: the paper preset with this case's variations and damping."""
        if (self.m, self.r_p, self.bob_inertia) == (PAPER.m, PAPER.r_p, PAPER.bob_inertia):
            base = PAPER
        else:
            base = PAPER.replace(name="sweep", m=self.m, r_p=self.r_p, bob_inertia=self.bob_inertia)
        if self.b_motor or self.b_roll:
            return base.replace(b_motor=self.b_motor, b_roll=self.b_roll)
        return base

    @property
    def qd0(self) -> np.ndarray:
        """(9,) initial paper rates: Euler rates from E_W^-1 omega, (xd, yd) = R (w_y, -w_x)."""
        from crossval.foundations.conventions import euler_rates_to_world_omega_matrix

        q0 = np.asarray(self.q0, dtype=float)
        w = np.asarray(self.omega, dtype=float)
        e_d = np.linalg.solve(euler_rates_to_world_omega_matrix(q0[0], q0[1]), w)
        R = PAPER.R
        return np.concatenate([e_d, [R * w[1], -R * w[0]], np.asarray(self.alpha_d, dtype=float)])

    @property
    def varied(self) -> bool:
        return self.params.name != "paper"

    @property
    def damped(self) -> bool:
        return bool(self.b_motor or self.b_roll)

    @property
    def kind(self) -> str:
        """"free" (no torque) or "torque": the tolerance table's case key."""
        return "torque" if any(self.tau) else "free"

    @property
    def n_samples(self) -> int:
        return max(3, int(round(self.t_end / SAMPLE_SPACING)) + 1)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    def columns(self) -> dict:
        """Flat case columns for the results table."""
        out = {"case": self.index, "seed": self.seed, "t_end": self.t_end, "kind": self.kind}
        names = ("phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4")
        out.update({f"q0_{n}": v for n, v in zip(names, self.q0)})
        out.update({f"omega_{c}": v for c, v in zip("xyz", self.omega)})
        out.update({f"alpha_d{i + 1}": v for i, v in enumerate(self.alpha_d)})
        out.update({f"tau{i + 1}": v for i, v in enumerate(self.tau)})
        out.update(roll_speed=PAPER.R * math.hypot(self.omega[0], self.omega[1]),
                   m=self.m, r_p=self.r_p, bob_inertia=self.bob_inertia,
                   b_motor=self.b_motor, b_roll=self.b_roll, varied=self.varied)
        return out


def case_seeds(n: int, seed: int) -> list[int]:
    """The n case seeds of a sweep: one 63-bit integer per SeedSequence(seed).spawn(n) child
    (63 bits: fits a signed 64-bit column)."""
    return [int(c.generate_state(1, np.uint64)[0]) >> 1
            for c in np.random.SeedSequence(seed).spawn(n)]


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    from crossval.foundations.conventions import quat_wxyz_to_matrix

    q = rng.normal(size=4)
    return quat_wxyz_to_matrix(q / np.linalg.norm(q))  # uniform on SO(3) (Haar)


def make_case(case_seed: int, t_end: float = DEFAULT_T_END, index: int = -1) -> Case:
    """The random case of a seed (module docstring: the distributions)."""
    from crossval.foundations.conventions import matrix_to_euler_zxz

    rng = np.random.default_rng(int(case_seed))
    while True:
        R = _random_rotation(rng)
        eul = matrix_to_euler_zxz(R)
        if abs(math.sin(eul[1])) >= MIN_SIN_THETA:
            break
    q0 = np.concatenate([eul, rng.uniform(-2.0, 2.0, 2), rng.uniform(-math.pi, math.pi, 4)])
    speed = rng.uniform(0.0, MAX_ROLL_SPEED)
    heading = rng.uniform(-math.pi, math.pi)
    # rolling toward (cos h, sin h) at speed v: (xd, yd) = R (w_y, -w_x)
    w_x, w_y = -speed * math.sin(heading) / PAPER.R, speed * math.cos(heading) / PAPER.R
    omega = (w_x, w_y, rng.uniform(-MAX_SPIN, MAX_SPIN))
    alpha_d = tuple(rng.uniform(-MAX_PENDULUM_RATE, MAX_PENDULUM_RATE, 4))
    free = rng.uniform() < 0.2
    tau = rng.uniform(-MAX_TORQUE, MAX_TORQUE, 4) * (rng.uniform(size=4) >= 0.3)
    if free:
        tau = np.zeros(4)
    damp = rng.uniform(0.0, MAX_DAMPING, 2) * (rng.uniform(size=2) < 0.5)
    m, r_p, bob_inertia = PAPER.m, PAPER.r_p, PAPER.bob_inertia
    if rng.uniform() < 0.5:
        m = float(rng.choice(MASS_LEVELS))
        r_p = float(ROD_LEVELS[rng.integers(len(ROD_LEVELS))])
        bob_inertia = float(rng.choice(BOB_INERTIA_LEVELS))
    return Case(seed=int(case_seed), q0=tuple(float(v) for v in q0),
                omega=tuple(float(v) for v in omega), alpha_d=tuple(float(v) for v in alpha_d),
                tau=tuple(float(v) + 0.0 for v in tau), t_end=float(t_end), m=m, r_p=r_p,
                bob_inertia=bob_inertia, b_motor=float(damp[0]), b_roll=float(damp[1]), index=index)


def make_cases(n: int, seed: int = DEFAULT_SEED, t_end: float = DEFAULT_T_END) -> list[Case]:
    return [make_case(s, t_end, k) for k, s in enumerate(case_seeds(n, seed))]


# -- per-process engine cache -------------------------------------------------------------------
_ENGINE_CACHE: "OrderedDict[tuple, object]" = OrderedDict()
_ENGINE_CACHE_SIZE = 24
_MODEL_DIR: list = []  # [Path] once created, per process


def _model_dir() -> Path:
    if not _MODEL_DIR:
        d = Path(tempfile.mkdtemp(prefix="crossval-sweep-"))
        atexit.register(shutil.rmtree, d, True)
        _MODEL_DIR.append(d)
    return _MODEL_DIR[0]


def _model_files(text_params: RobotParams, tag: str = "") -> dict[str, Path]:
    """URDF (both coordinate sets) and MJCF of text_params in this process's temp folder."""
    from crossval import models

    key = hashlib.sha1((repr(text_params) + tag).encode()).hexdigest()[:16]
    d = _model_dir() / key
    paths = {"floating": d / "floating.urdf", "paper_coords": d / "paper_coords.urdf",
             "mjcf": d / "model.xml"}
    if not d.exists():
        tmp = Path(tempfile.mkdtemp(dir=_model_dir()))
        (tmp / "floating.urdf").write_text(models.urdf_text(text_params, "floating"))
        (tmp / "paper_coords.urdf").write_text(models.urdf_text(text_params, "paper_coords"))
        (tmp / "model.xml").write_text(models.mjcf_text(text_params))
        os.replace(tmp, d)
    return paths


def _build_engine(name: str, model_params: RobotParams, mutation: str | None):
    from crossval.engines import engine_class

    target = MUTATIONS[mutation][0] if mutation else None
    text_params = model_params
    if mutation in ("bob_mass_pinocchio", "bob_mass_mujoco") and name == target:
        text_params = model_params.replace(m=model_params.m * MUTATION_MASS_FACTOR)
    cls = engine_class(name)
    if mutation == "flipped_rolling_sign" and name == target:
        from crossval.checks.mutations import _FlippedRolling

        cls = _FlippedRolling
    if text_params is PAPER:
        return cls(PAPER)
    files = _model_files(text_params)
    if name == "mujoco":
        return cls(model_params, mjcf=files["mjcf"])
    return cls(model_params, paper_urdf=files["paper_coords"], floating_urdf=files["floating"])


def get_cached_engine(name: str, params: RobotParams, mutation: str | None = None):
    """This process's adapter for (engine, model parameters, mutation), loaded once.

    Model files do not depend on damping, so the cache key drops it. Pinocchio reads
    ``params.b_motor``/``b_roll``, so it gets a shallow copy that carries the case's own params.
    The cached object itself is never changed.
    """
    model_params = params.replace(b_motor=0.0, b_roll=0.0) if (params.b_motor or params.b_roll) \
        else params
    key = (name, model_params, mutation)
    eng = _ENGINE_CACHE.get(key)
    if eng is None:
        eng = _build_engine(name, model_params, mutation)
        _ENGINE_CACHE[key] = eng
        while len(_ENGINE_CACHE) > _ENGINE_CACHE_SIZE:
            _, old = _ENGINE_CACHE.popitem(last=False)
            _close(old)
    else:
        _ENGINE_CACHE.move_to_end(key)
    if params is not model_params and name == "pinocchio":
        import copy

        eng = copy.copy(eng)
        eng.params = params
    return eng


def _close(engine) -> None:
    close = getattr(engine, "close", None)
    if close is not None:
        try:
            close()
        except Exception:  # pragma: no cover
            pass


def _drop_cached(params: RobotParams) -> None:
    """Forget the engines of params (after a timeout interrupted one of them mid-run)."""
    model_params = params.replace(b_motor=0.0, b_roll=0.0)
    for key in [k for k in _ENGINE_CACHE if k[1] == model_params]:
        _close(_ENGINE_CACHE.pop(key))


# -- wall-clock limit -------------------------------------------------------------------------
class _Deadline:
    """Raise CaseTimeout in the calling thread once ``seconds`` have passed (context manager).

    A watchdog thread calls PyThreadState_SetAsyncExc on the task's thread. The exception arrives
    at the next Python bytecode, and every engine loop returns to Python at least once per step,
    so this works in a Dask worker's executor thread, where signal.alarm cannot be used. An
    exception delivered inside a callback that swallows it (a gc callback, a __del__) is lost,
    so the watchdog raises it again every ``REARM_S`` until the block exits. The exit clears any
    exception still pending, under the same lock, so nothing fires after the block.
    """

    REARM_S = 0.05

    def __init__(self, seconds: float | None):
        self.seconds = seconds
        self._lock = threading.Lock()
        self._done = threading.Event()
        self.fired = False

    def _watch(self) -> None:
        if self._done.wait(self.seconds):
            return
        while True:
            with self._lock:
                if self._done.is_set():
                    return
                self.fired = True
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._tid),
                                                           ctypes.py_object(CaseTimeout))
            if self._done.wait(self.REARM_S):
                return

    def __enter__(self):
        self._tid = threading.get_ident()
        self._thread = None
        if self.seconds is not None and self.seconds > 0:
            self._thread = threading.Thread(target=self._watch, daemon=True,
                                            name="crossval-sweep-deadline")
            self._thread.start()
        return self

    def __exit__(self, *exc):
        with self._lock:
            self._done.set()
            if self.fired:  # clear an exception not delivered yet
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._tid), None)
        return False


# -- one case ---------------------------------------------------------------------------------
def _one_line(exc: BaseException) -> str:
    text = (str(exc).strip().splitlines() or [""])[0]
    return f"{type(exc).__name__}: {text}"[:300]


def _row(case: Case, engine: str, status: str, **extra) -> dict:
    row = {**case.columns(), "engine": engine, "status": status, "flag": "", "horizon": math.nan,
           "failing": "", "message": "", "worst_ratio": math.nan, "wall_s": math.nan}
    for q in QUANTITIES:
        row[q] = math.nan
        row[f"bound_{q}"] = math.nan
    for d in DISTANCES:
        row[f"d_{d}"] = math.nan
    row.update(extra)
    return row


def _fill(row: dict, results, *, drop_energy: bool) -> dict:
    """Put check results into a row: values, bounds, pass/fail, worst value/bound."""
    ratios, failing = [], []
    for r in results:
        if drop_energy and r.quantity == "energy_drift":
            continue
        row[r.quantity] = r.value
        row[f"bound_{r.quantity}"] = r.bound
        ratios.append(r.value / r.bound if r.bound > 0 else (0.0 if r.value == 0 else math.inf))
        if not r.passed:
            failing.append(r.quantity)
        dist = r.details.get("distances")
        if dist:
            for d in DISTANCES:
                row[f"d_{d}"] = dist[d]
        if "horizon" in r.details:
            row["horizon"] = r.details["horizon"]
    row["worst_ratio"] = max(ratios) if ratios else math.nan
    row["failing"] = " ".join(failing)
    row["status"] = "fail" if failing else "pass"
    return row


def run_case(case: Case, engines=ENGINES, *, mutation: str | None = None,
             timeout: float | None = DEFAULT_TIMEOUT) -> list[dict]:
    """Run one case on the reference and the engines; one row per model (reference first).

    Never raises for a failing case: exceptions become ``error`` rows with the one-line message,
    the wall-clock limit a ``timeout`` row.
    """
    from crossval.checks import compare, metrics
    from crossval import lagrangian, models

    if mutation is not None and mutation not in MUTATIONS:
        from crossval.errors import ParameterError

        raise ParameterError(f"mutation: unknown mutation {mutation!r}; known: {', '.join(MUTATIONS)}")
    rows: list[dict] = []
    params = case.params
    # Engines are imported and loaded before the clock starts: an asynchronous CaseTimeout in
    # the middle of an import would leave a half-initialized module behind for later cases.
    loaded: dict = {}
    for name in engines:
        try:
            loaded[name] = get_cached_engine(name, params, mutation)
        except Exception as exc:
            loaded[name] = exc
    t0 = time.perf_counter()
    current = "lagrangian"
    try:
        with _Deadline(timeout):
            ref = lagrangian.simulate((np.asarray(case.q0), case.qd0), case.t_end,
                                      tau=np.asarray(case.tau), params=params,
                                      n_samples=case.n_samples)
            ref.scenario = f"sweep_{case.seed}"
            ref_wall = time.perf_counter() - t0
            row = _row(case, "lagrangian", "pass", wall_s=ref_wall, horizon=case.t_end)
            rows.append(_fill(row, compare.check_reference_energy(ref, params),
                              drop_energy=case.damped))
            lift = ref.lift_off_time
            t_contact, why = compare.comparison_horizon(ref, params, models.CONTACT_FRICTION)
            for name in engines:
                current = name
                t1 = time.perf_counter()
                try:
                    eng = loaded[name]
                    if isinstance(eng, Exception):
                        raise eng
                    contact = name in CONTACT_ENGINES
                    t_stop, why_stop = (t_contact, why) if contact else (lift, "lift-off")
                    flag = "" if t_stop is None else (
                        f"contact_unsafe: {why_stop} at t = {t_stop:.3g} s" if contact
                        else f"lift_off at t = {t_stop:.3g} s")
                    until = metrics.samples_before(ref, t_stop)
                    if until is not None and until < 2:
                        rows.append(_row(case, name, "skipped", flag=flag, horizon=0.0,
                                         message="nothing to compare before " + why_stop))
                        continue
                    eng.params = params  # same model files; the run's damping comes from params
                    tr = eng.simulate((np.asarray(case.q0), case.qd0), case.t_end,
                                      tau=np.asarray(case.tau, dtype=float), n_samples=case.n_samples)
                    results = compare.check_trajectory(
                        tr, ref, params, until_time=t_stop if contact else None, why=why_stop,
                        case=case.kind)
                    row = _row(case, name, "pass", flag=flag,
                               wall_s=float(tr.meta.get("wall_time_s", math.nan)))
                    rows.append(_fill(row, results, drop_energy=case.damped))
                except CaseTimeout:
                    raise
                except Exception as exc:
                    rows.append(_row(case, name, "error", message=_one_line(exc),
                                     wall_s=time.perf_counter() - t1))
    except CaseTimeout:
        _drop_cached(params)
        done = {r["engine"] for r in rows}
        for name in ("lagrangian",) + tuple(engines):
            if name not in done:
                rows.append(_row(case, name, "timeout",
                                 message=f"CaseTimeout: case over {timeout:g} s (in {current})",
                                 wall_s=time.perf_counter() - t0))
    except Exception as exc:  # the reference failed: nothing to compare with
        msg = _one_line(exc)
        rows.append(_row(case, "lagrangian", "error", message=msg, wall_s=time.perf_counter() - t0))
        for name in engines:
            rows.append(_row(case, name, "skipped", message="reference failed: " + msg))
    return rows


def run_case_task(case: Case, engines=ENGINES, mutation: str | None = None,
                  timeout: float | None = DEFAULT_TIMEOUT) -> dict:
    """The Dask task: a case in, a plain dict out (picklable; never raises)."""
    t0 = time.perf_counter()
    try:
        rows = run_case(case, engines, mutation=mutation, timeout=timeout)
    except BaseException as exc:  # noqa: BLE001 - a task must never take the sweep down
        rows = [_row(case, name, "error", message=_one_line(exc))
                for name in ("lagrangian",) + tuple(engines)]
    return {"case": case.index, "seed": case.seed, "rows": rows,
            "case_wall_s": time.perf_counter() - t0, "pid": os.getpid()}


# -- the sweep ----------------------------------------------------------------------------------
def _status_rank(status: str) -> int:
    return STATUSES.index(status) if status in STATUSES else 0


def sort_rows(rows: list[dict]) -> list[dict]:
    """Worst first: errors, timeouts, failures, then by the largest value/bound ratio."""
    def key(r):
        ratio = r.get("worst_ratio", math.nan)
        ratio = -1.0 if ratio is None or not math.isfinite(ratio) else ratio
        return (_status_rank(r["status"]), -ratio, r["case"], r["engine"])
    return sorted(rows, key=key)


class _Progress:
    def __init__(self, total: int, stream=None):
        self.total, self.done, self.stream = total, 0, stream or sys.stderr
        self.t0 = time.perf_counter()

    def __call__(self, out: dict) -> None:
        self.done += 1
        parts = [f"{r['engine']} {r['status']}" for r in out["rows"] if r["engine"] != "lagrangian"]
        ref = next((r for r in out["rows"] if r["engine"] == "lagrangian"), None)
        if ref is not None and ref["status"] != "pass":
            parts.insert(0, f"reference {ref['status']}")
        self.stream.write(f"[{self.done}/{self.total}] case {out['case']} (seed {out['seed']}): "
                          f"{', '.join(parts)} ({out['case_wall_s']:.1f} s; "
                          f"{time.perf_counter() - self.t0:.0f} s elapsed)\n")
        self.stream.flush()


def _validate_engines(engines) -> tuple:
    from crossval.errors import ParameterError

    engines = tuple(engines)
    bad = [e for e in engines if e not in ENGINES]
    if bad or not engines:
        raise ParameterError(f"engines: unknown engine(s) {bad}; known: {', '.join(ENGINES)}")
    return engines


def run_cases(cases: list[Case], *, engines=ENGINES, scheduler: str | None = None,
              n_workers: int = 2, mutation: str | None = None,
              timeout: float | None = DEFAULT_TIMEOUT, progress: bool = True) -> tuple[list[dict], dict]:
    """Run cases as tasks: (outputs in case order, execution info)."""
    engines = _validate_engines(engines)
    report = _Progress(len(cases)) if progress else (lambda out: None)
    info = {"scheduler": "serial" if scheduler == "serial" else (scheduler or "LocalCluster"),
            "n_workers": 1 if scheduler == "serial" else n_workers}
    outs: dict[int, dict] = {}
    t0 = time.perf_counter()
    if scheduler == "serial":
        for k, case in enumerate(cases):
            outs[k] = run_case_task(case, engines, mutation, timeout)
            report(outs[k])
    else:
        from dask.distributed import Client, LocalCluster, as_completed

        cluster = None
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")  # inherited by the worker processes
        if scheduler is None:
            import logging

            cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR,
                                   # no dashboard; its HTTP server on a free port, not 8787
                                   scheduler_kwargs={"dashboard_address": ":0"})
            client = Client(cluster)
        else:
            client = Client(scheduler)
        try:
            info["n_workers"] = len(client.scheduler_info().get("workers", {})) or n_workers
            info["startup_s"] = time.perf_counter() - t0
            futures = {}
            for k, case in enumerate(cases):
                f = client.submit(run_case_task, case, engines, mutation, timeout,
                                  key=f"crossval-sweep-{case.seed}-{k}-{mutation}", pure=False)
                futures[f] = k
            for fut in as_completed(futures):
                k = futures[fut]
                try:
                    outs[k] = fut.result()
                except Exception as exc:  # the worker died (e.g. KilledWorker)
                    case = cases[k]
                    outs[k] = {"case": case.index, "seed": case.seed, "case_wall_s": math.nan,
                               "pid": None, "rows": [_row(case, n, "error", message=_one_line(exc))
                                                     for n in ("lagrangian",) + engines]}
                report(outs[k])
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    info["wall_s"] = time.perf_counter() - t0
    return [outs[k] for k in range(len(cases))], info


def run_sweep(n: int, *, seed: int = DEFAULT_SEED, engines=ENGINES, scheduler: str | None = None,
              n_workers: int = 2, out_dir=None, t_end: float = DEFAULT_T_END,
              timeout: float | None = DEFAULT_TIMEOUT, mutation: str | None = None,
              progress: bool = True, shrink_failures: int = 0) -> dict:
    """A seeded random sweep of n cases; returns {"settings", "rows", "execution", "summary"}.

    Args:
        scheduler: None for a LocalCluster of ``n_workers`` processes (1 thread each), a
            scheduler address ("tcp://host:8786") to use an existing cluster unchanged, or
            "serial" to run the same task function in this process.
        out_dir: when given, writes sweep_results.csv and sweep_summary.json there.
        t_end: horizon of every case (s). timeout: wall-clock limit per case (s, None = none).
        mutation: plant one bug of :data:`MUTATIONS` in the engines.
        shrink_failures: shrink up to this many failing cases per engine (serially, in this
            process) and attach the pytest test of each to the summary.
    """
    from crossval.errors import ParameterError

    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError(f"n: {n!r} must be an integer >= 1")
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end: {t_end!r} must be a finite number > 0")
    if mutation is not None and mutation not in MUTATIONS:
        raise ParameterError(f"mutation: unknown mutation {mutation!r}; known: {', '.join(MUTATIONS)}")
    if scheduler is None and (not isinstance(n_workers, int) or n_workers < 1):
        raise ParameterError(f"n_workers: {n_workers!r} must be an integer >= 1")
    engines = _validate_engines(engines)
    cases = make_cases(n, seed, t_end)
    outs, info = run_cases(cases, engines=engines, scheduler=scheduler, n_workers=n_workers,
                           mutation=mutation, timeout=timeout, progress=progress)
    rows = sort_rows([r for o in outs for r in o["rows"]])
    results = {
        "settings": {"n": n, "seed": seed, "engines": list(engines), "t_end": t_end,
                     "timeout_s": timeout, "mutation": mutation,
                     "sample_spacing_s": SAMPLE_SPACING},
        "execution": {**info, "cases_per_s": n / info["wall_s"] if info["wall_s"] > 0 else math.nan,
                      "case_wall_s": [o["case_wall_s"] for o in outs]},
        "rows": rows,
    }
    results["summary"] = sweep_summary(results)
    if shrink_failures:
        shrunk = []
        for engine in engines:
            failing = [r for r in rows if r["engine"] == engine and r["status"] == "fail"]
            for r in failing[:shrink_failures]:
                case = next(c for c in cases if c.index == r["case"])
                s = shrink(case, engine, mutation=mutation, timeout=timeout)
                shrunk.append(s)
        results["summary"]["shrunk"] = shrunk
    if out_dir is not None:
        write_outputs(results, out_dir)
    return results


# -- summary ----------------------------------------------------------------------------------
def _stats(values: list[float]) -> dict:
    a = np.asarray(values, dtype=float)
    return {"n": int(a.size), "min": float(a.min()), "median": float(np.median(a)),
            "p90": float(np.quantile(a, 0.9)), "max": float(a.max())}


def reproduce_command(row_or_case, settings: dict, engine: str | None = None) -> str:
    seed = row_or_case["seed"] if isinstance(row_or_case, dict) else row_or_case.seed
    t_end = settings.get("t_end", DEFAULT_T_END)
    cmd = f"crossval sweep --case {seed} --t-end {t_end:g}"
    if engine:
        cmd += f" --engines {engine}"
    if settings.get("mutation"):
        cmd += f" --mutation {settings['mutation']}"
    return cmd


def sweep_summary(results: dict, n_worst: int = 10) -> dict:
    """Distributions and worst cases of a sweep's rows.

    ``distributions[engine][quantity][kind]``: n, min, median, p90, max over the compared rows
    (pass or fail), the bound, how many exceed it and whether the bound holds over the sweep.
    ``counts[engine]``: rows per status and flagged (horizon-limited) rows.
    ``worst``: the n_worst worst rows with the command reproducing each from its seed.
    """
    rows, settings = results["rows"], results.get("settings", {})
    engines = sorted({r["engine"] for r in rows}, key=lambda e: (e != "lagrangian", e))
    counts, dist = {}, {}
    for e in engines:
        er = [r for r in rows if r["engine"] == e]
        counts[e] = {s: sum(r["status"] == s for r in er) for s in STATUSES}
        counts[e]["flagged"] = sum(bool(r["flag"]) for r in er)
        counts[e]["total"] = len(er)
        dist[e] = {}
        extra = [k[len("bound_"):] for r in er for k in r
                 if k.startswith("bound_") and k[len("bound_"):] not in QUANTITIES]
        for q in list(QUANTITIES) + list(dict.fromkeys(extra)):
            for kind in ("free", "torque"):
                vals = [(r[q], r[f"bound_{q}"]) for r in er if r["kind"] == kind
                        and r["status"] in ("pass", "fail") and _finite(r.get(q))]
                if not vals:
                    continue
                st = _stats([v for v, _ in vals])
                bounds = sorted({b for _, b in vals})
                bound = bounds[0] if len(bounds) == 1 else bounds
                st.update(bound=bound, exceed=sum(v > b for v, b in vals),
                          holds=all(v <= b for v, b in vals),
                          max_over_bound=max(v / b if b > 0 else math.inf for v, b in vals))
                dist[e].setdefault(q, {})[kind] = st
    worst = []
    for r in rows[:n_worst]:  # the reference's own checks (energy, constraint) included
        worst.append({"case": r["case"], "seed": r["seed"], "engine": r["engine"],
                      "status": r["status"], "failing": r["failing"], "flag": r["flag"],
                      "worst_ratio": r["worst_ratio"], "message": r["message"],
                      "command": reproduce_command(
                          r, settings, None if r["engine"] == "lagrangian" else r["engine"])})
    ex = results.get("execution", {})
    return {"settings": settings,
            "execution": {k: v for k, v in ex.items() if k != "case_wall_s"},
            "counts": counts, "distributions": dist, "worst": worst,
            "ok": all(c["fail"] + c["error"] + c["timeout"] == 0 for c in counts.values())}


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def format_summary(summary: dict) -> str:
    """A plain-text report section of :func:`sweep_summary`'s output."""
    s, ex = summary["settings"], summary.get("execution", {})
    lines = [f"sweep: {s.get('n')} cases, seed {s.get('seed')}, t_end {s.get('t_end')} s, "
             f"engines {' '.join(s.get('engines', []))}"
             + (f", mutation {s['mutation']}" if s.get("mutation") else "")]
    if ex:
        lines.append(f"ran on {ex.get('scheduler')} with {ex.get('n_workers')} worker(s) in "
                     f"{ex.get('wall_s', math.nan):.1f} s ({ex.get('cases_per_s', math.nan):.2f} cases/s)")
    lines.append("")
    lines.append(f"{'model':<11}{'pass':>6}{'fail':>6}{'error':>6}{'timeout':>8}{'skipped':>8}"
                 f"{'flagged':>8}")
    for e, c in summary["counts"].items():
        lines.append(f"{e:<11}{c['pass']:>6}{c['fail']:>6}{c['error']:>6}{c['timeout']:>8}"
                     f"{c['skipped']:>8}{c['flagged']:>8}")
    lines.append("")
    lines.append(f"{'model':<11}{'quantity':<20}{'kind':<7}{'n':>4}{'min':>10}{'median':>10}"
                 f"{'p90':>10}{'max':>10}{'bound':>9}  holds")
    for e, qs in summary["distributions"].items():
        for q, kinds in qs.items():
            for kind, st in kinds.items():
                b = st["bound"]
                bstr = f"{b:.0e}" if not isinstance(b, list) else "/".join(f"{x:.0e}" for x in b)
                holds = "yes" if st["holds"] else f"NO ({st['exceed']} over, max {st['max_over_bound']:.3g}x)"
                lines.append(f"{e:<11}{q:<20}{kind:<7}{st['n']:>4}{st['min']:>10.2e}"
                             f"{st['median']:>10.2e}{st['p90']:>10.2e}{st['max']:>10.2e}"
                             f"{bstr:>9}  {holds}")
    if summary["worst"]:
        lines.append("")
        lines.append("worst cases:")
        for w in summary["worst"]:
            what = w["failing"] or w["message"] or "pass"
            ratio = w["worst_ratio"]
            rstr = f"{ratio:.3g}x bound" if _finite(ratio) else ""
            lines.append(f"  case {w['case']} {w['engine']} {w['status']} {rstr} {what}"
                         + (f" [{w['flag']}]" if w["flag"] else "") + f"\n    {w['command']}")
    for sh in summary.get("shrunk", []):
        lines.append("")
        lines.append(f"shrunk failure ({sh['engine']}, case seed {sh['seed']}, {sh['runs']} runs): "
                     f"{sh['nonzero_before']} -> {sh['nonzero_after']} nonzero inputs, "
                     f"t_end {sh['t_end_before']:g} -> {sh['t_end_after']:g} s; fails {sh['failing']}")
        lines.append(sh["pytest"])
    return "\n".join(lines)


CSV_NAME = "sweep_results.csv"
JSON_NAME = "sweep_summary.json"


def write_outputs(results: dict, out_dir) -> tuple[Path, Path]:
    """sweep_results.csv (one row per case x model, worst first) and sweep_summary.json."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = results["rows"]
    cols: list[str] = []  # union in first-seen order: checks added to compare show up too
    for r in rows:
        cols += [k for k in r if k not in cols]
    csv_path = out / CSV_NAME
    with csv_path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, restval="nan")
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    json_path = out / JSON_NAME
    json_path.write_text(json.dumps(_jsonable(results["summary"]), indent=1, allow_nan=True) + "\n")
    return csv_path, json_path


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


# -- shrinking --------------------------------------------------------------------------------
def _nonzero_inputs(case: Case) -> int:
    n = sum(v != 0 for k, v in enumerate(case.q0) if k != 1)
    n += sum(v != 0 for v in case.omega + case.alpha_d + case.tau)
    n += (case.b_motor != 0) + (case.b_roll != 0)
    n += (case.m != PAPER.m) + (case.r_p != PAPER.r_p) + (case.bob_inertia != PAPER.bob_inertia)
    return int(n)


def _simplifications(case: Case):
    """Candidate cases with one input zeroed (or reset to the preset's value)."""
    def setat(tup, k):
        return tuple(0.0 if j == k else v for j, v in enumerate(tup))

    for k, v in enumerate(case.tau):
        if v != 0:
            yield f"tau{k + 1}", dataclasses.replace(case, tau=setat(case.tau, k))
    for k, v in enumerate(case.omega):
        if v != 0:
            yield f"omega_{'xyz'[k]}", dataclasses.replace(case, omega=setat(case.omega, k))
    for k, v in enumerate(case.alpha_d):
        if v != 0:
            yield f"alpha_d{k + 1}", dataclasses.replace(case, alpha_d=setat(case.alpha_d, k))
    for field in ("b_motor", "b_roll"):
        if getattr(case, field):
            yield field, dataclasses.replace(case, **{field: 0.0})
    for field in ("m", "r_p", "bob_inertia"):
        if getattr(case, field) != getattr(PAPER, field):
            yield field, dataclasses.replace(case, **{field: getattr(PAPER, field)})
    for k, v in enumerate(case.q0):
        if k != 1 and v != 0:  # theta stays: 0 is gimbal lock
            yield f"q0[{k}]", dataclasses.replace(case, q0=setat(case.q0, k))


def shrink(case: Case, engine: str, *, mutation: str | None = None,
           timeout: float | None = DEFAULT_TIMEOUT, max_runs: int = 200) -> dict:
    """The smallest case that still fails like ``case`` on ``engine``.

    "Still fails": the engine's row is a ``fail`` with at least one of the originally failing
    quantities. Zeroes torques, rates, damping, parameter variations and pose entries one at a
    time while it still fails (repeated until nothing more can go), then halves t_end while it
    still fails (down to SHRINK_MIN_T_END). Returns the shrunk case, the failing quantities and
    a ready-to-paste pytest test (:func:`pytest_case`).
    """
    runs = 0

    def failing_of(c: Case) -> set:
        nonlocal runs
        runs += 1
        rows = run_case(c, (engine,), mutation=mutation, timeout=timeout)
        row = next(r for r in rows if r["engine"] == engine)
        return set(row["failing"].split()) if row["status"] == "fail" else set()

    original = failing_of(case)
    if not original:
        raise ValueError(f"shrink: case seed {case.seed} does not fail on {engine}")
    target = original
    cur, removed = case, []
    changed = True
    while changed and runs < max_runs:
        changed = False
        for label, cand in _simplifications(cur):
            if runs >= max_runs:
                break
            f = failing_of(cand)
            if f & target:
                cur, target, changed = cand, f & target, True
                removed.append(label)
                break  # restart from the simpler case
        if not changed:
            while cur.t_end / 2 >= SHRINK_MIN_T_END and runs < max_runs:
                cand = dataclasses.replace(cur, t_end=cur.t_end / 2)
                f = failing_of(cand)
                if not f & target:
                    break
                cur, target, changed = cand, f & target, True
                removed.append("t_end/2")
            if changed:
                continue  # a shorter horizon may let more inputs go
    cur = dataclasses.replace(cur, index=-1)
    return {"engine": engine, "seed": case.seed, "mutation": mutation, "case": cur.as_dict(),
            "failing": sorted(target), "removed": removed, "runs": runs,
            "nonzero_before": _nonzero_inputs(case), "nonzero_after": _nonzero_inputs(cur),
            "t_end_before": case.t_end, "t_end_after": cur.t_end,
            "pytest": pytest_case(cur, engine, mutation=mutation, name=f"sweep_{case.seed}")}


def pytest_case(case: Case, engine: str, *, mutation: str | None = None, name: str = "sweep_case") -> str:
    """A ready-to-paste pytest test that rebuilds the case and asserts the engine's checks."""
    fields = ",\n        ".join(f"{f.name}={getattr(case, f.name)!r}"
                                for f in dataclasses.fields(case) if f.name != "index")
    mut = f", mutation={mutation!r}" if mutation else ""
    return (
        f"def test_{name}_{engine}():\n"
        f"    \"\"\"Shrunk from crossval sweep case seed {case.seed}"
        + (f" (planted bug {mutation})" if mutation else "") + ".\"\"\"\n"
        f"    from crossval.studies.sweep import Case, run_case\n\n"
        f"    case = Case(\n        {fields})\n"
        f"    rows = run_case(case, ({engine!r},){mut})\n"
        f"    row = next(r for r in rows if r['engine'] == {engine!r})\n"
        f"    assert row['status'] == 'pass', (row['failing'], row['message'])\n"
    )


# -- command line -----------------------------------------------------------------------------
def add_cli(subparsers) -> argparse.ArgumentParser:
    """Register ``crossval sweep -n N [--out DIR] [--seed S] [--engines ...] [--scheduler ADDRESS]
    [--workers K] [--t-end T] [--timeout S] [--mutation NAME] [--case SEED ...] [--shrink K]``."""
    p = subparsers.add_parser("sweep", help="seeded random cases on Dask against the Lagrangian")
    p.add_argument("-n", type=int, default=200, help="number of random cases (default 200)")
    p.add_argument("--out", default="reports/sweep", help="output folder (default reports/sweep)")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED)
    p.add_argument("--engines", nargs="+", metavar="NAME", default=list(ENGINES),
                   help="subset of pinocchio mujoco pybullet")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="existing Dask scheduler (default: a LocalCluster); 'serial' = in-process")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default 2)")
    p.add_argument("--t-end", type=float, default=DEFAULT_T_END, dest="t_end",
                   help=f"horizon per case, s (default {DEFAULT_T_END:g})")
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT,
                   help=f"wall-clock limit per case, s (default {DEFAULT_TIMEOUT:g})")
    p.add_argument("--mutation", choices=sorted(MUTATIONS), help="plant a bug (to test the sweep)")
    p.add_argument("--case", type=int, action="append", metavar="SEED", dest="cases",
                   help="run only the case of this case seed (repeatable), serially")
    p.add_argument("--shrink", type=int, default=1, metavar="K",
                   help="shrink up to K failing cases per engine (default 1; 0 = none)")
    p.set_defaults(func=_cli)
    return p


def _cli(args: argparse.Namespace) -> int:
    if args.cases:
        engines = _validate_engines(args.engines)
        rows = []
        for s in args.cases:
            case = make_case(s, args.t_end)
            rows += run_case(case, engines, mutation=args.mutation, timeout=args.timeout)
            print(json.dumps(_jsonable(case.as_dict())))
        results = {"settings": {"n": len(args.cases), "seed": None, "engines": list(engines),
                                "t_end": args.t_end, "mutation": args.mutation}, "rows": sort_rows(rows)}
        summary = sweep_summary(results)
        if args.shrink:
            summary["shrunk"] = [shrink(make_case(r["seed"], args.t_end), r["engine"],
                                        mutation=args.mutation, timeout=args.timeout)
                                 for r in results["rows"] if r["status"] == "fail"][:args.shrink]
        print(format_summary(summary))
        return 0 if summary["ok"] else 1
    results = run_sweep(args.n, seed=args.seed, engines=args.engines, scheduler=args.scheduler,
                        n_workers=args.workers, out_dir=None, t_end=args.t_end,
                        timeout=args.timeout, mutation=args.mutation, shrink_failures=args.shrink)
    csv_path, json_path = write_outputs(results, args.out)
    print(format_summary(results["summary"]))
    print(f"wrote {csv_path} and {json_path}")
    return 0 if results["summary"]["ok"] else 1
