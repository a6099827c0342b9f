"""Unit tests of crossval/grading/tiers.py, function by function: tier horizons at their
boundaries, the finite-difference rates (edge order, unwrapping), the slip and lift-off profiles,
compact series, the profile's fields and the JSON of checks and reports. Every expected value
is worked out here by hand or by a second, simple implementation (never by the function under
test); no engine is run, and the only simulations are 0.2-s Lagrangian references."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval.foundations.params import PAPER, PROTOTYPE
from crossval.grading import reference as ref
from crossval.grading import tiers as grading
from crossval.oracle import checks

POSE = [0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # A(q) = [[0,0,R,1,0..],[0,R,0,0,1..]]
BOUNDS = {"exact": 1e-7, "tight_contact": 1e-5, "contact": 1e-3, "qualitative": 1e-1}


def _horizon(b, held, left):
    return {"bound": b, "held_until_s": held, "left_at_s": left, "whole_horizon": left is None}


# -- tiers --------------------------------------------------------------------------------------
def test_tier_bounds_are_the_table_entries():
    assert grading.tier_bounds() == BOUNDS
    assert list(grading.tier_bounds()) == list(grading.TIERS)


def test_tier_horizons_at_the_bounds():
    """t starts at 0.25 s (not 0) so that "held until the sample before" is visible at k = 1."""
    t = [0.25, 0.5, 0.75, 1.0]
    err = [1e-7, 2e-7, 1e-5, 1e-1]  # equal to a bound holds it
    assert grading.tier_horizons(t, err) == {
        "exact": _horizon(1e-7, 0.25, 0.5),  # first above at k = 1: held until t[0]
        "tight_contact": _horizon(1e-5, 0.75, 1.0),
        "contact": _horizon(1e-3, 0.75, 1.0),
        "qualitative": _horizon(1e-1, 1.0, None),  # whole horizon: held until t[-1]
    }
    # above at the first sample: held until 0 (not t[0]), left at t[0]
    h = grading.tier_horizons(t, [0.5, 0.0, 0.0, 0.0])
    assert h == {n: _horizon(b, 0.0, 0.25) for n, b in BOUNDS.items()}
    # NaN and infinity never hold
    for bad in (math.nan, math.inf, -math.inf):
        h = grading.tier_horizons(t, [0.0, 0.0, bad, 0.0])
        assert h == {n: _horizon(b, 0.5, 0.75) for n, b in BOUNDS.items()}
    # integer times are reported as floats
    h = grading.tier_horizons(np.array([0, 1, 2]), np.zeros(3))
    assert h["exact"] == _horizon(1e-7, 2.0, None) and type(h["exact"]["held_until_s"]) is float


def test_tier_horizons_compare_in_double():
    """A float32 error of 1e-7 is 1.0000000116860974e-07 as a double: above the exact bound
    (a comparison in single precision would round the bound to the same float and hold it)."""
    e = np.array([np.float32(1e-7), np.float32(0.0)])
    assert float(e[0]) > 1e-7
    h = grading.tier_horizons([0.0, 0.01], e)
    assert h["exact"] == _horizon(1e-7, 0.0, 0.0)
    assert h["tight_contact"] == _horizon(1e-5, 0.01, None)


# -- finite differences -------------------------------------------------------------------------
def _fd2(t, Q):
    """Second-order differences on a non-uniform grid (textbook three-point formulas)."""
    t = np.asarray(t, dtype=float)
    Q = np.asarray(Q, dtype=float)
    n = len(t)
    out = np.empty_like(Q)
    for i in range(1, n - 1):
        h1, h2 = t[i] - t[i - 1], t[i + 1] - t[i]
        out[i] = (-h2 / (h1 * (h1 + h2)) * Q[i - 1] + (h2 - h1) / (h1 * h2) * Q[i]
                  + h1 / (h2 * (h1 + h2)) * Q[i + 1])
    h1, h2 = t[1] - t[0], t[2] - t[1]
    out[0] = (-(2 * h1 + h2) / (h1 * (h1 + h2)) * Q[0] + (h1 + h2) / (h1 * h2) * Q[1]
              - h1 / (h2 * (h1 + h2)) * Q[2])
    h1, h2 = t[-2] - t[-3], t[-1] - t[-2]
    out[-1] = (h2 / (h1 * (h1 + h2)) * Q[-3] - (h1 + h2) / (h1 * h2) * Q[-2]
               + (2 * h2 + h1) / (h2 * (h1 + h2)) * Q[-1])
    return out


def _quadratic(t):
    """q_j(t) = b_j t + c_j t^2 (small, so no angle wraps) and its exact derivative."""
    t = np.asarray(t, dtype=float)[:, None]
    b = np.linspace(-0.4, 0.4, 9)
    c = np.linspace(0.3, -0.2, 9)
    return b * t + c * t**2, b + 2 * c * t


@pytest.mark.parametrize("t", [[0.0, 0.1, 0.25, 0.3, 0.5], [0.0, 0.2, 0.5]])
def test_finite_differences_are_second_order_at_the_edges_too(t):
    """Exact for a quadratic on a non-uniform grid, edges included (edge order 2), from 3
    samples on."""
    Q, QD = _quadratic(t)
    np.testing.assert_allclose(grading.finite_difference_rates(t, Q), QD, rtol=0, atol=1e-12)
    np.testing.assert_allclose(grading.finite_difference_rates(t, Q), _fd2(t, Q), rtol=0,
                               atol=1e-12)


def test_finite_differences_of_two_samples():
    t = [0.0, 0.5]
    Q = np.array([np.arange(9.0) * 0.1, np.arange(9.0) * 0.1 + np.linspace(0.05, 0.45, 9)])
    expected = np.tile(np.linspace(0.05, 0.45, 9) / 0.5, (2, 1))
    got = grading.finite_difference_rates(t, Q)
    assert got.shape == (2, 9)
    np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-15)


def test_finite_differences_unwrap_angles_along_time_only():
    """phi = 3.0 + t (rad) wrapped to (-pi, pi]: rate 1 after unwrapping; x (R, not an
    angle) jumps by 6 per sample: rate 60, not unwrapped; theta = -1 and psi = 2.5 are
    constant although neighbouring columns differ by more than pi (no unwrapping across
    columns)."""
    t = np.arange(4) / 10
    phi = np.angle(np.exp(1j * (3.0 + t)))
    assert phi[2] < 0  # wrapped
    Q = np.zeros((4, 9))
    Q[:, 0] = phi
    Q[:, 1] = -1.0
    Q[:, 2] = 2.5
    Q[:, 3] = 60 * t
    Q[:, 8] = -3.0
    expected = np.zeros((4, 9))
    expected[:, 0] = 1.0
    expected[:, 3] = 60.0
    np.testing.assert_allclose(grading.finite_difference_rates(t, Q), expected, rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(grading.finite_difference_rates(t[:2], Q[:2]), expected[:2],
                               rtol=0, atol=1e-12)


def test_finite_differences_of_integer_input_are_in_floating_point():
    """Integer q: the unwrapped angles are not truncated back to integers. phi = 0, 4, 8, 12
    unwraps to 4 k - 2 pi k: rate (4 - 2 pi) / 0.1; x = 0, 4, 8, 12 stays: rate 40."""
    t = np.arange(4) / 10
    Q = np.zeros((4, 9), dtype=int)
    Q[:, 0] = [0, 4, 8, 12]
    Q[:, 3] = [0, 4, 8, 12]
    got = grading.finite_difference_rates(t, Q)
    assert got[:, 0] == pytest.approx([(4 - 2 * math.pi) / 0.1] * 4, rel=1e-12)
    assert got[:, 3] == pytest.approx([40.0] * 4, rel=1e-12)


@pytest.mark.parametrize("n", [2, 3])
def test_finite_differences_use_double_spacing_for_float32_times(n):
    """Times given in float32 are differenced in double (their exact values as doubles)."""
    t32 = np.float32([0.1, 0.37, 0.81])[:n]
    t64 = t32.astype(float)
    Q = np.zeros((n, 9))
    Q[:, 0] = [0.3, 1.7, -0.2][:n]
    Q[:, 4] = [0.0, 2.0, 3.0][:n]
    expected = _fd2(t64, Q) if n == 3 else np.tile((Q[1] - Q[0]) / (t64[1] - t64[0]), (2, 1))
    np.testing.assert_allclose(grading.finite_difference_rates(t32, Q), expected, rtol=1e-13,
                               atol=1e-13)


# -- slip ----------------------------------------------------------------------------------------
def _pose_rows(n):
    return np.tile(POSE, (n, 1))


def _qd(xd=0.0, yd=0.0, thd=0.0, psd=0.0, phd=0.0):
    return [phd, thd, psd, xd, yd, 0.0, 0.0, 0.0, 0.0]


def _slip_rates_case():
    """At the pose A qd = (xd + R psi_d, yd + R theta_d) (R = 1): slips 0, 0.3, 0.5, 0 (the
    largest at the third sample, 0.25 s); rolling speeds 0.5, 0.3, 0.6, 0.8."""
    t = [0.0, 0.1, 0.25, 0.4]
    QD = np.array([_qd(0.3, 0.4, -0.4, -0.3), _qd(0.3), _qd(0.0, 0.6, -0.3, 0.4),
                   _qd(0.48, 0.64, -0.64, -0.48)])
    return t, _pose_rows(4), QD


def test_slip_profile_with_rates_given():
    t, Q, QD = _slip_rates_case()
    s = grading.slip_profile(t, Q, QD, None)
    assert set(s) == {"qd_source", "max_speed", "at_s", "rolling_speed", "relative",
                      "reference_speed"}
    assert s["qd_source"] == "rates given" and s["at_s"] == 0.25 and s["reference_speed"] == 0.0
    assert s["max_speed"] == pytest.approx(0.5, rel=1e-12)
    assert s["rolling_speed"] == pytest.approx(0.8, rel=1e-12)  # < 1 R/s: still relative
    assert s["relative"] == pytest.approx(0.625, rel=1e-12)
    assert grading.slip_speeds(Q, QD) == pytest.approx([0.0, 0.3, 0.5, 0.0], abs=1e-12)


def test_slip_uses_the_robot_radius():
    """The prototype (R = 0.165): A qd = (xd + R psi_d, yd + R theta_d)."""
    t, Q, QD = _slip_rates_case()
    R = PROTOTYPE.R
    by_hand = [math.hypot(r[3] + R * r[2], r[4] + R * r[1]) for r in QD]
    assert grading.slip_speeds(Q, QD, PROTOTYPE) == pytest.approx(by_hand, rel=1e-12)
    s = grading.slip_profile(t, Q, QD, None, PROTOTYPE)
    k = int(np.argmax(by_hand))
    assert s["max_speed"] == pytest.approx(by_hand[k], rel=1e-12) and s["at_s"] == t[k]


def test_slip_relative_without_rolling():
    t = [0.0, 0.1]
    Q = _pose_rows(2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        still = grading.slip_profile(t, Q, np.zeros((2, 9)), None)
        spin = grading.slip_profile(t, Q, np.array([_qd(), _qd(psd=0.5)]), None)
    assert (still["max_speed"], still["rolling_speed"], still["relative"]) == (0.0, 0.0, 0.0)
    assert spin["rolling_speed"] == 0.0 and spin["relative"] == math.inf
    assert spin["max_speed"] == pytest.approx(0.5, rel=1e-12) and spin["at_s"] == 0.1


def test_slip_of_non_finite_or_huge_rates_is_infinite_without_warnings():
    """NaN rates, an infinite psi_d (0 * inf in A qd) and 1e200 rates (overflow of |A qd|):
    infinite slip, the first such sample, and no floating-point warnings."""
    t = [0.0, 0.1, 0.2, 0.3]
    Q = _pose_rows(4)
    QD = np.array([_qd(0.5), _qd(psd=math.nan), _qd(psd=math.inf), [1e200] * 9])
    QD[3, 3:5] = 0.0  # rolling stays finite
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s = grading.slip_profile(t, Q, QD, None)
        for row in (1, 2, 3):
            s1 = grading.slip_profile(t[:1] + t[row:row + 1], Q[:2], QD[[0, row]], None)
            assert s1["max_speed"] == math.inf and s1["at_s"] == t[row], row
    assert s["max_speed"] == math.inf and s["at_s"] == 0.1 and s["relative"] == math.inf
    assert s["rolling_speed"] == 0.5


def _smooth(t):
    t = np.asarray(t, dtype=float)
    Q = np.zeros((len(t), 9))
    Q[:, 0] = 0.1 * t
    Q[:, 1] = math.pi / 2 - 0.3 * t**2
    Q[:, 2] = -0.7 * t + 0.2 * t**2
    Q[:, 3] = 0.7 * t - 0.1 * t**3
    Q[:, 4] = 0.3 * t**2
    Q[:, 5:] = 0.5 * t[:, None]
    return Q


@pytest.mark.parametrize("params", [PAPER, PROTOTYPE])
def test_slip_from_finite_differences_and_its_reference_floor(params):
    t = np.array([0.0, 0.1, 0.25, 0.3, 0.5])
    Qref = _smooth(t)
    Q = Qref.copy()
    Q[:, 3] += 0.05 * t**2
    QD = _fd2(t, Q)
    speeds = [float(np.linalg.norm(L.constraint_matrix(q, params) @ qd)) for q, qd in zip(Q, QD)]
    floor = max(float(np.linalg.norm(L.constraint_matrix(q, params) @ qd))
                for q, qd in zip(Qref, _fd2(t, Qref)))
    k = int(np.argmax(speeds))
    rolling = max(math.hypot(r[3], r[4]) for r in QD)
    s = grading.slip_profile(t, Q, None, Qref, params)
    assert set(s) == {"qd_source", "max_speed", "at_s", "rolling_speed", "relative",
                      "reference_speed", "reference_fd_speed"}
    assert s["qd_source"] == "finite differences of q" and s["reference_speed"] == 0.0
    assert s["max_speed"] == pytest.approx(speeds[k], rel=1e-10) and s["at_s"] == t[k]
    assert s["rolling_speed"] == pytest.approx(rolling, rel=1e-10)
    assert s["relative"] == pytest.approx(speeds[k] / rolling, rel=1e-10)
    assert s["reference_fd_speed"] == pytest.approx(floor, rel=1e-10) and floor > 1e-3


# -- lift-off -------------------------------------------------------------------------------------
def test_lift_off_from_the_reference_only():
    assert grading.lift_off_profile(0.43, 0.42) == {
        "reference_s": 0.43, "source": "reference", "submission_s": None, "difference_s": None,
        "note": "no normal_force or height column: the reference's lift-off time only; the "
                "check horizon (0-0.42 s) ends before it, where the reference's normal force "
                "falls below 0.1 weight"}
    lo = grading.lift_off_profile(None, 5.0, {"t": [0.0, 1.0], "other": [1.0, 2.0]})
    assert lo == {"reference_s": None, "source": "reference", "submission_s": None,
                  "difference_s": None,
                  "note": "no normal_force or height column: the reference's lift-off time "
                          "only; the reference stays on the ground over its horizon"}
    # a column without times is not used
    assert grading.lift_off_profile(np.float64(0.5), 1.0, {"normal_force": [-1.0]})["source"] \
        == "reference"


def test_lift_off_from_the_normal_force_column():
    cols = {"t": [0.0, 0.01, 0.02, 0.03, 0.04], "normal_force": [1.0, 0.5, 0.0, -1e-9, -1.0]}
    lo = grading.lift_off_profile(0.05, 0.04, cols)
    assert set(lo) == {"reference_s", "source", "submission_s", "difference_s", "rule"}
    assert (lo["reference_s"], lo["source"], lo["submission_s"]) == (0.05, "normal_force column",
                                                                     0.02)
    assert lo["difference_s"] == 0.02 - 0.05 and lo["rule"] == "first N < 0, or N = 0 after contact"
    # a one-sided contact's force clamped at 0 (a library's LCP contact): its first zero
    clamped = {"t": cols["t"], "normal_force": [1.0, 0.5, 0.0, 0.0, 0.0], "height": [2.0] * 5}
    assert grading.lift_off_profile(0.05, 0.04, clamped) == {
        "reference_s": 0.05, "source": "normal_force column", "submission_s": 0.02,
        "difference_s": 0.02 - 0.05, "rule": "first N < 0, or N = 0 after contact"}
    # the normal force column wins over a height column; always positive: no lift-off
    both = {"t": cols["t"], "normal_force": [1.0, 0.5, 0.1, 0.1, 2.0], "height": [2.0] * 5}
    assert grading.lift_off_profile(0.05, 0.04, both)["submission_s"] is None
    # a column without contact in it (written as 0) says nothing: the height is read instead
    zero = {"t": cols["t"], "normal_force": [0.0] * 5, "height": [1.0, 1.0, 1.0, 1.1, 1.2]}
    lo = grading.lift_off_profile(0.05, 0.04, zero)
    assert (lo["source"], lo["submission_s"]) == ("height column", 0.03)
    assert lo["ignored"] == "normal_force column: nothing but zeros (no contact in it)"
    lo = grading.lift_off_profile(0.05, 0.04, {"t": cols["t"], "normal_force": [0.0] * 5})
    assert lo["source"] == "reference" and lo["note"].startswith(
        "no normal_force column with contact in it (only zeros) and no height column: ")
    # a submission lift-off but none in the reference: no difference
    lo = grading.lift_off_profile(None, 0.04, cols)
    assert (lo["submission_s"], lo["difference_s"]) == (0.02, None)


def test_lift_off_from_the_height_column():
    at = PAPER.R * (1.0 + 1e-5)  # exactly at the threshold: still on the ground
    cols = {"t": [0.0, 0.1, 0.2, 0.3], "height": [1.0, at, 1.00002, 1.0]}
    lo = grading.lift_off_profile(0.25, 0.3, cols)
    assert lo == {"reference_s": 0.25, "source": "height column", "submission_s": 0.2,
                  "difference_s": 0.2 - 0.25, "rule": "first height > R (1 + 1e-05)"}
    # float32 heights compared in double: float32(1.00001) = 1.0000100135803223 > 1.00001
    h32 = np.float32([1.0, 1.00001])
    assert float(h32[1]) > at
    assert grading.lift_off_profile(0.25, 0.3, {"t": [0.0, 0.1], "height": h32}
                                    )["submission_s"] == 0.1
    # the robot's own radius: 0.165 m * (1 + 2e-5) is above the prototype's threshold
    R = PROTOTYPE.R
    proto = {"t": [0.0, 0.1], "height": [R, R * 1.00002]}
    assert grading.lift_off_profile(None, 0.1, proto, PROTOTYPE)["submission_s"] == 0.1
    assert grading.lift_off_profile(None, 0.1, proto)["submission_s"] is None


# -- series ----------------------------------------------------------------------------------------
def test_compact_series_bins_by_hand():
    """7 samples in 3 bins: edges round(0, 7/3, 14/3, 7) = 0, 2, 5, 7."""
    t = np.arange(7) / 10
    v = np.array([1.0, 5.0, 2.0, math.nan, 3.0, -1.0, -2.0])
    w = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 9.0])
    s = grading.compact_series(t, {"a": v, "b": w}, max_points=3)
    assert s == {"t": [0.1, 0.4, 0.6], "a": [5.0, None, -1.0], "b": [0.0, 0.0, 9.0]}
    # fewer samples than points: every sample is its own bin
    s = grading.compact_series(t[:3], {"a": v[:3]})
    assert s == {"t": [0.0, 0.1, 0.2], "a": [1.0, 5.0, 2.0]}
    # the default is SERIES_POINTS = 500 bins
    n = 1001
    s = grading.compact_series(np.arange(n) / 100, {"a": np.arange(n, dtype=float)})
    assert len(s["t"]) == len(s["a"]) == 500 and s["t"][-1] == 10.0 and s["a"][-1] == 1000.0


# -- the profile --------------------------------------------------------------------------------------
T4 = [0.0, 0.1, 0.2, 0.3]
ERRORS = {"path": [1e-8, 1e-5, 2e-4, 1e-3], "orientation": [0.0, 5e-6, 1e-4, 2e-4],
          "pendulum": [5e-9, 0.0, 0.0, 1e-3]}
ERRORS["per_sample"] = [max(v) for v in zip(*ERRORS.values())]  # 1e-8, 1e-5, 2e-4, 1e-3
TIERS4 = {"exact": _horizon(1e-7, 0.0, 0.1), "tight_contact": _horizon(1e-5, 0.1, 0.2),
          "contact": _horizon(1e-3, 0.3, None), "qualitative": _horizon(1e-1, 0.3, None)}
GRADED = "max of path, orientation and pendulum per sample (rates reported only)"
NOTE_NONE = ("no normal_force or height column: the reference's lift-off time only; the "
             "reference stays on the ground over its horizon")


def test_profile_fields_by_hand():
    QDref = np.full((4, 9), 0.25)
    QD = np.zeros((4, 9))
    QD[:, 0] = [0.25, 0.75, 0.25, -0.25]  # |QD - QDref| row max: 0.25, 0.5, 0.25, 0.5
    p = grading.profile(T4, ERRORS, tier="tight_contact", QD=QD, QDref=QDref)
    assert p == {
        "tiers": TIERS4, "grade": "contact", "tier": "tight_contact", "bound": 1e-5,
        "horizon_s": 0.3, "n_samples": 4,
        "first_divergence_s": 0.2,  # 1e-5 at 0.1 s is equal to the bound: held
        "groups": {"path": 1e-3, "orientation": 2e-4, "pendulum": 1e-3, "rates": 0.5},
        "graded": GRADED,
        "lift_off": {"reference_s": None, "source": "reference", "submission_s": None,
                     "difference_s": None, "note": NOTE_NONE},
        "series": {"t": T4, "state": ERRORS["per_sample"], "path": ERRORS["path"],
                   "orientation": ERRORS["orientation"], "pendulum": ERRORS["pendulum"],
                   "rates": [0.25, 0.5, 0.25, 0.5]},
    }
    # at the contact tier the last sample (1e-3) is equal to the bound: no divergence
    c = grading.profile(T4, ERRORS, tier="contact")
    assert (c["tier"], c["bound"], c["first_divergence_s"]) == ("contact", 1e-3, None)
    assert c["tiers"] == TIERS4 and set(c["groups"]) == {"path", "orientation", "pendulum"}
    d = grading.profile(T4, ERRORS)  # the default tier
    assert (d["tier"], d["bound"], d["first_divergence_s"]) == ("exact", 1e-7, 0.1)


def test_profile_rates_only_with_both_rates():
    QD = np.zeros((4, 9))
    for kw in ({"QD": QD}, {"QDref": QD}, {}):
        p = grading.profile(T4, ERRORS, **kw)
        assert set(p["groups"]) == {"path", "orientation", "pendulum"}, kw
        assert set(p["series"]) == {"t", "state", "path", "orientation", "pendulum"}, kw
        assert "slip" not in p


def test_profile_non_finite_errors():
    errors = {k: list(v) for k, v in ERRORS.items()}
    errors["pendulum"][2] = math.nan
    errors["per_sample"][2] = math.nan
    p = grading.profile(T4, errors, tier="qualitative")
    assert p["groups"]["pendulum"] is None and p["first_divergence_s"] == 0.2
    assert p["series"]["state"] == [1e-8, 1e-5, None, 1e-3] and p["grade"] == "none"


def test_profile_slip_and_lift_off_of_the_robot():
    """Slip from the given rates (float32 rates: the rolling speed in double) and lift-off from
    a height column, both with the prototype's radius."""
    Q = _pose_rows(4)
    QD = np.array([_qd(0.1, 0.2), _qd(0.1, 0.2, psd=1.0), _qd(), _qd()], dtype=np.float32)
    R = PROTOTYPE.R
    cols = {"t": T4, "height": [R, R, R * 1.00002, R * 1.00002]}
    p = grading.profile(T4, ERRORS, Q=Q, QD=QD, Qref=Q, lift_off_reference_s=0.43,
                        lift_off_columns=cols, params=PROTOTYPE)
    s = p["slip"]
    rolling = math.hypot(float(QD[0, 3]), float(QD[0, 4]))
    slip1 = math.hypot(float(QD[1, 3]) + R * 1.0, float(QD[1, 4]))
    assert set(s) == {"qd_source", "max_speed", "at_s", "rolling_speed", "relative",
                      "reference_speed"}
    assert s["qd_source"] == "rates given" and s["at_s"] == 0.1
    assert s["rolling_speed"] == pytest.approx(rolling, rel=1e-13)
    assert s["max_speed"] == pytest.approx(slip1, rel=1e-12)
    assert p["lift_off"] == {"reference_s": 0.43, "source": "height column", "submission_s": 0.2,
                             "difference_s": 0.2 - 0.43, "rule": "first height > R (1 + 1e-05)"}
    assert "rates" not in p["groups"]  # QD given, QDref not: no rates
    # Q without a reference q: no slip; a reference q without Q: no slip either
    assert "slip" not in grading.profile(T4, ERRORS, Q=Q, QD=QD)
    assert "slip" not in grading.profile(T4, ERRORS, QD=QD, Qref=Q)


