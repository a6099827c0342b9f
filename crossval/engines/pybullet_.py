"""PyBullet adapter: M(q), bias and gravity on the paper-coordinate URDF; contact rolling.

Each adapter owns its own physics client in DIRECT mode (no GUI, no shared global state).

Engine defaults that change physics, and what this adapter does about them:

* ``setPhysicsEngineParameter(enableFileCaching=0)``: a regenerated URDF at the same path is
  otherwise served stale from PyBullet's cache;
* ``flags=URDF_USE_INERTIA_FROM_FILE``: otherwise inertia is recomputed from collision shapes
  (a bob without collision would get ~1e-7);
* every joint starts with a velocity motor that locks it: disabled with
  ``setJointMotorControlArray(VELOCITY_CONTROL, forces=0)``;
* default ``linearDamping`` and ``angularDamping`` 0.04 on every link: zeroed with
  ``changeDynamics``; joint damping 0 (URDF); ``maxJointVelocity`` (default 100) raised to 1e6;
* gravity set from params.g along -z;
* torques held over a sample (constant torques, no damping, locked runs, a closed loop's
  period) are stepped by Bullet itself: one ``stepSimulation`` with ``numSubSteps`` k and
  ``fixedTimeStep`` k dt takes k steps of dt, bit for bit the per-step calls, when
  :func:`substeps_exact` holds (else in two chunks for which it does); the client is set back
  to one step of dt per call after each (:func:`held_steps`).

Options of :meth:`PybulletEngine.simulate` that change the client for one run (restored after it):

* ``locked=True``: POSITION_CONTROL motors on the four pendulum joints, target a_i(0), target
  velocity 0, ``positionGain`` :data:`LOCK_POSITION_GAIN`, ``velocityGain``
  :data:`LOCK_VELOCITY_GAIN`, maximum torque :data:`LOCK_MAX_TORQUE` (a hard joint-motor row of
  the constraint solver with position feedback); afterwards the motors are disabled again
  (VELOCITY_CONTROL, force 0). Measured on a 2-s locked roll at dt 1e-4: |a(t) - a(0)| <= 1.0e-8;
  a velocity motor (target 0, no position feedback) drifted 6.2e-5, a ``createConstraint``
  JOINT_FIXED per bob 9.2e-8 at twice the wall time.
* ``gravity=W_g``: ``setGravity(*W_g)``; the energy's U = -sum_b m_b W_g . W_p_b follows it.

Conventions: ``calculateMassMatrix`` on a floating base returns (6 + n) x (6 + n) in the order
[base angular (base frame), base linear (base frame), joints]; the base frame is the base link's
inertial frame (our shell's inertial frame is its link frame). ``getBaseVelocity`` is world-frame
(linear and angular). Quaternions are (x, y, z, w).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys

import numpy as np

from crossval import models
from crossval.engines import base
from crossval.engines.base import AdapterBase, Capabilities, ModelFacts, ModelFiles, PlantBase
from crossval.errors import EngineNotAvailable
from crossval.foundations import conventions
from crossval.foundations.conventions import FloatingState
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.trajectory import LIFT_OFF_HEIGHT
from crossval.foundations.validation import gravity_vector, lock_requested


@contextlib.contextmanager
def _banner_silenced():
    """Point file descriptors 1 and 2 at /dev/null: PyBullet's C extension prints a "pybullet
    build time" banner on import, straight to a descriptor (sys.stdout and sys.stderr cannot catch
    it). An import failure still arrives, as the ImportError below."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        ctypes.CDLL(None).fflush(None)  # the banner may wait in C's stdio buffers
        for fd, copy in zip((1, 2), saved):
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


try:
    with _banner_silenced():
        import pybullet
except ImportError as exc:  # pragma: no cover
    raise EngineNotAvailable(f"pybullet cannot be imported ({exc}); pip install pybullet") from None

NAME = "pybullet"
MAX_JOINT_VELOCITY = 1e6
DEFAULT_DT = 1e-4
DEFAULT_SOLVER_ITERATIONS = 50
LATERAL_FRICTION = models.CONTACT_FRICTION
#: The pendulum locks (simulate(locked=True)): POSITION_CONTROL gains and maximum torque (torque
#: units; the paper robot's largest holding torque is m g r_p ~ 2, so the limit never binds).
#: positionGain 1 corrects the whole angle error in one step; 0.1 (PyBullet's default) drifted
#: 1.0e-7, 0.5 drifted 2.0e-8 (2-s locked roll, dt 1e-4).
LOCK_POSITION_GAIN = 1.0
LOCK_VELOCITY_GAIN = 1.0
LOCK_MAX_TORQUE = 1e6


