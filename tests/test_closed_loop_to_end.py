"""Every closed-loop scenario run to its end on an exact model, against the reference its
documentation states, written in this file.

The references (the module docstring of crossval.closedloop.scenarios, the controllers' docstrings
and the README's horizons): every scenario's speed ramps up from rest at a_plan to 0.25 R/s (the
heading-and-speed controller; the point-to-point one follows its trapezoid); ``line`` keeps
heading 0 along the x axis for 6 s; ``turn`` keeps heading 0 until 1.5 s, then ramps it at
0.5 rad/s to 1 rad (reached at 3.5 s); ``stop`` follows the trapezoid from the first tick's
position to (1.0, 0.4) R (a_plan up to 0.25 R/s, a_plan down to rest) in 8 s; ``disturbance`` is
the line with +0.3 on pendulum 1 and -0.3 on pendulum 3 for 0.3 s from t = 2 s. Each is written
here as a function of t over the WHOLE horizon; the scenarios' own command functions (the
controllers' velocity commands, the turn's heading, the stop's profile, the pulse) must equal
these at a dense set of times to 1e-12, and the exact model's run must track them at the end and
after each phase change.

Model: Pinocchio, the cheaper of the two exact models (measured here: 0.2-0.4 s CPU per
scenario, against 0.4-0.6 s for the Lagrangian; the two agree to 3e-13 R, README). The bounds
are tied to the controller's settings (:class:`Gains`: a_plan, the pendulum loop's frequency
and damping) and to the scenario's command, each with its measured value.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from crossval.closedloop.controllers import Gains
from crossval.closedloop.scenarios import SCENARIOS, initial_state, run_scenario
from crossval.foundations.params import PAPER
from tests.conftest import SEED, engine_for

# -- the documented commands (scenarios' module docstring, controllers' docstrings, README) ------
SPEED = 0.25  # R/s, every scenario
TURN_START, TURN_RATE, TURN_HEADING = 1.5, 0.5, 1.0  # s, rad/s, rad
GOAL = np.array([1.0, 0.4])  # R
PULSE_START, PULSE_END, PULSE_TORQUE = 2.0, 2.3, 0.3  # s, s, force x length; + on 1, - on 3
HORIZON = {"line": 6.0, "stop": 8.0}  # README: "line (0.25 R/s along x, 6 s)", "stop (... 8 s)"

G = Gains()  # the reference controllers' documented defaults
A_PLAN, T_CTRL = G.a_plan, 1.0 / G.rate_hz
RAMP_END = SPEED / A_PLAN  # the speed ramp reaches SPEED (3.125 s)
TURN_END = TURN_START + TURN_HEADING / TURN_RATE  # 3.5 s
W_P = 2.0 * math.pi * G.pendulum_hz
#: The pendulum loop (natural frequency W_P, damping pendulum_zeta) lags a ramp by 2 zeta / w
#: (its velocity-error constant, 0.255 s) and settles to 2 % in 4 / (zeta w) (0.80 s): the
#: inner loop through which every acceleration command reaches the shell.
LAG = 2.0 * G.pendulum_zeta / W_P
SETTLE = 4.0 / (G.pendulum_zeta * W_P)


def speed_ref(t):
    """The heading-and-speed controllers' reference speed: from rest at a_plan up to SPEED."""
    return np.minimum(A_PLAN * np.asarray(t, dtype=float), SPEED)


def along_ref(t):
    """Its integral: the distance the reference travels by t."""
    t = np.asarray(t, dtype=float)
    return np.where(t < RAMP_END, 0.5 * A_PLAN * t * t,
                    0.5 * A_PLAN * RAMP_END**2 + SPEED * (t - RAMP_END))


def turn_heading(t):
    """The turn's heading: 0 until TURN_START, then TURN_RATE up to TURN_HEADING."""
    t = np.asarray(t, dtype=float)
    return np.clip(TURN_RATE * (t - TURN_START), 0.0, TURN_HEADING)


def trapezoid(tau, distance):
    """(s, s_dot, s_ddot) of the stop's reference tau s after its start: a_plan up to SPEED
    (or a triangle), cruise, a_plan down to rest at ``distance``."""
    v = min(SPEED, math.sqrt(A_PLAN * distance))
    t1 = v / A_PLAN
    t2 = distance / v  # cruise end: t1 + (distance - v t1) / v
    tau = np.asarray(tau, dtype=float)
    r = t1 + t2 - tau
    s = np.select([tau < t1, tau < t2, tau < t1 + t2],
                  [0.5 * A_PLAN * tau**2, 0.5 * A_PLAN * t1**2 + v * (tau - t1),
                   distance - 0.5 * A_PLAN * r**2], distance)
    sd = np.select([tau < t1, tau < t2, tau < t1 + t2], [A_PLAN * tau, v, A_PLAN * r], 0.0)
    sdd = np.select([tau < t1, tau < t2, tau < t1 + t2], [A_PLAN, 0.0, -A_PLAN], 0.0)
    return s, sd, sdd, (t1, t2, t1 + t2)


