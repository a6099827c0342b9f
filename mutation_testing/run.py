"""Mutation testing of crossval's checking code: run mutmut, score, explain survivors.

    python mutation_testing/run.py            # fresh run (removes mutants/), writes mutation_testing/result.json
                                      # and mutation_testing/RESULT.md; exit 1 if the score is below the
                                      # target or a survivor is unexplained
    python mutation_testing/run.py --collect  # re-score an existing mutants/ run without running again
    python mutation_testing/run.py --rerun-survivors   # after adding tests: run only the mutants that
                                      # survived (or had no tests) in mutants/ again, re-score
    python mutation_testing/run.py --package crossval/closedloop [--package ...]
                                      # one package of the whole package's run (below)
    python mutation_testing/run.py --all      # every package whose record is missing, stale
                                      # (its modules' source, module list or test list
                                      # changed) or not met, each incrementally where its copy
                                      # has a run; the packages up to date are skipped
    python mutation_testing/run.py --packages # the table of every package's last run, exit 1 when one
                                      # is below the target, has an unexplained survivor or
                                      # has not been run

The checking core (``[tool.mutmut] only_mutate``) is one run. The rest of ``crossval/`` is run a
package at a time (``mutation_testing/packages.toml`` names the packages and, for each, the tests that
run against its mutants): each package in a copy of the working tree of its own
(``.mutation-work/<package>/``, its pyproject's ``only_mutate`` and test selection set to that
package's), so that packages are run, re-run and committed one by one and the whole package's
run is the sum of short runs. Each package's record is ``mutation_testing/packages/<package>.json``.

Which modules are mutated and which (fast) tests run against each mutant are set in
pyproject.toml's ``[tool.mutmut]``. Every surviving mutant must be explained in
``mutation_testing/survivors.toml``, keyed by its module and its diff (mutant numbers change whenever
a function changes; a diff only when its line does, and then the explanation is stale and the
survivor shows as unexplained):

    [[survivor]]
    module = "crossval/checks/metrics.py"
    diff = '''
    -    sl = slice(0, until)
    +    sl = slice(None, until)'''
    kind = "equivalent"     # or "accepted": a real change no test sees, and why that is safe
    why = "slice(0, n) and slice(None, n) select the same samples"
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
import tomllib
from collections import Counter
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HERE = ROOT / "mutation_testing"
TARGET = 0.90  #: the issue's goal: >= 90 % of the mutants killed over the named modules
KILLED = {"killed", "timeout"}  #: a timeout is a detected change (the mutant loops), as mutmut counts
COMMAND = "python mutation_testing/run.py"


def _mutmut() -> list[str]:
    return [str(Path(sys.executable).with_name("mutmut"))]


def _config() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]


def _cpu() -> str:
    """The CPU model, as the benchmarks print it (benchmarks/_env.py)."""
    sys.path.insert(0, str(ROOT))
    from benchmarks._env import cpu_model

    return cpu_model()


def run_mutmut(max_children: int) -> float:
    """A fresh mutmut run; its (very chatty) output goes to mutants-run.log. Wall seconds."""
    shutil.rmtree(ROOT / "mutants", ignore_errors=True)
    t0 = time.perf_counter()
    with open(ROOT / "mutants-run.log", "w") as log:
        proc = subprocess.run(_mutmut() + ["run", "--max-children", str(max_children)],
                              cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)
    wall = time.perf_counter() - t0
    _check_run(proc.returncode, 0)
    return wall


#: What mutmut prints when it gives up before running the mutants (its exit status does not
#: always say so): the unmutated tests fail, or tracing them does.
MUTMUT_ABORTS = ("Failed to run clean test", "failed to collect stats")


def _check_run(returncode: int, log_offset: int) -> None:
    """Exit with the reason when a mutmut run failed or gave up (read from its log from
    ``log_offset`` on): a half-done run must not be scored as if it had run."""
    with open(ROOT / "mutants-run.log", "rb") as log:
        log.seek(log_offset)
        text = log.read().decode("utf-8", "replace")
    gave_up = [m for m in MUTMUT_ABORTS if m in text]
    if returncode not in (0, 1) or gave_up:
        sys.exit(f"mutation_testing/run.py: mutmut run exited {returncode}"
                 + (f" ({gave_up[0]})" if gave_up else "") + "; see mutants-run.log")


def tests_fingerprint() -> str:
    """A hash of the tests a mutant can run (the run's test list) and of what they import from
    tests/ (every file there that is not a test module: conftest.py, fakes, data), names and
    contents: the survivors are re-run only when it differs from the last run's (a survivor's
    verdict can change only with its tests, or with the code, whose changed functions mutmut
    re-runs anyway)."""
    listed = {ROOT / t for t in _config()["pytest_add_cli_args_test_selection"]}
    return source_fingerprint([
        str(f.relative_to(ROOT)) for f in sorted((ROOT / "tests").rglob("*"))
        if (f.is_file() and "__pycache__" not in f.parts
            and (f in listed or not (f.name.startswith("test_") and f.suffix == ".py")))])


def rerun_survivors(max_children: int, previous_tests: str | None = None) -> float:
    """Two mutmut runs on mutants/: a plain one, which regenerates the mutants of every function
    whose source changed and runs those (and collects which new tests reach which function);
    then ``mutmut run NAMES`` on every mutant still not killed, unless the tests are the ones
    of the last run (``previous_tests``, its :func:`tests_fingerprint`). Wall seconds.

    mutmut regenerates only the mutated modules; every other file of the source folders
    (templates, data, modules not mutated) is copied into mutants/ first, so that the tests run
    against today's versions of them."""
    t0 = time.perf_counter()
    sync_unmutated()
    # mutmut records which tests reach which function once per test: a test that existed
    # before keeps its old record, so a function it reaches only now would be run without it
    # (and its mutants "survive"). The record is dropped so that every test is traced again.
    (ROOT / "mutants" / "mutmut-stats.json").unlink(missing_ok=True)
    same_tests = previous_tests is not None and previous_tests == tests_fingerprint()
    for names in ([], None):
        if names is None and same_tests:
            print("mutation_testing/run.py: the tests are those of the last run: survivors not "
                  "re-run")
            break
        if names is None:
            names = [n for n, st in statuses().items() if st not in KILLED]
            if not names:
                break
        start = (ROOT / "mutants-run.log").stat().st_size if (ROOT / "mutants-run.log").exists() else 0
        with open(ROOT / "mutants-run.log", "a") as log:
            proc = subprocess.run(_mutmut() + ["run", "--max-children", str(max_children),
                                               *names],
                                  cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)
        _check_run(proc.returncode, start)
    return time.perf_counter() - t0


