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
COUNTS = {"lint_problems", "stale_model_files", "engine_warnings", "mutations_missed",
          "closed_loop_completed"}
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


from crossval.closedloop.scenarios import SCENARIOS as CLOSED_LOOP  # noqa: E402
from crossval.known.cases import CASES as KNOWN_CASES  # noqa: E402


def test_every_entry_has_a_reason_and_a_sane_bound():
    for key, t in TOLERANCES.items():
        assert len(t.reason) > 20, key
        assert "placeholder" not in t.reason, key
        assert t.bound >= 0, key
        assert t.case in ("*", "free", "torque") + tuple(KNOWN_CASES) + tuple(CLOSED_LOOP), key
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


def test_an_adapters_rows_are_registered_when_the_registry_loads_it(table, monkeypatch):
    """The registry hands each adapter class it loads to the table (crossval.engines.on_load):
    a class declaring rows adds them, one declaring none adds nothing, a bad row fails the
    load; a callback added later sees the classes loaded before it."""
    import types

    from crossval import engines as registry

    row = Tolerance("trajectory_state", "mine", 1e-12, "a reason long enough to read",
                    measured=0.0, resolution=tolerances.ULP_1, headroom=5000, measured_at="here")
    bad = dataclasses.replace(row, engine="yours")
    module = types.ModuleType("tolerance_test_adapters")
    module.Mine = type("Mine", (), {"name": "mine", "TOLERANCES": (row,)})
    module.Bare = type("Bare", (), {"name": "bare"})
    module.Bad = type("Bad", (), {"name": "bad", "TOLERANCES": (bad,)})
    monkeypatch.setitem(sys.modules, module.__name__, module)
    for name, cls in (("mine", "Mine"), ("bare", "Bare"), ("bad", "Bad")):
        monkeypatch.setitem(registry.registry(), name, f"{module.__name__}:{cls}")
    monkeypatch.setattr(registry, "_CLASSES", dict(registry._CLASSES))
    assert tolerances.register_adapter_rows in registry._ON_LOAD
    before = dict(table)
    assert registry.engine_class("mine") is module.Mine
    assert table.pop(("trajectory_state", "mine", "*")) is row and table == before
    registry.engine_class("bare")
    assert table == before
    with pytest.raises(ParameterError, match="must be a Tolerance for engine 'bad'"):
        registry.engine_class("bad")
    assert "bad" not in registry._CLASSES
    seen = []
    monkeypatch.setattr(registry, "_ON_LOAD", list(registry._ON_LOAD))
    registry.on_load(lambda name, cls: seen.append(name))
    assert {"mine", "bare"} <= set(seen) and "bad" not in seen


def test_the_plugin_packages_rows_follow_the_rule(monkeypatch):
    """tests/plugin_pkg's rows (the README's example of a third-party adapter) register."""
    monkeypatch.syspath_prepend(str(ROOT / "tests" / "plugin_pkg"))
    monkeypatch.delitem(sys.modules, "crossval_twin", raising=False)
    import crossval_twin

    rows = crossval_twin.TwinEngine.TOLERANCES
    assert rows and all(problems(r) == [] for r in rows), [problems(r) for r in rows]
    for r in rows:
        assert problems(loosened(r)), r


# -- problems() and register() messages, exactly -------------------------------------------------
#: A "below" entry that follows the rule: ratio 1.5, headroom 2.
BASE = Tolerance("q", "mine", 1.5, "a reason long enough to read", measured=1.0,
                 measured_at="here", headroom=2)
#: A count (bound 0) that follows the rule.
COUNT = Tolerance("c", "mine", 0, "a reason long enough to read", measured=0.0, measured_at="here")
#: An "above" entry that follows the rule: ratio 270, headroom 500.
ABOVE = Tolerance("a", "mine", 1e-3, "a reason long enough to read", direction="above",
                  measured=0.27, measured_at="here", headroom=500)


