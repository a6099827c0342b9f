"""The architecture, checked: engine packages are imported only by the adapters, no model's name
(an engine's or the Lagrangian's) decides behaviour outside crossval/engines/, functions stay
short, and the code tells no history (dates and issue numbers belong in commit messages)."""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest

from crossval.engines import model_names

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "crossval"
ENGINE_PACKAGES = {"pinocchio", "mujoco", "pybullet", "pydrake"}
#: Every registered model's name (the built-in engines, the Lagrangian, installed plugins).
MODEL_NAMES = frozenset(model_names())
#: Uses of a model's name outside crossval/engines/ that decide nothing about a model, each with
#: its reason: (file, the start of the reported construct) -> why.
NOT_DECISIONS = {
    ("crossval/models/__init__.py", "module constant MJCF_ROOT_TAG = 'mujoco'"):
        "the MJCF format's root element <mujoco>: a file-format tag, whichever engine reads it",
    ("crossval/checks/tolerances.py", "dict key"):
        "CLOSED_LOOP_MEASURED: the measurements the closed-loop rows are set from, one entry "
        "per engine, as every row of the tolerance table names its engine",
}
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


#: An outside library's adapter (crossval/conformance/) that loads the model through an engine
#: package because that library's users do: MuJoCo Warp builds its model from mujoco.MjModel.
OUTSIDE_LIBRARY_IMPORTS = {("crossval/conformance/mujoco_warp_.py", "mujoco")}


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
                          if n.split(".")[0] in ENGINE_PACKAGES
                          and (rel, n.split(".")[0]) not in OUTSIDE_LIBRARY_IMPORTS]
    assert not offenders, offenders


# -- no model's name decides anything outside crossval/engines/ --------------------------------
#: Registry calls that pick a model by the name they are given.
REGISTRY_CALLS = {"get_engine", "engine_class", "capabilities", "available_engines", "as_model",
                  "declares"}
#: Dict methods that look a key up.
LOOKUPS = {"get", "pop", "setdefault"}


