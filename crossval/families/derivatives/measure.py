"""What the derivatives family measures, on any robot: each model's derivatives of the
constrained rolling dynamics against the exact ones, the exact ones against complex steps, and
the rocking frequencies of the locked robot's linearization against the known-answer closed
forms.

Paper coordinates throughout: q, qd (9,), tau (4,) on a1..a4. The six derivative blocks
(:data:`BLOCKS`), each a Jacobian with the differentiated coordinate last:

* ``dqdd_dq``, ``dqdd_dqd`` (9, 9), ``dqdd_dtau`` (9, 4): of qdd(q, qd, tau), the rolling
  dynamics' accelerations (the KKT system of :mod:`crossval.lagrangian.derivatives`);
* ``dM_dq`` (9, 9, 9) [k, j, l] = dM_kj / dq_l; ``dh_dq``, ``dh_dqd`` (9, 9): of the bias
  h = V + G.

An error is :func:`rel`: max |got - ref| / max |ref| over the block (the absolute error where
the reference block is zero).

The complex step (:func:`complex_step_blocks`) evaluates the model's own generated terms
(``crossval/lagrangian/_generated/lagrangian_<variant>.py``, not the derivative file) with
:mod:`cmath` at x + i h e_l, h = 1e-30, and solves the KKT system in complex arithmetic:
Im(.) / h is the derivative with no subtraction, exact to rounding.

The rocking frequencies (:func:`rocking`): the rocking cases of :mod:`crossval.known.cases`
(the locked robot at rest, the pendulums at the angles that put its centre of mass at d below
the centre), their closed form omega^2 = M_t g d / (I_G,k + M_t (R - d)^2), against the
eigenvalue pair of the linearization A_x (18, 18) whose mode turns the shell about world x
(the axis the case rocks about): A_x must have exactly two oscillatory pairs away from zero,
purely imaginary (:func:`rocking_frequency`); the error counts the largest real part of those
eigenvalues too (a growing or decaying mode is no rocking at that frequency).
"""

from __future__ import annotations

import functools
import math
from importlib import resources

import numpy as np

from crossval.errors import ParameterError
from crossval.foundations.conventions import euler_rates_to_world_omega_matrix
from crossval.foundations.params import RobotParams
from crossval.grading import reference as oracle_reference
from crossval.known import cases as known_cases
from crossval.lagrangian import _ptuple
from crossval.lagrangian import derivatives as exact

#: The derivative blocks compared, in table order, and how the report names them.
BLOCKS = {"dqdd_dq": "dqdd/dq", "dqdd_dqd": "dqdd/dqd", "dqdd_dtau": "dqdd/dtau",
          "dM_dq": "dM/dq", "dh_dq": "dh/dq", "dh_dqd": "dh/dqd"}
#: The rocking cases of :mod:`crossval.known.cases` whose frequency the linearization gives.
ROCKING = tuple(c for c in known_cases.CASES if c.startswith("rocking"))
#: Complex step (no subtraction: any step far below sqrt(eps) gives the derivative exactly).
COMPLEX_STEP = 1e-30
#: Eigenvalues below FLOOR_FRACTION sqrt(g / R) (rad/s) count as zero: a defective zero block
#: of A_x spreads its eigenvalues by about sqrt(eps) |A_x| (~1e-7 sqrt(g / R)).
FLOOR_FRACTION = 1e-4
#: The number of oscillatory pairs of the locked robot at rest (rocking about two axes).
ROCKING_PAIRS = 2
#: A rocking mode's shell angular velocity lies along world x within this cosine.
AXIS_COSINE = 0.999


def rel(got, ref) -> float:
    """max |got - ref| / max |ref| over a block (max |ref| = 0: the absolute error); inf for a
    block of another shape or with a non-finite entry."""
    got, ref = np.asarray(got, dtype=float), np.asarray(ref, dtype=float)
    if got.shape != ref.shape or not np.all(np.isfinite(got)):
        return math.inf
    scale = float(np.max(np.abs(ref))) if ref.size else 0.0
    err = float(np.max(np.abs(got - ref))) if ref.size else 0.0
    return err / scale if scale > 0 else err


