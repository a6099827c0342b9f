"""Writes the robot's model files from one parameter set, and checks that they are fresh.

Two coordinate choices, each as URDF (Pinocchio, PyBullet) and MJCF (MuJoCo):

* ``floating``: the shell is a free body (Pinocchio free-flyer, MuJoCo free joint, PyBullet
  floating base) on a ground plane; the contact simulations use it.
* ``paper_coords`` (URDF only): the shell hangs from the world through the paper's own nine
  coordinates: slide x, slide y, then hinges z, x', z'' (z-x'-z'' Euler angles phi, theta, psi),
  so Pinocchio and PyBullet return M(q) in paper coordinates with no velocity map. The centre
  sits at height R. The five root joints are chained through massless links.
  There is no MJCF of it: MuJoCo rejects massless moving bodies (mjMINVAL), and five joints in
  one body would compile at qpos0 = 0, i.e. at gimbal lock (theta = 0), where MuJoCo warns that M
  is singular. MuJoCo's M in paper coordinates is T^T M_free T with the velocity map
  T = :func:`crossval.foundations.conventions.paper_velocity_jacobian`, tested against the direct path.

File names: ``models/urdf/four_pendulum_sphere[_<preset>][_paper_coords].urdf`` and
``models/mjcf/...xml``; the paper preset has no preset suffix.

Numbers are written with ``repr`` (shortest string that round-trips a double), so every file holds
exactly the parameters' doubles; MuJoCo's own XML writer keeps only 6 significant digits.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from crossval.errors import ModelError
from crossval.foundations.conventions import matrix_to_quat_wxyz
from crossval.foundations.params import (
    PRESETS,
    TETRAHEDRAL_ANGLE,
    RobotParams,
    motor_positions,
    motor_rotations,
)

#: Folder of the committed model files (the repository's ``models/``).
#: The root element of an MJCF file.
MJCF_ROOT_TAG = "mujoco"
MODELS_DIR = Path(__file__).resolve().parents[2] / "models"

COORDS = ("floating", "paper_coords")
FORMATS = ("urdf", "mjcf")

#: Joint names, in the order of the paper's coordinates.
PENDULUM_JOINTS = ("pendulum_1", "pendulum_2", "pendulum_3", "pendulum_4")
ROOT_JOINTS = ("root_x", "root_y", "root_phi", "root_theta", "root_psi")  # chain order
#: Joint of each paper coordinate q = [phi, theta, psi, x, y, a1..a4], in that order.
PAPER_COORDINATE_JOINTS = ("root_phi", "root_theta", "root_psi", "root_x", "root_y") + PENDULUM_JOINTS

#: Joint position limit written for "unbounded" joints (rad or length). URDF ``continuous`` joints
#: become 2-coordinate (cos, sin) joints in Pinocchio (JointModelRUBZ); a ``revolute`` joint with
#: limits no simulation can reach keeps one coordinate per pendulum, as in the paper.
UNBOUNDED = 1.0e6
#: Effort and velocity limits written to URDF (required attributes; never meant to bind).
URDF_EFFORT = 1.0e6
URDF_VELOCITY = 1.0e6

#: Smallest principal inertia MuJoCo accepts for a moving body (mjMINVAL).
MUJOCO_MIN_INERTIA = 1e-15

#: MuJoCo simulation options written into the floating MJCF (defaults of the contact adapter;
#: the adapter may override them per run). Why each (measured, see shared ENGINE-NOTES):
#: elliptic cone (pyramidal with high friction falls through the floor); impratio 100 (makes
#: friction nearly as stiff as the ideal no-slip constraint); RK4 (4th order; implicitfast is
#: first order); stiff contact with solref time constant 5 x timestep and solimp near 1.
MUJOCO_OPTIONS = {
    "timestep": 1e-4,
    "integrator": "RK4",
    "cone": "elliptic",
    "impratio": 100.0,
    "solver": "Newton",
    "iterations": 100,
    "tolerance": 1e-12,
}
MUJOCO_SOLREF = (5e-4, 1.0)
MUJOCO_SOLIMP = (0.999, 0.999, 0.001, 0.5, 2.0)
#: Sliding friction coefficient of the contact engines (MuJoCo geoms, PyBullet lateral friction).
#: The paper's model rolls without slipping whatever the force; the exact reference needs a
#: friction coefficient |F_t| / N of up to 2.6 in the contact-safe scenarios (single_reduced), so
#: mu = 1 slips there. mu = 10 keeps the contact engines on the ideal no-slip assumption.
CONTACT_FRICTION = 10.0
MUJOCO_FRICTION = CONTACT_FRICTION


def fmt(x: float) -> str:
    """A double written so that it parses back to the same double."""
    x = float(x)
    if x == 0.0:
        return "0"
    return repr(x)


def fmtv(values) -> str:
    return " ".join(fmt(v) for v in values)


def model_path(fmt_: str, params: RobotParams | str = "paper", coords: str = "floating",
               root: Path | None = None) -> Path:
    """Path of the model file for a format ("urdf"/"mjcf"), robot and coordinates, under
    ``root`` (default the committed ``models/``)."""
    if fmt_ not in FORMATS:
        raise ModelError(f"model format: {fmt_!r} is not one of {FORMATS}")
    if coords not in COORDS:
        raise ModelError(f"model coordinates: {coords!r} is not one of {COORDS}")
    if fmt_ == "mjcf" and coords != "floating":
        raise ModelError("model coordinates: MJCF is written for 'floating' only (see crossval.models)")
    name = params if isinstance(params, str) else params.name
    stem = "four_pendulum_sphere"
    if name != "paper":
        stem += f"_{name}"
    if coords == "paper_coords":
        stem += "_paper_coords"
    ext = "urdf" if fmt_ == "urdf" else "xml"
    return (MODELS_DIR if root is None else Path(root)) / fmt_ / f"{stem}.{ext}"


def _rpy(i: int, eps: float = TETRAHEDRAL_ANGLE) -> tuple[float, float, float]:
    """URDF rpy (fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll)) of motor frame i:
    B_R_1 = I, B_R_2 = Ry(eps), B_R_3 = Rz(120) Ry(eps), B_R_4 = Rz(-120) Ry(eps)."""
    return [(0.0, 0.0, 0.0), (0.0, eps, 0.0), (0.0, eps, 2 * math.pi / 3), (0.0, eps, -2 * math.pi / 3)][i]


# -- URDF -------------------------------------------------------------------------------------
def _urdf_inertial(parent: ET.Element, mass: float, inertia: float, xyz=(0.0, 0.0, 0.0)) -> None:
    inertial = ET.SubElement(parent, "inertial")
    ET.SubElement(inertial, "origin", xyz=fmtv(xyz), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=fmt(mass))
    ET.SubElement(
        inertial, "inertia",
        ixx=fmt(inertia), ixy="0", ixz="0", iyy=fmt(inertia), iyz="0", izz=fmt(inertia),
    )


def urdf_text(params: RobotParams, coords: str = "floating", *,
              tetrahedral_angle: float = TETRAHEDRAL_ANGLE) -> str:
    """The URDF of the robot for these parameters (see module docstring); ``tetrahedral_angle``
    is the angle of motor axes 2-4 from axis 1 (only a planted bug changes it)."""
    robot = ET.Element("robot", name=f"four_pendulum_sphere_{params.name}")
    comment = (
        f" GENERATED by crossval.models from preset {params.name!r}: DO NOT EDIT (run "
        f"'crossval models build'). Pendulum joints are 'revolute' with limits +-{UNBOUNDED:g} "
        "(never reached) instead of 'continuous', which Pinocchio turns into 2-coordinate joints. "
    )
    robot.append(ET.Comment(comment))
    if coords == "paper_coords":
        world = ET.SubElement(robot, "link", name="world")
        _urdf_inertial(world, 0.0, 0.0)
        chain = [("root_x", "prismatic", "1 0 0", (0.0, 0.0, params.R)),
                 ("root_y", "prismatic", "0 1 0", (0.0, 0.0, 0.0)),
                 ("root_phi", "revolute", "0 0 1", (0.0, 0.0, 0.0)),
                 ("root_theta", "revolute", "1 0 0", (0.0, 0.0, 0.0)),
                 ("root_psi", "revolute", "0 0 1", (0.0, 0.0, 0.0))]
        parent = "world"
        for k, (jname, jtype, axis, xyz) in enumerate(chain):
            child = "shell" if k == len(chain) - 1 else f"frame_{jname[5:]}"
            if child != "shell":
                link = ET.SubElement(robot, "link", name=child)  # massless coordinate frame
                _urdf_inertial(link, 0.0, 0.0)
            joint = ET.SubElement(robot, "joint", name=jname, type=jtype)
            ET.SubElement(joint, "parent", link=parent)
            ET.SubElement(joint, "child", link=child)
            ET.SubElement(joint, "origin", xyz=fmtv(xyz), rpy="0 0 0")
            ET.SubElement(joint, "axis", xyz=axis)
            ET.SubElement(joint, "limit", lower=fmt(-UNBOUNDED), upper=fmt(UNBOUNDED),
                          effort=fmt(URDF_EFFORT), velocity=fmt(URDF_VELOCITY))
            parent = child
    shell = ET.SubElement(robot, "link", name="shell")
    _urdf_inertial(shell, params.M, params.I_s)
    vis = ET.SubElement(shell, "visual")
    ET.SubElement(ET.SubElement(vis, "geometry"), "sphere", radius=fmt(params.R))
    col = ET.SubElement(shell, "collision")
    ET.SubElement(ET.SubElement(col, "geometry"), "sphere", radius=fmt(params.R))
    for i, jname in enumerate(PENDULUM_JOINTS):
        bob = ET.SubElement(robot, "link", name=f"bob_{i + 1}")
        _urdf_inertial(bob, params.m, params.bob_inertia, xyz=(params.r_p, 0.0, 0.0))
        bvis = ET.SubElement(bob, "visual")
        ET.SubElement(bvis, "origin", xyz=fmtv((params.r_p, 0.0, 0.0)), rpy="0 0 0")
        ET.SubElement(ET.SubElement(bvis, "geometry"), "sphere", radius=fmt(0.08 * params.R))
        joint = ET.SubElement(robot, "joint", name=jname, type="revolute")
        ET.SubElement(joint, "parent", link="shell")
        ET.SubElement(joint, "child", link=f"bob_{i + 1}")
        ET.SubElement(joint, "origin", xyz=fmtv(motor_positions(params, tetrahedral_angle)[i]),
                      rpy=fmtv(_rpy(i, tetrahedral_angle)))
        ET.SubElement(joint, "axis", xyz="0 0 1")
        ET.SubElement(joint, "limit", lower=fmt(-UNBOUNDED), upper=fmt(UNBOUNDED),
                      effort=fmt(URDF_EFFORT), velocity=fmt(URDF_VELOCITY))
        ET.SubElement(joint, "dynamics", damping="0", friction="0")
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


# -- MJCF -------------------------------------------------------------------------------------
def mjcf_text(params: RobotParams, *, tetrahedral_angle: float = TETRAHEDRAL_ANGLE) -> str:
    """The MJCF of the robot (free joint, ground plane, four motors; see module docstring)."""
    if params.bob_inertia < MUJOCO_MIN_INERTIA:
        raise ModelError(
            f"params.bob_inertia: {params.bob_inertia!r} is below MuJoCo's minimum principal "
            f"inertia {MUJOCO_MIN_INERTIA:g} for a moving body"
        )
    root = ET.Element("mujoco", model=f"four_pendulum_sphere_{params.name}")
    root.append(ET.Comment(
        f" GENERATED by crossval.models from preset {params.name!r}: DO NOT EDIT (run "
        "'crossval models build'). Every number is a full-precision double. "
    ))
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    opt = ET.SubElement(
        root, "option",
        gravity=fmtv((0.0, 0.0, -params.g)),
        **{k: (v if isinstance(v, str) else fmt(v) if isinstance(v, float) else str(v))
           for k, v in MUJOCO_OPTIONS.items()},
    )
    ET.SubElement(opt, "flag", energy="enable")
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "joint", damping="0", armature="0", frictionloss="0")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", density="0")
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(
        world, "geom", name="floor", type="plane", size="0 0 1", contype="1", conaffinity="1",
        condim="3", friction=fmtv((MUJOCO_FRICTION, 0.0, 0.0)),
        solref=fmtv(MUJOCO_SOLREF), solimp=fmtv(MUJOCO_SOLIMP),
    )
    shell = ET.SubElement(world, "body", name="shell", pos=fmtv((0.0, 0.0, params.R)))
    ET.SubElement(shell, "freejoint", name="root")
    ET.SubElement(shell, "inertial", pos="0 0 0", mass=fmt(params.M),
                  diaginertia=fmtv((params.I_s,) * 3))
    ET.SubElement(
        shell, "geom", name="shell", type="sphere", size=fmt(params.R), contype="1",
        conaffinity="1", condim="3", friction=fmtv((MUJOCO_FRICTION, 0.0, 0.0)),
        solref=fmtv(MUJOCO_SOLREF), solimp=fmtv(MUJOCO_SOLIMP), rgba="0.6 0.7 0.9 0.3",
    )
    rotations = motor_rotations(tetrahedral_angle)
    positions = motor_positions(params, tetrahedral_angle)
    for i, jname in enumerate(PENDULUM_JOINTS):
        body = ET.SubElement(shell, "body", name=f"bob_{i + 1}", pos=fmtv(positions[i]),
                             quat=fmtv(matrix_to_quat_wxyz(rotations[i])))
        ET.SubElement(body, "joint", name=jname, type="hinge", axis="0 0 1", limited="false")
        ET.SubElement(body, "inertial", pos=fmtv((params.r_p, 0.0, 0.0)), mass=fmt(params.m),
                      diaginertia=fmtv((params.bob_inertia,) * 3))
        ET.SubElement(body, "geom", type="sphere", size=fmt(0.08 * params.R),
                      pos=fmtv((params.r_p, 0.0, 0.0)), rgba="0.9 0.3 0.2 1")
        ET.SubElement(body, "site", name=f"bob_{i + 1}", pos=fmtv((params.r_p, 0.0, 0.0)))
    act = ET.SubElement(root, "actuator")
    for jname in PENDULUM_JOINTS:
        ET.SubElement(act, "motor", name=f"motor_{jname[-1]}", joint=jname, gear="1",
                      ctrllimited="false")
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def generate(params: RobotParams, root: Path | None = None) -> dict[Path, str]:
    """The model files of one robot under ``root`` (default ``models/``) and their text."""
    out: dict[Path, str] = {}
    for coords in COORDS:
        out[model_path("urdf", params, coords, root)] = urdf_text(params, coords)
    out[model_path("mjcf", params, root=root)] = mjcf_text(params)
    return out


def generate_all() -> dict[Path, str]:
    """Every committed model file and the text the generator writes for it."""
    out: dict[Path, str] = {}
    for params in PRESETS.values():
        out.update(generate(params))
    return out


def build(check: bool = False, params: RobotParams | None = None,
          out: Path | None = None) -> list[Path]:
    """Write the model files; with ``check``, write nothing and return the stale/missing ones.

    Default: every preset's committed files in ``models/``. With ``params`` and/or ``out``: the
    files of that robot (default the paper preset) in the same layout under ``out`` (default
    ``models/``, which holds the presets only: another robot needs ``out``)."""
    if params is not None and out is None and PRESETS.get(params.name) != params:
        raise ModelError(f"models build: robot {params.name!r} is not a preset; models/ holds the "
                         "presets' committed files only: give --out DIR")
    if params is None and out is None:
        files = generate_all()
    else:
        files = generate(params if params is not None else PRESETS["paper"], out)
    stale = []
    for path, text in files.items():
        current = path.read_text() if path.exists() else None
        if current != text:
            stale.append(path)
            if not check:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(path.suffix + ".tmp")
                tmp.write_text(text)
                tmp.replace(path)
    return stale


def read_model_file(path: Path) -> ET.Element:
    """Parse a model file; raises ModelError naming the file when missing or malformed."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: model file not found (run 'crossval models build')")
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"{path}: malformed XML: {exc}") from None


