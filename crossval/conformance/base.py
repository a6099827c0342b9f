"""The shared shape of the conformance adapters: a library's floating-base M, bias and gravity
in its own velocity representation, mapped to paper coordinates
(:mod:`crossval.conformance.maps`).

A subclass implements :meth:`FloatingBaseAdapter.library_terms`: the library's M_lib (10, 10),
bias h_lib (10,) and gravity g_lib (10,) (both on the left-hand side, M nu_dot + h = tau) at the
base pose W_H_B, pendulum angles alpha and velocity nu = [v, omega, alpha_d] in its
representation. ``mapped_as`` and ``tdot`` plant the two conversion mistakes a user makes: the
library's matrices mapped with another representation's T, and the bias mapped without the
M_lib Tdot qd term; the defaults are the right conversion.
"""

from __future__ import annotations

import numpy as np

from crossval.conformance import maps
from crossval.errors import ParameterError
from crossval.foundations.params import PAPER, RobotParams


def step_gaps(t, dt: float, what: str) -> np.ndarray:
    """The number of steps dt between consecutive sample times ``t`` (from 0), for an adapter
    that steps its library at a fixed dt and samples the state at ``t``; ParameterError naming
    ``what`` unless the times are multiples of dt increasing from 0 (none negative)."""
    t = np.asarray(t, dtype=float)
    steps = np.rint(t / dt).astype(int)
    gaps = np.diff(np.concatenate([[0], steps]))
    if np.any(np.abs(steps * dt - t) > 1e-9) or np.any(gaps < 0):
        raise ParameterError(f"{what}'s times must be increasing multiples of dt = {dt} s")
    return gaps


class FloatingBaseAdapter:
    """mass_matrix(q) (9, 9), bias(q, qd) = V + G (9,), gravity(q) = G (9,) in paper
    coordinates q = [phi, theta, psi, x, y, a1..a4] (rad, R units), from a library's
    floating-base terms in ``representation`` (:data:`crossval.conformance.maps.REPRESENTATIONS`)."""

    name = "floating-base library"
    representation = "mixed"

    def __init__(self, params: RobotParams = PAPER, *, mapped_as: str | None = None,
                 tdot: bool = True):
        self.params = params
        self.mapped_as = self.representation if mapped_as is None else mapped_as
        self.tdot = tdot

    def library_terms(self, H: np.ndarray, alpha: np.ndarray, nu: np.ndarray | None):
        """(M_lib, h_lib, g_lib) in the library's representation, velocity order
        [v, omega, alpha_d]; h_lib None when nu is None."""
        raise NotImplementedError

    def library_energy(self, H: np.ndarray, alpha: np.ndarray, nu: np.ndarray) -> float:
        """K + U from the library (U of any zero)."""
        raise NotImplementedError

    def library_contact_rows(self, H: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        """(3, 10): the ground contact point's world velocity per nu, from the library's
        Jacobian of the shell frame (:func:`crossval.conformance.maps.contact_rows`)."""
        raise NotImplementedError

    def _terms(self, q, qd=None):
        q = np.asarray(q, dtype=float)
        R = self.params.R
        T = maps.velocity_map(self.mapped_as, q, R)
        nu = None if qd is None else T @ np.asarray(qd, dtype=float)
        M_lib, h_lib, g_lib = self.library_terms(maps.base_pose(q, R), q[5:], nu)
        M, G = T.T @ M_lib @ T, T.T @ g_lib
        if qd is None:
            return M, None, G
        b = T.T @ h_lib
        if self.tdot:
            b = b + T.T @ M_lib @ maps.velocity_map_dot(self.mapped_as, q, qd, R) @ qd
        return M, b, G

    def mass_matrix(self, q) -> np.ndarray:
        return self._terms(q)[0]

    def bias(self, q, qd) -> np.ndarray:
        return self._terms(q, qd)[1]

    def gravity(self, q) -> np.ndarray:
        return self._terms(q)[2]

    def constraint_matrix(self, q) -> np.ndarray:
        """A (2, 9): the contact point's horizontal velocity A qd = 0 (rolling without slip)."""
        q = np.asarray(q, dtype=float)
        R = self.params.R
        rows = self.library_contact_rows(maps.base_pose(q, R), q[5:])
        return rows[:2] @ maps.velocity_map(self.mapped_as, q, R)

    def energy(self, q, qd) -> float:
        q = np.asarray(q, dtype=float)
        R = self.params.R
        nu = maps.velocity_map(self.mapped_as, q, R) @ np.asarray(qd, dtype=float)
        return float(self.library_energy(maps.base_pose(q, R), q[5:], nu))
