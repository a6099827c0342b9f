"""Checking an implementation in any language: trajectory CSV and matrices JSON files.

Trajectory CSV (the export's format; ``crossval check --trajectory FILE.csv --scenario NAME``)::

    # crossval oracle data v1; scenario=paper_free; units: rad, R, s
    t,phi,theta,psi,x,y,a1,a2,a3,a4[,phi_d,...,a4_d][,energy,work,normal_force]
    0,0,1.5707963267948966,0,0,0,0,0,0,0
    0.01,...

* lines starting with ``#`` are comments; one must declare ``units: rad, R, s`` (angles in rad,
  lengths in shell radii R, time in s); a ``scenario=NAME`` in them must match ``--scenario``;
* the first other line names the columns (any order; extra columns are ignored): ``t`` and the
  nine coordinates are required, the rates ``<name>_d`` optional;
* the rows are the times t_k = k * 0.01 s from 0 (to 1e-9 s) at least up to the scenario's
  check horizon (its whole horizon, or until just before lift-off; see
  :mod:`crossval.oracle.reference`); every value finite.

Matrices JSON (``crossval check --matrices FILE.json``; the export's ``oracle.json`` is one)::

    {"configurations": [{"name": "...", "q": [9], "qd": [9], "M": [[9] x 9], "bias": [9],
                         "gravity": [9], "energy": x (optional),
                         "constraint_matrix": [[9] x 2] (optional)}, ...]}

The reference is evaluated at each file's own q, qd (copy the export's to cover the oracle's
near-singular and symmetric configurations). A file that cannot be used raises
:class:`crossval.errors.DataFileError` with one line naming the file, row and column (for JSON:
the configuration index as the row, the field as the column).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from crossval.errors import DataFileError
from crossval.foundations.scenarios import SCENARIOS, get_scenario
from crossval.oracle import reference as ref
from crossval.oracle.checks import OracleCheck, Report, matrix_check, trajectory_check

UNITS = "rad, R, s"
REQUIRED_COLUMNS = ("t",) + ref.COORDINATES
RATE_COLUMNS = tuple(f"{c}_d" for c in ref.COORDINATES)
EXTRA_COLUMNS = ("energy", "work", "normal_force")


def _err(path, row, column, what) -> DataFileError:
    return DataFileError(f"{path}: row {row}, column {column}: {what}")


def read_trajectory_csv(path, scenario: str | None = None) -> dict:
    """{"t": (n,), "columns": {name: (n,)}, "scenario": str | None, "rows": [file line numbers]}"""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFileError(f"{path}: row -, column -: cannot read the file "
                            f"({type(exc).__name__})") from None
    lines = text.splitlines()
    units_seen, file_scenario, header, header_row = None, None, None, 0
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
        data.append(vals)
        rows.append(lineno)
    if header is None:
        raise _err(path, len(lines), "-", "no column header row (expected "
                   + ",".join(REQUIRED_COLUMNS) + ")")
    if scenario is not None and file_scenario is not None and file_scenario != scenario:
        raise _err(path, 1, "-", f"the header says scenario={file_scenario}, checked as {scenario}")
    arr = np.array(data, dtype=float).reshape(len(data), len(header))
    return {"t": arr[:, header.index("t")] if len(data) else np.zeros(0),
            "columns": {h: arr[:, i] for i, h in enumerate(header)},
            "scenario": file_scenario, "rows": rows, "header_row": header_row}


def check_trajectory_file(path, scenario: str, *, quick: bool = False) -> Report:
    """Check a trajectory CSV (format above) against the scenario's reference."""
    if scenario not in SCENARIOS:
        get_scenario(scenario)  # ParameterError naming the known scenarios
    data = read_trajectory_csv(path, scenario)
    traj, n = ref.scenario_reference(scenario, quick)
    t_ref = traj.t[:n]
    t = data["t"]
    rows = data["rows"]
    for k in range(min(len(t), n)):
        if abs(t[k] - t_ref[k]) > 1e-9:
            raise _err(path, rows[k], "t", f"t = {float(t[k])!r}, expected {float(t_ref[k])!r} (samples every "
                       f"{ref.SAMPLE_DT} s from 0)")
    if len(t) < n:
        last = rows[-1] if rows else data["header_row"]
        have = f"ends at t = {t[-1]:.6g} s" if len(t) else "has no data rows"
        raise _err(path, last, "t", f"the time grid {have}; the check needs {n} samples, "
                   f"t = 0 to {t_ref[-1]:.6g} s every {ref.SAMPLE_DT} s")
    cols = data["columns"]
    Q = np.column_stack([cols[c][:n] for c in ref.COORDINATES])
    QD = (np.column_stack([cols[c][:n] for c in RATE_COLUMNS])
          if all(c in cols for c in RATE_COLUMNS) else None)
    extra = {}
    for c in EXTRA_COLUMNS:
        if c in cols:
            refvals = {"energy": traj.energy, "work": traj.work,
                       "normal_force": traj.normal_force}[c]
            if c == "energy":  # any zero of potential energy
                v = cols[c][:n]
                extra[c] = (v - v[0] + refvals[0], refvals)
            else:
                extra[c] = (cols[c][:n], refvals)
    chk = trajectory_check(scenario, t_ref, Q, QD, traj, n, source=f" ({Path(path).name})",
                           extra_columns=extra)
    return Report(implementation=str(path), checks=[chk], quick=quick)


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


def read_matrices_json(path) -> list[dict]:
    path = Path(path)
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise DataFileError(f"{path}: row -, column -: cannot read the file "
                            f"({type(exc).__name__})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        line = getattr(exc, "lineno", "-")
        col = getattr(exc, "colno", "-")
        raise DataFileError(f"{path}: row {line}, column {col}: not valid JSON "
                            f"({getattr(exc, 'msg', type(exc).__name__)})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("configurations"), list) \
            or not doc["configurations"]:
        raise _err(path, "-", "configurations", "expected an object with a non-empty list "
                   "'configurations'")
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


def check_matrices_file(path) -> Report:
    """Check M, bias, G (and energy, constraint_matrix where every configuration has them;
    energy only with at least 2 configurations) of a matrices JSON file (format above) against
    the reference at the file's configurations."""
    entries = read_matrices_json(path)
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
        checks.append(matrix_check(kind, [e[fld] for e in entries], configs))
    return Report(implementation=str(path), checks=checks)