def substeps_exact(h: float, k: int) -> bool:
    """Whether one ``stepSimulation`` with ``fixedTimeStep = k h`` and ``numSubSteps = k`` takes
    exactly k steps of exactly h. PyBullet passes Bullet D = k h and fixed = D / k; Bullet adds D
    to its clock (0 after a variable step), takes n = int(clock / fixed) steps of ``fixed`` and
    subtracts n fixed. So the steps are k of h, and the clock is 0 again, when D / k == h,
    int(D / h) == k and D - k h == 0 in double arithmetic (false for about 1 k in 6)."""
    D = k * h
    return k >= 1 and D / k == h and int(D / h) == k and D - k * h == 0.0


def _exact_chunks(h: float, n: int) -> list[int]:
    """n steps of h as few chunks as :func:`substeps_exact` allows (two almost always)."""
    if substeps_exact(h, n):
        return [n]
    for a in range(n - 1, 0, -1):
        if substeps_exact(h, a) and substeps_exact(h, n - a):
            return [a, n - a]
    return [1] * n


def held_steps(cid: int, body: int, joints, forces, h: float, n: int) -> None:
    """n steps of h with the TORQUE_CONTROL ``forces`` (a list; None: no motor command) held:
    Bullet's own sub-steps, ``numSubSteps``, in chunks for which :func:`substeps_exact` holds,
    then the client back at one step of h per call. Bit for bit the same as n calls of
    ``setJointMotorControlArray`` + ``stepSimulation`` (tested): Bullet keeps a multibody's
    joint torques over the sub-steps of one call and clears them after it. It saves PyBullet's
    per-call cost (measured 53 -> 43 us per step)."""
    for k in _exact_chunks(h, n):
        if k > 1:
            pybullet.setPhysicsEngineParameter(fixedTimeStep=k * h, numSubSteps=k,
                                               physicsClientId=cid)
        try:
            if forces is not None:
                pybullet.setJointMotorControlArray(body, joints, pybullet.TORQUE_CONTROL,
                                                   forces=forces, physicsClientId=cid)
            pybullet.stepSimulation(physicsClientId=cid)
        finally:
            if k > 1:
                pybullet.setPhysicsEngineParameter(fixedTimeStep=h, numSubSteps=0,
                                                   physicsClientId=cid)


def connect() -> int:
    """A new DIRECT client with file caching off."""
    cid = pybullet.connect(pybullet.DIRECT)
    pybullet.setPhysicsEngineParameter(enableFileCaching=0, physicsClientId=cid)
    return cid


def load_urdf(cid: int, path, *, fixed_base: bool, base_position=(0.0, 0.0, 0.0)) -> int:
    """Load a linted URDF with our flags; switch off motors and default damping."""
    path = base.validated_model_file(path)
    try:
        body = pybullet.loadURDF(str(path), list(base_position), useFixedBase=fixed_base,
                                 flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
    except pybullet.error as exc:
        raise base.engine_load_error(path, NAME, exc) from None
    n = pybullet.getNumJoints(body, physicsClientId=cid)
    pybullet.setJointMotorControlArray(body, list(range(n)), pybullet.VELOCITY_CONTROL,
                                       forces=[0.0] * n, physicsClientId=cid)
    for link in range(-1, n):
        pybullet.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0,
                                jointDamping=0.0, physicsClientId=cid)
        if link >= 0:
            pybullet.changeDynamics(body, link, maxJointVelocity=MAX_JOINT_VELOCITY,
                                    physicsClientId=cid)
    return body


def joint_index(cid: int, body: int) -> dict[str, int]:
    """Joint name -> PyBullet joint index."""
    n = pybullet.getNumJoints(body, physicsClientId=cid)
    return {pybullet.getJointInfo(body, j, physicsClientId=cid)[1].decode(): j for j in range(n)}


def quat_xyzw_to_matrix(quat) -> np.ndarray:
    """Rotation matrix of a PyBullet (x, y, z, w) quaternion, in double precision
    (pybullet.getMatrixFromQuaternion rounds to single precision, ~1e-7)."""
    return conventions.quat_wxyz_to_matrix(conventions.xyzw_to_wxyz(quat))


