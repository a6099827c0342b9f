"""DART (``dartpy``) through the oracle.

DART reads the committed floating-base URDF (``models/urdf/four_pendulum_sphere.urdf``) with
its own ``dartpy.utils.DartLoader``; the shell becomes the child of a ``FreeJoint``
("rootJoint"), followed by the four ``RevoluteJoint`` pendulums. The FreeJoint's positions are
[rotation vector (3), W_p (3)] (``FreeJoint.convertToPositions`` of W_H_B) and its velocities,
measured, are [W_omega (3), W_v (3)]: angular first, both in the world frame (the shell's
``getAngularVelocity()`` and ``getLinearVelocity()`` return exactly the velocities set).

Measured (tests/test_conformance_libraries.py): with the angular and linear blocks swapped
into [v, omega] order, DART's M equals the reference when mapped with the mixed T
([W_v, W_omega], crossval.conformance.maps "mixed") and misses by 17 % or more with the free-joint map
([W_v, B_omega], MuJoCo's) or the body-fixed one. ``getCoriolisAndGravityForces`` and
``getGravityForces`` are h and g on the left-hand side (M ddq + C + g = tau), so
bias = T^T (M Tdot qd + h) and G = T^T g with no sign change; the skeleton's gravity is set to
(0, 0, -g). The rolling constraint's rows come from ``Skeleton.getWorldJacobian`` of the shell
([omega; v] of its centre, world frame): the contact point's velocity v + omega x (0, 0, -R).

``simulate(scenario, t, dt=1e-4)``: a ``dartpy.simulation.World`` at time step dt with the
skeleton and a ground box (top face z = 0), Coulomb friction coefficient 10 set on the box and
on the shell's collision sphere (DART's default contact: rigid, solved as an LCP), gravity
(0, 0, -g), the scenario's constant torques set as the pendulum joints' forces before every
step; the centre starts at height R (rigid contact: no static penetration). The state is read
back from the shell's world transform and world velocities (``floating_to_paper``). Measured:
every scenario within the contact tier (1e-3) over 0.5 s, the error first order in dt.
"""

from __future__ import annotations

import numpy as np

from crossval.conformance import maps
from crossval.conformance.base import FloatingBaseAdapter
from crossval.errors import ParameterError
from crossval.foundations import conventions as cv
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.scenarios import get_scenario
from crossval.models import model_path

#: Coulomb friction coefficient on the shell and the ground (the suite's engines use 10 too)
FRICTION = 10.0

JOINTS = [f"pendulum_{i}" for i in range(1, 5)]


def version() -> str:
    from importlib.metadata import version as v
    return v("dartpy")


