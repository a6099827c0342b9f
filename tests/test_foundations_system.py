"""crossval/foundations' process-level code: native builds (a real compiler behind a wrapper
script that the test controls), worker pools, output folders and their locks. Each against the
docstrings' stated behaviour.

Used by the mutation run of the package (mutation_testing/packages.toml)."""

import concurrent.futures
import ctypes
import ctypes.util
import fcntl
import os
import re
import shutil
import signal
import stat
import time

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from crossval.errors import NativeUnavailable, ParameterError
from crossval.foundations import native, outputs, workers

CC = shutil.which("cc") or shutil.which("gcc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler on this machine")

#: A compiler wrapper: ``--version`` answers itself; a build logs its arguments and does what
#: the file $FAKECC_MODE says (ok: run the real compiler; fail: print an error, exit 1; dirty:
#: write the output and exit 1; garbage: write a file that is no library and exit 0; slow:
#: sleep).
WRAPPER = """#!/bin/sh
if [ "$1" = "--version" ]; then echo "fakecc 1.0 ($FAKECC_VERSION)"; exit 0; fi
echo "$@" >> "$FAKECC_LOG"
out=""; prev=""
for a in "$@"; do [ "$prev" = "-o" ] && out="$a"; prev="$a"; done
case "$(cat "$FAKECC_MODE")" in
  fail) echo "note: first" >&2; echo "x.c:1:1: error: planted" >&2; exit 1 ;;
  dirty) echo built > "$out"; echo "x.c:2:1: error: dirty" >&2; exit 1 ;;
  garbage) echo "not a library" > "$out"; exit 0 ;;
  slow) exec sleep 3 ;;
esac
exec {cc} "$@"
"""
C_SOURCE = "int f(void) { return 41 + 1; }\n"
CPP_SOURCE = 'extern "C" int f(void) { return static_cast<int>(7); }\n'


@pytest.fixture
def fakecc(tmp_path, monkeypatch):
    """(compiler path, a function setting its mode, the log path), the cache in tmp_path."""
    cc = tmp_path / "bin" / "fakecc"
    cc.parent.mkdir()
    cc.write_text(WRAPPER.replace("{cc}", CC or "cc"))
    cc.chmod(cc.stat().st_mode | stat.S_IEXEC)
    mode, log = tmp_path / "mode", tmp_path / "log"
    mode.write_text("ok")
    monkeypatch.setenv("FAKECC_MODE", str(mode))
    monkeypatch.setenv("FAKECC_LOG", str(log))
    monkeypatch.setenv("FAKECC_VERSION", "a")
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path / "cache" / "deep"))
    return str(cc), mode.write_text, log


def _cmd(cc):
    return [cc, "-shared", "-fPIC", "-o", "{out}", "{src}"]


@needs_cc
def test_build_compiles_once_into_a_keyed_folder(fakecc, capsys):
    cc, set_mode, log = fakecc
    lib = native.build("t", C_SOURCE, _cmd(cc), announce="compiling t")
    folder = lib.parent
    assert lib.name == "t.so" and folder.parent == native.cache_dir()
    assert re.fullmatch(r"t-[0-9a-f]{16}", folder.name)
    assert sorted(p.name for p in folder.iterdir()) == [".lock", "t.c", "t.so"]
    assert (folder / "t.c").read_text() == C_SOURCE
    args = log.read_text().split()
    assert args[:3] == ["-shared", "-fPIC", "-o"] and args[4] == str(folder / "t.c")
    assert args[3].startswith(str(folder / f"t.so.{os.getpid()}.")) and args[3].endswith(".tmp")
    assert ctypes.CDLL(str(lib)).f() == 42
    assert capsys.readouterr() == ("", "compiling t\n")
    # the cache has it: no compiler run, no announcement
    assert native.build("t", C_SOURCE, _cmd(cc), announce="compiling t") == lib
    assert len(log.read_text().splitlines()) == 1 and capsys.readouterr().err == ""


@needs_cc
def test_build_key_changes_with_source_command_and_compiler(fakecc, monkeypatch):
    cc, _, _ = fakecc
    base = native.build("k", C_SOURCE, _cmd(cc)).parent
    other_source = native.build("k", C_SOURCE + "\n", _cmd(cc)).parent
    other_cmd = native.build("k", C_SOURCE, _cmd(cc) + ["-O1"]).parent
    monkeypatch.setattr(native, "compiler_version", lambda compiler: "another version")
    other_version = native.build("k", C_SOURCE, _cmd(cc)).parent
    assert len({base, other_source, other_cmd, other_version}) == 4


