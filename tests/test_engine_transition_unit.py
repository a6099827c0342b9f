"""Unit tests of crossval/engines/transition_.py: its input checks and messages, the central
differences on maps whose derivatives are known in closed form, the settle's threshold and
rounding, and, on the real engines (each built inside its test), the settled linearization
point against the engine's own uninterrupted run, the recorded settings and method, the locks
and damping set for the run and the engine left as it was.

Each test builds its own adapter (cheap: 0.1 to 0.6 s) so that the construction-time code of
every run is seen by the test that checks it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from crossval.errors import CrossvalError, ParameterError, SingularConfiguration
from crossval.foundations import conventions
from crossval.foundations.params import PAPER, PRESETS
from crossval.foundations.trajectory import LIFT_OFF_HEIGHT
from crossval.known import transitions as KT
from crossval.lagrangian import constraint_matrix, flow

PROTOTYPE = PRESETS["prototype"]


def _engine(name: str, params=PAPER):
    """A new adapter (skipped where its package is missing)."""
    pytest.importorskip({"mujoco": "mujoco", "pybullet": "pybullet", "drake": "pydrake"}[name])
    from crossval.engines import get_engine

    return get_engine(name, params)


def _pybullet(params=PAPER):
    """(a PyBullet adapter that is not the default client 0, a spare to close with it): a
    call that lost its physicsClientId would go to another world."""
    spare = _engine("pybullet", params)
    eng = _engine("pybullet", params)
    assert eng.cid != 0
    return eng, spare


def _close(eng) -> None:
    if hasattr(eng, "close"):
        eng.close()


def _one_line(info) -> str:
    text = str(info.value)
    assert "\n" not in text, text
    return text


# -- the pure parts ----------------------------------------------------------------------------
def test_settle_steps_round_to_the_nearest_step():
    from crossval.engines import transition_ as TR

    assert TR._settle_steps(0.02, 1e-4) == 200
    assert TR._settle_steps(2.6e-4, 1e-4) == 3  # 2.6 steps: rounded, not truncated
    assert TR._settle_steps(2.4e-4, 1e-4) == 2
    assert TR._settle_steps(0, 1e-4) == 0 and TR._settle_steps(0.0, 1e-4) == 0
    assert isinstance(TR._settle_steps(0.02, 1e-4), int)
    assert TR._settle_steps(3, 0.5) == 6  # an int number of seconds is a number


@pytest.mark.parametrize("settle", [True, "0.02", None, math.nan, math.inf, -math.inf, -1e-9])
def test_settle_must_be_finite_seconds_at_least_zero(settle):
    from crossval.engines import transition_ as TR

    with pytest.raises(ParameterError) as info:
        TR._settle_steps(settle, 1e-4)
    assert _one_line(info) == f"settle: {settle!r} must be a finite number of seconds >= 0"


def test_on_ground_up_to_the_lift_off_height():
    """Above R (1 + LIFT_OFF_HEIGHT) the centre has left the ground: the message names the
    engine, the height (9 digits), R and the time."""
    from crossval.engines import transition_ as TR

    R = 2.0
    TR._on_ground("mujoco", R * (1.0 + LIFT_OFF_HEIGHT), R, 0.02)  # at the height: on the ground
    TR._on_ground("mujoco", R - 0.1, R, 0.02)  # penetrating
    z = R * (1.0 + 1.01 * LIFT_OFF_HEIGHT)
    with pytest.raises(CrossvalError) as info:
        TR._on_ground("drake", z, R, 0.5)
    assert _one_line(info) == ("drake: the robot left the ground while settling (centre at "
                               "z = 2.0000202, R = 2, t = 0.5 s): no contact to linearize")
    assert type(info.value) is CrossvalError


def test_paper_difference_wraps_the_three_euler_angles_only():
    from crossval.engines import transition_ as TR

    plus = np.zeros(18)
    minus = np.zeros(18)
    plus[:4] = [math.pi - 0.1, -math.pi + 0.2, math.pi - 0.3, 4.0]
    minus[:4] = [-math.pi + 0.1, math.pi - 0.2, -math.pi + 0.3, -3.0]
    plus[9] = 5.0  # a rate: never wrapped
    d = TR._paper_difference(plus.copy(), minus)
    assert np.allclose(d[:3], [-0.2, 0.4, -0.6], atol=1e-12)
    assert d[3] == 7.0 and d[9] == 5.0 and not np.any(d[4:9]) and not np.any(d[10:])


def _cubic_map(P, Q, k):
    """x1 = P x + Q tau + k x^3 (elementwise cube): dx1/dx = P + 3 k diag(x^2), dx1/dtau = Q."""
    def run(x, tau):
        return P @ x + Q @ tau + k * x ** 3
    return run


def test_central_differences_of_a_known_map():
    """Second order: exact for the linear part, off by k eps^2 (f''' eps^2 / 6 with f''' = 6 k)
    on the cube's diagonal; fourth order: exact for a cubic. Every column of A and B in place."""
    from crossval.engines import transition_ as TR

    rng = np.random.default_rng(7)
    P, Q = rng.normal(size=(18, 18)), rng.normal(size=(18, 4))
    x, tau, k, eps = rng.normal(size=18) * 0.2, rng.normal(size=4), 0.5, 1e-2
    run = _cubic_map(P, Q, k)
    exact = P + 3 * k * np.diag(x ** 2)
    A2, B2 = TR.central_differences(run, x, tau, eps)
    assert A2.shape == (18, 18) and B2.shape == (18, 4)
    assert np.max(np.abs(A2 - (exact + k * eps ** 2 * np.eye(18)))) <= 1e-11
    assert np.max(np.abs(B2 - Q)) <= 1e-11
    A4, B4 = TR.central_differences(run, x, tau, eps, order=4)
    assert np.max(np.abs(A4 - exact)) <= 1e-11
    assert np.max(np.abs(B4 - Q)) <= 1e-11


