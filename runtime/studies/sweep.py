"""Parameter studies: a sweep scene's points run on Dask, each saved when it finishes.

``sweep(sweep_scene, client=None) -> SweepResult`` runs the points of a
:class:`runtime.scene.sweep.SweepScene` on a ``dask.distributed`` cluster:
the given ``client``'s, or a local cluster of ``workers`` processes (default:
one per usable core, never more) started for the sweep when the first point
needs computing and closed after it.  There is one execution path; a single
machine is a local cluster.

Output folder (``--out`` or the sweep's ``output.dir``)::

    summary.json        written first (it claims the folder), then at the end: what was swept,
                        how many points ended how, the figures, provenance
    scene.toml          the sweep, self-contained (the base scene inline, output.dir = this folder):
                        `rotplate sweep DIR/scene.toml` resumes it
    points.csv          one row per point reached, in point order: the axes by their dotted field
                        names, status, message, then the point's figures (peak_tip_m, t_stop_s, ...,
                        named by runtime.io.columns; pandas.read_csv reads it)
    points/<id>/        each point's full result (its own scene.toml, summary.json, ...),
                        <id> a hash of the point's validated scene, its output settings included
    *.png               the sweep's pictures (runtime.plots.sweep), when every point has a result
    campbell_crossings.csv  a sweep over modal.Omega: the Campbell diagram's crossings
                        (runtime.vibration.campbell: speed_rpm, nu_Hz, mode, family, engine_order)

The folder is appended to point by point, not swapped in whole: a sweep may
run for days and a ``kill -9`` must not lose the points it finished.  Each
file is written atomically (each point folder as one set, ``ResultDir``;
each top-level file by replacement), and the folder is owned: it is written
only when it is new, empty or an earlier sweep's (its ``summary.json`` says
``kind = "sweep"`` and it holds nothing else than the entries above), while
the sweep holds the folder's lock, the one a ``rotplate run`` takes to swap a
result in (:mod:`runtime.io.outdir`).  Old figures are removed when a run
starts, and point folders of other points when the sweep completes.

Points are built, validated and submitted lazily, a bounded window of them
in flight, so memory does not grow with the sweep's size; a point found on
disk is not recomputed.  A point whose worker dies is retried once (the
scheduler allows one failure), then recorded as ``failed``; a point whose
values the scene rejects together is ``rejected``; the other points go on.
A lost scheduler ends the sweep with :class:`ClusterError` after saving
what was computed.

The local cluster is a scheduler in this process and ``python -m dask
worker`` processes in a session of their own: they never re-run the
caller's main module (so a script without a ``__main__`` guard, ``python
-c`` and a notebook work alike), the terminal's Ctrl-C reaches this process
alone, which stops them, and their log goes to a temporary file, not the
terminal.
"""
from __future__ import annotations

import contextlib
import csv
import math
import os
import pickle
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import CancelledError
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

from ..io.columns import attrs as column_attrs, column, field_attrs
from ..io.files import atomic_path, write_bytes, write_text
from ..io.jsonfile import dumps
from ..io.locks import FileLockTimeout, locked
from ..io.outdir import MARKER, OutputError, ResultDir, output_problem
from ..plumbing.errors import SceneError, UsageError
from ..plumbing.signals import StopFlag, stop_requests
from ..plumbing.threads import usable_cores
from ..scene.sweep import Point, SweepScene, load_sweep

__all__ = ["sweep", "SweepResult", "ClusterError", "sweep_folder_problem", "scheduler_address_problem",
           "dashboard_address_problem", "connect_scheduler", "usable_workers", "TIME_FIGURES", "POINT_STATUSES",
           "DASHBOARD_ADDRESS", "CLUSTER_EXIT_STATUS"]

#: Where each figure of a time-domain point comes from: its column in points.csv
#: (runtime.io.columns) -> its key in the point's summary.json (the wall time: timing.json).
_TIME_SOURCES = {column("peak_tip_m"): "peak_tip_deflection", column("t_peak_s"): "peak_tip_time",
                 column("t_stop_s"): "t_stop", column("rhs_evaluations"): "rhs_evaluations",
                 column("steps"): "steps", column("wall_time_s"): "wall_time_s"}
#: Figures of a time-domain point in points.csv (then the checks' residuals).
TIME_FIGURES = tuple(_TIME_SOURCES)
CHECKS = ("power_balance", "energy_drift", "momentum_drift", "model_error", "mode_truncation")
#: Statuses of a sweep row: a run's own status, or what happened to the point.
POINT_STATUSES = ("ok", "invalid", "diverged", "failed", "stopped", "interrupted", "rejected", "pending")
#: Where a local cluster's dashboard listens: this machine only, a free port.
DASHBOARD_ADDRESS = "127.0.0.1:0"
#: Exit status of a sweep whose Dask cluster was lost or could not start (sysexits' EX_UNAVAILABLE).
CLUSTER_EXIT_STATUS = 69
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss")
#: Points in flight per worker thread (and at least MIN_WINDOW): enough to keep every worker busy.
WINDOW_PER_THREAD, MIN_WINDOW = 4, 16
#: Time points per task, at most, and the ensemble integrator's lanes on a worker: points of
#: one model run together, each with its own steps (runtime.transient.ensemble); 4 lanes
#: of 8 points gave 2.7x the points per second of one at a time at hoc 3 x 4 (make bench)
ENSEMBLE_POINTS, ENSEMBLE_LANES = 8, 4
#: Finished rows that may wait for an earlier point still running before no further point is submitted.
BACKLOG = 10_000
#: Seconds between two tables for a reader, at least (and at least 20 times what writing one took).
TABLE_EVERY = 2.0
#: Seconds the local workers get to start, and to stop before they are killed.
WORKER_START, WORKER_STOP = 120.0, 5.0
#: The sweep's own top-level files (with points/ and the figures summary.json lists).
OWN_FILES = ("summary.json", "scene.toml", "points.csv")
_ADDRESS = re.compile(r"(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(?P<port>[0-9]{1,5})")


