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


@pytest.fixture(scope="session")
def quick_report(tmp_path_factory):
    """One real quick run (every engine, two scenarios, 1-s horizons, and the closed-loop line,
    which --quick leaves out unless asked) written to a temp folder: (results dict, folder)."""
    from crossval.report import write_outputs
    from crossval.studies.run import RunOptions, run_validation

    out = tmp_path_factory.mktemp("report")
    results = run_validation(RunOptions(scenarios=("paper_free", "double_half"), quick=True,
                                        animation_scenario="double_half", closed_loop=("line",)))
    write_outputs(results, out)
    return results, out


@pytest.fixture(scope="session")
def table1_result():
    """Table 1 computed once per session (20k samples, 20 engine angle sets), with the progress
    calls it made recorded in TABLE1_PROGRESS."""
    from crossval.studies import table1

    TABLE1_PROGRESS.clear()  # a second pytest session in one process (mutmut) starts empty
    return table1.compute_table(seed=SEED, n_samples=20_000, n_engine=20,
                                progress=lambda *call: TABLE1_PROGRESS.append(call))


TABLE1_PROGRESS: list = []
