"""Sect. 5.4, the prototype: power factor, effective torque arm and eccentricity with the static
mass, its variants, and what it would take to reach the printed figures.

* power factor ``4 m / M`` (moving over static mass, :attr:`RobotParams.power_factor`);
* effective torque arm ``f h(d) / R`` with ``f = 4 m / (M + 4 m)`` the moving-mass fraction of
  the total and h the four-pendulum support function (reading A range);
* eccentricity of ``sum_k m (|p_k|^2 1 - p_k p_k^T) + I_s 1`` with the static inertia
  ``I_s = k M R^2`` (k = 2/5 solid sphere, 2/3 thin shell), sampled and optimised as in
  :mod:`~crossval.studies.table1.optimise`;
* variants: r_p = the preset's and the ideal ``R sqrt(2/3)`` (with r_m = R / sqrt(3)), each with
  a solid-sphere and a thin-shell static inertia;
* what it takes (root finding by Brent's method): the r_p giving the printed torque arm, and
  the r_p (solid sphere; None if no r_p in [0.05 m, the ideal r_p] does) or k (ideal r_p; None
  if no k in [0.3, 1] does) giving the printed mean eccentricity, the mean over one common set
  of uniform angle samples (a small set's mean at the ideal r_p can fall short of the printed
  one).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import brentq

from crossval.foundations.params import STATIC_INERTIA_MODELS, RobotParams
from crossval.studies.table1 import paper
from crossval.studies.table1.designs import FourPendulums
from crossval.studies.table1.optimise import eccentricity, support_range
from crossval.studies.table1.sampling import (
    eccentricity_of,
    inertia_from_sums,
    point_sums,
)

#: Caps on the sample count (``n_samples``) of the four variants' eccentricity and of the common
#: sample the r_p / k searches average over; each result records the count it used.
VARIANT_MAX_SAMPLES = 50_000
COMMON_MAX_SAMPLES = 20_000
#: the printed targets as fractions
TORQUE_ARM_TARGET = paper.PROTOTYPE["torque_arm"]["max"] / 100
MEAN_ECCENTRICITY_TARGET = paper.PROTOTYPE["eccentricity"]["mean"] / 100


def _variants(p: RobotParams, ideal: RobotParams, rng: np.random.Generator, n_samples: int,
              frac: float, max_direction: np.ndarray) -> dict[str, dict]:
    """Eccentricity range and mean, and the effective torque arm, of the four variants."""
    variants = {}
    for label, prm in (("rp_0.10_solid_sphere", p.replace(static_inertia="solid_sphere")),
                       ("rp_0.10_thin_shell", p.replace(static_inertia="thin_shell")),
                       ("rp_ideal_solid_sphere", ideal.replace(static_inertia="solid_sphere")),
                       ("rp_ideal_thin_shell", ideal.replace(static_inertia="thin_shell"))):
        d = FourPendulums(prm)
        ev = eccentricity(d, rng, min(n_samples, VARIANT_MAX_SAMPLES), static=prm.I_s, n_starts=4)
        variants[label] = {
            "r_p": prm.r_p, "static_inertia": prm.static_inertia, "k": prm.I_s / (prm.M * prm.R**2),
            "min": ev["min"], "max": ev["max"], "mean": ev["mean"], "std_error": ev["std_error"],
            "effective_torque_arm_max": frac * float(d.support(max_direction)[0]) / prm.R,
            "n_samples": ev["n_samples"]}
    return variants


def _what_it_takes(p: RobotParams, ideal_rp: float, frac: float, max_direction: np.ndarray,
                   q_common: np.ndarray) -> dict[str, float | None]:
    """The r_p for the printed torque arm; the k (ideal r_p) and r_p (solid sphere) for the
    printed mean eccentricity."""
    sums: dict[float, np.ndarray] = {}  # the last r_p's point sums: the k search keeps r_p

    def mean_e(r_p, k):
        if r_p not in sums:
            sums.clear()
            sums[r_p] = point_sums(FourPendulums(p.replace(r_p=r_p)), q_common)
        return float(eccentricity_of(inertia_from_sums(sums[r_p], k * p.M * p.R**2)).mean())

    def arm(rp):
        return frac * float(FourPendulums(p.replace(r_p=rp)).support(max_direction)[0]) / p.R

    need = {}
    need["r_p_for_torque_arm_20"] = brentq(lambda rp: arm(rp) - TORQUE_ARM_TARGET, 0.01, ideal_rp)
    try:
        need["k_for_mean_73_at_ideal_rp"] = brentq(
            lambda k: mean_e(ideal_rp, k) - MEAN_ECCENTRICITY_TARGET, 0.3, 1.0, xtol=1e-4)
    except ValueError:
        need["k_for_mean_73_at_ideal_rp"] = None
    k_solid = STATIC_INERTIA_MODELS["solid_sphere"]
    try:
        need["r_p_for_mean_73_solid_sphere"] = brentq(
            lambda rp: mean_e(rp, k_solid) - MEAN_ECCENTRICITY_TARGET, 0.05, ideal_rp, xtol=1e-5)
    except ValueError:  # the printed mean is not between the means at both ends of the bracket
        need["r_p_for_mean_73_solid_sphere"] = None
    return need


def prototype_figures(prototype: RobotParams, rng: np.random.Generator,
                      n_samples: int) -> dict[str, Any]:
    """Sect. 5.4: power factor, effective torque arm and eccentricity with the static mass."""
    p = prototype
    frac = 4 * p.m / p.total_mass
    design = FourPendulums(p)
    sr = support_range(design, rng, n_starts=8)
    eff = {"min": frac * sr["min"], "max": frac * sr["max"], "moving_mass_fraction": frac}
    ecc = eccentricity(design, rng, n_samples, static=p.I_s)
    ideal_rp = p.R * math.sqrt(2.0 / 3.0)
    ideal = p.replace(r_p=ideal_rp, r_m=p.R / math.sqrt(3.0))
    q_common = design.sample(np.random.default_rng(rng.integers(2**32)),
                             min(n_samples, COMMON_MAX_SAMPLES))
    max_direction = np.array(sr["max_direction"])
    variants = _variants(p, ideal, rng, n_samples, frac, max_direction)
    need = _what_it_takes(p, ideal_rp, frac, max_direction, q_common)
    return {"power_factor": p.power_factor, "effective_torque_arm": eff, "eccentricity": ecc,
            "variants": variants, "what_it_takes": need,
            "what_it_takes_n_samples": int(len(q_common)), "ideal_r_p": ideal_rp,
            "static_model": f"static mass {p.M} as {p.static_inertia} (I_s = {p.I_s:.6g}); bobs "
                            f"{p.m} at r_p = {p.r_p}, r_m = R/sqrt(3) = {p.r_m:.6g}"}
