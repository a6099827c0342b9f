"""The oracle's tiers and the grade of an error: one code for the oracle's graded verdicts
(:mod:`crossval.grading.tiers` re-exports it) and for every check of ``crossval run``.

A *bound* is a check's regression limit: the value measured for that engine at its settings
times a headroom, one row per check and engine in :mod:`crossval.checks.tolerances`. A *grade*
is the tightest of the oracle's tiers the value meets, the same tiers for every engine and for a
user's own implementation::

    exact          1e-7   (tolerance row oracle_tier_exact)
    tight_contact  1e-5   (oracle_tier_tight_contact)
    contact        1e-3   (oracle_tier_contact)
    qualitative    1e-1   (oracle_tier_qualitative)

A bound is inclusive (value <= bound holds it); NaN or infinity holds none ("none"). A check
whose quantity has no tier meaning (a count, a fact, a demanded disagreement, a controller's
goal or a time quantised by the sampling: :data:`UNGRADED`) is graded "n/a" with the reason.
"""

from __future__ import annotations

import math

import numpy as np

from crossval.checks.tolerances import TOLERANCES, Tolerance
from crossval.errors import ParameterError

#: Tier names, tightest first; bound of tier X: the table entry ``oracle_tier_X``.
TIERS = ("exact", "tight_contact", "contact", "qualitative")
#: The tier pass/fail is judged against unless the user chooses another.
DEFAULT_TIER = "exact"
#: The grade of a check whose quantity has no tier meaning (:data:`UNGRADED`).
NOT_GRADED = "n/a"
#: The grade of a value above every tier (or not finite).
NO_TIER = "none"

_COUNT = "a count (the bound is 0): any nonzero count fails, there is no degree of agreement"
#: Quantities graded "n/a", each with why the tiers do not apply to its value. Every other
#: quantity's value is an error against the reference or a closed form (length in R, angle in
#: rad, speed in R/s, or relative), 0 for a perfect model, and is graded.
UNGRADED = {
    "lint_problems": _COUNT,
    "stale_model_files": _COUNT,
    "engine_warnings": _COUNT,
    "mutations_missed": _COUNT,
    "closed_loop_completed": "a fact: the run reached its end (0) or stopped early",
    "closed_loop_tracking": "how well the controller reaches its own goal (R, rad/s), the same "
                            "for an exact model: a controller's quality, not an agreement error",
    "lift_off_time": "a time difference (s) quantised by the sample spacing (6-10 ms): a tier "
                     "would grade the sampling, not the model",
}
#: The reason of a check that demands a value above its bound (``expect_above``).
DISAGREEMENT = "a disagreement demanded: the larger the value, the clearer the pass"


def tier_name(tier: str | None) -> str:
    """``tier`` checked against :data:`TIERS` (None: :data:`DEFAULT_TIER`); ParameterError
    (one line) naming the tiers otherwise."""
    if tier is None:
        return DEFAULT_TIER
    if tier not in TIERS:
        raise ParameterError(f"tier {tier!r}: expected one of {', '.join(TIERS)}")
    return tier


def tier_tolerance(tier: str | None) -> Tolerance:
    """The table entry of a tier (``oracle_tier_<name>``)."""
    return TOLERANCES[(f"oracle_tier_{tier_name(tier)}", "*", "*")]


def tier_bounds() -> dict[str, float]:
    return {n: tier_tolerance(n).bound for n in TIERS}


def tier_horizons(t, err) -> dict:
    """{tier: {"bound", "held_until_s", "left_at_s", "whole_horizon"}} of a per-sample error
    ``err`` (n,) at times ``t`` (n,), s. A bound is inclusive (err <= bound holds it); NaN or
    infinity never holds."""
    t = np.asarray(t, dtype=float)
    err = np.where(np.isfinite(err), np.asarray(err, dtype=float), np.inf)
    out = {}
    for name in TIERS:
        b = tier_tolerance(name).bound
        above = np.flatnonzero(err > b)
        if above.size == 0:
            out[name] = {"bound": b, "held_until_s": float(t[-1]), "left_at_s": None,
                         "whole_horizon": True}
        else:
            k = int(above[0])
            out[name] = {"bound": b, "held_until_s": float(t[k - 1]) if k > 0 else 0.0,
                         "left_at_s": float(t[k]), "whole_horizon": False}
    return out


def grade_of(tiers: dict) -> str:
    """The tightest tier held over the whole horizon, or "none"."""
    return next((n for n in TIERS if tiers[n]["whole_horizon"]), NO_TIER)


def grade_value(value) -> str:
    """The grade of one error value: :func:`grade_of` the tiers of a one-sample error (the
    tightest tier whose bound the value meets; "none" above them all, NaN or infinite)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    return grade_of(tier_horizons([0.0], [v]))


def check_grade(quantity: str, value, expect_above: bool = False) -> tuple[str, str]:
    """(grade, reason) of a check: :func:`grade_value` of its value, reason ""; or ("n/a", why)
    for a quantity of :data:`UNGRADED` or a check that demands a value above its bound."""
    if expect_above:
        return NOT_GRADED, DISAGREEMENT
    if quantity in UNGRADED:
        return NOT_GRADED, UNGRADED[quantity]
    return grade_value(value), ""


# -- the engine-independent relative criteria ------------------------------------------------------
#: Quantities with a relative criterion and what it divides by (:func:`relative_criterion`).
RELATIVE_OF = {
    "contact_path": "path error / the reference's path length over the checked window",
    "trajectory_state": "path error / the reference's path length over the checked window",
    "energy_drift": "max |E - E0 - W| / (the initial kinetic energy + the largest |W|)",
}


def relative_scales(traj, ref, params, until: int | None = None) -> dict:
    """The scales of one engine's relative criteria over samples [0, until) of its trajectory
    ``traj`` against the reference ``ref`` (:class:`crossval.foundations.trajectory.Trajectory`,
    same grid): ``reference_path_length``, the length of the reference's contact-point path
    (polyline over the samples, length); ``motion_energy``, the reference's initial kinetic
    energy plus its largest |applied work| (J: free of the zero of potential energy, which each
    model puts elsewhere); ``energy_scale``, what ``energy_drift`` divides by
    (:func:`crossval.checks.metrics.energy_scale` of ``traj``)."""
    from crossval import lagrangian
    from crossval.checks.metrics import energy_scale

    sl = slice(0, until)
    x, y = ref.q[sl, 3], ref.q[sl, 4]
    K0 = lagrangian.kinetic_energy(ref.q[0], ref.qd[0], params)
    return {"reference_path_length": float(np.sum(np.hypot(np.diff(x), np.diff(y)))),
            "motion_energy": float(K0 + np.max(np.abs(ref.work[sl]))),
            "energy_scale": float(energy_scale(params, traj))}


def relative_criterion(quantity: str, value, details: dict) -> dict | None:
    """The check's engine-independent criterion, {"value", "of", "grade"} (``grade``: its
    :func:`grade_value`), from the scales of :func:`relative_scales` in its ``details``; None for
    a quantity without one (:data:`RELATIVE_OF`) or a check without the scales."""
    if quantity not in RELATIVE_OF:
        return None
    if quantity == "energy_drift":
        scale, top = details.get("motion_energy"), details.get("energy_scale")
        num = None if top is None else float(value) * top
    else:
        scale, num = details.get("reference_path_length"), (details.get("distances") or {}).get(
            "path")
    if scale is None or num is None or not scale > 0:
        return None
    rel = float(num) / scale
    return {"value": rel, "of": RELATIVE_OF[quantity], "grade": grade_value(rel)}
