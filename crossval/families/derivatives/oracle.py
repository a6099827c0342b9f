"""The derivatives family's oracle part: a submission's derivatives of the constrained rolling
dynamics qdd(q, qd, tau), graded against the exact ones at the reference configurations.

A submission takes part through optional methods (a missing one is a skip, never a pass)::

    acceleration_derivatives(q, qd, tau) -> {"dqdd_dq": (9, 9), "dqdd_dqd": (9, 9),
                                             "dqdd_dtau": (9, 4)}
    mass_matrix_derivative(q) -> (9, 9, 9)

in paper coordinates (q = [phi, theta, psi, x, y, a1..a4], qd = dq/dt, tau (4,) the motor
torques on a1..a4): row = the acceleration component, column = the coordinate differentiated
(``dqdd_dq[k, l] = d qdd_k / d q_l``); ``dM[k, j, l] = d M_kj / d q_l``. qdd is the
constrained rolling dynamics of ``M qdd + V + G = A^T lambda + F``, A qd = 0
(:func:`crossval.lagrangian.derivatives.acceleration_derivatives`). An object with those
three attributes (``AccelerationDerivatives``) is accepted too.

Checks: ``derivatives:acceleration`` at every reference configuration
(:func:`crossval.grading.reference.configurations`) with the seeded torques of
:func:`torques`, and ``derivatives:mass_matrix``. The error is
:mod:`crossval.grading.diagnose_derivatives`' measure (relative, per block; the worst over the
blocks and configurations), graded on the oracle's tiers (:mod:`crossval.grading.tiers`:
exact 1e-7, tight_contact 1e-5, contact 1e-3, qualitative 1e-1); pass/fail is at the chosen
tier. A failure names its likely cause (transposed, constraint projection missing, a
finite-difference step too large or too small, a dropped term, the velocity map's derivative
missing: :mod:`crossval.grading.diagnose_derivatives`).

Derivatives JSON (``crossval check --derivatives FILE.json``, or ``crossval check FILE`` by its
top-level key ``derivatives``)::

    {"derivatives": [{"name": "...", "q": [9], "qd": [9], "tau": [4],
                      "dqdd_dq": [[9] x 9], "dqdd_dqd": [[9] x 9], "dqdd_dtau": [[4] x 9],
                      "dM": [[[9] x 9] x 9] (optional)}, ...]}

The export's ``oracle.json`` is one too: each of its ``configurations`` carries its reference
``derivatives`` ({"tau", "qdd", "dqdd_dq", "dqdd_dqd", "dqdd_dtau", "dM"}), read with the
configuration's q, qd. The reference is evaluated at each entry's own q, qd, tau. A file that
cannot be used raises :class:`crossval.errors.DataFileError`, one line naming the file, the
configuration (row) and the field (column).
"""

from __future__ import annotations

import json
import math
import time
from functools import lru_cache
from pathlib import Path

import numpy as np

from crossval.families.base import FileChecked, FileFormat, OraclePart
from crossval.families.common.submissions import (
    FileConfiguration,
    file_error,
    json_array,
    unreadable,
)
from crossval.foundations.params import PAPER, RobotParams
from crossval.grading import diagnose
from crossval.grading import diagnose_derivatives as dd
from crossval.grading import reference as ref
from crossval.grading import tiers as grading
from crossval.grading.bounds import bound
from crossval.grading.verdict import OracleCheck, _failure_text
from crossval.lagrangian import derivatives as D

#: The check names, in order.
DERIVATIVE_CHECKS = ("derivatives:acceleration", "derivatives:mass_matrix")
#: The submission's method each check calls.
METHODS = {"derivatives:acceleration": "acceleration_derivatives",
           "derivatives:mass_matrix": "mass_matrix_derivative"}
#: Seed of the torques at the reference configurations (:func:`torques`).
TORQUE_SEED = 20164
#: The diagnosis bound's row of the tolerance table.
DIAGNOSIS_ROW = "derivatives_diagnosis"


@lru_cache(maxsize=8)
def _torques(params: RobotParams) -> dict[str, tuple]:
    rng = np.random.default_rng(TORQUE_SEED)
    unit = params.m * params.g * params.r_p  # a bob's gravity torque
    return {c.name: tuple(float(v) for v in unit * rng.normal(size=4))
            for c in ref.CONFIGURATIONS}


