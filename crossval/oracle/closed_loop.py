"""Checking closed-loop work: a log file from any simulator, or a user's own controller.

**Log file** (``crossval check closed-loop FILE --scenario NAME [--tier T] [--t-end S]``;
:func:`check_closed_loop_file`; :func:`write_closed_loop_log` writes one from a
:class:`~crossval.closedloop.loop.ClosedLoopRun`): the user's simulator runs crossval's
reference controller (:mod:`crossval.closedloop.controllers`, the scenario's, at 100 Hz, the
sensors of :mod:`crossval.closedloop.sensors` noise-free) on a named closed-loop scenario
(``line``, ``turn``, ``stop``, ``disturbance``: :mod:`crossval.closedloop.scenarios`) and logs
what the controller saw at every control tick::

    # crossval closed-loop log v1; scenario=line; units: rad, rad/s, R, s
    t,x,y,z,encoder1,...,encoder4,encoder_rate1,...,encoder_rate4,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z
    0.01,...

* lines starting with ``#`` are comments; a ``scenario=NAME`` in them must match the scenario
  checked;
* the first other line names the columns, exactly these (any order; other columns are ignored):
  ``t`` (s); ``x, y, z``: the tracker, the shell centre's world position (R; z up);
  ``encoder1..4``: the pendulum angles relative to the shell (rad); ``encoder_rate1..4``: their
  rates (rad/s); ``gyro_x, gyro_y, gyro_z``: the shell's angular velocity in the body frame
  (rad/s); ``accel_x, accel_y, accel_z``: the accelerometer's specific force in the body frame
  (R/s^2; the 1-ms delta-velocity IMU at the body-fixed offset of
  :data:`~crossval.closedloop.sensors.IMU_OFFSET`, gravity removed);
* one row per control tick t_k = k / 100 s, k = 1, 2, ..., n in order (to 1e-9 s), t_n at most
  the scenario's end, at least 2 rows; every value a finite number.

Checks (pass/fail at the chosen tier of :mod:`crossval.oracle.grading`, default ``exact``;
every check carries its grade and each tier's horizon, as the trajectory checks do):

* ``closed_loop:path``: the horizontal distance of (x, y) to the exact reference's tracker at the
  same tick (R);
* ``closed_loop:<channel>`` for encoder, encoder_rate, gyro, accel, tracker: the largest
  absolute difference of the channel's components at each tick (encoder angles modulo 2 pi);
* ``closed_loop:completed``: the log reaches the horizon (the scenario's end, or ``t_end``); a
  shorter log is graded on its ticks and fails this check (incomplete, never a shorter pass).

The exact reference is the scenario on Pinocchio (:func:`reference_run`: computed once per
scenario per process). A file that cannot be used raises a one-line
:class:`~crossval.errors.DataFileError` naming the file, row and column; an unknown scenario or
tier a :class:`~crossval.errors.ParameterError`.

**A user's controller** (:func:`check_controller`): the factory's controller runs the scenario
in closed loop on the exact model (the Lagrangian), the reference (Pinocchio) and every engine
(:func:`crossval.closedloop.study.closed_loop_job`); the result gives each model's tracking
error and its sensor and path agreement with the reference.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np

from crossval.closedloop.compare import sensor_differences
from crossval.closedloop.plants import LAGRANGIAN
from crossval.closedloop.scenarios import get_closed_loop_scenario, run_scenario
from crossval.closedloop.sensors import CHANNELS
from crossval.closedloop.study import REFERENCE, closed_loop_job
from crossval.errors import DataFileError, ParameterError
from crossval.foundations.conventions import wrap_angle
from crossval.foundations.params import PAPER
from crossval.oracle import grading
from crossval.oracle.bounds import tolerance
from crossval.oracle.checks import OracleCheck, Report

#: The control rate of a log file (Hz) and its tick grid's time tolerance (s).
RATE_HZ = 100.0
TIME_ATOL = 1e-9
TRACKER_COLUMNS = ("x", "y", "z")
#: The columns of each channel of :data:`~crossval.closedloop.sensors.CHANNELS`.
CHANNEL_COLUMNS = {
    "encoder": tuple(f"encoder{i}" for i in range(1, 5)),
    "encoder_rate": tuple(f"encoder_rate{i}" for i in range(1, 5)),
    "gyro": ("gyro_x", "gyro_y", "gyro_z"),
    "accel": ("accel_x", "accel_y", "accel_z"),
    "tracker": TRACKER_COLUMNS,
}
COLUMNS = ("t",) + TRACKER_COLUMNS + tuple(
    c for name in ("encoder", "encoder_rate", "gyro", "accel") for c in CHANNEL_COLUMNS[name])
UNITS = "rad, rad/s, R, s"

_REFERENCES: dict = {}


def _err(path, row, column, what) -> DataFileError:
    return DataFileError(f"{path}: row {row}, column {column}: {what}")


def reference_run(scenario: str):
    """The exact reference of a closed-loop scenario (Pinocchio, the paper robot, the scenario's
    whole horizon), computed once per scenario per process."""
    sc = get_closed_loop_scenario(scenario)
    if sc.name not in _REFERENCES:
        from crossval.engines import get_engine

        _REFERENCES[sc.name] = run_scenario(sc.name, get_engine(REFERENCE, PAPER), PAPER)
    return _REFERENCES[sc.name]


def _obs_matrix(run) -> np.ndarray:
    """(n+1, 17) observations reordered to the log's columns after t (tracker first)."""
    return np.column_stack([run.obs[:, 14:17], run.obs[:, :14]])


