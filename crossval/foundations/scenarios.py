"""Named initial conditions and inputs: the paper's three examples (Sect. 4) and variants.

All in paper coordinates ``q = [phi, theta, psi, x, y, a1, a2, a3, a4]`` and meant for the
paper's normalized robot (:data:`crossval.foundations.params.PAPER`: M = 1, m = 0.25, R = 1, no damping,
g = 9.81).

The initial pose. The paper prints ``q = [0, 0, -2 pi, 2 pi, 0, 0, 0, 0, 0]`` for its free
response (Eq. 35). As a pose it would be gimbal lock (theta = 0) and "an initial rolling
velocity towards positive x" would be missing, so it can only be the velocity ``qd0``
(psi_dot = -2 pi, x_dot = 2 pi). The rolling constraint ``xd = R W_w_y`` with
``W_w_y = thd s_phi - psd c_phi s_th`` then holds only if ``c_phi s_th = 1``, i.e. theta0 = pi/2
and phi0 = 0; we take psi0 = 0 and all pendulum angles 0:
``q0 = [0, pi/2, 0, 0, 0, 0, 0, 0, 0]`` (motor axis 1 = body z points along world -y). The
torque examples (Fig. 5, 6) start "at rest"; we use the same pose.

Unilateral contact. The Lagrangian model is bilateral (the sphere cannot leave the ground), so
it stays mathematically valid when the normal force N it needs becomes negative; a real robot
would hop there. Measured with :func:`crossval.lagrangian.simulate` (paper robot, g = 9.81,
rtol 1e-10, 0.5-1 ms samples), first time with N < 0:

============== ============ ===========================================================
scenario       lift-off     note
============== ============ ===========================================================
paper_free     t = 0.431 s  reproduces the known "loses contact near t = 0.43 s"
paper_single   t = 1.405 s  valid physically for the first 1.4 s of the paper's 5 s
paper_double   never        min N = 12.4 over 5 s
free_slow      never        min N = 13.0
single_reduced    never        min N = 5.3 with tau1 = -0.4 (at -0.5: lift-off at 2.91 s)
double_half    never        min N = 12.8
============== ============ ===========================================================

``contact_safe`` records this (tests/test_scenarios.py re-measures it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crossval.errors import ParameterError

PI = math.pi


@dataclass(frozen=True)
class Scenario:
    """A named initial state and constant motor torque.

    Attributes:
        name: identifier.
        q0: (9,) initial paper coordinates [phi, theta, psi, x, y, a1..a4], rad and R units
            (x, y in shell radii: :func:`resolve` scales them to a robot's R).
        qd0: (9,) initial rates, rad/s and R/s; satisfies the rolling constraint
            A(q0) qd0 = 0 for R = 1, hence, scaled, for any R.
        tau: (4,) constant motor torques on a1..a4 (torque units).
        t_end: horizon (s).
        description: what happens, with measured figures.
        paper_ref: where in the paper it comes from ("" if not from the paper).
        contact_safe: True when the normal force stays positive over [0, t_end] (g = 9.81,
            paper robot), so that rigid-contact engines can reproduce it without lift-off.
    """

    name: str
    q0: np.ndarray
    qd0: np.ndarray
    tau: np.ndarray
    t_end: float
    description: str
    paper_ref: str = ""
    contact_safe: bool = False

    def __post_init__(self) -> None:
        for field, n in (("q0", 9), ("qd0", 9), ("tau", 4)):
            arr = np.array(getattr(self, field), dtype=float)
            if arr.shape != (n,) or not np.all(np.isfinite(arr)):
                raise ParameterError(
                    f"Scenario {self.name!r}.{field}: expected {n} finite numbers, got {arr!r}"
                )
            arr.setflags(write=False)
            object.__setattr__(self, field, arr)
        if not (math.isfinite(self.t_end) and self.t_end > 0):
            raise ParameterError(f"Scenario {self.name!r}.t_end: {self.t_end!r} must be > 0")


#: The inferred initial pose of all paper examples (module docstring).
PAPER_POSE = np.array([0.0, PI / 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
_REST = np.zeros(9)


def _free_velocity(rate: float) -> np.ndarray:
    """Rolling toward +x at speed ``rate`` R/s from PAPER_POSE: psi_dot = -rate, x_dot = rate."""
    return np.array([0.0, 0.0, -rate, rate, 0.0, 0.0, 0.0, 0.0, 0.0])


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "paper_free",
            PAPER_POSE,
            _free_velocity(2 * PI),
            np.zeros(4),
            3.0,
            "Free response (Fig. 4): rolling toward +x at 2 pi R/s, no torque. Measured: rolls "
            "toward +x (x(3) = 14.6 R) drifting to y(3) = 0.92 R, wobbling (theta between 0.71 "
            "and 3.12 rad); |a_i| grow to 4-20 rad. The pendulums start co-rotating with the "
            "shell (Eq. 35 gives a_dot = 0), so they do spin in the world. Normal force first "
            "negative at t = 0.431 s (g = 9.81): the bilateral model is mathematically valid "
            "for 3 s, physically only up to the lift-off.",
            "Sect. 4.1, Fig. 4, Eq. 35 (read as the velocity)",
            False,
        ),
        Scenario(
            "paper_single",
            PAPER_POSE,
            _REST,
            np.array([-1.0, 0.0, 0.0, 0.0]),
            5.0,
            "Single-pendulum torque (Fig. 5): tau1 = -1 from rest. Measured: starts toward -x "
            "and +y (xdd(0) = -0.54, ydd(0) = +1.56), x < 0 until t = 0.23 s, then wanders "
            "(x(5) = +2.5, y(5) = +1.2). Normal force first negative at t = 1.405 s (g = 9.81).",
            "Sect. 4.2, Fig. 5, Eq. 36",
            False,
        ),
        Scenario(
            "paper_double",
            PAPER_POSE,
            _REST,
            np.array([0.0, 0.0, -1.0, -1.0]),
            5.0,
            "Double-pendulum torque (Fig. 6): tau3 = tau4 = -1 from rest. Measured: toward +y "
            "(y(5) = 8.74 R) with x wandering within |x| < 0.4 R: not a straight line, because "
            "equal torques on a3, a4 are not mirror symmetric (the mirror that swaps pendulums 3 "
            "and 4 maps tau3 to -tau4; at this pose its plane is horizontal besides). Stays in "
            "contact for 5 s (min N = 12.4, g = 9.81); theta comes within 3.6e-3 rad of pi.",
            "Sect. 4.3, Fig. 6, Eq. 37",
            True,
        ),
        Scenario(
            "free_slow",
            PAPER_POSE,
            _free_velocity(PI / 2),
            np.zeros(4),
            5.0,
            "Free response at a quarter of the paper's speed (pi/2 R/s), no torque. Stays in "
            "contact for 5 s (min N = 13.0, g = 9.81).",
            "variant of Sect. 4.1",
            True,
        ),
        Scenario(
            "single_reduced",
            PAPER_POSE,
            _REST,
            np.array([-0.4, 0.0, 0.0, 0.0]),
            5.0,
            "Reduced single torque: tau1 = -0.4 from rest. Not -0.5, the value first proposed: at "
            "-0.5 the normal force becomes negative at t = 2.91 s (-0.45: at 4.50 s); at -0.4 it "
            "stays positive for 5 s (min N = 5.3, g = 9.81).",
            "variant of Sect. 4.2",
            True,
        ),
        Scenario(
            "double_half",
            PAPER_POSE,
            _REST,
            np.array([0.0, 0.0, -0.5, -0.5]),
            5.0,
            "Half the paper's double torque: tau3 = tau4 = -0.5 from rest. Stays in contact "
            "for 5 s (min N = 12.8, g = 9.81).",
            "variant of Sect. 4.3",
            True,
        ),
    )
}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``; raises ParameterError naming an unknown name."""
    if isinstance(name, Scenario):
        return name
    try:
        return SCENARIOS[name]
    except (KeyError, TypeError):
        raise ParameterError(
            f"scenario: unknown scenario {name!r}; known scenarios: {', '.join(SCENARIOS)}"
        ) from None


def scaled_state(q0, qd0, R: float) -> tuple[np.ndarray, np.ndarray]:
    """A named scenario's (q0, qd0) for a robot of shell radius R: the scenarios give x, y and
    their rates in shell radii (R and R/s), so x = R * x_R, xd = R * xd_R; angles and angle
    rates unchanged. A qd0 that rolls for R = 1 (xd = W_omega_y, yd = -W_omega_x) then rolls for
    this R (xd = R W_omega_y, yd = -R W_omega_x)."""
    q0, qd0 = np.array(q0, dtype=float), np.array(qd0, dtype=float)
    q0[3:5] *= R
    qd0[3:5] *= R
    return q0, qd0


def resolve(initial, t_end=None, tau=None, params=None):
    """(name, q0, qd0, tau, t_end) from a scenario name, a Scenario or a (q0, qd0) pair.

    ``t_end`` and ``tau`` override the scenario's; for a pair, ``t_end`` is required and ``tau``
    defaults to zero. ``tau`` may be a constant (4,) or a callable (t, q, qd) -> (4,) in paper
    coordinates (returned as is). ``params``: the robot; a named scenario's x, y and rates are
    scaled to its shell radius (:func:`scaled_state`; a (q0, qd0) pair is taken as given, in the
    robot's own units). Torques are taken as given (torque units). ParameterError names the bad
    argument.
    """
    from crossval.foundations.validation import positive_time, vector

    if isinstance(initial, (str, Scenario)):
        sc = get_scenario(initial)
        name, q0, qd0 = sc.name, sc.q0.copy(), sc.qd0.copy()
        if params is not None:
            q0, qd0 = scaled_state(q0, qd0, params.R)
        tau = sc.tau.copy() if tau is None else tau
        t_end = sc.t_end if t_end is None else t_end
    else:
        try:
            q0, qd0 = initial
        except (TypeError, ValueError):
            raise ParameterError(
                f"initial: expected a scenario name, a Scenario or a (q0, qd0) pair, got {initial!r}"
            ) from None
        if t_end is None:
            raise ParameterError("t_end: required when initial is a (q0, qd0) pair")
        name, tau = "custom", (np.zeros(4) if tau is None else tau)
    q0, qd0 = vector(q0, 9, "q0"), vector(qd0, 9, "qd0")
    if not callable(tau):
        tau = vector(tau, 4, "tau")
    return name, q0, qd0, tau, positive_time(t_end)
