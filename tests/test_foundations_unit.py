"""crossval/foundations, function by function: each result against a hand computation, a
textbook closed form, a finite difference or the documented value (the docstrings' own words).

Used by the mutation run of the package (mutation_testing/packages.toml)."""

import io
import json
import locale
import math
import signal
import subprocess
import types

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from crossval.errors import ParameterError, SingularConfiguration
from crossval.foundations import conventions as C
from crossval.foundations import (
    interrupt,
    jsonio,
    params,
    provenance,
    sampling,
    scenarios,
    validation,
)
from crossval.foundations.progress import ProgressBar
from crossval.foundations.trajectory import Trajectory

PI = math.pi


# -- conventions: elementary rotations and Euler sequences -------------------------------------
def _textbook(axis, a):
    """The right-handed rotation by a about a coordinate axis, written out (any textbook)."""
    c, s = math.cos(a), math.sin(a)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def test_rot_y_is_the_right_handed_rotation_about_y():
    a = 0.7
    assert np.array_equal(C.rot_y(a), _textbook("y", a))
    # right-hand rule: a quarter turn about y takes z to x
    assert np.allclose(C.rot_y(PI / 2) @ [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], atol=1e-15)


def test_euler_to_matrix_multiplies_the_sequence_in_order():
    a, b, c = 0.4, -1.1, 2.3
    want = _textbook("z", a) @ _textbook("y", b) @ _textbook("x", c)
    assert np.allclose(C.euler_to_matrix("zyx", a, b, c), want, atol=1e-15, rtol=0)


def test_body_omega_matrix_of_any_sequence_against_finite_differences():
    h = 1e-6
    for axes in ("zyx", "xyz", "zxz", "yzx"):
        e = np.array([0.4, -0.9, 1.3])
        ed = np.array([0.7, -0.2, 0.5])
        R = C.euler_to_matrix(axes, *e)
        Rd = (C.euler_to_matrix(axes, *(e + h * ed)) - C.euler_to_matrix(axes, *(e - h * ed))) / (2 * h)
        W = R.T @ Rd  # [B_omega]x
        B_omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
        E = C.euler_rates_to_body_omega_matrix_axes(axes, *e)
        assert np.max(np.abs(E @ ed - B_omega)) < 1e-8, axes


def test_euler_to_zxz_gives_the_same_orientation():
    a, b, c = 0.4, -1.1, 2.3
    R = _textbook("z", a) @ _textbook("y", b) @ _textbook("x", c)
    phi, theta, psi = C.euler_to_zxz("zyx", a, b, c)
    assert 0 < theta < PI
    back = _textbook("z", phi) @ _textbook("x", theta) @ _textbook("z", psi)
    assert np.max(np.abs(back - R)) < 1e-14


def test_gimbal_lock_messages_name_the_place_only_when_given():
    with pytest.raises(SingularConfiguration, match=r"^theta = "):
        C.euler_to_zxz("zxz", 0.1, 0.0, 0.2)
    with pytest.raises(SingularConfiguration, match=r"^here: theta = "):
        C.euler_to_zxz("zxz", 0.1, 0.0, 0.2, where="here")
    with pytest.raises(SingularConfiguration, match=r"^theta = "):
        C.matrix_to_euler_zxz(np.eye(3))
    with pytest.raises(SingularConfiguration, match=r"^t = 2 s: theta = "):
        C.matrix_to_euler_zxz(np.eye(3), where="t = 2 s")
    with pytest.raises(SingularConfiguration, match=r"^theta = 0 rad"):
        C.check_not_gimbal_locked(0.0)
    with pytest.raises(SingularConfiguration, match=r"^theta = "):
        C.body_omega_to_euler_rates(0.0, 0.3, np.ones(3))
    with pytest.raises(SingularConfiguration, match=r"^there: theta = "):
        C.floating_to_paper(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), np.zeros(4),
                            np.zeros(4), where="there")
    with pytest.raises(SingularConfiguration, match=r"^theta = "):
        C.floating_to_paper(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), np.zeros(4),
                            np.zeros(4))


def test_gimbal_lock_bound_is_strict():
    """|sin theta| < 1e-6 is singular (the docstrings): exactly 1e-6 is not."""
    s = C.GIMBAL_LOCK_SIN
    R = np.array([[1.0, 0.0, 0.0], [0.0, math.sqrt(1 - s * s), -s], [0.0, s, math.sqrt(1 - s * s)]])
    assert C.matrix_to_euler_zxz(R)[1] == pytest.approx(s, rel=1e-9)
    theta = math.asin(s)
    while math.sin(theta) < s:
        theta = math.nextafter(theta, 1.0)
    while math.sin(theta) > s:
        theta = math.nextafter(theta, 0.0)
    if math.sin(theta) == s:
        C.check_not_gimbal_locked(theta)  # does not raise
    with pytest.raises(SingularConfiguration):
        C.check_not_gimbal_locked(math.nextafter(math.asin(s), 0.0) * (1 - 1e-9))
    with pytest.raises(SingularConfiguration):
        C.check_not_gimbal_locked(math.nan)


def test_geodesic_angle_of_a_half_turn_with_rounding():
    # a half turn whose trace came out a rounding below -1: acos must not leave its domain
    R_b = np.diag([-1.0 - 4e-16, -1.0, 1.0])
    assert C.geodesic_angle(np.eye(3), R_b) == PI


