"""The controller interface and the two reference controllers.

Interface: a controller is an object with ``rate_hz`` (its fixed control rate) and two methods,

* ``reset(params, W_R_B0)``: before a run, with the robot's parameters and the shell's initial
  orientation (the robot is started in a known pose);
* ``__call__(obs) -> tau (4,)``: the motor torques for the next control period, from the
  :class:`~crossval.closedloop.sensors.Observation` at the tick; held constant until the next
  tick (zero-order hold). It sees only the sensors, never a model's state.

Any callable with these members is a controller (a user's own plugs into every model, the
oracle and the sweep the same way).

The reference controllers shift the centre of mass with the four pendulums, as the paper's
torque-arm analysis suggests: a horizontal offset delta of the centre of mass (M_tot = M + 4 m)
from the shell centre puts the weight's moment M_tot g |delta| about the contact point, so that
for slow motion (the quasi-static rolling equation about the contact point P)

    a = M_tot g R delta / I_P,     I_P = tr(I_O) / 3 + M_tot R^2,

a the centre's horizontal acceleration along delta and I_O the robot's inertia about the shell
centre at the hanging configuration (a sphere's moment about P, the offset's small change of
I_P neglected). The layers, each run at the control rate:

1. **estimate** (:class:`Estimator`, sensors only): the orientation by integrating the gyro
   with the mean of two consecutive samples, W_R_B,k = W_R_B,k-1 exp([omega_mean]x T)
   (second order); the velocity from the rolling kinematics v = W_omega x (R e_z) (exact
   while the shell rolls without slipping; no lag, unlike differencing the tracker); the
   position from the tracker.
2. **reference and velocity command**: heading-and-speed (:class:`HeadingSpeedController`):
   the reference speed ramps up at a_plan to ``speed`` along heading h(t); v_cmd = s_ref u +
   k_line e_perp n (the cross-track term toward a commanded line), fed-forward acceleration
   a_ff = a_plan u while ramping plus s_ref h_dot n in a turn. Point to point
   (:class:`PointToPointController`): a trapezoidal reference s(t) from the first tick's
   position to the goal (a_plan up to ``speed``, a_plan down to rest); v_cmd = s_dot u +
   k_pos (p_ref - p), a_ff = s_ddot u.
3. **acceleration command**: a_cmd = a_ff + k_vel (v_cmd - v) + k_int int (v_cmd - v) dt, norm
   capped at ``a_max`` (the integral frozen while capped); the offset delta from
   :meth:`CentreOfMassShift.offset_for` (the moment about the contact point that gives the
   rolling acceleration, with the robot's whole inertia about P).
4. **pendulum angles** (:meth:`CentreOfMassShift.angles_for`): from the last tick's targets,
   three Gauss-Newton steps on H c(a) = delta (H the horizontal part, c the centre-of-mass
   offset, J = dHc/da 2 x 4); the two remaining directions lower the centre of mass (a
   null-space step). The start state hangs each bob at the lowest point of its circle
   (:meth:`CentreOfMassShift.hanging_angles`).
5. **joint torques**: PD with gravity feed-forward, tau_i = k_p wrap(a_i* - a_i) +
   k_d (a_d_i* - a_d_i) + dU/da_i (U the bobs' potential at the estimated orientation, so the
   PD needs no steady error to hold a bob off its hanging point), a_d* the change of a* over
   the last period; capped at ``tau_max``.

Gains (defaults, tuned by hand on the exact model of the paper robot at 100 Hz; see the
attribute docs): k_vel = 0.5 1/s, k_int = 0.05 1/s^2, k_line = 0.5 1/s, k_pos = 0.6 1/s,
a_max = 0.3 length/s^2, pendulum loop natural frequency 1 Hz and damping ratio 0.8 on the
bob's own inertia m r_p^2. Faster loops oscillate: the motors' reaction torques roll the shell
backwards before the shifted centre of mass rolls it forwards (a non-minimum-phase response),
and at k_vel = 0.8 or a 1.5 Hz pendulum loop the speed overshoots to 2-3 times the command.
The layer-4 step above replaced a first design (each bob at the lowest point of its circle
under a tilted virtual gravity), whose targets jumped by up to pi when a motor axis passed
the vertical.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from crossval.errors import ParameterError
from crossval.foundations.conventions import so3_exp, wrap_angle
from crossval.foundations.params import RobotParams, motor_rotations

E_Z = np.array([0.0, 0.0, 1.0])
#: Largest change of a pendulum's target angle per Gauss-Newton step (rad).
MAX_ANGLE_STEP = 0.05
#: Null-space step toward a lower centre of mass, per Gauss-Newton step (rad per unit of
#: dz_com / da in shell radii).
LOWERING_GAIN = 0.5


@dataclass(frozen=True)
class Gains:
    """The reference controllers' gains (see the module docstring).

    Attributes:
        rate_hz: control rate (Hz).
        k_vel: velocity loop gain (1/s). k_int: its integral gain (1/s^2; the integral is
            frozen while the command is capped). k_line: cross-track gain (1/s). k_pos: position gain
            of point to point (1/s).
        a_max: largest commanded acceleration (length/s^2).
        a_plan: the reference profiles' acceleration (length/s^2): the speed ramps and the
            point-to-point trapezoid; fed forward into the acceleration command.
        pendulum_hz, pendulum_zeta: natural frequency (Hz) and damping ratio of the PD on each
            pendulum, on the inertia m r_p^2: k_p = m r_p^2 (2 pi f)^2, k_d = 2 zeta m r_p^2 2 pi f.
        tau_max: torque cap per motor (force x length).
    """

    rate_hz: float = 100.0
    k_vel: float = 0.5
    k_int: float = 0.05
    k_line: float = 0.5
    k_pos: float = 0.6
    a_max: float = 0.3
    a_plan: float = 0.08
    pendulum_hz: float = 1.0
    pendulum_zeta: float = 0.8
    tau_max: float = 5.0

    def __post_init__(self) -> None:
        for name, v in asdict(self).items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParameterError(f"gains.{name}: {v!r} must be a number > 0")


class Estimator:
    """Orientation from the gyro, velocity from rolling, position from the tracker (module
    docstring, layer 1)."""

    def __init__(self, W_R_B0: np.ndarray, period: float, R: float):
        self.W_R_B = np.array(W_R_B0, dtype=float)
        self.period, self.R = period, R
        self._gyro = None

    def update(self, obs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(W_R_B, v (2,), p (2,)) at the observation's tick."""
        if self._gyro is not None:
            mean = 0.5 * (self._gyro + obs.gyro)
            self.W_R_B = self.W_R_B @ so3_exp(mean * self.period)
        self._gyro = obs.gyro.copy()
        W_w = self.W_R_B @ obs.gyro
        v = self.R * np.array([W_w[1], -W_w[0]])  # W_omega x (R e_z)
        return self.W_R_B, v, np.asarray(obs.tracker[:2], dtype=float)


