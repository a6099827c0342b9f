"""``crossval conformance``'s work: each registered library's measured velocity representation
and the oracle's checks, as one JSON-ready document.

For each library of the registry (:mod:`crossval.conformance.libraries`):

* not installed (``importlib.metadata``): named with its install command, nothing run;
* installed: for each representation its adapter offers, the **measured** representation (the
  library's own floating-base M_lib at :data:`MEASURE_N` seeded configurations mapped with each
  candidate T of :data:`crossval.conformance.maps.REPRESENTATIONS`, M = T^T M_lib T, against the
  hand-derived Lagrangian's M; the candidate within the oracle's M bound at every configuration
  is the measured one; for a library that computes in float32, the one within float32
  rounding, with "precision": "float32"; "none" when no candidate is), then the oracle's checks
  (:func:`crossval.oracle.run_check`) its capabilities bring: the matrix checks for every
  representation; the trajectory, known-answer and closed-loop checks for the library's default
  representation only (a simulation does not depend on how its matrices are mapped);
* a library whose adapter raises (at import, construction or measurement) is recorded with the
  one-line error; a check that fails is a finding, not an error.

The finding per library (:func:`finding`) is generated from these results.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import os
import platform
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from crossval.conformance import installs, maps
from crossval.conformance.findings import finding
from crossval.conformance.libraries import CAPABILITIES, Library, Offer
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.sampling import random_configurations
from crossval.grading.bounds import tolerance
from crossval.grading.verdict import OracleCheck, _failure_text

#: Seeded configurations at which the representation is measured, and their seed.
MEASURE_N = 4
MEASURE_SEED = 20161
#: The closed-loop scenarios run for a library with "closed_loop", and their horizon with
#: --quick (s; 20 control ticks).
CLOSED_LOOP_SCENARIOS = ("line", "turn", "stop", "disturbance")
CLOSED_LOOP_QUICK_S = 0.2


@dataclass
class OfferResult:
    """One representation of one library: its measurement and its oracle report."""

    offer: Offer
    measurement: dict  #: :func:`measure_representation`'s
    report: object  #: a crossval.oracle.Report


@dataclass
class LibraryResult:
    library: Library
    version: str | None  #: installed version (None: not installed)
    error: str = ""  #: one line, when the adapter raised
    offers: list[OfferResult] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def status(self) -> str:
        return ("not installed" if self.version is None else "error" if self.error
                else "ran")


def measure_representation(impl, params: RobotParams = PAPER, n: int = MEASURE_N,
                           seed: int = MEASURE_SEED) -> dict:
    """{"measured": name or "none", "errors": {candidate: worst relative M error}, "bound",
    "configurations"}: the library's M_lib (``impl.library_terms``) mapped with each candidate
    T against the Lagrangian's M (max-abs relative error, worst over the configurations)."""
    from crossval import lagrangian

    bound = tolerance("oracle_mass_matrix").bound
    if not callable(getattr(impl, "library_terms", None)):
        return {"measured": "not measured (no library_terms)", "errors": {}, "bound": bound,
                "configurations": 0}
    errors = dict.fromkeys(maps.REPRESENTATIONS, 0.0)
    for q, _ in random_configurations(n, seed):
        M_lib = np.asarray(impl.library_terms(maps.base_pose(q, params.R), q[5:], None)[0])
        M_ref = lagrangian.mass_matrix(q, params)
        for rep in maps.REPRESENTATIONS:
            T = maps.velocity_map(rep, q, params.R)
            err = float(np.max(np.abs(T.T @ M_lib @ T - M_ref)) / np.max(np.abs(M_ref)))
            errors[rep] = max(errors[rep], err if np.isfinite(err) else np.inf)
    within = [rep for rep, e in errors.items() if e <= bound]
    precision = "float64"
    if not within:  # a float32 library: named to its rounding (conformance_float32_representation)
        within = [rep for rep, e in errors.items()
                  if e <= tolerance("conformance_float32_representation").bound]
        precision = "float32" if within else "none"
    return {"measured": within[0] if len(within) == 1 else ("none" if not within
                                                            else " or ".join(within)),
            "precision": precision, "errors": errors, "bound": bound, "configurations": n}


def check_names(lib: Library, default: bool, scenarios=None) -> list[str]:
    """The oracle's checks ``lib``'s capabilities (``lib.can``: "matrices", "simulate",
    "known", "derivatives") bring (the non-matrix ones only for its ``default``
    representation)."""
    from crossval.oracle import check_names as all_names

    names = []
    for n in all_names(scenarios):
        kind = ("simulate" if n.startswith("trajectory:") else "known" if n.startswith("known:")
                else "derivatives" if n.startswith("derivatives:") else "matrices")
        if kind in lib.can and (kind == "matrices" or default):
            names.append(n)
    return names


def closed_loop_checks(impl, params: RobotParams, quick: bool, tier) -> list[OracleCheck]:
    """Each closed-loop scenario on the library's plant (``impl.closed_loop_plant``) with
    crossval's controller, its log checked against the exact reference; the checks renamed
    ``closed_loop:<scenario>:<channel>``."""
    from crossval.closedloop.scenarios import run_scenario
    from crossval.families.closed_loop.oracle import (
        closed_loop_file_checks,
        write_closed_loop_log,
    )

    t_end = CLOSED_LOOP_QUICK_S if quick else None
    out = []
    with tempfile.TemporaryDirectory(prefix="crossval-conformance-") as tmp:
        for sc in CLOSED_LOOP_SCENARIOS:
            run = run_scenario(sc, impl, params, t_end=t_end)
            path = write_closed_loop_log(run, Path(tmp) / f"{sc}.csv")
            _, checks = closed_loop_file_checks(path, sc, tier=tier, t_end=t_end)
            out += [dataclasses.replace(c, name=c.name.replace("closed_loop:",
                                                               f"closed_loop:{sc}:", 1),
                                        where=c.where.replace(f" ({path.name})", ""))
                    for c in checks]
    return out


