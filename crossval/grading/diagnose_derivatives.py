"""The measure of a submission's derivatives against the exact ones, and the likely causes of a
mismatch (used by :mod:`crossval.families.derivatives.oracle`).

Convention (paper coordinates, :mod:`crossval.grading.reference`): ``dqdd_dq[k, l] =
d qdd_k / d q_l`` and ``dqdd_dqd[k, l] = d qdd_k / d qd_l`` (9, 9), ``dqdd_dtau[k, i] =
d qdd_k / d tau_i`` (9, 4): row = the acceleration component, column = the coordinate
differentiated; ``dM[k, j, l] = d M_kj / d q_l`` (9, 9, 9). qdd(q, qd, tau) is the constrained
rolling dynamics (:func:`crossval.lagrangian.derivatives.acceleration_derivatives`).

Measure (:func:`block_error`): per block, x and y (robot length units) taken in shell radii
(rows 3, 4 divided by R; columns 3, 4 of dqdd/dq and dqdd/dqd multiplied by R) so that every
entry is an angular quantity, then max |got - ref| / (max |ref| + s), s the block's scale of
the robot: g / R (1/s^2) for dqdd/dq, sqrt(g / R) (1/s) for dqdd/dqd, 1 / ((M + 4 m) R^2) for
dqdd/dtau (the scale keeps the measure meaningful where a block vanishes: dqdd/dqd at rest
without damping). The check's value is the worst over blocks and configurations. dM:
|dM - dM_ref|_F / |dM_ref|_F (the mass-matrix check's measure).

Hypotheses (each a recognisable mistake as a transformation of the reference; named when the
submission matches it within the ``derivatives_diagnosis`` bound by the same measure
and 100 times closer than the reference):

* ``transposed``: dqdd/dq, dqdd/dqd or both returned as the reference's transpose (dM: its
  indices in another order);
* ``unprojected``: the derivatives of the unconstrained dynamics M^-1 (F - h) (no rolling rows;
  :func:`crossval.lagrangian.derivatives.free_acceleration_derivatives`): the constraint
  projection missing;
* ``dropped_term``: the KKT derivatives with one term left out: dh/dq, dM/dq . qdd, dh/dqd, or
  the rolling constraint's derivatives (dA/dq, d(Adot qd)/dq, d(Adot qd)/dqd);
* ``velocity_map_derivative``: dqdd/dq taken at fixed nu = T(q) qd, the velocity of a floating
  base in another representation (free joint, mixed, body: :data:`crossval.grading.diagnose.
  REPRESENTATIONS`), where fixed qd belongs: the term dqdd/dnu (dT/dq qd) missing;
* ``fd_step_too_large``: central (or forward) differences of qdd at a step h, h fitted to the
  error by the fixed point h^p <- h^p <e, d(h)> / |d(h)|^2 (p = 2 central, 1 forward; e the
  submission's error, d(h) the error of the reference's own differences at h, so that at the
  submission's step e = d(h)), then confirmed by recomputing the differences at that h;
* ``fd_step_too_small`` (only when nothing above matches): rounding noise, no structure: no
  truncation pattern fits, the error is spread over the entries whose differences carry
  rounding, and its size is that of the reference's own central differences at a step h <=
  1e-7, h estimated from the noise (eps |qdd| / h: h = h_s N(h_s) / N_submission, N the
  root-mean-square error, h_s = 1e-11).

When nothing matches, the error structure: which blocks, rows and columns are off.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from crossval import lagrangian
from crossval.foundations.params import PAPER, RobotParams
from crossval.grading import reference as ref
from crossval.grading.diagnose import REPRESENTATIONS, Diagnosis, velocity_map_in
from crossval.lagrangian import derivatives as D

#: The blocks of ``acceleration_derivatives``, in order, and their shapes.
BLOCKS = ("dqdd_dq", "dqdd_dqd", "dqdd_dtau")
SHAPES = {"dqdd_dq": (9, 9), "dqdd_dqd": (9, 9), "dqdd_dtau": (9, 4), "dM": (9, 9, 9)}
#: What each block's columns differentiate.
COLUMNS = {"dqdd_dq": ref.COORDINATES, "dqdd_dqd": tuple(f"{c}_d" for c in ref.COORDINATES),
           "dqdd_dtau": ("tau1", "tau2", "tau3", "tau4")}
#: The blocks whose variable finite differences perturb (tau enters linearly).
_VARIABLE = {"dqdd_dq": 0, "dqdd_dqd": 1, "dqdd_dtau": 2}
#: Step of the reference's own differences that measures their rounding noise.
NOISE_STEP = 1e-11
#: Largest step whose differences count as rounding-dominated.
SMALL_STEP = 1e-7
#: Largest |cosine| of noise with the reference's blocks (or their transposes).
MAX_STRUCTURE = 0.6
EPS = float(np.finfo(float).eps)


def reference_blocks(q, qd, tau, params: RobotParams = PAPER) -> dict[str, np.ndarray]:
    """The exact dqdd/dq, dqdd/dqd, dqdd/dtau and qdd at (q, qd, tau)."""
    d = D.acceleration_derivatives(q, qd, tau, params)
    return {"dqdd_dq": d.dqdd_dq, "dqdd_dqd": d.dqdd_dqd, "dqdd_dtau": d.dqdd_dtau, "qdd": d.qdd}


def _scale(block: str, params: RobotParams) -> float:
    g_R = params.g / params.R
    return {"dqdd_dq": g_R, "dqdd_dqd": math.sqrt(g_R),
            "dqdd_dtau": 1.0 / (params.total_mass * params.R ** 2)}[block]


def _angular(block: str, X: np.ndarray, params: RobotParams) -> np.ndarray:
    """X with x, y in shell radii (rows 3, 4 / R; columns 3, 4 of the q and qd blocks * R)."""
    X = np.array(X, dtype=float)
    X[3:5] /= params.R
    if block != "dqdd_dtau":
        X[:, 3:5] *= params.R
    return X


def block_error(block: str, got, exact, params: RobotParams = PAPER) -> tuple[float, tuple]:
    """(error, (row, column) of the largest difference) of one block (module docstring)."""
    G, R = _angular(block, got, params), _angular(block, exact, params)
    d = np.abs(G - R)
    if not np.all(np.isfinite(d)):
        bad = np.argwhere(~np.isfinite(d))[0]
        return math.inf, (int(bad[0]), int(bad[1]))
    i, j = np.unravel_index(int(np.argmax(d)), d.shape)
    return float(d.max() / (np.abs(R).max() + _scale(block, params))), (int(i), int(j))


def mass_derivative_error(got, exact) -> tuple[float, tuple]:
    """(|dM - dM_ref|_F / |dM_ref|_F, (k, j, l) of the largest difference)."""
    got, exact = np.asarray(got, dtype=float), np.asarray(exact, dtype=float)
    d = np.abs(got - exact)
    if not np.all(np.isfinite(d)):
        return math.inf, tuple(int(i) for i in np.argwhere(~np.isfinite(d))[0])
    idx = np.unravel_index(int(np.argmax(d)), d.shape)
    return float(np.linalg.norm(got - exact) / np.linalg.norm(exact)), tuple(int(i) for i in idx)


def worst(values: list[dict], refs: list[dict], params: RobotParams = PAPER,
          blocks=BLOCKS) -> tuple[float, int, str, tuple, dict]:
    """(worst error, its configuration index, block, entry, {block: worst over the
    configurations}) of derivative blocks (``dM`` among ``blocks``: the dM measure)."""
    best = (-1.0, 0, blocks[0], (0, 0))
    per = {}
    for b in blocks:
        per[b] = 0.0
        for k, (v, r) in enumerate(zip(values, refs)):
            e, at = (mass_derivative_error(v[b], r[b]) if b == "dM"
                     else block_error(b, v[b], r[b], params))
            per[b] = max(per[b], e)
            if e > best[0]:
                best = (e, k, b, at)
    return (*best, per)


def entry_text(block: str, at: tuple) -> str:
    """``dqdd_dq[3,1] (d x_dd / d theta)``: the block's entry and what it differentiates."""
    if block == "dM":
        k, j, l_ = at
        return (f"dM[{k},{j},{l_}] (d M[{ref.COORDINATES[k]}, {ref.COORDINATES[j]}] / "
                f"d {ref.COORDINATES[l_]})")
    i, j = at
    return f"{block}[{i},{j}] (d {ref.COORDINATES[i]}_dd / d {COLUMNS[block][j]})"


