"""``python -m crossval.lagrangian.symbolic [--check]``: regenerate (or verify) crossval/lagrangian/_generated/."""

from __future__ import annotations

import sys

from crossval.lagrangian.symbolic.codegen import command_line, regenerate


def main(argv: list[str] | None = None) -> int:
    return command_line("python -m crossval.lagrangian.symbolic", "crossval.lagrangian.symbolic",
                        "Regenerate crossval/lagrangian/_generated/ from the symbolic derivation.",
                        regenerate, argv)


if __name__ == "__main__":
    sys.exit(main())
