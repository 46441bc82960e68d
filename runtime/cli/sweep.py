"""The ``rotplate sweep`` command: a parameter study on Dask.

It turns its options into plain values, checks them and the output folder
before any work (exit status 2, one line, nothing created), connects to the
scheduler (a bounded wait: Dask's connect timeout), runs the study
(:mod:`runtime.studies.sweep`) and prints what it found.  Exit status: 0; 2
for bad input or a scheduler that cannot be reached; 69 when the Dask
cluster is lost during the sweep or its local workers cannot start (what was
computed is saved, a rerun resumes); 74 and 75 as for every result folder;
``128 + N`` after stop signal N.
"""
from __future__ import annotations

import logging
import sys
import warnings
from pathlib import Path

from ..plumbing.errors import UsageError
from ..plumbing.signals import StopFlag, exit_status
from .common import ready_cache, scene_path


def _log(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _quiet_dask() -> None:
    """Dask's own log lines and warnings stay off the terminal: the command says in one line
    what went wrong (this process is the command's alone)."""
    import distributed  # noqa: F401  (its logging set-up runs on import; the levels below override it)
    for name in ("distributed", "distributed.client", "distributed.gc", "tornado", "tornado.application", "bokeh"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    warnings.filterwarnings("ignore", module=r"(distributed|dask|tornado|bokeh)(\.|$)")


def _checked_options(args) -> None:
    """The options' values, before the sweep is read."""
    from ..scene.sweep import POINTS_CEILING
    from ..studies.sweep import dashboard_address_problem, scheduler_address_problem
    if args.max_points is not None and args.max_points > POINTS_CEILING:
        raise UsageError(f"--max-points {args.max_points} is out of range: a sweep may have 1 to "
                         f"{POINTS_CEILING} points")
    if args.scheduler is not None:
        why = scheduler_address_problem(args.scheduler)
        if why:
            raise UsageError(f"--scheduler {args.scheduler!r} {why}")
    if args.dashboard is not None:
        why = dashboard_address_problem(args.dashboard)
        if why:
            raise UsageError(f"--dashboard {args.dashboard!r} {why}")


def _connect(address: str):
    from ..studies.sweep import ClusterError, connect_scheduler
    try:
        client, notes = connect_scheduler(address)
    except ClusterError as e:
        raise UsageError(f"--scheduler {address}: {e}") from None
    for note in notes:
        _log(note)
    return client


def cmd_sweep(args) -> int:
    """``rotplate sweep SWEEP.toml [--out DIR] [--scheduler ADDRESS | --workers N] [--set ...]``."""
    from ..io.provenance import command_line
    from ..scene.scene import parse_assignments
    from ..scene.sweep import load_sweep
    from ..studies.sweep import DASHBOARD_ADDRESS, ClusterError, sweep, sweep_folder_problem

    _checked_options(args)
    path = scene_path(args, "`sweep`", positional="sweep")
    ready_cache()
    sw = load_sweep(path, changes=parse_assignments(args.changes), max_points=args.max_points)
    out = Path(args.out) if args.out else sw.out_dir
    problem = sweep_folder_problem(out)
    if problem:
        raise UsageError(f"{'--out ' + args.out if args.out else sw.source + ': output.dir = ' + str(out)} {problem}")
    _quiet_dask()
    client = _connect(args.scheduler) if args.scheduler else None
    flag = StopFlag()
    try:
        res = sweep(sw, client, out=out, workers=args.workers, dashboard=args.dashboard or DASHBOARD_ADDRESS,
                    progress=not args.quiet,
                    stop=flag, log=_log, command=command_line())
    except ClusterError as e:
        _log(f"error: {e}")
        return e.exit_status
    finally:
        if client is not None:
            client.close(timeout=10)
    counts = ", ".join(f"{n} {s}" for s, n in res.counts.items())
    print(f"{sw.name}: {res.status}; {len(sw.points)} points ({counts}), {res.computed} computed now, "
          f"{res.done_before} done before")
    print(f"  wrote {res.out_dir / 'points.csv'} ({res.listed} rows) and {res.computed} point folders under "
          f"{res.out_dir / 'points'}")
    if res.stop_signal:
        return exit_status(res.stop_signal)
    return 0
