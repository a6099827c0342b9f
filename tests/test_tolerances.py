"""The one tolerance table: every entry has a reason and the measurement it was set from, no bound
stands further above its measurement than its stated headroom (so loosening any entry 10x fails
here), and every bound the code asks for exists."""

import ast
import dataclasses
import math
import re
import sys
from pathlib import Path

import pytest

from crossval.checks import tolerances
from crossval.checks.results import make_result
from crossval.checks.tolerances import (
    TOLERANCES,
    Tolerance,
    problems,
    ratio,
    register,
    series_ceil,
    tolerance,
)
from crossval.errors import ParameterError

ROOT = Path(__file__).resolve().parent.parent
#: The count entries: any nonzero value fails.
COUNTS = {"lint_problems", "stale_model_files", "engine_warnings", "mutations_missed"}
#: The built-in table (a plugin registered in this process adds rows to TOLERANCES).
BUILTIN = {(t.quantity, t.engine, t.case): t for t in tolerances._ENTRIES}
KEYS = sorted(BUILTIN)


def _id(key) -> str:
    return "/".join(key)


def _is_series(h: float) -> bool:
    return h >= 1 and math.isclose(h, series_ceil(h), rel_tol=1e-12)


def loosened(t: Tolerance, factor: float = 10.0) -> Tolerance:
    """The entry with its bound alone loosened ``factor`` times: raised for "below" entries,
    lowered for "above" ones (a smaller demanded disagreement), and made positive for a count."""
    if t.is_count:
        return dataclasses.replace(t, bound=1.0)
    if t.expect_above:
        return dataclasses.replace(t, bound=t.bound / factor)
    return dataclasses.replace(t, bound=t.bound * factor)


def test_every_entry_has_a_reason_and_a_sane_bound():
    for key, t in TOLERANCES.items():
        assert len(t.reason) > 20, key
        assert "placeholder" not in t.reason, key
        assert t.bound >= 0, key
        assert t.case in ("*", "free", "torque"), key
        assert t.direction in ("below", "above"), key


def test_specific_entries_win():
    assert tolerance("contact_path", "pybullet", "torque").bound > tolerance("contact_path", "pybullet", "free").bound
    assert tolerance("mass_matrix", "mujoco").engine == "*"


@pytest.mark.source_scan
def test_every_quantity_the_checks_name_has_an_entry():
    """Quantities passed to the table by compare/run/mutations exist (no KeyError at run time)."""
    names = set()
    for f in sorted((ROOT / "crossval").rglob("*.py")):
        text = f.read_text()
        names |= set(re.findall(r'res\("\w+", "(\w+)"', text))
        names |= set(re.findall(r'(?:make_result|mk)\(\s*"\w+", "(\w+)"', text))
    assert names, "the patterns found nothing: update this test"
    known = {q for q, _, _ in TOLERANCES}
    assert names <= known, names - known


# -- each entry against its measurement ---------------------------------------------------------
def test_series_ceil():
    assert [series_ceil(x) for x in (1.0, 1.01, 2.0, 2.02, 4.99, 5.0, 5.01, 10.000000000000002,
                                      693.0, 4503.6, 1.2e7)] == [
        1, 2, 2, 5, 5, 5, 10, 10, 1000, 5000, 2e7]
    assert series_ceil(0.3) == 0.5
    with pytest.raises(ValueError):
        series_ceil(0.0)


def test_count_entries_are_exactly_zero():
    counts = {k: t for k, t in BUILTIN.items() if t.bound == 0}
    assert {q for q, _, _ in counts} == COUNTS
    for key, t in counts.items():
        assert t.bound == 0 and t.measured == 0 and t.headroom is None, key
        assert t.measured_at.strip() and t.direction == "below", key


@pytest.mark.parametrize("key", [k for k in KEYS if BUILTIN[k].bound > 0], ids=_id)
def test_entry_records_its_measurement_and_headroom(key):
    t = BUILTIN[key]
    assert t.measured is not None and math.isfinite(t.measured) and t.measured >= 0, key
    assert t.measured > 0 or (t.resolution or 0) > 0, f"{key}: measured 0 needs a resolution"
    if t.resolution is not None:
        assert t.measured < t.resolution, f"{key}: a resolution only stands in for a 0 measurement"
        assert "resolution" in t.measured_at or "ratio is taken" in t.reason, key
    assert t.measured_at.strip(), key
    assert t.headroom is not None and _is_series(t.headroom), (key, t.headroom)
    r = ratio(t)
    if t.expect_above:
        assert t.measured > t.bound, f"{key}: the demanded disagreement is not there"
    else:
        assert t.measured <= t.bound, f"{key}: measured {t.measured:.3g} EXCEEDS {t.bound:.3g}"
    assert r <= t.headroom * (1 + 1e-9), f"{key}: bound {r:.3g}x its measurement > {t.headroom:g}"
    assert t.headroom < 10 * r, f"{key}: headroom {t.headroom:g} would admit a 10x loosening"
    assert problems(t) == [], (key, problems(t))


