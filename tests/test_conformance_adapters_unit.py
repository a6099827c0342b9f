"""Unit tests of the conformance adapters' own code, without their libraries where it can be:
the JaxSim adapter's URDF -> SDF conversion, its sample-time steps and its state maps, MuJoCo
Warp's state map, the constructors' argument checks and the adapters' versions; then a few
short calls of MuJoCo Warp itself (marked ``conformance``: left out of the default run, skipped
where ``mujoco_warp`` is not installed).

The SDF is read back with xml.etree and compared with the URDF's own numbers, read here
independently, and with SDFormat's conventions (a pose is "x y z roll pitch yaw", the joint's
pose is relative to its parent link, the child link sits at its joint's frame). The state maps
are checked against states built by hand from crossval's conventions (paper (q, qd) to the
floating-base quantities), the expected values being the (q, qd) the state was built from.
"""

from __future__ import annotations

import importlib
import importlib.metadata as md
import importlib.util
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from crossval.conformance import base, jaxsim_, mujoco_warp_
from crossval.errors import ParameterError
from crossval.foundations import conventions as cv
from crossval.foundations.params import PAPER, PROTOTYPE
from crossval.foundations.scenarios import Scenario
from crossval.models import model_path

URDF = model_path("urdf", PAPER)


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split()]


# --- URDF -> SDF (jaxsim_.urdf_to_sdf) ----------------------------------------------------


def _sdf(path) -> ET.Element:
    """The SDF written from the URDF at ``path``: its model element, after checking that the
    text is elements only (no stray text between them: a leaf holds a value, nothing else)."""
    root = ET.fromstring(jaxsim_.urdf_to_sdf(path))
    assert root.tag == "sdf" and root.get("version") == "1.10"
    for el in root.iter():
        assert el.tail is None, (el.tag, el.tail)
        if len(el):
            assert el.text is None, (el.tag, el.text)
        else:
            assert el.text is not None and el.text.strip(), el.tag
    (model,) = list(root)
    assert model.tag == "model"
    return model


def test_pose_is_the_origins_xyz_then_rpy_with_zeros_for_what_is_missing():
    def el(text):
        return ET.fromstring(text)

    assert jaxsim_._pose(None) == "<pose>0 0 0 0 0 0</pose>"
    assert jaxsim_._pose(el("<joint/>")) == "<pose>0 0 0 0 0 0</pose>"
    assert jaxsim_._pose(el("<joint/>"), "shell") == '<pose relative_to="shell">0 0 0 0 0 0</pose>'
    assert jaxsim_._pose(el('<j><origin xyz="1 2 3" rpy="0.1 0.2 0.3"/></j>'), "base") == \
        '<pose relative_to="base">1 2 3 0.1 0.2 0.3</pose>'
    assert jaxsim_._pose(el('<j><origin xyz="1 2 3"/></j>')) == "<pose>1 2 3 0 0 0</pose>"
    assert jaxsim_._pose(el('<j><origin rpy="0.1 0.2 0.3"/></j>')) == "<pose>0 0 0 0.1 0.2 0.3</pose>"
    # an empty frame name is no frame (the model frame)
    assert jaxsim_._pose(el('<j><origin xyz="4 5 6"/></j>'), "") == "<pose>4 5 6 0 0 0</pose>"


def test_the_committed_urdf_becomes_an_sdf_model_with_its_links_inertials_and_collisions():
    urdf = ET.parse(URDF).getroot()
    model = _sdf(URDF)
    assert model.get("name") == urdf.get("name") == "four_pendulum_sphere_paper"
    links = model.findall("link")
    assert [link.get("name") for link in links] == \
        [link.get("name") for link in urdf.findall("link")] == \
        ["shell", "bob_1", "bob_2", "bob_3", "bob_4"]
    parent_joint = {j.find("child").get("link"): j.get("name") for j in urdf.findall("joint")}
    for u, s in zip(urdf.findall("link"), links):
        name = u.get("name")
        poses = s.findall("pose")
        if name == "shell":  # the root link (the floating base): at the model frame
            assert poses == []
        else:  # the child link at its joint's frame
            assert len(poses) == 1 and poses[0].get("relative_to") == parent_joint[name]
            assert _floats(poses[0].text) == [0.0] * 6
        ui, si = u.find("inertial"), s.find("inertial")
        o = ui.find("origin")
        assert _floats(si.find("pose").text) == _floats(o.get("xyz")) + _floats(o.get("rpy"))
        assert si.find("pose").get("relative_to") is None
        assert float(si.find("mass").text) == float(ui.find("mass").get("value"))
        assert [child.tag for child in si.find("inertia")] == \
            ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]
        for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            assert float(si.find(f"inertia/{k}").text) == float(ui.find("inertia").get(k))
        ucol, scol = u.findall("collision"), s.findall("collision")
        assert len(scol) == len(ucol)
        for i, (uc, sc) in enumerate(zip(ucol, scol)):
            assert sc.get("name") == f"{name}_collision_{i}"
            assert _floats(sc.find("pose").text) == [0.0] * 6  # no origin in the URDF
            assert float(sc.find("geometry/sphere/radius").text) == \
                float(uc.find("geometry/sphere").get("radius"))
    # the paper robot's numbers, as the preset states them: M = 1 shell, 0.4 M R^2, four 0.25 bobs
    assert float(links[0].find("inertial/mass").text) == 1.0
    assert float(links[0].find("inertial/inertia/ixx").text) == 0.4
    assert float(links[0].find("collision/geometry/sphere/radius").text) == PAPER.R
    assert [float(link.find("inertial/mass").text) for link in links[1:]] == [PAPER.m] * 4
    # the visuals are not written (jaxsim does not draw)
    assert model.find(".//visual") is None


