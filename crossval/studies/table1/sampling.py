"""Uniform sampling of the actuator positions and the eccentricity statistics over it.

Inertia about the centre of point masses m_k at p_k, plus an isotropic static inertia I_s:

    ``I(q) = sum_k m_k (|p_k|^2 1 - p_k p_k^T) + I_s 1``

and its eccentricity ``e = sqrt(1 - (I_min / I_max)^2)`` (eigenvalues of I; undefined, NaN, when
I = 0, e.g. the cable mass at the centre). Under the design's uniform actuator sampling (angles
uniform on [0, 2 pi)^k; sliders uniform on [0, R]^4; cable mass uniform in the tetrahedron) the
statistics are the mean, its Monte-Carlo standard error ``s / sqrt(n)`` (s the sample standard
deviation, ddof = 1), and the sampled extremes; samples with e undefined are dropped and counted.
"""

from __future__ import annotations

import math

import numpy as np

from crossval.studies.table1.designs import _Design

#: samples per chunk when building inertia tensors (memory bound)
CHUNK = 50_000


def inertia_tensors(design: _Design, q: np.ndarray, static: float = 0.0) -> np.ndarray:
    """sum m (|p|^2 1 - p p^T) (+ static 1) about the centre, shape (N, 3, 3)."""
    p = design.points(np.atleast_2d(q))
    # S = sum_k m_k p_k p_k^T as one batched (3 x k) @ (k x 3) product; I = (tr S + static) 1 - S
    s = np.matmul((p * design.masses[None, :, None]).transpose(0, 2, 1), p)
    out = -s
    diag = np.arange(3)
    out[:, diag, diag] += (s[:, 0, 0] + s[:, 1, 1] + s[:, 2, 2] + static)[:, None]
    return out


def eccentricity_of(inertia: np.ndarray) -> np.ndarray:
    """sqrt(1 - (I_min/I_max)^2) per tensor; NaN where I_max == 0 (no axis defined)."""
    w = np.linalg.eigvalsh(np.asarray(inertia).reshape(-1, 3, 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where(w[:, 2] > 0, w[:, 0] / np.where(w[:, 2] > 0, w[:, 2], 1.0), np.nan)
    return np.sqrt(np.clip(1.0 - r**2, 0.0, 1.0))


def sampled_eccentricity(design: _Design, rng: np.random.Generator, n_samples: int,
                         static: float = 0.0) -> tuple[dict, np.ndarray, np.ndarray]:
    """(statistics, e, q) of n_samples uniform actuator samples; e and q keep the defined samples
    only. Statistics: mean, std_error, sampled_min, sampled_max, n_samples (defined ones),
    undefined_samples."""
    q = design.sample(rng, n_samples)
    e_all = np.concatenate([eccentricity_of(inertia_tensors(design, chunk, static))
                            for chunk in np.array_split(q, max(1, n_samples // CHUNK))])
    ok = np.isfinite(e_all)
    e = e_all[ok]
    stats = {"mean": float(e.mean()),
             "std_error": float(e.std(ddof=1) / math.sqrt(e.size)) if e.size > 1 else 0.0,
             "sampled_min": float(e.min()), "sampled_max": float(e.max()),
             "n_samples": int(e.size), "undefined_samples": int((~ok).sum())}
    return stats, e, q[ok]
