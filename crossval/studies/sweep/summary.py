"""What a sweep's rows add up to: counts, distributions against the bounds, the worst cases with
the command that reproduces each, and the two output files (CSV rows, JSON summary).

Which family a row, a worst-case entry or a case belongs to is :func:`part_of`'s answer (the
sweep parts' :meth:`~crossval.families.base.SweepPart.owns`); the distributions come per row
kind, in the order of the families' ``kinds``."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from crossval.checks.trajectories import REFERENCE
from crossval.families.base import SweepPart
from crossval.families.common.rows import QUANTITIES, STATUSES, ratio
from crossval.families.registry import with_part
from crossval.foundations import jsonio

CSV_NAME = "sweep_results.csv"
JSON_NAME = "sweep_summary.json"


def sweep_parts() -> tuple[SweepPart, ...]:
    """The registered families' sweep parts, in registry order."""
    return tuple(f.sweep for f in with_part("sweep"))


def part_of(item) -> SweepPart:
    """The sweep part a row, a worst-case entry (dicts) or a case belongs to: the first that
    :meth:`~crossval.families.base.SweepPart.owns` it, else the default family's (the one
    without an option)."""
    parts = sweep_parts()
    for part in parts:
        if part.option is not None and part.owns(item):
            return part
    return next((p for p in parts if p.option is None), SweepPart())


def kinds() -> tuple[str, ...]:
    """Every row kind of the families' sweeps: the distributions' order."""
    return tuple(k for part in sweep_parts() for k in part.kinds)


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def _number(x) -> bool:
    return isinstance(x, (int, float))


def _as_compared(x: float) -> float:
    """A compared value; NaN (a failed, diverged check) as +inf."""
    return math.inf if math.isnan(x) else x


def _stats(values: list[float]) -> dict:
    a = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):  # inf - inf between two +inf (failed) values: nan
        median, p90 = float(np.median(a)), float(np.quantile(a, 0.9))
    return {"n": int(a.size), "min": float(a.min()),
            "median": math.inf if math.isnan(median) else median,
            "p90": math.inf if math.isnan(p90) else p90, "max": float(a.max())}


def reproduce_command(row_or_case, settings: dict, engine: str | None = None) -> str:
    """The command that reruns one case (a row or a case) of a sweep of ``settings``: its
    family's (``crossval sweep --case SEED --t-end T``, ``--known-case SEED``, ...), with the
    engine and the mutation."""
    seed = row_or_case["seed"] if isinstance(row_or_case, dict) else row_or_case.seed
    cmd = part_of(row_or_case).command(seed, settings)
    if engine:
        cmd += f" --engines {engine}"
    if settings.get("mutation"):
        cmd += f" --mutation {settings['mutation']}"
    return cmd


def _counts(rows: list[dict]) -> dict:
    counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    counts["flagged"] = sum(bool(r["flag"]) for r in rows)
    counts["total"] = len(rows)
    return counts


def _distribution(rows: list[dict], quantity: str, kind: str) -> dict | None:
    """Stats of one quantity over the compared rows of one case kind: pass or fail, and the
    check ran (its bound is set; make_row leaves value and bound NaN otherwise). A value
    that is not finite (NaN: the engine diverged; inf: an event seen on one side only) failed
    its check, so it counts as +inf: it exceeds the bound and the bound does not hold (it must
    not drop out and leave "holds yes" behind)."""
    vals = [(_as_compared(r[quantity]), r[f"bound_{quantity}"]) for r in rows
            if r["kind"] == kind and r["status"] in ("pass", "fail")
            and _number(r.get(quantity)) and _finite(r.get(f"bound_{quantity}"))]
    if not vals:
        return None
    st = _stats([v for v, _ in vals])
    bounds = sorted({b for _, b in vals})
    st.update(bound=bounds[0] if len(bounds) == 1 else bounds,
              exceed=sum(v > b for v, b in vals), holds=all(v <= b for v, b in vals),
              max_over_bound=max(ratio(v, b) for v, b in vals))
    return st


