"""The transition Jacobians: the exact model's variational flow (crossval/lagrangian/flow.py), the
contact engines' discrete-time Jacobians (crossval/engines/transition_.py) and their comparison
and rocking eigenvalues (crossval/known/transitions.py).

Expectations from outside the code under test:

* the exact flow against central differences of the nonlinear model's own integration
  (``crossval.lagrangian.simulate``, DOP853 at rtol 1e-13), and the flow keeping the
  admissible directions (C(x1) Phi V = 0, C written from the constraint's terms);
* the resting state against the bobs' heights on a grid of angles (each bob at its lowest);
* the discrete frequencies of a map whose eigenvalues are written down (a rotation by
  omega dt);
* MuJoCo's tangent map against MuJoCo's own ``mj_differentiatePos`` of the written states,
  and the tangent differences against ``mujoco.mjd_transitionFD`` itself (Euler integrator);
* the engines against the exact flow within their rows; the rocking frequencies against the
  closed form omega^2 = M_t g d / (I_G,k + M_t (R - d)^2) (crossval/known/cases.py);
* planted mistakes (Phi transposed, B's sign flipped, one step's Jacobian for the horizon;
  for the eigenvalues, the map read as one step and the axes swapped) fail the real bounds;
* the whole locked map's frequency the same at 10 and 100 steps (a power of one map), the
  reduced map's falling as 1 / N, and the branch of arg(mu) of a written rotation.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
from scipy.linalg import expm

from crossval import lagrangian as L
from crossval.checks.tolerances import TOLERANCES, tolerance
from crossval.errors import CrossvalError, ParameterError, SingularConfiguration
from crossval.foundations.params import PAPER, PRESETS, bob_positions
from crossval.known import transitions as KT
from crossval.lagrangian import derivatives as D
from crossval.lagrangian import flow

ENGINES = ("mujoco", "pybullet", "drake")
#: Exact flow against the central differences of the integrated nonlinear model (h = 1e-5):
#: measured 6.4e-11 (A on V) and 4.9e-11 (B), rolling_torque, 0.01 s.
FD_TOL = 1e-9


@functools.cache
def _cache(name: str, robot: str):
    from crossval.engines import get_engine

    return get_engine(name, PRESETS[robot])


def _engine(name: str, robot: str = "paper"):
    """The engine's adapter (loaded once per module), skipping where its package is missing."""
    pytest.importorskip({"mujoco": "mujoco", "pybullet": "pybullet", "drake": "pydrake"}[name])
    return _cache(name, robot)


# -- the exact flow ----------------------------------------------------------------------------------
def _integrated(x, tau, duration, params=PAPER):
    tr = L.simulate((x[:9], x[9:]), duration, tau, params, n_samples=2, rtol=1e-13, atol=1e-14)
    return np.r_[tr.q[-1], tr.qd[-1]]


@pytest.mark.parametrize("state", ["rolling_torque", "rest"])
def test_exact_flow_matches_central_differences_of_the_nonlinear_model(state):
    q, qd, tau = KT.states(PAPER)[state]
    duration, h = 0.01, 1e-5
    X = flow.exact_transition(q, qd, tau, duration)
    x0 = np.r_[q, qd]
    V = flow.admissible_basis(q, qd)
    AV = np.column_stack([(_integrated(x0 + h * v, tau, duration)
                           - _integrated(x0 - h * v, tau, duration)) / (2 * h) for v in V.T])
    B = np.column_stack([(_integrated(x0, tau + h * e, duration)
                          - _integrated(x0, tau - h * e, duration)) / (2 * h) for e in np.eye(4)])
    assert np.max(np.abs(AV - X.A @ V)) <= FD_TOL
    assert np.max(np.abs(B - X.B)) <= FD_TOL
    assert np.allclose(X.x1, _integrated(x0, tau, duration), atol=1e-11, rtol=0)


