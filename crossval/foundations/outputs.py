"""Output folders, checked before any work: a command that would fail to write its results after
minutes of computing fails at once instead, with one line naming the option and the path.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from crossval.errors import ParameterError


def writable_folder(path, option: str) -> Path:
    """``path`` as a folder this process can write into, created (with its parents) if missing.

    ParameterError ``"<option>: cannot write to <path> (<reason>)"`` when it exists and is not a
    folder, cannot be created, or does not accept a new file (probed by creating and removing a
    temporary file in it, which also catches read-only file systems and, for root, what
    permission bits would not)."""
    p = Path(path)

    def fail(reason: str):
        raise ParameterError(f"{option}: cannot write to {p} ({reason})")

    if p.exists() and not p.is_dir():
        fail("it exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        fail(exc.strerror or type(exc).__name__)
    try:
        fd, probe = tempfile.mkstemp(prefix=".crossval-probe-", dir=p)
    except OSError as exc:
        fail(exc.strerror or type(exc).__name__)
    os.close(fd)
    os.unlink(probe)
    return p