def test_the_committed_urdf_joints_keep_their_frames_axes_limits_and_dynamics():
    urdf = ET.parse(URDF).getroot()
    model = _sdf(URDF)
    joints = model.findall("joint")
    assert [j.get("name") for j in joints] == [f"pendulum_{i}" for i in range(1, 5)]
    for u, s in zip(urdf.findall("joint"), joints):
        assert s.get("type") == u.get("type") == "revolute"
        parent, child = u.find("parent").get("link"), u.find("child").get("link")
        assert s.find("parent").text == parent == "shell"
        assert s.find("child").text == child
        pose = s.find("pose")
        assert pose.get("relative_to") == parent
        o = u.find("origin")
        assert _floats(pose.text) == _floats(o.get("xyz")) + _floats(o.get("rpy"))
        axis = s.find("axis")
        assert _floats(axis.find("xyz").text) == _floats(u.find("axis").get("xyz")) == [0, 0, 1]
        lim = axis.find("limit")
        assert [c.tag for c in lim] == ["lower", "upper", "effort", "velocity"]
        for k in ("lower", "upper", "effort", "velocity"):
            assert float(lim.find(k).text) == float(u.find("limit").get(k))
        dyn = axis.find("dynamics")
        assert [c.tag for c in dyn] == ["spring_reference", "spring_stiffness", "damping",
                                        "friction"]
        assert [float(c.text) for c in dyn] == [0.0, 0.0, 0.0, 0.0]
    # the joint frames are the motor frames: pendulum_2's origin is at r_m along its axis
    # (tetrahedral angle), its rpy (0, eps, 0) with eps = acos(-1/3)
    p2 = _floats(joints[1].find("pose").text)
    assert math.hypot(*p2[:3]) == pytest.approx(PAPER.r_m, abs=1e-12)
    assert p2[3:] == pytest.approx([0.0, math.acos(-1.0 / 3.0), 0.0], abs=1e-12)


HAND_URDF = """<robot name="hand">
  <link name="base">
    <inertial><mass value="2.5"/><inertia ixx="1" ixy="0.1" ixz="0.2" iyy="3" iyz="0.3" izz="4"/>
    </inertial>
    <collision><origin xyz="0 0 0.5"/><geometry><sphere radius="0.7"/></geometry></collision>
    <collision><origin rpy="0 0 1.5"/><geometry><sphere radius="0.2"/></geometry></collision>
  </link>
  <link name="arm">
    <inertial><origin xyz="0.1 0.2 0.3" rpy="0.4 0.5 0.6"/><mass value="0.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/></inertial>
  </link>
  <link name="tip"/>
  <joint name="j_arm" type="revolute">
    <parent link="base"/><child link="arm"/>
    <origin xyz="1 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="2.5" effort="7" velocity="8"/>
    <dynamics damping="0.3"/>
  </joint>
  <joint name="j_tip" type="continuous">
    <parent link="arm"/><child link="tip"/>
    <origin xyz="0 0 2" rpy="0.1 0 0"/>
    <axis xyz="1 0 0"/>
  </joint>
</robot>
"""


