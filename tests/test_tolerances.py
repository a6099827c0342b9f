"""The one tolerance table: every entry has a reason, and every bound the code asks for exists."""

import re
from pathlib import Path

from crossval.checks.tolerances import TOLERANCES, tolerance

ROOT = Path(__file__).resolve().parent.parent


def test_every_entry_has_a_reason_and_a_sane_bound():
    for key, t in TOLERANCES.items():
        assert len(t.reason) > 20, key
        assert "placeholder" not in t.reason, key
        assert t.bound >= 0, key
        assert t.case in ("*", "free", "torque"), key


def test_specific_entries_win():
    assert tolerance("contact_path", "pybullet", "torque").bound > tolerance("contact_path", "pybullet", "free").bound
    assert tolerance("mass_matrix", "mujoco").engine == "*"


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
