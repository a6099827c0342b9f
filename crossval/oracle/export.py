"""``export(directory)``: the oracle's reference data, from the exact references.

Writes into ``directory``:

* ``oracle.json`` (schema ``oracle.schema.json``, ``data_version`` 2): parameters, tolerances,
  the configurations with q, qd, M, V, G, bias = V + G, energy, A (see
  :mod:`crossval.grading.reference`) and the reference ``derivatives`` at each configuration
  and its seeded torques (tau, qdd, dqdd/dq, dqdd/dqd, dqdd/dtau, dM/dq:
  :mod:`crossval.families.derivatives.oracle`), the scenarios with q0, qd0, tau and their
  trajectories as rows (the CSV columns), and, with ``table1=True`` (``--table1``), Table 1
  (``crossval.studies.table1.compute_table`` cells and numbers; ~50 s, and no oracle check
  uses it: ``crossval table --json`` gives the same numbers);
* ``trajectories/<scenario>.csv``: one per scenario, format in :mod:`crossval.families.scenarios.oracle`.

Everything comes from :mod:`crossval.lagrangian` (DOP853 at its default rtol) for the robot
``params`` (any robot: a preset or a parameter file), and is checked before anything is
written (``verify``):

* ``"samples"`` (default): Pinocchio's M, V + G and G at every configuration, to the tolerance
  table's ``mass_matrix``, ``bias`` and ``gravity`` bounds, and Pinocchio's contact Jacobian
  against A there (``oracle_constraint``), Pinocchio's derivatives route (RNEA derivatives
  through the KKT elimination, dM/dq) against the exported derivatives there (each block to
  Pinocchio's ``derivatives`` row; the record in ``derivatives_verification``); at EVERY
  exported trajectory sample, the accelerations solved from Pinocchio's M and V + G with the rolling constraint equal the
  Lagrangian's (``oracle_export_accelerations``: the exported states obey Pinocchio's equations
  of motion), and every exported trajectory keeps the energy-work balance
  E(t) - E(0) = W(t) (``energy_drift``, lagrangian: the integration error). This costs about
  a second per scenario.
* ``"integration"``: the above, and Pinocchio's own exact-rolling integration of every scenario
  compared sample by sample (``trajectory_state``); about 12 s per scenario here. ``crossval
  run`` makes the same comparison in its trajectory checks.
* ``"none"``: unverified (the document says so).

A disagreement raises CrossvalError and nothing is written. Scenarios are computed in up to two
processes. Output is deterministic (numbers by ``repr``, no time stamps): two exports on one
machine are identical byte for byte.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
import os
from pathlib import Path

import numpy as np
import scipy

from crossval import lagrangian
from crossval.checks.metrics import energy_drift, relative_error
from crossval.checks.tolerances import bound as table_bound
from crossval.checks.tolerances import tolerance as table_tolerance
from crossval.checks.trajectories import MIN_NORMAL_FRACTION, REFERENCE
from crossval.errors import CrossvalError, ParameterError
from crossval.families.common.measures import rowspace_distance
from crossval.families.derivatives import oracle as derivatives_oracle
from crossval.foundations.conventions import wrap_angle
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.scenarios import SCENARIOS, scaled_state
from crossval.foundations.workers import terminate, worker_initializer
from crossval.grading import reference as ref
from crossval.grading.bounds import ORACLE_TOLERANCES, tolerance
from crossval.grading.reference import DATA_VERSION
from crossval.grading.schema import SCHEMA
from crossval.lagrangian import derivatives as lagrangian_derivatives

COLUMNS = (["t"] + list(ref.COORDINATES) + [f"{c}_d" for c in ref.COORDINATES]
           + ["energy", "work", "normal_force"])
TABLE1_SAMPLES = 2000
VERIFY = ("samples", "integration", "none")
#: What a scenario's trajectory is checked against: the tiers of the tolerance table.
TRAJECTORY_TOLERANCES = "oracle_tier_* (the grade's tiers)"


def _f(x) -> str:
    x = float(x)
    return "0" if x == 0 else repr(x)


def verifier_engine(params: RobotParams = PAPER):
    """The export's independent verifier: the first registered engine with exact rolling that
    loads (it verifies matrices and trajectories), else the first that loads at all (matrices
    only), else None."""
    from crossval.engines import available_engines, capabilities, get_engine

    loading = [n for n, why in available_engines().items() if why is None]
    exact = [n for n in loading if capabilities(n).exact_rolling]
    chosen = (exact or loading or [None])[0]
    return None if chosen is None else get_engine(chosen, params)


def _verify_mode(verify) -> str:
    if verify is True:
        return "samples"
    if verify is False:
        return "none"
    if verify not in VERIFY:
        raise ParameterError(f"--verify: {verify!r} is not one of {', '.join(VERIFY)}")
    return verify


def _generator_text(pin, mode: str = "samples") -> str:
    src = (f"crossval.lagrangian (DOP853, rtol {lagrangian.DEFAULT_RTOL:g}, "
           f"atol {lagrangian.DEFAULT_ATOL:g})")
    if pin is None or mode == "none":
        return src + ", unverified"
    if not pin.capabilities.exact_rolling:
        return src + f", verified against {pin.name} (matrices only)"
    what = {"samples": "matrices, and the equations of motion at every exported sample",
            "integration": "matrices, the equations of motion at every exported sample, and "
                           "its own integration of every scenario"}[mode]
    return src + f", verified against {pin.name} ({what})"


def _verify_matrices(pin, configs, params: RobotParams = PAPER) -> None:
    for c in configs:
        G = lagrangian.gravity(c.q, params)
        refs = {"mass_matrix": lagrangian.mass_matrix(c.q, params),
                "bias": ref.bias(c.q, c.qd, params), "gravity": G}
        got = {"mass_matrix": pin.mass_matrix(c.q), "bias": pin.bias(c.q, c.qd),
               "gravity": pin.gravity(c.q)}
        for k in refs:
            e = relative_error(k, got[k], refs[k], G, params)
            if not e <= table_bound(k, pin.name):
                raise CrossvalError(f"oracle export: {pin.name} and the Lagrangian disagree on {k} "
                                    f"at configuration {c.name!r}: {e:.3e} > "
                                    f"{table_bound(k, pin.name):.0e}; nothing written")
    if hasattr(pin, "constraint_matrix"):
        As = [pin.constraint_matrix(c.q) for c in configs]
        refs = [lagrangian.constraint_matrix(c.q, params) for c in configs]
        errs = [rowspace_distance(np.asarray(a, dtype=float), r) for a, r in zip(As, refs)]
        errs = [math.inf if math.isnan(x) else x for x in errs]  # a NaN error never passes
        k = int(np.argmax(errs))
        e = float(errs[k])
        if not e <= tolerance("oracle_constraint").bound:
            raise CrossvalError(f"oracle export: {pin.name}'s contact Jacobian and the Lagrangian's "
                                f"A disagree at configuration {configs[k].name!r}: {e:.3e} > "
                                f"{tolerance('oracle_constraint').bound:.0e}; nothing written")


def sample_acceleration_error(pin, tr, n: int, tau, params: RobotParams = PAPER) -> float:
    """max over the first n samples of |W (qdd_pin - qdd_lag)| / (|W qdd_lag| + g / R), W scaling
    xdd, ydd by 1 / R (every entry an angular acceleration, rad/s^2): qdd_pin solved
    from Pinocchio's M and V + G with the rolling constraint (A, Adot qd: the Lagrangian's,
    whose A the matrices step checks against Pinocchio's contact Jacobian) and the motor
    torques; qdd_lag the Lagrangian's right-hand side the integrator used."""
    worst = 0.0
    scale = params.g / params.R
    w = np.ones(9)
    w[3:5] = 1.0 / params.R  # x, y in shell radii: every entry an angular acceleration
    K = np.zeros((11, 11))
    for k in range(n):
        q, qd = tr.q[k], tr.qd[k]
        A = lagrangian.constraint_matrix(q, params)
        K[:9, :9] = pin.mass_matrix(q)
        K[:9, 9:] = -A.T
        K[9:, :9] = A
        rhs = np.concatenate([lagrangian.generalized_forces(qd, tau, params) - pin.bias(q, qd),
                              -lagrangian.constraint_drift(q, qd, params)])
        qdd_pin = np.linalg.solve(K, rhs)[:9]
        qdd = lagrangian.accelerations(q, qd, tau, params)
        worst = max(worst, float(np.linalg.norm(w * (qdd_pin - qdd))
                                 / (np.linalg.norm(w * qdd) + scale)))
    return worst