def _distributions(rows: list[dict]) -> dict:
    extra = [k[len("bound_"):] for r in rows for k in r
             if k.startswith("bound_") and k[len("bound_"):] not in QUANTITIES]
    out: dict = {}
    every_kind = kinds()
    for q in list(QUANTITIES) + list(dict.fromkeys(extra)):
        for kind in every_kind:
            st = _distribution(rows, q, kind)
            if st is not None:
                out.setdefault(q, {})[kind] = st
    return out


def worst_quantity(row: dict) -> str:
    """The quantity of a row's ``worst_ratio``: the first whose value / bound is the largest
    over the row's checked quantities (those with a finite bound); "" when none was checked."""
    best, name = -math.inf, ""
    for key, bound in row.items():
        q = key[len("bound_"):]
        if key.startswith("bound_") and _finite(bound) and _number(row.get(q)):
            r = ratio(row[q], bound)
            if r > best:
                best, name = r, q
    return name


def _worst(rows: list[dict], settings: dict, n_worst: int) -> list[dict]:
    """The first n_worst rows (sorted worst first), the reference's own checks included, each
    with the quantity of its worst ratio (``worst_quantity``)."""
    keep = ("case", "seed", "engine", "status", "failing", "flag", "worst_ratio")
    return [{**{k: r[k] for k in keep}, "worst_quantity": worst_quantity(r),
             "message": r["message"], **part_of(r).worst_fields(r),
             "command": reproduce_command(r, settings,
                                          None if r["engine"] == REFERENCE else r["engine"])}
            for r in rows[:n_worst]]


def sweep_summary(results: dict, n_worst: int = 10) -> dict:
    """Distributions and worst cases of a sweep's rows.

    ``distributions[engine][quantity][kind]``: n, min, median, p90, max over the compared rows
    (pass or fail), the bound, how many exceed it and whether the bound holds over the sweep.
    ``counts[engine]``: rows per status and flagged (horizon-limited) rows.
    ``worst``: the n_worst worst rows with the command reproducing each from its seed.
    """
    rows, settings = results["rows"], results.get("settings", {})
    engines = sorted({r["engine"] for r in rows}, key=lambda e: (e != REFERENCE, e))
    by_engine = {e: [r for r in rows if r["engine"] == e] for e in engines}
    counts = {e: _counts(er) for e, er in by_engine.items()}
    ex = results.get("execution", {})
    return {"settings": settings,
            "execution": {k: v for k, v in ex.items() if k != "case_wall_s"},
            "counts": counts,
            "distributions": {e: _distributions(er) for e, er in by_engine.items()},
            "worst": _worst(rows, settings, n_worst),
            "ok": all(c["fail"] + c["error"] + c["timeout"] == 0 for c in counts.values())}


def _header_lines(summary: dict) -> list[str]:
    s, ex = summary["settings"], summary.get("execution", {})
    counted = [p for p in sweep_parts() if p.key and s.get(p.key)]
    of = ", ".join(f"{s[p.key]} {p.noun}" for p in counted)
    of = f" ({of})" if of else ""
    t_end = "per case" if counted and s.get("t_end") is None else f"{s.get('t_end')} s"
    lines = [f"sweep: {s.get('n')} cases{of}, seed {s.get('seed')}, t_end {t_end}, "
             f"engines {' '.join(s.get('engines', []))}"
             + (f", mutation {s['mutation']}" if s.get("mutation") else "")]
    if ex:
        lines.append(f"ran on {ex.get('scheduler')} with {ex.get('n_workers')} worker(s) in "
                     f"{ex.get('wall_s', math.nan):.1f} s "
                     f"({ex.get('cases_per_s', math.nan):.2f} cases/s)")
    return lines


