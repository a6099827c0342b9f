"""The ``crossval`` console script's function (crossval.cli.entry), run in this process: main's
status becomes the process's exit status; after a Ctrl-C the process ends at once with 130, its
output flushed; when the reader of its output closes the pipe it ends quietly with 141
(128 + SIGPIPE), stdout pointed at /dev/null first.

os._exit would end the test process: it is replaced by a recorder that raises. stdout and stderr
are stand-ins that count their flushes and own a real file descriptor; os.dup2 is replaced by a
recorder, so that what it is given can be checked here (the descriptor opened on /dev/null,
write-only, and stdout's own). The subprocess tests of the installed command (tests/test_cli.py)
run the same function in a child process.
"""

from __future__ import annotations

import fcntl
import os
import sys
import types

import pytest

from crossval import cli


class _Exited(Exception):
    def __init__(self, code):
        super().__init__(code)
        self.code = code


class _Stream:
    def __init__(self, fd: int):
        self.fd, self.flushes, self.text = fd, 0, ""

    def fileno(self) -> int:
        return self.fd

    def flush(self) -> None:
        self.flushes += 1

    def write(self, s: str) -> int:
        self.text += s
        return len(s)


@pytest.fixture()
def process(monkeypatch):
    """(stdout, stderr, dup2 calls) of an entry() run with os._exit raising _Exited: cli's
    ``sys`` and ``os`` names are replaced by stand-ins (the real modules are left alone, and
    with them pytest's own capture and exit)."""
    r, w = os.pipe()
    out, err = _Stream(w), _Stream(r)

    def exit_now(code):
        raise _Exited(code)

    dups = []
    monkeypatch.setattr(cli, "sys", types.SimpleNamespace(stdout=out, stderr=err, exit=sys.exit))
    monkeypatch.setattr(cli, "os", types.SimpleNamespace(
        open=os.open, devnull=os.devnull, O_WRONLY=os.O_WRONLY, _exit=exit_now,
        dup2=lambda fd, fd2: dups.append((fd, fd2))))
    yield out, err, dups
    for fd, _ in dups:
        if isinstance(fd, int):
            os.close(fd)
    os.close(r)
    os.close(w)


@pytest.mark.parametrize("status", [0, 1, 3])
def test_mains_status_is_the_exit_status(process, monkeypatch, status):
    out, _, dups = process
    monkeypatch.setattr(cli, "main", lambda: status)
    with pytest.raises(SystemExit) as exc:
        cli.entry()
    assert exc.value.code == status
    assert out.flushes == 1 and dups == []


def test_an_interrupted_main_ends_the_process_at_once_with_130_output_flushed(process, monkeypatch):
    out, err, _ = process
    monkeypatch.setattr(cli, "main", lambda: 130)
    with pytest.raises(_Exited) as exc:
        cli.entry()
    assert exc.value.code == 130
    assert out.flushes == 2 and err.flushes == 1


def test_a_ctrl_c_after_main_says_so_in_one_line_and_ends_with_130(process, monkeypatch):
    out, err, _ = process

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "main", interrupted)
    with pytest.raises(_Exited) as exc:
        cli.entry()
    assert exc.value.code == 130
    assert err.text == cli.INTERRUPTED + "\n" and err.flushes == 1


def test_a_closed_pipe_ends_quietly_with_141_stdout_on_dev_null(process, monkeypatch):
    out, err, dups = process

    def reader_gone():
        raise BrokenPipeError

    monkeypatch.setattr(cli, "main", reader_gone)
    with pytest.raises(_Exited) as exc:
        cli.entry()
    assert exc.value.code == 141 == 128 + 13  # SIGPIPE is signal 13
    ((fd, target),) = dups
    assert target == out.fd
    assert os.fstat(fd).st_rdev == os.stat(os.devnull).st_rdev
    assert fcntl.fcntl(fd, fcntl.F_GETFL) & os.O_ACCMODE == os.O_WRONLY
    assert err.text == ""
