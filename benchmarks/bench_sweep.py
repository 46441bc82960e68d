"""Sweeps on Dask: a 32-point time-domain sweep on 2 workers against 1, and the
scheduling + result-transport overhead per point against the same points computed
and written batch after batch in one process, as a sweep's worker computes them
(the ensemble integrator, the sweep's batch size and lanes: the work a sweep
distributes).

Points: the paper's torque pulse (hoc, 3 x 4 modes, T_END s simulated, about 1 s
each) at 32 torque amplitudes.  Both clusters are started before the clock runs
(their start-up is reported separately); every measurement writes into a fresh
folder, so each sweep computes all of its points.

The ceiling a scheduler cannot beat is measured in the same run: two
independent processes, each computing and writing a fixed half of the points
(no scheduler, no result transport), against one process doing all of them.
On a VM whose two cores are not two whole physical cores that ceiling is below
2x, and the Dask speed-up is read against it.  The contenders run in
interleaved rounds (medians), and the CPU steal of the run is reported.
"""
from __future__ import annotations

import concurrent.futures
import multiprocessing
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from common import ROOT, machine, table

import runtime  # noqa: F401  (pins BLAS threads)

N_POINTS = 32
#: simulated time of a point [s]: about one second of work each on the project machine
T_END = 20.0
ROUNDS = 3


def _sweep_scene():
    from runtime.scene.sweep import sweep_from_dict
    d = {"scene": {"name": "bench_sweep", "kind": "sweep"},
         "sweep": {"base": str(ROOT / "scenes" / "torque5_hoc.toml"),
                   "axis": [{"field": "motion.tau0", "range": {"start": 1.0, "stop": 8.75, "num": N_POINTS}}]},
         "output": {"plots": False, "point_csv": False}}
    # the sweep writes what the direct loop writes (no plots, no CSV): the same work both ways
    return sweep_from_dict(d, changes={"time.t_end": T_END, "output.plots": False})


def _compute_and_write(points, out: Path) -> float:
    """Points computed and written one batch after the other, in this process, as a
    sweep's worker computes them (``ENSEMBLE_POINTS`` to a batch, each batch in the
    ensemble integrator with ``ENSEMBLE_LANES`` lanes): wall seconds."""
    from runtime.studies.sweep import ENSEMBLE_LANES, ENSEMBLE_POINTS
    from runtime.transient.ensemble import simulate_many
    from runtime.transient.output import result_files, write_files
    t0 = time.perf_counter()
    for b in range(0, len(points), ENSEMBLE_POINTS):
        batch = points[b:b + ENSEMBLE_POINTS]
        for p, res in zip(batch, simulate_many([p.scene for p in batch], lanes=ENSEMBLE_LANES)):
            write_files(result_files(res, csv=False, plots=False), out / p.id)
    return time.perf_counter() - t0


def _pool_task(points, out: str) -> float:
    return _compute_and_write(points, Path(out))


def _pool_warm(point) -> None:
    """Imports done and the point's kernel loaded before the clock runs."""
    out = tempfile.mkdtemp(prefix="rotplate-bench-warm-")
    try:
        _pool_task([point], out)
    finally:
        shutil.rmtree(out, ignore_errors=True)


def _pool(n: int, point):
    pool = concurrent.futures.ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn"),
                                                  initializer=_pool_warm, initargs=(point,))
    list(pool.map(time.sleep, [0.2] * n))              # every worker started and warm
    return pool


def _independent(pool, points, n: int, out: Path) -> float:
    """n processes, each with a fixed share of the points: wall seconds until all are written."""
    shares = [points[k::n] for k in range(n)]
    t0 = time.perf_counter()
    list(pool.map(_pool_task, shares, [str(out / f"share{k}") for k in range(n)]))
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
    from runtime.studies.sweep import sweep
    t0 = time.perf_counter()
    res = sweep(sw, client, out=out)
    assert res.status == "complete" and res.computed == N_POINTS, res.status
    return time.perf_counter() - t0


