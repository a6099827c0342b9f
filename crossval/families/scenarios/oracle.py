"""The scenario trajectories family's oracle part: a submission's ``simulate`` on every named
scenario (:mod:`crossval.foundations.scenarios`), and trajectory CSV files from any language.

Checks ``trajectory:<scenario>``: the submission's q on the reference's 0.01-s grid up to the
check horizon (:func:`crossval.grading.reference.scenario_reference`), its per-sample error
(:func:`trajectory_errors`: contact path in shell radii, orientation and pendulum angles in
rad, so one tier fits every robot) graded on the tiers of :mod:`crossval.grading.tiers`
(pass/fail at the chosen one), the first divergence, the per-column max errors and, for a
failure whose pattern is recognised, a likely cause (:mod:`crossval.grading.diagnose`).

Trajectory CSV (the export's format; ``crossval check --trajectory FILE.csv [--scenario NAME]``)::

    # crossval oracle data v2; scenario=paper_free; units: rad, R, s
    t,phi,theta,psi,x,y,a1,a2,a3,a4[,phi_d,...,a4_d][,energy,work,normal_force]
    0,0,1.5707963267948966,0,0,0,0,0,0,0
    0.01,...

* lines starting with ``#`` are comments; one must declare ``units: rad, R, s`` (angles in rad,
  time in s, lengths in the robot's length unit, that of its R: shell radii for the paper
  preset, whose R = 1; metres for the prototype or an SI parameter file; the trajectory error
  divides the contact path by R, so the tiers are in shell radii for every robot); a ``scenario=NAME`` in them must match ``--scenario``
  and names the scenario when ``--scenario`` is not given;
* the first other line names the columns (any order; extra columns are ignored): ``t`` and the
  nine coordinates are required, the rates ``<name>_d`` optional; ``energy``, ``work``,
  ``normal_force`` are compared when present, and ``normal_force`` (first N < 0) or ``height``
  (the centre's, R: above R (1 + 1e-5)) give the submission's lift-off time;
* the time grid rule: the rows' times t (s) start at 0 (to 1e-9 s), strictly increase, stay
  within the scenario's end t_end (to 1e-9 s) and are at most :data:`MAX_SPACING` = 0.05 s
  apart (so the first divergence and every tier's horizon are resolved to 0.05 s or better;
  the oracle's diagnosable mistakes reach 1e-2 within 0.1 s); any uniform or non-uniform grid
  and any horizon up to t_end is accepted. The check covers the file's horizon capped at the
  scenario's check horizon (its whole horizon, or until just before the reference's normal
  force falls below 0.1 weight; ``quick``: at most 0.5 s; see :mod:`crossval.grading.reference`),
  and the report says which horizon it checked. Where every time is one of the reference's
  0.01-s grid times (to 1e-12 s) the reference is the exported one; otherwise it is the same
  integration (DOP853, rtol 1e-12) evaluated at the file's own times (``t_eval``), not
  interpolated; every value finite;
* angles may be wrapped (to (-pi, pi], [0, 2 pi), any whole turns): the checks compare the
  orientation through rotation matrices and the pendulum angles modulo 2 pi, and the rates
  computed from angles unwrap them along time, so a wrapped file is graded as the unwrapped one.

A file that cannot be used raises :class:`crossval.errors.DataFileError` with one line naming
the file, row and column (:mod:`crossval.families.common.submissions`).
"""

from __future__ import annotations

import inspect
import math
import re
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from crossval.errors import ParameterError
from crossval.families.base import FileChecked, FileFormat, OraclePart
from crossval.families.common.submissions import (
    check_header,
    csv_lines,
    file_error,
    parse_row,
    read_text,
)
from crossval.foundations.conventions import wrap_angle
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.scenarios import SCENARIOS, get_scenario
from crossval.grading import diagnose
from crossval.grading import reference as ref
from crossval.grading import tiers as grading
from crossval.grading.bounds import bound
from crossval.grading.verdict import OracleCheck, _failure_text

UNITS = "rad, R, s"
REQUIRED_COLUMNS = ("t",) + ref.COORDINATES
RATE_COLUMNS = tuple(f"{c}_d" for c in ref.COORDINATES)
EXTRA_COLUMNS = ("energy", "work", "normal_force")
#: Largest accepted spacing of a trajectory file's samples (s); see the module docstring.
MAX_SPACING = 0.05
#: Time tolerance of the grid rule (s): the first sample within it of 0, the last of t_end.
TIME_ATOL = 1e-9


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
    if not chk.passed:
        study = time_step_study(impl, scenario, t, traj, n, chk, tier=tier, params=params)
        if study is not None:
            chk.details["time_step"] = study
            chk.diagnosis = study["text"] + ("; " + chk.diagnosis if chk.diagnosis else "")
    chk.seconds = time.perf_counter() - t0
    return chk