# -- conventions: quaternions ------------------------------------------------------------------
def _quat_matrix(q):
    """Rotation matrix of a unit quaternion (w, x, y, z), the textbook formula."""
    w, x, y, z = q
    return np.array([[w*w + x*x - y*y - z*z, 2*(x*y - w*z), 2*(x*z + w*y)],
                     [2*(x*y + w*z), w*w - x*x + y*y - z*z, 2*(y*z - w*x)],
                     [2*(x*z - w*y), 2*(y*z + w*x), w*w - x*x - y*y + z*z]])


@pytest.mark.parametrize("q", [
    (0.4, 1e-9, 0.0, math.sqrt(1 - 0.16 - 1e-18)),        # trace < 0, y exactly 0, x tiny
    (0.4, 0.55, 0.0, math.sqrt(1 - 0.16 - 0.3025)),       # trace < 0, z largest, y = 0
    (0.4, -0.55, 0.0, math.sqrt(1 - 0.16 - 0.3025)),
    (0.3, 0.0, 0.0, math.sqrt(1 - 0.09)),                 # trace < 0, about z only
    (0.9, 0.1, -0.3, math.sqrt(1 - 0.81 - 0.01 - 0.09)),  # trace > 0
])
def test_matrix_to_quat_branches_are_exact(q):
    q = np.array(q)
    got = C.matrix_to_quat_wxyz(_quat_matrix(q))
    assert np.max(np.abs(got - q)) < 1e-12


def test_matrix_to_quat_of_a_drifted_matrix_is_unit():
    q = C.matrix_to_quat_wxyz(1.01 * C.rot_z(0.3))
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
    assert q[1] == 0.0 and q[2] == 0.0 and q[0] > 0 and q[3] > 0  # about +z


def test_quat_to_matrix_normalizes_first():
    assert np.allclose(C.quat_wxyz_to_matrix([2.0, 0.0, 0.0, 0.0]), np.eye(3), atol=0)
    q = np.array([1.0, 2.0, -3.0, 0.5])
    assert np.allclose(C.quat_wxyz_to_matrix(3.0 * q), _quat_matrix(q / np.linalg.norm(q)),
                       atol=1e-15)


def test_quaternion_reorder_gives_float_arrays():
    for f, q, want in ((C.wxyz_to_xyzw, [1, 2, 3, 4], [2, 3, 4, 1]),
                       (C.xyzw_to_wxyz, [1, 2, 3, 4], [4, 1, 2, 3])):
        out = f(q)
        assert out.dtype == np.float64 and out.tolist() == want


# -- conventions: paper state and the floating state -------------------------------------------
Q_HAND = [0, 1, 0, 3, -2, 1, 2, 3, 4]        # phi = 0, theta = 1 rad, psi = 0; ints on purpose
QD_HAND = [1, 2, 3, 4, 5, 6, 7, 8, 9]


def test_paper_to_floating_of_integer_and_column_input():
    f = C.paper_to_floating(Q_HAND, QD_HAND, R=2.0)
    assert f["alpha"].dtype == np.float64 and f["alpha_d"].dtype == np.float64
    f["alpha"] += 0.5
    assert f["alpha"].tolist() == [1.5, 2.5, 3.5, 4.5]
    g = C.paper_to_floating(np.reshape(Q_HAND, (9, 1)), np.reshape(QD_HAND, (1, 9)), R=2.0)
    # E_B(theta = 1, psi = 0) (phi_d, theta_d, psi_d) = (theta_d, phi_d s_th, phi_d c_th + psi_d)
    assert g["B_omega"].shape == (3,)
    assert np.allclose(g["B_omega"], [2.0, math.sin(1.0), math.cos(1.0) + 3.0], atol=1e-15)
    T = C.paper_velocity_jacobian(np.reshape(Q_HAND, (1, 9)))
    assert T[3:6, 0:3] @ [1, 2, 3] == pytest.approx(g["B_omega"], abs=1e-15)


def test_floating_state_holds_float_arrays_of_the_documented_shapes():
    s = C.FloatingState(3, [[1], [2], [3]], [1, 0, 0, 0, 1, 0, 0, 0, 1], [[4, 5, 6]],
                        [[7], [8], [9]], [[1, 2], [3, 4]], [[5, 6, 7, 8]])
    assert type(s.t) is float and s.t == 3.0
    for name, shape, values in (("W_p", (3,), [1, 2, 3]), ("W_v", (3,), [4, 5, 6]),
                                ("B_omega", (3,), [7, 8, 9]), ("alpha", (4,), [1, 2, 3, 4]),
                                ("alpha_d", (4,), [5, 6, 7, 8]),
                                ("W_R_B", (3, 3), np.eye(3).tolist())):
        arr = getattr(s, name)
        assert arr.dtype == np.float64 and arr.shape == shape and arr.tolist() == values, name


def test_point_velocity_by_hand():
    # B_omega x r_B = (1, 2, 3) x (4, 5, 6) = (-3, 6, -3); W_R_B: a quarter turn about z
    W_R_B = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    s = C.FloatingState(0, [0, 0, 1], W_R_B, [0.5, 0.25, 0.125], [1, 2, 3], [0] * 4, [0] * 4)
    assert s.point_velocity([4, 5, 6]).tolist() == [0.5 - 6.0, 0.25 - 3.0, 0.125 - 3.0]
    assert s.W_omega.tolist() == [-2.0, 1.0, 3.0]


