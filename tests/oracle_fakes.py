"""Deliberately wrong implementations, one per mistake the oracle diagnoses (tests/test_oracle.py).

Each wraps the exact Lagrangian and plants one mistake; ``EXPECTED`` maps the class name to the
check names that must fail and a fragment of the diagnosis text they must print.
"""

from __future__ import annotations

import math

import numpy as np

from crossval import lagrangian as L
from crossval.foundations.conventions import euler_rates_to_body_omega_matrix
from crossval.foundations.params import PAPER
from crossval.grading import diagnose
from crossval.grading import reference as ref
from crossval.oracle.adapters import LagrangianImplementation

DEG = np.ones(9)
DEG[list(ref.ANGLE_INDEX)] = math.pi / 180.0
SWAP = [0, 1, 2, 4, 3, 5, 6, 7, 8]
TRANSLATION_FIRST = [3, 4, 0, 1, 2, 5, 6, 7, 8]


def _reference(scenario, t):
    """The oracle's own (cached) reference at the times t, (q, qd)."""
    for quick in (True, False):
        tr, _ = ref.scenario_reference(scenario, quick)
        if len(tr.t) >= len(t) and np.allclose(tr.t[:len(t)], t, atol=1e-12):
            return tr.q[:len(t)], tr.qd[:len(t)]
    tr = L.simulate(scenario, t_end=float(t[-1]), t_eval=np.asarray(t))
    return tr.q, tr.qd


class DegreesModel(LagrangianImplementation):
    """Reads the angles as degrees and reports trajectories in degrees."""

    name = "fake_degrees"

    def mass_matrix(self, q):
        return L.mass_matrix(DEG * q)

    def bias(self, q, qd):
        return L.coriolis(DEG * q, DEG * qd) + L.gravity(DEG * q)

    def gravity(self, q):
        return L.gravity(DEG * q)

    def energy(self, q, qd):
        return L.energy(DEG * q, DEG * qd)

    def constraint_matrix(self, q):
        return L.constraint_matrix(DEG * q)

    def simulate(self, scenario, t):
        return _reference(scenario, t)[0] / DEG


class WorldOmegaModel(LagrangianImplementation):
    """World angular velocity where the body one belongs (and back in the no-slip rows)."""

    name = "fake_world_omega"

    def mass_matrix(self, q):
        return ref.mass_matrix_world_omega(q)

    def bias(self, q, qd):
        return ref.numeric_coriolis(ref.mass_matrix_world_omega, q, qd) + L.gravity(q)

    def energy(self, q, qd):
        return 0.5 * qd @ self.mass_matrix(q) @ qd + L.potential_energy(q)

    def constraint_matrix(self, q):
        return ref.constraint_world_to_body(q, L.constraint_matrix(q))

    def simulate(self, scenario, t):
        Q, QD = _reference(scenario, t)
        Q = Q.copy()
        w = np.array([euler_rates_to_body_omega_matrix(q[1], q[2]) @ qd[:3]
                      for q, qd in zip(Q, QD)])
        vx, vy = w[:, 1], -w[:, 0]  # xd = R B_omega_y, yd = -R B_omega_x (R = 1): wrong frame
        dt = np.diff(t)
        Q[:, 3] = Q[0, 3] + np.concatenate([[0.0], np.cumsum(dt * (vx[1:] + vx[:-1]) / 2)])
        Q[:, 4] = Q[0, 4] + np.concatenate([[0.0], np.cumsum(dt * (vy[1:] + vy[:-1]) / 2)])
        return Q


class BlockLayoutModel(LagrangianImplementation):
    """Returns M, bias, G with the translation block first (floating-base order)."""

    name = "fake_block_layout"

    def mass_matrix(self, q):
        return L.mass_matrix(q)[np.ix_(TRANSLATION_FIRST, TRANSLATION_FIRST)]

    def bias(self, q, qd):
        return super().bias(q, qd)[TRANSLATION_FIRST]

    def gravity(self, q):
        return L.gravity(q)[TRANSLATION_FIRST]