def test_profile_slip_of_a_non_finite_submission_is_an_error_line():
    digits = 1.2345678901234567
    Q = np.full((4, 9), digits)
    Q[:, 1] = math.pi / 2
    Q[2, 0] = math.nan
    with pytest.raises(Exception) as caught:  # the constraint matrix refuses NaN q
        L.constraint_matrix(Q[2])
    msg = f"{type(caught.value).__name__}: {caught.value}"
    assert len(msg) > 200 and msg.startswith("ParameterError: ")
    p = grading.profile(T4, ERRORS, Q=Q, Qref=np.zeros((4, 9)))
    assert p["slip"] == {"error": msg[:200]}


def test_profile_params_reach_the_slip():
    """The profile's params reach slip_profile: a spin psi_d = 1 slips by R."""
    Q = _pose_rows(4)
    QD = np.array([_qd(psd=1.0)] * 4)
    assert grading.profile(T4, ERRORS, Q=Q, QD=QD, Qref=Q, params=PROTOTYPE
                           )["slip"]["max_speed"] == pytest.approx(PROTOTYPE.R, rel=1e-12)


# -- the reference at given times -----------------------------------------------------------------
def test_reference_at_is_the_cached_reference_on_its_grid():
    """Integrated to t[-1] exactly (t_end), so bit-identical to the 0.2-s reference; and of the
    robot given."""
    t = ref.grid(21)
    got = grading.reference_at("free_slow", t)
    want = ref.reference_trajectory("free_slow", 0.2)
    assert np.array_equal(got.t, want.t) and np.array_equal(got.q, want.q)
    assert np.array_equal(got.qd, want.qd)
    proto = grading.reference_at("free_slow", list(t), PROTOTYPE)
    want_p = ref.reference_trajectory("free_slow", 0.2, params=PROTOTYPE)
    np.testing.assert_allclose(proto.q, want_p.q, rtol=0, atol=1e-12)
    assert np.max(np.abs(proto.q - want.q)) > 1e-3


