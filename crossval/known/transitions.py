"""The contact engines' transition Jacobians against the exact model's variational flow, and the
rocking frequencies of their linearized locked robot against the known-answer closed forms.

Comparison (:func:`compare`). The exact model has only the states admissible to the rolling
constraints; a contact engine's state also has slip and penetration directions. Both are
compared on the admissible tangent basis V at the linearization point
(:func:`crossval.lagrangian.flow.admissible_basis`, 18 x 16), relative to the part that moves:

    e_A = max |Phi_eng V - Phi_ex V| / max |Phi_ex V - V|,   e_B = max |B_eng - B_ex| / max |B_ex|

(over one step Phi ~ I + dt A_x: an error measured against I would hide everything). The
linearization point is the engine's own state after settling from the paper state
(:mod:`crossval.engines.transition_`), and the exact flow starts from its paper reading.

States (:data:`STATES`): ``rest`` (the resting equilibrium, pendulums hanging:
:func:`crossval.lagrangian.flow.resting_state`), ``rolling`` (``free_slow``'s initial state,
pi/2 R/s) and ``rolling_torque`` (the same with ``double_half``'s torques). Horizons
(:data:`HORIZONS`): one step and 100 steps (0.01 s at the engines' dt 1e-4).

Eigenvalues (:func:`rocking_frequencies`, :func:`eigenvalue_rows`). The locked robot at rest
in ``rocking_1``'s pose (:func:`crossval.known.cases.rocking`: principal axis e_1 of I_G along
world x, e_2 along world y): the engine's whole paper map Phi (18 x 18) over :data:`EIG_STEPS`
steps by fourth-order central differences (:data:`EIG_ORDER`, :data:`EIG_EPS`), its
eigenvalues mu -> frequency arg(mu) / (steps dt); of the oscillatory modes whose eigenvector
lies in the locked admissible directions (its share in V0 above 1/2; the rocking modes
measure 1 to 1e-8, the lock's and the contact's fast modes little), the one turning the shell
about world x against ``rocking_1``'s omega^2 = M_t g d / (I_G,k + M_t (R - d)^2), the one
about world y against ``rocking_2``'s.

Why the whole map, not the map reduced to the exact model's admissible basis (V1^T Phi V0):
at rest the engine's map over N steps is its one-step map to the N-th power, so the whole
map's eigenvalues give the same frequency at every N (measured on the prototype: 10, 100 and
1000 steps agree to 6e-11 for MuJoCo, 3e-9 for PyBullet, 1e-9 for Drake, relative; a 2-s
MuJoCo map, 0.64 of rocking_1's period on the paper robot, to 1e-9 with the branch of arg(mu)
from the 100-step estimate, where the principal branch is 0.44 off). The engine's slow modes
are not exactly in V (the penetration, the soft lock's deflection, the soft friction's
creep), so the reduced map is not similar to the engine's on
them: its eigenvalues carry a fixed error in log(mu), a relative frequency error falling as
1 / N (measured, paper robot: Drake 5.5e-4, 5.7e-5, 7.1e-6 at 1, 10, 100 steps; MuJoCo
2.8e-5 at 1 step, 4.5e-9 at 1000, 4.7e-10 at 3000; PyBullet 8.9e-2 at 1 step). What is left
is the difference quotient's: second-order central differences carry the map's curvature (the
rocking frequency's dependence on the amplitude, -1.5e-7 to -2.9e-7 relative at eps 1e-3,
-1.5e-9 to -2.9e-9 at 1e-4), which the fourth order removes; the solvers' non-smooth
residuals (MuJoCo's Newton tolerance, PyBullet's iterations) add ~1e-9 / (eps / 1e-4)
relative whatever N. At eps 5e-4, fourth order, the estimate moves by <= 3e-10 (MuJoCo)
between eps 2e-4 and 5e-4 and between 10 and 1000 steps: the frequencies measured are the
engines' own linearized rocking, to that. They meet each engine's known-answer bound on the
paper robot, not on every robot (the ``transition_eigenvalues`` rows in
crossval/checks/tolerances.py give the measurements).
"""

from __future__ import annotations

import math
import time

import numpy as np

from crossval.checks.tolerances import TOLERANCES
from crossval.engines import as_model
from crossval.engines import transition_ as TR
from crossval.foundations.conventions import euler_rates_to_world_omega_matrix
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.scenarios import resolve
from crossval.known import cases
from crossval.lagrangian import flow

