"""The derivatives family's parts that other modules compute, as report data: the LQR
comparison (``crossval.closedloop.lqr``: ``results["derivatives"]["lqr"]``, a
:func:`crossval.closedloop.lqr.lqr_study`) and the contact engines' transition Jacobians
(``crossval.engines.transition_``: ``results["derivatives"]["transition"]``). Each is None when
the run has none. Every bound, grade and verdict shown is a check's of area ``derivatives``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from crossval.errors import DataFileError
from crossval.families.common.format import SEVERITY_ORDER, check_cell, fmt
from crossval.families.derivatives.run import transition_where

#: The prefix of the LQR checks' quantities.
LQR_PREFIX = "lqr_"
#: The reason of a cell whose check is not in the results.
MISSING = "no LQR check in the results"
#: The recorded full designer x plant matrix (``python benchmarks/bench_lqr.py`` writes it;
#: absent from a copy without the repository's benchmarks/ folder): every design on every
#: plant costs 11-14 s of CPU, more than the run's budget for this family.
LQR_RECORD = Path(__file__).resolve().parents[3] / "benchmarks" / "lqr_matrix.json"


def recorded_study(path: Path | None = None) -> dict | None:
    """The recorded full LQR study ({"date", "command", "machine", "commit", "robot",
    "study"}), None when there is none; a file that cannot be read is a DataFileError naming
    it."""
    path = LQR_RECORD if path is None else Path(path)
    if not path.exists():
        return None
    try:
        record = json.loads(path.read_text())
        record["study"]["matrix"], record["study"]["designs"]  # noqa: B018 - the fields used
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DataFileError(f"{path}: not a recorded LQR study ({type(exc).__name__}: {exc})") from None
    return record


def recorded_section(params_name: str, path: Path | None = None) -> dict | None:
    """The recorded full matrix as the section shows it: every design on every plant, each
    entry graded by the same LQR checks as the run's (the tolerance table's rows), with the
    record's date, machine and commit; None without a record or for another robot. Its checks
    are the record's, not the run's: they are not counted among the run's checks."""
    from crossval.closedloop.lqr import lqr_checks

    record = recorded_study(path)
    if record is None or record.get("robot") != params_name:
        return None
    study = record["study"]
    checks: dict = {}
    for c in lqr_checks(study):
        checks.setdefault((c.engine, c.where), {})[c.quantity] = c.as_dict()
    return {"date": record.get("date", "?"), "machine": record.get("machine", "?"),
            "commit": record.get("commit", "?"), "command": record.get("command", "?"),
            "matrix": _matrix(study, checks),
            "failed": sum(not c["passed"] for got in checks.values() for c in got.values())}


def _checks(results: dict) -> dict:
    """{(engine, where): {quantity: check}} of the derivatives area's LQR checks (quantities
    ``lqr_*``), in the results' order."""
    out: dict = {}
    for c in results["checks"]:
        if c["area"] == "derivatives" and c["quantity"].startswith(LQR_PREFIX):
            out.setdefault((c["engine"], c["where"]), {})[c["quantity"]] = c
    return out


def _one(found: dict) -> dict | None:
    """The one check of a place ({quantity: check}), None for none."""
    return next(iter(found.values()), None)


def _worst(cells: list[dict]) -> str:
    return max((c["severity"] for c in cells), key=SEVERITY_ORDER.__getitem__, default="near")


def _gain_rows(study: dict, checks: dict) -> list[dict]:
    """One row per design: its model and source, the closed-loop spectral radii, and its gains'
    difference from the reference design (total and per block) with its check."""
    ref = study.get("reference")
    rows = []
    for label, d in study["designs"].items():
        diff = d.get("gain_difference") or {}
        gain = checks.get((d["model"], f"LQR gains of {label} against {ref}"), {})
        radius = checks.get((d["model"], f"{label}'s gains on the exact model"), {})
        rows.append({
            "designer": label, "how": d["how"], "radius": fmt(d["spectral_radius"]),
            "slowest_rate": fmt(d["slowest_rate"]),
            "blocks": [fmt(diff.get(b)) if diff else "-" for b in gain_blocks(study)],
            "reference": label == ref,
            "gain": check_cell(_one(gain), MISSING) if label != ref else None,
            "exact_radius": check_cell(_one(radius), MISSING)})
    return rows


