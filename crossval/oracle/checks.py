"""Checking an implementation in Python: the :class:`Implementation` protocol, :func:`check`
and the :class:`Report`.

A report is a list of small named checks, those every registered check family's oracle part
offers (:mod:`crossval.families.registry`, in family order; :func:`check_names`): the matrix
checks, ``trajectory:<scenario>`` for every named scenario, ``known:<case>`` for every known
answer, and those of installed families. Each gives pass / fail / skip, the worst error, where
it occurred, the tolerance and, for a failure whose pattern is recognised, a likely cause
(:mod:`crossval.grading.diagnose`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from crossval.families import registry
from crossval.families.base import OraclePart
from crossval.foundations.params import PAPER, RobotParams
from crossval.grading import reference as ref
from crossval.grading import tiers as grading
from crossval.grading.reference import DATA_VERSION
from crossval.grading.verdict import OracleCheck

__all__ = ["DATA_VERSION", "Implementation", "OracleCheck", "Report", "check", "check_names",
           "format_report", "missing_methods", "run_check"]


@runtime_checkable
class Implementation(Protocol):
    """A model of the four-pendulum robot (the paper preset: R = M = 1, m = 0.25, g = 9.81, or
    the robot passed to :func:`check` as ``params``) in the paper's coordinates.

    ``q = [phi, theta, psi, x, y, a1, a2, a3, a4]``: z-x'-z'' Euler angles of the shell
    (W_R_B = Rz(phi) Rx(theta) Rz(psi), rad), the shell centre's ground position (the robot's
    length unit: shell radii for the paper preset, metres for an SI parameter file) and the
    four pendulum angles relative to the shell (rad); ``qd = dq/dt``.
    World frame: z up, gravity -z. Equations of motion ``M qdd + V + G = A^T lambda + F``.

    Required: :meth:`mass_matrix`, :meth:`bias`, :meth:`gravity`. Optional (checked with
    ``hasattr``; a missing one is reported as skipped): ``energy(q, qd) -> float`` (K + U, any
    zero of potential energy), ``constraint_matrix(q) -> (2, 9)`` (rows spanning the no-slip
    constraint A qd = 0, any row combination), ``simulate(scenario, t) -> (len(t), 9)`` (q at
    the times t, s, of the named scenario of :mod:`crossval.foundations.scenarios`: its q0, qd0 and constant
    torques tau; (len(t), 18) with qd appended is also accepted).
    """

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), (9, 9), symmetric positive definite (mass, mass R, mass R^2 units)."""

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """V(q, qd) + G(q), (9,): Coriolis/centripetal plus gravity generalized forces."""

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) = dU/dq, (9,)."""


@dataclass
class Report:
    implementation: str
    checks: list[OracleCheck]
    quick: bool = False
    robot: str = "paper"  #: the name of the robot checked against (RobotParams.name)

    @property
    def passed(self) -> bool:
        return all(c.status != "fail" for c in self.checks)

    @property
    def failed(self) -> list[OracleCheck]:
        return [c for c in self.checks if c.status == "fail"]

    def __getitem__(self, name: str) -> OracleCheck:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def __str__(self) -> str:
        return format_report(self)


def _parts() -> list[OraclePart]:
    """The oracle parts of the registered families, in family order."""
    return [fam.oracle for fam in registry.with_part("oracle")]


def _switched_on(switches: dict) -> list[OraclePart]:
    """The oracle parts whose checks ``switches`` ({option: bool}, e.g. ``known=False``) leave
    in; TypeError for a keyword no family's part has."""
    parts = _parts()
    options = [p.option for p in parts if p.option]
    unknown = [k for k in switches if k not in options]
    if unknown:
        raise TypeError(f"unexpected keyword argument {unknown[0]!r} (the families' switches: "
                        f"{', '.join(options) or 'none'})")
    return [p for p in parts if p.option is None or switches.get(p.option, True)]


def check_names(scenarios=None, **switches: bool) -> list[str]:
    """Every registered family's oracle checks, in family order; ``scenarios`` narrows the
    trajectory checks (``trajectory:<scenario>``); ``<option>=False`` leaves out the checks of
    the family whose oracle part has that option (``known=False``: no ``known:<case>``)."""
    return [n for p in _switched_on(switches) for n in p.names(scenarios)]


