"""The mass matrix, bias and gravity family's report part: the section of the matrices' checks
with the heat map of each engine's entry-wise M(q) difference, the quantities of the first
screen's agreement table, and the links of the mass-matrix findings.

``crossval run`` draws the heat map while its pool works (:func:`heatmap_svgs`) and hands it to
the report under :data:`HEATMAP_SVG`; the report draws it when it is not given.
"""

from __future__ import annotations

import json

from markupsafe import Markup

from crossval.families.base import ReportPart, ReportSummary
from crossval.families.common.format import fmt
from crossval.families.matrices import figures

#: The key of ``svgs`` for the heat map drawn before the report.
HEATMAP_SVG = "(heatmap figure)"


def heatmap_svgs(entrywise_max_abs: dict) -> dict:
    """{HEATMAP_SVG: the heat map} of the matrices' ``entrywise_max_abs`` ({engine: 9 x 9 worst
    |M_engine - M_reference| over the configurations}), as the report draws it; {} for none."""
    if not entrywise_max_abs:
        return {}
    return {HEATMAP_SVG: figures.heatmap_figure(entrywise_max_abs)}


class MatricesReport(ReportPart):
    anchor = "matrices"
    title = "M(q), V, G against the hand-derived Lagrangian"
    template = "matrices.html.j2"
    agreement = ("mass_matrix", "bias", "gravity")

    def figures(self, results: dict, svgs: dict) -> dict:
        heat = (results.get("matrices") or {}).get("entrywise_max_abs")
        if not heat or HEATMAP_SVG in svgs:
            return {}
        return {HEATMAP_SVG: (figures.heatmap_figure, (heat,))}

    def section(self, results: dict, svgs: dict | None = None) -> dict | None:
        """The matrices' checks (engine, quantity, value, bound, where), the number of
        configurations, the heat map ("" without one) and the literal Eq. 22-24 variant's least
        relative difference from each engine (a percentage)."""
        mat = results.get("matrices")
        if mat is None:
            return None
        svgs = svgs or {}
        return {
            "matrix_rows": [{"engine": c["engine"], "quantity": c["quantity"],
                             "value": fmt(c["value"]), "bound": fmt(c["bound"]),
                             "severity": c["severity"], "where": c["where"]}
                            for c in results["checks"] if c["area"] == "matrices"],
            "matrix_n": mat["n_configs"],
            "heatmap_svg": Markup(svgs.get(HEATMAP_SVG, "")),
            "literal": {k: f"{v:.1%}" for k, v in mat["paper_literal_min_rel"].items()},
        }

    def summary(self, results: dict) -> ReportSummary:
        mat = results.get("matrices")
        return ReportSummary(quick=f"{mat['n_configs']} configurations" if mat else "")

    def links(self, finding: dict, results: dict) -> list[tuple[str, str]]:
        """The matrices for a finding on the mass matrix or the paper's literal equations."""
        text = json.dumps(finding.get("figures", {})) + " " + finding.get("evidence", "")
        if "paper_literal" in text or "mass matrix" in text.lower():
            return [("mass matrices", f"#{self.anchor}")]
        return []


PART = MatricesReport()