# -- the states ------------------------------------------------------------------------------
def reference_states(quick: bool, params: RobotParams) -> list[tuple[str, np.ndarray, np.ndarray,
                                                                      np.ndarray]]:
    """(name, q, qd, tau) at the oracle's reference configurations
    (:func:`crossval.grading.reference.configurations`; ``quick``: its quick subset) with the
    oracle's torques there (:func:`crossval.families.derivatives.oracle.torques`: seeded draws
    times a bob's gravity torque m g r_p), the states the oracle grades a submission's
    derivatives at."""
    from crossval.families.derivatives import oracle

    configs = oracle_reference.configurations(quick)
    tau = oracle.torques(configs, params)
    return [(c.name, np.array(c.q), np.array(c.qd), np.array(t)) for c, t in zip(configs, tau)]


# -- the blocks --------------------------------------------------------------------------------
def exact_blocks(q, qd, tau, params: RobotParams, variant: str = "corrected") -> dict:
    """The six blocks of the exact model (:data:`BLOCKS`)."""
    t = exact.terms(q, qd, params, variant)
    d = exact.acceleration_derivatives(q, qd, tau, params, variant)
    return {"dqdd_dq": d.dqdd_dq, "dqdd_dqd": d.dqdd_dqd, "dqdd_dtau": d.dqdd_dtau,
            "dM_dq": t.dM, "dh_dq": t.dh_dq, "dh_dqd": t.dh_dqd}


def engine_blocks(adapter, q, qd, tau) -> dict:
    """The six blocks from an engine's own derivatives (:mod:`crossval.engines.derivatives_`)."""
    from crossval.engines import derivatives_

    d = derivatives_.acceleration_derivatives(adapter, q, qd, tau)
    t = derivatives_.term_derivatives(adapter, q, qd)
    return {"dqdd_dq": d.dqdd_dq, "dqdd_dqd": d.dqdd_dqd, "dqdd_dtau": d.dqdd_dtau,
            "dM_dq": t["dM"], "dh_dq": t["dh_dq"], "dh_dqd": t["dh_dqd"]}


def has_derivatives(name: str) -> bool:
    """Whether the engine ``name`` has derivatives here (:mod:`crossval.engines.derivatives_`)."""
    from crossval.engines import derivatives_

    return name in derivatives_.DERIVATIVES


@functools.cache
def _complex_model(variant: str) -> dict:
    """The model's generated module executed with cmath's sin, cos and sqrt."""
    src = (resources.files("crossval.lagrangian") / "_generated"
           / f"lagrangian_{variant}.py").read_text()
    header = "from math import cos, sin, sqrt\n"
    if header not in src:
        raise ParameterError(f"lagrangian_{variant}.py: no line {header.strip()!r} to replace")
    ns: dict = {}
    exec(compile(src.replace(header, "from cmath import cos, sin, sqrt\n"),  # noqa: S102
                 f"complex_lagrangian_{variant}", "exec"), ns)
    return ns


def _complex_terms(variant: str, q, qd, P):
    M, V, G, A, c = _complex_model(variant)["dynamics"](list(q), list(qd), P)
    return (np.array(M).reshape(9, 9), np.array(V) + np.array(G), np.array(A).reshape(2, 9),
            np.array(c))


def _complex_qdd(variant: str, q, qd, tau, params: RobotParams) -> np.ndarray:
    """qdd of the rolling KKT system in complex arithmetic (F of Eq. 30 written out here)."""
    M, h, A, c = _complex_terms(variant, q, qd, _ptuple(params))
    K = np.zeros((11, 11), dtype=complex)
    K[:9, :9], K[:9, 9:], K[9:, :9] = M, -A.T, A
    F = np.zeros(9, dtype=complex)
    F[3:5] = -params.b_roll * qd[3:5]
    F[5:] = tau - params.b_motor * qd[5:]
    return np.linalg.solve(K, np.concatenate([F - h, -c]))[:9]


def _cs(fn, x) -> np.ndarray:
    """Columns Im fn(x + i h e_l) / h (the last index is the differentiated coordinate)."""
    x = np.asarray(x, dtype=float)
    return np.stack([np.imag(fn(x + 1j * COMPLEX_STEP * e)) / COMPLEX_STEP
                     for e in np.eye(x.size)], axis=-1)


def complex_step_blocks(q, qd, tau, params: RobotParams, variant: str = "corrected") -> dict:
    """The six blocks by complex steps through the model's generated terms (module docstring)."""
    P = _ptuple(params)
    tau = np.asarray(tau, dtype=float)
    return {
        "dqdd_dq": _cs(lambda x: _complex_qdd(variant, x, qd, tau, params), q),
        "dqdd_dqd": _cs(lambda x: _complex_qdd(variant, q, x, tau, params), qd),
        "dqdd_dtau": _cs(lambda x: _complex_qdd(variant, q, qd, x, params), tau),
        "dM_dq": _cs(lambda x: _complex_terms(variant, x, qd, P)[0], q),
        "dh_dq": _cs(lambda x: _complex_terms(variant, x, qd, P)[1], q),
        "dh_dqd": _cs(lambda x: _complex_terms(variant, q, x, P)[1], qd),
    }


