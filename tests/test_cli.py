"""The command line as a user meets it: one-line errors with status 2 before any work, Ctrl-C
with one line and the previous output intact (how fast: benchmarks/bench_interrupt.py),
--version, help that names the presets and scenarios, progress on the long steps, and --quick
in its own folder."""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from crossval import __version__, cli
from crossval.errors import ParameterError
from crossval.foundations.outputs import writable_folder
from crossval.foundations.params import PRESETS
from crossval.foundations.scenarios import SCENARIOS

ROOT = Path(__file__).resolve().parents[1]
INTERRUPTED = "crossval: interrupted; earlier output left as it was"


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "crossval.cli", *args], capture_output=True,
                          text=True, cwd=kw.pop("cwd", ROOT), timeout=kw.pop("timeout", 120), **kw)


# -- version and help -------------------------------------------------------------------------
def test_version():
    out = _cli("--version")
    assert out.returncode == 0 and out.stdout == f"crossval {__version__}\n" and out.stderr == ""


def test_version_is_pyprojects(capsys):
    """``crossval --version`` (in this process) prints the version pyproject.toml declares."""
    import tomllib

    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out == f"crossval {declared}\n"


def test_a_lazy_command_registered_with_another_help_is_refused():
    """cli.py registers each lazily filled command with its help; a module whose ``add_cli``
    passes another is a programming error, named with both texts."""
    registered = cli._Registered({"x": object()}, {"x": "the help"})
    with pytest.raises(RuntimeError) as exc:
        registered.add_parser("x", help="another help")
    assert "'x'" in str(exc.value) and "'the help'" in str(exc.value) and \
        "'another help'" in str(exc.value)


def test_help_names_the_presets_and_scenarios(capsys):
    for argv in (["--help"], ["run", "--help"]):
        with pytest.raises(SystemExit) as exc:
            cli.main(argv)
        assert exc.value.code == 0
        text = " ".join(capsys.readouterr().out.split())
        assert all(p in text for p in PRESETS) and all(s in text for s in SCENARIOS), argv
        assert "``" not in text
    with pytest.raises(SystemExit):
        cli.main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--seed SEED seed of every random draw" in text
    assert "reports/quick/ with --quick" in text