def test_a_hand_written_urdf_defaults_and_chain(tmp_path):
    """Missing origins, rpy, limits and dynamics, a link without inertial, two collisions, a
    chain of two joints: each written as SDF states it."""
    path = tmp_path / "hand.urdf"
    path.write_text(HAND_URDF)
    model = _sdf(path)
    assert model.get("name") == "hand"
    base, arm, tip = model.findall("link")
    assert base.find("pose") is None
    assert _floats(base.find("inertial/pose").text) == [0.0] * 6  # no <origin>: zeros
    assert float(base.find("inertial/mass").text) == 2.5
    assert [float(c.text) for c in base.find("inertial/inertia")] == [1, 0.1, 0.2, 3, 0.3, 4]
    cols = base.findall("collision")
    assert [c.get("name") for c in cols] == ["base_collision_0", "base_collision_1"]
    assert _floats(cols[0].find("pose").text) == [0, 0, 0.5, 0, 0, 0]
    assert _floats(cols[1].find("pose").text) == [0, 0, 0, 0, 0, 1.5]
    assert [float(c.find("geometry/sphere/radius").text) for c in cols] == [0.7, 0.2]
    assert arm.find("pose").get("relative_to") == "j_arm"
    assert _floats(arm.find("inertial/pose").text) == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    assert arm.find("collision") is None
    assert tip.find("pose").get("relative_to") == "j_tip"
    assert tip.find("inertial") is None and len(tip.findall("pose")) == 1
    j_arm, j_tip = model.findall("joint")
    assert (j_arm.get("name"), j_arm.get("type")) == ("j_arm", "revolute")
    assert j_arm.find("pose").get("relative_to") == "base"
    assert _floats(j_arm.find("pose").text) == [1, 0, 0, 0, 0, 0]
    assert (j_arm.find("parent").text, j_arm.find("child").text) == ("base", "arm")
    assert _floats(j_arm.find("axis/xyz").text) == [0, 1, 0]
    assert [float(c.text) for c in j_arm.find("axis/limit")] == [-1.5, 2.5, 7, 8]
    # a <dynamics> without friction: friction 0; the spring elements always written
    assert [(c.tag, float(c.text)) for c in j_arm.find("axis/dynamics")] == \
        [("spring_reference", 0), ("spring_stiffness", 0), ("damping", 0.3), ("friction", 0)]
    assert (j_tip.get("name"), j_tip.get("type")) == ("j_tip", "continuous")
    assert j_tip.find("pose").get("relative_to") == "arm"
    assert _floats(j_tip.find("pose").text) == [0, 0, 2, 0.1, 0, 0]
    assert (j_tip.find("parent").text, j_tip.find("child").text) == ("arm", "tip")
    assert _floats(j_tip.find("axis/xyz").text) == [1, 0, 0]
    assert j_tip.find("axis/limit") is None  # no <limit> in the URDF
    # no <dynamics> at all: damping and friction 0
    assert [(c.tag, float(c.text)) for c in j_tip.find("axis/dynamics")] == \
        [("spring_reference", 0), ("spring_stiffness", 0), ("damping", 0), ("friction", 0)]
    # the axis holds xyz, limit and dynamics in that order, as SDFormat's <axis>
    assert [c.tag for c in j_arm.find("axis")] == ["xyz", "limit", "dynamics"]
    assert [c.tag for c in j_tip.find("axis")] == ["xyz", "dynamics"]


def test_a_dynamics_with_friction_only_keeps_it_and_zero_damping(tmp_path):
    text = HAND_URDF.replace('<dynamics damping="0.3"/>', '<dynamics friction="0.9"/>')
    path = tmp_path / "friction.urdf"
    path.write_text(text)
    j_arm = _sdf(path).find("joint")
    assert [float(c.text) for c in j_arm.find("axis/dynamics")] == [0, 0, 0, 0.9]


def test_only_sphere_collisions_are_written(tmp_path):
    path = tmp_path / "box.urdf"
    path.write_text('<robot name="b"><link name="block"><collision><geometry>'
                    '<box size="1 1 1"/></geometry></collision></link></robot>')
    with pytest.raises(ParameterError) as err:
        jaxsim_.urdf_to_sdf(path)
    assert str(err.value) == "link 'block': only sphere collisions are written"


def test_urdf_to_sdf_reads_a_path_given_as_str():
    assert jaxsim_.urdf_to_sdf(str(URDF)) == jaxsim_.urdf_to_sdf(Path(URDF))


# --- sample times as steps (conformance.base.step_gaps, used by the JaxSim and Warp adapters) --