def run() -> dict:
    import os
    from runtime.studies.cost.report import _cpu_ticks, _steal
    sw = _sweep_scene()
    tmp = Path(tempfile.mkdtemp(prefix="rotplate-bench-sweep-"))
    times = {k: [] for k in ("direct", "pool1", "pool2", "dask1", "dask2")}
    try:
        _compute_and_write(sw.points, tmp / "warm")    # kernels compiled, caches warm
        pools = {1: _pool(1, sw.points[0]), 2: _pool(2, sw.points[0])}
        c1, k1, start1 = _client(1)
        c2, k2, start2 = _client(2)
        try:
            _timed_sweep(sw, c1, tmp / "warm1")        # workers warm (imports, kernels loaded)
            _timed_sweep(sw, c2, tmp / "warm2")
            ticks = _cpu_ticks()
            for r in range(ROUNDS):
                d = tmp / f"round{r}"
                times["direct"].append(_compute_and_write(sw.points, d / "direct"))
                times["dask1"].append(_timed_sweep(sw, c1, d / "dask1"))
                times["pool1"].append(_independent(pools[1], sw.points, 1, d / "pool1"))
                times["dask2"].append(_timed_sweep(sw, c2, d / "dask2"))
                times["pool2"].append(_independent(pools[2], sw.points, 2, d / "pool2"))
            steal = _steal(ticks, _cpu_ticks())
        finally:
            for c, k in ((c1, k1), (c2, k2)):
                c.close()
                k.close()
            for pool in pools.values():
                pool.shutdown()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    return {"machine": machine(), "n_points": N_POINTS, "t_end": T_END, "rounds": ROUNDS, "times": times,
            "median": {k: statistics.median(v) for k, v in times.items()}, "startup": {"1": start1, "2": start2},
            "steal": steal, "load_after": load}


def markdown(res: dict) -> str:
    m, n = res["median"], res["n_points"]
    per_point = m["direct"] / n
    overhead = (m["dask1"] - m["direct"]) / n
    ceiling = m["pool1"] / m["pool2"]
    speedup = m["dask1"] / m["dask2"]
    rows = [["points computed and written in batches of 8 in the ensemble integrator, in one process, "
             "as a sweep's worker computes them (the work itself)",
             f"{m['direct']:.2f}", f"{per_point:.3f}", ""],
            ["1 worker process, all points as one task (no scheduler)", f"{m['pool1']:.2f}",
             f"{m['pool1'] / n:.3f}", f"{m['direct'] / m['pool1']:.2f}x"],
            ["2 independent worker processes, a fixed half of the points each (no scheduler)",
             f"{m['pool2']:.2f}", f"{m['pool2'] / n:.3f}", f"{m['direct'] / m['pool2']:.2f}x"],
            ["sweep on a 1-worker Dask cluster", f"{m['dask1']:.2f}", f"{m['dask1'] / n:.3f}",
             f"{m['direct'] / m['dask1']:.2f}x"],
            ["sweep on a 2-worker Dask cluster", f"{m['dask2']:.2f}", f"{m['dask2'] / n:.3f}",
             f"{m['direct'] / m['dask2']:.2f}x"]]
    out = ["## Sweeps on Dask", "",
           f"Machine: {res['machine']}.  {n} points of the torque pulse (hoc, 3 x 4 modes, {res['t_end']:g} s "
           f"simulated); wall time, median of {res['rounds']} interleaved rounds; CPU steal during the rounds "
           f"{100 * res['steal']:.1f} %, load average {res['load_after']:.2f} after the run.  Cluster start-up "
           f"(not in the times): 1 worker {res['startup']['1']:.1f} s, 2 workers {res['startup']['2']:.1f} s.", "",
           table(["how", "wall [s]", "per point [s]", "speed-up over the direct loop"], rows), "",
           f"- 2 Dask workers against 1: **{speedup:.2f}x** (target >= 1.8x).",
           f"- the ceiling on this machine, two independent processes against one: **{ceiling:.2f}x**; the "
           f"2-worker sweep reaches {100 * speedup / ceiling:.0f} % of it.",
           f"- scheduling + result-transport overhead of the sweep: **{overhead * 1e3:.1f} ms per point**, "
           f"{overhead / per_point:.1%} of a {per_point:.2f} s point (target <= 5 %).", ""]
    return "\n".join(out)


if __name__ == "__main__":
    print(markdown(run()))