#: The time steps of the time-step study, as fractions of the submission's own default dt.
DT_FRACTIONS = (1.0, 0.5, 0.25)
#: The fitted order is named when it is within this of an integer (else given as fitted).
ORDER_TOLERANCE = 0.15


def default_dt(impl) -> float | None:
    """The default (s) of ``impl.simulate``'s ``dt`` keyword when it has a positive, finite one
    (a fixed-step integrator's), else None."""
    try:
        p = inspect.signature(impl.simulate).parameters.get("dt")
    except (TypeError, ValueError):
        return None
    d = None if p is None else p.default
    if isinstance(d, bool) or not isinstance(d, (int, float)) or not (math.isfinite(d) and d > 0):
        return None
    return float(d)


def time_step_study(impl, scenario: str, t, traj, n: int, first: OracleCheck, *,
                    tier: str | None = None, params: RobotParams = PAPER) -> dict | None:
    """When a trajectory check fails and ``simulate`` takes ``dt``: the same check at the
    default dt, dt/2 and dt/4 (:data:`DT_FRACTIONS`); the order p of the error in dt (the slope
    of log error against log dt, least squares), the grade each dt reaches, and the dt that
    would reach the next tighter tier, dt_k (bound / e_k)^(1/p) from the smallest dt tried
    (the error: the check's value, the largest state error over the horizon). None when
    ``simulate`` has no default dt; {"text": why} when a smaller dt cannot be run."""
    dt0 = default_dt(impl)
    if dt0 is None:
        return None
    dts, checks = [dt0], [first]
    for f in DT_FRACTIONS[1:]:
        try:
            out = np.asarray(impl.simulate(scenario, t, dt=dt0 * f), dtype=float)
            checks.append(trajectory_check(scenario, t, out[:, :9], out[:, 9:] if out.shape[1] == 18
                                           else None, traj, n, tier=tier, params=params))
        except Exception as exc:
            return {"dt_s": dts, "text": f"time step: simulate(dt={dt0 * f:.3g}) raised "
                                          f"{_failure_text(exc)}"}
        dts.append(dt0 * f)
    errors = [c.value for c in checks]
    grades = [c.details["profile"]["grade"] for c in checks]
    out = {"dt_s": dts, "error": errors, "grade": grades, "order": None, "next_tier": None,
           "dt_for_next_tier_s": None}
    if all(math.isfinite(e) and e > 0 for e in errors):
        out["order"] = float(np.polyfit(np.log(dts), np.log(errors), 1)[0])
    reached = grades[-1]
    tighter = list(grading.TIERS[:grading.TIERS.index(reached)] if reached in grading.TIERS
                   else grading.TIERS)
    if tighter and out["order"] is not None and out["order"] > ORDER_TOLERANCE:
        out["next_tier"] = tighter[-1]
        bound_next = grading.tier_tolerance(tighter[-1]).bound
        out["dt_for_next_tier_s"] = dts[-1] * (bound_next / errors[-1]) ** (1.0 / out["order"])
    out["text"] = _time_step_text(out)
    return out


def _time_step_text(s: dict) -> str:
    """One clause: the order, the grade at each dt, the dt of the next tier."""
    p = s["order"]
    if p is None:
        order = "the error does not shrink with dt"
    else:
        k = round(p)
        order = (f"order {k} in dt (fitted {p:.2f})" if k >= 1 and abs(p - k) <= ORDER_TOLERANCE
                 else f"error ~ dt^{p:.2f}" if p > ORDER_TOLERANCE
                 else f"the error does not shrink with dt (fitted order {p:.2f})")
    reached = ", ".join(f"dt {dt:.3g} s: {g}" for dt, g in zip(s["dt_s"], s["grade"]))
    text = f"time step: {order}; {reached}"
    if s["dt_for_next_tier_s"] is not None:
        text += f"; dt <= {s['dt_for_next_tier_s']:.2g} s reaches {s['next_tier']}"
    return text


