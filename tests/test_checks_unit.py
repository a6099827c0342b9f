"""Unit tests of the checking core (crossval/checks/) against hand-computed cases.

Synthetic trajectories and a fake engine only: no simulation by an engine, the whole file runs in
a few seconds. This is the fast test selection of mutation testing, so every case is built to
tell one operator, comparison, constant or string of the code apart: errors sit at ONE sample
(max != mean), at the last sample inside a window and just outside it, in one coordinate at a
time, with signs that make |.| matter and base values that make "-" differ from "+". Offsets
are dyadic (k / 2^n) wherever possible, so that the expected values are exact.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from crossval import lagrangian
from crossval.checks import matrices, metrics, pipeline, results, trajectories
from crossval.checks.matrices import check_matrices
from crossval.checks.results import CheckResult, make_result, summarize
from crossval.checks.tolerances import bound, tolerance
from crossval.checks.trajectories import (
    check_lift_off,
    check_reference_energy,
    check_trajectory,
    comparison_horizon,
    horizon_for,
    lift_off_error,
    scenario_case,
)
from crossval.engines.base import Capabilities
from crossval.foundations.params import PAPER, PROTOTYPE
from crossval.foundations.sampling import random_configurations
from crossval.foundations.scenarios import SCENARIOS
from crossval.foundations.trajectory import Trajectory

EXACT = Capabilities(exact_rolling=True)
CONTACT = Capabilities(contact=True, friction=10.0)
CONTACT_WARN = Capabilities(contact=True, friction=10.0, warning_counters=True)

#: A robot with R != 1 and masses != PAPER's, so that R, M, m and g each matter.
BIG = PAPER.replace(name="big", R=2.0, M=3.0)
#: Five samples 0.25 s apart (exact binary fractions).
T5 = np.arange(5) * 0.25
#: Nonzero base state, every entry dyadic: base + k / 2^n is exact, and "a - b" differs from "a + b".
BASE_Q = np.array([0.25, 1.5, -0.5, 0.5, -0.25, 0.125, -0.375, 0.75, -1.0])
BASE_QD = np.array([0.5, -0.25, 0.75, -0.5, 0.25, 1.0, -1.0, 0.5, -0.125])
E0 = 5.0
D = 2.0**-10  # a small exact offset
NAMES = ["phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4"]


def weight(params=PAPER) -> float:
    return params.total_mass * params.g


def traj(source="pinocchio", scenario="paper_free", *, t=T5, params=PAPER, q=None, qd=None,
         energy=None, work=None, residual=None, normal=None, height=None, tangential=None,
         settings=None, meta=None) -> Trajectory:
    """A synthetic trajectory: the base state at rest in energy, on the ground, under its weight,
    with whatever arrays are given instead."""
    n = len(t)
    return Trajectory(
        source=source, scenario=scenario, t=np.asarray(t, dtype=float),
        q=np.tile(BASE_Q, (n, 1)) if q is None else q,
        qd=np.tile(BASE_QD, (n, 1)) if qd is None else qd,
        energy=np.full(n, E0) if energy is None else energy,
        work=np.zeros(n) if work is None else work,
        constraint_residual=np.zeros(n) if residual is None else residual,
        normal_force=np.full(n, weight(params)) if normal is None else normal,
        height=np.full(n, params.R) if height is None else height,
        tangential_force=tangential, settings=settings or {}, meta=meta or {})


def states(offsets=(), base=BASE_Q, n=5) -> np.ndarray:
    """(n, 9) copies of base with offsets {(sample, coordinate): delta} added."""
    arr = np.tile(base, (n, 1))
    for (k, j), d in dict(offsets).items():
        arr[k, j] += d
    return arr


def series(value, n=5, **at) -> np.ndarray:
    """(n,) filled with value, with s<k>=v entries replaced."""
    arr = np.full(n, float(value))
    for key, v in at.items():
        arr[int(key[1:])] = v
    return arr


# -- constants ---------------------------------------------------------------------------------
def test_constants():
    assert metrics.LIFT_OFF_HEIGHT == 1e-5
    assert trajectories.MIN_NORMAL_FRACTION == 0.1
    assert trajectories.REFERENCE == "lagrangian"
    assert results.NEAR_FRACTION == 0.5
    assert matrices.DEFAULT_SEED == 20161
    assert matrices.KINDS == ("mass_matrix", "bias", "gravity")


# -- matrix_distance, relative_error -----------------------------------------------------------
def test_matrix_distance_hand_computed():
    B = np.array([[3.0, 0.0], [0.0, 4.0]])  # |B|_F = 5
    A = B + np.array([[0.0, -0.5], [0.0, 0.0]])  # one entry off: max != mean
    assert metrics.matrix_distance(A, B) == {"rel_fro": 0.1, "max_abs": 0.5}
    # A is the value, B the reference: swapping them changes the normalisation
    assert metrics.matrix_distance(B, A)["rel_fro"] == 0.5 / float(np.linalg.norm(A))
    # two entries: Frobenius (not max, not sum) over |B|_F
    A2 = B + np.array([[0.0, 0.375], [-0.5, 0.0]])
    assert metrics.matrix_distance(A2, B) == {"rel_fro": 0.625 / 5.0, "max_abs": 0.5}


def test_matrix_distance_small_and_zero_reference():
    B = np.array([[0.5, 0.0]])  # |B|_F = 0.5 < 1: divided by 0.5, not by 1
    assert metrics.matrix_distance(B + [[0.0, 0.25]], B) == {"rel_fro": 0.5, "max_abs": 0.25}
    # a zero reference: the plain Frobenius norm (no division by zero)
    assert metrics.matrix_distance([[3.0, -4.0]], [[0.0, 0.0]]) == {"rel_fro": 5.0, "max_abs": 4.0}


def test_real_matrices_only():
    with pytest.raises(TypeError):
        metrics.matrix_distance([[1j]], np.ones((1, 1)))
    with pytest.raises(TypeError):
        metrics.matrix_distance(np.ones((1, 1)), [[1j]])
    with pytest.raises(TypeError):
        metrics.relative_error("mass_matrix", [1j], np.ones(1), np.ones(1), PAPER)
    with pytest.raises(TypeError):
        metrics.relative_error("mass_matrix", np.ones(1), [1j], np.ones(1), PAPER)


def test_matrix_distance_shape_mismatch_raises():
    with pytest.raises(ValueError, match=r"^matrix_distance: shapes \(2, 2\) and \(2, 3\) differ$"):
        metrics.matrix_distance(np.zeros((2, 2)), np.zeros((2, 3)))


def test_relative_error_mass_matrix():
    ref = np.array([[3.0, 0.0], [0.0, 4.0]])
    value = ref + np.array([[0.0, 1.0], [0.0, 0.0]])
    # |M - M_ref|_F / |M_ref|_F; gravity_ref plays no part
    assert metrics.relative_error("mass_matrix", value, ref, np.array([100.0, 0.0]), PAPER) == 0.2


def test_relative_error_bias():
    b_ref, G_ref = np.array([3.0, 4.0]), np.array([6.0, -8.0])  # |b_ref| = 5, |G_ref| = 10
    value = b_ref + np.array([0.0, -1.5])
    assert metrics.relative_error("bias", value, b_ref, G_ref, PAPER) == 1.5 / 15.0
    assert metrics.relative_error("bias", value, b_ref, 2 * G_ref, PAPER) == 1.5 / 25.0


def test_relative_error_gravity():
    ref = np.array([3.0, 4.0])
    value = ref + np.array([1.5, 2.0])  # |diff| = 2.5
    for params in (PAPER, BIG, PROTOTYPE, PAPER.replace(name="g3", g=3.0)):
        expected = 2.5 / (5.0 + params.m * params.g * params.r_p)
        got = metrics.relative_error("gravity", value, ref, np.array([100.0, 0.0]), params)
        assert got == pytest.approx(expected, rel=1e-15)
    # where G_ref = 0 the offset m g r_p alone normalises
    got = metrics.relative_error("gravity", np.array([0.0, 1.0]), np.zeros(2), np.zeros(2), PAPER)
    assert got == pytest.approx(1.0 / (0.25 * 9.81 * math.sqrt(2.0 / 3.0)), rel=1e-15)


def test_relative_error_rejects_shapes_and_kinds():
    with pytest.raises(ValueError, match=r"^bias: shape \(2,\), expected \(3,\)$"):
        metrics.relative_error("bias", np.zeros(2), np.zeros(3), np.zeros(3), PAPER)
    with pytest.raises(ValueError, match=r"^relative_error: unknown kind 'coriolis'$"):
        metrics.relative_error("coriolis", np.ones(2), np.ones(2), np.ones(2), PAPER)


# -- energy ------------------------------------------------------------------------------------
def test_energy_scale():
    tr = traj(params=BIG, work=np.array([0.0, 0.5, -3.0, 1.0, 2.0]))  # max |W| = 3 (negative)
    assert metrics.energy_scale(BIG, tr) == (3.0 + 4 * 0.25) * 9.81 * 2.0 + 3.0
    assert metrics.energy_scale(PAPER, traj()) == 2.0 * 9.81


def test_energy_drift_with_work_at_one_sample():
    work = np.array([0.0, 0.5, -3.0, 1.0, 2.0])
    energy = E0 + work
    energy[3] += 0.25  # |E - E0 - W| = 0.25 at sample 3 only, 0 elsewhere
    tr = traj(params=BIG, energy=energy, work=work)
    scale = BIG.total_mass * BIG.g * BIG.R + 3.0
    assert metrics.energy_drift(tr, BIG) == 0.25 / scale
    assert metrics.energy_drift(tr, BIG, until=4) == 0.25 / scale  # sample 3 is the last inside
    assert metrics.energy_drift(tr, BIG, until=3) == 0.0  # ... and just outside
    # a balance error of the opposite sign counts by its size
    energy[3] -= 0.5
    assert metrics.energy_drift(traj(params=BIG, energy=energy, work=work), BIG) == 0.25 / scale


def test_energy_drift_measures_from_the_first_sample():
    # from E(0), not from E(1)
    tr = traj(energy=np.array([5.0, 5.5, 6.0, 6.0, 6.0]))
    assert metrics.energy_drift(tr, PAPER) == 1.0 / (2.0 * 9.81)
    # an error at the first sample (W(0) != 0) counts
    tr = traj(energy=np.array([5.0, 5.0, 5.0, 5.0, 5.0]), work=np.array([0.25, 0, 0, 0, 0]))
    assert metrics.energy_drift(tr, PAPER, until=1) == 0.25 / (2.0 * 9.81 + 0.25)


def test_energy_non_finite_is_never_a_pass():
    for bad in (math.nan, math.inf, -math.inf):
        for k in (0, 2, 4):
            e = series(E0)
            e[k] = bad
            with np.errstate(invalid="ignore"):  # inf - inf
                value = metrics.energy_drift(traj(energy=e), PAPER)
            assert not math.isfinite(value), (bad, k)
            assert not make_result("energy", "energy_drift", "mujoco", "w", value).passed
        w = np.zeros(5)
        w[3] = bad
        with np.errstate(invalid="ignore"):  # inf / inf
            assert not math.isfinite(metrics.energy_drift(traj(work=w), PAPER)), bad


# -- trajectory_distance -----------------------------------------------------------------------
QUANTITIES = ("path", "orientation", "pendulum", "state", "velocity")


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("j", range(9), ids=NAMES)
def test_each_coordinate_is_seen_by_its_quantities(j, sign):
    d = sign * D
    ref = traj()
    a = traj(q=states({(3, j): d}))  # one coordinate, one late sample
    got = metrics.trajectory_distance(a, ref)
    expected = {"path": D if j in (3, 4) else 0.0, "pendulum": D if j >= 5 else 0.0,
                "state": D, "velocity": 0.0}
    assert {k: got[k] for k in expected} == expected
    # each Euler angle turns the body by |d| (R = Rz Rx Rz: left, middle or right factor)
    assert got["orientation"] == pytest.approx(D if j < 3 else 0.0, abs=3e-8 if j >= 3 else 1e-12)
    # the sample is the last one inside the window, and the window ends before the next one
    assert metrics.trajectory_distance(a, ref, until=4) == got
    assert metrics.trajectory_distance(a, ref, until=3)["state"] == 0.0
    assert metrics.trajectory_distance(a, ref, until=3)["orientation"] < 3e-8


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("j", range(9), ids=NAMES)
def test_each_velocity_is_seen(j, sign):
    a = traj(qd=states({(3, j): sign * D}, base=BASE_QD))
    got = metrics.trajectory_distance(a, traj())
    assert got["velocity"] == D
    assert (got["path"], got["pendulum"], got["state"]) == (0.0, 0.0, 0.0)
    assert metrics.trajectory_distance(a, traj(), until=4)["velocity"] == D
    assert metrics.trajectory_distance(a, traj(), until=3)["velocity"] == 0.0


def test_offset_in_y_gives_the_path_exactly():
    zero = np.zeros(9)
    zero[1] = math.pi / 2
    a = traj(q=states({(2, 4): 1e-3}, base=zero))
    got = metrics.trajectory_distance(a, traj(q=states(base=zero)))
    assert (got["path"], got["state"], got["pendulum"]) == (1e-3, 1e-3, 0.0)
    a = traj(q=states({(2, 7): -1e-3}, base=zero))  # a3
    got = metrics.trajectory_distance(a, traj(q=states(base=zero)))
    assert (got["path"], got["state"], got["pendulum"]) == (0.0, 1e-3, 1e-3)


def test_path_is_the_planar_distance():
    a = traj(q=states({(1, 3): 0.375, (1, 4): -0.5}))  # 3-4-5 triangle at one sample
    got = metrics.trajectory_distance(a, traj())
    assert (got["path"], got["state"]) == (0.625, 0.5)


def test_error_at_the_first_sample_counts():
    a = traj(q=states({(0, 3): D, (0, 8): 2 * D}), qd=states({(0, 0): 3 * D}, base=BASE_QD))
    got = metrics.trajectory_distance(a, traj(), until=1)
    assert (got["path"], got["pendulum"], got["state"], got["velocity"]) == (D, 2 * D, 2 * D, 3 * D)
    a = traj(q=states({(0, 1): 0.5}))
    assert metrics.trajectory_distance(a, traj(), until=1)["orientation"] == pytest.approx(0.5, abs=1e-12)


@pytest.mark.parametrize("j", range(3), ids=NAMES[:3])
def test_euler_differences_are_wrapped(j):
    for full in (2 * math.pi, -2 * math.pi):
        a = traj(q=states({(2, j): full - math.copysign(1e-3, full)}))
        got = metrics.trajectory_distance(a, traj())
        assert got["state"] == pytest.approx(1e-3, abs=1e-14)
        assert got["orientation"] == pytest.approx(1e-3, abs=1e-11)
        assert got["pendulum"] == 0.0


def test_positions_are_not_wrapped():
    a = traj(q=states({(2, 3): 4.0}))  # x off by more than pi: a length, not an angle
    got = metrics.trajectory_distance(a, traj())
    assert (got["path"], got["state"]) == (4.0, 4.0)
    a = traj(q=states({(2, 4): -4.0}))
    assert metrics.trajectory_distance(a, traj())["state"] == 4.0


def test_grid_message_names_both_trajectories():
    a, b = traj("pinocchio"), traj("lagrangian", t=T5 * 2)
    with pytest.raises(ValueError, match=r"^trajectories 'pinocchio' and 'lagrangian' have different time grids$"):
        metrics.trajectory_distance(a, b)


def test_time_grids_must_match():
    ref = traj("lagrangian")
    with pytest.raises(ValueError, match="different time grids"):
        metrics.trajectory_distance(traj(t=np.arange(4) * 0.25, q=states(n=4), qd=states(n=4)), ref)
    with pytest.raises(ValueError, match="different time grids"):
        metrics.error_vs_time(traj(t=np.arange(6) * 0.25, q=states(n=6), qd=states(n=6)), ref)
    # the tolerance is 1e-9 max(1, t_end): exactly on it passes, above it fails
    t = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    metrics.trajectory_distance(traj(t=t + np.array([1e-9, 0, 0, 0, 0])), traj(t=t))
    with pytest.raises(ValueError, match="different time grids"):
        metrics.trajectory_distance(traj(t=t + np.array([1.5e-9, 0, 0, 0, 0])), traj(t=t))
    with pytest.raises(ValueError, match="different time grids"):
        metrics.trajectory_distance(traj(t=t - np.array([0, 0, 1.5e-9, 0, 0])), traj(t=t))
    # ... scaled by the last time when that exceeds 1 (t_end = 4: 3.5e-9 passes, 5e-9 does not)
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    metrics.trajectory_distance(traj(t=t + np.array([3.5e-9, 0, 0, 0, 0])), traj(t=t))
    with pytest.raises(ValueError, match="different time grids"):
        metrics.trajectory_distance(traj(t=t + np.array([5e-9, 0, 0, 0, 0])), traj(t=t))


def test_error_vs_time_is_per_sample():
    a = traj(q=states({(1, 3): 0.375, (1, 4): -0.5, (3, 4): D, (2, 5): 1.0}))
    np.testing.assert_array_equal(metrics.error_vs_time(a, traj()), [0.0, 0.625, 0.0, D, 0.0])
    with pytest.raises(ValueError, match=r"^trajectories 'x' and 'y' have different"):
        metrics.error_vs_time(traj("x"), traj("y", t=T5 + 1))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_states_are_never_a_pass(bad):
    ref = traj("lagrangian")
    checks = {0: "orientation", 3: "path", 6: "pendulum"}
    for j in range(9):
        a = traj(q=states({(4, j): bad}))
        with np.errstate(invalid="ignore"):  # wrap_angle(inf)
            got = metrics.trajectory_distance(a, ref)
        assert not got["state"] <= 1.0, (j, got)  # NaN or inf, never a small number
        assert not make_result("trajectory", "trajectory_state", "pinocchio", "w",
                               got["state"]).passed
        if j in checks:
            assert not got[checks[j]] <= 1.0, (j, got)
        a = traj(qd=states({(4, j): bad}, base=BASE_QD))
        assert not math.isfinite(metrics.trajectory_distance(a, ref)["velocity"])
    # an Euler angle that is not finite has no orientation, in the engine's or the reference's
    # trajectory, at the first or a later sample
    for k in (0, 2):
        with np.errstate(invalid="ignore"):
            assert math.isnan(metrics.trajectory_distance(traj(q=states({(k, 1): bad})), ref)["orientation"])
            assert math.isnan(metrics.trajectory_distance(ref, traj(q=states({(k, 2): bad})))["orientation"])
    # ... while positions and pendulums do not touch it
    for j in range(3, 9):
        assert metrics.trajectory_distance(traj(q=states({(2, j): bad})), ref)["orientation"] < 3e-8
        assert metrics.trajectory_distance(ref, traj(q=states({(2, j): bad})))["orientation"] < 3e-8


# -- contact quantities ------------------------------------------------------------------------
def test_slip_speed():
    tr = traj(residual=np.array([0.0, 2.0**-20, 0.0, 2.0**-16, 0.0]))
    assert metrics.slip_speed(tr) == 2.0**-16
    assert metrics.slip_speed(tr, until=4) == 2.0**-16
    assert metrics.slip_speed(tr, until=3) == 2.0**-20
    assert metrics.slip_speed(traj(residual=series(0, s0=D)), until=1) == D
    for bad in (math.nan, math.inf):
        assert not math.isfinite(metrics.slip_speed(traj(residual=series(0, s2=bad))))


def test_penetration():
    R = BIG.R
    assert metrics.penetration(traj(params=BIG), BIG) == 0.0
    # above the ground: never a negative penetration
    assert metrics.penetration(traj(params=BIG, height=series(R + 0.5)), BIG) == 0.0
    h = series(R, s1=R - 2.0**-20, s3=R - 2.0**-17, s4=R + 1.0)
    tr = traj(params=BIG, height=h)
    assert metrics.penetration(tr, BIG) == 2.0**-17
    assert metrics.penetration(tr, BIG, until=4) == 2.0**-17
    assert metrics.penetration(tr, BIG, until=3) == 2.0**-20
    assert metrics.penetration(traj(height=series(1.0, s0=0.75)), PAPER, until=1) == 0.25


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_height_is_never_a_pass(bad):
    tr = traj(source="mujoco", height=series(1.0, s2=bad))
    value = metrics.penetration(tr, PAPER)
    assert not math.isfinite(value)
    assert not make_result("contact", "penetration", "mujoco", "w", value).passed
    assert metrics.penetration(tr, PAPER, until=2) == 0.0  # outside the window it is not seen


def test_lift_off_time_by_normal_force():
    # N = 0 after contact is a lift-off: a one-sided contact clamps the force there
    tr = traj(normal=np.array([1.0, 0.0, -0.5, 2.0, -1.0]))
    assert metrics.lift_off_time(tr, PAPER) == 0.25
    assert metrics.lift_off_time(tr, PAPER, "normal_force") == 0.25
    assert metrics.lift_off_time(traj(normal=np.array([1.0, 0.5, -0.5, 2.0, -1.0])), PAPER) == 0.5
    # zeros before the first contact are not lift-offs; only zeros give none; a force negative
    # from the start (a bilateral model that leaves at once) lifts off at the first sample
    assert metrics.lift_off_time(traj(normal=np.array([0.0, 0.0, 1.0, 0.0, 0.0])), PAPER) == 0.75
    assert metrics.lift_off_time(traj(normal=np.zeros(5)), PAPER) is None
    assert metrics.lift_off_time(traj(normal=np.array([0.0, -1.0, -1.0, 1.0, 1.0])), PAPER) == 0.25
    assert metrics.lift_off_time(traj(), PAPER, "normal_force") is None
    # the height plays no part
    assert metrics.lift_off_time(traj(height=series(2.0)), PAPER, "normal_force") is None


def test_lift_off_time_by_height():
    R = BIG.R
    threshold = R * (1.0 + metrics.LIFT_OFF_HEIGHT)
    h = np.array([R, threshold, R * (1 + 0.5e-5), R * (1 + 1.5e-5), R + 1.0])
    tr = traj(params=BIG, height=h, normal=series(-1.0))  # N plays no part
    assert metrics.lift_off_time(tr, BIG, "height") == 0.75  # strictly above the threshold
    assert metrics.lift_off_time(traj(params=BIG, normal=series(-1.0)), BIG, "height") is None
    # the threshold scales with R: 1.5 is above R = 1, not above R = 2
    assert metrics.lift_off_time(traj(height=series(1.5, s0=1.0)), PAPER, "height") == 0.25
    assert metrics.lift_off_time(traj(height=series(1.5, s0=1.0)), BIG, "height") is None
    assert metrics.lift_off_time(traj(height=series(3.0)), BIG, "height") == 0.0


def test_lift_off_time_rejects_unknown_detection():
    with pytest.raises(ValueError, match=r"^lift_off_time: by must be 'normal_force' or 'height', not 'force'$"):
        metrics.lift_off_time(traj(), PAPER, "force")


def test_samples_before():
    tr = traj()
    assert metrics.samples_before(tr, None) is None
    assert [metrics.samples_before(tr, t) for t in (0.0, 0.1, 0.5, 0.6, 1.0, 2.0)] == [0, 1, 2, 3, 4, 5]


# -- horizons ----------------------------------------------------------------------------------
def test_comparison_horizon_normal_force():
    w = weight()
    low = trajectories.MIN_NORMAL_FRACTION * PAPER.total_mass * PAPER.g
    ref = traj("lagrangian", normal=np.array([w, w, low, 0.05 * w, -1.0]))  # = 0.1 w is not below
    assert comparison_horizon(ref, PAPER) == (0.75, "N < 0.1 weight")
    assert comparison_horizon(ref, PAPER, friction=10.0) == (0.75, "N < 0.1 weight")
    # weight of another robot: 0.1 (M + 4 m) g
    ref = traj("lagrangian", normal=series(weight(), s2=0.15 * weight(BIG)))
    assert comparison_horizon(ref, BIG) == (None, "")
    ref = traj("lagrangian", normal=series(weight(), s2=0.05 * weight(BIG)))
    assert comparison_horizon(ref, BIG) == (0.5, "N < 0.1 weight")
    assert comparison_horizon(traj("lagrangian"), PAPER) == (None, "")


def test_comparison_horizon_friction():
    N = series(100.0)
    ft = np.zeros((5, 2))
    ft[1] = [600.0, 800.0]  # |F_t| / N = 10: exactly the coefficient is still enough
    ft[2] = [600.0, 801.0]
    ft[4] = [0.0, -2000.0]
    ref = traj("lagrangian", normal=N, tangential=ft)
    assert comparison_horizon(ref, PAPER, friction=10.0) == (0.5, "needs friction > 10")
    assert comparison_horizon(ref, PAPER, friction=15.0) == (1.0, "needs friction > 15")
    assert comparison_horizon(ref, PAPER, friction=25.0) == (None, "")
    # without a friction coefficient (exact models) the ratio plays no part
    assert comparison_horizon(ref, PAPER) == (None, "")
    assert comparison_horizon(ref, PAPER, None) == (None, "")
    # no tangential force known (NaN): no friction horizon either
    assert comparison_horizon(traj("lagrangian", normal=N), PAPER, friction=1e-3) == (None, "")


def test_comparison_horizon_takes_the_earlier():
    w = weight()
    ft = np.zeros((5, 2))
    ft[2:, 0] = 11.0 * w
    ref = traj("lagrangian", normal=series(w, s3=0.0), tangential=ft)
    assert comparison_horizon(ref, PAPER, friction=10.0) == (0.5, "needs friction > 10")
    ref = traj("lagrangian", normal=series(w, s1=0.0), tangential=ft)
    assert comparison_horizon(ref, PAPER, friction=10.0) == (0.25, "N < 0.1 weight")


def test_horizon_for_capabilities():
    w = weight()
    ft = np.zeros((5, 2))
    ft[3, 1] = 20.0 * w
    ref = traj("lagrangian", normal=series(w, s2=-1.0), tangential=ft)
    assert horizon_for(EXACT, ref, PAPER) == (0.5, "lift-off")
    assert horizon_for(CONTACT, ref, PAPER) == (0.5, "N < 0.1 weight")
    ref = traj("lagrangian", tangential=ft)
    assert horizon_for(EXACT, ref, PAPER) == (None, "lift-off")
    assert horizon_for(CONTACT, ref, PAPER) == (0.75, "needs friction > 10")  # the engine's mu
    assert horizon_for(Capabilities(contact=True, friction=30.0), ref, PAPER) == (None, "")
    # an exact model follows the reference to its lift-off even below 0.1 weight
    ref = traj("lagrangian", normal=series(w, s1=0.05 * w, s3=-1.0))
    assert horizon_for(EXACT, ref, PAPER) == (0.75, "lift-off")
    assert horizon_for(CONTACT, ref, PAPER) == (0.25, "N < 0.1 weight")


def test_scenario_case():
    assert [scenario_case(n) for n in ("paper_free", "free_slow", "paper_single", "double_half")] \
        == ["free", "free", "torque", "torque"]


# -- check_trajectory --------------------------------------------------------------------------
def lifting_reference(scenario="paper_free", params=PAPER, lift_at=3):
    """A reference whose normal force is negative from sample lift_at on."""
    normal = np.full(5, weight(params))
    normal[lift_at:] = -1.0
    return traj("lagrangian", scenario, params=params, normal=normal)


def test_check_trajectory_exact_engine_window():
    ref = lifting_reference()  # lift-off at 0.75 s: samples 0-2 count
    energy = series(E0, s2=E0 + 2.0**-33, s3=E0 + 1.0)
    a = traj("pinocchio", q=states({(2, 6): 2.0**-25, (3, 6): 1.0}), energy=energy,
             settings={"dt": 5e-4})
    out = check_trajectory(a, ref, EXACT, PAPER)
    assert [(r.area, r.quantity) for r in out] == [("trajectory", "trajectory_state"),
                                                    ("energy", "energy_drift")]
    state, drift = out
    where = "paper_free, 0-0.5 s (until lift-off)"
    assert state.value == 2.0**-25 and state.engine == "pinocchio" and state.where == where
    assert state.bound == bound("trajectory_state", "pinocchio", "free") and state.passed
    assert state.reason == tolerance("trajectory_state", "pinocchio", "free").reason
    scales = ("reference_path_length", "motion_energy", "energy_scale")
    assert {k: v for k, v in state.details.items() if k not in scales} == {
        "distances": metrics.trajectory_distance(a, ref, 3), "settings": {"dt": 5e-4},
        "horizon": 0.5, "case": "free"}
    # the relative criteria's scales: the reference stands still (no path), no work is done
    assert state.details["reference_path_length"] == 0.0
    assert state.details["energy_scale"] == 2.0 * 9.81  # (M + 4 m) g R
    assert state.details["motion_energy"] == lagrangian.kinetic_energy(ref.q[0], ref.qd[0])
    assert state.details["distances"]["pendulum"] == 2.0**-25
    assert drift.value == 2.0**-33 / (2.0 * 9.81) and drift.where == where
    assert drift.bound == bound("energy_drift", "pinocchio") and drift.passed
    assert drift.details == state.details and not drift.expect_above
    # outside the window the same errors count
    out = check_trajectory(a, traj("lagrangian"), EXACT, PAPER)
    assert out[0].value == 1.0 and out[0].where == "paper_free, 0-1 s" and not out[0].passed
    assert out[1].value == 1.0 / (2.0 * 9.81) and not out[1].passed
    assert out[0].details["horizon"] == 1.0


def test_check_trajectory_window_edges():
    # lift-off at the second sample: only the first counts, the horizon is t[0]
    ref = lifting_reference(lift_at=1)
    a = traj(q=states({(0, 5): D, (1, 5): 1.0}))
    (state, _) = check_trajectory(a, ref, EXACT, PAPER)
    assert state.value == D and state.where == "paper_free, 0-0 s (until lift-off)"
    assert state.details["horizon"] == 0.0
    ref = lifting_reference(lift_at=4)
    (state, _) = check_trajectory(traj(q=states({(3, 5): D, (4, 5): 1.0})), ref, EXACT, PAPER)
    assert state.value == D and state.where == "paper_free, 0-0.75 s (until lift-off)"


def contact_pair(scenario="paper_free", params=PAPER, source="drake", **engine):
    """(engine trajectory, reference): the engine off by 2^-9 in x at sample 1, 0.5 rad in psi
    at sample 2, 1 rad in a4 at sample 3; slip 2^-16 at sample 2, penetration 2^-17 at sample 3,
    energy error 2^-12 at sample 4."""
    ref = traj("lagrangian", scenario, params=params)
    R = params.R
    kw = dict(q=states({(1, 3): 2.0**-9, (2, 2): 0.5, (3, 8): 1.0}),
              residual=series(0, s2=2.0**-16), height=series(R, s3=R - 2.0**-17),
              energy=series(E0, s4=E0 + 2.0**-12), settings={"dt": 1e-4})
    return traj(source, scenario, params=params, **{**kw, **engine}), ref


def test_check_trajectory_contact_engine():
    a, ref = contact_pair()
    out = check_trajectory(a, ref, CONTACT, PAPER)
    assert [(r.area, r.quantity) for r in out] == [
        ("trajectory", "contact_path"), ("trajectory", "orientation"), ("contact", "slip"),
        ("contact", "penetration"), ("energy", "energy_drift")]
    values = [r.value for r in out]
    assert values[0] == 2.0**-9 and values[2] == 2.0**-16 and values[3] == 2.0**-17
    assert values[1] == pytest.approx(0.5, abs=1e-12)  # the pendulum's 1.0 is not a contact quantity
    assert values[4] == 2.0**-12 / (2.0 * 9.81)
    assert [r.bound for r in out] == [bound(q, "drake", "free") for q in (
        "contact_path", "orientation", "slip", "penetration", "energy_drift")]
    assert [r.passed for r in out] == [True, False, True, True, True]
    assert all(r.where == "paper_free, 0-1 s" and r.engine == "drake" for r in out)
    assert all(r.details["case"] == "free" and r.details["horizon"] == 1.0 for r in out)


def test_check_trajectory_contact_window():
    a, _ = contact_pair()
    ref = traj("lagrangian", normal=series(weight(), s2=0.0))  # N < 0.1 weight from 0.5 s
    out = check_trajectory(a, ref, CONTACT, PAPER)
    assert [r.value for r in out] == [2.0**-9, 0.0, 0.0, 0.0, 0.0]
    assert all(r.where == "paper_free, 0-0.25 s (until N < 0.1 weight)" for r in out)


def test_check_trajectory_case_picks_the_bounds():
    quantities = ("contact_path", "orientation", "slip", "penetration", "energy_drift")
    torque = [bound(q, "drake", "torque") for q in quantities]
    assert torque != [bound(q, "drake", "free") for q in quantities]  # else this test is vacuous
    a, ref = contact_pair("paper_single")  # a torque scenario by default ...
    assert [r.bound for r in check_trajectory(a, ref, CONTACT, PAPER)] == torque
    assert check_trajectory(a, ref, CONTACT, PAPER)[0].details["case"] == "torque"
    a, ref = contact_pair("paper_free")  # ... or as the caller says
    out = check_trajectory(a, ref, CONTACT, PAPER, case="torque")
    assert [r.bound for r in out] == torque and out[0].details["case"] == "torque"
    assert [r.reason for r in out] == [tolerance(q, "drake", "torque").reason for q in quantities]


def test_check_trajectory_engine_warnings():
    a, ref = contact_pair(source="mujoco", meta={"warnings": {"contact": 2, "inertia": 3}})
    out = check_trajectory(a, ref, CONTACT_WARN, PAPER)
    assert [r.quantity for r in out] == ["contact_path", "orientation", "slip", "penetration",
                                         "engine_warnings", "energy_drift"]
    w = out[4]
    assert (w.area, w.engine, w.where, w.value) == ("contact", "mujoco", "paper_free, 0-1 s", 5.0)
    assert w.details == {"warnings": {"contact": 2, "inertia": 3}}
    assert w.bound == bound("engine_warnings") == 0 and not w.passed
    a, ref = contact_pair(source="mujoco")
    w = check_trajectory(a, ref, CONTACT_WARN, PAPER)[4]
    assert (w.quantity, w.value, w.details, w.passed) == ("engine_warnings", 0.0, {"warnings": {}}, True)
    # without counters no warning check, whatever the meta says
    a, ref = contact_pair(source="mujoco", meta={"warnings": {"contact": 2}})
    assert "engine_warnings" not in [r.quantity for r in check_trajectory(a, ref, CONTACT, PAPER)]


def test_check_trajectory_energy_only_without_damping():
    for params in (PAPER.replace(name="damped", b_motor=0.125),
                   PAPER.replace(name="damped", b_roll=0.125),
                   PAPER.replace(name="damped", b_roll=0.125, b_motor=0.125)):
        a, ref = contact_pair(params=params)
        assert "energy_drift" not in [r.quantity for r in check_trajectory(a, ref, CONTACT, params)]
        a = dataclasses.replace(a, source="pinocchio")
        assert [r.quantity for r in check_trajectory(a, ref, EXACT, params)] == ["trajectory_state"]
    a, ref = contact_pair(source="pinocchio")
    assert [r.quantity for r in check_trajectory(a, ref, EXACT, PAPER)] == ["trajectory_state",
                                                                           "energy_drift"]
    a, ref = contact_pair(params=BIG)
    out = check_trajectory(a, ref, CONTACT, BIG)
    assert out[-1].quantity == "energy_drift"
    assert out[-1].value == 2.0**-12 / (BIG.total_mass * BIG.g * BIG.R)  # BIG's scale, not PAPER's
    assert out[3].value == 2.0**-17  # penetration below BIG's R = 2


def test_check_trajectory_non_finite_fails():
    ref = traj("lagrangian")
    for bad in (math.nan, math.inf):
        out = check_trajectory(traj(q=states({(4, 5): bad})), ref, EXACT, PAPER)
        assert not out[0].passed and out[0].severity == "fail"
        out = check_trajectory(traj("drake", energy=series(E0, s3=bad)), ref, CONTACT, PAPER)
        assert [r.passed for r in out] == [True, True, True, True, False]
        out = check_trajectory(traj("drake", height=series(1.0, s3=bad)), ref, CONTACT, PAPER)
        assert [r.passed for r in out] == [True, True, True, False, True]
        out = check_trajectory(traj("drake", q=states({(4, 4): bad})), ref, CONTACT, PAPER)
        assert [r.passed for r in out] == [False, True, True, True, True]


def test_check_reference_energy():
    energy = series(E0, s4=E0 + 2.0**-40)
    ref = traj("lagrangian", energy=energy, residual=series(0.0, s4=2.0**-35, s1=2.0**-40))
    drift, residual = check_reference_energy(ref, PAPER)
    assert (drift.area, drift.quantity, drift.engine) == ("energy", "energy_drift", "lagrangian")
    assert drift.value == 2.0**-40 / (2.0 * 9.81) and drift.where == "paper_free, 0-1 s"
    assert drift.bound == bound("energy_drift", "lagrangian") and drift.passed
    assert (residual.area, residual.quantity, residual.engine, residual.where) == (
        "energy", "constraint_residual", "lagrangian", "paper_free, 0-1 s")
    assert residual.value == 2.0**-35 and residual.bound == bound("constraint_residual", "lagrangian")
    assert check_reference_energy(ref) == [drift, residual]  # PAPER by default
    for damped in (PAPER.replace(name="d", b_motor=0.5), PAPER.replace(name="d", b_roll=0.5)):
        assert check_reference_energy(ref, damped) == [residual]
    out = check_reference_energy(traj("lagrangian", energy=series(E0, s3=math.nan)), PAPER)
    assert [r.passed for r in out] == [False, True]


# -- lift-off ----------------------------------------------------------------------------------
def test_lift_off_error():
    assert lift_off_error(None, None) == 0.0
    assert lift_off_error(0.5, None) == math.inf
    assert lift_off_error(None, 0.5) == math.inf
    assert lift_off_error(0.25, 1.0) == 0.75
    assert lift_off_error(1.0, 0.25) == 0.75
    assert lift_off_error(0.0, 0.0) == 0.0


def test_check_lift_off_contact_engine():
    t = np.arange(5) * 0.01
    ref = traj("lagrangian", t=t, normal=series(1.0, s2=-1.0, s3=-1.0))  # first N < 0 at 0.02
    lifted = series(1.0, s3=1.5, s4=1.5)  # above R (1 + 1e-5) from 0.03 s
    r = check_lift_off(traj("mujoco", t=t, height=lifted), ref, CONTACT, PAPER)
    assert (r.area, r.quantity, r.engine, r.where) == ("contact", "lift_off_time", "mujoco", "paper_free")
    assert r.value == pytest.approx(0.01, rel=1e-12) and r.passed  # both lift off: |dt|
    assert r.details == {"t": t[3], "t_reference": t[2]}
    assert r.bound == bound("lift_off_time", "mujoco")
    # the engine's normal force plays no part for a contact engine
    r = check_lift_off(traj("mujoco", t=t, normal=series(-1.0)), ref, CONTACT, PAPER)
    assert (r.value, r.passed, r.details["t"]) == (math.inf, False, None)  # only the reference
    r = check_lift_off(traj("mujoco", t=t, height=lifted), traj("lagrangian", t=t), CONTACT, PAPER)
    assert (r.value, r.passed, r.details["t_reference"]) == (math.inf, False, None)  # only the engine
    r = check_lift_off(traj("mujoco", t=t), traj("lagrangian", t=t), CONTACT, PAPER)
    assert (r.value, r.passed, r.details) == (0.0, True, {"t": None, "t_reference": None})
    # heights are measured against the params' R
    r = check_lift_off(traj("mujoco", t=t, params=BIG), ref, CONTACT, BIG)
    assert r.value == math.inf
    r = check_lift_off(traj("mujoco", t=t, params=BIG, height=series(2.0, s2=2.5)), ref, CONTACT, BIG)
    assert r.value == 0.0


def test_check_lift_off_exact_engine():
    ref = traj("lagrangian", "paper_single", normal=series(1.0, s1=-1.0))
    a = traj("pinocchio", "paper_single", normal=series(1.0, s3=-1.0), height=series(2.0))
    r = check_lift_off(a, ref, EXACT, PAPER)
    assert (r.value, r.where, r.details) == (0.5, "paper_single", {"t": 0.75, "t_reference": 0.25})
    assert r.bound == bound("lift_off_time", "pinocchio") and not r.passed
    r = check_lift_off(traj("pinocchio", height=series(2.0)), traj("lagrangian"), EXACT)
    assert (r.value, r.passed) == (0.0, True)


# -- CheckResult, make_result, summarize -------------------------------------------------------
def res(value, bound=1e-3, **kw) -> CheckResult:
    return CheckResult(area=kw.pop("area", "energy"), quantity="energy_drift", engine="mujoco",
                       where="paper_free, 0-1 s", value=value, bound=bound, **kw)


def test_passed():
    assert res(0.0).passed and res(1e-3).passed and res(-1.0).passed
    assert not res(1.5e-3).passed
    for bad in (math.nan, math.inf, -math.inf):
        assert not res(bad).passed and not res(bad, expect_above=True).passed
        assert res(bad).severity == "fail"
    assert res(1.5e-3, expect_above=True).passed
    assert not res(1e-3, expect_above=True).passed and not res(0.0, expect_above=True).passed


def test_severity():
    b = 1e-3
    assert [res(v * b).severity for v in (0.0, 0.4, 0.5, 0.6, 1.0, 1.1)] == \
        ["pass", "pass", "pass", "near", "near", "fail"]
    assert res(results.NEAR_FRACTION * b).severity == "pass"  # strictly above is near
    assert [res(v * b, expect_above=True).severity for v in (0.5, 1.0, 1.5, 1.9, 2.0, 2.5, 10.0)] == \
        ["fail", "fail", "near", "near", "pass", "pass", "pass"]


def test_message():
    assert res(2.5e-4).message == "energy_drift ok (mujoco, paper_free, 0-1 s): 2.50e-04 <= 1e-03"
    assert res(1e-3).message == "energy_drift ok (mujoco, paper_free, 0-1 s): 1.00e-03 <= 1e-03"
    assert res(3e-3).message == "energy_drift mismatch (mujoco, paper_free, 0-1 s): 3.00e-03 > 1e-03"
    assert res(3e-3, expect_above=True).message == \
        "energy_drift ok (mujoco, paper_free, 0-1 s): 3.00e-03 > 1e-03"
    assert res(math.nan).message.startswith("energy_drift mismatch (mujoco, paper_free, 0-1 s): nan")


def test_as_dict_and_from_dict():
    c = res(6e-4, reason="why", details={"t": [0.0, 1.0]})
    d = c.as_dict()
    assert d == {"area": "energy", "quantity": "energy_drift", "engine": "mujoco",
                 "where": "paper_free, 0-1 s", "value": 6e-4, "bound": 1e-3, "reason": "why",
                 "expect_above": False, "details": {"t": [0.0, 1.0]}, "passed": True,
                 "severity": "near", "message": c.message,
                 # 1e-5 < 6e-4 <= 1e-3: tier contact; no scales in the details: no criterion
                 "grade": "contact", "grade_reason": "", "relative": None}
    assert CheckResult.from_dict(d) == c
    assert CheckResult.from_dict({**d, "unknown": 1}) == c
    e = res(1.5e-3, expect_above=True, area="matrices")
    assert CheckResult.from_dict(e.as_dict()) == e
    assert e.as_dict()["passed"] and e.as_dict()["severity"] == "near"


def test_make_result():
    r = make_result("contact", "slip", "drake", "here", 3)
    assert r == CheckResult("contact", "slip", "drake", "here", 3.0, bound("slip", "drake"),
                            tolerance("slip", "drake").reason, False, {})
    assert type(r.value) is float
    r = make_result("trajectory", "contact_path", "drake", "w", 0.5, case="torque",
                    details={"k": 1})
    assert (r.bound, r.details) == (bound("contact_path", "drake", "torque"), {"k": 1})
    r = make_result("matrices", "my_name", "x", "w", 0.5, expect_above=True,
                    tol_name="paper_literal_disagreement")
    assert (r.quantity, r.bound, r.expect_above) == ("my_name", 1e-3, True)
    assert r.reason == tolerance("paper_literal_disagreement").reason
    with pytest.raises(KeyError):
        make_result("contact", "contact_path", "drake", "w", 0.5)  # drake's rows need a case


def test_summarize():
    checks = [res(0.0, area="a"), res(8e-4, area="a"), res(2e-3, area="a"), res(math.nan, area="b"),
              res(3e-3, area="c", expect_above=True), res(1.5e-3, area="c", expect_above=True)]
    assert summarize(checks) == {
        "areas": {"a": {"passed": 2, "failed": 1, "near": 1},
                  "b": {"passed": 0, "failed": 1, "near": 0},
                  "c": {"passed": 2, "failed": 0, "near": 1}},
        "total": {"passed": 4, "failed": 2, "near": 2}, "ok": False}
    assert summarize(checks[:2]) == {"areas": {"a": {"passed": 2, "failed": 0, "near": 1}},
                                     "total": {"passed": 2, "failed": 0, "near": 1}, "ok": True}
    assert summarize([]) == {"areas": {}, "total": {"passed": 0, "failed": 0, "near": 0}, "ok": True}


# -- check_matrices ----------------------------------------------------------------------------
class FakeEngine:
    """Wraps the Lagrangian (corrected) exactly; ``edits`` {(kind, config): f(array) -> array}
    perturbs one configuration's M, bias or G."""

    def __init__(self, params=PAPER, name="pinocchio", edits=None, variant="corrected"):
        self.params, self.name, self.variant = params, name, variant
        self.edits = edits or {}
        self.calls = {"mass_matrix": [], "bias": [], "gravity": []}

    def _out(self, kind, value, q):
        k = len(self.calls[kind])
        self.calls[kind].append(np.array(q))
        return self.edits.get((kind, k), lambda v: v)(value)

    def mass_matrix(self, q):
        return self._out("mass_matrix", lagrangian.mass_matrix(q, self.params, self.variant), q)

    def bias(self, q, qd):
        return self._out("bias", lagrangian.coriolis(q, qd, self.params) + lagrangian.gravity(q, self.params), q)

    def gravity(self, q):
        return self._out("gravity", lagrangian.gravity(q, self.params), q)


