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
    """``compute()``'s value, a fresh deep copy per call, computed once per process and reused
    for every mutant whose function ``compute`` never called.

    mutmut starts a pytest session per mutant, in a child forked from the process that ran every
    test once with ``MUTANT_UNDER_TEST=stats``; in that run every mutated function records its
    name (``crossval.report.builder.x_write_outputs``, a method as ``xǁClassǁname``) in mutmut's
    set of hits when called. The first computation, in the stats run, records which functions it
    called. A mutant ``<function>__mutmut_<n>`` of a function that is not among them cannot
    change the value: the computation is deterministic and runs the unmutated code up to the
    first call of a mutated function, of which there is none. Its session reuses the value
    (~15 s saved for the quick run, ~20 s for Table 1: the report's and the figures' mutants).
    A mutant of a function it called, mutmut's forced-failure check, and every mutant when the
    stats were not collected in this process get a computation of their own."""
    import copy

    mutant = os.environ.get("MUTANT_UNDER_TEST", "")
    if mutant == "stats" and key not in _KEPT:
        from mutmut.state import state

        hits = state()._stats
        before = set(hits)
        hits.clear()
        try:
            value = compute()
        finally:
            called = frozenset(hits)
            hits |= before
        _KEPT[key] = (value, called)
    elif mutant in ("", "stats"):
        if key not in _KEPT:
            _KEPT[key] = (compute(), None)
    else:
        function, marker, _ = mutant.partition("__mutmut_")
        called = _KEPT.get(key, (None, None))[1]
        if not marker or called is None or function in called:
            return compute()
    return copy.deepcopy(_KEPT[key][0])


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