def _raises_exactly(exc, text):
    return pytest.raises(exc, match="^" + re.escape(text) + "$")


def test_the_message_fixtures_follow_the_rule():
    assert problems(BASE) == problems(COUNT) == problems(ABOVE) == []
    assert ratio(BASE) == 1.5 and ratio(ABOVE) == 270.0


def test_series_ceil_refuses_non_positive_and_non_finite_exactly():
    for bad in (0.0, -1.0, math.inf, math.nan):
        with _raises_exactly(ValueError, f"series_ceil: {bad!r} must be positive and finite"):
            series_ceil(bad)


def test_series_ceil_counts_a_value_exactly_1e_9_above_a_series_value_as_that_value():
    x = 2.000000002
    assert x * (1 - 1e-9) == 2.0  # the boundary itself, in floating point
    assert series_ceil(x) == 2.0
    assert series_ceil(math.nextafter(x, math.inf)) == 5.0


def test_ratio_of_counts_unmeasured_and_zero_entries():
    assert ratio(COUNT) is None
    assert ratio(dataclasses.replace(BASE, measured=None)) is None
    assert ratio(dataclasses.replace(BASE, measured=0.0)) == math.inf
    assert ratio(dataclasses.replace(BASE, measured=0.0, resolution=0.5)) == 3.0
    assert ratio(dataclasses.replace(ABOVE, bound=0.0)) == math.inf


def test_problems_direction_and_bound_messages():
    assert problems(dataclasses.replace(BASE, direction="sideways")) == [
        "direction 'sideways' must be 'below' or 'above'"]
    for bad in (-1.0, math.inf, math.nan, "1", None):
        assert problems(dataclasses.replace(BASE, bound=bad)) == [
            f"bound {bad!r} must be finite and >= 0"], bad


def test_problems_measured_measured_at_and_resolution_messages():
    for bad in (None, -1.0, math.inf, math.nan):
        assert problems(dataclasses.replace(BASE, measured=bad)) == [
            f"measured {bad!r} must be a finite value >= 0"], bad
    assert problems(dataclasses.replace(BASE, measured_at="  ")) == [
        "measured_at must say where it was measured"]
    for bad in (0.0, -1e-16, math.inf, math.nan):
        assert problems(dataclasses.replace(BASE, resolution=bad)) == [
            f"resolution {bad!r} must be positive"], bad
    assert problems(dataclasses.replace(BASE, measured=None, measured_at="", resolution=0.0)) == [
        "measured None must be a finite value >= 0", "measured_at must say where it was measured",
        "resolution 0.0 must be positive"]


def test_problems_count_messages():
    assert problems(dataclasses.replace(COUNT, measured=1.0)) == ["a count must measure 0, not 1.0"]
    assert problems(dataclasses.replace(COUNT, headroom=1)) == ["a count (bound 0) has no headroom"]
    assert problems(dataclasses.replace(COUNT, measured=2.0, headroom=1)) == [
        "a count must measure 0, not 2.0", "a count (bound 0) has no headroom"]


def test_problems_above_messages_and_boundary():
    assert problems(dataclasses.replace(ABOVE, bound=0.0)) == ["an 'above' entry needs a bound > 0"]
    # measured exactly at the bound: the demanded disagreement is missing
    assert problems(dataclasses.replace(ABOVE, measured=1e-3)) == [
        "measured 0.001 does not exceed the bound 0.001"]


def test_problems_below_boundary_and_resolution_messages():
    # measured exactly at the bound passes, with headroom 1 (the ratio is 1)
    assert problems(dataclasses.replace(BASE, bound=1.0, headroom=1)) == []
    assert problems(dataclasses.replace(BASE, bound=1.0, headroom=None)) == [
        "no headroom: the bound is 1x its measurement (headroom 1)"]
    assert problems(dataclasses.replace(BASE, bound=1.0, measured=1.5, headroom=1)) == [
        "measured 1.5 EXCEEDS the bound 1"]
    assert problems(dataclasses.replace(BASE, measured=0.0)) == [
        "measured 0 with a bound > 0 needs a resolution"]
    assert problems(dataclasses.replace(BASE, measured=0.0, resolution=1.0)) == []