def block_errors(got: dict, ref: dict) -> dict[str, float]:
    """{block: :func:`rel`} of two sets of blocks."""
    return {k: rel(got[k], ref[k]) for k in BLOCKS}


def worst_errors(per_state: dict[str, dict[str, float]]) -> dict[str, dict]:
    """{block: {"value": the largest error, "where": its state's name, "values": {state:
    error}}} of {state: {block: error}}."""
    out = {}
    for k in BLOCKS:
        values = {name: errs[k] for name, errs in per_state.items()}
        where = max(values, key=lambda n: -1.0 if values[n] != values[n] else values[n])
        worst = max(values.values(), key=lambda v: math.inf if v != v else v)
        out[k] = {"value": float(worst), "where": where,
                  "values": {n: float(v) for n, v in values.items()}}
    return out


# -- the rocking frequencies ------------------------------------------------------------------
def rocking_frequency(A_x, q0, expected: float, params: RobotParams) -> dict:
    """The rocking frequency (rad/s) in ``A_x`` (18, 18) at the rest state ``q0`` and its
    relative error to ``expected``: {"omega", "error", "modes": the oscillatory pairs found,
    "problem": "" or why the mode structure is not the locked robot's (then error = inf)}."""
    floor = FLOOR_FRACTION * math.sqrt(params.g / params.R)
    lam, vec = np.linalg.eig(np.asarray(A_x, dtype=float))
    big = np.abs(lam) > floor
    pairs = int(np.sum(big & (lam.imag > 0)))
    out = {"omega": math.nan, "error": math.inf, "modes": pairs, "problem": ""}
    if int(big.sum()) != 2 * ROCKING_PAIRS or pairs != ROCKING_PAIRS:
        out["problem"] = (f"{int(big.sum())} eigenvalues away from zero, expected "
                          f"{2 * ROCKING_PAIRS} (two rocking pairs)")
        return out
    growth = float(np.max(np.abs(lam[big].real)))
    E_W = euler_rates_to_world_omega_matrix(q0[0], q0[1])
    about_x = []
    for k in np.flatnonzero(big & (lam.imag > 0)):
        w = np.abs(E_W @ vec[:3, k])
        if w[0] > AXIS_COSINE * np.linalg.norm(w):
            about_x.append(float(lam[k].imag))
    if len(about_x) != 1:
        out["problem"] = f"{len(about_x)} modes turn the shell about world x, expected 1"
        return out
    out["omega"] = about_x[0]
    out["error"] = max(abs(about_x[0] - expected), growth) / expected
    return out


def rocking_setups(params: RobotParams) -> tuple[dict, dict]:
    """({case: (q0 (9,), expected omega rad/s, formula)}, {case: why not}) of :data:`ROCKING`:
    a robot whose pendulums give no body of the case's shape has the case not run."""
    setups, not_run = {}, {}
    for case in ROCKING:
        try:
            s = known_cases.setup(case, params, "exact")
        except ParameterError as exc:
            not_run[case] = str(exc)
            continue
        setups[case] = (np.array(s.runs[0][0]), float(s.expected["omega"]), s.formula)
    return setups, not_run


def rocking(linearize, params: RobotParams) -> dict:
    """{"cases": {case: {"expected", "formula", **:func:`rocking_frequency`}}, "not_run"} with
    ``linearize(q0) -> A_x`` a model's linearization of the locked robot at rest at q0."""
    setups, not_run = rocking_setups(params)
    cases = {}
    for case, (q0, omega, formula) in setups.items():
        got = rocking_frequency(linearize(q0), q0, omega, params)
        cases[case] = {"expected": omega, "formula": formula, **got}
    return {"cases": cases, "not_run": not_run}


def exact_linearization(params: RobotParams, variant: str = "corrected"):
    """``q0 -> A_x`` of the exact model (``variant``), locked, at rest."""
    return lambda q0: exact.linearization(q0, np.zeros(9), params=params, variant=variant,
                                          locked=True)[0]


def engine_linearization(adapter):
    """``q0 -> A_x`` of an engine with derivatives, locked, at rest."""
    from crossval.engines import derivatives_

    return lambda q0: derivatives_.linearization(adapter, q0, np.zeros(9), locked=True)[0]
