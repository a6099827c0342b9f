"""What the sweep's random cases of every family share: the default seed and horizon, one seed
per case from a seed sequence, and the random robots.

A family's case k of a sweep has the seed ``spawn_seeds(N, entropy)[k]``: a child of
``numpy.random.SeedSequence(entropy).spawn(N)`` as a 63-bit integer (it fits a signed 64-bit
column), where ``entropy`` is the sweep seed itself or ``[a family's own word, sweep seed]`` (a
stream of its own). The case is rebuilt from that seed alone.

The robots: the paper preset (:data:`~crossval.foundations.params.PAPER`) or, in half of the
draws, one of the levels below (bob mass m in :data:`MASS_LEVELS` with M = 1, rod r_p in
:data:`ROD_LEVELS`, so that r_m^2 + r_p^2 <= R^2 holds, bob inertia in
:data:`BOB_INERTIA_LEVELS`): levels, not ranges, so that a worker's engine cache is reused.
"""

from __future__ import annotations

import math

import numpy as np

from crossval.foundations.params import PAPER, RobotParams

#: Default sweep seed.
DEFAULT_SEED = 20161
#: Default horizon of the cases whose horizon the sweep sets (``crossval sweep --t-end``, s).
DEFAULT_T_END = 1.0
MASS_LEVELS = (0.125, 0.25, 0.5)
ROD_LEVELS = (0.5, 0.65, math.sqrt(2.0 / 3.0))
BOB_INERTIA_LEVELS = (PAPER.bob_inertia, 1e-4)


def spawn_seeds(n: int, entropy) -> list[int]:
    """n case seeds: one 63-bit integer per child of SeedSequence(entropy).spawn(n)."""
    return [int(c.generate_state(1, np.uint64)[0]) >> 1
            for c in np.random.SeedSequence(entropy).spawn(n)]


def draw_robot(rng: np.random.Generator) -> tuple[float, float, float]:
    """(m, r_p, bob_inertia): the paper's, or (one draw < 0.5) a level of each, drawn in this
    order."""
    m, r_p, bob_inertia = PAPER.m, PAPER.r_p, PAPER.bob_inertia
    if rng.uniform() < 0.5:
        m = float(rng.choice(MASS_LEVELS))
        r_p = float(ROD_LEVELS[rng.integers(len(ROD_LEVELS))])
        bob_inertia = float(rng.choice(BOB_INERTIA_LEVELS))
    return m, r_p, bob_inertia


def robot(m: float, r_p: float, bob_inertia: float) -> RobotParams:
    """The paper preset itself, or a copy named "sweep" with these values (no damping)."""
    if (m, r_p, bob_inertia) == (PAPER.m, PAPER.r_p, PAPER.bob_inertia):
        return PAPER
    return PAPER.replace(name="sweep", m=m, r_p=r_p, bob_inertia=bob_inertia)
