"""Checking an implementation in Python: the :class:`Implementation` protocol and :func:`check`.

A report is a list of small named checks: ``mass_matrix``, ``bias``, ``gravity``, ``energy``,
``constraint`` and ``trajectory:<scenario>`` for every named scenario. Each gives pass / fail /
skip, the worst error, where it occurred, the tolerance and, for a failure whose pattern is
recognised, a likely cause (:mod:`crossval.oracle.diagnose`).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from crossval import lagrangian
from crossval.foundations.conventions import wrap_angle
from crossval.foundations.params import PAPER
from crossval.oracle import diagnose
from crossval.oracle import reference as ref
from crossval.oracle.bounds import bound, tolerance

DATA_VERSION = 1
REQUIRED_METHODS = ("mass_matrix", "bias", "gravity")
OPTIONAL_METHODS = ("energy", "constraint_matrix", "simulate")
MATRIX_CHECKS = ("mass_matrix", "bias", "gravity", "energy", "constraint")


@runtime_checkable
class Implementation(Protocol):
    """A model of the four-pendulum robot (the paper preset: R = M = 1, m = 0.25, g = 9.81) in
    the paper's coordinates.

    ``q = [phi, theta, psi, x, y, a1, a2, a3, a4]``: z-x'-z'' Euler angles of the shell
    (W_R_B = Rz(phi) Rx(theta) Rz(psi), rad), the shell centre's ground position (units of R)
    and the four pendulum angles relative to the shell (rad); ``qd = dq/dt`` (rad/s, R/s).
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
        if self.note:
            s += f"; {self.note}"
        if self.diagnosis:
            s += f"; likely cause: {self.diagnosis}"
        return s

    def as_dict(self) -> dict:
        d = asdict(self)
        d["message"] = self.message
        return d


@dataclass
class Report:
    implementation: str
    checks: list[OracleCheck]
    quick: bool = False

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


def _failure_text(exc: BaseException) -> str:
    first = (str(exc).strip().splitlines() or [""])[0]
    return f"{type(exc).__name__}: {first}"[:300]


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


def reference_value(kind: str, q, qd):
    if kind == "mass_matrix":
        return lagrangian.mass_matrix(q)
    if kind == "bias":
        return ref.bias(q, qd)
    if kind == "gravity":
        return lagrangian.gravity(q)
    if kind == "energy":
        return lagrangian.energy(q, qd)
    return lagrangian.constraint_matrix(q)


def _hyp_value(h: diagnose.Hypothesis, kind: str, q, qd):
    fn = {"mass_matrix": h.mass_matrix, "bias": h.bias, "gravity": h.gravity,
          "energy": h.energy, "constraint": h.constraint}[kind]
    if fn is None:
        return None
    if kind in ("bias", "energy"):
        return fn(q, qd)
    return fn(q)


def compare_values(kind: str, configs, values, refs) -> tuple[float, int, str]:
    """(worst error, index of the worst configuration, the quantity there) for one kind."""
    params = PAPER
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
                lagrangian.gravity(configs[len(errs)].q)))))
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


def matrix_check(kind: str, values, configs, *, source: str = "") -> OracleCheck:
    """Compare given values (one per configuration) with the reference; diagnose on failure."""
    spec = SPECS[kind]
    tol = tolerance(spec.tol_name)
    refs = [reference_value(kind, c.q, c.qd) for c in configs]
    err, k, quantity = compare_values(kind, configs, values, refs)
    chk = OracleCheck(kind, "pass" if err <= tol.bound else "fail", err, tol.bound,
                      tol.quantity, quantity, _label(configs[k]) + source,
                      details={"n_configurations": len(configs), "worst_config": configs[k].name})
    if not chk.passed:
        chk.diagnosis = diagnose_matrices(kind, values, configs, err)
    return chk


def diagnose_matrices(kind, values, configs, err_ref) -> str:
    found = []
    for h in diagnose.matrix_hypotheses():
        try:
            hv = [_hyp_value(h, kind, np.array(c.q), np.array(c.qd)) for c in configs]
        except Exception:  # a hypothesis may itself hit gimbal lock: not this one
            continue
        if hv[0] is None:
            continue
        e, _, _ = compare_values(kind, configs, values, hv)
        if e <= bound("oracle_diagnosis") and e < 1e-2 * err_ref and h.text not in found:
            found.append(h.text)
    return " | ".join(found)


def run_matrix_check(impl, kind: str, quick: bool = False) -> OracleCheck:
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
    chk = matrix_check(kind, values, configs)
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


def trajectory_errors(Q: np.ndarray, Qref: np.ndarray) -> dict:
    """Per-sample error (max of contact path, orientation angle, pendulum angle) and per-column
    max errors (angles compared modulo 2 pi)."""
    d = Q - Qref
    ai = list(ref.ANGLE_INDEX)
    d[:, ai] = wrap_angle(d[:, ai])
    path = np.hypot(d[:, 3], d[:, 4])
    dR = np.linalg.norm(_rotations(Q[:, :3]) - _rotations(Qref[:, :3]), axis=(1, 2))
    orient = 2 * np.arcsin(np.minimum(1.0, dR / (2 * math.sqrt(2))))
    pend = np.max(np.abs(d[:, 5:]), axis=1)
    per_sample = np.maximum(np.maximum(path, orient), pend)
    per_sample = np.where(np.isfinite(per_sample), per_sample, np.inf)
    return {"per_sample": per_sample, "path": path, "orientation": orient, "pendulum": pend,
            "columns": {n: float(np.max(np.abs(d[:, i]))) for i, n in enumerate(ref.COORDINATES)}}


