"""The one tolerance table: every bound a test or a report compares against, with its reason.

Look bounds up with :func:`tolerance`; tests and reports read the same entries, so a bound is
never loosened in one place only. Exact arithmetic (same formulas, different code) gets bounds
near 1e-12; approximate physics gets bounds tied to its stated settings.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerance:
    """A bound on one quantity for one engine ("*" = any), with why it is that size."""

    quantity: str
    engine: str
    bound: float
    reason: str


_ENTRIES = [
    Tolerance("model_parity", "*", 1e-12,
              "exact: mass, CoM, inertia, axes and bob positions are sums and products of the "
              "same doubles; measured <= 1.3e-15 on all three engines"),
    Tolerance("conventions_roundtrip", "*", 1e-12,
              "exact: Euler/quaternion/velocity maps and their inverses; a few ulps per step"),
    Tolerance("conventions_finite_difference", "*", 1e-7,
              "central differences with h = 1e-6 on smooth maps: truncation error O(h^2) ~ 1e-12 "
              "times curvature, rounding ~1e-16/h = 1e-10; 1e-7 leaves margin, still catches any "
              "wrong term (errors of order 1)"),
    Tolerance("mass_matrix", "*", 1e-12,
              "exact: M(q) relative Frobenius distance between engines after the velocity maps, "
              "same bob inertia in every file; measured ~1e-15"),
    Tolerance("bias", "*", 1e-12,
              "exact: V + G relative to |V + G| + |G| scale; measured ~1e-15"),
    Tolerance("gravity", "*", 1e-12, "exact: G relative; measured ~1e-15"),
]

TOLERANCES: dict[tuple[str, str], Tolerance] = {(t.quantity, t.engine): t for t in _ENTRIES}


def tolerance(quantity: str, engine: str = "*") -> Tolerance:
    """The entry for (quantity, engine), falling back to (quantity, "*"); KeyError if none."""
    for key in ((quantity, engine), (quantity, "*")):
        if key in TOLERANCES:
            return TOLERANCES[key]
    raise KeyError(f"no tolerance for quantity {quantity!r}, engine {engine!r}")


def bound(quantity: str, engine: str = "*") -> float:
    """Shorthand for ``tolerance(quantity, engine).bound``."""
    return tolerance(quantity, engine).bound