# -- trajectory CSV files -----------------------------------------------------------------------
def read_trajectory_csv(path, scenario: str | None = None) -> dict:
    """{"t": (n,), "columns": {name: (n,)}, "scenario": str | None, "rows": [file line numbers]}"""
    path = Path(path)
    text = read_text(path)
    lines = text.splitlines()
    units_seen, file_scenario, header, header_row = None, None, None, 0
    file_robot = None
    data, rows = [], []
    for lineno, s, cells in csv_lines(text):
        if cells is None:
            m = re.search(r"units:\s*([^;]*)", s)
            if m:
                units_seen = m.group(1).strip()
                if re.sub(r"\s+", "", units_seen) != re.sub(r"\s+", "", UNITS):
                    raise file_error(path, lineno, "-", f"units header says {units_seen!r}; "
                                     f"expected {UNITS!r} (angles in rad, lengths in R, time in s)")
            m = re.search(r"scenario\s*=\s*([A-Za-z0-9_]+)", s)
            if m:
                file_scenario = m.group(1)
            m = re.match(r"#\s*robot\s+'([A-Za-z0-9_]+)'", s)
            if m:
                file_robot = m.group(1)
            continue
        if header is None:
            header, header_row = cells, lineno
            if units_seen is None:
                raise file_error(path, lineno, "-", f"no units header before the column names; "
                                 f"expected a comment line '# units: {UNITS}'")
            if len(set(header)) != len(header):
                dup = next(h for h in header if header.count(h) > 1)
                raise file_error(path, lineno, dup, "column named twice")
            for col in REQUIRED_COLUMNS:
                if col not in header:
                    raise file_error(path, lineno, col, "missing column (required: "
                                     + ",".join(REQUIRED_COLUMNS) + ")")
            continue
        data.append(parse_row(path, lineno, header, cells))
        rows.append(lineno)
    check_header(path, header, len(lines), REQUIRED_COLUMNS, file_scenario, scenario)
    arr = np.array(data, dtype=float).reshape(len(data), len(header))
    return {"t": arr[:, header.index("t")] if len(data) else np.zeros(0),
            "columns": {h: arr[:, i] for i, h in enumerate(header)},
            "scenario": file_scenario, "robot": file_robot, "rows": rows,
            "header_row": header_row}


def _check_times(path, t, rows, header_row, t_end: float) -> None:
    """The time-grid rule of the module docstring; DataFileError (file, row, column t)."""
    if len(t) == 0:
        raise file_error(path, header_row, "t", "the file has no data rows (samples from t = 0 "
                         f"s, at most {MAX_SPACING} s apart, are needed)")
    if abs(t[0]) > TIME_ATOL:
        raise file_error(path, rows[0], "t", f"the first sample is at t = {float(t[0])!r} s; "
                         f"the samples must start at t = 0 (to {TIME_ATOL:g} s)")
    for k in range(1, len(t)):
        if t[k] <= t[k - 1]:
            raise file_error(path, rows[k], "t", f"t = {float(t[k])!r} s does not increase (the "
                             f"row before has t = {float(t[k - 1])!r} s)")
        if t[k] > t_end + TIME_ATOL:
            raise file_error(path, rows[k], "t", f"t = {float(t[k])!r} s is beyond the "
                             f"scenario's end ({t_end:g} s)")
        if t[k] - t[k - 1] > MAX_SPACING + TIME_ATOL:
            raise file_error(path, rows[k], "t", f"t jumps from {float(t[k - 1])!r} to "
                             f"{float(t[k])!r} s; samples must be at most {MAX_SPACING} s apart")
    if len(t) < 2:
        raise file_error(path, rows[0], "t", "only the sample at t = 0: the check needs samples "
                         f"after it (at most {MAX_SPACING} s apart)")


def _reference_at(scenario, traj, t, params):
    """The reference at the file's times t: the cached 0.01-s reference where every t is one of
    its grid times (to 1e-12 s), else the same integration evaluated at t itself."""
    k = np.rint(np.asarray(t) / ref.SAMPLE_DT).astype(int)
    if k[-1] < len(traj.t) and np.all(np.abs(traj.t[k] - t) <= 1e-12):
        return SimpleNamespace(t=traj.t[k], q=traj.q[k], qd=traj.qd[k], energy=traj.energy[k],
                               work=traj.work[k], normal_force=traj.normal_force[k])
    return grading.reference_at(scenario, t, params)


