"""The derivatives family's sweep part: seeded random states and torques, each model's
derivatives of the rolling dynamics at them against its row.

``crossval sweep --derivatives N`` draws N cases. Case k's seed is
``derivatives_seeds(N, S)[k]`` (a child of ``numpy.random.SeedSequence([DERIVATIVES_ENTROPY,
S]).spawn(N)``: a stream of its own), and :func:`make_derivatives_case` rebuilds the whole case
from that seed alone (``crossval sweep --derivatives-case SEED``). The draws, in this order:

* the robot: the paper preset in half of the cases, otherwise the random scenarios' levels
  (:func:`crossval.families.common.sweep_cases.draw_robot`);
* q (9,): :func:`crossval.foundations.sampling.random_paper_q` (the oracle's and the matrices'
  ranges: theta in [0.2, pi - 0.2], x, y in [-2, 2] R, the other angles anywhere);
* qd (9,): admissible to the rolling constraint A(q) qd = 0: the seven rates of the angles
  standard normal (rad/s), xd and yd solved from the constraint;
* tau (4,): standard normal (N m).

Rows (:func:`run_derivatives_case`): the reference's six blocks against complex steps
(quantity ``derivatives_complex_step``), each engine with derivatives against the exact ones
(quantity ``derivatives``), the row's value the worst block's error and its bound the model's
row; the block errors in the columns ``derivatives_<block>`` and the worst block's name in
``derivatives_worst``. An engine without derivatives is a ``skipped`` row; one that raises,
an ``error`` row. The case column naming the family's rows is ``derivatives_case`` (the case's
seed, as text); ``derivatives_q``, ``derivatives_qd``, ``derivatives_tau`` hold the state and
torques (JSON), so a row can be recomputed without the seed.

Shrinking does not apply; ``--mutation`` does (a mutant adapter's derivatives are its own).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from crossval import lagrangian
from crossval.checks.results import make_result
from crossval.checks.trajectories import REFERENCE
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
from crossval.families.derivatives import measure
from crossval.families.derivatives.run import COMPLEX_STEP_ROW, ENGINE_ROW
from crossval.foundations import jsonio
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.sampling import random_paper_q

#: First entropy word of the derivatives cases' seed stream.
DERIVATIVES_ENTROPY = 31
#: The row kind of every case (the summary's distributions come per model and quantity).
KIND = "derivatives"
#: The row column naming this family's cases.
CASE_COLUMN = "derivatives_case"
#: The indices of xd, yd in paper coordinates, and of the other seven rates.
_CENTRE = [3, 4]
_OTHERS = [0, 1, 2, 5, 6, 7, 8]


@dataclass(frozen=True)
class DerivativesCase:
    """One random state: a pure, picklable description.

    Attributes:
        seed: the case's own seed (:func:`make_derivatives_case` rebuilds the case from it).
        q, qd: the state (9,) each, paper coordinates (qd admissible to the rolling constraint).
        tau: the torques (4,), N m.
        m, r_p, bob_inertia: robot parameters (the paper preset's unless varied).
        index: position in its sweep (-1 when built by hand).
    """

    seed: int
    q: tuple
    qd: tuple
    tau: tuple
    m: float = PAPER.m
    r_p: float = PAPER.r_p
    bob_inertia: float = PAPER.bob_inertia
    index: int = -1

    @property
    def params(self) -> RobotParams:
        return robot(self.m, self.r_p, self.bob_inertia)

    @property
    def varied(self) -> bool:
        return self.params.name != "paper"

    def as_dict(self) -> dict:
        return asdict(self)

    def columns(self) -> dict:
        """Flat case columns (the quantities NaN until a model ran)."""
        out = {"case": self.index, "seed": self.seed, "t_end": math.nan, "kind": KIND,
               CASE_COLUMN: f"seed {self.seed}", "derivatives_worst": "",
               "derivatives_q": jsonio.dumps(list(self.q)),
               "derivatives_qd": jsonio.dumps(list(self.qd)),
               "derivatives_tau": jsonio.dumps(list(self.tau))}
        for row in (COMPLEX_STEP_ROW, ENGINE_ROW):
            out[row] = math.nan
            out[f"bound_{row}"] = math.nan
        out.update({f"derivatives_{b}": math.nan for b in measure.BLOCKS})
        out.update(m=self.m, r_p=self.r_p, bob_inertia=self.bob_inertia, b_motor=0.0,
                   b_roll=0.0, varied=self.varied)
        return out


def derivatives_seeds(n: int, seed: int = DEFAULT_SEED) -> list[int]:
    """The n case seeds of a sweep: one 63-bit integer per child of
    SeedSequence([DERIVATIVES_ENTROPY, seed]).spawn(n)."""
    return spawn_seeds(n, [DERIVATIVES_ENTROPY, int(seed)])


def admissible_rates(q: np.ndarray, free: np.ndarray) -> np.ndarray:
    """qd (9,) with the seven rates of the angles ``free`` (in paper order) and xd, yd solved
    from the rolling constraint A(q) qd = 0."""
    A = lagrangian.constraint_matrix(q)
    qd = np.zeros(9)
    qd[_OTHERS] = free
    qd[_CENTRE] = np.linalg.solve(A[:, _CENTRE], -A[:, _OTHERS] @ free)
    return qd


def make_derivatives_case(case_seed: int, index: int = -1) -> DerivativesCase:
    """The case of a seed (module docstring: the draws, in a fixed order)."""
    rng = np.random.default_rng(int(case_seed))
    m, r_p, bob_inertia = draw_robot(rng)
    q = random_paper_q(rng)
    qd = admissible_rates(q, rng.normal(size=7))
    tau = rng.normal(size=4)
    return DerivativesCase(seed=int(case_seed), q=tuple(map(float, q)), qd=tuple(map(float, qd)),
                           tau=tuple(map(float, tau)), m=m, r_p=r_p, bob_inertia=bob_inertia,
                           index=index)


def make_derivatives_cases(n: int, seed: int = DEFAULT_SEED,
                           first_index: int = 0) -> list[DerivativesCase]:
    """The n cases of a sweep, in order (case k has index first_index + k)."""
    return [make_derivatives_case(s, first_index + k)
            for k, s in enumerate(derivatives_seeds(n, seed))]


# -- rows ------------------------------------------------------------------------------------------
def errors_row(dc: DerivativesCase, name: str, row_name: str, errors: dict, wall_s: float) -> dict:
    """A model's row from its block errors: the worst block's error against ``row_name``."""
    worst = max(errors, key=lambda b: math.inf if errors[b] != errors[b] else errors[b])
    check = make_result("derivatives", row_name, name, f"{measure.BLOCKS[worst]}, seed {dc.seed}",
                        errors[worst])
    row = make_row(dc, name, "pass", wall_s=wall_s, derivatives_worst=measure.BLOCKS[worst],
                   **{f"derivatives_{b}": float(v) for b, v in errors.items()})
    row = fill_row(row, [check])
    if row["status"] == "fail":
        row["message"] = check.message
    return row


def reference_row(dc: DerivativesCase) -> dict:
    """The reference's row: its blocks against complex steps."""
    t1 = time.perf_counter()
    q, qd, tau, p = np.array(dc.q), np.array(dc.qd), np.array(dc.tau), dc.params
    errors = measure.block_errors(measure.exact_blocks(q, qd, tau, p),
                                  measure.complex_step_blocks(q, qd, tau, p))
    return errors_row(dc, REFERENCE, COMPLEX_STEP_ROW, errors, time.perf_counter() - t1)


def engine_row(dc: DerivativesCase, name: str, adapter) -> dict:
    """An engine's row: its blocks against the exact ones (``skipped`` without derivatives,
    ``error`` if it raises)."""
    if not measure.has_derivatives(name):
        return make_row(dc, name, "skipped", message=f"{name} has no derivatives of the rolling "
                        "dynamics (crossval.engines.derivatives_)")
    t1 = time.perf_counter()
    q, qd, tau = np.array(dc.q), np.array(dc.qd), np.array(dc.tau)
    try:
        errors = measure.block_errors(measure.engine_blocks(adapter, q, qd, tau),
                                      measure.exact_blocks(q, qd, tau, dc.params))
    except CaseTimeout:
        raise
    except Exception as exc:  # noqa: BLE001 - a model's failure is its error row
        return make_row(dc, name, "error", message=one_line(exc), wall_s=time.perf_counter() - t1)
    return errors_row(dc, name, ENGINE_ROW, errors, time.perf_counter() - t1)


def run_derivatives_case(dc: DerivativesCase, engines=None, *, mutation: str | None = None,
                         timeout: float | None = DEFAULT_TIMEOUT) -> list[dict]:
    """One case on the reference and the engines (None: every engine that loads); one row per
    model, the reference first. Never raises for a failing case."""
    engines, loaded, rows = start_case(dc, engines, mutation)
    t0 = time.perf_counter()
    current = REFERENCE
    try:
        with Deadline(timeout, on_fire=deadline_notice()):
            try:
                rows[REFERENCE] = reference_row(dc)
            except CaseTimeout:
                raise
            except Exception as exc:  # noqa: BLE001 - the reference's failure is its error row
                rows[REFERENCE] = make_row(dc, REFERENCE, "error", message=one_line(exc))
            for name, eng in loaded.items():
                current = name
                rows[name] = engine_row(dc, name, eng)
    except CaseTimeout:
        rows.update(timed_out(dc, (REFERENCE, *engines), rows, timeout, current, t0))
    return [rows[name] for name in (REFERENCE, *engines)]


def run_derivatives_task(dc: DerivativesCase, engines=None, mutation: str | None = None,
                         timeout: float | None = DEFAULT_TIMEOUT) -> dict:
    """The Dask task of a derivatives case (picklable; never raises)."""
    return guarded_task(run_derivatives_case, dc, engines, mutation, timeout)


# -- the part -------------------------------------------------------------------------------------
class DerivativesSweep(SweepPart):
    """``--derivatives K`` random states and torques, ``--derivatives-case SEED`` one of them
    (no horizon: the sweep's ``--t-end`` does not apply)."""

    option = "derivatives"
    kinds = (KIND,)
    help = ("K random states and torques at which each model's derivatives of the rolling "
            "dynamics are checked (random robot), instead of the random cases unless -n is given")
    case_help = "run only the derivatives case of this seed (repeatable), serially"
    noun = "derivatives"

    def cases(self, n, seed, first_index=0, t_end=None):
        return make_derivatives_cases(n, seed, first_index)

    def case(self, case_seed, t_end=None):
        return make_derivatives_case(case_seed)

    def task(self):
        return run_derivatives_task

    def run_case(self, case, engines=None, *, mutation=None, timeout=DEFAULT_TIMEOUT):
        return run_derivatives_case(case, engines, mutation=mutation, timeout=timeout)

    def owns(self, item) -> bool:
        """A row, worst-case entry or case with the :data:`CASE_COLUMN` column set."""
        value = item.get(CASE_COLUMN) if isinstance(item, dict) else (
            isinstance(item, DerivativesCase) or None)
        return bool(value)

    def worst_fields(self, row: dict) -> dict:
        return {CASE_COLUMN: row[CASE_COLUMN]} if row.get(CASE_COLUMN) else {}

    def worst_text(self, entry: dict) -> tuple:
        case = entry["case"]
        if entry.get(CASE_COLUMN):
            case = f"{case} ({entry[CASE_COLUMN]})"
        return case, entry["failing"] or entry["message"] or "pass"


PART = DerivativesSweep()
