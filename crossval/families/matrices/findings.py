"""The matrices family's finding: Eq. 22-24 of the paper count the pendulum bobs' motion twice
(the corrected Lagrangian's M(q) against every engine's, the literal one's against them).

Every figure is read from the run's results (or computed here from the Lagrangian at a typical
pose), never typed in by hand.
"""

from __future__ import annotations

import numpy as np

from crossval import lagrangian
from crossval.families.base import FindingsPart
from crossval.families.common.results import checks_matching
from crossval.foundations.params import PAPER
from crossval.foundations.scenarios import PAPER_POSE


def _ratio_text(r: np.ndarray) -> str:
    if np.ptp(r) < 1e-9 * np.max(r):
        return (f"At a typical pose each pendulum's diagonal entry of M is exactly {r[0]:.2f} times "
                "the engines'.")
    return f"At a typical pose the pendulum diagonal entries are {r.min():.2f}x to {r.max():.2f}x the engines'."


def eq22_24_double_counting(results) -> dict:
    lit = results["matrices"]["paper_literal_min_rel"]
    corr = {c["engine"]: c["value"] for c in checks_matching(results, quantity="mass_matrix")}
    q = PAPER_POSE.copy()
    q[5:] = [0.3, 1.1, -0.7, 2.0]
    M_c = lagrangian.mass_matrix(q, PAPER, "corrected")
    M_l = lagrangian.mass_matrix(q, PAPER, "paper_literal")
    d = np.diag(M_l) / np.diag(M_c)
    # the verdict rests on these checks: the engines agree with the corrected M, not the literal
    failed = sorted({f"{c['quantity']} ({c['engine']})" for c in results["checks"]
                     if c["quantity"] in ("mass_matrix", "paper_literal_disagreement")
                     and not c["passed"]})
    return {
        "id": "eq22_24_double_counting",
        "title": "Eq. 22-24 count the pendulum bobs' motion twice",
        "verdict": "paper wrong" if not failed else "not shown: " + ", ".join(failed) + " failed",
        "evidence": (
            "The corrected Lagrangian (point-mass bobs, K = 1/2 m |v|^2) agrees with every engine's "
            "M(q) to " + ", ".join(f"{e} {v:.1e}" for e, v in corr.items()) + " (relative Frobenius, "
            "worst configuration). The literal Eq. 22-24 (adding the parallel-axis rotational term) "
            "differs from every engine by at least " + ", ".join(f"{e} {v:.1%}" for e, v in lit.items())
            + ". " + _ratio_text(d[5:]) + " The parallel-axis term 1/2 w_i^T I_i w_i with "
            "I_i = m (|p_i|^2 1 - p_i p_i^T) is exactly 1/2 m |w_i x p_i|^2, the bob's motion about "
            "the centre, which the translational energy 1/2 m |v_i|^2 (Eq. 20) already contains."),
        "figures": {"paper_literal_min_rel": lit, "corrected_max_rel": corr,
                    "pendulum_diagonal_ratio": d[5:].tolist()},
    }


class MatricesFindings(FindingsPart):
    def collect(self, results: dict) -> list[dict]:
        return [eq22_24_double_counting(results)]


PART = MatricesFindings()