def trajectory_file_checks(path, scenario: str | None = None, *, quick: bool = False,
                           tier: str | None = None,
                           params: RobotParams = PAPER) -> list[OracleCheck]:
    """The check of a trajectory CSV (module docstring) against the scenario's reference over
    its horizon, capped at the check horizon; ``scenario`` None: the file header's
    ``scenario=NAME``; ``tier``: the pass/fail tier (:mod:`crossval.grading.tiers`; None:
    "exact"); the check carries its grade and per-tier horizons."""
    tier = grading.tier_name(tier)
    if scenario is not None and scenario not in SCENARIOS:
        get_scenario(scenario)  # ParameterError naming the known scenarios
    data = read_trajectory_csv(path, scenario)
    if scenario is None:
        scenario = data["scenario"]
        if scenario is None:
            raise ParameterError(f"{path}: no scenario: give --scenario NAME or a header line "
                                 "'# ... scenario=NAME ...'")
        if scenario not in SCENARIOS:
            raise file_error(path, 1, "-", f"the header's scenario={scenario} is not a known "
                             f"scenario ({', '.join(SCENARIOS)})")
    if data.get("robot") not in (None, params.name):
        raise file_error(path, 1, "-", f"the header says robot '{data['robot']}', checked "
                         f"against robot '{params.name}' (give its parameter file: --params "
                         "FILE.toml)")
    sc = get_scenario(scenario)
    t_all, rows = data["t"], data["rows"]
    _check_times(path, t_all, rows, data["header_row"], float(sc.t_end))
    traj, n = ref.scenario_reference(scenario, quick, params=params)
    if n < 2:
        return [OracleCheck(
            f"trajectory:{scenario}", "skip", note=f"the reference of robot {params.name!r} "
            f"leaves the ground at t = {traj.lift_off_time} s: no sample to check")]
    t_check_end = float(traj.t[n - 1])  # the check horizon (normal force rule; quick <= 0.5 s)
    m = int(np.searchsorted(t_all, t_check_end + TIME_ATOL, side="right"))
    t = t_all[:m]
    reft = _reference_at(scenario, traj, t, params)
    cols = data["columns"]
    Q = np.column_stack([cols[c][:m] for c in ref.COORDINATES])
    QD = (np.column_stack([cols[c][:m] for c in RATE_COLUMNS])
          if all(c in cols for c in RATE_COLUMNS) else None)
    extra = {}
    for c in EXTRA_COLUMNS:
        if c in cols:
            refvals = {"energy": reft.energy, "work": reft.work,
                       "normal_force": reft.normal_force}[c]
            if c == "energy":  # any zero of potential energy
                v = cols[c][:m]
                extra[c] = (v - v[0] + refvals[0], refvals)
            else:
                extra[c] = (cols[c][:m], refvals)
    lift_off = {"reference_s": traj.lift_off_time, "t": t_all,
                **{c: cols[c] for c in ("normal_force", "height") if c in cols}}
    return [trajectory_check(scenario, t, Q, QD, reft, m, source=f" ({Path(path).name})",
                             extra_columns=extra, tier=tier, lift_off=lift_off, params=params)]


def trajectory_file_samples(path, scenario: str | None = None) -> dict[str, dict]:
    """{"trajectory:<scenario>": {"t", "q"}} from a trajectory CSV (the oracle format; its
    header's scenario when ``scenario`` is None); {} when the file names no scenario."""
    data = read_trajectory_csv(path, scenario)
    name = scenario or data.get("scenario")
    cols = data["columns"]
    if not name or not all(c in cols for c in ref.COORDINATES):
        return {}
    return {f"trajectory:{name}": {"t": np.asarray(data["t"], dtype=float), "q": np.column_stack(
        [np.asarray(cols[c], dtype=float) for c in ref.COORDINATES])}}


class TrajectoryOracle(OraclePart):
    """``trajectory:<scenario>`` for every named scenario, of a submission's ``simulate`` and
    of a trajectory CSV file (kind ``trajectory``)."""

    formats = (FileFormat(
        "trajectory", units=UNITS, columns=frozenset(REQUIRED_COLUMNS + RATE_COLUMNS)
        - {"t", "x", "y", "z", "x_d", "y_d"}),)

    def names(self, scenarios=None) -> list[str]:
        scen = ref.SCENARIO_NAMES if scenarios is None else tuple(scenarios)
        return [f"trajectory:{s}" for s in scen]

    def offers(self, name: str) -> bool:
        return name.startswith("trajectory:")

    def required(self, name: str) -> tuple[str, ...]:
        return ("simulate",)

    def run(self, impl, name: str, quick: bool = False, *, tier: str | None = None,
            params: RobotParams = PAPER, **kw) -> OracleCheck:
        return run_trajectory_check(impl, name.split(":", 1)[1], quick, tier=tier, params=params)

    def check_file(self, kind: str, path, *, scenario: str | None = None, quick: bool = False,
                   tier: str | None = None, params: RobotParams = PAPER,
                   **options) -> FileChecked:
        checks = trajectory_file_checks(path, scenario, quick=quick, tier=tier, params=params)
        return FileChecked(str(path), checks, quick=quick, robot=params.name)

    def file_samples(self, kind: str, path, *, scenario: str | None = None, **options) -> dict:
        return trajectory_file_samples(path, scenario)

    def file_scenario(self, kind: str, path) -> str | None:
        return read_trajectory_csv(path)["scenario"]


PART = TrajectoryOracle()