def torques(configs, params: RobotParams = PAPER) -> list[np.ndarray]:
    """The torques (4,) at each reference configuration: ``numpy.random.default_rng(
    TORQUE_SEED).normal(size=4)`` per configuration of :data:`crossval.grading.reference.
    CONFIGURATIONS` in order, times m g r_p (a bob's gravity torque); the quick set's are the
    full set's."""
    table = _torques(params)
    return [np.array(table[c.name]) for c in configs]


def _label(c) -> str:
    return f"config {c.name!r} ({c.note})"


def _blocks(out) -> dict[str, np.ndarray]:
    """The three blocks of what ``acceleration_derivatives`` returned (a mapping or an object
    with those attributes), each checked for shape and finiteness (ValueError naming it)."""
    got = {}
    for b in dd.BLOCKS:
        v = out[b] if isinstance(out, dict) else getattr(out, b)
        arr = np.asarray(v, dtype=float)
        if arr.shape != dd.SHAPES[b]:
            hint = " (transposed? row = the acceleration component)" \
                if arr.shape == dd.SHAPES[b][::-1] and arr.shape[0] != arr.shape[1] else ""
            raise ValueError(f"{b} has shape {arr.shape}, expected {dd.SHAPES[b]}{hint}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{b} has NaN or infinity")
        got[b] = arr
    return got


def _raised(name, method, c, exc, tier, t0) -> OracleCheck:
    tol = grading.tier_tolerance(tier)
    return OracleCheck(name, "fail", math.inf, tol.bound, tol.quantity, method, _label(c),
                       note=f"{method} raised {_failure_text(exc)}",
                       seconds=time.perf_counter() - t0)


def acceleration_check(values, configs, taus, *, tier: str | None = None, source: str = "",
                       params: RobotParams = PAPER) -> OracleCheck:
    """``derivatives:acceleration`` of given blocks ({block: array} per configuration, at the
    configurations' q, qd and the torques ``taus``) against the exact ones, graded on the tiers;
    diagnosed on failure."""
    name = DERIVATIVE_CHECKS[0]
    tol = grading.tier_tolerance(tier)
    states = [(np.array(c.q), np.array(c.qd), np.asarray(t, dtype=float))
              for c, t in zip(configs, taus)]
    refs = [dd.reference_blocks(*s, params) for s in states]
    err, k, block, at, per = dd.worst(values, refs, params)
    grade = grading.grade_value(err)
    chk = OracleCheck(name, "pass" if err <= tol.bound else "fail", err, tol.bound, tol.quantity,
                      dd.entry_text(block, at), _label(configs[k]) + source,
                      note=f"grade {grade}",
                      details={"grade": grade, "n_configurations": len(configs),
                               "worst_config": configs[k].name, "block_errors": per,
                               "torques": {c.name: [float(v) for v in t]
                                           for c, t in zip(configs, taus)},
                               "torque_seed": TORQUE_SEED})
    if not chk.passed:
        chk.diagnosis = dd.diagnose_acceleration(values, refs, states, err,
                                                 bound=bound(DIAGNOSIS_ROW), check_tol=tol.bound,
                                                 params=params)
        diagnose.attach(chk)
    return chk


def mass_derivative_check(values, configs, *, tier: str | None = None, source: str = "",
                          params: RobotParams = PAPER) -> OracleCheck:
    """``derivatives:mass_matrix`` of given dM (9, 9, 9) per configuration, graded on the
    tiers; diagnosed on failure."""
    name = DERIVATIVE_CHECKS[1]
    tol = grading.tier_tolerance(tier)
    refs = [D.mass_matrix_derivative(np.array(c.q), params) for c in configs]
    err, k, _, at, _ = dd.worst([{"dM": v} for v in values], [{"dM": r} for r in refs], params,
                                blocks=("dM",))
    grade = grading.grade_value(err)
    chk = OracleCheck(name, "pass" if err <= tol.bound else "fail", err, tol.bound, tol.quantity,
                      dd.entry_text("dM", at), _label(configs[k]) + source, note=f"grade {grade}",
                      details={"grade": grade, "n_configurations": len(configs),
                               "worst_config": configs[k].name})
    if not chk.passed:
        chk.diagnosis = dd.diagnose_mass_derivative(values, refs, err, bound=bound(DIAGNOSIS_ROW))
        diagnose.attach(chk)
    return chk