def test_problems_headroom_messages_and_boundary():
    # a ratio exactly at headroom * (1 + 1e-9) still follows the rule
    assert problems(dataclasses.replace(BASE, bound=2 * (1 + 1e-9), headroom=2)) == []
    # a ratio between the headroom and twice it
    assert problems(dataclasses.replace(BASE, headroom=1)) == [
        "the bound is 1.5x its measurement, above the stated headroom 1"]
    # a headroom above the smallest series value at or above the ratio
    assert problems(dataclasses.replace(BASE, headroom=5)) == [
        "headroom 5 must be 2, the smallest 1-2-5 value >= the ratio 1.5"]


def test_register_refuses_foreign_rows_exactly(table):
    for row in ("not a row", dataclasses.replace(BASE, engine="other"),
                dataclasses.replace(BASE, reason="   ")):
        with _raises_exactly(ParameterError, f"engine 'mine': tolerance row {row!r} must be a "
                                             f"Tolerance for engine 'mine' with a reason"):
            register([row], engine="mine")
    assert ("q", "mine", "*") not in table and ("q", "other", "*") not in table


def test_register_joins_every_problem_exactly(table):
    bare = Tolerance("q", "mine", 1e-3, "a reason long enough to read")
    with _raises_exactly(ParameterError, "engine 'mine': tolerance row ('q', 'mine', '*') must "
                                         "record measured, measured_at and headroom: measured "
                                         "None must be a finite value >= 0; measured_at must say "
                                         "where it was measured"):
        register([bare], engine="mine")


def test_register_is_idempotent_but_never_replaces_a_row(table):
    register([BASE], engine="mine")
    register([BASE], engine="mine")  # the same row again: no change, no error
    assert table[("q", "mine", "*")] is BASE
    other = dataclasses.replace(BASE, bound=1.2)
    assert problems(other) == []
    with _raises_exactly(ParameterError, "engine 'mine': tolerance row ('q', 'mine', '*') "
                                         "already exists"):
        register([other], engine="mine")
    assert table[("q", "mine", "*")] is BASE
    # nor a built-in one, even with a row that follows the rule
    builtin = table[("slip", "mujoco", "*")]
    looser = dataclasses.replace(builtin, bound=builtin.bound * 1.9)
    assert problems(looser) == []
    with _raises_exactly(ParameterError, "engine 'mujoco': tolerance row ('slip', 'mujoco', '*') "
                                         "already exists"):
        register([looser], engine="mujoco")
    assert table[("slip", "mujoco", "*")] is builtin


def test_bound_defaults_and_the_missing_entry_message():
    assert tolerances.bound("mass_matrix") == 1e-12
    assert tolerances.bound("contact_path", "mujoco") == 1e-5
    for args, text in ((("nope",), "no tolerance for quantity 'nope', engine '*', case '*'"),
                       (("contact_path",),
                        "no tolerance for quantity 'contact_path', engine '*', case '*'")):
        with pytest.raises(KeyError) as err:
            tolerances.bound(*args)
        assert err.value.args == (text,)


def test_lookup_falls_back_to_any_engine_and_any_case():
    """A case with no row of its own falls back to the engine's row, then to any engine's:
    (mass_matrix, mujoco, free) -> (mass_matrix, *, *)."""
    from crossval.checks.tolerances import tolerance

    assert tolerance("mass_matrix", "mujoco", "free") is TOLERANCES[("mass_matrix", "*", "*")]
    assert tolerance("contact_path", "drake", "free") is TOLERANCES[("contact_path", "drake",
                                                                      "free")]
    assert tolerance("slip", "drake", "torque") is TOLERANCES[("slip", "drake", "*")]
