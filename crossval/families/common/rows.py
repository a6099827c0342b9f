"""The sweep's results table: one row per case x model (a closed-loop case: per model and check),
built from check results, worst first.

A case is anything with ``columns()`` (its flat columns: ``case``, ``seed``, ``t_end``, ``kind``
and its own); every row has those, then the model, status and the check quantities of
:data:`QUANTITIES` (NaN until a check fills one) and the distances of :data:`DISTANCES`.
"""

from __future__ import annotations

import math

#: Quantities every row carries a column for, in column order (a check added to the pipeline
#: adds its own columns after these).
QUANTITIES = ("trajectory_state", "contact_path", "orientation", "slip", "penetration",
              "energy_drift", "constraint_residual", "engine_warnings", "lift_off_time")
DISTANCES = ("path", "orientation", "pendulum", "state", "velocity")
STATUSES = ("error", "timeout", "fail", "pass", "skipped")  #: worst first


def one_line(exc: BaseException) -> str:
    """``Type: first line of the message`` (at most 300 characters)."""
    text = (str(exc).strip().splitlines() or [""])[0]
    return f"{type(exc).__name__}: {text}"[:300]


def make_row(case, engine: str, status: str, **extra) -> dict:
    """A row of the case's columns with every quantity NaN, then ``extra``."""
    row = {**case.columns(), "engine": engine, "status": status, "flag": "", "horizon": math.nan,
           "failing": "", "message": "", "worst_ratio": math.nan, "wall_s": math.nan}
    for q in QUANTITIES:
        row[q] = math.nan
        row[f"bound_{q}"] = math.nan
    for d in DISTANCES:
        row[f"d_{d}"] = math.nan
    row.update(extra)
    return row


def error_rows(case, engines, message: str, status: str = "error", **extra) -> list[dict]:
    """The same status and message for every model of a case."""
    return [make_row(case, name, status, message=message, **extra) for name in engines]


def ratio(value: float, bound: float) -> float:
    """value / bound; for a zero bound 0 when the value is 0 too, else inf; inf for a NaN value
    (a diverged check failed: it must sort first, not vanish from max())."""
    if math.isnan(value):
        return math.inf
    if bound > 0:
        return value / bound
    return 0.0 if value == 0 else math.inf


def fill_row(row: dict, results) -> dict:
    """Put check results into a row: values, bounds, pass/fail, worst value/bound."""
    ratios, failing = [], []
    for r in results:
        row[r.quantity] = r.value
        row[f"bound_{r.quantity}"] = r.bound
        ratios.append(ratio(r.value, r.bound))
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


def _status_rank(status: str) -> int:
    return STATUSES.index(status) if status in STATUSES else 0


def sort_rows(rows: list[dict]) -> list[dict]:
    """Worst first: errors, timeouts, failures, then by the largest value/bound ratio."""
    def key(r):
        ratio = r.get("worst_ratio", math.nan)
        ratio = -1.0 if ratio is None or not math.isfinite(ratio) else ratio
        return (_status_rank(r["status"]), -ratio, r["case"], r["engine"])
    return sorted(rows, key=key)
