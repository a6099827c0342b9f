"""``crossval sweep``: the command line of the sweep."""

from __future__ import annotations

import argparse

from crossval.errors import ParameterError
from crossval.foundations import jsonio
from crossval.studies.sweep import closed_loop, known
from crossval.studies.sweep.cases import DEFAULT_SEED, DEFAULT_T_END, make_case
from crossval.studies.sweep.deadline import DEFAULT_TIMEOUT
from crossval.studies.sweep.engines import resolve_engines
from crossval.studies.sweep.planted_failures import BOB_MASS, adapter_mutants, check_mutation
from crossval.studies.sweep.rows import sort_rows
from crossval.studies.sweep.runner import run_case
from crossval.studies.sweep.shrink import shrink
from crossval.studies.sweep.study import run_sweep
from crossval.studies.sweep.summary import format_summary, sweep_summary, write_outputs

#: Random scenario cases of ``crossval sweep`` without -n, --known and --closed-loop.
DEFAULT_N = 200


def _mutation(text: str) -> str:
    try:
        check_mutation(text)
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def add_cli(subparsers) -> argparse.ArgumentParser:
    """Register ``crossval sweep -n N [--known K] [--out DIR] [--seed S] [--engines ...]
    [--scheduler ADDRESS] [--workers K] [--t-end T] [--timeout S] [--mutation NAME]
    [--case SEED ...] [--known-case SEED ...] [--closed-loop K] [--closed-loop-case SEED ...]
    [--shrink K]``.

    ``--known K`` runs K random known-answer cases (:mod:`.known`) *instead of* the random
    scenarios, unless ``-n`` is given too: then both, in one results table and summary;
    ``--closed-loop K`` K random closed-loop cases (:mod:`.closed_loop`) the same way."""
    p = subparsers.add_parser("sweep", help="seeded random cases on Dask against the Lagrangian")
    p.add_argument("-n", type=int, default=None,
                   help=f"number of random cases (default {DEFAULT_N}; none with --known unless "
                        f"given)")
    p.add_argument("--known", type=int, default=0, metavar="K",
                   help="K random known-answer cases (closed forms, pendulums locked, random "
                        "robot and parameters), instead of the random cases unless -n is given")
    p.add_argument("--closed-loop", type=int, default=0, metavar="K", dest="closed_loop",
                   help="K random closed-loop cases (random commands on the paper robot, every "
                        "model against pinocchio), instead of the random cases unless -n is "
                        "given")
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
    p.add_argument("--case", type=int, action="append", metavar="SEED", dest="cases",
                   help="run only the case of this case seed (repeatable), serially")
    p.add_argument("--known-case", type=int, action="append", metavar="SEED", dest="known_cases",
                   help="run only the known-answer case of this seed (repeatable), serially")
    p.add_argument("--closed-loop-case", type=int, action="append", metavar="SEED",
                   dest="closed_loop_cases",
                   help="run only the closed-loop case of this seed (repeatable), serially")
    p.add_argument("--shrink", type=int, default=1, metavar="K",
                   help="shrink up to K failing cases per engine (default 1; 0 = none)")
    p.set_defaults(func=_cli)
    return p


def _run_seeds(args: argparse.Namespace) -> int:
    """``--case SEED ...``, ``--known-case SEED ...``, ``--closed-loop-case SEED ...``: those
    cases only, serially, printed (no files written)."""
    engines = resolve_engines(args.engines)
    check_mutation(args.mutation)
    rows = []
    for s in args.cases or ():
        case = make_case(s, args.t_end)
        rows += run_case(case, engines, mutation=args.mutation, timeout=args.timeout)
        print(jsonio.dumps(case.as_dict()))
    for s in args.known_cases or ():
        kc = known.make_known_case(s)
        rows += known.run_known_case(kc, engines, mutation=args.mutation, timeout=args.timeout)
        print(jsonio.dumps(kc.as_dict()))
    for s in args.closed_loop_cases or ():
        cc = closed_loop.make_closed_loop_case(s)
        rows += closed_loop.run_closed_loop_case(cc, engines, mutation=args.mutation,
                                                 timeout=args.timeout)
        print(jsonio.dumps(cc.as_dict()))
    n_known, n_closed = len(args.known_cases or ()), len(args.closed_loop_cases or ())
    results = {"settings": {"n": len(args.cases or ()) + n_known + n_closed, "known": n_known,
                            "closed_loop": n_closed, "seed": None,
                            "engines": list(engines), "t_end": args.t_end,
                            "mutation": args.mutation},
               "rows": sort_rows(rows)}
    summary = sweep_summary(results)
    if args.shrink:
        failing = [r for r in results["rows"] if r["status"] == "fail" and not r.get("known")
                   and not r.get("closed_loop")]
        failing = failing[:args.shrink]
        summary["shrunk"] = [shrink(make_case(r["seed"], args.t_end), r["engine"],
                                    mutation=args.mutation, timeout=args.timeout)
                             for r in failing]
    print(format_summary(summary))
    return 0 if summary["ok"] else 1


def _cli(args: argparse.Namespace) -> int:
    if args.cases or args.known_cases or args.closed_loop_cases:
        return _run_seeds(args)
    from crossval.foundations.outputs import folder_lock, writable_folder

    if args.known < 0:
        raise ParameterError(f"--known: {args.known} must be an integer >= 0")
    if args.closed_loop < 0:
        raise ParameterError(f"--closed-loop: {args.closed_loop} must be an integer >= 0")
    extra = args.known or args.closed_loop
    n = args.n if args.n is not None else (0 if extra else DEFAULT_N)
    out = writable_folder(args.out, "--out")  # before any case runs
    with folder_lock(out, "--out"):  # one sweep or run at a time into a folder
        return _sweep_into(args, n, extra)


def _sweep_into(args: argparse.Namespace, n: int, extra: int) -> int:
    """The sweep's cases (``n`` random ones, then those of ``--known`` and ``--closed-loop``,
    which ``extra`` is nonzero for), summary and files, into ``args.out`` (held by
    :func:`_cli`)."""
    results = None
    if n or not extra:  # -n 0 alone: run_sweep's own error
        results = run_sweep(n, seed=args.seed, engines=args.engines, scheduler=args.scheduler,
                            n_workers=args.workers, out_dir=None, t_end=args.t_end,
                            timeout=args.timeout, mutation=args.mutation,
                            shrink_failures=args.shrink)
    if args.known:
        results = known.combine(results, known.run_known_sweep(
            args.known, seed=args.seed, engines=args.engines, scheduler=args.scheduler,
            n_workers=args.workers, timeout=args.timeout, mutation=args.mutation,
            first_index=n))
    if args.closed_loop:
        results = closed_loop.combine(results, closed_loop.run_closed_loop_sweep(
            args.closed_loop, seed=args.seed, engines=args.engines, scheduler=args.scheduler,
            n_workers=args.workers, timeout=args.timeout, mutation=args.mutation,
            first_index=n + args.known))
    csv_path, json_path = write_outputs(results, args.out)
    print(format_summary(results["summary"]))
    print(f"wrote {csv_path} and {json_path}")
    return 0 if results["summary"]["ok"] else 1
