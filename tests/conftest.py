"""Shared fixtures: seeded randomness and session-scoped engines (loaded once per preset)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from crossval.engines import engine_names, get_engine
from crossval.foundations.params import PRESETS
from crossval.foundations.sampling import random_paper_q  # noqa: F401 (used by tests)

#: Seed of every random draw in the tests; override with CROSSVAL_SEED=... to explore.
SEED = int(os.environ.get("CROSSVAL_SEED", "20161"))


def pytest_configure(config):
    """Build crossval's compiled code once, before any test (in the controlling process of an
    xdist run, before its workers start): the exact rolling reference's C++ takes about 50 s
    to compile on two cores, which would otherwise fall inside whichever test first simulates
    Pinocchio, and inside its timeouts. A machine that cannot build gets the Python code, as
    crossval itself does (CROSSVAL_NATIVE=require makes that an error here too)."""
    if hasattr(config, "workerinput"):
        return
    from crossval import lagrangian
    from crossval.engines import native
    from crossval.errors import EngineNotAvailable
    from crossval.foundations.native import mode
    from crossval.lagrangian.compiled import compiled_kkt

    for variant in lagrangian.VARIANTS:
        compiled_kkt(lagrangian._gen(variant))
    try:
        native.library()
    except EngineNotAvailable:
        if mode() == "require":
            raise


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(SEED)


_ENGINES: dict = {}


def engine_for(name: str, preset: str = "paper"):
    """A cached adapter (engines are expensive to load and stateless between calls)."""
    key = (name, preset)
    if key not in _ENGINES:
        _ENGINES[key] = get_engine(name, PRESETS[preset])
    return _ENGINES[key]


#: Every registered engine: a missing one fails its tests (never a silent skip).
ENGINE_NAMES = engine_names()


@pytest.fixture(params=ENGINE_NAMES)
def engine_name(request) -> str:
    return request.param


@pytest.fixture(params=sorted(PRESETS))
def preset(request) -> str:
    return request.param


#: Results computed by the session fixtures below, kept for the next pytest session in this
#: process (see :func:`_results_of_unmutated_code`).
_KEPT: dict = {}


def _results_of_unmutated_code(key: str, compute):
    """``compute()``'s value, a fresh deep copy per call, computed once per process when no code
    that ``compute`` runs can be mutated.

    mutmut starts a pytest session per mutant, in a child forked from the process that ran every
    test once. No code of ``crossval.report`` computes the results of a run or of Table 1 (it
    only writes them out), so a session judging a report mutant (``MUTANT_UNDER_TEST`` names it)
    reuses what the unmutated code computed instead of redoing it (~15 s for the quick run,
    ~20 s for Table 1). A mutant of any other module gets a computation of its own, so the
    results it is judged on are its own."""
    import copy

    mutant = os.environ.get("MUTANT_UNDER_TEST", "")
    reusable = mutant in ("", "stats") or mutant.startswith("crossval.report.")
    if not reusable:
        return compute()
    if key not in _KEPT:
        _KEPT[key] = compute()
    return copy.deepcopy(_KEPT[key])


def _quick_run() -> dict:
    """One real quick run: every engine, two scenarios, 1-s horizons, and the closed-loop line
    (which --quick leaves out unless asked)."""
    from crossval.studies.run import RunOptions, run_validation

    return run_validation(RunOptions(scenarios=("paper_free", "double_half"), quick=True,
                                     animation_scenario="double_half", closed_loop=("line",)))


@pytest.fixture(scope="session")
def quick_report(tmp_path_factory):
    """The quick run's results written to a temp folder by the report writer: (results dict,
    folder)."""
    from crossval.report import write_outputs

    out = tmp_path_factory.mktemp("report")
    results = _results_of_unmutated_code("quick run", _quick_run)
    write_outputs(results, out)
    return results, out


def _table1_with_progress() -> tuple[dict, list]:
    from crossval.studies import table1

    progress: list = []
    result = table1.compute_table(seed=SEED, n_samples=20_000, n_engine=20,
                                  progress=lambda *call: progress.append(call))
    return result, progress


@pytest.fixture(scope="session")
def table1_result():
    """Table 1 computed once per session (20k samples, 20 engine angle sets), with the progress
    calls it made recorded in TABLE1_PROGRESS."""
    result, progress = _results_of_unmutated_code("table 1", _table1_with_progress)
    TABLE1_PROGRESS[:] = progress  # a second pytest session in one process (mutmut) starts anew
    return result


TABLE1_PROGRESS: list = []
