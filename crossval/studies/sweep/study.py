"""The whole sweep, one runner for every family with a sweep part: validate, draw each family's
cases, run them, shrink what fails, merge the rows and settings, summarize.

The families run in registry order (:func:`crossval.families.registry.with_part`), each with a
count > 0; their case numbers continue across families (the first family's cases are 0 .. n-1,
the next family's from n on). Each family's cases go through
:func:`~crossval.studies.sweep.cluster.run_cases` with its task, and its results are merged into
the first family's: its rows with the others (worst first), ``n`` the total, its count under its
key (``settings["known"]``), its wall time added (and under ``<key>_wall_s``).
"""

from __future__ import annotations

import math

from crossval.errors import ParameterError
from crossval.families.base import SweepPart
from crossval.families.common.deadline import DEFAULT_TIMEOUT
from crossval.families.common.rows import sort_rows
from crossval.families.common.sweep_cases import DEFAULT_SEED, DEFAULT_T_END
from crossval.families.common.sweep_engines import resolve_engines
from crossval.families.common.sweep_planted_failures import check_mutation
from crossval.families.registry import family, with_part
from crossval.studies.sweep.cluster import run_cases
from crossval.studies.sweep.summary import sweep_summary, write_outputs


def _bad_count(n) -> bool:
    return isinstance(n, bool) or not isinstance(n, int) or n < 0


def _label(part: SweepPart) -> str:
    return part.key or "n"


def plan(n: int | None = None, counts: dict[str, int] | None = None) -> list[tuple]:
    """[(family, count)] of a sweep, in registry order, counts > 0 only: ``n`` the default
    family's (the one whose sweep part has no option), ``counts`` {family name: count} of any.
    ParameterError for a count that is not an integer >= 0, a family without a sweep part, or
    nothing to run."""
    given = {}
    default = next((f for f in with_part("sweep") if f.sweep.option is None), None)
    if n is not None:
        if default is None:
            raise ParameterError(f"n: {n!r}: no registered family takes the sweep's -n")
        given[default.name] = n
    for name, count in (counts or {}).items():
        fam = family(name)
        if fam.sweep is None:
            raise ParameterError(f"{name}: the check family has no sweep part")
        given[name] = count
    for name, count in given.items():
        if _bad_count(count):
            raise ParameterError(f"{_label(family(name).sweep)}: {count!r} must be an integer >= 1")
    out = [(f, given[f.name]) for f in with_part("sweep") if given.get(f.name)]
    if not out:
        first = next(iter(given), None)
        label = "n" if first is None else _label(family(first).sweep)
        raise ParameterError(f"{label}: {given.get(first)!r} must be an integer >= 1")
    return out


def shrink_failing(part: SweepPart, rows: list[dict], cases, engines, per_engine: int, *,
                   mutation: str | None = None, timeout=DEFAULT_TIMEOUT) -> list[dict]:
    """Shrink up to ``per_engine`` failing cases of each engine (serially, in this process)."""
    by_index = {c.index: c for c in cases}
    shrunk = []
    for engine in engines:
        failing = [r for r in rows if r["engine"] == engine and r["status"] == "fail"]
        for r in failing[:per_engine]:
            shrunk.append(part.shrink(by_index[r["case"]], engine, mutation=mutation,
                                      timeout=timeout))
    return shrunk


