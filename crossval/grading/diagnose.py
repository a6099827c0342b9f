"""Likely causes of a mismatch, found by testing hypotheses.

Each :class:`Hypothesis` is a recognisable mistake expressed as a transformation of the
reference: "the implementation reads degrees", "x and y are swapped", ... It gives what a
model with that mistake would return (M, bias, G, energy, constraint matrix, trajectory). A
failing check evaluates every applicable hypothesis with the same error measure as the check
and names those the implementation matches within the ``oracle_diagnosis`` bound (matrices) or
``oracle_diagnosis_trajectory`` (trajectories, also 100 times closer than the reference).

Recognised (each has a deliberately wrong implementation in tests/oracle_fakes.py):

* ``degrees``: angles in degrees (matrices: the reference evaluated at the angles * pi/180;
  trajectories: the angles 180/pi times the reference);
* ``omega_frame``: world vs body angular velocity (M, bias, energy: the free-body mass matrix
  mapped with E_W, Eq. 11, where E_B, Eq. 12, belongs; constraint, trajectory: body omega
  in the no-slip rows where world omega belongs);
* ``block_layout``: rows/columns in another order (translation first as for a floating base,
  or pendulums first). A *transposed* M cannot be diagnosed: M is symmetric, M^T = M;
* ``xy_swap``: x and y swapped (in and out);
* ``rolling_sign``: the rolling constraint with the sign of R flipped (xd = -R W_omega_y,
  yd = +R W_omega_x): the shell rolls the wrong way;
* ``quaternion_order``: orientation from a quaternion read in the wrong order (x, y, z, w)
  <-> (w, x, y, z) (trajectories);
* ``paper_literal``: the paper's Eq. 22-24 as printed (the bobs' rotational kinetic energy
  counted twice): ``crossval.lagrangian.mass_matrix(q, variant="paper_literal")``.

Added by :func:`extra_hypotheses` and :mod:`crossval.grading.diagnose_search` (fakes in
tests/oracle_fakes.py ``DIAGNOSES``, tests in tests/test_oracle_diagnoses.py):
``permuted_coordinates`` (any order in and out; M and G searched by branch and bound, the
named orders listed for every kind), ``block_layout`` for any output order (M, G, bias),
``pendulums_permuted``, ``axis_sign`` (any one of the nine), ``gravity_sign``,
``gravity_missing_from_bias``, ``gravity_counted_twice``, ``euler_convention`` (z-y-x, z-y-z,
x-y-z), ``velocity_representation`` (a floating base's M in one velocity representation mapped
as another: a free joint's [W_v, B_omega], mixed [W_v, W_omega], body-fixed [B_v, B_omega]),
``velocity_map_derivative`` (the bias mapped without T^T M Tdot qd, each representation),
``wrong_parameter`` (R, M, m, r_p, r_m, g, bob_inertia fitted one at a time, matrices
only) and, for trajectories, ``time_shift`` and ``pendulums_permuted`` (a file's pendulum
columns in another order). Every failing check gets
``details["diagnoses"]`` (name, text, residual, extras) and, when nothing matches,
``details["error_structure"]`` (:func:`diagnose_matrices`, :func:`diagnose_trajectory`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from crossval import lagrangian
from crossval.foundations.conventions import (
    euler_rates_to_world_omega_matrix,
    euler_zxz_to_matrix,
    matrix_to_euler_zxz,
    matrix_to_quat_wxyz,
    paper_velocity_jacobian,
    quat_wxyz_to_matrix,
)
from crossval.foundations.params import PAPER, RobotParams
from crossval.grading import diagnose_search as ds
from crossval.grading import reference as ref

_DEG = np.ones(9)
_DEG[list(ref.ANGLE_INDEX)] = math.pi / 180.0  # q_rad = _DEG * q_read_as_degrees

_SWAP = np.array([0, 1, 2, 4, 3, 5, 6, 7, 8])
_TRANSLATION_FIRST = np.array([3, 4, 0, 1, 2, 5, 6, 7, 8])
_PENDULUMS_FIRST = np.array([5, 6, 7, 8, 0, 1, 2, 3, 4])

TEXT = {
    "degrees": "degrees vs radians: the angles (phi, theta, psi, a1..a4) look like degrees "
               "(matches the reference with angles scaled by 180/pi); use radians",
    "omega_frame_dynamics": "world vs body angular velocity: matches the free-body mass matrix "
                            "mapped with E_W (world omega, paper Eq. 11) where E_B (body omega, "
                            "Eq. 12) belongs; the bobs' velocities B_omega x p_i need B_omega",
    "omega_frame_constraint": "world vs body angular velocity: the no-slip rows use body omega "
                              "(E_B, Eq. 12) where world omega belongs: xd = R W_omega_y, "
                              "yd = -R W_omega_x (E_W, Eq. 11)",
    "translation_first": "block layout: rows/columns ordered [x, y, phi, theta, psi, a1..a4] "
                         "(translation first, floating-base style); return paper order "
                         "[phi, theta, psi, x, y, a1..a4]",
    "pendulums_first": "block layout: rows/columns ordered [a1..a4, phi, theta, psi, x, y]; "
                       "return paper order [phi, theta, psi, x, y, a1..a4]",
    "xy_swap": "x/y swapped: matches the reference with x and y exchanged",
    "rolling_sign": "sign flip in the rolling constraint: consistent with xd = -R W_omega_y, "
                    "yd = +R W_omega_x (paper Eq. 28-29 read with the wrong sign), so the shell "
                    "rolls the wrong way",
    "quaternion_order": "quaternion order: the orientation matches a quaternion read in the "
                        "wrong order ((x, y, z, w) taken as (w, x, y, z) or back); convert with "
                        "crossval.foundations.conventions.wxyz_to_xyzw / xyzw_to_wxyz",
    "gravity_sign": "gravity sign: G is -dU/dq (the bias V - G consistent with it; Drake's "
                    "CalcGravityGeneralizedForces returns tau_g = -G): return G = +dU/dq and "
                    "bias = V + G",
    "gravity_missing_from_bias": "gravity missing from the bias: bias = V (Coriolis/"
                                 "centripetal only, what Drake's CalcBiasTerm returns) where "
                                 "V + G belongs",
    "gravity_counted_twice": "gravity counted twice in the bias: bias = V + 2 G where V + G "
                             "belongs",
    "pendulum_columns": "pendulum columns in another order: the file's a1, a2, a3, a4 are the "
                        "reference's {order}; write a_i for the pendulum on motor axis u_i "
                        "(crossval.foundations.params.motor_axes), in that order",
    "time_shift": "time shift: the samples match the reference at t + {shift:.6g} s "
                  "(off by a constant {shift:.6g} s; {samples:.3g} samples)",
    "paper_literal": "Eq. 22-24 double counting: matches crossval.lagrangian with "
                     "variant='paper_literal' (the bobs' rotational kinetic energy counted "
                     "twice, as printed); use the corrected kinetic energy",
}


def _perm_matrix_fn(fn, perm):
    return lambda q: fn(q)[np.ix_(perm, perm)]


@dataclass
class Hypothesis:
    name: str
    text: str
    mass_matrix: Callable | None = None
    bias: Callable | None = None
    gravity: Callable | None = None
    energy: Callable | None = None
    constraint: Callable | None = None
    extras: dict = field(default_factory=dict)


def _energy_of_mass(mass_fn, params: RobotParams = PAPER):
    return lambda q, qd: 0.5 * qd @ mass_fn(q) @ qd + lagrangian.potential_energy(q, params)


class _BoundLagrangian:
    """crossval.lagrangian with ``params`` bound (keeps the hypothesis lambdas short)."""

    def __init__(self, params):
        self.p = params

    def mass_matrix(self, q, variant="corrected"):
        return lagrangian.mass_matrix(q, self.p, variant)

    def coriolis(self, q, qd, variant="corrected"):
        return lagrangian.coriolis(q, qd, self.p, variant)

    def gravity(self, q):
        return lagrangian.gravity(q, self.p)

    def energy(self, q, qd, variant="corrected"):
        return lagrangian.energy(q, qd, self.p, variant)

    def constraint_matrix(self, q):
        return lagrangian.constraint_matrix(q, self.p)


def matrix_hypotheses(params: RobotParams = PAPER) -> list[Hypothesis]:
    """The listed hypotheses of the original set (see :func:`extra_hypotheses` for the rest)."""
    L = _BoundLagrangian(params)
    P = params

    def mw(q):
        return ref.mass_matrix_world_omega(q, P)
    out = [
        Hypothesis("degrees", TEXT["degrees"],
                   mass_matrix=lambda q: L.mass_matrix(_DEG * q),
                   bias=lambda q, qd: ref.bias(_DEG * q, _DEG * qd, P),
                   gravity=lambda q: L.gravity(_DEG * q),
                   energy=lambda q, qd: L.energy(_DEG * q, _DEG * qd),
                   constraint=lambda q: L.constraint_matrix(_DEG * q)),
        Hypothesis("omega_frame", TEXT["omega_frame_dynamics"],
                   mass_matrix=mw,
                   bias=lambda q, qd: ref.numeric_coriolis(mw, q, qd) + L.gravity(q),
                   energy=_energy_of_mass(mw, P)),
        Hypothesis("omega_frame", TEXT["omega_frame_constraint"],
                   constraint=lambda q: ref.constraint_world_to_body(q, L.constraint_matrix(q))),
        Hypothesis("xy_swap", TEXT["xy_swap"],
                   mass_matrix=lambda q: L.mass_matrix(q[_SWAP])[np.ix_(_SWAP, _SWAP)],
                   bias=lambda q, qd: ref.bias(q[_SWAP], qd[_SWAP], P)[_SWAP],
                   gravity=lambda q: L.gravity(q[_SWAP])[_SWAP],
                   energy=lambda q, qd: L.energy(q[_SWAP], qd[_SWAP]),
                   constraint=lambda q: L.constraint_matrix(q[_SWAP])[:, _SWAP]),
        Hypothesis("rolling_sign", TEXT["rolling_sign"],
                   constraint=lambda q: L.constraint_matrix(q) * np.where(
                       np.arange(9) < 3, -1.0, 1.0)),
        Hypothesis("paper_literal", TEXT["paper_literal"],
                   mass_matrix=lambda q: L.mass_matrix(q, variant="paper_literal"),
                   bias=lambda q, qd: ref.bias(q, qd, P, variant="paper_literal"),
                   energy=lambda q, qd: L.energy(q, qd, variant="paper_literal")),
    ]
    for name, perm in (("translation_first", _TRANSLATION_FIRST),
                       ("pendulums_first", _PENDULUMS_FIRST)):
        out.append(Hypothesis(
            "block_layout", TEXT[name],
            mass_matrix=_perm_matrix_fn(L.mass_matrix, perm),
            bias=(lambda p: lambda q, qd: ref.bias(q, qd, P)[p])(perm),
            gravity=(lambda p: lambda q: L.gravity(q)[p])(perm),
            constraint=(lambda p: lambda q: L.constraint_matrix(q)[:, p])(perm)))
    return out


# -- trajectories ---------------------------------------------------------------------------
def euler_robust(R: np.ndarray) -> np.ndarray:
    """z-x-z angles of R; at gimbal lock (theta = 0 or pi) psi = 0 and phi takes the whole
    rotation about z (any split describes the same orientation)."""
    try:
        return matrix_to_euler_zxz(R)
    except Exception:
        theta = 0.0 if R[2, 2] > 0 else math.pi
        return np.array([math.atan2(R[1, 0], R[0, 0]), theta, 0.0])


def _reorder_orientation(Q: np.ndarray, which: str) -> np.ndarray:
    out = Q.copy()
    prev = None
    for k in range(len(Q)):
        w, x, y, z = matrix_to_quat_wxyz(euler_zxz_to_matrix(*Q[k, :3]))
        quat = np.array([x, y, z, w]) if which == "xyzw_as_wxyz" else np.array([z, w, x, y])
        e = euler_robust(quat_wxyz_to_matrix(quat))
        if prev is not None:
            e = e + 2 * np.pi * np.round((prev - e) / (2 * np.pi))
        out[k, :3] = prev = e
    return out


def trajectory_transforms() -> list[tuple[str, str, Callable[[np.ndarray], np.ndarray]]]:
    """(name, text, transform of the reference q samples (n, 9)) for cheap hypotheses."""
    def deg(Q):
        return Q / _DEG

    def swap(Q):
        return Q[:, _SWAP]

    def neg(Q):
        out = Q.copy()
        out[:, 3:5] *= -1.0
        return out

    return [
        ("degrees", TEXT["degrees"], deg),
        ("xy_swap", TEXT["xy_swap"], swap),
        ("rolling_sign", TEXT["rolling_sign"], neg),
        ("quaternion_order", TEXT["quaternion_order"],
         lambda Q: _reorder_orientation(Q, "xyzw_as_wxyz")),
        ("quaternion_order", TEXT["quaternion_order"],
         lambda Q: _reorder_orientation(Q, "wxyz_as_xyzw")),
    ]


def kinematic_signature(t: np.ndarray, Q: np.ndarray, QD: np.ndarray | None,
                        params: RobotParams = PAPER) -> dict:
    """Relative residuals of candidate no-slip constraints on the implementation's own samples:
    ``correct`` (A qd), ``rolling_sign`` (x, y columns of A negated), ``omega_frame`` (body omega
    in the no-slip rows). qd by second-order finite differences when not given."""
    Q = np.array(Q, dtype=float)
    if QD is None:
        U = Q.copy()
        U[:, list(ref.ANGLE_INDEX)] = np.unwrap(U[:, list(ref.ANGLE_INDEX)], axis=0)
        QD = np.gradient(U, t, axis=0, edge_order=2)
    res = {"correct": 0.0, "rolling_sign": 0.0, "omega_frame": 0.0}
    scale = 0.0
    flip = np.where(np.arange(9) < 3, -1.0, 1.0)
    for q, qd in zip(Q, QD):
        if abs(math.sin(q[1])) < 1e-3:
            continue
        A = lagrangian.constraint_matrix(q, params)
        scale = max(scale, float(np.hypot(qd[3], qd[4])), float(np.linalg.norm(A[:, :3] @ qd[:3])))
        res["correct"] = max(res["correct"], float(np.linalg.norm(A @ qd)))
        res["rolling_sign"] = max(res["rolling_sign"], float(np.linalg.norm((A * flip) @ qd)))
        res["omega_frame"] = max(res["omega_frame"],
                                 float(np.linalg.norm(ref.constraint_world_to_body(q, A) @ qd)))
    if scale <= 1e-9:
        return {k: 0.0 for k in res}
    return {k: v / scale for k, v in res.items()}


KINEMATIC_TEXT = {"rolling_sign": TEXT["rolling_sign"],
                  "omega_frame": TEXT["omega_frame_constraint"]}


# == the diagnosis of a failing check ===========================================================
# The listed hypotheses above keep their order and texts; the ones below are added by
# :func:`extra_hypotheses` (fixed lists) and :mod:`crossval.grading.diagnose_search` (searched
# permutations, one fitted parameter).
class Diagnosis(str):
    """The diagnosis text (what ``OracleCheck.diagnosis`` holds) carrying the structured
    entries: ``diagnoses`` (list of dicts name, text, residual, extras) and, when nothing is
    recognised, ``error_structure``."""

    def __new__(cls, text: str = "", diagnoses=(), error_structure: dict | None = None):
        obj = super().__new__(cls, text)
        obj.diagnoses = list(diagnoses)
        obj.error_structure = error_structure
        return obj


def attach(chk) -> None:
    """Move a :class:`Diagnosis` held in ``chk.diagnosis`` into plain text plus
    ``chk.details["diagnoses"]`` (and ``["error_structure"]``); anything else is left alone."""
    d = chk.diagnosis
    if isinstance(d, Diagnosis):
        chk.diagnosis = str(d)
        chk.details["diagnoses"] = d.diagnoses
        if d.error_structure is not None:
            chk.details["error_structure"] = d.error_structure


def _join(found: list[dict]) -> str:
    if len(found) == 1:
        return found[0]["text"]
    return " | ".join(d["text"] if "residual" in d["text"] else
                      f"{d['text']} (residual {d['residual']:.2g})" for d in found)


def _kind_fn(h: Hypothesis, kind: str):
    fn = {"mass_matrix": h.mass_matrix, "bias": h.bias, "gravity": h.gravity,
          "energy": h.energy, "constraint": h.constraint}[kind]
    if fn is None:
        return None
    return fn if kind in ("bias", "energy") else (lambda q, qd: fn(q))


def _map_hypothesis(name: str, text: str, value_of, extras: dict) -> Hypothesis:
    """A Hypothesis from value_of(kind) -> (q, qd) -> value (None: not applicable)."""
    def one(kind):
        f = value_of(kind)
        if f is None:
            return None
        return f if kind in ("bias", "energy") else (lambda q, _f=f: _f(q, None))
    return Hypothesis(name, text, mass_matrix=one("mass_matrix"), bias=one("bias"),
                      gravity=one("gravity"), energy=one("energy"),
                      constraint=one("constraint"), extras=extras)


def permutation_text(perm) -> tuple[str, str, dict]:
    """(name, text, extras) of an input-and-output coordinate permutation."""
    name, what = ds.classify_permutation(perm)
    perm = [int(j) for j in perm]
    if name == "xy_swap":
        return name, TEXT["xy_swap"], {"permutation": perm}
    extras = {"permutation": perm, "order": [ref.COORDINATES[j] for j in perm]}
    if name == "pendulums_permuted":
        extras["pendulum_order"] = [j - 4 for j in perm[5:]]
        return name, ("pendulums permuted (in and out): " + what
                      + "; number the pendulums as the paper does (Eq. 4-5)"), extras
    return name, ("permuted coordinates (in and out): " + what + "; read and return paper "
                  "order [phi, theta, psi, x, y, a1..a4]"), extras


def _linear(T, params):
    return lambda kind: ds.linear_map_values(kind, T, params)


#: A floating base's velocity representations: (name, what its 6 base velocities are).
REPRESENTATIONS = {"free_joint": "[W_v, B_omega] (a free joint's, MuJoCo's)",
                   "mixed": "[W_v, W_omega] (mixed: the base's linear and angular velocity "
                            "in the world frame)",
                   "body": "[B_v, B_omega] (body-fixed, Pinocchio's free-flyer)"}


def free_mass_matrix_in(rep: str, q, params: RobotParams = PAPER) -> np.ndarray:
    """The free body's M (10, 10) in representation ``rep`` (:data:`REPRESENTATIONS`): D^T M D
    with nu_free_joint = D nu_rep (B_omega = W_R_B^T W_omega for "mixed", W_v = W_R_B B_v for
    "body")."""
    D = np.eye(10)
    R = euler_zxz_to_matrix(*np.asarray(q, dtype=float)[:3])
    if rep == "mixed":
        D[3:6, 3:6] = R.T
    elif rep == "body":
        D[0:3, 0:3] = R
    return D.T @ ref.free_mass_matrix(q, params) @ D


def velocity_map_in(rep: str, q) -> np.ndarray:
    """T_rep (10, 9): nu_rep = T_rep qd in representation ``rep`` (E_W, paper Eq. 11, in the
    angular block for "mixed"; W_R_B^T on the linear block for "body")."""
    q = np.asarray(q, dtype=float)
    T = paper_velocity_jacobian(q)
    if rep == "mixed":
        T[3:6, 0:3] = euler_rates_to_world_omega_matrix(q[0], q[1])
    elif rep == "body":
        T[0:3] = euler_zxz_to_matrix(*q[:3]).T @ T[0:3]
    return T


def _velocity_map_dot_qd(rep: str, q, qd, h: float = 1e-6) -> np.ndarray:
    """Tdot_rep qd (10,) by a central difference of T_rep along qd."""
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    return (velocity_map_in(rep, q + h * qd) - velocity_map_in(rep, q - h * qd)) @ qd / (2 * h)


def representation_hypotheses(params: RobotParams = PAPER) -> list[Hypothesis]:
    """A library's floating-base matrices mapped to paper coordinates with the wrong map: M in
    representation X mapped with T_Y (Y != X) as if it were Y, T_Y^T M_X T_Y (the bias of that
    mass matrix, gravity right); and the bias mapped without the map's time-derivative term,
    b = T_X^T (M_X Tdot_X qd + h_X) with the first term dropped: V + G - T_X^T M_X Tdot_X qd.
    The free-joint-as-mixed pair is ``omega_frame`` (:func:`matrix_hypotheses`)."""
    L = _BoundLagrangian(params)
    out = []
    for lib, mapped in itertools.permutations(REPRESENTATIONS, 2):
        if (lib, mapped) == ("free_joint", "mixed"):
            continue

        def mass(q, lib=lib, mapped=mapped):
            T = velocity_map_in(mapped, q)
            return T.T @ free_mass_matrix_in(lib, q, params) @ T
        out.append(Hypothesis(
            "velocity_representation",
            f"velocity representation: the matrices match a floating base in "
            f"{REPRESENTATIONS[lib]} mapped to paper coordinates as if it were "
            f"{REPRESENTATIONS[mapped]}; map with the library's own representation "
            f"(docs/conventions.md, floating-base table)",
            mass_matrix=mass, bias=(lambda m: lambda q, qd: ref.numeric_coriolis(m, q, qd)
                                    + L.gravity(q))(mass),
            energy=_energy_of_mass(mass, params), extras={"library": lib, "mapped_as": mapped}))
    for rep in REPRESENTATIONS:
        def bias(q, qd, rep=rep):
            T = velocity_map_in(rep, q)
            return ref.bias(q, qd, params) - T.T @ free_mass_matrix_in(rep, q, params) @ \
                _velocity_map_dot_qd(rep, q, qd)
        out.append(Hypothesis(
            "velocity_map_derivative",
            f"the velocity map's time derivative is missing from the bias: it matches "
            f"T^T h (the library's bias mapped alone) where T^T (M Tdot qd + h) belongs, for "
            f"a floating base in {REPRESENTATIONS[rep]} (T: qd -> its velocity; "
            f"crossval.foundations.conventions.paper_velocity_jacobian_dot for MuJoCo's)",
            bias=bias, extras={"representation": rep}))
    return out


def extra_hypotheses(params: RobotParams = PAPER) -> list[Hypothesis]:
    """Listed hypotheses beyond :func:`matrix_hypotheses`: gravity sign / missing / twice, one
    axis with its sign flipped, the pendulums in another order, named coordinate orders (in
    and out), other Euler sequences."""
    L = _BoundLagrangian(params)
    out = [
        Hypothesis("gravity_sign", TEXT["gravity_sign"], gravity=lambda q: -L.gravity(q),
                   bias=lambda q, qd: L.coriolis(q, qd) - L.gravity(q),
                   energy=lambda q, qd: 2 * lagrangian.kinetic_energy(q, qd, params)
                   - L.energy(q, qd)),
        Hypothesis("gravity_missing_from_bias", TEXT["gravity_missing_from_bias"],
                   bias=lambda q, qd: L.coriolis(q, qd)),
        Hypothesis("gravity_counted_twice", TEXT["gravity_counted_twice"],
                   bias=lambda q, qd: L.coriolis(q, qd) + 2 * L.gravity(q)),
    ]
    for i, c in enumerate(ref.COORDINATES):
        s = np.ones(9)
        s[i] = -1.0
        T = ds.signed_permutation(range(9), s)
        out.append(_map_hypothesis(
            "axis_sign", f"axis sign: the {c} axis has its sign flipped (in and out); "
            f"{c} and its rate must follow the paper's direction",
            _linear(T, params),
            {"axis": c, "index": i}))
    perms = [ds.TRANSLATION_FIRST, ds.PENDULUMS_FIRST]
    perms += [tuple(range(5)) + tuple(5 + np.array(pp)) for pp in
              itertools.permutations(range(4)) if pp != (0, 1, 2, 3)]
    for perm in perms:
        name, text, extras = permutation_text(perm)
        T = ds.signed_permutation(perm)
        out.append(_map_hypothesis(
            name, text, _linear(T, params),
            extras))
    for axes in ds.EULER_SEQUENCES:
        seq = "-".join(axes)
        out.append(_map_hypothesis(
            "euler_convention",
            f"Euler convention: q[0:3] read as {seq} angles where the paper's z-x'-z'' "
            f"(phi, theta, psi) belong; convert with crossval.foundations.conventions."
            f"euler_to_zxz('{axes}', ...) or use z-x-z",
            (lambda a: lambda kind: ds.euler_map_values(kind, a, params))(axes),
            {"sequence": axes}))
    return out


def _output_perm_hypothesis(perm, params) -> Hypothesis:
    perm = tuple(int(j) for j in perm)
    if perm == ds.TRANSLATION_FIRST:
        text = TEXT["translation_first"]
    elif perm == ds.PENDULUMS_FIRST:
        text = TEXT["pendulums_first"]
    else:
        text = (f"block layout: rows/columns ordered {ds.perm_names(perm)} (inputs read in "
                "paper order); return paper order [phi, theta, psi, x, y, a1..a4]")
    p = list(perm)
    return Hypothesis(
        "block_layout", text,
        mass_matrix=lambda q: lagrangian.mass_matrix(q, params)[np.ix_(p, p)],
        bias=lambda q, qd: ref.bias(q, qd, params)[p],
        gravity=lambda q: lagrangian.gravity(q, params)[p],
        extras={"permutation": p, "order": [ref.COORDINATES[j] for j in p]})


def _searched_hypotheses(kind, values, configs, params, prune: float) -> list[Hypothesis]:
    """The coordinate permutation found by branch and bound (M, G, bias) and the output-only
    row order (block layout) the values match, as hypotheses to test."""
    out = []
    try:
        perms = ds.search_coordinate_permutations(kind, values, configs, params, rtol=prune)
    except Exception:
        perms = []
    if perms:
        best = ds.prefer(perms)
        name, text, extras = permutation_text(best)
        if len(perms) > 1:
            extras = {**extras, "equivalent_permutations": len(perms)}
        T = ds.signed_permutation(best)
        out.append(_map_hypothesis(name, text, lambda k: ds.linear_map_values(k, T, params),
                                   extras))
    refs = [ds.reference_fn(kind, params)(np.array(c.q), np.array(c.qd)) for c in configs]
    outp = ds.search_output_permutations(kind, values, refs, rtol=prune)
    if outp:
        out.append(_output_perm_hypothesis(ds.prefer(outp), params))
    return out


def _parameter_hypotheses(kind, values, configs, params) -> list[Hypothesis]:
    """One hypothesis per robot parameter that a one-parameter least-squares fit moves: the
    reference with that parameter at its fitted value."""
    out = []
    for fld in ds.INFLUENCE[kind]:
        x = ds.fit_parameter(kind, values, configs, params, fld)
        x0 = float(getattr(params, fld))
        if x is None or abs(x - x0) <= 1e-9 * max(abs(x0), 1e-300) or x <= 0:
            continue
        p2 = ds.with_field(params, fld, x)
        out.append(_map_hypothesis(
            "wrong_parameter",
            f"wrong parameter: {fld} = {x:.6g} explains the data (the reference has "
            f"{fld} = {x0:.6g}, ratio {x / x0 if x0 else math.inf:.6g})",
            lambda k, p2=p2: ds.reference_fn(k, p2),
            {"parameter": fld, "fitted": x, "reference": x0}))
    return out


def diagnose_matrices(kind, values, configs, err_ref, *, compare, bound: float,
                      check_tol: float, params: RobotParams = PAPER,
                      hypotheses=None) -> Diagnosis:
    """Every hypothesis the failing values of one kind match: within ``bound`` by
    ``compare(configs, values, refs) -> error`` (the check's own measure) and 100 times closer
    than the reference (``err_ref``). Order: the listed hypotheses, the extra ones, a
    branch-and-bound search for a coordinate permutation (M, G, bias), an output-only row order
    (block layout), and, only when none of those matches, one robot parameter fitted by least
    squares (a doubled gravity term is also a "g = 2 g" fit: the structural name wins). When
    nothing matches, the structure of the error (:func:`diagnose_search.error_structure`).

    An extra or searched hypothesis giving the same values as one already named (x/y swapped
    on M, which does not depend on x, y, is also a y/x block layout; a flipped theta axis
    gives the constraint rows of the rolling-sign mistake) is listed under that one's
    ``"equivalent"`` instead of being named again; listed hypotheses and fitted parameters
    (m and g scale G alike) are each named."""
    found: list[dict] = []
    values = [np.asarray(v, dtype=float) if kind != "energy" else float(v) for v in values]

    kept_values: list = []  # the values of each found hypothesis, for equivalence

    def test(h: Hypothesis, collapse: bool = True):
        fn = _kind_fn(h, kind)
        if fn is None or any(d["text"] == h.text for d in found):
            return
        hv, keep = [], []
        for i, c in enumerate(configs):
            try:
                v = fn(np.array(c.q), np.array(c.qd))
            except Exception:  # a hypothesis may itself hit gimbal lock there
                continue
            if kind != "energy" and not keep and compare([c], [values[i]], [v]) > bound:
                return  # the worst configuration decides: one miss is enough
            hv.append(v)
            keep.append(i)
        if not keep or 2 * len(keep) < len(configs):
            return
        e = compare([configs[i] for i in keep], [values[i] for i in keep], hv)
        if not (e <= bound and e < 1e-2 * err_ref):
            return
        entry = {"name": h.name, "text": h.text, "residual": float(e), **h.extras}
        if collapse:  # the same transform of this quantity as one already named
            for d, (kk, vv) in zip(found, kept_values):
                if kk == keep and compare([configs[i] for i in keep], hv, vv) <= bound:
                    d.setdefault("equivalent", []).append(
                        {k: v for k, v in entry.items() if k != "text"})
                    return
        found.append(entry)
        kept_values.append((keep, hv))

    listed = matrix_hypotheses(params) if hypotheses is None else hypotheses
    for h in listed:
        test(h, collapse=False)
    if hypotheses is None:
        for h in extra_hypotheses(params) + representation_hypotheses(params):
            test(h)
    if kind in ("mass_matrix", "gravity", "bias") and np.all(
            [np.all(np.isfinite(v)) for v in values]):
        for h in _searched_hypotheses(kind, values, configs, params, 10 * bound):
            test(h)
    if not found:
        for h in _parameter_hypotheses(kind, values, configs, params):
            test(h, collapse=False)
    if found:
        return Diagnosis(_join(found), found)
    try:
        refs = [ds.reference_fn(kind, params)(np.array(c.q), np.array(c.qd)) for c in configs]
        det, summary = ds.error_structure(kind, values, refs, check_tol)
    except Exception as exc:  # never let the explanation break the check
        det, summary = {"error": f"{type(exc).__name__}: {exc}"[:200]}, "not analysed"
    return Diagnosis("no recognised pattern; error structure: " + summary, [], det)


def diagnose_trajectory(scenario, t, Q, QD, Qref, err_ref, *, errors, lim: float,
                        check_tol: float | None = None,
                        params: RobotParams = PAPER) -> Diagnosis:
    """Trajectory hypotheses (cheap transforms of the reference samples, the no-slip
    signature on the submission's own samples, a constant time shift, the paper-literal
    variant by one more simulation). ``errors(Q, Qh)`` is the check's per-sample measure
    (checks.trajectory_errors). When nothing matches, the states off by more than
    max(check_tol, 1e-3 err_ref) (:func:`diagnose_search.trajectory_structure`). Mistakes that change the dynamics' inputs (permuted or
    sign-flipped coordinates, another Euler sequence, a wrong parameter, gravity sign) would
    each need a new simulation and are diagnosed on the matrices, not here."""
    found: list[dict] = []

    def err(Qa, Qb):
        return float(np.max(errors(Qa, Qb)["per_sample"]))

    def add(name, text, e, **extras):
        if e <= lim and e < 1e-2 * err_ref and all(d["text"] != text for d in found):
            found.append({"name": name, "text": text, "residual": float(e), **extras})

    for name, text, fn in trajectory_transforms():
        try:
            add(name, text, err(Q, fn(Qref)))
        except Exception:
            continue
    for order in itertools.permutations(range(4)):  # a file's pendulum columns in another order
        Qp = np.array(Qref, dtype=float)
        Qp[:, 5:9] = Qp[:, [5 + i for i in order]]
        if order != (0, 1, 2, 3) and err(Qref, Qp) > lim:  # a swap that shows in the reference
            add("pendulums_permuted", TEXT["pendulum_columns"].format(
                order=", ".join(f"a{i + 1}" for i in order)), err(Q, Qp),
                pendulum_order=[i + 1 for i in order])
    finite = bool(np.all(np.isfinite(Q)))
    if not found and finite:
        try:
            sig = kinematic_signature(t, Q, QD, params)
        except Exception:
            sig = {}
        if sig and sig["correct"] > 5e-2:
            for name in ("rolling_sign", "omega_frame"):
                if sig[name] < 2e-2 and sig[name] < 0.1 * sig["correct"]:
                    found.append({"name": name, "residual": float(sig[name]),
                                  "text": KINEMATIC_TEXT[name] + f" (relative no-slip residual "
                                  f"{sig[name]:.1e} with it, {sig['correct']:.1e} with A(q))"})
    if not found and finite:
        try:
            r = ds.fit_time_shift(t, Q, Qref, err)
        except Exception:
            r = None
        if r is not None:
            dt = float(np.median(np.diff(t)))
            add("time_shift", TEXT["time_shift"].format(shift=r[0], samples=r[0] / dt), r[1],
                shift_s=r[0])
    if not found:
        try:
            lit = lagrangian.simulate(scenario, t_end=float(t[-1]), t_eval=t, params=params,
                                      variant="paper_literal")
            add("paper_literal", TEXT["paper_literal"], err(Q, lit.q))
        except Exception:
            pass
    if found:
        return Diagnosis(_join(found), found)
    try:
        tol = max(check_tol or 0.0, 1e-3 * err_ref if math.isfinite(err_ref) else 0.0)
        det, summary = ds.trajectory_structure(t, Q, Qref, tol)
    except Exception as exc:
        det, summary = {"error": f"{type(exc).__name__}: {exc}"[:200]}, "not analysed"
    return Diagnosis("no recognised pattern; error structure: " + summary, [], det)
