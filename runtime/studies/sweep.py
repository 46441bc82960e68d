"""Parameter studies: a sweep scene's points run on Dask, each saved when it finishes.

``sweep(sweep_scene, client=None) -> SweepResult`` runs the points of a
:class:`runtime.scene.sweep.SweepScene` on a ``dask.distributed`` cluster:
the given ``client``'s, or a local cluster of ``workers`` processes (default:
one per usable core) started for the sweep and closed after it.  There is one
execution path; a single machine is a local cluster.

Output folder (``--out`` or the sweep's ``output.dir``)::

    scene.toml          the sweep, self-contained (the base scene inline)
    points.csv          one row per point: the axes by their dotted field names, status,
                        message, then the point's figures (pandas.read_csv reads it as is)
    summary.json        what was swept, how many points ended how, provenance
    points/<id>/        each point's full result (its own scene.toml, summary.json, ...),
                        <id> a hash of the point's validated scene
    *.png               the sweep's pictures (runtime.plots.sweep)

Nothing is recomputed and nothing is lost: a point's folder is written (as
one set) when its result arrives; a rerun computes only the points without a
folder and gives the same table; a point whose worker dies is retried once
(a local cluster's scheduler allows one failure), then recorded as
``failed`` with the reason while the other points complete.  A diverged point
is a result like any other.  Kernels are compiled once per variant and
machine (the kernel cache and its lock are shared by the workers).
"""
from __future__ import annotations

import math
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..io.files import write_bytes, write_text
from ..io.locks import FileLockTimeout, locked
from ..io.outdir import OutputError, ResultDir, path_problem
from ..io.jsonfile import dumps
from ..plumbing.signals import StopFlag, stop_requests
from ..scene.sweep import Point, SweepScene, load_sweep

__all__ = ["sweep", "SweepResult", "TIME_FIGURES", "POINT_STATUSES"]

#: Figures of a time-domain point in points.csv (then the checks' residuals).
TIME_FIGURES = ("peak_tip_deflection", "peak_tip_time", "t_stop", "rhs_evaluations", "steps", "wall_time")
CHECKS = ("power_balance", "energy_drift", "momentum_drift", "model_error", "mode_truncation")
#: Statuses of a sweep row: a run's own status, or what happened to the point.
POINT_STATUSES = ("ok", "invalid", "diverged", "failed", "stopped", "interrupted", "pending")


@dataclass
class SweepResult:
    """All rows of a sweep (point order) and where its files are.

    sweep: the validated sweep; ``rows``: one dict per point (the columns of
    points.csv); ``out_dir``: the output folder; status: ``complete`` (every
    point has a result), ``incomplete`` (some failed) or ``interrupted``;
    stop_signal: the signal that interrupted the driver, if any; ``computed``:
    the points computed by this call (the others were on disk); ``dashboard``:
    the Dask dashboard's address while it ran (None without one); ``notes``."""

    sweep: SweepScene
    rows: list[dict]
    out_dir: Path
    status: str = "complete"
    stop_signal: int | None = None
    computed: int = 0
    dashboard: str | None = None
    notes: list = field(default_factory=list)

    def to_dataframe(self):
        """``pandas.DataFrame`` of :attr:`rows` (the content of points.csv)."""
        import pandas as pd
        return pd.DataFrame(self.rows, columns=_columns(self.sweep, self.rows))

    def to_xarray(self):
        """``xarray.Dataset`` with one dimension per axis (grid; a zip sweep has one
        dimension ``point`` with the axes as coordinates) and the figures as variables."""
        import numpy as np
        import xarray as xr
        sw = self.sweep
        df = self.to_dataframe()
        names = [a.field for a in sw.axes]
        data = {}
        for col in df.columns:
            if col in names:
                continue
            values = df[col].to_numpy()
            data[col] = values.reshape(sw.shape) if sw.mode == "grid" else values
        if sw.mode == "grid":
            coords = {a.field: list(a.values) for a in sw.axes}
            return xr.Dataset({k: (names, v) for k, v in data.items()}, coords=coords,
                              attrs={"title": f"rotplate sweep {sw.name}", "mode": "grid"})
        coords = {a.field: ("point", list(a.values)) for a in sw.axes}
        coords["point"] = np.arange(len(df))
        return xr.Dataset({k: ("point", v) for k, v in data.items()}, coords=coords,
                          attrs={"title": f"rotplate sweep {sw.name}", "mode": "zip"})

    def point_dir(self, index: int) -> Path:
        return self.out_dir / "points" / self.rows[index]["id"]


