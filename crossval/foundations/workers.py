"""How crossval's worker processes start and stop, and its one-BLAS-thread rule.

**One BLAS thread** (:func:`single_thread_blas`, :func:`worker_initializer`). crossval's
arithmetic is thousands of tiny linear-algebra calls (3 x 3 eigenproblems, 10 x 10 solves,
optimiser steps on a few variables). The OpenBLAS libraries bundled with numpy and scipy hand
even such calls to their thread pools, whose hand-offs cost far more than the arithmetic
(most of all on a busy machine). The processes crossval starts are the parallelism it uses (its process pools,
Dask workers); BLAS threads inside them only compete with those. The limit is set with
threadpoolctl (the libraries' own ``*_set_num_threads`` entry points). Numbers may differ at
rounding level only (a kernel may sum in another order).

**Pools** (:func:`worker_initializer`, :func:`terminate`): Ctrl-C is the parent's to handle
(a worker would print a traceback), and a failed job or Ctrl-C stops the workers at once
rather than after their jobs.
"""

from __future__ import annotations

import contextlib
import signal

from threadpoolctl import threadpool_limits


@contextlib.contextmanager
def single_thread_blas():
    """Run the block with one BLAS thread in every loaded BLAS library (restored after)."""
    with threadpool_limits(limits=1, user_api="blas"):
        yield


def worker_initializer() -> None:
    """Pool initializer: SIGINT ignored (the parent handles Ctrl-C), one BLAS thread."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threadpool_limits(limits=1, user_api="blas")


def terminate(pool) -> None:
    """Stop a concurrent.futures process pool at once: pending jobs cancelled, running ones
    terminated (SIGTERM), and any still alive 2 s later killed (SIGKILL) and waited for
    (Python 3.11 has no public terminate_workers; the pool's process table is read)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(2.0)
    for p in procs:
        if p.is_alive():
            p.kill()
            p.join(2.0)
