"""The matrices family's oracle part: a submission's M(q), bias V + G, gravity G, energy and
constraint matrix A at the reference configurations (:func:`crossval.grading.reference.
configurations`), and the same quantities in a matrices JSON file.

Checks ``mass_matrix``, ``bias``, ``gravity``, ``energy``, ``constraint``: each gives pass /
fail / skip, the worst error over the configurations (relative, dimensionless: the measures of
:func:`compare_values`), where it occurred, the bound of the tolerance table
(``oracle_<check>``) and, for a failure whose pattern is recognised, a likely cause
(:mod:`crossval.grading.diagnose`). A submission without ``energy`` or ``constraint_matrix``
skips that check; ``mass_matrix``, ``bias`` and ``gravity`` are mandatory.

Matrices JSON (``crossval check --matrices FILE.json``; the export's ``oracle.json`` is one)::

    {"configurations": [{"name": "...", "q": [9], "qd": [9], "M": [[9] x 9], "bias": [9],
                         "gravity": [9], "energy": x (optional),
                         "constraint_matrix": [[9] x 2] (optional)}, ...]}

The reference is evaluated at each file's own q, qd (copy the export's to cover the oracle's
near-singular and symmetric configurations). A file that cannot be used raises
:class:`crossval.errors.DataFileError` with one line naming the file and, for JSON, the
configuration index as the row and the field as the column.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from crossval import lagrangian
from crossval.families.base import FileChecked, FileFormat, OraclePart
from crossval.families.common.measures import rowspace_distance
from crossval.families.common.submissions import (
    FileConfiguration,
    file_error,
    json_array,
    unreadable,
)
from crossval.foundations.params import PAPER, RobotParams
from crossval.grading import diagnose
from crossval.grading import reference as ref
from crossval.grading.bounds import bound, tolerance
from crossval.grading.verdict import OracleCheck, _failure_text

#: The check names, in order.
MATRIX_CHECKS = ("mass_matrix", "bias", "gravity", "energy", "constraint")
#: The methods every submission has (the others are optional).
MANDATORY_METHODS = ("mass_matrix", "bias", "gravity")


def _coord_pair(i: int, j: int) -> str:
    return f"({ref.COORDINATES[i]}, {ref.COORDINATES[j]})"


def _label(c) -> str:
    return f"config {c.name!r} ({c.note})"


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
            errs.append(rowspace_distance(v, r))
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


# -- matrices JSON files ------------------------------------------------------------------------
def read_matrices_json(path, robot: str | None = None) -> list[dict]:
    """The configurations of a matrices JSON file; ``robot``: the name of the robot it is
    checked against (a file whose top-level ``params.name`` says another robot is refused)."""
    path = Path(path)
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise unreadable(path, exc) from None
    except json.JSONDecodeError as exc:
        raise file_error(path, exc.lineno, exc.colno, f"not valid JSON ({exc.msg})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("configurations"), list) \
            or not doc["configurations"]:
        raise file_error(path, "-", "configurations", "expected an object with a non-empty list "
                         "'configurations'")
    named = doc.get("params", {}).get("name") if isinstance(doc.get("params"), dict) else None
    if robot is not None and named is not None and named != robot:
        raise file_error(path, "-", "params", f"the file is for robot {named!r}, checked against "
                         f"robot {robot!r} (give its parameter file: --params FILE.toml)")
    out = []
    for k, c in enumerate(doc["configurations"]):
        row = f"{k} (configurations[{k}])"
        if not isinstance(c, dict):
            raise file_error(path, row, "-", "expected an object")
        entry = {"name": str(c.get("name", f"#{k}"))}
        for fld, shape, required in (("q", (9,), True), ("qd", (9,), True), ("M", (9, 9), True),
                                     ("bias", (9,), True), ("gravity", (9,), True),
                                     ("energy", (), False), ("constraint_matrix", (2, 9), False)):
            if fld not in c:
                if required:
                    raise file_error(path, row, fld, "missing field")
                continue
            entry[fld] = json_array(path, row, fld, c[fld], shape)
        if abs(math.sin(entry["q"][1])) < 1e-6:
            raise file_error(path, row, "q", f"theta = {entry['q'][1]:.3g} is at gimbal lock")
        out.append(entry)
    return out


def matrices_file_checks(path, *, params: RobotParams = PAPER) -> list[OracleCheck]:
    """The checks of M, bias, G (and energy, constraint_matrix where every configuration has
    them; energy only with at least 2 configurations) of a matrices JSON file (module docstring)
    against the reference of the robot ``params`` at the file's configurations."""
    entries = read_matrices_json(path, params.name)
    configs = [FileConfiguration(e["name"], e["q"], e["qd"], f"row {k} of {Path(path).name}")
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
    return checks


class MatricesOracle(OraclePart):
    """The matrix checks of a submission (:data:`MATRIX_CHECKS`) and of a matrices JSON file
    (kind ``matrices``)."""

    mandatory = MANDATORY_METHODS
    formats = (FileFormat("matrices", json_key="configurations"),)

    def names(self, scenarios=None) -> list[str]:
        return list(MATRIX_CHECKS)

    def required(self, name: str) -> tuple[str, ...]:
        return (SPECS[name].method,)

    def run(self, impl, name: str, quick: bool = False, *, tier: str | None = None,
            params: RobotParams = PAPER, **kw) -> OracleCheck:
        return run_matrix_check(impl, name, quick, params)

    def check_file(self, kind: str, path, *, params: RobotParams = PAPER, **options) -> FileChecked:
        return FileChecked(str(path), matrices_file_checks(path, params=params), robot=params.name)


PART = MatricesOracle()
