"""Writing the report's files safely: each to a temporary file beside it (flushed to disk), then
all renamed into place, so that a reader never sees a half-written file and a failure or an
interrupt leaves the previous files; and the results as strict JSON (:func:`finite`).
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np

from crossval.foundations.interrupt import check as check_interrupt


def _write_temp(path: Path, text: str) -> str:
    """Write text to a new temporary file beside ``path`` (flushed to disk); returns its name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a report is for sharing
    except BaseException:
        _remove(tmp)
        raise
    return tmp


def _remove(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass


def write_atomically(files: dict) -> None:
    """Write every {path: text} to a temporary file beside it, then rename them all into place
    (in order): a failure before the renames leaves the old files and no temporary behind."""
    temps: list[str] = []
    try:
        for path, text in files.items():
            temps.append(_write_temp(Path(path), text))
        check_interrupt()  # a Ctrl-C swallowed while rendering: keep the old files, all of them
        for tmp, path in zip(temps, files):
            os.replace(tmp, path)
    except BaseException:
        for t in temps:
            _remove(t)
        raise


def finite(obj):
    """A copy with every non-finite float replaced by its name ("inf", "-inf", "nan"): JSON has
    no such numbers, and dropping them would hide a failure."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    if isinstance(obj, (np.ndarray, np.generic)):  # e.g. an array or np.float32 holding a NaN
        return finite(obj.tolist())
    return obj


def json_default(o):
    """``json.dumps``' ``default``: numpy scalars and arrays as Python numbers and lists; any
    other object a TypeError naming its type."""
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