def test_floating_state_from_paper_by_hand():
    q = [0.0, PI / 2, 0.0, 1.5, -2.0, 0.1, 0.2, 0.3, 0.4]
    qd = [0.1, 0.2, 0.3, 0.4, 0.5, 1.0, 2.0, 3.0, 4.0]
    s = C.FloatingState.from_paper(q, qd, 2.0)
    assert s.t == 0.0
    assert C.FloatingState.from_paper(q, qd, 2.0, t=4.5).t == 4.5
    assert s.W_p.tolist() == [1.5, -2.0, 2.0]
    assert np.allclose(s.W_R_B, [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-16)
    assert s.W_v.tolist() == [0.4, 0.5, 0.0]
    # E_B(pi/2, 0) = [[1, 0, 0] -> s_psi s_th, c_psi, 0 ...]: (theta_d, phi_d, psi_d)
    assert np.allclose(s.B_omega, [0.2, 0.1, 0.3], atol=1e-16)
    assert s.alpha.tolist() == [0.1, 0.2, 0.3, 0.4] and s.alpha_d.tolist() == [1, 2, 3, 4]


def test_floating_state_to_paper_by_hand_and_its_message():
    W_R_B = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]   # Rz(0) Rx(pi/2) Rz(0)
    s = C.FloatingState(1.25, [1.5, -2.0, 2.0], W_R_B, [0.4, 0.5, 0.7], [0.2, 0.1, 0.3],
                        [0.1, 0.2, 0.3, 0.4], [1, 2, 3, 4])
    q, qd = s.to_paper()
    assert np.allclose(q, [0.0, PI / 2, 0.0, 1.5, -2.0, 0.1, 0.2, 0.3, 0.4], atol=1e-15)
    assert np.allclose(qd, [0.1, 0.2, 0.3, 0.4, 0.5, 1.0, 2.0, 3.0, 4.0], atol=1e-15)
    locked = C.FloatingState(2.5, [0, 0, 1], np.eye(3), [0] * 3, [0] * 3, [0] * 4, [0] * 4)
    with pytest.raises(SingularConfiguration, match=r"^t = 2\.5 s: theta"):
        locked.to_paper()
    with pytest.raises(SingularConfiguration, match=r"^step 3: theta"):
        locked.to_paper(where="step 3")


# -- conventions: so3_exp and angles -----------------------------------------------------------
@pytest.mark.parametrize("w", [(0.3, -0.5, 0.7), (2.0, 1.0, -0.25), (0.0, 0.0, 0.5)])
def test_so3_exp_is_rodrigues(w):
    want = Rotation.from_rotvec(w).as_matrix()
    assert np.max(np.abs(C.so3_exp(w) - want)) < 1e-14
    assert np.max(np.abs(C.so3_exp(np.reshape(w, (3, 1))) - want)) < 1e-14


def test_so3_exp_small_angles_keep_the_second_order_term():
    w = np.array([6e-9, 5e-9, 1e-12])  # |w| < 1e-8: the series; K^2 seen in the (0, 1) entry
    want = Rotation.from_rotvec(w).as_matrix()
    got = C.so3_exp(w)
    assert np.allclose(got, want, rtol=1e-9, atol=1e-30)
    assert got[0, 1] == pytest.approx(-1e-12 + 0.5 * 6e-9 * 5e-9, rel=1e-9)
    assert np.array_equal(C.so3_exp([0, 0, 0]), np.eye(3))


def test_unwrap_and_wrap_by_hand():
    assert C.unwrap_to(0.1 + 4 * PI, 0.0) == pytest.approx(0.1, abs=1e-14)
    assert C.unwrap_to(-0.1 - 6 * PI, 2 * PI) == pytest.approx(2 * PI - 0.1, abs=1e-14)
    assert C.unwrap_to(np.array([3.0, 1.0]), np.array([3.0 - 2 * PI, 1.0 + 4 * PI])) == \
        pytest.approx([3.0 - 2 * PI, 1.0 + 4 * PI], abs=1e-14)
    assert C.wrap_angle(1.5 * PI) == pytest.approx(-0.5 * PI, abs=1e-15)
    assert C.wrap_angle(-2.5 * PI) == pytest.approx(-0.5 * PI, abs=1e-15)
    assert C.wrap_angle(7.0) == pytest.approx(7.0 - 2 * PI, abs=1e-15)


# -- params ------------------------------------------------------------------------------------
def test_load_preset_reads_the_documented_paper_robot():
    p = params._load_preset("paper")
    assert (p.name, p.R, p.M, p.m, p.g) == ("paper", 1.0, 1.0, 0.25, 9.81)
    assert p.r_m == pytest.approx(1 / math.sqrt(3), rel=1e-15)
    assert p.r_p == pytest.approx(math.sqrt(2 / 3), rel=1e-15)


def test_load_preset_refuses_a_file_whose_name_is_not_its_stem(tmp_path, monkeypatch):
    (tmp_path / "foo.toml").write_text('name = "bar"\nR = 1.0\nM = 1.0\nm = 0.1\nr_m = 0.1\n'
                                       'r_p = 0.1\n')
    monkeypatch.setattr(params, "PRESETS_DIR", tmp_path)
    with pytest.raises(ParameterError) as err:
        params._load_preset("foo")
    assert str(err.value) == (f"{tmp_path / 'foo'}.toml: field 'name': 'bar' must be the "
                              f"file's stem 'foo'")


def test_load_params_turns_toml_integers_into_floats(tmp_path):
    f = tmp_path / "r.toml"
    f.write_text('name = "r"\nR = 2\nM = 3\nm = 1\nr_m = 0\nr_p = 1\n')
    p = params.load_params(f)
    assert all(type(getattr(p, k)) is float for k in ("R", "M", "m", "r_m", "r_p"))
    assert (p.R, p.M, p.m, p.r_m, p.r_p) == (2.0, 3.0, 1.0, 0.0, 1.0)


