"""Mutation tests: does the suite catch real bugs?

Each mutation plants one plausible mistake (in a model file, in an adapter's conventions, or in
the rolling constraint) and runs the cross-validation checks of :mod:`crossval.checks.compare` that
could see it. A mutation is *caught* when at least one check fails; the failing checks' messages
name the quantity. The mutation score is caught / planted.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from crossval.checks import compare
from crossval import models
from crossval.foundations import params as params_module
from crossval.foundations.conventions import paper_to_floating, wxyz_to_xyzw
from crossval.engines.mujoco_ import MujocoEngine
from crossval.engines.pinocchio_ import PinocchioEngine
from crossval.foundations.params import PAPER, RobotParams


@dataclass
class MutationResult:
    name: str
    description: str
    caught: bool
    failing: list[str] = field(default_factory=list)  #: messages of the checks that failed
    checks_run: int = 0


# -- planted mistakes --------------------------------------------------------------------------
def _swap_3_4(text: str) -> str:
    for a, b in (("pendulum_3", "pendulum_X"), ("pendulum_4", "pendulum_3"), ("pendulum_X", "pendulum_4"),
                 ("bob_3", "bob_X"), ("bob_4", "bob_3"), ("bob_X", "bob_4")):
        text = text.replace(f'"{a}"', f'"{b}"')
    return text


@contextlib.contextmanager
def _tetrahedral_angle(value: float):
    saved = params_module.TETRAHEDRAL_ANGLE
    params_module.TETRAHEDRAL_ANGLE = value
    models.TETRAHEDRAL_ANGLE = value
    try:
        yield
    finally:
        params_module.TETRAHEDRAL_ANGLE = saved
        models.TETRAHEDRAL_ANGLE = saved


def _model_engines(params: RobotParams, text_params: RobotParams, tmp: Path, edit=lambda t: t):
    """Pinocchio and MuJoCo loaded from model files written (and edited) into tmp."""
    paths = {}
    for coords in ("floating", "paper_coords"):
        p = tmp / f"{coords}.urdf"
        p.write_text(edit(models.urdf_text(text_params, coords)))
        paths[coords] = p
    mj = tmp / "model.xml"
    mj.write_text(edit(models.mjcf_text(text_params)))
    return [PinocchioEngine(params, paper_urdf=paths["paper_coords"], floating_urdf=paths["floating"]),
            MujocoEngine(params, mjcf=mj)]


class _QuatXFirst(MujocoEngine):
    """Writes the free joint's quaternion as (x, y, z, w) where MuJoCo expects (w, x, y, z)."""

    def set_state(self, q, qd):
        super().set_state(q, qd)
        sl = slice(self._free_q + 3, self._free_q + 7)
        self.data.qpos[sl] = wxyz_to_xyzw(self.data.qpos[sl].copy())


class _WorldOmega(MujocoEngine):
    """Writes the world-frame angular velocity where MuJoCo expects the body-frame one."""

    def set_state(self, q, qd):
        super().set_state(q, qd)
        f = paper_to_floating(q, qd, self.params.R)
        self.data.qvel[self._free_v + 3:self._free_v + 6] = f["W_omega"]


class _NoCoriolisMap(MujocoEngine):
    """Drops the velocity map's Coriolis term T^T M Tdot qd from the paper-coordinate bias."""

    def bias(self, q, qd):
        from crossval.foundations.conventions import paper_velocity_jacobian

        self.set_state(np.asarray(q, float), np.asarray(qd, float))
        import mujoco

        mujoco.mj_forward(self.model, self.data)
        return paper_velocity_jacobian(q).T @ self.data.qfrc_bias[self._nu_idx]


class _FlippedRolling(PinocchioEngine):
    """Rolling constraint at the top of the shell: the sign of R in the no-slip rows flipped."""

    CONTACT_OFFSET = +1.0


def _run_matrix_checks(engines, params, n) -> list[compare.CheckResult]:
    out = []
    for e in engines:
        out += compare.check_matrices(e, params, n=n)
    return out


def _run_trajectory_check(engine, params, scenario="free_slow", t_end=1.0) -> list[compare.CheckResult]:
    from crossval.foundations.scenarios import get_scenario

    import dataclasses

    sc = dataclasses.replace(get_scenario(scenario), t_end=t_end)
    ref = compare.reference_trajectory(sc, params, 101)
    tr = engine.simulate(sc, t_end=t_end, n_samples=101, dt=2e-3)
    return compare.check_trajectory(tr, ref, params)


MUTATIONS = {
    "tetrahedral_angle": "motor axes 2-4 at 110.47 deg from axis 1 instead of acos(-1/3) = 109.47 deg",
    "swap_pendulums_3_4": "joints and bobs of pendulums 3 and 4 swapped in every model file",
    "flipped_rolling_sign": "no-slip constraint written at +R e_z instead of -R e_z (sign of R flipped)",
    "thin_shell_inertia": "model files with a thin-shell static inertia 2/3 M R^2; the Lagrangian keeps 2/5",
    "missing_coriolis": "MuJoCo bias in paper coordinates without the T^T M Tdot qd Coriolis term",
    "quaternion_x_first": "MuJoCo free-joint quaternion stored (x, y, z, w) where (w, x, y, z) is expected",
    "world_body_velocity": "MuJoCo free-joint angular velocity given in the world frame instead of the body frame",
}


def run_mutation(name: str, params: RobotParams = PAPER, n: int = 20) -> MutationResult:
    """Plant one mutation, run the checks that could see it, report whether any failed."""
    if name not in MUTATIONS:
        from crossval.errors import ParameterError

        raise ParameterError(f"mutation: unknown mutation {name!r}; known: {', '.join(MUTATIONS)}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if name == "tetrahedral_angle":
            with _tetrahedral_angle(math.acos(-1.0 / 3.0) + math.radians(1.0)):
                engines = _model_engines(params, params, tmp)
            results = _run_matrix_checks(engines, params, n)
        elif name == "swap_pendulums_3_4":
            results = _run_matrix_checks(_model_engines(params, params, tmp, _swap_3_4), params, n)
        elif name == "thin_shell_inertia":
            engines = _model_engines(params, params.replace(static_inertia="thin_shell"), tmp)
            results = _run_matrix_checks(engines, params, n)
        elif name == "flipped_rolling_sign":
            results = _run_trajectory_check(_FlippedRolling(params), params)
        else:
            cls = {"missing_coriolis": _NoCoriolisMap, "quaternion_x_first": _QuatXFirst,
                   "world_body_velocity": _WorldOmega}[name]
            results = _run_matrix_checks([cls(params)], params, n)
    failing = [r.message for r in results if not r.passed]
    return MutationResult(name=name, description=MUTATIONS[name], caught=bool(failing),
                          failing=failing, checks_run=len(results))


def mutation_score(params: RobotParams = PAPER, n: int = 20) -> tuple[float, list[MutationResult]]:
    """(caught / planted, results) over every mutation in MUTATIONS."""
    results = [run_mutation(name, params, n) for name in MUTATIONS]
    return sum(r.caught for r in results) / len(results), results
