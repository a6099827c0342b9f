"""The closed loop's parts: conventions of the floating state, sensors, plants, controllers,
the loop driver and the comparisons (crossval.closedloop)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from crossval.checks.tolerances import bound
from crossval.closedloop.compare import path_difference, sensor_differences, tracking_error
from crossval.closedloop.controllers import (
    CentreOfMassShift,
    Gains,
    HeadingSpeedController,
    PointToPointController,
)
from crossval.closedloop.loop import run_closed_loop
from crossval.closedloop.plants import LagrangianPlant
from crossval.closedloop.scenarios import get_closed_loop_scenario, initial_state, run_scenario
from crossval.closedloop.sensors import Sensors, SensorSpec, specific_force
from crossval.closedloop.study import assemble, model_run
from crossval.engines import get_engine
from crossval.errors import CrossvalError, ParameterError, SingularConfiguration
from crossval.foundations.conventions import FloatingState, euler_zxz_to_matrix, so3_exp
from crossval.foundations.params import PAPER, bob_positions

RNG = np.random.default_rng(20161)


# -- conventions -----------------------------------------------------------------------------------
@pytest.mark.parametrize("k", range(5))
def test_floating_state_round_trips_paper_coordinates(k):
    q = np.concatenate([RNG.uniform(-3, 3, 1), RNG.uniform(0.3, 2.8, 1), RNG.uniform(-3, 3, 1),
                        RNG.normal(size=2), RNG.uniform(-3, 3, 4)])
    qd = RNG.normal(size=9)
    s = FloatingState.from_paper(q, qd, PAPER.R, t=0.5)
    q2, qd2 = s.to_paper()
    assert np.max(np.abs(q2 - q)) < 1e-12 and np.max(np.abs(qd2 - qd)) < 1e-12
    assert s.W_p[2] == PAPER.R and s.W_v[2] == 0.0
    # the point velocity is v + omega x r in the world frame
    r_B = RNG.normal(size=3)
    expect = s.W_v + np.cross(s.W_R_B @ s.B_omega, s.W_R_B @ r_B)
    assert np.max(np.abs(s.point_velocity(r_B) - expect)) < 1e-15


@pytest.mark.parametrize("w", [np.zeros(3), np.array([1e-9, -2e-9, 3e-9]),
                               np.array([0.3, -0.2, 0.1]), np.array([2.0, 1.0, -2.5])])
def test_so3_exp_is_scipys_rotation(w):
    assert np.max(np.abs(so3_exp(w) - Rotation.from_rotvec(w).as_matrix())) < 1e-14


# -- sensors ---------------------------------------------------------------------------------------
def _state(t, R=None, w=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0)):
    return FloatingState(t, [0, 0, 1], np.eye(3) if R is None else R, v, w, np.zeros(4), np.zeros(4))


def test_accelerometer_at_rest_reads_gravity_up_in_the_body_frame():
    R = euler_zxz_to_matrix(0.3, 1.1, -0.4)
    f = specific_force(_state(0.0, R), _state(1e-3, R), np.array([0.2, 0.1, 0.3]),
                       np.array([0.0, 0.0, -9.81]))
    assert np.max(np.abs(f - R.T @ np.array([0.0, 0.0, 9.81]))) < 1e-14


def test_accelerometer_reads_the_mean_acceleration_of_its_point():
    # the centre accelerating at 2 along x for 1 ms: +2 x on top of gravity
    f = specific_force(_state(0.0), _state(1e-3, v=(2e-3, 0, 0)), np.zeros(3),
                       np.array([0.0, 0.0, -9.81]))
    assert np.max(np.abs(f - [2.0, 0.0, 9.81])) < 1e-12
    with pytest.raises(ParameterError, match="window"):
        specific_force(_state(1e-3), _state(1e-3), np.zeros(3), np.zeros(3))


def test_sensor_noise_is_seeded_and_off_by_default():
    before, now = _state(0.0), _state(1e-3, w=(0.1, 0.2, 0.3))
    clean = Sensors(SensorSpec(), 1.0, [0, 0, -9.81]).measure(before, now)
    assert np.array_equal(clean.gyro, [0.1, 0.2, 0.3])
    a = Sensors(SensorSpec(gyro_std=0.01, seed=3), 1.0, [0, 0, -9.81]).measure(before, now)
    b = Sensors(SensorSpec(gyro_std=0.01, seed=3), 1.0, [0, 0, -9.81]).measure(before, now)
    c = Sensors(SensorSpec(gyro_std=0.01, seed=4), 1.0, [0, 0, -9.81]).measure(before, now)
    assert np.array_equal(a.vector(), b.vector()) and not np.array_equal(a.gyro, c.gyro)
    assert np.array_equal(a.alpha, clean.alpha)  # only the noisy channel changes


@pytest.mark.parametrize("kw, field", [({"imu_offset": (1, 2)}, "imu_offset"),
                                       ({"imu_window": 0.0}, "imu_window"),
                                       ({"gyro_std": -1.0}, "gyro_std"),
                                       ({"accel_std": float("nan")}, "accel_std")])
def test_bad_sensor_spec_is_one_line(kw, field):
    with pytest.raises(ParameterError, match=field):
        SensorSpec(**kw)


# -- controllers -----------------------------------------------------------------------------------
def test_start_state_hangs_the_bobs_with_the_centre_of_mass_below_the_centre():
    q0, qd0, R0 = initial_state(get_closed_loop_scenario("line"), PAPER)
    c = PAPER.m * bob_positions(PAPER, q0[5:]).sum(axis=0) / PAPER.total_mass
    W_c = R0 @ c
    assert np.max(np.abs(W_c[:2])) < 1e-12 and W_c[2] < -0.3


def test_gravity_feed_forward_is_the_potentials_gradient():
    ctrl = CentreOfMassShift()
    R = euler_zxz_to_matrix(0.4, 1.2, -0.7)
    ctrl.reset(PAPER, R)
    a = RNG.uniform(-3, 3, 4)

    def U(al):
        return PAPER.m * PAPER.g * sum((R @ p)[2] for p in bob_positions(PAPER, al))

    num = [(U(a + 1e-6 * e) - U(a - 1e-6 * e)) / 2e-6 for e in np.eye(4)]
    assert np.max(np.abs(ctrl.gravity_torque(R, a) - num)) < 1e-8


def test_offset_points_along_the_commanded_acceleration_and_angles_reach_it():
    ctrl = CentreOfMassShift()
    R = euler_zxz_to_matrix(0.0, math.pi / 2, 0.0)
    ctrl.reset(PAPER, R)
    a0 = ctrl.hanging_angles(R, np.zeros(2))
    delta = ctrl.offset_for(R, a0, np.array([0.2, 0.0]))
    assert delta[0] > 0 and abs(delta[1]) < 0.1 * delta[0]
    a = ctrl.angles_for(R, delta, a0)
    assert np.max(np.abs(ctrl.com_offset(R, a)[:2] - delta)) < 1e-6


def test_controller_geometry_is_the_parameters_own():
    """The controller's precomputed bob positions, their rates and its inertia about the centre
    are the parameter functions' (bob_positions, expected_facts)."""
    from crossval.closedloop.controllers import _sq
    from crossval.engines.base import expected_facts

    ctrl = CentreOfMassShift()
    R = euler_zxz_to_matrix(0.4, 1.2, -0.7)
    ctrl.reset(PAPER, R)
    for _ in range(20):
        a = RNG.uniform(-4, 4, 4)
        assert np.max(np.abs(ctrl.bobs(a) - bob_positions(PAPER, a))) < 1e-15
        num = np.array([(bob_positions(PAPER, a + 1e-6 * e) - bob_positions(PAPER, a - 1e-6 * e))
                        [i] / 2e-6 for i, e in enumerate(np.eye(4))])
        assert np.max(np.abs(ctrl.bob_rates(a) - num)) < 1e-9
        # offset_for against its formula written with expected_facts' inertia
        a_cmd = RNG.uniform(-0.3, 0.3, 2)
        mt = PAPER.total_mass
        I_O = R @ expected_facts(PAPER, a).inertia @ R.T
        c = R @ (PAPER.m * bob_positions(PAPER, a).sum(axis=0)) / mt
        I_P = I_O - mt * (_sq(c) - _sq(c + PAPER.R * np.array([0.0, 0.0, 1.0])))
        tau = I_P[:2, :2] @ (np.array([-a_cmd[1], a_cmd[0]]) / PAPER.R)
        want = np.array([tau[1], -tau[0]]) / (mt * PAPER.g)
        assert np.max(np.abs(ctrl.offset_for(R, a, a_cmd) - want)) < 1e-15


