"""A reference test oracle for other implementations of the four-pendulum robot.

* :func:`export` writes the reference data (JSON with schema and data version, one CSV per
  scenario) generated from the exact Lagrangian and verified against Pinocchio, for any robot
  (``params``: a preset or :func:`crossval.foundations.params.load_params` of a TOML file);
* :func:`check` runs the named checks on a Python :class:`Implementation` and returns a
  :class:`Report`; :mod:`crossval.oracle.pytest_plugin` turns them into pytest items
  (``--crossval-impl=package.module:object``);
* :func:`check_trajectory_file` and :func:`check_matrices_file` check files written by an
  implementation in any language; :func:`format_report` prints the diff report;
* a failing check names its likely causes (:mod:`crossval.grading.diagnose`); a trajectory check
  is graded against the tiers of :mod:`crossval.grading.tiers`;
* :func:`check_closed_loop_file` checks a closed-loop log (the reference controller on another
  simulator; :func:`write_closed_loop_log` writes one), :func:`check_controller` runs a user's
  controller in closed loop on every model (:mod:`crossval.oracle.closed_loop`);
* :func:`add_cli` registers ``crossval oracle export DIR`` and ``crossval check ...``.
"""

from __future__ import annotations

from crossval.grading.bounds import ORACLE_TOLERANCES  # noqa: F401  (entries to merge into crossval/checks/tolerances.py)
from crossval.oracle.checks import (  # noqa: F401
                     DATA_VERSION,
                     Implementation,
                     OracleCheck,
                     Report,
                     check,
                     check_names,
                     format_report,
                     run_check,
)
from crossval.oracle.cli import add_cli  # noqa: F401
from crossval.oracle.closed_loop import (  # noqa: F401
                     check_closed_loop_file,
                     check_controller,
                     write_closed_loop_log,
)
from crossval.oracle.export import export  # noqa: F401
from crossval.oracle.files import check_matrices_file, check_trajectory_file  # noqa: F401

__all__ = ["ORACLE_TOLERANCES", "DATA_VERSION", "Implementation", "OracleCheck", "Report",
           "check", "check_names", "run_check", "format_report", "check_matrices_file",
           "check_trajectory_file", "check_closed_loop_file", "check_controller",
           "write_closed_loop_log", "export", "add_cli"]
