"""MuJoCo adapter: M(q), bias and gravity through the free joint, and soft-contact rolling.

Model: the committed MJCF (free joint ``root``, ground plane, motors ``motor_1..4``).
Conventions: qpos = [W_p, quat wxyz, a1..a4]; qvel = [W_v (world linear velocity of the body
origin), B_omega (body-frame angular velocity), a_d]. Paper coordinates through the velocity
map nu = T qd (conventions.paper_velocity_jacobian):

    M_paper = T^T M_mj T,   b_paper = T^T (M_mj Tdot qd + qfrc_bias),   G_paper = T^T g_mj.

Engine defaults that change physics, and how the MJCF sets them:

* ``inertiafromgeom="false"``: inertias are the file's, never computed from geoms;
* joint ``damping=0``, ``armature=0``, ``frictionloss=0`` (defaults, written explicitly);
* geom ``density=0`` and bobs' geoms ``contype=conaffinity=0`` (visual only);
* contact: ``cone="elliptic"``, ``impratio=100``, ``condim=3`` (no torsional friction, as in the
  paper), stiff ``solref``/``solimp``, ``integrator="RK4"``; see crossval.models.MUJOCO_OPTIONS.
* ``flag energy="enable"`` so data.energy is filled.

Options of :meth:`MujocoEngine.simulate` that change the model for one run (restored after it):

* ``locked=True``: a second model compiled in memory (``mujoco.MjSpec`` from the same MJCF, once
  per adapter, lazily) with four joint equality constraints ``a_i - a_i(0) = 0`` (``mjEQ_JOINT``,
  one joint; the constant a_i(0) - qpos0_i is written into ``model.eq_data`` per run), solved
  with the contacts by the same Newton solver, with :data:`LOCK_SOLREF` and :data:`LOCK_SOLIMP`.
  The committed MJCF is unchanged.
* ``gravity=W_g``: ``model.opt.gravity = W_g``. MuJoCo's potential energy
  (``mj_energyPos``: U = -sum_b m_b W_g . W_p_b over the bodies' centres of mass) follows it.
"""

from __future__ import annotations

import os

import numpy as np

from crossval import models
from crossval.engines import base
from crossval.engines.base import AdapterBase, Capabilities, ModelFacts, ModelFiles, PlantBase
from crossval.errors import EngineNotAvailable
from crossval.foundations import conventions
from crossval.foundations.conventions import FloatingState
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.validation import gravity_vector, lock_requested

# no OpenGL context: MuJoCo's renderer is never used here, and its GLFW probe starts a Python
# subprocess at import (a Ctrl-C landing in it prints that interpreter's fatal error)
os.environ.setdefault("MUJOCO_GL", "disable")

try:
    import mujoco
except ImportError as exc:  # pragma: no cover
    raise EngineNotAvailable(f"mujoco cannot be imported ({exc}); pip install mujoco") from None

NAME = "mujoco"

#: solref (timeconst s, dampratio) of the pendulum locks: MuJoCo's stiffest safe time constant
#: at the MJCF's timestep 1e-4 (refsafe clamps timeconst to >= 2 dt), critically damped; a larger
#: simulate(dt=) raises it to 2 dt for that run (recorded in settings["lock"]).
LOCK_SOLREF = (2e-4, 1.0)
#: solimp of the pendulum locks: impedance 0.9999 (MuJoCo's maximum) at any violation.
LOCK_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)


def load_model(path) -> mujoco.MjModel:
    """Compile an MJCF file; ModelError naming the file on any problem."""
    path = base.validated_model_file(path)
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except Exception as exc:
        raise base.engine_load_error(path, NAME, exc) from None


def integrator_named(integrator: str) -> mujoco.mjtIntegrator:
    """MuJoCo's integrator ``mjINT_<INTEGRATOR>`` (any case: "rk4", "implicitfast", ...);
    ParameterError naming it if MuJoCo has none."""
    from crossval.errors import ParameterError

    try:
        return getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    except AttributeError:
        raise ParameterError(f"integrator: unknown MuJoCo integrator {integrator!r}") from None


