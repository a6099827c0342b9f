"""crossval.checks.grades against its module docstring's table and rules: the tiers' bounds, the
inclusive bound, where each tier is left, the grade of a value and of a check, and the relative
criteria computed by hand from made-up scales."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from crossval import lagrangian
from crossval.checks import grades
from crossval.errors import ParameterError
from crossval.foundations.params import PROTOTYPE

#: The module docstring's table.
HAND_BOUNDS = {"exact": 1e-7, "tight_contact": 1e-5, "contact": 1e-3, "qualitative": 1e-1}


def test_tier_bounds_are_the_documented_table():
    assert grades.tier_bounds() == HAND_BOUNDS


def test_tier_name_default_and_unknown_tier_message():
    assert grades.tier_name(None) == "exact"
    assert grades.tier_name("contact") == "contact"
    with pytest.raises(ParameterError) as e:
        grades.tier_name("loose")
    assert str(e.value) == "tier 'loose': expected one of exact, tight_contact, contact, qualitative"


def test_tier_horizons_where_each_tier_is_left():
    t = [0.0, 0.5, 1.0, 1.5]
    err = [0.0, 5e-8, 1e-6, 1e-2]
    # exact first exceeded at sample 2 (1e-6 > 1e-7); tight_contact and contact at sample 3
    assert grades.tier_horizons(t, err) == {
        "exact": {"bound": 1e-7, "held_until_s": 0.5, "left_at_s": 1.0, "whole_horizon": False},
        "tight_contact": {"bound": 1e-5, "held_until_s": 1.0, "left_at_s": 1.5,
                          "whole_horizon": False},
        "contact": {"bound": 1e-3, "held_until_s": 1.0, "left_at_s": 1.5, "whole_horizon": False},
        "qualitative": {"bound": 1e-1, "held_until_s": 1.5, "left_at_s": None,
                        "whole_horizon": True},
    }


def test_tier_horizons_left_at_the_first_and_second_sample():
    # left at sample 0: held until 0.0 (never held), whatever the first time
    h = grades.tier_horizons([2.0, 3.0], [1.0, 0.0])
    assert all(h[n]["held_until_s"] == 0.0 and h[n]["left_at_s"] == 2.0 for n in grades.TIERS)
    # left at sample 1: held until the first sample's time
    h = grades.tier_horizons([2.0, 3.0], [0.0, 1.0])
    assert all(h[n]["held_until_s"] == 2.0 and h[n]["left_at_s"] == 3.0 for n in grades.TIERS)


def test_tier_horizons_bound_is_inclusive_and_compared_in_double():
    assert grades.tier_horizons([0.0], [1e-7])["exact"]["whole_horizon"] is True
    # float32(1e-7) = 1.0000000116860974e-07 > 1e-7: above the bound, even given as float32
    e32 = np.array([1e-7], dtype=np.float32)
    assert grades.tier_horizons([0.0], e32)["exact"]["whole_horizon"] is False
    assert grades.tier_horizons([0.0], e32)["tight_contact"]["whole_horizon"] is True


def test_tier_horizons_nan_and_infinity_hold_no_tier():
    for bad in (np.nan, np.inf):
        h = grades.tier_horizons([0.0, 1.0], [0.0, bad])
        assert all(h[n]["left_at_s"] == 1.0 and h[n]["held_until_s"] == 0.0 for n in grades.TIERS)


def test_grade_value_tightest_tier_met():
    assert grades.grade_value(0.0) == "exact"
    assert grades.grade_value(1e-7) == "exact"
    assert grades.grade_value(2e-7) == "tight_contact"
    assert grades.grade_value(1e-3) == "contact"
    assert grades.grade_value(0.05) == "qualitative"
    assert grades.grade_value(1.0) == "none"
    assert grades.grade_value(np.nan) == "none"
    assert grades.grade_value("not a number") == "none"
    assert grades.grade_value(None) == "none"


def test_grade_of_none_when_no_tier_holds():
    tiers = {n: {"whole_horizon": False} for n in grades.TIERS}
    assert grades.grade_of(tiers) == "none"
    tiers["contact"]["whole_horizon"] = True
    assert grades.grade_of(tiers) == "contact"


def test_check_grade():
    assert grades.check_grade("contact_path", 2e-6) == ("tight_contact", "")
    assert grades.check_grade("contact_path", 2e-6, expect_above=True) == (
        "n/a", grades.DISAGREEMENT)
    assert grades.check_grade("lint_problems", 0) == ("n/a", grades.UNGRADED["lint_problems"])


# -- relative criteria ----------------------------------------------------------------------------
ENERGY_OF = "max |E - E0 - W| / (the initial kinetic energy + the largest |W|)"
PATH_OF = "path error / the reference's path length over the checked window"


def test_relative_criterion_energy_drift():
    # 1e-6 of energy_scale 8 J, over motion_energy 2 J: 4e-6 (tight_contact)
    r = grades.relative_criterion("energy_drift", 1e-6, {"motion_energy": 2.0, "energy_scale": 8.0})
    assert r == {"value": pytest.approx(4e-6, rel=1e-12), "of": ENERGY_OF,
                 "grade": "tight_contact"}


@pytest.mark.parametrize("quantity", ["contact_path", "trajectory_state"])
def test_relative_criterion_path(quantity):
    # 2e-3 of path error over a 0.5 path: 4e-3 (qualitative)
    r = grades.relative_criterion(quantity, 123.0, {"reference_path_length": 0.5,
                                                    "distances": {"path": 2e-3}})
    assert r == {"value": pytest.approx(4e-3, rel=1e-12), "of": PATH_OF, "grade": "qualitative"}


@pytest.mark.parametrize("quantity, details", [
    ("slip", {"reference_path_length": 0.5, "distances": {"path": 2e-3},
              "motion_energy": 2.0, "energy_scale": 8.0}),
    ("energy_drift", {"energy_scale": 8.0}),
    ("energy_drift", {"motion_energy": 2.0}),
    ("energy_drift", {"motion_energy": 0.0, "energy_scale": 8.0}),
    ("energy_drift", {"motion_energy": -1.0, "energy_scale": 8.0}),
    ("energy_drift", {"motion_energy": np.nan, "energy_scale": 8.0}),
    ("energy_drift", {"reference_path_length": 0.5, "distances": {"path": 2e-3}}),
    ("contact_path", {"distances": {"path": 2e-3}}),
    ("contact_path", {"reference_path_length": 0.5}),
    ("contact_path", {"reference_path_length": 0.5, "distances": None}),
    ("contact_path", {"reference_path_length": 0.5, "distances": {"state": 1.0}}),
    ("contact_path", {"reference_path_length": 0.0, "distances": {"path": 2e-3}}),
    ("contact_path", {"reference_path_length": -0.5, "distances": {"path": 2e-3}}),
    ("contact_path", {"motion_energy": 2.0, "energy_scale": 8.0}),
])
def test_relative_criterion_none_without_its_scales(quantity, details):
    assert grades.relative_criterion(quantity, 1e-6, details) is None


def test_relative_criterion_scale_above_one():
    r = grades.relative_criterion("contact_path", 0.0, {"reference_path_length": 4.0,
                                                        "distances": {"path": 2e-3}})
    assert r["value"] == pytest.approx(5e-4, rel=1e-12) and r["grade"] == "contact"


def _k_hand(q, qd, params):
    """K = 1/2 qd^T M(q) qd (lagrangian.kinetic_energy's docstring)."""
    return 0.5 * qd @ lagrangian.mass_matrix(q, params) @ qd


def test_relative_scales_hand_computed():
    params = PROTOTYPE
    n = 5
    q = np.tile([0.3, 1.2, 0.4, 0.0, 0.0, 0.1, -0.2, 0.5, 1.0], (n, 1))
    q[1] = [0.9, 0.7, -0.3, 0.0, 0.0, 0.6, 0.2, -0.4, 0.3]
    # contact point (x, y) = (q[:, 3], q[:, 4]): steps (3, 4), (0, 1), (6, 8), (100, 0)
    q[:, 3] = [0.0, 3.0, 3.0, 9.0, 109.0]
    q[:, 4] = [0.0, 4.0, 5.0, 13.0, 13.0]
    q[:, 5] = [0.0, 7.0, -2.0, 1.0, 0.0]  # column 5 (a pendulum) is no path
    qd = np.zeros((n, 9))
    qd[0] = [0.2, 0.0, 0.5, 0.3, -0.1, 0.4, 0.0, -0.3, 0.2]
    qd[1] = [1.0, 2.0, -1.0, 0.0, 0.7, 0.0, 1.5, 0.0, 0.0]
    ref = SimpleNamespace(t=np.arange(n) * 0.1, q=q, qd=qd,
                          work=np.array([0.0, -0.8, 0.3, 0.5, 50.0]))
    engine = SimpleNamespace(work=np.array([0.0, 2.0, -7.0, 1.0, 0.0]))
    s = grades.relative_scales(engine, ref, params, until=4)
    k0 = _k_hand(q[0], qd[0], params)
    assert k0 > 0 and abs(k0 - _k_hand(q[1], qd[0], params)) > 1e-3 * k0
    assert s["reference_path_length"] == pytest.approx(5.0 + 1.0 + 10.0, rel=1e-12)
    assert s["motion_energy"] == pytest.approx(k0 + 0.8, rel=1e-10)
    mt = params.M + 4 * params.m
    assert s["energy_scale"] == pytest.approx(mt * params.g * params.R + 7.0, rel=1e-12)
