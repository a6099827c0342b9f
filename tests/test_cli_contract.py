"""The command line's contract, subcommand by subcommand (models build, models check, run,
table, oracle export, check, check closed-loop, sweep).

Three kinds of promise, each against an expectation that does not come from the code under test:

* exit status: 1 when the command prints a failing result, 0 when it prints a passing one, each
  driven by a real result (an edited model file, a wrong matrix or trajectory file, a wrong
  implementation from tests/oracle_fakes.py, a wrong engine registered as a plugin, a planted
  sweep mutation); the expectation is the documented contract (cli.py's docstring, the
  ``--check`` help "exit 1 if any file is stale");
* every option reaches the computation it names and changes its outcome: a real cheap run where
  there is one, else the function the CLI hands the option to is replaced by a recorder that
  raises :class:`Handed` (a test of the wiring: the expectation is the value as typed);
* every default that README.md or a ``--help`` text states is the value the code uses when the
  option is omitted: the statement is read from the documentation text itself (a help string
  built from the same constant as the code cannot catch a change of that constant: where the
  README also states the value, the README is the witness).
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import inspect
import json
import re
import shutil
import sys
import time
import tomllib
import types
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from crossval import cli

ROOT = Path(__file__).resolve().parents[1]
THIRD = ROOT / "tests" / "data" / "third_robot.toml"
#: The documentation: README.md and the docs pages it points to for the details (the user guide,
#: the oracle guide), one after the other.
DOC_PAGES = ("README.md", "docs/user-guide.md", "docs/oracle.md")
#: The documentation's text with its whitespace collapsed (statements there wrap across lines).
README = " ".join(" ".join((ROOT / page).read_text().split()) for page in DOC_PAGES)


class Handed(Exception):
    """Raised by a recorder in place of the computation: the CLI handed its arguments over."""


def _recorder(monkeypatch, owner, name: str, result=Handed) -> list[dict]:
    """Replace ``owner.name`` by a recorder: each call's arguments, bound to the replaced
    function's signature with its defaults filled in (the values the computation would use),
    are appended to the returned list; then it raises Handed (or returns ``result``)."""
    signature = inspect.signature(getattr(owner, name))
    calls: list[dict] = []

    def record(*args, **kwargs):
        bound = signature.bind(*args, **kwargs)
        bound.apply_defaults()
        calls.append(dict(bound.arguments))
        if result is Handed:
            raise Handed(name)
        return result

    monkeypatch.setattr(owner, name, record)
    return calls


def _main(capsys, *argv) -> tuple[int, str]:
    """(exit status, stdout) of ``crossval ARGV`` run in this process."""
    code = cli.main([str(a) for a in argv])
    return code, capsys.readouterr().out


def _handed(capsys, *argv) -> None:
    """Run ``crossval ARGV`` until a recorder stops it."""
    with pytest.raises(Handed):
        cli.main([str(a) for a in argv])
    capsys.readouterr()


def _help(capsys, *argv) -> str:
    """The ``--help`` text of a command, whitespace collapsed."""
    with pytest.raises(SystemExit) as exc:
        cli.main([*argv, "--help"])
    assert exc.value.code == 0
    return " ".join(capsys.readouterr().out.split())


def _stated(text: str, pattern: str) -> str:
    """The first group of ``pattern`` in a documentation text (a missing statement fails)."""
    m = re.search(pattern, text)
    assert m, f"the documentation no longer says {pattern!r}"
    return m.group(1)


#: The one seed README.md states for the published results ("seed 20161, from the results.json
#: of the crossval run above"); every command's --help states its own default seed.
README_SEED = int(_stated(README, r"seed (\d+), from the `results.json` of the `crossval run`"))


def _shift_column(src: Path, dst: Path, column: str, delta: float, after: float = 0.0,
                  keep_rows: int | None = None, drop: str = "") -> Path:
    """Copy a CSV of the oracle's formats (``#`` comments, a header row, numbers) with
    ``delta`` added to ``column`` in every row whose time is > ``after``; ``keep_rows``: only
    the first so many data rows; ``drop``: a text removed from the comment lines."""
    lines = src.read_text().splitlines()
    out, header, n = [], None, 0
    for line in lines:
        if line.startswith("#"):
            out.append(line.replace(drop, "") if drop else line)
        elif header is None:
            header = line.split(",")
            out.append(line)
        else:
            n += 1
            if keep_rows is not None and n > keep_rows:
                break
            cells = line.split(",")
            if float(cells[header.index("t")]) > after:
                i = header.index(column)
                cells[i] = repr(float(cells[i]) + delta)
            out.append(",".join(cells))
    dst.write_text("\n".join(out) + "\n")
    return dst


# -- a right and a wrong engine, registered as an entry-point plugin would be -----------------
def _load_twin_class():
    """tests/plugin_pkg's TwinEngine (the Lagrangian as an engine), imported from its file."""
    path = ROOT / "tests" / "plugin_pkg" / "crossval_twin" / "__init__.py"
    spec = importlib.util.spec_from_file_location("cli_contract_twin_base", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.TwinEngine


@pytest.fixture
def plugin_engines(monkeypatch):
    """Two engines registered for this test only: ``cli_twin`` (the Lagrangian: every check
    passes) and ``cli_wrong`` (the same with G scaled by 1 + 1e-6, a million times the 1e-12
    matrix bound: its gravity check fails, nothing else changes)."""
    from crossval import engines as registry
    from crossval.checks import tolerances

    base = _load_twin_class()

    def simulate(self, *args, **kwargs):  # the twin names its trajectories "twin"
        tr = base.simulate(self, *args, **kwargs)
        tr.source = self.name
        return tr

    def named(name, **methods):
        rows = tuple(dataclasses.replace(t, engine=name) for t in base.TOLERANCES)
        return type(name, (base,), {"name": name, "TOLERANCES": rows, "simulate": simulate,
                                    **methods})

    module = types.ModuleType("cli_contract_engines")
    module.Right = named("cli_twin")
    module.Wrong = named("cli_wrong", gravity=lambda self, q: base.gravity(self, q) * (1 + 1e-6))
    monkeypatch.setitem(sys.modules, module.__name__, module)
    monkeypatch.setitem(registry.registry(), "cli_twin", f"{module.__name__}:Right")
    monkeypatch.setitem(registry.registry(), "cli_wrong", f"{module.__name__}:Wrong")
    monkeypatch.setattr(registry, "_CLASSES", dict(registry._CLASSES))
    monkeypatch.setattr(tolerances, "TOLERANCES", dict(tolerances.TOLERANCES))
    return module


# =============================================================================================
# models build
# =============================================================================================
def test_models_build_check_exits_1_on_a_real_stale_file_and_0_when_fresh(tmp_path, capsys):
    """Class (a): ``--check`` that returns 0 on a stale file (its help: "exit 1 if any file is
    stale"), or that writes; class (b): ``--check`` not passed on (the build rewrites)."""
    stale_status = int(_stated(_help(capsys, "models", "build"),
                               r"--check write nothing; exit (\d) if any file is stale(?!\w)"))
    out = tmp_path / "m"
    code, text = _main(capsys, "models", "build", "--params", THIRD, "--out", out)
    assert code == 0 and text.count("wrote ") == 3, text
    assert _main(capsys, "models", "build", "--check", "--params", THIRD, "--out", out) == (
        0, "all model files are fresh\n")
    edited = out / "mjcf" / "four_pendulum_sphere_third_robot.xml"
    edited.write_text(edited.read_text() + "<!-- edited by hand -->\n")
    before = edited.read_text()
    code, text = _main(capsys, "models", "build", "--check", "--params", THIRD, "--out", out)
    assert code == stale_status
    assert text.splitlines() == [f"stale: {edited} differs from what 'crossval models build' "
                                 "writes"]
    assert edited.read_text() == before  # --check writes nothing
    code, text = _main(capsys, "models", "build", "--params", THIRD, "--out", out)
    assert (code, text) == (0, f"wrote {edited}\n")  # only the edited file is rewritten


def test_models_build_out_and_params_reach_the_files(tmp_path, capsys):
    """Class (b): ``--out`` not where the files go, ``--params`` not the robot written. The
    expectation: README's layout (DIR/urdf/, DIR/mjcf/, ``four_pendulum_sphere_<robot>``) and
    the TOML file's own numbers, read here with tomllib: the MJCF's shell has mass M and the
    solid-sphere inertia 2/5 M R^2, each of the four bobs mass m at distance r_p."""
    robot = tomllib.loads(THIRD.read_text())
    out = tmp_path / "elsewhere"
    assert _main(capsys, "models", "build", "--params", THIRD, "--out", out)[0] == 0
    stem = f"four_pendulum_sphere_{robot['name']}"
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()) == [
        f"mjcf/{stem}.xml", f"urdf/{stem}.urdf", f"urdf/{stem}_paper_coords.urdf"]
    inertials = ET.parse(out / "mjcf" / f"{stem}.xml").getroot().iter("inertial")
    masses = [(float(e.get("mass")), [float(v) for v in e.get("pos").split()],
               [float(v) for v in e.get("diaginertia").split()]) for e in inertials]
    shell, bobs = masses[0], masses[1:]
    assert shell[0] == robot["M"] and len(bobs) == 4
    assert shell[2] == pytest.approx([0.4 * robot["M"] * robot["R"] ** 2] * 3, rel=1e-14)
    for mass, pos, _ in bobs:
        assert mass == robot["m"] and float(np.linalg.norm(pos)) == pytest.approx(robot["r_p"],
                                                                                 rel=1e-14)


