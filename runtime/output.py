"""Result files of a time-domain run, written as one consistent set.

``write_result(result, out_dir)`` writes, as one transaction
(:class:`runtime.outdir.ResultDir`: the folder holds this run's files and no
other run's):

* ``scene.toml``      the validated scene; ``rotplate run scene.toml`` reproduces the result;
* ``summary.json``    status, peak deflection and when, checks, step and RHS counts, the
                      physical parameters and how the run was made (version, commit,
                      kernel, software, machine, command);
* ``timing.json``     wall and CPU time, start time, load average (the only file that
                      differs between two runs of the same scene on the same machine);
* ``trajectory.npz``  all arrays (``t, theta, Omega, q, qd, tip, T, U, E, H, tau, power, work``);
* ``trajectory.csv``  the same, one column per quantity and mode, units in the column
                      names (``tip_m``, ``q1_m``), readable by ``pandas.read_csv`` as is;
* ``trajectory.nc``   NetCDF (``[output] netcdf = true``): ``Result.to_xarray()``;
* ``tip.png``, ``energy.png``  tip deflection and energies versus time.

Everything but ``timing.json`` is a function of the scene and the machine: the
same scene gives the same bytes.
"""
from __future__ import annotations

import io
import zipfile

import numpy as np

from .outdir import ResultDir
from .result import SERIES, Result, dumps
from .signals import StopFlag, stop_requests

__all__ = ["write_result", "result_files", "write_files", "npz_bytes", "csv_text"]

_ZIP_DATE = (1980, 1, 1, 0, 0, 0)      # fixed: the archive must not depend on the clock


def npz_bytes(arrays: dict) -> bytes:
    """``numpy.savez`` content with fixed member dates (byte-identical for equal arrays)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        for name, value in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
            zf.writestr(zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE), member.getvalue())
    return buf.getvalue()


def csv_text(columns: dict) -> str:
    """A header line of names and one line per row; each number in the shortest
    form that reads back to the same float (Python's ``repr``)."""
    names = list(columns)
    rows = zip(*(np.asarray(columns[n], dtype=float).tolist() for n in names))
    return ",".join(names) + "\n" + "".join(",".join(map(repr, row)) + "\n" for row in rows)


def result_files(res: Result, csv: bool = True, plots: bool = True, netcdf: bool = False,
                 stop: StopFlag | None = None) -> dict[str, bytes]:
    """The run's files as ``{name: content}``, in writing order (see the module
    docstring).  The plots are left out when a stop signal arrives meanwhile."""
    seen = stop.count if stop is not None else 0
    files = {"scene.toml": res.scene.to_toml(header=_scene_header(res)).encode(),
             "summary.json": dumps(res.summary()).encode(),
             "timing.json": dumps(res.timing()).encode(),
             "trajectory.npz": npz_bytes({"q": res.q, "qd": res.qd, **{k: getattr(res, k) for k in res.series()},
                                          "status": np.array(res.status), "message": np.array(res.message)})}
    if csv:
        files["trajectory.csv"] = csv_text(res.columns()).encode()
    if netcdf:
        files["trajectory.nc"] = res.to_xarray().to_netcdf(engine="h5netcdf")
    if plots and res.t.size > 1 and (stop is None or stop.count == seen):
        files.update(_plots(res))
    return files


def write_result(res: Result, out_dir, csv: bool = True, plots: bool = True, netcdf: bool = False,
                 stop: StopFlag | None = None) -> list[str]:
    """Write the run's files into ``out_dir`` as one set; returns their names.

    A stop signal meanwhile is held: the plots are left out if they were not
    drawn yet, and the set is completed and swapped in; ``stop`` (a
    :class:`StopFlag`) tells the caller it arrived (``stop.count`` grows).  Raises
    :class:`runtime.outdir.OutputError` when the files cannot be written (the
    folder's previous content is then unchanged)."""
    with stop_requests(stop) as stop:
        return write_files(result_files(res, csv, plots, netcdf, stop), out_dir)


def write_files(files: dict[str, bytes], out_dir) -> list[str]:
    """``{name: content}`` into ``out_dir`` as one set (:class:`runtime.outdir.ResultDir`)."""
    with ResultDir(out_dir) as rd:
        for name, data in files.items():
            rd.write_bytes(name, data)
        return list(rd.written)


def _scene_header(res: Result) -> str:
    p = res.provenance or {}
    return (f"scene of a rotplate {p.get('version', '')} run ({res.status}); "
            f"`rotplate run scene.toml` reproduces it\ncommand: {p.get('command', '')}")


def _figure_bytes(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, metadata={"Software": None})
    return buf.getvalue()


def _plots(res: Result) -> dict[str, bytes]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    title = f"{res.scene.name} ({res.scene.order}, {res.scene.modes.Nx}x{res.scene.modes.Ny} modes)"
    if res.status != "ok":
        title += f": {res.status} at t = {res.t_stop:.3g} s"
    where = "w(a, b/2)" if res.scene.body.structure == "plate" else "w(L)"
    out = {}
    fig, ax = plt.subplots(figsize=(7, 3.6), layout="constrained")
    ax.plot(res.t, res.tip)
    ax.set(xlabel="t [s]", ylabel=f"{where} [m]", title=title)
    ax.grid(alpha=0.3)
    out["tip.png"] = _figure_bytes(fig)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 3.6), layout="constrained")
    ax.plot(res.t, res.T, label="T (kinetic)")
    ax.plot(res.t, res.U, label="U (strain)")
    ax.plot(res.t, res.E, "k--", label="T + U")
    ax.plot(res.t, res.work, ":", label="work of the hub torque")
    if getattr(res, "dissipated", None) is not None:
        ax.plot(res.t, res.dissipated, "-.", label="dissipated by damping")
    ax.set(xlabel="t [s]", ylabel="energy [J]", title=title)
    ax.legend()
    ax.grid(alpha=0.3)
    out["energy.png"] = _figure_bytes(fig)
    plt.close(fig)
    return out