#: Horizon name -> steps of the engine's dt.
HORIZONS = {"one_step": 1, "horizon": 100}
#: Steps of the locked robot's map whose eigenvalues give the rocking frequencies, the
#: perturbation of its central differences and their order (module docstring: fourth order
#: at eps 5e-4 leaves neither the curvature nor much of the solvers' non-smooth residuals).
EIG_STEPS = 100
EIG_EPS = 5e-4
EIG_ORDER = 4
#: A mode is a mode of the locked rolling body when this share of its eigenvector (2-norm)
#: lies in the locked admissible directions.
ADMISSIBLE_SHARE = 0.5


def states(params: RobotParams) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """State name -> (q, qd, tau) of the comparison (module docstring), for ``params``' robot."""
    _, q_roll, qd_roll, _, _ = resolve("free_slow", None, None, params)
    _, _, _, tau, _ = resolve("double_half", None, None, params)
    return {"rest": (flow.resting_state(), np.zeros(9), np.zeros(4)),
            "rolling": (q_roll, qd_roll, np.zeros(4)),
            "rolling_torque": (q_roll, qd_roll, np.asarray(tau, dtype=float))}


STATES = ("rest", "rolling", "rolling_torque")


def compare(engine: flow.Transition, exact: flow.Transition, V: np.ndarray) -> dict[str, float]:
    """{"A": e_A, "B": e_B} (module docstring) of an engine's Transition against the exact one
    over the same interval, on the admissible basis V (18, k)."""
    AV, XV = engine.A @ V, exact.A @ V
    e_A = float(np.max(np.abs(AV - XV)) / np.max(np.abs(XV - V)))
    e_B = float(np.max(np.abs(engine.B - exact.B)) / np.max(np.abs(exact.B)))
    return {"A": e_A, "B": e_B}


def rocking_frequencies(T: flow.Transition, params: RobotParams,
                        guess: float | None = None) -> tuple[float, float]:
    """(about world x, about world y): the rocking frequencies (rad/s) of a locked map T (the
    whole paper map, 18 x 18). Of its oscillatory modes (frequency above 1e-2 sqrt(g / R)) whose
    eigenvector lies in the locked admissible directions at T.x0 (share above
    :data:`ADMISSIBLE_SHARE`), the one whose eigenvector turns the shell most nearly about world
    x, and the one most nearly about world y (NaN where there is none). ``guess`` (rad/s): the
    branch of arg(mu) for a map longer than half a period
    (:func:`crossval.lagrangian.flow.discrete_frequency`); None: the principal branch."""
    x0 = T.x0
    V0 = flow.admissible_basis(x0[:9], x0[9:], params, locked=True)
    mu, vec = np.linalg.eig(np.asarray(T.A, dtype=float))
    E_W = euler_rates_to_world_omega_matrix(x0[0], x0[1])
    best, share = [float("nan"), float("nan")], [0.0, 0.0]
    floor = 1e-2 * math.sqrt(params.g / params.R)
    for k in np.flatnonzero(mu.imag > 0):
        v = vec[:, k]
        omega = flow.discrete_frequency(mu[k], T.duration, guess)
        if omega <= floor or np.linalg.norm(V0.T @ v) < ADMISSIBLE_SHARE * np.linalg.norm(v):
            continue
        w = np.abs(E_W @ v[:3])
        for axis in (0, 1):
            s = float(w[axis] / np.linalg.norm(w))
            if s > share[axis]:
                best[axis], share[axis] = omega, s
    return best[0], best[1]


def eigenvalue_row(engine: str, case: str):
    """The bound of a rocking eigenvalue check: the engine's ``transition_eigenvalues`` row
    (of the case, else of any case) where the table has one, else its known-answer row of the
    case (None without either)."""
    for key in (("transition_eigenvalues", engine, case), ("transition_eigenvalues", engine, "*"),
                ("known_answer", engine, case)):
        if key in TOLERANCES:
            return TOLERANCES[key]
    return None


def _row(name, quantity, engine, case, value, tol, **extra) -> dict:
    return {"name": name, "quantity": quantity, "engine": engine, "case": case,
            "value": float(value), "bound": None if tol is None else tol.bound,
            "bound_row": None if tol is None else [tol.quantity, tol.engine, tol.case],
            "passed": bool(tol is not None and value <= tol.bound), **extra}