# -- JSON -------------------------------------------------------------------------------------------
def test_finite_and_plain():
    f = grading._finite
    assert f(2.5) == 2.5 and f(math.nan) is None and f(math.inf) is None and f(-math.inf) is None
    assert f(3) == 3 and type(f(3)) is int and f("x") == "x" and f(None) is None
    # the JSON of checks follows the project's one policy (crossval.foundations.jsonio):
    # non-finite numbers as their names, never null
    p = grading.jsonable({1: np.array([[1.0, np.nan], [np.inf, 2.0]]),
                          "t": (np.int64(3), np.bool_(True), np.bool_(False), np.float32(0.5)),
                          "n": [np.float64(-np.inf), {"k": np.array([np.True_])}], "s": "v",
                          "none": None})
    assert p == {"1": [[1.0, "nan"], ["inf", 2.0]], "t": [3, True, False, 0.5],
                 "n": ["-inf", {"k": [True]}], "s": "v", "none": None}
    assert p["t"][1] is True and p["t"][2] is False and type(p["t"][0]) is int
    assert p["n"][1]["k"][0] is True
    json.dumps(p, allow_nan=False)


def _plain_check(name, status, value="nan", tol="nan", note="", message=None, **extra):
    """The expected dict of a profile-less OracleCheck, by hand."""
    return {"name": name, "status": status, "value": value, "tolerance": tol,
            "tolerance_name": "", "quantity": "", "where": "", "diagnosis": "", "note": note,
            "seconds": 0.0, "details": {}, "message": message, "tier": None, "grade": None,
            "tiers": None, "horizon_s": None, **extra}