def run_family(part: SweepPart, n: int, *, seed: int, engines, scheduler: str | None,
               n_workers: int, t_end: float | None, timeout: float | None,
               mutation: str | None, progress: bool, first_index: int,
               shrink_failures: int) -> dict:
    """One family's ``n`` cases (numbered from ``first_index``) on the runner: {"settings",
    "execution", "rows"} (rows worst first), and "shrunk" when the family shrinks and
    ``shrink_failures`` > 0."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError(f"{_label(part)}: {n!r} must be an integer >= 1")
    check_mutation(mutation)
    engines = part.engines(resolve_engines(engines))
    cases = part.cases(n, seed, first_index, t_end)
    outs, info = run_cases(cases, engines=engines, scheduler=scheduler, n_workers=n_workers,
                           mutation=mutation, timeout=timeout, progress=progress,
                           task=part.task())
    rows = sort_rows([r for o in outs for r in o["rows"]])
    settings = {"n": n, **({part.key: n} if part.key else {}), "seed": seed,
                "engines": list(engines), "t_end": None, "timeout_s": timeout,
                "mutation": mutation}
    settings.update(part.settings(n, t_end))
    results = {
        "settings": settings,
        "execution": {**info, "cases_per_s": n / info["wall_s"] if info["wall_s"] > 0 else math.nan,
                      "case_wall_s": [o["case_wall_s"] for o in outs]},
        "rows": rows,
    }
    if shrink_failures and part.shrinks:
        results["shrunk"] = shrink_failing(part, rows, cases, engines, shrink_failures,
                                           mutation=mutation, timeout=timeout)
    return results


def merge(base: dict | None, more: dict, key: str) -> dict:
    """One results dict of two families' (``base`` None: ``more``): the rows together, worst
    first; ``base``'s settings with ``n`` the total and ``key`` ``more``'s count; wall times
    added (``<key>_wall_s`` ``more``'s), the per-case wall times one after the other."""
    if base is None:
        return more
    settings = {**base["settings"], "n": base["settings"]["n"] + more["settings"]["n"],
                key: more["settings"]["n"]}
    ex_b, ex_m = base["execution"], more["execution"]
    wall = ex_b["wall_s"] + ex_m["wall_s"]
    execution = {**ex_b, "wall_s": wall, f"{key}_wall_s": ex_m["wall_s"],
                 "cases_per_s": settings["n"] / wall if wall > 0 else math.nan,
                 "case_wall_s": ex_b["case_wall_s"] + ex_m["case_wall_s"]}
    return {"settings": settings, "execution": execution,
            "rows": sort_rows(base["rows"] + more["rows"])}


def run_sweep(n: int | None = None, *, counts: dict[str, int] | None = None,
              seed: int = DEFAULT_SEED, engines=None, scheduler: str | None = None,
              n_workers: int = 2, out_dir=None, t_end: float = DEFAULT_T_END,
              timeout: float | None = DEFAULT_TIMEOUT, mutation: str | None = None,
              progress: bool = True, shrink_failures: int = 0) -> dict:
    """A seeded random sweep; returns {"settings", "execution", "rows", "summary"}.

    Args:
        n: cases of the default family (the random scenarios, ``crossval sweep -n``).
        counts: {family name: cases} of any family with a sweep part (``{"known": 3}``:
            ``--known 3``); 0 or absent: none of its cases.
        engines: engine names (None: every registered engine that loads). A named engine that
            does not load gives an ``error`` row per case with its reason.
        scheduler: None for a LocalCluster of ``n_workers`` processes (1 thread each), a
            scheduler address ("tcp://host:8786") to use an existing cluster unchanged, or
            "serial" to run the same task function in this process.
        out_dir: when given, writes sweep_results.csv and sweep_summary.json there.
        t_end: horizon of the cases whose horizon the sweep sets (s). timeout: wall-clock limit
            per case (s, None = none).
        mutation: plant one bug (:mod:`crossval.families.common.sweep_planted_failures`).
        shrink_failures: shrink up to this many failing cases per engine of each family that
            shrinks (serially, in this process) and attach the pytest test of each to the
            summary (``summary["shrunk"]``).
    """
    families = plan(n, counts)
    if scheduler is None and (not isinstance(n_workers, int) or n_workers < 1):
        raise ParameterError(f"n_workers: {n_workers!r} must be an integer >= 1")
    merged, shrunk, first = None, None, 0
    for fam, count in families:
        out = run_family(fam.sweep, count, seed=seed, engines=engines, scheduler=scheduler,
                         n_workers=n_workers, t_end=t_end, timeout=timeout, mutation=mutation,
                         progress=progress, first_index=first, shrink_failures=shrink_failures)
        first += count
        if "shrunk" in out:
            shrunk = (shrunk or []) + out["shrunk"]
        merged = merge(merged, out, _label(fam.sweep))
    results = {k: merged[k] for k in ("settings", "execution", "rows")}
    results["summary"] = sweep_summary(results)
    if shrunk is not None:
        results["summary"]["shrunk"] = shrunk
    if out_dir is not None:
        write_outputs(results, out_dir)
    return results