class XYSwapModel(LagrangianImplementation):
    """x and y exchanged, in and out."""

    name = "fake_xy_swap"

    def mass_matrix(self, q):
        return L.mass_matrix(q[SWAP])[np.ix_(SWAP, SWAP)]

    def bias(self, q, qd):
        return super().bias(q[SWAP], qd[SWAP])[SWAP]

    def gravity(self, q):
        return L.gravity(q[SWAP])[SWAP]

    def energy(self, q, qd):
        return L.energy(q[SWAP], qd[SWAP])

    def constraint_matrix(self, q):
        return L.constraint_matrix(q[SWAP])[:, SWAP]

    def simulate(self, scenario, t):
        return _reference(scenario, t)[0][:, SWAP]


class RollingSignModel(LagrangianImplementation):
    """The rolling constraint with the sign of R flipped: rolls the wrong way."""

    name = "fake_rolling_sign"

    def constraint_matrix(self, q):
        A = L.constraint_matrix(q)
        A[:, 3:5] *= -1.0
        return A

    def simulate(self, scenario, t):
        Q = _reference(scenario, t)[0].copy()
        Q[:, 3:5] *= -1.0
        return Q


class QuaternionOrderModel(LagrangianImplementation):
    """Integrates correctly but converts its (x, y, z, w) quaternion as (w, x, y, z)."""

    name = "fake_quaternion_order"

    def simulate(self, scenario, t):
        return diagnose._reorder_orientation(_reference(scenario, t)[0], "xyzw_as_wxyz")


class PaperLiteralModel(LagrangianImplementation):
    """The paper's Eq. 22-24 as printed (double-counted rotational kinetic energy)."""

    name = "fake_paper_literal"

    def mass_matrix(self, q):
        return L.mass_matrix(q, variant="paper_literal")

    def bias(self, q, qd):
        return L.coriolis(q, qd, variant="paper_literal") + L.gravity(q)

    def energy(self, q, qd):
        return L.energy(q, qd, variant="paper_literal")

    def simulate(self, scenario, t):
        return L.simulate(scenario, t_end=float(t[-1]), t_eval=np.asarray(t),
                          variant="paper_literal").q


#: class name -> {check name: diagnosis fragment}
EXPECTED = {
    "DegreesModel": {c: "degrees vs radians" for c in
                     ("mass_matrix", "bias", "gravity", "energy", "constraint",
                      "trajectory:paper_free", "trajectory:double_half")},
    "WorldOmegaModel": {c: "world vs body angular velocity" for c in
                        ("mass_matrix", "bias", "energy", "constraint",
                         "trajectory:paper_free", "trajectory:double_half")},
    "BlockLayoutModel": {c: "block layout" for c in ("mass_matrix", "bias", "gravity")},
    # G has no x, y components (G[3] = G[4] = 0) and does not depend on x, y: no swap shows
    "XYSwapModel": {c: "x/y swapped" for c in
                    ("mass_matrix", "bias", "energy", "constraint",
                     "trajectory:paper_free", "trajectory:double_half")},
    "RollingSignModel": {c: "sign flip in the rolling constraint" for c in
                         ("constraint", "trajectory:paper_free", "trajectory:double_half")},
    "QuaternionOrderModel": {c: "quaternion order" for c in
                             ("trajectory:paper_free", "trajectory:double_half")},
    "PaperLiteralModel": {c: "Eq. 22-24 double counting" for c in
                          ("mass_matrix", "bias", "energy",
                           "trajectory:paper_free", "trajectory:double_half")},
}