def add(i, delta):
    def f(v):
        v = v.copy()
        v[i] += delta
        return v
    return f


ZERO_HEAT = {"entrywise_max_abs": [[0.0] * 9 for _ in range(9)]}


def test_check_matrices_exact_engine():
    eng = FakeEngine(PROTOTYPE)
    out = check_matrices(eng, PROTOTYPE, n=4, seed=7)
    assert [(r.area, r.quantity, r.engine) for r in out] == [
        ("matrices", k, "pinocchio") for k in ("mass_matrix", "bias", "gravity")]
    assert [r.value for r in out] == [0.0, 0.0, 0.0] and all(r.passed for r in out)
    assert all(r.where == "prototype, 4 configs, seed 7, worst config 0" for r in out)
    assert [r.bound for r in out] == [bound(k) for k in ("mass_matrix", "bias", "gravity")]
    assert [r.details for r in out] == [ZERO_HEAT, {}, {}]
    assert not any(r.expect_above for r in out)
    configs = random_configurations(4, 7)
    for kind in ("mass_matrix", "bias", "gravity"):
        assert len(eng.calls[kind]) == 4
        for got, (q, _) in zip(eng.calls[kind], configs):
            np.testing.assert_array_equal(got, q)


def test_check_matrices_defaults():
    eng = FakeEngine()
    out = check_matrices(eng)
    assert [r.value for r in out] == [0.0, 0.0, 0.0]
    assert out[0].where == "paper, 200 configs, seed 20161, worst config 0"
    assert len(eng.calls["mass_matrix"]) == 200
    np.testing.assert_array_equal(eng.calls["bias"][5], random_configurations(6, 20161)[5][0])