def test_exact_flow_keeps_the_admissible_directions():
    """d(A qd) = 0 along the flow: C(x1) Phi V = 0, with C = [sum_k dA_jk/dq_l qd_k, A]
    written from the constraint terms here."""
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    X = flow.exact_transition(q, qd, tau, 0.05)
    V = flow.admissible_basis(q, qd)
    q1, qd1 = X.x1[:9], X.x1[9:]
    t = D.terms(q1, qd1)
    C = np.hstack([np.einsum("jkl,k->jl", t.dA, qd1), t.A])
    assert np.max(np.abs(C @ X.A @ V)) <= 1e-9
    assert np.max(np.abs(C @ X.B)) <= 1e-9
    assert np.max(np.abs(C @ X.A)) > 1e-3  # the inadmissible directions do leave it


def test_exact_flow_over_a_long_horizon_is_converged():
    """0.2 s: the flow at rtol 1e-12 against rtol 1e-10 (the error shrinks with the tolerance)."""
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    a = flow.exact_transition(q, qd, tau, 0.2)
    b = flow.exact_transition(q, qd, tau, 0.2, rtol=1e-10, atol=1e-10)
    scale = np.max(np.abs(a.A - np.eye(18)))
    assert np.max(np.abs(a.A - b.A)) / scale <= 1e-8
    assert np.max(np.abs(a.B - b.B)) / np.max(np.abs(a.B)) <= 1e-8


def test_the_locked_flow_holds_the_pendulums():
    s_q = flow.resting_state()
    X = flow.exact_transition(s_q, np.zeros(9), np.zeros(4), 0.05, locked=True)
    # the lock rows keep d/dt a_dot = 0: a_dot keeps its perturbation and nothing else moves it
    assert np.max(np.abs(X.A[14:, :14])) <= 1e-12
    assert np.max(np.abs(X.A[14:, 14:] - np.eye(4))) <= 1e-12
    assert np.max(np.abs(X.B)) <= 1e-12  # a locked pendulum's torque moves nothing


def test_resting_state_hangs_every_bob_at_its_lowest_point():
    q = flow.resting_state()
    assert np.max(np.abs(L.accelerations(q, np.zeros(9)))) <= 1e-12
    from crossval.foundations.conventions import euler_zxz_to_matrix

    W_R_B = euler_zxz_to_matrix(*q[:3])
    grid = np.linspace(-math.pi, math.pi, 3601)
    for i in range(4):
        def z(a, i=i):
            alpha = q[5:].copy()
            alpha[i] = a
            return (W_R_B @ bob_positions(PAPER, alpha)[i])[2]
        best = grid[np.argmin([z(a) for a in grid])]
        assert abs((q[5 + i] - best + math.pi) % (2 * math.pi) - math.pi) <= 2 * math.pi / 3600


def test_admissible_basis():
    q, qd, _ = KT.states(PAPER)["rolling"]
    V = flow.admissible_basis(q, qd)
    assert V.shape == (18, 16)
    assert np.allclose(V.T @ V, np.eye(16), atol=1e-13)
    assert np.max(np.abs(flow.constraint_rows(q, qd) @ V)) <= 1e-13
    V0 = flow.admissible_basis(q, np.zeros(9))  # at rest: every q direction, qd in null(A)
    P = V0 @ V0.T
    assert np.allclose(P[:9, :9], np.eye(9), atol=1e-13)
    assert np.max(np.abs(L.constraint_matrix(q) @ V0[9:])) <= 1e-13
    VL = flow.admissible_basis(q, np.zeros(9), locked=True)
    assert VL.shape == (18, 8) and np.max(np.abs(VL[5:9])) <= 1e-13 and np.max(np.abs(VL[14:])) <= 1e-13


def test_discrete_frequencies_of_a_written_map():
    """Phi = a rotation by omega dt in one plane, identity elsewhere: lambda = +-i omega."""
    omega, dt = 2.5, 1e-3
    c, s = math.cos(omega * dt), math.sin(omega * dt)
    Phi = np.eye(4)
    Phi[:2, :2] = [[c, -s], [s, c]]
    got = flow.discrete_oscillation_frequencies(Phi, dt, floor=1e-3)
    assert got.shape == (1,) and abs(got[0] - omega) <= 1e-12 * omega
    lam = flow.discrete_eigenvalues(np.diag([math.exp(-2 * dt), 1.0]), dt)
    assert np.allclose(np.sort(lam.real), [-2.0, 0.0], atol=1e-12)
    with pytest.raises(ParameterError, match="floor"):
        flow.discrete_oscillation_frequencies(Phi, dt, floor=-1.0)