def _count_lines(summary: dict) -> list[str]:
    lines = [(f"{'model':<11}{'pass':>6}{'fail':>6}{'error':>6}{'timeout':>8}{'skipped':>8}"
              f"{'flagged':>8}")]
    for e, c in summary["counts"].items():
        lines.append(f"{e:<11}{c['pass']:>6}{c['fail']:>6}{c['error']:>6}{c['timeout']:>8}"
                     f"{c['skipped']:>8}{c['flagged']:>8}")
    return lines


def _distribution_lines(summary: dict) -> list[str]:
    # 20 wide, wider for a longer quantity (the closed-loop checks') and then a space after it
    wq = max([20] + [len(q) + 1 for qs in summary["distributions"].values() for q in qs])
    lines = [(f"{'model':<11}{'quantity':<{wq}}{'kind':<7}{'n':>4}{'min':>10}{'median':>10}"
              f"{'p90':>10}{'max':>10}{'bound':>9}  holds")]
    for e, qs in summary["distributions"].items():
        for q, kinds in qs.items():
            for kind, st in kinds.items():
                b = st["bound"]
                bstr = f"{b:.0e}" if not isinstance(b, list) else "/".join(f"{x:.0e}" for x in b)
                holds = ("yes" if st["holds"]
                         else f"NO ({st['exceed']} over, max {st['max_over_bound']:.3g}x)")
                lines.append(f"{e:<11}{q:<{wq}}{kind:<7}{st['n']:>4}{st['min']:>10.2e}"
                             f"{st['median']:>10.2e}{st['p90']:>10.2e}{st['max']:>10.2e}"
                             f" {bstr:>8}  {holds}")  # a space: a list of bounds is wider
    return lines


def _worst_lines(summary: dict) -> list[str]:
    lines = ["worst cases:"]
    for w in summary["worst"]:
        worst, quantity = w["worst_ratio"], w.get("worst_quantity")  # absent: the ratio alone
        rstr = (f"{worst:.3g}x the {quantity} bound" if quantity else f"{worst:.3g}x bound") \
            if _finite(worst) else ""
        case, what = part_of(w).worst_text(w)
        lines.append(f"  case {case} {w['engine']} {w['status']} {rstr} {what}"
                     + (f" [{w['flag']}]" if w["flag"] else "") + f"\n    {w['command']}")
    return lines


def _shrunk_lines(sh: dict) -> list[str]:
    head = (f"shrunk failure ({sh['engine']}, case seed {sh['seed']}, {sh['runs']} runs): "
            f"{sh['nonzero_before']} -> {sh['nonzero_after']} nonzero inputs, "
            f"t_end {sh['t_end_before']:g} -> {sh['t_end_after']:g} s; fails {sh['failing']}")
    return [head, sh["pytest"]]


def format_summary(summary: dict) -> str:
    """A plain-text report section of :func:`sweep_summary`'s output."""
    lines = _header_lines(summary) + [""] + _count_lines(summary) + [""]
    lines += _distribution_lines(summary)
    if summary["worst"]:
        lines += [""] + _worst_lines(summary)
    for sh in summary.get("shrunk", []):
        lines += [""] + _shrunk_lines(sh)
    return "\n".join(lines)


def write_outputs(results: dict, out_dir) -> tuple[Path, Path]:
    """sweep_results.csv (one row per case x model, worst first) and sweep_summary.json (the
    project's JSON policy: non-finite numbers as "inf"/"nan" strings)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = results["rows"]
    cols: list[str] = []  # union in first-seen order: checks added to the pipeline show up too
    for r in rows:
        cols += [k for k in r if k not in cols]
    csv_path = out / CSV_NAME
    with csv_path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, restval="nan")
        w.writeheader()
        w.writerows(rows)  # str(float) is its shortest round-trip repr, numpy's floats too
    json_path = out / JSON_NAME
    json_path.write_text(jsonio.dumps(results["summary"], indent=1) + "\n")
    return csv_path, json_path
