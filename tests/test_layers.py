"""The layers, checked from the imports: a module imports only from its own layer or the ones
below it in :data:`LAYERS`, and no modules import each other in a circle.

Every import of every module of crossval/ is read with ``ast``: at module level and inside
functions and methods, ``import x``, ``from x import y``, relative imports and
``importlib.import_module("...")`` with a literal name. ``from p import name`` is an import of
the submodule ``p.name`` when there is one, else of ``p``. A package's ``__init__`` runs before
any of its modules, so it may import only from the lowest layer its package holds. Within one
layer modules may import each other (a package's ``__init__`` its own submodules too), but not
in a circle: the circles are looked for in the graph of all imports, those inside functions
included.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: The layers, lowest first: (name, the files and folders it holds, what it is). A path ending
#: in "/" holds everything under it; the most specific path holding a module names its layer.
LAYERS = (
    ("errors", ("crossval/__init__.py", "crossval/errors.py"), "the version, the exceptions"),
    ("foundations", ("crossval/foundations/",), "parameters, conventions, scenarios, JSON, ..."),
    ("models", ("crossval/models/",), "the model files written from the parameters, lint"),
    ("lagrangian", ("crossval/lagrangian/",), "the hand-derived model, its generated code"),
    ("engines", ("crossval/engines/",), "the adapters, their registry, the native reference"),
    ("checks", ("crossval/checks/",), "tolerances, metrics, the pipeline, engine parity"),
    ("known", ("crossval/known/",), "the known-answer cases and their closed forms"),
    ("closedloop", ("crossval/closedloop/",), "controllers, sensors, plants, the loop"),
    ("table1", ("crossval/studies/table1/",), "the paper's Table 1, computed"),
    ("grading", ("crossval/grading/",), "the oracle's bounds, tiers, verdicts and diagnoses"),
    ("families", ("crossval/families/",), "the check families and what they share"),
    ("studies", ("crossval/studies/",), "crossval run and its findings, compare, the sweep"),
    ("report", ("crossval/report/",), "the HTML report and its figures"),
    ("oracle", ("crossval/oracle/",), "the test oracle for other code, its conformance page"),
    ("conformance", ("crossval/conformance/",), "outside libraries through the oracle: the "
                                                "registry, adapters, the matrix page"),
    ("cli", ("crossval/cli.py",), "the command line"),
)

#: Imports allowed against the layers or in a circle: {(file, imported module): reason}.
EXCEPTIONS: dict[tuple[str, str], str] = {}


@dataclass(frozen=True)
class Import:
    module: str  #: the importing module
    path: str  #: its file, relative to the root
    line: int
    target: str  #: the imported module of the package


def modules(root: Path, package: str) -> dict[str, str]:
    """{module name: file relative to root} of every module of ``package``."""
    out = {}
    for p in sorted((root / package).rglob("*.py")):
        parts = list(p.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = p.relative_to(root).as_posix()
    return out


def _resolve(module: str, is_package: bool, level: int, name: str) -> str:
    """The absolute name of ``name`` imported ``level`` dots up from ``module`` (0: absolute)."""
    if not level:
        return name
    parts = module.split(".")[:len(module.split(".")) - (not is_package)]
    parts = parts[:len(parts) - (level - 1)]
    return ".".join(parts + ([name] if name else []))


def _names(node: ast.AST, module: str, is_package: bool, known) -> list[str]:
    """The modules an import node (or an ``import_module`` call with a literal) names."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if isinstance(node, ast.ImportFrom):
        base = _resolve(module, is_package, node.level, node.module or "")
        return [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
    func = getattr(node, "func", None)
    if (isinstance(node, ast.Call) and getattr(func, "attr", getattr(func, "id", None))
            == "import_module" and node.args and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)):
        literal = node.args[0].value
        level = len(literal) - len(literal.lstrip("."))
        return [_resolve(module, is_package, level, literal[level:])]
    return []


def imports(root: Path, package: str) -> list[Import]:
    """Every import of a module of ``package`` by a module of ``package`` (not of itself)."""
    known = modules(root, package)
    out = set()
    for module, path in known.items():
        is_package = path.endswith("/__init__.py")
        for node in ast.walk(ast.parse((root / path).read_text(), path)):
            for name in _names(node, module, is_package, known):
                while name and name not in known:
                    name = name.rpartition(".")[0]
                if name and name != module:
                    out.add(Import(module, path, node.lineno, name))
    return sorted(out, key=lambda i: (i.path, i.line, i.target))


