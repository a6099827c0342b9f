"""The reference test oracle (crossval/oracle, issue #7): engines pass through the pytest plugin,
deliberately wrong fakes fail with their diagnosis, bad files give one-line DataFileErrors, the
export is deterministic, and the README example runs as written."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crossval.errors import CrossvalError, DataFileError
from crossval.grading import reference as ref
from crossval.oracle import (
    add_cli,
    check,
    check_matrices_file,
    check_trajectory_file,
    format_report,
)
from tests import oracle_fakes

#: One xdist worker runs this module's tests (they share an expensive fixture).
pytestmark = pytest.mark.xdist_group("oracle")

export_mod = importlib.import_module("crossval.oracle.export")  # the package's `export` is the function

pytest_plugins = ["pytester"]

REPO = Path(__file__).resolve().parents[1]
PLUGIN_RUNS = {
    "lagrangian": "crossval.oracle.adapters:lagrangian",
    "pinocchio": "crossval.oracle.adapters:pinocchio",
    "mujoco": "crossval.oracle.adapters:mujoco",
    "fake_degrees": "tests.oracle_fakes:DegreesModel",
}
#: Trajectory tiers of the plugin runs (default: exact): MuJoCo's soft contact measures up to
#: 8.8e-6 (oracle_tier_tight_contact), above the exact tier's 1e-7.
PLUGIN_TIERS = {"mujoco": "tight_contact"}



# -- the pytest plugin, in subprocesses started together ----------------------------------------
@pytest.fixture(scope="module")
def plugin_runs(tmp_path_factory):
    """Start every plugin run at once (two cores), in empty folders; name -> (rc, output)."""
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    procs = {}
    for name, spec in PLUGIN_RUNS.items():
        cwd = tmp_path_factory.mktemp(f"empty_{name}")
        procs[name] = subprocess.Popen(
            [sys.executable, "-m", "pytest",  # the plugin comes from the installed pytest11 entry point
             "-p", "no:cacheprovider", f"--crossval-impl={spec}", "--crossval-quick", "-q",
             "-rA"] + ([f"--crossval-tier={PLUGIN_TIERS[name]}"] if name in PLUGIN_TIERS else []),
            cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    yield procs
    for p in procs.values():
        if p.poll() is None:
            p.kill()


def _result(procs, name):
    out, _ = procs[name].communicate(timeout=120)
    return procs[name].returncode, out


@pytest.mark.child_pytest
@pytest.mark.parametrize("name", ["lagrangian", "pinocchio", "mujoco"])
def test_engines_pass_the_oracle_through_the_plugin(plugin_runs, name):
    rc, out = _result(plugin_runs, name)
    n_passed = int(re.search(r"(\d+) passed", out).group(1))
    assert n_passed >= 10, out  # 5 matrix checks (MuJoCo: no constraint) + 6 scenarios
    if name == "mujoco":
        # the one failure is the known-answer finding: MuJoCo's soft friction rolls 17.7 % late
        # in the sliding case, far outside its tight_contact tier
        assert rc == 1 and "1 failed" in out.splitlines()[-1], out
        assert "FAILED crossval-oracle::known:sliding" in out, out
        return
    assert rc == 0, out
    assert "failed" not in out.splitlines()[-1]


@pytest.mark.child_pytest
def test_plugin_reports_a_fake_with_its_diagnosis(plugin_runs):
    rc, out = _result(plugin_runs, "fake_degrees")
    assert rc == 1, out
    assert "11 failed" in out.splitlines()[-1], out
    assert "likely cause: degrees vs radians" in out
    assert "Traceback" not in out


def test_plugin_does_nothing_without_the_option(pytester):
    pytester.makepyfile(test_one="def test_one():\n    pass\n")
    result = pytester.runpytest_inprocess("-q")
    result.assert_outcomes(passed=1)
    empty = pytester.mkdir("empty")
    result = pytester.runpytest_inprocess(str(empty))
    assert result.ret == pytest.ExitCode.NO_TESTS_COLLECTED


def test_plugin_collects_one_item_per_check(pytester):
    result = pytester.runpytest_inprocess("--co", "-q", "--crossval-impl=crossval.oracle.adapters:lagrangian")
    result.stdout.fnmatch_lines(["crossval-oracle::mass_matrix", "crossval-oracle::constraint",
                                 "crossval-oracle::trajectory:double_half"])


def test_plugin_bad_impl_is_a_usage_error(pytester):
    result = pytester.runpytest_inprocess("--crossval-impl=no_such_module:X")
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    result.stderr.fnmatch_lines(["*crossval: no_such_module:X: cannot import no_such_module*"])
    assert "Traceback" not in result.stderr.str()


# -- the deliberately wrong fakes ---------------------------------------------------------------
@pytest.mark.parametrize("fake", sorted(oracle_fakes.EXPECTED))
def test_fake_fails_with_its_diagnosis(fake):
    expected = oracle_fakes.EXPECTED[fake]
    report = check(getattr(oracle_fakes, fake)(), quick=True,
                   scenarios=["paper_free", "double_half"])
    text = format_report(report)
    for c in report.checks:
        if c.name in expected:
            assert c.status == "fail", text
            assert expected[c.name] in c.diagnosis, f"{c.name}: {c.diagnosis!r}\n{text}"
            assert c.name in c.message and f"{c.tolerance:.0e}" in c.message
        else:
            assert c.status != "fail", text


def test_numeric_coriolis_of_the_reference_is_exact_enough():
    # the machinery behind hypothesis biases: finite differences of M reproduce V
    import crossval.lagrangian as L
    for c in ref.configurations(quick=True):
        V = L.coriolis(c.q, c.qd)
        err = np.linalg.norm(ref.numeric_coriolis(L.mass_matrix, c.q, c.qd) - V)
        assert err <= 1e-8 * (1 + np.linalg.norm(V))
        T = __import__("crossval.foundations.conventions", fromlist=["x"]).paper_velocity_jacobian(c.q)
        assert np.abs(T.T @ ref.free_mass_matrix(c.q) @ T - L.mass_matrix(c.q)).max() < 1e-13


# -- files from other languages -----------------------------------------------------------------
def _valid_csv(tmp_path, scenario="paper_free", transform=None) -> Path:
    tr, n = ref.scenario_reference(scenario, quick=True)
    rows = export_mod.reference_rows(tr, len(tr.t))
    if transform is not None:
        rows = transform(rows.copy())
    p = tmp_path / f"{scenario}.csv"
    p.write_text(export_mod.csv_text(scenario, rows, n))
    return p


def test_trajectory_file_of_the_reference_passes(tmp_path):
    report = check_trajectory_file(_valid_csv(tmp_path), "paper_free", quick=True)
    assert report.passed, format_report(report)


def test_trajectory_file_in_degrees_is_diagnosed(tmp_path):
    def to_degrees(rows):
        rows[:, [1, 2, 3, 6, 7, 8, 9]] *= 180 / np.pi
        return rows
    report = check_trajectory_file(_valid_csv(tmp_path, transform=to_degrees), "paper_free",
                                   quick=True)
    text = format_report(report)
    assert not report.passed
    assert "likely cause: degrees vs radians" in text
    assert "first divergence at t = 0 s" in text
    assert "per-column max error: phi" in text


def _edit(text: str, kind: str) -> str:
    lines = text.splitlines()
    hdr = next(i for i, l in enumerate(lines) if not l.startswith("#"))
    if kind == "missing_column":
        cols = lines[hdr].split(",")
        k = cols.index("theta")
        lines = lines[:hdr] + [",".join(c for j, c in enumerate(l.split(",")) if j != k)
                               for l in lines[hdr:]]
    elif kind == "units":
        lines[0] = lines[0].replace("units: rad, R, s", "units: deg, m, s")
    elif kind == "nan":
        cells = lines[hdr + 5].split(",")
        cells[4] = "nan"
        lines[hdr + 5] = ",".join(cells)
    elif kind == "sparse":  # the rows 0.06 ... 0.11 s dropped: 0.05 -> 0.12 s
        lines = lines[:hdr + 7] + lines[hdr + 13:]
    elif kind == "grid":
        cells = lines[hdr + 3].split(",")
        cells[0] = "0.005"
        lines[hdr + 3] = ",".join(cells)
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("kind,expected", [
    ("missing_column", r"row 5, column theta: missing column"),
    ("units", r"row 1: units header says 'deg, m, s'; expected 'rad, R, s'"),
    ("nan", r"row 10, column x: nan \(NaN or infinity\)"),
    ("sparse", r"row 12, column t: t jumps from 0.05 to 0.12 s; samples must be at most "
               r"0.05 s apart"),
    ("grid", r"row 8, column t: t = 0.005 s does not increase \(the row before has t = 0.01 s\)"),
])
def test_bad_trajectory_file_names_file_row_and_column(tmp_path, kind, expected):
    p = _valid_csv(tmp_path)
    p.write_text(_edit(p.read_text(), kind))
    with pytest.raises(DataFileError) as exc:
        check_trajectory_file(p, "paper_free", quick=True)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(p)), msg
    assert re.search(expected, msg), msg


def _matrices_doc(impl=None, quick=True) -> dict:
    impl = impl or oracle_fakes.LagrangianImplementation()
    return {"configurations": [
        {"name": c.name, "q": c.q.tolist(), "qd": c.qd.tolist(),
         "M": np.asarray(impl.mass_matrix(c.q)).tolist(),
         "bias": np.asarray(impl.bias(c.q, c.qd)).tolist(),
         "gravity": np.asarray(impl.gravity(c.q)).tolist()} for c in ref.configurations(quick)]}


def test_matrices_file_checks_and_diagnoses(tmp_path):
    p = tmp_path / "good.json"
    p.write_text(json.dumps(_matrices_doc()))
    report = check_matrices_file(p)
    assert report.passed and report["energy"].status == "skip", format_report(report)
    p.write_text(json.dumps(_matrices_doc(oracle_fakes.BlockLayoutModel())))
    report = check_matrices_file(p)
    assert report["mass_matrix"].status == "fail"
    assert "block layout" in report["mass_matrix"].diagnosis


@pytest.mark.parametrize("edit,expected", [
    (lambda d: d["configurations"][2].__setitem__("M", [[0.0] * 8] * 9),
     r"row 2 \(configurations\[2\]\), column M: expected shape \(9, 9\), got \(9, 8\)"),
    (lambda d: d["configurations"][1]["bias"].__setitem__(3, None),
     r"row 1 \(configurations\[1\]\), column bias: NaN or infinity at index \(3,\)"),
    (lambda d: d["configurations"][0].pop("gravity"),
     r"row 0 \(configurations\[0\]\), column gravity: missing field"),
])
def test_bad_matrices_file_names_file_row_and_column(tmp_path, edit, expected):
    doc = _matrices_doc()
    edit(doc)
    p = tmp_path / "m.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(DataFileError) as exc:
        check_matrices_file(p)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(p)) and re.search(expected, msg), msg


def test_matrices_file_not_json(tmp_path):
    p = tmp_path / "m.json"
    p.write_text('{"configurations": [\n  {"q": [1, 2,,]}]}')
    with pytest.raises(DataFileError, match=r"m.json: row 2, column \d+: not valid JSON"):
        check_matrices_file(p)


def test_cli_functions(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="crossval")
    add_cli(parser.add_subparsers(dest="command", required=True))
    good = _valid_csv(tmp_path)
    args = parser.parse_args(["check", "--trajectory", str(good), "--scenario", "paper_free",
                              "--quick"])
    assert args.func(args) == 0
    assert "PASS trajectory:paper_free" in capsys.readouterr().out
    bad = tmp_path / "bad.csv"
    bad.write_text(_edit(good.read_text(), "units"))
    args = parser.parse_args(["check", "--trajectory", str(bad), "--scenario", "paper_free"])
    with pytest.raises(CrossvalError):  # crossval.cli.main prints it as one line, status 2
        args.func(args)


# -- export ---------------------------------------------------------------------------------------
def test_export_is_deterministic_and_valid(tmp_path):
    import jsonschema

    a, b = tmp_path / "a", tmp_path / "b"
    some = ("paper_free", "double_half")
    files_a = export_mod.export(a, quick=True, scenarios=some)
    ref.reference_trajectory.cache_clear()  # regenerate from scratch
    files_b = export_mod.export(b, quick=True, scenarios=some)
    names = sorted(str(p.relative_to(a)) for p in files_a)
    assert names == sorted(str(p.relative_to(b)) for p in files_b)
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), n
    doc = json.loads((a / "oracle.json").read_text())
    jsonschema.validate(doc, json.loads((a / "oracle.schema.json").read_text()))
    assert doc["data_version"] == 2 and sorted(doc["scenarios"]) == sorted(some)
    assert sum(p.stat().st_size for p in files_a) < 2e6
    first = (a / "trajectories" / "paper_free.csv").read_text().splitlines()
    assert first[0] == "# crossval oracle data v2; scenario=paper_free; units: rad, R, s"
    assert first[4].startswith("t,phi,theta,psi,x,y,a1,a2,a3,a4,phi_d,")
    assert first[4].endswith(",energy,work,normal_force")
    # the exported files check clean
    assert check_matrices_file(a / "oracle.json").passed
    assert check_trajectory_file(a / "trajectories" / "double_half.csv", "double_half",
                                 quick=True).passed


def test_export_refuses_when_pinocchio_disagrees(monkeypatch, tmp_path):
    from crossval.engines.pinocchio_ import PinocchioEngine

    monkeypatch.setattr(PinocchioEngine, "gravity", lambda self, q: np.zeros(9))
    with pytest.raises(CrossvalError, match="disagree on gravity at configuration 'paper_pose'"):
        export_mod.export(tmp_path / "x", quick=True)
    assert not (tmp_path / "x" / "oracle.json").exists()


# -- README ---------------------------------------------------------------------------------------
def test_readme_example_runs_as_written(capsys):
    """The README's "Validate your own implementation" example, executed as written."""
    readme = (REPO / "README.md").read_text()
    section = readme.split("## Validate your own implementation", 1)[1]
    block = section.split("```python\n", 1)[1].split("```", 1)[0]
    assert len(block.strip().splitlines()) <= 12  # "a ten-line example"
    exec(compile(block, "<README example>", "exec"), {})
    assert "0 failed" in capsys.readouterr().out
