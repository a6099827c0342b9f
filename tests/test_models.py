"""The committed model files: fresh, lint-clean, full precision, and the same robot in every engine."""

import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from crossval import models
from crossval.checks.tolerances import bound
from crossval.engines import capabilities
from crossval.engines.base import expected_facts
from crossval.foundations.params import PRESETS
from tests.conftest import ENGINE_NAMES, SEED, engine_for

N_ANGLE_SETS = 50


def test_committed_models_are_fresh():
    out = subprocess.run([sys.executable, "-m", "crossval.cli", "models", "build", "--check"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "fresh" in out.stdout


def test_build_check_detects_a_stale_file(tmp_path, monkeypatch):
    monkeypatch.setattr(models, "MODELS_DIR", tmp_path)
    assert len(models.build(check=True)) == len(models.generate_all())  # all missing
    models.build()
    assert models.build(check=True) == []
    victim = models.model_path("mjcf", "paper")
    victim.write_text(victim.read_text().replace('mass="0.25"', 'mass="0.250001"', 1))
    assert models.build(check=True) == [victim]


@pytest.mark.parametrize("path", sorted(models.generate_all()), ids=lambda p: p.name)
def test_lint_clean(path):
    assert models.lint(path) == []


@pytest.mark.parametrize("preset_name", sorted(PRESETS))
def test_numbers_written_at_full_precision(preset_name):
    params = PRESETS[preset_name]
    root = ET.parse(models.model_path("mjcf", params)).getroot()
    bob = root.find(".//body[@name='bob_1']/inertial")
    assert float(bob.get("pos").split()[0]) == params.r_p  # exact double equality
    assert float(bob.get("mass")) == params.m
    shell = root.find(".//body[@name='shell']/inertial")
    assert float(shell.get("diaginertia").split()[0]) == params.I_s
    urdf = ET.parse(models.model_path("urdf", params)).getroot()
    j2 = urdf.find(".//joint[@name='pendulum_2']/origin")
    x, _, z = (float(v) for v in j2.get("xyz").split())
    assert np.hypot(x, z) == pytest.approx(params.r_m, rel=1e-15)


def test_parity_with_params(engine_name, preset):
    """Mass, CoM, inertia, axes, bob positions at 50 seeded angle sets: <= 1e-12 vs params."""
    engine = engine_for(engine_name, preset)
    params = PRESETS[preset]
    rng = np.random.default_rng(SEED)
    tol = bound("model_parity", engine_name)
    for k in range(N_ANGLE_SETS):
        alpha = rng.uniform(-np.pi, np.pi, 4)
        errors = engine.facts(alpha).max_abs_difference(expected_facts(params, alpha))
        for quantity, err in errors.items():
            assert err <= tol, f"{quantity} mismatch ({engine_name}, {preset}, set {k}): {err:.1e} > {tol:g}"


def test_parity_check_catches_a_wrong_model(engine_name, tmp_path):
    """The parity check is not vacuous: a bob mass off by 1e-9 in the model files is caught,
    in every engine."""
    from crossval.engines import get_engine
    from crossval.engines.base import ModelFiles

    params = PRESETS["paper"]
    files = ModelFiles.written(params.replace(m=0.25 + 1e-9), tmp_path)
    engine = get_engine(engine_name, params, files)
    errors = engine.facts(np.zeros(4)).max_abs_difference(expected_facts(params, np.zeros(4)))
    engine.close()
    assert errors["total_mass"] > bound("model_parity")


@pytest.mark.parametrize("name", [n for n in ENGINE_NAMES if capabilities(n).warning_counters])
def test_engines_with_counters_rest_one_second_without_warnings(name, preset):
    from crossval.engines import get_engine

    engine = get_engine(name, PRESETS[preset])
    try:
        assert engine.rest_warnings(1.0) == {}
    finally:
        engine.close()


def test_models_check_command_passes():
    out = subprocess.run([sys.executable, "-m", "crossval.cli", "models", "check", "-n", "5"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "result: PASS" in out.stdout
    for engine in ENGINE_NAMES:
        assert f"/ {engine}]" in out.stdout