def run_derivative_check(impl, name: str, quick: bool = False, *, tier: str | None = None,
                         params: RobotParams = PAPER) -> OracleCheck:
    """One check of ``impl`` at the reference configurations (module docstring)."""
    method = METHODS[name]
    if not callable(getattr(impl, method, None)):
        return OracleCheck(name, "skip", note=f"the implementation has no {method}()")
    grading.tier_name(tier)
    t0 = time.perf_counter()
    configs = ref.configurations(quick)
    taus = torques(configs, params)
    values = []
    for c, tau in zip(configs, taus):
        try:
            if name == DERIVATIVE_CHECKS[0]:
                values.append(_blocks(getattr(impl, method)(np.array(c.q), np.array(c.qd),
                                                            tau.copy())))
            else:
                v = np.asarray(getattr(impl, method)(np.array(c.q)), dtype=float)
                if v.shape != (9, 9, 9) or not np.all(np.isfinite(v)):
                    raise ValueError(f"returned shape {v.shape} (expected (9, 9, 9), finite)")
                values.append(v)
        except Exception as exc:
            return _raised(name, method, c, exc, tier, t0)
    if name == DERIVATIVE_CHECKS[0]:
        chk = acceleration_check(values, configs, taus, tier=tier, params=params)
    else:
        chk = mass_derivative_check(values, configs, tier=tier, params=params)
    chk.seconds = time.perf_counter() - t0
    return chk


# -- the export's reference derivatives and derivatives JSON files -----------------------------
def reference_entry(q, qd, tau, params: RobotParams = PAPER) -> dict:
    """The export's ``derivatives`` of one configuration: tau, qdd and the exact derivatives
    (lists)."""
    d = D.acceleration_derivatives(q, qd, tau, params)
    return {"tau": [float(v) for v in tau], "qdd": d.qdd.tolist(), "dqdd_dq": d.dqdd_dq.tolist(),
            "dqdd_dqd": d.dqdd_dqd.tolist(), "dqdd_dtau": d.dqdd_dtau.tolist(),
            "dM": D.mass_matrix_derivative(q, params).tolist()}


_FIELDS = (("q", (9,), True), ("qd", (9,), True), ("tau", (4,), True),
           ("dqdd_dq", (9, 9), True), ("dqdd_dqd", (9, 9), True), ("dqdd_dtau", (9, 4), True),
           ("dM", (9, 9, 9), False))


def _load(path) -> dict:
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise unreadable(path, exc) from None
    except json.JSONDecodeError as exc:
        raise file_error(path, exc.lineno, exc.colno, f"not valid JSON ({exc.msg})") from None


def _entries(path, doc) -> list[tuple[str, dict]]:
    """(row label, entry) of a derivatives file or of an export's configurations."""
    if isinstance(doc, dict) and isinstance(doc.get("derivatives"), list) and doc["derivatives"]:
        return [(f"{k} (derivatives[{k}])", e) for k, e in enumerate(doc["derivatives"])]
    if isinstance(doc, dict) and isinstance(doc.get("configurations"), list) \
            and doc["configurations"]:
        out = []
        for k, c in enumerate(doc["configurations"]):
            row = f"{k} (configurations[{k}])"
            if not isinstance(c, dict):
                raise file_error(path, row, "-", "expected an object")
            if not isinstance(c.get("derivatives"), dict):
                raise file_error(path, row, "derivatives", "missing field (an object with tau, "
                                 "dqdd_dq, dqdd_dqd, dqdd_dtau)")
            out.append((row, {**c["derivatives"], "name": c.get("name", f"#{k}"),
                              "q": c.get("q"), "qd": c.get("qd")}))
        return out
    raise file_error(path, "-", "derivatives", "expected an object with a non-empty list "
                     "'derivatives' (or an export's 'configurations' with their 'derivatives')")