@pytest.fixture
def models_copy(tmp_path, monkeypatch):
    """The committed models/ copied to a temporary folder that crossval reads as models/."""
    from crossval import models

    copy = tmp_path / "models"
    shutil.copytree(models.MODELS_DIR, copy)
    monkeypatch.setattr(models, "MODELS_DIR", copy)
    return copy


def _edit_paper_bob_mass(models_dir: Path) -> Path:
    """The paper MJCF with its first bob's mass 0.25 written as 0.3 (what a hand edit does)."""
    path = models_dir / "mjcf" / "four_pendulum_sphere.xml"
    text = path.read_text()
    assert text.count('mass="0.25"') == 4
    path.write_text(text.replace('mass="0.25"', 'mass="0.3"', 1))
    return path


def test_models_build_default_folder_is_models(models_copy, capsys):
    """Class (c): the help's "--out DIR ... (default: every preset's committed files in
    models/)": without --out the check reads models/ (here a copy, one file edited) and names
    exactly that file; the help's layout "DIR/urdf/ and DIR/mjcf/" is that of models/."""
    urdf, mjcf, stated = re.search(
        r"--out DIR write the robot's files into DIR/(\w+)/ and DIR/(\w+)/ \(default: every "
        r"preset's committed files in (\w+)/\)(?!\w)", _help(capsys, "models", "build")).groups()
    assert stated == models_copy.name
    assert sorted(p.name for p in models_copy.iterdir()) == sorted([urdf, mjcf])
    assert _main(capsys, "models", "build", "--check") == (0, "all model files are fresh\n")
    edited = _edit_paper_bob_mass(models_copy)
    code, text = _main(capsys, "models", "build", "--check")
    assert code == 1 and text == (f"stale: {edited} differs from what 'crossval models build' "
                                  "writes\n")