def trajectory_check(scenario: str, t, Q, QD, traj, n: int, *, source: str = "",
                     extra_columns: dict | None = None) -> OracleCheck:
    """Implementation samples Q (n, 9) (QD optional) against the reference's first n samples."""
    tol = tolerance("oracle_trajectory")
    Qref = traj.q[:n]
    e = trajectory_errors(Q[:n], Qref)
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
    if not chk.passed:
        chk.diagnosis = diagnose_trajectory(scenario, t[:n], Q[:n], None if QD is None else QD[:n],
                                            Qref, value)
    return chk


def diagnose_trajectory(scenario, t, Q, QD, Qref, err_ref) -> str:
    lim = bound("oracle_diagnosis_trajectory")
    found = []

    def matches(Qh):
        e = float(np.max(trajectory_errors(Q, Qh)["per_sample"]))
        return e <= lim and e < 1e-2 * err_ref

    for _name, text, fn in diagnose.trajectory_transforms():
        if text in found:
            continue
        try:
            if matches(fn(Qref)):
                found.append(text)
        except Exception:
            continue
    if not found and np.all(np.isfinite(Q)):
        try:
            sig = diagnose.kinematic_signature(t, Q, QD)
        except Exception:
            sig = {}
        if sig and sig["correct"] > 5e-2:
            for name in ("rolling_sign", "omega_frame"):
                if sig[name] < 2e-2 and sig[name] < 0.1 * sig["correct"]:
                    found.append(diagnose.KINEMATIC_TEXT[name] + f" (relative no-slip residual "
                                 f"{sig[name]:.1e} with it, {sig['correct']:.1e} with A(q))")
    if not found:
        try:
            lit = lagrangian.simulate(scenario, t_end=float(t[-1]), t_eval=t,
                                      variant="paper_literal")
            if matches(lit.q):
                found.append(diagnose.TEXT["paper_literal"])
        except Exception:
            pass
    return " | ".join(found)


def run_trajectory_check(impl, scenario: str, quick: bool = False) -> OracleCheck:
    name = f"trajectory:{scenario}"
    if not hasattr(impl, "simulate"):
        return OracleCheck(name, "skip", note="the implementation has no simulate()")
    t0 = time.perf_counter()
    traj, n = ref.scenario_reference(scenario, quick)
    t = traj.t[:n].copy()
    tol = tolerance("oracle_trajectory")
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
                           traj, n)
    chk.seconds = time.perf_counter() - t0
    return chk


# -- the whole report -----------------------------------------------------------------------
def check_names(scenarios=None) -> list[str]:
    scen = ref.SCENARIO_NAMES if scenarios is None else tuple(scenarios)
    return list(MATRIX_CHECKS) + [f"trajectory:{s}" for s in scen]


def missing_methods(impl) -> list[str]:
    return [m for m in REQUIRED_METHODS if not callable(getattr(impl, m, None))]


def run_check(impl, name: str, quick: bool = False) -> OracleCheck:
    """One named check (see :func:`check_names`)."""
    if name in MATRIX_CHECKS:
        return run_matrix_check(impl, name, quick)
    if name.startswith("trajectory:"):
        return run_trajectory_check(impl, name.split(":", 1)[1], quick)
    raise KeyError(f"unknown oracle check {name!r}; known: {', '.join(check_names())}")


def check(impl, *, quick: bool = False, scenarios=None) -> Report:
    """Every check of an :class:`Implementation`; ``quick``: 10 configurations, trajectories
    over at most 0.5 s. Required methods missing: a TypeError naming them."""
    missing = missing_methods(impl)
    if missing:
        raise TypeError(f"{type(impl).__name__} is not a crossval.oracle.Implementation: "
                        f"missing {', '.join(missing)}")
    checks = [run_check(impl, n, quick) for n in check_names(scenarios)]
    return Report(implementation=getattr(impl, "name", type(impl).__name__), checks=checks,
                  quick=quick)


def format_report(report: Report) -> str:
    """A diff report: one line per check, then for each failure the worst quantity, the first
    divergence, the per-column max errors and the likely cause."""
    n = {s: sum(c.status == s for c in report.checks) for s in ("pass", "fail", "skip")}
    lines = [f"crossval oracle v{DATA_VERSION}: {report.implementation}"
             f"{' (quick)' if report.quick else ''}: {n['pass']} passed, {n['fail']} failed, "
             f"{n['skip']} skipped"]
    for c in report.checks:
        if c.status == "skip":
            lines.append(f"  SKIP {c.name}: {c.note}")
            continue
        rel = "<=" if c.value <= c.tolerance else ">"
        lines.append(f"  {c.status.upper()} {c.name}: worst {c.quantity} {c.value:.3g} {rel} "
                     f"{c.tolerance:.0e} at {c.where}")
        if c.status == "fail":
            if c.note:
                lines.append(f"       {c.note}")
            cols = c.details.get("per_column_max_error")
            if cols:
                lines.append("       per-column max error: " + ", ".join(
                    f"{k} {v:.2g}" for k, v in cols.items()))
            lines.append("       likely cause: " + (c.diagnosis or "no recognised pattern"))
    return "\n".join(lines)
