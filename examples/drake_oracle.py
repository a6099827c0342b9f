"""Worked example: Drake as *your* implementation of the four-pendulum robot, checked by the oracle.

Written the way a user would write it: pydrake's public API on the suite's published URDFs, plus
crossval's conventions module for the Euler-angle / quaternion / velocity-frame maps (that module
exists for exactly this) and the oracle itself. Nothing here uses crossval's own Drake adapter.

Two ways in, both shown:

* Python object: ``DrakeImplementation()`` has ``mass_matrix(q)``, ``bias(q, qd)``,
  ``gravity(q)``, ``energy(q, qd)``, ``constraint_matrix(q)`` and ``simulate(scenario, t)``;
  pass it to ``crossval.oracle.check`` (or ``pytest --crossval-impl=drake_oracle:DrakeImplementation``
  with ``examples/`` on the path).
* Files: ``python examples/drake_oracle.py --out DIR`` writes ``DIR/<scenario>.csv`` (the
  oracle's trajectory format) and ``DIR/matrices.json`` (its matrices format), then
  ``crossval check --trajectory DIR/double_half.csv --scenario double_half --tier contact`` and
  ``crossval check --matrices DIR/matrices.json`` check them.

The facts the mapping rests on (each is asserted in tests/test_drake_example.py):

1. Coordinate order. Drake numbers the paper-coordinate URDF's generalized coordinates in its own
   order, [x, y, phi, theta, psi, a1..a4] here (joint ``root_x`` first: it is nearest the world).
   The paper's order is q = [phi, theta, psi, x, y, a1..a4]. ``idx[k] =
   GetJointByName(PAPER_JOINTS[k]).position_start()`` is the Drake slot of paper coordinate k:
   on input ``x_drake[idx] = q``, on output ``M_paper = M_drake[idx][:, idx]``, ``b_paper =
   b_drake[idx]``.
2. Signs. Drake writes ``M vdot + C(q, v) v = tau_g(q) + tau``: ``CalcBiasTerm`` is C v, without
   gravity, and ``CalcGravityGeneralizedForces`` is tau_g, on the right-hand side. The paper
   writes ``M qdd + V + G = A^T lambda + F`` with G = dU/dq on the left, so
   ``G = -tau_g`` and ``bias = V + G = CalcBiasTerm - tau_g``.
3. Floating base (the contact model, floating URDF). The shell is a quaternion free body: Drake's
   positions are [qw, qx, qy, qz, x, y, z, a1..a4] (quaternion w first, then the shell origin = the
   sphere's centre in the world), its velocities [W_omega (3), W_v (3), a1_d..a4_d]: angular
   velocity AND the centre's translational velocity, both in the WORLD frame (not the body frame
   Pinocchio uses). ``crossval.foundations.conventions.floating_to_paper`` wants the BODY angular
   velocity, so ``B_omega = W_R_B^T W_omega``.
4. Torques. The scenarios' ``tau`` are generalized torques on a1..a4 (the motors between shell and
   bob; the reaction acts on the shell). A Drake ``JointActuator`` on each revolute pendulum joint
   applies exactly that generalized force.
5. Compliant contact starts at its static penetration. Drake's point contact pushes with
   f = k_eff * delta (+ dissipation, zero when delta does not change), k_eff = k1 k2 / (k1 + k2)
   for the two geometries' ``point_stiffness`` (here both k: k_eff = k / 2). The paper's model
   keeps the centre at height R, so its contact force at t = 0 is whatever N(0) the initial
   state needs; the compliant model produces that force without any vertical motion only if the
   shell starts pressed in by delta0 = N(0) / k_eff: z0 = R - delta0 (start="initial_load", the
   default). N(0) is the exact model's normal force at the initial state: the ``normal_force``
   column of the export's trajectories/<scenario>.csv at t = 0, or, as here,
   ``crossval.lagrangian.contact_normal_force(q0, qd0, accelerations(q0, qd0, tau))``; it is
   13.56 for double_half, less than the weight (M + 4 m) g = 19.62 because the bobs start to
   fall. start="weight" uses delta0 = (M + 4 m) g / k_eff (the penetration at rest), "touching"
   z0 = R. Measured on double_half (SAP, dt 1e-4, 2-core Xeon; tests/test_drake_example.py
   asserts the first two): with "initial_load" the penetration holds (2.711e-6, 2.711e-6,
   2.710e-6 R at t = 0, 0.01, 0.02 s at k = 1e7 N/m), with "touching" it rings up
   (0, 2.64e-6, 2.709e-6), with "weight" it sinks (3.924e-6, 2.742e-6, 2.711e-6). The oracle's
   error is dominated by the first-order time stepping (6.6e-5 at 0.1 s, 2.8e-4 at 0.5 s,
   2.0e-3 at 2 s, whatever the start); the start height changes it only in the first ~0.2 s
   (at 0.01 s: 3.2e-6 touching, 6.6e-6 initial_load, 8.2e-6 weight; at Drake's default
   k = 1e6 N/m, 0.1 s: 3.1e-5, 6.7e-5, 8.3e-5) and by < 2 % from 0.5 s on. Starting where
   the exact model's force already holds is the consistent initial state (force, penetration
   and vertical acceleration all match at t = 0); it does not buy accuracy at this dt.

Contact settings (all Drake defaults that matter, changed here, and why): a discrete plant with
``time_step`` DT = 1e-4 s (Drake's stepping is first order: the error is about proportional to dt),
the SAP solver (``discrete_contact_approximation = "sap"``; TAMSI gives the same errors and is
deprecated in Drake 1.51), point contact (``contact_model = "point"``: a sphere on a plane, the
force at the deepest point, as the paper's rolling constraint; hydroelastic needs a meshed
sphere), ``point_stiffness`` 1e7 N/m on both geometries, SAP ``relaxation_time`` 5e-5 s on both
(Drake's default 0.1 s is a heavy normal damping: the shell sinks to its rest depth over ~0.1 s),
Coulomb friction 10 on both (enough that the shell never slips; the URDF's collision carries no
friction, so the shell's proximity properties are replaced), a ground ``HalfSpace`` (the URDF has
none), gravity (0, 0, -g). Four ``JointActuator`` objects (the URDF has no transmissions).

Cost (2-core Xeon @ 2.00 GHz, shared with other jobs): SAP at dt 1e-4 took 4.5-8 s of wall time
per simulated second (double_half, 2 s: 9-17 s), TAMSI 1.0 s (2 s: 1.6-2.0 s); the errors of the
two agree to 2 digits.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.geometry import AddContactMaterial, HalfSpace, ProximityProperties, RoleAssign
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from crossval.foundations.conventions import (
    floating_to_paper,
    paper_to_floating,
    quat_wxyz_to_matrix,
    unwrap_to,
)
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.scenarios import get_scenario

REPO = Path(__file__).resolve().parent.parent
URDF_DIR = REPO / "models" / "urdf"

#: The paper's coordinates, in its order, and the URDF joint that carries each.
PAPER_COORDINATES = ("phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4")
PENDULUM_JOINTS = ("pendulum_1", "pendulum_2", "pendulum_3", "pendulum_4")
PAPER_JOINTS = ("root_phi", "root_theta", "root_psi", "root_x", "root_y") + PENDULUM_JOINTS

#: Planted mistakes (for the tests): each is a typical slip when wrapping Drake.
MISTAKES = (None, "joint_order", "tau_g_as_G", "no_gravity_in_bias", "swap_pendulums_3_4",
            "flip_x")

DT = 1e-4                 #: s, discrete time step
START_HEIGHTS = ("initial_load", "weight", "touching")
POINT_STIFFNESS = 1e7     #: N/m per geometry (ground and shell: k_eff = k / 2 in series)
RELAXATION_TIME = 5e-5    #: s per geometry (SAP's normal dissipation)
FRICTION = 10.0           #: Coulomb coefficient, static = dynamic, on both geometries
APPROXIMATION = "sap"
SAMPLE_DT = 0.01          #: the oracle's grid: t_k = k / 100 s


def urdf_path(params: RobotParams, coords: str) -> Path:
    """The committed URDF of a preset: ``coords`` "paper_coords" (the robot hung from the world by
    the paper's nine coordinates) or "floating" (a free shell, for contact)."""
    stem = "four_pendulum_sphere" + ("" if params.name == "paper" else f"_{params.name}")
    return URDF_DIR / f"{stem}{'_paper_coords' if coords == 'paper_coords' else ''}.urdf"


def static_penetration(params: RobotParams = PAPER, point_stiffness: float = POINT_STIFFNESS
                       ) -> float:
    """delta0 = (M + 4 m) g / k_eff, k_eff = k / 2 (two geometries of stiffness k in series)."""
    k_eff = point_stiffness * point_stiffness / (point_stiffness + point_stiffness)
    return (params.M + 4 * params.m) * params.g / k_eff


def initial_normal_force(q0, qd0, tau, params: RobotParams = PAPER) -> float:
    """N(0): the exact model's ground normal force at the initial state (force units)."""
    from crossval import lagrangian

    qdd = lagrangian.accelerations(q0, qd0, tau, params)
    return lagrangian.contact_normal_force(q0, qd0, qdd, params)


def _add_models(plant, path: Path) -> None:
    # Drake warns that the URDF's `world` link has an <inertial> (ignored); harmless.
    Parser(plant).AddModels(str(path))


class DrakeImplementation:
    """The robot on Drake's MultibodyPlant, in the paper's coordinates.

    Args:
        params: robot parameters; picks the committed URDFs of that preset ("paper" or
            "prototype") and sets gravity to (0, 0, -params.g).
        mistake: None (correct) or one of :data:`MISTAKES`, planted in the paper-coordinate
            model (mass_matrix, bias, gravity, energy, constraint_matrix; not simulate).
        dt: the contact plant's time step (s).
        point_stiffness: per-geometry point-contact stiffness (N/m).
        start: simulate's start height (:data:`START_HEIGHTS`): "initial_load" (centre at
            R - N(0) / k_eff), "weight" (R - (M + 4 m) g / k_eff) or "touching" (R).
        approximation: Drake's discrete contact solver ("sap"; "tamsi" is 4x faster here and
            deprecated in Drake 1.51).
    """

    def __init__(self, params: RobotParams = PAPER, *, mistake: str | None = None,
                 dt: float = DT, point_stiffness: float = POINT_STIFFNESS,
                 start: str = "initial_load", approximation: str = APPROXIMATION):
        if mistake not in MISTAKES:
            raise ValueError(f"mistake: {mistake!r} is not one of {MISTAKES}")
        if start not in START_HEIGHTS:
            raise ValueError(f"start: {start!r} is not one of {START_HEIGHTS}")
        self.params, self.mistake, self.dt = params, mistake, dt
        self.point_stiffness, self.start, self.approximation = point_stiffness, start, approximation
        self.name = "drake example" + (f" (mistake {mistake})" if mistake else "")
        # -- the paper-coordinate model: a continuous plant, no contact -------------------------
        self.plant = MultibodyPlant(0.0)
        _add_models(self.plant, urdf_path(params, "paper_coords"))
        self.plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -params.g])
        self.plant.Finalize()
        self.context = self.plant.CreateDefaultContext()
        self.shell = self.plant.GetBodyByName("shell")
        # idx[k]: Drake's slot of paper coordinate k ([2, 3, 4, 0, 1, 5, 6, 7, 8] here)
        self.idx = np.array([self.plant.GetJointByName(n).position_start() for n in PAPER_JOINTS])
        self.sign = np.ones(9)
        if mistake == "joint_order":          # Drake's vector taken as if in paper order
            self.idx = np.arange(9)
        elif mistake == "swap_pendulums_3_4":  # pendulum joints 3 and 4 looked up swapped
            self.idx[[7, 8]] = self.idx[[8, 7]]
        elif mistake == "flip_x":             # x measured along -x (on input and output)
            self.sign[3] = -1.0
        self._rig = None

    # -- the paper-coordinate model -----------------------------------------------------------
    def _set(self, q, qd=None) -> None:
        x = np.zeros(9)
        x[self.idx] = self.sign * np.asarray(q, dtype=float)
        self.plant.SetPositions(self.context, x)
        v = np.zeros(9)
        if qd is not None:
            v[self.idx] = self.sign * np.asarray(qd, dtype=float)
        self.plant.SetVelocities(self.context, v)

    def _out(self, vec):
        return self.sign * np.asarray(vec)[self.idx]

    def mass_matrix(self, q):
        """M(q), (9, 9), paper order."""
        self._set(q)
        M = self.plant.CalcMassMatrix(self.context)
        return np.outer(self.sign, self.sign) * M[np.ix_(self.idx, self.idx)]

    def gravity(self, q):
        """G = dU/dq = -tau_g, (9,)."""
        self._set(q)
        tau_g = self.plant.CalcGravityGeneralizedForces(self.context)
        return self._out(tau_g if self.mistake == "tau_g_as_G" else -tau_g)

    def bias(self, q, qd):
        """V + G = CalcBiasTerm - tau_g, (9,)."""
        self._set(q, qd)
        Cv = self.plant.CalcBiasTerm(self.context)
        tau_g = self.plant.CalcGravityGeneralizedForces(self.context)
        if self.mistake == "no_gravity_in_bias":
            return self._out(Cv)
        if self.mistake == "tau_g_as_G":
            return self._out(Cv + tau_g)
        return self._out(Cv - tau_g)

    def energy(self, q, qd):
        """Kinetic + potential energy (Drake's zero of potential: the world origin)."""
        self._set(q, qd)
        return float(self.plant.CalcKineticEnergy(self.context)
                     + self.plant.CalcPotentialEnergy(self.context))

    def constraint_matrix(self, q):
        """A (2, 9): the x, y rows of the velocity of the shell's material point touching the
        ground (no slip: A qd = 0), from Drake's translational Jacobian."""
        self._set(q)
        W_R_B = self.plant.EvalBodyPoseInWorld(self.context, self.shell).rotation().matrix()
        B_p_contact = W_R_B.T @ np.array([0.0, 0.0, -self.params.R])
        J = self.plant.CalcJacobianTranslationalVelocity(
            self.context, JacobianWrtVariable.kV, self.shell.body_frame(), B_p_contact,
            self.plant.world_frame(), self.plant.world_frame())
        return J[:2][:, self.idx] * self.sign

    # -- compliant contact --------------------------------------------------------------------
    def _contact_properties(self) -> ProximityProperties:
        props = ProximityProperties()
        AddContactMaterial(dissipation=0.0, point_stiffness=self.point_stiffness,
                           friction=CoulombFriction(FRICTION, FRICTION), properties=props)
        props.AddProperty("material", "relaxation_time", RELAXATION_TIME)
        return props

    def _build_rig(self):
        builder = DiagramBuilder()
        config = MultibodyPlantConfig(time_step=self.dt, discrete_contact_approximation=self.approximation,
                                      contact_model="point")
        plant, scene_graph = AddMultibodyPlant(config, builder)
        _add_models(plant, urdf_path(self.params, "floating"))
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -self.params.g])
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(),
                                        "ground", self._contact_properties())
        shell = plant.GetBodyByName("shell")
        for gid in plant.GetCollisionGeometriesForBody(shell):   # the URDF sets no friction
            scene_graph.AssignRole(plant.get_source_id(), gid, self._contact_properties(),
                                   RoleAssign.kReplace)
        joints = [plant.GetJointByName(n) for n in PENDULUM_JOINTS]
        for j in joints:
            plant.AddJointActuator(f"{j.name()}_motor", j)
        plant.Finalize()
        diagram = builder.Build()
        sim = Simulator(diagram)
        return {"plant": plant, "diagram": diagram, "simulator": sim, "shell": shell,
                "joints": joints, "q_start": shell.floating_positions_start(),
                "v_start": shell.floating_velocities_start_in_v()}

    def rig(self):
        if self._rig is None:
            self._rig = self._build_rig()
        return self._rig

    def start_penetration(self, q0, qd0, tau) -> float:
        """delta0 (R units) of the start-height rule (module docstring, fact 5)."""
        k_eff = self.point_stiffness / 2.0
        if self.start == "initial_load":
            return initial_normal_force(q0, qd0, tau, self.params) / k_eff
        if self.start == "weight":
            return static_penetration(self.params, self.point_stiffness)
        return 0.0

    def set_initial_state(self, q0, qd0, tau=(0.0, 0.0, 0.0, 0.0)) -> None:
        """Paper (q0, qd0) -> Drake's free-body state, the centre at the start height."""
        r = self.rig()
        plant, sim = r["plant"], r["simulator"]
        context = sim.get_mutable_context()
        context.SetTime(0.0)
        r["diagram"].SetDefaultContext(context)
        pc = plant.GetMyMutableContextFromRoot(context)
        f = paper_to_floating(q0, qd0, self.params.R)
        q = plant.GetPositions(pc)
        v = plant.GetVelocities(pc)
        i, k = r["q_start"], r["v_start"]
        W_p = f["W_p"].copy()
        W_p[2] -= self.start_penetration(q0, qd0, tau)
        q[i:i + 4], q[i + 4:i + 7] = f["quat_wxyz"], W_p              # [qw qx qy qz], W_p
        v[k:k + 3], v[k + 3:k + 6] = f["W_omega"], f["W_v"]           # world-frame both
        for j, a, ad in zip(r["joints"], f["alpha"], f["alpha_d"]):
            q[j.position_start()], v[j.velocity_start()] = a, ad
        plant.SetPositions(pc, q)
        plant.SetVelocities(pc, v)

    def read_state(self, where: str = "") -> tuple[np.ndarray, np.ndarray, float]:
        """Drake's free-body state -> paper (q, qd), and the centre's height z."""
        r = self.rig()
        plant = r["plant"]
        pc = plant.GetMyContextFromRoot(r["simulator"].get_context())
        q, v = plant.GetPositions(pc), plant.GetVelocities(pc)
        i, k = r["q_start"], r["v_start"]
        W_R_B = quat_wxyz_to_matrix(q[i:i + 4])
        W_p, W_omega, W_v = q[i + 4:i + 7], v[k:k + 3], v[k + 3:k + 6]
        alpha = [q[j.position_start()] for j in r["joints"]]
        alpha_d = [v[j.velocity_start()] for j in r["joints"]]
        qp, qdp = floating_to_paper(W_p, W_R_B, W_v, W_R_B.T @ W_omega, alpha, alpha_d,
                                    where=where)
        return qp, qdp, float(W_p[2])

    def simulate_state(self, q0, qd0, tau, t) -> dict:
        """Run the contact plant from (q0, qd0) with constant motor torques tau (4,), sampled at
        the times t (s, multiples of dt from 0). Returns {"q": (n, 9), "qd": (n, 9), "z": (n,),
        "wall_s": float}."""
        t = np.asarray(t, dtype=float)
        steps = np.rint(t / self.dt).astype(int)
        if np.any(np.abs(steps * self.dt - t) > 1e-9) or np.any(np.diff(steps) <= 0):
            raise ValueError(f"simulate: the sample times must be increasing multiples of dt = "
                             f"{self.dt:g} s")
        r = self.rig()
        sim, plant = r["simulator"], r["plant"]
        self.set_initial_state(q0, qd0, tau)
        pc = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
        plant.get_actuation_input_port().FixValue(pc, np.asarray(tau, dtype=float))
        sim.Initialize()
        Q, QD, Z = np.zeros((len(t), 9)), np.zeros((len(t), 9)), np.zeros(len(t))
        wall = time.perf_counter()
        for n, s in enumerate(steps):
            # the discrete updates happen at m * dt; advancing to half a step past the last
            # one wanted (s - 1/2) dt keeps float rounding of event times out of the count
            if s > 0:
                sim.AdvanceTo((s - 0.5) * self.dt)
            Q[n], QD[n], Z[n] = self.read_state(where=f"t = {t[n]:.4g} s")
            if n:
                Q[n, :3] = unwrap_to(Q[n, :3], Q[n - 1, :3])  # Euler angles continuous in time
        return {"q": Q, "qd": QD, "z": Z, "wall_s": time.perf_counter() - wall}

    def simulate(self, scenario: str, t):
        """(len(t), 18): paper q and qd of the named scenario at the times t (s)."""
        sc = get_scenario(scenario)
        out = self.simulate_state(sc.q0, sc.qd0, sc.tau, t)
        return np.hstack([out["q"], out["qd"]])


