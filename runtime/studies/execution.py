"""How a study runs many independent tasks on one machine: worker processes.

Two engines run the studies, each for what it does best:

* :func:`run_tasks` (this module): worker processes on this machine for the
  cost ladder and the paper's report, whose runs are timed (each task runs in
  the main thread of its own process, where the ladder's wall-time guard
  works, with nothing else in the process to disturb the clock) or few;
* Dask (:mod:`runtime.studies.sweep`): the parameter sweeps, which may be
  large enough for a cluster of machines and must survive a lost worker.

Stop signals (Ctrl-C, SIGTERM, SIGHUP) are handled once, by the parent:

* every worker (:func:`worker_setup`) runs in a process group of its own, so
  the terminal's Ctrl-C (sent to the foreground group) reaches neither the
  worker nor the compiler it may be running, and ignores the stop signals
  anyway; BLAS and OpenMP are pinned to one thread (the linear algebra is
  small and dense);
* while the workers run, the parent only waits, and a stop signal only sets
  a flag (:func:`runtime.plumbing.signals.stop_requests`) that it looks at
  every ``POLL`` seconds; nothing is raised inside the executor's machinery,
  which an exception at an arbitrary point can leave with a lock held (the
  process then hangs at exit);
* on a stop the parent kills every worker's process group (the worker and a
  compiler it started) and raises :class:`~runtime.plumbing.signals.Interrupted`,
  after handing on every result that had finished, so the command can save
  them and exit within a second.

:func:`prepare_kernels` is the first stage of a study: it compiles every
kernel the study's scenes run, in the workers, before anything is run or
timed, so that no run's time (or pilot estimate) contains a compile and a
stop during the compile is handled like any other.
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing as mp
import os
import signal
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from ..plumbing.signals import STOP_SIGNALS, Interrupted, StopFlag, stop_requests
from ..plumbing.threads import limit_blas_threads

__all__ = ["run_tasks", "worker_setup", "prepare_kernels", "KernelStage", "KernelBuild", "EIGENSOLVER", "POLL"]

#: Seconds between two looks of the waiting parent at its stop flag.
POLL = 0.1
#: Seconds the parent waits for a killed worker to be gone.
STOP_WAIT = 5.0
#: The kernel job of the modal eigensolver (:func:`prepare_kernels`).
EIGENSOLVER = "eigensolver"
#: Signals a process of a background group gets when it writes to (reads from)
#: the terminal: ignored, so that a worker's "compiling ..." line is printed, not stopped.
_TERMINAL_IO = tuple(s for s in (getattr(signal, n, None) for n in ("SIGTTOU", "SIGTTIN")) if s is not None)


def worker_setup() -> None:
    """What a worker process does before its first task: leave the terminal's
    process group (a Ctrl-C then reaches the parent alone, not the worker nor a
    compiler it runs), ignore the stop signals and terminal I/O stops, and pin
    BLAS threads."""
    if hasattr(os, "setpgrp"):
        os.setpgrp()
    for s in STOP_SIGNALS + _TERMINAL_IO:
        signal.signal(s, signal.SIG_IGN)
    limit_blas_threads()


def run_tasks(fn, tasks, jobs: int, on_result=None, stop: StopFlag | None = None) -> list:
    """``[fn(t) for t in tasks]`` in ``min(jobs, len(tasks))`` worker processes (at
    least one: the parent only waits, see the module docstring).

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled to the workers) of one task.
    tasks : iterable
        Picklable arguments, one per call.
    jobs : int
        Worker processes at most (one per core is the useful maximum).
    on_result : callable, optional
        ``on_result(index, value)``, called in the parent as each task finishes
        (in completion order).
    stop : StopFlag, optional
        A flag of the caller's to share: a stop signal sets it, and a flag that
        is already set stops the tasks at once.

    Returns
    -------
    list
        The values in task order.

    Raises
    ------
    Interrupted
        A stop signal arrived (or ``stop`` was set): the workers were killed,
        every value that had finished was passed to ``on_result`` first.
    """
    tasks = list(tasks)
    out = [None] * len(tasks)
    with stop_requests(stop) as flag:
        if tasks and not flag:
            with _workers(min(max(1, int(jobs)), len(tasks)), flag) as pool:
                pending = {pool.submit(fn, t): i for i, t in enumerate(tasks)}
                while pending and not flag:
                    done, _ = cf.wait(pending, timeout=POLL, return_when=cf.FIRST_COMPLETED)
                    for f in sorted(done, key=pending.get):
                        i = pending.pop(f)
                        out[i] = f.result()
                        if on_result:
                            on_result(i, out[i])
    if flag:
        raise Interrupted(flag.signum)
    return out


@contextlib.contextmanager
def _workers(n: int, flag: StopFlag):
    """A process pool of ``n`` workers (forked where the platform can: no re-import
    of the caller's main module, kernels already loaded; else spawned), each
    set up by :func:`worker_setup`.  Leaving the block normally shuts it down;
    leaving it with ``flag`` set or by an exception kills the workers."""
    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    before = set(mp.active_children())
    pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context(method), initializer=worker_setup)
    try:
        yield pool
    except BaseException:
        _kill(pool, before)
        raise
    if flag:
        _kill(pool, before)
    else:
        pool.shutdown(wait=True)


def _kill(pool: cf.ProcessPoolExecutor, before: set) -> None:
    """Cancel what has not started and kill the workers with their process groups
    (a compiler a worker runs goes with it; their results are lost anyway)."""
    workers = [p for p in mp.active_children() if p not in before]
    pool.shutdown(wait=False, cancel_futures=True)
    for p in workers:
        _kill_group(p.pid)
    for p in workers:
        p.join(STOP_WAIT)
    pool.shutdown(wait=True)           # the workers are gone: this only joins the executor's threads


def _kill_group(pid: int) -> None:
    """SIGKILL to the process group of worker ``pid`` (to the worker alone when it
    has not left the parent's group yet)."""
    kill = getattr(signal, "SIGKILL", signal.SIGTERM)
    try:
        if hasattr(os, "killpg") and os.getpgid(pid) == pid:
            os.killpg(pid, kill)
        else:
            os.kill(pid, kill)
    except (ProcessLookupError, PermissionError):
        pass


# ---------------------------------------------------------------------------
# The first stage of a study: its kernels, compiled before anything runs
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class KernelBuild:
    """One compiled module a study runs: ``module`` (its name in the kernel cache),
    ``kernel`` (what it is: structure and order, hub motion, the mode count it
    was compiled for or "any mode count"), ``seconds`` (wall time its worker
    took to make it ready [s]) and ``compiled`` (compiled now, not found in the
    cache)."""

    module: str
    kernel: str
    seconds: float
    compiled: bool


@dataclass(frozen=True)
class KernelStage:
    """The kernels a study made ready before it ran anything: ``builds`` (one
    :class:`KernelBuild` per distinct module), ``seconds`` (wall time of the whole
    stage [s]) and ``jobs`` (worker processes)."""

    builds: tuple
    seconds: float
    jobs: int

    @property
    def kernels(self) -> int:
        return len(self.builds)

    @property
    def compiled(self) -> int:
        return sum(1 for b in self.builds if b.compiled)

    def text(self) -> str:
        """One line: how many kernels were compiled and how long the stage took."""
        if not self.compiled:
            return f"kernels: all {self.kernels} were in the kernel cache ({self.seconds:.2g} s)"
        return (f"kernels: compiled {self.compiled} of {self.kernels} in {self.seconds:.1f} s ({self.jobs} "
                f"job{'s' if self.jobs != 1 else ''}; first use, kept in the kernel cache)")

    def as_dict(self) -> dict:
        return {"kernels": self.kernels, "compiled": self.compiled, "seconds": self.seconds, "jobs": self.jobs,
                "builds": [asdict(b) for b in self.builds]}

    @classmethod
    def from_dict(cls, data: dict) -> "KernelStage":
        """The stage of :meth:`as_dict` (a report read back from its JSON)."""
        return cls(tuple(KernelBuild(**b) for b in data["builds"]), data["seconds"], data["jobs"])


def prepare_kernels(scenes, jobs: int, *, eigensolver: bool = False, log=None,
                    stop: StopFlag | None = None) -> KernelStage:
    """Compile (or find in the kernel cache) the kernel of every time scene of
    ``scenes``, ``jobs`` at a time in worker processes (:func:`run_tasks`).

    Parameters
    ----------
    scenes : iterable of Scene
        Time scenes; each distinct kernel (structure, effects, motion, modes) is
        made ready once, as :func:`runtime.transient.simulate.model_for` builds
        it, the longest compiles (richest order, most modes) first.
    jobs : int
        Worker processes at most.
    eigensolver : bool
        Also the modal eigensolver (``runtime/native/csrc/eigen.c``).
    log : callable, optional
        Receives one line per kernel compiled now, with its time.
    stop : StopFlag, optional
        Shared with :func:`run_tasks`.

    Returns
    -------
    KernelStage
        The kernels, which of them were compiled, and the stage's wall time [s].

    Raises
    ------
    Interrupted
        A stop signal arrived: the workers (and their compilers) were killed.
    """
    say = log or (lambda *_: None)
    t0 = time.perf_counter()
    unique = {}
    for sc in (run for scene in scenes for run in _runs_of(scene)):
        unique.setdefault(_kernel_key(sc), sc)
    work = ([EIGENSOLVER] if eigensolver else []) + [unique[k] for k in sorted(unique, key=_compile_rank)]
    builds: dict[str, KernelBuild] = {}

    def took(_, build: KernelBuild):
        if build.compiled and build.module not in builds:
            say(f"  compiled {build.kernel} in {build.seconds:.1f} s")
        builds.setdefault(build.module, build)

    n = min(max(1, int(jobs)), max(1, len(work)))
    try:
        run_tasks(_ready_kernel, work, n, on_result=took, stop=stop)
    except Interrupted as e:
        kept = sum(1 for b in builds.values() if b.compiled)
        raise Interrupted(e.signum, f"while compiling the kernels ({kept} compiled now and kept in the kernel "
                                    f"cache, {len(work) - len(builds)} not ready); nothing was run") from None
    return KernelStage(tuple(builds[k] for k in sorted(builds)), time.perf_counter() - t0, n)


def _runs_of(scene) -> list:
    """The scene, and its next richer basis when it states its mode truncation
    (``[model] check_modes``: its run runs that basis too)."""
    from ..transient.simulate import richer_modes
    modes = richer_modes(scene) if scene.check_modes else None
    if modes is None:
        return [scene]
    changes = {"modes.Nx": modes[0], "model.check_modes": None}
    if scene.beam is None:
        changes["modes.Ny"] = modes[1]
    return [scene, scene.replace(changes)]


def _kernel_key(scene) -> tuple:
    """What selects a scene's compiled module (parameter values do not)."""
    return (scene.body.structure, tuple(scene.configuration.families), scene.order, tuple(scene.effects),
            bool(scene.motion.prescribed), scene.modes.Nx, scene.modes.Ny)


def _compile_rank(key: tuple) -> tuple:
    """Longest compiles first: the richest order, then the most modes."""
    from derive.effects import ORDERS
    order = key[2]
    return (-(ORDERS.index(order) if order in ORDERS else len(ORDERS)), -key[5] * key[6], key)


def _ready_kernel(job) -> KernelBuild:
    """Worker entry: one kernel job made ready (compiled, or loaded from the cache)."""
    from ..native.build import build_csrc
    from ..transient.simulate import model_for
    started, t0 = time.time(), time.perf_counter()
    if job == EIGENSOLVER:
        module, kernel = build_csrc("eigen"), "the modal eigensolver"
    else:
        model = model_for(job)
        module = model.module
        sizes = f"{model.Nx}x{model.Ny} modes" if model.specialized else "any mode count"
        kernel = f"{model.variant.prefix} {model.motion} hub, {sizes}"
    seconds = time.perf_counter() - t0
    # a module compiled now was written into the cache after this job started
    compiled = Path(module.__file__).stat().st_mtime >= started - 0.05
    return KernelBuild(module.__name__, kernel, seconds, compiled)
