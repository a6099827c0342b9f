"""The planted physics bugs family's report part: the section of the mutation scores (each
planted bug, caught or missed or not run, its first failing check; and the recorded score of
mutation testing of the checking code), its sentence of the verdict and the meaning of its
area. ``results["mutations"]``: one row per planted bug ({"name", "description", "caught",
"failing", "checks_run", "skipped"}); ``results["checking_code_mutation"]``: the recorded
score or None."""

from __future__ import annotations

from crossval.families.base import ReportPart, ReportSummary


def mutation_counts(results: dict) -> dict:
    """The planted bugs caught, those planted (run) and those not run (an engine missing)."""
    ran = [m for m in results["mutations"] if not m.get("skipped")]
    return {"caught": sum(bool(m["caught"]) for m in ran), "planted": len(ran),
            "not_run": len(results["mutations"]) - len(ran)}


class PlantedBugsReport(ReportPart):
    anchor = "mutations"
    title = "Mutation scores: planted bugs the checks must catch, and the checks' own"
    template = "mutations.html.j2"

    def section(self, results: dict, svgs: dict | None = None) -> dict | None:
        """Each planted bug's row, the checking code's score, the run's date."""
        if "mutations" not in results:
            return None
        return {
            "mutations": [{"name": m["name"], "description": m["description"],
                           "caught": "caught" if m["caught"] else (
                               "NOT RUN: " + m["skipped"] if m.get("skipped") else "MISSED"),
                           "first": (m["failing"] or ["-"])[0], "n_failing": len(m["failing"]),
                           "checks_run": m["checks_run"]} for m in results["mutations"]],
            "checking_mutation": results.get("checking_code_mutation"),
            "created": results["created"],
        }

    def summary(self, results: dict) -> ReportSummary:
        """The bugs caught, in the per-area table and a sentence of the verdict."""
        if "mutations" not in results:
            return ReportSummary()
        mut = mutation_counts(results)
        meaning = f"{mut['caught']}/{mut['planted']} planted physics bugs caught"
        if mut["not_run"]:
            meaning += f" ({mut['not_run']} not run: engine missing)"
        verdict = (f"The checks caught {mut['caught']} of {mut['planted']} planted physics "
                   "bugs." if mut["planted"] else "")
        return ReportSummary(verdict=verdict, areas={"mutations": meaning})


PART = PlantedBugsReport()