class CentreOfMassShift:
    """Layers 3-5 of the module docstring: from a velocity command to motor torques."""

    def __init__(self, gains: Gains | None = None):
        self.gains = gains = gains or Gains()
        self.rate_hz = gains.rate_hz

    # -- the interface --------------------------------------------------------------------------
    def reset(self, params: RobotParams, W_R_B0: np.ndarray) -> None:
        from crossval.engines.base import expected_facts

        self.params = params
        self.period = 1.0 / self.gains.rate_hz
        self.estimator = Estimator(W_R_B0, self.period, params.R)
        self._B_R = B_R = motor_rotations()
        self._mt = params.total_mass
        # bob i at B_R_i (r_p cos a, r_p sin a, r_m) = r_p (cos a X_i + sin a Y_i) + r_m Z_i
        self._X, self._Y = params.r_p * B_R[:, :, 0], params.r_p * B_R[:, :, 1]
        self._Z = params.r_m * B_R[:, :, 2]
        self._I_iso = params.I_s + 4.0 * params.bob_inertia  # the isotropic part of I_O
        a0 = self.hanging_angles(np.asarray(W_R_B0, dtype=float), np.zeros(2))
        inertia = expected_facts(params, a0).inertia
        self.I_P = float(np.trace(inertia)) / 3.0 + self._mt * params.R ** 2
        inertia_p = params.m * params.r_p ** 2
        w = 2.0 * math.pi * self.gains.pendulum_hz
        self.k_p, self.k_d = inertia_p * w * w, 2.0 * self.gains.pendulum_zeta * inertia_p * w
        self._b = np.zeros(2)
        self._integral = np.zeros(2)
        self._a_star = None
        self.last = {}

    def velocity_command(self, t: float, p: np.ndarray, v: np.ndarray):
        """(v_cmd (2,), a_ff (2,)): the velocity command and the reference's acceleration."""
        raise NotImplementedError

    def __call__(self, obs) -> np.ndarray:
        g = self.gains
        W_R_B, v, p = self.estimator.update(obs)
        v_cmd, a_ff = self.velocity_command(obs.t, p, v)
        e = v_cmd - v
        a_cmd = a_ff + g.k_vel * e + g.k_int * (self._integral + e * self.period)
        if np.linalg.norm(a_cmd) <= g.a_max:  # no wind-up while capped
            self._integral = self._integral + e * self.period
        a_cmd = _capped(a_cmd, g.a_max)
        delta = self.offset_for(W_R_B, obs.alpha, a_cmd)
        a_star = self.angles_for(W_R_B, delta, obs.alpha if self._a_star is None
                                 else self._a_star)
        ad_star = np.zeros(4) if self._a_star is None else \
            wrap_angle(a_star - self._a_star) / self.period
        self._a_star = a_star
        tau = (self.k_p * (a_star - obs.alpha) + self.k_d * (ad_star - obs.alpha_d)
               + self.gravity_torque(W_R_B, obs.alpha))
        self.last = {"v_cmd": v_cmd, "v_est": v, "p_est": p, "a_cmd": a_cmd, "delta": delta}
        return np.clip(tau, -g.tau_max, g.tau_max)

    # -- geometry ---------------------------------------------------------------------------------
    def hanging_angles(self, W_R_B: np.ndarray, b: np.ndarray) -> np.ndarray:
        """a (4,): each bob at the lowest point of its circle for gravity along
        d = normalize(-e_z + (b, 0))."""
        d = np.array([b[0], b[1], -1.0])
        d_B = W_R_B.T @ (d / np.linalg.norm(d))
        cols = self._B_R  # (4, 3, 3): x_i = B_R_i[:, 0], y_i = B_R_i[:, 1]
        return np.arctan2(cols[:, :, 1] @ d_B, cols[:, :, 0] @ d_B)

    def offset_for(self, W_R_B: np.ndarray, alpha: np.ndarray, a_cmd: np.ndarray) -> np.ndarray:
        """delta (2,): the horizontal centre-of-mass offset whose weight moment gives the
        angular acceleration of rolling at a_cmd, omega_dot = e_z x a_cmd / R, about the contact
        point P: tau = I_P omega_dot (horizontal rows and columns), delta = (tau x e_z) / (M_tot g)
        (as tau = M_tot g e_z x delta). I_P = I_O - M_tot([c]^2 - [c - p]^2) in the world frame
        (I_O the robot's inertia about the shell centre O at the measured angles, c the centre
        of mass and p = -R e_z the contact point, both from O; [x]^2 = |x|^2 1 - x x^T).
        I_O is :func:`~crossval.engines.base.expected_facts`' inertia, written out:
        (I_s + 4 I_b + m sum |p_i|^2) 1 - m sum p_i p_i^T, p_i the bob positions."""
        prm = self.params
        P = self.bobs(alpha)
        I_B = (self._I_iso + prm.m * float(np.sum(P * P))) * np.eye(3) - prm.m * (P.T @ P)
        I_O = W_R_B @ I_B @ W_R_B.T
        c = W_R_B @ (prm.m * P.sum(axis=0)) / self._mt
        r = c + prm.R * E_Z
        I_P = I_O - self._mt * (_sq(c) - _sq(r))
        w_dot = np.array([-a_cmd[1], a_cmd[0]]) / prm.R  # e_z x a_cmd / R (horizontal)
        tau = I_P[:2, :2] @ w_dot
        return np.array([tau[1], -tau[0]]) / (self._mt * prm.g)  # (tau x e_z)[:2]

    def bobs(self, alpha: np.ndarray) -> np.ndarray:
        """(4, 3) the bob positions in the body frame (:func:`~crossval.foundations.params.
        bob_positions`, from the motor frames kept at reset)."""
        a = np.asarray(alpha, dtype=float)
        return np.cos(a)[:, None] * self._X + np.sin(a)[:, None] * self._Y + self._Z

    def bob_rates(self, alpha: np.ndarray) -> np.ndarray:
        """(4, 3) d p_i / d a_i in the body frame."""
        a = np.asarray(alpha, dtype=float)
        return np.cos(a)[:, None] * self._Y - np.sin(a)[:, None] * self._X

    def com_offset(self, W_R_B: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        """(3,) the centre of mass minus the shell centre, world frame."""
        return W_R_B @ (self.params.m * self.bobs(alpha).sum(axis=0)) / self._mt

    def angles_for(self, W_R_B: np.ndarray, delta: np.ndarray, a0: np.ndarray) -> np.ndarray:
        """a* (4,) with the horizontal centre-of-mass offset delta, from a0 (the last target):
        three Gauss-Newton steps on H c(a) = delta (J = dH c / da, 2 x 4), the remaining two
        directions lowering the centre of mass (the null-space step -k J_z projected), each
        step at most MAX_ANGLE_STEP rad per pendulum. Continuous in delta and a0 (no branch of
        atan2 to flip when a motor axis passes the vertical)."""
        a = np.array(a0, dtype=float)
        k = self.params.m / self._mt
        for _ in range(3):
            c = self.com_offset(W_R_B, a)
            J = k * W_R_B @ self.bob_rates(a).T  # (3, 4): dc / da_i
            Jh = J[:2]
            pinv = _pinv_rows(Jh)
            step = pinv @ (delta - c[:2])
            step += (np.eye(4) - pinv @ Jh) @ (-LOWERING_GAIN * J[2])
            a = a + np.clip(step, -MAX_ANGLE_STEP, MAX_ANGLE_STEP)
        return a

    def gravity_torque(self, W_R_B: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        """dU/da_i (4,), U = m g sum_i e_z . W_R_B p_i(a_i): the torque that holds each bob
        still against gravity."""
        p = self.params
        return p.m * p.g * (self.bob_rates(alpha) @ (W_R_B.T @ E_Z))


def _pinv_rows(J: np.ndarray) -> np.ndarray:
    """The pseudo-inverse of a 2 x n matrix J, as ``numpy.linalg.pinv(J, rcond=1e-6)``:
    J^T (J J^T)^-1 while J is well conditioned (singular values within a factor 1e3; the 2 x 2
    Gram matrix's eigenvalues are their squares, and the Gram inverse loses at most 1e-10
    relative there), numpy's SVD otherwise (which cuts singular values below 1e-6 of the
    largest)."""
    G = J @ J.T
    tr, det = G[0, 0] + G[1, 1], G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
    disc = math.sqrt(max(0.25 * tr * tr - det, 0.0))
    big, small = 0.5 * tr + disc, 0.5 * tr - disc
    if not (big > 0 and small > 1e-6 * big):  # sigma_min / sigma_max <= 1e-3
        return np.linalg.pinv(J, rcond=1e-6)
    inv = np.array([[G[1, 1], -G[0, 1]], [-G[1, 0], G[0, 0]]]) / det
    return J.T @ inv


def _sq(x: np.ndarray) -> np.ndarray:
    """|x|^2 1 - x x^T (the parallel-axis term of a unit mass at x)."""
    return float(x @ x) * np.eye(3) - np.outer(x, x)


def _capped(x: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(x))
    return x if n <= limit else x * (limit / n)


class HeadingSpeedController(CentreOfMassShift):
    """Rolls at ``speed`` along ``heading(t)`` (rad from world x; a number or a callable of t),
    with an optional cross-track term toward the line through ``line_origin`` along the heading
    (layer 2 of the module docstring). The reference speed ramps up at ``a_plan`` from the
    first tick; a_ff = a_plan u while it ramps plus the turn's centripetal speed^2 h_dot n (h_dot
    by a central difference of heading over one control period)."""

    def __init__(self, speed: float, heading=0.0, line_origin=None, gains: Gains | None = None):
        super().__init__(gains)
        if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed >= 0):
            raise ParameterError(f"speed: {speed!r} must be a number >= 0")
        self.speed = float(speed)
        self.heading = heading if callable(heading) else (lambda t, h=float(heading): h)
        self.line_origin = None if line_origin is None else np.asarray(line_origin, float)[:2]

    def velocity_command(self, t: float, p: np.ndarray, v: np.ndarray):
        g = self.gains
        h = float(self.heading(t))
        u, n = np.array([math.cos(h), math.sin(h)]), np.array([-math.sin(h), math.cos(h)])
        ramping = g.a_plan * t < self.speed
        s_ref = g.a_plan * t if ramping else self.speed
        dt = self.period
        h_dot = float(wrap_angle(self.heading(t + dt) - self.heading(t - dt))) / (2 * dt)
        a_ff = (g.a_plan * u if ramping else 0.0) + s_ref * h_dot * n
        v_cmd = s_ref * u
        if self.line_origin is not None:
            v_cmd = v_cmd + g.k_line * float(n @ (self.line_origin - p)) * n
        return v_cmd, a_ff


class PointToPointController(CentreOfMassShift):
    """Rolls to ``goal`` (2,) and stops there, along a trapezoidal reference from the position
    of the first tick p0: s(t) with acceleration a_plan up to ``speed`` and a_plan down to rest
    at the goal (a triangle when the distance is too short for the cruise); v_cmd = s_dot(t) u
    + k_pos (p0 + s(t) u - p), a_ff = s_ddot(t) u, u the unit vector from p0 to the goal."""

    def __init__(self, goal, speed: float, gains: Gains | None = None):
        super().__init__(gains)
        self.goal = np.asarray(goal, dtype=float).reshape(2)
        if not np.all(np.isfinite(self.goal)):
            raise ParameterError(f"goal: {goal!r} must be 2 finite numbers")
        if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0):
            raise ParameterError(f"speed: {speed!r} must be a number > 0")
        self.speed = float(speed)
        self._p0 = None

    def reset(self, params, W_R_B0) -> None:
        super().reset(params, W_R_B0)
        self._p0 = None

    def profile(self, t: float) -> tuple[float, float, float]:
        """(s, s_dot, s_ddot) of the trapezoid at time t (from the first tick)."""
        a, D = self.gains.a_plan, self._distance
        v = min(self.speed, math.sqrt(a * D))  # the cruise speed (a triangle if sqrt(a D) < speed)
        t1 = v / a
        t2 = t1 + (D - v * t1) / v  # the end of the cruise
        if t < t1:
            return 0.5 * a * t * t, a * t, a
        if t < t2:
            return 0.5 * a * t1 * t1 + v * (t - t1), v, 0.0
        if t < t2 + t1:
            r = t2 + t1 - t
            return D - 0.5 * a * r * r, a * r, -a
        return D, 0.0, 0.0

    def velocity_command(self, t: float, p: np.ndarray, v: np.ndarray):
        if self._p0 is None:
            self._p0, self._t0 = np.array(p, dtype=float), t
            d = self.goal - self._p0
            self._distance = float(np.linalg.norm(d))
            self._u = d / self._distance if self._distance > 0 else np.zeros(2)
        if self._distance == 0.0:
            return self.gains.k_pos * (self.goal - p), np.zeros(2)
        s, s_dot, s_ddot = self.profile(t - self._t0)
        p_ref = self._p0 + s * self._u
        return s_dot * self._u + self.gains.k_pos * (p_ref - p), s_ddot * self._u
