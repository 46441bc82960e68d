"""The ``rotplate sweep`` command: a parameter study on Dask.

It turns its options into plain values, checks the output folder before any
work, runs the study (:mod:`runtime.studies.sweep`) and prints what it found;
the exit status is 0, or ``128 + N`` after stop signal N.
"""
from __future__ import annotations

import sys
from pathlib import Path

from ..io.outdir import output_problem
from ..plumbing.errors import UsageError
from ..plumbing.signals import StopFlag, exit_status
from .common import ready_cache, scene_path


def _log(text: str) -> None:
    print(text, file=sys.stderr, flush=True)



def cmd_sweep(args) -> int:
    """``rotplate sweep SWEEP.toml [--out DIR] [--scheduler ADDRESS | --workers N] [--set ...]``."""
    from ..io.provenance import command_line
    from ..scene.scene import parse_assignments
    from ..scene.sweep import load_sweep
    from ..studies.sweep import sweep

    path = scene_path(args, "`sweep`", positional="sweep")
    ready_cache()
    sw = load_sweep(path, changes=parse_assignments(args.changes), max_points=args.max_points)
    out = Path(args.out) if args.out else sw.out_dir
    problem = output_problem(out, marker=("points.csv", "scene.toml"))
    if problem:
        raise UsageError(f"{'--out ' + args.out if args.out else sw.source + ': output.dir = ' + str(out)} {problem}")
    client = None
    if args.scheduler:
        from distributed import Client
        try:
            client = Client(args.scheduler, timeout="10s")
        except (OSError, TimeoutError) as e:
            raise UsageError(f"--scheduler {args.scheduler}: cannot connect ({' '.join(str(e).split())})") from None
    flag = StopFlag()
    try:
        res = sweep(sw, client, out=out, workers=args.workers, progress=not args.quiet, stop=flag,
                    log=_log, command=command_line())
    finally:
        if client is not None:
            client.close()
    counts = {}
    for r in res.rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    print(f"{sw.name}: {res.status}; {len(res.rows)} points (" + ", ".join(f"{n} {s}" for s, n in counts.items())
          + f"), {res.computed} computed now")
    print(f"  wrote {out / 'points.csv'} and {res.computed} point folders under {out / 'points'}")
    if res.stop_signal:
        return exit_status(res.stop_signal)
    return 0
