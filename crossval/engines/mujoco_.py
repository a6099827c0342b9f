"""MuJoCo adapter: M(q), bias and gravity through the free joint, and soft-contact rolling.

Model: the committed MJCF (free joint ``root``, ground plane, motors ``motor_1..4``).
Conventions: qpos = [W_p, quat wxyz, a1..a4]; qvel = [W_v (world linear velocity of the body
origin), B_omega (body-frame angular velocity), a_d]. Paper coordinates through the velocity
map nu = T qd (conventions.paper_velocity_jacobian):

    M_paper = T^T M_mj T,   b_paper = T^T (M_mj Tdot qd + qfrc_bias),   G_paper = T^T g_mj.

Engine defaults that change physics, and how the MJCF sets them:

* ``inertiafromgeom="false"``: inertias are the file's, never computed from geoms;
* joint ``damping=0``, ``armature=0``, ``frictionloss=0`` (defaults, written explicitly);
* geom ``density=0`` and bobs' geoms ``contype=conaffinity=0`` (visual only);
* contact: ``cone="elliptic"``, ``impratio=100``, ``condim=3`` (no torsional friction, as in the
  paper), stiff ``solref``/``solimp``, ``integrator="RK4"``; see crossval.models.MUJOCO_OPTIONS.
* ``flag energy="enable"`` so data.energy is filled.
"""

from __future__ import annotations

import numpy as np

from .. import models
from ..conventions import paper_to_floating, paper_velocity_jacobian, paper_velocity_jacobian_dot
from ..errors import EngineNotAvailable
from ..params import PAPER, RobotParams
from .base import Capabilities, ModelFacts, as_vector, engine_load_error, validated_model_file

try:
    import mujoco
except ImportError as exc:  # pragma: no cover
    raise EngineNotAvailable(f"mujoco cannot be imported ({exc}); pip install mujoco") from None

NAME = "mujoco"


def load_model(path) -> "mujoco.MjModel":
    """Compile an MJCF file; ModelError naming the file on any problem."""
    path = validated_model_file(path)
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except Exception as exc:
        raise engine_load_error(path, NAME, exc) from None


def warning_counts(data: "mujoco.MjData") -> dict[str, int]:
    """Nonzero MuJoCo warning counters by name (empty when clean)."""
    out = {}
    for name, w in mujoco.mjtWarning.__members__.items():
        if name == "mjNWARNING":
            continue
        n = int(data.warning[int(w)].number)
        if n:
            out[name] = n
    return out


def full_mass_matrix(model: "mujoco.MjModel", data: "mujoco.MjData") -> np.ndarray:
    """Dense M (nv, nv) after mj_forward (handles the mj_fullM signature change at 3.10)."""
    M = np.zeros((model.nv, model.nv))
    if _FULLM_TAKES_QM:
        mujoco.mj_fullM(model, M, data.qM)
    else:
        mujoco.mj_fullM(model, data, M)
    return M


