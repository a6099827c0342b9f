"""The simulated sensors every model provides, in the same way: one definition, applied to each
model's :class:`~crossval.foundations.conventions.FloatingState`.

At a control tick t_k the sensors read:

* **encoders**: the pendulum angles a (4,) and rates a_dot (4,) relative to the shell (rad,
  rad/s);
* **gyro**: the shell's angular velocity in the body frame, B_omega (3,) (rad/s);
* **accelerometer** at the body-fixed mounting point r_B (:data:`IMU_OFFSET` R by default): the
  specific force in the body frame at t_k,

      f_B = W_R_B(t_k)^T ( (v_p(t_k) - v_p(t_k - h)) / h  -  g_W ),
      v_p = W_v + W_omega x (W_R_B r_B),

  the mean acceleration of the mounting point over the IMU's last window h (:data:`IMU_WINDOW`,
  a delta-velocity IMU), gravity removed (a resting robot reads +g up, along -g_W). This is
  exactly computable from two states of any model, so an exact model's reading is exact and a
  contact engine's reading carries its contact's vertical motion (penetration, chatter);
* **tracker**: the shell centre's position W_p (3,), as an external tracker gives it.

Noise is optional: zero-mean Gaussian with the standard deviations of :class:`SensorSpec`, drawn
from ``numpy.random.default_rng(seed)`` in a fixed order (encoders, rates, gyro, accelerometer,
tracker) so the same seed gives the same noise on every model.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from crossval.errors import ParameterError
from crossval.foundations.conventions import FloatingState

#: The accelerometer's mounting point in shell radii, body frame: off every axis so that the
#: centripetal and angular-acceleration terms all show.
IMU_OFFSET = (0.2, 0.1, 0.3)
#: The accelerometer's averaging window (s): a whole number of every built-in engine's steps.
IMU_WINDOW = 1e-3


@dataclass(frozen=True)
class SensorSpec:
    """Where the IMU sits and how noisy each channel is (all noise off by default).

    Attributes:
        imu_offset: (3,) accelerometer position in the body frame, in shell radii.
        imu_window: accelerometer window h (s), > 0.
        encoder_std, encoder_rate_std, gyro_std, accel_std, tracker_std: noise standard
            deviations (rad, rad/s, rad/s, length/s^2, length), >= 0.
        seed: the noise generator's seed.
    """

    imu_offset: tuple = IMU_OFFSET
    imu_window: float = IMU_WINDOW
    encoder_std: float = 0.0
    encoder_rate_std: float = 0.0
    gyro_std: float = 0.0
    accel_std: float = 0.0
    tracker_std: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        off = np.asarray(self.imu_offset, dtype=float)
        if off.shape != (3,) or not np.all(np.isfinite(off)):
            raise ParameterError(f"imu_offset: expected 3 finite numbers, got {self.imu_offset!r}")
        if not (np.isfinite(self.imu_window) and self.imu_window > 0):
            raise ParameterError(f"imu_window: {self.imu_window!r} must be a number > 0")
        for name in ("encoder_std", "encoder_rate_std", "gyro_std", "accel_std", "tracker_std"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                raise ParameterError(f"{name}: {v!r} must be a number >= 0")

    @property
    def noisy(self) -> bool:
        return any((self.encoder_std, self.encoder_rate_std, self.gyro_std, self.accel_std,
                    self.tracker_std))

    def as_dict(self) -> dict:
        return {**asdict(self), "imu_offset": list(self.imu_offset)}


@dataclass
class Observation:
    """What the controller sees at a tick (all in the frames of the module docstring)."""

    t: float
    alpha: np.ndarray
    alpha_d: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    tracker: np.ndarray
    channels: dict = field(default_factory=dict, repr=False)

    def vector(self) -> np.ndarray:
        """(17,) [alpha, alpha_d, gyro, accel, tracker]: the row a log file holds."""
        return np.concatenate([self.alpha, self.alpha_d, self.gyro, self.accel, self.tracker])


#: The channels of :meth:`Observation.vector`, in order, with their units.
CHANNELS = (("encoder", 4, "rad"), ("encoder_rate", 4, "rad/s"), ("gyro", 3, "rad/s"),
            ("accel", 3, "length/s^2"), ("tracker", 3, "length"))


def specific_force(before: FloatingState, now: FloatingState, r_B: np.ndarray,
                   g_W: np.ndarray) -> np.ndarray:
    """f_B (3,) of the module docstring from the states at t_k - h and t_k."""
    h = now.t - before.t
    if not h > 0:
        raise ParameterError(f"accelerometer: window {h!r} s at t = {now.t:.6g} s must be > 0")
    a_p = (now.point_velocity(r_B) - before.point_velocity(r_B)) / h
    return now.W_R_B.T @ (a_p - np.asarray(g_W, dtype=float))


class Sensors:
    """The sensors of one run: ``measure(before, now)`` gives the :class:`Observation` at
    ``now.t`` (``before`` is the state one IMU window earlier)."""

    def __init__(self, spec: SensorSpec, R: float, g_W: np.ndarray):
        self.spec = spec
        self.r_B = R * np.asarray(spec.imu_offset, dtype=float)
        self.g_W = np.asarray(g_W, dtype=float)
        self.rng = np.random.default_rng(spec.seed)

    def measure(self, before: FloatingState, now: FloatingState) -> Observation:
        s = self.spec
        parts = [now.alpha.copy(), now.alpha_d.copy(), now.B_omega.copy(),
                 specific_force(before, now, self.r_B, self.g_W), now.W_p.copy()]
        if s.noisy:
            stds = (s.encoder_std, s.encoder_rate_std, s.gyro_std, s.accel_std, s.tracker_std)
            parts = [p + std * self.rng.standard_normal(p.shape) for p, std in zip(parts, stds)]
        return Observation(now.t, *parts)
