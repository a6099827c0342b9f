"""crossval.models piece by piece: build's choice of files, lint's every rule and message on
hand-written model files, and the motor geometry written for a non-default tetrahedral angle.

Expectations come from hand computations (eigenvalues of small tensors, the motor frames of
params.motor_rotations' docstring), the module's documented file layout, and MuJoCo itself for
its minimum mass and inertia (mjMINVAL)."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from crossval import models
from crossval.errors import ModelError
from crossval.foundations.params import PAPER, PRESETS


# -- build -------------------------------------------------------------------------------------
def _layout(root, stem):
    """The three files of one robot under root, in generate()'s order (module docstring)."""
    return [root / "urdf" / f"{stem}.urdf", root / "urdf" / f"{stem}_paper_coords.urdf",
            root / "mjcf" / f"{stem}.xml"]


@pytest.mark.parametrize("params", [PAPER.replace(name="other"), PAPER.replace(m=0.3)],
                         ids=["new_name", "preset_name_other_values"])
def test_build_refuses_a_non_preset_robot_into_models(params):
    with pytest.raises(ModelError) as exc:
        models.build(check=True, params=params)
    assert str(exc.value) == (
        f"models build: robot {params.name!r} is not a preset; models/ holds the presets' "
        "committed files only: give --out DIR")


def test_build_of_one_preset_checks_only_its_files(tmp_path, monkeypatch):
    """A preset without out: that preset's three files in models/ (all missing here), not every
    preset's."""
    monkeypatch.setattr(models, "MODELS_DIR", tmp_path)
    stale = models.build(check=True, params=PRESETS["prototype"])
    assert stale == _layout(tmp_path, "four_pendulum_sphere_prototype")
    assert list(tmp_path.iterdir()) == []  # check writes nothing


def test_build_into_a_new_nested_folder_writes_the_paper_preset(tmp_path, monkeypatch):
    """out alone: the paper preset's files under out, whose parents do not exist yet; models/
    (here an empty folder) is not touched; a second build finds them fresh."""
    monkeypatch.setattr(models, "MODELS_DIR", tmp_path / "committed")
    out = tmp_path / "new" / "deeper"
    want = _layout(out, "four_pendulum_sphere")
    assert models.build(out=out) == want
    assert sorted(p for p in tmp_path.rglob("*") if p.is_file()) == sorted(want)
    assert want[0].read_text() == models.urdf_text(PAPER, "floating")
    assert want[1].read_text() == models.urdf_text(PAPER, "paper_coords")
    assert want[2].read_text() == models.mjcf_text(PAPER)
    assert models.build(check=True, out=out) == []


def test_inertia_matrix_is_a_float_tensor():
    """(ixx, iyy, izz, ixy, ixz, iyz) -> the symmetric 3x3 tensor, as floats even from ints."""
    I = models._inertia_matrix(1, 2, 3, 4, 5, 6)
    assert I.dtype == np.float64
    assert I.tolist() == [[1.0, 4.0, 5.0], [4.0, 2.0, 6.0], [5.0, 6.0, 3.0]]


# -- lint: URDF --------------------------------------------------------------------------------
def _urdf(*links: str) -> str:
    return "<robot name='t'>" + "".join(links) + "</robot>"


def _link(inertial: str, name: str | None = "a") -> str:
    named = "" if name is None else f" name='{name}'"
    return f"<link{named}><inertial>{inertial}</inertial></link>"


def _inertia(**attrs) -> str:
    return "<inertia " + " ".join(f"{k}='{v}'" for k, v in attrs.items()) + "/>"


UNIT = dict(ixx=1, iyy=1, izz=1, ixy=0, ixz=0, iyz=0)


