"""Adapters with one planted bug each, for the mutation score and the sweep's planted failures.

They live beside the adapters because each plants its bug in one adapter's conventions (the
place such a bug would really be written). :func:`mutant` builds one by its mistake name from
:mod:`crossval.checks.mistake_catalogue`; the engine package is imported only then.
"""

from __future__ import annotations

import numpy as np

from crossval.engines import engine_class
from crossval.foundations.conventions import (
    paper_to_floating,
    paper_velocity_jacobian,
    paper_velocity_jacobian_dot,
    wxyz_to_xyzw,
)

#: mistake name -> (engine whose adapter is mutated, builder of the subclass)
_BUILDERS: dict = {}


def _register(mistake: str, engine: str):
    def deco(fn):
        _BUILDERS[mistake] = (engine, fn)
        return fn
    return deco


@_register("quaternion_x_first", "mujoco")
def _quat_x_first(base):
    class QuatXFirst(base):
        """Writes the free joint's quaternion as (x, y, z, w) where MuJoCo expects (w, x, y, z)."""

        def set_state(self, q, qd):
            super().set_state(q, qd)
            sl = slice(self._free_q + 3, self._free_q + 7)
            self.data.qpos[sl] = wxyz_to_xyzw(self.data.qpos[sl].copy())
    return QuatXFirst


@_register("world_body_velocity", "mujoco")
def _world_omega(base):
    class WorldOmega(base):
        """Writes the world-frame angular velocity where MuJoCo expects the body-frame one."""

        def set_state(self, q, qd):
            super().set_state(q, qd)
            f = paper_to_floating(q, qd, self.params.R)
            self.data.qvel[self._free_v + 3:self._free_v + 6] = f["W_omega"]
    return WorldOmega


@_register("missing_coriolis", "mujoco")
def _no_coriolis(base):
    class NoCoriolisMap(base):
        """Drops the velocity map's Coriolis term T^T M Tdot qd from the paper-coordinate bias."""

        def bias(self, q, qd):
            q, qd = np.asarray(q, float), np.asarray(qd, float)
            T, Td = paper_velocity_jacobian(q), paper_velocity_jacobian_dot(q, qd)
            return super().bias(q, qd) - T.T @ self.floating_mass_matrix(q) @ (Td @ qd)
    return NoCoriolisMap


@_register("flipped_rolling_sign", "pinocchio")
def _flipped_rolling(base):
    class FlippedRolling(base):
        """Rolling constraint at the top of the shell: the sign of R in the no-slip rows flipped."""

        CONTACT_OFFSET = +1.0
    return FlippedRolling


def mutant_engine(mistake: str) -> str:
    """The engine whose adapter a mutant mistake plants its bug in."""
    return _BUILDERS[mistake][0]


def mutant_names() -> tuple[str, ...]:
    return tuple(_BUILDERS)


def mutant(mistake: str, params, files=None):
    """An adapter with ``mistake`` planted (EngineNotAvailable if its engine does not load)."""
    engine, build = _BUILDERS[mistake]
    cls = build(engine_class(engine))
    return cls(params, files=files)
