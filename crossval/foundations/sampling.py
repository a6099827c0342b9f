"""The one seeded sampler of paper configurations used by every check, the oracle and the sweep.

:func:`random_configurations` draws n (q, qd) pairs from ``numpy.random.default_rng(seed)``:
phi, psi uniform in [-pi, pi), theta uniform in [margin, pi - margin] (away from the gimbal lock
of the paper's z-x-z angles), x, y uniform in [-2, 2] R, pendulum angles uniform in [-pi, pi),
qd standard normal (9,). The same seed gives the same configurations on every machine.
"""

from __future__ import annotations

import math

import numpy as np

#: Theta stays this far (rad) from 0 and pi.
THETA_MARGIN = 0.2


def random_paper_q(rng: np.random.Generator, theta_margin: float = THETA_MARGIN) -> np.ndarray:
    """One paper configuration q (9,) drawn from ``rng`` (see the module docstring)."""
    return np.concatenate([
        rng.uniform(-math.pi, math.pi, 1), rng.uniform(theta_margin, math.pi - theta_margin, 1),
        rng.uniform(-math.pi, math.pi, 1), rng.uniform(-2.0, 2.0, 2),
        rng.uniform(-math.pi, math.pi, 4)])


def random_configurations(n: int, seed: int, theta_margin: float = THETA_MARGIN
                          ) -> list[tuple[np.ndarray, np.ndarray]]:
    """n seeded (q (9,), qd (9,)) pairs (see the module docstring for the distribution)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = random_paper_q(rng, theta_margin)
        out.append((q, rng.normal(size=9)))
    return out
