"""The engines' derivatives of the constrained rolling dynamics, as their users get them.

Each engine supplies the dynamics part on its paper-coordinate model (the ``paper_coords``
URDF, whose joints are the paper's coordinates: Pinocchio's q and v are the paper's q and qd,
Drake's are the same values reordered, ``adapter._idx``), and
:func:`crossval.lagrangian.derivatives.constrained_derivatives` assembles the derivatives of
qdd(q, qd, tau) through the same KKT elimination as the exact model, with the exact model's
rolling-constraint terms A, Adot qd and their derivatives (kinematics, no dynamics):

* Pinocchio: M by CRBA and h = V + G by RNEA (the adapter's ``mass_matrix``, ``bias``); the
  KKT solution's qdd; then ``pinocchio.computeRNEADerivatives(q, qd, qdd)``, whose dtau/dq is
  D_q = dM/dq . qdd + dh/dq and dtau/dv is D_qd = dh/dqd: analytic, no differencing. dM/dq
  alone: dRNEA/dq at a = e_j minus at a = 0, column j (RNEA is linear in a).
  ``pinocchio.computeABADerivatives`` gives the unconstrained qdd's derivatives
  (:func:`pinocchio_free_derivatives`).
* Drake: ``MultibodyPlant.ToAutoDiffXd()`` of the adapter's continuous paper-coordinate plant,
  positions and velocities seeded with the unit derivatives of the 18 paper coordinates;
  ``CalcMassMatrix`` gives M and dM/dq, ``CalcBiasTerm - CalcGravityGeneralizedForces`` gives
  h and dh/dq, dh/dqd (forward-mode automatic differentiation, exact to rounding).

The generalized forces F (Eq. 30: torques on a1..a4, damping) are the paper's; the engines'
own joint damping is zero in the paper-coordinate files.
"""

from __future__ import annotations

import weakref

import numpy as np

from crossval.errors import ParameterError
from crossval.foundations.validation import vector
from crossval.lagrangian import derivatives as exact