# ---------------------------------------------------------------------------
# the work of one point (runs on a Dask worker)


def _compute_point(scene_dict: dict, point_csv: bool, point_plots: bool, command: str) -> dict:
    """Validate and run one point; return its files (as bytes), its row and timing."""
    from ..plumbing.threads import limit_blas_threads
    limit_blas_threads()
    from ..scene.scene import scene_from_dict
    scene = scene_from_dict(scene_dict, check_output=False)
    if scene.kind == "time":
        from ..transient.output import result_files
        from ..transient.simulate import simulate
        res = simulate(scene, command=command)
        return {"files": result_files(res, csv=point_csv, plots=point_plots, netcdf=scene.output.netcdf),
                "row": _time_row(res.summary(), res.timing())}
    from ..vibration.modal import modal
    from ..vibration.output import modal_files
    res = modal(scene)
    return {"files": modal_files(res, plots=point_plots, csv=True), "row": _modal_row(res)}


def _time_row(summary: dict, timing: dict) -> dict:
    row = {"status": summary["status"], "message": summary["message"]}
    for k in TIME_FIGURES:
        row[k] = timing.get("wall_time_s") if k == "wall_time" else summary.get(k)
    for c in CHECKS:
        row[c] = summary["checks"].get(c, {}).get("value", math.nan)
    return row


def _modal_row(res) -> dict:
    row = {"status": "ok", "message": "; ".join(res.notes), "n_spins": int(res.gamma.size),
           "gamma_last": float(res.gamma[-1])}
    last = res.omega_sorted[-1]
    for k, w in enumerate(last):
        row[f"omega_{k + 1}"] = float(w)
    if res.T_star is not None:
        for k, w in enumerate(last):
            row[f"nu_{k + 1}_hz"] = float(w / res.T_star / (2 * math.pi))
    for k, p in enumerate(res.parity_sorted[-1]):
        row[f"parity_{k + 1}"] = int(p)
    row["events"] = len(res.events)
    row["event_list"] = "; ".join(f"{e.modes[0]}-{e.modes[1]} {e.kind}{' crossing' if e.crossing else ''} "
                                  f"at gamma {e.gamma:.4g}" for e in res.events)
    return row


def _row_from_disk(point_dir: Path, kind: str) -> dict | None:
    """The row of a point computed earlier (None if it has no complete result)."""
    import json
    try:
        summary = json.loads((point_dir / "summary.json").read_text())
        if kind == "time":
            timing = json.loads((point_dir / "timing.json").read_text())
            return _time_row(summary, timing)
        events = json.loads((point_dir / "events.json").read_text())
    except (OSError, ValueError, KeyError):
        return None
    import pandas as pd
    loci = pd.read_csv(point_dir / "loci_sorted.csv")
    last = loci.iloc[-1]
    n = sum(1 for c in loci.columns if c.startswith("omega_"))
    row = {"status": "ok", "message": "; ".join(summary.get("notes", [])), "n_spins": int(len(loci)),
           "gamma_last": float(last["gamma"])}
    for k in range(1, n + 1):
        row[f"omega_{k}"] = float(last[f"omega_{k}"])
    if "nu_1_rad_s" in loci.columns:
        for k in range(1, n + 1):
            row[f"nu_{k}_hz"] = float(last[f"nu_{k}_rad_s"]) / (2 * math.pi)
    for k in range(1, n + 1):
        row[f"parity_{k}"] = int(last[f"parity_{k}"])
    row["events"] = len(events["events"])
    row["event_list"] = "; ".join(f"{e['modes'][0]}-{e['modes'][1]} {e['kind']}{' crossing' if e['crossing'] else ''} "
                                  f"at gamma {e['gamma']:.4g}" for e in events["events"])
    return row


# ---------------------------------------------------------------------------
# the table


def _axis_value(v):
    return v[0] if isinstance(v, list) and len(v) == 1 else v


def _row(point: Point, body: dict) -> dict:
    row = {f: _axis_value(v) for f, v in point.changes.items()}
    row.update(body)
    row.update(point=point.index, id=point.id)
    return row