def test_check_matrices_uses_the_params():
    out = check_matrices(FakeEngine(PROTOTYPE), PAPER, n=3)  # engine and reference disagree
    assert all(r.value > 1e-3 for r in out)


def test_check_matrices_one_entry_of_m():
    configs = random_configurations(5, matrices.DEFAULT_SEED)
    eng = FakeEngine(edits={("mass_matrix", 2): add((3, 7), -2.0**-20)})
    m, b, g = check_matrices(eng, n=5)
    M2 = lagrangian.mass_matrix(configs[2][0], PAPER)
    assert m.value == 2.0**-20 / float(np.linalg.norm(M2)) and not m.passed
    assert m.where == "paper, 5 configs, seed 20161, worst config 2"
    heat = np.array(m.details["entrywise_max_abs"])
    assert heat[3, 7] == 2.0**-20 and np.count_nonzero(heat) == 1
    assert (b.value, g.value) == (0.0, 0.0)
    assert b.where.endswith("worst config 0") and g.where.endswith("worst config 0")


@pytest.mark.parametrize("big_at, small_at", [(3, 1), (1, 3)])
def test_check_matrices_reports_the_worst_config(big_at, small_at):
    edits = {}
    for kind, i in (("mass_matrix", (0, 0)), ("bias", 4), ("gravity", 6)):
        edits[(kind, big_at)] = add(i, 2.0**-10)
        edits[(kind, small_at)] = add(i, 2.0**-20)
    out = check_matrices(FakeEngine(edits=edits), n=5)
    assert all(r.where.endswith(f"worst config {big_at}") for r in out), [r.where for r in out]
    q, qd = random_configurations(5, matrices.DEFAULT_SEED)[big_at]
    M = lagrangian.mass_matrix(q, PAPER)
    G = lagrangian.gravity(q, PAPER)
    b = lagrangian.coriolis(q, qd, PAPER) + G
    assert out[0].value == pytest.approx(2.0**-10 / np.linalg.norm(M), rel=1e-12)
    assert out[1].value == pytest.approx(2.0**-10 / (np.linalg.norm(b) + np.linalg.norm(G)), rel=1e-12)
    assert out[2].value == pytest.approx(
        2.0**-10 / (np.linalg.norm(G) + PAPER.m * PAPER.g * PAPER.r_p), rel=1e-12)
    assert np.array(out[0].details["entrywise_max_abs"])[0, 0] == pytest.approx(2.0**-10, rel=1e-12)