# -- hypotheses -----------------------------------------------------------------------------------
@dataclass
class DerivativeHypothesis:
    """A mistake: ``value(q, qd, tau, exact) -> {block: array}`` (the blocks it changes; the
    others are the reference's), ``exact`` the reference's blocks at that state."""

    name: str
    text: str
    value: Callable
    extras: dict = field(default_factory=dict)


_CONVENTION = ("return row = the acceleration component, column = the coordinate "
               "differentiated (J[k, l] = d qdd_k / d q_l)")


def _transposed(blocks) -> DerivativeHypothesis:
    names = " and ".join(b.replace("dqdd_", "dqdd/") for b in blocks)
    return DerivativeHypothesis(
        "transposed", f"transposed: {names} {'is' if len(blocks) == 1 else 'are'} the "
        f"transpose of the reference's; {_CONVENTION}",
        lambda q, qd, tau, ex, bl=tuple(blocks): {b: ex[b].T for b in bl},
        {"blocks": list(blocks)})


def _unprojected(params) -> DerivativeHypothesis:
    def value(q, qd, tau, ex):
        d = D.free_acceleration_derivatives(q, qd, tau, params)
        return {"dqdd_dq": d.dqdd_dq, "dqdd_dqd": d.dqdd_dqd, "dqdd_dtau": d.dqdd_dtau}
    return DerivativeHypothesis(
        "unprojected", "constraint projection missing: the derivatives are those of the "
        "unconstrained dynamics qdd = M^-1 (F - h) (the robot without the ground: "
        "crossval.lagrangian.derivatives.free_acceleration_derivatives); differentiate the "
        "KKT system [[M, -A^T], [A, 0]] [qdd; lambda] = [F - h; -Adot qd] instead", value)