def test_params_toml_comment_lines_and_header():
    p = params.PAPER
    text = params.params_toml(p)
    first = text.splitlines()[0]
    assert first.startswith("# crossval robot parameters (crossval.foundations.params.RobotParams)")
    dotted = first.split("(")[1].split(")")[0]
    module, cls = dotted.rsplit(".", 1)
    assert getattr(__import__(module, fromlist=[cls]), cls) is params.RobotParams
    lines = params.params_toml(p, comment="one  \ntwo\n\nthree").splitlines()
    assert lines[:4] == ["# one", "# two", "#", "# three"]
    assert params.params_toml(p, comment="") == text


def test_bob_exactly_at_the_rounding_slack_of_the_shell_is_accepted():
    p = params.RobotParams("edge", R=1.0, M=1.0, m=0.1, r_m=0.0, r_p=1.0 * (1.0 + 1e-12))
    assert p.r_p == 1.0 + 1e-12
    with pytest.raises(ParameterError, match="would leave the shell"):
        params.RobotParams("out", R=1.0, M=1.0, m=0.1, r_m=0.0, r_p=1.0 + 1e-11)


def test_as_dict_adds_the_static_inertia():
    p = params.RobotParams("s", R=2.0, M=3.0, m=0.1, r_m=0.5, r_p=0.5)
    d = p.as_dict()
    assert d["I_s"] == pytest.approx(0.4 * 3.0 * 4.0, rel=1e-15)
    assert set(d) == {f.name for f in params.dataclasses.fields(p)} | {"I_s"}


def test_bob_positions_take_a_reshaped_alpha():
    alpha = np.array([[0.1, 0.2], [0.3, 0.4]])
    p = params.PAPER
    got = params.bob_positions(p, alpha)
    R = params.motor_rotations()
    for i, a in enumerate(alpha.reshape(4)):
        assert got[i] == pytest.approx(R[i] @ [p.r_p * math.cos(a), p.r_p * math.sin(a), p.r_m],
                                       abs=1e-15)


# -- scenarios ---------------------------------------------------------------------------------
def test_free_scenarios_roll_at_the_documented_rates():
    """Module docstring: paper_free's qd0 is psi_dot = -2 pi, x_dot = 2 pi, the rest 0; free_slow
    the same at pi/2."""
    assert scenarios.SCENARIOS["paper_free"].qd0.tolist() == [0, 0, -2 * PI, 2 * PI, 0, 0, 0, 0, 0]
    assert scenarios.SCENARIOS["free_slow"].qd0.tolist() == [0, 0, -PI / 2, PI / 2, 0, 0, 0, 0, 0]
    assert scenarios._free_velocity(3.0).tolist() == [0, 0, -3.0, 3.0, 0, 0, 0, 0, 0]


def test_get_scenario_message_lists_the_names():
    with pytest.raises(ParameterError) as err:
        scenarios.get_scenario("nope")
    assert str(err.value) == ("scenario: unknown scenario 'nope'; known scenarios: paper_free, "
                              "paper_single, paper_double, free_slow, single_reduced, double_half")


def test_scaled_state_scales_positions_and_rates_only():
    q0 = [0.1, 0.2, 0.3, 1, 2, 0.5, 0.6, 0.7, 0.8]
    qd0 = [1, 2, 3, 4, 5, 6, 7, 8, 9]
    q, qd = scenarios.scaled_state(q0, qd0, 0.5)
    assert q.tolist() == [0.1, 0.2, 0.3, 0.5, 1.0, 0.5, 0.6, 0.7, 0.8]
    assert qd.tolist() == [1, 2, 3, 2.0, 2.5, 6, 7, 8, 9]


def test_resolve_overrides_and_names():
    name, q0, qd0, tau, t_end = scenarios.resolve("paper_single", tau=[1, 2, 3, 4])
    assert name == "paper_single" and tau.tolist() == [1, 2, 3, 4] and t_end == 5.0
    name, q0, qd0, tau, t_end = scenarios.resolve((np.zeros(9), np.zeros(9)), t_end=2)
    assert name == "custom" and tau.tolist() == [0.0] * 4 and t_end == 2.0
    _, _, _, tau, _ = scenarios.resolve((np.zeros(9), np.zeros(9)), t_end=2, tau=[0, 0, 1, 0])
    assert tau.tolist() == [0, 0, 1, 0]

    def f(t, q, qd):
        return np.zeros(4)

    assert scenarios.resolve("paper_free", tau=f)[3] is f


@pytest.mark.parametrize("kwargs, message", [
    ({"initial": 5, "t_end": 1.0},
     "initial: expected a scenario name, a Scenario or a (q0, qd0) pair, got 5"),
    ({"initial": (np.zeros(9), np.zeros(9))}, "t_end: required when initial is a (q0, qd0) pair"),
    ({"initial": (np.zeros(8), np.zeros(9)), "t_end": 1.0}, "q0: expected shape (9,), got shape (8,)"),
    ({"initial": (np.zeros(9), np.zeros(7)), "t_end": 1.0}, "qd0: expected shape (9,), got shape (7,)"),
    ({"initial": "paper_free", "tau": [1, 2]}, "tau: expected shape (4,), got shape (2,)"),
])
def test_resolve_messages_name_the_argument(kwargs, message):
    with pytest.raises(ParameterError) as err:
        scenarios.resolve(**kwargs)
    assert str(err.value) == message