def test_check_matrices_one_config_of_bias_and_gravity():
    out = check_matrices(FakeEngine(edits={("bias", 3): add(2, -0.5)}), n=4)
    assert [r.value == 0 for r in out] == [True, False, True]
    assert out[1].where.endswith("worst config 3") and not out[1].passed
    out = check_matrices(FakeEngine(edits={("gravity", 1): add(8, 0.5)}), n=4)
    assert [r.value == 0 for r in out] == [True, True, False]
    assert out[2].where.endswith("worst config 1")


@pytest.mark.parametrize("kind, i", [("mass_matrix", (1, 1)), ("bias", 0), ("gravity", 5)])
def test_check_matrices_nan_is_never_hidden(kind, i):
    """A NaN at one configuration must fail, even when later configurations are exact."""
    out = check_matrices(FakeEngine(edits={(kind, 1): add(i, math.nan)}), n=4)
    r = out[matrices.KINDS.index(kind)]
    assert math.isnan(r.value) and not r.passed and r.where.endswith("worst config 1")
    out = check_matrices(FakeEngine(edits={("mass_matrix", 0): add(i if kind == "mass_matrix" else (0, 0), math.nan)}),
                         n=3, variant="paper_literal")
    assert math.isnan(out[0].value) and not out[0].passed


