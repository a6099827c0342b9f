"""The suite's own models as oracle :class:`~crossval.oracle.Implementation` objects.

Factories (no arguments, for ``--crossval-impl=crossval.oracle.adapters:pinocchio``):
:func:`lagrangian`, :func:`pinocchio`, :func:`mujoco`, :func:`pybullet`.
"""

from __future__ import annotations

import numpy as np

from crossval import lagrangian as _lag
from crossval.foundations.params import PAPER


class LagrangianImplementation:
    """crossval.lagrangian behind the oracle protocol (every optional method)."""

    name = "lagrangian"

    def __init__(self, params=PAPER):
        self.params = params

    def mass_matrix(self, q):
        return _lag.mass_matrix(q, self.params)

    def bias(self, q, qd):
        return _lag.coriolis(q, qd, self.params) + _lag.gravity(q, self.params)

    def gravity(self, q):
        return _lag.gravity(q, self.params)

    def energy(self, q, qd):
        return _lag.energy(q, qd, self.params)

    def constraint_matrix(self, q):
        return _lag.constraint_matrix(q, self.params)

    def simulate(self, scenario, t):
        t = np.asarray(t, dtype=float)
        tr = _lag.simulate(scenario, t_end=float(t[-1]), t_eval=t, params=self.params)
        return np.hstack([tr.q, tr.qd])


class EngineImplementation:
    """An engine adapter (crossval.engines) behind the oracle protocol.

    M, bias and gravity come from the adapter; ``simulate`` runs the adapter's own simulator
    on linspace(0, t[-1], len(t)) (the oracle's grids are uniform). Energy: 1/2 qd^T M qd plus
    the engine's potential energy where the adapter exposes it (Pinocchio, MuJoCo). Constraint:
    Pinocchio's contact Jacobian mapped to paper rates.
    """

    def __init__(self, engine_name: str, params=PAPER):
        from crossval.engines import get_engine

        self.engine = get_engine(engine_name, params)
        self.name = engine_name
        self.params = params
        if engine_name == "pinocchio":
            self.energy = self._energy_pinocchio
            self.constraint_matrix = self._constraint_pinocchio
        elif engine_name == "mujoco":
            self.energy = self._energy_mujoco

    def mass_matrix(self, q):
        return self.engine.mass_matrix(q)

    def bias(self, q, qd):
        return self.engine.bias(q, qd)

    def gravity(self, q):
        return self.engine.gravity(q)

    def simulate(self, scenario, t):
        t = np.asarray(t, dtype=float)
        if not np.allclose(t, np.linspace(0.0, t[-1], len(t)), rtol=0, atol=1e-12):
            raise ValueError("EngineImplementation.simulate needs a uniform grid from 0")
        tr = self.engine.simulate(scenario, t_end=float(t[-1]), n_samples=len(t))
        return np.hstack([tr.q, tr.qd])

    def _energy_pinocchio(self, q, qd):
        import pinocchio as pin

        e = self.engine
        qp = e._paper_q(np.asarray(q, dtype=float))
        U = pin.computePotentialEnergy(e.model, e.data, qp)
        return 0.5 * qd @ e.mass_matrix(q) @ qd + U

    def _constraint_pinocchio(self, q):
        e = self.engine
        qf, _ = e.floating_state(q, np.zeros(9))
        cols = [e.floating_state(q, np.eye(9)[k])[1] for k in range(9)]
        V = np.array(cols).T  # (10, 9): free-flyer velocity of each paper rate
        _, _, _, J = e.rolling_accelerations(qf, np.zeros(e.fmodel.nv), np.zeros(e.fmodel.nv))
        return J[:2] @ V

    def _energy_mujoco(self, q, qd):
        import mujoco

        e = self.engine
        e.set_state(np.asarray(q, dtype=float), np.asarray(qd, dtype=float))
        mujoco.mj_forward(e.model, e.data)
        mujoco.mj_energyPos(e.model, e.data)
        mujoco.mj_energyVel(e.model, e.data)
        return float(e.data.energy[0] + e.data.energy[1])


def lagrangian():
    return LagrangianImplementation()


def pinocchio():
    return EngineImplementation("pinocchio")


def mujoco():
    return EngineImplementation("mujoco")


def pybullet():
    """PyBullet: exact M, bias, G; its first-order impulse contact (measured <= 5e-3 R over 5 s)
    does not meet oracle_trajectory (1e-4), so its trajectory checks fail by design."""
    return EngineImplementation("pybullet")
