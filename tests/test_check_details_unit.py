"""What a check carries besides its value: the relative criterion in its dictionary, the scales
of the relative criteria over the checked window only, the sweep summary's default family and the
first of equally bad quantities. Every expected value is worked out by hand in the test."""

from __future__ import annotations

import numpy as np

from crossval import lagrangian
from crossval.checks.results import make_result
from crossval.checks.trajectories import check_reference_energy, check_trajectory
from crossval.families.base import SweepPart
from crossval.studies.sweep import summary
from tests.test_checks_unit import BASE_Q, BASE_QD, BIG, EXACT, T5, traj, weight

#: x (column 3) advances 0.25 per sample, y (column 4) stays: the path over k samples is 0.25 (k-1).
ROLLING_Q = np.tile(BASE_Q, (5, 1))
ROLLING_Q[:, 3] += 0.25 * np.arange(5)


def test_the_dictionary_carries_the_relative_criterion():
    """A contact path error of 0.5 over a reference path of 8: relative 1/16, of the path."""
    r = make_result("trajectory", "contact_path", "mujoco", "w", 0.5,
                    details={"reference_path_length": 8.0, "distances": {"path": 0.5}})
    rel = r.as_dict()["relative"]
    assert rel["value"] == 0.0625
    assert rel["of"] == "path error / the reference's path length over the checked window"


def test_the_references_energy_check_carries_its_scales():
    """The reference against itself over the whole horizon: a path of 4 x 0.25, and the initial
    kinetic energy plus the largest |W| (3.0 at the last sample)."""
    work = np.array([0.0, 1.0, -2.0, 0.5, 3.0])
    ref = traj("lagrangian", q=ROLLING_Q, work=work, params=BIG)
    drift = check_reference_energy(ref, BIG)[0]
    assert drift.quantity == "energy_drift"
    assert drift.details["reference_path_length"] == 1.0
    K0 = lagrangian.kinetic_energy(BASE_Q, BASE_QD, BIG)
    assert drift.details["motion_energy"] == K0 + 3.0


def test_the_scales_are_over_the_samples_before_lift_off():
    """The reference lifts off at its first N < 0 (sample 3, t = 0.75 s): an exact model is
    compared over samples 0-2, so the path scale is 2 x 0.25 and the largest |W| is 2.0 (the 3.0
    of sample 4 is after the window)."""
    normal = np.array([1.0, 1.0, 1.0, -1.0, -1.0]) * weight(BIG)
    work = np.array([0.0, 1.0, -2.0, 0.5, 3.0])
    ref = traj("lagrangian", q=ROLLING_Q, work=work, normal=normal, params=BIG)
    eng = traj("pinocchio", q=ROLLING_Q, work=work, normal=normal, params=BIG)
    checks = check_trajectory(eng, ref, EXACT, BIG)
    assert checks and all(c.details.get("horizon") == T5[2] for c in checks
                          if "horizon" in c.details)
    scaled = [c for c in checks if "reference_path_length" in c.details]
    assert scaled
    K0 = lagrangian.kinetic_energy(BASE_Q, BASE_QD, BIG)
    for c in scaled:
        assert c.details["reference_path_length"] == 0.5, c.quantity
        assert c.details["motion_energy"] == K0 + 2.0, c.quantity


def test_a_row_no_family_owns_belongs_to_a_default_part(monkeypatch):
    """With no registered default family (every part has an option, none owns the row), the
    row's part is a plain SweepPart: the summary still reads its fields."""

    class Named(SweepPart):
        option = "named"

        def owns(self, item) -> bool:
            return False

    monkeypatch.setattr(summary, "sweep_parts", lambda: (Named(),))
    part = summary.part_of({"case": "x"})
    assert isinstance(part, SweepPart) and part.option is None


def test_the_worst_quantity_is_the_first_of_equal_ratios():
    """a: 0.5 / 1 and b: 1 / 2 are both half their bound: the first, a, is the worst."""
    row = {"bound_a": 1.0, "a": 0.5, "bound_b": 2.0, "b": 1.0}
    assert summary.worst_quantity(row) == "a"
    assert summary.worst_quantity({**row, "b": 1.5}) == "b"