def literal_errors(n, seed=matrices.DEFAULT_SEED, params=PAPER):
    return [metrics.relative_error("mass_matrix", lagrangian.mass_matrix(q, params),
                                   lagrangian.mass_matrix(q, params, "paper_literal"), None, params)
            for q, _ in random_configurations(n, seed)]


def test_check_matrices_paper_literal():
    eng = FakeEngine()
    out = check_matrices(eng, n=5, variant="paper_literal")
    assert len(out) == 1
    r = out[0]
    errs = literal_errors(5)
    k = int(np.argmin(errs))
    assert len(set(errs)) == 5 and k not in (0, 4, int(np.argmax(errs)))  # tells min apart
    assert (r.area, r.quantity, r.engine, r.expect_above) == (
        "matrices", "paper_literal_disagreement", "pinocchio", True)
    assert r.value == errs[k] and r.passed and r.bound == bound("paper_literal_disagreement")
    assert r.where == f"paper, 5 configs, seed 20161, min at config {k}"
    heat = np.max([np.abs(lagrangian.mass_matrix(q, PAPER)
                          - lagrangian.mass_matrix(q, PAPER, "paper_literal"))
                   for q, _ in random_configurations(5, matrices.DEFAULT_SEED)], axis=0)
    assert r.details == {"entrywise_max_abs": heat.tolist()}
    # M only: a broken V + G or G plays no part
    wrong = {(kind, 2): (lambda v: np.zeros(3)) for kind in ("bias", "gravity")}
    assert check_matrices(FakeEngine(edits=wrong), n=5, variant="paper_literal") == out
    # an engine that matches the erratum at one configuration fails
    eng = FakeEngine(variant="paper_literal")
    r = check_matrices(eng, n=4, variant="paper_literal")[0]
    assert (r.value, r.passed) == (0.0, False) and r.where.endswith("min at config 0")


