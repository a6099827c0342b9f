"""The ``crossval`` command line.

    crossval models build [--check]     write (or check) the committed model files
    crossval models check [-n N]        engine parity with the parameters, lint, freshness

Errors the user can cause print one line ``crossval: <message>`` and exit with status 2.
"""

from __future__ import annotations

import argparse
import sys

from .errors import CrossvalError


def _models_build(args: argparse.Namespace) -> int:
    from . import models

    stale = models.build(check=args.check)
    if args.check:
        if stale:
            for p in stale:
                print(f"stale: {p} differs from what 'crossval models build' writes")
            return 1
        print("all model files are fresh")
        return 0
    for p in stale:
        print(f"wrote {p}")
    if not stale:
        print("model files already up to date")
    return 0


def _models_check(args: argparse.Namespace) -> int:
    from . import modelcheck
    from .params import get_preset

    presets = None if args.preset is None else [get_preset(p) for p in args.preset]
    report = modelcheck.run(presets=presets, n_samples=args.n, seed=args.seed)
    print(modelcheck.format_report(report))
    return 0 if report.ok else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="crossval", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    models_p = sub.add_parser("models", help="model files: build, check")
    msub = models_p.add_subparsers(dest="models_command", required=True)
    b = msub.add_parser("build", help="write the URDF/MJCF files from the parameter presets")
    b.add_argument("--check", action="store_true", help="write nothing; exit 1 if any file is stale")
    b.set_defaults(func=_models_build)
    c = msub.add_parser("check", help="engine parity with params, lint, freshness")
    c.add_argument("-n", type=int, default=50, help="random pendulum-angle sets per engine (default 50)")
    c.add_argument("--seed", type=int, default=20161)
    c.add_argument("--preset", action="append", help="preset to check (repeatable; default all)")
    c.set_defaults(func=_models_check)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except CrossvalError as exc:
        print(f"crossval: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