def test_step_gaps_are_the_steps_between_consecutive_times_from_zero():
    gaps = base.step_gaps([0.0, 0.1, 0.3, 0.3, 0.7], 0.1, "simulate")
    assert gaps.tolist() == [0, 1, 2, 0, 4]
    assert gaps.dtype.kind == "i"
    assert base.step_gaps([0.2, 0.5], 0.1, "x").tolist() == [2, 3]  # from t = 0, not t[0]
    assert base.step_gaps(np.array([3, 5]), 1.0, "x").tolist() == [3, 2]
    # a rounding error far below 1e-9 s is a whole step; one of 2e-9 s is not
    assert base.step_gaps([1e-4 + 3e-10], 1e-4, "x").tolist() == [1]
    # an error of exactly 1e-9 s is still within the tolerance
    assert base.step_gaps([1e-9], 1.0, "x").tolist() == [0]
    with pytest.raises(ParameterError):
        base.step_gaps([1e-4 + 2e-9], 1e-4, "x")


@pytest.mark.parametrize("t", [[0.0, 0.15], [0.2, 0.1], [0.3, 0.3, 0.2], [-0.1, 0.0]])
def test_step_gaps_refuse_times_not_increasing_multiples_of_dt(t):
    with pytest.raises(ParameterError) as err:
        base.step_gaps(t, 0.1, "simulate_locked")
    assert str(err.value) == \
        "simulate_locked's times must be increasing multiples of dt = 0.1 s"


# --- state maps (jaxsim_ and mujoco_warp_ _paper_state, JaxsimPlant.state) ---------------


