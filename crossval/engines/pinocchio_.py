"""Pinocchio adapter: analytic M(q), bias and gravity; the exact rolling reference.

Models loaded (both from the committed URDF, checked by :func:`validated_model_file` first):

* ``paper_coords`` URDF, fixed base: joints root_x, root_y (prismatic), root_phi, root_theta,
  root_psi (revolute z, x, z), pendulum_1..4: q_pin = q_paper exactly, v_pin = qd_paper.
* ``floating`` URDF with a ``JointModelFreeFlyer`` root: q = [W_p, quat xyzw, a1..a4],
  v = [B_v = W_R_B^T W_p_dot, B_omega, a_d] (conventions.py).

Engine settings that change physics: none (Pinocchio has no damping, armature or friction
unless the model sets them; the URDF sets joint damping and friction to 0). Gravity is set from
params.g along -z; ``simulate(gravity=...)`` sets ``model.gravity.linear`` of the free-flyer model
for the run and restores it afterwards. Pinocchio does not validate inertias: the file is linted
before loading.

Backend: the default integrator (RKMK-DOP853) with a constant torque runs compiled, the same
algorithm and step control in C++ (:mod:`crossval.engines.native`, built on first use; about 10x
faster); a callable torque, an overridden method (NATIVE_REPLICATES), ``CROSSVAL_NATIVE=0`` or a
build that fails run the Python integrator. ``settings["backend"]`` records which, and why.

Locked pendulums (``simulate(locked=True)``): exact, four more KKT rows S v = 0 selecting the
pendulum velocity dofs (S = rows idx_v of I_10, no drift term); their multipliers are the
holding torques. The velocity projection after each step keeps S v = 0 exactly.
"""

from __future__ import annotations

import time

import numpy as np

from crossval import models
from crossval.engines import base
from crossval.engines.base import AdapterBase, Capabilities, ModelFacts, ModelFiles, PlantBase
from crossval.engines.charts import CHART_MAX_ANGLE, CHART_MAX_SPAN  # one chart rule for both
from crossval.errors import CrossvalError, EngineNotAvailable, ModelError, ParameterError
from crossval.foundations import conventions
from crossval.foundations.conventions import FloatingState
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.scenarios import resolve as resolve_run
from crossval.foundations.trajectory import Trajectory
from crossval.foundations.validation import gravity_vector, lock_requested

try:
    import pinocchio as pin
except ImportError as exc:  # pragma: no cover - exercised only without the package
    raise EngineNotAvailable(f"pinocchio cannot be imported ({exc}); pip install pin") from None
from scipy.linalg.lapack import dgesv as _dgesv

from crossval.engines import native as _native

NAME = "pinocchio"
#: The default integrator: Runge-Kutta-Munthe-Kaas with scipy's DOP853 (adaptive, order 8) on
#: the chart ODE of each segment (see :meth:`PinocchioEngine.simulate`), at these tolerances.
DEFAULT_RTOL = 1e-12
DEFAULT_ATOL = 1e-14
#: Integrators: "DOP853" (default, adaptive) and "rkmk4" (fixed step dt; with ``dt=``).
INTEGRATORS = ("DOP853", "rkmk4")
#: RKMK4 step (``integrator="rkmk4"`` or ``dt=``). 1e-3 was enough for the paper's scenarios (4.5e-9 over 5 s) but a 5-s sweep with
#: heavier bobs (m/M = 0.5) measured 1.7e-7 against the Lagrangian (bound 1e-7); 5e-4: 1.1e-8.
DEFAULT_DT = 5e-4
#: settings["integrator"] of each integrator.
RKMK_DOP853 = "RKMK-DOP853 (Lie-group chart per segment, scipy DOP853, adaptive)"
RKMK4 = "RKMK4 (Lie group, classical RK4 tableau)"
#: settings["lock"] of a locked run.
LOCK_MECHANISM = "exact: KKT rows a_dot = 0 (multipliers = holding torques)"
#: The methods the compiled segments and sample loop (crossval.engines.native) replicate: a
#: subclass or an instance overriding one (a planted mutant, a test's spy) runs Python.
NATIVE_REPLICATES = ("_accelerations", "_generalized_torque", "_project", "_project_locked",
                     "_contact_jacobian", "rolling_accelerations", "_rates", "_record",
                     "_paper_of", "_run_segments")


def chart_rate(u6: np.ndarray, v6: np.ndarray, t: float = float("nan")) -> np.ndarray:
    """u6' = Jexp6(u6)^-1 v6: the rate of the free flyer's chart coordinate u6 (se(3), linear
    then angular, as Pinocchio's v) when the body velocity is v6 at exp6(u6) (right
    trivialisation: q(u) = q0 exp6(u), so q' = q(u) v with v = Jexp6(u) u').

    Jexp6 is Pinocchio's own (dIntegrate_dv's free-flyer block, bit for bit); it is solved by
    LAPACK's dgesv (a sixth of numpy.linalg.solve's call cost here). Not Jlog6(exp6(u6)): in
    Pinocchio 4.1 that product misses the identity by 8e-10 at rotations near 1e-3 rad (its
    closed form cancels there), and an RKMK step with it missed the slope's formula by 2e-11.
    Jexp6 is singular only at rotations of 2 pi: a chart covers about CHART_MAX_ANGLE.
    """
    _, _, x, info = _dgesv(pin.Jexp6(u6), v6)
    if info != 0:  # pragma: no cover - only at a rotation of 2 pi in one chart
        raise CrossvalError(f"pinocchio simulate: the chart is singular at t = {t:.6g} s")
    return x


