"""Findings: where the paper is not reproduced or is wrong, each with its evidence.

Each registered check family with a findings part (:mod:`crossval.families.registry`, in
family order) reads its own from the run's results (``FindingsPart.collect``); every figure
quoted comes from the results or is computed from the Lagrangian, never typed in by hand.
"""

from __future__ import annotations

from crossval.families import registry


def collect(results: dict) -> list[dict]:
    """Every family's findings for these results ({"id", "title", "verdict", "evidence",
    "figures"} each), in family order."""
    return [f for fam in registry.with_part("findings") for f in fam.findings.collect(results)]
