"""Plants (:class:`~crossval.engines.base.PlantBase`) for the closed loop: the hand-derived
Lagrangian's here; every engine adapter with ``capabilities.closed_loop`` makes its own with
``closed_loop_plant(q0, qd0)``. :func:`open_plant` gives either by model name."""

from __future__ import annotations

import math

import numpy as np

from crossval.engines.base import PlantBase, as_vector
from crossval.errors import CrossvalError, ParameterError, SingularConfiguration
from crossval.foundations.conventions import FloatingState
from crossval.foundations.params import RobotParams

LAGRANGIAN = "lagrangian"


class LagrangianPlant(PlantBase):
    """The paper's nine equations (KKT with the two rolling rows, :mod:`crossval.lagrangian`)
    integrated by scipy's DOP853 at the Lagrangian's DEFAULT_RTOL and DEFAULT_ATOL over each
    ``advance``, the torque constant. Its state is the paper's (q, qd): it stops with
    SingularConfiguration (naming the time) at gimbal lock of the z-x-z angles."""

    name = LAGRANGIAN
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


def open_plant(model, params: RobotParams, q0: np.ndarray, qd0: np.ndarray,
               **options) -> PlantBase:
    """The plant of ``model``: "lagrangian" or an engine adapter (an object with
    ``closed_loop_plant``); ``options`` go to the engine's ``closed_loop_plant`` (the built-in
    contact engines take ``dt``; MuJoCo also ``integrator``, Drake its contact settings)."""
    if model == LAGRANGIAN:
        if options:
            raise ParameterError(f"lagrangian plant: no options ({', '.join(options)})")
        return LagrangianPlant(params, q0, qd0)
    return model.closed_loop_plant(q0, qd0, **options)
