"""Merge explanations of surviving mutants into mutation_testing/survivors.toml.

    python mutation_testing/explain.py EXPL.json [...]

EXPL.json: {"<mutant name>": {"kind": "equivalent" | "accepted", "why": "..."}}. Each named
mutant's module and diff are taken from mutation_testing/result.json or a package's record in
mutation_testing/packages/ (the run being explained), so an
entry always records the exact change it explains; entries already in survivors.toml are kept
(a later entry for the same module and diff replaces an earlier one).
"""

from __future__ import annotations

import json
import sys
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _toml_string(s: str) -> str:
    return json.dumps(s)  # a JSON string is a valid TOML basic string


def main(paths: list[str]) -> int:
    result = json.loads((HERE / "result.json").read_text())
    by_name = {s["name"]: s for s in result["survivors"]}
    for record in sorted((HERE / "packages").glob("*.json")):  # the packages' runs
        by_name.update({s["name"]: s for s in json.loads(record.read_text())["survivors"]})
    path = HERE / "survivors.toml"
    rows = tomllib.loads(path.read_text()).get("survivor", []) if path.exists() else []
    entries = {(r["module"], r["diff"].strip()): r for r in rows}
    for p in paths:
        for name, note in json.loads(Path(p).read_text()).items():
            if name not in by_name:
                print(f"explain.py: {name} is not a survivor of mutation_testing/result.json or packages/ (killed "
                      "now, or renumbered): skipped", file=sys.stderr)
                continue
            if note.get("kind") not in ("equivalent", "accepted") or not note.get("why"):
                sys.exit(f"explain.py: {p}: {name}: needs kind equivalent|accepted and a why")
            s = by_name[name]
            entries[(s["module"], s["diff"].strip())] = {
                "module": s["module"], "diff": s["diff"].strip(), "kind": note["kind"],
                "why": note["why"], "mutant": name}
    out = ["# Surviving mutants of the checking code and why each is safe (mutation_testing/README.md).",
           "# Keyed by module and diff; `mutant` is the name it had when it was explained.", ""]
    for e in sorted(entries.values(), key=lambda e: (e["module"], e.get("mutant", ""))):
        out += ["[[survivor]]", f"module = {_toml_string(e['module'])}",
                f"mutant = {_toml_string(e.get('mutant', ''))}",
                f"kind = {_toml_string(e['kind'])}", f"why = {_toml_string(e['why'])}",
                f"diff = {_toml_string(e['diff'])}", ""]
    path.write_text("\n".join(out))
    print(f"{len(entries)} explanations in {path.relative_to(HERE.parent)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
