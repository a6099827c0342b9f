"""Engines as plugins, and engines that are missing.

* A separately installed package (tests/plugin_pkg, distribution ``crossval-twin``) registers an
  engine through the ``crossval.engines`` entry-point group; ``crossval run``, the sweep and the
  report take it through every check with no change to crossval.
* With any one engine package made unimportable, the others still run, the report names the
  missing one with its reason, and it is never counted as a pass.

Both run the real command line in subprocesses (the plugin is installed with pip into a
temporary folder put on PYTHONPATH, so this test environment is not changed).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from crossval.engines import BUILTIN
from tests.installed import pip_target

HERE = Path(__file__).resolve().parent
#: The Python package each built-in adapter imports (blocked in turn below).
ENGINE_PACKAGES = {"pinocchio": "pinocchio", "mujoco": "mujoco", "pybullet": "pybullet",
                   "drake": "pydrake"}


def _crossval(args, env_path: Path | None, timeout=600):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if env_path is not None:
        env["PYTHONPATH"] = str(env_path)
    return subprocess.run([sys.executable, "-m", "crossval.cli", *args], capture_output=True,
                          text=True, env=env, timeout=timeout)


@pytest.fixture(scope="module")
def plugin_site(tmp_path_factory) -> Path:
    """tests/plugin_pkg installed by pip into a folder of its own (``--target``)."""
    return pip_target(HERE / "plugin_pkg", tmp_path_factory.mktemp("plugin_site"), "crossval_twin")


def test_plugin_engine_is_registered(plugin_site):
    code = ("from crossval.engines import engine_names, capabilities; "
            "print(engine_names()); print(capabilities('twin').kind)")
    env = {**os.environ, "PYTHONPATH": str(plugin_site)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    names, kind = out.stdout.strip().splitlines()
    assert "'twin'" in names and kind == "exact"
    # without the plugin on the path it is not there
    out = subprocess.run([sys.executable, "-c", code.split(";")[0] + "; print(engine_names())"],
                         capture_output=True, text=True)
    assert "'twin'" not in out.stdout


def test_plugin_engine_runs_through_run_and_report(plugin_site, tmp_path):
    out = _crossval(["run", "--quick", "--engines", "pinocchio", "twin", "--scenarios",
                     "free_slow", "--out", str(tmp_path)], plugin_site)
    assert out.returncode == 0, out.stdout + out.stderr
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["engines"]["twin"]["ran"] and data["engines"]["twin"]["kind"] == "exact"
    twin = {c["quantity"]: c for c in data["checks"] if c["engine"] == "twin"}
    expected = {"model_parity", "mass_matrix", "bias", "gravity", "paper_literal_disagreement",
                "trajectory_state", "energy_drift", "lift_off_time"}
    assert expected <= set(twin), set(twin)
    assert all(c["passed"] for c in twin.values()), [c["message"] for c in twin.values()]
    # the plugin's own tolerance row is the one applied, with its reason
    assert twin["trajectory_state"]["bound"] == 1e-12
    assert "identical arithmetic" in twin["trajectory_state"]["reason"]
    assert data["versions"]["crossval-twin"] == "0.1.0"
    html = (tmp_path / "index.html").read_text()
    assert ">twin<" in html and "the Lagrangian again" in html


@pytest.mark.slow  # a Dask sweep with the plugin (~40 s on 2 cores; the run and the oracle take it by default)
def test_plugin_engine_runs_through_the_sweep(plugin_site, tmp_path):
    out = _crossval(["sweep", "-n", "2", "--engines", "twin", "--t-end", "0.2",
                     "--workers", "1", "--out", str(tmp_path)], plugin_site)
    assert out.returncode == 0, out.stdout + out.stderr
    rows = (tmp_path / "sweep_results.csv").read_text().splitlines()
    twin = [r for r in rows if ",twin," in r]
    assert len(twin) == 2 and all(",pass," in r for r in twin), rows


def test_a_plugin_cannot_loosen_a_builtin_row():
    from crossval.checks.tolerances import Tolerance, register
    from crossval.errors import ParameterError

    with pytest.raises(ParameterError, match="must be a Tolerance for engine 'mine'"):
        register([Tolerance("mass_matrix", "*", 1.0, "looser")], engine="mine")
    with pytest.raises(ParameterError, match="with a reason"):
        register([Tolerance("trajectory_state", "mine", 1e-3, " ")], engine="mine")


@pytest.fixture(params=sorted(BUILTIN))
def blocked(request, tmp_path) -> tuple[str, Path]:
    """(engine, folder) where the folder shadows that engine's package with one whose import
    fails."""
    pkg = tmp_path / "blocked" / ENGINE_PACKAGES[request.param]
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("raise ImportError('blocked by crossval test_plugins')\n")
    return request.param, pkg.parent


#: One blocked engine in the default run; the other three behind the slow marker (a full quick
#: run of the command line each, ~30 s on 2 cores); CI runs both.
_BLOCKED_RUNS = [pytest.param(n, marks=() if n == "drake" else pytest.mark.slow)
                 for n in sorted(BUILTIN)]


@pytest.mark.parametrize("blocked", _BLOCKED_RUNS, indirect=True)
def test_missing_engine_never_breaks_the_others(blocked, tmp_path):
    name, path = blocked
    rest = [n for n in BUILTIN if n != name]
    out = _crossval(["run", "--quick", "--engines", *rest, "--scenarios", "free_slow",
                     "--out", str(tmp_path)], path)
    assert out.returncode == 0, out.stdout + out.stderr
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["summary"]["ok"]
    entry = data["engines"][name]
    assert not entry["ran"] and "blocked by crossval test_plugins" in entry["reason"]
    assert data["summary"]["engines_missing"][name] == entry["reason"]
    assert not any(c["engine"] == name for c in data["checks"])  # never counted as a pass
    assert sorted(data["summary"]["engines_run"]) == sorted(rest)
    html = (tmp_path / "index.html").read_text()
    assert f"NOT RUN: {name}" in html


def test_missing_engine_named_explicitly_is_one_line(blocked, tmp_path):
    name, path = blocked
    out = _crossval(["run", "--quick", "--engines", name, "--out", str(tmp_path)], path)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"crossval: {name}") and "blocked" in lines[0]


@pytest.mark.slow  # a sweep and an oracle check in subprocesses (~35 s)
def test_sweep_and_oracle_work_without_one_engine(tmp_path):
    """MuJoCo blocked: the sweep runs the others; the oracle checks an implementation."""
    pkg = tmp_path / "blocked" / "mujoco"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("raise ImportError('blocked by crossval test_plugins')\n")
    out = _crossval(["sweep", "-n", "1", "--engines", "pinocchio", "--t-end", "0.1",
                     "--workers", "1", "--out", str(tmp_path / "sw")], pkg.parent)
    assert out.returncode == 0, out.stdout + out.stderr
    out = _crossval(["check", "--impl", "crossval.oracle.adapters:lagrangian", "--quick"],
                    pkg.parent)
    assert out.returncode == 0, out.stdout + out.stderr