def test_pseudo_inverse_is_numpys():
    from crossval.closedloop.controllers import _pinv_rows

    for k in range(200):
        J = RNG.normal(size=(2, 4))
        if k % 4 == 1:  # nearly dependent rows: numpy's SVD path
            J[1] = J[0] * 0.5 + 10.0 ** RNG.uniform(-12, -3) * RNG.normal(size=4)
        if k % 4 == 2:  # a zero row
            J[1] = 0.0
        want = np.linalg.pinv(J, rcond=1e-6)
        got = _pinv_rows(J)
        assert np.max(np.abs(got - want)) <= 1e-10 * max(1.0, np.max(np.abs(want))), k
    assert np.array_equal(_pinv_rows(np.zeros((2, 4))), np.zeros((4, 2)))


@pytest.mark.parametrize("make, field", [
    (lambda: Gains(k_vel=0.0), "k_vel"), (lambda: Gains(rate_hz=float("inf")), "rate_hz"),
    (lambda: HeadingSpeedController(-1.0), "speed"),
    (lambda: PointToPointController((0.0, float("nan")), 0.2), "goal"),
    (lambda: PointToPointController((0.0, 1.0), 0.0), "speed")])
def test_bad_controller_settings_are_one_line(make, field):
    with pytest.raises(ParameterError, match=field):
        make()