@needs_cc
def test_failed_build_says_why_and_leaves_nothing_half_built(fakecc):
    cc, set_mode, _ = fakecc
    set_mode("fail")
    with pytest.raises(NativeUnavailable) as err:
        native.build("t", C_SOURCE, _cmd(cc))
    assert str(err.value) == f"t: {cc} failed: x.c:1:1: error: planted"
    folder = next(native.cache_dir().iterdir())
    assert sorted(p.name for p in folder.iterdir()) == [".lock", "t.c"]
    set_mode("dirty")  # exits 1 after writing its output: still a failure
    with pytest.raises(NativeUnavailable, match=r"^t: .* failed: x\.c:2:1: error: dirty$"):
        native.build("t", C_SOURCE, _cmd(cc))
    assert sorted(p.name for p in folder.iterdir()) == [".lock", "t.c"]
    set_mode("ok")  # the folder exists from the failed attempts
    assert native.build("t", C_SOURCE, _cmd(cc)).parent == folder


@needs_cc
def test_build_errors_for_an_unusable_cache_and_a_hung_compiler(fakecc, tmp_path, monkeypatch):
    cc, set_mode, _ = fakecc
    (tmp_path / "file").write_text("")
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path / "file" / "cache"))
    with pytest.raises(NativeUnavailable, match=r"^t: cannot build in .*/file/cache/t-[0-9a-f]{16} "
                                                r"\(\[Errno 20\] Not a directory"):
        native.build("t", C_SOURCE, _cmd(cc))
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path / "c2"))
    monkeypatch.setattr(native, "BUILD_TIMEOUT_S", 0.3)
    set_mode("slow")
    t0 = time.monotonic()
    with pytest.raises(NativeUnavailable) as err:
        native.build("t", C_SOURCE, _cmd(cc))
    assert str(err.value) == "t: the build took over 0.3 s"
    assert time.monotonic() - t0 < 2.5


@needs_cc
def test_load_passes_the_suffix_and_loads_once(fakecc):
    cc, set_mode, _ = fakecc
    lib = native.load("p", CPP_SOURCE, _cmd(cc), suffix=".cpp")
    assert lib.f() == 7
    assert native.load("p", CPP_SOURCE, _cmd(cc), suffix=".cpp") is lib
    c_lib = native.load("c", C_SOURCE, _cmd(cc))  # the default suffix: compiled as C
    assert c_lib.f() == 42
    set_mode("garbage")
    with pytest.raises(NativeUnavailable, match=r"^g: .*/g\.so does not load \(.+\)$"):
        native.load("g", C_SOURCE, _cmd(cc))


def test_first_line_picks_the_error():
    assert native._first_line("note: a\n  x.c:3: Error: bad \nmore error") == "x.c:3: Error: bad"
    assert native._first_line("a\n/usr/bin/ld: cannot find -lq\n") == "/usr/bin/ld: cannot find -lq"
    assert native._first_line("\n  first  \n second\n") == "first"
    assert native._first_line("") == "(no output)"
    assert native._first_line("error " + "x" * 400) == ("error " + "x" * 400)[:300]


def test_mode_and_cache_dir_read_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(native.SWITCH_ENV, "  ")
    assert native.mode() == "auto"
    monkeypatch.setenv(native.SWITCH_ENV, "yes")
    with pytest.raises(ParameterError) as err:
        native.mode()
    assert str(err.value) == "CROSSVAL_NATIVE: 'yes' must be one of auto, 0, require"
    monkeypatch.delenv(native.CACHE_ENV, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert native.cache_dir() == tmp_path / ".cache" / "crossval" / "native"
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path / "here"))
    assert native.cache_dir() == tmp_path / "here"


# -- workers -----------------------------------------------------------------------------------
def _blas_threads():
    return {lib["prefix"]: lib["num_threads"] for lib in threadpool_info()
            if lib["user_api"] == "blas"}


def _openmp_threads():
    return {lib["prefix"]: lib["num_threads"] for lib in threadpool_info()
            if lib["user_api"] == "openmp"}


def test_worker_initializer_ignores_sigint_and_limits_blas_only():
    gomp = ctypes.util.find_library("gomp")
    if gomp:  # an OpenMP runtime in the process: its threads are not the initializer's to limit
        ctypes.CDLL(gomp)
    before_signal = signal.getsignal(signal.SIGINT)
    before = {lib["prefix"]: lib["num_threads"] for lib in threadpool_info()}
    try:
        threadpool_limits(limits=2)
        workers.worker_initializer()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        assert set(_blas_threads().values()) == {1}
        assert set(_openmp_threads().values()) <= {2}
        assert not gomp or _openmp_threads()
    finally:
        signal.signal(signal.SIGINT, before_signal)
        threadpool_limits(limits=before)


def _exited(p) -> bool:
    """Whether the pool's worker process has exited: its sentinel (a pipe the child holds
    open) is ready. ``is_alive()`` cannot tell: the pool's manager thread may reap the child
    first, and then ``is_alive()`` stays True and ``exitcode`` None."""
    from multiprocessing.connection import wait

    return bool(wait([p.sentinel], timeout=1.0))


def _sleep(s):
    time.sleep(s)
    return s