def cone_named(cone: str) -> mujoco.mjtCone:
    """MuJoCo's friction cone by name ("elliptic", "pyramidal"); ParameterError otherwise."""
    cones = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}
    if cone not in cones:
        from crossval.errors import ParameterError

        raise ParameterError(f"mujoco: cone {cone!r}: expected one of {', '.join(cones)}")
    return cones[cone]


def warning_counts(data: mujoco.MjData) -> dict[str, int]:
    """Nonzero MuJoCo warning counters by name (empty when clean)."""
    out = {}
    for name, w in mujoco.mjtWarning.__members__.items():
        if name == "mjNWARNING":
            continue
        n = int(data.warning[int(w)].number)
        if n:
            out[name] = n
    return out


def full_mass_matrix(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Dense M (nv, nv) after mj_forward (handles the mj_fullM signature change at 3.10)."""
    M = np.zeros((model.nv, model.nv))
    if _FULLM_TAKES_QM:
        mujoco.mj_fullM(model, M, data.qM)
    else:
        mujoco.mj_fullM(model, data, M)
    return M


class MujocoEngine(AdapterBase):
    """MuJoCo on the committed MJCF. Shapes: q, qd (9,) paper coordinates."""

    name = NAME
    capabilities = Capabilities(contact=True, friction=models.CONTACT_FRICTION, energy=True, locked_runs=True,
                                warning_counters=True, closed_loop=True, model_file_mutations=True,
                                color="#d62728", linestyle="-.",
                                notes=("soft contact, elliptic cone",))

    def __init__(self, params: RobotParams = PAPER, files: ModelFiles | None = None):
        self.params = params
        self.path = (files or ModelFiles.for_params(params)).mjcf
        self.model = load_model(self.path)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._bob_bodies = [m.body(f"bob_{i + 1}").id for i in range(4)]
        self._shell = m.body("shell").id
        jids = [m.joint(n).id for n in models.PENDULUM_JOINTS]
        self._pend_jids = jids
        self._pend_qadr = [int(m.jnt_qposadr[j]) for j in jids]
        self._pend_vadr = [int(m.jnt_dofadr[j]) for j in jids]
        self._free_q = int(m.jnt_qposadr[m.joint("root").id])
        self._free_v = int(m.jnt_dofadr[m.joint("root").id])
        # Map the 10 free-model velocities onto the order [W_v, B_omega, a_d] used by T.
        self._nu_idx = list(range(self._free_v, self._free_v + 6)) + self._pend_vadr
        self._locked = None  # (model, data) with the pendulum locks, built by _locked_variant

    def _locked_variant(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """The committed MJCF plus four joint equalities a_i = const (equality i locks
        pendulum i+1), compiled in memory once; same bodies, joints and addresses as self.model."""
        if self._locked is None:
            spec = mujoco.MjSpec.from_file(str(self.path))
            for jname in models.PENDULUM_JOINTS:
                spec.add_equality(name=f"lock_{jname}", type=mujoco.mjtEq.mjEQ_JOINT,
                                  objtype=mujoco.mjtObj.mjOBJ_JOINT, name1=jname,
                                  solref=list(LOCK_SOLREF), solimp=list(LOCK_SOLIMP))
            model = spec.compile()
            if (model.nq, model.nv, model.neq) != (self.model.nq, self.model.nv, 4):
                from crossval.errors import ModelError

                raise ModelError(f"{self.path}: the locked MuJoCo variant has nq, nv, neq = "
                                 f"{model.nq}, {model.nv}, {model.neq}")
            model.eq_data[:] = 0.0  # one joint: a_i - qpos0_i - eq_data[i, 0] = 0 (set per run)
            self._locked = (model, mujoco.MjData(model))
        return self._locked

    # -- coordinates --------------------------------------------------------------------------
    def set_state(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Write paper (q, qd) into data.qpos / data.qvel (shell centre at height R)."""
        f = conventions.paper_to_floating(q, qd, self.params.R)
        d = self.data
        d.qpos[self._free_q:self._free_q + 3] = f["W_p"]
        d.qpos[self._free_q + 3:self._free_q + 7] = f["quat_wxyz"]
        d.qpos[self._pend_qadr] = f["alpha"]
        d.qvel[self._free_v:self._free_v + 3] = f["W_v"]
        d.qvel[self._free_v + 3:self._free_v + 6] = f["B_omega"]
        d.qvel[self._pend_vadr] = f["alpha_d"]

    def shell_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W_p, W_R_B) of the shell after writing paper q through the free joint."""
        self.set_state(base.as_vector(q, 9, "q"), np.zeros(9))
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.xpos[self._shell].copy(), self.data.xmat[self._shell].reshape(3, 3).copy()

    def _full_m(self) -> np.ndarray:
        return full_mass_matrix(self.model, self.data)[np.ix_(self._nu_idx, self._nu_idx)]

    def floating_mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Free-joint M (10, 10), velocity order [W_v, B_omega, a_d], at paper configuration q."""
        self.set_state(base.as_vector(q, 9, "q"), np.zeros(9))
        mujoco.mj_forward(self.model, self.data)
        return self._full_m()

    # -- Engine protocol ----------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) (9, 9) in paper coordinates: T^T M_mj T."""
        q = base.as_vector(q, 9, "q")
        T = conventions.paper_velocity_jacobian(q)
        return T.T @ self.floating_mass_matrix(q) @ T

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """V + G (9,): T^T (M_mj Tdot qd + qfrc_bias)."""
        q = base.as_vector(q, 9, "q")
        qd = base.as_vector(qd, 9, "qd")
        self.set_state(q, qd)
        mujoco.mj_forward(self.model, self.data)
        T = conventions.paper_velocity_jacobian(q)
        Td = conventions.paper_velocity_jacobian_dot(q, qd)
        b = self.data.qfrc_bias[self._nu_idx]
        return T.T @ (self._full_m() @ (Td @ qd) + b)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G (9,): T^T qfrc_bias at zero velocity."""
        q = base.as_vector(q, 9, "q")
        self.set_state(q, np.zeros(9))
        mujoco.mj_forward(self.model, self.data)
        return conventions.paper_velocity_jacobian(q).T @ self.data.qfrc_bias[self._nu_idx]

    def facts(self, alpha: np.ndarray) -> ModelFacts:
        """Model facts with the shell at the origin (identity orientation) and angles alpha."""
        alpha = base.as_vector(alpha, 4, "alpha")
        m, d = self.model, self.data
        d.qpos[:] = 0.0
        d.qvel[:] = 0.0
        d.qpos[self._free_q + 3] = 1.0
        d.qpos[self._pend_qadr] = alpha
        mujoco.mj_forward(m, d)
        centre = d.xpos[self._shell].copy()
        M = full_mass_matrix(m, d)
        rot = slice(self._free_v + 3, self._free_v + 6)
        return ModelFacts(
            total_mass=float(m.body_mass.sum()),
            com=d.subtree_com[self._shell] - centre,
            inertia=M[rot, rot].copy(),
            joint_axes=np.array([d.xaxis[j] for j in self._pend_jids]),
            bob_positions=np.array([d.xipos[b] - centre for b in self._bob_bodies]),
        )

    def versions(self) -> dict[str, str]:
        return {"mujoco": mujoco.__version__}

    def settings(self) -> dict:
        """The compiled model's options (what a simulation runs with by default)."""
        m = self.model
        integrators = {int(v): k[6:] for k, v in mujoco.mjtIntegrator.__members__.items()}
        return {"dt": float(m.opt.timestep), "integrator": integrators[int(m.opt.integrator)],
                "cone": "elliptic" if m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC else "pyramidal",
                "impratio": float(m.opt.impratio), "tolerance": float(m.opt.tolerance),
                "iterations": int(m.opt.iterations),
                "solver": {int(v): k[6:] for k, v in mujoco.mjtSolver.__members__.items()}[int(m.opt.solver)],
                "solref": m.geom_solref[0].tolist(), "solimp": m.geom_solimp[0].tolist(),
                "gravity": m.opt.gravity.tolist(),
                "condim": int(m.geom_condim[0]), "friction": float(m.geom_friction[0][0]),
                "dof_damping": float(np.max(m.dof_damping)), "dof_armature": float(np.max(m.dof_armature)),
                "dof_frictionloss": float(np.max(m.dof_frictionloss))}

    def energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """K + U from MuJoCo's own energy terms (mj_energyPos, mj_energyVel)."""
        self.set_state(base.as_vector(q, 9, "q"), base.as_vector(qd, 9, "qd"))
        mujoco.mj_forward(self.model, self.data)
        mujoco.mj_energyPos(self.model, self.data)
        mujoco.mj_energyVel(self.model, self.data)
        return float(self.data.energy[0] + self.data.energy[1])

    def closed_loop_plant(self, q0: np.ndarray, qd0: np.ndarray, *, dt: float | None = None,
                          integrator: str | None = None) -> MujocoPlant:
        """The model at paper (q0, qd0), t = 0, for a closed loop (:class:`MujocoPlant`);
        ``dt`` and ``integrator`` override the MJCF's until the plant is closed."""
        return MujocoPlant(self, q0, qd0, dt=dt, integrator=integrator)

    def rest_warnings(self, seconds: float = 1.0) -> dict[str, int]:
        """Step the model from qpos0 at rest for ``seconds``; nonzero warning counters."""
        data = mujoco.MjData(self.model)
        mujoco.mj_resetData(self.model, data)
        for _ in range(int(round(seconds / self.model.opt.timestep))):
            mujoco.mj_step(self.model, data)
        return warning_counts(data)

    # -- contact simulation ---------------------------------------------------------------------
    def paper_state(self, *, where: str = "") -> tuple[np.ndarray, np.ndarray]:
        """Paper (q, qd) of the current data (the centre's height and vertical speed dropped)."""
        d = self.data
        W_p = d.qpos[self._free_q:self._free_q + 3]
        W_R_B = conventions.quat_wxyz_to_matrix(d.qpos[self._free_q + 3:self._free_q + 7])
        return conventions.floating_to_paper(W_p, W_R_B, d.qvel[self._free_v:self._free_v + 3],
                                             d.qvel[self._free_v + 3:self._free_v + 6], d.qpos[self._pend_qadr],
                                             d.qvel[self._pend_vadr], where=where)

    def normal_force(self) -> float:
        """Sum of the normal forces of the shell-floor contacts (force units)."""
        m, d = self.model, self.data
        total = 0.0
        f6 = np.zeros(6)
        for i in range(d.ncon):
            mujoco.mj_contactForce(m, d, i, f6)
            total += f6[0]
        return total

    def simulate(self, initial, t_end=None, *, tau=None, dt: float | None = None,
                 n_samples: int = 501, integrator: str | None = None, impratio: float | None = None,
                 solref: tuple[float, float] | None = None, locked: bool = False,
                 gravity=None, cone: str | None = None):
        """Soft-contact rolling on the ground plane; returns a Trajectory (source "mujoco").

        The initial state puts the centre at height R (the shell touching the floor), with the
        paper's (q0, qd0) mapped through the free joint. Motors apply the scenario's torques
        (ctrl = tau, gear 1); params.b_motor and params.b_roll become the run's dof damping.
        Settings default to the MJCF's (see crossval.models); ``dt``,
        ``integrator`` ("RK4", "Euler", "implicit", "implicitfast"), ``impratio``, ``solref`` and
        ``cone`` ("elliptic" or "pyramidal") override them for this run. Energy is data.energy
        (potential + kinetic); applied work is tau . (a(t) - a(0)) for constant torques (exact)
        and the trapezoid rule otherwise.

        ``locked=True`` holds a1..a4 at a(0) relative to the shell (one rigid body) by the locked
        variant's joint equalities a_i - a_i(0) = 0 (solref :data:`LOCK_SOLREF`, timeconst raised
        to 2 dt if dt is larger; solimp :data:`LOCK_SOLIMP`); the measured angles are reported
        (they drift by the constraint's softness). It refuses nonzero qd0[5:] and nonzero or
        callable torques. ``gravity`` (3,) replaces opt.gravity (default the MJCF's (0, 0, -g));
        the energy's U = -sum_b m_b gravity . W_p_b follows it. ``settings["lock"]`` names the
        mechanism ("none" unlocked), ``settings["gravity"]`` the vector used.
        """
        import time as _time

        from crossval.engines.base import sample_grid, tau_function
        from crossval.foundations.scenarios import resolve as resolve_run
        from crossval.foundations.trajectory import Trajectory

        name, q0, qd0, tau, t_end = resolve_run(initial, t_end, tau, self.params)
        W_g = None if gravity is None else gravity_vector(gravity, self.params.g)
        locked = lock_requested(locked, qd0, tau)
        unlocked = (self.model, self.data)
        if locked:
            # the run's methods (set_state, paper_state, normal_force, settings) read self.model
            # and self.data: point them at the locked variant until the finally below
            self.model, self.data = self._locked_variant()
        m = self.model
        saved = (m.opt.timestep, m.opt.integrator, m.opt.impratio, m.geom_solref.copy(),
                 m.dof_damping.copy(), m.opt.gravity.copy(), m.opt.cone)
        try:
            if W_g is not None:
                m.opt.gravity[:] = W_g
            self._set_damping(m)
            if dt is not None:
                m.opt.timestep = dt
            if integrator is not None:
                m.opt.integrator = integrator_named(integrator)
            if impratio is not None:
                m.opt.impratio = impratio
            if solref is not None:
                m.geom_solref[:] = np.asarray(solref, dtype=float)
            if cone is not None:
                m.opt.cone = cone_named(cone)
            ts, steps, h = sample_grid(t_end, n_samples, m.opt.timestep)
            m.opt.timestep = h
            lock = "none"
            if locked:
                m.eq_data[:, 0] = q0[5:] - m.qpos0[self._pend_qadr]
                m.eq_solref[:] = (max(LOCK_SOLREF[0], 2.0 * h), LOCK_SOLREF[1])
                lock = (f"joint equality a_i = a_i(0), solref {m.eq_solref[0].tolist()}, "
                        f"solimp {m.eq_solimp[0].tolist()}")
            return self._run(name, q0, qd0, tau, ts, steps, _time, Trajectory, tau_function, lock)
        finally:
            m.opt.timestep, m.opt.integrator, m.opt.impratio = saved[:3]
            m.geom_solref[:] = saved[3]
            m.dof_damping[:] = saved[4]
            m.opt.gravity[:] = saved[5]
            m.opt.cone = saved[6]
            self.model, self.data = unlocked

    def _set_damping(self, m: mujoco.MjModel) -> None:
        """Damping (paper Eq. 30) as MuJoCo's own dof damping of ``m``, evaluated at every RK4
        stage: -b_motor a_dot on the pendulums, -b_roll (xd, yd) on the free joint's world x, y."""
        m.dof_damping[self._pend_vadr] = self.params.b_motor
        m.dof_damping[[self._free_v, self._free_v + 1]] = self.params.b_roll

    def _run(self, name, q0, qd0, tau, ts, steps, _time, Trajectory, tau_function, lock):
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self.set_state(q0, qd0)
        mujoco.mj_forward(m, d)
        tau_fn, tau_const = tau_function(tau)
        N = len(ts)
        Q, QD = np.zeros((N, 9)), np.zeros((N, 9))
        energy, work, resid, normal, height = (np.zeros(N) for _ in range(5))
        a0 = d.qpos[self._pend_qadr].copy()
        W = 0.0
        R = self.params.R
        start = _time.perf_counter()
        for k in range(N):
            t = ts[k]
            where = f"mujoco t = {t:.6g} s"
            mujoco.mj_forward(m, d)
            q, qd = self.paper_state(where=where)
            if k:
                q[:3] = conventions.unwrap_to(q[:3], Q[k - 1, :3])
            Q[k], QD[k] = q, qd
            energy[k] = d.energy[0] + d.energy[1]
            work[k] = float(tau_const @ (q[5:] - a0)) if tau_fn is None else W
            W_w = conventions.quat_wxyz_to_matrix(d.qpos[self._free_q + 3:self._free_q + 7]) @ d.qvel[self._free_v + 3:self._free_v + 6]
            resid[k] = float(np.hypot(qd[3] - R * W_w[1], qd[4] + R * W_w[0]))
            normal[k] = self.normal_force()
            height[k] = d.qpos[self._free_q + 2]
            if k == N - 1:
                break
            if tau_fn is None:  # constant torques: the steps in C (the same steps as n calls)
                d.ctrl[:] = tau_const
                mujoco.mj_step(m, d, steps)
            else:
                for _ in range(steps):
                    qn, qdn = self.paper_state(where=where)
                    tq = np.asarray(tau_fn(d.time, qn, qdn), dtype=float)
                    p0 = float(tq @ d.qvel[self._pend_vadr])
                    d.ctrl[:] = tq
                    mujoco.mj_step(m, d)
                    W += 0.5 * m.opt.timestep * (p0 + float(tq @ d.qvel[self._pend_vadr]))
            if not np.all(np.isfinite(d.qpos)):
                from crossval.errors import CrossvalError

                raise CrossvalError(f"mujoco: state became non-finite at t = {d.time:.6g} s")
        wall = _time.perf_counter() - start
        warnings = warning_counts(d)
        return Trajectory(
            source=NAME, scenario=name, t=ts, q=Q, qd=QD, energy=energy, work=work,
            constraint_residual=resid, normal_force=normal, height=height,
            settings={**self.settings(), "lock": lock},
            meta={**self.versions(), "wall_time_s": wall, "warnings": warnings,
                  "steps": steps * (N - 1)},
        )


