"""The committed mutation result of the checking code (mutation_testing/result.json, written by
``python mutation_testing/run.py``) meets the target, explains every survivor, and is the result of the
configuration in pyproject.toml (the module list and the test selection), not of another."""

import json
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
RESULT = ROOT / "mutation_testing" / "result.json"


def _result():
    return json.loads(RESULT.read_text())


def _config():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]


def test_score_is_the_counts_and_the_target_is_the_issues():
    """The recorded score is killed / total, against the 90 % target. Whether the target is met
    is the mutation command's verdict (``python mutation_testing/run.py`` exits 1 below it or with an
    unexplained survivor) and is shown as measured in the README and the report; this test
    keeps the record honest, not the score high."""
    res = _result()
    assert res["target"] == 0.90
    assert res["total"] > 0 and res["killed"] / res["total"] == res["score"]


def test_every_survivor_is_listed_with_its_diff_and_verdict():
    res = _result()
    survivors = list(res["survivors"])
    assert len(survivors) == res["total"] - res["killed"]
    assert all(s["diff"].strip() for s in survivors)
    assert all(s["kind"] in ("equivalent", "accepted", "UNEXPLAINED") for s in survivors)
    assert all(s["why"].strip() for s in survivors if s["kind"] != "UNEXPLAINED")
    assert res["unexplained"] == sum(s["kind"] == "UNEXPLAINED" for s in survivors)


def test_every_explanation_is_well_formed():
    rows = tomllib.loads((ROOT / "mutation_testing" / "survivors.toml").read_text())["survivor"]
    run = _run_py()
    modules = set(_config()["only_mutate"]).union(
        *(run.package_modules(p) for p in run.packages()))
    for r in rows:
        assert r["module"] in modules, r
        assert r["kind"] in ("equivalent", "accepted") and r["why"].strip(), r
        assert any(l.startswith("-") for l in r["diff"].splitlines()), r
        assert any(l.startswith("+") for l in r["diff"].splitlines()), r


def test_result_is_of_the_configured_modules_and_tests():
    res, cfg = _result(), _config()
    assert res["modules"] == sorted(cfg["only_mutate"])
    assert res["tests"] == cfg["pytest_add_cli_args_test_selection"]
    assert set(res["per_module"]) == set(cfg["only_mutate"]), "a module produced no mutants"
    for path in cfg["only_mutate"] + cfg["pytest_add_cli_args_test_selection"]:
        assert (ROOT / path).is_file(), path


def test_per_module_counts_add_up():
    res = _result()
    assert sum(sum(c.values()) for c in res["per_module"].values()) == res["total"]
    assert sum(c.get("killed", 0) + c.get("timeout", 0)
               for c in res["per_module"].values()) == res["killed"]
    assert res["date"] and res["command"] == "python mutation_testing/run.py"
    assert res["tool"].startswith("mutmut ")


def test_the_run_reads_the_committed_score(tmp_path):
    """``crossval run`` records the committed score for the report; none from a copy without the
    folder; a broken file is a one-line DataFileError naming it."""
    import pytest

    from crossval.errors import DataFileError
    from crossval.families.planted_bugs.run import CHECKING_MUTATION_RESULT, checking_code_mutation

    assert CHECKING_MUTATION_RESULT == RESULT
    got, res = checking_code_mutation(), _result()
    assert got == {**{k: res[k] for k in ("date", "command", "tool", "total", "killed", "score",
                                          "target", "unexplained")},
                   "survivors": len(res["survivors"])}
    assert checking_code_mutation(tmp_path / "absent.json") is None
    bad = tmp_path / "result.json"
    bad.write_text('{"date": "2026-12-16"}')
    with pytest.raises(DataFileError, match=r"result\.json: not a mutation result \(KeyError"):
        checking_code_mutation(bad)