# -- the file route ---------------------------------------------------------------------------
def oracle_grid(t_end: float) -> np.ndarray:
    """t_k = k / 100 s for k = 0 .. round(t_end / 0.01): the oracle's sample times."""
    return np.arange(int(round(t_end / SAMPLE_DT)) + 1) / 100.0


def write_trajectory_csv(path, scenario: str, t, Q, QD=None) -> Path:
    """The oracle's trajectory CSV: a units/scenario comment, the column names, one row per t."""
    path = Path(path)
    cols = ["t", *PAPER_COORDINATES] + ([f"{c}_d" for c in PAPER_COORDINATES] if QD is not None
                                        else [])
    lines = [f"# drake example; scenario={scenario}; units: rad, R, s", ",".join(cols)]
    data = np.column_stack([t, Q] + ([QD] if QD is not None else []))
    lines += [",".join(repr(float(v)) for v in row) for row in data]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def write_matrices_json(path, impl, configurations) -> Path:
    """The oracle's matrices JSON at the given [(name, q, qd)]: M, bias, gravity, energy and
    constraint_matrix of each."""
    out = []
    for name, q, qd in configurations:
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        out.append({"name": name, "q": q.tolist(), "qd": qd.tolist(),
                    "M": impl.mass_matrix(q).tolist(), "bias": impl.bias(q, qd).tolist(),
                    "gravity": impl.gravity(q).tolist(), "energy": impl.energy(q, qd),
                    "constraint_matrix": impl.constraint_matrix(q).tolist()})
    path = Path(path)
    path.write_text(json.dumps({"configurations": out}, indent=1) + "\n", encoding="utf-8")
    return path


