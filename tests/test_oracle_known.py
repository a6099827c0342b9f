"""The oracle's known-answer checks (crossval.families.known.oracle): a user's implementation
held to the closed forms through its optional simulate_locked."""

import math

import numpy as np
import pytest

from crossval import lagrangian
from crossval.families.known.oracle import KNOWN_CHECKS
from crossval.foundations.params import PAPER
from crossval.oracle import check, run_check
from crossval.oracle.adapters import EngineImplementation, LagrangianImplementation
from crossval.oracle.checks import check_names


class _NoLocked:
    name = "no_locked"

    def mass_matrix(self, q):
        return lagrangian.mass_matrix(q, PAPER)

    def bias(self, q, qd):
        return lagrangian.coriolis(q, qd, PAPER) + lagrangian.gravity(q, PAPER)

    def gravity(self, q):
        return lagrangian.gravity(q, PAPER)


class _WrongG(LagrangianImplementation):
    """A port that took g = 9.8: its matrices at g = 9.81 are fine, its locked runs are not."""

    def simulate_locked(self, q0, qd0, t, gravity=None):
        g = np.array([0.0, 0.0, -9.8]) if gravity is None else np.asarray(gravity) * 9.8 / 9.81
        return super().simulate_locked(q0, qd0, t, g)


class _BadShape(LagrangianImplementation):
    def simulate_locked(self, q0, qd0, t, gravity=None):
        return super().simulate_locked(q0, qd0, t, gravity)[:, :9]


def test_known_checks_are_listed_with_the_others():
    names = check_names()
    assert [n for n in names if n.startswith("known:")] == list(KNOWN_CHECKS)
    assert "known:rocking_1" in KNOWN_CHECKS and "known:sliding" in KNOWN_CHECKS
    assert not any(n.startswith("known:") for n in check_names(known=False))


@pytest.mark.parametrize("name", ["known:straight_line", "known:slope", "known:routh",
                                  "known:rocking_1"])
def test_lagrangian_implementation_passes_at_exact(name):
    c = run_check(LagrangianImplementation(), name)
    assert c.status == "pass", c.message
    assert c.value <= 1e-11 and c.details["grade"] == "exact"
    assert c.details["expected"] and c.details["measured"]


def test_sliding_is_skipped_for_an_exact_model():
    c = run_check(LagrangianImplementation(), "known:sliding")
    assert c.status == "skip" and "contact models only" in c.note


def test_implementation_without_simulate_locked_skips_never_passes():
    rep = check(_NoLocked(), quick=True, scenarios=[])
    known = [c for c in rep.checks if c.name.startswith("known:")]
    assert len(known) == len(KNOWN_CHECKS)
    assert all(c.status == "skip" and "simulate_locked" in c.note for c in known)


def test_wrong_g_fails_the_slope_with_a_grade():
    c = run_check(_WrongG(), "known:slope")
    assert c.status == "fail"
    # a / g: relative error 0.01 / 9.81 = 1.0e-3: not exact, graded qualitative
    assert c.value == pytest.approx(0.01 / 9.81, rel=1e-6)
    assert c.details["grade"] == "qualitative"
    assert run_check(_WrongG(), "known:slope", tier="qualitative").status == "pass"


def test_wrong_shape_fails_with_a_one_line_note():
    c = run_check(_BadShape(), "known:straight_line")
    assert c.status == "fail" and math.isinf(c.value)
    assert "shape" in c.note and "\n" not in c.note


def test_contact_engines_run_the_sliding_case_and_are_graded():
    drake = EngineImplementation("drake")
    assert drake.kind == "contact" and drake.friction > 0
    c = run_check(drake, "known:sliding", tier="tight_contact")
    assert c.status == "pass" and c.details["grade"] == "tight_contact", c.message
    assert c.details["measured"]["t_roll"] == pytest.approx(0.02, rel=1e-4)
    # MuJoCo's soft friction rolls 17.7 % late: no tier holds it
    c = run_check(EngineImplementation("mujoco"), "known:sliding", tier="qualitative")
    assert c.status == "fail" and c.details["grade"] == "none", c.message
    assert c.details["measured"]["t_roll"] == pytest.approx(0.0235, rel=1e-2)


