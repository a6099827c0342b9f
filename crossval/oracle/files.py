"""Checking an implementation in any language: trajectory CSV and matrices JSON files.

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

Matrices JSON (``crossval check --matrices FILE.json``; the export's ``oracle.json`` is one)::

    {"configurations": [{"name": "...", "q": [9], "qd": [9], "M": [[9] x 9], "bias": [9],
                         "gravity": [9], "energy": x (optional),
                         "constraint_matrix": [[9] x 2] (optional)}, ...]}

The reference is evaluated at each file's own q, qd (copy the export's to cover the oracle's
near-singular and symmetric configurations). A file that cannot be used raises
:class:`crossval.errors.DataFileError` with one line naming the file and the row and column
where the error has them (for JSON: the configuration index as the row, the field as the
column): ``<file>: row 4, column x: 'abc' is not a number``, ``<file>: cannot read the file (No
such file or directory)``.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from crossval.errors import DataFileError, ParameterError
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.scenarios import SCENARIOS, get_scenario
from crossval.grading import reference as ref
from crossval.grading import tiers as grading
from crossval.oracle.checks import OracleCheck, Report, matrix_check, trajectory_check

UNITS = "rad, R, s"
REQUIRED_COLUMNS = ("t",) + ref.COORDINATES
RATE_COLUMNS = tuple(f"{c}_d" for c in ref.COORDINATES)
EXTRA_COLUMNS = ("energy", "work", "normal_force")
#: Largest accepted spacing of a trajectory file's samples (s); see the module docstring.
MAX_SPACING = 0.05
#: Time tolerance of the grid rule (s): the first sample within it of 0, the last of t_end.
TIME_ATOL = 1e-9


def _err(path, row, column, what) -> DataFileError:
    """``"<path>: row R, column C: <what>"``; a row or column given as ``"-"`` (the error has
    none) is left out."""
    where = ", ".join(f"{name} {v}" for name, v in (("row", row), ("column", column))
                      if v != "-")
    return DataFileError(f"{path}: {where}: {what}" if where else f"{path}: {what}")


def _unreadable(path, exc: Exception) -> DataFileError:
    """``"<path>: cannot read the file (<reason>)"``: the OS's reason (No such file or
    directory, Permission denied, Is a directory) or that the file is not UTF-8 text."""
    reason = ("not UTF-8 text" if isinstance(exc, UnicodeDecodeError)
              else getattr(exc, "strerror", None) or type(exc).__name__)
    return DataFileError(f"{path}: cannot read the file ({reason})")


def parse_row(path, lineno: int, header: list[str], cells: list[str]) -> list[float]:
    """One data row of a CSV file: a finite float per header column; a one-line DataFileError
    naming the file, row and column otherwise."""
    if len(cells) != len(header):
        raise _err(path, lineno, "-", f"{len(cells)} values, the header names {len(header)}")
    vals = []
    for name, cell in zip(header, cells):
        try:
            v = float(cell)
        except ValueError:
            raise _err(path, lineno, name, f"{cell!r} is not a number") from None
        if not math.isfinite(v):
            raise _err(path, lineno, name, f"{cell} (NaN or infinity)")
        vals.append(v)
    return vals


def read_text(path: Path) -> str:
    """The file's text (UTF-8); a one-line DataFileError naming the file otherwise."""
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise _unreadable(path, exc) from None


