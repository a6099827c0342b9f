"""The finding per library of ``crossval conformance``, generated from its results: the
convention measured against the documented one, what agrees with the reference, what differs
and the oracle's likely cause in its own words.

Each sentence rests on the JSON entry of :func:`crossval.conformance.run.library_record` only:
a representation's ``measured`` and ``documented``, and each check's status, value, bound,
grade and diagnosis.
"""

from __future__ import annotations

import re


def _g(x) -> str:
    return f"{x:.2g}"


def ratio(c: dict) -> float:
    """A check's value over its bound (0 for a zero value on a zero bound)."""
    if c["bound"] > 0:
        return c["value"] / c["bound"]
    return 0.0 if c["value"] <= 0 else float("inf")


def grades(checks) -> str:
    """The trajectory grades of ``checks``, tightest tier first, "none" last, with their
    counts: "contact (2), none (1)" ("" when none is graded)."""
    from crossval.grading.tiers import TIERS

    got = [c["grade"] for c in checks if c.get("grade")]
    order = [*TIERS, "none"]
    ranked = sorted(set(got), key=lambda g: order.index(g) if g in order else len(order))
    return ", ".join(f"{g} ({got.count(g)})" if got.count(g) > 1 else g for g in ranked)


def cause(diagnosis: str) -> str:
    """The likely cause's first clause (up to the first "; "): the words the finding quotes."""
    return (diagnosis or "no recognised pattern").split("; ")[0]


def _family(text: str) -> str:
    """A cause without its figures in parentheses (failures grouped by it)."""
    return re.sub(r"\s*\([^)]*\)", "", text).strip()


def convention_sentence(reps: list[dict]) -> str:
    """Measured against documented, per representation."""
    same = [r for r in reps if r["measured"] == r["documented"]]
    parts = [f"{r['documented']} ({r['label']}{', default' if r['default'] else ''})"
             for r in reps]
    if len(same) == len(reps):
        n = len(reps)
        others = [e for r in reps for k, e in (r.get("errors") or {}).items()
                  if k != r["measured"]]
        margin = (f"; every other velocity map misses the reference M by {min(others):.0%} or "
                  "more" if others else "")
        return ("Velocity representation measured as documented"
                + (f" in each of its {n}: " if n > 1 else ": ") + ", ".join(parts) + margin
                + ".")
    out = []
    for r in reps:
        if r["measured"] == r["documented"]:
            continue
        errs = r.get("errors") or {}
        best = min(errs, key=errs.get) if errs else None
        closest = f" (closest: {best}, M off by {_g(errs[best])})" if best else ""
        out.append(f"{r['label']} is documented as {r['documented']} but measured as "
                   f"{r['measured']}{closest}")
    return "Velocity representation: " + "; ".join(out) + "."


def agree_sentence(reps: list[dict]) -> str:
    """The checks that passed in every representation that ran them, with the worst value."""
    by_name: dict[str, list[dict]] = {}
    for r in reps:
        for c in r["checks"]:
            by_name.setdefault(c["name"], []).append(c)
    passed = {n: cs for n, cs in by_name.items() if all(c["status"] == "pass" for c in cs)}
    if not passed:
        return "No check agrees with the reference."
    w = max((c for cs in passed.values() for c in cs), key=ratio)
    where = " in every representation" if len(reps) > 1 else ""
    graded = grades([c for cs in passed.values() for c in cs])
    graded = f"; trajectories graded {graded}" if graded else ""
    return (f"Agrees with the reference{where}: {', '.join(passed)} ({len(passed)} of "
            f"{len(by_name)} checks; closest to its bound: {w['name']}, {_g(w['value'])} "
            f"against {w['bound']:.0e}{graded}).")


def differ_sentences(reps: list[dict]) -> list[str]:
    """The failed checks, grouped by likely cause: names, representations, worst value, grade,
    and the cause in the oracle's words."""
    groups: dict[str, list[tuple[dict, dict]]] = {}
    for r in reps:
        for c in r["checks"]:
            if c["status"] == "fail":
                groups.setdefault(_family(cause(c["diagnosis"])), []).append((r, c))
    out = []
    for pairs in groups.values():
        r, w = max(pairs, key=lambda rc: ratio(rc[1]))
        names = list(dict.fromkeys(c["name"] for _, c in pairs))
        where = sorted({rr["representation"] for rr, _ in pairs})
        in_rep = f" ({', '.join(where)})" if len(reps) > 1 else ""
        graded = grades([c for _, c in pairs])
        graded = f", graded {graded}" if graded else ""
        tier = f" at tier {w['tier']}" if w["tier"] else ""
        out.append(f"Differs: {', '.join(names)}{in_rep} fail{'s' if len(names) == 1 else ''}"
                   f"{tier} (worst {_g(w['value'])} > {w['bound']:.0e}{graded}); likely "
                   f"cause: {cause(w['diagnosis'])}.")
    return out


def finding(doc: dict, notes=()) -> list[str]:
    """The finding's sentences for one library's entry (module docstring)."""
    if doc["status"] == "not installed":
        return [f"Not installed here: {doc['install']}."]
    if doc["status"] == "error":
        return [f"The adapter raised: {doc['error']}."]
    reps = doc["representations"]
    out = [convention_sentence(reps), agree_sentence(reps), *differ_sentences(reps)]
    skipped = sorted({c["name"] for r in reps for c in r["checks"] if c["status"] == "skip"})
    if skipped:
        out.append(f"Skipped: {', '.join(skipped)}.")
    not_offered = [c for c in ("simulate", "known", "closed_loop") if c not in doc["can"]]
    if not_offered:
        out.append("Not offered by the adapter: " + ", ".join(not_offered).replace("_", " ")
                   + ".")
    return out + [n[0].upper() + n[1:] + ("" if n.endswith(".") else ".") for n in notes]