# -- the whole package, a package at a time (mutation_testing/packages.toml) -------------------------
def _run_py():
    import importlib.util

    spec = importlib.util.spec_from_file_location("mutation_run", ROOT / "mutation_testing" / "run.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_module_is_mutated_by_exactly_one_run():
    """The checking core's run and the packages' runs together cover every module of crossval/
    but the generated code, each module once: a new module cannot fall outside the measure."""
    run = _run_py()
    owners: dict[str, list[str]] = {}
    for m in _config()["only_mutate"]:
        owners.setdefault(m, []).append("checking core")
    for package, entry in run.packages().items():
        assert (ROOT / package).is_dir() or (
            package.endswith(".py") and (ROOT / package).is_file()), package
        for t in entry["tests"]:
            assert (ROOT / t).is_file(), (package, t)
        for m in run.package_modules(package):
            owners.setdefault(m, []).append(package)
    every = {str(p.relative_to(ROOT)) for p in (ROOT / "crossval").rglob("*.py")
             if "_generated" not in p.parts}
    assert set(owners) == every, sorted(set(owners) ^ every)
    assert {m: o for m, o in owners.items() if len(o) != 1} == {}


def test_package_records_add_up_and_explain_their_survivors():
    """Each committed package record (mutation_testing/packages/*.json) is of its package, its
    counts add up, and each survivor has its diff and verdict; a record whose modules or tests
    are no longer the package's is shown as stale in the table (not met), never as met."""
    run = _run_py()
    rows = {r["package"]: r for r in run.package_table()[0]}
    for f in sorted((ROOT / "mutation_testing" / "packages").glob("*.json")):
        res = json.loads(f.read_text())
        package = res["package"]
        assert f.name == package.replace("/", ".") + ".json"
        same = (res["modules"] == run.package_modules(package)
                and res["tests"] == run.packages()[package]["tests"]
                and res["source_fingerprint"] == _sha256_of_modules(res["modules"]))
        assert rows[package]["state"].startswith("stale") != same, (package, rows[package])
        assert sum(sum(c.values()) for c in res["per_module"].values()) == res["total"]
        assert len(res["survivors"]) == res["total"] - res["killed"]
        assert all(s["diff"].strip() for s in res["survivors"])
        assert res["unexplained"] == sum(s["kind"] == "UNEXPLAINED" for s in res["survivors"])


def _sha256_of_modules(modules):
    """The documented source fingerprint, computed here: sha256 over each module's path, NUL,
    its bytes, NUL."""
    import hashlib

    h = hashlib.sha256()
    for rel in modules:
        h.update(rel.encode() + b"\0" + (ROOT / rel).read_bytes() + b"\0")
    return h.hexdigest()


def test_the_checking_cores_record_is_of_todays_source():
    res = _result()
    assert res["source_fingerprint"] == _sha256_of_modules(res["modules"])
    assert _run_py().stale_record(res) == ""


def _record(modules, score=0.95, unexplained=0, fingerprint=None):
    return {"modules": modules, "tests": ["tests/test_x.py"], "score": score, "total": 20,
            "killed": round(20 * score), "unexplained": unexplained,
            "source_fingerprint": fingerprint or _sha256_of_modules(modules)}


def test_a_record_of_changed_source_is_stale_and_all_runs_only_what_is_not_up_to_date(
        tmp_path, monkeypatch):
    """Four module entries: up to date and met (skipped), of other source (a changed module:
    stale), below the target, and never run; --all runs the last three, in packages.toml's
    order, and nothing once every record is up to date and met."""
    run = _run_py()
    mods = ["crossval/errors.py", "crossval/foundations/validation.py", "crossval/cli.py",
            "crossval/foundations/interrupt.py"]
    toml = tmp_path / "packages.toml"
    toml.write_text("".join(f'[package."{m}"]\ntests = ["tests/test_x.py"]\n' for m in mods))
    results = tmp_path / "packages"
    results.mkdir()
    monkeypatch.setattr(run, "PACKAGES", toml)
    monkeypatch.setattr(run, "PACKAGE_RESULTS", results)
    records = {mods[0]: _record([mods[0]]), mods[1]: _record([mods[1]], fingerprint="0" * 64),
               mods[2]: _record([mods[2]], score=0.85)}
    for m, res in records.items():
        (results / f"{m.replace('/', '.')}.json").write_text(json.dumps({**res, "package": m}))
    assert run.stale_record(records[mods[0]]) == ""
    assert run.stale_record(records[mods[1]]) == "source changed"
    assert run.packages_to_run() == mods[1:]
    for m in mods[1:]:
        (results / f"{m.replace('/', '.')}.json").write_text(json.dumps({**_record([m]), "package": m}))
    assert run.packages_to_run() == []


def test_a_mutant_is_filed_under_its_module_file():
    """A module's mutant, a method's, and one of a package's own ``__init__``."""
    run = _run_py()
    assert run.module_of("crossval.checks.metrics.x_energy_drift__mutmut_2") == \
        "crossval/checks/metrics.py"
    assert run.module_of("crossval.engines.base.xǁAdapterBaseǁclose__mutmut_1") == \
        "crossval/engines/base.py"
    assert run.module_of("crossval.models.x_write_models__mutmut_7") == "crossval/models/__init__.py"
    with pytest.raises(ValueError, match="no module of crossval/"):
        run.module_of("nowhere.x_f__mutmut_1")


def test_a_packages_also_run_widens_only_the_marker_expression():
    """A package with ``also_run`` runs, besides pyproject's selection, the tests that expression
    selects (the conformance package needs the tests on the installed libraries, not the heavy
    ones); every other argument is pyproject's, and a package without the entry gets pyproject's
    arguments unchanged."""
    run = _run_py()
    base = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"][
        "pytest_add_cli_args"]
    i = base.index("-m") + 1
    for package, entry in run.packages().items():
        args = run.package_pytest_args(package)
        assert args[:i] + args[i + 1:] == base[:i] + base[i + 1:]
        want = f"({base[i]}) or ({entry['also_run']})" if "also_run" in entry else base[i]
        assert args[i] == want
    assert run.package_pytest_args("crossval/conformance")[i] == (
        f"({base[i]}) or (conformance and not conformance_heavy and not every_installed_library)")


