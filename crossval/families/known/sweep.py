"""The known answers family's sweep part: the closed forms of :mod:`crossval.known.cases` with
random robots and parameters, one row per case and model against its ``known_answer`` bound.

``crossval sweep --known N`` draws N cases. Case k's seed is ``known_seeds(N, S)[k]`` (a child
of ``numpy.random.SeedSequence([KNOWN_ENTROPY, S]).spawn(N)``: a stream of its own, not the
random scenarios' seeds), and :func:`make_known_case` rebuilds the whole case from that seed
alone (``crossval sweep --known-case SEED``). The draws, in this order:

* the case: uniform over :data:`DRAWN` (every case of :data:`crossval.known.cases.CASES`);
* the robot: the paper preset in half of the cases, otherwise the random scenarios' levels
  (:func:`crossval.families.common.sweep_cases.draw_robot`). The robot sets the offset d of
  the rocking and Routh bodies (d = 0.136 R to 0.444 R for rocking, 0.018 R to 0.089 R for
  the Routh sphere over those levels; the paper's 1/3 R and 0.067 R) and the inertias of all
  of them;
* its free parameters (:data:`crossval.known.cases.PARAMETERS`):
  ``straight_line`` speed v0/R uniform in :data:`SPEED_RANGE` (R/s);
  ``rocking_1``/``rocking_2`` the amplitude fixed at ``ROCKING_AMPLITUDE`` (2e-3 rad: the
  amplitude extrapolation's O(A^4) error needs it small; the rocking rate A omega follows);
  ``slope`` beta uniform in :data:`SLOPE_RANGE` (rad);
  ``routh`` tilt in :data:`ROUTH_TILT_RANGE` (rad), spin |s| in :data:`ROUTH_SPIN_RANGE`
  with a random sign, roll in :data:`ROUTH_ROLL_RANGE` (rad/s): ranges that keep motor axis 1
  (the paper's Euler angles lock when it is vertical) clear of the vertical over the 2-s
  horizon (measured on 50 draws of the Routh case over the robot levels: the Lagrangian never
  raised SingularConfiguration, min |sin theta| 0.46 over every trajectory, its error at most
  6.4e-12; tests/test_sweep_known.py holds the box's corners on the paper robot to
  |sin theta| >= :data:`ROUTH_MIN_SIN`, measured 0.44 there);
  ``sliding`` none: its v0 follows from the engine's friction mu so that it slides for
  SLIDING_TIME. **mu is not drawn**: the engines' friction cannot be overridden per run yet
  (it is in the model files and adapters), so the sliding case varies the robot only.

Rows (:func:`run_known_case`): the reference (:data:`~crossval.checks.trajectories.REFERENCE`,
the Lagrangian, locked) and every engine run the case by :func:`crossval.known.cases.run_case`;
the row's quantity ``known_answer`` is the case's relative error to its formula, its bound the
table's ``known_answer`` entry for (engine, case) -- the same bound whatever the robot: the
sweep is there to find where it does not hold, and such rows are failures like any other. A
case that does not apply to a model (``sliding`` on an exact one) is a ``skipped`` row; an
engine without a ``known_answer`` entry, or one that raises, an ``error`` row. The row's
``kind`` is the case name (the tolerance table's case key), so the summary's distributions
come per (engine, known_answer, case); its ``known`` column names the case, ``known_d`` the
body's offset d (length), ``known_<parameter>`` the drawn parameters, ``known_expected`` and
``known_measured`` the formula's and the model's values (JSON).

Shrinking does not apply (the set-ups have nothing to take away); ``--mutation`` does.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from crossval.checks.trajectories import REFERENCE
from crossval.engines import get_engine
from crossval.errors import ParameterError
from crossval.families.base import SweepPart
from crossval.families.common.deadline import DEFAULT_TIMEOUT, CaseTimeout, Deadline
from crossval.families.common.rows import fill_row, make_row, one_line
from crossval.families.common.sweep_cases import DEFAULT_SEED, draw_robot, robot, spawn_seeds
from crossval.families.common.sweep_task import (
    deadline_notice,
    guarded_task,
    start_case,
    timed_out,
)
from crossval.foundations import jsonio
from crossval.foundations.params import PAPER, RobotParams
from crossval.known import cases as known_cases

#: First entropy word of the known-answer cases' seed stream (their seeds differ from the
#: random scenarios' for the same sweep seed).
KNOWN_ENTROPY = 17
#: The cases drawn (uniformly).
DRAWN = tuple(known_cases.CASES)
#: ``straight_line``: rolling speed v0 / R (R/s).
SPEED_RANGE = (0.2, 2.0)
#: ``slope``: slope angle beta (rad).
SLOPE_RANGE = (0.02, 0.3)
#: ``routh``: tilt of the symmetry axis from the downward vertical (rad), |spin| about it and
#: roll about world x (rad/s).
ROUTH_TILT_RANGE = (0.1, 0.8)
ROUTH_SPIN_RANGE = (2.0, 6.0)
ROUTH_ROLL_RANGE = (-1.5, 1.5)
#: Least |sin theta| a Routh draw's trajectory may reach (measured: 0.46 over 50 draws, 0.39
#: at the box's corners on the shortest-rod robots; the random scenarios start at >= 0.3 too).
ROUTH_MIN_SIN = 0.3


@dataclass(frozen=True)
class KnownCase:
    """One random known-answer case: a pure, picklable description.

    Attributes:
        seed: the case's own seed (:func:`make_known_case` rebuilds the case from it).
        known: the case name (:data:`crossval.known.cases.CASES`).
        parameters: ((keyword, value), ...) its set-up's free parameters
            (:data:`crossval.known.cases.PARAMETERS`; rad, R/s, rad/s).
        m, r_p, bob_inertia: robot parameters (the paper preset's unless varied).
        index: position in its sweep (-1 when built by hand).
    """

    seed: int
    known: str
    parameters: tuple = ()
    m: float = PAPER.m
    r_p: float = PAPER.r_p
    bob_inertia: float = PAPER.bob_inertia
    index: int = -1

    @property
    def params(self) -> RobotParams:
        """The robot: the paper preset with this case's variations (no damping)."""
        return robot(self.m, self.r_p, self.bob_inertia)

    @property
    def overrides(self) -> dict:
        """The keyword arguments of :func:`crossval.known.cases.setup`."""
        return dict(self.parameters)

    @property
    def kind(self) -> str:
        """The case name: the tolerance table's case key of its ``known_answer`` rows."""
        return self.known

    @property
    def varied(self) -> bool:
        return self.params.name != "paper"

    def as_dict(self) -> dict:
        return asdict(self)

    def columns(self) -> dict:
        """Flat case columns for the results table, with the row's quantity ``known_answer``
        and its bound NaN until a model ran (``t_end`` is the set-up's: NaN here, set in each
        row that ran)."""
        out = {"case": self.index, "seed": self.seed, "t_end": math.nan, "kind": self.kind,
               "known": self.known, "known_answer": math.nan, "bound_known_answer": math.nan}
        out.update({f"known_{k}": v for k, v in self.parameters})
        out.update(m=self.m, r_p=self.r_p, bob_inertia=self.bob_inertia, b_motor=0.0,
                   b_roll=0.0, varied=self.varied)
        return out


def known_seeds(n: int, seed: int = DEFAULT_SEED) -> list[int]:
    """The n known-answer case seeds of a sweep: one 63-bit integer per child of
    SeedSequence([KNOWN_ENTROPY, seed]).spawn(n)."""
    return spawn_seeds(n, [KNOWN_ENTROPY, int(seed)])


def _draw_parameters(known: str, rng: np.random.Generator) -> tuple:
    if known == "straight_line":
        return (("speed", float(rng.uniform(*SPEED_RANGE))),)
    if known.startswith("rocking"):
        return (("amplitude", known_cases.ROCKING_AMPLITUDE),)
    if known == "slope":
        return (("beta", float(rng.uniform(*SLOPE_RANGE))),)
    if known == "routh":
        tilt = float(rng.uniform(*ROUTH_TILT_RANGE))
        spin = float(rng.uniform(*ROUTH_SPIN_RANGE)) * (1.0 if rng.uniform() < 0.5 else -1.0)
        return (("tilt", tilt), ("spin", spin), ("roll", float(rng.uniform(*ROUTH_ROLL_RANGE))))
    return ()  # sliding: mu is the engine's (module docstring)


def make_known_case(case_seed: int, index: int = -1, known: str | None = None) -> KnownCase:
    """The known-answer case of a seed (module docstring: the draws, in a fixed order).
    ``known``: draw the robot and parameters for this case instead of drawing the case (the
    case draw is still made, so the rest of the stream is the same)."""
    rng = np.random.default_rng(int(case_seed))
    drawn = DRAWN[int(rng.integers(len(DRAWN)))]
    if known is None:
        known = drawn
    elif known not in known_cases.CASES:
        raise ParameterError(f"known: unknown case {known!r}; known: {', '.join(DRAWN)}")
    m, r_p, bob_inertia = draw_robot(rng)
    return KnownCase(seed=int(case_seed), known=known, parameters=_draw_parameters(known, rng),
                     m=m, r_p=r_p, bob_inertia=bob_inertia, index=index)


def make_known_cases(n: int, seed: int = DEFAULT_SEED, first_index: int = 0) -> list[KnownCase]:
    """The n known-answer cases of a sweep, in order (case k has index first_index + k)."""
    return [make_known_case(s, first_index + k) for k, s in enumerate(known_seeds(n, seed))]


# -- rows ------------------------------------------------------------------------------------------
def _offset(kc: KnownCase) -> float:
    """The body's offset d (length): 0 for the centred bodies."""
    return known_cases.body_of(kc.known, kc.params).offset


def known_row(kc: KnownCase, name: str, result: dict, d: float = math.nan) -> dict:
    """The row of one model's :func:`crossval.known.cases.run_case` result: ``known_answer``
    = its relative error, against the table's bound for (model, case)."""
    from crossval.checks.results import make_result

    check = make_result("known", "known_answer", name, f"{kc.known}: {result['formula']}",
                        result["error"], case=kc.known)
    row = make_row(kc, name, "pass", t_end=result["t_end"], horizon=result["t_end"],
                   wall_s=result["wall_time_s"], known_d=d,
                   known_expected=jsonio.dumps(result["expected"]),
                   known_measured=jsonio.dumps(result["measured"]))
    row = fill_row(row, [check])
    if row["status"] == "fail":
        row["message"] = check.message
    return row


def _model_row(kc: KnownCase, name: str, model, d: float) -> dict:
    """One model's row (``skipped`` where the case does not apply, ``error`` if it raises)."""
    kind = model.capabilities.kind
    if not known_cases.applies(kc.known, kind):
        return make_row(kc, name, "skipped", known_d=d,
                        message=f"{kc.known} applies to contact models only ({name} is {kind})")
    t1 = time.perf_counter()
    try:
        return known_row(kc, name, known_cases.run_case(kc.known, model, kc.params, **kc.overrides),
                         d)
    except CaseTimeout:
        raise
    except Exception as exc:  # noqa: BLE001 - a model's failure is its error row
        return make_row(kc, name, "error", known_d=d, message=one_line(exc),
                        wall_s=time.perf_counter() - t1)


def run_known_case(kc: KnownCase, engines=None, *, mutation: str | None = None,
                   timeout: float | None = DEFAULT_TIMEOUT) -> list[dict]:
    """One known-answer case on the reference and the engines (None: every engine that loads);
    one row per model, the reference first. Never raises for a failing case (as
    :func:`crossval.families.scenarios.sweep.run_case`: error, timeout and skipped rows)."""
    engines, loaded, rows = start_case(kc, engines, mutation)
    t0 = time.perf_counter()
    current = REFERENCE
    try:
        with Deadline(timeout, on_fire=deadline_notice()):
            d = _offset(kc)  # the body's shape search (a few s for a new robot) counts too
            rows[REFERENCE] = _model_row(kc, REFERENCE, get_engine(REFERENCE, kc.params), d)
            for name, eng in loaded.items():
                current = name
                rows[name] = _model_row(kc, name, eng, d)
    except CaseTimeout:
        rows.update(timed_out(kc, (REFERENCE, *engines), rows, timeout, current, t0))
    except Exception as exc:  # noqa: BLE001 - the body has no shape: every model's error
        for name in (REFERENCE, *engines):
            rows.setdefault(name, make_row(kc, name, "error", message=one_line(exc)))
    return [rows[name] for name in (REFERENCE, *engines)]


def run_known_task(kc: KnownCase, engines=None, mutation: str | None = None,
                   timeout: float | None = DEFAULT_TIMEOUT) -> dict:
    """The Dask task of a known-answer case (picklable; never raises)."""
    return guarded_task(run_known_case, kc, engines, mutation, timeout)


# -- the part -------------------------------------------------------------------------------------
class KnownSweep(SweepPart):
    """``--known K`` random known-answer cases, ``--known-case SEED`` one of them; each has its
    set-up's own horizon (the sweep's ``--t-end`` does not apply)."""

    option = "known"
    kinds = DRAWN
    help = ("K random known-answer cases (closed forms, pendulums locked, random robot and "
            "parameters), instead of the random cases unless -n is given")
    case_help = "run only the known-answer case of this seed (repeatable), serially"
    noun = "known-answer"

    def cases(self, n, seed, first_index=0, t_end=None):
        return make_known_cases(n, seed, first_index)

    def case(self, case_seed, t_end=None):
        return make_known_case(case_seed)

    def task(self):
        return run_known_task

    def run_case(self, case, engines=None, *, mutation=None, timeout=DEFAULT_TIMEOUT):
        return run_known_case(case, engines, mutation=mutation, timeout=timeout)


PART = KnownSweep()