# -- plants ----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def engines():
    out = {name: get_engine(name) for name in ("pinocchio", "mujoco", "pybullet", "drake")}
    yield out
    for e in out.values():
        e.close()


def _torque_start():
    q0 = np.array([0.2, 1.1, -0.3, 0.0, 0.0, 0.4, -0.2, 0.9, 1.3])
    qd0 = np.array([0.1, -0.2, 0.3, 0.0, 0.0, 0.5, -0.4, 0.2, 0.1])
    return q0, qd0, np.array([0.05, -0.03, 0.02, 0.01])


# PyBullet keeps its contact solver's warm start across a reset of the body's state: the plant
# started after a simulate of the same model ends 1.2e-8 (q) and 1.1e-5 (qd) away from it;
# every other engine repeats its simulate to round-off
@pytest.mark.parametrize("name, bound_, bound_d", [
    ("pinocchio", 1e-11, 1e-10), ("mujoco", 1e-12, 1e-11), ("pybullet", 1e-7, 1e-4),
    ("drake", 1e-12, 1e-11)])
def test_plant_is_the_engines_own_simulation(engines, name, bound_, bound_d):
    """A plant advanced with constant torque ends where the adapter's simulate ends (the same
    integrator or stepping, so a frame or order mistake in state() shows at once)."""
    eng = engines[name]
    q0, qd0, tau = _torque_start()
    tr = eng.simulate((q0, qd0), t_end=0.2, tau=tau, n_samples=3)
    plant = eng.closed_loop_plant(q0, qd0)
    plant.advance(tau, 0.1)
    plant.advance(tau, 0.1)
    q, qd = plant.state().to_paper()
    plant.close()
    assert abs(plant.state().t - 0.2) < 1e-12
    assert np.max(np.abs(q - tr.q[-1])) < bound_ and np.max(np.abs(qd - tr.qd[-1])) < bound_d


def test_lagrangian_plant_matches_its_simulate():
    from crossval import lagrangian

    q0, qd0, tau = _torque_start()
    tr = lagrangian.simulate((q0, qd0), t_end=0.2, tau=tau, n_samples=3)
    plant = LagrangianPlant(PAPER, q0, qd0)
    plant.advance(tau, 0.2)
    q, qd = plant.state().to_paper()
    assert np.max(np.abs(q - tr.q[-1])) < 1e-12 and np.max(np.abs(qd - tr.qd[-1])) < 1e-11
    # in 20 advances (a restart each): the same state
    pieces = LagrangianPlant(PAPER, q0, qd0)
    for _ in range(20):
        pieces.advance(tau, 0.01)
    q2, qd2 = pieces.state().to_paper()
    assert np.max(np.abs(q2 - tr.q[-1])) < 1e-12 and np.max(np.abs(qd2 - tr.qd[-1])) < 1e-11
    assert pieces.nfev <= 20 * 14  # no dense output (3 more per step) and no event function