# -- MuJoCo's tangent space ------------------------------------------------------------------------
def test_mujoco_tangent_map_is_mujocos_own_difference_of_the_written_states():
    import mujoco

    from crossval.engines import transition_ as TR

    eng = _engine("mujoco")
    q, qd, _ = KT.states(PAPER)["rolling"]
    J = TR.mujoco_tangent_map(eng, q, qd)
    h = 1e-6
    m = eng.model
    data = mujoco.MjData(m)
    saved = eng.data
    try:
        eng.data = data
        cols = []
        for e in np.eye(18):
            out = []
            for sgn in (1.0, -1.0):
                x = np.r_[q, qd] + sgn * h * e
                eng.set_state(x[:9], x[9:])
                out.append((data.qpos.copy(), data.qvel.copy()))
            dz = np.zeros(m.nv)
            mujoco.mj_differentiatePos(m, dz, 1.0, out[1][0], out[0][0])
            cols.append(np.r_[dz, out[0][1] - out[1][1]] / (2 * h))
    finally:
        eng.data = saved
    assert np.max(np.abs(np.column_stack(cols) - J)) <= 1e-8
    J_out = TR.mujoco_paper_map(eng, q, qd)
    assert np.allclose(J_out @ J, np.eye(18), atol=1e-13)


def test_tangent_differences_are_mjd_transitionFD_where_it_runs():
    from crossval.engines import transition_ as TR

    eng = _engine("mujoco")
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    for integrator in ("Euler", "implicitfast"):
        a = TR.mujoco_one_step(eng, q, qd, tau, integrator=integrator, use_mjd=True)
        b = TR.mujoco_one_step(eng, q, qd, tau, integrator=integrator)
        assert a.method.startswith("mjd_transitionFD") and not b.method.startswith("mjd")
        # the same differences up to rounding over eps 1e-6 (measured 1.5e-7, 1e-7)
        assert np.max(np.abs(a.A - b.A)) <= 1e-6 * np.max(np.abs(a.A - np.eye(18)))
        assert np.max(np.abs(a.B - b.B)) <= 1e-6 * np.max(np.abs(a.B))
    assert eng.settings()["integrator"] == "RK4"  # restored


def test_mjd_transitionFD_refuses_the_main_jobs_rk4():
    """Why the one step is differenced by hand: MuJoCo's own function refuses RK4."""
    import mujoco

    eng = _engine("mujoco")
    assert eng.settings()["integrator"] == "RK4"
    A = np.zeros((20, 20))
    with pytest.raises(mujoco.FatalError, match="RK4"):
        mujoco.mjd_transitionFD(eng.model, mujoco.MjData(eng.model), 1e-6, True, A, None, None,
                                None)


# -- the engines ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ENGINES)
def test_restore_is_exact(name):
    from crossval.engines import transition_ as TR

    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    assert TR.restore_is_exact(_engine(name), q, qd, tau, steps=3)


def _engine_state(eng):
    if eng.name == "mujoco":
        return np.r_[eng.data.qpos, eng.data.qvel, eng.model.dof_damping]
    if eng.name == "pybullet":
        return np.concatenate([np.ravel(a) for a in eng.floating_state()])
    rig = eng.contact_rig()
    return np.r_[rig.plant.GetPositionsAndVelocities(rig.plant_context),
                 rig.simulator.get_context().get_time()]


@pytest.mark.parametrize("name", ENGINES)
def test_the_engine_is_left_as_it_was(name):
    """A closed-loop plant open on the engine goes on bit for bit as if no Jacobian had been
    taken in between (10 steps, the Jacobians, 10 steps against 20 steps)."""
    from crossval.engines import transition_ as TR

    eng = _engine(name)
    q, qd, tau = KT.states(PAPER)["rolling"]
    plant = eng.closed_loop_plant(q, qd)
    plant.advance(np.zeros(4), 20 * plant.dt)
    reference = _plant_state(eng, plant)
    plant = eng.closed_loop_plant(q, qd)
    plant.advance(np.zeros(4), 10 * plant.dt)
    before = _engine_state(eng)
    TR.transition_jacobians(eng, q, qd, tau, steps=2)
    assert np.array_equal(_engine_state(eng), before)
    plant.advance(np.zeros(4), 10 * plant.dt)
    assert np.array_equal(_plant_state(eng, plant), reference)
    if hasattr(plant, "close"):
        plant.close()


