"""The sweep's random cases: one seed per case, the case rebuilt from its seed alone.

Case k of a sweep with seed S has the seed ``case_seeds(N, S)[k]`` (a child of
``numpy.random.SeedSequence(S).spawn(N)``); :func:`make_case` draws the whole case from it (the
distributions are in :mod:`crossval.studies.sweep`'s docstring).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from crossval.foundations.params import PAPER, RobotParams

#: Default sweep seed and horizon (s).
DEFAULT_SEED = 20161
DEFAULT_T_END = 1.0
#: Nominal sample spacing of every trajectory (s): n_samples = round(t_end / spacing) + 1 (at
#: least 3), so the spacing is t_end / (n_samples - 1), this one when t_end is a multiple of it.
SAMPLE_SPACING = 0.01
#: Rejection bound on |sin theta| of the random initial orientation.
MIN_SIN_THETA = 0.3
MAX_ROLL_SPEED = math.pi / 2  #: R/s
MAX_SPIN = 1.0  #: rad/s about the vertical
MAX_PENDULUM_RATE = 0.5  #: rad/s
MAX_TORQUE = 0.3
MAX_DAMPING = 0.05
MASS_LEVELS = (0.125, 0.25, 0.5)
ROD_LEVELS = (0.5, 0.65, math.sqrt(2.0 / 3.0))
BOB_INERTIA_LEVELS = (PAPER.bob_inertia, 1e-4)

_Q_NAMES = ("phi", "theta", "psi", "x", "y", "a1", "a2", "a3", "a4")


@dataclass(frozen=True)
class Case:
    """One random case: a pure, picklable description (tuples and floats only).

    Attributes:
        seed: the case's own seed (:func:`make_case` rebuilds the case from it).
        q0: (9,) initial paper coordinates [phi, theta, psi, x, y, a1..a4].
        omega: (3,) initial world angular velocity of the shell (rad/s); the centre's velocity
            follows from rolling without slipping.
        alpha_d: (4,) initial pendulum rates (rad/s).
        tau: (4,) constant motor torques.
        t_end: horizon (s).
        m, r_p, bob_inertia: robot parameters (the paper preset's unless varied).
        b_motor, b_roll: damping (paper Eq. 30).
        index: position in its sweep (-1 when built by hand).
    """

    seed: int
    q0: tuple
    omega: tuple
    alpha_d: tuple
    tau: tuple
    t_end: float = DEFAULT_T_END
    m: float = PAPER.m
    r_p: float = PAPER.r_p
    bob_inertia: float = PAPER.bob_inertia
    b_motor: float = 0.0
    b_roll: float = 0.0
    index: int = -1

    @property
    def params(self) -> RobotParams:
        """The robot: the paper preset with this case's variations and damping."""
        if (self.m, self.r_p, self.bob_inertia) == (PAPER.m, PAPER.r_p, PAPER.bob_inertia):
            base = PAPER
        else:
            base = PAPER.replace(name="sweep", m=self.m, r_p=self.r_p, bob_inertia=self.bob_inertia)
        if self.b_motor or self.b_roll:
            return base.replace(b_motor=self.b_motor, b_roll=self.b_roll)
        return base

    @property
    def qd0(self) -> np.ndarray:
        """(9,) initial paper rates: Euler rates from E_W^-1 omega, (xd, yd) = R (w_y, -w_x)."""
        from crossval.foundations.conventions import euler_rates_to_world_omega_matrix

        q0 = np.asarray(self.q0, dtype=float)
        w = np.asarray(self.omega, dtype=float)
        e_d = np.linalg.solve(euler_rates_to_world_omega_matrix(q0[0], q0[1]), w)
        R = PAPER.R
        return np.concatenate([e_d, [R * w[1], -R * w[0]], np.asarray(self.alpha_d, dtype=float)])

    @property
    def initial(self) -> tuple[np.ndarray, np.ndarray]:
        """(q0, qd0) as arrays: the initial state every model starts from."""
        return np.asarray(self.q0, dtype=float), self.qd0

    @property
    def varied(self) -> bool:
        return self.params.name != "paper"

    @property
    def damped(self) -> bool:
        return bool(self.b_motor or self.b_roll)

    @property
    def kind(self) -> str:
        """"free" (no torque) or "torque": the tolerance table's case key."""
        return "torque" if any(self.tau) else "free"

    @property
    def n_samples(self) -> int:
        return max(3, round(self.t_end / SAMPLE_SPACING) + 1)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    def columns(self) -> dict:
        """Flat case columns for the results table."""
        out = {"case": self.index, "seed": self.seed, "t_end": self.t_end, "kind": self.kind}
        out.update({f"q0_{n}": v for n, v in zip(_Q_NAMES, self.q0)})
        out.update({f"omega_{c}": v for c, v in zip("xyz", self.omega)})
        out.update({f"alpha_d{i + 1}": v for i, v in enumerate(self.alpha_d)})
        out.update({f"tau{i + 1}": v for i, v in enumerate(self.tau)})
        out.update(roll_speed=PAPER.R * math.hypot(self.omega[0], self.omega[1]),
                   m=self.m, r_p=self.r_p, bob_inertia=self.bob_inertia,
                   b_motor=self.b_motor, b_roll=self.b_roll, varied=self.varied)
        return out


def case_seeds(n: int, seed: int) -> list[int]:
    """The n case seeds of a sweep: one 63-bit integer per SeedSequence(seed).spawn(n) child
    (63 bits: fits a signed 64-bit column)."""
    return [int(c.generate_state(1, np.uint64)[0]) >> 1
            for c in np.random.SeedSequence(seed).spawn(n)]


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    from crossval.foundations.conventions import quat_wxyz_to_matrix

    q = rng.normal(size=4)
    return quat_wxyz_to_matrix(q / np.linalg.norm(q))  # uniform on SO(3) (Haar)


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    """q0 (9,): a uniform rotation with |sin theta| >= MIN_SIN_THETA, x, y, pendulum angles."""
    from crossval.foundations.conventions import matrix_to_euler_zxz

    while True:
        eul = matrix_to_euler_zxz(_random_rotation(rng))
        if abs(math.sin(eul[1])) >= MIN_SIN_THETA:
            break
    return np.concatenate([eul, rng.uniform(-2.0, 2.0, 2), rng.uniform(-math.pi, math.pi, 4)])


def _random_omega(rng: np.random.Generator) -> tuple[float, float, float]:
    """Rolling toward (cos h, sin h) at speed v, (xd, yd) = R (w_y, -w_x), plus a spin."""
    speed = rng.uniform(0.0, MAX_ROLL_SPEED)
    heading = rng.uniform(-math.pi, math.pi)
    w_x, w_y = -speed * math.sin(heading) / PAPER.R, speed * math.cos(heading) / PAPER.R
    return w_x, w_y, rng.uniform(-MAX_SPIN, MAX_SPIN)


def make_case(case_seed: int, t_end: float = DEFAULT_T_END, index: int = -1) -> Case:
    """The random case of a seed (:mod:`crossval.studies.sweep`'s docstring: the
    distributions). The draws come in a fixed order, so a seed always gives the same case."""
    rng = np.random.default_rng(int(case_seed))
    q0 = _random_pose(rng)
    omega = _random_omega(rng)
    alpha_d = tuple(rng.uniform(-MAX_PENDULUM_RATE, MAX_PENDULUM_RATE, 4))
    free = rng.uniform() < 0.2
    tau = rng.uniform(-MAX_TORQUE, MAX_TORQUE, 4) * (rng.uniform(size=4) >= 0.3)
    if free:
        tau = np.zeros(4)
    damp = rng.uniform(0.0, MAX_DAMPING, 2) * (rng.uniform(size=2) < 0.5)
    m, r_p, bob_inertia = PAPER.m, PAPER.r_p, PAPER.bob_inertia
    if rng.uniform() < 0.5:
        m = float(rng.choice(MASS_LEVELS))
        r_p = float(ROD_LEVELS[rng.integers(len(ROD_LEVELS))])
        bob_inertia = float(rng.choice(BOB_INERTIA_LEVELS))
    return Case(seed=int(case_seed), q0=tuple(float(v) for v in q0),
                omega=tuple(float(v) for v in omega), alpha_d=tuple(float(v) for v in alpha_d),
                tau=tuple(float(v) + 0.0 for v in tau), t_end=float(t_end), m=m, r_p=r_p,
                bob_inertia=bob_inertia, b_motor=float(damp[0]), b_roll=float(damp[1]), index=index)


def make_cases(n: int, seed: int = DEFAULT_SEED, t_end: float = DEFAULT_T_END) -> list[Case]:
    """The n cases of a sweep, in order (case k has index k)."""
    return [make_case(s, t_end, k) for k, s in enumerate(case_seeds(n, seed))]