def oracle_configurations(export_dir=None):
    """[(name, q, qd)]: from an export's oracle.json when given (the language-neutral route),
    else from crossval's reference configurations."""
    if export_dir is not None:
        doc = json.loads((Path(export_dir) / "oracle.json").read_text(encoding="utf-8"))
        return [(c["name"], c["q"], c["qd"]) for c in doc["configurations"]]
    from crossval.grading.reference import CONFIGURATIONS

    return [(c.name, c.q, c.qd) for c in CONFIGURATIONS]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="folder for <scenario>.csv and matrices.json")
    ap.add_argument("--scenarios", nargs="+", default=["double_half"])
    ap.add_argument("--t-end", type=float, default=None,
                    help="horizon (s; default: the scenario's whole horizon)")
    ap.add_argument("--export", default=None,
                    help="an oracle export folder: take the configurations from its oracle.json")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    impl = DrakeImplementation()
    p = write_matrices_json(out / "matrices.json", impl, oracle_configurations(args.export))
    print(f"wrote {p}")
    for name in args.scenarios:
        sc = get_scenario(name)
        t = oracle_grid(sc.t_end if args.t_end is None else args.t_end)
        res = impl.simulate_state(sc.q0, sc.qd0, sc.tau, t)
        p = write_trajectory_csv(out / f"{name}.csv", name, t, res["q"], res["qd"])
        print(f"wrote {p} ({len(t)} rows, {t[-1]:g} s simulated in {res['wall_s']:.1f} s; "
              f"centre height at t = 0: R - {impl.params.R - res['z'][0]:.3e})")
    print(f"check with: crossval check --matrices {out / 'matrices.json'}")
    for name in args.scenarios:
        # first-order compliant contact: graded at the `contact` tier (1e-3), not `exact`
        print(f"            crossval check --trajectory {out / (name + '.csv')} --scenario {name}"
              + (" --quick" if args.t_end is not None and args.t_end <= 0.5 else "")
              + " --tier contact")
    return 0


if __name__ == "__main__":
    sys.exit(main())
