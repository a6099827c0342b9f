"""Ctrl-C that is never lost: a SIGINT latch for the command line.

Python turns SIGINT into a KeyboardInterrupt raised wherever the main thread happens to be. When
that is inside a weakref callback, a ``__del__`` or a garbage-collector finalizer, Python cannot
propagate it: it prints "Exception ignored in ..." with a traceback and carries on, and the
command would run to its end as if Ctrl-C had never been pressed. :func:`latched` installs a
SIGINT handler that records the interrupt before it raises, silences Python's report of an
interrupt it swallowed (``sys.unraisablehook``), and :func:`check` raises it again at the next
safe point (every progress step, the pool's wait loop, and before output files are renamed into
place), so the command still stops with one line and the previous output intact.

    with latched():
        ...            # long work; check() at safe points
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading

_pending = False
#: How many latched() blocks are running (main thread): check() raises only inside one.
_active = 0


def _on_sigint(signum, frame) -> None:
    global _pending
    _pending = True
    raise KeyboardInterrupt


def _quiet_unraisable(previous):
    def hook(unraisable) -> None:
        if unraisable.exc_type is not None and issubclass(unraisable.exc_type, KeyboardInterrupt):
            return  # recorded by the handler; check() raises it at the next safe point
        previous(unraisable)

    return hook


def pending() -> bool:
    """Whether a SIGINT arrived under the last :func:`latched` block (reset when the next one
    starts)."""
    return _pending


def check() -> None:
    """Raise KeyboardInterrupt if a SIGINT arrived under the :func:`latched` block now running
    (it may have been swallowed where it was raised). Outside a block it does nothing: an
    interrupt latched by an earlier block was that block's caller's to report (``pending()``
    still says so), not a reason to stop later work in the same process."""
    if _pending and _active:
        raise KeyboardInterrupt


@contextlib.contextmanager
def latched():
    """Run the block with the latching SIGINT handler (main thread only; elsewhere, and
    outside the block, SIGINT behaves as Python's default)."""
    global _pending, _active
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _pending = False
    old_handler = signal.signal(signal.SIGINT, _on_sigint)
    old_hook = sys.unraisablehook
    sys.unraisablehook = _quiet_unraisable(old_hook)
    _active += 1
    try:
        yield
    finally:  # pending() stays readable after the block (the caller reports the interrupt)
        _active -= 1
        signal.signal(signal.SIGINT, old_handler)
        sys.unraisablehook = old_hook


def _record_sigint(signum, frame) -> None:
    global _pending
    _pending = True


@contextlib.contextmanager
def deferred():
    """Under :func:`latched`, a SIGINT inside the block is recorded, not raised, and raised at
    its end: for an extension module's initialisation (an engine package's import), which
    reports an exception raised inside it on stderr before it fails. Elsewhere the block runs
    as it is."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not _on_sigint):
        yield
        return
    signal.signal(signal.SIGINT, _record_sigint)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, _on_sigint)
    check()