def _plant_state(eng, plant) -> np.ndarray:
    s = plant.state()
    return np.r_[s.t, s.W_p, s.W_R_B.ravel(), s.W_v, s.B_omega, s.alpha, s.alpha_d]


@pytest.mark.parametrize("name", ENGINES)
def test_jacobians_repeat_bit_for_bit_across_calls(name):
    """The settle starts from nothing an earlier call or run leaves behind (PyBullet's contact
    manifold is freed first)."""
    from crossval.engines import transition_ as TR

    eng = _engine(name)
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    a = TR.transition_jacobians(eng, q, qd, tau, steps=2)
    TR.transition_jacobians(eng, *KT.states(PAPER)["rest"], steps=2)
    b = TR.transition_jacobians(eng, q, qd, tau, steps=2)
    assert np.array_equal(a.A, b.A) and np.array_equal(a.B, b.B) and np.array_equal(a.x0, b.x0)


@functools.cache
def _transitions(name: str, state: str):
    """{horizon: (engine Transition, exact Transition, V)} at one state."""
    from crossval.engines import transition_ as TR

    q, qd, tau = KT.states(PAPER)[state]
    out = {}
    for horizon, steps in KT.HORIZONS.items():
        T = TR.transition_jacobians(_engine(name), q, qd, tau, steps=steps)
        X = flow.exact_transition(T.x0[:9], T.x0[9:], tau, T.duration)
        out[horizon] = (T, X, flow.admissible_basis(T.x0[:9], T.x0[9:]))
    return out


def engine_rows(name: str) -> list[dict]:
    rows = []
    for state in KT.STATES:
        for horizon, (T, X, V) in _transitions(name, state).items():
            rows += KT.judge(T, X, V, name, horizon, state=state)
    return rows


@pytest.mark.parametrize("name", ENGINES)
def test_engine_transition_matches_the_exact_flow(name):
    _engine(name)
    rows = engine_rows(name)
    assert len(rows) == 2 * len(KT.STATES) * len(KT.HORIZONS)
    for r in rows:
        assert r["value"] <= tolerance(r["quantity"], r["engine"], r["case"]).bound, r


@pytest.mark.parametrize("name", ENGINES)
def test_transition_settles_on_the_engines_ground(name):
    """The linearization point: at rest the engine stays at the exact rest; rolling, it is the
    exact model's state 0.02 s on, to the engines' path error."""
    from crossval.engines import transition_ as TR

    rest = _transitions(name, "rest")["one_step"][0]
    assert np.max(np.abs(rest.x0 - np.r_[flow.resting_state(), np.zeros(9)])) <= 1e-12
    roll = _transitions(name, "rolling")["one_step"][0]
    q, qd, tau = KT.states(PAPER)["rolling"]
    err = np.max(np.abs(roll.x0 - _integrated(np.r_[q, qd], tau, TR.SETTLE)))
    assert err <= 2e-4, err  # first order: PyBullet 2.7e-5, Drake 5.8e-5
    assert roll.settings["settle_s"] == TR.SETTLE and roll.dt == 1e-4


@functools.cache
def _eigen_rows(name: str, robot: str = "paper") -> list[dict]:
    return KT.eigenvalue_rows(_cache(name, robot), PRESETS[robot])


@pytest.mark.parametrize("name", ENGINES)
def test_rocking_eigenvalues_give_the_closed_form(name):
    """Within the eigenvalue rows, and on the paper robot within the engine's known-answer
    bounds themselves (the rows are looser for the robots where the linearization misses them)."""
    _engine(name)
    rows = _eigen_rows(name)
    assert [r["case"] for r in rows] == ["rocking_1", "rocking_2"]
    for r in rows:
        assert r["value"] <= tolerance(r["quantity"], r["engine"], r["case"]).bound, r
        assert r["value"] <= tolerance("known_answer", r["engine"], r["case"]).bound, r
        assert r["omega"] > 0 and r["steps"] == KT.EIG_STEPS and r["eps"] == KT.EIG_EPS