def _scenario_data(name, t_end, pin, params: RobotParams = PAPER, mode: str = "samples"):
    """(trajectory, n, n_check, rows, verification) of one scenario; raises CrossvalError when
    the verification fails."""
    tr = ref.reference_trajectory(name, float(t_end), params=params)
    n = ref.export_horizon(tr)
    n_check = ref.check_horizon(tr, params)
    verification = {"mode": mode if pin is not None else "none"}
    if n_check < 2:  # lifts off at once for this robot: nothing to export or check
        return tr, n, n_check, None, verification
    if pin is not None and mode != "none" and pin.capabilities.exact_rolling:
        sc = SCENARIOS[name]
        acc = sample_acceleration_error(pin, tr, n, sc.tau, params)
        lim = tolerance("oracle_export_accelerations").bound
        if not acc <= lim:
            raise CrossvalError(f"oracle export: {pin.name}'s equations of motion and the "
                                f"Lagrangian's disagree on scenario {name!r}: acceleration error "
                                f"{acc:.3e} > {lim:.0e}; nothing written")
        drift = energy_drift(tr, params, until=n)
        lim_e = table_bound("energy_drift", REFERENCE)
        if not drift <= lim_e:
            raise CrossvalError(f"oracle export: scenario {name!r} breaks the energy-work balance: "
                                f"{drift:.3e} > {lim_e:.0e}; nothing written")
        verification.update(max_acceleration_error=acc, energy_work_balance=drift,
                            samples_verified=int(n))
        if mode == "integration":
            pt = pin.simulate(name, t_end=float(tr.t[-1]), n_samples=len(tr.t))
            d = pt.q[:n] - tr.q[:n]
            d[:, list(ref.ANGLE_INDEX)] = wrap_angle(d[:, list(ref.ANGLE_INDEX)])
            state_err = float(np.max(np.abs(d)))
            lim = table_bound("trajectory_state", pin.name)
            if not state_err <= lim:
                raise CrossvalError(f"oracle export: {pin.name} and the Lagrangian disagree on "
                                    f"scenario {name!r}: state error {state_err:.3e} > {lim:.0e}; "
                                    "nothing written")
            verification["max_state_error"] = state_err
    rows = reference_rows(tr, n)
    return tr, n, n_check, rows, verification