def test_scenario_arrays_are_read_only_floats():
    sc = scenarios.Scenario("s", [0, 1, 0, 0, 0, 0, 0, 0, 0], [0] * 9, [1, 0, 0, 0], 1.0, "d")
    for field in ("q0", "qd0", "tau"):
        arr = getattr(sc, field)
        assert arr.dtype == np.float64 and not arr.flags.writeable
        with pytest.raises(ValueError):
            arr[0] = 2.0
    with pytest.raises(ParameterError, match="t_end: 0.0 must be > 0"):
        scenarios.Scenario("s", [0] * 9, [0] * 9, [0] * 4, 0.0, "d")


# -- sampling ----------------------------------------------------------------------------------
def test_random_configurations_cover_the_documented_ranges():
    draws = sampling.random_configurations(3000, seed=7)
    q = np.array([d[0] for d in draws])
    for k, lo, hi in ((0, -PI, PI), (1, 0.2, PI - 0.2), (2, -PI, PI), (3, -2, 2), (4, -2, 2),
                      (5, -PI, PI), (6, -PI, PI), (7, -PI, PI), (8, -PI, PI)):
        assert lo <= q[:, k].min() < lo + 0.05 * (hi - lo), k
        assert hi - 0.05 * (hi - lo) < q[:, k].max() <= hi, k
    again = sampling.random_configurations(3, seed=7)
    assert all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
               for a, b in zip(draws[:3], again))
    narrow = np.array([d[0][1] for d in sampling.random_configurations(500, seed=1, theta_margin=1.0)])
    assert narrow.min() >= 1.0 and narrow.max() <= PI - 1.0


# -- trajectory --------------------------------------------------------------------------------
def _traj(n=3, **over):
    t = np.arange(n)
    fields = dict(source="s", scenario="c", t=t.tolist(), q=(t[:, None] * np.arange(9)).tolist(),
                  qd=(t[:, None] * np.arange(9) + 1).tolist(), energy=[1] * n, work=[0] * n,
                  constraint_residual=[0] * n, normal_force=[2] * n, height=[1] * n)
    fields.update(over)
    return Trajectory(**fields)


def test_trajectory_takes_lists_of_ints_as_float_arrays():
    tr = _traj()
    for name in ("t", "q", "qd", "energy", "work", "constraint_residual", "normal_force",
                 "height", "tangential_force"):
        assert getattr(tr, name).dtype == np.float64, name
    assert tr.tangential_force.shape == (3, 2) and np.all(np.isnan(tr.tangential_force))
    given = _traj(tangential_force=[[1, 2], [3, 4], [5, 6]])
    assert given.tangential_force.tolist() == [[1, 2], [3, 4], [5, 6]]


@pytest.mark.parametrize("over, message", [
    ({"tangential_force": np.zeros((3, 3))},
     "Trajectory.tangential_force: shape (3, 3), expected (3, 2)"),
    ({"qd": np.zeros((3, 8))}, "Trajectory.qd: shape (3, 8), expected (3, 9)"),
    ({"height": np.zeros(2)}, "Trajectory.height: shape (2,), expected (3,)"),
])
def test_trajectory_shape_messages(over, message):
    with pytest.raises(ValueError) as err:
        _traj(**over)
    assert str(err.value) == message


def test_trajectory_at_interpolates_linearly():
    q, qd = _traj().at(1.25)
    assert q == pytest.approx(1.25 * np.arange(9), abs=1e-15)
    assert qd == pytest.approx(1.25 * np.arange(9) + 1, abs=1e-15)



@pytest.mark.parametrize("normal_force, want", [
    ([1, 2, -1, 3], 20.0),        # the first N < 0
    ([-1, 2, 3, 4], 0.0),         # negative from the first sample (a bilateral model)
    ([0, 0, 1, 0, -1], 30.0),     # N = 0 after contact comes before the negative sample
    ([2, 0, -5, 1], 10.0),
    ([0, 0, -1, 1], 20.0),        # negative without contact before it
    ([0, 1, 2, 3], None),         # zeros before any contact say nothing
    ([0, np.nan, 0, 0], None),    # nothing but zeros and NaN: not reported
    ([1, 2, 3, 4], None),
    ([1, np.nan, 0, 1], 20.0),
    ([-1, 2, 0, 1], 0.0),         # both rules: the earlier one
])
def test_lift_off_by_force_as_documented(normal_force, want):
    from crossval.foundations.trajectory import lift_off_by_force

    t = [0, 10, 20, 30, 40][:len(normal_force)]
    got = lift_off_by_force(t, normal_force)
    assert got == want and (got is None or type(got) is float)
    tr = _traj(n=len(normal_force), normal_force=normal_force,
               t=[0.0, 10.0, 20.0, 30.0, 40.0][:len(normal_force)])
    assert tr.lift_off_time == want


def test_lift_off_by_height_uses_the_strict_relative_bound():
    from crossval.foundations.trajectory import LIFT_OFF_HEIGHT, lift_off_by_height

    R = 2.0
    edge = R * (1.0 + LIFT_OFF_HEIGHT)
    assert LIFT_OFF_HEIGHT == 1e-5
    assert lift_off_by_height([0, 1, 2], [R, edge, edge], R) is None
    got = lift_off_by_height([0, 1, 2], [R, edge, math.nextafter(edge, 3.0)], R)
    assert got == 2.0 and type(got) is float
    assert lift_off_by_height([0, 1], [R - 1e-3, R + 2.1e-5], R) == 1.0