#: The terms :func:`_dropped` can leave out: (what, text).
DROPPED = {
    "dh_dq": "the bias's derivative dh/dq (h = V + G) is missing from dqdd/dq: it matches the "
             "KKT derivatives with D_q = dM/dq . qdd alone where dM/dq . qdd + dh/dq belongs",
    "dM_dq": "the mass matrix's derivative term dM/dq . qdd is missing from dqdd/dq: it matches "
             "the KKT derivatives with D_q = dh/dq alone where dM/dq . qdd + dh/dq belongs",
    "dh_dqd": "the bias's derivative dh/dqd is missing from dqdd/dqd (the Coriolis terms' "
              "dependence on the rates)",
    "constraint": "the rolling constraint's derivatives are missing: dA/dq^T lambda, "
                  "dA/dq qdd + d(Adot qd)/dq and d(Adot qd)/dqd left out of the KKT "
                  "derivatives (A differentiated as if constant)",
}


def _dropped(term: str, params) -> DerivativeHypothesis:
    def value(q, qd, tau, ex):
        q, qd, tau = (np.asarray(x, dtype=float) for x in (q, qd, tau))
        t = D.terms(q, qd, params)
        F = np.zeros(9)
        F[3:5] = -params.b_roll * qd[3:5]
        F[5:] = tau - params.b_motor * qd[5:]
        lu, z = D.constrained_solve(t.M, t.h, t.A, t.c, F)
        dMq = np.einsum("kjl,j->kl", t.dM, z[:9])
        D_q = {"dh_dq": dMq, "dM_dq": t.dh_dq}.get(term, dMq + t.dh_dq)
        D_qd = np.zeros((9, 9)) if term == "dh_dqd" else t.dh_dqd
        zero = term == "constraint"
        dA = np.zeros_like(t.dA) if zero else t.dA
        dc_dq = np.zeros_like(t.dc_dq) if zero else t.dc_dq
        dc_dqd = np.zeros_like(t.dc_dqd) if zero else t.dc_dqd
        d = D.constrained_derivatives(lu, z, D_q, D_qd, dA, dc_dq, dc_dqd, params)
        return {"dqdd_dq": d.dqdd_dq, "dqdd_dqd": d.dqdd_dqd}
    return DerivativeHypothesis("dropped_term", "dropped term: " + DROPPED[term], value,
                                {"term": term})


def _velocity_map(rep: str, params, h: float = 1e-5) -> DerivativeHypothesis:
    def value(q, qd, tau, ex):
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        Tp = np.linalg.pinv(velocity_map_in(rep, q))
        dTqd = np.empty((10, 9))  # column l: dT/dq_l qd
        for ll in range(9):
            e = np.zeros(9)
            e[ll] = h
            dTqd[:, ll] = (velocity_map_in(rep, q + e) - velocity_map_in(rep, q - e)) @ qd / (2 * h)
        return {"dqdd_dq": ex["dqdd_dq"] - ex["dqdd_dqd"] @ Tp @ dTqd}
    return DerivativeHypothesis(
        "velocity_map_derivative",
        f"the velocity map's derivative is missing: dqdd/dq matches the derivative at fixed "
        f"nu = T(q) qd for a floating base in {REPRESENTATIONS[rep]} where fixed qd belongs; "
        f"add dqdd/dnu (dT/dq qd) (T: qd -> nu, crossval.grading.diagnose.velocity_map_in)",
        value, {"representation": rep})


