"""The four-pendulum column of Table 1 again, through every engine, against the geometry.

For each angle set alpha, from an engine's model facts (:meth:`facts`, which include the static
mass at the centre and the bobs' own inertia):

    moving-mass CoM      ``c = facts.com * total_mass / (4 m)``
    moving-mass inertia  ``I = facts.inertia - (I_s + 4 bob_inertia) 1``

compared with :class:`~crossval.studies.table1.designs.FourPendulums` at the same angles:
largest ``|c_engine - c_geometry| / R``, ``|I_engine - I_geometry| / (4 m R^2)``, and the
eccentricity e and e^2 differences (moving masses alone, and with the static inertia I_s 1).
The angle sets are uniform samples plus the geometry's optimised eccentricity extremes and
torque-arm maximisers, so the engine also reproduces the column's cells: e at the extremal
configurations and the support ``c . d / R`` at the maximisers of the first two (extremal)
directions. Which engines run is decided by the registry alone
(:func:`crossval.engines.available_engines`: by default every registered engine whose adapter
loads); one that does not load is recorded in the table as skipped with the reason.
:func:`engine_checks` reduces each engine to one number (the largest of the three relative
differences; inf when skipped) for the tolerance ``table1_engine_crosscheck`` (exact up to
rounding), applied by ``crossval run``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from crossval.foundations.params import RobotParams
from crossval.studies.table1.designs import FourPendulums
from crossval.studies.table1.sampling import eccentricity_of, inertia_tensors


def _engine_moving_masses(eng, params: RobotParams, alphas: np.ndarray):
    """(CoM, inertia) of the four bobs alone from the engine's model facts, per angle set."""
    com_e, I_e = [], []
    for a in alphas:
        f = eng.facts(a)
        com_e.append(np.asarray(f.com) * f.total_mass / (4.0 * params.m))
        I_e.append(np.asarray(f.inertia) - (params.I_s + 4.0 * params.bob_inertia) * np.eye(3))
    return np.array(com_e), np.array(I_e)


def _compare(eng, params: RobotParams, alphas: np.ndarray, geometry: dict) -> dict[str, Any]:
    """One engine's differences from the geometry, plus its per-config e and moving CoM."""
    com_e, I_e = _engine_moving_masses(eng, params, alphas)
    e_e = eccentricity_of(I_e)
    es_e = eccentricity_of(I_e + params.I_s * np.eye(3))
    e_g, es_g = geometry["e"], geometry["e_static"]
    return {
        "n_configs": int(alphas.shape[0]),
        "com_max_abs_over_R": float(np.max(np.abs(com_e - geometry["com"]))) / params.R,
        "inertia_max_abs_over_4mR2":
            float(np.max(np.abs(I_e - geometry["I"]))) / (4 * params.m * params.R**2),
        "eccentricity_max_abs": float(np.max(np.abs(e_e - e_g))),
        "eccentricity_squared_max_abs": float(np.max(np.abs(e_e**2 - e_g**2))),
        "eccentricity_squared_with_static_max_abs": float(np.max(np.abs(es_e**2 - es_g**2))),
        "eccentricity_with_static_max_abs": float(np.max(np.abs(es_e - es_g))),
        "eccentricity": e_e.tolist(),
        "eccentricity_with_static": es_e.tolist(),
        "com_moving": com_e.tolist(),
        "versions": eng.versions(),
    }


def select_engines(engines=None) -> tuple[tuple[str, ...], dict[str, str]]:
    """(engines to cross-check, registered engines left out -> why). ``engines`` None: every
    registered engine whose adapter loads (:func:`crossval.engines.available_engines`), the
    others left out with the reason; a list of names is taken as it is."""
    if engines is not None:
        return tuple(engines), {}
    from crossval.engines import available_engines

    status = available_engines()
    return (tuple(name for name, why in status.items() if why is None),
            {name: why for name, why in status.items() if why is not None})


