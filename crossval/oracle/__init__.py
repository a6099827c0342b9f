"""A reference test oracle for other implementations of the four-pendulum robot.

* :func:`export` writes the reference data (JSON with schema and data version, one CSV per
  scenario) generated from the exact Lagrangian and verified against Pinocchio, for any robot
  (``params``: a preset or :func:`crossval.foundations.params.load_params` of a TOML file);
* :func:`check` runs the checks every registered check family offers
  (:mod:`crossval.families`) on a Python :class:`Implementation` and returns a
  :class:`Report`; :mod:`crossval.oracle.pytest_plugin` turns them into pytest items
  (``--crossval-impl=package.module:object``);
* :func:`check_trajectory_file`, :func:`check_matrices_file` and :func:`check_closed_loop_file`
  check files written by an implementation in any language (:mod:`crossval.oracle.files`);
  :func:`format_report` prints the diff report;
* a failing check names its likely causes (:mod:`crossval.grading.diagnose`); a trajectory check
  is graded against the tiers of :mod:`crossval.grading.tiers`;
* the families add functions of their own by name (``OraclePart.public``): the closed loop's
  ``check_controller`` runs a user's controller in closed loop on every model and
  ``write_closed_loop_log`` writes a log of a run (:mod:`crossval.families.closed_loop.oracle`);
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
from crossval.oracle.export import export  # noqa: F401
from crossval.oracle.files import (  # noqa: F401
                     check_closed_loop_file,
                     check_matrices_file,
                     check_trajectory_file,
)

#: The front's names; the families' functions (:func:`public_functions`) come by name.
__all__ = ["ORACLE_TOLERANCES", "DATA_VERSION", "Implementation", "OracleCheck", "Report",
           "check", "check_names", "run_check", "format_report", "check_matrices_file",
           "check_trajectory_file", "check_closed_loop_file", "export", "add_cli"]


def public_functions() -> dict:
    """{name: function} that the registered families' oracle parts add to this package."""
    from crossval.families import registry

    out: dict = {}
    for fam in registry.with_part("oracle"):
        out.update(fam.oracle.public())
    return out


def __getattr__(name: str):
    """A function a family's oracle part adds (``from crossval.oracle import check_controller``)."""
    found = public_functions().get(name) if not name.startswith("__") else None
    if found is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return found


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(public_functions()))