def sync_unmutated() -> list[Path]:
    """Copy into mutants/ every file of the source paths and ``also_copy`` that is not a mutated
    module and differs from (or is missing in) its copy there; returns the files copied."""
    cfg = _config()
    mutated = {Path(p) for p in cfg["only_mutate"]}
    copied = []
    for top in [*cfg["source_paths"], *cfg.get("also_copy", [])]:
        for src in sorted((ROOT / top).rglob("*")):
            rel = src.relative_to(ROOT)
            if not src.is_file() or rel in mutated or "__pycache__" in rel.parts:
                continue
            dst = ROOT / "mutants" / rel
            if not dst.exists() or dst.read_bytes() != src.read_bytes():
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, dst)
                copied.append(rel)
    return copied


def statuses() -> dict[str, str]:
    """{mutant name: mutmut status} for every generated mutant."""
    out = subprocess.run(_mutmut() + ["results", "--all", "true"], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    result = {}
    for line in out.splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if sep and name.startswith("crossval."):
            result[name] = status
    return result


def diffs_of(names: list[str]) -> dict[str, str]:
    """{mutant: its changed lines ('-' old, '+' new), without the diff headers}, computed in this
    process with mutmut's own diff (``mutmut show`` costs a few seconds per call)."""
    os.chdir(ROOT)
    from mutmut.mutation.data import SourceFileMutationData
    from mutmut.mutation.diff_apply import get_diff_for_mutant
    from mutmut.utils.file_utils import walk_mutatable_files

    path_of = {}
    for path in walk_mutatable_files():
        m = SourceFileMutationData(path=path)
        m.load()
        path_of.update(dict.fromkeys(m.exit_code_by_key, m.path))
    out = {}
    for name in names:
        text = get_diff_for_mutant(name, path=path_of[name])
        out[name] = "\n".join(l for l in text.splitlines()
                               if l[:1] in "+-" and not l.startswith(("+++", "---")))
    return out


def module_of(name: str) -> str:
    """'crossval.checks.metrics.x_f__mutmut_3' -> 'crossval/checks/metrics.py'; a package's own
    module: 'crossval.models.x_f__mutmut_1' -> 'crossval/models/__init__.py'."""
    dotted = name.split("__mutmut_")[0].rsplit(".", 1)[0]
    parts = dotted.split(".")
    while parts:
        if (ROOT / Path(*parts)).with_suffix(".py").exists():
            return str(Path(*parts).with_suffix(".py"))
        if (ROOT / Path(*parts) / "__init__.py").exists():
            return str(Path(*parts) / "__init__.py")
        parts.pop()  # methods: 'module.xǁClassǁmethod' keeps the module's dotted prefix
    raise ValueError(f"{name}: no module of crossval/ holds this mutant")


def _explanations() -> dict[tuple[str, str], dict]:
    """{(module, diff): entry} from mutation_testing/survivors.toml."""
    path = HERE / "survivors.toml"
    rows = tomllib.loads(path.read_text()).get("survivor", []) if path.exists() else []
    return {(r["module"], r["diff"].strip()): r for r in rows}


def source_fingerprint(modules: list[str]) -> str:
    """A hash of files' names and contents (sha256 over each path relative to the root, NUL, its
    bytes, NUL, in the order given): of a record's mutated modules, a record whose modules
    changed since is of other code; of the tests (:func:`tests_fingerprint`)."""
    import hashlib

    h = hashlib.sha256()
    for rel in modules:
        h.update(rel.encode() + b"\0" + (ROOT / rel).read_bytes() + b"\0")
    return h.hexdigest()


def collect(wall: float | None) -> dict:
    """Score per module and overall; every survivor with its diff and explanation."""
    explained = _explanations()
    by_status = statuses()
    per_module: dict[str, Counter] = {}
    survivors = []
    diffs = diffs_of([n for n, st in by_status.items() if st not in KILLED])
    for name, status in sorted(by_status.items()):
        mod = module_of(name)
        per_module.setdefault(mod, Counter())[status] += 1
        if status in KILLED:
            continue
        diff = diffs[name]
        note = explained.get((mod, diff.strip()), {})
        ok = note.get("kind") in ("equivalent", "accepted") and note.get("why", "").strip()
        survivors.append({"name": name, "module": mod, "status": status, "diff": diff,
                          "kind": note.get("kind", "") if ok else "UNEXPLAINED",
                          "why": note.get("why", "") if ok else ""})
    total = sum(sum(c.values()) for c in per_module.values())
    killed = sum(c[s] for c in per_module.values() for s in KILLED)
    cfg = _config()
    return {
        "date": datetime.now(UTC).strftime("%Y-%m-%d"),
        "command": COMMAND,
        "tool": "mutmut " + subprocess.run(_mutmut() + ["--version"], capture_output=True,
                                           text=True).stdout.split()[-1],
        "machine": {"cpu": _cpu(), "cores": os.cpu_count(), "python": platform.python_version()},
        "wall_s": None if wall is None else round(wall, 1),
        "modules": sorted(cfg["only_mutate"]),
        "source_fingerprint": source_fingerprint(sorted(cfg["only_mutate"])),
        "tests": cfg["pytest_add_cli_args_test_selection"],
        "total": total, "killed": killed, "score": killed / total if total else 0.0,
        "not_checked": sum(c["not checked"] for c in per_module.values()),
        "target": TARGET,
        "per_module": {m: dict(sorted(c.items())) for m, c in sorted(per_module.items())},
        "survivors": survivors,
        "unexplained": sum(s["kind"] == "UNEXPLAINED" for s in survivors),
    }


def write_markdown(res: dict) -> str:
    lines = [f"# Mutation score of the checking code: {res['killed']}/{res['total']} killed "
             f"({100 * res['score']:.1f} %, target {100 * res['target']:.0f} %)"
             + (f"; {res['not_checked']} not checked (the run was stopped), counted as not killed"
                if res["not_checked"] else ""), "",
             f"{res['date']}, `{res['command']}`, {res['tool']}, {res['machine']['cpu']} "
             f"({res['machine']['cores']} cores), Python {res['machine']['python']}, "
             f"full run {res.get('full_run_date')}: wall {res['wall_s']} s"
             + (f"; survivors re-run after tests were added: {res['rerun_survivors_wall_s']:.0f} s"
                if res.get("rerun_survivors_wall_s") else "")
             + ". Generated by mutation_testing/run.py: do not edit.", "",
             "| module | killed | survived | other |", "|---|---:|---:|---:|"]
    for mod, c in res["per_module"].items():
        k = sum(v for s, v in c.items() if s in KILLED)
        other = ", ".join(f"{s} {v}" for s, v in c.items() if s not in KILLED | {"survived"})
        lines.append(f"| {mod} | {k} | {c.get('survived', 0)} | {other} |")
    lines += ["", f"## Surviving mutants ({len(res['survivors'])}; "
              f"{res['unexplained']} unexplained)", ""]
    for s in res["survivors"]:
        lines += [f"### {s['name']} ({s['status']}): {s['kind']}", "", "```diff", s["diff"],
                  "```", "", s["why"] or "**no explanation in mutation_testing/survivors.toml**", ""]
    return "\n".join(lines) + "\n"


PACKAGES = HERE / "packages.toml"
PACKAGE_RESULTS = HERE / "packages"
WORK = ROOT / ".mutation-work"
GENERATED = ("crossval/lagrangian/_generated/",)  #: generated code: not mutated


def packages() -> dict[str, dict]:
    """{package folder: its entry in mutation_testing/packages.toml} (keys ``tests``, optional
    ``modules`` to name a subset of the package's files and ``also_run``, a pytest marker
    expression of tests run besides those pyproject's expression selects)."""
    return tomllib.loads(PACKAGES.read_text())["package"]


def package_modules(package: str) -> list[str]:
    """The package's mutated modules: its .py files (not its sub-packages or modules when they
    are entries of their own), generated code and the checking core's modules left out. An entry
    named by a module's path (``crossval/engines/drake_.py``) is that module."""
    entry = packages()[package]
    if "modules" in entry:
        return sorted(entry["modules"])
    if package.endswith(".py"):
        return [package]
    others = [p for p in packages() if p != package and p.startswith(package + "/")]
    core = set(_config()["only_mutate"])
    pattern = "*.py" if package == "crossval" else "**/*.py"
    found = []
    for f in sorted((ROOT / package).glob(pattern)):
        rel = str(f.relative_to(ROOT))
        if (rel in core or rel.startswith(GENERATED) or "__pycache__" in rel
                or any(rel == o or rel.startswith(o + "/") for o in others)):
            continue
        found.append(rel)
    return found


def package_pytest_args(package: str) -> list[str]:
    """pytest's arguments under the package's mutants: pyproject's ``pytest_add_cli_args``, its
    marker expression widened by the package's ``also_run`` entry when it has one, as
    ``(pyproject's) or (also_run)`` (the outside libraries' adapters are reached only by tests
    marked ``conformance``, which pyproject's expression leaves out)."""
    args = list(_config()["pytest_add_cli_args"])
    also_run = packages()[package].get("also_run")
    if also_run is not None:
        i = args.index("-m") + 1
        args[i] = f"({args[i]}) or ({also_run})"
    return args


def _slug(package: str) -> str:
    return package.replace("/", ".")


def _work_copy(package: str, fresh: bool) -> Path:
    """The package's copy of the working tree's tracked and new files (not the venv, not
    mutants/), with the package's mutmut settings in its pyproject.toml: made anew when
    ``fresh`` or absent, else brought up to date file by file (its mutants/ kept, for an
    incremental re-run)."""
    work = WORK / _slug(package)
    if fresh:
        shutil.rmtree(work, ignore_errors=True)
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                           check=True, capture_output=True, text=True).stdout.split()
    own = {"mutation_testing/result.json", "mutation_testing/RESULT.md"}  # the copy's record is its package's
    for rel in files:
        src, dst = ROOT / rel, work / rel
        if rel in own:
            continue
        if src.is_file() and (not dst.exists() or dst.read_bytes() != src.read_bytes()):
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)
    text = (work / "pyproject.toml").read_text()
    modules, tests = package_modules(package), packages()[package]["tests"]
    missing = [t for t in tests if not (ROOT / t).is_file()]
    if missing:
        sys.exit(f"mutation_testing/run.py: {PACKAGES.name}: package {package}: no such test file "
                 f"{missing[0]}")
    # the tests also read the documentation and the examples (README's stated defaults, ...)
    also = ["models/", "README.md", "docs/", "examples/", "benchmarks/", ".ci/"]
    args = package_pytest_args(package)
    for key, value in (("only_mutate", modules), ("pytest_add_cli_args_test_selection", tests),
                       ("also_copy", also), ("pytest_add_cli_args", args)):
        start = text.index(f"{key} = [")
        end = text.index("]", start) + 1
        text = text[:start] + f"{key} = " + json.dumps(value) + text[end:]
    cfg = tomllib.loads(text)["tool"]["mutmut"]
    assert cfg["only_mutate"] == modules and cfg["pytest_add_cli_args_test_selection"] == tests
    assert cfg["also_copy"] == also and cfg["pytest_add_cli_args"] == args
    (work / "pyproject.toml").write_text(text)
    return work