def test_check_matrices_paper_literal_minimum_is_the_first_smallest():
    literal = FakeEngine(variant="paper_literal")
    seen = {"k": 0}

    def m_at(q):  # the erratum's M at configurations 1 and 3, the corrected one elsewhere
        k = seen["k"]
        seen["k"] += 1
        return literal.mass_matrix(q) if k in (1, 3) else lagrangian.mass_matrix(q, PAPER)

    eng = FakeEngine()
    eng.mass_matrix = m_at
    r = check_matrices(eng, n=5, variant="paper_literal")[0]
    assert (r.value, r.passed) == (0.0, False)
    assert r.where == "paper, 5 configs, seed 20161, min at config 1"


# -- pipeline ----------------------------------------------------------------------------------
class FakeSimulator:
    def __init__(self, name, capabilities, trajectory):
        self.name, self.capabilities, self.trajectory = name, capabilities, trajectory
        self.calls = []

    def simulate(self, scenario, **kw):
        self.calls.append((scenario, kw))
        return self.trajectory


DAMPED_BIG = BIG.replace(name="damped_big", b_roll=0.5)


def test_engine_checks():
    a, ref = contact_pair(params=DAMPED_BIG, height=series(2.0, s2=2.5))
    ref = dataclasses.replace(ref, normal_force=series(weight(DAMPED_BIG), s2=-1.0))
    eng = FakeSimulator("drake", CONTACT, a)
    out = pipeline.engine_checks(eng, a, ref, DAMPED_BIG, case="torque")
    assert out == (check_trajectory(a, ref, CONTACT, DAMPED_BIG, case="torque")
                   + [check_lift_off(a, ref, CONTACT, DAMPED_BIG)])
    assert [r.quantity for r in out] == ["contact_path", "orientation", "slip", "penetration",
                                         "lift_off_time"]
    assert out[0].bound == bound("contact_path", "drake", "torque")
    assert (out[-1].value, out[-1].details["t"]) == (0.0, 0.5)
    out = pipeline.engine_checks(eng, a, ref, DAMPED_BIG)  # the scenario's case
    assert out[0].bound == bound("contact_path", "drake", "free")


