"""iDynTree (``idyntree.bindings.KinDynComputations``) through the oracle.

iDynTree reads the committed floating-base URDF (``models/urdf/four_pendulum_sphere.urdf``)
with its own ``ModelLoader`` (``loadReducedModelFromFile`` with the four pendulum joints); its
floating base is the root link, the shell. Its velocity is nu = [v (3), omega (3), s_dot (4)],
linear first, the joints at their DOF offsets in the loaded model, in the representation set by
``setFrameVelocityRepresentation``.

Measured (tests/test_conformance_libraries.py): each of iDynTree's three representations gives
the reference M when mapped with that representation's own T (crossval.conformance.maps):
``MIXED_REPRESENTATION`` (the default, measured) is [W_v, W_omega] ("mixed"),
``BODY_FIXED_REPRESENTATION`` is [B_v, B_omega] ("body"), ``INERTIAL_FIXED_REPRESENTATION`` is
[p_dot + p x W_omega, W_omega] ("inertial"). ``generalizedBiasForces`` and
``generalizedGravityForces`` are h and g on the left-hand side (M nu_dot + h = tau), so
bias = T^T (M Tdot qd + h) and G = T^T g with no sign change; the gravity vector is passed to
``setRobotState`` as (0, 0, -g).
The rolling constraint's rows come from ``getFrameFreeFloatingJacobian("shell", ...)``, in the
chosen representation (converted by crossval.conformance.maps.frame_twist_to_world): the contact
point's velocity v + omega x (0, 0, -R).
"""

from __future__ import annotations

import warnings

import numpy as np

from crossval.conformance import maps
from crossval.conformance.base import FloatingBaseAdapter
from crossval.foundations.params import PAPER, RobotParams
from crossval.models import model_path

JOINTS = [f"pendulum_{i}" for i in range(1, 5)]

#: crossval.conformance.maps representation -> iDynTree's FrameVelocityRepresentation constant
IDYNTREE_REPRESENTATIONS = {"mixed": "MIXED_REPRESENTATION",
                            "body": "BODY_FIXED_REPRESENTATION",
                            "inertial": "INERTIAL_FIXED_REPRESENTATION"}


def _import_bindings():
    """``idyntree.bindings``, imported with SWIG's import-time DeprecationWarnings ("builtin
    type SwigPyPacked has no __module__ attribute") ignored: raised as errors (``-W error``,
    pytest's ``filterwarnings = error``) inside the extension's initialisation they crash the
    interpreter (segmentation fault, idyntree 15.1.0 on Python 3.11)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", r"builtin type \w+ has no __module__ attribute",
                                DeprecationWarning)
        import idyntree.bindings as idt
    return idt


def version() -> str:
    from importlib.metadata import version as v
    return v("idyntree")


class IDynTreeImplementation(FloatingBaseAdapter):
    """The robot of the committed floating-base URDF in iDynTree's KinDynComputations."""

    name = "iDynTree"

    def __init__(self, representation: str = "mixed", params: RobotParams = PAPER, *,
                 urdf=None, mapped_as: str | None = None, tdot: bool = True):
        idt = _import_bindings()
        self.idt = idt
        self.representation = representation
        super().__init__(params, mapped_as=mapped_as, tdot=tdot)
        path = str(urdf or model_path("urdf", params))
        # the loader owns the model that loader.model() refers to: keep it alive
        self.loader = idt.ModelLoader()
        if not self.loader.loadReducedModelFromFile(path, JOINTS):
            raise RuntimeError(f"iDynTree could not load {path}")
        self.model = self.loader.model()
        self.kd = idt.KinDynComputations()
        if not self.kd.loadRobotModel(self.model):
            raise RuntimeError("iDynTree KinDynComputations.loadRobotModel failed")
        self.kd.setFrameVelocityRepresentation(getattr(idt, IDYNTREE_REPRESENTATIONS[representation]))
        # library joint order -> pendulum index: s_lib[dof[i]] = alpha[i]
        self.dof = np.array([self.model.getJoint(self.model.getJointIndex(j)).getDOFsOffset()
                             for j in JOINTS])
        self.n = 6 + self.model.getNrOfDOFs()
        self.P = np.zeros((self.n, 10))  # nu_lib = P nu (pendulums in the model's order)
        self.P[:6, :6] = np.eye(6)
        self.P[6 + self.dof, 6 + np.arange(4)] = 1.0

    def base_link(self) -> str:
        return self.kd.getFloatingBase()

    def total_mass(self) -> float:
        return float(self.model.getTotalMass())

    def _set_state(self, H, alpha, nu):
        nu_lib = self.P @ (np.zeros(10) if nu is None else nu)
        s = np.zeros(self.n - 6)
        s[self.dof] = alpha
        gravity = np.array([0.0, 0.0, -self.params.g])
        if not self.kd.setRobotState(H, s, nu_lib[:6], nu_lib[6:], gravity):
            raise RuntimeError("iDynTree setRobotState failed")

    def _generalized(self, method) -> np.ndarray:
        ft = self.idt.FreeFloatingGeneralizedTorques(self.model)
        if not method(ft):
            raise RuntimeError(f"iDynTree {method.__name__} failed")
        return self.P.T @ np.concatenate([ft.baseWrench().toNumPy(), ft.jointTorques().toNumPy()])

    def library_terms(self, H, alpha, nu):
        self._set_state(H, alpha, nu)
        M = self.idt.MatrixDynSize(self.n, self.n)
        if not self.kd.getFreeFloatingMassMatrix(M):
            raise RuntimeError("iDynTree getFreeFloatingMassMatrix failed")
        M_lib = self.P.T @ M.toNumPy() @ self.P
        g = self._generalized(self.kd.generalizedGravityForces)
        h = None if nu is None else self._generalized(self.kd.generalizedBiasForces)
        return M_lib, h, g

    def library_contact_rows(self, H, alpha):
        self._set_state(H, alpha, None)
        J = self.idt.MatrixDynSize(6, self.n)
        if not self.kd.getFrameFreeFloatingJacobian("shell", J):
            raise RuntimeError("iDynTree getFrameFreeFloatingJacobian failed")
        J = J.toNumPy() @ self.P  # (6, 10), iDynTree's representation, our velocity order
        return maps.contact_rows(*maps.frame_twist_to_world(self.representation, H, J),
                                 self.params.R)

    def library_energy(self, H, alpha, nu):
        M_lib = self.library_terms(H, alpha, None)[0]
        com = self.kd.getCenterOfMassPosition().toNumPy()
        return 0.5 * nu @ M_lib @ nu + self.total_mass() * self.params.g * com[2]