def pulse(t):
    return np.array([PULSE_TORQUE, 0.0, -PULSE_TORQUE, 0.0]) if PULSE_START <= t < PULSE_END \
        else np.zeros(4)


def dense_times(t_end):
    """Every control tick, the loop's period starts, and 4000 seeded times in [0, t_end]."""
    ticks = np.arange(int(round(t_end * G.rate_hz)) + 1) * T_CTRL
    return np.concatenate([ticks, np.random.default_rng(SEED).uniform(0.0, t_end, 4000)])


# -- the runs ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def runs():
    pin = engine_for("pinocchio")
    return {name: run_scenario(name, pin, PAPER) for name in SCENARIOS}


def _window(run, lo, hi=math.inf):
    return (run.t >= lo - 1e-9) & (run.t <= hi + 1e-9)


def _heading_speed_errors(run, heading):
    """|v - v_ref|, speed - speed_ref and the velocity's heading minus the reference's, per tick."""
    t, v = run.t, run.W_v[:, :2]
    h = heading(t)
    v_ref = speed_ref(t)[:, None] * np.stack([np.cos(h), np.sin(h)], 1)
    dh = np.angle(np.exp(1j * (np.arctan2(v[:, 1], v[:, 0]) - h)))
    return np.hypot(*(v - v_ref).T), np.hypot(*v.T) - speed_ref(t), dh


def test_every_scenario_runs_its_whole_horizon(runs):
    """A scenario cut short (a horizon shortened, a phase that no longer fits, a run stopped) or
    measured against other parameters than documented: every run reaches its horizon, which holds
    every phase change plus the pendulum loop's settling time, and each scenario's ``extra`` (what
    its tracking error measures against) is the documented command."""
    last_change = {"line": RAMP_END, "turn": max(RAMP_END, TURN_END), "disturbance": RAMP_END,
                   "stop": None}
    for name, run in runs.items():
        sc = SCENARIOS[name]
        assert run.stopped is None, name
        assert abs(run.t[-1] - sc.t_end) < 1e-9 and len(run.t) == round(sc.t_end / T_CTRL) + 1
        if name in HORIZON:
            assert sc.t_end == HORIZON[name], name
        if last_change[name] is not None:
            assert sc.t_end >= last_change[name] + SETTLE, name
    stop_end = trapezoid(0.0, float(np.hypot(*GOAL)))[3][2]
    # README: "the reference arrives at 7.43 s"; the 8-s horizon holds it
    assert 7.43 <= stop_end + T_CTRL < 7.45 and SCENARIOS["stop"].t_end > stop_end
    assert SCENARIOS["line"].extra == {"speed": SPEED, "heading": 0.0}
    assert SCENARIOS["turn"].extra == {"speed": SPEED, "final_heading": TURN_HEADING}
    assert SCENARIOS["stop"].extra == {"speed": SPEED, "goal": tuple(GOAL)}
    assert SCENARIOS["disturbance"].extra == {"speed": SPEED, "heading": 0.0,
                                              "pulse_start": PULSE_START}


# -- the commands equal the documented ones over the whole horizon -------------------------------
def _controller(name):
    sc = SCENARIOS[name]
    ctrl = sc.controller()
    ctrl.reset(PAPER, initial_state(sc, PAPER)[2])
    return ctrl