def test_run_scenario_with_a_given_reference():
    a, ref = contact_pair(params=DAMPED_BIG)
    b = traj("pinocchio", params=DAMPED_BIG, q=states({(2, 5): D}))
    engines = {"drake": FakeSimulator("drake", CONTACT, a),
               "pinocchio": FakeSimulator("pinocchio", EXACT, b)}
    out = pipeline.run_scenario("paper_free", engines, DAMPED_BIG, n_samples=5,
                                overrides={"drake": {"dt": 1e-4}}, reference=ref)
    assert out.scenario == "paper_free" and out.reference is ref
    assert out.trajectories == {"drake": a, "pinocchio": b}
    sc = SCENARIOS["paper_free"]
    assert engines["drake"].calls == [(sc, {"n_samples": 5, "dt": 1e-4})]
    assert engines["pinocchio"].calls == [(sc, {"n_samples": 5})]
    assert out.results == (check_reference_energy(ref, DAMPED_BIG)
                           + pipeline.engine_checks(engines["drake"], a, ref, DAMPED_BIG)
                           + pipeline.engine_checks(engines["pinocchio"], b, ref, DAMPED_BIG))
    assert [r.quantity for r in out.results][:2] == ["constraint_residual", "contact_path"]
    # a Scenario object is passed through, no overrides at all, default n_samples
    short = dataclasses.replace(sc, t_end=0.5)
    engines = {"pinocchio": FakeSimulator("pinocchio", EXACT, b)}
    out = pipeline.run_scenario(short, engines, DAMPED_BIG, reference=ref)
    assert engines["pinocchio"].calls == [(short, {"n_samples": 501})]
    assert [r.quantity for r in out.results] == ["constraint_residual", "trajectory_state",
                                                 "lift_off_time"]


def test_run_scenario_computes_the_reference():
    sc = dataclasses.replace(SCENARIOS["paper_free"], t_end=0.05)
    damped = PAPER.replace(name="damped", b_roll=0.5)
    expected = lagrangian.simulate(sc, params=damped, n_samples=6)
    undamped = lagrangian.simulate(sc, params=PAPER, n_samples=6)
    assert not np.array_equal(expected.q, undamped.q)  # else the params would go unnoticed
    eng = FakeSimulator("pinocchio", EXACT, dataclasses.replace(expected, source="pinocchio"))
    out = pipeline.run_scenario(sc, {"pinocchio": eng}, damped, n_samples=6)
    np.testing.assert_array_equal(out.reference.q, expected.q)
    np.testing.assert_array_equal(out.reference.t, np.linspace(0.0, 0.05, 6))
    assert out.scenario == "paper_free"
    assert [(r.quantity, r.value) for r in out.results[1:]] == [("trajectory_state", 0.0),
                                                                ("lift_off_time", 0.0)]
    ref = pipeline.reference_trajectory(sc)
    assert len(ref.t) == 501 and ref.source == "lagrangian"
    np.testing.assert_array_equal(ref.q[-1], lagrangian.simulate(sc, n_samples=501).q[-1])