def _named(node, names) -> str | None:
    """The model name a node is (a string constant equal to one), else None."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in names:
        return node.value
    return None


def _listed(node, names) -> list[str]:
    """The model names a tuple, list or set display holds."""
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return [n for n in (_named(e, names) for e in node.elts) if n]
    return []


class _NameUses(ast.NodeVisitor):
    """Every use of a model's name (a string constant) as a decision: a comparison, a membership
    test, a dict key, a subscript or dict lookup, a registry call's argument, a default argument,
    a tuple/list/set of names, a match case, or a constant or variable bound to one (module and
    function scopes; a class's own attributes are its labels). Docstrings, call arguments such
    as labels and help text, and f-strings are not decisions."""

    def __init__(self, names):
        self.names, self.found, self.reported = names, [], set()
        self.scopes = ["module"]
        self.loads: dict[str, list[int]] = {}

    def add(self, node, what: str) -> None:
        self.found.append((node.lineno, what))

    def names_in(self, node, what: str) -> None:
        listed = _listed(node, self.names)
        if listed:
            self.reported.add(id(node))
            self.add(node, f"{what} ({', '.join(map(repr, listed))})")

    def visit_Name(self, node):
        if isinstance(node.ctx, ast.Load):
            self.loads.setdefault(node.id, []).append(node.lineno)

    def visit_Compare(self, node):
        for operand in (node.left, *node.comparators):
            name = _named(operand, self.names)
            if name:
                self.add(operand, f"comparison with {name!r}")
            else:
                self.names_in(operand, "membership test in names")
        self.generic_visit(node)

    def visit_Dict(self, node):
        for key in node.keys:
            name = _named(key, self.names) if key is not None else None
            if name:
                self.add(key, f"dict key {name!r}")
        self.generic_visit(node)

    def visit_Subscript(self, node):
        name = _named(node.slice, self.names)
        if name:
            self.add(node, f"subscript [{name!r}]")
        self.generic_visit(node)

    def visit_Call(self, node):
        func = node.func
        called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
        if isinstance(func, ast.Attribute) and called in LOOKUPS and node.args:
            name = _named(node.args[0], self.names)
            if name:
                self.add(node, f"lookup .{called}({name!r})")
        if called in REGISTRY_CALLS:
            for arg in (*node.args, *(k.value for k in node.keywords)):
                name = _named(arg, self.names)
                if name:
                    self.add(arg, f"registry call {called}({name!r})")
                else:
                    self.names_in(arg, f"registry call {called} with names")
        self.generic_visit(node)

    def _defaults(self, node) -> None:
        a = node.args
        positional = [*a.posonlyargs, *a.args]
        pairs = list(zip(positional[len(positional) - len(a.defaults):], a.defaults))
        pairs += [(k, d) for k, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None]
        for arg, default in pairs:
            name = _named(default, self.names)
            if name:
                self.add(default, f"default argument {arg.arg}={name!r}")
            else:
                self.names_in(default, f"default argument {arg.arg}= names")

    def _in_scope(self, node, kind: str) -> None:
        self.scopes.append(kind)
        self.generic_visit(node)
        self.scopes.pop()

    def visit_FunctionDef(self, node):
        self._defaults(node)
        self._in_scope(node, "function")

    visit_AsyncFunctionDef = visit_Lambda = visit_FunctionDef

    def visit_ClassDef(self, node):
        self._in_scope(node, "class")

    def _bound(self, node, targets, value) -> None:
        name = _named(value, self.names) if value is not None else None
        if name and self.scopes[-1] != "class":
            kind = "module constant" if self.scopes[-1] == "module" else "variable"
            for t in targets:
                if isinstance(t, ast.Name):
                    self.found.append((node.lineno, f"{kind} {t.id} = {name!r}", t.id))

    def visit_Assign(self, node):
        self._bound(node, node.targets, node.value)
        self.generic_visit(node)

    def visit_AnnAssign(self, node):
        self._bound(node, [node.target], node.value)
        self.generic_visit(node)

    def visit_MatchValue(self, node):
        name = _named(node.value, self.names)
        if name:
            self.add(node, f"match case {name!r}")
        self.generic_visit(node)

    def _display(self, node):
        if id(node) not in self.reported:
            self.names_in(node, "tuple of names")
        self.generic_visit(node)

    visit_Tuple = visit_List = visit_Set = _display

    def uses(self) -> list[tuple[int, str]]:
        out = []
        for line, what, *bound in self.found:
            later = [n for n in self.loads.get(bound[0], ()) if n > line] if bound else []
            out.append((line, what + (f" (used at line {later[0]})" if later else "")))
        return sorted(set(out))


def model_name_uses(source: str, names=MODEL_NAMES) -> list[tuple[int, str]]:
    """(line, construct) of every decision by a model's name in ``source``."""
    visitor = _NameUses(frozenset(names))
    visitor.visit(ast.parse(source))
    return visitor.uses()


def name_decisions(root: Path, rels, names=MODEL_NAMES, allowed=None) -> list[str]:
    """One line per decision by a model's name, "file:line: construct", in the files ``rels``
    (paths relative to ``root``), less the ``allowed`` ones ({(file, construct start): why})."""
    allowed = NOT_DECISIONS if allowed is None else allowed
    return [f"{rel}:{line}: {what}" for rel in rels
            for line, what in model_name_uses((root / rel).read_text(), names)
            if not any(rel == f and what.startswith(c) for f, c in allowed)]


def test_no_model_name_decides_behaviour_outside_the_adapters():
    """Outside crossval/engines/, models are chosen by capability (crossval.engines:
    reference_engine, engine_names, closed_loop_comparator, engines_declaring), never by a
    name, whatever the line breaks; display strings may name them."""
    rels = [rel for rel, _ in _sources(exclude_engines=True)]
    offenders = name_decisions(ROOT, rels)
    if offenders:
        pytest.fail("a model's name decides behaviour outside crossval/engines/ (choose by "
                    "capability):\n" + "\n".join(offenders), pytrace=False)
    stale = [k for k in NOT_DECISIONS
             if not any(what.startswith(k[1]) for _, what in
                        model_name_uses((ROOT / k[0]).read_text()))]
    assert not stale, f"NOT_DECISIONS entries that match nothing: {stale}"


def test_the_model_names_include_the_reference():
    assert {"lagrangian", "pinocchio", "mujoco", "pybullet", "drake"} <= MODEL_NAMES


#: Each planted decision by a model's name (a module of its own) and the construct reported.
PLANTED = {
    "compare_across_lines": ('def f(name):\n    return (name\n            ==\n'
                             '            "pinocchio")\n', 4, "comparison with 'pinocchio'"),
    "membership": ('def f(name):\n    if name in (\n        "mujoco",\n        "drake",\n'
                   '    ):\n        return 1\n', 2, "membership test in names ('mujoco', 'drake')"),
    "not_in_list": ('def f(n):\n    return n not in [\n        "lagrangian"]\n', 2,
                    "membership test in names ('lagrangian')"),
    "subscript": ('def f(d):\n    return d[\n        "pinocchio"]\n', 2,
                  "subscript ['pinocchio']"),
    "lookup": ('def f(d):\n    return d.get("pybullet", 0)\n', 2, "lookup .get('pybullet')"),
    "dict_key": ('MODELS = {\n    "lagrangian": 1}\n', 2, "dict key 'lagrangian'"),
    "default": ('def f(x,\n      ref="lagrangian"):\n    return x\n', 2,
                "default argument ref='lagrangian'"),
    "kw_default": ('def f(*, engine=(\n        "drake",)):\n    return engine\n', 1,
                   "default argument engine= names ('drake')"),
    "module_constant": ('REFERENCE = "pinocchio"\n\n\ndef f(runs):\n'
                        '    return REFERENCE if REFERENCE in runs else None\n', 1,
                        "module constant REFERENCE = 'pinocchio' (used at line 5)"),
    "variable": ('def f(runs):\n    ref = "lagrangian"\n    return runs[ref]\n', 2,
                 "variable ref = 'lagrangian' (used at line 3)"),
    "tuple_of_names": ('PAIR = (\n    "pinocchio",\n    "mujoco",\n)\n', 1,
                       "tuple of names ('pinocchio', 'mujoco')"),
    "starred_tuple": ('def f(engines):\n    return [m for m in ("lagrangian", *engines)]\n', 2,
                      "tuple of names ('lagrangian')"),
    "registry_call": ('from crossval.engines import get_engine\n\n\ndef f(p):\n'
                      '    return get_engine(\n        "pinocchio", p)\n', 6,
                      "registry call get_engine('pinocchio')"),
    "match": ('def f(n):\n    match n:\n        case "mujoco":\n            return 1\n', 3,
              "match case 'mujoco'"),
}
#: Display strings: docstrings, comments, labels, help text, messages, f-strings.
CLEAN = ('"""A docstring naming pinocchio, mujoco and the "lagrangian"."""\n\n'
         '# a comment: "pinocchio" == name\n\n\n'
         'def f(ax, t, x, name, parser):\n'
         '    """Plots "drake" against "pybullet"."""\n'
         '    ax.plot(t, x, label="pinocchio")\n'
         '    parser.add_argument("--engines", help="e.g. mujoco")\n'
         '    print(f"{name} against lagrangian", "the pinocchio engine")\n'
         '    return name == "Pinocchio (exact)"\n\n\n'
         'class Adapter:\n    name = "lagrangian"\n')


@pytest.fixture
def planted_package(tmp_path) -> list[str]:
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    for name, (source, _, _) in PLANTED.items():
        (pkg / f"{name}.py").write_text(source)
    (pkg / "clean.py").write_text(CLEAN)
    return sorted(p.relative_to(tmp_path).as_posix() for p in pkg.glob("*.py"))


def test_the_guard_reports_every_planted_decision(planted_package, tmp_path):
    got = name_decisions(tmp_path, planted_package)
    for name, (_, line, construct) in PLANTED.items():
        assert f"pkg/{name}.py:{line}: {construct}" in got, (name, got)
    assert not [g for g in got if g.startswith("pkg/clean.py")], got


def test_the_guard_fails_on_a_planted_decision_with_one_line_naming_it(planted_package,
                                                                        tmp_path, monkeypatch):
    """The layout test itself, run on a tree with the planted modules: it fails, one line per
    decision, naming file, line and construct."""
    module = sys.modules[__name__]
    monkeypatch.setattr(module, "ROOT", tmp_path)
    monkeypatch.setattr(module, "_sources",
                        lambda exclude_engines: ((rel, None) for rel in planted_package))
    monkeypatch.setattr(module, "NOT_DECISIONS", {})
    with pytest.raises(pytest.fail.Exception) as failed:
        test_no_model_name_decides_behaviour_outside_the_adapters()
    lines = str(failed.value).splitlines()
    assert len(lines) == 1 + len(PLANTED), lines
    assert "pkg/module_constant.py:1: module constant REFERENCE = 'pinocchio' (used at line 5)" \
        in lines
    assert "pkg/compare_across_lines.py:4: comparison with 'pinocchio'" in lines
    assert not any("clean.py" in line for line in lines)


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


#: What narrates a module's history rather than saying what it is: a date, an issue or session
#: number, "re-measured". History belongs in commit messages.
HISTORY = re.compile(r"\b20\d\d-\d\d-\d\d\b|\b[Ii]ssues? #?\d+|\bsession \d+|\bre-measured\b")


def _history_lines(text: str) -> list[tuple[int, str]]:
    return [(n, line.strip()) for n, line in enumerate(text.splitlines(), 1)
            if HISTORY.search(line)]


@pytest.mark.source_scan
def test_code_and_docstrings_tell_no_history():
    """No date, issue number or "re-measured" in crossval's code, docstrings, templates or
    compiled sources (generated code aside): they say what the code is."""
    found = []
    for path in sorted(PACKAGE.rglob("*")):
        rel = path.relative_to(ROOT).as_posix()
        if (not path.is_file() or "_generated" in rel or "__pycache__" in rel
                or path.suffix not in (".py", ".cpp", ".j2", ".js", ".toml")):
            continue
        found += [f"{rel}:{n}: {line}" for n, line in _history_lines(path.read_text())]
    assert not found, "\n".join(found)


def test_the_history_guard_sees_each_form():
    planted = ("# measured 2026-12-17", "see issue 17", "(issue #28)", "in session 27",
               "# re-measured after the change")
    assert [n for n, _ in _history_lines("\n".join(planted))] == [1, 2, 3, 4, 5]
    assert _history_lines("seed 20161; dt 1e-4; version 2.0; the issue of units") == []