class MujocoEngine:
    """MuJoCo on the committed MJCF. Shapes: q, qd (9,) paper coordinates."""

    name = NAME
    capabilities = Capabilities(mass_matrix=True, bias=True, exact_rolling=False, contact=True,
                                notes=("soft contact, elliptic cone",))

    def __init__(self, params: RobotParams = PAPER, *, mjcf=None):
        self.params = params
        self.path = mjcf or models.model_path("mjcf", params)
        self.model = load_model(self.path)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._bob_bodies = [m.body(f"bob_{i + 1}").id for i in range(4)]
        self._shell = m.body("shell").id
        jids = [m.joint(n).id for n in models.PENDULUM_JOINTS]
        self._pend_jids = jids
        self._pend_qadr = [int(m.jnt_qposadr[j]) for j in jids]
        self._pend_vadr = [int(m.jnt_dofadr[j]) for j in jids]
        self._free_q = int(m.jnt_qposadr[m.joint("root").id])
        self._free_v = int(m.jnt_dofadr[m.joint("root").id])
        # Map the 10 free-model velocities onto the order [W_v, B_omega, a_d] used by T.
        self._nu_idx = list(range(self._free_v, self._free_v + 6)) + self._pend_vadr

    # -- coordinates --------------------------------------------------------------------------
    def set_state(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Write paper (q, qd) into data.qpos / data.qvel (shell centre at height R)."""
        f = paper_to_floating(q, qd, self.params.R)
        d = self.data
        d.qpos[self._free_q:self._free_q + 3] = f["W_p"]
        d.qpos[self._free_q + 3:self._free_q + 7] = f["quat_wxyz"]
        d.qpos[self._pend_qadr] = f["alpha"]
        d.qvel[self._free_v:self._free_v + 3] = f["W_v"]
        d.qvel[self._free_v + 3:self._free_v + 6] = f["B_omega"]
        d.qvel[self._pend_vadr] = f["alpha_d"]

    def shell_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W_p, W_R_B) of the shell after writing paper q through the free joint."""
        self.set_state(as_vector(q, 9, "q"), np.zeros(9))
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.xpos[self._shell].copy(), self.data.xmat[self._shell].reshape(3, 3).copy()

    def _full_m(self) -> np.ndarray:
        return full_mass_matrix(self.model, self.data)[np.ix_(self._nu_idx, self._nu_idx)]

    def floating_mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Free-joint M (10, 10), velocity order [W_v, B_omega, a_d], at paper configuration q."""
        self.set_state(as_vector(q, 9, "q"), np.zeros(9))
        mujoco.mj_forward(self.model, self.data)
        return self._full_m()

    # -- Engine protocol ----------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) (9, 9) in paper coordinates: T^T M_mj T."""
        q = as_vector(q, 9, "q")
        T = paper_velocity_jacobian(q)
        return T.T @ self.floating_mass_matrix(q) @ T

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """V + G (9,): T^T (M_mj Tdot qd + qfrc_bias)."""
        q = as_vector(q, 9, "q")
        qd = as_vector(qd, 9, "qd")
        self.set_state(q, qd)
        mujoco.mj_forward(self.model, self.data)
        T = paper_velocity_jacobian(q)
        Td = paper_velocity_jacobian_dot(q, qd)
        b = self.data.qfrc_bias[self._nu_idx]
        return T.T @ (self._full_m() @ (Td @ qd) + b)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G (9,): T^T qfrc_bias at zero velocity."""
        q = as_vector(q, 9, "q")
        self.set_state(q, np.zeros(9))
        mujoco.mj_forward(self.model, self.data)
        return paper_velocity_jacobian(q).T @ self.data.qfrc_bias[self._nu_idx]

    def facts(self, alpha: np.ndarray) -> ModelFacts:
        """Model facts with the shell at the origin (identity orientation) and angles alpha."""
        alpha = as_vector(alpha, 4, "alpha")
        m, d = self.model, self.data
        d.qpos[:] = 0.0
        d.qvel[:] = 0.0
        d.qpos[self._free_q + 3] = 1.0
        d.qpos[self._pend_qadr] = alpha
        mujoco.mj_forward(m, d)
        centre = d.xpos[self._shell].copy()
        M = full_mass_matrix(m, d)
        rot = slice(self._free_v + 3, self._free_v + 6)
        return ModelFacts(
            total_mass=float(m.body_mass.sum()),
            com=d.subtree_com[self._shell] - centre,
            inertia=M[rot, rot].copy(),
            joint_axes=np.array([d.xaxis[j] for j in self._pend_jids]),
            bob_positions=np.array([d.xipos[b] - centre for b in self._bob_bodies]),
        )

    def versions(self) -> dict[str, str]:
        return {"mujoco": mujoco.__version__}


def _fullm_takes_qm() -> bool:
    """MuJoCo < 3.10 took mj_fullM(model, dst, qM); 4.x takes (model, data, dst)."""
    try:
        major, minor = (int(x) for x in mujoco.__version__.split(".")[:2])
    except ValueError:  # pragma: no cover
        return False
    return (major, minor) < (3, 10)


_FULLM_TAKES_QM = _fullm_takes_qm()