def run_package(package: str, max_children: int, fresh: bool) -> dict:
    """Run one package's mutants in its own copy (a full run when ``fresh`` or never run, else
    ``--rerun-survivors`` there: the changed functions and every mutant not yet killed); write
    and return its record."""
    work = _work_copy(package, fresh)
    # the copy is the package's own (.mutation-work/<package>): a mutants/ in it is a run of this
    # package, finished or stopped, whose verdicts a re-run keeps (only --fresh drops them) --
    # once mutmut had generated every mutant (its log goes on to the stats run): a generation
    # stopped half-way leaves half-written modules that mutmut would not write again
    log = work / "mutants-run.log"
    incremental = (work / "mutants").is_dir() and log.exists() and "Running stats" in log.read_text(
        errors="replace")
    proc = subprocess.run([sys.executable, "mutation_testing/run.py", "--max-children",
                           str(max_children), *(["--rerun-survivors"] if incremental else [])],
                          cwd=work)
    record = work / "mutation_testing" / "result.json"
    res = json.loads(record.read_text()) if record.exists() else {}
    if proc.returncode not in (0, 1) or res.get("modules") != package_modules(package):
        sys.exit(f"mutation_testing/run.py: package {package}: the run made no record (exit "
                 f"{proc.returncode}); see {work / 'mutants-run.log'}")
    spec = packages()[package].get("fresh_process")
    if spec is not None:
        res = _judge_package_in_fresh_processes(package, work, spec, max_children, res)
    res["package"] = package
    res["command"] = f"{COMMAND} --package {package}"
    (work / "mutation_testing" / "result.json").write_text(json.dumps(res, indent=1) + "\n")
    PACKAGE_RESULTS.mkdir(exist_ok=True)
    (PACKAGE_RESULTS / f"{_slug(package)}.json").write_text(json.dumps(res, indent=1) + "\n")
    print(f"{package}: exit {proc.returncode}")
    return res