@pytest.mark.parametrize("name", ["line", "disturbance", "turn"])
def test_heading_speed_commands_are_the_documented_ones(name):
    """A wrong speed, ramp rate or ramp end, a wrong turn start, rate or final heading, a wrong
    cross-track term or a wrong feed-forward, at ANY time of the horizon: the controller's velocity
    command and acceleration feed-forward equal, to 1e-12, v_cmd = s_ref u(h) (+ k_line times the
    distance to the x axis, toward it, for the line) and a_ff = a_plan u while ramping + s_ref
    h_dot n, h_dot the central difference of h over one control period."""
    ctrl = _controller(name)
    heading = turn_heading if name == "turn" else (lambda t: 0.0 * np.asarray(t))
    rng = np.random.default_rng(SEED)
    for t in dense_times(SCENARIOS[name].t_end):
        p, v = rng.uniform(-1.0, 1.0, 2), rng.uniform(-0.3, 0.3, 2)
        h = float(heading(t))
        u, n = np.array([math.cos(h), math.sin(h)]), np.array([-math.sin(h), math.cos(h)])
        s = float(speed_ref(t))
        h_dot = float(heading(t + T_CTRL) - heading(t - T_CTRL)) / (2 * T_CTRL)
        want_v = s * u + (G.k_line * -p[1] * np.array([0.0, 1.0]) if name != "turn" else 0.0)
        want_a = (A_PLAN * u if A_PLAN * t < SPEED else 0.0) + s * h_dot * n
        got_v, got_a = ctrl.velocity_command(float(t), p, v)
        assert np.max(np.abs(got_v - want_v)) <= 1e-12, (name, t)
        assert np.max(np.abs(got_a - want_a)) <= 1e-12, (name, t)
        if name == "turn":
            assert abs(float(ctrl.heading(float(t))) - h) <= 1e-12, t


def test_stop_command_is_the_documented_trapezoid():
    """A wrong acceleration, cruise, deceleration or rest phase of the stop (its length, rate,
    sign or end), a wrong goal or speed: the point-to-point controller's profile equals the
    trapezoid written here at every time of the horizon, and its velocity command is
    s_dot u + k_pos (p0 + s u - p) with a_ff = s_ddot u, to 1e-12."""
    ctrl = _controller("stop")
    t0, p0 = 0.01, np.zeros(2)  # the first tick latches the start
    ctrl.velocity_command(t0, p0, np.zeros(2))
    D = float(np.hypot(*GOAL))
    u = GOAL / D
    rng = np.random.default_rng(SEED)
    taus = dense_times(SCENARIOS["stop"].t_end)
    s, sd, sdd, _ = trapezoid(taus, D)
    for k, tau in enumerate(taus):
        got = ctrl.profile(float(tau))
        assert max(abs(got[0] - s[k]), abs(got[1] - sd[k]), abs(got[2] - sdd[k])) <= 1e-12, tau
        p = rng.uniform(-1.0, 1.5, 2)
        got_v, got_a = ctrl.velocity_command(float(t0 + tau), p, np.zeros(2))
        want_v = sd[k] * u + G.k_pos * (p0 + s[k] * u - p)
        assert np.max(np.abs(got_v - want_v)) <= 1e-12 and np.max(np.abs(got_a - sdd[k] * u)) \
            <= 1e-12, tau


def test_disturbance_is_the_documented_pulse():
    """A pulse of the wrong size, sign, pendulums, start or length: the scenario's disturbance
    equals +-PULSE_TORQUE on pendulums 1 and 3 over [2, 2.3) s at every period start of the loop
    and 4000 other times; it covers exactly 30 control periods; the other scenarios have none."""
    sc = SCENARIOS["disturbance"]
    for t in dense_times(sc.t_end):
        assert np.max(np.abs(np.asarray(sc.disturbance(float(t))) - pulse(t))) <= 1e-12, t
    starts = np.arange(int(round(sc.t_end * G.rate_hz))) * T_CTRL  # the loop's (k - 1) T
    on = [t for t in starts if np.any(np.asarray(sc.disturbance(float(t))) != 0.0)]
    assert len(on) == round((PULSE_END - PULSE_START) / T_CTRL) and abs(on[0] - PULSE_START) < 1e-9
    for name in ("line", "turn", "stop"):
        assert all(not np.any(SCENARIOS[name].disturbance(float(t))) for t in starts[::7]), name


# -- the runs track the documented commands to the end -------------------------------------------
#: While the speed ramps, the speed lags it by about a_plan times the pendulum loop's lag (the
#: shifted centre of mass reaches the shell through that loop): bound twice a_plan LAG = 0.041
#: R/s (measured 0.031 on the line, 0.023 on the turn, after the first settling time).
RAMP_TRACKING = 2.0 * A_PLAN * LAG
#: After the speed ramp, the velocity stays within 20 % of the commanded speed (measured 0.041
#: R/s = 16 %, at 4-5 s on the line, the velocity loop's slow undershoot after the ramp's end).
CRUISE_TRACKING = 0.2 * SPEED
#: At the end the speed is within 10 % of the command (measured 4.2 % line, 3.3 % turn, 5.6 %
#: disturbance).
END_SPEED = 0.1 * SPEED