class ClusterError(RuntimeError):
    """The Dask cluster could not be reached or started, or was lost during the
    sweep (what was computed is saved); one line.  ``exit_status``: 69."""

    exit_status = CLUSTER_EXIT_STATUS


@dataclass
class SweepResult:
    """What a sweep did and where its files are.

    sweep: the validated sweep; ``out_dir``: the output folder; status:
    ``complete`` (every point has a result), ``incomplete`` (some failed, were
    rejected or were not reached) or ``interrupted``; stop_signal: the signal
    that interrupted the driver, if any; ``computed``: the points computed by
    this call; ``done_before``: those found on disk; ``listed``: the rows of
    points.csv; ``counts``: rows per status; ``figures``: the pictures
    written; ``dashboard``: the Dask dashboard's address while it ran (None
    without one); ``notes``: one-line remarks.  :attr:`rows` and
    :meth:`to_dataframe` read points.csv."""

    sweep: SweepScene
    out_dir: Path
    status: str = "complete"
    stop_signal: int | None = None
    computed: int = 0
    done_before: int = 0
    listed: int = 0
    counts: dict = field(default_factory=dict)
    figures: list = field(default_factory=list)
    dashboard: str | None = None
    notes: list = field(default_factory=list)

    def to_dataframe(self):
        """``pandas.DataFrame`` of points.csv (one row per point reached, in point order)."""
        import pandas as pd
        return pd.read_csv(self.out_dir / "points.csv")

    @cached_property
    def rows(self) -> list[dict]:
        """The rows of points.csv as dicts (column name to value)."""
        return self.to_dataframe().to_dict("records")

    def to_xarray(self):
        """``xarray.Dataset`` with one dimension per axis (grid; a zip sweep has one
        dimension ``point`` with the axes as coordinates) and the columns of points.csv
        as variables (NaN where a point was not reached); every variable and
        coordinate has ``units`` and ``long_name`` (:mod:`runtime.io.columns`; an
        axis those of its scene field)."""
        import numpy as np
        import xarray as xr
        sw = self.sweep
        names = [a.field for a in sw.axes]
        df = self.to_dataframe().set_index("point").reindex(range(len(sw.points)))
        data = {c: df[c].to_numpy() for c in df.columns if c not in names}
        meta = {c: column_attrs(c, "1" if np.issubdtype(v.dtype, np.number) else "") for c, v in data.items()}
        axis_meta = {a.field: field_attrs(a.field, a.values) for a in sw.axes}
        if sw.mode == "grid":
            coords = {a.field: (a.field, list(a.values), axis_meta[a.field]) for a in sw.axes}
            return xr.Dataset({k: (names, v.reshape(sw.shape), meta[k]) for k, v in data.items()}, coords=coords,
                              attrs={"title": f"rotplate sweep {sw.name}", "mode": "grid"})
        coords = {a.field: ("point", list(a.values), axis_meta[a.field]) for a in sw.axes}
        coords["point"] = ("point", np.arange(len(df)), column_attrs("point"))
        return xr.Dataset({k: ("point", v, meta[k]) for k, v in data.items()}, coords=coords,
                          attrs={"title": f"rotplate sweep {sw.name}", "mode": "zip"})

    # -- display ------------------------------------------------------------
    def _lines(self) -> list[str]:
        sw = self.sweep
        counts = ", ".join(f"{n} {s}" for s, n in self.counts.items() if n) or "no point listed"
        first = f"{sw.name}: {self.status} - {len(sw.points)} points: {counts}"
        axes = f"{sw.mode} over " + "; ".join(f"{a.field} {_values_text(a.values)}" for a in sw.axes)
        made = f"{self.computed} computed now, {self.done_before} done before"
        files = f"{self.out_dir}: points.csv ({self.listed} rows), points/"
        if self.figures:
            files += ", " + ", ".join(self.figures[:4]) + (f", ... ({len(self.figures)} in all)"
                                                           if len(self.figures) > 4 else "")
        lines = [first, axes, made, files]
        if self.stop_signal is not None:
            lines.append(f"stopped by signal {self.stop_signal}")
        if self.dashboard:
            lines.append(f"dashboard {self.dashboard}")
        return lines + [str(n) for n in self.notes[:3]] + (
            [f"... {len(self.notes) - 3} more notes"] if len(self.notes) > 3 else [])

    def __repr__(self) -> str:
        """The sweep in a few lines: status and counts, the axes, what was computed, the files."""
        first, *rest = self._lines()
        return "<SweepResult " + first + ("\n  " + "\n  ".join(rest) if rest else "") + ">"

    def _repr_html_(self) -> str:
        """The same summary, for notebooks."""
        from html import escape
        first, *rest = self._lines()
        return f"<div><b>{escape(first)}</b><br>" + "<br>".join(escape(x) for x in rest) + "</div>"

    def point_dir(self, index: int) -> Path:
        """The result folder of point ``index``.

        Parameters
        ----------
        index : int
            0-based point number (the ``point`` column of points.csv).

        Returns
        -------
        Path
            ``<out_dir>/points/<point id>``.
        """
        return self.out_dir / "points" / self.sweep.points[index].id


