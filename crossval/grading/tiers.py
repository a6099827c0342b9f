"""Graded trajectory verdicts: an accuracy profile for each ``trajectory:<scenario>`` check.

A bare pass/fail at one bound says little about a simulator that is exact for 1.5 s and then
drifts, or about a compliant-contact engine that is right to 1e-3 but not to 1e-7. Every
trajectory check therefore carries a *profile* (``OracleCheck.details["profile"]``):

* the error over time per group of states (``path``: contact path |(x, y) - ref|, R;
  ``orientation``: geodesic angle between the shell rotations, rad; ``pendulum``: largest
  pendulum-angle error, rad, angles modulo 2 pi; ``rates``: largest |qd - qd_ref| when the
  submission gives rates, rad/s and R/s: reported, never graded); the graded *state error* is the
  per-sample max of path, orientation and pendulum, the quantity the check has always compared;
* the :data:`TIERS`, tightest first, with their bounds in the one tolerance table
  (``oracle_tier_<name>`` in crossval/checks/tolerances.py; the tiers, :func:`tier_horizons`,
  :func:`grade_of` and :func:`grade_value` are :mod:`crossval.checks.grades`', the one code
  every check of ``crossval run`` is graded by too)::

      exact          1e-7   exact models (the suite's Pinocchio: <= 1.7e-9 over 5 s)
      tight_contact  1e-5   very stiff soft contact (MuJoCo, elliptic cone: <= 8.8e-6)
      contact        1e-3   first-order compliant contact (Drake TAMSI: 8.1e-4, paper_free)
      qualitative    1e-1   same motion, visibly (Drake, PyBullet with torques: <= 5e-2)

  and for each the time it was held until (``held_until_s``: the last sample before the first
  sample above the bound; the whole checked horizon when none is above, ``whole_horizon`` true;
  0 with ``left_at_s`` 0 when the first sample is already above);
* the ``grade``: the tightest tier held over the whole checked horizon, or ``"none"``;
* ``first_divergence_s``: the first sample above the *chosen* tier (None if none);
* ``slip``: the submission's own contact-point slip speed |A(q) qd| (R/s; qd from the
  submission, or by second-order finite differences of q on its own time grid when it gives
  none) against the reference's zero slip, relative to the largest rolling speed |(xd, yd)|;
  with finite differences the same differences of the reference's q give the floor that
  differencing alone produces (``reference_fd_speed``);
* ``lift_off``: the submission's lift-off time from its ``normal_force`` (first N < 0, or
  N = 0 after contact) or ``height`` (centre above R (1 + 1e-5)) column when the file has one
  (:func:`lift_off_profile`), against the reference's (the same rule); otherwise
  the reference's lift-off time only (``source: "reference"``): the check horizon ends before
  it (normal force rule, :mod:`crossval.grading.reference`);
* ``series``: a compact time series for figures (at most :data:`SERIES_POINTS` points: the
  maximum of each group over consecutive bins of samples, at the bin's last time).

Pass/fail is against one tier the user chooses (``tier=`` on :func:`crossval.oracle.check`,
``run_check``, ``check_trajectory_file``; ``--tier NAME`` on ``crossval check``;
``--crossval-tier`` in the pytest plugin). The default is :data:`DEFAULT_TIER`, ``"exact"``:
the oracle is for *exact* implementations of the paper's model, and the README promises those
agree with the reference to ~1e-7 - 1e-9 (the suite's Pinocchio: 1.7e-9 over 5 s; a fixed-step
RK4 at dt 1e-3 already measures ~1.7e-7). The former single bound (``oracle_trajectory``,
1e-4) sat between tiers: loose enough to admit MuJoCo's soft contact, but 1000 x above what an
exact model achieves, so a subtle modelling error of 1e-5 passed. Soft-contact engines now
choose their tier explicitly (the MuJoCo adapter passes at ``tight_contact``; Drake's and
PyBullet's first-order contacts at ``contact`` or ``qualitative``), and every check shows all
four horizons whatever the chosen tier.
"""

from __future__ import annotations

import json
import math

import numpy as np

from crossval import lagrangian
from crossval.checks.grades import (  # noqa: F401 - the tiers' one code, shared with every check
    DEFAULT_TIER,
    TIERS,
    grade_of,
    grade_value,
    tier_bounds,
    tier_horizons,
    tier_name,
    tier_tolerance,
)
from crossval.foundations.jsonio import jsonable
from crossval.foundations.params import PAPER
from crossval.foundations.trajectory import LIFT_OFF_HEIGHT, lift_off_by_force, lift_off_by_height
from crossval.grading import reference as ref

#: Largest number of points of ``profile["series"]``.
SERIES_POINTS = 500
#: State groups compared (graded) and reported.
GROUPS = ("path", "orientation", "pendulum")


