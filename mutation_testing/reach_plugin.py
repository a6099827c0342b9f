"""A pytest plugin for run.py's fresh-process judge: with ``MUTANT_UNDER_TEST=stats`` (mutmut's
tracing mode, in which every mutated function's trampoline records its own name), write which
mutated functions each test called to the JSON file named by ``CROSSVAL_REACH_FILE``:
{test node id: [function, ...]}. Loaded with ``-p reach_plugin`` (mutation_testing/ on the path)."""

from __future__ import annotations

import json
import os

_REACH: dict[str, list[str]] = {}


def _hits() -> set[str]:
    from mutmut.state import state

    return state()._stats


def pytest_runtest_setup(item):
    _hits().clear()


def pytest_runtest_logfinish(nodeid, location):
    _REACH[nodeid] = sorted(_hits())
    _hits().clear()


def pytest_sessionfinish(session, exitstatus):
    with open(os.environ["CROSSVAL_REACH_FILE"], "w") as f:
        json.dump(_REACH, f, indent=1)
