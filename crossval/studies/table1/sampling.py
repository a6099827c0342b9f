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


#: from this many tensors on, :func:`eccentricity_of` uses the closed form
#: (:func:`extreme_eigenvalues`); fewer go to LAPACK as they are
CLOSED_FORM_MIN = 1000

#: the closed form hands a tensor to LAPACK when two eigenvalues nearly coincide
#: (``1 - |cos 3 phi| < GAP_TOL``, cf. :func:`extreme_eigenvalues`) or it is nearly isotropic
#: (``p < ISO_TOL q``): there the trigonometric formula is ill-conditioned
GAP_TOL = 1e-3
ISO_TOL = 1e-3


def inertia_tensors(design: _Design, q: np.ndarray, static: float = 0.0) -> np.ndarray:
    """sum m (|p|^2 1 - p p^T) (+ static 1) about the centre, shape (N, 3, 3) (for
    :data:`CLOSED_FORM_MIN` tensors or more, summed elementwise: exactly symmetric, the entries
    within rounding of the batched product used for fewer)."""
    return inertia_from_sums(point_sums(design, q), static)


def point_sums(design: _Design, q: np.ndarray) -> np.ndarray:
    """``S = sum_k m_k p_k p_k^T`` per configuration, (N, 3, 3): the part of
    :func:`inertia_tensors` that does not depend on the static inertia."""
    p = design.points(np.atleast_2d(q))
    if p.shape[0] >= CLOSED_FORM_MIN:
        # many tensors: the six entries of S = sum_k m_k p_k p_k^T summed over the points
        # elementwise (a batched 3 x k @ k x 3 product costs a BLAS call per tensor)
        P = np.ascontiguousarray(p.transpose(2, 1, 0))  # (3, k, N)
        MP = P * design.masses[None, :, None]
        s = np.empty((p.shape[0], 3, 3))
        for i in range(3):
            for j in range(i + 1):
                s[:, i, j] = s[:, j, i] = (MP[i] * P[j]).sum(0)
    else:
        # S as one batched (3 x k) @ (k x 3) product
        s = np.matmul((p * design.masses[None, :, None]).transpose(0, 2, 1), p)
    return s


def inertia_from_sums(s: np.ndarray, static: float = 0.0) -> np.ndarray:
    """``I = (tr S + static) 1 - S`` from :func:`point_sums` S."""
    out = -s
    diag = np.arange(3)
    out[:, diag, diag] += (s[:, 0, 0] + s[:, 1, 1] + s[:, 2, 2] + static)[:, None]
    return out


def extreme_eigenvalues(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(smallest, largest eigenvalue, reliable) of each symmetric 3 x 3 tensor (N, 3, 3), by
    Smith's trigonometric closed form, vectorised (the lower triangle is used, as by
    ``eigvalsh``).

    With ``q = tr A / 3``, ``p = sqrt(|A - q 1|_F^2 / 6)`` and ``cos 3 phi = det((A - q 1) / p)
    / 2``, the eigenvalues are ``q + 2 p cos(phi + 2 pi k / 3)``. Accuracy: the absolute error is
    a few ``eps |A|`` except where the inverse cosine is ill-conditioned, ``cos 3 phi`` near
    +-1 (two eigenvalues nearly equal: the error of the non-isolated extreme grows like
    ``eps p^2 / gap``), or where ``A - q 1`` loses its digits (nearly isotropic, ``p << q``).
    ``reliable`` is False there (``1 - |cos 3 phi| < GAP_TOL`` or ``p < ISO_TOL q``), except for
    a degenerate larger pair with ``I_min / I_max < 1e-4``, where the inaccurate ``I_max`` moves
    ``sqrt(1 - (I_min/I_max)^2)`` by less than ``1e-8`` of its own relative error; for the
    others the eccentricity is within ~1e-14 relative of LAPACK's."""
    A = np.asarray(inertia, dtype=float).reshape(-1, 3, 3)
    a0, a1, a2 = A[:, 0, 0], A[:, 1, 1], A[:, 2, 2]
    b, c, d = A[:, 1, 0], A[:, 2, 0], A[:, 2, 1]
    q = (a0 + a1 + a2) / 3.0
    d0, d1, d2 = a0 - q, a1 - q, a2 - q
    p = np.sqrt((d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * (b * b + c * c + d * d)) / 6.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        x0, x1, x2, y0, y1, y2 = d0 / p, d1 / p, d2 / p, b / p, c / p, d / p
        r = 0.5 * (x0 * (x1 * x2 - y2 * y2) - y0 * (y0 * x2 - y2 * y1) + y1 * (y0 * y2 - x1 * y1))
        r = np.clip(r, -1.0, 1.0)
        phi = np.arccos(r) / 3.0
        hi = q + 2.0 * p * np.cos(phi)
        lo = q + 2.0 * p * np.cos(phi + 2.0 * math.pi / 3.0)
        small_ratio = np.abs(lo) < 1e-4 * hi
    reliable = (p >= ISO_TOL * q) & ((1.0 - np.abs(r) >= GAP_TOL) | ((r < 0) & small_ratio))
    return lo, hi, reliable & np.isfinite(lo) & np.isfinite(hi)


def _eccentricity_from(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where(hi > 0, lo / np.where(hi > 0, hi, 1.0), np.nan)
    return np.sqrt(np.clip(1.0 - r**2, 0.0, 1.0))


def eccentricity_of(inertia: np.ndarray) -> np.ndarray:
    """sqrt(1 - (I_min/I_max)^2) per tensor; NaN where I_max == 0 (no axis defined).

    The eigenvalues by LAPACK (``eigvalsh``) for fewer than :data:`CLOSED_FORM_MIN` tensors;
    for more, by the closed form :func:`extreme_eigenvalues` (some 30 times faster), LAPACK
    for the tensors it flags unreliable."""
    A = np.asarray(inertia).reshape(-1, 3, 3)
    if A.shape[0] < CLOSED_FORM_MIN:
        w = np.linalg.eigvalsh(A)
        return _eccentricity_from(w[:, 0], w[:, 2])
    lo, hi, reliable = extreme_eigenvalues(A)
    redo = ~reliable
    if redo.any():
        w = np.linalg.eigvalsh(A[redo])
        lo[redo], hi[redo] = w[:, 0], w[:, 2]
    return _eccentricity_from(lo, hi)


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