# == fakes of tests/test_oracle_diagnoses.py: one planted mistake each =========================
# Each gives its mistake on the matrices (and simulate() where the mistake is a transform of
# the reference samples); DIAGNOSES says which checks fail with which diagnosis name and extras.
class _SignedPermutationModel(LagrangianImplementation):
    """Slot k of the submission's q is paper coordinate PERM[k] times SIGNS[k] (in and out),
    by indexing (independent of crossval.grading.diagnose_search's matrices)."""

    PERM = tuple(range(9))
    SIGNS = (1.0,) * 9

    def _paper(self, v):
        out = np.empty(9)
        out[list(self.PERM)] = np.asarray(v) * np.asarray(self.SIGNS)
        return out

    def _sub(self, w):
        return np.asarray(w)[list(self.PERM)] * np.asarray(self.SIGNS)

    def mass_matrix(self, q):
        P, s = list(self.PERM), np.asarray(self.SIGNS)
        return L.mass_matrix(self._paper(q))[np.ix_(P, P)] * np.outer(s, s)

    def bias(self, q, qd):
        return self._sub(L.coriolis(self._paper(q), self._paper(qd))
                         + L.gravity(self._paper(q)))

    def gravity(self, q):
        return self._sub(L.gravity(self._paper(q)))

    def energy(self, q, qd):
        return L.energy(self._paper(q), self._paper(qd))

    def constraint_matrix(self, q):
        return L.constraint_matrix(self._paper(q))[:, list(self.PERM)] * np.asarray(self.SIGNS)


class DrakeOrderModel(_SignedPermutationModel):
    """Coordinates [x, y, phi, theta, psi, a1..a4] in and out (Drake's and PyBullet's order)."""

    name = "fake_drake_order"
    PERM = (3, 4, 0, 1, 2, 5, 6, 7, 8)


class ScrambledCoordinatesModel(_SignedPermutationModel):
    """An arbitrary order of the nine coordinates, in and out."""

    name = "fake_scrambled"
    PERM = (6, 3, 8, 1, 5, 0, 4, 2, 7)


class PendulumsSwappedModel(_SignedPermutationModel):
    """Pendulums 3 and 4 exchanged, in and out."""

    name = "fake_pendulums_swapped"
    PERM = (0, 1, 2, 3, 4, 5, 6, 8, 7)


class FlippedA2Model(_SignedPermutationModel):
    """The a2 axis with its sign flipped, in and out."""

    name = "fake_flipped_a2"
    SIGNS = (1, 1, 1, 1, 1, 1, -1, 1, 1)


class FlippedXModel(_SignedPermutationModel):
    """The x axis with its sign flipped, in and out."""

    name = "fake_flipped_x"
    SIGNS = (1, 1, 1, -1, 1, 1, 1, 1, 1)


class GravitySignModel(LagrangianImplementation):
    """G = -dU/dq (Drake's tau_g sign) and the bias V - G consistent with it."""

    name = "fake_gravity_sign"

    def bias(self, q, qd):
        return L.coriolis(q, qd) - L.gravity(q)

    def gravity(self, q):
        return -L.gravity(q)


class GravityMissingModel(LagrangianImplementation):
    """bias = V (what Drake's CalcBiasTerm returns); gravity() right."""

    name = "fake_gravity_missing"

    def bias(self, q, qd):
        return L.coriolis(q, qd)


class GravityTwiceModel(LagrangianImplementation):
    """bias = V + 2 G."""

    name = "fake_gravity_twice"

    def bias(self, q, qd):
        return L.coriolis(q, qd) + 2 * L.gravity(q)


def _zyx_to_paper(q):
    from scipy.spatial.transform import Rotation

    out = np.array(q, dtype=float)
    W_R_B = Rotation.from_euler("ZYX", q[:3]).as_matrix()  # intrinsic z-y'-x''
    out[:3] = diagnose.euler_robust(W_R_B)
    return out


