"""The oracle's bounds: its entries of the project's one tolerance table (crossval/checks/tolerances.py)."""

from __future__ import annotations

from crossval.checks.tolerances import TOLERANCES, Tolerance

#: This module's entries of the project's one tolerance table (crossval/checks/tolerances.py).
ORACLE_TOLERANCES = [t for t in TOLERANCES.values() if t.quantity.startswith("oracle_")]


def tolerance(name: str) -> Tolerance:
    """The entry called ``name`` (any engine, any case)."""
    return TOLERANCES[(name, "*", "*")]


def bound(name: str) -> float:
    return tolerance(name).bound