def _state(seed=3):
    """A paper (q, qd) away from gimbal lock and its floating-base quantities (crossval's
    conventions), R = 1 (the paper's; x, y in R units)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2.5, 2.5, 9)
    q[1] = rng.uniform(0.4, 2.7)
    qd = rng.normal(size=9)
    return q, qd, cv.paper_to_floating(q, qd, 1.0)


#: a library order of the pendulum joints: library slot joint_index[i] holds pendulum i
ORDER = np.array([2, 0, 3, 1])


def _jaxsim_data(f, z=1.0, vz=0.0):
    H = np.eye(4)
    H[:3, :3] = f["W_R_B"]
    H[:3, 3] = [f["W_p"][0], f["W_p"][1], z]
    s, sd = np.zeros(4), np.zeros(4)
    s[ORDER], sd[ORDER] = f["alpha"], f["alpha_d"]
    v = np.concatenate([[f["W_v"][0], f["W_v"][1], vz], f["W_omega"]])
    return SimpleNamespace(base_transform=H, base_velocity=v, joint_positions=s,
                           joint_velocities=sd)


def test_jaxsim_paper_state_reads_mixed_velocities_and_the_joint_order():
    """jaxsim's data in VelRepr.Mixed ([W_v, W_omega]), joints in the model's order: the paper
    (q, qd) the state was built from, the height and vertical velocity dropped."""
    q, qd, f = _state()
    impl = object.__new__(jaxsim_.JaxsimImplementation)
    impl.joint_index = ORDER
    out = impl._paper_state(_jaxsim_data(f, z=0.9993, vz=0.02))
    assert out.shape == (18,)
    np.testing.assert_allclose(out[:9], q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[9:], qd, rtol=0, atol=1e-12)


def test_jaxsim_plant_state_is_the_floating_state_at_the_steps_done():
    q, qd, f = _state(5)
    plant = object.__new__(jaxsim_.JaxsimPlant)
    plant.impl = SimpleNamespace(joint_index=ORDER)
    plant.data, plant.dt, plant._n = _jaxsim_data(f, z=0.98, vz=0.5), 1e-4, 37
    st = plant.state()
    assert st.t == pytest.approx(37e-4, rel=1e-15)
    np.testing.assert_array_equal(st.W_p, [f["W_p"][0], f["W_p"][1], 0.98])
    np.testing.assert_array_equal(st.W_R_B, f["W_R_B"])
    np.testing.assert_array_equal(st.W_v, [f["W_v"][0], f["W_v"][1], 0.5])
    np.testing.assert_allclose(st.B_omega, f["B_omega"], rtol=0, atol=1e-14)
    np.testing.assert_array_equal(st.alpha, q[5:])
    np.testing.assert_array_equal(st.alpha_d, qd[5:])


def test_jaxsim_plant_settings_name_the_contact_and_its_numbers():
    plant = object.__new__(jaxsim_.JaxsimPlant)
    plant.impl, plant.dt = SimpleNamespace(sphere_points=400), 5e-5
    assert plant.settings() == {"contact": "SoftContacts", "friction": 10.0, "dt": 5e-5,
                                "max_penetration": 1e-4, "sphere_points": 400}


@pytest.mark.parametrize("duration", [0.0, 4e-5, 1.5e-4, -1e-4, 2.0000001e-4])
def test_jaxsim_plant_advances_only_by_whole_steps(duration):
    plant = object.__new__(jaxsim_.JaxsimPlant)
    plant.dt, plant._n = 1e-4, 0
    with pytest.raises(ParameterError) as err:
        plant.advance(np.zeros(4), duration)
    assert str(err.value) == (f"jaxsim plant: duration {duration!r} s is not a whole number of "
                              "its steps dt = 0.0001 s")
    assert plant._n == 0


def test_jaxsim_adapter_constants():
    assert jaxsim_.JOINTS == ["pendulum_1", "pendulum_2", "pendulum_3", "pendulum_4"]
    assert jaxsim_.JAXSIM_REPRESENTATIONS == {"mixed": "Mixed", "body": "Body",
                                              "inertial": "Inertial"}
    assert (jaxsim_.FRICTION, jaxsim_.MAX_PENETRATION, jaxsim_.DT) == (10.0, 1e-4, 1e-4)
    assert jaxsim_.DEFAULT_SPHERE_POINTS == 50


def test_mujoco_warp_paper_state_reads_the_free_joint_and_the_pendulums():
    """MuJoCo's free joint: qpos [W_p, quaternion wxyz], qvel [W_v, B_omega]; here placed after
    the pendulums (offsets 4 and 4) to see every index used."""
    q, qd, f = _state(11)
    impl = object.__new__(mujoco_warp_.MujocoWarpImplementation)
    impl.free_q, impl.free_v = 4, 4
    impl.pend_q, impl.pend_v = ORDER, ORDER[::-1].copy()
    qpos, qvel = np.zeros(11), np.zeros(10)
    qpos[4:7] = [f["W_p"][0], f["W_p"][1], 0.97]
    qpos[7:11] = f["quat_wxyz"]
    qpos[ORDER] = f["alpha"]
    qvel[4:7] = [f["W_v"][0], f["W_v"][1], -0.3]
    qvel[7:10] = f["B_omega"]
    qvel[ORDER[::-1]] = f["alpha_d"]
    out = impl._paper_state(qpos, qvel)
    assert out.shape == (18,)
    np.testing.assert_allclose(out[:9], q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[9:], qd, rtol=0, atol=1e-12)


# --- constructors' argument checks, versions ---------------------------------------------


@pytest.mark.parametrize("rep", ["mixed", "body", "FREE_JOINT"])
def test_mujoco_warp_has_only_the_free_joint_representation(rep):
    with pytest.raises(ParameterError) as err:
        mujoco_warp_.MujocoWarpImplementation(representation=rep)
    assert str(err.value) == (f"MuJoCo Warp: representation {rep!r}: its free joint's velocity "
                              "is 'free_joint' only")


@pytest.mark.parametrize("rep", ["body", "free_joint", "MIXED"])
def test_dart_has_only_the_mixed_representation(rep):
    from crossval.conformance.dart_ import DartImplementation

    with pytest.raises(ParameterError) as err:
        DartImplementation(representation=rep)
    assert str(err.value) == (f"DART: representation {rep!r}: its FreeJoint's velocity is "
                              "'mixed' only")


def _installed_version(dist: str) -> str | None:
    """The Version field of the distribution's METADATA file found on sys.path, read as text
    (None when no such distribution is installed)."""
    stem = dist.replace("-", "_").lower()
    for entry in sys.path:
        for meta in sorted(Path(entry or ".").glob("*.dist-info/METADATA")):
            if meta.parent.name.lower().split("-")[0] == stem:
                for line in meta.read_text(errors="replace").splitlines():
                    if line.startswith("Version:"):
                        return line.split(":", 1)[1].strip()
    return None


@pytest.mark.parametrize("module,dist", [("jaxsim_", "jaxsim"), ("mujoco_warp_", "mujoco-warp"),
                                         ("dart_", "dartpy"), ("idyntree_", "idyntree"),
                                         ("adam_", "adam-robotics")])
def test_version_is_the_installed_distributions(module, dist):
    """The adapter's version() is its distribution's, read from its METADATA file; where the
    library is not installed, importlib's PackageNotFoundError naming the distribution."""
    expected = _installed_version(dist)
    mod = importlib.import_module(f"crossval.conformance.{module}")
    if expected is None:
        with pytest.raises(md.PackageNotFoundError, match=dist):
            mod.version()
        return
    assert mod.version() == expected
    assert md.version(dist) == expected  # the finder here is the one importlib uses



# --- MuJoCo Warp itself: short calls on Warp's CPU device --------------------------------
# Measured here: the first call in a process compiles Warp's kernels (~150 s, then cached on
# disk); with the cache warm a process's first model takes ~4 s, each call after it < 0.5 s.


