"""``crossval sweep``: the command line of the sweep.

Its case options come from the registered families' sweep parts
(:class:`crossval.families.base.SweepPart`), in registry order: the default family's ``-n N`` and
``--case SEED``, every other family's ``--<option> K`` and ``--<option>-case SEED``, each with
the part's help.
"""

from __future__ import annotations

import argparse

from crossval.errors import ParameterError
from crossval.families.base import SweepPart
from crossval.families.common.deadline import DEFAULT_TIMEOUT
from crossval.families.common.rows import sort_rows
from crossval.families.common.sweep_cases import DEFAULT_SEED, DEFAULT_T_END
from crossval.families.common.sweep_engines import resolve_engines
from crossval.families.common.sweep_planted_failures import (
    BOB_MASS,
    adapter_mutants,
    check_mutation,
)
from crossval.families.registry import with_part
from crossval.foundations import jsonio
from crossval.studies.sweep.study import run_sweep
from crossval.studies.sweep.summary import format_summary, part_of, sweep_summary, write_outputs


def _mutation(text: str) -> str:
    try:
        check_mutation(text)
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _count_dest(part: SweepPart) -> str:
    """The attribute of a family's case count on the parsed arguments."""
    return part.key or "n"


def _cases_dest(part: SweepPart) -> str:
    """The attribute of a family's ``--...case SEED`` seeds on the parsed arguments."""
    return f"{part.key}_cases" if part.key else "cases"


def _add_count(p: argparse.ArgumentParser, part: SweepPart) -> None:
    if part.option is None:
        p.add_argument("-n", type=int, default=None, help=part.help)
    else:
        p.add_argument(f"--{part.option}", type=int, default=0, metavar="K",
                       dest=_count_dest(part), help=part.help)


def _add_case(p: argparse.ArgumentParser, part: SweepPart) -> None:
    flag = "--case" if part.option is None else f"--{part.option}-case"
    p.add_argument(flag, type=int, action="append", metavar="SEED", dest=_cases_dest(part),
                   help=part.case_help)


def add_cli(subparsers) -> argparse.ArgumentParser:
    """Register ``crossval sweep -n N [--known K] [--closed-loop K] [--out DIR] [--seed S]
    [--engines ...] [--scheduler ADDRESS] [--workers K] [--t-end T] [--timeout S]
    [--mutation NAME] [--case SEED ...] [--known-case SEED ...] [--closed-loop-case SEED ...]
    [--shrink K]`` (the case options: one pair per family with a sweep part).

    A family's count ``--known K`` runs K of its random cases *instead of* the default
    family's, unless ``-n`` is given too: then all of them, in one results table and summary."""
    parts = [f.sweep for f in with_part("sweep")]
    p = subparsers.add_parser("sweep", help="seeded random cases on Dask against the Lagrangian")
    for part in parts:
        _add_count(p, part)
    p.add_argument("--out", default="reports", help="output folder (default reports/, where "
                   "`crossval run` finds the summary for its report)")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED,
                   help="sweep seed (default %(default)s): case k's seed is "
                        "SeedSequence(seed).spawn(n)[k]")
    p.add_argument("--engines", nargs="+", metavar="NAME", default=None,
                   help="registered engine names (default: every registered engine that loads; "
                        "a named engine that does not load is an error row per case)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="existing Dask scheduler (default: a LocalCluster); 'serial' = in-process")
    p.add_argument("--workers", type=int, default=2,
                   help="LocalCluster worker processes (default 2)")
    p.add_argument("--t-end", type=float, default=DEFAULT_T_END, dest="t_end",
                   help=f"horizon per case, s (default {DEFAULT_T_END:g})")
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT,
                   help=f"wall-clock limit per case, s (default {DEFAULT_TIMEOUT:g})")
    p.add_argument("--mutation", type=_mutation, metavar="NAME",
                   help="plant a bug (to test the sweep): an adapter mutant of "
                        f"crossval.engines.adapter_mutants ({', '.join(adapter_mutants())}) or "
                        f"{BOB_MASS}ENGINE (ENGINE's model files written with bob mass 1.05 m)")
    for part in parts:
        _add_case(p, part)
    p.add_argument("--shrink", type=int, default=1, metavar="K",
                   help="shrink up to K failing cases per engine (default 1; 0 = none)")
    p.set_defaults(func=_cli)
    return p


def _run_seeds(args: argparse.Namespace) -> int:
    """``--case SEED ...``, ``--known-case SEED ...``, ...: those cases only, serially, printed
    (no files written)."""
    engines = resolve_engines(args.engines)
    check_mutation(args.mutation)
    rows, counts = [], {}
    for part in (f.sweep for f in with_part("sweep")):
        seeds = getattr(args, _cases_dest(part)) or ()
        counts[part] = len(seeds)
        for s in seeds:
            case = part.case(s, args.t_end)
            rows += part.run_case(case, engines, mutation=args.mutation, timeout=args.timeout)
            print(jsonio.dumps(case.as_dict()))
    results = {"settings": {"n": sum(counts.values()),
                            **{p.key: c for p, c in counts.items() if p.key}, "seed": None,
                            "engines": list(engines), "t_end": args.t_end,
                            "mutation": args.mutation},
               "rows": sort_rows(rows)}
    summary = sweep_summary(results)
    if args.shrink:
        failing = [r for r in results["rows"] if r["status"] == "fail" and part_of(r).shrinks]
        summary["shrunk"] = [_shrink_row(r, args) for r in failing[:args.shrink]]
    print(format_summary(summary))
    return 0 if summary["ok"] else 1


def _shrink_row(row: dict, args: argparse.Namespace) -> dict:
    part = part_of(row)
    return part.shrink(part.case(row["seed"], args.t_end), row["engine"],
                       mutation=args.mutation, timeout=args.timeout)


def _cli(args: argparse.Namespace) -> int:
    parts = [f.sweep for f in with_part("sweep")]
    if any(getattr(args, _cases_dest(part)) for part in parts):
        return _run_seeds(args)
    from crossval.foundations.outputs import folder_lock, writable_folder

    counts = {}
    for fam in with_part("sweep"):
        if fam.sweep.option is None:
            continue
        count = getattr(args, _count_dest(fam.sweep))
        if count < 0:
            raise ParameterError(f"--{fam.sweep.option}: {count} must be an integer >= 0")
        counts[fam.name] = count
    default = next((part for part in parts if part.option is None), None)
    n = getattr(args, "n", None)
    if n is None and default is not None:
        n = 0 if any(counts.values()) else default.default_count
    out = writable_folder(args.out, "--out")  # before any case runs
    with folder_lock(out, "--out"):  # one sweep or run at a time into a folder
        return _sweep_into(args, n, counts)


def _sweep_into(args: argparse.Namespace, n: int | None, counts: dict[str, int]) -> int:
    """The sweep's cases (``n`` of the default family, ``counts`` {family: K} of the others),
    summary and files, into ``args.out`` (held by :func:`_cli`)."""
    results = run_sweep(n, counts=counts, seed=args.seed, engines=args.engines,
                        scheduler=args.scheduler, n_workers=args.workers, out_dir=None,
                        t_end=args.t_end, timeout=args.timeout, mutation=args.mutation,
                        shrink_failures=args.shrink)
    csv_path, json_path = write_outputs(results, args.out)
    print(format_summary(results["summary"]))
    print(f"wrote {csv_path} and {json_path}")
    return 0 if results["summary"]["ok"] else 1
