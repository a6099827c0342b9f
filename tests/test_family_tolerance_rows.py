"""A check family's own tolerance rows (:func:`crossval.checks.tolerances.register_family_rows`):
the table's rule, any engine, never a replaced row; each refusal in one exact message."""

import dataclasses
import re

import pytest

from crossval.checks import tolerances
from crossval.checks.tolerances import Tolerance, register_family_rows
from crossval.errors import ParameterError

#: A row that follows the table's rule (measured 1.0, bound 1.5, headroom 2).
ROW = Tolerance("fam_q", "pinocchio", 1.5, "a reason long enough to read", measured=1.0,
                measured_at="here", headroom=2)


@pytest.fixture
def table(monkeypatch):
    """TOLERANCES restored after the test (register_family_rows adds to it)."""
    monkeypatch.setattr(tolerances, "TOLERANCES", dict(tolerances.TOLERANCES))
    return tolerances.TOLERANCES


def _raises_exactly(text):
    return pytest.raises(ParameterError, match="^" + re.escape(text) + "$")


def test_a_family_row_for_any_engine_is_added_and_may_be_given_again(table):
    other = dataclasses.replace(ROW, engine="*", case="paper_free")
    register_family_rows([ROW, other], family="mine")
    register_family_rows([ROW], family="mine")  # the same row again: no change, no error
    assert table[("fam_q", "pinocchio", "*")] is ROW
    assert table[("fam_q", "*", "paper_free")] is other


def test_a_row_without_a_reason_or_not_a_tolerance_is_refused(table):
    blank = dataclasses.replace(ROW, reason="  ")
    with _raises_exactly(f"check family 'mine': tolerance row {blank!r} must be a Tolerance "
                         "with a reason"):
        register_family_rows([blank], family="mine")
    with _raises_exactly("check family 'mine': tolerance row ('fam_q', 1.5) must be a "
                         "Tolerance with a reason"):
        register_family_rows([("fam_q", 1.5)], family="mine")
    assert ("fam_q", "pinocchio", "*") not in table


def test_a_row_without_its_measurement_is_refused(table):
    bare = Tolerance("fam_q", "*", 1e-3, "a reason long enough to read")
    with _raises_exactly("check family 'mine': tolerance row ('fam_q', '*', '*') must record "
                         "measured, measured_at and headroom: measured None must be a finite "
                         "value >= 0; measured_at must say where it was measured"):
        register_family_rows([bare], family="mine")


def test_a_family_never_replaces_a_row(table):
    register_family_rows([ROW], family="mine")
    looser = dataclasses.replace(ROW, bound=1.8)
    assert tolerances.problems(looser) == []
    with _raises_exactly("check family 'other': tolerance row ('fam_q', 'pinocchio', '*') "
                         "already exists"):
        register_family_rows([looser], family="other")
    assert table[("fam_q", "pinocchio", "*")] is ROW