def test_line_tracks_its_ramp_and_cruise_to_the_end(runs):
    """A line that goes off its heading or speed once the ramp is over, or that ends short: the
    velocity tracks the ramp, then the cruise; the cross-track error stays small; the speed ends at
    0.25 R/s; the distance travelled is the reference's, V (T - V / (2 a_plan)) = 1.109 R."""
    run = runs["line"]
    dv, ds, _ = _heading_speed_errors(run, lambda t: 0.0 * t)
    assert dv[_window(run, SETTLE, RAMP_END - T_CTRL)].max() <= RAMP_TRACKING
    assert dv[_window(run, RAMP_END + SETTLE)].max() <= CRUISE_TRACKING
    assert abs(ds[-1]) <= END_SPEED
    # the cross-track term holds the line: 4 % of the distance travelled (measured 0.029 R,
    # 2.6 %)
    T = run.t[-1]
    assert np.max(np.abs(run.W_p[:, 1])) <= 0.04 * along_ref(T)
    # the along-track lag is the speed's, integrated: at most 15 % (measured 11.8 %, behind)
    x_end, x_ref = run.W_p[-1, 0], float(along_ref(T))
    assert abs(x_ref - (SPEED * (T - SPEED / (2 * A_PLAN)))) < 1e-12
    assert 0.85 * x_ref <= x_end <= x_ref


def test_turn_follows_the_heading_ramp_and_ends_on_the_final_heading(runs):
    """A turn whose heading ramp starts, runs or ends wrongly (rate, start, end time, final
    heading), or whose feed-forward pulls the wrong way: the velocity's heading lags the ramp by at
    most h_dot LAG once settled, holds the final 1 rad after it, and ends within 5 % of the turn;
    the speed tracks as on the line."""
    run = runs["turn"]
    dv, ds, dh = _heading_speed_errors(run, turn_heading)
    moving = np.hypot(*run.W_v[:, :2].T) > 0.5 * speed_ref(run.t)
    # before the turn: as the line (measured 0.023 R/s)
    assert dv[_window(run, SETTLE, TURN_START - T_CTRL)].max() <= RAMP_TRACKING
    # during the ramp, settled: lag <= h_dot LAG = 0.127 rad (measured 0.052 rad, in the speed
    # ramp's end transient at 3.125 s; 0.046 before it)
    during = _window(run, TURN_START + SETTLE, TURN_END - T_CTRL) & moving
    assert during.sum() > 100 and np.abs(dh[during]).max() <= TURN_RATE * LAG
    # after the ramp, settled: within 5 % of the turn (measured 0.024 rad; velocity 0.018 R/s)
    after = _window(run, TURN_END + SETTLE)
    assert np.abs(dh[after]).max() <= 0.05 * TURN_HEADING
    assert dv[after].max() <= CRUISE_TRACKING
    # the end: heading 1 rad (measured 0.0196 rad off) and the commanded speed
    heading_end = math.atan2(run.W_v[-1, 1], run.W_v[-1, 0])
    assert abs(heading_end - TURN_HEADING) <= 0.05 * TURN_HEADING
    assert abs(ds[-1]) <= END_SPEED


def test_stop_decelerates_and_ends_at_rest_near_the_goal(runs):
    """A stop whose cruise or deceleration is wrong (its start, length, rate or sign), or that
    does not come to rest at the goal: the position tracks the trapezoid from the first tick over
    the whole horizon; the speed reaches the cruise and drops, over the deceleration, by the
    reference's drop; the run ends at rest close to the goal."""
    run = runs["stop"]
    t0, p0 = run.t[1], run.W_p[1, :2]
    D = float(np.hypot(*(GOAL - p0)))
    u = (GOAL - p0) / D
    s, sd, _, (t1, t2, t3) = trapezoid(run.t - t0, D)
    s[0], sd[0] = 0.0, 0.0
    p_ref = p0 + s[:, None] * u
    speed = np.hypot(*run.W_v[:, :2].T)
    err = np.hypot(*(run.W_p[:, :2] - p_ref).T)
    # position: a velocity lag of RAMP_TRACKING closed by k_pos leaves RAMP_TRACKING / k_pos;
    # bound 1.5 times it, 0.10 R (measured 0.0725 R, at the end: the overshoot)
    pos_bound = 1.5 * RAMP_TRACKING / G.k_pos
    assert err.max() <= pos_bound
    # the cruise is reached (measured within 0.0056 R/s of 0.25 once settled)
    k_cruise = np.flatnonzero(_window(run, t0 + t1 + SETTLE, t0 + t2))
    assert abs(speed[k_cruise] - SPEED).max() <= RAMP_TRACKING
    # the deceleration: from its settled start to its end the speed drops by the reference's
    # a_plan (t3 - t2 - SETTLE) = 0.186 R/s, to 20 % (measured 0.176 R/s)
    ka = np.flatnonzero(_window(run, t0 + t2 + SETTLE))[0]
    kb = np.flatnonzero(_window(run, t0 + t3))[0]
    want_drop = sd[ka] - sd[kb]
    assert abs(want_drop - A_PLAN * (t3 - t2 - SETTLE)) < 2 * A_PLAN * T_CTRL
    assert abs((speed[ka] - speed[kb]) - want_drop) <= 0.2 * want_drop
    # during the deceleration the speed never exceeds the reference's by more than the
    # position term k_pos times the position bound, 0.061 R/s (measured +0.049 R/s)
    decel = _window(run, t0 + t2 + SETTLE, t0 + t3)
    assert (speed[decel] - sd[decel]).max() <= G.k_pos * pos_bound
    # the end: at rest (15 % of the cruise speed; measured 0.027 R/s, 11 %) and within the
    # position bound of the goal (measured 0.072 R)
    assert speed[-1] <= 0.15 * SPEED
    assert np.hypot(*(run.W_p[-1, :2] - GOAL)) <= pos_bound
    assert np.max(np.abs(p_ref[-1] - GOAL)) < 1e-12