def read_derivatives_json(path, robot: str | None = None) -> list[dict]:
    """The entries of a derivatives JSON file (module docstring), each {"name", "q", "qd",
    "tau", blocks (, "dM")} as arrays; ``robot``: the robot it is checked against (a file whose
    top-level ``params.name`` names another is refused)."""
    doc = _load(path)
    named = doc.get("params", {}).get("name") if isinstance(doc, dict) \
        and isinstance(doc.get("params"), dict) else None
    if robot is not None and named is not None and named != robot:
        raise file_error(path, "-", "params", f"the file is for robot {named!r}, checked against "
                         f"robot {robot!r} (give its parameter file: --params FILE.toml)")
    out = []
    for row, c in _entries(path, doc):
        if not isinstance(c, dict):
            raise file_error(path, row, "-", "expected an object")
        entry = {"name": str(c.get("name", row.split()[0]))}
        for fld, shape, required in _FIELDS:
            if c.get(fld) is None:
                if required:
                    raise file_error(path, row, fld, "missing field")
                continue
            entry[fld] = json_array(path, row, fld, c[fld], shape)
        if abs(math.sin(entry["q"][1])) < 1e-6:
            raise file_error(path, row, "q", f"theta = {entry['q'][1]:.3g} is at gimbal lock")
        out.append(entry)
    return out


def derivatives_file_checks(path, *, tier: str | None = None,
                            params: RobotParams = PAPER) -> list[OracleCheck]:
    """The checks of a derivatives JSON file against the exact derivatives of the robot
    ``params`` at each entry's q, qd, tau (dM only when every entry has it)."""
    grading.tier_name(tier)
    entries = read_derivatives_json(path, params.name)
    src = f" ({Path(path).name})"
    configs = [FileConfiguration(e["name"], e["q"], e["qd"], f"row {k}") for k, e in enumerate(entries)]
    checks = [acceleration_check([{b: e[b] for b in dd.BLOCKS} for e in entries], configs,
                                 [e["tau"] for e in entries], tier=tier, source=src,
                                 params=params)]
    if all("dM" in e for e in entries):
        checks.append(mass_derivative_check([e["dM"] for e in entries], configs, tier=tier,
                                            source=src, params=params))
    else:
        checks.append(OracleCheck(DERIVATIVE_CHECKS[1], "skip",
                                  note="'dM' not in every configuration"))
    return checks


def write_derivatives_file(impl, path, *, quick: bool = False,
                           params: RobotParams = PAPER) -> Path:
    """Write ``impl``'s derivatives (its ``acceleration_derivatives`` and, when it has one,
    ``mass_matrix_derivative``) at the reference configurations and their torques as a
    derivatives JSON file; returns the path."""
    configs = ref.configurations(quick)
    rows = []
    for c, tau in zip(configs, torques(configs, params)):
        got = _blocks(impl.acceleration_derivatives(np.array(c.q), np.array(c.qd), tau.copy()))
        row = {"name": c.name, "q": c.q.tolist(), "qd": c.qd.tolist(), "tau": tau.tolist(),
               **{b: got[b].tolist() for b in dd.BLOCKS}}
        if callable(getattr(impl, "mass_matrix_derivative", None)):
            row["dM"] = np.asarray(impl.mass_matrix_derivative(np.array(c.q)),
                                   dtype=float).tolist()
        rows.append(row)
    path = Path(path)
    path.write_text(json.dumps({"params": params.as_dict(), "derivatives": rows}) + "\n",
                    encoding="utf-8")
    return path


class DerivativesOracle(OraclePart):
    """The derivative checks of a submission (:data:`DERIVATIVE_CHECKS`) and of a derivatives
    JSON file (kind ``derivatives``); ``check(impl, derivatives=False)`` leaves them out."""

    option = "derivatives"
    formats = (FileFormat("derivatives", json_key="derivatives"),)

    def names(self, scenarios=None) -> list[str]:
        return list(DERIVATIVE_CHECKS)

    def required(self, name: str) -> tuple[str, ...]:
        return (METHODS[name],)

    def run(self, impl, name: str, quick: bool = False, *, tier: str | None = None,
            params: RobotParams = PAPER, **kw) -> OracleCheck:
        return run_derivative_check(impl, name, quick, tier=tier, params=params)

    def check_file(self, kind: str, path, *, tier: str | None = None,
                   params: RobotParams = PAPER, **options) -> FileChecked:
        return FileChecked(str(path), derivatives_file_checks(path, tier=tier, params=params),
                           robot=params.name)

    def public(self) -> dict:
        return {"write_derivatives_file": write_derivatives_file}


ORACLE = DerivativesOracle()