def _warp(params=PAPER):
    pytest.importorskip("mujoco_warp")
    return mujoco_warp_.MujocoWarpImplementation(params)


def _random_state(seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2.0, 2.0, 9)
    q[1] = rng.uniform(0.5, 2.6)
    return q, rng.normal(size=9)


#: float32 rounding: MuJoCo Warp's terms agree with the reference to a few float32 epsilons of
#: their largest entry (measured worst 4.8e-7); a wrong index or sign misses by far more
F32 = 2e-5


def _close32(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / np.max(np.abs(b)))


@pytest.mark.conformance
@pytest.mark.parametrize("params", [PAPER, PROTOTYPE], ids=["paper", "prototype"])
def test_mujoco_warp_terms_are_the_lagrangians_to_float32(params):
    """M, bias = V + G, G and the rolling constraint's A of MuJoCo Warp's model of the robot's
    own MJCF against the hand-derived Lagrangian, at two random states; the total mass is
    M + 4 m; the energy is the Lagrangian's K + U with U measured from the floor (MuJoCo's
    heights) instead of the centre's plane: U + (M + 4 m) g R."""
    import mujoco

    impl = _warp(params)
    assert impl.representation == "free_joint"
    assert impl.total_mass() == pytest.approx(params.M + 4 * params.m, rel=1e-12)
    # the MJCF's own solver tolerance (1e-12) raised to 1e-6
    mjcf = model_path("mjcf", params)
    assert mujoco.MjModel.from_xml_path(str(mjcf)).opt.tolerance == 1e-12
    assert impl.mjm.opt.tolerance == mujoco_warp_.SOLVER_TOLERANCE == 1e-6
    from crossval import lagrangian as L

    m_total = params.M + 4 * params.m
    for seed in (1, 2):
        q, qd = _random_state(seed)
        assert _close32(impl.mass_matrix(q), L.mass_matrix(q, params)) < F32
        assert _close32(impl.bias(q, qd), L.coriolis(q, qd, params) + L.gravity(q, params)) < F32
        assert _close32(impl.gravity(q), L.gravity(q, params)) < F32
        assert _close32(impl.constraint_matrix(q), L.constraint_matrix(q, params)) < F32
        E = L.energy(q, qd, params) + m_total * params.g * params.R
        assert impl.energy(q, qd) == pytest.approx(E, rel=F32)
    # the bias at zero velocity is the gravity (the velocity set to the library is qd's)
    q, _ = _random_state(3)
    assert _close32(impl.bias(q, np.zeros(9)), L.gravity(q, params)) < F32


def _scenario():
    """A start with every coordinate and rate non-zero and four different torques (x, y in R
    units, as the named scenarios)."""
    return Scenario("unit", np.array([0.3, 1.2, -0.4, 0.3, -0.2, 0.5, -0.6, 0.7, 0.1]),
                    np.array([0.2, -0.1, 0.3, 0.4, -0.25, 0.5, 0.4, -0.3, 0.2]),
                    np.array([0.3, -0.2, 0.5, -0.4]), 1.0, "a unit test's start")


def _mujoco_c(params, sc, steps):
    """MuJoCo's own C steps (float64, ``mj_step``) of the robot's MJCF with simulate's solver
    tolerance from the scenario's start (x, y and their rates scaled by R), the torques on the
    motors named for the pendulums: paper [q, qd] (18,) after each number of steps."""
    import mujoco

    from crossval.conformance import maps

    R = params.R
    m = mujoco.MjModel.from_xml_path(str(model_path("mjcf", params)))
    m.opt.tolerance = 1e-6
    d = mujoco.MjData(m)
    q0, qd0 = np.array(sc.q0, dtype=float), np.array(sc.qd0, dtype=float)
    q0[3:5] *= R
    qd0[3:5] *= R
    H = maps.base_pose(q0, R)
    nu = maps.velocity_map("free_joint", q0, R) @ qd0
    fq, fv = m.joint("root").qposadr[0], m.joint("root").dofadr[0]
    d.qpos[fq:fq + 3] = H[:3, 3]
    d.qpos[fq + 3:fq + 7] = cv.matrix_to_quat_wxyz(H[:3, :3])
    d.qvel[fv:fv + 6] = nu[:6]
    pq = [m.joint(f"pendulum_{i}").qposadr[0] for i in range(1, 5)]
    pv = [m.joint(f"pendulum_{i}").dofadr[0] for i in range(1, 5)]
    d.qpos[pq], d.qvel[pv] = q0[5:], qd0[5:]
    for i in range(4):
        d.ctrl[m.actuator(f"motor_{i + 1}").id] = sc.tau[i]
    rows, done = [], 0
    for n in steps:
        while done < n:
            mujoco.mj_step(m, d)
            done += 1
        q, qd = cv.floating_to_paper(d.qpos[fq:fq + 3], cv.quat_wxyz_to_matrix(d.qpos[fq + 3:fq + 7]),
                                     d.qvel[fv:fv + 3], d.qvel[fv + 3:fv + 6], d.qpos[pq], d.qvel[pv])
        rows.append(np.concatenate([q, qd]))
    return np.array(rows)


