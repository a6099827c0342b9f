"""Checking an implementation in Python: the :class:`Implementation` protocol and :func:`check`.

A report is a list of small named checks: ``mass_matrix``, ``bias``, ``gravity``, ``energy``,
``constraint`` and ``trajectory:<scenario>`` for every named scenario. Each gives pass / fail /
skip, the worst error, where it occurred, the tolerance and, for a failure whose pattern is
recognised, a likely cause (:mod:`crossval.grading.diagnose`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from crossval import lagrangian
from crossval.foundations.conventions import wrap_angle
from crossval.foundations.params import PAPER, RobotParams
from crossval.grading import diagnose
from crossval.grading import reference as ref
from crossval.grading import tiers as grading
from crossval.grading.bounds import bound, tolerance
from crossval.grading.reference import DATA_VERSION
from crossval.grading.verdict import OracleCheck, _failure_text

REQUIRED_METHODS = ("mass_matrix", "bias", "gravity")
OPTIONAL_METHODS = ("energy", "constraint_matrix", "simulate")
MATRIX_CHECKS = ("mass_matrix", "bias", "gravity", "energy", "constraint")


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


def _coord_pair(i: int, j: int) -> str:
    return f"({ref.COORDINATES[i]}, {ref.COORDINATES[j]})"


def _label(c) -> str:
    return f"config {c.name!r} ({c.note})"


# -- matrix-type checks ---------------------------------------------------------------------
def _rowspace_distance(A, B) -> float:
    """max relative residual of A's rows outside B's row space and vice versa."""
    def resid(X, Y):
        P = Y.T @ np.linalg.pinv(Y @ Y.T) @ Y
        n = np.linalg.norm(X, axis=1)
        if np.any(n == 0):
            return math.inf
        return float(np.max(np.linalg.norm(X - X @ P, axis=1) / n))
    if np.linalg.matrix_rank(A, tol=1e-9 * max(np.abs(A).max(), 1e-300)) < 2:
        return math.inf
    return max(resid(A, B), resid(B, A))


def _energy_scale(params=PAPER) -> float:
    return params.total_mass * params.g * params.R


class _MatrixSpec:
    """How to evaluate, compare and localise one matrix-type quantity."""

    def __init__(self, name, method, tol_name, shape):
        self.name, self.method, self.tol_name, self.shape = name, method, tol_name, shape


SPECS = {
    "mass_matrix": _MatrixSpec("mass_matrix", "mass_matrix", "oracle_mass_matrix", (9, 9)),
    "bias": _MatrixSpec("bias", "bias", "oracle_bias", (9,)),
    "gravity": _MatrixSpec("gravity", "gravity", "oracle_gravity", (9,)),
    "energy": _MatrixSpec("energy", "energy", "oracle_energy", ()),
    "constraint": _MatrixSpec("constraint", "constraint_matrix", "oracle_constraint", (2, 9)),
}


def reference_value(kind: str, q, qd, params: RobotParams = PAPER):
    """The exact value of one quantity of the robot ``params`` at (q, qd)."""
    if kind == "mass_matrix":
        return lagrangian.mass_matrix(q, params)
    if kind == "bias":
        return ref.bias(q, qd, params)
    if kind == "gravity":
        return lagrangian.gravity(q, params)
    if kind == "energy":
        return lagrangian.energy(q, qd, params)
    return lagrangian.constraint_matrix(q, params)


def _hyp_value(h: diagnose.Hypothesis, kind: str, q, qd):
    fn = {"mass_matrix": h.mass_matrix, "bias": h.bias, "gravity": h.gravity,
          "energy": h.energy, "constraint": h.constraint}[kind]
    if fn is None:
        return None
    if kind in ("bias", "energy"):
        return fn(q, qd)
    return fn(q)


def compare_values(kind: str, configs, values, refs,
                   params: RobotParams = PAPER) -> tuple[float, int, str]:
    """(worst error, index of the worst configuration, the quantity there) for one kind; the
    measures' scales (weight, m g r_p, ...) are the robot ``params``'s."""
    errs = []
    if kind == "energy":
        diff = np.array([v - r for v, r in zip(values, refs)], dtype=float)
        c = float(np.median(diff))
        scale = _energy_scale(params) + float(np.max(np.abs(refs)))
        errs = list(np.abs(diff - c) / scale)
        k = int(np.argmax(errs))
        return float(errs[k]), k, f"energy (offset {c:.6g})"
    for v, r in zip(values, refs):
        v = np.asarray(v, dtype=float)
        if kind == "mass_matrix":
            errs.append(float(np.linalg.norm(v - r) / np.linalg.norm(r)))
        elif kind == "bias":
            errs.append(float(np.linalg.norm(v - r) / (np.linalg.norm(r) + np.linalg.norm(
                lagrangian.gravity(configs[len(errs)].q, params)))))
        elif kind == "gravity":
            errs.append(float(np.linalg.norm(v - r) / (np.linalg.norm(r)
                                                       + params.m * params.g * params.r_p)))
        else:
            errs.append(_rowspace_distance(v, r))
    errs = [math.inf if math.isnan(e) else e for e in errs]  # a NaN error never passes
    k = int(np.argmax(errs))
    v, r = np.asarray(values[k], dtype=float), refs[k]
    if kind == "mass_matrix":
        i, j = np.unravel_index(int(np.argmax(np.abs(v - r))), (9, 9))
        quantity = f"M[{i},{j}] {_coord_pair(i, j)}"
    elif kind in ("bias", "gravity"):
        i = int(np.argmax(np.abs(v - r)))
        quantity = f"{'b' if kind == 'bias' else 'G'}[{i}] ({ref.COORDINATES[i]})"
    else:
        quantity = "row space of A"
    return float(errs[k]), k, quantity


def _evaluate(impl, kind, c):
    spec = SPECS[kind]
    fn = getattr(impl, spec.method)
    out = fn(np.array(c.q), np.array(c.qd)) if kind in ("bias", "energy") else fn(np.array(c.q))
    if kind == "energy":
        val = float(out)
    else:
        val = np.asarray(out, dtype=float)
        if val.shape != spec.shape:
            raise ValueError(f"{spec.method} returned shape {val.shape}, expected {spec.shape}")
    if not np.all(np.isfinite(val)):
        raise ValueError(f"{spec.method} returned NaN or infinity")
    return val


def matrix_check(kind: str, values, configs, *, source: str = "",
                 params: RobotParams = PAPER) -> OracleCheck:
    """Compare given values (one per configuration) with the reference of the robot
    ``params``; diagnose on failure."""
    spec = SPECS[kind]
    tol = tolerance(spec.tol_name)
    refs = [reference_value(kind, c.q, c.qd, params) for c in configs]
    err, k, quantity = compare_values(kind, configs, values, refs, params)
    chk = OracleCheck(kind, "pass" if err <= tol.bound else "fail", err, tol.bound,
                      tol.quantity, quantity, _label(configs[k]) + source,
                      details={"n_configurations": len(configs), "worst_config": configs[k].name})
    if not chk.passed:
        chk.diagnosis = diagnose_matrices(kind, values, configs, err, params)
        diagnose.attach(chk)
    return chk


def diagnose_matrices(kind, values, configs, err_ref, params=PAPER) -> str:
    """The likely causes of a failing matrix check (:func:`crossval.grading.diagnose.diagnose_matrices`):
    a :class:`crossval.grading.diagnose.Diagnosis` (a str carrying the structured entries)."""
    return diagnose.diagnose_matrices(
        kind, values, configs, err_ref, params=params, bound=bound("oracle_diagnosis"),
        check_tol=bound(SPECS[kind].tol_name),
        compare=lambda cs, vs, rs: compare_values(kind, cs, vs, rs, params)[0])


def run_matrix_check(impl, kind: str, quick: bool = False,
                     params: RobotParams = PAPER) -> OracleCheck:
    spec = SPECS[kind]
    t0 = time.perf_counter()
    if not hasattr(impl, spec.method):
        return OracleCheck(kind, "skip", note=f"the implementation has no {spec.method}()")
    configs = ref.configurations(quick)
    values = []
    for c in configs:
        try:
            values.append(_evaluate(impl, kind, c))
        except Exception as exc:
            tol = tolerance(spec.tol_name)
            return OracleCheck(kind, "fail", math.inf, tol.bound, tol.quantity, spec.method,
                               _label(c), note=f"{spec.method} raised {_failure_text(exc)}",
                               seconds=time.perf_counter() - t0)
    chk = matrix_check(kind, values, configs, params=params)
    chk.seconds = time.perf_counter() - t0
    return chk


# -- trajectories ---------------------------------------------------------------------------
def _rotations(E: np.ndarray) -> np.ndarray:
    c1, s1 = np.cos(E[:, 0]), np.sin(E[:, 0])
    c2, s2 = np.cos(E[:, 1]), np.sin(E[:, 1])
    c3, s3 = np.cos(E[:, 2]), np.sin(E[:, 2])
    R = np.empty((len(E), 3, 3))
    R[:, 0, 0] = c1 * c3 - s1 * c2 * s3
    R[:, 0, 1] = -c1 * s3 - s1 * c2 * c3
    R[:, 0, 2] = s1 * s2
    R[:, 1, 0] = s1 * c3 + c1 * c2 * s3
    R[:, 1, 1] = -s1 * s3 + c1 * c2 * c3
    R[:, 1, 2] = -c1 * s2
    R[:, 2, 0] = s2 * s3
    R[:, 2, 1] = s2 * c3
    R[:, 2, 2] = c2
    return R


def trajectory_errors(Q: np.ndarray, Qref: np.ndarray, R: float = 1.0) -> dict:
    """Per-sample error (max of contact path in shell radii, |(x, y) - (x, y)_ref| / R,
    orientation angle, pendulum angle: all dimensionless, so one tier fits every robot) and
    per-column max errors (angles compared modulo 2 pi; x, y in the robot's length units)."""
    d = Q - Qref
    ai = list(ref.ANGLE_INDEX)
    d[:, ai] = wrap_angle(d[:, ai])
    path = np.hypot(d[:, 3], d[:, 4]) / R
    dR = np.linalg.norm(_rotations(Q[:, :3]) - _rotations(Qref[:, :3]), axis=(1, 2))
    orient = 2 * np.arcsin(np.minimum(1.0, dR / (2 * math.sqrt(2))))
    pend = np.max(np.abs(d[:, 5:]), axis=1)
    per_sample = np.maximum(np.maximum(path, orient), pend)
    per_sample = np.where(np.isfinite(per_sample), per_sample, np.inf)
    return {"per_sample": per_sample, "path": path, "orientation": orient, "pendulum": pend,
            "columns": {n: float(np.max(np.abs(d[:, i]))) for i, n in enumerate(ref.COORDINATES)}}


def trajectory_check(scenario: str, t, Q, QD, traj, n: int, *, source: str = "",
                     extra_columns: dict | None = None, tier: str | None = None,
                     lift_off: dict | None = None,
                     params: RobotParams = PAPER) -> OracleCheck:
    """Implementation samples Q (n, 9) (QD optional) against the reference's first n samples,
    pass/fail at ``tier`` (:mod:`crossval.grading.tiers`; None: its DEFAULT_TIER), with the
    accuracy profile in ``details["profile"]``. ``lift_off``: {"reference_s": ..., "t": ...,
    "normal_force" | "height": ...} (the submission's columns, all its rows), else the
    reference's lift-off time (``traj.lift_off_time``)."""
    tol = grading.tier_tolerance(tier)
    Qref = traj.q[:n]
    e = trajectory_errors(Q[:n], Qref, params.R)
    ps = e["per_sample"]
    k = int(np.argmax(ps))
    worst = max(("path", "orientation", "pendulum"), key=lambda key: e[key][k])
    worst_pendulum = 1 + int(np.argmax(np.abs(wrap_angle(Q[k, 5:] - Qref[k, 5:]))))
    label = {"path": "contact path (x, y)", "orientation": "orientation (phi, theta, psi)",
             "pendulum": f"pendulum angle a{worst_pendulum}"}[worst]
    above = np.flatnonzero(ps > tol.bound)
    first = float(t[above[0]]) if above.size else None
    columns = dict(e["columns"])
    if QD is not None:
        dd = QD[:n] - traj.qd[:n]
        columns.update({f"{c}_d": float(np.max(np.abs(dd[:, i])))
                        for i, c in enumerate(ref.COORDINATES)})
    for name, (vals, refvals) in (extra_columns or {}).items():
        columns[name] = float(np.max(np.abs(np.asarray(vals)[:n] - refvals[:n])))
    value = float(ps[k])
    chk = OracleCheck(
        f"trajectory:{scenario}", "pass" if value <= tol.bound else "fail", value, tol.bound,
        tol.quantity, label, f"t = {t[k]:.4g} s{source}",
        note=("" if first is None else f"first divergence at t = {first:.4g} s"),
        details={"first_divergence_s": first, "per_column_max_error": columns,
                 "horizon_s": float(t[n - 1]), "n_samples": int(n),
                 "path": float(e["path"].max()), "orientation": float(e["orientation"].max()),
                 "pendulum": float(e["pendulum"].max())})
    lift_off = dict(lift_off or {})
    chk.details["profile"] = grading.profile(
        t[:n], {key: v[:n] for key, v in e.items() if key != "columns"}, tier=tier, Q=Q[:n],
        QD=None if QD is None else QD[:n], Qref=Qref,
        QDref=None if QD is None else traj.qd[:n],
        lift_off_reference_s=lift_off.pop("reference_s", getattr(traj, "lift_off_time", None)),
        lift_off_columns=lift_off, params=params)
    if not chk.passed:
        chk.diagnosis = diagnose_trajectory(scenario, t[:n], Q[:n], None if QD is None else QD[:n],
                                            Qref, value, params, tier)
        diagnose.attach(chk)
    return chk


def diagnose_trajectory(scenario, t, Q, QD, Qref, err_ref, params=PAPER,
                        tier: str | None = None) -> str:
    """The likely causes of a failing trajectory check
    (:func:`crossval.grading.diagnose.diagnose_trajectory`); ``tier``: the check's pass/fail
    tier (grading; None: the default), whose bound is the check's tolerance."""
    return diagnose.diagnose_trajectory(
        scenario, t, Q, QD, Qref, err_ref, params=params,
        errors=lambda A, B: trajectory_errors(A, B, params.R),
        lim=bound("oracle_diagnosis_trajectory"), check_tol=grading.tier_tolerance(tier).bound)


def run_trajectory_check(impl, scenario: str, quick: bool = False, *,
                         tier: str | None = None, params: RobotParams = PAPER) -> OracleCheck:
    """``impl.simulate`` on the reference's 0.01-s grid up to the check horizon, pass/fail at
    ``tier`` (None: grading.DEFAULT_TIER), against the reference of the robot ``params``."""
    name = f"trajectory:{scenario}"
    tol = grading.tier_tolerance(tier)
    if not hasattr(impl, "simulate"):
        return OracleCheck(name, "skip", note="the implementation has no simulate()")
    t0 = time.perf_counter()
    traj, n = ref.scenario_reference(scenario, quick, params)
    if n < 2:
        return OracleCheck(name, "skip", note=f"the reference of robot {params.name!r} leaves the "
                           f"ground at t = {traj.lift_off_time} s: no sample to check")
    t = traj.t[:n].copy()
    try:
        out = np.asarray(impl.simulate(scenario, t), dtype=float)
        if out.ndim != 2 or out.shape[0] != n or out.shape[1] not in (9, 18):
            raise ValueError(f"simulate returned shape {out.shape}, expected ({n}, 9) or ({n}, 18)")
    except Exception as exc:
        return OracleCheck(name, "fail", math.inf, tol.bound, tol.quantity, "simulate",
                           f"{scenario}, 0-{t[-1]:.4g} s",
                           note=f"simulate raised {_failure_text(exc)}",
                           seconds=time.perf_counter() - t0)
    bad = np.argwhere(~np.isfinite(out))
    if bad.size:
        r, c = bad[0]
        col = (list(ref.COORDINATES) + [f"{x}_d" for x in ref.COORDINATES])[c]
        return OracleCheck(name, "fail", math.inf, tol.bound, tol.quantity, col,
                           f"t = {t[r]:.4g} s", note="simulate returned NaN or infinity",
                           seconds=time.perf_counter() - t0)
    chk = trajectory_check(scenario, t, out[:, :9], out[:, 9:] if out.shape[1] == 18 else None,
                           traj, n, tier=tier, params=params)
    chk.seconds = time.perf_counter() - t0
    return chk


# -- the whole report -----------------------------------------------------------------------
def check_names(scenarios=None, known: bool = True) -> list[str]:
    """Matrix checks, ``trajectory:<scenario>`` checks and (``known``) the ``known:<case>``
    checks of :mod:`crossval.oracle.known`."""
    from crossval.oracle.known import KNOWN_CHECKS

    scen = ref.SCENARIO_NAMES if scenarios is None else tuple(scenarios)
    return (list(MATRIX_CHECKS) + [f"trajectory:{s}" for s in scen]
            + (list(KNOWN_CHECKS) if known else []))


def missing_methods(impl) -> list[str]:
    return [m for m in REQUIRED_METHODS if not callable(getattr(impl, m, None))]


def run_check(impl, name: str, quick: bool = False, *, tier: str | None = None,
              params: RobotParams = PAPER) -> OracleCheck:
    """One named check (see :func:`check_names`); ``tier``: the pass/fail tier of trajectory
    checks (:mod:`crossval.grading.tiers`; None: its DEFAULT_TIER, "exact"); ``params``: the
    robot the implementation models."""
    if name in MATRIX_CHECKS:
        return run_matrix_check(impl, name, quick, params)
    if name.startswith("trajectory:"):
        return run_trajectory_check(impl, name.split(":", 1)[1], quick, tier=tier,
                                    params=params)
    if name.startswith("known:") and name.split(":", 1)[1] in known_cases():
        from crossval.oracle.known import run_known_check

        return run_known_check(impl, name.split(":", 1)[1], quick, tier=tier, params=params)
    raise KeyError(f"unknown oracle check {name!r}; known: {', '.join(check_names())}")


def known_cases() -> tuple[str, ...]:
    """The known-answer case names (:mod:`crossval.known.cases`)."""
    from crossval.known.cases import CASES

    return tuple(CASES)


def check(impl, *, quick: bool = False, scenarios=None, tier: str | None = None,
          params: RobotParams | None = None, known: bool = True) -> Report:
    """Every check of an :class:`Implementation`; ``quick``: 10 configurations, trajectories
    over at most 0.5 s; ``tier``: the trajectories' pass/fail tier (None: "exact"; every
    trajectory check reports its grade and per-tier horizons whatever the tier); ``params``:
    the robot it models (a RobotParams, e.g. ``load_params("my_robot.toml")``; None: the paper
    preset); ``known``: also the known-answer checks (``known:<case>``, an implementation
    without ``simulate_locked`` skips them). Required methods missing: a TypeError naming
    them."""
    params = PAPER if params is None else params
    missing = missing_methods(impl)
    if missing:
        raise TypeError(f"{type(impl).__name__} is not a crossval.oracle.Implementation: "
                        f"missing {', '.join(missing)}")
    grading.tier_name(tier)  # a bad tier: ParameterError before any work
    checks = [run_check(impl, n, quick, tier=tier, params=params)
              for n in check_names(scenarios, known)]
    return Report(implementation=getattr(impl, "name", type(impl).__name__), checks=checks,
                  quick=quick, robot=params.name)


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
                lines.append("       per-column max error: " + ", ".join(
                    f"{k} {v:.2g}" for k, v in cols.items()))
            lines.append("       likely cause: " + (c.diagnosis or "no recognised pattern"))
    return "\n".join(lines)
