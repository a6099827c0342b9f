"""The Table 1 family's finding: the cells of the paper's Table 1 that its own numbers do not
reproduce (:mod:`crossval.studies.table1`), each with the reason."""

from __future__ import annotations

from crossval.families.base import FindingsPart


def table1(results) -> dict | None:
    table = results.get("table1")
    if not table:
        return None
    from crossval.studies.table1 import cells

    bad = [c for c in cells(table) if c["verdict"] != "reproduced"]
    n = len(cells(table))
    return {"id": "table1", "title": "Table 1 cells not reproduced",
            "verdict": f"{len(bad)} of {n} cells not reproduced",
            "evidence": " ".join(f"{c['design']} / {c['cell']}: paper {c['paper']}, computed "
                                 f"{c['computed']}: {c['reason']}." for c in bad) or "Every cell reproduced.",
            "figures": {"not_reproduced": bad}}


class Table1Findings(FindingsPart):
    def collect(self, results: dict) -> list[dict]:
        found = table1(results)
        return [found] if found else []


PART = Table1Findings()