def run_offer(lib: Library, offer: Offer, *, default: bool, quick: bool, tier,
              params: RobotParams, scenarios=None) -> OfferResult:
    """One representation of ``lib``: measured, then checked."""
    from crossval.oracle import Report, run_check

    impl = lib.adapter(offer)
    measurement = measure_representation(impl, params)
    checks = [run_check(impl, n, quick, tier=tier, params=params)
              for n in check_names(lib, default, scenarios)]
    if default and "closed_loop" in lib.can:
        checks += closed_loop_checks(impl, params, quick, tier)
    report = Report(implementation=f"{lib.name} ({offer.representation})", checks=checks,
                    quick=quick, robot=params.name)
    return OfferResult(offer, measurement, report)


def run_library(lib: Library, *, quick: bool, tier, params: RobotParams = PAPER,
                scenarios=None) -> LibraryResult:
    """``lib``: not installed, run (every offer), or the one-line error its adapter raised."""
    unknown = [c for c in lib.can if c not in CAPABILITIES]
    if unknown:
        from crossval.errors import ParameterError

        raise ParameterError(f"conformance registry: {lib.name}: unknown capability "
                             f"{unknown[0]!r}; known: {', '.join(CAPABILITIES)}")
    version = lib.installed_version()
    out = LibraryResult(lib, version)
    if version is None:
        return out
    start = time.perf_counter()
    default = next((o for o in lib.offers if o.default), lib.offers[0])
    try:
        for offer in lib.offers:
            out.offers.append(run_offer(lib, offer, default=offer is default, quick=quick,
                                        tier=tier, params=params, scenarios=scenarios))
    except Exception as exc:  # the library's failure is reported, the others still run
        out.error = _failure_text(exc)
    out.seconds = time.perf_counter() - start
    return out


def provenance() -> dict:
    """Machine, versions, date and commit (:func:`crossval.foundations.provenance.git_commit`),
    as results.json records them."""
    from crossval.foundations.provenance import git_commit
    from crossval.studies.run import versions

    return {"created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "commit": git_commit(), "versions": versions(),
            "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                        "processor": platform.processor() or platform.machine()}}


def check_record(c: OracleCheck) -> dict:
    """A check as the JSON holds it: value, bound, grade, diagnosis."""
    p = c.details.get("profile") or {}
    return {"name": c.name, "status": c.status, "value": c.value, "bound": c.tolerance,
            "tolerance_name": c.tolerance_name, "quantity": c.quantity, "where": c.where,
            "grade": p.get("grade"), "tier": p.get("tier"), "diagnosis": c.diagnosis,
            "diagnoses": [d.get("name") for d in c.details.get("diagnoses") or []],
            "note": c.note}


def library_record(res: LibraryResult) -> dict:
    """One library's entry of conformance.json."""
    lib = res.library
    install = installs.load()["libraries"].get(lib.distribution)
    doc = {"library": lib.name, "distribution": lib.distribution, "version": res.version,
           "version_measured": lib.version, "status": res.status, "install": lib.install,
           "install_cost": install, "ci": installs.in_ci_budget(install),
           "can": list(lib.can), "error": res.error, "seconds": round(res.seconds, 2),
           "representations": [
               {"representation": o.offer.representation, "label": o.offer.label,
                "adapter": f"{lib.module}.{o.offer.adapter}", "default": o.offer.default,
                "documented": o.offer.representation, **o.measurement,
                "passed": o.report.passed, "checks": [check_record(c) for c in o.report.checks]}
               for o in res.offers]}
    doc["finding"] = finding(doc, lib.notes)
    return doc


#: The last measured conformance.json, committed (``crossval conformance --out DIR`` on the
#: machine its provenance names, copied here): the page shows it for a library not installed.
RECORDED = Path(__file__).with_name("measured.json")


def recorded(path: Path = RECORDED) -> dict:
    """{library name: its entry in the recorded document, with the document's "created" and
    "commit"} ({} when nothing is recorded)."""
    import json

    from crossval.errors import DataFileError

    if not path.exists():
        return {}
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise DataFileError(f"{path}: not JSON ({exc.msg}, line {exc.lineno})") from None
    return {e["library"]: {**e, "created": doc.get("created"), "commit": doc.get("commit")}
            for e in doc.get("libraries", []) if e.get("status") == "ran"}


def document(results: list[LibraryResult], *, quick: bool, tier: str,
             params: RobotParams = PAPER) -> dict:
    """conformance.json: provenance, the oracle's settings and one entry per library (a
    library not installed carries its last recorded result, when there is one)."""
    from crossval.foundations.jsonio import jsonable
    from crossval.oracle.conformance import settings

    reports = [o.report for r in results for o in r.offers]
    last = recorded()
    libs = []
    for r in results:
        entry = library_record(r)
        if r.version is None and r.library.name in last:
            entry["last_measured"] = last[r.library.name]
        libs.append(entry)
    return jsonable({"format": "crossval-conformance-matrix", "quick": quick, "tier": tier,
                     **provenance(), "install_budget": installs.load().get("budget"),
                     "settings": settings(reports, params, tier), "libraries": libs})
