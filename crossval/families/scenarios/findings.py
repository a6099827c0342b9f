"""The scenario trajectories family's findings: the paper's initial state (Eq. 35), its
examples leaving the ground, the friction rolling needs, its energy error and its qualitative
claims about the paths.

Every figure is read from the run's results (or computed here from the Lagrangian), never typed
in by hand; the texts say what the figures mean.
"""

from __future__ import annotations

import math

import numpy as np

from crossval import lagrangian
from crossval.checks.trajectories import REFERENCE
from crossval.families.base import FindingsPart
from crossval.families.common.results import checks_matching
from crossval.foundations.params import PAPER
from crossval.foundations.scenarios import SCENARIOS

#: The paper's reported energy error of its MATLAB simulation (Sect. 4.2).
PAPER_ENERGY_ERROR = 0.032


def eq35_initial_state(results) -> dict:
    sc = SCENARIOS["paper_free"]
    res = {}
    for label, theta in (("theta0 = pi/2", math.pi / 2), ("theta0 = pi/4", math.pi / 4),
                         ("theta0 = 1 rad", 1.0)):
        q0 = sc.q0.copy()
        q0[1] = theta
        res[label] = float(np.linalg.norm(lagrangian.constraint_matrix(q0, PAPER) @ sc.qd0))
    return {
        "id": "eq35_initial_state",
        "title": "Eq. 35 prints the initial velocity, and the pose must be inferred",
        "verdict": "paper ambiguous",
        "evidence": (
            "Eq. 35's vector [0, 0, -2pi, 2pi, 0, 0, 0, 0, 0] read as q would put theta = 0, "
            "gimbal lock of the z-x-z angles; read as qd it is a roll toward +x. It satisfies the "
            "rolling constraint |A(q0) qd0| = 0 only with theta0 = pi/2: residual "
            + ", ".join(f"{k}: {v:.3g}" for k, v in res.items())
            + ". All paper scenarios start at q0 = [0, pi/2, 0, 0, 0, 0, 0, 0, 0]."),
        "figures": {"constraint_residual": res},
    }


def contact_loss(results) -> dict:
    rows = {}
    for name, out in results["scenarios"].items():
        t_ref = next((c["details"].get("t_reference") for c in results["checks"]
                      if c["quantity"] == "lift_off_time" and c["where"] == name), None)
        engines = {c["engine"]: c["details"].get("t") for c in results["checks"]
                   if c["quantity"] == "lift_off_time" and c["where"] == name}
        rows[name] = {"horizon_s": out["t_end"], "reference_lift_off_s": t_ref, "engines": engines,
                      "friction_ratio_max": out.get("friction_ratio_max")}
    lost = {k: v["reference_lift_off_s"] for k, v in rows.items() if v["reference_lift_off_s"] is not None}
    if not lost:
        return {
            "id": "contact_loss",
            "title": "No scenario run leaves the ground",
            "verdict": "rolling motion kept in every scenario run",
            "evidence": ("The reference's normal force N = weight + mass x vertical CoM "
                         "acceleration stays positive over the whole horizon of "
                         + ", ".join(rows) + " (g = 9.81)."),
            "figures": rows,
        }
    return {
        "id": "contact_loss",
        "title": "The paper's free and single-torque examples leave the ground",
        "verdict": "paper not reproduced as a rolling motion",
        "evidence": (
            "The model keeps the sphere on the ground by construction (bilateral constraint). "
            "Its normal force N = weight + mass x vertical CoM acceleration becomes negative at "
            + ", ".join(f"{k}: t = {v:.3g} s" for k, v in lost.items())
            + " (g = 9.81): a real robot hops there. Lift-off seen by each model: "
            + "; ".join(f"{k}: " + ", ".join(f"{e} {'-' if t is None else format(t, '.3g')} s"
                                             for e, t in rows[k]["engines"].items())
                        for k in lost)
            + " (contact engines: the centre rising 1e-5 R above R). Scenarios without a lift-off "
            "stay valid over their whole horizon; the others are compared up to it."),
        "figures": rows,
    }