def test_check_as_dict_without_a_profile():
    c = checks.OracleCheck("trajectory:x", "skip", note="no file")
    assert grading.check_as_dict(c) == _plain_check("trajectory:x", "skip", note="no file",
                                                    message="SKIP trajectory:x: no file")


def test_check_as_dict_with_a_profile():
    tiers = {"exact": {"bound": 1e-7, "held_until_s": 0.25, "left_at_s": np.float64(0.5),
                       "whole_horizon": np.bool_(False)},
             "tight_contact": {"bound": 1e-5, "held_until_s": 0.5, "left_at_s": 0.75,
                               "whole_horizon": False},
             "contact": {"bound": 1e-3, "held_until_s": 1.5, "left_at_s": None,
                         "whole_horizon": np.bool_(True)},
             "qualitative": {"bound": 1e-1, "held_until_s": 1.5, "left_at_s": None,
                             "whole_horizon": True}}
    prof = {"tier": "contact", "grade": "contact", "tiers": tiers, "horizon_s": np.float64(1.5),
            "series": {"t": np.array([0.0, 1.5]), "state": [np.nan, 1e-4]}}
    c = checks.OracleCheck("trajectory:free_slow", "pass", 5e-4, 1e-3, "oracle_tier_contact",
                           quantity="state", where="t = 0.5 s", seconds=0.25,
                           details={"profile": prof, "n": np.int64(7), "bad": math.inf})
    plain_tiers = {"exact": {"bound": 1e-7, "held_until_s": 0.25, "left_at_s": 0.5,
                             "whole_horizon": False},
                   "tight_contact": {"bound": 1e-5, "held_until_s": 0.5, "left_at_s": 0.75,
                                     "whole_horizon": False},
                   "contact": {"bound": 1e-3, "held_until_s": 1.5, "left_at_s": None,
                               "whole_horizon": True},
                   "qualitative": {"bound": 1e-1, "held_until_s": 1.5, "left_at_s": None,
                                   "whole_horizon": True}}
    d = grading.check_as_dict(c)
    assert d == {
        "name": "trajectory:free_slow", "status": "pass", "value": 5e-4, "tolerance": 1e-3,
        "tolerance_name": "oracle_tier_contact", "quantity": "state", "where": "t = 0.5 s",
        "diagnosis": "", "note": "", "seconds": 0.25,
        "details": {"profile": {"tier": "contact", "grade": "contact", "tiers": plain_tiers,
                                "horizon_s": 1.5,
                                "series": {"t": [0.0, 1.5], "state": ["nan", 1e-4]}},
                    "n": 7, "bad": "inf"},
        "message": ("PASS trajectory:free_slow: state error 0.0005 <= 1e-03 (oracle_tier_contact)"
                    " at t = 0.5 s; grade contact (exact until 0.25 s, tight_contact until 0.5 s,"
                    " contact whole 1.5 s); checked 0-1.5 s"),
        "tier": "contact", "grade": "contact", "tiers": plain_tiers, "horizon_s": 1.5}
    assert type(d["horizon_s"]) is float and d["tiers"]["contact"]["whole_horizon"] is True
    json.dumps(d, allow_nan=False)  # no numpy scalars, no NaN left


