"""Drake adapter: M(q), bias and gravity in paper coordinates, and compliant-contact rolling.

Models loaded (both committed URDFs, checked by :func:`validated_model_file` first):

* ``paper_coords`` URDF in a continuous ``MultibodyPlant(0.0)``: Drake orders its coordinates
  [x, y, phi, theta, psi, a1..a4] (each joint's ``position_start()``, mapped here). Drake writes
  ``M vdot + C(q, v) v = tau_g(q) + tau``: ``CalcGravityGeneralizedForces`` is tau_g on the right-
  hand side, so the paper's G = -tau_g and V + G = ``CalcBiasTerm`` - tau_g.
* ``floating`` URDF in a discrete plant (contact simulation) and in a continuous one (facts): the
  shell is a free body with q = [quat wxyz, W_p] and v = [W_omega, W_v] (angular velocity and
  the centre's velocity, both in the world frame), read through ``EvalBodyPoseInWorld`` and
  ``EvalBodySpatialVelocityInWorld``.

Drake's defaults that change the contact physics, each with the value used (this module's
constants) and why; ``benchmarks/convergence_drake.py`` measures the error and cost of the time
step and the discrete solver on the contact scenarios, and with ``--checks`` every check's value
at any other setting:

* ``time_step`` = DEFAULT_DT = 1e-4 s, discrete plant (shrunk so that a whole number of steps
  falls between samples). The stepping is first order: the contact path error is proportional
  to dt and insensitive to the contact parameters below, so only dt buys accuracy.
* ``discrete_contact_approximation`` = DISCRETE_CONTACT_APPROXIMATION = "tamsi" (default
  "lagged", a SAP variant): the same errors as SAP at a fraction of its cost per step. Drake
  1.51 announces TAMSI as deprecated; SAP is the fallback (one constant), and pyproject.toml
  keeps Drake below 1.52.
* no continuous integrator: the convex integrator ("cenic") costs more for the same error,
  explicit Runge-Kutta needs ~4e5 steps per simulated second on this stiff contact, and
  hydroelastic contact of a meshed sphere is less accurate (the mesh's facets).
* ``contact_model`` = CONTACT_MODEL = "point" (default "hydroelastic_with_fallback"): a sphere
  on a plane, the force at the deepest point, as the paper's rolling constraint has it.
* ground: a ``HalfSpace`` at z = 0 on the world body (the URDF has none).
* ``point_contact_stiffness`` = POINT_STIFFNESS = 1e7 N/m on both geometries (default 1e6):
  combined in series, k = 5e6 N/m, the robot rests 3.9e-6 R deep; stiffer makes TAMSI fail to
  converge where paper_free lands after its hop.
* ``hunt_crossley_dissipation`` = HUNT_CROSSLEY_DISSIPATION = 0 s/m on both (default 50): the
  same contact path, and TAMSI's Newton iteration converges at paper_free's landing, which it
  does not with dissipation.
* ``relaxation_time`` = RELAXATION_TIME = 5e-5 s on both (SAP only; the default 0.1 s, summed
  over the pair, makes the normal direction sink over ~0.1 s).
* friction: ``CoulombFriction(FRICTION, FRICTION)``, FRICTION = models.CONTACT_FRICTION = 10 on
  both (combined mu = 2 mu1 mu2 / (mu1 + mu2) = 10; the discrete solvers use the dynamic
  coefficient). The URDF's collision geometry carries no friction, so the shell's proximity
  properties are replaced (``AssignRole(..., RoleAssign.kReplace)``). Point contact has no
  rolling or torsional friction, as the paper's model.
* ``stiction_tolerance`` = STICTION_TOLERANCE = 1e-4 m/s and ``penetration_allowance`` =
  PENETRATION_ALLOWANCE = 1e-3 (Drake's defaults; the
  allowance only sets the stiffness and dissipation of geometries that lack them, and both of
  ours set them). ``sap_near_rigid_threshold`` = 1.0 (default, SAP only). No contact margin.
* START_HEIGHT = "static": the centre starts at z0 = R - (M + 4m) g / k, the static penetration
  under the robot's weight (on a slope the load along the ground normal), so the first step has
  no drop.
* ``use_sampled_output_ports`` = False (default True): contact results are computed from the
  current state on demand, so the normal force exists at t = 0 too, and no per-step copy.
* joint damping: params.b_motor on the four pendulum joints (``set_default_damping``; implicit in
  the discrete step); params.b_roll as a generalized force -b_roll (xd, yd) on the free body's
  world x, y velocities, from a LeafSystem wired to the applied generalized force port and
  evaluated at the start of each step (not added when b_roll = 0).
* motors: four ``JointActuator`` on the pendulum joints, effort limit infinite, rotor inertia 0,
  gear ratio 1 (Drake's defaults): no reflected inertia.
* gravity: (0, 0, -params.g); ``simulate(gravity=g_W)`` writes g_W into the contact plant's
  ``UniformGravityFieldElement`` for that run only and restores it after (allowed after
  ``Finalize``: nothing derived from it there, since both geometries set their contact
  parameters; every run rewrites the state, which invalidates the caches; tests/
  test_locked_drake.py checks a rig built with g_W gives the same doubles). Drake's
  ``CalcPotentialEnergy`` follows the field: U = -sum_b m_b g_W . p_b.
* locked pendulums (``simulate(locked=True)``): ``Joint.Lock(context)`` on the four pendulum
  joints after the initial state is written (discrete plants only; TAMSI and SAP then solve for
  the unlocked velocities alone, and the pendulum angles stay exactly constant). Every run
  starts from ``SetDefaultContext``, which unlocks them. Locked pendulums see no actuation
  (refused) and no damping (zero rate).

Logging: every Drake log line and Python warning raised while loading or stepping is captured, not
printed (loading always logs that the URDF's ``world`` link has an ``<inertial>``, which Drake
ignores); they are kept in ``load_log`` and ``Trajectory.meta["drake_log"]``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import time
import warnings

import numpy as np

from crossval import models
from crossval.engines import base
from crossval.engines.base import AdapterBase, Capabilities, ModelFacts, ModelFiles, PlantBase
from crossval.errors import CrossvalError, EngineNotAvailable, ModelError, ParameterError
from crossval.foundations import conventions
from crossval.foundations.conventions import FloatingState
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.scenarios import resolve as resolve_run
from crossval.foundations.trajectory import Trajectory
from crossval.foundations.validation import gravity_vector, lock_requested

try:
    import pydrake  # noqa: F401
    from pydrake.geometry import AddContactMaterial, HalfSpace, ProximityProperties, RoleAssign
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.math import SpatialVelocity
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import (
        AddMultibodyPlant,
        CoulombFriction,
        MultibodyPlant,
        MultibodyPlantConfig,
    )
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder, LeafSystem
except ImportError as exc:  # pragma: no cover - exercised only without the package
    raise EngineNotAvailable(f"drake cannot be imported ({exc}); pip install drake") from None

NAME = "drake"
#: Discrete step (s): first order, error ~ dt (module docstring).
DEFAULT_DT = 1e-4
DISCRETE_CONTACT_APPROXIMATION = "tamsi"
CONTACT_MODEL = "point"
#: Per geometry (N/m); ground and shell in series give POINT_STIFFNESS / 2.
POINT_STIFFNESS = 1.0e7
HUNT_CROSSLEY_DISSIPATION = 0.0  #: per geometry (s/m); > 0 makes TAMSI fail at landings
RELAXATION_TIME = 5.0e-5  #: per geometry (s), SAP only; the pair sums to 1e-4
FRICTION = models.CONTACT_FRICTION
STICTION_TOLERANCE = 1.0e-4  #: m/s
PENETRATION_ALLOWANCE = 1.0e-3  #: m; no effect (explicit stiffness on both geometries)
SAP_NEAR_RIGID_THRESHOLD = 1.0
USE_SAMPLED_OUTPUT_PORTS = False
START_HEIGHT = "static"  #: "static": centre at R - weight / k; "touching": at R
START_HEIGHTS = ("static", "touching")
APPROXIMATIONS = ("tamsi", "sap", "lagged", "similar")
GROUND = "ground"
NONNEGATIVE = {"hunt_crossley_dissipation": True, "relaxation_time": True}


@dataclasses.dataclass(frozen=True)
class ContactSettings:
    """The per-run contact settings (``simulate(**overrides)`` replaces any of them)."""

    dt: float = DEFAULT_DT
    approximation: str = DISCRETE_CONTACT_APPROXIMATION
    point_stiffness: float = POINT_STIFFNESS
    hunt_crossley_dissipation: float = HUNT_CROSSLEY_DISSIPATION
    relaxation_time: float = RELAXATION_TIME
    friction: float = FRICTION
    stiction_tolerance: float = STICTION_TOLERANCE
    start: str = START_HEIGHT

    def validated(self) -> ContactSettings:
        if self.approximation not in APPROXIMATIONS:
            raise ParameterError(f"approximation: {self.approximation!r} is not one of "
                                 f"{', '.join(APPROXIMATIONS)}")
        if self.start not in START_HEIGHTS:
            raise ParameterError(f"start: {self.start!r} is not one of {', '.join(START_HEIGHTS)}")
        for f in dataclasses.fields(self):
            v, low = getattr(self, f.name), NONNEGATIVE.get(f.name)
            if f.type != "float":
                continue
            ok = isinstance(v, (int, float)) and math.isfinite(v)
            if not ok or (v < 0 if low else v <= 0):
                raise ParameterError(f"{f.name}: {v!r} must be a finite number "
                                     f"{'>= 0' if low else '> 0'}")
        return self

    @property
    def combined_stiffness(self) -> float:
        """Ground and shell stiffness in series (N/m)."""
        return self.point_stiffness / 2.0


def settings_dict(s: ContactSettings | None = None) -> dict:
    """Every physics-changing setting of a contact run (defaults: this module's constants)."""
    s = s or ContactSettings()
    return {**dataclasses.asdict(s), "scheme": "discrete", "contact_model": CONTACT_MODEL,
            "combined_point_stiffness": s.combined_stiffness,
            "penetration_allowance": PENETRATION_ALLOWANCE,
            "sap_near_rigid_threshold": SAP_NEAR_RIGID_THRESHOLD,
            "use_sampled_output_ports": USE_SAMPLED_OUTPUT_PORTS, "ground": "HalfSpace z = 0",
            "static_friction": s.friction, "dynamic_friction": s.friction,
            "joint_damping": "params.b_motor", "roll_damping": "params.b_roll, explicit per step",
            "actuator_effort_limit": math.inf, "rotor_inertia": 0.0, "gear_ratio": 1.0}


# -- loading ---------------------------------------------------------------------------------------
class _Capture(logging.Handler):
    def __init__(self, sink: list[str]):
        super().__init__(logging.DEBUG)
        self.sink = sink

    def emit(self, record: logging.LogRecord) -> None:
        self.sink.append(f"{record.levelname.lower()}: {record.getMessage()}")


@contextlib.contextmanager
def quiet_drake(sink: list[str]):
    """Capture Drake's log lines (pydrake logs through the ``drake`` Python logger) and Python
    warnings into ``sink`` instead of printing or raising them. Nested uses keep the outer sink."""
    logger = logging.getLogger("drake")
    if any(isinstance(h, _Capture) for h in logger.handlers):
        yield
        return
    handler, propagate = _Capture(sink), logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield
        sink.extend(f"warning: {w.category.__name__}: {w.message}" for w in caught)
    finally:
        logger.removeHandler(handler)
        logger.propagate = propagate


def parse_model(plant: MultibodyPlant, path, sink: list[str]) -> None:
    """Add a checked URDF to a plant; ModelError naming the file on any problem."""
    path = base.validated_model_file(path)
    try:
        with quiet_drake(sink):
            Parser(plant).AddModels(str(path))
    except RuntimeError as exc:  # Drake reports parse errors as RuntimeError
        raise base.engine_load_error(path, NAME, exc) from None


def _named(plant, path, kind: str, name: str):
    try:
        return getattr(plant, f"Get{kind}ByName")(name)
    except RuntimeError:
        raise ModelError(f"{path}: {NAME}: the model has no {kind.lower()} {name!r}") from None


# -- the contact diagram ---------------------------------------------------------------------------
class RollDamper(LeafSystem):
    """Generalized force -b_roll (xd, yd) on the free body's world x, y velocities."""

    def __init__(self, nx: int, nv: int, vx: int, b_roll: float):
        super().__init__()
        self._nq, self._vx, self.b_roll = nx - nv, vx, b_roll
        self.DeclareVectorInputPort("state", nx)
        self.DeclareVectorOutputPort("generalized_force", nv, self._calc)

    def _calc(self, context, output) -> None:
        x = self.get_input_port(0).Eval(context)
        f = np.zeros(output.size())
        i = self._nq + self._vx
        f[self._vx:self._vx + 2] = -self.b_roll * x[i:i + 2]
        output.SetFromVector(f)


def contact_properties(s: ContactSettings) -> ProximityProperties:
    """Friction, point stiffness, Hunt-Crossley dissipation and SAP relaxation time."""
    props = ProximityProperties()
    AddContactMaterial(dissipation=s.hunt_crossley_dissipation, point_stiffness=s.point_stiffness,
                       friction=CoulombFriction(s.friction, s.friction), properties=props)
    props.AddProperty("material", "relaxation_time", s.relaxation_time)
    return props


def plant_config(s: ContactSettings) -> MultibodyPlantConfig:
    return MultibodyPlantConfig(
        time_step=s.dt, discrete_contact_approximation=s.approximation,
        contact_model=CONTACT_MODEL, stiction_tolerance=s.stiction_tolerance,
        penetration_allowance=PENETRATION_ALLOWANCE,
        sap_near_rigid_threshold=SAP_NEAR_RIGID_THRESHOLD,
        use_sampled_output_ports=USE_SAMPLED_OUTPUT_PORTS)


@dataclasses.dataclass
class ContactRig:
    """A built contact diagram and its simulator."""

    settings: ContactSettings
    diagram: object
    plant: MultibodyPlant
    scene_graph: object
    shell: object
    joints: list
    simulator: Simulator

    @property
    def plant_context(self):
        return self.plant.GetMyMutableContextFromRoot(self.simulator.get_mutable_context())


def build_contact_rig(path, params: RobotParams, s: ContactSettings, sink: list[str]) -> ContactRig:
    """Floating URDF + ground half-space + motors + damping in a discrete plant (docstring)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(plant_config(s), builder)
    parse_model(plant, path, sink)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -params.g])
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(), GROUND,
                                    contact_properties(s))
    shell = _named(plant, path, "Body", "shell")
    geometries = plant.GetCollisionGeometriesForBody(shell)
    if not geometries:
        raise ModelError(f"{path}: {NAME}: the shell has no collision geometry")
    for gid in geometries:
        scene_graph.AssignRole(plant.get_source_id(), gid, contact_properties(s),
                               RoleAssign.kReplace)
    joints = [_named(plant, path, "Joint", n) for n in models.PENDULUM_JOINTS]
    for j in joints:
        j.set_default_damping(params.b_motor)
        plant.AddJointActuator(f"{j.name()}_motor", j)
    plant.Finalize()
    if not shell.is_floating_base_body():
        raise ModelError(f"{path}: {NAME}: the shell is not a free body")
    if params.b_roll:
        damper = builder.AddSystem(RollDamper(plant.num_multibody_states(), plant.num_velocities(),
                                               shell.floating_velocities_start_in_v() + 3,
                                               params.b_roll))
        builder.Connect(plant.get_state_output_port(), damper.get_input_port(0))
        builder.Connect(damper.get_output_port(0), plant.get_applied_generalized_force_input_port())
    diagram = builder.Build()
    return ContactRig(s, diagram, plant, scene_graph, shell, joints, Simulator(diagram))


def solver_failure(rig: ContactRig, exc: RuntimeError) -> CrossvalError:
    """A one-line CrossvalError for a discrete step Drake could not solve."""
    t = rig.simulator.get_context().get_time()
    first = (str(exc).strip().splitlines() or ["RuntimeError"])[0].split(". ")[0]
    return CrossvalError(f"drake: {first} (near t = {t:.6g} s, {rig.settings.approximation} at "
                         f"dt = {rig.settings.dt:g}); a smaller dt may help")


#: ``Trajectory.settings["lock"]`` of a locked and of a free run.
LOCK_MECHANISM = "Joint.Lock(context) on pendulum_1..4 (discrete step without their velocities)"
NO_LOCK = "none"


# -- the adapter -----------------------------------------------------------------------------------
class DrakeEngine(AdapterBase):
    """Drake on the committed URDFs. Shapes: q, qd (9,) paper coordinates."""

    name = NAME
    capabilities = Capabilities(contact=True, friction=FRICTION, energy=True, locked_runs=True,
                                closed_loop=True, color="#ff7f0e",
                                linestyle="-",
                                notes=("compliant point contact, discrete TAMSI, first order",))

    def __init__(self, params: RobotParams = PAPER, files: ModelFiles | None = None):
        self.params = params
        files = files or ModelFiles.for_params(params)
        self.paper_path = files.paper_urdf
        self.floating_path = files.floating_urdf
        self.load_log: list[str] = []
        self.plant = self._continuous_plant(self.paper_path)
        names = list(models.PAPER_COORDINATE_JOINTS)
        joints = [_named(self.plant, self.paper_path, "Joint", n) for n in names]
        self._idx = [j.position_start() for j in joints]  # paper coordinate k -> Drake index
        if self.plant.num_positions() != 9 or sorted(self._idx) != list(range(9)):
            raise ModelError(f"{self.paper_path}: expected the 9 joints {names}")
        self.context = self.plant.CreateDefaultContext()
        self._paper_shell = _named(self.plant, self.paper_path, "Body", "shell")
        self.fplant = self._continuous_plant(self.floating_path)
        self.fcontext = self.fplant.CreateDefaultContext()
        self._fshell = _named(self.fplant, self.floating_path, "Body", "shell")
        if not self._fshell.is_floating_base_body():
            raise ModelError(f"{self.floating_path}: {NAME}: the shell is not a free body")
        self._fjoints = [_named(self.fplant, self.floating_path, "Joint", n)
                         for n in models.PENDULUM_JOINTS]
        self._bobs = [j.child_body() for j in self._fjoints]
        self._rigs: dict[tuple, ContactRig] = {}

    def _continuous_plant(self, path) -> MultibodyPlant:
        plant = MultibodyPlant(0.0)
        parse_model(plant, path, self.load_log)
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -self.params.g])
        plant.Finalize()
        return plant

    # -- Engine protocol ----------------------------------------------------------------------
    def _set(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        x = np.zeros(9)
        x[self._idx] = base.as_vector(q, 9, "q")
        self.plant.SetPositions(self.context, x)
        x[:] = 0.0
        if qd is not None:
            x[self._idx] = base.as_vector(qd, 9, "qd")
        self.plant.SetVelocities(self.context, x)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) (9, 9) in paper coordinates (CalcMassMatrix, coordinates reordered)."""
        self._set(q)
        return self.plant.CalcMassMatrix(self.context)[np.ix_(self._idx, self._idx)]

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """V + G (9,) = CalcBiasTerm - CalcGravityGeneralizedForces."""
        self._set(q, qd)
        p, c = self.plant, self.context
        return (p.CalcBiasTerm(c) - p.CalcGravityGeneralizedForces(c))[self._idx]

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G (9,) = -CalcGravityGeneralizedForces (Drake's tau_g is on the right-hand side)."""
        self._set(q)
        return -self.plant.CalcGravityGeneralizedForces(self.context)[self._idx]

    def energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """Kinetic + potential energy (gravity, zero at z = 0) in Drake's own evaluation."""
        self._set(q, qd)
        return float(self.plant.CalcKineticEnergy(self.context)
                     + self.plant.CalcPotentialEnergy(self.context))

    def shell_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W_p, W_R_B) of the shell on the paper-coordinate model at paper q."""
        self._set(q)
        X = self.plant.EvalBodyPoseInWorld(self.context, self._paper_shell)
        return np.array(X.translation()), np.array(X.rotation().matrix())

    def facts(self, alpha: np.ndarray) -> ModelFacts:
        """Model facts with the free shell at the origin (identity orientation) and angles alpha."""
        alpha = base.as_vector(alpha, 4, "alpha")
        p, c = self.fplant, self.fcontext
        p.SetFreeBodyPose(c, self._fshell, RigidTransform())
        p.SetFreeBodySpatialVelocity(c, self._fshell, SpatialVelocity(np.zeros(3), np.zeros(3)))
        for j, a in zip(self._fjoints, alpha):
            j.set_angle(c, float(a))
            j.set_angular_rate(c, 0.0)
        bodies = [self._fshell.index()] + [b.index() for b in self._bobs]
        inertia = p.CalcSpatialInertia(c, self._fshell.body_frame(), bodies)
        axes = [j.frame_on_parent().CalcPoseInWorld(c).rotation().matrix() @ j.revolute_axis()
                for j in self._fjoints]
        bobs = [p.EvalBodyPoseInWorld(c, b) @ b.CalcCenterOfMassInBodyFrame(c) for b in self._bobs]
        return ModelFacts(
            total_mass=float(p.CalcTotalMass(c)),
            com=np.array(p.CalcCenterOfMassPositionInWorld(c)),
            inertia=np.array(inertia.CalcRotationalInertia().CopyToFullMatrix3()),
            joint_axes=np.array(axes), bob_positions=np.array(bobs))

    def versions(self) -> dict[str, str]:
        import importlib.metadata

        try:
            return {"drake": importlib.metadata.version("drake")}
        except importlib.metadata.PackageNotFoundError:  # pragma: no cover - source builds
            return {"drake": "unknown"}

    def settings(self) -> dict:
        """Every physics-changing setting of the default contact run (module constants)."""
        return {**settings_dict(), "b_motor": self.params.b_motor, "b_roll": self.params.b_roll,
                "gravity": [0.0, 0.0, -self.params.g], "lock": NO_LOCK}

    # -- contact simulation ---------------------------------------------------------------------
    def contact_rig(self, settings: ContactSettings | None = None) -> ContactRig:
        """The contact diagram for these settings (built once, then cached)."""
        s = (settings or ContactSettings()).validated()
        # the damping is built into the diagram: a with_params copy (other b_motor, b_roll)
        # shares this cache and must get its own rig
        key = (s, self.params.b_motor, self.params.b_roll)
        if key not in self._rigs:
            with quiet_drake(self.load_log):
                self._rigs[key] = build_contact_rig(self.floating_path, self.params, s,
                                                    self.load_log)
        return self._rigs[key]

    def closed_loop_plant(self, q0: np.ndarray, qd0: np.ndarray, *, dt: float | None = None,
                          **overrides) -> DrakePlant:
        """The contact rig (default settings; ``dt`` and ``overrides`` as in :meth:`simulate`)
        at paper (q0, qd0), t = 0, for a closed loop (:class:`DrakePlant`)."""
        return DrakePlant(self, q0, qd0, self._settings_for(dt, overrides))

    def _settings_for(self, dt, overrides: dict) -> ContactSettings:
        known = {f.name for f in dataclasses.fields(ContactSettings)} - {"dt"}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ParameterError(f"{unknown[0]}: not a Drake contact setting; known: "
                                 f"dt, {', '.join(sorted(known))}")
        return dataclasses.replace(ContactSettings(), **overrides,
                                   **({} if dt is None else {"dt": dt}))

    def set_state(self, rig: ContactRig, q: np.ndarray, qd: np.ndarray) -> None:
        """Write paper (q, qd) into the contact plant, the centre at the START_HEIGHT rule.

        "static": z0 = R - M_tot g_n / k with g_n = -g_W[2] of the plant's current gravity field
        (params.g by default; g cos(alpha) on a slope of angle alpha), the depth at which the
        contact spring carries the weight's component along the ground normal."""
        f = conventions.paper_to_floating(q, qd, self.params.R)
        p, c = rig.plant, rig.plant_context
        W_p = f["W_p"].copy()
        if rig.settings.start == "static":
            g_n = -float(p.gravity_field().gravity_vector()[2])
            W_p[2] -= self.params.total_mass * g_n / rig.settings.combined_stiffness
        p.SetFreeBodyPose(c, rig.shell, RigidTransform(RotationMatrix(f["W_R_B"]), W_p))
        p.SetFreeBodySpatialVelocity(c, rig.shell, SpatialVelocity(f["W_omega"], f["W_v"]))
        for j, a, ad in zip(rig.joints, f["alpha"], f["alpha_d"]):
            j.set_angle(c, float(a))
            j.set_angular_rate(c, float(ad))

    def simulate(self, initial, t_end=None, *, tau=None, dt: float | None = None,
                 n_samples: int = 501, locked: bool = False, gravity=None, **overrides):
        """Compliant point-contact rolling on a ground half-space; a Trajectory (source "drake").

        The initial state is the paper's (q0, qd0) through the free body, the centre at the
        static penetration below R (module docstring). Motors apply the torques (constant, or a
        callable (t, q, qd) evaluated at the start of every step); damping as in the docstring.
        ``dt`` and ``overrides`` (any :class:`ContactSettings` field: approximation,
        point_stiffness, hunt_crossley_dissipation, relaxation_time, friction,
        stiction_tolerance, start) replace the defaults for this run. Energy is Drake's kinetic
        + gravitational potential energy; applied work is tau . (a(t) - a(0)) for constant
        torques and sum_n tau_n . (a_n+1 - a_n) over the steps for callables (the exact work of
        the discrete scheme). Normal and tangential force: the shell-ground contact force on the
        robot (Drake's contact results at the sample's state), the normal one along world +z.

        ``locked=True``: the pendulum angles are held at a(0) by ``Joint.Lock(context)`` on the
        four pendulum joints (module docstring), the robot one rigid body; qd0[5:] must be 0 and
        tau zero (None, zeros; a callable or a scenario's nonzero torques are refused with
        ParameterError); the joints are unlocked after the run. ``gravity``: the world gravity
        g_W (3,) in length / s^2 with g_W[2] < 0, None for (0, 0, -params.g); written into the
        plant's gravity field for this run only; the energy's potential is then
        U = -sum_b m_b g_W . p_b (Drake's, zero at the origin) and the static start depth uses
        -g_W[2]. ``settings["lock"]`` and ``settings["gravity"]`` record both.
        """
        name, q0, qd0, tau, t_end = resolve_run(initial, t_end, tau, self.params)
        g_W = gravity_vector(gravity, self.params.g)
        locked = lock_requested(locked, qd0, tau)
        s = self._settings_for(dt, overrides)
        ts, steps, h = base.sample_grid(t_end, n_samples, s.dt)
        rig = self.contact_rig(dataclasses.replace(s, dt=h))
        log: list[str] = []
        try:
            with quiet_drake(log):
                out = self._run(rig, name, q0, qd0, tau, ts, steps, locked, g_W)
        finally:  # later runs (and other callers of the cached rig) see the default plant
            c = rig.plant_context
            for j in rig.joints:
                j.Unlock(c)
            rig.plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -self.params.g])
        out.meta["drake_log"] = log
        return out

    def _reset(self, rig: ContactRig, q0, qd0, locked: bool = False, g_W=None):
        """Default context, then gravity g_W (None: unchanged), the state, and the locks."""
        sim = rig.simulator
        ctx = sim.get_mutable_context()
        ctx.SetTime(0.0)
        rig.diagram.SetDefaultContext(ctx)  # also resets every joint's is_locked parameter
        if g_W is not None:
            rig.plant.mutable_gravity_field().set_gravity_vector(g_W)
        self.set_state(rig, q0, qd0)
        if locked:
            for j in rig.joints:
                j.Lock(rig.plant_context)
        sim.Initialize()
        sim.ResetStatistics()
        return sim, rig.plant.get_actuation_input_port()

    def _run(self, rig: ContactRig, name, q0, qd0, tau, ts, steps, locked=False, g_W=None):
        sim, actuation = self._reset(rig, q0, qd0, locked, g_W)
        g_used = np.array(rig.plant.gravity_field().gravity_vector(), dtype=float)
        tau_fn, tau_const = base.tau_function(tau)
        if tau_fn is None:
            actuation.FixValue(rig.plant_context, tau_const)
        h = rig.settings.dt
        N = len(ts)
        Q, QD, tangential = np.zeros((N, 9)), np.zeros((N, 9)), np.zeros((N, 2))
        energy, work, resid, normal, height = (np.zeros(N) for _ in range(5))
        W, n = 0.0, 0
        start = time.perf_counter()
        for k in range(N):
            q, qd, W_w, z = self._sample(rig, ts[k], Q[k - 1] if k else None)
            Q[k], QD[k], height[k] = q, qd, z
            p, c = rig.plant, rig.plant_context
            energy[k] = p.CalcKineticEnergy(c) + p.CalcPotentialEnergy(c)
            work[k] = W if tau_fn is not None else float(tau_const @ (q[5:] - q0[5:]))
            resid[k] = float(np.hypot(qd[3] - self.params.R * W_w[1],
                                      qd[4] + self.params.R * W_w[0]))
            normal[k], tangential[k] = self.contact_force(rig)
            if k == N - 1:
                break
            try:
                if tau_fn is None:  # to just after step n's update: no rounding of event times
                    n += steps
                    sim.AdvanceTo((n - 0.5) * h)
                else:
                    for _ in range(steps):
                        W += self._callable_step(rig, tau_fn, actuation, n, h)
                        n += 1
            except RuntimeError as exc:
                raise solver_failure(rig, exc) from None
            if not np.all(np.isfinite(rig.plant.GetPositions(rig.plant_context))):
                raise CrossvalError(f"drake: state became non-finite at t = {n * h:.6g} s")
        wall = time.perf_counter() - start
        return Trajectory(
            source=NAME, scenario=name, t=ts, q=Q, qd=QD, energy=energy, work=work,
            constraint_residual=resid, normal_force=normal, height=height,
            tangential_force=tangential,
            settings={**settings_dict(rig.settings), "b_motor": self.params.b_motor,
                      "b_roll": self.params.b_roll, "gravity": g_used.tolist(),
                      "lock": LOCK_MECHANISM if locked else NO_LOCK},
            meta={**self.versions(), "wall_time_s": wall,
                  "steps": int(sim.get_num_discrete_updates())})

    def _sample(self, rig: ContactRig, t: float, prev: np.ndarray | None):
        """Paper (q, qd), W_omega and the centre height of the current contact state."""
        p, c = rig.plant, rig.plant_context
        X = p.EvalBodyPoseInWorld(c, rig.shell)
        V = p.EvalBodySpatialVelocityInWorld(c, rig.shell)
        W_R_B = X.rotation().matrix()
        W_w = np.array(V.rotational())
        q, qd = conventions.floating_to_paper(X.translation(), W_R_B, V.translational(), W_R_B.T @ W_w,
                                              [j.get_angle(c) for j in rig.joints],
                                              [j.get_angular_rate(c) for j in rig.joints],
                                              where=f"drake t = {t:.6g} s")
        if prev is not None:
            q[:3] = conventions.unwrap_to(q[:3], prev[:3])
        return q, qd, W_w, float(X.translation()[2])

    def _callable_step(self, rig: ContactRig, tau_fn, actuation, n: int, h: float) -> float:
        """One step with tau_fn evaluated at the step's start; returns tau_n . (a_n+1 - a_n)."""
        c = rig.plant_context
        q, qd, _, _ = self._sample(rig, n * h, None)
        tq = base.as_vector(tau_fn(n * h, q, qd), 4, "tau(t, q, qd)")
        actuation.FixValue(c, tq)
        rig.simulator.AdvanceTo((n + 0.5) * h)
        a1 = np.array([j.get_angle(c) for j in rig.joints])
        return float(tq @ (a1 - q[5:]))

    def contact_force(self, rig: ContactRig) -> tuple[float, np.ndarray]:
        """(normal, (fx, fy)): the ground's force on the shell summed over its contacts."""
        p, c = rig.plant, rig.plant_context
        try:  # the results are the step's solution from this state (unsampled output ports)
            results = p.get_contact_results_output_port().Eval(c)
        except RuntimeError as exc:
            raise solver_failure(rig, exc) from None
        f = np.zeros(3)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            sign = 1.0 if info.bodyB_index() == rig.shell.index() else -1.0
            f += sign * np.asarray(info.contact_force())
        return float(f[2]), f[:2].copy()


