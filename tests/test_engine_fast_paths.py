"""The contact engines' held-torque fast paths, each against the step-by-step loop it replaces,
bit for bit.

* MuJoCo: ``mj_step(m, d, n)`` with ``ctrl`` set once per sample (constant torques) against a
  torque callable returning the same constant, which steps one ``mj_step`` at a time;
* PyBullet: Bullet's own sub-steps (``held_steps``: ``numSubSteps`` in exact chunks) against
  ``setJointMotorControlArray`` + ``stepSimulation`` per step, free, locked, with chunk counts
  that need splitting, and in the closed loop's plant;
* ``substeps_exact``: the double arithmetic of Bullet's step clock, emulated here step by step.
"""

from __future__ import annotations

import numpy as np
import pytest

from crossval.closedloop.scenarios import SCENARIOS, initial_state
from crossval.engines import get_engine
from crossval.foundations.params import PAPER

# Each side of a comparison gets its own freshly loaded adapter: PyBullet's contact warm start
# survives resets, so two runs on one client differ at 1e-8 whatever steps them.

Q0 = np.array([0.3, 1.2, -0.4, 0.0, 0.0, 0.5, -0.2, 0.9, 0.1])
QD0 = np.array([0.2, -0.1, 0.3, 0.0, 0.0, 0.4, -0.3, 0.0, 0.2])
TAU = np.array([0.3, -0.2, 0.1, 0.05])


def _same(a, b) -> None:
    for name in ("q", "qd", "energy", "normal_force", "height", "constraint_residual"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(x, y, equal_nan=True), name


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_constant_torque_fast_path_equals_the_per_step_loop(engine):
    # 7 samples over 0.3 s: 500 steps per sample; 13 samples: 250
    for n in (7, 13):
        fast = get_engine(engine).simulate((Q0, QD0), 0.3, tau=TAU, n_samples=n)
        slow = get_engine(engine).simulate((Q0, QD0), 0.3, tau=lambda t, q, qd: TAU, n_samples=n)
        _same(fast, slow)


def test_bullet_step_clock_emulated():
    """Bullet's clock as PyBullet drives it: D = k h, fixed = D / k; clock += D;
    n = int(clock / fixed); clock -= n fixed. substeps_exact(h, k) is True exactly when that
    takes k steps of h and returns the clock to 0."""
    from crossval.engines.pybullet_ import substeps_exact

    for h in (1e-4, 5e-5, 2.5e-4, 1e-3):
        seen = {True: 0, False: 0}
        for k in range(1, 400):
            D = k * h
            fixed = D / k
            clock = 0.0 + D
            n = int(clock / fixed) if clock >= fixed else 0
            clock -= n * fixed
            exact = fixed == h and n == k and clock == 0.0
            assert substeps_exact(h, k) == exact, (h, k)
            seen[exact] += 1
        if h in (1e-4, 5e-5):  # the default step and half of it
            assert seen[False] > 0  # the predicate is not vacuous at these steps
        assert seen[True] > 300


def test_exact_chunks_cover_every_count():
    from crossval.engines.pybullet_ import _exact_chunks, substeps_exact

    for n in range(1, 600):
        chunks = _exact_chunks(1e-4, n)
        assert sum(chunks) == n and len(chunks) <= 2
        assert all(substeps_exact(1e-4, k) for k in chunks)


def _per_step(eng, n, forces):
    import pybullet

    for _ in range(n):
        if forces is not None:
            pybullet.setJointMotorControlArray(eng.floating_body, eng._pend, pybullet.TORQUE_CONTROL,
                                               forces=forces, physicsClientId=eng.cid)
        pybullet.stepSimulation(physicsClientId=eng.cid)


@pytest.mark.parametrize("n", [1, 13, 50, 95, 5])
def test_held_steps_equal_per_step_calls(n):
    import pybullet

    from crossval.engines.pybullet_ import held_steps

    states = []
    for held in (False, True):
        eng = get_engine("pybullet")
        pybullet.setTimeStep(1e-4, physicsClientId=eng.cid)

        def step(eng=eng, held=held):
            if held:
                held_steps(eng.cid, eng.floating_body, eng._pend, TAU.tolist(), 1e-4, n)
            else:
                _per_step(eng, n, TAU.tolist())
        eng.set_state(Q0, QD0)
        for _ in range(6):  # six calls: the clock must come back to 0 after each
            step()
        states.append(np.concatenate([np.ravel(x) for x in eng.floating_state()]))
    assert np.array_equal(states[0], states[1])
    params = pybullet.getPhysicsEngineParameters(physicsClientId=eng.cid)
    assert params["numSubSteps"] == 0 and params["fixedTimeStep"] == 1e-4  # the client restored


def test_locked_run_fast_path_equals_per_step():
    """A locked run (POSITION_CONTROL motors, no torque command): simulate, which steps through
    Bullet's sub-steps, against the same motors stepped one call per step."""
    import pybullet

    import crossval.engines.pybullet_ as pb

    qd0 = np.r_[QD0[:5], 0.0, 0.0, 0.0, 0.0]
    locked = get_engine("pybullet").simulate((Q0, qd0), 0.2, n_samples=5, locked=True)
    eng = get_engine("pybullet")
    eng.set_state(Q0, qd0)
    pybullet.setTimeStep(1e-4, physicsClientId=eng.cid)
    pybullet.setJointMotorControlArray(
        eng.floating_body, eng._pend, pybullet.POSITION_CONTROL, targetPositions=Q0[5:].tolist(),
        targetVelocities=[0.0] * 4, forces=[pb.LOCK_MAX_TORQUE] * 4,
        positionGains=[pb.LOCK_POSITION_GAIN] * 4, velocityGains=[pb.LOCK_VELOCITY_GAIN] * 4,
        physicsClientId=eng.cid)
    for k in range(1, 5):
        _per_step(eng, 500, None)
        W_p, W_R_B, W_v, W_w, alpha, alpha_d = eng.floating_state()
        assert np.array_equal(locked.q[k, 3:5], W_p[:2]), k
        assert np.array_equal(locked.q[k, 5:], alpha) and np.array_equal(locked.qd[k, 5:], alpha_d)


def test_pybullet_plant_fast_path_equals_per_step():
    """The closed loop's plant: an advance of 95 and of 5 steps through Bullet's sub-steps
    against the same steps one call each."""
    q0, qd0, _ = initial_state(SCENARIOS["line"], PAPER)
    plant = get_engine("pybullet").closed_loop_plant(q0, qd0)
    for _ in range(3):
        plant.advance(TAU, 95 * 1e-4)
        plant.advance(-TAU, 5 * 1e-4)
    fast = plant.state()
    import pybullet

    from crossval.engines.pybullet_ import DEFAULT_SOLVER_ITERATIONS

    eng = get_engine("pybullet")
    pybullet.setTimeStep(1e-4, physicsClientId=eng.cid)
    pybullet.setPhysicsEngineParameter(numSolverIterations=DEFAULT_SOLVER_ITERATIONS,
                                       physicsClientId=eng.cid)
    eng.set_state(q0, qd0)
    for _ in range(3):
        _per_step(eng, 95, TAU.tolist())
        _per_step(eng, 5, (-TAU).tolist())
    W_p, W_R_B, W_v, W_w, alpha, alpha_d = eng.floating_state()
    assert np.array_equal(fast.W_p, W_p) and np.array_equal(fast.W_R_B, W_R_B)
    assert np.array_equal(fast.alpha, alpha) and np.array_equal(fast.alpha_d, alpha_d)