def _forces(params, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
    F = np.zeros(9)  # Eq. 30
    F[3:5] = -params.b_roll * qd[3:5]
    F[5:] = tau - params.b_motor * qd[5:]
    return F


def _inputs(q, qd, tau):
    return vector(q, 9, "q"), vector(qd, 9, "qd"), vector(tau, 4, "tau")


def _assemble(adapter, q, qd, tau, M, h, dynamics, locked: bool):
    """The constrained derivatives from an engine's M, h and ``dynamics(qdd) -> (D_q, D_qd)``,
    with the exact model's constraint terms."""
    t = exact.terms(q, qd, adapter.params)
    lu, z = exact.constrained_solve(M, h, t.A, t.c, _forces(adapter.params, qd, tau), locked)
    D_q, D_qd = dynamics(z[:9])
    return exact.constrained_derivatives(lu, z, D_q, D_qd, t.dA, t.dc_dq, t.dc_dqd,
                                         adapter.params, locked)


# -- Pinocchio ---------------------------------------------------------------------------------
def _pin_rnea_derivatives(adapter, q, qd, a):
    """(dtau/dq, dtau/dv) (9, 9) of Pinocchio's RNEA on the paper model, in paper order."""
    import pinocchio as pin

    dq, dv, _ = pin.computeRNEADerivatives(adapter.model, adapter.data, adapter._paper_q(q),
                                           adapter._paper_q(qd), adapter._paper_q(a))
    ix = np.ix_(adapter._paper_idx_v, adapter._paper_idx_v)
    return dq[ix].copy(), dv[ix].copy()


def pinocchio_acceleration_derivatives(adapter, q, qd, tau=(0.0, 0.0, 0.0, 0.0), *,
                                       locked: bool = False) -> exact.AccelerationDerivatives:
    """qdd of the constrained rolling dynamics and its derivatives (dqdd/dq, dqdd/dqd (9, 9),
    dqdd/dtau (9, 4)) from Pinocchio's CRBA, RNEA and analytic RNEA derivatives on
    ``adapter`` (a PinocchioEngine)."""
    q, qd, tau = _inputs(q, qd, tau)
    M, h = adapter.mass_matrix(q), adapter.bias(q, qd)
    return _assemble(adapter, q, qd, tau, M, h,
                     lambda qdd: _pin_rnea_derivatives(adapter, q, qd, qdd), locked)


def pinocchio_term_derivatives(adapter, q, qd) -> dict[str, np.ndarray]:
    """{"dM": (9, 9, 9) [k, j, l] = dM_kj/dq_l, "dh_dq", "dh_dqd": (9, 9)} of h = V + G, from
    Pinocchio's RNEA derivatives (dM's column j: dRNEA/dq at a = e_j minus at a = 0)."""
    q, qd = vector(q, 9, "q"), vector(qd, 9, "qd")
    dh_dq, dh_dqd = _pin_rnea_derivatives(adapter, q, qd, np.zeros(9))
    dM = np.empty((9, 9, 9))
    for j, e in enumerate(np.eye(9)):
        dM[:, j, :] = _pin_rnea_derivatives(adapter, q, qd, e)[0] - dh_dq
    return {"dM": dM, "dh_dq": dh_dq, "dh_dqd": dh_dqd}


def pinocchio_free_derivatives(adapter, q, qd, tau=(0.0, 0.0, 0.0, 0.0)) -> exact.AccelerationDerivatives:
    """The unconstrained qdd = M^-1 (F - h) and its derivatives from
    ``pinocchio.computeABADerivatives`` (the paper's damping, when set, enters through
    M^-1 dF/dqd, Pinocchio's joints having none); no multipliers."""
    import pinocchio as pin

    q, qd, tau = _inputs(q, qd, tau)
    F = _forces(adapter.params, qd, tau)
    dq, dv, Minv = pin.computeABADerivatives(adapter.model, adapter.data, adapter._paper_q(q),
                                             adapter._paper_q(qd), adapter._paper_q(F))
    idx = adapter._paper_idx_v
    ix = np.ix_(idx, idx)
    Minv = np.triu(Minv) + np.triu(Minv, 1).T  # Pinocchio fills the upper triangle
    Minv = Minv[ix]
    dF_dqd, dF_dtau = exact.force_derivatives(adapter.params)
    qdd = pin.aba(adapter.model, adapter.data, adapter._paper_q(q), adapter._paper_q(qd),
                  adapter._paper_q(F))[idx]
    none = np.zeros((0, 9))
    return exact.AccelerationDerivatives(qdd, np.zeros(0), dq[ix].copy(),
                                         dv[ix] + Minv @ dF_dqd, Minv @ dF_dtau, none, none,
                                         np.zeros((0, 4)))


# -- Drake ---------------------------------------------------------------------------------------
_DRAKE_AD: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _drake_ad(adapter):
    """(AutoDiffXd plant, its context, paper -> Drake index array, seed (18, 18)) of the
    adapter's continuous paper-coordinate plant (built once per adapter)."""
    if adapter not in _DRAKE_AD:
        plant = adapter.plant.ToAutoDiffXd()
        idx = np.asarray(adapter._idx)
        seed = np.zeros((18, 18))  # x_drake's derivative along each paper coordinate and rate
        seed[idx, np.arange(9)] = 1.0
        seed[9 + idx, 9 + np.arange(9)] = 1.0
        _DRAKE_AD[adapter] = (plant, plant.CreateDefaultContext(), idx, seed)
    return _DRAKE_AD[adapter]


def _gradient(e) -> np.ndarray:
    """The 18 derivatives of an AutoDiffXd (Drake leaves the vector empty for a constant)."""
    d = e.derivatives()
    return d if d.size == 18 else np.zeros(18)


def drake_term_derivatives(adapter, q, qd) -> dict[str, np.ndarray]:
    """{"M", "h", "dM" (9, 9, 9) [k, j, l] = dM_kj/dq_l, "dh_dq", "dh_dqd" (9, 9)} in paper
    coordinates by AutoDiffXd through Drake's MultibodyPlant (h = V + G = CalcBiasTerm -
    CalcGravityGeneralizedForces: Drake's tau_g is on the right-hand side)."""
    from pydrake.autodiffutils import InitializeAutoDiff

    q, qd = vector(q, 9, "q"), vector(qd, 9, "qd")
    plant, context, idx, seed = _drake_ad(adapter)
    x = np.zeros(18)
    x[idx], x[9 + idx] = q, qd
    plant.SetPositionsAndVelocities(context, InitializeAutoDiff(x, seed))
    M_ad = plant.CalcMassMatrix(context)[np.ix_(idx, idx)]
    h_ad = (plant.CalcBiasTerm(context) - plant.CalcGravityGeneralizedForces(context))[idx]
    M = np.array([[e.value() for e in row] for row in M_ad])
    dM = np.array([[_gradient(e)[:9] for e in row] for row in M_ad])
    h = np.array([e.value() for e in h_ad])
    dh = np.array([_gradient(e) for e in h_ad])
    return {"M": M, "h": h, "dM": dM, "dh_dq": dh[:, :9], "dh_dqd": dh[:, 9:]}


def drake_acceleration_derivatives(adapter, q, qd, tau=(0.0, 0.0, 0.0, 0.0), *,
                                   locked: bool = False) -> exact.AccelerationDerivatives:
    """qdd of the constrained rolling dynamics and its derivatives from Drake's AutoDiffXd M,
    h and their derivatives on ``adapter`` (a DrakeEngine)."""
    q, qd, tau = _inputs(q, qd, tau)
    d = drake_term_derivatives(adapter, q, qd)
    return _assemble(adapter, q, qd, tau, d["M"], d["h"],
                     lambda qdd: (np.einsum("kjl,j->kl", d["dM"], qdd) + d["dh_dq"],
                                  d["dh_dqd"]), locked)


#: Engine name -> (constrained derivatives, term derivatives) of the engines that have them.
DERIVATIVES = {
    "pinocchio": (pinocchio_acceleration_derivatives, pinocchio_term_derivatives),
    "drake": (drake_acceleration_derivatives, drake_term_derivatives),
}


def acceleration_derivatives(adapter, q, qd, tau=(0.0, 0.0, 0.0, 0.0), *,
                             locked: bool = False) -> exact.AccelerationDerivatives:
    """The constrained derivatives of ``adapter``'s engine (:data:`DERIVATIVES`);
    ParameterError naming the engine when it has none here."""
    return _entry(adapter)[0](adapter, q, qd, tau, locked=locked)


def term_derivatives(adapter, q, qd) -> dict[str, np.ndarray]:
    """dM/dq, dh/dq, dh/dqd of ``adapter``'s engine (:data:`DERIVATIVES`)."""
    return _entry(adapter)[1](adapter, q, qd)


def linearization(adapter, q, qd, tau=(0.0, 0.0, 0.0, 0.0), *, locked: bool = False):
    """(A_x (18, 18), B_x (18, 4)) of x = (q, qd) from the engine's derivatives."""
    return exact.state_matrices(acceleration_derivatives(adapter, q, qd, tau, locked=locked))


def _entry(adapter):
    name = getattr(adapter, "name", None)
    if name not in DERIVATIVES:
        raise ParameterError(f"engine {name!r}: no derivatives here; engines with them: "
                             f"{', '.join(DERIVATIVES)}")
    return DERIVATIVES[name]
