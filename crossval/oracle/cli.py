"""Command line: ``crossval oracle export DIR`` and ``crossval check ...``.

Wire with ``from .oracle.cli import add_cli; add_cli(sub)`` in crossval/cli.py's build_parser.
"""

from __future__ import annotations

import argparse


def _export(args: argparse.Namespace) -> int:
    import sys

    from crossval.foundations.progress import ProgressBar
    from crossval.oracle.export import export

    bar = ProgressBar(sys.stderr)
    files = export(args.directory, quick=args.quick, table1=False if args.no_table1 else None,
                   progress=bar)
    bar.close()
    total = sum(p.stat().st_size for p in files)
    print(f"wrote {len(files)} files ({total / 1e6:.2f} MB) to {args.directory}: oracle.json, "
          "oracle.schema.json and trajectories/<scenario>.csv")
    return 0


def load_implementation(spec: str):
    """``package.module:object`` -> an implementation (a class or factory is called with no
    arguments). ParameterError (one line) when it cannot be loaded."""
    import importlib
    import os
    import sys

    from crossval.errors import ParameterError

    mod_name, sep, attr = spec.partition(":")
    if not sep or not mod_name or not attr:
        raise ParameterError(f"--crossval-impl / --impl: {spec!r}: expected package.module:object")
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        obj = importlib.import_module(mod_name)
    except Exception as exc:
        raise ParameterError(f"{spec}: cannot import {mod_name} ({type(exc).__name__}: "
                             f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ParameterError(f"{spec}: {mod_name} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if isinstance(obj, type) or (callable(obj) and not hasattr(obj, "mass_matrix")):
        try:
            obj = obj()
        except Exception as exc:
            raise ParameterError(f"{spec}: calling {attr}() failed ({type(exc).__name__}: "
                                 f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    from crossval.oracle.checks import missing_methods

    missing = missing_methods(obj)
    if missing:
        raise ParameterError(f"{spec}: not a crossval.oracle.Implementation (missing "
                             f"{', '.join(missing)})")
    return obj


def _check(args: argparse.Namespace) -> int:
    from crossval.errors import ParameterError
    from crossval.oracle.checks import check, format_report
    from crossval.oracle.files import check_matrices_file, check_trajectory_file

    reports = []
    if args.trajectory:
        if not args.scenario:
            raise ParameterError("--trajectory needs --scenario NAME")
        reports.append(check_trajectory_file(args.trajectory, args.scenario, quick=args.quick))
    if args.matrices:
        reports.append(check_matrices_file(args.matrices))
    if args.impl:
        reports.append(check(load_implementation(args.impl), quick=args.quick))
    if not reports:
        raise ParameterError("check: give --trajectory FILE --scenario NAME, --matrices FILE "
                             "or --impl module:object")
    for r in reports:
        print(format_report(r))
    return 0 if all(r.passed for r in reports) else 1


def add_cli(subparsers) -> None:
    """Register ``oracle export`` and ``check`` on the crossval subcommand parsers."""
    o = subparsers.add_parser("oracle", help="reference test oracle: export its data")
    osub = o.add_subparsers(dest="oracle_command", required=True)
    e = osub.add_parser("export", help="write oracle.json, its schema and one CSV per scenario")
    e.add_argument("directory")
    e.add_argument("--quick", action="store_true",
                   help="10 configurations, horizons capped at 0.5 s, no Table 1")
    e.add_argument("--no-table1", action="store_true", help="skip Table 1 (saves ~25 s)")
    e.set_defaults(func=_export)
    c = subparsers.add_parser("check", help="check another implementation against the oracle")
    c.add_argument("--trajectory", metavar="FILE.csv", help="trajectory CSV (oracle format)")
    c.add_argument("--scenario", metavar="NAME", help="scenario of --trajectory")
    c.add_argument("--matrices", metavar="FILE.json", help="M, bias, G at configurations (JSON)")
    c.add_argument("--impl", metavar="MODULE:OBJECT", help="a Python implementation")
    c.add_argument("--quick", action="store_true", help="0.5-s horizons, 10 configurations")
    c.set_defaults(func=_check)