def write_closed_loop_log(run, path) -> Path:
    """Write a :class:`~crossval.closedloop.loop.ClosedLoopRun` (at 100 Hz) as a log file
    (module docstring): ticks 1..n, every value at full precision (``repr``)."""
    t = np.asarray(run.t, dtype=float)
    k = np.arange(len(t))
    if len(t) < 2 or np.any(np.abs(t - k / RATE_HZ) > TIME_ATOL):
        raise ParameterError(f"write_closed_loop_log: run {run.model}/{run.scenario}: its ticks "
                             f"are not the {RATE_HZ:g}-Hz grid t_k = k/{RATE_HZ:g} s")
    obs = _obs_matrix(run)
    lines = [f"# crossval closed-loop log v1; scenario={run.scenario}; units: {UNITS}; "
             f"model {run.model}", ",".join(COLUMNS)]
    for i in range(1, len(t)):
        lines.append(",".join([repr(i / RATE_HZ)] + [repr(float(v)) for v in obs[i]]))
    path = Path(path)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _header(path, lineno, cells) -> list:
    if len(set(cells)) != len(cells):
        raise _err(path, lineno, next(h for h in cells if cells.count(h) > 1), "column named twice")
    unknown = [h for h in cells if h not in COLUMNS]
    for col in COLUMNS:
        if col not in cells:
            hint = f"; the header has unknown columns {', '.join(unknown)}" if unknown else ""
            raise _err(path, lineno, col, "missing column (required: " + ",".join(COLUMNS)
                       + hint + ")")
    return cells


def _row(path, lineno, header, cells) -> list:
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


def read_closed_loop_log(path, scenario: str | None = None) -> dict:
    """{"t": (n,), "obs": (n, 17) (columns :data:`COLUMNS` after t), "rows": [file line
    numbers], "header_row", "scenario": the comment's scenario=NAME or None}; DataFileError
    (file, row, column) for a file that cannot be used."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFileError(f"{path}: row -, column -: cannot read the file "
                            f"({type(exc).__name__})") from None
    header, header_row, file_scenario, data, rows = None, 0, None, [], []
    lines = text.splitlines()
    for lineno, line in enumerate(lines, start=1):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            m = re.search(r"scenario\s*=\s*([A-Za-z0-9_]+)", s)
            if m and header is None:
                file_scenario = m.group(1)
            continue
        cells = [c.strip() for c in s.split(",")]
        if header is None:
            header, header_row = _header(path, lineno, cells), lineno
            continue
        data.append(_row(path, lineno, header, cells))
        rows.append(lineno)
    if header is None:
        raise _err(path, len(lines), "-", "no column header row (expected "
                   + ",".join(COLUMNS) + ")")
    if scenario is not None and file_scenario not in (None, scenario):
        raise _err(path, 1, "-", f"the header says scenario={file_scenario}, checked as {scenario}")
    arr = np.array(data, dtype=float).reshape(len(data), len(header))
    idx = [header.index(c) for c in COLUMNS]
    return {"t": arr[:, idx[0]], "obs": arr[:, idx[1:]], "rows": rows,
            "header_row": header_row, "scenario": file_scenario}


def _check_ticks(path, t, rows, header_row, t_end: float) -> None:
    """Rows at t_k = k/100, k = 1, 2, ... in order, within t_end, at least 2."""
    if len(t) < 2:
        raise _err(path, rows[0] if rows else header_row, "t", f"{len(t)} data rows: the check "
                   f"needs at least 2 control ticks (t = 0.01, 0.02, ... s)")
    for i, (ti, row) in enumerate(zip(t, rows)):
        tk = (i + 1) / RATE_HZ
        if abs(ti - tk) > TIME_ATOL:
            raise _err(path, row, "t", f"t = {float(ti)!r} s is not the control tick t_{i + 1} = "
                       f"{tk:g} s: the rows must be the {RATE_HZ:g}-Hz ticks t_k = k/{RATE_HZ:g} "
                       f"s, k = 1, 2, ... in order")
        if ti > t_end + TIME_ATOL:
            raise _err(path, row, "t", f"t = {float(ti)!r} s is beyond the scenario's end "
                       f"({t_end:g} s)")


def _horizon(sc, t_end) -> float:
    if t_end is None:
        return float(sc.t_end)
    n = round(float(t_end) * RATE_HZ)
    if not (0 < t_end <= sc.t_end + TIME_ATOL and abs(n / RATE_HZ - t_end) <= TIME_ATOL):
        raise ParameterError(f"t_end: {t_end!r} s must be a whole number of control periods "
                             f"(0.01 s) in (0, {sc.t_end:g}] (the {sc.name} scenario's end)")
    return n / RATE_HZ