def layer_of(path: str, layers) -> int | None:
    """The index in ``layers`` of the most specific entry holding ``path`` (None: no layer)."""
    best, best_len = None, -1
    for k, (_, held, _) in enumerate(layers):
        for h in held:
            if (path == h or (h.endswith("/") and path.startswith(h))) and len(h) > best_len:
                best, best_len = k, len(h)
    return best


def direction_problems(root: Path, package: str, layers, exceptions=None) -> list[str]:
    """One line per module in no layer and per import pointing up the layers."""
    exceptions = exceptions or {}
    known = modules(root, package)
    level = {m: layer_of(p, layers) for m, p in known.items()}
    out = [f"{p}: in no layer of LAYERS" for m, p in known.items() if level[m] is None]
    allowed = dict(level)
    for m, p in known.items():  # an __init__ runs before every module of its package
        if p.endswith("/__init__.py") and level[m] is not None:
            below = [level[o] for o in known if o.startswith(m + ".") and level[o] is not None]
            allowed[m] = min([level[m], *below])
    for imp in imports(root, package):
        src, dst = allowed[imp.module], level[imp.target]
        if src is None or dst is None or dst <= src or (imp.path, imp.target) in exceptions:
            continue
        why = "its package's lowest layer" if src != level[imp.module] else "its layer"
        out.append(f"{imp.path}:{imp.line} imports {imp.target} (layer {layers[dst][0]}) "
                   f"above {why} {layers[src][0]}")
    return out


def circles(root: Path, package: str, exceptions=None) -> list[str]:
    """One line per circle of imports between modules (one circle per strongly connected
    set), each import named by file:line and the module imported."""
    exceptions = exceptions or {}
    first: dict[tuple[str, str], Import] = {}
    for imp in imports(root, package):
        if (imp.path, imp.target) not in exceptions:
            first.setdefault((imp.module, imp.target), imp)
    graph: dict[str, list[str]] = {}
    for a, b in first:
        graph.setdefault(a, []).append(b)
    out = []
    for group in _strongly_connected(graph):
        start = min(group)
        path = _path(graph, start, start, group)
        hops = " -> ".join(f"{first[a, b].path}:{first[a, b].line} imports {b}"
                           for a, b in zip(path, path[1:]))
        out.append(f"circle among {', '.join(sorted(group))}: {hops}")
    return out


