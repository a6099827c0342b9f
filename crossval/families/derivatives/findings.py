"""The derivatives family's finding: what the derivatives show about the paper's model.

Its verdict rests on the checks of area ``derivatives`` (each model's derivative blocks and the
rocking frequencies of its linearization); its evidence quotes each model's worst block and
rocking error from those checks, and the rocking frequency of the literal Eq. 22-24 variant's
linearization against the closed form (``results["derivatives"]["rocking_paper_literal"]``,
measured by the reference's job). Every figure is read from the run's results.
"""

from __future__ import annotations

from crossval.families.base import FindingsPart
from crossval.families.common.format import ratio
from crossval.families.common.results import checks_matching
from crossval.families.derivatives.run import (
    COMPLEX_STEP_ROW,
    ENGINE_ROW,
    ROCKING_QUANTITY,
    TRANSITION_EIGENVALUES,
)

#: The finding's verdict when every derivatives check holds.
HOLDS = "the corrected model's derivatives hold on every model that has them"


def _worst(checks: list[dict]) -> dict[str, dict]:
    """{model: its check nearest the bound} among ``checks``."""
    out: dict[str, dict] = {}
    for c in checks:
        if c["engine"] not in out or ratio(c) > ratio(out[c["engine"]]):
            out[c["engine"]] = c
    return out


def _literal_text(literal: dict | None) -> str:
    """The literal variant's rocking against the closed form, in words ("" when not measured)."""
    cases = (literal or {}).get("cases") or {}
    if not cases:
        return ""
    parts = [f"{case} {r['omega']:.4f} rad/s against {r['expected']:.4f} "
             f"({(r['omega'] - r['expected']) / r['expected']:+.1%})"
             for case, r in cases.items() if r["omega"] == r["omega"]]
    if not parts:
        return ""
    return ("The literal Eq. 22-24, linearized the same way, rock at " + ", ".join(parts)
            + ": their doubled pendulum inertia shows in a closed-form observable too.")


def derivatives_finding(results: dict) -> dict | None:
    """What the derivatives show (None for results without derivatives)."""
    der = results.get("derivatives")
    if not der:
        return None
    ours = checks_matching(results, area="derivatives")
    failed = sorted({f"{c['quantity']} ({c['engine']})" for c in ours if not c["passed"]})
    blocks = _worst([c for c in ours if c["quantity"] in (COMPLEX_STEP_ROW, ENGINE_ROW)])
    rocking = _worst([c for c in ours if c["quantity"] in (ROCKING_QUANTITY,
                                                           TRANSITION_EIGENVALUES)])
    transition = _worst([c for c in ours if c["quantity"].startswith("transition_")
                         and c["quantity"] != TRANSITION_EIGENVALUES])
    gains = [c for c in ours if c["quantity"].startswith("lqr_gains")]
    text = []
    if blocks:
        text.append("Largest relative error of a derivative block (dqdd/dq, dqdd/dqd, "
                    "dqdd/dtau, dM/dq, dh/dq, dh/dqd) per model, over "
                    f"{len(der['states'])} reference configurations: " + ", ".join(
                        f"{m} {c['value']:.1e} ({c['where'].split(',')[0]}, against "
                        f"{c['details'].get('against', '?')}; bound {c['bound']:.0e})"
                        for m, c in blocks.items()) + ".")
    if rocking:
        text.append("Rocking frequencies from the eigenvalues of each model's locked "
                    "linearization, largest relative error to the closed form omega^2 = "
                    "M_t g d / (I_G,k + M_t (R - d)^2): " + ", ".join(
                        f"{m} {c['value']:.1e} ({c['where'].split(':')[0]})"
                        for m, c in rocking.items()) + ".")
    if transition:
        text.append("Contact engines' transition Jacobians against the exact variational flow, "
                    "the comparison nearest its bound per engine: " + ", ".join(
                        f"{m} {c['value']:.1e} ({c['where']}; bound {c['bound']:.0e})"
                        for m, c in transition.items()) + ".")
    if gains:
        text.append("LQR gains designed on each model against the exact model's (relative "
                    "Frobenius difference): " + ", ".join(
                        f"{c['where'].removeprefix('LQR gains of ').split(' against')[0]} "
                        f"{c['value']:.1e}" for c in gains) + ".")
    literal = _literal_text(der.get("rocking_paper_literal"))
    if literal:
        text.append(literal)
    return {"id": "derivatives", "title": "Derivatives: the linearization of the rolling dynamics",
            "verdict": (f"not shown: {len(failed)} derivatives check(s) fail ("
                        + ", ".join(failed) + ")") if failed else HOLDS,
            "evidence": " ".join(text),
            "figures": {"blocks": {m: c["value"] for m, c in blocks.items()},
                        "rocking": {m: c["value"] for m, c in rocking.items()}}}


class DerivativesFindings(FindingsPart):
    def collect(self, results: dict) -> list[dict]:
        found = derivatives_finding(results)
        return [found] if found else []


PART = DerivativesFindings()
