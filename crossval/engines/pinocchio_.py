"""Pinocchio adapter: analytic M(q), bias and gravity; the exact rolling reference.

Models loaded (both from the committed URDF, checked by :func:`validated_model_file` first):

* ``paper_coords`` URDF, fixed base: joints root_x, root_y (prismatic), root_phi, root_theta,
  root_psi (revolute z, x, z), pendulum_1..4: q_pin = q_paper exactly, v_pin = qd_paper.
* ``floating`` URDF with a ``JointModelFreeFlyer`` root: q = [W_p, quat xyzw, a1..a4],
  v = [B_v = W_R_B^T W_p_dot, B_omega, a_d] (conventions.py).

Engine settings that change physics: none (Pinocchio has no damping, armature or friction
unless the model sets them; the URDF sets joint damping and friction to 0). Gravity is set from
params.g along -z. Pinocchio does not validate inertias: the file is linted before loading.
"""

from __future__ import annotations

import numpy as np

from .. import models
from ..conventions import paper_to_floating, wxyz_to_xyzw
from ..errors import EngineNotAvailable
from ..params import PAPER, RobotParams
from .base import Capabilities, ModelFacts, as_vector, engine_load_error, validated_model_file

try:
    import pinocchio as pin
except ImportError as exc:  # pragma: no cover - exercised only without the package
    raise EngineNotAvailable(f"pinocchio cannot be imported ({exc}); pip install pin") from None

NAME = "pinocchio"


def _load(path, root=None):
    path = validated_model_file(path)
    try:
        if root is None:
            return pin.buildModelFromUrdf(str(path))
        return pin.buildModelFromUrdf(str(path), root)
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with C++ messages
        raise engine_load_error(path, NAME, exc) from None


class PinocchioEngine:
    """Pinocchio on the committed URDFs. Shapes: q, qd (9,) paper coordinates."""

    name = NAME
    capabilities = Capabilities(mass_matrix=True, bias=True, exact_rolling=True, contact=False,
                                notes=("rolling as a bilateral velocity constraint (KKT)",))

    def __init__(self, params: RobotParams = PAPER, *, paper_urdf=None, floating_urdf=None):
        self.params = params
        self.paper_path = paper_urdf or models.model_path("urdf", params, "paper_coords")
        self.floating_path = floating_urdf or models.model_path("urdf", params, "floating")
        self.model = _load(self.paper_path)
        self.data = self.model.createData()
        self.fmodel = _load(self.floating_path, pin.JointModelFreeFlyer())
        self.fdata = self.fmodel.createData()
        for m in (self.model, self.fmodel):
            m.gravity.linear = np.array([0.0, 0.0, -params.g])
        names = list(models.PAPER_COORDINATE_JOINTS)
        self._paper_idx_v = [self.model.joints[self.model.getJointId(n)].idx_v for n in names]
        if self.model.nv != 9 or sorted(self._paper_idx_v) != list(range(9)):
            from ..errors import ModelError

            raise ModelError(f"{self.paper_path}: expected the 9 joints {names}")
        self._pend_ids = [self.fmodel.getJointId(n) for n in models.PENDULUM_JOINTS]
        self._pend_idx_q = [self.fmodel.joints[j].idx_q for j in self._pend_ids]
        self._pend_idx_v = [self.fmodel.joints[j].idx_v for j in self._pend_ids]

    # -- coordinates --------------------------------------------------------------------------
    def _paper_q(self, q: np.ndarray) -> np.ndarray:
        out = np.zeros(9)
        out[self._paper_idx_v] = q  # revolute/prismatic joints: idx_q == idx_v
        return out

    def _from_paper_v(self, vec: np.ndarray) -> np.ndarray:
        return np.asarray(vec)[self._paper_idx_v]

    def floating_state(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Paper (q, qd) -> free-flyer (q_pin (11,), v_pin (10,))."""
        f = paper_to_floating(q, qd, self.params.R)
        q_pin = np.zeros(self.fmodel.nq)
        q_pin[:3] = f["W_p"]
        q_pin[3:7] = wxyz_to_xyzw(f["quat_wxyz"])
        v_pin = np.zeros(self.fmodel.nv)
        v_pin[:3] = f["B_v"]
        v_pin[3:6] = f["B_omega"]
        q_pin[self._pend_idx_q] = f["alpha"]
        v_pin[self._pend_idx_v] = f["alpha_d"]
        return q_pin, v_pin

    # -- Engine protocol ----------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) (9, 9) in paper coordinates, by CRBA on the paper-coordinate model."""
        qp = self._paper_q(as_vector(q, 9, "q"))
        M = pin.crba(self.model, self.data, qp)
        M = np.triu(M) + np.triu(M, 1).T  # full symmetric whatever the version fills
        idx = self._paper_idx_v
        return M[np.ix_(idx, idx)]

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """V(q, qd) + G(q) (9,) by RNEA with zero acceleration."""
        qp = self._paper_q(as_vector(q, 9, "q"))
        vp = self._paper_q(as_vector(qd, 9, "qd"))
        b = pin.rnea(self.model, self.data, qp, vp, np.zeros(9))
        return self._from_paper_v(b)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) (9,)."""
        qp = self._paper_q(as_vector(q, 9, "q"))
        return self._from_paper_v(pin.computeGeneralizedGravity(self.model, self.data, qp))

    def shell_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W_p, W_R_B) of the shell on the paper-coordinate model at paper q."""
        qp = self._paper_q(as_vector(q, 9, "q"))
        pin.forwardKinematics(self.model, self.data, qp)
        M = self.data.oMi[self.model.getJointId("root_psi")]
        return M.translation.copy(), M.rotation.copy()

    def floating_mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Free-flyer M (10, 10) in Pinocchio's velocity convention at paper configuration q."""
        q_pin, _ = self.floating_state(q, np.zeros(9))
        M = pin.crba(self.fmodel, self.fdata, q_pin)
        return np.triu(M) + np.triu(M, 1).T

    def facts(self, alpha: np.ndarray) -> ModelFacts:
        """Model facts with the free-flyer at the origin (W = B) and pendulum angles alpha."""
        alpha = as_vector(alpha, 4, "alpha")
        q = np.zeros(self.fmodel.nq)
        q[6] = 1.0  # identity quaternion, xyzw
        q[self._pend_idx_q] = alpha
        model, data = self.fmodel, self.fdata
        pin.forwardKinematics(model, data, q)
        com = pin.centerOfMass(model, data, q, False)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        axes = np.array([data.oMi[j].rotation[:, 2] for j in self._pend_ids])
        bobs = np.array([data.oMi[j].act(model.inertias[j].lever) for j in self._pend_ids])
        total = float(sum(model.inertias[j].mass for j in range(model.njoints)))
        return ModelFacts(total_mass=total, com=np.array(com), inertia=M[3:6, 3:6].copy(),
                          joint_axes=axes, bob_positions=bobs)

    def versions(self) -> dict[str, str]:
        return {"pinocchio": pin.__version__}
