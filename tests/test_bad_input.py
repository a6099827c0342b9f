"""Bad input gets a one-line CrossvalError naming the file or field, never an engine traceback."""

import subprocess
import sys

import pytest

from crossval import models
from crossval.engines import get_engine
from crossval.engines.base import ModelFiles
from crossval.errors import CrossvalError, ModelError, ParameterError
from crossval.foundations.params import PAPER


def _load_with(engine_name, path, mjcf=None):
    """Load an engine with every model file it might read replaced: the URDFs by ``path``, the
    MJCF by ``mjcf`` (default ``path`` too). Each adapter reads the files it needs."""
    files = ModelFiles(floating_urdf=path, paper_urdf=path, mjcf=mjcf or path)
    return get_engine(engine_name, PAPER, files)


def _one_line(exc) -> str:
    msg = str(exc.value)
    assert "\n" not in msg, msg
    return msg


def test_missing_file(engine_name, tmp_path):
    path = tmp_path / "nope.xml"
    with pytest.raises(ModelError) as exc:
        _load_with(engine_name, path)
    assert str(path) in _one_line(exc) and "not found" in str(exc.value)


def test_malformed_xml(engine_name, tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ModelError) as exc:
        _load_with(engine_name, path)
    assert str(path) in _one_line(exc) and "malformed XML" in str(exc.value)


def test_negative_inertia(engine_name, tmp_path):
    urdf, mjcf = tmp_path / "neg.urdf", tmp_path / "neg.xml"
    urdf.write_text(models.urdf_text(PAPER).replace('ixx="0.4"', 'ixx="-0.4"', 1))
    mjcf.write_text(models.mjcf_text(PAPER).replace('diaginertia="0.4 0.4 0.4"',
                                                    'diaginertia="-0.4 0.4 0.4"', 1))
    with pytest.raises(ModelError) as exc:
        _load_with(engine_name, urdf, mjcf)
    msg = _one_line(exc)
    assert (str(urdf) in msg or str(mjcf) in msg) and "shell" in msg
    assert "positive semi-definite" in msg


def test_triangle_inequality_violation(tmp_path):
    path = tmp_path / "tri.urdf"
    path.write_text(models.urdf_text(PAPER).replace('izz="0.4"', 'izz="0.9"', 1))
    problems = models.lint(path)
    assert any("triangle inequality" in p for p in problems), problems


def test_missing_inertial(tmp_path):
    path = tmp_path / "noinertial.urdf"
    text = models.urdf_text(PAPER)
    start = text.index("<inertial>", text.index('name="bob_3"'))
    end = text.index("</inertial>", start) + len("</inertial>")
    path.write_text(text[:start] + text[end:])
    with pytest.raises(ModelError, match=r"link 'bob_3' has no <inertial>"):
        _load_with("pinocchio", path)


def test_engine_rejection_is_wrapped(tmp_path):
    """A lint-clean file the engine itself refuses (unknown MJCF element) -> ModelError."""
    path = tmp_path / "odd.xml"
    path.write_text(models.mjcf_text(PAPER).replace("<worldbody>", "<worldbody><frobnicate/>", 1))
    with pytest.raises(ModelError, match=r"mujoco could not load the model") as exc:
        _load_with("mujoco", path)
    assert str(path) in _one_line(exc)


def test_bob_inertia_below_mujoco_minimum():
    with pytest.raises(ModelError, match=r"params\.bob_inertia"):
        models.mjcf_text(PAPER.replace(bob_inertia=0.0))


def test_unknown_engine():
    with pytest.raises(ParameterError, match="unknown engine 'gazebo'"):
        get_engine("gazebo")


def test_bad_vectors(engine_name):
    from tests.conftest import engine_for

    e = engine_for(engine_name)
    with pytest.raises(ParameterError, match=r"q: expected shape \(9,\), got shape \(8,\)"):
        e.mass_matrix([0.0] * 8)
    with pytest.raises(ParameterError, match="qd: contains NaN"):
        e.bias([0.0, 1.0] + [0.0] * 7, [float("nan")] * 9)


def test_cli_unknown_preset_is_one_line():
    out = subprocess.run([sys.executable, "-m", "crossval.cli", "models", "check", "--preset", "moon"],
                         capture_output=True, text=True)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "crossval: preset: unknown preset 'moon'; known presets: paper, prototype"]
    assert "Traceback" not in out.stderr


def test_errors_share_a_base():
    for cls in (ModelError, ParameterError):
        assert issubclass(cls, CrossvalError)
