"""Elementary rotations written out by hand for the tests: the expectations the engines, the
models and the conventions module (crossval.foundations.conventions) are compared with, so
they must not come from crossval.

    rx(a) = [[1, 0, 0], [0, c, -s], [0, s, c]]
    ry(a) = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    rz(a) = [[c, -s, 0], [s, c, 0], [0, 0, 1]]          (c = cos a, s = sin a)
    zxz(q) = rz(q[0]) rx(q[1]) rz(q[2])                 (the paper's z-x-z Euler angles: W_R_B)
"""

from __future__ import annotations

import math

import numpy as np


def rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def zxz(q) -> np.ndarray:
    """W_R_B of the z-x-z Euler angles q[0], q[1], q[2] (phi, theta, psi)."""
    return rz(q[0]) @ rx(q[1]) @ rz(q[2])