def test_friction_ratio_by_hand():
    tr = _traj(n=4, normal_force=[5, 0, -1, 2], t=[0, 1, 2, 3],
               tangential_force=[[3, 4], [1, 0], [1, 1], [np.nan, 0]])
    ratio = tr.friction_ratio
    assert ratio[0] == 1.0 and ratio[1] == np.inf and ratio[2] == np.inf and np.isnan(ratio[3])

# -- validation --------------------------------------------------------------------------------
def test_vector_messages():
    with pytest.raises(ParameterError) as err:
        validation.vector("abc", 3, "v")
    assert str(err.value) == "v: expected 3 numbers, got 'abc'"
    assert validation.vector([1, 2, 3], 3, "v").dtype == np.float64


@pytest.mark.parametrize("bad", [0, 0.0, -1, math.inf, math.nan, True, "3", None])
def test_positive_time_refuses(bad):
    with pytest.raises(ParameterError) as err:
        validation.positive_time(bad)
    assert str(err.value) == f"t_end: {bad!r} must be a finite number > 0"


def test_gravity_vector():
    assert validation.gravity_vector(None, 9.81).tolist() == [0.0, 0.0, -9.81]
    assert validation.gravity_vector([1, 0, -2], 9.81).tolist() == [1.0, 0.0, -2.0]
    for z, shown in ((0.0, "0.0"), (0.5, "0.5"), (np.float32(0.25), "0.25")):
        with pytest.raises(ParameterError) as err:
            validation.gravity_vector([0.0, 1.0, z], 9.81)
        assert str(err.value) == (f"gravity: gravity[2] = {shown} must be < 0 (the "
                                  f"ground is z = 0 and pushes along +z)")
    with pytest.raises(ParameterError, match=r"^gravity: expected shape \(3,\)"):
        validation.gravity_vector([0.0, -1.0], 9.81)


def test_lock_requested_messages():
    assert validation.lock_requested(False, [1] * 9, [1] * 4) is False
    assert validation.lock_requested(True, [1] * 5 + [0] * 4, [0] * 4) is True
    with pytest.raises(ParameterError) as err:
        validation.lock_requested(1, [0] * 9, [0] * 4)
    assert str(err.value) == "locked: 1 must be True or False"
    with pytest.raises(ParameterError) as err:
        validation.lock_requested(True, [0] * 5 + [1, 0, 0, 0], [0] * 4)
    assert str(err.value) == ("qd0: pendulum rates must be 0 with locked=True, got qd0[5:] = "
                              "[1.0, 0.0, 0.0, 0.0]")
    with pytest.raises(ParameterError) as err:
        validation.lock_requested(True, [0] * 9, [0, 0.5, 0, 0])
    assert str(err.value) == ("tau: motor torques must be zero with locked=True (the lock holds "
                              "the pendulums), got [0.0, 0.5, 0.0, 0.0]")
    with pytest.raises(ParameterError) as err:
        validation.lock_requested(True, [0] * 9, lambda t, q, qd: np.zeros(4))
    assert str(err.value).endswith("got a callable")


# -- jsonio ------------------------------------------------------------------------------------
def test_jsonable_converts_numpy_and_non_finite():
    obj = {1: np.float64(np.inf), "a": [np.int64(3), (np.bool_(True), np.float32(0.5))],
           "b": np.array([[1.5, np.nan]]), "c": -math.inf, "d": "text", "e": None}
    got = jsonio.jsonable(obj)
    assert got == {"1": "inf", "a": [3, [True, 0.5]], "b": [[1.5, "nan"]], "c": "-inf",
                   "d": "text", "e": None}
    assert type(got["a"][0]) is int and type(got["a"][1][0]) is bool
    assert type(got["a"][1][1]) is float


def test_dumps_passes_options_and_never_writes_non_json_numbers():
    assert jsonio.dumps({"b": np.int64(1), "a": np.inf}, sort_keys=True) == '{"a": "inf", "b": 1}'
    assert json.loads(jsonio.dumps([np.nan])) == ["nan"]
    with pytest.raises(ValueError):
        jsonio.dumps({"x": object()}, default=lambda o: math.inf)


def test_number_reads_back_what_dumps_wrote():
    assert jsonio.number("inf") == math.inf and jsonio.number("-inf") == -math.inf
    assert math.isnan(jsonio.number("nan"))
    assert jsonio.number(2) == 2.0 and jsonio.number("1.5") == 1.5


# -- progress and interrupt --------------------------------------------------------------------
class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_plain_lines():
    out = io.StringIO()
    bar = ProgressBar(out)
    bar("step", 7, 14)
    bar("one", 1, 1)
    bar("none", 0, 0)
    bar.close()
    assert out.getvalue().splitlines() == [
        "[" + "#" * 14 + "." * 14 + "] 7/14 step",
        "[" + "#" * 28 + "] 1/1 one",
        "[" + "." * 28 + "] 0/0 none"]
    assert out.getvalue().endswith("none\n")


def test_progress_bar_on_a_terminal_rewrites_one_78_column_line():
    out = _Tty()
    bar = ProgressBar(out, width=10)
    bar("a", 1, 2)
    assert out.getvalue() == "\r" + ("[#####.....] 1/2 a").ljust(78)
    bar("x" * 100, 2, 2)
    assert out.getvalue().split("\r")[2] == ("[##########] 2/2 " + "x" * 100)[:78]
    bar.close()
    assert out.getvalue().endswith("\n") and out.getvalue().count("\n") == 1
    assert ProgressBar(_Tty()).width == 28