@pytest.mark.conformance
@pytest.mark.parametrize("params", [PAPER, PROTOTYPE], ids=["paper", "prototype"])
def test_mujoco_warp_simulate_starts_at_the_scenario_and_steps_as_mujoco(params):
    """simulate's first sample is the scenario's start (x, y and their rates scaled by R); after
    2 and 3 steps of dt the positions are MuJoCo's own C steps' on the same MJCF to float32
    rounding (measured 1.5e-5: the rates differ by up to 5e-2, the stiff contact's force in
    float32), and the torques' effect on the rates (the run less the run without torques) is
    MuJoCo's (measured 2e-5 of effects of 2e-4 to 1.5e-3)."""
    impl = _warp(params)
    sc, R = _scenario(), params.R
    dt = 1e-4
    assert impl.mjm.opt.timestep == dt
    t = [0.0, 2 * dt, 3 * dt]
    out = impl.simulate(sc, t)
    assert out.shape == (3, 18)
    start = np.concatenate([sc.q0, sc.qd0])
    start[[3, 4, 12, 13]] *= R
    np.testing.assert_allclose(out[0], start, rtol=0, atol=1e-6)
    ref = _mujoco_c(params, sc, [0, 2, 3])
    np.testing.assert_allclose(ref[0], start, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[1:, :9], ref[1:, :9], rtol=0, atol=3e-5)
    # the positions moved by more than that: the steps were taken
    assert np.max(np.abs(out[2, :9] - out[1, :9])) > 5e-5
    free = Scenario("no torque", sc.q0, sc.qd0, np.zeros(4), 1.0, "")
    effect = out - impl.simulate(free, t)
    effect_ref = ref - _mujoco_c(params, free, [0, 2, 3])
    assert np.min(np.abs(effect_ref[2, 14:])) > 2e-4
    np.testing.assert_allclose(effect[:, 9:], effect_ref[:, 9:], rtol=0, atol=6e-5)


@pytest.mark.conformance
@pytest.mark.parametrize("t", [[0.0, 1.5e-4], [2e-4, 1e-4], [-1e-4, 0.0]])
def test_mujoco_warp_simulate_refuses_times_not_increasing_multiples_of_dt(t):
    impl = _warp()
    with pytest.raises(ParameterError) as err:
        impl.simulate("double_half", t)
    assert str(err.value) == "simulate's times must be increasing multiples of dt = 0.0001 s"


