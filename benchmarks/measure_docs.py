"""Every measured number of README.md and docs/*.md, written by one command (not a test).

    python benchmarks/measure_docs.py --measure       measure, write the JSON and the page, then
                                                      rewrite the docs (several minutes)
    python benchmarks/measure_docs.py --update-docs   rewrite the docs from docs/measurements.json
                                                      (nothing measured)
    python benchmarks/measure_docs.py --render        re-render the blocks and docs/measurements.md
                                                      from the JSON's stored inputs, then the docs

``--measure`` copies the working tree (``git ls-files``, untracked files included, ignored ones
left out) into a scratch folder, makes a fresh virtual environment there and runs each command
as a newcomer does, each in a fresh process, timed by wall clock and by the CPU time of the
process and its children (``resource.getrusage``): the install, the first use with an empty
compile cache (``$CROSSVAL_CACHE_DIR``, :data:`crossval.foundations.native.CACHE_ENV`), then
``crossval run`` (twice: once with an empty cache, once with the compiled code built), the
three-engine run, ``--quick``, ``crossval oracle export``, ``crossval table``, a 20-case
sweep and the README's pytest command. The machine's yardstick, MuJoCo's raw ``mj_step`` rate
on the suite's model (:func:`bench_oracle.yardstick`), is measured in the same session before
and after, with the load average (``os.getloadavg``) and the hypervisor's steal share, so that
every timing can be read as a ratio to a reference measured beside it.

``docs/measurements.json`` holds ``machine``, ``values`` (KEY: value, unit, text, how),
``inputs`` (what the blocks are rendered from: the run's checks and the tolerance table) and
``blocks`` (NAME: markdown). In README.md and docs/*.md a measured number is written only as
``<!-- m:KEY -->TEXT<!-- /m -->`` and a generated block as ``<!-- block:NAME -->``, a newline,
the block, a newline, ``<!-- /block:NAME -->``; ``--update-docs`` rewrites them all and names
every KEY or NAME the JSON does not have (exit 1). Every block and ``docs/measurements.md`` is a
pure function of the JSON (:func:`render_blocks`, :func:`render_page`), so
tests/test_docs_measurements.py checks them without running anything.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

BENCH = Path(__file__).resolve().parent
ROOT = BENCH.parent
sys.path[:0] = [str(BENCH), str(ROOT)]

from _env import cpu_model, cpu_ticks, steal_share  # noqa: E402
from bench_commands import _children_cpu  # noqa: E402

from crossval.families.common.format import bound_text, fmt, ratio  # noqa: E402
from crossval.foundations.native import CACHE_ENV  # noqa: E402

JSON_PATH = ROOT / "docs" / "measurements.json"
PAGE_PATH = ROOT / "docs" / "measurements.md"
#: The packages whose versions the machine section lists (every engine's, then the numerics').
PACKAGES = ("crossval", "pin", "mujoco", "pybullet", "drake", "numpy", "scipy", "sympy",
            "matplotlib", "dask", "distributed", "pytest", "pytest-xdist")
SPAN = re.compile(r"<!-- m:([A-Za-z0-9_.-]+) -->(.*?)<!-- /m -->")
BLOCK = re.compile(r"<!-- block:([A-Za-z0-9_.-]+) -->\n(.*?)\n?<!-- /block:\1 -->", re.DOTALL)
#: The sweep of ``sweep_cases_per_s``.
SWEEP_CASES = 20
#: Where each check family's results are, for the checks table's caption.
PAGE_HEADER = ("# Measurements\n\nWritten by `python benchmarks/measure_docs.py --measure` from "
               "`docs/measurements.json`; do not edit by hand: tests/test_docs_measurements.py "
               "fails when this page, or a number or block in README.md and docs/*.md, differs "
               "from the JSON.")


# ---------------------------------------------------------------- formatting (pure)

def seconds_text(s: float) -> str:
    """A duration as the docs write it: "4.7 s" below 10 s, "64 s" below 120 s, else
    "3 min 51 s"."""
    if s < 10:
        return f"{s:.1f} s"
    if s < 120:
        return f"{s:.0f} s"
    m, r = divmod(round(s), 60)
    return f"{m} min {r} s"


def value(v: float, unit: str, how: str, text: str | None = None, **extra) -> dict:
    """One entry of ``values``: the number, its unit ("s", "GB", "cases/s", "steps/s" or ""),
    the text the docs show and how it was measured."""
    if text is None:
        text = {"s": seconds_text(v), "GB": f"{v:.1f} GB", "cases/s": f"{v:.2g} cases/s",
                "steps/s": f"{v / 1000:.1f}k steps/s"}.get(unit, f"{v:g}")
    return {"value": v, "unit": unit, "text": text, "how": how, **extra}


def _cell(c: dict) -> str:
    """One cell of the checks table: "value / bound" of the check nearest its bound."""
    b = bound_text(c)
    text = f"{fmt(c['value'])} / {b[3:] if b.startswith('<= ') else b}"
    r = ratio(c)
    if not r <= 1.0 or (c["expect_above"] and r == 1.0):
        return f"**FAIL** {text}"
    return text


def _worst(checks: list[dict]) -> dict[tuple[str, str, str], dict]:
    """{(area, quantity, engine): the check nearest its bound} (format.ratio, the report's
    measure)."""
    worst: dict[tuple[str, str, str], dict] = {}
    for c in checks:
        key = (c["area"], c["quantity"], c["engine"])
        if key not in worst or ratio(c) > ratio(worst[key]):
            worst[key] = c
    return worst


def render_checks_table(inputs: dict) -> str:
    """What is checked: one row per check area and quantity (first-seen order of the run's checks), one
    column per model (the run's order; "every model" for checks of the whole run), each cell
    the check nearest its bound as "value / bound" in the check's own units."""
    checks = inputs["checks"]
    worst = _worst(checks)
    rows = list(dict.fromkeys((c["area"], c["quantity"]) for c in checks))
    columns = [e for e in inputs["engines"] if any(k[2] == e for k in worst)]
    if any(k[2] == "*" for k in worst):
        columns.append("*")
    head = ["check", "area"] + [("every model" if e == "*" else e) for e in columns]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for area, q in rows:
        cells = [_cell(worst[(area, q, e)]) if (area, q, e) in worst else "" for e in columns]
        lines.append("| " + " | ".join([f"`{q}`", area, *cells]) + " |")
    n = len(checks)
    failed = sum(1 for c in checks if _cell(c).startswith("**FAIL**"))
    lines.append("")
    lines.append(f"{inputs['run']}: {n} checks, {n - failed} passed; each cell is the check "
                 "nearest its bound over every scenario, case and configuration (value / bound; "
                 "\"> bound\": the check demands a larger disagreement; bound 0: a count).")
    return "\n".join(lines)


def _md(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _run_worst(row: dict, checks: list[dict]) -> dict | None:
    """The check nearest its bound among the run's checks this tolerance row can have set:
    same quantity, bound and direction, and the row's engine (a "*" row: any engine)."""
    found = [c for c in checks if c["quantity"] == row["quantity"]
             and c["bound"] == row["bound"] and c["expect_above"] == (row["direction"] == "above")
             and row["engine"] in ("*", c["engine"])]
    return max(found, key=ratio) if found else None


def _headroom_text(bound: float, measured, above: bool) -> str:
    if measured is None or isinstance(measured, str) or bound == 0:
        return "-"
    if above:
        return f"{measured / bound:.3g}" if bound else "-"
    return f"{bound / measured:.3g}" if measured else "inf"


def render_tolerances(inputs: dict) -> str:
    """The whole tolerance table: quantity, case, engine, bound, its reason, the value it was
    set from (bound / measured; measured / bound for a bound the check must exceed), and the
    run's own nearest check with the same quantity, engine and bound (and its ratio)."""
    head = ["quantity", "case", "engine", "bound", "set from", "bound / set from", "this run",
            "bound / this run", "reason"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for t in inputs["tolerances"]:
        above = t["direction"] == "above"
        c = _run_worst(t, inputs["checks"])
        run_v = None if c is None else c["value"]
        bound = ("> " if above else "") + fmt(t["bound"])
        lines.append("| " + " | ".join([
            f"`{t['quantity']}`", t["case"], t["engine"], bound, fmt(t["measured"]),
            _headroom_text(t["bound"], t["measured"], above), fmt(run_v),
            _headroom_text(t["bound"], run_v, above), _md(t["reason"])]) + " |")
    lines.append("")
    lines.append(f"{len(inputs['tolerances'])} rows (crossval/checks/tolerances.py); \"this "
                 f"run\": {inputs['run']}, the check nearest the bound among those with the "
                 "row's quantity, engine and bound (\"-\": no check of that run uses the row).")
    return "\n".join(lines)


BLOCK_RENDERERS = {"checks_table": render_checks_table, "tolerances": render_tolerances}


def render_blocks(data: dict) -> dict[str, str]:
    """Every block, from the JSON's ``inputs`` only."""
    return {name: f(data["inputs"]) for name, f in BLOCK_RENDERERS.items()}


def render_page(data: dict) -> str:
    """docs/measurements.md: the machine, then one table of every value and how it was
    measured."""
    m = data["machine"]
    lines = [PAGE_HEADER, "", "## Machine", ""]
    lines += [f"- CPU: {m['cpu']}, {m['cores']} cores ({m['platform']})",
              f"- Python {m['python']}; " + ", ".join(f"{k} {v}" for k, v in m["versions"].items()),
              f"- date (UTC): {m['date']}; commit: {m['commit']}",
              "- load average (1, 5, 15 min) before: " + ", ".join(f"{x:.2f}" for x in
                                                                    m["load_before"])
              + "; after: " + ", ".join(f"{x:.2f}" for x in m["load_after"])
              + f"; {m['steal']} over the measurement",
              f"- {m['reference']}"]
    loads = [x for v in data["values"].values() for x in (v.get("load_1min") or [])]
    if loads:
        lines.append(f"- load average (1 min) at the start and end of each command: "
                     f"{min(loads):.1f}-{max(loads):.1f} on {m['cores']} cores; a wall time "
                     "grows with it, a CPU time and a ratio to the reference much less")
    lines += ["", "## Values", "", "| key | value | load (1 min) before, after | how |",
              "|---|---|---|---|"]
    for key, v in data["values"].items():
        load = v.get("load_1min")
        load_text = "-" if not load else f"{load[0]:.1f}, {load[1]:.1f}"
        lines.append(f"| `{key}` | {v['text']} | {load_text} | {_md(v['how'])} |")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- the docs' spans and blocks

def doc_files(root: Path = ROOT) -> list[Path]:
    """README.md and docs/*.md, the generated page left out."""
    return [root / "README.md"] + sorted(p for p in (root / "docs").glob("*.md")
                                         if p.name != PAGE_PATH.name)


def rewrite(text: str, data: dict) -> tuple[str, list[str]]:
    """``text`` with every span and block set from ``data``, and the unknown KEYs and NAMEs
    (left as they were)."""
    unknown: list[str] = []

    def span(m: re.Match) -> str:
        v = data["values"].get(m.group(1))
        if v is None:
            unknown.append(f"span {m.group(1)}")
            return m.group(0)
        return f"<!-- m:{m.group(1)} -->{v['text']}<!-- /m -->"

    def block(m: re.Match) -> str:
        b = data["blocks"].get(m.group(1))
        if b is None:
            unknown.append(f"block {m.group(1)}")
            return m.group(0)
        return f"<!-- block:{m.group(1)} -->\n{b}\n<!-- /block:{m.group(1)} -->"

    return SPAN.sub(span, BLOCK.sub(block, text)), unknown


def update_docs(data: dict, root: Path = ROOT) -> list[str]:
    """Rewrite README.md and docs/*.md from ``data``; one line per file changed or with an
    unknown KEY/NAME; the unknown ones start with "unknown"."""
    report = []
    for path in doc_files(root):
        if not path.is_file():
            continue
        old = path.read_text()
        new, unknown = rewrite(old, data)
        n_span, n_block = len(SPAN.findall(old)), len(BLOCK.findall(old))
        rel = path.relative_to(root)
        report += [f"unknown {u} in {rel}" for u in unknown]
        if new != old:
            path.write_text(new)
        report.append(f"{rel}: {n_span} spans, {n_block} blocks"
                      + (", rewritten" if new != old else ", already current"))
    return report


# ---------------------------------------------------------------- measuring

class Session:
    """A scratch copy of the working tree with a fresh venv, and the commands timed in it."""

    def __init__(self, work: Path):
        self.work, self.src = work, work / "src"
        self.venv = self.src / ".venv"
        self.cache = work / "cache"
        self.loads: dict[str, list[float]] = {}

    def env(self, cache: Path | None = None) -> dict:
        env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}
        env["PATH"] = f"{self.venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
        env[CACHE_ENV] = str(cache or self.cache)
        return env

    def timed(self, cmd: list[str], label: str, cache: Path | None = None, ok=(0,),
              cwd: Path | None = None) -> tuple[float, float, subprocess.CompletedProcess]:
        """(wall s, CPU s of the process and its children, the finished process)."""
        print(f"  {label}: {' '.join(cmd)}", file=sys.stderr, flush=True)
        load0, cpu0, t0 = os.getloadavg()[0], _children_cpu(), time.perf_counter()
        r = subprocess.run(cmd, cwd=cwd or self.work, env=self.env(cache), capture_output=True,
                           text=True)
        wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
        self.loads[label] = [round(load0, 2), round(os.getloadavg()[0], 2)]
        if r.returncode not in ok:
            raise SystemExit(f"{label}: {' '.join(cmd)} exited {r.returncode}: "
                             f"{(r.stderr or r.stdout).strip()[-800:]}")
        print(f"    {wall:.1f} s wall, {cpu:.1f} s CPU", file=sys.stderr, flush=True)
        return wall, cpu, r

    def bin(self, name: str) -> str:
        return str(self.venv / "bin" / name)

    def copy_tree(self) -> None:
        files = subprocess.run(["git", "ls-files", "-z", "-co", "--exclude-standard"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.split("\0")
        for rel in filter(None, files):
            src = ROOT / rel
            if src.is_file() and not rel.startswith(("mutants/", ".mutation-work/")):
                dst = self.src / rel
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, dst)

    def yardstick(self) -> float:
        code = (f"import sys; sys.path.insert(0, {str(self.src / 'benchmarks')!r}); "
                "from bench_oracle import yardstick; print(yardstick())")
        r = subprocess.run([self.bin("python"), "-c", code], env=self.env(), capture_output=True,
                           text=True, check=True)
        return float(r.stdout.strip().splitlines()[-1])

    def versions(self) -> dict:
        code = ("import importlib.metadata as md, json; out = {}\n"
                f"for p in {PACKAGES!r}:\n"
                "    try: out[p] = md.version(p)\n"
                "    except md.PackageNotFoundError: out[p] = 'absent'\n"
                "print(json.dumps(out))")
        r = subprocess.run([self.bin("python"), "-c", code], env=self.env(), capture_output=True,
                           text=True, check=True)
        return json.loads(r.stdout)


def _disk_gb(folder: Path) -> float:
    total = 0
    for dirpath, _, names in os.walk(folder):
        for n in names:
            try:
                total += os.lstat(os.path.join(dirpath, n)).st_blocks * 512
            except OSError:
                pass
    return total / 1e9


def measure_install(s: Session) -> dict:
    """install_s, venv_size_gb, compile_s, first_run_s."""
    base = getattr(sys, "_base_executable", None) or sys.executable
    s.copy_tree()
    t0 = time.perf_counter()
    s.timed([base, "-m", "venv", str(s.venv)], "venv", cwd=s.src)
    w, _, _ = s.timed([s.bin("pip"), "install", "-q", "-e", "."], "install", cwd=s.src)
    install = time.perf_counter() - t0
    out = {"install_s": value(install, "s", "python3 -m venv .venv && .venv/bin/pip install -q "
                              "-e . in a copy of the working tree; wheels from the machine's "
                              "local index, pip's cache warm (no download)")}
    out["venv_size_gb"] = value(_disk_gb(s.venv), "GB", "disk usage of that .venv right after "
                                "the install (GB = 1e9 bytes)")
    empty = s.work / "cache-empty-compile"
    w, _, _ = s.timed([s.bin("python"), "-c", "from crossval.engines.native import library; "
                       "library()"], "compile", cache=empty)
    out["compile_s"] = value(w, "s", "a fresh process that builds the exact rolling reference "
                             "(crossval.engines.native.library()) with an empty compile cache "
                             f"(${CACHE_ENV})")
    w, _, _ = s.timed([s.bin("crossval"), "run", "--out", str(s.work / "out-first")],
                      "first run", cache=s.cache, ok=(0, 1))
    out["first_run_s"] = value(w, "s", "the first crossval run after the install, with an empty "
                               "compile cache (the compile overlaps the jobs that need none)")
    return out


def measure_commands(s: Session) -> tuple[dict, dict]:
    """run_s, run_cpu_s, checks_total, checks_passed, run_three_engines_s, quick_s, export_s,
    table_s, sweep_cases_per_s; and the run's results.json."""
    out = {}
    run_dir = s.work / "out-run"
    w, cpu, _ = s.timed([s.bin("crossval"), "run", "--out", str(run_dir)], "run", ok=(0, 1))
    how = "crossval run (every engine, --jobs 2, the default), the compiled code built"
    out["run_s"] = value(w, "s", how + ": wall")
    out["run_cpu_s"] = value(cpu, "s", how + ": CPU time of the process and its children")
    results = json.loads((run_dir / "results.json").read_text())
    total = results["summary"]["total"]
    out["checks_total"] = value(total["passed"] + total["failed"], "", "checks of that run "
                                "(results.json summary)")
    out["checks_passed"] = value(total["passed"], "", "checks of that run that passed")
    w, _, _ = s.timed([s.bin("crossval"), "run", "--engines", "pinocchio", "mujoco", "pybullet",
                       "--out", str(s.work / "out-three")], "three engines", ok=(0, 1))
    out["run_three_engines_s"] = value(w, "s", "crossval run --engines pinocchio mujoco pybullet")
    w, _, _ = s.timed([s.bin("crossval"), "run", "--quick", "--out", str(s.work / "out-quick")],
                      "quick", ok=(0, 1))
    out["quick_s"] = value(w, "s", "crossval run --quick")
    w, _, _ = s.timed([s.bin("crossval"), "oracle", "export", str(s.work / "oracle")], "export")
    out["export_s"] = value(w, "s", "crossval oracle export DIR (paper preset)")
    w, _, _ = s.timed([s.bin("crossval"), "table"], "table", ok=(0, 1))
    out["table_s"] = value(w, "s", "crossval table")
    w, _, _ = s.timed([s.bin("crossval"), "sweep", "-n", str(SWEEP_CASES), "--out",
                       str(s.work / "out-sweep")], "sweep", ok=(0, 1))
    out["sweep_cases_per_s"] = value(SWEEP_CASES / w, "cases/s", f"crossval sweep -n "
                                     f"{SWEEP_CASES} (a local Dask cluster of 2 workers, the "
                                     "default; its start-up included): cases / wall")
    return out, results


PYTEST_SUMMARY = re.compile(r"=+ (.*?) in ([\d.]+)s")


def measure_pytest(s: Session) -> dict:
    """pytest_s, pytest_passed, pytest_skipped: the README's test command after its install."""
    s.timed([s.bin("pip"), "install", "-q", "-e", ".[test]"], "test extra", cwd=s.src)
    w, _, r = s.timed([s.bin("python"), "-m", "pytest"], "pytest", cwd=s.src, ok=(0, 1))
    found = PYTEST_SUMMARY.findall(r.stdout)
    counts = dict((k, int(n)) for n, k in re.findall(r"(\d+) (\w+)", found[-1][0])) if found else {}
    how = (".venv/bin/python -m pytest in that copy (the README's test command, its install "
           "not timed; two xdist workers, the compiled code built)")
    out = {"pytest_s": value(w, "s", how + ": wall"),
           "pytest_passed": value(counts.get("passed", 0), "", how + ": tests passed"),
           "pytest_skipped": value(counts.get("skipped", 0), "", how + ": tests skipped")}
    if counts.get("failed") or counts.get("error") or counts.get("errors"):
        out["pytest_passed"]["how"] += f" ({found[-1][0]})"
        failures = [ln for ln in r.stdout.splitlines() if ln.startswith(("FAILED ", "ERROR "))]
        out["pytest_passed"]["failures"] = failures
        print("\n".join(failures), file=sys.stderr, flush=True)
    return out


def _commit() -> str:
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "not a git checkout"
    return head + (" with uncommitted changes (the working tree was measured)" if dirty else "")


def _inputs(results: dict) -> dict:
    keep = ("area", "quantity", "engine", "where", "value", "bound", "expect_above")
    versions = results.get("versions", {})
    run = ("crossval run, " + ", ".join(f"{k} {versions[k]}" for k in
                                        ("pinocchio", "mujoco", "pybullet", "drake")
                                        if k in versions)
           + f" ({results['options']['preset']} preset, seed {results['options']['seed']})")
    return {"run": run, "engines": list(results["engines"]),
            "checks": [{k: c[k] for k in keep} for c in results["checks"]],
            "tolerances": [{k: t[k] for k in ("quantity", "case", "engine", "bound", "direction",
                                              "measured", "reason")}
                           for t in results["tolerances"]]}


def measure(work: Path) -> dict:
    """Every value, in one session in ``work``."""
    s = Session(work)
    load_before, ticks = list(os.getloadavg()), cpu_ticks()
    values = measure_install(s)
    ref_before = s.yardstick()
    commands, results = measure_commands(s)
    values.update(commands)
    values.update(measure_pytest(s))
    ref_after = s.yardstick()
    values["reference_steps_per_s"] = value(
        (ref_before + ref_after) / 2, "steps/s", "MuJoCo's raw mj_step rate on the paper model "
        f"(benchmarks/bench_oracle.py, best of 3 x 20000 steps), the mean of "
        f"{ref_before:,.0f} before the crossval commands and {ref_after:,.0f} after pytest, in the "
        "same measurement: the reference to divide the timings by")
    for v in values.values():
        v.setdefault("load_1min", None)
    for key, label in (("compile_s", "compile"), ("first_run_s", "first run"), ("run_s", "run"),
                       ("run_three_engines_s", "three engines"), ("quick_s", "quick"),
                       ("export_s", "export"), ("table_s", "table"), ("pytest_s", "pytest"),
                       ("sweep_cases_per_s", "sweep"), ("install_s", "install")):
        values[key]["load_1min"] = s.loads.get(label)
    machine = {"cpu": cpu_model(), "cores": os.cpu_count(), "platform": platform.platform(),
               "python": platform.python_version(), "versions": s.versions(),
               "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M"),
               "commit": _commit(), "load_before": [round(x, 2) for x in load_before],
               "load_after": [round(x, 2) for x in os.getloadavg()],
               "steal": steal_share(ticks, cpu_ticks()),
               "reference": f"reference: MuJoCo raw mj_step {ref_before:,.0f} steps/s before the "
                            f"commands, {ref_after:,.0f} after"}
    data = {"machine": machine, "values": values, "inputs": _inputs(results)}
    data["blocks"] = render_blocks(data)
    return data


def write(data: dict) -> None:
    JSON_PATH.write_text(json.dumps(data, indent=1, sort_keys=False, allow_nan=False) + "\n")
    PAGE_PATH.write_text(render_page(data))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--measure", action="store_true", help="measure (several minutes), write "
                      "the JSON and the page, then update the docs")
    mode.add_argument("--update-docs", action="store_true", help="rewrite the docs' spans and "
                      "blocks from docs/measurements.json")
    mode.add_argument("--render", action="store_true", help="re-render the blocks and the page "
                      "from the JSON's inputs, then update the docs")
    ap.add_argument("--keep", action="store_true", help="keep the scratch folder (--measure)")
    args = ap.parse_args(argv)
    if args.measure:
        work = Path(tempfile.mkdtemp(prefix="crossval-measure-"))
        try:
            data = measure(work)
        finally:
            if not args.keep:
                shutil.rmtree(work, ignore_errors=True)
        write(data)
    else:
        if not JSON_PATH.is_file():
            print(f"measure_docs: {JSON_PATH} is missing: run --measure first", file=sys.stderr)
            return 2
        data = json.loads(JSON_PATH.read_text())
        if args.render:
            data["blocks"] = render_blocks(data)
            write(data)
    report = update_docs(data)
    print("\n".join(report))
    return 1 if any(line.startswith("unknown") for line in report) else 0


if __name__ == "__main__":
    sys.exit(main())