def _values_text(values, shown: int = 4) -> str:
    """``(3 values: 3, 6, 12)``; a long axis by its ends: ``(1200 values: 1 .. 2)``."""
    vals = list(values)
    text = lambda v: f"{v:g}" if isinstance(v, float) else str(v)      # noqa: E731
    if len(vals) <= shown:
        return f"({len(vals)} value{'s' if len(vals) != 1 else ''}: {', '.join(map(text, vals))})"
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return f"({len(vals)} values: {text(min(vals))} .. {text(max(vals))})"
    return f"({len(vals)} values: {', '.join(map(text, vals[:shown - 1]))}, ..., {text(vals[-1])})"


# ---------------------------------------------------------------------------
# the work of one point (runs on a Dask worker)


def _compute_modal_point(scene_dict: dict) -> dict:
    """Validate and run one modal point; return its files (as bytes, the point's own
    output settings) and its row."""
    from ..plumbing.threads import limit_blas_threads
    limit_blas_threads()
    from ..scene.scene import scene_from_dict
    from ..vibration.modal import modal
    from ..vibration.output import modal_files
    scene = scene_from_dict(scene_dict, check_output=False)
    res = modal(scene)
    return {"files": modal_files(res, plots=scene.output.plots, csv=True), "row": _modal_row(res)}


def _compute_time_points(scene_dicts: list, commands: list) -> list:
    """Validate and run several time points in one task: together in the ensemble
    integrator where their model allows it (:func:`runtime.transient.ensemble.simulate_many`,
    ``ENSEMBLE_LANES`` lanes: bit for bit the runs of ``simulate``), else one at a time.  One entry per point: its files and row, or ``{"error": text}``."""
    from ..plumbing.threads import limit_blas_threads
    limit_blas_threads()
    from ..scene.scene import scene_from_dict
    from ..transient.ensemble import simulate_many
    from ..transient.output import result_files
    out: list = [None] * len(scene_dicts)
    ready = []
    for k, d in enumerate(scene_dicts):
        try:
            ready.append((k, scene_from_dict(d, check_output=False)))
        except Exception as e:           # the point's own problem: its row says so, the others go on
            out[k] = {"error": f"{type(e).__name__}: {' '.join(str(e).split())}"}
    try:
        results = simulate_many([s for _, s in ready], lanes=ENSEMBLE_LANES, command=[commands[k] for k, _ in ready])
    except Exception:                    # one point spoils the batch: run each by itself, to know which
        results = [None] * len(ready)
    for (k, scene), res in zip(ready, results):
        try:
            if res is None:
                res = simulate_many([scene], lanes=ENSEMBLE_LANES, command=commands[k])[0]
            how = res.diagnostics.get("ensemble", {})
            # which lane and batch a point ran in depends on its neighbours; its results do not
            res.diagnostics["ensemble"] = {key: how[key] for key in ("lanes", "alone") if key in how}
            o = scene.output
            out[k] = {"files": result_files(res, csv=o.csv, plots=o.plots, netcdf=o.netcdf),
                      "row": _time_row(res.summary(), res.timing())}
        except Exception as e:
            out[k] = {"error": f"{type(e).__name__}: {' '.join(str(e).split())}"}
    return out


def _time_row(summary: dict, timing: dict) -> dict:
    row = {"status": summary["status"], "message": summary["message"]}
    for name, key in _TIME_SOURCES.items():
        row[name] = timing.get(key) if name == "wall_time_s" else summary.get(key)
    for c in CHECKS:
        row[c] = summary["checks"].get(c, {}).get("value", math.nan)
    return row


def _event_list(events) -> str:
    return "; ".join(f"{a}-{b} {kind}{' crossing' if crossing else ''} at gamma {gamma:.4g}"
                     for (a, b), kind, crossing, gamma in events)


def _modal_row(res) -> dict:
    row = {"status": "ok", "message": "; ".join(res.notes), "n_spins": int(res.gamma.size),
           "gamma_last": float(res.gamma[-1])}
    last = res.omega_sorted[-1]
    for k, w in enumerate(last):
        row[f"omega_{k + 1}"] = float(w)
    if res.T_star is not None:
        for k, w in enumerate(last):
            row[column("nu_{k}_Hz", k + 1)] = float(w / res.T_star / (2 * math.pi))
    for k, p in enumerate(res.parity_sorted[-1]):
        row[f"parity_{k + 1}"] = int(p)
    row["events"] = len(res.events)
    row["event_list"] = _event_list((e.modes, e.kind, e.crossing, e.gamma) for e in res.events)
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
    n = sum(1 for c in loci.columns if re.fullmatch(r"omega_[0-9]+", c))      # not omega_d_k
    row = {"status": "ok", "message": "; ".join(summary.get("notes", [])), "n_spins": int(len(loci)),
           "gamma_last": float(last["gamma"])}
    for k in range(1, n + 1):
        row[f"omega_{k}"] = float(last[f"omega_{k}"])
    if "nu_1_rad_s" in loci.columns:           # nu / (2 pi) as _modal_row computes it (a point of any version)
        for k in range(1, n + 1):
            row[column("nu_{k}_Hz", k)] = float(last[f"nu_{k}_rad_s"]) / (2 * math.pi)
    for k in range(1, n + 1):
        row[f"parity_{k}"] = int(last[f"parity_{k}"])
    row["events"] = len(events["events"])
    row["event_list"] = _event_list((e["modes"], e["kind"], e["crossing"], e["gamma"]) for e in events["events"])
    return row


# ---------------------------------------------------------------------------
# the table


def _axis_value(v):
    return v[0] if isinstance(v, list) and len(v) == 1 else v