def engine_crosscheck(params: RobotParams, alphas: np.ndarray, engines=None) -> dict[str, dict]:
    """The four-pendulum quantities through the engines vs table1's geometry, same angles.

    ``engines``: engine names, or None for every registered engine whose adapter loads
    (:func:`select_engines`); a named engine that does not load gets ``{"skipped": reason}``.
    Moving-mass CoM = facts.com * total_mass / (4 m) (facts.com includes the static mass at the
    centre); moving inertia = facts.inertia - (I_s + 4 bob_inertia) 1. Differences are reported
    relative to R and 4 m R^2; the eccentricities (moving masses alone, and with the static
    inertia) are compared as they are.
    """
    from crossval.engines import get_engine
    from crossval.errors import EngineNotAvailable

    design = FourPendulums(params)
    alphas = np.atleast_2d(np.asarray(alphas, dtype=float))
    I_g = inertia_tensors(design, alphas)
    geometry = {"com": design.com(alphas), "I": I_g, "e": eccentricity_of(I_g),
                "e_static": eccentricity_of(I_g + params.I_s * np.eye(3))}
    out: dict[str, Any] = {}
    for name in select_engines(engines)[0]:
        try:
            eng = get_engine(name, params)
        except EngineNotAvailable as exc:
            out[name] = {"skipped": str(exc)}
            continue
        try:
            out[name] = _compare(eng, params, alphas, geometry)
        finally:
            eng.close()
    return out


def engine_column(params: RobotParams, arm: dict, ecc: dict, rng: np.random.Generator,
                  n_engine: int, engines=None) -> dict[str, dict]:
    """The cross-check over n_engine uniform angle sets, the optimised eccentricity extremes
    (``ecc``) and the torque-arm maximisers (``arm["checks"]``), with the column's cells as each
    engine gives them; a registered engine left out (``engines`` None, adapter does not load)
    is recorded as ``{"skipped": reason}``."""
    names, left_out = select_engines(engines)
    maximisers = [ch for ch in arm["checks"] if ch["config"] is not None]
    alphas = np.concatenate([rng.uniform(0, 2 * np.pi, (n_engine, 4)),
                             np.array([ecc["min_config"], ecc["max_config"]])])
    alphas = np.concatenate([alphas] + [np.array([ch["config"]]) for ch in maximisers])
    out = engine_crosscheck(params, alphas, names)
    for r in out.values():
        if "skipped" in r:
            continue
        r["eccentricity_at_geometry_min_config"] = r["eccentricity"][n_engine]
        r["eccentricity_at_geometry_max_config"] = r["eccentricity"][n_engine + 1]
        # CoM . d from the engine at the optimiser's maximisers (rows n_engine + 2 onwards)
        r["support_at_geometry_maximisers"] = [
            float(np.asarray(c) @ np.array(ch["direction"]) / params.R)
            for c, ch in zip(r["com_moving"][n_engine + 2:], maximisers)]
        del r["eccentricity"], r["eccentricity_with_static"], r["com_moving"]
        s = r["support_at_geometry_maximisers"]
        r["column"] = {"torque_arm_min": s[0], "torque_arm_max": s[1],
                       "eccentricity_min": r["eccentricity_at_geometry_min_config"],
                       "eccentricity_max": r["eccentricity_at_geometry_max_config"]}
    return {**out, **{name: {"skipped": why} for name, why in left_out.items()}}


def engine_checks(result: dict) -> list[dict]:
    """The four-pendulum column's engine cross-check as (engine, where, value): the largest of the
    CoM (/R), inertia (/4 m R^2) and e^2 differences between the engine and the geometry; a
    skipped engine gives value inf."""
    out = []
    for name, r in result["designs"]["four_pendulums"]["engines"].items():
        if "skipped" in r:
            out.append({"engine": name, "where": f"skipped: {r['skipped']}", "value": float("inf")})
            continue
        value = max(r["com_max_abs_over_R"], r["inertia_max_abs_over_4mR2"],
                    r["eccentricity_squared_max_abs"])
        out.append({"engine": name, "where": f"four pendulums, {r['n_configs']} angle sets",
                    "value": float(value)})
    return out
