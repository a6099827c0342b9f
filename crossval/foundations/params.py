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
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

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


#: Each field of a parameter file: (unit, meaning). Units are SI for a real robot; any
#: consistent system works (the paper preset is normalised: R = 1, M = 1, g = 9.81).
FIELDS: dict[str, tuple[str, str]] = {
    "name": ("-", "identifier, used in file names and reports"),
    "R": ("m", "shell radius"),
    "M": ("kg", "static mass: shell, frame, electronics, motors"),
    "m": ("kg", "mass of ONE pendulum bob (there are four)"),
    "r_m": ("m", "shell centre to each motor, along the motor axis"),
    "r_p": ("m", "pendulum rod length, motor axis to bob"),
    "g": ("m/s^2", "gravitational acceleration, along -z of the world"),
    "static_inertia": ("-", "I_s = k M R^2: 'solid_sphere' (k = 2/5) or 'thin_shell' (k = 2/3)"),
    "bob_inertia": ("kg m^2", "isotropic inertia of one bob about its own centre"),
    "b_roll": ("N s/m", "rolling damping: force -b_roll * (xd, yd)"),
    "b_motor": ("N m s/rad", "motor damping: torque -b_motor * a_i_dot"),
}
REQUIRED_FIELDS = ("name", "R", "M", "m", "r_m", "r_p")

#: Folder of the preset parameter files shipped with crossval (``crossval/presets/*.toml``).
PRESETS_DIR = Path(__file__).resolve().parents[1] / "presets"


def load_params(path) -> RobotParams:
    """A :class:`RobotParams` from a TOML parameter file.

    The file holds the fields of :class:`RobotParams` at its top level, named as there (see
    :data:`FIELDS` for units); ``name``, ``R``, ``M``, ``m``, ``r_m`` and ``r_p`` are required,
    the others default as in the class. Numbers are TOML floats or integers. Anything wrong
    (unreadable file, TOML syntax, unknown or missing field, a value the class rejects) raises
    ParameterError with one line naming the file and the field.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{path}: cannot read the parameter file "
                             f"({type(exc).__name__})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML: {exc}") from None
    unknown = [k for k in data if k not in FIELDS]
    if unknown:
        raise ParameterError(f"{path}: field {unknown[0]!r}: unknown field (known: "
                             f"{', '.join(FIELDS)})")
    missing = [k for k in REQUIRED_FIELDS if k not in data]
    if missing:
        raise ParameterError(f"{path}: field {missing[0]!r}: missing (required: "
                             f"{', '.join(REQUIRED_FIELDS)})")
    for key, value in data.items():
        want_str = key in ("name", "static_inertia")
        if want_str != isinstance(value, str):
            kind = "a string" if want_str else "a number"
            raise ParameterError(f"{path}: field {key!r}: {value!r} is not {kind} "
                                 f"({FIELDS[key][1]})")
    try:
        return RobotParams(**{k: (float(v) if isinstance(v, int) and not isinstance(v, bool)
                                  else v) for k, v in data.items()})
    except ParameterError as exc:
        msg = str(exc)
        m = re.match(r"params\.(\w+): (.*)", msg)
        if m:
            raise ParameterError(f"{path}: field {m.group(1)!r}: {m.group(2)}") from None
        raise ParameterError(f"{path}: {msg}") from None


def params_toml(params: RobotParams, comment: str = "") -> str:
    """The TOML text of ``params`` (every field, numbers by ``repr``, each with its unit):
    :func:`load_params` reads it back to the same doubles."""
    lines = [f"# {line}".rstrip() for line in comment.splitlines()] if comment else []
    lines.append("# crossval robot parameters (crossval.foundations.params.RobotParams); "
                 "units per field")
    for key, (unit, meaning) in FIELDS.items():
        value = getattr(params, key)
        text = f'"{value}"' if isinstance(value, str) else repr(float(value))
        lines.append(f"{key} = {text}  # {unit}: {meaning}")
    return "\n".join(lines) + "\n"


def _load_preset(name: str) -> RobotParams:
    params = load_params(PRESETS_DIR / f"{name}.toml")
    if params.name != name:
        raise ParameterError(f"{PRESETS_DIR / name}.toml: field 'name': {params.name!r} must be "
                             f"the file's stem {name!r}")
    return params


PAPER = _load_preset("paper")
"""The paper's normalized robot (Sect. 4), from ``crossval/presets/paper.toml``: R = 1, M = 1
homogeneous sphere, m = 0.25 per bob, r_m = R/sqrt(3) and r_p = R*sqrt(2/3) (the "circles touch
at the shell" design), g = 9.81."""

PROTOTYPE = _load_preset("prototype")
"""The built prototype (Sect. 2, 5.4), from ``crossval/presets/prototype.toml``: R = 0.165 m,
static 2.6 kg, 0.4 kg per bob, effective rod 0.10 m. Assumptions the paper does not print: the
static mass is modelled as a homogeneous solid sphere (I_s = 2/5 M R^2, as the paper does for its
simulations) and the motors stay at the ideal r_m = R/sqrt(3) (the frame is the ideal design's;
only the effective rod is shorter)."""

PRESETS: dict[str, RobotParams] = {"paper": PAPER, "prototype": PROTOTYPE}


def get_preset(name: str) -> RobotParams:
    """The preset called ``name``; raises ParameterError naming the unknown preset."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ParameterError(
            f"preset: unknown preset {name!r}; known presets: {', '.join(sorted(PRESETS))}"
        ) from None


def resolve_params(preset: str | None = None, params_file=None) -> RobotParams:
    """The robot of a command: ``params_file`` (a TOML file, :func:`load_params`) when given,
    else the preset called ``preset`` (default ``paper``)."""
    if params_file is not None:
        return load_params(params_file)
    return get_preset(preset or "paper")