@pytest.mark.parametrize("key", KEYS, ids=_id)
def test_loosening_the_entry_10x_breaks_the_rule(key):
    """The property the table exists for, shown on every entry rather than assumed."""
    t = BUILTIN[key]
    assert problems(t) == []
    worse = loosened(t)
    assert worse.bound != t.bound
    assert problems(worse), f"{key}: bound {t.bound:g} -> {worse.bound:g} still follows the rule"
    if not t.is_count:
        assert ratio(worse) > t.headroom, key
    # and loosening it less (the next series step below the headroom) may still pass: the rule
    # is tight, not arbitrary
    if not t.is_count and ratio(t) * 2 < t.headroom:
        assert problems(loosened(t, 2.0)) == [], key


@pytest.mark.source_scan
def test_above_entries_are_the_checks_built_with_expect_above():
    """``direction="above"`` entries and the ``expect_above=True`` results are the same set, and
    an entry's own measured value passes the check built from it."""
    above_in_code = set()
    for f in sorted((ROOT / "crossval").rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            if (isinstance(node, ast.Call) and getattr(node.func, "id", None) == "make_result"
                    and any(k.arg == "expect_above" and getattr(k.value, "value", None) is True
                            for k in node.keywords)):
                above_in_code.add(node.args[1].value)
    assert above_in_code, "found no expect_above=True result: update this test"
    assert above_in_code == {t.quantity for t in BUILTIN.values() if t.expect_above}
    for key, t in BUILTIN.items():
        r = make_result("area", t.quantity, t.engine, "measured", t.measured,
                        expect_above=t.expect_above, case=t.case)
        assert r.bound == t.bound and r.passed, (key, r.message)
        if t.expect_above:  # at the bound the demanded disagreement is missing
            assert not make_result("area", t.quantity, t.engine, "at the bound", t.bound,
                                   expect_above=True, case=t.case).passed


# -- plugin rows ---------------------------------------------------------------------------------
@pytest.fixture
def table(monkeypatch):
    """TOLERANCES restored after the test (register() adds to it)."""
    monkeypatch.setattr(tolerances, "TOLERANCES", dict(tolerances.TOLERANCES))
    return tolerances.TOLERANCES


def test_register_refuses_rows_without_measurement(table):
    bare = Tolerance("trajectory_state", "mine", 1e-3, "a reason long enough to read")
    with pytest.raises(ParameterError, match="must record measured, measured_at and headroom"):
        register([bare], engine="mine")
    measured = dataclasses.replace(bare, measured=4e-4, measured_at="my test")
    with pytest.raises(ParameterError, match="no headroom"):
        register([measured], engine="mine")
    with pytest.raises(ParameterError, match="above the stated headroom"):
        register([dataclasses.replace(measured, bound=1e-2, headroom=5)], engine="mine")
    with pytest.raises(ParameterError, match="EXCEEDS"):
        register([dataclasses.replace(measured, bound=1e-4, headroom=1)], engine="mine")
    assert ("trajectory_state", "mine", "*") not in table
    good = dataclasses.replace(measured, headroom=5)
    register([good], engine="mine")
    assert table[("trajectory_state", "mine", "*")] is good


def test_the_plugin_packages_rows_follow_the_rule(monkeypatch):
    """tests/plugin_pkg's rows (the README's example of a third-party adapter) register."""
    monkeypatch.syspath_prepend(str(ROOT / "tests" / "plugin_pkg"))
    monkeypatch.delitem(sys.modules, "crossval_twin", raising=False)
    import crossval_twin

    rows = crossval_twin.TwinEngine.TOLERANCES
    assert rows and all(problems(r) == [] for r in rows), [problems(r) for r in rows]
    for r in rows:
        assert problems(loosened(r)), r