def _report(name, statuses, quick=False):
    return checks.Report(name, [checks.OracleCheck(f"c{i}", s, 1.0, 2.0)
                                for i, s in enumerate(statuses)], quick=quick)


def _expected_checks(statuses):
    return [_plain_check(f"c{i}", s, 1.0, 2.0,
                         message=f"{s.upper()} c{i}:  error 1 <= 2e+00 () at " if s != "skip"
                         else f"SKIP c{i}: ") for i, s in enumerate(statuses)]


def test_report_as_dict_counts_and_checks():
    statuses = ["pass", "fail", "skip", "fail", "pass", "pass"]
    d = grading.report_as_dict(_report("impl_a", statuses, quick=True))
    assert d == {"implementation": "impl_a", "quick": True, "passed": False,
                 "counts": {"pass": 3, "fail": 2, "skip": 1},
                 "checks": _expected_checks(statuses)}
    empty = grading.report_as_dict(_report("impl_b", []))
    assert empty == {"implementation": "impl_b", "quick": False, "passed": True,
                     "counts": {"pass": 0, "fail": 0, "skip": 0}, "checks": []}


def test_reports_json_document():
    a = _report("impl_a", ["pass", "skip"])
    b = _report("impl_b", ["fail"], quick=True)
    b.checks[0].details["worst"] = np.float64(np.nan)
    text = grading.reports_json([a, b])
    assert "NaN" not in text and "Infinity" not in text
    exp_b = _expected_checks(["fail"])
    exp_b[0]["details"] = {"worst": "nan"}
    assert json.loads(text) == {
        "format": "crossval-oracle-report", "data_version": checks.DATA_VERSION,
        "passed": False,
        "reports": [{"implementation": "impl_a", "quick": False, "passed": True,
                     "counts": {"pass": 1, "fail": 0, "skip": 1},
                     "checks": _expected_checks(["pass", "skip"])},
                    {"implementation": "impl_b", "quick": True, "passed": False,
                     "counts": {"pass": 0, "fail": 1, "skip": 0}, "checks": exp_b}]}
    assert checks.DATA_VERSION == 2
    assert json.loads(grading.reports_json([a]))["passed"] is True
    assert json.loads(grading.reports_json([])) == {
        "format": "crossval-oracle-report", "data_version": 2, "passed": True, "reports": []}


def test_reports_json_never_writes_non_standard_json():
    """A non-finite number that escapes the conversion (here a report's own field) is refused
    rather than written as NaN, which strict JSON parsers reject."""
    with pytest.raises(ValueError):
        grading.reports_json([checks.Report(math.nan, [])])
