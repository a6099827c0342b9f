"""The scenario trajectories family's sweep part: random initial states, torques, damping and
robots, each run on the reference and every engine through the one check pipeline, and the
shrinking of a failing case to a minimal one, printed as a ready-to-paste pytest test.

``crossval sweep -n N`` draws N cases (the sweep's default family). Case k's own seed is
``case_seeds(N, S)[k]`` (``numpy.random.SeedSequence(S).spawn(N)[k]``, S the sweep seed), and
:func:`make_case` rebuilds the case from that seed alone (``crossval sweep --case SEED``). A
case is a pure, picklable :class:`Case`. The draws, in this order:

* pose: a uniformly random rotation (rejected while |sin theta| < ``MIN_SIN_THETA`` = 0.3, away
  from gimbal lock of the paper's z-x-z angles), x, y in [-2, 2] R, pendulum angles in [-pi, pi];
* rates: the world angular velocity of the shell, a rolling part of speed up to pi/2 R/s in a
  random horizontal direction plus a spin of up to 1 rad/s about the vertical, and pendulum rates
  up to 0.5 rad/s. The centre's velocity comes from the no-slip constraint
  (xd = R w_y, yd = -R w_x), so qd0 is on the rolling constraint by construction;
* constant motor torques |tau_i| <= 0.3 (all zero in 20 % of the cases, each zero w.p. 0.3);
* damping b_motor, b_roll in [0, 0.05], each zero in half of the cases;
* the robot (:func:`crossval.families.common.sweep_cases.draw_robot`): the paper's, or in half
  of the cases bob mass m in {0.125, 0.25, 0.5} (M = 1), rod r_p in {0.5, 0.65, sqrt(2/3)},
  bob inertia in {1e-12, 1e-4}.

Checks (:func:`run_case`): every case runs on the reference (:data:`REFERENCE`,
:func:`crossval.lagrangian.simulate`) and on each engine, and each engine is checked by the one
pipeline, :func:`crossval.checks.pipeline.engine_checks`, with the bounds of
:mod:`crossval.checks.tolerances`: its window and quantities come from its capabilities
(:func:`crossval.checks.trajectories.horizon_for`; exact-rolling models up to the reference's
lift-off, flagged ``lift_off``; contact engines while the contact is safe, flagged
``contact_unsafe``), plus its lift-off time; nothing here looks at an engine's name. The
reference's own energy and constraint rows come first.

Damping. Every adapter applies ``params.b_motor`` and ``params.b_roll`` itself; a cached adapter
gets them through ``with_params``. Trajectory.work counts the motors' work only, so the energy
balance is not checked in damped cases: ``energy_drift`` is NaN there.

Shrinking (:func:`shrink`): zeroes inputs one at a time and halves the horizon while the case
still fails, and prints the result as a pytest test (:func:`pytest_case`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from crossval.checks.trajectories import REFERENCE, check_reference_energy, horizon_for
from crossval.errors import ParameterError
from crossval.families.base import SweepPart
from crossval.families.common.deadline import DEFAULT_TIMEOUT, CaseTimeout, Deadline
from crossval.families.common.rows import fill_row, make_row, one_line
from crossval.families.common.sweep_cases import (
    DEFAULT_SEED,
    DEFAULT_T_END,
    draw_robot,
    robot,
    spawn_seeds,
)
from crossval.families.common.sweep_task import (
    deadline_notice,
    guarded_task,
    start_case,
    timed_out,
)
from crossval.foundations.params import PAPER, RobotParams

#: Random cases of ``crossval sweep`` without -n, --known and --closed-loop.
DEFAULT_N = 200
#: Nominal sample spacing of every trajectory (s): n_samples = round(t_end / spacing) + 1 (at
#: least 3), so the spacing is t_end / (n_samples - 1), this one when t_end is a multiple of it.
SAMPLE_SPACING = 0.01
#: Rejection bound on |sin theta| of the random initial orientation.
MIN_SIN_THETA = 0.3
MAX_ROLL_SPEED = math.pi / 2  #: R/s
MAX_SPIN = 1.0  #: rad/s about the vertical
MAX_PENDULUM_RATE = 0.5  #: rad/s
MAX_TORQUE = 0.3
MAX_DAMPING = 0.05
#: Shortest horizon :func:`shrink` tries (s).
SHRINK_MIN_T_END = 1.0 / 64.0
#: The row kinds: the tolerance table's case keys of a trajectory without and with torques.
KINDS = ("free", "torque")

_Q_NAMES = ("phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4")


def n_samples(t_end: float) -> int:
    """Samples of a trajectory over ``t_end`` s: round(t_end / SAMPLE_SPACING) + 1, at least 3."""
    return max(3, round(t_end / SAMPLE_SPACING) + 1)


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
        base = robot(self.m, self.r_p, self.bob_inertia)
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
    def initial(self) -> tuple[np.ndarray, np.ndarray]:
        """(q0, qd0) as arrays: the initial state every model starts from."""
        return np.asarray(self.q0, dtype=float), self.qd0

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
        return n_samples(self.t_end)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    def columns(self) -> dict:
        """Flat case columns for the results table."""
        out = {"case": self.index, "seed": self.seed, "t_end": self.t_end, "kind": self.kind}
        out.update({f"q0_{n}": v for n, v in zip(_Q_NAMES, self.q0)})
        out.update({f"omega_{c}": v for c, v in zip("xyz", self.omega)})
        out.update({f"alpha_d{i + 1}": v for i, v in enumerate(self.alpha_d)})
        out.update({f"tau{i + 1}": v for i, v in enumerate(self.tau)})
        out.update(roll_speed=PAPER.R * math.hypot(self.omega[0], self.omega[1]),
                   m=self.m, r_p=self.r_p, bob_inertia=self.bob_inertia,
                   b_motor=self.b_motor, b_roll=self.b_roll, varied=self.varied)
        return out


# -- the draw ---------------------------------------------------------------------------------
def case_seeds(n: int, seed: int) -> list[int]:
    """The n case seeds of a sweep: one 63-bit integer per SeedSequence(seed).spawn(n) child
    (63 bits: fits a signed 64-bit column)."""
    return spawn_seeds(n, seed)


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    from crossval.foundations.conventions import quat_wxyz_to_matrix

    q = rng.normal(size=4)
    return quat_wxyz_to_matrix(q / np.linalg.norm(q))  # uniform on SO(3) (Haar)


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    """q0 (9,): a uniform rotation with |sin theta| >= MIN_SIN_THETA, x, y, pendulum angles."""
    from crossval.foundations.conventions import matrix_to_euler_zxz

    while True:
        eul = matrix_to_euler_zxz(_random_rotation(rng))
        if abs(math.sin(eul[1])) >= MIN_SIN_THETA:
            break
    return np.concatenate([eul, rng.uniform(-2.0, 2.0, 2), rng.uniform(-math.pi, math.pi, 4)])


def _random_omega(rng: np.random.Generator) -> tuple[float, float, float]:
    """Rolling toward (cos h, sin h) at speed v, (xd, yd) = R (w_y, -w_x), plus a spin."""
    speed = rng.uniform(0.0, MAX_ROLL_SPEED)
    heading = rng.uniform(-math.pi, math.pi)
    w_x, w_y = -speed * math.sin(heading) / PAPER.R, speed * math.cos(heading) / PAPER.R
    return w_x, w_y, rng.uniform(-MAX_SPIN, MAX_SPIN)


def make_case(case_seed: int, t_end: float = DEFAULT_T_END, index: int = -1) -> Case:
    """The random case of a seed (the module docstring: the distributions). The draws come in a
    fixed order, so a seed always gives the same case."""
    rng = np.random.default_rng(int(case_seed))
    q0 = _random_pose(rng)
    omega = _random_omega(rng)
    alpha_d = tuple(rng.uniform(-MAX_PENDULUM_RATE, MAX_PENDULUM_RATE, 4))
    free = rng.uniform() < 0.2
    tau = rng.uniform(-MAX_TORQUE, MAX_TORQUE, 4) * (rng.uniform(size=4) >= 0.3)
    if free:
        tau = np.zeros(4)
    damp = rng.uniform(0.0, MAX_DAMPING, 2) * (rng.uniform(size=2) < 0.5)
    m, r_p, bob_inertia = draw_robot(rng)
    return Case(seed=int(case_seed), q0=tuple(float(v) for v in q0),
                omega=tuple(float(v) for v in omega), alpha_d=tuple(float(v) for v in alpha_d),
                tau=tuple(float(v) + 0.0 for v in tau), t_end=float(t_end), m=m, r_p=r_p,
                bob_inertia=bob_inertia, b_motor=float(damp[0]), b_roll=float(damp[1]), index=index)


def make_cases(n: int, seed: int = DEFAULT_SEED, t_end: float = DEFAULT_T_END,
               first_index: int = 0) -> list[Case]:
    """The n cases of a sweep, in order (case k has index first_index + k)."""
    return [make_case(s, t_end, first_index + k) for k, s in enumerate(case_seeds(n, seed))]


# -- one case ---------------------------------------------------------------------------------
def _flag(capabilities, t_stop: float | None, why: str) -> str:
    """Why a row was compared over less than the whole horizon ("" if it was not)."""
    if t_stop is None:
        return ""
    if capabilities.contact:
        return f"contact_unsafe: {why} at t = {t_stop:.3g} s"
    return f"lift_off at t = {t_stop:.3g} s"


def _reference(case: Case, params):
    from crossval import lagrangian

    q0, qd0 = case.initial
    ref = lagrangian.simulate((q0, qd0), case.t_end, tau=np.asarray(case.tau, dtype=float),
                              params=params, n_samples=case.n_samples)
    ref.scenario = f"sweep_{case.seed}"
    return ref


def _engine_row(case: Case, name: str, eng, ref, params) -> dict:
    """One engine's row: simulated and checked over its capability-defined window (an
    ``error`` row if anything but the deadline raises)."""
    from crossval.checks import metrics
    from crossval.checks.pipeline import engine_checks

    t1 = time.perf_counter()
    try:
        t_stop, why = horizon_for(eng.capabilities, ref, params)
        flag = _flag(eng.capabilities, t_stop, why)
        until = metrics.samples_before(ref, t_stop)
        if until is not None and until < 2:
            return make_row(case, name, "skipped", flag=flag, horizon=0.0,
                            message="nothing to compare before " + why)
        tr = eng.simulate(case.initial, case.t_end, tau=np.asarray(case.tau, dtype=float),
                          n_samples=case.n_samples)
        results = engine_checks(eng, tr, ref, params, case=case.kind)
        row = make_row(case, name, "pass", flag=flag,
                       wall_s=float(tr.meta.get("wall_time_s", math.nan)))
        return fill_row(row, results)
    except CaseTimeout:
        raise
    except Exception as exc:  # noqa: BLE001 - an engine's failure is its error row
        return make_row(case, name, "error", message=one_line(exc),
                        wall_s=time.perf_counter() - t1)


def run_case(case: Case, engines=None, *, mutation: str | None = None,
             timeout: float | None = DEFAULT_TIMEOUT) -> list[dict]:
    """Run one case on the reference and the engines (None: every engine that loads); one row
    per model, the reference first, then the engines in order.

    Never raises for a failing case: exceptions become ``error`` rows with the one-line message
    (an engine that does not load: its reason), the wall-clock limit ``timeout`` rows, and a
    reference that cannot run an ``error`` row with the engines ``skipped``.
    """
    engines, loaded, rows = start_case(case, engines, mutation)
    params = case.params
    t0 = time.perf_counter()
    current = REFERENCE
    try:
        with Deadline(timeout, on_fire=deadline_notice()):
            ref = _reference(case, params)
            row = make_row(case, REFERENCE, "pass", wall_s=time.perf_counter() - t0,
                           horizon=case.t_end)
            rows[REFERENCE] = fill_row(row, check_reference_energy(ref, params))
            for name, eng in loaded.items():
                current = name
                rows[name] = _engine_row(case, name, eng, ref, params)
    except CaseTimeout:
        rows.update(timed_out(case, (REFERENCE, *engines), rows, timeout, current, t0))
    except Exception as exc:  # noqa: BLE001 - the reference failed: nothing to compare with
        msg = one_line(exc)
        rows[REFERENCE] = make_row(case, REFERENCE, "error", message=msg,
                                   wall_s=time.perf_counter() - t0)
        for name in engines:
            rows.setdefault(name, make_row(case, name, "skipped",
                                           message="reference failed: " + msg))
    return [rows[name] for name in (REFERENCE, *engines)]


def run_case_task(case: Case, engines=None, mutation: str | None = None,
                  timeout: float | None = DEFAULT_TIMEOUT) -> dict:
    """The Dask task: a case in, a plain dict out (picklable; never raises)."""
    return guarded_task(run_case, case, engines, mutation, timeout)


# -- shrinking --------------------------------------------------------------------------------
def nonzero_inputs(case: Case) -> int:
    """How many inputs of a case are not zero (or not the preset's value); theta not counted."""
    n = sum(v != 0 for k, v in enumerate(case.q0) if k != 1)
    n += sum(v != 0 for v in case.omega + case.alpha_d + case.tau)
    n += (case.b_motor != 0) + (case.b_roll != 0)
    n += (case.m != PAPER.m) + (case.r_p != PAPER.r_p) + (case.bob_inertia != PAPER.bob_inertia)
    return int(n)


def _zeroed(values: tuple, k: int) -> tuple:
    return tuple(0.0 if j == k else v for j, v in enumerate(values))


def simplifications(case: Case):
    """(label, candidate) pairs: the case with one input zeroed (or reset to the preset's)."""
    for field, label in (("tau", "tau{}"), ("omega", "omega_{}"), ("alpha_d", "alpha_d{}")):
        for k, v in enumerate(getattr(case, field)):
            if v != 0:
                name = label.format("xyz"[k] if field == "omega" else k + 1)
                yield name, dataclasses.replace(case, **{field: _zeroed(getattr(case, field), k)})
    for field in ("b_motor", "b_roll"):
        if getattr(case, field):
            yield field, dataclasses.replace(case, **{field: 0.0})
    for field in ("m", "r_p", "bob_inertia"):
        if getattr(case, field) != getattr(PAPER, field):
            yield field, dataclasses.replace(case, **{field: getattr(PAPER, field)})
    for k, v in enumerate(case.q0):
        if k != 1 and v != 0:  # theta stays: 0 is gimbal lock
            yield f"q0[{k}]", dataclasses.replace(case, q0=_zeroed(case.q0, k))


class _Shrinker:
    """The search state: the current case, the quantities it must keep failing, the runs."""

    def __init__(self, engine: str, mutation: str | None, timeout, max_runs: int):
        self.engine, self.mutation, self.timeout, self.max_runs = engine, mutation, timeout, max_runs
        self.runs = 0
        self.removed: list[str] = []

    @property
    def exhausted(self) -> bool:
        return self.runs >= self.max_runs

    def failing(self, case: Case) -> set:
        """The quantities the engine's row fails on (empty unless its status is ``fail``)."""
        self.runs += 1
        rows = run_case(case, (self.engine,), mutation=self.mutation, timeout=self.timeout)
        row = next(r for r in rows if r["engine"] == self.engine)
        return set(row["failing"].split()) if row["status"] == "fail" else set()

    def drop_one_input(self, cur: Case, target: set):
        """(simpler case, target) after the first simplification that still fails, or None."""
        for label, cand in simplifications(cur):
            if self.exhausted:
                return None
            f = self.failing(cand) & target
            if f:
                self.removed.append(label)
                return cand, f
        return None

    def halve_horizon(self, cur: Case, target: set) -> tuple[Case, set, bool]:
        """Halve t_end while it still fails (down to SHRINK_MIN_T_END)."""
        changed = False
        while cur.t_end / 2 >= SHRINK_MIN_T_END and not self.exhausted:
            cand = dataclasses.replace(cur, t_end=cur.t_end / 2)
            f = self.failing(cand) & target
            if not f:
                break
            cur, target, changed = cand, f, True
            self.removed.append("t_end/2")
        return cur, target, changed


def shrink(case: Case, engine: str, *, mutation: str | None = None,
           timeout: float | None = DEFAULT_TIMEOUT, max_runs: int = 200) -> dict:
    """The smallest case that still fails like ``case`` on ``engine``.

    "Still fails": the engine's row is a ``fail`` with at least one of the originally failing
    quantities. Zeroes torques, rates, damping, parameter variations and pose entries one at a
    time while it still fails (repeated until nothing more can go), then halves t_end while it
    still fails (down to SHRINK_MIN_T_END), and starts over while anything changed. Returns the
    shrunk case, the failing quantities and a ready-to-paste pytest test (:func:`pytest_case`).
    """
    s = _Shrinker(engine, mutation, timeout, max_runs)
    target = s.failing(case)
    if not target:
        raise ValueError(f"shrink: case seed {case.seed} does not fail on {engine}")
    cur, changed = case, True
    while changed and not s.exhausted:
        step = s.drop_one_input(cur, target)
        if step is not None:
            cur, target = step  # restart from the simpler case
            continue
        cur, target, changed = s.halve_horizon(cur, target)  # may let more inputs go
    cur = dataclasses.replace(cur, index=-1)
    return {"engine": engine, "seed": case.seed, "mutation": mutation, "case": cur.as_dict(),
            "failing": sorted(target), "removed": s.removed, "runs": s.runs,
            "nonzero_before": nonzero_inputs(case), "nonzero_after": nonzero_inputs(cur),
            "t_end_before": case.t_end, "t_end_after": cur.t_end,
            "pytest": pytest_case(cur, engine, mutation=mutation, name=f"sweep_{case.seed}")}


def pytest_case(case: Case, engine: str, *, mutation: str | None = None,
                name: str = "sweep_case") -> str:
    """A ready-to-paste pytest test that rebuilds the case and asserts the engine's checks."""
    fields = ",\n        ".join(f"{f.name}={getattr(case, f.name)!r}"
                                for f in dataclasses.fields(case) if f.name != "index")
    mut = f", mutation={mutation!r}" if mutation else ""
    test_name = "".join(c if c.isalnum() else "_" for c in f"test_{name}_{engine}")
    return (
        f"def {test_name}():\n"
        f"    \"\"\"Shrunk from crossval sweep case seed {case.seed}"
        + (f" (planted bug {mutation})" if mutation else "") + ".\"\"\"\n"
        f"    from {__name__} import Case, run_case\n\n"
        f"    case = Case(\n        {fields})\n"
        f"    rows = run_case(case, ({engine!r},){mut})\n"
        f"    row = next(r for r in rows if r['engine'] == {engine!r})\n"
        f"    assert row['status'] == 'pass', (row['failing'], row['message'])\n"
    )


# -- the part ---------------------------------------------------------------------------------
class ScenarioSweep(SweepPart):
    """The sweep's default family: ``-n N`` random cases, ``--case SEED`` one of them, each
    over the sweep's horizon (``--t-end``); its failing cases are shrunk."""

    option = None
    kinds = KINDS
    help = (f"number of random cases (default {DEFAULT_N}; none with --known unless "
            f"given)")
    case_help = "run only the case of this case seed (repeatable), serially"
    default_count = DEFAULT_N
    shrinks = True

    def cases(self, n, seed, first_index=0, t_end=None):
        t_end = DEFAULT_T_END if t_end is None else t_end
        if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
            raise ParameterError(f"t_end: {t_end!r} must be a finite number > 0")
        return make_cases(n, seed, t_end, first_index)

    def case(self, case_seed, t_end=None):
        return make_case(case_seed, DEFAULT_T_END if t_end is None else t_end)

    def task(self):
        return run_case_task

    def settings(self, n, t_end):
        # the samples every case ran with (one horizon for all): SAMPLE_SPACING is the nominal
        # spacing, exact only when t_end is a multiple of it (t_end 0.125: 13 samples, 0.0104 s)
        t_end = DEFAULT_T_END if t_end is None else t_end
        samples = n_samples(t_end)
        return {"t_end": t_end, "n_samples": samples, "sample_spacing_s": t_end / (samples - 1)}

    def run_case(self, case, engines=None, *, mutation=None, timeout=DEFAULT_TIMEOUT):
        return run_case(case, engines, mutation=mutation, timeout=timeout)

    def shrink(self, case, engine, *, mutation=None, timeout=DEFAULT_TIMEOUT):
        return shrink(case, engine, mutation=mutation, timeout=timeout)

    def command(self, seed, settings):
        t_end = settings.get("t_end") or DEFAULT_T_END
        return f"crossval sweep --case {seed} --t-end {t_end:g}"


PART = ScenarioSweep()
