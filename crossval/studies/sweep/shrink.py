"""Shrinking a failing case to a minimal one, printed as a ready-to-paste pytest test."""

from __future__ import annotations

import dataclasses

from crossval.foundations.params import PAPER
from crossval.studies.sweep.cases import Case
from crossval.studies.sweep.deadline import DEFAULT_TIMEOUT
from crossval.studies.sweep.runner import run_case

#: Shortest horizon :func:`shrink` tries (s).
SHRINK_MIN_T_END = 1.0 / 64.0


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
        f"    from crossval.studies.sweep import Case, run_case\n\n"
        f"    case = Case(\n        {fields})\n"
        f"    rows = run_case(case, ({engine!r},){mut})\n"
        f"    row = next(r for r in rows if r['engine'] == {engine!r})\n"
        f"    assert row['status'] == 'pass', (row['failing'], row['message'])\n"
    )