def test_central_differences_take_the_wrapped_angle_difference():
    """An angle output crossing +-pi over the perturbation: its difference is the wrapped one
    (the slope 1), where a non-angle output (x, index 3) jumping by more than pi is not."""
    from crossval.engines import transition_ as TR

    def run(x, tau):
        out = np.zeros(18)
        out[0] = conventions.wrap_angle(math.pi + x[0])  # crosses the branch cut at x = 0
        out[3] = 1e3 * x[3] + 10.0 * tau[2]
        return out

    A, B = TR.central_differences(run, np.zeros(18), np.zeros(4), 1e-2)
    assert A[0, 0] == pytest.approx(1.0, abs=1e-9)
    assert A[3, 3] == pytest.approx(1e3, rel=1e-12)
    assert B[3, 2] == pytest.approx(10.0, rel=1e-12)
    A[0, 0], A[3, 3], B[3, 2] = 0.0, 0.0, 0.0
    assert not np.any(A) and not np.any(B)


def test_floating_keeps_the_engines_vertical_position_and_velocity():
    from crossval.engines import transition_ as TR

    q, qd, _ = KT.states(PAPER)["rolling"]
    x = np.r_[q, qd]
    x[3:5] = [0.3, -0.4]
    ref = conventions.paper_to_floating(x[:9], x[9:], 1.5)
    f = TR._floating(x, 1.25, -0.75, 1.5)
    assert f["W_p"].tolist() == [0.3, -0.4, 1.25]
    assert f["W_v"][2] == -0.75 and np.array_equal(f["W_v"][:2], ref["W_v"][:2])
    for key in ("quat_wxyz", "W_R_B", "B_omega", "W_omega", "alpha", "alpha_d"):
        assert np.array_equal(f[key], ref[key]), key


# -- the input checks ------------------------------------------------------------------------------
@pytest.mark.parametrize("steps", [0, -1, True, 1.0, "2", None])
def test_steps_must_be_an_integer_at_least_one(steps):
    from crossval.engines import transition_ as TR

    eng = _engine("mujoco")
    q, qd, _ = KT.states(PAPER)["rest"]
    with pytest.raises(ParameterError) as info:
        TR.transition_jacobians(eng, q, qd, steps=steps)
    assert _one_line(info) == f"steps: {steps!r} must be an integer >= 1"


def test_inputs_take_numpy_integers_and_return_the_checked_values():
    from crossval.engines import transition_ as TR

    eng = _engine("mujoco")
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    name, q1, qd1, tau1, steps, locked = TR._inputs(eng, list(q), list(qd), list(tau),
                                                    np.int64(3), False)
    assert name == "mujoco" and type(steps) is int and steps == 3 and locked is False
    assert np.array_equal(q1, q) and np.array_equal(qd1, qd) and np.array_equal(tau1, tau)
    assert TR._inputs(eng, q, np.zeros(9), np.zeros(4), 1, True)[5] is True


def test_the_engines_with_transitions_are_named():
    from crossval.engines import get_engine
    from crossval.engines import transition_ as TR

    q, qd, _ = KT.states(PAPER)["rest"]
    with pytest.raises(ParameterError) as info:
        TR.transition_jacobians(get_engine("lagrangian"), q, qd)
    assert _one_line(info) == ("engine 'lagrangian': no transition Jacobians here; engines with "
                               "them: mujoco, pybullet, drake")
    with pytest.raises(ParameterError, match="^engine None: no transition Jacobians"):
        TR.restore_is_exact(object(), q, qd)


def _slipping(q, qd, delta):
    """qd with the centre's x speed moved by delta: |A(q) qd| grows by delta (A's xd entry is
    1 on the rolling constraint's first row)."""
    out = np.array(qd, dtype=float)
    out[3] += delta
    return out


