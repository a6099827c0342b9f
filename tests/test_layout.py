"""The architecture, checked: engine packages are imported only by the adapters, no engine name
decides behaviour outside crossval/engines/, and functions stay short."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "crossval"
ENGINE_PACKAGES = {"pinocchio", "mujoco", "pybullet", "pydrake"}
ENGINE_NAMES = ("pinocchio", "mujoco", "pybullet", "drake")
#: Functions allowed over MAX_FUNCTION_LINES, each with its reason.
LONG_FUNCTIONS = {
    "crossval/lagrangian/symbolic/derivation.py": "the step-by-step symbolic derivation reads as "
                                                  "the paper's equations, one block per equation",
}
MAX_FUNCTION_LINES = 80


def _sources(exclude_engines: bool):
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if "_generated" in rel or (exclude_engines and rel.startswith("crossval/engines/")):
            continue
        yield rel, path.read_text()


def test_engine_packages_are_imported_only_by_the_adapters():
    offenders = []
    for rel, text in _sources(exclude_engines=True):
        for node in ast.walk(ast.parse(text)):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            offenders += [f"{rel}:{node.lineno} {n}" for n in names
                          if n.split(".")[0] in ENGINE_PACKAGES]
    assert not offenders, offenders


def test_no_engine_name_decides_behaviour_outside_the_adapters():
    """A quoted engine name next to a comparison or a branch (the same rule as the project's
    before-stop check): callers read capabilities and settings instead."""
    quoted = re.compile("['\"](" + "|".join(ENGINE_NAMES) + ")['\"]")
    decision = re.compile(r"==|!=| in \(| in \[| in \{|\bif |\belif ")
    offenders = [f"{rel}:{k + 1}: {line.strip()}"
                 for rel, text in _sources(exclude_engines=True)
                 for k, line in enumerate(text.splitlines())
                 if quoted.search(line) and decision.search(line)]
    assert not offenders, offenders


def test_functions_are_short():
    long = []
    for rel, text in _sources(exclude_engines=False):
        if rel in LONG_FUNCTIONS:
            continue
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{rel}:{node.lineno} {node.name} ({n} lines)")
    assert not long, long


def test_layers_are_folders():
    layers = {p.name for p in PACKAGE.iterdir() if p.is_dir() and not p.name.startswith("__")}
    assert layers >= {"foundations", "models", "lagrangian", "engines", "checks", "studies",
                      "oracle", "report"}
    flat = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert flat == ["__init__.py", "cli.py", "errors.py"], flat