def summary(profile: dict) -> str:
    """One line: "grade contact (exact until 0.12 s, tight_contact until 1.5 s, contact whole
    5 s); checked 0-5 s", then, when the submission's columns give its lift-off, "; lift-off
    0.45 s by its height column (first height > R (1 + 1e-05)), reference 0.44 s"; tiers looser
    than the grade are implied and not listed."""
    parts = []
    for name in TIERS:
        h = profile["tiers"][name]
        if h["whole_horizon"]:
            parts.append(f"{name} whole {profile['horizon_s']:.4g} s")
            break
        if h["left_at_s"] == 0.0:
            parts.append(f"{name} never")
        else:
            parts.append(f"{name} until {h['held_until_s']:.4g} s")
    text = f"grade {profile['grade']} ({', '.join(parts)}); checked 0-{profile['horizon_s']:.4g} s"
    lift = profile.get("lift_off") or {}
    if lift.get("source", "reference") != "reference":
        sub, ref = lift["submission_s"], lift["reference_s"]
        text += ("; lift-off " + ("none" if sub is None else f"{sub:.4g} s") + " by its "
                 + lift["source"] + " (" + lift["rule"] + "), reference "
                 + ("none" if ref is None else f"{ref:.4g} s"))
    return text


# -- slip and lift-off -------------------------------------------------------------------------
def finite_difference_rates(t, Q) -> np.ndarray:
    """qd (n, 9) by second-order finite differences of q on the (possibly non-uniform) grid t
    (angles unwrapped first)."""
    Q = np.array(Q, dtype=float)
    ai = list(ref.ANGLE_INDEX)
    Q[:, ai] = np.unwrap(Q[:, ai], axis=0)
    if len(t) < 3:
        return np.gradient(Q, np.asarray(t, dtype=float), axis=0)
    return np.gradient(Q, np.asarray(t, dtype=float), axis=0, edge_order=2)


def slip_speeds(Q, QD, params=PAPER) -> np.ndarray:
    """|A(q) qd| (n,): the contact point's velocity on the ground (R/s)."""
    return np.array([float(np.linalg.norm(lagrangian.constraint_matrix(q, params) @ qd))
                     for q, qd in zip(Q, QD)])


def slip_profile(t, Q, QD, Qref, params=PAPER) -> dict:
    """The submission's slip (from its q and qd, or finite differences of q) against the
    reference's zero slip, relative to the largest rolling speed |(xd, yd)|."""
    source = "rates given" if QD is not None else "finite differences of q"
    fd = QD is None
    if fd:
        QD = finite_difference_rates(t, Q)
    with np.errstate(invalid="ignore", over="ignore"):
        s = slip_speeds(Q, QD, params)
    s = np.where(np.isfinite(s), s, np.inf)
    rolling = float(np.max(np.hypot(QD[:, 3], QD[:, 4]))) if len(QD) else 0.0
    k = int(np.argmax(s))
    out = {"qd_source": source, "max_speed": float(s[k]), "at_s": float(t[k]),
           "rolling_speed": rolling,
           "relative": float(s[k] / rolling) if rolling > 0 else (0.0 if s[k] == 0 else math.inf),
           "reference_speed": 0.0}
    if fd:
        out["reference_fd_speed"] = float(np.max(slip_speeds(
            Qref, finite_difference_rates(t, Qref), params)))
    return out


def lift_off_profile(reference_s, horizon_s: float, columns: dict | None = None,
                     params=PAPER) -> dict:
    """Lift-off agreement. ``columns``: the submission's {"t", "normal_force" | "height"}
    (all its rows, not only the checked ones); without them the reference's time only.

    The submission's lift-off is read from its normal force when that column has contact in it
    (some N != 0): the first N < 0, or N = 0 after contact (a bilateral model's N goes negative,
    a one-sided contact clamps it at 0; :func:`crossval.foundations.trajectory.
    lift_off_by_force`); else from its height, the first centre height above R (1 + 1e-5)
    (:func:`~crossval.foundations.trajectory.lift_off_by_height`): the rules of the built-in
    models' ``capabilities.lift_off_by``. ``rule`` says which was used; a normal-force column
    with no N > 0 is named in ``ignored``."""
    out = {"reference_s": None if reference_s is None else float(reference_s),
           "source": "reference", "submission_s": None, "difference_s": None}
    columns = columns or {}
    t = columns.get("t")
    for col in ("normal_force", "height"):
        if t is None or col not in columns:
            continue
        v = np.asarray(columns[col], dtype=float)
        if col == "normal_force" and not np.any((v > 0.0) | (v < 0.0)):
            out["ignored"] = "normal_force column: nothing but zeros (no contact in it)"
            continue
        out["source"] = f"{col} column"
        if col == "normal_force":
            out["rule"] = "first N < 0, or N = 0 after contact"
            out["submission_s"] = lift_off_by_force(t, v)
        else:
            out["rule"] = f"first height > R (1 + {LIFT_OFF_HEIGHT:g})"
            out["submission_s"] = lift_off_by_height(t, v, params.R)
        if out["submission_s"] is not None and reference_s is not None:
            out["difference_s"] = out["submission_s"] - float(reference_s)
        break
    if out["source"] == "reference":
        missing = ("no normal_force column with contact in it (only zeros) and no height column"
                   if "ignored" in out else "no normal_force or height column")
        out["note"] = f"{missing}: the reference's lift-off time only; " + (
            "the reference stays on the ground over its horizon" if reference_s is None else
            f"the check horizon (0-{horizon_s:.4g} s) ends before it, where the reference's "
            "normal force falls below 0.1 weight")
    return out