#: pytest's exit statuses that say the judging itself went wrong (interrupted, a usage error, no
#: test collected): the fresh-process judge stops with the reason instead of recording them.
JUDGE_ABORTS = {2: "interrupted", 4: "usage error", 5: "no test collected"}
#: mutmut's code for a mutant whose tests ran out of time (counted as killed, as mutmut counts)
TIMEOUT_EXIT = 36


def _pytest_in(cwd: Path, args: list[str], env: dict, limit: float | None) -> tuple[int, float]:
    """(exit status, wall seconds) of ``python -m pytest ARGS`` run in ``cwd``; the status is
    TIMEOUT_EXIT when it ran past ``limit`` seconds (then it is killed)."""
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", "pytest", *args], cwd=cwd, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              timeout=limit)
        code = proc.returncode
    except subprocess.TimeoutExpired:
        code = TIMEOUT_EXIT
    return code, time.perf_counter() - t0


def judge_in_fresh_processes(work: Path, names: list[str], spec: dict,
                             max_children: int) -> dict:
    """Judge the mutants ``names`` of the module ``spec["module"]`` with the tests
    ``spec["args"]`` (pytest arguments), each mutant in a new Python process, and write each
    verdict into mutmut's record of the module (``mutants/<module>.meta``) as it comes, as mutmut
    itself would: the exit status of the mutant's tests (0 survived, 1 killed, TIMEOUT_EXIT past
    the time limit, 33 no test reaches the mutated function). For code that only a library
    unsafe in a forked child reaches (JAX: a child forked from mutmut's warm parent hangs),
    which mutmut's forked workers cannot judge.

    The unmutated tests are run first, traced as mutmut traces them (``MUTANT_UNDER_TEST=stats``,
    mutation_testing/reach_plugin.py records which mutated functions each test calls), and
    must pass. A mutant is run against the tests that reach its function, fastest first,
    stopping at the first failure (``-x``), within pyproject's ``timeout_multiplier`` x (the
    unmutated run's time + ``timeout_constant``) seconds (or the spec's own two).
    ``spec["env"]`` is added to each process's environment (e.g. a compilation cache shared by
    the processes). Each verdict is also a line of ``mutation_testing/fresh-process.log`` in the
    copy, so that a stopped judge keeps what it judged. Returns the summary kept in the
    package's record."""
    import threading
    import xml.etree.ElementTree as ET
    from concurrent.futures import ThreadPoolExecutor

    from mutmut.utils.format_utils import mangled_name_from_mutant_name

    cfg = _config()
    cwd = work / "mutants"
    env = {**os.environ, **{k: str(v) for k, v in spec.get("env", {}).items()}}
    env.pop("MUTANT_UNDER_TEST", None)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), *filter(None, [env.get("PYTHONPATH")])])
    base = ["-n", "0", "-p", "no:cacheprovider", "-p", "no:randomly", "-q", *spec["args"]]
    junit, reach_file = cwd / "fresh-process-clean.xml", cwd / "fresh-process-reach.json"
    code, clean_s = _pytest_in(cwd, [*base, f"--junitxml={junit}", "-p", "reach_plugin"],
                               {**env, "MUTANT_UNDER_TEST": "stats",
                                "CROSSVAL_REACH_FILE": str(reach_file)}, None)
    if code != 0:
        sys.exit(f"mutation_testing/run.py: {spec['module']}: the unmutated tests "
                 f"{' '.join(spec['args'])} exit {code} in {cwd}; no mutant judged")
    seconds_of = {}
    for case in ET.parse(junit).getroot().iter("testcase"):
        parts = case.get("classname", "").split(".")  # the module's dotted path, then classes
        i = next(i for i in range(len(parts), 0, -1)
                 if (cwd / Path(*parts[:i])).with_suffix(".py").is_file())
        nodeid = "::".join([str(Path(*parts[:i]).with_suffix(".py")), *parts[i:], case.get("name")])
        seconds_of[nodeid] = float(case.get("time", 0.0))
    reach = json.loads(reach_file.read_text())
    if not seconds_of or set(reach) != set(seconds_of):
        sys.exit(f"mutation_testing/run.py: {spec['module']}: {' '.join(spec['args'])} "
                 f"selects no test, or the trace missed some ({len(reach)} traced of "
                 f"{len(seconds_of)})")
    limit = spec.get("timeout_multiplier", cfg["timeout_multiplier"]) * (
        clean_s + spec.get("timeout_constant", cfg["timeout_constant"]))
    options = [a for a in base if not a.startswith("tests/")] + ["-x"]
    meta_path = cwd / (spec["module"] + ".meta")
    meta = json.loads(meta_path.read_text())
    unknown = [n for n in names if n not in meta["exit_code_by_key"]]
    if unknown:
        sys.exit(f"mutation_testing/run.py: {unknown[0]}: not a mutant of {meta_path}")
    log, lock, verdicts = work / "mutation_testing" / "fresh-process.log", threading.Lock(), []

    def one(name: str) -> None:
        function = mangled_name_from_mutant_name(name)
        tests = sorted((t for t, hit in reach.items() if function in hit), key=seconds_of.get)
        if tests:
            code, seconds = _pytest_in(cwd, [*options, *tests],
                                       {**env, "MUTANT_UNDER_TEST": name}, limit)
        else:
            code, seconds = 33, 0.0  # mutmut's "no tests"
        if code in JUDGE_ABORTS:
            raise RuntimeError(f"mutation_testing/run.py: {name}: its tests ended "
                               f"{JUDGE_ABORTS[code]} (exit {code}); no verdict recorded")
        with lock:
            meta["exit_code_by_key"][name] = code
            meta.setdefault("durations_by_key", {})[name] = round(seconds, 3)
            tmp = meta_path.with_suffix(".meta.tmp")
            tmp.write_text(json.dumps(meta, indent=4))
            tmp.replace(meta_path)
            with open(log, "a") as f:
                f.write(f"{name} exit {code} {seconds:.1f} s ({len(tests)} tests)\n")
            verdicts.append(code)

    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=max(1, max_children)) as pool:
        for future in [pool.submit(one, n) for n in names]:
            try:
                future.result()
            except RuntimeError as exc:
                pool.shutdown(cancel_futures=True)
                sys.exit(str(exc))
    return {"module": spec["module"], "args": spec["args"], "tests": len(seconds_of),
            "clean_s": round(clean_s, 1), "limit_s": round(limit, 1),
            "judged": len(verdicts), "no_tests": verdicts.count(33),
            "killed": sum(code in (1, 3, TIMEOUT_EXIT) for code in verdicts),
            "wall_s": round(time.perf_counter() - t0, 1)}


