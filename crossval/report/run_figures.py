"""The report's figures that ``crossval run`` draws while it runs: this module is the
``figures`` the command line hands to :func:`crossval.studies.run.run_validation`. The report
owns the drawing; the run calls these where and when it has the data (a scenario's figures in
its worker, a closed-loop scenario's in a job once its last model is done, the robot and the
heat map in the parent while the pool works) and files what they return in ``svgs`` for
:func:`crossval.report.write_outputs`.

* :func:`scenario_svgs`: a scenario's figures from its job's output;
* :func:`closed_loop_svgs`: a closed-loop scenario's from its assembled output, filed under
  :func:`closed_loop_key`;
* :func:`early_svgs`: the robot's drawing and the matrices' heat map;
* :func:`prepare`: matplotlib's pyplot imported, before the pool forks its workers (each
  inherits it instead of importing it again, 1-1.9 s a process).
"""

from __future__ import annotations

from crossval.report.builder import closed_loop_key, closed_loop_svgs, early_svgs, scenario_svgs
from crossval.report.figures import _plt

__all__ = ["closed_loop_key", "closed_loop_svgs", "early_svgs", "prepare", "scenario_svgs"]


def prepare() -> None:
    """Import what drawing needs (matplotlib's pyplot, set up as the report draws)."""
    _plt()
