"""Known-answer cases: the locked robot (one rigid body) in motions whose answer classical
mechanics gives in closed form. Every model runs them with its pendulums locked
(``simulate(..., locked=True)``: an exact constraint in the Lagrangian and Pinocchio, the
engine's own lock in MuJoCo, PyBullet and Drake; each adapter's docstring says which), and each
case compares the model's trajectory with its formula. The body's mass distribution comes from
:mod:`crossval.known.bodies` (textbook inertias, not the model pipeline's).

Notation: M_t = M + 4 m, d = |c| the centre of mass's distance from the shell centre, I_G the
inertia about the centre of mass, I_C about the centre, g = |gravity|.

* ``straight_line`` (centred isotropic body, I_C = I 1): rolls in a straight line at constant
  speed with a constant angular velocity: x(t) = v0 t, y(t) = 0, omega(t) = omega(0). Euler's
  equations about the centre with the centre of mass there: I domega/dt = r x f with f the
  ground force; steady rolling needs f = 0, and omega x (I omega) = 0 for any axis when I is
  isotropic (Goldstein, ch. 5).
* ``rocking_1``, ``rocking_2`` (centre of mass a distance d below the centre along a principal
  axis; rocking about horizontal principal axis e_k of I_G): for small amplitudes
  omega^2 = M_t g d / (e_k^T I_G e_k + M_t (R - d)^2): the potential is M_t g (R - d cos th), the
  kinetic energy 1/2 (I_G,k + M_t |GP|^2) thd^2 about the contact point P, |GP| = R - d at rest
  (rolling without slipping; e.g. Routh, *Advanced Rigid Dynamics*, 1905, Sect. 229). Started at
  rest position with a rate, th(t) = A sin(omega t): the first zero crossing of the contact
  point's lateral motion after t = 0 is at pi / omega. Every model runs amplitudes A and A/2 and
  extrapolates to zero amplitude: the frequency is even in the amplitude,
  omega(A) = omega_0 + c A^2 + O(A^4), so (4 omega(A/2) - omega(A)) / 3 has an O(A^4) error
  (measured on the paper robot: omega(A) is 6.6e-7 below omega_0 at A = 2e-3 rad, the
  extrapolation within 2.4e-12 of the formula).
* ``slope`` (centred isotropic body, gravity tilted by beta = 0.1 rad, the ground staying the
  plane z = 0): from rest, x(t) = a t^2 / 2 with a = g sin(beta) / (1 + I / (M_t R^2)), I the
  moment about the rolling axis (any: I_C is isotropic).
* ``routh`` (Routh sphere: c = d e_3, e_3 a principal axis of I_G with I_1 = I_2, I_3 along it):
  three integrals (Routh 1905, Sect. 226-229; Bustamante and Lynch, arXiv:1908.09781):
  energy E = 1/2 M_t |v_G|^2 + 1/2 omega . I_G omega + M_t g z_G; Jellett's
  J = (I_G omega) . r with r = P - G the vector from the centre of mass to the contact point;
  Routh's Q = omega_3 sqrt(I_1 I_3 + M_t I_1 |r|^2 + M_t (I_3 - I_1) (r . e_3)^2)
  (checked here: the first form tried, with I_1 and I_3 swapped, drifted by 1.6e-2 on the exact
  models while E and J held to 1e-12; a fit of omega_3^2 (A + B u + C u^2), u = gamma . e_3, to
  the exact trajectory gives this form's ratios to 1e-12).
  Each drifts by at most the bound, relative to its initial size (E: to the initial kinetic
  energy).
* ``sliding`` (contact engines only; the exact references always roll): the centred isotropic
  body thrown at v0 with no spin slides under Coulomb friction mu until it rolls, at
  t* = v0 k / (mu g (1 + k)) and then with v* = v0 / (1 + k), k = I / (M_t R^2)
  (the bowling-ball problem; Drake's multibody benchmarks use it). v0 is chosen so that
  t* = SLIDING_TIME (20 ms) on every robot; t* is measured where the straight line fitted to
  the slip speed while it exceeds 0.2 v0 reaches zero, v* as the mean speed after 1.5 t*.

The energy-work balance under constant motor torques, E(t) - E(0) = sum_i tau_i (a_i(t) -
a_i(0)), is already a check on every engine and scenario (``energy_drift``); the known-answers
section of the report names it with the other cases.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from crossval.engines import as_model
from crossval.errors import ParameterError
from crossval.foundations.conventions import euler_rates_to_world_omega_matrix, euler_zxz_to_matrix
from crossval.foundations.params import RobotParams
from crossval.known import bodies

#: Paper pose of the rolling cases: phi = 0, theta = pi/2, psi = 0 (motor axis 1 along world
#: -y, square with the rolling axis world y, so it never passes the vertical).
_ROLL_ANGLES = np.array([0.0, math.pi / 2, 0.0])
#: Rocking amplitude (rad) and sample spacing (s) of the frequency measurement.
ROCKING_AMPLITUDE = 2e-3
ROCKING_SPACING = 5e-3
#: ``sliding``: how long the throw slides by the formula (s; the speed v0 follows from it:
#: at mu = 10 a 1-R/s throw would slide for 3.5 ms on the paper robot, 0.6 ms on the
#: prototype, a few contact-engine steps), and the sample spacing, a multiple of the contact
#: engines' steps (1e-4 s), so that sampling never shortens them.
SLIDING_TIME = 0.02
SLIDING_SPACING = 2e-4
#: Slope of the ``slope`` case (rad), speed of ``straight_line`` and ``sliding`` (R/s).
SLOPE = 0.1
SPEED = 1.0
#: Routh case: tilt of the symmetry axis from the downward vertical (rad), spin about it and
#: roll about world x (rad/s), horizon (s).
ROUTH_TILT, ROUTH_SPIN, ROUTH_ROLL, ROUTH_T = 0.5, 4.0, 1.0, 2.0


@dataclass(frozen=True)
class Setup:
    """One known-answer run: initial state, gravity, horizon, and the formula's values.

    Attributes:
        case: case name; ``runs``: the (q0, qd0) pairs to simulate (two for an amplitude
        extrapolation); ``gravity``: world vector or None (0, 0, -g); ``expected``: the formula's
        values by name; ``formula``: the formula in words.
    """

    case: str
    runs: tuple
    gravity: tuple | None
    t_end: float
    n_samples: int
    expected: dict
    formula: str
    body: bodies.RigidBody
    extra: dict = field(default_factory=dict)


def _world_omega(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """(N, 3) world angular velocity E_W(phi, theta) (phi_d, theta_d, psi_d) (paper Eq. 11)."""
    return np.array([euler_rates_to_world_omega_matrix(a[0], a[1]) @ r
                     for a, r in zip(q[:, :3], qd[:, :3], strict=True)])


def _rotations(q: np.ndarray) -> np.ndarray:
    return np.array([euler_zxz_to_matrix(*a) for a in q[:, :3]])


# -- set-ups ---------------------------------------------------------------------------------------
def straight_line(params: RobotParams, speed: float = SPEED) -> Setup:
    """``speed``: the rolling speed v0 / R (R/s)."""
    body = bodies.isotropic_centred(params)
    q0 = np.concatenate([_ROLL_ANGLES, [0.0, 0.0], body.alpha])
    v0 = speed * params.R
    qd0 = bodies.rolling_rates(q0, (0.0, v0 / params.R, 0.0), params.R)
    return Setup("straight_line", ((q0, qd0),), None, 1.0, 101,
                 {"speed": v0, "y": 0.0, "omega_y": v0 / params.R},
                 "x = v0 t, y = 0, omega constant (centred, isotropic body)", body,
                 {"v0": v0})


def rocking(params: RobotParams, axis: int, amplitude: float = ROCKING_AMPLITUDE) -> Setup:
    """``amplitude``: A (rad), the larger of the two runs (A and A/2); the extrapolation's
    O(A^4) error needs it small."""
    body, n = bodies.offset_principal(params)
    w, V = np.linalg.eigh(body.inertia_com)
    across = [k for k in range(3) if abs(V[:, k] @ n) < 0.5]  # the two axes orthogonal to n
    e = V[:, across[axis - 1]]
    I_k = float(e @ body.inertia_com @ e)
    d, Mt, R, g = body.offset, body.mass, params.R, params.g
    omega = math.sqrt(Mt * g * d / (I_k + Mt * (R - d) ** 2))
    q0 = bodies.pose(n, e, body.alpha, where=f"rocking_{axis} pose")
    amplitudes = (amplitude, amplitude / 2)
    runs = tuple((q0, bodies.rolling_rates(q0, (A * omega, 0.0, 0.0), R)) for A in amplitudes)
    t_end = 0.55 * 2 * math.pi / omega  # past the first zero crossing, at half a period
    return Setup(f"rocking_{axis}", runs, None, t_end, int(math.ceil(t_end / ROCKING_SPACING)) + 1,
                 {"omega": omega}, "omega^2 = M_t g d / (I_G,k + M_t (R - d)^2)", body,
                 {"d": d, "I_k": I_k, "amplitudes": list(amplitudes)})


def slope(params: RobotParams, beta: float = SLOPE) -> Setup:
    """``beta``: the slope angle (rad): gravity tilted by beta towards world +x."""
    body = bodies.isotropic_centred(params)
    q0 = np.concatenate([_ROLL_ANGLES, [0.0, 0.0], body.alpha])
    g = params.g
    gravity = (g * math.sin(beta), 0.0, -g * math.cos(beta))
    I = float(np.trace(body.inertia_centre) / 3)
    a = g * math.sin(beta) / (1 + I / (body.mass * params.R**2))
    return Setup("slope", ((q0, np.zeros(9)),), gravity, 1.0, 101, {"acceleration": a},
                 "a = g sin(beta) / (1 + I / (M_t R^2))", body, {"beta": beta, "I": I})


def routh(params: RobotParams, tilt: float = ROUTH_TILT, spin: float = ROUTH_SPIN,
          roll: float = ROUTH_ROLL) -> Setup:
    """``tilt``: the symmetry axis's angle from the downward vertical, tilted towards motor
    axis 1 (rad); ``spin``: the rate about the symmetry axis, ``roll``: about world x (rad/s)."""
    body = bodies.routh_body(params)
    e3 = body.com / body.offset
    a1 = np.array([0.0, 0.0, 1.0])
    w = a1 - (a1 @ e3) * e3
    w /= np.linalg.norm(w)
    down = math.cos(tilt) * e3 + math.sin(tilt) * w
    q0 = bodies.pose(down, np.cross(e3, w), body.alpha, where="routh pose")
    W_R_B = euler_zxz_to_matrix(*q0[:3])
    W_omega = spin * (W_R_B @ e3) + np.array([roll, 0.0, 0.0])
    qd0 = bodies.rolling_rates(q0, W_omega, params.R)
    return Setup("routh", ((q0, qd0),), None, ROUTH_T, 201,
                 {"energy": 0.0, "jellett": 0.0, "routh": 0.0},
                 "E, Jellett's J and Routh's Q constant", body)


def sliding(params: RobotParams, friction: float) -> Setup:
    body = bodies.isotropic_centred(params)
    q0 = np.concatenate([_ROLL_ANGLES, [0.0, 0.0], body.alpha])
    k = float(np.trace(body.inertia_centre) / 3) / (body.mass * params.R**2)
    t_star = SLIDING_TIME
    v0 = t_star * friction * params.g * (1 + k) / k  # the throw that slides for SLIDING_TIME
    qd0 = np.zeros(9)
    qd0[3] = v0
    n = int(round(3.0 * t_star / SLIDING_SPACING))  # samples on the engines' own step grid
    return Setup("sliding", ((q0, qd0),), None, n * SLIDING_SPACING, n + 1,
                 {"t_roll": t_star, "v_roll": v0 / (1 + k)},
                 "t* = v0 k / (mu g (1 + k)), v* = v0 / (1 + k)", body,
                 {"v0": v0, "k": k, "mu": friction})


#: Case name -> (set-up function, which models it applies to: "all" or "contact").
CASES = {
    "straight_line": (straight_line, "all"),
    "rocking_1": (lambda p, **kw: rocking(p, 1, **kw), "all"),
    "rocking_2": (lambda p, **kw: rocking(p, 2, **kw), "all"),
    "slope": (slope, "all"),
    "routh": (routh, "all"),
    "sliding": (sliding, "contact"),
}

#: Case name -> the keyword arguments (free parameters) its set-up takes, all optional with
#: the constants above as defaults. ``sliding`` takes none: its friction is the engine's own
#: (a contact engine's mu cannot be overridden per run), v0 follows from SLIDING_TIME.
PARAMETERS = {
    "straight_line": ("speed",),
    "rocking_1": ("amplitude",),
    "rocking_2": ("amplitude",),
    "slope": ("beta",),
    "routh": ("tilt", "spin", "roll"),
    "sliding": (),
}


def body_of(case: str, params: RobotParams) -> bodies.RigidBody:
    """The locked body ``case`` needs for this robot (the shape searches are cached per robot);
    ParameterError naming the robot when no pendulum angles give that shape."""
    if case.startswith("rocking"):
        return bodies.offset_principal(params)[0]
    return bodies.routh_body(params) if case == "routh" else bodies.isotropic_centred(params)


def applies(case: str, kind: str) -> bool:
    """Whether ``case`` applies to a model of ``kind`` ("exact" or "contact")."""
    return CASES[case][1] == "all" or CASES[case][1] == kind


def setup(case: str, params: RobotParams, kind: str, friction: float | None = None,
          **overrides: float) -> Setup:
    """The set-up of ``case`` for a model of ``kind`` ("exact" or "contact"; ``friction``: the
    contact's Coulomb coefficient, needed by ``sliding``); ``overrides``: its free parameters
    (:data:`PARAMETERS`; the defaults give the cases the report runs). ParameterError for an
    unknown case, one that does not apply to ``kind``, or a parameter the case does not take or
    that is not a finite number."""
    if case not in CASES:
        raise ParameterError(f"known case: unknown case {case!r}; known: {', '.join(CASES)}")
    fn, _ = CASES[case]
    for key, value in overrides.items():
        if key not in PARAMETERS[case]:
            raise ParameterError(f"known case {case!r}: unknown parameter {key!r}; it takes: "
                                 f"{', '.join(PARAMETERS[case]) or 'none'}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParameterError(f"known case {case!r}: parameter {key}={value!r} must be a "
                                 f"finite number")
    if not applies(case, kind):
        raise ParameterError(f"known case {case!r}: applies to contact models only, not to an "
                             f"{kind} model (the exact model always rolls)")
    if case == "sliding":
        if friction is None:
            raise ParameterError("known case 'sliding': needs the contact's friction coefficient")
        return fn(params, friction)
    return fn(params, **overrides)


# -- measurements ----------------------------------------------------------------------------------
def _crossings(t: np.ndarray, y: np.ndarray, after: float) -> np.ndarray:
    """Zero crossings of y(t) after time ``after``, located on the cubic spline through the
    samples (O(h^4) accurate)."""
    from scipy.interpolate import CubicSpline

    roots = CubicSpline(t, y).roots(extrapolate=False)
    return np.sort(roots[roots > after])


def rocking_frequency(traj, omega_guess: float) -> float:
    """Rocking frequency from the contact point's lateral motion y(t) (= -R th(t) at small
    amplitude, th(0) = 0): the k-th zero crossing after t = 0 is at k pi / omega, so
    omega = k pi / t_k for the last crossing in the horizon (NaN when there is none)."""
    y = traj.q[:, 4] - traj.q[0, 4]
    roots = _crossings(traj.t, y, after=0.25 * math.pi / omega_guess)
    if roots.size == 0:
        return float("nan")
    k = np.round(roots * omega_guess / math.pi)
    return float(k[-1] * math.pi / roots[-1])


def routh_integrals(traj, body: bodies.RigidBody, params: RobotParams,
                    gravity: float) -> dict[str, np.ndarray]:
    """E(t), J(t) and Q(t) of a Routh sphere along a trajectory (module docstring)."""
    R_all = _rotations(traj.q)
    W_om = _world_omega(traj.q, traj.qd)
    e3 = body.com / body.offset
    I_g = body.inertia_com
    I3 = float(e3 @ I_g @ e3)
    I1 = float((np.trace(I_g) - I3) / 2)
    height = traj.height if getattr(traj, "height", None) is not None else np.full(len(traj.t), params.R)
    E, J, Q = (np.zeros(len(traj.t)) for _ in range(3))
    for k, (Wr, wW) in enumerate(zip(R_all, W_om, strict=True)):
        w = Wr.T @ wW
        c_w = Wr @ body.com
        v_G = np.array([traj.qd[k, 3], traj.qd[k, 4], 0.0]) + np.cross(wW, c_w)
        z_G = height[k] + c_w[2]
        E[k] = 0.5 * body.mass * v_G @ v_G + 0.5 * w @ I_g @ w + body.mass * gravity * z_G
        r = -params.R * (Wr.T @ np.array([0.0, 0.0, 1.0])) - body.com
        J[k] = (I_g @ w) @ r
        Q[k] = (w @ e3) * math.sqrt(I1 * I3 + body.mass * I1 * (r @ r)
                                    + body.mass * (I3 - I1) * (r @ e3) ** 2)
    return {"energy": E, "jellett": J, "routh": Q}


def measure(s: Setup, trajs: list, params: RobotParams) -> tuple[dict, float]:
    """(measured values by name, relative error of the case: the largest over its values)."""
    tr = trajs[0]
    if s.case == "straight_line":
        v0 = s.extra["v0"]
        path = np.hypot(tr.q[:, 3] - tr.q[0, 3] - v0 * tr.t, tr.q[:, 4] - tr.q[0, 4])
        W_om = _world_omega(tr.q, tr.qd)
        om0 = np.array([0.0, v0 / params.R, 0.0])
        err_path = float(np.max(path) / (v0 * tr.t[-1]))
        err_om = float(np.max(np.linalg.norm(W_om - om0, axis=1)) / np.linalg.norm(om0))
        return ({"speed": float(np.mean(tr.qd[:, 3])), "y_max": float(np.max(np.abs(tr.q[:, 4] - tr.q[0, 4]))),
                 "path_error": err_path, "omega_error": err_om}, max(err_path, err_om))
    if s.case.startswith("rocking"):
        omegas = [rocking_frequency(t, s.expected["omega"]) for t in trajs]
        om = (4 * omegas[1] - omegas[0]) / 3
        return ({"omega": om, "omega_per_amplitude": omegas},
                abs(om - s.expected["omega"]) / s.expected["omega"])
    if s.case == "slope":
        X = np.stack([np.ones_like(tr.t), tr.t, tr.t**2], axis=1)
        coef, *_ = np.linalg.lstsq(X, tr.q[:, 3], rcond=None)
        a = 2.0 * coef[2]
        return ({"acceleration": float(a), "y_max": float(np.max(np.abs(tr.q[:, 4] - tr.q[0, 4])))},
                abs(a - s.expected["acceleration"]) / s.expected["acceleration"])
    if s.case == "routh":
        g = params.g
        ints = routh_integrals(tr, s.body, params, g)
        W_om0 = _world_omega(tr.q[:1], tr.qd[:1])[0]
        K0 = 0.5 * W_om0 @ (euler_zxz_to_matrix(*tr.q[0, :3]) @ s.body.inertia_com
                            @ euler_zxz_to_matrix(*tr.q[0, :3]).T) @ W_om0
        scale = {"energy": abs(K0), "jellett": abs(ints["jellett"][0]), "routh": abs(ints["routh"][0])}
        drift = {k: float(np.max(np.abs(v - v[0])) / scale[k]) for k, v in ints.items()}
        return ({f"{k}_drift": v for k, v in drift.items()}, max(drift.values()))
    if s.case == "sliding":
        slip = tr.constraint_residual
        v0 = s.extra["v0"]
        sliding_part = slip > 0.2 * v0
        if sliding_part.sum() < 3:
            return {"t_roll": float("nan"), "v_roll": float("nan")}, float("inf")
        line = np.polyfit(tr.t[sliding_part], slip[sliding_part], 1)
        t_roll = float(-line[1] / line[0])
        after = tr.t > 1.5 * t_roll
        v_roll = float(np.mean(np.hypot(tr.qd[after, 3], tr.qd[after, 4]))) if after.any() else float("nan")
        err = max(abs(t_roll - s.expected["t_roll"]) / s.expected["t_roll"],
                  abs(v_roll - s.expected["v_roll"]) / s.expected["v_roll"])
        return {"t_roll": t_roll, "v_roll": v_roll}, float(err)
    raise ParameterError(f"known case: unknown case {s.case!r}")  # pragma: no cover


def run_case(case: str, model, params: RobotParams, **overrides: float) -> dict:
    """Run ``case`` on ``model`` (an adapter with ``capabilities.locked_runs``, or a registered
    model's name: loaded for ``params``) with its pendulums locked, its free parameters
    ``overrides`` (:func:`setup`); returns {case, model, expected, measured, error, formula,
    wall_time_s, settings}."""
    import time

    model = as_model(model, params)
    name, kind, friction = model.name, model.capabilities.kind, model.capabilities.friction

    def sim(q0, qd0, s):
        return model.simulate((q0, qd0), s.t_end, n_samples=s.n_samples, locked=True,
                              gravity=s.gravity)

    s = setup(case, params, kind, friction, **overrides)
    start = time.perf_counter()
    trajs = [sim(q0, qd0, s) for q0, qd0 in s.runs]
    measured, err = measure(s, trajs, params)
    return {"case": case, "model": name, "kind": kind, "expected": s.expected,
            "measured": measured, "error": err, "formula": s.formula,
            "wall_time_s": time.perf_counter() - start, "t_end": s.t_end,
            "settings": trajs[0].settings}


#: The cases ``crossval run --quick`` runs (the others take the longest: two rocking runs a
#: case on every model); the rest are named as not run.
QUICK_CASES = ("straight_line", "slope", "sliding")


def run_on_models(case: str, models: dict, params: RobotParams) -> dict:
    """``case`` on every model it applies to (``models``: name -> an adapter, or a registered
    model's name, as in :func:`run_case`); {case, formula, expected, models: {name: run_case's
    result}, not_applicable}."""
    out = {"case": case, "models": {}, "not_applicable": {}}
    for name, model in models.items():
        model = as_model(model, params)
        kind = model.capabilities.kind
        if not model.capabilities.locked_runs:
            out["not_applicable"][name] = (f"{name}'s simulate has no locked= / gravity= "
                                           f"(capabilities.locked_runs is False)")
            continue
        if not applies(case, kind):
            out["not_applicable"][name] = f"applies to contact models only ({name} is {kind})"
            continue
        r = run_case(case, model, params)
        out["models"][name] = r
        out["formula"], out["expected"] = r["formula"], r["expected"]
    return out