# -- every field of a known check (fast: the Lagrangian on the cheap cases) ------------------------
class _NaNAt(LagrangianImplementation):
    def simulate_locked(self, q0, qd0, t, gravity=None):
        out = super().simulate_locked(q0, qd0, t, gravity)
        out[7, 4] = np.nan
        return out


class _Contact(LagrangianImplementation):
    kind, friction = "contact", 10.0


def test_a_passing_known_check_in_full():
    from crossval.known import cases

    c = run_check(LagrangianImplementation(), "known:slope")
    s = cases.setup("slope", PAPER, "exact")
    assert (c.name, c.status, c.tolerance, c.tolerance_name) == (
        "known:slope", "pass", 1e-7, "oracle_tier_exact")
    assert c.quantity == "relative error to the formula" and c.where == "slope, 0-1 s"
    assert c.note == f"{s.formula}; grade exact" and 0 < c.seconds < 60
    assert c.details["formula"] == s.formula and c.details["expected"] == s.expected
    assert c.details["measured"]["acceleration"] == pytest.approx(s.expected["acceleration"])
    assert run_check(LagrangianImplementation(), "known:slope", tier="contact").tolerance == 1e-3


def test_quick_runs_the_quick_cases_and_skips_the_others():
    impl = LagrangianImplementation()
    assert run_check(impl, "known:straight_line", quick=True).status == "pass"
    c = run_check(impl, "known:routh", quick=True)
    assert c.status == "skip" and c.note == "not run with quick (the full check runs it)"
    assert math.isnan(c.value)


def test_skips_name_their_reason():
    c = run_check(_NoLocked(), "known:slope")
    assert c.name == "known:slope" and c.note == "the implementation has no simulate_locked()"
    c = run_check(LagrangianImplementation(), "known:sliding")
    assert c.name == "known:sliding" and c.status == "skip"
    assert c.note.startswith("applies to contact models only (known:sliding of an exact model")


def test_a_contact_kind_gets_the_sliding_case():
    c = run_check(_Contact(), "known:sliding", tier="qualitative")
    # an exact model thrown with slip: the Lagrangian projects the throw onto rolling at once,
    # so the slip is zero from the start and there is no sliding phase to measure
    assert c.status == "fail" and math.isinf(c.value) and c.details["grade"] == "none"


def test_nan_output_fails_naming_the_time():
    c = run_check(_NaNAt(), "known:slope")
    assert c.status == "fail" and math.isinf(c.value) and c.tolerance == 1e-7
    assert c.tolerance_name == "oracle_tier_exact" and c.quantity == "simulate_locked"
    assert c.where == "slope, 0-1 s"
    assert c.note == "simulate_locked raised ValueError: simulate_locked returned NaN or infinity at t = 0.07 s"


def test_slip_column_is_the_rolling_residual():
    from crossval.families.known.oracle import _slip

    q = np.zeros((2, 9))
    q[:, 1] = math.pi / 2
    qd = np.zeros((2, 9))
    qd[:, 2] = -1.0  # psi_dot at the paper pose: world spin +1 about y, rolls toward +x
    qd[0, 3] = 1.0   # rolling: no slip
    qd[1, 3] = 1.5   # 0.5 R/s of slip along x
    qd[1, 4] = 0.2   # and 0.2 along y
    assert _slip(q, qd, 1.0) == pytest.approx([0.0, math.hypot(0.5, 0.2)], abs=1e-15)
    assert _slip(q, qd, 2.0)[0] == pytest.approx(1.0, abs=1e-15)  # R scales the rolling speed