def read_trajectory_csv(path, scenario: str | None = None) -> dict:
    """{"t": (n,), "columns": {name: (n,)}, "scenario": str | None, "rows": [file line numbers]}"""
    path = Path(path)
    text = read_text(path)
    lines = text.splitlines()
    units_seen, file_scenario, header, header_row = None, None, None, 0
    file_robot = None
    data, rows = [], []
    for lineno, line in enumerate(lines, start=1):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            m = re.search(r"units:\s*([^;]*)", s)
            if m:
                units_seen = m.group(1).strip()
                if re.sub(r"\s+", "", units_seen) != re.sub(r"\s+", "", UNITS):
                    raise _err(path, lineno, "-", f"units header says {units_seen!r}; expected "
                               f"{UNITS!r} (angles in rad, lengths in R, time in s)")
            m = re.search(r"scenario\s*=\s*([A-Za-z0-9_]+)", s)
            if m:
                file_scenario = m.group(1)
            m = re.match(r"#\s*robot\s+'([A-Za-z0-9_]+)'", s)
            if m:
                file_robot = m.group(1)
            continue
        cells = [c.strip() for c in s.split(",")]
        if header is None:
            header, header_row = cells, lineno
            if units_seen is None:
                raise _err(path, lineno, "-", f"no units header before the column names; "
                           f"expected a comment line '# units: {UNITS}'")
            if len(set(header)) != len(header):
                dup = next(h for h in header if header.count(h) > 1)
                raise _err(path, lineno, dup, "column named twice")
            for col in REQUIRED_COLUMNS:
                if col not in header:
                    raise _err(path, lineno, col, "missing column (required: "
                               + ",".join(REQUIRED_COLUMNS) + ")")
            continue
        data.append(parse_row(path, lineno, header, cells))
        rows.append(lineno)
    if header is None:
        raise _err(path, len(lines), "-", "no column header row (expected "
                   + ",".join(REQUIRED_COLUMNS) + ")")
    if scenario is not None and file_scenario is not None and file_scenario != scenario:
        raise _err(path, 1, "-", f"the header says scenario={file_scenario}, checked as {scenario}")
    arr = np.array(data, dtype=float).reshape(len(data), len(header))
    return {"t": arr[:, header.index("t")] if len(data) else np.zeros(0),
            "columns": {h: arr[:, i] for i, h in enumerate(header)},
            "scenario": file_scenario, "robot": file_robot, "rows": rows,
            "header_row": header_row}


def _check_times(path, t, rows, header_row, t_end: float) -> None:
    """The time-grid rule of the module docstring; DataFileError (file, row, column t)."""
    if len(t) == 0:
        raise _err(path, header_row, "t", "the file has no data rows (samples from t = 0 s, at "
                   f"most {MAX_SPACING} s apart, are needed)")
    if abs(t[0]) > TIME_ATOL:
        raise _err(path, rows[0], "t", f"the first sample is at t = {float(t[0])!r} s; the "
                   f"samples must start at t = 0 (to {TIME_ATOL:g} s)")
    for k in range(1, len(t)):
        if t[k] <= t[k - 1]:
            raise _err(path, rows[k], "t", f"t = {float(t[k])!r} s does not increase (the row "
                       f"before has t = {float(t[k - 1])!r} s)")
        if t[k] > t_end + TIME_ATOL:
            raise _err(path, rows[k], "t", f"t = {float(t[k])!r} s is beyond the scenario's end "
                       f"({t_end:g} s)")
        if t[k] - t[k - 1] > MAX_SPACING + TIME_ATOL:
            raise _err(path, rows[k], "t", f"t jumps from {float(t[k - 1])!r} to {float(t[k])!r} "
                       f"s; samples must be at most {MAX_SPACING} s apart")
    if len(t) < 2:
        raise _err(path, rows[0], "t", "only the sample at t = 0: the check needs samples after "
                   f"it (at most {MAX_SPACING} s apart)")


def _reference_at(scenario, traj, t, params):
    """The reference at the file's times t: the cached 0.01-s reference where every t is one of
    its grid times (to 1e-12 s), else the same integration evaluated at t itself."""
    k = np.rint(np.asarray(t) / ref.SAMPLE_DT).astype(int)
    if k[-1] < len(traj.t) and np.all(np.abs(traj.t[k] - t) <= 1e-12):
        return SimpleNamespace(t=traj.t[k], q=traj.q[k], qd=traj.qd[k], energy=traj.energy[k],
                               work=traj.work[k], normal_force=traj.normal_force[k])
    return grading.reference_at(scenario, t, params)


def check_trajectory_file(path, scenario: str | None = None, *, quick: bool = False,
                          tier: str | None = None, params: RobotParams = PAPER) -> Report:
    """Check a trajectory CSV (format above) against the scenario's reference over its
    horizon, capped at the check horizon; ``scenario`` None: the file header's
    ``scenario=NAME``; ``tier``: the pass/fail tier (:mod:`crossval.grading.tiers`; None:
    "exact"); every check carries its grade and per-tier horizons."""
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
            raise _err(path, 1, "-", f"the header's scenario={scenario} is not a known scenario "
                       f"({', '.join(SCENARIOS)})")
    if data.get("robot") not in (None, params.name):
        raise _err(path, 1, "-", f"the header says robot '{data['robot']}', checked against robot "
                   f"'{params.name}' (give its parameter file: --params FILE.toml)")
    sc = get_scenario(scenario)
    t_all, rows = data["t"], data["rows"]
    _check_times(path, t_all, rows, data["header_row"], float(sc.t_end))
    traj, n = ref.scenario_reference(scenario, quick, params=params)
    if n < 2:
        return Report(implementation=str(path), checks=[OracleCheck(
            f"trajectory:{scenario}", "skip", note=f"the reference of robot {params.name!r} "
            f"leaves the ground at t = {traj.lift_off_time} s: no sample to check")],
            quick=quick, robot=params.name)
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
    chk = trajectory_check(scenario, t, Q, QD, reft, m, source=f" ({Path(path).name})",
                           extra_columns=extra, tier=tier, lift_off=lift_off, params=params)
    return Report(implementation=str(path), checks=[chk], quick=quick, robot=params.name)