def _row(index: int, changes: dict, pid: str, body: dict) -> dict:
    row = {f: _axis_value(v) for f, v in changes.items()}
    row.update(body)
    row.update(point=index, id=pid)
    return row


def _pending(point: Point) -> dict:
    return _row(point.index, point.changes, point.id, {"status": "pending", "message": "not computed yet"})


def _cell(v):
    return "" if v is None else (repr(v) if isinstance(v, float) else v)


class _Table:
    """points.csv in point order, from rows that arrive in any order.

    Rows that arrive in order go to an anonymous temporary file; the others
    wait in memory for the earlier points (the driver bounds how many).
    Memory: those rows and the column names.
    """

    def __init__(self, axes: list[str]):
        self.axes = axes
        self.rest: list[str] = []            # the figures' columns, first seen in point order
        self.journal = tempfile.TemporaryFile()
        self.waiting: dict[int, dict] = {}
        self.next = 0                        # the index of the next row in order
        self.counts = {s: 0 for s in POINT_STATUSES}

    def add(self, index: int, row: dict) -> None:
        self.waiting[index] = row
        while self.next in self.waiting:
            r = self.waiting.pop(self.next)
            pickle.dump(r, self.journal)
            self._see(r)
            self.counts[r["status"]] = self.counts.get(r["status"], 0) + 1
            self.next += 1

    def _see(self, row: dict) -> None:
        for k in row:
            if k not in self.axes and k not in self.rest and k not in ("status", "message", "point", "id"):
                self.rest.append(k)

    def _rows(self, extra: dict[int, dict]):
        end = self.journal.tell()
        self.journal.seek(0)
        try:
            while self.journal.tell() < end:
                yield pickle.load(self.journal)
        finally:
            self.journal.seek(end)
        tail = {**self.waiting, **extra}
        for i in sorted(tail):
            yield tail[i]

    def write(self, path: Path, extra: dict[int, dict] | None = None, ids: set | None = None) -> int:
        """Write the table (with ``extra`` rows: the points in flight) atomically; the
        number of rows.  ``ids`` receives the point ids."""
        extra = extra or {}
        for r in (*self.waiting.values(), *extra.values()):
            self._see(r)
        cols = self.axes + ["status", "message"] + self.rest + ["point", "id"]
        n = 0
        with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(cols)
            for r in self._rows(extra):
                w.writerow([_cell(r.get(c)) for c in cols])
                n += 1
                if ids is not None and r["id"]:
                    ids.add(r["id"])
        return n

    def close(self) -> None:
        self.journal.close()


# ---------------------------------------------------------------------------
# the output folder


def _summary_of(folder: Path) -> dict | None:
    import json
    try:
        data = json.loads((folder / MARKER).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _own_entry(name: str, figures) -> bool:
    """Whether an entry of a sweep folder is one a sweep writes (its temporary files included)."""
    if name in OWN_FILES or name == "points" or name in figures:
        return True
    return _own_temporary(name, figures)


def _own_temporary(name: str, figures) -> bool:
    """A temporary file of an atomic write of one of the sweep's files (``.points.csv.<random suffix>.csv``)."""
    return name.startswith(".") and any(name.startswith(f".{own}.") for own in (*OWN_FILES, *figures))


def sweep_folder_problem(path) -> str | None:
    """Why ``path`` cannot hold a sweep's results, else None.

    Accepted: a folder that can be created, an empty folder, or an earlier
    sweep's folder (its ``summary.json`` says ``"kind": "sweep"`` and it holds
    only what a sweep writes).  Refused: a folder of other files, a ``rotplate
    run`` or ``modes`` result, an earlier sweep's folder to which other files
    were added (creates nothing).
    """
    why = output_problem(path)
    if why:
        return why
    folder = Path(os.path.abspath(os.fspath(path)))
    if not folder.is_dir() or not any(folder.iterdir()):
        return None
    summary = _summary_of(folder)
    if summary is None or summary.get("kind") != "sweep":
        return ("holds a result that is not a sweep's (a `rotplate run` or `modes` result, or an unreadable "
                "summary.json): choose a new or empty folder, or an earlier sweep's")
    figures = summary.get("figures") or []
    foreign = sorted(e.name for e in folder.iterdir() if not _own_entry(e.name, figures))
    if foreign:
        shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        return (f"is an earlier sweep's folder but holds {len(foreign)} entr{'y' if len(foreign) == 1 else 'ies'} "
                f"that rotplate did not write ({shown}): move them out, or choose a new or empty folder")
    return None


def _save_text(path: Path, text: str) -> None:
    try:
        write_text(path, text)
    except OSError as e:
        raise OutputError(f"cannot write {path}: {e.strerror or e}; the points saved so far are kept") from None


# ---------------------------------------------------------------------------
# the cluster


def usable_workers(asked: int | None) -> tuple[int, str | None]:
    """Worker processes for a local cluster: ``asked`` (default: the usable cores), at most
    the usable cores; and a one-line note when fewer than asked are started."""
    cores = usable_cores()
    if asked is None:
        return cores, None
    if asked <= cores:
        return max(1, int(asked)), None
    return cores, (f"note: {asked} worker processes asked for, but this machine runs {cores} at a time "
                   f"(usable cores): starting {cores}")


def scheduler_address_problem(address: str) -> str | None:
    """Why ``address`` is not a Dask scheduler address (``tcp://HOST:PORT``, ``tls://``,
    ``ws://``, ``wss://`` or ``HOST:PORT``), else None; checks the form only."""
    text = str(address).strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme not in SCHEDULER_SCHEMES:
        return (f"has the scheme {scheme!r}: a Dask scheduler address starts with "
                f"{', '.join(s + '://' for s in SCHEDULER_SCHEMES)} (or is HOST:PORT)")
    m = _ADDRESS.fullmatch(rest)
    if not m:
        return "is not a Dask scheduler address: expected tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786"
    if not 1 <= int(m["port"]) <= 65535:
        return f"has the port {int(m['port'])}: a port is 1 to 65535"
    return None


def dashboard_address_problem(address: str) -> str | None:
    """Why ``address`` is not where a dashboard can listen (``HOST:PORT``, ``:PORT``; port 0:
    a free one), else None."""
    m = re.fullmatch(r"(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]*):([0-9]{1,5})", str(address).strip())
    if not m or int(m[2]) > 65535:
        return "is not a dashboard address: expected HOST:PORT, e.g. 127.0.0.1:8787 (port 0: a free one)"
    return None


def connect_timeout() -> float:
    """Seconds to connect to a scheduler and hear it answer: Dask's
    ``distributed.comm.timeouts.connect`` (default 30 s)."""
    import dask
    from dask.utils import parse_timedelta
    return float(parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), default="s"))


