"""MuJoCo Warp (``mujoco_warp``, on Warp's CPU device) through the oracle.

MuJoCo Warp reads no files: ``mujoco.MjModel.from_xml_path`` compiles the committed MJCF
(``models/mjcf/four_pendulum_sphere.xml``: a free joint "root", the four hinge pendulums, the
floor plane, the motors, RK4 at dt 1e-4, elliptic cones, Newton) and ``mujoco_warp.put_model``
moves it to the device; a host ``mujoco.MjData`` holds the state, ``put_data`` moves it,
``mujoco_warp.forward`` / ``step`` compute on the device and ``get_data_into`` brings the results
back (``M``, MuJoCo's CSR lower triangle, expanded by ``mujoco.mju_sym2dense``;
``qfrc_bias``; ``energy``). The free joint's
velocity is [W_v, B_omega] (MuJoCo's: conformance.maps "free_joint"), the positions
[W_p, quaternion wxyz]. ``qfrc_bias`` is V + G on the left-hand side (M qacc + qfrc_bias = tau);
G is ``qfrc_bias`` at zero velocity. The rolling constraint's rows come from
``mujoco_warp.jac`` at the shell's centre (world frame, per qvel).

MuJoCo Warp computes in float32 (Warp's ``float``): every quantity agrees with the reference to
float32 rounding, not to the oracle's 1e-10 (tests/test_conformance_libraries.py measures it).

``simulate(scenario, t)``: ``mujoco_warp.step`` with the MJCF's own contact and options (soft
contact, solref 5e-4, solimp 0.999, friction 10, RK4 at dt 1e-4) but the Newton solver's
tolerance raised to :data:`SOLVER_TOLERANCE` (1e-6; the MJCF's 1e-12 is below float32 resolution,
so every step ran all 100 iterations: 100 steps took 4.2 s here, 2.4 s at 1e-6, the same states
to 8 digits), the scenario's torques as ``ctrl`` (gear 1), the centre started at height R.
Measured over the quick horizon (0.5 s): every scenario within the contact tier (1e-3), worst
8.5e-5 to 1.7e-4, within tight_contact (1e-5) until 0.04 s; the suite's MuJoCo (C, float64)
on the same MJCF reaches 2.6e-8 on double_half. The cause is float32 against the MJCF's stiff
contact: the shell rests at a penetration of 2.2e-9 R (MuJoCo C), below float32's spacing at
height 1 (6e-8), so MuJoCo Warp's contact switches on and off (at the C model's resting state
its forward pass finds no contact). Each quick run takes 80 to 660 s here (5000 RK4 steps).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from crossval.conformance import maps
from crossval.conformance.base import FloatingBaseAdapter, step_gaps
from crossval.errors import ParameterError
from crossval.foundations import conventions as cv
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.scenarios import get_scenario
from crossval.models import model_path

JOINTS = [f"pendulum_{i}" for i in range(1, 5)]
DEVICE = "cpu"
#: the constraint solver's tolerance: the MJCF's 1e-12 is below float32 resolution (its
#: Newton iterations never stop early), 1e-6 is reachable
SOLVER_TOLERANCE = 1e-6


def version() -> str:
    from importlib.metadata import version as v
    return v("mujoco-warp")


class MujocoWarpImplementation(FloatingBaseAdapter):
    """The robot of the committed MJCF as a MuJoCo Warp model on Warp's CPU device."""

    name = "MuJoCo Warp"
    representation = "free_joint"
    kind = "contact"
    friction = 10.0

    def __init__(self, params: RobotParams = PAPER, *, representation: str = "free_joint",
                 mjcf=None, mapped_as: str | None = None, tdot: bool = True):
        """``representation``: the free joint has one, [W_v, B_omega]; any other is a
        ParameterError."""
        if representation != self.representation:
            raise ParameterError(f"MuJoCo Warp: representation {representation!r}: its free "
                                 f"joint's velocity is {self.representation!r} only")
        import mujoco
        import mujoco_warp as mjw
        import warp as wp

        self.mujoco, self.mjw, self.wp = mujoco, mjw, wp
        super().__init__(params, mapped_as=mapped_as, tdot=tdot)
        path = str(Path(mjcf or model_path("mjcf", params)).resolve())
        self.mjm = mujoco.MjModel.from_xml_path(path)
        self.mjm.opt.tolerance = max(float(self.mjm.opt.tolerance), SOLVER_TOLERANCE)
        self.mjd = mujoco.MjData(self.mjm)
        with wp.ScopedDevice(DEVICE):
            self.m = mjw.put_model(self.mjm)
        root = self.mjm.joint("root")
        self.free_q, self.free_v = int(root.qposadr[0]), int(root.dofadr[0])
        self.pend_q = np.array([int(self.mjm.joint(j).qposadr[0]) for j in JOINTS])
        self.pend_v = np.array([int(self.mjm.joint(j).dofadr[0]) for j in JOINTS])
        # the MuJoCo velocity index of each component of nu = [v, omega, alpha_d]
        idx = list(range(self.free_v, self.free_v + 6)) + list(self.pend_v)
        self.P = np.zeros((self.mjm.nv, 10))  # qvel = P nu
        self.P[idx, np.arange(10)] = 1.0
        self.shell = int(self.mjm.body("shell").id)

    def total_mass(self) -> float:
        return float(np.sum(self.mjm.body_mass))

    def _set_host(self, H, alpha, nu):
        d = self.mjd
        d.qpos[:] = 0.0
        d.qpos[self.free_q:self.free_q + 3] = H[:3, 3]
        d.qpos[self.free_q + 3:self.free_q + 7] = cv.matrix_to_quat_wxyz(H[:3, :3])
        d.qpos[self.pend_q] = alpha
        d.qvel[:] = self.P @ (np.zeros(10) if nu is None else nu)
        d.ctrl[:] = 0.0

    def _forward(self, H, alpha, nu):
        """The device's forward pass at the state; the results in the host MjData."""
        self._set_host(H, alpha, nu)
        with self.wp.ScopedDevice(DEVICE):
            d = self.mjw.put_data(self.mjm, self.mjd)
            self.mjw.forward(self.m, d)
            self.mjw.get_data_into(self.mjd, self.mjm, d)
        return d

    def library_terms(self, H, alpha, nu):
        self._forward(H, alpha, None)
        nv = self.mjm.nv
        M = np.zeros((nv, nv))  # MjData.M: the lower triangle of M in MuJoCo's CSR layout
        self.mujoco.mju_sym2dense(M, self.mjd.M, self.mjm.M_rownnz, self.mjm.M_rowadr,
                                  self.mjm.M_colind)
        g = self.mjd.qfrc_bias.copy()
        h = None
        if nu is not None:
            self._forward(H, alpha, nu)
            h = self.mjd.qfrc_bias.copy()
        P = self.P
        return P.T @ M @ P, None if h is None else P.T @ h, P.T @ g

    def library_contact_rows(self, H, alpha):
        wp = self.wp
        d = self._forward(H, alpha, None)
        nv = self.mjm.nv
        with wp.ScopedDevice(DEVICE):
            jacp = wp.zeros((1, 3, nv), dtype=float)
            jacr = wp.zeros((1, 3, nv), dtype=float)
            point = wp.array([wp.vec3(*H[:3, 3])], dtype=wp.vec3)
            body = wp.array([self.shell], dtype=int)
            self.mjw.jac(self.m, d, jacp, jacr, point, body)
            J_p, J_w = jacp.numpy()[0].astype(float), jacr.numpy()[0].astype(float)
        return maps.contact_rows(J_p @ self.P, J_w @ self.P, self.params.R)

    def library_energy(self, H, alpha, nu):
        self._forward(H, alpha, nu)
        return float(np.sum(self.mjd.energy))

    def _paper_state(self, qpos, qvel) -> np.ndarray:
        fq, fv = self.free_q, self.free_v
        q, qd = cv.floating_to_paper(qpos[fq:fq + 3], cv.quat_wxyz_to_matrix(qpos[fq + 3:fq + 7]),
                                     qvel[fv:fv + 3], qvel[fv + 3:fv + 6], qpos[self.pend_q],
                                     qvel[self.pend_v])
        return np.concatenate([q, qd])

    def simulate(self, scenario: str, t) -> np.ndarray:
        """(len(t), 18) paper [q, qd] at the times t (s, from 0, multiples of the MJCF's time
        step) of a named scenario: the MJCF's floor and options, ctrl = the scenario's torques,
        the centre starting at height R, stepped by ``mujoco_warp.step``."""
        wp, mjw = self.wp, self.mjw
        sc = get_scenario(scenario)
        R = self.params.R
        q0, qd0 = np.array(sc.q0, dtype=float), np.array(sc.qd0, dtype=float)
        q0[3:5] *= R
        qd0[3:5] *= R
        self._set_host(maps.base_pose(q0, R), q0[5:],
                       maps.velocity_map("free_joint", q0, R) @ qd0)
        for i, j in enumerate(JOINTS):
            self.mjd.ctrl[self.mjm.actuator(f"motor_{j[-1]}").id] = sc.tau[i]
        steps = np.cumsum(step_gaps(t, float(self.mjm.opt.timestep), "simulate"))
        out, done = [], 0
        with wp.ScopedDevice(DEVICE):
            d = mjw.put_data(self.mjm, self.mjd)
            for n in steps:
                while done < n:
                    mjw.step(self.m, d)
                    done += 1
                out.append(self._paper_state(d.qpos.numpy()[0].astype(float),
                                             d.qvel.numpy()[0].astype(float)))
        return np.array(out)