def test_disturbance_pulse_acts_when_documented_and_the_line_recovers(runs):
    """A pulse applied early, late, too long, too weak, too strong or on other pendulums, or a line
    that does not recover after it: until 2 s the run is the line's exactly; over the first
    period of the pulse the pendulum rates jump as the torque impulse over the bobs' inertia says;
    the pendulums' deflection peaks as the pulse ends; after it the robot returns to the line and
    to the commanded speed."""
    line, run = runs["line"], runs["disturbance"]
    k0 = int(round(PULSE_START / T_CTRL))
    for field in ("W_p", "W_v", "alpha", "alpha_d", "tau"):
        assert np.array_equal(getattr(run, field)[:k0 + 1], getattr(line, field)[:k0 + 1]), field
    # first period: both runs hold the same command, so the difference is the pulse's impulse
    # alone. The rate of w = a_1 - a_3 jumps by PULSE_TORQUE T w^T M_eff^-1 w, and
    # w^T M^-1 w >= |w|^4 / (w^T M w) = 2 / (m r_p^2) (Cauchy-Schwarz; freeing the shell only
    # lowers the bobs' effective inertia m r_p^2): at least 0.036 rad/s (measured 0.043, the
    # shell's reaction; a doubled pulse would give 0.086)
    jump = run.alpha_d[k0 + 1] - line.alpha_d[k0 + 1]
    low = PULSE_TORQUE * T_CTRL * 2.0 / (PAPER.m * PAPER.r_p**2)
    assert low <= jump[0] - jump[2] <= 1.5 * low
    assert jump[0] > 0.25 * low and jump[2] < -0.25 * low  # + on 1, - on 3 (measured 0.45, -0.75)
    assert max(abs(jump[1]), abs(jump[3])) <= 0.1 * low  # 2 and 4 by coupling (measured 0.05)
    # the deflection of w, held by the pendulum PD against the pulse, grows while it lasts and
    # peaks within a tenth of a second of its end (measured 2.32 s)
    dw = (run.alpha[:, 0] - run.alpha[:, 2]) - (line.alpha[:, 0] - line.alpha[:, 2])
    k_peak = int(np.argmax(dw[: int(round((PULSE_END + SETTLE) / T_CTRL))]))
    assert PULSE_END <= run.t[k_peak] <= PULSE_END + 0.1
    # recovery: the velocity within the ramp's and the cruise's bounds once settled (measured
    # 0.017 and 0.033 R/s), back on the line (1 % of the distance travelled at the end; measured
    # 0.0083 R) at the commanded speed
    dv, ds, _ = _heading_speed_errors(run, lambda t: 0.0 * t)
    assert dv[_window(run, PULSE_END + SETTLE, RAMP_END - T_CTRL)].max() <= RAMP_TRACKING
    assert dv[_window(run, RAMP_END + SETTLE)].max() <= CRUISE_TRACKING
    assert abs(run.W_p[-1, 1]) <= 0.01 * along_ref(run.t[-1])
    assert abs(ds[-1]) <= END_SPEED
    # the pulse moved the robot off the line's own run (measured 0.038 R at the end)
    assert np.hypot(*(run.W_p[-1, :2] - line.W_p[-1, :2])) >= 0.01