def hypotheses(params: RobotParams = PAPER) -> list[DerivativeHypothesis]:
    """Every listed hypothesis of the acceleration derivatives (module docstring), in order."""
    out = [_transposed(b) for b in (("dqdd_dq",), ("dqdd_dqd",), ("dqdd_dq", "dqdd_dqd"))]
    out.append(_unprojected(params))
    out += [_dropped(t, params) for t in DROPPED]
    out += [_velocity_map(rep, params) for rep in REPRESENTATIONS]
    return out


def mass_derivative_orders() -> list[tuple[tuple[int, int, int], str]]:
    """(axes, text) of dM returned with its indices in another order: the returned array is
    ``dM_ref.transpose(axes)``; of the orders M's symmetry (dM[k, j, l] = dM[j, k, l]) makes
    equal, one each."""
    names = ("k", "j", "l")
    out = []
    for axes, where in (((2, 0, 1), "first"), ((0, 2, 1), "in the middle")):
        got = ", ".join(names[a] for a in axes)
        out.append((axes, f"transposed: dM's indices in another order: it holds d M_kj / d q_l "
                          f"at [{got}] (the differentiated coordinate {where}); return "
                          "dM[k, j, l] = d M_kj / d q_l (the differentiated coordinate last)"))
    return out


# -- finite differences -------------------------------------------------------------------------
def finite_difference(block: str, q, qd, tau, h: float, scheme: str = "central",
                      params: RobotParams = PAPER) -> np.ndarray:
    """The block by differences of the exact qdd(q, qd, tau) at step h (``central`` or
    ``forward``), each column perturbing one variable by h."""
    x = [np.array(q, dtype=float), np.array(qd, dtype=float), np.array(tau, dtype=float)]
    v = _VARIABLE[block]

    def f(xv):
        args = list(x)
        args[v] = xv
        return lagrangian.accelerations(*args, params)

    base = None if scheme == "central" else f(x[v])
    cols = []
    for ll in range(len(x[v])):
        e = np.zeros(len(x[v]))
        e[ll] = h
        if scheme == "central":
            cols.append((f(x[v] + e) - f(x[v] - e)) / (2 * h))
        else:
            cols.append((f(x[v] + e) - base) / h)
    return np.column_stack(cols)


def _flat(arrays) -> np.ndarray:
    return np.concatenate([np.ravel(a) for a in arrays])


def fit_step(block: str, values, refs, states, scheme: str, params: RobotParams = PAPER,
             h0: float = 1e-3, iterations: int = 12) -> float | None:
    """The step h whose differences (``scheme``) of the reference give the submission's error
    of ``block``: the fixed point h^p <- h^p <e, d(h)> / |d(h)|^2 (module docstring); None when
    the error does not have the sign or size of a truncation error."""
    order = 2 if scheme == "central" else 1
    e = _flat([v[block] - r[block] for v, r in zip(values, refs)])
    h = h0
    for _ in range(iterations):
        d = _flat([finite_difference(block, *s, h, scheme, params) - r[block]
                   for s, r in zip(states, refs)])
        dd = float(d @ d)
        ratio = float(e @ d) / dd if dd > 0 else math.nan
        if not ratio > 0:
            return None
        new = h * ratio ** (1.0 / order)
        if not 1e-12 < new < 1.0:
            return None
        done = abs(new / h - 1.0) < 1e-9
        h = new
        if done:
            break
    return h


def _spread(x: np.ndarray) -> float:
    """The fraction of the entries within 1e-3 of the largest |x|."""
    a = np.abs(x)
    return float(np.mean(a >= 1e-3 * a.max())) if a.size and a.max() > 0 else 0.0


def _cosine(a: np.ndarray, b: np.ndarray) -> float:
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    return float(abs(a @ b) / (na * nb)) if na > 0 and nb > 0 else 0.0