def test_progress_bar_without_isatty_is_plain():
    class Sink:
        def __init__(self):
            self.text = ""

        def write(self, s):
            self.text += s

        def flush(self):
            pass

    s = Sink()
    ProgressBar(s)("z", 0, 3)
    assert s.text == "[" + "." * 28 + "] 0/3 z\n"


def test_quiet_unraisable_passes_other_reports_on():
    seen = []
    hook = interrupt._quiet_unraisable(seen.append)
    ki = types.SimpleNamespace(exc_type=KeyboardInterrupt)
    other = types.SimpleNamespace(exc_type=ValueError)
    bare = types.SimpleNamespace(exc_type=None)
    for u in (ki, other, bare):
        hook(u)
    assert seen == [other, bare]


def test_a_sigint_inside_deferred_is_recorded_and_raised_at_the_block_end(monkeypatch):
    """deferred()'s docstring: under latched(), a SIGINT inside the block is recorded, not
    raised, and raised at its end (and pending() says so after)."""
    monkeypatch.setattr(interrupt, "_pending", False)  # reset after: check() would raise later
    ran = []
    with interrupt.latched():
        with pytest.raises(KeyboardInterrupt):
            with interrupt.deferred():
                signal.raise_signal(signal.SIGINT)  # the handler runs before the next line
                ran.append("after the signal")
        assert interrupt.pending() is True
    assert ran == ["after the signal"]


# -- double precision whatever the input's dtype ------------------------------------------------
def test_float32_input_is_computed_in_double():
    """The functions convert their input to float64 first: a float32 array (a recording kept
    in single precision) gives the double-precision closed form of the same values, not a
    float32 result (errors ~1e-8)."""
    h = math.sqrt(0.5)  # a quarter turn about z: q = (cos 45 deg, 0, 0, sin 45 deg)
    quarter_z = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=np.float32)
    assert np.max(np.abs(C.matrix_to_quat_wxyz(quarter_z) - [h, 0, 0, h])) < 1e-15
    assert C.wrap_angle(np.float32(7.0)) == pytest.approx(7.0 - 2 * PI, abs=1e-15)
    assert C.wrap_angle(np.array([7.0, -4.0], dtype=np.float32)) == \
        pytest.approx([7.0 - 2 * PI, 2 * PI - 4.0], abs=1e-15)
    alpha = np.array([0.1, 0.2, 0.3, 0.4], dtype=np.float32)
    p = params.PAPER
    got = params.bob_positions(p, alpha)
    R = params.motor_rotations()
    for i, a in enumerate(float(v) for v in alpha):
        assert got[i] == pytest.approx(R[i] @ [p.r_p * math.cos(a), p.r_p * math.sin(a), p.r_m],
                                       abs=1e-15)


def test_a_float32_rotation_vector_and_body_rate_are_computed_in_double():
    """As above for so3_exp (Rodrigues' formula against scipy's rotation vector) and
    body_omega_to_euler_rates (its docstring's E_B^-1): float32 arithmetic would be off by
    ~1e-10 and ~1e-8."""
    w = np.array([0.1, 0.2, 0.3], dtype=np.float32)
    w64 = w.astype(float)  # the same values (float32 -> float64 is exact)
    assert np.max(np.abs(C.so3_exp(w) - Rotation.from_rotvec(w64).as_matrix())) < 1e-15
    th, ps = 1.0, 0.5  # E_B^-1 of body_omega_to_euler_rates' docstring, written out
    E_inv = np.array([[math.sin(ps) / math.sin(th), math.cos(ps) / math.sin(th), 0.0],
                      [math.cos(ps), -math.sin(ps), 0.0],
                      [-math.sin(ps) / math.tan(th), -math.cos(ps) / math.tan(th), 1.0]])
    assert np.max(np.abs(C.body_omega_to_euler_rates(th, ps, w) - E_inv @ w64)) < 1e-15


def test_integer_and_float32_inputs_become_float_arrays():
    q, qd = scenarios.scaled_state([0, 0, 0, 1, 2, 0, 0, 0, 0], [0, 0, 0, 3, 4, 0, 0, 0, 0], 0.5)
    assert q.tolist() == [0, 0, 0, 0.5, 1.0, 0, 0, 0, 0] and q.dtype == np.float64
    assert qd.tolist() == [0, 0, 0, 1.5, 2.0, 0, 0, 0, 0] and qd.dtype == np.float64
    for given in ([[1, 2], [3, 4], [5, 6]], np.array([[1, 2], [3, 4], [5, 6]], dtype=np.float32)):
        tr = _traj(tangential_force=given)
        assert tr.tangential_force.dtype == np.float64
        assert tr.tangential_force.tolist() == [[1, 2], [3, 4], [5, 6]]


def test_matrix_to_quat_takes_the_x_branch_only_when_r00_is_the_largest():
    """Shepperd's method divides by the largest of 4w^2, 4x^2, 4y^2, 4z^2. Here z^2 is the
    largest and x^2 = 1e-14 only just exceeds y^2 = 0 (R00 > R11 but R00 < R22): dividing by
    the x term would lose ~1e-10 to rounding."""
    q = np.array([0.4, 1e-7, 0.0, math.sqrt(1 - 0.16 - 1e-14)])
    R = _quat_matrix(q)
    assert R[0, 0] > R[1, 1] and R[0, 0] < R[2, 2]
    assert np.max(np.abs(C.matrix_to_quat_wxyz(R) - q)) < 1e-14