def gain_blocks(study: dict) -> list[str]:
    """The gain-difference entries of the designs ("total" first, then the blocks)."""
    for d in study["designs"].values():
        if d.get("gain_difference"):
            return list(d["gain_difference"])
    return ["total"]


def _matrix(study: dict, checks: dict) -> dict:
    """Rows: designers; columns: plants; each cell the closed-loop measures and the checks of
    that entry (the worst one's severity for the cell)."""
    plants = list(dict.fromkeys(p for row in study["matrix"].values() for p in row))
    rows = []
    for label, row in study["matrix"].items():
        cells = []
        for plant in plants:
            m = row.get(plant)
            if m is None:
                cells.append(None)
                continue
            where = f"{label}'s LQR on {plant}, pushed at {study['push']:g} R/s"
            got = checks.get((plant, where), {})
            entry = ([{"quantity": q, **check_cell(c)} for q, c in got.items()]
                     or [{"quantity": "-", **check_cell(None, MISSING)}])
            stop = m["time_to_stop"]
            cells.append({"time_to_stop": fmt(stop) if math.isfinite(stop) else "not stopped",
                          "peak_torque": fmt(m["peak_torque"]),
                          "final_speed": fmt(m["final_speed"]),
                          "final_position": ", ".join(fmt(x) for x in m["final_position"]),
                          "checks": entry, "severity": _worst(entry)})
        rows.append({"designer": label, "cells": cells})
    return {"plants": plants, "rows": rows}


def lqr_section(results: dict) -> dict | None:
    """The LQR comparison's tables (None when the run has none)."""
    der = results.get("derivatives") or {}
    study = der.get("lqr")
    if not study:
        return None
    checks = _checks(results)
    return {"period": fmt(study["period"]), "horizon": fmt(study["horizon"]),
            "push": fmt(study["push"]), "reference": study.get("reference") or "-",
            "states": study["states"], "pbh_margin": fmt(study["pbh_margin"]),
            "blocks": gain_blocks(study), "gains": _gain_rows(study, checks),
            "matrix": _matrix(study, checks),
            "recorded": recorded_section(results.get("params", {}).get("name", "")),
            "not_run": [{"what": k, "why": v} for k, v in {**study.get("not_designed", {}),
                                                            **study.get("not_run", {})}.items()]}


def transition_section(results: dict) -> dict | None:
    """The transition Jacobians' table: per contact engine and comparison (state, horizon,
    matrix) its steps, duration, method and perturbation, the error with its check's bound,
    grade and verdict (None when the run has none)."""
    der = results.get("derivatives") or {}
    got = der.get("transition")
    if not got and not der.get("transition_not_run"):
        return None
    checks = {(c["engine"], c["where"]): c for c in results["checks"]
              if c["area"] == "derivatives" and c["quantity"].startswith("transition_")}
    order = [e for e in results["engines"] if e in (got or {})]
    rows = []
    for engine in order:
        for r in got[engine]:
            c = checks.get((engine, transition_where(r)))
            rows.append({"engine": engine, "state": r.get("state", "-"),
                         "horizon": f"{r['steps']} step{'s' if r['steps'] != 1 else ''} "
                                    f"({fmt(r['duration_s'])} s)",
                         "matrix": r.get("matrix", "-"), "method": r.get("method", "-"),
                         "eps": fmt(r.get("eps")), **check_cell(c, "no transition check")})
    eigen = any(r["quantity"] == "transition_eigenvalues" for r in results["checks"]
                if r["area"] == "derivatives")
    quick = bool(results["options"].get("quick"))
    return {"rows": rows, "eigenvalues": eigen, "quick": quick,
            "not_run": [{"what": k, "why": v} for k, v in der.get("transition_not_run",
                                                                   {}).items()]}
