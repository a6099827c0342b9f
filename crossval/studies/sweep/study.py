"""The whole sweep: validate, draw the cases, run them, sort the rows, summarize, shrink."""

from __future__ import annotations

import math

from crossval.errors import ParameterError
from crossval.studies.sweep.cases import DEFAULT_SEED, DEFAULT_T_END, make_cases
from crossval.studies.sweep.cluster import run_cases
from crossval.studies.sweep.deadline import DEFAULT_TIMEOUT
from crossval.studies.sweep.engines import resolve_engines
from crossval.studies.sweep.planted_failures import check_mutation
from crossval.studies.sweep.rows import sort_rows
from crossval.studies.sweep.shrink import shrink
from crossval.studies.sweep.summary import sweep_summary, write_outputs


def _check_arguments(n, t_end, scheduler, n_workers) -> None:
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError(f"n: {n!r} must be an integer >= 1")
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end: {t_end!r} must be a finite number > 0")
    if scheduler is None and (not isinstance(n_workers, int) or n_workers < 1):
        raise ParameterError(f"n_workers: {n_workers!r} must be an integer >= 1")


def shrink_failing(rows: list[dict], cases, engines, per_engine: int, *,
                    mutation: str | None = None, timeout=DEFAULT_TIMEOUT) -> list[dict]:
    """Shrink up to ``per_engine`` failing cases of each engine (serially, in this process)."""
    by_index = {c.index: c for c in cases}
    shrunk = []
    for engine in engines:
        failing = [r for r in rows if r["engine"] == engine and r["status"] == "fail"]
        for r in failing[:per_engine]:
            shrunk.append(shrink(by_index[r["case"]], engine, mutation=mutation, timeout=timeout))
    return shrunk


def run_sweep(n: int, *, seed: int = DEFAULT_SEED, engines=None, scheduler: str | None = None,
              n_workers: int = 2, out_dir=None, t_end: float = DEFAULT_T_END,
              timeout: float | None = DEFAULT_TIMEOUT, mutation: str | None = None,
              progress: bool = True, shrink_failures: int = 0) -> dict:
    """A seeded random sweep of n cases; returns {"settings", "rows", "execution", "summary"}.

    Args:
        engines: engine names (None: every registered engine that loads). A named engine that
            does not load gives an ``error`` row per case with its reason.
        scheduler: None for a LocalCluster of ``n_workers`` processes (1 thread each), a
            scheduler address ("tcp://host:8786") to use an existing cluster unchanged, or
            "serial" to run the same task function in this process.
        out_dir: when given, writes sweep_results.csv and sweep_summary.json there.
        t_end: horizon of every case (s). timeout: wall-clock limit per case (s, None = none).
        mutation: plant one bug (:mod:`crossval.studies.sweep.planted_failures`).
        shrink_failures: shrink up to this many failing cases per engine (serially,
            in this process) and attach the pytest test of each to the summary.
    """
    _check_arguments(n, t_end, scheduler, n_workers)
    check_mutation(mutation)
    engines = resolve_engines(engines)
    cases = make_cases(n, seed, t_end)
    outs, info = run_cases(cases, engines=engines, scheduler=scheduler, n_workers=n_workers,
                           mutation=mutation, timeout=timeout, progress=progress)
    rows = sort_rows([r for o in outs for r in o["rows"]])
    # the samples every case ran with (one horizon for all): SAMPLE_SPACING is the nominal
    # spacing, exact only when t_end is a multiple of it (t_end 0.125: 13 samples, 0.0104 s)
    n_samples = cases[0].n_samples
    results = {
        "settings": {"n": n, "seed": seed, "engines": list(engines), "t_end": t_end,
                     "timeout_s": timeout, "mutation": mutation, "n_samples": n_samples,
                     "sample_spacing_s": t_end / (n_samples - 1)},
        "execution": {**info, "cases_per_s": n / info["wall_s"] if info["wall_s"] > 0 else math.nan,
                      "case_wall_s": [o["case_wall_s"] for o in outs]},
        "rows": rows,
    }
    results["summary"] = sweep_summary(results)
    if shrink_failures:
        results["summary"]["shrunk"] = shrink_failing(
            rows, cases, engines, shrink_failures, mutation=mutation, timeout=timeout)
    if out_dir is not None:
        write_outputs(results, out_dir)
    return results
