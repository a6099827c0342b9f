"""Compiled code built on first use: a C or C++ source compiled by the machine's compiler into a
per-user cache, once per source text, compiler and flags, and loaded with ctypes.

* The cache folder is ``$CROSSVAL_CACHE_DIR`` if set, else ``~/.cache/crossval/native``; each
  build lives in ``<name>-<hash>/``, the hash over the source, the command and the compiler's
  ``--version``, so that a changed source or compiler builds anew and an unchanged one is
  reused by every process (a file lock makes concurrent processes, such as pytest-xdist
  workers or a run's process pool, build once; the library is compiled to a temporary name and
  renamed into place).
* ``CROSSVAL_NATIVE`` chooses: ``auto`` (the default: use the compiled code where it builds,
  else the Python code, with the reason recorded by the caller), ``0`` (always the Python
  code), ``require`` (an unavailable build is an error).
* Nothing here changes a number: each caller's compiled code is tested against its Python
  code (bit for bit where the arithmetic is the same).
"""

from __future__ import annotations

import ctypes
import fcntl
import functools
import hashlib
import os
import subprocess
import sys
import threading
from pathlib import Path

from crossval.errors import NativeUnavailable, ParameterError

CACHE_ENV = "CROSSVAL_CACHE_DIR"
SWITCH_ENV = "CROSSVAL_NATIVE"
MODES = ("auto", "0", "require")
#: Seconds a build may take before it is abandoned (the C++ build against Pinocchio's headers
#: takes about 50 s on a 2-core machine).
BUILD_TIMEOUT_S = 900


def mode() -> str:
    """``CROSSVAL_NATIVE`` (auto, 0 or require; ParameterError naming the variable otherwise)."""
    value = os.environ.get(SWITCH_ENV, "auto").strip() or "auto"
    if value not in MODES:
        raise ParameterError(f"{SWITCH_ENV}: {value!r} must be one of {', '.join(MODES)}")
    return value


def cache_dir() -> Path:
    env = os.environ.get(CACHE_ENV)
    return Path(env) if env else Path.home() / ".cache" / "crossval" / "native"


@functools.cache
def compiler_version(compiler: str) -> str:
    """``compiler --version``'s output (NativeUnavailable when it cannot run)."""
    try:
        r = subprocess.run([compiler, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise NativeUnavailable(f"compiler {compiler!r} cannot run ({exc})") from None
    if r.returncode != 0:
        raise NativeUnavailable(f"compiler {compiler!r} --version failed: "
                                f"{_first_line(r.stderr or r.stdout)}")
    return r.stdout


def _first_line(text: str) -> str:
    for line in text.splitlines():  # a compiler's "file:line: error: ..." or the linker's
        if "error" in line.lower() or "ld:" in line:
            return line.strip()[:300]
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[0] if lines else "(no output)"


def build(name: str, source: str, command: list[str], suffix: str = ".c",
          announce: str | None = None) -> Path:
    """The shared library of ``source``, compiled by ``command`` (the compiler first, then its
    flags; ``{src}`` and ``{out}`` stand for the file names) unless the cache has it.
    ``announce``: a line printed on stderr just before this process compiles (never when the
    cache has the library, nor in a process that waited while another one built it).
    Raises NativeUnavailable with a one-line reason (the compiler's first error line)."""
    version = compiler_version(command[0])
    key = hashlib.sha256("\0".join([source, *command, version]).encode()).hexdigest()[:16]
    folder = cache_dir() / f"{name}-{key}"
    lib = folder / f"{name}.so"
    if lib.exists():
        return lib
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with open(folder / ".lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if lib.exists():  # another process built it while this one waited
                return lib
            src = folder / f"{name}{suffix}"
            tmp = folder / f"{name}.so.{os.getpid()}.{threading.get_ident()}.tmp"
            src.write_text(source)
            cmd = [a.format(src=str(src), out=str(tmp)) for a in command]
            if announce:
                print(announce, file=sys.stderr, flush=True)
            try:
                r = subprocess.run(cmd, capture_output=True, text=True, timeout=BUILD_TIMEOUT_S)
                if r.returncode != 0 or not tmp.is_file():
                    raise NativeUnavailable(f"{name}: {command[0]} failed: "
                                            f"{_first_line(r.stderr + r.stdout)}")
                os.replace(tmp, lib)
            finally:  # nothing half-built is left, whatever happens (a failure, an interrupt)
                tmp.unlink(missing_ok=True)
    except OSError as exc:
        raise NativeUnavailable(f"{name}: cannot build in {folder} ({exc})") from None
    except subprocess.TimeoutExpired:
        raise NativeUnavailable(f"{name}: the build took over {BUILD_TIMEOUT_S} s") from None
    return lib


_LOADED: dict[Path, ctypes.CDLL] = {}


def load(name: str, source: str, command: list[str], suffix: str = ".c") -> ctypes.CDLL:
    """The loaded library (:func:`build`, once per process)."""
    lib = build(name, source, command, suffix)
    if lib not in _LOADED:
        try:
            _LOADED[lib] = ctypes.CDLL(str(lib))
        except OSError as exc:
            raise NativeUnavailable(f"{name}: {lib} does not load ({exc})") from None
    return _LOADED[lib]