def noise_signature(values, refs, states, blocks, params: RobotParams = PAPER) -> dict | None:
    """How the submission's error compares with the rounding noise of the reference's own
    central differences at h_s = :data:`NOISE_STEP`, over the entries of ``blocks`` whose
    differences carry rounding: ``step`` (the step whose noise has the error's root-mean-square
    size, h_s N(h_s) / N), ``spread`` and ``reference_spread`` (:func:`_spread` of the error and
    of the noise: rounding is spread like the reference's own), ``structure`` (the largest
    |cosine| of the error with the reference's blocks and their transposes: noise has none);
    None when no entry carries rounding."""
    mine, theirs, exact, flipped = [], [], [], []
    for b in blocks:
        for v, r, s in zip(values, refs, states):
            noise = _angular(b, finite_difference(b, *s, NOISE_STEP, "central", params) - r[b],
                             params)
            carry = np.abs(noise) > 0
            mine.append(_angular(b, v[b] - r[b], params)[carry])
            theirs.append(noise[carry])
            exact.append(_angular(b, r[b], params)[carry])
            if r[b].shape[0] == r[b].shape[1]:
                flipped.append(_angular(b, r[b], params).T[carry])
            else:
                flipped.append(np.zeros(int(carry.sum())))
    e, n = np.concatenate(mine), np.concatenate(theirs)
    rms_e, rms_n = float(np.sqrt(np.mean(e ** 2))) if e.size else 0.0, \
        float(np.sqrt(np.mean(n ** 2))) if n.size else 0.0
    if not (rms_e > 0 and rms_n > 0):
        return None
    return {"step": NOISE_STEP * rms_n / rms_e, "spread": _spread(e),
            "reference_spread": _spread(n), "entries": int(e.size),
            "structure": max(_cosine(e, np.concatenate(exact)),
                             _cosine(e, np.concatenate(flipped)))}


# -- the diagnosis ------------------------------------------------------------------------------
def _match(compare, hyp_values, values, err_ref: float, bound: float) -> float | None:
    """The submission's error against the hypothesis' values when it names the mistake
    (within ``bound`` and 100 times closer than the reference), else None."""
    try:
        e = compare(values, hyp_values)
    except Exception:  # a hypothesis may itself fail at a state
        return None
    return e if (e <= bound and e < 1e-2 * err_ref) else None


def diagnose_acceleration(values, refs, states, err_ref: float, *, bound: float,
                          check_tol: float, params: RobotParams = PAPER) -> Diagnosis:
    """The likely causes of failing acceleration derivatives: ``values``, ``refs`` ({block:
    array} per state), ``states`` ((q, qd, tau) per state), ``err_ref`` the check's error,
    ``check_tol`` its bound (the failing blocks are those above it)."""
    def compare(vs, hs):
        return worst(vs, hs, params)[0]

    found, kept = [], []
    for h in hypotheses(params):
        try:
            hv = [{**r, **h.value(*s, r)} for s, r in zip(states, refs)]
        except Exception:
            continue
        e = _match(compare, hv, values, err_ref, bound)
        if e is None:
            continue
        entry = {"name": h.name, "text": h.text, "residual": float(e), **h.extras}
        same = next((d for d, v in zip(found, kept) if compare(v, hv) <= bound), None)
        if same is not None:  # the same derivatives as a mistake already named
            same.setdefault("equivalent", []).append(
                {k: v for k, v in entry.items() if k != "text"})
            same["text"] += f" (equally: {_short(h)}, the same derivatives for this robot)"
            continue
        found.append(entry)
        kept.append(hv)
    per = worst(values, refs, params)[4]
    failing = [b for b in ("dqdd_dq", "dqdd_dqd") if per[b] > check_tol]
    if not found and failing and per["dqdd_dtau"] <= check_tol:
        found += _fd_large(values, refs, states, failing, err_ref, bound, params, compare)
    if not found:
        found += _fd_small(values, refs, states, [b for b in BLOCKS if per[b] > check_tol],
                           compare, err_ref, check_tol, params)
    if found:
        return Diagnosis(" | ".join(d["text"] for d in found), found)
    det, summary = error_structure(values, refs, check_tol, params)
    return Diagnosis("no recognised pattern; error structure: " + summary, [], det)


def _short(h: DerivativeHypothesis) -> str:
    rep = h.extras.get("representation")
    return f"a floating base in {REPRESENTATIONS[rep]}" if rep else h.name


