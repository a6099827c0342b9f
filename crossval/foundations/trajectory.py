"""The one trajectory type every model in crossval returns (Lagrangian and engines alike)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Relative height above R at which a contact engine's shell counts as off the ground (the
#: ``height`` rule of :func:`lift_off_by_height`).
LIFT_OFF_HEIGHT = 1e-5


def lift_off_by_force(t, normal_force) -> float | None:
    """The lift-off time a normal force N (N, per sample) gives: the first sample with N < 0 (a
    bilateral model such as the exact references would pull the shell down there), or with
    N = 0 after one in contact (N > 0; a one-sided contact clamps the force at 0 when the shell
    leaves), whichever comes first. None if neither happens: a force that stays positive, or
    one with nothing but zeros and NaN (a model that does not report it)."""
    n = np.asarray(normal_force, dtype=float)
    off = list(np.flatnonzero(n < 0.0)[:1])
    contact = np.flatnonzero(n > 0.0)
    if contact.size:
        off += list(contact[0] + np.flatnonzero(n[contact[0]:] <= 0.0)[:1])
    return float(np.asarray(t, dtype=float)[min(off)]) if off else None


def lift_off_by_height(t, height, R: float) -> float | None:
    """The lift-off time the shell centre's height (length) gives: the first sample above
    R (1 + LIFT_OFF_HEIGHT) (the contact engines' rule: their contact is one-sided and soft, the
    height is what they report exactly); None if it never rises that far."""
    idx = np.flatnonzero(np.asarray(height, dtype=float) > R * (1.0 + LIFT_OFF_HEIGHT))
    return float(np.asarray(t, dtype=float)[idx[0]]) if idx.size else None


@dataclass
class Trajectory:
    """A sampled trajectory in paper coordinates.

    Attributes:
        source: who produced it: "lagrangian", "pinocchio", "mujoco", "pybullet", ...
        scenario: scenario name (or "custom").
        t: (N,) sample times, s (or normalized time).
        q: (N, 9) paper coordinates [phi, theta, psi, x, y, a1..a4] (rad, length).
        qd: (N, 9) their time derivatives.
        energy: (N,) total mechanical energy K + U.
        work: (N,) applied motor work W(t) = integral_0^t tau . a_dot dt (damping not included).
        constraint_residual: (N,) |A(q) qd| (no-slip residual, speed units).
        normal_force: (N,) normal ground force on the robot (force units); NaN where unknown.
        height: (N,) height of the shell centre above the ground (R for rolling models).
        tangential_force: (N, 2) horizontal ground force on the robot (world x, y; force
            units); NaN where unknown. |tangential| / normal is the friction coefficient that
            rolling without slipping needs.
        settings: the settings that produced it (integrator, tolerances, timestep, ...).
        meta: provenance (versions, seed, wall time, ...).
    """

    source: str
    scenario: str
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    energy: np.ndarray
    work: np.ndarray
    constraint_residual: np.ndarray
    normal_force: np.ndarray
    height: np.ndarray
    settings: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    tangential_force: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.t)
        if self.tangential_force is None:
            self.tangential_force = np.full((n, 2), np.nan)
        self.tangential_force = np.asarray(self.tangential_force, dtype=float)
        if self.tangential_force.shape != (n, 2):
            raise ValueError(f"Trajectory.tangential_force: shape {self.tangential_force.shape}, "
                             f"expected ({n}, 2)")
        for name in ("q", "qd"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (n, 9):
                raise ValueError(f"Trajectory.{name}: shape {arr.shape}, expected ({n}, 9)")
            setattr(self, name, arr)
        for name in ("energy", "work", "constraint_residual", "normal_force", "height"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (n,):
                raise ValueError(f"Trajectory.{name}: shape {arr.shape}, expected ({n},)")
            setattr(self, name, arr)
        self.t = np.asarray(self.t, dtype=float)

    @property
    def lift_off_time(self) -> float | None:
        """The lift-off time of the normal force (:func:`lift_off_by_force`), or None."""
        return lift_off_by_force(self.t, self.normal_force)

    @property
    def friction_ratio(self) -> np.ndarray:
        """(N,) |tangential force| / normal force: the friction coefficient no-slip rolling
        needs (inf where the normal force is <= 0, NaN where unknown)."""
        ft = np.hypot(self.tangential_force[:, 0], self.tangential_force[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.normal_force > 0, ft / self.normal_force, np.inf)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) linearly interpolated at time t (for comparing different time grids)."""
        q = np.array([np.interp(t, self.t, self.q[:, k]) for k in range(9)])
        qd = np.array([np.interp(t, self.t, self.qd[:, k]) for k in range(9)])
        return q, qd