def _inertia_matrix(ixx, iyy, izz, ixy, ixz, iyz) -> np.ndarray:
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)


def lint(path: Path) -> list[str]:
    """Physical validity of a model file, as a list of one-line problems (empty when clean).

    URDF: every link has an inertial; masses are >= 0; inertia tensors are positive
    semi-definite and satisfy the triangle inequality (I_a + I_b >= I_c). Massless links are
    allowed only as the paper-coordinate frames (zero mass and zero inertia).
    MJCF: every body has an explicit inertial with positive mass and diaginertia obeying the same
    rules (MuJoCo needs each principal inertia >= 1e-15).
    """
    path = Path(path)
    root = read_model_file(path)
    problems: list[str] = []

    def check_inertia(where: str, mass: float, I: np.ndarray, moving_mjcf: bool = False) -> None:
        if not np.all(np.isfinite(I)) or not math.isfinite(mass):
            problems.append(f"{path}: {where}: non-finite mass or inertia")
            return
        if mass < 0:
            problems.append(f"{path}: {where}: negative mass {mass!r}")
        if not np.allclose(I, I.T, rtol=0, atol=0):
            problems.append(f"{path}: {where}: inertia not symmetric")
        ev = np.linalg.eigvalsh(I)
        scale = max(1.0, float(np.max(np.abs(ev))))
        if ev.min() < -1e-14 * scale:
            problems.append(f"{path}: {where}: inertia not positive semi-definite (eigenvalue {ev.min():.3g})")
        a, b, c = sorted(ev)
        if a + b < c * (1 - 1e-12) - 1e-14 * scale:
            problems.append(f"{path}: {where}: principal inertias {a:.3g}, {b:.3g}, {c:.3g} violate the triangle inequality")
        if moving_mjcf and (mass < MUJOCO_MIN_INERTIA or ev.min() < MUJOCO_MIN_INERTIA):
            problems.append(f"{path}: {where}: mass or principal inertia below MuJoCo's minimum {MUJOCO_MIN_INERTIA:g}")

    def num(el: ET.Element, attr: str, default: str | None = None) -> float:
        raw = el.get(attr, default)
        try:
            return float(raw)
        except (TypeError, ValueError):
            problems.append(f"{path}: <{el.tag}> attribute {attr}={raw!r} is not a number")
            return float("nan")

    def urdf_inertial(name: str, inertial: ET.Element):
        """(mass, I (3, 3)) of a URDF link's <inertial>, or None (a problem recorded)."""
        m_el, i_el = inertial.find("mass"), inertial.find("inertia")
        if m_el is None or i_el is None:
            problems.append(f"{path}: link {name!r}: <inertial> lacks <mass> or <inertia>")
            return None
        mass = num(m_el, "value")
        return mass, _inertia_matrix(*(num(i_el, a, "0") for a in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")))

    def mjcf_inertial(name: str, inertial: ET.Element):
        """(mass, diag(diaginertia)) of an MJCF body's <inertial>, or None (a problem recorded)."""
        mass = num(inertial, "mass")
        if inertial.get("diaginertia") is None:
            problems.append(f"{path}: body {name!r}: <inertial> lacks diaginertia")
            return None
        try:
            d = [float(v) for v in inertial.get("diaginertia").split()]
        except ValueError:
            problems.append(f"{path}: body {name!r}: diaginertia is not numeric")
            return None
        if len(d) != 3:
            problems.append(f"{path}: body {name!r}: diaginertia needs 3 numbers")
            return None
        return mass, np.diag(d)

    # root tag -> (the element that carries an <inertial>, its reader, MuJoCo's minimum applies)
    formats = {"robot": ("link", urdf_inertial, False), MJCF_ROOT_TAG: ("body", mjcf_inertial, True)}
    if root.tag not in formats:
        problems.append(f"{path}: root element <{root.tag}> is neither <robot> (URDF) nor <mujoco> (MJCF)")
        return problems
    kind, read, moving_mjcf = formats[root.tag]
    for el in root.iter(kind):
        name = el.get("name", "?")
        inertial = el.find("inertial")
        if inertial is None:
            problems.append(f"{path}: {kind} {name!r} has no <inertial>")
            continue
        found = read(name, inertial)
        if found is not None:
            check_inertia(f"{kind} {name!r}", *found, moving_mjcf=moving_mjcf)
    return problems