class DrakePlant(PlantBase):
    """The default contact rig (:class:`ContactSettings`: discrete step dt, the centre at the
    static start depth) advanced by ``Simulator.AdvanceTo`` with the actuation port fixed at tau
    (a closed loop's plant; see :class:`~crossval.engines.base.PlantBase`). Damping as in
    :meth:`DrakeEngine.simulate` (built into the rig)."""

    name = NAME

    def __init__(self, eng: DrakeEngine, q0: np.ndarray, qd0: np.ndarray,
                 settings: ContactSettings | None = None):
        self.eng = eng
        self.rig = eng.contact_rig(settings)
        self.dt = float(self.rig.settings.dt)
        self._log: list[str] = []
        with quiet_drake(self._log):
            _, self._actuation = eng._reset(self.rig, base.as_vector(q0, 9, "q0"),
                                            base.as_vector(qd0, 9, "qd0"))
        self._n = 0

    def advance(self, tau, duration: float) -> None:
        rig = self.rig
        self._actuation.FixValue(rig.plant_context, base.as_vector(tau, 4, "tau"))
        self._n += self.steps_of(duration)
        try:
            with quiet_drake(self._log):  # to just after step n's update (no event rounding)
                rig.simulator.AdvanceTo((self._n - 0.5) * self.dt)
        except RuntimeError as exc:
            raise solver_failure(rig, exc) from None
        if not np.all(np.isfinite(rig.plant.GetPositions(rig.plant_context))):
            raise CrossvalError(f"drake: state became non-finite at t = {self._n * self.dt:.6g} s")

    def state(self) -> FloatingState:
        rig = self.rig
        p, c = rig.plant, rig.plant_context
        X = p.EvalBodyPoseInWorld(c, rig.shell)
        V = p.EvalBodySpatialVelocityInWorld(c, rig.shell)
        W_R_B = X.rotation().matrix()
        return FloatingState(self._n * self.dt, X.translation(), W_R_B, V.translational(),
                             W_R_B.T @ np.array(V.rotational()),
                             [j.get_angle(c) for j in rig.joints],
                             [j.get_angular_rate(c) for j in rig.joints])

    def settings(self) -> dict:
        return {**settings_dict(self.rig.settings), "b_motor": self.eng.params.b_motor,
                "b_roll": self.eng.params.b_roll}
