"""The one tolerance table: every bound a test or a report compares against, with its reason.

Look bounds up with :func:`tolerance`; tests and reports read the same entries, so a bound is
never loosened in one place only. Exact arithmetic (same formulas, different code) gets bounds
near 1e-12; approximate physics gets bounds tied to its stated settings.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerance:
    """A bound on one quantity for one engine ("*" = any) and case ("*" = any; "free" or
    "torque" for trajectories), with why it is that size."""

    quantity: str
    engine: str
    bound: float
    reason: str
    case: str = "*"


_ENTRIES = [
    Tolerance("model_parity", "*", 1e-12,
              "exact: mass, CoM, inertia, axes and bob positions are sums and products of the "
              "same doubles; measured <= 1.3e-15 on all four engines"),
    Tolerance("conventions_roundtrip", "*", 1e-12,
              "exact: Euler/quaternion/velocity maps and their inverses; a few ulps per step"),
    Tolerance("conventions_finite_difference", "*", 1e-7,
              "central differences with h = 1e-6 on smooth maps: truncation error O(h^2) ~ 1e-12 "
              "times curvature, rounding ~1e-16/h = 1e-10; 1e-7 leaves margin, still catches any "
              "wrong term (errors of order 1)"),
    Tolerance("mass_matrix", "*", 1e-12,
              "exact: M(q) relative Frobenius distance between engines after the velocity maps, "
              "same bob inertia in every file; measured ~1e-15"),
    Tolerance("bias", "*", 1e-12,
              "exact: V + G relative to |V + G| + |G| scale; measured ~1e-15"),
    Tolerance("gravity", "*", 1e-12, "exact: G relative; measured ~1e-15"),
    Tolerance("paper_literal_disagreement", "*", 1e-3,
              "a DISAGREEMENT demanded: the Eq. 22-24 variant must differ from every engine's M by "
              "more than this (relative Frobenius, smallest over the configurations)"),
    Tolerance("trajectory_state", "pinocchio", 1e-7,
              "same physics in other coordinates (quaternion free-flyer + KKT vs Euler angles + "
              "elimination): RKMK4 at dt 5e-4 (error ~ dt^4) vs DOP853 at rtol 1e-12; measured "
              "<= 1.7e-9 over 5 s (paper preset, all scenarios up to lift-off; paper_double, where "
              "theta comes within 4e-3 of pi); at dt 1e-3 a 5-s sweep case measured 1.7e-7"),
    Tolerance("contact_path", "mujoco", 1e-5,
              "soft contact, elliptic cone, impratio 100, RK4 at dt 1e-4, friction 10: measured "
              "<= 5.4e-7 over 5 s (single_reduced); the pyramidal default is off by 1e-1"),
    Tolerance("orientation", "mujoco", 1e-5,
              "geodesic angle, same settings as contact_path; measured <= 1.3e-6"),
    Tolerance("contact_path", "pybullet", 1e-2,
              "impulse-based contact, first order in dt: at dt 1e-4, free rolling, measured "
              "<= 5.0e-3 over 5 s (free_slow)", case="free"),
    Tolerance("contact_path", "pybullet", 1e-1,
              "first order in dt: at dt 1e-4 with motor torques, measured <= 3.7e-2 over 5 s "
              "(single_reduced)", case="torque"),
    Tolerance("orientation", "pybullet", 2e-2,
              "geodesic angle at dt 1e-4, free rolling: measured <= 6.8e-3", case="free"),
    Tolerance("orientation", "pybullet", 1e-1,
              "geodesic angle at dt 1e-4 with torques: measured <= 4.7e-2", case="torque"),
    Tolerance("slip", "mujoco", 1e-6,
              "soft friction: the contact point creeps; measured <= 3.9e-8 (speed, R/s)"),
    Tolerance("slip", "pybullet", 1e-3,
              "impulse friction at dt 1e-4: measured <= 3.3e-4 (single_reduced)"),
    Tolerance("penetration", "mujoco", 1e-6,
              "solref 5e-4 s, solimp 0.999: measured <= 8.2e-9 R"),
    Tolerance("penetration", "pybullet", 1e-4,
              "Bullet keeps a contact slop: the shell rests 1.0e-5 R deep (measured)"),
    Tolerance("contact_path", "drake", 1e-2,
              "compliant point contact, discrete TAMSI at dt 1e-4, first order in dt: free rolling "
              "measured <= 4.8e-3 over 5 s (free_slow)", case="free"),
    Tolerance("contact_path", "drake", 1e-1,
              "TAMSI at dt 1e-4 with motor torques: measured <= 3.7e-2 over 5 s (single_reduced)",
              case="torque"),
    Tolerance("orientation", "drake", 2e-2,
              "geodesic angle at dt 1e-4, free rolling: measured <= 6.7e-3 (free_slow)",
              case="free"),
    Tolerance("orientation", "drake", 1e-1,
              "geodesic angle at dt 1e-4 with torques: measured <= 4.8e-2 (single_reduced)",
              case="torque"),
    Tolerance("slip", "drake", 1e-4,
              "regularized friction (stiction tolerance 1e-4 m/s, mu 10): measured <= 3.6e-5 "
              "(paper_free, before lift-off), independent of dt"),
    Tolerance("penetration", "drake", 3e-5,
              "point stiffness 1e7 per geometry (5e6 in series): measured <= 1.0e-5 R "
              "(single_reduced)"),
    Tolerance("energy_drift", "drake", 1.5e-3,
              "first-order stepping at dt 1e-4, free rolling: measured <= 6.2e-4 (paper_free up "
              "to 0.426 s)", case="free"),
    Tolerance("energy_drift", "drake", 5e-4,
              "first-order stepping at dt 1e-4 with torques: measured <= 1.7e-4 (paper_double)",
              case="torque"),
    Tolerance("lift_off_time", "drake", 3e-2,
              "height rising 1e-5 R above R, as MuJoCo: measured 0.012 s late (paper_free) and "
              "0.010 s early (paper_single), plus one sample spacing"),
    Tolerance("energy_drift", "lagrangian", 1e-9,
              "DOP853 at rtol 1e-12, no damping: |E - E0 - W| / ((M + 4m) g R + max|W|) measured "
              "<= 3.9e-12 (the paper's MATLAB run: 3.2 %); the bound is the issue's 1e-9"),
    Tolerance("energy_drift", "pinocchio", 1e-8,
              "RKMK4 at dt 5e-4 with velocity projection: measured <= 4.0e-12"),
    Tolerance("energy_drift", "mujoco", 1e-6,
              "soft contact dissipates a little; RK4 at dt 1e-4: measured <= 2.0e-8"),
    Tolerance("energy_drift", "pybullet", 2e-3,
              "first-order stepping with impulse contact at dt 1e-4: measured <= 6.1e-4 "
              "(paper_free up to lift-off)"),
    Tolerance("constraint_residual", "lagrangian", 1e-9,
              "the index-1 formulation keeps A qd = 0 to the integrator's tolerance (rtol 1e-12); "
              "measured <= 7.1e-12 (R/s); at rtol 1e-10 it reached 8.9e-10 in a sweep"),
    Tolerance("lift_off_time", "pinocchio", 1.1e-2,
              "first sample with N < 0; N agrees with the Lagrangian's to 1e-6, so the same sample "
              "unless N is within that of 0 there: at most one sample spacing (0.01 s); measured 0"),
    Tolerance("lift_off_time", "mujoco", 3e-2,
              "height rising 1e-5 R above R: separation grows ~ t^3 once N crosses 0, so it shows "
              "~0.01 s late (measured 0.012 s), plus one sample spacing"),
    Tolerance("lift_off_time", "pybullet", 3e-2,
              "as MuJoCo, from PyBullet's 1e-5 R resting penetration; measured 0.020 s"),
    Tolerance("lint_problems", "*", 0, "a count: any physically invalid inertia or missing inertial fails"),
    Tolerance("stale_model_files", "*", 0,
              "a count: a committed model file must be exactly what the generator writes"),
    Tolerance("engine_warnings", "*", 0,
              "a count: engine warning counters (MuJoCo's data.warning) must stay 0, at rest and "
              "in every run"),
    Tolerance("mutations_missed", "*", 0, "a count: every planted bug must make a check fail"),
    # Table 1 (crossval/studies/table1/)
    Tolerance("table1_engine_crosscheck", "*", 1e-12,
              "exact: the four-pendulum column's CoM (/R), inertia (/4 m R^2) and e^2 through "
              "every engine's model facts vs the geometry; measured <= 1.0e-15"),
    Tolerance("table1_support_closed_form", "*", 1e-9,
              "closed-form support function vs seeded multi-start optimiser over the actuators "
              "(L-BFGS-B / SLSQP, converged to ~1e-13); measured <= 1e-12, 1e-9 catches any wrong "
              "term (errors of order 1e-2 and up)"),
    Tolerance("table1_engine_geometry", "*", 1e-12,
              "exact: moving-mass CoM and inertia from Pinocchio/MuJoCo facts (static mass and bob "
              "self-inertia removed) vs table1's geometry, same doubles; measured ~1e-16"),
    Tolerance("table1_sampling_bound", "*", 1e-12,
              "exact ordering: a sampled eccentricity can never lie outside the optimised "
              "[min, max]; 1e-12 allows the rounding of eigvalsh"),
    Tolerance("table1_isotropic", "*", 1e-7,
              "optimised minimum eccentricity where an isotropic configuration exists: e = "
              "sqrt(1 - r^2) amplifies eigvalsh rounding ~1e-16 to ~1e-8"),
    # the reference oracle (crossval/oracle/)
    Tolerance("oracle_mass_matrix", "*", 1e-10,
              "exact: |M_impl - M_ref|_F / |M_ref|_F at the oracle's configurations (near-singular "
              "ones included: M itself is not inverted); the suite's engines measure <= 2e-15; "
              "1e-10 admits another language's summation order and 17-digit I/O"),
    Tolerance("oracle_bias", "*", 1e-10,
              "exact: |b_impl - b_ref| / (|b_ref| + |G_ref|), b = V + G; engines measure <= 4e-15"),
    Tolerance("oracle_gravity", "*", 1e-10,
              "exact: |G_impl - G_ref| / (|G_ref| + m g r_p) (the offset keeps the bound meaningful "
              "where G is nearly 0); engines measure <= 1e-15"),
    Tolerance("oracle_energy", "*", 1e-10,
              "exact: max |E_impl - E_ref - c| / ((M + 4m) g R + max |E_ref|), c the median offset "
              "(the zero of potential energy is the implementation's choice)"),
    Tolerance("oracle_constraint", "*", 1e-10,
              "exact: distance between the row spaces of A_impl and A_ref (A qd = 0 is unchanged "
              "by any invertible row combination); Pinocchio's contact Jacobian measures ~1e-16"),
    Tolerance("oracle_trajectory", "*", 1e-4,
              "max over time of contact path (R), orientation angle (rad) and pendulum angles (rad) "
              "against the Lagrangian (DOP853 rtol 1e-12) until its normal force falls below 0.1 "
              "weight: admits MuJoCo's soft contact (measured <= 8.8e-6, single_reduced over 5 s) "
              "with a factor 10; exact models measure <= 5e-9; every diagnosable mistake is "
              ">= 1e-2 within 0.1 s"),
    Tolerance("oracle_diagnosis", "*", 1e-6,
              "a suspected mistake is named when the implementation matches the reference "
              "transformed by it this closely (matrices; numeric Christoffel symbols of the "
              "transformed M by central differences, h = 1e-5: error ~1e-10)"),
    Tolerance("oracle_diagnosis_trajectory", "*", 1e-3,
              "a suspected mistake is named for a trajectory when it matches the transformed "
              "reference this closely and 100 times closer than the reference itself"),
    # the hand-derived Lagrangian's own tests (tests/test_lagrangian.py, test_symbolic.py,
    # test_scenarios.py): same double-precision formulas evaluated two ways, a few ulps x O(10) terms
    Tolerance("lagrangian_M_independent", "lagrangian", 1e-12,
              "max |M_gen - M_ref| / max |M_ref| against bob Jacobians by complex step: exact"),
    Tolerance("lagrangian_V_independent", "lagrangian", 1e-12,
              "max |V_gen - V_ref| / (max |V_ref| + 1), V_ref from exact derivatives of that M"),
    Tolerance("lagrangian_G_independent", "lagrangian", 1e-12,
              "max |G_gen - G_ref| / max |G_ref| (complex step: exact)"),
    Tolerance("lagrangian_power_identity", "lagrangian", 1e-12,
              "|qd.V - qd.Mdot.qd/2| / (|qd| |V| + |qd|^2 |Mdot|): the skew identity, exact"),
    Tolerance("lagrangian_kinetic_identity", "lagrangian", 1e-12,
              "|K - qd.M.qd/2| / K (paper_literal: tensor form vs cross form)"),
    Tolerance("lagrangian_kkt_vs_elimination", "lagrangian", 1e-12,
              "max |qdd_kkt - qdd_elim| / max(1, max |qdd|): two solves of cond ~1e3; measured 1.1e-14"),
    Tolerance("lagrangian_eom_residual", "lagrangian", 1e-11,
              "|M qdd + V + G - A^T lam - F| / scale after a solve of cond ~1e3"),
    Tolerance("lagrangian_normal_force", "lagrangian", 1e-12,
              "normal force two ways (Newton on the CoM vs multipliers), relative to the weight"),
    Tolerance("lagrangian_energy_free", "lagrangian", 1e-9,
              "the issue's bound on |E - E0| / E0 over the free response; measured <= 2.2e-12 at "
              "rtol 1e-12"),
    Tolerance("lagrangian_energy_torque", "lagrangian", 1e-9,
              "the issue's bound on |E - E0 - W| / max|E| (E0 = 0 at the paper pose)"),
    Tolerance("lagrangian_constraint_residual", "lagrangian", 1e-9,
              "the issue's bound on max |A qd| (speed units; |qd| up to ~20)"),
    Tolerance("lagrangian_rk4_order_deviation", "lagrangian", 0.3,
              "|fitted slope - 4| for the classical RK4 on paper_free, 25-200 steps: measured 3.99"),
    Tolerance("lagrangian_symmetry_x", "lagrangian", 1e-9,
              "|x| / max|y| on a mirror-symmetric motion: exactly 0 in exact arithmetic"),
    Tolerance("lagrangian_kkt_vs_elim_trajectory", "lagrangian", 1e-7,
              "two acceleration solves differ by ~1e-14 per step; the motion's sensitivity "
              "amplifies it over the horizon"),
    Tolerance("symbolic_structured_vs_brute_force", "lagrangian", 1e-12,
              "two exact formulas for V (Christoffel structure vs literal Eq. 18), double precision"),
    Tolerance("symbolic_literal_vs_terms_M", "lagrangian", 1e-13,
              "Hessian of the printed K vs sum of c J^T J: the same numbers"),
    Tolerance("symbolic_regeneration_s", "*", 120.0,
              "the issue's limit: regenerating the code from scratch in < 2 min on 2 cores "
              "(measured ~4 s)"),
    Tolerance("scenarios_constraint_qd0", "*", 1e-15,
              "qd0 built from exact multiples of pi: A qd0 = 0 to round-off"),
    Tolerance("scenarios_lift_off_s", "*", 0.005,
              "lift-off time resolution: 1-ms samples plus integration error"),
]

TOLERANCES: dict[tuple[str, str, str], Tolerance] = {
    (t.quantity, t.engine, t.case): t for t in _ENTRIES}


def register(rows, engine: str) -> None:
    """Add the rows an engine adapter declares (a plugin's ``TOLERANCES``) to the one table.

    Each row must name that engine and carry a reason; a row may not replace an existing one
    (so a plugin cannot loosen a built-in bound)."""
    from crossval.errors import ParameterError

    for row in rows:
        if not isinstance(row, Tolerance) or row.engine != engine or not row.reason.strip():
            raise ParameterError(f"engine {engine!r}: tolerance row {row!r} must be a Tolerance "
                                 f"for engine {engine!r} with a reason")
        key = (row.quantity, row.engine, row.case)
        if key in TOLERANCES and TOLERANCES[key] != row:
            raise ParameterError(f"engine {engine!r}: tolerance row {key} already exists")
        TOLERANCES[key] = row


def tolerance(quantity: str, engine: str = "*", case: str = "*") -> Tolerance:
    """The most specific entry for (quantity, engine, case): exact, then any case, then any
    engine; KeyError if none."""
    for key in ((quantity, engine, case), (quantity, engine, "*"), (quantity, "*", case),
                (quantity, "*", "*")):
        if key in TOLERANCES:
            return TOLERANCES[key]
    raise KeyError(f"no tolerance for quantity {quantity!r}, engine {engine!r}, case {case!r}")


def bound(quantity: str, engine: str = "*", case: str = "*") -> float:
    """Shorthand for ``tolerance(quantity, engine, case).bound``."""
    return tolerance(quantity, engine, case).bound