def _identity(address: str, timeout: float) -> dict:
    """The identity a Dask server at ``address`` gives, within ``timeout`` seconds for
    connecting and answering (a server that is no Dask one never answers)."""
    import asyncio

    from distributed.comm import connect

    async def ask():
        comm = await connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    # its own thread and event loop: the caller may be inside one (a notebook)
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, asyncio.wait_for(ask(), timeout)).result()


def connect_scheduler(address: str):
    """A ``distributed.Client`` of the scheduler at ``address`` and one-line notes
    (e.g. version differences Dask warns of).

    Raises
    ------
    ClusterError
        The address is of the wrong form, nothing listens there, or no Dask
        scheduler answers within :func:`connect_timeout` seconds.
    """
    import socket
    import warnings
    why = scheduler_address_problem(address)
    if why:
        raise ClusterError(why)
    address = address.strip() if "://" in address else f"tcp://{address.strip()}"
    host, port = _ADDRESS.fullmatch(address.partition("://")[2]).group("host", "port")
    timeout = connect_timeout()
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as e:
        raise ClusterError(f"cannot connect ({e.strerror or e})") from None
    try:
        ident = _identity(address, timeout)
    except (OSError, TimeoutError) as e:
        raise ClusterError(f"cannot connect: no Dask scheduler answered within {timeout:g} s "
                           f"({type(e).__name__}{': ' + ' '.join(str(e).split()) if str(e) else ''}); "
                           "is it a Dask scheduler's address?") from None
    if not isinstance(ident, dict) or ident.get("type") != "Scheduler":
        what = ident.get("type") if isinstance(ident, dict) else None
        raise ClusterError(f"cannot connect: the server there is {'a Dask ' + what if what else 'not Dask'}, "
                           "not a Dask scheduler")
    from distributed import Client
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        client = Client(address, timeout=timeout)
    notes = [f"note: dask: {str(w.message).strip().splitlines()[0]}" for w in caught]
    return client, notes


def _worker_env() -> dict:
    """The local workers' environment: this process's, with this rotplate importable first
    when it runs from a source folder, and the workers' Dask settings."""
    import site
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])
    if root not in {*site.getsitepackages(), site.getusersitepackages()}:
        env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
    env.update({"DASK_DISTRIBUTED__WORKER__DAEMON": "False", "DASK_DISTRIBUTED__ADMIN__TICK__LIMIT": "10s"})
    return env


def _last_line(log) -> str:
    log.seek(0)
    lines = [ln.strip() for ln in log.read().decode(errors="replace").splitlines() if ln.strip()]
    return lines[-1] if lines else "no output"


def _wait_for_workers(client, n: int, proc, log, stop: StopFlag) -> None:
    deadline = time.monotonic() + WORKER_START
    while not stop:
        try:
            client.wait_for_workers(n, timeout=0.5)
            return
        except TimeoutError:
            pass
        if proc.poll() is not None:
            raise ClusterError(f"the local Dask workers stopped while starting (exit status {proc.returncode}): "
                               f"{_last_line(log)}")
        if time.monotonic() > deadline:
            raise ClusterError(f"the local Dask workers did not start within {WORKER_START:g} s: {_last_line(log)}")


def _stop_workers(proc) -> None:
    """Stop the worker processes' session: SIGTERM, then SIGKILL after WORKER_STOP seconds."""
    if proc.poll() is not None:
        return
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(WORKER_STOP)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


@dataclass
class _Local:
    """A running local cluster: the client, and the worker processes' leader."""

    client: object
    workers: subprocess.Popen

    def check(self) -> None:
        if self.workers.poll() is not None:
            raise ClusterError(f"the local Dask workers stopped (exit status {self.workers.returncode})")


@contextlib.contextmanager
def _local_cluster(n: int, dashboard: str, stop: StopFlag):
    """A scheduler in this process and ``n`` single-threaded workers (``python -m dask worker``,
    in their own session); stopped and closed on leaving."""
    import logging

    import dask
    from distributed import Client, LocalCluster
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        cluster = LocalCluster(n_workers=0, host="127.0.0.1", scheduler_port=0, dashboard_address=dashboard,
                               silence_logs=logging.CRITICAL)
    client = Client(cluster)
    log = tempfile.TemporaryFile()
    proc = None
    try:
        # a session of their own: the terminal's Ctrl-C reaches this process alone, which stops them
        proc = subprocess.Popen([sys.executable, "-m", "dask", "worker", cluster.scheduler_address,
                                 "--nworkers", str(n), "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard",
                                 "--death-timeout", "30"], env=_worker_env(), stdin=subprocess.DEVNULL,
                                stdout=log, stderr=log, start_new_session=True)
        _wait_for_workers(client, n, proc, log, stop)
        yield _Local(client, proc)
    finally:
        if proc is not None:
            _stop_workers(proc)
        client.close(timeout=10)
        cluster.close(timeout=10)
        log.close()


