"""Engine adapters agree with each other on M(q), bias and gravity in paper coordinates, and the
velocity maps between the engines' free-body conventions are right."""

import numpy as np
import pytest

from crossval.checks.metrics import relative_error
from crossval.checks.tolerances import bound
from crossval.foundations.conventions import euler_zxz_to_matrix, paper_velocity_jacobian
from tests.conftest import engine_for, random_paper_q

N_CONFIGS = 200


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize("other", ["mujoco", "pybullet"])
def test_mass_bias_gravity_agree_with_pinocchio(other, preset, rng):
    """Errors as the suite defines them (metrics.relative_error), Pinocchio as the reference."""
    ref, eng = engine_for("pinocchio", preset), engine_for(other, preset)
    for k in range(N_CONFIGS):
        q, qd = random_paper_q(rng), rng.normal(size=9)
        g_ref = ref.gravity(q)
        for kind, got, want in (("mass_matrix", eng.mass_matrix(q), ref.mass_matrix(q)),
                                ("bias", eng.bias(q, qd), ref.bias(q, qd)),
                                ("gravity", eng.gravity(q), g_ref)):
            err = relative_error(kind, got, want, g_ref, ref.params)
            assert err <= bound(kind, other), \
                f"{kind} mismatch ({other}, {preset}, config {k}): {err:.1e}"


def test_mass_matrix_symmetric_positive_definite(engine_name, rng):
    eng = engine_for(engine_name)
    for _ in range(50):
        M = eng.mass_matrix(random_paper_q(rng))
        assert np.max(np.abs(M - M.T)) <= 1e-15 * np.max(np.abs(M))
        assert np.linalg.eigvalsh(M).min() > 0


def test_free_body_conventions_pinocchio_vs_mujoco(rng):
    """Pinocchio v = [B_v, B_omega, a_d], MuJoCo qvel = [W_v, B_omega, a_d]:
    v_pin = S nu with S = blkdiag(W_R_B^T, I3, I4), so M_mj = S^T M_pin S."""
    pin_e, mj_e = engine_for("pinocchio"), engine_for("mujoco")
    for _ in range(50):
        q = random_paper_q(rng)
        S = np.eye(10)
        S[:3, :3] = euler_zxz_to_matrix(*q[:3]).T
        M_mj = mj_e.floating_mass_matrix(q)
        assert _rel(S.T @ pin_e.floating_mass_matrix(q) @ S, M_mj) <= bound("mass_matrix")
        # and through T both reach the paper-coordinate model's M directly
        T = paper_velocity_jacobian(q)
        assert _rel(T.T @ M_mj @ T, pin_e.mass_matrix(q)) <= bound("mass_matrix")


def test_pybullet_floating_block_order(rng):
    """PyBullet floating M is [base angular, base linear, joints] (base frame): swap the blocks
    and it equals Pinocchio's [linear, angular, joints] at the same (identity) base pose."""
    pin_e, pb_e = engine_for("pinocchio"), engine_for("pybullet")
    for _ in range(20):
        alpha = rng.uniform(-np.pi, np.pi, 4)
        pb_e.facts(alpha)  # puts the floating base at the origin, identity orientation
        M_pb = pb_e.floating_mass_matrix_raw(alpha)
        perm = [3, 4, 5, 0, 1, 2, 6, 7, 8, 9]
        q = np.concatenate([[0.0, np.pi / 2, 0.0], [0.0, 0.0], alpha])  # any pose: compare in B
        M_pin = pin_e.floating_mass_matrix(q)  # body-frame velocities: pose-independent blocks
        assert _rel(M_pb[np.ix_(perm, perm)], M_pin) <= bound("mass_matrix")


def test_shell_pose_matches_euler(engine_name, rng):
    eng = engine_for(engine_name)
    for _ in range(50):
        q = random_paper_q(rng)
        W_p, W_R_B = eng.shell_pose(q)
        assert np.max(np.abs(W_R_B - euler_zxz_to_matrix(*q[:3]))) <= bound("conventions_roundtrip")
        assert np.max(np.abs(W_p[:2] - q[3:5])) <= bound("conventions_roundtrip")


def test_loading_the_engines_prints_nothing():
    """Engine banners (PyBullet's "build time" line, Drake's world-link warning) are silenced:
    a fresh process that loads every engine prints nothing on stdout or stderr."""
    import subprocess
    import sys

    code = ("from crossval.engines import engine_names, get_engine\n"
            "for n in engine_names():\n    get_engine(n).close()\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout == "" and out.stderr == "", (out.stdout, out.stderr)
