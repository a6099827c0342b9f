"""A library for ``crossval conformance`` tests that needs no optional package: crossval's own
Pinocchio reference (``PinocchioEngine.fmodel``: the committed floating-base URDF on a
free-flyer root) read as an outside library would be, through
:class:`crossval.conformance.base.FloatingBaseAdapter`.

Pinocchio's free-flyer velocity is [B_v, B_omega], both in the shell's body frame (Pinocchio's
documentation: the spatial velocity of the joint in the LOCAL frame), the maps' "body".
``PinocchioAsLibrary(representation="body", tdot=False)`` plants the missing-Tdot mistake: the
bias mapped as T^T h without T^T M Tdot qd.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from crossval.conformance import maps
from crossval.conformance.base import FloatingBaseAdapter
from crossval.conformance.libraries import Library, Offer
from crossval.engines import get_engine
from crossval.foundations.params import PAPER, RobotParams


class PinocchioAsLibrary(FloatingBaseAdapter):
    """The free-flyer model of crossval's Pinocchio engine as a floating-base library."""

    name = "pinocchio-as-library"

    def __init__(self, representation: str = "body", params: RobotParams = PAPER, *,
                 mapped_as: str | None = None, tdot: bool = True):
        self.representation = representation
        super().__init__(params, mapped_as=mapped_as, tdot=tdot)
        self.engine = get_engine("pinocchio", params)
        self.model, self.data = self.engine.fmodel, self.engine.fdata
        # nu (ours: [v, omega, alpha_d]) -> Pinocchio's v: the base block, then the pendulums
        self.P = np.zeros((self.model.nv, 10))
        self.P[:6, :6] = np.eye(6)
        self.P[self.engine._pend_idx_v, 6 + np.arange(4)] = 1.0

    def _q(self, H, alpha) -> np.ndarray:
        q = pin.neutral(self.model)
        q[:3] = H[:3, 3]
        q[3:7] = pin.Quaternion(H[:3, :3]).coeffs()  # x, y, z, w
        q[self.engine._pend_idx_q] = alpha
        return q

    def library_terms(self, H, alpha, nu):
        q = self._q(H, alpha)
        M = pin.crba(self.model, self.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        g = pin.computeGeneralizedGravity(self.model, self.data, q)
        h = None if nu is None else pin.nonLinearEffects(self.model, self.data, q, self.P @ nu)
        P = self.P
        return P.T @ M @ P, None if h is None else P.T @ h, P.T @ g

    def library_contact_rows(self, H, alpha):
        q = self._q(H, alpha)
        frame = self.model.getFrameId("shell")
        J = pin.computeFrameJacobian(self.model, self.data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        J = np.asarray(J) @ self.P  # [p_dot; W_omega] of the shell's origin, our velocity order
        return maps.contact_rows(J[:3], J[3:6], self.params.R)

    def library_energy(self, H, alpha, nu):
        q, v = self._q(H, alpha), self.P @ nu
        return (pin.computeKineticEnergy(self.model, self.data, q, v)
                + pin.computePotentialEnergy(self.model, self.data, q))

    def closed_loop_plant(self, q0, qd0):
        return self.engine.closed_loop_plant(q0, qd0)


class PinocchioWithoutTdot(PinocchioAsLibrary):
    """The planted mistake: the bias mapped without T^T M_lib Tdot qd."""

    def __init__(self, representation: str = "body", **kw):
        super().__init__(representation, tdot=False, **kw)


class Raises(PinocchioAsLibrary):
    """An adapter whose library fails inside: its M raises."""

    def library_terms(self, H, alpha, nu):
        raise RuntimeError("planted failure inside the library")


#: The registry entries the tests put in place of crossval's: the planted mistake (its version
#: from the pin distribution), a distribution that is not installed, and one that raises.
FAKE = Library("pinocchio-without-tdot", "pin", "0", "tests.conformance_fakes",
               (Offer("PinocchioWithoutTdot", "body", "free-flyer LOCAL [B_v, B_omega]", True),),
               can=("matrices",))
MISSING = Library("no-such-library", "crossval-no-such-distribution", "1.2.3",
                  "tests.conformance_fakes", (Offer("PinocchioAsLibrary", "body", "LOCAL", True),))
RAISES = Library("raises-inside", "pin", "0", "tests.conformance_fakes",
                 (Offer("Raises", "body", "LOCAL", True),))
CLOSED_LOOP = Library("pinocchio-closed-loop", "pin", "0", "tests.conformance_fakes",
                      (Offer("PinocchioAsLibrary", "body", "LOCAL", True),),
                      can=("matrices", "closed_loop"))