def _fd_large(values, refs, states, failing, err_ref, bound, params, compare) -> list[dict]:
    out = []
    for scheme, optimum in (("central", EPS ** (1 / 3)), ("forward", EPS ** 0.5)):
        steps = {}
        for b in failing:
            h = fit_step(b, values, refs, states, scheme, params)
            if h is None or h <= optimum:
                break
            steps[b] = h
        if len(steps) != len(failing):
            continue
        hv = [{**r, **{b: finite_difference(b, *s, h, scheme, params) for b, h in steps.items()}}
              for s, r in zip(states, refs)]
        e = _match(compare, hv, values, err_ref, bound)
        if e is None:
            continue
        what = ", ".join(f"{b.replace('dqdd_', 'dqdd/')} h = {h:.3g}" for b, h in steps.items())
        out.append({"name": "fd_step_too_large", "residual": float(e), "scheme": scheme,
                    "steps": steps,
                    "text": f"finite-difference step too large: the error is the truncation "
                            f"error of {scheme} differences ({what}; fitted to the error "
                            f"against the exact derivatives and confirmed by recomputing the "
                            f"differences at that step); use a step near {optimum:.1g} "
                            f"({'eps^(1/3)' if scheme == 'central' else 'sqrt(eps)'}) or "
                            f"exact derivatives"})
        break
    return out


def _fd_small(values, refs, states, failing, compare, err_ref, check_tol, params) -> list[dict]:
    if not failing:
        return []
    for scheme in ("central", "forward"):  # a truncation pattern explains half: not noise
        for b in failing:
            h = None if b == "dqdd_dtau" else fit_step(b, values, refs, states, scheme, params)
            if h is not None:
                hv = [{**r, b: finite_difference(b, *s, h, scheme, params)}
                      for s, r in zip(states, refs)]
                if compare(values, hv) < 0.5 * err_ref:
                    return []
    try:
        noise = noise_signature(values, refs, states, failing, params)
    except Exception:
        return []
    if (noise is None or not noise["step"] <= SMALL_STEP or noise["structure"] > MAX_STRUCTURE
            or noise["spread"] < 0.5 * noise["reference_spread"]):
        return []
    h = noise["step"]
    return [{"name": "fd_step_too_small", "residual": float(err_ref), "step": h,
             "signature": noise,
             "text": f"finite-difference step too small: the error is rounding noise, no "
                     f"structure (no truncation pattern fits, cosine with the reference "
                     f"{noise['structure']:.2f}; spread over the {noise['entries']} entries "
                     f"whose differences carry rounding like the reference's own noise), the "
                     f"size of central differences at h ~ {h:.1g} "
                     f"(estimated from the rounding noise of the reference's own differences, "
                     f"~eps |qdd| / h); use a step near {EPS ** (1 / 3):.1g} (central, "
                     f"eps^(1/3)) or exact derivatives"}]


def error_structure(values, refs, tol: float, params: RobotParams = PAPER) -> tuple[dict, str]:
    """(details, one-line summary) of which blocks, rows and columns are off by more than tol
    (the check's measure, per configuration)."""
    det, parts = {}, []
    for b in BLOCKS:
        rows, cols = set(), set()
        for v, r in zip(values, refs):
            G, R = _angular(b, v[b], params), _angular(b, r[b], params)
            off = np.abs(G - R) / (np.abs(R).max() + _scale(b, params)) > tol
            rows |= {int(i) for i in np.flatnonzero(off.any(axis=1))}
            cols |= {int(j) for j in np.flatnonzero(off.any(axis=0))}
        if rows:
            det[b] = {"rows_off": sorted(rows), "columns_off": sorted(cols)}
            parts.append(f"{b.replace('dqdd_', 'dqdd/')} rows "
                         f"{', '.join(ref.COORDINATES[i] for i in sorted(rows))}, columns "
                         f"{', '.join(COLUMNS[b][j] for j in sorted(cols))}")
    return det, ("; ".join(parts) if parts else "no single entry off by more than the bound")


def diagnose_mass_derivative(values, refs, err_ref: float, *, bound: float) -> Diagnosis:
    """dM returned with its indices in another order (:func:`mass_derivative_orders`)."""
    found = []
    for axes, text in mass_derivative_orders():
        e = max(mass_derivative_error(v, r.transpose(axes))[0] for v, r in zip(values, refs))
        if e <= bound and e < 1e-2 * err_ref:
            found.append({"name": "transposed", "text": text, "residual": float(e),
                          "axes": list(axes)})
    if found:
        return Diagnosis(" | ".join(d["text"] for d in found), found)
    return Diagnosis("no recognised pattern", [], None)
