"""Output folders, checked before any work: a command that would fail to write its results after
minutes of computing fails at once instead, with one line naming the option and the path; and
held by one command at a time (:func:`folder_lock`).
"""

from __future__ import annotations

import contextlib
import fcntl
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


#: The lock file :func:`folder_lock` keeps in a folder while a command writes into it.
LOCK_NAME = ".crossval.lock"
_HELD_FDS: set[int] = set()  # this process's lock files' descriptors


def _close_inherited() -> None:
    """In a forked child (a worker of the command's pool): close the inherited descriptors of
    the parent's lock files, so that the lock goes with the parent alone (a lock shared with an
    orphaned worker would outlive a crash of its holder)."""
    for fd in _HELD_FDS:
        with contextlib.suppress(OSError):
            os.close(fd)
    _HELD_FDS.clear()


os.register_at_fork(after_in_child=_close_inherited)


def _holder(fd: int) -> str:
    """The pid the holder wrote into its lock file ("?" before it has written one)."""
    text = os.pread(fd, 32, 0).decode(errors="replace").strip()
    return text if text.isdigit() else "?"


@contextlib.contextmanager
def folder_lock(path, option: str):
    """Hold the folder ``path`` (existing: :func:`writable_folder` first) for the command that
    writes into it, for the duration of the ``with`` block.

    ParameterError ``"<option> <path>: in use by another crossval run (pid N)"`` at once when
    another process holds it. The lock is ``fcntl.flock`` on ``path/.crossval.lock``, which the
    OS releases when its holder exits or crashes: a lock file left behind with no holder is not
    in use. The file holds the holder's pid and is removed when the block ends; forked children
    do not keep the lock (:func:`_close_inherited`)."""
    p = Path(path)
    lock = p / LOCK_NAME
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise ParameterError(f"{option}: cannot write to {p} "
                                 f"({exc.strerror or type(exc).__name__})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise ParameterError(f"{option} {p}: in use by another crossval run "
                                 f"(pid {holder})") from None
        try:  # the file locked is still the one at the path (its holder removes it at the end)
            if os.stat(lock).st_ino == os.fstat(fd).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    _HELD_FDS.add(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield p
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)  # while holding it: a process waiting on this file retries
        _HELD_FDS.discard(fd)
        os.close(fd)  # releases the lock
