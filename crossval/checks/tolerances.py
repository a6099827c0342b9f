"""The one tolerance table: every bound a test or a report compares against, with its reason and
the measurement it was set from.

Look bounds up with :func:`tolerance`; tests and reports read the same entries, so a bound is
never loosened in one place only. Exact arithmetic (same formulas, different code) gets bounds
near 1e-12; approximate physics gets bounds tied to its stated settings.

Each entry records ``measured``, the largest value measured on this machine (2-core Intel Xeon
@ 2.00 GHz, Python 3.11.7, pin 4.1.0, mujoco 4.1.0, pybullet 3.2.7, drake 1.51.1) over every
place the entry is used, ``measured_at``, where (scenario, configuration set or test, and the
command), and ``headroom``, the largest allowed ratio of the bound to that measurement: the
smallest value of the 1-2-5 series (1, 2, 5, 10, 20, ...) at or above the actual ratio. An entry
whose bound stands further above its measurement breaks the rule (:func:`problems`; enforced by
tests/test_tolerances.py and by :func:`register` for plugin rows), so loosening a bound is an
edit of its measurement and headroom too, visible and reasoned; loosening any bound alone by 10x
always breaks it. Three kinds of entry:

* "below" (the default): the check passes when value <= bound; ratio = bound / measured.
* "above" (``direction="above"``): the check DEMANDS a disagreement larger than the bound
  (built with ``expect_above=True``); ratio = measured / bound, and loosening means lowering
  the bound.
* counts (bound 0): measured 0, no headroom; the bound must stay exactly 0.

Where the measurement is exactly 0 but the bound is not (an exact model on the same grid),
``resolution`` is the smallest nonzero value the measurement can take (a sample spacing, one
rounding unit), and the ratio uses max(measured, resolution).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from crossval import engines

#: The mantissas of the headroom series 1, 2, 5, 10, 20, 50, ...
SERIES = (1.0, 2.0, 5.0)
#: One rounding unit of an O(1) double (machine epsilon, 2**-52): the resolution of a
#: difference between two computations that agree exactly.
ULP_1 = 2.0 ** -52


@dataclass(frozen=True)
class Tolerance:
    """A bound on one quantity for one engine ("*" = any) and case ("*" = any; "free" or
    "torque" for trajectories), with why it is that size and what it was set from: the largest
    ``measured`` value, ``measured_at`` where, and the ``headroom`` (largest allowed ratio of
    bound to measurement, from the 1-2-5 series). ``direction`` "above": the check demands
    value > bound. ``resolution``: the smallest nonzero value the measurement can take, used
    where it measured exactly 0."""

    quantity: str
    engine: str
    bound: float
    reason: str
    case: str = "*"
    measured: float | None = None
    measured_at: str = ""
    headroom: float | None = None
    direction: str = "below"
    resolution: float | None = None

    @property
    def is_count(self) -> bool:
        """A count (bound 0): any nonzero value fails; no headroom."""
        return self.bound == 0 and self.direction == "below"

    @property
    def expect_above(self) -> bool:
        """The check demands value > bound (``CheckResult.expect_above``)."""
        return self.direction == "above"


def series_ceil(x: float) -> float:
    """The smallest value of the 1-2-5 series (1, 2, 5, 10, 20, 50, ...; below 1: 0.5, 0.2, ...)
    that is >= x (x within 1e-9 relative of a series value counts as that value)."""
    if not (x > 0 and math.isfinite(x)):
        raise ValueError(f"series_ceil: {x!r} must be positive and finite")
    e = math.floor(math.log10(x))
    for k in (e - 1, e, e + 1):
        for m in SERIES:
            v = m * 10.0 ** k
            if v >= x * (1 - 1e-9):
                return float(f"{v:.1g}")
    raise AssertionError("unreachable")  # pragma: no cover


def ratio(t: Tolerance) -> float | None:
    """How far the bound stands from its measurement: bound / max(measured, resolution) for
    "below" entries, measured / bound for "above" ones; None for a count (bound 0) or an entry
    without a measurement."""
    if t.is_count or t.measured is None:
        return None
    if t.expect_above:
        return t.measured / t.bound if t.bound > 0 else math.inf
    m = max(t.measured, t.resolution or 0.0)
    return t.bound / m if m > 0 else math.inf


def problems(t: Tolerance) -> list[str]:
    """What keeps an entry from the rule (empty: it follows it): a measurement, where, and a
    headroom from the 1-2-5 series that is the smallest at or above bound/measured (so a bound
    loosened 10x alone always breaks it); counts have bound 0 and measured 0."""
    out = []
    if t.direction not in ("below", "above"):
        out.append(f"direction {t.direction!r} must be 'below' or 'above'")
        return out
    if not (isinstance(t.bound, (int, float)) and t.bound >= 0 and math.isfinite(t.bound)):
        return [f"bound {t.bound!r} must be finite and >= 0"]
    if t.measured is None or not math.isfinite(t.measured) or t.measured < 0:
        out.append(f"measured {t.measured!r} must be a finite value >= 0")
    if not t.measured_at.strip():
        out.append("measured_at must say where it was measured")
    if t.resolution is not None and not (t.resolution > 0 and math.isfinite(t.resolution)):
        out.append(f"resolution {t.resolution!r} must be positive")
    if out:
        return out
    if t.is_count:
        if t.measured != 0:
            out.append(f"a count must measure 0, not {t.measured!r}")
        if t.headroom is not None:
            out.append("a count (bound 0) has no headroom")
        return out
    if t.expect_above:
        if t.bound <= 0:
            return ["an 'above' entry needs a bound > 0"]
        if not t.measured > t.bound:
            out.append(f"measured {t.measured:.3g} does not exceed the bound {t.bound:.3g}")
    else:
        if t.measured > t.bound:
            out.append(f"measured {t.measured:.3g} EXCEEDS the bound {t.bound:.3g}")
        if max(t.measured, t.resolution or 0.0) <= 0:
            out.append("measured 0 with a bound > 0 needs a resolution")
    if out:
        return out
    r = ratio(t)
    want = series_ceil(max(r, 1.0))
    if t.headroom is None:
        out.append(f"no headroom: the bound is {r:.3g}x its measurement (headroom {want:g})")
    elif r > t.headroom * (1 + 1e-9):
        out.append(f"the bound is {r:.3g}x its measurement, above the stated headroom "
                   f"{t.headroom:g}")
    elif not math.isclose(t.headroom, want, rel_tol=1e-9):
        out.append(f"headroom {t.headroom:g} must be {want:g}, the smallest 1-2-5 value "
                   f">= the ratio {r:.3g}")
    return out


RUN = "crossval run (paper preset, seed 20161)"
MATRICES = f"{RUN}: 200 configs"
SWEEP = "crossval sweep -n 20 (seed 20161, 1 s)"
PY = "pytest -n 0"
ORACLE = ("crossval.oracle.check on the lagrangian, pinocchio, mujoco, drake and pybullet "
          "adapters (quick and full)")
ORACLE_TRAJ_FULL = ("crossval.oracle adapters' simulate on every scenario's full check horizon "
                    "(trajectory_errors, as trajectory_check)")
FAKES = ("crossval.oracle checks of tests/oracle_fakes.py's seven fakes (quick, paper_free and "
         "double_half, as tests/test_oracle.py::test_fake_fails_with_its_diagnosis)")

KNOWN = ("crossval.known.cases.run_case on the paper, prototype and tests/data/third_robot.toml "
         "robots (the worst of the three)")
SWEEP_KNOWN = ("crossval sweep --known 20 (seed 20161) and probes of its robots (sweep mass and "
               "rod levels, speeds 0.2-2 R/s, slopes 0.02-0.3 rad)")

_ENTRIES = [
    Tolerance("model_parity", "*", 1e-12,
              "exact: mass, CoM, inertia, axes and bob positions are sums and products of the "
              "same doubles; measured <= 1.5e-15 on all four engines",
              measured=1.443e-15, headroom=1000,
              measured_at=f"{PY} tests/test_models.py::test_parity_with_params[pybullet-paper] "
                          f"(50 angle sets; {RUN}: 1.2e-15, pybullet)"),
    Tolerance("conventions_roundtrip", "*", 1e-12,
              "exact: Euler/quaternion/velocity maps and their inverses; a few ulps per step",
              measured=5.551e-16, headroom=2000,
              measured_at=f"{PY} tests/test_engines.py::test_shell_pose_matches_euler[pybullet] "
                          f"(tests/test_conventions.py: 4.4e-16)"),
    Tolerance("conventions_finite_difference", "*", 1e-7,
              "central differences with h = 1e-6 on smooth maps: truncation error O(h^2) ~ 1e-12 "
              "times curvature, rounding ~1e-16/h = 1e-10; 1e-7 leaves margin, still catches any "
              "wrong term (errors of order 1); measured 2.6e-10",
              measured=2.634e-10, headroom=500,
              measured_at=f"{PY} tests/test_conventions.py::"
                          f"test_omega_maps_against_finite_differences"),
    Tolerance("mass_matrix", "*", 1e-12,
              "exact: M(q) relative Frobenius distance between engines after the velocity maps, "
              "same bob inertia in every file; measured <= 1.2e-15",
              measured=1.123e-15, headroom=1000,
              measured_at=f"{PY} tests/test_engines.py::test_mass_bias_gravity_agree_with_"
                          f"pinocchio[paper-mujoco] ({MATRICES}: 1.1e-15, mujoco)"),
    Tolerance("bias", "*", 1e-12,
              "exact: V + G relative to |V + G| + |G| scale; measured <= 2.4e-15 against the "
              "Lagrangian, <= 2.5e-14 between engines (PyBullet vs Pinocchio, prototype preset)",
              measured=2.424e-14, headroom=50,
              measured_at=f"{PY} tests/test_engines.py::test_mass_bias_gravity_agree_with_"
                          f"pinocchio[prototype-pybullet] ({MATRICES}: 2.4e-15, pinocchio)"),
    Tolerance("gravity", "*", 1e-12,
              "exact: G relative; measured <= 1.3e-15 against the Lagrangian (relative to "
              "|G| + m g r_p), <= 1.4e-14 between engines (PyBullet vs Pinocchio, prototype)",
              measured=1.303e-14, headroom=100,
              measured_at=f"{PY} tests/test_engines.py::test_mass_bias_gravity_agree_with_"
                          f"pinocchio[prototype-pybullet] ({MATRICES}: 1.3e-15, pinocchio)"),
    Tolerance("paper_literal_disagreement", "*", 1e-3,
              "a DISAGREEMENT demanded: the Eq. 22-24 variant must differ from every engine's M by "
              "more than this (relative Frobenius, smallest over the configurations); measured "
              "27 % (smallest, every engine)",
              direction="above", measured=0.2695, headroom=500,
              measured_at=f"{MATRICES}, paper_literal, min at config 161, all four engines"),
    Tolerance("trajectory_state", "pinocchio", 1e-7,
              "same physics in other coordinates (quaternion free-flyer + KKT vs Euler angles + "
              "elimination), both DOP853 at rtol 1e-12 (Pinocchio's in Lie-group charts): "
              "measured <= 1.6e-9 on the paper robot over 5 s (paper_double, where theta comes "
              "within 4e-3 of pi; the others <= 6.3e-11; a 30-case 5-s sweep <= 1.7e-9) and "
              "1.1e-8 on the prototype's free_slow (SI units), where each reference moves by "
              "5e-9 (Lagrangian) and 1.6e-8 (Pinocchio) when run at rtol 1e-14: the integrators' "
              "error, amplified by the slow wobble; RKMK4 at dt 1e-3 measured 1.7e-7 on a sweep",
              measured=1.093e-8, headroom=10,
              measured_at=f"{RUN} --params prototype: free_slow, 0-5 s (paper: paper_double, "
                          "1.635e-9)"),
    Tolerance("contact_path", "mujoco", 1e-5,
              "soft contact, elliptic cone, impratio 100, RK4 at dt 1e-4, friction 10: measured "
              "<= 5.4e-7 over 5 s (single_reduced); the pyramidal default is off by 1e-1",
              measured=5.359e-7, headroom=20,
              measured_at=f"{RUN}: single_reduced, 0-5 s"),
    Tolerance("orientation", "mujoco", 1e-5,
              "geodesic angle, same settings as contact_path; measured <= 1.3e-6",
              measured=1.326e-6, headroom=10,
              measured_at=f"{RUN}: single_reduced, 0-5 s"),
    Tolerance("contact_path", "pybullet", 1e-2,
              "impulse-based contact, first order in dt: at dt 1e-4, free rolling, measured "
              "<= 5.0e-3 over 5 s (free_slow)", case="free",
              measured=4.949e-3, headroom=5,
              measured_at=f"{RUN}: free_slow, 0-5 s"),
    Tolerance("contact_path", "pybullet", 1e-1,
              "first order in dt: at dt 1e-4 with motor torques, measured <= 3.7e-2 over 5 s "
              "(single_reduced)", case="torque",
              measured=3.670e-2, headroom=5,
              measured_at=f"{RUN}: single_reduced, 0-5 s"),
    Tolerance("orientation", "pybullet", 2e-2,
              "geodesic angle at dt 1e-4, free rolling: measured <= 6.8e-3", case="free",
              measured=6.809e-3, headroom=5,
              measured_at=f"{RUN}: free_slow, 0-5 s"),
    Tolerance("orientation", "pybullet", 1e-1,
              "geodesic angle at dt 1e-4 with torques: measured <= 4.7e-2", case="torque",
              measured=4.719e-2, headroom=5,
              measured_at=f"{RUN}: single_reduced, 0-5 s"),
    Tolerance("slip", "mujoco", 1e-6,
              "soft friction: the contact point creeps; measured <= 4.1e-8 (speed, R/s)",
              measured=4.007e-8, headroom=50,
              measured_at=f"{SWEEP}, case 11 ({RUN}: 3.9e-8, single_reduced)"),
    Tolerance("slip", "pybullet", 1e-3,
              "impulse friction at dt 1e-4: measured <= 3.3e-4 (single_reduced)",
              measured=3.327e-4, headroom=5,
              measured_at=f"{RUN}: single_reduced, 0-5 s"),
    Tolerance("penetration", "mujoco", 1e-6,
              "solref 5e-4 s, solimp 0.999: measured <= 8.2e-9 R with the paper's masses, "
              "1.2e-8 R with bobs of m = 0.5 (a sweep case)",
              measured=1.158e-8, headroom=100,
              measured_at=f"{SWEEP}, case 7 (m = 0.5; {RUN}: 8.2e-9, single_reduced)"),
    Tolerance("penetration", "pybullet", 1e-4,
              "Bullet keeps a contact slop: the shell rests 1.0e-5 R deep (measured)",
              measured=1.009e-5, headroom=10,
              measured_at=f"{RUN}: single_reduced, 0-5 s"),
    Tolerance("contact_path", "drake", 1e-2,
              "compliant point contact, discrete TAMSI at dt 1e-4, first order in dt: free rolling "
              "measured <= 4.8e-3 over 5 s (free_slow)", case="free",
              measured=4.812e-3, headroom=5,
              measured_at=f"{RUN}: free_slow, 0-5 s"),
    Tolerance("contact_path", "drake", 1e-1,
              "TAMSI at dt 1e-4 with motor torques: measured <= 3.7e-2 over 5 s (single_reduced)",
              case="torque", measured=3.741e-2, headroom=5,
              measured_at=f"{RUN}: single_reduced, 0-5 s"),
    Tolerance("orientation", "drake", 2e-2,
              "geodesic angle at dt 1e-4, free rolling: measured <= 6.7e-3 (free_slow)",
              case="free", measured=6.743e-3, headroom=5,
              measured_at=f"{RUN}: free_slow, 0-5 s"),
    Tolerance("orientation", "drake", 1e-1,
              "geodesic angle at dt 1e-4 with torques: measured <= 4.8e-2 (single_reduced)",
              case="torque", measured=4.823e-2, headroom=5,
              measured_at=f"{RUN}: single_reduced, 0-5 s"),
    Tolerance("slip", "drake", 1e-4,
              "regularized friction (stiction tolerance 1e-4 m/s, mu 10): measured <= 3.6e-5 "
              "(paper_free, before lift-off), independent of dt",
              measured=3.608e-5, headroom=5,
              measured_at=f"{RUN}: paper_free, 0-0.42 s (until N < 0.1 weight)"),
    Tolerance("penetration", "drake", 3e-5,
              "point stiffness 1e7 per geometry (5e6 in series): measured <= 1.0e-5 R with the "
              "paper's masses (single_reduced), 1.8e-5 R with bobs of m = 0.5 (a sweep case)",
              measured=1.753e-5, headroom=2,
              measured_at=f"{SWEEP}, case 7 (m = 0.5; {RUN}: 1.0e-5, single_reduced)"),
    Tolerance("energy_drift", "drake", 1.5e-3,
              "first-order stepping at dt 1e-4, free rolling: measured <= 6.2e-4 (paper_free up "
              "to 0.42 s)", case="free",
              measured=6.227e-4, headroom=5,
              measured_at=f"{RUN}: paper_free, 0-0.42 s (until N < 0.1 weight)"),
    Tolerance("energy_drift", "drake", 5e-4,
              "first-order stepping at dt 1e-4 with torques: measured <= 1.7e-4 (paper_double), "
              "1.9e-4 in a sweep case (m = 0.5)",
              case="torque", measured=1.880e-4, headroom=5,
              measured_at=f"{SWEEP}, case 7 ({RUN}: 1.6e-4, paper_double)"),
    Tolerance("lift_off_time", "drake", 3e-2,
              "height rising 1e-5 R above R, as MuJoCo: measured 0.012 s late (paper_free) and "
              "0.010 s early (paper_single), plus one sample spacing",
              measured=0.012, headroom=5,
              measured_at=f"{RUN}: paper_free (samples 0.006 s apart)"),
    Tolerance("energy_drift", "lagrangian", 1e-9,
              "DOP853 at rtol 1e-12, no damping: |E - E0 - W| / ((M + 4m) g R + max|W|) measured "
              "<= 3.9e-12 (the paper's MATLAB run: 3.2 %); the bound is the issue's 1e-9",
              measured=3.868e-12, headroom=500,
              measured_at=f"{RUN}: paper_double, 0-5 s"),
    Tolerance("energy_drift", "pinocchio", 1e-11,
              "RKMK-DOP853 at rtol 1e-12 with a velocity projection per sample: measured "
              "<= 9.6e-14 (prototype free_slow; paper preset <= 2.3e-14, a 30-case 5-s sweep "
              "<= 6.0e-14); RKMK4 at dt 5e-4 measured 4.0e-12, so the bound was 1e-8 before",
              measured=9.603e-14, headroom=200,
              measured_at=f"{RUN} --params prototype: free_slow, 0-5 s"),
    Tolerance("energy_drift", "mujoco", 1e-6,
              "soft contact dissipates a little; RK4 at dt 1e-4: measured <= 2.0e-8",
              measured=1.965e-8, headroom=100,
              measured_at=f"{SWEEP}, case 7 ({RUN}: 2.0e-8, paper_free up to 0.42 s)"),
    Tolerance("energy_drift", "pybullet", 2e-3,
              "first-order stepping with impulse contact at dt 1e-4: measured <= 6.1e-4 "
              "(paper_free up to 0.42 s; 1.7e-4 with torques, paper_double)",
              measured=6.122e-4, headroom=5,
              measured_at=f"{RUN}: paper_free, 0-0.42 s (until N < 0.1 weight)"),
    Tolerance("constraint_residual", "lagrangian", 1e-9,
              "the index-1 formulation keeps A qd = 0 to the integrator's tolerance (rtol 1e-12); "
              "measured <= 7.1e-12 (R/s); at rtol 1e-10 it reached 8.9e-10 in a sweep",
              measured=7.143e-12, headroom=200,
              measured_at=f"{RUN}: paper_free, 0-3 s"),
    Tolerance("lift_off_time", "pinocchio", 1.1e-2,
              "first sample with N < 0; N agrees with the Lagrangian's to 1e-6, so the same sample "
              "unless N is within that of 0 there: at most one sample spacing (0.01 s); measured "
              "0 (paper_free, paper_single), so the ratio is taken to the 0.006-s spacing of "
              "paper_free's samples, the smallest nonzero error",
              measured=0.0, resolution=0.006, headroom=2,
              measured_at=f"{RUN}: paper_free and paper_single (resolution: one sample, "
                          f"0.006 s)"),
    Tolerance("lift_off_time", "mujoco", 3e-2,
              "height rising 1e-5 R above R: separation grows ~ t^3 once N crosses 0, so it shows "
              "~0.01 s late (measured 0.012 s), plus one sample spacing",
              measured=0.012, headroom=5,
              measured_at=f"{RUN}: paper_free (samples 0.006 s apart)"),
    Tolerance("lift_off_time", "pybullet", 3e-2,
              "as MuJoCo, from PyBullet's 1e-5 R resting penetration; measured 0.020 s",
              measured=0.020, headroom=2,
              measured_at=f"{RUN}: paper_single (samples 0.01 s apart)"),
    Tolerance("lint_problems", "*", 0, "a count: any physically invalid inertia or missing inertial fails",
              measured=0, measured_at=f"{RUN}: all model files"),
    Tolerance("stale_model_files", "*", 0,
              "a count: a committed model file must be exactly what the generator writes",
              measured=0, measured_at=f"{RUN}: models/"),
    Tolerance("engine_warnings", "*", 0,
              "a count: engine warning counters (MuJoCo's data.warning) must stay 0, at rest and "
              "in every run",
              measured=0, measured_at=f"{RUN}: 1 s at rest and every scenario (mujoco)"),
    Tolerance("mutations_missed", "*", 0, "a count: every planted bug must make a check fail",
              measured=0, measured_at=f"{RUN}: 7 planted bugs"),
    # Table 1 (crossval/studies/table1/)
    Tolerance("table1_engine_crosscheck", "*", 1e-12,
              "exact: the four-pendulum column's CoM (/R), inertia (/4 m R^2) and e^2 through "
              "every engine's model facts vs the geometry; measured <= 1.4e-15",
              measured=1.332e-15, headroom=1000,
              measured_at=f"{RUN}: four pendulums, 30 angle sets (mujoco)"),
    Tolerance("table1_support_closed_form", "*", 1e-9,
              "closed-form support function vs seeded multi-start optimiser over the actuators "
              "(L-BFGS-B / SLSQP, converged to ~1e-13); measured <= 6.2e-14, 1e-9 catches any "
              "wrong term (errors of order 1e-2 and up)",
              measured=6.173e-14, headroom=20000,
              measured_at=f"{PY} tests/test_table1.py::test_optimiser_matches_closed_form_"
                          f"support[cable_mass]"),
    Tolerance("table1_engine_geometry", "*", 1e-12,
              "exact: moving-mass CoM and inertia from Pinocchio/MuJoCo facts (static mass and bob "
              "self-inertia removed) vs table1's geometry, same doubles; measured <= 1.7e-15",
              measured=1.665e-15, headroom=1000,
              measured_at=f"{PY} tests/test_table1.py::test_engine_crosscheck_prototype "
                          f"(e^2 with the static mass)"),
    Tolerance("table1_sampling_bound", "*", 1e-12,
              "exact ordering: a sampled eccentricity can never lie outside the optimised "
              "[min, max]; 1e-12 allows the rounding of eigvalsh. Measured 0 (no sample outside; "
              "the closest lies 3.6e-8 inside), so the ratio is taken to one rounding unit of an "
              "eccentricity (<= 1), 2.2e-16",
              measured=0.0, resolution=ULP_1, headroom=5000,
              measured_at=f"{PY} tests/test_table1.py::test_eccentricity_extremes_bound_dense_"
                          f"sampling and ::test_prototype_figures"),
    Tolerance("table1_isotropic", "*", 1e-7,
              "optimised minimum eccentricity where an isotropic configuration exists: e = "
              "sqrt(1 - r^2) amplifies eigvalsh rounding ~1e-16 to ~1e-8; measured <= 4.0e-8",
              measured=3.942e-8, headroom=5,
              measured_at=f"{PY} tests/test_table1.py::test_eccentricity_extremes_bound_dense_"
                          f"sampling[four_sliders]"),
    # the reference oracle (crossval/oracle/)
    Tolerance("oracle_mass_matrix", "*", 1e-10,
              "exact: |M_impl - M_ref|_F / |M_ref|_F at the oracle's configurations (near-singular "
              "ones included: M itself is not inverted); the suite's engines measure <= 9e-16; "
              "1e-10 admits another language's summation order and 17-digit I/O",
              measured=8.913e-16, headroom=2e5,
              measured_at=f"{ORACLE} (mujoco, quick and full)"),
    Tolerance("conformance_float32_representation", "*", 1e-5,
              "a library that computes in float32 (MuJoCo Warp on Warp's CPU device): its M "
              "mapped with its own representation's T agrees to float32 rounding (eps 6e-8 "
              "times the entries' spread), while every other map misses by 22 % or more; "
              "1e-5 is 30x above the rounding and 2e4x below a wrong map. Used only to name "
              "the representation, never to pass a check",
              measured=3.1e-7, headroom=50,
              measured_at="crossval conformance --libraries 'MuJoCo Warp' (4 configurations)"),
    Tolerance("oracle_bias", "*", 1e-10,
              "exact: |b_impl - b_ref| / (|b_ref| + |G_ref|), b = V + G; engines measure <= 1.4e-15",
              measured=1.380e-15, headroom=1e5,
              measured_at=f"{ORACLE} (pinocchio, full)"),
    Tolerance("oracle_gravity", "*", 1e-10,
              "exact: |G_impl - G_ref| / (|G_ref| + m g r_p) (the offset keeps the bound meaningful "
              "where G is nearly 0); engines measure <= 1.2e-15",
              measured=1.140e-15, headroom=1e5,
              measured_at=f"{ORACLE} (pinocchio, full)"),
    Tolerance("oracle_energy", "*", 1e-10,
              "exact: max |E_impl - E_ref - c| / ((M + 4m) g R + max |E_ref|), c the median offset "
              "(the zero of potential energy is the implementation's choice); engines measure "
              "<= 1.5e-16",
              measured=1.493e-16, headroom=1e6,
              measured_at=f"{ORACLE} (mujoco, full)"),
    Tolerance("oracle_constraint", "*", 1e-10,
              "exact: distance between the row spaces of A_impl and A_ref (A qd = 0 is unchanged "
              "by any invertible row combination); Pinocchio's contact Jacobian measures <= 9.7e-16",
              measured=9.693e-16, headroom=2e5,
              measured_at=f"{ORACLE} (pinocchio, full)"),
    # graded trajectory verdicts (crossval/grading/tiers.py): the per-sample max of contact path
    # (R), orientation angle (rad) and pendulum angles (rad) against the Lagrangian (DOP853 rtol
    # 1e-12) until its normal force falls below 0.1 weight; a tier is held while it stays below
    Tolerance("oracle_tier_exact", "*", 1e-7,
              "tier exact (the default pass/fail tier): exact models of the paper's dynamics; the "
              "suite's Pinocchio (RKMK-DOP853, rtol 1e-12) measures <= 1.6e-9 over 5 s "
              "(paper_double, the others <= 6.3e-11; RKMK4 at dt 5e-4: 1.7e-9); 1e-7 admits a fixed-step RK4 at dt 1e-3 (1.7e-7 on a 5-s "
              "sweep case is just outside) and excludes every soft contact (MuJoCo: 1.1e-7 to "
              "8.8e-6)",
              measured=1.635e-9, headroom=100,
              measured_at=f"{ORACLE_TRAJ_FULL}: pinocchio, paper_double, 0-5 s"),
    Tolerance("oracle_tier_tight_contact", "*", 1e-5,
              "tier tight_contact: very stiff soft contact; MuJoCo (elliptic cone, impratio 100, "
              "RK4 at dt 1e-4) measures <= 8.8e-6 over 5 s (single_reduced; paper_double 6.5e-6, "
              "the others <= 3.1e-7); first-order contacts leave it within 0.04 s",
              measured=8.811e-6, headroom=2,
              measured_at=f"{ORACLE_TRAJ_FULL}: mujoco, single_reduced, 0-5 s"),
    Tolerance("oracle_tier_contact", "*", 1e-3,
              "tier contact: first-order compliant or impulse contact at dt 1e-4; Drake (TAMSI) "
              "and PyBullet measure <= 8.8e-4 over the check horizons of paper_free (0.42 s) and "
              "paper_single (1.37 s), and leave it after 1.4-2.1 s of the 5-s runs",
              measured=8.765e-4, headroom=2,
              measured_at=f"{ORACLE_TRAJ_FULL}: pybullet, paper_free, 0-0.42 s (drake 8.2e-4, "
                          f"paper_single)"),
    Tolerance("oracle_tier_qualitative", "*", 1e-1,
              "tier qualitative: the same motion, visibly; PyBullet and Drake measure <= 1.9e-2 "
              "over 5 s of free rolling (free_slow), and leave it at 4.6-4.7 s with "
              "torques (single_reduced, paper_double: a pendulum angle 0.16-0.29 rad off at 5 s); "
              "every diagnosable mistake is >= 1e-2 within 0.1 s",
              measured=1.939e-2, headroom=10,
              measured_at=f"{ORACLE_TRAJ_FULL}: pybullet, free_slow, 0-5 s (drake 1.9e-2)"),
    Tolerance("oracle_export_accelerations", "*", 1e-9,
              "exact: at every exported sample, qdd from Pinocchio's M and V + G with the rolling "
              "constraint against the Lagrangian's right-hand side, |W dqdd| / (|W qdd| + g/R) "
              "(W: x, y in shell radii); both are the same equations evaluated two ways and "
              "solved by LU",
              measured=1.049e-11, headroom=100,
              measured_at="crossval oracle export, paper preset: paper_double (theta within "
                          "3.6e-3 of pi; <= 1.8e-14 on every other scenario of the paper preset "
                          "and of a third robot, R = 0.2)"),
    Tolerance("oracle_diagnosis", "*", 1e-6,
              "a suspected mistake is named when the implementation matches the reference "
              "transformed by it this closely (matrices; numeric Christoffel symbols of the "
              "transformed M by central differences, h = 1e-5: error ~1e-10); the fakes' mistakes "
              "match to <= 7.8e-16, the closest wrong hypothesis is 4.8e-2 off",
              measured=7.774e-16, headroom=2e9,
              measured_at=f"{FAKES}: DegreesModel, constraint (the worst match of a named "
                          f"mistake; the closest wrong hypothesis: 4.8e-2)"),
    Tolerance("oracle_diagnosis_trajectory", "*", 1e-3,
              "a suspected mistake is named for a trajectory when it matches the transformed "
              "reference this closely and 100 times closer than the reference itself; the fakes' "
              "mistakes match exactly (0), the closest wrong transform is 0.14 off",
              measured=0.0, resolution=ULP_1, headroom=5e12,
              measured_at=f"{FAKES}: every named trajectory mistake matched exactly (the "
                          f"closest wrong transform: 0.14); resolution one rounding unit"),
    # known-answer cases (crossval/known/cases.py): each model's relative error to the closed form
    # (frequency, acceleration, integrals' drift, sliding time), pendulums locked
    Tolerance("known_answer", "lagrangian", 1e-11,
              "exact model against the closed forms (straight line, rocking frequency by amplitude "
              "extrapolation, slope acceleration, Routh sphere's E, Jellett's and Routh's "
              "integrals): DOP853 at rtol 1e-12; the issue's 1e-9 is met 140x over (2.65e-12 on "
              "the presets' rocking, 7.1e-12 at a corner of the sweep's Routh ranges)",
              measured=7.1e-12, headroom=2,
              measured_at=f"{SWEEP_KNOWN}: routh, tilt 0.8 rad, spin 6 rad/s"),
    Tolerance("known_answer", "pinocchio", 1e-11,
              "exact rolling reference (RKMK-DOP853, rtol 1e-12) against the closed forms: the "
              "worst is rocking_1's frequency, whose zero-crossing measurement gives 9.3e-13 "
              "(paper) and 1.4e-12 (prototype) here as with RKMK4 at dt 5e-4 (1.38e-12); the "
              "others <= 1.2e-14",
              measured=1.396e-12, headroom=10, measured_at=f"{KNOWN}: rocking_1, prototype"),
    Tolerance("known_answer", "mujoco", 1e-08, "the soft contact's static penetration (1e-6 R) shortens the rolling radius: the speed reads 6e-10 slow",
              case="straight_line", measured=6.39e-09, headroom=2, measured_at=KNOWN),
    Tolerance("known_answer", "mujoco", 5e-09, "stiff soft contact (solref 2e-4 s): the rocking frequency within 2.2e-9 of the formula",
              case="rocking_1", measured=2.18e-09, headroom=5, measured_at=KNOWN),
    Tolerance("known_answer", "mujoco", 5e-09, "as rocking_1, the other principal axis",
              case="rocking_2", measured=1.74e-09, headroom=5, measured_at=KNOWN),
    Tolerance("known_answer", "mujoco", 2e-08, "the acceleration down a 0.1-rad tilt: soft-contact penetration, RK4 at dt 1e-4",
              case="slope", measured=9.85e-09, headroom=5, measured_at=KNOWN),
    Tolerance("known_answer", "mujoco", 5e-07, "the Routh sphere's integrals over 2 s: MuJoCo's energy drifts most (2.8e-7 on the prototype)",
              case="routh", measured=2.83e-07, headroom=2, measured_at=KNOWN),
    Tolerance("known_answer", "mujoco", 0.2, "MuJoCo reaches rolling 17.7 % late (t* 23.5 ms, formula 20 ms): its regularised friction stays below mu N while sliding; the rolling speed after is right to 1e-6 (angular momentum about the contact point fixes it, whatever the friction law)",
              case="sliding", measured=0.190, headroom=2,
              measured_at=f"{SWEEP_KNOWN}: m = 0.5, r_p = sqrt(2/3) R (0.177 on the presets)"),
    Tolerance("known_answer", "pybullet", 2e-4, "impulse contact with ERP, and the position-motor lock lets the pendulum rates jitter (1e-4 rad/s with 0.5-kg bobs): the angular velocity varies by 2.5e-5 on the presets, 1.05e-4 on the sweep's heavy-bob robot at 0.35 R/s",
              case="straight_line", measured=1.05e-4, headroom=2,
              measured_at=f"{SWEEP_KNOWN}: m = 0.5, r_p = sqrt(2/3) R, 0.35 R/s"),
    Tolerance("known_answer", "pybullet", 1e-07, "the rocking frequency within 4.7e-8 of the formula",
              case="rocking_1", measured=4.7e-08, headroom=5, measured_at=KNOWN),
    Tolerance("known_answer", "pybullet", 1e-07, "as rocking_1, the other principal axis",
              case="rocking_2", measured=8.29e-08, headroom=2, measured_at=KNOWN),
    Tolerance("known_answer", "pybullet", 1e-5, "the acceleration down a tilt: impulse contact, first order in dt, and the lock's jitter; worst on the shallowest slope (0.02 rad) of the heavy-bob robot",
              case="slope", measured=5.32e-06, headroom=2,
              measured_at=f"{SWEEP_KNOWN}: m = 0.5, r_p = sqrt(2/3) R, beta = 0.02 rad"),
    Tolerance("known_answer", "pybullet", 0.002, "the Routh sphere's integrals over 2 s: PyBullet's energy drifts most (9.7e-4 on the prototype; its contact dissipates)",
              case="routh", measured=0.000971, headroom=5, measured_at=KNOWN),
    Tolerance("known_answer", "pybullet", 0.02, "PyBullet reaches rolling 0.9 % early (19.8 ms against 20 ms): its impulse friction slightly exceeds mu N while sliding",
              case="sliding", measured=0.00948, headroom=5, measured_at=KNOWN),
    Tolerance("known_answer", "drake", 2e-05, "compliant point contact: the static penetration (4e-6 R on the paper robot, more on the SI robots) shortens the rolling radius, so speeds read 1.75e-5 low on the prototype",
              case="straight_line", measured=1.75e-05, headroom=2, measured_at=KNOWN),
    Tolerance("known_answer", "drake", 2e-05, "the compliant contact's penetration shifts the rocking frequency by 1.9e-5 (prototype; 1.2e-6 on the paper robot)",
              case="rocking_1", measured=1.92e-05, headroom=2, measured_at=KNOWN),
    Tolerance("known_answer", "drake", 2e-05, "as rocking_1, the other principal axis",
              case="rocking_2", measured=1.7e-05, headroom=2, measured_at=KNOWN),
    Tolerance("known_answer", "drake", 2e-05, "the acceleration down a 0.1-rad tilt: the penetration's shorter rolling radius",
              case="slope", measured=1.48e-05, headroom=2, measured_at=KNOWN),
    Tolerance("known_answer", "drake", 0.0001, "the Routh sphere's integrals over 2 s: TAMSI's energy drifts by 5.4e-5 (third robot)",
              case="routh", measured=5.37e-05, headroom=2, measured_at=KNOWN),
    Tolerance("known_answer", "drake", 2e-05, "Drake's regularised Coulomb friction saturates at mu N while sliding: rolling at t* within 1.8e-5, at the penetration's shorter radius",
              case="sliding", measured=1.75e-05, headroom=2, measured_at=KNOWN),
    # the hand-derived Lagrangian's own tests (tests/test_lagrangian.py, test_symbolic.py,
    # test_scenarios.py): same double-precision formulas evaluated two ways, a few ulps x O(10) terms
    Tolerance("lagrangian_M_independent", "lagrangian", 1e-12,
              "max |M_gen - M_ref| / max |M_ref| against bob Jacobians by complex step: exact; "
              "measured <= 5.6e-16",
              measured=5.551e-16, headroom=2000,
              measured_at=f"{PY} tests/test_lagrangian.py::test_mass_matrix_against_bob_"
                          f"jacobians[paper_literal-paper]"),
    Tolerance("lagrangian_V_independent", "lagrangian", 1e-12,
              "max |V_gen - V_ref| / (max |V_ref| + 1), V_ref from exact derivatives of that M; "
              "measured <= 2.5e-15",
              measured=2.434e-15, headroom=500,
              measured_at=f"{PY} tests/test_lagrangian.py::test_coriolis_against_christoffel_of_"
                          f"independent_M[corrected-prototype]"),
    Tolerance("lagrangian_G_independent", "lagrangian", 1e-12,
              "max |G_gen - G_ref| / max |G_ref| (complex step: exact); measured <= 1.3e-15",
              measured=1.295e-15, headroom=1000,
              measured_at=f"{PY} tests/test_lagrangian.py::test_gravity_and_potential_against_"
                          f"bob_heights"),
    Tolerance("lagrangian_power_identity", "lagrangian", 1e-12,
              "|qd.V - qd.Mdot.qd/2| / (|qd| |V| + |qd|^2 |Mdot|): the skew identity, exact; "
              "measured <= 1.7e-16",
              measured=1.637e-16, headroom=10000,
              measured_at=f"{PY} tests/test_lagrangian.py::test_power_identity[corrected]"),
    Tolerance("lagrangian_kinetic_identity", "lagrangian", 1e-12,
              "|K - qd.M.qd/2| / K (paper_literal: tensor form vs cross form); measured <= 7.8e-16",
              measured=7.703e-16, headroom=2000,
              measured_at=f"{PY} tests/test_lagrangian.py::test_kinetic_energy_is_quadratic_"
                          f"form_of_M[corrected]"),
    Tolerance("lagrangian_kkt_vs_elimination", "lagrangian", 1e-12,
              "max |qdd_kkt - qdd_elim| / max(1, max |qdd|): two solves of cond ~1e3; measured "
              "1.3e-14",
              measured=1.230e-14, headroom=100,
              measured_at=f"{PY} tests/test_lagrangian.py::test_kkt_and_elimination_agree"
                          f"[paper_literal] (100 configs)"),
    Tolerance("lagrangian_eom_residual", "lagrangian", 1e-11,
              "|M qdd + V + G - A^T lam - F| / scale after a solve of cond ~1e3; measured "
              "<= 8.0e-16",
              measured=7.985e-16, headroom=20000,
              measured_at=f"{PY} tests/test_lagrangian.py::test_accelerations_satisfy_the_"
                          f"equations_of_motion"),
    Tolerance("lagrangian_normal_force", "lagrangian", 1e-12,
              "normal force two ways (Newton on the CoM vs multipliers), relative to the weight; "
              "measured <= 1.9e-16",
              measured=1.811e-16, headroom=10000,
              measured_at=f"{PY} tests/test_lagrangian.py::test_contact_normal_force_against_"
                          f"bob_accelerations (and ::test_multipliers_are_the_horizontal_"
                          f"ground_force)"),
    Tolerance("lagrangian_energy_free", "lagrangian", 1e-9,
              "the issue's bound on |E - E0| / E0 over the free response; measured <= 5.3e-12 at "
              "rtol 1e-12 (paper_literal variant, free_slow over 2 s; corrected: <= 3.1e-12)",
              measured=5.211e-12, headroom=200,
              measured_at=f"{PY} tests/test_lagrangian.py::test_variant_paper_literal_also_"
                          f"conserves_energy"),
    Tolerance("lagrangian_energy_torque", "lagrangian", 1e-9,
              "the issue's bound on |E - E0 - W| / max|E| (E0 = 0 at the paper pose); measured "
              "<= 8.7e-12",
              measured=8.618e-12, headroom=200,
              measured_at=f"{PY} tests/test_lagrangian.py::test_energy_and_constraint_along_"
                          f"scenarios[paper_double]"),
    Tolerance("lagrangian_constraint_residual", "lagrangian", 1e-9,
              "the issue's bound on max |A qd| (speed units; |qd| up to ~20); measured <= 7.2e-12",
              measured=7.143e-12, headroom=200,
              measured_at=f"{PY} tests/test_lagrangian.py::test_energy_and_constraint_along_"
                          f"scenarios[paper_free]"),
    Tolerance("lagrangian_rk4_order_deviation", "lagrangian", 0.3,
              "|fitted slope - 4| for the classical RK4 on paper_free, 25-200 steps: measured 3.99",
              measured=0.01275, headroom=50,
              measured_at=f"{PY} tests/test_lagrangian.py::test_rk4_converges_at_fourth_order "
                          f"(slope 3.987, 0.5 s)"),
    Tolerance("lagrangian_symmetry_x", "lagrangian", 1e-9,
              "|x| / max|y| on a mirror-symmetric motion: exactly 0 in exact arithmetic; measured "
              "1.1e-15",
              measured=1.045e-15, headroom=1e6,
              measured_at=f"{PY} tests/test_lagrangian.py::test_mirror_symmetric_torques_roll_"
                          f"straight (1.2 s)"),
    Tolerance("lagrangian_kkt_vs_elim_trajectory", "lagrangian", 1e-7,
              "two acceleration solves differ by ~1e-14 per step; the motion's sensitivity "
              "amplifies it over the horizon (measured: not over paper_double's first second, "
              "8.5e-15)",
              measured=8.438e-15, headroom=2e7,
              measured_at=f"{PY} tests/test_lagrangian.py::test_elimination_trajectory_matches_"
                          f"kkt (paper_double, 1 s)"),
    Tolerance("symbolic_structured_vs_brute_force", "lagrangian", 1e-12,
              "two exact formulas for V (Christoffel structure vs literal Eq. 18), double precision",
              measured=1.997e-16, headroom=10000,
              measured_at=f"{PY} tests/test_symbolic.py::test_structured_V_and_M_equal_the_"
                          f"literal_formulas[paper_literal]"),
    Tolerance("symbolic_literal_vs_terms_M", "lagrangian", 1e-13,
              "Hessian of the printed K vs sum of c J^T J: the same numbers",
              measured=2.220e-16, headroom=500,
              measured_at=f"{PY} tests/test_symbolic.py::test_structured_V_and_M_equal_the_"
                          f"literal_formulas[paper_literal]"),
    Tolerance("symbolic_regeneration_s", "*", 120.0,
              "the issue's limit: regenerating the code from scratch in < 2 min on 2 cores "
              "(measured 31 s wall with the machine otherwise lightly loaded, 51 s with other "
              "test runs sharing the two cores)",
              measured=51.46, headroom=5,
              measured_at=f"{PY} tests/test_symbolic.py::test_generated_code_is_fresh (python "
                          f"-m crossval.lagrangian.symbolic --check, PYTHONHASHSEED=4242; load "
                          f"average ~8 on 2 cores; 31 s at load ~3)"),
    Tolerance("scenarios_constraint_qd0", "*", 1e-15,
              "qd0 built from exact multiples of pi: A qd0 = 0 to round-off; measured exactly 0 in "
              "every scenario, so the ratio is taken to one rounding unit of 2 pi (8.9e-16), the "
              "smallest nonzero residual",
              measured=0.0, resolution=math.ulp(2 * math.pi), headroom=2,
              measured_at=f"{PY} tests/test_scenarios.py::test_initial_velocity_satisfies_"
                          f"rolling_constraint (all six)"),
    Tolerance("scenarios_lift_off_s", "*", 0.005,
              "lift-off time resolution: 1-ms samples plus integration error; measured 0.001 s "
              "(one sample: paper_free 0.432 s vs the recorded 0.431 s; paper_single 1.405 s "
              "exactly)",
              measured=0.001, headroom=5,
              measured_at=f"{PY} tests/test_scenarios.py::test_contact_safety_as_measured"
                          f"[paper_free] and [paper_single]"),
]

# -- closed loop (crossval/closedloop): each model against the exact reference (Pinocchio) at the
# same control ticks, the same controller and sensors; the largest value over the four scenarios
CLOSED_LOOP_RUN = ("crossval.closedloop.study.closed_loop_job on the paper robot, the four "
                   "closed-loop scenarios (line, turn, stop, disturbance)")
#: {engine: (why the closed loop differs from the reference by this much,
#:           {channel or "path": (largest measured value, its scenario)})}
CLOSED_LOOP_MEASURED = {
    "lagrangian": (
        "two exact models (DOP853 at rtol 1e-12 in paper coordinates against RKMK-DOP853 on the "
        "free-flyer manifold): their integration differences (~1e-13) pass through the feedback "
        "and, for the accelerometer, through its 1-ms difference quotient (x 1e3)",
        {"encoder": (1.60e-13, "line"), "encoder_rate": (1.42e-13, "stop"),
         "gyro": (7.93e-14, "stop"), "accel": (1.35e-12, "stop"), "tracker": (2.96e-13, "turn"),
         "path": (3.03e-13, "turn")}),
    "mujoco": (
        "stiff soft contact (solref 2e-4 s, elliptic cone, RK4 at dt 1e-4): the centre sits "
        "~3e-9 R below R (the tracker) and the contact's compliance moves the shell by ~2e-9 "
        "against the exact constraint; the accelerometer sees the contact's vertical motion "
        "through its 1-ms window",
        {"encoder": (3.47e-09, "disturbance"), "encoder_rate": (4.47e-08, "disturbance"),
         "gyro": (1.20e-08, "line"), "accel": (3.26e-07, "line"),
         "tracker": (3.43e-09, "turn"), "path": (1.72e-09, "turn")}),
    "pybullet": (
        "impulse contact, first order in dt (1e-4): the path ~1.2e-4 R from the exact one, "
        "the centre 1.2e-4 R low (the tracker); the impulses show in the accelerometer's 1-ms "
        "window and the rates",
        {"encoder": (2.96e-04, "line"), "encoder_rate": (2.41e-04, "line"),
         "gyro": (6.34e-05, "line"), "accel": (1.01e-03, "stop"),
         "tracker": (1.17e-04, "disturbance"), "path": (1.17e-04, "disturbance")}),
    "drake": (
        "compliant point contact, discrete TAMSI, first order in dt (1e-4), the centre at the "
        "static penetration: the path ~1.2e-4 R from the exact one. The accelerometer: 0.58 "
        "m/s^2 for 20 ms after the speed reference's ramp ends at 3.125 s (line; the "
        "feed-forward steps from a_plan to 0, the motors' torque steps): the compliant contact "
        "rings vertically (centre speed 8.6e-5 R/s) where MuJoCo's reads 3e-7; 1.6e-4 "
        "(median) elsewhere",
        {"encoder": (2.93e-04, "line"), "encoder_rate": (2.39e-04, "line"),
         "gyro": (6.26e-05, "line"), "accel": (5.77e-01, "line"),
         "tracker": (1.17e-04, "disturbance"), "path": (1.17e-04, "disturbance")}),
}
#: {scenario: (measure, largest value over the five models, what the bound says)}
CLOSED_LOOP_TRACKING = {
    "line": ("cross_track_max", 2.909e-02, "the heading controller holds the line to within "
             "a few hundredths of R after 3 s"),
    "turn": ("heading_error_end", 1.958e-02, "the velocity's heading at 6 s, 2.5 s after the "
             "commanded 1-rad ramp ended"),
    "stop": ("goal_distance_end", 7.245e-02, "the distance from the goal at 8 s, 0.57 s after "
             "the trapezoidal reference arrived (7.43 s): the lag of the slow velocity loop"),
    "disturbance": ("cross_track_end", 8.345e-03, "back near the line at 6 s after the 0.3-s "
                    "torque pulse at 2 s"),
}


# The closed-loop rows: bounds at the 1-2-5 value at or above twice the measurement (built at
# module level, as the literal rows above: data, not checking code to mutate).
_ENTRIES.append(Tolerance(
    "closed_loop_completed", "*", 0.0,
    "a closed-loop run that ends early (gimbal lock of the paper coordinates, an engine "
    "failure) is a failure, never a shorter pass", measured=0.0, measured_at=CLOSED_LOOP_RUN))
_ENTRIES += [
    Tolerance(f"closed_loop_{channel}", engine, series_ceil(2.0 * value), why, measured=value,
              headroom=series_ceil(series_ceil(2.0 * value) / value),
              measured_at=f"{CLOSED_LOOP_RUN}: {scenario}")
    for engine, (why, values) in CLOSED_LOOP_MEASURED.items()
    for channel, (value, scenario) in values.items()]
_ENTRIES += [
    Tolerance("closed_loop_tracking", "*", series_ceil(2.0 * value), f"{measure}: {why}",
              case=scenario, measured=value,
              headroom=series_ceil(series_ceil(2.0 * value) / value),
              measured_at=f"{CLOSED_LOOP_RUN}: {scenario}, every model")
    for scenario, (measure, value, why) in CLOSED_LOOP_TRACKING.items()]


# Derivatives of the constrained rolling dynamics (crossval/lagrangian/derivatives.py, crossval/
# engines/derivatives_.py): the worst block of each comparison, max |got - ref| / max |ref|.
DERIVATIVES = (f"{PY} tests/test_derivatives.py (default: 3 states on the paper robot; slow: "
               f"100 states on the paper, prototype and third robots)")
_ENTRIES += [
    Tolerance("derivatives_complex_step", "lagrangian", 1e-12,
              "exact: the generated derivatives of M, h = V + G, A, Adot qd and the implicit "
              "derivatives of the KKT solution against complex steps (h = 1e-30, no "
              "subtraction) through the model's own generated terms and a complex KKT solve; "
              "both are exact to rounding, so only rounding separates them",
              measured=2.311e-13, headroom=5,
              measured_at="crossval run (the derivatives family): dqdd/dq at the oracle's "
                          "near_singular_low configuration (theta = 0.05 rad, cond(M) ~ 2e3), "
                          "paper robot, the oracle's torques; at theta in [0.3, pi - 0.3] "
                          f"{DERIVATIVES}: 1.2e-14 (dM/dq, damped prototype; both variants, "
                          "rolling and locked; the slow run's 20 states)"),
    Tolerance("derivatives", "pinocchio", 1e-10,
              "exact: Pinocchio's analytic RNEA derivatives (dM/dq . qdd + dh/dq, dh/dqd) "
              "assembled through the KKT elimination, its dM/dq and dh, and its ABA "
              "derivatives of the free dynamics, against the exact model; different "
              "algorithms on the same doubles, rounding only: the worst is ABA's dqdd/dq at "
              "cond(M) = 2.4e3 (theta = 0.38 rad; 8.5e-15 for the exact model against the "
              "complex step there), then dM/dq by RNEA differences (1.2e-12); the constrained "
              "derivatives <= 6.8e-13 (dqdd/dqd; Drake's <= 1.4e-14 on the same states)",
              measured=3.746e-12, headroom=50,
              measured_at=f"{DERIVATIVES}: ABA dqdd/dq, prototype"),
    Tolerance("derivatives", "drake", 1e-12,
              "exact: Drake's AutoDiffXd M and h (CalcMassMatrix, CalcBiasTerm - "
              "CalcGravityGeneralizedForces) and their derivatives assembled through the KKT "
              "elimination, against the exact model; forward-mode differentiation, rounding only",
              measured=2.661e-13, headroom=5,
              measured_at="crossval run (the derivatives family): dqdd/dq at the oracle's "
                          "near_singular_high configuration (theta = pi - 0.05 rad), paper "
                          f"robot, the oracle's torques; {DERIVATIVES}: 1.4e-14 (dqdd/dqd)"),
    Tolerance("derivatives_diagnosis", "*", 1e-6,
              "a suspected derivative mistake (transposed, unprojected, dropped term, velocity "
              "map, finite-difference step) is named when the submission matches the reference "
              "transformed by it this closely, in the check's measure (crossval/grading/"
              "diagnose_derivatives.py); the fakes' mistakes match to <= 5.3e-11 (a library's "
              "derivative at fixed nu by extrapolated differences against the hypothesis' "
              "differences of T: the other fakes <= 4.6e-13), the closest wrong hypothesis is "
              "0.54 off (finite differences at h = 1e-2 against the velocity map's)",
              measured=5.286e-11, headroom=2e4,
              measured_at=f"{PY} tests/test_oracle_derivatives.py: the velocity-map fake in "
                          f"mixed velocities (quick and full configurations)"),
]

# The LQR stabilizer designed on each model's linearization (crossval/closedloop/lqr.py), at the
# default period 0.02 s, push 0.2 R/s, horizon 2.5 s; measured on the paper, prototype and
# third robots (every designer on Pinocchio's plant, the exact and each contact engine's own
# design on that engine's plant).
LQR = "python benchmarks/bench_lqr.py (the full matrix on the paper, prototype and third robots)"
_ENTRIES += [
    Tolerance("lqr_gains", "pinocchio", 1e-12,
              "exact: the same linearization as the exact model's to rounding (derivatives "
              "row: <= 7e-13), through the same reduction, zero-order hold and discrete "
              "Riccati solve; K_x's relative Frobenius difference is rounding amplified by the "
              "Riccati solve",
              measured=1.19e-13, headroom=10, measured_at=f"{LQR}: paper robot"),
    Tolerance("lqr_gains", "drake", 1e-12,
              "exact: Drake's AutoDiffXd linearization of its continuous plant, the same "
              "reduction and design as the exact model's; rounding only",
              measured=1.11e-13, headroom=10, measured_at=f"{LQR}: paper robot"),
    Tolerance("lqr_gains_transition", "mujoco", 5e-7,
              "MuJoCo's transition Jacobians over the period (RK4 at 1e-4 s, its stiff soft "
              "contact settled), reduced by the exact basis, against the exact zero-order hold: "
              "the contact's compliance and the 1e-6 tangent differences leave ~1e-7 in K",
              measured=1.54e-7, headroom=5,
              measured_at=f"{LQR}: third robot (paper 3.2e-8)"),
    Tolerance("lqr_gains_transition", "pybullet", 5e-4,
              "PyBullet's transition Jacobians over the period (central differences of eps "
              "1e-5 of a restored world; its sequential-impulse contact and the slip its "
              "friction needs), reduced by the exact basis: the pendulum-rate gains differ "
              "most (1.8e-4 on the paper robot)", measured=1.37e-4,
              headroom=5, measured_at=f"{LQR}: third robot (paper 6.3e-5)"),
    Tolerance("lqr_gains_transition", "drake", 5e-4,
              "Drake's discrete contact plant's transition Jacobians over the period (TAMSI, "
              "point contact of finite stiffness, the stiction tolerance's creep), reduced by "
              "the exact basis", measured=2.61e-4, headroom=2,
              measured_at=f"{LQR}: third robot (paper 3.5e-5)"),
    Tolerance("lqr_closed_loop_radius", "*", 1.0,
              "stability: every design's gains on the exact model's discrete pair must give "
              "a closed loop with its eigenvalues inside the unit circle; the slowest mode "
              "decays at ~1.3 1/s (paper robot) per the weights", measured=0.97419,
              headroom=2, measured_at=f"{LQR}: PyBullet's and Drake's transition designs, "
                                      f"paper robot"),
    Tolerance("lqr_closed_loop_decay", "*", 1e-2,
              "the slowest closed-loop mode's simulated decay rate (its modal coordinate's "
              "log-slope on the plant's true states) against ln |lambda_1| / T: the push's "
              "second-order terms (4.4e-5 at push 0.01 R/s), the same on every plant",
              measured=5.032e-3, headroom=2,
              measured_at=f"{LQR}: paper robot, the exact design on PyBullet"),
    Tolerance("lqr_closed_loop_decay_linear", "*", 1e-4,
              "the same at the small push 0.001 R/s on Pinocchio's plant, where the motion is "
              "linear (5e-5 at 0.003 R/s, 1.3e-4 at 0.01 R/s: the second-order terms): the "
              "sensors' estimate of the orientation (the gyro's trapezoid, a one-sided first "
              "step from t = 0) and the integration remain; a first tick read as the pose at "
              "t = 0 gives 3e-2",
              measured=2.78e-5, headroom=5,
              measured_at=f"{PY} tests/test_lqr.py::test_simulated_decay_is_the_slowest_"
                          f"eigenvalues"),
    Tolerance("lqr_closed_loop_linear", "*", 5e-2,
              "max_k |z_k - z_k,lin| / max |z_lin| of each plant's closed loop against the "
              "exact pair's linear closed loop with the same gains: the push's second-order "
              "terms (0.2 R/s; they scale with it), the contact engines' own part <= 1e-3",
              measured=0.03772, headroom=2,
              measured_at=f"{LQR}: paper robot, the exact design on PyBullet"),
    Tolerance("lqr_closed_loop_stop_time", "*", 1.0,
              "every designer's gains stop every plant within the horizon: the time from which "
              "the centre's speed stays below 5 % of the push, over the horizon (inf: it did "
              "not stop); the slowest mode (1.3 1/s) sets it", measured=0.776, headroom=2,
              measured_at=f"{LQR}: paper robot, every entry (1.94 s of 2.5 s)"),
]

# The contact engines' transition Jacobians against the exact variational flow (crossval/
# engines/transition_.py, crossval/known/transitions.py): on the admissible basis V,
# max |Phi_eng V - Phi_ex V| / max |Phi_ex V - V| and max |B_eng - B_ex| / max |B_ex|, the worst
# of A and B over the states rest, rolling, rolling_torque; the locked robot's rocking frequencies
# from the eigenvalues of its whole 100-step map at rocking_1's pose (relative to the closed
# forms), where the engine's linearization misses its known-answer bound on some robot.
TRANSITION = ("crossval.known.transitions.transition_checks (tests/test_transition.py) on the "
              "paper and prototype robots")
TRANSITION_EIG = ("crossval.known.transitions.eigenvalue_rows (tests/test_transition.py) on the "
                  "paper, prototype and tests/data/third_robot.toml robots")
_ENTRIES += [
    Tolerance("transition_one_step", "mujoco", 2e-4,
              "one step (1e-4 s) of MuJoCo's RK4 and soft contact: the contact's impedance "
              "0.999 answers a perturbation's new contact force at once but to 0.1 %, so the "
              "pendulum rows of dx/dx carry 1e-3 of the constraint's share of the "
              "acceleration sensitivity; the one-step FD's rounding adds ~1e-7",
              measured=1.203e-4, headroom=2,
              measured_at=f"{TRANSITION}: B, rolling_torque, paper robot"),
    Tolerance("transition_horizon", "mujoco", 1e-7,
              "100 steps (0.01 s, 20 solref time constants): the soft contact has reached its "
              "quasi-steady answer, RK4's error is 1e-13; what is left is the difference noise "
              "of the Newton solver (tolerance 1e-12) over eps 1e-5",
              measured=6.082e-8, headroom=2,
              measured_at=f"{TRANSITION}: A, rolling_torque, prototype"),
    Tolerance("transition_one_step", "pybullet", 5e-2,
              "one step of PyBullet's semi-implicit Euler with velocity-level rigid contact: "
              "the step's position update uses the new velocity (dq1/dq0 carries dt^2 dqdd/dq, "
              "twice the exact dt^2 / 2) and the contact impulse answers the perturbation's "
              "contact velocity, not its acceleration; first order, 1.9e-2 of the part that "
              "moves while rolling, 3e-3 at rest",
              measured=1.874e-2, headroom=5,
              measured_at=f"{TRANSITION}: A, rolling, paper robot"),
    Tolerance("transition_horizon", "pybullet", 2e-4,
              "100 steps: semi-implicit Euler's positions lag the velocity by half a step, "
              "dt / 2 = 5e-5 of the part that moves (B at every state, A at rest), more while "
              "rolling (the contact's first-order rolling error)",
              measured=1.277e-4, headroom=2,
              measured_at=f"{TRANSITION}: A, rolling_torque, paper robot"),
    Tolerance("transition_one_step", "drake", 0.2,
              "one step of Drake's compliant point contact (k = 5e6 N/m, period "
              "2 pi sqrt(M_t / k) ~ 4 ms on the paper robot): the normal force follows the "
              "penetration, so within one step it does not answer a perturbation's change of "
              "the vertical load, which the exact model's rigid ground carries at once; the "
              "shell's vertical acceleration then acts on the pendulums as changed gravity (the "
              "pendulum rate rows carry the error)",
              measured=0.161, headroom=2,
              measured_at=f"{TRANSITION}: B, rolling, paper robot"),
    Tolerance("transition_horizon", "drake", 1e-3,
              "100 steps (2.5 contact periods): the spring has carried the load change; left "
              "are TAMSI's first-order step (positions lag by dt / 2: 5e-5) and the normal "
              "oscillation the perturbation excites (no Hunt-Crossley dissipation)",
              measured=6.437e-4, headroom=2,
              measured_at=f"{TRANSITION}: A, rolling, prototype"),
    Tolerance("transition_eigenvalues", "mujoco", 1e-8,
              "the locked robot's linearized rocking at rest: the eigenvalues of its whole "
              "100-step map (fourth-order differences, eps 5e-4; the method's own error "
              "<= 3e-10: 10 to 1000 steps and eps 2e-4 to 5e-4 agree to it). The paper robot's "
              "(1.2e-9) meets MuJoCo's known-answer bound 5e-9; the prototype's (6.7e-9) and the "
              "third robot's (7.6e-9) do not: MuJoCo's linearization there rocks 4e-9 to 7e-9 "
              "faster than its known-answer trajectory measures (2.2e-9 and 2.3e-10)",
              measured=7.593e-9, headroom=2,
              measured_at=f"{TRANSITION_EIG}: rocking_1, third robot"),
    Tolerance("transition_eigenvalues", "pybullet", 2e-7,
              "as MuJoCo's: the paper robot's linearized rocking (1.7e-8) meets PyBullet's "
              "known-answer bound 1e-7; the prototype's rocking_2 (1.008e-7) and the third "
              "robot's rocking_1 (1.3e-7) do not; the same to 3e-9 between 10 and 1000 steps and "
              "eps 3e-5 to 5e-4, so PyBullet's own linearization, 2e-8 to 8e-8 slower than its "
              "known-answer trajectory measures (8.3e-8 prototype, 4.7e-8 third robot)",
              measured=1.297e-7, headroom=2,
              measured_at=f"{TRANSITION_EIG}: rocking_1, third robot"),
    Tolerance("transition_eigenvalues", "drake", 5e-5,
              "as MuJoCo's: the compliant contact's penetration shortens the rolling radius; the "
              "paper robot's linearized rocking (1.6e-6) meets Drake's known-answer bound 2e-5, "
              "the prototype's rocking_1 (2.011e-5) exceeds it by 0.5 %: Drake's linearization "
              "rocks 9e-7 faster than its known-answer trajectory measures (1.92e-5); the same "
              "to 1e-9 between 10 and 1000 steps",
              measured=2.011e-5, headroom=5,
              measured_at=f"{TRANSITION_EIG}: rocking_1, prototype"),
]


TOLERANCES: dict[tuple[str, str, str], Tolerance] = {
    (t.quantity, t.engine, t.case): t for t in _ENTRIES}


def register(rows, engine: str) -> None:
    """Add the rows an engine adapter declares (a plugin's ``TOLERANCES``) to the one table.

    Each row must name that engine, carry a reason and follow the table's rule (a measured
    value, where, and the headroom it allows: :func:`problems`); a row may not replace an
    existing one (so a plugin cannot loosen a built-in bound)."""
    _add_rows(rows, f"engine {engine!r}", engine)


def register_family_rows(rows, family: str) -> None:
    """Add the rows a check family declares (a plugin family's ``tolerances``, for its own
    quantities) to the one table: each follows the table's rule (:func:`problems`), carries a
    reason, and adds a key the table does not have (a family cannot loosen an existing bound)."""
    _add_rows(rows, f"check family {family!r}", None)


def _add_rows(rows, owner: str, engine: str | None) -> None:
    """Add ``rows`` to the one table for ``owner`` (the words that open each error message):
    every row a :class:`Tolerance` with a reason (naming ``engine`` unless that is None) that
    follows :func:`problems` and adds a key the table does not have (an equal row is no change);
    ParameterError otherwise."""
    from crossval.errors import ParameterError

    for row in rows:
        if (not isinstance(row, Tolerance) or (engine is not None and row.engine != engine)
                or not row.reason.strip()):
            named = "" if engine is None else f" for engine {engine!r}"
            raise ParameterError(f"{owner}: tolerance row {row!r} must be a Tolerance{named} "
                                 "with a reason")
        key = (row.quantity, row.engine, row.case)
        found = problems(row)
        if found:
            raise ParameterError(f"{owner}: tolerance row {key} must record measured, "
                                 f"measured_at and headroom: {'; '.join(found)}")
        if key in TOLERANCES and TOLERANCES[key] != row:
            raise ParameterError(f"{owner}: tolerance row {key} already exists")
        TOLERANCES[key] = row


def register_adapter_rows(name: str, cls) -> None:
    """Register the rows an engine adapter class declares (``cls.TOLERANCES``, a plugin's) for
    engine ``name``: called by the engine registry for each adapter it loads."""
    if getattr(cls, "TOLERANCES", ()):
        register(cls.TOLERANCES, engine=name)


engines.on_load(register_adapter_rows)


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