def _judge_package_in_fresh_processes(package: str, work: Path, spec: dict, max_children: int,
                                      res: dict) -> dict:
    """The package's ``fresh_process`` step after mutmut's run: the mutants of
    ``spec["module"]`` that mutmut left not killed ("no tests", "survived") judged in new
    processes (:func:`judge_in_fresh_processes`), then the package re-scored; the step's
    summary is kept in the record as ``fresh_process``."""
    dotted = spec["module"].removesuffix(".py").replace("/", ".") + "."
    by_status = json.loads(subprocess.run(
        [sys.executable, "-c", "import json, sys; sys.path.insert(0, 'mutation_testing'); "
         "import run; print(json.dumps(run.statuses()))"],
        cwd=work, check=True, capture_output=True, text=True).stdout)
    names = sorted(n for n, st in by_status.items()
                   if n.startswith(dotted) and st in ("no tests", "survived"))
    summary = judge_in_fresh_processes(work, names, spec, max_children)
    proc = subprocess.run([sys.executable, "mutation_testing/run.py", "--collect"], cwd=work)
    rescored = json.loads((work / "mutation_testing" / "result.json").read_text())
    if proc.returncode not in (0, 1) or rescored.get("modules") != package_modules(package):
        sys.exit(f"mutation_testing/run.py: package {package}: re-scoring after the fresh-process "
                 f"step failed (exit {proc.returncode})")
    rescored["fresh_process"] = summary
    return rescored