def test_terminate_stops_running_workers_and_cancels_pending_jobs():
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=1)
    futures = [pool.submit(_sleep, 30) for _ in range(6)]
    procs = []
    for _ in range(200):  # until the worker runs the first job
        procs = list(pool._processes.values())
        if procs and futures[0].running():
            break
        time.sleep(0.05)
    t0 = time.monotonic()
    workers.terminate(pool)
    assert time.monotonic() - t0 < 10
    assert procs and all(_exited(p) for p in procs)
    for _ in range(200):  # the pool's manager thread settles the futures
        if all(f.done() for f in futures):
            break
        time.sleep(0.05)
    assert all(f.cancelled() for f in futures[3:])


def _deaf_sleep(s):
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    time.sleep(s)
    return s


def test_terminate_kills_a_worker_that_ignores_sigterm():
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=1)
    future = pool.submit(_deaf_sleep, 30)
    procs = []
    for _ in range(200):  # until the worker runs the job (and has set SIGTERM aside)
        procs = list(pool._processes.values())
        if procs and future.running():
            break
        time.sleep(0.05)
    time.sleep(0.2)
    t0 = time.monotonic()
    workers.terminate(pool)
    assert 1.9 < time.monotonic() - t0 < 10  # the 2-s grace, then SIGKILL
    assert procs and all(_exited(p) for p in procs)  # SIGTERM ignored: gone by SIGKILL only


def test_terminate_of_a_pool_without_processes():
    calls = []

    class Pool:
        _processes = None

        def shutdown(self, **kw):
            calls.append(kw)

    class Bare:  # no process table at all
        def shutdown(self, **kw):
            calls.append(kw)

    workers.terminate(Pool())
    workers.terminate(Bare())
    assert calls == [{"wait": False, "cancel_futures": True}] * 2


# -- outputs -----------------------------------------------------------------------------------
def test_writable_folder_creates_and_probes(tmp_path, monkeypatch):
    probes = []
    real_unlink = os.unlink
    monkeypatch.setattr(outputs.os, "unlink", lambda p: (probes.append(p), real_unlink(p)))
    got = outputs.writable_folder(tmp_path / "a" / "b", "--out")
    assert got == tmp_path / "a" / "b" and got.is_dir()
    assert len(probes) == 1 and os.path.dirname(probes[0]) == str(got)
    assert os.path.basename(probes[0]).startswith(".crossval-probe-")
    assert list(got.iterdir()) == []


def test_writable_folder_messages(tmp_path, monkeypatch):
    f = tmp_path / "f"
    f.write_text("")
    with pytest.raises(ParameterError) as err:
        outputs.writable_folder(f, "--out")
    assert str(err.value) == f"--out: cannot write to {f} (it exists and is not a folder)"
    with pytest.raises(ParameterError) as err:
        outputs.writable_folder(f / "sub", "--out")
    assert str(err.value) == f"--out: cannot write to {f / 'sub'} (Not a directory)"

    def bare(*a, **k):
        raise OSError()

    monkeypatch.setattr(outputs.tempfile, "mkstemp", bare)
    with pytest.raises(ParameterError) as err:
        outputs.writable_folder(tmp_path / "g", "--out")
    assert str(err.value) == f"--out: cannot write to {tmp_path / 'g'} (OSError)"
    monkeypatch.setattr(type(tmp_path), "mkdir", bare)
    with pytest.raises(ParameterError) as err:
        outputs.writable_folder(tmp_path / "h", "--out")
    assert str(err.value) == f"--out: cannot write to {tmp_path / 'h'} (OSError)"


def test_folder_lock_names_the_holder(tmp_path):
    with outputs.folder_lock(tmp_path, "--out"):
        with pytest.raises(ParameterError) as err:
            with outputs.folder_lock(tmp_path, "--out"):
                pass
    assert str(err.value) == f"--out {tmp_path}: in use by another crossval run (pid {os.getpid()})"
    # a holder that has not written its pid yet
    fd = os.open(tmp_path / outputs.LOCK_NAME, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        with pytest.raises(ParameterError, match=r"\(pid \?\)$"):
            with outputs.folder_lock(tmp_path, "--out"):
                pass
    finally:
        os.close(fd)
    # a lock file holding bytes that are no text (not crossval's): still "?", not an error
    fd = os.open(tmp_path / outputs.LOCK_NAME, os.O_RDWR | os.O_CREAT)
    try:
        os.write(fd, b"\xff\xfe12\n")
        fcntl.flock(fd, fcntl.LOCK_EX)
        with pytest.raises(ParameterError, match=r"\(pid \?\)$"):
            with outputs.folder_lock(tmp_path, "--out"):
                pass
    finally:
        os.close(fd)


def test_close_inherited_closes_every_held_descriptor():
    live = os.open(os.devnull, os.O_RDONLY)
    gone = os.open(os.devnull, os.O_RDONLY)
    os.close(gone)
    outputs._HELD_FDS.update({live, gone})
    outputs._close_inherited()
    assert not outputs._HELD_FDS
    with pytest.raises(OSError):
        os.fstat(live)
