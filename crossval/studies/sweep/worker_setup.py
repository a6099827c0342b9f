"""Set-up of each Dask worker process of ``crossval sweep``'s LocalCluster (a Dask preload,
``distributed.worker.preload``): SIGINT ignored in the worker.

A terminal's Ctrl-C goes to every process of its group, the workers included; the sweep's own
process handles it (one line, the cluster closed, the workers stopped), and a worker that
raised KeyboardInterrupt too would print Dask's tracebacks.
"""

from __future__ import annotations

import signal
import threading


def dask_setup(worker) -> None:
    """Called by Dask in each worker process as it starts."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
