"""The closed loop family's oracle part: a log file from any simulator, or a user's own
controller.

**Log file** (``crossval check closed-loop FILE --scenario NAME [--tier T] [--t-end S]``;
``crossval.oracle.check_closed_loop_file``, :func:`closed_loop_file_checks`;
:func:`write_closed_loop_log` writes one from a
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

Checks (pass/fail at the chosen tier of :mod:`crossval.grading.tiers`, default ``exact``;
every check carries its grade and each tier's horizon, as the trajectory checks do):

* ``closed_loop:path``: the horizontal distance of (x, y) to the exact reference's tracker at the
  same tick (R);
* ``closed_loop:<channel>`` for encoder, encoder_rate, gyro, accel, tracker: the largest
  absolute difference of the channel's components at each tick (encoder angles modulo 2 pi);
* ``closed_loop:completed``: the log reaches the horizon (the scenario's end, or ``t_end``); a
  shorter log is graded on its ticks and fails this check (incomplete, never a shorter pass).

The exact reference is the scenario on the closed loop's exact comparator (Pinocchio:
:func:`crossval.engines.closed_loop_comparator`; :func:`reference_run`: computed once per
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
import re
from pathlib import Path

import numpy as np

from crossval.closedloop.scenarios import get_closed_loop_scenario, run_scenario
from crossval.closedloop.sensors import CHANNELS
from crossval.closedloop.study import closed_loop_job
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
from crossval.foundations.params import PAPER
from crossval.grading import tiers as grading
from crossval.grading.bounds import tolerance
from crossval.grading.verdict import OracleCheck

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


def reference_run(scenario: str):
    """The exact reference of a closed-loop scenario (the closed loop's exact comparator,
    Pinocchio; the paper robot, the scenario's whole horizon), computed once per scenario per
    process."""
    sc = get_closed_loop_scenario(scenario)
    if sc.name not in _REFERENCES:
        from crossval.engines import closed_loop_comparator, get_engine

        _REFERENCES[sc.name] = run_scenario(sc.name, get_engine(closed_loop_comparator(), PAPER),
                                            PAPER)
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
        raise file_error(path, lineno, next(h for h in cells if cells.count(h) > 1), "column named twice")
    unknown = [h for h in cells if h not in COLUMNS]
    for col in COLUMNS:
        if col not in cells:
            hint = f"; the header has unknown columns {', '.join(unknown)}" if unknown else ""
            raise file_error(path, lineno, col, "missing column (required: " + ",".join(COLUMNS)
                       + hint + ")")
    return cells


def read_closed_loop_log(path, scenario: str | None = None) -> dict:
    """{"t": (n,), "obs": (n, 17) (columns :data:`COLUMNS` after t), "rows": [file line
    numbers], "header_row", "scenario": the comment's scenario=NAME or None}; DataFileError
    (file, row, column) for a file that cannot be used."""
    path = Path(path)
    text = read_text(path)
    header, header_row, file_scenario, data, rows = None, 0, None, [], []
    lines = text.splitlines()
    for lineno, s, cells in csv_lines(text):
        if cells is None:
            m = re.search(r"scenario\s*=\s*([A-Za-z0-9_]+)", s)
            if m and header is None:
                file_scenario = m.group(1)
            continue
        if header is None:
            header, header_row = _header(path, lineno, cells), lineno
            continue
        data.append(parse_row(path, lineno, header, cells))
        rows.append(lineno)
    check_header(path, header, len(lines), COLUMNS, file_scenario, scenario)
    arr = np.array(data, dtype=float).reshape(len(data), len(header))
    idx = [header.index(c) for c in COLUMNS]
    return {"t": arr[:, idx[0]], "obs": arr[:, idx[1:]], "rows": rows,
            "header_row": header_row, "scenario": file_scenario}


def _check_ticks(path, t, rows, header_row, t_end: float) -> None:
    """Rows at t_k = k/100, k = 1, 2, ... in order, within t_end, at least 2."""
    if len(t) < 2:
        raise file_error(path, rows[0] if rows else header_row, "t", f"{len(t)} data rows: the check "
                   f"needs at least 2 control ticks (t = 0.01, 0.02, ... s)")
    for i, (ti, row) in enumerate(zip(t, rows)):
        tk = (i + 1) / RATE_HZ
        if abs(ti - tk) > TIME_ATOL:
            raise file_error(path, row, "t", f"t = {float(ti)!r} s is not the control tick t_{i + 1} = "
                       f"{tk:g} s: the rows must be the {RATE_HZ:g}-Hz ticks t_k = k/{RATE_HZ:g} "
                       f"s, k = 1, 2, ... in order")
        if ti > t_end + TIME_ATOL:
            raise file_error(path, row, "t", f"t = {float(ti)!r} s is beyond the scenario's end "
                       f"({t_end:g} s)")


def _horizon(sc, t_end) -> float:
    if t_end is None:
        return float(sc.t_end)
    n = round(float(t_end) * RATE_HZ)
    if not (0 < t_end <= sc.t_end + TIME_ATOL and abs(n / RATE_HZ - t_end) <= TIME_ATOL):
        raise ParameterError(f"t_end: {t_end!r} s must be a whole number of control periods "
                             f"(0.01 s) in (0, {sc.t_end:g}] (the {sc.name} scenario's end)")
    return n / RATE_HZ


def _differences(name: str, sub: np.ndarray, ref: np.ndarray) -> np.ndarray:
    d = sub - ref
    return wrap_angle(d) if name == "encoder" else d


def _diagnose(name: str, cols, sub: np.ndarray, ref: np.ndarray, bound: float) -> str:
    """A swapped pair of columns, a column of the wrong sign or a constant offset that explains
    a failing channel ("" when none does)."""
    def fits(s):
        return bool(np.all(np.abs(_differences(name, s, ref)) <= bound))

    w = len(cols)
    for i in range(w):
        for j in range(i + 1, w):
            s = sub.copy()
            s[:, [i, j]] = s[:, [j, i]]
            if fits(s):
                return f"columns {cols[i]} and {cols[j]} swapped"
    for i in range(w):
        s = sub.copy()
        s[:, i] = -s[:, i]
        if fits(s):
            return f"column {cols[i]} has the wrong sign"
    d = _differences(name, sub, ref)
    med = np.median(d, axis=0)
    if fits(sub - med) and np.any(np.abs(med) > bound):
        i = int(np.argmax(np.abs(med)))
        return f"a constant offset of {med[i]:.3g} in column {cols[i]}"
    return ""


def _profile(t, err, tier: str) -> dict:
    tiers = grading.tier_horizons(t, err)
    bound = tiers[tier]["bound"]
    above = np.flatnonzero(~(np.where(np.isfinite(err), err, np.inf) <= bound))
    return {"tiers": tiers, "grade": grading.grade_of(tiers), "tier": tier, "bound": bound,
            "horizon_s": float(t[-1]), "n_samples": len(t),
            "first_divergence_s": float(t[above[0]]) if above.size else None,
            "series": grading.compact_series(t, {"error": err})}


def _graded_check(name, quantity, t, err, comp, cols, tier, source, diagnose) -> OracleCheck:
    """One graded check of the per-tick error ``err`` (n,); ``comp`` (n, w): the per-column
    absolute differences (the worst column is named); ``diagnose()``: the likely cause."""
    tol = grading.tier_tolerance(tier)
    err = np.where(np.isfinite(err), err, np.inf)
    k = int(np.argmax(err))
    col = cols[int(np.argmax(np.where(np.isfinite(comp[k]), comp[k], np.inf)))]
    prof = _profile(t, err, tier)
    value = float(err[k])
    first = prof["first_divergence_s"]
    chk = OracleCheck(
        f"closed_loop:{name}", "pass" if value <= tol.bound else "fail", value, tol.bound,
        tol.quantity, quantity, f"t = {t[k]:.4g} s, column {col}{source}",
        note="" if first is None else f"first divergence at t = {first:.4g} s",
        details={"profile": prof, "first_divergence_s": first, "horizon_s": float(t[-1]),
                 "n_samples": len(t), "per_column_max_error": {
                     c: float(np.max(comp[:, i])) for i, c in enumerate(cols)}})
    if not chk.passed:
        chk.diagnosis = diagnose()
    return chk


def closed_loop_checks(t, obs, ref, tier: str, source: str = "") -> list[OracleCheck]:
    """The path and channel checks of a log's ticks t (n,) and observations obs (n, 17)
    (:data:`COLUMNS` after t) against the reference run's ticks 1..n."""
    n = len(t)
    refobs = _obs_matrix(ref)[1:n + 1]
    bound = grading.tier_tolerance(tier).bound
    dxy = obs[:, :2] - refobs[:, :2]
    checks = [_graded_check(
        "path", "horizontal distance to the reference's tracker (R)", t,
        np.hypot(dxy[:, 0], dxy[:, 1]) / PAPER.R, np.abs(dxy), ("x", "y"), tier, source,
        lambda: _diagnose("path", ("x", "y"), obs[:, :2], refobs[:, :2], bound))]
    log_order = ("tracker", "encoder", "encoder_rate", "gyro", "accel")
    starts = dict(zip(log_order, np.cumsum([0] + [len(CHANNEL_COLUMNS[c]) for c in log_order])))
    for name, width, unit in CHANNELS:
        a = starts[name]
        sub, rv = obs[:, a:a + width], refobs[:, a:a + width]
        comp = np.abs(_differences(name, sub, rv))
        cols = CHANNEL_COLUMNS[name]
        checks.append(_graded_check(
            name, f"{name} ({unit})", t, np.max(comp, axis=1), comp, cols, tier, source,
            lambda name=name, cols=cols, sub=sub, rv=rv: _diagnose(name, cols, sub, rv, bound)))
    return checks


def _completed_check(t, horizon: float, source: str) -> OracleCheck:
    missing = round(horizon * RATE_HZ) - len(t)
    tol = tolerance("closed_loop_completed")
    status = "pass" if missing <= 0 else "fail"
    note = "" if missing <= 0 else (f"incomplete: the log ends at t = {t[-1]:.4g} s, the horizon "
                                    f"is {horizon:g} s (its ticks are graded; a shorter run is "
                                    "never a pass)")
    return OracleCheck("closed_loop:completed", status, float(max(missing, 0)), tol.bound,
                       tol.quantity, "control ticks missing", f"t = {t[-1]:.4g} s{source}",
                       note=note, details={"horizon_s": horizon, "last_tick_s": float(t[-1]),
                                           "n_ticks": len(t)},
                       diagnosis="" if missing <= 0 else "the run ended early or the log was "
                       "cut short (to check a shorter run on purpose, give its t_end)")


def closed_loop_file_checks(path, scenario: str, *, tier: str | None = None,
                            t_end: float | None = None) -> tuple[str, list[OracleCheck]]:
    """(the name the log is reported under, its checks): a closed-loop log file (module
    docstring) of ``scenario`` against the exact reference, pass/fail at ``tier`` (None:
    ``exact``), graded on every tier; ``t_end``: the horizon the log must reach (s, a whole
    number of ticks; None: the scenario's end)."""
    tier = grading.tier_name(tier)
    try:
        sc = get_closed_loop_scenario(scenario)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None
    horizon = _horizon(sc, t_end)
    data = read_closed_loop_log(path, sc.name)
    _check_ticks(path, data["t"], data["rows"], data["header_row"], float(sc.t_end))
    ref = reference_run(sc.name)
    m = int(np.searchsorted(data["t"], horizon + TIME_ATOL, side="right"))
    t, obs = data["t"][:m], data["obs"][:m]
    source = f" ({Path(path).name})"
    checks = [_completed_check(t, horizon, source)] + closed_loop_checks(t, obs, ref, tier, source)
    return f"{path} (closed loop {sc.name})", checks


def check_controller(controller_factory, scenario: str, engines=None, *,
                     t_end: float | None = None) -> dict:
    """A user's controller in closed loop on ``scenario`` on the exact model (the Lagrangian),
    the reference (Pinocchio) and every engine (``engines``: names; None: every engine whose
    package loads), by :func:`crossval.closedloop.study.closed_loop_job`.

    ``controller_factory(ClosedLoopScenario)`` returns a controller (``rate_hz``,
    ``reset(params, W_R_B0)``, ``__call__(obs) -> 4 torques``), a fresh one per model;
    ``t_end``: a shorter horizon (s). Returns {"scenario", "t_end", "reference", "models":
    {model: {"stopped", "tracking", "sensor_diff", "path_diff", "wall_time_s"}}, "not_run",
    "results" (the closed_loop_* CheckResult dicts, bounds from the tolerance table),
    "passed"}."""
    from crossval.engines import (
        available_engines,
        closed_loop_comparator,
        get_engine,
        reference_engine,
    )

    sc = get_closed_loop_scenario(scenario)
    if t_end is not None:
        sc = dataclasses.replace(sc, t_end=_horizon(sc, t_end))
    _check_factory(controller_factory, sc)
    names = [n for n, why in available_engines().items() if why is None] if engines is None \
        else list(engines)
    comparator = closed_loop_comparator()
    models = {name: get_engine(name, PAPER) for name in (reference_engine(), comparator)}
    for name in names:
        if name not in models:
            models[name] = get_engine(name, PAPER)
    out = closed_loop_job(sc, models, PAPER, controller_factory=controller_factory)
    keep = ("stopped", "tracking", "sensor_diff", "path_diff", "wall_time_s")
    return {"scenario": sc.name, "t_end": sc.t_end, "reference": comparator,
            "models": {m: {k: e[k] for k in keep} for m, e in out["models"].items()},
            "not_run": out["not_run"], "results": out["results"],
            "passed": all(r["passed"] for r in out["results"])}


def _check_factory(factory, sc) -> None:
    """ParameterError (one line) unless ``factory(sc)`` gives a controller."""
    if not callable(factory):
        raise ParameterError(f"controller_factory: {factory!r} is not callable")
    ctrl = factory(sc)
    missing = [a for a in ("rate_hz", "reset", "__call__") if not hasattr(ctrl, a)]
    if missing:
        raise ParameterError(f"controller_factory({sc.name!r}) returned {type(ctrl).__name__}, "
                             f"not a controller (missing {', '.join(missing)})")


class ClosedLoopOracle(OraclePart):
    """The closed-loop log files (kind ``closed-loop``); :func:`check_controller` and
    :func:`write_closed_loop_log` are offered from :mod:`crossval.oracle`."""

    formats = (FileFormat("closed-loop", units=UNITS,
                          columns=frozenset(COLUMNS) - {"t", "x", "y", "z"}),)

    def check_file(self, kind: str, path, *, scenario: str, tier: str | None = None,
                   t_end: float | None = None, **options) -> FileChecked:
        name, checks = closed_loop_file_checks(path, scenario, tier=tier, t_end=t_end)
        return FileChecked(name, checks)

    def file_scenario(self, kind: str, path) -> str | None:
        return read_closed_loop_log(path)["scenario"]

    def public(self) -> dict:
        return {"check_controller": check_controller,
                "write_closed_loop_log": write_closed_loop_log}


PART = ClosedLoopOracle()
