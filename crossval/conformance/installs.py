"""What installing each outside library costs: time and size, measured, and the CI budget.

``python -m crossval.conformance.installs DIST==VERSION ...`` installs each distribution on its
own into a fresh folder (``pip install --target DIR DIST==VERSION``, the index pip is configured
with), times it (wall clock, s) and sums the files each installed distribution's ``RECORD``
lists (MB = 1e6 bytes), then writes the figures into :data:`INSTALLS` (``installs.json``), which
``crossval conformance`` and its page read. ``beyond_crossval_mb`` leaves out the distributions
crossval itself already requires (numpy, scipy, ...): what a CI job that has crossval installed
adds. A library is run in CI when both its time and that size are within :data:`CI_BUDGET`;
a heavier one is run by the ``conformance``-marked test, and its last measured result is the
one recorded in ``measured.json``.
"""

from __future__ import annotations

import csv
import datetime as _dt
import importlib.metadata as md
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from crossval.errors import DataFileError

#: The measured install figures (written by :func:`main`).
INSTALLS = Path(__file__).with_name("installs.json")
#: A library is installed in CI's conformance job when within both: wall time (s) of its
#: ``pip install`` and the size (MB) it adds to an environment that has crossval. CI's job
#: (90 minutes, 2 cores) spends about 10 on the suite: two minutes and 350 MB a library keep
#: the libraries' installs a small part of it (crossval's own install is about 1.5 GB).
CI_BUDGET = {"seconds": 120.0, "size_mb": 350.0}


def normalise(name: str) -> str:
    """A distribution name as pip compares them (PEP 503: lower case, runs of -_. as -)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def crossval_requirements() -> set[str]:
    """The normalised names of every distribution crossval requires (its extras aside),
    followed through the installed distributions' own requirements."""
    seen: set[str] = set()
    todo = ["crossval"]
    while todo:
        name = todo.pop()
        try:
            reqs = md.requires(name) or []
        except md.PackageNotFoundError:
            continue
        for r in reqs:
            if "extra ==" in r:
                continue
            dep = normalise(re.split(r"[\s;<>=!~\[(]", r.strip(), maxsplit=1)[0])
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return seen


def _record_size(dist_info: Path) -> int:
    """Bytes of the files a distribution's RECORD lists (those present)."""
    total = 0
    root = dist_info.parent
    with open(dist_info / "RECORD", newline="") as f:
        for row in csv.reader(f):
            if row and (root / row[0]).is_file():
                total += (root / row[0]).stat().st_size
    return total


def measure(spec: str) -> dict:
    """Install ``spec`` (``DIST==VERSION``) into a fresh folder and measure it (module
    docstring)."""
    target = Path(tempfile.mkdtemp(prefix="crossval-install-"))
    try:
        command = [sys.executable, "-m", "pip", "install", "--quiet", "--target", str(target),
                   spec]
        start = time.perf_counter()
        subprocess.run(command, check=True)
        seconds = time.perf_counter() - start
        have = crossval_requirements()
        brings = []
        for info in sorted(target.glob("*.dist-info")):
            meta = md.Distribution.at(info).metadata
            brings.append({"name": meta["Name"], "version": meta["Version"],
                           "size_mb": round(_record_size(info) / 1e6, 1),
                           "crossval_requires": normalise(meta["Name"]) in have})
    finally:
        shutil.rmtree(target, ignore_errors=True)
    total = sum(b["size_mb"] for b in brings)
    beyond = sum(b["size_mb"] for b in brings if not b["crossval_requires"])
    return {"spec": spec, "command": "pip install --target DIR " + spec,
            "seconds": round(seconds, 1), "size_mb": round(total, 1),
            "beyond_crossval_mb": round(beyond, 1), "brings": brings}


def load(path: Path = INSTALLS) -> dict:
    """The recorded figures: {"budget", "measured_on", "libraries": {distribution: entry}}
    ({} of libraries when nothing was measured)."""
    if not path.exists():
        return {"budget": CI_BUDGET, "libraries": {}}
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise DataFileError(f"{path}: not JSON ({exc.msg}, line {exc.lineno})") from None


def in_ci_budget(entry: dict | None, budget: dict = CI_BUDGET) -> bool | None:
    """Whether a measured install is within the CI budget (None: not measured)."""
    if not entry:
        return None
    return entry["seconds"] <= budget["seconds"] and entry["beyond_crossval_mb"] <= budget["size_mb"]


def main(argv: list[str] | None = None) -> int:
    specs = sys.argv[1:] if argv is None else argv
    doc = load()
    doc["budget"] = CI_BUDGET
    doc["measured_on"] = {"date": _dt.date.today().isoformat(), "python": platform.python_version(),
                          "platform": platform.platform(), "pip": md.version("pip"),
                          "load_average": os.getloadavg()[0]}
    for spec in specs:
        entry = measure(spec)
        doc["libraries"][spec.split("==")[0]] = entry
        print(f"{spec}: {entry['seconds']} s, {entry['size_mb']} MB "
              f"({entry['beyond_crossval_mb']} MB beyond crossval's own requirements)")
    INSTALLS.write_text(json.dumps(doc, indent=1) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())


def install_table(doc: dict | None = None) -> str:
    """The recorded install figures as a Markdown table with its provenance line (the
    READMEs' block)."""
    doc = load() if doc is None else doc
    on = doc.get("measured_on", {})
    budget = doc["budget"]
    lines = [f"Measured {on.get('date', '?')} (Python {on.get('python', '?')}, pip "
             f"{on.get('pip', '?')}, {on.get('platform', '?')}"
             + (f", load average {on['load_average']:.1f}" if "load_average" in on else "")
             + f"); CI budget {budget['seconds']:g} s and {budget['size_mb']:g} MB beyond "
             "crossval's own requirements:", "",
             "| distribution | install time | size | beyond crossval | in CI | brings |",
             "|---|---|---|---|---|---|"]
    for name, e in doc["libraries"].items():
        brings = ", ".join(f"{b['name']} {b['version']} ({b['size_mb']:g} MB"
                           + (", crossval has it" if b["crossval_requires"] else "") + ")"
                           for b in e["brings"] if normalise(b["name"]) != normalise(name))
        lines.append(f"| {e['spec']} | {e['seconds']:g} s | {e['size_mb']:g} MB | "
                     f"{e['beyond_crossval_mb']:g} MB | "
                     f"{'yes' if in_ci_budget(e, budget) else 'no (the marked test)'} | "
                     f"{brings or 'nothing else'} |")
    return "\n".join(lines) + "\n"