def _columns(sw: SweepScene, rows: list[dict]) -> list[str]:
    axes = [a.field for a in sw.axes]
    rest = []
    for r in rows:
        for k in r:
            if k not in axes and k not in rest and k not in ("status", "message", "point", "id"):
                rest.append(k)
    return axes + ["status", "message"] + rest + ["point", "id"]


def _csv(sw: SweepScene, rows: list[dict]) -> str:
    import csv
    import io
    buf = io.StringIO()
    cols = _columns(sw, rows)
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r.get(c), float) else r.get(c, ""))
                    for c in cols])
    return buf.getvalue()


def _pending(point: Point) -> dict:
    return _row(point, {"status": "pending", "message": "not computed yet"})


# ---------------------------------------------------------------------------
# the driver


def _local_client(workers: int | None):
    import dask
    from distributed import Client, LocalCluster

    from ..plumbing.threads import usable_cores
    n = int(workers or usable_cores())
    try:
        import bokeh  # noqa: F401  (the dashboard needs it)
        dashboard = ":0"
    except ImportError:
        dashboard = None
    with dask.config.set({"distributed.scheduler.allowed-failures": 1,
                          "distributed.worker.daemon": False,
                          "distributed.admin.tick.limit": "10s"}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=dashboard,
                               silence_logs=40)
        return Client(cluster), cluster


def sweep(sweep_scene, client=None, *, out=None, workers: int | None = None, progress: bool = False,
          log=None, stop: StopFlag | None = None, command: str | None = None) -> SweepResult:
    """Run a parameter study on Dask, each point saved when it finishes (module docstring).

    Parameters
    ----------
    sweep_scene : SweepScene or str or path-like
        The validated sweep, or the path of a sweep file.
    client : distributed.Client, optional
        A Dask client to run on; None starts a local cluster of ``workers``
        processes (only when there is work) and closes it afterwards.
    out : str or path-like, optional
        The output folder (default the sweep's ``output.dir``); a rerun into it
        computes only the missing points.
    workers : int, optional
        Processes of the local cluster (default one per usable core).
    progress : bool
        A progress bar over points with an ETA (on a terminal).
    log : callable, optional
        Receives one-line messages (e.g. ``print``).
    stop : StopFlag, optional
        A stop signal ends the sweep after saving what has finished.
    command : str, optional
        The command line recorded in the provenance.

    Returns
    -------
    SweepResult
        One row per point (status, figures); ``status`` is ``complete``,
        ``incomplete`` (some points failed) or ``interrupted``.
    """
    sw = sweep_scene if isinstance(sweep_scene, SweepScene) else load_sweep(sweep_scene)
    out = Path(out if out is not None else sw.out_dir).absolute()
    say = log or (lambda *_: None)
    why = path_problem(out)
    if why:
        raise OutputError(f"cannot write the sweep to {out}: it {why}", exit_status=74)
    out.mkdir(parents=True, exist_ok=True)
    try:
        with locked(out.parent / f".{out.name}.sweep.lock", 0.0):
            with stop_requests(stop) as stop:
                return _run(sw, out, client, workers, progress, say, stop, command)
    except FileLockTimeout as e:
        raise OutputError(f"another sweep is writing {out}: {e}", exit_status=75) from None