def _stand_in_for_mutmut_state(monkeypatch, hits: set):
    """mutmut's process state as the trampolines see it: ``state()._stats``, the set of the
    mutated functions called so far in the current test (mutmut is not in the test extra)."""
    import sys
    import types

    module = types.ModuleType("mutmut.state")
    holder = types.SimpleNamespace(_stats=hits)
    module.state = lambda: holder
    monkeypatch.setitem(sys.modules, "mutmut.state", module)


def test_session_results_are_reused_only_for_mutants_of_functions_they_never_called(monkeypatch):
    """tests/conftest.py's session results (the quick run, Table 1): the stats run computes
    them and records the functions the computation called (what the trampolines add to mutmut's
    hits while it runs; the hits from before it stay in the set, and are not counted as called
    by it). A mutant of a called function, the forced-failure check ("fail") and every mutant
    when no stats run computed the value get a computation of their own; a mutant of any other
    function, a method among them, reuses a fresh copy."""
    from tests import conftest

    hits = {"crossval.setup.x_before"}
    calls = []

    def compute():
        calls.append(1)
        hits.update({"crossval.families.scenarios.run.x_run_case",
                     "crossval.engines.base.xǁEngineǁstep"})
        return {"values": [len(calls)]}

    _stand_in_for_mutmut_state(monkeypatch, hits)
    monkeypatch.setattr(conftest, "_KEPT", {})
    monkeypatch.setenv("MUTANT_UNDER_TEST", "stats")
    first = conftest._results_of_unmutated_code("k", compute)
    assert first == {"values": [1]}
    assert hits == {"crossval.setup.x_before", "crossval.families.scenarios.run.x_run_case",
                    "crossval.engines.base.xǁEngineǁstep"}
    assert conftest._KEPT["k"][1] == {"crossval.families.scenarios.run.x_run_case",
                                      "crossval.engines.base.xǁEngineǁstep"}
    first["values"].append("changed by a test")
    monkeypatch.setenv("MUTANT_UNDER_TEST", "")
    assert conftest._results_of_unmutated_code("k", compute) == {"values": [1]}
    for unused in ("crossval.report.builder.x_build_html__mutmut_3",
                   "crossval.families.scenarios.run.x_run_case_rows__mutmut_2",
                   "crossval.setup.x_before__mutmut_1",
                   "crossval.engines.base.xǁEngineǁreset__mutmut_7"):
        monkeypatch.setenv("MUTANT_UNDER_TEST", unused)
        assert conftest._results_of_unmutated_code("k", compute) == {"values": [1]}
    assert len(calls) == 1
    for used in ("crossval.families.scenarios.run.x_run_case__mutmut_12",
                 "crossval.engines.base.xǁEngineǁstep__mutmut_1", "fail"):
        monkeypatch.setenv("MUTANT_UNDER_TEST", used)
        assert conftest._results_of_unmutated_code("k", compute) == {"values": [len(calls)]}
    assert len(calls) == 4