def _integrator_of(integrator, dt, rtol, atol) -> str:
    """The integrator a simulate call asked for (ParameterError naming a bad option)."""
    if integrator is None:
        integrator = "DOP853" if dt is None else "rkmk4"
    if integrator not in INTEGRATORS:
        raise ParameterError(f"integrator: unknown integrator {integrator!r}; known: "
                             f"{', '.join(INTEGRATORS)}")
    if integrator == "DOP853" and dt is not None:
        raise ParameterError(f"dt: {dt!r} is the rkmk4 step; DOP853 is adaptive (rtol, atol)")
    for label, val in (("rtol", rtol), ("atol", atol)):
        if isinstance(val, bool) or not (isinstance(val, (int, float)) and np.isfinite(val)
                                         and val > 0):
            raise ParameterError(f"{label}: {val!r} must be a finite number > 0")
    return integrator


_CRBA_FILLS_BOTH = None  # probed once: does this Pinocchio's crba fill the lower triangle?


def _symmetric(M: np.ndarray) -> np.ndarray:
    """pin.crba's M as a full symmetric matrix (4.1 fills it; older versions only the upper
    triangle). Symmetrizing costs ~15 % of a rolling step, so it is skipped where unneeded."""
    return M if _CRBA_FILLS_BOTH else np.triu(M) + np.triu(M, 1).T


def _probe_crba(model, data) -> None:
    global _CRBA_FILLS_BOTH
    if _CRBA_FILLS_BOTH is None:
        q = pin.neutral(model)
        q[-4:] = [0.3, 1.1, -0.7, 2.0]  # pendulum angles: a dense M
        M = pin.crba(model, data, q).copy()
        lower, upper = np.tril(M, -1), np.triu(M, 1)
        _CRBA_FILLS_BOTH = bool(np.any(lower)) and np.array_equal(lower, upper.T)


def _load(path, root=None):
    path = base.validated_model_file(path)
    try:
        if root is None:
            return pin.buildModelFromUrdf(str(path))
        return pin.buildModelFromUrdf(str(path), root)
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with C++ messages
        raise base.engine_load_error(path, NAME, exc) from None


def _require_joints(model, names, path) -> None:
    """ModelError naming the file and the joints of ``names`` the loaded model lacks (Pinocchio's
    getJointId returns an out-of-range id for an unknown name)."""
    missing = [n for n in names if not model.existJointName(n)]
    if missing:
        raise ModelError(f"{path}: no joint {', '.join(missing)} (expected {', '.join(names)})")


