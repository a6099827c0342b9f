"""docs/development.md's table of shared code and its independent tests names tests that exist:
every test file it names is in tests/, every ``file::test`` (and every ``::test`` that follows a
file in the same cell) is a test function of that file, and every source path it names exists."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "development.md"


def _table_rows() -> list[list[str]]:
    lines = DOC.read_text().split("## Shared code and its independent tests", 1)[1].splitlines()
    rows = [ln for ln in lines if ln.startswith("| `") or ln.startswith("| energy")
            or ln.startswith("| the command line")]
    return [[c.strip() for c in ln.strip("|").split("|")] for ln in rows]


def _test_functions(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    return {n.name for n in tree.body if isinstance(n, ast.FunctionDef)
            and n.name.startswith("test_")}


def _references(cell: str) -> list[tuple[str, str | None]]:
    """[(test file, test name or None)] in reading order; a bare ``::name`` belongs to the file
    named last before it."""
    out, current = [], None
    for token in re.findall(r"`([^`]+)`", cell):
        if token.startswith("::"):
            assert current is not None, cell
            out.append((current, token[2:]))
            continue
        path, _, name = token.partition("::")
        current = path
        out.append((path, name or None))
    return out


def test_the_table_covers_the_code_every_model_shares():
    code = " ".join(r[0] for r in _table_rows())
    for shared in ("sensors.py", "known/bodies.py", "known/cases.py", "energy", "figures.py",
                   "findings.py", "table1", "scenarios.py", "conventions.py"):
        assert shared in code, shared


def test_every_named_test_exists():
    rows = _table_rows()
    assert len(rows) >= 10
    for shared, _, tests, expectation in rows:
        assert expectation, shared
        refs = _references(tests)
        assert refs, shared
        for path, name in refs:
            assert (ROOT / path).is_file(), (shared, path)
            if name is not None:
                assert name in _test_functions(ROOT / path), (shared, path, name)


def test_every_named_source_path_exists():
    for row in _table_rows():
        for token in re.findall(r"`(crossval/[^`]+)`", row[0]):
            assert (ROOT / token).exists(), token
