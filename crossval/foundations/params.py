"""Robot parameters: the one source of truth for every model file and every model in code.

The robot is the four-pendulum spherical robot of DeJong et al. (2016), see
``shared/paper/NOTES.md``. Units are SI for :data:`PROTOTYPE` and normalized (R = 1) for
:data:`PAPER`; g = 9.81 in both (the paper does not print g for its normalized examples; SI g is
the natural reading and the one the contact-loss figures in the notes were measured with).

Geometry (paper Eq. 3-5), in the body frame B whose origin is the shell's centre:

* motor i sits at ``B_R_i @ (0, 0, r_m)`` with rotation axis ``B_R_i @ e_z``;
* bob i sits at ``B_R_i @ (r_p cos a_i, r_p sin a_i, r_m)``;
* ``B_R_1 = I``, ``B_R_2 = Ry(eps)``, ``B_R_3 = Rz(+120 deg) Ry(eps)``,
  ``B_R_4 = Rz(-120 deg) Ry(eps)`` with ``eps = acos(-1/3)`` (the tetrahedral angle).

The static body (shell, frame, electronics, motors) has mass ``M`` and an isotropic inertia about
the centre, ``I_s = k M R^2`` with ``k = 2/5`` for the paper's "homogeneous sphere" and ``k = 2/3``
for a thin shell. Each bob is a point mass ``m`` with a tiny isotropic inertia ``bob_inertia``
about its own centre (MuJoCo rejects principal inertias below 1e-15; the same number is written
to every model file and taken by the hand-derived Lagrangian).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from crossval.errors import ParameterError

#: Tetrahedral angle between two motor axes, eps = acos(-1/3) (paper Eq. 4), rad.
TETRAHEDRAL_ANGLE = math.acos(-1.0 / 3.0)

#: Static-inertia models: the factor k in I_s = k M R^2 about the shell centre.
STATIC_INERTIA_MODELS = {"solid_sphere": 2.0 / 5.0, "thin_shell": 2.0 / 3.0}

#: Default bob inertia about the bob's own centre, per principal axis (units of mass * length^2).
#: Small enough to be a point mass to 1e-12 of m r_p^2, large enough for MuJoCo (>= 1e-15).
DEFAULT_BOB_INERTIA = 1e-12


@dataclass(frozen=True)
class RobotParams:
    """Physical parameters of the four-pendulum spherical robot.

    Attributes:
        name: preset name, used in file names and reports.
        R: shell radius (length).
        M: static mass: shell, frame, electronics and motors (mass).
        static_inertia: key of :data:`STATIC_INERTIA_MODELS`; I_s = k M R^2 about the centre.
        m: mass of ONE pendulum bob (mass); there are four.
        bob_inertia: isotropic inertia of one bob about its own centre (mass * length^2).
        r_m: distance from the shell centre to each motor, along the motor axis (length).
        r_p: pendulum rod length, motor axis to bob (length).
        g: gravitational acceleration along -z of the world (length / time^2).
        b_roll: rolling damping, generalized force -b_roll * xd, -b_roll * yd (paper Eq. 30).
        b_motor: motor damping, generalized force -b_motor * a_i_dot (paper Eq. 30).
    """

    name: str
    R: float
    M: float
    m: float
    r_m: float
    r_p: float
    g: float = 9.81
    static_inertia: str = "solid_sphere"
    bob_inertia: float = DEFAULT_BOB_INERTIA
    b_roll: float = 0.0
    b_motor: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ParameterError(f"params.name: {self.name!r} must be an identifier-like string")
        for field in ("R", "M", "m", "r_m", "r_p", "g", "bob_inertia", "b_roll", "b_motor"):
            value = getattr(self, field)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise ParameterError(f"params.{field}: {value!r} is not a number")
            if not math.isfinite(value):
                raise ParameterError(f"params.{field}: {value!r} is not finite")
        for field in ("R", "M", "m", "r_p"):
            if getattr(self, field) <= 0:
                raise ParameterError(f"params.{field}: {getattr(self, field)!r} must be > 0")
        for field in ("r_m", "g", "bob_inertia", "b_roll", "b_motor"):
            if getattr(self, field) < 0:
                raise ParameterError(f"params.{field}: {getattr(self, field)!r} must be >= 0")
        if self.static_inertia not in STATIC_INERTIA_MODELS:
            raise ParameterError(
                f"params.static_inertia: {self.static_inertia!r} is not one of "
                f"{sorted(STATIC_INERTIA_MODELS)}"
            )
        reach = math.hypot(self.r_m, self.r_p)
        if reach > self.R * (1.0 + 1e-12):
            raise ParameterError(
                f"params.r_p: bob at distance sqrt(r_m^2 + r_p^2) = {reach:.6g} from the centre "
                f"would leave the shell of radius R = {self.R:.6g}"
            )

    # -- derived quantities -------------------------------------------------------------------
    @property
    def I_s(self) -> float:
        """Static inertia about the shell centre, I_s = k M R^2 (isotropic)."""
        return STATIC_INERTIA_MODELS[self.static_inertia] * self.M * self.R**2

    @property
    def total_mass(self) -> float:
        """M + 4 m."""
        return self.M + 4.0 * self.m

    @property
    def power_factor(self) -> float:
        """Dynamic over static mass, 4 m / M (Chase and Pandya)."""
        return 4.0 * self.m / self.M

    def replace(self, **changes: object) -> RobotParams:
        """A copy with some fields changed (validated like the original)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, object]:
        """All fields plus the derived I_s, for reports and result files."""
        d = dataclasses.asdict(self)
        d["I_s"] = self.I_s
        return d


