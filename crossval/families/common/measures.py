"""Measures of a submission's error that the check families and the oracle's export share."""

from __future__ import annotations

import math

import numpy as np


def rowspace_distance(A, B) -> float:
    """The distance between the row spaces of two constraint matrices A, B (2, 9): the largest
    relative residual of a row of one outside the other's row space (dimensionless; inf when
    A has rank below 2 or either has a zero row)."""
    def resid(X, Y):
        P = Y.T @ np.linalg.pinv(Y @ Y.T) @ Y
        n = np.linalg.norm(X, axis=1)
        if np.any(n == 0):
            return math.inf
        return float(np.max(np.linalg.norm(X - X @ P, axis=1) / n))
    if np.linalg.matrix_rank(A, tol=1e-9 * max(np.abs(A).max(), 1e-300)) < 2:
        return math.inf
    return max(resid(A, B), resid(B, A))