def _lint(tmp_path, text, name="m.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path, models.lint(path)


def test_lint_reads_off_diagonals_as_zero_when_absent(tmp_path):
    path, problems = _lint(tmp_path, _urdf(_link("<mass value='1'/>" + _inertia(ixx=1, iyy=1, izz=1))))
    assert problems == []


# Each attribute alone made bad: a diagonal moment of -1 (eigenvalues -1, 1, 1), or a product
# of inertia of 2 on the unit tensor (eigenvalues 1 - 2, 1, 1 + 2).
@pytest.mark.parametrize("attr", ["ixx", "iyy", "izz", "ixy", "ixz", "iyz"])
def test_lint_reads_each_inertia_attribute(tmp_path, attr):
    diagonal = attr in ("ixx", "iyy", "izz")
    attrs = {**UNIT, attr: -1 if diagonal else 2}
    path, problems = _lint(tmp_path, _urdf(_link("<mass value='1'/>" + _inertia(**attrs))))
    ev = "-1, 1, 1" if diagonal else "-1, 1, 3"
    assert problems == [
        f"{path}: link 'a': inertia not positive semi-definite (eigenvalue -1)",
        f"{path}: link 'a': principal inertias {ev} violate the triangle inequality"]


def test_lint_negative_mass(tmp_path):
    path, problems = _lint(tmp_path, _urdf(_link("<mass value='-1'/>" + _inertia(**UNIT))))
    assert problems == [f"{path}: link 'a': negative mass -1.0"]


def test_lint_non_numeric_attribute(tmp_path):
    path, problems = _lint(tmp_path, _urdf(_link("<mass value='heavy'/>" + _inertia(**UNIT))))
    assert problems == [f"{path}: <mass> attribute value='heavy' is not a number",
                        f"{path}: link 'a': non-finite mass or inertia"]


@pytest.mark.parametrize("mass, ixx", [("1", "inf"), ("nan", "1")], ids=["inertia", "mass"])
def test_lint_non_finite_inertia_or_mass_alone(tmp_path, mass, ixx):
    path, problems = _lint(tmp_path, _urdf(_link(f"<mass value='{mass}'/>"
                                                 + _inertia(**{**UNIT, "ixx": ixx}))))
    assert problems == [f"{path}: link 'a': non-finite mass or inertia"]


@pytest.mark.parametrize("inertial", ["<mass value='1'/>", _inertia(**UNIT)], ids=["no_inertia", "no_mass"])
def test_lint_inertial_lacking_mass_or_inertia(tmp_path, inertial):
    path, problems = _lint(tmp_path, _urdf(_link(inertial, name="frame")))
    assert problems == [f"{path}: link 'frame': <inertial> lacks <mass> or <inertia>"]


def test_lint_goes_on_after_a_link_without_inertial(tmp_path):
    """Every link is checked: an unnamed link without <inertial> (named '?'), then a bad one."""
    text = _urdf("<link/>", _link("<mass value='-2'/>" + _inertia(**UNIT), name="b"))
    path, problems = _lint(tmp_path, text)
    assert problems == [f"{path}: link '?' has no <inertial>",
                        f"{path}: link 'b': negative mass -2.0"]


def test_lint_accepts_a_flat_plate(tmp_path):
    """A thin plate's moments satisfy I_z = I_x + I_y exactly: the triangle inequality's edge
    is valid physics (0.25 + 0.75 = 1 exactly in doubles)."""
    attrs = {**UNIT, "ixx": 0.25, "iyy": 0.75}
    path, problems = _lint(tmp_path, _urdf(_link("<mass value='1'/>" + _inertia(**attrs))))
    assert problems == []


@pytest.mark.parametrize("s", [300.0, 3e4, 3e6])
def test_lint_accepts_an_off_axis_rod_at_any_scale(tmp_path, s):
    """A thin rod along the body diagonal u = (1, 1, 1)/sqrt(3), moment s about any axis normal
    to it: I = s (E - u u^T), entries 2s/3 and -s/3, exact principal moments 0, s, s. Its
    computed smallest eigenvalue is round-off (~1e-16 s, of either sign): valid at every s."""
    d, o = 2 * s / 3, -s / 3
    attrs = dict(ixx=d, iyy=d, izz=d, ixy=o, ixz=o, iyz=o)
    path, problems = _lint(tmp_path, _urdf(_link("<mass value='1'/>" + _inertia(**attrs))))
    assert problems == []


def test_lint_unknown_root_element(tmp_path):
    path, problems = _lint(tmp_path, "<sdf><link name='a'/></sdf>", name="m.sdf")
    assert problems == [f"{path}: root element <sdf> is neither <robot> (URDF) nor <mujoco> (MJCF)"]


# -- lint: MJCF --------------------------------------------------------------------------------
def _mjcf_body(inertial_attrs: str) -> str:
    return (f"<mujoco><worldbody><body name='b'><inertial pos='0 0 0' {inertial_attrs}/>"
            "</body></worldbody></mujoco>")


@pytest.mark.parametrize("attrs, problem", [
    ("mass='1'", "<inertial> lacks diaginertia"),
    ("mass='1' diaginertia='1 one 1'", "diaginertia is not numeric"),
    ("mass='1' diaginertia='1 1'", "diaginertia needs 3 numbers"),
], ids=["missing", "not_numeric", "two_numbers"])
def test_lint_mjcf_diaginertia(tmp_path, attrs, problem):
    path, problems = _lint(tmp_path, _mjcf_body(attrs), name="m.xml")
    assert problems == [f"{path}: body 'b': {problem}"]


# (bob mass, bob diaginertia) and whether MuJoCo compiles the model: mjMINVAL = 1e-15 is the
# smallest accepted, the next value below it is refused, for the mass and for an inertia alone.
MUJOCO_MINIMUM_CASES = [(1e-15, "1e-15 1e-15 1e-15", True), (9.9e-16, "1e-12 1e-12 1e-12", False),
                        (0.25, "9.9e-16 1e-12 1e-12", False)]


@pytest.mark.parametrize("mass, diag, accepted", MUJOCO_MINIMUM_CASES,
                         ids=["at_minimum", "mass_below", "one_inertia_below"])
def test_lint_mujoco_minimum_agrees_with_mujoco(tmp_path, mass, diag, accepted):
    mujoco = pytest.importorskip("mujoco")
    text = models.mjcf_text(PAPER).replace(
        'mass="0.25" diaginertia="1e-12 1e-12 1e-12"', f'mass="{mass!r}" diaginertia="{diag}"', 1)
    try:
        mujoco.MjModel.from_xml_string(text)
        compiled = True
    except ValueError as exc:
        assert "mjMINVAL" in str(exc)
        compiled = False
    assert compiled is accepted
    path, problems = _lint(tmp_path, text, name="m.xml")
    assert problems == ([] if accepted else [
        f"{path}: body 'bob_1': mass or principal inertia below MuJoCo's minimum 1e-15"])


def test_mjcf_text_writes_a_bob_inertia_at_mujocos_minimum():
    mujoco = pytest.importorskip("mujoco")
    text = models.mjcf_text(PAPER.replace(bob_inertia=1e-15))
    model = mujoco.MjModel.from_xml_string(text)
    assert model.body_inertia[2].tolist() == [1e-15] * 3


# -- a tetrahedral angle other than acos(-1/3) -------------------------------------------------
EPS = 1.5  # rad


def _motor_frames(eps):
    """Motor i's position r_m B_R_i e_z and URDF rpy, from B_R_1 = I, B_R_2 = Ry(eps),
    B_R_3 = Rz(120 deg) Ry(eps), B_R_4 = Rz(-120 deg) Ry(eps)."""
    r, se, ce = PAPER.r_m, math.sin(eps), math.cos(eps)
    c, s = math.cos(2 * math.pi / 3), math.sin(2 * math.pi / 3)
    pos = [(0.0, 0.0, r), (r * se, 0.0, r * ce), (r * c * se, r * s * se, r * ce),
           (r * c * se, -r * s * se, r * ce)]
    rpy = [(0.0, 0.0, 0.0), (0.0, eps, 0.0), (0.0, eps, 2 * math.pi / 3), (0.0, eps, -2 * math.pi / 3)]
    return pos, rpy


def _floats(s):
    return [float(v) for v in s.split()]


@pytest.mark.parametrize("coords", ["floating", "paper_coords"])
def test_urdf_writes_the_motor_frames_of_the_given_angle(coords):
    root = ET.fromstring(models.urdf_text(PAPER, coords, tetrahedral_angle=EPS))
    pos, rpy = _motor_frames(EPS)
    for i, joint in enumerate(models.PENDULUM_JOINTS):
        origin = root.find(f"joint[@name='{joint}']/origin")
        assert _floats(origin.get("xyz")) == pytest.approx(pos[i], abs=1e-15)
        assert _floats(origin.get("rpy")) == pytest.approx(rpy[i], abs=1e-15)


def test_mjcf_writes_the_motor_frames_of_the_given_angle():
    root = ET.fromstring(models.mjcf_text(PAPER, tetrahedral_angle=EPS))
    pos, _ = _motor_frames(EPS)
    for i in range(4):
        body = root.find(f".//body[@name='bob_{i + 1}']")
        assert _floats(body.get("pos")) == pytest.approx(pos[i], abs=1e-15)
    # bob 2's frame is Ry(eps): quaternion (cos eps/2, 0, sin eps/2, 0)
    quat = _floats(root.find(".//body[@name='bob_2']").get("quat"))
    assert quat == pytest.approx([math.cos(EPS / 2), 0.0, math.sin(EPS / 2), 0.0], abs=1e-15)
