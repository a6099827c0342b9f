"""The known answers family's finding: where a model misses a closed form of
:mod:`crossval.known.cases`, and why (the sliding friction, the rocking of a compliant contact).

Every figure is read from the run's results, never typed in by hand.
"""

from __future__ import annotations

from crossval.families.base import FindingsPart
from crossval.families.common.results import checks_matching


def known_answers(results) -> dict | None:
    """Where a model misses a known answer (crossval.known.cases), and why."""
    cases = (results.get("known_answers") or {}).get("cases") or {}
    if not cases:
        return None
    worst: dict[str, tuple[float, str]] = {}
    for case, res in cases.items():
        for model, r in res["models"].items():
            if r["error"] > worst.get(model, (-1.0, ""))[0]:
                worst[model] = (r["error"], case)
    failed = [c for c in checks_matching(results, area="known") if not c["passed"]]
    text = ["Largest relative error to a closed form, per model: "
            + ", ".join(f"{m} {e:.1e} ({c})" for m, (e, c) in worst.items()) + "."]
    sl = cases.get("sliding")
    if sl and sl["models"]:  # no contact engine ran: nothing to say about sliding
        t_f, v_f = sl["expected"]["t_roll"], sl["expected"]["v_roll"]
        parts = []
        for m, r in sl["models"].items():
            t, v = r["measured"]["t_roll"], r["measured"]["v_roll"]
            parts.append(f"{m} rolls at {t * 1e3:.2f} ms ({(t - t_f) / t_f:+.1%}: a mean "
                         f"friction force of {t_f / t:.3f} mu N while sliding), v* "
                         f"{(v - v_f) / v_f:+.1e}")
        text.append(f"Sliding to rolling (Coulomb friction, formula t* = {t_f * 1e3:.0f} ms): "
                    + "; ".join(parts) + ". The speed after is fixed by the angular momentum "
                    "about the contact point whatever the friction law, so it holds everywhere; "
                    "the time to roll measures the friction force while sliding (the slip "
                    "needs a fixed friction impulse to vanish, so t* / t is the mean friction "
                    "over mu N): a regularised soft friction (MuJoCo's) stays below mu N, an "
                    "impulse solver can overshoot it.")
    rk = [cases[c] for c in ("rocking_1", "rocking_2") if c in cases and cases[c]["models"]]
    contact = sorted({m for r in rk for m, x in r["models"].items() if x["kind"] == "contact"})
    if contact:
        per = {m: max(r["models"][m]["error"] for r in rk if m in r["models"]) for m in contact}
        text.append("Rocking frequencies of the contact models: "
                    + ", ".join(f"{m} {e:.1e}" for m, e in per.items())
                    + " off the formula: a compliant contact sinks by its static penetration, "
                    "which shortens the lever R - d (the softer the contact, the larger).")
    return {"id": "known_answers", "title": "Known answers: where a model misses a closed form",
            "verdict": (f"{len(failed)} known-answer check(s) fail" if failed else
                        "every model meets every closed form within its row"),
            "evidence": " ".join(text), "figures": {m: {"error": e, "case": c}
                                                    for m, (e, c) in worst.items()}}


class KnownFindings(FindingsPart):
    def collect(self, results: dict) -> list[dict]:
        found = known_answers(results)
        return [found] if found else []


PART = KnownFindings()