@pytest.mark.conformance
def test_mujoco_warp_simulate_takes_repeated_times_and_rounding_errors_to_1e_9_s():
    """A time repeated gives the same state twice; a time 1e-9 s from a step (the tolerance)
    is that step."""
    impl = _warp()
    out = impl.simulate(_scenario(), [1e-9, 1e-4, 1e-4])
    start = np.concatenate([_scenario().q0, _scenario().qd0])
    np.testing.assert_allclose(out[0], start, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(out[1], out[2])
    assert np.max(np.abs(out[1] - out[0])) > 1e-5


@pytest.mark.conformance
def test_mujoco_warp_keeps_the_planted_conversion_mistakes():
    pytest.importorskip("mujoco_warp")
    impl = mujoco_warp_.MujocoWarpImplementation(mapped_as="mixed", tdot=False)
    assert (impl.representation, impl.mapped_as, impl.tdot) == ("free_joint", "mixed", False)


# --- adam, iDynTree, DART: defaults, the robot's parameters, what is passed on -----------


def _adapter(lib, **kw):
    """The adapter of ``lib`` (skipped when the library is not installed)."""
    module, cls, dist = {"adam": ("adam_", "AdamImplementation", "adam"),
                         "idyntree": ("idyntree_", "IDynTreeImplementation", "idyntree"),
                         "dart": ("dart_", "DartImplementation", "dartpy")}[lib]
    if importlib.util.find_spec(dist) is None:
        pytest.skip(f"{dist} is not installed")
    return getattr(importlib.import_module(f"crossval.conformance.{module}"), cls)(**kw)


LIBS = ["adam", "idyntree", "dart"]


@pytest.mark.conformance
@pytest.mark.parametrize("lib", LIBS)
def test_the_adapter_defaults_to_the_mixed_representation(lib):
    impl = _adapter(lib)
    assert impl.representation == impl.mapped_as == "mixed"
    assert impl.params is PAPER and impl.tdot is True
    q, _ = _random_state(4)
    from crossval import lagrangian as L

    np.testing.assert_allclose(impl.mass_matrix(q), L.mass_matrix(q), rtol=0, atol=1e-12)


@pytest.mark.conformance
@pytest.mark.parametrize("lib", LIBS)
def test_the_adapter_models_the_robot_it_is_given(lib):
    """The prototype (R = 0.165 m, M = 2.6 kg, m = 0.4 kg): its own URDF and its radius in the
    maps: M, G and the rolling constraint's A (which holds R) are the Lagrangian's of the
    prototype, the total mass 4.2 kg."""
    from crossval import lagrangian as L

    impl = _adapter(lib, params=PROTOTYPE)
    assert impl.params is PROTOTYPE
    assert impl.total_mass() == pytest.approx(PROTOTYPE.M + 4 * PROTOTYPE.m, rel=1e-12)
    q, qd = _random_state(6)
    scale = np.max(np.abs(L.mass_matrix(q, PROTOTYPE)))
    np.testing.assert_allclose(impl.mass_matrix(q), L.mass_matrix(q, PROTOTYPE), rtol=0,
                               atol=1e-12 * scale)
    np.testing.assert_allclose(impl.gravity(q), L.gravity(q, PROTOTYPE), rtol=0, atol=1e-12)
    np.testing.assert_allclose(impl.constraint_matrix(q), L.constraint_matrix(q, PROTOTYPE),
                               rtol=0, atol=1e-12)


@pytest.mark.conformance
@pytest.mark.parametrize("lib", LIBS)
def test_the_adapter_keeps_the_planted_conversion_mistakes(lib):
    """``mapped_as`` and ``tdot=False`` reach the shared mapping: the bias without the
    M_lib Tdot qd term differs from the Lagrangian's; M mapped with the body map differs."""
    from crossval import lagrangian as L
    from crossval.conformance import maps

    q, qd = _random_state(8)
    bias = L.coriolis(q, qd) + L.gravity(q)
    no_tdot = _adapter(lib, tdot=False)
    assert no_tdot.tdot is False and no_tdot.mapped_as == "mixed"
    assert np.max(np.abs(no_tdot.bias(q, qd) - bias)) > 1e-2
    body = _adapter(lib, mapped_as="body")
    assert body.mapped_as == "body" and body.tdot is True
    T = maps.velocity_map("body", q, PAPER.R)
    M_lib = body.library_terms(maps.base_pose(q, PAPER.R), q[5:], None)[0]
    np.testing.assert_allclose(body.mass_matrix(q), T.T @ M_lib @ T, rtol=0, atol=1e-12)
    assert np.max(np.abs(body.mass_matrix(q) - L.mass_matrix(q))) > 1e-2


@pytest.mark.conformance
@pytest.mark.parametrize("lib", LIBS)
def test_library_terms_without_a_velocity_have_no_bias(lib):
    """FloatingBaseAdapter.library_terms' contract: h_lib is None when nu is None."""
    from crossval.conformance import maps

    impl = _adapter(lib)
    q, _ = _random_state(9)
    M, h, g = impl.library_terms(maps.base_pose(q, PAPER.R), q[5:], None)
    assert h is None and M.shape == (10, 10) and g.shape == (10,)


@pytest.mark.conformance
@pytest.mark.parametrize("lib,name", [("idyntree", "iDynTree"), ("dart", "DART")])
def test_a_urdf_the_library_cannot_read_is_named(lib, name, tmp_path):
    path = tmp_path / "missing.urdf"
    with pytest.raises(RuntimeError) as err:
        _adapter(lib, urdf=path)
    assert str(err.value) == f"{name} could not load {path}"


@pytest.mark.conformance
def test_dart_simulate_starts_at_the_scenario_scaled_to_the_robot():
    """simulate's first sample is the scenario's start with x, y and their rates in the robot's
    units (R = 0.165 m): every coordinate and rate non-zero."""
    impl = _adapter("dart", params=PROTOTYPE)
    sc = _scenario()
    out = impl.simulate(sc, [0.0, 1e-4])
    start = np.concatenate([sc.q0, sc.qd0])
    start[[3, 4, 12, 13]] *= PROTOTYPE.R
    np.testing.assert_allclose(out[0], start, rtol=0, atol=1e-12)
    assert np.max(np.abs(out[1] - out[0])) > 1e-5  # one step taken