def test_models_build_says_when_nothing_is_written_and_names_its_faults(tmp_path, capsys):
    """What the command prints when every file is already what it would write (nothing
    rewritten), and its one-line errors (cli.py: "crossval: <message>", status 2, before any
    file is written): ``--params`` without ``--out`` (another robot's files never go over the
    presets' committed ones in models/) and an ``--out`` that cannot be written, each naming
    the option at fault."""
    out = tmp_path / "m"
    assert _main(capsys, "models", "build", "--params", THIRD, "--out", out)[0] == 0
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    assert _main(capsys, "models", "build", "--params", THIRD, "--out", out) == (
        0, "model files already up to date\n")
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == stamps
    assert cli.main(["models", "build", "--params", str(THIRD)]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "crossval: --params: another robot's files go to a folder of their own: give --out DIR "
        "(models/ holds the presets' committed files)"]
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    assert cli.main(["models", "build", "--params", str(THIRD), "--out",
                     str(blocker / "m")]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.splitlines() == [
        f"crossval: --out: cannot write to {blocker / 'm'} (Not a directory)"]


# =============================================================================================
# models check
# =============================================================================================
def test_models_check_fails_on_edited_model_files(models_copy, capsys):
    """Class (a): ``return 0 if report.ok else 1`` made ``return 0``. The engines load the
    files of models/ (a copy); one bob's mass edited 0.25 -> 0.3 in the MJCF is 5 % of the
    total mass (2): MuJoCo's parity must fail, and the file is stale."""
    code, text = _main(capsys, "models", "check", "--preset", "paper", "-n", "2")
    assert code == 0 and text.endswith("result: PASS\n"), text
    edited = _edit_paper_bob_mass(models_copy)
    code, text = _main(capsys, "models", "check", "--preset", "paper", "-n", "2")
    assert code == 1 and text.endswith("result: FAIL\n"), text
    assert f"STALE: {edited}" in text
    mujoco = next(ln for ln in text.splitlines() if ln.startswith("[paper / mujoco]"))
    assert mujoco.endswith("FAIL") and float(mujoco.split()[-2]) == pytest.approx(0.05)


@pytest.mark.parametrize("argv, n, seed, presets", [
    (["-n", "3", "--preset", "paper"], 3, None, ["paper"]),
    (["--seed", "11", "--preset", "paper"], None, 11, ["paper"]),
    (["--preset", "prototype", "--preset", "paper"], None, None, ["prototype", "paper"]),
], ids=["n", "seed", "preset-repeated"])
def test_models_check_options_reach_the_check(argv, n, seed, presets, capsys):
    """Class (b): ``-n``, ``--seed``, ``--preset`` parsed but not passed to the check. A real
    check (-n 2 unless -n is the option): its header names the samples and seed it drew, and
    it checks the presets asked for, in that order (not the default, every preset in the
    registry's order)."""
    argv = argv if n else [*argv, "-n", "2"]
    code, text = _main(capsys, "models", "check", *argv)
    assert code == 0
    header = text.splitlines()[0]
    assert header.startswith(f"crossval models check: {n or 2} pendulum-angle sets")
    if seed is not None:
        assert f", seed {seed}," in header
    checked = list(dict.fromkeys(re.findall(r"^\[(\w+) / ", text, flags=re.M)))
    assert checked == presets


def test_models_check_defaults_are_the_documented_ones(monkeypatch, capsys):
    """Class (c): the help's "-n N random pendulum-angle sets per engine (default 50)", "--seed
    (default 20161)" (README's seed) and "--preset ... default all", against what the check
    receives. 50 samples is the coverage of the parity check over the pendulum angles (README's
    "50 angle sets")."""
    from crossval.checks import model_parity as modelcheck

    text = _help(capsys, "models", "check")
    calls = _recorder(monkeypatch, modelcheck, "run")
    _handed(capsys, "models", "check")
    (call,) = calls
    assert call["n_samples"] == int(_stated(text, r"-n N random pendulum-angle sets per engine "
                                                  r"\(default (\d+)\)"))
    assert call["seed"] == int(_stated(text, r"--seed SEED seed of every random draw "
                                             r"\(default (\d+)\)")) == README_SEED
    assert "default all" in text and call["presets"] is None  # None: every preset


# =============================================================================================
# run
# =============================================================================================
def _run_real(capsys, out: Path, engine: str) -> tuple[int, str, dict]:
    code, text = _main(capsys, "run", "--quick", "--engines", engine, "--scenarios", "free_slow",
                       "--jobs", "1", "--closed-loop", "--seed", "7", "--out", out)
    return code, text, json.loads((out / "results.json").read_text())


def test_run_exits_1_with_a_wrong_engine_and_0_with_a_right_one(plugin_engines, tmp_path,
                                                                capsys):
    """Class (a): ``return 0 if results["summary"]["ok"] else 1`` made ``return 0``; class (b):
    the run options as typed, recorded in results.json (--engines, --scenarios, --jobs,
    --quick, --closed-loop with no name, --seed) and --out as the folder written; class (c):
    --quick's "1-s horizons, 20 configurations" (its help) in the results. A real quick run of
    one scenario on one plugin engine (about 3 s each): the wrong engine's G is off by 1e-6
    relative, so its gravity check fails and the printed counts say so."""
    code, text, res = _run_real(capsys, tmp_path / "right", "cli_twin")
    assert code == 0 and res["summary"]["ok"]
    assert text.splitlines()[-1] == f"{len(res['checks'])} passed, 0 failed"
    assert res["options"]["engines"] == ["cli_twin"] and res["options"]["scenarios"] == [
        "free_slow"]
    assert (res["options"]["jobs"], res["options"]["quick"], res["options"]["closed_loop"],
            res["options"]["seed"]) == (1, True, [], 7)
    assert sorted(p.name for p in (tmp_path / "right").iterdir()) == ["index.html",
                                                                      "results.json"]
    quick = re.search(r"--quick the paper's three scenarios \(unless --scenarios\) at (\d+)-s "
                      r"horizons, (\d+) configurations", _help(capsys, "run"))
    assert res["scenarios"]["free_slow"]["t_end"] == float(quick.group(1))  # a 5-s scenario
    assert res["matrices"]["n_configs"] == int(quick.group(2))
    code, text, res = _run_real(capsys, tmp_path / "wrong", "cli_wrong")
    failed = [c for c in res["checks"] if not c["passed"]]
    assert code == 1 and failed
    assert {(c["engine"], c["quantity"]) for c in failed} == {("cli_wrong", "gravity")}
    assert "matrices: 3 passed, 1 failed" in text.splitlines()
    assert text.splitlines()[-1] == f"{len(res['checks']) - len(failed)} passed, " \
                                    f"{len(failed)} failed"


@pytest.fixture
def run_options(monkeypatch, tmp_path):
    """run_validation replaced by a recorder; the working folder a temporary one (the default
    --out is relative to it). Returns the recorded calls."""
    from crossval.studies import run as run_module

    monkeypatch.chdir(tmp_path)
    return _recorder(monkeypatch, run_module, "run_validation")


@pytest.mark.parametrize("argv, field, value", [
    (["--engines", "pinocchio", "mujoco"], "engines", ("pinocchio", "mujoco")),
    (["--scenarios", "free_slow", "paper_free"], "scenarios", ("free_slow", "paper_free")),
    (["--preset", "prototype"], "preset", "prototype"),
    (["--params", str(THIRD)], "params_file", str(THIRD)),
    (["--jobs", "3"], "jobs", 3),
    (["--quick"], "quick", True),
    (["--seed", "5"], "seed", 5),
    (["--closed-loop", "line", "turn"], "closed_loop", ("line", "turn")),
    (["--closed-loop"], "closed_loop", ()),
], ids=["engines", "scenarios", "preset", "params", "jobs", "quick", "seed", "closed-loop",
        "closed-loop-none"])
def test_run_options_reach_the_run_options(argv, field, value, run_options, capsys):
    """Class (b): a run option parsed but not put into RunOptions (or put under another
    field): the RunOptions handed to run_validation carry the value as typed."""
    _handed(capsys, "run", *argv)
    options = run_options[0]["options"]
    assert getattr(options, field) == value
    if field == "preset":
        assert options.robot().name == "prototype"
    if field == "params_file":
        assert options.robot().name == tomllib.loads(THIRD.read_text())["name"]
    if field == "closed_loop":
        assert options.closed_loop_names() == value


def test_run_out_default_is_reports(run_options, tmp_path, capsys):
    """Class (c): the help's "--out ... (default reports/; ...)": without --out (and without
    --quick) the folder checked and created before any work is reports/ (tests/test_cli.py
    checks reports/quick/ with --quick)."""
    stated = _stated(_help(capsys, "run"), r"--out OUT output folder \(default (\w+)/;")
    _handed(capsys, "run")
    assert [p.name for p in tmp_path.iterdir()] == [stated]
    assert list((tmp_path / stated).iterdir()) == []  # that folder itself, not one inside it


@pytest.mark.parametrize("cores, expected", [(8, "2"), (1, "1")])
def test_run_jobs_default_is_the_documented_one(cores, expected, run_options, monkeypatch,
                                                capsys):
    """Class (c): README's "`--jobs 2`, the default" and the help's "(default: 2, or 1 on a
    1-core machine)", with the machine's core count set to 8 and to 1."""
    monkeypatch.setattr(cli.os, "cpu_count", lambda: cores)
    text = _help(capsys, "run")
    stated = re.search(r"--jobs JOBS scenarios in N parallel processes \(default: (\d+), or "
                       r"(\d+) on a 1-core machine\)", text)
    assert stated and _stated(README, r"`--jobs (\d+)`, the default") == stated.group(1)
    _handed(capsys, "run")
    assert run_options[0]["options"].jobs == int(stated.group(1 if cores > 1 else 2)) == \
        int(expected)


def test_run_defaults_are_the_documented_ones(run_options, capsys):
    """Class (c): without options the run is the one README describes: the paper preset
    (help "default paper"), seed 20161 (README and help), every engine that loads and every
    named scenario (help), all four closed-loop scenarios (help "line, turn, stop,
    disturbance; default: all"), not quick, and README's "200 configurations" for the matrix
    checks (the number of configurations M, V + G and G are compared at: their coverage)."""
    from crossval.foundations.scenarios import SCENARIOS

    text = _help(capsys, "run")
    _handed(capsys, "run")
    options = run_options[0]["options"]
    assert options.preset == _stated(text, r"--preset PRESET robot preset \(paper, prototype; "
                                           r"default (\w+)\)") and options.params_file is None
    assert options.seed == int(_stated(text, r"--seed SEED seed of every random draw "
                                             r"\(default (\d+)\)")) == README_SEED
    assert options.engines is None and options.scenarios is None and not options.quick
    assert options.scenario_names() == tuple(SCENARIOS)
    closed = _stated(text, r"closed-loop scenarios to run \(([\w, ]+); default: all")
    assert options.closed_loop_names() == tuple(closed.split(", "))
    assert options.n_configs == int(_stated(README, r"M\(q\) vs Lagrangian, relative \((\d+) "
                                                    r"configurations\)"))


def test_run_quick_is_what_its_help_and_readme_say(run_options, capsys):
    """Class (c): ``--quick`` is "the paper's three scenarios (unless --scenarios) ... three
    known-answer cases ... no closed loop" (help) and "runs straight_line, slope and sliding"
    (README), with 1-s horizons and 20 configurations (README); the expectation is those
    texts."""
    from crossval.families.known.run import known_cases_for

    text = _help(capsys, "run")
    assert "the paper's three scenarios (unless --scenarios) at 1-s horizons, 20 configurations" \
           ", three known-answer cases, no Table 1 and no closed loop" in text
    _handed(capsys, "run", "--quick")
    options = run_options[0]["options"]
    names = options.scenario_names()
    assert len(names) == 3 and all(n.startswith("paper_") for n in names)
    assert options.closed_loop_names() == ()
    stated = re.search(r"`crossval run --quick` runs (\w+), (\w+) and (\w+) and names the others",
                       README)
    assert stated and known_cases_for(options)[0] == stated.groups()


def test_run_prints_the_summary_and_progress_readme_describes(monkeypatch, tmp_path, capsys):
    """What ``crossval run`` prints around its checks, with the checks replaced by a stand-in
    (their results are the other tests'): README's "a summary line per area", an engine that
    does not load "listed ... as NOT RUN with the reason", a scenario the robot cannot run
    "named as not run", where the report went and how long it took, and the total; on stderr
    "a progress line per step ..., the report's rendering included" (the run's own steps, then
    the report as one more). The results handed to the report carry the figures the workers
    drew and the summary of an earlier sweep in the same folder (README: "the report's sweep
    section")."""
    from crossval import report
    from crossval.studies import run as run_module

    out = tmp_path / "r"
    out.mkdir()
    sweep = {"distributions": {}, "worst": {}, "n_cases": 3}
    (out / "sweep_summary.json").write_text(json.dumps(sweep))
    summary = {"areas": {"matrices": {"passed": 3, "failed": 1},
                         "scenarios": {"passed": 5, "failed": 0}},
               "engines_missing": {"drake": "No module named 'pydrake'"},
               "scenarios_not_run": {"slope": "starts off the ground"},
               "total": {"passed": 8, "failed": 1}, "ok": False}

    def run_validation(options, progress, svgs):
        for i, label in enumerate(["models check", "M, V, G against the reference"]):
            progress(label, i, 2)
            progress(label, i + 1, 2)
        svgs["free_slow"] = "<svg/>"
        return {"summary": summary, "timings_s": {"total": 12.34}}

    handed = {}

    def write_outputs(results, out_dir, svgs):
        handed.update(results=results, out_dir=out_dir, svgs=svgs)
        return out_dir / "results.json", out_dir / "index.html"

    monkeypatch.setattr(run_module, "run_validation", run_validation)
    monkeypatch.setattr(report, "write_outputs", write_outputs)
    t0 = time.perf_counter()
    code = cli.main(["run", "--out", str(out)])
    wall = time.perf_counter() - t0
    captured = capsys.readouterr()
    assert code == 1
    assert handed["out_dir"] == out and handed["svgs"] == {"free_slow": "<svg/>"}
    assert handed["results"]["sweep"] == {"source": str(out / "sweep_summary.json"),
                                          "summary": sweep}
    *lines, wrote, total = captured.out.splitlines()
    assert lines == ["matrices: 3 passed, 1 failed", "scenarios: 5 passed, 0 failed",
                     "NOT RUN: drake (No module named 'pydrake')",
                     "NOT RUN: scenario slope (starts off the ground)"]
    m = re.fullmatch(rf"wrote {re.escape(str(out / 'index.html'))} and "
                     rf"{re.escape(str(out / 'results.json'))} in ([\d.]+) s \(the checks 12\.3 "
                     r"s, then the report\)", wrote)
    assert m and 0 <= float(m.group(1)) <= wall + 0.05, wrote
    assert total == "8 passed, 1 failed"
    steps = [re.fullmatch(r"\[[#.]+\] (\d+)/(\d+) (.*)", ln).groups()
             for ln in captured.err.splitlines()]
    assert steps == [("0", "3", "models check"), ("1", "3", "models check"),
                     ("1", "3", "M, V, G against the reference"),
                     ("2", "3", "M, V, G against the reference"),
                     ("2", "3", "report: figures, index.html, results.json"),
                     ("3", "3", "report written")]


def test_run_interrupted_stops_with_one_line_and_status_130(monkeypatch, tmp_path, capsys):
    """README: "Ctrl-C stops ... with `crossval: interrupted; earlier output left as it was`
    and status 130" (the real signal, in a fresh process: tests/test_cli.py)."""
    from crossval.studies import run as run_module

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_module, "run_validation", interrupted)
    assert cli.main(["run", "--out", str(tmp_path / "r")]) == 130
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.splitlines() == [
        _stated(README, r"Ctrl-C stops within about \d+ s with `([^`]+)` and status 130")]
    assert int(_stated(README, r"`crossval: interrupted; [^`]+` and status (\d+)")) == 130