def stale_record(res: dict) -> str:
    """What changed since a record was made ("" when nothing): a mutated module's source (when
    the record has its :func:`source_fingerprint`), a package's modules (one added, removed or
    renamed) or its test list. A stale record's score is of other code."""
    fingerprint = res.get("source_fingerprint")
    if fingerprint is not None and all((ROOT / m).is_file() for m in res["modules"]) and (
            source_fingerprint(res["modules"]) != fingerprint):
        return "source changed"
    package = res.get("package")
    if package is None or package not in packages():
        return ""
    if res["modules"] != package_modules(package):
        return "modules changed"
    if res["tests"] != packages()[package]["tests"]:
        return "tests changed"
    return ""


def package_table() -> tuple[list[dict], bool]:
    """One row per package of mutation_testing/packages.toml (the checking core first): mutants,
    killed, score, unexplained survivors, the run's date; and whether every package meets the
    target with every survivor explained."""
    rows, ok = [], True
    core = json.loads((HERE / "result.json").read_text())
    for package, res in [(f"checking core ({len(core.get('modules', []))} modules)", core)] + [
            (p, json.loads(f.read_text()) if (f := PACKAGE_RESULTS / f"{_slug(p)}.json").exists()
             else None) for p in packages()]:
        if res is None:
            rows.append({"package": package, "state": "not yet run"})
            ok = False
            continue
        met = res["score"] >= TARGET and not res["unexplained"]
        stale = stale_record(res)
        ok = ok and met and not stale
        rows.append({"package": package, "total": res["total"], "killed": res["killed"],
                     "score": res["score"], "unexplained": res["unexplained"],
                     "date": res.get("full_run_date") or res["date"],
                     "wall_s": res.get("wall_s"), "fresh_process": res.get("fresh_process"),
                     "state": f"stale ({stale}): re-run" if stale else
                     "met" if met else "NOT met"})
    return rows, ok


