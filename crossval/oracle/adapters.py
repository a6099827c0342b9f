"""The suite's own models as oracle :class:`~crossval.oracle.Implementation` objects.

Factories (no arguments, for ``--crossval-impl=crossval.oracle.adapters:pinocchio``):
:func:`lagrangian`, :func:`pinocchio`, :func:`mujoco`, :func:`pybullet`.
"""

from __future__ import annotations

import numpy as np

from crossval.engines import derivatives_, get_engine, reference_engine
from crossval.foundations.params import PAPER


class _AdapterMatrices:
    """M, bias and gravity of the engine adapter ``self.engine`` (oracle protocol methods)."""

    def mass_matrix(self, q):
        return self.engine.mass_matrix(q)

    def bias(self, q, qd):
        return self.engine.bias(q, qd)

    def gravity(self, q):
        return self.engine.gravity(q)


class LagrangianImplementation(_AdapterMatrices):
    """The registered reference adapter (the hand-derived Lagrangian, crossval.lagrangian)
    behind the oracle protocol: every optional method; ``simulate`` and ``simulate_locked``
    sample at the given times (any grid)."""

    name = reference_engine()  #: the registered reference's name (its capabilities say so)

    def __init__(self, params=PAPER):
        self.params = params
        self.engine = get_engine(reference_engine(), params)

    def energy(self, q, qd):
        return self.engine.energy(q, qd)

    def constraint_matrix(self, q):
        return self.engine.constraint_matrix(q)

    def simulate(self, scenario, t):
        t = np.asarray(t, dtype=float)
        tr = self.engine.simulate(scenario, t_end=float(t[-1]), t_eval=t)
        return np.hstack([tr.q, tr.qd])

    def simulate_locked(self, q0, qd0, t, gravity=None):
        """The locked robot (known-answer checks): pendulums held by an exact constraint."""
        t = np.asarray(t, dtype=float)
        tr = self.engine.simulate((q0, qd0), float(t[-1]), t_eval=t, locked=True,
                                  gravity=gravity)
        return np.hstack([tr.q, tr.qd])


class EngineImplementation(_AdapterMatrices):
    """An engine adapter (crossval.engines) behind the oracle protocol.

    M, bias and gravity come from the adapter; ``simulate`` runs the adapter's own simulator
    on linspace(0, t[-1], len(t)) (the oracle's grids are uniform). ``energy`` and
    ``constraint_matrix`` are offered where the adapter's capabilities say it has them;
    ``acceleration_derivatives`` and ``mass_matrix_derivative`` where the engine has a
    derivatives route (:data:`crossval.engines.derivatives_.DERIVATIVES`).
    """

    def __init__(self, engine_name: str, params=PAPER):
        self.engine = get_engine(engine_name, params)
        self.name = engine_name
        self.params = params
        caps = self.engine.capabilities
        if caps.energy:
            self.energy = self.engine.energy
        if caps.constraint_matrix:
            self.constraint_matrix = self.engine.constraint_matrix
        self.kind = caps.kind
        self.friction = caps.friction
        if engine_name in derivatives_.DERIVATIVES:  # the engine's own derivatives route
            self.acceleration_derivatives = lambda q, qd, tau: derivatives_.acceleration_derivatives(
                self.engine, q, qd, tau)
            self.mass_matrix_derivative = lambda q: derivatives_.term_derivatives(
                self.engine, q, np.zeros(9))["dM"]

    def simulate(self, scenario, t):
        t = np.asarray(t, dtype=float)
        if not np.allclose(t, np.linspace(0.0, t[-1], len(t)), rtol=0, atol=1e-12):
            raise ValueError("EngineImplementation.simulate needs a uniform grid from 0")
        tr = self.engine.simulate(scenario, t_end=float(t[-1]), n_samples=len(t))
        return np.hstack([tr.q, tr.qd])

    def simulate_locked(self, q0, qd0, t, gravity=None):
        """The locked robot (known-answer checks) by the adapter's ``locked=True``."""
        t = np.asarray(t, dtype=float)
        if not np.allclose(t, np.linspace(0.0, t[-1], len(t)), rtol=0, atol=1e-12):
            raise ValueError("EngineImplementation.simulate_locked needs a uniform grid from 0")
        tr = self.engine.simulate((q0, qd0), float(t[-1]), n_samples=len(t), locked=True,
                                  gravity=gravity)
        return np.hstack([tr.q, tr.qd])


def engine(name: str) -> EngineImplementation:
    """Any registered engine (a plugin's too) behind the oracle protocol."""
    return EngineImplementation(name)


def lagrangian():
    return LagrangianImplementation()


def pinocchio():
    return EngineImplementation("pinocchio")


def mujoco():
    return EngineImplementation("mujoco")


def drake():
    """Drake: exact M, bias, G; its compliant contact is graded by the trajectory checks."""
    return EngineImplementation("drake")


def pybullet():
    """PyBullet: exact M, bias, G; its first-order impulse contact (measured <= 5e-3 R over 5 s)
    holds oracle_tier_contact (1e-3) over paper_free and paper_single, leaving it after 1.4-2.1 s
    of the 5-s runs: its trajectory checks fail at the default tier (exact) by design."""
    return EngineImplementation("pybullet")