def _locked_map(name: str, steps: int) -> flow.Transition:
    from crossval.engines import transition_ as TR
    from crossval.known import cases

    q0 = cases.setup("rocking_1", PAPER, "contact", 10.0).runs[0][0]
    return TR.transition_jacobians(_engine(name), q0, np.zeros(9), steps=steps, locked=True,
                                   eps=KT.EIG_EPS, order=KT.EIG_ORDER)


def test_whole_map_frequency_does_not_depend_on_the_horizon():
    """At rest the N-step map is the one-step map's N-th power: its eigenvalues give one
    frequency at every N (MuJoCo, 10 and 100 steps: measured to 5e-11), where the map reduced to
    the exact model's admissible basis (V1^T Phi V0) carries an error falling as 1 / N
    (measured 1.3e-6 at 10 steps, 1.2e-7 at 100)."""
    from crossval.known import cases

    omega = [cases.setup(c, PAPER, "contact", 10.0).expected["omega"]
             for c in ("rocking_1", "rocking_2")]
    whole, red = [], []
    for steps in (10, 100):
        T = _locked_map("mujoco", steps)
        whole.append(np.array(KT.rocking_frequencies(T, PAPER)))
        V0 = flow.admissible_basis(T.x0[:9], T.x0[9:], locked=True)
        V1 = flow.admissible_basis(T.x1[:9], T.x1[9:], locked=True)
        mu = np.linalg.eigvals(flow.reduced(T.A, V0, V1))
        red.append(np.sort([flow.discrete_frequency(m, T.duration) for m in mu if m.imag > 1e-9]))
    assert np.max(np.abs(whole[0] - whole[1]) / omega) <= 1e-9, whole
    err = [np.max(np.abs(r - np.sort(omega)) / np.sort(omega)) for r in red]
    assert err[0] >= 5 * err[1] and err[0] >= 1e-7, err


def test_discrete_frequency_chooses_the_branch():
    """A mode of 3 rad/s over 2.5 s turns 7.5 rad: arg(mu) = 7.5 - 2 pi = 1.2168; the principal
    branch reads 1.2168 / 2.5, the branch nearest a guess within 1.2168 / 2.5 = 0.487 rad/s of
    the truth reads 3."""
    dt, w = 2.5, 3.0
    for mu in (np.exp(1j * w * dt), np.exp(-1j * w * dt)):
        assert flow.discrete_frequency(mu, dt) == pytest.approx((w * dt - 2 * math.pi) / dt)
        for guess in (2.6, 3.0, 3.4):
            assert flow.discrete_frequency(mu, dt, guess) == pytest.approx(w, rel=1e-12)
    with pytest.raises(ParameterError, match="duration"):
        flow.discrete_frequency(1j, 0.0)


@pytest.mark.parametrize("name", ENGINES)
def test_planted_eigenvalue_mistakes_fail(name):
    """The 100-step map read as one step, and each axis judged against the other case's
    closed form (the two rocking frequencies are 12 % apart on the paper robot)."""
    from crossval.known import cases

    _engine(name)
    T = _locked_map(name, KT.EIG_STEPS)
    s1, s2 = (cases.setup(c, PAPER, "contact", 10.0) for c in ("rocking_1", "rocking_2"))
    good = [KT.judge_eigenvalue(T, s.expected["omega"], PAPER, name, s.case, axis)
            for axis, s in enumerate((s1, s2))]
    assert all(r["passed"] for r in good), good
    one = KT.judge_eigenvalue(dataclasses.replace(T, steps=1), s1.expected["omega"], PAPER, name,
                              "rocking_1")
    assert not one["passed"], one
    for axis, s in enumerate((s2, s1)):
        swapped = KT.judge_eigenvalue(T, s.expected["omega"], PAPER, name, s.case, axis)
        assert not swapped["passed"], swapped