def test_plant_refuses_a_duration_off_its_step(engines):
    q0, qd0, _ = initial_state(get_closed_loop_scenario("line"), PAPER)
    plant = engines["mujoco"].closed_loop_plant(q0, qd0)
    with pytest.raises(ParameterError, match=r"mujoco plant: duration 0.00015 s is not a whole"):
        plant.advance(np.zeros(4), 1.5e-4)
    plant.close()


def test_lagrangian_plant_names_the_time_of_a_gimbal_lock():
    q0 = np.array([0.0, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    qd0 = np.array([0.0, -10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    plant = LagrangianPlant(PAPER, q0, qd0)
    with pytest.raises(SingularConfiguration, match=r"gimbal lock .* between t = 0 and 0.2 s"):
        plant.advance(np.zeros(4), 0.2)


# -- the loop --------------------------------------------------------------------------------------
class _Failing(LagrangianPlant):
    def advance(self, tau, duration):
        if self._t > 0.05:
            raise CrossvalError("planted failure at t = 0.05 s")
        super().advance(tau, duration)


def test_loop_records_a_plant_failure_and_the_check_fails():
    sc = get_closed_loop_scenario("line")
    q0, qd0, R0 = initial_state(sc, PAPER)
    run = run_closed_loop(_Failing(PAPER, q0, qd0), sc.controller(), params=PAPER, W_R_B0=R0,
                          t_end=0.2, model_name="lagrangian", scenario="line")
    assert run.stopped == "planted failure at t = 0.05 s" and len(run.t) < 21
    out = assemble("line", {"lagrangian": (run, 0.0)})
    done = [r for r in out["results"] if r["quantity"] == "closed_loop_completed"]
    assert len(done) == 1 and not done[0]["passed"]


@pytest.mark.parametrize("kw, field", [({"t_end": 0.205}, "t_end"), ({"t_end": 0.2, "rate": 0}, "rate_hz"),
                                       ({"t_end": 0.2, "rate": 2000}, "imu_window")])
def test_bad_loop_settings_are_one_line(kw, field):
    sc = get_closed_loop_scenario("line")
    q0, qd0, R0 = initial_state(sc, PAPER)
    ctrl = sc.controller()
    if "rate" in kw:
        ctrl.rate_hz = kw["rate"]
    with pytest.raises(ParameterError, match=field):
        run_closed_loop(LagrangianPlant(PAPER, q0, qd0), ctrl, params=PAPER, W_R_B0=R0,
                        t_end=kw["t_end"])


def test_a_controller_returning_nan_is_named():
    sc = get_closed_loop_scenario("line")
    q0, qd0, R0 = initial_state(sc, PAPER)

    class Bad(HeadingSpeedController):
        def __call__(self, obs):
            return np.full(4, np.nan)

    with pytest.raises(CrossvalError, match=r"controller: non-finite torque .* t = 0.01 s"):
        run_closed_loop(LagrangianPlant(PAPER, q0, qd0), Bad(0.2), params=PAPER, W_R_B0=R0,
                        t_end=0.1)


# -- comparisons -----------------------------------------------------------------------------------
def test_differences_are_read_per_channel_and_path(engines):
    ref, _ = model_run("line", "pinocchio", engines["pinocchio"], PAPER)
    other = copy.deepcopy(ref)
    other.obs[1:, 8:11] += np.array([0.0, 3e-3, 0.0])  # gyro y
    other.obs[1:, 0] += 2 * math.pi + 1e-3  # an encoder a turn and 1e-3 away
    other.W_p[:, 1] += 4e-3
    d = sensor_differences(other, ref)
    assert abs(d["gyro"] - 3e-3) < 1e-12 and abs(d["encoder"] - 1e-3) < 1e-9
    assert d["accel"] == 0.0 and d["tracker"] == 0.0
    assert abs(path_difference(other, ref) - 4e-3) < 1e-12


def test_heading_controller_tracks_the_line_on_both_exact_models(engines):
    """The done-when's figure: the cross-track error on the exact models after 3 s, and the
    Lagrangian's closed loop within its rows of the reference's."""
    ref, _ = model_run("line", "pinocchio", engines["pinocchio"], PAPER)
    lag, _ = model_run("line", "lagrangian", "lagrangian", PAPER)
    for run in (ref, lag):
        assert run.stopped is None
        e = tracking_error(run)
        assert e["cross_track_max"] <= bound("closed_loop_tracking", "*", "line")
        assert e["cross_track_max"] > 1e-3  # it measures something (a planted 0 would pass)
    d = sensor_differences(lag, ref)
    for channel, value in d.items():
        assert value <= bound(f"closed_loop_{channel}", "lagrangian"), channel
    assert path_difference(lag, ref) <= bound("closed_loop_path", "lagrangian")


def test_run_scenario_accepts_a_users_controller(engines):
    calls = []

    class Mine(HeadingSpeedController):
        def __call__(self, obs):
            calls.append(obs.t)
            return super().__call__(obs)

    run = run_scenario("line", engines["mujoco"], PAPER, controller=Mine(0.1), t_end=0.1)
    assert len(calls) == 10 and abs(calls[-1] - 0.1) < 1e-12 and run.model == "mujoco"


def test_plant_options_are_checked(engines):
    from crossval.closedloop.plants import open_plant

    q0, qd0, _ = initial_state(get_closed_loop_scenario("line"), PAPER)
    with pytest.raises(ParameterError, match="integrator: unknown MuJoCo integrator 'rk5'"):
        open_plant(engines["mujoco"], PAPER, q0, qd0, integrator="rk5")
    with pytest.raises(ParameterError, match="dt"):
        open_plant(engines["pybullet"], PAPER, q0, qd0, dt=-1.0)
    with pytest.raises(ParameterError, match="lagrangian plant: no options"):
        open_plant("lagrangian", PAPER, q0, qd0, dt=1e-4)
    p = open_plant(engines["mujoco"], PAPER, q0, qd0, dt=2e-4, integrator="Euler")
    assert p.dt == 2e-4 and p.settings()["integrator"] == "EULER"
    p.close()  # restores the MJCF's
    assert engines["mujoco"].settings()["dt"] == 1e-4
    assert engines["mujoco"].settings()["integrator"] == "RK4"


def _finding_results(track: dict, passed: bool = True) -> dict:
    def model(v, path, accel, x):
        return {"tracking": {"cross_track_max": v}, "path_diff": path,
                "sensor_diff": None if path is None else {"accel": accel},
                "series": {"x": x, "y": [0.0] * len(x)}}

    return {"checks": [{"area": "closed_loop", "passed": passed}],
            "closed_loop": {"scenarios": {"line": {"kind": "line", "reference": "pinocchio", "models": {
                "pinocchio": model(track["pinocchio"], None, None, [0.0, 1.0]),
                "pybullet": model(track["pybullet"], 2e-4, 1e-3, [0.0, 1.0 + 3e-6]),
                "drake": model(track["drake"], 1e-4, 0.5, [0.0, 1.0 + 1e-6])}}}}}


def test_closed_loop_finding_reads_its_figures_from_the_results():
    from crossval.families.closed_loop.findings import closed_loop as _closed_loop

    f = _closed_loop(_finding_results({"pinocchio": 0.02, "pybullet": 0.0201, "drake": 0.02}))
    assert abs(f["figures"]["tracking_spread"] - 1e-4) < 1e-15
    assert abs(f["figures"]["tracking_spread_relative"] - 5e-3) < 1e-12
    assert f["figures"]["path_diff"] == {"pybullet": 2e-4, "drake": 1e-4}
    assert abs(f["figures"]["farthest_pair_path"] - 2e-6) < 1e-15
    assert "0.50%" in f["verdict"] and "drake's differs by up to 0.5 R/s^2" in f["evidence"]
    bad = _closed_loop(_finding_results({"pinocchio": 0.02, "pybullet": 0.02, "drake": 0.02},
                                        passed=False))
    assert bad["verdict"] == "1 closed-loop check(s) fail"
    assert _closed_loop({"checks": []}) is None