class DartImplementation(FloatingBaseAdapter):
    """The robot of the committed floating-base URDF as a DART skeleton."""

    name = "DART"
    representation = "mixed"

    def __init__(self, params: RobotParams = PAPER, *, representation: str = "mixed", urdf=None,
                 mapped_as: str | None = None, tdot: bool = True):
        """``representation``: DART's FreeJoint has one, [W_omega, W_v] ("mixed" once the
        blocks are swapped); any other is a ParameterError."""
        if representation != self.representation:
            raise ParameterError(f"DART: representation {representation!r}: its FreeJoint's "
                                 f"velocity is {self.representation!r} only")
        import dartpy

        self.dart = dartpy
        super().__init__(params, mapped_as=mapped_as, tdot=tdot)
        path = str((urdf or model_path("urdf", params)).resolve())
        self.skel = dartpy.utils.DartLoader().parseSkeleton(path)
        if self.skel is None:
            raise RuntimeError(f"DART could not load {path}")
        self.skel.setGravity(np.array([0.0, 0.0, -params.g]))
        root = self.skel.getRootJoint()
        if root.getType() != "FreeJoint":
            raise RuntimeError(f"DART's root joint is a {root.getType()}, not a FreeJoint")
        # DART's generalized index of each of our velocity components [v, omega, alpha_d]
        idx = [3, 4, 5, 0, 1, 2] + [self.skel.getJoint(j).getIndexInSkeleton(0) for j in JOINTS]
        self.P = np.zeros((self.skel.getNumDofs(), 10))  # v_dart = P nu
        self.P[idx, np.arange(10)] = 1.0

    def root_joint_type(self) -> str:
        return self.skel.getRootJoint().getType()

    def total_mass(self) -> float:
        return float(self.skel.getMass())

    def _set_state(self, H, alpha, nu):
        pos = self.P @ np.concatenate([np.zeros(6), alpha])
        pos[:6] = self.dart.dynamics.FreeJoint.convertToPositions(self.dart.math.Isometry3(H))
        self.skel.setPositions(pos)
        self.skel.setVelocities(self.P @ (np.zeros(10) if nu is None else nu))

    def library_terms(self, H, alpha, nu):
        self._set_state(H, alpha, nu)
        M = self.P.T @ self.skel.getMassMatrix() @ self.P
        g = self.P.T @ self.skel.getGravityForces()
        h = None if nu is None else self.P.T @ self.skel.getCoriolisAndGravityForces()
        return M, h, g

    def library_contact_rows(self, H, alpha):
        self._set_state(H, alpha, None)
        # Skeleton.getWorldJacobian(node): [omega; v] of the shell's origin (the centre), world
        # frame, over all of DART's velocities
        J = np.asarray(self.skel.getWorldJacobian(self.skel.getBodyNode("shell"))) @ self.P
        n = self.skel.getNumDofs()
        if J.shape != (6, 10) or n != 10:
            raise RuntimeError(f"DART's shell Jacobian is {J.shape} over {n} velocities")
        return maps.contact_rows(J[3:6], J[0:3], self.params.R)

    def library_energy(self, H, alpha, nu):
        self._set_state(H, alpha, nu)
        return self.skel.computeKineticEnergy() + self.skel.computePotentialEnergy()

    def _world(self, dt: float):
        """A World with this skeleton and a ground box (top face z = 0), friction FRICTION on
        both, time step dt (s); DART's default contact (LCP, rigid)."""
        d = self.dart
        world = d.simulation.World()
        world.setGravity(np.array([0.0, 0.0, -self.params.g]))
        world.setTimeStep(dt)
        world.addSkeleton(self.skel)
        ground = d.dynamics.Skeleton("ground")
        joint, body = ground.createWeldJointAndBodyNodePair()
        tf = d.math.Isometry3()
        tf.set_translation(np.array([0.0, 0.0, -0.5]))
        joint.setTransformFromParentBodyNode(tf)
        node = body.createShapeNode(d.dynamics.BoxShape(np.array([1e3, 1e3, 1.0])))
        node.createCollisionAspect()
        node.createDynamicsAspect().setFrictionCoeff(FRICTION)
        world.addSkeleton(ground)
        shell = self.skel.getBodyNode("shell")
        for i in range(shell.getNumShapeNodes()):
            if shell.getShapeNode(i).hasDynamicsAspect():
                shell.getShapeNode(i).getDynamicsAspect().setFrictionCoeff(FRICTION)
        return world

    def _paper_state(self) -> np.ndarray:
        shell = self.skel.getBodyNode("shell")
        H = shell.getWorldTransform().matrix()
        q_lib, v_lib = self.skel.getPositions(), self.skel.getVelocities()
        q, qd = cv.floating_to_paper(H[:3, 3], H[:3, :3], shell.getLinearVelocity(),
                                     H[:3, :3].T @ shell.getAngularVelocity(),
                                     (self.P.T @ q_lib)[6:], (self.P.T @ v_lib)[6:])
        return np.concatenate([q, qd])

    def simulate(self, scenario: str, t, dt: float = 1e-4) -> np.ndarray:
        """(len(t), 18) paper [q, qd] at the times t (s, from 0) of a named scenario: the shell
        on the ground box from the scenario's start (centre at height R), the pendulum torques
        held, stepped at dt (s) by DART's World."""
        sc = get_scenario(scenario)
        q0, qd0 = np.array(sc.q0, dtype=float), np.array(sc.qd0, dtype=float)
        q0[3:5] *= self.params.R
        qd0[3:5] *= self.params.R
        world = self._world(dt)
        R = self.params.R
        self._set_state(maps.base_pose(q0, R), q0[5:], maps.velocity_map("mixed", q0, R) @ qd0)
        forces = self.P @ np.concatenate([np.zeros(6), sc.tau])
        out = []
        for tk in np.asarray(t, dtype=float):
            while world.getTime() < tk - 0.5 * dt:
                self.skel.setForces(forces)
                world.step()
            out.append(self._paper_state())
        return np.array(out)
