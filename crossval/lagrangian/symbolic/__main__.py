"""``python -m crossval.lagrangian.symbolic [--check]``: regenerate (or verify) crossval/lagrangian/_generated/."""

from __future__ import annotations

import argparse
import sys
import time

from crossval.lagrangian.symbolic.codegen import regenerate
from crossval.lagrangian.symbolic.derivation import VARIANTS


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m crossval.lagrangian.symbolic",
        description="Regenerate crossval/lagrangian/_generated/ from the symbolic derivation.",
    )
    parser.add_argument("--check", action="store_true",
                        help="do not write; exit 1 if regeneration would change a file")
    parser.add_argument("--variant", choices=VARIANTS, action="append",
                        help="only this variant (repeatable; default: all)")
    parser.add_argument("--directory", default=None,
                        help="target directory (default: the package's crossval/lagrangian/_generated)")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    changed = regenerate(check=args.check, variants=tuple(args.variant or VARIANTS),
                         directory=args.directory)
    dt = time.perf_counter() - t0
    if args.check:
        if changed:
            print("crossval.lagrangian.symbolic: generated code is stale:\n" + "\n".join(changed))
            return 1
        print(f"crossval.lagrangian.symbolic: generated code is fresh ({dt:.1f} s)")
        return 0
    for path in changed:
        print(f"wrote {path}")
    print(f"crossval.lagrangian.symbolic: {len(changed)} file(s) written ({dt:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