def test_run_jobs_default_on_a_machine_of_unknown_core_count(run_options, monkeypatch, capsys):
    """``os.cpu_count()`` is None where the count cannot be read: the default is then one
    process, as ``oracle export`` chooses on such a machine (its own rule, crossval's for every
    pool: "one on a 1-core machine")."""
    export = importlib.import_module("crossval.oracle.export")
    monkeypatch.setattr(cli.os, "cpu_count", lambda: None)
    calls = _recorder(monkeypatch, export, "_compute_scenarios")
    _handed(capsys, "oracle", "export", "o", "--quick", "--verify", "none")
    _handed(capsys, "run")
    assert run_options[0]["options"].jobs == calls[0]["jobs"] == 1


def test_run_into_a_folder_in_use_names_the_option(monkeypatch, tmp_path, capsys):
    """A second ``crossval run`` into a folder another run holds stops before any work with one
    line naming ``--out`` and the folder (cli.py: one line naming the option at fault, status
    2; the lock itself: tests/test_cli_newcomer.py)."""
    from crossval.foundations.outputs import folder_lock
    from crossval.studies import run as run_module

    def no_work(*args, **kwargs):
        raise AssertionError("the run started in a folder another run holds")

    monkeypatch.setattr(run_module, "run_validation", no_work)
    folder = tmp_path / "r"
    folder.mkdir()
    with folder_lock(folder, "held here"):
        assert cli.main(["run", "--out", str(folder)]) == 2
    captured = capsys.readouterr()
    (line,) = captured.err.splitlines()
    assert captured.out == "" and line.startswith(f"crossval: --out {folder}: "), line


# =============================================================================================
# table
# =============================================================================================
def test_table_exits_1_when_its_engine_cross_check_fails(monkeypatch, capsys):
    """Class (a): the table's engine cross-check is its failing result. The real computation,
    then one engine's CoM difference planted 1e-3 R (far beyond its bound) and another engine
    marked skipped: exit 1, one stderr line per failed engine naming it, the table printed."""
    from crossval.studies import table1

    real = table1.compute_table

    def planted(*a, **k):
        result = real(*a, **k)
        engines = result["designs"]["four_pendulums"]["engines"]
        first, second = list(engines)[:2]
        engines[first]["com_max_abs_over_R"] = 1e-3
        engines[second] = {"skipped": "planted"}
        return result

    monkeypatch.setattr(table1, "compute_table", planted)
    code = cli.main(["table", "--seed", "3", "--n-samples", "100"])
    out, err = capsys.readouterr()
    assert code == 1 and out.startswith("Table 1 (DeJong et al. 2016), computed")
    lines = [ln for ln in err.splitlines() if ln.startswith("crossval table:")]
    assert len(lines) == 2, err
    assert "engine cross-check failed for " in lines[0] and ": 0.001 against the bound" in lines[0]
    assert lines[1].endswith("(skipped: planted)") and ": inf against" in lines[1]


def test_table_prints_its_verdicts_and_exits_0(capsys):
    """Class (a) as far as it applies: the cells' verdicts are findings (four cells are "not
    reproduced" by the paper's own numbers), so with the engine cross-check passing it exits 0
    with them printed; class (b):
    ``--seed`` and ``--n-samples`` reach the computation (the header and the sampled minimum
    name them, and another seed draws another mean). A real table at the smallest sample count
    it accepts (100; about 1.5 s)."""
    code, text = _main(capsys, "table", "--seed", "3", "--n-samples", "100")
    assert code == 0
    assert text.startswith("Table 1 (DeJong et al. 2016), computed: seed 3, n_samples 100,")
    assert "\nnot reproduced:\n  four_sliders eccentricity:" in text
    assert "sampled minimum over 100 uniform samples" in text
    mean3 = float(re.search(r"four_pendulums .*\n.*\n.*eccentricity\s+[\d.]+-[\d.]+ %, mean "
                            r"([\d.]+)", text).group(1))
    code, text = _main(capsys, "table", "--seed", "4", "--n-samples", "100", "--json")
    doc = json.loads(text)
    assert code == 0 and (doc["meta"]["seed"], doc["meta"]["n_samples"]) == (4, 100)
    assert round(100 * doc["designs"]["four_pendulums"]["eccentricity"]["mean"], 2) != mean3


def test_table_defaults_are_the_documented_ones(monkeypatch, capsys):
    """Class (c): the help's "--seed ... (default 20161)" (README's seed) and README's "default
    200000 Monte-Carlo samples per design" against what compute_table receives. The help's
    numbers are written from the code's own constants, so README is the witness: 200000 samples
    put the mean eccentricity's standard error near 0.1 % of its value, the resolution the
    table's comparison with the paper's printed figures needs."""
    from crossval.studies import table1

    text = _help(capsys, "table")
    calls = _recorder(monkeypatch, table1, "compute_table")
    _handed(capsys, "table")
    assert calls[0]["seed"] == int(_stated(text, r"--seed SEED seed of the Monte-Carlo samples "
                                                 r"\(default (\d+)\)")) == README_SEED
    assert calls[0]["n_samples"] == int(_stated(
        README, r"\(default (\d+) Monte-Carlo samples per design\)")) == int(_stated(
            text, r"Monte-Carlo samples per design \(default (\d+)\)"))


# =============================================================================================
# oracle export
# =============================================================================================
@pytest.fixture(scope="module")
def quick_export(tmp_path_factory):
    """``crossval oracle export DIR --quick --verify none`` (0.5-s horizons): its folder."""
    out = tmp_path_factory.mktemp("quick_export")
    assert cli.main(["oracle", "export", str(out), "--quick", "--verify", "none"]) == 0
    return out


@pytest.fixture(scope="module")
def full_export(tmp_path_factory):
    """``crossval oracle export DIR`` with no option (about 1.5 s): its folder."""
    out = tmp_path_factory.mktemp("full_export")
    assert cli.main(["oracle", "export", str(out)]) == 0
    return out


def test_export_defaults_are_the_documented_ones(full_export, capsys):
    """Class (c): README's "without `--quick`: all 18 configurations, whole horizons" and
    "`--verify samples`, the default", the help's "--table1 add the paper's Table 1" (absent
    without it) and "instead of the paper preset", against the document written. The 18
    configurations are the matrix checks' coverage (near-singular and symmetric ones among
    them); whole horizons are what a full check compares."""
    from crossval.foundations.scenarios import SCENARIOS

    doc = json.loads((full_export / "oracle.json").read_text())
    text = _help(capsys, "oracle", "export")
    assert len(doc["configurations"]) == int(_stated(
        README, r"without `--quick`: all (\d+) configurations, whole horizons"))
    assert {k: v["t_end"] for k, v in doc["scenarios"].items()} == {
        k: s.t_end for k, s in SCENARIOS.items()}
    assert doc["generator"]["verify"] == _stated(README, r"`--verify (\w+)`, the default") == \
        _stated(text, r"--verify \{samples,integration,none\} (\w+) \(default\)")
    assert "verified against pinocchio" in doc["generator"]["source"]
    assert doc["table1"] is None and doc["params"]["name"] == "paper"


def test_export_quick_verify_and_params_reach_the_document(quick_export, tmp_path, capsys):
    """Class (b): ``--quick`` (help: "10 configurations, horizons capped at 0.5 s"),
    ``--verify none`` and ``--params`` in the document written (real exports, 0.5 s each)."""
    doc = json.loads((quick_export / "oracle.json").read_text())
    text = _help(capsys, "oracle", "export")
    n, cap = re.search(r"--quick (\d+) configurations, horizons capped at ([\d.]+) s",
                       text).groups()
    assert len(doc["configurations"]) == int(n) and doc["generator"]["quick"] is True
    assert max(v["t_end"] for v in doc["scenarios"].values()) == float(cap)
    assert doc["generator"]["verify"] == "none" and doc["generator"]["source"].endswith(
        "unverified")
    code, text = _main(capsys, "oracle", "export", tmp_path / "third", "--quick", "--params",
                       THIRD)
    robot = tomllib.loads(THIRD.read_text())
    assert code == 0 and f"robot {robot['name']!r}" in text
    doc = json.loads((tmp_path / "third" / "oracle.json").read_text())
    assert {k: doc["params"][k] for k in ("name", "R", "M", "m", "r_m", "r_p")} == {
        k: robot[k] for k in ("name", "R", "M", "m", "r_m", "r_p")}