@pytest.mark.parametrize("name", ENGINES)
def test_planted_mistakes_fail_the_bounds(name):
    """Phi transposed, B's sign flipped, the one step's Jacobian taken for the horizon."""
    _engine(name)
    T1, X1, V1 = _transitions(name, "rolling_torque")["one_step"]
    Th, Xh, Vh = _transitions(name, "rolling_torque")["horizon"]
    for T, X, V, horizon in ((T1, X1, V1, "one_step"), (Th, Xh, Vh, "horizon")):
        transposed = KT.judge(dataclasses.replace(T, A=T.A.T), X, V, name, horizon)
        assert not transposed[0]["passed"], transposed[0]
        flipped = KT.judge(dataclasses.replace(T, B=-T.B), X, V, name, horizon)
        assert not flipped[1]["passed"], flipped[1]
    wrong = KT.judge(dataclasses.replace(T1, steps=Th.steps), Xh, Vh, name, "horizon")
    assert not wrong[0]["passed"] and not wrong[1]["passed"], wrong


def test_transition_checks_rows():
    rows = KT.transition_checks(_engine("mujoco"), state_names=("rest",), horizons=("one_step",))
    assert [r["name"] for r in rows] == ["transition rest one_step A", "transition rest one_step B",
                                         "rocking eigenvalue rocking_1",
                                         "rocking eigenvalue rocking_2"]
    assert all(r["passed"] and r["bound"] is not None and r["cost_s"] >= 0 for r in rows), rows
    assert rows[0]["bound_row"] == ["transition_one_step", "mujoco", "*"]
    assert rows[2]["bound_row"] == ["transition_eigenvalues", "mujoco", "*"]


# -- bad input -----------------------------------------------------------------------------------------
def test_bad_input_is_one_line_of_crossvals_errors():
    from crossval.engines import transition_ as TR

    eng = _engine("mujoco")
    q, qd, tau = KT.states(PAPER)["rolling"]
    off = qd.copy()
    off[5:] = 80.0  # the bobs' centrifugal pull lifts the robot off
    slip = qd.copy()
    slip[3] += 0.1
    gimbal = q.copy()
    gimbal[1] = 0.0
    cases = [
        (lambda: TR.transition_jacobians(eng, q[:8], qd), ParameterError, "q: expected shape"),
        (lambda: TR.transition_jacobians(eng, q, qd, tau[:3]), ParameterError, "tau"),
        (lambda: TR.transition_jacobians(eng, q, qd, steps=0), ParameterError, "steps"),
        (lambda: TR.transition_jacobians(eng, q, qd, settle=-1.0), ParameterError, "settle"),
        (lambda: TR.transition_jacobians(eng, q, qd, eps=2.0), ParameterError, "eps"),
        (lambda: TR.transition_jacobians(eng, q, slip), ParameterError, "slips"),
        (lambda: TR.transition_jacobians(eng, q, off), CrossvalError, "left the ground"),
        (lambda: TR.transition_jacobians(eng, gimbal, qd), SingularConfiguration, "gimbal"),
        (lambda: TR.transition_jacobians(eng, q, qd, (1, 0, 0, 0), locked=True), ParameterError,
         "tau: motor torques must be zero"),
        (lambda: TR.transition_jacobians(_engine_without(), q, qd), ParameterError,
         "no transition Jacobians"),
        (lambda: flow.exact_transition(q, qd, tau, -1.0), ParameterError, "duration"),
        (lambda: flow.exact_transition(q, qd[:5], tau, 0.1), ParameterError, "qd"),
    ]
    for fn, exc, words in cases:
        with pytest.raises(exc, match=words) as info:
            fn()
        assert "\n" not in str(info.value), str(info.value)


def _engine_without():
    from crossval.engines import get_engine

    return get_engine("lagrangian")


