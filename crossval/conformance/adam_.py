"""adam-robotics (``adam.numpy.KinDynComputations``) through the oracle.

adam reads the committed floating-base URDF (``models/urdf/four_pendulum_sphere.urdf``) with its
own loader (urdfdom-py); the root link (the shell) is its floating base. Its velocity is
nu = [v (3), omega (3), s_dot (4)], linear first, the joints in the order of
``joints_name_list``, in the representation chosen with ``set_frame_velocity_representation``.

Measured (tests/test_conformance_libraries.py): in each of adam's three representations its M
equals the reference when mapped with that representation's own T (crossval.conformance.maps):
``MIXED_REPRESENTATION`` (adam's default) is [W_v, W_omega] (maps "mixed"),
``BODY_FIXED_REPRESENTATION`` is [B_v, B_omega] ("body"), ``INERTIAL_FIXED_REPRESENTATION`` is
[p_dot + p x W_omega, W_omega] ("inertial"); every other pairing misses by 17 % or more.
``bias_force`` and ``gravity_term`` are h and g on the left-hand side (M nu_dot + h = tau), so
bias = T^T (M Tdot qd + h) and G = T^T g with no sign change. adam's default gravity is
9.80665 stored as float32; the adapter passes the robot's g (9.81) as float64.
The rolling constraint's rows come from ``jacobian("shell", ...)``, in the chosen
representation (converted to the centre's world velocity and W_omega by
crossval.conformance.maps.frame_twist_to_world): the contact point's velocity v + omega x (0, 0, -R).
"""

from __future__ import annotations

import numpy as np

from crossval.conformance import maps
from crossval.conformance.base import FloatingBaseAdapter
from crossval.foundations.params import PAPER, RobotParams
from crossval.models import model_path

JOINTS = [f"pendulum_{i}" for i in range(1, 5)]

#: crossval.conformance.maps representation -> adam's Representations member name
ADAM_REPRESENTATIONS = {"mixed": "MIXED_REPRESENTATION", "body": "BODY_FIXED_REPRESENTATION",
                        "inertial": "INERTIAL_FIXED_REPRESENTATION"}


def version() -> str:
    from importlib.metadata import version as v
    return v("adam-robotics")


class AdamImplementation(FloatingBaseAdapter):
    """The robot of the committed floating-base URDF in adam's numpy backend."""

    name = "adam-robotics"

    def __init__(self, representation: str = "mixed", params: RobotParams = PAPER, *,
                 urdf=None, mapped_as: str | None = None, tdot: bool = True):
        import adam
        from adam.numpy import KinDynComputations

        self.representation = representation
        super().__init__(params, mapped_as=mapped_as, tdot=tdot)
        path = str(urdf or model_path("urdf", params))
        gravity = np.array([0.0, 0.0, -params.g, 0.0, 0.0, 0.0])
        self.kd = KinDynComputations(path, JOINTS, gravity=gravity)
        self.kd.set_frame_velocity_representation(
            getattr(adam.Representations, ADAM_REPRESENTATIONS[representation]))

    def total_mass(self) -> float:
        return float(self.kd.get_total_mass())

    def library_terms(self, H, alpha, nu):
        M = np.asarray(self.kd.mass_matrix(H, alpha))
        g = np.asarray(self.kd.gravity_term(H, alpha))
        h = None if nu is None else np.asarray(self.kd.bias_force(H, alpha, nu[:6], nu[6:]))
        return M, h, g

    def library_contact_rows(self, H, alpha):
        J = np.asarray(self.kd.jacobian("shell", H, alpha))  # (6, 10), adam's representation
        return maps.contact_rows(*maps.frame_twist_to_world(self.representation, H, J),
                                 self.params.R)

    def library_energy(self, H, alpha, nu):
        M = np.asarray(self.kd.mass_matrix(H, alpha))
        com = np.asarray(self.kd.CoM_position(H, alpha))
        return 0.5 * nu @ M @ nu + self.total_mass() * self.params.g * com[2]
