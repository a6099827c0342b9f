"""``export(directory)``: the oracle's reference data, from the exact references.

Writes into ``directory``:

* ``oracle.json`` (schema ``oracle.schema.json``, ``data_version`` 1): parameters, tolerances,
  the configurations with q, qd, M, V, G, bias = V + G, energy and A (see
  :mod:`crossval.oracle.reference`), the scenarios with their trajectories as rows (the CSV
  columns), and Table 1 (``crossval.studies.table1.compute_table`` cells and numbers);
* ``trajectories/<scenario>.csv``: one per scenario, format in :mod:`crossval.oracle.files`.

Everything comes from :mod:`crossval.lagrangian` (DOP853 at its default rtol) and is checked against
Pinocchio before anything is written: M, V + G and G to the tolerance table's ``mass_matrix``,
``bias`` and ``gravity`` bounds, every exported trajectory sample to ``trajectory_state``
(pinocchio). A disagreement raises CrossvalError. Output is deterministic (numbers by ``repr``,
sorted nothing, no time stamps): two exports on one machine are identical byte for byte.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import scipy

from crossval import lagrangian
from crossval.checks.metrics import relative_error
from crossval.checks.tolerances import bound as table_bound
from crossval.checks.tolerances import tolerance as table_tolerance
from crossval.errors import CrossvalError
from crossval.foundations.conventions import wrap_angle
from crossval.foundations.params import PAPER
from crossval.foundations.scenarios import SCENARIOS
from crossval.oracle import reference as ref
from crossval.oracle.bounds import ORACLE_TOLERANCES, tolerance
from crossval.oracle.checks import DATA_VERSION
from crossval.oracle.schema import SCHEMA

COLUMNS = (["t"] + list(ref.COORDINATES) + [f"{c}_d" for c in ref.COORDINATES]
           + ["energy", "work", "normal_force"])
TABLE1_SAMPLES = 2000


def _f(x) -> str:
    x = float(x)
    return "0" if x == 0 else repr(x)


def verifier_engine():
    """The export's independent verifier: the first registered engine with exact rolling that
    loads (it verifies matrices and trajectories), else the first that loads at all (matrices
    only), else None."""
    from crossval.engines import available_engines, capabilities, get_engine

    loading = [n for n, why in available_engines().items() if why is None]
    exact = [n for n in loading if capabilities(n).exact_rolling]
    chosen = (exact or loading or [None])[0]
    return None if chosen is None else get_engine(chosen, PAPER)


def _generator_text(pin) -> str:
    src = (f"crossval.lagrangian (DOP853, rtol {lagrangian.DEFAULT_RTOL:g}, "
           f"atol {lagrangian.DEFAULT_ATOL:g})")
    if pin is None:
        return src + ", unverified"
    what = "matrices and trajectories" if pin.capabilities.exact_rolling else "matrices only"
    return src + f", verified against {pin.name} ({what})"


def _verify_matrices(pin, configs) -> None:
    for c in configs:
        G = lagrangian.gravity(c.q)
        refs = {"mass_matrix": lagrangian.mass_matrix(c.q), "bias": ref.bias(c.q, c.qd),
                "gravity": G}
        got = {"mass_matrix": pin.mass_matrix(c.q), "bias": pin.bias(c.q, c.qd),
               "gravity": pin.gravity(c.q)}
        for k in refs:
            e = relative_error(k, got[k], refs[k], G, PAPER)
            if not e <= table_bound(k, pin.name):
                raise CrossvalError(f"oracle export: {pin.name} and the Lagrangian disagree on {k} "
                                    f"at configuration {c.name!r}: {e:.3e} > "
                                    f"{table_bound(k, pin.name):.0e}; nothing written")


def _scenario_data(name, t_end, pin):
    tr = ref.reference_trajectory(name, float(t_end))
    n = ref.export_horizon(tr)
    n_check = ref.check_horizon(tr)
    state_err = 0.0
    if pin is not None and pin.capabilities.exact_rolling:
        pt = pin.simulate(name, t_end=float(tr.t[-1]), n_samples=len(tr.t))
        d = pt.q[:n] - tr.q[:n]
        d[:, list(ref.ANGLE_INDEX)] = wrap_angle(d[:, list(ref.ANGLE_INDEX)])
        state_err = float(np.max(np.abs(d)))
        lim = table_bound("trajectory_state", pin.name)
        if not state_err <= lim:
            raise CrossvalError(f"oracle export: {pin.name} and the Lagrangian disagree on "
                                f"scenario {name!r}: state error {state_err:.3e} > {lim:.0e}; "
                                "nothing written")
    rows = reference_rows(tr, n)
    return tr, n, n_check, rows, state_err


def _table1(n_samples):
    from crossval.studies import table1

    result = table1.compute_table(n_samples=n_samples, n_engine=0)
    values = []
    for name in table1.DESIGNS:
        d = result["designs"][name]
        for cell, key, tol_name in (("torque_arm", "min", "table1_support_closed_form"),
                                    ("torque_arm", "max", "table1_support_closed_form"),
                                    ("eccentricity", "min", "table1_isotropic"),
                                    ("eccentricity", "max", "table1_isotropic")):
            v = d[cell].get(key)
            if v is not None:
                values.append({"design": name, "quantity": f"{cell}_{key}", "value": float(v),
                               "tolerance": tol_name})
        e = d["eccentricity"]
        if e.get("mean") is not None:
            values.append({"design": name, "quantity": "eccentricity_mean",
                           "value": float(e["mean"]), "std_error": float(e["std_error"]),
                           "tolerance": "3 standard errors (Monte-Carlo mean)"})
    return {"n_samples": int(n_samples), "seed": int(result["meta"]["seed"]),
            "cells": table1.cells(result), "values": values}


def csv_text(name: str, rows: np.ndarray, n_check: int) -> str:
    """The CSV of one scenario: header lines, column names, rows (numbers by repr)."""
    sc = SCENARIOS[name]
    lines = [f"# crossval oracle data v{DATA_VERSION}; scenario={name}; units: rad, R, s",
             f"# q0={[float(v) for v in sc.q0]}; qd0={[float(v) for v in sc.qd0]}; "
             f"tau={[float(v) for v in sc.tau]}",
             f"# samples every {ref.SAMPLE_DT} s; {len(rows)} rows (until lift-off when the normal "
             f"force turns negative); checks use the first {n_check} (normal force >= 0.1 "
             "weight); energy: K + U, U = sum m g (z_i - R); work: int tau . a_d dt; "
             "normal_force: ground normal force (force units)",
             ",".join(COLUMNS)]
    lines += [",".join(_f(v) for v in r) for r in rows]
    return "\n".join(lines) + "\n"


def reference_rows(traj, n: int) -> np.ndarray:
    return np.column_stack([traj.t, traj.q, traj.qd, traj.energy, traj.work,
                            traj.normal_force])[:n]


def _no_progress(label: str, done: int, total: int) -> None:
    pass


def build(*, quick: bool = False, table1: bool | None = None, verify: bool = True,
          table1_samples: int = TABLE1_SAMPLES, scenarios=None,
          progress=_no_progress) -> tuple[dict, dict[str, str]]:
    """(oracle.json document, {csv name: text}). ``quick``: 10 configurations, horizons capped
    at 0.5 s, no Table 1 (unless table1=True). ``progress(label, done, total)`` is called
    before and after each step (the matrices, each scenario, Table 1)."""
    table1 = (not quick) if table1 is None else table1
    names = [n for n in SCENARIOS if scenarios is None or n in scenarios]
    total, done = 1 + len(names) + int(table1), 0
    progress("matrices at the configurations", done, total)
    pin = verifier_engine() if verify else None
    if verify and pin is None:
        raise CrossvalError("oracle export: no engine loads to verify the data "
                            "(use verify=False to export unverified)")
    configs = ref.configurations(quick)
    if pin is not None:
        _verify_matrices(pin, configs)
    tol_names = ["oracle_mass_matrix", "oracle_bias", "oracle_gravity", "oracle_energy",
                 "oracle_constraint", "oracle_trajectory", "oracle_diagnosis",
                 "oracle_diagnosis_trajectory"]
    tols = {n: {"name": n, "bound": tolerance(n).bound, "reason": tolerance(n).reason}
            for n in tol_names}
    # the verifier's bound on the exported samples; an unverified export has none to record
    for n in (("trajectory_state",) if pin is not None else ()) + (
            "table1_support_closed_form", "table1_isotropic"):
        t = table_tolerance(n, pin.name if pin is not None else "*")
        tols[n] = {"name": n, "bound": t.bound, "reason": t.reason}
    doc = {
        "format": "crossval-oracle",
        "data_version": DATA_VERSION,
        "generator": {"source": _generator_text(pin),
                      "quick": quick, "numpy": np.__version__, "scipy": scipy.__version__},
        "coordinates": list(ref.COORDINATES),
        "units": {**ref.UNITS, "t": "s", "lengths": "R (shell radius)", "angles": "rad"},
        "conventions": "q = [phi, theta, psi, x, y, a1..a4]; W_R_B = Rz(phi) Rx(theta) Rz(psi); "
                       "M qdd + V + G = A^T lambda + F; bias = V + G; A qd = 0 (rolling); "
                       "U = sum m g (z_i - R) (energy compared up to a constant)",
        "params": PAPER.as_dict(),
        "tolerances": tols,
        "configurations": [],
        "scenarios": {},
        "table1": None,
    }
    for c in configs:
        V = lagrangian.coriolis(c.q, c.qd)
        G = lagrangian.gravity(c.q)
        doc["configurations"].append({
            "name": c.name, "note": c.note, "q": c.q.tolist(), "qd": c.qd.tolist(),
            "M": lagrangian.mass_matrix(c.q).tolist(), "V": V.tolist(), "gravity": G.tolist(),
            "bias": (V + G).tolist(), "energy": lagrangian.energy(c.q, c.qd),
            "constraint_matrix": lagrangian.constraint_matrix(c.q).tolist()})
    done += 1
    csvs = {}
    for name in names:
        sc = SCENARIOS[name]
        progress(f"scenario {name}", done, total)
        t_end = min(sc.t_end, ref.QUICK_HORIZON) if quick else sc.t_end
        tr, n, n_check, rows, state_err = _scenario_data(name, t_end, pin)
        fname = f"trajectories/{name}.csv"
        csvs[fname] = csv_text(name, rows, n_check)
        doc["scenarios"][name] = {
            "description": sc.description, "q0": sc.q0.tolist(), "qd0": sc.qd0.tolist(),
            "tau": sc.tau.tolist(), "t_end": float(t_end), "contact_safe": bool(sc.contact_safe),
            "sample_dt": ref.SAMPLE_DT, "n_samples": int(n), "n_check": int(n_check),
            "lift_off_time": tr.lift_off_time, "csv": fname, "columns": COLUMNS,
            "tolerance": "oracle_trajectory", "pinocchio_max_state_error": state_err,
            "rows": rows.tolist()}
        done += 1
    if table1:
        progress("Table 1", done, total)
        doc["table1"] = _table1(table1_samples)
        done += 1
    progress("done", done, total)
    return doc, csvs


def export(directory, *, quick: bool = False, table1: bool | None = None,
           verify: bool = True, scenarios=None, progress=_no_progress) -> list[Path]:
    """Write the reference data into ``directory`` (created, and checked writable before any
    work: ParameterError naming it); returns the files written. ``scenarios``: a subset of the
    named scenarios (default all)."""
    from crossval.foundations.outputs import writable_folder

    out = writable_folder(directory, "oracle export DIRECTORY")
    writable_folder(out / "trajectories", "oracle export DIRECTORY")
    doc, csvs = build(quick=quick, table1=table1, verify=verify, scenarios=scenarios,
                      progress=progress)
    written = []
    files = {"oracle.json": json.dumps(doc, indent=1) + "\n",
             "oracle.schema.json": json.dumps(SCHEMA, indent=1) + "\n", **csvs}
    for name, text in files.items():
        p = out / name
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, p)
        written.append(p)
    return written


__all__ = ["export", "build", "COLUMNS", "ORACLE_TOLERANCES"]