# -- matrices -------------------------------------------------------------------------------
class _Config:
    def __init__(self, name, q, qd, note):
        self.name, self.q, self.qd, self.note = name, q, qd, note


def _array(path, row, column, value, shape):
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise _err(path, row, column, f"expected numbers of shape {shape}") from None
    if arr.shape != shape:
        raise _err(path, row, column, f"expected shape {shape}, got {arr.shape}")
    bad = np.argwhere(~np.isfinite(arr))
    if len(bad):  # not bad.size: a 0-d array's hit has no coordinates (shape (1, 0))
        raise _err(path, row, column, f"NaN or infinity at index {tuple(int(i) for i in bad[0])}")
    return arr


def read_matrices_json(path, robot: str | None = None) -> list[dict]:
    """The configurations of a matrices JSON file; ``robot``: the name of the robot it is
    checked against (a file whose top-level ``params.name`` says another robot is refused)."""
    path = Path(path)
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise _unreadable(path, exc) from None
    except json.JSONDecodeError as exc:
        raise _err(path, exc.lineno, exc.colno, f"not valid JSON ({exc.msg})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("configurations"), list) \
            or not doc["configurations"]:
        raise _err(path, "-", "configurations", "expected an object with a non-empty list "
                   "'configurations'")
    named = doc.get("params", {}).get("name") if isinstance(doc.get("params"), dict) else None
    if robot is not None and named is not None and named != robot:
        raise _err(path, "-", "params", f"the file is for robot {named!r}, checked against robot "
                   f"{robot!r} (give its parameter file: --params FILE.toml)")
    out = []
    for k, c in enumerate(doc["configurations"]):
        row = f"{k} (configurations[{k}])"
        if not isinstance(c, dict):
            raise _err(path, row, "-", "expected an object")
        entry = {"name": str(c.get("name", f"#{k}"))}
        for fld, shape, required in (("q", (9,), True), ("qd", (9,), True), ("M", (9, 9), True),
                                     ("bias", (9,), True), ("gravity", (9,), True),
                                     ("energy", (), False), ("constraint_matrix", (2, 9), False)):
            if fld not in c:
                if required:
                    raise _err(path, row, fld, "missing field")
                continue
            entry[fld] = _array(path, row, fld, c[fld], shape)
        if abs(math.sin(entry["q"][1])) < 1e-6:
            raise _err(path, row, "q", f"theta = {entry['q'][1]:.3g} is at gimbal lock")
        out.append(entry)
    return out


def check_matrices_file(path, *, params: RobotParams = PAPER) -> Report:
    """Check M, bias, G (and energy, constraint_matrix where every configuration has them;
    energy only with at least 2 configurations) of a matrices JSON file (format above) against
    the reference of the robot ``params`` at the file's configurations."""
    entries = read_matrices_json(path, params.name)
    configs = [_Config(e["name"], e["q"], e["qd"], f"row {k} of {Path(path).name}")
               for k, e in enumerate(entries)]
    checks = []
    for kind, fld in (("mass_matrix", "M"), ("bias", "bias"), ("gravity", "gravity"),
                      ("energy", "energy"), ("constraint", "constraint_matrix")):
        if not all(fld in e for e in entries):
            checks.append(OracleCheck(kind, "skip", note=f"'{fld}' not in every configuration"))
            continue
        if kind == "energy" and len(entries) < 2:  # one offset c would absorb any error
            checks.append(OracleCheck(kind, "skip", note="energy is compared up to a constant: "
                                      "it needs at least 2 configurations"))
            continue
        checks.append(matrix_check(kind, [e[fld] for e in entries], configs, params=params))
    return Report(implementation=str(path), checks=checks, robot=params.name)

