"""``crossval conformance [--out DIR] [--libraries NAME ...] [--quick] [--tier T]``: every
registered outside library through the oracle, into DIR/index.html and DIR/conformance.json.
"""

from __future__ import annotations

import argparse
import sys

#: Where ``crossval conformance`` writes unless --out says otherwise.
DEFAULT_OUT = "reports/conformance"

DESCRIPTION = (
    "Run every registered outside library (crossval/conformance/libraries.py) through the "
    "oracle: its velocity representation measured (its own mass matrix mapped with each "
    "candidate velocity map), then the oracle's checks of every representation its adapter "
    "offers; writes DIR/index.html (the matrix library x check, with each library's finding) "
    "and DIR/conformance.json. A library not installed is named with its install command. "
    "Exit status: 0 when every installed library's checks completed, whatever they found (a "
    "failing check is a finding, not an error); 1 when a library's adapter raised (one line "
    "naming it); 2 for a bad argument.")


def _summary(res) -> str:
    checks = [c for o in res.offers for c in o.report.checks]
    n = {s: sum(c.status == s for c in checks) for s in ("pass", "fail", "skip")}
    reps = ", ".join(f"{o.offer.representation}: measured {o.measurement['measured']}"
                     for o in res.offers)
    return (f"{res.library.name} {res.version}: {n['pass']} passed, {n['fail']} failed, "
            f"{n['skip']} skipped ({reps}; {res.seconds:.1f} s)")


def _conformance(args: argparse.Namespace) -> int:
    from crossval.conformance import libraries, page
    from crossval.conformance.run import document, run_library
    from crossval.foundations.outputs import folder_lock, writable_folder
    from crossval.grading.tiers import tier_name

    libs = libraries.by_name(args.libraries)
    tier = tier_name(args.tier)
    out = writable_folder(args.out or DEFAULT_OUT, "--out")
    status = 0
    with folder_lock(out, "--out"):
        results = []
        for lib in libs:
            print(f"conformance: {lib.name} ...", file=sys.stderr, flush=True)
            res = run_library(lib, quick=args.quick, tier=tier)
            results.append(res)
            if res.status == "not installed":
                print(f"NOT INSTALLED: {lib.name} ({lib.install})")
            elif res.status == "error":
                print(f"crossval conformance: {lib.name}: {res.error}", file=sys.stderr)
                status = 1
            else:
                print(_summary(res))
        path = page.write(document(results, quick=args.quick, tier=tier), results, out)
    print(f"wrote {path} and {path.with_name('conformance.json')}")
    return status


def add_cli(subparsers) -> None:
    """Register ``crossval conformance``."""
    from crossval.grading.tiers import TIERS

    p = subparsers.add_parser("conformance", help=HELP)
    p.description = DESCRIPTION
    p.add_argument("--out", metavar="DIR", default=None,
                   help=f"output folder (default {DEFAULT_OUT}/), checked before any work")
    p.add_argument("--libraries", nargs="+", metavar="NAME",
                   help="registered libraries to run, by name or pip distribution (default: "
                        "all)")
    p.add_argument("--quick", action="store_true",
                   help="the oracle's quick checks: 10 configurations, trajectories over at "
                        "most 0.5 s (closed loop 0.2 s)")
    p.add_argument("--tier", default=None, choices=TIERS,
                   help="the trajectories' pass/fail tier (default exact; every trajectory is "
                        "graded on all tiers whatever this is)")
    p.set_defaults(func=_conformance)


#: The sub-command's one-line help (crossval/cli.py registers it with this text).
HELP = "outside libraries through the oracle: the conformance matrix page"