def _strongly_connected(graph: dict[str, list[str]]) -> list[set[str]]:
    """The strongly connected sets of more than one node (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack, on, out = [], set(), []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(graph.get(root, ())))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(graph.get(w, ()))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                group = set()
                while True:
                    w = stack.pop()
                    on.discard(w)
                    group.add(w)
                    if w == v:
                        break
                if len(group) > 1:
                    out.append(group)
    return out


def _path(graph, start: str, goal: str, within: set[str]) -> list[str]:
    """A shortest path start -> ... -> goal of at least one step inside ``within`` (BFS)."""
    prev: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in graph.get(v, ()):
                if w not in within or w in prev:
                    continue
                prev[w] = v
                if w == goal:
                    path = [w]
                    while path[-1] != start or len(path) == 1:
                        path.append(prev[path[-1]])
                    return path[::-1]
                nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no path from {start} back to itself in {sorted(within)}")


# -- crossval ---------------------------------------------------------------------------------
@pytest.mark.source_scan
def test_every_import_points_down_the_layers():
    problems = direction_problems(ROOT, "crossval", LAYERS, EXCEPTIONS)
    assert not problems, "\n".join(problems)


@pytest.mark.source_scan
def test_no_modules_import_each_other_in_a_circle():
    found = circles(ROOT, "crossval", EXCEPTIONS)
    assert not found, "\n".join(found)


@pytest.mark.source_scan
def test_the_scan_sees_imports_inside_functions():
    """A clean result is not an empty scan: the imports inside functions are read (the command
    line imports the run inside its handler)."""
    found = imports(ROOT, "crossval")
    assert len(found) > 500
    assert any(i.path == "crossval/cli.py" and i.target == "crossval.studies.run" for i in found)


def test_every_layer_names_existing_code_and_exceptions_have_reasons():
    for name, held, what in LAYERS:
        assert what.strip(), name
        for h in held:
            assert (ROOT / h).exists(), (name, h)
    assert all(reason.strip() for reason in EXCEPTIONS.values())


# -- the guard itself, on a synthetic package ----------------------------------------------------
SYNTHETIC_LAYERS = (
    ("low", ("pkg/__init__.py", "pkg/low/", "pkg/high/base/"), "the bottom"),
    ("high", ("pkg/high/",), "the top"),
)


def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        f = root / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(text)


def _package(tmp_path: Path, **extra: str) -> Path:
    files = {"pkg/__init__.py": "", "pkg/low/__init__.py": "from pkg.low import base\n",
             "pkg/low/base.py": "X = 1\n", "pkg/high/base/__init__.py": "Y = 2\n",
             "pkg/high/__init__.py": "", "pkg/high/user.py": "from pkg.low.base import X\n"}
    _write(tmp_path, {**files, **{k.replace("__", "/") + ".py": v for k, v in extra.items()}})
    return tmp_path


def test_the_guard_passes_a_clean_package(tmp_path):
    root = _package(tmp_path)
    assert direction_problems(root, "pkg", SYNTHETIC_LAYERS) == []
    assert circles(root, "pkg") == []


def test_the_guard_reports_an_upward_import_inside_a_function(tmp_path):
    root = _package(tmp_path, pkg__low__sneaky="def f():\n    from pkg.high import user\n"
                                               "    return user\n")
    assert direction_problems(root, "pkg", SYNTHETIC_LAYERS) == [
        "pkg/low/sneaky.py:2 imports pkg.high.user (layer high) above its layer low"]
    allowed = {("pkg/low/sneaky.py", "pkg.high.user"): "a planted exception"}
    assert direction_problems(root, "pkg", SYNTHETIC_LAYERS, allowed) == []


def test_the_guard_reports_each_way_up(tmp_path):
    """A relative import, import_module with a literal, and an __init__ over a lower layer."""
    root = _package(tmp_path,
                    pkg__low__rel="from ..high import user  # noqa\n",
                    pkg__low__dyn="import importlib\n\n\ndef f():\n"
                                  "    return importlib.import_module('pkg.high.user')\n")
    (root / "pkg/__init__.py").write_text("import pkg.high\n")
    (root / "pkg/high/__init__.py").write_text("from pkg.high import user\n")
    assert direction_problems(root, "pkg", SYNTHETIC_LAYERS) == [
        "pkg/__init__.py:1 imports pkg.high (layer high) above its layer low",
        "pkg/high/__init__.py:1 imports pkg.high.user (layer high) above its package's lowest "
        "layer low",
        "pkg/low/dyn.py:5 imports pkg.high.user (layer high) above its layer low",
        "pkg/low/rel.py:1 imports pkg.high.user (layer high) above its layer low",
    ]
    (root / "pkg/other/").mkdir()
    (root / "pkg/other/__init__.py").write_text("")
    assert "pkg/other/__init__.py: in no layer of LAYERS" in direction_problems(
        root, "pkg", SYNTHETIC_LAYERS)


def test_the_guard_reports_a_circle_through_a_function(tmp_path):
    root = _package(tmp_path, pkg__high__a="from pkg.high import b\n",
                    pkg__high__b="def f():\n    from pkg.high.a import g\n    return g\n")
    assert direction_problems(root, "pkg", SYNTHETIC_LAYERS) == []
    assert circles(root, "pkg") == [
        "circle among pkg.high.a, pkg.high.b: pkg/high/a.py:1 imports pkg.high.b -> "
        "pkg/high/b.py:2 imports pkg.high.a"]


def test_the_guard_reports_a_package_init_in_a_circle_with_its_module(tmp_path):
    root = _package(tmp_path, pkg__high__cmd="def f():\n    from pkg import high\n"
                                             "    return high\n")
    (root / "pkg/high/__init__.py").write_text("from pkg.high.cmd import f\n")
    assert circles(root, "pkg") == [
        "circle among pkg.high, pkg.high.cmd: pkg/high/__init__.py:1 imports pkg.high.cmd -> "
        "pkg/high/cmd.py:2 imports pkg.high"]
