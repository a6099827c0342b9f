"""``crossval table``: compute Table 1 and print it beside the paper's values, or as JSON.

Exit status 1 when the engines' cross-check of the table's geometry fails (an engine's CoM,
inertia or e^2 beyond its ``table1_engine_crosscheck`` bound, or an engine skipped): the same
checks ``crossval run`` makes, named on stderr. The cells' verdicts against the paper's printed
values are findings (four are not reproduced by the paper's own numbers), not failures.

The JSON is the :func:`~crossval.studies.table1.table.compute_table` result written by the
project's one JSON policy (:func:`crossval.foundations.jsonio.dumps`: non-finite floats as the
strings "inf", "-inf", "nan"); the text is :func:`~crossval.studies.table1.table.format_table`.
"""

from __future__ import annotations

import argparse

from crossval.foundations.jsonio import dumps
from crossval.studies.table1.table import DEFAULT_N_SAMPLES, DEFAULT_SEED, format_table


def _cli_table(args: argparse.Namespace) -> int:
    # compute_table is looked up on the package when the command runs, so that a replacement
    # there (tests monkeypatch crossval.studies.table1.compute_table) is the one called
    import sys

    from crossval.foundations.progress import ProgressBar
    from crossval.studies import table1

    bar = ProgressBar(sys.stderr)
    result = table1.compute_table(seed=args.seed, n_samples=args.n_samples, progress=bar)
    bar.close()
    print(dumps(result, indent=2) if args.json else format_table(result))
    failed = [c for c in engine_crosscheck(result) if not c.passed]
    for c in failed:
        print(f"crossval table: engine cross-check failed for {c.engine}: {c.value:.3g} against "
              f"the bound {c.bound:.3g} ({c.where})", file=sys.stderr)
    return 1 if failed else 0


def engine_crosscheck(result: dict) -> list:
    """The table's engine cross-check as checks (CheckResult), each with its tolerance row."""
    from crossval.checks.results import make_result
    from crossval.studies import table1

    return [make_result("table1", "table1_engine_crosscheck", item["engine"], item["where"],
                        item["value"]) for item in table1.engine_checks(result)]


def add_cli(subparsers) -> argparse.ArgumentParser:
    """Register ``crossval table [--json] [--seed N] [--n-samples N]`` on an argparse subparsers."""
    p = subparsers.add_parser("table", help="the paper's Table 1, computed and checked")
    p.add_argument("--json", action="store_true", help="print the full result as JSON")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED,
                   help="seed of the Monte-Carlo samples (default %(default)s)")
    p.add_argument("--n-samples", type=int, default=DEFAULT_N_SAMPLES, dest="n_samples",
                   help="Monte-Carlo samples per design (default %(default)s)")
    p.set_defaults(func=_cli_table)
    return p
