"""The contact engines' discrete-time transition Jacobians, in paper coordinates.

For an engine adapter (MuJoCo, PyBullet, Drake's discrete contact plant) at a paper state
x = (q, qd) on the ground (18,) and motor torques tau (4,) held, with the settings of the main
job (each adapter's ``simulate`` defaults: MuJoCo's MJCF options, RK4 at dt 1e-4; PyBullet at
DEFAULT_DT with its solver iterations; Drake's default ContactSettings, TAMSI at dt 1e-4),
:func:`transition_jacobians` returns a :class:`~crossval.lagrangian.flow.Transition`:
A = d x_{k+steps} / d x_k (18, 18) and B = d x_{k+steps} / d tau (18, 4).

The linearization point. The engine's state is written from the paper state as its
``simulate`` writes an initial state (the centre at height R for MuJoCo and PyBullet, at the
static penetration for Drake; no vertical velocity, no slip), then the engine runs ``settle``
seconds (default :data:`SETTLE`) with tau held, and the state it reaches is the linearization
point x_k (``Transition.x0``, its paper reading). A freshly written state is not a contact
state of the engine: MuJoCo's soft contact carries no normal force at zero penetration, and
its force builds over the solref time constant (5e-4 s); PyBullet finds no contact point at
distance 0, so its first steps fall freely; Drake's penetration and normal load differ from
the rolling state's (measured: one-step Jacobians from the written state off by 0.44 to 1.0
of the part that moves). After ``settle`` the normal directions (penetration, vertical
velocity, the slip the soft friction needs) have reached the engine's own quasi-steady values.

The perturbations. Each run restores the settled engine state (a snapshot), adds the
perturbation in the 18 paper coordinates, keeping the engine's own vertical position and
velocity (the paper state has neither), and reads the paper state after ``steps`` as the
adapter's ``simulate`` reads a sample. What a snapshot restores:

* MuJoCo: qpos, qvel and the Newton solver's warm start ``qacc_warmstart`` (and the time);
  nothing else carries over between steps. One step: central differences in MuJoCo's
  tangent space dz = (dqpos (the free joint's world position and body-frame rotation vector,
  a1..a4), dqvel) as ``mujoco.mjd_transitionFD`` takes them (positions by
  ``mj_integratePos``, outputs by ``mj_differentiatePos``; eps :data:`MUJOCO_EPS`, centred),
  by :func:`mujoco_tangent_differences`: ``mjd_transitionFD`` itself refuses the main job's
  RK4 ("RK4 integrator is not supported"; :func:`mujoco_one_step` runs it with another
  integrator to check the tangent differences and the maps). The tangent is mapped to paper
  coordinates by the derivatives of the conventions' maps: with T(q)
  (:func:`~crossval.foundations.conventions.paper_velocity_jacobian`, nu = T qd) and
  Tq[:, l] = dT/dq_l qd,

      dz = J(x) dx,   J = [[T, 0], [Tq, T]]  (rows in MuJoCo's dof order),
      A = J_out^- A_mj J(x_k),   B = J_out^- B_mj,

  J_out^- the first 18 rows of the inverse of J(x_{k+1}) completed by the vertical position
  and velocity columns (the paper state drops them).
* PyBullet: ``saveState`` / ``restoreState`` of the whole world: positions, velocities and
  the contact manifold, whose cached impulses warm-start the next solve (without it the
  first step finds no contact point). Before the settle the robot is lifted clear of the
  ground and a collision pass (``performCollisionDetection``) frees the manifold an earlier
  run left, so every call starts from the same nothing (repeated calls are bit-identical).
* Drake: the rig's context (``SetTimeStateAndParametersFrom`` a clone): TAMSI keeps nothing
  between steps but the state.

Horizons (``steps`` > 1, and PyBullet and Drake always): central differences of the restored
state in paper coordinates, eps :data:`EPS` per coordinate, rate and torque, over the whole
horizon, not a chain of one-step Jacobians (the cost is the same: 2 x 22 runs against
2 x 24 steps per step, and a chain would multiply each step's difference noise).
``order=4``: the fourth-order combination (4 D(eps) - D(2 eps)) / 3 of two central differences
(twice the runs), whose truncation O(eps^4) leaves out the map's curvature (at rest, the
rocking frequency's dependence on the amplitude: 1.5e-7 to 2.9e-7 of it at eps 1e-3 in
second order). Angle differences are wrapped (:func:`~crossval.foundations.conventions.wrap_angle`).
Restored runs are bit-identical (:func:`restore_is_exact`).

The engine is left as it was: MuJoCo runs in its own MjData (the adapter's data untouched,
the model's damping and lock data restored), PyBullet's world is restored from a snapshot
taken on entry and its step and solver iterations set back, Drake's rig context is cloned on
entry and restored after.

``locked=True``: the engine's own lock, as ``simulate(locked=True)`` has it (MuJoCo's joint
equalities at a_i(0), PyBullet's position motors, Drake's ``Joint.Lock``); tau and the
pendulum rates must be zero.
"""