class PybulletEngine(AdapterBase):
    """PyBullet on the committed URDFs. Shapes: q, qd (9,) paper coordinates."""

    name = NAME
    capabilities = Capabilities(contact=True, friction=LATERAL_FRICTION, energy=True, locked_runs=True,
                                closed_loop=True, color="#2ca02c", linestyle=":",
                                notes=("impulse-based contact, first order in dt",))
    #: The world gravity vector of the run in progress (None: (0, 0, -params.g)); read by
    #: :meth:`current_energy`.
    _gravity: np.ndarray | None = None

    def __init__(self, params: RobotParams = PAPER, files: ModelFiles | None = None):
        self.params = params
        files = files or ModelFiles.for_params(params)
        self.paper_path = files.paper_urdf
        self.floating_path = files.floating_urdf
        self.cid = connect()
        try:
            pybullet.setGravity(0.0, 0.0, -params.g, physicsClientId=self.cid)
            self.paper_body = load_urdf(self.cid, self.paper_path, fixed_base=True)
            idx = joint_index(self.cid, self.paper_body)
            names = list(models.PAPER_COORDINATE_JOINTS)
            missing = [n for n in names if n not in idx]
            if missing or len(idx) != 9:
                from crossval.errors import ModelError

                raise ModelError(f"{self.paper_path}: expected the 9 joints {names}, missing {missing}")
            self._order = [idx[n] for n in names]  # paper coordinate k is joint self._order[k]
            # The paper-coordinate copy only answers M, bias and kinematics queries: it must never
            # touch the floating robot or the ground in the same world.
            for link in range(-1, pybullet.getNumJoints(self.paper_body, physicsClientId=self.cid)):
                pybullet.setCollisionFilterGroupMask(self.paper_body, link, 0, 0,
                                                     physicsClientId=self.cid)
            self.floating_body = load_urdf(self.cid, self.floating_path, fixed_base=False)
            fidx = joint_index(self.cid, self.floating_body)
            self._pend = [fidx[n] for n in models.PENDULUM_JOINTS]
            self._plane = self._make_ground()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Disconnect the physics server (a copy made by ``with_params`` shares the original's
        server and leaves it to the original)."""
        if self._shared:
            return
        if getattr(self, "cid", None) is not None and pybullet.isConnected(self.cid):
            pybullet.disconnect(self.cid)
        self.cid = None

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    def _to_joint_order(self, vec: np.ndarray) -> list[float]:
        out = np.zeros(9)
        out[self._order] = vec
        return out.tolist()

    # -- Engine protocol ----------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) (9, 9) in paper coordinates (fixed-base paper-coordinate URDF)."""
        qj = self._to_joint_order(base.as_vector(q, 9, "q"))
        M = np.array(pybullet.calculateMassMatrix(self.paper_body, qj, physicsClientId=self.cid))
        return M[np.ix_(self._order, self._order)]

    def _inverse_dynamics(self, q, qd) -> np.ndarray:
        tau = pybullet.calculateInverseDynamics(
            self.paper_body, self._to_joint_order(q), self._to_joint_order(qd), [0.0] * 9,
            physicsClientId=self.cid)
        return np.asarray(tau)[self._order]

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """V + G (9,): inverse dynamics at zero acceleration."""
        return self._inverse_dynamics(base.as_vector(q, 9, "q"), base.as_vector(qd, 9, "qd"))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G (9,): inverse dynamics at zero velocity and acceleration."""
        return self._inverse_dynamics(base.as_vector(q, 9, "q"), np.zeros(9))

    def shell_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W_p, W_R_B) of the shell link on the paper-coordinate model at paper q."""
        q = base.as_vector(q, 9, "q")
        for k, j in enumerate(self._order):
            pybullet.resetJointState(self.paper_body, j, float(q[k]), 0.0, physicsClientId=self.cid)
        shell = self._order[2]  # the root_psi joint's child link is the shell
        s = pybullet.getLinkState(self.paper_body, shell, computeForwardKinematics=1,
                                  physicsClientId=self.cid)
        return np.array(s[0]), quat_xyzw_to_matrix(s[1])

    def floating_mass_matrix_raw(self, alpha: np.ndarray) -> np.ndarray:
        """PyBullet's own floating-base M (10, 10), [base ang, base lin (base frame), joints],
        at the floating body's current base pose."""
        alpha = base.as_vector(alpha, 4, "alpha")
        M = np.array(pybullet.calculateMassMatrix(self.floating_body, alpha.tolist(),
                                                  physicsClientId=self.cid))
        return M

    def facts(self, alpha: np.ndarray) -> ModelFacts:
        """Model facts with the base at the origin (identity orientation) and angles alpha."""
        alpha = base.as_vector(alpha, 4, "alpha")
        cid, body = self.cid, self.floating_body
        pybullet.resetBasePositionAndOrientation(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                                                 physicsClientId=cid)
        for j, a in zip(self._pend, alpha):
            pybullet.resetJointState(body, j, float(a), 0.0, physicsClientId=cid)
        masses = [pybullet.getDynamicsInfo(body, link, physicsClientId=cid)[0]
                  for link in [-1] + self._pend]
        states = [pybullet.getLinkState(body, j, computeForwardKinematics=1, physicsClientId=cid)
                  for j in self._pend]
        bobs = np.array([s[0] for s in states])
        axes = []
        for j, s in zip(self._pend, states):
            axis_local = np.array(pybullet.getJointInfo(body, j, physicsClientId=cid)[13])
            # s[5], the URDF link frame's orientation, comes back in single precision (measured
            # 5e-8 off); s[1], the inertial frame's, is double, and our bobs' inertial frames have
            # rpy = 0, so it is the link frame.
            axes.append(quat_xyzw_to_matrix(s[1]) @ axis_local)
        total = float(sum(masses))
        base_com = np.array(pybullet.getBasePositionAndOrientation(body, physicsClientId=cid)[0])
        com = (masses[0] * base_com + sum(mj * b for mj, b in zip(masses[1:], bobs))) / total
        M = self.floating_mass_matrix_raw(alpha)
        return ModelFacts(total_mass=total, com=com, inertia=M[0:3, 0:3].copy(),
                          joint_axes=np.array(axes), bob_positions=bobs)

    # -- contact simulation ---------------------------------------------------------------------
    def _make_ground(self) -> int:
        """A static plane z = 0 with lateral friction, no rolling/spinning friction, no bounce
        (made once, when the adapter is loaded)."""
        cid = self.cid
        shape = pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=cid)
        plane = pybullet.createMultiBody(0.0, shape, physicsClientId=cid)
        for body, link in ((plane, -1), (self.floating_body, -1)):
            pybullet.changeDynamics(body, link, lateralFriction=LATERAL_FRICTION,
                                    rollingFriction=0.0, spinningFriction=0.0, restitution=0.0,
                                    physicsClientId=cid)
        return plane

    def set_state(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Write paper (q, qd) into the floating body (centre at height R)."""
        self.write_floating(conventions.paper_to_floating(q, qd, self.params.R))

    def write_floating(self, f: dict) -> None:
        """Write a floating state (:func:`~crossval.foundations.conventions.paper_to_floating`'s
        dict: W_p, quat_wxyz, W_v, W_omega, alpha, alpha_d) into the floating body."""
        cid, body = self.cid, self.floating_body
        pybullet.resetBasePositionAndOrientation(body, f["W_p"].tolist(),
                                                 conventions.wxyz_to_xyzw(f["quat_wxyz"]).tolist(),
                                                 physicsClientId=cid)
        pybullet.resetBaseVelocity(body, f["W_v"].tolist(), f["W_omega"].tolist(),
                                   physicsClientId=cid)
        for j, a, ad in zip(self._pend, f["alpha"], f["alpha_d"]):
            pybullet.resetJointState(body, j, float(a), float(ad), physicsClientId=cid)

    def floating_state(self):
        """(W_p, W_R_B, W_v, W_omega, alpha, alpha_d) of the floating body."""
        cid, body = self.cid, self.floating_body
        pos, orn = pybullet.getBasePositionAndOrientation(body, physicsClientId=cid)
        lin, ang = pybullet.getBaseVelocity(body, physicsClientId=cid)
        js = pybullet.getJointStates(body, self._pend, physicsClientId=cid)
        return (np.array(pos), quat_xyzw_to_matrix(orn), np.array(lin), np.array(ang),
                np.array([j[0] for j in js]), np.array([j[1] for j in js]))

    def energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """K + U of the floating body at paper (q, qd) (see :meth:`current_energy`)."""
        self.set_state(base.as_vector(q, 9, "q"), base.as_vector(qd, 9, "qd"))
        return self.current_energy()

    def current_energy(self) -> float:
        """K + U of the floating body: K = 1/2 nu^T M nu with nu = [B_omega, B_v, a_d] (PyBullet's
        mass-matrix order, base frame) and U = -sum_b m_b W_g . W_p_b over the links' centres of
        mass, W_g the run's gravity (sum of m g z for the default (0, 0, -g))."""
        cid, body = self.cid, self.floating_body
        W_p, W_R_B, W_v, W_w, alpha, alpha_d = self.floating_state()
        M = np.array(pybullet.calculateMassMatrix(body, alpha.tolist(), physicsClientId=cid))
        nu = np.concatenate([W_R_B.T @ W_w, W_R_B.T @ W_v, alpha_d])
        W_p_b = [W_p] + [pybullet.getLinkState(body, j, computeForwardKinematics=1,
                                               physicsClientId=cid)[0] for j in self._pend]
        masses = [self.params.M] + [self.params.m] * 4
        W_g = (0.0, 0.0, -self.params.g) if self._gravity is None else self._gravity
        # sum_b m_b W_p_b by component; for (0, 0, -g), U = g * sum m z exactly as before
        mx, my, mz = (float(np.dot(masses, [p[c] for p in W_p_b])) for c in range(3))
        U = -(W_g[2] * mz) - W_g[0] * mx - W_g[1] * my
        return 0.5 * nu @ M @ nu + U

    def normal_force(self, height: float) -> float:
        """Sum of contact normal forces; 0 once the shell is above the ground by more than the
        lift-off threshold (getContactPoints keeps reporting stale contacts after lift-off)."""
        if height > self.params.R * (1.0 + LIFT_OFF_HEIGHT):  # metrics.lift_off_time's rule
            return 0.0
        pts = pybullet.getContactPoints(self.floating_body, self._plane, physicsClientId=self.cid)
        return float(sum(p[9] for p in pts))

    def simulate(self, initial, t_end=None, *, tau=None, dt: float | None = None,
                 n_samples: int = 501, solver_iterations: int | None = None,
                 locked: bool = False, gravity=None):
        """Impulse-based contact rolling on a ground plane; returns a Trajectory ("pybullet").

        Torques by TORQUE_CONTROL before every step; damping (params.b_motor, b_roll) as
        -b_motor a_dot added to them and -b_roll (xd, yd) as an external force at the centre,
        both from the state at the start of the step. Energy by :meth:`energy`; applied work as in
        the MuJoCo adapter (exact for constant torques). Contact rolling error is first order in dt.

        ``locked=True`` holds a1..a4 at a(0) relative to the shell (one rigid body) by
        POSITION_CONTROL motors (target a(0), gains :data:`LOCK_POSITION_GAIN`,
        :data:`LOCK_VELOCITY_GAIN`, maximum torque :data:`LOCK_MAX_TORQUE`) instead of the torque
        and motor-damping commands; the measured angles are reported. It refuses nonzero qd0[5:]
        and nonzero or callable torques. ``gravity`` (3,) is the run's ``setGravity`` (default
        (0, 0, -params.g)); the energy's U = -sum_b m_b gravity . W_p_b follows it. The client's
        gravity and motors are restored afterwards. ``settings["lock"]`` names the mechanism
        ("none" unlocked), ``settings["gravity"]`` the vector used.
        """
        from crossval.engines.base import sample_grid
        from crossval.foundations.scenarios import resolve as resolve_run

        name, q0, qd0, tau, t_end = resolve_run(initial, t_end, tau, self.params)
        W_g = None if gravity is None else gravity_vector(gravity, self.params.g)
        locked = lock_requested(locked, qd0, tau)
        ts, steps, h = sample_grid(t_end, n_samples, DEFAULT_DT if dt is None else dt)
        solver_iterations = solver_iterations or DEFAULT_SOLVER_ITERATIONS
        cid, body = self.cid, self.floating_body
        pybullet.setTimeStep(h, physicsClientId=cid)
        pybullet.setPhysicsEngineParameter(numSolverIterations=solver_iterations, physicsClientId=cid)
        self.set_state(q0, qd0)
        lock = "none"
        try:
            if W_g is not None:
                pybullet.setGravity(*W_g.tolist(), physicsClientId=cid)
                self._gravity = W_g
            if locked:
                pybullet.setJointMotorControlArray(
                    body, self._pend, pybullet.POSITION_CONTROL, targetPositions=q0[5:].tolist(),
                    targetVelocities=[0.0] * 4, forces=[LOCK_MAX_TORQUE] * 4,
                    positionGains=[LOCK_POSITION_GAIN] * 4, velocityGains=[LOCK_VELOCITY_GAIN] * 4,
                    physicsClientId=cid)
                lock = (f"POSITION_CONTROL a_i -> a_i(0), positionGain {LOCK_POSITION_GAIN}, "
                        f"velocityGain {LOCK_VELOCITY_GAIN}, force {LOCK_MAX_TORQUE:g}")
            return self._run(name, q0, tau, ts, steps, h, solver_iterations, locked, lock)
        finally:
            if locked:  # the motors off again, as load_urdf left them
                pybullet.setJointMotorControlArray(body, self._pend, pybullet.VELOCITY_CONTROL,
                                                   forces=[0.0] * 4, physicsClientId=cid)
            if W_g is not None:
                pybullet.setGravity(0.0, 0.0, -self.params.g, physicsClientId=cid)
            self._gravity = None

    def _run(self, name, q0, tau, ts, steps, h, solver_iterations, locked, lock):
        import time as _time

        from crossval.engines.base import tau_function
        from crossval.foundations.trajectory import Trajectory

        cid, body = self.cid, self.floating_body
        tau_fn, tau_const = tau_function(tau)
        R = self.params.R
        b_motor, b_roll = self.params.b_motor, self.params.b_roll
        damped = bool(b_motor or b_roll)
        N = len(ts)
        Q, QD = np.zeros((N, 9)), np.zeros((N, 9))
        energy, work, resid, normal, height = (np.zeros(N) for _ in range(5))
        a0 = q0[5:].copy()
        W = 0.0
        start = _time.perf_counter()
        t = 0.0
        for k in range(N):
            where = f"pybullet t = {ts[k]:.6g} s"
            W_p, W_R_B, W_v, W_w, alpha, alpha_d = self.floating_state()
            q, qd = conventions.floating_to_paper(W_p, W_R_B, W_v, W_R_B.T @ W_w, alpha, alpha_d, where=where)
            if k:
                q[:3] = conventions.unwrap_to(q[:3], Q[k - 1, :3])
            Q[k], QD[k] = q, qd
            energy[k] = self.current_energy()
            work[k] = float(tau_const @ (q[5:] - a0)) if tau_fn is None else W
            resid[k] = float(np.hypot(qd[3] - R * W_w[1], qd[4] + R * W_w[0]))
            height[k] = W_p[2]
            # contact forces exist only after a step (before it they are the last run's)
            normal[k] = self.normal_force(W_p[2]) if k else np.nan
            if k == N - 1:
                break
            if tau_fn is None and not damped:  # held torques: Bullet's own sub-steps
                held_steps(cid, body, self._pend, None if locked else tau_const.tolist(), h, steps)
                t += steps * h
            else:  # one call a step
                for _ in range(steps):
                    W_p, W_R_B, W_v, W_w, alpha, alpha_d = self.floating_state()
                    if tau_fn is not None:
                        qn, qdn = conventions.floating_to_paper(W_p, W_R_B, W_v, W_R_B.T @ W_w, alpha, alpha_d,
                                                                where=where)
                        tq = np.asarray(tau_fn(t, qn, qdn), dtype=float)
                        p0 = float(tq @ alpha_d)
                    else:
                        tq = tau_const
                    applied = tq
                    if damped:  # paper Eq. 30, held over the step (first order, as the stepping)
                        applied = tq - b_motor * alpha_d
                        if b_roll:
                            pybullet.applyExternalForce(body, -1, [-b_roll * W_v[0], -b_roll * W_v[1], 0.0],
                                                        W_p.tolist(), pybullet.WORLD_FRAME, physicsClientId=cid)
                    if not locked:  # locked: the POSITION_CONTROL motors hold the joints
                        pybullet.setJointMotorControlArray(body, self._pend, pybullet.TORQUE_CONTROL,
                                                           forces=applied.tolist(), physicsClientId=cid)
                    pybullet.stepSimulation(physicsClientId=cid)
                    t += h
                    if tau_fn is not None:
                        ad = np.array([j[1] for j in pybullet.getJointStates(body, self._pend, physicsClientId=cid)])
                        W += 0.5 * h * (p0 + float(tq @ ad))
        wall = _time.perf_counter() - start
        return Trajectory(
            source=NAME, scenario=name, t=ts, q=Q, qd=QD, energy=energy, work=work,
            constraint_residual=resid, normal_force=normal, height=height,
            settings={**self.settings(), "dt": h, "solver_iterations": solver_iterations,
                      "gravity": [0.0, 0.0, -self.params.g] if self._gravity is None
                      else self._gravity.tolist(), "lock": lock},
            meta={**self.versions(), "wall_time_s": wall, "steps": steps * (N - 1)},
        )

    def closed_loop_plant(self, q0: np.ndarray, qd0: np.ndarray, *,
                          dt: float | None = None) -> PybulletPlant:
        """The model at paper (q0, qd0), t = 0, for a closed loop (:class:`PybulletPlant`;
        ``dt``: its step, default DEFAULT_DT)."""
        return PybulletPlant(self, q0, qd0, dt=dt)

    def versions(self) -> dict[str, str]:
        import importlib.metadata

        return {"pybullet": importlib.metadata.version("pybullet")}

    def settings(self) -> dict:
        return {"dt": DEFAULT_DT, "solver_iterations": DEFAULT_SOLVER_ITERATIONS,
                "lateral_friction": LATERAL_FRICTION, "rolling_friction": 0.0,
                "spinning_friction": 0.0, "restitution": 0.0, "linear_damping": 0.0,
                "angular_damping": 0.0, "joint_motors": "disabled",
                "max_joint_velocity": MAX_JOINT_VELOCITY, "URDF_USE_INERTIA_FROM_FILE": True,
                "gravity": [0.0, 0.0, -self.params.g],
                "file_caching": False}


class PybulletPlant(PlantBase):
    """The floating robot stepped by ``stepSimulation`` at DEFAULT_DT with TORQUE_CONTROL torques
    (a closed loop's plant; see :class:`~crossval.engines.base.PlantBase`). Damping as in
    :meth:`PybulletEngine.simulate`: -b_motor a_dot added to the torques and -b_roll (xd, yd) at
    the centre, from the state at the start of each step."""

    name = NAME

    def __init__(self, eng: PybulletEngine, q0: np.ndarray, qd0: np.ndarray, *,
                 dt: float | None = None):
        from crossval.errors import ParameterError

        self.eng = eng
        if dt is not None and not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
            raise ParameterError(f"dt: {dt!r} must be a finite number > 0")
        self.dt = DEFAULT_DT if dt is None else float(dt)
        pybullet.setTimeStep(self.dt, physicsClientId=eng.cid)
        pybullet.setPhysicsEngineParameter(numSolverIterations=DEFAULT_SOLVER_ITERATIONS,
                                           physicsClientId=eng.cid)
        eng.set_state(base.as_vector(q0, 9, "q0"), base.as_vector(qd0, 9, "qd0"))
        self._n = 0

    def advance(self, tau, duration: float) -> None:
        e = self.eng
        cid, body = e.cid, e.floating_body
        tq = base.as_vector(tau, 4, "tau")
        b_motor, b_roll = e.params.b_motor, e.params.b_roll
        n = self.steps_of(duration)
        if not (b_motor or b_roll):  # held torques: Bullet's own sub-steps
            held_steps(cid, body, e._pend, tq.tolist(), self.dt, n)
        else:  # damped (paper Eq. 30): the torque recomputed at every step
            for _ in range(n):
                W_p, _, W_v, _, _, alpha_d = e.floating_state()
                applied = tq - b_motor * alpha_d
                if b_roll:
                    pybullet.applyExternalForce(body, -1, [-b_roll * W_v[0], -b_roll * W_v[1], 0.0],
                                                W_p.tolist(), pybullet.WORLD_FRAME,
                                                physicsClientId=cid)
                pybullet.setJointMotorControlArray(body, e._pend, pybullet.TORQUE_CONTROL,
                                                   forces=applied.tolist(), physicsClientId=cid)
                pybullet.stepSimulation(physicsClientId=cid)
        self._n += n

    def state(self) -> FloatingState:
        W_p, W_R_B, W_v, W_w, alpha, alpha_d = self.eng.floating_state()
        return FloatingState(self._n * self.dt, W_p, W_R_B, W_v, W_R_B.T @ W_w, alpha, alpha_d)

    def settings(self) -> dict:
        return {**self.eng.settings(), "dt": self.dt,
                "solver_iterations": DEFAULT_SOLVER_ITERATIONS}