@pytest.mark.parametrize("argv, expected", [
    (["--quick"], {"quick": True}),
    (["--table1"], {"table1": True}),
    (["--verify", "integration"], {"verify": "integration"}),
    (["--verify", "none"], {"verify": "none"}),
    ([], {"quick": False, "table1": False, "verify": "samples"}),
], ids=["quick", "table1", "verify-integration", "verify-none", "none"])
def test_export_options_reach_export(argv, expected, monkeypatch, tmp_path, capsys):
    """Class (b): the export's options as typed at the function they are handed to (``--table1``
    costs ~50 s really: intercepted), and class (c): without them, the help's defaults (no
    quick, no Table 1, "samples (default)")."""
    export = importlib.import_module("crossval.oracle.export")  # the package has a function
    calls = _recorder(monkeypatch, export, "export")
    _handed(capsys, "oracle", "export", tmp_path / "o", *argv)
    assert {k: calls[0][k] for k in expected} == expected
    assert calls[0]["directory"] == str(tmp_path / "o")


@pytest.mark.parametrize("cores, jobs", [(8, 2), (1, 1)])
def test_export_computes_its_scenarios_in_two_processes(cores, jobs, monkeypatch, tmp_path,
                                                        capsys):
    """Class (c): README's "The scenarios are computed in two processes" (one on a 1-core
    machine: crossval's rule for every pool) when the command gives no job count."""
    export = importlib.import_module("crossval.oracle.export")
    assert "The scenarios are computed in two processes" in README
    monkeypatch.setattr(export.os, "cpu_count", lambda: cores)
    calls = _recorder(monkeypatch, export, "_compute_scenarios")
    _handed(capsys, "oracle", "export", tmp_path / "o", "--quick", "--verify", "none")
    assert calls[0]["jobs"] == jobs


def test_export_that_fails_its_verification_exits_2_and_writes_nothing(plugin_engines,
                                                                       monkeypatch, tmp_path,
                                                                       capsys):
    """Class (a) for export, whose failing result is an error (crossval/oracle/export.py: "A
    disagreement raises CrossvalError and nothing is written"; cli.py: one line, status 2):
    verified against an engine whose G is off by 1e-6 relative."""
    export = importlib.import_module("crossval.oracle.export")
    monkeypatch.setattr(export, "verifier_engine", lambda params: plugin_engines.Wrong(params))
    code = cli.main(["oracle", "export", str(tmp_path / "o"), "--quick"])
    err = capsys.readouterr().err.splitlines()
    assert code == 2 and err[-1].startswith("crossval: oracle export: cli_wrong and the "
                                            "Lagrangian disagree on gravity")
    assert err[-1].endswith("nothing written")
    assert not (tmp_path / "o" / "oracle.json").exists()


# =============================================================================================
# check
# =============================================================================================
def test_check_matrices_exit_status_follows_the_result(quick_export, tmp_path, capsys):
    """Class (a): a wrong matrices file (one entry of M off by 1e-6, 1e4 times the 1e-10
    bound) exits 1 and prints the failure; the exported one exits 0."""
    good = quick_export / "oracle.json"
    code, text = _main(capsys, "check", "--matrices", good)
    assert code == 0 and ": 5 passed, 0 failed" in text.splitlines()[0]
    doc = json.loads(good.read_text())
    doc["configurations"][0]["M"][0][0] += 1e-6
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    code, text = _main(capsys, "check", "--matrices", bad)
    assert code == 1 and ": 4 passed, 1 failed" in text.splitlines()[0]
    assert "  FAIL mass_matrix: worst M[0,0]" in text


def test_check_trajectory_exit_status_follows_the_result(quick_export, tmp_path, capsys):
    """Class (a): a trajectory whose contact path is off by 1e-3 R exits 1; the exported one
    exits 0; a passing and a failing file together exit 1 (every report must pass)."""
    good = quick_export / "trajectories" / "double_half.csv"
    code, text = _main(capsys, "check", "--trajectory", good, "--quick")
    assert code == 0 and "PASS trajectory:double_half" in text
    bad = _shift_column(good, tmp_path / "bad.csv", "x", 1e-3)
    code, text = _main(capsys, "check", "--trajectory", bad, "--quick")
    assert code == 1 and "FAIL trajectory:double_half: worst contact path (x, y) 0.001" in text
    code, text = _main(capsys, "check", "--matrices", quick_export / "oracle.json",
                       "--trajectory", bad, "--quick")
    assert code == 1 and "PASS mass_matrix" in text and "FAIL trajectory:double_half" in text


def test_check_impl_exit_status_follows_the_result(capsys):
    """Class (a): a wrong implementation (tests/oracle_fakes.py's gravity sign) exits 1 with
    its failures printed; the Lagrangian adapter exits 0."""
    code, text = _main(capsys, "check", "--impl", "crossval.oracle.adapters:lagrangian",
                       "--quick")
    assert code == 0 and " 0 failed" in text.splitlines()[0]
    code, text = _main(capsys, "check", "--impl", "tests.oracle_fakes:GravitySignModel",
                       "--quick")
    assert code == 1 and "fake_gravity_sign (quick):" in text.splitlines()[0]
    assert "  FAIL gravity:" in text and "  FAIL bias:" in text


def test_check_tier_default_is_exact_and_tier_reaches_the_check(quick_export, tmp_path, capsys):
    """Class (c): README's "the default is `exact`" with its tier bounds ("`exact` 1e-7,
    `tight_contact` 1e-5"); class (b): ``--tier``. A path off by the bounds' geometric mean
    (1e-6 R) fails without --tier and passes at tight_contact."""
    exact, tight = (float(v) for v in re.search(r"`exact` ([\d.e-]+), `tight_contact` "
                                                r"([\d.e-]+)", README).groups())
    assert _stated(README, r"Pass/fail is at the tier you choose: .*? the default is `(\w+)`") \
        == "exact"
    path = _shift_column(quick_export / "trajectories" / "double_half.csv",
                         tmp_path / "off.csv", "x", float(np.sqrt(exact * tight)))
    code, text = _main(capsys, "check", "--trajectory", path, "--quick")
    assert code == 1 and "tier exact: grade tight_contact" in text
    code, text = _main(capsys, "check", "--trajectory", path, "--quick", "--tier",
                       "tight_contact")
    assert code == 0 and "tier tight_contact: grade tight_contact" in text


def test_check_quick_caps_the_horizon(full_export, tmp_path, capsys):
    """Class (b)/(c): ``--quick`` ("0.5-s horizons", docs "`--quick`: a 0.5-s horizon") reaches the
    trajectory check, and without it the whole horizon is checked: a path off by 1e-3 R only
    after twice that horizon passes with --quick and fails without."""
    cap = float(_stated(README, r"`--quick`: a ([\d.]+)-s horizon\)"))
    path = _shift_column(full_export / "trajectories" / "double_half.csv", tmp_path / "late.csv",
                         "x", 1e-3, after=2 * cap)
    code, text = _main(capsys, "check", "--trajectory", path, "--quick")
    assert code == 0 and f"checked 0-{cap:g} s" in text
    code, text = _main(capsys, "check", "--trajectory", path)
    assert code == 1 and "FAIL trajectory:double_half" in text


def test_check_scenario_reaches_the_check_and_defaults_to_the_header(quick_export, tmp_path,
                                                                     capsys):
    """Class (b): ``--scenario`` picks the reference (double_half's data passes as
    double_half, fails as free_slow); class (c): the help's "default: the file header's
    scenario=NAME" (the exported file, no --scenario, is checked as its header says)."""
    good = quick_export / "trajectories" / "double_half.csv"
    code, text = _main(capsys, "check", "--trajectory", good, "--quick")
    assert code == 0 and "PASS trajectory:double_half" in text
    bare = _shift_column(good, tmp_path / "bare.csv", "x", 0.0, drop="scenario=double_half; ")
    assert "scenario=" not in bare.read_text()
    code, text = _main(capsys, "check", "--trajectory", bare, "--quick", "--scenario",
                       "double_half")
    assert code == 0 and "PASS trajectory:double_half" in text
    code, text = _main(capsys, "check", "--trajectory", bare, "--quick", "--scenario",
                       "free_slow")
    assert code == 1 and "FAIL trajectory:free_slow" in text


def test_check_params_reaches_the_reference(tmp_path, capsys):
    """Class (b)/(c): ``--params`` is the robot checked against (the third robot's export
    passes with it) and its default is the paper preset (without it: one line naming the
    robots, status 2)."""
    out = tmp_path / "third"
    assert cli.main(["oracle", "export", str(out), "--quick", "--verify", "none", "--params",
                     str(THIRD)]) == 0
    capsys.readouterr()
    code, text = _main(capsys, "check", "--matrices", out / "oracle.json", "--params", THIRD)
    assert code == 0 and "against robot 'third_robot'" in text.splitlines()[0]
    assert cli.main(["check", "--matrices", str(out / "oracle.json")]) == 2
    assert "checked against robot 'paper'" in capsys.readouterr().err


