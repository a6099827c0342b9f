"""The known answers family's oracle part: ``known:<case>`` checks hold an implementation a
user brings to the closed forms of :mod:`crossval.known.cases`, physics rather than the
reference.

An implementation takes part by offering the optional method::

    simulate_locked(q0, qd0, t, gravity) -> (len(t), 18)

the robot with its four pendulums held at ``q0[5:]`` relative to the shell (one rigid body),
from the paper-coordinate state (q0, qd0) (qd0[5:] = 0), at the times ``t`` (s, uniform from
0), under the world gravity vector ``gravity`` (length / s^2; None: (0, 0, -g)), returning q
and qd side by side. ``kind`` ("exact", the default, or "contact") and, for contact models,
``friction`` (the Coulomb coefficient) are optional attributes: the ``sliding`` case applies to
contact models only.

Each check measures the case's quantity (a frequency, an acceleration, a drift of the
integrals, ...) as for the suite's own models, and its *relative* error to the formula is graded
on the trajectory tiers (:mod:`crossval.grading.tiers`: exact 1e-7, tight_contact 1e-5,
contact 1e-3, qualitative 1e-1); pass/fail is at the chosen tier.
"""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np

from crossval.families.base import OraclePart
from crossval.foundations.conventions import euler_rates_to_world_omega_matrix
from crossval.foundations.params import PAPER, RobotParams
from crossval.grading import tiers as grading
from crossval.grading.verdict import OracleCheck, _failure_text
from crossval.known import cases

#: The oracle's known-answer check names.
KNOWN_CHECKS = tuple(f"known:{c}" for c in cases.CASES)


def _slip(q: np.ndarray, qd: np.ndarray, R: float) -> np.ndarray:
    """|(xd - R W_omega_y, yd + R W_omega_x)| per sample (paper Eq. 28-29)."""
    W = np.array([euler_rates_to_world_omega_matrix(a[0], a[1]) @ r
                  for a, r in zip(q[:, :3], qd[:, :3], strict=True)])
    return np.hypot(qd[:, 3] - R * W[:, 1], qd[:, 4] + R * W[:, 0])


def run_known_check(impl, case: str, quick: bool = False, *, tier: str | None = None,
                    params: RobotParams = PAPER):
    """One ``known:<case>`` check of ``impl`` (module docstring); ``quick``: only
    :data:`crossval.known.cases.QUICK_CASES` run, the others are skipped (never passed)."""
    name = f"known:{case}"
    tol = grading.tier_tolerance(tier)
    if not callable(getattr(impl, "simulate_locked", None)):
        return OracleCheck(name, "skip", note="the implementation has no simulate_locked()")
    if quick and case not in cases.QUICK_CASES:
        return OracleCheck(name, "skip", note="not run with quick (the full check runs it)")
    kind = getattr(impl, "kind", "exact")
    if not cases.applies(case, kind):
        return OracleCheck(name, "skip", note=f"applies to contact models only ({name} of an "
                           f"{kind} model: the exact model always rolls)")
    t0 = time.perf_counter()
    s = cases.setup(case, params, kind, getattr(impl, "friction", None))
    t = np.linspace(0.0, s.t_end, s.n_samples)
    trajs = []
    try:
        for q0, qd0 in s.runs:
            out = np.asarray(impl.simulate_locked(q0.copy(), qd0.copy(), t.copy(), s.gravity),
                             dtype=float)
            if out.shape != (len(t), 18):
                raise ValueError(f"simulate_locked returned shape {out.shape}, expected "
                                 f"({len(t)}, 18)")
            if not np.all(np.isfinite(out)):
                r = int(np.argwhere(~np.isfinite(out))[0][0])
                raise ValueError(f"simulate_locked returned NaN or infinity at t = {t[r]:.4g} s")
            trajs.append(SimpleNamespace(t=t, q=out[:, :9], qd=out[:, 9:], height=None,
                                         constraint_residual=_slip(out[:, :9], out[:, 9:],
                                                                   params.R)))
    except Exception as exc:
        return OracleCheck(name, "fail", math.inf, tol.bound, tol.quantity, "simulate_locked",
                           f"{case}, 0-{s.t_end:.4g} s", note=f"simulate_locked raised "
                           f"{_failure_text(exc)}", seconds=time.perf_counter() - t0)
    measured, err = cases.measure(s, trajs, params)
    grade = grading.grade_value(err)
    status = "pass" if err <= tol.bound else "fail"
    return OracleCheck(name, status, float(err), tol.bound, tol.quantity,
                       "relative error to the formula", f"{case}, 0-{s.t_end:.4g} s",
                       note=f"{s.formula}; grade {grade}",
                       seconds=time.perf_counter() - t0,
                       details={"expected": s.expected, "measured": measured,
                                "formula": s.formula, "grade": grade})


class KnownOracle(OraclePart):
    """``known:<case>`` for every case of :mod:`crossval.known.cases`; ``check(impl,
    known=False)`` leaves them out."""

    option = "known"

    def names(self, scenarios=None) -> list[str]:
        return list(KNOWN_CHECKS)

    def required(self, name: str) -> tuple[str, ...]:
        return ("simulate_locked",)

    def run(self, impl, name: str, quick: bool = False, *, tier: str | None = None,
            params: RobotParams = PAPER, **kw) -> OracleCheck:
        return run_known_check(impl, name.split(":", 1)[1], quick, tier=tier, params=params)


PART = KnownOracle()