def test_session_results_without_a_stats_run_are_recomputed_for_every_mutant(monkeypatch):
    """Stats loaded from mutmut's file (no stats run in this process): the value the clean run
    computed is reused without a mutant, and every mutant gets a computation of its own."""
    from tests import conftest

    calls = []

    def compute():
        calls.append(1)
        return {"values": [len(calls)]}

    monkeypatch.setattr(conftest, "_KEPT", {})
    monkeypatch.delenv("MUTANT_UNDER_TEST", raising=False)
    assert conftest._results_of_unmutated_code("k", compute) == {"values": [1]}
    assert conftest._results_of_unmutated_code("k", compute) == {"values": [1]}
    monkeypatch.setenv("MUTANT_UNDER_TEST", "stats")
    assert conftest._results_of_unmutated_code("k", compute) == {"values": [1]}
    monkeypatch.setenv("MUTANT_UNDER_TEST", "crossval.report.builder.x_build_html__mutmut_3")
    assert conftest._results_of_unmutated_code("k", compute) == {"values": [2]}
    assert conftest._results_of_unmutated_code("other key", compute) == {"values": [3]}
    assert len(calls) == 3


def _fresh_process_copy(tmp_path, test_body: str):
    """A package copy's minimal layout for run.judge_in_fresh_processes: a module whose three
    'mutants' are chosen by MUTANT_UNDER_TEST, a test of it, and mutmut's record of the module
    with no verdict yet."""
    mutants = tmp_path / "mutants"
    (mutants / "pkg").mkdir(parents=True)
    (mutants / "tests").mkdir()
    (tmp_path / "mutation_testing").mkdir()
    (mutants / "pkg" / "__init__.py").write_text("")
    (mutants / "pkg" / "mod.py").write_text(
        "import os, time\n"
        "from mutmut.state import state\n"
        "def f(x):\n"
        "    m = os.environ.get('MUTANT_UNDER_TEST', '')\n"
        "    if m == 'stats':\n"
        "        state()._stats.add('pkg.mod.x_f')  # what f's trampoline records\n"
        "    if m.endswith('__mutmut_1'):\n"
        "        return x + 1\n"
        "    if m.endswith('__mutmut_3'):\n"
        "        time.sleep(60)\n"
        "    return 2 * x\n"
        "def g():\n"
        "    return 0\n")
    (mutants / "tests" / "test_mod.py").write_text(
        "import sys, pathlib\n"
        "sys.path.insert(0, str(pathlib.Path(__file__).parent.parent))\n"
        "from pkg.mod import f\n" + test_body)
    names = [f"pkg.mod.x_f__mutmut_{i}" for i in (1, 2, 3)] + ["pkg.mod.x_g__mutmut_1"]
    (mutants / "pkg" / "mod.py.meta").write_text(json.dumps(
        {"exit_code_by_key": dict.fromkeys(names), "durations_by_key": {}}))
    spec = {"module": "pkg/mod.py", "args": ["tests/test_mod.py"], "timeout_multiplier": 1.0,
            "timeout_constant": 30.0}
    return names, spec


def test_the_fresh_process_judge_records_killed_survived_and_no_tests_as_mutmut_does(tmp_path):
    """Mutant 1 changes f's value (its test fails: exit 1, killed), mutant 2 changes nothing
    (exit 0, survived), g's mutant is reached by no test (33, mutmut's "no tests"): each verdict
    lands in the module's meta file and the log, each from its own process and with only the
    tests the traced unmutated run saw reach the function (mutant 3 is not asked for)."""
    run = _run_py()
    names, spec = _fresh_process_copy(
        tmp_path, "def test_f():\n    assert f(3) == 6\n\ndef test_other():\n    assert 1 + 1 == 2\n")
    asked = [names[0], names[1], names[3]]
    summary = run.judge_in_fresh_processes(tmp_path, asked, spec, max_children=2)
    meta = json.loads((tmp_path / "mutants" / "pkg" / "mod.py.meta").read_text())
    assert meta["exit_code_by_key"] == {names[0]: 1, names[1]: 0, names[2]: None, names[3]: 33}
    assert summary["judged"] == 3 and summary["killed"] == 1 and summary["no_tests"] == 1
    assert summary["tests"] == 2
    assert summary["limit_s"] == pytest.approx(summary["clean_s"] + 30.0, abs=0.11)
    reach = json.loads((tmp_path / "mutants" / "fresh-process-reach.json").read_text())
    assert reach == {"tests/test_mod.py::test_f": ["pkg.mod.x_f"], "tests/test_mod.py::test_other": []}
    log = (tmp_path / "mutation_testing" / "fresh-process.log").read_text().splitlines()
    assert sorted(line.split(" s ")[0].rsplit(" ", 1)[0] for line in log) == [
        f"{names[0]} exit 1", f"{names[1]} exit 0", f"{names[3]} exit 33"]
    assert sum(line.endswith("(1 tests)") for line in log) == 2