def test_check_json_and_html_keep_the_exit_status(quick_export, tmp_path, capsys):
    """Class (b): ``--json`` prints the report as JSON and ``--html DIR`` writes DIR/index.html
    and DIR/conformance.json, both "(exit status unchanged)" (help): a failing file still
    exits 1."""
    bad = _shift_column(quick_export / "trajectories" / "double_half.csv", tmp_path / "bad.csv",
                        "x", 1e-3)
    code, text = _main(capsys, "check", "--trajectory", bad, "--quick", "--json")
    doc = json.loads(text)
    assert code == 1 and doc["passed"] is False
    assert [c["status"] for c in doc["reports"][0]["checks"]] == ["fail"]
    code, text = _main(capsys, "check", "--trajectory", bad, "--quick", "--html",
                       tmp_path / "html")
    assert code == 1 and text.splitlines()[-1] == f"wrote {tmp_path / 'html' / 'index.html'}"
    assert sorted(p.name for p in (tmp_path / "html").iterdir()) == ["conformance.json",
                                                                     "index.html"]


@pytest.mark.parametrize("argv, expected", [
    (["--quick"], {"quick": True, "tier": None}),
    (["--tier", "contact"], {"quick": False, "tier": "contact"}),
], ids=["quick", "tier"])
def test_check_impl_options_reach_the_check(argv, expected, monkeypatch, capsys):
    """Class (b): ``--quick`` and ``--tier`` handed to the implementation check as typed (a
    whole check of an implementation takes ~30 s: intercepted)."""
    from crossval.oracle import checks

    calls = _recorder(monkeypatch, checks, "check")
    _handed(capsys, "check", "--impl", "crossval.oracle.adapters:lagrangian", *argv)
    assert {k: calls[0][k] for k in expected} == expected


# -- check closed-loop ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def closed_loop_log(tmp_path_factory):
    """The exact reference's own run of the closed-loop scenario ``line`` (6 s at 100 Hz) as a
    log file: it agrees with the reference exactly."""
    from crossval.families.closed_loop.oracle import reference_run
    from crossval.oracle import write_closed_loop_log

    return write_closed_loop_log(reference_run("line"),
                                 tmp_path_factory.mktemp("closed_loop") / "line.csv")


def test_check_closed_loop_exit_status_and_tier(closed_loop_log, tmp_path, capsys):
    """Class (a): a log whose path is off by 1e-3 R exits 1, the reference's own exits 0;
    class (b)/(c): ``--tier`` reaches the check and its default is README's `exact` (a path
    off by 1e-6 R fails by default, passes at tight_contact); ``--json`` keeps the status."""
    code, text = _main(capsys, "check", "closed-loop", closed_loop_log, "--scenario", "line")
    assert code == 0 and ": 7 passed, 0 failed" in text.splitlines()[0]
    bad = _shift_column(closed_loop_log, tmp_path / "bad.csv", "x", 1e-3)
    code, text = _main(capsys, "check", "closed-loop", bad, "--scenario", "line")
    assert code == 1 and "  FAIL closed_loop:path:" in text
    off = _shift_column(closed_loop_log, tmp_path / "off.csv", "x", 1e-6)
    code, text = _main(capsys, "check", "closed-loop", off, "--scenario", "line")
    assert code == 1 and "tier exact: grade tight_contact" in text
    code, text = _main(capsys, "check", "closed-loop", off, "--scenario", "line", "--tier",
                       "tight_contact")
    assert code == 0 and "tier tight_contact: grade tight_contact" in text
    code, text = _main(capsys, "check", "closed-loop", off, "--scenario", "line", "--json")
    assert code == 1 and json.loads(text)["passed"] is False


def test_check_closed_loop_t_end_and_scenario_reach_the_check(closed_loop_log, tmp_path,
                                                              capsys):
    """Class (b)/(c): a log of the first 2 s fails closed_loop:completed without ``--t-end``
    (help: "default: the scenario's end") and passes with ``--t-end 2``; ``--scenario`` picks
    the reference of a log whose header names none (line passes, turn fails)."""
    short = _shift_column(closed_loop_log, tmp_path / "short.csv", "x", 0.0, keep_rows=200)
    code, text = _main(capsys, "check", "closed-loop", short, "--scenario", "line")
    assert code == 1 and "  FAIL closed_loop:completed:" in text
    code, text = _main(capsys, "check", "closed-loop", short, "--scenario", "line", "--t-end",
                       "2")
    assert code == 0 and "PASS closed_loop:completed" in text
    bare = _shift_column(closed_loop_log, tmp_path / "bare.csv", "x", 0.0, drop="scenario=line; ")
    assert _main(capsys, "check", "closed-loop", bare, "--scenario", "line")[0] == 0
    code, text = _main(capsys, "check", "closed-loop", bare, "--scenario", "turn")
    assert code == 1 and "(closed loop turn)" in text.splitlines()[0]


# =============================================================================================
# sweep
# =============================================================================================
#: A case seed for ``--case`` (any integer is one) and the planted bug that makes Pinocchio's
#: rows fail (its no-slip constraint at the top of the shell).
CASE_SEED = 12345
MUTATION = "flipped_rolling_sign"
SMALL = ("--engines", "pinocchio", "--t-end", "0.2", "--shrink", "0")


def test_sweep_case_exit_status_follows_the_rows(capsys):
    """Class (a): ``--case`` with a planted mutation (Pinocchio's rolling sign flipped: its
    trajectory off by ~0.15 over 0.2 s) exits 1 and prints the failing row; without it, 0.
    Class (b): --case, --t-end, --engines and --mutation in the case printed and the rerun
    command."""
    code, text = _main(capsys, "sweep", "--case", CASE_SEED, *SMALL)
    case = json.loads(text.splitlines()[0])
    assert code == 0 and (case["seed"], case["t_end"]) == (CASE_SEED, 0.2)
    assert re.search(r"^pinocchio\s+1\s+0\s", text, flags=re.M)
    code, text = _main(capsys, "sweep", "--case", CASE_SEED, *SMALL, "--mutation", MUTATION)
    assert code == 1 and re.search(r"^pinocchio\s+0\s+1\s", text, flags=re.M), text
    assert f"crossval sweep --case {CASE_SEED} --t-end 0.2 --engines pinocchio --mutation " \
           f"{MUTATION}" in text


def test_sweep_exit_status_follows_the_rows_and_writes_to_out(tmp_path, capsys):
    """Class (a): a one-case serial sweep with the planted mutation exits 1, without it 0;
    class (b): ``--out`` is where its two files go; -n, --seed, --t-end, --engines and
    --mutation in the settings it printed."""
    argv = ("sweep", "-n", "1", "--scheduler", "serial", "--seed", "9", *SMALL)
    code, text = _main(capsys, *argv, "--out", tmp_path / "ok")
    assert code == 0 and text.startswith("sweep: 1 cases, seed 9, t_end 0.2 s, engines pinocchio")
    code, text = _main(capsys, *argv, "--mutation", MUTATION, "--out", tmp_path / "bad")
    assert code == 1 and re.search(r"^pinocchio\s+0\s+1\s", text, flags=re.M), text
    assert f"engines pinocchio, mutation {MUTATION}" in text.splitlines()[0]
    for d in ("ok", "bad"):
        assert sorted(p.name for p in (tmp_path / d).iterdir()) == ["sweep_results.csv",
                                                                    "sweep_summary.json"]
    summary = json.loads((tmp_path / "bad" / "sweep_summary.json").read_text())
    assert summary["ok"] is False


@pytest.fixture
def sweep_calls(monkeypatch, tmp_path):
    """The sweep's study and its output writer replaced by recorders, in a temporary working
    folder (the default --out is relative to it): {"random", "outputs"}: their recorded calls.
    The study returns a stand-in."""
    from crossval.studies.sweep import cli as sweep_cli

    monkeypatch.chdir(tmp_path)
    return {"random": _recorder(monkeypatch, sweep_cli, "run_sweep", result="random results"),
            "outputs": _recorder(monkeypatch, sweep_cli, "write_outputs")}


@pytest.fixture
def family_calls(monkeypatch, tmp_path):
    """The sweep's runner of one family's cases replaced by a recorder returning an empty
    stand-in result, and the output writer by one that stops, in a temporary working folder:
    a function of a family name giving the runner's recorded calls for that family."""
    from crossval.families.registry import family
    from crossval.studies.sweep import cli as sweep_cli
    from crossval.studies.sweep import study

    monkeypatch.chdir(tmp_path)
    stand_in = {"settings": {"n": 0}, "execution": {"wall_s": 0.0, "case_wall_s": []},
                "rows": []}
    calls = _recorder(monkeypatch, study, "run_family", result=stand_in)
    _recorder(monkeypatch, sweep_cli, "write_outputs")
    return lambda name: [c for c in calls if c["part"] is family(name).sweep]