class PinocchioEngine(AdapterBase):
    """Pinocchio on the committed URDFs. Shapes: q, qd (9,) paper coordinates."""

    name = NAME
    capabilities = Capabilities(exact_rolling=True, energy=True, constraint_matrix=True, locked_runs=True,
                                closed_loop=True, model_file_mutations=True,
                                color="#1f77b4", linestyle="--",
                                notes=("rolling as a bilateral velocity constraint (KKT)",))

    #: The rolling contact is at centre + CONTACT_OFFSET * R e_z (the lowest point: -1).
    CONTACT_OFFSET = -1.0

    def __init__(self, params: RobotParams = PAPER, files: ModelFiles | None = None):
        self.params = params
        files = files or ModelFiles.for_params(params)
        self.paper_path = files.paper_urdf
        self.floating_path = files.floating_urdf
        self.model = _load(self.paper_path)
        self.data = self.model.createData()
        self.fmodel = _load(self.floating_path, pin.JointModelFreeFlyer())
        self.fdata = self.fmodel.createData()
        for m in (self.model, self.fmodel):
            m.gravity.linear = np.array([0.0, 0.0, -params.g])
        _probe_crba(self.fmodel, self.fdata)
        names = list(models.PAPER_COORDINATE_JOINTS)
        _require_joints(self.model, names, self.paper_path)
        self._paper_idx_v = [self.model.joints[self.model.getJointId(n)].idx_v for n in names]
        if self.model.nv != 9 or sorted(self._paper_idx_v) != list(range(9)):
            raise ModelError(f"{self.paper_path}: expected the 9 joints {names}")
        _require_joints(self.fmodel, models.PENDULUM_JOINTS, self.floating_path)
        self._pend_ids = [self.fmodel.getJointId(n) for n in models.PENDULUM_JOINTS]
        self._pend_idx_q = [self.fmodel.joints[j].idx_q for j in self._pend_ids]
        self._pend_idx_v = [self.fmodel.joints[j].idx_v for j in self._pend_ids]
        nv = self.fmodel.nv
        self._lock_rows = np.eye(nv)[self._pend_idx_v]  # S (4, nv): S v = a_d
        self._unlocked_idx_v = [i for i in range(nv) if i not in self._pend_idx_v]
        self._lower = np.tril_indices(nv, -1)
        lo = self._pend_idx_v[0]  # a slice where the pendulum dofs are contiguous (faster)
        self._pv = (slice(lo, lo + 4) if self._pend_idx_v == list(range(lo, lo + 4))
                    else np.array(self._pend_idx_v))
        self._rows_J = np.zeros((3, nv))  # J' = [I_3, -[r_B]x, 0]: the block filled per call
        self._rows_J[:, :3] = np.eye(3)
        self._lock_rows_J = np.zeros((7, nv))  # [J'; S]
        self._lock_rows_J[:3] = self._rows_J
        self._lock_rows_J[3:] = self._lock_rows
        self._lock_gamma = np.zeros(7)
        self._gamma = np.zeros(3)
        ff = self.fmodel.joints[1]
        if (ff.idx_v != 0 or ff.nv != 6 or nv != 10
                or any(self.fmodel.joints[j].nv != 1 for j in self._pend_ids)):
            raise ModelError(f"{self.floating_path}: expected the free-flyer root then 1-dof "
                             f"pendulum joints (10 dofs; the file has {nv})")

    # -- coordinates --------------------------------------------------------------------------
    def _paper_q(self, q: np.ndarray) -> np.ndarray:
        out = np.zeros(9)
        out[self._paper_idx_v] = q  # revolute/prismatic joints: idx_q == idx_v
        return out

    def _from_paper_v(self, vec: np.ndarray) -> np.ndarray:
        return np.asarray(vec)[self._paper_idx_v]

    def floating_state(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Paper (q, qd) -> free-flyer (q_pin (11,), v_pin (10,))."""
        f = conventions.paper_to_floating(q, qd, self.params.R)
        q_pin = np.zeros(self.fmodel.nq)
        q_pin[:3] = f["W_p"]
        q_pin[3:7] = conventions.wxyz_to_xyzw(f["quat_wxyz"])
        v_pin = np.zeros(self.fmodel.nv)
        v_pin[:3] = f["B_v"]
        v_pin[3:6] = f["B_omega"]
        q_pin[self._pend_idx_q] = f["alpha"]
        v_pin[self._pend_idx_v] = f["alpha_d"]
        return q_pin, v_pin

    # -- Engine protocol ----------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) (9, 9) in paper coordinates, by CRBA on the paper-coordinate model."""
        qp = self._paper_q(base.as_vector(q, 9, "q"))
        M = _symmetric(pin.crba(self.model, self.data, qp).copy())
        idx = self._paper_idx_v
        return M[np.ix_(idx, idx)]

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """V(q, qd) + G(q) (9,) by RNEA with zero acceleration."""
        qp = self._paper_q(base.as_vector(q, 9, "q"))
        vp = self._paper_q(base.as_vector(qd, 9, "qd"))
        b = pin.rnea(self.model, self.data, qp, vp, np.zeros(9))
        return self._from_paper_v(b)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) (9,)."""
        qp = self._paper_q(base.as_vector(q, 9, "q"))
        return self._from_paper_v(pin.computeGeneralizedGravity(self.model, self.data, qp))

    def shell_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W_p, W_R_B) of the shell on the paper-coordinate model at paper q."""
        qp = self._paper_q(base.as_vector(q, 9, "q"))
        pin.forwardKinematics(self.model, self.data, qp)
        M = self.data.oMi[self.model.getJointId("root_psi")]
        return M.translation.copy(), M.rotation.copy()

    def floating_mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Free-flyer M (10, 10) in Pinocchio's velocity convention at paper configuration q."""
        q_pin, _ = self.floating_state(q, np.zeros(9))
        return _symmetric(pin.crba(self.fmodel, self.fdata, q_pin).copy())

    def facts(self, alpha: np.ndarray) -> ModelFacts:
        """Model facts with the free-flyer at the origin (W = B) and pendulum angles alpha."""
        alpha = base.as_vector(alpha, 4, "alpha")
        q = np.zeros(self.fmodel.nq)
        q[6] = 1.0  # identity quaternion, xyzw
        q[self._pend_idx_q] = alpha
        model, data = self.fmodel, self.fdata
        pin.forwardKinematics(model, data, q)
        com = pin.centerOfMass(model, data, q, False)
        M = _symmetric(pin.crba(model, data, q).copy())
        axes = np.array([data.oMi[j].rotation[:, 2] for j in self._pend_ids])
        bobs = np.array([data.oMi[j].act(model.inertias[j].lever) for j in self._pend_ids])
        total = float(sum(model.inertias[j].mass for j in range(model.njoints)))
        return ModelFacts(total_mass=total, com=np.array(com), inertia=M[3:6, 3:6].copy(),
                          joint_axes=axes, bob_positions=bobs)

    def versions(self) -> dict[str, str]:
        return {"pinocchio": pin.__version__}

    def settings(self) -> dict:
        return {"integrator": RKMK_DOP853, "rtol": DEFAULT_RTOL, "atol": DEFAULT_ATOL,
                "dt": None, "chart_max_span": CHART_MAX_SPAN, "chart_max_angle": CHART_MAX_ANGLE,
                "project": True,
                "constraint": "bilateral rolling, 3 rows, KKT (pinocchio.forwardDynamics)",
                "backend": self._backend()}

    def _backend(self) -> str:
        """settings["backend"] of a constant-torque run (:meth:`_segments`): the compiled
        library's, or "python (<why not>)"; a run records its own."""
        backend, why = self._native_or_why(None, np.zeros(4), _native.backend)
        return backend if why is None else f"python ({why})"

    def _native_or_why(self, tau_fn, tau_const, make):
        """(make(), None) where a run with this torque can be compiled and ``make`` does not
        raise EngineNotAvailable; else (None, why not). CROSSVAL_NATIVE=require re-raises."""
        why = self._native_blocker(tau_fn, tau_const)
        if why is not None:
            return None, why
        try:
            return make(), None
        except EngineNotAvailable as exc:
            if _native.mode() == "require":
                raise
            return None, str(exc)

    def energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """K + U: 1/2 qd^T M qd + Pinocchio's potential energy (U = sum m g z, world)."""
        q, qd = base.as_vector(q, 9, "q"), base.as_vector(qd, 9, "qd")
        U = pin.computePotentialEnergy(self.model, self.data, self._paper_q(q))
        return float(0.5 * qd @ self.mass_matrix(q) @ qd + U)

    def constraint_matrix(self, q: np.ndarray) -> np.ndarray:
        """A(q) (2, 9): the two no-slip rows of the contact Jacobian in paper rates,
        J_xy V with V (10, 9) the free-flyer velocity of each unit paper rate."""
        q = base.as_vector(q, 9, "q")
        qf, _ = self.floating_state(q, np.zeros(9))
        V = np.array([self.floating_state(q, e)[1] for e in np.eye(9)]).T
        J, _ = self._contact_jacobian(qf)
        return J[:2] @ V

    # -- exact rolling: the nonholonomic reference ----------------------------------------------
    def rolling_accelerations(self, q: np.ndarray, v: np.ndarray, tau_gen: np.ndarray,
                              locked: bool = False):
        """Free-flyer accelerations under the rolling constraint, by a KKT solve.

        Constraint: the shell's material point at the contact, c = centre - R e_z, has zero
        velocity: W_v + W_omega x (-R e_z) = 0 (two no-slip rows, one normal row). With
        Pinocchio's v = [B_v, B_omega, a_d]:  J v = 0,  J = [W_R_B, R [e_z]x W_R_B, 0_{3x4}].
        Drift (the contact point moves over the shell, so this is not the material point's
        acceleration): d/dt (J v) = J a + gamma with gamma = W_omega x W_v (the centre's classical
        acceleration minus J a). KKT:

            [[M, -J^T], [J, 0]] [a; lambda] = [tau_gen - b; -gamma]

        solved in C++ by ``pinocchio.forwardDynamics(model, data, q, v, tau, J, gamma)`` (which
        runs computeAllTerms: M by CRBA, b = V + G by RNEA; its ``data.lambda_c`` is this lambda).
        lambda (3,) is the ground force on the robot at the contact, world frame. With
        ``locked``, J gets four more rows S (selecting the pendulum velocities, gamma 0): a_dd = 0,
        and their multipliers (holding torques) are dropped.
        Returns (a (10,), lambda (3,), M (10, 10), J (3, 10)), all copies.
        """
        a = self._accelerations(q, v, tau_gen, locked)
        data = self.fdata
        J, W_R_B = self._contact_jacobian(q)
        # forwardDynamics (computeAllTerms) fills only M's upper triangle: the lower one is
        # whatever the last pin.crba left (the projection's, at this q, in the Python
        # integrator; stale otherwise: with project=False the energy was off by 1.3 J)
        M = data.M.copy()
        lower = self._lower
        M[lower] = M.T[lower]
        return a, W_R_B @ data.lambda_c[:3], M, J

    def _accelerations(self, q, v, tau_gen, locked):
        """a (10,): the KKT solve of :meth:`rolling_accelerations` with the constraint rows in
        the body frame, leaving the body-frame multiplier in ``fdata.lambda_c[:3]`` and M in
        ``fdata.M``.

        The rows J' = W_R_B^T J = [I_3, -[r_B]x, 0] (r_B = CONTACT_OFFSET R z_B, z_B = W_R_B^T e_z,
        the third row of W_R_B) span the same constraint, so a is the same; the drift is
        J'dot v = W_R_B^T gamma = B_omega x B_v on J v = 0, and imposing J' a = -B_omega x B_v
        gives d/dt (J v) = 0 exactly, as in the world frame. J'^T lambda' = J^T lambda gives
        lambda = W_R_B lambda'. Only z_B is needed: no rotation matrix per call.
        """
        x, y, z, w = q[3:7].tolist()
        k = -self.CONTACT_OFFSET * self.params.R
        zx, zy, zz = k * 2.0 * (x * z - w * y), k * 2.0 * (y * z + w * x), k * (1.0 - 2.0 * (x * x + y * y))
        vx, vy, vz, wx, wy, wz = v[:6].tolist()
        # buffers, overwritten per call (forwardDynamics copies its inputs and returns a new a)
        Jc, gamma = (self._lock_rows_J, self._lock_gamma) if locked else (self._rows_J, self._gamma)
        Jc[0, 4], Jc[0, 5] = -zz, zy  # k [z_B]x: rows (0, -z, y), (z, 0, -x), (-y, x, 0)
        Jc[1, 3], Jc[1, 5] = zz, -zx
        Jc[2, 3], Jc[2, 4] = -zy, zx
        gamma[0], gamma[1], gamma[2] = wy * vz - wz * vy, wz * vx - wx * vz, wx * vy - wy * vx
        return pin.forwardDynamics(self.fmodel, self.fdata, q, v, tau_gen, Jc, gamma, 0.0)

    def simulate(self, initial, t_end=None, *, tau=None, dt: float | None = None, n_samples: int = 501,
                 project: bool = True, locked: bool = False, gravity=None,
                 integrator: str | None = None, rtol: float = DEFAULT_RTOL,
                 atol: float = DEFAULT_ATOL):
        """Exact rolling without slipping (bilateral contact), Lie-group integration.

        Integrators (both Runge-Kutta-Munthe-Kaas: the configuration is written in a chart
        q = integrate(q0, u) around a point q0 of the configuration manifold, u in the Lie
        algebra, and the chart ODE

            u' = dIntegrate_dv(q0, u)^-1 v,   v' = a(integrate(q0, u), v)

        is integrated with an ordinary Runge-Kutta method; with the exact dexp^-1 (Pinocchio's
        ``dIntegrate`` Jacobian, inverted) any tableau keeps its order):

        * ``"DOP853"`` (the default): scipy's DOP853 (order 8, adaptive, rtol/atol) on the chart
          ODE of each segment between consecutive samples, split into charts of at most
          CHART_MAX_SPAN s and about CHART_MAX_ANGLE rad of rotation; a new chart (u = 0) at
          every segment end. The position part u has the absolute tolerance max(atol, rtol)
          (R units and rad, as the Lagrangian's q), since it starts at 0 in each chart.
          The applied work W is an extra state.
        * ``"rkmk4"`` (with ``dt``, or ``integrator="rkmk4"`` at DEFAULT_DT): fixed steps with the
          classical RK4 tableau, a new chart at every step (for convergence-order studies).

        After each chart (each step for rkmk4), with ``project``: the centre's height is reset to
        R and the velocity is projected M-orthogonally onto J v = 0 (removes round-off drift of
        the constraints).

        Args:
            initial: scenario name, Scenario, or (q0, qd0) in paper coordinates.
            t_end: horizon (s), default the scenario's. tau: override torques (constant (4,) or
            callable (t, q, qd) in paper coordinates). dt: rkmk4 step (shrunk to fit the sample
            grid); giving it selects rkmk4.
            n_samples: samples on linspace(0, t_end, n_samples).
            locked: hold a1..a4 at a(0) by the exact KKT rows a_dot = 0 (see
            :meth:`rolling_accelerations`; also in the projection); needs qd0[5:] = 0 and zero
            torque. ``settings["lock"]`` names the mechanism.
            gravity: world gravity (3,), gravity[2] < 0, length/s^2; None is (0, 0, -params.g).
            Set as the free-flyer model's ``gravity.linear`` for the run, restored afterwards.
            integrator: "DOP853" or "rkmk4"; None: DOP853, or rkmk4 when ``dt`` is given.
            rtol, atol: DOP853's tolerances.

        Returns a Trajectory (source "pinocchio") in paper coordinates, with the normal force
        from the constraint multiplier (lambda_z, world +z) and energy K + U with Pinocchio's
        U = -sum_b m_b gravity . p_b (world, follows model.gravity). ``meta["nfev"]`` counts the
        acceleration solves.
        Raises SingularConfiguration if the state passes gimbal lock of the paper's Euler
        angles (the integration itself is singularity free; only the output map is not);
        ParameterError for an unknown integrator, dt with DOP853, or a bad rtol/atol;
        CrossvalError if DOP853 fails (names the time).
        """
        integrator = _integrator_of(integrator, dt, rtol, atol)
        g_vec = gravity_vector(gravity, self.params.g)
        name, q0p, qd0p, tau, t_end = resolve_run(initial, t_end, tau, self.params)
        locked = lock_requested(locked, qd0p, tau)
        ts, steps, h = base.sample_grid(t_end, n_samples, DEFAULT_DT if dt is None else dt)
        run = (name, q0p, qd0p, tau, ts, project, locked, g_vec)
        if integrator == "rkmk4":
            def go():
                return self._simulate_rkmk4(*run, steps, h)
        else:
            def go():
                return self._simulate_dop853(*run, rtol, atol)
        if gravity is None:
            return go()
        saved = self.fmodel.gravity.linear.copy()
        self.fmodel.gravity.linear = g_vec
        try:
            return go()
        finally:
            self.fmodel.gravity.linear = saved

    def _outputs(self, n: int) -> dict:
        return {"q": np.zeros((n, 9)), "qd": np.zeros((n, 9)), "energy": np.zeros(n),
                "work": np.zeros(n), "resid": np.zeros(n), "normal": np.zeros(n),
                "height": np.zeros(n), "tangential": np.zeros((n, 2))}

    def _trajectory(self, name, ts, out, settings, meta) -> Trajectory:
        return Trajectory(
            source=NAME, scenario=name, t=ts, q=out["q"], qd=out["qd"], energy=out["energy"],
            work=out["work"], constraint_residual=out["resid"], normal_force=out["normal"],
            height=out["height"], tangential_force=out["tangential"],
            settings=settings, meta={**self.versions(), **meta})

    def _rates(self, tau, locked):
        """f(t, q, v) -> (a, power, lambda, M, J) for recording a sample."""
        tau_fn, tau_const = base.tau_function(tau)

        def f(t, qq, vv):
            tg, tq = self._generalized_torque(t, qq, vv, tau_fn, tau_const)
            a, lam, M, J = self.rolling_accelerations(qq, vv, tg, locked)
            return a, float(tq @ vv[self._pend_idx_v]), lam, M, J

        return f, tau_fn, tau_const

    def _simulate_rkmk4(self, name, q0p, qd0p, tau, ts, project, locked, g_vec, steps, h):
        """The fixed-step RKMK4 run of :meth:`simulate`, the model's gravity already set."""
        f, _, _ = self._rates(tau, locked)
        q, v = self.floating_state(q0p, qd0p)
        proj = self._project_locked if locked else self._project
        v = proj(q, v)
        N = len(ts)
        out = self._outputs(N)
        W = 0.0
        start = time.perf_counter()
        for k in range(N):
            t = ts[k]
            self._record(out, k, t, q, v, W, f(t, q, v))
            if k == N - 1:
                break
            for _ in range(steps):
                q, v, dW = self._rkmk4_step(f, t, q, v, h)
                W += dW
                t += h
                if project:
                    q[2] = self.params.R
                    v = proj(q, v)
        wall = time.perf_counter() - start
        settings = {**self.settings(), "integrator": RKMK4, "rtol": None, "atol": None, "dt": h,
                    "project": project, "gravity": g_vec.tolist(),
                    "lock": LOCK_MECHANISM if locked else "none",
                    "backend": "python (rkmk4 is not compiled)"}
        n = steps * (N - 1)
        return self._trajectory(name, ts, out, settings,
                                {"wall_time_s": wall, "steps": n, "nfev": 4 * n + N})

    def _simulate_dop853(self, name, q0p, qd0p, tau, ts, project, locked, g_vec, rtol, atol):
        """The adaptive RKMK-DOP853 run of :meth:`simulate`, the model's gravity already set."""
        f, tau_fn, tau_const = self._rates(tau, locked)
        q, v = self.floating_state(q0p, qd0p)
        proj = self._project_locked if locked else self._project
        v = proj(q, v)
        seg, backend = self._segments(tau_fn, tau_const, locked, rtol, atol, project, proj)
        out = self._outputs(len(ts))
        start = time.perf_counter()
        if isinstance(seg, _native.NativeSegments):
            seg.run(q, v, 0.0, ts, out)  # this loop, compiled
        else:
            self._run_segments(seg, f, q, v, ts, out)
        wall = time.perf_counter() - start
        settings = {**self.settings(), "rtol": rtol, "atol": atol, "project": project,
                    "gravity": g_vec.tolist(), "lock": LOCK_MECHANISM if locked else "none",
                    "backend": backend}
        return self._trajectory(name, ts, out, settings,
                                {"wall_time_s": wall, "steps": seg.steps, "nfev": seg.nfev,
                                 "charts": seg.charts})

    def _run_segments(self, seg, f, q, v, ts, out) -> None:
        """Record each sample of ``out`` (one evaluation of f each), then advance to the next."""
        N = len(ts)
        W = 0.0
        for k in range(N):
            t = float(ts[k])
            self._record(out, k, t, q, v, W, f(t, q, v))
            seg.nfev += 1
            if k == N - 1:
                break
            q, v, W = seg.advance(q, v, W, t, float(ts[k + 1]))

    def _segments(self, tau_fn, tau_const, locked, rtol, atol, project, proj):
        """(segments, settings["backend"]) of an RKMK-DOP853 run: the compiled
        :class:`crossval.engines.native.NativeSegments` (the same algorithm in C++) for a
        constant torque when its library builds, else :class:`_Dop853Segments`; the backend
        says which, and why not compiled. ``CROSSVAL_NATIVE=0`` forces Python;
        ``CROSSVAL_NATIVE=require`` raises EngineNotAvailable if the library does not build."""
        seg, why = self._native_or_why(tau_fn, tau_const, lambda: _native.NativeSegments(
            self, None, tau_const, locked, rtol, atol, project, proj))
        if why is None:
            return seg, seg.backend
        seg = _Dop853Segments(self, tau_fn, tau_const, locked, rtol, atol, project, proj)
        return seg, f"python ({why})"

    def _native_blocker(self, tau_fn, tau_const) -> str | None:
        """Why a run cannot use the compiled segments (None: it can)."""
        if _native.mode() == "0":
            return "CROSSVAL_NATIVE=0"
        if tau_fn is not None:
            return "a callable torque"
        if np.shape(tau_const) != (4,):
            return f"a torque of shape {np.shape(tau_const)}"
        for name in NATIVE_REPLICATES:
            if name in vars(self) or getattr(type(self), name) is not getattr(PinocchioEngine,
                                                                              name):
                return f"{name} is overridden"
        return None

    def closed_loop_plant(self, q0: np.ndarray, qd0: np.ndarray) -> PinocchioPlant:
        """The exact rolling model at paper (q0, qd0), t = 0, for a closed loop
        (:class:`PinocchioPlant`: RKMK-DOP853 at DEFAULT_RTOL, DEFAULT_ATOL)."""
        return PinocchioPlant(self, q0, qd0)

    def _paper_of(self, qq, vv, t, prev=None):
        """Paper (q, qd) of a free-flyer state (Euler angles unwrapped to follow ``prev``)."""
        W_R_B = conventions.quat_wxyz_to_matrix(conventions.xyzw_to_wxyz(qq[3:7]))
        pv = self._pend_idx_v
        qp, qdp = conventions.floating_to_paper(qq[:3], W_R_B, W_R_B @ vv[:3], vv[3:6], qq[self._pend_idx_q],
                                                vv[pv], where=f"pinocchio t = {t:.6g} s")
        if prev is not None:
            qp[:3] = conventions.unwrap_to(qp[:3], prev[:3])
        return qp, qdp

    def _generalized_torque(self, t, qq, vv, tau_fn, tau_const):
        """(generalized force (10,), motor torques (4,)): the motors, -b_motor a_dot on the
        pendulums, and the horizontal rolling damping -b_roll (xd, yd) at the centre."""
        params, pv = self.params, self._pv
        tg = np.zeros(self.fmodel.nv)
        if tau_fn is not None:
            qp, qdp = self._paper_of(qq, vv, t)
            tq = np.asarray(tau_fn(t, qp, qdp), dtype=float)
        else:
            tq = tau_const
        tg[pv] = tq - params.b_motor * vv[pv]
        if params.b_roll:
            W_R_B = conventions.quat_wxyz_to_matrix(conventions.xyzw_to_wxyz(qq[3:7]))
            F = -params.b_roll * (W_R_B @ vv[:3])
            F[2] = 0.0
            tg[:3] += W_R_B.T @ F
        return tg, tq

    def _record(self, out: dict, k: int, t: float, q, v, W: float, fk) -> None:
        """Sample k of the output arrays from the state and f's (a, power, lambda, M, J)."""
        _, _, lam, M, J = fk
        prev = out["q"][k - 1] if k else None
        out["q"][k], out["qd"][k] = self._paper_of(q, v, t, prev)
        out["energy"][k] = 0.5 * v @ M @ v + pin.computePotentialEnergy(self.fmodel, self.fdata, q)
        out["work"][k] = W
        out["resid"][k] = float(np.linalg.norm((J @ v)[:2]))
        out["normal"][k] = lam[2]
        out["tangential"][k] = lam[:2]
        out["height"][k] = q[2]

    def _contact_jacobian(self, q):
        """(J (3, nv), W_R_B): contact-point velocity J v in the world frame.

        v_c = W_v + W_omega x r_c with r_c = CONTACT_OFFSET R e_z, so with Pinocchio's body-frame
        v: J = [W_R_B, -[r_c]x W_R_B, 0], where [e_z]x W_R_B has the rows (-row 1, row 0, 0) of
        W_R_B.
        """
        W_R_B = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        J = np.zeros((3, self.fmodel.nv))
        J[:, :3] = W_R_B
        k = -self.CONTACT_OFFSET * self.params.R
        J[0, 3:6] = -k * W_R_B[1]
        J[1, 3:6] = k * W_R_B[0]
        return J, W_R_B

    def _project_locked(self, q, v):
        """M-orthogonal projection of v onto J(q) v = 0 and S v = 0 (locked pendulums): the
        pendulum velocities set to 0 and the others projected with M, J restricted to them
        (the same projection, with exact zeros)."""
        M = _symmetric(pin.crba(self.fmodel, self.fdata, q).copy())
        J, _ = self._contact_jacobian(q)
        keep = self._unlocked_idx_v
        Mr, Jr = M[np.ix_(keep, keep)], J[:, keep]
        out = np.zeros_like(v)
        MiJT = np.linalg.solve(Mr, Jr.T)
        out[keep] = v[keep] - MiJT @ np.linalg.solve(Jr @ MiJT, Jr @ v[keep])
        return out

    def _project(self, q, v):
        """M-orthogonal projection of v onto J(q) v = 0."""
        M = _symmetric(pin.crba(self.fmodel, self.fdata, q).copy())
        J, _ = self._contact_jacobian(q)
        MiJT = np.linalg.solve(M, J.T)
        return v - MiJT @ np.linalg.solve(J @ MiJT, J @ v)

    def _rkmk4_step(self, f, t, q0, v0, h):
        """One RKMK4 step; returns (q, v, work increment)."""
        model = self.fmodel
        ks, As, Ps = [], [], []
        u = np.zeros(model.nv)
        for stage, (c, weight_prev) in enumerate(((0.0, 0.0), (0.5, 0.5), (0.5, 0.5), (1.0, 1.0))):
            if stage == 0:
                qs, vs = q0, v0
                K = v0
            else:
                u = weight_prev * h * ks[-1]
                qs = pin.integrate(model, q0, u)
                vs = v0 + weight_prev * h * As[-1]
                Jd = pin.dIntegrate(model, q0, u, pin.ArgumentPosition.ARG1)
                K = np.linalg.solve(Jd, vs)
            a, p, _, _, _ = f(t + c * h, qs, vs)
            ks.append(K)
            As.append(a)
            Ps.append(p)
        u = h / 6.0 * (ks[0] + 2 * ks[1] + 2 * ks[2] + ks[3])
        v = v0 + h / 6.0 * (As[0] + 2 * As[1] + 2 * As[2] + As[3])
        dW = h / 6.0 * (Ps[0] + 2 * Ps[1] + 2 * Ps[2] + Ps[3])
        return pin.integrate(model, q0, u), v, dW