def _run(sw: SweepScene, out: Path, client, workers, progress, say, stop: StopFlag, command) -> SweepResult:
    from ..io.provenance import command_line, provenance
    from .._version import __version__
    command = command or command_line()
    points_dir = out / "points"
    points_dir.mkdir(exist_ok=True)
    write_text(out / "scene.toml", sw.to_toml(header=f"sweep of rotplate {__version__}; "
                                             "`rotplate sweep scene.toml` resumes or reproduces it"))
    kind = sw.base.kind
    rows: dict[int, dict] = {}
    for p in sw.points:
        r = _row_from_disk(points_dir / p.id, kind)
        if r is not None:
            rows[p.index] = _row(p, r)
    todo = [p for p in sw.points if p.index not in rows]
    result = SweepResult(sw, [], out)
    say(f"sweep {sw.name}: {len(sw.points)} points ({len(rows)} done before, {len(todo)} to compute) -> {out}")
    own_cluster = None
    if todo and not stop:
        if client is None:
            client, own_cluster = _local_client(workers)
        result.dashboard = getattr(client, "dashboard_link", None)
        if result.dashboard:
            say(f"dask dashboard: {result.dashboard}")
        try:
            _compute(sw, todo, rows, points_dir, client, progress, stop, command, result)
        finally:
            if own_cluster is not None:
                client.close()
                own_cluster.close()
    result.rows = [rows.get(p.index) or _pending(p) for p in sw.points]
    failed = [r for r in result.rows if r["status"] == "failed" and not (points_dir / r["id"]).exists()]
    if stop:
        result.status, result.stop_signal = "interrupted", stop.signum
    elif failed or any(r["status"] == "pending" for r in result.rows):
        result.status = "incomplete"
    if result.status == "complete":          # the folder holds this sweep's points only
        keep = {p.id for p in sw.points}
        for d in points_dir.iterdir():
            if d.name not in keep:
                shutil.rmtree(d, ignore_errors=True)
    write_text(out / "points.csv", _csv(sw, result.rows))
    counts = {s: sum(1 for r in result.rows if r["status"] == s) for s in POINT_STATUSES}
    write_text(out / "summary.json", dumps({
        "scene": sw.name, "kind": "sweep", "status": result.status,
        "points": len(sw.points), "computed_now": result.computed, "statuses": counts,
        "axes": [{"field": a.field, "values": list(a.values)} for a in sw.axes], "mode": sw.mode,
        "parameters": sw.to_dict(), "rotplate": provenance(kernel=None, command=command)}))
    if sw.plots and result.status == "complete":
        from ..plots.sweep import sweep_figures
        for name, data in sweep_figures(result, _first_frequency(sw)).items():
            write_bytes(out / name, data)
            say(f"  figure {name}")
    return result


def _first_frequency(sw: SweepScene) -> float | None:
    """The body's first natural frequency at rest [rad/s] (linearized about q = 0), which a
    response against a hub speed is read against: where the zero order loses its stiffness."""
    from ..plots.sweep import SPIN_FIELDS
    if sw.base.kind != "time" or not any(a.field in SPIN_FIELDS for a in sw.axes):
        return None
    from ..model.linear import linear_model
    b = sw.base
    return float(linear_model(b.configuration, b.modes.Nx, b.modes.Ny, order="foac").frequencies(0.0)[0])


def _compute(sw, todo, rows, points_dir, client, progress, stop, command, result) -> None:
    from distributed import wait

    import uuid

    from ..plumbing.progress import progress_bar
    futures = {}
    run = uuid.uuid4().hex[:8]          # keys of this run only: what is missing on disk is computed
    for p in todo:
        f = client.submit(_compute_point, p.scene.to_dict(), sw.point_csv, sw.point_plots,
                          f"{command} (point {p.index}, id {p.id})", key=f"rotplate-point-{p.id}-{run}", pure=False)
        futures[f] = p
    bar = progress_bar(len(todo), progress, "point", delay=0.0)
    last_table = time.monotonic()
    pending = set(futures)
    try:
        while pending and not stop:
            try:           # short waits, so that a stop signal is seen within half a second
                done, pending = wait(pending, timeout=0.5, return_when="FIRST_COMPLETED")
            except TimeoutError:
                continue
            for f in done:
                p = futures[f]
                rows[p.index] = _finish(f, p, points_dir)
                result.computed += 1
                bar.update(1)
            if done and time.monotonic() - last_table > 2.0:     # the table so far, for a reader
                write_text(points_dir.parent / "points.csv",
                           _csv(sw, [rows.get(q.index) or _pending(q) for q in sw.points]))
                last_table = time.monotonic()
    finally:
        bar.close()
        for f in pending:
            f.cancel()


def _finish(future, p: Point, points_dir: Path) -> dict:
    """Save a finished point (or record why it failed); its row."""
    from distributed import KilledWorker
    try:
        out = future.result()
    except KilledWorker as e:
        return _row(p, {"status": "failed", "message": f"its worker died twice running it ({e.__class__.__name__}); "
                                                      "a rerun of the sweep retries it"})
    except Exception as e:           # the point raised: record it, the others go on
        return _row(p, {"status": "failed", "message": f"{type(e).__name__}: {' '.join(str(e).split())}"})
    with ResultDir(points_dir / p.id) as rd:
        for name, data in out["files"].items():
            rd.write_bytes(name, data)
    return _row(p, out["row"])