@pytest.mark.parametrize("argv, expected", [
    (["-n", "7"], {"n": 7}),
    (["--seed", "9"], {"seed": 9}),
    (["--engines", "pinocchio", "mujoco"], {"engines": ["pinocchio", "mujoco"]}),
    (["--scheduler", "serial"], {"scheduler": "serial"}),
    (["--workers", "3"], {"n_workers": 3}),
    (["--t-end", "0.3"], {"t_end": 0.3}),
    (["--timeout", "12"], {"timeout": 12.0}),
    (["--mutation", "missing_coriolis"], {"mutation": "missing_coriolis"}),
    (["--shrink", "3"], {"shrink_failures": 3}),
], ids=["n", "seed", "engines", "scheduler", "workers", "t-end", "timeout", "mutation",
        "shrink"])
def test_sweep_options_reach_run_sweep(argv, expected, sweep_calls, capsys):
    """Class (b): each option of the random sweep handed to run_sweep as typed (a sweep on a
    LocalCluster costs seconds to start: intercepted; tests/test_sweep.py runs it)."""
    _handed(capsys, "sweep", *argv)
    (call,) = sweep_calls["random"]
    assert {k: call[k] for k in expected} == expected
    (written,) = sweep_calls["outputs"]
    assert written["results"] == "random results"


def test_sweep_out_reaches_the_writer(sweep_calls, tmp_path, capsys):
    """Class (b): ``--out DIR`` is the folder checked before any case and the one the results
    are written to."""
    _handed(capsys, "sweep", "-n", "1", "--out", tmp_path / "here")
    assert sweep_calls["outputs"][0]["out_dir"] == str(tmp_path / "here")
    assert [p.name for p in tmp_path.iterdir()] == ["here"]


@pytest.mark.parametrize("argv, study, n, first_index", [
    (["--known", "3"], "known", 3, 0),
    (["--closed-loop", "2"], "closed_loop", 2, 0),
    (["-n", "4", "--known", "3"], "known", 3, 4),
    (["-n", "4", "--known", "3", "--closed-loop", "2"], "known", 3, 4),
], ids=["known", "closed-loop", "n-and-known", "n-known-and-closed-loop"])
def test_sweep_known_and_closed_loop_reach_their_studies(argv, study, n, first_index,
                                                         family_calls, capsys):
    """Class (b): ``--known K`` and ``--closed-loop K`` handed to their studies with the seed,
    engines, workers, timeout and mutation; class (c): the help's "-n ... none with --known
    unless given" (no random cases then) and case numbers after the random ones."""
    opts = ["--seed", "5", "--engines", "mujoco", "--workers", "3", "--timeout", "7",
            "--mutation", "missing_coriolis"]
    with pytest.raises(Handed):
        cli.main(["sweep", *argv, *opts])
    capsys.readouterr()
    assert len(family_calls("scenarios")) == int("-n" in argv)
    (call,) = family_calls(study)
    assert call["n"] == n and call["first_index"] == first_index
    assert (call["seed"], call["engines"], call["n_workers"], call["timeout"],
            call["mutation"]) == (5, ["mujoco"], 3, 7.0, "missing_coriolis")


def test_sweep_closed_loop_study_follows_the_known_cases(family_calls, capsys):
    """Class (b): with --known and --closed-loop both, the closed-loop cases are numbered after
    the random and the known-answer ones."""
    with pytest.raises(Handed):
        cli.main(["sweep", "-n", "4", "--known", "3", "--closed-loop", "2"])
    capsys.readouterr()
    (call,) = family_calls("closed_loop")
    assert (call["n"], call["first_index"]) == (2, 7)


def test_sweep_defaults_are_the_documented_ones(sweep_calls, tmp_path, capsys):
    """Class (c): the random sweep without options against its help ("-n ... (default 200",
    "--workers ... (default 2)", "--t-end ... (default 1)", "--timeout ... (default 300)",
    "--shrink ... (default 1", "--seed ... (default 20161)", "(default: a LocalCluster)",
    "(default reports/") and README ("`crossval sweep -n 40` (1-s horizons, the four engines,
    two workers)", "a `LocalCluster` by default", "to `reports/`"). The 200 cases are the
    sweep's coverage of the random robots and states: a smaller default would test less
    while reporting the same verdict."""
    text = _help(capsys, "sweep")
    _handed(capsys, "sweep")
    (call,) = sweep_calls["random"]
    assert call["n"] == int(_stated(text, r"-n N number of random cases \(default (\d+);")) == \
        int(_stated(README, r"default (\d+) cases, \d+ s wall-clock limit per case"))
    readme = re.search(r"`crossval sweep -n 40` \(([\d.]+)-s horizons, the four engines, (\w+) "
                       r"workers\)", README)
    assert readme, "README no longer states the sweep's horizon and workers"
    assert call["t_end"] == float(_stated(text, r"--t-end T_END horizon per case, s \(default "
                                                r"([\d.]+)\)")) == float(readme.group(1))
    assert call["n_workers"] == int(_stated(text, r"--workers WORKERS LocalCluster worker "
                                                  r"processes \(default (\d+)\)")) == \
        {"two": 2}[readme.group(2)]
    assert call["timeout"] == float(_stated(text, r"--timeout TIMEOUT wall-clock limit per "
                                                  r"case, s \(default ([\d.]+)\)")) == \
        float(_stated(README, r"default \d+ cases, (\d+) s wall-clock limit per case"))
    assert call["shrink_failures"] == int(_stated(text, r"--shrink K shrink up to K failing "
                                                        r"cases per engine \(default (\d+);"))
    assert call["seed"] == int(_stated(text, r"--seed SEED sweep seed \(default (\d+)\)")) == \
        README_SEED
    assert "(default: a LocalCluster)" in text and "a `LocalCluster` by default" in README
    assert call["scheduler"] is None and call["engines"] is None and call["mutation"] is None
    out = _stated(text, r"--out OUT output folder \(default (\w+)/")
    assert "to `reports/`" in README and [p.name for p in tmp_path.iterdir()] == [out]
    assert sweep_calls["outputs"][0]["out_dir"] == out


@pytest.mark.parametrize("option, name", [
    ("--case", "scenarios"),
    ("--known-case", "known"),
    ("--closed-loop-case", "closed_loop"),
], ids=["case", "known-case", "closed-loop-case"])
def test_sweep_case_options_reach_their_case(option, name, monkeypatch, capsys):
    """Class (b): each rerun option's seed, the engines, --timeout and --mutation handed to the
    case runner (its family's) as typed (the --t-end of --case into its case)."""
    from crossval.families.registry import family

    calls = _recorder(monkeypatch, family(name).sweep, "run_case")
    with pytest.raises(Handed):
        cli.main(["sweep", option, "77", "--engines", "mujoco", "--timeout", "9",
                  "--mutation", "missing_coriolis", "--t-end", "0.4"])
    capsys.readouterr()
    (call,) = calls
    case = next(v for k, v in call.items() if k not in ("engines", "mutation", "timeout"))
    assert case.seed == 77 and tuple(call["engines"]) == ("mujoco",)
    assert (call["timeout"], call["mutation"]) == (9.0, "missing_coriolis")
    if option == "--case":
        assert case.t_end == 0.4


@pytest.mark.parametrize("k", [0, 1, 2])
def test_sweep_case_shrink_reaches_shrink(k, monkeypatch, capsys):
    """Class (b): ``--shrink K`` in the rerun path: up to K failing cases (here two, both
    failing for real under the mutation) handed to shrink, each with its engine, mutation and
    timeout (the shrinking itself takes ~30 s a case: intercepted, and the summary's text of
    its stand-in results too)."""
    from crossval.families.registry import family
    from crossval.studies.sweep import cli as sweep_cli

    calls = _recorder(monkeypatch, family("scenarios").sweep, "shrink", result={"stand-in": True})
    monkeypatch.setattr(sweep_cli, "format_summary", lambda summary: "summary")
    code, text = _main(capsys, "sweep", "--case", CASE_SEED, "--case", CASE_SEED + 1,
                       "--engines", "pinocchio", "--t-end", "0.2", "--mutation", MUTATION,
                       "--timeout", "60", "--shrink", k)
    assert code == 1 and text.splitlines()[-1] == "summary"
    assert len(calls) == k
    for call in calls:
        assert call["case"].seed in (CASE_SEED, CASE_SEED + 1) and call["case"].t_end == 0.2
        assert (call["engine"], call["mutation"], call["timeout"]) == ("pinocchio", MUTATION,
                                                                      60.0)


# =============================================================================================
# --help against README
# =============================================================================================
def _parsers(parser=None, path=()):
    """Every (command path, parser) of the command line, the lazily filled ones filled."""
    import argparse

    parser = parser or cli.build_parser()
    parser.format_usage()  # fills a lazy parser
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*path, name))


def _wide_help(monkeypatch, capsys, *argv) -> str:
    """The ``--help`` text of a command as printed on a terminal wide enough for no line to
    wrap (argparse's lines follow $COLUMNS), whitespace collapsed."""
    monkeypatch.setenv("COLUMNS", "1000")
    return _help(capsys, *argv)


def _says(text: str, phrase: str) -> bool:
    """``phrase`` in ``text`` as whole words (case as written)."""
    return re.search(rf"(?<!\w){re.escape(phrase)}(?!\w)", text) is not None


