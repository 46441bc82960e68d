"""How a study runs many independent scenes on one machine: worker processes.

Two engines run the studies, each for what it does best:

* :func:`local_pool` (this module): a pool of worker processes on this
  machine for the cost ladder and the paper's report, whose runs are timed
  (each task runs in the main thread of its own process, where the ladder's
  wall-time guard works, with nothing else in the process to disturb the
  clock) or few;
* Dask (:mod:`runtime.studies.sweep`): the parameter sweeps, which may be
  large enough for a cluster of machines and must survive a lost worker.

The rules every worker follows are the same for both (:func:`worker_setup`):
BLAS and OpenMP pinned to one thread (the linear algebra is small and dense),
and the terminal's stop signals ignored, so that Ctrl-C reaches the parent
alone: the parent stops the workers (:func:`local_pool` terminates them when
its block is left by an exception, a stop signal included) and no traceback
of a child reaches the terminal.
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing as mp
import signal

from ..plumbing.signals import STOP_SIGNALS
from ..plumbing.threads import limit_blas_threads

__all__ = ["local_pool", "worker_setup", "run_tasks"]

#: Seconds the parent waits for terminated workers to exit.
STOP_WAIT = 5.0


def worker_setup() -> None:
    """What a worker process does before its first task: ignore the terminal's stop
    signals (the parent handles them) and pin BLAS threads."""
    for s in STOP_SIGNALS:
        signal.signal(s, signal.SIG_IGN)
    limit_blas_threads()


@contextlib.contextmanager
def local_pool(jobs: int):
    """A :class:`concurrent.futures.Executor` of ``jobs`` worker processes.

    Workers are forked where the platform can (no re-import of the caller's
    main module, kernels already loaded), else spawned, and run
    :func:`worker_setup`.  Leaving the block normally waits for the tasks;
    leaving it by an exception (a stop signal's ``Interrupted`` or
    ``KeyboardInterrupt`` included) cancels the pending tasks and terminates
    the workers at once, so the caller can exit within seconds."""
    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    pool = cf.ProcessPoolExecutor(max_workers=max(1, int(jobs)), mp_context=mp.get_context(method),
                                  initializer=worker_setup)
    try:
        yield pool
    except BaseException:
        _stop(pool)
        raise
    pool.shutdown(wait=True)


def _stop(pool: cf.ProcessPoolExecutor) -> None:
    """Cancel what has not started and end the running workers (their results are lost anyway)."""
    procs = list(getattr(pool, "_processes", {}).values())     # the executor keeps no public list
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(STOP_WAIT)
        if p.is_alive():
            p.kill()


def run_tasks(fn, tasks, jobs: int, on_result=None) -> list:
    """``[fn(t) for t in tasks]``, ``jobs`` at a time in worker processes (in this
    process when ``jobs <= 1``); ``on_result(index, value)`` is called as each
    finishes (in completion order).  Returns the values in task order."""
    tasks = list(tasks)
    out = [None] * len(tasks)
    if jobs <= 1 or len(tasks) <= 1:
        for i, t in enumerate(tasks):
            out[i] = fn(t)
            if on_result:
                on_result(i, out[i])
        return out
    with local_pool(min(jobs, len(tasks))) as pool:
        futures = {pool.submit(fn, t): i for i, t in enumerate(tasks)}
        for f in cf.as_completed(futures):
            i = futures[f]
            out[i] = f.result()
            if on_result:
                on_result(i, out[i])
    return out