# -- the profile --------------------------------------------------------------------------------
def compact_series(t, groups: dict, max_points: int = SERIES_POINTS) -> dict:
    """{"t": [...], group: [...]}: the maximum of each group over <= max_points consecutive
    bins of samples, at each bin's last time (an upper envelope: no peak is lost)."""
    n = len(t)
    edges = np.unique(np.linspace(0, n, min(n, max_points) + 1).round().astype(int))
    out = {"t": [float(t[e - 1]) for e in edges[1:]]}
    for name, v in groups.items():
        v = np.where(np.isfinite(v), v, np.inf)
        out[name] = [_finite(float(np.max(v[a:b]))) for a, b in zip(edges[:-1], edges[1:])]
    return out


def profile(t, errors: dict, *, tier: str | None = None, Q=None, QD=None, Qref=None,
            QDref=None, lift_off_reference_s=None, lift_off_columns: dict | None = None,
            params=PAPER) -> dict:
    """The accuracy profile (module docstring) of one trajectory check.

    Args:
        t: (n,) checked sample times, s.
        errors: :func:`crossval.families.scenarios.oracle.trajectory_errors` of the n samples.
        tier: the chosen tier (None: :data:`DEFAULT_TIER`).
        Q, QD, Qref, QDref: (n, 9) submission and reference q (rad, R) and qd (or None).
    """
    tier = tier_name(tier)
    t = np.asarray(t, dtype=float)
    state = np.where(np.isfinite(errors["per_sample"]), errors["per_sample"], np.inf)
    groups = {g: np.asarray(errors[g], dtype=float) for g in GROUPS}
    if QD is not None and QDref is not None:
        groups["rates"] = np.max(np.abs(np.asarray(QD, dtype=float) - QDref), axis=1)
    tiers = tier_horizons(t, state)
    above = np.flatnonzero(state > tiers[tier]["bound"])
    out = {"tiers": tiers, "grade": grade_of(tiers), "tier": tier,
           "bound": tiers[tier]["bound"], "horizon_s": float(t[-1]), "n_samples": len(t),
           "first_divergence_s": float(t[above[0]]) if above.size else None,
           "groups": {g: _finite(float(np.max(np.where(np.isfinite(v), v, np.inf))))
                      for g, v in groups.items()},
           "graded": "max of path, orientation and pendulum per sample (rates reported only)"}
    if Q is not None and Qref is not None:
        try:
            out["slip"] = slip_profile(t, np.asarray(Q, dtype=float), None if QD is None else
                                       np.asarray(QD, dtype=float), Qref, params)
        except Exception as exc:  # a non-finite submission: no slip to speak of
            out["slip"] = {"error": f"{type(exc).__name__}: {exc}"[:200]}
    out["lift_off"] = lift_off_profile(lift_off_reference_s, float(t[-1]), lift_off_columns,
                                       params)
    out["series"] = compact_series(t, {"state": state, **groups})
    return out


def reference_at(scenario: str, t, params=PAPER):
    """The reference at the times t (s, increasing from 0): the exact Lagrangian integrated by
    DOP853 at rtol 1e-12 and evaluated at t itself (``t_eval``), not interpolated."""
    t = np.asarray(t, dtype=float)
    return lagrangian.simulate(scenario, t_end=float(t[-1]), t_eval=t, params=params)


# -- JSON ---------------------------------------------------------------------------------------
def _finite(x):
    return x if isinstance(x, float) and math.isfinite(x) else (None if isinstance(x, float)
                                                                else x)


def check_as_dict(c) -> dict:
    """An OracleCheck as a plain dict with the profile's headline fields on top: tier, grade,
    tiers (per-tier horizons), horizon_s (None for checks without a profile)."""
    d = c.as_dict()
    p = c.details.get("profile") or {}
    d["tier"] = p.get("tier")
    d["grade"] = p.get("grade")
    d["tiers"] = p.get("tiers")
    d["horizon_s"] = p.get("horizon_s")
    return jsonable(d)


def report_as_dict(report) -> dict:
    n = {s: sum(c.status == s for c in report.checks) for s in ("pass", "fail", "skip")}
    return {"implementation": report.implementation, "quick": report.quick,
            "passed": report.passed, "counts": n,
            "checks": [check_as_dict(c) for c in report.checks]}


def reports_json(reports) -> str:
    """The reports of one ``crossval check`` run as one JSON document, by the project's one
    JSON policy (:func:`crossval.foundations.jsonio.jsonable`: a non-finite number is written as
    "inf", "-inf" or "nan", never as null, which would hide a failure)."""
    doc = {"format": "crossval-oracle-report", "data_version": ref.DATA_VERSION,
           "passed": all(r.passed for r in reports),
           "reports": [report_as_dict(r) for r in reports]}
    return json.dumps(doc, allow_nan=False)
