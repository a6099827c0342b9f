"""The hand-derived Lagrangian (:mod:`crossval.lagrangian`) as a registered model: the exact
reference every check compares against (``capabilities.reference``).

It is registered like an engine (:data:`crossval.engines.BUILTIN_MODELS`) and used through the
same interface (``simulate``, ``closed_loop_plant``, ``capabilities``), so that callers choose
it by what it is for, never by its name; its ``reference`` capability keeps it out of
:func:`crossval.engines.engine_names` (the engines compared with it). Importing this module
does not import :mod:`crossval.lagrangian` (scipy): its methods do, on first use.
"""

from __future__ import annotations

import math

import numpy as np

from crossval.engines.base import (
    AdapterBase,
    Capabilities,
    ModelFacts,
    PlantBase,
    as_vector,
    expected_facts,
)
from crossval.errors import CrossvalError, ParameterError, SingularConfiguration
from crossval.foundations.conventions import FloatingState, euler_zxz_to_matrix
from crossval.foundations.params import PAPER, RobotParams

NAME = "lagrangian"


class LagrangianEngine(AdapterBase):
    """The paper's nine equations (KKT with the two rolling rows), integrated by DOP853 at
    :data:`crossval.lagrangian.DEFAULT_RTOL`: ``simulate`` is :func:`crossval.lagrangian.simulate`
    with this adapter's params."""

    name = NAME
    capabilities = Capabilities(exact_rolling=True, reference=True, energy=True,
                                constraint_matrix=True, locked_runs=True, closed_loop=True,
                                gimbal_lock=True, color="#222222", linestyle="-",
                                notes=("the exact reference",))

    def __init__(self, params: RobotParams = PAPER, files=None):
        self.params = params  # the Lagrangian needs no model files

    def facts(self, alpha) -> ModelFacts:
        return expected_facts(self.params, np.asarray(alpha, dtype=float))

    def shell_pose(self, q):
        q = np.asarray(q, dtype=float)
        return np.array([q[3], q[4], self.params.R]), euler_zxz_to_matrix(*q[:3])

    def mass_matrix(self, q):
        from crossval import lagrangian

        return lagrangian.mass_matrix(q, self.params)

    def bias(self, q, qd):
        from crossval import lagrangian

        return lagrangian.coriolis(q, qd, self.params) + lagrangian.gravity(q, self.params)

    def gravity(self, q):
        from crossval import lagrangian

        return lagrangian.gravity(q, self.params)

    def energy(self, q, qd):
        from crossval import lagrangian

        return lagrangian.energy(q, qd, self.params)

    def constraint_matrix(self, q):
        from crossval import lagrangian

        return lagrangian.constraint_matrix(q, self.params)

    def simulate(self, initial, t_end=None, *, tau=None, dt=None, n_samples=501, **overrides):
        """:func:`crossval.lagrangian.simulate` with this adapter's params (``overrides``: its
        keyword options, e.g. ``locked``, ``gravity``, ``rtol``)."""
        from crossval import lagrangian

        return lagrangian.simulate(initial, t_end, tau, params=self.params, dt=dt,
                                   n_samples=n_samples, **overrides)

    def closed_loop_plant(self, q0: np.ndarray, qd0: np.ndarray, **options) -> LagrangianPlant:
        """The Lagrangian's plant at paper (q0, qd0); it takes no options."""
        if options:
            raise ParameterError(f"{NAME} plant: no options ({', '.join(options)})")
        return LagrangianPlant(self.params, q0, qd0)

    def settings(self) -> dict:
        from crossval import lagrangian

        return {"integrator": "DOP853", "rtol": lagrangian.DEFAULT_RTOL,
                "atol": lagrangian.DEFAULT_ATOL}

    def versions(self) -> dict[str, str]:
        return {}  # crossval's own code: crossval's version covers it


class LagrangianPlant(PlantBase):
    """The paper's nine equations (KKT with the two rolling rows, :mod:`crossval.lagrangian`)
    integrated by scipy's DOP853 at the Lagrangian's DEFAULT_RTOL and DEFAULT_ATOL over each
    ``advance``, the torque constant. Its state is the paper's (q, qd): it stops with
    SingularConfiguration (naming the time) at gimbal lock of the z-x-z angles."""

    name = NAME
    dt = 0.0

    def __init__(self, params: RobotParams, q0: np.ndarray, qd0: np.ndarray):
        from crossval import lagrangian as lg

        self._lg = lg
        self.params = params
        gen = lg._gen("corrected")
        P = lg._ptuple(params)
        q0, qd0 = as_vector(q0, 9, "q0"), as_vector(qd0, 9, "qd0")
        qd0 = lg._project_velocity(gen, q0, qd0, P)
        self._prob = lg._Problem(gen, P, params, "kkt", np.zeros(4), None)
        self._y = np.concatenate([q0, qd0, [0.0]])
        self._t = 0.0
        self.nfev = 0

    def advance(self, tau, duration: float) -> None:
        """DOP853 (scipy's stepper, no dense output) from the held state over ``duration`` with
        the torque constant, from scipy's own first step. (Starting each advance with the step
        the last one ended with cost more: 18 877 right-hand sides against 16 872 on the turn
        scenario, the 1-ms IMU window's short final step carried into the next 9 ms.)"""
        from scipy.integrate import DOP853

        self.steps_of(duration)
        lg = self._lg
        self._prob.tau_const = as_vector(tau, 4, "tau")
        solver = DOP853(self._prob.rhs, 0.0, self._y, duration, rtol=lg.DEFAULT_RTOL,
                        atol=lg.DEFAULT_ATOL)
        while solver.status == "running":
            solver.step()
            if abs(math.sin(solver.y[1])) < lg.SIMULATE_MIN_SIN:
                raise SingularConfiguration(
                    f"lagrangian plant: gimbal lock of the z-x-z angles between t = "
                    f"{self._t:.6g} and {self._t + duration:.6g} s (|sin theta| < "
                    f"{lg.SIMULATE_MIN_SIN:g})")
        if solver.status != "finished":
            raise CrossvalError(f"lagrangian plant: DOP853 failed at t = "
                                f"{self._t + solver.t:.6g} s")
        self.nfev += solver.nfev
        self._y = solver.y.copy()
        self._t += duration

    def state(self) -> FloatingState:
        q, qd = self._y[:9], self._y[9:18]
        if abs(math.sin(q[1])) < self._lg.SIMULATE_MIN_SIN:
            raise SingularConfiguration(f"lagrangian plant: gimbal lock at t = {self._t:.6g} s")
        return FloatingState.from_paper(q, qd, self.params.R, self._t)

    def settings(self) -> dict:
        lg = self._lg
        from crossval.lagrangian.compiled import backend

        return {"integrator": "DOP853 (scipy stepper, restarted at each advance)",
                "rtol": lg.DEFAULT_RTOL, "atol": lg.DEFAULT_ATOL, "method": "kkt",
                "variant": "corrected", "nfev": self.nfev,
                "kkt_backend": backend(self._prob.gen)}