def test_a_callable_torque_is_refused_even_when_numpy_reads_it_as_zeros():
    """lock_requested's docstring: a callable tau is refused. A zero polynomial is callable and
    np.asarray reads it as [0.]."""
    tau = np.poly1d([0.0])
    assert np.asarray(tau).tolist() == [0.0]
    with pytest.raises(ParameterError) as err:
        validation.lock_requested(True, [0] * 9, tau)
    assert str(err.value).endswith("got a callable")


def test_a_utf8_parameter_file_loads_under_a_non_utf8_locale(tmp_path):
    """load_params reads its file as UTF-8 (TOML's encoding), not in the locale's encoding: a
    comment with non-ASCII text loads under the C locale (ASCII), as on a machine whose locale
    is not UTF-8."""
    f = tmp_path / "r.toml"
    f.write_text(params.params_toml(params.PAPER, comment="Kugel für Tests: ρ = 1 (ä, µ)"),
                 encoding="utf-8")
    before = locale.setlocale(locale.LC_CTYPE)
    try:
        locale.setlocale(locale.LC_CTYPE, "C")
        got = params.load_params(f)
    finally:
        locale.setlocale(locale.LC_CTYPE, before)
    assert got == params.PAPER


# -- provenance --------------------------------------------------------------------------------
def _git_in(repo, *args):
    subprocess.run(["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t",
                    "-c", "commit.gpgsign=false", *args], check=True, capture_output=True)


def _head_from_files(repo) -> str:
    """HEAD's commit read from the repository's files (.git/HEAD names the branch's ref file),
    not through git."""
    head = (repo / ".git" / "HEAD").read_text().strip()
    assert head.startswith("ref: ")
    return (repo / ".git" / head[len("ref: "):]).read_text().strip()


def test_git_commit_of_a_repository_and_its_changes(tmp_path):
    """git_commit's docstring: the 40-hex commit of the checkout at root, " + uncommitted
    changes" when a tracked file differs from it (an untracked file is no change)."""
    repo = tmp_path / "repo"
    repo.mkdir()
    _git_in(repo, "init", "-q")
    (repo / "f.txt").write_text("one\n")
    _git_in(repo, "add", "f.txt")
    _git_in(repo, "commit", "-q", "-m", "one")
    head = _head_from_files(repo)
    assert len(head) == 40 and set(head) <= set("0123456789abcdef")
    assert provenance.git_commit(repo) == head
    assert provenance.git_commit(str(repo)) == head
    (repo / "new.txt").write_text("untracked\n")
    assert provenance.git_commit(repo) == head
    (repo / "f.txt").write_text("two\n")
    assert provenance.git_commit(repo) == head + " + uncommitted changes"


def test_git_commit_when_git_cannot_tell(tmp_path):
    """NOT_A_CHECKOUT without .git, with a .git that is no repository, and in a repository
    without a commit (where `git rev-parse HEAD` fails but still prints "HEAD")."""
    assert provenance.git_commit(tmp_path) == provenance.NOT_A_CHECKOUT
    fake = tmp_path / "fake"
    (fake / ".git").mkdir(parents=True)
    assert provenance.git_commit(fake) == provenance.NOT_A_CHECKOUT
    empty = tmp_path / "empty"
    empty.mkdir()
    _git_in(empty, "init", "-q")
    assert provenance.git_commit(empty) == provenance.NOT_A_CHECKOUT


def test_git_commit_does_not_wait_for_a_git_that_hangs(tmp_path, monkeypatch):
    """A git that never answers: git_commit gives up (subprocess's timeout, then
    TimeoutExpired) and says it cannot tell. The stand-in for subprocess.run raises what the
    real one raises once a timeout runs out; without a timeout the real one would wait
    forever."""
    calls = []

    def hung_git(args, **kw):
        calls.append(kw.get("timeout"))
        if kw.get("timeout") is None:
            raise AssertionError("git started without a timeout would hang crossval")
        raise subprocess.TimeoutExpired(args, kw["timeout"])

    (tmp_path / ".git").mkdir()
    monkeypatch.setattr(provenance.subprocess, "run", hung_git)
    assert provenance.git_commit(tmp_path) == provenance.NOT_A_CHECKOUT
    assert len(calls) == 1 and 0 < calls[0] < math.inf


def _check_raises_nothing():
    """interrupt.check() where no SIGINT is pending: a KeyboardInterrupt from it is this test's
    failure (pytest would take it for the user's Ctrl-C and stop the whole session)."""
    try:
        interrupt.check()
    except KeyboardInterrupt:
        pytest.fail("interrupt.check() raised KeyboardInterrupt without a pending SIGINT")


def test_check_in_a_block_without_a_sigint_raises_nothing(monkeypatch):
    monkeypatch.setattr(interrupt, "_pending", False)
    with interrupt.latched():
        _check_raises_nothing()
    _check_raises_nothing()


def test_an_interrupt_latched_by_an_earlier_block_does_not_stop_later_work(monkeypatch):
    """check() raises only inside a latched() block: after a block that latched a SIGINT,
    pending() still says so (its caller reports it), but progress in later work of the same
    process (a second command run in-process, the next test) goes on."""
    monkeypatch.setattr(interrupt, "_pending", False)
    with interrupt.latched():
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
        with pytest.raises(KeyboardInterrupt):
            interrupt.check()  # inside the block: raised at the safe point
    assert interrupt.pending() is True
    _check_raises_nothing()  # outside any block
    with interrupt.latched():  # a new block starts clean
        assert interrupt.pending() is False
        _check_raises_nothing()
