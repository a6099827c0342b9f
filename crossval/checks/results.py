"""The one result type of every check (run, sweep, tests, report) and its formatter.

A :class:`CheckResult` names the quantity, the engine and where, with the measured value and
the bound and reason of its entry in :mod:`crossval.checks.tolerances` (the bound: the value
measured for that engine at its settings times a headroom), and the value's grade on the
oracle's tiers (:mod:`crossval.checks.grades`: the same tiers for every engine and for a user's
implementation; "n/a", with the reason, for a quantity without tier meaning), and, where the
quantity allows, its engine-independent relative criterion (path error over the reference's
path length, energy error over the motion's energy).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass, field

from crossval.checks.grades import check_grade, relative_criterion
from crossval.checks.tolerances import tolerance

#: Fraction of the bound above which a passing check is reported as "near".
NEAR_FRACTION = 0.5


@dataclass
class CheckResult:
    """One named check: value against bound (``value <= bound`` passes, unless ``expect_above``)."""

    area: str
    quantity: str
    engine: str
    where: str
    value: float
    bound: float
    reason: str = ""
    expect_above: bool = False  #: the check demands a disagreement (e.g. the paper's erratum)
    details: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        if not math.isfinite(self.value):
            return False
        return self.value > self.bound if self.expect_above else self.value <= self.bound

    @property
    def severity(self) -> str:
        """"pass", "near" (within a factor 2 of the bound) or "fail"."""
        if not self.passed:
            return "fail"
        if self.expect_above:
            return "near" if self.value < 2.0 * self.bound else "pass"
        return "near" if self.value > NEAR_FRACTION * self.bound else "pass"

    @property
    def message(self) -> str:
        rel = ">" if (self.value > self.bound) else "<="
        return (f"{self.quantity} {'ok' if self.passed else 'mismatch'} ({self.engine}, {self.where}): "
                f"{self.value:.2e} {rel} {self.bound:.0e}")

    @property
    def grade(self) -> str:
        """The tightest oracle tier the value meets ("exact", "tight_contact", "contact",
        "qualitative"), "none" above them all, or "n/a" (:attr:`grade_reason` says why)."""
        return check_grade(self.quantity, self.value, self.expect_above)[0]

    @property
    def grade_reason(self) -> str:
        """Why the check is graded "n/a" ("" when it is graded)."""
        return check_grade(self.quantity, self.value, self.expect_above)[1]

    @property
    def relative(self) -> dict | None:
        """The engine-independent criterion {"value", "of", "grade"}, or None
        (:func:`crossval.checks.grades.relative_criterion`)."""
        return relative_criterion(self.quantity, self.value, self.details)

    def as_dict(self) -> dict:
        d = asdict(self)
        d.update(passed=self.passed, severity=self.severity, message=self.message,
                 grade=self.grade, grade_reason=self.grade_reason, relative=self.relative)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> CheckResult:
        """The inverse of :meth:`as_dict` (derived keys dropped)."""
        keep = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in keep})


def make_result(area, quantity, engine, where, value, *, expect_above=False, details=None,
                tol_name=None, case="*") -> CheckResult:
    """A CheckResult whose bound and reason come from the tolerance table entry for
    (quantity, engine, case)."""
    tol = tolerance(tol_name or quantity, engine, case)
    return CheckResult(area=area, quantity=quantity, engine=engine, where=where, value=float(value),
                       bound=tol.bound, reason=tol.reason, expect_above=expect_above,
                       details=details or {})


def summarize(checks: list[CheckResult]) -> dict:
    """Per area: passed, failed, near; and overall."""
    areas: dict[str, dict[str, int]] = {}
    for c in checks:
        a = areas.setdefault(c.area, {"passed": 0, "failed": 0, "near": 0})
        a["passed" if c.passed else "failed"] += 1
        a["near"] += c.severity == "near"
    total = {"passed": sum(a["passed"] for a in areas.values()),
             "failed": sum(a["failed"] for a in areas.values()),
             "near": sum(a["near"] for a in areas.values())}
    return {"areas": areas, "total": total, "ok": total["failed"] == 0}