# -- negative controls (tests/test_negative_controls.py) -------------------------------------------------
def transition_control(key, factor) -> list[bool]:
    """The real check fed a synthetic engine map measuring ``factor`` x the row's bound: the
    exact flow itself with one admissible column moved (A) or one entry of B moved (the
    transition rows), or the exact locked map with its rocking frequency scaled (the
    eigenvalue rows). One bool per route (True = passed)."""
    quantity, engine, _ = key
    d = factor * TOLERANCES[key].bound
    if quantity == "transition_eigenvalues":
        from crossval.known import cases

        s = cases.setup("rocking_1", PAPER, "contact", 10.0)
        q0, omega = s.runs[0][0], s.expected["omega"]
        A_x = D.linearization(q0, np.zeros(9), locked=True)[0]
        dt = KT.EIG_STEPS * 1e-4
        x = np.r_[q0, np.zeros(9)]
        T = flow.Transition(expm((1 + d) * A_x * dt), np.zeros((18, 4)), dt, 1, "synthetic", 0.0,
                            {}, x, x)
        return [KT.judge_eigenvalue(T, omega, PAPER, engine, "rocking_1")["passed"]]
    horizon = quantity[len("transition_"):]
    q, qd, tau = KT.states(PAPER)["rolling_torque"]
    X = flow.exact_transition(q, qd, tau, KT.HORIZONS[horizon] * 1e-4)
    V = flow.admissible_basis(q, qd)
    dA = np.zeros((18, 18))
    dA[0] = d * np.max(np.abs(X.A @ V - V)) * V[:, 0]  # (dA V)[0, 0] = d x the scale
    dB = np.zeros((18, 4))
    dB[0, 0] = d * np.max(np.abs(X.B))
    a = KT.judge(dataclasses.replace(X, A=X.A + dA), X, V, engine, horizon)[0]["passed"]
    b = KT.judge(dataclasses.replace(X, B=X.B + dB), X, V, engine, horizon)[1]["passed"]
    return [a, b]


@pytest.mark.parametrize("key", sorted(k for k in TOLERANCES if k[0].startswith("transition_")),
                         ids=lambda k: "-".join(k))
def test_transition_control_fails_above_and_passes_below(key):
    assert transition_control(key, 1.5) == [False] * len(transition_control(key, 1.5))
    assert all(transition_control(key, 0.5))


# -- slow: longer horizons and the prototype -----------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("name", ENGINES)
def test_longer_horizon_stays_within_the_horizon_row(name):
    """0.05 s (500 steps): the engines converge further onto the exact flow (measured on the
    paper robot: MuJoCo <= 1.4e-8, PyBullet and Drake at their dt / 2 = 5e-5 level)."""
    from crossval.engines import transition_ as TR

    for state in ("rest", "rolling_torque"):
        q, qd, tau = KT.states(PAPER)[state]
        T = TR.transition_jacobians(_engine(name), q, qd, tau, steps=500)
        X = flow.exact_transition(T.x0[:9], T.x0[9:], tau, T.duration)
        for r in KT.judge(T, X, flow.admissible_basis(T.x0[:9], T.x0[9:]), name, "horizon",
                          state=state):
            assert r["value"] <= tolerance(r["quantity"], name).bound, r


@pytest.mark.slow
@pytest.mark.parametrize("name", ENGINES)
def test_transition_checks_on_the_prototype(name):
    _engine(name)
    for r in KT.transition_checks(_cache(name, "prototype"), PRESETS["prototype"]):
        assert r["passed"], r


@pytest.mark.slow
@pytest.mark.parametrize("name", ENGINES)
def test_rocking_eigenvalues_on_the_third_robot(name):
    """Within the eigenvalue rows (the worst measured: MuJoCo's and PyBullet's rocking_1 there);
    the 1000-step map's frequencies are the 100-step map's (measured within 6e-11 for MuJoCo
    on the prototype)."""
    from crossval.engines import get_engine
    from crossval.foundations.params import load_params

    _engine(name)
    from pathlib import Path

    params = load_params(Path(__file__).parent / "data" / "third_robot.toml")
    eng = get_engine(name, params)
    rows = KT.eigenvalue_rows(eng, params)
    for r in rows:
        assert r["passed"], r
    if name == "mujoco":
        from crossval.engines import transition_ as TR
        from crossval.known import cases

        q0 = cases.setup("rocking_1", params, "contact", 10.0).runs[0][0]
        T = TR.transition_jacobians(eng, q0, np.zeros(9), steps=1000, locked=True,
                                    eps=KT.EIG_EPS, order=KT.EIG_ORDER)
        long = KT.rocking_frequencies(T, params)
        for r, w in zip(rows, long, strict=True):
            assert abs(w - r["omega"]) <= 1e-9 * r["expected"], (w, r)
