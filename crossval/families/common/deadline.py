"""The per-case wall-clock limit: a watchdog thread that raises :class:`CaseTimeout` in the
task's thread (signal.alarm cannot be used in a Dask worker's executor thread)."""

from __future__ import annotations

import contextlib
import ctypes
import threading

#: Default wall-clock limit per case (s).
DEFAULT_TIMEOUT = 300.0


class CaseTimeout(BaseException):
    """Raised inside a task whose wall-clock limit has passed (a BaseException, so that an
    engine's own ``except Exception`` cannot swallow it)."""


class Deadline:
    """Raise CaseTimeout in the calling thread once ``seconds`` have passed (context manager;
    None or <= 0 = no limit).

    A watchdog thread calls PyThreadState_SetAsyncExc on the task's thread. The exception arrives
    at the next Python bytecode, and every engine loop returns to Python at least once per step,
    so this works in a Dask worker's executor thread. An exception delivered inside a callback
    that swallows it (a gc callback, a __del__) is lost, so the watchdog raises it again every
    ``REARM_S`` until the block exits. The exit clears any exception still pending, under the
    same lock, so nothing fires after the block; a CaseTimeout re-armed while the exit itself runs
(before it holds the lock) is absorbed there and the exit done again.

    ``on_fire``: called once (from the watchdog thread) when the limit passes, so that someone
    else can tell a task that never returns from C code (``crossval.studies.sweep.cluster``); its errors are ignored.
    """

    REARM_S = 0.05

    def __init__(self, seconds: float | None, on_fire=None):
        self.seconds = seconds
        self.on_fire = on_fire
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._entered = threading.Event()
        self.fired = False

    def _raise_in_task(self, exc) -> None:
        ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._tid),
                                                   ctypes.py_object(exc) if exc else None)

    def _watch(self) -> None:
        self._entered.wait()  # the clock starts once the block is entered (see __enter__)
        if self._done.wait(self.seconds):
            return
        if self.on_fire is not None:
            with contextlib.suppress(Exception):  # a notice only: the timeout fires regardless
                self.on_fire()
        while True:
            with self._lock:
                if self._done.is_set():
                    return
                self.fired = True
                self._raise_in_task(CaseTimeout)
            if self._done.wait(self.REARM_S):
                return

    def __enter__(self):
        self._tid = threading.get_ident()
        self._thread = None
        if self.seconds is not None and self.seconds > 0:
            self._thread = threading.Thread(target=self._watch, daemon=True,
                                            name="crossval-sweep-deadline")
            self._thread.start()
            # only now may the watchdog fire: an exception raised inside __enter__ would skip
            # __exit__ and leave the watchdog re-arming after the block, anywhere
            self._entered.set()
        return self

    def __exit__(self, *exc) -> bool:
        while True:
            try:
                with self._lock:
                    self._done.set()
                    if self.fired:  # clear an exception not delivered yet
                        self._raise_in_task(None)
                return False
            except CaseTimeout:  # re-armed before the block could end: end it again, or the
                continue         # watchdog would keep raising after the block, anywhere
