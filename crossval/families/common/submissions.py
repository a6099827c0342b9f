"""Reading the files a submission brings (``crossval check FILE``): their text, their CSV rows,
and the one-line errors that name the file, row and column of what cannot be used.

What every family's file check shares (the trajectory CSV, the matrices JSON, the closed-loop
log): ``<file>: row 4, column x: 'abc' is not a number``, ``<file>: cannot read the file (No
such file or directory)``; rows are the file's line numbers (from 1).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from crossval.errors import DataFileError


def file_error(path, row, column, what) -> DataFileError:
    """``"<path>: row R, column C: <what>"``; a row or column given as ``"-"`` (the error has
    none) is left out."""
    where = ", ".join(f"{name} {v}" for name, v in (("row", row), ("column", column))
                      if v != "-")
    return DataFileError(f"{path}: {where}: {what}" if where else f"{path}: {what}")


def unreadable(path, exc: Exception) -> DataFileError:
    """``"<path>: cannot read the file (<reason>)"``: the OS's reason (No such file or
    directory, Permission denied, Is a directory) or that the file is not UTF-8 text."""
    reason = ("not UTF-8 text" if isinstance(exc, UnicodeDecodeError)
              else getattr(exc, "strerror", None) or type(exc).__name__)
    return DataFileError(f"{path}: cannot read the file ({reason})")


def parse_row(path, lineno: int, header: list[str], cells: list[str]) -> list[float]:
    """One data row of a CSV file: a finite float per header column; a one-line DataFileError
    naming the file, row and column otherwise."""
    if len(cells) != len(header):
        raise file_error(path, lineno, "-", f"{len(cells)} values, the header names {len(header)}")
    vals = []
    for name, cell in zip(header, cells):
        try:
            v = float(cell)
        except ValueError:
            raise file_error(path, lineno, name, f"{cell!r} is not a number") from None
        if not math.isfinite(v):
            raise file_error(path, lineno, name, f"{cell} (NaN or infinity)")
        vals.append(v)
    return vals


def csv_lines(text: str):
    """Each line of a submission's CSV text that is not blank, in order: (its line number from
    1, the line stripped, its comma-separated cells stripped; None for a comment, a line
    starting with ``#``)."""
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if s:
            yield lineno, s, None if s.startswith("#") else [c.strip() for c in s.split(",")]


def check_header(path, header, n_lines: int, columns, file_scenario, scenario) -> None:
    """The one-line DataFileError of a CSV file (``n_lines`` lines) with no column header row
    (``header`` None; ``columns``: the ones expected), or whose comments name a scenario
    (``scenario=NAME``: ``file_scenario``) other than the ``scenario`` it is checked as."""
    if header is None:
        raise file_error(path, n_lines, "-", "no column header row (expected "
                         + ",".join(columns) + ")")
    if scenario is not None and file_scenario not in (None, scenario):
        raise file_error(path, 1, "-", f"the header says scenario={file_scenario}, checked as "
                         f"{scenario}")


def read_text(path: Path) -> str:
    """The file's text (UTF-8); a one-line DataFileError naming the file otherwise."""
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise unreadable(path, exc) from None


class FileConfiguration:
    """One configuration read from a submission's JSON file: its name, q, qd and where it is
    (``note``: the row, for the one-line errors)."""

    def __init__(self, name, q, qd, note):
        self.name, self.q, self.qd, self.note = name, q, qd, note


def json_array(path, row, column, value, shape):
    """``value`` (a JSON field) as a float array of ``shape``; a DataFileError naming the file,
    the row and the field otherwise (not numbers, another shape, NaN or infinity)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise file_error(path, row, column, f"expected numbers of shape {shape}") from None
    if arr.shape != shape:
        raise file_error(path, row, column, f"expected shape {shape}, got {arr.shape}")
    bad = np.argwhere(~np.isfinite(arr))
    if len(bad):  # not bad.size: a 0-d array's hit has no coordinates (shape (1, 0))
        raise file_error(path, row, column,
                         f"NaN or infinity at index {tuple(int(i) for i in bad[0])}")
    return arr
