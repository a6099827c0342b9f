"""One named check of the oracle (:class:`OracleCheck`) and the one-line text of a failure
that raised: what every check family's oracle part returns (its ``run`` and its file checks;
:mod:`crossval.families.base`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from crossval.grading import tiers as grading


@dataclass
class OracleCheck:
    """One named check: status "pass", "fail" or "skip"."""

    name: str
    status: str
    value: float = math.nan
    tolerance: float = math.nan
    tolerance_name: str = ""
    quantity: str = ""
    where: str = ""
    diagnosis: str = ""
    note: str = ""
    seconds: float = 0.0
    details: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return self.status == "pass"

    @property
    def message(self) -> str:
        """One line: status, name, worst error against tolerance, quantity and where."""
        if self.status == "skip":
            return f"SKIP {self.name}: {self.note}"
        rel = "<=" if self.value <= self.tolerance else ">"
        s = (f"{self.status.upper()} {self.name}: {self.quantity} error {self.value:.3g} {rel} "
             f"{self.tolerance:.0e} ({self.tolerance_name}) at {self.where}")
        if self.details.get("profile"):
            s += "; " + grading.summary(self.details["profile"])
        if self.note:
            s += f"; {self.note}"
        if self.diagnosis:
            s += f"; likely cause: {self.diagnosis}"
        return s

    def as_dict(self) -> dict:
        d = asdict(self)
        d["message"] = self.message
        return d


def _failure_text(exc: BaseException) -> str:
    first = (str(exc).strip().splitlines() or [""])[0]
    return f"{type(exc).__name__}: {first}"[:300]