def _dashboard_link(client) -> str | None:
    """The dashboard's address when it runs (bokeh present where the scheduler runs) and
    answers from here; else None."""
    import urllib.request

    def served(dask_scheduler=None) -> bool:     # runs in the scheduler's process (sent by value)
        try:
            import distributed.dashboard.scheduler  # noqa: F401  (what the scheduler needs to serve it)
        except ImportError:
            return False
        return True

    link = getattr(client, "dashboard_link", None)
    try:
        if not link or not client.run_on_scheduler(served):
            return None
        with urllib.request.urlopen(link, timeout=2.0) as reply:
            return link if reply.status == 200 else None
    except Exception:           # no dashboard to show: the sweep goes on without the line
        return None


# ---------------------------------------------------------------------------
# the driver


def sweep(sweep_scene, client=None, *, out=None, workers: int | None = None, dashboard: str = DASHBOARD_ADDRESS,
          progress: bool = False, log=None, stop: StopFlag | None = None, command: str | None = None) -> SweepResult:
    """Run a parameter study on Dask, each point saved when it finishes (module docstring).

    Parameters
    ----------
    sweep_scene : SweepScene or str or path-like
        The validated sweep, or the path of a sweep file.
    client : distributed.Client, optional
        A Dask client to run on; None starts a local cluster of ``workers``
        processes (only when a point needs computing) and closes it afterwards.
    out : str or path-like, optional
        The output folder (default the sweep's ``output.dir``); a rerun into it
        computes only the missing points.
    workers : int, optional
        Processes of the local cluster (default, and at most, the usable cores).
    dashboard : str
        Where the local cluster's dashboard listens, ``HOST:PORT`` (default
        this machine only, a free port); shown only with ``bokeh`` installed.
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
        What happened (status, counts) and where the table and points are.

    Raises
    ------
    UsageError
        The output folder is not a new, empty or earlier sweep's folder, or
        ``dashboard`` is not an address (nothing is written).
    OutputError
        Another process holds the folder (``exit_status`` 75), or a file
        could not be written (74).
    ClusterError
        The cluster could not start, or was lost (what was computed is saved).
    """
    sw = sweep_scene if isinstance(sweep_scene, SweepScene) else load_sweep(sweep_scene)
    out = Path(os.path.realpath(os.fspath(out if out is not None else sw.out_dir)))
    why = dashboard_address_problem(dashboard)
    if why:
        raise UsageError(f"dashboard = {dashboard!r} {why}")
    why = sweep_folder_problem(out)
    if why:
        raise UsageError(f"cannot write the sweep to {out}: it {why}")
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        with locked(out.parent / f".{out.name}.lock", 0.0):     # the lock a result folder is swapped under
            why = sweep_folder_problem(out)
            if why:
                raise UsageError(f"cannot write the sweep to {out}: it {why}")
            with stop_requests(stop) as stop:
                return _Driver(sw, out, client, workers, dashboard, progress, log, stop, command).run()
    except FileLockTimeout as e:
        raise OutputError(f"another rotplate process is writing {out}: {e}", exit_status=75) from None