def _table1(n_samples, params: RobotParams = PAPER):
    from crossval.studies import table1

    result = table1.compute_table(params, n_samples=n_samples, n_engine=0)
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


def csv_text(name: str, rows: np.ndarray, n_check: int, params: RobotParams = PAPER) -> str:
    """The CSV of one scenario: header lines, column names, rows (numbers by repr)."""
    sc = SCENARIOS[name]
    q0, qd0 = scaled_state(sc.q0, sc.qd0, params.R)
    lines = [f"# crossval oracle data v{DATA_VERSION}; scenario={name}; units: rad, R, s",
             f"# q0={[float(v) for v in q0]}; qd0={[float(v) for v in qd0]}; "
             f"tau={[float(v) for v in sc.tau]}",
             f"# robot {params.name!r}: " + ", ".join(
                 f"{k}={v!r}" for k, v in params.as_dict().items() if k != "name"),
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


_WORKER: dict = {}  # robot -> its verifier, loaded once per pool process


def _scenario_job(name: str, t_end: float, params: RobotParams, mode: str) -> tuple:
    """One scenario in a pool process (the verifier loaded once per process)."""
    if mode != "none" and params not in _WORKER:
        _WORKER[params] = verifier_engine(params)
    pin = _WORKER.get(params) if mode != "none" else None
    tr, n, n_check, rows, verification = _scenario_data(name, t_end, pin, params, mode)
    return name, tr.lift_off_time, n, n_check, rows, verification


def _tolerances(pin, mode: str, table1: bool, derivatives_verified: dict | None = None) -> dict:
    """Every oracle entry of the tolerance table (matrix bounds, trajectory tiers, diagnosis
    bounds), and the bounds the verification applied (none for an unverified export)."""
    verified = pin is not None and pin.capabilities.exact_rolling and mode != "none"
    names = [t.quantity for t in ORACLE_TOLERANCES
             if t.quantity != "oracle_export_accelerations" or verified]
    tols = {n: {"name": n, "bound": tolerance(n).bound, "reason": tolerance(n).reason}
            for n in names}
    extra = [("energy_drift", REFERENCE)] if verified else []
    if verified and mode == "integration":
        extra.append(("trajectory_state", pin.name))
    if table1:
        extra += [("table1_support_closed_form", "*"), ("table1_isotropic", "*")]
    for n, engine in extra:
        t = table_tolerance(n, engine)
        tols[n] = {"name": n, "bound": t.bound, "reason": t.reason}
    if derivatives_verified and "bound" in derivatives_verified:
        t = table_tolerance("derivatives", derivatives_verified["engine"])
        tols["derivatives"] = {"name": "derivatives", "bound": t.bound, "reason": t.reason}
    return tols


def _configuration_entries(configs, params: RobotParams) -> list[dict]:
    out = []
    for c, tau in zip(configs, derivatives_oracle.torques(configs, params)):
        V = lagrangian.coriolis(c.q, c.qd, params)
        G = lagrangian.gravity(c.q, params)
        out.append({
            "name": c.name, "note": c.note, "q": c.q.tolist(), "qd": c.qd.tolist(),
            "M": lagrangian.mass_matrix(c.q, params).tolist(), "V": V.tolist(),
            "gravity": G.tolist(), "bias": (V + G).tolist(),
            "energy": lagrangian.energy(c.q, c.qd, params),
            "constraint_matrix": lagrangian.constraint_matrix(c.q, params).tolist(),
            "derivatives": derivatives_oracle.reference_entry(c.q, c.qd, tau, params)})
    return out


def _block_error(got, exact) -> float:
    """max |got - exact| / max |exact| (max |got - exact| where exact vanishes)."""
    got, exact = np.asarray(got, dtype=float), np.asarray(exact, dtype=float)
    err = float(np.max(np.abs(got - exact)))
    scale = float(np.max(np.abs(exact)))
    return err / scale if scale > 0 else err


def _verify_derivatives(pin, configs, params: RobotParams = PAPER) -> dict:
    """The verifier's own derivatives route (crossval.engines.derivatives_: Pinocchio's RNEA
    derivatives through the KKT elimination, its dM/dq) against the exact derivatives at every
    configuration and its torques, each block to the ``derivatives`` row of that engine; raises
    CrossvalError on a disagreement. The record of what was verified (a verifier without
    exact rolling verifies the matrices only)."""
    from crossval.engines import derivatives_

    if pin is None:
        return {"engine": None, "note": "unverified"}
    if not pin.capabilities.exact_rolling or pin.name not in derivatives_.DERIVATIVES:
        return {"engine": pin.name, "note": f"{pin.name} has no exact-rolling derivatives "
                                            "route: unverified"}
    lim = table_bound("derivatives", pin.name)
    worst = 0.0
    for c, tau in zip(configs, derivatives_oracle.torques(configs, params)):
        exact = lagrangian_derivatives.acceleration_derivatives(c.q, c.qd, tau, params)
        got = derivatives_.acceleration_derivatives(pin, c.q, c.qd, tau)
        errs = {b: _block_error(getattr(got, b), getattr(exact, b))
                for b in ("dqdd_dq", "dqdd_dqd", "dqdd_dtau")}
        errs["dM"] = _block_error(derivatives_.term_derivatives(pin, c.q, np.zeros(9))["dM"],
                                  lagrangian_derivatives.mass_matrix_derivative(c.q, params))
        block = max(errs, key=errs.get)
        if not errs[block] <= lim:
            raise CrossvalError(f"oracle export: {pin.name}'s derivatives and the Lagrangian's "
                                f"disagree on {block} at configuration {c.name!r}: "
                                f"{errs[block]:.3e} > {lim:.0e}; nothing written")
        worst = max(worst, errs[block])
    return {"engine": pin.name, "tolerance": "derivatives", "bound": lim, "max_error": worst,
            "configurations": len(configs)}


def _compute_scenarios(names, horizons, pin, params, mode, jobs, step) -> dict:
    """{name: (name, lift-off time, n, n_check, rows | None, verification)}: in ``jobs``
    processes (longest first, so that they finish together) or in this one; ``step(name)``
    after each."""
    out = {}
    if jobs > 1 and len(names) > 1:
        pool = cf.ProcessPoolExecutor(max_workers=jobs, initializer=worker_initializer)
        try:
            order = sorted(names, key=lambda n: -horizons[n])
            futures = [pool.submit(_scenario_job, n, horizons[n], params, mode) for n in order]
            for fut in cf.as_completed(futures):
                res = fut.result()
                out[res[0]] = res
                step(res[0])
        except BaseException:
            terminate(pool)
            raise
        pool.shutdown()
        return out
    for name in names:
        tr, n, n_check, rows, verification = _scenario_data(name, horizons[name], pin, params,
                                                            mode)
        out[name] = (name, tr.lift_off_time, n, n_check, rows, verification)
        step(name)
    return out


def _scenario_entry(name, t_end, result, params: RobotParams) -> dict:
    sc = SCENARIOS[name]
    _, lift_off, n, n_check, rows, verification = result
    q0, qd0 = scaled_state(sc.q0, sc.qd0, params.R)
    return {"description": sc.description, "q0": q0.tolist(), "qd0": qd0.tolist(),
            "tau": sc.tau.tolist(), "t_end": float(t_end), "contact_safe": bool(sc.contact_safe),
            "sample_dt": ref.SAMPLE_DT, "n_samples": int(n), "n_check": int(n_check),
            "lift_off_time": lift_off, "csv": f"trajectories/{name}.csv", "columns": COLUMNS,
            "tolerance": TRAJECTORY_TOLERANCES, "verification": verification,
            "rows": rows.tolist()}


def build(*, quick: bool = False, table1: bool = False, verify="samples",
          table1_samples: int = TABLE1_SAMPLES, scenarios=None, params: RobotParams = PAPER,
          jobs: int | None = None, progress=_no_progress) -> tuple[dict, dict[str, str]]:
    """(oracle.json document, {csv name: text}) for the robot ``params``. ``quick``: 10
    configurations, horizons capped at 0.5 s. ``verify``: "samples", "integration" or "none"
    (module docstring; True and False mean "samples" and "none"). ``jobs``: processes for the
    scenarios (default 2, or 1 on a 1-core machine). ``progress(label, done, total)`` is called
    before and after each step (the matrices, the scenarios, each scenario, Table 1)."""
    mode = _verify_mode(verify)
    names = [n for n in SCENARIOS if scenarios is None or n in scenarios]
    total, done = 1 + len(names) + int(table1), [0]
    progress("matrices at the configurations", 0, total)
    pin = verifier_engine(params) if mode != "none" else None
    if mode != "none" and pin is None:
        raise CrossvalError("oracle export: no engine loads to verify the data "
                            "(use --verify none to export unverified)")
    configs = ref.configurations(quick)
    if pin is not None:
        _verify_matrices(pin, configs, params)
    derivatives_verified = _verify_derivatives(pin, configs, params)
    doc = {
        "format": "crossval-oracle",
        "data_version": DATA_VERSION,
        "generator": {"source": _generator_text(pin, mode), "verify": mode,
                      "quick": quick, "numpy": np.__version__, "scipy": scipy.__version__},
        "coordinates": list(ref.COORDINATES),
        "units": {**ref.UNITS, "t": "s", "lengths": "R (shell radius)", "angles": "rad"},
        "conventions": "q = [phi, theta, psi, x, y, a1..a4]; W_R_B = Rz(phi) Rx(theta) Rz(psi); "
                       "M qdd + V + G = A^T lambda + F; bias = V + G; A qd = 0 (rolling); "
                       "F = [0, 0, 0, 0, 0, tau1..tau4] (motor torques on a1..a4); "
                       "U = sum m g (z_i - R) (energy compared up to a constant)",
        "params": params.as_dict(),
        "tolerances": _tolerances(pin, mode, table1, derivatives_verified),
        "configurations": _configuration_entries(configs, params),
        "derivatives_verification": derivatives_verified,
        "scenarios": {},
        "scenarios_not_exported": {},
        "table1": None,
    }
    done[0] = 1
    horizons = {name: (min(SCENARIOS[name].t_end, ref.QUICK_HORIZON) if quick
                       else SCENARIOS[name].t_end) for name in names}
    progress(f"scenarios ({len(names)})", 1, total)

    def step(name):
        done[0] += 1
        progress(f"scenario {name}", done[0], total)

    jobs = min(2, os.cpu_count() or 1) if jobs is None else jobs
    out = _compute_scenarios(names, horizons, pin, params, mode, jobs, step)
    csvs = {}
    for name in names:  # in the registry's order, whatever order the pool finished in
        lift_off, n_check, rows = out[name][1], out[name][3], out[name][4]
        if rows is None:
            doc["scenarios_not_exported"][name] = (
                f"the reference's normal force is below {MIN_NORMAL_FRACTION:g} weight from "
                f"t = 0 (lift-off at {lift_off:g} s) for robot {params.name!r}: no sample "
                "to check")
            continue
        csvs[f"trajectories/{name}.csv"] = csv_text(name, rows, n_check, params)
        doc["scenarios"][name] = _scenario_entry(name, horizons[name], out[name], params)
    if table1:
        progress("Table 1", done[0], total)
        doc["table1"] = _table1(table1_samples, params)
        done[0] += 1
    progress("done", done[0], total)
    return doc, csvs


def export(directory, *, quick: bool = False, table1: bool = False, verify="samples",
           scenarios=None, params: RobotParams = PAPER, jobs: int | None = None,
           progress=_no_progress) -> list[Path]:
    """Write the reference data of the robot ``params`` into ``directory`` (created, and
    checked writable before any work: ParameterError naming it); returns the files written.
    ``scenarios``: a subset of the named scenarios (default all); other arguments as
    :func:`build`."""
    from crossval.foundations.outputs import writable_folder

    out = writable_folder(directory, "oracle export DIRECTORY")
    writable_folder(out / "trajectories", "oracle export DIRECTORY")
    doc, csvs = build(quick=quick, table1=table1, verify=verify, scenarios=scenarios,
                      params=params, jobs=jobs, progress=progress)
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