class MujocoPlant(PlantBase):
    """The MJCF model stepped by ``mj_step`` with ``ctrl = tau`` (a closed loop's plant; see
    :class:`~crossval.engines.base.PlantBase`). Damping as in :meth:`MujocoEngine.simulate`
    (dof damping, restored by :meth:`close`). Every argument is checked before the model is
    changed: a refused plant leaves the engine as it was."""

    name = NAME

    def __init__(self, eng: MujocoEngine, q0: np.ndarray, qd0: np.ndarray, *,
                 dt: float | None = None, integrator: str | None = None):
        from crossval.errors import ParameterError

        if dt is not None and not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
            raise ParameterError(f"dt: {dt!r} must be a finite number > 0")
        kind = None if integrator is None else integrator_named(integrator)
        q0, qd0 = base.as_vector(q0, 9, "q0"), base.as_vector(qd0, 9, "qd0")
        self.eng = eng
        m, d = eng.model, eng.data
        self._saved = (m.dof_damping.copy(), m.opt.timestep, m.opt.integrator)
        eng._set_damping(m)
        if dt is not None:
            m.opt.timestep = dt
        if kind is not None:
            m.opt.integrator = kind
        self.dt = float(m.opt.timestep)
        mujoco.mj_resetData(m, d)
        eng.set_state(q0, qd0)
        mujoco.mj_forward(m, d)
        self._n = 0

    def advance(self, tau, duration: float) -> None:
        m, d = self.eng.model, self.eng.data
        d.ctrl[:] = base.as_vector(tau, 4, "tau")
        n = self.steps_of(duration)
        if n:
            mujoco.mj_step(m, d, n)  # n steps in C (the same steps as n calls)
        self._n += n
        if not np.all(np.isfinite(d.qpos)):
            from crossval.errors import CrossvalError

            raise CrossvalError(f"mujoco: state became non-finite at t = {self._n * self.dt:.6g} s")

    def state(self) -> FloatingState:
        e, d = self.eng, self.eng.data
        fq, fv = e._free_q, e._free_v
        return FloatingState(self._n * self.dt, d.qpos[fq:fq + 3],
                             conventions.quat_wxyz_to_matrix(d.qpos[fq + 3:fq + 7]), d.qvel[fv:fv + 3],
                             d.qvel[fv + 3:fv + 6], d.qpos[e._pend_qadr], d.qvel[e._pend_vadr])

    def settings(self) -> dict:
        return {**self.eng.settings(), "dt": self.dt}

    def close(self) -> None:
        m = self.eng.model
        m.dof_damping[:], m.opt.timestep, m.opt.integrator = self._saved


def _fullm_takes_qm() -> bool:
    """MuJoCo < 3.10 took mj_fullM(model, dst, qM); 4.x takes (model, data, dst)."""
    try:
        major, minor = (int(x) for x in mujoco.__version__.split(".")[:2])
    except ValueError:  # pragma: no cover
        return False
    return (major, minor) < (3, 10)


_FULLM_TAKES_QM = _fullm_takes_qm()
