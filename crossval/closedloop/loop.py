"""The closed loop: one driver for every model, so that the controller code, the sensors and the
zero-order hold are the same everywhere.

Timing, with control period T = 1 / rate_hz and IMU window h (< T):

    t = 0:            the plant at (q0, qd0); the first period's torque is 0 (no tick yet)
    for k = 1..n:     advance(tau_k-1 + d_k-1, T - h); before = state()
                      advance(tau_k-1 + d_k-1, h);     now = state()        (t_k = k T)
                      obs_k = sensors.measure(before, now); tau_k = controller(obs_k)

tau_k is held for the period [t_k, t_k+1) (zero-order hold); d_k is the scenario's disturbance
torque over that period (unknown to the controller). The run records, per tick, the state, the
observation and the command.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from crossval.closedloop.sensors import Observation, Sensors, SensorSpec
from crossval.errors import CrossvalError, ParameterError


@dataclass
class ClosedLoopRun:
    """A closed-loop run of one model, sampled at the control ticks t_k = k T, k = 0..n.

    Attributes:
        model, scenario: names.
        t: (n+1,) tick times (s).
        W_p, W_v: (n+1, 3) centre position and velocity (world). W_R_B: (n+1, 3, 3).
        B_omega: (n+1, 3). alpha, alpha_d: (n+1, 4).
        obs: (n+1, 17) the observations (:meth:`Observation.vector`); row 0 is NaN (no tick).
        tau: (n+1, 4) the command issued at each tick (row 0: the zero first command).
        settings: the plant's settings, the sensor spec, the control rate.
        meta: wall time; ``stopped``: None, or the one-line reason the run ended early (a
            gimbal lock of the Lagrangian's coordinates, an engine failure) at ``t[-1]``.
    """

    model: str
    scenario: str
    t: np.ndarray
    W_p: np.ndarray
    W_v: np.ndarray
    W_R_B: np.ndarray
    B_omega: np.ndarray
    alpha: np.ndarray
    alpha_d: np.ndarray
    obs: np.ndarray
    tau: np.ndarray
    settings: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    @property
    def stopped(self) -> str | None:
        return self.meta.get("stopped")


def zero_disturbance(t: float) -> np.ndarray:
    return np.zeros(4)


def run_closed_loop(plant, controller, *, params, W_R_B0, t_end: float,
                    disturbance=zero_disturbance, sensors: SensorSpec | None = None,
                    g_W=None, model_name: str = "", scenario: str = "") -> ClosedLoopRun:
    """Drive ``plant`` with ``controller`` for ``t_end`` s (module docstring). A failure of the
    plant part-way (CrossvalError) ends the run at the last tick and is recorded in
    ``meta["stopped"]``; the ticks before it are kept."""
    sensors = sensors or SensorSpec()
    rate = getattr(controller, "rate_hz", None)
    if not (isinstance(rate, (int, float)) and np.isfinite(rate) and rate > 0):
        raise ParameterError(f"controller.rate_hz: {rate!r} must be a number > 0")
    T = 1.0 / float(rate)
    h = sensors.imu_window
    if not h < T:
        raise ParameterError(f"sensors.imu_window: {h:g} s must be shorter than the control "
                             f"period {T:g} s")
    n = int(round(t_end * rate))
    if n < 1 or abs(n * T - t_end) > 1e-9 * t_end:
        raise ParameterError(f"t_end: {t_end!r} must be a whole number of control periods "
                             f"({T:g} s)")
    g_W = np.array([0.0, 0.0, -params.g]) if g_W is None else np.asarray(g_W, dtype=float)
    sens = Sensors(sensors, params.R, g_W)
    controller.reset(params, np.asarray(W_R_B0, dtype=float))
    rec = _Recorder(n + 1)
    rec.add(0, plant.state(), None, np.zeros(4))
    tau, stopped = np.zeros(4), None
    start = time.perf_counter()
    for k in range(1, n + 1):
        applied = tau + _disturbance(disturbance, (k - 1) * T)
        try:
            plant.advance(applied, T - h)
            before = plant.state()
            plant.advance(applied, h)
            now = plant.state()
        except CrossvalError as exc:
            stopped = str(exc)
            break
        obs = sens.measure(before, now)
        tau = np.asarray(controller(obs), dtype=float).reshape(4)
        if not np.all(np.isfinite(tau)):
            raise CrossvalError(f"controller: non-finite torque {tau.tolist()} at t = {now.t:.6g} s")
        rec.add(k, now, obs, tau)
    wall = time.perf_counter() - start
    return rec.run(model_name, scenario,
                   settings={**plant.settings(), "control_rate_hz": float(rate),
                             "sensors": sensors.as_dict(), "gravity": g_W.tolist()},
                   meta={"wall_time_s": wall, "stopped": stopped})


def _disturbance(fn, t: float) -> np.ndarray:
    d = np.asarray(fn(t), dtype=float).reshape(4)
    if not np.all(np.isfinite(d)):
        raise ParameterError(f"disturbance: non-finite torque at t = {t:.6g} s")
    return d


class _Recorder:
    def __init__(self, n: int):
        self.n, self.k = n, 0
        self.t = np.full(n, np.nan)
        self.W_p, self.W_v, self.B_omega = (np.full((n, 3), np.nan) for _ in range(3))
        self.W_R_B = np.full((n, 3, 3), np.nan)
        self.alpha, self.alpha_d, self.tau = (np.full((n, 4), np.nan) for _ in range(3))
        self.obs = np.full((n, 17), np.nan)

    def add(self, k: int, s, obs: Observation | None, tau: np.ndarray) -> None:
        self.t[k], self.W_p[k], self.W_v[k], self.W_R_B[k] = s.t, s.W_p, s.W_v, s.W_R_B
        self.B_omega[k], self.alpha[k], self.alpha_d[k] = s.B_omega, s.alpha, s.alpha_d
        if obs is not None:
            self.obs[k] = obs.vector()
        self.tau[k] = tau
        self.k = k + 1

    def run(self, model: str, scenario: str, settings: dict, meta: dict) -> ClosedLoopRun:
        k = self.k
        return ClosedLoopRun(model, scenario, self.t[:k], self.W_p[:k], self.W_v[:k],
                             self.W_R_B[:k], self.B_omega[:k], self.alpha[:k],
                             self.alpha_d[:k], self.obs[:k], self.tau[:k], settings, meta)
