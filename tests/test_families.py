"""Check families: the registry, and a family added by a separately installed package.

tests/family_plugin_pkg (distribution ``crossval-massfact``) registers the family ``mass_fact``
through the ``crossval.families`` entry-point group; ``crossval run``, ``crossval sweep``, the
oracle and the report take it with no change to crossval. The plugin is installed with pip into
a temporary folder put on PYTHONPATH (this environment is not changed), and the real command
line runs in subprocesses.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from crossval.errors import ParameterError
from crossval.families import registry
from crossval.families.base import Family
from tests.installed import pip_target

HERE = Path(__file__).resolve().parent
BUILTIN = ("models", "matrices", "scenarios", "known", "closed_loop", "derivatives",
           "planted_bugs", "table1")


def _env(site: Path | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if site is not None:
        env["PYTHONPATH"] = str(site)
    return env


def _python(code: str, site: Path | None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=_env(site), timeout=600)


def _crossval(args, site: Path | None, timeout=600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "crossval.cli", *args], capture_output=True,
                          text=True, env=_env(site), timeout=timeout)


@pytest.fixture(scope="module")
def family_site(tmp_path_factory) -> Path:
    """tests/family_plugin_pkg installed by pip into a folder of its own (``--target``)."""
    return pip_target(HERE / "family_plugin_pkg", tmp_path_factory.mktemp("family_site"),
                      "crossval_massfact")


def test_builtin_families_in_order_each_with_a_run_part():
    fams = registry.builtin()
    assert tuple(f.name for f in fams) == BUILTIN
    assert all(f.run is not None and f.source == "crossval" for f in fams)
    assert registry.family("known").title == "Known answers"
    with pytest.raises(ParameterError, match="unknown check family 'nope'; known: models, "):
        registry.family("nope")


class _EntryPoint:
    def __init__(self, name, obj, value="pkg.mod:OBJ"):
        self.name, self.value, self._obj = name, value, obj
        self.dist = SimpleNamespace(name="some-dist")

    def load(self):
        if isinstance(self._obj, Exception):
            raise self._obj
        return self._obj


@pytest.mark.parametrize("obj, message", [
    (Family("models", "again"), "a family named 'models' is already registered"),
    (Family("Bad-Name", "x"), "family name 'Bad-Name' must match"),
    ("a string", "str is not a crossval.families.base.Family"),
    (ImportError("no module named pkg"), "cannot load the family (ImportError: no module named pkg)"),
], ids=["taken", "malformed", "not-a-family", "import-fails"])
def test_a_bad_plugin_family_is_one_line_naming_its_entry_point(monkeypatch, obj, message):
    monkeypatch.setattr(registry.importlib.metadata, "entry_points",
                        lambda group: [_EntryPoint("ep", obj)] if group == registry.ENTRY_POINT_GROUP else [])
    registry.families.cache_clear()
    try:
        with pytest.raises(ParameterError) as exc:
            registry.families()
        text = str(exc.value)
        assert message in text and "'ep'" in text and "\n" not in text
    finally:
        registry.families.cache_clear()


def test_a_plugin_family_made_by_a_function_gets_its_distribution(monkeypatch):
    monkeypatch.setattr(registry.importlib.metadata, "entry_points",
                        lambda group: [_EntryPoint("ep", lambda: Family("extra", "Extra"))])
    registry.families.cache_clear()
    try:
        fams = registry.families()
        assert [f.name for f in fams] == [*BUILTIN, "extra"]
        assert fams[-1].source == "some-dist" and registry.with_part("run")[-1].name == "table1"
    finally:
        registry.families.cache_clear()


def test_plugin_family_is_registered(family_site):
    code = ("from crossval.families.registry import families; "
            "print([(f.name, f.source) for f in families()][-1])")
    out = _python(code, family_site)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "('mass_fact', 'crossval-massfact')"
    assert "mass_fact" not in _python(code, None).stdout


def test_plugin_family_runs_through_run_and_report(family_site, tmp_path):
    out = _crossval(["run", "--quick", "--engines", "pinocchio", "--scenarios", "paper_free",
                     "--out", str(tmp_path)], family_site)
    assert out.returncode == 0, out.stdout + out.stderr
    data = json.loads((tmp_path / "results.json").read_text())
    mass = {c["engine"]: c for c in data["checks"] if c["quantity"] == "mass_fact_error"}
    assert set(mass) == {data["options"]["engines"][0], *[
        n for n, e in data["engines"].items() if e.get("kind") == "reference"]}
    assert all(c["passed"] and c["bound"] == 1e-12 and c["area"] == "mass_fact"
               for c in mass.values())
    assert "rounding of its mass-matrix assembly" in next(iter(mass.values()))["reason"]
    from crossval.foundations.params import PAPER

    assert data["mass_fact"]["total_mass_kg"] == PAPER.total_mass
    assert data["summary"]["areas"]["mass_fact"] == {"passed": 2, "failed": 0, "near": 0}
    html = (tmp_path / "index.html").read_text()
    assert 'id="mass-fact"' in html and 'id="mass-fact-table"' in html
    assert html.count("<td>pinocchio</td>") >= 1


def test_plugin_family_runs_through_the_sweep(family_site, tmp_path):
    out = _crossval(["sweep", "--mass-fact", "3", "--scheduler", "serial", "--engines",
                     "pinocchio", "--out", str(tmp_path)], family_site)
    assert out.returncode == 0, out.stdout + out.stderr
    summary = json.loads((tmp_path / "sweep_summary.json").read_text())
    rows = (tmp_path / "sweep_results.csv").read_text().splitlines()
    header = rows[0].split(",")
    mass = [dict(zip(header, r.split(","), strict=False)) for r in rows[1:]]
    assert len(mass) == 6 and {r["status"] for r in mass} == {"pass"}
    engines = {r["engine"] for r in mass}
    assert len(engines) == 2 and "pinocchio" in engines  # and the reference
    assert all(float(r["mass_fact_error"]) <= float(r["bound_mass_fact_error"]) == 1e-12
               for r in mass)
    assert summary["ok"] and "--mass-fact-case" in out.stdout
    # its option is in the sweep's help, from the family's sweep part
    help_text = _crossval(["sweep", "--help"], family_site).stdout
    assert "--mass-fact K" in help_text and "--mass-fact-case" in help_text


ORACLE_CODE = """
import numpy as np
from crossval.oracle import check_names, run_check
from crossval.oracle.adapters import {impl}

class Heavy:
    def __init__(self, inner):
        self.inner = inner
    def mass_matrix(self, q):
        M = np.array(self.inner.mass_matrix(q), dtype=float)
        M[3, 3] *= 1 + 1e-6
        return M

impl = {impl}()
print("mass_fact" in check_names())
good, bad = run_check(impl, "mass_fact"), run_check(Heavy(impl), "mass_fact")
print(good.status, bad.status, float(bad.value))
"""


def test_plugin_family_runs_through_the_oracle(family_site):
    out = _python(ORACLE_CODE.format(impl="pinocchio"), family_site)
    assert out.returncode == 0, out.stderr
    listed, verdicts = out.stdout.strip().splitlines()
    assert listed == "True"
    good, bad, value = verdicts.split()
    assert (good, bad) == ("pass", "fail") and abs(float(value) - 1e-6) < 1e-9