class _Dop853Segments:
    """RKMK-DOP853 from one time to the next (see :meth:`PinocchioEngine.simulate`): charts of
    at most CHART_MAX_SPAN s and about CHART_MAX_ANGLE rad, each integrated by scipy's DOP853 on
    the chart ODE, then the height reset and the velocity projected (``project``). Counts the
    right-hand sides (``nfev``), steps and charts; carries the step size across calls."""

    def __init__(self, eng, tau_fn, tau_const, locked, rtol, atol, project, proj):
        self.eng, self.rtol, self.project, self.proj = eng, rtol, project, proj
        self.tau_fn, self.tau_const, self.locked = tau_fn, tau_const, locked
        nv = eng.fmodel.nv
        self.atol_y = np.full(2 * nv + 1, atol)
        self.atol_y[:nv] = max(atol, rtol)
        self.nfev = self.steps = self.charts = 0
        self.h_next = None
        self._q0 = None  # the current chart's centre

    def rhs(self, t, y):
        eng = self.eng
        self.nfev += 1
        model, nv, pv = eng.fmodel, eng.fmodel.nv, eng._pv
        u, vv = y[:nv], y[nv:2 * nv]
        qs = pin.integrate(model, self._q0, u)
        tg, tq = eng._generalized_torque(t, qs, vv, self.tau_fn, self.tau_const)
        dy = np.empty(2 * nv + 1)
        dy[:nv] = vv  # the pendulums' block of dIntegrate_dv is the identity
        dy[:6] = chart_rate(u[:6], vv[:6], t)
        dy[nv:2 * nv] = eng._accelerations(qs, vv, tg, self.locked)
        dy[-1] = tq @ vv[pv]
        return dy

    def advance(self, q, v, W, t, t_next):
        """(q, v, W) at t_next from (q, v, W) at t."""
        eng = self.eng
        model, nv = eng.fmodel, eng.fmodel.nv
        span = t_next - t
        omega = float(np.linalg.norm(v[3:6]))
        limit = min(CHART_MAX_SPAN, CHART_MAX_ANGLE / omega if omega > 0 else CHART_MAX_SPAN)
        n_charts = max(1, int(np.ceil(span / limit - 1e-9)))
        for j in range(n_charts):
            ta = t + span * j / n_charts
            tb = t_next if j == n_charts - 1 else t + span * (j + 1) / n_charts
            self._q0 = q
            y0 = np.concatenate([np.zeros(nv), v, [W]])
            first = None if self.h_next is None else min(self.h_next, tb - ta)
            from scipy.integrate import DOP853  # 1.4 s to import: only here

            solver = DOP853(self.rhs, ta, y0, tb, rtol=self.rtol, atol=self.atol_y,
                            first_step=first)
            while solver.status == "running":
                solver.step()
                self.steps += 1
            if solver.status != "finished":
                raise CrossvalError(f"pinocchio simulate: DOP853 failed at t = {solver.t:.6g} s "
                                    f"({solver.status})")
            self.h_next = getattr(solver, "h_abs", None)
            y = solver.y
            q = pin.integrate(model, q, y[:nv])
            v, W = y[nv:2 * nv].copy(), float(y[-1])
            self.charts += 1
            if self.project:
                q[2] = eng.params.R
                v = self.proj(q, v)
        return q, v, W