def test_a_mutants_tests_past_the_limit_are_stopped_and_recorded_as_mutmuts_timeout(tmp_path):
    """Mutant 3 sleeps 60 s: its process is stopped at the 1 s limit and the status is 36,
    mutmut's code for a timeout (counted as killed, as mutmut counts it)."""
    run = _run_py()
    names, _ = _fresh_process_copy(tmp_path, "def test_f():\n    assert f(3) == 6\n")
    env = {**__import__("os").environ, "MUTANT_UNDER_TEST": names[2]}
    code, seconds = run._pytest_in(tmp_path / "mutants", ["-p", "no:cacheprovider", "-q",
                                                          "tests/test_mod.py"], env, 1.0)
    assert code == run.TIMEOUT_EXIT == 36
    assert 1.0 <= seconds < 30.0


def test_the_fresh_process_judge_records_nothing_when_the_unmutated_tests_fail(tmp_path):
    run = _run_py()
    names, spec = _fresh_process_copy(tmp_path, "def test_f():\n    assert f(3) == 7\n")
    with pytest.raises(SystemExit, match=r"pkg/mod.py: the unmutated tests tests/test_mod.py "
                                         r"exit 1 in .*; no mutant judged"):
        run.judge_in_fresh_processes(tmp_path, names, spec, max_children=1)
    meta = json.loads((tmp_path / "mutants" / "pkg" / "mod.py.meta").read_text())
    assert set(meta["exit_code_by_key"].values()) == {None}


def test_the_package_table_says_how_many_mutants_were_judged_in_fresh_processes():
    run = _run_py()
    rows = [{"package": "crossval/conformance", "total": 10, "killed": 9, "score": 0.9,
             "unexplained": 0, "date": "d", "wall_s": 5.0, "state": "met",
             "fresh_process": {"module": "crossval/conformance/jaxsim_.py", "args": ["t.py", "-k", "j"],
                               "tests": 9, "limit_s": 280.0, "judged": 7, "killed": 6,
                               "wall_s": 123.4}},
            {"package": "crossval/known", "state": "not yet run"}]
    text = run.package_markdown(rows)
    assert ("crossval/conformance: 7 mutants of crossval/conformance/jaxsim_.py that mutmut left "
            "not killed were judged each in a new process (`t.py -k j`, 9 tests, limit 280.0 s): "
            "6 killed, wall 123.4 s, besides the run's.") in text.splitlines()
    assert "crossval/known:" not in text


def test_the_tests_fingerprint_follows_the_listed_tests_and_their_helpers_only(tmp_path, monkeypatch):
    """Survivors are re-run only when the fingerprint changed: a change in a listed test file or
    in a helper of tests/ (conftest, fakes) must change it; a test module the run does not list
    must not."""
    run = _run_py()
    (tmp_path / "tests").mkdir()
    (tmp_path / "pyproject.toml").write_text(
        '[tool.mutmut]\npytest_add_cli_args_test_selection = ["tests/test_a.py"]\n')
    for name in ("test_a.py", "test_b.py", "conftest.py", "fakes.py"):
        (tmp_path / "tests" / name).write_text("x = 1\n")
    monkeypatch.setattr(run, "ROOT", tmp_path)
    before = run.tests_fingerprint()
    assert run.tests_fingerprint() == before
    (tmp_path / "tests" / "test_b.py").write_text("x = 2\n")
    assert run.tests_fingerprint() == before
    for name in ("test_a.py", "conftest.py", "fakes.py"):
        (tmp_path / "tests" / name).write_text("x = 2\n")
        assert run.tests_fingerprint() != before, name
        (tmp_path / "tests" / name).write_text("x = 1\n")
        assert run.tests_fingerprint() == before
    (tmp_path / "tests" / "data.json").write_text("{}")
    assert run.tests_fingerprint() != before


def test_a_run_that_fails_exits_2_with_one_line_not_1_which_means_below_target(tmp_path):
    """run_package reads its inner run's status: 1 is a scored run below the target, anything
    else a run that failed (then no record is written): a failure must not exit 1."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, str(ROOT / "mutation_testing" / "run.py"), "--package",
                           "crossval/no_such_package"], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "mutation_testing/run.py: --package crossval/no_such_package: not in "
        f"{ROOT / 'mutation_testing' / 'packages.toml'}"]