def _commands_entries(monkeypatch, capsys, *argv) -> dict[str, str]:
    """{sub-command: its line} in the list of sub-commands of ``crossval ARGV --help``."""
    monkeypatch.setenv("COLUMNS", "1000")
    with pytest.raises(SystemExit):
        cli.main([*argv, "--help"])
    text = capsys.readouterr().out
    return dict(re.findall(r"^    (\S+)(?: +(.*))?$", text, flags=re.M))


#: Each command's words in README.md and in its line of its parent's --help.
COMMAND_WORDS = {
    ("models",): ["model files", "build", "check"],
    ("models", "build"): ["write", "URDF", "MJCF"],
    ("models", "check"): ["engine parity", "lint", "freshness"],
    ("run",): ["whole validation", "reports/index.html", "results.json"],
    ("table",): ["Table 1"],
    ("oracle",): ["reference"],
    ("check",): ["check", "oracle"],
    ("sweep",): ["Dask"],
    ("compare",): ["differs"],
    ("conformance",): ["outside libraries", "oracle", "conformance matrix page"],
}


def test_every_command_says_in_its_parents_help_what_readme_says_it_does(monkeypatch, capsys):
    """``crossval --help`` (and ``crossval models --help``) list every sub-command with a
    description in README's words (its "Commands" block; for ``run``, its opening: "the whole
    validation ... writes `reports/index.html` ... and `reports/results.json`")."""
    commands = {path for path, _ in _parsers() if len(path) == 1 or path[:1] == ("models",)}
    assert commands == set(COMMAND_WORDS)
    for path, words in COMMAND_WORDS.items():
        line = _commands_entries(monkeypatch, capsys, *path[:-1])[path[-1]]
        assert line, f"{' '.join(path)} has no description in its parent's --help"
        for w in words:
            assert _says(README, w), w
            assert _says(line, w), (path, w, line)


def test_every_option_has_a_help_text():
    """Each option of every command says what it does in its --help."""
    for path, parser in _parsers():
        for action in parser._actions:
            if action.option_strings:
                assert action.help and action.help.strip(), (path, action.option_strings)


#: Where a README usage writes an option's value shorter than --help does: (command, option,
#: README's placeholder) -> the help's ("{choices}": the option's choices).
README_SHORTHAND = {
    ("run", "--out", "DIR"): "OUT", ("run", "--jobs", "N"): "JOBS",
    ("run", "--seed", "S"): "SEED", ("run", "--params", "FILE"): "FILE.toml",
    ("table", "--seed", "S"): "SEED", ("table", "--n-samples", "N"): "N_SAMPLES",
    ("check", "--tier", "NAME"): "{choices}", ("check closed-loop", "--tier", "T"): "{choices}",
    ("sweep", "--out", "DIR"): "OUT", ("sweep", "--workers", "K"): "WORKERS",
    ("sweep", "--t-end", "T"): "T_END",
}


def _readme_usages() -> list[list[str]]:
    """README's usages of the command line, as tokens (brackets and "|" apart): each entry of
    its "Commands" block (continuation lines starting with "[" included) and each inline
    `crossval ...` code span."""
    text = "\n".join((ROOT / page).read_text() for page in DOC_PAGES)
    # README's short block and the user guide's whole one ("## Commands and options")
    block = "\n".join(re.findall(r"^## Commands[^\n]*\n\n(?:[^`\n][^\n]*\n\n)?```\n(.*?)\n```",
                                  text, flags=re.S | re.M))
    usages: list[str] = []
    for line in block.splitlines():
        if line.startswith("crossval "):
            usages.append(re.split(r"\s{2,}", line)[0])
        elif line.lstrip().startswith("["):
            usages[-1] += " " + re.split(r"\s{2,}", line.strip())[0]
    assert len(usages) >= 10, "README's Commands block is no longer where this test reads it"
    usages += re.findall(r"`(crossval [^`]*)`", text)
    return [u.replace("[", " [ ").replace("]", " ] ").replace(" | ", " |  ").split()
            for u in usages]


def test_readme_usages_are_the_help_s(capsys):
    """Every option a README usage names is an option of that command, written as its --help
    writes it: the same placeholder (FILE.toml, DIR, NAME, [NAME ...]: the ones crossval
    chose; README_SHORTHAND lists where README writes a shorter one), ``...`` for one or more
    values, and ``a|b|c`` the option's choices or the values its help names. (Literal example
    values, e.g. ``--engines pinocchio``, are not placeholders.)"""
    parsers = dict(_parsers())
    checked = 0
    for tokens in _readme_usages():
        path, i = (), 1
        while i < len(tokens) and (*path, tokens[i]) in parsers:
            path, i = (*path, tokens[i]), i + 1
        if tokens[i:i + 1] == ["run:"]:  # an error message quoted in the text
            continue
        parser = parsers[path]
        formatter = parser._get_formatter()
        options = {o: a for a in parser._actions for o in a.option_strings}
        for j in range(i, len(tokens)):
            opt = tokens[j]
            if not re.fullmatch(r"--?[a-z][\w-]*", opt):
                continue
            assert opt in options, f"README: crossval {' '.join(path)} {opt}: no such option"
            action = options[opt]
            shown = formatter._format_action_invocation(action)
            nxt = tokens[j + 1:j + 5]
            if nxt[:1] == ["..."]:
                assert re.fullmatch(rf"{opt} (\S+) \[\1 \.\.\.\]", shown), (path, opt, shown)
            elif nxt[:1] == ["["] and nxt[2:4] == ["...", "]"]:
                assert shown == f"{opt} [{nxt[1]} ...]", (path, opt, shown)
            elif nxt and "|" in nxt[0] and nxt[0] != "|":
                values = nxt[0].split("|")
                if action.choices:
                    assert values == list(action.choices), (path, opt, values)
                else:
                    assert all(_says(action.help, v) for v in values), (path, opt, action.help)
            elif nxt and re.fullmatch(r"[A-Z][\w.]*", nxt[0]):
                written = README_SHORTHAND.get((" ".join(path), opt, nxt[0]), nxt[0])
                if written == "{choices}":
                    written = "{" + ",".join(action.choices) + "}"
                assert shown in (f"{opt} {written}", f"{opt} {written} [{written} ...]"), (
                    path, opt, nxt[0], shown)
            else:
                continue
            checked += 1
    assert checked >= 25


def test_models_and_oracle_without_a_sub_command_are_one_line(capsys):
    """``crossval models`` and ``crossval oracle`` (a group of sub-commands) without one: the
    one-line error of a missing argument, status 2, naming it as the other group does."""
    for group in ("models", "oracle"):
        with pytest.raises(SystemExit) as exc:
            cli.main([group])
        assert exc.value.code == 2
        assert capsys.readouterr().err.splitlines() == [
            f"crossval {group}: the following arguments are required: {group}_command (see "
            f"crossval {group} --help)"]


def test_help_says_what_crossval_is_and_lists_the_presets_and_scenarios(monkeypatch, capsys):
    """``crossval --help`` describes crossval as pyproject.toml's description does, and it and
    the helps that list presets or scenarios (README: "`crossval run --help` lists the presets
    and scenarios") list exactly the registered ones, in their order."""
    from crossval.foundations.params import PRESETS
    from crossval.foundations.scenarios import SCENARIOS

    described = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["description"]
    text = _wide_help(monkeypatch, capsys)
    for phrase in ("multibody dynamics libraries",
                   "four-pendulum spherical robot of DeJong et al. (2016)"):
        assert _says(described, phrase) and _says(text, phrase), phrase

    def listed(pattern, help_text):
        return _stated(help_text, pattern).split(", ")

    assert listed(r"presets: ([\w, ]+)\.", text) == list(PRESETS)
    assert listed(r"scenarios: ([\w, ]+)\.", text) == list(SCENARIOS)
    run = _wide_help(monkeypatch, capsys, "run")
    assert listed(r"subset of the named scenarios \(([\w, ]+)\)", run) == list(SCENARIOS)
    assert listed(r"robot preset \(([\w, ]+); default paper\)", run) == list(PRESETS)
    check = _wide_help(monkeypatch, capsys, "models", "check")
    assert listed(r"preset to check \(([\w, ]+); repeatable; default all\)", check) == \
        list(PRESETS)


def test_run_engines_help_states_readme_s_default(monkeypatch, capsys):
    """README: "(default engines: every registered one that loads)" and "A registered engine
    whose package does not import is listed in the report as NOT RUN ..., and never counted as
    a pass" (tests/test_cli_contract.py's run tests: the default is every engine; the NOT RUN
    line printed): the help of --engines says both."""
    assert "(default engines: every registered one that loads)" in README
    assert "and never counted as a pass" in README
    text = _wide_help(monkeypatch, capsys, "run")
    assert re.search(r"--engines NAME \[NAME \.\.\.\] registered engines to run \(default: "
                     r"every one that loads; one that does not is named in the report and never "
                     r"counted as a pass\)(?!\S)", text), text
