"""The paper's Table 1 family's report part: the section of the table's cells (the paper's value,
the computed one, reproduced or not, why) and its text, the first screen's count of the cells
reproduced, its sentence of the verdict and the meaning of its area. ``results["table1"]``: the
computed table (:func:`crossval.studies.table1.cells`), None when not computed (``--quick``)."""

from __future__ import annotations

from crossval.families.base import ReportPart, ReportSummary
from crossval.studies.table1 import cells as table1_cells
from crossval.studies.table1 import format_table as table1_format


def table1_counts(rows: list[dict]) -> dict | None:
    """Reproduced and not-reproduced cells of Table 1's rows (None without a table)."""
    if not rows:
        return None
    verdicts = [c["verdict"] for c in rows]
    n_ok = sum(v == "reproduced" for v in verdicts)
    return {"reproduced": n_ok, "not_reproduced": len(verdicts) - n_ok, "total": len(verdicts)}


def table1_settings(table: dict) -> list[tuple[str, str]]:
    """(setting, value) of the computation: seed, samples, the robot preset, the versions."""
    meta = table.get("meta", {})
    names = (("seed", "seed"), ("n_samples", "configurations sampled"), ("python", "Python"),
             ("numpy", "numpy"), ("scipy", "scipy"))
    out = [(label, str(meta[k])) for k, label in names if k in meta]
    preset = (meta.get("params") or {}).get("name")
    return out + ([("robot preset", str(preset))] if preset else [])


def table1_notes(text: str) -> list[str]:
    """The lines of the table's text after its header, its cells and its not-reproduced
    reasons (the blocks the cells table and its reason column already show): the readings,
    the engines' cross-check and the prototype's variants."""
    blocks = text.split("\n\n")
    return [line for block in blocks[3:] for line in block.splitlines() if line.strip()]


class Table1Report(ReportPart):
    anchor = "table1"
    title = "Table 1: the paper's comparison, computed"
    template = "table1.html.j2"

    def section(self, results: dict, svgs: dict | None = None) -> dict | None:
        """The table's cells (once), its settings as a table, and the notes its text adds below
        the cells (the readings, the engines' cross-check, the prototype's variants); none of
        them when it was not computed."""
        table = results.get("table1")
        return {"table1_rows": table1_cells(table) if table else [],
                "table1_settings": table1_settings(table) if table else [],
                "table1_notes": table1_notes(table1_format(table)) if table else []}

    def summary(self, results: dict) -> ReportSummary:
        """The cells reproduced, as a row under the per-area counts and a sentence."""
        table = results.get("table1")
        t1 = table1_counts(table1_cells(table) if table else [])
        rows, verdict = [], ""
        if t1:
            rows = [{"label": "Table 1 cells", "href": f"#{self.anchor}",
                     "text": f"{t1['reproduced']} reproduced, {t1['not_reproduced']} not "
                             f"reproduced (of {t1['total']})",
                     "meaning": "findings on the paper, not pass/fail of the engines",
                     "severity": "near" if t1["not_reproduced"] else "pass"}]
            verdict = (f"The paper's Table 1: {t1['reproduced']} of {t1['total']} cells "
                       f"reproduced, {t1['not_reproduced']} not.")
        return ReportSummary(
            verdict=verdict, rows=rows, quick="no Table 1",
            areas={"table1": "the engines' cross-check of the Table 1 geometry"})

    def links(self, finding: dict, results: dict) -> list[tuple[str, str]]:
        """Table 1 for its own findings (an id or title naming it)."""
        if "table1" in finding.get("id", "") or "Table 1" in finding.get("title", ""):
            return [("Table 1", f"#{self.anchor}")]
        return []


PART = Table1Report()