@pytest.mark.parametrize("robot, state, scale", [
    # R max(1, |rates|) + |(xd, yd)| by hand
    (PAPER, "rolling", 1.0 * math.pi / 2 + math.pi / 2),
    (PAPER, "rest", 1.0),
    (PROTOTYPE, "rest", PROTOTYPE.R),
    (PROTOTYPE, "pendulum", PROTOTYPE.R * 5.0),
    (PAPER, "slow", 1.0 * 1.0 + 0.3),
    # R = 2 rolling at 1.5 rad/s: |xd| = 3 above every rate (the rates' max is 1.5)
    (dataclasses.replace(PAPER, R=2.0), "fast", 2.0 * 1.5 + 3.0),
])
def test_the_slip_allowed_is_relative_to_the_speed_scale(robot, state, scale):
    from crossval.engines import transition_ as TR

    eng = _engine("mujoco", robot)
    if state in ("rest", "pendulum", "slow", "fast"):
        q, qd = flow.resting_state(), np.zeros(9)
        if state == "pendulum":
            qd[5] = -5.0  # the first bob's rate: no slip, but in the scale
        if state in ("slow", "fast"):
            q = np.r_[0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            v = 0.3 if state == "slow" else 3.0
            qd[2], qd[3] = -v / robot.R, v  # rolling at v
    else:
        q, qd, _ = KT.states(robot)[state]
    assert np.max(np.abs(constraint_matrix(q, robot) @ qd)) <= 1e-15
    # the bound is ROLLING_RESIDUAL x (scale + delta): delta at 0.99 and 1.01 of the root
    limit = TR.ROLLING_RESIDUAL * scale / (1 - TR.ROLLING_RESIDUAL)
    TR._inputs(eng, q, _slipping(q, qd, 0.99 * limit), np.zeros(4), 1, False)
    with pytest.raises(ParameterError) as info:
        TR._inputs(eng, q, _slipping(q, qd, 1.01 * limit), np.zeros(4), 1, False)
    text = _one_line(info)
    assert text.startswith(f"qd: the contact point slips at {1.01 * limit:.3g} (|A(q) qd|; "
                           f"allowed 1e-06 x {scale + 1.01 * limit:.3g}): not a state rolling")


def test_a_gimbal_locked_state_and_bad_shapes_are_refused_by_name():
    from crossval.engines import transition_ as TR

    eng = _engine("mujoco")
    q, qd, _ = KT.states(PAPER)["rest"]
    gimbal = q.copy()
    gimbal[1] = 0.0
    with pytest.raises(SingularConfiguration) as info:
        TR._inputs(eng, gimbal, qd, np.zeros(4), 1, False)
    assert _one_line(info).startswith("q: theta = 0 rad is at gimbal lock")
    for args, field in (((q[:8], qd, np.zeros(4)), "q"), ((q, qd[:8], np.zeros(4)), "qd"),
                        ((q, qd, np.zeros(3)), "tau")):
        with pytest.raises(ParameterError) as info:
            TR._inputs(eng, *args, 1, False)
        assert _one_line(info).startswith(f"{field}: "), str(info.value)


@pytest.mark.parametrize("eps", [True, "1e-5", 0.0, 1.0, 1, -1e-5, 2.0])
def test_eps_must_be_a_number_in_the_open_unit_interval(eps):
    from crossval.engines import transition_ as TR

    q, qd, _ = KT.states(PAPER)["rest"]
    with pytest.raises(ParameterError) as info:
        TR.transition_jacobians(_engine("mujoco"), q, qd, eps=eps)
    assert _one_line(info) == f"eps: {eps!r} must be a number in (0, 1)"


@pytest.mark.parametrize("order", [True, 1, 3, 2.5, "2"])
def test_order_must_be_two_or_four(order):
    from crossval.engines import transition_ as TR

    q, qd, _ = KT.states(PAPER)["rest"]
    with pytest.raises(ParameterError) as info:
        TR.transition_jacobians(_engine("mujoco"), q, qd, order=order)
    assert _one_line(info) == f"order: {order!r} must be 2 or 4"


# -- MuJoCo ------------------------------------------------------------------------------------------
def _mujoco_settled(eng, q, qd, tau, n):
    """The engine's own uninterrupted run: reset, paper state written, n steps of its model."""
    import mujoco

    m = eng.model
    d = mujoco.MjData(m)
    saved, eng.data = eng.data, d
    try:
        eng.set_state(q, qd)
        d.ctrl[:] = tau
        mujoco.mj_step(m, d, n)
        return d, np.concatenate(eng.paper_state())
    finally:
        eng.data = saved


def test_mujoco_one_step_at_the_settled_state():
    """x0 is the engine's own run 0.02 s (200 steps) on, bit for bit; x1 one step further; the
    method, eps, dt and settings recorded; A and B the exact flow's to the one-step bounds."""
    import mujoco

    from crossval.checks.tolerances import tolerance
    from crossval.engines import transition_ as TR

    eng = _engine("mujoco")
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    T = TR.transition_jacobians(eng, q, qd, tau)
    d, x0 = _mujoco_settled(eng, q, qd, tau, 200)
    assert np.array_equal(T.x0, x0)
    saved, eng.data = eng.data, d
    mujoco.mj_step(eng.model, d)
    x1 = np.concatenate(eng.paper_state())
    eng.data = saved
    assert np.max(np.abs(T.x1 - x1)) <= 1e-12
    assert T.method == "central differences in MuJoCo's tangent space (mjd_transitionFD's)"
    assert (T.eps, T.dt, T.steps) == (1e-6, float(eng.model.opt.timestep), 1) and T.dt == 1e-4
    assert T.settings["settle_s"] == 0.02 and T.settings["lock"] == "none"
    assert T.settings["damping"] == "params' b_motor, b_roll as dof damping"
    assert T.settings["integrator"] == "RK4"
    X = flow.exact_transition(T.x0[:9], T.x0[9:], tau, T.duration)
    e = KT.compare(T, X, flow.admissible_basis(T.x0[:9], T.x0[9:]))
    assert e["A"] <= tolerance("transition_one_step", "mujoco", "*").bound, e
    assert e["B"] <= tolerance("transition_one_step", "mujoco", "*").bound, e
    T5 = TR.transition_jacobians(eng, q, qd, tau, eps=1e-4, settle=0.0)
    assert T5.eps == 1e-4 and T5.settings["settle_s"] == 0.0
    # the eps given is the one differenced: mujoco_one_step's at that eps, not the default's
    O = TR.mujoco_one_step(eng, q, qd, tau, eps=1e-4, settle=0.0)
    assert np.array_equal(T5.A, O.A) and np.array_equal(T5.B, O.B)
    O6 = TR.mujoco_one_step(eng, q, qd, tau, settle=0.0)
    assert not np.array_equal(T5.A, O6.A)
    _, x0 = _mujoco_settled(eng, q, qd, tau, 0)
    assert np.array_equal(T5.x0, x0)


def test_mujoco_horizon_and_fourth_order_take_restored_state_differences():
    """steps > 1, or order 4, difference the restored state in paper coordinates (eps 1e-5 by
    default): the same A as the one step's tangent differences to the difference noise."""
    from crossval.engines import transition_ as TR

    eng = _engine("mujoco")
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    one = TR.transition_jacobians(eng, q, qd, tau)
    four = TR.transition_jacobians(eng, q, qd, tau, order=4)
    assert four.method == "fourth-order central differences of a restored state"
    assert four.eps == TR.EPS["mujoco"] == 1e-5 and four.steps == 1
    V = flow.admissible_basis(one.x0[:9], one.x0[9:])
    moved = np.max(np.abs(one.A @ V - V))
    assert np.max(np.abs((four.A - one.A) @ V)) <= 1e-4 * moved
    assert np.max(np.abs(four.B - one.B)) <= 1e-4 * np.max(np.abs(one.B))
    three = TR.transition_jacobians(eng, q, qd, tau, steps=3, eps=2e-5)
    assert three.method == "central differences of a restored state"
    assert (three.steps, three.eps) == (3, 2e-5)
    # order 2 is the plain central difference: (x(+eps) - x(-eps)) / (2 eps) for one column
    with TR._MujocoRuns(eng, 3, False, q) as run:
        run.settle(q, qd, tau, 200)
        e0 = np.eye(18)[9]
        col = (run(run.x_s + 2e-5 * e0, tau) - run(run.x_s - 2e-5 * e0, tau)) / 4e-5
    assert np.array_equal(three.A[3:, 9], col[3:])  # the angles' rows: wrapped, to rounding
    assert np.max(np.abs(three.A[:3, 9] - col[:3])) <= 1e-10
    assert three.duration == pytest.approx(3e-4, rel=1e-12)
    X = flow.exact_transition(three.x0[:9], three.x0[9:], tau, three.duration)
    e = KT.compare(three, X, flow.admissible_basis(three.x0[:9], three.x0[9:]))
    assert e["A"] <= 0.05 and e["B"] <= 0.05, e
    _, x3 = _mujoco_settled(eng, q, qd, tau, 203)
    assert np.max(np.abs(three.x1 - x3)) <= 1e-12


def test_mujoco_run_sets_damping_and_lock_and_restores_them():
    """Inside the run: the scratch data of the locked variant, dof damping from the params,
    the lock at a_i(0) with time constant max(LOCK_SOLREF, 2 dt); on exit all restored."""
    import mujoco

    from crossval.engines import transition_ as TR
    from crossval.engines.mujoco_ import LOCK_SOLREF

    params = dataclasses.replace(PAPER, b_motor=0.125, b_roll=0.0625)
    eng = _engine("mujoco", params)
    model, data = eng.model, eng.data
    lm = eng._locked_variant()[0]
    lm.opt.timestep = 3e-4  # 2 dt = 6e-4 above LOCK_SOLREF's 2e-4
    q0 = flow.resting_state()
    before = (lm.dof_damping.copy(), lm.eq_data.copy(), lm.eq_solref.copy())
    with TR._MujocoRuns(eng, 2, True, q0) as run:
        assert run.m is lm and eng.model is lm and eng.data is run.d and run.d is not data
        assert run.dt == 3e-4
        assert np.allclose(lm.eq_solref, [[6e-4, LOCK_SOLREF[1]]] * 4, rtol=1e-15, atol=0)
        assert np.array_equal(lm.eq_data[:, 0], q0[5:] - lm.qpos0[eng._pend_qadr])
        assert np.all(lm.dof_damping[eng._pend_vadr] == 0.125)
        fv = eng._free_v
        assert lm.dof_damping[fv] == lm.dof_damping[fv + 1] == 0.0625
        assert run.settings()["lock"] == "joint equalities a_i = a_i(0)"
        assert isinstance(run.d, mujoco.MjData)
    assert eng.model is model and eng.data is data
    for a, b in zip(before, (lm.dof_damping, lm.eq_data, lm.eq_solref)):
        assert np.array_equal(a, b)
    with TR._MujocoRuns(eng, 1, False, q0) as run:
        assert run.m is model and run.dt == float(model.opt.timestep)
        assert run.settings()["lock"] == "none"
        assert np.all(model.dof_damping[eng._pend_vadr] == 0.125)
    assert not np.any(model.dof_damping)


#: Each engine's own lock, as its run records it.
LOCKS = {"mujoco": "joint equalities a_i = a_i(0)", "pybullet": "position motors",
         "drake": "Joint.Lock(context) on pendulum_1..4 (discrete step without their velocities)"}


def _tilted():
    """The resting shell with every bob 0.3 rad off its hanging angle (it swings when free)."""
    q = flow.resting_state()
    q[5:] += 0.3
    return q


@pytest.mark.parametrize("name", ["mujoco", "pybullet", "drake"])
def test_the_lock_holds_the_pendulums_and_is_released(name):
    """Locked, the bobs stay at a_i(0) through the settle (free, they swing 6.4e-5 to 7e-5 rad
    in 5 ms: measured) and the rates' own rows of A lose their identity (the lock takes the
    rate out); after the locked call a free one is bit for bit a new adapter's."""
    from crossval.engines import transition_ as TR

    if name == "pybullet":
        (eng, spare), new = _pybullet(), _engine(name)
    else:
        eng, spare, new = _engine(name), None, _engine(name)
    try:
        q = _tilted()
        T = TR.transition_jacobians(eng, q, np.zeros(9), locked=True, steps=5, settle=0.005)
        F = TR.transition_jacobians(eng, q, np.zeros(9), steps=5, settle=0.005)
        G = TR.transition_jacobians(new, q, np.zeros(9), steps=5, settle=0.005)
        assert np.max(np.abs(T.x0[5:9] - q[5:])) <= 1e-8
        assert np.max(np.abs(F.x0[5:9] - q[5:])) >= 5e-5
        assert np.max(np.abs(T.A[14:, 14:])) <= 0.2
        assert np.max(np.abs(np.diag(F.A)[14:] - 1.0)) <= 1e-5
        assert T.settings["lock"] == LOCKS[name] and F.settings["lock"] == "none"
        assert np.array_equal(F.A, G.A) and np.array_equal(F.x0, G.x0)
        assert TR.restore_is_exact(eng, q, np.zeros(9), steps=3, locked=True, settle=0.003)
    finally:
        _close(eng)
        _close(new)
        _close(spare)


def test_mujoco_model_without_four_motors_is_refused():
    import mujoco

    from crossval.engines import transition_ as TR

    eng = _engine("mujoco")
    spec = mujoco.MjSpec.from_file(str(eng.path))
    spec.delete(spec.actuators[0])
    m3 = spec.compile()
    assert (m3.na, m3.nu) == (0, 3)
    eng.model, eng.data = m3, mujoco.MjData(m3)
    with pytest.raises(ParameterError) as info:
        TR._MujocoRuns(eng, 1, False, flow.resting_state()).__enter__()
    assert _one_line(info) == ("mujoco: the model has na = 0, nu = 3; expected no activations "
                               "and 4 motors")


def test_tangent_differences_against_mjd_transitionFD_and_the_state_kept():
    """MuJoCo's own centred mjd_transitionFD under Euler (where it runs), from a rolling state
    with torques: the same A and B to the rounding over eps; the data left as it was."""
    import mujoco

    from crossval.engines import transition_ as TR

    eng = _engine("mujoco")
    m = eng.model
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    d, _ = _mujoco_settled(eng, q, qd, tau, 50)
    mujoco.mj_forward(m, d)
    before = (d.qpos.copy(), d.qvel.copy(), d.ctrl.copy(), d.qacc_warmstart.copy(), d.time)
    A, B = TR.mujoco_tangent_differences(m, d, 1e-6)
    # every step took the torques given (MuJoCo zeroes a bad control and counts a warning)
    assert d.warning[int(mujoco.mjtWarning.mjWARN_BADCTRL)].number == 0
    for a, b in zip(before, (d.qpos, d.qvel, d.ctrl, d.qacc_warmstart, d.time)):
        assert np.array_equal(a, b)
    A_mj, B_mj = np.zeros((2 * m.nv, 2 * m.nv)), np.zeros((2 * m.nv, m.nu))
    mujoco.mjd_transitionFD(m, d, 1e-6, True, A_mj, B_mj, None, None)
    assert A.shape == (20, 20) and B.shape == (20, 4)
    assert np.max(np.abs(A - A_mj)) <= 1e-6 * np.max(np.abs(A_mj - np.eye(20)))
    assert np.max(np.abs(B - B_mj)) <= 1e-6 * np.max(np.abs(B_mj))


def test_paper_map_drops_the_vertical_directions():
    """J_out^- J = I (18), and J_out^- sends MuJoCo's vertical position and velocity (the free
    joint's z) to nothing; J's rows are T, [Tq, T] at MuJoCo's dofs."""
    from crossval.engines import transition_ as TR

    eng = _engine("mujoco")
    q, qd, _ = KT.states(PAPER)["rolling"]
    q, qd = q + 0.1, qd + 0.2
    J = TR.mujoco_tangent_map(eng, q, qd)
    J_out = TR.mujoco_paper_map(eng, q, qd)
    assert J.shape == (20, 18) and J_out.shape == (18, 20)
    assert np.max(np.abs(J_out @ J - np.eye(18))) <= 1e-13
    z = eng._free_v + 2
    assert np.max(np.abs(J_out[:, [z, 10 + z]])) <= 1e-13
    T = conventions.paper_velocity_jacobian(q)
    rows = eng._nu_idx
    assert np.array_equal(J[rows, :9], T) and np.array_equal(J[[10 + r for r in rows], 9:], T)
    h = 1e-6
    Tq = np.column_stack([(conventions.paper_velocity_jacobian(q + h * e)
                           - conventions.paper_velocity_jacobian(q - h * e)) @ qd / (2 * h)
                          for e in np.eye(9)])
    assert np.max(np.abs(J[[10 + r for r in rows], :9] - Tq)) <= 1e-8
    assert not np.any(J[z]) and not np.any(J[10 + z])


def test_mujoco_one_step_with_another_integrator_and_its_errors():
    import mujoco

    from crossval.engines import transition_ as TR

    eng = _engine("mujoco")
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    T = TR.mujoco_one_step(eng, q, qd, tau, integrator="Euler", use_mjd=True, eps=2e-6,
                           settle=0.001)
    assert T.method == "mjd_transitionFD (centred)" and (T.eps, T.steps, T.dt) == (2e-6, 1, 1e-4)
    assert eng.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    _, x0 = _mujoco_settled(eng, q, qd, tau, 0)  # the reference is RK4: compare after 0 steps
    E = TR.mujoco_one_step(eng, q, qd, tau, integrator="Euler", settle=0.0)
    assert np.array_equal(E.x0, x0) and E.method.startswith("central differences in MuJoCo")
    assert E.eps == TR.MUJOCO_EPS and E.settings["lock"] == "none"
    eng.model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    try:
        _, x1 = _mujoco_settled(eng, q, qd, tau, 1)  # one Euler step from the written state
    finally:
        eng.model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    assert np.max(np.abs(E.x1 - x1)) <= 1e-12 and not np.array_equal(E.x1, E.x0)
    F = TR.mujoco_one_step(eng, q, qd, tau, integrator="Euler")  # settled: on the ground
    X = flow.exact_transition(F.x0[:9], F.x0[9:], tau, F.duration)
    assert KT.compare(F, X, flow.admissible_basis(F.x0[:9], F.x0[9:]))["B"] <= 0.05
    with pytest.raises(ParameterError) as info:
        TR.mujoco_one_step(eng, q, qd, tau, use_mjd=True)
    assert _one_line(info) == "integrator: mjd_transitionFD does not support RK4"
    with pytest.raises(ParameterError) as info:
        TR.mujoco_one_step(eng, q, qd, tau, integrator="RK4", use_mjd=True)
    assert eng.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    pb = _engine("pybullet")
    try:
        with pytest.raises(ParameterError) as info:
            TR.mujoco_one_step(pb, q, qd, tau)
        assert _one_line(info) == "engine 'pybullet': mujoco_one_step needs the MuJoCo adapter"
    finally:
        _close(pb)


# -- PyBullet ------------------------------------------------------------------------------------------
def test_pybullet_transition_settings_and_the_world_restored():
    """The main job's step and solver iterations for the run whatever the caller's (the same
    doubles as on a new adapter), the caller's set back after, the world restored."""
    import pybullet

    from crossval.engines import pybullet_ as P
    from crossval.engines import transition_ as TR

    eng, spare = _pybullet()
    try:
        cid = eng.cid
        pybullet.setTimeStep(3e-4, physicsClientId=cid)
        # one iteration changes A by 1e-2 (measured; from about 7 on, the solve converges)
        pybullet.setPhysicsEngineParameter(numSolverIterations=1, physicsClientId=cid)
        q, qd, tau = KT.states(PAPER)["rolling_torque"]
        eng.set_state(q, qd)
        before = np.concatenate([np.ravel(a) for a in eng.floating_state()])
        T = TR.transition_jacobians(eng, q, qd, tau, steps=2)
        prm = pybullet.getPhysicsEngineParameters(physicsClientId=cid)
        assert (prm["fixedTimeStep"], prm["numSolverIterations"]) == (3e-4, 1)
        assert np.array_equal(np.concatenate([np.ravel(a) for a in eng.floating_state()]), before)
        assert (T.dt, T.steps, T.eps) == (P.DEFAULT_DT, 2, TR.EPS["pybullet"])
        ref = _engine("pybullet")  # PyBullet's step and iterations as the adapter sets them
        try:
            R = TR.transition_jacobians(ref, q, qd, tau, steps=2)
        finally:
            _close(ref)
        assert np.array_equal(T.A, R.A) and np.array_equal(T.B, R.B)
        assert T.method == "central differences of a restored state"
        assert T.settings["lock"] == "none" and T.settings["solver_iterations"] == 50
        X = flow.exact_transition(T.x0[:9], T.x0[9:], tau, T.duration)
        e = KT.compare(T, X, flow.admissible_basis(T.x0[:9], T.x0[9:]))
        assert e["A"] <= 0.2 and e["B"] <= 0.2, e
        # the settle starts above the ground and is written again: a fresh contact each time
        assert TR.restore_is_exact(eng, q, qd, tau, steps=2)
    finally:
        _close(eng)
        _close(spare)


def test_pybullet_refuses_a_damped_robot():
    from crossval.engines import transition_ as TR

    eng = _engine("pybullet", dataclasses.replace(PAPER, b_motor=0.1))
    try:
        q, qd, _ = KT.states(PAPER)["rest"]
        with pytest.raises(ParameterError) as info:
            TR.transition_jacobians(eng, q, qd)
        assert _one_line(info) == ("pybullet transition: damped robots (b_motor, b_roll) are "
                                   "not covered (the adapter applies PyBullet's damping per step)")
    finally:
        _close(eng)
    eng = _engine("pybullet", dataclasses.replace(PAPER, b_roll=0.1))
    try:
        with pytest.raises(ParameterError, match="damped robots"):
            TR.transition_jacobians(eng, q, qd)
    finally:
        _close(eng)


# -- Drake ---------------------------------------------------------------------------------------------
def test_drake_transition_settings_and_the_context_restored():
    from crossval.engines import drake_ as DR
    from crossval.engines import transition_ as TR

    params = dataclasses.replace(PAPER, b_motor=0.03, b_roll=0.02)
    eng = _engine("drake", params)
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    rig = eng.contact_rig()
    before = rig.plant.GetPositionsAndVelocities(rig.plant_context).copy()
    t_before = rig.simulator.get_context().get_time()
    T = TR.transition_jacobians(eng, q, qd, tau, steps=2)
    assert np.array_equal(rig.plant.GetPositionsAndVelocities(rig.plant_context), before)
    assert rig.simulator.get_context().get_time() == t_before
    assert (T.dt, T.steps, T.eps) == (DR.DEFAULT_DT, 2, TR.EPS["drake"])
    assert T.settings["b_motor"] == 0.03 and T.settings["b_roll"] == 0.02
    assert T.settings["lock"] == DR.NO_LOCK and T.settings["settle_s"] == 0.02
    assert T.settings["approximation"] == "tamsi"
    L = TR.transition_jacobians(eng, _tilted(), np.zeros(9), locked=True, steps=2,
                                settle=0.002)
    assert L.settings["lock"] == DR.LOCK_MECHANISM
    assert np.max(np.abs(L.x0[5:9] - _tilted()[5:])) <= 1e-12
    assert TR.restore_is_exact(eng, q, qd, tau, steps=2, settle=0.002)


# -- every engine ----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["mujoco", "pybullet", "drake"])
def test_the_linearization_point_is_the_adapters_own_simulation(name):
    """x0 is the adapter's own ``simulate`` sample at t = settle (measured to 2e-16 for MuJoCo
    and PyBullet, 4e-13 for Drake), x1 its sample ``steps`` later: the settle and the horizon
    run exactly the engine's steps, no step more or fewer (one step moves the state 1.6e-4)."""
    from crossval.engines import transition_ as TR

    if name == "pybullet":
        eng, spare = _pybullet()
    else:
        eng, spare = _engine(name), None
    try:
        q, qd, tau = KT.states(PAPER)["rolling_torque"]
        T = TR.transition_jacobians(eng, q, qd, tau, steps=2)
        tr = eng.simulate((q, qd), 0.0202, tau=tau, n_samples=102)
        assert tr.t[100] == pytest.approx(0.02, abs=1e-15)
        assert np.max(np.abs(np.r_[tr.q[100], tr.qd[100]] - T.x0)) <= 1e-11
        assert np.max(np.abs(np.r_[tr.q[101], tr.qd[101]] - T.x1)) <= 1e-11
        assert T.duration == pytest.approx(2e-4, rel=1e-12)
    finally:
        _close(eng)
        _close(spare)


@pytest.mark.parametrize("name", ["mujoco", "pybullet", "drake"])
def test_lifting_off_while_settling_is_an_error_not_a_map(name):
    """Pendulum rates of 80 rad/s pull the robot off the ground within the settle: a one-line
    CrossvalError naming the engine and the settle's end, t = 0.02 s (200 steps of 1e-4)."""
    from crossval.engines import transition_ as TR

    eng = _engine(name)
    try:
        q, qd, _ = KT.states(PAPER)["rolling"]
        off = qd.copy()
        off[5:] = 80.0
        with pytest.raises(CrossvalError) as info:
            TR.transition_jacobians(eng, q, off)
        text = _one_line(info)
        assert text.startswith(f"{name}: the robot left the ground while settling (centre at z = ")
        assert text.endswith(", R = 1, t = 0.02 s): no contact to linearize"), text
        # the centre's height (measured 1.05297 to 1.05301 on the three engines), not its speed
        z = float(text.split("z = ")[1].split(",")[0])
        assert abs(z - 1.053) <= 1e-3, z
    finally:
        _close(eng)


@pytest.mark.parametrize("name", ["mujoco", "pybullet"])
def test_a_gimbal_locked_reading_names_the_transition(name):
    """A perturbed state written at theta = 0 is read back at gimbal lock: the reading's
    SingularConfiguration says where ("<engine> transition")."""
    from crossval.engines import transition_ as TR

    eng = _engine(name)
    try:
        q, qd, _ = KT.states(PAPER)["rest"]
        with TR._RUNNERS[name](eng, 1, False, q) as run:
            run.settle(q, qd, np.zeros(4), 0)
            x = run.x_s.copy()
            x[1] = 0.0
            with pytest.raises(SingularConfiguration) as info:
                run(x, np.zeros(4))
        assert _one_line(info).startswith(f"{name} transition: theta = ")
    finally:
        _close(eng)


def test_pybullet_saved_states_are_removed():
    """Every state the run saves (the entry's, each settle's) is removed from the adapter's own
    world: PyBullet then hands out the same state id as before the call."""
    import pybullet

    from crossval.engines import transition_ as TR

    eng, spare = _pybullet()
    try:
        cid = eng.cid
        first = pybullet.saveState(physicsClientId=cid)
        pybullet.removeState(first, physicsClientId=cid)
        q, qd, tau = KT.states(PAPER)["rolling_torque"]
        TR.transition_jacobians(eng, q, qd, tau)
        assert TR.restore_is_exact(eng, q, qd, tau)
        again = pybullet.saveState(physicsClientId=cid)
        pybullet.removeState(again, physicsClientId=cid)
        assert again == first
    finally:
        _close(eng)
        _close(spare)


def test_mujoco_one_step_through_mjd_is_mujocos_centred_transition():
    """``use_mjd``: MuJoCo's own centred mjd_transitionFD at the settled state, called here
    directly (10 Euler steps from the written state), mapped by the paper maps."""
    import mujoco

    from crossval.engines import transition_ as TR

    eng = _engine("mujoco")
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    T = TR.mujoco_one_step(eng, q, qd, tau, integrator="implicitfast", use_mjd=True, eps=1e-6,
                           settle=0.001)
    m = eng.model
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    try:
        d, x0 = _mujoco_settled(eng, q, qd, tau, 10)
        mujoco.mj_forward(m, d)
        A_mj, B_mj = np.zeros((2 * m.nv, 2 * m.nv)), np.zeros((2 * m.nv, m.nu))
        mujoco.mjd_transitionFD(m, d, 1e-6, True, A_mj, B_mj, None, None)
    finally:
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    assert np.array_equal(T.x0, x0)
    J_out = TR.mujoco_paper_map(eng, T.x1[:9], T.x1[9:])
    A = J_out @ A_mj @ TR.mujoco_tangent_map(eng, x0[:9], x0[9:])
    assert np.max(np.abs(T.A - A)) <= 1e-12 * np.max(np.abs(A))
    assert np.max(np.abs(T.B - J_out @ B_mj)) <= 1e-12 * np.max(np.abs(J_out @ B_mj))