class _Driver:
    """One sweep into its folder: claim it, go through the points, write the table and summary."""

    def __init__(self, sw: SweepScene, out: Path, client, workers, dashboard, progress, log, stop, command):
        from ..io.provenance import command_line
        self.sw, self.out, self.client, self.dashboard, self.stop = sw, out, client, dashboard, stop
        self.workers, self.progress = workers, progress
        self.say = log or (lambda *_: None)
        self.command = command or command_line()
        self.points_dir = out / "points"
        self.table = _Table([a.field for a in sw.axes])
        self.result = SweepResult(replace(sw, out_dir=out), out)
        self.local: _Local | None = None
        self.in_flight: dict = {}            # future -> tuple of Points (one, or a batch of time points)
        self.batch: list = []                # time points waiting to be submitted together
        self.frontier = 0                    # points below it are settled or in flight
        self.window = MIN_WINDOW
        self.window_at = 0.0
        self.table_at, self.table_cost = time.monotonic(), 0.0
        self.lost: str | None = None
        self.run_key = os.urandom(4).hex()   # keys of this run only: what is missing on disk is computed

    # -- the folder -----------------------------------------------------------
    def _summary(self, status: str) -> dict:
        from ..io.provenance import provenance
        r, sw = self.result, self.result.sweep
        return {"scene": sw.name, "kind": "sweep", "status": status, "points": len(sw.points),
                "listed": r.listed, "computed_now": r.computed, "done_before": r.done_before,
                "statuses": dict(r.counts), "axes": [{"field": a.field, "values": list(a.values)} for a in sw.axes],
                "mode": sw.mode, "figures": list(r.figures), "parameters": sw.to_dict(),
                "rotplate": provenance(kernel=None, command=self.command)}

    def _claim(self) -> None:
        """Own the folder: drop what no longer matches (the old figures, temporary files of a writer
        that was killed: this one holds the lock), then write summary.json before anything else."""
        from .._version import __version__
        self.out.mkdir(parents=True, exist_ok=True)
        old = (_summary_of(self.out) or {}).get("figures") or []
        for e in self.out.iterdir():
            if e.name in old or _own_temporary(e.name, old):
                e.unlink(missing_ok=True)
        _save_text(self.out / MARKER, dumps(self._summary("incomplete")))
        _save_text(self.out / "scene.toml", self.result.sweep.to_toml(
            header=f"sweep of rotplate {__version__}; `rotplate sweep scene.toml` resumes or reproduces it"))
        self.points_dir.mkdir(exist_ok=True)

    # -- the points -------------------------------------------------------------
    def run(self) -> SweepResult:
        from ..plumbing.progress import progress_bar
        n = len(self.sw.points)
        self._claim()
        self.say(f"sweep {self.sw.name}: {n} points -> {self.out}")
        bar = progress_bar(n, self.progress, "point", delay=0.0)
        try:
            with contextlib.ExitStack() as stack:
                if self.client is not None:
                    self._announce_dashboard()
                try:
                    self._drive(stack, bar)
                except ClusterError as e:       # the table and summary are still written
                    self.lost = str(e)
                self._release()
            return self._finish()
        finally:
            bar.close()
            self.table.close()

    def _drive(self, stack: contextlib.ExitStack, bar) -> None:
        n = len(self.sw.points)
        while not self.stop and self.lost is None:
            self._advance(stack, bar)
            if not self.in_flight:
                if self.frontier >= n or self.stop:
                    return
                continue
            self._collect(bar)

    def _settle(self, index: int, row: dict, bar) -> None:
        self.table.add(index, row)
        bar.update(1)

    def _advance(self, stack: contextlib.ExitStack, bar) -> None:
        """Settle (found on disk, rejected) or submit points until the window is full."""
        points, kind = self.sw.points, self.sw.base.kind
        while (self.frontier < len(points) and len(self.in_flight) < self._window()
               and self.frontier - self.table.next < BACKLOG and not self.stop and self.lost is None):
            i = self.frontier
            self.frontier += 1
            try:
                p = points[i]
            except SceneError as e:
                self._settle(i, _row(i, points.changes(i), "", {"status": "rejected",
                                                               "message": f"{e.field} {e.message}"}), bar)
                continue
            row = _row_from_disk(self.points_dir / p.id, kind)
            if row is not None:
                self.result.done_before += 1
                self._settle(i, _row(i, p.changes, p.id, row), bar)
                continue
            if self.client is None:
                try:
                    self._start_cluster(stack)
                except ClusterError:
                    self._settle(i, _pending(p), bar)
                    raise
                if self.stop:
                    self._settle(i, _pending(p), bar)
                    return
            if kind == "time":
                self.batch.append(p)
                if len(self.batch) >= self._batch_size():
                    self._submit_batch()
                continue
            f = self.client.submit(_compute_modal_point, p.scene.to_dict(),
                                   key=f"rotplate-point-{p.id}-{self.run_key}", pure=False)
            self.in_flight[f] = (p,)
        if self.batch and not self.stop and (len(self.in_flight) < self._window() or self.frontier >= len(points)):
            self._submit_batch()

    def _command_of(self, p: Point) -> str:
        return f"{self.command} (point {p.index}, id {p.id})"

    def _batch_size(self) -> int:
        """Time points per task: ENSEMBLE_POINTS, fewer when the points left would not give
        every worker thread two tasks."""
        threads = max(1, self.window // WINDOW_PER_THREAD)
        left = len(self.sw.points) - self.frontier + len(self.batch)
        return max(1, min(ENSEMBLE_POINTS, -(-left // (2 * threads))))

    def _submit_batch(self) -> None:
        # a batch of one runs the same way: a point's files never depend on its neighbours
        batch, self.batch = tuple(self.batch), []
        f = self.client.submit(_compute_time_points, [p.scene.to_dict() for p in batch],
                               [self._command_of(p) for p in batch],
                               key=f"rotplate-points-{batch[0].id}-{len(batch)}-{self.run_key}", pure=False)
        self.in_flight[f] = batch

    def _window(self) -> int:
        if self.client is not None and time.monotonic() - self.window_at > 1.0:
            self.window_at = time.monotonic()
            try:
                threads = sum(self.client.nthreads().values())
            except Exception:           # the scheduler is gone: _collect says so
                threads = 0
            self.window = max(MIN_WINDOW, WINDOW_PER_THREAD * threads)
        return self.window

    def _start_cluster(self, stack: contextlib.ExitStack) -> None:
        n, note = usable_workers(self.workers)
        if note:
            self.say(note)
            self.result.notes.append(note)
        self.say(f"starting a local Dask cluster of {n} worker process{'es' if n > 1 else ''}")
        self.local = stack.enter_context(_local_cluster(n, self.dashboard, self.stop))
        self.client = self.local.client
        self._announce_dashboard()

    def _announce_dashboard(self) -> None:
        self.result.dashboard = _dashboard_link(self.client)
        if self.result.dashboard:
            self.say(f"dask dashboard: {self.result.dashboard}")

    def _collect(self, bar) -> None:
        """Wait up to half a second (a stop signal is seen within it); save what finished."""
        from distributed import wait
        try:
            done, _ = wait(list(self.in_flight), timeout=0.5, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = ()
        except CancelledError:
            done = [f for f in self.in_flight if f.done()]
        if self.client.status != "running":
            where = getattr(self.client.scheduler, "address", "")
            self.lost = f"lost the connection to the Dask scheduler{' at ' + where if where else ''}"
            return
        for f in done:
            for p, row in zip(*self._finished_all(f, self.in_flight.pop(f))):
                self._settle(p.index, row, bar)
        if self.local is not None:
            self.local.check()
        self._publish_now()

    def _finished_all(self, future, points: tuple) -> tuple[tuple, list]:
        """(points, their rows) of a finished task: a modal point, or a batch of time points."""
        if self.sw.base.kind != "time":
            return points, [self._finished(future, points[0])]
        try:
            outs = future.result()
        except Exception:                # the whole task failed: each point's row says how
            return points, [self._finished(future, p) for p in points]
        return points, [self._saved(p, out) for p, out in zip(points, outs)]

    def _saved(self, p: Point, out: dict) -> dict:
        """Save one point's files (``out`` from a worker); its row."""
        if "error" in out:
            return _row(p.index, p.changes, p.id, {"status": "failed", "message": out["error"]})
        with ResultDir(self.points_dir / p.id) as rd:
            for name, data in out["files"].items():
                rd.write_bytes(name, data)
        self.result.computed += 1
        return _row(p.index, p.changes, p.id, out["row"])

    def _finished(self, future, p: Point) -> dict:
        """Save a finished point (or record why it failed); its row."""
        from distributed import KilledWorker
        try:
            out = future.result()
        except KilledWorker as e:
            return _row(p.index, p.changes, p.id, {
                "status": "failed", "message": f"its worker died twice running it ({e.__class__.__name__}); "
                                               "a rerun of the sweep retries it"})
        except Exception as e:           # the point raised: record it, the others go on
            return _row(p.index, p.changes, p.id, {"status": "failed",
                                                   "message": f"{type(e).__name__}: {' '.join(str(e).split())}"})
        return self._saved(p, out)

    def _in_flight_rows(self) -> dict[int, dict]:
        return {p.index: _pending(p) for batch in self.in_flight.values() for p in batch}

    def _publish_now(self) -> None:
        """The table so far, for a reader: at most every TABLE_EVERY seconds, and never more
        than a twentieth of the time."""
        now = time.monotonic()
        if now - self.table_at < max(TABLE_EVERY, 20 * self.table_cost):
            return
        try:
            self.table.write(self.out / "points.csv", self._in_flight_rows())
        except OSError as e:
            raise OutputError(f"cannot write {self.out / 'points.csv'}: {e.strerror or e}; "
                              "the points saved so far are kept") from None
        self.table_at, self.table_cost = time.monotonic(), time.monotonic() - now

    def _release(self) -> None:
        """The points still in flight become pending rows; their tasks are cancelled."""
        rows = self._in_flight_rows()
        rows.update({p.index: _pending(p) for p in self.batch})
        self.batch.clear()
        if self.in_flight and self.lost is None:
            with contextlib.suppress(Exception):        # a closing client: nothing left to cancel
                self.client.cancel(list(self.in_flight))
        self.in_flight.clear()
        for i, row in rows.items():
            self.table.add(i, row)

    # -- the end ----------------------------------------------------------------
    def _finish(self) -> SweepResult:
        r, sw = self.result, self.sw
        complete = self.frontier >= len(sw.points) and not self.stop and self.lost is None
        ids: set | None = set() if complete else None
        try:
            r.listed = self.table.write(self.out / "points.csv", ids=ids)
        except OSError as e:
            raise OutputError(f"cannot write {self.out / 'points.csv'}: {e.strerror or e}; "
                              "the points saved so far are kept") from None
        r.counts = {s: n for s, n in self.table.counts.items() if n}
        settled = all(s not in r.counts for s in ("failed", "rejected", "pending"))
        if self.stop:
            r.status, r.stop_signal = "interrupted", self.stop.signum
        elif not (complete and settled):
            r.status = "incomplete"
        figures = {}
        if r.status == "complete":
            self._keep_only(ids)
            from ..vibration.campbell import sweep_campbell
            from ..vibration.output import crossings_csv
            diagram = sweep_campbell(sw)             # None unless the sweep is over modal.Omega alone
            if sw.plots:
                from ..plots.sweep import sweep_figures
                figures = sweep_figures(r, _first_frequency(sw), diagram)
            if diagram is not None:
                figures["campbell_crossings.csv"] = crossings_csv(diagram)
        r.figures = list(figures)           # listed before they are written: the folder stays owned
        _save_text(self.out / MARKER, dumps(self._summary(r.status)))
        for name, data in figures.items():
            try:
                write_bytes(self.out / name, data)
            except OSError as e:
                raise OutputError(f"cannot write {self.out / name}: {e.strerror or e}") from None
            self.say(f"  figure {name}")
        if self.lost:
            finished = r.computed + r.done_before
            saved = f"the {finished} finished point{'s are' if finished > 1 else ' is'} saved" if finished else \
                "no point had finished"
            raise ClusterError(f"{self.lost}; {saved} in {self.out}: run the sweep again to resume")
        return r

    def _keep_only(self, ids: set) -> None:
        """Remove the point folders (and their lock files) of points this sweep does not have."""
        for d in self.points_dir.iterdir():
            pid = d.name[1:].split(".")[0] if d.name.startswith(".") else d.name
            if pid in ids:
                continue
            if d.is_dir() and not d.name.startswith("."):
                shutil.rmtree(d, ignore_errors=True)
            elif d.name.endswith(".lock"):
                d.unlink(missing_ok=True)


def _first_frequency(sw: SweepScene) -> float | None:
    """The body's first natural frequency at rest [rad/s] (linearized about q = 0), which a
    response against a hub speed is read against: where the zero order loses its stiffness."""
    from ..plots.sweep import SPIN_FIELDS
    if sw.base.kind != "time" or not any(a.field in SPIN_FIELDS for a in sw.axes):
        return None
    from ..model.linear import linear_model
    b = sw.base
    return float(linear_model(b.configuration, b.modes.Nx, b.modes.Ny, order="foac").frequencies(0.0)[0])
