"""Deliberately wrong implementations, one per mistake the oracle diagnoses (tests/test_oracle.py).

Each wraps the exact Lagrangian and plants one mistake; ``EXPECTED`` maps the class name to the
check names that must fail and a fragment of the diagnosis text they must print.
"""

from __future__ import annotations

import math

import numpy as np

from crossval import lagrangian as L
from crossval.foundations.conventions import euler_rates_to_body_omega_matrix
from crossval.oracle import diagnose
from crossval.oracle import reference as ref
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
