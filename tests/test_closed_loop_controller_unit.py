"""The closed loop's controllers, driver, scenarios and sensors (crossval.closedloop) on
hand-made observations and stand-in plants: no engine, seconds.

Expectations are written here: the module docstrings' formulas (I_P = tr(I_O) / 3 + M_tot R^2,
the pendulum PD gains, the trapezoid and its triangle), numpy's pseudo-inverse and its
conditioning, the parallel-axis theorem, a brute-force search of each bob's circle, the loop's
documented timing (the torque of tick k - 1 plus the disturbance at (k - 1) T held over period
k), the sensors' documented noise order."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from crossval.closedloop import controllers as ctl
from crossval.closedloop.controllers import (
    MAX_ANGLE_STEP,
    CentreOfMassShift,
    Gains,
    HeadingSpeedController,
    PointToPointController,
)
from crossval.closedloop.loop import run_closed_loop
from crossval.closedloop.scenarios import SCENARIOS, get_closed_loop_scenario, run_scenario
from crossval.closedloop.sensors import Observation, Sensors, SensorSpec
from crossval.engines.base import PlantBase, expected_facts
from crossval.errors import CrossvalError, ParameterError
from crossval.foundations.conventions import FloatingState, euler_zxz_to_matrix
from crossval.foundations.params import PAPER, PROTOTYPE, bob_positions

R0 = euler_zxz_to_matrix(0.4, 1.2, -0.7)


def _obs(t=1.0, alpha=(0.3, -1.2, 2.0, 0.7), gyro=(0.01, -0.02, 0.005), tracker=(0.2, -0.1, 1.0)):
    return Observation(t, np.asarray(alpha, float), np.array([0.1, -0.2, 0.05, 0.0]),
                       np.asarray(gyro, float), np.zeros(3), np.asarray(tracker, float))


def _sq(x):
    return float(x @ x) * np.eye(3) - np.outer(x, x)


# -- controllers: helpers -------------------------------------------------------------------------
def test_capped_scales_to_the_limit_only_above_it():
    assert np.allclose(ctl._capped(np.array([3.0, 4.0]), 1.0), [0.6, 0.8], rtol=0, atol=1e-15)
    assert np.array_equal(ctl._capped(np.array([0.3, 0.4]), 1.0), [0.3, 0.4])


def _J(ratio, scale, angle, rng):
    """A 2 x 4 matrix with singular values scale and ratio * scale, left vectors at angle."""
    U = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    V, _ = np.linalg.qr(rng.normal(size=(4, 2)))
    return U @ np.diag([scale, ratio * scale]) @ V.T


ANGLES = (0.0, 0.3, math.pi / 4, -math.pi / 4 + 1e-3, 1.2, math.pi / 2, 2.5)


def test_pseudo_inverse_takes_the_gram_path_exactly_when_well_conditioned(monkeypatch):
    """Singular values within a factor 1e3 (measured here by numpy's SVD): J^T (J J^T)^-1, no
    SVD; below 1e-3: numpy's pinv (rcond 1e-6); the result is numpy's either way."""
    rng = np.random.default_rng(11)
    cases = []
    for scale in (1e-2, 1.0, 30.0):
        for angle in ANGLES:
            for ratio in (1.0, 0.5, 0.1, 1.1e-3, 9e-4, 1e-4, 1e-7, 0.0):
                cases.append(_J(ratio, scale, angle, rng))
    cases += [np.array([[0.5 ** 0.5, 0, 0, 0], [0, 1.0, 0, 0]]),  # G = diag(0.5, 1)
              np.array([[1.0, 0, 0, 0], [-0.5, 0.5, 0, 0]])]      # G with a negative G01
    real = np.linalg.pinv
    wants = [real(J, rcond=1e-6) for J in cases]
    calls = []
    monkeypatch.setattr(np.linalg, "pinv", lambda *a, **k: calls.append(1) or real(*a, **k))
    for J, want in zip(cases, wants):
        s = np.linalg.svd(J, compute_uv=False)
        del calls[:]
        got = ctl._pinv_rows(J)
        assert len(calls) == (0 if s[1] > 1e-3 * s[0] else 1), (s, J)
        assert np.max(np.abs(got - want)) <= 1e-9 * max(1.0, np.max(np.abs(want))), s


def test_offset_for_is_the_moment_about_the_contact_point_on_a_robot_of_radius_0_165():
    """delta = (I_P omega_dot x e_z)[:2] / (M g), omega_dot = e_z x a / R, I_P by the parallel
    axis theorem from the centre of mass: I_P = (I_O - M sq(c)) + M sq(c + R e_z)."""
    prm = PROTOTYPE
    ctrl = CentreOfMassShift()
    ctrl.reset(prm, R0)
    rng = np.random.default_rng(5)
    for _ in range(10):
        a = rng.uniform(-3, 3, 4)
        a_cmd = rng.uniform(-0.3, 0.3, 2)
        M = prm.total_mass
        I_O = R0 @ expected_facts(prm, a).inertia @ R0.T
        c = R0 @ (prm.m * bob_positions(prm, a).sum(axis=0)) / M
        I_P = (I_O - M * _sq(c)) + M * _sq(c + prm.R * np.array([0.0, 0.0, 1.0]))
        w_dot = np.cross([0.0, 0.0, 1.0], [a_cmd[0], a_cmd[1], 0.0]) / prm.R
        want = np.cross(I_P @ w_dot, [0.0, 0.0, 1.0])[:2] / (M * prm.g)
        assert np.max(np.abs(ctrl.offset_for(R0, a, a_cmd) - want)) < 1e-15


def test_reset_sets_the_documented_inertia_about_p_and_pendulum_gains():
    prm = PROTOTYPE
    ctrl = CentreOfMassShift(Gains(pendulum_hz=2.0, pendulum_zeta=0.5))
    ctrl.reset(prm, R0)
    assert ctrl.last == {}
    a0 = ctrl.hanging_angles(R0, np.zeros(2))
    I_O = expected_facts(prm, a0).inertia
    assert ctrl.I_P == pytest.approx(np.trace(I_O) / 3 + prm.total_mass * prm.R ** 2, rel=1e-14)
    inertia = prm.m * prm.r_p ** 2
    assert ctrl.k_p == pytest.approx(inertia * (2 * math.pi * 2.0) ** 2, rel=1e-14)
    assert ctrl.k_d == pytest.approx(2 * 0.5 * inertia * 2 * math.pi * 2.0, rel=1e-14)


def test_hanging_angles_put_each_bob_lowest_for_a_tilted_gravity():
    """Brute force: over 20000 angles of each bob's circle, none is further along
    d = normalize((b, -1)) than the hanging angle's."""
    ctrl = CentreOfMassShift()
    ctrl.reset(PAPER, R0)
    b = np.array([0.3, -0.2])
    d = np.array([b[0], b[1], -1.0]) / math.sqrt(b @ b + 1.0)
    a = ctrl.hanging_angles(R0, b)
    grid = np.linspace(-math.pi, math.pi, 20001)
    for i in range(4):
        def along(x, i=i):
            al = np.zeros(4)
            al[i] = x
            return d @ (R0 @ bob_positions(PAPER, al)[i])
        best = max(along(x) for x in grid)
        assert along(a[i]) >= best - 1e-12, i
        assert along(a[i]) <= best + 1e-7, i


def test_angles_move_at_most_three_steps_either_way():
    ctrl = CentreOfMassShift()
    R = euler_zxz_to_matrix(0.0, math.pi / 2, 0.0)
    ctrl.reset(PAPER, R)
    a0 = ctrl.hanging_angles(R, np.zeros(2))
    moved = []
    for delta in ((0.4, 0.0), (-0.4, 0.0), (0.0, 0.4), (0.0, -0.4), (0.3, -0.3)):
        step = ctrl.angles_for(R, np.array(delta), a0) - a0
        assert np.max(np.abs(step)) <= 3 * MAX_ANGLE_STEP + 1e-12, delta
        moved += list(step)
    assert max(moved) == pytest.approx(3 * MAX_ANGLE_STEP) and \
        min(moved) == pytest.approx(-3 * MAX_ANGLE_STEP)


# -- controllers: the call --------------------------------------------------------------------------
def test_call_records_its_layers_and_hands_the_rolling_velocity_on():
    """v = R (W_omega_y, -W_omega_x) (rolling), p the tracker; first call: a_cmd = a_plan u +
    k_vel e + k_int e T with e = v_cmd - v, below a_max; delta = offset_for(a_cmd)."""
    seen = []

    class Mine(HeadingSpeedController):
        def velocity_command(self, t, p, v):
            seen.append(np.array(v))
            return super().velocity_command(t, p, v)

    g = Gains()
    ctrl = Mine(0.25, 0.0, None, g)
    ctrl.reset(PAPER, R0)
    obs = _obs(t=1.0)
    ctrl(obs)
    W_w = R0 @ obs.gyro
    v = PAPER.R * np.array([W_w[1], -W_w[0]])
    assert np.allclose(seen[0], v, rtol=0, atol=1e-15)
    v_cmd = np.array([g.a_plan * 1.0, 0.0])
    e = v_cmd - v
    a_cmd = np.array([g.a_plan, 0.0]) + g.k_vel * e + g.k_int * e / g.rate_hz
    assert np.linalg.norm(a_cmd) < g.a_max
    last = ctrl.last
    assert set(last) == {"v_cmd", "v_est", "p_est", "a_cmd", "delta"}
    assert np.allclose(last["v_cmd"], v_cmd, rtol=0, atol=1e-15)
    assert np.allclose(last["v_est"], v, rtol=0, atol=1e-15)
    assert np.array_equal(last["p_est"], obs.tracker[:2])
    assert np.allclose(last["a_cmd"], a_cmd, rtol=0, atol=1e-15)
    assert np.allclose(last["delta"], ctrl.offset_for(R0, obs.alpha, a_cmd), rtol=0, atol=1e-15)


def test_torques_are_clipped_at_tau_max_both_ways():
    free = HeadingSpeedController(0.25, gains=Gains(tau_max=1e6))
    capped = HeadingSpeedController(0.25, gains=Gains(tau_max=1e-3))
    for c in (free, capped):
        c.reset(PAPER, R0)
    obs = _obs()
    tau = free(obs)
    assert tau.max() > 1e-3 and tau.min() < -1e-3
    assert np.array_equal(capped(obs), np.clip(tau, -1e-3, 1e-3))


# -- the reference controllers' settings and commands -----------------------------------------------
def test_heading_controller_defaults_and_settings():
    g = Gains(k_line=0.9, a_plan=0.125)
    ctrl = HeadingSpeedController(0.25, gains=g)
    assert ctrl.gains is g
    ctrl.reset(PAPER, R0)
    v_cmd, a_ff = ctrl.velocity_command(10.0, np.array([1.0, 0.3]), np.zeros(2))
    assert np.allclose(v_cmd, [0.25, 0.0], rtol=0, atol=1e-15)  # heading 0, no line
    # the ramp ends when a_plan t reaches the speed: no feed-forward from then on
    assert np.allclose(ctrl.velocity_command(2.0, np.zeros(2), np.zeros(2))[1], 0.0, atol=0)
    assert np.allclose(ctrl.velocity_command(1.99, np.zeros(2), np.zeros(2))[1], [0.125, 0.0],
                       rtol=0, atol=1e-15)
    still = HeadingSpeedController(0.0)
    still.reset(PAPER, R0)
    assert np.array_equal(still.velocity_command(1.0, np.zeros(2), np.zeros(2))[0], [0.0, 0.0])
    on_line = HeadingSpeedController(0.25, 0.0, (0.0, 0.1, 1.0), g)  # a 3-d origin: its x, y
    on_line.reset(PAPER, R0)
    v_cmd, _ = on_line.velocity_command(10.0, np.array([1.0, 0.0]), np.zeros(2))
    assert np.allclose(v_cmd, [0.25, 0.9 * 0.1], rtol=0, atol=1e-15)


def _trapezoid(t, D, a, vmax):
    v = min(vmax, math.sqrt(a * D))
    t1, t_end = v / a, v / a + D / v
    if t < t1:
        return 0.5 * a * t * t, a * t, a
    if t < D / v:
        return 0.5 * a * t1 * t1 + v * (t - t1), v, 0.0
    if t < t_end:
        r = t_end - t
        return D - 0.5 * a * r * r, a * r, -a
    return D, 0.0, 0.0


def test_point_to_point_from_off_the_origin_and_on_a_triangle():
    g = Gains(k_pos=0.6)
    ctrl = PointToPointController((0.4, -0.1), 0.25, g)
    assert ctrl.gains is g
    ctrl.reset(PAPER, R0)
    p0 = np.array([0.3, -0.2])
    ctrl.velocity_command(0.5, p0, np.zeros(2))  # latches p0 and t0 = 0.5
    d = np.array([0.1, 0.1])
    D = math.hypot(*d)  # 0.14: a triangle, peak sqrt(a_plan D) < 0.25
    u = d / D
    for tau in (0.3, 1.0, 1.4, 2.0, 2.6, 3.0, 5.0):
        s, sd, sdd = _trapezoid(tau, D, g.a_plan, 0.25)
        assert ctrl.profile(tau) == pytest.approx((s, sd, sdd), abs=1e-15), tau
        p = np.array([0.35, -0.15])
        v_cmd, a_ff = ctrl.velocity_command(0.5 + tau, p, np.zeros(2))
        assert np.allclose(v_cmd, sd * u + 0.6 * (p0 + s * u - p), rtol=0, atol=1e-14), tau
        assert np.allclose(a_ff, sdd * u, rtol=0, atol=1e-15), tau


def test_point_to_point_at_distance_one_and_its_phase_changes():
    """a_plan 0.125, speed 0.25, D = 1: up until 2 s, cruise until 4 s, rest from 6 s; at each
    change the new phase holds (the acceleration of the period that starts there)."""
    ctrl = PointToPointController((1.0, 0.0), 0.25, Gains(a_plan=0.125))
    ctrl.velocity_command(0.0, np.zeros(2), np.zeros(2))  # no reset needed for the reference
    assert ctrl.profile(2.0) == (0.25, 0.25, 0.0)
    assert ctrl.profile(4.0) == (0.75, 0.25, -0.125)
    assert ctrl.profile(6.0) == (1.0, 0.0, 0.0)
    v_cmd, a_ff = ctrl.velocity_command(1.0, np.array([0.05, 0.01]), np.zeros(2))
    s, sd, sdd = _trapezoid(1.0, 1.0, 0.125, 0.25)
    want = sd * np.array([1.0, 0.0]) + ctrl.gains.k_pos * (np.array([s, 0.0]) - [0.05, 0.01])
    assert np.allclose(v_cmd, want, rtol=0, atol=1e-15)
    assert np.allclose(a_ff, [sdd, 0.0], rtol=0, atol=1e-15)
    half = PointToPointController((0.5, 0.0), 0.25, Gains(a_plan=0.125))  # D = 0.5 < 1
    half.velocity_command(0.0, np.zeros(2), np.zeros(2))
    v_cmd, _ = half.velocity_command(1.0, np.zeros(2), np.zeros(2))
    s, sd, _ = _trapezoid(1.0, 0.5, 0.125, 0.25)
    assert np.allclose(v_cmd, [sd + half.gains.k_pos * s, 0.0], rtol=0, atol=1e-15)


def test_point_to_point_already_at_the_goal_holds_it():
    ctrl = PointToPointController((0.3, -0.2), 0.25)
    ctrl.reset(PAPER, R0)
    ctrl.velocity_command(0.01, np.array([0.3, -0.2]), np.zeros(2))
    v_cmd, a_ff = ctrl.velocity_command(1.0, np.array([0.5, -0.1]), np.zeros(2))
    assert np.allclose(v_cmd, 0.6 * np.array([-0.2, -0.1]), rtol=0, atol=1e-15)
    assert a_ff.shape == (2,) and np.array_equal(a_ff, [0.0, 0.0])


def test_point_to_point_refuses_a_goal_of_three_numbers():
    with pytest.raises(ValueError):
        PointToPointController((1.0, 0.4, 0.0), 0.25)


# -- the loop ---------------------------------------------------------------------------------------
W = np.array([0.1, 0.2, 0.3])


class _Plant(PlantBase):
    """Rolls nothing: reports a state made of t, records each advance, fails when told."""

    name = "standin"

    def __init__(self, fail_after=None):
        self.t, self.log, self.fail_after = 0.0, [], fail_after

    def advance(self, tau, duration):
        if self.fail_after is not None and len(self.log) >= 2 * self.fail_after:
            raise CrossvalError("planted failure")
        self.log.append((np.array(tau, dtype=float), duration))
        self.t += duration

    def state(self):
        t = self.t
        return FloatingState(t, [0.1 * t, 0.0, 1.0], R0, [0.1, 0.0, 0.0], W,
                             t * np.array([1.0, 2.0, 3.0, 4.0]), [1.0, 2.0, 3.0, 4.0])

    def settings(self):
        return {"dt": 0.0, "planted": 1}


class _Ctrl:
    """Commands (t, -t, 0.5, 0) at the tick t, as a column; remembers what reset gave."""

    def __init__(self, rate_hz=100.0):
        self.rate_hz = rate_hz

    def reset(self, params, W_R_B0):
        self.W_R_B0 = W_R_B0

    def __call__(self, obs):
        return np.array([[obs.t], [-obs.t], [0.5], [0.0]])


def _command(t):
    return np.array([t, -t, 0.5, 0.0])


def _push(t):
    return np.array([[0.0], [t], [0.0], [1.0]])


def test_loop_holds_the_last_command_plus_the_disturbance_over_each_period():
    plant, ctrl = _Plant(), _Ctrl()
    start = time.perf_counter()
    run = run_closed_loop(plant, ctrl, params=PAPER, W_R_B0=np.eye(3, dtype=int), t_end=0.05,
                          disturbance=_push, g_W=[0, 0, -10])
    elapsed = time.perf_counter() - start
    T, h = 0.01, SensorSpec().imu_window
    assert ctrl.W_R_B0.dtype == np.float64
    assert len(plant.log) == 10
    for k in range(1, 6):
        want = (np.zeros(4) if k == 1 else _command((k - 1) * T)) + _push((k - 1) * T).ravel()
        for half, duration in zip(plant.log[2 * k - 2:2 * k], (T - h, h)):
            assert np.allclose(half[0], want, rtol=0, atol=1e-15), k
            assert half[1] == pytest.approx(duration, abs=1e-15)
    assert np.array_equal(run.tau[0], np.zeros(4))
    for k in range(1, 6):
        assert np.allclose(run.tau[k], _command(k * T), rtol=0, atol=1e-15)
    assert run.model == "" and run.scenario == ""
    assert np.allclose(run.t, np.arange(6) * T, rtol=0, atol=1e-15)
    for name in ("t", "W_p", "W_v", "W_R_B", "B_omega", "alpha", "alpha_d", "obs", "tau"):
        assert getattr(run, name).dtype == np.float64, name
    assert np.array_equal(run.W_R_B, np.tile(R0, (6, 1, 1)))
    assert np.array_equal(run.B_omega, np.tile(W, (6, 1)))
    assert np.allclose(run.alpha, run.t[:, None] * [1, 2, 3, 4], rtol=0, atol=1e-15)
    assert np.array_equal(run.alpha_d, np.tile([1.0, 2.0, 3.0, 4.0], (6, 1)))
    assert run.settings == {"dt": 0.0, "planted": 1, "control_rate_hz": 100.0,
                            "sensors": SensorSpec().as_dict(), "gravity": [0.0, 0.0, -10.0]}
    assert all(isinstance(x, float) for x in run.settings["gravity"])
    assert set(run.meta) == {"wall_time_s", "stopped"} and run.meta["stopped"] is None
    assert 0.0 < run.meta["wall_time_s"] <= elapsed


def test_a_plant_failure_keeps_exactly_the_ticks_before_it():
    run = run_closed_loop(_Plant(fail_after=3), _Ctrl(), params=PAPER, W_R_B0=R0, t_end=0.1)
    assert run.stopped == "planted failure"
    assert len(run.t) == 4 and np.all(np.isfinite(run.t)) and np.all(np.isfinite(run.W_p))
    assert np.all(np.isfinite(run.obs[1:])) and np.all(np.isfinite(run.tau))


def test_loop_settings_at_their_edges():
    def go(ctrl=None, **kw):
        return run_closed_loop(_Plant(), ctrl or _Ctrl(), params=PAPER, W_R_B0=R0, **kw)

    class NoRate:
        def reset(self, params, W_R_B0):
            pass

    with pytest.raises(ParameterError, match="rate_hz"):
        go(NoRate(), t_end=0.1)
    assert len(go(_Ctrl(rate_hz=0.5), t_end=4.0).t) == 3  # a rate below 1 Hz
    with pytest.raises(ParameterError, match="imu_window"):
        go(t_end=0.1, sensors=SensorSpec(imu_window=0.01))  # a window of the whole period
    assert len(go(t_end=0.01).t) == 2  # one period
    assert len(go(_Ctrl(rate_hz=4.0), t_end=1.0).t) == 5  # n T = t_end exactly
    with pytest.raises(ParameterError, match="t_end"):
        go(t_end=0.1 + 5e-10)  # 5e-10 s over 10 periods: more than 1e-9 of t_end


def test_a_non_finite_disturbance_is_named_with_its_time():
    def bad(t):
        return np.full(4, np.nan) if t > 0.005 else np.zeros(4)

    with pytest.raises(ParameterError, match=r"^disturbance: non-finite torque at t = 0.01 s$"):
        run_closed_loop(_Plant(), _Ctrl(), params=PAPER, W_R_B0=R0, t_end=0.05, disturbance=bad)


# -- scenarios ----------------------------------------------------------------------------------------
def test_the_pulse_covers_2_to_2_3_s_half_open():
    d = SCENARIOS["disturbance"].disturbance
    assert np.array_equal(d(2.0), [0.3, 0.0, -0.3, 0.0])
    assert np.array_equal(d(2.3), np.zeros(4))


def test_an_unknown_scenario_lists_the_known_ones():
    with pytest.raises(ParameterError, match="known: line, turn, stop, disturbance$"):
        get_closed_loop_scenario("nope")


def test_a_scenarios_controller_takes_the_given_gains():
    g = Gains(k_vel=0.7)
    for sc in SCENARIOS.values():
        assert sc.controller(g).gains is g
        assert sc.controller().gains == Gains()


class _Anon:
    """A model without a name: the run is named after its class."""

    def __init__(self):
        self.options, self.plant = None, None

    def closed_loop_plant(self, q0, qd0, **options):
        self.options, self.plant = options, _Plant()
        return self.plant


class _Constant:
    rate_hz = 100.0

    def reset(self, params, W_R_B0):
        pass

    def __call__(self, obs):
        return np.array([0.0, 0.01, 0.0, 0.0])


def test_run_scenario_hands_on_its_disturbance_sensors_and_names():
    model = _Anon()
    spec = SensorSpec(gyro_std=1e-3, seed=4)
    run = run_scenario("disturbance", model, PAPER, controller=_Constant(), sensors=spec,
                       t_end=2.5, plant_options={"dt": 1e-4})
    assert model.options == {"dt": 1e-4}
    assert run.model == "_Anon" and run.scenario == "disturbance"
    assert run.settings["sensors"] == spec.as_dict()
    assert run.meta["scenario_kind"] == "disturbance"
    assert run.meta["scenario_extra"] == {"speed": 0.25, "heading": 0.0, "pulse_start": 2.0}
    applied = [tau for tau, _ in model.plant.log[::2]]  # period k's torque, k = 1..250
    for k, tau in enumerate(applied, start=1):
        t = (k - 1) * 0.01
        pulse = [0.3, 0.0, -0.3, 0.0] if 2.0 <= t + 1e-9 and t < 2.3 - 1e-9 else [0.0] * 4
        want = np.array(pulse) + (0.0 if k == 1 else np.array([0.0, 0.01, 0.0, 0.0]))
        assert np.allclose(tau, want, rtol=0, atol=1e-15), k


def test_a_models_name_is_loaded_for_the_runs_parameters(monkeypatch):
    import crossval.closedloop.plants as plants
    import crossval.closedloop.scenarios as scenarios

    asked = []

    def load(model, params=PAPER):
        asked.append((model, params))
        return _Anon()

    monkeypatch.setattr(scenarios, "as_model", load)
    monkeypatch.setattr(plants, "as_model", load)
    run_scenario("line", "standin", PROTOTYPE, controller=_Constant(), t_end=0.02)
    assert asked[0] == ("standin", PROTOTYPE)
    asked.clear()
    plants.open_plant("standin", PROTOTYPE, np.zeros(9), np.zeros(9))
    assert asked == [("standin", PROTOTYPE)]


# -- sensors --------------------------------------------------------------------------------------------
def test_a_missing_imu_offset_component_is_a_parameter_error():
    with pytest.raises(ParameterError, match="imu_offset"):
        SensorSpec(imu_offset=(None, 0.1, 0.3))


def test_sensor_spec_as_dict_is_its_fields_with_the_offset_as_a_list():
    d = SensorSpec(imu_offset=(0.1, 0.2, 0.3)).as_dict()
    assert set(d) == {"imu_offset", "imu_window", "encoder_std", "encoder_rate_std", "gyro_std",
                      "accel_std", "tracker_std", "seed"}
    assert d["imu_offset"] == [0.1, 0.2, 0.3] and isinstance(d["imu_offset"], list)


def test_noise_is_std_times_the_seeded_normals_in_the_documented_order():
    before = FloatingState(0.0, [0, 0, 1], R0, [0, 0, 0], W, np.zeros(4), np.zeros(4))
    now = FloatingState(1e-3, [0.1, 0, 1], R0, [0.01, 0, 0], W, np.ones(4), np.ones(4))
    stds = (1e-3, 2e-3, 3e-3, 4e-3, 5e-3)
    spec = SensorSpec(encoder_std=stds[0], encoder_rate_std=stds[1], gyro_std=stds[2],
                      accel_std=stds[3], tracker_std=stds[4], seed=7)
    clean = Sensors(SensorSpec(), 1.0, [0, 0, -9.81]).measure(before, now).vector()
    noisy = Sensors(spec, 1.0, [0, 0, -9.81]).measure(before, now).vector()
    rng = np.random.default_rng(7)
    want = np.concatenate([std * rng.standard_normal(n) for std, n in zip(stds, (4, 4, 3, 3, 3))])
    assert np.allclose(noisy - clean, want, rtol=0, atol=1e-15)


def test_a_command_exactly_at_a_max_is_not_capped_and_winds_the_integral():
    """The integral is frozen only while the command is capped: one whose norm equals a_max
    to the bit updates it as an uncapped one does."""
    free = HeadingSpeedController(0.25, gains=Gains(a_max=1e3))
    free.reset(PAPER, R0)
    free(_obs())
    at = HeadingSpeedController(0.25, gains=Gains(a_max=float(np.linalg.norm(free.last["a_cmd"]))))
    at.reset(PAPER, R0)
    at(_obs())
    assert np.array_equal(at.last["a_cmd"], free.last["a_cmd"])
    assert np.array_equal(at._integral, free._integral) and np.any(free._integral != 0)


def test_fractions_are_numbers_to_the_loop_and_the_goal():
    """A controller or disturbance returning Python Fractions, a goal of Fractions: read as the
    same float64 numbers."""
    from fractions import Fraction

    class Fractional(_Ctrl):
        def __call__(self, obs):
            return [Fraction(1, 4), Fraction(-1, 2), Fraction(0), Fraction(3, 8)]

    plant = _Plant()
    run = run_closed_loop(plant, Fractional(), params=PAPER, W_R_B0=R0, t_end=0.02,
                          disturbance=lambda t: [Fraction(1, 8)] * 4)
    assert np.array_equal(run.tau[1:], np.tile([0.25, -0.5, 0.0, 0.375], (2, 1)))
    assert np.array_equal(plant.log[2][0], [0.375, -0.375, 0.125, 0.5])
    ctrl = PointToPointController((Fraction(1), Fraction(2, 5)), 0.25)
    assert ctrl.goal.dtype == np.float64 and np.array_equal(ctrl.goal, [1.0, 0.4])