# -- bad arguments ----------------------------------------------------------------------------
@pytest.mark.parametrize("argv, message", [
    ([], "the following arguments are required: command"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    (["run", "--jobs", "x"], "argument --jobs: invalid int value: 'x'"),
    (["run", "--frobnicate"], "unrecognized arguments: --frobnicate"),
    (["sweep", "-n", "many"], "argument -n: invalid int value: 'many'"),
    (["models", "check", "-n", "1.5"], "argument -n: invalid int value: '1.5'"),
    (["oracle", "export"], "the following arguments are required: directory"),
    (["sweep", "--mutation", "nonsense"], "argument --mutation: mutation"),
])
def test_bad_arguments_are_one_line_and_status_2(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("crossval") and message in err[0], err
    assert err[0].endswith("--help)") and "usage:" not in err[0]


def test_bad_argument_in_a_fresh_process():
    out = _cli("run", "--jobs", "two")
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.splitlines() == [
        "crossval run: argument --jobs: invalid int value: 'two' (see crossval run --help)"]


def test_models_check_with_no_samples_is_one_line(capsys):
    assert cli.main(["models", "check", "-n", "0"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "crossval: -n: 0 must be an integer >= 1"]


# -- output folders, before any work ----------------------------------------------------------
def test_writable_folder_creates_and_leaves_nothing_behind(tmp_path):
    p = writable_folder(tmp_path / "a" / "b", "--out")
    assert p == tmp_path / "a" / "b" and p.is_dir() and list(p.iterdir()) == []
    assert writable_folder(str(p), "--out") == p  # an existing folder is fine
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ParameterError, match=rf"^--out: cannot write to {f} \(it exists and is "
                                             r"not a folder\)$"):
        writable_folder(f, "--out")
    with pytest.raises(ParameterError, match=rf"^DIR: cannot write to {f / 'sub'} \(Not a "
                                             r"directory\)$"):
        writable_folder(f / "sub", "DIR")
    assert f.read_text() == "x"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_writable_folder_refuses_a_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(ParameterError, match="Permission denied"):
            writable_folder(ro, "--out")
        with pytest.raises(ParameterError, match="Permission denied"):
            writable_folder(ro / "new", "--out")
    finally:
        ro.chmod(0o700)


def _no_work(*args, **kwargs):
    raise AssertionError("the work started before the output folder was checked")


@pytest.mark.parametrize("command", ["run", "sweep", "export"])
def test_unwritable_output_fails_at_once(command, tmp_path, monkeypatch, capsys):
    export = importlib.import_module("crossval.oracle.export")
    from crossval.studies import run as run_module
    from crossval.studies.sweep import cli as sweep_cli

    monkeypatch.setattr(run_module, "run_validation", _no_work)
    monkeypatch.setattr(sweep_cli, "run_sweep", _no_work)
    monkeypatch.setattr(export, "build", _no_work)
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    bad = blocker / "out"
    argv = {"run": ["run", "--out", str(bad)], "sweep": ["sweep", "-n", "2", "--out", str(bad)],
            "export": ["oracle", "export", str(bad)]}[command]
    option = "oracle export DIRECTORY" if command == "export" else "--out"
    t0 = time.perf_counter()
    assert cli.main(argv) == 2
    assert time.perf_counter() - t0 < 5.0
    assert capsys.readouterr().err.splitlines() == [
        f"crossval: {option}: cannot write to {bad} (Not a directory)"]


# -- Ctrl-C -----------------------------------------------------------------------------------
#: How long the test lets a stop take: a behaviour bound that holds on a loaded machine (the
#: worker pool's processes are reaped one by one, and on two busy cores that has taken 3-5 s).
#: How fast it stops on an idle machine (the README's "about 2 s") is measured by
#: benchmarks/bench_interrupt.py, not here: a test that a busy machine fails judges nothing.
STOP_BOUND_S = 30.0

#: The run interrupted by the test and the benchmark: the scenarios (whole horizons), the
#: known answers and Table 1 in two worker processes, tens of seconds of work, so that the
#: signal always lands in the middle of it (a --quick run can end before it on a fast machine).
INTERRUPTED_RUN = ("run", "--jobs", "2", "--engines", "pinocchio", "mujoco",
                   "--scenarios", "paper_free", "double_half", "free_slow")


#: The sweep interrupted by the test and the benchmark: a LocalCluster of two worker processes.
INTERRUPTED_SWEEP = ("sweep", "-n", "30", "--workers", "2")


def _matrices_checked(line: str) -> bool:
    return "M, V, G against the reference" in line and line.startswith("[") and "2/" in line


def _first_case_done(line: str) -> bool:
    return line.startswith("[1/")


def interrupt_run(out: Path | None, settle_s: float = 1.0, command=INTERRUPTED_RUN,
                  ready=_matrices_checked, after_s: float | None = None) -> dict:
    """Start ``crossval COMMAND --out OUT`` (:data:`INTERRUPTED_RUN`: wait until its progress
    says the matrices are checked, the scenarios running in the pool meanwhile;
    :data:`INTERRUPTED_SWEEP` with ``ready=_first_case_done``), ``settle_s`` more, then send
    SIGINT to its whole process group, as a terminal's Ctrl-C does.

    Returns {"returncode", "progress" (stderr lines before the signal), "rest" (stderr after
    it), "stdout", "stopped_s" (seconds from the signal to the process's exit), "left" (the
    processes of its group still there after it exited)}. With ``out`` None no ``--out`` is
    passed; with ``after_s`` the signal goes ``after_s`` seconds after the start, whatever the
    progress says."""
    proc = subprocess.Popen([sys.executable, "-m", "crossval.cli", *map(str, command),
                             *([] if out is None else ["--out", str(out)])],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    lines = []
    try:
        if after_s is None:
            for line in proc.stderr:  # progress, one plain line per step (not a terminal)
                lines.append(line)
                if ready(line):
                    break
            else:
                raise AssertionError(f"no progress seen: {lines}")
        time.sleep(settle_s if after_s is None else after_s)
        t0 = time.perf_counter()
        os.killpg(proc.pid, signal.SIGINT)
        # a run that does not stop is killed (and fails the test) rather than hanging it: the
        # reads below wait for the end of output, which the pool's workers hold open too
        watchdog = threading.Timer(2 * STOP_BOUND_S, os.killpg, (proc.pid, signal.SIGKILL))
        watchdog.start()
        try:
            rest, stdout = proc.stderr.read(), proc.stdout.read()
            proc.wait()
        finally:
            watchdog.cancel()
        stopped = time.perf_counter() - t0
        left = _group_left(proc.pid)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    return {"returncode": proc.returncode, "progress": lines, "rest": rest, "stdout": stdout,
            "stopped_s": stopped, "left": left}


def _group_left(pgid: int, grace_s: float = 5.0) -> list[str]:
    """:func:`_group_members` once it is empty, or after ``grace_s``: a worker that is already
    exiting when its parent is reaped (its command line empty, its memory released, not yet a
    zombie) is gone a moment later; one that keeps running is still listed after the grace."""
    end = time.perf_counter() + grace_s
    while (left := _group_members(pgid)) and time.perf_counter() < end:
        time.sleep(0.05)
    return left


def _group_members(pgid: int) -> list[str]:
    """The command lines of the processes still running in process group ``pgid`` (a zombie, a
    process that has exited and waits to be reaped by init, is not running)."""
    out = []
    for d in Path("/proc").iterdir():
        try:
            if d.name.isdigit() and os.getpgid(int(d.name)) == pgid and \
                    (d / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
                out.append((d / "cmdline").read_bytes().replace(b"\0", b" ").decode()[:80])
        except (ProcessLookupError, FileNotFoundError, PermissionError):
            continue
    return out


def test_ctrl_c_stops_with_one_line_and_the_previous_report_intact(tmp_path):
    """A real SIGINT to the whole process group while the scenarios run in two worker
    processes: status 130, one line after the progress lines, no traceback anywhere, the
    previous report byte for byte, and the process gone within :data:`STOP_BOUND_S`."""
    out = tmp_path / "reports"
    out.mkdir()
    before = {"index.html": b"<p>the previous report</p>", "results.json": b"{}\n"}
    for name, data in before.items():
        (out / name).write_bytes(data)
    got = interrupt_run(out)
    rest = got["rest"]
    assert got["returncode"] == 130, (rest, got["stdout"])
    # the parent's own phases run while the pool works: progress lines may come before it
    *before_line, last = rest.splitlines()
    assert last == INTERRUPTED and all(ln.startswith("[") for ln in before_line), rest
    assert "Traceback" not in "".join(got["progress"]) + rest + got["stdout"]
    assert got["stopped_s"] < STOP_BOUND_S, got["stopped_s"]
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.dask_cluster
def test_ctrl_c_stops_a_sweep_on_a_local_cluster_with_one_line(tmp_path):
    """The same for ``crossval sweep`` on a LocalCluster: the workers get the SIGINT too (one
    process group) and ignore it, the sweep's own process stops them: status 130, one line, no
    Dask traceback, no worker left, the previous files intact."""
    out = tmp_path / "sweep"
    out.mkdir()
    before = {"sweep_results.csv": b"case\n", "sweep_summary.json": b"{}\n"}
    for name, data in before.items():
        (out / name).write_bytes(data)
    got = interrupt_run(out, command=INTERRUPTED_SWEEP, ready=_first_case_done)
    rest = got["rest"]
    assert got["returncode"] == 130, (rest, got["stdout"])
    *before_line, last = rest.splitlines()
    assert last == INTERRUPTED and all(ln.startswith("[") for ln in before_line), rest
    assert "Traceback" not in "".join(got["progress"]) + rest + got["stdout"], rest
    assert got["stopped_s"] < STOP_BOUND_S and got["left"] == [], got
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


class _InterruptsWhenCollected:
    """An object whose finalizer sends this process SIGINT: the handler then raises inside
    ``__del__``, where Python swallows the KeyboardInterrupt ("Exception ignored in ...")."""

    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):  # bytecodes after the kill: the handler runs here, inside __del__
            pass


def test_a_ctrl_c_swallowed_in_a_finalizer_is_raised_at_the_next_safe_point(capsys):
    """A SIGINT that lands in a finalizer is not lost and prints no traceback: the latch keeps
    it and a progress step (a safe point) raises it."""
    from crossval.foundations import interrupt
    from crossval.foundations.progress import ProgressBar

    bar = ProgressBar(sys.stderr)
    with interrupt.latched():
        _InterruptsWhenCollected()  # collected at once: the interrupt is swallowed in __del__
        assert interrupt.pending()
        with pytest.raises(KeyboardInterrupt):
            bar("next step", 1, 2)
    assert interrupt.pending()  # still readable for the caller's report, until the next block
    with interrupt.latched():
        assert not interrupt.pending()
    err = capsys.readouterr().err
    assert "Exception ignored" not in err and "Traceback" not in err and "next step" not in err


def test_a_swallowed_ctrl_c_keeps_the_previous_output(tmp_path):
    """Output files are renamed into place only if no Ctrl-C is pending: all old files stay."""
    from crossval.foundations import interrupt
    from crossval.report.builder import write_atomically

    old = {tmp_path / "results.json": "old json", tmp_path / "index.html": "old html"}
    for path, text in old.items():
        path.write_text(text)
    with interrupt.latched():
        _InterruptsWhenCollected()
        with pytest.raises(KeyboardInterrupt):
            write_atomically({path: "new" for path in old})
    assert {p: p.read_text() for p in old} == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.html", "results.json"]


def test_an_error_a_ctrl_c_caused_is_reported_as_the_ctrl_c(monkeypatch, capsys):
    """A SIGINT inside a C extension's import can surface as another exception (ImportError
    "initialization failed"); once the latch holds a SIGINT, main reports the interrupt: one
    line, status 130, no traceback. Without a SIGINT the same error is not hidden."""
    def interrupted_import(args):
        _InterruptsWhenCollected()
        raise ImportError("initialization failed")

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args",
                        lambda self, argv=None: argparse.Namespace(func=interrupted_import))
    assert cli.main([]) == 130
    assert capsys.readouterr().err.splitlines() == [INTERRUPTED]

    def plain_error(args):
        raise ImportError("initialization failed")

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args",
                        lambda self, argv=None: argparse.Namespace(func=plain_error))
    with pytest.raises(ImportError):
        cli.main([])


def test_outside_the_latch_sigint_is_pythons_own():
    from crossval.foundations import interrupt

    before, hook = signal.getsignal(signal.SIGINT), sys.unraisablehook
    with interrupt.latched():
        assert signal.getsignal(signal.SIGINT) is not before and sys.unraisablehook is not hook
    assert signal.getsignal(signal.SIGINT) is before and sys.unraisablehook is hook


# -- --quick, the printed summary, progress ---------------------------------------------------
def test_quick_run_has_its_own_folder_and_prints_one_line_per_area(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "reports").mkdir()
    (tmp_path / "reports" / "index.html").write_text("the full report")
    code = cli.main(["run", "--quick", "--engines", "pinocchio", "--scenarios", "free_slow"])
    assert code == 0
    assert (tmp_path / "reports" / "index.html").read_text() == "the full report"
    assert sorted(p.name for p in (tmp_path / "reports" / "quick").iterdir()) == [
        "index.html", "results.json"]
    import json

    res = json.loads((tmp_path / "reports" / "quick" / "results.json").read_text())
    assert res["options"]["quick"] is True and res["options"]["n_configs"] == 20
    assert res["matrices"]["n_configs"] == 20
    html = (tmp_path / "reports" / "quick" / "index.html").read_text()
    assert 'id="quick-note"' in html and "20 configurations" in html
    out = capsys.readouterr().out.splitlines()
    areas = list(res["summary"]["areas"])
    assert out[:len(areas)] == [f"{a}: {v['passed']} passed, {v['failed']} failed"
                                for a, v in res["summary"]["areas"].items()]


def test_export_reports_progress_for_every_step(tmp_path):
    export = importlib.import_module("crossval.oracle.export")

    calls = []
    files = export.export(tmp_path / "oracle", quick=True, scenarios=["free_slow", "paper_free"],
                          progress=lambda *c: calls.append(c), jobs=1)
    assert calls == [("matrices at the configurations", 0, 3), ("scenarios (2)", 1, 3),
                     ("scenario paper_free", 2, 3), ("scenario free_slow", 3, 3),
                     ("done", 3, 3)]  # in SCENARIOS order, each after it is done
    calls.clear()  # two processes: each scenario once, in the order they finish
    export.export(tmp_path / "oracle2", quick=True, scenarios=["free_slow", "paper_free"],
                  progress=lambda *c: calls.append(c), jobs=2)
    assert calls[:2] == [("matrices at the configurations", 0, 3), ("scenarios (2)", 1, 3)]
    assert sorted(calls[2:4]) == [("scenario free_slow", 2, 3), ("scenario paper_free", 3, 3)] \
        or sorted(calls[2:4]) == [("scenario free_slow", 3, 3), ("scenario paper_free", 2, 3)]
    assert calls[4:] == [("done", 3, 3)]
    for name in ("oracle.json", "trajectories/free_slow.csv"):
        assert (tmp_path / "oracle" / name).read_bytes() == (tmp_path / "oracle2" / name).read_bytes()
    assert {p.name for p in files} == {"oracle.json", "oracle.schema.json", "free_slow.csv",
                                       "paper_free.csv"}


def test_a_closed_output_pipe_stops_quietly(tmp_path):
    """``crossval ... | head``: the reader goes away before crossval writes; crossval stops with
    no traceback: a comparison with 128 + SIGPIPE, the help (argparse's own exit) with 0 or
    that."""
    results = tmp_path / "results.json"
    results.write_text('{"checks": [], "schema_version": "1.1"}')
    for args in (["--help"], ["compare", str(results), str(results)]):
        proc = subprocess.Popen([sys.executable, "-m", "crossval.cli", *args], cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        proc.stdout.close()  # the reader is gone before anything is written
        err = proc.stderr.read().decode()
        proc.stderr.close()
        expected = (0, cli.CLOSED_PIPE) if args == ["--help"] else (cli.CLOSED_PIPE,)
        assert proc.wait(timeout=120) in expected, (args, err)
        assert "Traceback" not in err and "BrokenPipe" not in err, err
