"""Ctrl-C on every command: ``crossval table``, ``crossval oracle export``, ``crossval check``
and ``crossval sweep`` on an existing Dask scheduler, each in a fresh process whose whole process
group gets a real SIGINT, as a terminal's Ctrl-C sends it: once while the command starts (its
imports and the lazy parsing of its arguments, where Python's own KeyboardInterrupt traceback
would otherwise come out) and once in the middle of its work.

Each must end with status 130, its last stderr line the one interrupted line, no traceback, and
within :data:`tests.test_cli.STOP_BOUND_S` (a bound that holds on a loaded machine; the speed a
user sees, about 2 s, is benchmarks/bench_interrupt.py's). ``crossval run`` and the sweep on a
LocalCluster are tests/test_cli.py's; the other command-line items (the kind of file
``crossval check FILE`` reads from its content, file errors without placeholder fields, the
``--out`` lock, the sweep's worst lines naming the quantity, the line before the reference
compiles) are tests/test_cli_newcomer.py's.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.test_cli import INTERRUPTED, STOP_BOUND_S, interrupt_run

ROOT = Path(__file__).resolve().parents[1]
#: Seconds after the start at which the starting command is interrupted: within its imports.
STARTING_S = 0.3


def _progress_line(line: str) -> bool:
    return line.startswith("[")


def interrupt(command, *, after_s: float | None = None, ready=_progress_line,
              settle_s: float = 0.3) -> dict:
    """Start ``crossval COMMAND`` in a process group of its own, then send the group SIGINT
    ``after_s`` seconds after the start, or (``after_s`` None) ``settle_s`` after the first
    stderr line that ``ready`` accepts (tests/test_cli.py's interrupt_run). Returns
    {"returncode", "stderr", "stdout", "stopped_s" (from the signal to the exit), "left"
    (processes of its group still running)}."""
    got = interrupt_run(None, settle_s=settle_s, command=command, ready=ready, after_s=after_s)
    return {"returncode": got["returncode"], "stderr": "".join(got["progress"]) + got["rest"],
            "stdout": got["stdout"], "stopped_s": got["stopped_s"], "left": got["left"]}


def _assert_one_interrupted_line(got: dict) -> None:
    err = got["stderr"]
    assert got["returncode"] == 130, (got["returncode"], err[-2000:], got["stdout"][-500:])
    *progress, last = err.splitlines()
    assert last == INTERRUPTED, err[-2000:]
    assert all(_progress_line(line) for line in progress), err[-2000:]
    assert "Traceback" not in err + got["stdout"], err[-2000:]
    assert got["stopped_s"] < STOP_BOUND_S, got["stopped_s"]
    assert got["left"] == [], got["left"]


def _commands(tmp_path: Path) -> dict:
    return {"table": ["table"],
            "export": ["oracle", "export", tmp_path / "oracle"],
            "check": ["check", "--impl", "tests.oracle_fakes:DegreesModel"]}


@pytest.mark.parametrize("name", ["table", "export", "check"])
def test_ctrl_c_while_a_command_starts_is_one_line(name, tmp_path):
    """The signal lands in the imports and the parsing of a lazy command's arguments."""
    _assert_one_interrupted_line(interrupt(_commands(tmp_path)[name], after_s=STARTING_S))


@pytest.mark.parametrize("name", ["table", "export"])
def test_ctrl_c_in_the_middle_of_the_work_is_one_line(name, tmp_path):
    """The signal lands after the first progress line: the work has begun."""
    _assert_one_interrupted_line(interrupt(_commands(tmp_path)[name]))


def test_ctrl_c_while_check_grades_an_implementation_is_one_line(tmp_path):
    """``crossval check --impl`` prints nothing until its report (several seconds of
    simulation and grading): the signal lands 2 s after the start, past its imports."""
    _assert_one_interrupted_line(interrupt(_commands(tmp_path)["check"], after_s=2.0))


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture
def scheduler(tmp_path):
    """An existing Dask scheduler with one worker, each a process of its own outside the
    command's process group (as a user's cluster is): (its address, the scheduler process)."""
    info = tmp_path / "scheduler.json"
    cli = [sys.executable, "-m"]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    sched = subprocess.Popen(cli + ["distributed.cli.dask_scheduler", "--port", "0",
                                    "--no-dashboard", "--scheduler-file", str(info)], **quiet)
    worker = None
    try:
        end = time.monotonic() + 120
        while not info.is_file() or not info.read_text().strip():
            assert sched.poll() is None and time.monotonic() < end, "the scheduler did not start"
            time.sleep(0.2)
        address = json.loads(info.read_text())["address"]
        worker = subprocess.Popen(cli + ["distributed.cli.dask_worker", "--nworkers", "1",
                                         "--nthreads", "1", "--no-dashboard",
                                         "--scheduler-file", str(info)], **quiet)
        assert _serves(address), "the scheduler runs no task"
        yield address, sched
    finally:
        for proc in (worker, sched):
            if proc is not None:
                _stop(proc)


def _serves(address: str) -> bool:
    """Whether the scheduler at ``address`` runs a task (asked from a process of its own)."""
    code = ("import sys; from distributed import Client\n"
            "with Client(sys.argv[1], timeout=60) as c:\n"
            "    print(c.submit(sum, [1, 2, 3]).result(timeout=120))")
    r = subprocess.run([sys.executable, "-c", code, address], capture_output=True, text=True,
                       timeout=240)
    return r.returncode == 0 and r.stdout.strip() == "6"


@pytest.mark.dask_cluster
def test_ctrl_c_stops_a_sweep_on_an_existing_scheduler_and_leaves_it_serving(scheduler,
                                                                             tmp_path):
    """The client stops with one line; the scheduler, not the command's, still runs tasks."""
    address, sched = scheduler
    got = interrupt(["sweep", "-n", "8", "--scheduler", address, "--out", tmp_path / "sweep"])
    _assert_one_interrupted_line(got)
    assert sched.poll() is None and _serves(address)


@pytest.mark.dask_cluster
def test_ctrl_c_while_a_sweep_connects_to_an_existing_scheduler_is_one_line(scheduler,
                                                                           tmp_path):
    address, _ = scheduler
    _assert_one_interrupted_line(interrupt(["sweep", "-n", "8", "--scheduler", address,
                                            "--out", tmp_path / "sweep"], after_s=STARTING_S))


def test_a_ctrl_c_during_a_deferred_block_is_raised_at_its_end():
    """Under the latch, SIGINT inside ``deferred()`` (an engine package's import) runs the block
    to its end, then raises; outside the latch ``deferred()`` changes nothing."""
    from crossval.foundations.interrupt import deferred, latched, pending

    done = []
    with latched():
        with pytest.raises(KeyboardInterrupt):
            with deferred():
                os.kill(os.getpid(), signal.SIGINT)
                for _ in range(1000):  # bytecodes after the kill: the handler runs here
                    pass
                done.append("the block ran to its end")
        assert pending()
    assert done == ["the block ran to its end"]
    before = signal.getsignal(signal.SIGINT)
    with deferred():
        assert signal.getsignal(signal.SIGINT) is before


def test_importing_the_mujoco_adapter_starts_no_python_subprocess(tmp_path):
    """A process started at import (GLFW's library probe) would print its own fatal error when
    a Ctrl-C reaches the process group while it starts."""
    code = ("import subprocess, sys\n"
            "started = []\n"
            "real = subprocess.Popen.__init__\n"
            "def spy(self, args, *a, **k):\n"
            "    started.append(args)\n"
            "    real(self, args, *a, **k)\n"
            "subprocess.Popen.__init__ = spy\n"
            "import crossval.engines.mujoco_\n"
            "print(len(started))")
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "0", (r.stdout, r.stderr[-1000:])