def missing_methods(impl) -> list[str]:
    """The mandatory methods (every family's ``OraclePart.mandatory``) ``impl`` lacks."""
    out = []
    for p in _parts():
        out += [m for m in p.mandatory if m not in out and not callable(getattr(impl, m, None))]
    return out


def run_check(impl, name: str, quick: bool = False, *, tier: str | None = None,
              params: RobotParams = PAPER) -> OracleCheck:
    """One named check (see :func:`check_names`); ``tier``: the pass/fail tier of trajectory
    checks (:mod:`crossval.grading.tiers`; None: its DEFAULT_TIER, "exact"); ``params``: the
    robot the implementation models."""
    for p in _parts():
        if p.offers(name):
            return p.run(impl, name, quick, tier=tier, params=params)
    raise KeyError(f"unknown oracle check {name!r}; known: {', '.join(check_names())}")


def check(impl, *, quick: bool = False, scenarios=None, tier: str | None = None,
          params: RobotParams | None = None, **switches: bool) -> Report:
    """Every check of an :class:`Implementation`; ``quick``: 10 configurations, trajectories
    over at most 0.5 s; ``tier``: the trajectories' pass/fail tier (None: "exact"; every
    trajectory check reports its grade and per-tier horizons whatever the tier); ``params``:
    the robot it models (a RobotParams, e.g. ``load_params("my_robot.toml")``; None: the paper
    preset); ``<option>=False``: without one family's checks (``known=False``: without the
    known-answer checks ``known:<case>``, which an implementation without ``simulate_locked``
    skips). Required methods missing: a TypeError naming them."""
    params = PAPER if params is None else params
    parts = _switched_on(switches)
    missing = missing_methods(impl)
    if missing:
        raise TypeError(f"{type(impl).__name__} is not a crossval.oracle.Implementation: "
                        f"missing {', '.join(missing)}")
    grading.tier_name(tier)  # a bad tier: ParameterError before any work
    checks = [run_check(impl, n, quick, tier=tier, params=params)
              for p in parts for n in p.names(scenarios)]
    return Report(implementation=getattr(impl, "name", type(impl).__name__), checks=checks,
                  quick=quick, robot=params.name)


#: Columns of a trajectory compared and reported but not graded: the grade is the states'
#: (path, orientation, pendulums); the rates, energy, work and normal force only inform.
UNGRADED_COLUMNS = frozenset({f"{c}_d" for c in ref.COORDINATES} | {"energy", "work",
                                                                    "normal_force"})


def format_report(report: Report) -> str:
    """A diff report: one line per check, then for each failure the worst quantity, the first
    divergence, the per-column max errors and the likely cause."""
    n = {s: sum(c.status == s for c in report.checks) for s in ("pass", "fail", "skip")}
    robot = "" if report.robot == "paper" else f" against robot {report.robot!r}"
    lines = [f"crossval oracle v{DATA_VERSION}: {report.implementation}{robot}"
             f"{' (quick)' if report.quick else ''}: {n['pass']} passed, {n['fail']} failed, "
             f"{n['skip']} skipped"]
    for c in report.checks:
        if c.status == "skip":
            lines.append(f"  SKIP {c.name}: {c.note}")
            continue
        rel = "<=" if c.value <= c.tolerance else ">"
        lines.append(f"  {c.status.upper()} {c.name}: worst {c.quantity} {c.value:.3g} {rel} "
                     f"{c.tolerance:.0e} at {c.where}")
        if c.details.get("profile"):
            lines.append(f"       tier {c.details['profile']['tier']}: "
                         + grading.summary(c.details["profile"]))
        if c.status == "fail":
            if c.note:
                lines.append(f"       {c.note}")
            cols = c.details.get("per_column_max_error")
            if cols:
                graded = {k: v for k, v in cols.items() if k not in UNGRADED_COLUMNS}
                other = {k: v for k, v in cols.items() if k in UNGRADED_COLUMNS}
                lines.append("       per-column max error: " + ", ".join(
                    f"{k} {v:.2g}" for k, v in graded.items()) + (
                    "; not graded, reported only: " + ", ".join(
                        f"{k} {v:.2g}" for k, v in other.items()) if other else ""))
            lines.append("       likely cause: " + (c.diagnosis or "no recognised pattern"))
    return "\n".join(lines)
