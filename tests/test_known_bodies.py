"""The locked robot's rigid-body shapes for the known-answer cases (crossval.known.bodies):
no engine involved, exact arithmetic, bounds near rounding."""

import math

import numpy as np
import pytest

from crossval import lagrangian
from crossval.engines.base import expected_facts
from crossval.errors import ParameterError
from crossval.foundations.conventions import euler_rates_to_world_omega_matrix, euler_zxz_to_matrix
from crossval.foundations.params import PAPER, PROTOTYPE, STATIC_INERTIA_MODELS, load_params
from crossval.known import bodies

THIRD = load_params("tests/data/third_robot.toml")
ROBOTS = [PAPER, PROTOTYPE, THIRD]
IDS = [p.name for p in ROBOTS]


def test_textbook_inertia_factors_match_the_parameters_today():
    # the known-answer module keeps its own textbook k on purpose; today they agree
    assert bodies.TEXTBOOK_K == STATIC_INERTIA_MODELS
    assert bodies.TEXTBOOK_K["solid_sphere"] == 0.4 and bodies.TEXTBOOK_K["thin_shell"] == 2.0 / 3.0


@pytest.mark.parametrize("params", ROBOTS, ids=IDS)
def test_rigid_body_agrees_with_the_model_pipeline_facts(params):
    alpha = np.array([0.3, -1.2, 2.0, 0.7])
    b = bodies.rigid_body(params, alpha)
    f = expected_facts(params, alpha)
    assert b.mass == f.total_mass
    assert np.max(np.abs(b.com - f.com)) <= 1e-15 * params.R
    assert np.max(np.abs(b.inertia_centre - f.inertia)) <= 1e-15 * b.mass * params.R**2
    # parallel-axis: I_G = I_C - M (|c|^2 1 - c c^T) is smaller along every axis off c
    c = b.com
    assert np.allclose(b.inertia_centre - b.inertia_com,
                       b.mass * (c @ c * np.eye(3) - np.outer(c, c)), rtol=0, atol=1e-15)


@pytest.mark.parametrize("params", ROBOTS, ids=IDS)
def test_isotropic_centred_body(params):
    b = bodies.isotropic_centred(params)
    scale = b.mass * params.R**2
    assert np.max(np.abs(b.com)) <= 1e-13 * params.R
    eig = np.linalg.eigvalsh(b.inertia_centre)
    assert (eig[-1] - eig[0]) <= 1e-13 * scale
    assert np.max(np.abs(b.inertia_centre - np.diag(np.diag(b.inertia_centre)))) <= 1e-13 * scale


def test_offset_principal_body_paper_closed_form():
    # every bob rod at 90 - 35.26 deg to n: |n - (n.a_i) a_i| = sqrt(2/3), so the centre of mass is
    # at d = 4 m r_p sqrt(2/3) / (M + 4 m) = 1/3 R on the paper robot (r_p = sqrt(2/3) R)
    b, n = bodies.offset_principal(PAPER)
    assert abs(b.offset - 4 * 0.25 * PAPER.r_p * math.sqrt(2 / 3) / 2.0) <= 1e-15
    assert abs(b.offset - 1 / 3) <= 1e-15
    assert np.max(np.abs(b.com / b.offset - n)) <= 1e-15


@pytest.mark.parametrize("params", ROBOTS, ids=IDS)
def test_offset_principal_axis_is_principal(params):
    b, n = bodies.offset_principal(params)
    In = b.inertia_com @ n
    assert np.linalg.norm(In - (n @ In) * n) <= 1e-14 * b.mass * params.R**2
    # the bob rods are orthogonal to their motor axes and point as far toward n as they can
    assert b.offset > 0.15 * params.R


@pytest.mark.parametrize("params", ROBOTS, ids=IDS)
def test_routh_body_is_axisymmetric_about_its_offset(params):
    b = bodies.routh_body(params)
    scale = b.mass * params.R**2
    e3 = b.com / b.offset
    assert b.offset > 0.02 * params.R
    Ie = b.inertia_com @ e3
    assert np.linalg.norm(Ie - (e3 @ Ie) * e3) <= 1e-13 * scale
    eig = np.sort(np.linalg.eigvalsh(b.inertia_com))
    I3 = e3 @ Ie
    across = [x for x in eig if abs(x - I3) > 1e-9 * scale] or eig[:2]
    assert len(across) == 2 and abs(across[0] - across[1]) <= 1e-13 * scale


def test_search_without_a_solution_is_a_parameter_error():
    with pytest.raises(ParameterError, match="robot 'paper': no pendulum angles give nothing"):
        bodies._search(lambda a: np.ones(2), PAPER, "nothing")


@pytest.mark.parametrize("seed", range(5))
def test_pose_puts_down_down_and_forward_forward(seed):
    rng = np.random.default_rng(seed)
    down, fwd = rng.normal(size=3), rng.normal(size=3)
    q = bodies.pose(down, fwd, np.zeros(4))
    W_R_B = euler_zxz_to_matrix(*q[:3])
    d = down / np.linalg.norm(down)
    f = fwd - (fwd @ d) * d
    f /= np.linalg.norm(f)
    assert np.max(np.abs(W_R_B @ d - [0, 0, -1])) <= 1e-14
    assert np.max(np.abs(W_R_B @ f - [1, 0, 0])) <= 1e-14
    assert abs(np.linalg.det(W_R_B) - 1) <= 1e-14
    assert np.all(q[3:] == 0)