def packages_to_run() -> list[str]:
    """The packages of packages.toml whose record is missing, stale (:func:`stale_record`),
    below the target or has an unexplained survivor, in the file's order (``--all``)."""
    out = []
    for package in packages():
        f = PACKAGE_RESULTS / f"{_slug(package)}.json"
        res = json.loads(f.read_text()) if f.exists() else None
        if (res is None or stale_record(res) or res["score"] < TARGET or res["unexplained"]):
            out.append(package)
    return out


def package_markdown(rows: list[dict]) -> str:
    lines = ["## The whole package, a package at a time", "",
             "`python mutation_testing/run.py --package PACKAGE` (mutation_testing/packages.toml); "
             "`--packages` prints this table.", "",
             "| package | killed / mutants | score | unexplained | run | wall | target |",
             "|---|---:|---:|---:|---|---:|---|"]
    for r in rows:
        if r["state"] == "not yet run":
            lines.append(f"| {r['package']} |  |  |  | not yet run |  | not met |")
            continue
        lines.append(f"| {r['package']} | {r['killed']} / {r['total']} | "
                     f"{100 * r['score']:.1f} % | {r['unexplained']} | {r['date']} | "
                     + ("not measured" if r["wall_s"] is None else f"{r['wall_s']} s")
                     + f" | {r['state']} |")
    notes = [r for r in rows if r.get("fresh_process")]
    if notes:
        lines.append("")
    for r in notes:
        f = r["fresh_process"]
        lines.append(f"{r['package']}: {f['judged']} mutants of {f['module']} that mutmut left "
                     f"not killed were judged each in a new process (`{' '.join(f['args'])}`, "
                     f"{f['tests']} tests, limit {f['limit_s']} s): {f['killed']} killed, "
                     f"wall {f['wall_s']} s, besides the run's.")
    return "\n".join(lines) + "\n"


