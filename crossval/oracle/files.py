"""Checking files written by an implementation in any language: each kind of file is checked by
the registered check family whose oracle part declares it (``OraclePart.formats``,
:mod:`crossval.families.base`), and reported as a :class:`~crossval.oracle.checks.Report`.

* :func:`check_file` checks a file of a named kind; :func:`file_kind` tells the kind from the
  content (``crossval check FILE``), :func:`file_scenario` the scenario its header names;
  :func:`file_samples` gives a file's samples for the conformance page's figures;
* :func:`check_trajectory_file` (a trajectory CSV, the export's format),
  :func:`check_matrices_file` (a matrices JSON, the export's ``oracle.json`` is one) and
  :func:`check_closed_loop_file` (a closed-loop log of the 100-Hz control ticks) are the
  kinds ``trajectory``, ``matrices`` and ``closed-loop``; each format is described by the
  family that checks it (``crossval check FORMAT --help`` names it too).

A file that cannot be used raises :class:`crossval.errors.DataFileError` with one line naming
the file and the row and column where the error has them: ``<file>: row 4, column x: 'abc' is
not a number``, ``<file>: cannot read the file (No such file or directory)``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from crossval.errors import ParameterError
from crossval.families import registry
from crossval.families.base import FileFormat, OraclePart
from crossval.families.common.submissions import read_text
from crossval.foundations.params import PAPER, RobotParams
from crossval.oracle.checks import Report


def formats() -> list[tuple[FileFormat, OraclePart]]:
    """Every kind of file the registered families check, with the oracle part checking it, in
    family order."""
    return [(fmt, fam.oracle) for fam in registry.with_part("oracle") for fmt in fam.oracle.formats]


def _part(kind: str) -> OraclePart:
    for fmt, part in formats():
        if fmt.kind == kind:
            return part
    raise ParameterError(f"no registered check family checks {kind!r} files; known: "
                         + ", ".join(fmt.kind for fmt, _ in formats()))


def check_file(path, kind: str, **options) -> Report:
    """Check the file ``path`` of ``kind`` (a kind of :func:`formats`) with that kind's
    ``options`` (``scenario``, ``quick``, ``tier``, ``params``, ``t_end``: what its family's
    ``check_file`` takes)."""
    done = _part(kind).check_file(kind, path, **options)
    return Report(implementation=done.implementation, checks=done.checks, quick=done.quick,
                  robot=done.robot)


def file_samples(path, kind: str, **options) -> dict[str, dict]:
    """The samples of the file ``path`` of ``kind`` for the conformance page's figures:
    {check name: {"t", "q"}} ({} when the kind has none)."""
    return _part(kind).file_samples(kind, path, **options)


def file_scenario(path, kind: str) -> str | None:
    """The scenario the header of the file ``path`` of ``kind`` names (``scenario=NAME``), None
    when it names none."""
    return _part(kind).file_scenario(kind, path)


def check_trajectory_file(path, scenario: str | None = None, *, quick: bool = False,
                          tier: str | None = None, params: RobotParams = PAPER) -> Report:
    """Check a trajectory CSV against the scenario's reference over its horizon, capped at the
    check horizon; ``scenario`` None: the file header's ``scenario=NAME``; ``tier``: the
    pass/fail tier (:mod:`crossval.grading.tiers`; None: "exact"); every check carries its
    grade and per-tier horizons."""
    return check_file(path, "trajectory", scenario=scenario, quick=quick, tier=tier,
                      params=params)


def check_matrices_file(path, *, params: RobotParams = PAPER) -> Report:
    """Check M, bias, G (and energy, constraint_matrix where every configuration has them;
    energy only with at least 2 configurations) of a matrices JSON file against the reference
    of the robot ``params`` at the file's configurations."""
    return check_file(path, "matrices", params=params)


def check_closed_loop_file(path, scenario: str, *, tier: str | None = None,
                           t_end: float | None = None) -> Report:
    """Check a closed-loop log file of ``scenario`` against the exact reference: pass/fail at
    ``tier`` (None: ``exact``), graded on every tier; ``t_end``: the horizon the log must reach
    (s, a whole number of ticks; None: the scenario's end)."""
    return check_file(path, "closed-loop", scenario=scenario, tier=tier, t_end=t_end)


def _no_space(text: str) -> str:
    return re.sub(r"\s+", "", text)


def file_kind(path) -> str | None:
    """The kind of a file to check, from its content (a kind of :func:`formats`: ``matrices``,
    ``trajectory``, ``closed-loop``, ...); None when it is none of them.

    A JSON object is the kind whose ``json_key`` it has at the top level. A CSV is told by its
    column header (the first line that is not blank or a comment): the kind whose distinctive
    ``columns`` it has (the coordinates phi..a4 or their rates make it a trajectory, the sensors
    encoder1..4, encoder_rate1..4, gyro_*, accel_* a closed-loop log); a header with the
    columns of two kinds or of none is told by the ``units:`` comment (``rad, R, s``; ``rad,
    rad/s, R, s``). DataFileError when the file cannot be read."""
    path = Path(path)
    text = read_text(path)
    known = [fmt for fmt, _ in formats()]
    if text.lstrip().startswith("{"):
        try:
            doc = json.loads(text)
        except json.JSONDecodeError:  # its error is that kind's reader's, row and column
            return next((f.kind for f in known if f.json_key and f'"{f.json_key}"' in text), None)
        return next((f.kind for f in known if f.json_key and isinstance(doc, dict)
                     and f.json_key in doc), None)
    header, units = set(), None
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("#"):
            m = re.search(r"units:\s*([^;]*)", s)
            units = _no_space(m.group(1)) if m and units is None else units
        elif s:
            header = {c.strip() for c in s.split(",")}
            break
    csv = [f for f in known if f.columns]
    matching = [f.kind for f in csv if header & f.columns]
    if len(matching) == 1:
        return matching[0]
    return {_no_space(f.units): f.kind for f in reversed(csv) if f.units}.get(units)