@pytest.mark.parametrize("seed", range(5))
def test_rolling_rates_roll_and_reproduce_the_angular_velocity(seed):
    rng = np.random.default_rng(seed)
    q = np.concatenate([[0.4, 1.1, -0.3], [0.0, 0.0], rng.uniform(-3, 3, 4)])
    W_omega = rng.normal(size=3)
    qd = bodies.rolling_rates(q, W_omega, PAPER.R)
    A = lagrangian.constraint_matrix(q, PAPER)
    assert np.max(np.abs(A @ qd)) <= 1e-14
    assert np.max(np.abs(euler_rates_to_world_omega_matrix(q[0], q[1]) @ qd[:3] - W_omega)) <= 1e-14
    assert np.all(qd[5:] == 0)


@pytest.mark.parametrize("params", ROBOTS, ids=IDS)
def test_bob_directions_to_angles_roundtrip(params):
    alpha = np.array([0.5, -2.5, 1.5, 3.0])
    b = bodies.rigid_body(params, alpha)
    from crossval.foundations.params import bob_positions, motor_positions

    v = (bob_positions(params, alpha) - motor_positions(params)) / params.r_p
    assert np.max(np.abs(bodies.angles_for_directions(v) - alpha)) <= 4e-15
    assert np.array_equal(b.alpha, alpha)


# -- the searches themselves (the shapes are cached per robot: an earlier call may have filled the
# cache, so these call the uncached functions) ------------------------------------------------------
@pytest.mark.parametrize("params", ROBOTS, ids=IDS)
def test_centred_isotropic_search_is_deterministic_and_wrapped(params):
    """Fixed seeds: two searches find the same angles to the last bit, wrapped to [-pi, pi); the
    body at those angles, by the model pipeline's own facts, is centred and isotropic."""
    first, again = (bodies.isotropic_centred.__wrapped__(params) for _ in range(2))
    assert np.array_equal(first.alpha, again.alpha)
    assert np.all((first.alpha >= -math.pi) & (first.alpha < math.pi)), first.alpha
    f = expected_facts(params, first.alpha)
    scale = f.total_mass * params.R**2
    assert np.max(np.abs(f.com)) <= 1e-13 * params.R
    assert np.max(np.abs(f.inertia - np.trace(f.inertia) / 3 * np.eye(3))) <= 1e-13 * scale


def test_routh_search_afresh():
    """The Routh search run anew on the paper robot: angles wrapped to [-pi, pi), and by the
    model pipeline's facts (I_G by the parallel-axis rule written out here) the centre of mass
    sits on a principal axis e_3 of I_G with the two moments across it equal."""
    b = bodies.routh_body.__wrapped__(PAPER)
    assert np.all((b.alpha >= -math.pi) & (b.alpha < math.pi)), b.alpha
    f = expected_facts(PAPER, b.alpha)
    c, Mt = np.asarray(f.com), f.total_mass
    I_G = f.inertia - Mt * (c @ c * np.eye(3) - np.outer(c, c))
    d = float(np.linalg.norm(c))
    e3 = c / d
    assert d > 0.02 * PAPER.R
    assert np.linalg.norm(I_G @ e3 - (e3 @ I_G @ e3) * e3) <= 1e-13 * Mt * PAPER.R**2
    f1 = np.cross(e3, [1.0, 0.0, 0.0])
    f1 /= np.linalg.norm(f1)
    f2 = np.cross(e3, f1)
    assert abs(f1 @ I_G @ f1 - f2 @ I_G @ f2) <= 1e-13 * Mt * PAPER.R**2
    assert abs(f1 @ I_G @ f2) <= 1e-13 * Mt * PAPER.R**2


def test_search_stops_at_the_solutions_wanted():
    """Every seed solves sin(a_1) = 0: the search returns ``wanted`` solutions, one unless told."""
    def residual(a):
        return np.array([math.sin(a[0])])

    assert len(bodies._search(residual, PAPER, "sin(a_1) = 0")) == 1
    assert len(bodies._search(residual, PAPER, "sin(a_1) = 0", wanted=3)) == 3


def test_rigid_body_keeps_four_float_angles():
    """``alpha`` (4,) float whatever the caller passes (integers, a column)."""
    b = bodies.rigid_body(PAPER, [0, 1, 2, 3])
    assert b.alpha.dtype == np.float64 and b.alpha.shape == (4,)
    assert bodies.rigid_body(PAPER, np.zeros((4, 1))).alpha.shape == (4,)


def test_pose_at_gimbal_lock_names_where():
    """``down`` along a body axis the z-x-z angles cannot represent (body z straight down): the
    error names the pose it was making, and nothing when not told."""
    from crossval.errors import SingularConfiguration

    with pytest.raises(SingularConfiguration, match=r"^theta = "):
        bodies.pose([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], np.zeros(4))
    with pytest.raises(SingularConfiguration, match=r"^the start: theta = "):
        bodies.pose([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], np.zeros(4), where="the start")