def motor_rotations(tetrahedral_angle: float = TETRAHEDRAL_ANGLE) -> np.ndarray:
    """B_R_i for i = 1..4, shape (4, 3, 3): motor frame i to body frame (paper Eq. 4-5); axes 2-4
    at ``tetrahedral_angle`` from axis 1 (acos(-1/3) for the regular tetrahedron)."""
    ce, se = math.cos(tetrahedral_angle), math.sin(tetrahedral_angle)
    R_eps = np.array([[ce, 0.0, se], [0.0, 1.0, 0.0], [-se, 0.0, ce]])
    c, s = math.cos(2.0 * math.pi / 3.0), math.sin(2.0 * math.pi / 3.0)
    R_120 = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.array([np.eye(3), R_eps, R_120 @ R_eps, R_120.T @ R_eps])


def motor_axes(tetrahedral_angle: float = TETRAHEDRAL_ANGLE) -> np.ndarray:
    """Unit motor axes in the body frame, shape (4, 3): B_R_i @ e_z."""
    return motor_rotations(tetrahedral_angle)[:, :, 2].copy()


def motor_positions(params: RobotParams, tetrahedral_angle: float = TETRAHEDRAL_ANGLE) -> np.ndarray:
    """Motor positions in the body frame, shape (4, 3): B_R_i @ (0, 0, r_m)."""
    return params.r_m * motor_axes(tetrahedral_angle)


def bob_positions(params: RobotParams, alpha: np.ndarray) -> np.ndarray:
    """Bob positions in the body frame, shape (4, 3), for pendulum angles alpha (4,) in rad.

    B_p_i = B_R_i @ (r_p cos a_i, r_p sin a_i, r_m)   (paper Eq. 3-6).
    """
    alpha = np.asarray(alpha, dtype=float).reshape(4)
    local = np.stack(
        [params.r_p * np.cos(alpha), params.r_p * np.sin(alpha), np.full(4, params.r_m)], axis=1
    )
    return np.einsum("ijk,ik->ij", motor_rotations(), local)


PAPER = RobotParams(
    name="paper",
    R=1.0,
    M=1.0,
    m=0.25,
    r_m=1.0 / math.sqrt(3.0),
    r_p=math.sqrt(2.0 / 3.0),
)
"""The paper's normalized robot (Sect. 4): R = 1, M = 1 homogeneous sphere, m = 0.25 per bob,
r_m = R/sqrt(3) and r_p = R*sqrt(2/3) (the "circles touch at the shell" design), g = 9.81."""

PROTOTYPE = RobotParams(
    name="prototype",
    R=0.165,
    M=2.6,
    m=0.4,
    r_m=0.165 / math.sqrt(3.0),
    r_p=0.10,
)
"""The built prototype (Sect. 2, 5.4): R = 0.165 m, static 2.6 kg, 0.4 kg per bob, effective rod
0.10 m. Assumptions the paper does not print: the static mass is modelled as a homogeneous solid
sphere (I_s = 2/5 M R^2, as the paper does for its simulations) and the motors stay at the ideal
r_m = R/sqrt(3) (the frame is the ideal design's; only the effective rod is shorter)."""

PRESETS: dict[str, RobotParams] = {"paper": PAPER, "prototype": PROTOTYPE}


def get_preset(name: str) -> RobotParams:
    """The preset called ``name``; raises ParameterError naming the unknown preset."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ParameterError(
            f"preset: unknown preset {name!r}; known presets: {', '.join(sorted(PRESETS))}"
        ) from None
