"""Mutation tests: does the suite catch real bugs?

Each mutation plants one plausible mistake (in a model file, in an adapter's conventions, or in
the rolling constraint) and runs the cross-validation checks of :mod:`crossval.checks` that
could see it. A mutation is *caught* when at least one check fails; the failing checks' messages
name the quantity. The mutation score is caught / planted.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from crossval import models
from crossval.checks.matrices import check_matrices
from crossval.checks.mistake_catalogue import MISTAKES, planted
from crossval.checks.pipeline import reference_trajectory
from crossval.checks.results import CheckResult
from crossval.checks.trajectories import check_trajectory
from crossval.engines import get_engine
from crossval.engines.base import ModelFiles
from crossval.errors import EngineNotAvailable
from crossval.foundations.params import PAPER, TETRAHEDRAL_ANGLE, RobotParams

#: name -> description of every planted bug (from the one catalogue, crossval.checks.mistake_catalogue)
MUTATIONS = planted()
#: The capability of the engines that load a model-file mutation (Pinocchio the URDFs, MuJoCo
#: the MJCF; any engine with M would do).
MODEL_FILE_ENGINES = "model_file_mutations"


@dataclass
class MutationResult:
    name: str
    description: str
    caught: bool
    failing: list[str] = field(default_factory=list)  #: messages of the checks that failed
    checks_run: int = 0
    skipped: str = ""  #: why it did not run (its engine does not load)


# -- planted mistakes --------------------------------------------------------------------------
def _swap_3_4(text: str) -> str:
    for a, b in (("pendulum_3", "pendulum_X"), ("pendulum_4", "pendulum_3"), ("pendulum_X", "pendulum_4"),
                 ("bob_3", "bob_X"), ("bob_4", "bob_3"), ("bob_X", "bob_4")):
        text = text.replace(f'"{a}"', f'"{b}"')
    return text


def _written_files(text_params: RobotParams, tmp: Path, edit=lambda t: t,
                   tetrahedral_angle: float = TETRAHEDRAL_ANGLE) -> ModelFiles:
    """Model files for ``text_params`` written (and edited) into tmp."""
    files = ModelFiles(floating_urdf=tmp / "floating.urdf", paper_urdf=tmp / "paper_coords.urdf",
                       mjcf=tmp / "model.xml")
    files.floating_urdf.write_text(edit(models.urdf_text(text_params, "floating",
                                                         tetrahedral_angle=tetrahedral_angle)))
    files.paper_urdf.write_text(edit(models.urdf_text(text_params, "paper_coords",
                                                      tetrahedral_angle=tetrahedral_angle)))
    files.mjcf.write_text(edit(models.mjcf_text(text_params, tetrahedral_angle=tetrahedral_angle)))
    return files


def _run_matrix_checks(engines, params, n) -> list[CheckResult]:
    out = []
    for e in engines:
        out += check_matrices(e, params, n=n)
    return out


def _run_trajectory_check(engine, params, scenario="free_slow", t_end=1.0) -> list[CheckResult]:
    import dataclasses

    from crossval.foundations.scenarios import get_scenario

    sc = dataclasses.replace(get_scenario(scenario), t_end=t_end)
    ref = reference_trajectory(sc, params, 101)
    tr = engine.simulate(sc, t_end=t_end, n_samples=101, dt=2e-3)
    return check_trajectory(tr, ref, engine.capabilities, params)


def _model_file_results(name: str, params: RobotParams, tmp: Path, n: int) -> list[CheckResult]:
    if name == "tetrahedral_angle":
        files = _written_files(params, tmp, tetrahedral_angle=TETRAHEDRAL_ANGLE + math.radians(1.0))
    elif name == "swap_pendulums_3_4":
        files = _written_files(params, tmp, _swap_3_4)
    else:  # thin_shell_inertia
        files = _written_files(params.replace(static_inertia="thin_shell"), tmp)
    from crossval.engines import engines_declaring

    names = engines_declaring(MODEL_FILE_ENGINES)
    if not names:
        raise EngineNotAvailable(f"{name}: no engine with capabilities.{MODEL_FILE_ENGINES} "
                                 f"loads")
    engines = [get_engine(e, params, files) for e in names]
    try:
        return _run_matrix_checks(engines, params, n)
    finally:
        for e in engines:
            e.close()


def run_mutation(name: str, params: RobotParams = PAPER, n: int = 20) -> MutationResult:
    """Plant one mutation, run the checks that could see it, report whether any failed.
    Raises EngineNotAvailable when the engine it needs does not load."""
    from crossval.engines.adapter_mutants import mutant

    if name not in MUTATIONS:
        from crossval.errors import ParameterError

        raise ParameterError(f"mutation: unknown mutation {name!r}; known: {', '.join(MUTATIONS)}")
    if MISTAKES[name].planted == "model_files":
        with tempfile.TemporaryDirectory() as tmp:
            results = _model_file_results(name, params, Path(tmp), n)
    else:
        eng = mutant(name, params)
        try:
            if eng.capabilities.exact_rolling:
                results = _run_trajectory_check(eng, params)
            else:
                results = _run_matrix_checks([eng], params, n)
        finally:
            eng.close()
    failing = [r.message for r in results if not r.passed]
    return MutationResult(name=name, description=MUTATIONS[name], caught=bool(failing),
                          failing=failing, checks_run=len(results))


def mutation_score(params: RobotParams = PAPER, n: int = 20) -> tuple[float, list[MutationResult]]:
    """(caught / planted, results) over every mutation whose engine loads; a mutation whose
    engine does not load is listed with ``skipped`` set and counts in neither."""
    results = []
    for name in MUTATIONS:
        try:
            results.append(run_mutation(name, params, n))
        except EngineNotAvailable as exc:
            results.append(MutationResult(name=name, description=MUTATIONS[name], caught=False,
                                          skipped=str(exc)))
    ran = [r for r in results if not r.skipped]
    return (sum(r.caught for r in ran) / len(ran) if ran else 0.0), results