def _write_result_md(res: dict) -> None:
    """RESULT.md: the checking core's run, then (in the repository, where packages.toml is) the
    table of the whole package's runs."""
    text = write_markdown(res)
    if PACKAGES.exists() and ".mutation-work" not in ROOT.parts:
        text += "\n" + package_markdown(package_table()[0])
    (HERE / "RESULT.md").write_text(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--collect", action="store_true", help="score an existing mutants/ run")
    ap.add_argument("--rerun-survivors", action="store_true",
                    help="run the surviving mutants of mutants/ again (after adding tests)")
    ap.add_argument("--max-children", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--package", action="append", metavar="PACKAGE",
                    help="run this package of mutation_testing/packages.toml (repeatable)")
    ap.add_argument("--fresh", action="store_true",
                    help="with --package: start the package's run over (its copy made anew)")
    ap.add_argument("--packages", action="store_true",
                    help="print every package's last result; exit 1 unless all meet the target")
    ap.add_argument("--all", action="store_true",
                    help="run, in turn, every package of packages.toml whose record is missing, "
                         "stale or not met (incrementally where its copy has a run); skip the rest")
    args = ap.parse_args(argv)
    if args.all:
        args.package = packages_to_run()
        print("mutation_testing/run.py --all: " + (", ".join(args.package) or "every package's "
              "record is up to date and met: nothing to run"))
    if args.package or args.packages or args.all:
        for package in args.package or []:
            if package not in packages():
                sys.exit(f"mutation_testing/run.py: --package {package}: not in {PACKAGES}")
            run_package(package, args.max_children, args.fresh)
        rows, ok = package_table()
        _write_result_md(json.loads((HERE / "result.json").read_text()))
        print(package_markdown(rows))
        return 0 if ok else 1
    old = HERE / "result.json"
    previous = json.loads(old.read_text()) if old.exists() else {}
    rerun = None
    if args.rerun_survivors:
        rerun = rerun_survivors(args.max_children, previous.get("tests_fingerprint"))
    wall = None if (args.collect or args.rerun_survivors) else run_mutmut(args.max_children)
    res = collect(wall)
    if wall is None:  # keep the wall time of the full run that produced mutants/
        res["wall_s"] = previous.get("wall_s")
        res["full_run_date"] = previous.get("full_run_date", previous.get("date"))
        res["rerun_survivors_wall_s"] = rerun if rerun is not None else previous.get(
            "rerun_survivors_wall_s")
    else:
        res["full_run_date"] = res["date"]
    # --collect runs no test: the fingerprint stays that of the tests the verdicts came from
    res["tests_fingerprint"] = (previous.get("tests_fingerprint") if args.collect
                                else tests_fingerprint())
    (HERE / "result.json").write_text(json.dumps(res, indent=1) + "\n")
    _write_result_md(res)
    print(f"mutation score {res['killed']}/{res['total']} = {100 * res['score']:.1f} % "
          f"(target {100 * TARGET:.0f} %); {len(res['survivors'])} survivors, "
          f"{res['unexplained']} unexplained; see mutation_testing/RESULT.md")
    return 0 if res["score"] >= TARGET and not res["unexplained"] else 1


if __name__ == "__main__":
    try:
        sys.exit(main())
    except SystemExit as exc:
        if isinstance(exc.code, str):  # a message: the run failed and was not scored; 1 means
            print(exc.code, file=sys.stderr)  # scored below the target, which a package's
            sys.exit(2)  # run (run_package) must tell apart
        raise