from __future__ import annotations

import numpy as np

from crossval.errors import CrossvalError, ParameterError
from crossval.foundations import conventions
from crossval.foundations.trajectory import LIFT_OFF_HEIGHT
from crossval.foundations.validation import lock_requested, vector
from crossval.lagrangian import constraint_matrix
from crossval.lagrangian.flow import Transition

#: Centred tangent-space differences of one MuJoCo step (MuJoCo's tangent units).
MUJOCO_EPS = 1e-6
#: Central differences of a restored state over a horizon: the perturbation of each paper
#: coordinate, rate and torque, per engine (paper units).
EPS = {"mujoco": 1e-5, "pybullet": 1e-5, "drake": 1e-5}
#: Seconds the engine runs from the written paper state before the interval (module docstring).
SETTLE = 0.02
#: Largest rolling-constraint residual |A(q) qd| of an input state, relative to its speed
#: scale R max(1, |rates|) + |(xd, yd)|: a state beyond it slips, and is not on the ground.
ROLLING_RESIDUAL = 1e-6


def _inputs(adapter, q, qd, tau, steps, locked):
    q, qd, tau = vector(q, 9, "q"), vector(qd, 9, "qd"), vector(tau, 4, "tau")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ParameterError(f"steps: {steps!r} must be an integer >= 1")
    locked = lock_requested(locked, qd, tau)
    conventions.check_not_gimbal_locked(float(q[1]), where="q")
    name = getattr(adapter, "name", None)
    if name not in _RUNNERS:
        raise ParameterError(f"engine {name!r}: no transition Jacobians here; engines with "
                             f"them: {', '.join(_RUNNERS)}")
    R = adapter.params.R
    residual = float(np.max(np.abs(constraint_matrix(q, adapter.params) @ qd)))
    scale = R * max(1.0, float(np.max(np.abs(np.r_[qd[:3], qd[5:]])))) + float(
        np.max(np.abs(qd[3:5])))
    if residual > ROLLING_RESIDUAL * scale:
        raise ParameterError(f"qd: the contact point slips at {residual:.3g} (|A(q) qd|; "
                             f"allowed {ROLLING_RESIDUAL:g} x {scale:.3g}): not a state rolling "
                             f"on the ground")
    return name, q, qd, tau, int(steps), locked


def _on_ground(engine: str, z: float, R: float, t: float) -> None:
    """CrossvalError when the settled centre is above the lift-off height (the engine left the
    ground: the state needs a pulling ground)."""
    if z > R * (1.0 + LIFT_OFF_HEIGHT):
        raise CrossvalError(f"{engine}: the robot left the ground while settling (centre at "
                            f"z = {z:.9g}, R = {R:g}, t = {t:.6g} s): no contact to linearize")


def _settle_steps(settle, dt: float) -> int:
    if isinstance(settle, bool) or not isinstance(settle, (int, float)) or not (
            np.isfinite(settle) and settle >= 0):
        raise ParameterError(f"settle: {settle!r} must be a finite number of seconds >= 0")
    return int(round(settle / dt))