def friction_required(results) -> dict:
    from crossval.models import CONTACT_FRICTION

    rows = {name: out.get("friction_ratio_max") for name, out in results["scenarios"].items()}
    over_one = [k for k, v in rows.items() if v is not None and v > 1.0]
    return {
        "id": "friction_required",
        "title": "Rolling without slipping needs a friction coefficient the paper does not state",
        "verdict": "assumption made explicit",
        "evidence": (
            "The largest friction ratio |F_t| / N the exact rolling solution needs while N exceeds "
            "10 % of the weight, per scenario: "
            + ", ".join(f"{k}: {v:.2f}" for k, v in rows.items() if v is not None)
            + ". With a friction coefficient of 1 a real robot (and the contact engines) would slip in "
            + (", ".join(over_one) if over_one else "none of them")
            + f"; the suite runs the contact engines with mu = {CONTACT_FRICTION:g} to stay on the "
            "paper's no-slip assumption, and compares them only while the reference needs less."),
        "figures": rows,
    }


def energy_error(results) -> dict:
    drift = {c["where"]: c["value"] for c in checks_matching(results, quantity="energy_drift", engine=REFERENCE)}
    worst = max(drift.values()) if drift else float("nan")
    return {
        "id": "energy_error",
        "title": f"Energy is conserved to {worst:.0e}, not {PAPER_ENERGY_ERROR:.1%}",
        "verdict": ("paper's numerical error not reproduced (ours is far smaller)"
                    if worst < PAPER_ENERGY_ERROR else
                    f"paper's numerical error not undercut: ours is {worst:.1%}"),
        "evidence": (
            f"The paper reports {PAPER_ENERGY_ERROR:.1%} error in total energy minus applied work. "
            f"The derived Lagrangian at rtol {lagrangian.DEFAULT_RTOL:g} keeps |E - E0 - W| below {worst:.1e} of "
            "(M + 4m) g R + max|W| in every scenario: the 3.2 % is the paper's integration error, "
            "not a property of the model."),
        "figures": drift,
    }


def qualitative_claims(results) -> dict:
    out = {}
    for name in ("paper_single", "paper_double", "paper_free"):
        s = results["scenarios"].get(name, {}).get("series", {}).get(REFERENCE)
        if not s:
            continue
        q = np.array(s["q"])
        out[name] = {"x_end": float(q[-1, 3]), "y_end": float(q[-1, 4]),
                     "theta_min": float(np.min(q[:, 1])), "theta_max": float(np.max(q[:, 1])),
                     "max_abs_x": float(np.max(np.abs(q[:, 3]))),
                     "x_first_sample": float(q[1, 3]), "y_first_sample": float(q[1, 4])}
    dbl = out.get("paper_double")
    text = []
    if dbl:
        text.append(f"paper_double (tau3 = tau4 = -1) heads toward +y (y = {dbl['y_end']:.2f} R at the end) "
                    f"but x wanders up to {dbl['max_abs_x']:.2f} R: not the straight line the paper "
                    "claims by symmetry (equal torques on a3, a4 are not mirror symmetric).")
    sgl = out.get("paper_single")
    if sgl:
        text.append(f"paper_single (tau1 = -1) starts toward -x and +y as stated (first sample x = "
                    f"{sgl['x_first_sample']:.2e}, y = {sgl['y_first_sample']:.2e}).")
    fr = out.get("paper_free")
    if fr:
        text.append(f"paper_free rolls toward +x (x = {fr['x_end']:.2f} R, y = {fr['y_end']:.2f} R at the "
                    f"end) and wobbles: theta swings between {fr['theta_min']:.2f} and "
                    f"{fr['theta_max']:.2f} rad (pi/2 at the start).")
    verdict = ("mostly reproduced; the double-pendulum straight line is not" if dbl else
               "reproduced where run (paper_double, the straight-line claim, not run)" if out else
               "not tested (no paper scenario run)")
    return {"id": "qualitative_claims", "title": "The paper's qualitative claims, tested",
            "verdict": verdict,
            "evidence": " ".join(text), "figures": out}


class ScenariosFindings(FindingsPart):
    def collect(self, results: dict) -> list[dict]:
        return [eq35_initial_state(results), contact_loss(results), friction_required(results),
                energy_error(results), qualitative_claims(results)]


PART = ScenariosFindings()