def judge(engine_T: flow.Transition, exact_T: flow.Transition, V: np.ndarray, engine: str,
          horizon: str, **extra) -> list[dict]:
    """The A and B rows of one comparison (:func:`compare`) against the engine's
    ``transition_<horizon>`` row (``passed`` False where the table has none)."""
    err = compare(engine_T, exact_T, V)
    tol = TOLERANCES.get((f"transition_{horizon}", engine, "*"))
    return [_row(f"transition {extra.get('state', '')} {horizon} {m}".replace("  ", " "),
                 f"transition_{horizon}", engine, "*", err[m], tol, matrix=m,
                 steps=engine_T.steps, duration_s=engine_T.duration, method=engine_T.method,
                 eps=engine_T.eps, **extra) for m in ("A", "B")]


def judge_eigenvalue(T: flow.Transition, omega: float, params: RobotParams, engine: str,
                     case: str, axis: int = 0, guess: float | None = None, **extra) -> dict:
    """The row of one rocking frequency: :func:`rocking_frequencies` of the locked map T about
    world x (``axis`` 0) or y (1), on the branch nearest ``guess`` (None: principal), against
    the closed form ``omega`` (relative), under :func:`eigenvalue_row`'s bound."""
    got = rocking_frequencies(T, params, guess)[axis]
    err = abs(got - omega) / omega if math.isfinite(got) else float("inf")
    return _row(f"rocking eigenvalue {case}", "transition_eigenvalues", engine, case, err,
                eigenvalue_row(engine, case), omega=got, expected=omega, steps=T.steps,
                duration_s=T.duration, method=T.method, eps=T.eps, **extra)


def transition_rows(model, params: RobotParams = PAPER, state_names=STATES,
                    horizons=tuple(HORIZONS)) -> list[dict]:
    """The A and B comparisons of the states and horizons (module docstring) for one engine."""
    out = []
    all_states = states(params)
    for state in state_names:
        q, qd, tau = all_states[state]
        for horizon in horizons:
            start = time.perf_counter()
            T = TR.transition_jacobians(model, q, qd, tau, steps=HORIZONS[horizon])
            X = flow.exact_transition(T.x0[:9], T.x0[9:], tau, T.duration, params)
            V = flow.admissible_basis(T.x0[:9], T.x0[9:], params)
            rows = judge(T, X, V, model.name, horizon, state=state)
            for r in rows:
                r["cost_s"] = time.perf_counter() - start
            out += rows
    return out


def eigenvalue_rows(model, params: RobotParams = PAPER) -> list[dict]:
    """The rocking frequencies of the locked robot's map against each rocking case's formula:
    one map at ``rocking_1``'s pose, whose principal axis e_1 lies along world x and e_2 along
    world y (the two rocking modes about them are the cases' ``rocking_1`` and ``rocking_2``)."""
    start = time.perf_counter()
    s1, s2 = (cases.setup(c, params, "contact", model.capabilities.friction)
              for c in ("rocking_1", "rocking_2"))
    T = TR.transition_jacobians(model, s1.runs[0][0], np.zeros(9), steps=EIG_STEPS,
                                locked=True, eps=EIG_EPS, order=EIG_ORDER)
    cost = time.perf_counter() - start
    return [judge_eigenvalue(T, s.expected["omega"], params, model.name, s.case, axis,
                             state="locked rest, rocking_1's pose", cost_s=cost)
            for axis, s in enumerate((s1, s2))]


def transition_checks(adapter_or_name, params: RobotParams = PAPER, *, state_names=STATES,
                      horizons=tuple(HORIZONS), eigenvalues: bool = True) -> list[dict]:
    """The comparisons of this module for one contact engine (an adapter, or a registered
    engine's name loaded for ``params``): rows {name, quantity, engine, case, value, bound,
    bound_row, passed, state, steps, duration_s, method, eps, cost_s, ...}; ``state_names``,
    ``horizons`` and ``eigenvalues`` choose a subset."""
    model = as_model(adapter_or_name, params)
    rows = transition_rows(model, params, state_names, horizons)
    return rows + (eigenvalue_rows(model, params) if eigenvalues else [])
