"""Symbolic derivation of the paper's Lagrangian (sympy) and generation of numeric code.

Steps, one function each in :mod:`crossval.lagrangian.symbolic.derivation`: :func:`transforms` (Eq. 1-6),
:func:`velocities` (Eq. 8-14), :func:`energies` (Eq. 19-27), :func:`constraints` (Eq. 28-30),
:func:`equations_of_motion` (Eq. 15-18: M, V, G), :func:`contact` (normal-force terms).
:mod:`crossval.lagrangian.symbolic.codegen` writes ``crossval/lagrangian/_generated/lagrangian_<variant>.py``.

``python -m crossval.lagrangian.symbolic`` regenerates; ``python -m crossval.lagrangian.symbolic --check`` exits 1 if
the committed files are stale. Importing this package imports sympy; ``crossval.lagrangian``
does not.
"""

from crossval.lagrangian.symbolic.derivation import (
    PARAM_NAMES,
    VARIANTS,
    constraints,
    contact,
    coordinates,
    coriolis,
    coriolis_brute_force,
    derive,
    energies,
    equations_of_motion,
    gravity,
    mass_matrix,
    mass_matrix_from_terms,
    transforms,
    velocities,
)

__all__ = [
    "PARAM_NAMES",
    "VARIANTS",
    "constraints",
    "contact",
    "coordinates",
    "coriolis",
    "coriolis_brute_force",
    "derive",
    "energies",
    "equations_of_motion",
    "gravity",
    "mass_matrix",
    "mass_matrix_from_terms",
    "transforms",
    "velocities",
]
