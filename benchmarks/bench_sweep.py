"""Sweeps on Dask: a 32-point time-domain sweep on 2 workers against 1, and the
scheduling + result-writing overhead per point against the same points computed
and written one after the other in one process (the work a sweep distributes).

Points: the paper's torque pulse (hoc, 3 x 4 modes, T_END s simulated, about 1 s
each here) at 32 torque amplitudes.  Both clusters are started before the
clock runs (their start-up is reported separately); every measurement writes
into a fresh folder, so each sweep computes all of its points.
"""
from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

from common import ROOT, machine, table

import runtime  # noqa: F401  (pins BLAS threads)

N_POINTS = 32
#: simulated time of a point [s]: about one second of work each on the project machine
T_END = 20.0


def _sweep_scene():
    from runtime.sweep_scene import sweep_from_dict
    d = {"scene": {"name": "bench_sweep", "kind": "sweep"},
         "sweep": {"base": str(ROOT / "scenes" / "torque5_hoc.toml"),
                   "axis": [{"field": "motion.tau0", "range": {"start": 1.0, "stop": 8.75, "num": N_POINTS}}]},
         "output": {"plots": False}}
    return sweep_from_dict(d, changes={"time.t_end": T_END, "output.plots": False})


def _direct(sw, out: Path) -> float:
    """The same points computed and written one after the other, in this process."""
    from runtime.output import result_files, write_files
    from runtime.simulate import simulate
    t0 = time.perf_counter()
    for p in sw.points:
        res = simulate(p.scene)
        write_files(result_files(res, csv=False, plots=False), out / p.id)
    return time.perf_counter() - t0


def _client(n: int):
    import dask
    from distributed import Client, LocalCluster
    t0 = time.perf_counter()
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=40)
        client = Client(cluster)
    client.submit(sum, [1, 2]).result()               # workers up and importable
    return client, cluster, time.perf_counter() - t0


def _timed_sweep(sw, client, out: Path) -> float:
    from runtime.sweep import sweep
    t0 = time.perf_counter()
    res = sweep(sw, client, out=out)
    assert res.status == "complete" and res.computed == N_POINTS, res.status
    return time.perf_counter() - t0


def run() -> str:
    import os
    sw = _sweep_scene()
    tmp = Path(tempfile.mkdtemp(prefix="rotplate-bench-sweep-"))
    try:
        _direct(sw, tmp / "warm")                      # kernels compiled, caches warm
        t_direct = _direct(sw, tmp / "direct")
        c1, k1, start1 = _client(1)
        c2, k2, start2 = _client(2)
        try:
            _timed_sweep(sw, c1, tmp / "warm1")        # workers warm (imports, kernels loaded)
            _timed_sweep(sw, c2, tmp / "warm2")
            t1 = _timed_sweep(sw, c1, tmp / "one")
            t2 = _timed_sweep(sw, c2, tmp / "two")
        finally:
            for c, k in ((c1, k1), (c2, k2)):
                c.close()
                k.close()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    per_point = t_direct / N_POINTS
    overhead = (t1 - t_direct) / N_POINTS
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    rows = [["points computed and written one after the other, in one process (the work itself)",
             f"{t_direct:.2f}", f"{per_point:.3f}", ""],
            ["sweep on a 1-worker Dask cluster", f"{t1:.2f}", f"{t1 / N_POINTS:.3f}", f"{t_direct / t1:.2f}x"],
            ["sweep on a 2-worker Dask cluster", f"{t2:.2f}", f"{t2 / N_POINTS:.3f}", f"{t_direct / t2:.2f}x"]]
    out = ["## Sweeps on Dask", "",
           f"Machine: {machine()}.  {N_POINTS} points of the torque pulse (hoc, 3 x 4 modes, {T_END:g} s simulated), "
           f"load average {load:.2f} after the run.  Cluster start-up (not in the times): 1 worker "
           f"{start1:.1f} s, 2 workers {start2:.1f} s.", "",
           table(["how", "wall [s]", "per point [s]", "speed-up over the direct loop"], rows), "",
           f"- 2 workers against 1: **{t1 / t2:.2f}x** (target >= 1.8x).",
           f"- scheduling + result-writing overhead of the sweep: **{overhead * 1e3:.1f} ms per point**, "
           f"{overhead / per_point:.1%} of a {per_point:.2f} s point (target <= 5 %).", ""]
    return "\n".join(out)


if __name__ == "__main__":
    print(run())
