"""Pin BLAS/OpenMP to one thread; count the cores for work split over
independent problems (kernel prebuild, cost ladder jobs, modal sweeps).

The linear algebra here is small and dense ((J+1) x (J+1) with J <= 144);
on a 2-core machine a multi-threaded BLAS spends more time waking threads
than computing.  ``ROTPLATE_THREADS`` overrides the count.
"""
from __future__ import annotations

import os
import sys

from . import environment

_DONE = False


def limit_blas_threads(n: int | None = None) -> int:
    """Pin BLAS and OpenMP to a few threads in this process (the command line and the
    study workers do; a library user may).

    The linear algebra here is small and dense; on a 2-core machine a
    multi-threaded BLAS spends more time waking threads than computing.

    Parameters
    ----------
    n : int, optional
        Threads (default ``$ROTPLATE_THREADS`` or 1).

    Returns
    -------
    int
        The thread count set.
    """
    global _DONE
    n = environment.threads() or n or 1
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, str(n))
    # the variables reach a BLAS loaded later; threadpoolctl (its import and a scan of the
    # loaded libraries) only for one already loaded, which needs NumPy in this process
    if not _DONE and "numpy" in sys.modules:
        try:
            from threadpoolctl import threadpool_limits
            threadpool_limits(n)
        except ImportError:  # threadpoolctl is a dependency; environment variables still apply
            pass
        _DONE = True
    return n


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity; ``os.cpu_count()`` where
    affinity is not available)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def worker_threads() -> int:
    """Threads for work that is split over independent problems, each solved with
    single-threaded BLAS (e.g. a stack of small eigenproblems; NumPy's LAPACK
    calls release the GIL): ``$ROTPLATE_WORKERS`` or the usable cores."""
    return environment.workers() or usable_cores()