class EulerZYXModel(LagrangianImplementation):
    """Reads q[0:3] as intrinsic z-y-x angles; Jacobian and its rate by finite differences
    (scipy's rotations; independent of crossval.foundations.conventions)."""

    name = "fake_euler_zyx"
    H = 1e-5

    def _J(self, q):
        J = np.eye(9)
        for i in range(3):
            e = np.zeros(9)
            e[i] = self.H
            d = _zyx_to_paper(q + e) - _zyx_to_paper(q - e)
            d[:3] = (d[:3] + np.pi) % (2 * np.pi) - np.pi
            J[:, i] = d / (2 * self.H)
        return J

    def mass_matrix(self, q):
        J = self._J(q)
        return J.T @ L.mass_matrix(_zyx_to_paper(q)) @ J

    def gravity(self, q):
        return self._J(q).T @ L.gravity(_zyx_to_paper(q))

    def bias(self, q, qd):
        qp, J = _zyx_to_paper(q), self._J(q)
        h = 1e-4
        Jdot_qd = (self._J(q + h * qd) - self._J(q - h * qd)) @ qd / (2 * h)
        return J.T @ (L.coriolis(qp, J @ qd) + L.gravity(qp) + L.mass_matrix(qp) @ Jdot_qd)

    def energy(self, q, qd):
        return L.energy(_zyx_to_paper(q), self._J(q) @ qd)

    def constraint_matrix(self, q):
        return L.constraint_matrix(_zyx_to_paper(q)) @ self._J(q)


WRONG_R_P = 0.7


class WrongRodModel(LagrangianImplementation):
    """The exact model of a robot with r_p = 0.7 (the paper's is sqrt(2/3) = 0.8165)."""

    name = "fake_wrong_rod"

    def __init__(self):
        from crossval.grading.diagnose_search import with_field
        super().__init__(with_field(PAPER, "r_p", WRONG_R_P))


class WrongGModel(LagrangianImplementation):
    """The exact model with g = 9.80665 (standard gravity) where the paper robot has 9.81."""

    name = "fake_wrong_g"

    def __init__(self):
        super().__init__(PAPER.replace(g=9.80665))


TIME_SHIFT_S = 0.013


class TimeShiftModel(LagrangianImplementation):
    """Right dynamics, samples reported TIME_SHIFT_S late: q(t + TIME_SHIFT_S) at t."""

    name = "fake_time_shift"

    def simulate(self, scenario, t):
        t = np.asarray(t, dtype=float)
        tr = L.simulate(scenario, t_end=float(t[-1]) + TIME_SHIFT_S, t_eval=t + TIME_SHIFT_S)
        return tr.q


#: class name -> {check: (diagnosis name, extras it must carry)}
_MAT = ("mass_matrix", "bias", "gravity", "energy", "constraint")
DIAGNOSES = {
    "DrakeOrderModel": {c: ("permuted_coordinates", {"permutation": [3, 4, 0, 1, 2, 5, 6, 7, 8]})
                        for c in _MAT},
    "ScrambledCoordinatesModel": {c: ("permuted_coordinates",
                                      {"permutation": [6, 3, 8, 1, 5, 0, 4, 2, 7]})
                                  for c in ("mass_matrix",)},  # G: see its own test
    "PendulumsSwappedModel": {c: ("pendulums_permuted",
                                  {"permutation": [0, 1, 2, 3, 4, 5, 6, 8, 7],
                                   "pendulum_order": [1, 2, 4, 3]})
                              for c in ("mass_matrix", "bias", "gravity", "energy")},
    "FlippedA2Model": {c: ("axis_sign", {"axis": "a2"})
                       for c in ("mass_matrix", "bias", "gravity", "energy")},
    "FlippedXModel": {c: ("axis_sign", {"axis": "x"})
                      for c in ("mass_matrix", "bias", "energy", "constraint")},
    "GravitySignModel": {c: ("gravity_sign", {}) for c in ("bias", "gravity")},
    "GravityMissingModel": {"bias": ("gravity_missing_from_bias", {})},
    "GravityTwiceModel": {"bias": ("gravity_counted_twice", {})},
    "EulerZYXModel": {c: ("euler_convention", {"sequence": "zyx"}) for c in _MAT},
    "WrongRodModel": {c: ("wrong_parameter", {"parameter": "r_p", "fitted": WRONG_R_P})
                      for c in ("mass_matrix", "bias", "energy")},  # G: m g r_p alike
}