def _paper_difference(x_plus: np.ndarray, x_minus: np.ndarray) -> np.ndarray:
    d = x_plus - x_minus
    d[:3] = conventions.wrap_angle(d[:3])
    return d


def central_differences(run, x, tau, eps: float, order: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """(A (18, 18), B (18, 4)) of x1 = run(x, tau) -> (18,) by central differences of step
    ``eps`` in each paper coordinate, rate and torque: ``order`` 2, D(eps) = (run(x + eps) -
    run(x - eps)) / (2 eps), truncation O(eps^2); ``order`` 4, (4 D(eps) - D(2 eps)) / 3,
    truncation O(eps^4), twice the runs."""
    def diff(f, h):
        return _paper_difference(f(h), f(-h)) / (2 * h)

    def column(f):
        d1 = diff(f, eps)
        return d1 if order == 2 else (4 * d1 - diff(f, 2 * eps)) / 3

    A, B = np.zeros((18, 18)), np.zeros((18, 4))
    for j in range(18):
        A[:, j] = column(lambda h, j=j: run(x + h * np.eye(18)[j], tau))
    for i in range(4):
        B[:, i] = column(lambda h, i=i: run(x, tau + h * np.eye(4)[i]))
    return A, B


def transition_jacobians(adapter, q, qd, tau=(0.0, 0.0, 0.0, 0.0), *, steps: int = 1,
                         locked: bool = False, eps: float | None = None,
                         settle: float = SETTLE, order: int = 2) -> Transition:
    """The engine's Transition over ``steps`` of its main-job step, from the state it reaches
    ``settle`` s after paper (q, qd) is written, ``tau`` held throughout (module docstring;
    ``Transition.x0`` is that state's paper reading). ``eps`` overrides the perturbation
    (MuJoCo's one step: :data:`MUJOCO_EPS`; else :data:`EPS`); ``order`` 4 takes the
    fourth-order differences of :func:`central_differences` (for every engine and horizon,
    MuJoCo's one step too). ParameterError for bad shapes, ``steps``, ``settle``, ``order``, a
    locked run with torque or rates, or an engine without them."""
    name, q, qd, tau, steps, locked = _inputs(adapter, q, qd, tau, steps, locked)
    if eps is not None and (isinstance(eps, bool) or not isinstance(eps, (int, float))
                            or not 0 < eps < 1):
        raise ParameterError(f"eps: {eps!r} must be a number in (0, 1)")
    if isinstance(order, bool) or order not in (2, 4):
        raise ParameterError(f"order: {order!r} must be 2 or 4")
    with _RUNNERS[name](adapter, steps, locked, q) as run:
        run.settle(q, qd, tau, _settle_steps(settle, run.dt))
        x0 = run.x_s.copy()
        if name == "mujoco" and steps == 1 and order == 2:
            A, B, method = run.one_step(tau, MUJOCO_EPS if eps is None else eps)
            eps = MUJOCO_EPS if eps is None else eps
        else:
            eps = EPS[name] if eps is None else eps
            A, B = central_differences(run, x0, tau, eps, order)
            method = ("central differences of a restored state" if order == 2 else
                      "fourth-order central differences of a restored state")
        x1 = run(x0, tau)
        return Transition(A, B, run.dt, steps, method, float(eps),
                          {**run.settings(), "settle_s": float(settle)}, x0, x1)


def restore_is_exact(adapter, q, qd, tau=(0.0, 0.0, 0.0, 0.0), *, steps: int = 1,
                     locked: bool = False, settle: float = SETTLE) -> bool:
    """Whether the restore is exact: ``steps`` from the restored snapshot of the settled state
    give the same doubles as the engine's uninterrupted run through it (the settle run
    ``steps`` longer), and two runs from the restored, paper-written state give the same
    doubles (the paper write rounds the state, so it is compared with itself)."""
    name, q, qd, tau, steps, locked = _inputs(adapter, q, qd, tau, steps, locked)
    with _RUNNERS[name](adapter, steps, locked, q) as run:
        n = _settle_steps(settle, run.dt)
        run.settle(q, qd, tau, n + steps)
        straight = run.x_s.copy()
        run.settle(q, qd, tau, n)
        replayed = run.replay(tau)
        a, b = run(run.x_s, tau), run(run.x_s, tau)
    return bool(np.array_equal(a, b) and np.array_equal(replayed, straight))


def _floating(x: np.ndarray, z: float, vz: float, R: float) -> dict:
    """Floating-base quantities of paper x (18,) with the engine's own vertical position z and
    velocity vz (:func:`~crossval.foundations.conventions.paper_to_floating`, z and vz
    replaced)."""
    f = conventions.paper_to_floating(x[:9], x[9:], R)
    f["W_p"][2], f["W_v"][2] = z, vz
    return f


# -- MuJoCo ---------------------------------------------------------------------------------------
class _MujocoRuns:
    """The adapter pointed at its own scratch MjData (and at the locked variant when locked),
    the main job's damping and locks set, until exit (module docstring)."""

    def __init__(self, adapter, steps: int, locked: bool, q0: np.ndarray):
        self.eng, self.steps, self.locked, self.q0 = adapter, steps, locked, q0

    def __enter__(self):
        import mujoco

        e = self.eng
        self._saved_md = (e.model, e.data)
        m = e._locked_variant()[0] if self.locked else e.model
        self.m, self.d = m, mujoco.MjData(m)
        if m.na or m.nu != 4:
            raise ParameterError(f"mujoco: the model has na = {m.na}, nu = {m.nu}; expected no "
                                 f"activations and 4 motors")
        self._saved = (m.dof_damping.copy(), m.eq_data.copy(), m.eq_solref.copy())
        e.model, e.data = m, self.d
        e._set_damping(m)
        self.dt = float(m.opt.timestep)
        if self.locked:
            from crossval.engines.mujoco_ import LOCK_SOLREF

            m.eq_data[:, 0] = self.q0[5:] - m.qpos0[e._pend_qadr]
            m.eq_solref[:] = (max(LOCK_SOLREF[0], 2.0 * self.dt), LOCK_SOLREF[1])
        return self

    def __exit__(self, *exc):
        m = self.m
        m.dof_damping[:], m.eq_data[:], m.eq_solref[:] = self._saved
        self.eng.model, self.eng.data = self._saved_md
        return False

    def settings(self) -> dict:
        return {**self.eng.settings(), "damping": "params' b_motor, b_roll as dof damping",
                "lock": "joint equalities a_i = a_i(0)" if self.locked else "none"}

    def _read(self) -> np.ndarray:
        return np.concatenate(self.eng.paper_state(where="mujoco transition"))

    def settle(self, q, qd, tau, n: int) -> None:
        import mujoco

        m, d = self.m, self.d
        mujoco.mj_resetData(m, d)
        self.eng.set_state(q, qd)
        d.ctrl[:] = tau
        if n:
            mujoco.mj_step(m, d, n)
        self._snap = (d.qpos.copy(), d.qvel.copy(), d.qacc_warmstart.copy(), d.time)
        _on_ground("mujoco", float(d.qpos[self.eng._free_q + 2]), self.eng.params.R, d.time)
        self.x_s = self._read()

    def _restore(self, tau) -> None:
        d = self.d
        d.qpos[:], d.qvel[:], d.qacc_warmstart[:], d.time = self._snap
        d.ctrl[:] = tau

    def replay(self, tau) -> np.ndarray:
        """``steps`` from the restored snapshot as it is (no paper write)."""
        import mujoco

        self._restore(tau)
        mujoco.mj_step(self.m, self.d, self.steps)
        return self._read()

    def __call__(self, x, tau) -> np.ndarray:
        import mujoco

        e, d = self.eng, self.d
        self._restore(tau)
        fq, fv = e._free_q, e._free_v
        f = _floating(x, self._snap[0][fq + 2], self._snap[1][fv + 2], e.params.R)
        d.qpos[fq:fq + 3], d.qpos[fq + 3:fq + 7] = f["W_p"], f["quat_wxyz"]
        d.qpos[e._pend_qadr] = f["alpha"]
        d.qvel[fv:fv + 3], d.qvel[fv + 3:fv + 6] = f["W_v"], f["B_omega"]
        d.qvel[e._pend_vadr] = f["alpha_d"]
        mujoco.mj_step(self.m, d, self.steps)
        return self._read()

    def one_step(self, tau, eps: float, use_mjd: bool = False):
        """(A, B, method) of one step from the snapshot itself: tangent differences (or
        ``mjd_transitionFD``), mapped to paper coordinates."""
        import mujoco

        m, d = self.m, self.d
        self._restore(tau)
        mujoco.mj_forward(m, d)
        if use_mjd:
            A_mj, B_mj = np.zeros((2 * m.nv, 2 * m.nv)), np.zeros((2 * m.nv, m.nu))
            mujoco.mjd_transitionFD(m, d, eps, True, A_mj, B_mj, None, None)
            method = "mjd_transitionFD (centred)"
        else:
            A_mj, B_mj = mujoco_tangent_differences(m, d, eps)
            method = "central differences in MuJoCo's tangent space (mjd_transitionFD's)"
        self._restore(tau)
        mujoco.mj_step(m, d)
        x1 = self._read()
        J_out = mujoco_paper_map(self.eng, x1[:9], x1[9:])
        A = J_out @ A_mj @ mujoco_tangent_map(self.eng, self.x_s[:9], self.x_s[9:])
        return A, J_out @ B_mj, method


def mujoco_tangent_map(adapter, q, qd) -> np.ndarray:
    """J (20, 18): MuJoCo's tangent dz = (dqpos, dqvel) (dof order) of a paper perturbation
    dx = (dq, dqd) at (q, qd): [[T, 0], [Tq, T]] (module docstring)."""
    T = conventions.paper_velocity_jacobian(q)
    Tq = np.column_stack([conventions.paper_velocity_jacobian_dot(q, e) @ qd for e in np.eye(9)])
    J = np.zeros((20, 18))
    rows = np.asarray(adapter._nu_idx)  # order [W_v, B_omega, a_d] -> MuJoCo's dofs
    J[rows, :9] = T
    J[10 + rows, :9] = Tq
    J[10 + rows, 9:] = T
    return J


def mujoco_paper_map(adapter, q, qd) -> np.ndarray:
    """J_out^- (18, 20): the paper perturbation of a MuJoCo tangent dz at paper (q, qd), the
    centre's vertical position and velocity dropped (module docstring)."""
    J = mujoco_tangent_map(adapter, q, qd)
    z = adapter._free_v + 2  # the free joint's world z (position and velocity)
    ext = np.zeros((20, 20))
    ext[:, :18] = J
    ext[z, 18] = 1.0
    ext[10 + z, 19] = 1.0
    return np.linalg.inv(ext)[:18]


def mujoco_tangent_differences(m, d, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_mj (2 nv, 2 nv), B_mj (2 nv, nu)) of one ``mj_step`` from the state in ``d`` (qpos,
    qvel, ctrl; no activations) by central differences in MuJoCo's tangent space, as
    ``mjd_transitionFD`` (centred) takes them: positions perturbed by ``mj_integratePos``,
    outputs differenced by ``mj_differentiatePos`` against the nominal step's; every run from
    the nominal qpos, qvel, ctrl and warm start. Any integrator (``mjd_transitionFD`` refuses
    RK4)."""
    import mujoco

    nv, nu = m.nv, m.nu
    qpos0, qvel0, ctrl0 = d.qpos.copy(), d.qvel.copy(), d.ctrl.copy()
    warm0, time0 = d.qacc_warmstart.copy(), d.time

    def step(qpos, qvel, ctrl):
        d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, ctrl
        d.qacc_warmstart[:], d.time = warm0, time0
        mujoco.mj_step(m, d)
        return d.qpos.copy(), d.qvel.copy()

    p_nom, v_nom = step(qpos0, qvel0, ctrl0)
    dz = np.zeros(nv)

    def out(qv):
        mujoco.mj_differentiatePos(m, dz, 1.0, p_nom, qv[0])
        return np.concatenate([dz, qv[1] - v_nom])

    A, B = np.zeros((2 * nv, 2 * nv)), np.zeros((2 * nv, nu))
    for i in range(nv):
        col = []
        for sgn in (1.0, -1.0):
            qp, dv = qpos0.copy(), np.zeros(nv)
            dv[i] = sgn * eps
            mujoco.mj_integratePos(m, qp, dv, 1.0)
            col.append(out(step(qp, qvel0, ctrl0)))
        A[:, i] = (col[0] - col[1]) / (2 * eps)
        col = [out(step(qpos0, qvel0 + sgn * eps * np.eye(nv)[i], ctrl0)) for sgn in (1.0, -1.0)]
        A[:, nv + i] = (col[0] - col[1]) / (2 * eps)
    for i in range(nu):
        col = [out(step(qpos0, qvel0, ctrl0 + sgn * eps * np.eye(nu)[i])) for sgn in (1.0, -1.0)]
        B[:, i] = (col[0] - col[1]) / (2 * eps)
    d.qpos[:], d.qvel[:], d.ctrl[:], d.qacc_warmstart[:], d.time = qpos0, qvel0, ctrl0, warm0, time0
    return A, B


def mujoco_one_step(adapter, q, qd, tau=(0.0, 0.0, 0.0, 0.0), *, integrator: str | None = None,
                    use_mjd: bool = False, eps: float = MUJOCO_EPS,
                    settle: float = SETTLE) -> Transition:
    """One MuJoCo step's Transition as :func:`transition_jacobians` takes it, with the model's
    integrator set to ``integrator`` for the call (None: the MJCF's; restored after) and, with
    ``use_mjd``, ``mujoco.mjd_transitionFD`` itself in place of the tangent differences (it
    takes "Euler", "implicit", "implicitfast", not RK4): the cross-check of
    :func:`mujoco_tangent_differences` and of the maps."""
    from crossval.engines.mujoco_ import integrator_named

    name, q, qd, tau, _, _ = _inputs(adapter, q, qd, tau, 1, False)
    if name != "mujoco":
        raise ParameterError(f"engine {name!r}: mujoco_one_step needs the MuJoCo adapter")
    m = adapter.model
    saved = m.opt.integrator
    try:
        if integrator is not None:
            m.opt.integrator = integrator_named(integrator)
        if use_mjd and m.opt.integrator == integrator_named("RK4"):
            raise ParameterError("integrator: mjd_transitionFD does not support RK4")
        with _MujocoRuns(adapter, 1, False, q) as run:
            run.settle(q, qd, tau, _settle_steps(settle, run.dt))
            A, B, method = run.one_step(tau, eps, use_mjd)
            return Transition(A, B, run.dt, 1, method, eps, run.settings(), run.x_s.copy(),
                              run(run.x_s, tau))
    finally:
        m.opt.integrator = saved


# -- PyBullet -------------------------------------------------------------------------------------
class _PybulletRuns:
    """A snapshot of the world taken on entry (restored on exit with the step and solver
    iterations), the main job's step and iterations, the lock motors when locked."""

    def __init__(self, adapter, steps: int, locked: bool, q0: np.ndarray):
        self.eng, self.steps, self.locked, self.q0 = adapter, steps, locked, q0
        self._states: list[int] = []

    def __enter__(self):
        import pybullet

        from crossval.engines import pybullet_ as P

        e, cid = self.eng, self.eng.cid
        if e.params.b_motor or e.params.b_roll:
            raise ParameterError("pybullet transition: damped robots (b_motor, b_roll) are not "
                                 "covered (the adapter applies PyBullet's damping per step)")
        prm = pybullet.getPhysicsEngineParameters(physicsClientId=cid)
        self._saved = (prm["fixedTimeStep"], prm["numSolverIterations"])
        self._entry = pybullet.saveState(physicsClientId=cid)
        pybullet.setTimeStep(P.DEFAULT_DT, physicsClientId=cid)
        pybullet.setPhysicsEngineParameter(numSolverIterations=P.DEFAULT_SOLVER_ITERATIONS,
                                           physicsClientId=cid)
        self.dt = P.DEFAULT_DT
        if self.locked:
            pybullet.setJointMotorControlArray(
                e.floating_body, e._pend, pybullet.POSITION_CONTROL,
                targetPositions=self.q0[5:].tolist(), targetVelocities=[0.0] * 4,
                forces=[P.LOCK_MAX_TORQUE] * 4, positionGains=[P.LOCK_POSITION_GAIN] * 4,
                velocityGains=[P.LOCK_VELOCITY_GAIN] * 4, physicsClientId=cid)
        return self

    def __exit__(self, *exc):
        import pybullet

        e, cid = self.eng, self.eng.cid
        if self.locked:
            pybullet.setJointMotorControlArray(e.floating_body, e._pend, pybullet.VELOCITY_CONTROL,
                                               forces=[0.0] * 4, physicsClientId=cid)
        pybullet.restoreState(self._entry, physicsClientId=cid)
        for s in [self._entry, *self._states]:
            pybullet.removeState(s, physicsClientId=cid)
        pybullet.setTimeStep(self._saved[0], physicsClientId=cid)
        pybullet.setPhysicsEngineParameter(numSolverIterations=self._saved[1], physicsClientId=cid)
        return False

    def settings(self) -> dict:
        return {**self.eng.settings(), "lock": "position motors" if self.locked else "none"}

    def _read(self) -> np.ndarray:
        W_p, W_R_B, W_v, W_w, alpha, alpha_d = self.eng.floating_state()
        return np.concatenate(conventions.floating_to_paper(
            W_p, W_R_B, W_v, W_R_B.T @ W_w, alpha, alpha_d, where="pybullet transition"))

    def _step(self, tau, n: int) -> None:
        from crossval.engines import pybullet_ as P

        e = self.eng
        P.held_steps(e.cid, e.floating_body, e._pend, None if self.locked else tau.tolist(),
                     self.dt, n)

    def settle(self, q, qd, tau, n: int) -> None:
        import pybullet

        e, cid = self.eng, self.eng.cid
        # lifted clear of the ground, a collision pass frees the contact manifold of any
        # earlier run: every settle starts as a fresh contact
        e.set_state(q, qd)
        pos, orn = pybullet.getBasePositionAndOrientation(e.floating_body, physicsClientId=cid)
        pybullet.resetBasePositionAndOrientation(
            e.floating_body, [pos[0], pos[1], pos[2] + 2 * e.params.R], orn, physicsClientId=cid)
        pybullet.performCollisionDetection(physicsClientId=cid)
        e.set_state(q, qd)
        if n:
            self._step(tau, n)
        self._snap = pybullet.saveState(physicsClientId=cid)
        self._states.append(self._snap)
        W_p, _, W_v, _, _, _ = e.floating_state()
        self._vertical = (float(W_p[2]), float(W_v[2]))
        _on_ground("pybullet", self._vertical[0], e.params.R, n * self.dt)
        self.x_s = self._read()

    def replay(self, tau) -> np.ndarray:
        """``steps`` from the restored snapshot as it is (no paper write)."""
        import pybullet

        pybullet.restoreState(self._snap, physicsClientId=self.eng.cid)
        self._step(tau, self.steps)
        return self._read()

    def __call__(self, x, tau) -> np.ndarray:
        import pybullet

        e, cid = self.eng, self.eng.cid
        pybullet.restoreState(self._snap, physicsClientId=cid)
        e.write_floating(_floating(x, *self._vertical, e.params.R))
        self._step(tau, self.steps)
        return self._read()


# -- Drake ----------------------------------------------------------------------------------------
class _DrakeRuns:
    """The default contact rig, its context cloned on entry and restored on exit."""

    def __init__(self, adapter, steps: int, locked: bool, q0: np.ndarray):
        self.eng, self.steps, self.locked = adapter, steps, locked
        self._log: list[str] = []

    def __enter__(self):
        from crossval.engines import drake_ as DR

        self.rig = self.eng.contact_rig(DR.ContactSettings())
        self.dt = float(self.rig.settings.dt)
        self._saved = self.rig.simulator.get_mutable_context().Clone()
        return self

    def __exit__(self, *exc):
        self.rig.simulator.get_mutable_context().SetTimeStateAndParametersFrom(self._saved)
        self.rig.simulator.Initialize()
        return False

    def settings(self) -> dict:
        from crossval.engines import drake_ as DR

        return {**DR.settings_dict(self.rig.settings), "b_motor": self.eng.params.b_motor,
                "b_roll": self.eng.params.b_roll,
                "lock": DR.LOCK_MECHANISM if self.locked else DR.NO_LOCK}

    def _advance(self, n_total: int) -> None:
        from crossval.engines import drake_ as DR

        try:  # to just after update n_total (no rounding of event times)
            self.rig.simulator.AdvanceTo((n_total - 0.5) * self.dt)
        except RuntimeError as exc:
            raise DR.solver_failure(self.rig, exc) from None

    def _read(self) -> np.ndarray:
        q, qd, _, _ = self.eng._sample(self.rig, 0.0, None)
        return np.concatenate([q, qd])

    def settle(self, q, qd, tau, n: int) -> None:
        from crossval.engines import drake_ as DR

        rig = self.rig
        with DR.quiet_drake(self._log):
            _, self._actuation = self.eng._reset(rig, q, qd, self.locked)
            self._actuation.FixValue(rig.plant_context, tau)
            if n:
                self._advance(n)
        self._n = n
        ctx = rig.simulator.get_mutable_context()
        self._snap = ctx.Clone()
        p, c = rig.plant, rig.plant_context
        self._vertical = (float(p.EvalBodyPoseInWorld(c, rig.shell).translation()[2]),
                          float(p.EvalBodySpatialVelocityInWorld(c, rig.shell).translational()[2]))
        _on_ground("drake", self._vertical[0], self.eng.params.R, n * self.dt)
        self.x_s = self._read()

    def replay(self, tau) -> np.ndarray:
        """``steps`` from the restored snapshot as it is (no paper write)."""
        from crossval.engines import drake_ as DR

        sim = self.rig.simulator
        sim.get_mutable_context().SetTimeStateAndParametersFrom(self._snap)
        self._actuation.FixValue(self.rig.plant_context, tau)
        with DR.quiet_drake(self._log):
            sim.Initialize()
            self._advance(self._n + self.steps)
        return self._read()

    def __call__(self, x, tau) -> np.ndarray:
        from pydrake.math import RigidTransform, RotationMatrix
        from pydrake.multibody.math import SpatialVelocity

        from crossval.engines import drake_ as DR

        rig = self.rig
        sim = rig.simulator
        sim.get_mutable_context().SetTimeStateAndParametersFrom(self._snap)
        p, c = rig.plant, rig.plant_context
        f = _floating(x, *self._vertical, self.eng.params.R)
        p.SetFreeBodyPose(c, rig.shell, RigidTransform(RotationMatrix(f["W_R_B"]), f["W_p"]))
        p.SetFreeBodySpatialVelocity(c, rig.shell, SpatialVelocity(f["W_omega"], f["W_v"]))
        for j, a, ad in zip(rig.joints, f["alpha"], f["alpha_d"]):
            j.set_angle(c, float(a))
            j.set_angular_rate(c, float(ad))
        self._actuation.FixValue(c, tau)
        with DR.quiet_drake(self._log):
            sim.Initialize()
            self._advance(self._n + self.steps)
        return self._read()


_RUNNERS = {"mujoco": _MujocoRuns, "pybullet": _PybulletRuns, "drake": _DrakeRuns}
