"""The closed loop family's sweep part: the closed-loop scenarios of
:mod:`crossval.closedloop.scenarios` with random commands, one row per case, model and check.

``crossval sweep --closed-loop N`` draws N cases. Case k's seed is ``closed_loop_seeds(N, S)[k]``
(a child of ``numpy.random.SeedSequence([CLOSED_LOOP_ENTROPY, S]).spawn(N)``: a stream of its
own, neither the random scenarios' nor the known-answer cases' seeds), and
:func:`make_closed_loop_case` rebuilds the whole case from that seed alone (``crossval sweep
--closed-loop-case SEED``). The draws, in this order:

* the kind: uniform over :data:`DRAWN` (line, turn, stop, disturbance);
* the speed (R/s): uniform in :data:`SPEED_RANGE`;
* its commands, per kind: ``line`` the heading of the line through the origin, uniform in
  :data:`HEADING_RANGE` (rad); ``turn`` the start heading (the same range) and the heading
  change, uniform in :data:`TURN_RANGE` (rad), ramped at :data:`TURN_RATE` from
  :data:`TURN_START` (as the built-in ``turn``); ``stop`` the goal's direction (the heading
  range) and distance from the start, uniform in :data:`GOAL_DISTANCE_RANGE` (R);
  ``disturbance`` the line's heading, the pulse amplitude uniform in :data:`PULSE_RANGE` (force
  x length) and the pair of pendulums (uniform over the 6 pairs: +amplitude on the first,
  -amplitude on the second, as the built-in's 1 and 3), over the built-in's pulse times.

The robot is always the paper's (:data:`~crossval.foundations.params.PAPER`: the closed-loop
tolerance rows were measured on it), the horizon :data:`HORIZON` of the kind (6 s, 8 s for
stop) unless a case is built with its own ``t_end`` (the tests' short cases).

Rows (:func:`run_closed_loop_case`): every model -- the reference (the Lagrangian), the closed
loop's exact comparator (:func:`crossval.engines.closed_loop_comparator`: Pinocchio, added to the
engines if they lack it) and the sweep's engines -- runs the case's scenario by
:func:`crossval.closedloop.study.model_run`, and :func:`crossval.closedloop.study.assemble`
makes its checks (``closed_loop_completed``, ``closed_loop_tracking``, and against Pinocchio
``closed_loop_<channel>`` and ``closed_loop_path``): one row per model and check, its
quantity's column the value against the table's bound for (check, model, kind). The random
scenario is named after its kind, so the ``closed_loop_tracking`` bound is that of its kind's
built-in scenario (the bounds were measured on those: the sweep is there to find where they do
not hold). The row's ``kind`` is ``closed_loop:<kind>``, its ``closed_loop`` column the kind,
``closed_loop_label`` ``cl-<seed>``, ``closed_loop_check`` the check, ``closed_loop_<parameter>``
the drawn parameters. A Lagrangian run stopped at a gimbal lock of the paper's coordinates
(a known limitation of them, not of the model: ``capabilities.gimbal_lock``) gives
``skipped`` rows naming it; any other
early stop fails ``closed_loop_completed``. An engine without a closed-loop plant is a
``skipped`` row; one that does not load or raises an ``error`` row.

Shrinking does not apply; ``--mutation`` does.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import asdict, dataclass
from functools import partial

import numpy as np

from crossval.checks.trajectories import REFERENCE
from crossval.closedloop import study as cl_study
from crossval.closedloop.controllers import HeadingSpeedController, PointToPointController
from crossval.closedloop.scenarios import PULSE, SCENARIOS, ClosedLoopScenario
from crossval.engines import closed_loop_comparator, declares, engine_names, get_engine
from crossval.errors import ParameterError
from crossval.families.base import SweepPart
from crossval.families.common.deadline import DEFAULT_TIMEOUT, CaseTimeout, Deadline
from crossval.families.common.rows import fill_row, make_row, one_line
from crossval.families.common.sweep_cases import DEFAULT_SEED, spawn_seeds
from crossval.families.common.sweep_engines import resolve_engines
from crossval.families.common.sweep_task import (
    deadline_notice,
    guarded_task,
    start_case,
    timed_out,
)
from crossval.foundations.params import PAPER, RobotParams

#: First entropy word of the closed-loop cases' seed stream (its own: known-answer is 17).
CLOSED_LOOP_ENTROPY = 19
#: The kinds drawn (uniformly): the built-in scenarios' kinds.
DRAWN = tuple(SCENARIOS)
#: Speed command (R/s).
SPEED_RANGE = (0.1, 0.3)
#: Heading of a line, start heading of a turn, direction of a goal (rad).
HEADING_RANGE = (-math.pi, math.pi)
#: ``turn``: the heading change (rad), ramped at TURN_RATE (rad/s) from TURN_START (s).
TURN_RANGE = (-1.2, 1.2)
TURN_RATE = 0.5
TURN_START = 1.5
#: ``stop``: the goal's distance from the start (R).
GOAL_DISTANCE_RANGE = (0.5, 1.5)
#: ``disturbance``: the pulse's amplitude (force x length), over the built-in's times.
PULSE_RANGE = (0.1, 0.4)
PULSE_PAIRS = tuple(itertools.combinations((1, 2, 3, 4), 2))
#: Horizon per kind (s).
HORIZON = {"line": 6.0, "turn": 6.0, "stop": 8.0, "disturbance": 6.0}
#: The start of a Lagrangian run's ``stopped`` reason at a gimbal lock of its coordinates.
GIMBAL_LOCK = "lagrangian plant: gimbal lock"


def _turn_heading(t: float, start: float, change: float) -> float:
    if t < TURN_START:
        return start
    return start + math.copysign(min(abs(change), TURN_RATE * (t - TURN_START)), change)


def _pulse(amplitude: float, plus: int, minus: int, t: float) -> np.ndarray:
    d = np.zeros(4)
    if PULSE[0] <= t < PULSE[1]:
        d[plus - 1], d[minus - 1] = amplitude, -amplitude
    return d


@dataclass(frozen=True)
class ClosedLoopCase:
    """One random closed-loop case: a pure, picklable description (the scenario, with its
    callables, is built from it where it runs).

    Attributes:
        seed: the case's own seed (:func:`make_closed_loop_case` rebuilds the case from it).
        closed_loop: the kind (line, turn, stop, disturbance).
        parameters: ((name, value), ...) the drawn commands (module docstring): speed (R/s),
            heading (rad), turn (rad), goal_direction (rad), goal_distance (R), pulse (force x
            length), pulse_plus / pulse_minus (pendulum numbers 1-4).
        t_end: the horizon (s).
        index: position in its sweep (-1 when built by hand).
    """

    seed: int
    closed_loop: str
    parameters: tuple = ()
    t_end: float = 6.0
    index: int = -1

    @property
    def params(self) -> RobotParams:
        return PAPER

    @property
    def kind(self) -> str:
        return f"closed_loop:{self.closed_loop}"

    @property
    def label(self) -> str:
        return f"cl-{self.seed}"

    @property
    def goal(self) -> tuple[float, float]:
        p = dict(self.parameters)
        d, a = p["goal_distance"], p["goal_direction"]
        return (d * math.cos(a), d * math.sin(a))

    def scenario(self) -> ClosedLoopScenario:
        """The scenario, named after its kind (the tolerance table's case key), with its
        parameters in ``extra`` (what :func:`crossval.closedloop.compare.tracking_error`
        measures against)."""
        p, k = dict(self.parameters), self.closed_loop
        v = p["speed"]
        if k in ("line", "disturbance"):
            h = p["heading"]
            make = partial(_line_controller, v, h)
            extra = {"speed": v, "heading": h}
            what = f"heading {h:.4g} rad at {v:.4g} R/s along the line through the origin"
            dist = None
            if k == "disturbance":
                dist = partial(_pulse, p["pulse"], p["pulse_plus"], p["pulse_minus"])
                extra["pulse_start"] = PULSE[0]
                what += (f", a +-{p['pulse']:.4g} pulse on pendulums {p['pulse_plus']} and "
                         f"{p['pulse_minus']} from {PULSE[0]} to {PULSE[1]} s")
        elif k == "turn":
            h0, dh = p["heading"], p["turn"]
            make = partial(_turn_controller, v, h0, dh)
            extra = {"speed": v, "final_heading": h0 + dh}
            what = (f"{v:.4g} R/s, heading {h0:.4g} rad ramped by {dh:.4g} rad at "
                    f"{TURN_RATE} rad/s from {TURN_START} s")
            dist = None
        else:
            goal = self.goal
            make = partial(_stop_controller, goal, v)
            extra = {"speed": v, "goal": goal}
            what = f"point to point to ({goal[0]:.4g}, {goal[1]:.4g}) R at up to {v:.4g} R/s"
            dist = None
        kw = {} if dist is None else {"disturbance": dist}
        return ClosedLoopScenario(k, f"{self.label}: {what}", self.t_end, make, k, extra=extra,
                                  **kw)

    def as_dict(self) -> dict:
        return asdict(self)

    def columns(self) -> dict:
        """Flat case columns for the results table (the check's quantity columns are the
        rows': make_row leaves them NaN until a check fills one)."""
        out = {"case": self.index, "seed": self.seed, "t_end": self.t_end, "kind": self.kind,
               "closed_loop": self.closed_loop, "closed_loop_label": self.label,
               "closed_loop_check": ""}
        out.update({f"closed_loop_{k}": v for k, v in self.parameters})
        out.update(m=PAPER.m, r_p=PAPER.r_p, bob_inertia=PAPER.bob_inertia, b_motor=0.0,
                   b_roll=0.0, varied=False)
        return out


def _line_controller(speed, heading, gains):
    return HeadingSpeedController(speed, heading, (0.0, 0.0), gains)


def _turn_controller(speed, start, change, gains):
    return HeadingSpeedController(speed, partial(_turn_heading, start=start, change=change),
                                  None, gains)


def _stop_controller(goal, speed, gains):
    return PointToPointController(goal, speed, gains)


def closed_loop_seeds(n: int, seed: int = DEFAULT_SEED) -> list[int]:
    """The n closed-loop case seeds of a sweep: one 63-bit integer per child of
    SeedSequence([CLOSED_LOOP_ENTROPY, seed]).spawn(n)."""
    return spawn_seeds(n, [CLOSED_LOOP_ENTROPY, int(seed)])


def _draw_parameters(kind: str, rng: np.random.Generator) -> tuple:
    out = [("speed", float(rng.uniform(*SPEED_RANGE)))]
    if kind == "stop":
        out += [("goal_direction", float(rng.uniform(*HEADING_RANGE))),
                ("goal_distance", float(rng.uniform(*GOAL_DISTANCE_RANGE)))]
        return tuple(out)
    out.append(("heading", float(rng.uniform(*HEADING_RANGE))))
    if kind == "turn":
        out.append(("turn", float(rng.uniform(*TURN_RANGE))))
    elif kind == "disturbance":
        out.append(("pulse", float(rng.uniform(*PULSE_RANGE))))
        plus, minus = PULSE_PAIRS[int(rng.integers(len(PULSE_PAIRS)))]
        out += [("pulse_plus", plus), ("pulse_minus", minus)]
    return tuple(out)


def make_closed_loop_case(case_seed: int, index: int = -1, closed_loop: str | None = None,
                          t_end: float | None = None) -> ClosedLoopCase:
    """The closed-loop case of a seed (module docstring: the draws, in a fixed order).
    ``closed_loop``: draw the commands for this kind instead of drawing the kind (the kind draw
    is still made); ``t_end``: a horizon of its own instead of the kind's."""
    rng = np.random.default_rng(int(case_seed))
    drawn = DRAWN[int(rng.integers(len(DRAWN)))]
    if closed_loop is None:
        closed_loop = drawn
    elif closed_loop not in DRAWN:
        raise ParameterError(f"closed_loop: unknown kind {closed_loop!r}; known: "
                             f"{', '.join(DRAWN)}")
    if t_end is None:
        t_end = HORIZON[closed_loop]
    elif not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end: {t_end!r} must be a number > 0")
    return ClosedLoopCase(seed=int(case_seed), closed_loop=closed_loop,
                          parameters=_draw_parameters(closed_loop, rng), t_end=float(t_end),
                          index=index)


def make_closed_loop_cases(n: int, seed: int = DEFAULT_SEED,
                           first_index: int = 0) -> list[ClosedLoopCase]:
    """The n closed-loop cases of a sweep, in order (case k has index first_index + k)."""
    return [make_closed_loop_case(s, first_index + k)
            for k, s in enumerate(closed_loop_seeds(n, seed))]


# -- rows ------------------------------------------------------------------------------------------
def with_reference(engines) -> tuple[str, ...]:
    """The sweep's engines with the closed loop's exact comparator (Pinocchio:
    :func:`crossval.engines.closed_loop_comparator` of the registered engines) first if they
    lack it and it is not the reference."""
    engines = tuple(engines)
    comparator = closed_loop_comparator(engine_names())
    return engines if comparator in (REFERENCE, *engines) else (comparator, *engines)


def check_row(cc: ClosedLoopCase, check: dict, run=None) -> dict:
    """The row of one of :func:`crossval.closedloop.study.assemble`'s checks: its value
    against the table's bound for (check, model, kind), recomputed here; ``skipped`` where the
    model has ``capabilities.gimbal_lock`` (the Lagrangian) and its run stopped at one."""
    from crossval.checks.results import make_result

    q, name = check["quantity"], check["engine"]
    result = make_result("closed_loop", q, name, check["where"], check["value"],
                         case=cc.closed_loop)
    stopped = None if run is None else run.stopped
    row = make_row(cc, name, "pass", closed_loop_check=q,
                   horizon=math.nan if run is None else float(run.t[-1]),
                   wall_s=math.nan if run is None else float(run.meta.get("wall_time_s",
                                                                          math.nan)))
    row = fill_row(row, [result])
    if stopped and stopped.startswith(GIMBAL_LOCK) and declares(name, "gimbal_lock"):
        row.update(status="skipped", failing="",
                   message=f"gimbal lock of the paper's coordinates (a known limitation): "
                           f"{stopped}")
    elif row["status"] == "fail":
        row["message"] = result.message + (f"; stopped: {stopped}" if stopped else "")
    return row


def assembled_rows(cc: ClosedLoopCase, out: dict, runs: dict) -> dict[str, list[dict]]:
    """{model: its check rows} of one assembled case (``runs``: {model: ClosedLoopRun})."""
    rows: dict[str, list[dict]] = {}
    for check in out["results"]:
        rows.setdefault(check["engine"], []).append(check_row(cc, check,
                                                              runs.get(check["engine"])))
    return rows


def run_closed_loop_case(cc: ClosedLoopCase, engines=None, *, mutation: str | None = None,
                         timeout: float | None = DEFAULT_TIMEOUT) -> list[dict]:
    """One closed-loop case on the Lagrangian, Pinocchio and the engines (None: every engine
    that loads); one row per model and check, the Lagrangian first, then the engines in order.
    Never raises for a failing case (as :func:`crossval.families.scenarios.sweep.run_case`:
    error, timeout and skipped rows)."""
    engines, loaded, failed = start_case(cc, with_reference(resolve_engines(engines)), mutation)
    rows: dict[str, list[dict]] = {n: [r] for n, r in failed.items()}
    sc = cc.scenario()
    done: dict = {}
    t0 = time.perf_counter()
    current = REFERENCE
    try:
        with Deadline(timeout, on_fire=deadline_notice()):
            reference = get_engine(REFERENCE, cc.params)
            for name, model in ((REFERENCE, reference), *loaded.items()):
                current = name
                t1 = time.perf_counter()
                try:
                    done[name] = cl_study.model_run(sc, name, model, cc.params)
                except CaseTimeout:
                    raise
                except Exception as exc:  # noqa: BLE001 - a model's failure is its error row
                    rows[name] = [make_row(cc, name, "error", message=one_line(exc),
                                           wall_s=time.perf_counter() - t1)]
            out = cl_study.assemble(sc, done)
    except CaseTimeout:
        stopped = timed_out(cc, (REFERENCE, *engines), rows, timeout, current, t0)
        rows.update({name: [row] for name, row in stopped.items()})
        return [r for name in (REFERENCE, *engines) for r in rows[name]]
    except Exception as exc:  # noqa: BLE001 - the comparison failed: every model's error
        for name in (REFERENCE, *engines):
            rows.setdefault(name, [make_row(cc, name, "error", message=one_line(exc))])
        return [r for name in (REFERENCE, *engines) for r in rows[name]]
    runs = {n: r for n, (r, _) in done.items() if r is not None}
    rows.update(assembled_rows(cc, out, runs))
    for name, why in out["not_run"].items():
        rows[name] = [make_row(cc, name, "skipped", message=why)]
    return [r for name in (REFERENCE, *engines) for r in rows[name]]


def run_closed_loop_task(cc: ClosedLoopCase, engines=None, mutation: str | None = None,
                         timeout: float | None = DEFAULT_TIMEOUT) -> dict:
    """The Dask task of a closed-loop case (picklable; never raises)."""
    return guarded_task(run_closed_loop_case, cc, engines, mutation, timeout)


# -- the part -------------------------------------------------------------------------------------
class ClosedLoopSweep(SweepPart):
    """``--closed-loop K`` random closed-loop cases, ``--closed-loop-case SEED`` one of them, on
    the reference, the closed loop's exact comparator and the sweep's engines; each over its
    kind's horizon (the sweep's ``--t-end`` does not apply)."""

    option = "closed-loop"
    kinds = tuple(f"closed_loop:{k}" for k in DRAWN)
    help = ("K random closed-loop cases (random commands on the paper robot, every model "
            "against pinocchio), instead of the random cases unless -n is given")
    case_help = "run only the closed-loop case of this seed (repeatable), serially"
    noun = "closed-loop"

    def cases(self, n, seed, first_index=0, t_end=None):
        return make_closed_loop_cases(n, seed, first_index)

    def case(self, case_seed, t_end=None):
        return make_closed_loop_case(case_seed)

    def task(self):
        return run_closed_loop_task

    def engines(self, engines):
        return with_reference(engines)

    def run_case(self, case, engines=None, *, mutation=None, timeout=DEFAULT_TIMEOUT):
        return run_closed_loop_case(case, engines, mutation=mutation, timeout=timeout)

    def worst_fields(self, row):
        if not row.get("closed_loop"):
            return {}
        return {"closed_loop": row["kind"], "closed_loop_check": row["closed_loop_check"]}

    def worst_text(self, entry):
        case, _ = super().worst_text(entry)
        return case, entry["failing"] or (f"{entry['closed_loop_check']}: "
                                          f"{entry['message'] or 'pass'}")


PART = ClosedLoopSweep()