class PinocchioPlant(PlantBase):
    """The exact rolling model advanced by RKMK-DOP853 (DEFAULT_RTOL, DEFAULT_ATOL, projection
    after each chart) with constant motor torques (a closed loop's plant; see
    :class:`~crossval.engines.base.PlantBase`); damping as in :meth:`PinocchioEngine.simulate`.
    The state stays on the free-flyer manifold: no Euler angles, no gimbal lock."""

    name = NAME
    dt = 0.0

    def __init__(self, eng: PinocchioEngine, q0: np.ndarray, qd0: np.ndarray):
        self.eng = eng
        self._q, v = eng.floating_state(base.as_vector(q0, 9, "q0"), base.as_vector(qd0, 9, "qd0"))
        self._v = eng._project(self._q, v)
        self._seg, self._backend = eng._segments(None, np.zeros(4), False, DEFAULT_RTOL,
                                                 DEFAULT_ATOL, True, eng._project)
        self._t = 0.0

    def advance(self, tau, duration: float) -> None:
        self.steps_of(duration)
        self._seg.tau_const = base.as_vector(tau, 4, "tau")
        t1 = self._t + duration
        self._q, self._v, _ = self._seg.advance(self._q, self._v, 0.0, self._t, t1)
        self._t = t1

    def state(self) -> FloatingState:
        q, v = self._q, self._v
        W_R_B = conventions.quat_wxyz_to_matrix(conventions.xyzw_to_wxyz(q[3:7]))
        e = self.eng
        return FloatingState(self._t, q[:3], W_R_B, W_R_B @ v[:3], v[3:6], q[e._pend_idx_q],
                             v[e._pend_idx_v])

    def settings(self) -> dict:
        return {**self.eng.settings(), "rtol": DEFAULT_RTOL, "atol": DEFAULT_ATOL,
                "project": True, "nfev": self._seg.nfev, "backend": self._backend}
